//! The joint's PI speed loop with state feedback for vibration suppression (Fig. 2).
//!
//! Per sample, in link-side units (speeds divided by `R_g`, torques multiplied by it):
//!
//! `e = (ω_ref - ω̂_M) / R_g`
//! `u = k_p e + k_i ∫e dt - k_θ θ̂_S + k_θ' dθ̂_S/dt + τ_ff`   (N·m, link side)
//! `I = u / (R_g K_T)`, clamped to the drive's current limit.
//!
//! `ω_ref` and `ω̂_M` are motor-side rad/s. `θ̂_S` and `dθ̂_S/dt = ω̂_M/R_g - ω̂_L` are the
//! observed torsion and its rate (Fig. 2 gains `K2`, `K3`); `τ_ff` is the dynamic torque
//! compensation `τ̂_dyna` (fed through `1/(R_g K_T)` as in Fig. 2).
//!
//! Anti-windup: the integrator stops when the output saturates in the direction of
//! the error, and its own term is clamped to the torque limit.
//!
//! [`SpeedLoopGains::design`] places the four closed-loop poles of the two-inertia
//! model with the PI and the torsion feedback all at `-ω_s` (`state_feedback = true`),
//! or designs a plain PI for the rigid body (`J_M R_g² + J_L`, two poles at `-ω_s`).

use nalgebra::{SMatrix, SVector};

use crate::drive::JointDrive;
use crate::error::{check_positive, Error};
use crate::linalg::{ackermann, poly_from_real_roots};
use crate::scalar::{as_f32, narrower_than_f64};
use crate::{f64_exact, Real};

/// Speed-loop gains, link side. `u` in N·m, speeds in rad/s, angles in rad.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpeedLoopGains<T> {
    /// `k_p`: proportional gain on the speed error, N·m·s/rad.
    pub k_p: T,
    /// `k_i`: integral gain, N·m/rad.
    pub k_i: T,
    /// `k_θ` (Fig. 2 `K2`): torsion feedback, N·m/rad.
    pub k_torsion: T,
    /// `k_θ'` (Fig. 2 `K3`): torsion-rate feedback, N·m·s/rad.
    pub k_torsion_rate: T,
}

impl SpeedLoopGains<f64> {
    /// Designs the gains for `drive` with closed-loop poles at `-bandwidth` (rad/s).
    /// `state_feedback = false` gives a plain PI tuned on the rigid body (P-PI baseline).
    pub fn design(
        drive: &JointDrive<f64>,
        bandwidth: f64,
        state_feedback: bool,
    ) -> Result<Self, Error> {
        drive.validate()?;
        check_positive(bandwidth, "speed_loop.bandwidth")?;
        let r = drive.gear_ratio;
        let jm = drive.rotor_inertia * r * r;
        let dm = drive.motor_damping * r * r;
        let (ks, ds, jl, dl) = (
            drive.stiffness,
            drive.torsion_damping,
            drive.link_inertia,
            drive.link_damping,
        );
        if !state_feedback {
            let j = jm + jl;
            return Ok(SpeedLoopGains {
                k_p: 2.0 * bandwidth * j,
                k_i: bandwidth * bandwidth * j,
                k_torsion: 0.0,
                k_torsion_rate: 0.0,
            });
        }
        // x = [z, v, θ_S, ω_L], v = ω_M / R_g, z' = -v (+ v_ref), u = -K x.
        #[rustfmt::skip]
        let a = SMatrix::<f64, 4, 4>::from_row_slice(&[
            0.0, -1.0,               0.0,       0.0,
            0.0, -(dm + ds) / jm,    -ks / jm,  ds / jm,
            0.0, 1.0,                0.0,       -1.0,
            0.0, ds / jl,            ks / jl,   -(ds + dl) / jl,
        ]);
        let b = SVector::<f64, 4>::from_column_slice(&[0.0, 1.0 / jm, 0.0, 0.0]);
        let c = poly_from_real_roots(&[-bandwidth; 4]);
        let k = ackermann(&a, &b, &c).ok_or(Error::Unstable("speed_loop.design"))?;
        // u = k_i z - k_v v - k_s θ_S - k_l ω_L, rewritten with dθ_S/dt = v - ω_L:
        // -k_v v - k_l ω_L = -(k_v + k_l) v + k_l dθ_S/dt.
        let (k_i, k_v, k_s, k_l) = (-k[0], k[1], k[2], k[3]);
        Ok(SpeedLoopGains {
            k_p: k_v + k_l,
            k_i,
            k_torsion: k_s,
            k_torsion_rate: k_l,
        })
    }
}

