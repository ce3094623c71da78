//! The controller's configuration: [`ControllerConfig`] (the paper's defaults in
//! [`ControllerConfig::new`], every field checked by [`ControllerConfig::validate`]),
//! its parts ([`SafetyLimits`], [`BrakeConfig`], [`OnlineBias`]) and choices
//! ([`IntegratorInit`], [`ForceLaw`], [`Estimator`], [`FrictionCompensation`]).
//! Configuration only: no state.

use crate::contact::ContactLoopConfig;
use crate::drive::JointDrive;
use crate::error::{check_non_negative, check_positive, check_range, Error};
use crate::force::{ForceGains, ForceSide};
use crate::position::PositionGains;
use crate::Real;

#[cfg(doc)]
use super::{Controller, HoldReason};
#[cfg(doc)]
use crate::observer::JointObserver;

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
    #[cfg_attr(feature = "serde", serde(rename = "ipd"))]
    IPd,
    /// The adaptive contact loop ([`crate::contact`]): torque-level force control whose
    /// gains follow an online estimate of the contact stiffness (beyond the paper).
    Adaptive,
}

/// Which observer estimates the external (contact) torque `τ̂_ext` that the switch, the
/// force laws and the safety limits act on (`docs/observers.md`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum Estimator {
    /// The paper's reaction force observer (eq. 5, [`super::reaction_force`]): the joint
    /// observer's load disturbance minus the model torque at the observer's acceleration.
    #[default]
    Reaction,
    /// The generalized-momentum observer (De Luca et al.,
    /// [`super::MomentumObserver`]): first order with bandwidth
    /// [`ControllerConfig::momentum_bandwidth`], driven by the joint (spring) torque of the
    /// estimated torsion; no acceleration estimate.
    Momentum,
}

/// At which speed the Coulomb friction model `f` of eq. 5 is evaluated (the same `f` goes
/// into the momentum observer's joint torque and the dynamics feed-forward;
/// `docs/observers.md`). In steady contact the link is all but still and `ω̂_L` is mostly
/// noise, which the steep friction model (`f_c v / (|v| + v_s)`, slope `f_c / v_s` at rest)
/// turns into torque.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum FrictionCompensation {
    /// `f(ω̂_L)`, or `f` of `ω̂_L` low-passed over
    /// [`ControllerConfig::friction_speed_filter`] when that is positive: the paper's eq. 5.
    #[default]
    Estimate,
    /// `f` at the speed the controller asks of the link: the reference velocity (clamped
    /// to the transient-contact speed limit) while the joint is in position mode, 0 in
    /// force and hold mode (a still contact). No estimate noise at all; the estimate
    /// misreads the friction while the link is stopped by a surface before the switch.
    Reference,
    /// `f` at `ω̂_L` (low-passed over [`ControllerConfig::friction_speed_filter`] when that
    /// is positive) with a stiction band: the speed `v` enters as `v - clamp(v, ±band)`
    /// (`band` = [`ControllerConfig::friction_band`], rad/s), so `|v| <= band` gives no
    /// friction and the model is continuous.
    StictionBand,
}

/// The online bias of the external-torque estimate (issue 12, item 2): while the arm
/// moves in free space the true external torque is zero, so what the estimate reads is the
/// model's error (a payload picked up since the calibration, wrong masses). Each joint's
/// estimate is low-passed into a bias that is taken out of it (and out of the feedforward's
/// model terms), learning from the reset on no faster than `pose_gradient` allows, paused
/// while the estimate runs away from it by more than `deviation`, and frozen at contact
/// (`supervisor/bias.rs`, `docs/observers.md`).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct OnlineBias<T> {
    /// Learn and subtract the bias. Default false (the paper's methods).
    pub enabled: bool,
    /// Time constant of the bias low-pass, s (positive, at most 10). The bias lags a model
    /// error that changes with the pose by this long. Default 0.1.
    pub time_constant: T,
    /// Largest `|bias|` per joint, N·m (positive; infinity: no limit): how much of a real
    /// external torque the update could ever hide. Default 10.
    pub limit: T,
    /// `G`: the most a model error changes per radian of joint motion, N·m/rad (>= 0;
    /// infinity: no bound). After the warm-up the bias moves at most `G Σ_j |ω̂_L,j|`
    /// N·m/s, so a contact on a surface stiffer than `G` (its push rises at
    /// `K_en |ω_L|`) outruns it and trips the deviation gate. A gravity-type error
    /// `a cos q` has `|∂/∂q| <= a`, so the default is the default `limit` per radian: 10.
    pub pose_gradient: T,
    /// The deviation gate, N·m (positive; infinity: no gate): a joint pauses (and rolls
    /// back) while its low-passed estimate is further than this from its bias, since the
    /// estimate then moves faster than a model error may. Default 1 (about 1.5 x the
    /// largest gap seen in free space in the benchmark's approaches, a third of the
    /// default onset level).
    pub deviation: T,
}

