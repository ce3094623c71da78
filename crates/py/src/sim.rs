//! Scenarios: configs in and out, one run, and a sweep on Rust threads.

use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{mpsc, Arc, OnceLock};
use std::time::Duration;

use numpy::ndarray::{Array1, Array2};
use numpy::IntoPyArray;
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyTypeError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use softtouch_sim::identify::{
    identify as identify_model, Identified, IdentifyConfig, IdentifyMode,
};
use softtouch_sim::schema::{self, ColumnData, Shape};
use softtouch_sim::{ArmModel, Records, Scenario, ScenarioConfig, ScenarioResult, SimError, NJ};
use softtouch_viz::live::Live;

use crate::convert::{dict_to_toml, table_to_py, value_error};

/// A sim error as the matching Python exception (I/O → `OSError`, else `ValueError`).
pub fn sim_err(e: SimError) -> PyErr {
    match e {
        SimError::Io { .. } => PyOSError::new_err(e.to_string()),
        _ => value_error(e.to_string()),
    }
}

/// The bundled arm, parsed once.
pub fn bundled() -> &'static ArmModel {
    static ARM: OnceLock<ArmModel> = OnceLock::new();
    ARM.get_or_init(ArmModel::bundled)
}

fn parse(text: &str, name: &str) -> PyResult<ScenarioConfig> {
    ScenarioConfig::from_toml_str(text, name).map_err(sim_err)
}

/// The config as complete TOML, with the bundled arm's whole `[controller]` table.
fn complete(cfg: &ScenarioConfig) -> PyResult<String> {
    Ok(cfg
        .with_full_controller(bundled())
        .map_err(sim_err)?
        .to_toml())
}

/// Validates a config given as a dict of `ScenarioConfig` fields (nested tables as
/// dicts) and returns it as complete TOML.
#[pyfunction]
pub fn config_from_dict(d: &Bound<'_, PyAny>) -> PyResult<String> {
    let d = d.cast::<PyDict>().map_err(|_| {
        PyTypeError::new_err(format!(
            "config must be a dict, a TOML string or a path (got {})",
            d.get_type()
                .name()
                .map(|n| n.to_string())
                .unwrap_or_default()
        ))
    })?;
    let table = dict_to_toml(d, "")?;
    let text = toml::to_string(&table).map_err(|e| value_error(format!("config: {e}")))?;
    complete(&parse(&text, "config")?)
}

/// Validates a TOML config (`name` appears in errors) and returns it as complete TOML.
#[pyfunction]
#[pyo3(signature = (text, name = "config"))]
pub fn config_from_toml(text: &str, name: &str) -> PyResult<String> {
    complete(&parse(text, name)?)
}

/// A (complete, validated) TOML config as a dict.
#[pyfunction]
pub fn config_to_dict<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyDict>> {
    let table: toml::Table =
        toml::from_str(text).map_err(|e| value_error(format!("config: {e}")))?;
    table_to_py(py, &table)
}

/// The paper's experiment for `env` and `method` as complete TOML (names checked).
#[pyfunction]
#[pyo3(signature = (env = "concrete", method = "adaptive"))]
pub fn paper_config(env: &str, method: &str) -> PyResult<String> {
    let env = env.parse().map_err(sim_err)?;
    let method = method.parse().map_err(sim_err)?;
    complete(&ScenarioConfig::paper(env, method))
}

/// Largest result `simulate`/`sweep` return for one run, bytes (the numpy arrays).
pub const MAX_RESULT_BYTES: u64 = 2 << 30;

/// Refuses a config whose result would exceed [`MAX_RESULT_BYTES`], with the size.
fn check_size(cfg: &ScenarioConfig, name: &str) -> PyResult<()> {
    let steps = cfg.steps() as u64;
    let per_step = schema::bytes_per_record();
    let bytes = steps * per_step;
    if bytes > MAX_RESULT_BYTES {
        return Err(value_error(format!(
            "{name}: the result would take {:.1} GiB ({steps} control periods x {per_step} bytes), more than the {} GiB limit: shorten duration or raise control_dt",
            bytes as f64 / (1u64 << 30) as f64,
            MAX_RESULT_BYTES >> 30
        )));
    }
    Ok(())
}

/// Incremented by `cancel_running`: every run started before stops at its next period.
static CANCEL_EPOCH: AtomicU64 = AtomicU64::new(0);

