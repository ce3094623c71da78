//! State and disturbance observer of one flexible joint (Section II, Fig. 1).
//!
//! A discrete Luenberger observer on the two-inertia model ([`crate::drive`]) augmented
//! with a constant load disturbance `τ_L` (random-walk model, `dτ_L/dt = 0`). State, all
//! on the link side so the design is well conditioned:
//!
//! `x = [θ_M/R_g, ω_M/R_g, θ_L, ω_L, τ_L]` (rad, rad/s, rad, rad/s, N·m),
//! input `u = I` (A), measurement `y = θ_M/R_g` (rad).
//!
//! The model is discretised exactly (zero-order hold) at the control period and the
//! gain is placed by Ackermann's formula so that all five error poles sit at
//! `z = exp(-ω_o T)`, where `ω_o` is [`ObserverConfig::bandwidth`]. The update is in
//! "current estimator" form: the estimate at step k uses the measurement of step k.
//!
//! The load acceleration the reaction force observer needs (eq. 5) comes from the
//! model, `dω̂_L/dt = (τ̂_S - D_L ω̂_L - τ̂_L) / J_Ln`, not from differentiating the
//! estimate, so it is as smooth as the observer itself.

use nalgebra::{SMatrix, SVector};

use crate::drive::JointDrive;
use crate::error::{check_positive, Error};
use crate::linalg::{ackermann, discretize5, poly_from_real_roots, try_inverse};
use crate::Real;

/// Observer design parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObserverConfig {
    /// `ω_o`: the observer's error poles, all at `exp(-ω_o T)`, rad/s. Default 300 rad/s
    /// (above the arm's 10-30 Hz joint resonance, below the 1 kHz Nyquist rate).
    pub bandwidth: f64,
    /// `T`: control period, s. Default 1e-3 s.
    pub dt: f64,
}

impl Default for ObserverConfig {
    fn default() -> Self {
        ObserverConfig {
            bandwidth: 300.0,
            dt: 1e-3,
        }
    }
}

/// The observer's estimate of one joint's state at one sample.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointEstimate<T> {
    /// `θ̂_M`: motor angle, rad (motor side).
    pub motor_angle: T,
    /// `ω̂_M`: motor speed, rad/s (motor side).
    pub motor_speed: T,
    /// `θ̂_L`: load (link) angle, rad.
    pub link_angle: T,
    /// `ω̂_L`: load speed, rad/s.
    pub link_speed: T,
    /// `dω̂_L/dt` from the model, rad/s².
    pub link_accel: T,
    /// `θ̂_S = θ̂_M/R_g - θ̂_L`: torsion, rad (link side).
    pub torsion: T,
    /// `dθ̂_S/dt = ω̂_M/R_g - ω̂_L`: torsion rate, rad/s (link side).
    pub torsion_rate: T,
    /// `τ̂_S`: spring (shaft) torque, N·m (link side).
    pub shaft_torque: T,
    /// `τ̂_L`: load disturbance torque (eq. 2-4), N·m (link side).
    pub load_torque: T,
}

/// The discrete state and disturbance observer of one joint. Config is applied at
/// construction; [`JointObserver::update`] is the per-sample step (no allocation, no panics).
#[derive(Clone, Copy, Debug)]
pub struct JointObserver<T> {
    a: SMatrix<T, 5, 5>,
    b: SVector<T, 5>,
    gain: SVector<T, 5>,
    x: SVector<T, 5>,
    inv_gear: T,
    gear: T,
    k_s: T,
    d_s: T,
    d_l: T,
    inv_j_l: T,
}

