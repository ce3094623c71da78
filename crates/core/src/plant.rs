//! The reference plant: `N` independent two-inertia joints, each with an optional
//! unilateral spring-damper wall, integrated with RK4 at a sub-step of the control period.
//!
//! no_std like the rest of the core, so the core's tests and the firmware example can
//! run the controller in closed loop without rapier. Per joint:
//! `J_M dω_M/dt = K_T I - D_M ω_M - τ_S / R_g`,
//! `J_L dω_L/dt = τ_S - D_L ω_L - τ_load - f_c ω_L/(|ω_L| + v_s) - τ_c`,
//! `τ_S = K_S (θ_M/R_g - θ_L) + D_S (ω_M/R_g - ω_L)`.
//! The wall at `θ_w` pushes back when the link is below it (the approach is in the
//! negative direction): `τ_c = min(0, K_en (θ_L - θ_w) + D_en ω_L)` for `θ_L < θ_w`,
//! else 0. `τ_c` is a load torque, negative while pushing, as `τ_ext` (docs/design.md §1).
//! The current is applied as commanded (ideal current loop), clamped to the limit.

use nalgebra::SVector;

use crate::drive::JointDrive;
use crate::error::{check_non_negative, check_positive, Error};
use crate::supervisor::Measurement;
use crate::Real;

/// A unilateral spring-damper wall at a joint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Wall<T> {
    /// `θ_w`: where contact starts, rad (link). Contact for `θ_L < θ_w`.
    pub position: T,
    /// `K_en`: stiffness, N·m/rad.
    pub stiffness: T,
    /// `D_en`: damping, N·m·s/rad.
    pub damping: T,
}

/// One joint of the reference plant (the true physics).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantJoint<T> {
    /// The true drive (its `link_inertia` is the true `J_L`).
    pub drive: JointDrive<T>,
    /// A constant load torque on the link (gravity, say), N·m.
    pub load_torque: T,
    /// Coulomb friction on the link, N·m.
    pub coulomb: T,
    /// Coulomb smoothing speed `v_s`, rad/s.
    pub coulomb_speed: T,
    /// The wall, if any.
    pub wall: Option<Wall<T>>,
}

impl<T: Real> PlantJoint<T> {
    /// A joint with no load, no friction and no wall.
    pub fn free(drive: JointDrive<T>) -> Self {
        PlantJoint {
            drive,
            load_torque: T::zero(),
            coulomb: T::zero(),
            coulomb_speed: T::of(0.01),
            wall: None,
        }
    }
}

/// The plant state and integrator.
#[derive(Clone, Copy, Debug)]
pub struct ReferencePlant<T, const N: usize> {
    joints: [PlantJoint<T>; N],
    /// Per joint `[θ_M, ω_M, θ_L, ω_L]`.
    state: [[T; 4]; N],
    current: SVector<T, N>,
    h: T,
    substeps: u32,
    time: T,
    /// Coulomb friction `f_c tanh(ω_L/v_s)` instead of `f_c ω_L/(|ω_L| + v_s)`.
    tanh_friction: bool,
}

impl<T: Real, const N: usize> ReferencePlant<T, N> {
    /// A plant advanced by `dt` (s) per [`ReferencePlant::step`], in `substeps` RK4 steps.
    pub fn new(joints: [PlantJoint<T>; N], dt: T, substeps: u32) -> Result<Self, Error> {
        check_positive(dt, "plant.dt")?;
        if substeps == 0 {
            return Err(Error::OutOfRange("plant.substeps"));
        }
        for j in &joints {
            j.drive.validate()?;
            check_non_negative(j.coulomb, "plant.coulomb")?;
            check_positive(j.coulomb_speed, "plant.coulomb_speed")?;
            if !j.load_torque.to_f64().is_finite() {
                return Err(Error::NonFinite("plant.load_torque"));
            }
            if let Some(w) = &j.wall {
                if !w.position.to_f64().is_finite() {
                    return Err(Error::NonFinite("plant.wall.position"));
                }
                check_positive(w.stiffness, "plant.wall.stiffness")?;
                check_non_negative(w.damping, "plant.wall.damping")?;
            }
        }
        Ok(ReferencePlant {
            joints,
            state: [[T::zero(); 4]; N],
            current: SVector::zeros(),
            h: dt / T::of(substeps as f64),
            substeps,
            time: T::zero(),
            tanh_friction: false,
        })
    }

    /// Puts every joint at rest at `link_angle` (rad) in static equilibrium with its load.
    pub fn set_rest(&mut self, link_angle: &SVector<T, N>) {
        for i in 0..N {
            let d = &self.joints[i].drive;
            let torsion = self.joints[i].load_torque / d.stiffness;
            self.state[i] = [
                d.gear_ratio * (link_angle[i] + torsion),
                T::zero(),
                link_angle[i],
                T::zero(),
            ];
        }
        self.time = T::zero();
    }

    /// The same plant with the Coulomb friction `f_c tanh(ω_L/v_s)` (the simulated arm's
    /// law) instead of `f_c ω_L/(|ω_L| + v_s)` (the controller model's).
    pub fn with_tanh_friction(mut self) -> Self {
        self.tanh_friction = true;
        self
    }

