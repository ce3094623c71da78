//! `softtouch`: runs the paper's touch experiment on the simulated arm, writes MCAP logs
//! that open in Foxglove, draws the paper's figures and prints the touch benchmark.
//!
//! Exit codes: 0 success, 2 bad input or any failure (one line `error: ...` on stderr),
//! 130 interrupted by SIGINT (logs finished and complete).

mod grid;
mod heatmap;
mod identify;
mod log;
mod observers;
mod output;
mod plot;
mod progress;
mod ros2;
mod table;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use clap::{Args, Parser, Subcommand};
use softtouch_sim::identify::Identified;
use softtouch_sim::{
    ArmModel, EnvName, Method, Records, Scenario, ScenarioConfig, ScenarioResult, SimError,
};
use softtouch_viz::live;

use crate::log::{LogFormat, McapLog};
use crate::output::{check_distinct, check_output, check_png, commit_all, Pending};
use crate::progress::Progress;
use crate::table::Row;

/// A failure: one line for stderr, exit code 2.
#[derive(Debug)]
pub struct Failure(pub String);

impl From<SimError> for Failure {
    fn from(e: SimError) -> Self {
        Failure(e.to_string())
    }
}

impl From<softtouch_viz::Error> for Failure {
    fn from(e: softtouch_viz::Error) -> Self {
        use softtouch_viz::Error;
        match e {
            Error::BadSpeed(_) => Failure(format!("--speed: {e}")),
            Error::Serve(_) => Failure(format!("--live: {e}")),
            Error::Model(_) => Failure(e.to_string()),
        }
    }
}

static INTERRUPTED: AtomicBool = AtomicBool::new(false);

fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::Relaxed)
}

#[derive(Parser)]
#[command(
    name = "softtouch",
    version,
    about = "Sensorless touch and force control of a flexible-joint arm: run the paper's experiment, log it to MCAP, plot it",
    long_about = "Sensorless touch and force control of a flexible-joint industrial arm \
(Shimada, Ohishi et al., AMC 2010) on a simulated 3-DOF arm.\n\n\
Start with `softtouch demo`: it runs the paper's experiment on concrete, styrofoam and \
cardboard with the baseline (hybrid), the proposed method and the adaptive contact loop, writes an MCAP log per run \
(open it in Foxglove with crates/cli/foxglove/softtouch-layout.json), a PNG figure per \
surface, and prints the touch benchmark.\n\n\
Exit codes: 0 ok, 2 bad input or failure, 130 interrupted (logs are finished)."
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// The paper's experiment: 3 surfaces x {hybrid, proposed, adaptive}, logs, figures and the table.
    Demo(DemoArgs),
    /// One scenario: writes its MCAP log (and optionally its figure), prints its metrics.
    Run(RunArgs),
    /// The touch benchmark over environments x methods, or with --grid over surface
    /// stiffness x approach speed x method with pass/fail per goal criterion (table or JSON),
    /// or with --model-error the steady force error and estimate bias under a wrong model,
    /// before and after identification.
    BenchTouch(BenchArgs),
    /// Calibration: drives the simulated arm through an excitation trajectory in free space
    /// and identifies its gravity terms (or a payload) and friction from its motor currents
    /// and angles; writes the identified model file that --model loads.
    Identify(IdentifyArgs),
}

#[derive(Args)]
struct IdentifyArgs {
    /// The identified model file to write (TOML, docs/identification.md).
    #[arg(long, value_name = "FILE.toml")]
    out: PathBuf,
    /// What to identify: links (the base gravity parameters of the links with everything
    /// they carry, and friction) or payload (a payload's mass and centre of mass over the
    /// prior's links, and friction).
    #[arg(long, value_name = "MODE", default_value = "links")]
    mode: String,
    /// The prior's error and the arm's payload for the calibration: mass=F (the prior's
    /// link masses scaled), friction=F, payload=KG (on the simulated arm, unknown to the
    /// prior), comma separated.
    #[arg(long, value_name = "KEY=V,...")]
    model_error: Option<String>,
    /// Length of the excitation, s (default 60).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    duration: Option<f64>,
    /// Seed of the sensor noise (default 0).
    #[arg(long, value_name = "N")]
    seed: Option<u64>,
    /// Amplitude of each joint's excitation, rad, comma separated (default 0.5,0.6,0.8).
    #[arg(long, value_name = "A1,A2,A3", allow_hyphen_values = true)]
    amplitude: Option<String>,
    /// Centre of each joint's excitation, rad, comma separated (default 0,0,0).
    #[arg(long, value_name = "C1,C2,C3", allow_hyphen_values = true)]
    centre: Option<String>,
    #[command(flatten)]
    model: ModelArgs,
}

#[derive(Args, Clone)]
struct ModelArgs {
    /// Arm URDF to load instead of the bundled arm (needs --drive).
    #[arg(long, value_name = "FILE.urdf", requires = "drive")]
    urdf: Option<PathBuf>,
    /// Drive file (TOML) of the arm given with --urdf.
    #[arg(long, value_name = "FILE.toml", requires = "urdf")]
    drive: Option<PathBuf>,
}

