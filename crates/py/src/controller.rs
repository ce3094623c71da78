//! `Controller`: the core's supervisor (observer, reaction force observer, D-PD, I-PD,
//! switching, brake, speed loop), stepped from Python one sample at a time.

use nalgebra::SVector;
use numpy::ndarray::Array1;
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use softtouch_core::force::{ForceGains, ForceSide};
use softtouch_core::supervisor::{
    Controller as CoreController, ControllerConfig, Measurement, Mode, Reference, StepOutput,
};
use softtouch_core::{DecoupledJoints, JointDrive, LinkChain, ManipulatorModel};
use softtouch_sim::environment::PAPER_JOINT;
use softtouch_sim::NJ;

use crate::arm::{drive_dict, Arm};
use crate::convert::{
    dict_to_toml, read_float_fields, table_to_py, value_error, vector, vector_any,
};
use softtouch_sim::overrides::{controller_config, with_overrides};

pub fn core_err(e: softtouch_core::Error) -> PyErr {
    value_error(e.to_string())
}

pub fn parse_side(s: &str) -> PyResult<ForceSide> {
    match s {
        "motor" => Ok(ForceSide::Motor),
        "link" => Ok(ForceSide::Link),
        _ => Err(value_error(format!(
            "force_side: unknown side {s:?} (expected motor or link)"
        ))),
    }
}

/// Reads I-PD gains from a dict (missing keys keep Table II).
pub fn gains_from(d: Option<&Bound<'_, PyDict>>) -> PyResult<ForceGains<f64>> {
    let mut g = ForceGains::default();
    read_float_fields(
        "force_gains",
        d,
        &mut [
            ("k_fsp1", &mut g.k_fsp1),
            ("k_fsd1", &mut g.k_fsd1),
            ("k_fs2", &mut g.k_fs2),
            ("k_fs3", &mut g.k_fs3),
        ],
    )?;
    Ok(g)
}

enum Inner {
    Arm(Box<CoreController<f64, NJ, LinkChain<f64, NJ>>>),
    Joint(Box<CoreController<f64, 1, DecoupledJoints<f64, 1>>>),
}

/// The core controller of the bundled (or a loaded) 3-joint arm, or of one joint.
#[pyclass(module = "softtouch._softtouch")]
pub struct Controller {
    inner: Inner,
}

fn out_vec<'py, const N: usize>(py: Python<'py>, v: &SVector<f64, N>) -> Bound<'py, PyArray1<f64>> {
    Array1::from(v.iter().copied().collect::<Vec<_>>()).into_pyarray(py)
}

