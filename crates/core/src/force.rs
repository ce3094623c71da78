//! I-PD force control (Section III-A, Fig. 2 and 11, eq. 6-8).
//!
//! `ω_ref = W_int - W_Ffb - W_Pfb`
//! `W_int = K_fs2 ∫ (τ_ref - τ̂_ext) dt`, `W_Ffb = K_fs3 τ̂_ext`,
//! `W_Pfb = K_fsP1 (θ̂_L - θ_0) + K_fsD1 dθ̂_L/dt`.
//!
//! # Which reading of `K_fsD1`
//! The derivative acts on the **position** (Fig. 2 and 11 feed `K_fsP1 + s K_fsD1` from
//! `θ̂_L - θ_0`), which is what the block diagrams show and what the closed loop of
//! eq. 6 below is derived for. With an ideal speed loop and a spring
//! `τ_ext = K_en (θ_L - θ_0)` it gives
//! `F/F_ref = K_fs2 K / ((1 + K_fsD1) s² + (K_fs3 K + K_fsP1) s + K_fs2 K)` with `K` the
//! effective stiffness below; [`crate::design`] computes `ω_n` and `ζ` (eq. 7-8 with the
//! `(1 + K_fsD1)` the paper drops) and a test checks the implementation against it.
//! The other reading (derivative on the force estimate) would differentiate a noisy
//! estimate, and the paper's remark it would explain holds in our reading too once
//! `K_fsD1 ≪ 1`.
//!
//! # Which side the gains live on ([`ForceSide`])
//! With `ForceSide::Motor` (the default, Fig. 11 feeds the PD from the motor angle) the
//! speed reference is a motor-side speed and the position terms use the motor-side
//! equivalent `R_g (θ̂_L - θ_0)`; eq. 6 then holds with `K = K_en / R_g`. The force
//! feedback loop gain is `K_fs3 K_en / R_g`, so the paper's gains stay well inside the
//! speed loop's bandwidth even on concrete. With `ForceSide::Link` everything is on the
//! link side and `K = K_en`; the paper's `K_fs3 = 0.05` then gives a loop gain that
//! exceeds any speed loop once `K_en` passes about 1e3 N·m/rad (docs/design.md §6), and the touch
//! chatters on stiff surfaces.

use crate::error::{check_non_negative, check_positive, Error};
use crate::Real;

/// On which side of the gear the I-PD's speed and position quantities are taken.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum ForceSide {
    /// Speed reference in motor rad/s, positions multiplied by `R_g` (default; Fig. 11).
    #[default]
    Motor,
    /// Speed reference and positions on the link side.
    Link,
}

/// I-PD gains (Table II defaults). Units given for `ForceSide::Motor` with angles in
/// rad and torques in N·m; the same numbers apply on the link side with link units.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct ForceGains<T> {
    /// `K_fsP1`: position feedback (P), 1/s. Default 0.5.
    pub k_fsp1: T,
    /// `K_fsD1`: position feedback (D), dimensionless. Default 0.005.
    pub k_fsd1: T,
    /// `K_fs2`: force integration gain, rad/(N·m·s²). Default 0.08.
    pub k_fs2: T,
    /// `K_fs3`: force feedback gain, rad/(N·m·s). Default 0.05.
    pub k_fs3: T,
}

impl Default for ForceGains<f64> {
    fn default() -> Self {
        ForceGains {
            k_fsp1: 0.5,
            k_fsd1: 0.005,
            k_fs2: 0.08,
            k_fs3: 0.05,
        }
    }
}

impl<T: Real> ForceGains<T> {
    /// Checks the gains: finite, non-negative, `K_fs2 > 0`.
    pub fn validate(&self) -> Result<(), Error> {
        check_non_negative(self.k_fsp1, "force.k_fsp1")?;
        check_non_negative(self.k_fsd1, "force.k_fsd1")?;
        check_positive(self.k_fs2, "force.k_fs2")?;
        check_non_negative(self.k_fs3, "force.k_fs3")?;
        Ok(())
    }

    /// The same gains in another scalar type.
    pub fn cast<U: Real>(&self) -> ForceGains<U> {
        ForceGains {
            k_fsp1: U::of(self.k_fsp1.to_f64()),
            k_fsd1: U::of(self.k_fsd1.to_f64()),
            k_fs2: U::of(self.k_fs2.to_f64()),
            k_fs3: U::of(self.k_fs3.to_f64()),
        }
    }
}

