//! Adaptive contact control (beyond the paper): a force loop designed on the loop the
//! joint really has, re-designed every sample from an online estimate of the contact
//! stiffness.
//!
//! # Why not the I-PD on the speed loop
//! The paper's I-PD ([`crate::force`]) commands a speed; in contact the speed loop's
//! integrator sits in series with the surface and leaves a slow, lightly damped pole
//! pair, and the I-PD's own slow pole moves with `K_en`: the same gains take 6 s on a
//! stiff surface and longer still on a soft one. This law commands the torque directly
//! (the speed loop's integrator is not in the loop while it runs), so nothing in the
//! cascade can leave a slow pole, and its three gains are placed from the estimated
//! stiffness so the loop keeps its bandwidth on any surface.
//!
//! # The law (push coordinates)
//! With `s = sign(F_ref)`, the push `p̂ = s τ̂_ext` (N·m, positive while pushing), the
//! motor's displacement into the surface `y = s (θ_M/R_g - θ_M,onset/R_g)` (rad, link
//! side) and its speed `v = s ω̂_M / R_g` (rad/s):
//!
//! `u = τ_ff + s (p_ref + k_P (p_ref - p̂) + z - b v) + k_c dθ̂_S/dt`, `dz/dt = k_I (p_ref - p̂)`,
//!
//! `u` the link-side torque of the joint's motor (N·m), `τ_ff` the dynamics feed-forward
//! and `k_c` the share of the speed loop's torsion-rate gain `k_θ'` the contact loop keeps
//! ([`torsion_rate_gain`]: `k_θ'` clamped to `[0, 0.6 min(b, 3 ω_f J_M R_g²)]`; where it is
//! positive it damps the torsion mode, where it is not `k_c = 0`).
//! In statics `u = τ_ff + τ_ext`, so `p = p_ref` needs no integral at all with an exact
//! model; `z` removes what the model misses.
//!
//! # The design (reduced contact model)
//! Seen from the motor, the contact is the joint spring `K_S` in series with the surface
//! `K_en`: `K = K_S K_en / (K_S + K_en)`, moved by `J = J_M R_g² + J_L (1 - K/K_S)²` (the
//! link's share of the motion). With `p = K y` the loop is
//! `J s³ + b s² + K (1 + k_P) s + k_I K = 0`, and
//!
//! `b = 3 ω_f J`, `k_P = 3 ω_f² J / K - 1`, `k_I = ε ω_f³ J / K`, `ε` = [`INTEGRAL_SHARE`],
//!
//! make it `(s/ω_f + 1)³ = 1 - ε` (with `ε = 1` all three poles at `-ω_f`). With
//! `ε = 0.1` the poles are a fast pair at `-1.48 ω_f ± 0.84j ω_f`
//! (`-44.5 ± 25.1j` rad/s at the default 30 rad/s) and the integral's slow pole at
//! `-ω_f (1 - (1 - ε)^⅓) = -0.035 ω_f` (-1.04 rad/s). The reference reaches the force
//! through the zero of `(1 + k_P) s + k_I` at `-ε ω_f / 3` (-1.0 rad/s), which all but
//! cancels that pole: it carries 3.7 % of a reference step, inside the 5 % band. What
//! the slow pole does show in is the rejection of slow disturbances (the other joints
//! giving way under the contact, friction), where a full-share integral (`ε = 1`) hunts
//! against the link's Coulomb friction: see [`INTEGRAL_SHARE`].
//!
//! If the stiffness used is off by a factor `r` (`K̂ = r K`) the loop becomes
//! `s³ + 3ω s² + (3/r) ω² s + ε ω³/r`, stable by Routh (`3 · 3/r > ε/r`) for every
//! `r > 0` in this reduced model; what bounds it on the arm is the estimate's lag and the
//! period: a stiffness estimate 3x off in either direction is checked safe. [`crate::predict::predict_touch`] checks the law on the full model
//! (two inertias, surface damping, sampling and the one-sample delay).
//!
//! # The stiffness estimate
//! At the switch the secant from the contact onset (where the estimate passed
//! `onset_fraction |F_th|`) to the switch: `K̂ = (p_c - p_onset) / (y_c - y_onset)`,
//! measured with the motor encoder (no observer in the displacement). Then, in contact,
//! a new secant from the last anchor whenever the force or the displacement has moved
//! enough to measure one (`|Δp|` or `K̂ |Δy|` above `estimate_step`), blended in the
//! log domain with weight `estimate_weight`. It follows a surface that crushes or
//! stiffens, and freezes while nothing moves (no excitation, no drift). Clamped to
//! `[min_stiffness, K_S)`.

