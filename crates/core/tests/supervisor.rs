//! The hybrid supervisor on the reference plant: switching, integrator initialisation,
//! brake, contact loss, faults, and the D-PD position controller.

mod common;

use common::*;
use nalgebra::SVector;
use softtouch_core::plant::{PlantJoint, ReferencePlant};
use softtouch_core::position::PositionFeedback;
use softtouch_core::supervisor::{
    Controller, ControllerConfig, Fault, IntegratorInit, Measurement, Mode, Reference,
};
use softtouch_core::JointDrive;

/// The speed reference one sample before and at the switch to force mode.
fn switch_speeds(init: IntegratorInit) -> (f64, f64) {
    let mut cfg = touch_config();
    cfg.integrator_init = init;
    cfg.brake.duration = 0.0;
    let log = run(cfg, 3e3, 5.0);
    let k = log
        .iter()
        .position(|s| s.out.joints[0].mode == Mode::Force)
        .expect("no switch");
    (
        log[k - 1].out.joints[0].speed_ref,
        log[k].out.joints[0].speed_ref,
    )
}

#[test]
fn compensated_init_starts_force_control_at_rest_zero_init_jumps_away() {
    let (before_c, at_c) = switch_speeds(IntegratorInit::Compensated);
    let (_, at_z) = switch_speeds(IntegratorInit::Zero);
    println!("approach ω_ref {before_c:.3} rad/s; at the switch: compensated {at_c:.2e}, zero {at_z:.3} (motor rad/s)");
    assert!(
        before_c < -20.0,
        "approaching at about -25 motor rad/s: {before_c}"
    );
    // eq. 9-10: ω_ref = 0 at the switch.
    assert!(at_c.abs() < 1e-9, "compensated: {at_c}");
    // Baseline: ω_ref = -(W_Ffb + W_Pfb) > 0, away from the surface (the rebound).
    assert!(
        at_z > 0.5,
        "zero init should command away from the surface: {at_z}"
    );
}

#[test]
fn bumpless_init_keeps_the_speed_reference_continuous() {
    let (before, at) = switch_speeds(IntegratorInit::Bumpless);
    let (before_z, at_z) = switch_speeds(IntegratorInit::Zero);
    println!(
        "bumpless jump {:.2e}, zero-init jump {:.3} rad/s",
        at - before,
        at_z - before_z
    );
    assert!(
        (at - before).abs() < 0.02 * before.abs(),
        "bumpless: {before} -> {at}"
    );
    assert!(
        (at_z - before_z).abs() > 20.0,
        "zero init jumps: {before_z} -> {at_z}"
    );
}

#[test]
fn brake_input_cuts_peak_contact_torque() {
    let peak_of = |brake: f64| {
        let mut cfg = touch_config();
        cfg.brake.duration = brake;
        peak(&run(cfg, 1e3, 5.0))
    };
    let (without, with) = (peak_of(0.0), peak_of(0.2));
    println!("peak contact torque without brake {without:.3} N·m, with brake {with:.3} N·m");
    // Measured: 20.74 -> 20.57 N·m. The impact is mostly over before the switch at F_th
    // (the physical floor v sqrt(K_en J) is 11 N·m for the link alone, 17.7 N·m with the
    // reflected rotor), so the brake can only take a little off; it shortens settling more.
    assert!(
        with < without - 0.1,
        "brake should cut the peak: {with} vs {without}"
    );
}

#[test]
fn proposed_settles_at_the_reference_without_rebound() {
    let log = run(touch_config(), 5e4, 10.0);
    let first = log
        .iter()
        .position(|s| s.contact < 0.0)
        .expect("no contact");
    let after: Vec<_> = log[first..].iter().collect();
    let separations = after
        .windows(2)
        .filter(|w| w[0].contact < -0.4 && w[1].contact >= -0.4)
        .count();
    let tail = &log[log.len() - 2000..];
    let mean = tail.iter().map(|s| s.contact).sum::<f64>() / tail.len() as f64;
    let est = tail
        .iter()
        .map(|s| s.out.joints[0].external_torque)
        .sum::<f64>()
        / tail.len() as f64;
    println!("contact at {:.3} s, separations {separations}, mean torque {mean:.3}, estimate {est:.3} N·m", log[first].t);
    assert_eq!(separations, 0);
    assert!(
        (mean + 20.0).abs() < 0.2,
        "settles at F_ref: {mean} (estimate {est})"
    );
    assert!(
        (est - mean).abs() < 0.2,
        "the estimate agrees with the truth: {est} vs {mean}"
    );
}

