//! What a configuration will do on a surface, before running the arm: the whole touch of
//! one joint on the models the controller is designed on.
//!
//! eq. 6 assumes an ideal speed loop, so its settling time is not the arm's (it predicts
//! 0.8 s where the arm takes 5.6 s). [`predict_touch`] instead runs the controller itself
//! ([`Controller`], with its observer, speed loop, switching and force law, at its
//! period) against the two-inertia joint of the drive ([`crate::plant`], RK4 at a tenth
//! of the period) and a linear spring-damper surface, with the measurement delayed by
//! `delay_samples` periods as on the drive, from rest through the approach, the impact
//! and the switch to the end, with the link's viscous and Coulomb friction, and, when
//! the [`TouchSpec`] asks for them, the drive's encoder counts, current noise and current
//! loop lag and the arm's `tanh` friction law. What it leaves out: the other joints and
//! gravity (the feed-forward cancels them in the controller's model), the plate's own
//! mass, a surface that moves or crushes. Its
//! settling time and overshoot are compared with the simulated arm in the sim's tests.

use nalgebra::SVector;

use crate::drive::JointDrive;
use crate::dynamics::DecoupledJoints;
use crate::error::{check_positive, check_range, Error};
use crate::plant::{PlantJoint, ReferencePlant, Wall};
use crate::supervisor::{Controller, ControllerConfig, Measurement, Mode, Reference};

/// The touch to predict.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TouchSpec {
    /// `K_en`: surface stiffness at the joint, N·m/rad.
    pub stiffness: f64,
    /// `D_en`: surface damping at the joint, N·m·s/rad.
    pub damping: f64,
    /// Approach speed, rad/s (link side; its sign is the push direction, `sign(F_ref)`).
    pub approach_speed: f64,
    /// How long the approach takes before the first contact, s (after a 0.2 s ramp of
    /// the speed reference). Default 0.5.
    pub approach_time: f64,
    /// Simulated time after the first contact, s. Default 3.
    pub after_contact: f64,
    /// Measurement delay, control periods. Default 1 (as the simulated arm's sensors).
    pub delay_samples: usize,
    /// Coulomb friction on the link, N·m, smoothed below `coulomb_speed`; the
    /// controller's model has the same. Default 0.
    pub coulomb: f64,
    /// Speed under which the Coulomb friction is smoothed, rad/s. Default 0.01.
    pub coulomb_speed: f64,
    /// The joint's friction is `F_c tanh(ω_L/coulomb_speed)` (the simulated arm's law)
    /// while the controller's model keeps `F_c ω_L/(|ω_L| + coulomb_speed)`. Default
    /// false (both the model's).
    pub tanh_friction: bool,
    /// Motor encoder resolution, counts per revolution: the measured angle is floored to
    /// a count. 0 (the default): exact angles.
    pub encoder_counts: u64,
    /// Current measurement noise, A rms (approximately Gaussian: the sum of 12 uniform
    /// draws of a xorshift generator seeded by `seed`). Default 0.
    pub current_noise_rms: f64,
    /// Seed of the current noise. Default 0.
    pub seed: u64,
    /// The current loop's bandwidth, rad/s: a first-order lag from the command to the
    /// motor current (each period applies its mean over the period, and the measurement
    /// reads its end). 0 (the default): the current is as commanded.
    pub current_bandwidth: f64,
    /// The joint the surface is held against, if any ([`Support`]). Default `None`: the
    /// surface is fixed.
    pub support: Option<Support>,
}

/// A second joint in series with the surface: on an arm the contact loads the other
/// joints too, and their position loops give way and then pull back (at their `K_pp`),
/// which moves the surface as the touching joint sees it. The support is a two-inertia
/// joint run by its own controller in position mode (holding where it starts), loaded by
/// `ratio` times the touching joint's contact torque; the surface as the touching joint
/// sees it moves by `ratio` times the support's deflection (`ratio`: the support's lever
/// over the touching joint's, both about the contact normal). The two are coupled once
/// per control period; the inertial coupling between them is left out.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Support {
    /// The support joint's controller (position mode only; its `drives[0].link_inertia`
    /// is the true inertia about its axis).
    pub config: ControllerConfig<f64, 1>,
    /// Support torque per touching-joint contact torque (dimensionless, ≥ 0).
    pub ratio: f64,
    /// Coulomb friction on the support's link, N·m (the touch's `tanh` law and
    /// `coulomb_speed`).
    pub coulomb: f64,
}

