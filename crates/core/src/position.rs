//! D-PD position control (Fig. 6) and the plain P-PI baseline.
//!
//! The figure is too damaged to read its exact wiring; this is the form implemented:
//!
//! `ω_ref = R_g [F_pd dθ_ref/dt + K_pp (θ_ref - θ̂_L) - K_pd dθ̂_S/dt]`   (motor rad/s)
//!
//! - `K_pp` (1/s): P on the **observed load angle**, so the link (not the motor) goes
//!   where it is told even while the joint twists under load;
//! - `K_pd` (dimensionless): derivative feedback of the observed torsion rate
//!   `dθ̂_S/dt = ω̂_M/R_g - ω̂_L`, which slows the motor while it runs ahead of the link
//!   and so damps the joint resonance (together with the speed loop's state feedback);
//! - `F_pd` (dimensionless, default 1): velocity feed-forward of the reference.
//!
//! `PositionFeedback::Motor` gives the classic P-PI baseline instead: P on the motor
//! angle `θ_M / R_g`, no torsion feedback.

use crate::error::{check_non_negative, check_positive, Error};
use crate::Real;

/// What the position loop closes on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum PositionFeedback {
    /// D-PD: P on the observed load angle plus torsion-rate feedback (default).
    #[default]
    LoadEstimate,
    /// P-PI baseline: P on the motor angle, `K_pd` ignored.
    Motor,
}

/// Position controller gains.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct PositionGains<T> {
    /// `K_pp`: position gain, 1/s. Default 10.
    pub k_pp: T,
    /// `K_pd`: torsion-rate feedback, dimensionless. Default 0.5.
    pub k_pd: T,
    /// `F_pd`: velocity feed-forward, dimensionless. Default 1.
    pub f_pd: T,
    /// What the P term closes on. Default `LoadEstimate` (D-PD).
    pub feedback: PositionFeedback,
}

impl Default for PositionGains<f64> {
    fn default() -> Self {
        PositionGains {
            k_pp: 10.0,
            k_pd: 0.5,
            f_pd: 1.0,
            feedback: PositionFeedback::LoadEstimate,
        }
    }
}

impl<T: Real> PositionGains<T> {
    /// Checks the gains: finite, `K_pp > 0`, the others non-negative.
    pub fn validate(&self) -> Result<(), Error> {
        check_positive(self.k_pp, "position.k_pp")?;
        check_non_negative(self.k_pd, "position.k_pd")?;
        check_non_negative(self.f_pd, "position.f_pd")?;
        Ok(())
    }

    /// The same gains in another scalar type.
    pub fn cast<U: Real>(&self) -> PositionGains<U> {
        PositionGains {
            k_pp: U::of(self.k_pp.to_f64()),
            k_pd: U::of(self.k_pd.to_f64()),
            f_pd: U::of(self.f_pd.to_f64()),
            feedback: self.feedback,
        }
    }

    /// Motor-side speed reference (rad/s) for link reference `theta_ref` (rad) and
    /// `omega_ref` (rad/s), given the estimates (`motor_angle` in motor rad).
    #[allow(clippy::too_many_arguments)]
    pub fn speed_ref(
        &self,
        gear_ratio: T,
        theta_ref: T,
        omega_ref: T,
        link_angle: T,
        motor_angle: T,
        torsion_rate: T,
    ) -> T {
        let link_side = match self.feedback {
            PositionFeedback::LoadEstimate => {
                self.f_pd * omega_ref + self.k_pp * (theta_ref - link_angle)
                    - self.k_pd * torsion_rate
            }
            PositionFeedback::Motor => {
                self.f_pd * omega_ref + self.k_pp * (theta_ref - motor_angle / gear_ratio)
            }
        };
        gear_ratio * link_side
    }
}
