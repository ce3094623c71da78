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

#[cfg(test)]
mod tests {
    extern crate std;

    use super::*;

    /// The f32 checks give the f64 checks' result for the f32 value, at and around every
    /// bound the core uses, and on special values.
    #[test]
    fn f32_checks_are_the_f64_checks() {
        let bounds = [
            0.0,
            1e-6,
            1e-3,
            0.1,
            1.0,
            10.0,
            100.0,
            1e3,
            1e4,
            1e5,
            1e6,
            1e40,
            -1e40,
            f64::MIN_POSITIVE,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        let mut values = values_near(&bounds);
        values.sort_by(|a, b| a.total_cmp(b));
        for &lo in &bounds {
            for &hi in &bounds {
                for &v in &values {
                    assert_eq!(
                        check_range(v, lo, hi, "x"),
                        check_range(f64::from(v), lo, hi, "x"),
                        "{v:e} in [{lo:e}, {hi:e}]"
                    );
                }
            }
        }
        for &v in &values {
            assert_eq!(check_positive(v, "x"), check_positive(f64::from(v), "x"));
            assert_eq!(
                check_non_negative(v, "x"),
                check_non_negative(f64::from(v), "x")
            );
        }
    }

    /// Every f32 within 3 ulp of each bound rounded to f32 (both signs), the zeros,
    /// infinities, NaN, the largest and smallest values.
    fn values_near(bounds: &[f64]) -> std::vec::Vec<f32> {
        let mut out = std::vec![0.0f32, -0.0, f32::INFINITY, f32::NEG_INFINITY, f32::NAN];
        out.extend([f32::MAX, f32::MIN, f32::MIN_POSITIVE, f32::from_bits(1)]);
        for &b in bounds {
            let c = b as f32;
            if !c.is_finite() {
                continue;
            }
            for s in [c, -c] {
                for d in -3i32..=3 {
                    let bits = s.to_bits() as i64 + i64::from(d);
                    if (0..=u32::MAX as i64).contains(&bits) {
                        out.push(f32::from_bits(bits as u32));
                    }
                }
            }
        }
        out
    }
}
