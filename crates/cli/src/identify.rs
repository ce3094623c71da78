//! `softtouch identify`, `--model FILE`, `--model-error SPEC` and the model-error section of
//! `bench-touch`.

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::Serialize;
use softtouch_sim::controller::ModelError;
use softtouch_sim::identify::{identify, Identified, IdentifyConfig, IdentifyMode};
use softtouch_sim::{
    run_with_controller_model, ArmModel, EnvName, Method, ScenarioConfig, SimError,
};

use crate::output::create_part;
use crate::output::{write_error, Pending};
use crate::Failure;

/// Parses `mass=1.3,payload=2,friction=0.7` (any subset, any order) into a [`ModelError`],
/// with the scenario's ranges.
pub fn parse_model_error(flag: &str, spec: &str) -> Result<ModelError, Failure> {
    let mut e = ModelError::default();
    let parts: Vec<&str> = spec
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .collect();
    if parts.is_empty() {
        return Err(Failure(format!(
            "{flag}: empty (expected e.g. mass=1.3, payload=2 or mass=1.3,payload=2)"
        )));
    }
    for p in parts {
        let Some((k, v)) = p.split_once('=') else {
            return Err(Failure(format!(
                "{flag}: {p:?} is not key=value (keys: mass, friction, payload)"
            )));
        };
        let (k, v) = (k.trim(), v.trim());
        let x: f64 = v
            .parse()
            .map_err(|_| Failure(format!("{flag}: {k}: {v:?} is not a number")))?;
        match k {
            "mass" => e.mass_scale = x,
            "friction" => e.friction_scale = x,
            "payload" => e.payload_mass = x,
            _ => {
                return Err(Failure(format!(
                    "{flag}: unknown key {k:?} (expected mass, friction or payload)"
                )))
            }
        }
    }
    let cfg = ScenarioConfig {
        model_error: e,
        ..Default::default()
    };
    match cfg.validate() {
        Ok(()) => Ok(e),
        Err(SimError::BadValue { field, reason, .. }) => {
            let key = match field.as_str() {
                "model_error.mass_scale" => "mass",
                "model_error.friction_scale" => "friction",
                "model_error.payload_mass" => "payload",
                other => other,
            };
            Err(Failure(format!("{flag}: {key} {reason}")))
        }
        Err(other) => Err(other.into()),
    }
}

/// The label of a model error: `nominal`, or its non-default keys (`mass=1.3,payload=2`).
pub fn label(e: &ModelError) -> String {
    let mut parts = Vec::new();
    if e.mass_scale != 1.0 {
        parts.push(format!("mass={}", e.mass_scale));
    }
    if e.friction_scale != 1.0 {
        parts.push(format!("friction={}", e.friction_scale));
    }
    if e.payload_mass != 0.0 {
        parts.push(format!("payload={}", e.payload_mass));
    }
    if parts.is_empty() {
        "nominal".to_string()
    } else {
        parts.join(",")
    }
}

/// Loads an identified model file (`--model`) and checks it against `arm`.
pub fn load_model(path: &Path, arm: &ArmModel) -> Result<Identified, Failure> {
    let file = path.display().to_string();
    let id = Identified::load(path)?;
    id.link_chain(arm, &file)?;
    Ok(id)
}

/// Writes `id` to `out` (through a temporary file).
pub fn write_model(id: &Identified, out: &Path) -> Result<PathBuf, Failure> {
    let (mut f, part) = create_part(out)?;
    f.write_all(id.to_toml().as_bytes())
        .and_then(|()| f.sync_all())
        .map_err(|e| write_error(out, &e))?;
    Pending::new(part, out.to_path_buf()).commit()
}