impl<T: Real> SpeedLoopGains<T> {
    /// The same gains in another scalar type.
    pub fn cast<U: Real>(&self) -> SpeedLoopGains<U> {
        SpeedLoopGains {
            k_p: U::of(self.k_p.to_f64()),
            k_i: U::of(self.k_i.to_f64()),
            k_torsion: U::of(self.k_torsion.to_f64()),
            k_torsion_rate: U::of(self.k_torsion_rate.to_f64()),
        }
    }

    fn validate(&self) -> Result<(), Error> {
        for (v, name) in [
            (self.k_p, "speed_loop.k_p"),
            (self.k_i, "speed_loop.k_i"),
            (self.k_torsion, "speed_loop.k_torsion"),
            (self.k_torsion_rate, "speed_loop.k_torsion_rate"),
        ] {
            if !v.to_f64().is_finite() {
                return Err(Error::NonFinite(name));
            }
        }
        if self.k_p.to_f64() <= 0.0 {
            return Err(Error::OutOfRange("speed_loop.k_p"));
        }
        if self.k_i.to_f64() < 0.0 {
            return Err(Error::OutOfRange("speed_loop.k_i"));
        }
        Ok(())
    }
}

/// What one speed-loop sample did, term by term (link-side N·m unless stated).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SpeedLoopTerms<T> {
    /// Proportional term `k_p e`.
    pub proportional: T,
    /// Integral term `k_i ∫e`.
    pub integral: T,
    /// Torsion and torsion-rate feedback `-k_θ θ̂_S + k_θ' dθ̂_S/dt`.
    pub state_feedback: T,
    /// Dynamics feed-forward `τ̂_dyna`.
    pub feedforward: T,
    /// The current command after the limit, A.
    pub current: T,
    /// True when the current limit was active.
    pub saturated: bool,
}

/// PI speed loop state of one joint.
#[derive(Clone, Copy, Debug)]
pub struct SpeedLoop<T> {
    gains: SpeedLoopGains<T>,
    inv_gear: T,
    to_current: T,
    current_limit: T,
    torque_limit: T,
    dt: T,
    integral: T,
}

impl<T: Real> SpeedLoop<T> {
    /// A speed loop for `drive` with `gains`, run every `dt` s.
    pub fn new(drive: &JointDrive<T>, gains: SpeedLoopGains<T>, dt: T) -> Result<Self, Error> {
        Self::check(drive, &gains, dt)?;
        let (to_current, torque_limit) = Self::constants(drive);
        Ok(Self::build(drive, gains, dt, to_current, torque_limit))
    }

    fn check(drive: &JointDrive<T>, gains: &SpeedLoopGains<T>, dt: T) -> Result<(), Error> {
        drive.validate()?;
        gains.validate()?;
        check_positive(dt, "speed_loop.dt")
    }

