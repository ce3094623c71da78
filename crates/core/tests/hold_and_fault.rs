//! Every [`HoldReason`] and every reachable [`Fault`] provoked on the reference plant,
//! each asserted by name (the variant and its `as_str`), with the current finite and
//! within the drive's limit (zero in fault).
//!
//! `tests/supervisor.rs` already checks that a vanished surface ends in `Mode::Hold`
//! with bounded travel, and that bad measurements in position mode give the fault
//! variants; here the hold tests check the reason and where the joint holds, and the
//! fault tests provoke each fault while the joint pushes in force mode (the torque is
//! cut from a non-zero push), check the log code, the name and the latch, and cover the
//! non-finite reference.
//!
//! `Fault::NonFiniteOutput` is not provoked: it cannot be, honestly. Every current
//! command passes through `speed_loop::clamp` (the speed loop's and the adaptive contact
//! loop's), which maps NaN to 0 and ±∞ to the drive's current limit (finite: validated),
//! so the step's `is_finite` guard on the current is defence in depth only. A test
//! would have to corrupt the controller's state from outside, which the API does not
//! allow.

mod common;

use common::*;
use nalgebra::SVector;
use softtouch_core::plant::ReferencePlant;
use softtouch_core::supervisor::{
    ControllerConfig, Fault, HoldReason, Measurement, Mode, Reference, StepOutput,
};
use softtouch_core::JointDrive;

/// The current is finite and within the drive's limit.
fn bounded(out: &StepOutput<f64, 1>) {
    let limit = JointDrive::<f64>::example().current_limit;
    let i = out.current[0];
    assert!(i.is_finite() && i.abs() <= limit, "current {i}");
}

/// A closed-loop run of `cfg` against a wall of stiffness `k_en`, the reference
/// `reference(t)`, and `each(k, plant)` before every step (to change the plant). Stops
/// at the first sample in which the joint holds and returns that sample's output, the
/// link angle then and the controller and plant (to run on); `None` if it never holds.
#[allow(clippy::type_complexity)]
fn run_until_hold(
    cfg: ControllerConfig<f64, 1>,
    k_en: f64,
    seconds: f64,
    reference: impl Fn(f64) -> Reference<f64, 1>,
    mut each: impl FnMut(usize, &mut ReferencePlant<f64, 1>),
) -> Option<(StepOutput<f64, 1>, Ctl, ReferencePlant<f64, 1>, bool)> {
    let mut p = plant(k_en);
    let mut ctl = Ctl::new(cfg, model(&cfg.drives[0])).unwrap();
    ctl.reset(&p.measure().motor_angle);
    let mut meas = p.measure();
    let mut was_force = false;
    for k in 0..(seconds / DT) as usize {
        each(k, &mut p);
        let out = ctl.step(&meas, &reference(k as f64 * DT));
        bounded(&out);
        assert_eq!(out.fault, None, "step {k}");
        if out.joints[0].mode == Mode::Hold {
            return Some((out, ctl, p, was_force));
        }
        assert_eq!(out.joints[0].hold, None, "a reason outside hold (step {k})");
        was_force |= out.joints[0].mode == Mode::Force;
        meas = p.step(&out.current);
    }
    None
}

/// Runs on from a hold for `seconds` at the same reference; the joint must stay in hold
/// for the same reason with a bounded current. Returns the plant's link angle, speed
/// and contact torque at the end.
fn settle_in_hold(
    ctl: &mut Ctl,
    p: &mut ReferencePlant<f64, 1>,
    reason: HoldReason,
    seconds: f64,
    reference: impl Fn(f64) -> Reference<f64, 1>,
) -> (f64, f64, f64) {
    let mut meas = p.measure();
    for k in 0..(seconds / DT) as usize {
        let out = ctl.step(&meas, &reference(k as f64 * DT));
        bounded(&out);
        assert_eq!(out.joints[0].mode, Mode::Hold);
        assert_eq!(out.joints[0].hold, Some(reason));
        meas = p.step(&out.current);
    }
    (p.link_angle()[0], p.link_speed()[0], p.contact_torque()[0])
}

fn hold_reason(out: &StepOutput<f64, 1>, want: HoldReason, name: &str) {
    let got = out.joints[0].hold.expect("holding without a reason");
    assert_eq!(got, want);
    assert_eq!(got.as_str(), name);
    assert_eq!(HoldReason::from_code(got.code()), Some(want));
}