impl ModelArgs {
    /// The input files given, with their options.
    fn inputs(&self) -> Vec<(&'static str, &Path)> {
        let mut v: Vec<(&'static str, &Path)> = Vec::new();
        if let Some(u) = &self.urdf {
            v.push(("--urdf", u));
        }
        if let Some(d) = &self.drive {
            v.push(("--drive", d));
        }
        v
    }

    fn load(&self) -> Result<ArmModel, Failure> {
        match (&self.urdf, &self.drive) {
            (Some(u), Some(d)) => Ok(ArmModel::load(u, d)?),
            _ => Ok(ArmModel::bundled()),
        }
    }
}

#[derive(Args)]
struct DemoArgs {
    /// Output directory for the logs (<env>_<method>.mcap) and figures (<env>.png).
    #[arg(long, value_name = "DIR", default_value = "out")]
    out: PathBuf,
    /// What the logs hold: json (Foxglove's JSON channels, every field of a period) or
    /// ros2 (a ROS 2 bag: JointState, WrenchStamped, mode; CDR).
    #[arg(long, value_enum, value_name = "FORMAT", default_value_t = LogFormat::Json)]
    log_format: LogFormat,
    #[command(flatten)]
    model: ModelArgs,
}

#[derive(Args)]
struct RunArgs {
    /// Environment: none, concrete, styrofoam, cardboard or custom (overrides the config).
    #[arg(long, value_name = "ENV")]
    env: Option<String>,
    /// Method: adaptive (the default), or the paper's position, hybrid, init, brake,
    /// proposed (overrides the config).
    #[arg(long, value_name = "METHOD")]
    method: Option<String>,
    /// Scenario file (TOML; every field optional, see --print-config).
    #[arg(long, value_name = "FILE.toml")]
    config: Option<PathBuf>,
    /// Simulated time, s (overrides the config; default 10).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    duration: Option<f64>,
    /// Seed of the sensor noise (overrides the config; default 0).
    #[arg(long, value_name = "N")]
    seed: Option<u64>,
    /// MCAP log to write (written as FILE.part, renamed when complete).
    #[arg(
        long,
        value_name = "FILE.mcap",
        required_unless_present = "print_config"
    )]
    out: Option<PathBuf>,
    /// What the log holds: json (Foxglove's JSON channels, every field of a period) or
    /// ros2 (a ROS 2 bag: JointState, WrenchStamped, mode; CDR).
    #[arg(long, value_enum, value_name = "FORMAT", default_value_t = LogFormat::Json)]
    log_format: LogFormat,
    /// Also draw the run's figure (PNG).
    #[arg(long, value_name = "FILE.png")]
    plot: Option<PathBuf>,
    /// Print the full resolved configuration as TOML and exit without running.
    #[arg(long)]
    print_config: bool,
    /// The controller's model of the arm from an identified model file (`softtouch
    /// identify`) instead of the URDF.
    #[arg(long = "model", value_name = "FILE.toml")]
    controller_model: Option<PathBuf>,
    /// Errors in the controller's model (overrides the config's model_error): mass=F,
    /// friction=F, payload=KG (on the simulated arm), comma separated.
    #[arg(long, value_name = "KEY=V,...")]
    model_error: Option<String>,
    /// Also serve the run live on a Foxglove WebSocket server at ADDR (default
    /// 127.0.0.1:8765, loopback), the log's topics paced to wall-clock time.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = live::DEFAULT_ADDR)]
    live: Option<String>,
    /// With --live: simulated seconds per wall-clock second (1: real time).
    #[arg(long, value_name = "X", default_value_t = 1.0, requires = "live")]
    speed: f64,
    #[command(flatten)]
    model: ModelArgs,
}

#[derive(Args)]
struct BenchArgs {
    /// Environments, comma separated (not with --grid).
    #[arg(
        long,
        value_name = "ENV,...",
        default_value = "concrete,styrofoam,cardboard",
        conflicts_with = "grid"
    )]
    envs: String,
    /// Methods, comma separated (default: all).
    #[arg(long, value_name = "METHOD,...")]
    methods: Option<String>,
    /// Simulated time per run, s (default 10).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    duration: Option<f64>,
    /// Print a JSON array instead of the table.
    #[arg(long)]
    json: bool,
    /// The grid benchmark: surface stiffness x approach speed x method, judged against the
    /// goal criteria (settle <= 0.5 s, no separation after the switch, peak <= 1.10
    /// max(|Fref|, floor), steady error <= 1 %).
    #[arg(long)]
    grid: bool,
    /// Joint-space surface stiffnesses at the touching joint for --grid, N·m/rad.
    #[arg(
        long,
        value_name = "K,...",
        default_value = grid::DEFAULT_STIFFNESS,
        allow_hyphen_values = true,
        requires = "grid"
    )]
    stiffness: String,
    /// Approach speeds (magnitudes) for --grid, rad/s.
    #[arg(
        long,
        value_name = "V,...",
        default_value = grid::DEFAULT_SPEEDS,
        allow_hyphen_values = true,
        requires = "grid"
    )]
    speeds: String,
    /// Also draw the grid's heatmaps (PNG; with --grid).
    #[arg(long, value_name = "FILE.png", requires = "grid")]
    heatmap: Option<PathBuf>,
    /// Scenario file (TOML) every --grid cell starts from: its gains, thresholds, observer
    /// and sensors apply; the cell sets the surface, the speed, the method, the duration
    /// and the physics step.
    #[arg(long, value_name = "FILE.toml", requires = "grid")]
    config: Option<PathBuf>,
    /// The two external-torque estimators side by side (eq. 5 and the generalized-momentum
    /// observer): estimate accuracy, lag at the impact, noise (default method: proposed).
    #[arg(long, conflicts_with = "grid")]
    observers: bool,
    /// Momentum-observer gains K_O to compare with --observers, rad/s.
    #[arg(
        long,
        value_name = "K,...",
        default_value = "70",
        requires = "observers"
    )]
    momentum_bandwidth: String,
    /// Friction compensations to compare with --observers or --model-error: method (as
    /// the method sets it), plain, filtered, reference, band, filtered_band
    /// (docs/observers.md).
    #[arg(long, value_name = "NAME,...", default_value = "method")]
    friction_comp: String,
    /// The online bias of the estimate to compare with --model-error: method (as the
    /// method sets it), off, on (docs/observers.md).
    #[arg(long, value_name = "CHOICE,...", default_value = "method")]
    online_bias: String,
    /// The controller's model of the arm from an identified model file (`softtouch
    /// identify`) instead of the URDF.
    #[arg(
        long = "model",
        value_name = "FILE.toml",
        conflicts_with = "model_error"
    )]
    controller_model: Option<PathBuf>,
    /// The model-error section: one case per occurrence (mass=F: every link mass and
    /// inertia in the controller's model scaled; friction=F: its Coulomb friction scaled;
    /// payload=KG: an unknown payload at the tool on the simulated arm; comma separated to
    /// combine). Prints the steady force error and the estimate bias with the nominal
    /// model, with each error, and after identification (default method: proposed).
    #[arg(long, value_name = "KEY=V,...", conflicts_with = "grid")]
    model_error: Vec<String>,
    #[command(flatten)]
    model: ModelArgs,
}

