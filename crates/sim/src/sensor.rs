//! What the controller measures: quantised, delayed motor angles and noisy currents.
//!
//! Every sample is computed at the end of a control period from the true state, then held
//! back `delay_samples` control periods (default one) before [`crate::Sim::step`] returns
//! it. The noise comes from a ChaCha8 generator seeded by [`crate::SimOptions::seed`]:
//! the same seed gives the same sensor stream, bit for bit.

use std::collections::VecDeque;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::model::NJ;

/// Sensor model settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorOptions {
    /// Encoder resolution on the motor shaft, counts per revolution (default 2¹⁷ = 131072,
    /// a common absolute servo encoder). The angle is floored to a count: `θ = 2π⌊θ/q⌋/N`
    /// read as counts × (2π / N). `0` disables quantisation.
    pub encoder_counts: u64,
    /// Current measurement noise, Gaussian, A rms (default 0.01 A, about 0.1 % of the
    /// current range, typical of a 12-bit shunt ADC). `0` disables it.
    pub current_noise_rms: f64,
    /// Delay of every measurement, control periods (default 1).
    pub delay_samples: usize,
}

impl Default for SensorOptions {
    fn default() -> Self {
        SensorOptions {
            encoder_counts: 1 << 17,
            current_noise_rms: 0.01,
            delay_samples: 1,
        }
    }
}

/// One control sample of measurements.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sensors {
    /// Motor shaft angles, rad (motor side: link angle × gear ratio plus torsion), quantised
    /// and delayed.
    pub motor_angle: [f64; NJ],
    /// Measured motor currents, A (actual current plus noise, delayed).
    pub current: [f64; NJ],
}

/// The sensor pipeline: quantiser, noise, delay line.
#[derive(Clone, Debug)]
pub(crate) struct SensorModel {
    opts: SensorOptions,
    rng: ChaCha8Rng,
    line: VecDeque<Sensors>,
}

impl SensorModel {
    pub(crate) fn new(opts: SensorOptions, seed: u64) -> Self {
        SensorModel {
            opts,
            rng: ChaCha8Rng::seed_from_u64(seed),
            line: VecDeque::with_capacity(opts.delay_samples + 1),
        }
    }

    /// Fills the delay line with samples of a state (at start or after a reset).
    pub(crate) fn prime(&mut self, motor_angle: &[f64; NJ], current: &[f64; NJ]) {
        self.line.clear();
        for _ in 0..self.opts.delay_samples {
            let s = self.sample(motor_angle, current);
            self.line.push_back(s);
        }
    }

    fn gauss(&mut self) -> f64 {
        // Box–Muller; u1 in (0, 1].
        let u1: f64 = 1.0 - self.rng.random::<f64>();
        let u2: f64 = self.rng.random::<f64>();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }

    fn sample(&mut self, motor_angle: &[f64; NJ], current: &[f64; NJ]) -> Sensors {
        let n = self.opts.encoder_counts;
        let q = if n > 0 {
            2.0 * std::f64::consts::PI / n as f64
        } else {
            0.0
        };
        let motor_angle = std::array::from_fn(|i| {
            if q > 0.0 {
                (motor_angle[i] / q).floor() * q
            } else {
                motor_angle[i]
            }
        });
        let sigma = self.opts.current_noise_rms;
        let mut cur = *current;
        if sigma > 0.0 {
            for c in cur.iter_mut() {
                *c += sigma * self.gauss();
            }
        }
        Sensors {
            motor_angle,
            current: cur,
        }
    }

    /// Takes a fresh sample of the true state and returns the one due now.
    pub(crate) fn measure(&mut self, motor_angle: &[f64; NJ], current: &[f64; NJ]) -> Sensors {
        let s = self.sample(motor_angle, current);
        self.line.push_back(s);
        self.line
            .pop_front()
            .expect("the line holds at least the new sample")
    }
}
