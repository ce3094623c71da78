//! The drives' holding brakes.
//!
//! Every joint's servo motor has a spring-applied holding brake on its shaft (the drive
//! file's motors are "with brake" models). When the controller reports a fault (its output
//! has `fault: Some(..)`, the current goes to zero) the drive drops the brake: it engages
//! [`HoldingBrake::engage_delay`] later (the armature's release time, default
//! [`DEFAULT_ENGAGE_DELAY`] = 20 ms, datasheets give 10-50 ms) and from then on clamps each
//! rotor where it is at that instant. Until then the rotors are free and the arm starts to
//! fall under gravity.
//!
//! The clamp is a stiff, critically damped spring on the rotor, motor side,
//! `τ_B = −K_B (θ_M − θ_M,engaged) − D_B ω_M` with `K_B = J_M ω_B²` and `D_B = 2 J_M ω_B`,
//! `ω_B = 2π ·` [`HoldingBrake::bandwidth_hz`] (default 500 Hz, far above the joints'
//! 10-30 Hz resonance: the rotor is locked to within a few µrad of motor angle under the
//! largest spring torque). It is integrated implicitly with the rotor (see
//! [`HoldingBrake::rotor_step`]), so it is stable at any physics step. The link then hangs on
//! the joint spring from the locked rotor: it settles with the spring's torsion carrying
//! gravity, as before the fault. Not modelled: the brake's slip above its rated holding
//! torque (the clamp holds any torque), wear and the release when the fault is reset (a
//! fault latches until `reset`, and the sim keeps the brake on).

/// Default engage delay after a fault, s.
pub const DEFAULT_ENGAGE_DELAY: f64 = 0.02;

/// Default clamp bandwidth, Hz.
pub const DEFAULT_BANDWIDTH_HZ: f64 = 500.0;

/// The holding brakes' parameters and state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HoldingBrake {
    /// Whether the drives have brakes (default `true`). Without, a fault lets the arm fall.
    pub enabled: bool,
    /// Time from the fault to the clamp, s (default [`DEFAULT_ENGAGE_DELAY`]).
    pub engage_delay: f64,
    /// Clamp bandwidth `ω_B / 2π`, Hz (default [`DEFAULT_BANDWIDTH_HZ`]).
    pub bandwidth_hz: f64,
    /// When the brake was dropped (the fault), s.
    requested_at: Option<f64>,
    /// Rotor angles where the clamp holds, rad (motor side), once engaged.
    clamp: Option<[f64; crate::NJ]>,
}

impl Default for HoldingBrake {
    fn default() -> Self {
        HoldingBrake {
            enabled: true,
            engage_delay: DEFAULT_ENGAGE_DELAY,
            bandwidth_hz: DEFAULT_BANDWIDTH_HZ,
            requested_at: None,
            clamp: None,
        }
    }
}

impl HoldingBrake {
    /// Brakes with engage delay `engage_delay` (s) and the default clamp; none if
    /// `!enabled`.
    pub fn new(enabled: bool, engage_delay: f64) -> Self {
        HoldingBrake {
            enabled,
            engage_delay,
            ..Default::default()
        }
    }

    /// Drops the brakes at time `t` (s): they engage `engage_delay` later. Repeated calls
    /// keep the first time.
    pub fn drop_at(&mut self, t: f64) {
        if self.enabled {
            self.requested_at.get_or_insert(t);
        }
    }

    /// Whether the clamp holds the rotors.
    pub fn engaged(&self) -> bool {
        self.clamp.is_some()
    }

    /// Engages the clamp at the rotor angles `angles` (rad) if it is due at time `t`.
    pub(crate) fn update(&mut self, t: f64, angles: [f64; crate::NJ]) {
        if self.clamp.is_none() {
            if let Some(t0) = self.requested_at {
                if t >= t0 + self.engage_delay - 1e-12 {
                    self.clamp = Some(angles);
                }
            }
        }
    }

    /// One semi-implicit Euler step of rotor `i` (rotor inertia `jm`, kg·m², motor damping
    /// `dm`, N·m·s/rad, `torque` the other torques on the shaft, N·m): returns the new
    /// speed (rad/s) given the angle and speed (rad, rad/s) at the start of the step. Motor damping and,
    /// when engaged, the clamp's spring and damper are implicit:
    /// `ω' (1 + dt (D_M + D_B)/J_M + dt² K_B/J_M) = ω + dt (τ − K_B (θ − θ_B))/J_M`.
    pub(crate) fn rotor_step(
        &self,
        i: usize,
        (angle, speed): (f64, f64),
        jm: f64,
        dm: f64,
        torque: f64,
        dt: f64,
    ) -> f64 {
        match self.clamp {
            None => (speed + dt * torque / jm) / (1.0 + dt * dm / jm),
            Some(c) => {
                let w = 2.0 * std::f64::consts::PI * self.bandwidth_hz;
                let (k, d) = (jm * w * w, 2.0 * jm * w);
                (speed + dt * (torque - k * (angle - c[i])) / jm)
                    / (1.0 + dt * (dm + d) / jm + dt * dt * k / jm)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clamp_holds_a_rotor_against_a_constant_torque_and_is_stable() {
        let (jm, dt) = (1e-4, 5e-4);
        let mut b = HoldingBrake::default();
        b.drop_at(1.0);
        b.update(1.019, [0.0; 3]);
        assert!(!b.engaged(), "not before the delay");
        b.update(1.02, [0.5; 3]);
        assert!(b.engaged());
        // 1 N·m on the shaft, starting at 10 rad/s: stops and holds at 1/K_B past 0.5.
        let (mut a, mut w) = (0.5, 10.0);
        for _ in 0..2000 {
            w = b.rotor_step(0, (a, w), jm, 0.0, 1.0, dt);
            a += dt * w;
        }
        let k = jm * (2.0 * std::f64::consts::PI * 500.0f64).powi(2);
        assert!(w.abs() < 1e-9, "{w}");
        assert!((a - 0.5 - 1.0 / k).abs() < 1e-6, "{a}");
        let off = HoldingBrake::new(false, 0.02);
        let mut off2 = off;
        off2.drop_at(0.0);
        off2.update(1.0, [0.0; 3]);
        assert!(!off2.engaged());
    }
}
