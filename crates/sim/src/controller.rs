//! The bridge from the simulated arm to the core controller: the controller's model of
//! the arm ([`LinkChain`]) built from the same URDF data as the physics, so sim and
//! controller agree by construction unless a scenario perturbs the model on purpose.

use nalgebra::Vector3;
use softtouch_core::{Link, LinkChain};

use crate::error::SimError;
use crate::model::{ArmModel, NJ};

/// Deliberate errors in the controller's model of the arm (the physics is unchanged).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ModelError {
    /// Factor on every link mass and inertia in the controller's model. Default 1.
    pub mass_scale: f64,
    /// Factor on every Coulomb friction in the controller's model. Default 1.
    pub friction_scale: f64,
    /// A payload the controller does not know about, kg, at the tool tip (added to the
    /// physics, not to the model). Default 0.
    pub payload_mass: f64,
}

impl Default for ModelError {
    fn default() -> Self {
        ModelError {
            mass_scale: 1.0,
            friction_scale: 1.0,
            payload_mass: 0.0,
        }
    }
}

/// `model`'s links as the core's [`Link`]s: joint origins, axes, masses, centres of mass,
/// inertias and Coulomb friction (N·m) from the URDF.
pub(crate) fn links(model: &ArmModel) -> [Link<f64>; NJ] {
    std::array::from_fn(|i| {
        let j = &model.joints[i];
        Link {
            origin_rotation: j.origin_rotation,
            origin_translation: j.origin_xyz,
            axis: j.axis,
            mass: j.mass,
            com: j.com,
            inertia: j.inertia,
            coulomb: j.friction,
        }
    })
}

/// The controller's rigid-body model of `model`'s links: joint origins, axes, masses,
/// centres of mass, inertias and Coulomb friction from the URDF; gravity from the model.
pub fn link_chain(model: &ArmModel) -> Result<LinkChain<f64, NJ>, SimError> {
    let links = links(model);
    LinkChain::new(links, model.gravity, model.coulomb_speed).map_err(|e| {
        SimError::bad(
            "urdf",
            "links",
            format!("the controller model rejects the URDF: {e}"),
        )
    })
}

/// The controller's model with `err` applied (mass and friction scaled; the payload is
/// deliberately left out).
pub fn perturbed_link_chain(
    model: &ArmModel,
    err: &ModelError,
) -> Result<LinkChain<f64, NJ>, SimError> {
    let chain = link_chain(model)?;
    chain
        .perturbed(err.mass_scale, err.friction_scale)
        .map_err(|e| SimError::bad("scenario", "model_error", e.to_string()))
}

/// `model` with a point payload of `mass` kg at the tool tip's centre (for the physics).
pub fn with_payload(model: &ArmModel, mass: f64) -> ArmModel {
    let mut m = model.clone();
    if mass > 0.0 {
        let last = &mut m.joints[NJ - 1];
        let p: Vector3<f64> = model.tool.center;
        let total = last.mass + mass;
        let com = (last.com * last.mass + p * mass) / total;
        // Parallel-axis shifts of both parts to the new centre of mass.
        let shift = |m: f64, r: Vector3<f64>| {
            m * (nalgebra::Matrix3::identity() * r.dot(&r) - r * r.transpose())
        };
        last.inertia = last.inertia + shift(last.mass, last.com - com) + shift(mass, p - com);
        last.com = com;
        last.mass = total;
    }
    m
}
