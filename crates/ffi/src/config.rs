//! The C mirror of the core's configuration for one joint (`softtouch_config_t` and its
//! parts in `include/softtouch.h`), and the conversions both ways.
//!
//! Every struct here has the fields of its core type, with the same names and in the same
//! order; a per-joint array `[T; 1]` is a scalar, an enum is a `uint8_t` code, a `bool`
//! is a `uint8_t` 0/1, and `Option<f32>` (`contact.fixed_stiffness`) is 0 for none. The
//! conversions destructure the core types without `..`, so a field added to the core and
//! not here is a compile error, and the defaults are the core's
//! ([`ControllerConfig::new`]) and no one else's.

use softtouch_core::contact::ContactLoopConfig;
use softtouch_core::force::{ForceGains, ForceSide};
use softtouch_core::position::{PositionFeedback, PositionGains};
use softtouch_core::supervisor::{
    BrakeConfig, ControllerConfig, Estimator, ForceLaw, FrictionCompensation, IntegratorInit,
    OnlineBias, SafetyLimits,
};
use softtouch_core::JointDrive;

use crate::SofttouchStatus;

/// `JointDrive` (`softtouch_drive_t`). SI units, see the core's docs.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
#[allow(missing_docs)]
pub struct SofttouchDrive {
    pub rotor_inertia: f32,
    pub motor_damping: f32,
    pub gear_ratio: f32,
    pub torque_constant: f32,
    pub stiffness: f32,
    pub torsion_damping: f32,
    pub link_inertia: f32,
    pub link_damping: f32,
    pub current_limit: f32,
}

/// `PositionGains` (`softtouch_position_gains_t`); `feedback`: 0 load estimate (D-PD),
/// 1 motor (P-PI baseline).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
#[allow(missing_docs)]
pub struct SofttouchPositionGains {
    pub k_pp: f32,
    pub k_pd: f32,
    pub f_pd: f32,
    pub feedback: u8,
}

/// `ForceGains` (`softtouch_force_gains_t`), Table II.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
#[allow(missing_docs)]
pub struct SofttouchForceGains {
    pub k_fsp1: f32,
    pub k_fsd1: f32,
    pub k_fs2: f32,
    pub k_fs3: f32,
}

/// `ContactLoopConfig` (`softtouch_contact_config_t`); `fixed_stiffness` 0: none.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
#[allow(missing_docs)]
pub struct SofttouchContactConfig {
    pub bandwidth: f32,
    pub max_proportional: f32,
    pub min_stiffness: f32,
    pub estimate_step: f32,
    pub estimate_weight: f32,
    pub track_stiffness: u8,
    pub fixed_stiffness: f32,
}

/// `BrakeConfig` (`softtouch_brake_t`).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
#[allow(missing_docs)]
pub struct SofttouchBrake {
    pub duration: f32,
    pub gain: f32,
}

/// `OnlineBias` (`softtouch_online_bias_t`); `enabled` 0/1.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
#[allow(missing_docs)]
pub struct SofttouchOnlineBias {
    pub enabled: u8,
    pub time_constant: f32,
    pub limit: f32,
    pub pose_gradient: f32,
    pub deviation: f32,
}

/// `SafetyLimits` for one joint (`softtouch_limits_t`).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
#[allow(missing_docs)]
pub struct SofttouchLimits {
    pub motor_angle: f32,
    pub current_factor: f32,
    pub motor_speed: f32,
    pub force_travel: f32,
    pub contact_lost_time: f32,
    pub contact_filter: f32,
    pub chatter_separations: f32,
    pub chatter_window: f32,
    pub contact_torque: f32,
    pub moving_torque: f32,
    pub backoff: f32,
    pub link_speed: f32,
    pub position_min: f32,
    pub position_max: f32,
    pub force_speed: f32,
    pub transient_torque: f32,
    pub worst_case_stiffness: f32,
}

