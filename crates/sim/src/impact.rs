//! The impact floor: the largest contact torque that no sensorless controller can avoid.
//!
//! A sensorless controller learns of the contact only when its torque estimate passes
//! `F_th`, and at best one control period plus the sensor delay after the true contact
//! torque has. Until then the joint is *passive*: whatever the controller does is what it
//! did before the contact. [`PassiveImpact`] is the linear two-inertia joint of the touching
//! axis and the surface, in joint space (link side, positive into the surface):
//!
//! ```text
//! motor   J_M R_g² ẍ_M = −τ_S − D_M R_g² (ẋ_M − v)
//! link    J_L ẍ_L      =  τ_S − D_L (ẋ_L − v) − F
//! plate   m_p L² ẍ_P   =  F − K_m L² x_P − D_m L² ẋ_P
//! spring  τ_S = K_S (x_M − x_L) + D_S (ẋ_M − ẋ_L)
//! contact F = max(0, K_c L² e + D_c L² δ̇),  δ = x_L − x_P,  e = δ − y (0 while e ≤ 0)
//! ```
//!
//! with `x` the deviations from the approach (rad, link side), `L` the lever of the contact
//! normal about the joint axis (`n·(a × (c − o))`, as in
//! [`EnvironmentConfig::joint_stiffness`]), `y` the crushed depth of a crushable surface (the
//! same yield law as [`crate::environment::Plate`], in joint space). At first contact
//! (`t = 0`) both inertias move at the approach speed `v`, the torsion is what it was
//! during the approach and the motor torque stays at its pre-contact value (it balances
//! gravity and friction, so it drops out of the deviations).
//!
//! `J_L` is the inertia the joint feels with the other joints free ([`effective_inertia`]).
//!
//! A controller can act from `t_r = t_th + T_c (1 + d)`: `t_th` the first time the passive
//! `F` reaches `|F_th|`, `T_c` the control period, `d` the sensor delay in periods. The best
//! it can then do against the peak is to pull the motor back as hard as the drive allows:
//! from `t_r` the motor equation gets `−τ_r` on its right-hand side, `τ_r` the drive's
//! largest torque on the link side (current limit · `K_T` · `R_g`) plus the gravity torque
//! it was holding (which the pull may also give up). The link's momentum behind the joint
//! spring keeps pressing the surface after `t_r` whatever the motor does, so the force still
//! rises for a while. The floor is `max F(t)` over the whole contact with this retract,
//! until the force has fallen below half its peak (or the tool has left the surface). If
//! the passive contact never reaches `|F_th|` (a slow touch on a soft surface bounces off
//! before), the floor is the largest `F` of the whole passive contact. The model is
//! integrated with RK4 at a fixed 1 µs step (the crushed depth `y` is updated after each
//! step).
//!
//! Before the retract was counted (until this definition), the floor stopped at `t_r`:
//! the force reached by the time a controller could react. That is a lower bound too, but
//! no controller can reach it on stiff surfaces: at 1e5 N·m/rad the best peak after `t_r`
//! is 1.25-1.39 times it (`cargo run --release -p softtouch-sim --example impact_bound`:
//! the inverse of its `at_react` column).
//!
//! Assumptions: the approach speed is constant up to the contact (the configured one, not
//! the measured); the joint and the surface are linear apart from the unilateral contact and
//! the yield; gravity is balanced (its change over the few ms is ignored); the other joints
//! are free (no spring, no drive: the lowest inertia the joint can feel); no controller reaction before `t_r`, and from `t_r` the
//! drive's whole torque at once (the current loop's lag and the estimate's own lag, which a
//! real controller adds, are not counted: the floor is a lower bound).

use nalgebra::SVector;

use crate::controller::link_chain;
use crate::environment::{EnvironmentConfig, Placement};
use crate::error::SimError;
use crate::model::{ArmModel, NJ};

/// Integration step of the passive model, s.
pub const PASSIVE_STEP: f64 = 1e-6;
/// Longest passive contact integrated, s (beyond it the floor is the maximum so far).
pub const PASSIVE_HORIZON: f64 = 10.0;

