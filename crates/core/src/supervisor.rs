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
//!    input; the [`SafetyLimits`] move a joint to [`Mode::Hold`] (position control at a
//!    fixed angle, see the table) with a [`HoldReason`]. The contact origin `θ_0`
//!    is where the push-direction estimate first passed `onset_fraction |F_th|` (with
//!    hysteresis: the capture is dropped if it falls back under half that);
//! 5. runs each joint's speed loop with the dynamics feed-forward and clamps the current;
//!    a joint in force mode with [`ForceLaw::Adaptive`] runs the contact loop of
//!    [`crate::contact`] instead, which commands the current itself.
//!
//! # Mode transitions
//! | from | to | when |
//! |---|---|---|
//! | Position | Force | force joint, push-direction `τ̂_ext > |F_th|` |
//! | Position | Hold | `|τ̂_ext| > moving_torque` and no switch (backs off `backoff` past where the contact began), or a speed or position limit |
//! | Position | Position | with `transient_torque` set, the reference is rate-limited to [`Controller::max_approach_speed`] |
//! | Force | Hold | `|θ̂_L - θ_c| > force_travel` or no (low-passed) push for `contact_lost_time` (contact lost; holds there), more than `chatter_separations` separations in about `chatter_window` (chatter; backs off `backoff` past `θ_0`), `|τ̂_ext| > contact_torque` (backs off `backoff` past `θ_0`), or a speed or position limit |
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

use crate::contact::{ContactController, ContactLoopConfig, ContactTerms};
use crate::drive::JointDrive;
use crate::dynamics::ManipulatorModel;
use crate::error::{check_non_negative, check_positive, check_range, Error};
use crate::force::{ForceController, ForceGains, ForceSide, ForceTerms};
use crate::observer::{JointEstimate, JointObserver, ObserverConfig, ObserverDesign};
use crate::position::PositionGains;
use crate::speed_loop::{clamp, SpeedLoop, SpeedLoopGains, SpeedLoopTerms};
use crate::Real;

/// How the I-PD integrator starts at the switch (eq. 9-10).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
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

/// Which law runs a joint in force mode.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum ForceLaw {
    /// The paper's I-PD on the speed loop ([`crate::force`]), with the integrator start
    /// of [`IntegratorInit`] and the brake.
    #[default]
    IPd,
    /// The adaptive contact loop ([`crate::contact`]): torque-level force control whose
    /// gains follow an online estimate of the contact stiffness (beyond the paper).
    Adaptive,
}

/// The brake input (Fig. 12): `-g ω_FB` added to the I-PD output right after the touch,
/// fading linearly to zero over `duration`. `ω_FB` is the measured (observed) motor speed
/// for [`ForceSide::Motor`] and the observed load speed for [`ForceSide::Link`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct BrakeConfig<T> {
    /// How long the brake acts, s. 0 turns it off. Default 0.2 s.
    pub duration: T,
    /// `g`: gain on the measured speed. Default 1 (the paper's `-ω_FB`).
    pub gain: T,
}

/// Limits the supervisor enforces. Defaults in [`ControllerConfig::new`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "T: serde::Serialize",
        deserialize = "T: serde::Deserialize<'de> + Copy"
    ))
)]
pub struct SafetyLimits<T, const N: usize> {
    /// Largest plausible `|θ_M|`, rad (motor side). Default 1e4.
    pub motor_angle: T,
    /// Largest plausible `|I|` measured, as a multiple of the current limit. Default 2.
    pub current_factor: T,
    /// Largest plausible motor speed between two samples, rad/s (motor). Default 1000.
    pub motor_speed: T,
    /// Largest travel in force mode from the touch angle `θ_c` before the contact is
    /// declared lost and the joint holds, rad (link). Default 0.15.
    pub force_travel: T,
    /// How long the push-direction estimate, low-passed over `contact_filter`, may stay
    /// under `onset_fraction |F_th| / 2` in force mode before the contact counts as lost
    /// (the joint holds), s. The timer counts down (not to zero) while the push is back, so
    /// noise crossing the level does not restart it. Default 0.05.
    pub contact_lost_time: T,
    /// Time constant of the low-pass on the push estimate for the contact-lost check, s.
    /// Default 0.02.
    pub contact_filter: T,
    /// Separations in force mode (the push estimate falling from above the onset level
    /// to under half of it) that count as chatter: more than this many within about
    /// `chatter_window` holds the joint ([`HoldReason::Chatter`]). Default 10 (an impact on a
    /// stiff surface bounces a few times and stops; a touch that chatters separates tens
    /// of times a second).
    pub chatter_separations: T,
    /// The window of the chatter count, s: each separation counts 1 and the count decays
    /// as `exp(-t / chatter_window)`. Default 1.
    pub chatter_window: T,
    /// `|τ̂_ext|` above which a joint in force mode stops and backs off to its contact
    /// origin `θ_0` (holds there), N·m. Default 150 (7.5 |F_ref|: above the impact of the
    /// paper's approach on concrete, below that of an approach 4x too fast).
    pub contact_torque: T,
    /// `|τ̂_ext|` above which a joint in position mode stops and backs off to where the
    /// contact began (holds there), N·m: a collision while moving. Default 60.
    pub moving_torque: T,
    /// How far past the contact origin a joint backs off when a torque limit stops it, rad
    /// (link; away from the surface). The origin is taken where the estimate passed
    /// `onset_fraction |F_th|`, which lags the true contact, so it is already in the
    /// surface. Default 0.01.
    pub backoff: T,
    /// `|ω̂_L|` above which a joint stops (holds), rad/s. Default 2.
    pub link_speed: T,
    /// Lowest allowed `θ̂_L` per joint, rad; beyond it the joint holds at the limit.
    /// Default -10 (off; set the joint's range).
    #[cfg_attr(feature = "serde", serde(with = "crate::serde_array"))]
    pub position_min: [T; N],
    /// Highest allowed `θ̂_L` per joint, rad. Default 10 (off).
    #[cfg_attr(feature = "serde", serde(with = "crate::serde_array"))]
    pub position_max: [T; N],
    /// Largest speed reference out of the force controller and brake, rad/s (link side).
    /// Default 1.
    pub force_speed: T,
    /// Allowed transient (impact) torque per joint, N·m (in the spirit of ISO/TS 15066's
    /// transient contact): the position reference of the joint is rate-limited to
    /// [`Controller::max_approach_speed`] so that hitting a surface as stiff as
    /// `worst_case_stiffness` stays under it. Default infinity (off).
    #[cfg_attr(feature = "serde", serde(with = "crate::serde_array"))]
    pub transient_torque: [T; N],
    /// The stiffest surface a joint may meet, N·m/rad (joint space), for
    /// `transient_torque`. Default 1e6.
    #[cfg_attr(feature = "serde", serde(with = "crate::serde_array"))]
    pub worst_case_stiffness: [T; N],
}

