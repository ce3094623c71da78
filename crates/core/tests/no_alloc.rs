//! The control step does not touch the heap: a counting global allocator sees zero
//! allocations over 10,000 closed-loop steps (approach, switch, force control).
//!
//! Only the allocations of the thread that runs the control loop are counted: the test
//! harness's own threads allocate while the loop runs, and counting them made this test
//! fail at random. The count is thread-local.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use common::*;
use softtouch_core::supervisor::{Controller, Mode};

struct Counting;
thread_local! {
    /// `Some(n)` on a thread that is counting: its allocations so far (const-initialised,
    /// so reading it never allocates and the allocator may use it; per thread, so tests
    /// running in parallel do not count each other's allocations).
    static ALLOCATIONS: Cell<Option<usize>> = const { Cell::new(None) };
}

/// Counts the allocations made on this thread while `f` runs.
fn allocations_during<R>(f: impl FnOnce() -> R) -> (R, usize) {
    ALLOCATIONS.with(|c| c.set(Some(0)));
    let r = f();
    let n = ALLOCATIONS.with(|c| c.replace(None)).unwrap_or(0);
    (r, n)
}

/// Adds one to this thread's count if it is counting. `try_with`: during thread
/// teardown the slot may be gone; such allocations are not the loop's.
fn count_one() {
    let _ = ALLOCATIONS.try_with(|c| {
        if let Some(n) = c.get() {
            c.set(Some(n + 1));
        }
    });
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count_one();
        unsafe { System.alloc(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count_one();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn ten_thousand_steps_allocate_nothing() {
    let cfg = touch_config();
    let mut p = plant(5e4);
    let mut ctl = Controller::new(cfg, model(&cfg.drives[0])).unwrap();
    ctl.reset(&p.measure().motor_angle);
    let mut meas = p.measure();
    let mut modes = [false; 2];
    let ((), allocations) = allocations_during(|| {
        for k in 0..10_000 {
            let out = ctl.step(&meas, &approach(k as f64 * DT));
            modes[(out.joints[0].mode == Mode::Force) as usize] = true;
            meas = p.step(&out.current);
        }
    });
    assert_eq!(
        modes,
        [true, true],
        "the run must cover approach and force control"
    );
    assert_eq!(allocations, 0, "heap allocations during the control loop");
}

/// The counter is live: an allocation on the counting thread is seen, so the zero above
/// is a measurement and not a disabled counter.
#[test]
fn the_counter_sees_an_allocation_on_its_thread() {
    let (v, allocations) = allocations_during(|| std::hint::black_box(vec![1u8; 64]));
    drop(v);
    assert_eq!(allocations, 1);
}
