//! The impact at the physics rate: the touching joint's true contact torque at every physics
//! step, and the sensorless estimate at every control period, over a fixed window around the
//! first contact ([`IMPACT_LEAD`] before it to [`IMPACT_WINDOW`] after it), for the figures'
//! zoom on the touch. The 1 kHz log misses the impact peak, which lasts a few physics steps;
//! this trace holds it.
//!
//! Memory is fixed when the run starts (about `(lead + window) / physics_dt` samples) and
//! does not grow with the run's length: before the contact only the last `lead` seconds
//! (plus one control period) are kept; after the window nothing more is added.

use std::collections::VecDeque;

/// Time kept before the first contact, s.
pub const IMPACT_LEAD: f64 = 0.005;
/// Time kept after the first contact, s.
pub const IMPACT_WINDOW: f64 = 0.1;

/// Samples `(t, value)` of one rate: a ring of the last `lead` before the contact, then
/// everything up to `t0 + window`.
#[derive(Clone, Debug, Default, PartialEq)]
struct Window {
    samples: VecDeque<(f64, f64)>,
    /// Largest number of samples kept before the first contact is known.
    ring: usize,
}

impl Window {
    fn new(dt: f64, per_period: usize) -> Self {
        let ring = (IMPACT_LEAD / dt).ceil() as usize + per_period + 1;
        let after = (IMPACT_WINDOW / dt).ceil() as usize + 1;
        Window {
            samples: VecDeque::with_capacity(ring + after),
            ring,
        }
    }

    fn push(&mut self, t: f64, v: f64, first_contact: Option<f64>) {
        match first_contact {
            None => {
                if self.samples.len() == self.ring {
                    self.samples.pop_front();
                }
                self.samples.push_back((t, v));
            }
            Some(t0) if t <= t0 + IMPACT_WINDOW + 1e-12 => self.samples.push_back((t, v)),
            Some(_) => {}
        }
    }

    /// Drops what lies more than [`IMPACT_LEAD`] before `t0`.
    fn start(&mut self, t0: f64) {
        while self
            .samples
            .front()
            .is_some_and(|&(t, _)| t < t0 - IMPACT_LEAD - 1e-12)
        {
            self.samples.pop_front();
        }
    }

    fn split(&self) -> (Vec<f64>, Vec<f64>) {
        self.samples.iter().copied().unzip()
    }
}

/// Being filled during a run: [`ImpactRecorder::physics`] at every physics step,
/// [`ImpactRecorder::control`] at every control period, [`ImpactRecorder::contact`] once
/// the first contact is known.
#[derive(Clone, Debug)]
pub(crate) struct ImpactRecorder {
    physics: Window,
    control: Window,
    first_contact: Option<f64>,
}

impl ImpactRecorder {
    /// For a run of `physics_dt` steps, `per_period` of them per control period of
    /// `control_dt` (s).
    pub(crate) fn new(physics_dt: f64, control_dt: f64, per_period: usize) -> Self {
        ImpactRecorder {
            physics: Window::new(physics_dt, per_period),
            control: Window::new(control_dt, 1),
            first_contact: None,
        }
    }

    /// The true contact torque `torque` (N·m) evaluated at the state of time `t` (s).
    pub(crate) fn physics(&mut self, t: f64, torque: f64) {
        self.physics.push(t, torque, self.first_contact);
    }

    /// The estimate `estimate` (N·m) of the control period ending at `t` (s).
    pub(crate) fn control(&mut self, t: f64, estimate: f64) {
        self.control.push(t, estimate, self.first_contact);
    }

    /// The first contact was at `t0` (s); later calls are ignored.
    pub(crate) fn contact(&mut self, t0: f64) {
        if self.first_contact.is_none() {
            self.first_contact = Some(t0);
            self.physics.start(t0);
            self.control.start(t0);
        }
    }

    /// The trace so far (empty without contact).
    pub(crate) fn trace(&self) -> ImpactTrace {
        let Some(t0) = self.first_contact else {
            return ImpactTrace::default();
        };
        let (time, contact_torque) = self.physics.split();
        let (control_time, estimate) = self.control.split();
        ImpactTrace {
            first_contact_s: Some(t0),
            time,
            contact_torque,
            control_time,
            estimate,
        }
    }
}

/// The touching joint around the first contact, from [`IMPACT_LEAD`] before it to
/// [`IMPACT_WINDOW`] after it (or the end of the run). Torques N·m (negative while pushing),
/// times s. Empty (and `first_contact_s` `None`) for a run without contact.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ImpactTrace {
    /// Time of the first contact (the metric `first_contact_s`), s.
    pub first_contact_s: Option<f64>,
    /// Physics-step times: the state at which each `contact_torque` was evaluated, s.
    pub time: Vec<f64>,
    /// True contact torque at every physics step, N·m.
    pub contact_torque: Vec<f64>,
    /// Control-period times (the records' `time`), s.
    pub control_time: Vec<f64>,
    /// Sensorless estimate at every control period, N·m (the records'
    /// `est_external_torque`).
    pub estimate: Vec<f64>,
}

impl ImpactTrace {
    /// The largest `|contact_torque|` of the trace (N·m, its magnitude) and its time (s).
    pub fn peak(&self) -> Option<(f64, f64)> {
        self.time.iter().zip(&self.contact_torque).fold(
            None,
            |best: Option<(f64, f64)>, (&t, &f)| match best {
                Some((p, _)) if p >= f.abs() => best,
                _ => Some((f.abs(), t)),
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_the_lead_and_the_window_only() {
        let (dt, n) = (5e-4, 2);
        let mut r = ImpactRecorder::new(dt, 1e-3, n);
        let cap = r.physics.samples.capacity();
        let t0 = 3.0;
        // 10 s of physics steps, contact at 3 s, known at the end of its control period.
        for k in 0..20_000 {
            let t = k as f64 * dt;
            r.physics(t, if t >= t0 { -(t - t0) } else { 0.0 });
            if k % n == n - 1 {
                r.control((k + 1) as f64 * dt, 1.0);
                if t >= t0 {
                    r.contact(t0);
                }
            }
        }
        assert_eq!(r.physics.samples.capacity(), cap, "no growth");
        let tr = r.trace();
        assert_eq!(tr.first_contact_s, Some(t0));
        let (first, last) = (tr.time[0], *tr.time.last().unwrap());
        assert!((first - (t0 - IMPACT_LEAD)).abs() < 1e-9, "{first}");
        assert!((last - (t0 + IMPACT_WINDOW)).abs() < 1e-9, "{last}");
        assert_eq!(tr.time.len(), tr.contact_torque.len());
        let (p, tp) = tr.peak().unwrap();
        assert!((p - IMPACT_WINDOW).abs() < 1e-9 && (tp - last).abs() < 1e-12);
        assert!(tr.control_time[0] >= t0 - IMPACT_LEAD - 1e-12);
        assert!(*tr.control_time.last().unwrap() <= t0 + IMPACT_WINDOW + 1e-12);
    }

    #[test]
    fn empty_without_contact() {
        let mut r = ImpactRecorder::new(5e-4, 1e-3, 2);
        for k in 0..100 {
            r.physics(k as f64 * 5e-4, 0.0);
        }
        assert_eq!(r.trace(), ImpactTrace::default());
        assert_eq!(r.trace().peak(), None);
    }
}
