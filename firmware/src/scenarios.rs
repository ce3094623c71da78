//! The two touch scenarios' drives, models and controller configurations: the one
//! definition used both by the binaries (on the target) and by `build.rs` (on the host,
//! where it designs the observers and speed loops in f64 for exactly these
//! configurations). Plain core + nalgebra code, `std` or `no_std`.
//!
//! Each scenario takes the force-mode law ([`ForceLaw::IPd`], the paper's, for `touch1`
//! and `touch3`; [`ForceLaw::Adaptive`] for `touch1_adaptive` and `touch3_adaptive`),
//! and nothing else differs: same drives, plant, approach, `F_th`, `F_ref`, and the
//! adaptive law's default `ContactLoopConfig`. The law is not a design input (the
//! observers and speed loops are the same), so `build.rs` designs each scenario once.
//!
//! The 3-DOF arm is built and validated only on the host ([`arm_model`], f64 link
//! validation, payload merge, `H_ii` and `c_i` at the start pose); `build.rs` writes the
//! result as constants and the firmware rebuilds the chain from them with
//! `LinkChain::from_validated_parts` ([`touch3`]), bit for bit the chain `arm_model`
//! made. The firmware still checks that the drives the designs were made for are the
//! ones it builds (`ControllerDesigns::matches`, in [`crate::controller`]) before it builds
//! a controller.

use nalgebra::SVector;
use softtouch_core::dynamics::{ChainParts, DecoupledJoints, LinkChain};
use softtouch_core::example;
use softtouch_core::supervisor::{ControllerConfig, Estimator, ForceLaw};
use softtouch_core::{Error, JointDrive};

/// Control period, s.
pub const DT: f32 = 1.0e-3;
/// Wall position, rad (link), as in the core's tests (the 3-DOF arm's yaw too).
pub const WALL: f32 = -0.5;
/// Wall stiffness, N·m/rad (between cardboard and concrete in the core's example).
pub const K_EN: f32 = 1.0e4;
/// Coulomb friction per joint of the arm (link side), N·m, and its smoothing speed, rad/s:
/// the core's test arm's ([`softtouch_core::example`]), for the plant.
pub const COULOMB: [f32; 3] = [
    example::ARM3_COULOMB[0] as f32,
    example::ARM3_COULOMB[1] as f32,
    example::ARM3_COULOMB[2] as f32,
];
/// See [`COULOMB`].
pub const COULOMB_SPEED: f32 = example::ARM3_COULOMB_SPEED as f32;
/// Arm start: yaw 0.825 rad before the wall, shoulder 0.3 rad, elbow -0.6 rad.
pub const ARM_START: [f32; 3] = [WALL + 0.25 * 3.3, 0.3, -0.6];

/// One joint (the core's example drive) that may switch to force control.
pub struct Touch1 {
    /// The drive.
    pub drive: JointDrive<f32>,
    /// The controller's model.
    pub model: DecoupledJoints<f32, 1>,
    /// The controller's configuration.
    pub cfg: ControllerConfig<f32, 1>,
}

/// The one-joint scenario with force-mode law `law` and external-torque estimator
/// `estimator`; `Err` names what failed.
pub fn touch1(law: ForceLaw, estimator: Estimator) -> Result<Touch1, (&'static [u8], Error)> {
    let drive: JointDrive<f32> = JointDrive::example().cast();
    let mut cfg = ControllerConfig::<f32, 1>::new(DT, [drive]);
    cfg.force_joints = [true];
    cfg.force_law = law;
    cfg.estimator = estimator;
    let model = DecoupledJoints::new(
        SVector::from([drive.link_inertia]),
        SVector::zeros(),
        SVector::zeros(),
        0.01,
    )
    .map_err(|e| (&b"model"[..], e))?;
    Ok(Touch1 { drive, model, cfg })
}

/// The 3-DOF arm's model as the host computes it (`build.rs`, [`arm_model`]) and the
/// firmware takes it (generated constants, [`touch3`]): the validated chain with the
/// tool, and `H_ii` and `c_i` at [`ARM_START`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmModel {
    /// `LinkChain::parts` of the validated chain with the 1 kg tool.
    pub chain: ChainParts<f32, 3>,
    /// `H_ii` at the start pose, kg·m²: each drive's `link_inertia`.
    pub link_inertia: [f32; 3],
    /// `c_i` (gravity torques) at the start pose, N·m: the plant's load torques.
    pub gravity: [f32; 3],
}

/// Builds and validates the arm (f64 link validation, payload merge) and computes
/// `H_ii` and `c_i` at [`ARM_START`], in f32 as the controller would. Run on the host by
/// `build.rs`; the firmware gets the result as constants. `Err` names what failed.
pub fn arm_model() -> Result<ArmModel, (&'static [u8], Error)> {
    // The core's test arm with its 1 kg tool 0.3 m out on the forearm.
    let chain = example::arm3::<f32>().map_err(|e| (&b"arm3"[..], e))?;
    let q0 = SVector::<f32, 3>::from(ARM_START);
    let h = chain.mass_matrix(&q0);
    let zero = SVector::<f32, 3>::zeros();
    let gravity = chain.inverse_dynamics(&q0, &zero, &zero);
    Ok(ArmModel {
        chain: chain.parts(),
        link_inertia: [h[(0, 0)], h[(1, 1)], h[(2, 2)]],
        gravity: gravity.into(),
    })
}

/// The 3-DOF arm: chain, per-joint drives and the gravity load at the start pose.
pub struct Touch3 {
    /// The controller's model (with the 1 kg tool).
    pub chain: LinkChain<f32, 3>,
    /// The example drive with `link_inertia = H_ii` at the start pose.
    pub drives: [JointDrive<f32>; 3],
    /// Gravity torques at the start pose, N·m.
    pub gravity: [f32; 3],
    /// The controller's configuration (the yaw may switch to force control).
    pub cfg: ControllerConfig<f32, 3>,
}

/// The 3-DOF scenario from the arm's model ([`arm_model`], made on the host), with
/// force-mode law `law` and estimator `estimator`: no f64 and no validation of the links
/// here (`LinkChain::from_validated_parts`).
pub fn touch3(model: &ArmModel, law: ForceLaw, estimator: Estimator) -> Touch3 {
    let chain = LinkChain::from_validated_parts(model.chain);
    let example: JointDrive<f32> = JointDrive::example().cast();
    let mut drives = [example; 3];
    for (d, &h) in drives.iter_mut().zip(model.link_inertia.iter()) {
        d.link_inertia = h;
    }
    let mut cfg = ControllerConfig::<f32, 3>::new(DT, drives);
    cfg.force_joints = [true, false, false];
    cfg.force_law = law;
    cfg.estimator = estimator;
    Touch3 {
        chain,
        drives,
        gravity: model.gravity,
        cfg,
    }
}
