//! The hybrid supervisor: D-PD while approaching, I-PD in contact (Section III-B, IV).
//!
//! One [`Controller`] runs every joint of an arm. Each sample it
//! 1. checks the measurement (finite, plausible angle, current and encoder step) and
//!    enters [`Mode::Fault`] otherwise: the output is then zero current on every joint
//!    (torque off; the drive's holding brake must take the arm), latched until
//!    [`Controller::reset`]; a non-finite reference faults the same way;
//! 2. runs each joint's state and disturbance observer ([`crate::observer`]);
//! 3. runs the reaction force observer (eq. 5) with the manipulator model
//!    ([`ManipulatorModel`]): `τ̂_ext = τ̂_L - ((H(θ̂_L) - J_Ln) dω̂_L/dt + b + c) - f`;
//! 4. for each force joint, switches from [`Mode::Position`] to [`Mode::Force`] when
//!    the estimated torque in the push direction (the sign of `F_ref`) passes `|F_th|`,
//!    initialising the I-PD integrator as [`IntegratorInit`] says and starting the brake
//!    input; in force mode, a travel beyond `force_travel_limit` from the touch (contact
//!    lost) or an estimate beyond `contact_torque_limit` moves the joint to
//!    [`Mode::Hold`] (position control at the place it was). The contact origin `θ_0`
//!    is where the push-direction estimate first passed `onset_fraction |F_th|` (with
//!    hysteresis: the capture is dropped if it falls back under half that);
//! 5. runs each joint's speed loop with the dynamics feed-forward and clamps the current.
//!
//! # Mode transitions
//! | from | to | when |
//! |---|---|---|
//! | Position | Force | force joint, push-direction `τ̂_ext > |F_th|` |
//! | Force | Hold | `|θ̂_L - θ_c| > force_travel_limit`, or `|τ̂_ext| > contact_torque_limit` |
//! | any | Fault | non-finite or implausible measurement, or non-finite output |
//! | Fault, Hold | Position | [`Controller::reset`] only |
//!
//! # Integrator initialisation (eq. 9-10) and `F_cmax`
//! `F_cmax` is the estimate at the switching sample (the largest so far, since the
//! estimate has just crossed the threshold); the running maximum after the switch
//! cannot initialise an integrator that is already running. `θ_c` is the load angle at
//! the switching sample. With [`IntegratorInit::Compensated`] the integrator starts at
//! `W_Ffb(F_cmax) + W_Pfb(θ_c)` (the full `W_Pfb`, its small D term included), so that
//! `ω_ref = 0` exactly at the switch (eq. 9-10).

use nalgebra::SVector;

use crate::drive::JointDrive;
use crate::dynamics::ManipulatorModel;
use crate::error::{check_non_negative, check_positive, check_range, Error};
use crate::force::{ForceController, ForceGains, ForceSide, ForceTerms};
use crate::observer::{JointEstimate, JointObserver, ObserverConfig};
use crate::position::PositionGains;
use crate::speed_loop::{clamp, SpeedLoop, SpeedLoopGains, SpeedLoopTerms};
use crate::Real;

/// How the I-PD integrator starts at the switch (eq. 9-10).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum IntegratorInit {
    /// `W_int = 0`: the paper's baseline (Fig. 7-10), which rebounds.
    Zero,
    /// `W_int = W_Ffb(F_cmax) + W_Pfb(θ_c)`: `ω_ref = 0` at the switch (eq. 9-10, the proposal).
    #[default]
    Compensated,
    /// `W_int = W_Ffb + W_Pfb + ω_ref(previous sample)`: the speed reference is continuous
    /// across the switch (classic bumpless transfer; keeps the approach speed until the
    /// force terms take it out, so it is meant to be used with the brake).
    Bumpless,
}

/// The brake input (Fig. 12): `-g ω_FB` added to the I-PD output right after the touch,
/// fading linearly to zero over `duration`. `ω_FB` is the measured (observed) motor speed
/// for [`ForceSide::Motor`] and the observed load speed for [`ForceSide::Link`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BrakeConfig<T> {
    /// How long the brake acts, s. 0 turns it off. Default 0.2 s.
    pub duration: T,
    /// `g`: gain on the measured speed. Default 1 (the paper's `-ω_FB`).
    pub gain: T,
}