impl<T: Real> OnlineBias<T> {
    /// Checks every field, naming the first bad one: `time_constant` in (0, 10] s,
    /// `limit` > 0, `pose_gradient` >= 0, `deviation` > 0 (the last three may be
    /// infinite).
    pub fn validate(&self) -> Result<(), Error> {
        check_range(
            self.time_constant,
            0.0,
            10.0,
            "config.online_bias.time_constant",
        )?;
        // In `T`, against zero: the same tests as in f64.
        if self.time_constant <= T::zero() {
            return Err(Error::OutOfRange("config.online_bias.time_constant"));
        }
        let limit = self.limit;
        if is_nan(limit) || limit <= T::zero() {
            return Err(Error::OutOfRange("config.online_bias.limit"));
        }
        let g = self.pose_gradient;
        if is_nan(g) {
            return Err(Error::NonFinite("config.online_bias.pose_gradient"));
        }
        if g < T::zero() {
            return Err(Error::OutOfRange("config.online_bias.pose_gradient"));
        }
        let d = self.deviation;
        if is_nan(d) {
            return Err(Error::NonFinite("config.online_bias.deviation"));
        }
        if d <= T::zero() {
            return Err(Error::OutOfRange("config.online_bias.deviation"));
        }
        Ok(())
    }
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
    /// The external-torque estimator. Default [`Estimator::Reaction`] (the paper's eq. 5).
    pub estimator: Estimator,
    /// `K_O`: the momentum observer's gain, rad/s (its one pole; used with
    /// [`Estimator::Momentum`]). Positive, finite, at most `10/dt`. Default 70 (the lag of
    /// eq. 5 at the switch level on the bundled arm, `docs/observers.md`).
    pub momentum_bandwidth: T,
    /// Safety limits.
    pub limits: SafetyLimits<T, N>,
    /// At which speed the friction model `f` is evaluated. Default
    /// [`FrictionCompensation::Estimate`] (the paper's eq. 5).
    pub friction_compensation: FrictionCompensation,
    /// Half-width of the stiction band of [`FrictionCompensation::StictionBand`], rad/s
    /// (link; finite, in [0, 1]). Default 0.02.
    pub friction_band: T,
    /// The online bias of the estimate. Default off.
    pub online_bias: OnlineBias<T>,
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
            estimator: Estimator::Reaction,
            momentum_bandwidth: T::of(70.0),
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
            friction_compensation: FrictionCompensation::Estimate,
            friction_band: T::of(0.02),
            online_bias: OnlineBias {
                enabled: false,
                time_constant: T::of(0.1),
                limit: T::of(10.0),
                pose_gradient: T::of(10.0),
                deviation: T::of(1.0),
            },
        }
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), Error> {
        check_range(self.dt, 1e-6, 0.1, "config.dt")?;
        for d in &self.drives {
            d.validate()?;
        }
        let (high, high_compensated) = SPEED_BANDWIDTH_RANGE;
        let high = if self.compensate_delay {
            high_compensated
        } else {
            high
        };
        // f64 design inputs: compared on their bits (no f64 soft-float on an f32 target)
        check_range_f64(
            self.observer_bandwidth,
            f64::from_bits(1), // the smallest positive f64: > 0
            f64::INFINITY,
            "config.observer_bandwidth",
        )?;
        check_range_f64(
            self.speed_bandwidth,
            0.0,
            high / self.dt.to_f64(),
            "config.speed_bandwidth",
        )?;
        self.position.validate()?;
        self.force.validate()?;
        self.contact.validate()?;
        check_range(
            self.friction_speed_filter,
            0.0,
            10.0,
            "config.friction_speed_filter",
        )?;
        for i in 0..N {
            let (fr, th) = (self.force_ref[i], self.switch_threshold[i]);
            if !fr.is_finite() {
                return Err(Error::NonFinite("config.force_ref"));
            }
            if !th.is_finite() {
                return Err(Error::NonFinite("config.switch_threshold"));
            }
            // the signs differ or one is zero (f64's `fr * th <= 0`, which cannot
            // underflow to zero for two finite f32 values, without the product)
            if self.force_joints[i] && (th == T::zero() || opposite_or_zero(fr, th)) {
                return Err(Error::OutOfRange("config.switch_threshold"));
            }
        }
        check_range(self.onset_fraction, 1e-3, 1.0, "config.onset_fraction")?;
        // K_O T up to 10: the discrete pole exp(-K_O T) is then below 5e-5 (any larger
        // gain is the unfiltered residual already)
        check_range(
            self.momentum_bandwidth,
            0.0,
            10.0 / self.dt.to_f64(),
            "config.momentum_bandwidth",
        )?;
        if self.momentum_bandwidth <= T::zero() {
            return Err(Error::OutOfRange("config.momentum_bandwidth"));
        }
        check_range(self.friction_band, 0.0, 1.0, "config.friction_band")?;
        self.online_bias.validate()?;
        check_non_negative(self.brake.duration, "config.brake.duration")?;
        check_non_negative(self.brake.gain, "config.brake.gain")?;
        check_positive(self.limits.motor_angle, "config.limits.motor_angle")?;
        check_range(
            self.limits.current_factor,
            1.0,
            100.0,
            "config.limits.current_factor",
        )?;
        check_positive(self.limits.motor_speed, "config.limits.motor_speed")?;
        check_positive(self.limits.force_travel, "config.limits.force_travel")?;
        for (v, name) in [
            (self.limits.contact_torque, "config.limits.contact_torque"),
            (self.limits.moving_torque, "config.limits.moving_torque"),
            (self.limits.link_speed, "config.limits.link_speed"),
        ] {
            // infinity turns a limit off; NaN and non-positive values are errors
            if is_nan(v) || v <= T::zero() {
                return Err(Error::OutOfRange(name));
            }
        }
        for i in 0..N {
            let (lo, hi) = (self.limits.position_min[i], self.limits.position_max[i]);
            if is_nan(lo) {
                return Err(Error::OutOfRange("config.limits.position_min"));
            }
            if is_nan(hi) {
                return Err(Error::OutOfRange("config.limits.position_max"));
            }
            // the window must be non-empty: position_min below position_max
            if lo >= hi {
                return Err(Error::OutOfRange("config.limits.position_min"));
            }
        }
        check_non_negative(self.limits.backoff, "config.limits.backoff")?;
        check_positive(
            self.limits.contact_lost_time,
            "config.limits.contact_lost_time",
        )?;
        check_range(
            self.limits.contact_filter,
            0.0,
            10.0,
            "config.limits.contact_filter",
        )?;
        check_range(
            self.limits.chatter_separations,
            0.0,
            1e6,
            "config.limits.chatter_separations",
        )?;
        check_positive(self.limits.chatter_window, "config.limits.chatter_window")?;
        check_positive(self.limits.force_speed, "config.limits.force_speed")?;
        for i in 0..N {
            let t = self.limits.transient_torque[i];
            if is_nan(t) || t <= T::zero() {
                return Err(Error::OutOfRange("config.limits.transient_torque"));
            }
            check_positive(
                self.limits.worst_case_stiffness[i],
                "config.limits.worst_case_stiffness",
            )?;
        }
        Ok(())
    }
}

