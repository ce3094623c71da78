//! The reduced-coordinate integrator (`LinkIntegrator::Reduced`) against rapier (the
//! reference) on the same scenarios: trajectories and touch metrics within stated
//! tolerances.

use softtouch_sim::{
    run, ArmModel, EnvName, EnvironmentConfig, LinkIntegrator, Method, ScenarioConfig, Sim,
    SimOptions, NJ,
};

/// Free space, 2 s: holding currents plus a 1 Hz, 0.15 A sine on every joint (the arm swings
/// through up to 0.46 rad; the two differ by 5e-5 rad). Link and motor angles within 2e-4 rad.
#[test]
fn free_swing_follows_rapier() {
    let model = ArmModel::bundled();
    let opts = SimOptions {
        sensor: softtouch_sim::SensorOptions {
            current_noise_rms: 0.0,
            ..Default::default()
        },
        ..SimOptions::default()
    };
    let mut sims = [LinkIntegrator::Rapier, LinkIntegrator::Reduced]
        .map(|l| Sim::with_integrator(&model, EnvironmentConfig::none(), opts, l).expect("sim"));
    assert_eq!(sims[1].integrator(), LinkIntegrator::Reduced);
    let hold = sims[0].holding_current();
    let hold_r = sims[1].holding_current();
    for i in 0..NJ {
        assert!((hold[i] - hold_r[i]).abs() < 1e-9, "{hold:?} vs {hold_r:?}");
    }
    let (mut worst_link, mut worst_motor, mut span) = (0.0f64, 0.0f64, 0.0f64);
    for k in 0..2000 {
        let t = k as f64 * 1e-3;
        let cmd = std::array::from_fn(|i| {
            hold[i] + 0.15 * (2.0 * std::f64::consts::PI * t + i as f64).sin()
        });
        for s in sims.iter_mut() {
            s.step(cmd);
        }
        let (a, b) = (sims[0].truth(), sims[1].truth());
        for i in 0..NJ {
            worst_link = worst_link.max((a.link_angle[i] - b.link_angle[i]).abs());
            worst_motor = worst_motor.max(
                (a.motor_angle[i] - b.motor_angle[i]).abs() / model.joints[i].drive.gear_ratio,
            );
            span = span.max((a.link_angle[i] - opts.initial_pose[i]).abs());
        }
    }
    assert!(span > 0.02, "the arm must move: {span}");
    assert!(
        worst_link < 2e-4 && worst_motor < 2e-4,
        "link {worst_link:.2e} rad, motor (link side) {worst_motor:.2e} rad over a swing of {span:.3} rad"
    );
}

/// The paper's 10 s touch on concrete and styrofoam with the proposed method: the same
/// first contact, switch and settling time (within 1 ms), peak ratio within 0.5 %, steady
/// error and ripple within 0.1 % of |F_ref|, the same separations, the elbow within 1e-5 rad
/// all along (measured: peak 4e-6 relative, steady error 2e-5 of |F_ref|, elbow 1.2e-6 rad).
#[test]
fn touch_metrics_follow_rapier() {
    let model = ArmModel::bundled();
    for env in [EnvName::Concrete, EnvName::Styrofoam] {
        let base = ScenarioConfig::paper(env, Method::Proposed);
        let reduced = ScenarioConfig {
            links: LinkIntegrator::Reduced,
            ..base.clone()
        };
        let a = run(&model, &base).expect("rapier run");
        let b = run(&model, &reduced).expect("reduced run");
        let (ma, mb) = (a.metrics, b.metrics);
        let close = |x: Option<f64>, y: Option<f64>, tol: f64, what: &str| match (x, y) {
            (Some(x), Some(y)) => assert!((x - y).abs() <= tol, "{env}: {what} {x} vs {y}"),
            _ => assert_eq!(x.is_some(), y.is_some(), "{env}: {what} {x:?} vs {y:?}"),
        };
        close(
            ma.first_contact_s,
            mb.first_contact_s,
            1e-3,
            "first contact s",
        );
        close(ma.switch_s, mb.switch_s, 1e-3, "switch s");
        close(ma.settle_s, mb.settle_s, 1e-3, "settle s");
        close(
            ma.peak_ratio,
            mb.peak_ratio,
            5e-3 * ma.peak_ratio.unwrap_or(1.0),
            "peak",
        );
        close(
            ma.steady_err_ratio,
            mb.steady_err_ratio,
            1e-3,
            "steady error",
        );
        close(ma.ripple_ratio, mb.ripple_ratio, 1e-3, "ripple");
        assert_eq!(ma.separations, mb.separations, "{env}: separations");
        let worst = a
            .records
            .iter()
            .zip(&b.records)
            .map(|(x, y)| (x.link_angle[2] - y.link_angle[2]).abs())
            .fold(0.0f64, f64::max);
        assert!(worst < 1e-5, "{env}: elbow differs by {worst:.2e} rad");
    }
}

/// `links` in a scenario file: `"rapier"` by default, `"reduced"` read, anything else refused
/// with a message naming the value.
#[test]
fn links_is_read_from_toml() {
    assert_eq!(ScenarioConfig::default().links, LinkIntegrator::Rapier);
    let c = ScenarioConfig::from_toml_str("links = \"reduced\"\n", "t.toml").expect("parses");
    assert_eq!(c.links, LinkIntegrator::Reduced);
    let e = ScenarioConfig::from_toml_str("links = \"mujoco\"\n", "t.toml")
        .expect_err("refused")
        .to_string();
    assert!(e.contains("mujoco") && e.contains("rapier"), "{e}");
}
