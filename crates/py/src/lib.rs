//! # softtouch-py
//!
//! The Rust half of the Python package `softtouch` (module `softtouch._softtouch`, built by
//! maturin from `python/`). The pure-Python layer in `python/src/softtouch/__init__.py` wraps
//! these functions; use that. Every function validates its input and reports bad input as
//! `ValueError`/`TypeError` with the Rust error's message; simulations run with the GIL
//! released.

use pyo3::prelude::*;

mod arm;
mod controller;
mod convert;
mod design;
mod log;
mod parallel;
mod sim;

/// The Rust extension of softtouch (use the `softtouch` package, not this module).
#[pymodule]
fn _softtouch(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("BUNDLED_URDF", softtouch_sim::model::BUNDLED_URDF)?;
    m.add("BUNDLED_DRIVE", softtouch_sim::model::BUNDLED_DRIVE)?;
    m.add("TOUCH_JOINT", softtouch_sim::environment::PAPER_JOINT)?;
    m.add_class::<arm::Arm>()?;
    m.add_class::<controller::Controller>()?;
    m.add_function(wrap_pyfunction!(sim::config_from_dict, m)?)?;
    m.add_function(wrap_pyfunction!(sim::config_from_toml, m)?)?;
    m.add_function(wrap_pyfunction!(sim::config_to_dict, m)?)?;
    m.add_function(wrap_pyfunction!(sim::paper_config, m)?)?;
    m.add_function(wrap_pyfunction!(sim::run, m)?)?;
    m.add_function(wrap_pyfunction!(sim::sweep, m)?)?;
    m.add_function(wrap_pyfunction!(sim::cancel_running, m)?)?;
    m.add_function(wrap_pyfunction!(sim::identify, m)?)?;
    m.add("MAX_RESULT_BYTES", sim::MAX_RESULT_BYTES)?;
    m.add("LIVE_ADDR", softtouch_viz::live::DEFAULT_ADDR)?;
    m.add("RECORD_FIELDS", sim::record_fields(m.py())?)?;
    m.add(
        "RESULT_BYTES_PER_STEP",
        softtouch_sim::schema::bytes_per_record(),
    )?;
    m.add_function(wrap_pyfunction!(log::read_mcap, m)?)?;
    m.add_function(wrap_pyfunction!(design::analyze_force_loop, m)?)?;
    m.add_function(wrap_pyfunction!(design::design_force_gains, m)?)?;
    Ok(())
}
