//! The firmware's test harness: the touch loop ([`run1`], [`run3`]) with the f32 reference
//! plant's step, SysTick as an instruction counter, the step histograms, the stack
//! painting, the line printer and the reports over semihosting. See `softtouch-firmware`
//! (`../src/lib.rs`) for the counting and the no-panic build.
//!
//! A crate of its own so that it is built for size (`opt-level = "z"`, `../Cargo.toml`)
//! while the firmware's crate, where the control step, the timed region (`timed_step`),
//! the controller's construction and the plant's construction are compiled, stays at
//! `opt-level = 3`. A generic function is compiled in every crate that instantiates it, at
//! that crate's opt-level, and with LTO one copy is kept for all its callers, so a core
//! function instantiated here as well as in the firmware could replace the step's copy
//! and change the step's code. So: the entry points are not generic ([`run1`] and [`run3`]
//! for the two plant sizes, the rest plain functions) and `#[inline(never)]`, so that the
//! firmware does not inline them and compile them at its own opt-level; the controller is
//! reached only through [`Drive`] (its `timed_step` and `reset` are the firmware's); and
//! of the core's generic code only the plant's step (`ReferencePlant::step` and its
//! `derivative`, which nothing else calls) and a few plain types are instantiated here.
#![no_std]

use core::sync::atomic::{compiler_fence, Ordering};

use cortex_m::peripheral::syst::SystClkSource;
use cortex_m::peripheral::SYST;
use cortex_m_semihosting::{debug, hio};
use nalgebra::SVector;
use softtouch_core::plant::ReferencePlant;
use softtouch_core::supervisor::{
    Estimator, ForceLaw, JointTerms, Measurement, Mode, Reference, StepOutput,
};

/// Ends the QEMU run: exit code 0 for `ok`, 1 otherwise (semihosting `SYS_EXIT`).
#[inline(never)]
pub fn exit(ok: bool) -> ! {
    debug::exit(if ok {
        debug::EXIT_SUCCESS
    } else {
        debug::EXIT_FAILURE
    });
    // Only reached without a semihosting host.
    loop {
        cortex_m::asm::wfi();
    }
}

/// Writes bytes to the host's stdout (ignored without a host). Out of line: inlined at
/// its call sites (the semihosting open and write loop each time) it cost about 0.5 KB.
#[inline(never)]
pub fn print(bytes: &[u8]) {
    if let Ok(mut out) = hio::hstdout() {
        let _ = out.write_all(bytes);
    }
}

/// A fixed-capacity line buffer (no allocation, no panic: overflow is truncated).
pub struct Line {
    buf: [u8; 160],
    len: usize,
}

impl Default for Line {
    fn default() -> Self {
        Self::new()
    }
}

impl Line {
    /// An empty line.
    pub const fn new() -> Self {
        Line {
            buf: [0; 160],
            len: 0,
        }
    }

    /// Appends text. Out of line: inlined at its ~40 call sites (a byte loop each) it
    /// cost about 1 KB of flash.
    #[inline(never)]
    pub fn s(&mut self, text: &[u8]) -> &mut Self {
        for &b in text {
            if let Some(slot) = self.buf.get_mut(self.len) {
                *slot = b;
                self.len += 1;
            }
        }
        self
    }

    /// Appends an unsigned decimal (out of line, as [`Line::s`]).
    #[inline(never)]
    pub fn u(&mut self, mut v: u32) -> &mut Self {
        let mut digits = [0u8; 10];
        let mut n = 0;
        loop {
            if let Some(d) = digits.get_mut(n) {
                *d = b'0' + (v % 10) as u8;
            }
            n += 1;
            v /= 10;
            if v == 0 || n >= digits.len() {
                break;
            }
        }
        while n > 0 {
            n -= 1;
            if let Some(&d) = digits.get(n) {
                self.s(&[d]);
            }
        }
        self
    }

    /// Appends a signed decimal.
    pub fn i(&mut self, v: i32) -> &mut Self {
        if v < 0 {
            self.s(b"-");
        }
        self.u(v.unsigned_abs())
    }

    /// Appends `x` with three decimals (fixed point; |x| < 2e6).
    pub fn f3(&mut self, x: f32) -> &mut Self {
        if !x.is_finite() {
            return self.s(b"nan");
        }
        let milli = x * 1000.0;
        let m = if milli >= 0.0 {
            (milli + 0.5) as i32
        } else {
            (milli - 0.5) as i32
        };
        if m < 0 {
            self.s(b"-");
        }
        let a = m.unsigned_abs();
        self.u(a / 1000).s(b".");
        let frac = a % 1000;
        if frac < 100 {
            self.s(b"0");
        }
        if frac < 10 {
            self.s(b"0");
        }
        self.u(frac)
    }