    /// Moves joint `i`'s wall (or removes it with `None`).
    pub fn set_wall(&mut self, i: usize, wall: Option<Wall<T>>) {
        if let Some(j) = self.joints.get_mut(i) {
            j.wall = wall;
        }
    }

    /// Sets joint `i`'s load torque on the link, N·m (from the next step on).
    pub fn set_load_torque(&mut self, i: usize, torque: T) {
        if let Some(j) = self.joints.get_mut(i) {
            j.load_torque = torque;
        }
    }

    /// The joints.
    pub fn joints(&self) -> &[PlantJoint<T>; N] {
        &self.joints
    }

    fn contact(j: &PlantJoint<T>, theta: T, omega: T) -> T {
        match &j.wall {
            Some(w) if theta < w.position => {
                let t = w.stiffness * (theta - w.position) + w.damping * omega;
                if t < T::zero() {
                    t
                } else {
                    T::zero()
                }
            }
            _ => T::zero(),
        }
    }

    /// Out of line: inlined into each of the four RK4 stages of every joint (the `tanh`
    /// with it), the firmware's touch loop was 11.3 KB (3 joints); one copy is 0.5 KB.
    #[inline(never)]
    fn derivative(j: &PlantJoint<T>, tanh: bool, current: T, s: &[T; 4]) -> [T; 4] {
        let d = &j.drive;
        let (tm, wm, tl, wl) = (s[0], s[1], s[2], s[3]);
        let tau_s =
            d.stiffness * (tm / d.gear_ratio - tl) + d.torsion_damping * (wm / d.gear_ratio - wl);
        let friction = if tanh {
            j.coulomb * (wl / j.coulomb_speed).tanh()
        } else {
            j.coulomb * wl / (wl.abs() + j.coulomb_speed)
        };
        let motor = (d.torque_constant * current - d.motor_damping * wm - tau_s / d.gear_ratio)
            / d.rotor_inertia;
        let link =
            (tau_s - d.link_damping * wl - j.load_torque - friction - Self::contact(j, tl, wl))
                / d.link_inertia;
        [wm, motor, wl, link]
    }

    /// Applies `current` (A, clamped to each limit; NaN counts as 0) for one period and
    /// returns the measurement at the end of it (exact angles and the applied current).
    pub fn step(&mut self, current: &SVector<T, N>) -> Measurement<T, N> {
        let two = T::of(2.0);
        let six = T::of(6.0);
        for i in 0..N {
            let j = self.joints[i];
            let c = crate::speed_loop::clamp(current[i], j.drive.current_limit);
            self.current[i] = c;
            let mut s = self.state[i];
            for _ in 0..self.substeps {
                let k1 = Self::derivative(&j, self.tanh_friction, c, &s);
                let s2 = add(&s, &k1, self.h / two);
                let k2 = Self::derivative(&j, self.tanh_friction, c, &s2);
                let s3 = add(&s, &k2, self.h / two);
                let k3 = Self::derivative(&j, self.tanh_friction, c, &s3);
                let s4 = add(&s, &k3, self.h);
                let k4 = Self::derivative(&j, self.tanh_friction, c, &s4);
                for n in 0..4 {
                    s[n] += self.h / six * (k1[n] + two * k2[n] + two * k3[n] + k4[n]);
                }
            }
            self.state[i] = s;
        }
        self.time += self.h * T::of(self.substeps as f64);
        self.measure()
    }

    /// The measurement now: exact motor angles and the applied currents.
    pub fn measure(&self) -> Measurement<T, N> {
        let mut m = Measurement {
            motor_angle: SVector::zeros(),
            current: self.current,
        };
        for i in 0..N {
            m.motor_angle[i] = self.state[i][0];
        }
        m
    }

    /// Simulated time, s.
    pub fn time(&self) -> T {
        self.time
    }
    /// True link angles, rad.
    pub fn link_angle(&self) -> SVector<T, N> {
        SVector::from_fn(|i, _| self.state[i][2])
    }
    /// True link speeds, rad/s.
    pub fn link_speed(&self) -> SVector<T, N> {
        SVector::from_fn(|i, _| self.state[i][3])
    }
    /// True motor speeds, rad/s (motor side).
    pub fn motor_speed(&self) -> SVector<T, N> {
        SVector::from_fn(|i, _| self.state[i][1])
    }
    /// True torsions `θ_M/R_g - θ_L`, rad.
    pub fn torsion(&self) -> SVector<T, N> {
        SVector::from_fn(|i, _| {
            self.state[i][0] / self.joints[i].drive.gear_ratio - self.state[i][2]
        })
    }
    /// True contact torques `τ_c` (load convention, negative while pushing), N·m.
    pub fn contact_torque(&self) -> SVector<T, N> {
        SVector::from_fn(|i, _| Self::contact(&self.joints[i], self.state[i][2], self.state[i][3]))
    }
}

fn add<T: Real>(s: &[T; 4], k: &[T; 4], h: T) -> [T; 4] {
    [
        s[0] + k[0] * h,
        s[1] + k[1] * h,
        s[2] + k[2] * h,
        s[3] + k[3] * h,
    ]
}
