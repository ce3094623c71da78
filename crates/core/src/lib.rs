#![no_std]
#![forbid(unsafe_code)]
//! # softtouch-core
//!
//! Sensorless touch and force control of flexible-joint robots, after Shimada, Ohishi
//! et al., "Smooth Touch and Force Control to Unknown Environment without Force Sensor
//! for Industrial Robot" (IEEE AMC 2010). `#![no_std]`, no `alloc`, no `unsafe`; generic
//! over the scalar ([`Real`]: `f32` on a motor-drive MCU, `f64` in simulation) and over
//! the joint count (const generics, fixed-size state only).
//!
//! One concept per module, configuration separate from state:
//!
//! | module | what | paper |
//! |---|---|---|
//! | [`drive`] | two-inertia joint parameters | Fig. 1-2 |
//! | [`observer`] | state and disturbance observer per joint | Sec. II, Fig. 1 |
//! | [`dynamics`] | RNEA / CRBA manipulator dynamics, the model trait | eq. 1 |
//! | [`supervisor`] | the controller: configuration, designs, reaction force observer ([`supervisor::reaction_force`]), hybrid switching, brake, input checks and faults (one file each, all re-exported) | eq. 2-5, 9-10, Fig. 5, 12 |
//! | [`speed_loop`] | PI speed loop with torsion state feedback, feed-forward | Fig. 2 |
//! | [`position`] | D-PD position control (and the P-PI baseline) | Fig. 6 |
//! | [`force`] | I-PD force control | Sec. III-A, Fig. 11 |
//! | [`design`] | force-loop analysis and gain design | eq. 6-8 |
//! | [`contact`] | adaptive contact loop: torque-level force control on an online stiffness estimate | beyond the paper |
//! | [`predict`] | the whole touch of one joint predicted on the controller's own models | — |
//! | [`plant`] | no_std reference plant: two-inertia joints and walls | — |
//! | [`scalar`] | the scalar trait and a libm-free `sin_cos` | — |
//!
//! Every constructor validates its configuration into the small `Copy` [`Error`];
//! [`supervisor::Controller::step`] never allocates, never panics, and always returns a
//! finite current within each drive's limit (a bad measurement latches the fault mode,
//! whose output is zero current).
//!
//! ## Example
//! ```
//! use nalgebra::SVector;
//! use softtouch_core::{DecoupledJoints, JointDrive};
//! use softtouch_core::supervisor::{Controller, ControllerConfig, Measurement, Reference};
//!
//! let drive = JointDrive::example();
//! let mut cfg = ControllerConfig::new(1e-3, [drive]);
//! cfg.force_joints = [true]; // may switch to force control (F_ref = -20 N·m, F_th = -15 N·m)
//! let model = DecoupledJoints::new(SVector::from([drive.link_inertia]), SVector::zeros(),
//!                                  SVector::zeros(), 0.01).unwrap();
//! let mut ctl = Controller::new(cfg, model).unwrap();
//! let meas = Measurement { motor_angle: SVector::from([30.0]), current: SVector::zeros() };
//! ctl.reset(&meas.motor_angle);
//! let reference = Reference { position: SVector::from([0.3]), velocity: SVector::zeros() };
//! let out = ctl.step(&meas, &reference);
//! assert!(out.current[0].abs() <= drive.current_limit);
//! ```
//!
//! ## Limitations
//! - Revolute joints in a serial chain; rotor inertia of downstream motors is not in H.
//! - One speed loop design (all four poles at `-ω_s`); gains can be set by hand instead.
//! - The observer assumes a constant load disturbance between samples (its bandwidth
//!   sets how fast a changing load is tracked).
//! - Fault mode outputs zero current: the drive must provide a holding brake / STO.
//! - Force control is per joint (joint-space torques), as in the paper; no Cartesian
//!   force control.

pub mod contact;
pub mod design;
pub mod drive;
pub mod dynamics;
pub mod error;
pub mod example;
mod f64_exact;
pub mod force;
mod linalg;
pub mod observer;
pub mod plant;
pub mod position;
pub mod predict;
pub mod scalar;
#[cfg(feature = "serde")]
mod serde_array;
pub mod speed_loop;
pub mod supervisor;

pub use drive::JointDrive;
pub use dynamics::{
    ChainParts, DecoupledJoints, Link, LinkChain, LinkTerms, ManipulatorModel, RotationForm,
};
pub use error::Error;
pub use scalar::Real;