/// Stops every simulation running in this process (from any thread) at its next control
/// period; each raises `ValueError("... cancelled")`. `sweep` calls it when Ctrl-C
/// interrupts an executor sweep, so in-process executors (threads) stop at once.
#[pyfunction]
pub fn cancel_running() {
    CANCEL_EPOCH.fetch_add(1, Ordering::SeqCst);
}

/// Where and how fast to serve a run live ([`softtouch_viz::live`]).
#[derive(Clone, Copy, Debug)]
struct LiveSpec {
    addr: SocketAddr,
    /// Simulated seconds per wall-clock second.
    speed: f64,
}

/// The live view's checked arguments: `addr` `HOST:PORT` (an IP address), `speed` > 0 and
/// finite; else `ValueError`.
fn live_spec(addr: &str, speed: f64) -> PyResult<LiveSpec> {
    let parsed: SocketAddr = addr
        .parse()
        .map_err(|e| value_error(format!("live: {addr}: {e} (expected HOST:PORT)")))?;
    if !(speed.is_finite() && speed > 0.0) {
        return Err(value_error(format!(
            "live_speed: {}",
            softtouch_viz::Error::BadSpeed(speed)
        )));
    }
    Ok(LiveSpec {
        addr: parsed,
        speed,
    })
}

/// Runs a scenario; checks `cancel` (and [`cancel_running`]) every control period (at
/// most 10,000 physics steps, about 50 ms). With `live`, serves it on a Foxglove WebSocket
/// server paced to wall-clock time; the server stops when the run ends or is cancelled.
fn run_one(
    model: &ArmModel,
    cfg: &ScenarioConfig,
    identified: Option<&Identified>,
    cancel: &AtomicBool,
    live: Option<LiveSpec>,
) -> Result<ScenarioResult, String> {
    let epoch = CANCEL_EPOCH.load(Ordering::SeqCst);
    let mut s = Scenario::with_controller_model(model, cfg, Records::Keep, identified)
        .map_err(|e| e.to_string())?;
    let touch = softtouch_sim::environment::PAPER_JOINT;
    let mut live = match live {
        Some(l) => {
            let v = Live::start(l.addr, l.speed, model, cfg, touch)
                .map_err(|e| format!("live: {e}"))?;
            eprintln!(
                "live view on ws://{} (Foxglove: open connection, Foxglove WebSocket)",
                l.addr
            );
            Some(v)
        }
        None => None,
    };
    loop {
        let Some(rec) = s.step() else {
            if let Some(l) = live.take() {
                l.stop();
            }
            return Ok(s.finish());
        };
        if let Some(l) = live.as_mut() {
            l.publish(rec).map_err(|e| format!("live: {e}"))?;
        }
        if cancel.load(Ordering::Relaxed) || CANCEL_EPOCH.load(Ordering::Relaxed) != epoch {
            return Err("cancelled".to_string());
        }
    }
}

/// `run_one` with panics turned into errors (none is expected; this is the last guard).
fn run_guarded(
    model: &ArmModel,
    cfg: &ScenarioConfig,
    identified: Option<&Identified>,
    cancel: &AtomicBool,
    live: Option<LiveSpec>,
) -> Result<ScenarioResult, String> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        run_one(model, cfg, identified, cancel, live)
    }))
    .unwrap_or_else(|p| {
        let msg = p
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_else(|| "unknown".to_string());
        Err(format!("internal error in the simulator: {msg}"))
    })
}