/// Continuous model matrices in the observer's coordinates (f64).
fn continuous_model(d: &JointDrive<f64>) -> (SMatrix<f64, 5, 5>, SVector<f64, 5>) {
    let r = d.gear_ratio;
    let jm = d.rotor_inertia * r * r; // reflected rotor inertia, kg·m²
    let dm = d.motor_damping * r * r;
    let (ks, ds, jl, dl) = (
        d.stiffness,
        d.torsion_damping,
        d.link_inertia,
        d.link_damping,
    );
    #[rustfmt::skip]
    let a = SMatrix::<f64, 5, 5>::from_row_slice(&[
        0.0,       1.0,              0.0,      0.0,              0.0,
        -ks / jm,  -(dm + ds) / jm,  ks / jm,  ds / jm,          0.0,
        0.0,       0.0,              0.0,      1.0,              0.0,
        ks / jl,   ds / jl,          -ks / jl, -(ds + dl) / jl,  -1.0 / jl,
        0.0,       0.0,              0.0,      0.0,              0.0,
    ]);
    let b = SVector::<f64, 5>::from_column_slice(&[0.0, r * d.torque_constant / jm, 0.0, 0.0, 0.0]);
    (a, b)
}

/// The designed observer of one joint: the discrete model `x⁺ = A_d x + B_d u` (zero-order
/// hold at the control period) and the current-form gain `M`, for the state
/// `[θ_M/R_g, ω_M/R_g, θ_L, ω_L, τ_L]` of the module docs.
///
/// [`ObserverDesign::design`] computes it in f64 (matrix exponential, Ackermann); it is
/// the only part of the observer that needs that code. A firmware can design on the
/// host (at build time), [`ObserverDesign::cast`] to f32, and build the observer with
/// [`JointObserver::from_design`], so that the design code is not linked.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObserverDesign<T> {
    /// `A_d = exp(A T)`: discrete state matrix.
    pub a_d: SMatrix<T, 5, 5>,
    /// `B_d = ∫_0^T exp(A s) ds B`: discrete input vector, per A of current.
    pub b_d: SVector<T, 5>,
    /// `M = A_d^-1 L`: current-estimator gain on the innovation `θ_M/R_g - (A_d x + B_d u)_0`.
    pub gain: SVector<T, 5>,
}

impl ObserverDesign<f64> {
    /// Designs the observer for `drive` (validated) with `cfg`: all five error poles at
    /// `exp(-ω_o T)` (see the module docs).
    pub fn design(drive: &JointDrive<f64>, cfg: &ObserverConfig) -> Result<Self, Error> {
        drive.validate()?;
        check_positive(cfg.dt, "observer.dt")?;
        check_positive(cfg.bandwidth, "observer.bandwidth")?;
        if cfg.bandwidth * cfg.dt > 2.0 {
            return Err(Error::OutOfRange("observer.bandwidth"));
        }
        let (ac, bc) = continuous_model(drive);
        let (ad, bd) = discretize5(&ac, &bc, cfg.dt);
        // Pole placement in the delta domain, Δ = (A_d - I)/T, which is as well conditioned
        // as the continuous model: eig(Δ - L_Δ C) = (p - 1)/T  <=>  eig(A_d - T L_Δ C) = p.
        let p = nalgebra::ComplexField::exp(-(cfg.bandwidth * cfg.dt));
        let root = (p - 1.0) / cfg.dt;
        let delta = (ad - SMatrix::<f64, 5, 5>::identity()) / cfg.dt;
        let c_t = SVector::<f64, 5>::from_column_slice(&[1.0, 0.0, 0.0, 0.0, 0.0]);
        let coeffs = poly_from_real_roots(&[root; 5]);
        let l_delta =
            ackermann(&delta.transpose(), &c_t, &coeffs).ok_or(Error::Unstable("observer.gain"))?;
        let l = l_delta * cfg.dt;
        // Current-estimator gain M = A_d^-1 L.
        let ad_inv = try_inverse(&ad).ok_or(Error::Unstable("observer.model"))?;
        let m = ad_inv * l;
        if !m.iter().all(|v| v.is_finite()) {
            return Err(Error::Unstable("observer.gain"));
        }
        Ok(ObserverDesign {
            a_d: ad,
            b_d: bd,
            gain: m,
        })
    }
}

