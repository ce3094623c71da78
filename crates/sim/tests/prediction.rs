//! The design predicts the arm: `softtouch_core::predict::predict_touch` on the elbow's
//! two-inertia model, with the arm's friction law, sensors (delay, encoder counts,
//! current noise) and current loop (`softtouch_sim::predict::touch_spec`), against the
//! simulated 3-DOF arm (rapier, gravity, the other joints, the plate), for the adaptive
//! contact loop at 1e3, 1e4 and 1e5 N·m/rad on the grid's plates at 0.25 rad/s.
//!
//! The settling time (5 % band) of both depends on the sensor noise's seed: a slow
//! residual swing of about 1 N·m sits near the band's edge (docs/adaptive.md, "The touch
//! prediction"). So the test compares the medians over three seeds, the same seeds for
//! both; and the impact peak, which does not depend on the seed.

use softtouch_core::predict::predict_touch;
use softtouch_sim::environment::contact_physics_dt;
use softtouch_sim::{ArmModel, EnvName, Method, ScenarioConfig, SurfaceParams};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn predicted_settling_and_peak_agree_with_the_arm_within_15_percent() {
    let model = ArmModel::bundled();
    for k_en in [1e3, 1e4, 1e5] {
        let (mut simulated, mut predicted) = (Vec::new(), Vec::new());
        let (mut peak_arm, mut peak_predicted) = (0.0, 0.0);
        for seed in 0..3 {
            let cfg = ScenarioConfig {
                env: EnvName::Custom,
                custom: SurfaceParams::for_joint_stiffness(k_en, &model)
                    .unwrap()
                    .into(),
                method: Method::Adaptive,
                duration: 6.0,
                physics_dt: contact_physics_dt(&model, k_en, 1e-3),
                seed,
                ..Default::default()
            };
            let arm = softtouch_sim::run(&model, &cfg).unwrap();
            simulated.push(arm.metrics.settle_s.expect("the arm settles"));
            let (c, spec) = softtouch_sim::predict::touch_spec(&model, &cfg).unwrap();
            let p = predict_touch(&c, &spec).unwrap();
            predicted.push(p.settle_s.expect("predicted to settle"));
            if seed == 0 {
                peak_arm = arm.metrics.peak_ratio.unwrap() * cfg.force_ref.abs();
                peak_predicted = p.peak;
            }
        }
        let (s, p) = (median(simulated.clone()), median(predicted.clone()));
        println!(
            "K_en {k_en:.0e}: settle predicted {predicted:.3?} (median {p:.3}) s, simulated \
             {simulated:.3?} (median {s:.3}) s; peak predicted {peak_predicted:.2}, simulated \
             {peak_arm:.2} N·m"
        );
        assert!(
            (p / s - 1.0).abs() <= 0.15,
            "K_en {k_en:.0e}: median settle predicted {p:.3} s, simulated {s:.3} s"
        );
        assert!(
            (peak_predicted / peak_arm - 1.0_f64).abs() <= 0.15,
            "K_en {k_en:.0e}: peak predicted {peak_predicted:.2}, simulated {peak_arm:.2} N·m"
        );
    }
}
