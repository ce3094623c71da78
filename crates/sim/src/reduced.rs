//! The links in reduced (joint) coordinates with the core's own rigid-body algorithms: the
//! optional second integrator of the sim ([`crate::sim::LinkIntegrator::Reduced`]); rapier
//! (`arm`) stays the default and the reference.
//!
//! Equation of motion of the rigid chain (eq. 1 without friction, which the sim applies as a
//! joint torque like every other load): `H(q) q̈ = τ − b(q, q̇) − c(q)` with `H` by CRBA
//! ([`LinkChain::mass_matrix`]) and `b + c` by one RNEA pass
//! ([`LinkChain::inverse_dynamics`] with `q̈ = 0`), solved by a 3×3 Cholesky
//! factorisation, then advanced by semi-implicit Euler, `q̇ ← q̇ + dt q̈`, `q ← q + dt q̇`:
//! the scheme rapier applies to its multibody, except that rapier treats the Coriolis and
//! gyroscopic terms linearly implicitly (`(H + dt ∂b/∂q̇) q̈ = …`), a difference of order
//! `dt |∂b/∂q̇| / |H|` (below 1e-4 at the arm's speeds of about 1 rad/s and the default step).
//! `τ` is the sum of the joint torques and of `Jᵀ F` for a tool-tip force `F`.
//! `tests/reduced.rs` checks trajectories and touch metrics against rapier.

use nalgebra::{SMatrix, SVector, Vector3};
use softtouch_core::dynamics::{Link, LinkChain};

use crate::error::SimError;
use crate::model::{ArmModel, Frame, NJ};

/// The rigid chain integrated in joint coordinates.
#[derive(Clone, Debug)]
pub(crate) struct ReducedArm {
    chain: LinkChain<f64, NJ>,
    /// Model of the arm (kinematics: frames, axes, tool centre).
    model: ArmModel,
    dt: f64,
    q: [f64; NJ],
    qd: [f64; NJ],
    /// Generalized force accumulated since the last step, N·m.
    tau: SVector<f64, NJ>,
    /// Link frames at `q` (updated by every change of `q`).
    frames: [Frame; NJ],
}

impl ReducedArm {
    /// The chain of `model` with gravity `gravity` (m/s², world), physics step `dt` (s), at
    /// rest at link angles `q` (rad). Errors if the core rejects the model's links.
    pub(crate) fn new(
        model: &ArmModel,
        dt: f64,
        gravity: Vector3<f64>,
        q: &[f64; NJ],
    ) -> Result<Self, SimError> {
        // The link chain without friction: the integrator applies the joint friction itself.
        let links = crate::controller::links(model).map(|l| Link { coulomb: 0.0, ..l });
        let chain = LinkChain::new(links, gravity, model.coulomb_speed).map_err(|e| {
            SimError::bad(
                "urdf",
                "links",
                format!("the reduced-coordinate integrator rejects the URDF: {e}"),
            )
        })?;
        let mut arm = ReducedArm {
            chain,
            model: model.clone(),
            dt,
            q: *q,
            qd: [0.0; NJ],
            tau: SVector::zeros(),
            frames: model.link_frames(q),
        };
        arm.set_state(q, &[0.0; NJ]);
        Ok(arm)
    }

    /// Link angles, rad.
    pub(crate) fn q(&self) -> [f64; NJ] {
        self.q
    }

    /// Link speeds, rad/s.
    pub(crate) fn qd(&self) -> [f64; NJ] {
        self.qd
    }

    /// Sets link angles (rad) and speeds (rad/s).
    pub(crate) fn set_state(&mut self, q: &[f64; NJ], qd: &[f64; NJ]) {
        self.q = *q;
        self.qd = *qd;
        self.frames = self.model.link_frames(q);
    }

    /// `c(q)`: the gravity load torque at `q`, N·m (what the drives supply to hold still).
    pub(crate) fn gravity_load(&self, q: &[f64; NJ]) -> [f64; NJ] {
        self.chain.gravity_torque(&SVector::from(*q)).into()
    }

    /// Adds joint torques (N·m, generalized forces on the link angles).
    pub(crate) fn add_joint_torques(&mut self, tau: &[f64; NJ]) {
        self.tau += SVector::from(*tau);
    }

    /// Adds a world force `f` (N) at the tool-sphere centre `c` (m, world: the
    /// [`ReducedArm::tip_position`] of the present state): `τ_i += a_i · ((c − o_i) × f)`.
    pub(crate) fn add_tip_force(&mut self, f: &Vector3<f64>, c: &Vector3<f64>) {
        let (o, a) = self.joint_axes();
        for i in 0..NJ {
            self.tau[i] += a[i].dot(&(c - o[i]).cross(f));
        }
    }

    /// Tool-sphere centre in the world, m.
    pub(crate) fn tip_position(&self) -> Vector3<f64> {
        self.frames[NJ - 1].point(&self.model.tool.center)
    }

    /// World origins (m) and unit axes of the joints.
    pub(crate) fn joint_axes(&self) -> ([Vector3<f64>; NJ], [Vector3<f64>; NJ]) {
        (
            std::array::from_fn(|i| self.frames[i].origin),
            std::array::from_fn(|i| self.frames[i].rotation * self.model.joints[i].axis),
        )
    }

    /// Advances one step with the forces added since the last step, then clears them.
    pub(crate) fn step(&mut self) {
        let q = SVector::from(self.q);
        let qd = SVector::from(self.qd);
        let h: SMatrix<f64, NJ, NJ> = self.chain.mass_matrix(&q);
        // b(q, q̇) + c(q): inverse dynamics at zero acceleration.
        let bc = self.chain.inverse_dynamics(&q, &qd, &SVector::zeros());
        let rhs = self.tau - bc;
        let qdd = match h.cholesky() {
            Some(ch) => ch.solve(&rhs),
            // H is positive definite for every link that moves some inertia (checked by the
            // core); a failed factorisation means non-finite state: keep it visible.
            None => SVector::repeat(f64::NAN),
        };
        for i in 0..NJ {
            self.qd[i] += self.dt * qdd[i];
            self.q[i] += self.dt * self.qd[i];
        }
        self.frames = self.model.link_frames(&self.q);
        self.tau = SVector::zeros();
    }
}