use crate::drive::JointDrive;

/// The integral acts on force errors within this fraction of `|p_ref|` only (it is
/// frozen outside it). The integral is there for what the model misses (friction,
/// inertia errors: a few N·m); the impact's transient, far outside, would wind it up, and
/// on a stiff surface the loop's static gain from `z` to the force, `1/(1 + k_P)`, is
/// large (4 at 1e4-1e5 N·m/rad on the bundled arm), so a wound-up `z` holds the force far
/// under `F_ref` for a few hundred milliseconds after the impact.
pub const INTEGRAL_BAND: f64 = 0.25;

/// `ε`: the integral gain's share of the triple-pole placement, `k_I = ε ω_f³ J / K`
/// (module docs, "The design"). With the full share (1) the integral, whose static gain
/// to the force is `1/(1 + k_P)` (5 at 1e4 N·m/rad), hunts against the link's Coulomb
/// friction: a swing of about ±1.5 N·m with a period of 0.3-1 s after the impact on
/// 1e4-1e5 N·m/rad, at the 5 % band's edge, so the settling time jumped with the sensor
/// noise (0.17-0.38 s at 1e4, 0.25 rad/s over three seeds; 0.61-0.69 s at 1 rad/s). A
/// tenth removes the swing (the force then comes in from one side, at the pace of the
/// other joints' position loops, which the contact loads too) and leaves a slow pole that
/// the reference's zero all but cancels.
pub const INTEGRAL_SHARE: f64 = 0.1;

/// The switch's stiffness secant also runs from where the push estimate rose through this
/// fraction of `|F_th|` (besides the contact onset, at `onset_fraction |F_th|`). A model
/// error biases the free-space estimate: past the onset level (3 N·m by default; 7 N·m with
/// the controller's link masses 30 % heavy) the onset is marked during the approach, long
/// before the contact, and its secant comes out orders of magnitude too soft (the
/// 10 N·m/rad floor on concrete), where the loop designed on it is unstable. Too stiff is
/// the safe side (a slower loop: the reduced loop is stable for every `r > 0`, module docs);
/// the stiffer secant is taken only where the two disagree by [`SECANT_DISAGREEMENT`].
pub const SECANT_FRACTION: f64 = 0.5;

/// The secant from [`SECANT_FRACTION`] replaces the onset's only where it is this many
/// times stiffer: a stale onset, not the estimate's lag (which makes the two differ by
/// less on a clean approach).
pub const SECANT_DISAGREEMENT: f64 = 3.0;
use crate::error::{check_positive, check_range, Error};
use crate::Real;

/// `k_c`'s bound as a share of the contact loop's damping: see [`torsion_rate_gain`].
/// Chosen from a sweep over link inertias (`docs/adaptive.md`, "The torsion-rate gain in
/// contact"), not derived.
pub const TORSION_RATE_SHARE: f64 = 0.6;

