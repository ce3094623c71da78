//! Identification of the arm's model from its own motor currents and angles: a calibration
//! run in free space and linear least squares on the link chain's regressor
//! (`docs/identification.md`).
//!
//! [`identify`] drives the simulated arm (its URDF, optionally carrying an unknown payload)
//! through an [`Excitation`] trajectory with the core's position controller, records the
//! motor angles and currents *as the controller sees them* (encoder quantisation, current
//! noise, one sample of delay), and fits per joint `i`
//!
//! `τ_S,i − (prior terms)_i = Σ_k Y_ik(θ_L) β_k + D_L,i ω_L,i + F_c,i tanh(ω_L,i / ω_s)`
//!
//! where `τ_S = R_g (K_T I − J_M dω_M/dt − D_M ω_M)` is the joint torque the drive delivers
//! to the link (from the motor's equation, so from measured quantities only) and
//! `θ_L = θ_M / R_g − τ_S / K_S` the link angle. Two modes ([`IdentifyMode`]):
//! - `links`: `β` are the base gravity parameters of the link chain (the combinations of
//!   the links' first moments `m_k c_k` and masses that `c(θ_L)` of eq. 1 depends on,
//!   found numerically, [`GravityBasis`]); the prior terms are the prior model's inertial
//!   part `H α + b` (small in the slow excitation);
//! - `payload`: the links are taken as the prior model says, `β` are the payload's
//!   `m_p` and `m_p c_p` (point mass on the last link); the prior terms are the prior
//!   model's whole `H α + b + c`.
//!
//! Parameters that no excitation can identify on this arm (a gravity column that is zero
//! over the whole joint range, e.g. a first moment along a pitch axis) are left at the
//! prior and listed in [`Identified::not_identifiable`]; a parameter the given excitation
//! does not determine (its standard error too large, or a joint that never moves) is
//! refused with an error naming it.

use nalgebra::{DMatrix, DVector, Matrix3, SMatrix, SVector, Vector3};
use serde::{Deserialize, Serialize};
use softtouch_core::supervisor::{Controller, ControllerConfig, Measurement, Reference};
use softtouch_core::{Link, LinkChain};

use crate::controller::{link_chain, with_payload, ModelError};
use crate::environment::EnvironmentConfig;
use crate::error::SimError;
use crate::model::{ArmModel, NJ};
use crate::sensor::SensorOptions;
use crate::sim::{Sim, SimOptions, DEFAULT_PHYSICS_DT};

/// Number of gravity parameters of the chain: per link `[m, m c_x, m c_y, m c_z]`.
pub const NG: usize = 4 * NJ;

/// The format tag written into (and required of) an identified model file.
pub const MODEL_FORMAT: &str = "softtouch-identified-model-1";

fn bad(field: impl Into<String>, reason: impl Into<String>) -> SimError {
    SimError::bad("identify", field, reason)
}

/// The gravity regressor `Y_g(θ_L)`: `c(θ_L) = Y_g(θ_L) π_g` with
/// `π_g = [m_0, h_0x, h_0y, h_0z, m_1, ...]` (link masses in kg and first moments
/// `h_k = m_k c_k` in kg·m, in link `k`'s frame); rows are joints, N·m per unit parameter.
/// `c_i = −a_i · Σ_{k≥i} ((o_k − o_i) m_k + R_k h_k) × g`, the same kinematics as
/// [`ArmModel::gravity_torque`].
pub fn gravity_regressor(model: &ArmModel, q: &[f64; NJ]) -> SMatrix<f64, NJ, NG> {
    let f = model.link_frames(q);
    let g = model.gravity;
    let mut y = SMatrix::<f64, NJ, NG>::zeros();
    for i in 0..NJ {
        let a = f[i].rotation * model.joints[i].axis;
        let o = f[i].origin;
        for (k, fk) in f.iter().enumerate().skip(i) {
            y[(i, 4 * k)] = -a.dot(&(fk.origin - o).cross(&g));
            for j in 0..3 {
                let e = fk.rotation.column(j).into_owned();
                y[(i, 4 * k + 1 + j)] = -a.dot(&e.cross(&g));
            }
        }
    }
    y
}

/// The gravity parameters `π_g` of `model` (see [`gravity_regressor`]).
pub fn gravity_parameters(model: &ArmModel) -> SVector<f64, NG> {
    let mut p = SVector::<f64, NG>::zeros();
    for (k, j) in model.joints.iter().enumerate() {
        p[4 * k] = j.mass;
        for c in 0..3 {
            p[4 * k + 1 + c] = j.mass * j.com[c];
        }
    }
    p
}

fn chain_gravity_parameters(chain: &LinkChain<f64, NJ>) -> SVector<f64, NG> {
    let mut p = SVector::<f64, NG>::zeros();
    for (k, l) in chain.links().iter().enumerate() {
        p[4 * k] = l.mass;
        for c in 0..3 {
            p[4 * k + 1 + c] = l.mass * l.com[c];
        }
    }
    p
}

fn gravity_name(model: &ArmModel, col: usize) -> String {
    let link = &model.joints[col / 4].link_name;
    match col % 4 {
        0 => format!("{link} m"),
        1 => format!("{link} m·c_x"),
        2 => format!("{link} m·c_y"),
        _ => format!("{link} m·c_z"),
    }
}

/// Deterministic poses spread over the joint ranges (continuous joints: ±π).
fn sample_poses(model: &ArmModel, n: usize) -> Vec<[f64; NJ]> {
    // A fixed low-discrepancy (additive recurrence) sequence: reproducible, no RNG state.
    let alpha = [0.754_877_666_2, 0.569_840_290_9, 0.438_289_231_8];
    (0..n)
        .map(|s| {
            std::array::from_fn(|i| {
                let j = &model.joints[i];
                let (lo, hi) = if j.lower.is_finite() && j.upper.is_finite() {
                    (j.lower, j.upper)
                } else {
                    (-std::f64::consts::PI, std::f64::consts::PI)
                };
                let u = (0.5 + alpha[i % 3] * (s as f64 + 1.0) * (1.0 + i as f64 / 7.0)).fract();
                lo + u * (hi - lo)
            })
        })
        .collect()
}

/// The base gravity parameters of a chain: which combinations of `π_g` the gravity torque
/// depends on. Found numerically from the regressor over the joint range: columns are kept
/// in the order first moments before masses, tip link first (a greedy pivoted
/// Gram-Schmidt), every other column is a linear combination of the kept ones (or zero).
#[derive(Clone, Debug, PartialEq)]
pub struct GravityBasis {
    /// The kept columns of `π_g`, one per base parameter.
    pub kept: Vec<usize>,
    /// `β = T π_g`: row `b` gives base parameter `b` (its kept column with coefficient 1
    /// and the dependent columns regrouped into it).
    pub map: DMatrix<f64>,
    /// Names, e.g. `upper_arm m·c_z + 0.45·forearm m`.
    pub names: Vec<String>,
    /// Columns of `π_g` that gravity never depends on (zero over the joint range).
    pub zero: Vec<usize>,
}