/// Everything the controller is built from. Config only: no state.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
#[cfg_attr(
    feature = "serde",
    serde(bound(
        serialize = "T: serde::Serialize",
        deserialize = "T: serde::Deserialize<'de> + Copy"
    ))
)]
pub struct ControllerConfig<T, const N: usize> {
    /// Control period, s. Default 1e-3.
    pub dt: T,
    /// The joints' drive models.
    #[cfg_attr(feature = "serde", serde(with = "crate::serde_array"))]
    pub drives: [JointDrive<T>; N],
    /// Observer bandwidth (rad/s); `dt` is taken from above. Default 300.
    pub observer_bandwidth: f64,
    /// Speed-loop pole location `ω_s`, rad/s. Default 100 (all four closed-loop poles; with
    /// torsion feedback this damps the 10-30 Hz joint resonance). Accepted (checked by
    /// [`ControllerConfig::validate`], [`SPEED_BANDWIDTH_RANGE`]): at most `0.12/dt`, or
    /// `0.15/dt` with [`ControllerConfig::compensate_delay`]; above it the loop with one
    /// period of measurement delay is unstable and the estimate passes `F_th` in free
    /// space (measured on the bundled arm). Not checked: a lower limit (on the bundled arm
    /// the loop is unstable in free space at 50 rad/s and below, stable from 55 rad/s;
    /// the firmware's stiffer test arm is stable at 100 rad/s far below its resonance).
    pub speed_bandwidth: f64,
    /// Torsion state feedback in the speed loop (vibration suppression). Default true.
    pub speed_state_feedback: bool,
    /// Position (D-PD) gains. Default [`PositionGains::default`].
    pub position: PositionGains<T>,
    /// I-PD gains. Default Table II.
    pub force: ForceGains<T>,
    /// Side of the I-PD gains. Default [`ForceSide::Motor`].
    pub force_side: ForceSide,
    /// The force-mode law. Default [`ForceLaw::IPd`] (the paper's).
    pub force_law: ForceLaw,
    /// The adaptive contact loop (used with [`ForceLaw::Adaptive`]). Default
    /// [`ContactLoopConfig::default`].
    pub contact: ContactLoopConfig<T>,
    /// Which joints may switch to force control. Default none.
    #[cfg_attr(feature = "serde", serde(with = "crate::serde_array"))]
    pub force_joints: [bool; N],
    /// `F_ref` per joint, N·m. Default -20.
    #[cfg_attr(feature = "serde", serde(with = "crate::serde_array"))]
    pub force_ref: [T; N],
    /// `F_th` per joint, N·m, same sign as `F_ref`. Default -15.
    #[cfg_attr(feature = "serde", serde(with = "crate::serde_array"))]
    pub switch_threshold: [T; N],
    /// `θ_0` capture level as a fraction of `|F_th|`. Default 0.2.
    pub onset_fraction: T,
    /// Integrator initialisation at the switch. Default [`IntegratorInit::Compensated`].
    pub integrator_init: IntegratorInit,
    /// Brake input. Default 0.2 s, gain 1.
    pub brake: BrakeConfig<T>,
    /// Feed the dynamics `(H - J_Ln) dω̂_L/dt + b + c + f` forward. Default true.
    pub feedforward: bool,
    /// The measurement arrives one control period late (a drive that samples, then sends):
    /// the control then uses the observer's estimate predicted one period ahead with the
    /// current commanded over it ([`JointObserver::predicted`]), instead of the estimate at
    /// the measurement's time. Without it the state feedback acts on one-period-old
    /// torsion and speed, which leaves the loop unstable for a speed-loop bandwidth
    /// outside about 50-150 rad/s or an observer faster than about 400 rad/s. Default
    /// false (the paper's).
    pub compensate_delay: bool,
    /// Time constant of the low-pass on `ω̂_L` that the Coulomb friction model `f` of
    /// eq. 5 and the feed-forward are evaluated on, s; 0 evaluates it on `ω̂_L` itself
    /// (the paper's). In contact the link is all but still and `ω̂_L` is mostly noise,
    /// which the steep friction model turns into torque. Default 0.
    pub friction_speed_filter: T,
    /// Safety limits.
    pub limits: SafetyLimits<T, N>,
}