/// `k_c`, the torsion-rate gain the contact loop keeps from the speed loop's `k_θ'`
/// (N·m·s/rad, link side), in two halves:
/// [`torsion_rate_limit`] clamps `k_θ'` to `[0, TORSION_RATE_SHARE · 3 ω_f J_M R_g²]` once,
/// at construction, and this function takes that `limited` value and the sample's contact
/// damping `b` ([`ContactGains::damping`], N·m·s/rad) and returns
/// `min(limited, TORSION_RATE_SHARE · b)`. Together:
/// `k_c = clamp(k_θ', 0, TORSION_RATE_SHARE · min(b, 3 ω_f J_M R_g²))`, where
/// `3 ω_f J_M R_g²` is the least `b` the placement gives at full bandwidth (as the contact
/// stiffness tends to `K_S`). Pass it `k_θ'` itself and a negative `k_θ'` comes back
/// unchanged: call [`torsion_rate_limit`] first.
///
/// The speed loop's pole placement ([`crate::speed_loop::SpeedLoopGains::design`]) writes
/// its link-speed feedback `-k_l ω_L` as `-k_l v + k_l dθ_S/dt`, so `k_θ' = k_l`, placed for
/// free space; the contact loop's design has no term for it.
///
/// - **Negative** (the placement asks for it on some joints: -634 N·m·s/rad for the example
///   drive with `J_L` = 0.917 kg·m², -0.8 with `J_L` = 2), it feeds the link's speed back
///   into the push. In contact the observer's `ω̂_L` is wrong through the impact (its model
///   has no surface until `τ̂_ext` catches up, 20-30 ms), and the gain turns the error into
///   a push that rises while the surface loads and falls while it unloads, as large as the
///   damping `b v` and of the other sign: the firmware's 3-DOF yaw bounced off a
///   1e4 N·m/rad wall and held on `ContactLost`. Dropped: `k_c = 0`, and such a joint
///   has no torsion-mode damping in contact.
/// - **Positive**, it damps the torsion mode, and in the reduced model (`-b v + k_c (v -
///   ω_L)` with `ω_L = (1 - K/K_S) v`) it takes `k_c K/K_S` off the contact loop's damping
///   `b`. That alone would allow any `k_c < b K_S/K`; what bounds it is outside the reduced
///   model (the torsion mode, the observer) and was found by measurement. Unbounded, a
///   larger gain (1,186 N·m·s/rad with `J_L` = 4) held the joint on every surface from 1e2
///   to 1e6 N·m/rad (on `Speed` at the switch, or on `ContactTorque`); bounded, it settles
///   on all five (with either half of the bound alone it held on one: 60 % of `b` alone on
///   1e4, 60 % of `3 ω_f J_M R_g²` alone on 1e2, where the capped gains make `b` small).
///   Under the bound it is kept as it is: +31 on the bundled arm's elbow, whose construction
///   bound is 32.4; the per-sample half `0.6 b` would bind under 31 only with the stiffness
///   estimate under about 54 N·m/rad, and on the grid (1e2 and up) the elbow's result is
///   the same to the last digit as with `k_θ'` as it was, so it never bound there.
#[inline(always)]
pub fn torsion_rate_gain<T: Real>(limited: T, damping: T) -> T {
    let bound = T::of(TORSION_RATE_SHARE) * damping;
    if limited < bound {
        limited
    } else {
        bound
    }
}

/// The sample-independent half of [`torsion_rate_gain`]: `k_θ'` (N·m·s/rad) clamped to
/// `[0, TORSION_RATE_SHARE · 3 ω_f J_M R_g²]` (`bandwidth` = `ω_f`, rad/s).
pub fn torsion_rate_limit<T: Real>(k_torsion_rate: T, plant: &ContactPlant<T>, bandwidth: T) -> T {
    let bound = T::of(TORSION_RATE_SHARE * 3.0) * bandwidth * plant.motor_inertia;
    if k_torsion_rate <= T::zero() {
        T::zero()
    } else if k_torsion_rate < bound {
        k_torsion_rate
    } else {
        bound
    }
}

/// Configuration of the adaptive contact loop. Config only: no state.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct ContactLoopConfig<T> {
    /// `ω_f`: the reduced contact loop's bandwidth, rad/s: its poles are the roots of
    /// `(s/ω_f + 1)³ = 1 - ε` ([`INTEGRAL_SHARE`]; module docs). Default 30 (a fast pair
    /// at `-44.5 ± 25.1j` rad/s; 0.15-0.29 s to the 5 % band on the bundled arm's grid at
    /// 1e3-1e5 N·m/rad).
    pub bandwidth: T,
    /// Largest proportional gain `k_P` on the force error (dimensionless). On a soft
    /// surface the pole placement asks for a large `k_P`, and with the estimate's lag
    /// (the observer's, about 5/ω_obs, plus a period) a stiffness estimated 3x too low
    /// would triple it into instability; where the cap binds the poles keep their shape at
    /// the bandwidth it allows ([`ContactPlant::capped_gains`]): a slower loop on soft
    /// surfaces. Default 10.
    pub max_proportional: T,
    /// Smallest stiffness the estimate may take, N·m/rad (joint space). Default 10.
    pub min_stiffness: T,
    /// Force step (N·m) above which a new secant is measured: `|Δp|` or `K̂ |Δy|`
    /// since the last anchor. Default 3 (above the estimate's noise).
    pub estimate_step: T,
    /// Weight of a new secant in the (log) stiffness estimate, in (0, 1]. Default 0.3.
    pub estimate_weight: T,
    /// Keep estimating in contact (true) or keep the secant of the switch (false).
    /// Default true.
    pub track_stiffness: bool,
    /// Stiffness to use instead of any estimate, N·m/rad (for tests and for a known
    /// surface). Default `None`.
    pub fixed_stiffness: Option<T>,
}

