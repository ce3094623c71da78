//! The joint drive: the two-inertia model of one flexible joint (docs/design.md §1, Fig. 1-2).
//!
//! Motor side: `J_M dω_M/dt + D_M ω_M = K_T I - τ_S / R_g`, `dθ_M/dt = ω_M`.
//! Torsion: `θ_S = θ_M / R_g - θ_L`, spring torque `τ_S = K_S θ_S + D_S dθ_S/dt`.
//! Link side: `J_L dω_L/dt + D_L ω_L = τ_S - τ_L'`.
//!
//! Motor quantities are on the motor shaft (rad, rad/s, kg·m² of the rotor); spring,
//! link and torque quantities are on the link side (N·m/rad, N·m, kg·m²).

use crate::error::{check_non_negative, check_positive, check_range, Error};
use crate::Real;

/// Parameters of one flexible-joint drive. All SI; see the module docs for the sides.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct JointDrive<T> {
    /// `J_M`: rotor inertia on the motor shaft, kg·m².
    pub rotor_inertia: T,
    /// `D_M`: motor viscous friction, N·m·s/rad (motor side).
    pub motor_damping: T,
    /// `R_g`: gear ratio (motor turns per link turn), > 0.
    pub gear_ratio: T,
    /// `K_T`: torque constant, N·m/A (motor side).
    pub torque_constant: T,
    /// `K_S`: torsional stiffness, N·m/rad (link side).
    pub stiffness: T,
    /// `D_S`: torsional damping, N·m·s/rad (link side).
    pub torsion_damping: T,
    /// `J_Ln`: nominal link inertia seen by the joint, kg·m² (link side).
    pub link_inertia: T,
    /// `D_L`: link viscous friction, N·m·s/rad (link side).
    pub link_damping: T,
    /// Largest current command magnitude, A.
    pub current_limit: T,
}

impl<T: Real> JointDrive<T> {
    /// Checks every parameter: finite, positive where it must be, non-negative dampings.
    // Out of line: every constructor calls it (once per joint), and inlined copies cost a
    // 3-joint firmware several KB of flash (construction time only).
    #[inline(never)]
    pub fn validate(&self) -> Result<(), Error> {
        check_positive(self.rotor_inertia, "drive.rotor_inertia")?;
        check_non_negative(self.motor_damping, "drive.motor_damping")?;
        check_range(self.gear_ratio, 1e-3, 1e5, "drive.gear_ratio")?;
        check_positive(self.torque_constant, "drive.torque_constant")?;
        check_positive(self.stiffness, "drive.stiffness")?;
        check_non_negative(self.torsion_damping, "drive.torsion_damping")?;
        check_positive(self.link_inertia, "drive.link_inertia")?;
        check_non_negative(self.link_damping, "drive.link_damping")?;
        check_positive(self.current_limit, "drive.current_limit")?;
        Ok(())
    }

    /// Rotor inertia reflected to the link side, `R_g² J_M`, kg·m².
    pub fn reflected_rotor_inertia(&self) -> f64 {
        let r = self.gear_ratio.to_f64();
        r * r * self.rotor_inertia.to_f64()
    }

    /// Resonance (motor free) of the two-inertia model, rad/s:
    /// `ω_r = sqrt(K_S (1/J_L + 1/(R_g² J_M)))`.
    pub fn resonance(&self) -> f64 {
        let k = self.stiffness.to_f64();
        libm_free_sqrt(
            k * (1.0 / self.link_inertia.to_f64() + 1.0 / self.reflected_rotor_inertia()),
        )
    }

    /// Anti-resonance (motor locked), rad/s: `ω_a = sqrt(K_S / J_L)`.
    pub fn anti_resonance(&self) -> f64 {
        libm_free_sqrt(self.stiffness.to_f64() / self.link_inertia.to_f64())
    }

    /// Largest motor torque, N·m (motor side): `K_T I_max`.
    pub fn torque_limit(&self) -> f64 {
        self.torque_constant.to_f64() * self.current_limit.to_f64()
    }

    /// The same drive in another scalar type.
    pub fn cast<U: Real>(&self) -> JointDrive<U> {
        JointDrive {
            rotor_inertia: U::of(self.rotor_inertia.to_f64()),
            motor_damping: U::of(self.motor_damping.to_f64()),
            gear_ratio: U::of(self.gear_ratio.to_f64()),
            torque_constant: U::of(self.torque_constant.to_f64()),
            stiffness: U::of(self.stiffness.to_f64()),
            torsion_damping: U::of(self.torsion_damping.to_f64()),
            link_inertia: U::of(self.link_inertia.to_f64()),
            link_damping: U::of(self.link_damping.to_f64()),
            current_limit: U::of(self.current_limit.to_f64()),
        }
    }
}

impl JointDrive<f64> {
    /// An example harmonic-drive joint (the reference plant's default): gear 100,
    /// rotor 3e-4 kg·m² (3 kg·m² reflected), link 2 kg·m², K_S = 2e4 N·m/rad,
    /// resonance ≈ 20.5 Hz, 0.5 N·m/A, 10 A.
    pub fn example() -> Self {
        JointDrive {
            rotor_inertia: 3.0e-4,
            motor_damping: 1.0e-4,
            gear_ratio: 100.0,
            torque_constant: 0.5,
            stiffness: 2.0e4,
            torsion_damping: 5.0,
            link_inertia: 2.0,
            link_damping: 1.0,
            current_limit: 10.0,
        }
    }
}

/// Square root by Newton iteration in f64, for construction-time design only
/// (keeps libm's sqrt out of the crate's design code paths; exact to the last bits).
pub(crate) fn libm_free_sqrt(x: f64) -> f64 {
    if x.is_nan() || x <= 0.0 || !x.is_finite() {
        return if x == 0.0 { 0.0 } else { f64::NAN };
    }
    // Initial guess from the exponent bits, then Newton.
    let mut y = f64::from_bits((x.to_bits() >> 1) + (1023u64 << 51));
    for _ in 0..6 {
        y = 0.5 * (y + x / y);
    }
    y
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn example_is_valid_and_resonates_in_harmonic_drive_band() {
        let d = JointDrive::example();
        d.validate().unwrap();
        let f = d.resonance() / (2.0 * core::f64::consts::PI);
        assert!((10.0..30.0).contains(&f), "{f}");
        assert!(d.anti_resonance() < d.resonance());
    }

    #[test]
    fn rejects_bad_parameters() {
        let mut d = JointDrive::example();
        d.stiffness = f64::NAN;
        assert_eq!(d.validate(), Err(Error::NonFinite("drive.stiffness")));
        let mut d = JointDrive::example();
        d.link_inertia = -1.0;
        assert_eq!(d.validate(), Err(Error::OutOfRange("drive.link_inertia")));
    }

    #[test]
    fn sqrt_matches() {
        for x in [1e-9, 0.5, 2.0, 1e7, 123.456] {
            assert!((libm_free_sqrt(x) - x.sqrt()).abs() <= 1e-15 * x.sqrt());
        }
    }
}
