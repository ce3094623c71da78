//! `Controller`: the core's supervisor (observer, reaction force observer, D-PD, I-PD,
//! switching, brake, speed loop), stepped from Python one sample at a time.

use nalgebra::SVector;
use numpy::ndarray::Array1;
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use softtouch_core::force::{ForceGains, ForceSide};
use softtouch_core::supervisor::{
    Controller as CoreController, ControllerConfig, ForceLaw, IntegratorInit, Measurement, Mode,
    Reference, StepOutput,
};
use softtouch_core::{DecoupledJoints, JointDrive, LinkChain, ManipulatorModel};
use softtouch_sim::environment::PAPER_JOINT;
use softtouch_sim::NJ;

use crate::arm::{drive_dict, Arm};
use crate::convert::{read_float_fields, value_error, vector, vector_any};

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

fn parse_init(s: &str) -> PyResult<IntegratorInit> {
    match s {
        "zero" => Ok(IntegratorInit::Zero),
        "compensated" => Ok(IntegratorInit::Compensated),
        "bumpless" => Ok(IntegratorInit::Bumpless),
        _ => Err(value_error(format!(
            "integrator_init: unknown value {s:?} (expected zero, compensated or bumpless)"
        ))),
    }
}

fn parse_law(s: &str) -> PyResult<ForceLaw> {
    match s {
        "ipd" => Ok(ForceLaw::IPd),
        "adaptive" => Ok(ForceLaw::Adaptive),
        _ => Err(value_error(format!(
            "force_law: unknown value {s:?} (expected ipd or adaptive)"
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

/// The core's name of a mode (`Mode::as_str`).
fn mode_name(m: Mode) -> &'static str {
    m.as_str()
}

/// Options shared by both constructors.
struct Opts<'a, 'py> {
    dt: f64,
    force_ref: f64,
    switch_threshold: f64,
    force_gains: Option<&'a Bound<'py, PyDict>>,
    force_side: &'a str,
    integrator_init: &'a str,
    brake_duration: f64,
    brake_gain: f64,
    observer_bandwidth: f64,
    speed_bandwidth: f64,
    feedforward: bool,
    force_law: &'a str,
    contact_bandwidth: f64,
}

/// Joint ranges (rad, link side) from the Python arguments: `None` keeps `default`.
fn ranges<const N: usize>(
    min: Option<Vec<f64>>,
    max: Option<Vec<f64>>,
    default: ([f64; N], [f64; N]),
) -> PyResult<([f64; N], [f64; N])> {
    let take = |name: &str, v: Option<Vec<f64>>, d: [f64; N]| -> PyResult<[f64; N]> {
        match v {
            None => Ok(d),
            Some(v) => {
                let a: [f64; N] = v.try_into().map_err(|v: Vec<f64>| {
                    value_error(format!("{name} must have {N} entries (got {})", v.len()))
                })?;
                if let Some(x) = a.iter().find(|x| x.is_nan()) {
                    return Err(value_error(format!("{name} must not be NaN (got {x})")));
                }
                Ok(a)
            }
        }
    };
    let lo = take("position_min", min, default.0)?;
    let hi = take("position_max", max, default.1)?;
    for i in 0..N {
        if lo[i] >= hi[i] {
            return Err(value_error(format!(
                "position_min[{i}] must be below position_max[{i}] (got {} and {}) rad",
                lo[i], hi[i]
            )));
        }
    }
    Ok((lo, hi))
}

/// The core's name of a hold reason (`HoldReason::as_str`: "contact_lost", "position", ...).
fn hold_name(r: softtouch_core::supervisor::HoldReason) -> &'static str {
    r.as_str()
}

fn config<const N: usize>(
    drives: [JointDrive<f64>; N],
    force_joints: [bool; N],
    o: &Opts<'_, '_>,
) -> PyResult<ControllerConfig<f64, N>> {
    let mut c = ControllerConfig::new(o.dt, drives);
    c.force_joints = force_joints;
    c.force_ref = [o.force_ref; N];
    c.switch_threshold = [o.switch_threshold; N];
    c.force = gains_from(o.force_gains)?;
    c.force_side = parse_side(o.force_side)?;
    c.integrator_init = parse_init(o.integrator_init)?;
    c.brake.duration = o.brake_duration;
    c.brake.gain = o.brake_gain;
    c.observer_bandwidth = o.observer_bandwidth;
    c.speed_bandwidth = o.speed_bandwidth;
    c.feedforward = o.feedforward;
    c.force_law = parse_law(o.force_law)?;
    c.contact.bandwidth = o.contact_bandwidth;
    // The observer and speed-loop designs take these as plain f64: check them here too.
    for (v, name) in [
        (o.observer_bandwidth, "observer_bandwidth"),
        (o.speed_bandwidth, "speed_bandwidth"),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(value_error(format!(
                "{name} must be finite and > 0 (got {v})"
            )));
        }
    }
    Ok(c)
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
                mode_name(t.mode)
            }
        })
        .collect();
    d.set_item("mode", modes)?;
    d.set_item(
        "hold",
        j.iter().map(|t| t.hold.map(hold_name)).collect::<Vec<_>>(),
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
    /// model. `force_joints` default: only the elbow (the paper's touching joint).
    /// `position_min`/`position_max`: each joint's range (rad, link side; beyond it the joint
    /// holds, reason "position"), default the URDF's joint limits (±inf for a continuous
    /// joint).
    #[new]
    #[pyo3(signature = (arm = None, *, dt = 1e-3, force_joints = None, force_ref = -20.0,
        switch_threshold = -15.0, force_gains = None, force_side = "motor",
        integrator_init = "compensated", brake_duration = 0.2, brake_gain = 1.0,
        observer_bandwidth = 300.0, speed_bandwidth = 100.0, feedforward = true,
        position_min = None, position_max = None, force_law = "ipd", contact_bandwidth = 30.0))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        arm: Option<&Bound<'_, Arm>>,
        dt: f64,
        force_joints: Option<Vec<bool>>,
        force_ref: f64,
        switch_threshold: f64,
        force_gains: Option<&Bound<'_, PyDict>>,
        force_side: &str,
        integrator_init: &str,
        brake_duration: f64,
        brake_gain: f64,
        observer_bandwidth: f64,
        speed_bandwidth: f64,
        feedforward: bool,
        position_min: Option<Vec<f64>>,
        position_max: Option<Vec<f64>>,
        force_law: &str,
        contact_bandwidth: f64,
    ) -> PyResult<Self> {
        let o = Opts {
            dt,
            force_ref,
            switch_threshold,
            force_gains,
            force_side,
            integrator_init,
            brake_duration,
            brake_gain,
            observer_bandwidth,
            speed_bandwidth,
            feedforward,
            force_law,
            contact_bandwidth,
        };
        let (model, chain) = match arm {
            Some(a) => (a.get().model.clone(), a.get().chain),
            None => {
                let m = crate::sim::bundled().clone();
                let ch = softtouch_sim::controller::link_chain(&m).map_err(crate::sim::sim_err)?;
                (m, ch)
            }
        };
        let fj: [bool; NJ] = match force_joints {
            None => std::array::from_fn(|i| i == PAPER_JOINT),
            Some(v) => v.try_into().map_err(|v: Vec<bool>| {
                value_error(format!(
                    "force_joints must have {NJ} entries (got {})",
                    v.len()
                ))
            })?,
        };
        let mut cfg = config(model.joint_drives(), fj, &o)?;
        let urdf = (
            std::array::from_fn(|i| model.joints[i].lower),
            std::array::from_fn(|i| model.joints[i].upper),
        );
        (cfg.limits.position_min, cfg.limits.position_max) =
            ranges(position_min, position_max, urdf)?;
        let c = CoreController::new(cfg, chain).map_err(core_err)?;
        Ok(Controller {
            inner: Inner::Arm(Box::new(c)),
        })
    }

    /// The controller of one flexible joint with drive parameters `drive` (a dict of
    /// `JointDrive` fields; missing ones from the core's example drive) and a decoupled
    /// model: inertia (default `drive["link_inertia"]`), constant load torque and Coulomb
    /// friction. `position_min`/`position_max`: the joint's range (rad, link side), default
    /// none (±inf).
    #[staticmethod]
    #[pyo3(signature = (drive = None, *, inertia = None, load_torque = 0.0, coulomb = 0.0,
        coulomb_speed = 0.01, force_joint = true, dt = 1e-3, force_ref = -20.0,
        switch_threshold = -15.0, force_gains = None, force_side = "motor",
        integrator_init = "compensated", brake_duration = 0.2, brake_gain = 1.0,
        observer_bandwidth = 300.0, speed_bandwidth = 100.0, feedforward = true,
        position_min = None, position_max = None, force_law = "ipd", contact_bandwidth = 30.0))]
    #[allow(clippy::too_many_arguments)]
    fn single_joint(
        drive: Option<&Bound<'_, PyDict>>,
        inertia: Option<f64>,
        load_torque: f64,
        coulomb: f64,
        coulomb_speed: f64,
        force_joint: bool,
        dt: f64,
        force_ref: f64,
        switch_threshold: f64,
        force_gains: Option<&Bound<'_, PyDict>>,
        force_side: &str,
        integrator_init: &str,
        brake_duration: f64,
        brake_gain: f64,
        observer_bandwidth: f64,
        speed_bandwidth: f64,
        feedforward: bool,
        position_min: Option<f64>,
        position_max: Option<f64>,
        force_law: &str,
        contact_bandwidth: f64,
    ) -> PyResult<Self> {
        let d = drive_from(drive)?;
        let o = Opts {
            dt,
            force_ref,
            switch_threshold,
            force_gains,
            force_side,
            integrator_init,
            brake_duration,
            brake_gain,
            observer_bandwidth,
            speed_bandwidth,
            feedforward,
            force_law,
            contact_bandwidth,
        };
        let mut cfg = config([d], [force_joint], &o)?;
        (cfg.limits.position_min, cfg.limits.position_max) = ranges(
            position_min.map(|v| vec![v]),
            position_max.map(|v| vec![v]),
            ([f64::NEG_INFINITY], [f64::INFINITY]),
        )?;
        let model = DecoupledJoints::new(
            SVector::from([inertia.unwrap_or(d.link_inertia)]),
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
            Inner::Arm(c) => c.modes().iter().map(|m| mode_name(*m)).collect(),
            Inner::Joint(c) => c.modes().iter().map(|m| mode_name(*m)).collect(),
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

/// A `JointDrive` from a dict (missing fields from `JointDrive::example()`), validated.
fn drive_from(d: Option<&Bound<'_, PyDict>>) -> PyResult<JointDrive<f64>> {
    let mut j = JointDrive::example();
    read_float_fields(
        "drive",
        d,
        &mut [
            ("rotor_inertia", &mut j.rotor_inertia),
            ("motor_damping", &mut j.motor_damping),
            ("gear_ratio", &mut j.gear_ratio),
            ("torque_constant", &mut j.torque_constant),
            ("stiffness", &mut j.stiffness),
            ("torsion_damping", &mut j.torsion_damping),
            ("link_inertia", &mut j.link_inertia),
            ("link_damping", &mut j.link_damping),
            ("current_limit", &mut j.current_limit),
        ],
    )?;
    j.validate().map_err(core_err)?;
    Ok(j)
}