fn breakdown<'py, const N: usize>(
    py: Python<'py>,
    out: &StepOutput<f64, N>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let j = &out.joints;
    let arr = |f: &dyn Fn(usize) -> f64| -> Bound<'py, PyArray1<f64>> {
        Array1::from((0..N).map(f).collect::<Vec<_>>()).into_pyarray(py)
    };
    let modes: Vec<&str> = j
        .iter()
        .map(|t| {
            if out.fault.is_some() {
                Mode::Fault.as_str()
            } else {
                t.mode.as_str()
            }
        })
        .collect();
    d.set_item("mode", modes)?;
    d.set_item(
        "hold",
        j.iter()
            .map(|t| t.hold.map(|h| h.as_str()))
            .collect::<Vec<_>>(),
    )?;
    d.set_item("fault", out.fault.map(|f| f.to_string()))?;
    d.set_item("tau_ext", arr(&|i| j[i].external_torque))?;
    d.set_item("est_motor_angle", arr(&|i| j[i].estimate.motor_angle))?;
    d.set_item("est_motor_speed", arr(&|i| j[i].estimate.motor_speed))?;
    d.set_item("est_link_angle", arr(&|i| j[i].estimate.link_angle))?;
    d.set_item("est_link_speed", arr(&|i| j[i].estimate.link_speed))?;
    d.set_item("est_link_accel", arr(&|i| j[i].estimate.link_accel))?;
    d.set_item("est_torsion", arr(&|i| j[i].estimate.torsion))?;
    d.set_item("est_shaft_torque", arr(&|i| j[i].estimate.shaft_torque))?;
    d.set_item("est_load_torque", arr(&|i| j[i].estimate.load_torque))?;
    d.set_item("w_int", arr(&|i| j[i].force.w_int))?;
    d.set_item("w_ffb", arr(&|i| j[i].force.w_ffb))?;
    d.set_item("w_pfb", arr(&|i| j[i].force.w_pfb))?;
    d.set_item("force_output", arr(&|i| j[i].force.output))?;
    d.set_item("brake", arr(&|i| j[i].brake))?;
    d.set_item("speed_ref", arr(&|i| j[i].speed_ref))?;
    d.set_item("contact_stiffness", arr(&|i| j[i].contact.stiffness))?;
    d.set_item("contact_push", arr(&|i| j[i].contact.push))?;
    d.set_item("speed_p", arr(&|i| j[i].speed.proportional))?;
    d.set_item("speed_i", arr(&|i| j[i].speed.integral))?;
    d.set_item("speed_state_feedback", arr(&|i| j[i].speed.state_feedback))?;
    d.set_item("speed_feedforward", arr(&|i| j[i].speed.feedforward))?;
    d.set_item(
        "saturated",
        j.iter().map(|t| t.speed.saturated).collect::<Vec<_>>(),
    )?;
    Ok(d)
}

fn step_core<'py, const N: usize, M: ManipulatorModel<f64, N>>(
    py: Python<'py>,
    c: &mut CoreController<f64, N, M>,
    args: [&Bound<'py, PyAny>; 3],
    ref_velocity: Option<&Bound<'py, PyAny>>,
) -> PyResult<StepOutput<f64, N>> {
    let meas = Measurement {
        motor_angle: vector_any::<N>("motor_angle", args[0])?,
        current: vector_any::<N>("current", args[1])?,
    };
    let reference = Reference {
        position: vector_any::<N>("ref_position", args[2])?,
        velocity: match ref_velocity {
            Some(v) if !v.is_none() => vector_any::<N>("ref_velocity", v)?,
            _ => SVector::zeros(),
        },
    };
    let _ = py;
    Ok(c.step(&meas, &reference))
}

#[pymethods]
impl Controller {
    /// The controller of a 3-joint arm (default: the bundled arm) with the arm's URDF as its
    /// model. The configuration is the core's `ControllerConfig`, field for field: `config`
    /// (a dict, or the path of a TOML file whose `[controller]` table, or whole content,
    /// is used) and then the keyword arguments override its defaults (see
    /// `Controller.default_config()`); nested fields as dicts (`limits={"contact_torque":
    /// 100.0}`), per-joint fields as a list or one value for every joint. The arm's
    /// defaults over the core's: `force_joints` only the elbow (the paper's touching
    /// joint), `limits.position_min`/`position_max` the URDF's joint limits (±inf for a
    /// continuous joint). Older keyword names are accepted: `force_gains` (= `force`),
    /// `brake_duration`, `brake_gain`, `contact_bandwidth`, `position_min`, `position_max`.
    #[new]
    #[pyo3(signature = (arm = None, *, config = None, **fields))]
    fn new(
        arm: Option<&Bound<'_, Arm>>,
        config: Option<&Bound<'_, PyAny>>,
        fields: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let (model, chain) = match arm {
            Some(a) => (a.get().model.clone(), a.get().chain),
            None => {
                let m = crate::sim::bundled().clone();
                let ch = softtouch_sim::controller::link_chain(&m).map_err(crate::sim::sim_err)?;
                (m, ch)
            }
        };
        let overrides = overrides_of(config, fields, false)?;
        let mut base = ControllerConfig::new(period_of(&overrides)?, model.joint_drives());
        base.force_joints = std::array::from_fn(|i| i == PAPER_JOINT);
        base.limits.position_min = std::array::from_fn(|i| model.joints[i].lower);
        base.limits.position_max = std::array::from_fn(|i| model.joints[i].upper);
        let cfg = configured(&base, &overrides)?;
        let c = CoreController::new(cfg, chain).map_err(core_err)?;
        Ok(Controller {
            inner: Inner::Arm(Box::new(c)),
        })
    }

