//! Instruction counts of the simulator under callgrind (repeatable on a shared machine,
//! where times are not): the set-up is outside the counted region, each case is one
//! `#[inline(never)]` function to pass to `--toggle-collect`.
//!
//! - `count_steps`: 20,000 physics steps of the arm at rest against concrete (the sim of
//!   `sim/step`: `control_dt = physics_dt` = 5e-4 s), i.e. `sim/step` × 20,000;
//! - `count_scenario`: the paper's 10 s experiment (proposed method, concrete), as
//!   `sim/scenario_10s`, set-up included.
//!
//! A second argument `reduced` runs both with the links in the reduced-coordinate integrator
//! (`LinkIntegrator::Reduced`) instead of rapier.
//!
//! ```text
//! cargo bench -p softtouch-bench --bench sim_count --no-run
//! valgrind --tool=callgrind --collect-atstart=no --toggle-collect='*count_steps*' \
//!     target/release/deps/sim_count-* steps [reduced]
//! valgrind --tool=callgrind --collect-atstart=no --toggle-collect='*count_scenario*' \
//!     target/release/deps/sim_count-* scenario [reduced]
//! ```
//! Without valgrind it runs the same and prints the wall time of each case.

use std::hint::black_box;
use std::time::Instant;

use softtouch_sim::{
    run, ArmModel, EnvName, EnvironmentConfig, LinkIntegrator, Method, ScenarioConfig, Sim,
    SimOptions, DEFAULT_PHYSICS_DT,
};

/// Physics steps counted by `count_steps`.
const STEPS: usize = 20_000;

#[inline(never)]
fn count_steps(s: &mut Sim, hold: [f64; 3]) -> f64 {
    let mut acc = 0.0;
    for _ in 0..STEPS {
        acc += black_box(s.step(black_box(hold))).motor_angle[2];
    }
    acc
}

#[inline(never)]
fn count_scenario(model: &ArmModel, cfg: &ScenarioConfig) -> f64 {
    run(model, cfg)
        .expect("scenario")
        .metrics
        .peak_ratio
        .unwrap_or(0.0)
}

fn main() {
    let which: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    let links = if which.iter().any(|w| w == "reduced") {
        LinkIntegrator::Reduced
    } else {
        LinkIntegrator::Rapier
    };
    let cases = which.iter().filter(|w| *w != "reduced").count();
    let want = |c: &str| cases == 0 || which.iter().any(|w| w == c);
    let model = ArmModel::bundled();
    println!("links: {links:?}");
    if want("steps") {
        let opts = SimOptions {
            control_dt: DEFAULT_PHYSICS_DT,
            physics_dt: DEFAULT_PHYSICS_DT,
            ..SimOptions::default()
        };
        let mut s = Sim::with_integrator(&model, EnvironmentConfig::concrete(), opts, links)
            .expect("bundled arm");
        let hold = s.holding_current();
        let t = Instant::now();
        let r = count_steps(&mut s, hold);
        let e = t.elapsed();
        println!(
            "steps: {STEPS} physics steps in {e:?} ({:.3} us/step), checksum {r:.9e}",
            e.as_secs_f64() * 1e6 / STEPS as f64
        );
    }
    if want("scenario") {
        let cfg = ScenarioConfig {
            links,
            ..ScenarioConfig::paper(EnvName::Concrete, Method::Proposed)
        };
        let t = Instant::now();
        let r = count_scenario(&model, &cfg);
        println!("scenario: 10 s in {:?}, peak {r:.9e}", t.elapsed());
    }
}