    /// Prints the line and a newline.
    pub fn println(&mut self) {
        self.s(b"\n");
        let len = self.len;
        if let Some(bytes) = self.buf.get(..len) {
            print(bytes);
        }
        self.len = 0;
    }
}

/// SysTick as an instruction counter (see the crate docs).
pub struct Timer {
    /// Instructions per tick, times 1000 (measured by [`Timer::calibrate`]).
    pub milli_instr_per_tick: u32,
    /// Ticks of an empty timed region (two reads back to back).
    pub overhead_ticks: u32,
}

/// Instructions per SysTick tick on netduinoplus2 with `-icount shift=0`, times 1000.
pub const EXPECTED_MILLI_INSTR_PER_TICK: u32 = 5952; // 1000/168 = 5.952

impl Timer {
    /// Starts SysTick on the core clock with the largest reload, free running.
    pub fn start(mut syst: SYST) -> Self {
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(0x00FF_FFFF);
        syst.clear_current();
        syst.enable_counter();
        Timer {
            milli_instr_per_tick: EXPECTED_MILLI_INSTR_PER_TICK,
            overhead_ticks: 0,
        }
    }

    /// The counter now (counts down, 24 bits).
    #[inline(always)]
    pub fn now() -> u32 {
        compiler_fence(Ordering::SeqCst);
        let v = SYST::get_current();
        compiler_fence(Ordering::SeqCst);
        v
    }

    /// Ticks from `start` to `end` (valid below 2^24 ticks ≈ 0.1 s).
    #[inline(always)]
    pub fn elapsed(start: u32, end: u32) -> u32 {
        start.wrapping_sub(end) & 0x00FF_FFFF
    }

    /// Measures instructions per tick on a loop of exactly `2 × ITER` instructions
    /// (`subs` + `bne` per iteration), and the overhead of an empty timed region.
    pub fn calibrate(&mut self) {
        const ITER: u32 = 200_000;
        let t0 = Self::now();
        spin(ITER);
        let t1 = Self::now();
        let ticks = Self::elapsed(t0, t1).max(1);
        // u32 throughout (no u64 division linked): 2 × ITER × 1000 = 4e8 < 2^32.
        let instr = 2 * ITER;
        self.milli_instr_per_tick = (instr * 1000 + ticks / 2) / ticks;
        let mut least = u32::MAX;
        for _ in 0..64 {
            let a = Self::now();
            let b = Self::now();
            least = least.min(Self::elapsed(a, b));
        }
        self.overhead_ticks = least;
    }

    /// Instructions in `ticks` of a timed region, the empty region's ticks removed.
    /// u32 arithmetic (no u64 division linked): exact up to about 700,000 ticks (4 million
    /// instructions), saturating above.
    pub fn instructions(&self, ticks: u32) -> u32 {
        let t = ticks.saturating_sub(self.overhead_ticks);
        t.saturating_mul(self.milli_instr_per_tick)
            .saturating_add(500)
            / 1000
    }
}

/// Exactly `2 × n` instructions (`n >= 1`): a `subs`/`bne` loop.
#[inline(never)]
pub fn spin(n: u32) {
    let n = n.max(1);
    // SAFETY: register-only loop; touches no memory and no stack.
    unsafe {
        core::arch::asm!(
            "2:",
            "subs {0}, {0}, #1",
            "bne 2b",
            inout(reg) n => _,
            options(nomem, nostack),
        );
    }
}

/// Tick counts per step: a histogram with one bin per tick (no allocation, exact median
/// up to `B` ticks; longer steps land in the last bin, and `max` stays exact).
pub struct Histogram<const B: usize = 4096> {
    bins: [u32; B],
    count: u32,
    max: u32,
}

impl<const B: usize> Default for Histogram<B> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const B: usize> Histogram<B> {
    /// Bins (ticks): 4096 ticks ≈ 24,000 instructions for the default.
    pub const BINS: usize = B;

    /// Empty.
    pub const fn new() -> Self {
        Histogram {
            bins: [0; B],
            count: 0,
            max: 0,
        }
    }

    /// Records one sample.
    pub fn record(&mut self, ticks: u32) {
        let i = (ticks as usize).min(Self::BINS - 1);
        if let Some(b) = self.bins.get_mut(i) {
            *b += 1;
        }
        self.count += 1;
        self.max = self.max.max(ticks);
    }