impl GravityBasis {
    /// The basis of `model`'s chain.
    pub fn of(model: &ArmModel) -> Self {
        let poses = sample_poses(model, 200);
        let mut w = DMatrix::<f64>::zeros(poses.len() * NJ, NG);
        for (s, q) in poses.iter().enumerate() {
            let y = gravity_regressor(model, q);
            for i in 0..NJ {
                for c in 0..NG {
                    w[(s * NJ + i, c)] = y[(i, c)];
                }
            }
        }
        let scale = (0..NG).map(|c| w.column(c).norm()).fold(0.0, f64::max);
        let order: Vec<usize> = (0..NJ)
            .rev()
            .flat_map(|k| [4 * k + 1, 4 * k + 2, 4 * k + 3])
            .chain((0..NJ).rev().map(|k| 4 * k))
            .collect();
        let mut kept = Vec::new();
        let mut ortho: Vec<DVector<f64>> = Vec::new();
        let mut zero = Vec::new();
        for &c in &order {
            let col = w.column(c).into_owned();
            if col.norm() <= 1e-9 * scale {
                zero.push(c);
                continue;
            }
            let mut r = col.clone();
            for u in &ortho {
                r -= u * u.dot(&r);
            }
            if r.norm() > 1e-7 * col.norm() {
                ortho.push(&r / r.norm());
                kept.push(c);
            }
        }
        zero.sort_unstable();
        // Dependent columns as combinations of the kept ones.
        let wb = DMatrix::from_columns(&kept.iter().map(|&c| w.column(c)).collect::<Vec<_>>());
        let gram = wb.transpose() * &wb;
        let inv = gram
            .try_inverse()
            .expect("the kept columns are independent by construction");
        let mut map = DMatrix::<f64>::zeros(kept.len(), NG);
        for (b, &c) in kept.iter().enumerate() {
            map[(b, c)] = 1.0;
        }
        for c in 0..NG {
            if kept.contains(&c) || zero.contains(&c) {
                continue;
            }
            let coeff = &inv * (wb.transpose() * w.column(c));
            for b in 0..kept.len() {
                if coeff[b].abs() > 1e-9 {
                    map[(b, c)] = coeff[b];
                }
            }
        }
        let names = kept
            .iter()
            .enumerate()
            .map(|(b, &c)| {
                let mut s = gravity_name(model, c);
                for d in 0..NG {
                    if d != c && map[(b, d)] != 0.0 {
                        let k = map[(b, d)];
                        let sign = if k < 0.0 { "-" } else { "+" };
                        s.push_str(&format!(
                            " {sign} {:.4}·{}",
                            k.abs(),
                            gravity_name(model, d)
                        ));
                    }
                }
                s
            })
            .collect();
        GravityBasis {
            kept,
            map,
            names,
            zero,
        }
    }

    /// The base parameters `β = T π_g` of gravity parameters `p`.
    pub fn base(&self, p: &SVector<f64, NG>) -> DVector<f64> {
        &self.map * DVector::from_column_slice(p.as_slice())
    }
}

/// The excitation trajectory of the calibration run: per joint
/// `q_i(t) = c_i + w(t) A_i (0.7 sin(2π t / T_i) + 0.3 sin(2π 2.7 t / T_i + i))`, with a
/// window `w` that rises smoothly from 0 to 1 over the first [`Excitation::fade`] s and
/// falls back over the last (so the run starts and ends at rest at `c`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Excitation {
    /// Length of the run, s. Default 60.
    pub duration: f64,
    /// Centre `c_i` of each joint's motion, rad. Default `[0, 0, 0]` (upper arm vertical,
    /// forearm horizontal).
    pub centre: [f64; NJ],
    /// Amplitude `A_i`, rad (the largest excursion from the centre). Default
    /// `[0.5, 0.6, 0.8]`.
    pub amplitude: [f64; NJ],
    /// Base period `T_i`, s. Default `[20, 17, 13]`.
    pub period: [f64; NJ],
    /// Fade-in and fade-out time, s. Default 3.
    pub fade: f64,
    /// Largest speed allowed, as a fraction of each joint's URDF speed limit. Default 0.25.
    pub speed_fraction: f64,
    /// Smallest distance kept from each joint's URDF position limits, rad. Default 0.1.
    pub limit_margin: f64,
}

impl Default for Excitation {
    fn default() -> Self {
        Excitation {
            duration: 60.0,
            centre: [0.0; NJ],
            amplitude: [0.5, 0.6, 0.8],
            period: [20.0, 17.0, 13.0],
            fade: 3.0,
            speed_fraction: 0.25,
            limit_margin: 0.1,
        }
    }
}

impl Excitation {
    /// Position (rad) and speed (rad/s) of every joint at time `t` (s).
    pub fn at(&self, t: f64) -> ([f64; NJ], [f64; NJ]) {
        // Window: smoothstep up over [0, fade], down over [duration - fade, duration].
        let smooth = |x: f64| {
            let x = x.clamp(0.0, 1.0);
            (x * x * (3.0 - 2.0 * x), 6.0 * x * (1.0 - x))
        };
        let (w, dw) = if self.fade <= 0.0 {
            (1.0, 0.0)
        } else if t < self.duration / 2.0 {
            let (w, d) = smooth(t / self.fade);
            (w, d / self.fade)
        } else {
            let (w, d) = smooth((self.duration - t) / self.fade);
            (w, -d / self.fade)
        };
        let mut q = [0.0; NJ];
        let mut v = [0.0; NJ];
        for i in 0..NJ {
            let om = 2.0 * std::f64::consts::PI / self.period[i];
            let ph = i as f64;
            let s = 0.7 * (om * t).sin() + 0.3 * (2.7 * om * t + ph).sin();
            let ds = 0.7 * om * (om * t).cos() + 0.3 * 2.7 * om * (2.7 * om * t + ph).cos();
            q[i] = self.centre[i] + w * self.amplitude[i] * s;
            v[i] = self.amplitude[i] * (dw * s + w * ds);
        }
        (q, v)
    }