/// The reason of a value error, under the option's name.
fn flag_error(flag: &str, e: SimError) -> Failure {
    match e {
        SimError::BadValue { reason, .. } => Failure(format!("{flag}: {reason}")),
        other => Failure(other.to_string()),
    }
}

fn parse_env(flag: &str, s: &str) -> Result<EnvName, Failure> {
    s.trim().parse().map_err(|e| flag_error(flag, e))
}

fn parse_method(flag: &str, s: &str) -> Result<Method, Failure> {
    s.trim().parse().map_err(|e| flag_error(flag, e))
}

/// Reads a scenario TOML file, naming the file (and the line) in errors.
fn load_config(path: &Path) -> Result<ScenarioConfig, Failure> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Failure(format!("cannot read {}: {e}", path.display())))?;
    match ScenarioConfig::from_toml_str(&text, &path.display().to_string()) {
        Ok(c) => Ok(c),
        Err(SimError::BadValue { field, reason, .. }) => {
            Err(Failure(format!("{}: {field}: {reason}", path.display())))
        }
        Err(e) => Err(e.into()),
    }
}

/// At most this many records of a run are kept for its figure (every k-th): a figure is
/// about 720 pixels wide per run, and memory must not grow with the run's length.
const PLOT_SAMPLES: usize = 10_000;

/// What one run gave: the result (its `records` only the figure's samples, or none), the
/// log (complete, not yet renamed) with its message count, and the steps done.
struct RunOut {
    result: ScenarioResult,
    log: Option<(Pending, u64)>,
    steps: usize,
}

/// What a run does besides simulating; the default is nothing: the nominal controller
/// model, no log, no figure, no live view.
#[derive(Default)]
struct RunOptions<'a> {
    /// The identified model the controller uses instead of the nominal one (`--model`).
    identified: Option<&'a Identified>,
    /// Stream every record into an MCAP log at this path, in this format.
    log: Option<(&'a Path, LogFormat)>,
    /// Keep up to [`PLOT_SAMPLES`] records for a figure.
    for_plot: bool,
    /// Publish every record on this live view.
    live: Option<&'a mut live::Live>,
}

/// Runs `cfg` on `model` with `opts`, counting its steps on `progress`. A log is streamed
/// (memory does not grow with the run's length: [`Records::Stream`]). Stops early on
/// SIGINT (the log then ends there, complete); `None` if SIGINT came before the run
/// started (no log is written).
fn run_scenario(
    model: &ArmModel,
    cfg: &ScenarioConfig,
    progress: &Progress,
    opts: RunOptions<'_>,
) -> Result<Option<RunOut>, Failure> {
    let RunOptions {
        identified,
        log: log_path,
        for_plot,
        mut live,
    } = opts;
    if interrupted() {
        return Ok(None);
    }
    let mut sc = Scenario::with_controller_model(model, cfg, Records::Stream, identified)?;
    let touch = softtouch_sim::environment::PAPER_JOINT;
    let mut log = match log_path {
        Some((p, format)) => Some(McapLog::create(p, model, cfg, touch, format)?),
        None => None,
    };
    let stride = sc.len().div_ceil(PLOT_SAMPLES).max(1);
    let mut kept = Vec::new();
    let mut pending = 0u64;
    let mut stopped = false;
    loop {
        if interrupted() {
            stopped = true;
            break;
        }
        let k = sc.done();
        let Some(rec) = sc.step() else { break };
        if let Some(l) = log.as_mut() {
            l.write(rec)?;
        }
        if let Some(l) = live.as_mut() {
            l.publish(rec)?;
        }
        if for_plot && (k + 1) % stride == 0 {
            kept.push(*rec);
        }
        pending += 1;
        if pending == 200 {
            progress.inc(pending);
            pending = 0;
        }
    }
    progress.inc(pending);
    let steps = sc.done();
    let mut result = sc.finish();
    result.records = kept;
    let log = match log {
        Some(l) => {
            let n = l.messages();
            Some((l.finish(&result.metrics, steps, stopped)?, n))
        }
        None => None,
    };
    Ok(Some(RunOut { result, log, steps }))
}

