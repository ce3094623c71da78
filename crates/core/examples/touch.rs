//! The paper's touch on the no_std reference plant: one flexible joint approaches a wall
//! at -0.25 rad/s, switches to force control at F_th = -15 N·m and pushes with -20 N·m.
//! Prints, per wall and method, what happened. `cargo run --release -p softtouch-core --example touch`

use nalgebra::SVector;
use softtouch_core::dynamics::DecoupledJoints;
use softtouch_core::plant::{PlantJoint, ReferencePlant, Wall};
use softtouch_core::supervisor::{Controller, ControllerConfig, IntegratorInit, Mode, Reference};
use softtouch_core::JointDrive;

struct Run {
    peak: f64,
    first_contact: Option<f64>,
    switch_time: Option<f64>,
    zero_force_s: f64,
    rebounds: u32,
    settle_s: Option<f64>,
    final_torque: f64,
}

fn run(k_en: f64, init: IntegratorInit, brake: f64) -> Run {
    let dt = 1e-3;
    let drive = JointDrive::example();
    let wall = Wall {
        position: -0.5,
        stiffness: k_en,
        damping: 0.002 * k_en,
    };
    let mut plant = ReferencePlant::new(
        [PlantJoint {
            wall: Some(wall),
            ..PlantJoint::free(drive)
        }],
        dt,
        10,
    )
    .unwrap();
    let start = -0.5 + 0.25 * 3.3;
    plant.set_rest(&SVector::from([start]));
    let mut cfg = ControllerConfig::new(dt, [drive]);
    cfg.force_joints = [true];
    cfg.integrator_init = init;
    cfg.brake.duration = brake;
    let model = DecoupledJoints::new(
        SVector::from([drive.link_inertia]),
        SVector::zeros(),
        SVector::zeros(),
        0.01,
    )
    .unwrap();
    let mut ctl = Controller::new(cfg, model).unwrap();
    ctl.reset(&plant.measure().motor_angle);
    let mut meas = plant.measure();
    let f_ref: f64 = -20.0;
    let mut r = Run {
        peak: 0.0,
        first_contact: None,
        switch_time: None,
        zero_force_s: 0.0,
        rebounds: 0,
        settle_s: None,
        final_torque: 0.0,
    };
    let (mut below_for, mut separated) = (0.0, false);
    let mut last_outside = 0.0;
    for k in 0..10_000 {
        let t = k as f64 * dt;
        let v = -0.25 * (t / 0.2).min(1.0);
        let pos = if t < 0.2 {
            start - 0.25 * t * t / 0.4
        } else {
            start - 0.25 * (t - 0.1)
        };
        let reference = Reference {
            position: SVector::from([pos]),
            velocity: SVector::from([v]),
        };
        let out = ctl.step(&meas, &reference);
        if r.switch_time.is_none() && out.joints[0].mode == Mode::Force {
            r.switch_time = Some(t);
        }
        meas = plant.step(&out.current);
        let tc = plant.contact_torque()[0];
        if r.first_contact.is_none() && tc < 0.0 {
            r.first_contact = Some(t);
        }
        if let Some(t0) = r.first_contact {
            if t - t0 <= 1.0 {
                r.peak = r.peak.max(-tc);
            }
            if tc.abs() < 0.1 * f_ref.abs() {
                r.zero_force_s += dt;
            }
            if tc.abs() < 0.02 * f_ref.abs() {
                below_for += dt;
                if below_for >= 0.01 && !separated {
                    r.rebounds += 1;
                    separated = true;
                }
            } else {
                below_for = 0.0;
                separated = false;
            }
            if (tc - f_ref).abs() > 0.05 * f_ref.abs() {
                last_outside = t - t0;
            }
        }
        r.final_torque = tc;
    }
    if r.first_contact.is_some() && (r.final_torque - f_ref).abs() <= 0.05 * f_ref.abs() {
        r.settle_s = Some(last_outside);
    }
    r
}

fn main() {
    println!(
        "reference plant: one joint, J_L = 2 kg·m², K_S = 2e4 N·m/rad, R_g = 100; F_ref = -20 N·m"
    );
    println!(
        "{:<10} {:<12} {:>7} {:>9} {:>9} {:>8} {:>9} {:>9}",
        "wall", "method", "K_en", "contact", "peak", "rebound", "zero_f_s", "settle_s"
    );
    for (name, k_en) in [
        ("concrete", 5e4),
        ("c2", 1e4),
        ("styrofoam", 3e3),
        ("cardboard", 1e3),
        ("soft", 3e2),
    ] {
        for (method, init, brake) in [
            ("hybrid", IntegratorInit::Zero, 0.0),
            ("init", IntegratorInit::Compensated, 0.0),
            ("brake", IntegratorInit::Zero, 0.2),
            ("proposed", IntegratorInit::Compensated, 0.2),
            ("bumpless", IntegratorInit::Bumpless, 0.0),
            ("bumpl+brk", IntegratorInit::Bumpless, 0.2),
        ] {
            let r = run(k_en, init, brake);
            println!(
                "{:<10} {:<12} {:>7.0e} {:>9} {:>9.1} {:>8} {:>9.2} {:>9}",
                name,
                method,
                k_en,
                r.first_contact.map_or("-".into(), |t| format!("{t:.3}")),
                r.peak,
                r.rebounds,
                r.zero_force_s,
                r.settle_s.map_or("no".into(), |t| format!("{t:.2}"))
            );
            let _ = r.switch_time;
        }
    }
}
