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
//!
//! # Which side the gains act on, and why the presets are what they are
//! The I-PD runs on the motor side by default ([`SideConfig::Motor`]): with an ideal speed
//! loop the force loop is eq. 6 with `K = K_en / R_g` (derivation in
//! `softtouch_core::force`). The force feedback `W_Ffb = K_fs3 τ̂_ext` then closes a loop of
//! gain `K_fs3 K_en / R_g`: 25 rad/s for concrete at the elbow (K_en = 5.1e4 N·m/rad,
//! R_g = 100), 0.5 rad/s for styrofoam, inside the 100 rad/s speed loop for every preset.
//! On the link side the same gains give 2,500 rad/s on concrete, beyond any speed loop,
//! and the touch chatters (85 separations in 10 s, `SideConfig::Link`).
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

use std::fmt;
use std::path::Path;
use std::str::FromStr;

use nalgebra::SVector;
use serde::{Deserialize, Serialize};
use softtouch_core::contact::ContactLoopConfig;
use softtouch_core::force::{ForceGains, ForceSide};
use softtouch_core::supervisor::{
    Controller, ControllerConfig, ForceLaw, IntegratorInit, Measurement, Mode, Reference,
    StepOutput,
};
use softtouch_core::LinkChain;

use crate::controller::{perturbed_link_chain, with_payload, ModelError};
use crate::environment::{
    EnvironmentConfig, Surface, SurfaceParams, PAPER_JOINT, PAPER_START_POSE, PAPER_TOUCH_ANGLE,
};
use crate::error::SimError;
use crate::impact::PassiveImpact;
use crate::metrics::{Metrics, StreamingMetrics, TouchEvents};
use crate::model::{ArmModel, NJ};
use crate::sensor::{SensorOptions, Sensors};
use crate::sim::{Sim, SimOptions, DEFAULT_PHYSICS_DT};

/// The `adaptive` method's friction-speed low-pass, s
/// (`ControllerConfig::friction_speed_filter`): in contact it keeps the estimate's
/// friction term from following the noise of `ω̂_L` (the paper's methods keep 0).
pub const ADAPTIVE_FRICTION_FILTER: f64 = 0.01;

/// Smallest accepted `control_dt`, s (10 kHz, ten times the paper's loop): with the
/// 3,600 s limit on `duration` a run has at most 3.6e7 control periods.
pub const MIN_CONTROL_DT: f64 = 1e-4;

/// Largest accepted number of physics steps per control period (`control_dt / physics_dt`).
/// One control period then takes at most about 50 ms of wall time (about 5 µs per physics
/// step), so a run stops within that of a request (Ctrl-C), whatever the config.
pub const MAX_PHYSICS_STEPS_PER_PERIOD: usize = 10_000;

/// Whether a [`Scenario`] keeps every [`Record`] (for [`Scenario::records`] and
/// [`ScenarioResult::records`]) or only what the metrics need.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Records {
    /// Keep one [`Record`] per control period: memory grows with the run's length (about
    /// 350 bytes per period).
    #[default]
    Keep,
    /// Keep only the last record and the metrics' running state (a few MB at most, for
    /// the last 2 s of samples at the smallest `control_dt`): memory does not grow with the
    /// run's length. For callers that stream each record elsewhere (the CLI's log).
    Stream,
}

/// The methods of the benchmark: the paper's five and `adaptive`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// D-PD position control only.
    Position,
    /// Switching with the integrator at zero (baseline).
    Hybrid,
    /// Switching with the integrator initialisation of eq. 9-10.
    Init,
    /// Switching with the brake input.
    Brake,
    /// Initialisation and brake (the paper's proposal).
    Proposed,
    /// The adaptive contact loop (beyond the paper; `softtouch_core::contact`).
    Adaptive,
}

impl Method {
    /// All methods, in the benchmark's order: the paper's five, then `adaptive`.
    pub const ALL: [Method; 6] = [
        Method::Position,
        Method::Hybrid,
        Method::Init,
        Method::Brake,
        Method::Proposed,
        Method::Adaptive,
    ];

    /// The method's name as written in configs and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Method::Position => "position",
            Method::Hybrid => "hybrid",
            Method::Init => "init",
            Method::Brake => "brake",
            Method::Proposed => "proposed",
            Method::Adaptive => "adaptive",
        }
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Method {
    type Err = SimError;
    fn from_str(s: &str) -> Result<Self, SimError> {
        Method::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| {
                SimError::bad(
                    "scenario",
                    "method",
                    format!(
                        "unknown method {s:?} (expected position, hybrid, init, brake, proposed or adaptive)"
                    ),
                )
            })
    }
}

/// The environment presets by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EnvName {
    /// Free space.
    None,
    /// Stiff (K_en ≈ 5e4 N·m/rad at the elbow).
    Concrete,
    /// Soft elastic (≈ 1e3 N·m/rad).
    Styrofoam,
    /// Soft, crushable (≈ 1.3e3 N·m/rad, yields at 25 N).
    Cardboard,
    /// The `[custom]` table's parameters.
    Custom,
}

impl EnvName {
    /// The three surfaces of the paper.
    pub const PAPER: [EnvName; 3] = [EnvName::Concrete, EnvName::Styrofoam, EnvName::Cardboard];

