//! The touch benchmark's metrics, for the touching joint: from events the sim tracks at
//! the physics rate ([`TouchEvents`], from [`crate::sim::ContactStats`]) and from the 1 kHz
//! log of the true contact torque `F` (N·m, negative while pushing) and its sensorless
//! estimate. Log sample `k` (0-based) is at time `(k + 1) dt`: the end of control period `k`.
//!
//! - `first_contact_s`: time of the first physics step with a contact force, s;
//! - `switch_s`: time the touching joint's controller first ran in force mode, s;
//! - `peak_ratio`: largest `|F|` over every physics step of the whole run, over |F_ref|
//!   (the 1 kHz log misses short peaks: on a 1e6 N·m/rad surface it shows about half);
//! - `floor_ratio`: the impact floor over |F_ref| (`None` in free space), see below;
//! - `separations`: losses of contact after first contact (the contact force exactly zero
//!   for at least one physics step), each counted once; `separated_s` their total time, s;
//! - `separations_after_switch`: those that start after `switch_s` (`None` without a
//!   switch);
//! - `zero_force_s`: time after first contact with `|F|` under 10 % of |F_ref| (log), s;
//! - `settle_s`: from first contact until `F` stays within 5 % of F_ref to the end of the
//!   run (log), s (`None` if it is outside at the last sample);
//! - `steady_err_ratio`: `|mean(F) − F_ref| / |F_ref|` over the last 1 s;
//! - `ripple_ratio`: RMS of `F − mean(F)` over the last 1 s, over |F_ref|;
//! - `est_rms_contact_ratio`: RMS of (estimate − F) over |F_ref| from 50 ms after first
//!   contact to the end; `est_rms_steady_ratio`: the same over the last 2 s.
//!
//! Windows never reach back before first contact. Without contact every metric but
//! `floor_ratio` (and `switch_s`, if a false switch happened) is `None`.
//!
//! # The impact floor
//! A sensorless controller learns of the contact when its estimate passes `F_th`, at best
//! one control period plus the sensor delay after the true torque has; until then the
//! joint is passive; from then on the best it can do against the peak is to pull the motor
//! back with all the drive's torque. The floor is the largest contact torque of the linear
//! two-inertia joint (motor inertia `J_M R_g²` on the link side, joint spring `K_S` with
//! damping `D_S`, link inertia `J_L` with the other joints free, the surface's contact spring-damper and plate mapped
//! to the joint by the lever `L`), passive over that blind interval (both inertias moving at
//! the approach speed at first contact, the motor torque unchanged) and retracting at the
//! drive's current limit after it, over the whole contact: the link's momentum behind the
//! joint spring keeps the force rising after the reaction, whatever the motor does
//! ([`crate::impact::PassiveImpact`], integrated with RK4 at 1 µs). It replaces
//! `v sqrt(K_en J_L)`, which is the floor only for a contact much faster than the joint's
//! resonance and without surface damping: it is above the true impact when the contact is
//! slower than the joint (the rotor then takes part, up to `v sqrt(K_en (J_L + J_M R_g²))`),
//! and it ignores the instant `D_en v` of a damped contact. Until the retract was counted,
//! the floor stopped at the reaction ([`crate::impact::PassiveImpact::force_at_reaction`]),
//! a bound no controller could reach on stiff surfaces. Assumptions: constant approach
//! speed, linear contact (unilateral, with the crushable surface's yield law), gravity
//! balanced, no reaction of any controller within the blind interval and the drive's whole
//! torque at once after it (the estimate's own lag and the current loop's are not counted,
//! so the floor is a lower bound).

use serde::Serialize;

