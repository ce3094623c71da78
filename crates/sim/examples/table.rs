//! Prints the touch benchmark on the bundled arm (all envs × methods).
//! `cargo run --release -p softtouch-sim --example table`
use softtouch_sim::{run, ArmModel, EnvName, Method, ScenarioConfig};

fn main() {
    let model = ArmModel::bundled();
    let side = std::env::var("SIDE").unwrap_or_default();
    println!(
        "{:<10} {:<9} {:>6} {:>6} {:>4} {:>7} {:>7} {:>8} {:>8} {:>6}",
        "env", "method", "t0", "peak", "reb", "zero_s", "settle", "steady", "est_rms", "floor"
    );
    for env in EnvName::PAPER {
        for method in Method::ALL {
            let mut cfg = ScenarioConfig::paper(env, method);
            if side == "link" {
                cfg.force_side = softtouch_sim::scenario::SideConfig::Link;
            }
            if let Ok(v) = std::env::var("PHYS_DT") {
                cfg.physics_dt = v.parse().unwrap();
            }
            if let Ok(v) = std::env::var("SPEED_BW") {
                cfg.speed_bandwidth = v.parse().unwrap();
            }
            if let Ok(v) = std::env::var("BRAKE_GAIN") {
                cfg.brake_gain = v.parse().unwrap();
            }
            let r = run(&model, &cfg).unwrap();
            let m = r.metrics;
            let f = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.2}"));
            println!(
                "{:<10} {:<9} {:>6} {:>6} {:>4} {:>7} {:>7} {:>8} {:>8} {:>6}",
                env.name(),
                method.name(),
                f(m.first_contact_s),
                f(m.peak_ratio),
                m.rebounds.map_or("-".into(), |v| v.to_string()),
                f(m.zero_force_s),
                f(m.settle_s),
                f(m.steady_err_ratio),
                f(m.est_rms_ratio),
                f(m.floor_ratio)
            );
        }
    }
}
