//! `Arm`: an arm model (URDF + drive file) and the core's rigid-body link dynamics.

use std::path::PathBuf;

use std::sync::{Mutex, OnceLock};

use nalgebra::{SMatrix, SVector};
use numpy::{IxDyn, PyArray, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use softtouch_core::{JointDrive, LinkChain};
use softtouch_sim::model::{BUNDLED_DRIVE, BUNDLED_URDF};
use softtouch_sim::{controller::link_chain, ArmModel, SimError, NJ};

use crate::convert::{first_non_finite_row, out_array, states, value_error, Rows, States};
use crate::sim::sim_err;

/// An arm model: kinematics, masses, friction and drives from a URDF and its drive file,
/// with the core's rigid-body link dynamics (RNEA/CRBA; no rotor inertia).
#[pyclass(module = "softtouch._softtouch", frozen)]
pub struct Arm {
    pub model: ArmModel,
    pub chain: LinkChain<f64, NJ>,
    sources: [String; 4],
}

/// Batches of at least this many states per thread are split across threads (measured on
/// 2 cores by `python/bench/bench_dynamics.py`: below it, spawning costs more than it
/// saves).
pub const PARALLEL_MIN_ROWS: usize = 2048;

/// Threads available to a batched call (read once: `available_parallelism` reads cgroup
/// files on Linux).
fn threads() -> usize {
    static THREADS: OnceLock<usize> = OnceLock::new();
    *THREADS.get_or_init(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

/// A single result vector: a new array, or written into `out` (returned).
fn vec_result<'py>(
    py: Python<'py>,
    v: &SVector<f64, NJ>,
    out: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    write_result(py, v.as_slice(), &[NJ], out)
}

/// `h` row by row.
fn mat_row_major(h: &SMatrix<f64, NJ, NJ>) -> [f64; NJ * NJ] {
    std::array::from_fn(|k| h[(k / NJ, k % NJ)])
}

/// A single result matrix: a new array, or written into `out` (returned).
fn mat_result<'py>(
    py: Python<'py>,
    h: &SMatrix<f64, NJ, NJ>,
    out: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    write_result(py, &mat_row_major(h), &[NJ, NJ], out)
}

/// `data` (row-major) as a new float64 array of `shape`, or copied into `out` (returned).
fn write_result<'py>(
    py: Python<'py>,
    data: &[f64],
    shape: &[usize],
    out: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    match out {
        None => {
            // SAFETY: the new array is C-contiguous with exactly `data.len()` elements, all
            // written here through the raw pointer before anything reads them.
            let a = unsafe { PyArray::<f64, IxDyn>::new(py, shape, false) };
            unsafe { std::ptr::copy_nonoverlapping(data.as_ptr(), a.data(), data.len()) };
            Ok(a.into_any())
        }
        Some(o) => {
            let mut w = out_array::<IxDyn>(o, shape)?;
            w.as_slice_mut()
                .map_err(|e| value_error(format!("out: {e}")))?
                .copy_from_slice(data);
            Ok(o.clone())
        }
    }
}

/// `name`'s states, required to be of the same kind as `first` (one state, or a batch of
/// as many rows).
fn like<'py>(
    first: &States<'py, NJ>,
    name: &str,
    obj: &Bound<'py, PyAny>,
) -> PyResult<States<'py, NJ>> {
    let s = states::<NJ>(name, obj)?;
    match (first, &s) {
        (States::One(_), States::One(_)) => Ok(s),
        (States::Many(a), States::Many(b)) if a.rows == b.rows => Ok(s),
        (States::One(_), States::Many(b)) => Err(value_error(format!(
            "{name} must have shape ({NJ},) like q, got ({}, {NJ})",
            b.rows
        ))),
        (States::Many(a), States::Many(b)) => Err(value_error(format!(
            "{name} must have shape ({}, {NJ}) like q, got ({}, {NJ})",
            a.rows, b.rows
        ))),
        (States::Many(a), States::One(_)) => Err(value_error(format!(
            "{name} must have shape ({}, {NJ}) like q, got ({NJ},)",
            a.rows
        ))),
    }
}

