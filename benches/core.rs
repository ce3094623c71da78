//! Criterion benchmarks of the core (ids `core/...`). Each step benchmark replays a
//! recorded closed-loop touch (approach, switch, force control) through a fresh clone
//! of the controller with `iter_custom`, so only the control steps are timed: the plant
//! ran when the sequence was recorded. The steps call `Controller::step_into` with one
//! output reused (the call for a control loop; `step` adds a copy of the output).
//!
//! The step benchmarks time the thread's CPU time, not the wall clock: criterion's
//! samples run up to ~100 x its smallest (tens of ms), and on a shared machine a
//! sample that long spans other processes' time slices, which a wall clock charges to
//! the step (measured with `benches/step_count.rs`: passes of 8,000 steps, wall median
//! 2.3x the CPU time under load 9 on 2 cores; passes of 3,000 or fewer, the same).
//!
//! `cargo bench -p softtouch-bench --bench core -- --warm-up-time 1 --measurement-time 2`
//!
//! Later groups (`sim/step`, `sim/scenario_10s`) go in their own `fn sim(c)` added to
//! `criterion_group!` below.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion, SamplingMode};
use nalgebra::SVector;
use softtouch_bench::{arm3, one_joint, record, thread_cpu_time, three_dof, Sample, TOUCH_STEPS};
use softtouch_core::dynamics::ManipulatorModel;
use softtouch_core::observer::{JointObserver, ObserverConfig};
use softtouch_core::supervisor::Controller;
use softtouch_core::{JointDrive, Real};

/// Times (thread CPU time) `iters` control steps replaying `seq` (restarting from `ctl`
/// at its end).
fn replay<T: Real, const N: usize, M: ManipulatorModel<T, N> + Clone>(
    ctl: &Controller<T, N, M>,
    seq: &[Sample<T, N>],
    iters: u64,
) -> Duration {
    let mut total = Duration::ZERO;
    let mut left = iters as usize;
    let mut out = ctl.clone().step(&seq[0].0, &seq[0].1);
    while left > 0 {
        let n = left.min(seq.len());
        let mut c = ctl.clone();
        let start = thread_cpu_time();
        for (m, r) in &seq[..n] {
            c.step_into(black_box(m), black_box(r), black_box(&mut out));
        }
        total += thread_cpu_time() - start;
        left -= n;
    }
    black_box(&out);
    total
}

fn core(c: &mut Criterion) {
    let mut g = c.benchmark_group("core");
    // Many short samples of equal length (2,000 samples of about 1 ms at
    // `--measurement-time 2`) instead of criterion's linear ramp to ~100x its smallest:
    // a sample short against the scheduler's time slice is seldom interrupted, and one
    // that is does not move the median (criterion's `median` in `estimates.json`).
    g.sampling_mode(SamplingMode::Flat).sample_size(2000);

    let s1 = one_joint::<f32>();
    let (seq1, _) = record(&s1, TOUCH_STEPS);
    g.bench_function("step_1joint_f32", |b| {
        b.iter_custom(|iters| replay(&s1.ctl, &seq1, iters))
    });

    let s3f = three_dof::<f32>();
    let (seq3f, _) = record(&s3f, TOUCH_STEPS);
    g.bench_function("step_3dof_f32", |b| {
        b.iter_custom(|iters| replay(&s3f.ctl, &seq3f, iters))
    });

    let s3d = three_dof::<f64>();
    let (seq3d, _) = record(&s3d, TOUCH_STEPS);
    g.bench_function("step_3dof_f64", |b| {
        b.iter_custom(|iters| replay(&s3d.ctl, &seq3d, iters))
    });

    // The dynamics alone (one RNEA pass, as in the step) on the recorded run's states:
    // the observer's link angle/speed/acceleration estimates.
    let chain = arm3();
    let states: Vec<[SVector<f64, 3>; 3]> = {
        let mut ctl = s3d.ctl.clone();
        seq3d
            .iter()
            .map(|(m, r)| {
                let o = ctl.step(m, r);
                let f = |g: fn(&softtouch_core::observer::JointEstimate<f64>) -> f64| {
                    SVector::<f64, 3>::from_fn(|i, _| g(&o.joints[i].estimate))
                };
                [
                    f(|e| e.link_angle),
                    f(|e| e.link_speed),
                    f(|e| e.link_accel),
                ]
            })
            .collect()
    };
    g.bench_function("dynamics_3dof_f64", |b| {
        b.iter_custom(|iters| {
            let start = Instant::now();
            for k in 0..iters as usize {
                let [q, qd, qdd] = &states[k % states.len()];
                black_box(chain.inverse_dynamics(black_box(q), black_box(qd), black_box(qdd)));
                black_box(chain.coulomb_friction(black_box(qd)));
            }
            start.elapsed()
        })
    });

    // The state and disturbance observer alone, on the recorded 1-joint touch (f64).
    let s1d = one_joint::<f64>();
    let (seq1d, _) = record(&s1d, TOUCH_STEPS);
    let obs0 = {
        let mut o = JointObserver::new(&JointDrive::example(), &ObserverConfig::default())
            .expect("observer");
        o.reset(seq1d[0].0.motor_angle[0], 0.0);
        o
    };
    g.bench_function("observer_1joint_f64", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            let mut left = iters as usize;
            while left > 0 {
                let n = left.min(seq1d.len());
                let mut o = obs0;
                let start = Instant::now();
                for (m, _) in &seq1d[..n] {
                    black_box(o.update(black_box(m.motor_angle[0]), black_box(m.current[0])));
                }
                total += start.elapsed();
                left -= n;
            }
            total
        })
    });
    g.finish();
}

criterion_group!(benches, core);
criterion_main!(benches);
