//! One sample's input ([`Measurement`], [`Reference`]) and output ([`StepOutput`], with
//! the per-joint breakdown [`JointTerms`]).

use nalgebra::SVector;

#[cfg(doc)]
use super::ForceLaw;
use super::{Fault, HoldReason, Mode};
use crate::contact::ContactTerms;
use crate::force::ForceTerms;
use crate::observer::JointEstimate;
use crate::speed_loop::SpeedLoopTerms;

/// One sample's measurements.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measurement<T, const N: usize> {
    /// `θ_M`: encoder angles, rad (motor side).
    pub motor_angle: SVector<T, N>,
    /// `I`: measured motor currents, A.
    pub current: SVector<T, N>,
}

/// The position reference (used in position mode, and by joints that never touch).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reference<T, const N: usize> {
    /// `θ_ref`: link angles, rad.
    pub position: SVector<T, N>,
    /// `dθ_ref/dt`: link speeds, rad/s.
    pub velocity: SVector<T, N>,
}

/// What one joint's sample did (for logging). Speeds in rad/s, torques in N·m.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointTerms<T> {
    /// The joint's mode after this sample.
    pub mode: Mode,
    /// The observer's estimate.
    pub estimate: JointEstimate<T>,
    /// `τ̂_ext`: reaction force observer (eq. 5), N·m.
    pub external_torque: T,
    /// I-PD terms in the force side's speed unit (zero outside force mode).
    pub force: ForceTerms<T>,
    /// Adaptive contact-loop terms (zero unless in force mode with [`ForceLaw::Adaptive`]).
    pub contact: ContactTerms<T>,
    /// Brake input in the force side's speed unit.
    pub brake: T,
    /// `ω_ref` into the speed loop, rad/s (motor side).
    pub speed_ref: T,
    /// Speed-loop terms and the current command.
    pub speed: SpeedLoopTerms<T>,
    /// Why the joint holds (in [`Mode::Hold`]).
    pub hold: Option<HoldReason>,
}

/// One sample's output: the current command and the per-joint breakdown.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOutput<T, const N: usize> {
    /// Current commands, A: finite and within each drive's limit, always.
    pub current: SVector<T, N>,
    /// Per-joint breakdown.
    pub joints: [JointTerms<T>; N],
    /// The latched fault, if any.
    pub fault: Option<Fault>,
}