/// The metrics of one run (see the module docs). Ratios are over |F_ref|, times in s.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Metrics {
    /// Time of first contact (physics rate), s.
    pub first_contact_s: Option<f64>,
    /// Time of the switch to force mode, s.
    pub switch_s: Option<f64>,
    /// Peak |contact torque| over the whole run (physics rate) over |F_ref|.
    pub peak_ratio: Option<f64>,
    /// Impact floor over |F_ref|.
    pub floor_ratio: Option<f64>,
    /// Losses of contact after first contact (physics rate).
    pub separations: Option<u32>,
    /// Total time without contact after first contact, s.
    pub separated_s: Option<f64>,
    /// Losses of contact that start after the switch to force mode.
    pub separations_after_switch: Option<u32>,
    /// Time near zero force (under 10 % of |F_ref|) after first contact, s.
    pub zero_force_s: Option<f64>,
    /// Settling time (within 5 %) from first contact, s.
    pub settle_s: Option<f64>,
    /// |mean force - F_ref| over |F_ref| (last 1 s).
    pub steady_err_ratio: Option<f64>,
    /// RMS ripple of the force about its mean over |F_ref| (last 1 s).
    pub ripple_ratio: Option<f64>,
    /// RMS estimate error over |F_ref| from 50 ms after first contact to the end.
    pub est_rms_contact_ratio: Option<f64>,
    /// RMS estimate error over |F_ref| (last 2 s).
    pub est_rms_steady_ratio: Option<f64>,
}

/// What the sim and the scenario tracked at the physics rate for the touching joint.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TouchEvents {
    /// Largest |contact torque| over every physics step, N·m.
    pub peak_contact_torque: f64,
    /// Time of first contact, s (`None`: never touched).
    pub first_contact_s: Option<f64>,
    /// Losses of contact after first contact.
    pub separations: u32,
    /// Time without contact after first contact, s.
    pub separated_s: f64,
    /// Time of the switch to force mode, s, and the number of separations then.
    pub switch: Option<(f64, u32)>,
}

fn rms(v: impl Iterator<Item = f64>) -> Option<f64> {
    let (mut n, mut s) = (0usize, 0.0);
    for x in v {
        n += 1;
        s += x * x;
    }
    (n > 0).then(|| (s / n as f64).sqrt())
}

/// Computes [`Metrics`] from the log of the contact torque and its estimate (same length,
/// sample `k` at `(k + 1) dt`, `dt` in s), `F_ref` (N·m), the impact floor (N·m) and the
/// physics-rate events.
pub fn touch_metrics(
    contact: &[f64],
    estimate: &[f64],
    dt: f64,
    f_ref: f64,
    floor: Option<f64>,
    events: &TouchEvents,
) -> Metrics {
    let fr = f_ref.abs();
    let mut m = Metrics {
        floor_ratio: floor.map(|f| f / fr),
        switch_s: events.switch.map(|s| s.0),
        ..Default::default()
    };
    let Some(t0) = events.first_contact_s else {
        return m;
    };
    let n = contact.len().min(estimate.len());
    let time = |k: usize| (k + 1) as f64 * dt;
    m.first_contact_s = Some(t0);
    m.peak_ratio = Some(events.peak_contact_torque / fr);
    m.separations = Some(events.separations);
    m.separated_s = Some(events.separated_s);
    m.separations_after_switch = events.switch.map(|(_, s)| events.separations - s);
    // First log sample at or after first contact.
    let first = (0..n).find(|&k| time(k) >= t0 - 1e-12).unwrap_or(n);
    let after = &contact[first..n];
    m.zero_force_s = Some(after.iter().filter(|c| c.abs() < 0.1 * fr).count() as f64 * dt);
    let outside = |c: &f64| (c - f_ref).abs() > 0.05 * fr;
    m.settle_s = match contact[..n].iter().rposition(outside) {
        Some(k) if k + 1 == n => None,
        Some(k) => Some((time(k + 1) - t0).max(0.0)),
        None => Some(0.0),
    };
    let tail = |seconds: f64| {
        let len = ((seconds / dt).round() as usize).max(1).min(n - first);
        n - len
    };
    if first < n {
        let s = tail(1.0);
        let w = &contact[s..n];
        let mean = w.iter().sum::<f64>() / w.len() as f64;
        m.steady_err_ratio = Some((mean - f_ref).abs() / fr);
        m.ripple_ratio = rms(w.iter().map(|c| c - mean)).map(|r| r / fr);
        let s = tail(2.0);
        m.est_rms_steady_ratio = rms((s..n).map(|k| estimate[k] - contact[k])).map(|r| r / fr);
    }
    let settled = (0..n).find(|&k| time(k) >= t0 + 0.05 - 1e-12).unwrap_or(n);
    m.est_rms_contact_ratio = rms((settled..n).map(|k| estimate[k] - contact[k])).map(|r| r / fr);
    m
}