impl TouchSpec {
    /// A touch of a surface of stiffness `k_en` (N·m/rad) and damping `d_en`
    /// (N·m·s/rad) at `approach_speed` (rad/s), the other fields at their defaults.
    pub fn new(k_en: f64, d_en: f64, approach_speed: f64) -> Self {
        TouchSpec {
            stiffness: k_en,
            damping: d_en,
            approach_speed,
            approach_time: 0.5,
            after_contact: 3.0,
            delay_samples: 1,
            coulomb: 0.0,
            coulomb_speed: 0.01,
            tanh_friction: false,
            encoder_counts: 0,
            current_noise_rms: 0.0,
            seed: 0,
            current_bandwidth: 0.0,
            support: None,
        }
    }
}

/// What the drive's sensors and current loop do to the ideal plant's signals
/// ([`TouchSpec::encoder_counts`], `current_noise_rms`, `current_bandwidth`).
struct DriveSignals {
    /// Encoder count, rad (0: exact).
    count: f64,
    noise: f64,
    state: u64,
    /// `exp(-ω_c dt)` (0: no lag).
    decay: f64,
    /// Mean over a period of the lag's step response deficit: `(1 - decay) / (ω_c dt)`.
    mean_decay: f64,
    current: f64,
}

impl DriveSignals {
    fn new(spec: &TouchSpec, dt: f64) -> Self {
        let count = if spec.encoder_counts > 0 {
            2.0 * core::f64::consts::PI / spec.encoder_counts as f64
        } else {
            0.0
        };
        let a = spec.current_bandwidth * dt;
        let (decay, mean_decay) = if a > 0.0 {
            let d = nalgebra::ComplexField::exp(-a);
            (d, (1.0 - d) / a)
        } else {
            (0.0, 0.0)
        };
        DriveSignals {
            count,
            noise: spec.current_noise_rms,
            // xorshift needs a non-zero state
            state: spec.seed ^ 0x9E37_79B9_7F4A_7C15,
            decay,
            mean_decay,
            current: 0.0,
        }
    }

    /// The current applied over the period for `command` (A, clamped to `limit`), and
    /// the current at its end.
    fn apply(&mut self, command: f64, limit: f64) -> (f64, f64) {
        let c = command.clamp(-limit, limit);
        let gap = self.current - c;
        let mean = c + gap * self.mean_decay;
        self.current = c + gap * self.decay;
        (mean, self.current)
    }

    fn angle(&self, theta: f64) -> f64 {
        if self.count == 0.0 {
            return theta;
        }
        let x = theta / self.count;
        let mut n = x as i64 as f64;
        if n > x {
            n -= 1.0;
        }
        n * self.count
    }

    fn uniform(&mut self) -> f64 {
        let mut x = self.state;
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        self.state = x;
        (x >> 11) as f64 / (1u64 << 53) as f64
    }

    fn current_noise(&mut self) -> f64 {
        if self.noise == 0.0 {
            return 0.0;
        }
        let mut s = -6.0;
        for _ in 0..12 {
            s += self.uniform();
        }
        self.noise * s
    }
}

/// With a [`Support`], both plants advance in this many RK4 steps per period, the
/// coupling (the support's load and the surface's position) updated at each: a tenth of
/// the period, the same RK4 step as without a support.
const SUPPORT_SUBSTEPS: u32 = 10;

/// One joint of the true plant (its link's Coulomb friction `coulomb`, N·m, with the
/// spec's smoothing speed and law, and `wall`), advanced `dt` (s) in `substeps` RK4 steps
/// per [`ReferencePlant::step`], and the controller's model of it.
fn one_joint(
    drive: JointDrive<f64>,
    coulomb: f64,
    wall: Option<Wall<f64>>,
    spec: &TouchSpec,
    dt: f64,
    substeps: u32,
) -> Result<(ReferencePlant<f64, 1>, DecoupledJoints<f64, 1>), Error> {
    let mut plant = ReferencePlant::new(
        [PlantJoint {
            wall,
            coulomb,
            coulomb_speed: spec.coulomb_speed,
            ..PlantJoint::free(drive)
        }],
        dt,
        substeps,
    )?;
    if spec.tanh_friction {
        plant = plant.with_tanh_friction();
    }
    let model = DecoupledJoints::new(
        SVector::from([drive.link_inertia]),
        SVector::zeros(),
        SVector::from([coulomb]),
        spec.coulomb_speed,
    )?;
    Ok((plant, model))
}

