//! The hybrid supervisor: D-PD while approaching, I-PD in contact (Section III-B, IV).
//!
//! One [`Controller`] runs every joint of an arm. Each sample it
//! 1. checks the measurement (finite, plausible angle, current and encoder step) and
//!    enters [`Mode::Fault`] otherwise: the output is then zero current on every joint
//!    (torque off; the drive's holding brake must take the arm), latched until
//!    [`Controller::reset`]; a non-finite reference faults the same way;
//! 2. runs each joint's state and disturbance observer ([`crate::observer`]);
//! 3. runs the reaction force observer (eq. 5, [`reaction_force`]) with the manipulator
//!    model ([`ManipulatorModel`]): `τ̂_ext = τ̂_L - ((H(θ̂_L) - J_Ln) dω̂_L/dt + b + c) - f`,
//!    or with [`Estimator::Momentum`] the generalized-momentum observer
//!    ([`MomentumObserver`]) gives `τ̂_ext` (eq. 5's terms still make the feed-forward);
//!    the friction `f` at the speed [`FrictionCompensation`] says; with
//!    [`OnlineBias::enabled`] the bias learnt in free space is taken out ([`EstimateBias`]);
//! 4. for each force joint, switches from [`Mode::Position`] to [`Mode::Force`] when
//!    the estimated torque in the push direction (the sign of `F_ref`) passes `|F_th|`,
//!    initialising the I-PD integrator as [`IntegratorInit`] says and starting the brake
//!    input; the [`SafetyLimits`] move a joint to [`Mode::Hold`] (position control at a
//!    fixed angle, see the table) with a [`HoldReason`]. The contact origin `θ_0`
//!    is where the push-direction estimate first passed `onset_fraction |F_th|` (with
//!    hysteresis: the capture is dropped if it falls back under half that);
//! 5. runs each joint's speed loop with the dynamics feed-forward and clamps the current;
//!    a joint in force mode with [`ForceLaw::Adaptive`] runs the contact loop of
//!    [`crate::contact`] instead, which commands the current itself.
//!
//! # Mode transitions
//! | from | to | when |
//! |---|---|---|
//! | Position | Force | force joint, push-direction `τ̂_ext > |F_th|` |
//! | Position | Hold | `|τ̂_ext| > moving_torque` and no switch (backs off `backoff` past where the contact began), or a speed or position limit |
//! | Position | Position | with `transient_torque` set, the reference is rate-limited to [`Controller::max_approach_speed`] |
//! | Force | Hold | `|θ̂_L - θ_c| > force_travel` or no (low-passed) push for `contact_lost_time` (contact lost; holds there), more than `chatter_separations` separations in about `chatter_window` (chatter; backs off `backoff` past `θ_0`), `|τ̂_ext| > contact_torque` (backs off `backoff` past `θ_0`), or a speed or position limit |
//! | any | Fault | non-finite or implausible measurement, or non-finite output |
//! | Fault, Hold | Position | [`Controller::reset`] only |
//!
//! # Integrator initialisation (eq. 9-10) and `F_cmax`
//! `F_cmax` is the estimate at the switching sample (the largest so far, since the
//! estimate has just crossed the threshold); the running maximum after the switch
//! cannot initialise an integrator that is already running. `θ_c` is the load angle at
//! the switching sample. With [`IntegratorInit::Compensated`] the integrator starts at
//! `W_Ffb(F_cmax) + W_Pfb(θ_c)` (the full `W_Pfb`, its small D term included), so that
//! `ω_ref = 0` exactly at the switch (eq. 9-10).
//!
//! # Modules
//! Everything is re-exported here (`softtouch_core::supervisor::X`); the files are:
//!
//! | module | what |
//! |---|---|
//! | `config` | [`ControllerConfig`] (defaults, `validate`), [`SafetyLimits`], [`BrakeConfig`], [`OnlineBias`], [`IntegratorInit`], [`ForceLaw`], [`Estimator`], [`FrictionCompensation`], [`SPEED_BANDWIDTH_RANGE`] |
//! | `designs` | [`ControllerDesigns`]: the observer and speed-loop designs of a configuration, made beforehand, and the check that they fit one ([`ControllerDesigns::matches`]) |
//! | `status` | [`Mode`], [`HoldReason`], [`Fault`] with their log codes and names |
//! | `io` | one sample's [`Measurement`], [`Reference`], [`StepOutput`] and [`JointTerms`] |
//! | `checks` | the measurement and reference checks of every sample and the fault latch |
//! | `reaction` | the reaction force observer of eq. 5 ([`reaction_force`]) |
//! | `bias` | the online bias of the estimate ([`EstimateBias`], [`OnlineBias`]): learnt in free space, frozen at contact |
//! | `momentum` | the generalized-momentum observer ([`MomentumObserver`]), the alternative to eq. 5 ([`Estimator`]) |
//! | `controller` | the [`Controller`]: state, construction, the step, mode logic, switching, brake |

#[cfg(doc)]
use crate::dynamics::ManipulatorModel;

mod bias;
mod checks;
mod config;
mod controller;
mod designs;
mod io;
mod momentum;
mod reaction;
mod status;

pub use bias::EstimateBias;
pub use config::{
    BrakeConfig, ControllerConfig, Estimator, ForceLaw, FrictionCompensation, IntegratorInit,
    OnlineBias, SafetyLimits, SPEED_BANDWIDTH_RANGE,
};
pub use controller::Controller;
pub use designs::ControllerDesigns;
pub use io::{JointTerms, Measurement, Reference, StepOutput};
pub use momentum::MomentumObserver;
pub use reaction::{reaction_force, ReactionForce};
pub use status::{Fault, HoldReason, Mode};
