//! The [`Controller`]: its per-joint state, construction ([`Controller::new`],
//! [`Controller::from_designs`]), [`Controller::reset`], the control step
//! ([`Controller::step_into`]) and per joint the mode logic and switching
//! ([`Controller::mode_step`], [`Controller::start_force`]), the I-PD with the brake
//! ([`Controller::force_output`]) and the adaptive contact loop
//! ([`Controller::contact_step`]). The input checks and the fault latch are in
//! [`super::checks`], the reaction force observer (eq. 5) in [`super::reaction`].

use nalgebra::SVector;

use super::{
    reaction_force, ControllerConfig, ControllerDesigns, EstimateBias, Estimator, Fault, ForceLaw,
    FrictionCompensation, HoldReason, IntegratorInit, JointTerms, Measurement, Mode,
    MomentumObserver, Reference, StepOutput,
};
use crate::contact::{
    torsion_rate_gain, torsion_rate_limit, ContactController, ContactPlant, ContactTerms,
};
use crate::drive::JointDrive;
use crate::dynamics::ManipulatorModel;
use crate::error::Error;
use crate::force::{ForceController, ForceSide, ForceTerms};
use crate::observer::{JointEstimate, JointObserver};
use crate::speed_loop::{clamp, SpeedLoop, SpeedLoopGains, SpeedLoopTerms};
use crate::Real;

/// Adaptive law: the approach speed after the contact onset, as a share of the
/// reference's (dimensionless).
pub const ONSET_SLOWDOWN: f64 = 0.5;
/// Adaptive law: the time over which the approach slows to [`ONSET_SLOWDOWN`] after the
/// contact onset, s.
pub const ONSET_RAMP: f64 = 0.03;
/// Adaptive law: from this time after the onset (s) the approach speeds up again, over
/// [`ONSET_RAMP`], to the reference's.
pub const ONSET_SLOW_UNTIL: f64 = 0.1;
/// Adaptive law: the time constant at which the travel the onset slowdown took back is made
/// up after it, s.
pub const ONSET_CATCH_UP: f64 = 0.1;

#[derive(Clone, Copy, Debug)]
pub(super) struct JointState<T> {
    mode: Mode,
    onset: Option<T>,
    /// Motor-side angle `θ̂_M / R_g` at the onset, rad.
    onset_motor: T,
    /// Adaptive law: the motor-side angle `θ̂_M / R_g` (rad) where the push last rose
    /// through [`crate::contact::SECANT_FRACTION`] `|F_th|` in position mode (the second
    /// point of the switch's stiffness secant), and the push there (N·m; 0 while the push
    /// is under that level).
    secant_motor: T,
    secant_push: T,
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
    /// Adaptive law: the position reference slowed after the contact onset, rad, and the
    /// time since the onset, s.
    slowed_ref: T,
    since_onset: T,
    pub(super) last_motor_angle: T,
    last_speed_ref: T,
    /// The last current command's saturation, in push coordinates: +1 at the limit
    /// pushing, -1 at the limit pulling, 0 inside (adaptive contact loop anti-windup).
    push_saturation: T,
}

/// Per-joint products of configuration values that the step would otherwise compute
/// every sample (the same operations, so the same bits).
#[derive(Clone, Copy, Debug)]
pub(super) struct JointConsts<T> {
    /// `current_factor × current_limit`, A: the largest plausible `|I|`.
    pub(super) plausible_current: T,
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
    /// The adaptive contact loop's torsion-rate gain before its per-sample bound, N·m·s/rad
    /// ([`crate::contact::torsion_rate_limit`] of the speed loop's `k_θ'`).
    contact_torsion_rate: T,
}