/// The highest speed-loop bandwidths [`ControllerConfig::validate`] accepts, as `ω_s·dt`:
/// `(without, with)` [`ControllerConfig::compensate_delay`].
pub const SPEED_BANDWIDTH_RANGE: (f64, f64) = (0.12, 0.15);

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
            force_law: ForceLaw::IPd,
            contact: ContactLoopConfig::default().cast(),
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
            friction_speed_filter: T::zero(),
            compensate_delay: false,
            limits: SafetyLimits {
                motor_angle: T::of(1e4),
                current_factor: T::of(2.0),
                motor_speed: T::of(1000.0),
                force_travel: T::of(0.15),
                contact_lost_time: T::of(0.05),
                contact_filter: T::of(0.02),
                chatter_separations: T::of(10.0),
                chatter_window: T::one(),
                contact_torque: T::of(150.0),
                moving_torque: T::of(60.0),
                backoff: T::of(0.01),
                link_speed: T::of(2.0),
                position_min: [T::of(-10.0); N],
                position_max: [T::of(10.0); N],
                force_speed: T::one(),
                transient_torque: [T::of(f64::INFINITY); N],
                worst_case_stiffness: [T::of(1e6); N],
            },
        }
    }

    /// The f64 designs [`Controller::new`] makes for this configuration: per joint, the
    /// observer ([`ObserverDesign::design`] at `observer_bandwidth` and `dt`) and the
    /// speed-loop gains ([`SpeedLoopGains::design`] at `speed_bandwidth`). Cast them to
    /// the controller's scalar for [`Controller::from_designs`].
    #[allow(clippy::type_complexity)]
    pub fn designs(&self) -> Result<([ObserverDesign<f64>; N], [SpeedLoopGains<f64>; N]), Error> {
        let ocfg = ObserverConfig {
            bandwidth: self.observer_bandwidth,
            dt: self.dt.to_f64(),
        };
        let zero = ObserverDesign {
            a_d: nalgebra::SMatrix::zeros(),
            b_d: SVector::zeros(),
            gain: SVector::zeros(),
        };
        let mut observers = [zero; N];
        let mut gains = [SpeedLoopGains {
            k_p: 0.0,
            k_i: 0.0,
            k_torsion: 0.0,
            k_torsion_rate: 0.0,
        }; N];
        for i in 0..N {
            let d = self.drives[i].cast::<f64>();
            observers[i] = ObserverDesign::design(&d, &ocfg)?;
            gains[i] = SpeedLoopGains::design(&d, self.speed_bandwidth, self.speed_state_feedback)?;
        }
        Ok((observers, gains))
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), Error> {
        check_range(self.dt.to_f64(), 1e-6, 0.1, "config.dt")?;
        for d in &self.drives {
            d.validate()?;
        }
        let (high, high_compensated) = SPEED_BANDWIDTH_RANGE;
        let high = if self.compensate_delay {
            high_compensated
        } else {
            high
        };
        check_range(
            self.speed_bandwidth,
            0.0,
            high / self.dt.to_f64(),
            "config.speed_bandwidth",
        )?;
        self.position.validate()?;
        self.force.validate()?;
        self.contact.validate()?;
        check_range(
            self.friction_speed_filter.to_f64(),
            0.0,
            10.0,
            "config.friction_speed_filter",
        )?;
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
        for (v, name) in [
            (self.limits.contact_torque, "config.limits.contact_torque"),
            (self.limits.moving_torque, "config.limits.moving_torque"),
            (self.limits.link_speed, "config.limits.link_speed"),
        ] {
            // infinity turns a limit off; NaN and non-positive values are errors
            let v = v.to_f64();
            if v.is_nan() || v <= 0.0 {
                return Err(Error::OutOfRange(name));
            }
        }
        for i in 0..N {
            let (lo, hi) = (
                self.limits.position_min[i].to_f64(),
                self.limits.position_max[i].to_f64(),
            );
            if lo.is_nan() || hi.is_nan() || lo >= hi {
                return Err(Error::OutOfRange("config.limits.position_min"));
            }
        }
        check_non_negative(self.limits.backoff.to_f64(), "config.limits.backoff")?;
        check_positive(
            self.limits.contact_lost_time.to_f64(),
            "config.limits.contact_lost_time",
        )?;
        check_range(
            self.limits.contact_filter.to_f64(),
            0.0,
            10.0,
            "config.limits.contact_filter",
        )?;
        check_range(
            self.limits.chatter_separations.to_f64(),
            0.0,
            1e6,
            "config.limits.chatter_separations",
        )?;
        check_positive(
            self.limits.chatter_window.to_f64(),
            "config.limits.chatter_window",
        )?;
        check_positive(
            self.limits.force_speed.to_f64(),
            "config.limits.force_speed",
        )?;
        for i in 0..N {
            let t = self.limits.transient_torque[i].to_f64();
            if t.is_nan() || t <= 0.0 {
                return Err(Error::OutOfRange("config.limits.transient_torque"));
            }
            check_positive(
                self.limits.worst_case_stiffness[i].to_f64(),
                "config.limits.worst_case_stiffness",
            )?;
        }
        Ok(())
    }
}

/// A joint's control mode. The discriminants are the log codes ([`Mode::code`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[repr(u8)]
pub enum Mode {
    /// D-PD position control (approach, or a joint that never touches).
    #[default]
    Position = 0,
    /// I-PD force control.
    Force = 1,
    /// Position control holding where the joint was when it left force control.
    Hold = 2,
    /// Torque off after a fault.
    Fault = 3,
}

impl Mode {
    /// Every mode, in code order.
    pub const ALL: [Mode; 4] = [Mode::Position, Mode::Force, Mode::Hold, Mode::Fault];

    /// A small integer for logs: 0 position, 1 force, 2 hold, 3 fault.
    pub fn code(self) -> u8 {
        self as u8
    }

    /// The mode of a log code, `None` for an unknown code.
    pub fn from_code(code: u8) -> Option<Mode> {
        Mode::ALL.into_iter().find(|m| m.code() == code)
    }

    /// The name used in logs and in Python: "position", "force", "hold", "fault".
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Position => "position",
            Mode::Force => "force",
            Mode::Hold => "hold",
            Mode::Fault => "fault",
        }
    }
}

impl core::fmt::Display for Mode {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Why a joint went to [`Mode::Hold`]. The discriminants are the log codes
/// ([`HoldReason::code`]; 0 in a log means not holding).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum HoldReason {
    /// Force mode travelled beyond [`SafetyLimits::force_travel`], or lost the push for
    /// [`SafetyLimits::contact_lost_time`]: the surface is gone.
    ContactLost = 1,
    /// Force mode estimate beyond [`SafetyLimits::contact_torque`]: backs off to `θ_0`.
    ContactTorque = 2,
    /// Position mode estimate beyond [`SafetyLimits::moving_torque`]: a collision; backs
    /// off to where the contact began.
    MovingTorque = 3,
    /// Load speed beyond [`SafetyLimits::link_speed`].
    Speed = 4,
    /// Load angle outside `[position_min, position_max]`.
    Position = 5,
    /// More than [`SafetyLimits::chatter_separations`] separations in force mode within
    /// about [`SafetyLimits::chatter_window`]: backs off to `θ_0`.
    Chatter = 6,
}

