//! `extern "C"` entry points for drive firmware written in C: one flexible joint, f32.
//!
//! The controller lives in storage the caller provides ([`SofttouchCtl`], a fixed-size,
//! 8-byte aligned opaque struct declared in `include/softtouch.h`), so nothing is
//! allocated. [`SofttouchConfig`] is the core's whole `ControllerConfig` for one joint,
//! field for field (module `config`), plus the joint's model;
//! [`softtouch_config_default`] fills it with the core's defaults (the example drive,
//! Table II gains) and nothing else's; [`softtouch_create`] validates it and
//! builds the controller in place; [`softtouch_reset`] starts at rest at a measured motor
//! angle; [`softtouch_step`] runs one control sample. Every function returns a
//! [`SofttouchStatus`] and checks its pointers for null. A non-finite or implausible
//! measurement latches the controller's fault mode: the step still writes its output
//! (zero current) and returns `SOFTTOUCH_ERR_FAULT`, until `softtouch_reset`.
//!
//! The core is `#![forbid(unsafe_code)]`; the unsafe pointer handling is all here.
#![deny(unsafe_op_in_unsafe_fn)]
#![warn(missing_docs)]

use core::mem::{align_of, size_of, MaybeUninit};

use nalgebra::SVector;
use softtouch_core::dynamics::DecoupledJoints;
use softtouch_core::supervisor::{
    Controller, ControllerConfig, Fault, Measurement, Mode, Reference,
};
use softtouch_core::Error;

mod config;
pub use config::{
    default_config, SofttouchBrake, SofttouchConfig, SofttouchContactConfig,
    SofttouchControllerConfig, SofttouchDrive, SofttouchForceGains, SofttouchLimits,
    SofttouchModel, SofttouchPositionGains,
};

/// The controller type behind the opaque storage.
type Ctl = Controller<f32, 1, DecoupledJoints<f32, 1>>;

/// Size of [`SofttouchCtl`], bytes (`SOFTTOUCH_CTL_SIZE` in the header).
pub const SOFTTOUCH_CTL_SIZE: usize = 1024;
/// Marks storage holding a live controller.
const MAGIC: u32 = 0x5354_4331; // "STC1"

/// Opaque, caller-provided storage for one controller (`softtouch_ctl_t`).
#[repr(C, align(8))]
pub struct SofttouchCtl {
    bytes: [MaybeUninit<u8>; SOFTTOUCH_CTL_SIZE],
}

#[repr(C)]
struct Inner {
    magic: u32,
    ctl: Ctl,
}

const _: () = assert!(size_of::<Inner>() <= SOFTTOUCH_CTL_SIZE);
const _: () = assert!(align_of::<Inner>() <= align_of::<SofttouchCtl>());

/// Status codes (`softtouch_status_t`).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SofttouchStatus {
    /// Success.
    Ok = 0,
    /// A pointer argument was null.
    ErrNull = 1,
    /// A configuration value was NaN or infinite.
    ErrNonFinite = 2,
    /// A configuration value was out of range (or an enum code unknown).
    ErrOutOfRange = 3,
    /// No stable design for the configuration.
    ErrUnstable = 4,
    /// The storage does not hold a controller made by `softtouch_create`.
    ErrNotCreated = 5,
    /// The controller is in fault mode (output: zero current); `softtouch_reset` clears it.
    ErrFault = 6,
}

impl From<Error> for SofttouchStatus {
    fn from(e: Error) -> Self {
        match e {
            Error::NonFinite(_) => SofttouchStatus::ErrNonFinite,
            Error::OutOfRange(_) => SofttouchStatus::ErrOutOfRange,
            Error::Unstable(_) => SofttouchStatus::ErrUnstable,
        }
    }
}

/// One sample's result (`softtouch_output_t`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SofttouchOutput {
    /// Current command, A (finite, within the limit; 0 in fault mode).
    pub current: f32,
    /// Estimated link angle, rad.
    pub link_angle: f32,
    /// Estimated link speed, rad/s.
    pub link_speed: f32,
    /// Estimated external torque (eq. 5), N·m.
    pub external_torque: f32,
    /// Speed reference, rad/s (motor side).
    pub speed_ref: f32,
    /// 0 position, 1 force, 2 hold, 3 fault.
    pub mode: u8,
    /// 0 none, 1 non-finite input, 2 implausible angle, 3 implausible current,
    /// 4 encoder jump, 5 non-finite reference, 6 non-finite output.
    pub fault: u8,
    /// Why the joint holds (mode 2): 0 not holding, 1 contact lost, 2 contact torque,
    /// 3 moving torque (collision), 4 speed, 5 position (outside
    /// `[position_min, position_max]`); further reasons get further codes.
    pub hold: u8,
}