/// Runs `f` on every state of a batch (`inputs`, each `(rows, NJ)`) into a result of
/// `shape` (`(rows, ...)`): a new array, or `out` (returned). Every input is checked finite
/// first (`out` is untouched on error); the loop runs with the GIL released, split across
/// threads for large batches.
fn batch<'py, const K: usize, const W: usize>(
    py: Python<'py>,
    chain: &LinkChain<f64, NJ>,
    inputs: [(&str, &Rows<'py>); K],
    out: Option<&Bound<'py, PyAny>>,
    shape: &[usize],
    f: impl Fn(&LinkChain<f64, NJ>, [&SVector<f64, NJ>; K]) -> [f64; W] + Sync,
) -> PyResult<Bound<'py, PyAny>> {
    let rows = shape[0];
    let names: [&str; K] = inputs.map(|(n, _)| n);
    let data: [&[f64]; K] = inputs.map(|(_, r)| r.as_slice());
    if data.iter().any(|d| d.len() != rows * NJ) {
        return Err(value_error("batched inputs of inconsistent sizes"));
    }
    let (result, mut w) = match out {
        Some(o) => (o.clone(), out_array::<IxDyn>(o, shape)?),
        None => {
            let a = PyArray::<f64, IxDyn>::zeros(py, shape, false);
            let w = a
                .try_readwrite()
                .map_err(|e| value_error(format!("result array: {e}")))?;
            (a.into_any(), w)
        }
    };
    let dst = w
        .as_slice_mut()
        .map_err(|e| value_error(format!("out: {e}")))?;
    let chain = *chain;
    let err = py.detach(|| {
        for (name, d) in names.iter().zip(data.iter()) {
            if let Some(msg) = first_non_finite_row(name, d, NJ) {
                return Some(msg);
            }
        }
        let row = |i: usize, o: &mut [f64]| {
            let x: [SVector<f64, NJ>; K] =
                std::array::from_fn(|k| SVector::from_column_slice(&data[k][i * NJ..(i + 1) * NJ]));
            o.copy_from_slice(&f(&chain, std::array::from_fn(|k| &x[k])));
        };
        for_rows(rows, W, dst, &row);
        None
    });
    match err {
        Some(msg) => Err(value_error(msg)),
        None => Ok(result),
    }
}

/// `f(i, row_i)` for each `width`-wide row of `dst`, split across threads when there are
/// at least [`PARALLEL_MIN_ROWS`] rows per thread (inline if a thread cannot be spawned).
fn for_rows(rows: usize, width: usize, dst: &mut [f64], f: &(dyn Fn(usize, &mut [f64]) + Sync)) {
    let serial = |first: usize, chunk: &mut [f64]| {
        for (j, o) in chunk.chunks_exact_mut(width).enumerate() {
            f(first + j, o);
        }
    };
    let t = threads().min(rows / PARALLEL_MIN_ROWS).max(1);
    if t == 1 || width == 0 {
        serial(0, dst);
        return;
    }
    // t chunks handed out from a queue: a thread that cannot be spawned leaves its chunk
    // to the others (this one included).
    let per = rows.div_ceil(t);
    let queue = Mutex::new(dst.chunks_mut(per * width).enumerate());
    let work = || loop {
        let next = match queue.lock() {
            Ok(mut q) => q.next(),
            Err(poisoned) => poisoned.into_inner().next(),
        };
        let Some((c, chunk)) = next else { break };
        serial(c * per, chunk);
    };
    std::thread::scope(|s| {
        for _ in 1..t {
            let _ = std::thread::Builder::new().spawn_scoped(s, &work);
        }
        work();
    });
}

/// A drive as a dict of `JointDrive` fields.
pub fn drive_dict<'py>(py: Python<'py>, d: &JointDrive<f64>) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("rotor_inertia", d.rotor_inertia)?;
    out.set_item("motor_damping", d.motor_damping)?;
    out.set_item("gear_ratio", d.gear_ratio)?;
    out.set_item("torque_constant", d.torque_constant)?;
    out.set_item("stiffness", d.stiffness)?;
    out.set_item("torsion_damping", d.torsion_damping)?;
    out.set_item("link_inertia", d.link_inertia)?;
    out.set_item("link_damping", d.link_damping)?;
    out.set_item("current_limit", d.current_limit)?;
    Ok(out)
}

impl Arm {
    fn build(urdf: String, urdf_name: String, drive: String, drive_name: String) -> PyResult<Self> {
        let model = ArmModel::from_strs(&urdf, &urdf_name, &drive, &drive_name).map_err(sim_err)?;
        let chain = link_chain(&model).map_err(sim_err)?;
        Ok(Arm {
            model,
            chain,
            sources: [urdf, urdf_name, drive, drive_name],
        })
    }
}

#[pymethods]
impl Arm {
    /// The bundled 3-DOF arm (`urdf/arm3.urdf` + `urdf/arm3.drive.toml`).
    #[staticmethod]
    fn default() -> PyResult<Self> {
        Self::build(
            BUNDLED_URDF.to_string(),
            "urdf/arm3.urdf".to_string(),
            BUNDLED_DRIVE.to_string(),
            "urdf/arm3.drive.toml".to_string(),
        )
    }

    /// Loads a URDF and its drive file (default: the URDF's path with `.urdf` replaced by
    /// `.drive.toml`).
    #[staticmethod]
    #[pyo3(signature = (path, drive_path = None))]
    fn from_urdf(path: PathBuf, drive_path: Option<PathBuf>) -> PyResult<Self> {
        let drive_path = drive_path.unwrap_or_else(|| {
            let stem = path
                .file_stem()
                .map(|s| s.to_string_lossy().to_string())
                .unwrap_or_default();
            path.with_file_name(format!("{stem}.drive.toml"))
        });
        let read = |p: &PathBuf| {
            std::fs::read_to_string(p).map_err(|source| {
                sim_err(SimError::Io {
                    path: p.clone(),
                    source,
                })
            })
        };
        let urdf = read(&path)?;
        let drive = read(&drive_path)?;
        Self::build(
            urdf,
            path.display().to_string(),
            drive,
            drive_path.display().to_string(),
        )
    }

