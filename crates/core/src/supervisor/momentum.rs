//! The generalized-momentum observer (De Luca et al.): a second external-torque estimator
//! beside eq. 5 ([`super::reaction_force`]), selected by
//! [`super::ControllerConfig::estimator`].
//!
//! With the generalized momentum `p = H(q) q̇` (N·m·s) and the link dynamics
//! `H q̈ + C q̇ + g = τ_J + τ_e` (`τ_J` the torque the joint applies to the link, `τ_e` the
//! external torque on the link), `ṗ = τ_J + Cᵀq̇ - g + τ_e`, and the residual
//!
//! `r = K_O (p(t) - ∫₀ᵗ (τ_J + Cᵀq̇ - g + r) dt - p(0))`
//!
//! obeys `ṙ = K_O (τ_e - r)`: a first-order estimate of `τ_e` with the one pole `-K_O`
//! (rad/s), from `q`, `q̇` and `τ_J` only, with no acceleration estimate.
//!
//! # Discrete form (what [`MomentumObserver::update`] computes)
//! Over one period `T` the momentum changes by `p_k - p_{k-1} = H(q_k)(q̇_k - q̇_{k-1}) +
//! (H(q_k) - H(q_{k-1})) q̇_{k-1}`, and `∫ Cᵀq̇ dt = ∫ (Ḣ - C) q̇ dt ≈ (H(q_k) -
//! H(q_{k-1})) q̇_{k-1} - T C q̇_k` (`Ḣ = C + Cᵀ`). The `Ḣ` terms cancel, and with the
//! integral's `r` exactly discretised (`r` held over the period, the pole mapped to
//! `exp(-K_O T)`) the update is
//!
//! `r_k = r_{k-1} + (1 - exp(-K_O T)) (ρ_k - r_{k-1})`, `ρ_k = RNEA(q_k, q̇_k, (q̇_k - q̇_{k-1})/T) - τ_J,k`
//!
//! (`RNEA(q, q̇, a) = H a + C q̇ + g`, one pass, [`ManipulatorModel::inverse_dynamics`]): for
//! a link whose acceleration is constant over each period, `ρ_k = τ_e` exactly, and the
//! estimate of a constant `τ_e` is `τ_e (1 - exp(-K_O t))` at every sample (tested).
//!
//! # On the flexible joint, and the sign
//! No joint torque sensor: `τ_J` is the torque of the joint's spring from the joint
//! observer's torsion, minus the link-side viscous and Coulomb friction of the model,
//! `τ_J = K_S θ̂_S + D_S dθ̂_S/dt - D_L ω̂_L - f` ([`crate::observer::JointEstimate::shaft_torque`]),
//! and `q`, `q̇` are the observer's link angle and speed. The controller passes the
//! estimate out in eq. 5's load convention (`τ̂_ext = -τ_e`, negative while pushing in
//! the negative direction): [`MomentumObserver::update`] filters `τ_J - RNEA(..) = -ρ`
//! and returns `-r`.

use nalgebra::SVector;

use crate::dynamics::ManipulatorModel;
use crate::error::{check_positive, Error};
use crate::Real;

/// `1 - exp(-K_O T)`: the weight of a new residual at gain `K_O = bandwidth` (rad/s) and
/// period `dt` (s), in `T` (unchecked).
pub(crate) fn residual_weight<T: Real>(bandwidth: T, dt: T) -> T {
    T::one() - (-(bandwidth * dt)).exp()
}

/// The momentum observer of an `N`-joint arm: its gain and state (no allocation).
#[derive(Clone, Copy, Debug)]
pub struct MomentumObserver<T, const N: usize> {
    /// `1 - exp(-K_O T)`: the weight of a new residual.
    weight: T,
    /// `1 / T`, 1/s.
    inv_dt: T,
    /// `q̇_{k-1}`, rad/s.
    last_speed: SVector<T, N>,
    /// The estimate, N·m, load convention (`-r`).
    estimate: SVector<T, N>,
}

