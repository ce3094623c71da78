//! Identification of the arm's model from its motor currents and angles
//! (`softtouch_sim::identify`), on the simulated arm with its sensor noise.

use softtouch_sim::controller::{with_payload, ModelError};
use softtouch_sim::identify::{
    gravity_parameters, gravity_regressor, identify, true_base_gravity, GravityBasis, Identified,
    IdentifyConfig, IdentifyMode,
};
use softtouch_sim::{ArmModel, SimError};

#[test]
fn gravity_regressor_reproduces_the_gravity_torque() {
    let arm = with_payload(&ArmModel::bundled(), 1.7);
    let p = gravity_parameters(&arm);
    for q in [[0.0, 0.0, 0.0], [0.3, -0.7, 1.1], [-2.0, 1.5, -2.0]] {
        let c = arm.gravity_torque(&q);
        let y = gravity_regressor(&arm, &q) * p;
        for i in 0..3 {
            assert!(
                (y[i] - c[i]).abs() < 1e-9,
                "{q:?} joint {i}: {} vs {}",
                y[i],
                c[i]
            );
        }
    }
}

#[test]
fn the_bundled_arm_has_four_base_gravity_parameters() {
    let b = GravityBasis::of(&ArmModel::bundled());
    assert_eq!(
        b.names,
        [
            "forearm m·c_x",
            "forearm m·c_z",
            "upper_arm m·c_x",
            "upper_arm m·c_z + 0.4500·forearm m",
        ]
    );
}

fn rel(a: f64, b: f64, scale: f64) -> f64 {
    (a - b).abs() / scale
}

#[test]
fn links_mode_recovers_the_gravity_terms_within_2_percent() {
    let arm = ArmModel::bundled();
    // The prior is 30 % heavy; the arm is the URDF.
    let cfg = IdentifyConfig {
        model_error: ModelError {
            mass_scale: 1.3,
            ..Default::default()
        },
        ..Default::default()
    };
    let id = identify(&arm, &cfg).unwrap();
    let truth = true_base_gravity(&arm, 0.0);
    // A term that is zero is compared against the largest term of its link's joint.
    let scale = truth.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for (k, e) in id.gravity.iter().enumerate() {
        let s = if truth[k].abs() > 0.05 * scale {
            truth[k].abs()
        } else {
            scale
        };
        let r = rel(e.value, truth[k], s);
        println!(
            "{}: {:.5} (true {:.5}, prior {:.5}, std {:.1e}) err {:.3} %",
            e.name,
            e.value,
            truth[k],
            e.prior,
            e.std,
            100.0 * r
        );
        assert!(r < 0.02, "{}: {} vs {}", e.name, e.value, truth[k]);
    }
    // Friction: Coulomb within 3 %, viscous within 15 % (its column is the most
    // correlated with the prior's wrong inertia).
    for (e, j) in id.coulomb.iter().zip(&arm.joints) {
        println!("{}: {:.3} (true {})", e.name, e.value, j.friction);
        assert!(
            (e.value - j.friction).abs() < 0.03 * j.friction,
            "{}",
            e.name
        );
    }
    for (e, j) in id.viscous.iter().zip(&arm.joints) {
        println!("{}: {:.3} (true {})", e.name, e.value, j.damping);
        assert!((e.value - j.damping).abs() < 0.15 * j.damping, "{}", e.name);
    }
    println!("residuals {:?}", id.residuals);
}

#[test]
fn payload_mode_recovers_a_2_kg_payload_within_3_percent() {
    let arm = ArmModel::bundled();
    let cfg = IdentifyConfig {
        mode: IdentifyMode::Payload,
        model_error: ModelError {
            payload_mass: 2.0,
            ..Default::default()
        },
        ..Default::default()
    };
    let id = identify(&arm, &cfg).unwrap();
    let p = id.payload.clone().unwrap();
    println!("payload {p:?}, not identifiable {:?}", id.not_identifiable);
    for e in &id.gravity {
        println!("{}: {:.5} std {:.1e}", e.name, e.value, e.std);
    }
    for e in id.coulomb.iter().chain(&id.viscous) {
        println!("{}: {:.3}", e.name, e.value);
    }
    println!("residuals {:?}", id.residuals);
    assert!((p.mass - 2.0).abs() < 0.03 * 2.0, "{}", p.mass);
    let tip = arm.tool.center;
    // The centre of mass within 1 cm (x, z; y is not identifiable on this arm).
    assert!((p.com[0] - tip.x).abs() < 0.01, "{:?}", p.com);
    assert!((p.com[2] - tip.z).abs() < 0.01, "{:?}", p.com);
    assert_eq!(p.com[1], 0.0);
    assert!(id.not_identifiable[0].starts_with("payload m·c_y"));
    // The file round trip.
    let text = id.to_toml();
    let back = Identified::from_toml_str(&text, "x.toml").unwrap();
    assert_eq!(back, id);
    back.link_chain(&arm, "x.toml").unwrap();
}

