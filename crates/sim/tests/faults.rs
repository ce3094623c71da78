//! The fault catalogue (issue 7): each case is a scenario on the simulated arm with a
//! stated pass criterion. `cargo test --release -p softtouch-sim --test faults -- --nocapture`
//! prints one line per case (the README's table comes from that output).

use softtouch_core::supervisor::{Fault, Mode};
use softtouch_sim::scenario::{CustomSurface, FaultEvent, FaultKind};
use softtouch_sim::{run, ArmModel, EnvName, Method, ScenarioConfig, ScenarioResult};

const ELBOW: usize = 2;

fn fault(kind: FaultKind, at: f64, duration: f64, value: f64) -> FaultEvent {
    FaultEvent {
        kind,
        at,
        duration,
        joint: ELBOW,
        value,
    }
}

fn run_with(cfg: ScenarioConfig) -> ScenarioResult {
    run(&ArmModel::bundled(), &cfg).unwrap()
}

fn proposed(env: EnvName) -> ScenarioConfig {
    ScenarioConfig::paper(env, Method::Proposed)
}

/// Every command finite and within the drive's limit, whatever happened.
fn assert_commands_safe(r: &ScenarioResult) {
    let limits: Vec<f64> = ArmModel::bundled()
        .joint_drives()
        .iter()
        .map(|d| d.current_limit)
        .collect();
    for rec in &r.records {
        for (j, (c, limit)) in rec.current_command.iter().zip(&limits).enumerate() {
            assert!(
                c.is_finite() && c.abs() <= limit + 1e-12,
                "t {} joint {j}: {c}",
                rec.t
            );
        }
    }
}

fn last_mode(r: &ScenarioResult) -> Mode {
    Mode::from_code(r.records.last().unwrap().mode[ELBOW]).expect("a mode code")
}

/// The name of the last record's fault on `joint` (`None`: no fault there).
fn last_fault(r: &ScenarioResult, joint: usize) -> Option<&'static str> {
    Fault::name_of_code(r.records.last().unwrap().fault[joint])
}

fn report(case: &str, criterion: &str, r: &ScenarioResult) {
    let m = &r.metrics;
    let f = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.3}"));
    println!(
        "| {case} | {criterion} | peak {} · separations {} · settle {} s · steady {} · est_rms {} · final mode {} |",
        f(m.peak_ratio),
        m.separations.map_or("-".into(), |v| v.to_string()),
        f(m.settle_s),
        f(m.steady_err_ratio),
        f(m.est_rms_steady_ratio),
        last_mode(r).code()
    );
}

fn stable_touch(r: &ScenarioResult) -> bool {
    let m = &r.metrics;
    m.separations == Some(0) && m.steady_err_ratio.is_some_and(|e| e < 0.1)
}

#[test]
fn non_finite_samples_fault_to_zero_current() {
    for kind in [FaultKind::Nan, FaultKind::Inf] {
        let mut cfg = proposed(EnvName::Concrete);
        cfg.faults = vec![fault(kind, 6.0, 0.0, 0.0)];
        let r = run_with(cfg);
        report(
            &format!("{kind:?} motor angle at 6 s"),
            "fault mode, zero current, never non-finite",
            &r,
        );
        assert_commands_safe(&r);
        assert_eq!(last_mode(&r), Mode::Fault);
        assert_eq!(last_fault(&r, ELBOW), Some("non_finite_input"));
        assert!((0..3)
            .filter(|&j| j != ELBOW)
            .all(|j| last_fault(&r, j).is_none()));
        assert!(r
            .records
            .iter()
            .filter(|x| x.t > 6.01)
            .all(|x| x.current_command == [0.0; 3]));
    }
}

#[test]
fn encoder_glitches() {
    // A jump of many counts is implausible (faster than 1000 rad/s): fault.
    let mut cfg = proposed(EnvName::Concrete);
    cfg.faults = vec![fault(FaultKind::EncoderJump, 6.0, 0.0, 50_000.0)];
    let r = run_with(cfg);
    report(
        "encoder jump 50,000 counts at 6 s",
        "fault mode, zero current",
        &r,
    );
    assert_commands_safe(&r);
    assert_eq!(last_mode(&r), Mode::Fault);
    assert!(last_fault(&r, ELBOW).is_some());
    // A small jump (20 counts = 1e-3 rad motor) is plausible: the touch must stay stable.
    let mut cfg = proposed(EnvName::Styrofoam);
    cfg.faults = vec![fault(FaultKind::EncoderJump, 6.0, 0.0, 20.0)];
    let r = run_with(cfg);
    report(
        "encoder jump 20 counts at 6 s",
        "touch stays stable (no separation, steady error < 10 %)",
        &r,
    );
    assert_commands_safe(&r);
    assert!(stable_touch(&r));
}

