//! The one error type of the core: small, `Copy`, with `Display`.

use core::fmt;

use crate::Real;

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

/// `value < bound`, exactly, for a bound given in f64 and a value of the core's scalar
/// type: in `T` (no f64 arithmetic on an f32 target). `bound` rounded to `T` is `b`; when
/// the rounding went down, the `T` values below `bound` are those up to `b` included
/// (none lies between `b` and `bound`), otherwise those below `b`. For `T = f64`, `b` is
/// `bound`. Inlined so that the rounding test on the constant bound folds away.
#[inline(always)]
fn below<T: Real>(value: T, bound: f64) -> bool {
    let b = T::of(bound);
    if b.to_f64() < bound {
        value <= b
    } else {
        value < b
    }
}

/// `value > bound`, exactly (as [`below`]).
#[inline(always)]
fn above<T: Real>(value: T, bound: f64) -> bool {
    let b = T::of(bound);
    if b.to_f64() > bound {
        value >= b
    } else {
        value > b
    }
}

/// Checks that `value` is finite and inside `[min, max]` (`min`, `max`: constants; the
/// comparisons are exact, in `T`: the same result as in f64).
#[inline(always)]
pub(crate) fn check_range<T: Real>(
    value: T,
    min: f64,
    max: f64,
    name: &'static str,
) -> Result<(), Error> {
    if !value.is_finite() {
        Err(Error::NonFinite(name))
    } else if below(value, min) || above(value, max) {
        Err(Error::OutOfRange(name))
    } else {
        Ok(())
    }
}

/// Checks that `value` is finite and strictly positive (in `T`).
#[inline(always)]
pub(crate) fn check_positive<T: Real>(value: T, name: &'static str) -> Result<(), Error> {
    if !value.is_finite() {
        Err(Error::NonFinite(name))
    } else if value <= T::zero() {
        Err(Error::OutOfRange(name))
    } else {
        Ok(())
    }
}

/// Checks that `value` is finite and not negative (in `T`).
#[inline(always)]
pub(crate) fn check_non_negative<T: Real>(value: T, name: &'static str) -> Result<(), Error> {
    check_range(value, 0.0, f64::INFINITY, name)
}
