//! The core's force-loop analysis and gain design (eq. 6-8) as dicts.

use pyo3::prelude::*;
use pyo3::types::{PyComplex, PyDict};
use softtouch_core::design::{self, ForceDesignSpec};

use crate::controller::{core_err, gains_from, parse_side};

/// Eq. 6-8 for stiffness `k_en` (N·m/rad, link side): a dict of `effective_stiffness`,
/// `natural_frequency`, `damping`, `poles` (two complex), `dominant_pole`, `settling_time`,
/// `overshoot`, `feedback_crossover`, `speed_margin`, `stable_with_speed_loop`.
#[pyfunction]
#[pyo3(signature = (k_en, *, gains = None, side = "motor", gear_ratio = 100.0, speed_bandwidth = 100.0))]
pub fn analyze_force_loop<'py>(
    py: Python<'py>,
    k_en: f64,
    gains: Option<&Bound<'py, PyDict>>,
    side: &str,
    gear_ratio: f64,
    speed_bandwidth: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let g = gains_from(gains)?;
    let a = design::analyze_force_loop(&g, k_en, parse_side(side)?, gear_ratio, speed_bandwidth)
        .map_err(core_err)?;
    let d = PyDict::new(py);
    d.set_item("effective_stiffness", a.effective_stiffness)?;
    d.set_item("natural_frequency", a.natural_frequency)?;
    d.set_item("damping", a.damping)?;
    d.set_item(
        "poles",
        a.poles
            .iter()
            .map(|p| PyComplex::from_doubles(py, p.re, p.im))
            .collect::<Vec<_>>(),
    )?;
    d.set_item("dominant_pole", a.dominant_pole)?;
    d.set_item("settling_time", a.settling_time)?;
    d.set_item("overshoot", a.overshoot)?;
    d.set_item("feedback_crossover", a.feedback_crossover)?;
    d.set_item("speed_margin", a.speed_margin)?;
    d.set_item("stable_with_speed_loop", a.stable_with_speed_loop)?;
    Ok(d)
}

/// The inverse of eq. 7-8: `K_fs2`, `K_fs3` for the settling time (s) and damping asked,
/// keeping `k_fsp1`, `k_fsd1`. Returns the four gains as a dict.
#[pyfunction]
#[pyo3(signature = (k_en, settling_time, damping, *, side = "motor", gear_ratio = 100.0,
    speed_bandwidth = 100.0, min_speed_margin = 3.0, k_fsp1 = 0.5, k_fsd1 = 0.005))]
#[allow(clippy::too_many_arguments)]
pub fn design_force_gains<'py>(
    py: Python<'py>,
    k_en: f64,
    settling_time: f64,
    damping: f64,
    side: &str,
    gear_ratio: f64,
    speed_bandwidth: f64,
    min_speed_margin: f64,
    k_fsp1: f64,
    k_fsd1: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let spec = ForceDesignSpec {
        k_en,
        settling_time,
        damping,
        side: parse_side(side)?,
        gear_ratio,
        speed_bandwidth,
        min_speed_margin,
        k_fsp1,
        k_fsd1,
    };
    let g = design::design_force_gains(&spec).map_err(core_err)?;
    let d = PyDict::new(py);
    d.set_item("k_fsp1", g.k_fsp1)?;
    d.set_item("k_fsd1", g.k_fsd1)?;
    d.set_item("k_fs2", g.k_fs2)?;
    d.set_item("k_fs3", g.k_fs3)?;
    Ok(d)
}
