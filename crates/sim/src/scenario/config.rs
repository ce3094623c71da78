//! The scenario's TOML config ([`ScenarioConfig`] and its parts) and its validation.

use std::fmt;
use std::path::Path;
use std::str::FromStr;

use serde::{Deserialize, Serialize};
use softtouch_core::contact::ContactLoopConfig;
use softtouch_core::force::ForceGains;

use crate::controller::ModelError;
use crate::environment::{EnvironmentConfig, Surface, SurfaceParams};
use crate::error::SimError;
use crate::model::NJ;
use crate::sensor::SensorOptions;
use crate::sim::DEFAULT_PHYSICS_DT;

use super::faults::FaultEvent;
use super::paper;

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
            approach_speed: paper::PAPER_SPEED,
            force_ref: paper::FORCE_REF,
            switch_threshold: paper::SWITCH_THRESHOLD,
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
            position_overtravel: paper::POSITION_OVERTRAVEL,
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
