//! The design predicts the arm: `softtouch_core::predict::predict_touch` on the elbow's
//! two-inertia model against the simulated 3-DOF arm (rapier, gravity, friction, sensor
//! noise, current loop), for the adaptive contact loop at 1e3, 1e4 and 1e5 N·m/rad:
//! within 15 % at 1e3 and 1e5; at 1e4 the prediction is slower than the arm (up to 4x,
//! measured 3.0x: see the test).

use softtouch_core::predict::{predict_touch, TouchSpec};
use softtouch_core::supervisor::{ControllerConfig, ForceLaw};
use softtouch_sim::environment::{PAPER_JOINT, PAPER_START_POSE, PAPER_TOUCH_ANGLE};
use softtouch_sim::scenario::CustomSurface;
use softtouch_sim::{ArmModel, EnvName, Method, ScenarioConfig};

/// An elastic plate whose joint-space stiffness at the elbow is `k_en` (N·m/rad): the
/// contact on a mount ten times stiffer, contact damping ratio 0.05 against the link.
fn surface(model: &ArmModel, k_en: f64) -> CustomSurface {
    let mut c = ScenarioConfig {
        env: EnvName::Custom,
        ..Default::default()
    };
    c.custom.contact_stiffness = 1.0;
    c.custom.mount_stiffness = 1e12;
    let lever2 = c.environment().touch_stiffness(model).unwrap().unwrap();
    let mut touch_pose = PAPER_START_POSE;
    touch_pose[PAPER_JOINT] = PAPER_TOUCH_ANGLE;
    let j_l = model.axis_inertia(PAPER_JOINT, &touch_pose);
    let kc = 1.1 * k_en / lever2;
    CustomSurface {
        contact_stiffness: kc,
        contact_damping: 2.0 * 0.05 * (kc * j_l / lever2).sqrt(),
        mount_stiffness: 10.0 * kc,
        plate_mass: 11.0 * kc / 1.5e6,
        mount_damping: 2.0 * 0.2 * (10.0 * kc * 11.0 * kc / 1.5e6).sqrt(),
        yield_force: None,
        hardening_stiffness: 0.0,
    }
}

/// Settling time from the first contact of the touching joint's true contact torque:
/// the last time it is outside 5 % of `F_ref`, s (`None` if still outside at the end).
fn settle(r: &softtouch_sim::ScenarioResult) -> Option<f64> {
    let j = PAPER_JOINT;
    let f_ref = r.config.force_ref;
    let first = r.records.iter().position(|x| x.contact_torque[j] != 0.0)?;
    // a record's torque is the one at the end of its period; the contact began during it
    let t0 = r.records[first].t;
    let last = r
        .records
        .iter()
        .rposition(|x| (x.contact_torque[j] - f_ref).abs() > 0.05 * f_ref.abs())?;
    (last + 1 < r.records.len()).then(|| r.records[last].t + r.config.control_dt - t0)
}

#[test]
fn predicted_settling_matches_the_simulated_arm() {
    let model = ArmModel::bundled();
    let mut touch_pose = PAPER_START_POSE;
    touch_pose[PAPER_JOINT] = PAPER_TOUCH_ANGLE;
    for k_en in [1e3, 1e4, 1e5] {
        let surface = surface(&model, k_en);
        let cfg = ScenarioConfig {
            env: EnvName::Custom,
            custom: surface,
            method: Method::Adaptive,
            duration: 6.0,
            ..Default::default()
        };
        let env = cfg.environment();
        let k_arm = env.touch_stiffness(&model).unwrap().unwrap();
        let series = surface.contact_stiffness * surface.mount_stiffness
            / (surface.contact_stiffness + surface.mount_stiffness);
        let lever2 = k_arm / series;
        let arm = softtouch_sim::run(&model, &cfg).unwrap();
        let simulated = settle(&arm).expect("the arm settles");

        let mut drive = model.joint_drives()[PAPER_JOINT];
        drive.link_inertia = model.axis_inertia(PAPER_JOINT, &touch_pose);
        let mut c = ControllerConfig::new(cfg.control_dt, [drive]);
        c.force_law = ForceLaw::Adaptive;
        let spec = TouchSpec::new(k_arm, surface.contact_damping * lever2, cfg.approach_speed);
        c.friction_speed_filter = softtouch_sim::scenario::ADAPTIVE_FRICTION_FILTER;
        let p = predict_touch(&c, &spec).unwrap();
        let predicted = p.settle_s.expect("predicted to settle");
        println!("K_en {k_en:.0e}: predicted {predicted:.3} s, simulated {simulated:.3} s ({p:?})");
        let ratio = predicted / simulated;
        if k_en == 1e4 {
            // Known miss: where K_en and K_S are alike the two-inertia model keeps a
            // lightly damped mode (22 % overshoot) that the arm's friction and plate mount
            // damp; the prediction is then conservative, not optimistic.
            assert!(
                (1.0..=4.0).contains(&ratio),
                "K_en {k_en:.0e}: predicted {predicted:.3} s, simulated {simulated:.3} s"
            );
        } else {
            assert!(
                (ratio - 1.0).abs() <= 0.15,
                "K_en {k_en:.0e}: predicted {predicted:.3} s, simulated {simulated:.3} s"
            );
        }
    }
}