    /// The median (lower median), ticks.
    pub fn median(&self) -> u32 {
        median_of(&self.bins, self.count)
    }

    /// The largest sample, ticks.
    pub fn max(&self) -> u32 {
        self.max
    }

    /// Samples recorded.
    pub fn count(&self) -> u32 {
        self.count
    }
}

/// The lower median of `count` samples binned one bin per tick. Out of line and on a
/// slice: one copy for both histogram sizes (inlined, each unrolled: about 0.5 KB).
#[inline(never)]
fn median_of(bins: &[u32], count: u32) -> u32 {
    let half = count.div_ceil(2);
    let mut seen = 0u32;
    for (i, &b) in bins.iter().enumerate() {
        seen += b;
        if seen >= half && seen > 0 {
            return i as u32;
        }
    }
    0
}

/// The touch scenario: joint `touch` approaches the wall along the tests' reference
/// (speed ramp to -0.25 rad/s over 0.2 s, from `start`), the others hold `start`.
pub struct Scenario<const N: usize> {
    /// Start link angles, rad.
    pub start: [f32; N],
    /// The joint that touches.
    pub touch: usize,
    /// `F_ref` of the touching joint, N·m.
    pub force_ref: f32,
    /// Simulated time, s.
    pub seconds: f32,
    /// Control period, s.
    pub dt: f32,
}

/// What the run showed.
pub struct Outcome {
    /// Instructions per step (median, max).
    pub median: u32,
    /// Largest step, instructions.
    pub max: u32,
    /// Steps timed.
    pub steps: u32,
    /// Time of the switch to force control, s (negative: never).
    pub switch_time: f32,
    /// Contact torque at the end (load convention, negative while pushing), N·m.
    pub final_contact: f32,
    /// Largest push, N·m (positive).
    pub peak_push: f32,
    /// Force-mode steps only (the touching joint in force mode after the step): median
    /// instructions.
    pub force_median: u32,
    /// Force-mode steps only: largest step, instructions.
    pub force_max: u32,
    /// Force-mode steps timed.
    pub force_steps: u32,
    /// Whether a fault latched.
    pub faulted: bool,
    /// The touching joint's mode at the end.
    pub final_mode: Mode,
    /// The first time from which the contact torque stays within 5 % of `F_ref` to the
    /// end, s (negative: not within at the end).
    pub settle_time: f32,
    /// The adaptive contact loop's stiffness in use at the end (seen from the motor),
    /// N·m/rad (0 with the I-PD).
    pub final_stiffness: f32,
}

impl Outcome {
    /// Within 5 % of `F_ref`, in force mode, no fault.
    pub fn settled(&self, force_ref: f32) -> bool {
        let err = self.final_contact - force_ref;
        !self.faulted
            && self.final_mode == Mode::Force
            && err.is_finite()
            && err.abs() <= 0.05 * force_ref.abs()
    }
}

/// What the touch loop needs from the drive under test: implemented by the firmware for
/// its controller (`softtouch_firmware::Timed`), whose control step and timed region are
/// compiled in the firmware's crate, at opt-level 3.
pub trait Drive<const N: usize> {
    /// `Controller::reset` at the plant's start.
    fn reset(&mut self, motor_angle: &SVector<f32, N>);
    /// One control step between two SysTick reads: the elapsed ticks.
    fn timed_step(
        &mut self,
        meas: &Measurement<f32, N>,
        reference: &Reference<f32, N>,
        out: &mut StepOutput<f32, N>,
    ) -> u32;
}

/// [`run`] for the one-joint scenario.
#[inline(never)]
pub fn run1(
    timer: &Timer,
    ctl: &mut dyn Drive<1>,
    plant: &mut ReferencePlant<f32, 1>,
    sc: &Scenario<1>,
    hist: &mut Histogram,
) -> Outcome {
    run(timer, ctl, plant, sc, hist)
}

/// [`run`] for the 3-DOF arm.
#[inline(never)]
pub fn run3(
    timer: &Timer,
    ctl: &mut dyn Drive<3>,
    plant: &mut ReferencePlant<f32, 3>,
    sc: &Scenario<3>,
    hist: &mut Histogram,
) -> Outcome {
    run(timer, ctl, plant, sc, hist)
}