/// The whole controller of an `N`-joint arm with manipulator model `M`.
#[derive(Clone, Debug)]
pub struct Controller<T, const N: usize, M> {
    pub(super) cfg: ControllerConfig<T, N>,
    model: M,
    pub(super) observers: [JointObserver<T>; N],
    speed: [SpeedLoop<T>; N],
    force: [ForceController<T>; N],
    contact: [ContactController<T>; N],
    pub(super) joints: [JointState<T>; N],
    inertia_n: SVector<T, N>,
    /// Per-joint constants of the step, from `cfg` (see [`JointConsts`]).
    pub(super) consts: [JointConsts<T>; N],
    /// `motor_speed × dt`, rad: the largest plausible encoder step.
    pub(super) max_step: T,
    /// Weight of a new sample in the friction-speed low-pass: `dt / (τ + dt)`.
    friction_weight: T,
    /// The low-passed `ω̂_L` the friction model is evaluated on, rad/s.
    friction_speed: SVector<T, N>,
    /// `friction_speed_filter > 0` (the configuration's, tested once at construction).
    friction_filtered: bool,
    /// The generalized-momentum observer (run with [`Estimator::Momentum`]).
    momentum: MomentumObserver<T, N>,
    /// The online bias of the estimate (run with [`super::OnlineBias::enabled`]).
    bias: EstimateBias<T, N>,
    /// The current commanded at the last sample, A (for [`ControllerConfig::compensate_delay`]).
    pub(super) last_current: SVector<T, N>,
    pub(super) fault: Option<Fault>,
    pub(super) started: bool,
}

impl<T: Real, const N: usize, M: ManipulatorModel<T, N>> Controller<T, N, M> {
    /// Builds and validates the controller. Designs the observers and speed loops (f64,
    /// cast to `T`: [`ControllerConfig::designs`]) and calls [`Controller::from_designs`].
    pub fn new(cfg: ControllerConfig<T, N>, model: M) -> Result<Self, Error> {
        cfg.validate()?;
        let designs = cfg.designs()?;
        Self::from_designs(cfg, model, &designs)
    }

    /// Builds and validates the controller from designs made beforehand (on a host, or
    /// at build time) by [`ControllerConfig::designs`]. Links none of the f64 design code
    /// (matrix exponential, pole placement), which is most of a firmware's flash.
    ///
    /// Validates `cfg` as [`Controller::new`] does, and the designs' observers and
    /// speed-loop gains only as far as they can be checked on their own: finite, the
    /// observer's disturbance a random walk, the gains' signs. It does **not** check that
    /// they were made for this `cfg` (these drives, this period, these bandwidths; the
    /// momentum observer's weight is the designs' `momentum_weight`):
    /// neither [`ControllerDesigns::matches`] (the recorded design inputs) nor a fresh
    /// design (that is the code this constructor exists not to link). Call
    /// `designs.matches(&cfg)` first wherever the two come from different places; the
    /// design input fields of `designs` are not read here.
    pub fn from_designs(
        cfg: ControllerConfig<T, N>,
        model: M,
        designs: &ControllerDesigns<T, N>,
    ) -> Result<Self, Error> {
        cfg.validate()?;
        Self::from_validated_designs(cfg, model, designs)
    }