impl HoldReason {
    /// Every reason, in code order.
    pub const ALL: [HoldReason; 6] = [
        HoldReason::ContactLost,
        HoldReason::ContactTorque,
        HoldReason::MovingTorque,
        HoldReason::Speed,
        HoldReason::Position,
        HoldReason::Chatter,
    ];

    /// A small integer for logs: 1 contact lost, 2 contact torque, 3 moving torque,
    /// 4 speed, 5 position, 6 chatter (0 = not holding).
    pub fn code(self) -> u8 {
        self as u8
    }

    /// The reason of a log code, `None` for 0 (not holding) or an unknown code.
    pub fn from_code(code: u8) -> Option<HoldReason> {
        HoldReason::ALL.into_iter().find(|h| h.code() == code)
    }

    /// The name used in logs and in Python: "contact_lost", "contact_torque",
    /// "moving_torque", "speed", "position", "chatter".
    pub fn as_str(self) -> &'static str {
        match self {
            HoldReason::ContactLost => "contact_lost",
            HoldReason::ContactTorque => "contact_torque",
            HoldReason::MovingTorque => "moving_torque",
            HoldReason::Speed => "speed",
            HoldReason::Position => "position",
            HoldReason::Chatter => "chatter",
        }
    }
}

impl core::fmt::Display for HoldReason {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Why the controller faulted. `joint` is the joint index. [`Fault::code`] gives the
/// kind's log code (0 in a log means no fault).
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

impl Fault {
    /// The kind as a small integer for logs: 1 non-finite input, 2 implausible angle,
    /// 3 implausible current, 4 encoder jump, 5 non-finite reference, 6 non-finite output
    /// (0 = no fault).
    pub fn code(self) -> u8 {
        match self {
            Fault::NonFiniteInput { .. } => 1,
            Fault::ImplausibleAngle { .. } => 2,
            Fault::ImplausibleCurrent { .. } => 3,
            Fault::EncoderJump { .. } => 4,
            Fault::NonFiniteReference { .. } => 5,
            Fault::NonFiniteOutput { .. } => 6,
        }
    }

    /// The joint the fault was found on.
    pub fn joint(self) -> u8 {
        match self {
            Fault::NonFiniteInput { joint }
            | Fault::ImplausibleAngle { joint }
            | Fault::ImplausibleCurrent { joint }
            | Fault::EncoderJump { joint }
            | Fault::NonFiniteReference { joint }
            | Fault::NonFiniteOutput { joint } => joint,
        }
    }

    /// The kind's name used in logs and in Python: "non_finite_input",
    /// "implausible_angle", "implausible_current", "encoder_jump", "non_finite_reference",
    /// "non_finite_output".
    pub fn as_str(self) -> &'static str {
        Self::name_of_code(self.code()).unwrap_or("")
    }

    /// The kind's name of a log code ([`Fault::code`]), `None` for 0 or an unknown code.
    pub fn name_of_code(code: u8) -> Option<&'static str> {
        Some(match code {
            1 => "non_finite_input",
            2 => "implausible_angle",
            3 => "implausible_current",
            4 => "encoder_jump",
            5 => "non_finite_reference",
            6 => "non_finite_output",
            _ => return None,
        })
    }
}

impl core::fmt::Display for Fault {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let joint = self.joint();
        let what = match self {
            Fault::NonFiniteInput { .. } => "non-finite measurement",
            Fault::ImplausibleAngle { .. } => "implausible motor angle",
            Fault::ImplausibleCurrent { .. } => "implausible current",
            Fault::EncoderJump { .. } => "encoder jump",
            Fault::NonFiniteReference { .. } => "non-finite reference",
            Fault::NonFiniteOutput { .. } => "non-finite output",
        };
        write!(f, "joint {joint}: {what}")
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
    /// Adaptive contact-loop terms (zero unless in force mode with [`ForceLaw::Adaptive`]).
    pub contact: ContactTerms<T>,
    /// Brake input in the force side's speed unit.
    pub brake: T,
    /// `ω_ref` into the speed loop, rad/s (motor side).
    pub speed_ref: T,
    /// Speed-loop terms and the current command.
    pub speed: SpeedLoopTerms<T>,
    /// Why the joint holds (in [`Mode::Hold`]).
    pub hold: Option<HoldReason>,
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
    /// Motor-side angle `θ̂_M / R_g` at the onset, rad.
    onset_motor: T,
    touch_angle: T,
    brake_elapsed: T,
    hold_angle: T,
    hold: Option<HoldReason>,
    lost_for: T,
    /// The push estimate low-passed over `contact_filter`, N·m.
    push_filtered: T,
    /// True while the push is under the lost level after having been above the onset
    /// level (one separation in progress).
    separated: bool,
    /// The decaying separation count (chatter).
    chatter: T,
    /// The rate-limited position reference (transient-contact limit), rad.
    limited_ref: T,
    /// `limited_ref` holds a value (set at the first position-mode sample).
    limited_started: bool,
    last_motor_angle: T,
    last_speed_ref: T,
    /// The last current command's saturation, in push coordinates: +1 at the limit
    /// pushing, -1 at the limit pulling, 0 inside (adaptive contact loop anti-windup).
    push_saturation: T,
}

/// Per-joint products of configuration values that the step would otherwise compute
/// every sample (the same operations, so the same bits).
#[derive(Clone, Copy, Debug)]
struct JointConsts<T> {
    /// `current_factor × current_limit`, A: the largest plausible `|I|`.
    plausible_current: T,
    /// `onset_fraction × |F_th|`, N·m: the contact-onset level.
    onset_level: T,
    /// Half the onset level, N·m: under it the onset is dropped / the contact counts as lost.
    lost_level: T,
    /// Weight of a new sample in the push low-pass: `dt / (contact_filter + dt)`.
    push_weight: T,
    /// Decay of the chatter count per sample: `1 - dt / chatter_window`.
    chatter_decay: T,
    /// The transient-contact speed limit, rad/s (infinite: off).
    max_approach_speed: T,
    /// Motor-side speed per unit of the force side's speed: `R_g / scale`.
    to_motor: T,
    /// `force_speed × scale`: the limit of the I-PD and brake output (force side's unit).
    force_speed_limit: T,
}