impl Default for ContactLoopConfig<f64> {
    fn default() -> Self {
        ContactLoopConfig {
            bandwidth: 30.0,
            max_proportional: 10.0,
            min_stiffness: 10.0,
            estimate_step: 3.0,
            estimate_weight: 0.3,
            track_stiffness: true,
            fixed_stiffness: None,
        }
    }
}

impl<T: Real> ContactLoopConfig<T> {
    /// The same configuration in another scalar type.
    pub fn cast<U: Real>(&self) -> ContactLoopConfig<U> {
        ContactLoopConfig {
            bandwidth: U::of(self.bandwidth.to_f64()),
            max_proportional: U::of(self.max_proportional.to_f64()),
            min_stiffness: U::of(self.min_stiffness.to_f64()),
            estimate_step: U::of(self.estimate_step.to_f64()),
            estimate_weight: U::of(self.estimate_weight.to_f64()),
            track_stiffness: self.track_stiffness,
            fixed_stiffness: self.fixed_stiffness.map(|k| U::of(k.to_f64())),
        }
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), Error> {
        check_range(self.bandwidth, 0.1, 1e3, "contact.bandwidth")?;
        check_range(self.max_proportional, 0.0, 1e4, "contact.max_proportional")?;
        check_positive(self.min_stiffness, "contact.min_stiffness")?;
        check_positive(self.estimate_step, "contact.estimate_step")?;
        check_range(self.estimate_weight, 1e-3, 1.0, "contact.estimate_weight")?;
        if let Some(k) = self.fixed_stiffness {
            check_positive(k, "contact.fixed_stiffness")?;
        }
        Ok(())
    }
}

/// The three gains of the contact loop for one stiffness (push coordinates).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactGains<T> {
    /// `b`: damping on the motor speed, N·m·s/rad (link side).
    pub damping: T,
    /// `k_P`: proportional gain on the force error, dimensionless.
    pub proportional: T,
    /// `k_I`: integral gain on the force error, 1/s.
    pub integral: T,
}

/// Joint constants the design needs (link side).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactPlant<T> {
    /// `J_M R_g²`, kg·m².
    pub motor_inertia: T,
    /// `J_L`, kg·m².
    pub link_inertia: T,
    /// `K_S`, N·m/rad.
    pub joint_stiffness: T,
}

impl<T: Real> ContactPlant<T> {
    /// The constants of `drive`.
    pub fn of(drive: &JointDrive<T>) -> Self {
        let r = drive.gear_ratio;
        ContactPlant {
            motor_inertia: drive.rotor_inertia * r * r,
            link_inertia: drive.link_inertia,
            joint_stiffness: drive.stiffness,
        }
    }

    /// `J = J_M R_g² + J_L (1 - K/K_S)²`: the inertia the contact moves, kg·m², for the
    /// contact stiffness seen from the motor `k` (N·m/rad).
    pub fn moved_inertia(&self, k: T) -> T {
        let share = T::one() - k / self.joint_stiffness;
        self.motor_inertia + self.link_inertia * share * share
    }

    /// The gains of the reduced loop `(s/ω + 1)³ = 1 - ε` with `ω` = `bandwidth` (rad/s)
    /// and `ε` = [`INTEGRAL_SHARE`] for the stiffness seen from the motor `k` (N·m/rad;
    /// see the module docs).
    pub fn gains(&self, k: T, bandwidth: T) -> ContactGains<T> {
        let j = self.moved_inertia(k);
        let w = bandwidth;
        let three = T::of(3.0);
        // ω² J / K, shared by k_P and k_I
        let q = w * w * j / k;
        ContactGains {
            damping: three * w * j,
            proportional: three * q - T::one(),
            integral: T::of(INTEGRAL_SHARE) * w * q,
        }
    }