    /// The name as written in configs and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            EnvName::None => "none",
            EnvName::Concrete => "concrete",
            EnvName::Styrofoam => "styrofoam",
            EnvName::Cardboard => "cardboard",
            EnvName::Custom => "custom",
        }
    }
}

impl fmt::Display for EnvName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for EnvName {
    type Err = SimError;
    fn from_str(s: &str) -> Result<Self, SimError> {
        [EnvName::None, EnvName::Concrete, EnvName::Styrofoam, EnvName::Cardboard, EnvName::Custom]
            .into_iter()
            .find(|e| e.name() == s)
            .ok_or_else(|| {
                SimError::bad(
                    "scenario",
                    "env",
                    format!("unknown environment {s:?} (expected none, concrete, styrofoam, cardboard or custom)"),
                )
            })
    }
}

/// A custom surface (used when `env = "custom"`). Defaults are the styrofoam preset's.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CustomSurface {
    /// Contact spring between tool and plate, N/m. Default 4e3.
    pub contact_stiffness: f64,
    /// Contact damping, N·s/m. Default 40.
    pub contact_damping: f64,
    /// Plate mass, kg. Default 0.5.
    pub plate_mass: f64,
    /// Mount spring of the plate, N/m. Default 2e5.
    pub mount_stiffness: f64,
    /// Mount damping, N·s/m. Default 400.
    pub mount_damping: f64,
    /// Force above which the surface crushes, N (none: elastic). Default none.
    pub yield_force: Option<f64>,
    /// Stiffness while crushing, N/m. Default 0.
    pub hardening_stiffness: f64,
}

impl Default for CustomSurface {
    fn default() -> Self {
        let p = Surface::Styrofoam
            .params()
            .expect("styrofoam has parameters");
        CustomSurface {
            contact_stiffness: p.contact_stiffness,
            contact_damping: p.contact_damping,
            plate_mass: p.plate_mass,
            mount_stiffness: p.mount_stiffness,
            mount_damping: p.mount_damping,
            yield_force: p.yield_force,
            hardening_stiffness: p.hardening_stiffness,
        }
    }
}

impl From<SurfaceParams> for CustomSurface {
    fn from(p: SurfaceParams) -> Self {
        CustomSurface {
            contact_stiffness: p.contact_stiffness,
            contact_damping: p.contact_damping,
            plate_mass: p.plate_mass,
            mount_stiffness: p.mount_stiffness,
            mount_damping: p.mount_damping,
            yield_force: p.yield_force,
            hardening_stiffness: p.hardening_stiffness,
        }
    }
}

/// Sensor settings (see [`SensorOptions`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensorConfig {
    /// Encoder counts per motor revolution (0: no quantisation). Default 131072.
    pub encoder_counts: u64,
    /// Current noise, A rms. Default 0.01.
    pub current_noise_rms: f64,
    /// Measurement delay, control periods. Default 1.
    pub delay_samples: usize,
}

impl Default for SensorConfig {
    fn default() -> Self {
        let s = SensorOptions::default();
        SensorConfig {
            encoder_counts: s.encoder_counts,
            current_noise_rms: s.current_noise_rms,
            delay_samples: s.delay_samples,
        }
    }
}

/// I-PD gains (Table II defaults).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ForceGainsConfig {
    /// `K_fsP1`, 1/s. Default 0.5.
    pub k_fsp1: f64,
    /// `K_fsD1`. Default 0.005.
    pub k_fsd1: f64,
    /// `K_fs2`, rad/(N·m·s²). Default 0.08.
    pub k_fs2: f64,
    /// `K_fs3`, rad/(N·m·s). Default 0.05.
    pub k_fs3: f64,
}

impl Default for ForceGainsConfig {
    fn default() -> Self {
        let g = ForceGains::default();
        ForceGainsConfig {
            k_fsp1: g.k_fsp1,
            k_fsd1: g.k_fsd1,
            k_fs2: g.k_fs2,
            k_fs3: g.k_fs3,
        }
    }
}

/// Which side the I-PD gains act on (`"motor"` or `"link"`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum SideConfig {
    /// Motor side (default): eq. 6 with `K_en / R_g`.
    #[default]
    Motor,
    /// Link side: eq. 6 with `K_en`; chatters on stiff surfaces with the paper's gains.
    Link,
}

/// What a [`FaultEvent`] does.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultKind {
    /// The joint's measured motor angle is NaN.
    Nan,
    /// The joint's measured motor angle is +infinity.
    Inf,
    /// The encoder jumps by `value` counts (motor side) and stays off by that much.
    EncoderJump,
    /// The encoder reading freezes at its last value.
    FrozenEncoder,
    /// The measured current is off by `value` A.
    CurrentOffset,
    /// The controller misses its periods: the last command is held.
    MissedPeriod,
    /// The surface disappears (from `at` on; `duration` ignored).
    RemoveSurface,
}

/// A fault injected into a run, from `at` for `duration` (0: one control period).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultEvent {
    /// What happens.
    pub kind: FaultKind,
    /// When it starts, s.
    pub at: f64,
    /// How long it lasts, s. Default 0 (one control period).
    #[serde(default)]
    pub duration: f64,
    /// Which joint's sensor (0-based). Default 2 (the elbow).
    #[serde(default = "default_fault_joint")]
    pub joint: usize,
    /// Counts for `encoder_jump`, A for `current_offset`. Default 0.
    #[serde(default)]
    pub value: f64,
}

