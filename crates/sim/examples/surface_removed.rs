//! The surface taken away in force control: how long until the joint holds, and how far
//! it travelled by then, per preset surface and method.
//! `cargo run --release -p softtouch-sim --example surface_removed`

use softtouch_sim::environment::PAPER_JOINT;
use softtouch_sim::scenario::{FaultEvent, FaultKind};
use softtouch_sim::{ArmModel, EnvName, Method, ScenarioConfig};

fn main() {
    let model = ArmModel::bundled();
    let j = PAPER_JOINT;
    println!(
        "{:<10} {:<9} {:>9} {:>9} {:>10}",
        "surface", "method", "detect s", "travel", "final mode"
    );
    for env in [EnvName::Concrete, EnvName::Styrofoam, EnvName::Cardboard] {
        for method in [Method::Proposed, Method::Adaptive] {
            let cfg = ScenarioConfig {
                env,
                method,
                duration: 8.0,
                faults: vec![FaultEvent {
                    kind: FaultKind::RemoveSurface,
                    at: 5.0,
                    duration: 0.0,
                    joint: j,
                    value: 0.0,
                }],
                ..Default::default()
            };
            let r = softtouch_sim::run(&model, &cfg).unwrap();
            let k0 = r.records.iter().position(|x| x.t >= 5.0).unwrap();
            let a0 = r.records[k0].link_angle[j];
            let hold = r.records[k0..].iter().position(|x| x.mode[j] == 2);
            let (t, travel) = match hold {
                Some(h) => (
                    format!("{:.3}", r.records[k0 + h].t - 5.0),
                    (r.records[k0 + h].link_angle[j] - a0).abs(),
                ),
                None => (
                    "never".into(),
                    (r.records.last().unwrap().link_angle[j] - a0).abs(),
                ),
            };
            let max_travel = r.records[k0..]
                .iter()
                .map(|x| (x.link_angle[j] - a0).abs())
                .fold(0.0, f64::max);
            println!(
                "{:<10} {:<9} {:>9} {:>9.4} {:>10} (max travel {:.4})",
                env.name(),
                method.name(),
                t,
                travel,
                r.records.last().unwrap().mode[j],
                max_travel
            );
        }
    }
}
