//! The paper's experiment on the simulated arm: the core's model agrees with the
//! physics, metrics converge with the physics step, and the findings of the paper that
//! this testbed reproduces (see the crate docs for the ones it does not).

use softtouch_core::ManipulatorModel;
use softtouch_sim::controller::link_chain;
use softtouch_sim::{
    run, ArmModel, EnvName, EnvironmentConfig, Method, Metrics, ScenarioConfig, Sim, SimError,
    SimOptions, NJ,
};

fn metrics(env: EnvName, method: Method, physics_dt: f64) -> Metrics {
    let cfg = ScenarioConfig {
        physics_dt,
        ..ScenarioConfig::paper(env, method)
    };
    run(&ArmModel::bundled(), &cfg).unwrap().metrics
}

/// The gravity torque `c(q)` the rapier multibody holds still with: the sim's holding
/// currents at `q` (probed on rapier worlds) times `R_g K_T`, N·m.
fn rapier_gravity(model: &ArmModel, q: &[f64; NJ]) -> [f64; NJ] {
    let opts = SimOptions {
        initial_pose: *q,
        ..SimOptions::default()
    };
    let sim = Sim::new(model, EnvironmentConfig::none(), opts).unwrap();
    let hold = sim.holding_current();
    std::array::from_fn(|i| {
        let d = &model.joints[i].drive;
        hold[i] * d.gear_ratio * d.torque_constant
    })
}

#[test]
fn core_gravity_torques_match_the_rapier_arm() {
    let model = ArmModel::bundled();
    let chain = link_chain(&model).unwrap();
    for q in [
        [0.0, 0.0, 0.0],
        [0.3, 0.4, -0.5],
        [-1.0, -0.3, 1.2],
        [0.0, 0.0, 0.3],
    ] {
        let rapier = rapier_gravity(&model, &q);
        let v = nalgebra::SVector::from(q);
        let core = chain.gravity_torque(&v);
        let z = nalgebra::SVector::zeros();
        let via_trait = ManipulatorModel::inverse_dynamics(&chain, &v, &z, &z);
        for i in 0..3 {
            let scale = rapier[i].abs().max(1.0);
            assert!(
                (core[i] - rapier[i]).abs() <= 0.01 * scale,
                "q {q:?} joint {i}: core {} rapier {}",
                core[i],
                rapier[i]
            );
            assert!((via_trait[i] - core[i]).abs() < 1e-9);
        }
    }
}

#[test]
fn metrics_converge_at_half_the_physics_step() {
    // Ratio metrics are fractions of |F_ref|: they must agree within 0.02 (2 % of |F_ref|);
    // times within 2 %.
    for env in EnvName::PAPER {
        let a = metrics(env, Method::Proposed, 5e-4);
        let b = metrics(env, Method::Proposed, 2.5e-4);
        println!("{env}: {a:?}\n{env}: {b:?}");
        let close = |x: Option<f64>, y: Option<f64>, tol: f64, name: &str| {
            let (x, y) = (x.unwrap(), y.unwrap());
            assert!((x - y).abs() <= tol, "{env} {name}: {x} vs {y}");
        };
        // The peak is the physics-rate maximum: on concrete it is 2.2 % above its value at
        // half the step (3.06 against 3.00 x|F_ref|; 2.97 at a quarter), so it gets 2.5 %
        // of itself rather than 0.02.
        let (pa, pb) = (a.peak_ratio.unwrap(), b.peak_ratio.unwrap());
        assert!(
            (pa - pb).abs() <= 0.025 * pa.max(pb),
            "{env} peak_ratio: {pa} vs {pb}"
        );
        close(
            a.steady_err_ratio,
            b.steady_err_ratio,
            0.02,
            "steady_err_ratio",
        );
        close(
            a.est_rms_steady_ratio,
            b.est_rms_steady_ratio,
            0.02,
            "est_rms_steady_ratio",
        );
        close(
            a.est_rms_contact_ratio,
            b.est_rms_contact_ratio,
            0.02,
            "est_rms_contact_ratio",
        );
        close(a.ripple_ratio, b.ripple_ratio, 0.02, "ripple_ratio");
        close(a.zero_force_s, b.zero_force_s, 0.02, "zero_force_s");
        let (sa, sb) = (a.settle_s.unwrap(), b.settle_s.unwrap());
        assert!(
            (sa - sb).abs() <= 0.02 * sa.max(sb),
            "{env} settle_s: {sa} vs {sb}"
        );
        assert_eq!(a.separations, b.separations);
        assert_eq!(a.separations_after_switch, b.separations_after_switch);
        // The floor is computed from the model, not the run: the same at any step.
        assert_eq!(a.floor_ratio, b.floor_ratio);
        assert!(
            a.floor_ratio.unwrap() <= b.peak_ratio.unwrap(),
            "{env}: floor above peak"
        );
    }
}