#[test]
fn losing_the_surface_in_force_mode_holds_within_bounded_travel() {
    let cfg = touch_config();
    let mut p = plant(3e3);
    let mut ctl = Controller::new(cfg, model(&cfg.drives[0])).unwrap();
    ctl.reset(&p.measure().motor_angle);
    let mut meas = p.measure();
    let mut touch_angle = None;
    for k in 0..12_000 {
        let t = k as f64 * DT;
        let out = ctl.step(&meas, &approach(t));
        if out.joints[0].mode == Mode::Force && touch_angle.is_none() {
            touch_angle = Some(p.link_angle()[0]);
        }
        if k == 5000 {
            p.set_wall(0, None); // the surface disappears
        }
        meas = p.step(&out.current);
    }
    let travel = (p.link_angle()[0] - touch_angle.unwrap()).abs();
    println!(
        "travel after the surface vanished: {travel:.3} rad; mode {:?}",
        ctl.modes()[0]
    );
    assert_eq!(ctl.modes()[0], Mode::Hold);
    assert!(
        travel < cfg.limits.force_travel + 0.05,
        "bounded travel: {travel}"
    );
    assert!(p.link_speed()[0].abs() < 1e-3, "at rest");
}

fn faulted_by(bad: Measurement<f64, 1>) -> (Option<Fault>, f64) {
    let cfg = touch_config();
    let mut p = plant(3e3);
    let mut ctl = Controller::new(cfg, model(&cfg.drives[0])).unwrap();
    ctl.reset(&p.measure().motor_angle);
    let mut meas = p.measure();
    for k in 0..500 {
        let out = ctl.step(&meas, &approach(k as f64 * DT));
        meas = p.step(&out.current);
    }
    let out = ctl.step(&bad, &approach(0.5));
    assert_eq!(out.joints[0].mode, Mode::Fault);
    // Latched: good samples afterwards still give the safe output.
    let again = ctl.step(&p.measure(), &approach(0.5));
    assert_eq!(again.current[0], 0.0);
    (out.fault, out.current[0])
}

#[test]
fn bad_measurements_enter_fault_mode_with_zero_current() {
    let ok = plant(3e3).measure();
    let m = |angle: f64, current: f64| Measurement {
        motor_angle: SVector::from([angle]),
        current: SVector::from([current]),
    };
    let angle = ok.motor_angle[0];
    let cases = [
        (m(f64::NAN, 0.0), Fault::NonFiniteInput { joint: 0 }),
        (m(angle, f64::INFINITY), Fault::NonFiniteInput { joint: 0 }),
        (m(1e9, 0.0), Fault::ImplausibleAngle { joint: 0 }),
        (m(angle, 1e3), Fault::ImplausibleCurrent { joint: 0 }),
        (m(angle - 50.0, 0.0), Fault::EncoderJump { joint: 0 }),
    ];
    for (bad, want) in cases {
        let (fault, current) = faulted_by(bad);
        assert_eq!(fault, Some(want));
        assert_eq!(current, 0.0);
    }
}

#[test]
fn reset_clears_a_fault() {
    let cfg = touch_config();
    let p = plant(3e3);
    let mut ctl = Controller::new(cfg, model(&cfg.drives[0])).unwrap();
    let bad = Measurement {
        motor_angle: SVector::from([f64::NAN]),
        current: SVector::zeros(),
    };
    ctl.step(&bad, &approach(0.0));
    assert!(ctl.fault().is_some());
    ctl.reset(&p.measure().motor_angle);
    assert_eq!(ctl.fault(), None);
    assert_eq!(ctl.modes(), [Mode::Position]);
}

#[test]
fn bad_configs_are_rejected_with_the_field_name() {
    let mut cfg = touch_config();
    cfg.switch_threshold = [15.0]; // opposite sign to F_ref
    assert_eq!(
        Controller::new(cfg, model(&cfg.drives[0]))
            .err()
            .map(|e| e.field()),
        Some("config.switch_threshold")
    );
    let mut cfg = touch_config();
    cfg.dt = f64::NAN;
    assert_eq!(
        Controller::new(cfg, model(&cfg.drives[0]))
            .err()
            .map(|e| e.field()),
        Some("config.dt")
    );
    let mut cfg = touch_config();
    cfg.force.k_fs2 = -1.0;
    let e = Controller::new(cfg, model(&cfg.drives[0])).err().unwrap();
    assert_eq!(e.field(), "force.k_fs2");
    assert_eq!(e.to_string(), "force.k_fs2 is out of range");
}

