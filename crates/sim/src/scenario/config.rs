//! The scenario's TOML config ([`ScenarioConfig`] and its parts) and its validation.

use std::fmt;
use std::path::Path;
use std::str::FromStr;

use serde::{Deserialize, Serialize};
use softtouch_core::supervisor::{ControllerConfig, ForceLaw, IntegratorInit};

use crate::controller::ModelError;
use crate::environment::{EnvironmentConfig, Surface, SurfaceParams, PAPER_JOINT};
use crate::error::SimError;
use crate::model::{ArmModel, NJ};
use crate::sensor::SensorOptions;
use crate::sim::DEFAULT_PHYSICS_DT;

use super::faults::FaultEvent;
use super::paper;
use crate::overrides::controller_config;

/// Smallest accepted `control_dt`, s (10 kHz, ten times the paper's loop): with the
/// 3,600 s limit on `duration` a run has at most 3.6e7 control periods.
pub const MIN_CONTROL_DT: f64 = 1e-4;

/// Largest accepted number of physics steps per control period (`control_dt / physics_dt`).
/// One control period then takes at most about 50 ms of wall time (about 5 µs per physics
/// step), so a run stops within that of a request (Ctrl-C), whatever the config.
pub const MAX_PHYSICS_STEPS_PER_PERIOD: usize = 10_000;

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
    /// `position` method: how far past the planned touch angle the reference goes, rad.
    /// Default 0.02.
    pub position_overtravel: f64,
    /// Errors in the controller's model. Default none.
    pub model_error: ModelError,
    /// Sensor model.
    pub sensor: SensorConfig,
    /// Faults to inject (`[[faults]]` tables). Default none.
    pub faults: Vec<FaultEvent>,
    /// The controller's configuration over the method's defaults: a table with the core's
    /// field names (`softtouch_core::supervisor::ControllerConfig`: `observer_bandwidth`,
    /// `speed_bandwidth`, `force = { k_fsp1 = .. }`, `force_side`, `force_law`,
    /// `contact = { bandwidth = .. }`, `brake = { duration = .., gain = .. }`,
    /// `limits = { contact_torque = .., transient_torque = [..] }`, ...), merged key by key
    /// over [`ScenarioConfig::base_controller`] (a sub-table need give only what it
    /// changes; an array is replaced whole, one element per joint) by
    /// [`controller_config`](crate::overrides::controller_config). `dt`, `force_ref` and `switch_threshold` are the scenario's
    /// (`control_dt`, `force_ref`, `switch_threshold`) and refused here. Default empty.
    pub controller: toml::Table,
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
            approach_speed: paper::PAPER_SPEED,
            force_ref: paper::FORCE_REF,
            switch_threshold: paper::SWITCH_THRESHOLD,
            position_overtravel: paper::POSITION_OVERTRAVEL,
            model_error: ModelError::default(),
            sensor: SensorConfig::default(),
            faults: Vec::new(),
            controller: toml::Table::new(),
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
        // The [controller] table, on the bundled arm's drives: the arm a scenario runs on
        // is checked again by `Scenario::new`.
        self.controller_config(bundled())?;
        Ok(())
    }

    /// The controller's configuration for `model` before the `[controller]` table: the
    /// core's defaults (`ControllerConfig::new`, Table II) for `model`'s drives at
    /// `control_dt`, with what the scenario and its method set: `force_ref` and
    /// `switch_threshold` at every joint, the touching joint may switch to force control
    /// (not with `position`), the integrator initialised (`init`, `proposed`; else zero),
    /// the brake input (`brake`, `proposed`; else a zero duration), the adaptive law with
    /// [`paper::ADAPTIVE_FRICTION_FILTER`] (`adaptive`), and the joints' URDF limits as
    /// `limits.position_min`/`position_max`.
    pub fn base_controller(&self, model: &ArmModel) -> ControllerConfig<f64, NJ> {
        let mut c = ControllerConfig::new(self.control_dt, model.joint_drives());
        c.force_ref = [self.force_ref; NJ];
        c.switch_threshold = [self.switch_threshold; NJ];
        c.force_joints[PAPER_JOINT] = self.method != Method::Position;
        c.integrator_init = match self.method {
            Method::Init | Method::Proposed => IntegratorInit::Compensated,
            _ => IntegratorInit::Zero,
        };
        if !matches!(self.method, Method::Brake | Method::Proposed) {
            c.brake.duration = 0.0;
        }
        if self.method == Method::Adaptive {
            c.force_law = ForceLaw::Adaptive;
            c.friction_speed_filter = paper::ADAPTIVE_FRICTION_FILTER;
        }
        c.limits.position_min = std::array::from_fn(|i| model.joints[i].lower);
        c.limits.position_max = std::array::from_fn(|i| model.joints[i].upper);
        c
    }

    /// The controller's configuration for `model`: [`ScenarioConfig::base_controller`]
    /// with the `[controller]` table merged over it ([`controller_config`](crate::overrides::controller_config)), validated.
    pub fn controller_config(
        &self,
        model: &ArmModel,
    ) -> Result<ControllerConfig<f64, NJ>, SimError> {
        for (key, instead) in [
            ("dt", "control_dt"),
            ("force_ref", "force_ref"),
            ("switch_threshold", "switch_threshold"),
        ] {
            if self.controller.contains_key(key) {
                return Err(SimError::bad(
                    "scenario",
                    format!("controller.{key}"),
                    format!("set by the scenario: set `{instead}` (top level) instead"),
                ));
            }
        }
        controller_config(&self.base_controller(model), &self.controller, "scenario")
    }

    /// The config with the complete controller configuration for `model` as its
    /// `[controller]` table (every field of the core's `ControllerConfig` but the three
    /// the scenario sets): what `softtouch run --print-config` prints.
    pub fn with_full_controller(&self, model: &ArmModel) -> Result<Self, SimError> {
        let c = self.controller_config(model)?;
        let mut table = to_table(&c)?;
        for key in ["dt", "force_ref", "switch_threshold"] {
            table.remove(key);
        }
        Ok(ScenarioConfig {
            controller: table,
            ..self.clone()
        })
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

/// The bundled arm, loaded once (for [`ScenarioConfig::validate`]).
fn bundled() -> &'static ArmModel {
    static MODEL: std::sync::OnceLock<ArmModel> = std::sync::OnceLock::new();
    MODEL.get_or_init(ArmModel::bundled)
}

fn to_table(c: &ControllerConfig<f64, NJ>) -> Result<toml::Table, SimError> {
    toml::Table::try_from(c).map_err(|e| {
        SimError::bad(
            "scenario",
            "controller",
            format!(
                "cannot write the configuration as TOML: {}",
                one_line(&e.to_string())
            ),
        )
    })
}