    /// Checks the trajectory against `model`'s joint limits (kept at `limit_margin`) and
    /// speed limits (times `speed_fraction`), sampled every ms; errors name the joint.
    pub fn validate(&self, model: &ArmModel) -> Result<(), SimError> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !(pos(self.duration) && self.duration <= 3600.0) {
            return Err(bad(
                "excitation.duration",
                format!("must be in (0, 3600] s (got {})", self.duration),
            ));
        }
        if !(self.fade.is_finite() && self.fade >= 0.0 && 2.0 * self.fade <= self.duration) {
            return Err(bad(
                "excitation.fade",
                format!(
                    "must be in [0, duration/2] s (got {} with duration {})",
                    self.fade, self.duration
                ),
            ));
        }
        if !(pos(self.speed_fraction) && self.speed_fraction <= 1.0) {
            return Err(bad(
                "excitation.speed_fraction",
                format!("must be in (0, 1] (got {})", self.speed_fraction),
            ));
        }
        if !(self.limit_margin.is_finite() && self.limit_margin >= 0.0) {
            return Err(bad(
                "excitation.limit_margin",
                format!("must be finite and >= 0 rad (got {})", self.limit_margin),
            ));
        }
        for i in 0..NJ {
            let name = &model.joints[i].name;
            if !self.centre[i].is_finite() {
                return Err(bad(
                    format!("excitation.centre[{i}] ({name})"),
                    format!("must be finite (got {})", self.centre[i]),
                ));
            }
            if !(self.amplitude[i].is_finite() && self.amplitude[i] >= 0.0) {
                return Err(bad(
                    format!("excitation.amplitude[{i}] ({name})"),
                    format!("must be finite and >= 0 rad (got {})", self.amplitude[i]),
                ));
            }
            if !(pos(self.period[i]) && self.period[i] >= 0.5) {
                return Err(bad(
                    format!("excitation.period[{i}] ({name})"),
                    format!("must be at least 0.5 s (got {})", self.period[i]),
                ));
            }
        }
        let n = (self.duration * 1000.0).ceil() as usize;
        let mut vmax = [0.0f64; NJ];
        let mut qmin = [f64::INFINITY; NJ];
        let mut qmax = [f64::NEG_INFINITY; NJ];
        for k in 0..=n {
            let (q, v) = self.at(k as f64 * 1e-3);
            for i in 0..NJ {
                vmax[i] = vmax[i].max(v[i].abs());
                qmin[i] = qmin[i].min(q[i]);
                qmax[i] = qmax[i].max(q[i]);
            }
        }
        for (i, j) in model.joints.iter().enumerate() {
            let (lo, hi) = (j.lower + self.limit_margin, j.upper - self.limit_margin);
            if qmin[i] < lo || qmax[i] > hi {
                return Err(bad(
                    format!("excitation ({})", j.name),
                    format!(
                        "the trajectory spans [{:.4}, {:.4}] rad, outside the joint's limits [{}, {}] rad less the {} rad margin: lower the amplitude or move the centre",
                        qmin[i], qmax[i], j.lower, j.upper, self.limit_margin
                    ),
                ));
            }
            let cap = self.speed_fraction * j.velocity_limit;
            if vmax[i] > cap {
                return Err(bad(
                    format!("excitation ({})", j.name),
                    format!(
                        "the trajectory reaches {:.4} rad/s, above {} x the URDF speed limit {} rad/s: lower the amplitude or lengthen the period",
                        vmax[i], self.speed_fraction, j.velocity_limit
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// What the calibration identifies.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum IdentifyMode {
    /// The base gravity parameters of the links (everything they carry included) and the
    /// friction of every joint.
    Links,
    /// A payload on the last link (its mass and centre of mass) over the prior model of
    /// the links, and the friction of every joint.
    Payload,
}

impl std::str::FromStr for IdentifyMode {
    type Err = SimError;
    fn from_str(s: &str) -> Result<Self, SimError> {
        match s {
            "links" => Ok(IdentifyMode::Links),
            "payload" => Ok(IdentifyMode::Payload),
            _ => Err(bad(
                "mode",
                format!("unknown mode {s:?} (expected links or payload)"),
            )),
        }
    }
}

impl std::fmt::Display for IdentifyMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            IdentifyMode::Links => "links",
            IdentifyMode::Payload => "payload",
        })
    }
}

/// The calibration run's settings.
#[derive(Clone, Debug, PartialEq)]
pub struct IdentifyConfig {
    /// What to identify. Default [`IdentifyMode::Links`].
    pub mode: IdentifyMode,
    /// The trajectory.
    pub excitation: Excitation,
    /// The *prior* model's error (`mass_scale`, `friction_scale`: the controller's model
    /// the calibration starts from, as in a scenario) and the payload the simulated arm
    /// carries without the prior knowing (`payload_mass`, kg, at the tool tip).
    pub model_error: ModelError,
    /// Seed of the sensor noise. Default 0.
    pub seed: u64,
    /// Sensor model (the sim's defaults: 131,072 counts/rev, 0.01 A rms, one sample of
    /// delay).
    pub sensor: SensorOptions,
    /// Control period, s. Default 1e-3.
    pub control_dt: f64,
    /// Physics step, s. Default [`DEFAULT_PHYSICS_DT`].
    pub physics_dt: f64,
    /// Cut-off of the zero-phase low-pass filter applied to the motor angles and
    /// currents before differentiation, Hz. Default 5.
    pub cutoff_hz: f64,
}

impl Default for IdentifyConfig {
    fn default() -> Self {
        IdentifyConfig {
            mode: IdentifyMode::Links,
            excitation: Excitation::default(),
            model_error: ModelError::default(),
            seed: 0,
            sensor: SensorOptions::default(),
            control_dt: 1e-3,
            physics_dt: DEFAULT_PHYSICS_DT,
            cutoff_hz: 5.0,
        }
    }
}

/// One identified parameter.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Estimate {
    /// What it is, e.g. `forearm m·c_x`.
    pub name: String,
    /// Its unit (`kg`, `kg·m`, `N·m`, `N·m·s/rad`, `m`).
    pub unit: String,
    /// The identified value.
    pub value: f64,
    /// Its standard error from the fit (residual variance; the filtered samples are
    /// correlated, so this is optimistic).
    pub std: f64,
    /// The prior model's value.
    pub prior: f64,
}

/// The identified payload: a point mass on the last link.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Payload {
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass in the last link's frame, m (components that are not identifiable
    /// on this arm are 0 and listed in `not_identifiable`).
    pub com: [f64; 3],
}