impl<T: Real, const N: usize> MomentumObserver<T, N> {
    /// The observer with gain `K_O = bandwidth` (rad/s, positive, finite) at period `dt`
    /// (s, positive, finite), at rest with a zero estimate.
    pub fn new(bandwidth: T, dt: T) -> Result<Self, Error> {
        check_positive(bandwidth, "config.momentum_bandwidth")?;
        check_positive(dt, "config.dt")?;
        Ok(Self::with_weight(residual_weight(bandwidth, dt), dt))
    }

    /// The observer of [`MomentumObserver::new`] from its weight `1 - exp(-K_O T)`
    /// computed beforehand ([`residual_weight`]; `ControllerDesigns::momentum_weight`,
    /// made with the other designs, so that a firmware built from designs links no `exp`
    /// for it), unchecked: for a `K_O` and a `T` that `new` accepts.
    pub(crate) fn with_weight(weight: T, dt: T) -> Self {
        MomentumObserver {
            weight,
            inv_dt: T::one() / dt,
            last_speed: SVector::zeros(),
            estimate: SVector::zeros(),
        }
    }

    /// The weight `1 - exp(-K_O T)` of a new residual (the discrete pole is one minus it).
    pub fn weight(&self) -> T {
        self.weight
    }

    /// Back to rest (`q̇_{k-1} = 0`) with a zero estimate: `p(0) = 0` and the integral
    /// restarted.
    pub fn reset(&mut self) {
        self.last_speed = SVector::zeros();
        self.estimate = SVector::zeros();
    }

    /// The last estimate, N·m (load convention, as eq. 5's `τ̂_ext`).
    pub fn estimate(&self) -> &SVector<T, N> {
        &self.estimate
    }

    /// One sample: link angles `q` (rad), speeds `qd` (rad/s) and the joint torques on the
    /// links `joint_torque` (`τ_J`, N·m, see the module docs). Returns the estimate `τ̂_ext`
    /// (N·m, load convention). A non-finite residual leaves the estimate as it was (the
    /// supervisor's checks fault on the input that caused it) and the speed is not kept.
    pub fn update<M: ManipulatorModel<T, N>>(
        &mut self,
        model: &M,
        q: &SVector<T, N>,
        qd: &SVector<T, N>,
        joint_torque: &SVector<T, N>,
    ) -> &SVector<T, N> {
        let model_torque = model.inverse_dynamics(q, qd, &self.acceleration(qd));
        self.update_from_model(&model_torque, qd, joint_torque)
    }

    /// The link acceleration the residual's model pass takes, `(q̇_k - q̇_{k-1}) / T`
    /// (rad/s²) for speeds `qd` (rad/s).
    pub fn acceleration(&self, qd: &SVector<T, N>) -> SVector<T, N> {
        (qd - self.last_speed) * self.inv_dt
    }

    /// [`MomentumObserver::update`] with its model pass done by the caller:
    /// `model_torque` is `RNEA(q, q̇, a)` at [`MomentumObserver::acceleration`]`(qd)` (N·m;
    /// for example from [`ManipulatorModel::inverse_dynamics_pair`], sharing the pass of
    /// eq. 5), `qd` the speeds (rad/s), `joint_torque` `τ_J` (N·m). The same result.
    pub fn update_from_model(
        &mut self,
        model_torque: &SVector<T, N>,
        qd: &SVector<T, N>,
        joint_torque: &SVector<T, N>,
    ) -> &SVector<T, N> {
        for i in 0..N {
            // load convention: τ̂_ext = τ_J - (H a + C q̇ + g) = -ρ
            let residual = joint_torque[i] - model_torque[i];
            if residual.is_finite() {
                let last = self.estimate[i];
                self.estimate[i] = last + (residual - last) * self.weight;
            }
        }
        if qd.iter().all(|x| x.is_finite()) {
            self.last_speed = *qd;
        }
        &self.estimate
    }
}
