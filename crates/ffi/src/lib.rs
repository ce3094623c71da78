//! `extern "C"` entry points for drive firmware written in C: one flexible joint, f32.
//!
//! The controller lives in storage the caller provides ([`SofttouchCtl`], a fixed-size,
//! 8-byte aligned opaque struct declared in `include/softtouch.h`), so nothing is
//! allocated. [`softtouch_config_default`] fills a [`SofttouchConfig`] with the core's
//! defaults (the example drive, Table II gains); [`softtouch_create`] validates it and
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
    Controller, ControllerConfig, Fault, IntegratorInit, Measurement, Mode, Reference,
};
use softtouch_core::{Error, JointDrive};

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

/// Drive parameters, main gains and thresholds (`softtouch_config_t`). SI units.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SofttouchConfig {
    /// Control period, s.
    pub dt: f32,
    /// `J_M`, kg·m² (motor side).
    pub rotor_inertia: f32,
    /// `D_M`, N·m·s/rad (motor side).
    pub motor_damping: f32,
    /// `R_g`, motor turns per link turn.
    pub gear_ratio: f32,
    /// `K_T`, N·m/A.
    pub torque_constant: f32,
    /// `K_S`, N·m/rad (link side).
    pub stiffness: f32,
    /// `D_S`, N·m·s/rad (link side).
    pub torsion_damping: f32,
    /// `J_Ln`, kg·m² (link side).
    pub link_inertia: f32,
    /// `D_L`, N·m·s/rad (link side).
    pub link_damping: f32,
    /// Current limit, A.
    pub current_limit: f32,
    /// Constant load (gravity) torque of the model, N·m (link side).
    pub load_torque: f32,
    /// Coulomb friction of the model, N·m, and its smoothing speed, rad/s.
    pub coulomb: f32,
    /// Smoothing speed of the Coulomb friction, rad/s.
    pub coulomb_speed: f32,
    /// Observer bandwidth, rad/s.
    pub observer_bandwidth: f32,
    /// Speed-loop pole location, rad/s.
    pub speed_bandwidth: f32,
    /// D-PD `K_pp` (1/s), `K_pd`, `F_pd`.
    pub k_pp: f32,
    /// D-PD torsion-rate gain.
    pub k_pd: f32,
    /// D-PD velocity feed-forward.
    pub f_pd: f32,
    /// I-PD `K_fsP1` (1/s).
    pub k_fsp1: f32,
    /// I-PD `K_fsD1`.
    pub k_fsd1: f32,
    /// I-PD `K_fs2`, rad/(N·m·s²).
    pub k_fs2: f32,
    /// I-PD `K_fs3`, rad/(N·m·s).
    pub k_fs3: f32,
    /// `F_ref`, N·m.
    pub force_ref: f32,
    /// `F_th`, N·m (same sign as `F_ref`).
    pub switch_threshold: f32,
    /// Brake duration, s (0: off).
    pub brake_duration: f32,
    /// Brake gain.
    pub brake_gain: f32,
    /// 1: the joint may switch to force control; 0: position control only.
    pub force_enabled: u8,
    /// Integrator initialisation: 0 zero, 1 compensated (eq. 9-10), 2 bumpless.
    pub integrator_init: u8,
    /// Lowest allowed estimated link angle, rad (link side): below it the joint holds at
    /// the limit (output `hold` = 5, position). Default -10 (set the joint's range;
    /// `-INFINITY` for none).
    pub position_min: f32,
    /// Highest allowed estimated link angle, rad. Default 10. Must be above
    /// `position_min`; NaN gives `SOFTTOUCH_ERR_NON_FINITE`.
    pub position_max: f32,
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

fn default_config() -> SofttouchConfig {
    let d = JointDrive::example();
    let c = ControllerConfig::<f32, 1>::new(1e-3, [d.cast()]);
    SofttouchConfig {
        dt: c.dt,
        rotor_inertia: d.rotor_inertia as f32,
        motor_damping: d.motor_damping as f32,
        gear_ratio: d.gear_ratio as f32,
        torque_constant: d.torque_constant as f32,
        stiffness: d.stiffness as f32,
        torsion_damping: d.torsion_damping as f32,
        link_inertia: d.link_inertia as f32,
        link_damping: d.link_damping as f32,
        current_limit: d.current_limit as f32,
        load_torque: 0.0,
        coulomb: 0.0,
        coulomb_speed: 0.01,
        observer_bandwidth: c.observer_bandwidth as f32,
        speed_bandwidth: c.speed_bandwidth as f32,
        k_pp: c.position.k_pp,
        k_pd: c.position.k_pd,
        f_pd: c.position.f_pd,
        k_fsp1: c.force.k_fsp1,
        k_fsd1: c.force.k_fsd1,
        k_fs2: c.force.k_fs2,
        k_fs3: c.force.k_fs3,
        force_ref: c.force_ref[0],
        switch_threshold: c.switch_threshold[0],
        brake_duration: c.brake.duration,
        brake_gain: c.brake.gain,
        force_enabled: 1,
        integrator_init: 1,
        position_min: c.limits.position_min[0],
        position_max: c.limits.position_max[0],
    }
}

