//! Issue 12, items 1-2 on the core's reference plant: the friction compensation choices
//! (`FrictionCompensation`) against the noise of the link-speed estimate, and the online
//! bias of the estimate (`OnlineBias`): learnt in free space, frozen at contact.

mod common;

use common::{approach, touch_config, DT, START, WALL};
use nalgebra::SVector;
use softtouch_core::dynamics::DecoupledJoints;
use softtouch_core::plant::{PlantJoint, ReferencePlant, Wall};
use softtouch_core::supervisor::{
    Controller, ControllerConfig, Estimator, FrictionCompensation, Mode, OnlineBias,
};
use softtouch_core::{Error, JointDrive};

/// Link-side Coulomb friction of the plant and the model, N·m, and its smoothing speed.
const COULOMB: f64 = 3.0;
const COULOMB_SPEED: f64 = 0.01;

/// A deterministic noise source (xorshift), uniform in [-1, 1).
struct Noise(u64);

impl Noise {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// One run's log: the estimate, the true contact torque, the bias, the mode per sample.
struct Run {
    estimate: Vec<f64>,
    contact: Vec<f64>,
    bias: Vec<f64>,
    force: Vec<bool>,
}

/// The touch of `common` with link friction (plant and model alike), a constant load
/// `load` on the plant's link that the model does not know (N·m), and sensor noise: the
/// motor angle quantised to 2^16 counts per turn and 0.01 A (uniform, rms) on the current.
fn run(cfg: ControllerConfig<f64, 1>, load: f64, k_en: f64, seconds: f64) -> Run {
    let drive = JointDrive::example();
    let mut p = ReferencePlant::new(
        [PlantJoint {
            load_torque: load,
            coulomb: COULOMB,
            coulomb_speed: COULOMB_SPEED,
            wall: Some(Wall {
                position: WALL,
                stiffness: k_en,
                damping: 0.002 * k_en,
            }),
            ..PlantJoint::free(drive)
        }],
        DT,
        10,
    )
    .unwrap();
    p.set_rest(&SVector::from([START]));
    let model = DecoupledJoints::new(
        SVector::from([drive.link_inertia]),
        SVector::zeros(),
        SVector::from([COULOMB]),
        COULOMB_SPEED,
    )
    .unwrap();
    let mut ctl = Controller::new(cfg, model).unwrap();
    let mut noise = Noise(0x9e37_79b9_7f4a_7c15);
    let count = 2.0 * core::f64::consts::PI / 65536.0;
    let sense = |p: &ReferencePlant<f64, 1>, noise: &mut Noise| {
        let mut m = p.measure();
        m.motor_angle[0] = (m.motor_angle[0] / count).round() * count;
        m.current[0] += 0.01 * 3f64.sqrt() * noise.next();
        m
    };
    let mut meas = sense(&p, &mut noise);
    ctl.reset(&meas.motor_angle);
    let n = (seconds / DT) as usize;
    let mut r = Run {
        estimate: Vec::with_capacity(n),
        contact: Vec::with_capacity(n),
        bias: Vec::with_capacity(n),
        force: Vec::with_capacity(n),
    };
    for k in 0..n {
        let out = ctl.step(&meas, &approach(k as f64 * DT));
        p.step(&out.current);
        meas = sense(&p, &mut noise);
        r.estimate.push(out.joints[0].external_torque);
        r.contact.push(p.contact_torque()[0]);
        r.bias.push(ctl.estimate_bias()[0]);
        r.force.push(out.joints[0].mode == Mode::Force);
    }
    r
}

/// RMS of estimate - truth over the last 2 s, N·m.
fn steady_rms(r: &Run) -> f64 {
    let tail = r.estimate.len() - 2000;
    let sq: f64 = r.estimate[tail..]
        .iter()
        .zip(&r.contact[tail..])
        .map(|(e, c)| (e - c).powi(2))
        .sum();
    (sq / 2000.0).sqrt()
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

#[test]
fn friction_choices_take_the_noise_out_of_the_estimate() {
    let with = |f: FrictionCompensation, filter: f64| {
        let mut c = touch_config();
        c.friction_compensation = f;
        c.friction_speed_filter = filter;
        c
    };
    for estimator in [Estimator::Reaction, Estimator::Momentum] {
        let cfg = |f, filter| ControllerConfig {
            estimator,
            ..with(f, filter)
        };
        let today = steady_rms(&run(
            cfg(FrictionCompensation::Estimate, 0.0),
            0.0,
            1e4,
            7.0,
        ));
        let reference = steady_rms(&run(
            cfg(FrictionCompensation::Reference, 0.0),
            0.0,
            1e4,
            7.0,
        ));
        let band = steady_rms(&run(
            cfg(FrictionCompensation::StictionBand, 0.01),
            0.0,
            1e4,
            7.0,
        ));
        println!(
            "{estimator:?}: steady rms of estimate - truth: f(ω̂_L) {today:.4}, reference {reference:.4}, stiction band {band:.4} N·m"
        );
        // the noise is there to take out (today's > 0.2 N·m = 1 % of |F_ref|); the
        // momentum observer low-passes it at K_O already, so it gains less
        let gain = match estimator {
            Estimator::Reaction => 0.5,
            Estimator::Momentum => 0.9,
        };
        assert!(today > 0.2, "{today}");
        assert!(reference < gain * today, "{reference} vs {today}");
        assert!(band < gain * today, "{band} vs {today}");
    }
}

#[test]
fn bias_converges_in_free_space_and_freezes_at_contact() {
    // a 4 N·m load the model does not know: 20 % of |F_ref|
    let load = 4.0;
    let mut cfg = touch_config();
    cfg.friction_compensation = FrictionCompensation::StictionBand;
    cfg.friction_speed_filter = 0.01;
    let off = run(cfg, load, 1e4, 7.0);
    cfg.online_bias.enabled = true;
    let on = run(cfg, load, 1e4, 7.0);
    // without the update the free-space estimate reads the load (1-3 s: moving, no contact)
    let free = &off.estimate[1000..3000];
    let offset = mean(free);
    assert!((offset.abs() - load).abs() < 0.1 * load, "offset {offset}");
    // with it the bias has converged on that offset before the contact (3.3 s)
    let before = on.bias[3000];
    println!("free-space offset {offset:.4}, bias at 3 s {before:.4} N·m");
    assert!(
        (before - offset).abs() < 0.02 * load,
        "{before} vs {offset}"
    );
    assert!(mean(&on.estimate[2000..3000]).abs() < 0.02 * load);
    // frozen from the switch on: the bias never changes after it
    let switch = on.force.iter().position(|&f| f).expect("switches");
    let frozen = on.bias[switch];
    assert!(on.bias[switch..].iter().all(|&b| b == frozen));
    assert!(
        (frozen - offset).abs() < 0.03 * load,
        "{frozen} vs {offset}"
    );
    // and in steady contact the estimate is the truth's, the force the reference
    let tail = on.estimate.len() - 2000;
    let (e_on, c_on) = (mean(&on.estimate[tail..]), mean(&on.contact[tail..]));
    let (e_off, c_off) = (mean(&off.estimate[tail..]), mean(&off.contact[tail..]));
    println!(
        "steady: with the bias estimate {e_on:.4} truth {c_on:.4}; without {e_off:.4} truth {c_off:.4} N·m"
    );
    assert!((e_on - c_on).abs() < 0.1, "{e_on} vs {c_on}");
    assert!((c_on + 20.0).abs() < 0.2, "{c_on}");
    assert!(
        (c_off + 20.0).abs() > 0.8 * load,
        "{c_off}: the load was force error"
    );
}

#[test]
fn bias_does_not_absorb_a_slow_push() {
    // The grid's 1e2 N·m/rad, 0.25 rad/s cell: the push rises at 25 N·m/s, slower than
    // the onset level (3 N·m) is reached through a bias that follows it with its 0.1 s
    // low-pass. With the gates (defaults: 10 N·m/rad, 1 N·m) it is not learnt.
    let load = 4.0;
    let mut cfg = touch_config();
    cfg.online_bias.enabled = true;
    let gated = run(cfg, load, 1e2, 7.0);
    cfg.online_bias.pose_gradient = f64::INFINITY;
    cfg.online_bias.deviation = f64::INFINITY;
    let ungated = run(cfg, load, 1e2, 7.0);
    // before the contact (3.3 s) both have the load
    let before = gated.bias[3200];
    assert!((before - ungated.bias[3200]).abs() < 0.05 * load);
    assert!((before.abs() - load).abs() < 0.05 * load, "{before}");
    let tail = gated.contact.len() - 1000;
    // the estimate's error in contact (last 1 s), N·m: what the force loop is fed
    let error = |r: &Run| mean(&r.estimate[tail..]) - mean(&r.contact[tail..]);
    let frozen = |r: &Run| r.bias[r.force.iter().position(|&f| f).expect("switches")];
    println!(
        "bias before contact {before:.3}; at the switch gated {:.3}, ungated {:.3} N·m; estimate error in contact gated {:.3}, ungated {:.3} N·m",
        frozen(&gated),
        frozen(&ungated),
        error(&gated),
        error(&ungated)
    );
    // gated: the bias at the switch is the load's (within 0.75 % of |F_ref|), and so is
    // the estimate in contact (1 %)
    assert!((frozen(&gated) - before).abs() < 0.15, "{}", frozen(&gated));
    assert!(error(&gated).abs() < 0.2, "{}", error(&gated));
    // ungated (the low-pass alone): the bias took part of the push, which the estimate
    // then misses
    assert!(
        (frozen(&ungated) - before).abs() > 1.0,
        "{}",
        frozen(&ungated)
    );
    assert!(error(&ungated) > 1.0, "{}", error(&ungated));
}

#[test]
fn bias_never_exceeds_its_limit() {
    let mut cfg = touch_config();
    cfg.online_bias.enabled = true;
    cfg.online_bias.limit = 1.5;
    let r = run(cfg, 4.0, 1e4, 2.0);
    assert!(r.bias.iter().all(|b| b.abs() <= 1.5));
    assert!(r.bias.iter().any(|b| b.abs() == 1.5));
}

#[test]
fn bad_friction_and_bias_values_are_refused_by_name() {
    let base = touch_config();
    for (v, want) in [
        (f64::NAN, Error::NonFinite("config.friction_band")),
        (-0.01, Error::OutOfRange("config.friction_band")),
        (2.0, Error::OutOfRange("config.friction_band")),
    ] {
        let c = ControllerConfig {
            friction_band: v,
            ..base
        };
        assert_eq!(c.validate(), Err(want), "{v}");
    }
    for (v, want) in [
        (0.0, Error::OutOfRange("config.online_bias.time_constant")),
        (-1.0, Error::OutOfRange("config.online_bias.time_constant")),
        (11.0, Error::OutOfRange("config.online_bias.time_constant")),
        (
            f64::NAN,
            Error::NonFinite("config.online_bias.time_constant"),
        ),
    ] {
        let c = ControllerConfig {
            online_bias: OnlineBias {
                time_constant: v,
                ..base.online_bias
            },
            ..base
        };
        assert_eq!(c.validate(), Err(want), "{v}");
    }
    for v in [0.0, -1.0, f64::NAN] {
        let c = ControllerConfig {
            online_bias: OnlineBias {
                limit: v,
                ..base.online_bias
            },
            ..base
        };
        assert_eq!(
            c.validate(),
            Err(Error::OutOfRange("config.online_bias.limit")),
            "{v}"
        );
    }
    for (v, want) in [
        (-1.0, Error::OutOfRange("config.online_bias.pose_gradient")),
        (
            f64::NAN,
            Error::NonFinite("config.online_bias.pose_gradient"),
        ),
    ] {
        let c = ControllerConfig {
            online_bias: OnlineBias {
                pose_gradient: v,
                ..base.online_bias
            },
            ..base
        };
        assert_eq!(c.validate(), Err(want), "{v}");
        assert_eq!(
            Controller::new(c, common::model(&JointDrive::example())).err(),
            Some(want)
        );
    }
    for (v, want) in [
        (0.0, Error::OutOfRange("config.online_bias.deviation")),
        (-1.0, Error::OutOfRange("config.online_bias.deviation")),
        (f64::NAN, Error::NonFinite("config.online_bias.deviation")),
    ] {
        let c = ControllerConfig {
            online_bias: OnlineBias {
                deviation: v,
                ..base.online_bias
            },
            ..base
        };
        assert_eq!(c.validate(), Err(want), "{v}");
    }
    // infinity turns the limit, the rate bound and the gate off; a zero gradient is valid
    for ob in [
        OnlineBias {
            limit: f64::INFINITY,
            ..base.online_bias
        },
        OnlineBias {
            pose_gradient: f64::INFINITY,
            deviation: f64::INFINITY,
            ..base.online_bias
        },
        OnlineBias {
            pose_gradient: 0.0,
            ..base.online_bias
        },
    ] {
        let c = ControllerConfig {
            online_bias: ob,
            ..base
        };
        assert_eq!(c.validate(), Ok(()));
    }
    assert_eq!(base.online_bias.pose_gradient, 10.0);
    assert_eq!(base.online_bias.deviation, 1.0);
    // the defaults leave the paper's eq. 5 as it was
    assert_eq!(base.friction_compensation, FrictionCompensation::Estimate);
    assert!(!base.online_bias.enabled);
}