/// One link of the identified model: the controller's rigid-body parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkParams {
    /// The URDF link.
    pub name: String,
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass in the link frame, m.
    pub com: [f64; 3],
    /// Inertia about the centre of mass, link-frame axes, kg·m² (row-major 3x3).
    pub inertia: [[f64; 3]; 3],
    /// Coulomb friction `F_c` of the joint moving this link (link side), N·m.
    pub coulomb: f64,
    /// Viscous friction `D_L` of that joint (link side), N·m·s/rad.
    pub viscous: f64,
}

/// How well the fit explains the measured joint torques.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Residuals {
    /// RMS of measured minus fitted joint torque per joint, N·m.
    pub rms: [f64; NJ],
    /// Largest |measured − fitted| per joint, N·m.
    pub max: [f64; NJ],
    /// RMS of the measured joint torque per joint (about its mean), N·m, for scale.
    pub signal_rms: [f64; NJ],
    /// Samples used per joint (after trimming the filter's edges, decimating to 200 Hz and
    /// leaving out the speed reversals).
    pub samples: [usize; NJ],
}

/// The result of a calibration: what the identified model file holds
/// ([`Identified::to_toml`], [`Identified::load`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Identified {
    /// [`MODEL_FORMAT`].
    pub format: String,
    /// The robot's name in the URDF.
    pub robot: String,
    /// The revolute joints' names, base out (checked on load).
    pub joints: [String; NJ],
    /// What was identified.
    pub mode: IdentifyMode,
    /// The calibration run: seed, length, s.
    pub seed: u64,
    /// Length of the excitation, s.
    pub duration: f64,
    /// The prior's error and the arm's payload the run was made with.
    pub model_error: ModelError,
    /// The identified gravity parameters (base parameters in `links` mode; the payload's
    /// `m`, `m·c` in `payload` mode).
    pub gravity: Vec<Estimate>,
    /// The identified payload (`payload` mode).
    pub payload: Option<Payload>,
    /// Coulomb friction per joint, N·m.
    pub coulomb: Vec<Estimate>,
    /// Viscous friction per joint, N·m·s/rad.
    pub viscous: Vec<Estimate>,
    /// Parameters no excitation can identify on this arm: left at the prior.
    pub not_identifiable: Vec<String>,
    /// The fit's residuals.
    pub residuals: Residuals,
    /// The model the controller loads: per link, base out.
    pub links: Vec<LinkParams>,
}

impl Identified {
    /// The model as TOML (what `softtouch identify --out` writes).
    pub fn to_toml(&self) -> String {
        let body = toml::to_string(self).unwrap_or_default();
        format!(
            "# softtouch identified model (docs/identification.md). Units SI: kg, m, kg·m², N·m,\n\
             # N·m·s/rad. `links` is what the controller loads (`--model`); the rest documents the fit.\n{body}"
        )
    }

    /// Parses an identified model file's text (`file` names it in errors) and checks it.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Self, SimError> {
        let m: Identified = toml::from_str(text).map_err(|e| {
            SimError::bad(
                file,
                "identified model",
                format!(
                    "not a model file of softtouch identify: {}",
                    e.message().split_whitespace().collect::<Vec<_>>().join(" ")
                ),
            )
        })?;
        if m.format != MODEL_FORMAT {
            return Err(SimError::bad(
                file,
                "format",
                format!("expected {MODEL_FORMAT:?} (got {:?})", m.format),
            ));
        }
        if m.links.len() != NJ {
            return Err(SimError::bad(
                file,
                "links",
                format!("expected {NJ} links (got {})", m.links.len()),
            ));
        }
        for (k, l) in m.links.iter().enumerate() {
            let f = |x: &str| format!("links[{k}].{x}");
            let fin = l.mass.is_finite()
                && l.com.iter().all(|x| x.is_finite())
                && l.inertia.iter().flatten().all(|x| x.is_finite());
            if !fin {
                return Err(SimError::bad(file, f("mass/com/inertia"), "not finite"));
            }
            if l.mass < 0.0 {
                return Err(SimError::bad(
                    file,
                    f("mass"),
                    format!("must be >= 0 kg (got {})", l.mass),
                ));
            }
            for (v, name) in [(l.coulomb, "coulomb"), (l.viscous, "viscous")] {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(SimError::bad(
                        file,
                        f(name),
                        format!("must be finite and >= 0 (got {v})"),
                    ));
                }
            }
        }
        Ok(m)
    }

    /// Reads an identified model file.
    pub fn load(path: &std::path::Path) -> Result<Self, SimError> {
        let text = std::fs::read_to_string(path).map_err(|source| SimError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// Checks that this model was identified on `arm` (the robot and joint names).
    pub fn check_arm(&self, arm: &ArmModel, file: &str) -> Result<(), SimError> {
        let names: [String; NJ] = std::array::from_fn(|i| arm.joints[i].name.clone());
        if self.robot != arm.name || self.joints != names {
            return Err(SimError::bad(
                file,
                "robot",
                format!(
                    "identified on robot {:?} with joints {:?}, not on {:?} with joints {:?}",
                    self.robot, self.joints, arm.name, names
                ),
            ));
        }
        Ok(())
    }

    /// The controller's model: `arm`'s kinematics with this file's masses, centres of
    /// mass, inertias and Coulomb friction.
    pub fn link_chain(&self, arm: &ArmModel, file: &str) -> Result<LinkChain<f64, NJ>, SimError> {
        self.check_arm(arm, file)?;
        let links: [Link<f64>; NJ] = std::array::from_fn(|i| {
            let j = &arm.joints[i];
            let l = &self.links[i];
            let r = l.inertia;
            Link {
                origin_rotation: j.origin_rotation,
                origin_translation: j.origin_xyz,
                axis: j.axis,
                mass: l.mass,
                com: Vector3::from(l.com),
                inertia: Matrix3::new(
                    r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2],
                ),
                coulomb: l.coulomb,
            }
        });
        LinkChain::new(links, arm.gravity, arm.coulomb_speed)
            .map_err(|e| SimError::bad(file, "links", format!("not a valid link chain: {e}")))
    }

    /// The identified viscous friction per joint, N·m·s/rad (the drives' `link_damping`).
    pub fn viscous_friction(&self) -> [f64; NJ] {
        std::array::from_fn(|i| self.links[i].viscous)
    }
}

/// The samples of a calibration run as the controller saw them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Recording {
    /// Sample period, s.
    pub dt: f64,
    /// Measured motor angles, rad (motor side).
    pub motor_angle: Vec<[f64; NJ]>,
    /// Measured currents, A.
    pub current: Vec<[f64; NJ]>,
}