    /// The controller of one flexible joint with drive parameters `drive` (a dict of
    /// `JointDrive` fields; missing ones from the core's example drive) and a decoupled
    /// model: inertia (default `drive["link_inertia"]`), constant load torque and Coulomb
    /// friction. The configuration as in `Controller(...)`; the single joint's defaults
    /// over the core's: force control enabled, no joint range (±inf). `force_joint` is
    /// accepted for `force_joints`.
    #[staticmethod]
    #[pyo3(signature = (drive = None, *, inertia = None, load_torque = 0.0, coulomb = 0.0,
        coulomb_speed = 0.01, config = None, **fields))]
    #[allow(clippy::too_many_arguments)]
    fn single_joint(
        drive: Option<&Bound<'_, PyDict>>,
        inertia: Option<f64>,
        load_torque: f64,
        coulomb: f64,
        coulomb_speed: f64,
        config: Option<&Bound<'_, PyAny>>,
        fields: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let d = drive_from(drive)?;
        let overrides = overrides_of(config, fields, true)?;
        let mut base = ControllerConfig::new(period_of(&overrides)?, [d]);
        base.force_joints = [true];
        base.limits.position_min = [f64::NEG_INFINITY];
        base.limits.position_max = [f64::INFINITY];
        let cfg = configured(&base, &overrides)?;
        let model = DecoupledJoints::new(
            SVector::from([inertia.unwrap_or(cfg.drives[0].link_inertia)]),
            SVector::from([load_torque]),
            SVector::from([coulomb]),
            coulomb_speed,
        )
        .map_err(core_err)?;
        let c = CoreController::new(cfg, model).map_err(core_err)?;
        Ok(Controller {
            inner: Inner::Joint(Box::new(c)),
        })
    }

    /// The whole configuration in use, as a dict with the core's field names (feed it back
    /// as `config=`: the same controller, bit for bit).
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        table_to_py(py, &self.config_table()?)
    }

    /// The whole configuration in use as TOML text (a `[controller]` table of a scenario
    /// file, or a file for `config=`).
    fn config_toml(&self) -> PyResult<String> {
        let mut t = toml::Table::new();
        t.insert(
            "controller".into(),
            toml::Value::Table(self.config_table()?),
        );
        toml::to_string(&t).map_err(|e| value_error(format!("config: {e}")))
    }

    /// The core's defaults for the bundled arm's drives at 1 kHz (before the arm's own
    /// defaults: force joints, joint ranges), as a dict: every field `Controller` accepts.
    #[staticmethod]
    fn default_config(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
        let model = crate::sim::bundled();
        let base = ControllerConfig::new(DEFAULT_PERIOD, model.joint_drives());
        table_to_py(py, &to_table(&base)?)
    }

    /// The core's example drive (gear 100, K_S = 2e4 N·m/rad, ...) as a dict.
    #[staticmethod]
    fn example_drive(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
        drive_dict(py, &JointDrive::example())
    }

    /// Number of joints (3 or 1).
    #[getter]
    fn n_joints(&self) -> usize {
        match &self.inner {
            Inner::Arm(_) => NJ,
            Inner::Joint(_) => 1,
        }
    }

    /// Control period, s.
    #[getter]
    fn dt(&self) -> f64 {
        match &self.inner {
            Inner::Arm(c) => c.config().dt,
            Inner::Joint(c) => c.config().dt,
        }
    }

    /// The joints' modes ("position", "force", "hold", "fault").
    #[getter]
    fn modes(&self) -> Vec<&'static str> {
        match &self.inner {
            Inner::Arm(c) => c.modes().iter().map(|m| m.as_str()).collect(),
            Inner::Joint(c) => c.modes().iter().map(|m| m.as_str()).collect(),
        }
    }

    /// The latched fault as text, or None.
    #[getter]
    fn fault(&self) -> Option<String> {
        match &self.inner {
            Inner::Arm(c) => c.fault().map(|f| f.to_string()),
            Inner::Joint(c) => c.fault().map(|f| f.to_string()),
        }
    }

    /// Starts (or restarts) at rest at the measured motor angles (rad, motor side).
    fn reset(&mut self, motor_angle: &Bound<'_, PyAny>) -> PyResult<()> {
        match &mut self.inner {
            Inner::Arm(c) => c.reset(&vector::<NJ>("motor_angle", motor_angle)?),
            Inner::Joint(c) => c.reset(&vector::<1>("motor_angle", motor_angle)?),
        }
        Ok(())
    }

    /// One sample: measured motor angles (rad, motor side) and currents (A), the position
    /// reference (rad, rad/s, link side). Returns the current commands (A) and the per-term
    /// breakdown (a dict of per-joint arrays). Non-finite measurements latch the fault
    /// mode (zero current), as on the drive.
    #[pyo3(signature = (motor_angle, current, ref_position, ref_velocity = None))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        motor_angle: &Bound<'py, PyAny>,
        current: &Bound<'py, PyAny>,
        ref_position: &Bound<'py, PyAny>,
        ref_velocity: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyDict>)> {
        let args = [motor_angle, current, ref_position];
        match &mut self.inner {
            Inner::Arm(c) => {
                let out = step_core(py, c, args, ref_velocity)?;
                Ok((out_vec(py, &out.current), breakdown(py, &out)?))
            }
            Inner::Joint(c) => {
                let out = step_core(py, c, args, ref_velocity)?;
                Ok((out_vec(py, &out.current), breakdown(py, &out)?))
            }
        }
    }

    /// Like `step` but returns only the current commands (the fast path).
    #[pyo3(signature = (motor_angle, current, ref_position, ref_velocity = None))]
    fn step_current<'py>(
        &mut self,
        py: Python<'py>,
        motor_angle: &Bound<'py, PyAny>,
        current: &Bound<'py, PyAny>,
        ref_position: &Bound<'py, PyAny>,
        ref_velocity: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let args = [motor_angle, current, ref_position];
        match &mut self.inner {
            Inner::Arm(c) => Ok(out_vec(py, &step_core(py, c, args, ref_velocity)?.current)),
            Inner::Joint(c) => Ok(out_vec(py, &step_core(py, c, args, ref_velocity)?.current)),
        }
    }

    fn __repr__(&self) -> String {
        format!(
            "Controller(n_joints={}, dt={}, modes={:?})",
            self.n_joints(),
            self.dt(),
            self.modes()
        )
    }
}

