//! The crate's error type.

use std::path::PathBuf;

/// Why a model, an environment or a simulation could not be built.
///
/// File errors name the file; value errors name the file (or option) and the field.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's reason.
        source: std::io::Error,
    },
    /// The URDF is not well-formed or not a URDF.
    #[error("cannot parse URDF {file}: {message}")]
    Urdf {
        /// The file (or `<bundled>`).
        file: String,
        /// The parser's message.
        message: String,
    },
    /// The drive file is not valid TOML or does not have the expected layout.
    #[error("cannot parse drive file {file}: {message}")]
    Toml {
        /// The file (or `<bundled>`).
        file: String,
        /// The parser's message (with the line and the key).
        message: String,
    },
    /// A scenario file is not valid TOML or has an unknown or mistyped field.
    #[error("cannot parse scenario file {file}: {message}")]
    Scenario {
        /// The file (or `<string>`).
        file: String,
        /// The parser's message (with the key).
        message: String,
    },
    /// Something the model needs is absent (a joint, a link, a table, a collision sphere).
    #[error("{file}: missing {what}")]
    Missing {
        /// The file that should contain it.
        file: String,
        /// What is missing, e.g. `joints.joint2` or `link "tool_tip" collision sphere`.
        what: String,
    },
    /// A value is present but not acceptable (not finite, out of range, inconsistent).
    #[error("{file}: {field}: {reason}")]
    BadValue {
        /// The file, or `SimOptions`/`EnvironmentConfig` for run-time options.
        file: String,
        /// The field, e.g. `joints.joint3.stiffness`.
        field: String,
        /// Why it was rejected, with the value.
        reason: String,
    },
}

impl SimError {
    pub(crate) fn bad(file: &str, field: impl Into<String>, reason: impl Into<String>) -> Self {
        SimError::BadValue {
            file: file.to_string(),
            field: field.into(),
            reason: reason.into(),
        }
    }
}

/// Checks that `v` is finite and `> 0`.
pub(crate) fn positive(file: &str, field: &str, v: f64) -> Result<f64, SimError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(SimError::bad(
            file,
            field,
            format!("must be finite and > 0 (got {v})"),
        ))
    }
}

/// Checks that `v` is finite and `>= 0`.
pub(crate) fn non_negative(file: &str, field: &str, v: f64) -> Result<f64, SimError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(SimError::bad(
            file,
            field,
            format!("must be finite and >= 0 (got {v})"),
        ))
    }
}

/// Checks that `v` is finite.
pub(crate) fn finite(file: &str, field: &str, v: f64) -> Result<f64, SimError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(SimError::bad(
            file,
            field,
            format!("must be finite (got {v})"),
        ))
    }
}
