//! Criterion benchmarks of the simulator (ids `sim/...`):
//! - `sim/step`: one physics step of the arm against concrete (the sim built with
//!   `control_dt = physics_dt` = the default 5e-4 s, so one `Sim::step` is one physics step);
//! - `sim/scenario_10s`: the paper's 10 s experiment (proposed method, concrete) end to end:
//!   physics at the default step, sensors, the controller at 1 kHz, metrics;
//! - `sim/step_reduced`, `sim/scenario_10s_reduced`: the same with the links in the
//!   reduced-coordinate integrator (`LinkIntegrator::Reduced`) instead of rapier.
//!
//! `cargo bench -p softtouch-bench --bench sim -- --warm-up-time 1 --measurement-time 5`
//! Real-time factor of the scenario = 10 s / (reported time).

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use softtouch_sim::{
    run, ArmModel, EnvName, EnvironmentConfig, LinkIntegrator, Method, ScenarioConfig, Sim,
    SimOptions, DEFAULT_PHYSICS_DT,
};

fn sim(c: &mut Criterion) {
    let mut g = c.benchmark_group("sim");
    let model = ArmModel::bundled();
    let opts = SimOptions {
        control_dt: DEFAULT_PHYSICS_DT,
        physics_dt: DEFAULT_PHYSICS_DT,
        ..SimOptions::default()
    };
    for (name, links) in [
        ("step", LinkIntegrator::Rapier),
        ("step_reduced", LinkIntegrator::Reduced),
    ] {
        let mut s = Sim::with_integrator(&model, EnvironmentConfig::concrete(), opts, links)
            .expect("bundled arm");
        let hold = s.holding_current();
        g.bench_function(name, |b| b.iter(|| black_box(s.step(black_box(hold)))));
    }

    g.sample_size(10).measurement_time(Duration::from_secs(5));
    for (name, links) in [
        ("scenario_10s", LinkIntegrator::Rapier),
        ("scenario_10s_reduced", LinkIntegrator::Reduced),
    ] {
        let cfg = ScenarioConfig {
            links,
            ..ScenarioConfig::paper(EnvName::Concrete, Method::Proposed)
        };
        g.bench_function(name, |b| {
            b.iter(|| black_box(run(&model, &cfg).expect("scenario").metrics))
        });
    }
    g.finish();
}

criterion_group!(benches, sim);
criterion_main!(benches);