/// [`touch_metrics`] computed while the run goes, in memory that does not grow with the
/// run's length: running counts and sums, and the last 1 s and 2 s of samples (ring
/// buffers of `round(1 / dt)` and `round(2 / dt)` samples). Pushing the same samples gives
/// exactly (bit for bit) the metrics [`touch_metrics`] computes from the whole log: the sums
/// are taken in the same order.
///
/// Classifying a sample (before or after first contact) needs the first-contact time,
/// which the sim reports after the control period in which it happened; it can be the
/// end time of the period before. So each sample is classified one push late, when the
/// first-contact time known after the next period is given.
#[derive(Clone, Debug)]
pub struct StreamingMetrics {
    dt: f64,
    f_ref: f64,
    /// Samples pushed and classified.
    n: usize,
    /// The sample waiting for classification: `(contact, estimate)`.
    pending: Option<(f64, f64)>,
    /// Index of the first sample at or after first contact.
    first: Option<usize>,
    /// Index of the last sample outside the 5 % band (any time).
    last_outside: Option<usize>,
    /// Samples after first contact under 10 % of |F_ref|.
    zero_force: usize,
    /// Sum and count of `(estimate - contact)²` from 50 ms after first contact.
    est_sq_contact: f64,
    est_n_contact: usize,
    /// The last `round(1 / dt)` contact samples, oldest first from `head1`.
    win1: Window,
    /// The last `round(2 / dt)` `(contact, estimate)` samples.
    win2: Window,
}

/// A ring buffer of the last `cap` samples `(contact, estimate)`.
#[derive(Clone, Debug)]
struct Window {
    cap: usize,
    buf: Vec<(f64, f64)>,
    head: usize,
}

impl Window {
    fn new(cap: usize) -> Self {
        Window {
            cap,
            buf: Vec::with_capacity(cap.min(1 << 16)),
            head: 0,
        }
    }
    fn push(&mut self, v: (f64, f64)) {
        if self.buf.len() < self.cap {
            self.buf.push(v);
        } else {
            self.buf[self.head] = v;
            self.head = (self.head + 1) % self.cap;
        }
    }
    /// The last `len` samples, oldest first.
    fn last(&self, len: usize) -> impl Iterator<Item = (f64, f64)> + '_ {
        let n = self.buf.len();
        let skip = n - len.min(n);
        (skip..n).map(move |k| self.buf[(self.head + k) % n.max(1)])
    }
}

impl StreamingMetrics {
    /// An empty accumulator for control period `dt` (s) and `F_ref` (N·m).
    pub fn new(dt: f64, f_ref: f64) -> Self {
        let len = |s: f64| ((s / dt).round() as usize).max(1);
        StreamingMetrics {
            dt,
            f_ref,
            n: 0,
            pending: None,
            first: None,
            last_outside: None,
            zero_force: 0,
            est_sq_contact: 0.0,
            est_n_contact: 0,
            win1: Window::new(len(1.0)),
            win2: Window::new(len(2.0)),
        }
    }

    /// Adds the next log sample (contact torque and estimate, N·m) with the first-contact
    /// time known after its control period (s).
    pub fn push(&mut self, contact: f64, estimate: f64, first_contact_s: Option<f64>) {
        if let Some(p) = self.pending.take() {
            self.classify(p, first_contact_s);
        }
        self.pending = Some((contact, estimate));
    }

    fn classify(&mut self, (c, e): (f64, f64), t0: Option<f64>) {
        let k = self.n;
        let time = (k + 1) as f64 * self.dt;
        let fr = self.f_ref.abs();
        if (c - self.f_ref).abs() > 0.05 * fr {
            self.last_outside = Some(k);
        }
        if let Some(t0) = t0 {
            if time >= t0 - 1e-12 {
                self.first.get_or_insert(k);
                if c.abs() < 0.1 * fr {
                    self.zero_force += 1;
                }
            }
            if time >= t0 + 0.05 - 1e-12 {
                let d = e - c;
                self.est_sq_contact += d * d;
                self.est_n_contact += 1;
            }
        }
        self.win1.push((c, e));
        self.win2.push((c, e));
        self.n += 1;
    }

