//! `bench-touch --observers`: the two external-torque estimators side by side (eq. 5's
//! reaction force observer and the generalized-momentum observer, `controller.estimator`)
//! on each surface, with the estimate's accuracy, lag at the impact and noise
//! (`docs/observers.md`).
//!
//! Per run, at the touching joint and at the control rate (the 1 kHz records):
//! - `est rms contact` / `est rms steady`: the table's metrics (`crates/sim/src/metrics.rs`);
//! - `lag`: the first true peak `P1` is the true push (contact torque in the push direction)
//!   at its first local maximum at or above `|F_th|`; the lag is the time from the true push
//!   crossing `P1 / 2` to the estimate crossing it (both the first upward crossing after
//!   first contact, linearly interpolated between samples), ms;
//! - `lag Fth`: the same delay at `|F_th|`, the level the switch acts on;
//! - `impact est/true`: the largest push of the estimate within 50 ms of first contact over
//!   the true one's;
//! - `est ripple`: RMS of the estimate about its mean over the last 1 s, % of |F_ref| (the
//!   true force's own `ripple` beside it, over the same second);
//! - `steady err`, `settle`: the true force's, as in the table (the closed loop runs on the
//!   estimate).

use serde::Serialize;
use softtouch_sim::environment::PAPER_JOINT;
use softtouch_sim::{ArmModel, EnvName, Method, Records, Scenario, ScenarioConfig};

use crate::progress::Progress;
use crate::{interrupted, parallel, Failure};

/// One estimator of a run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Estimator {
    /// Eq. 5 (the default).
    Reaction,
    /// The momentum observer with gain `K_O`, rad/s.
    Momentum(f64),
}

impl Estimator {
    fn label(self) -> String {
        match self {
            Estimator::Reaction => "reaction".into(),
            Estimator::Momentum(k) => format!("momentum {k}"),
        }
    }
}

/// How a run's friction model is evaluated (`--friction-comp`): the controller's
/// `friction_compensation` with `friction_speed_filter` (s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FrictionComp {
    /// As the method configures it (`proposed`: `f(ω̂_L)`; `adaptive`: low-passed 0.01 s).
    Method,
    /// `f(ω̂_L)` (the paper's eq. 5, no filter).
    Plain,
    /// `f` of `ω̂_L` low-passed over 0.01 s.
    Filtered,
    /// `f` at the speed reference.
    Reference,
    /// `f` of `ω̂_L` with the 0.02 rad/s stiction band (the method's filter).
    Band,
    /// `f` of `ω̂_L` low-passed over 0.01 s with the 0.02 rad/s stiction band.
    FilteredBand,
}

/// The names `--friction-comp` takes, in [`FrictionComp`]'s order.
pub const FRICTION_COMP_NAMES: [&str; 6] = [
    "method",
    "plain",
    "filtered",
    "reference",
    "band",
    "filtered_band",
];

impl FrictionComp {
    /// The name `--friction-comp` takes.
    pub fn label(self) -> &'static str {
        match self {
            FrictionComp::Method => "method",
            FrictionComp::Plain => "plain",
            FrictionComp::Filtered => "filtered",
            FrictionComp::Reference => "reference",
            FrictionComp::Band => "band",
            FrictionComp::FilteredBand => "filtered_band",
        }
    }

    /// Sets the controller keys of this choice (none for [`FrictionComp::Method`]).
    pub fn apply(self, c: &mut toml::Table) {
        let mode = |c: &mut toml::Table, m: &str| {
            c.insert(
                "friction_compensation".into(),
                toml::Value::String(m.into()),
            )
        };
        let filter = |c: &mut toml::Table| {
            c.insert("friction_speed_filter".into(), toml::Value::Float(0.01))
        };
        match self {
            FrictionComp::Method => {}
            FrictionComp::Plain => {
                mode(c, "estimate");
                c.insert("friction_speed_filter".into(), toml::Value::Float(0.0));
            }
            FrictionComp::Filtered => {
                mode(c, "estimate");
                filter(c);
            }
            FrictionComp::Reference => {
                mode(c, "reference");
            }
            FrictionComp::Band => {
                mode(c, "stiction_band");
                c.insert("friction_speed_filter".into(), toml::Value::Float(0.0));
            }
            FrictionComp::FilteredBand => {
                mode(c, "stiction_band");
                filter(c);
            }
        }
    }
}