#[test]
fn proposed_touches_every_surface_without_separation_and_settles_sooner_than_the_baseline() {
    for env in EnvName::PAPER {
        let hybrid = metrics(env, Method::Hybrid, 5e-4);
        let proposed = metrics(env, Method::Proposed, 5e-4);
        println!("{env}: hybrid {hybrid:?}\n{env}: proposed {proposed:?}");
        assert_eq!(proposed.separations, Some(0), "{env}");
        let settle = proposed.settle_s.expect("proposed settles within the run");
        if let Some(h) = hybrid.settle_s {
            assert!(settle < h, "{env}: proposed {settle} s vs hybrid {h} s");
        }
        // The peak is set by the impact, before any switch (see floor_ratio): the proposal
        // does not make it worse.
        assert!(
            proposed.peak_ratio.unwrap() <= hybrid.peak_ratio.unwrap() * 1.02,
            "{env}"
        );
        assert!(proposed.steady_err_ratio.unwrap() < 0.05, "{env}");
    }
}

#[test]
fn position_control_cannot_regulate_force_on_concrete() {
    // D-PD pushing 0.02 rad past the touch: on concrete that asks for ~1,000 N·m; the
    // moving-torque limit (60 N·m) stops the joint and backs it off, so no force is held.
    let model = ArmModel::bundled();
    let position = run(
        &model,
        &ScenarioConfig::paper(EnvName::Concrete, Method::Position),
    )
    .unwrap();
    let proposed = metrics(EnvName::Concrete, Method::Proposed, 5e-4);
    println!("position {:?}\nproposed {proposed:?}", position.metrics);
    assert!(position.metrics.peak_ratio.unwrap() > proposed.peak_ratio.unwrap());
    assert!(position.metrics.steady_err_ratio.unwrap() > 0.9);
    assert_eq!(
        position.records.last().unwrap().mode[2],
        softtouch_core::supervisor::Mode::Hold.code(),
        "stopped by the safety limit"
    );
    assert!(proposed.steady_err_ratio.unwrap() < 0.05);
}

#[test]
fn runs_are_reproducible_by_seed() {
    let model = ArmModel::bundled();
    let cfg = ScenarioConfig {
        duration: 4.0,
        ..ScenarioConfig::paper(EnvName::Styrofoam, Method::Proposed)
    };
    let a = run(&model, &cfg).unwrap();
    let b = run(&model, &cfg).unwrap();
    let c = run(
        &model,
        &ScenarioConfig {
            seed: 7,
            ..cfg.clone()
        },
    )
    .unwrap();
    assert_eq!(a.records, b.records);
    assert_ne!(a.records, c.records);
    assert_eq!(a.records.len(), 4000);
}

#[test]
fn bad_scenario_configs_name_the_field() {
    let cases = [
        ("method = \"magic\"", "unknown variant `magic`"),
        ("env = \"lava\"", "unknown variant `lava`"),
        ("duration = -1.0", "duration"),
        ("force_ref = 20.0", "force_ref"),
        ("[controller.force]\nk_fs2 = 0.0", "controller.force.k_fs2"),
        (
            "[controller]\nspeed_bandwidth = 150.0",
            "controller.speed_bandwidth",
        ),
        (
            "[controller]\nobserver_bandwidth = 0.0",
            "controller.observer_bandwidth",
        ),
        (
            "[controller]\nforce_sied = \"link\"",
            "controller.force_sied: unknown field",
        ),
        (
            "[controller.limits]\ncontact_torq = 1.0",
            "controller.limits.contact_torq",
        ),
        (
            "[controller.limits]\ncontact_torque = -1.0",
            "controller.limits.contact_torque: out of range (got -1.0)",
        ),
        (
            "[controller.limits]\ntransient_torque = [1.0, 2.0]",
            "controller.limits.transient_torque",
        ),
        ("[controller]\nforce_law = \"pid\"", "controller.force_law"),
        (
            "[controller]\nforce_ref = [-1.0, -1.0, -1.0]",
            "controller.force_ref: set by the scenario",
        ),
        ("[controller]\ndt = 1e-3", "controller.dt"),
        ("no_such_field = 1", "unknown field `no_such_field`"),
        ("physics_dt = 3e-4", "physics_dt"),
        ("duration = ", "cannot parse scenario file test.toml"),
    ];
    let model = ArmModel::bundled();
    for (text, want) in cases {
        let err = match ScenarioConfig::from_toml_str(text, "test.toml") {
            Err(e) => e.to_string(),
            Ok(cfg) => match softtouch_sim::Scenario::new(&model, &cfg) {
                Err(e) => e.to_string(),
                Ok(_) => panic!("{text:?} was accepted"),
            },
        };
        assert!(err.contains(want), "{text:?}: {err}");
        assert!(!err.contains('\n'), "one line: {err}");
    }
}

