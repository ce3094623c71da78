//! The links as a rapier3d-f64 multibody.
//!
//! One rigid body per moving link (frame = URDF link frame, mass data from
//! [`ArmModel`]), a fixed base, and reduced-coordinate revolute multibody joints built from
//! the URDF origins: `local_frame1 = Trans(xyz) Rpy A`, `local_frame2 = A`, with `A` the
//! rotation taking rapier's revolute axis (x) onto the URDF axis, so that
//! `child = parent · Trans(xyz) · Rpy · Rot(axis, q)` exactly.
//!
//! Rapier is used for the rigid-body dynamics only (mass matrix, Coriolis, gravity,
//! integration). Every joint torque is explicit: an equal and opposite pair of
//! `add_torque` calls on the child and parent bodies, which the multibody maps to a pure
//! generalized force on that joint. Each DOF's built-in damping (rapier's default 0.1) is
//! set to zero, no rapier motors, springs, limits, armature or dry friction are used, no
//! colliders exist (the contact is computed by [`crate::environment`]), the solver
//! runs one iteration (`num_solver_iterations = 1`) and continuous collision detection is
//! off (`max_ccd_substeps = 0`: without colliders it has nothing to do, but its per-step
//! walk over the bodies still ran). User forces are reset after every step.

use nalgebra::{Matrix3, Vector3};
use rapier3d_f64::glamx::{DMat3, DQuat, DVec3};
use rapier3d_f64::prelude::*;

use crate::model::{ArmModel, NJ};

fn v(a: &Vector3<f64>) -> DVec3 {
    DVec3::new(a.x, a.y, a.z)
}
fn nv(a: DVec3) -> Vector3<f64> {
    Vector3::new(a.x, a.y, a.z)
}
fn quat(m: &Matrix3<f64>) -> DQuat {
    let c = |i: usize| DVec3::new(m[(0, i)], m[(1, i)], m[(2, i)]);
    DQuat::from_mat3(&DMat3::from_cols(c(0), c(1), c(2))).normalize()
}
fn mat(q: &DQuat) -> Matrix3<f64> {
    let m = DMat3::from_quat(*q);
    Matrix3::from_columns(&[nv(m.x_axis), nv(m.y_axis), nv(m.z_axis)])
}

/// Rotation taking the x axis onto the unit vector `a`.
fn x_to(a: &Vector3<f64>) -> Matrix3<f64> {
    let x = Vector3::x();
    let c = x.cross(a);
    if c.norm() < 1e-12 {
        if x.dot(a) > 0.0 {
            Matrix3::identity()
        } else {
            // Half turn about z.
            Matrix3::new(-1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0)
        }
    } else {
        nalgebra::Rotation3::rotation_between(&x, a)
            .expect("non-parallel")
            .into_inner()
    }
}

/// The rapier world holding the arm's links.
pub(crate) struct Arm {
    world: PhysicsWorld,
    base: RigidBodyHandle,
    links: [RigidBodyHandle; NJ],
    joints: [MultibodyJointHandle; NJ],
    /// Index of each joint's link in the multibody (fixed once built).
    link_ids: [usize; NJ],
    /// URDF axes in the link frames.
    axes: [Vector3<f64>; NJ],
    /// Tool sphere centre in the last link frame.
    tip: Vector3<f64>,
}