/// Limits the supervisor enforces. Defaults in [`ControllerConfig::new`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SafetyLimits<T> {
    /// Largest plausible `|θ_M|`, rad (motor side). Default 1e4.
    pub motor_angle: T,
    /// Largest plausible `|I|` measured, as a multiple of the current limit. Default 2.
    pub current_factor: T,
    /// Largest plausible motor speed between two samples, rad/s (motor). Default 1000.
    pub motor_speed: T,
    /// Largest travel in force mode from the touch angle `θ_c` before the contact is
    /// declared lost and the joint holds, rad (link). Default 0.15.
    pub force_travel: T,
    /// `|τ̂_ext|` above which a force joint stops (holds), N·m. Default infinity (off).
    pub contact_torque: T,
    /// Largest speed reference out of the force controller and brake, rad/s (link side).
    /// Default 1.
    pub force_speed: T,
}

/// Everything the controller is built from. Config only: no state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerConfig<T, const N: usize> {
    /// Control period, s. Default 1e-3.
    pub dt: T,
    /// The joints' drive models.
    pub drives: [JointDrive<T>; N],
    /// Observer bandwidth (rad/s); `dt` is taken from above. Default 300.
    pub observer_bandwidth: f64,
    /// Speed-loop pole location `ω_s`, rad/s. Default 100 (all four closed-loop poles; with
    /// torsion feedback this damps the 10-30 Hz joint resonance).
    pub speed_bandwidth: f64,
    /// Torsion state feedback in the speed loop (vibration suppression). Default true.
    pub speed_state_feedback: bool,
    /// Position (D-PD) gains. Default [`PositionGains::default`].
    pub position: PositionGains<T>,
    /// I-PD gains. Default Table II.
    pub force: ForceGains<T>,
    /// Side of the I-PD gains. Default [`ForceSide::Motor`].
    pub force_side: ForceSide,
    /// Which joints may switch to force control. Default none.
    pub force_joints: [bool; N],
    /// `F_ref` per joint, N·m. Default -20.
    pub force_ref: [T; N],
    /// `F_th` per joint, N·m, same sign as `F_ref`. Default -15.
    pub switch_threshold: [T; N],
    /// `θ_0` capture level as a fraction of `|F_th|`. Default 0.2.
    pub onset_fraction: T,
    /// Integrator initialisation at the switch. Default [`IntegratorInit::Compensated`].
    pub integrator_init: IntegratorInit,
    /// Brake input. Default 0.2 s, gain 1.
    pub brake: BrakeConfig<T>,
    /// Feed the dynamics `(H - J_Ln) dω̂_L/dt + b + c + f` forward. Default true.
    pub feedforward: bool,
    /// Safety limits.
    pub limits: SafetyLimits<T>,
}

impl<T: Real, const N: usize> ControllerConfig<T, N> {
    /// The paper's defaults (Table II) for these drives at period `dt`; no force joint.
    pub fn new(dt: T, drives: [JointDrive<T>; N]) -> Self {
        ControllerConfig {
            dt,
            drives,
            observer_bandwidth: 300.0,
            speed_bandwidth: 100.0,
            speed_state_feedback: true,
            position: PositionGains::default().cast(),
            force: ForceGains::default().cast(),
            force_side: ForceSide::Motor,
            force_joints: [false; N],
            force_ref: [T::of(-20.0); N],
            switch_threshold: [T::of(-15.0); N],
            onset_fraction: T::of(0.2),
            integrator_init: IntegratorInit::Compensated,
            brake: BrakeConfig {
                duration: T::of(0.2),
                gain: T::one(),
            },
            feedforward: true,
            limits: SafetyLimits {
                motor_angle: T::of(1e4),
                current_factor: T::of(2.0),
                motor_speed: T::of(1000.0),
                force_travel: T::of(0.15),
                contact_torque: T::of(f64::INFINITY),
                force_speed: T::one(),
            },
        }
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), Error> {
        check_range(self.dt.to_f64(), 1e-6, 0.1, "config.dt")?;
        for d in &self.drives {
            d.validate()?;
        }
        self.position.validate()?;
        self.force.validate()?;
        for i in 0..N {
            let (fr, th) = (
                self.force_ref[i].to_f64(),
                self.switch_threshold[i].to_f64(),
            );
            if !fr.is_finite() {
                return Err(Error::NonFinite("config.force_ref"));
            }
            if !th.is_finite() {
                return Err(Error::NonFinite("config.switch_threshold"));
            }
            if self.force_joints[i] && (th == 0.0 || fr * th <= 0.0) {
                return Err(Error::OutOfRange("config.switch_threshold"));
            }
        }
        check_range(
            self.onset_fraction.to_f64(),
            1e-3,
            1.0,
            "config.onset_fraction",
        )?;
        check_non_negative(self.brake.duration.to_f64(), "config.brake.duration")?;
        check_non_negative(self.brake.gain.to_f64(), "config.brake.gain")?;
        check_positive(
            self.limits.motor_angle.to_f64(),
            "config.limits.motor_angle",
        )?;
        check_range(
            self.limits.current_factor.to_f64(),
            1.0,
            100.0,
            "config.limits.current_factor",
        )?;
        check_positive(
            self.limits.motor_speed.to_f64(),
            "config.limits.motor_speed",
        )?;
        check_positive(
            self.limits.force_travel.to_f64(),
            "config.limits.force_travel",
        )?;
        let ct = self.limits.contact_torque.to_f64();
        if ct.is_nan() || ct <= 0.0 {
            return Err(Error::OutOfRange("config.limits.contact_torque"));
        }
        check_positive(
            self.limits.force_speed.to_f64(),
            "config.limits.force_speed",
        )?;
        Ok(())
    }
}

