//! # softtouch-sim
//!
//! The testbed of softtouch: a 3-DOF flexible-joint industrial arm (the repository's
//! `urdf/arm3.urdf` and `urdf/arm3.drive.toml`) simulated with rapier3d-f64, one motor rotor per
//! joint coupled to its link through a torsional spring-damper (the two-inertia model of
//! Shimada, Ohishi et al., AMC 2010), current loops, a sensor model and spring-damper plates
//! to touch.
//!
//! ```no_run
//! use softtouch_sim::{ArmModel, EnvironmentConfig, Sim, SimOptions};
//! let model = ArmModel::bundled();
//! let mut sim = Sim::new(&model, EnvironmentConfig::concrete(), SimOptions::default()).unwrap();
//! let hold = sim.holding_current();
//! let sensors = sim.step(hold); // one 1 ms control period
//! let truth = sim.truth();
//! # let _ = (sensors, truth);
//! ```
//!
//! Modules, one concept each: [`model`] (URDF + drive file → [`ArmModel`]), `arm` (the
//! rapier multibody, internal), `reduced` (the optional joint-coordinate link integrator,
//! internal), [`actuator`] (current loop), [`sensor`] (encoder, current
//! noise, delay, seeded RNG), [`environment`] (plates and presets), [`sim`] (the loop),
//! [`impact`] (the impact floor), [`metrics`] (the touch benchmark's metrics).
//!
//! Units are SI throughout: m, kg, s, rad, N, N·m, A. Motor-side quantities (motor angle,
//! rotor inertia) are on the motor shaft; torques, stiffnesses and link quantities are on the
//! link side.
//!
//! ## Sign conventions
//!
//! Pitch axes are `(0, −1, 0)`: a positive shoulder or elbow angle raises the distal link.
//! Joint torques are generalized forces on the link angles. Load torques (gravity
//! [`ArmModel::gravity_torque`], contact [`GroundTruth::contact_torque`]) are what the drive
//! must supply: the paper's `τ_L'`, so in static equilibrium `τ_S = c(q) + τ_ext`, and
//! pushing into the surface in a joint's negative direction gives a negative `τ_ext`.
//!
//! ## Limitations
//!
//! - Serial chains of exactly three revolute joints (fixed joints are lumped); no branches,
//!   no prismatic joints, fixed base.
//! - Joint limits from the URDF are read but not enforced (no end stops); the sim's user
//!   keeps the arm inside them.
//! - One contact: the tool sphere against one frictionless plane (no tangential friction,
//!   no other link–environment or self collisions); the plate moves only along its normal.
//!   The contact is explicit (penalty), so the physics step must resolve the contact
//!   frequency: the default step is validated for the presets only; a much stiffer custom
//!   surface needs a smaller `physics_dt`.
//! - Coulomb friction is smoothed (`tanh(ω/ω_s)`, `ω_s` from the drive file): no true
//!   stiction; a link creeps under a load below the friction level.
//! - Gear backlash, torque ripple, hysteresis of the harmonic drive stiffness (its
//!   piecewise-linear K1/K2/K3 curve), temperature effects and the amplifier's voltage limit
//!   are not modelled; the current loop is a first-order lag with saturation.
//! - Sensors: no encoder noise or eccentricity, only quantisation; the current noise is
//!   white Gaussian.
//! - [`Sim::set_pose`] resets the link speeds to zero; rapier's body velocities are refreshed
//!   at the next step.

pub mod actuator;
pub(crate) mod arm;
pub mod brake;
pub mod controller;
pub mod environment;
pub mod error;
pub mod identify;
pub mod impact;
pub mod metrics;
pub mod model;
pub mod overrides;
pub mod predict;
pub(crate) mod reduced;
pub mod scenario;
pub mod schema;
pub mod sensor;
pub mod sim;

pub use environment::{EnvironmentConfig, Placement, Plate, Surface, SurfaceParams};
pub use error::SimError;
pub use metrics::Metrics;
pub use model::{ArmModel, DriveParams, Frame, JointModel, ToolTip, NJ};
pub use scenario::{
    run, run_with_controller_model, EnvName, Method, Record, Records, Scenario, ScenarioConfig,
    ScenarioResult,
};
pub use sensor::{SensorOptions, Sensors};
pub use sim::{ContactStats, GroundTruth, LinkIntegrator, Sim, SimOptions, DEFAULT_PHYSICS_DT};