/// Runs `jobs` on up to all cores, in order of the results.
fn parallel<T: Sync, R: Send>(
    jobs: &[T],
    f: impl Fn(&T) -> Result<R, Failure> + Sync,
) -> Result<Vec<R>, Failure> {
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(jobs.len())
        .max(1);
    let next = AtomicUsize::new(0);
    let out: Vec<Mutex<Option<Result<R, Failure>>>> =
        jobs.iter().map(|_| Mutex::new(None)).collect();
    let failed = AtomicBool::new(false);
    std::thread::scope(|s| {
        for _ in 0..workers {
            s.spawn(|| loop {
                // After SIGINT no job starts.
                if failed.load(Ordering::Relaxed) || interrupted() {
                    break;
                }
                let k = next.fetch_add(1, Ordering::Relaxed);
                if k >= jobs.len() {
                    break;
                }
                let r = f(&jobs[k]);
                if r.is_err() {
                    failed.store(true, Ordering::Relaxed);
                }
                *out[k].lock().unwrap_or_else(|p| p.into_inner()) = Some(r);
            });
        }
    });
    let mut results = Vec::with_capacity(jobs.len());
    for slot in out {
        match slot.into_inner().unwrap_or_else(|p| p.into_inner()) {
            Some(Ok(r)) => results.push(r),
            Some(Err(e)) => return Err(e),
            None => {}
        }
    }
    Ok(results)
}

/// Where the command ended: done or interrupted.
enum Done {
    Ok,
    Interrupted,
}

/// Prints `value` as pretty JSON on stdout.
fn print_json<T: serde::Serialize>(value: &T) -> Result<(), Failure> {
    let text = serde_json::to_string_pretty(value)
        .map_err(|e| Failure(format!("cannot encode JSON: {e}")))?;
    print(&format!("{text}\n"));
    Ok(())
}

fn print(text: &str) {
    let mut out = std::io::stdout().lock();
    let _ = out.write_all(text.as_bytes());
    let _ = out.flush();
}

fn metrics_text(r: &ScenarioResult) -> String {
    let m = &r.metrics;
    let f = |v: Option<f64>, unit: &str| v.map_or("-".to_string(), |x| format!("{x:.3}{unit}"));
    let fr = r.config.force_ref.abs();
    let nm = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{:.1} N·m", x * fr));
    let count = |v: Option<u32>| v.map_or("-".to_string(), |v| v.to_string());
    let mut s = String::new();
    let mut line = |k: &str, v: String| s.push_str(&format!("  {k:<24} {v}\n"));
    line("first contact", f(m.first_contact_s, " s"));
    line("switch", f(m.switch_s, " s"));
    line(
        "peak",
        format!("{} x|Fref| ({})", f(m.peak_ratio, ""), nm(m.peak_ratio)),
    );
    line(
        "impact floor",
        format!("{} x|Fref| ({})", f(m.floor_ratio, ""), nm(m.floor_ratio)),
    );
    line("separations", count(m.separations));
    line(
        "separations after switch",
        count(m.separations_after_switch),
    );
    line("time separated", f(m.separated_s, " s"));
    line("zero force", f(m.zero_force_s, " s"));
    line(
        "settle",
        match (m.settle_s, m.first_contact_s) {
            (Some(v), _) => format!("{v:.3} s"),
            (None, Some(_)) => "never (not within 5 % of Fref at the end)".to_string(),
            _ => "-".to_string(),
        },
    );
    let pct = |v: Option<f64>| f(v.map(|x| 100.0 * x), " % of |Fref|");
    line("steady error", pct(m.steady_err_ratio));
    line("ripple rms", pct(m.ripple_ratio));
    line("estimate rms (contact)", pct(m.est_rms_contact_ratio));
    line("estimate rms (steady)", pct(m.est_rms_steady_ratio));
    s
}

