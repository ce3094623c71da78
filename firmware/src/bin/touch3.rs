//! A small 3-DOF arm (base yaw, shoulder pitch, elbow pitch; 4 / 2.5 / 1.2 kg links and a
//! 1 kg tool, 0.25 m column, 0.4 m upper arm, 0.3 m forearm) with the core's example
//! flexible-joint drive on every axis. The controller's model is the full [`LinkChain`]
//! (RNEA with gravity, Coriolis/centrifugal and Coulomb friction); the plant is the f32
//! reference plant with each joint's true link inertia set to `H_ii` at the start pose,
//! its gravity load set to `c_i` there and the same Coulomb friction.
//!
//! The base yaw (joint index 0) touches a wall and pushes with F_ref = -20 N·m; the
//! pitch joints hold their start angles. The yaw is the touching joint because its
//! gravity load is zero and the pitch joints' gravity loads do not change with yaw, so
//! the decoupled reference plant represents this motion exactly (a pitch joint that
//! travels would see its gravity change, which the plant cannot model).
//! Prints `step_instructions joints=3 scalar=f32 median=N max=N`; exits 1 unless the
//! contact torque ends within 5 % of F_ref.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use nalgebra::{Matrix3, SVector, Vector3};
use softtouch_core::dynamics::{Link, LinkChain};
use softtouch_core::plant::{PlantJoint, ReferencePlant, Wall};
use softtouch_core::supervisor::{Controller, ControllerConfig};
use softtouch_core::JointDrive;
use softtouch_firmware::{fail, report, run, setup, Histogram, Scenario};

const DT: f32 = 1.0e-3;
/// Wall position for the yaw, rad.
const WALL: f32 = -0.5;
const K_EN: f32 = 1.0e4;
/// Coulomb friction per joint (link side), N·m, and its smoothing speed, rad/s.
const COULOMB: [f32; 3] = [0.5, 0.5, 0.3];
const COULOMB_SPEED: f32 = 0.01;

/// Solid cylinder / rod inertia about its centre: axis along `axis` (0 x, 2 z).
fn cylinder(mass: f32, radius: f32, length: f32, axis: usize) -> Matrix3<f32> {
    let along = 0.5 * mass * radius * radius;
    let across = mass * (3.0 * radius * radius + length * length) / 12.0;
    let mut d = Vector3::new(across, across, across);
    if let Some(v) = d.get_mut(axis) {
        *v = along;
    }
    Matrix3::from_diagonal(&d)
}

fn arm() -> [Link<f32>; 3] {
    [
        // Base yaw about z; the column (0.25 m, r = 0.06 m).
        Link {
            origin_rotation: Matrix3::identity(),
            origin_translation: Vector3::new(0.0, 0.0, 0.05),
            axis: Vector3::z(),
            mass: 4.0,
            com: Vector3::new(0.0, 0.0, 0.12),
            inertia: cylinder(4.0, 0.06, 0.25, 2),
            coulomb: COULOMB[0],
        },
        // Shoulder pitch about y at the column top; upper arm along x (0.4 m, r = 0.04 m).
        Link {
            origin_rotation: Matrix3::identity(),
            origin_translation: Vector3::new(0.0, 0.0, 0.25),
            axis: Vector3::y(),
            mass: 2.5,
            com: Vector3::new(0.2, 0.0, 0.0),
            inertia: cylinder(2.5, 0.04, 0.4, 0),
            coulomb: COULOMB[1],
        },
        // Elbow pitch about y at the upper arm's end; forearm along x (0.3 m, r = 0.03 m).
        Link {
            origin_rotation: Matrix3::identity(),
            origin_translation: Vector3::new(0.4, 0.0, 0.0),
            axis: Vector3::y(),
            mass: 1.2,
            com: Vector3::new(0.15, 0.0, 0.0),
            inertia: cylinder(1.2, 0.03, 0.3, 0),
            coulomb: COULOMB[2],
        },
    ]
}

#[entry]
fn main() -> ! {
    let timer = setup();
    let chain = match LinkChain::new(arm(), Vector3::new(0.0, 0.0, -9.81), COULOMB_SPEED) {
        Ok(c) => c,
        Err(e) => fail(b"link chain", e),
    };
    // 1 kg tool 0.3 m out on the forearm.
    let chain = match chain.with_payload(1.0, Vector3::new(0.3, 0.0, 0.0)) {
        Ok(c) => c,
        Err(e) => fail(b"payload", e),
    };
    // Start: yaw 0.825 rad before the wall, shoulder 0.3 rad, elbow -0.6 rad.
    let start = [WALL + 0.25 * 3.3, 0.3, -0.6];
    let q0 = SVector::<f32, 3>::from(start);
    let h = chain.mass_matrix(&q0);
    let zero = SVector::<f32, 3>::zeros();
    let gravity = chain.inverse_dynamics(&q0, &zero, &zero);
    let example: JointDrive<f32> = JointDrive::example().cast();
    let mut drives = [example; 3];
    let mut joints = [PlantJoint::free(example); 3];
    for (i, (d, j)) in drives.iter_mut().zip(joints.iter_mut()).enumerate() {
        d.link_inertia = h.get((i, i)).copied().unwrap_or(1.0);
        *j = PlantJoint {
            load_torque: gravity.get(i).copied().unwrap_or(0.0),
            coulomb: COULOMB.get(i).copied().unwrap_or(0.0),
            coulomb_speed: COULOMB_SPEED,
            ..PlantJoint::free(*d)
        };
    }
    joints[0].wall = Some(Wall {
        position: WALL,
        stiffness: K_EN,
        damping: 0.002 * K_EN,
    });
    let mut plant = match ReferencePlant::new(joints, DT, 10) {
        Ok(p) => p,
        Err(e) => fail(b"plant", e),
    };
    let mut cfg = ControllerConfig::<f32, 3>::new(DT, drives);
    cfg.force_joints = [true, false, false];
    let mut ctl = match Controller::new(cfg, chain) {
        Ok(c) => c,
        Err(e) => fail(b"controller", e),
    };
    let sc = Scenario {
        start,
        touch: 0,
        force_ref: cfg.force_ref[0],
        seconds: 8.0,
        dt: DT,
    };
    let mut hist = Histogram::new();
    let o = run(&timer, &mut ctl, &mut plant, &sc, &mut hist);
    softtouch_firmware::Line::new()
        .s(b"arm3 link_inertia_kgm2=")
        .f3(drives[0].link_inertia)
        .s(b",")
        .f3(drives[1].link_inertia)
        .s(b",")
        .f3(drives[2].link_inertia)
        .s(b" gravity_nm=")
        .f3(gravity[0])
        .s(b",")
        .f3(gravity[1])
        .s(b",")
        .f3(gravity[2])
        .println();
    report(3, sc.force_ref, &o)
}
