//! The paper's experiment as constants (Shimada, Ohishi et al., AMC 2010): what the
//! scenario's defaults and its reference are made of. The controller's own defaults
//! (Table II gains, bandwidths, brake) are the core's (`ControllerConfig::new`).

/// Approach speed of the elbow, rad/s (link side, towards the surface): the one
/// definition is the environment's, which places the plate for it.
pub use crate::environment::PAPER_SPEED;

/// Time the reference takes to ramp from rest to the approach speed, s.
pub const APPROACH_RAMP: f64 = 0.2;

/// `F_ref`, N·m (pushing: negative).
pub const FORCE_REF: f64 = -20.0;

/// `F_th`, the switching threshold, N·m (same sign as [`FORCE_REF`]).
pub const SWITCH_THRESHOLD: f64 = -15.0;

/// `position` method: how far past the planned touch angle the reference goes, rad.
pub const POSITION_OVERTRAVEL: f64 = 0.02;

/// The `adaptive` method's friction-speed low-pass, s
/// (`ControllerConfig::friction_speed_filter`): in contact it keeps the estimate's
/// friction term from following the noise of `ω̂_L` (the paper's methods keep 0).
pub const ADAPTIVE_FRICTION_FILTER: f64 = 0.01;