    /// `1 / (R_g K_T)` and `I_max R_g K_T` of `drive` as f64 computes them, rounded to `T`;
    /// on f32 from the same bits with integer arithmetic (no f64 soft-float). Unchecked.
    /// The two constants [`SpeedLoop::new`] computes from the drive; also made with the
    /// other designs (`ControllerDesigns::speed_constants`), so that a firmware built from
    /// designs links none of this arithmetic.
    pub(crate) fn constants(drive: &JointDrive<T>) -> (T, T) {
        if narrower_than_f64::<T>() {
            let (r, kt) = (as_f32(drive.gear_ratio), as_f32(drive.torque_constant));
            (
                T::of(f64::from(f64_exact::recip_product(r, kt))),
                T::of(f64::from(f64_exact::product3(
                    as_f32(drive.current_limit),
                    r,
                    kt,
                ))),
            )
        } else {
            let r = drive.gear_ratio.to_f64();
            let kt = drive.torque_constant.to_f64();
            (
                T::of(1.0 / (r * kt)),
                T::of(drive.current_limit.to_f64() * r * kt),
            )
        }
    }

    /// [`SpeedLoop::new`] with its two constants computed beforehand
    /// ([`SpeedLoop::constants`] of the same drive): the same checks of `drive`, `gains`
    /// and `dt`, the same speed loop.
    pub(crate) fn with_constants(
        drive: &JointDrive<T>,
        gains: SpeedLoopGains<T>,
        dt: T,
        to_current: T,
        torque_limit: T,
    ) -> Result<Self, Error> {
        Self::check(drive, &gains, dt)?;
        Ok(Self::build(drive, gains, dt, to_current, torque_limit))
    }

    fn build(
        drive: &JointDrive<T>,
        gains: SpeedLoopGains<T>,
        dt: T,
        to_current: T,
        torque_limit: T,
    ) -> Self {
        SpeedLoop {
            gains,
            // one division, correctly rounded in `T`: for f32 the f64 quotient rounded
            // to f32 is the same (a double rounding of +, -, *, / from 53 to 24 bits
            // never differs)
            inv_gear: T::one() / drive.gear_ratio,
            to_current,
            current_limit: drive.current_limit,
            torque_limit,
            dt,
            integral: T::zero(),
        }
    }

    /// Clears the integrator.
    pub fn reset(&mut self) {
        self.integral = T::zero();
    }

    /// Presets the integral term (N·m, link side), e.g. to hold a known static load.
    pub fn set_integral_term(&mut self, torque: T) {
        self.integral = clamp(torque, self.torque_limit);
    }

    /// Changes the gains without a bump: the integral *term* is kept.
    pub fn set_gains(&mut self, gains: SpeedLoopGains<T>) -> Result<(), Error> {
        gains.validate()?;
        self.gains = gains;
        Ok(())
    }

    /// The gains in use.
    pub fn gains(&self) -> SpeedLoopGains<T> {
        self.gains
    }

    /// One sample. `speed_ref`, `motor_speed`: rad/s, motor side; `torsion`: rad;
    /// `torsion_rate`: rad/s; `feedforward`: N·m, link side. Returns the current command.
    pub fn step(
        &mut self,
        speed_ref: T,
        motor_speed: T,
        torsion: T,
        torsion_rate: T,
        feedforward: T,
    ) -> SpeedLoopTerms<T> {
        let g = &self.gains;
        let e = (speed_ref - motor_speed) * self.inv_gear;
        let proportional = g.k_p * e;
        let state_feedback = -g.k_torsion * torsion + g.k_torsion_rate * torsion_rate;
        let candidate = self.integral + g.k_i * e * self.dt;
        let unsat = proportional + candidate + state_feedback + feedforward;
        // Conditional integration: keep integrating only if that does not deepen saturation.
        // (Each limit compared once: the common, unsaturated sample takes two compares.)
        let (limit, low) = (self.torque_limit, -self.torque_limit);
        let (saturated, deepens) = if unsat > limit {
            (true, e > T::zero())
        } else if unsat < low {
            (true, e < T::zero())
        } else {
            (false, false)
        };
        if !deepens && candidate.is_finite() {
            // `clamp_finite` with `-limit` computed once
            self.integral = if candidate > limit {
                limit
            } else if candidate < low {
                low
            } else {
                candidate
            };
        }
        let u = proportional + self.integral + state_feedback + feedforward;
        let current = clamp_to_finite(u * self.to_current, self.current_limit);
        SpeedLoopTerms {
            proportional,
            integral: self.integral,
            state_feedback,
            feedforward,
            current,
            saturated,
        }
    }
}

