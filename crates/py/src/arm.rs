//! `Arm`: an arm model (URDF + drive file) and the core's rigid-body link dynamics.

use std::path::PathBuf;

use nalgebra::{SMatrix, SVector};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use softtouch_core::dynamics::Lanes;
use softtouch_core::{JointDrive, LinkChain};
use softtouch_sim::model::{BUNDLED_DRIVE, BUNDLED_URDF};
use softtouch_sim::{controller::link_chain, ArmModel, SimError, NJ};

use crate::convert::{
    new_out, out_array, shape_str, states, value_error, OutF64, Rows, States, StridedF64,
};
use crate::parallel::for_rows;
use crate::sim::sim_err;

/// An arm model: kinematics, masses, friction and drives from a URDF and its drive file,
/// with the core's rigid-body link dynamics (RNEA/CRBA; no rotor inertia).
#[pyclass(module = "softtouch._softtouch", frozen)]
pub struct Arm {
    pub model: ArmModel,
    pub chain: LinkChain<f64, NJ>,
    sources: [String; 4],
}

/// A batched call of at least this many states is shared with the helper threads (one per
/// further core, [`crate::parallel`]); smaller ones run on the calling thread alone.
///
/// 512: with the work per state at 60-90 ns (4 states per SIMD pass), handing 256 states to
/// a helper cost more than it saved (`python/bench/bench_dynamics.py`, idle machine: 0.099
/// µs per state at 256 states on 2 threads, 0.087 at 128 on 1; 0.058 at 1,000 on 2).
pub const PARALLEL_MIN_ROWS: usize = 512;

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
            let (a, w) = new_out(py, shape);
            w.write(0, data);
            Ok(a)
        }
        Some(o) => {
            out_array(o, shape)?.write(0, data);
            Ok(o.clone())
        }
    }
}

/// `name`'s states, required to be of the same kind as `first` (one state, or a batch of
/// as many rows).
fn like<'py>(first: &States<NJ>, name: &str, obj: &Bound<'py, PyAny>) -> PyResult<States<NJ>> {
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

/// States computed at once in a batched call: one per lane of [`Lanes`] (SIMD).
pub const LANES: usize = 4;

/// The value type of the batched calls: [`LANES`] states.
type L4 = Lanes<f64, LANES>;

/// The maths of one batched call, [`LANES`] states at once: `K` inputs of `NJ` joints,
/// `W` values out per state (the core's `*_lanes` calls).
trait Kernel<const K: usize, const W: usize> {
    fn run(chain: &LinkChain<f64, NJ>, x: &[[L4; NJ]; K]) -> [L4; W];
}

/// `inverse_dynamics(q, qd, qdd)`.
struct InverseDynamics;
impl Kernel<3, NJ> for InverseDynamics {
    #[inline(always)]
    fn run(c: &LinkChain<f64, NJ>, [q, qd, qdd]: &[[L4; NJ]; 3]) -> [L4; NJ] {
        c.inverse_dynamics_lanes(q, qd, qdd)
    }
}

/// `bias(q, qd)`.
struct Bias;
impl Kernel<2, NJ> for Bias {
    #[inline(always)]
    fn run(c: &LinkChain<f64, NJ>, [q, qd]: &[[L4; NJ]; 2]) -> [L4; NJ] {
        c.bias_lanes(q, qd)
    }
}

/// `gravity(q)`.
struct Gravity;
impl Kernel<1, NJ> for Gravity {
    #[inline(always)]
    fn run(c: &LinkChain<f64, NJ>, [q]: &[[L4; NJ]; 1]) -> [L4; NJ] {
        c.gravity_torque_lanes(q)
    }
}

/// `mass_matrix(q)`, row-major.
struct MassMatrix;
impl Kernel<1, { NJ * NJ }> for MassMatrix {
    #[inline(always)]
    fn run(c: &LinkChain<f64, NJ>, [q]: &[[L4; NJ]; 1]) -> [L4; NJ * NJ] {
        let h = c.mass_matrix_lanes(q);
        let mut out = [h[0][0]; NJ * NJ];
        for (k, x) in out.iter_mut().enumerate() {
            *x = h[k / NJ][k % NJ];
        }
        out
    }
}

/// Group `g` of a batch: states `g * LANES ..` of `views` (`rows` states each; past the
/// end, the last state again) through `Kn`, results of the states that exist into `w`.
#[inline(always)]
fn group<Kn: Kernel<K, W>, const K: usize, const W: usize>(
    chain: &LinkChain<f64, NJ>,
    views: &[StridedF64; K],
    w: &OutF64,
    rows: usize,
    g: usize,
) {
    let first = g * LANES;
    // Joint j of the state in lane k.
    let mut x = [[Lanes([0.0; LANES]); NJ]; K];
    for (xm, v) in x.iter_mut().zip(views) {
        for k in 0..LANES {
            let i = (first + k).min(rows - 1);
            for (j, xj) in xm.iter_mut().enumerate() {
                xj.0[k] = v.at(i, j);
            }
        }
    }
    let res = Kn::run(chain, &x);
    for k in 0..LANES.min(rows - first) {
        let mut vals = [0.0; W];
        for (j, v) in vals.iter_mut().enumerate() {
            *v = res[j].0[k];
        }
        w.write((first + k) * W, &vals);
    }
}

/// [`group`] compiled for AVX2 (4 states per instruction instead of SSE2's 2; the same
/// IEEE operations, so the same values).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn group_avx2<Kn: Kernel<K, W>, const K: usize, const W: usize>(
    chain: &LinkChain<f64, NJ>,
    views: &[StridedF64; K],
    w: &OutF64,
    rows: usize,
    g: usize,
) {
    group::<Kn, K, W>(chain, views, w, rows, g)
}

