//! Identification of the arm's model from its motor currents and angles
//! (`softtouch_sim::identify`), on the simulated arm with its sensor noise.

use softtouch_sim::controller::{with_payload, ModelError};
use softtouch_sim::identify::{
    gravity_parameters, gravity_regressor, identify, true_base_gravity, GravityBasis,
    IdentifyConfig, IdentifyMode, Identified,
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
            assert!((y[i] - c[i]).abs() < 1e-9, "{q:?} joint {i}: {} vs {}", y[i], c[i]);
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
        let s = if truth[k].abs() > 0.05 * scale { truth[k].abs() } else { scale };
        let r = rel(e.value, truth[k], s);
        println!("{}: {:.5} (true {:.5}, prior {:.5}, std {:.1e}) err {:.3} %", e.name, e.value, truth[k], e.prior, e.std, 100.0 * r);
        assert!(r < 0.02, "{}: {} vs {}", e.name, e.value, truth[k]);
    }
    for (e, j) in id.coulomb.iter().zip(&arm.joints) {
        println!("{}: {:.3} (true {})", e.name, e.value, j.friction);
    }
    for (e, j) in id.viscous.iter().zip(&arm.joints) {
        println!("{}: {:.3} (true {})", e.name, e.value, j.damping);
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
    assert!((p.com[0] - tip.x).abs() < 0.02 * tip.x, "{:?}", p.com);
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
    assert!(e.contains("joint3 friction") && e.contains("not identifiable"), "{e}");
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
