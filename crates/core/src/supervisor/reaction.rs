//! The reaction force observer (eq. 5): the external torque on a joint, from its
//! observer's load disturbance and the manipulator model.

use crate::Real;

#[cfg(doc)]
use crate::dynamics::ManipulatorModel;
#[cfg(doc)]
use crate::observer::JointEstimate;

/// One joint's reaction force estimate and the model torque it took out (N·m, link side).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ReactionForce<T> {
    /// `τ̂_ext`: the estimated external (reaction) torque, N·m, load convention as
    /// `τ̂_L` (negative while pushing in the negative direction).
    pub external_torque: T,
    /// `(H(θ̂_L) - J_Ln) dω̂_L/dt + b + c`: the arm's dynamics on this joint that its
    /// observer does not model, N·m (its own nominal link inertia `J_Ln` taken out). With
    /// `f` added it is the dynamics feed-forward.
    pub coupling: T,
}

/// The reaction force observer of eq. 5 for one joint:
///
/// `τ̂_ext = τ̂_L - ((H(θ̂_L) - J_Ln) dω̂_L/dt + b(θ̂_L, ω̂_L) + c(θ̂_L)) - f(ω̂_L)`
///
/// - `load_torque`: `τ̂_L`, the joint observer's load disturbance
///   ([`JointEstimate::load_torque`], eq. 2-4), N·m;
/// - `model_torque`: this joint's row of `H(θ̂_L) dω̂_L/dt + b + c`, N·m: one RNEA pass
///   ([`ManipulatorModel::inverse_dynamics`]) at the observers' link angles, speeds and
///   accelerations (rad, rad/s, rad/s²);
/// - `nominal_inertia`: `J_Ln`, the link inertia the joint's observer was designed with
///   ([`crate::JointDrive::link_inertia`]), kg·m²: the observer already attributes
///   `J_Ln dω̂_L/dt` to the link, so it is not removed twice;
/// - `link_accel`: `dω̂_L/dt` ([`JointEstimate::link_accel`]), rad/s²;
/// - `friction`: `f`, the model's Coulomb friction ([`ManipulatorModel::coulomb_friction`])
///   at `ω̂_L` or its low-passed value
///   ([`super::ControllerConfig::friction_speed_filter`]), N·m.
///
/// Returns `τ̂_ext` and the coupling term (for the feed-forward). Plain arithmetic, in
/// this order: `coupling = model_torque - nominal_inertia·link_accel`, then
/// `τ̂_ext = (load_torque - coupling) - friction`.
#[inline(always)]
pub fn reaction_force<T: Real>(
    load_torque: T,
    model_torque: T,
    nominal_inertia: T,
    link_accel: T,
    friction: T,
) -> ReactionForce<T> {
    let coupling = model_torque - nominal_inertia * link_accel;
    ReactionForce {
        external_torque: load_torque - coupling - friction,
        coupling,
    }
}
