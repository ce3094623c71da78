//! Fault injection: sensor faults, missed periods and a vanishing surface, at given times.

use serde::{Deserialize, Serialize};

use crate::environment::PAPER_JOINT;
use crate::model::NJ;
use crate::sensor::Sensors;
use crate::sim::Sim;

/// What a [`FaultEvent`] does.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultKind {
    /// The joint's measured motor angle is NaN.
    Nan,
    /// The joint's measured motor angle is +infinity.
    Inf,
    /// The encoder jumps by `value` counts (motor side) and stays off by that much.
    EncoderJump,
    /// The encoder reading freezes at its last value.
    FrozenEncoder,
    /// The measured current is off by `value` A.
    CurrentOffset,
    /// The controller misses its periods: the last command is held.
    MissedPeriod,
    /// The surface disappears (from `at` on; `duration` ignored).
    RemoveSurface,
}

/// A fault injected into a run, from `at` for `duration` (0: one control period).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultEvent {
    /// What happens.
    pub kind: FaultKind,
    /// When it starts, s.
    pub at: f64,
    /// How long it lasts, s. Default 0 (one control period).
    #[serde(default)]
    pub duration: f64,
    /// Which joint's sensor (0-based). Default 2 (the elbow).
    #[serde(default = "default_fault_joint")]
    pub joint: usize,
    /// Counts for `encoder_jump`, A for `current_offset`. Default 0.
    #[serde(default)]
    pub value: f64,
}

fn default_fault_joint() -> usize {
    PAPER_JOINT
}

impl FaultEvent {
    fn active(&self, t: f64, dt: f64) -> bool {
        t >= self.at - 1e-9 && t < self.at + self.duration.max(dt) - 1e-9
    }
}

/// The faults of a run and their state (the encoder offsets so far, whether the surface
/// is gone, the last sensors the controller saw).
pub(crate) struct FaultInjector {
    faults: Vec<FaultEvent>,
    encoder_counts: u64,
    encoder_offset: [f64; NJ],
    surface_removed: bool,
    last_seen: Sensors,
}

impl FaultInjector {
    /// `faults` on sensors of `encoder_counts` per motor revolution; `first` is what the
    /// controller saw before the first period.
    pub(crate) fn new(faults: Vec<FaultEvent>, encoder_counts: u64, first: Sensors) -> Self {
        FaultInjector {
            faults,
            encoder_counts,
            encoder_offset: [0.0; NJ],
            surface_removed: false,
            last_seen: first,
        }
    }

    /// The sensors the controller sees at time `t` (control period `dt`) after the
    /// configured faults, and whether the controller misses this period.
    pub(crate) fn inject(
        &mut self,
        sensors: Sensors,
        t: f64,
        dt: f64,
        sim: &mut Sim,
    ) -> (Sensors, bool) {
        let mut seen = sensors;
        let mut missed = false;
        let counts = self.encoder_counts.max(1) as f64;
        for f in &self.faults {
            let j = f.joint;
            let starts_now = f.active(t, dt) && !f.active(t - dt, dt);
            match f.kind {
                FaultKind::EncoderJump if starts_now => {
                    self.encoder_offset[j] += f.value * std::f64::consts::TAU / counts;
                }
                FaultKind::RemoveSurface if t >= f.at - 1e-9 && !self.surface_removed => {
                    sim.remove_surface();
                    self.surface_removed = true;
                }
                _ => {}
            }
            if !f.active(t, dt) {
                continue;
            }
            match f.kind {
                FaultKind::Nan => seen.motor_angle[j] = f64::NAN,
                FaultKind::Inf => seen.motor_angle[j] = f64::INFINITY,
                FaultKind::FrozenEncoder => seen.motor_angle[j] = self.last_seen.motor_angle[j],
                FaultKind::CurrentOffset => seen.current[j] += f.value,
                FaultKind::MissedPeriod => missed = true,
                FaultKind::EncoderJump | FaultKind::RemoveSurface => {}
            }
        }
        for j in 0..NJ {
            if seen.motor_angle[j].is_finite() {
                seen.motor_angle[j] += self.encoder_offset[j];
            }
        }
        self.last_seen = seen;
        (seen, missed)
    }
}