/// The text `softtouch identify` prints about a result.
pub fn summary(id: &Identified) -> String {
    let mut s = format!(
        "identify ({}) on {}: {} s excitation, seed {}, {:?} samples per joint; prior {}\n\n",
        id.mode,
        id.robot,
        id.duration,
        id.seed,
        id.residuals.samples,
        label(&id.model_error)
    );
    s.push_str(&format!(
        "{:<40} {:>11} {:>9} {:>11}  unit\n",
        "parameter", "value", "std", "prior"
    ));
    s.push_str(&format!("{}\n", "-".repeat(82)));
    for e in id.gravity.iter().chain(&id.coulomb).chain(&id.viscous) {
        s.push_str(&format!(
            "{:<40} {:>11.5} {:>9.1e} {:>11.5}  {}\n",
            e.name, e.value, e.std, e.prior, e.unit
        ));
    }
    if let Some(p) = &id.payload {
        s.push_str(&format!(
            "\npayload: {:.4} kg at ({:.4}, {:.4}, {:.4}) m in the last link's frame\n",
            p.mass, p.com[0], p.com[1], p.com[2]
        ));
    }
    if !id.not_identifiable.is_empty() {
        s.push_str("\nnot identifiable on this arm (left at the prior):\n");
        for n in &id.not_identifiable {
            s.push_str(&format!("  {n}\n"));
        }
    }
    let r = &id.residuals;
    s.push_str("\nresiduals (N·m):");
    for i in 0..r.rms.len() {
        s.push_str(&format!(
            "  {} rms {:.3} max {:.3} (signal rms {:.2})",
            id.joints[i], r.rms[i], r.max[i], r.signal_rms[i]
        ));
        if i + 1 < r.rms.len() {
            s.push(';');
        }
    }
    s.push('\n');
    s
}

/// One identification of the model-error section, by the case it was made for.
pub fn identify_case(
    arm: &ArmModel,
    err: &ModelError,
    mode: IdentifyMode,
) -> Result<Identified, Failure> {
    let cfg = IdentifyConfig {
        mode,
        model_error: *err,
        ..Default::default()
    };
    identify(arm, &cfg).map_err(|e| Failure(format!("identify ({mode}) for {}: {e}", label(err))))
}

/// The online bias of a model-error run (`--online-bias`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum OnlineBiasChoice {
    /// As the method configures it.
    Method,
    /// Off.
    Off,
    /// On (the core's default time constant and limit).
    On,
}

impl OnlineBiasChoice {
    /// The name `--online-bias` takes.
    pub fn label(self) -> &'static str {
        match self {
            OnlineBiasChoice::Method => "method",
            OnlineBiasChoice::Off => "off",
            OnlineBiasChoice::On => "on",
        }
    }

    /// Sets `online_bias.enabled` in a `[controller]` table (nothing for `method`).
    pub fn apply(self, c: &mut toml::Table) {
        let on = match self {
            OnlineBiasChoice::Method => return,
            OnlineBiasChoice::Off => false,
            OnlineBiasChoice::On => true,
        };
        let mut t = toml::Table::new();
        t.insert("enabled".into(), toml::Value::Boolean(on));
        c.insert("online_bias".into(), toml::Value::Table(t));
    }
}

/// `--online-bias CHOICE,...` (method, off, on).
pub fn online_biases(list: &str) -> Result<Vec<OnlineBiasChoice>, Failure> {
    let mut out = Vec::new();
    for s in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let c = match s {
            "method" => OnlineBiasChoice::Method,
            "off" => OnlineBiasChoice::Off,
            "on" => OnlineBiasChoice::On,
            _ => {
                return Err(Failure(format!(
                    "--online-bias: unknown choice {s:?} (expected method, off or on)"
                )))
            }
        };
        if !out.contains(&c) {
            out.push(c);
        }
    }
    if out.is_empty() {
        return Err(Failure("--online-bias needs at least one choice".into()));
    }
    Ok(out)
}

/// One row of the model-error table.
#[derive(Clone, Debug, Serialize)]
pub struct ErrorRow {
    /// The case (`nominal`, `mass=1.3`, ...).
    pub model_error: String,
    /// The controller's model: `urdf` (with the error) or `identified (links|payload)`.
    pub model: String,
    /// Environment.
    pub env: EnvName,
    /// Method.
    pub method: Method,
    /// The friction compensation (`--friction-comp`).
    pub friction: &'static str,
    /// The online bias (`--online-bias`).
    pub online_bias: &'static str,
    /// Steady error of the true force, `|mean(F) − F_ref|` over the last 1 s, over |F_ref|.
    pub steady_err_ratio: Option<f64>,
    /// Mean of (estimate − true) over the last 1 s, over |F_ref|.
    pub est_bias_ratio: Option<f64>,
    /// RMS of (estimate − true) over the last 2 s, over |F_ref|.
    pub est_rms_steady_ratio: Option<f64>,
}