/// A joint's control mode.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Mode {
    /// D-PD position control (approach, or a joint that never touches).
    #[default]
    Position,
    /// I-PD force control.
    Force,
    /// Position control holding where the joint was when it left force control.
    Hold,
    /// Torque off after a fault.
    Fault,
}

impl Mode {
    /// A small integer for logs: 0 position, 1 force, 2 hold, 3 fault.
    pub fn code(self) -> u8 {
        self as u8
    }
}

/// Why the controller faulted. `joint` is the joint index.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fault {
    /// A measured angle or current was NaN or infinite.
    NonFiniteInput { joint: u8 },
    /// `|θ_M|` beyond [`SafetyLimits::motor_angle`].
    ImplausibleAngle { joint: u8 },
    /// `|I|` beyond `current_factor` times the current limit.
    ImplausibleCurrent { joint: u8 },
    /// The encoder moved faster than [`SafetyLimits::motor_speed`] allows in one sample.
    EncoderJump { joint: u8 },
    /// The position reference was NaN or infinite.
    NonFiniteReference { joint: u8 },
    /// A computed current was not finite (should never happen; guarded anyway).
    NonFiniteOutput { joint: u8 },
}

impl core::fmt::Display for Fault {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Fault::NonFiniteInput { joint } => write!(f, "joint {joint}: non-finite measurement"),
            Fault::ImplausibleAngle { joint } => {
                write!(f, "joint {joint}: implausible motor angle")
            }
            Fault::ImplausibleCurrent { joint } => write!(f, "joint {joint}: implausible current"),
            Fault::EncoderJump { joint } => write!(f, "joint {joint}: encoder jump"),
            Fault::NonFiniteReference { joint } => write!(f, "joint {joint}: non-finite reference"),
            Fault::NonFiniteOutput { joint } => write!(f, "joint {joint}: non-finite output"),
        }
    }
}

/// One sample's measurements.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measurement<T, const N: usize> {
    /// `θ_M`: encoder angles, rad (motor side).
    pub motor_angle: SVector<T, N>,
    /// `I`: measured motor currents, A.
    pub current: SVector<T, N>,
}

/// The position reference (used in position mode, and by joints that never touch).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reference<T, const N: usize> {
    /// `θ_ref`: link angles, rad.
    pub position: SVector<T, N>,
    /// `dθ_ref/dt`: link speeds, rad/s.
    pub velocity: SVector<T, N>,
}

/// What one joint's sample did (for logging). Speeds in rad/s, torques in N·m.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointTerms<T> {
    /// The joint's mode after this sample.
    pub mode: Mode,
    /// The observer's estimate.
    pub estimate: JointEstimate<T>,
    /// `τ̂_ext`: reaction force observer (eq. 5), N·m.
    pub external_torque: T,
    /// I-PD terms in the force side's speed unit (zero outside force mode).
    pub force: ForceTerms<T>,
    /// Brake input in the force side's speed unit.
    pub brake: T,
    /// `ω_ref` into the speed loop, rad/s (motor side).
    pub speed_ref: T,
    /// Speed-loop terms and the current command.
    pub speed: SpeedLoopTerms<T>,
}