/// `ControllerConfig` for one joint (`softtouch_controller_config_t`). Codes:
/// `force_side` 0 motor, 1 link; `force_law` 0 I-PD, 1 adaptive; `integrator_init`
/// 0 zero, 1 compensated, 2 bumpless; `estimator` 0 reaction (eq. 5), 1 momentum;
/// `friction_compensation` 0 estimate, 1 reference, 2 stiction band; flags 0/1.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
#[allow(missing_docs)]
pub struct SofttouchControllerConfig {
    pub dt: f32,
    pub drive: SofttouchDrive,
    pub observer_bandwidth: f64,
    pub speed_bandwidth: f64,
    pub speed_state_feedback: u8,
    pub position: SofttouchPositionGains,
    pub force: SofttouchForceGains,
    pub force_side: u8,
    pub force_law: u8,
    pub contact: SofttouchContactConfig,
    pub force_joint: u8,
    pub force_ref: f32,
    pub switch_threshold: f32,
    pub onset_fraction: f32,
    pub integrator_init: u8,
    pub brake: SofttouchBrake,
    pub feedforward: u8,
    pub compensate_delay: u8,
    pub friction_speed_filter: f32,
    pub estimator: u8,
    pub momentum_bandwidth: f32,
    pub limits: SofttouchLimits,
    pub friction_compensation: u8,
    pub friction_band: f32,
    pub online_bias: SofttouchOnlineBias,
}

/// The decoupled model of the joint (`softtouch_model_t`): its inertia is the drive's
/// `link_inertia`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SofttouchModel {
    /// Constant load (gravity) torque, N·m (link side).
    pub load_torque: f32,
    /// Coulomb friction, N·m.
    pub coulomb: f32,
    /// Smoothing speed of the Coulomb friction (`tanh(ω/coulomb_speed)`), rad/s, > 0.
    pub coulomb_speed: f32,
}

/// Everything `softtouch_create` builds from (`softtouch_config_t`).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SofttouchConfig {
    /// The controller's configuration.
    pub controller: SofttouchControllerConfig,
    /// The joint's model.
    pub model: SofttouchModel,
}

fn flag(b: bool) -> u8 {
    u8::from(b)
}

fn from_flag(v: u8) -> Result<bool, SofttouchStatus> {
    match v {
        0 => Ok(false),
        1 => Ok(true),
        _ => Err(SofttouchStatus::ErrOutOfRange),
    }
}

