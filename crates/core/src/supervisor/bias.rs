//! The online bias of the external-torque estimate (issue 12, item 2), configured by
//! [`super::OnlineBias`].
//!
//! In free space the true external torque is zero, so what `τ̂_ext` (eq. 5 or the momentum
//! observer) reads there is the error of the controller's model: a payload picked up since
//! the calibration, link masses known to 30 %, the gravity terms. Each joint's raw
//! estimate is low-passed,
//!
//! `y_k = y_{k-1} + w (τ̂_raw,k - y_{k-1})`, `w = T / (τ_b + T)`,
//!
//! and the bias `b` (N·m) follows `y` no faster than a model error can change:
//!
//! `b_k = clamp(b_{k-1} + clamp(y_k - b_{k-1}, ±G T Σ_j |ω̂_L,j|), ±limit)`.
//!
//! The controller acts on `τ̂_ext = τ̂_raw - b`. The rate bound `G` (`pose_gradient`,
//! N·m/rad) is physical: a model error (gravity, payload) is a function of the pose, so it
//! changes by at most `G` per radian the joints move; a contact on a surface of stiffness
//! `K_en` rises at `K_en |ω_L|`, so with `K_en > G` it outruns the bias and shows in
//! `y - b`. The bias is only valid near the pose where it stopped learning, and it is
//! frozen from there:
//! - for the first `3 τ_b` after the reset `b = y` (unbounded): the controller is reset in
//!   free space, as the joint observers already assume when they start with the model's
//!   static load, and a model error larger than the gates would otherwise stop its own
//!   learning;
//! - afterwards joint `i` pauses (and rolls back) while `|y_i - b_i| > deviation`: the
//!   estimate moves faster than a model error may, a contact may be starting;
//! - all joints pause (and roll back) while any joint has a contact onset captured (the
//!   corrected estimate past `onset_fraction |F_th|`), and stop for good (frozen until the
//!   reset) when any joint leaves position mode (the switch to force control, or a hold);
//! - a pause rolls back to the bias of `τ_b/2` to `τ_b` earlier (two snapshots, taken
//!   every `τ_b/2`): on a soft surface the push grows for tens of ms before a gate sees it.
//!
//! A joint paused by the deviation gate resumes when `y` comes back within `deviation` of
//! `b`; a model error that jumps by more than that after the warm-up (never seen in the
//! benchmark's approaches) is therefore not learnt: the safe side.
//!
//! No allocation: seven `N`-vectors, an `N`-array of flags and three counters.

use nalgebra::SVector;

use super::OnlineBias;
use crate::error::Error;
use crate::f64_exact::{self, Scale};
use crate::scalar::{as_f32, narrower_than_f64};
use crate::Real;

/// The online bias of an `N`-joint estimate: its gains and state.
#[derive(Clone, Copy, Debug)]
pub struct EstimateBias<T, const N: usize> {
    /// `T / (τ_b + T)`: the weight of a new sample.
    weight: T,
    /// Largest `|b|`, N·m.
    limit: T,
    /// `G T`: the largest change of `b` per sample per rad/s of joint speed, N·m·s/rad
    /// (infinite: no bound).
    step_gradient: T,
    /// The deviation gate `|y - b|`, N·m.
    deviation: T,
    /// Samples of unconditional learning after the reset (`3 τ_b / T`).
    warmup: u32,
    /// Samples since the reset (saturating at `warmup`).
    elapsed: u32,
    /// Frozen until the reset (a joint left position mode).
    frozen: bool,
    /// Learnt at the last sample (not paused by an onset, not frozen).
    learning: bool,
    /// Joint `i` is paused by the deviation gate.
    deviating: [bool; N],
    /// Samples between snapshots (`τ_b / 2T`, at least 1).
    period: u32,
    /// Samples since the last snapshot.
    since: u32,
    /// The bias at the last snapshot and at the one before, N·m.
    snapshot: SVector<T, N>,
    older: SVector<T, N>,
    /// `b`, N·m.
    bias: SVector<T, N>,
    /// `y`: the low-passed raw estimate, N·m.
    filtered: SVector<T, N>,
    /// This sample's raw estimate `τ̂_raw`, N·m.
    raw: SVector<T, N>,
}

impl<T: Real, const N: usize> EstimateBias<T, N> {
    /// The update of `cfg` at period `dt` (s), at zero bias. `cfg` as
    /// [`super::ControllerConfig::validate`] checks it (time constant in (0, 10] s,
    /// positive limit, pose gradient >= 0, positive deviation; the last three may be
    /// infinite).
    pub fn new(cfg: &OnlineBias<T>, dt: T) -> Result<Self, Error> {
        Self::check(cfg, dt)?;
        let (warmup, period) = Self::counts(cfg.time_constant, dt);
        Ok(Self::build(cfg, dt, warmup, period))
    }

    /// [`EstimateBias::new`] with its two sample counts computed beforehand
    /// ([`EstimateBias::counts`] of the same time constant and period;
    /// `ControllerDesigns::bias_counts`, made with the other designs, so
    /// that a firmware built from designs links none of this arithmetic): the same checks
    /// of `cfg` and `dt`, the same update.
    pub(crate) fn with_counts(
        cfg: &OnlineBias<T>,
        dt: T,
        warmup: u32,
        period: u32,
    ) -> Result<Self, Error> {
        Self::check(cfg, dt)?;
        Ok(Self::build(cfg, dt, warmup, period))
    }