fn build(c: &SofttouchConfig) -> Result<Ctl, SofttouchStatus> {
    let cfg = ControllerConfig::<f32, 1>::try_from(&c.controller)?;
    let limits = &c.controller.limits;
    if limits.position_min.is_nan() || limits.position_max.is_nan() {
        return Err(SofttouchStatus::ErrNonFinite);
    }
    let m = &c.model;
    let model = DecoupledJoints::new(
        SVector::from([c.controller.drive.link_inertia]),
        SVector::from([m.load_torque]),
        SVector::from([m.coulomb]),
        m.coulomb_speed,
    )?;
    Ok(Controller::new(cfg, model)?)
}

/// The live controller in `ctl`, if `softtouch_create` made one there.
///
/// # Safety
/// `ctl` must be non-null, aligned, valid for reads and writes of `SofttouchCtl` and
/// not aliased for the returned lifetime; its first four bytes must be initialised
/// (they are, once `softtouch_create` has been called on it, successfully or not).
unsafe fn live<'a>(ctl: *mut SofttouchCtl) -> Result<&'a mut Ctl, SofttouchStatus> {
    let inner = ctl.cast::<Inner>();
    // SAFETY: the caller guarantees `ctl` is valid and aligned (the assertions above
    // make `Inner` fit in it), and the magic word initialised.
    let magic = unsafe { core::ptr::addr_of!((*inner).magic).read() };
    if magic != MAGIC {
        return Err(SofttouchStatus::ErrNotCreated);
    }
    // SAFETY: the magic word is only written after a complete `Inner` was written, so
    // the controller is initialised; exclusive access is the caller's guarantee.
    Ok(unsafe { &mut (*inner).ctl })
}

/// Fills `*out` with the defaults: the core's (`ControllerConfig::new`) for the example
/// drive at 1 kHz (Table II gains), force control enabled with F_ref = -20 N·m,
/// F_th = -15 N·m, no load or friction in the model.
///
/// # Safety
/// `out` must be null or valid for writes of `SofttouchConfig`.
#[no_mangle]
pub unsafe extern "C" fn softtouch_config_default(out: *mut SofttouchConfig) -> SofttouchStatus {
    if out.is_null() {
        return SofttouchStatus::ErrNull;
    }
    // SAFETY: non-null, and valid for writes by the caller's contract.
    unsafe { out.write(default_config()) };
    SofttouchStatus::Ok
}

/// Validates `*cfg` and builds a controller in `*ctl` (which must then be reset).
/// On error `*ctl` is marked as holding no controller.
///
/// # Safety
/// `ctl` must be null or valid for writes of `SofttouchCtl` (8-byte aligned); `cfg`
/// must be null or valid for reads of `SofttouchConfig`.
#[no_mangle]
pub unsafe extern "C" fn softtouch_create(
    ctl: *mut SofttouchCtl,
    cfg: *const SofttouchConfig,
) -> SofttouchStatus {
    if ctl.is_null() || cfg.is_null() {
        return SofttouchStatus::ErrNull;
    }
    let inner = ctl.cast::<Inner>();
    // SAFETY: `cfg` is non-null and valid for reads by the caller's contract; every bit
    // pattern is a valid `SofttouchConfig` (floats and u8).
    let c = unsafe { cfg.read() };
    match build(&c) {
        Ok(controller) => {
            // SAFETY: `ctl` is non-null, aligned and large enough for `Inner` (checked at
            // compile time above), and valid for writes by the caller's contract.
            unsafe {
                inner.write(Inner {
                    magic: MAGIC,
                    ctl: controller,
                })
            };
            SofttouchStatus::Ok
        }
        Err(e) => {
            // SAFETY: as above; only the magic word is written.
            unsafe { core::ptr::addr_of_mut!((*inner).magic).write(0) };
            e
        }
    }
}

/// Starts (or restarts) at rest at the measured motor angle (rad, motor side) and
/// clears a fault. A non-finite angle gives `SOFTTOUCH_ERR_NON_FINITE` and changes nothing.
///
/// # Safety
/// `ctl` must be null or point to storage passed to `softtouch_create`, not in use
/// elsewhere during the call.
#[no_mangle]
pub unsafe extern "C" fn softtouch_reset(
    ctl: *mut SofttouchCtl,
    motor_angle: f32,
) -> SofttouchStatus {
    if ctl.is_null() {
        return SofttouchStatus::ErrNull;
    }
    if !motor_angle.is_finite() {
        return SofttouchStatus::ErrNonFinite;
    }
    // SAFETY: non-null; the rest is the caller's contract.
    match unsafe { live(ctl) } {
        Ok(c) => {
            c.reset(&SVector::from([motor_angle]));
            SofttouchStatus::Ok
        }
        Err(e) => e,
    }
}

