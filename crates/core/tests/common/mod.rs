//! Shared set-up for the core's integration tests: one joint of the example drive
//! against a wall on the reference plant, driven like the paper's experiment.
#![allow(dead_code)]

use nalgebra::SVector;
use softtouch_core::dynamics::DecoupledJoints;
use softtouch_core::plant::{PlantJoint, ReferencePlant, Wall};
use softtouch_core::supervisor::{Controller, ControllerConfig, Reference, StepOutput};
use softtouch_core::JointDrive;

pub const DT: f64 = 1e-3;
pub const WALL: f64 = -0.5;
pub const START: f64 = WALL + 0.25 * 3.3;

pub type Ctl = Controller<f64, 1, DecoupledJoints<f64, 1>>;

pub fn model(drive: &JointDrive<f64>) -> DecoupledJoints<f64, 1> {
    DecoupledJoints::new(
        SVector::from([drive.link_inertia]),
        SVector::zeros(),
        SVector::zeros(),
        0.01,
    )
    .unwrap()
}

pub fn plant(k_en: f64) -> ReferencePlant<f64, 1> {
    wall_plant(JointDrive::example(), k_en, 0.0)
}

/// One joint of `drive` at [`START`] before a wall of stiffness `k_en` (N·m/rad, damping
/// `0.002 k_en`), with `coulomb` N·m of link-side Coulomb friction (smoothed at
/// [`PlantJoint::free`]'s 0.01 rad/s).
pub fn wall_plant(drive: JointDrive<f64>, k_en: f64, coulomb: f64) -> ReferencePlant<f64, 1> {
    let wall = Wall {
        position: WALL,
        stiffness: k_en,
        damping: 0.002 * k_en,
    };
    let mut p = ReferencePlant::new(
        [PlantJoint {
            wall: Some(wall),
            coulomb,
            ..PlantJoint::free(drive)
        }],
        DT,
        10,
    )
    .unwrap();
    p.set_rest(&SVector::from([START]));
    p
}

pub fn touch_config() -> ControllerConfig<f64, 1> {
    let mut cfg = ControllerConfig::new(DT, [JointDrive::example()]);
    cfg.force_joints = [true];
    cfg
}

/// The approach: the speed ramps to -0.25 rad/s over 0.2 s, then stays (into the wall).
pub fn approach(t: f64) -> Reference<f64, 1> {
    let (pos, vel) = if t < 0.2 {
        (START - 0.25 * t * t / 0.4, -0.25 * t / 0.2)
    } else {
        (START - 0.25 * (t - 0.1), -0.25)
    };
    Reference {
        position: SVector::from([pos]),
        velocity: SVector::from([vel]),
    }
}

/// One sample of a closed-loop run.
pub struct Sample {
    pub t: f64,
    pub out: StepOutput<f64, 1>,
    pub contact: f64,
    pub link_angle: f64,
}

/// Runs `cfg` against a wall of stiffness `k_en` for `seconds`.
pub fn run(cfg: ControllerConfig<f64, 1>, k_en: f64, seconds: f64) -> Vec<Sample> {
    let mut p = plant(k_en);
    let mut ctl = Controller::new(cfg, model(&cfg.drives[0])).unwrap();
    ctl.reset(&p.measure().motor_angle);
    let mut meas = p.measure();
    let n = (seconds / DT) as usize;
    let mut log = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 * DT;
        let out = ctl.step(&meas, &approach(t));
        meas = p.step(&out.current);
        log.push(Sample {
            t,
            out,
            contact: p.contact_torque()[0],
            link_angle: p.link_angle()[0],
        });
    }
    log
}

/// Largest push (|contact torque|) over the run, N·m.
pub fn peak(log: &[Sample]) -> f64 {
    log.iter().map(|s| -s.contact).fold(0.0, f64::max)
}

/// The bundled arm's elbow (urdf/arm3.drive.toml), `J_L` at the touch pose.
pub fn elbow() -> JointDrive<f64> {
    JointDrive {
        rotor_inertia: 0.6e-4,
        motor_damping: 1e-4,
        gear_ratio: 100.0,
        torque_constant: 0.45,
        stiffness: 8e3,
        torsion_damping: 3.2,
        link_inertia: 0.91,
        link_damping: 1.5,
        current_limit: 6.0,
    }
}

/// The bundled arm's base yaw (urdf/arm3.drive.toml `joint1`) with `link_inertia` kg·m² and
/// the elbow's link damping.
pub fn base(link_inertia: f64) -> JointDrive<f64> {
    JointDrive {
        rotor_inertia: 1.4e-4,
        gear_ratio: 100.0,
        torque_constant: 0.55,
        stiffness: 2.0e4,
        torsion_damping: 7.5,
        current_limit: 8.0,
        link_inertia,
        ..elbow()
    }
}

/// The bundled arm's shoulder (urdf/arm3.drive.toml `joint2`) with `link_inertia` kg·m² and
/// the elbow's link damping.
pub fn shoulder(link_inertia: f64) -> JointDrive<f64> {
    JointDrive {
        rotor_inertia: 2.0e-4,
        gear_ratio: 120.0,
        torque_constant: 0.65,
        stiffness: 3.5e4,
        torsion_damping: 14.0,
        current_limit: 12.0,
        link_inertia,
        ..elbow()
    }
}
