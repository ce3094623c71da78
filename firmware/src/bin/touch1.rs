//! One flexible joint (the core's example drive) touches a spring-damper wall on the f32
//! reference plant: approach at -0.25 rad/s, switch at F_th = -15 N·m, push F_ref = -20 N·m.
//! Prints `step_instructions joints=1 scalar=f32 median=N max=N`; exits 1 unless the
//! contact torque ends within 5 % of F_ref.
//!
//! The controller is built by `Controller::from_designs` from the designs `build.rs` made
//! on the host for `scenarios::touch1()` (so the f64 design code is not linked).
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use softtouch_core::plant::{PlantJoint, ReferencePlant, Wall};
use softtouch_firmware::scenarios::{self, DT, K_EN, WALL};
use softtouch_firmware::{fail, report, run, setup, Histogram, Scenario};

#[allow(dead_code)] // each binary uses its own scenario's constant
mod designs {
    include!(concat!(env!("OUT_DIR"), "/designs.rs"));
}

#[entry]
fn main() -> ! {
    let timer = setup();
    let sc1 = match scenarios::touch1() {
        Ok(s) => s,
        Err((what, e)) => fail(what, e),
    };
    let wall = Wall {
        position: WALL,
        stiffness: K_EN,
        damping: 0.002 * K_EN,
    };
    let joint = PlantJoint {
        wall: Some(wall),
        ..PlantJoint::free(sc1.drive)
    };
    let mut plant = match ReferencePlant::new([joint], DT, 10) {
        Ok(p) => p,
        Err(e) => fail(b"plant", e),
    };
    let cfg = sc1.cfg;
    let mut ctl = match designs::TOUCH1.controller(cfg, sc1.model) {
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