/// Residual vibration: RMS of the torsion rate `ω_M/R_g - ω_L` (the joint's vibration,
/// zero for a rigid motion) from 0.1 s after the reference stops.
fn residual_vibration(feedback: PositionFeedback, state_feedback: bool) -> f64 {
    let drive = JointDrive::example();
    let mut p = ReferencePlant::new([PlantJoint::free(drive)], DT, 10).unwrap();
    p.set_rest(&SVector::from([0.0]));
    let mut cfg = ControllerConfig::new(DT, [drive]);
    cfg.position.feedback = feedback;
    cfg.speed_state_feedback = state_feedback;
    let mut ctl = Controller::new(cfg, model(&drive)).unwrap();
    ctl.reset(&p.measure().motor_angle);
    let mut meas = p.measure();
    let (mut sum, mut n) = (0.0, 0);
    for k in 0..2000 {
        let t = k as f64 * DT;
        // 0.2 rad in 0.2 s at constant speed, then stop: a sharp move that excites the resonance.
        let (pos, vel) = if t < 0.2 { (t, 1.0) } else { (0.2, 0.0) };
        let r = Reference {
            position: SVector::from([pos]),
            velocity: SVector::from([vel]),
        };
        let out = ctl.step(&meas, &r);
        meas = p.step(&out.current);
        if t > 0.3 {
            let torsion_rate = p.motor_speed()[0] / drive.gear_ratio - p.link_speed()[0];
            sum += torsion_rate.powi(2);
            n += 1;
        }
        if t > 0.2 && t < 0.25 {
            assert!(
                p.link_angle()[0] < 0.2 + 0.02,
                "no large overshoot: {feedback:?} {}",
                p.link_angle()[0]
            );
        }
    }
    (sum / n as f64).sqrt()
}

#[test]
fn dpd_suppresses_residual_vibration_better_than_p_pi() {
    let dpd = residual_vibration(PositionFeedback::LoadEstimate, true);
    let ppi = residual_vibration(PositionFeedback::Motor, false);
    println!(
        "residual RMS torsion rate after the stop: D-PD {dpd:.2e} rad/s, P-PI {ppi:.2e} rad/s"
    );
    assert!(dpd < 0.25 * ppi, "D-PD {dpd} vs P-PI {ppi}");
}

#[test]
fn f32_controller_touches_like_the_f64_one() {
    use softtouch_core::dynamics::DecoupledJoints;
    let drive = JointDrive::example();
    let mut p = plant(3e3);
    let mut cfg = ControllerConfig::<f32, 1>::new(1e-3, [drive.cast()]);
    cfg.force_joints = [true];
    let m32 = DecoupledJoints::<f32, 1>::new(
        SVector::from([2.0]),
        SVector::zeros(),
        SVector::zeros(),
        0.01,
    )
    .unwrap();
    let mut ctl = Controller::new(cfg, m32).unwrap();
    ctl.reset(&p.measure().motor_angle.map(|v| v as f32));
    let mut meas = p.measure();
    for k in 0..10_000 {
        let r = approach(k as f64 * DT);
        let m = Measurement {
            motor_angle: meas.motor_angle.map(|v| v as f32),
            current: meas.current.map(|v| v as f32),
        };
        let rr = Reference {
            position: r.position.map(|v| v as f32),
            velocity: r.velocity.map(|v| v as f32),
        };
        let out = ctl.step(&m, &rr);
        meas = p.step(&out.current.map(|v| v as f64));
    }
    let c = p.contact_torque()[0];
    println!("f32 controller final contact torque {c:.3} N·m");
    assert!((c + 20.0).abs() < 0.5, "{c}");
}

/// The transient-contact limit caps a reference that runs at 1 rad/s into a 1e6 N·m/rad
/// wall: the joint moves no faster than `max_approach_speed` and the true impact stays
/// under the allowed 150 N·m; without the limit it does not.
#[test]
fn transient_torque_limit_caps_the_approach_and_the_impact() {
    let peak_with = |limit: Option<f64>| {
        let mut cfg = touch_config();
        if let Some(t) = limit {
            cfg.limits.transient_torque = [t];
            cfg.limits.worst_case_stiffness = [1e6];
        }
        let mut p = plant(1e6);
        let start = WALL + 0.05;
        p.set_rest(&SVector::from([start]));
        let mut ctl = Controller::new(cfg, model(&cfg.drives[0])).unwrap();
        let cap = ctl.max_approach_speed(0);
        ctl.reset(&p.measure().motor_angle);
        let mut meas = p.measure();
        let (mut peak, mut touched) = (0.0f64, false);
        let mut touch_time = f64::NAN;
        for k in 0..4000 {
            let t = k as f64 * DT;
            let reference = Reference {
                position: SVector::from([start - 1.0 * t]),
                velocity: SVector::from([-1.0]),
            };
            let out = ctl.step(&meas, &reference);
            meas = p.step(&out.current);
            peak = peak.max(-p.contact_torque()[0]);
            if !touched && p.contact_torque()[0] != 0.0 {
                touched = true;
                touch_time = t + DT;
            }
        }
        // the mean speed of the approach, from rest to the touch
        let mean_speed = (start - WALL) / touch_time;
        (peak, mean_speed, cap)
    };
    let (peak, mean_speed, cap) = peak_with(Some(150.0));
    assert!(cap < 0.1, "{cap}");
    assert!(
        mean_speed <= cap,
        "{mean_speed} rad/s against a cap of {cap}"
    );
    assert!(peak > 20.0 && peak <= 150.0, "{peak}");
    let (free_peak, _, free_cap) = peak_with(None);
    assert!(free_cap.is_infinite() && free_peak > 150.0, "{free_peak}");
}