    /// Rebuilds an arm from its texts (used by pickle).
    #[staticmethod]
    fn _from_strs(
        urdf: String,
        urdf_name: String,
        drive: String,
        drive_name: String,
    ) -> PyResult<Self> {
        Self::build(urdf, urdf_name, drive, drive_name)
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let f = py.get_type::<Arm>().getattr("_from_strs")?;
        let s = &slf.get().sources;
        PyTuple::new(
            py,
            [
                f,
                PyTuple::new(py, [&s[0], &s[1], &s[2], &s[3]])?.into_any(),
            ],
        )
    }

    fn __repr__(&self) -> String {
        format!(
            "Arm(name={:?}, joints={:?}, urdf={:?})",
            self.model.name,
            self.joint_names(),
            self.sources[1]
        )
    }

    /// Robot name in the URDF.
    #[getter]
    fn name(&self) -> String {
        self.model.name.clone()
    }

    /// Number of joints (3).
    #[getter]
    fn n_joints(&self) -> usize {
        NJ
    }

    /// Joint names, base out.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.model.joints.iter().map(|j| j.name.clone()).collect()
    }

    /// The core's drive parameters per joint (dicts of `JointDrive` fields).
    #[getter]
    fn drives<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        self.model
            .joint_drives()
            .iter()
            .map(|d| drive_dict(py, d))
            .collect()
    }

    /// `H(q)`: joint-space inertia matrix, kg·m², shape (3, 3); for `q` of shape (N, 3),
    /// shape (N, 3, 3). Written into `out` (and `out` returned) when given.
    #[pyo3(signature = (q, *, out = None))]
    fn mass_matrix<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        match states::<NJ>("q", q)? {
            States::One(q) => mat_result(py, &self.chain.mass_matrix(&q), out),
            States::Many(q) => batch(
                py,
                &self.chain,
                [("q", &q)],
                out,
                &[q.rows, NJ, NJ],
                |c, [q]| mat_row_major(&c.mass_matrix(q)),
            ),
        }
    }

    /// `c(q)`: gravity torque, N·m, shape (3,); for `q` of shape (N, 3), shape (N, 3).
    /// Written into `out` (and `out` returned) when given.
    #[pyo3(signature = (q, *, out = None))]
    fn gravity<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        match states::<NJ>("q", q)? {
            States::One(q) => vec_result(py, &self.chain.gravity_torque(&q), out),
            States::Many(q) => batch(
                py,
                &self.chain,
                [("q", &q)],
                out,
                &[q.rows, NJ],
                |c, [q]| c.gravity_torque(q).into(),
            ),
        }
    }

    /// `b(q, qd)`: Coriolis and centrifugal torque, N·m, shape (3,); for `q`, `qd` of
    /// shape (N, 3), shape (N, 3). Written into `out` (and `out` returned) when given.
    #[pyo3(signature = (q, qd, *, out = None))]
    fn bias<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let q = states::<NJ>("q", q)?;
        let qd = like(&q, "qd", qd)?;
        match (q, qd) {
            (States::One(q), States::One(qd)) => vec_result(py, &self.chain.bias(&q, &qd), out),
            (States::Many(q), States::Many(qd)) => batch(
                py,
                &self.chain,
                [("q", &q), ("qd", &qd)],
                out,
                &[q.rows, NJ],
                |c, [q, qd]| c.bias(q, qd).into(),
            ),
            _ => Err(value_error("q and qd: one state and a batch")),
        }
    }

    /// `H(q) qdd + b(q, qd) + c(q)`, N·m, shape (3,) (no viscous or Coulomb friction); for
    /// `q`, `qd`, `qdd` of shape (N, 3), shape (N, 3). Written into `out` (and `out`
    /// returned) when given.
    #[pyo3(signature = (q, qd, qdd, *, out = None))]
    fn inverse_dynamics<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        qdd: &Bound<'py, PyAny>,
        out: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let q = states::<NJ>("q", q)?;
        let qd = like(&q, "qd", qd)?;
        let qdd = like(&q, "qdd", qdd)?;
        match (q, qd, qdd) {
            (States::One(q), States::One(qd), States::One(qdd)) => {
                vec_result(py, &self.chain.inverse_dynamics(&q, &qd, &qdd), out)
            }
            (States::Many(q), States::Many(qd), States::Many(qdd)) => batch(
                py,
                &self.chain,
                [("q", &q), ("qd", &qd), ("qdd", &qdd)],
                out,
                &[q.rows, NJ],
                |c, [q, qd, qdd]| c.inverse_dynamics(q, qd, qdd).into(),
            ),
            _ => Err(value_error("q, qd and qdd: one state and a batch")),
        }
    }
}
