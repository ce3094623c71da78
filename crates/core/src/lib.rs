#![no_std]
#![forbid(unsafe_code)]
//! softtouch-core: see the crate README.

pub mod error;
pub mod scalar;

pub use error::Error;
pub use scalar::Real;
pub mod drive;
pub use drive::JointDrive;
pub mod dynamics;
pub use dynamics::{DecoupledJoints, Link, LinkChain, ManipulatorModel};