    /// [`Controller::from_designs`] without its first step, `cfg.validate()`: for a
    /// configuration that [`ControllerConfig::validate`] has accepted already, elsewhere
    /// (a firmware whose configuration is a build-time constant, validated by its build
    /// script on the host: `firmware/build.rs`). The rest is `from_designs`'s, the checks of
    /// the parts' constructors included (drives, gains, designs). The same controller as
    /// `from_designs` for every configuration that `validate` accepts; for one it refuses,
    /// a controller (or an error of a part) whose behaviour is not specified.
    pub fn from_validated_designs(
        cfg: ControllerConfig<T, N>,
        model: M,
        designs: &ControllerDesigns<T, N>,
    ) -> Result<Self, Error> {
        let (observers, speed_gains) = (&designs.observers, &designs.speed_gains);
        let w_limit =
            |d: &JointDrive<T>| twice_force_speed(cfg.limits.force_speed, cfg.force_side, d);
        let (Some(d0), Some(o0), Some(g0), Some(&c0)) = (
            cfg.drives.first(),
            observers.first(),
            speed_gains.first(),
            designs.speed_constants.first(),
        ) else {
            return Err(Error::OutOfRange("config.drives"));
        };
        let mut obs = [JointObserver::from_design(d0, o0)?; N];
        // the speed loops' and the bias's constants are designs (see `ControllerDesigns`)
        let speed_loop = |d: &JointDrive<T>, g: SpeedLoopGains<T>, (to_current, limit): (T, T)| {
            SpeedLoop::with_constants(d, g, cfg.dt, to_current, limit)
        };
        let mut speed = [speed_loop(d0, *g0, c0)?; N];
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
            speed[i] = speed_loop(d, speed_gains[i], designs.speed_constants[i])?;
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
            contact_torsion_rate: T::zero(),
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
                contact_torsion_rate: torsion_rate_limit(
                    speed[i].gains().k_torsion_rate,
                    &ContactPlant::of(d),
                    cfg.contact.bandwidth,
                ),
            };
        }
        let max_step = cfg.limits.motor_speed * cfg.dt;
        let friction_weight = cfg.dt / (cfg.friction_speed_filter + cfg.dt);
        // `MomentumObserver::new`'s checks are `validate`'s (momentum_bandwidth, dt), and
        // its weight is a design (no `exp` at construction)
        let momentum = MomentumObserver::with_weight(designs.momentum_weight, cfg.dt);
        let (warmup, period) = designs.bias_counts;
        let bias = EstimateBias::with_counts(&cfg.online_bias, cfg.dt, warmup, period)?;
        let js = JointState {
            mode: Mode::Position,
            onset: None,
            onset_motor: T::zero(),
            secant_motor: T::zero(),
            secant_push: T::zero(),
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
            slowed_ref: T::zero(),
            since_onset: T::zero(),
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
            friction_filtered: cfg.friction_speed_filter > T::zero(),
            momentum,
            bias,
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
            j.secant_push = T::zero();
            j.brake_elapsed = T::zero();
            j.last_motor_angle = motor_angle[i];
            j.last_speed_ref = T::zero();
            j.push_saturation = T::zero();
            j.limited_started = false;
        }
        self.friction_speed = SVector::zeros();
        self.momentum.reset();
        self.bias.reset();
        self.last_current = SVector::zeros();
        self.fault = None;
        self.started = true;
    }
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
        // Eq. 5 (`reaction_force`): f, and H α̂ + b + c with one RNEA pass (below).
        let coulomb = if self.cfg.friction_compensation != FrictionCompensation::Estimate {
            self.friction_other(&qd, reference)
        } else if self.friction_filtered {
            self.friction_speed += (qd - self.friction_speed) * self.friction_weight;
            self.model.coulomb_friction(&self.friction_speed)
        } else {
            self.model.coulomb_friction(&qd)
        };
        let bias = self.cfg.online_bias.enabled;
        // The momentum observer instead of eq. 5's estimate (out of line: the default
        // step pays only this branch).
        let momentum = self.cfg.estimator == Estimator::Momentum;
        let tau_model = if momentum {
            self.momentum_step(&q, &qd, &qdd, &coulomb, out)
        } else {
            self.model.inverse_dynamics(&q, &qd, &qdd)
        };
        for i in 0..N {
            let jt = &mut out.joints[i];
            let e = jt.estimate;
            let reaction = reaction_force(
                e.load_torque,
                tau_model[i],
                self.inertia_n[i],
                qdd[i],
                coulomb[i],
            );
            let coupling = reaction.coupling;
            let tau_ext = if momentum {
                self.momentum.estimate()[i]
            } else {
                reaction.external_torque
            };
            let tau_ext = if bias {
                self.bias.correct(i, tau_ext)
            } else {
                tau_ext
            };
            jt.external_torque = tau_ext;
            let ff = if self.cfg.feedforward {
                // the learnt bias is the model's error in free space: it corrects the
                // feedforward's model terms as it corrects the estimate
                if bias {
                    coupling + coulomb[i] + self.bias.bias()[i]
                } else {
                    coupling + coulomb[i]
                }
            } else {
                T::zero()
            };
            let torsion_rate = e.torsion_rate;
            let (speed_ref, force_terms, brake, adaptive) =
                self.mode_step(i, &e, torsion_rate, tau_ext, reference);
            jt.force = force_terms;
            jt.brake = brake;
            jt.speed_ref = speed_ref;
            jt.mode = self.joints[i].mode;
            jt.hold = self.joints[i].hold;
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
        if bias {
            self.bias_step(&qd);
        }
        out.fault = None;
    }

    /// The friction `f` of eq. 5 for [`FrictionCompensation::Reference`] and
    /// [`FrictionCompensation::StictionBand`] (out of line: the default step pays only the
    /// branch), N·m.
    #[inline(never)]
    fn friction_other(&mut self, qd: &SVector<T, N>, r: &Reference<T, N>) -> SVector<T, N> {
        let mut v = SVector::<T, N>::zeros();
        match self.cfg.friction_compensation {
            FrictionCompensation::Reference => {
                for i in 0..N {
                    if self.joints[i].mode == Mode::Position {
                        v[i] = clamp(r.velocity[i], self.consts[i].max_approach_speed);
                    }
                }
            }
            _ => {
                let speed = if self.cfg.friction_speed_filter > T::zero() {
                    self.friction_speed += (qd - self.friction_speed) * self.friction_weight;
                    self.friction_speed
                } else {
                    *qd
                };
                let band = self.cfg.friction_band;
                for i in 0..N {
                    v[i] = speed[i] - clamp(speed[i], band);
                }
            }
        }
        self.model.coulomb_friction(&v)
    }

    /// The online bias's sample ([`EstimateBias::update`]) after every joint's mode step:
    /// paused while a joint has a contact onset, frozen once one leaves position mode,
    /// bounded by the observed link speeds `qd` (rad/s).
    #[inline(never)]
    fn bias_step(&mut self, qd: &SVector<T, N>) {
        let contact = self.joints.iter().any(|j| j.onset.is_some());
        let left = self.joints.iter().any(|j| j.mode != Mode::Position);
        let speed = qd.iter().fold(T::zero(), |s, v| s + v.abs());
        self.bias.update(contact, left, speed);
    }

    /// The online bias of the estimate per joint (zero unless
    /// [`super::OnlineBias::enabled`]), N·m: `τ̂_ext` is the raw estimate less it.
    pub fn estimate_bias(&self) -> &SVector<T, N> {
        self.bias.bias()
    }

    /// The generalized-momentum observer's sample ([`MomentumObserver::update`]) with the
    /// joint torque on each link from its observer, `τ_J = τ̂_S - D_L ω̂_L - f`. Its model
    /// pass shares eq. 5's ([`ManipulatorModel::inverse_dynamics_pair`]), whose torque
    /// `H α̂ + b + c` at the observers' accelerations `qdd` it returns.
    #[inline(never)]
    fn momentum_step(
        &mut self,
        q: &SVector<T, N>,
        qd: &SVector<T, N>,
        qdd: &SVector<T, N>,
        coulomb: &SVector<T, N>,
        out: &StepOutput<T, N>,
    ) -> SVector<T, N> {
        let mut joint_torque = SVector::<T, N>::zeros();
        for i in 0..N {
            let e = &out.joints[i].estimate;
            joint_torque[i] =
                e.shaft_torque - self.cfg.drives[i].link_damping * e.link_speed - coulomb[i];
        }
        let accel = self.momentum.acceleration(qd);
        let [tau_model, momentum_torque] = self.model.inverse_dynamics_pair(q, qd, [qdd, &accel]);
        self.momentum
            .update_from_model(&momentum_torque, qd, &joint_torque);
        tau_model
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
        let k_c = torsion_rate_gain(k.contact_torsion_rate, terms.gains.damping);
        let torsion_rate = k_c * e.torsion_rate;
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
    /// Returns the motor-side speed reference, the I-PD terms, the brake input, and
    /// whether the adaptive contact loop commands the current (force mode under
    /// [`ForceLaw::Adaptive`]: [`Controller::contact_step`] instead of the speed loop).
    fn mode_step(
        &mut self,
        i: usize,
        e: &JointEstimate<T>,
        torsion_rate: T,
        tau_ext: T,
        r: &Reference<T, N>,
    ) -> (T, ForceTerms<T>, T, bool) {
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
            Mode::Hold
        };
        // `js.mode`, kept in a local as it changes (one dispatch per block)
        let mut mode = js.mode;
        // Limits that stop any moving joint.
        if mode != Mode::Hold {
            let (lo, hi) = (lim.position_min[i], lim.position_max[i]);
            if e.link_speed.abs() > lim.link_speed {
                mode = hold(js, HoldReason::Speed, e.link_angle);
            } else if e.link_angle < lo {
                mode = hold(js, HoldReason::Position, lo);
            } else if e.link_angle > hi {
                mode = hold(js, HoldReason::Position, hi);
            }
        }
        if mode == Mode::Position {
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
                let contact = &mut self.contact[i];
                let angles = (e.motor_angle, e.link_angle, e.link_speed);
                Self::switch_to_force(cfg, js, fc, contact, i, angles, tau_ext, push, onset_level);
                mode = Mode::Force;
            } else {
                if cfg.force_law == ForceLaw::Adaptive && cfg.force_joints[i] {
                    Self::secant_point(js, push, threshold, e.motor_angle / d.gear_ratio);
                }
                if tau_ext.abs() > lim.moving_torque {
                    let back = js.onset.unwrap_or(e.link_angle) - lim.backoff * sign(tau_ext);
                    mode = hold(js, HoldReason::MovingTorque, back);
                } else {
                    let (p, v) =
                        Self::limited_reference(cfg.dt, k, js, r.position[i], r.velocity[i]);
                    let (p, v) = if cfg.force_law == ForceLaw::Adaptive && cfg.force_joints[i] {
                        Self::onset_slowed(cfg.dt, js, p, v)
                    } else {
                        (p, v)
                    };
                    return (position_ref(p, v), ForceTerms::default(), T::zero(), false);
                }
            }
        }
        if mode == Mode::Force {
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
                mode = hold(js, HoldReason::ContactLost, e.link_angle);
            } else if js.chatter > lim.chatter_separations {
                let back = fc.theta0() - lim.backoff * sign(f_ref);
                mode = hold(js, HoldReason::Chatter, back);
            } else if tau_ext.abs() > lim.contact_torque {
                let back = fc.theta0() - lim.backoff * sign(tau_ext);
                mode = hold(js, HoldReason::ContactTorque, back);
            }
        }
        if mode == Mode::Hold {
            return (
                position_ref(js.hold_angle, T::zero()),
                ForceTerms::default(),
                T::zero(),
                false,
            );
        }
        // force mode (a joint is never in `Mode::Fault`)
        if cfg.force_law == ForceLaw::Adaptive {
            // The contact loop commands the current itself (`contact_step`).
            return (T::zero(), ForceTerms::default(), T::zero(), true);
        }
        let (speed_ref, terms, brake) = Self::force_output(cfg, k, js, fc, i, e, tau_ext);
        (speed_ref, terms, brake, false)
    }

    /// The switch of joint `i` to force mode (its push `push` over the threshold, N·m):
    /// [`Controller::start_force`], and for the adaptive law the secant's second point
    /// ([`Controller::secant_point`], as every position-mode sample does) and the contact
    /// loop's start. One out-of-line call: the switch's sample is the longest step.
    /// `(θ̂_M, θ̂_L, ω̂_L)` of the estimate by value (rad, rad, rad/s): the estimate's address
    /// is not taken, so the step keeps it in registers and writes it to the output directly.
    #[cold]
    #[inline(never)]
    #[allow(clippy::too_many_arguments)]
    fn switch_to_force(
        cfg: &ControllerConfig<T, N>,
        js: &mut JointState<T>,
        fc: &mut ForceController<T>,
        contact: &mut ContactController<T>,
        i: usize,
        (motor_angle, link_angle, link_speed): (T, T, T),
        tau_ext: T,
        push: T,
        onset_level: T,
    ) {
        let adaptive = cfg.force_law == ForceLaw::Adaptive;
        let motor = motor_angle / cfg.drives[i].gear_ratio;
        if adaptive && js.secant_push == T::zero() {
            // `secant_point` with `push` over the threshold, so over its fraction
            js.secant_motor = motor;
            js.secant_push = push;
        }
        Self::start_force(cfg, js, fc, i, link_angle, link_speed, tau_ext);
        if adaptive {
            let onset_motor = if js.onset.is_some() {
                js.onset_motor
            } else {
                motor
            };
            contact.start(
                sign(cfg.force_ref[i]),
                (onset_motor, onset_level),
                (js.secant_motor, js.secant_push),
                motor,
                push,
            );
            js.push_saturation = T::zero();
        }
    }

    /// Adaptive law, position mode: keeps the point (motor-side angle `motor`, rad; `push`,
    /// N·m) where the push last rose through `SECANT_FRACTION × threshold`.
    #[inline(never)]
    fn secant_point(js: &mut JointState<T>, push: T, threshold: T, motor: T) {
        if push < T::of(crate::contact::SECANT_FRACTION) * threshold {
            js.secant_push = T::zero();
        } else if js.secant_push == T::zero() {
            js.secant_motor = motor;
            js.secant_push = push;
        }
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

    /// Adaptive law: the position reference slowed after the contact onset, its speed
    /// scaled from 1 to [`ONSET_SLOWDOWN`] over [`ONSET_RAMP`] (rad, rad/s).
    #[inline]
    fn onset_slowed(dt: T, js: &mut JointState<T>, position: T, velocity: T) -> (T, T) {
        if js.onset.is_none() {
            js.slowed_ref = position;
            js.since_onset = T::zero();
            return (position, velocity);
        }
        js.since_onset += dt;
        let t = js.since_onset;
        let ramp_in = (t / T::of(ONSET_RAMP)).min(T::one());
        let ramp_out = ((t - T::of(ONSET_SLOW_UNTIL)) / T::of(ONSET_RAMP))
            .max(T::zero())
            .min(T::one());
        let scale = T::one() - T::of(1.0 - ONSET_SLOWDOWN) * ramp_in * (T::one() - ramp_out);
        // From the speed-up on, the travel the slowdown took back is made up at
        // 1/ONSET_CATCH_UP: an onset that stays marked without a contact (a biased estimate
        // in free space) must not leave the joint short of its reference.
        let lag = position - js.slowed_ref;
        let v = scale * velocity + lag * ramp_out / T::of(ONSET_CATCH_UP);
        js.slowed_ref += v * dt;
        (js.slowed_ref, v)
    }

    /// The switch to force control of joint `i` (eq. 9-10): contact origin, `θ_c`, the
    /// integrator's initial value, the brake's start; at the estimate's link angle and
    /// speed (rad, rad/s).
    #[inline(always)]
    fn start_force(
        cfg: &ControllerConfig<T, N>,
        js: &mut JointState<T>,
        fc: &mut ForceController<T>,
        i: usize,
        link_angle: T,
        link_speed: T,
        tau_ext: T,
    ) {
        let d = &cfg.drives[i];
        let theta0 = js.onset.unwrap_or(link_angle);
        js.touch_angle = link_angle;
        let f_cmax = tau_ext;
        // W_Pfb(θ_c) about the new origin θ_0 (eq. 10), which `start` stores below.
        let compensation = fc.w_ffb(f_cmax) + fc.w_pfb(theta0, link_angle, link_speed);
        let to_side = fc.scale() / d.gear_ratio;
        let w_int = match cfg.integrator_init {
            // the adaptive law never runs the I-PD (`force_output`), only reads its θ_0
            _ if cfg.force_law == ForceLaw::Adaptive => T::zero(),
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

/// `2 v_F R_g` (`side` Motor) or `2 v_F` (Link): the force loop's speed limit, in `T`. For
/// f32 the same bits as the f64 product rounded once to f32 (as computed before, and with
/// no f64 arithmetic): `2 v_F` is exact unless it overflows in f32, and then `v_F R_g` is
/// far from the subnormals, so doubling it after the rounding is exact too. For f64 the
/// same operations as before. Out of line: construction only.
#[inline(never)]
fn twice_force_speed<T: Real>(speed: T, side: ForceSide, drive: &JointDrive<T>) -> T {
    let twice = speed + speed;
    match side {
        ForceSide::Link => twice,
        ForceSide::Motor if twice.is_finite() => twice * drive.gear_ratio,
        // f64's own `2 v_F` overflowed: infinite, as before
        ForceSide::Motor if T::of(f64::MIN_POSITIVE) != T::zero() => twice,
        ForceSide::Motor => {
            let p = speed * drive.gear_ratio;
            p + p
        }
    }
}
