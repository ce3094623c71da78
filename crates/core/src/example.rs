//! A small 3-DOF test arm: the one the benchmarks (`benches/`) and the firmware's `touch3`
//! run, defined once here so that both build the same model.
//!
//! Base yaw about z on a 0.25 m column, shoulder pitch about y at the column's top with a
//! 0.4 m upper arm along x, elbow pitch about y at its end with a 0.3 m forearm; links of
//! 4 / 2.5 / 1.2 kg (solid cylinders), Coulomb friction [`ARM3_COULOMB`] smoothed at
//! [`ARM3_COULOMB_SPEED`], gravity along -z, and a 1 kg tool 0.3 m out on the forearm
//! ([`arm3`]). The inertias are computed in `T` arithmetic from `f64` literals that round
//! to the same `f32` values as `f32` literals, so `arm3::<f32>()` is bit for bit the arm
//! written in `f32` (what the firmware's figures were measured with).
//!
//! ```
//! use softtouch_core::example::arm3;
//! let chain = arm3::<f64>().unwrap();
//! # let _ = chain;
//! ```

use nalgebra::{Matrix3, Vector3};

use crate::dynamics::{Link, LinkChain};
use crate::{Error, Real};

/// Coulomb friction per joint of [`arm3`] (link side), N·m.
pub const ARM3_COULOMB: [f64; 3] = [0.5, 0.5, 0.3];
/// Smoothing speed of [`ARM3_COULOMB`], rad/s.
pub const ARM3_COULOMB_SPEED: f64 = 0.01;
/// Mass of [`arm3`]'s tool, kg.
pub const ARM3_TOOL_MASS: f64 = 1.0;
/// Position of [`arm3`]'s tool on the forearm (last link's frame), m.
pub const ARM3_TOOL_POSITION: [f64; 3] = [0.3, 0.0, 0.0];

/// Solid cylinder inertia about its centre, axis along `axis` (0 x, 1 y, 2 z).
fn cylinder<T: Real>(mass: T, radius: T, length: T, axis: usize) -> Matrix3<T> {
    let along = T::of(0.5) * mass * radius * radius;
    let across = mass * (T::of(3.0) * radius * radius + length * length) / T::of(12.0);
    let mut d = Vector3::new(across, across, across);
    if let Some(v) = d.get_mut(axis) {
        *v = along;
    }
    Matrix3::from_diagonal(&d)
}

/// The three links of the arm, without the tool.
pub fn arm3_links<T: Real>() -> [Link<T>; 3] {
    let v = |x: f64, y: f64, z: f64| Vector3::new(T::of(x), T::of(y), T::of(z));
    [
        // Base yaw about z; the column (0.25 m, r = 0.06 m).
        Link {
            origin_rotation: Matrix3::identity(),
            origin_translation: v(0.0, 0.0, 0.05),
            axis: Vector3::z(),
            mass: T::of(4.0),
            com: v(0.0, 0.0, 0.12),
            inertia: cylinder(T::of(4.0), T::of(0.06), T::of(0.25), 2),
            coulomb: T::of(ARM3_COULOMB[0]),
        },
        // Shoulder pitch about y at the column top; upper arm along x (0.4 m, r = 0.04 m).
        Link {
            origin_rotation: Matrix3::identity(),
            origin_translation: v(0.0, 0.0, 0.25),
            axis: Vector3::y(),
            mass: T::of(2.5),
            com: v(0.2, 0.0, 0.0),
            inertia: cylinder(T::of(2.5), T::of(0.04), T::of(0.4), 0),
            coulomb: T::of(ARM3_COULOMB[1]),
        },
        // Elbow pitch about y at the upper arm's end; forearm along x (0.3 m, r = 0.03 m).
        Link {
            origin_rotation: Matrix3::identity(),
            origin_translation: v(0.4, 0.0, 0.0),
            axis: Vector3::y(),
            mass: T::of(1.2),
            com: v(0.15, 0.0, 0.0),
            inertia: cylinder(T::of(1.2), T::of(0.03), T::of(0.3), 0),
            coulomb: T::of(ARM3_COULOMB[2]),
        },
    ]
}

/// The arm with its 1 kg tool, validated ([`LinkChain::new`], [`LinkChain::with_payload`]).
pub fn arm3<T: Real>() -> Result<LinkChain<T, 3>, Error> {
    let [x, y, z] = ARM3_TOOL_POSITION;
    LinkChain::new(
        arm3_links(),
        Vector3::new(T::zero(), T::zero(), T::of(-9.81)),
        T::of(ARM3_COULOMB_SPEED),
    )?
    .with_payload(
        T::of(ARM3_TOOL_MASS),
        Vector3::new(T::of(x), T::of(y), T::of(z)),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_arm_is_valid_in_both_scalars_and_the_f32_one_is_the_f64_one_rounded() {
        assert!(arm3::<f64>().is_ok());
        assert!(arm3::<f32>().is_ok());
        let l64 = arm3_links::<f64>();
        let l32 = arm3_links::<f32>();
        for (a, b) in l64.iter().zip(l32.iter()) {
            assert!((a.mass as f32 - b.mass).abs() <= f32::EPSILON * b.mass);
            for k in 0..9 {
                let (x, y) = (a.inertia[k] as f32, b.inertia[k]);
                assert!((x - y).abs() <= 4.0 * f32::EPSILON * y.abs().max(1e-6));
            }
        }
    }
}
