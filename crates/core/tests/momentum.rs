//! The generalized-momentum observer (`Estimator::Momentum`): first order with its gain on
//! a noise-free rigid arm (Coriolis terms included), agreement with eq. 5 in steady
//! contact on the reference plant, and finite, bounded commands whatever the input.

mod common;

use common::*;
use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;
use softtouch_core::example;
use softtouch_core::supervisor::{
    Controller, ControllerConfig, Estimator, Measurement, MomentumObserver, Reference,
};
use softtouch_core::{Error, JointDrive, LinkChain};

/// A single link with constant acceleration over each period: the discrete residual is
/// the external torque exactly, so the estimate is `τ_e (1 - exp(-K_O t))` at every sample.
#[test]
fn first_order_with_the_set_gain_on_an_exact_rigid_link() {
    let (j, g, tau_e, k_o, dt) = (0.9, 12.0, -20.0, 80.0, 1e-3);
    let m = softtouch_core::DecoupledJoints::new(
        SVector::from([j]),
        SVector::from([g]),
        SVector::zeros(),
        0.01,
    )
    .unwrap();
    let mut obs = MomentumObserver::<f64, 1>::new(k_o, dt).unwrap();
    let (mut q, mut qd) = (0.3, 0.0);
    let k0 = 100;
    let mut worst = 0.0f64;
    for k in 1..1000 {
        let a = 2.0 * (k as f64 * 0.01).sin();
        let ext = if k >= k0 { tau_e } else { 0.0 };
        q += qd * dt + 0.5 * a * dt * dt;
        qd += a * dt;
        // the joint torque that gives acceleration a against gravity and the contact
        let tau_j = j * a + g + ext;
        let r = obs.update(
            &m,
            &SVector::from([q]),
            &SVector::from([qd]),
            &SVector::from([tau_j]),
        )[0];
        let want = if k >= k0 {
            tau_e * (1.0 - (-k_o * (k - k0 + 1) as f64 * dt).exp())
        } else {
            0.0
        };
        worst = worst.max((r - want).abs());
    }
    assert!(
        worst < 1e-9,
        "first-order response: worst error {worst} N·m"
    );
}