/// `a b <= 0` as f64 computes it for `a`, `b` of `T`, both finite and `b` not zero,
/// without f64 arithmetic: the product in `T` where it is not zero; where it underflowed
/// to zero, f64's product of two f32 values cannot underflow (it is the signs'
/// test), and f64's own product did (zero: refused).
fn opposite_or_zero<T: Real>(a: T, b: T) -> bool {
    let p = a * b;
    if p != T::zero() {
        return p < T::zero();
    }
    // `T` narrower than f64 (f32): 2.2e-308 rounds to zero in it
    let narrow = T::of(f64::MIN_POSITIVE) == T::zero();
    a == T::zero() || !narrow || (a < T::zero()) != (b < T::zero())
}

/// `x` is NaN (`RealField` has no `is_nan`): NaN is the one value unordered with itself.
fn is_nan<T: Real>(x: T) -> bool {
    x.partial_cmp(&x).is_none()
}

/// [`check_range`] for an f64 value, with integer compares of the bits (an f32 target has
/// no f64 compare instruction: this links no soft-float): the same results as f64's
/// compares for every value. The bits of a non-NaN float, with -0.0 taken as +0.0 and the
/// negative values' bits inverted, are in the floats' order.
fn check_range_f64(value: f64, min: f64, max: f64, name: &'static str) -> Result<(), Error> {
    fn key(x: f64) -> u64 {
        let bits = x.to_bits();
        if bits << 1 == 0 {
            1 << 63 // either zero
        } else if bits >> 63 == 1 {
            !bits
        } else {
            bits | 1 << 63
        }
    }
    if (value.to_bits() >> 52) & 0x7ff == 0x7ff {
        Err(Error::NonFinite(name))
    } else if key(value) < key(min) || key(value) > key(max) {
        Err(Error::OutOfRange(name))
    } else {
        Ok(())
    }
}

