//! A scenario file's touch, period by period around first contact (a diagnostic):
//! `cargo run --release -p softtouch-sim --example scenario_trace -- FILE.toml [FROM_MS] [TO_MS] [EVERY_MS]`
//! prints, from `FROM_MS` before to `TO_MS` after first contact (defaults 5, 200 and 1), the
//! true contact torque, its estimate, the current command (as link-side torque), the motor
//! and link speeds (link side, rad/s), the link angle (rad), the mode and the hold reason
//! (`HoldReason::code`) of the touching joint, then the run's metrics.

use softtouch_sim::environment::PAPER_JOINT;
use softtouch_sim::{ArmModel, ScenarioConfig};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let path = args
        .get(1)
        .expect("usage: scenario_trace FILE.toml [FROM_MS] [TO_MS] [EVERY_MS]");
    let arg = |i: usize, d: f64| args.get(i).map_or(d, |s| s.parse().unwrap());
    let (from, to, every) = (arg(2, 5.0), arg(3, 200.0), arg(4, 1.0).max(1.0) as usize);
    let text = std::fs::read_to_string(path).unwrap();
    let cfg: ScenarioConfig = toml::from_str(&text).unwrap();
    let model = ArmModel::bundled();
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
        "{:>6} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8} {:>2} {:>2}",
        "ms", "F", "est", "u", "vM", "vL", "qL", "m", "h"
    );
    for k in 1..recs.len() {
        let ms = (k as f64 - first as f64) * dt * 1e3;
        if ms < -from || ms > to || k % every != 0 {
            continue;
        }
        let x = &recs[k];
        let vm = (x.motor_angle[j] - recs[k - 1].motor_angle[j]) / dt / d.gear_ratio;
        println!(
            "{ms:6.0} {:8.2} {:8.2} {:8.2} {:8.3} {:8.3} {:8.4} {:>2} {:>2}",
            x.contact_torque[j],
            x.est_external_torque[j],
            x.current_command[j] * to_torque,
            vm,
            x.link_speed[j],
            x.link_angle[j],
            x.mode[j],
            x.hold[j]
        );
    }
    println!("{:?}", r.metrics);
}