/// The one schema (`softtouch_sim::schema::fields`) as a list of dicts, in field order:
/// `name`, `per_joint` (bool), `dtype` ("float64" or "uint8"), `unit`, `description`, and
/// `codes` (code -> name, from the core's `as_str`; `None` for a field without codes).
pub fn record_fields(py: Python<'_>) -> PyResult<Bound<'_, PyList>> {
    let out = PyList::empty(py);
    for f in schema::fields() {
        let d = PyDict::new(py);
        d.set_item("name", f.name)?;
        d.set_item("per_joint", f.shape == Shape::PerJoint)?;
        d.set_item("dtype", f.dtype.numpy())?;
        d.set_item("unit", f.unit)?;
        d.set_item("description", f.description)?;
        match f.codes {
            Some(c) => {
                let t = PyDict::new(py);
                for (code, name) in c.table() {
                    t.set_item(code, name)?;
                }
                d.set_item("codes", t)?;
            }
            None => d.set_item("codes", py.None())?,
        }
        out.append(d)?;
    }
    Ok(out)
}

/// A finished run as a dict: `series` (schema field name -> numpy array: `(n, NJ)` per
/// joint, `(n,)` otherwise, dtype from the schema), `metrics`, `config` (TOML),
/// `joint_names`, `touch_joint`, and `impact` (the touching joint around first contact:
/// `first_contact_s`, `time` and `contact_torque` at every physics step, `control_time`
/// and `estimate` at the control rate, `physics_dt`, `lead_s`, `window_s`; see
/// `softtouch_sim::scenario::ImpactTrace`).
pub fn result_to_py<'py>(py: Python<'py>, r: &ScenarioResult) -> PyResult<Bound<'py, PyDict>> {
    let n = r.records.len();
    let s = PyDict::new(py);
    for (f, col) in schema::columns(&r.records) {
        let shape_err = |e: numpy::ndarray::ShapeError| PyRuntimeError::new_err(e.to_string());
        let a = match (f.shape, col) {
            (Shape::Scalar, ColumnData::F64(v)) => Array1::from(v).into_pyarray(py).into_any(),
            (Shape::Scalar, ColumnData::U8(v)) => Array1::from(v).into_pyarray(py).into_any(),
            (Shape::PerJoint, ColumnData::F64(v)) => Array2::from_shape_vec((n, NJ), v)
                .map_err(shape_err)?
                .into_pyarray(py)
                .into_any(),
            (Shape::PerJoint, ColumnData::U8(v)) => Array2::from_shape_vec((n, NJ), v)
                .map_err(shape_err)?
                .into_pyarray(py)
                .into_any(),
        };
        s.set_item(f.name, a)?;
    }
    let m = &r.metrics;
    let md = PyDict::new(py);
    md.set_item("first_contact_s", m.first_contact_s)?;
    md.set_item("switch_s", m.switch_s)?;
    md.set_item("peak_ratio", m.peak_ratio)?;
    md.set_item("floor_ratio", m.floor_ratio)?;
    md.set_item("separations", m.separations)?;
    md.set_item("separated_s", m.separated_s)?;
    md.set_item("separations_after_switch", m.separations_after_switch)?;
    md.set_item("zero_force_s", m.zero_force_s)?;
    md.set_item("settle_s", m.settle_s)?;
    md.set_item("steady_err_ratio", m.steady_err_ratio)?;
    md.set_item("ripple_ratio", m.ripple_ratio)?;
    md.set_item("est_rms_contact_ratio", m.est_rms_contact_ratio)?;
    md.set_item("est_rms_steady_ratio", m.est_rms_steady_ratio)?;
    let tr = &r.impact;
    let impact = PyDict::new(py);
    impact.set_item("first_contact_s", tr.first_contact_s)?;
    impact.set_item("time", tr.time.clone().into_pyarray(py))?;
    impact.set_item("contact_torque", tr.contact_torque.clone().into_pyarray(py))?;
    impact.set_item("control_time", tr.control_time.clone().into_pyarray(py))?;
    impact.set_item("estimate", tr.estimate.clone().into_pyarray(py))?;
    impact.set_item("physics_dt", r.config.physics_dt)?;
    impact.set_item("lead_s", softtouch_sim::scenario::IMPACT_LEAD)?;
    impact.set_item("window_s", softtouch_sim::scenario::IMPACT_WINDOW)?;
    let d = PyDict::new(py);
    d.set_item("series", s)?;
    d.set_item("metrics", md)?;
    d.set_item("impact", impact)?;
    d.set_item("config", r.config.to_toml())?;
    d.set_item("joint_names", r.joint_names.to_vec())?;
    d.set_item("touch_joint", r.touch_joint)?;
    Ok(d)
}

/// An identified model file's text (`softtouch identify`), checked against the bundled arm.
fn parse_model(text: &str) -> PyResult<Identified> {
    let id = Identified::from_toml_str(text, "model").map_err(sim_err)?;
    id.link_chain(bundled(), "model").map_err(sim_err)?;
    Ok(id)
}

