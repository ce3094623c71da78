//! `Arm`: an arm model (URDF + drive file) and the core's rigid-body link dynamics.

use std::path::PathBuf;

use nalgebra::SVector;
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use softtouch_core::{JointDrive, LinkChain};
use softtouch_sim::model::{BUNDLED_DRIVE, BUNDLED_URDF};
use softtouch_sim::{controller::link_chain, ArmModel, SimError, NJ};

use crate::convert::vector;
use crate::sim::sim_err;

/// An arm model: kinematics, masses, friction and drives from a URDF and its drive file,
/// with the core's rigid-body link dynamics (RNEA/CRBA; no rotor inertia).
#[pyclass(module = "softtouch._softtouch", frozen)]
pub struct Arm {
    pub model: ArmModel,
    pub chain: LinkChain<f64, NJ>,
    sources: [String; 4],
}

fn vec_out<'py>(py: Python<'py>, v: SVector<f64, NJ>) -> Bound<'py, PyArray1<f64>> {
    Array1::from(v.iter().copied().collect::<Vec<_>>()).into_pyarray(py)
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

    /// `H(q)`: joint-space inertia matrix, kg·m², shape (3, 3).
    fn mass_matrix<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let q = vector::<NJ>("q", q)?;
        let h = self.chain.mass_matrix(&q);
        let a = Array2::from_shape_fn((NJ, NJ), |(i, j)| h[(i, j)]);
        Ok(a.into_pyarray(py))
    }

    /// `c(q)`: gravity torque, N·m, shape (3,).
    fn gravity<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = vector::<NJ>("q", q)?;
        Ok(vec_out(py, self.chain.gravity_torque(&q)))
    }

    /// `b(q, qd)`: Coriolis and centrifugal torque, N·m, shape (3,).
    fn bias<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = vector::<NJ>("q", q)?;
        let qd = vector::<NJ>("qd", qd)?;
        Ok(vec_out(py, self.chain.bias(&q, &qd)))
    }

    /// `H(q) qdd + b(q, qd) + c(q)`, N·m, shape (3,) (no viscous or Coulomb friction).
    fn inverse_dynamics<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        qdd: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = vector::<NJ>("q", q)?;
        let qd = vector::<NJ>("qd", qd)?;
        let qdd = vector::<NJ>("qdd", qdd)?;
        Ok(vec_out(py, self.chain.inverse_dynamics(&q, &qd, &qdd)))
    }
}