fn cmd_run(a: RunArgs) -> Result<Done, Failure> {
    let mut cfg = match &a.config {
        Some(p) => load_config(p)?,
        None => ScenarioConfig::default(),
    };
    if let Some(e) = &a.env {
        cfg.env = parse_env("--env", e)?;
    }
    if let Some(m) = &a.method {
        cfg.method = parse_method("--method", m)?;
    }
    if let Some(d) = a.duration {
        cfg.duration = d;
    }
    if let Some(s) = a.seed {
        cfg.seed = s;
    }
    if let Some(spec) = &a.model_error {
        cfg.model_error = identify::parse_model_error("--model-error", spec)?;
    }
    if let Err(e) = cfg.validate() {
        return Err(match e {
            SimError::BadValue { field, reason, .. }
                if field == "duration" && a.duration.is_some() =>
            {
                Failure(format!("--duration: {reason}"))
            }
            SimError::BadValue { field, reason, .. } => Failure(format!(
                "{}: {field}: {reason}",
                a.config
                    .as_ref()
                    .map_or("scenario".to_string(), |p| p.display().to_string())
            )),
            e => e.into(),
        });
    }
    if a.print_config {
        // With the complete [controller] table of the arm's configuration.
        print(&cfg.with_full_controller(&a.model.load()?)?.to_toml());
        return Ok(Done::Ok);
    }
    let out = a
        .out
        .as_deref()
        .ok_or_else(|| Failure("--out is required".into()))?;
    let mut outputs: Vec<(&str, &Path)> = vec![("--out", out)];
    if let Some(p) = &a.plot {
        outputs.push(("--plot", p));
    }
    let mut inputs = a.model.inputs();
    if let Some(c) = &a.config {
        inputs.push(("--config", c));
    }
    if let Some(m) = &a.controller_model {
        inputs.push(("--model", m));
    }
    check_distinct(&outputs, &inputs)?;
    check_output(out)?;
    if let Some(p) = &a.plot {
        check_png("--plot", p)?;
        check_output(p)?;
    }
    let model = a.model.load()?;
    let identified = match &a.controller_model {
        Some(p) => Some(identify::load_model(p, &model)?),
        None => None,
    };
    let mut live = match &a.live {
        Some(addr) => {
            let addr: std::net::SocketAddr = addr
                .parse()
                .map_err(|e| Failure(format!("--live: {addr}: {e} (expected HOST:PORT)")))?;
            let touch = softtouch_sim::environment::PAPER_JOINT;
            let l = live::Live::start(addr, a.speed, &model, &cfg, touch)?;
            eprintln!("live view on ws://{addr} (Foxglove: open connection, Foxglove WebSocket)");
            Some(l)
        }
        None => None,
    };
    let start = Instant::now();
    let progress = Progress::new(cfg.steps() as u64, &format!("{} {}", cfg.env, cfg.method));
    let run = run_scenario(
        &model,
        &cfg,
        &progress,
        RunOptions {
            identified: identified.as_ref(),
            log: Some((out, a.log_format)),
            for_plot: a.plot.is_some(),
            live: live.as_mut(),
        },
    );
    if let Some(l) = live {
        l.stop();
    }
    let run = run?;
    progress.finish();
    let Some(RunOut { result, log, steps }) = run else {
        eprintln!("interrupted before the run started: nothing written");
        return Ok(Done::Interrupted);
    };
    let elapsed = start.elapsed().as_secs_f64();
    // All or nothing: the log and its figure are renamed only once both are complete.
    let mut files = Vec::new();
    let mut messages = 0;
    if let Some((l, n)) = log {
        files.push(l);
        messages = n;
    }
    if let Some(p) = &a.plot {
        files.push(plot::figure(
            p,
            &format!("softtouch: {} on {}", cfg.method, cfg.env),
            &[(format!("{} ({} s)", cfg.method, cfg.duration), &result)],
        )?);
    }
    let written = commit_files(files)?;
    let mut s = format!(
        "{} on {}: {:.2} s simulated in {:.2} s\n",
        cfg.method,
        cfg.env,
        steps as f64 * cfg.control_dt,
        elapsed
    );
    s.push_str(&metrics_text(&result));
    for (k, path) in written.iter().enumerate() {
        if k == 0 {
            s.push_str(&format!("wrote {} ({messages} messages)\n", path.display()));
        } else {
            s.push_str(&format!("wrote {}\n", path.display()));
        }
    }
    print(&s);
    if interrupted() {
        eprintln!(
            "interrupted at t = {:.3} s: the log is complete up to there",
            steps as f64 * cfg.control_dt
        );
        return Ok(Done::Interrupted);
    }
    Ok(Done::Ok)
}

/// Renames every file onto its name; if one fails, removes the ones already renamed (they
/// were this command's new outputs) and the rest.
fn commit_files(files: Vec<Pending>) -> Result<Vec<PathBuf>, Failure> {
    let dests: Vec<PathBuf> = files.iter().map(|f| f.dest().to_path_buf()).collect();
    commit_all(files).inspect_err(|_| {
        for d in &dests {
            let _ = std::fs::remove_file(d);
        }
    })
}

