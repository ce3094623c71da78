//! Construction-time f64 arithmetic of f32 values, reproduced bit for bit with integer
//! operations, so that an f32 target (the Cortex-M4F has no f64 instructions) links no
//! f64 soft-float for it.
//!
//! A few constructors compute a constant in f64 from f32 parameters and round it to f32
//! (`SpeedLoop::new`'s `1 / (R_g K_T)` and `I_max R_g K_T`, `EstimateBias::new`'s sample
//! counts). These functions return the same bits as those f64 expressions for every
//! positive finite input (the callers' inputs are validated so): the exact value is
//! formed in integers, rounded to 53 bits as f64 rounds it (nearest, ties to even), and
//! then to f32 as the cast does. Tested against the f64 expressions on the host.

/// A positive finite f32 as `m 2^e` with `m` in `[2^23, 2^24)` (subnormals normalised).
fn split(x: f32) -> (u64, i32) {
    let bits = x.to_bits();
    let exp = ((bits >> 23) & 0xff) as i32;
    let frac = u64::from(bits & 0x7f_ffff);
    if exp == 0 {
        // subnormal: frac 2^-149, frac's top bit moved to bit 23
        let shift = frac.leading_zeros().saturating_sub(40);
        (frac << shift, -149 - shift as i32)
    } else {
        (frac | 1 << 23, exp - 150)
    }
}

/// `a b` for `a`, `b` below 2^32: one 32 x 32 -> 64-bit multiply (a u64 x u64 product
/// is three).
fn wide(a: u64, b: u64) -> u64 {
    u64::from(a as u32) * u64::from(b as u32)
}

/// `m 2^e` (plus a fraction of `m`'s last unit if `sticky`) rounded to `bits`
/// significant bits, to nearest, ties to even: `(m', e')` with `m'` in
/// `[2^(bits-1), 2^bits)`. `m > 0`, `bits < 64`; `m` has more than `bits` bits where
/// `sticky`. In u64 (u128 shifts cost kilobytes on a 32-bit core) and out of line.
#[inline(never)]
fn round_to(m: u64, e: i32, sticky: bool, bits: u32) -> (u64, i32) {
    let len = 64 - m.leading_zeros();
    if len <= bits {
        let shift = bits - len;
        return (m << shift, e - shift as i32);
    }
    let drop = len - bits;
    let kept = m >> drop;
    let rest = m & ((1u64 << drop) - 1);
    let half = 1u64 << (drop - 1);
    let up = rest > half || (rest == half && (sticky || kept & 1 == 1));
    let e = e + drop as i32;
    if !up {
        (kept, e)
    } else if kept + 1 == 1u64 << bits {
        (1u64 << (bits - 1), e + 1)
    } else {
        (kept + 1, e)
    }
}

/// The exact `m 2^e` (plus a fraction of the last unit if `sticky`; `m` of more than 53
/// bits then) rounded to f64 and the f64 cast to f32: to nearest, ties to even at each
/// step, subnormal or infinite where the f32 range ends (the f64 range holds every
/// value formed here from f32 inputs).
#[inline(never)]
fn to_f32(m: u64, e: i32, sticky: bool) -> f32 {
    let (m, e) = round_to(m, e, sticky, 53);
    let exponent = e + 52; // of the leading bit
    if exponent >= -126 {
        let (m24, e24) = round_to(m, e, false, 24);
        let exponent = e24 + 23;
        if exponent > 127 {
            return f32::INFINITY;
        }
        f32::from_bits((((exponent + 127) as u32) << 23) | (m24 as u32 & 0x7f_ffff))
    } else {
        // subnormal: the last unit is 2^-149
        let drop = (-149 - e) as u32; // > 29
        if drop > 54 {
            return 0.0; // below half the smallest subnormal
        }
        let kept = m >> drop;
        let rest = m & ((1u64 << drop) - 1);
        let half = 1u64 << (drop - 1);
        let up = rest > half || (rest == half && kept & 1 == 1);
        f32::from_bits((kept + u64::from(up)) as u32)
    }
}

