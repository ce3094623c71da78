//! The estimate in free space at the start of a run (the start-up transient):
//! `cargo run --release -p softtouch-sim --example free_space -- [observer_bandwidth]
//! [speed_bandwidth] [delay_samples] [compensate_delay 0|1]` (defaults 300 100 1 0).

use softtouch_sim::environment::PAPER_JOINT;
use softtouch_sim::{ArmModel, EnvName, Method, ScenarioConfig};

fn main() {
    let args: Vec<f64> = std::env::args()
        .skip(1)
        .map(|a| a.parse().unwrap())
        .collect();
    let cfg = ScenarioConfig {
        env: EnvName::None,
        method: Method::Adaptive,
        duration: 1.0,
        sensor: softtouch_sim::scenario::SensorConfig {
            delay_samples: args.get(2).copied().unwrap_or(1.0) as usize,
            ..Default::default()
        },
        controller: toml::from_str(&format!(
            "observer_bandwidth = {:?}\nspeed_bandwidth = {:?}\ncompensate_delay = {}",
            args.first().copied().unwrap_or(300.0),
            args.get(1).copied().unwrap_or(100.0),
            args.get(3).is_some_and(|v| *v != 0.0)
        ))
        .unwrap(),
        ..Default::default()
    };
    let r = softtouch_sim::run(&ArmModel::bundled(), &cfg).unwrap();
    for d in ArmModel::bundled().joint_drives() {
        println!(
            "resonance {:.1} rad/s, anti-resonance {:.1} rad/s",
            d.resonance(),
            d.anti_resonance()
        );
    }
    let j = PAPER_JOINT;
    let worst = r
        .records
        .iter()
        .map(|x| x.est_external_torque[j].abs())
        .fold(0.0, f64::max);
    for x in r
        .records
        .iter()
        .skip(std::env::var("SKIP").map_or(0, |v| v.parse().unwrap()))
        .take(60)
    {
        println!(
            "{:.3} est {:8.3} {:8.3} {:8.3} mode {:?} I {:7.3} {:7.3} {:7.3}",
            x.t,
            x.est_external_torque[0],
            x.est_external_torque[1],
            x.est_external_torque[2],
            x.mode,
            x.current_command[0],
            x.current_command[1],
            x.current_command[2]
        );
    }
    println!("largest |estimate| at the elbow in free space: {worst:.2} N·m");
}