fn cmd_demo(a: DemoArgs) -> Result<Done, Failure> {
    let model = a.model.load()?;
    if a.out.exists() && !a.out.is_dir() {
        return Err(Failure(format!(
            "cannot use {} as the output directory: not a directory",
            a.out.display()
        )));
    }
    let methods = [Method::Hybrid, Method::Proposed, Method::Adaptive];
    let jobs: Vec<ScenarioConfig> = EnvName::PAPER
        .iter()
        .flat_map(|&e| methods.iter().map(move |&m| ScenarioConfig::paper(e, m)))
        .collect();
    let log_path = |cfg: &ScenarioConfig| a.out.join(format!("{}_{}.mcap", cfg.env, cfg.method));
    let fig_path = |env: &EnvName| a.out.join(format!("{env}.png"));
    let outputs: Vec<PathBuf> = jobs
        .iter()
        .map(log_path)
        .chain(EnvName::PAPER.iter().map(fig_path))
        .collect();
    std::fs::create_dir_all(&a.out).map_err(|e| {
        Failure(format!(
            "cannot create {}: {}",
            a.out.display(),
            output::io_reason(&e)
        ))
    })?;
    for p in &outputs {
        check_output(p)?;
        check_distinct(&[("demo output", p.as_path())], &a.model.inputs())?;
    }
    let total: u64 = jobs.iter().map(|c| c.steps() as u64).sum();
    let progress = Progress::new(total, "demo");
    let start = Instant::now();
    // Every log stays under its temporary name until all runs and figures are complete:
    // a failure anywhere leaves none of them. After SIGINT, no run starts; the runs that
    // had started end there with complete logs, which are kept; no figure is drawn.
    let results = parallel(&jobs, |cfg| {
        let log = log_path(cfg);
        run_scenario(
            &model,
            cfg,
            &progress,
            RunOptions {
                log: Some((&log, a.log_format)),
                for_plot: true,
                ..RunOptions::default()
            },
        )
    })?;
    progress.finish();
    let t_runs = start.elapsed().as_secs_f64();
    let mut s = format!(
        "softtouch demo: the paper's touch experiment (Fref = {} N·m, approach {} rad/s) on {}\n\n",
        jobs[0].force_ref, jobs[0].approach_speed, model.name
    );
    let mut runs: Vec<ScenarioResult> = Vec::with_capacity(results.len());
    let mut files = Vec::new();
    for r in results.into_iter().flatten() {
        if let Some((p, _)) = r.log {
            files.push(p);
        }
        runs.push(r.result);
    }
    if !interrupted() && runs.len() == jobs.len() {
        for (k, env) in EnvName::PAPER.iter().enumerate() {
            let n = methods.len();
            let pair: Vec<(String, &ScenarioResult)> = runs[n * k..n * k + n]
                .iter()
                .map(|r| {
                    let label = match r.config.method {
                        Method::Hybrid => "baseline: hybrid (integrator at zero)".to_string(),
                        Method::Proposed => "proposed: integrator init + brake input".to_string(),
                        Method::Adaptive => {
                            "adaptive: contact loop on the estimated stiffness".to_string()
                        }
                        m => m.to_string(),
                    };
                    (label, r)
                })
                .collect();
            files.push(plot::figure(
                &fig_path(env),
                &format!("Touch on {env}"),
                &pair,
            )?);
        }
    }
    let written = commit_files(files)?;
    let rows: Vec<Row> = runs
        .iter()
        .map(|r| Row::new(r.config.env, r.config.method, &r.metrics))
        .collect();
    s.push_str(&table::render(&rows));
    s.push_str(&format!(
        "\n{} runs of {} s simulated in {:.2} s ({:.2} s with the figures)\nwrote:\n",
        runs.len(),
        jobs[0].duration,
        t_runs,
        start.elapsed().as_secs_f64()
    ));
    for w in written {
        s.push_str(&format!("  {}\n", w.display()));
    }
    s.push_str(match a.log_format {
        LogFormat::Json => {
            "open a log in Foxglove with the layout crates/cli/foxglove/softtouch-layout.json\n"
        }
        LogFormat::Ros2 => {
            "the logs are ROS 2 bags: replay one with `ros2 bag play` (crates/cli/README.md)\n"
        }
    });
    print(&s);
    if interrupted() {
        eprintln!(
            "interrupted: {} of {} runs had started; their logs are complete up to the interruption, the others were not written",
            runs.len(),
            jobs.len()
        );
        return Ok(Done::Interrupted);
    }
    Ok(Done::Ok)
}

/// `--duration` checked as the scenario checks it.
fn bench_duration(d: Option<f64>) -> Result<f64, Failure> {
    let Some(d) = d else {
        return Ok(ScenarioConfig::default().duration);
    };
    let cfg = ScenarioConfig {
        duration: d,
        ..Default::default()
    };
    match cfg.validate() {
        Err(SimError::BadValue { reason, .. }) => Err(Failure(format!("--duration: {reason}"))),
        Err(e) => Err(e.into()),
        Ok(()) => Ok(d),
    }
}

fn bench_methods(a: &BenchArgs) -> Result<Vec<Method>, Failure> {
    let Some(list) = &a.methods else {
        return Ok(Method::ALL.to_vec());
    };
    let methods = list
        .split(',')
        .filter(|s| !s.trim().is_empty())
        .map(|s| parse_method("--methods", s))
        .collect::<Result<Vec<_>, _>>()?;
    if methods.is_empty() {
        return Err(Failure("--methods needs at least one name".into()));
    }
    Ok(methods)
}

fn cmd_grid(a: BenchArgs) -> Result<Done, Failure> {
    let stiffness = grid::parse_list("--stiffness", &a.stiffness, "N·m/rad", 1e9)?;
    let speeds = grid::parse_list("--speeds", &a.speeds, "rad/s", 5.0)?;
    let methods = bench_methods(&a)?;
    let duration = bench_duration(a.duration)?;
    if let Some(p) = &a.heatmap {
        check_png("--heatmap", p)?;
        check_output(p)?;
        check_distinct(&[("--heatmap", p)], &a.model.inputs())?;
    }
    let model = a.model.load()?;
    let identified = match &a.controller_model {
        Some(p) => Some(identify::load_model(p, &model)?),
        None => None,
    };
    let base = match &a.config {
        Some(p) => load_config(p)?,
        None => ScenarioConfig::default(),
    };
    let mut jobs = Vec::new();
    for &k in &stiffness {
        for &v in &speeds {
            for &m in &methods {
                jobs.push((k, grid::cell_config(&model, &base, k, v, m, duration)?));
            }
        }
    }
    let total: u64 = jobs.iter().map(|(_, c)| c.steps() as u64).sum();
    let progress = Progress::new(total, "bench-touch --grid");
    let start = Instant::now();
    let results = parallel(&jobs, |(k, cfg)| {
        Ok(run_scenario(
            &model,
            cfg,
            &progress,
            RunOptions {
                identified: identified.as_ref(),
                ..RunOptions::default()
            },
        )?
        .map(|r| grid::Cell::new(*k, cfg, &r.result.metrics)))
    })?;
    progress.finish();
    if interrupted() {
        eprintln!("interrupted: no benchmark printed");
        return Ok(Done::Interrupted);
    }
    let results: Vec<grid::Cell> = results.into_iter().flatten().collect();
    if let Some(p) = &a.heatmap {
        heatmap::heatmap(p, &results, &methods, &stiffness, &speeds)?.commit()?;
    }
    if a.json {
        print_json(&results)?;
    } else {
        let mut s = grid::render(&results, &methods);
        s.push_str(&format!(
            "\n{} runs of {duration} s in {:.2} s\n",
            jobs.len(),
            start.elapsed().as_secs_f64()
        ));
        if let Some(p) = &a.heatmap {
            s.push_str(&format!("wrote {}\n", p.display()));
        }
        print(&s);
    }
    Ok(Done::Ok)
}