#[test]
fn frozen_encoder_for_50_ms() {
    let mut cfg = proposed(EnvName::Styrofoam);
    cfg.faults = vec![fault(FaultKind::FrozenEncoder, 6.0, 0.05, 0.0)];
    let r = run_with(cfg);
    report(
        "encoder frozen 50 ms at 6 s",
        "touch stays stable, contact torque below 3 |F_ref|",
        &r,
    );
    assert_commands_safe(&r);
    assert!(stable_touch(&r));
    assert!(r
        .records
        .iter()
        .all(|x| x.contact_torque[ELBOW].abs() < 60.0));
}

#[test]
fn current_sensor_offset() {
    let mut cfg = proposed(EnvName::Styrofoam);
    cfg.faults = vec![fault(FaultKind::CurrentOffset, 0.0, 100.0, 0.05)];
    let r = run_with(cfg);
    // 0.05 A is 2.25 N·m at the elbow's link side (K_T R_g = 45 N·m/A): the force error
    // is bounded by that, about 11 % of |F_ref|.
    report(
        "current sensor offset +0.05 A",
        "stable touch, steady error < 20 %",
        &r,
    );
    assert_commands_safe(&r);
    assert_eq!(r.metrics.separations, Some(0));
    assert!(r.metrics.steady_err_ratio.unwrap() < 0.2);
}

#[test]
fn missed_control_periods() {
    // One missed period while moving and one in contact: the touch goes on.
    let mut cfg = proposed(EnvName::Concrete);
    cfg.faults = vec![
        fault(FaultKind::MissedPeriod, 2.0, 0.0, 0.0),
        fault(FaultKind::MissedPeriod, 6.0, 0.0, 0.0),
    ];
    let r = run_with(cfg);
    report(
        "1 missed period while moving, 1 in contact",
        "stable touch",
        &r,
    );
    assert_commands_safe(&r);
    assert!(stable_touch(&r));
    // Three in a row while moving: the observer sees 4 ms of motion as 1 ms, the estimate
    // jumps past the moving-torque limit, and the joint stops: a false stop, but safe.
    let mut cfg = proposed(EnvName::Concrete);
    cfg.faults = vec![fault(FaultKind::MissedPeriod, 2.0, 0.003, 0.0)];
    let r = run_with(cfg);
    report(
        "3 missed periods in a row while moving",
        "commands safe; continues or stops (hold)",
        &r,
    );
    assert_commands_safe(&r);
    assert!(last_mode(&r) == Mode::Hold || stable_touch(&r));
}

/// The error of the controller's gravity model at the touch pose, N·m (elbow): what a
/// sensorless estimate cannot tell from a contact force.
fn gravity_model_error(mass: f64, payload: f64) -> f64 {
    use softtouch_sim::controller::{link_chain, with_payload};
    let model = ArmModel::bundled();
    let q = nalgebra::SVector::from([0.0, 0.0, softtouch_sim::environment::PAPER_TOUCH_ANGLE]);
    let truth = link_chain(&with_payload(&model, payload))
        .unwrap()
        .gravity_torque(&q)[ELBOW];
    let believed = link_chain(&model)
        .unwrap()
        .perturbed(mass, 1.0)
        .unwrap()
        .gravity_torque(&q)[ELBOW];
    (truth - believed).abs()
}

