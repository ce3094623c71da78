//! One configuration through TOML, the core and the C API: `tests/data/controller.toml`
//! (non-default in every section) read over the core's defaults, written to TOML and read
//! back, converted to the C struct and back, and built both as a Rust controller and
//! through `softtouch_create`: the same configuration field for field, and the same
//! controller, bit for bit, over a whole touch on the core's reference plant.
//! (The Python leg is `tests/python/test_config_round_trip.py`.)

use std::mem::MaybeUninit;

use nalgebra::SVector;
use softtouch_core::dynamics::DecoupledJoints;
use softtouch_core::plant::{PlantJoint, ReferencePlant, Wall};
use softtouch_core::supervisor::{Controller, ControllerConfig, Estimator, ForceLaw, Reference};
use softtouch_core::JointDrive;
use softtouch_ffi::{
    softtouch_config_default, softtouch_create, softtouch_reset, softtouch_step, SofttouchConfig,
    SofttouchControllerConfig, SofttouchCtl, SofttouchOutput, SofttouchStatus,
};
use softtouch_sim::overrides::with_overrides;

fn fixture() -> toml::Table {
    let text = std::fs::read_to_string(softtouch_tests::data("controller.toml")).unwrap();
    let mut t: toml::Table = text.parse().unwrap();
    match t.remove("controller") {
        Some(toml::Value::Table(c)) => c,
        _ => panic!("no [controller] table"),
    }
}

/// The fixture over the core's defaults for the example drive, in scalar `T`.
fn configured<T>() -> ControllerConfig<T, 1>
where
    T: softtouch_core::Real + serde::Serialize + serde::de::DeserializeOwned,
{
    let base = ControllerConfig::<T, 1>::new(T::of(1e-3), [JointDrive::example().cast()]);
    let cfg = with_overrides(&base, &fixture(), "controller.toml", "controller").unwrap();
    cfg.validate().unwrap();
    cfg
}

#[test]
fn every_section_of_the_fixture_is_read() {
    let cfg = configured::<f64>();
    let d = ControllerConfig::<f64, 1>::new(1e-3, [JointDrive::example()]);
    // one field of each section differs from the default, so the fixture was applied
    assert_eq!(cfg.dt, 5e-4);
    assert_eq!(cfg.force_law, ForceLaw::Adaptive);
    assert_eq!(cfg.estimator, Estimator::Momentum);
    assert_eq!(cfg.momentum_bandwidth, 80.0);
    assert_eq!(
        cfg.friction_compensation,
        softtouch_core::supervisor::FrictionCompensation::StictionBand
    );
    assert_eq!(cfg.friction_band, 0.03);
    assert!(cfg.online_bias.enabled);
    assert_eq!(cfg.online_bias.time_constant, 0.2);
    assert_eq!(cfg.online_bias.pose_gradient, 6.0);
    assert_eq!(cfg.online_bias.deviation, 0.8);
    assert_eq!(cfg.drives[0].stiffness, 15000.0);
    assert_eq!(cfg.drives[0].rotor_inertia, d.drives[0].rotor_inertia);
    assert_eq!(cfg.position.k_pp, 12.0);
    assert_eq!(cfg.force.k_fs3, 0.012);
    assert_eq!(cfg.contact.fixed_stiffness, Some(5000.0));
    assert_eq!(cfg.brake.gain, 0.8);
    assert_eq!(cfg.limits.worst_case_stiffness, [5e4]);
    assert!(cfg.compensate_delay && !cfg.feedforward);
    assert_ne!(cfg, d);
}

#[test]
fn toml_round_trip_is_exact() {
    let cfg = configured::<f64>();
    let text = toml::to_string(&cfg).unwrap();
    let back: ControllerConfig<f64, 1> = toml::from_str(&text).unwrap();
    assert_eq!(back, cfg);
    // and the full configuration as overrides of different defaults gives it too
    let other = ControllerConfig::<f64, 1>::new(2e-3, [JointDrive::example()]);
    let table: toml::Table = text.parse().unwrap();
    assert_eq!(
        with_overrides(&other, &table, "t", "controller").unwrap(),
        cfg
    );
}