    /// [`ContactPlant::gains`], or where they ask for a `k_P` above `max_proportional`,
    /// the same pole shape at the bandwidth that `k_P = max_proportional` reaches,
    /// `ω' = sqrt(k (1 + max_proportional) / 3J)` (rad/s): a slower loop on a soft
    /// surface, as well damped (clipping `k_P` alone left a lightly damped pair,
    /// `-7.6 ± 17.4j` at 1e2 N·m/rad on the bundled elbow, with the integral's full share).
    pub fn capped_gains(&self, k: T, bandwidth: T, max_proportional: T) -> ContactGains<T> {
        let gains = self.gains(k, bandwidth);
        if gains.proportional <= max_proportional {
            return gains;
        }
        let j = self.moved_inertia(k);
        let w = (k * (T::one() + max_proportional) / (T::of(3.0) * j)).sqrt();
        let mut capped = self.gains(k, w);
        capped.proportional = max_proportional;
        capped
    }

    /// The stiffness seen from the motor for a surface of `k_en` (N·m/rad): `K_S` and
    /// `K_en` in series.
    pub fn series_stiffness(&self, k_en: T) -> T {
        self.joint_stiffness * k_en / (self.joint_stiffness + k_en)
    }
}

/// What one contact-loop sample did (push coordinates, link-side N·m).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactTerms<T> {
    /// Stiffness seen from the motor in use, N·m/rad.
    pub stiffness: T,
    /// The gains in use.
    pub gains: ContactGains<T>,
    /// `p_ref + k_P (p_ref - p̂)`.
    pub proportional: T,
    /// `z`, the integral of the force error.
    pub integral: T,
    /// `-b v`.
    pub damping: T,
    /// The push torque `p_ref + k_P (p_ref - p̂) + z - b v` (before `τ_ff`, the sign and
    /// the torsion-rate term).
    pub push: T,
}

/// The contact loop's state for one joint.
#[derive(Clone, Copy, Debug)]
pub struct ContactController<T> {
    cfg: ContactLoopConfig<T>,
    plant: ContactPlant<T>,
    dt: T,
    integral_limit: T,
    /// Motor-side position of the contact onset (θ_M/R_g), rad.
    origin: T,
    anchor_y: T,
    anchor_p: T,
    /// ln K̂ (the estimate blends in the log domain). Not finite: still to be computed
    /// from `stiffness` (K̂ is finite and positive, so its ln is finite): the switch sets
    /// NaN, so that the switch's sample, already the longest step, need not also run the
    /// `ln`; the switch's own step turns it into +∞ and the next one computes it (any
    /// step that blends a new secant computes it first: [`ContactController::catch_up_log`]).
    /// No flag field: a larger struct moves the controller's later fields out of the FPU
    /// loads' offset range and costs every firmware step (measured: +130 instructions on
    /// touch3).
    log_stiffness: T,
    /// K̂ = exp(ln K̂), kept so the step needs no `exp`.
    stiffness: T,
    integral: T,
}

impl<T: Real> ContactController<T> {
    /// A contact loop for `drive` run every `dt` s, its integral clamped to
    /// `±integral_limit` N·m (link side).
    pub fn new(
        cfg: ContactLoopConfig<T>,
        drive: &JointDrive<T>,
        dt: T,
        integral_limit: T,
    ) -> Result<Self, Error> {
        cfg.validate()?;
        drive.validate()?;
        check_positive(dt, "contact.dt")?;
        check_positive(integral_limit, "contact.integral_limit")?;
        let plant = ContactPlant::of(drive);
        Ok(ContactController {
            cfg,
            plant,
            dt,
            integral_limit,
            origin: T::zero(),
            anchor_y: T::zero(),
            anchor_p: T::zero(),
            log_stiffness: plant.joint_stiffness.ln(),
            stiffness: plant.joint_stiffness,
            integral: T::zero(),
        })
    }

    /// The stiffness in use (seen from the motor), N·m/rad.
    pub fn stiffness(&self) -> T {
        match self.cfg.fixed_stiffness {
            Some(k) => self.plant.series_stiffness(k),
            None => self.stiffness,
        }
    }

    fn clamp_stiffness(&self, k: T) -> T {
        let hi = self.plant.joint_stiffness * T::of(0.999);
        if k > hi {
            hi
        } else if k > self.cfg.min_stiffness {
            k
        } else {
            self.cfg.min_stiffness
        }
    }

