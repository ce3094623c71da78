//! Criterion benchmarks of the simulator (ids `sim/...`):
//! - `sim/step`: one physics step of the arm against concrete (the sim built with
//!   `control_dt = physics_dt` = the default 5e-4 s, so one `Sim::step` is one physics step);
//! - `sim/scenario_10s`: the paper's 10 s experiment (proposed method, concrete) end to end:
//!   physics at the default step, sensors, the controller at 1 kHz, metrics.
//!
//! `cargo bench -p softtouch-bench --bench sim -- --warm-up-time 1 --measurement-time 5`
//! Real-time factor of the scenario = 10 s / (reported time).

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use softtouch_sim::{
    run, ArmModel, EnvName, EnvironmentConfig, Method, ScenarioConfig, Sim, SimOptions,
    DEFAULT_PHYSICS_DT,
};

fn sim(c: &mut Criterion) {
    let mut g = c.benchmark_group("sim");
    let model = ArmModel::bundled();
    let opts = SimOptions {
        control_dt: DEFAULT_PHYSICS_DT,
        physics_dt: DEFAULT_PHYSICS_DT,
        ..SimOptions::default()
    };
    let mut s = Sim::new(&model, EnvironmentConfig::concrete(), opts).expect("bundled arm");
    let hold = s.holding_current();
    g.bench_function("step", |b| b.iter(|| black_box(s.step(black_box(hold)))));

    g.sample_size(10).measurement_time(Duration::from_secs(5));
    let cfg = ScenarioConfig::paper(EnvName::Concrete, Method::Proposed);
    g.bench_function("scenario_10s", |b| {
        b.iter(|| black_box(run(&model, &cfg).expect("scenario").metrics))
    });
    g.finish();
}

criterion_group!(benches, sim);
criterion_main!(benches);