/// [`clamp`] for an `x` known to be finite (the caller checked): the same result without
/// the NaN test (shorter on the target: the step tests finiteness once, not twice).
#[inline]
pub(crate) fn clamp_finite<T: Real>(x: T, limit: T) -> T {
    if x > limit {
        limit
    } else if x < -limit {
        -limit
    } else {
        x
    }
}

/// [`clamp`] for a finite `limit` (a validated drive limit): the same result, NaN told
/// apart by `x != x` (a value inside `[-limit, limit]` that is not NaN is finite).
#[inline]
#[allow(clippy::eq_op)]
pub(crate) fn clamp_to_finite<T: Real>(x: T, limit: T) -> T {
    if x > limit {
        limit
    } else if x < -limit {
        -limit
    } else if x == x {
        x
    } else {
        T::zero()
    }
}

/// Clamps `x` to `[-limit, limit]`; NaN maps to 0.
#[inline]
pub(crate) fn clamp<T: Real>(x: T, limit: T) -> T {
    if x > limit {
        limit
    } else if x < -limit {
        -limit
    } else if x.is_finite() {
        x
    } else {
        T::zero()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::char_poly;

    #[test]
    fn state_feedback_design_places_four_poles() {
        let d = JointDrive::example();
        let w = 80.0;
        let g = SpeedLoopGains::design(&d, w, true).unwrap();
        // Rebuild the closed loop from the gains in their implemented form.
        let r = d.gear_ratio;
        let (jm, dm) = (d.rotor_inertia * r * r, d.motor_damping * r * r);
        let (ks, ds, jl, dl) = (
            d.stiffness,
            d.torsion_damping,
            d.link_inertia,
            d.link_damping,
        );
        // u = k_i z - k_p v - k_θ θ_S + k_θ'(v - ω_L)
        let (kv, kl) = (g.k_p - g.k_torsion_rate, g.k_torsion_rate);
        #[rustfmt::skip]
        let a = SMatrix::<f64, 4, 4>::from_row_slice(&[
            0.0, -1.0, 0.0, 0.0,
            g.k_i / jm, (-(dm + ds) - kv) / jm, (-ks - g.k_torsion) / jm, (ds - kl) / jm,
            0.0, 1.0, 0.0, -1.0,
            0.0, ds / jl, ks / jl, -(ds + dl) / jl,
        ]);
        let got = char_poly(&a);
        let want = poly_from_real_roots(&[-w; 4]);
        for (g, w) in got.iter().zip(want.iter()) {
            assert!((g - w).abs() <= 1e-6 * w.abs(), "{got:?} vs {want:?}");
        }
    }

    #[test]
    fn output_never_exceeds_limit_and_integrator_does_not_wind_up() {
        let d = JointDrive::example();
        let g = SpeedLoopGains::design(&d, 80.0, true).unwrap();
        let mut s = SpeedLoop::new(&d, g, 1e-3).unwrap();
        for _ in 0..10_000 {
            let t = s.step(1e6, 0.0, 0.0, 0.0, 0.0);
            assert!(t.current.abs() <= d.current_limit);
        }
        // After the huge demand goes away, the integrator is bounded by the torque limit.
        let t = s.step(0.0, 0.0, 0.0, 0.0, 0.0);
        assert!(t.integral.abs() <= d.torque_limit() * d.gear_ratio + 1e-9);
        let t = s.step(f64::NAN, 0.0, 0.0, 0.0, 0.0);
        assert!(t.current.is_finite());
    }
}
