//! The one error type of the core: small, `Copy`, with `Display`.

use core::fmt;

/// Why a configuration, a model or a design was rejected.
///
/// Every constructor in the core validates its input into this enum, so a bad
/// parameter is reported once, at construction, and never reaches the control step.
/// The `&'static str` names the offending field (for example `"drive.k_s"`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Error {
    /// A parameter is NaN or infinite.
    NonFinite(&'static str),
    /// A parameter is outside its physical or documented range.
    OutOfRange(&'static str),
    /// The requested design has no stable (or no well-conditioned) solution.
    Unstable(&'static str),
}

impl Error {
    /// The name of the offending parameter or design step.
    pub fn field(&self) -> &'static str {
        match self {
            Error::NonFinite(f) | Error::OutOfRange(f) | Error::Unstable(f) => f,
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::NonFinite(name) => write!(f, "{name} is not finite"),
            Error::OutOfRange(name) => write!(f, "{name} is out of range"),
            Error::Unstable(name) => write!(f, "{name}: no stable design for these parameters"),
        }
    }
}

impl core::error::Error for Error {}

/// Checks that `value` is finite and inside `[min, max]`.
pub(crate) fn check_range(value: f64, min: f64, max: f64, name: &'static str) -> Result<(), Error> {
    if !value.is_finite() {
        Err(Error::NonFinite(name))
    } else if value < min || value > max {
        Err(Error::OutOfRange(name))
    } else {
        Ok(())
    }
}

/// Checks that `value` is finite and strictly positive.
pub(crate) fn check_positive(value: f64, name: &'static str) -> Result<(), Error> {
    if !value.is_finite() {
        Err(Error::NonFinite(name))
    } else if value <= 0.0 {
        Err(Error::OutOfRange(name))
    } else {
        Ok(())
    }
}

/// Checks that `value` is finite and not negative.
pub(crate) fn check_non_negative(value: f64, name: &'static str) -> Result<(), Error> {
    check_range(value, 0.0, f64::INFINITY, name)
}