impl Arm {
    /// Builds the multibody at pose `q` (rad) at rest, with physics step `dt` (s) and
    /// world gravity `gravity` (m/s²).
    pub(crate) fn new(model: &ArmModel, dt: f64, gravity: Vector3<f64>, q: &[f64; NJ]) -> Self {
        let mut world = PhysicsWorld::new();
        world.gravity = v(&gravity);
        world.integration_parameters.dt = dt;
        world.integration_parameters.num_solver_iterations = 1;
        world.integration_parameters.contact_recycling = false;
        world.integration_parameters.max_ccd_substeps = 0;

        let base = world
            .bodies
            .insert(RigidBodyBuilder::fixed().can_sleep(false).build());
        let frames = model.link_frames(&[0.0; NJ]);
        let mut links = [base; NJ];
        let mut joints = Vec::with_capacity(NJ);
        let mut parent = base;
        for (i, j) in model.joints.iter().enumerate() {
            let f = frames[i];
            let mprops = MassProperties::with_inertia_matrix(
                v(&j.com),
                j.mass,
                DMat3::from_cols(
                    v(&j.inertia.column(0).into()),
                    v(&j.inertia.column(1).into()),
                    v(&j.inertia.column(2).into()),
                ),
            );
            let rb = RigidBodyBuilder::dynamic()
                .pose(Pose::from_parts(v(&f.origin), quat(&f.rotation)))
                .additional_mass_properties(mprops)
                .can_sleep(false)
                .build();
            let h = world.bodies.insert(rb);
            let a = x_to(&j.axis);
            let frame1 = Pose::from_parts(v(&j.origin_xyz), quat(&(j.origin_rotation * a)));
            let frame2 = Pose::from_parts(DVec3::ZERO, quat(&a));
            let joint = GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
                .local_frame1(frame1)
                .local_frame2(frame2)
                .contacts_enabled(false)
                .build();
            let jh = world
                .multibody_joints
                .insert(parent, h, joint, true)
                .expect("a serial chain forms a valid multibody");
            joints.push(jh);
            links[i] = h;
            parent = h;
        }
        let joints: [MultibodyJointHandle; NJ] = joints.try_into().expect("NJ joints");
        let link_ids = std::array::from_fn(|i| {
            world
                .multibody_joints
                .get(joints[i])
                .expect("joint exists")
                .1
        });
        let mut arm = Arm {
            world,
            base,
            links,
            joints,
            link_ids,
            axes: std::array::from_fn(|i| model.joints[i].axis),
            tip: model.tool.center,
        };
        // Physical damping is applied explicitly: zero rapier's per-DOF default damping.
        {
            let (mb, _) = arm
                .world
                .multibody_joints
                .get_mut(arm.joints[0])
                .expect("joint exists");
            mb.damping_mut().fill(0.0);
            mb.armature_mut().fill(0.0);
            mb.frictions_mut().fill(0.0);
        }
        arm.set_state(q, &[0.0; NJ]);
        arm
    }

    /// The multibody (one for the whole chain).
    fn multibody(&self) -> &Multibody {
        self.world
            .multibody_joints
            .get(self.joints[0])
            .expect("joint")
            .0
    }

    /// Link angles, rad.
    pub(crate) fn q(&self) -> [f64; NJ] {
        self.state().0
    }

    /// Link speeds, rad/s.
    pub(crate) fn qd(&self) -> [f64; NJ] {
        self.state().1
    }

    /// Link angles (rad) and speeds (rad/s), with one look-up of the multibody.
    pub(crate) fn state(&self) -> ([f64; NJ], [f64; NJ]) {
        let mb = self.multibody();
        let link = |i: usize| mb.link(self.link_ids[i]).expect("link");
        (
            std::array::from_fn(|i| link(i).joint().coords()[3]),
            std::array::from_fn(|i| mb.joint_velocity(link(i))[0]),
        )
    }

    /// Sets link angles (rad) and speeds (rad/s) and updates the body poses.
    pub(crate) fn set_state(&mut self, q: &[f64; NJ], qd: &[f64; NJ]) {
        let q0 = self.q();
        let ids = self.link_ids;
        let (mb, _) = self
            .world
            .multibody_joints
            .get_mut(self.joints[0])
            .expect("joint");
        let n = mb.ndofs();
        let mut disp = vec![0.0; n];
        let mut vel = vec![0.0; n];
        for i in 0..NJ {
            let a = mb.link(ids[i]).expect("link").assembly_id();
            disp[a] = q[i] - q0[i];
            vel[a] = qd[i];
        }
        mb.apply_displacements(&disp);
        mb.generalized_velocity_mut().copy_from_slice(&vel);
        mb.forward_kinematics(&self.world.bodies, false);
        mb.update_rigid_bodies(&mut self.world.bodies, true);
    }

    /// Applies joint torques (N·m, generalized forces on the link-side joint coordinates):
    /// `+τ a` on each child body, `-τ a` on its parent.
    pub(crate) fn add_joint_torques(&mut self, tau: &[f64; NJ]) {
        for (i, &t) in tau.iter().enumerate() {
            let a_local = v(&self.axes[i]);
            let rb = &self.world.bodies[self.links[i]];
            let a = rb.rotation().mul_vec3(a_local);
            self.world.bodies[self.links[i]].add_torque(a * t, false);
            let p = if i == 0 { self.base } else { self.links[i - 1] };
            self.world.bodies[p].add_torque(-a * t, false);
        }
    }

    /// Applies a world force `f` (N) at the tool-sphere centre `tip` (m, world: the
    /// [`Arm::tip_position`] of the present state).
    pub(crate) fn add_tip_force(&mut self, f: &Vector3<f64>, tip: &Vector3<f64>) {
        self.world.bodies[self.links[NJ - 1]].add_force_at_point(v(f), v(tip), false);
    }

