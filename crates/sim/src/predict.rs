//! The design's prediction of a scenario's touch ([`softtouch_core::predict`]) on the
//! same joint, controller configuration and surface as the simulated arm: what the
//! prediction test and `examples/predict_compare.rs` compare with the arm.

use softtouch_core::predict::{Support, TouchSpec};
use softtouch_core::supervisor::ControllerConfig;

use crate::environment::{PAPER_JOINT, PAPER_START_POSE, PAPER_TOUCH_ANGLE};
use crate::model::NJ;
use crate::{ArmModel, ScenarioConfig, SimError};

/// The joint the prediction puts in series with the surface: the shoulder, which carries
/// 0.56 of the elbow's contact torque at the touch pose (the base yaw carries none).
const SUPPORT_JOINT: usize = 1;

/// Joint `j`'s share of a 3-joint controller configuration: every per-joint array
/// (drives, force joints, references, thresholds, limits) cut to its `j`-th element, the
/// rest as it is. Goes through the configuration's serde form, so a field added later is
/// carried over too.
pub fn joint_config(
    c: &ControllerConfig<f64, NJ>,
    j: usize,
) -> Result<ControllerConfig<f64, 1>, SimError> {
    let bad = |e: String| SimError::bad("predict", "controller", e);
    if j >= NJ {
        return Err(bad(format!("joint {j} >= {NJ}")));
    }
    let mut v = toml::Value::try_from(c).map_err(|e| bad(e.to_string()))?;
    cut(&mut v, j);
    v.try_into()
        .map_err(|e: toml::de::Error| bad(e.to_string()))
}

/// Replaces every array of `NJ` elements inside `v` by the one-element array of its `j`-th.
fn cut(v: &mut toml::Value, j: usize) {
    match v {
        toml::Value::Array(a) if a.len() == NJ => {
            let mut x = a.swap_remove(j);
            cut(&mut x, j);
            *a = vec![x];
        }
        toml::Value::Array(a) => a.iter_mut().for_each(|x| cut(x, j)),
        toml::Value::Table(t) => t.iter_mut().for_each(|(_, x)| cut(x, j)),
        _ => {}
    }
}

/// The controller configuration of the touching joint and the touch of `cfg` on `model`
/// as the prediction sees it: the joint's drive with the link inertia about its axis at
/// the touch pose, its viscous and Coulomb friction (the arm's `tanh` law against the
/// controller model's), the surface's joint-space stiffness
/// (contact and mount in series) and contact damping (both through the lever squared),
/// the scenario's approach speed, its sensors (delay, encoder counts, current noise and
/// seed) and the drive's current loop, and the shoulder as the [`Support`] the surface is
/// held against (its own controller, drive and inertia about its axis at the touch pose,
/// its lever over the elbow's). Errors for a scenario without a surface.
pub fn touch_spec(
    model: &ArmModel,
    cfg: &ScenarioConfig,
) -> Result<(ControllerConfig<f64, 1>, TouchSpec), SimError> {
    let j = PAPER_JOINT;
    let full = cfg.controller_config(model)?;
    let mut c = joint_config(&full, j)?;
    let mut pose = PAPER_START_POSE;
    pose[j] = PAPER_TOUCH_ANGLE;
    c.drives[0].link_inertia = model.axis_inertia(j, &pose);
    let env = cfg.environment();
    let no_surface = || SimError::bad("predict", "env", "the scenario has no surface");
    let k_en = env.touch_stiffness(model)?.ok_or_else(no_surface)?;
    let p = env.surface.params().ok_or_else(no_surface)?;
    let l = env.lever(model, j, &pose)?;
    let mut spec = TouchSpec::new(k_en, p.contact_damping * l * l, cfg.approach_speed);
    spec.delay_samples = cfg.sensor.delay_samples;
    spec.coulomb = model.joints[j].friction;
    spec.coulomb_speed = model.coulomb_speed;
    spec.tanh_friction = true;
    spec.encoder_counts = cfg.sensor.encoder_counts;
    spec.current_noise_rms = cfg.sensor.current_noise_rms;
    spec.seed = cfg.seed;
    spec.current_bandwidth = model.joints[j].drive.current_bandwidth;
    let b = SUPPORT_JOINT;
    let mut support = joint_config(&full, b)?;
    support.drives[0].link_inertia = model.axis_inertia(b, &pose);
    spec.support = Some(Support {
        config: support,
        ratio: (env.lever(model, b, &pose)? / l).abs(),
        coulomb: model.joints[b].friction,
    });
    Ok((c, spec))
}