#[test]
fn model_errors_keep_the_estimate_bounded_and_the_touch_stable() {
    for (mass, friction, payload) in [
        (1.3, 1.0, 0.0),
        (0.7, 1.0, 0.0),
        (1.0, 1.3, 0.0),
        (1.0, 0.7, 0.0),
        (1.0, 1.0, 2.0),
    ] {
        let mut cfg = proposed(EnvName::Styrofoam);
        cfg.model_error.mass_scale = mass;
        cfg.model_error.friction_scale = friction;
        cfg.model_error.payload_mass = payload;
        let r = run_with(cfg);
        let bound = (gravity_model_error(mass, payload) + 2.0) / 20.0;
        report(
            &format!("model: mass x{mass}, friction x{friction}, unknown payload {payload} kg"),
            &format!("no separation; estimate RMS error < (gravity model error + 2 N·m)/|F_ref| = {bound:.3}"),
            &r,
        );
        assert_commands_safe(&r);
        assert_eq!(r.metrics.separations, Some(0));
        assert!(
            r.metrics.est_rms_steady_ratio.unwrap() < bound,
            "{:?} vs {bound}",
            r.metrics.est_rms_steady_ratio
        );
    }
}

#[test]
fn surfaces_far_stiffer_and_softer_than_the_presets() {
    // Joint-space stiffness K_en = K_series * L^2 with L = 0.52 m at the elbow.
    for k_en in [1e2, 1e3, 1e4, 1e5, 1e6] {
        let k_series = k_en / (0.52f64 * 0.52);
        let mut cfg = proposed(EnvName::Custom);
        // Contact and mount springs in series giving k_series (4/3 k and 4 k), a 20 kg plate.
        cfg.custom = CustomSurface {
            contact_stiffness: 4.0 / 3.0 * k_series,
            contact_damping: 2e-3 * k_series,
            plate_mass: 20.0,
            mount_stiffness: 4.0 * k_series,
            mount_damping: 0.05 * (4.0 * k_series * 20.0f64).sqrt(),
            ..CustomSurface::default()
        };
        cfg.physics_dt = if k_en >= 1e5 { 1e-4 } else { 5e-4 };
        // eq. 6: the softest surface settles in about 20 s (ω_n = 0.28 rad/s).
        cfg.duration = if k_en <= 1e2 { 30.0 } else { 12.0 };
        let r = run_with(cfg);
        report(
            &format!("surface K_en = {k_en:.0e} N·m/rad"),
            "commands safe; no chatter (<= 1 separation); holds or settles",
            &r,
        );
        assert_commands_safe(&r);
        assert!(r.metrics.separations.unwrap() <= 1, "K_en {k_en}");
        let mode = last_mode(&r);
        assert!(
            mode == Mode::Hold || r.metrics.steady_err_ratio.unwrap() < 0.1,
            "K_en {k_en}: mode {mode}"
        );
    }
}

#[test]
fn surface_removed_during_force_control_holds_within_bounded_travel() {
    let mut cfg = proposed(EnvName::Styrofoam);
    cfg.duration = 12.0;
    cfg.faults = vec![fault(FaultKind::RemoveSurface, 6.0, 0.0, 0.0)];
    let r = run_with(cfg);
    report(
        "surface removed at 6 s (force control)",
        "hold, travel after removal < 0.2 rad, at rest",
        &r,
    );
    assert_commands_safe(&r);
    let at_removal = r.records.iter().find(|x| x.t >= 6.0).unwrap().link_angle[ELBOW];
    let travel = r
        .records
        .iter()
        .filter(|x| x.t >= 6.0)
        .map(|x| (x.link_angle[ELBOW] - at_removal).abs())
        .fold(0.0, f64::max);
    assert!(travel < 0.2, "travel {travel}");
    assert_eq!(last_mode(&r), Mode::Hold);
    assert!(r.records.last().unwrap().link_speed[ELBOW].abs() < 0.01);
}

#[test]
fn approaches_faster_than_planned() {
    for factor in [2.0, 4.0] {
        let mut cfg = proposed(EnvName::Concrete);
        cfg.approach_speed *= factor;
        let r = run_with(cfg);
        report(
            &format!("approach {factor}x faster on concrete"),
            "commands safe; settles, or stops and backs off (hold)",
            &r,
        );
        assert_commands_safe(&r);
        let mode = last_mode(&r);
        assert!(
            mode == Mode::Hold || stable_touch(&r),
            "{factor}x: mode {mode} {:?}",
            r.metrics
        );
    }
}