/// The surface vanishes in force mode: the push is gone for `contact_lost_time`, long
/// before the travel limit, and the joint holds where it is.
#[test]
fn hold_contact_lost_when_the_surface_vanishes() {
    let cfg = touch_config();
    let (out, mut ctl, mut p, was_force) = run_until_hold(cfg, 3e3, 12.0, approach, |k, p| {
        if k == 5000 {
            p.set_wall(0, None);
        }
    })
    .expect("never held");
    assert!(was_force, "held without having switched");
    hold_reason(&out, HoldReason::ContactLost, "contact_lost");
    // The contact-lost timer, not the travel limit, stopped it (0.15 rad).
    let touch = out.joints[0].estimate.link_angle;
    let (angle, speed, contact) =
        settle_in_hold(&mut ctl, &mut p, HoldReason::ContactLost, 1.0, approach);
    assert!((angle - touch).abs() < 0.05, "{angle} vs {touch}");
    assert!(speed.abs() < 1e-3 && contact == 0.0, "{speed} {contact}");
}

/// A contact-torque limit under the touch's impact: the joint switches, then the impact
/// passes the limit and the joint backs off out of the surface.
#[test]
fn hold_contact_torque_backs_off_out_of_the_surface() {
    let mut cfg = touch_config();
    cfg.limits.contact_torque = 25.0; // the impact on 3e3 N·m/rad passes 30 N·m
    let (out, mut ctl, mut p, was_force) =
        run_until_hold(cfg, 3e3, 8.0, approach, |_, _| {}).expect("never held");
    assert!(was_force, "held without having switched");
    hold_reason(&out, HoldReason::ContactTorque, "contact_torque");
    assert!(out.joints[0].external_torque.abs() > 25.0);
    let (angle, _, contact) =
        settle_in_hold(&mut ctl, &mut p, HoldReason::ContactTorque, 2.0, approach);
    assert!(angle > WALL, "backed off out of the wall: {angle}");
    assert_eq!(contact, 0.0);
}

/// A joint that may not switch to force control runs into the wall: a collision while
/// moving; it backs off to where the contact began.
#[test]
fn hold_moving_torque_on_a_collision() {
    let mut cfg = touch_config();
    cfg.force_joints = [false];
    let (out, mut ctl, mut p, was_force) =
        run_until_hold(cfg, 3e3, 8.0, approach, |_, _| {}).expect("never held");
    assert!(!was_force);
    hold_reason(&out, HoldReason::MovingTorque, "moving_torque");
    assert!(out.joints[0].external_torque.abs() > cfg.limits.moving_torque);
    let (angle, _, contact) =
        settle_in_hold(&mut ctl, &mut p, HoldReason::MovingTorque, 2.0, approach);
    assert!(angle > WALL, "backed off out of the wall: {angle}");
    assert_eq!(contact, 0.0);
}

/// A link-speed limit under the approach speed (0.25 rad/s): the joint stops in free
/// space, before the wall.
#[test]
fn hold_speed_stops_the_approach() {
    let mut cfg = touch_config();
    cfg.limits.link_speed = 0.2;
    let (out, mut ctl, mut p, was_force) =
        run_until_hold(cfg, 3e3, 8.0, approach, |_, _| {}).expect("never held");
    assert!(!was_force);
    hold_reason(&out, HoldReason::Speed, "speed");
    assert!(out.joints[0].estimate.link_speed.abs() > 0.2);
    let (angle, speed, contact) =
        settle_in_hold(&mut ctl, &mut p, HoldReason::Speed, 1.0, approach);
    assert!(angle > WALL && contact == 0.0, "{angle} {contact}");
    assert!(speed.abs() < 1e-3, "at rest: {speed}");
}

/// A position range whose lower end is between the start and the wall: the joint holds
/// at the limit.
#[test]
fn hold_position_at_the_range_limit() {
    let mut cfg = touch_config();
    let lo = START - 0.2;
    cfg.limits.position_min = [lo];
    let (out, mut ctl, mut p, was_force) =
        run_until_hold(cfg, 3e3, 8.0, approach, |_, _| {}).expect("never held");
    assert!(!was_force);
    hold_reason(&out, HoldReason::Position, "position");
    assert!(out.joints[0].estimate.link_angle < lo);
    let (angle, speed, _) = settle_in_hold(&mut ctl, &mut p, HoldReason::Position, 1.0, approach);
    assert!(
        (angle - lo).abs() < 5e-3,
        "holds at the limit: {angle} vs {lo}"
    );
    assert!(speed.abs() < 1e-3, "at rest: {speed}");
}

/// A surface that goes and comes back every 30 ms from 5 s on, in force mode (a
/// vibrating part): the push separates again and again, and the chatter count passes its
/// limit (10 in about 1 s) before the contact counts as lost.
#[test]
fn hold_chatter_on_a_surface_that_comes_and_goes() {
    let cfg = touch_config();
    let wall = *plant(3e3).joints()[0].wall.as_ref().unwrap();
    let (out, mut ctl, mut p, was_force) = run_until_hold(cfg, 3e3, 12.0, approach, |k, p| {
        if k >= 5000 {
            let on = ((k - 5000) / 30) % 2 == 1;
            p.set_wall(0, on.then_some(wall));
        }
    })
    .expect("never held");
    assert!(was_force, "held without having switched");
    hold_reason(&out, HoldReason::Chatter, "chatter");
    let (angle, _, _) = settle_in_hold(&mut ctl, &mut p, HoldReason::Chatter, 1.0, approach);
    assert!(angle > WALL, "backed off out of the wall: {angle}");
}