/// `q = floor(n 2^k / d)` and whether the division left a remainder (`n / d < 8`,
/// `0 < d < 2^61`, `q < 2^64`): restoring division, one quotient bit per step (no u64
/// division routine linked).
#[inline(never)]
fn divide(n: u64, k: u32, d: u64) -> (u64, bool) {
    let (mut q, mut r) = (0u64, n);
    for _ in 0..7 {
        (q, r) = quotient_bit(q, r, d);
    }
    for _ in 0..k {
        (q, r) = quotient_bit(q << 1, r << 1, d);
    }
    (q, r != 0)
}

/// One step of [`divide`]: `r >= d` takes `d` off `r` and adds one to `q` (the
/// integer part, below 8, in seven such steps). Out of line: the call keeps the
/// compiler from unrolling the loops (about 0.3 KB).
#[inline(never)]
fn quotient_bit(q: u64, r: u64, d: u64) -> (u64, u64) {
    if r >= d {
        (q + 1, r - d)
    } else {
        (q, r)
    }
}

/// `((a as f64 * b as f64) * c as f64) as f32`, for positive finite `a`, `b`, `c`
/// (`a b` is exact in f64).
pub(crate) fn product3(a: f32, b: f32, c: f32) -> f32 {
    let ((ma, ea), (mb, eb), (mc, ec)) = (split(a), split(b), split(c));
    let p = ma * mb; // in [2^46, 2^48)
                     // p mc = hi 2^24 + lo in [2^69, 2^72): its top 64 bits exactly, the last 8 sticky
    let (hi, lo) = (wide(p >> 24, mc), wide(p & 0xff_ffff, mc));
    let top = (hi << 16) + (lo >> 8);
    to_f32(top, ea + eb + ec + 8, lo & 0xff != 0)
}

/// `(1.0 / (a as f64 * b as f64)) as f32`, for positive finite `a`, `b`.
pub(crate) fn recip_product(a: f32, b: f32) -> f32 {
    let ((ma, ea), (mb, eb)) = (split(a), split(b));
    let p = ma * mb; // in [2^46, 2^48)
                     // 2^104 / p in (2^56, 2^58]: more than 53 bits, the rest in the sticky bit
    let (q, rest) = divide(1, 104, p);
    to_f32(q, -104 - ea - eb, rest)
}

/// `(scale as f64 * x as f64 / y as f64 + 0.5) as u32` (saturating, as the cast), for
/// positive finite `x`, `y` and `scale` 0.5 or 3.0 (`scale x` is exact in f64): a
/// count of samples, `x / y` rounded half up.
pub(crate) fn half_up_count(scale: Scale, x: f32, y: f32) -> u32 {
    let ((mx, ex), (my, ey)) = (split(x), split(y));
    let (n, en) = match scale {
        Scale::Half => (mx, ex - 1),
        Scale::Three => (3 * mx, ex),
    };
    // n / my > 2^-1: 2^56 n / my has more than 55 bits, below 2^59
    let (q, rest) = divide(n, 56, my);
    let (m, e) = round_to(q, en - ey - 56, rest, 53);
    // the f64 quotient is m 2^e, m in [2^52, 2^53)
    if e + 52 >= 32 {
        return u32::MAX; // at least 2^32: the cast saturates
    }
    if e + 53 <= -2 {
        return 0; // below 1/4: plus 0.5 stays below 1
    }
    // e in [-54, -21]: + 0.5 is 2^(-1-e) units, below 2^54; then rounded as f64
    let sum = m + (1u64 << (-1 - e) as u32);
    let (s, es) = round_to(sum, e, false, 53);
    let whole = s >> (-es) as u32; // es < 0: the sum is below 2^33
    u32::try_from(whole).unwrap_or(u32::MAX)
}