/// Runs one scenario (TOML config) on a Rust thread with the GIL released; returns the
/// result dict. With `model` (an identified model file's text) the controller's model is
/// that instead of the URDF. Ctrl-C (checked every 50 ms) stops it and raises
/// `KeyboardInterrupt`. A result over [`MAX_RESULT_BYTES`] is refused before the run.
/// With `live` (`HOST:PORT`, e.g. [`softtouch_viz::live::DEFAULT_ADDR`]) the run is also
/// served on a Foxglove WebSocket server there, paced to `live_speed` simulated seconds per
/// wall-clock second, as `softtouch run --live`; a bad address or speed raises `ValueError`.
#[pyfunction]
#[pyo3(signature = (config, model = None, live = None, live_speed = 1.0))]
pub fn run<'py>(
    py: Python<'py>,
    config: &str,
    model: Option<&str>,
    live: Option<&str>,
    live_speed: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let cfg = parse(config, "config")?;
    check_size(&cfg, "config")?;
    let identified = model.map(parse_model).transpose()?;
    let live = live.map(|a| live_spec(a, live_speed)).transpose()?;
    let mut out = run_many(py, vec![cfg], identified, 1, None, live).map_err(|e| match e {
        // One config: its error without the index.
        RunError::Config(_, msg) => value_error(msg),
        RunError::Py(e) => e,
    })?;
    Ok(out.remove(0))
}

enum RunError {
    /// A config's run failed: its index and the message.
    Config(usize, String),
    /// A Python error (KeyboardInterrupt, a progress callback's, a conversion).
    Py(PyErr),
}

/// Runs many scenarios (TOML configs) on `workers` Rust threads with the GIL released.
/// Calls `progress()` once per finished scenario; checks for Ctrl-C about every 50 ms (then
/// stops the threads, drops the results and raises `KeyboardInterrupt`). Results are in
/// the order of `configs`.
#[pyfunction]
#[pyo3(signature = (configs, workers = None, progress = None))]
pub fn sweep<'py>(
    py: Python<'py>,
    configs: Vec<String>,
    workers: Option<usize>,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyList>> {
    let mut cfgs = Vec::with_capacity(configs.len());
    for (i, c) in configs.iter().enumerate() {
        let name = format!("configs[{i}]");
        let cfg = parse(c, &name)?;
        check_size(&cfg, &name)?;
        cfgs.push(cfg);
    }
    let n = cfgs.len();
    if n == 0 {
        return Ok(PyList::empty(py));
    }
    let default_workers = std::thread::available_parallelism().map_or(1, |w| w.get());
    let workers = match workers {
        Some(0) => return Err(value_error("workers must be >= 1 (got 0)")),
        Some(w) => w,
        None => default_workers,
    }
    .min(n);
    let results =
        run_many(py, cfgs, None, workers, progress.as_ref(), None).map_err(|e| match e {
            RunError::Config(i, msg) => value_error(format!("configs[{i}]: {msg}")),
            RunError::Py(e) => e,
        })?;
    let out = PyList::empty(py);
    for d in results {
        out.append(d)?;
    }
    Ok(out)
}