    /// The metrics of the samples pushed so far, with the physics-rate events and the
    /// impact floor (N·m), as [`touch_metrics`] gives them.
    pub fn metrics(&self, floor: Option<f64>, events: &TouchEvents) -> Metrics {
        let mut s = self.clone();
        if let Some(p) = s.pending.take() {
            s.classify(p, events.first_contact_s);
        }
        s.finish(floor, events)
    }

    fn finish(&self, floor: Option<f64>, events: &TouchEvents) -> Metrics {
        let (dt, f_ref) = (self.dt, self.f_ref);
        let fr = f_ref.abs();
        let mut m = Metrics {
            floor_ratio: floor.map(|f| f / fr),
            switch_s: events.switch.map(|s| s.0),
            ..Default::default()
        };
        let Some(t0) = events.first_contact_s else {
            return m;
        };
        let n = self.n;
        let time = |k: usize| (k + 1) as f64 * dt;
        m.first_contact_s = Some(t0);
        m.peak_ratio = Some(events.peak_contact_torque / fr);
        m.separations = Some(events.separations);
        m.separated_s = Some(events.separated_s);
        m.separations_after_switch = events.switch.map(|(_, s)| events.separations - s);
        let first = self.first.unwrap_or(n);
        m.zero_force_s = Some(self.zero_force as f64 * dt);
        m.settle_s = match self.last_outside {
            Some(k) if k + 1 == n => None,
            Some(k) => Some((time(k + 1) - t0).max(0.0)),
            None => Some(0.0),
        };
        let tail = |seconds: f64| ((seconds / dt).round() as usize).max(1).min(n - first);
        if first < n {
            let len = tail(1.0);
            let mean = self.win1.last(len).map(|x| x.0).sum::<f64>() / len as f64;
            m.steady_err_ratio = Some((mean - f_ref).abs() / fr);
            m.ripple_ratio = rms(self.win1.last(len).map(|x| x.0 - mean)).map(|r| r / fr);
            let len = tail(2.0);
            m.est_rms_steady_ratio = rms(self.win2.last(len).map(|x| x.1 - x.0)).map(|r| r / fr);
        }
        m.est_rms_contact_ratio = (self.est_n_contact > 0)
            .then(|| (self.est_sq_contact / self.est_n_contact as f64).sqrt() / fr);
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The streaming metrics of `c`, `e`, with first contact reported from the period in
    /// which it happens on.
    fn streamed(
        c: &[f64],
        e: &[f64],
        dt: f64,
        f_ref: f64,
        floor: Option<f64>,
        ev: &TouchEvents,
    ) -> Metrics {
        let mut s = StreamingMetrics::new(dt, f_ref);
        for k in 0..c.len() {
            let known = ev.first_contact_s.filter(|t0| *t0 <= (k + 1) as f64 * dt);
            s.push(c[k], e[k], known);
        }
        s.metrics(floor, ev)
    }

    #[test]
    fn streaming_equals_batch() {
        let dt = 1e-3;
        let mut c = vec![0.0; 1000];
        c.extend(std::iter::repeat_n(-60.0, 20));
        c.extend(std::iter::repeat_n(0.0, 50));
        c.extend((0..4000).map(|k| -20.0 + 0.7 * ((k as f64) * 0.37).sin()));
        let e: Vec<f64> = c
            .iter()
            .enumerate()
            .map(|(k, v)| v + 0.3 * ((k as f64) * 1.3).cos())
            .collect();
        // First contact exactly at a sample time, between samples, and never; short runs
        // (windows clipped to the samples after first contact).
        for t0 in [Some(1.0), Some(1.0005), Some(0.9999999999999), None] {
            let ev = TouchEvents {
                peak_contact_torque: 75.0,
                first_contact_s: t0,
                separations: 3,
                separated_s: 0.05,
                switch: Some((1.002, 1)),
            };
            for len in [c.len(), 1001, 1030, 1500, 3000] {
                let a = touch_metrics(&c[..len], &e[..len], dt, -20.0, Some(30.0), &ev);
                let b = streamed(&c[..len], &e[..len], dt, -20.0, Some(30.0), &ev);
                assert_eq!(a, b, "t0 {t0:?} len {len}");
            }
        }
    }

    #[test]
    fn metrics_of_a_synthetic_touch() {
        let dt = 1e-3;
        // 1 s free (samples at 1 ms ... 1 s), a 60 N·m spike for 20 ms, 50 ms off the
        // surface, then -19.6 and -20.6 alternating (mean -20.1, ripple 0.5).
        let mut c = vec![0.0; 1000];
        c.extend(std::iter::repeat_n(-60.0, 20));
        c.extend(std::iter::repeat_n(0.0, 50));
        c.extend((0..4000).map(|k| if k % 2 == 0 { -19.6 } else { -20.6 }));
        let e = c.iter().map(|v| v + 0.2).collect::<Vec<_>>();
        let ev = TouchEvents {
            peak_contact_torque: 75.0,
            first_contact_s: Some(1.0005),
            separations: 3,
            separated_s: 0.0512,
            switch: Some((1.002, 1)),
        };
        let m = touch_metrics(&c, &e, dt, -20.0, Some(30.0), &ev);
        assert_eq!(m.first_contact_s, Some(1.0005));
        assert_eq!(m.switch_s, Some(1.002));
        // The physics-rate peak, not the log's 60.
        assert_eq!(m.peak_ratio, Some(3.75));
        assert_eq!(m.separations, Some(3));
        assert_eq!(m.separated_s, Some(0.0512));
        assert_eq!(m.separations_after_switch, Some(2));
        assert!((m.zero_force_s.unwrap() - 0.05).abs() < 1e-9);
        // The last sample outside the band is the last 0 at t = 1.070 s; from the next
        // sample (1.071 s) on it is within 5 %.
        assert!((m.settle_s.unwrap() - (1.071 - 1.0005)).abs() < 1e-9);
        assert!((m.steady_err_ratio.unwrap() - 0.005).abs() < 1e-9);
        assert!((m.ripple_ratio.unwrap() - 0.025).abs() < 1e-9);
        assert!((m.est_rms_steady_ratio.unwrap() - 0.01).abs() < 1e-9);
        assert!((m.est_rms_contact_ratio.unwrap() - 0.01).abs() < 1e-9);
        assert_eq!(m.floor_ratio, Some(1.5));
        let none = touch_metrics(
            &[0.0; 100],
            &[0.0; 100],
            dt,
            -20.0,
            None,
            &TouchEvents::default(),
        );
        assert_eq!(none.peak_ratio, None);
        assert_eq!(none.separations, None);
    }

    #[test]
    fn never_settles_and_estimate_windows() {
        let dt = 1e-3;
        // Touches at 0.5 s and stays at -10: never within 5 % of -20.
        let mut c = vec![0.0; 500];
        c.extend(std::iter::repeat_n(-10.0, 2600));
        // The estimate is 2 off for the first 100 ms of contact, exact afterwards.
        let e: Vec<f64> = c
            .iter()
            .enumerate()
            .map(|(k, v)| if (500..600).contains(&k) { v + 2.0 } else { *v })
            .collect();
        let ev = TouchEvents {
            peak_contact_torque: 10.0,
            first_contact_s: Some(0.5),
            ..Default::default()
        };
        let m = touch_metrics(&c, &e, dt, -20.0, None, &ev);
        assert_eq!(m.settle_s, None);
        assert_eq!(m.switch_s, None);
        assert_eq!(m.separations_after_switch, None);
        assert!((m.steady_err_ratio.unwrap() - 0.5).abs() < 1e-12);
        assert_eq!(m.ripple_ratio, Some(0.0));
        assert_eq!(m.est_rms_steady_ratio, Some(0.0));
        // 50 ms after contact the window starts at sample 549 (t = 0.55 s): 51 samples of
        // error 2 out of 2551.
        let want = (51.0 * 4.0 / 2551.0f64).sqrt() / 20.0;
        assert!(
            (m.est_rms_contact_ratio.unwrap() - want).abs() < 1e-12,
            "{m:?}"
        );
    }
}