/// Runs the scenario in closed loop; times only the control step
/// ([`Drive::timed_step`]). Not generic over the controller (`dyn Drive`), and
/// instantiated here for the two plant sizes ([`run1`], [`run3`]), so that the loop and
/// the plant's step are compiled here, for size.
fn run<const N: usize>(
    timer: &Timer,
    ctl: &mut dyn Drive<N>,
    plant: &mut ReferencePlant<f32, N>,
    sc: &Scenario<N>,
    hist: &mut Histogram,
) -> Outcome {
    let start = SVector::<f32, N>::from(sc.start);
    plant.set_rest(&start);
    let mut meas = plant.measure();
    ctl.reset(&meas.motor_angle);
    let mut out = StepOutput {
        current: SVector::zeros(),
        joints: [JointTerms::default(); N],
        fault: None,
    };
    let steps = (sc.seconds / sc.dt + 0.5) as u32;
    // 1024 ticks ≈ 6,100 instructions (4 KB of stack).
    let mut force = Histogram::<1024>::new();
    let mut o = Outcome {
        median: 0,
        max: 0,
        steps,
        switch_time: -1.0,
        final_contact: 0.0,
        peak_push: 0.0,
        force_median: 0,
        force_max: 0,
        force_steps: 0,
        faulted: false,
        final_mode: Mode::Position,
        settle_time: -1.0,
        final_stiffness: 0.0,
    };
    for k in 0..steps {
        let t = k as f32 * sc.dt;
        let mut r = hold(&start);
        let (pos, vel) = approach(t);
        if let (Some(p), Some(v), Some(s)) = (
            r.position.get_mut(sc.touch),
            r.velocity.get_mut(sc.touch),
            sc.start.get(sc.touch),
        ) {
            *p = s + pos;
            *v = vel;
        }
        let ticks = ctl.timed_step(&meas, &r, &mut out);
        hist.record(ticks);
        let mode = out.joints.get(sc.touch).map_or(Mode::Fault, |j| j.mode);
        if mode == Mode::Force {
            force.record(ticks);
        }
        if o.switch_time < 0.0 && mode == Mode::Force {
            o.switch_time = t;
        }
        o.final_mode = mode;
        o.faulted |= out.fault.is_some();
        meas = plant.step(&out.current);
        let c = plant
            .contact_torque()
            .get(sc.touch)
            .copied()
            .unwrap_or(f32::NAN);
        o.final_contact = c;
        o.peak_push = o.peak_push.max(-c);
        let within = (c - sc.force_ref).abs() <= 0.05 * sc.force_ref.abs();
        if !within {
            o.settle_time = -1.0;
        } else if o.settle_time < 0.0 {
            o.settle_time = t + sc.dt;
        }
        o.final_stiffness = out
            .joints
            .get(sc.touch)
            .map_or(0.0, |j| j.contact.stiffness);
    }
    o.median = timer.instructions(hist.median());
    o.max = timer.instructions(hist.max());
    o.force_median = timer.instructions(force.median());
    o.force_max = timer.instructions(force.max());
    o.force_steps = force.count();
    o
}

fn hold<const N: usize>(start: &SVector<f32, N>) -> Reference<f32, N> {
    Reference {
        position: *start,
        velocity: SVector::zeros(),
    }
}

/// The tests' approach: offset from the start (rad) and speed (rad/s) at `t` (s).
pub fn approach(t: f32) -> (f32, f32) {
    if t < 0.2 {
        (-0.25 * t * t / 0.4, -0.25 * t / 0.2)
    } else {
        (-0.25 * (t - 0.1), -0.25)
    }
}

/// Prints the 3-DOF arm's line: the drives' `link_inertia` (`H_ii`) and the gravity
/// torques at the start pose.
#[inline(never)]
pub fn print_arm3(link_inertia: [f32; 3], gravity: [f32; 3]) {
    Line::new()
        .s(b"arm3 link_inertia_kgm2=")
        .f3(link_inertia[0])
        .s(b",")
        .f3(link_inertia[1])
        .s(b",")
        .f3(link_inertia[2])
        .s(b" gravity_nm=")
        .f3(gravity[0])
        .s(b",")
        .f3(gravity[1])
        .s(b",")
        .f3(gravity[2])
        .println();
}

const PAINT: u32 = 0x5AFE_C0DE;

extern "C" {
    static _stack_start: u32;
    static _stack_end: u32;
}