/// Whether this CPU runs [`group_avx2`].
fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Runs `Kn` on every state of a batch (`inputs`, each `(rows, NJ)`) into a result of
/// `shape` (`(rows, ...)`, `W` values per state): a new array, or `out` (returned), which
/// must not overlap the inputs. [`LANES`] states at a time; a last group of fewer states
/// is padded with copies of the batch's last state, whose results are not written. Every
/// input is checked finite first (`out` is untouched on error); the loop runs with the
/// GIL released, shared with the helper threads for large batches.
fn batch<'py, Kn: Kernel<K, W>, const K: usize, const W: usize>(
    py: Python<'py>,
    chain: &LinkChain<f64, NJ>,
    inputs: [(&str, &Rows); K],
    out: Option<&Bound<'py, PyAny>>,
    shape: &[usize],
) -> PyResult<Bound<'py, PyAny>> {
    let rows = shape[0];
    let names: [&str; K] = inputs.map(|(n, _)| n);
    let views: [StridedF64; K] = inputs.map(|(_, r)| r.view());
    if inputs.iter().any(|(_, r)| r.rows != rows) {
        return Err(value_error("batched inputs of inconsistent sizes"));
    }
    let given = match out {
        Some(o) => {
            let w = out_array(o, shape)?;
            if let Some((name, _)) = inputs.iter().find(|(_, r)| r.overlaps::<NJ>(w.span())) {
                return Err(value_error(format!(
                    "out must be a writeable C-contiguous float64 numpy array of shape {}, \
                     got an array that shares memory with an input ({name})",
                    shape_str(shape)
                )));
            }
            Some((o.clone(), w))
        }
        None => None,
    };
    let chain = *chain;
    let check = py.detach(|| {
        names
            .iter()
            .zip(views.iter())
            .find_map(|(name, v)| v.first_non_finite::<NJ>(name))
    });
    if let Some(msg) = check {
        return Err(value_error(msg));
    }
    let (result, w) = match given {
        Some(g) => g,
        None => new_out(py, shape),
    };
    if rows == 0 {
        return Ok(result);
    }
    let groups = rows.div_ceil(LANES);
    let avx2 = has_avx2();
    py.detach(|| {
        // Shared from PARALLEL_MIN_ROWS states on (`for_rows` counts groups).
        let min_groups = if rows >= PARALLEL_MIN_ROWS {
            0
        } else {
            usize::MAX
        };
        for_rows(groups, min_groups, &|g| {
            #[cfg(target_arch = "x86_64")]
            if avx2 {
                // SAFETY: this CPU has AVX2 (`has_avx2`).
                unsafe { group_avx2::<Kn, K, W>(&chain, &views, &w, rows, g) };
                return;
            }
            let _ = avx2;
            group::<Kn, K, W>(&chain, &views, &w, rows, g)
        })
    });
    Ok(result)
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

    /// A batched call of at least this many states is shared with one helper thread per
    /// further core.
    #[classattr]
    const PARALLEL_MIN_ROWS: usize = self::PARALLEL_MIN_ROWS;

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
            States::Many(q) => {
                batch::<MassMatrix, _, _>(py, &self.chain, [("q", &q)], out, &[q.rows, NJ, NJ])
            }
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
            States::Many(q) => {
                batch::<Gravity, _, _>(py, &self.chain, [("q", &q)], out, &[q.rows, NJ])
            }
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
            (States::Many(q), States::Many(qd)) => batch::<Bias, _, _>(
                py,
                &self.chain,
                [("q", &q), ("qd", &qd)],
                out,
                &[q.rows, NJ],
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
            (States::Many(q), States::Many(qd), States::Many(qdd)) => {
                batch::<InverseDynamics, _, _>(
                    py,
                    &self.chain,
                    [("q", &q), ("qd", &qd), ("qdd", &qdd)],
                    out,
                    &[q.rows, NJ],
                )
            }
            _ => Err(value_error("q, qd and qdd: one state and a batch")),
        }
    }
}
