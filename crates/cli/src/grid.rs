//! `bench-touch --grid`: the touch benchmark over joint-space surface stiffness x approach
//! speed x method, with the goal criteria of issue 11 judged per cell.
//!
//! A cell is an ordinary scenario: `env = "custom"` with the surface of
//! `SurfaceParams::for_joint_stiffness` (nearly rigid plate, contact damping ratio 0.05),
//! `approach_speed = -speed`, and a physics step fine enough for the contact (see
//! `softtouch_sim::environment::contact_physics_dt`); its TOML (`softtouch run --print-config`) reproduces it.
//!
//! The criteria (all on the touching joint):
//! - `settle`: `settle_s <= 0.5` s after first contact;
//! - `separations`: no loss of contact after the switch to force mode (a run that never
//!   switches fails);
//! - `peak`: `peak <= 1.10 max(|F_ref|, floor)`, i.e. `peak_over_floor <= 1.10` with
//!   `peak_over_floor = peak_ratio / max(1, floor_ratio)`;
//! - `steady`: `steady_err_ratio <= 0.01`.

use serde::Serialize;
use softtouch_sim::environment::contact_physics_dt;
use softtouch_sim::{ArmModel, EnvName, Method, Metrics, ScenarioConfig, SurfaceParams};

use crate::table::{align, settle};
use crate::Failure;

/// Default joint-space stiffnesses at the touching joint, N·m/rad.
pub const DEFAULT_STIFFNESS: &str = "1e2,1e3,1e4,1e5,1e6";
/// Default approach speeds (magnitudes), rad/s.
pub const DEFAULT_SPEEDS: &str = "0.25,0.5,1.0";

/// Settling limit, s after first contact.
pub const SETTLE_LIMIT: f64 = 0.5;
/// Peak limit over `max(|F_ref|, floor)`.
pub const PEAK_LIMIT: f64 = 1.10;
/// Steady error limit over |F_ref|.
pub const STEADY_LIMIT: f64 = 0.01;
/// Parses a comma-separated list of positive finite numbers at most `max` for `flag`.
pub fn parse_list(flag: &str, s: &str, unit: &str, max: f64) -> Result<Vec<f64>, Failure> {
    let mut out = Vec::new();
    for item in s.split(',').map(str::trim).filter(|x| !x.is_empty()) {
        let v: f64 = item
            .parse()
            .map_err(|_| Failure(format!("{flag}: {item:?} is not a number")))?;
        if !(v.is_finite() && v > 0.0 && v <= max) {
            return Err(Failure(format!(
                "{flag}: {item} must be finite, positive and at most {max:e} {unit}"
            )));
        }
        out.push(v);
    }
    if out.is_empty() {
        return Err(Failure(format!("{flag}: needs at least one value")));
    }
    Ok(out)
}

/// One cell's scenario, from `base` (everything but the surface, the speed, the method,
/// the duration and the physics step).
pub fn cell_config(
    model: &ArmModel,
    base: &ScenarioConfig,
    k_en: f64,
    speed: f64,
    method: Method,
    duration: f64,
) -> Result<ScenarioConfig, Failure> {
    let p = SurfaceParams::for_joint_stiffness(k_en, model)
        .map_err(|e| Failure(format!("--stiffness {k_en}: {e}")))?;
    let cfg = ScenarioConfig {
        env: EnvName::Custom,
        custom: p.into(),
        method,
        duration,
        approach_speed: -speed,
        physics_dt: contact_physics_dt(model, k_en, base.control_dt),
        ..base.clone()
    };
    cfg.validate().map_err(|e| match e {
        softtouch_sim::SimError::BadValue { field, reason, .. } if field == "duration" => {
            Failure(format!("--duration: {reason}"))
        }
        e => e.into(),
    })?;
    Ok(cfg)
}

/// Pass or fail of each criterion (see the module docs).
#[derive(Clone, Copy, Debug, Serialize, PartialEq, Eq)]
pub struct Pass {
    /// Settles within 0.5 s of first contact.
    pub pass_settle: bool,
    /// No separation after the switch.
    pub pass_separations: bool,
    /// Peak within 1.10 max(|F_ref|, floor).
    pub pass_peak: bool,
    /// Steady error within 1 % of |F_ref|.
    pub pass_steady: bool,
    /// All four.
    pub pass_all: bool,
}

/// One cell of the grid (`--json` keys: these and the [`Metrics`] fields).
#[derive(Clone, Debug, Serialize)]
pub struct Cell {
    /// Joint-space surface stiffness, N·m/rad.
    pub k_en: f64,
    /// Approach speed (magnitude), rad/s.
    pub speed: f64,
    /// Method.
    pub method: Method,
    /// Physics step of the run, s.
    pub physics_dt: f64,
    /// The run's metrics.
    #[serde(flatten)]
    pub metrics: Metrics,
    /// `peak_ratio / max(1, floor_ratio)`.
    pub peak_over_floor: Option<f64>,
    /// The criteria.
    #[serde(flatten)]
    pub pass: Pass,
}

