//! The per-period messages of the view, built from a [`Record`]: `/joint_states` and
//! `/force_reference` (JSON, [`crate::topics::schemas`]) and when `/tf` and `/scene` are due.
//! The MCAP log, the ROS 2 bag and the live view take them from here, so they publish the
//! same values at the same times.

use serde::Serialize;
use softtouch_core::supervisor::Mode;
use softtouch_sim::{ArmModel, Record, ScenarioConfig, NJ};

use crate::topics::SCENE_RATE_HZ;

/// A record's log time: its simulated time [`Record::t`] in ns (negative times as 0).
pub fn log_time_ns(t: f64) -> u64 {
    (t * 1e9).round().max(0.0) as u64
}

/// Motor torque on the link side per ampere of current command, `K_T·R_g` (N·m/A), per
/// joint: what `/joint_states`' `effort` is, times `current_command`.
pub fn effort_per_amp(model: &ArmModel) -> [f64; NJ] {
    std::array::from_fn(|i| {
        let d = &model.joints[i].drive;
        d.torque_constant * d.gear_ratio
    })
}

/// `time` of a message: seconds and nanoseconds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Time {
    /// Whole seconds.
    pub sec: u64,
    /// Nanoseconds within the second, 0..1e9.
    pub nsec: u32,
}

impl Time {
    /// The time `ns` nanoseconds after zero.
    pub fn from_ns(ns: u64) -> Self {
        Time {
            sec: ns / 1_000_000_000,
            nsec: (ns % 1_000_000_000) as u32,
        }
    }
}

/// One joint of `/joint_states` (`foxglove.JointState`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct JointState<'a> {
    /// The URDF joint name.
    pub name: &'a str,
    /// True link angle, rad.
    pub position: f64,
    /// True link speed, rad/s.
    pub velocity: f64,
    /// Motor torque on the link side, `K_T·R_g·I_cmd`, N·m.
    pub effort: f64,
}

/// A `/joint_states` message (`foxglove.JointStates`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct JointStates<'a> {
    /// The record's simulated time.
    pub timestamp: Time,
    /// One per joint, base first.
    pub joints: [JointState<'a>; NJ],
}

/// A `/force_reference` message (`softtouch.ForceReference`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ForceReference {
    /// F_ref, N·m.
    pub force_ref: f64,
    /// F_th, N·m.
    pub switch_threshold: f64,
    /// The touching joint is in force mode.
    pub active: bool,
}

/// What the JSON messages need of the run: the joint names, the effort per ampere and the
/// force configuration. Built once per run; configuration only, no state.
#[derive(Clone, Debug)]
pub struct RunMessages {
    names: [String; NJ],
    effort_per_amp: [f64; NJ],
    force_ref: f64,
    threshold: f64,
    touch: usize,
}

impl RunMessages {
    /// For a run of `model` with `cfg`, touching with joint `touch`.
    pub fn new(model: &ArmModel, cfg: &ScenarioConfig, touch: usize) -> Self {
        RunMessages {
            names: std::array::from_fn(|i| model.joints[i].name.clone()),
            effort_per_amp: effort_per_amp(model),
            force_ref: cfg.force_ref,
            threshold: cfg.switch_threshold,
            touch,
        }
    }

    /// The URDF joint names, base first.
    pub fn names(&self) -> &[String; NJ] {
        &self.names
    }

    /// The touching joint's index.
    pub fn touch(&self) -> usize {
        self.touch
    }

    /// `/joint_states` for `r`.
    pub fn joint_states(&self, r: &Record) -> JointStates<'_> {
        JointStates {
            timestamp: Time::from_ns(log_time_ns(r.t)),
            joints: std::array::from_fn(|i| JointState {
                name: &self.names[i],
                position: r.link_angle[i],
                velocity: r.link_speed[i],
                effort: self.effort_per_amp[i] * r.current_command[i],
            }),
        }
    }

    /// `/force_reference` for `r`.
    pub fn force_reference(&self, r: &Record) -> ForceReference {
        ForceReference {
            force_ref: self.force_ref,
            switch_threshold: self.threshold,
            active: r.mode[self.touch] == Mode::Force.code(),
        }
    }
}

/// When `/tf` and `/scene` are due: at the first period, every
/// `1 / (SCENE_RATE_HZ · control_dt)`-th period after it, and at every period where contact
/// begins or ends (so the plate's colour and the arrow change at the right time).
#[derive(Clone, Debug)]
pub struct SceneSchedule {
    every: usize,
    since: usize,
    in_contact: Option<bool>,
}

impl SceneSchedule {
    /// For a control period of `control_dt` s.
    pub fn new(control_dt: f64) -> Self {
        SceneSchedule {
            every: ((1.0 / (SCENE_RATE_HZ * control_dt)).round() as usize).max(1),
            since: 0,
            in_contact: None,
        }
    }

    /// Whether the scene is due at `r`; call once per period, in order.
    pub fn due(&mut self, r: &Record) -> bool {
        let contact = r.contact_force > 0.0;
        let changed = self.in_contact != Some(contact);
        self.in_contact = Some(contact);
        let due = self.since == 0 || changed;
        self.since = (self.since + 1) % self.every;
        due
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(t: f64, contact_force: f64) -> Record {
        Record {
            t,
            contact_force,
            ..Record::default()
        }
    }

    #[test]
    fn scene_is_due_at_the_rate_and_at_contact_changes() {
        // 1 kHz control, 100 Hz scene: every 10th period, plus the periods where contact
        // begins (k = 13) and ends (k = 17).
        let mut s = SceneSchedule::new(1e-3);
        let due: Vec<usize> = (0..30)
            .filter(|&k| {
                let f = if (13..17).contains(&k) { 5.0 } else { 0.0 };
                s.due(&record(k as f64 * 1e-3, f))
            })
            .collect();
        assert_eq!(due, vec![0, 10, 13, 17, 20]);
    }

    #[test]
    fn log_time_rounds_to_the_nanosecond_and_clamps_below_zero() {
        assert_eq!(log_time_ns(1.25), 1_250_000_000);
        assert_eq!(log_time_ns(-1.0), 0);
        assert_eq!(Time::from_ns(3_000_000_007), Time { sec: 3, nsec: 7 });
    }
}