    fn check(cfg: &OnlineBias<T>, dt: T) -> Result<(), Error> {
        cfg.validate()?;
        if !dt.is_finite() || dt <= T::zero() {
            return Err(Error::OutOfRange("config.dt"));
        }
        Ok(())
    }

    /// The warm-up and snapshot sample counts `3 τ_b / T + 0.5` and
    /// `max(1, 0.5 τ_b / T + 0.5)` (truncated) of time constant `tau` at period `dt`, as
    /// f64 computes them. Unchecked: for a `tau` and a `dt` that `new` accepts.
    pub(crate) fn counts(tau: T, dt: T) -> (u32, u32) {
        // at most 3e7 samples (10 s / 1 µs), well inside u32; as f64 computes them, on
        // f32 from the same bits with integer arithmetic (no f64 soft-float)
        let (warmup, period) = if narrower_than_f64::<T>() {
            let (tau, dt) = (as_f32(tau), as_f32(dt));
            (
                f64_exact::half_up_count(Scale::Three, tau, dt),
                f64_exact::half_up_count(Scale::Half, tau, dt),
            )
        } else {
            let (tau, dt64) = (tau.to_f64(), dt.to_f64());
            (
                (3.0 * tau / dt64 + 0.5) as u32,
                (0.5 * tau / dt64 + 0.5) as u32,
            )
        };
        (warmup, period.max(1))
    }

    fn build(cfg: &OnlineBias<T>, dt: T, warmup: u32, period: u32) -> Self {
        let step_gradient = if cfg.pose_gradient.is_finite() {
            cfg.pose_gradient * dt
        } else {
            cfg.pose_gradient
        };
        EstimateBias {
            weight: dt / (cfg.time_constant + dt),
            limit: cfg.limit,
            step_gradient,
            deviation: cfg.deviation,
            warmup,
            elapsed: 0,
            frozen: false,
            learning: true,
            deviating: [false; N],
            period,
            since: 0,
            snapshot: SVector::zeros(),
            older: SVector::zeros(),
            bias: SVector::zeros(),
            filtered: SVector::zeros(),
            raw: SVector::zeros(),
        }
    }

    /// Back to zero bias, learning again (the start of an approach).
    pub fn reset(&mut self) {
        self.bias = SVector::zeros();
        self.filtered = SVector::zeros();
        self.raw = SVector::zeros();
        self.elapsed = 0;
        self.frozen = false;
        self.learning = true;
        self.deviating = [false; N];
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

    /// True while joint `i` is paused by the deviation gate (`|y_i - b_i| > deviation`).
    pub fn is_deviating(&self, i: usize) -> bool {
        self.deviating[i]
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
    /// is out of position mode (force, hold), `speed` is `Σ_j |ω̂_L,j|` (rad/s, the joints'
    /// observed link speeds). Learns from the raw estimates, pauses or freezes as the
    /// module docs say. A non-finite raw estimate is not learnt; a non-finite speed
    /// learns nothing after the warm-up.
    pub fn update(&mut self, contact: bool, left_position: bool, speed: T) {
        let warm = self.elapsed < self.warmup;
        if warm {
            self.elapsed += 1;
        }
        if left_position {
            self.frozen = true;
        }
        if self.frozen {
            self.stop_learning();
            return;
        }
        for i in 0..N {
            let r = self.raw[i];
            if r.is_finite() {
                let y = self.filtered[i];
                self.filtered[i] = y + (r - y) * self.weight;
            }
        }
        if warm {
            self.learning = true;
            for i in 0..N {
                self.bias[i] = self.filtered[i].max(-self.limit).min(self.limit);
            }
            self.snapshot_step();
            return;
        }
        if contact {
            self.stop_learning();
            return;
        }
        self.learning = true;
        // `G T Σ|ω̂_L|`; an infinite G is no bound (also at zero speed), a NaN speed none.
        let step = if !self.step_gradient.is_finite() {
            self.step_gradient
        } else {
            let s = self.step_gradient * speed;
            if s.is_finite() {
                s
            } else {
                T::zero()
            }
        };
        for i in 0..N {
            let gap = self.filtered[i] - self.bias[i];
            if gap.abs() > self.deviation {
                if !self.deviating[i] {
                    // back to before the estimate began to run away
                    self.deviating[i] = true;
                    self.bias[i] = self.older[i];
                    self.snapshot[i] = self.older[i];
                }
                continue;
            }
            self.deviating[i] = false;
            let b = self.bias[i] + gap.max(-step).min(step);
            self.bias[i] = b.max(-self.limit).min(self.limit);
        }
        self.snapshot_step();
    }

    /// The snapshots of the bias, every `τ_b/2` while learning.
    fn snapshot_step(&mut self) {
        self.since += 1;
        if self.since >= self.period {
            self.since = 0;
            self.older = self.snapshot;
            self.snapshot = self.bias;
        }
    }

    /// A pause of every joint (an onset, or frozen): back to before the contact began, once.
    fn stop_learning(&mut self) {
        if self.learning {
            self.learning = false;
            self.bias = self.older;
            self.snapshot = self.older;
            self.since = 0;
        }
    }
}