fn default_fault_joint() -> usize {
    PAPER_JOINT
}

impl FaultEvent {
    fn active(&self, t: f64, dt: f64) -> bool {
        t >= self.at - 1e-9 && t < self.at + self.duration.max(dt) - 1e-9
    }
}

/// One scenario. Every field has a default; a TOML file needs only what it changes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ScenarioConfig {
    /// Environment preset. Default `concrete`.
    pub env: EnvName,
    /// Parameters when `env = "custom"`.
    pub custom: CustomSurface,
    /// Method. Default `adaptive` (the paper's five name themselves; `paper` builds them).
    pub method: Method,
    /// Simulated time, s. Default 10.
    pub duration: f64,
    /// Seed of the sensor noise. Default 0.
    pub seed: u64,
    /// Control period, s. Default 1e-3.
    pub control_dt: f64,
    /// Physics step, s (a divisor of `control_dt`). Default 5e-4 (validated by the
    /// convergence test).
    pub physics_dt: f64,
    /// Approach speed of the elbow, rad/s (link side, negative: towards the surface).
    /// Default -0.25.
    pub approach_speed: f64,
    /// `F_ref`, N·m. Default -20.
    pub force_ref: f64,
    /// `F_th`, N·m (same sign as `F_ref`). Default -15.
    pub switch_threshold: f64,
    /// I-PD gains. Default Table II.
    pub force_gains: ForceGainsConfig,
    /// Side of the I-PD gains. Default `motor`.
    pub force_side: SideConfig,
    /// Brake input duration for `brake`/`proposed`, s. Default 0.2.
    pub brake_duration: f64,
    /// Brake input gain. Default 1.
    pub brake_gain: f64,
    /// Observer bandwidth, rad/s. Default 300.
    pub observer_bandwidth: f64,
    /// Speed-loop pole location, rad/s. Default 100.
    pub speed_bandwidth: f64,
    /// `adaptive` method: where the contact loop's three poles go, rad/s. Default 30.
    pub contact_bandwidth: f64,
    /// Allowed transient (impact) torque at every joint, N·m (`SafetyLimits::transient_torque`):
    /// the controller caps the approach speed so that hitting a surface of
    /// `worst_case_stiffness` stays under it, and a scenario whose `approach_speed` is
    /// above that cap is refused. Default none (off).
    pub transient_torque: Option<f64>,
    /// The stiffest surface the arm may meet, N·m/rad (joint space), for
    /// `transient_torque`. Default 1e6.
    pub worst_case_stiffness: f64,
    /// Control on the observer's estimate predicted one period ahead, for the sensors'
    /// one period of delay (`ControllerConfig::compensate_delay`): widens the accepted
    /// speed-loop bandwidths to `0.15/control_dt`. Default false.
    pub compensate_delay: bool,
    /// `position` method: how far past the planned touch angle the reference goes, rad.
    /// Default 0.02.
    pub position_overtravel: f64,
    /// Errors in the controller's model. Default none.
    pub model_error: ModelError,
    /// Sensor model.
    pub sensor: SensorConfig,
    /// Faults to inject (`[[faults]]` tables). Default none.
    pub faults: Vec<FaultEvent>,
    /// Whether the drives have holding brakes that a controller fault drops
    /// ([`crate::brake`]). Default true.
    pub holding_brake: bool,
    /// Time from a controller fault to the holding brakes' clamp, s. Default 0.02.
    pub holding_brake_delay: f64,
}

impl Default for ScenarioConfig {
    fn default() -> Self {
        ScenarioConfig {
            env: EnvName::Concrete,
            custom: CustomSurface::default(),
            method: Method::Adaptive,
            duration: 10.0,
            seed: 0,
            control_dt: 1e-3,
            physics_dt: DEFAULT_PHYSICS_DT,
            approach_speed: -0.25,
            force_ref: -20.0,
            switch_threshold: -15.0,
            force_gains: ForceGainsConfig::default(),
            force_side: SideConfig::Motor,
            brake_duration: 0.2,
            brake_gain: 1.0,
            observer_bandwidth: 300.0,
            speed_bandwidth: 100.0,
            contact_bandwidth: ContactLoopConfig::default().bandwidth,
            compensate_delay: false,
            transient_torque: None,
            worst_case_stiffness: 1e6,
            position_overtravel: 0.02,
            model_error: ModelError::default(),
            sensor: SensorConfig::default(),
            faults: Vec::new(),
            holding_brake: true,
            holding_brake_delay: crate::brake::DEFAULT_ENGAGE_DELAY,
        }
    }
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

fn check(ok: bool, field: &str, reason: String) -> Result<(), SimError> {
    if ok {
        Ok(())
    } else {
        Err(SimError::bad("scenario", field, reason))
    }
}

impl ScenarioConfig {
    /// The paper's experiment for `env` and `method`, everything else default.
    pub fn paper(env: EnvName, method: Method) -> Self {
        ScenarioConfig {
            env,
            method,
            ..Default::default()
        }
    }