/// The whole controller of an `N`-joint arm with manipulator model `M`.
#[derive(Clone, Debug)]
pub struct Controller<T, const N: usize, M> {
    cfg: ControllerConfig<T, N>,
    model: M,
    observers: [JointObserver<T>; N],
    speed: [SpeedLoop<T>; N],
    force: [ForceController<T>; N],
    contact: [ContactController<T>; N],
    joints: [JointState<T>; N],
    inertia_n: SVector<T, N>,
    /// Per-joint constants of the step, from `cfg` (see [`JointConsts`]).
    consts: [JointConsts<T>; N],
    /// `motor_speed × dt`, rad: the largest plausible encoder step.
    max_step: T,
    /// Weight of a new sample in the friction-speed low-pass: `dt / (τ + dt)`.
    friction_weight: T,
    /// The low-passed `ω̂_L` the friction model is evaluated on, rad/s.
    friction_speed: SVector<T, N>,
    /// The current commanded at the last sample, A (for [`ControllerConfig::compensate_delay`]).
    last_current: SVector<T, N>,
    fault: Option<Fault>,
    started: bool,
}

impl<T: Real, const N: usize, M: ManipulatorModel<T, N>> Controller<T, N, M> {
    /// Builds and validates the controller. Designs the observers and speed loops (f64,
    /// [`ControllerConfig::designs`]), casts them to `T` and calls
    /// [`Controller::from_designs`].
    pub fn new(cfg: ControllerConfig<T, N>, model: M) -> Result<Self, Error> {
        cfg.validate()?;
        let (observers, speed_gains) = cfg.designs()?;
        Self::from_designs(
            cfg,
            model,
            observers.map(|d| d.cast()),
            speed_gains.map(|g| g.cast()),
        )
    }

    /// Builds and validates the controller from designs made beforehand (on a host, or
    /// at build time) by [`ControllerConfig::designs`] for this `cfg`, cast to `T`.
    /// Links none of the f64 design code (matrix exponential, pole placement), which is
    /// most of a firmware's flash. `cfg` is validated as in [`Controller::new`], the
    /// designs only for finiteness and the speed-loop gains' signs: that they were made
    /// for these drives, this period and these bandwidths is the caller's promise.
    pub fn from_designs(
        cfg: ControllerConfig<T, N>,
        model: M,
        observers: [ObserverDesign<T>; N],
        speed_gains: [SpeedLoopGains<T>; N],
    ) -> Result<Self, Error> {
        cfg.validate()?;
        let w_limit = |d: &JointDrive<T>| -> T {
            let scale = match cfg.force_side {
                ForceSide::Motor => d.gear_ratio.to_f64(),
                ForceSide::Link => 1.0,
            };
            T::of(2.0 * cfg.limits.force_speed.to_f64() * scale)
        };
        let (Some(d0), Some(o0), Some(g0)) =
            (cfg.drives.first(), observers.first(), speed_gains.first())
        else {
            return Err(Error::OutOfRange("config.drives"));
        };
        let mut obs = [JointObserver::from_design(d0, o0)?; N];
        let mut speed = [SpeedLoop::new(d0, *g0, cfg.dt)?; N];
        let mut force = [ForceController::new(
            cfg.force,
            cfg.force_side,
            d0.gear_ratio,
            w_limit(d0),
            cfg.dt,
        )?; N];
        let torque_limit = |d: &JointDrive<T>| d.current_limit * d.torque_constant * d.gear_ratio;
        let mut contact = [ContactController::new(cfg.contact, d0, cfg.dt, torque_limit(d0))?; N];
        let mut inertia_n = SVector::<T, N>::zeros();
        for i in 0..N {
            let d = &cfg.drives[i];
            contact[i] = ContactController::new(cfg.contact, d, cfg.dt, torque_limit(d))?;
            obs[i] = JointObserver::from_design(d, &observers[i])?;
            speed[i] = SpeedLoop::new(d, speed_gains[i], cfg.dt)?;
            force[i] =
                ForceController::new(cfg.force, cfg.force_side, d.gear_ratio, w_limit(d), cfg.dt)?;
            inertia_n[i] = d.link_inertia;
        }
        let observers = obs;
        let mut consts = [JointConsts {
            plausible_current: T::zero(),
            onset_level: T::zero(),
            lost_level: T::zero(),
            push_weight: T::zero(),
            chatter_decay: T::zero(),
            max_approach_speed: T::zero(),
            to_motor: T::zero(),
            force_speed_limit: T::zero(),
        }; N];
        for i in 0..N {
            let d = &cfg.drives[i];
            let scale = force[i].scale();
            let onset_level = cfg.onset_fraction * cfg.switch_threshold[i].abs();
            consts[i] = JointConsts {
                plausible_current: cfg.limits.current_factor * d.current_limit,
                onset_level,
                lost_level: onset_level * T::of(0.5),
                push_weight: cfg.dt / (cfg.limits.contact_filter + cfg.dt),
                chatter_decay: T::one() - cfg.dt / cfg.limits.chatter_window.max(cfg.dt),
                max_approach_speed: Self::approach_speed_limit(&cfg, i),
                to_motor: d.gear_ratio / scale,
                force_speed_limit: cfg.limits.force_speed * scale,
            };
        }
        let max_step = cfg.limits.motor_speed * cfg.dt;
        let friction_weight = cfg.dt / (cfg.friction_speed_filter + cfg.dt);
        let js = JointState {
            mode: Mode::Position,
            onset: None,
            onset_motor: T::zero(),
            touch_angle: T::zero(),
            brake_elapsed: T::zero(),
            hold_angle: T::zero(),
            hold: None,
            lost_for: T::zero(),
            push_filtered: T::zero(),
            separated: false,
            chatter: T::zero(),
            limited_ref: T::zero(),
            limited_started: false,
            last_motor_angle: T::zero(),
            last_speed_ref: T::zero(),
            push_saturation: T::zero(),
        };
        Ok(Controller {
            cfg,
            model,
            observers,
            speed,
            force,
            contact,
            joints: [js; N],
            inertia_n,
            consts,
            max_step,
            friction_weight,
            friction_speed: SVector::zeros(),
            last_current: SVector::zeros(),
            fault: None,
            started: false,
        })
    }

