//! The 3-DOF f64 control step (`core/step_3dof_f64`) by phase: instruction counts under
//! callgrind (repeatable on a shared machine) and times, position-mode steps (the
//! approach) apart from force-mode steps (after the switch), on the recorded touch the
//! criterion benchmark replays. Cases (first argument):
//!
//! - `position` / `force`: the recorded touch's position-mode samples (from a clone of the
//!   reset controller) / its force-mode samples (from a clone of the controller before
//!   the switch sample), through `step` (`replay`);
//! - `position_into` / `force_into`: the same through `step_into` with one output reused
//!   (`replay_into`, as `core/step_3dof_f64`);
//! - `momentum_into`: the whole touch's samples through `step_into` of a controller with
//!   the momentum observer (`Estimator::Momentum`), open loop from reset.
//!
//! ```text
//! cargo bench -p softtouch-bench --bench step_count --no-run
//! valgrind --tool=callgrind --collect-atstart=no --toggle-collect='*replay*' \
//!     target/release/deps/step_count-* force
//! valgrind --tool=callgrind --collect-atstart=no --toggle-collect='*replay_into*' \
//!     target/release/deps/step_count-* force_into
//! ```
//! Always: counts the subnormal values in the controller's state and output over the
//! touch (in their `Debug` text). Without an argument it runs every case, then times each
//! phase (median of 201 passes, wall clock and thread CPU time, ns per step) and passes
//! of 250 to 40,000 steps (the touch restarted every 8,000), to show what a long sample's
//! wall clock adds on a shared machine.

use std::hint::black_box;
use std::time::Instant;

use softtouch_bench::{record, thread_cpu_time, three_dof, Sample};
use softtouch_core::dynamics::LinkChain;
use softtouch_core::supervisor::{Controller, Estimator, Mode, StepOutput};

type Ctl = Controller<f64, 3, LinkChain<f64, 3>>;

/// Steps `seq` through `c`; returns a checksum of the currents.
#[inline(never)]
fn replay(c: &mut Ctl, seq: &[Sample<f64, 3>]) -> f64 {
    let mut acc = 0.0;
    for (m, r) in seq {
        acc += black_box(c.step(black_box(m), black_box(r))).current[0];
    }
    acc
}

/// Steps `seq` through `c` with `step_into` and one reused output (as `core/step_3dof_f64`).
#[inline(never)]
fn replay_into(c: &mut Ctl, seq: &[Sample<f64, 3>], out: &mut StepOutput<f64, 3>) -> f64 {
    let mut acc = 0.0;
    for (m, r) in seq {
        c.step_into(black_box(m), black_box(r), black_box(&mut *out));
        acc += out.current[0];
    }
    acc
}

/// Median ns per step of `passes` replays of `seq` from clones of `c0`: wall clock and
/// thread CPU time.
fn time_phase(c0: &Ctl, seq: &[Sample<f64, 3>], passes: usize) -> (f64, f64) {
    let (mut w, mut u): (Vec<f64>, Vec<f64>) = (0..passes)
        .map(|_| {
            let mut c = c0.clone();
            let s = Instant::now();
            let s_cpu = thread_cpu_time();
            black_box(replay(&mut c, seq));
            let cpu = thread_cpu_time() - s_cpu;
            let wall = s.elapsed();
            let per = |d: std::time::Duration| d.as_secs_f64() * 1e9 / seq.len() as f64;
            (per(wall), per(cpu))
        })
        .unzip();
    w.sort_by(f64::total_cmp);
    u.sort_by(f64::total_cmp);
    (w[w.len() / 2], u[u.len() / 2])
}

/// Subnormal numbers in a value's `Debug` text (f64 prints them with exponents -308
/// to -324).
fn subnormals(text: &str) -> usize {
    text.match_indices("e-3")
        .filter(|(i, _)| {
            let exp: String = text[i + 3..]
                .chars()
                .take_while(char::is_ascii_digit)
                .collect();
            exp.len() == 2 && exp.parse::<u32>().is_ok_and(|e| (8..=24).contains(&e))
        })
        .count()
}