/// The 3-DOF test arm integrated in continuous time (RK4, 20 sub-steps per period),
/// swinging at about 1 rad/s (so with real Coriolis and centrifugal terms) under a
/// computed-torque tracking law held over each period, a constant external torque on every
/// joint from 0.2 s: the estimate follows `τ_e (1 - exp(-K_O t))` within 1 % of |τ_e| at
/// every sample, and settles on it.
#[test]
fn converges_first_order_to_a_constant_external_torque_on_the_arm() {
    let arm: LinkChain<f64, 3> = example::arm3().unwrap();
    let (k_o, dt, sub) = (50.0, 1e-3, 20);
    let tau_e = SVector::<f64, 3>::from([3.0, -10.0, 6.0]);
    let t0 = 0.2;
    // joint torque: computed-torque tracking of a swing (ZOH over each period, from the
    // state at its start), so the arm moves at ~1 rad/s with real Coriolis terms
    let q0 = SVector::<f64, 3>::from([0.0, 0.3, -0.6]);
    let zero = SVector::<f64, 3>::zeros();
    let amp = SVector::<f64, 3>::from([0.5, 0.3, 0.4]);
    let w = SVector::<f64, 3>::from([3.0, 2.0, 4.0]);
    let controller = |q: &SVector<f64, 3>, qd: &SVector<f64, 3>, t: f64| {
        let s = (w * t).map(f64::sin);
        let c = (w * t).map(f64::cos);
        // from rest at q0: q_d = q0 + amp (1 - cos w t)
        let q_d = q0 + amp - amp.component_mul(&c);
        let qd_d = amp.component_mul(&w).component_mul(&s);
        let qdd_d = amp.component_mul(&w).component_mul(&w).component_mul(&c);
        let a = qdd_d + (q_d - q) * 400.0 + (qd_d - qd) * 40.0;
        arm.inverse_dynamics(q, qd, &a)
    };
    let accel = |q: &SVector<f64, 3>, qd: &SVector<f64, 3>, t: f64, tau: &SVector<f64, 3>| {
        let ext = if t >= t0 - 1e-9 { tau_e } else { zero };
        let h: SMatrix<f64, 3, 3> = arm.mass_matrix(q);
        // H q̈ = τ_J - τ_e (load convention) - (C q̇ + g)
        let rhs = tau - ext - arm.inverse_dynamics(q, qd, &zero);
        h.lu().solve(&rhs).unwrap()
    };
    let mut obs = MomentumObserver::<f64, 3>::new(k_o, dt).unwrap();
    let (mut q, mut qd) = (q0, zero);
    let h = dt / sub as f64;
    let (mut worst, mut max_speed) = (0.0f64, 0.0f64);
    let mut last = zero;
    for k in 1..=2000 {
        let tau = controller(&q, &qd, (k - 1) as f64 * dt);
        for s in 0..sub {
            let t = (k - 1) as f64 * dt + s as f64 * h;
            let (k1q, k1v) = (qd, accel(&q, &qd, t, &tau));
            let (k2q, k2v) = (
                qd + k1v * (h / 2.0),
                accel(
                    &(q + k1q * (h / 2.0)),
                    &(qd + k1v * (h / 2.0)),
                    t + h / 2.0,
                    &tau,
                ),
            );
            let (k3q, k3v) = (
                qd + k2v * (h / 2.0),
                accel(
                    &(q + k2q * (h / 2.0)),
                    &(qd + k2v * (h / 2.0)),
                    t + h / 2.0,
                    &tau,
                ),
            );
            let (k4q, k4v) = (
                qd + k3v * h,
                accel(&(q + k3q * h), &(qd + k3v * h), t + h, &tau),
            );
            q += (k1q + k2q * 2.0 + k3q * 2.0 + k4q) * (h / 6.0);
            qd += (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (h / 6.0);
        }
        let t = k as f64 * dt;
        max_speed = max_speed.max(qd.amax());
        // the joint torque held over the period just ended
        let r = *obs.update(&arm, &q, &qd, &tau);
        let elapsed = t - t0;
        for i in 0..3 {
            let want = if elapsed >= -1e-9 {
                tau_e[i] * (1.0 - (-k_o * elapsed).exp())
            } else {
                0.0
            };
            worst = worst.max((r[i] - want).abs() / tau_e.amax());
        }
        last = r;
    }
    println!("worst {worst:.4} of |τ_e|, max speed {max_speed:.2} rad/s, final {last:?}");
    assert!(max_speed > 0.5, "the arm moves ({max_speed} rad/s)");
    assert!(worst < 0.01, "first order within 1 %: {worst}");
    assert!((last - tau_e).amax() < 0.01 * tau_e.amax(), "{last:?}");
}

fn momentum_config() -> ControllerConfig<f64, 1> {
    let mut cfg = touch_config();
    cfg.estimator = Estimator::Momentum;
    cfg
}

/// Mean of the estimate and of the true contact torque over the last 2 s.
fn steady(log: &[Sample]) -> (f64, f64) {
    let tail = &log[log.len() - 2000..];
    let n = tail.len() as f64;
    (
        tail.iter()
            .map(|s| s.out.joints[0].external_torque)
            .sum::<f64>()
            / n,
        tail.iter().map(|s| s.contact).sum::<f64>() / n,
    )
}

#[test]
fn agrees_with_eq5_in_steady_contact() {
    for k_en in [3e3, 5e4] {
        let reaction = run(touch_config(), k_en, 8.0);
        let momentum = run(momentum_config(), k_en, 8.0);
        let (er, cr) = steady(&reaction);
        let (em, cm) = steady(&momentum);
        // both switched, and the sample-by-sample difference in the last 2 s is small
        assert!(momentum.iter().any(|s| s.out.joints[0].mode.code() == 1));
        let tail = momentum.len() - 2000;
        let diff = momentum[tail..]
            .iter()
            .map(|s| {
                let m = &s.out.joints[0];
                // eq. 5 on the same run: τ̂_L - (J - J_Ln) α̂ - f = τ̂_L (the model's
                // inertia is J_Ln, no load, no friction)
                let eq5 = m.estimate.load_torque;
                (m.external_torque - eq5).abs()
            })
            .fold(0.0, f64::max);
        println!(
            "K_en {k_en:e}: eq. 5 {er:.4} (truth {cr:.4}), momentum {em:.4} (truth {cm:.4}), max |momentum - eq. 5| on the momentum run {diff:.4} N·m"
        );
        assert!((er - cr).abs() < 0.1, "eq. 5 {er} vs {cr}");
        assert!((em - cm).abs() < 0.1, "momentum {em} vs {cm}");
        assert!((em - er).abs() < 0.2, "momentum {em} vs eq. 5 {er}");
        assert!(diff < 0.2, "sample by sample {diff}");
        assert!((cm + 20.0).abs() < 0.3, "settles at F_ref: {cm}");
    }
}

#[test]
fn default_estimator_is_eq5_and_bad_bandwidths_are_refused() {
    let cfg = touch_config();
    assert_eq!(cfg.estimator, Estimator::Reaction);
    for (bw, want) in [
        (0.0, Error::OutOfRange("config.momentum_bandwidth")),
        (-5.0, Error::OutOfRange("config.momentum_bandwidth")),
        (1e6, Error::OutOfRange("config.momentum_bandwidth")),
        (f64::NAN, Error::NonFinite("config.momentum_bandwidth")),
        (f64::INFINITY, Error::NonFinite("config.momentum_bandwidth")),
    ] {
        let mut c = momentum_config();
        c.momentum_bandwidth = bw;
        assert_eq!(c.validate(), Err(want), "{bw}");
        // the default estimator validates the field too (one configuration)
        let mut d = touch_config();
        d.momentum_bandwidth = bw;
        assert_eq!(d.validate(), Err(want), "{bw}");
    }
    assert!(MomentumObserver::<f32, 3>::new(f32::NAN, 1e-3).is_err());
    assert!(MomentumObserver::<f32, 3>::new(100.0, 0.0).is_err());
}

#[test]
fn f32_momentum_touches_like_f64() {
    let mut cfg = momentum_config();
    cfg.momentum_bandwidth = 150.0;
    let log = run(cfg, 1e4, 6.0);
    let (e64, c64) = steady(&log);
    let drive: JointDrive<f32> = JointDrive::example().cast();
    let mut c32 = ControllerConfig::<f32, 1>::new(1e-3, [drive]);
    c32.force_joints = [true];
    c32.estimator = Estimator::Momentum;
    c32.momentum_bandwidth = 150.0;
    let mut p = softtouch_core::plant::ReferencePlant::<f32, 1>::new(
        [softtouch_core::plant::PlantJoint {
            wall: Some(softtouch_core::plant::Wall {
                position: WALL as f32,
                stiffness: 1e4,
                damping: 20.0,
            }),
            ..softtouch_core::plant::PlantJoint::free(drive)
        }],
        1e-3,
        10,
    )
    .unwrap();
    p.set_rest(&SVector::from([START as f32]));
    let m = softtouch_core::DecoupledJoints::new(
        SVector::from([drive.link_inertia]),
        SVector::zeros(),
        SVector::zeros(),
        0.01,
    )
    .unwrap();
    let mut ctl = Controller::new(c32, m).unwrap();
    ctl.reset(&p.measure().motor_angle);
    let mut meas = p.measure();
    let (mut est, mut contact) = (0.0f64, 0.0f64);
    for k in 0..6000 {
        let r = approach(k as f64 * DT);
        let r = Reference {
            position: r.position.cast(),
            velocity: r.velocity.cast(),
        };
        let out = ctl.step(&meas, &r);
        assert!(out.current[0].is_finite());
        meas = p.step(&out.current);
        if k >= 4000 {
            est += out.joints[0].external_torque as f64 / 2000.0;
            contact += p.contact_torque()[0] as f64 / 2000.0;
        }
    }
    println!("f64 {e64:.4}/{c64:.4}, f32 {est:.4}/{contact:.4}");
    assert!((est - e64).abs() < 0.2 && (contact - c64).abs() < 0.2);
}

fn any_value() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -100.0..100.0f64,
        1 => prop::num::f64::ANY,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    /// Non-finite or absurd measurements and references, after a sane run (maybe into
    /// force control), never give a non-finite or out-of-limit command with the momentum
    /// observer, on the single joint and on the 3-DOF arm; and after a reset it runs again.
    #[test]
    fn non_finite_input_never_gives_a_non_finite_command(
        samples in prop::collection::vec((any_value(), any_value(), any_value()), 1..100),
        warmup in 0usize..4000,
    ) {
        let cfg = momentum_config();
        let limit = cfg.drives[0].current_limit;
        let mut p = plant(3e3);
        let mut ctl = Controller::new(cfg, model(&cfg.drives[0])).unwrap();
        ctl.reset(&p.measure().motor_angle);
        let mut meas = p.measure();
        for k in 0..warmup {
            let out = ctl.step(&meas, &approach(k as f64 * DT));
            prop_assert!(out.current[0].is_finite());
            meas = p.step(&out.current);
        }
        for (angle, current, reference) in samples {
            let m = Measurement {
                motor_angle: SVector::from([meas.motor_angle[0] + angle * 1e-3 * angle.abs()]),
                current: SVector::from([current]),
            };
            let r = Reference { position: SVector::from([reference]), velocity: SVector::from([reference]) };
            let out = ctl.step(&m, &r);
            prop_assert!(out.current[0].is_finite());
            prop_assert!(out.current[0].abs() <= limit);
            prop_assert!(out.joints[0].external_torque.is_finite() || out.fault.is_some());
        }
        ctl.reset(&p.measure().motor_angle);
        let out = ctl.step(&p.measure(), &approach(0.0));
        prop_assert!(out.fault.is_none());
        prop_assert!(out.current[0].is_finite() && out.joints[0].external_torque.is_finite());
    }

    #[test]
    fn arm_momentum_command_is_finite(q in prop::array::uniform3(any_value()), i in prop::array::uniform3(any_value())) {
        let arm: LinkChain<f64, 3> = example::arm3().unwrap();
        let mut drives = [JointDrive::example(); 3];
        let zero = SVector::<f64, 3>::zeros();
        let q0 = SVector::<f64, 3>::from([0.0, 0.3, -0.6]);
        let h = arm.mass_matrix(&q0);
        for (k, d) in drives.iter_mut().enumerate() {
            d.link_inertia = h[(k, k)];
        }
        let mut cfg = ControllerConfig::<f64, 3>::new(1e-3, drives);
        cfg.force_joints = [true, false, false];
        cfg.estimator = Estimator::Momentum;
        let mut ctl = Controller::new(cfg, arm).unwrap();
        let m0 = q0 * 100.0;
        ctl.reset(&m0);
        let g = arm.inverse_dynamics(&q0, &zero, &zero);
        let hold = Measurement { motor_angle: m0, current: g / (100.0 * 0.5) };
        let r = Reference { position: q0, velocity: zero };
        for _ in 0..50 {
            let out = ctl.step(&hold, &r);
            prop_assert!(out.current.iter().all(|c| c.is_finite()));
        }
        let m = Measurement { motor_angle: m0 + SVector::from(q) * 1e-3, current: SVector::from(i) };
        let out = ctl.step(&m, &r);
        prop_assert!(out.current.iter().all(|c| c.is_finite()));
        for (c, d) in out.current.iter().zip(drives.iter()) {
            prop_assert!(c.abs() <= d.current_limit);
        }
    }
}
