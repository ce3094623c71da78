//! The predicted settling time (`softtouch_core::predict`, on the bundled arm's elbow with
//! its friction, sensors and current loop: `softtouch_sim::predict::touch_spec`) over the
//! grid's surfaces, for a `[controller]` table given as TOML in `CTL` (default: none), at
//! 0.25 and 1 rad/s: per cell the median over sensor-noise seeds 0-4 and the range, s
//! (9.00: not settled within 3 s of first contact; 99: the prediction refused the case).
//! A quick look at a configuration before running the arm's grid:
//! `CTL='contact = { bandwidth = 20.0 }' cargo run --release -p softtouch-sim --example predict_sweep`

use softtouch_core::predict::predict_touch;
use softtouch_sim::environment::contact_physics_dt;
use softtouch_sim::{ArmModel, EnvName, Method, ScenarioConfig, SurfaceParams};

fn main() {
    let model = ArmModel::bundled();
    let ctl = std::env::var("CTL").unwrap_or_default();
    let controller: toml::Table = toml::from_str(&ctl).expect("CTL: a [controller] table");
    println!("CTL = {ctl:?}");
    for v in [0.25, 1.0] {
        for k_en in [1e2, 1e3, 1e4, 1e5, 1e6] {
            let mut s = Vec::new();
            for seed in 0..5 {
                let cfg = ScenarioConfig {
                    env: EnvName::Custom,
                    custom: SurfaceParams::for_joint_stiffness(k_en, &model)
                        .unwrap()
                        .into(),
                    method: Method::Adaptive,
                    approach_speed: -v,
                    physics_dt: contact_physics_dt(&model, k_en, 1e-3),
                    controller: controller.clone(),
                    seed,
                    ..Default::default()
                };
                let (c, spec) = softtouch_sim::predict::touch_spec(&model, &cfg).unwrap();
                s.push(match predict_touch(&c, &spec) {
                    Ok(p) => p.settle_s.unwrap_or(9.0),
                    Err(_) => 99.0,
                });
            }
            s.sort_by(f64::total_cmp);
            println!(
                "K_en {k_en:.0e} N·m/rad, {v} rad/s: settle {:.2} s ({:.2}-{:.2})",
                s[2], s[0], s[4]
            );
        }
    }
}