/// `--friction-comp NAME,...` ([`FRICTION_COMP_NAMES`]).
pub fn friction_comps(list: &str) -> Result<Vec<FrictionComp>, Failure> {
    let all = [
        FrictionComp::Method,
        FrictionComp::Plain,
        FrictionComp::Filtered,
        FrictionComp::Reference,
        FrictionComp::Band,
        FrictionComp::FilteredBand,
    ];
    let mut out = Vec::new();
    for s in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let Some(k) = FRICTION_COMP_NAMES.iter().position(|n| *n == s) else {
            return Err(Failure(format!(
                "--friction-comp: unknown choice {s:?} (expected {})",
                FRICTION_COMP_NAMES.join(", ")
            )));
        };
        if !out.contains(&all[k]) {
            out.push(all[k]);
        }
    }
    if out.is_empty() {
        return Err(Failure("--friction-comp needs at least one choice".into()));
    }
    Ok(out)
}

/// One row of the comparison.
#[derive(Debug, Serialize)]
pub struct ObserverRow {
    env: &'static str,
    method: &'static str,
    estimator: &'static str,
    /// The friction compensation (`--friction-comp`).
    friction: &'static str,
    /// `K_O`, rad/s (momentum only).
    momentum_bandwidth: Option<f64>,
    est_rms_contact_ratio: Option<f64>,
    est_rms_steady_ratio: Option<f64>,
    /// First true peak of the push, N·m.
    first_peak: Option<f64>,
    /// Delay of the estimate crossing half the first true peak, s (none: the estimate
    /// never reaches it).
    lag_s: Option<f64>,
    /// Delay of the estimate crossing `|F_th|` (the switch level), s.
    lag_threshold_s: Option<f64>,
    /// The estimate's largest push within 50 ms of first contact over the true one's.
    impact_peak_ratio: Option<f64>,
    /// RMS of the estimate about its mean over the last 1 s, over |F_ref|.
    est_ripple_ratio: Option<f64>,
    /// RMS of the true force about its mean over the last 1 s, over |F_ref|.
    ripple_ratio: Option<f64>,
    steady_err_ratio: Option<f64>,
    settle_s: Option<f64>,
    peak_ratio: Option<f64>,
}

/// The first upward crossing of `level` by `v` at or after sample `from`, interpolated (s).
fn crossing(t: &[f64], v: &[f64], from: usize, level: f64) -> Option<f64> {
    (from.max(1)..v.len()).find_map(|k| {
        (v[k - 1] < level && v[k] >= level).then(|| {
            let f = (level - v[k - 1]) / (v[k] - v[k - 1]);
            t[k - 1] + f * (t[k] - t[k - 1])
        })
    })
}