    /// Parses a TOML scenario; `file` names it in errors.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Self, SimError> {
        let cfg: ScenarioConfig = toml::from_str(text).map_err(|e| {
            let line = e
                .span()
                .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1);
            SimError::Scenario {
                file: file.to_string(),
                message: match line {
                    Some(l) => format!("line {l}: {}", one_line(e.message())),
                    None => one_line(e.message()),
                },
            }
        })?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Reads and parses a TOML scenario file.
    pub fn load(path: &Path) -> Result<Self, SimError> {
        let text = std::fs::read_to_string(path).map_err(|source| SimError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// The config as TOML (every field).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// Checks ranges that the sim and the controller would otherwise reject later.
    pub fn validate(&self) -> Result<(), SimError> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        let nonneg = |v: f64| v.is_finite() && v >= 0.0;
        check(
            pos(self.duration) && self.duration <= 3600.0,
            "duration",
            format!("must be in (0, 3600] s (got {})", self.duration),
        )?;
        check(
            pos(self.control_dt) && self.control_dt >= MIN_CONTROL_DT && self.control_dt <= 0.1,
            "control_dt",
            format!(
                "must be in [{MIN_CONTROL_DT:e}, 0.1] s (got {:e})",
                self.control_dt
            ),
        )?;
        check(
            pos(self.physics_dt) && self.physics_dt <= self.control_dt,
            "physics_dt",
            format!("must be in (0, control_dt] (got {})", self.physics_dt),
        )?;
        let per_period = self.control_dt / self.physics_dt;
        check(
            per_period <= MAX_PHYSICS_STEPS_PER_PERIOD as f64 * (1.0 + 1e-9),
            "physics_dt",
            format!(
                "{:e} s gives {per_period:.0} physics steps per control period of {:e} s: at most {MAX_PHYSICS_STEPS_PER_PERIOD} (physics_dt >= {:e} s)",
                self.physics_dt,
                self.control_dt,
                self.control_dt / MAX_PHYSICS_STEPS_PER_PERIOD as f64
            ),
        )?;
        check(
            self.approach_speed.is_finite()
                && self.approach_speed < 0.0
                && self.approach_speed >= -5.0,
            "approach_speed",
            format!("must be in [-5, 0) rad/s (got {})", self.approach_speed),
        )?;
        check(
            self.force_ref.is_finite() && self.force_ref < 0.0,
            "force_ref",
            format!("must be negative (pushing), N·m (got {})", self.force_ref),
        )?;
        check(
            self.switch_threshold.is_finite() && self.switch_threshold < 0.0,
            "switch_threshold",
            format!("must be negative, N·m (got {})", self.switch_threshold),
        )?;
        let g = &self.force_gains;
        for (v, name) in [
            (g.k_fsp1, "force_gains.k_fsp1"),
            (g.k_fsd1, "force_gains.k_fsd1"),
            (g.k_fs3, "force_gains.k_fs3"),
        ] {
            check(
                nonneg(v),
                name,
                format!("must be finite and >= 0 (got {v})"),
            )?;
        }
        check(
            pos(g.k_fs2),
            "force_gains.k_fs2",
            format!("must be finite and > 0 (got {})", g.k_fs2),
        )?;
        check(
            nonneg(self.brake_duration),
            "brake_duration",
            format!("must be finite and >= 0 (got {})", self.brake_duration),
        )?;
        check(
            nonneg(self.brake_gain),
            "brake_gain",
            format!("must be finite and >= 0 (got {})", self.brake_gain),
        )?;
        check(
            pos(self.observer_bandwidth),
            "observer_bandwidth",
            format!("must be finite and > 0 (got {})", self.observer_bandwidth),
        )?;
        check(
            pos(self.speed_bandwidth),
            "speed_bandwidth",
            format!("must be finite and > 0 (got {})", self.speed_bandwidth),
        )?;
        let (high, high_compensated) = softtouch_core::supervisor::SPEED_BANDWIDTH_RANGE;
        let highest = if self.compensate_delay {
            high_compensated
        } else {
            high
        } / self.control_dt;
        check(
            self.speed_bandwidth <= highest,
            "speed_bandwidth",
            format!(
                "{} rad/s is above {highest:.0} rad/s, where the loop with one period of \
                 measurement delay is unstable{}",
                self.speed_bandwidth,
                if self.compensate_delay {
                    ""
                } else {
                    " (compensate_delay = true allows up to 0.15/control_dt)"
                }
            ),
        )?;
        check(
            self.transient_torque.is_none_or(pos),
            "transient_torque",
            format!(
                "must be finite and > 0 N·m (got {:?})",
                self.transient_torque
            ),
        )?;
        check(
            pos(self.worst_case_stiffness),
            "worst_case_stiffness",
            format!(
                "must be finite and > 0 N·m/rad (got {})",
                self.worst_case_stiffness
            ),
        )?;
        check(
            pos(self.contact_bandwidth) && self.contact_bandwidth <= 1e3,
            "contact_bandwidth",
            format!(
                "must be in (0, 1000] rad/s (got {})",
                self.contact_bandwidth
            ),
        )?;
        check(
            nonneg(self.position_overtravel),
            "position_overtravel",
            format!("must be finite and >= 0 (got {})", self.position_overtravel),
        )?;
        let m = &self.model_error;
        check(
            pos(m.mass_scale) && m.mass_scale <= 10.0,
            "model_error.mass_scale",
            format!("must be in (0, 10] (got {})", m.mass_scale),
        )?;
        check(
            nonneg(m.friction_scale) && m.friction_scale <= 10.0,
            "model_error.friction_scale",
            format!("must be in [0, 10] (got {})", m.friction_scale),
        )?;
        check(
            nonneg(m.payload_mass) && m.payload_mass <= 50.0,
            "model_error.payload_mass",
            format!("must be in [0, 50] kg (got {})", m.payload_mass),
        )?;
        check(
            nonneg(self.sensor.current_noise_rms),
            "sensor.current_noise_rms",
            format!(
                "must be finite and >= 0 (got {})",
                self.sensor.current_noise_rms
            ),
        )?;
        check(
            nonneg(self.holding_brake_delay) && self.holding_brake_delay <= 1.0,
            "holding_brake_delay",
            format!("must be in [0, 1] s (got {})", self.holding_brake_delay),
        )?;
        check(
            self.sensor.delay_samples <= 100,
            "sensor.delay_samples",
            format!("must be <= 100 (got {})", self.sensor.delay_samples),
        )?;
        for (k, f) in self.faults.iter().enumerate() {
            check(
                f.at.is_finite() && f.at >= 0.0,
                &format!("faults[{k}].at"),
                format!("must be finite and >= 0 s (got {})", f.at),
            )?;
            check(
                nonneg(f.duration),
                &format!("faults[{k}].duration"),
                format!("must be finite and >= 0 s (got {})", f.duration),
            )?;
            check(
                f.joint < NJ,
                &format!("faults[{k}].joint"),
                format!("must be 0, 1 or 2 (got {})", f.joint),
            )?;
            check(
                f.value.is_finite(),
                &format!("faults[{k}].value"),
                format!("must be finite (got {})", f.value),
            )?;
        }
        if self.env == EnvName::Custom {
            self.surface_params().map(|p| p.validate()).transpose()?;
        }
        Ok(())
    }

    fn surface_params(&self) -> Option<SurfaceParams> {
        let c = &self.custom;
        Some(SurfaceParams {
            contact_stiffness: c.contact_stiffness,
            contact_damping: c.contact_damping,
            plate_mass: c.plate_mass,
            mount_stiffness: c.mount_stiffness,
            mount_damping: c.mount_damping,
            yield_force: c.yield_force,
            hardening_stiffness: c.hardening_stiffness,
        })
    }

    /// The environment this config describes (at the paper's place).
    pub fn environment(&self) -> EnvironmentConfig {
        match self.env {
            EnvName::None => EnvironmentConfig::none(),
            EnvName::Concrete => EnvironmentConfig::concrete(),
            EnvName::Styrofoam => EnvironmentConfig::styrofoam(),
            EnvName::Cardboard => EnvironmentConfig::cardboard(),
            EnvName::Custom => {
                EnvironmentConfig::custom(self.surface_params().unwrap_or(SurfaceParams {
                    contact_stiffness: 1.0,
                    contact_damping: 0.0,
                    plate_mass: 1.0,
                    mount_stiffness: 1.0,
                    mount_damping: 0.0,
                    yield_force: None,
                    hardening_stiffness: 0.0,
                }))
            }
        }
    }

    /// Number of control steps.
    pub fn steps(&self) -> usize {
        (self.duration / self.control_dt).round() as usize
    }
}

/// One control period of a run: the truth, the sensors, and what the controller did.
/// Angles rad, speeds rad/s, torques N·m, currents A; `[f64; 3]` per joint.
///
/// The serde field names are the log's and Python's channel names: [`crate::schema`]
/// derives the channel list (and everything built from it) from this struct's
/// `Serialize`, so a field added here appears in the MCAP log, the Python result and the
/// docs' schema; give it a unit and a description in [`crate::schema::describe`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Record {
    /// Simulated time at the end of the period, s (channel `time`).
    #[serde(rename = "time")]
    pub t: f64,
    /// True link angles.
    pub link_angle: [f64; NJ],
    /// True link speeds.
    pub link_speed: [f64; NJ],
    /// True motor angles (motor side).
    pub motor_angle: [f64; NJ],
    /// Measured motor angles (quantised, delayed) the controller saw.
    pub measured_motor_angle: [f64; NJ],
    /// Measured currents the controller saw.
    pub measured_current: [f64; NJ],
    /// Current commands.
    pub current_command: [f64; NJ],
    /// Position reference.
    pub reference: [f64; NJ],
    /// Observer's load angles.
    pub est_link_angle: [f64; NJ],
    /// Observer's load speeds.
    pub est_link_speed: [f64; NJ],
    /// Sensorless external torque (eq. 5).
    pub est_external_torque: [f64; NJ],
    /// True contact torque (joint space).
    pub contact_torque: [f64; NJ],
    /// Modes (`Mode::code`: 0 position, 1 force, 2 hold, 3 fault).
    pub mode: [u8; NJ],
    /// Why a joint holds (`HoldReason::code`: 0 not holding, 1 contact lost, 2 contact
    /// torque, 3 moving torque, 4 speed, 5 position, 6 chatter).
    pub hold: [u8; NJ],
    /// The controller's latched fault (`Fault::code`: 1 non-finite input, 2 implausible
    /// angle, 3 implausible current, 4 encoder jump, 5 non-finite reference, 6 non-finite
    /// output) on the joint it was found on (`Fault::joint`); 0 on the other joints and
    /// when the controller has not faulted. At most one joint is non-zero.
    pub fault: [u8; NJ],
    /// Touching joint: `W_int`, `W_Ffb`, `W_Pfb`, brake (force-side speed units).
    pub w_int: f64,
    /// See `w_int`.
    pub w_ffb: f64,
    /// See `w_int`.
    pub w_pfb: f64,
    /// See `w_int`.
    pub brake: f64,
    /// Touching joint's speed reference, rad/s (motor side).
    pub speed_ref: f64,
    /// Contact force magnitude, N.
    pub contact_force: f64,
    /// Plate deflection along its normal, m.
    pub plate_deflection: f64,
    /// Tool penetration into the surface, m.
    pub penetration: f64,
    /// Permanent crush depth, m.
    pub yielded_depth: f64,
}