/// Runs the excitation on the simulated arm (`arm`, with `cfg.model_error.payload_mass`
/// at the tool tip) under the core's position controller with the prior model, and
/// records what the controller sees.
pub fn record(arm: &ArmModel, cfg: &IdentifyConfig) -> Result<Recording, SimError> {
    cfg.excitation.validate(arm)?;
    let physics = with_payload(arm, cfg.model_error.payload_mass);
    let (q0, _) = cfg.excitation.at(0.0);
    let opts = SimOptions {
        control_dt: cfg.control_dt,
        physics_dt: cfg.physics_dt,
        sensor: cfg.sensor,
        seed: cfg.seed,
        initial_pose: q0,
        gravity: true,
    };
    let mut sim = Sim::new(&physics, EnvironmentConfig::none(), opts)?;
    let prior = prior_chain(arm, &cfg.model_error)?;
    let mut c = ControllerConfig::new(cfg.control_dt, arm.joint_drives());
    c.limits.position_min = std::array::from_fn(|i| arm.joints[i].lower);
    c.limits.position_max = std::array::from_fn(|i| arm.joints[i].upper);
    // Free space: the prior's gravity error (an unknown payload, wrong masses) reads as an
    // external torque while moving; the calibration must not stop on it.
    c.limits.moving_torque = 1e6;
    c.limits.link_speed = arm
        .joints
        .iter()
        .map(|j| j.velocity_limit)
        .fold(f64::INFINITY, f64::min)
        .min(10.0);
    let mut ctl = Controller::new(c, prior)
        .map_err(|e| bad("controller", format!("cannot build the controller: {e}")))?;
    let truth = sim.truth();
    let mut seen = crate::sensor::Sensors {
        motor_angle: truth.motor_angle,
        current: truth.current,
    };
    ctl.reset(&SVector::from(seen.motor_angle));
    let n = (cfg.excitation.duration / cfg.control_dt).round() as usize;
    let mut rec = Recording {
        dt: cfg.control_dt,
        motor_angle: Vec::with_capacity(n),
        current: Vec::with_capacity(n),
    };
    for k in 0..n {
        let (q, v) = cfg.excitation.at(k as f64 * cfg.control_dt);
        let reference = Reference {
            position: SVector::from(q),
            velocity: SVector::from(v),
        };
        let meas = Measurement {
            motor_angle: SVector::from(seen.motor_angle),
            current: SVector::from(seen.current),
        };
        let out = ctl.step(&meas, &reference);
        if let Some(f) = out.fault {
            return Err(bad(
                "run",
                format!(
                    "the controller faulted at t = {:.3} s ({f:?}): nothing identified",
                    k as f64 * cfg.control_dt
                ),
            ));
        }
        for (i, j) in out.joints.iter().enumerate() {
            if let Some(h) = j.hold {
                return Err(bad(
                    "run",
                    format!(
                        "{} stopped at t = {:.3} s ({h:?}): nothing identified",
                        arm.joints[i].name,
                        k as f64 * cfg.control_dt
                    ),
                ));
            }
        }
        rec.motor_angle.push(seen.motor_angle);
        rec.current.push(seen.current);
        seen = sim.step(out.current.into());
    }
    Ok(rec)
}

/// The prior model: the URDF's chain with `err`'s mass and friction scales (no payload).
fn prior_chain(arm: &ArmModel, err: &ModelError) -> Result<LinkChain<f64, NJ>, SimError> {
    link_chain(arm)?
        .perturbed(err.mass_scale, err.friction_scale)
        .map_err(|e| bad("model_error", e.to_string()))
}

/// Second-order Butterworth low-pass at `fc` (Hz), run forward then backward (zero phase,
/// fourth order in magnitude), started at rest on the first (last) sample.
fn filtfilt(x: &[f64], fc: f64, dt: f64) -> Vec<f64> {
    let k = (std::f64::consts::PI * fc * dt).tan();
    let q = std::f64::consts::FRAC_1_SQRT_2;
    let norm = 1.0 / (1.0 + k / q + k * k);
    let b0 = k * k * norm;
    let b1 = 2.0 * b0;
    let b2 = b0;
    let a1 = 2.0 * (k * k - 1.0) * norm;
    let a2 = (1.0 - k / q + k * k) * norm;
    let run = |input: &mut dyn Iterator<Item = f64>, first: f64| -> Vec<f64> {
        let (mut x1, mut x2, mut y1, mut y2) = (first, first, first, first);
        input
            .map(|x0| {
                let y0 = b0 * x0 + b1 * x1 + b2 * x2 - a1 * y1 - a2 * y2;
                x2 = x1;
                x1 = x0;
                y2 = y1;
                y1 = y0;
                y0
            })
            .collect()
    };
    if x.is_empty() {
        return Vec::new();
    }
    let fwd = run(&mut x.iter().copied(), x[0]);
    let last = fwd[fwd.len() - 1];
    let mut back = run(&mut fwd.iter().rev().copied(), last);
    back.reverse();
    back
}

fn central_diff(x: &[f64], dt: f64) -> Vec<f64> {
    let n = x.len();
    (0..n)
        .map(|k| {
            let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
            if b > a {
                (x[b] - x[a]) / ((b - a) as f64 * dt)
            } else {
                0.0
            }
        })
        .collect()
}

/// The link-side signals of a recording: `θ_L`, `ω_L`, `α_L` and the joint torque `τ_S`.
struct LinkSignals {
    q: Vec<[f64; NJ]>,
    qd: Vec<[f64; NJ]>,
    qdd: Vec<[f64; NJ]>,
    tau: Vec<[f64; NJ]>,
}

fn link_signals(arm: &ArmModel, rec: &Recording, cutoff_hz: f64) -> LinkSignals {
    let n = rec.motor_angle.len();
    let dt = rec.dt;
    let mut out = LinkSignals {
        q: vec![[0.0; NJ]; n],
        qd: vec![[0.0; NJ]; n],
        qdd: vec![[0.0; NJ]; n],
        tau: vec![[0.0; NJ]; n],
    };
    for i in 0..NJ {
        let d = &arm.joints[i].drive;
        let th: Vec<f64> = rec.motor_angle.iter().map(|m| m[i]).collect();
        let cur: Vec<f64> = rec.current.iter().map(|c| c[i]).collect();
        let th = filtfilt(&th, cutoff_hz, dt);
        let cur = filtfilt(&cur, cutoff_hz, dt);
        let wm = central_diff(&th, dt);
        let am = central_diff(&wm, dt);
        let tau: Vec<f64> = (0..n)
            .map(|k| {
                d.gear_ratio
                    * (d.torque_constant * cur[k]
                        - d.rotor_inertia * am[k]
                        - d.motor_damping * wm[k])
            })
            .collect();
        let ql: Vec<f64> = (0..n)
            .map(|k| th[k] / d.gear_ratio - tau[k] / d.stiffness)
            .collect();
        let wl = central_diff(&ql, dt);
        let al = central_diff(&wl, dt);
        for k in 0..n {
            out.q[k][i] = ql[k];
            out.qd[k][i] = wl[k];
            out.qdd[k][i] = al[k];
            out.tau[k][i] = tau[k];
        }
    }
    out
}