#[test]
fn current_saturates_during_a_hard_impact_without_windup() {
    let mut cfg = proposed(EnvName::Concrete);
    cfg.approach_speed *= 4.0;
    let r = run_with(cfg);
    let limit = ArmModel::bundled().joint_drives()[ELBOW].current_limit;
    let saturated = r
        .records
        .iter()
        .filter(|x| x.current_command[ELBOW].abs() >= limit - 1e-9)
        .count();
    report(
        "current saturation during a 4x impact",
        "saturates, then settles without windup",
        &r,
    );
    println!("saturated samples: {saturated}");
    assert!(saturated > 0, "the case must actually saturate");
    assert!(stable_touch(&r) || last_mode(&r) == Mode::Hold);
}

/// The surface taken away in force control is detected (hold, reason contact lost)
/// within 0.6 s and under 0.05 rad of travel on every preset, with the paper's method and
/// the adaptive one (the push estimate low-passed, a count-down timer: noise crossing the
/// level no longer restarts it; the adaptive law stops pushing once the push is gone).
#[test]
fn removed_surface_is_detected_within_0_6_s_and_0_05_rad_on_every_preset() {
    use softtouch_core::supervisor::HoldReason;
    for env in [EnvName::Concrete, EnvName::Styrofoam, EnvName::Cardboard] {
        for method in [Method::Proposed, Method::Adaptive] {
            let mut cfg = ScenarioConfig {
                method,
                ..proposed(env)
            };
            cfg.duration = 7.0;
            cfg.faults = vec![fault(FaultKind::RemoveSurface, 5.0, 0.0, 0.0)];
            let r = run_with(cfg);
            assert_commands_safe(&r);
            let k0 = r.records.iter().position(|x| x.t >= 5.0).unwrap();
            let a0 = r.records[k0].link_angle[ELBOW];
            let k = k0
                + r.records[k0..]
                    .iter()
                    .position(|x| x.mode[ELBOW] == Mode::Hold.code())
                    .unwrap_or_else(|| panic!("{env}/{method}: no hold"));
            let (t, travel) = (
                r.records[k].t - 5.0,
                (r.records[k].link_angle[ELBOW] - a0).abs(),
            );
            println!("{env}/{method}: detected after {t:.3} s, {travel:.4} rad");
            assert_eq!(r.records[k].hold[ELBOW], HoldReason::ContactLost.code());
            assert!(
                t <= 0.6 && travel < 0.05,
                "{env}/{method}: {t:.3} s, {travel:.4} rad"
            );
        }
    }
}

/// A touch that keeps separating (the I-PD with link-side gains on concrete chatters
/// tens of times a second) holds with its own reason, chatter, within a second.
#[test]
fn a_chattering_touch_holds_with_reason_chatter() {
    use softtouch_core::supervisor::HoldReason;
    let mut cfg = proposed(EnvName::Concrete);
    cfg.controller = toml::from_str("force_side = \"link\"").unwrap();
    cfg.duration = 6.0;
    let r = run_with(cfg);
    assert_commands_safe(&r);
    let switch = r
        .records
        .iter()
        .position(|x| x.mode[ELBOW] == Mode::Force.code())
        .unwrap();
    let k = r
        .records
        .iter()
        .position(|x| x.hold[ELBOW] == HoldReason::Chatter.code())
        .expect("holds for chatter");
    let after = r.records[k].t - r.records[switch].t;
    println!("chatter hold {after:.3} s after the switch");
    assert!(after < 1.0, "{after}");
    assert_eq!(
        r.records.last().unwrap().hold[ELBOW],
        HoldReason::Chatter.code()
    );
}