impl Cell {
    /// Judges a finished run of `cfg` on a surface of `k_en`.
    pub fn new(k_en: f64, cfg: &ScenarioConfig, m: &Metrics) -> Self {
        let peak_over_floor = m
            .peak_ratio
            .map(|p| p / m.floor_ratio.unwrap_or(0.0).max(1.0));
        let pass_settle = m.settle_s.is_some_and(|s| s <= SETTLE_LIMIT);
        let pass_separations = m.separations_after_switch == Some(0);
        let pass_peak = peak_over_floor.is_some_and(|p| p <= PEAK_LIMIT);
        let pass_steady = m.steady_err_ratio.is_some_and(|e| e <= STEADY_LIMIT);
        Cell {
            k_en,
            speed: -cfg.approach_speed,
            method: cfg.method,
            physics_dt: cfg.physics_dt,
            metrics: *m,
            peak_over_floor,
            pass: Pass {
                pass_settle,
                pass_separations,
                pass_peak,
                pass_steady,
                pass_all: pass_settle && pass_separations && pass_peak && pass_steady,
            },
        }
    }
}

fn f(v: Option<f64>, digits: usize) -> String {
    v.map_or("-".to_string(), |x| format!("{x:.digits$}"))
}

fn pf(ok: bool) -> String {
    if ok { "PASS" } else { "FAIL" }.to_string()
}

/// Per method, in the order of `methods`: (cells passing all, total).
pub fn summary(cells: &[Cell], methods: &[Method]) -> Vec<(Method, usize, usize)> {
    methods
        .iter()
        .map(|&m| {
            let of: Vec<&Cell> = cells.iter().filter(|c| c.method == m).collect();
            (m, of.iter().filter(|c| c.pass.pass_all).count(), of.len())
        })
        .collect()
}

/// The table (one row per cell), its legend and the summary lines.
pub fn render(cells: &[Cell], methods: &[Method]) -> String {
    let header = [
        "K_en",
        "speed",
        "method",
        "contact",
        "switch",
        "settle",
        "peak/floor",
        "seps",
        "steady",
        "ripple",
        "settle",
        "seps",
        "peak",
        "steady",
    ];
    let units = [
        "N·m/rad", "rad/s", "", "s", "s", "s", "", "switch", "%", "%", "<=0.5s", "=0", "<=1.10",
        "<=1%",
    ];
    let mut rows: Vec<Vec<String>> = vec![
        header.iter().map(|s| s.to_string()).collect(),
        units.iter().map(|s| s.to_string()).collect(),
    ];
    let pct = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{:.1}", 100.0 * x));
    for c in cells {
        let m = &c.metrics;
        rows.push(vec![
            format!("{:.0e}", c.k_en),
            format!("{}", c.speed),
            c.method.name().to_string(),
            f(m.first_contact_s, 4),
            f(m.switch_s, 3),
            settle(m),
            f(c.peak_over_floor, 2),
            m.separations_after_switch
                .map_or("-".to_string(), |v| v.to_string()),
            pct(m.steady_err_ratio),
            pct(m.ripple_ratio),
            pf(c.pass.pass_settle),
            pf(c.pass.pass_separations),
            pf(c.pass.pass_peak),
            pf(c.pass.pass_steady),
        ]);
    }
    let mut out = align(&rows, 0);
    out.push_str(
        "contact: first contact (physics rate); switch: first control period in force mode; settle: from\n\
         first contact until within 5 % of Fref for good; peak/floor: peak |contact torque| (physics rate)\n\
         over max(|Fref|, impact floor); seps: losses of contact after the switch; steady: |mean - Fref| and\n\
         ripple: rms about the mean, last 1 s, % of |Fref|. PASS/FAIL: settle <= 0.5 s, 0 separations after\n\
         the switch, peak/floor <= 1.10, steady error <= 1 %.\n",
    );
    for (m, pass, total) in summary(cells, methods) {
        let n = |f: fn(&Pass) -> bool| cells.iter().filter(|c| c.method == m && f(&c.pass)).count();
        out.push_str(&format!(
            "{m}: {pass}/{total} cells pass all criteria (settle {}, separations {}, peak {}, steady {})\n",
            n(|p| p.pass_settle),
            n(|p| p.pass_separations),
            n(|p| p.pass_peak),
            n(|p| p.pass_steady),
        ));
    }
    out
}