    /// The transient-contact speed limit of joint `i`, rad/s (link side):
    /// `transient_torque / sqrt(K_w (J_L + J_M R_g²))`, the speed at which the kinetic
    /// energy of the link and the rotor, all stored in a surface of the worst-case
    /// stiffness `K_w`, gives the allowed torque (`½ J v² = τ² / 2 K_w`). Infinite when
    /// the limit is off; 0 for a joint out of range.
    pub fn max_approach_speed(&self, i: usize) -> T {
        self.consts
            .get(i)
            .map_or(T::zero(), |k| k.max_approach_speed)
    }

    fn approach_speed_limit(cfg: &ControllerConfig<T, N>, i: usize) -> T {
        let d = &cfg.drives[i];
        let lim = &cfg.limits;
        let j = d.link_inertia + d.rotor_inertia * d.gear_ratio * d.gear_ratio;
        lim.transient_torque[i] / (lim.worst_case_stiffness[i] * j).sqrt()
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
            let load = if static_load[i].is_finite() {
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
            j.hold = None;
            j.onset = None;
            j.brake_elapsed = T::zero();
            j.last_motor_angle = motor_angle[i];
            j.last_speed_ref = T::zero();
            j.push_saturation = T::zero();
            j.limited_started = false;
        }
        self.friction_speed = SVector::zeros();
        self.last_current = SVector::zeros();
        self.fault = None;
        self.started = true;
    }

    /// The measurement and reference checks: a fast pass that only proves them all
    /// good (every test below in one branch per joint; NaN fails each comparison),
    /// and [`Controller::find_fault`] for the fault to report otherwise.
    #[inline(always)]
    fn check(&self, meas: &Measurement<T, N>, reference: &Reference<T, N>) -> Option<Fault> {
        let lim = &self.cfg.limits;
        for i in 0..N {
            let (a, c) = (meas.motor_angle[i], meas.current[i]);
            let (p, v) = (reference.position[i], reference.velocity[i]);
            let ok = a.abs() <= lim.motor_angle
                && c.abs() <= self.consts[i].plausible_current
                && (!self.started || (a - self.joints[i].last_motor_angle).abs() <= self.max_step)
                && p.is_finite()
                && v.is_finite();
            if !ok {
                return self.find_fault(meas, reference);
            }
        }
        None
    }