/// Fills the free stack (from `_stack_end` up to 256 bytes below the current stack
/// pointer) with a pattern, for [`stack_peak`].
#[inline(never)]
pub fn paint_stack() {
    let bottom = core::ptr::addr_of!(_stack_end) as u32;
    let sp = cortex_m::register::msp::read();
    let mut a = bottom;
    while a + 4 <= sp.saturating_sub(256) {
        // SAFETY: [_stack_end, sp - 256) is RAM between the end of .bss and the live
        // stack (cortex-m-rt's layout, no heap), which nothing else uses.
        unsafe { core::ptr::write_volatile(a as *mut u32, PAINT) };
        a += 4;
    }
}

/// The deepest stack use since [`paint_stack`], bytes (the first word from the bottom
/// that lost the pattern, up to the top of RAM).
pub fn stack_peak() -> u32 {
    let (bottom, top) = (
        core::ptr::addr_of!(_stack_end) as u32,
        core::ptr::addr_of!(_stack_start) as u32,
    );
    let mut a = bottom;
    while a < top {
        // SAFETY: aligned reads of RAM between the end of .bss and the top of the stack.
        if unsafe { core::ptr::read_volatile(a as *const u32) } != PAINT {
            break;
        }
        a += 4;
    }
    top - a
}

/// Starts the timer (calibrated), or ends the run if the core peripherals are taken.
/// Out of line (harness code, not the drive's: see `drive_flash_bytes` in the README).
#[inline(never)]
pub fn setup() -> Timer {
    paint_stack();
    let Some(p) = cortex_m::Peripherals::take() else {
        print(b"error: core peripherals already taken\n");
        exit(false)
    };
    let mut timer = Timer::start(p.SYST);
    timer.calibrate();
    let ok = timer
        .milli_instr_per_tick
        .abs_diff(EXPECTED_MILLI_INSTR_PER_TICK)
        <= EXPECTED_MILLI_INSTR_PER_TICK / 100;
    Line::new()
        .s(b"calibration instr_per_tick_x1000=")
        .u(timer.milli_instr_per_tick)
        .s(b" expected=")
        .u(EXPECTED_MILLI_INSTR_PER_TICK)
        .s(b" overhead_ticks=")
        .u(timer.overhead_ticks)
        .s(if ok {
            b" ok"
        } else {
            b" OFF (run with -icount shift=0)"
        })
        .println();
    if !ok {
        exit(false)
    }
    timer
}

/// Prints the result lines and exits (failure unless the force settled).
#[inline(never)]
pub fn report(joints: u32, law: ForceLaw, estimator: Estimator, force_ref: f32, o: &Outcome) -> ! {
    Line::new()
        .s(b"touch joints=")
        .u(joints)
        .s(b" steps=")
        .u(o.steps)
        .s(b" switch_s=")
        .f3(o.switch_time)
        .s(b" peak_push_nm=")
        .f3(o.peak_push)
        .s(b" final_contact_nm=")
        .f3(o.final_contact)
        .s(b" f_ref_nm=")
        .f3(force_ref)
        .s(if o.faulted {
            b" fault=yes"
        } else {
            b" fault=no"
        })
        .println();
    Line::new()
        .s(b"step_instructions joints=")
        .u(joints)
        .s(b" scalar=f32 median=")
        .u(o.median)
        .s(b" max=")
        .u(o.max)
        .println();
    Line::new()
        .s(b"force_step_instructions joints=")
        .u(joints)
        .s(b" median=")
        .u(o.force_median)
        .s(b" max=")
        .u(o.force_max)
        .s(b" steps=")
        .u(o.force_steps)
        .println();
    Line::new()
        .s(match law {
            ForceLaw::IPd => b"force_law=ipd",
            ForceLaw::Adaptive => b"force_law=adaptive",
        })
        .s(match estimator {
            Estimator::Reaction => b" estimator=reaction",
            Estimator::Momentum => b" estimator=momentum",
        })
        .s(b" settle_5pct_s=")
        .f3(o.settle_time)
        .s(b" final_stiffness_nm_per_rad=")
        .f3(o.final_stiffness)
        .println();
    Line::new()
        .s(b"stack_peak_bytes=")
        .u(stack_peak())
        .println();
    let ok = o.settled(force_ref);
    if !ok {
        Line::new()
            .s(b"FAIL: the contact torque did not settle within 5 % of F_ref")
            .println();
    }
    exit(ok)
}

/// Ends the run with the constructor's error.
#[inline(never)]
pub fn fail(what: &[u8], e: softtouch_core::Error) -> ! {
    Line::new()
        .s(b"error: ")
        .s(what)
        .s(b": ")
        .s(e.field().as_bytes())
        .println();
    exit(false)
}
