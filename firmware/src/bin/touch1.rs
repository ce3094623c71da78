//! One flexible joint (the core's example drive) touches a spring-damper wall on the f32
//! reference plant: approach at -0.25 rad/s, switch at F_th = -15 N·m, push F_ref = -20 N·m.
//! Prints `step_instructions joints=1 scalar=f32 median=N max=N`; exits 1 unless the
//! contact torque ends within 5 % of F_ref.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use nalgebra::SVector;
use softtouch_core::dynamics::DecoupledJoints;
use softtouch_core::plant::{PlantJoint, ReferencePlant, Wall};
use softtouch_core::supervisor::{Controller, ControllerConfig};
use softtouch_core::JointDrive;
use softtouch_firmware::{fail, report, run, setup, Histogram, Scenario};

/// Wall position, rad (link), as in the core's tests.
const WALL: f32 = -0.5;
/// Wall stiffness, N·m/rad (between cardboard and concrete in the core's example).
const K_EN: f32 = 1.0e4;
const DT: f32 = 1.0e-3;

#[entry]
fn main() -> ! {
    let timer = setup();
    let drive: JointDrive<f32> = JointDrive::example().cast();
    let wall = Wall {
        position: WALL,
        stiffness: K_EN,
        damping: 0.002 * K_EN,
    };
    let joint = PlantJoint {
        wall: Some(wall),
        ..PlantJoint::free(drive)
    };
    let mut plant = match ReferencePlant::new([joint], DT, 10) {
        Ok(p) => p,
        Err(e) => fail(b"plant", e),
    };
    let mut cfg = ControllerConfig::<f32, 1>::new(DT, [drive]);
    cfg.force_joints = [true];
    let model = match DecoupledJoints::new(
        SVector::from([drive.link_inertia]),
        SVector::zeros(),
        SVector::zeros(),
        0.01,
    ) {
        Ok(m) => m,
        Err(e) => fail(b"model", e),
    };
    let mut ctl = match Controller::new(cfg, model) {
        Ok(c) => c,
        Err(e) => fail(b"controller", e),
    };
    let sc = Scenario {
        start: [WALL + 0.25 * 3.3],
        touch: 0,
        force_ref: cfg.force_ref[0],
        seconds: 8.0,
        dt: DT,
    };
    let mut hist = Histogram::new();
    let o = run(&timer, &mut ctl, &mut plant, &sc, &mut hist);
    report(1, sc.force_ref, &o)
}
