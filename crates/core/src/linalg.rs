//! Construction-time linear algebra in f64: matrix exponential, pole placement.
//!
//! Nothing here runs in the control step. Designs are always computed in f64 and
//! then cast to the controller's scalar, so an f32 controller gets f64-accurate gains.

use nalgebra::{SMatrix, SVector};

/// `exp(A)` by scaling and squaring with a 14-term Taylor series.
pub(crate) fn expm<const N: usize>(a: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    let norm = a.iter().fold(0.0f64, |m, v| m.max(v.abs())) * N as f64;
    let mut squarings = 0u32;
    let mut scale = 1.0;
    while norm * scale > 0.5 && squarings < 60 {
        scale *= 0.5;
        squarings += 1;
    }
    let x = a * scale;
    let mut term = SMatrix::<f64, N, N>::identity();
    let mut sum = term;
    for k in 1..=14 {
        term = term * x / k as f64;
        sum += term;
    }
    for _ in 0..squarings {
        sum = sum * sum;
    }
    sum
}

/// `A^-1` by Gauss-Jordan elimination with partial pivoting; `None` if a pivot is zero
/// or not finite (singular or non-finite `A`).
///
/// Replaces nalgebra's `try_inverse`, whose LU path for `N > 4` keeps two
/// index-out-of-bounds panics that the optimiser cannot remove (the pivot row is a
/// run-time value), so a firmware that constructs a controller would not link with
/// `panic-never`. Here every index is a `0..N` loop variable, and the pivot is moved
/// into place by swapping as it is found.
pub(crate) fn try_inverse<const N: usize>(a: &SMatrix<f64, N, N>) -> Option<SMatrix<f64, N, N>> {
    let mut m = *a;
    let mut inv = SMatrix::<f64, N, N>::identity();
    for k in 0..N {
        for r in k + 1..N {
            if m[(r, k)].abs() > m[(k, k)].abs() {
                m.swap_rows(r, k);
                inv.swap_rows(r, k);
            }
        }
        let pivot = m[(k, k)];
        if !(pivot.is_finite() && pivot != 0.0) {
            return None;
        }
        let scale = 1.0 / pivot;
        for c in 0..N {
            m[(k, c)] *= scale;
            inv[(k, c)] *= scale;
        }
        for r in 0..N {
            if r != k {
                let f = m[(r, k)];
                if f != 0.0 {
                    for c in 0..N {
                        m[(r, c)] -= f * m[(k, c)];
                        inv[(r, c)] -= f * inv[(k, c)];
                    }
                }
            }
        }
    }
    if inv.iter().all(|v| v.is_finite()) {
        Some(inv)
    } else {
        None
    }
}

/// Zero-order-hold discretisation of `dx/dt = A x + B u` (5 states) over `dt`:
/// returns `(A_d, B_d)` with `A_d = exp(A dt)`, `B_d = ∫_0^dt exp(A s) ds B`, from
/// Van Loan's block exponential `exp([[A, B], [0, 0]] dt) = [[A_d, B_d], [0, 1]]`.
pub(crate) fn discretize5(
    a: &SMatrix<f64, 5, 5>,
    b: &SVector<f64, 5>,
    dt: f64,
) -> (SMatrix<f64, 5, 5>, SVector<f64, 5>) {
    let mut aug = SMatrix::<f64, 6, 6>::zeros();
    aug.fixed_view_mut::<5, 5>(0, 0).copy_from(&(a * dt));
    aug.fixed_view_mut::<5, 1>(0, 5).copy_from(&(b * dt));
    let e = expm(&aug);
    (
        e.fixed_view::<5, 5>(0, 0).into_owned(),
        e.fixed_view::<5, 1>(0, 5).into_owned(),
    )
}

/// Coefficients of `prod (s - r_i)` for real roots, highest power first, leading 1:
/// returns `c` with `s^N + c[0] s^(N-1) + ... + c[N-1]`.
pub(crate) fn poly_from_real_roots<const N: usize>(roots: &[f64; N]) -> [f64; N] {
    // p holds coefficients of the monic polynomial built so far, constant last.
    let mut p = [0.0f64; N];
    for (deg, &r) in roots.iter().enumerate() {
        // multiply by (s - r): new_c[j] = c[j] - r * c[j-1]
        let mut i = deg + 1;
        while i > 0 {
            let prev = if i >= 2 { p[i - 2] } else { 1.0 };
            p[i - 1] -= r * prev;
            i -= 1;
        }
    }
    p
}