/// A run of the model-error section.
#[derive(Clone)]
pub struct ErrorJob {
    /// Index of the case.
    pub case: usize,
    /// Which identification (index into the identifications), or none (the URDF).
    pub identified: Option<usize>,
    /// The scenario.
    pub cfg: ScenarioConfig,
    /// The `model` column.
    pub model: String,
    /// The `friction` column (`--friction-comp`).
    pub friction: &'static str,
    /// The `online bias` column (`--online-bias`).
    pub online_bias: &'static str,
}

/// The runs of the model-error section: for each case, the URDF with the error ("before"),
/// then each identification of that case ("after"; the prior's mass and friction error is
/// in the identified model, the payload stays on the arm).
pub fn error_jobs(
    cases: &[ModelError],
    idents: &[(usize, IdentifyMode)],
    envs: &[EnvName],
    methods: &[Method],
    duration: f64,
) -> Vec<ErrorJob> {
    let mut jobs = Vec::new();
    for (c, err) in cases.iter().enumerate() {
        let mut models: Vec<(Option<usize>, String, ModelError)> =
            vec![(None, "urdf".to_string(), *err)];
        for (k, (case, mode)) in idents.iter().enumerate() {
            if *case == c {
                models.push((
                    Some(k),
                    format!("identified ({mode})"),
                    ModelError {
                        payload_mass: err.payload_mass,
                        ..Default::default()
                    },
                ));
            }
        }
        for (identified, model, me) in models {
            for &env in envs {
                for &m in methods {
                    jobs.push(ErrorJob {
                        case: c,
                        identified,
                        cfg: ScenarioConfig {
                            duration,
                            model_error: me,
                            ..ScenarioConfig::paper(env, m)
                        },
                        model: model.clone(),
                        friction: "method",
                        online_bias: "method",
                    });
                }
            }
        }
    }
    jobs
}

/// Runs one job of the model-error section.
pub fn run_error_job(
    arm: &ArmModel,
    cases: &[ModelError],
    idents: &[Identified],
    job: &ErrorJob,
) -> Result<ErrorRow, Failure> {
    let r = run_with_controller_model(arm, &job.cfg, job.identified.map(|k| &idents[k]))?;
    Ok(ErrorRow {
        model_error: label(&cases[job.case]),
        model: job.model.clone(),
        env: job.cfg.env,
        method: job.cfg.method,
        friction: job.friction,
        online_bias: job.online_bias,
        steady_err_ratio: r.metrics.steady_err_ratio,
        est_bias_ratio: r.estimate_bias_ratio(),
        est_rms_steady_ratio: r.metrics.est_rms_steady_ratio,
    })
}

/// The model-error table.
pub fn render(rows: &[ErrorRow]) -> String {
    let pct = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{:.1}", 100.0 * x));
    let spct = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{:+.1}", 100.0 * x));
    let mut s = format!(
        "{:<22} {:<22} {:<10} {:<9} {:<13} {:<7} {:>10} {:>9} {:>9}\n{:<22} {:<22} {:<10} {:<9} {:<13} {:<7} {:>10} {:>9} {:>9}\n",
        "model error", "controller's model", "env", "method", "friction", "online", "steady err", "est bias", "est rms",
        "", "", "", "", "", "bias", "%", "%", "steady %"
    );
    s.push_str(&format!("{}\n", "-".repeat(119)));
    for r in rows {
        s.push_str(&format!(
            "{:<22} {:<22} {:<10} {:<9} {:<13} {:<7} {:>10} {:>9} {:>9}\n",
            r.model_error,
            r.model,
            r.env.to_string(),
            r.method.to_string(),
            r.friction,
            r.online_bias,
            pct(r.steady_err_ratio),
            spct(r.est_bias_ratio),
            pct(r.est_rms_steady_ratio)
        ));
    }
    s.push_str(
        "model error: mass = every link mass and inertia in the controller's model scaled, friction = its\n\
         Coulomb friction scaled, payload = kg at the tool tip on the simulated arm, unknown to the controller.\n\
         identified (links): `softtouch identify` (base gravity parameters and friction) on the simulated arm,\n\
         starting from the erroneous model; identified (payload): `softtouch identify --mode payload` (the payload's\n\
         mass and centre of mass over the URDF's links). steady err: |mean(F) - Fref| over the last 1 s;\n\
         est bias: mean(estimate - F) over the last 1 s; est rms: over the last 2 s; all in % of |Fref|.\n\
         friction: --friction-comp (method: as the method sets it); online bias: --online-bias (method: as\n\
         the method sets it; on: learnt in free space during the approach, frozen at contact).\n",
    );
    s
}