    /// Starts at the switch: the onset `(angle, push)` at motor-side angle θ_M/R_g (rad)
    /// with push (N·m), the switch at `angle` with push `push`; `sign` is `sign(F_ref)`.
    /// The first stiffness is the secant between the two, or where `second`, the point
    /// `(angle, push)` where the push rose through [`SECANT_FRACTION`] `|F_th|` (push 0:
    /// none), gives a secant to the switch [`SECANT_DISAGREEMENT`] times stiffer, that one.
    #[inline(always)]
    pub fn start(&mut self, sign: T, onset: (T, T), second: (T, T), angle: T, push: T) {
        let ((onset_angle, onset_push), (secant_angle, secant_push)) = (onset, second);
        self.origin = onset_angle;
        let y = sign * (angle - onset_angle);
        let secant = |dy: T, dp: T| {
            let k = dp / dy;
            if dy > T::zero() && k.is_finite() {
                self.clamp_stiffness(k)
            } else {
                self.plant.joint_stiffness
            }
        };
        let k = secant(y, push - onset_push);
        // no point (push 0), or one at the switch's own sample, measures nothing
        let dy = sign * (angle - secant_angle);
        let k = if secant_push > T::zero() && dy > T::zero() {
            let k2 = secant(dy, push - secant_push);
            if k2 > T::of(SECANT_DISAGREEMENT) * k {
                k2
            } else {
                k
            }
        } else {
            k
        };
        // ln k: computed by the next sample (`catch_up_log`), the same value
        self.log_stiffness = T::of(f64::NAN);
        self.stiffness = k;
        self.anchor_y = y;
        self.anchor_p = push;
        self.integral = T::zero();
    }

    /// The motor's displacement into the surface since the onset, rad (link side).
    pub fn displacement(&self, sign: T, angle: T) -> T {
        sign * (angle - self.origin)
    }

    /// One sample. `p_ref`, `push`: the push reference and estimate (N·m, positive
    /// pushing); `y`: displacement into the surface ([`ContactController::displacement`]),
    /// rad; `v`: motor speed into the surface, rad/s (link side); `saturated`: the last
    /// current command was at the limit in the push direction `push_sat` (+1 pushing
    /// harder, -1 pulling), which stops the integral from winding further that way;
    /// `contact` in [0, 1]: how sure the supervisor is that the surface is there (the
    /// push estimate over the onset level): the reference and proportional terms and
    /// the integration are scaled by it, so that when the surface goes away the law
    /// stops pushing into free space and only the damping acts.
    pub fn step(
        &mut self,
        p_ref: T,
        push: T,
        y: T,
        v: T,
        push_sat: T,
        contact: T,
    ) -> ContactTerms<T> {
        if self.cfg.track_stiffness && self.cfg.fixed_stiffness.is_none() {
            self.track(push, y);
        }
        let k = self.stiffness();
        let gains = self
            .plant
            .capped_gains(k, self.cfg.bandwidth, self.cfg.max_proportional);
        let error = p_ref - push;
        let proportional = (p_ref + gains.proportional * error) * contact;
        let damping = -gains.damping * v;
        let push_torque = proportional + self.integral + damping;
        let terms = ContactTerms {
            stiffness: k,
            gains,
            proportional,
            integral: self.integral,
            damping,
            push: push_torque,
        };
        let band = T::of(INTEGRAL_BAND) * p_ref.abs();
        let step = if error.abs() <= band {
            gains.integral * error * self.dt * contact
        } else {
            T::zero()
        };
        let deepens = (push_sat > T::zero() && step > T::zero())
            || (push_sat < T::zero() && step < T::zero());
        let next = self.integral + step;
        if !deepens && next.is_finite() {
            self.integral = crate::speed_loop::clamp_finite(next, self.integral_limit);
        }
        terms
    }

    /// A new secant when the force or the displacement moved enough (module docs).
    fn track(&mut self, push: T, y: T) {
        let dy = y - self.anchor_y;
        let dp = push - self.anchor_p;
        let k = self.stiffness;
        let step = self.cfg.estimate_step;
        if dp.abs() > step || (k * dy).abs() > step {
            if dy.abs() > T::zero() {
                let secant = dp / dy;
                if secant.is_finite() && secant > T::zero() {
                    self.catch_up_log(true);
                    let ln_new = self.clamp_stiffness(secant).ln();
                    self.log_stiffness += self.cfg.estimate_weight * (ln_new - self.log_stiffness);
                    self.stiffness = self.log_stiffness.exp();
                }
            }
            self.anchor_y = y;
            self.anchor_p = push;
        } else {
            self.catch_up_log(false);
        }
    }