/// Pushes on the wall in force mode for 5 s, then steps once with `bad(meas, reference)`
/// and checks the fault: `want` by name and code, zero current, every mode `Fault`,
/// latched over good samples until `reset`.
fn fault_while_pushing(
    cfg: ControllerConfig<f64, 1>,
    want: Fault,
    name: &str,
    bad: impl Fn(&mut Measurement<f64, 1>, &mut Reference<f64, 1>),
) {
    let mut p = plant(3e3);
    let mut ctl = Ctl::new(cfg, model(&cfg.drives[0])).unwrap();
    ctl.reset(&p.measure().motor_angle);
    let mut meas = p.measure();
    let mut last = None;
    for k in 0..5000 {
        let out = ctl.step(&meas, &approach(k as f64 * DT));
        bounded(&out);
        meas = p.step(&out.current);
        last = Some(out);
    }
    let last = last.unwrap();
    assert_eq!(last.joints[0].mode, Mode::Force);
    assert!(last.current[0].abs() > 0.1, "pushing: {}", last.current[0]);
    let mut r = approach(5.0);
    bad(&mut meas, &mut r);
    let out = ctl.step(&meas, &r);
    assert_eq!(out.fault, Some(want));
    let f = out.fault.unwrap();
    assert_eq!(f.as_str(), name);
    assert_eq!(Fault::name_of_code(f.code()), Some(name));
    assert_eq!(f.joint(), 0);
    assert_eq!(out.current[0], 0.0);
    assert_eq!(out.joints[0].mode, Mode::Fault);
    assert_eq!(ctl.modes(), [Mode::Fault]);
    // Latched: good samples keep the torque off and the first fault.
    for k in 0..100 {
        let again = ctl.step(&p.measure(), &approach(5.0 + k as f64 * DT));
        assert_eq!(again.current[0], 0.0);
        assert_eq!(again.fault, Some(want));
        p.step(&again.current);
    }
    ctl.reset(&p.measure().motor_angle);
    assert_eq!(ctl.fault(), None);
}

#[test]
fn fault_non_finite_input_while_pushing() {
    fault_while_pushing(
        touch_config(),
        Fault::NonFiniteInput { joint: 0 },
        "non_finite_input",
        |m, _| m.current[0] = f64::NAN,
    );
}

#[test]
fn fault_implausible_angle_while_pushing() {
    // Just beyond the default limit of 1e4 rad. It is an encoder jump too, but the angle
    // is checked first (the order of `Fault`'s variants).
    fault_while_pushing(
        touch_config(),
        Fault::ImplausibleAngle { joint: 0 },
        "implausible_angle",
        |m, _| m.motor_angle[0] = -1.0001e4,
    );
}

#[test]
fn fault_implausible_current_while_pushing() {
    // Just over current_factor (2) times the limit.
    let limit = JointDrive::<f64>::example().current_limit;
    fault_while_pushing(
        touch_config(),
        Fault::ImplausibleCurrent { joint: 0 },
        "implausible_current",
        |m, _| m.current[0] = -2.0 * limit * 1.001,
    );
}

#[test]
fn fault_encoder_jump_just_over_the_speed_limit() {
    // motor_speed × dt = 1 rad: a step of 1.01 rad faults, the good samples do not.
    fault_while_pushing(
        touch_config(),
        Fault::EncoderJump { joint: 0 },
        "encoder_jump",
        |m, _| m.motor_angle[0] += 1.01,
    );
}

#[test]
fn fault_non_finite_reference_while_pushing() {
    // In force mode the position reference is not used, but it is still checked.
    fault_while_pushing(
        touch_config(),
        Fault::NonFiniteReference { joint: 0 },
        "non_finite_reference",
        |_, r| r.velocity[0] = f64::INFINITY,
    );
}

/// A reference that is non-finite at the first sample faults before anything runs.
#[test]
fn fault_non_finite_reference_at_the_first_sample() {
    let cfg = touch_config();
    let p = plant(3e3);
    let mut ctl = Ctl::new(cfg, model(&cfg.drives[0])).unwrap();
    ctl.reset(&p.measure().motor_angle);
    let r = Reference {
        position: SVector::from([f64::NAN]),
        velocity: SVector::zeros(),
    };
    let out = ctl.step(&p.measure(), &r);
    assert_eq!(out.fault, Some(Fault::NonFiniteReference { joint: 0 }));
    assert_eq!(out.fault.unwrap().as_str(), "non_finite_reference");
    assert_eq!(out.current[0], 0.0);
}