/// One sample's output: the current command and the per-joint breakdown.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOutput<T, const N: usize> {
    /// Current commands, A: finite and within each drive's limit, always.
    pub current: SVector<T, N>,
    /// Per-joint breakdown.
    pub joints: [JointTerms<T>; N],
    /// The latched fault, if any.
    pub fault: Option<Fault>,
}

#[derive(Clone, Copy, Debug)]
struct JointState<T> {
    mode: Mode,
    onset: Option<T>,
    touch_angle: T,
    brake_elapsed: T,
    hold_angle: T,
    last_motor_angle: T,
    last_speed_ref: T,
}

/// The whole controller of an `N`-joint arm with manipulator model `M`.
#[derive(Clone, Debug)]
pub struct Controller<T, const N: usize, M> {
    cfg: ControllerConfig<T, N>,
    model: M,
    observers: [JointObserver<T>; N],
    speed: [SpeedLoop<T>; N],
    force: [ForceController<T>; N],
    joints: [JointState<T>; N],
    inertia_n: SVector<T, N>,
    fault: Option<Fault>,
    started: bool,
}

impl<T: Real, const N: usize, M: ManipulatorModel<T, N>> Controller<T, N, M> {
    /// Builds and validates the controller. Designs the observers and speed loops (f64).
    pub fn new(cfg: ControllerConfig<T, N>, model: M) -> Result<Self, Error> {
        cfg.validate()?;
        let ocfg = ObserverConfig {
            bandwidth: cfg.observer_bandwidth,
            dt: cfg.dt.to_f64(),
        };
        let mut observers = [JointObserver::new(&cfg.drives[0], &ocfg)?; N];
        let first_gains = SpeedLoopGains::design(
            &cfg.drives[0].cast(),
            cfg.speed_bandwidth,
            cfg.speed_state_feedback,
        )?;
        let mut speed = [SpeedLoop::new(&cfg.drives[0], first_gains.cast(), cfg.dt)?; N];
        let w_limit = |d: &JointDrive<T>| -> T {
            let scale = match cfg.force_side {
                ForceSide::Motor => d.gear_ratio.to_f64(),
                ForceSide::Link => 1.0,
            };
            T::of(2.0 * cfg.limits.force_speed.to_f64() * scale)
        };
        let d0 = &cfg.drives[0];
        let mut force = [ForceController::new(
            cfg.force,
            cfg.force_side,
            d0.gear_ratio,
            w_limit(d0),
            cfg.dt,
        )?; N];
        let mut inertia_n = SVector::<T, N>::zeros();
        for i in 0..N {
            let d = &cfg.drives[i];
            observers[i] = JointObserver::new(d, &ocfg)?;
            let g =
                SpeedLoopGains::design(&d.cast(), cfg.speed_bandwidth, cfg.speed_state_feedback)?;
            speed[i] = SpeedLoop::new(d, g.cast(), cfg.dt)?;
            force[i] =
                ForceController::new(cfg.force, cfg.force_side, d.gear_ratio, w_limit(d), cfg.dt)?;
            inertia_n[i] = d.link_inertia;
        }
        let js = JointState {
            mode: Mode::Position,
            onset: None,
            touch_angle: T::zero(),
            brake_elapsed: T::zero(),
            hold_angle: T::zero(),
            last_motor_angle: T::zero(),
            last_speed_ref: T::zero(),
        };
        Ok(Controller {
            cfg,
            model,
            observers,
            speed,
            force,
            joints: [js; N],
            inertia_n,
            fault: None,
            started: false,
        })
    }

    /// The configuration in use.
    pub fn config(&self) -> &ControllerConfig<T, N> {
        &self.cfg
    }

    /// The manipulator model in use.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// The latched fault, if any.
    pub fn fault(&self) -> Option<Fault> {
        self.fault
    }

    /// The joints' modes.
    pub fn modes(&self) -> [Mode; N] {
        let mut m = [Mode::Position; N];
        for (mi, j) in m.iter_mut().zip(self.joints.iter()) {
            *mi = if self.fault.is_some() {
                Mode::Fault
            } else {
                j.mode
            };
        }
        m
    }

