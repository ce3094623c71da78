//! TEMPORARY stand-in (replaced by the dynamics branch): the model trait and DecoupledJoints.
use crate::{Error, Real};
use nalgebra::SVector;

/// What the controller needs of a manipulator model (eq. 1, 5).
pub trait ManipulatorModel<T: Real, const N: usize> {
    /// H(q) qdd + b(q, qd) + c(q), N·m.
    fn inverse_dynamics(
        &self,
        q: &SVector<T, N>,
        qd: &SVector<T, N>,
        qdd: &SVector<T, N>,
    ) -> SVector<T, N>;
    /// Coulomb friction f(qd), N·m.
    fn coulomb_friction(&self, qd: &SVector<T, N>) -> SVector<T, N>;
}

/// N independent joints.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DecoupledJoints<T, const N: usize> {
    pub inertia: SVector<T, N>,
    pub load_torque: SVector<T, N>,
    pub coulomb: SVector<T, N>,
    pub coulomb_speed: T,
}

impl<T: Real, const N: usize> DecoupledJoints<T, N> {
    pub fn new(
        inertia: SVector<T, N>,
        load_torque: SVector<T, N>,
        coulomb: SVector<T, N>,
        coulomb_speed: T,
    ) -> Result<Self, Error> {
        Ok(DecoupledJoints {
            inertia,
            load_torque,
            coulomb,
            coulomb_speed,
        })
    }
}

impl<T: Real, const N: usize> ManipulatorModel<T, N> for DecoupledJoints<T, N> {
    fn inverse_dynamics(
        &self,
        _q: &SVector<T, N>,
        _qd: &SVector<T, N>,
        qdd: &SVector<T, N>,
    ) -> SVector<T, N> {
        self.inertia.component_mul(qdd) + self.load_torque
    }
    fn coulomb_friction(&self, qd: &SVector<T, N>) -> SVector<T, N> {
        let mut f = SVector::zeros();
        for i in 0..N {
            f[i] = self.coulomb[i] * qd[i] / (qd[i].abs() + self.coulomb_speed);
        }
        f
    }
}