    /// The `ln K̂` the switch deferred (`log_stiffness` not finite): computed now if
    /// `needed` or if one step has passed since the switch (+∞), else marked for the next.
    #[inline(always)]
    fn catch_up_log(&mut self, needed: bool) {
        if !self.log_stiffness.is_finite() {
            self.deferred_log(needed);
        }
    }

    /// The slow part of [`ContactController::catch_up_log`] (out of line: it runs on the
    /// two samples after a switch only).
    #[cold]
    #[inline(never)]
    fn deferred_log(&mut self, needed: bool) {
        self.log_stiffness = if needed || self.log_stiffness == T::of(f64::INFINITY) {
            self.stiffness.ln()
        } else {
            T::of(f64::INFINITY)
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gains_place_the_poles_of_the_integral_share() {
        let d = JointDrive::example();
        let p = ContactPlant::of(&d);
        for k_en in [1e2, 1e3, 1e4, 1e5, 1e6] {
            let k = p.series_stiffness(k_en);
            let j = p.moved_inertia(k);
            let g = p.gains(k, 30.0);
            // J s³ + b s² + K (1 + k_P) s + k_I K = J ((s + 30)³ - (1 - ε) 30³)
            let c = [
                g.damping / j,
                k * (1.0 + g.proportional) / j,
                g.integral * k / j,
            ];
            let want = [90.0, 2700.0, INTEGRAL_SHARE * 27000.0];
            for (a, b) in c.iter().zip(want) {
                assert!((a - b).abs() < 1e-9 * b, "{k_en}: {c:?}");
            }
        }
    }

    #[test]
    fn capped_gains_keep_the_poles_at_the_reachable_bandwidth() {
        let d = JointDrive::example();
        let p = ContactPlant::of(&d);
        for k_en in [30.0, 1e2, 1e3, 1e5] {
            let k = p.series_stiffness(k_en);
            let j = p.moved_inertia(k);
            let free = p.gains(k, 30.0);
            let g = p.capped_gains(k, 30.0, 10.0);
            if free.proportional <= 10.0 {
                assert_eq!(g, free);
                continue;
            }
            assert_eq!(g.proportional, 10.0);
            // J s³ + b s² + K (1 + k_P) s + k_I K = J ((s + w)³ - (1 - ε) w³), w from the s² term
            let w = g.damping / (3.0 * j);
            assert!(w < 30.0, "{k_en}: {w}");
            let c = [k * (1.0 + g.proportional) / j, g.integral * k / j];
            let want = [3.0 * w * w, INTEGRAL_SHARE * w * w * w];
            for (a, b) in c.iter().zip(want) {
                assert!((a - b).abs() < 1e-9 * b, "{k_en}: {c:?} {want:?}");
            }
        }
    }

    #[test]
    fn the_torsion_rate_gain_is_clamped_in_two_halves() {
        let elbow = JointDrive {
            rotor_inertia: 0.6e-4,
            gear_ratio: 100.0,
            ..JointDrive::example()
        };
        let p = ContactPlant::of(&elbow);
        // 0.6 · 3 · 30 · 0.6 = 32.4 N·m·s/rad at construction
        let bound = TORSION_RATE_SHARE * 3.0 * 30.0 * p.motor_inertia;
        assert!((bound - 32.4).abs() < 1e-9);
        assert_eq!(torsion_rate_limit(-634.0, &p, 30.0), 0.0);
        assert_eq!(torsion_rate_limit(0.0, &p, 30.0), 0.0);
        assert_eq!(torsion_rate_limit(31.0, &p, 30.0), 31.0);
        assert_eq!(torsion_rate_limit(1186.0, &p, 30.0), bound);
        // every sample: at most 0.6 b
        let limited = torsion_rate_limit(31.0, &p, 30.0);
        assert_eq!(torsion_rate_gain(limited, 54.4), 31.0);
        assert!((torsion_rate_gain(limited, 40.0) - 24.0).abs() < 1e-12);
        assert_eq!(
            torsion_rate_gain(torsion_rate_limit(-1.0, &p, 30.0), 54.4),
            0.0
        );
    }

    #[test]
    fn a_stale_onset_does_not_make_the_first_secant_soft() {
        let d = JointDrive::example();
        let mut c = ContactController::new(ContactLoopConfig::default(), &d, 1e-3, 100.0).unwrap();
        let k = 1e3;
        // a biased estimate passed the onset level 0.3 rad before the contact; the push
        // then rose from 7.5 to 15 N·m over the last 7.5/k rad of travel (pushing negative)
        let contact = -0.3;
        let at_half = contact - 7.5 / k;
        let switch = contact - 15.0 / k;
        c.start(-1.0, (0.0, 3.0), (0.0, 0.0), switch, 15.0);
        assert!(c.stiffness() < 100.0, "{}", c.stiffness());
        c.start(-1.0, (0.0, 3.0), (at_half, 7.5), switch, 15.0);
        assert!((c.stiffness() / k - 1.0).abs() < 1e-6, "{}", c.stiffness());
        // where the onset's secant is the stiffer one it stays
        c.start(-1.0, (-1.5 / k, 3.0), (-1.0 / k, 7.5), -7.5 / k, 15.0);
        assert!(
            (c.stiffness() / (2.0 * k) - 1.0).abs() < 1e-6,
            "{}",
            c.stiffness()
        );
    }

    #[test]
    fn the_deferred_ln_blends_as_an_eager_one_would() {
        // the switch leaves ln K̂ to a later sample; a secant blended on the switch's
        // next sample, or after two quiet samples, gives exp(ln k + w (ln k' - ln k))
        let d = JointDrive::example();
        let cfg = ContactLoopConfig::default();
        let k: f64 = 700.0;
        let y_on = 3.0 / k;
        let (y0, p0) = (15.0 / k - y_on, 15.0);
        let (y1, p1) = (y0 + 0.02, p0 + 200.0 * 0.02);
        let clamp = |k: f64| k.clamp(cfg.min_stiffness, d.stiffness * 0.999);
        let expect = (k.ln() + cfg.estimate_weight * (clamp(200.0).ln() - k.ln())).exp();
        for quiet in 0..3 {
            let mut c = ContactController::new(cfg, &d, 1e-3, 100.0).unwrap();
            c.start(-1.0, (-y_on, 3.0), (0.0, 0.0), -15.0 / k, 15.0);
            assert!((c.stiffness() - k).abs() < 1e-9 * k);
            for _ in 0..quiet {
                c.step(20.0, p0, y0, 0.0, 0.0, 1.0);
                assert!((c.stiffness() - k).abs() < 1e-9 * k);
            }
            c.step(20.0, p1, y1, 0.0, 0.0, 1.0);
            let got = c.stiffness();
            assert!(
                (got / expect - 1.0).abs() < 1e-12,
                "{quiet}: {got} {expect}"
            );
        }
    }

    #[test]
    fn secant_tracks_a_linear_surface_and_freezes_without_motion() {
        let d = JointDrive::example();
        let mut c = ContactController::new(ContactLoopConfig::default(), &d, 1e-3, 100.0).unwrap();
        let k = 700.0;
        // onset at 3 N·m, switch at 15 N·m (motor side angles, pushing negative)
        let y_on = 3.0 / k;
        c.start(-1.0, (-y_on, 3.0), (0.0, 0.0), -15.0 / k, 15.0);
        assert!((c.stiffness() - k).abs() < 1e-6 * k);
        // then the surface softens to 200 N·m/rad: loading continues on the new slope
        let (mut y, mut p) = (15.0 / k - y_on, 15.0);
        for _ in 0..200 {
            y += 1e-3;
            p += 200.0 * 1e-3;
            c.step(20.0, p, y, 0.0, 0.0, 1.0);
        }
        assert!(
            (c.stiffness() / 200.0 - 1.0).abs() < 0.05,
            "{}",
            c.stiffness()
        );
        // held still (noise under `estimate_step`): at most one last secant from the
        // anchor, then nothing changes
        c.step(20.0, p + 0.5, y, 0.0, 0.0, 1.0);
        let before = c.stiffness();
        for k in 0..1000 {
            c.step(20.0, p + 0.5 * (k % 2) as f64, y, 0.0, 0.0, 1.0);
        }
        assert_eq!(c.stiffness(), before);
    }
}