    /// The first failed check (joint by joint, in the order of [`Fault`]'s docs), if any.
    #[inline(never)]
    #[cold]
    fn find_fault(&self, meas: &Measurement<T, N>, reference: &Reference<T, N>) -> Option<Fault> {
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
            if c.abs() > self.consts[i].plausible_current {
                return Some(Fault::ImplausibleCurrent { joint });
            }
            if self.started && (a - self.joints[i].last_motor_angle).abs() > self.max_step {
                return Some(Fault::EncoderJump { joint });
            }
        }
        None
    }

    /// Latches `fault` (if none is latched yet) and writes the fault output: zero
    /// current, every joint in [`Mode::Fault`] with its last estimate.
    fn fault_into(&mut self, fault: Fault, out: &mut StepOutput<T, N>) {
        if self.fault.is_none() {
            self.fault = Some(fault);
        }
        for (jt, obs) in out.joints.iter_mut().zip(self.observers.iter()) {
            *jt = JointTerms {
                mode: Mode::Fault,
                estimate: obs.estimate(),
                ..JointTerms::default()
            };
        }
        out.current = SVector::zeros();
        self.last_current = SVector::zeros();
        out.fault = self.fault;
    }

    /// One control sample. Never panics, never allocates; the current is always finite
    /// and within each drive's limit. Call [`Controller::reset`] once before the first step
    /// (otherwise the first sample resets at its own angles).
    ///
    /// A thin wrapper of [`Controller::step_into`], which writes the (large) output in
    /// place and is the faster call on a target.
    pub fn step(
        &mut self,
        meas: &Measurement<T, N>,
        reference: &Reference<T, N>,
    ) -> StepOutput<T, N> {
        let mut out = StepOutput {
            current: SVector::zeros(),
            joints: [JointTerms::default(); N],
            fault: None,
        };
        self.step_into(meas, reference, &mut out);
        out
    }

    /// [`Controller::step`] writing into `out` (every field of it, whatever it held):
    /// builds the output in place instead of returning it by value.
    pub fn step_into(
        &mut self,
        meas: &Measurement<T, N>,
        reference: &Reference<T, N>,
        out: &mut StepOutput<T, N>,
    ) {
        if let Some(f) = self.fault {
            return self.fault_into(f, out);
        }
        if let Some(f) = self.check(meas, reference) {
            return self.fault_into(f, out);
        }
        if !self.started {
            self.reset(&meas.motor_angle);
        }
        let mut q = SVector::<T, N>::zeros();
        let mut qd = SVector::<T, N>::zeros();
        let mut qdd = SVector::<T, N>::zeros();
        for i in 0..N {
            let e = self.observers[i].update(meas.motor_angle[i], meas.current[i]);
            let e = if self.cfg.compensate_delay {
                self.observers[i].predicted(self.last_current[i])
            } else {
                e
            };
            out.joints[i].estimate = e;
            q[i] = e.link_angle;
            qd[i] = e.link_speed;
            qdd[i] = e.link_accel;
            self.joints[i].last_motor_angle = meas.motor_angle[i];
        }
        // Eq. 5: τ̂_ext = τ̂_L - ((H - J_Ln) α̂ + b + c) - f, with one RNEA pass.
        let tau_model = self.model.inverse_dynamics(&q, &qd, &qdd);
        let coulomb = if self.cfg.friction_speed_filter > T::zero() {
            self.friction_speed += (qd - self.friction_speed) * self.friction_weight;
            self.model.coulomb_friction(&self.friction_speed)
        } else {
            self.model.coulomb_friction(&qd)
        };
        for i in 0..N {
            let jt = &mut out.joints[i];
            let e = jt.estimate;
            let coupling = tau_model[i] - self.inertia_n[i] * qdd[i];
            let tau_ext = e.load_torque - coupling - coulomb[i];
            jt.external_torque = tau_ext;
            let ff = if self.cfg.feedforward {
                coupling + coulomb[i]
            } else {
                T::zero()
            };
            let torsion_rate = e.torsion_rate;
            let (speed_ref, force_terms, brake) =
                self.mode_step(i, &e, torsion_rate, tau_ext, reference);
            jt.force = force_terms;
            jt.brake = brake;
            jt.speed_ref = speed_ref;
            jt.mode = self.joints[i].mode;
            jt.hold = self.joints[i].hold;
            let adaptive =
                self.cfg.force_law == ForceLaw::Adaptive && self.joints[i].mode == Mode::Force;
            let s = if adaptive {
                let (s, c) = self.contact_step(i, &e, tau_ext, ff);
                jt.contact = c;
                s
            } else {
                jt.contact = ContactTerms::default();
                self.speed[i].step(speed_ref, e.motor_speed, e.torsion, torsion_rate, ff)
            };
            jt.speed = s;
            if !s.current.is_finite() {
                return self.fault_into(Fault::NonFiniteOutput { joint: i as u8 }, out);
            }
            // The speed loop has clamped it to this drive's limit already.
            out.current[i] = s.current;
            self.last_current[i] = s.current;
            self.joints[i].last_speed_ref = speed_ref;
        }
        out.fault = None;
    }

    /// The adaptive contact loop of joint `i` in force mode ([`crate::contact`]): the
    /// current command (as speed-loop terms: the push in `proportional`, `integral` and
    /// the damping in `state_feedback`) and the contact terms. The speed loop is not run.
    fn contact_step(
        &mut self,
        i: usize,
        e: &JointEstimate<T>,
        tau_ext: T,
        ff: T,
    ) -> (SpeedLoopTerms<T>, ContactTerms<T>) {
        let cfg = &self.cfg;
        let d = &cfg.drives[i];
        let js = &mut self.joints[i];
        let c = &mut self.contact[i];
        // force_ref is non-zero for a force joint (validated)
        let sign = sign(cfg.force_ref[i]);
        let inv_gear = T::one() / d.gear_ratio;
        let y = c.displacement(sign, e.motor_angle * inv_gear);
        let v = sign * e.motor_speed * inv_gear;
        // how sure the contact is there: the push estimate over the onset level, in [0, 1]
        let k = &self.consts[i];
        let push = sign * tau_ext;
        let contact = if push >= k.onset_level {
            T::one()
        } else if push > T::zero() {
            push / k.onset_level
        } else {
            T::zero()
        };
        let terms = c.step(
            cfg.force_ref[i].abs(),
            sign * tau_ext,
            y,
            v,
            js.push_saturation,
            contact,
        );
        let torsion_rate = self.speed[i].gains().k_torsion_rate * e.torsion_rate;
        let u = ff + sign * terms.push + torsion_rate;
        let limit = d.current_limit;
        let raw = u * inv_gear / d.torque_constant;
        let current = clamp(raw, limit);
        let saturated = raw > limit || raw < -limit;
        js.push_saturation = if !saturated {
            T::zero()
        } else if sign * raw > T::zero() {
            T::one()
        } else {
            -T::one()
        };
        let s = SpeedLoopTerms {
            proportional: sign * terms.proportional,
            integral: sign * terms.integral,
            state_feedback: sign * terms.damping + torsion_rate,
            feedforward: ff,
            current,
            saturated,
        };
        (s, terms)
    }

    /// The mode logic and the outer (position or force) controller of joint `i`.
    /// Returns the motor-side speed reference, the I-PD terms and the brake input.
    fn mode_step(
        &mut self,
        i: usize,
        e: &JointEstimate<T>,
        torsion_rate: T,
        tau_ext: T,
        r: &Reference<T, N>,
    ) -> (T, ForceTerms<T>, T) {
        let cfg = &self.cfg;
        let d = &cfg.drives[i];
        let js = &mut self.joints[i];
        let fc = &mut self.force[i];
        let k = &self.consts[i];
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
        let lim = &cfg.limits;
        let hold = |js: &mut JointState<T>, reason: HoldReason, angle: T| {
            js.mode = Mode::Hold;
            js.hold = Some(reason);
            js.hold_angle = angle;
        };
        // Limits that stop any moving joint.
        if js.mode != Mode::Hold {
            let (lo, hi) = (lim.position_min[i], lim.position_max[i]);
            if e.link_speed.abs() > lim.link_speed {
                hold(js, HoldReason::Speed, e.link_angle);
            } else if e.link_angle < lo {
                hold(js, HoldReason::Position, lo);
            } else if e.link_angle > hi {
                hold(js, HoldReason::Position, hi);
            }
        }
        if js.mode == Mode::Position {
            let f_ref = cfg.force_ref[i];
            let threshold = cfg.switch_threshold[i].abs();
            let push = if f_ref < T::zero() { -tau_ext } else { tau_ext };
            // Where contact began: the push-direction estimate for a force joint, its
            // magnitude for the others (a collision either way).
            let onset_level = k.onset_level;
            let level = if cfg.force_joints[i] {
                push
            } else {
                tau_ext.abs()
            };
            if level > onset_level {
                if js.onset.is_none() {
                    js.onset = Some(e.link_angle);
                    js.onset_motor = e.motor_angle / d.gear_ratio;
                }
            } else if level < k.lost_level {
                js.onset = None;
            }
            if cfg.force_joints[i] && push > threshold {
                Self::start_force(cfg, js, fc, i, e, tau_ext);
                if cfg.force_law == ForceLaw::Adaptive {
                    let sign = sign(f_ref);
                    let onset_motor = if js.onset.is_some() {
                        js.onset_motor
                    } else {
                        e.motor_angle / d.gear_ratio
                    };
                    self.contact[i].start(
                        sign,
                        onset_motor,
                        onset_level,
                        e.motor_angle / d.gear_ratio,
                        push,
                    );
                    js.push_saturation = T::zero();
                }
            } else if tau_ext.abs() > lim.moving_torque {
                let back = js.onset.unwrap_or(e.link_angle) - lim.backoff * sign(tau_ext);
                hold(js, HoldReason::MovingTorque, back);
            } else {
                let (p, v) = Self::limited_reference(cfg.dt, k, js, r.position[i], r.velocity[i]);
                return (position_ref(p, v), ForceTerms::default(), T::zero());
            }
        }
        if js.mode == Mode::Force {
            let f_ref = cfg.force_ref[i];
            let push = if f_ref < T::zero() { -tau_ext } else { tau_ext };
            js.push_filtered += (push - js.push_filtered) * k.push_weight;
            if js.push_filtered < k.lost_level {
                js.lost_for += cfg.dt;
            } else if js.lost_for > T::zero() {
                js.lost_for -= cfg.dt;
            }
            // chatter: separations of the raw push, with hysteresis, in a decaying count
            js.chatter *= k.chatter_decay;
            if !js.separated && push < k.lost_level {
                js.separated = true;
                js.chatter += T::one();
            } else if js.separated && push > k.onset_level {
                js.separated = false;
            }
            if (e.link_angle - js.touch_angle).abs() > lim.force_travel
                || js.lost_for > lim.contact_lost_time
            {
                hold(js, HoldReason::ContactLost, e.link_angle);
            } else if js.chatter > lim.chatter_separations {
                let back = fc.theta0() - lim.backoff * sign(f_ref);
                hold(js, HoldReason::Chatter, back);
            } else if tau_ext.abs() > lim.contact_torque {
                let back = fc.theta0() - lim.backoff * sign(tau_ext);
                hold(js, HoldReason::ContactTorque, back);
            }
        }
        if js.mode == Mode::Hold {
            return (
                position_ref(js.hold_angle, T::zero()),
                ForceTerms::default(),
                T::zero(),
            );
        }
        if cfg.force_law == ForceLaw::Adaptive {
            // The contact loop commands the current itself (`contact_step`).
            return (T::zero(), ForceTerms::default(), T::zero());
        }
        Self::force_output(cfg, k, js, fc, i, e, tau_ext)
    }

    /// The position reference rate-limited to the transient-contact speed limit: the
    /// joint follows `position` at no more than `max_approach_speed` (rad, rad/s).
    #[inline]
    fn limited_reference(
        dt: T,
        k: &JointConsts<T>,
        js: &mut JointState<T>,
        position: T,
        velocity: T,
    ) -> (T, T) {
        let v_max = k.max_approach_speed;
        if !v_max.is_finite() {
            return (position, velocity);
        }
        if !js.limited_started {
            js.limited_ref = position;
            js.limited_started = true;
        }
        let step = v_max * dt;
        let gap = position - js.limited_ref;
        let moved = clamp(gap, step);
        js.limited_ref += moved;
        let v = if gap.abs() > step {
            moved / dt
        } else {
            clamp(velocity, v_max)
        };
        (js.limited_ref, v)
    }

    /// The switch to force control of joint `i` (eq. 9-10): contact origin, `θ_c`, the
    /// integrator's initial value, the brake's start.
    #[cold]
    #[inline(never)]
    fn start_force(
        cfg: &ControllerConfig<T, N>,
        js: &mut JointState<T>,
        fc: &mut ForceController<T>,
        i: usize,
        e: &JointEstimate<T>,
        tau_ext: T,
    ) {
        let d = &cfg.drives[i];
        let theta0 = js.onset.unwrap_or(e.link_angle);
        js.touch_angle = e.link_angle;
        fc.start(theta0, T::zero());
        let f_cmax = tau_ext;
        let compensation = fc.w_ffb(f_cmax) + fc.w_pfb(e.link_angle, e.link_speed);
        let to_side = fc.scale() / d.gear_ratio;
        let w_int = match cfg.integrator_init {
            IntegratorInit::Zero => T::zero(),
            IntegratorInit::Compensated => compensation,
            IntegratorInit::Bumpless => compensation + js.last_speed_ref * to_side,
        };
        fc.start(theta0, w_int);
        js.brake_elapsed = T::zero();
        js.lost_for = T::zero();
        js.push_filtered = if cfg.force_ref[i] < T::zero() {
            -tau_ext
        } else {
            tau_ext
        };
        js.separated = false;
        js.chatter = T::zero();
        js.mode = Mode::Force;
    }

    /// The I-PD and the brake of joint `i` in force mode: the motor-side speed
    /// reference, the I-PD terms and the brake input. (Out of line it costs the
    /// 3-joint step ~70 instructions more than it saves the 1-joint one: measured.)
    #[inline]
    fn force_output(
        cfg: &ControllerConfig<T, N>,
        k: &JointConsts<T>,
        js: &mut JointState<T>,
        fc: &mut ForceController<T>,
        i: usize,
        e: &JointEstimate<T>,
        tau_ext: T,
    ) -> (T, ForceTerms<T>, T) {
        let terms = fc.step(cfg.force_ref[i], tau_ext, e.link_angle, e.link_speed);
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
        let out = clamp(terms.output + brake, k.force_speed_limit);
        (out * k.to_motor, terms, brake)
    }
}

/// -1, 0 or 1.
fn sign<T: Real>(x: T) -> T {
    if x > T::zero() {
        T::one()
    } else if x < T::zero() {
        -T::one()
    } else {
        T::zero()
    }
}