    /// Tool-sphere centre in the world, m.
    pub(crate) fn tip_position(&self) -> Vector3<f64> {
        let rb = &self.world.bodies[self.links[NJ - 1]];
        nv(rb.position().transform_point(v(&self.tip)))
    }

    /// World origins (m) and unit axes of the joints, from the rapier body poses.
    pub(crate) fn joint_axes(&self) -> ([Vector3<f64>; NJ], [Vector3<f64>; NJ]) {
        let o = std::array::from_fn(|i| nv(self.world.bodies[self.links[i]].translation()));
        let a = std::array::from_fn(|i| {
            let r = mat(self.world.bodies[self.links[i]].rotation());
            r * self.axes[i]
        });
        (o, a)
    }

    /// World pose of link `i` (rotation, origin), from rapier.
    #[cfg(test)]
    pub(crate) fn link_pose(&self, i: usize) -> (Matrix3<f64>, Vector3<f64>) {
        let rb = &self.world.bodies[self.links[i]];
        (mat(rb.rotation()), nv(rb.translation()))
    }

    /// Advances one physics step with the forces applied since the last step, then clears
    /// the user forces and torques.
    pub(crate) fn step(&mut self) {
        self.world.step();
        for h in self.links.iter().chain(std::iter::once(&self.base)) {
            let rb = &mut self.world.bodies[*h];
            rb.reset_forces(false);
            rb.reset_torques(false);
        }
    }
}

/// Gravity load torque at `q` (N·m) measured on a scratch rapier world: one step from rest
/// with no joint torque gives `v₀ = dt M⁻¹ g_f` (generalized gravity force `g_f`); one step
/// with a unit torque on joint `k` gives column `k` of `dt M⁻¹`. Then `g_f = M v₀ / dt`,
/// and the load torque the drives must supply is `c = -g_f`. Exact to rounding (a single
/// semi-implicit step from rest has no integration error in the velocity).
pub(crate) fn gravity_probe(model: &ArmModel, gravity: Vector3<f64>, q: &[f64; NJ]) -> [f64; NJ] {
    let dt = 1e-3;
    let run = |tau: [f64; NJ]| -> Vector3<f64> {
        let mut arm = Arm::new(model, dt, gravity, q);
        arm.add_joint_torques(&tau);
        arm.step();
        Vector3::from(arm.qd())
    };
    let v0 = run([0.0; NJ]);
    let mut minv = Matrix3::zeros();
    for k in 0..NJ {
        let mut e = [0.0; NJ];
        e[k] = 1.0;
        let vk = run(e);
        minv.set_column(k, &((vk - v0) / dt));
    }
    let m = minv.try_inverse().expect("mass matrix is invertible");
    let g = m * (v0 / dt);
    [-g.x, -g.y, -g.z]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rapier_poses_match_urdf_kinematics() {
        let model = ArmModel::bundled();
        let q = [0.3, -0.7, 1.1];
        let arm = Arm::new(&model, 1e-4, model.gravity, &q);
        let got_q = arm.q();
        let f = model.link_frames(&q);
        for i in 0..NJ {
            assert!((got_q[i] - q[i]).abs() < 1e-12, "q{i}: {got_q:?}");
            let (r, o) = arm.link_pose(i);
            assert!(
                (r - f[i].rotation).norm() < 1e-9,
                "R{i}: {r} vs {}",
                f[i].rotation
            );
            assert!(
                (o - f[i].origin).norm() < 1e-9,
                "o{i}: {o} vs {}",
                f[i].origin
            );
        }
        assert!((arm.tip_position() - model.tip_position(&q)).norm() < 1e-9);
    }

    #[test]
    fn a_pure_joint_torque_moves_only_its_joint_without_gravity() {
        let model = ArmModel::bundled();
        let mut arm = Arm::new(&model, 1e-4, Vector3::zeros(), &[0.0; NJ]);
        // Mass matrix of this pose couples joints 2 and 3 but not joint 1 (planar arm).
        arm.add_joint_torques(&[5.0, 0.0, 0.0]);
        arm.step();
        let qd = arm.qd();
        let h11 = model.axis_inertia(0, &[0.0; NJ]);
        assert!(
            (qd[0] - 5.0 * 1e-4 / h11).abs() < 1e-9 * qd[0].abs().max(1.0),
            "{qd:?}"
        );
        assert!(qd[1].abs() < 1e-12 && qd[2].abs() < 1e-12, "{qd:?}");
    }
}
