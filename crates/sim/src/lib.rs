//! softtouch-sim (work in progress)
pub mod arm;
pub mod error;
pub mod model;
pub use error::SimError;
pub use model::ArmModel;