impl<T: Real> ObserverDesign<T> {
    /// The same design in another scalar type (each entry rounded once, from f64).
    pub fn cast<U: Real>(&self) -> ObserverDesign<U> {
        let f = |x: T| U::of(x.to_f64());
        ObserverDesign {
            a_d: self.a_d.map(f),
            b_d: self.b_d.map(f),
            gain: self.gain.map(f),
        }
    }

    /// Every entry finite, and the disturbance a random walk (A_d's last row `e_5ᵀ`,
    /// B_d's last entry 0, as every [`ObserverDesign::design`] has it); the rest of the
    /// design is trusted.
    fn validate(&self) -> Result<(), Error> {
        let finite = |x: &[T]| all_finite(x);
        let random_walk = (0..5)
            .all(|j| self.a_d[(4, j)] == if j == 4 { T::one() } else { T::zero() })
            && self.b_d[4] == T::zero();
        if !random_walk {
            return Err(Error::OutOfRange("observer.model"));
        }
        if finite(self.a_d.as_slice()) && finite(self.b_d.as_slice()) {
            if finite(self.gain.as_slice()) {
                Ok(())
            } else {
                Err(Error::NonFinite("observer.gain"))
            }
        } else {
            Err(Error::NonFinite("observer.model"))
        }
    }
}

/// Every entry of `xs` finite. Out of line, so that the three checks of a design share
/// one loop (unrolled over the 35 entries at each call site: about 0.4 KB of flash on
/// the target; construction time only).
#[inline(never)]
fn all_finite<T: Real>(xs: &[T]) -> bool {
    xs.iter().all(|x| x.is_finite())
}

impl<T: Real> JointObserver<T> {
    /// Designs the observer for `drive` (validated) with `cfg`: [`ObserverDesign::design`]
    /// in f64, cast to `T`, then [`JointObserver::from_design`].
    pub fn new(drive: &JointDrive<T>, cfg: &ObserverConfig) -> Result<Self, Error> {
        let design = ObserverDesign::design(&drive.cast::<f64>(), cfg)?;
        Self::from_design(drive, &design.cast())
    }

    /// The observer for `drive` (validated) from a design made for it (and for the
    /// control period it runs at) by [`ObserverDesign::design`]. Links none of the f64
    /// design code; the design is only checked to be finite.
    pub fn from_design(drive: &JointDrive<T>, design: &ObserverDesign<T>) -> Result<Self, Error> {
        drive.validate()?;
        design.validate()?;
        Ok(JointObserver {
            a: design.a_d,
            b: design.b_d,
            gain: design.gain,
            x: SVector::zeros(),
            inv_gear: T::of(1.0 / drive.gear_ratio.to_f64()),
            gear: drive.gear_ratio,
            k_s: drive.stiffness,
            d_s: drive.torsion_damping,
            d_l: drive.link_damping,
            inv_j_l: T::of(1.0 / drive.link_inertia.to_f64()),
        })
    }

    /// Starts the observer at rest at motor angle `motor_angle` (rad, motor side) carrying
    /// a static load `load_torque` (N·m): the link sits where the spring holds that load.
    pub fn reset(&mut self, motor_angle: T, load_torque: T) {
        let phi = motor_angle * self.inv_gear;
        let torsion = load_torque / self.k_s;
        self.x =
            SVector::from_column_slice(&[phi, T::zero(), phi - torsion, T::zero(), load_torque]);
    }

