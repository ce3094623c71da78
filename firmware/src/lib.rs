//! softtouch-core on the motor-drive MCU (STM32F405, Cortex-M4F, 168 MHz) under
//! `qemu-system-arm -machine netduinoplus2 -icount shift=0`.
//!
//! The binaries (`touch1`, `touch3` with the paper's I-PD in force mode, `touch1_adaptive`,
//! `touch3_adaptive` with the adaptive contact loop; the scenarios are [`touch`]'s) run
//! the f32 [`Controller`] in closed loop against the f32 [`ReferencePlant`] through a whole touch (approach, switch, force control), count
//! the instructions of every control step with SysTick, print the median and maximum
//! over semihosting and exit with failure (QEMU exit code 1) unless the contact torque
//! settles within 5 % of `F_ref`.
//!
//! # Counting
//! With `-icount shift=0` QEMU advances virtual time by exactly 1 ns per instruction, and
//! SysTick (core clock, 168 MHz) by 0.168 ticks per ns: one tick is 1000/168 ≈ 5.952
//! instructions. [`Timer::calibrate`] measures that factor on a loop of known length at
//! start-up (and the binaries fail if it is off by more than 1 %), so a count is
//! `ticks × factor` with a resolution of one tick (about 6 instructions). These are
//! instructions, not cycles: QEMU models no wait states, no pipeline and no FPU latency.
//! DWT CYCCNT does not advance in QEMU.
//!
//! # No panics
//! Built with `--features panic-never` (release), any panicking branch left anywhere in
//! the firmware, the control step included, is a link error. So nothing here indexes
//! a slice that could be out of bounds or unwraps: constructors' errors are matched and
//! end the run with failure.
#![no_std]

pub mod scenarios;
pub mod touch;

use nalgebra::SVector;
use softtouch_core::dynamics::ManipulatorModel;
use softtouch_core::supervisor::{
    Controller, ControllerConfig, ControllerDesigns, Measurement, Reference, StepOutput,
};
use softtouch_core::Error;
// The reporting harness (counter, histograms, line printer, reports): a crate of its
// own, built for size (harness/src/lib.rs).
pub use softtouch_harness::{
    approach, exit, fail, paint_stack, print, print_arm3, report, run1, run3, setup, spin,
    stack_peak, Drive, Histogram, Line, Outcome, Scenario, Timer, EXPECTED_MILLI_INSTR_PER_TICK,
};

#[cfg(not(feature = "panic-never"))]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
    print(b"panic\n");
    exit(false)
}

#[cfg(feature = "panic-never")]
use panic_never as _;
// Its `memcpy` and `__aeabi_memcpy{,4,8}` replace compiler-builtins' (weak) at link time.
use softtouch_mem as _;

/// The interrupt part of the vector table: the STM32F405's 82 interrupt vectors (RM0090,
/// IRQ 0-81), every one on cortex-m-rt's `DefaultHandler` (the firmware enables no
/// interrupt). Without a device crate cortex-m-rt links 240, the most a Cortex-M4 can
/// have: 632 B more flash.
#[link_section = ".vector_table.interrupts"]
#[no_mangle]
pub static __INTERRUPTS: [unsafe extern "C" fn(); 82] = [{
    extern "C" {
        fn DefaultHandler();
    }
    DefaultHandler
}; 82];

/// `Controller::from_validated_designs` with `designs`, a scenario's designs made on the
/// host by `build.rs` (f64, cast to f32; the binaries `include!` them from
/// `$OUT_DIR/designs.rs`, constants `TOUCH1`, `TOUCH3`), after checking with
/// [`ControllerDesigns::matches`] that they were made for `cfg`
/// (`Error::OutOfRange("firmware.designs")` otherwise: rebuild). `from_designs` itself
/// does not check that.
///
/// `from_validated_designs` is `Controller::from_designs` without
/// `ControllerConfig::validate` (the parts' constructors still check their inputs): the
/// configurations are build-time constants, and `build.rs` validates every one the
/// binaries build (both laws, both estimators: `validate_on_host`, `cfg.validate()` and the
/// whole `from_designs` on the host, in f32), so a configuration `validate` refuses fails
/// the build instead. On the target that check was about 1.4 KB of the arm's flash.
pub fn controller<const N: usize, M: ManipulatorModel<f32, N>>(
    designs: &ControllerDesigns<f32, N>,
    cfg: ControllerConfig<f32, N>,
    model: M,
) -> Result<Controller<f32, N, M>, Error> {
    if !designs.matches(&cfg) {
        return Err(Error::OutOfRange("firmware.designs"));
    }
    Controller::from_validated_designs(cfg, model, designs)
}

/// The measured control step: not inlined, so that it is timed on its own and can be
/// found in the disassembly (`softtouch_firmware::control_step`).
#[inline(never)]
pub fn control_step<const N: usize, M: ManipulatorModel<f32, N>>(
    ctl: &mut Controller<f32, N, M>,
    meas: &Measurement<f32, N>,
    reference: &Reference<f32, N>,
    out: &mut StepOutput<f32, N>,
) {
    ctl.step_into(meas, reference, out);
}

/// The firmware's controller as the harness's [`Drive`] (the touch loop, `run1` / `run3`,
/// is the harness's): [`timed_step`] and `Controller::reset`.
pub struct Timed<'a, const N: usize, M: ManipulatorModel<f32, N>>(
    pub &'a mut Controller<f32, N, M>,
);

impl<const N: usize, M: ManipulatorModel<f32, N>> Drive<N> for Timed<'_, N, M> {
    fn reset(&mut self, motor_angle: &SVector<f32, N>) {
        self.0.reset(motor_angle);
    }

    fn timed_step(
        &mut self,
        meas: &Measurement<f32, N>,
        reference: &Reference<f32, N>,
        out: &mut StepOutput<f32, N>,
    ) -> u32 {
        timed_step(self.0, meas, reference, out)
    }
}

/// [`control_step`] between two SysTick reads: the elapsed ticks. Out of line, so that the
/// timed region is the same instructions whatever the touch loop around it compiles to:
/// the first read, the call (the arguments are already in `r0`-`r3`, this function's own)
/// and the second read. Inlined into the touch loop, the loop's code decided how many of the
/// call's argument set-up instructions fell between the reads (main: 4).
#[inline(never)]
pub fn timed_step<const N: usize, M: ManipulatorModel<f32, N>>(
    ctl: &mut Controller<f32, N, M>,
    meas: &Measurement<f32, N>,
    reference: &Reference<f32, N>,
    out: &mut StepOutput<f32, N>,
) -> u32 {
    let t0 = Timer::now();
    control_step(ctl, meas, reference, out);
    let t1 = Timer::now();
    Timer::elapsed(t0, t1)
}
