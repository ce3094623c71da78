#![no_std]
#![forbid(unsafe_code)]
//! softtouch-core: see the crate README.

pub mod error;
pub mod scalar;

pub use error::Error;
pub use scalar::Real;
pub mod drive;
pub use drive::JointDrive;
pub mod design;
pub mod dynamics;
pub mod force;
mod linalg;
pub mod observer;
pub mod plant;
pub mod position;
pub mod speed_loop;
pub mod supervisor;