/// A finished run.
#[derive(Clone, Debug)]
pub struct ScenarioResult {
    /// What was run.
    pub config: ScenarioConfig,
    /// One record per control period.
    pub records: Vec<Record>,
    /// The touch benchmark's metrics.
    pub metrics: Metrics,
    /// Index of the touching joint.
    pub touch_joint: usize,
    /// Joint names from the URDF.
    pub joint_names: [String; NJ],
}

/// A scenario being run, step by step (so a caller can stream, show progress or stop).
pub struct Scenario {
    cfg: ScenarioConfig,
    sim: Sim,
    ctl: Controller<f64, NJ, LinkChain<f64, NJ>>,
    sensors: Sensors,
    start: [f64; NJ],
    k: usize,
    n: usize,
    records: Vec<Record>,
    keep: Records,
    last: Option<Record>,
    metrics: StreamingMetrics,
    last_out: Option<StepOutput<f64, NJ>>,
    last_seen: Sensors,
    encoder_offset: [f64; NJ],
    surface_removed: bool,
    floor: Option<f64>,
    switch: Option<(f64, u32)>,
    joint_names: [String; NJ],
}

impl Scenario {
    /// Builds the arm, the environment and the controller for `cfg` on `model`, keeping
    /// every record ([`Records::Keep`]).
    pub fn new(model: &ArmModel, cfg: &ScenarioConfig) -> Result<Self, SimError> {
        Self::with_records(model, cfg, Records::Keep)
    }

