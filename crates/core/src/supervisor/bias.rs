//! The online bias of the external-torque estimate (issue 12, item 2), configured by
//! [`super::OnlineBias`].
//!
//! In free space the true external torque is zero, so what `τ̂_ext` (eq. 5 or the momentum
//! observer) reads there is the error of the controller's model: a payload picked up since
//! the calibration, link masses known to 30 %, the gravity terms. Each joint's raw
//! estimate is low-passed into a bias `b` (N·m),
//!
//! `b_k = clamp(b_{k-1} + w (τ̂_raw,k - b_{k-1}), ±limit)`, `w = T / (τ_b + T)`,
//!
//! and the controller acts on `τ̂_ext = τ̂_raw - b`. The bias follows the pose (the approach
//! changes it) with the low-pass's lag `τ_b`; it is only valid near the pose where it
//! stopped learning, and it is frozen from there:
//! - for the first `3 τ_b` after the reset it learns whatever the estimate reads (the
//!   controller is reset in free space, as the joint observers already assume when they
//!   start with the model's static load): a model error larger than the onset level
//!   would otherwise stop its own learning;
//! - afterwards learning pauses while any joint has a contact onset captured (the
//!   corrected estimate past `onset_fraction |F_th|`, which is also where the bias would
//!   start absorbing the contact), and stops for good (frozen until the reset) when any
//!   joint leaves position mode (the switch to force control, or a hold);
//! - when it stops learning it rolls back to the bias of `τ_b/2` to `τ_b` earlier (two
//!   snapshots, taken every `τ_b/2`): on a soft surface the push grows for tens of ms
//!   before it reaches the onset level, and the low-pass would otherwise have learnt part
//!   of it.
//!
//! No allocation: five `N`-vectors and three counters.

use nalgebra::SVector;

use super::OnlineBias;
use crate::error::Error;
use crate::Real;

/// The online bias of an `N`-joint estimate: its gains and state.
#[derive(Clone, Copy, Debug)]
pub struct EstimateBias<T, const N: usize> {
    /// `T / (τ_b + T)`: the weight of a new sample.
    weight: T,
    /// Largest `|b|`, N·m.
    limit: T,
    /// Samples of unconditional learning after the reset (`3 τ_b / T`).
    warmup: u32,
    /// Samples since the reset (saturating at `warmup`).
    elapsed: u32,
    /// Frozen until the reset (a joint left position mode).
    frozen: bool,
    /// Learnt at the last sample (not paused, not frozen).
    learning: bool,
    /// Samples between snapshots (`τ_b / 2T`, at least 1).
    period: u32,
    /// Samples since the last snapshot.
    since: u32,
    /// The bias at the last snapshot and at the one before, N·m.
    snapshot: SVector<T, N>,
    older: SVector<T, N>,
    /// `b`, N·m.
    bias: SVector<T, N>,
    /// This sample's raw estimate `τ̂_raw`, N·m.
    raw: SVector<T, N>,
}

impl<T: Real, const N: usize> EstimateBias<T, N> {
    /// The update of `cfg` at period `dt` (s), at zero bias. `cfg` as
    /// [`super::ControllerConfig::validate`] checks it (time constant in (0, 10] s,
    /// positive limit).
    pub fn new(cfg: &OnlineBias<T>, dt: T) -> Result<Self, Error> {
        let tau = cfg.time_constant.to_f64();
        if !tau.is_finite() || tau <= 0.0 || tau > 10.0 {
            return Err(Error::OutOfRange("config.online_bias.time_constant"));
        }
        let limit = cfg.limit.to_f64();
        if limit.is_nan() || limit <= 0.0 {
            return Err(Error::OutOfRange("config.online_bias.limit"));
        }
        let dt64 = dt.to_f64();
        if !dt64.is_finite() || dt64 <= 0.0 {
            return Err(Error::OutOfRange("config.dt"));
        }
        // at most 3e7 samples (10 s / 1 µs), well inside u32
        let warmup = (3.0 * tau / dt64 + 0.5) as u32;
        let period = ((0.5 * tau / dt64 + 0.5) as u32).max(1);
        Ok(EstimateBias {
            weight: dt / (cfg.time_constant + dt),
            limit: cfg.limit,
            warmup,
            elapsed: 0,
            frozen: false,
            learning: true,
            period,
            since: 0,
            snapshot: SVector::zeros(),
            older: SVector::zeros(),
            bias: SVector::zeros(),
            raw: SVector::zeros(),
        })
    }

    /// Back to zero bias, learning again (the start of an approach).
    pub fn reset(&mut self) {
        self.bias = SVector::zeros();
        self.raw = SVector::zeros();
        self.elapsed = 0;
        self.frozen = false;
        self.learning = true;
        self.since = 0;
        self.snapshot = SVector::zeros();
        self.older = SVector::zeros();
    }

    /// The bias `b` per joint, N·m.
    pub fn bias(&self) -> &SVector<T, N> {
        &self.bias
    }

    /// True once frozen (a joint left position mode since the reset).
    pub fn is_frozen(&self) -> bool {
        self.frozen
    }

    /// Joint `i`'s raw estimate of this sample (kept for [`EstimateBias::update`]) less the
    /// bias: the estimate the controller acts on, N·m.
    #[inline(always)]
    pub fn correct(&mut self, i: usize, raw: T) -> T {
        self.raw[i] = raw;
        raw - self.bias[i]
    }

    /// The end of a sample, after every joint's [`EstimateBias::correct`]: `contact` is
    /// true while any joint has a contact onset captured, `left_position` when any joint
    /// is out of position mode (force, hold). Learns from the raw estimates, pauses or
    /// freezes as the module docs say. A non-finite raw estimate is not learnt.
    pub fn update(&mut self, contact: bool, left_position: bool) {
        let warm = self.elapsed < self.warmup;
        if warm {
            self.elapsed += 1;
        }
        if left_position {
            self.frozen = true;
        }
        if self.frozen || (contact && !warm) {
            if self.learning {
                // back to before the contact began
                self.learning = false;
                self.bias = self.older;
                self.snapshot = self.older;
                self.since = 0;
            }
            return;
        }
        self.learning = true;
        for i in 0..N {
            let r = self.raw[i];
            if r.is_finite() {
                let b = self.bias[i] + (r - self.bias[i]) * self.weight;
                self.bias[i] = b.max(-self.limit).min(self.limit);
            }
        }
        self.since += 1;
        if self.since >= self.period {
            self.since = 0;
            self.older = self.snapshot;
            self.snapshot = self.bias;
        }
    }
}