/// One I-PD sample, term by term, in the side's speed unit (rad/s).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ForceTerms<T> {
    /// `W_int`, the integral of the force error.
    pub w_int: T,
    /// `W_Ffb = K_fs3 τ̂_ext`.
    pub w_ffb: T,
    /// `W_Pfb = K_fsP1 (θ̂_L - θ_0) + K_fsD1 dθ̂_L/dt`.
    pub w_pfb: T,
    /// `W_int - W_Ffb - W_Pfb`, before the brake and the speed limit.
    pub output: T,
}

/// I-PD controller state of one joint.
#[derive(Clone, Copy, Debug)]
pub struct ForceController<T> {
    gains: ForceGains<T>,
    /// Position scale: `R_g` for the motor side, 1 for the link side.
    scale: T,
    dt: T,
    w_int_limit: T,
    w_int: T,
    theta0: T,
}

impl<T: Real> ForceController<T> {
    /// An I-PD for a joint of gear ratio `gear_ratio`, with the integrator clamped to
    /// `±w_int_limit` (rad/s, the side's unit: anti-windup), run every `dt` s.
    pub fn new(
        gains: ForceGains<T>,
        side: ForceSide,
        gear_ratio: T,
        w_int_limit: T,
        dt: T,
    ) -> Result<Self, Error> {
        gains.validate()?;
        check_positive(gear_ratio, "force.gear_ratio")?;
        check_positive(w_int_limit, "force.w_int_limit")?;
        check_positive(dt, "force.dt")?;
        let scale = match side {
            ForceSide::Motor => gear_ratio,
            ForceSide::Link => T::one(),
        };
        Ok(ForceController {
            gains,
            scale,
            dt,
            w_int_limit,
            w_int: T::zero(),
            theta0: T::zero(),
        })
    }

    /// The speed unit scale of the side: `R_g` (motor) or 1 (link).
    pub fn scale(&self) -> T {
        self.scale
    }

    /// The gains in use.
    pub fn gains(&self) -> ForceGains<T> {
        self.gains
    }

    /// Changes the gains. Bumpless: `W_int` is an output-side quantity and is kept.
    pub fn set_gains(&mut self, gains: ForceGains<T>) -> Result<(), Error> {
        gains.validate()?;
        self.gains = gains;
        Ok(())
    }

    /// `W_Ffb` for an external torque `tau_ext` (N·m).
    pub fn w_ffb(&self, tau_ext: T) -> T {
        self.gains.k_fs3 * tau_ext
    }

    /// `W_Pfb = scale (K_fsP1 (θ - θ_0) + K_fsD1 ω)` about the contact origin `theta0`
    /// (rad, link), at link angle `theta` (rad) and link speed `omega` (rad/s). The origin
    /// is an argument, not the stored one, so that the integrator's start value of eq. 10
    /// can be computed for a new origin before [`ForceController::start`] stores it;
    /// [`ForceController::step`] passes [`ForceController::theta0`].
    pub fn w_pfb(&self, theta0: T, theta: T, omega: T) -> T {
        self.scale * (self.gains.k_fsp1 * (theta - theta0) + self.gains.k_fsd1 * omega)
    }

    /// Starts force control with contact origin `theta0` (rad, link) and integrator `w_int`.
    /// (eq. 9-10 compute `w_int`; see [`crate::supervisor::IntegratorInit`].)
    pub fn start(&mut self, theta0: T, w_int: T) {
        self.theta0 = theta0;
        self.w_int = crate::speed_loop::clamp(w_int, self.w_int_limit);
    }

    /// The contact origin `θ_0`, rad (link side).
    pub fn theta0(&self) -> T {
        self.theta0
    }

    /// One sample: reference `tau_ref` and estimate `tau_ext` (N·m), link angle `theta`
    /// (rad) and speed `omega` (rad/s) estimates. Integrates with forward Euler.
    pub fn step(&mut self, tau_ref: T, tau_ext: T, theta: T, omega: T) -> ForceTerms<T> {
        let w_ffb = self.w_ffb(tau_ext);
        let w_pfb = self.w_pfb(self.theta0, theta, omega);
        let output = self.w_int - w_ffb - w_pfb;
        let terms = ForceTerms {
            w_int: self.w_int,
            w_ffb,
            w_pfb,
            output,
        };
        let next = self.w_int + self.gains.k_fs2 * (tau_ref - tau_ext) * self.dt;
        if next.is_finite() {
            self.w_int = crate::speed_loop::clamp_finite(next, self.w_int_limit);
        }
        terms
    }
}