/// The exact factor of [`half_up_count`].
#[derive(Clone, Copy, Debug)]
pub(crate) enum Scale {
    /// 0.5
    Half,
    /// 3.0
    Three,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Positive finite f32 values over the whole range, subnormals and values near the
    /// ends included (xorshift, fixed seed).
    fn values(n: usize, seed: u64) -> impl Iterator<Item = f32> {
        let mut s = seed;
        (0..n).map(move |_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let bits = (s as u32) & 0x7fff_ffff;
            let x = f32::from_bits(bits);
            if x.is_finite() && x > 0.0 {
                x
            } else {
                f32::from_bits(1 + (s >> 40) as u32 % 0x7f7f_ffff)
            }
        })
    }

    /// Values near typical parameters (exponents near zero), where ties occur.
    fn near_one(n: usize, seed: u64) -> impl Iterator<Item = f32> {
        values(n, seed).map(|x| {
            let bits = x.to_bits();
            f32::from_bits((bits & 0x807f_ffff) | ((118 + (bits >> 23) % 20) << 23))
        })
    }

    #[test]
    fn product3_is_the_f64_expression() {
        let mut cases = 0;
        for (i, ((a, b), c)) in values(200_000, 1)
            .zip(values(200_000, 2))
            .zip(near_one(200_000, 3))
            .enumerate()
        {
            let (a, b) = if i % 2 == 0 { (a, b) } else { (a, c) };
            let want = ((a as f64 * b as f64) * c as f64) as f32;
            assert_eq!(
                product3(a, b, c).to_bits(),
                want.to_bits(),
                "{a:e} {b:e} {c:e}"
            );
            cases += 1;
        }
        for (a, (b, c)) in near_one(200_000, 4).zip(near_one(200_000, 5).zip(near_one(200_000, 6)))
        {
            let want = ((a as f64 * b as f64) * c as f64) as f32;
            assert_eq!(
                product3(a, b, c).to_bits(),
                want.to_bits(),
                "{a:e} {b:e} {c:e}"
            );
        }
        assert_eq!(product3(10.0, 100.0, 0.5), 500.0);
        assert!(cases > 0);
    }

    #[test]
    fn recip_product_is_the_f64_expression() {
        for (a, b) in values(200_000, 7).zip(values(200_000, 8)) {
            let want = (1.0 / (a as f64 * b as f64)) as f32;
            assert_eq!(recip_product(a, b).to_bits(), want.to_bits(), "{a:e} {b:e}");
        }
        for (a, b) in near_one(200_000, 9).zip(near_one(200_000, 10)) {
            let want = (1.0 / (a as f64 * b as f64)) as f32;
            assert_eq!(recip_product(a, b).to_bits(), want.to_bits(), "{a:e} {b:e}");
        }
        assert_eq!(recip_product(100.0, 0.5), 0.02);
    }

    #[test]
    fn half_up_count_is_the_f64_expression() {
        let check = |x: f32, y: f32| {
            let x64 = x as f64;
            let y64 = y as f64;
            assert_eq!(
                half_up_count(Scale::Three, x, y),
                (3.0 * x64 / y64 + 0.5) as u32,
                "3 {x:e} {y:e}"
            );
            assert_eq!(
                half_up_count(Scale::Half, x, y),
                (0.5 * x64 / y64 + 0.5) as u32,
                "0.5 {x:e} {y:e}"
            );
        };
        for (x, y) in values(100_000, 11).zip(values(100_000, 12)) {
            check(x, y);
        }
        for (x, y) in near_one(200_000, 13).zip(near_one(200_000, 14)) {
            check(x, y);
        }
        // counts near the half-way points and the u32 limit
        for (k, y) in near_one(200_000, 15).enumerate() {
            let n = (k % 5000) as f32 + 0.5;
            for x in [n * y / 3.0, n * y * 2.0] {
                for x in [
                    f32::from_bits(x.to_bits() - 1),
                    x,
                    f32::from_bits(x.to_bits() + 1),
                ] {
                    if x.is_finite() && x > 0.0 {
                        check(x, y);
                    }
                }
            }
            let big = y * 1.431_655_7e9;
            if big.is_finite() && big > 0.0 {
                check(big, y);
                check(f32::from_bits(big.to_bits() + 1), y);
            }
        }
        assert_eq!(half_up_count(Scale::Three, 0.5, 1e-3), 1500);
        assert_eq!(half_up_count(Scale::Half, 0.5, 1e-3), 250);
    }
}