    /// As [`Scenario::new`], keeping the records or not (`keep`).
    pub fn with_records(
        model: &ArmModel,
        cfg: &ScenarioConfig,
        keep: Records,
    ) -> Result<Self, SimError> {
        cfg.validate()?;
        let env = cfg.environment();
        let physics_model = with_payload(model, cfg.model_error.payload_mass);
        let opts = SimOptions {
            control_dt: cfg.control_dt,
            physics_dt: cfg.physics_dt,
            sensor: SensorOptions {
                encoder_counts: cfg.sensor.encoder_counts,
                current_noise_rms: cfg.sensor.current_noise_rms,
                delay_samples: cfg.sensor.delay_samples,
            },
            seed: cfg.seed,
            initial_pose: PAPER_START_POSE,
            gravity: true,
        };
        let mut sim = Sim::new(&physics_model, env, opts)?;
        sim.set_holding_brake(crate::brake::HoldingBrake::new(
            cfg.holding_brake,
            cfg.holding_brake_delay,
        ));
        let chain = perturbed_link_chain(model, &cfg.model_error)?;
        let mut c = ControllerConfig::new(cfg.control_dt, model.joint_drives());
        c.observer_bandwidth = cfg.observer_bandwidth;
        c.speed_bandwidth = cfg.speed_bandwidth;
        let g = &cfg.force_gains;
        c.force = ForceGains {
            k_fsp1: g.k_fsp1,
            k_fsd1: g.k_fsd1,
            k_fs2: g.k_fs2,
            k_fs3: g.k_fs3,
        };
        c.force_side = match cfg.force_side {
            SideConfig::Motor => ForceSide::Motor,
            SideConfig::Link => ForceSide::Link,
        };
        c.force_ref = [cfg.force_ref; NJ];
        c.switch_threshold = [cfg.switch_threshold; NJ];
        c.force_joints[PAPER_JOINT] = cfg.method != Method::Position;
        c.integrator_init = match cfg.method {
            Method::Init | Method::Proposed => IntegratorInit::Compensated,
            _ => IntegratorInit::Zero,
        };
        c.brake.duration = if matches!(cfg.method, Method::Brake | Method::Proposed) {
            cfg.brake_duration
        } else {
            0.0
        };
        c.brake.gain = cfg.brake_gain;
        c.compensate_delay = cfg.compensate_delay;
        if let Some(t) = cfg.transient_torque {
            c.limits.transient_torque = [t; NJ];
        }
        c.limits.worst_case_stiffness = [cfg.worst_case_stiffness; NJ];
        if cfg.method == Method::Adaptive {
            c.force_law = ForceLaw::Adaptive;
            c.contact.bandwidth = cfg.contact_bandwidth;
            c.friction_speed_filter = ADAPTIVE_FRICTION_FILTER;
        }
        c.limits.position_min = std::array::from_fn(|i| model.joints[i].lower);
        c.limits.position_max = std::array::from_fn(|i| model.joints[i].upper);
        let mut ctl = Controller::new(c, chain)
            .map_err(|e| SimError::bad("scenario", e.field(), e.to_string()))?;
        let cap = ctl.max_approach_speed(PAPER_JOINT);
        if cfg.approach_speed.abs() > cap {
            return Err(SimError::bad(
                "scenario",
                "approach_speed",
                format!(
                    "{} rad/s is faster than the transient-contact limit allows ({} N·m on a \
                     {:.0e} N·m/rad surface): at most {cap:.4} rad/s",
                    cfg.approach_speed,
                    cfg.transient_torque.unwrap_or(f64::INFINITY),
                    cfg.worst_case_stiffness
                ),
            ));
        }
        let truth = sim.truth();
        let sensors = Sensors {
            motor_angle: truth.motor_angle,
            current: truth.current,
        };
        ctl.reset(&SVector::from(sensors.motor_angle));
        let blind = cfg.control_dt * (1 + cfg.sensor.delay_samples) as f64;
        let floor = PassiveImpact::new(&physics_model, &env)?
            .map(|p| p.floor(cfg.approach_speed, cfg.switch_threshold, blind));
        let n = cfg.steps();
        Ok(Scenario {
            cfg: cfg.clone(),
            sim,
            ctl,
            sensors,
            start: PAPER_START_POSE,
            k: 0,
            n,
            // Grown as needed: a long run must not reserve its whole length up front.
            records: Vec::with_capacity(if keep == Records::Keep {
                n.min(1 << 16)
            } else {
                0
            }),
            keep,
            last: None,
            metrics: StreamingMetrics::new(cfg.control_dt, cfg.force_ref),
            last_out: None,
            last_seen: sensors,
            encoder_offset: [0.0; NJ],
            surface_removed: false,
            floor,
            switch: None,
            joint_names: std::array::from_fn(|i| model.joints[i].name.clone()),
        })
    }

