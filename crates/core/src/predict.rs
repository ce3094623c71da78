//! What a configuration will do on a surface, before running the arm: the whole touch of
//! one joint on the models the controller is designed on.
//!
//! eq. 6 assumes an ideal speed loop, so its settling time is not the arm's (it predicts
//! 0.8 s where the arm takes 5.6 s). [`predict_touch`] instead runs the controller itself
//! ([`Controller`], with its observer, speed loop, switching and force law, at its
//! period) against the two-inertia joint of the drive ([`crate::plant`], RK4 at a tenth
//! of the period) and a linear spring-damper surface, with the measurement delayed by
//! `delay_samples` periods as on the drive, from rest through the approach, the impact
//! and the switch to the end, with the link's viscous and Coulomb friction. What it
//! leaves out: the other joints and gravity (the feed-forward cancels them in the
//! controller's model), encoder quantisation
//! and current noise, the current loop's lag, a surface that moves or crushes. Its
//! settling time and overshoot are compared with the simulated arm in the sim's tests.

use nalgebra::SVector;

use crate::dynamics::DecoupledJoints;
use crate::error::{check_positive, check_range, Error};
use crate::plant::{PlantJoint, ReferencePlant, Wall};
use crate::supervisor::{Controller, ControllerConfig, Mode, Reference};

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
        }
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

/// Predicts the touch of joint 0 of `cfg` (one joint; its `force_ref` and
/// `switch_threshold` as configured, `force_joints[0]` is forced on) on the surface of
/// `spec`. The drive's `link_inertia` is the true `J_L`. Never panics; errors name the
/// bad field.
pub fn predict_touch(
    cfg: &ControllerConfig<f64, 1>,
    spec: &TouchSpec,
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
    let start = v * (ramp / 2.0 + spec.approach_time);
    let wall = Wall {
        position: 0.0,
        stiffness: spec.stiffness,
        damping: spec.damping,
    };
    let mut plant = ReferencePlant::new(
        [PlantJoint {
            wall: Some(wall),
            coulomb: spec.coulomb,
            coulomb_speed: spec.coulomb_speed,
            ..PlantJoint::free(drive)
        }],
        dt,
        10,
    )?;
    plant.set_rest(&SVector::from([start]));
    let model = DecoupledJoints::new(
        SVector::from([drive.link_inertia]),
        SVector::zeros(),
        SVector::from([spec.coulomb]),
        spec.coulomb_speed,
    )?;
    // Mirrored: the controller sees the push in the negative direction.
    cfg.force_ref = [-f_ref.abs()];
    cfg.switch_threshold = [-cfg.switch_threshold[0].abs()];
    let f_ref = cfg.force_ref[0];
    let mut ctl = Controller::new(cfg, model)?;
    let first = plant.measure();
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
        let m = plant.step(&out.current);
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
    fn bad_specs_are_refused_with_the_field() {
        let c = config(ForceLaw::Adaptive);
        let e = predict_touch(&c, &TouchSpec::new(-1.0, 0.0, -0.25)).unwrap_err();
        assert_eq!(e.field(), "predict.stiffness");
        let e = predict_touch(&c, &TouchSpec::new(1e4, 0.0, 0.25)).unwrap_err();
        assert_eq!(e.field(), "predict.approach_speed");
        let e = predict_touch(&c, &TouchSpec::new(1e4, f64::NAN, -0.25)).unwrap_err();
        assert_eq!(e.field(), "predict.damping");
    }
}
