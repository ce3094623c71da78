//! How low an impact peak any controller could reach, per grid cell, from the grid's floor
//! model ([`softtouch_sim::impact::PassiveImpact`]: the passive two-inertia joint until a
//! reaction time, then the motor pulling back with the drive's whole torque). Printed over
//! `max(|F_ref|, floor)` beside a run of `METHOD` (default adaptive):
//! - `at_react`: the force reached at the floor's reaction time (the true torque passes
//!   |F_th|, plus one period and the sensor delay): the floor's definition before the
//!   pull-back was counted;
//! - `best@sw`: the best peak with the pull-back from the run's own switch (if it is above
//!   1.10, the estimate's lag decides the peak, not the law after the switch);
//! - `run`: the run's peak.
//!
//! `cargo run --release -p softtouch-sim --example impact_bound -- [K,...] [V,...]`

use softtouch_sim::environment::{contact_physics_dt, PAPER_JOINT};
use softtouch_sim::impact::PassiveImpact;
use softtouch_sim::{ArmModel, EnvName, Method, ScenarioConfig, SurfaceParams};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let list = |i: usize, d: &str| -> Vec<f64> {
        args.get(i)
            .map_or(d, |s| s.as_str())
            .split(',')
            .map(|v| v.parse().expect("a number"))
            .collect()
    };
    let method: Method = std::env::var("METHOD")
        .unwrap_or("adaptive".into())
        .parse()
        .expect("a method name");
    let model = ArmModel::bundled();
    println!(
        "{:>7} {:>5} {:>10} {:>9} {:>8} {:>8} {:>6}",
        "K_en", "v", "floor N·m", "at_react", "t_sw ms", "best@sw", "run"
    );
    for k_en in list(1, "1e2,1e3,1e4,1e5,1e6") {
        for v in list(2, "0.25,0.5,1.0") {
            let cfg = ScenarioConfig {
                env: EnvName::Custom,
                custom: SurfaceParams::for_joint_stiffness(k_en, &model)
                    .expect("a stiffness")
                    .into(),
                physics_dt: contact_physics_dt(&model, k_en, 1e-3),
                method,
                approach_speed: -v,
                ..Default::default()
            };
            let p = PassiveImpact::new(&model, &cfg.environment())
                .expect("a touch placement")
                .expect("a surface");
            if k_en == 1e2 && v == 0.25 {
                eprintln!(
                    "J_L {:.3} kg·m², J_M R_g² {:.3} kg·m², K_S {} N·m/rad, pull-back {:.0} N·m (joint {PAPER_JOINT})",
                    p.link_inertia, p.motor_inertia, p.joint_stiffness, p.retract_torque
                );
            }
            let blind = cfg.control_dt * (1 + cfg.sensor.delay_samples) as f64;
            let floor = p.floor(v, cfg.switch_threshold, blind);
            let scale = floor.max(cfg.force_ref.abs());
            let at_react = p.force_at_reaction(v, cfg.switch_threshold, blind);
            let m = softtouch_sim::run(&model, &cfg).expect("a run").metrics;
            let t_sw = m.switch_s.unwrap_or(f64::NAN) - m.first_contact_s.unwrap_or(f64::NAN);
            let best_sw = p.peak_with_retract(v, t_sw);
            println!(
                "{k_en:7.0e} {v:5} {floor:10.2} {:9.2} {:8.1} {:8.2} {:6.2}",
                at_react / scale,
                t_sw * 1e3,
                best_sw / scale,
                m.peak_ratio.unwrap_or(f64::NAN) * cfg.force_ref.abs() / scale
            );
        }
    }
}