/// `bench-touch --observers` (`observers.rs`).
fn cmd_observers(a: BenchArgs, envs: &[EnvName]) -> Result<Done, Failure> {
    let methods = match &a.methods {
        Some(_) => bench_methods(&a)?,
        None => vec![Method::Proposed],
    };
    let estimators = observers::estimators(&a.momentum_bandwidth)?;
    let frictions = observers::friction_comps(&a.friction_comp)?;
    let duration = bench_duration(a.duration)?;
    let model = a.model.load()?;
    let start = Instant::now();
    let Some(rows) = observers::run(&model, envs, &methods, &estimators, &frictions, duration)?
    else {
        eprintln!("interrupted: no benchmark printed");
        return Ok(Done::Interrupted);
    };
    if a.json {
        print_json(&rows)?;
    } else {
        let mut s = observers::render(&rows);
        s.push_str(&format!(
            "\n{} runs of {duration} s in {:.2} s\n",
            rows.len(),
            start.elapsed().as_secs_f64()
        ));
        print(&s);
    }
    Ok(Done::Ok)
}

fn cmd_bench(a: BenchArgs) -> Result<Done, Failure> {
    if a.grid {
        return cmd_grid(a);
    }
    let envs = a
        .envs
        .split(',')
        .filter(|s| !s.trim().is_empty())
        .map(|s| parse_env("--envs", s))
        .collect::<Result<Vec<_>, _>>()?;
    let methods = bench_methods(&a)?;
    if envs.is_empty() {
        return Err(Failure("--envs needs at least one name".into()));
    }
    if a.online_bias != "method" && a.model_error.is_empty() {
        return Err(Failure("--online-bias is for --model-error".into()));
    }
    if a.friction_comp != "method" && !a.observers && a.model_error.is_empty() {
        return Err(Failure(
            "--friction-comp is for --observers or --model-error".into(),
        ));
    }
    if a.observers {
        return cmd_observers(a, &envs);
    }
    let duration = bench_duration(a.duration)?;
    let model = a.model.load()?;
    if !a.model_error.is_empty() {
        return cmd_model_error(&a, &model, &envs, duration);
    }
    let identified = match &a.controller_model {
        Some(p) => Some(identify::load_model(p, &model)?),
        None => None,
    };
    let jobs: Vec<ScenarioConfig> = envs
        .iter()
        .flat_map(|&e| {
            methods.iter().map(move |&m| ScenarioConfig {
                duration,
                ..ScenarioConfig::paper(e, m)
            })
        })
        .collect();
    let total: u64 = jobs.iter().map(|c| c.steps() as u64).sum();
    let progress = Progress::new(total, "bench-touch");
    let start = Instant::now();
    let results = parallel(&jobs, |cfg| {
        run_scenario(
            &model,
            cfg,
            &progress,
            RunOptions {
                identified: identified.as_ref(),
                ..RunOptions::default()
            },
        )
    })?;
    progress.finish();
    if interrupted() {
        eprintln!("interrupted: no benchmark printed");
        return Ok(Done::Interrupted);
    }
    let rows: Vec<Row> = results
        .iter()
        .flatten()
        .map(|r| {
            Row::new(
                r.result.config.env,
                r.result.config.method,
                &r.result.metrics,
            )
        })
        .collect();
    if a.json {
        print_json(&rows)?;
    } else {
        let mut s = table::render(&rows);
        s.push_str(&format!(
            "\n{} runs in {:.2} s\n",
            jobs.len(),
            start.elapsed().as_secs_f64()
        ));
        print(&s);
    }
    Ok(Done::Ok)
}

/// The model-error section of `bench-touch` (`--model-error`).
fn cmd_model_error(
    a: &BenchArgs,
    model: &ArmModel,
    envs: &[EnvName],
    duration: f64,
) -> Result<Done, Failure> {
    use softtouch_sim::identify::IdentifyMode;
    let methods = match &a.methods {
        Some(_) => bench_methods(a)?,
        None => vec![Method::Proposed],
    };
    let mut cases = vec![softtouch_sim::controller::ModelError::default()];
    for spec in &a.model_error {
        let e = identify::parse_model_error("--model-error", spec)?;
        if !cases.contains(&e) {
            cases.push(e);
        }
    }
    // Identifications: `links` for every case; `payload` where the links' prior is right.
    let mut idents: Vec<(usize, IdentifyMode)> = Vec::new();
    for (c, e) in cases.iter().enumerate() {
        idents.push((c, IdentifyMode::Links));
        if e.payload_mass > 0.0 && e.mass_scale == 1.0 && e.friction_scale == 1.0 {
            idents.push((c, IdentifyMode::Payload));
        }
    }
    let start = Instant::now();
    let identified = parallel(&idents, |(c, mode)| {
        identify::identify_case(model, &cases[*c], *mode)
    })?;
    if interrupted() {
        eprintln!("interrupted: no benchmark printed");
        return Ok(Done::Interrupted);
    }
    let frictions = observers::friction_comps(&a.friction_comp)?;
    let biases = identify::online_biases(&a.online_bias)?;
    let mut jobs = Vec::new();
    for job in identify::error_jobs(&cases, &idents, envs, &methods, duration) {
        for &f in &frictions {
            for &b in &biases {
                let mut j = job.clone();
                f.apply(&mut j.cfg.controller);
                j.friction = f.label();
                b.apply(&mut j.cfg.controller);
                j.online_bias = b.label();
                jobs.push(j);
            }
        }
    }
    let total: u64 = jobs.iter().map(|j| j.cfg.steps() as u64).sum();
    let progress = Progress::new(total, "bench-touch --model-error");
    let rows = parallel(&jobs, |job| {
        let r = identify::run_error_job(model, &cases, &identified, job);
        progress.inc(job.cfg.steps() as u64);
        r
    })?;
    progress.finish();
    if interrupted() {
        eprintln!("interrupted: no benchmark printed");
        return Ok(Done::Interrupted);
    }
    if a.json {
        print_json(&rows)?;
    } else {
        let mut s = identify::render(&rows);
        s.push_str(&format!(
            "\n{} identifications and {} runs of {duration} s in {:.2} s\n",
            idents.len(),
            jobs.len(),
            start.elapsed().as_secs_f64()
        ));
        print(&s);
    }
    Ok(Done::Ok)
}