/// The [`Support`] joint while the touch runs: its plant, controller and sensors.
struct SupportJoint {
    ratio: f64,
    plant: ReferencePlant<f64, 1>,
    ctl: Controller<f64, 1, DecoupledJoints<f64, 1>>,
    signals: DriveSignals,
    delayed: [Measurement<f64, 1>; 101],
    limit: f64,
}

impl SupportJoint {
    fn new(support: &Support, spec: &TouchSpec) -> Result<Self, Error> {
        check_range(support.ratio, 0.0, 1e3, "predict.support.ratio")?;
        check_range(support.coulomb, 0.0, 1e4, "predict.support.coulomb")?;
        let mut cfg = support.config;
        cfg.force_joints = [false];
        let drive = cfg.drives[0];
        let step = cfg.dt / SUPPORT_SUBSTEPS as f64;
        let (mut plant, model) = one_joint(drive, support.coulomb, None, spec, step, 1)?;
        plant.set_rest(&SVector::zeros());
        let mut ctl = Controller::new(cfg, model)?;
        let signals = DriveSignals::new(
            &TouchSpec {
                seed: spec.seed ^ 1,
                ..*spec
            },
            cfg.dt,
        );
        let mut first = plant.measure();
        first.motor_angle[0] = signals.angle(first.motor_angle[0]);
        ctl.reset(&first.motor_angle);
        Ok(SupportJoint {
            ratio: support.ratio,
            plant,
            ctl,
            signals,
            delayed: [first; 101],
            limit: drive.current_limit,
        })
    }

    /// The support controller's current over the next period (holding its start
    /// angle), A, and the current at the period's end (with the current loop's lag).
    fn control(&mut self, spec: &TouchSpec) -> Result<(f64, f64), Error> {
        let hold = Reference {
            position: SVector::zeros(),
            velocity: SVector::zeros(),
        };
        let out = self.ctl.step(&self.delayed[spec.delay_samples], &hold);
        if out.fault.is_some() {
            return Err(Error::Unstable("predict.support.fault"));
        }
        Ok(if spec.current_bandwidth > 0.0 {
            self.signals.apply(out.current[0], self.limit)
        } else {
            (out.current[0], out.current[0])
        })
    }

    /// One physics sub-step at `current` (A) under `ratio` times the touching joint's
    /// push `push` (N·m, positive pushing); returns where the surface then is, as the
    /// touching joint sees it (rad: the support gives way in the load's direction, which
    /// is negative, and takes the surface with it).
    fn physics(&mut self, current: f64, push: f64) -> f64 {
        self.plant.set_load_torque(0, self.ratio * push);
        self.plant.step(&SVector::from([current]));
        self.ratio * self.plant.link_angle()[0]
    }

    /// The period's measurement, after its sub-steps (`at_end`: the current at its end).
    fn measure(&mut self, at_end: f64, spec: &TouchSpec) {
        let mut m = self.plant.measure();
        m.current[0] = at_end + self.signals.current_noise();
        m.motor_angle[0] = self.signals.angle(m.motor_angle[0]);
        for i in (1..=spec.delay_samples).rev() {
            self.delayed[i] = self.delayed[i - 1];
        }
        self.delayed[0] = m;
    }
}

/// The predicted touch. Times from the first contact, s; torques N·m.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TouchPrediction {
    /// Time of the switch to force mode after first contact (`None`: never switched).
    pub switch_s: Option<f64>,
    /// Settling time: from first contact until the contact torque stays within 5 % of
    /// `F_ref` (`None`: not settled at the end).
    pub settle_s: Option<f64>,
    /// Largest push over the whole touch, N·m (the impact).
    pub peak: f64,
    /// Overshoot after the switch: largest push after it over `|F_ref|`, minus 1
    /// (0 if it never exceeds `|F_ref|`).
    pub overshoot: f64,
    /// Contact torque at the end, N·m.
    pub final_torque: f64,
}