/// The control period when the overrides set none, s.
const DEFAULT_PERIOD: f64 = 1e-3;

/// Older keyword names and where they go in the core's configuration.
const ALIASES: [(&str, &[&str]); 7] = [
    ("force_gains", &["force"]),
    ("brake_duration", &["brake", "duration"]),
    ("brake_gain", &["brake", "gain"]),
    ("contact_bandwidth", &["contact", "bandwidth"]),
    ("position_min", &["limits", "position_min"]),
    ("position_max", &["limits", "position_max"]),
    ("force_joint", &["force_joints"]),
];

/// `config` (a dict or a TOML file) and then the keyword `fields` over it, as one table of
/// overrides with the core's names (aliases resolved; `force_joint` only for one joint).
fn overrides_of(
    config: Option<&Bound<'_, PyAny>>,
    fields: Option<&Bound<'_, PyDict>>,
    single: bool,
) -> PyResult<toml::Table> {
    let mut table = match config {
        None => toml::Table::new(),
        Some(c) if c.is_none() => toml::Table::new(),
        Some(c) => match c.cast::<PyDict>() {
            Ok(d) => dict_to_toml(d, "")?,
            Err(_) => config_file(c)?,
        },
    };
    let kwargs = match fields {
        Some(f) => dict_to_toml(f, "")?,
        None => toml::Table::new(),
    };
    for (key, value) in kwargs {
        let path: Vec<&str> = match ALIASES.iter().find(|(alias, _)| *alias == key) {
            Some(("force_joint", _)) if !single => vec![key.as_str()],
            Some((_, to)) => to.to_vec(),
            None => vec![key.as_str()],
        };
        let mut slot = &mut table;
        for part in &path[..path.len() - 1] {
            let entry = slot
                .entry(part.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            let toml::Value::Table(t) = entry else {
                return Err(value_error(format!("{part} must be a dict of fields")));
            };
            slot = t;
        }
        let last = path[path.len() - 1].to_string();
        match (slot.get_mut(&last), value) {
            (Some(toml::Value::Table(old)), toml::Value::Table(new)) => old.extend(new),
            (_, v) => {
                slot.insert(last, v);
            }
        }
    }
    Ok(table)
}

/// The `[controller]` table (or the whole content) of a TOML file at path `p`.
fn config_file(p: &Bound<'_, PyAny>) -> PyResult<toml::Table> {
    let path: std::path::PathBuf = p.extract().map_err(|_| {
        value_error("config must be a dict or the path of a TOML file (str or os.PathLike)")
    })?;
    let text = std::fs::read_to_string(&path)
        .map_err(|e| value_error(format!("config: cannot read {}: {e}", path.display())))?;
    let mut t: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| value_error(format!("config: {}: {e}", path.display())))?;
    Ok(match t.remove("controller") {
        Some(toml::Value::Table(c)) => c,
        Some(_) => {
            return Err(value_error(format!(
                "config: {}: controller must be a table",
                path.display()
            )))
        }
        None => t,
    })
}