/// The passive two-inertia joint against the surface, in joint space (link side). SI units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PassiveImpact {
    /// `J_M R_g²`: rotor inertia seen from the link, kg·m².
    pub motor_inertia: f64,
    /// `D_M R_g²`: motor damping seen from the link, N·m·s/rad.
    pub motor_damping: f64,
    /// `K_S`: joint spring, N·m/rad.
    pub joint_stiffness: f64,
    /// `D_S`: joint spring damping, N·m·s/rad.
    pub joint_damping: f64,
    /// `J_L`: link inertia about the axis at the touch pose with the other joints free
    /// ([`effective_inertia`]), kg·m².
    pub link_inertia: f64,
    /// `D_L`: link viscous friction, N·m·s/rad.
    pub link_damping: f64,
    /// `K_c L²`: contact stiffness, N·m/rad.
    pub contact_stiffness: f64,
    /// `D_c L²`: contact damping, N·m·s/rad.
    pub contact_damping: f64,
    /// `m_p L²`: plate mass, kg·m².
    pub plate_inertia: f64,
    /// `K_m L²`: mount stiffness, N·m/rad.
    pub mount_stiffness: f64,
    /// `D_m L²`: mount damping, N·m·s/rad.
    pub mount_damping: f64,
    /// `F_y L`: contact torque at which the surface crushes, N·m (`None`: elastic).
    pub yield_torque: Option<f64>,
    /// `K_h L²`: hardening while crushing, N·m/rad.
    pub hardening_stiffness: f64,
    /// `τ_r`: the largest pull-back torque of the motor, link side, N·m: the drive's current
    /// limit · `K_T` · `R_g` plus the gravity torque at the touch pose (0: no retract, the
    /// floor is then the force reached when a controller could first react).
    pub retract_torque: f64,
}

/// `1 / (M⁻¹)_jj`: the inertia joint `joint` feels at pose `q` with the other joints free,
/// kg·m² (the core's CRBA mass matrix; [`ArmModel::axis_inertia`] if it is singular). On
/// the few ms of an impact the other joints' springs barely act, and this is at most the
/// locked-joint `H_jj`, so the floor stays a lower bound (5 % below `H_jj` at the paper's
/// touch pose of the bundled arm).
pub fn effective_inertia(model: &ArmModel, joint: usize, q: &[f64; NJ]) -> f64 {
    let locked = model.axis_inertia(joint, q);
    let Ok(chain) = link_chain(model) else {
        return locked;
    };
    match chain.mass_matrix(&SVector::from(*q)).try_inverse() {
        Some(inv) if inv[(joint, joint)] > 0.0 && inv[(joint, joint)].is_finite() => {
            (1.0 / inv[(joint, joint)]).min(locked)
        }
        _ => locked,
    }
}

/// State: motor, link, plate deviations (rad) and speeds (rad/s).
type State = [f64; 6];

impl PassiveImpact {
    /// The touching joint of `env`'s [`Placement::Touch`] on `model` (`None` in free
    /// space). Errors for a [`Placement::Plane`] (no touching joint) or a bad placement.
    pub fn new(model: &ArmModel, env: &EnvironmentConfig) -> Result<Option<Self>, SimError> {
        let Placement::Touch { joint, pose } = env.placement else {
            return Err(SimError::bad(
                "EnvironmentConfig",
                "placement",
                "the impact floor needs a Touch placement",
            ));
        };
        let Some(p) = env.surface.params() else {
            return Ok(None);
        };
        let l = env.lever(model, joint, &pose)?;
        let l2 = l * l;
        let j = &model.joints[joint];
        let d = &j.drive;
        let rg2 = d.gear_ratio * d.gear_ratio;
        Ok(Some(PassiveImpact {
            motor_inertia: d.rotor_inertia * rg2,
            motor_damping: d.motor_damping * rg2,
            joint_stiffness: d.stiffness,
            joint_damping: d.torsion_damping,
            link_inertia: effective_inertia(model, joint, &pose),
            link_damping: j.damping,
            contact_stiffness: p.contact_stiffness * l2,
            contact_damping: p.contact_damping * l2,
            plate_inertia: p.plate_mass * l2,
            mount_stiffness: p.mount_stiffness * l2,
            mount_damping: p.mount_damping * l2,
            yield_torque: p.yield_force.map(|f| f * l.abs()),
            hardening_stiffness: p.hardening_stiffness * l2,
            retract_torque: d.current_limit * d.torque_constant * d.gear_ratio
                + model.gravity_torque(&pose)[joint].abs(),
        }))
    }

    /// Contact torque (N·m, ≥ 0) at state `x` with crushed depth `y` (rad), and the crushed
    /// depth the contact would leave.
    fn force(&self, x: &State, y: f64) -> (f64, f64) {
        let delta = x[2] - x[4];
        let rate = x[3] - x[5];
        let mut y = y;
        let mut e = delta - y;
        if e <= 0.0 {
            return (0.0, y);
        }
        let kc = self.contact_stiffness;
        if let Some(fy) = self.yield_torque {
            if kc * e > fy + self.hardening_stiffness * y {
                y = (kc * delta - fy) / (kc + self.hardening_stiffness);
                e = delta - y;
            }
        }
        ((kc * e + self.contact_damping * rate).max(0.0), y)
    }

