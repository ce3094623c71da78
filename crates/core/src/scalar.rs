//! The scalar type: `f32` on a motor-drive MCU, `f64` in simulation.
//!
//! [`Real`] is nalgebra's `RealField` plus two conversions used only at construction
//! time and a fast `sin_cos` for the hot path (libm's `sinf` computes in f64 and costs
//! about 1,200 instructions on a Cortex-M4F; this one is a short polynomial).
//!
//! # Error bound of [`Real::sin_cos_fast`]
//! Range reduction by a two-part (Cody-Waite) pi/2, then minimax polynomials on
//! [-pi/4, pi/4] (fdlibm's kernels for f64, Cephes' for f32). Measured against the
//! standard library over |x| <= 100 rad (test `trig_error_bound`):
//! f64 absolute error <= 4e-16, f32 absolute error <= 3e-7 (a few ulp of 1.0).
//! The bound holds for |x| <= 1e4 rad (f64) and |x| <= 1e3 rad (f32); beyond that the
//! reduction loses digits. Joint angles never get there. A non-finite input gives a
//! non-finite output (callers guard their inputs).

use nalgebra::RealField;

/// Scalar type of the core: `f32` or `f64`.
pub trait Real: RealField + Copy + Default + core::fmt::Debug {
    /// Converts a construction-time constant (never used in the control step).
    fn of(x: f64) -> Self;
    /// Converts back to f64 (for validation and logging).
    fn to_f64(self) -> f64;
    /// `(sin x, cos x)` without libm; see the module docs for the error bound.
    fn sin_cos_fast(self) -> (Self, Self);
}

/// `T` is narrower than f64 (f32: 2.2e-308 rounds to zero in it), for the few
/// construction-time computations that reproduce an f64 result without f64 arithmetic
/// on an f32 target. A constant: the branch it selects folds away.
#[inline(always)]
pub(crate) fn narrower_than_f64<T: Real>() -> bool {
    T::of(f64::MIN_POSITIVE) == T::zero()
}

/// `x` as f32, for `T` = f32 (`narrower_than_f64`): the identity, no conversion code.
#[inline(always)]
pub(crate) fn as_f32<T: Real>(x: T) -> f32 {
    x.to_f64() as f32
}

impl Real for f64 {
    #[inline]
    fn of(x: f64) -> Self {
        x
    }
    #[inline]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline]
    fn sin_cos_fast(self) -> (f64, f64) {
        const TWO_OVER_PI: f64 = core::f64::consts::FRAC_2_PI;
        // fdlibm pio2_1 / pio2_1t: pi/2 = HI + LO with HI exact in 33 bits.
        const PIO2_HI: f64 = 1.570_796_326_734_125_6;
        const PIO2_LO: f64 = 6.077_100_506_506_192e-11;
        let y = self * TWO_OVER_PI;
        let k = (if y >= 0.0 { y + 0.5 } else { y - 0.5 }) as i32;
        let kf = k as f64;
        let r = (self - kf * PIO2_HI) - kf * PIO2_LO;
        let z = r * r;
        // fdlibm __kernel_sin / __kernel_cos coefficients.
        let s = r + r
            * z
            * (-1.666_666_666_666_663_2e-1
                + z * (8.333_333_333_322_49e-3
                    + z * (-1.984_126_982_985_795e-4
                        + z * (2.755_731_370_707_006_8e-6
                            + z * (-2.505_076_025_340_686_3e-8 + z * 1.589_690_995_211_55e-10)))));
        let c = 1.0 - 0.5 * z
            + z * z
                * (4.166_666_666_666_66e-2
                    + z * (-1.388_888_888_887_411e-3
                        + z * (2.480_158_728_947_673e-5
                            + z * (-2.755_731_435_139_066_3e-7
                                + z * (2.087_572_321_298_175e-9
                                    + z * -1.135_964_755_778_819_5e-11)))));
        quadrant_select(k, s, c)
    }
}

impl Real for f32 {
    #[inline]
    fn of(x: f64) -> Self {
        x as f32
    }
    #[inline]
    fn to_f64(self) -> f64 {
        self as f64
    }
    #[inline]
    fn sin_cos_fast(self) -> (f32, f32) {
        const TWO_OVER_PI: f32 = core::f32::consts::FRAC_2_PI;
        // Cephes' three-part pi/2 (the first two parts have few bits, so k * part is exact).
        const PIO2_A: f32 = 1.570_312_5;
        const PIO2_B: f32 = 4.837_513e-4;
        const PIO2_C: f32 = 7.549_79e-8;
        let y = self * TWO_OVER_PI;
        let k = (if y >= 0.0 { y + 0.5 } else { y - 0.5 }) as i32;
        let kf = k as f32;
        let r = ((self - kf * PIO2_A) - kf * PIO2_B) - kf * PIO2_C;
        let z = r * r;
        // Cephes sinf / cosf kernels on [-pi/4, pi/4].
        let s = ((-1.951_529_6e-4 * z + 8.332_161e-3) * z - 1.666_665_5e-1) * z * r + r;
        let c =
            ((2.443_315_7e-5 * z - 1.388_731_6e-3) * z + 4.166_664_6e-2) * z * z - 0.5 * z + 1.0;
        quadrant(k, s, c)
    }
}

/// [`quadrant`] as selects, without a branch, so that a loop over several arguments (the
/// batched dynamics' lanes) can be vectorised; the same results. f64 only: on the
/// Cortex-M4F (f32) the selects cost about 30 instructions more per 3-DOF step than the
/// `match`.
#[inline]
fn quadrant_select(k: i32, s: f64, c: f64) -> (f64, f64) {
    // k & 3 = 0: (s, c), 1: (c, -s), 2: (-s, -c), 3: (-c, s).
    let (s, c) = if k & 1 != 0 { (c, s) } else { (s, c) };
    let s = if k & 2 != 0 { -s } else { s };
    let c = if (k ^ (k >> 1)) & 1 != 0 { -c } else { c };
    (s, c)
}

/// Maps the kernel results back to the quadrant `k mod 4`.
#[inline]
fn quadrant<T: core::ops::Neg<Output = T>>(k: i32, s: T, c: T) -> (T, T) {
    match k & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::Real;

    #[test]
    fn trig_error_bound() {
        let (mut e64, mut e32) = (0.0f64, 0.0f64);
        let n = 400_000;
        for i in 0..=n {
            let x = -100.0 + 200.0 * (i as f64) / (n as f64);
            let (s, c) = x.sin_cos_fast();
            e64 = e64.max((s - x.sin()).abs()).max((c - x.cos()).abs());
            let xf = x as f32;
            let (s, c) = xf.sin_cos_fast();
            let xr = xf as f64; // compare at the f32 argument actually used
            e32 = e32
                .max((s as f64 - xr.sin()).abs())
                .max((c as f64 - xr.cos()).abs());
        }
        std::println!("max error f64 {e64:e}, f32 {e32:e}");
        assert!(e64 <= 4e-16, "f64 error {e64:e}");
        assert!(e32 <= 3e-7, "f32 error {e32:e}");
    }

    #[test]
    fn trig_quadrant_edges() {
        for k in -8..=8 {
            let x = k as f64 * core::f64::consts::FRAC_PI_4;
            let (s, c) = x.sin_cos_fast();
            assert!(
                (s - x.sin()).abs() < 1e-15 && (c - x.cos()).abs() < 1e-15,
                "x = {x}"
            );
        }
        assert!(f64::NAN.sin_cos_fast().0.is_nan());
    }
}
