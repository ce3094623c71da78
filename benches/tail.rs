//! Tail latency of the 3-DOF f64 control step: times every step of >= 1,000,000 steps
//! (the recorded closed-loop touch replayed 125 times, each time from a fresh clone of
//! the controller) with `Instant` around each call, into an HDR histogram; prints p50,
//! p99, p99.9 and max. The clock read (~20 ns on x86 Linux) is inside every sample and
//! is measured and printed too.
//!
//! `cargo bench -p softtouch-bench --bench tail`

use std::hint::black_box;
use std::time::Instant;

use hdrhistogram::Histogram;
use softtouch_bench::{record, three_dof, TOUCH_STEPS};

const REPEATS: usize = 125;

fn main() {
    // `cargo bench` passes `--bench`; a filter that does not match skips the run.
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    if args
        .iter()
        .any(|f| !"tail/step_3dof_f64".contains(f.as_str()))
    {
        return;
    }
    let s = three_dof::<f64>();
    let (seq, contact) = record(&s, TOUCH_STEPS);
    assert!(
        (contact + 20.0).abs() < 1.0,
        "the recorded touch did not settle: {contact}"
    );
    let mut hist = Histogram::<u64>::new_with_bounds(1, 10_000_000, 3).expect("histogram");
    let mut clock = Histogram::<u64>::new_with_bounds(1, 10_000_000, 3).expect("histogram");
    // Warm-up: one pass.
    let mut c = s.ctl.clone();
    for (m, r) in &seq {
        black_box(c.step(m, r));
    }
    for _ in 0..REPEATS {
        let mut c = s.ctl.clone();
        for (m, r) in &seq {
            let t0 = Instant::now();
            black_box(c.step(black_box(m), black_box(r)));
            let ns = t0.elapsed().as_nanos() as u64;
            hist.saturating_record(ns.max(1));
            let t1 = Instant::now();
            let empty = t1.elapsed().as_nanos() as u64;
            clock.saturating_record(empty.max(1));
        }
    }
    println!(
        "tail/step_3dof_f64 steps={} p50_ns={} p99_ns={} p99.9_ns={} max_ns={} mean_ns={:.1} \
         (clock read p50_ns={})",
        hist.len(),
        hist.value_at_quantile(0.5),
        hist.value_at_quantile(0.99),
        hist.value_at_quantile(0.999),
        hist.max(),
        hist.mean(),
        clock.value_at_quantile(0.5),
    );
}