/// One column of the fit: its name, unit, prior and workspace scale (N·m per unit, for the
/// identifiability check).
struct Column {
    name: String,
    unit: &'static str,
    prior: f64,
    scale: f64,
}

/// The largest torque uncertainty, N·m, a parameter may carry over the workspace (its
/// standard error times its column's RMS over the joint range) and still count as
/// identified.
pub const MAX_TORQUE_UNCERTAINTY: f64 = 0.1;

/// Speed below which a joint's equation is left out of the fit, rad/s.
pub const MIN_FIT_SPEED: f64 = 0.05;

/// Least fraction of the samples a joint must move faster than `10 ω_s` in each direction
/// for its friction to be identified.
pub const MIN_MOTION_FRACTION: f64 = 0.05;

/// Runs the calibration and identifies the model (see the module docs).
pub fn identify(arm: &ArmModel, cfg: &IdentifyConfig) -> Result<Identified, SimError> {
    if !(cfg.cutoff_hz.is_finite() && cfg.cutoff_hz > 0.0 && cfg.cutoff_hz < 0.25 / cfg.control_dt)
    {
        return Err(bad(
            "cutoff_hz",
            format!(
                "must be in (0, {}) Hz (got {})",
                0.25 / cfg.control_dt,
                cfg.cutoff_hz
            ),
        ));
    }
    let rec = record(arm, cfg)?;
    fit(arm, cfg, &rec)
}