    /// Starts (or restarts) at rest at the measured motor angles (rad, motor side): the
    /// observers assume the static load of the model's gravity at `θ_M / R_g`, the speed
    /// loops start holding it, every joint goes to position mode, and a fault is cleared.
    pub fn reset(&mut self, motor_angle: &SVector<T, N>) {
        let mut q = SVector::<T, N>::zeros();
        for i in 0..N {
            q[i] = motor_angle[i] / self.cfg.drives[i].gear_ratio;
        }
        let zero = SVector::<T, N>::zeros();
        let static_load = self.model.inverse_dynamics(&q, &zero, &zero);
        for i in 0..N {
            let load = if !crate::scalar::is_nan(static_load[i]) {
                static_load[i]
            } else {
                T::zero()
            };
            self.observers[i].reset(motor_angle[i], load);
            self.speed[i].reset();
            if !self.cfg.feedforward {
                self.speed[i].set_integral_term(load);
            }
            let j = &mut self.joints[i];
            j.mode = Mode::Position;
            j.onset = None;
            j.brake_elapsed = T::zero();
            j.last_motor_angle = motor_angle[i];
            j.last_speed_ref = T::zero();
        }
        self.fault = None;
        self.started = true;
    }

    fn check(&self, meas: &Measurement<T, N>, reference: &Reference<T, N>) -> Option<Fault> {
        let lim = &self.cfg.limits;
        for i in 0..N {
            let joint = i as u8;
            if !(reference.position[i].is_finite() && reference.velocity[i].is_finite()) {
                return Some(Fault::NonFiniteReference { joint });
            }
            let (a, c) = (meas.motor_angle[i], meas.current[i]);
            if !(a.is_finite() && c.is_finite()) {
                return Some(Fault::NonFiniteInput { joint });
            }
            if a.abs() > lim.motor_angle {
                return Some(Fault::ImplausibleAngle { joint });
            }
            if c.abs() > lim.current_factor * self.cfg.drives[i].current_limit {
                return Some(Fault::ImplausibleCurrent { joint });
            }
            if self.started
                && (a - self.joints[i].last_motor_angle).abs() > lim.motor_speed * self.cfg.dt
            {
                return Some(Fault::EncoderJump { joint });
            }
        }
        None
    }

    fn fault_output(&mut self, fault: Fault) -> StepOutput<T, N> {
        if self.fault.is_none() {
            self.fault = Some(fault);
        }
        let mut joints = [JointTerms::default(); N];
        for (i, jt) in joints.iter_mut().enumerate() {
            jt.mode = Mode::Fault;
            jt.estimate = self.observers[i].estimate();
        }
        StepOutput {
            current: SVector::zeros(),
            joints,
            fault: self.fault,
        }
    }

    /// One control sample. Never panics, never allocates; the current is always finite
    /// and within each drive's limit. Call [`Controller::reset`] once before the first step
    /// (otherwise the first sample resets at its own angles).
    pub fn step(
        &mut self,
        meas: &Measurement<T, N>,
        reference: &Reference<T, N>,
    ) -> StepOutput<T, N> {
        if let Some(f) = self.fault {
            return self.fault_output(f);
        }
        if let Some(f) = self.check(meas, reference) {
            return self.fault_output(f);
        }
        if !self.started {
            self.reset(&meas.motor_angle);
        }
        let mut joints = [JointTerms::default(); N];
        let mut q = SVector::<T, N>::zeros();
        let mut qd = SVector::<T, N>::zeros();
        let mut qdd = SVector::<T, N>::zeros();
        for i in 0..N {
            let e = self.observers[i].update(meas.motor_angle[i], meas.current[i]);
            joints[i].estimate = e;
            q[i] = e.link_angle;
            qd[i] = e.link_speed;
            qdd[i] = e.link_accel;
            self.joints[i].last_motor_angle = meas.motor_angle[i];
        }
        // Eq. 5: τ̂_ext = τ̂_L - ((H - J_Ln) α̂ + b + c) - f, with one RNEA pass.
        let tau_model = self.model.inverse_dynamics(&q, &qd, &qdd);
        let coulomb = self.model.coulomb_friction(&qd);
        let mut current = SVector::<T, N>::zeros();
        for i in 0..N {
            let e = joints[i].estimate;
            let coupling = tau_model[i] - self.inertia_n[i] * qdd[i];
            let tau_ext = e.load_torque - coupling - coulomb[i];
            joints[i].external_torque = tau_ext;
            let ff = if self.cfg.feedforward {
                coupling + coulomb[i]
            } else {
                T::zero()
            };
            let (speed_ref, force_terms, brake) = self.mode_step(i, &e, tau_ext, reference);
            joints[i].force = force_terms;
            joints[i].brake = brake;
            joints[i].speed_ref = speed_ref;
            joints[i].mode = self.joints[i].mode;
            let torsion_rate = e.motor_speed / self.cfg.drives[i].gear_ratio - e.link_speed;
            let s = self.speed[i].step(speed_ref, e.motor_speed, e.torsion, torsion_rate, ff);
            joints[i].speed = s;
            if !s.current.is_finite() {
                return self.fault_output(Fault::NonFiniteOutput { joint: i as u8 });
            }
            current[i] = clamp(s.current, self.cfg.drives[i].current_limit);
            self.joints[i].last_speed_ref = speed_ref;
        }
        StepOutput {
            current,
            joints,
            fault: None,
        }
    }