fn main() {
    let which: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    let want = |c: &str| which.is_empty() || which.iter().any(|w| w == c);
    let s = three_dof::<f64>();
    let (seq, _) = record(&s, softtouch_bench::TOUCH_STEPS);
    // The switch: the first sample whose output is in force mode.
    let mut c = s.ctl.clone();
    let mut switch = seq.len();
    let mut at_switch = c.clone();
    let mut sub = (0, 0);
    for (k, (m, r)) in seq.iter().enumerate() {
        let before = c.clone();
        let o: StepOutput<f64, 3> = c.step(m, r);
        sub.0 += subnormals(&format!("{c:?}"));
        sub.1 += subnormals(&format!("{o:?}"));
        if switch == seq.len() && o.joints[0].mode == Mode::Force {
            switch = k;
            at_switch = before;
        }
    }
    let (pos, force) = seq.split_at(switch);
    println!(
        "samples: {} position-mode, {} from the switch; subnormal values seen: {} in the \
         state, {} in the output",
        pos.len(),
        force.len(),
        sub.0,
        sub.1
    );
    if want("position") {
        let mut c = s.ctl.clone();
        println!("position: checksum {:.9e}", replay(&mut c, pos));
    }
    if want("force") {
        let mut c = at_switch.clone();
        println!("force: checksum {:.9e}", replay(&mut c, force));
    }
    if want("force_into") {
        let mut c = at_switch.clone();
        let mut out = s.ctl.clone().step(&seq[0].0, &seq[0].1);
        println!(
            "force_into: checksum {:.9e}",
            replay_into(&mut c, force, &mut out)
        );
    }
    if want("position_into") {
        let mut c = s.ctl.clone();
        let mut out = s.ctl.clone().step(&seq[0].0, &seq[0].1);
        println!(
            "position_into: checksum {:.9e}",
            replay_into(&mut c, pos, &mut out)
        );
    }
    if want("momentum_into") {
        // The same touch's samples through a controller with the generalized-momentum
        // observer (`Estimator::Momentum`: eq. 5's RNEA pass and the observer's second
        // pass, `inverse_dynamics_pair`), from reset; replayed open loop.
        let mut cfg = *s.ctl.config();
        cfg.estimator = Estimator::Momentum;
        let mut c = Controller::new(cfg, *s.ctl.model()).expect("controller");
        c.reset(&seq[0].0.motor_angle);
        let mut out = c.clone().step(&seq[0].0, &seq[0].1);
        println!(
            "momentum_into: checksum {:.9e}",
            replay_into(&mut c, &seq, &mut out)
        );
    }
    if which.is_empty() {
        let (pw, pc) = time_phase(&s.ctl, pos, 201);
        let (fw, fc) = time_phase(&at_switch, force, 201);
        println!(
            "median ns per step, wall / thread CPU: position {pw:.1} / {pc:.1}, \
             force {fw:.1} / {fc:.1}"
        );
        for n in [250, 1000, 3000, 8000, 40000] {
            let reps: Vec<Sample<f64, 3>> = seq.iter().cycle().take(n).copied().collect();
            let mut c = s.ctl.clone();
            let mut w = Vec::new();
            let mut u = Vec::new();
            for _ in 0..101 {
                // one pass of n steps (the touch restarted from its start every 8000)
                let t0 = Instant::now();
                let c0 = thread_cpu_time();
                for ch in reps.chunks(seq.len()) {
                    c = s.ctl.clone();
                    black_box(replay(&mut c, ch));
                }
                u.push((thread_cpu_time() - c0).as_secs_f64() * 1e9 / n as f64);
                w.push(t0.elapsed().as_secs_f64() * 1e9 / n as f64);
            }
            black_box(&c);
            w.sort_by(f64::total_cmp);
            u.sort_by(f64::total_cmp);
            println!(
                "passes of {n} steps: wall median {:.1} (p10 {:.1}, p90 {:.1}), thread CPU \
                 median {:.1} (p10 {:.1}, p90 {:.1}) ns per step",
                w[50], w[10], w[90], u[50], u[10], u[90]
            );
        }
    }
}
