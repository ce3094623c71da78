//! What a run records: one [`Record`] per control period, and the finished [`ScenarioResult`].

use serde::Serialize;

use crate::metrics::Metrics;
use crate::model::NJ;

use super::config::ScenarioConfig;
use super::impact_trace::ImpactTrace;

/// Whether a [`Scenario`] keeps every [`Record`] (for [`Scenario::records`] and
/// [`ScenarioResult::records`]) or only what the metrics need.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Records {
    /// Keep one [`Record`] per control period: memory grows with the run's length (about
    /// 350 bytes per period).
    #[default]
    Keep,
    /// Keep only the last record and the metrics' running state (a few MB at most, for
    /// the last 2 s of samples at the smallest `control_dt`): memory does not grow with the
    /// run's length. For callers that stream each record elsewhere (the CLI's log).
    Stream,
}

/// One control period of a run: the truth, the sensors, and what the controller did.
/// Angles rad, speeds rad/s, torques N·m, currents A; `[f64; 3]` per joint.
///
/// The serde field names are the log's and Python's channel names: [`crate::schema`]
/// derives the channel list (and everything built from it) from this struct's
/// `Serialize`, so a field added here appears in the MCAP log, the Python result and the
/// docs' schema; give it a unit and a description in [`crate::schema::describe`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Record {
    /// Simulated time at the end of the period, s (channel `time`).
    #[serde(rename = "time")]
    pub t: f64,
    /// True link angles.
    pub link_angle: [f64; NJ],
    /// True link speeds.
    pub link_speed: [f64; NJ],
    /// True motor angles (motor side).
    pub motor_angle: [f64; NJ],
    /// Measured motor angles (quantised, delayed) the controller saw.
    pub measured_motor_angle: [f64; NJ],
    /// Measured currents the controller saw.
    pub measured_current: [f64; NJ],
    /// Current commands.
    pub current_command: [f64; NJ],
    /// Position reference.
    pub reference: [f64; NJ],
    /// Observer's load angles.
    pub est_link_angle: [f64; NJ],
    /// Observer's load speeds.
    pub est_link_speed: [f64; NJ],
    /// Sensorless external torque, N·m (eq. 5, or the momentum observer: `estimator`).
    pub est_external_torque: [f64; NJ],
    /// True contact torque (joint space).
    pub contact_torque: [f64; NJ],
    /// Modes (`Mode::code`: 0 position, 1 force, 2 hold, 3 fault).
    pub mode: [u8; NJ],
    /// Why a joint holds (`HoldReason::code`: 0 not holding, 1 contact lost, 2 contact
    /// torque, 3 moving torque, 4 speed, 5 position, 6 chatter).
    pub hold: [u8; NJ],
    /// The controller's latched fault (`Fault::code`: 1 non-finite input, 2 implausible
    /// angle, 3 implausible current, 4 encoder jump, 5 non-finite reference, 6 non-finite
    /// output) on the joint it was found on (`Fault::joint`); 0 on the other joints and
    /// when the controller has not faulted. At most one joint is non-zero.
    pub fault: [u8; NJ],
    /// Touching joint: `W_int`, `W_Ffb`, `W_Pfb`, brake (force-side speed units).
    pub w_int: f64,
    /// See `w_int`.
    pub w_ffb: f64,
    /// See `w_int`.
    pub w_pfb: f64,
    /// See `w_int`.
    pub brake: f64,
    /// Touching joint's speed reference, rad/s (motor side).
    pub speed_ref: f64,
    /// Contact force magnitude, N.
    pub contact_force: f64,
    /// Plate deflection along its normal, m.
    pub plate_deflection: f64,
    /// Tool penetration into the surface, m.
    pub penetration: f64,
    /// Permanent crush depth, m.
    pub yielded_depth: f64,
}

/// A finished run.
#[derive(Clone, Debug)]
pub struct ScenarioResult {
    /// What was run.
    pub config: ScenarioConfig,
    /// One record per control period.
    pub records: Vec<Record>,
    /// The touch benchmark's metrics.
    pub metrics: Metrics,
    /// Index of the touching joint.
    pub touch_joint: usize,
    /// Joint names from the URDF.
    pub joint_names: [String; NJ],
    /// The touching joint around the first contact at the physics rate (kept in either
    /// [`Records`] mode: its size is fixed).
    pub impact: ImpactTrace,
}

impl ScenarioResult {
    /// The mean of (sensorless estimate − true contact torque) at the touching joint over
    /// the last 1 s (the window of `steady_err_ratio`, never before first contact), over
    /// |F_ref|: the estimate's bias in steady contact (positive: the estimate reads less
    /// push than there is). `None` without contact or without kept records.
    pub fn estimate_bias_ratio(&self) -> Option<f64> {
        let t0 = self.metrics.first_contact_s?;
        let n = self.records.len();
        let len = ((1.0 / self.config.control_dt).round() as usize).max(1);
        let w: Vec<&Record> = self.records[n.saturating_sub(len)..]
            .iter()
            .filter(|r| r.t >= t0)
            .collect();
        if w.is_empty() {
            return None;
        }
        let j = self.touch_joint;
        let s: f64 = w
            .iter()
            .map(|r| r.est_external_torque[j] - r.contact_torque[j])
            .sum();
        Some(s / w.len() as f64 / self.config.force_ref.abs())
    }
}
