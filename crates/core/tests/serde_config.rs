//! The configuration types serialise (feature `serde`): a configuration written as TOML
//! reads back equal, field for field, and a misspelt field is refused by name.
#![cfg(feature = "serde")]

use softtouch_core::supervisor::{ControllerConfig, Estimator, ForceLaw, IntegratorInit};
use softtouch_core::JointDrive;

fn config() -> ControllerConfig<f64, 3> {
    let d = JointDrive::example();
    let mut cfg = ControllerConfig::new(1e-3, [d, d, d]);
    cfg.force_joints = [false, true, false];
    cfg.force_law = ForceLaw::Adaptive;
    cfg.integrator_init = IntegratorInit::Bumpless;
    cfg.force_ref[1] = -12.5;
    cfg.limits.position_min = [-1.0, -2.0, -3.0];
    cfg.friction_speed_filter = 0.01;
    cfg.estimator = Estimator::Momentum;
    cfg.momentum_bandwidth = 60.0;
    cfg
}

#[test]
fn toml_round_trip_is_exact() {
    let cfg = config();
    let text = toml::to_string(&cfg).unwrap();
    // infinity (the transient-torque limit's "off") survives as TOML's `inf`
    assert!(text.contains("inf"), "{text}");
    let back: ControllerConfig<f64, 3> = toml::from_str(&text).unwrap();
    assert_eq!(back, cfg);
    // and the enum names are the documented snake_case ones
    assert!(text.contains("force_law = \"adaptive\""), "{text}");
    assert!(text.contains("integrator_init = \"bumpless\""), "{text}");
    assert!(text.contains("estimator = \"momentum\""), "{text}");
}

#[test]
fn unknown_field_is_refused_by_name() {
    let mut text = toml::to_string(&config()).unwrap();
    text = text.replacen("onset_fraction", "onset_fractoin", 1);
    let err = toml::from_str::<ControllerConfig<f64, 3>>(&text).unwrap_err();
    assert!(err.to_string().contains("onset_fractoin"), "{err}");
}

#[test]
fn wrong_joint_count_is_refused() {
    let text = toml::to_string(&config()).unwrap();
    assert!(toml::from_str::<ControllerConfig<f64, 2>>(&text).is_err());
}
