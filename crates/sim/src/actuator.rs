//! The current loop of one servo amplifier.
//!
//! A first-order lag `dI/dt = ω_c (sat(I_cmd) − I)` with pole `ω_c` (rad/s, the drive file's
//! `current_bandwidth_hz` × 2π, default 2π·500 rad/s) and the command saturated at
//! `±current_limit` (A). Discretised exactly for a command held over the step (zero-order
//! hold): `I ← I + (1 − e^{−ω_c dt}) (sat(I_cmd) − I)`, so it is stable and exact at any
//! step.

/// State of one current loop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CurrentLoop {
    /// Pole (bandwidth), rad/s.
    pub bandwidth: f64,
    /// Saturation of the command, A.
    pub limit: f64,
    /// Actual motor current, A.
    pub current: f64,
    /// `(ω_c, dt, 1 − e^{−ω_c dt})` of the last step: the coefficient changes only with the
    /// configuration, so it is computed again only when `bandwidth` or `dt` does.
    gain: (f64, f64, f64),
}

impl CurrentLoop {
    /// A loop with bandwidth `bandwidth` (rad/s) and saturation `limit` (A), at current `current` (A).
    pub fn new(bandwidth: f64, limit: f64, current: f64) -> Self {
        CurrentLoop {
            bandwidth,
            limit,
            current,
            gain: (f64::NAN, f64::NAN, 0.0),
        }
    }

    /// Advances by `dt` (s) with the command `command` (A) held; returns the new current, A.
    pub fn step(&mut self, command: f64, dt: f64) -> f64 {
        let c = if command.is_nan() {
            0.0
        } else {
            command.clamp(-self.limit, self.limit)
        };
        if (self.gain.0, self.gain.1) != (self.bandwidth, dt) {
            self.gain = (self.bandwidth, dt, 1.0 - (-self.bandwidth * dt).exp());
        }
        self.current += self.gain.2 * (c - self.current);
        self.current
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lag_reaches_63_percent_after_one_time_constant_and_saturates() {
        let w = 2.0 * std::f64::consts::PI * 500.0;
        let mut l = CurrentLoop::new(w, 5.0, 0.0);
        let dt = 1e-5;
        let n = (1.0 / w / dt).round() as usize;
        for _ in 0..n {
            l.step(2.0, dt);
        }
        let expect = 2.0 * (1.0 - (-(n as f64) * dt * w).exp());
        assert!((l.current - expect).abs() < 1e-12);
        for _ in 0..10_000 {
            l.step(100.0, dt);
        }
        assert!((l.current - 5.0).abs() < 1e-9);
    }
}