    /// The mode logic and the outer (position or force) controller of joint `i`.
    /// Returns the motor-side speed reference, the I-PD terms and the brake input.
    fn mode_step(
        &mut self,
        i: usize,
        e: &JointEstimate<T>,
        tau_ext: T,
        r: &Reference<T, N>,
    ) -> (T, ForceTerms<T>, T) {
        let cfg = &self.cfg;
        let d = &cfg.drives[i];
        let js = &mut self.joints[i];
        let fc = &mut self.force[i];
        let torsion_rate = e.motor_speed / d.gear_ratio - e.link_speed;
        let position_ref = |theta: T, omega: T| {
            cfg.position.speed_ref(
                d.gear_ratio,
                theta,
                omega,
                e.link_angle,
                e.motor_angle,
                torsion_rate,
            )
        };
        if !cfg.force_joints[i] {
            return (
                position_ref(r.position[i], r.velocity[i]),
                ForceTerms::default(),
                T::zero(),
            );
        }
        let f_ref = cfg.force_ref[i];
        let threshold = cfg.switch_threshold[i].abs();
        let push = if f_ref < T::zero() { -tau_ext } else { tau_ext };
        // Motor-side speed per unit of the force side's speed.
        let to_motor = d.gear_ratio / fc.scale();
        if js.mode == Mode::Position {
            let onset_level = cfg.onset_fraction * threshold;
            if push > onset_level {
                if js.onset.is_none() {
                    js.onset = Some(e.link_angle);
                }
            } else if push < onset_level * T::of(0.5) {
                js.onset = None;
            }
            if push > threshold {
                let theta0 = js.onset.unwrap_or(e.link_angle);
                js.touch_angle = e.link_angle;
                fc.start(theta0, T::zero());
                let f_cmax = tau_ext;
                let compensation = fc.w_ffb(f_cmax) + fc.w_pfb(e.link_angle, e.link_speed);
                let w_int = match cfg.integrator_init {
                    IntegratorInit::Zero => T::zero(),
                    IntegratorInit::Compensated => compensation,
                    IntegratorInit::Bumpless => compensation + js.last_speed_ref / to_motor,
                };
                fc.start(theta0, w_int);
                js.brake_elapsed = T::zero();
                js.mode = Mode::Force;
            } else {
                return (
                    position_ref(r.position[i], r.velocity[i]),
                    ForceTerms::default(),
                    T::zero(),
                );
            }
        }
        if js.mode == Mode::Force {
            let lost = (e.link_angle - js.touch_angle).abs() > cfg.limits.force_travel;
            let too_hard = tau_ext.abs() > cfg.limits.contact_torque;
            if lost || too_hard {
                js.mode = Mode::Hold;
                js.hold_angle = e.link_angle;
            }
        }
        if js.mode == Mode::Hold {
            return (
                position_ref(js.hold_angle, T::zero()),
                ForceTerms::default(),
                T::zero(),
            );
        }
        let terms = fc.step(f_ref, tau_ext, e.link_angle, e.link_speed);
        let brake = if js.brake_elapsed < cfg.brake.duration {
            let speed_fb = match cfg.force_side {
                ForceSide::Motor => e.motor_speed,
                ForceSide::Link => e.link_speed,
            };
            let fade = T::one() - js.brake_elapsed / cfg.brake.duration;
            js.brake_elapsed += cfg.dt;
            -cfg.brake.gain * speed_fb * fade
        } else {
            T::zero()
        };
        let limit = cfg.limits.force_speed * fc.scale();
        let out = clamp(terms.output + brake, limit);
        (out * to_motor, terms, brake)
    }
}
