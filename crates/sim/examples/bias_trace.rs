//! The raw external-torque estimate in the approach, for designing the online bias's
//! learning gate (`docs/observers.md`, "The online bias"): prints one CSV line per control
//! period (time, per joint the estimate, the true contact torque, the observed link speed,
//! the mode).
//! `cargo run --release -p softtouch-sim --example bias_trace -- grid K_EN SPEED [bias 0|1]`
//! or `-- env concrete|styrofoam MASS_SCALE PAYLOAD_KG [bias 0|1]` (adaptive method).

use softtouch_sim::controller::ModelError;
use softtouch_sim::environment::contact_physics_dt;
use softtouch_sim::{ArmModel, EnvName, Method, ScenarioConfig, SurfaceParams};

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let model = ArmModel::bundled();
    let num = |i: usize| -> f64 { a[i].parse().expect("a number") };
    let (mut cfg, bias) = match a[0].as_str() {
        "grid" => {
            let (k, v) = (num(1), num(2));
            let base = ScenarioConfig::default();
            (
                ScenarioConfig {
                    env: EnvName::Custom,
                    custom: SurfaceParams::for_joint_stiffness(k, &model)
                        .unwrap()
                        .into(),
                    method: Method::Adaptive,
                    approach_speed: -v,
                    physics_dt: contact_physics_dt(&model, k, base.control_dt),
                    ..base
                },
                a.get(3).is_some_and(|s| s == "1"),
            )
        }
        _ => {
            let env = match a[1].as_str() {
                "concrete" => EnvName::Concrete,
                _ => EnvName::Styrofoam,
            };
            (
                ScenarioConfig {
                    model_error: ModelError {
                        mass_scale: num(2),
                        payload_mass: num(3),
                        ..Default::default()
                    },
                    ..ScenarioConfig::paper(env, Method::Adaptive)
                },
                a.get(4).is_some_and(|s| s == "1"),
            )
        }
    };
    cfg.duration = 10.0;
    if bias {
        cfg.controller = toml::from_str("[online_bias]\nenabled = true").unwrap();
    }
    let r = softtouch_sim::run(&model, &cfg).unwrap();
    println!("t,e0,e1,e2,c0,c1,c2,w0,w1,w2,m0,m1,m2,rf0,rf1,rf2,touch,h0,h1,h2");
    for x in &r.records {
        println!(
            "{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{},{},{},{:.6},{:.6},{:.6},{},{},{},{}",
            x.t,
            x.est_external_torque[0],
            x.est_external_torque[1],
            x.est_external_torque[2],
            x.contact_torque[0],
            x.contact_torque[1],
            x.contact_torque[2],
            x.est_link_speed[0],
            x.est_link_speed[1],
            x.est_link_speed[2],
            x.mode[0],
            x.mode[1],
            x.mode[2],
            x.reference[0],
            x.reference[1],
            x.reference[2],
            r.touch_joint,
            x.hold[0],
            x.hold[1],
            x.hold[2]
        );
    }
}
