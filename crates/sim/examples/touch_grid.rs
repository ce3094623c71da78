//! Quick look at a touch over surface stiffness and approach speed for a few methods
//! (the full benchmark is `softtouch bench-touch --grid`).
//! `cargo run --release -p softtouch-sim --example touch_grid -- [methods] [stiffness] [speeds]`

use softtouch_sim::environment::{contact_physics_dt, PAPER_JOINT};
use softtouch_sim::{ArmModel, EnvName, Method, ScenarioConfig, SurfaceParams};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let methods: Vec<Method> = args
        .get(1)
        .map_or("proposed,adaptive", |s| s.as_str())
        .split(',')
        .map(|m| m.parse().unwrap())
        .collect();
    let ks: Vec<f64> = args
        .get(2)
        .map_or("1e2,1e3,1e4,1e5,1e6", |s| s.as_str())
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    let vs: Vec<f64> = args
        .get(3)
        .map_or("0.25,0.5,1.0", |s| s.as_str())
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    let bw: f64 = std::env::var("BW")
        .ok()
        .map_or(30.0, |v| v.parse().unwrap());
    let model = ArmModel::bundled();
    println!(
        "{:<9} {:>7} {:>5} {:>7} {:>7} {:>7} {:>7} {:>6} {:>8} {:>8}",
        "method", "K_en", "v", "contact", "switch", "settle", "peak", "sep", "mean", "rip"
    );
    for &m in &methods {
        for &k in &ks {
            for &v in &vs {
                let cfg = ScenarioConfig {
                    env: EnvName::Custom,
                    custom: SurfaceParams::for_joint_stiffness(k, &model)
                        .unwrap()
                        .into(),
                    physics_dt: contact_physics_dt(&model, k, 1e-3),
                    method: m,
                    approach_speed: -v,
                    controller: toml::from_str(&format!("contact = {{ bandwidth = {bw:?} }}"))
                        .unwrap(),
                    ..Default::default()
                };
                let r = softtouch_sim::run(&model, &cfg).unwrap();
                let recs = &r.records;
                let j = PAPER_JOINT;
                if std::env::var("TRACE").is_ok() {
                    for rec in recs.iter().step_by(
                        std::env::var("STEP")
                            .ok()
                            .map_or(10, |v| v.parse().unwrap()),
                    ) {
                        if rec.contact_torque[j] != 0.0 || rec.mode[j] != 0 {
                            println!(
                                "{:.3} F {:8.2} est {:8.2} I {:7.3} wL {:7.3} m{} sref {:8.3}",
                                rec.t,
                                rec.contact_torque[j],
                                rec.est_external_torque[j],
                                rec.current_command[j],
                                rec.link_speed[j],
                                rec.mode[j],
                                rec.speed_ref
                            );
                        }
                    }
                }
                let first = recs.iter().position(|r| r.contact_torque[j] != 0.0);
                let sw = recs.iter().position(|r| r.mode[j] == 1);
                let peak = recs
                    .iter()
                    .map(|r| -r.contact_torque[j])
                    .fold(0.0, f64::max);
                let mut sep = 0;
                let mut last_outside = None;
                if let Some(f) = first {
                    for w in f + 1..recs.len() {
                        if recs[w].contact_torque[j] == 0.0 && recs[w - 1].contact_torque[j] != 0.0
                        {
                            sep += 1;
                        }
                        if (recs[w].contact_torque[j] + 20.0).abs() > 1.0 {
                            last_outside = Some(w);
                        }
                    }
                }
                let tail = &recs[recs.len() - 1000..];
                let mean = tail.iter().map(|r| r.contact_torque[j]).sum::<f64>() / 1000.0;
                let rip = (tail
                    .iter()
                    .map(|r| (r.contact_torque[j] - mean).powi(2))
                    .sum::<f64>()
                    / 1000.0)
                    .sqrt();
                let t = |i: Option<usize>| i.map_or("-".into(), |i| format!("{:.3}", recs[i].t));
                let settle = match (first, last_outside) {
                    (Some(f), Some(l)) if l + 1 < recs.len() => {
                        format!("{:.3}", recs[l].t - recs[f].t)
                    }
                    (Some(_), None) => "0".into(),
                    (Some(_), Some(_)) => "never".into(),
                    _ => "-".into(),
                };
                let modes: String = recs.last().map_or(String::new(), |r| r.mode[j].to_string());
                println!(
                    "{:<9} {:>7.0e} {:>5} {:>7} {:>7} {:>7} {:>7.1} {:>6} {:>8.2} {:>8.3} m{}",
                    m.name(),
                    k,
                    v,
                    t(first),
                    t(sw),
                    settle,
                    peak,
                    sep,
                    mean,
                    rip,
                    modes
                );
            }
        }
    }
}