    /// The state's rate of change with the motor torque deviation `u` (N·m, link side).
    fn derivative(&self, x: &State, y: f64, v: f64, u: f64) -> State {
        let (f, _) = self.force(x, y);
        let tau_s = self.joint_stiffness * (x[0] - x[2]) + self.joint_damping * (x[1] - x[3]);
        [
            x[1],
            (u - tau_s - self.motor_damping * (x[1] - v)) / self.motor_inertia,
            x[3],
            (tau_s - self.link_damping * (x[3] - v) - f) / self.link_inertia,
            x[5],
            (f - self.mount_stiffness * x[4] - self.mount_damping * x[5]) / self.plate_inertia,
        ]
    }

    /// The contact torque (N·m, ≥ 0) every [`PASSIVE_STEP`] from first contact at approach
    /// speed `speed` (rad/s, its magnitude is used), passive until `each` returns
    /// `Some(true)` (retract: the motor pulls back with [`PassiveImpact::retract_torque`]
    /// from then on), stopping when it returns `None`, at [`PASSIVE_HORIZON`] or when the tool
    /// leaves the surface. Calls `each(t, F)` at every step.
    fn simulate(&self, speed: f64, mut each: impl FnMut(f64, f64) -> Option<bool>) {
        let v = speed.abs();
        let h = PASSIVE_STEP;
        let mut x: State = [0.0, v, 0.0, v, 0.0, 0.0];
        let mut y = 0.0;
        let steps = (PASSIVE_HORIZON / h).round() as usize;
        let mut u = 0.0;
        for k in 0..=steps {
            let t = k as f64 * h;
            let (f, _) = self.force(&x, y);
            let Some(retract) = each(t, f) else { return };
            if k > 0 && x[2] - x[4] - y <= 0.0 {
                return;
            }
            if retract {
                u = -self.retract_torque;
            }
            let add = |a: &State, b: &State, s: f64| -> State {
                std::array::from_fn(|i| a[i] + s * b[i])
            };
            let k1 = self.derivative(&x, y, v, u);
            let k2 = self.derivative(&add(&x, &k1, h / 2.0), y, v, u);
            let k3 = self.derivative(&add(&x, &k2, h / 2.0), y, v, u);
            let k4 = self.derivative(&add(&x, &k3, h), y, v, u);
            x = std::array::from_fn(|i| {
                x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            });
            y = self.force(&x, y).1;
        }
    }

    /// The impact floor, N·m (see the module docs): the largest contact torque from first
    /// contact at `speed` (rad/s) when the motor pulls back with
    /// [`PassiveImpact::retract_torque`] from `blind` s (control period plus sensor delay)
    /// after the passive torque first reaches `threshold` (N·m, its magnitude is used).
    pub fn floor(&self, speed: f64, threshold: f64, blind: f64) -> f64 {
        let th = threshold.abs();
        let mut peak = 0.0f64;
        let mut react = f64::INFINITY;
        self.simulate(speed, |t, f| {
            peak = peak.max(f);
            if f >= th && react.is_infinite() {
                react = t + blind;
            }
            if t > react && f < 0.5 * peak {
                return None;
            }
            Some(t >= react)
        });
        peak
    }

    /// The largest contact torque from first contact at `speed` (rad/s) when the motor
    /// pulls back with [`PassiveImpact::retract_torque`] from `react` s after it, N·m: the
    /// best peak a controller that reacts then can reach (the floor for `react` = `t_r`).
    pub fn peak_with_retract(&self, speed: f64, react: f64) -> f64 {
        let mut peak = 0.0f64;
        self.simulate(speed, |t, f| {
            peak = peak.max(f);
            if t > react && f < 0.5 * peak {
                return None;
            }
            Some(t >= react)
        });
        peak
    }

    /// The force a controller could first react to, N·m: the largest passive contact torque
    /// until `blind` s after it first reaches `threshold` (the floor's definition before the
    /// retract was counted; the whole passive contact if it never reaches `threshold`).
    pub fn force_at_reaction(&self, speed: f64, threshold: f64, blind: f64) -> f64 {
        let th = threshold.abs();
        let mut peak = 0.0f64;
        let mut end = f64::INFINITY;
        self.simulate(speed, |t, f| {
            if t > end {
                return None;
            }
            peak = peak.max(f);
            if f >= th && end.is_infinite() {
                end = t + blind;
            }
            Some(false)
        });
        peak
    }

