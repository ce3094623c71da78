//! One grid cell's touch, period by period around first contact (a diagnostic):
//! `cargo run --release -p softtouch-sim --example touch_trace -- K_EN SPEED [METHOD] [FROM_MS] [TO_MS]`
//! prints, from `FROM_MS` before to `TO_MS` after first contact (defaults 5 and 60), the true
//! contact torque, its estimate, the current command (as link-side torque), the motor and
//! link speeds (link side) and the mode. `CTL`: a `[controller]` table (TOML); `SEED`: the
//! sensor noise's seed.

use softtouch_sim::environment::{contact_physics_dt, PAPER_JOINT};
use softtouch_sim::{ArmModel, EnvName, Method, ScenarioConfig, SurfaceParams};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |i: usize, d: f64| args.get(i).map_or(d, |s| s.parse().unwrap());
    let (k_en, speed) = (arg(1, 1e4), arg(2, 1.0));
    let method: Method = args
        .get(3)
        .map_or("adaptive", |s| s.as_str())
        .parse()
        .unwrap();
    let (from, to) = (arg(4, 5.0), arg(5, 60.0));
    let model = ArmModel::bundled();
    let cfg = ScenarioConfig {
        env: EnvName::Custom,
        custom: SurfaceParams::for_joint_stiffness(k_en, &model)
            .unwrap()
            .into(),
        physics_dt: contact_physics_dt(&model, k_en, 1e-3),
        method,
        duration: std::env::var("DUR").map_or(10.0, |v| v.parse().unwrap()),
        approach_speed: -speed,
        controller: toml::from_str(&std::env::var("CTL").unwrap_or_default()).unwrap(),
        seed: std::env::var("SEED").map_or(0, |v| v.parse().unwrap()),
        ..Default::default()
    };
    let r = softtouch_sim::run(&model, &cfg).unwrap();
    let j = PAPER_JOINT;
    let d = &model.joint_drives()[j];
    let to_torque = d.gear_ratio * d.torque_constant;
    let recs = &r.records;
    let first = recs
        .iter()
        .position(|x| x.contact_torque[j] != 0.0)
        .unwrap_or(0);
    let dt = cfg.control_dt;
    println!(
        "{:>6} {:>8} {:>8} {:>8} {:>8} {:>8} {:>2}",
        "ms", "F", "est", "u", "vM", "vL", "m"
    );
    for k in 1..recs.len() {
        let ms = (k as f64 - first as f64) * dt * 1e3;
        if ms < -from || ms > to {
            continue;
        }
        let x = &recs[k];
        let vm = (x.motor_angle[j] - recs[k - 1].motor_angle[j]) / dt / d.gear_ratio;
        println!(
            "{ms:6.0} {:8.2} {:8.2} {:8.2} {:8.3} {:8.3} {:>2}",
            x.contact_torque[j],
            x.est_external_torque[j],
            x.current_command[j] * to_torque,
            vm,
            x.link_speed[j],
            x.mode[j]
        );
    }
    println!("{:?}", r.metrics);
}