impl From<&ControllerConfig<f32, 1>> for SofttouchControllerConfig {
    fn from(c: &ControllerConfig<f32, 1>) -> Self {
        let ControllerConfig {
            dt,
            drives: [drive],
            observer_bandwidth,
            speed_bandwidth,
            speed_state_feedback,
            position,
            force,
            force_side,
            force_law,
            contact,
            force_joints: [force_joint],
            force_ref: [force_ref],
            switch_threshold: [switch_threshold],
            onset_fraction,
            integrator_init,
            brake,
            feedforward,
            compensate_delay,
            friction_speed_filter,
            estimator,
            momentum_bandwidth,
            limits,
            friction_compensation,
            friction_band,
            online_bias,
        } = *c;
        let JointDrive {
            rotor_inertia,
            motor_damping,
            gear_ratio,
            torque_constant,
            stiffness,
            torsion_damping,
            link_inertia,
            link_damping,
            current_limit,
        } = drive;
        let PositionGains {
            k_pp,
            k_pd,
            f_pd,
            feedback,
        } = position;
        let ForceGains {
            k_fsp1,
            k_fsd1,
            k_fs2,
            k_fs3,
        } = force;
        let ContactLoopConfig {
            bandwidth,
            max_proportional,
            min_stiffness,
            estimate_step,
            estimate_weight,
            track_stiffness,
            fixed_stiffness,
        } = contact;
        let BrakeConfig { duration, gain } = brake;
        let SafetyLimits {
            motor_angle,
            current_factor,
            motor_speed,
            force_travel,
            contact_lost_time,
            contact_filter,
            chatter_separations,
            chatter_window,
            contact_torque,
            moving_torque,
            backoff,
            link_speed,
            position_min: [position_min],
            position_max: [position_max],
            force_speed,
            transient_torque: [transient_torque],
            worst_case_stiffness: [worst_case_stiffness],
        } = limits;
        SofttouchControllerConfig {
            dt,
            drive: SofttouchDrive {
                rotor_inertia,
                motor_damping,
                gear_ratio,
                torque_constant,
                stiffness,
                torsion_damping,
                link_inertia,
                link_damping,
                current_limit,
            },
            observer_bandwidth,
            speed_bandwidth,
            speed_state_feedback: flag(speed_state_feedback),
            position: SofttouchPositionGains {
                k_pp,
                k_pd,
                f_pd,
                feedback: match feedback {
                    PositionFeedback::LoadEstimate => 0,
                    PositionFeedback::Motor => 1,
                },
            },
            force: SofttouchForceGains {
                k_fsp1,
                k_fsd1,
                k_fs2,
                k_fs3,
            },
            force_side: match force_side {
                ForceSide::Motor => 0,
                ForceSide::Link => 1,
            },
            force_law: match force_law {
                ForceLaw::IPd => 0,
                ForceLaw::Adaptive => 1,
            },
            contact: SofttouchContactConfig {
                bandwidth,
                max_proportional,
                min_stiffness,
                estimate_step,
                estimate_weight,
                track_stiffness: flag(track_stiffness),
                fixed_stiffness: fixed_stiffness.unwrap_or(0.0),
            },
            force_joint: flag(force_joint),
            force_ref,
            switch_threshold,
            onset_fraction,
            integrator_init: match integrator_init {
                IntegratorInit::Zero => 0,
                IntegratorInit::Compensated => 1,
                IntegratorInit::Bumpless => 2,
            },
            brake: SofttouchBrake { duration, gain },
            feedforward: flag(feedforward),
            compensate_delay: flag(compensate_delay),
            friction_speed_filter,
            estimator: match estimator {
                Estimator::Reaction => 0,
                Estimator::Momentum => 1,
            },
            momentum_bandwidth,
            limits: SofttouchLimits {
                motor_angle,
                current_factor,
                motor_speed,
                force_travel,
                contact_lost_time,
                contact_filter,
                chatter_separations,
                chatter_window,
                contact_torque,
                moving_torque,
                backoff,
                link_speed,
                position_min,
                position_max,
                force_speed,
                transient_torque,
                worst_case_stiffness,
            },
            friction_compensation: match friction_compensation {
                FrictionCompensation::Estimate => 0,
                FrictionCompensation::Reference => 1,
                FrictionCompensation::StictionBand => 2,
            },
            friction_band,
            online_bias: {
                let OnlineBias {
                    enabled,
                    time_constant,
                    limit,
                    pose_gradient,
                    deviation,
                } = online_bias;
                SofttouchOnlineBias {
                    enabled: flag(enabled),
                    time_constant,
                    limit,
                    pose_gradient,
                    deviation,
                }
            },
        }
    }
}

impl TryFrom<&SofttouchControllerConfig> for ControllerConfig<f32, 1> {
    type Error = SofttouchStatus;

