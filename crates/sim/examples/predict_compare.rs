//! The touch prediction (`softtouch_core::predict`) beside the simulated arm, trace by
//! trace, for one grid cell with `adaptive`:
//! `cargo run --release -p softtouch-sim --example predict_compare -- K_EN SPEED [STEP_MS] [AFTER_S]`
//! prints, every `STEP_MS` (default 5) ms from the first contact for `AFTER_S` s (default
//! 0.6), the true push, its estimate and the current command (push direction positive)
//! of both, then their settling times and peaks. `CTL`: a `[controller]` table (TOML) for
//! both; `SEED`: the sensor noise's seed; `IDEAL`: the prediction without the sensor
//! model and current loop; `COULOMB`: the prediction's Coulomb friction instead of the arm's, N·m;
//! `NOSUPPORT`: the prediction without the shoulder in series with the surface.

use softtouch_core::predict::simulate_touch;
use softtouch_sim::environment::{contact_physics_dt, PAPER_JOINT};
use softtouch_sim::scenario::CustomSurface;
use softtouch_sim::{ArmModel, EnvName, Method, ScenarioConfig, SurfaceParams};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |i: usize, d: f64| args.get(i).map_or(d, |s| s.parse().unwrap());
    let (k_en, speed, step_ms, after) = (arg(1, 1e4), arg(2, 0.25), arg(3, 5.0), arg(4, 0.6));
    let model = ArmModel::bundled();
    let surface: CustomSurface = SurfaceParams::for_joint_stiffness(k_en, &model)
        .unwrap()
        .into();
    let cfg = ScenarioConfig {
        env: EnvName::Custom,
        custom: surface,
        method: Method::Adaptive,
        duration: 10.0,
        approach_speed: -speed,
        physics_dt: contact_physics_dt(&model, k_en, 1e-3),
        controller: toml::from_str(&std::env::var("CTL").unwrap_or_default()).unwrap(),
        seed: std::env::var("SEED").map_or(0, |v| v.parse().unwrap()),
        ..Default::default()
    };
    let arm = softtouch_sim::run(&model, &cfg).unwrap();
    let (c, mut spec) = softtouch_sim::predict::touch_spec(&model, &cfg).unwrap();
    if std::env::var("IDEAL").is_ok() {
        spec.encoder_counts = 0;
        spec.current_noise_rms = 0.0;
        spec.current_bandwidth = 0.0;
    }
    if std::env::var("RATIONAL").is_ok() {
        spec.tanh_friction = false;
    }
    if std::env::var("NOSUPPORT").is_ok() {
        spec.support = None;
    }
    if let Ok(v) = std::env::var("COULOMB") {
        spec.coulomb = v.parse().unwrap();
    }
    let mut pred = Vec::new();
    let p = simulate_touch(&c, &spec, |s| pred.push(*s)).unwrap();
    let j = PAPER_JOINT;
    let s = cfg.force_ref.signum();
    let recs = &arm.records;
    let first = recs
        .iter()
        .position(|r| r.contact_torque[j] != 0.0)
        .unwrap();
    let pfirst = pred.iter().position(|x| x.since_contact.is_some()).unwrap();
    println!(
        "{:>6} | {:>8} {:>8} {:>7} {:>2} | {:>8} {:>8} {:>7} {:>2} {:>8}",
        "ms", "F_arm", "est_arm", "I_arm", "m", "F_pred", "est_pred", "I_pred", "m", "K_pred"
    );
    let n = (after / cfg.control_dt) as usize;
    let step = ((step_ms * 1e-3 / cfg.control_dt).round() as usize).max(1);
    let i0 = recs[first.saturating_sub(1)].current_command[j];
    for k in (0..n).step_by(step) {
        let (Some(r), Some(q)) = (recs.get(first + k), pred.get(pfirst + k)) else {
            break;
        };
        println!(
            "{:>6.0} | {:8.2} {:8.2} {:7.3} {:>2} | {:8.2} {:8.2} {:7.3} {:>2} {:8.0}",
            k as f64 * cfg.control_dt * 1e3,
            s * r.contact_torque[j],
            s * r.est_external_torque[j],
            s * (r.current_command[j] - i0),
            r.mode[j],
            q.push,
            q.estimate,
            q.current,
            q.mode.code(),
            q.stiffness
        );
    }
    println!(
        "arm: settle {:?} peak {:.2} | predicted: {p:?} (spec {spec:?})",
        arm.metrics.settle_s,
        arm.metrics.peak_ratio.unwrap_or(0.0) * cfg.force_ref.abs(),
    );
}