/// The period the overrides set (`dt`), or the default; the base configuration is built
/// for it.
fn period_of(overrides: &toml::Table) -> PyResult<f64> {
    match overrides.get("dt") {
        None => Ok(DEFAULT_PERIOD),
        Some(toml::Value::Float(v)) => Ok(*v),
        Some(toml::Value::Integer(v)) => Ok(*v as f64),
        Some(v) => Err(value_error(format!(
            "dt must be a number, s (got {})",
            v.type_str()
        ))),
    }
}

/// `base` with the overrides merged over it, validated by the core.
fn configured<const N: usize>(
    base: &ControllerConfig<f64, N>,
    overrides: &toml::Table,
) -> PyResult<ControllerConfig<f64, N>> {
    controller_config(base, overrides, "Controller").map_err(|e| value_error(e.to_string()))
}

fn to_table<S: serde::Serialize>(v: &S) -> PyResult<toml::Table> {
    toml::Table::try_from(v).map_err(|e| value_error(format!("config: {e}")))
}

impl Controller {
    fn config_table(&self) -> PyResult<toml::Table> {
        match &self.inner {
            Inner::Arm(c) => to_table(c.config()),
            Inner::Joint(c) => to_table(c.config()),
        }
    }
}

/// A `JointDrive` from a dict (missing fields from `JointDrive::example()`), validated.
fn drive_from(d: Option<&Bound<'_, PyDict>>) -> PyResult<JointDrive<f64>> {
    let over = match d {
        Some(d) => dict_to_toml(d, "")?,
        None => toml::Table::new(),
    };
    let j = with_overrides(&JointDrive::example(), &over, "Controller", "drive")
        .map_err(|e| value_error(e.to_string()))?;
    j.validate().map_err(core_err)?;
    Ok(j)
}