/// Runs `cfgs` on `workers` Rust threads with the GIL released, converting each result
/// as it arrives (so the Rust records are freed early); calls `progress()` per finished
/// run; checks for Ctrl-C every 50 ms (then stops the threads within a control period,
/// drops the results and returns the `KeyboardInterrupt`). `live` serves every run (one
/// config, as `run` passes).
fn run_many<'py>(
    py: Python<'py>,
    cfgs: Vec<ScenarioConfig>,
    identified: Option<Identified>,
    workers: usize,
    progress: Option<&Bound<'py, PyAny>>,
    live: Option<LiveSpec>,
) -> Result<Vec<Bound<'py, PyDict>>, RunError> {
    let n = cfgs.len();
    let cfgs = Arc::new(cfgs);
    let identified = Arc::new(identified);
    let next = Arc::new(AtomicUsize::new(0));
    let cancel = Arc::new(AtomicBool::new(false));
    let (tx, rx) = mpsc::channel::<(usize, Result<ScenarioResult, String>)>();
    let mut handles = Vec::with_capacity(workers);
    for _ in 0..workers {
        let (cfgs, next, cancel, tx) = (cfgs.clone(), next.clone(), cancel.clone(), tx.clone());
        let identified = identified.clone();
        let h = std::thread::Builder::new()
            .name("softtouch-sweep".into())
            .spawn(move || loop {
                if cancel.load(Ordering::Relaxed) {
                    break;
                }
                let i = next.fetch_add(1, Ordering::Relaxed);
                if i >= cfgs.len() {
                    break;
                }
                let r = run_guarded(
                    bundled(),
                    &cfgs[i],
                    identified.as_ref().as_ref(),
                    &cancel,
                    live,
                );
                if tx.send((i, r)).is_err() {
                    break;
                }
            })
            .map_err(|e| {
                RunError::Py(PyRuntimeError::new_err(format!(
                    "cannot start a thread: {e}"
                )))
            })?;
        handles.push(h);
    }
    drop(tx);
    // Receiver is Send but not Sync: detach() needs a Sync reference.
    let rx = std::sync::Mutex::new(rx);
    let stop = |py: Python<'_>, handles: Vec<std::thread::JoinHandle<()>>| {
        cancel.store(true, Ordering::Relaxed);
        py.detach(|| {
            for h in handles {
                let _ = h.join();
            }
        });
    };
    // Converted as they arrive, so the Rust records are freed early.
    let mut results: Vec<Option<Bound<'py, PyDict>>> = (0..n).map(|_| None).collect();
    let mut done = 0;
    while done < n {
        let msg = py.detach(|| match rx.lock() {
            Ok(rx) => rx.recv_timeout(Duration::from_millis(50)),
            Err(_) => Err(mpsc::RecvTimeoutError::Disconnected),
        });
        match msg {
            Ok((i, Ok(r))) => {
                match result_to_py(py, &r) {
                    Ok(d) => results[i] = Some(d),
                    Err(e) => {
                        stop(py, handles);
                        return Err(RunError::Py(e));
                    }
                }
                done += 1;
                if let Some(p) = &progress {
                    if let Err(e) = p.call0() {
                        stop(py, handles);
                        return Err(RunError::Py(e));
                    }
                }
            }
            Ok((i, Err(e))) => {
                stop(py, handles);
                return Err(RunError::Config(i, e));
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
        if let Err(e) = py.check_signals() {
            stop(py, handles);
            return Err(RunError::Py(e));
        }
    }
    stop(py, handles);
    let mut out = Vec::with_capacity(n);
    for (i, r) in results.into_iter().enumerate() {
        match r {
            Some(d) => out.push(d),
            None => {
                return Err(RunError::Py(PyRuntimeError::new_err(format!(
                    "configs[{i}]: a simulation thread stopped without a result"
                ))))
            }
        }
    }
    Ok(out)
}

/// Runs the calibration on the simulated (bundled) arm with the GIL released and returns
/// the identified model file's text (TOML; `softtouch identify`). `mode`: `"links"` or
/// `"payload"`; `model_error`: `{"mass": F, "friction": F, "payload": KG}` (the prior's
/// error, the arm's payload); `duration` s; `seed`; `amplitude`, `centre`: rad per joint.
#[pyfunction]
#[pyo3(signature = (mode = "links", model_error = None, duration = None, seed = None, amplitude = None, centre = None))]
pub fn identify(
    py: Python<'_>,
    mode: &str,
    model_error: Option<&Bound<'_, PyDict>>,
    duration: Option<f64>,
    seed: Option<u64>,
    amplitude: Option<Vec<f64>>,
    centre: Option<Vec<f64>>,
) -> PyResult<String> {
    let mode: IdentifyMode = mode.parse().map_err(sim_err)?;
    let mut cfg = IdentifyConfig {
        mode,
        ..Default::default()
    };
    if let Some(d) = model_error {
        for (k, v) in d.iter() {
            let key: String = k
                .extract()
                .map_err(|_| PyTypeError::new_err("model_error: keys must be str"))?;
            let x: f64 = v.extract().map_err(|_| {
                PyTypeError::new_err(format!("model_error[{key:?}]: must be a number"))
            })?;
            match key.as_str() {
                "mass" => cfg.model_error.mass_scale = x,
                "friction" => cfg.model_error.friction_scale = x,
                "payload" => cfg.model_error.payload_mass = x,
                _ => {
                    return Err(value_error(format!(
                        "model_error: unknown key {key:?} (expected mass, friction or payload)"
                    )))
                }
            }
        }
        let check = ScenarioConfig {
            model_error: cfg.model_error,
            ..Default::default()
        };
        check.validate().map_err(sim_err)?;
    }
    if let Some(d) = duration {
        cfg.excitation.duration = d;
    }
    if let Some(s) = seed {
        cfg.seed = s;
    }
    let per_joint = |name: &str, v: Vec<f64>| -> PyResult<[f64; NJ]> {
        <[f64; NJ]>::try_from(v.as_slice()).map_err(|_| {
            value_error(format!(
                "{name}: expected {NJ} values, one per joint (got {})",
                v.len()
            ))
        })
    };
    if let Some(a) = amplitude {
        cfg.excitation.amplitude = per_joint("amplitude", a)?;
    }
    if let Some(c) = centre {
        cfg.excitation.centre = per_joint("centre", c)?;
    }
    let r = py.detach(|| identify_model(bundled(), &cfg));
    Ok(r.map_err(sim_err)?.to_toml())
}