/// The transient-contact limit: with 150 N·m allowed on a 1e6 N·m/rad surface the
/// scenario refuses a 1 rad/s approach (naming the speed it allows), and at that speed
/// the true impact, at the physics rate, stays under 150 N·m, with both methods.
#[test]
fn the_transient_contact_limit_keeps_the_true_impact_under_it() {
    let model = ArmModel::bundled();
    let p = softtouch_sim::SurfaceParams::for_joint_stiffness(1e6, &model).unwrap();
    let base = ScenarioConfig {
        env: EnvName::Custom,
        custom: p.into(),
        controller: toml::from_str(
            "limits = { transient_torque = [150.0, 150.0, 150.0], worst_case_stiffness = [1e6, 1e6, 1e6] }",
        )
        .unwrap(),
        physics_dt: softtouch_sim::environment::contact_physics_dt(&model, 1e6, 1e-3),
        approach_speed: -1.0,
        ..Default::default()
    };
    let Err(e) = softtouch_sim::Scenario::new(&model, &base) else {
        panic!("a 1 rad/s approach was accepted");
    };
    let text = e.to_string();
    assert!(
        text.contains("approach_speed") && text.contains("at most"),
        "{text}"
    );
    let cap: f64 = text
        .rsplit("at most ")
        .next()
        .and_then(|s| s.split_whitespace().next())
        .and_then(|s| s.parse().ok())
        .expect("the message names the speed");
    for method in [Method::Proposed, Method::Adaptive] {
        let cfg = ScenarioConfig {
            method,
            approach_speed: -0.999 * cap,
            duration: 8.0,
            ..base.clone()
        };
        let r = run(&model, &cfg).unwrap();
        let peak = r.metrics.peak_ratio.unwrap() * cfg.force_ref.abs();
        println!("{method} at {:.4} rad/s: true peak {peak:.1} N·m", cap);
        assert!(peak <= 150.0, "{method}: true peak {peak:.1} N·m");
        let free = ScenarioConfig {
            controller: toml::Table::new(),
            approach_speed: -1.0,
            ..cfg
        };
        let r = run(&model, &free).unwrap();
        let peak_free = r.metrics.peak_ratio.unwrap() * free.force_ref.abs();
        assert!(peak_free > 150.0, "without the limit: {peak_free:.1} N·m");
    }
}

#[test]
fn a_fault_drops_the_holding_brake_and_the_arm_does_not_fall() {
    // A NaN elbow angle at 2 s (1.4 s before the planned touch): the controller faults,
    // the current goes to zero on every joint, and the brakes clamp the rotors 20 ms later.
    let fault_at = 2.0;
    let case = |brake: bool| {
        let mut cfg = proposed(EnvName::Concrete);
        cfg.faults = vec![fault(FaultKind::Nan, fault_at, 0.0, 0.0)];
        cfg.holding_brake = brake;
        run_with(cfg)
    };
    let elbow_move = |r: &ScenarioResult| {
        let at = r
            .records
            .iter()
            .find(|x| x.t >= fault_at)
            .unwrap()
            .link_angle[ELBOW];
        r.records
            .iter()
            .filter(|x| x.t >= fault_at)
            .map(|x| (x.link_angle[ELBOW] - at).abs())
            .fold(0.0, f64::max)
    };
    // Without brakes the arm falls onto the plate (the case the brake is for).
    let falls = case(false);
    let peak_nm = |r: &ScenarioResult| r.metrics.peak_ratio.map_or(0.0, |p| p * 20.0);
    println!(
        "| fault at 2 s, no holding brake | (reference: the arm falls) | elbow moves {:.3} rad · true peak {:.0} N·m (physics rate) · final mode {} |",
        elbow_move(&falls),
        peak_nm(&falls),
        last_mode(&falls).code()
    );
    assert!(
        falls.metrics.first_contact_s.is_some(),
        "falls onto the plate"
    );
    assert!(elbow_move(&falls) > 0.3);

    let r = case(true);
    let moved = elbow_move(&r);
    println!(
        "| fault at 2 s, holding brake (20 ms) | fault mode; no contact (true torque 0 at the physics rate); elbow moves < 0.05 rad | elbow moves {moved:.4} rad · true peak {:.0} N·m (physics rate) · final mode {} |",
        peak_nm(&r),
        last_mode(&r).code()
    );
    assert_commands_safe(&r);
    assert_eq!(last_mode(&r), Mode::Fault);
    // No contact at any physics step, hence the true contact torque is 0 throughout.
    assert_eq!(r.metrics.first_contact_s, None, "{:?}", r.metrics);
    assert!(r.records.iter().all(|x| x.contact_torque == [0.0; 3]));
    assert!(moved < 0.05, "elbow moved {moved} rad");
    // At rest at the end, held by the brake (the other joints too).
    let last = r.records.last().unwrap();
    assert!(last.link_speed.iter().all(|w| w.abs() < 1e-3), "{last:?}");
}
