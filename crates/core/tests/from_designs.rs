//! `Controller::from_designs` with the designs of `ControllerConfig::designs` is
//! `Controller::new`, and `step_into` is `step`, bit for bit.
use nalgebra::SVector;
use softtouch_core::observer::{JointObserver, ObserverConfig, ObserverDesign};
use softtouch_core::supervisor::{
    Controller, ControllerConfig, JointTerms, Measurement, Reference, StepOutput,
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
    let (obs, gains) = cfg.designs().unwrap();
    let mut b =
        Controller::from_designs(cfg, model, obs.map(|o| o.cast()), gains.map(|g| g.cast()))
            .unwrap();
    let start = SVector::from([30.0f32]);
    a.reset(&start);
    b.reset(&start);
    let mut out = StepOutput {
        current: SVector::from([123.0]),
        joints: [JointTerms::default(); 1],
        fault: None,
    };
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
        assert_eq!(format!("{want:?}"), format!("{out:?}"), "step {k}");
        if k == 1600 {
            a.reset(&meas.motor_angle);
            b.reset(&meas.motor_angle);
        }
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
