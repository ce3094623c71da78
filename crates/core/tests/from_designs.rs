//! `Controller::from_designs` with the designs of `ControllerConfig::designs` is
//! `Controller::new`, and `step_into` is `step`, bit for bit; `ControllerDesigns::matches`
//! tells the design inputs apart.
use nalgebra::SVector;
use softtouch_core::observer::{JointObserver, ObserverConfig, ObserverDesign};
use softtouch_core::supervisor::{
    Controller, ControllerConfig, ControllerDesigns, JointTerms, Measurement, Reference, StepOutput,
};
use softtouch_core::{DecoupledJoints, Error, JointDrive};

#[test]
fn from_designs_and_step_into_match_new_and_step() {
    let drive: JointDrive<f32> = JointDrive::example().cast();
    let mut cfg = ControllerConfig::<f32, 1>::new(1e-3, [drive]);
    cfg.force_joints = [true];
    let model = DecoupledJoints::new(
        SVector::from([drive.link_inertia]),
        SVector::zeros(),
        SVector::zeros(),
        0.01,
    )
    .unwrap();
    let mut a = Controller::new(cfg, model).unwrap();
    let designs = cfg.designs().unwrap();
    assert!(designs.matches(&cfg));
    let mut b = Controller::from_designs(cfg, model, &designs).unwrap();
    // validated already: the same controller without `cfg.validate()`
    assert!(cfg.validate().is_ok());
    let mut c = Controller::from_validated_designs(cfg, model, &designs).unwrap();
    let start = SVector::from([30.0f32]);
    a.reset(&start);
    b.reset(&start);
    c.reset(&start);
    let mut out_c = out_template();
    let mut out = out_template();
    for k in 0..2000 {
        let t = k as f32 * 1e-3;
        // a wiggling measurement with a few implausible samples (faults, then reset)
        let meas = Measurement {
            motor_angle: SVector::from([30.0 + 0.5 * (7.0 * t).sin()]),
            current: SVector::from([if k == 1500 { f32::NAN } else { (3.0 * t).cos() }]),
        };
        let r = Reference {
            position: SVector::from([0.3 - 0.1 * t]),
            velocity: SVector::from([-0.1]),
        };
        let want = a.step(&meas, &r);
        b.step_into(&meas, &r, &mut out);
        c.step_into(&meas, &r, &mut out_c);
        assert_eq!(format!("{want:?}"), format!("{out:?}"), "step {k}");
        assert_eq!(format!("{out_c:?}"), format!("{out:?}"), "step {k}");
        if k == 1600 {
            a.reset(&meas.motor_angle);
            b.reset(&meas.motor_angle);
            c.reset(&meas.motor_angle);
        }
    }
}

fn out_template() -> StepOutput<f32, 1> {
    StepOutput {
        current: SVector::from([123.0]),
        joints: [JointTerms::default(); 1],
        fault: None,
    }
}

#[test]
fn from_design_rejects_a_disturbance_that_is_not_a_random_walk() {
    let drive = JointDrive::example();
    let mut d = ObserverDesign::design(&drive, &ObserverConfig::default()).unwrap();
    assert!(JointObserver::from_design(&drive, &d).is_ok());
    d.a_d[(4, 0)] = 1e-3;
    assert_eq!(
        JointObserver::from_design(&drive, &d).err(),
        Some(Error::OutOfRange("observer.model"))
    );
}

/// The designs are cast from f64 in `designs()`, as `Controller::new` did before the
/// designs had a type of their own: the same bits as casting the f64 designs by hand.
#[test]
fn designs_are_the_f64_designs_cast_and_carry_their_inputs() {
    let drive: JointDrive<f32> = JointDrive::example().cast();
    let cfg = ControllerConfig::<f32, 1>::new(1e-3, [drive]);
    let d: ControllerDesigns<f32, 1> = cfg.designs().unwrap();
    let ocfg = ObserverConfig {
        bandwidth: cfg.observer_bandwidth,
        dt: 1e-3f32 as f64,
    };
    let o64 = ObserverDesign::design(&drive.cast::<f64>(), &ocfg).unwrap();
    let o32: ObserverDesign<f32> = o64.cast();
    assert_eq!(format!("{:?}", d.observers[0]), format!("{o32:?}"));
    assert_eq!(d.dt.to_bits(), cfg.dt.to_bits());
    assert_eq!(d.drives, cfg.drives);
    assert_eq!(d.observer_bandwidth, cfg.observer_bandwidth);
    assert_eq!(d.speed_bandwidth, cfg.speed_bandwidth);
    assert_eq!(d.speed_state_feedback, cfg.speed_state_feedback);
    // the momentum observer's weight: `1 - exp(-K_O T)` in f32, as `MomentumObserver::new`
    assert_eq!(
        d.momentum_bandwidth.to_bits(),
        cfg.momentum_bandwidth.to_bits()
    );
    let weight =
        softtouch_core::supervisor::MomentumObserver::<f32, 1>::new(cfg.momentum_bandwidth, cfg.dt)
            .unwrap()
            .weight();
    assert_eq!(d.momentum_weight.to_bits(), weight.to_bits());
}

/// `matches` refuses every design input that differs (by one ulp, or only in the sign of
/// a zero), and ignores the fields that are not design inputs.
#[test]
fn matches_tells_every_design_input_apart() {
    let drive = JointDrive::example();
    let mut cfg = ControllerConfig::<f64, 2>::new(1e-3, [drive, drive]);
    cfg.drives[1].motor_damping = 0.0;
    let designs = cfg.designs().unwrap();
    assert!(designs.matches(&cfg));
    let up = |x: f64| f64::from_bits(x.to_bits() + 1);
    type Change = fn(&mut ControllerConfig<f64, 2>);
    let changes: [(&str, Change); 11] = [
        ("dt", |c| c.dt = f64::from_bits(c.dt.to_bits() + 1)),
        ("observer_bandwidth", |c| c.observer_bandwidth += 1e-9),
        ("speed_bandwidth", |c| c.speed_bandwidth += 1e-9),
        ("speed_state_feedback", |c| c.speed_state_feedback ^= true),
        ("drives[0].gear_ratio", |c| c.drives[0].gear_ratio += 1e-9),
        ("drives[1].stiffness", |c| c.drives[1].stiffness *= 1.5),
        ("drives[1].current_limit", |c| {
            c.drives[1].current_limit += 1.0
        }),
        ("drives[1].motor_damping -0.0", |c| {
            c.drives[1].motor_damping = -0.0
        }),
        ("dt NaN", |c| c.dt = f64::NAN),
        ("momentum_bandwidth", |c| {
            c.momentum_bandwidth = f64::from_bits(c.momentum_bandwidth.to_bits() + 1)
        }),
        ("online_bias.time_constant", |c| {
            c.online_bias.time_constant = f64::from_bits(c.online_bias.time_constant.to_bits() + 1)
        }),
    ];
    for (what, change) in changes {
        let mut other = cfg;
        change(&mut other);
        assert!(!designs.matches(&other), "{what}");
    }
    let mut other = cfg;
    other.drives[0].link_inertia = up(other.drives[0].link_inertia);
    assert!(!designs.matches(&other), "drives[0].link_inertia");
    // Not design inputs: gains, limits, the force law, the joints that may switch.
    let mut other = cfg;
    other.force.k_fs2 *= 2.0;
    other.limits.contact_torque = 10.0;
    other.force_joints = [true, false];
    other.force_law = softtouch_core::supervisor::ForceLaw::Adaptive;
    assert!(designs.matches(&other));
}