/// Identifies the model from a recording (see the module docs).
pub fn fit(arm: &ArmModel, cfg: &IdentifyConfig, rec: &Recording) -> Result<Identified, SimError> {
    let prior = prior_chain(arm, &cfg.model_error)?;
    let sig = link_signals(arm, rec, cfg.cutoff_hz);
    // Trim the filter's edges (1 s or 10 % of the run) and decimate to 200 Hz.
    let n = sig.q.len();
    let trim = ((1.0 / rec.dt) as usize).min(n / 10);
    let step = ((0.005 / rec.dt).round() as usize).max(1);
    let idx: Vec<usize> = (trim..n.saturating_sub(trim)).step_by(step).collect();
    if idx.len() < 100 {
        return Err(bad(
            "excitation.duration",
            format!(
                "{} usable samples after trimming the filter's edges: run longer",
                idx.len()
            ),
        ));
    }
    let basis = GravityBasis::of(arm);
    let prior_g = chain_gravity_parameters(&prior);
    let poses = sample_poses(arm, 200);
    let ws_rms = |col: &dyn Fn(&SMatrix<f64, NJ, NG>) -> [f64; NJ]| -> f64 {
        let mut s = 0.0;
        for q in &poses {
            let y = gravity_regressor(arm, q);
            s += col(&y).iter().map(|v| v * v).sum::<f64>();
        }
        (s / (poses.len() * NJ) as f64).sqrt()
    };
    // The gravity columns of this mode: (combination of π_g columns, column metadata).
    let mut gcols: Vec<(DVector<f64>, Column)> = Vec::new();
    let mut not_identifiable = Vec::new();
    match cfg.mode {
        IdentifyMode::Links => {
            let beta = basis.base(&prior_g);
            for (b, &c) in basis.kept.iter().enumerate() {
                let mut sel = DVector::<f64>::zeros(NG);
                sel[c] = 1.0;
                let scale = ws_rms(&|y| std::array::from_fn(|i| y[(i, c)]));
                gcols.push((
                    sel,
                    Column {
                        name: basis.names[b].clone(),
                        unit: "kg·m",
                        prior: beta[b],
                        scale,
                    },
                ));
            }
            for &c in &basis.zero {
                not_identifiable.push(format!(
                    "{} (gravity does not depend on it anywhere in the joint range)",
                    gravity_name(arm, c)
                ));
            }
        }
        IdentifyMode::Payload => {
            let last = NJ - 1;
            let names = [
                "payload m",
                "payload m·c_x",
                "payload m·c_y",
                "payload m·c_z",
            ];
            let units = ["kg", "kg·m", "kg·m", "kg·m"];
            for j in 0..4 {
                let c = 4 * last + j;
                let scale = ws_rms(&|y| std::array::from_fn(|i| y[(i, c)]));
                if basis.zero.contains(&c) {
                    not_identifiable.push(format!(
                        "{} (gravity does not depend on it anywhere in the joint range; taken as 0)",
                        names[j]
                    ));
                    continue;
                }
                let mut sel = DVector::<f64>::zeros(NG);
                sel[c] = 1.0;
                gcols.push((
                    sel,
                    Column {
                        name: names[j].to_string(),
                        unit: units[j],
                        prior: 0.0,
                        scale,
                    },
                ));
            }
        }
    }
    let ng = gcols.len();
    let (gsel, mut cols): (Vec<DVector<f64>>, Vec<Column>) = gcols.into_iter().unzip();
    let vcap: [f64; NJ] = std::array::from_fn(|i| {
        cfg.excitation.speed_fraction * arm.joints[i].velocity_limit.min(10.0)
    });
    let drives = arm.joint_drives();
    for i in 0..NJ {
        cols.push(Column {
            name: format!("{} viscous friction", arm.joints[i].name),
            unit: "N·m·s/rad",
            prior: drives[i].link_damping,
            scale: vcap[i] / 3f64.sqrt(),
        });
    }
    for (i, l) in prior.links().iter().enumerate() {
        cols.push(Column {
            name: format!("{} Coulomb friction", arm.joints[i].name),
            unit: "N·m",
            prior: l.coulomb,
            scale: 1.0,
        });
    }
    // The prior's inertia may be wrong (its masses, an unknown payload's inertia): one
    // correction of each joint's apparent inertia absorbs the main part (the diagonal of
    // `H`), so it does not leak into friction and gravity. Not written into the model.
    // (In payload mode the links' prior is right by assumption and the payload's own
    // inertia is modelled: a point mass at the estimate, iterated.)
    let n_inertia = if cfg.mode == IdentifyMode::Links {
        NJ
    } else {
        0
    };
    for i in 0..n_inertia {
        let amax = idx.iter().map(|&k| sig.qdd[k][i].abs()).fold(0.0, f64::max);
        cols.push(Column {
            name: format!("{} inertia correction", arm.joints[i].name),
            unit: "kg·m²",
            prior: 0.0,
            scale: amax,
        });
    }
    let p = cols.len();
    // Friction needs motion in both directions.
    let vs = arm.coulomb_speed;
    for i in 0..NJ {
        let fast = |sign: f64| {
            idx.iter()
                .filter(|&&k| sign * sig.qd[k][i] > 10.0 * vs)
                .count() as f64
                / idx.len() as f64
        };
        let (up, down) = (fast(1.0), fast(-1.0));
        if up.min(down) < MIN_MOTION_FRACTION {
            return Err(bad(
                format!("{} friction", arm.joints[i].name),
                format!(
                    "not identifiable from this excitation: {} moved faster than {} rad/s during {:.1} % of the run in the positive direction and {:.1} % in the negative (need {} % each): give it a larger amplitude",
                    arm.joints[i].name,
                    10.0 * vs,
                    100.0 * up,
                    100.0 * down,
                    100.0 * MIN_MOTION_FRACTION
                ),
            ));
        }
    }
    // Rows: one per sample and joint.
    let rows = idx.len() * NJ;
    let mut a = DMatrix::<f64>::zeros(rows, p);
    let mut y = DVector::<f64>::zeros(rows);
    // A joint's equation is left out near its speed reversals (|ω_L| < MIN_FIT_SPEED):
    // there the filtered speed does not follow the friction's sign change.
    let mut used = vec![true; rows];
    for (r, &k) in idx.iter().enumerate() {
        let q = SVector::from(sig.q[k]);
        let qd = SVector::from(sig.qd[k]);
        let qdd = SVector::from(sig.qdd[k]);
        let yg = gravity_regressor(arm, &sig.q[k]);
        let known = match cfg.mode {
            // H α + b of the prior; its gravity is what is identified.
            IdentifyMode::Links => prior.inverse_dynamics(&q, &qd, &qdd) - prior.gravity_torque(&q),
            IdentifyMode::Payload => prior.inverse_dynamics(&q, &qd, &qdd),
        };
        for i in 0..NJ {
            let row = r * NJ + i;
            y[row] = sig.tau[k][i] - known[i];
            for (c, sel) in gsel.iter().enumerate() {
                a[(row, c)] = (0..NG).map(|g| yg[(i, g)] * sel[g]).sum();
            }
            a[(row, ng + i)] = qd[i];
            a[(row, ng + NJ + i)] = (qd[i] / vs).tanh();
            if n_inertia > 0 {
                a[(row, ng + 2 * NJ + i)] = qdd[i];
            }
            used[row] = qd[i].abs() >= MIN_FIT_SPEED;
        }
    }
    let n_used: [usize; NJ] =
        std::array::from_fn(|i| (0..idx.len()).filter(|r| used[r * NJ + i]).count());
    // Weighted least squares: each joint's rows weighted by 1/σ_i (from an ordinary fit).
    let solve = |w: &[f64; NJ], y: &DVector<f64>| -> (DVector<f64>, DMatrix<f64>) {
        let mut aw = a.clone();
        let mut yw = y.clone();
        for row in 0..rows {
            let s = if used[row] { w[row % NJ] } else { 0.0 };
            aw.row_mut(row).scale_mut(s);
            yw[row] *= s;
        }
        // Column scaling for conditioning.
        let norms: Vec<f64> = (0..p).map(|c| aw.column(c).norm().max(1e-300)).collect();
        for (c, nc) in norms.iter().enumerate() {
            aw.column_mut(c).scale_mut(1.0 / nc);
        }
        let gram = aw.transpose() * &aw;
        // Symmetric eigen-decomposition: a (nearly) degenerate direction gets an
        // unbounded variance, so its parameters fail the identifiability check.
        let eig = gram.symmetric_eigen();
        let lmax = eig.eigenvalues.max();
        let mut inv = DMatrix::<f64>::zeros(p, p);
        for (e, &l) in eig.eigenvalues.iter().enumerate() {
            let v = eig.eigenvectors.column(e);
            let il = if l > 1e-13 * lmax { 1.0 / l } else { 1e300 };
            inv += v * v.transpose() * il;
        }
        let mut inv_solve = DMatrix::<f64>::zeros(p, p);
        for (e, &l) in eig.eigenvalues.iter().enumerate() {
            if l > 1e-13 * lmax {
                let v = eig.eigenvectors.column(e);
                inv_solve += v * v.transpose() * (1.0 / l);
            }
        }
        let theta_s = &inv_solve * (aw.transpose() * &yw);
        let mut theta = theta_s.clone();
        let mut cov = inv;
        for c in 0..p {
            theta[c] /= norms[c];
            for d in 0..p {
                cov[(c, d)] /= norms[c] * norms[d];
            }
        }
        (theta, cov)
    };
    let residual = |theta: &DVector<f64>, y: &DVector<f64>| y - &a * theta;
    let per_joint_rms = |res: &DVector<f64>| -> [f64; NJ] {
        std::array::from_fn(|i| {
            let s: f64 = (0..idx.len())
                .filter(|r| used[r * NJ + i])
                .map(|r| res[r * NJ + i].powi(2))
                .sum();
            (s / n_used[i].max(1) as f64).sqrt()
        })
    };
    let payload_of = |theta: &DVector<f64>| {
        let mut m = 0.0;
        let mut h = [0.0; 3];
        for (c, col) in cols.iter().enumerate().take(ng) {
            match col.name.as_str() {
                "payload m" => m = theta[c],
                "payload m·c_x" => h[0] = theta[c],
                "payload m·c_y" => h[1] = theta[c],
                "payload m·c_z" => h[2] = theta[c],
                _ => {}
            }
        }
        (m, h)
    };
    let y_base = y;
    let mut y = y_base.clone();
    let iterations = if cfg.mode == IdentifyMode::Payload {
        3
    } else {
        1
    };
    let mut fitted = None;
    for it in 0..iterations {
        if it > 0 {
            // Subtract the payload's own inertial torque (H α + b of a point mass at the
            // current estimate; its gravity is in the columns).
            let (theta, _, _) = fitted.as_ref().expect("fitted in the previous iteration");
            let (m, h) = payload_of(theta);
            if m > 1e-3 {
                let com = Vector3::new(h[0] / m, h[1] / m, h[2] / m);
                let loaded = prior
                    .with_payload(m, com)
                    .map_err(|e| bad("payload", e.to_string()))?;
                for (r, &k) in idx.iter().enumerate() {
                    let q = SVector::from(sig.q[k]);
                    let qd = SVector::from(sig.qd[k]);
                    let qdd = SVector::from(sig.qdd[k]);
                    let d = (loaded.inverse_dynamics(&q, &qd, &qdd) - loaded.gravity_torque(&q))
                        - (prior.inverse_dynamics(&q, &qd, &qdd) - prior.gravity_torque(&q));
                    for i in 0..NJ {
                        y[r * NJ + i] = y_base[r * NJ + i] - d[i];
                    }
                }
            }
        }
        let (theta0, _) = solve(&[1.0; NJ], &y);
        let rms0 = per_joint_rms(&residual(&theta0, &y));
        let w: [f64; NJ] = std::array::from_fn(|i| 1.0 / rms0[i].max(1e-9));
        let (theta, cov_w) = solve(&w, &y);
        fitted = Some((theta, cov_w, w));
    }
    let (theta, cov_w, w) = fitted.expect("at least one iteration");
    let res = residual(&theta, &y);
    let rms = per_joint_rms(&res);
    // Covariance: the weighted fit's has unit residual variance per row by construction
    // of the weights; rescale by the weighted residual variance.
    let dof = (n_used.iter().sum::<usize>() as f64 - p as f64).max(1.0);
    let s2: f64 = (0..rows)
        .filter(|&r| used[r])
        .map(|r| (res[r] * w[r % NJ]).powi(2))
        .sum::<f64>()
        / dof;
    let std: Vec<f64> = (0..p)
        .map(|c| (cov_w[(c, c)] * s2).max(0.0).sqrt())
        .collect();
    for c in 0..p {
        let unc = std[c] * cols[c].scale;
        if unc.is_nan() || unc > MAX_TORQUE_UNCERTAINTY || !theta[c].is_finite() {
            return Err(bad(
                cols[c].name.clone(),
                format!(
                    "not identifiable from this excitation: its standard error {:.3e} {} is {:.3e} N·m of torque over the joint range (at most {MAX_TORQUE_UNCERTAINTY} N·m): its regressor column is (nearly) zero or collinear with the others; excite the joints it acts on",
                    std[c], cols[c].unit, unc
                ),
            ));
        }
    }
    let max: [f64; NJ] = std::array::from_fn(|i| {
        (0..idx.len())
            .filter(|r| used[r * NJ + i])
            .map(|r| res[r * NJ + i].abs())
            .fold(0.0, f64::max)
    });
    let signal_rms: [f64; NJ] = std::array::from_fn(|i| {
        let m: f64 = idx.iter().map(|&k| sig.tau[k][i]).sum::<f64>() / idx.len() as f64;
        (idx.iter()
            .map(|&k| (sig.tau[k][i] - m).powi(2))
            .sum::<f64>()
            / idx.len() as f64)
            .sqrt()
    });
    let est = |c: usize| Estimate {
        name: cols[c].name.clone(),
        unit: cols[c].unit.to_string(),
        value: theta[c],
        std: std[c],
        prior: cols[c].prior,
    };
    let gravity: Vec<Estimate> = (0..ng).map(est).collect();
    let viscous: Vec<Estimate> = (0..NJ).map(|i| est(ng + i)).collect();
    let coulomb: Vec<Estimate> = (0..NJ).map(|i| est(ng + NJ + i)).collect();
    // The controller's model.
    let mut links: Vec<LinkParams> = prior
        .links()
        .iter()
        .enumerate()
        .map(|(k, l)| LinkParams {
            name: arm.joints[k].link_name.clone(),
            mass: l.mass,
            com: l.com.into(),
            inertia: std::array::from_fn(|r| std::array::from_fn(|c| l.inertia[(r, c)])),
            coulomb: coulomb[k].value.max(0.0),
            viscous: viscous[k].value.max(0.0),
        })
        .collect();
    let mut payload = None;
    match cfg.mode {
        IdentifyMode::Links => {
            // β = π_B + K π_D: move the kept columns (first moments, tip first) by the
            // change of their base parameter; the masses stay the prior's.
            let beta_prior = basis.base(&prior_g);
            for (b, &c) in basis.kept.iter().enumerate() {
                let k = c / 4;
                let delta = gravity[b].value - beta_prior[b];
                if c % 4 == 0 {
                    links[k].mass += delta;
                    if links[k].mass.is_nan() || links[k].mass <= 0.0 {
                        return Err(bad(
                            gravity[b].name.clone(),
                            format!(
                                "identified value {} gives link {} a mass of {} kg",
                                gravity[b].value, links[k].name, links[k].mass
                            ),
                        ));
                    }
                } else {
                    let h = links[k].mass * links[k].com[c % 4 - 1] + delta;
                    links[k].com[c % 4 - 1] = h / links[k].mass;
                }
            }
        }
        IdentifyMode::Payload => {
            let mut m = 0.0;
            let mut h = [0.0; 3];
            for e in &gravity {
                match e.name.as_str() {
                    "payload m" => m = e.value,
                    "payload m·c_x" => h[0] = e.value,
                    "payload m·c_y" => h[1] = e.value,
                    _ => h[2] = e.value,
                }
            }
            if m.is_nan() || m <= 1e-3 {
                return Err(bad(
                    "payload m",
                    format!(
                        "identified {m:.4} kg: no payload (at least 1 g) to identify; use mode links"
                    ),
                ));
            }
            let com = [h[0] / m, h[1] / m, h[2] / m];
            payload = Some(Payload { mass: m, com });
            let chain = prior
                .with_payload(m, Vector3::from(com))
                .map_err(|e| bad("payload", e.to_string()))?;
            let l = &chain.links()[NJ - 1];
            links[NJ - 1].mass = l.mass;
            links[NJ - 1].com = l.com.into();
            links[NJ - 1].inertia =
                std::array::from_fn(|r| std::array::from_fn(|c| l.inertia[(r, c)]));
        }
    }
    Ok(Identified {
        format: MODEL_FORMAT.to_string(),
        robot: arm.name.clone(),
        joints: std::array::from_fn(|i| arm.joints[i].name.clone()),
        mode: cfg.mode,
        seed: cfg.seed,
        duration: cfg.excitation.duration,
        model_error: cfg.model_error,
        gravity,
        payload,
        coulomb,
        viscous,
        not_identifiable,
        residuals: Residuals {
            rms,
            max,
            signal_rms,
            samples: n_used,
        },
        links,
    })
}

/// The true base gravity parameters of `arm` carrying `payload_mass` kg at the tool tip
/// (what [`identify`] in `links` mode should find), in [`GravityBasis::of`]`(arm)` order.
pub fn true_base_gravity(arm: &ArmModel, payload_mass: f64) -> DVector<f64> {
    GravityBasis::of(arm).base(&gravity_parameters(&with_payload(arm, payload_mass)))
}