    /// Total number of control steps.
    pub fn len(&self) -> usize {
        self.n
    }

    /// True for a zero-length scenario.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Steps done so far.
    pub fn done(&self) -> usize {
        self.k
    }

    /// The position reference at time `t` (s): the elbow ramps to the approach speed in
    /// 0.2 s; `position` stops `position_overtravel` past the planned touch angle.
    fn reference(&self, t: f64) -> Reference<f64, NJ> {
        let v = self.cfg.approach_speed;
        let ramp = 0.2;
        let (mut p, mut w) = if t < ramp {
            (v * t * t / (2.0 * ramp), v * t / ramp)
        } else {
            (v * (t - ramp / 2.0), v)
        };
        if self.cfg.method == Method::Position {
            let stop = PAPER_TOUCH_ANGLE - self.cfg.position_overtravel - self.start[PAPER_JOINT];
            if p < stop {
                p = stop;
                w = 0.0;
            }
        }
        let mut r = Reference {
            position: SVector::from(self.start),
            velocity: SVector::zeros(),
        };
        r.position[PAPER_JOINT] += p;
        r.velocity[PAPER_JOINT] = w;
        r
    }

    /// Runs one control period. Returns `None` when the scenario is over.
    pub fn step(&mut self) -> Option<&Record> {
        if self.k >= self.n {
            return None;
        }
        let t = self.k as f64 * self.cfg.control_dt;
        let reference = self.reference(t);
        let (seen, missed) = self.inject_faults(t);
        let meas = Measurement {
            motor_angle: SVector::from(seen.motor_angle),
            current: SVector::from(seen.current),
        };
        let out = match (missed, self.last_out) {
            (true, Some(previous)) => previous,
            _ => self.ctl.step(&meas, &reference),
        };
        self.last_out = Some(out);
        self.last_seen = seen;
        if self.switch.is_none()
            && out.fault.is_none()
            && out.joints[PAPER_JOINT].mode == Mode::Force
        {
            self.switch = Some((t, self.sim.contact_stats().separations));
        }
        let cmd: [f64; NJ] = out.current.into();
        if out.fault.is_some() {
            // The drive drops its holding brake when the controller faults.
            self.sim.drop_holding_brake();
        }
        self.sensors = self.sim.step(cmd);
        let truth = self.sim.truth();
        let j = &out.joints[PAPER_JOINT];
        let f = truth.contact_force;
        let rec = Record {
            t: truth.time,
            link_angle: truth.link_angle,
            link_speed: truth.link_speed,
            motor_angle: truth.motor_angle,
            measured_motor_angle: seen.motor_angle,
            measured_current: seen.current,
            current_command: cmd,
            reference: reference.position.into(),
            est_link_angle: std::array::from_fn(|i| out.joints[i].estimate.link_angle),
            est_link_speed: std::array::from_fn(|i| out.joints[i].estimate.link_speed),
            est_external_torque: std::array::from_fn(|i| out.joints[i].external_torque),
            contact_torque: truth.contact_torque,
            mode: std::array::from_fn(|i| {
                if out.fault.is_some() {
                    Mode::Fault.code()
                } else {
                    out.joints[i].mode.code()
                }
            }),
            hold: std::array::from_fn(|i| match out.joints[i].hold {
                Some(h) if out.fault.is_none() => h.code(),
                _ => 0,
            }),
            fault: std::array::from_fn(|i| match out.fault {
                Some(f) if usize::from(f.joint()) == i => f.code(),
                _ => 0,
            }),
            w_int: j.force.w_int,
            w_ffb: j.force.w_ffb,
            w_pfb: j.force.w_pfb,
            brake: j.brake,
            speed_ref: j.speed_ref,
            contact_force: (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt(),
            plate_deflection: truth.plate_deflection,
            penetration: truth.penetration,
            yielded_depth: truth.yielded_depth,
        };
        self.metrics.push(
            rec.contact_torque[PAPER_JOINT],
            rec.est_external_torque[PAPER_JOINT],
            self.sim.contact_stats().first_contact_time,
        );
        self.k += 1;
        if self.keep == Records::Keep {
            self.records.push(rec);
        }
        self.last = Some(rec);
        self.last.as_ref()
    }

    /// The sensors the controller sees at time `t` after the configured faults, and
    /// whether the controller misses this period.
    fn inject_faults(&mut self, t: f64) -> (Sensors, bool) {
        let dt = self.cfg.control_dt;
        let mut seen = self.sensors;
        let mut missed = false;
        let counts = self.cfg.sensor.encoder_counts.max(1) as f64;
        for f in &self.cfg.faults {
            let j = f.joint;
            let starts_now = f.active(t, dt) && !f.active(t - dt, dt);
            match f.kind {
                FaultKind::EncoderJump if starts_now => {
                    self.encoder_offset[j] += f.value * std::f64::consts::TAU / counts;
                }
                FaultKind::RemoveSurface if t >= f.at - 1e-9 && !self.surface_removed => {
                    self.sim.remove_surface();
                    self.surface_removed = true;
                }
                _ => {}
            }
            if !f.active(t, dt) {
                continue;
            }
            match f.kind {
                FaultKind::Nan => seen.motor_angle[j] = f64::NAN,
                FaultKind::Inf => seen.motor_angle[j] = f64::INFINITY,
                FaultKind::FrozenEncoder => seen.motor_angle[j] = self.last_seen.motor_angle[j],
                FaultKind::CurrentOffset => seen.current[j] += f.value,
                FaultKind::MissedPeriod => missed = true,
                FaultKind::EncoderJump | FaultKind::RemoveSurface => {}
            }
        }
        for j in 0..NJ {
            if seen.motor_angle[j].is_finite() {
                seen.motor_angle[j] += self.encoder_offset[j];
            }
        }
        (seen, missed)
    }

    /// Runs to the end.
    pub fn run_to_end(&mut self) {
        while self.step().is_some() {}
    }

    /// The records so far (empty with [`Records::Stream`]).
    pub fn records(&self) -> &[Record] {
        &self.records
    }

    /// The last record (with either [`Records`] mode).
    pub fn last_record(&self) -> Option<&Record> {
        self.last.as_ref()
    }

    /// The metrics of the periods run so far (computed as the run goes, so in either
    /// [`Records`] mode).
    pub fn metrics(&self) -> Metrics {
        self.metrics.metrics(self.floor, &self.touch_events())
    }

    /// The touching joint's contact events at the physics rate, and the switch.
    fn touch_events(&self) -> TouchEvents {
        let stats = self.sim.contact_stats();
        TouchEvents {
            peak_contact_torque: stats.peak_contact_torque[PAPER_JOINT],
            first_contact_s: stats.first_contact_time,
            separations: stats.separations,
            separated_s: stats.separated_time,
            switch: self.switch,
        }
    }

    /// Finishes: the metrics of the periods run so far, and the records if kept.
    pub fn finish(self) -> ScenarioResult {
        let metrics = self.metrics();
        ScenarioResult {
            config: self.cfg,
            records: self.records,
            metrics,
            touch_joint: PAPER_JOINT,
            joint_names: self.joint_names,
        }
    }

    /// The metrics as [`crate::metrics::touch_metrics`] computes them from the kept
    /// records (`None` with [`Records::Stream`]); for tests of the streaming metrics.
    pub fn batch_metrics(&self) -> Option<Metrics> {
        if self.keep != Records::Keep {
            return None;
        }
        let contact: Vec<f64> = self
            .records
            .iter()
            .map(|r| r.contact_torque[PAPER_JOINT])
            .collect();
        let estimate: Vec<f64> = self
            .records
            .iter()
            .map(|r| r.est_external_torque[PAPER_JOINT])
            .collect();
        let events = self.touch_events();
        Some(crate::metrics::touch_metrics(
            &contact,
            &estimate,
            self.cfg.control_dt,
            self.cfg.force_ref,
            self.floor,
            &events,
        ))
    }
}

/// Runs `cfg` on `model` to the end.
pub fn run(model: &ArmModel, cfg: &ScenarioConfig) -> Result<ScenarioResult, SimError> {
    let mut s = Scenario::new(model, cfg)?;
    s.run_to_end();
    Ok(s.finish())
}
