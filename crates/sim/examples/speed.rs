//! Wall time of a 10 s open-loop run at the default physics step (release build):
//! the elbow is driven from the paper's start pose into the concrete plate with a constant
//! current (no approach-speed control, so the impact is far harder than the paper's).
//!
//! `cargo run --release -p softtouch-sim --example speed`

use std::time::Instant;

use softtouch_sim::environment::PAPER_JOINT;
use softtouch_sim::{ArmModel, EnvironmentConfig, Sim, SimOptions};

fn main() {
    let model = ArmModel::bundled();
    let opts = SimOptions::default();
    let env = EnvironmentConfig::concrete();
    println!(
        "K_en at the touch: concrete {:.3e}, styrofoam {:.3e}, cardboard {:.3e} N m/rad",
        env.touch_stiffness(&model).unwrap().unwrap(),
        EnvironmentConfig::styrofoam()
            .touch_stiffness(&model)
            .unwrap()
            .unwrap(),
        EnvironmentConfig::cardboard()
            .touch_stiffness(&model)
            .unwrap()
            .unwrap()
    );
    for (i, d) in model.joint_drives().iter().enumerate() {
        println!(
            "joint{}: J_L(ref) {:.3} kg m^2, R_g^2 J_M {:.3} kg m^2, resonance {:.2} Hz, anti-resonance {:.2} Hz",
            i + 1,
            d.link_inertia,
            d.reflected_rotor_inertia(),
            d.resonance() / (2.0 * std::f64::consts::PI),
            d.anti_resonance() / (2.0 * std::f64::consts::PI)
        );
    }
    let mut sim = Sim::new(&model, env, opts).unwrap();
    let hold = sim.holding_current();
    let m0 = sim.truth().motor_angle;
    let d = &model.joints[PAPER_JOINT].drive;
    let steps = (10.0 / opts.control_dt).round() as usize;
    let t0 = Instant::now();
    let mut peak: f64 = 0.0;
    for _ in 0..steps {
        // Joints 1-2 held by a motor-side PD on the true motor angle (link-side 2e4 N m/rad,
        // 200 N m s/rad); the elbow gets a constant -20 N m on top of its holding current.
        let g = sim.truth();
        let mut cmd = hold;
        for j in 0..PAPER_JOINT {
            let dj = &model.joints[j].drive;
            let r2 = dj.gear_ratio * dj.gear_ratio;
            let tm = -(2e4 / r2) * (g.motor_angle[j] - m0[j]) - (200.0 / r2) * g.motor_speed[j];
            cmd[j] += tm / dj.torque_constant;
        }
        cmd[PAPER_JOINT] -= 20.0 / (d.gear_ratio * d.torque_constant);
        sim.step(cmd);
        peak = peak.min(sim.truth().contact_torque[PAPER_JOINT]);
    }
    let wall = t0.elapsed().as_secs_f64();
    let t = sim.truth();
    println!(
        "10 s simulated at physics_dt {:.1e} s in {:.3} s wall: {:.1}x real time ({:.2} us per physics step)",
        opts.physics_dt,
        wall,
        10.0 / wall,
        wall / (10.0 / opts.physics_dt) * 1e6
    );
    println!(
        "open loop -20 N m into concrete: peak contact torque {:.2} N m, final {:.2} N m",
        peak, t.contact_torque[PAPER_JOINT]
    );
}