#[cfg(test)]
mod exact_tests {
    extern crate std;

    use super::*;

    fn specials() -> std::vec::Vec<f64> {
        let mut v = std::vec![
            0.0,
            -0.0,
            f64::from_bits(1),
            -f64::from_bits(1),
            f64::MIN_POSITIVE,
            1e-300,
            1e-6,
            0.12,
            0.15,
            1.0,
            120.0,
            150.0,
            1e300,
            f64::MAX,
            f64::INFINITY,
            f64::NAN,
        ];
        let more: std::vec::Vec<f64> = v
            .iter()
            .flat_map(|&x| {
                [
                    -x,
                    f64::from_bits(x.to_bits() + 1),
                    f64::from_bits(x.to_bits().wrapping_sub(1)),
                ]
            })
            .collect();
        v.extend(more);
        v
    }

    /// The bits' compares are f64's compares.
    #[test]
    fn check_range_f64_is_check_range() {
        let values = specials();
        for &lo in &[0.0, f64::from_bits(1), 0.12, -1.0] {
            for &hi in &[150.0, 120.0, f64::INFINITY, 0.0] {
                for &v in &values {
                    assert_eq!(
                        check_range_f64(v, lo, hi, "x"),
                        check_range(v, lo, hi, "x"),
                        "{v:e} in [{lo:e}, {hi:e}]"
                    );
                }
            }
        }
    }

    /// `opposite_or_zero` on f32 is f64's product test of the f32 values, on f64 the
    /// product test itself.
    #[test]
    fn opposite_or_zero_is_the_product_test() {
        let values: std::vec::Vec<f64> = specials().into_iter().filter(|x| x.is_finite()).collect();
        for &a in &values {
            for &b in &values {
                if b == 0.0 {
                    continue;
                }
                assert_eq!(opposite_or_zero(a, b), a * b <= 0.0, "{a:e} {b:e}");
                let (a32, b32) = (a as f32, b as f32);
                if a32.is_finite() && b32.is_finite() && b32 != 0.0 {
                    let want = f64::from(a32) * f64::from(b32) <= 0.0;
                    assert_eq!(opposite_or_zero(a32, b32), want, "{a32:e} {b32:e}");
                }
            }
        }
        // tiny f32 values of one sign: their f32 product underflows, f64's does not
        assert!(!opposite_or_zero(1e-30f32, 1e-30f32));
        assert!(opposite_or_zero(1e-30f32, -1e-30f32));
        assert!(opposite_or_zero(1e-200f64, 1e-200f64));
    }
}