#[test]
fn config_round_trips_through_toml() {
    let cfg = ScenarioConfig {
        seed: 3,
        controller: toml::from_str("brake = { gain = 2.0 }\nlimits = { contact_torque = 200.0 }")
            .unwrap(),
        ..ScenarioConfig::paper(EnvName::Cardboard, Method::Brake)
    };
    let text = cfg.to_toml();
    assert_eq!(ScenarioConfig::from_toml_str(&text, "x").unwrap(), cfg);
}

#[test]
fn the_default_method_is_adaptive_and_it_settles_on_styrofoam_within_half_a_second() {
    let model = softtouch_sim::ArmModel::bundled();
    let cfg = softtouch_sim::ScenarioConfig {
        env: softtouch_sim::EnvName::Styrofoam,
        duration: 5.0,
        ..Default::default()
    };
    assert_eq!(cfg.method, softtouch_sim::Method::Adaptive);
    let r = softtouch_sim::run(&model, &cfg).unwrap();
    let settle = r.metrics.settle_s.expect("settles");
    assert!(settle < 0.5, "{:?}", r.metrics);
}

/// `[controller]` with `speed_bandwidth = w` and `compensate_delay`.
fn loop_table(w: f64, compensate_delay: bool) -> toml::Table {
    let mut t = toml::Table::new();
    t.insert("speed_bandwidth".into(), w.into());
    t.insert("compensate_delay".into(), compensate_delay.into());
    t
}

/// Speed-loop bandwidths from 60 rad/s to the highest the configuration accepts keep the
/// estimate under the switching threshold in free space: no start-up transient or
/// instability turns into a switch; above the highest is refused. (Not covered: at 50
/// rad/s and below the bundled arm's loop is unstable, and the configuration does not
/// refuse it.)
#[test]
fn no_accepted_speed_bandwidth_switches_in_free_space() {
    use softtouch_core::supervisor::SPEED_BANDWIDTH_RANGE;
    let model = softtouch_sim::ArmModel::bundled();
    let (high, high_compensated) = SPEED_BANDWIDTH_RANGE;
    let lowest = 60.0;
    for (method, compensate_delay, highest) in [
        (softtouch_sim::Method::Proposed, false, high / 1e-3),
        (softtouch_sim::Method::Adaptive, false, high / 1e-3),
        (
            softtouch_sim::Method::Adaptive,
            true,
            high_compensated / 1e-3,
        ),
    ] {
        for w in [lowest, 100.0, highest] {
            let cfg = softtouch_sim::ScenarioConfig {
                env: softtouch_sim::EnvName::None,
                method,
                duration: 2.0,
                controller: loop_table(w, compensate_delay),
                ..Default::default()
            };
            let r = softtouch_sim::run(&model, &cfg).unwrap();
            let worst = r
                .records
                .iter()
                .map(|x| x.est_external_torque[2].abs())
                .fold(0.0, f64::max);
            assert!(
                r.records
                    .iter()
                    .all(|x| x.mode == [softtouch_core::supervisor::Mode::Position.code(); 3]),
                "{method} at {w:.1} rad/s left position mode in free space"
            );
            assert!(
                worst < 10.0,
                "{method} at {w:.1} rad/s: |estimate| up to {worst:.1} N·m"
            );
        }
        let w = highest * 1.05;
        let cfg = softtouch_sim::ScenarioConfig {
            env: softtouch_sim::EnvName::None,
            method,
            controller: loop_table(w, compensate_delay),
            ..Default::default()
        };
        let e = softtouch_sim::Scenario::new(&model, &cfg).err();
        assert!(e.is_some(), "{method} at {w:.1} rad/s accepted");
    }
}