/// One control sample: motor angle (rad, motor side), measured current (A), position
/// reference (rad, link) and its speed (rad/s). Writes `*out` (also in fault mode) and
/// returns `SOFTTOUCH_OK`, or `SOFTTOUCH_ERR_FAULT` with zero current once faulted.
///
/// # Safety
/// `ctl` must be null or point to storage passed to `softtouch_create`, not in use
/// elsewhere during the call; `out` must be null or valid for writes of
/// `SofttouchOutput`.
#[no_mangle]
pub unsafe extern "C" fn softtouch_step(
    ctl: *mut SofttouchCtl,
    motor_angle: f32,
    current: f32,
    ref_position: f32,
    ref_velocity: f32,
    out: *mut SofttouchOutput,
) -> SofttouchStatus {
    if ctl.is_null() || out.is_null() {
        return SofttouchStatus::ErrNull;
    }
    // SAFETY: non-null; the rest is the caller's contract.
    let c = match unsafe { live(ctl) } {
        Ok(c) => c,
        Err(e) => return e,
    };
    let meas = Measurement {
        motor_angle: SVector::from([motor_angle]),
        current: SVector::from([current]),
    };
    let reference = Reference {
        position: SVector::from([ref_position]),
        velocity: SVector::from([ref_velocity]),
    };
    let s = c.step(&meas, &reference);
    let j = &s.joints[0];
    let o = SofttouchOutput {
        current: s.current[0],
        link_angle: j.estimate.link_angle,
        link_speed: j.estimate.link_speed,
        external_torque: j.external_torque,
        speed_ref: j.speed_ref,
        mode: j.mode.code(),
        fault: s.fault.map_or(0, Fault::code),
        hold: j.hold.map_or(0, |h| h.code()),
    };
    // SAFETY: non-null, and valid for writes by the caller's contract.
    unsafe { out.write(o) };
    if s.fault.is_some() || j.mode == Mode::Fault {
        SofttouchStatus::ErrFault
    } else {
        SofttouchStatus::Ok
    }
}

/// `sizeof(softtouch_ctl_t)` as this library was built (for a start-up check in C).
#[no_mangle]
pub extern "C" fn softtouch_ctl_size() -> usize {
    size_of::<SofttouchCtl>()
}

/// `sizeof(softtouch_config_t)` as this library was built (a C caller compiled against
/// another header gets a different size).
#[no_mangle]
pub extern "C" fn softtouch_config_size() -> usize {
    size_of::<SofttouchConfig>()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn create_step_and_errors() {
        let mut storage = MaybeUninit::<SofttouchCtl>::zeroed();
        let p = storage.as_mut_ptr();
        let mut cfg = MaybeUninit::<SofttouchConfig>::uninit();
        // SAFETY: valid pointers to local storage.
        unsafe {
            assert_eq!(
                softtouch_config_default(cfg.as_mut_ptr()),
                SofttouchStatus::Ok
            );
            let cfg = cfg.assume_init();
            let mut out = SofttouchOutput::default();
            assert_eq!(
                softtouch_step(p, 0.0, 0.0, 0.0, 0.0, &mut out),
                SofttouchStatus::ErrNotCreated
            );
            assert_eq!(softtouch_create(p, &cfg), SofttouchStatus::Ok);
            assert_eq!(softtouch_reset(p, 30.0), SofttouchStatus::Ok);
            assert_eq!(
                softtouch_step(p, 30.0, 0.0, 0.3, 0.0, &mut out),
                SofttouchStatus::Ok
            );
            assert!(out.current.is_finite());
            assert_eq!(
                softtouch_step(p, f32::NAN, 0.0, 0.3, 0.0, &mut out),
                SofttouchStatus::ErrFault
            );
            assert_eq!((out.current, out.mode, out.fault), (0.0, 3, 1));
            // A link angle outside the range holds with reason 5 (position).
            let mut ranged = cfg;
            ranged.controller.limits.position_min = -0.5;
            ranged.controller.limits.position_max = 0.5;
            assert_eq!(softtouch_create(p, &ranged), SofttouchStatus::Ok);
            let r = cfg.controller.drive.gear_ratio;
            assert_eq!(softtouch_reset(p, 0.8 * r), SofttouchStatus::Ok);
            assert_eq!(
                softtouch_step(p, 0.8 * r, 0.0, 0.8, 0.0, &mut out),
                SofttouchStatus::Ok
            );
            assert_eq!((out.mode, out.hold), (2, 5));
            let mut inverted = cfg;
            inverted.controller.limits.position_min = 1.0;
            inverted.controller.limits.position_max = -1.0;
            assert_eq!(
                softtouch_create(p, &inverted),
                SofttouchStatus::ErrOutOfRange
            );
            inverted.controller.limits.position_max = f32::NAN;
            assert_eq!(
                softtouch_create(p, &inverted),
                SofttouchStatus::ErrNonFinite
            );
            let mut bad = cfg;
            bad.controller.drive.stiffness = f32::NAN;
            assert_eq!(softtouch_create(p, &bad), SofttouchStatus::ErrNonFinite);
            assert_eq!(softtouch_reset(p, 0.0), SofttouchStatus::ErrNotCreated);
            assert_eq!(
                softtouch_create(core::ptr::null_mut(), &cfg),
                SofttouchStatus::ErrNull
            );
        }
    }
}