    /// The largest passive contact torque of the whole passive contact at `speed` (rad/s),
    /// N·m (no controller ever reacts).
    pub fn passive_peak(&self, speed: f64) -> f64 {
        let mut peak = 0.0f64;
        self.simulate(speed, |_, f| {
            peak = peak.max(f);
            Some(false)
        });
        peak
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rigid(k: f64, j_l: f64, j_m: f64, k_s: f64) -> PassiveImpact {
        PassiveImpact {
            motor_inertia: j_m,
            motor_damping: 0.0,
            joint_stiffness: k_s,
            joint_damping: 0.0,
            link_inertia: j_l,
            link_damping: 0.0,
            contact_stiffness: k,
            contact_damping: 0.0,
            plate_inertia: 1.0,
            mount_stiffness: 1e12,
            mount_damping: 0.0,
            yield_torque: None,
            hardening_stiffness: 0.0,
            retract_torque: 270.0,
        }
    }

    #[test]
    fn limits_of_the_two_inertia_impact() {
        let v = 1.0;
        // A contact much softer than the joint: both inertias together, v sqrt(K (J_L + J_M)).
        let soft = rigid(1e2, 0.9, 0.6, 1e6).passive_peak(v);
        let both = v * (1e2f64 * 1.5).sqrt();
        assert!((soft - both).abs() < 0.01 * both, "{soft} vs {both}");
        // Much stiffer than the joint: the link alone, v sqrt(K J_L).
        let stiff = rigid(1e6, 0.9, 0.6, 1e2).passive_peak(v);
        let link = v * (1e6f64 * 0.9).sqrt();
        assert!((stiff - link).abs() < 0.02 * link, "{stiff} vs {link}");
        // In between: between the two.
        let mid = rigid(1e3, 0.9, 0.6, 8e3).passive_peak(v);
        assert!(mid > v * (1e3f64 * 0.9).sqrt() && mid < v * (1e3f64 * 1.5).sqrt());
    }

    #[test]
    fn bundled_arm_on_a_1e3_surface() {
        use crate::environment::{SurfaceParams, PAPER_JOINT, PAPER_START_POSE, PAPER_TOUCH_ANGLE};
        let model = ArmModel::bundled();
        let p = SurfaceParams::for_joint_stiffness(1e3, &model).unwrap();
        let m = PassiveImpact::new(&model, &EnvironmentConfig::custom(p))
            .unwrap()
            .unwrap();
        let mut pose = PAPER_START_POSE;
        pose[PAPER_JOINT] = PAPER_TOUCH_ANGLE;
        let j_l = model.axis_inertia(PAPER_JOINT, &pose);
        assert!(m.link_inertia < j_l && m.link_inertia > 0.9 * j_l);
        // The passive impact at 1 rad/s lies between the link alone and link + rotor
        // (v sqrt(K J_L) = 30.2 N·m, v sqrt(K (J_L + J_M R_g²)) = 38.9 N·m).
        let lo = (1e3 * m.link_inertia).sqrt();
        let hi = (1e3 * (j_l + m.motor_inertia)).sqrt();
        let passive = m.passive_peak(1.0);
        assert!(passive > lo && passive < hi, "{lo} < {passive} < {hi}");
        // The controller learns of it at 15 N·m plus 2 ms: the floor is far below.
        let floor = m.floor(1.0, 15.0, 2e-3);
        assert!(floor > 15.0 && floor < 0.6 * passive, "{floor}");
    }

    #[test]
    fn force_at_reaction_stops_after_the_blind_interval() {
        let m = rigid(1e3, 0.9, 0.6, 8e3);
        // K v t early on: 15 N·m after about 15 ms at 1 rad/s, then 2 ms more.
        let f = m.force_at_reaction(1.0, 15.0, 2e-3);
        assert!(f > 15.0 && f < 18.0, "{f}");
        // A threshold never reached: the whole passive contact.
        assert_eq!(m.force_at_reaction(1.0, 1e9, 2e-3), m.passive_peak(1.0));
        assert_eq!(m.floor(1.0, 1e9, 2e-3), m.passive_peak(1.0));
        // Damping adds D v at the first instant.
        let mut d = m;
        d.contact_damping = 50.0;
        assert!(d.force_at_reaction(1.0, 15.0, 0.0) >= 50.0 * 0.999);
    }

    #[test]
    fn the_floor_counts_the_force_that_follows_the_reaction() {
        // The link's momentum keeps pressing after the motor pulls back: the floor lies
        // between the force at the reaction and the passive peak, and falls as the
        // pull-back grows (no pull-back: the passive peak; an unbounded one: the link
        // alone, decoupled from the motor, still cannot be stopped at once).
        let m = rigid(1e4, 0.9, 0.6, 8e3);
        let at_reaction = m.force_at_reaction(1.0, 15.0, 2e-3);
        let floor = m.floor(1.0, 15.0, 2e-3);
        let passive = m.passive_peak(1.0);
        assert!(
            at_reaction < floor && floor < passive,
            "{at_reaction} {floor} {passive}"
        );
        let mut none = m;
        none.retract_torque = 0.0;
        assert!((none.floor(1.0, 15.0, 2e-3) - passive).abs() < 1e-9 * passive);
        let mut strong = m;
        strong.retract_torque = 1e4;
        assert!(strong.floor(1.0, 15.0, 2e-3) < floor);
    }
}
