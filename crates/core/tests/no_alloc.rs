//! The control step does not touch the heap: a counting global allocator sees zero
//! allocations over 10,000 closed-loop steps (approach, switch, force control).

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use common::*;
use softtouch_core::supervisor::{Controller, Mode};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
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
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    for k in 0..10_000 {
        let out = ctl.step(&meas, &approach(k as f64 * DT));
        modes[(out.joints[0].mode == Mode::Force) as usize] = true;
        meas = p.step(&out.current);
    }
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    assert_eq!(
        modes,
        [true, true],
        "the run must cover approach and force control"
    );
    assert_eq!(
        after - before,
        0,
        "heap allocations during the control loop"
    );
}