#[test]
fn streamed_metrics_equal_the_batch_metrics_of_the_records() {
    use softtouch_sim::{Records, Scenario};
    let model = ArmModel::bundled();
    for (env, method) in [
        (EnvName::Concrete, Method::Proposed),
        (EnvName::Cardboard, Method::Adaptive),
        (EnvName::None, Method::Hybrid),
    ] {
        let mut cfg = ScenarioConfig::paper(env, method);
        cfg.duration = 5.0;
        let mut keep = Scenario::new(&model, &cfg).unwrap();
        keep.run_to_end();
        let batch = keep.batch_metrics().unwrap();
        let mut stream = Scenario::with_records(&model, &cfg, Records::Stream).unwrap();
        stream.run_to_end();
        assert!(stream.records().is_empty());
        assert_eq!(stream.last_record(), keep.records().last());
        let (a, b) = (keep.finish(), stream.finish());
        assert_eq!(a.metrics, batch, "{env} {method}");
        assert_eq!(b.metrics, batch, "{env} {method}");
        assert_eq!(a.impact, b.impact, "{env} {method}");
        check_impact_trace(&a);
    }
}

/// The impact trace holds every physics step from `IMPACT_LEAD` before first contact to
/// `IMPACT_WINDOW` after it; the records (1 kHz) are its samples at the control rate; on
/// concrete its peak is the run's physics-rate peak (the metric).
fn check_impact_trace(r: &softtouch_sim::ScenarioResult) {
    use softtouch_sim::scenario::{IMPACT_LEAD, IMPACT_WINDOW};
    let tr = &r.impact;
    let Some(t0) = r.metrics.first_contact_s else {
        assert!(tr.time.is_empty() && tr.first_contact_s.is_none());
        return;
    };
    assert_eq!(tr.first_contact_s, Some(t0));
    let dt = r.config.physics_dt;
    let n = (((IMPACT_LEAD + IMPACT_WINDOW) / dt).round() as usize) + 1;
    assert_eq!(tr.time.len(), n, "{}", r.config.env);
    assert!((tr.time[0] - (t0 - IMPACT_LEAD)).abs() < 1e-9);
    assert!(tr.time.windows(2).all(|w| (w[1] - w[0] - dt).abs() < 1e-9));
    // The record of the period ending at t carries the torque of its last physics step,
    // evaluated at t - physics_dt.
    let mut matched = 0;
    for rec in &r.records {
        if let Some(k) = tr
            .time
            .iter()
            .position(|&t| (t - (rec.t - dt)).abs() < 1e-9)
        {
            assert_eq!(tr.contact_torque[k], rec.contact_torque[r.touch_joint]);
            matched += 1;
        }
    }
    assert!(matched > 100, "{matched}");
    let est: Vec<f64> = r
        .records
        .iter()
        .filter(|x| x.t >= tr.control_time[0] - 1e-12 && x.t <= t0 + IMPACT_WINDOW + 1e-12)
        .map(|x| x.est_external_torque[r.touch_joint])
        .collect();
    assert_eq!(est, tr.estimate);
    if r.config.env == EnvName::Concrete {
        let (peak, tp) = tr.peak().unwrap();
        let metric = r.metrics.peak_ratio.unwrap() * r.config.force_ref.abs();
        assert_eq!(peak, metric);
        assert!(tp > t0 && tp < t0 + 0.02, "{tp}");
    }
}

#[test]
fn configs_that_would_run_for_hours_or_exhaust_memory_are_refused() {
    // Each used to be accepted: 1e-5/1e-5/3600 s aborted on a 126 GB allocation, 1e-12
    // ran for hours between two Ctrl-C checks.
    for (text, field, needle) in [
        (
            "control_dt = 1e-5\nphysics_dt = 1e-5\nduration = 3600.0\n",
            "control_dt",
            "must be in [1e-4, 0.1] s",
        ),
        ("physics_dt = 1e-12\n", "physics_dt", "at most 10000"),
        ("physics_dt = 9e-8\n", "physics_dt", "physics_dt >= 1e-7 s"),
    ] {
        let e = ScenarioConfig::from_toml_str(text, "big.toml").unwrap_err();
        let msg = e.to_string();
        assert!(
            matches!(&e, SimError::BadValue { field: f, .. } if f == field),
            "{text}: {msg}"
        );
        assert!(msg.contains(needle), "{msg}");
        println!("| `{}` | {msg} |", text.trim().replace('\n', "`, `"));
    }
    // The bounds themselves are accepted.
    ScenarioConfig::from_toml_str("control_dt = 1e-4\nphysics_dt = 1e-4\n", "ok").unwrap();
    ScenarioConfig::from_toml_str("physics_dt = 1e-7\n", "ok").unwrap();
}
