//! Scenarios: the paper's experiment on the simulated arm, one method at a time.
//!
//! The elbow ([`PAPER_JOINT`]) starts at rest at [`PAPER_START_POSE`] and approaches the
//! surface at `approach_speed` (-0.25 rad/s, link side, reached after a 0.2 s ramp); the
//! other joints hold their start angles. The plate is placed so the tool touches it at
//! about 3.3 s. The controller is [`softtouch_core::supervisor::Controller`] at
//! `control_dt`, fed the simulated sensors, with the arm's URDF as its model.
//!
//! | method | what runs |
//! |---|---|
//! | `position` | D-PD only: the reference goes `position_overtravel` past the planned touch angle and stays |
//! | `hybrid` | D-PD, then I-PD at the switch with the integrator at zero (the paper's baseline, Fig. 7-10) |
//! | `init` | as `hybrid`, the integrator initialised by eq. 9-10 |
//! | `brake` | as `hybrid`, with the brake input (Fig. 12) |
//! | `proposed` | both (Fig. 13-16) |
//! | `adaptive` | beyond the paper: in contact, the adaptive contact loop (`softtouch_core::contact`): torque-level force control re-designed from an online stiffness estimate |
//!
//! A [`ScenarioConfig`] loads from TOML; every field is optional, with the defaults
//! documented on each field (run `softtouch run --print-config` for a full file).
//! The controller's settings are the core's configuration as is, in a `[controller]`
//! table with `ControllerConfig`'s field names, merged key by key over the method's
//! defaults ([`ScenarioConfig::base_controller`], [`controller_config`](crate::overrides::controller_config)):
//!
//! ```toml
//! env = "concrete"
//! method = "proposed"
//! force_ref = -20.0
//!
//! [controller]
//! speed_bandwidth = 120.0
//! compensate_delay = true
//! force = { k_fs3 = 0.04 }
//! limits = { contact_torque = 200.0, transient_torque = [150.0, 150.0, 150.0] }
//! ```
//!
//! # Which side the gains act on, and why the presets are what they are
//! The I-PD runs on the motor side by default (`controller.force_side = "motor"`): with an ideal speed
//! loop the force loop is eq. 6 with `K = K_en / R_g` (derivation in
//! `softtouch_core::force`). The force feedback `W_Ffb = K_fs3 τ̂_ext` then closes a loop of
//! gain `K_fs3 K_en / R_g`: 25 rad/s for concrete at the elbow (K_en = 5.1e4 N·m/rad,
//! R_g = 100), 0.5 rad/s for styrofoam, inside the 100 rad/s speed loop for every preset.
//! On the link side the same gains give 2,500 rad/s on concrete, beyond any speed loop,
//! and the touch chatters (85 separations in 10 s, `force_side = "link"`).
//!
//! Two effects the ideal-speed-loop formula hides, both visible in the benchmark:
//! - in contact the speed loop's integrator acts as a position servo of stiffness `k_i`
//!   (its integral gain, link side) in series with the joint spring and the surface, so
//!   on a surface stiffer than the joint the force loop sees a lower `K` than `K_en / R_g`
//!   and settles more slowly than eq. 6 predicts;
//! - the impact peak has a physical floor (reported as `floor_ratio`, see
//!   [`crate::metrics`]) that no switching logic removes: the switch at `F_th` comes after
//!   most of the impact.
//!
//! The presets model what a real "concrete" contact is: a stiff contact (5e5 N/m) in
//! series with the plate's mount (3e5 N/m) and, through the arm, the joint spring, so the
//! joint-space stiffness is 5.1e4 N·m/rad rather than the 1e8 of bare concrete. Styrofoam
//! (1.1e3 N·m/rad) and cardboard (1.3e3 elastic, 5e2 while crushing) are soft.

//!
//! Modules: [`config`] (the TOML config and its validation), [`faults`] (fault injection),
//! [`run`] (the run loop), [`record`] (what a run records), [`impact_trace`] (the touch at
//! the physics rate, for the figures), [`paper`] (the paper's constants).

pub mod config;
pub mod faults;
pub mod impact_trace;
pub mod paper;
pub mod record;
mod run;

pub use config::{
    CustomSurface, EnvName, Method, ScenarioConfig, SensorConfig, MAX_PHYSICS_STEPS_PER_PERIOD,
    MIN_CONTROL_DT,
};
pub use faults::{FaultEvent, FaultKind};
pub use impact_trace::{ImpactTrace, IMPACT_LEAD, IMPACT_WINDOW};
pub use paper::ADAPTIVE_FRICTION_FILTER;
pub use record::{Record, Records, ScenarioResult};
pub use run::{run, run_with_controller_model, Scenario};