#[test]
fn c_struct_round_trip_is_exact() {
    let cfg = configured::<f32>();
    let c = SofttouchControllerConfig::from(&cfg);
    let back = ControllerConfig::<f32, 1>::try_from(&c).unwrap();
    assert_eq!(back, cfg);
    // the C defaults are the core's
    let mut defaults = MaybeUninit::<SofttouchConfig>::uninit();
    // SAFETY: a valid pointer to local storage.
    let defaults = unsafe {
        assert_eq!(
            softtouch_config_default(defaults.as_mut_ptr()),
            SofttouchStatus::Ok
        );
        defaults.assume_init()
    };
    let mut core = ControllerConfig::<f32, 1>::new(1e-3, [JointDrive::example().cast()]);
    core.force_joints = [true];
    assert_eq!(
        ControllerConfig::<f32, 1>::try_from(&defaults.controller).unwrap(),
        core
    );
    // an unknown code is refused
    let mut bad = c;
    bad.force_law = 9;
    assert_eq!(
        ControllerConfig::<f32, 1>::try_from(&bad),
        Err(SofttouchStatus::ErrOutOfRange)
    );
    let mut bad = c;
    bad.estimator = 2;
    assert_eq!(
        ControllerConfig::<f32, 1>::try_from(&bad),
        Err(SofttouchStatus::ErrOutOfRange)
    );
}

/// The touch of the core's tests: the example drive approaching a 1e4 N·m/rad wall.
fn plant(dt: f32, drive: JointDrive<f32>) -> ReferencePlant<f32, 1> {
    let wall = Wall {
        position: -0.5,
        stiffness: 1e4,
        damping: 20.0,
    };
    let mut p = ReferencePlant::new(
        [PlantJoint {
            wall: Some(wall),
            ..PlantJoint::free(drive)
        }],
        dt,
        10,
    )
    .unwrap();
    p.set_rest(&SVector::from([-0.5 + 0.15]));
    p
}

#[test]
fn the_c_controller_is_the_rust_controller_bit_for_bit() {
    let cfg = configured::<f32>();
    let drive = cfg.drives[0];
    let model = DecoupledJoints::new(
        SVector::from([drive.link_inertia]),
        SVector::zeros(),
        SVector::zeros(),
        0.01,
    )
    .unwrap();
    let mut rust = Controller::new(cfg, model).unwrap();
    let mut c_cfg = MaybeUninit::<SofttouchConfig>::uninit();
    let mut storage = MaybeUninit::<SofttouchCtl>::zeroed();
    let ctl = storage.as_mut_ptr();
    // SAFETY: valid pointers to local storage.
    unsafe {
        assert_eq!(
            softtouch_config_default(c_cfg.as_mut_ptr()),
            SofttouchStatus::Ok
        );
        let mut c_cfg = c_cfg.assume_init();
        c_cfg.controller = SofttouchControllerConfig::from(&cfg);
        assert_eq!(softtouch_create(ctl, &c_cfg), SofttouchStatus::Ok);
    }
    let mut p = plant(cfg.dt, drive);
    let m0 = p.measure();
    rust.reset(&m0.motor_angle);
    // SAFETY: `ctl` holds a controller made by softtouch_create.
    assert_eq!(
        unsafe { softtouch_reset(ctl, m0.motor_angle[0]) },
        SofttouchStatus::Ok
    );
    let start = -0.5 + 0.15;
    let (mut switched, mut current) = (false, SVector::<f32, 1>::zeros());
    for k in 0..8000 {
        let t = k as f32 * cfg.dt;
        let reference = Reference {
            position: SVector::from([start - 0.25 * t]),
            velocity: SVector::from([-0.25]),
        };
        let m = p.step(&current);
        let out = rust.step(&m, &reference);
        let mut c_out = SofttouchOutput::default();
        // SAFETY: as above; `c_out` is a valid local.
        let status = unsafe {
            softtouch_step(
                ctl,
                m.motor_angle[0],
                m.current[0],
                reference.position[0],
                reference.velocity[0],
                &mut c_out,
            )
        };
        assert_eq!(status, SofttouchStatus::Ok, "sample {k}");
        let j = &out.joints[0];
        assert_eq!(
            (
                c_out.current.to_bits(),
                c_out.external_torque.to_bits(),
                c_out.mode
            ),
            (
                out.current[0].to_bits(),
                j.external_torque.to_bits(),
                j.mode.code()
            ),
            "sample {k}"
        );
        switched |= j.mode.code() == 1;
        current = out.current;
    }
    assert!(
        switched,
        "the touch switched to force control (mode {:?}, hold {:?}, speed limit {})",
        rust.modes(),
        rust.config().limits.transient_torque,
        rust.max_approach_speed(0)
    );
}