#[test]
fn an_unexcited_parameter_is_refused_by_name() {
    let arm = ArmModel::bundled();
    let mut cfg = IdentifyConfig::default();
    cfg.excitation.amplitude[2] = 0.0;
    let e = identify(&arm, &cfg).unwrap_err().to_string();
    assert!(
        e.contains("joint3 friction") && e.contains("not identifiable"),
        "{e}"
    );
    // The upper arm kept vertical: its first moment along its axis and the forearm's
    // mass (one base parameter) give no torque.
    let mut cfg = IdentifyConfig {
        mode: IdentifyMode::Payload,
        ..Default::default()
    };
    cfg.model_error.payload_mass = 2.0;
    cfg.excitation.amplitude[1] = 0.0;
    cfg.excitation.amplitude[2] = 0.0;
    let e: SimError = identify(&arm, &cfg).unwrap_err();
    let e = e.to_string();
    assert!(e.contains("not identifiable"), "{e}");
}

/// `model_error.mass_scale` changes the controller's model and not the arm;
/// `payload_mass` changes the arm and not the controller's model; an identified model
/// file replaces the controller's model.
#[test]
fn model_error_changes_the_controllers_model_and_not_the_arm() {
    use softtouch_sim::{EnvName, Method, Records, Scenario, ScenarioConfig};
    let arm = ArmModel::bundled();
    let at_rest = |me: ModelError, id: Option<&Identified>| {
        let cfg = ScenarioConfig {
            duration: 1.0,
            env: EnvName::None,
            model_error: me,
            ..ScenarioConfig::paper(EnvName::Concrete, Method::Proposed)
        };
        let mut s = Scenario::with_controller_model(&arm, &cfg, Records::Keep, id).unwrap();
        s.run_to_end();
        let r = s.finish();
        // The arm at rest at the start: its first measured motor angle is set by the arm's
        // gravity alone (the static equilibrium the sim starts in); the
        // estimate of the external torque (none) shows the model's gravity error.
        let first = r.records[0];
        let last = r.records[r.records.len() - 1];
        (
            first.measured_motor_angle,
            last.est_external_torque,
            last.link_angle,
        )
    };
    let (m0, e0, q0) = at_rest(ModelError::default(), None);
    let heavy = ModelError {
        mass_scale: 1.3,
        ..Default::default()
    };
    let (m1, e1, _) = at_rest(heavy, None);
    assert_eq!(m0, m1, "mass_scale must not change the simulated arm");
    let c = arm.gravity_torque(&q0);
    for i in 1..3 {
        // The estimate is off by the extra 30 % of gravity the model believes in.
        assert!(
            (e1[i] - e0[i] + 0.3 * c[i]).abs() < 0.05 * c[i].abs(),
            "joint {i}: {} vs {} (c = {})",
            e1[i],
            e0[i],
            c[i]
        );
    }
    let payload = ModelError {
        payload_mass: 2.0,
        ..Default::default()
    };
    let (m2, e2, _) = at_rest(payload, None);
    assert_ne!(m0[2], m2[2], "payload_mass must load the simulated arm");
    let cp = with_payload(&arm, 2.0).gravity_torque(&q0);
    assert!(
        (e2[2] - e0[2] - (cp[2] - c[2])).abs() < 0.05 * (cp[2] - c[2]).abs(),
        "{} vs {}",
        e2[2],
        e0[2]
    );
    // An identified model of the loaded arm removes the payload's error.
    let id = identify(
        &arm,
        &IdentifyConfig {
            mode: IdentifyMode::Payload,
            model_error: payload,
            ..Default::default()
        },
    )
    .unwrap();
    let (m3, e3, _) = at_rest(payload, Some(&id));
    assert_eq!(m2, m3);
    assert!(
        (e3[2] - e0[2]).abs() < 0.02 * (cp[2] - c[2]).abs(),
        "{} vs {}",
        e3[2],
        e0[2]
    );
}

#[test]
fn the_excitation_respects_the_urdf_speed_limits_and_a_model_names_its_arm() {
    use softtouch_sim::identify::Excitation;
    let arm = ArmModel::bundled();
    // The URDF's `<limit velocity>`: 3.14, 2.62, 3.14 rad/s.
    let v = arm.joints.each_ref().map(|j| j.velocity_limit);
    assert_eq!(v[1], 2.62);
    assert!(
        v[0] == "3.14".parse::<f64>().unwrap() && v[0] == v[2],
        "{v:?}"
    );
    Excitation::default().validate(&arm).unwrap();
    // 0.8 rad at a 3 s period reaches 2.4 rad/s at the elbow: over 25 % of 3.14 rad/s.
    let mut fast = Excitation::default();
    fast.period[2] = 3.0;
    let e = fast.validate(&arm).unwrap_err().to_string();
    assert!(
        e.contains("excitation (joint3)") && e.contains("URDF speed limit 3.14"),
        "{e}"
    );
    // A negative URDF speed limit is refused by name.
    let urdf =
        softtouch_sim::model::BUNDLED_URDF.replacen("velocity=\"2.62\"", "velocity=\"-1\"", 1);
    let e = ArmModel::from_strs(
        &urdf,
        "a.urdf",
        softtouch_sim::model::BUNDLED_DRIVE,
        "d.toml",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("joint \"joint2\" limit velocity"), "{e}");
    // A model identified on one robot is refused on another.
    let id = identify(
        &arm,
        &IdentifyConfig {
            excitation: Excitation {
                duration: 20.0,
                ..Default::default()
            },
            ..Default::default()
        },
    )
    .unwrap();
    let mut other = arm.clone();
    other.name = "arm4".into();
    let e = id.link_chain(&other, "m.toml").unwrap_err().to_string();
    assert!(
        e.contains("m.toml: robot: identified on robot \"arm3\""),
        "{e}"
    );
}