    /// One sample: `motor_angle` (rad, motor side) measured now and the `current` (A)
    /// that acted over the period that just ended (the measured current of this sample,
    /// or the previous command). Returns the estimate at this sample.
    pub fn update(&mut self, motor_angle: T, current: T) -> JointEstimate<T> {
        // predicted = A_d x + B_d u, summed in the order nalgebra's `a * x + b * u` does
        // (column by column, then the input). Row 4 is skipped: the disturbance is a
        // random walk, A_d's last row is e_5ᵀ and B_d's last entry 0 (checked by
        // `from_design`), so its prediction is x_4, exactly.
        let (a, x) = (&self.a, &self.x);
        let mut p = [T::zero(); 5];
        for (r, pr) in p.iter_mut().enumerate().take(4) {
            let mut acc = a[(r, 0)] * x[0];
            acc += a[(r, 1)] * x[1];
            acc += a[(r, 2)] * x[2];
            acc += a[(r, 3)] * x[3];
            acc += a[(r, 4)] * x[4];
            *pr = acc + self.b[r] * current;
        }
        p[4] = x[4];
        let innovation = motor_angle * self.inv_gear - p[0];
        for (r, pr) in p.iter().enumerate() {
            self.x[r] = *pr + self.gain[r] * innovation;
        }
        self.estimate()
    }

    /// The estimate one period ahead of the last sample, with `current` (A) acting over
    /// that period, without a new sample and without changing the observer: the model's
    /// prediction `A_d x + B_d u` (the load torque held). For a measurement that is one
    /// period old when it arrives, this is the estimate of the state now.
    pub fn predicted(&self, current: T) -> JointEstimate<T> {
        let (a, x) = (&self.a, &self.x);
        let mut p = *x;
        for r in 0..4 {
            let mut acc = a[(r, 0)] * x[0];
            acc += a[(r, 1)] * x[1];
            acc += a[(r, 2)] * x[2];
            acc += a[(r, 3)] * x[3];
            acc += a[(r, 4)] * x[4];
            p[r] = acc + self.b[r] * current;
        }
        self.estimate_of(&p)
    }

    /// The current estimate without a new sample.
    pub fn estimate(&self) -> JointEstimate<T> {
        self.estimate_of(&self.x)
    }

    fn estimate_of(&self, x: &SVector<T, 5>) -> JointEstimate<T> {
        let torsion = x[0] - x[2];
        let torsion_rate = x[1] - x[3];
        let shaft_torque = self.k_s * torsion + self.d_s * torsion_rate;
        let link_accel = (shaft_torque - self.d_l * x[3] - x[4]) * self.inv_j_l;
        JointEstimate {
            motor_angle: x[0] * self.gear,
            motor_speed: x[1] * self.gear,
            link_angle: x[2],
            link_speed: x[3],
            link_accel,
            torsion,
            torsion_rate,
            shaft_torque,
            load_torque: x[4],
        }
    }

    /// The current-form observer gain (for inspection and tests).
    pub fn gain(&self) -> SVector<T, 5> {
        self.gain
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::char_poly;

    #[test]
    fn error_poles_are_where_designed() {
        let drive = JointDrive::example();
        let cfg = ObserverConfig::default();
        let ObserverDesign {
            a_d: ad, gain: m, ..
        } = ObserverDesign::design(&drive, &cfg).unwrap();
        let mut c = SMatrix::<f64, 1, 5>::zeros();
        c[0] = 1.0;
        // error dynamics of the current estimator: e+ = (I - M C) A_d e
        let cl = (SMatrix::<f64, 5, 5>::identity() - m * c) * ad;
        let got = char_poly(&cl);
        let p = nalgebra::ComplexField::exp(-(cfg.bandwidth * cfg.dt));
        let want = poly_from_real_roots(&[p; 5]);
        for (g, w) in got.iter().zip(want.iter()) {
            assert!((g - w).abs() < 1e-6, "{got:?} vs {want:?}");
        }
    }

    #[test]
    fn rejects_bandwidth_beyond_nyquist() {
        let cfg = ObserverConfig {
            bandwidth: 5000.0,
            dt: 1e-3,
        };
        assert_eq!(
            JointObserver::<f64>::new(&JointDrive::example(), &cfg).err(),
            Some(Error::OutOfRange("observer.bandwidth"))
        );
    }
}