/// RMS about the mean.
fn ripple(v: &[f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    Some((v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt())
}

fn config(
    env: EnvName,
    method: Method,
    est: Estimator,
    friction: FrictionComp,
    duration: f64,
) -> ScenarioConfig {
    let mut cfg = ScenarioConfig {
        duration,
        ..ScenarioConfig::paper(env, method)
    };
    friction.apply(&mut cfg.controller);
    if let Estimator::Momentum(k) = est {
        cfg.controller
            .insert("estimator".into(), toml::Value::String("momentum".into()));
        cfg.controller
            .insert("momentum_bandwidth".into(), toml::Value::Float(k));
    }
    cfg
}

fn run_one(
    model: &ArmModel,
    cfg: &ScenarioConfig,
    est: Estimator,
    friction: FrictionComp,
    progress: &Progress,
) -> Result<Option<ObserverRow>, Failure> {
    if interrupted() {
        return Ok(None);
    }
    let mut sc = Scenario::with_records(model, cfg, Records::Stream)?;
    let j = PAPER_JOINT;
    let sign = if cfg.force_ref < 0.0 { -1.0 } else { 1.0 };
    let (mut t, mut push, mut est_push) = (Vec::new(), Vec::new(), Vec::new());
    let mut pending = 0;
    while let Some(r) = sc.step() {
        t.push(r.t);
        push.push(sign * r.contact_torque[j]);
        est_push.push(sign * r.est_external_torque[j]);
        pending += 1;
        if pending == 200 {
            progress.inc(pending);
            pending = 0;
            if interrupted() {
                return Ok(None);
            }
        }
    }
    progress.inc(pending);
    let result = sc.finish();
    let m = &result.metrics;
    let fr = cfg.force_ref.abs();
    let first = push.iter().position(|&p| p > 0.0);
    let threshold = cfg.switch_threshold.abs();
    let first_peak = first.and_then(|f| {
        (f.max(1)..push.len().saturating_sub(1))
            .find(|&k| push[k] >= threshold && push[k] >= push[k - 1] && push[k] > push[k + 1])
            .map(|k| push[k])
    });
    let lag_s = match (first, first_peak) {
        (Some(f), Some(p1)) => {
            match (
                crossing(&t, &push, f, p1 / 2.0),
                crossing(&t, &est_push, f, p1 / 2.0),
            ) {
                (Some(a), Some(b)) => Some(b - a),
                _ => None,
            }
        }
        _ => None,
    };
    let lag_threshold_s = first.and_then(|f| {
        match (
            crossing(&t, &push, f, threshold),
            crossing(&t, &est_push, f, threshold),
        ) {
            (Some(a), Some(b)) => Some(b - a),
            _ => None,
        }
    });
    let window = (0.05 / cfg.control_dt).round() as usize;
    let impact_peak_ratio = first.and_then(|f| {
        let end = (f + window).min(push.len());
        let max = |v: &[f64]| v[f..end].iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let truth = max(&push);
        (truth > 0.0).then(|| max(&est_push) / truth)
    });
    let last_s = (1.0 / cfg.control_dt).round() as usize;
    let tail = push.len().saturating_sub(last_s);
    let (name, k_o) = match est {
        Estimator::Reaction => ("reaction", None),
        Estimator::Momentum(k) => ("momentum", Some(k)),
    };
    Ok(Some(ObserverRow {
        env: cfg.env.name(),
        method: cfg.method.name(),
        estimator: name,
        friction: friction.label(),
        momentum_bandwidth: k_o,
        est_rms_contact_ratio: m.est_rms_contact_ratio,
        est_rms_steady_ratio: m.est_rms_steady_ratio,
        first_peak,
        lag_s,
        lag_threshold_s,
        impact_peak_ratio,
        est_ripple_ratio: first.and(ripple(&est_push[tail..]).map(|r| r / fr)),
        ripple_ratio: first.and(ripple(&push[tail..]).map(|r| r / fr)),
        steady_err_ratio: m.steady_err_ratio,
        settle_s: m.settle_s,
        peak_ratio: m.peak_ratio,
    }))
}

/// Runs every env x method x estimator x friction compensation and returns the rows in
/// that order.
pub fn run(
    model: &ArmModel,
    envs: &[EnvName],
    methods: &[Method],
    estimators: &[Estimator],
    frictions: &[FrictionComp],
    duration: f64,
) -> Result<Option<Vec<ObserverRow>>, Failure> {
    let mut jobs = Vec::new();
    for &e in envs {
        for &m in methods {
            for &est in estimators {
                for &f in frictions {
                    jobs.push((config(e, m, est, f, duration), est, f));
                }
            }
        }
    }
    let total: u64 = jobs.iter().map(|(c, _, _)| c.steps() as u64).sum();
    let progress = Progress::new(total, "bench-touch --observers");
    let rows = parallel(&jobs, |(cfg, est, f)| {
        run_one(model, cfg, *est, *f, &progress)
    })?;
    progress.finish();
    if interrupted() {
        return Ok(None);
    }
    Ok(Some(rows.into_iter().flatten().collect()))
}

/// `--momentum-bandwidth K,...` (rad/s, each positive and finite) as the estimators to
/// compare: eq. 5 first, then the momentum observer at each gain.
pub fn estimators(list: &str) -> Result<Vec<Estimator>, Failure> {
    let mut out = vec![Estimator::Reaction];
    for s in list.split(',').filter(|s| !s.trim().is_empty()) {
        let k: f64 = s.trim().parse().map_err(|_| {
            Failure(format!(
                "--momentum-bandwidth: {:?} is not a number (rad/s)",
                s.trim()
            ))
        })?;
        if !k.is_finite() || k <= 0.0 {
            return Err(Failure(format!(
                "--momentum-bandwidth: must be positive and finite, rad/s (got {k})"
            )));
        }
        out.push(Estimator::Momentum(k));
    }
    if out.len() == 1 {
        return Err(Failure(
            "--momentum-bandwidth needs at least one gain".into(),
        ));
    }
    Ok(out)
}

/// The table.
pub fn render(rows: &[ObserverRow]) -> String {
    let pct = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{:.1}", 100.0 * x));
    let ms = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{:.1}", 1e3 * x));
    let mut s = String::new();
    s.push_str(&format!(
        "{:<10} {:<9} {:<14} {:<13} {:>9} {:>9} {:>6} {:>7} {:>6} {:>7} {:>8} {:>7} {:>7} {:>7}\n",
        "env",
        "method",
        "estimator",
        "friction",
        "est rms",
        "est rms",
        "lag",
        "peak1",
        "lag",
        "impact",
        "est",
        "ripple",
        "steady",
        "settle"
    ));
    s.push_str(&format!(
        "{:<10} {:<9} {:<14} {:<13} {:>9} {:>9} {:>6} {:>7} {:>6} {:>7} {:>8} {:>7} {:>7} {:>7}\n",
        "",
        "",
        "(K_O rad/s)",
        "",
        "contact %",
        "steady %",
        "Fth ms",
        "N·m",
        "P1/2 ms",
        "est/true",
        "ripple %",
        "%",
        "err %",
        "s"
    ));
    s.push_str(&format!("{}\n", "-".repeat(138)));
    for r in rows {
        let est = match r.momentum_bandwidth {
            Some(k) => Estimator::Momentum(k).label(),
            None => Estimator::Reaction.label(),
        };
        s.push_str(&format!(
            "{:<10} {:<9} {:<14} {:<13} {:>9} {:>9} {:>6} {:>7} {:>6} {:>7} {:>8} {:>7} {:>7} {:>7}\n",
            r.env,
            r.method,
            est,
            r.friction,
            pct(r.est_rms_contact_ratio),
            pct(r.est_rms_steady_ratio),
            ms(r.lag_threshold_s),
            r.first_peak.map_or("-".into(), |p| format!("{p:.1}")),
            ms(r.lag_s),
            r.impact_peak_ratio
                .map_or("-".into(), |x| format!("{x:.2}")),
            pct(r.est_ripple_ratio),
            pct(r.ripple_ratio),
            pct(r.steady_err_ratio),
            r.settle_s.map_or("never".into(), |x| format!("{x:.2}")),
        ));
    }
    s.push_str(
        "est rms: estimate - truth, from 50 ms after contact / last 2 s; lag Fth: the estimate's first\n\
         crossing of |F_th| (the switch level) after the truth's; peak1: the true push at its first local\n\
         maximum at or above |F_th|; lag P1/2: the same delay at peak1/2 (-: the estimate never gets\n\
         there); impact est/true: largest push within 50 ms of first contact, estimate over truth\n\
         (crossings interpolated between the 1 kHz samples); est ripple / ripple: rms about the mean\n\
         over the last 1 s of the estimate / the true force; steady err, settle: the true force (as in\n\
         the table); % of |Fref|. friction (--friction-comp): method = as the method sets it (proposed\n\
         plain, adaptive filtered), plain = f(w_L) (eq. 5), filtered = f of w_L low-passed 0.01 s,\n\
         reference = f at the speed reference, band = f of w_L with a 0.02 rad/s stiction band,\n\
         filtered_band = both.\n",
    );
    s
}