fn build(c: &SofttouchConfig) -> Result<Ctl, SofttouchStatus> {
    let drive = JointDrive {
        rotor_inertia: c.rotor_inertia,
        motor_damping: c.motor_damping,
        gear_ratio: c.gear_ratio,
        torque_constant: c.torque_constant,
        stiffness: c.stiffness,
        torsion_damping: c.torsion_damping,
        link_inertia: c.link_inertia,
        link_damping: c.link_damping,
        current_limit: c.current_limit,
    };
    let mut cfg = ControllerConfig::<f32, 1>::new(c.dt, [drive]);
    if !(c.observer_bandwidth.is_finite() && c.speed_bandwidth.is_finite()) {
        return Err(SofttouchStatus::ErrNonFinite);
    }
    cfg.observer_bandwidth = c.observer_bandwidth as f64;
    cfg.speed_bandwidth = c.speed_bandwidth as f64;
    cfg.position.k_pp = c.k_pp;
    cfg.position.k_pd = c.k_pd;
    cfg.position.f_pd = c.f_pd;
    cfg.force.k_fsp1 = c.k_fsp1;
    cfg.force.k_fsd1 = c.k_fsd1;
    cfg.force.k_fs2 = c.k_fs2;
    cfg.force.k_fs3 = c.k_fs3;
    cfg.force_ref = [c.force_ref];
    cfg.switch_threshold = [c.switch_threshold];
    cfg.brake.duration = c.brake_duration;
    cfg.brake.gain = c.brake_gain;
    if c.position_min.is_nan() || c.position_max.is_nan() {
        return Err(SofttouchStatus::ErrNonFinite);
    }
    if c.position_min >= c.position_max {
        return Err(SofttouchStatus::ErrOutOfRange);
    }
    cfg.limits.position_min = [c.position_min];
    cfg.limits.position_max = [c.position_max];
    cfg.force_joints = match c.force_enabled {
        0 => [false],
        1 => [true],
        _ => return Err(SofttouchStatus::ErrOutOfRange),
    };
    cfg.integrator_init = match c.integrator_init {
        0 => IntegratorInit::Zero,
        1 => IntegratorInit::Compensated,
        2 => IntegratorInit::Bumpless,
        _ => return Err(SofttouchStatus::ErrOutOfRange),
    };
    let model = DecoupledJoints::new(
        SVector::from([c.link_inertia]),
        SVector::from([c.load_torque]),
        SVector::from([c.coulomb]),
        c.coulomb_speed,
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

/// Fills `*out` with the defaults (example drive, Table II gains, 1 kHz, force
/// control enabled with F_ref = -20 N·m, F_th = -15 N·m).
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
        fault: fault_code(s.fault),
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

fn fault_code(f: Option<Fault>) -> u8 {
    match f {
        None => 0,
        Some(Fault::NonFiniteInput { .. }) => 1,
        Some(Fault::ImplausibleAngle { .. }) => 2,
        Some(Fault::ImplausibleCurrent { .. }) => 3,
        Some(Fault::EncoderJump { .. }) => 4,
        Some(Fault::NonFiniteReference { .. }) => 5,
        Some(Fault::NonFiniteOutput { .. }) => 6,
    }
}

/// `sizeof(softtouch_ctl_t)` as this library was built (for a start-up check in C).
#[no_mangle]
pub extern "C" fn softtouch_ctl_size() -> usize {
    size_of::<SofttouchCtl>()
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
            ranged.position_min = -0.5;
            ranged.position_max = 0.5;
            assert_eq!(softtouch_create(p, &ranged), SofttouchStatus::Ok);
            let r = cfg.gear_ratio;
            assert_eq!(softtouch_reset(p, 0.8 * r), SofttouchStatus::Ok);
            assert_eq!(
                softtouch_step(p, 0.8 * r, 0.0, 0.8, 0.0, &mut out),
                SofttouchStatus::Ok
            );
            assert_eq!((out.mode, out.hold), (2, 5));
            let mut inverted = cfg;
            inverted.position_min = 1.0;
            inverted.position_max = -1.0;
            assert_eq!(
                softtouch_create(p, &inverted),
                SofttouchStatus::ErrOutOfRange
            );
            inverted.position_max = f32::NAN;
            assert_eq!(
                softtouch_create(p, &inverted),
                SofttouchStatus::ErrNonFinite
            );
            let mut bad = cfg;
            bad.stiffness = f32::NAN;
            assert_eq!(softtouch_create(p, &bad), SofttouchStatus::ErrNonFinite);
            assert_eq!(softtouch_reset(p, 0.0), SofttouchStatus::ErrNotCreated);
            assert_eq!(
                softtouch_create(core::ptr::null_mut(), &cfg),
                SofttouchStatus::ErrNull
            );
        }
    }
}