    /// The core configuration of a C one; an unknown code or flag is
    /// `SOFTTOUCH_ERR_OUT_OF_RANGE`. The values are validated by the controller's
    /// constructor, not here.
    fn try_from(c: &SofttouchControllerConfig) -> Result<Self, SofttouchStatus> {
        let SofttouchControllerConfig {
            dt,
            drive,
            observer_bandwidth,
            speed_bandwidth,
            speed_state_feedback,
            position,
            force,
            force_side,
            force_law,
            contact,
            force_joint,
            force_ref,
            switch_threshold,
            onset_fraction,
            integrator_init,
            brake,
            feedforward,
            compensate_delay,
            friction_speed_filter,
            estimator,
            momentum_bandwidth,
            limits,
            friction_compensation,
            friction_band,
            online_bias,
        } = *c;
        let SofttouchDrive {
            rotor_inertia,
            motor_damping,
            gear_ratio,
            torque_constant,
            stiffness,
            torsion_damping,
            link_inertia,
            link_damping,
            current_limit,
        } = drive;
        let SofttouchLimits {
            motor_angle,
            current_factor,
            motor_speed,
            force_travel,
            contact_lost_time,
            contact_filter,
            chatter_separations,
            chatter_window,
            contact_torque,
            moving_torque,
            backoff,
            link_speed,
            position_min,
            position_max,
            force_speed,
            transient_torque,
            worst_case_stiffness,
        } = limits;
        let out_of_range = SofttouchStatus::ErrOutOfRange;
        Ok(ControllerConfig {
            dt,
            drives: [JointDrive {
                rotor_inertia,
                motor_damping,
                gear_ratio,
                torque_constant,
                stiffness,
                torsion_damping,
                link_inertia,
                link_damping,
                current_limit,
            }],
            observer_bandwidth,
            speed_bandwidth,
            speed_state_feedback: from_flag(speed_state_feedback)?,
            position: PositionGains {
                k_pp: position.k_pp,
                k_pd: position.k_pd,
                f_pd: position.f_pd,
                feedback: match position.feedback {
                    0 => PositionFeedback::LoadEstimate,
                    1 => PositionFeedback::Motor,
                    _ => return Err(out_of_range),
                },
            },
            force: ForceGains {
                k_fsp1: force.k_fsp1,
                k_fsd1: force.k_fsd1,
                k_fs2: force.k_fs2,
                k_fs3: force.k_fs3,
            },
            force_side: match force_side {
                0 => ForceSide::Motor,
                1 => ForceSide::Link,
                _ => return Err(out_of_range),
            },
            force_law: match force_law {
                0 => ForceLaw::IPd,
                1 => ForceLaw::Adaptive,
                _ => return Err(out_of_range),
            },
            contact: ContactLoopConfig {
                bandwidth: contact.bandwidth,
                max_proportional: contact.max_proportional,
                min_stiffness: contact.min_stiffness,
                estimate_step: contact.estimate_step,
                estimate_weight: contact.estimate_weight,
                track_stiffness: from_flag(contact.track_stiffness)?,
                fixed_stiffness: if contact.fixed_stiffness == 0.0 {
                    None
                } else {
                    Some(contact.fixed_stiffness)
                },
            },
            force_joints: [from_flag(force_joint)?],
            force_ref: [force_ref],
            switch_threshold: [switch_threshold],
            onset_fraction,
            integrator_init: match integrator_init {
                0 => IntegratorInit::Zero,
                1 => IntegratorInit::Compensated,
                2 => IntegratorInit::Bumpless,
                _ => return Err(out_of_range),
            },
            brake: BrakeConfig {
                duration: brake.duration,
                gain: brake.gain,
            },
            feedforward: from_flag(feedforward)?,
            compensate_delay: from_flag(compensate_delay)?,
            friction_speed_filter,
            estimator: match estimator {
                0 => Estimator::Reaction,
                1 => Estimator::Momentum,
                _ => return Err(out_of_range),
            },
            momentum_bandwidth,
            limits: SafetyLimits {
                motor_angle,
                current_factor,
                motor_speed,
                force_travel,
                contact_lost_time,
                contact_filter,
                chatter_separations,
                chatter_window,
                contact_torque,
                moving_torque,
                backoff,
                link_speed,
                position_min: [position_min],
                position_max: [position_max],
                force_speed,
                transient_torque: [transient_torque],
                worst_case_stiffness: [worst_case_stiffness],
            },
            friction_compensation: match friction_compensation {
                0 => FrictionCompensation::Estimate,
                1 => FrictionCompensation::Reference,
                2 => FrictionCompensation::StictionBand,
                _ => return Err(out_of_range),
            },
            friction_band,
            online_bias: {
                let SofttouchOnlineBias {
                    enabled,
                    time_constant,
                    limit,
                    pose_gradient,
                    deviation,
                } = online_bias;
                OnlineBias {
                    enabled: from_flag(enabled)?,
                    time_constant,
                    limit,
                    pose_gradient,
                    deviation,
                }
            },
        })
    }
}

/// The defaults: the core's [`ControllerConfig::new`] for the example drive at 1 kHz,
/// with force control enabled on the joint (F_ref = -20 N·m, F_th = -15 N·m), and a model
/// without load or friction.
pub fn default_config() -> SofttouchConfig {
    let d = JointDrive::example();
    let mut c = ControllerConfig::<f32, 1>::new(1e-3, [d.cast()]);
    c.force_joints = [true];
    SofttouchConfig {
        controller: SofttouchControllerConfig::from(&c),
        model: SofttouchModel {
            load_torque: 0.0,
            coulomb: 0.0,
            coulomb_speed: 0.01,
        },
    }
}