/// Parses a list of exactly `NJ` finite numbers for `flag`.
fn parse_joints(flag: &str, s: &str) -> Result<[f64; softtouch_sim::NJ], Failure> {
    let v = s
        .split(',')
        .map(|x| {
            x.trim()
                .parse::<f64>()
                .map_err(|_| Failure(format!("{flag}: {:?} is not a number", x.trim())))
        })
        .collect::<Result<Vec<_>, _>>()?;
    <[f64; softtouch_sim::NJ]>::try_from(v.as_slice()).map_err(|_| {
        Failure(format!(
            "{flag}: expected {} values, one per joint (got {})",
            softtouch_sim::NJ,
            v.len()
        ))
    })
}

fn cmd_identify(a: IdentifyArgs) -> Result<Done, Failure> {
    use softtouch_sim::identify::IdentifyConfig;
    let mut cfg = IdentifyConfig {
        mode: a.mode.trim().parse().map_err(|e| flag_error("--mode", e))?,
        ..Default::default()
    };
    if let Some(spec) = &a.model_error {
        cfg.model_error = identify::parse_model_error("--model-error", spec)?;
    }
    if let Some(d) = a.duration {
        cfg.excitation.duration = d;
    }
    if let Some(s) = a.seed {
        cfg.seed = s;
    }
    if let Some(s) = &a.amplitude {
        cfg.excitation.amplitude = parse_joints("--amplitude", s)?;
    }
    if let Some(s) = &a.centre {
        cfg.excitation.centre = parse_joints("--centre", s)?;
    }
    check_output(&a.out)?;
    check_distinct(&[("--out", &a.out)], &a.model.inputs())?;
    let model = a.model.load()?;
    let start = Instant::now();
    let id = softtouch_sim::identify::identify(&model, &cfg)?;
    let mut s = identify::summary(&id);
    let written = identify::write_model(&id, &a.out)?;
    s.push_str(&format!(
        "\n{:.2} s; wrote {}\n",
        start.elapsed().as_secs_f64(),
        written.display()
    ));
    print(&s);
    Ok(Done::Ok)
}

/// Collapses a message onto one line.
fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// One line from a clap usage error (without the usage and the tips).
fn clap_line(e: &clap::Error) -> String {
    let text = e.render().to_string();
    let mut parts = Vec::new();
    for l in text.lines() {
        let t = l.trim();
        if t.starts_with("Usage:") || t.starts_with("For more information") || t.starts_with("tip:")
        {
            break;
        }
        if !t.is_empty() {
            parts.push(t.to_string());
        }
    }
    let s = one_line(&parts.join(" "));
    if s.starts_with("error:") {
        s
    } else {
        format!("error: {s}")
    }
}

fn main() -> ExitCode {
    static PANICKED: AtomicBool = AtomicBool::new(false);
    std::panic::set_hook(Box::new(|info| {
        if !PANICKED.swap(true, Ordering::SeqCst) {
            let msg = info
                .payload()
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| info.payload().downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown".to_string());
            eprintln!("error: internal error: {}", one_line(&msg));
        }
    }));
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            use clap::error::ErrorKind;
            return match e.kind() {
                ErrorKind::DisplayHelp | ErrorKind::DisplayVersion => {
                    let _ = e.print();
                    ExitCode::SUCCESS
                }
                ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
                    let _ = e.print();
                    ExitCode::from(2)
                }
                _ => {
                    eprintln!("{}", clap_line(&e));
                    ExitCode::from(2)
                }
            };
        }
    };
    if let Err(e) = ctrlc::set_handler(|| INTERRUPTED.store(true, Ordering::SeqCst)) {
        eprintln!(
            "error: cannot install the SIGINT handler: {}",
            one_line(&e.to_string())
        );
        return ExitCode::from(2);
    }
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| match cli.cmd {
        Cmd::Demo(a) => cmd_demo(a),
        Cmd::Run(a) => cmd_run(a),
        Cmd::BenchTouch(a) => cmd_bench(a),
        Cmd::Identify(a) => cmd_identify(a),
    }));
    match r {
        Ok(Ok(Done::Ok)) => ExitCode::SUCCESS,
        Ok(Ok(Done::Interrupted)) => ExitCode::from(130),
        Ok(Err(Failure(msg))) => {
            eprintln!("error: {}", one_line(&msg));
            ExitCode::from(2)
        }
        Err(_) => ExitCode::from(2),
    }
}