/// One control period of a predicted touch (push coordinates: positive while pushing).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TouchSample {
    /// Time since the start of the run, at the end of the period, s.
    pub t: f64,
    /// Time since the first contact, s (`None` before it).
    pub since_contact: Option<f64>,
    /// True contact push, N·m.
    pub push: f64,
    /// The controller's push estimate `sign(F_ref) τ̂_ext`, N·m.
    pub estimate: f64,
    /// Current command, A (sign of the push direction: positive pushing).
    pub current: f64,
    /// True link speed into the surface, rad/s.
    pub link_speed: f64,
    /// The joint's mode after the period.
    pub mode: Mode,
    /// The adaptive loop's stiffness in use (seen from the motor), N·m/rad (0 outside it).
    pub stiffness: f64,
}

/// Predicts the touch of joint 0 of `cfg` (one joint; its `force_ref` and
/// `switch_threshold` as configured, `force_joints[0]` is forced on) on the surface of
/// `spec`. The drive's `link_inertia` is the true `J_L`. Never panics; errors name the
/// bad field.
pub fn predict_touch(
    cfg: &ControllerConfig<f64, 1>,
    spec: &TouchSpec,
) -> Result<TouchPrediction, Error> {
    simulate_touch(cfg, spec, |_| {})
}

/// [`predict_touch`], handing every control period to `on_sample` (to compare the
/// predicted trace with the arm's).
pub fn simulate_touch<F: FnMut(&TouchSample)>(
    cfg: &ControllerConfig<f64, 1>,
    spec: &TouchSpec,
    mut on_sample: F,
) -> Result<TouchPrediction, Error> {
    check_positive(spec.stiffness, "predict.stiffness")?;
    check_range(spec.damping, 0.0, 1e9, "predict.damping")?;
    check_range(
        spec.approach_speed.abs(),
        1e-3,
        10.0,
        "predict.approach_speed",
    )?;
    check_range(spec.approach_time, 0.0, 100.0, "predict.approach_time")?;
    check_range(spec.after_contact, 1e-3, 100.0, "predict.after_contact")?;
    check_range(spec.coulomb, 0.0, 1e4, "predict.coulomb")?;
    check_positive(spec.coulomb_speed, "predict.coulomb_speed")?;
    check_range(
        spec.current_noise_rms,
        0.0,
        1e3,
        "predict.current_noise_rms",
    )?;
    check_range(
        spec.current_bandwidth,
        0.0,
        1e9,
        "predict.current_bandwidth",
    )?;
    if spec.delay_samples > 100 {
        return Err(Error::OutOfRange("predict.delay_samples"));
    }
    let mut cfg = *cfg;
    cfg.force_joints = [true];
    let dt = cfg.dt;
    let drive = cfg.drives[0];
    let f_ref = cfg.force_ref[0];
    let sign = if f_ref < 0.0 { -1.0 } else { 1.0 };
    if spec.approach_speed * sign <= 0.0 {
        return Err(Error::OutOfRange("predict.approach_speed"));
    }
    // The plant's wall is on the negative side: mirror a positive push.
    let v = spec.approach_speed.abs();
    let ramp = 0.2;
    // Without a support one plant step per period of ten RK4 steps, with one ten
    // steps of one, the coupling updated between them (the same RK4 step either way).
    let substeps = if spec.support.is_some() {
        SUPPORT_SUBSTEPS
    } else {
        1
    };
    let start = v * (ramp / 2.0 + spec.approach_time);
    let wall = Wall {
        position: 0.0,
        stiffness: spec.stiffness,
        damping: spec.damping,
    };
    let step = dt / substeps as f64;
    let (mut plant, model) = one_joint(drive, spec.coulomb, Some(wall), spec, step, 10 / substeps)?;
    plant.set_rest(&SVector::from([start]));
    let mut support = match &spec.support {
        Some(sup) => Some(SupportJoint::new(sup, spec)?),
        None => None,
    };
    // Mirrored: the controller sees the push in the negative direction.
    cfg.force_ref = [-f_ref.abs()];
    cfg.switch_threshold = [-cfg.switch_threshold[0].abs()];
    let f_ref = cfg.force_ref[0];
    let mut ctl = Controller::new(cfg, model)?;
    let mut signals = DriveSignals::new(spec, dt);
    let mut first = plant.measure();
    first.motor_angle[0] = signals.angle(first.motor_angle[0]);
    ctl.reset(&first.motor_angle);
    let mut delayed = [first; 101];
    let horizon = ramp + spec.approach_time * 2.0 + 1.0 + spec.after_contact;
    let n = (horizon / dt) as usize + 1;
    let mut p = TouchPrediction::default();
    let (mut contact_at, mut switch_at, mut last_outside) = (None::<f64>, None::<f64>, None);
    let mut end = None;
    for k in 0..n {
        let t = k as f64 * dt;
        let (pos, vel) = if t < ramp {
            (start - v * t * t / (2.0 * ramp), -v * t / ramp)
        } else {
            (start - v * (t - ramp / 2.0), -v)
        };
        let reference = Reference {
            position: SVector::from([pos]),
            velocity: SVector::from([vel]),
        };
        let meas = delayed[spec.delay_samples];
        let out = ctl.step(&meas, &reference);
        let lagged = spec.current_bandwidth > 0.0;
        let (applied, at_end) = if lagged {
            signals.apply(out.current[0], drive.current_limit)
        } else {
            (out.current[0], out.current[0])
        };
        let mut m = match support.as_mut() {
            None => plant.step(&SVector::from([applied])),
            Some(sup) => {
                let (sup_applied, sup_at_end) = sup.control(spec)?;
                for _ in 0..substeps {
                    let position = sup.physics(sup_applied, -plant.contact_torque()[0]);
                    plant.set_wall(0, Some(Wall { position, ..wall }));
                    plant.step(&SVector::from([applied]));
                }
                sup.measure(sup_at_end, spec);
                plant.measure()
            }
        };
        if lagged {
            m.current[0] = at_end;
        }
        m.current[0] += signals.current_noise();
        m.motor_angle[0] = signals.angle(m.motor_angle[0]);
        for i in (1..=spec.delay_samples).rev() {
            delayed[i] = delayed[i - 1];
        }
        delayed[0] = m;
        let now = t + dt;
        let push = -plant.contact_torque()[0];
        if contact_at.is_none() && push > 0.0 {
            contact_at = Some(now);
            end = Some(k + (spec.after_contact / dt + 0.5) as usize);
        }
        on_sample(&TouchSample {
            t: now,
            since_contact: contact_at.map(|c| now - c),
            push,
            estimate: -out.joints[0].external_torque,
            current: -out.current[0],
            link_speed: -plant.link_speed()[0],
            mode: out.joints[0].mode,
            stiffness: out.joints[0].contact.stiffness,
        });
        if switch_at.is_none() && out.joints[0].mode == Mode::Force {
            switch_at = Some(now);
        }
        if out.fault.is_some() {
            return Err(Error::Unstable("predict.fault"));
        }
        if let Some(c) = contact_at {
            p.peak = p.peak.max(push);
            if switch_at.is_some() {
                p.overshoot = p.overshoot.max(push / f_ref.abs() - 1.0);
            }
            if (push - f_ref.abs()).abs() > 0.05 * f_ref.abs() {
                last_outside = Some(now - c);
            }
            p.final_torque = sign * push;
        }
        if end == Some(k) {
            break;
        }
    }
    let Some(c) = contact_at else {
        return Ok(p);
    };
    p.switch_s = switch_at.map(|s| s - c);
    p.settle_s = match last_outside {
        None => Some(0.0),
        Some(l) if l + dt < spec.after_contact - 1e-9 => Some(l + dt),
        Some(_) => None,
    };
    Ok(p)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::drive::JointDrive;
    use crate::supervisor::ForceLaw;

    fn config(law: ForceLaw) -> ControllerConfig<f64, 1> {
        let mut c = ControllerConfig::new(1e-3, [JointDrive::example()]);
        c.force_law = law;
        c
    }

    #[test]
    fn adaptive_touch_settles_fast_on_soft_and_stiff_surfaces() {
        for k_en in [1e3, 1e4, 1e5] {
            let p = predict_touch(
                &config(ForceLaw::Adaptive),
                &TouchSpec::new(k_en, 0.002 * k_en, -0.25),
            )
            .unwrap();
            let settle = p.settle_s.unwrap();
            assert!(settle < 0.5, "{k_en}: {p:?}");
            assert!((p.final_torque + 20.0).abs() < 1.0, "{k_en}: {p:?}");
        }
    }

    #[test]
    fn a_support_of_ratio_zero_changes_nothing_and_one_that_gives_way_softens_the_impact() {
        let c = config(ForceLaw::Adaptive);
        let spec = TouchSpec::new(1e5, 200.0, -0.25);
        let fixed = predict_touch(&c, &spec).unwrap();
        let held = |ratio| {
            let support = Support {
                config: ControllerConfig::new(1e-3, [JointDrive::example()]),
                ratio,
                coulomb: 0.0,
            };
            predict_touch(
                &c,
                &TouchSpec {
                    support: Some(support),
                    ..spec
                },
            )
            .unwrap()
        };
        assert_eq!(held(0.0), fixed);
        let yielding = held(0.6);
        assert!(yielding.peak < 0.95 * fixed.peak, "{yielding:?} {fixed:?}");
        assert!(yielding.settle_s.is_some(), "{yielding:?}");
        assert!((yielding.final_torque + 20.0).abs() < 1.0, "{yielding:?}");
    }

    #[test]
    fn drive_signals_quantise_lag_and_add_noise_of_the_given_rms() {
        let mut spec = TouchSpec::new(1e4, 0.0, -0.25);
        spec.encoder_counts = 1 << 17;
        spec.current_noise_rms = 0.01;
        spec.current_bandwidth = 2000.0;
        let dt = 1e-3;
        let mut s = DriveSignals::new(&spec, dt);
        let q = 2.0 * core::f64::consts::PI / (1u64 << 17) as f64;
        for theta in [0.0, 1.3 * q, -1.3 * q, -5.0 * q, 123.456] {
            let m = s.angle(theta);
            assert!(m <= theta && theta - m < q, "{theta} -> {m}");
            assert!((m / q - (m / q).round()).abs() < 1e-6);
        }
        // first-order lag: after one period the end value is 1 - exp(-ω_c dt) of a step,
        // the mean over the period less
        let (mean, end) = s.apply(1.0, 10.0);
        let want = 1.0 - (-2.0f64).exp();
        assert!((end - want).abs() < 1e-12, "{end}");
        assert!(mean < end && mean > 0.0, "{mean}");
        // the command is clamped to the limit before the lag
        let mut c = DriveSignals::new(&spec, dt);
        for _ in 0..100 {
            c.apply(50.0, 3.0);
        }
        assert!((c.apply(50.0, 3.0).1 - 3.0).abs() < 1e-9);
        let n = 20_000;
        let (mut sum, mut sq) = (0.0, 0.0);
        for _ in 0..n {
            let x = s.current_noise();
            sum += x;
            sq += x * x;
        }
        let rms = (sq / n as f64).sqrt();
        assert!((rms / 0.01 - 1.0).abs() < 0.05, "{rms}");
        assert!((sum / n as f64).abs() < 1e-3);
    }

    #[test]
    fn a_touch_with_the_drive_signals_still_settles_at_f_ref() {
        let mut spec = TouchSpec::new(1e4, 20.0, -0.25);
        spec.encoder_counts = 1 << 17;
        spec.current_noise_rms = 0.01;
        spec.current_bandwidth = 2.0 * core::f64::consts::PI * 500.0;
        spec.coulomb = 3.0;
        spec.tanh_friction = true;
        let p = predict_touch(&config(ForceLaw::Adaptive), &spec).unwrap();
        assert!(p.settle_s.is_some(), "{p:?}");
        assert!((p.final_torque + 20.0).abs() < 1.0, "{p:?}");
    }

    #[test]
    fn bad_specs_are_refused_with_the_field() {
        let c = config(ForceLaw::Adaptive);
        let e = predict_touch(&c, &TouchSpec::new(-1.0, 0.0, -0.25)).unwrap_err();
        assert_eq!(e.field(), "predict.stiffness");
        let e = predict_touch(&c, &TouchSpec::new(1e4, 0.0, 0.25)).unwrap_err();
        assert_eq!(e.field(), "predict.approach_speed");
        let e = predict_touch(&c, &TouchSpec::new(1e4, f64::NAN, -0.25)).unwrap_err();
        assert_eq!(e.field(), "predict.damping");
        let mut bad = TouchSpec::new(1e4, 0.0, -0.25);
        bad.current_noise_rms = -1.0;
        let e = predict_touch(&c, &bad).unwrap_err();
        assert_eq!(e.field(), "predict.current_noise_rms");
    }
}