/// Evaluates the monic polynomial with coefficients `c` (as above) at the matrix `m`.
pub(crate) fn poly_of_matrix<const N: usize>(
    c: &[f64; N],
    m: &SMatrix<f64, N, N>,
) -> SMatrix<f64, N, N> {
    // Horner: ((M + c0 I) M + c1 I) M + ...
    let id = SMatrix::<f64, N, N>::identity();
    let mut acc = *m + id * c[0];
    for ci in c.iter().skip(1) {
        acc = acc * m + id * *ci;
    }
    acc
}

/// Ackermann's formula for single-input state feedback `u = -K x`: the gain that puts
/// the eigenvalues of `A - B K` at the roots of the monic polynomial `c`.
/// `None` if `(A, B)` is not controllable (numerically).
pub(crate) fn ackermann<const N: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SVector<f64, N>,
    c: &[f64; N],
) -> Option<SVector<f64, N>> {
    let mut ctrb = SMatrix::<f64, N, N>::zeros();
    let mut col = *b;
    for j in 0..N {
        ctrb.set_column(j, &col);
        col = a * col;
    }
    let inv = try_inverse(&ctrb)?;
    let mut e_last = SVector::<f64, N>::zeros();
    e_last[N - 1] = 1.0;
    // K = e_n^T C^-1 phi(A)
    let k_row = e_last.transpose() * inv * poly_of_matrix(c, a);
    let k = k_row.transpose();
    if k.iter().all(|v| v.is_finite()) {
        Some(k)
    } else {
        None
    }
}

/// Characteristic polynomial of `m` by Faddeev-LeVerrier (coefficients as above).
#[cfg(test)]
pub(crate) fn char_poly<const N: usize>(m: &SMatrix<f64, N, N>) -> [f64; N] {
    let id = SMatrix::<f64, N, N>::identity();
    let mut c = [0.0f64; N];
    let mut mk = SMatrix::<f64, N, N>::zeros();
    let mut ck = 1.0;
    for k in 1..=N {
        mk = m * mk + id * ck;
        ck = -(m * mk).trace() / k as f64;
        c[k - 1] = ck;
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, Vector2};

    #[test]
    fn try_inverse_matches_nalgebra_and_rejects_singular() {
        let a = SMatrix::<f64, 5, 5>::from_fn(|i, j| {
            if i == j {
                0.1
            } else {
                ((i * 7 + j * 3) % 5) as f64 - 2.0
            }
        });
        let ours = try_inverse(&a).unwrap();
        assert!((ours * a - SMatrix::<f64, 5, 5>::identity()).amax() < 1e-12);
        assert!((ours - a.try_inverse().unwrap()).amax() < 1e-10 * ours.amax());
        let mut s = a;
        s.set_column(2, &SVector::<f64, 5>::zeros());
        assert!(try_inverse(&s).is_none());
        assert!(try_inverse(&(a * f64::NAN)).is_none());
    }

    #[test]
    fn expm_of_rotation_generator() {
        let w = 0.7;
        let a = Matrix2::new(0.0, -w, w, 0.0);
        let e = expm(&a);
        assert!((e[(0, 0)] - libm_cos(w)).abs() < 1e-14);
        assert!((e[(1, 0)] - libm_sin(w)).abs() < 1e-14);
    }

    fn libm_sin(x: f64) -> f64 {
        crate::Real::sin_cos_fast(x).0
    }
    fn libm_cos(x: f64) -> f64 {
        crate::Real::sin_cos_fast(x).1
    }

    #[test]
    fn discretize_double_integrator() {
        // Chain of integrators: x1' = x2, x2' = u (other states idle).
        let mut a = SMatrix::<f64, 5, 5>::zeros();
        a[(0, 1)] = 1.0;
        let mut b = SVector::<f64, 5>::zeros();
        b[1] = 1.0;
        let (ad, bd) = discretize5(&a, &b, 0.1);
        assert!((ad[(0, 1)] - 0.1).abs() < 1e-15);
        assert!((bd[0] - 0.005).abs() < 1e-15 && (bd[1] - 0.1).abs() < 1e-15);
    }

    #[test]
    fn ackermann_places_poles() {
        let a = Matrix2::new(0.0, 1.0, -4.0, -0.1);
        let b = Vector2::new(0.0, 2.0);
        let c = poly_from_real_roots(&[-3.0, -5.0]);
        assert_eq!(c, [8.0, 15.0]);
        let k = ackermann(&a, &b, &c).unwrap();
        let cl = a - b * k.transpose();
        let got = char_poly(&cl);
        assert!(
            (got[0] - 8.0).abs() < 1e-12 && (got[1] - 15.0).abs() < 1e-12,
            "{got:?}"
        );
    }
}
