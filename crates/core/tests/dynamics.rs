//! Tests of the rigid-body dynamics (`softtouch_core::dynamics`) against independent
//! references: closed-form equations, forward kinematics written here with nalgebra's own
//! rotations, finite differences of the energy, and Christoffel symbols.

use nalgebra::{
    Cholesky, Matrix3, Rotation3, SMatrix, SVector, SymmetricEigen, Unit, Vector2, Vector3,
};
use softtouch_core::dynamics::{
    DecoupledJoints, Lanes, Link, LinkChain, LinkTerms, ManipulatorModel,
};
use softtouch_core::Error;

// ---------------------------------------------------------------------------------------
// Helpers

/// Seeded 64-bit LCG (Knuth's MMIX constants), top 53 bits as a uniform in [0, 1).
struct Lcg(u64);

impl Lcg {
    fn unit(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
    fn vector<const N: usize>(&mut self, lo: f64, hi: f64) -> SVector<f64, N> {
        SVector::from_fn(|_, _| self.uniform(lo, hi))
    }
}

/// Elementary rotations with std trigonometry (independent of the crate).
fn rx(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}
fn ry(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}
fn rz(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}
fn rpy(r: f64, p: f64, y: f64) -> Matrix3<f64> {
    rz(y) * ry(p) * rx(r)
}

/// A physically valid, non-diagonal inertia: principal moments rotated by rpy.
fn inertia(principal: [f64; 3], orient: [f64; 3]) -> Matrix3<f64> {
    let r = rpy(orient[0], orient[1], orient[2]);
    r * Matrix3::from_diagonal(&Vector3::from(principal)) * r.transpose()
}

const G: f64 = 9.81;

/// 3-DOF spatial arm: yaw, pitch, and a pitch about a tilted axis, with offsets,
/// origin rotations and non-diagonal inertias.
fn arm3_links() -> [Link<f64>; 3] {
    [
        Link {
            origin_rotation: Matrix3::identity(),
            origin_translation: Vector3::new(0.0, 0.0, 0.1),
            axis: Vector3::z(),
            mass: 4.0,
            com: Vector3::new(0.01, -0.02, 0.12),
            inertia: inertia([0.05, 0.06, 0.03], [0.3, -0.2, 0.5]),
            coulomb: 1.5,
        },
        Link {
            origin_rotation: rpy(0.1, 0.0, 0.2),
            origin_translation: Vector3::new(0.03, 0.02, 0.25),
            axis: Vector3::y(),
            mass: 2.5,
            com: Vector3::new(0.2, 0.01, -0.015),
            inertia: inertia([0.004, 0.035, 0.033], [-0.1, 0.25, 0.05]),
            coulomb: 1.0,
        },
        Link {
            origin_rotation: rpy(0.0, 0.3, 0.0),
            origin_translation: Vector3::new(0.4, -0.01, 0.02),
            axis: Vector3::new(0.0, 0.8, 0.6),
            mass: 1.2,
            com: Vector3::new(0.15, 0.0, 0.02),
            inertia: inertia([0.002, 0.012, 0.0115], [0.2, 0.1, -0.3]),
            coulomb: 0.5,
        },
    ]
}

fn arm3() -> LinkChain<f64, 3> {
    LinkChain::new(arm3_links(), Vector3::new(0.0, 0.0, -G), 0.05).unwrap()
}

/// Parameters of the 2-link planar arm (vertical x-y plane, joints about z,
/// gravity along -y).
#[derive(Clone, Copy)]
struct Planar {
    m1: f64,
    m2: f64,
    l1: f64,
    lc1: f64,
    lc2: f64,
    i1: f64,
    i2: f64,
}

const PLANAR: Planar = Planar {
    m1: 2.0,
    m2: 1.3,
    l1: 0.5,
    lc1: 0.22,
    lc2: 0.31,
    i1: 0.04,
    i2: 0.02,
};

fn planar2(p: Planar) -> LinkChain<f64, 2> {
    let link = |t: Vector3<f64>, m: f64, lc: f64, izz: f64| Link {
        origin_rotation: Matrix3::identity(),
        origin_translation: t,
        axis: Vector3::z(),
        mass: m,
        com: Vector3::new(lc, 0.0, 0.0),
        // A rod along x: small Ixx, Iyy = Izz.
        inertia: Matrix3::from_diagonal(&Vector3::new(0.1 * izz, izz, izz)),
        coulomb: 0.3,
    };
    LinkChain::new(
        [
            link(Vector3::zeros(), p.m1, p.lc1, p.i1),
            link(Vector3::new(p.l1, 0.0, 0.0), p.m2, p.lc2, p.i2),
        ],
        Vector3::new(0.0, -G, 0.0),
        0.05,
    )
    .unwrap()
}

/// Closed-form M(q), C(q, qd) qd and g(q) of the planar arm (Spong's expressions).
fn planar_closed_form(
    p: Planar,
    q: &SVector<f64, 2>,
    qd: &SVector<f64, 2>,
) -> (SMatrix<f64, 2, 2>, SVector<f64, 2>, SVector<f64, 2>) {
    let (s2, c2) = q[1].sin_cos();
    let c1 = q[0].cos();
    let c12 = (q[0] + q[1]).cos();
    let h11 = p.m1 * p.lc1 * p.lc1
        + p.i1
        + p.m2 * (p.l1 * p.l1 + p.lc2 * p.lc2 + 2.0 * p.l1 * p.lc2 * c2)
        + p.i2;
    let h12 = p.m2 * (p.lc2 * p.lc2 + p.l1 * p.lc2 * c2) + p.i2;
    let h22 = p.m2 * p.lc2 * p.lc2 + p.i2;
    let h = -p.m2 * p.l1 * p.lc2 * s2;
    let m = SMatrix::<f64, 2, 2>::new(h11, h12, h12, h22);
    let cqd = Vector2::<f64>::new(
        h * (2.0 * qd[0] * qd[1] + qd[1] * qd[1]),
        -h * qd[0] * qd[0],
    );
    let g = Vector2::<f64>::new(
        (p.m1 * p.lc1 + p.m2 * p.l1) * G * c1 + p.m2 * p.lc2 * G * c12,
        p.m2 * p.lc2 * G * c12,
    );
    (m, cqd, g)
}

/// Forward kinematics written independently of the crate (nalgebra axis-angle):
/// world orientation and origin of every link frame.
fn fk<const N: usize>(
    links: &[Link<f64>; N],
    q: &SVector<f64, N>,
) -> [(Matrix3<f64>, Vector3<f64>); N] {
    let mut out = [(Matrix3::identity(), Vector3::zeros()); N];
    let mut r = Matrix3::identity();
    let mut o = Vector3::zeros();
    for i in 0..N {
        let l = &links[i];
        o += r * l.origin_translation;
        let joint = Rotation3::from_axis_angle(&Unit::new_normalize(l.axis), q[i]);
        r = r * l.origin_rotation * joint.into_inner();
        out[i] = (r, o);
    }
    out
}

/// Potential energy `-Σ m g·p_com` (J).
fn potential<const N: usize>(chain: &LinkChain<f64, N>, q: &SVector<f64, N>) -> f64 {
    let frames = fk(chain.links(), q);
    let mut v = 0.0;
    for ((r, o), l) in frames.iter().zip(chain.links()) {
        v -= l.mass * chain.gravity().dot(&(o + r * l.com));
    }
    v
}

/// Kinetic energy (J) from finite-difference link velocities along `qd`.
fn kinetic<const N: usize>(
    chain: &LinkChain<f64, N>,
    q: &SVector<f64, N>,
    qd: &SVector<f64, N>,
) -> f64 {
    let h = 1e-6;
    let fp = fk(chain.links(), &(q + qd * h));
    let fm = fk(chain.links(), &(q - qd * h));
    let mut t = 0.0;
    for i in 0..N {
        let l = &chain.links()[i];
        let (rp, op) = fp[i];
        let (rm, om) = fm[i];
        let v = ((op + rp * l.com) - (om + rm * l.com)) / (2.0 * h);
        // Rp Rmᵀ = exp([ω] 2h) to second order: ω from the skew part.
        let s = rp * rm.transpose();
        let w = Vector3::new(
            s[(2, 1)] - s[(1, 2)],
            s[(0, 2)] - s[(2, 0)],
            s[(1, 0)] - s[(0, 1)],
        ) / (4.0 * h);
        let r = (rp + rm) * 0.5;
        let i_world = r * l.inertia * r.transpose();
        t += 0.5 * l.mass * v.norm_squared() + 0.5 * w.dot(&(i_world * w));
    }
    t
}

fn max_abs<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> f64 {
    m.amax()
}

/// Normwise relative difference `|a - b|_max / max(|b|_max, floor)`.
fn rel<const R: usize, const C: usize>(
    a: &SMatrix<f64, R, C>,
    b: &SMatrix<f64, R, C>,
    floor: f64,
) -> f64 {
    (a - b).amax() / b.amax().max(floor)
}

fn unit<const N: usize>(j: usize) -> SVector<f64, N> {
    SVector::from_fn(|i, _| if i == j { 1.0 } else { 0.0 })
}

// ---------------------------------------------------------------------------------------
// Mass matrix

/// `eig` gives (min, max) eigenvalue (SymmetricEigen needs a concrete dimension).
fn check_spd<const N: usize>(
    chain: &LinkChain<f64, N>,
    rng: &mut Lcg,
    states: usize,
    eig: impl Fn(SMatrix<f64, N, N>) -> (f64, f64),
) -> f64 {
    let mut min_ratio = f64::INFINITY;
    for _ in 0..states {
        let q = rng.vector::<N>(-4.0, 4.0);
        let h = chain.mass_matrix(&q);
        let asym = max_abs(&(h - h.transpose()));
        assert!(asym <= 1e-15 * max_abs(&h), "asymmetry {asym:e} at {q:?}");
        assert!(Cholesky::new(h).is_some(), "not positive definite at {q:?}");
        let (lo, hi) = eig(h);
        let ratio = lo / hi;
        assert!(ratio > 1e-6, "eigenvalues {lo:e} {hi:e} at {q:?}");
        min_ratio = min_ratio.min(ratio);
    }
    min_ratio
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    let mut rng = Lcg(1);
    let r3 = check_spd(&arm3(), &mut rng, 2000, |h| {
        let e = SymmetricEigen::new(h).eigenvalues;
        (e.min(), e.max())
    });
    let r2 = check_spd(&planar2(PLANAR), &mut rng, 2000, |h| {
        let e = SymmetricEigen::new(h).eigenvalues;
        (e.min(), e.max())
    });
    println!("min eigenvalue ratio: arm3 {r3:.3e}, planar2 {r2:.3e}");
}

#[test]
fn crba_matches_rnea_columns() {
    let mut rng = Lcg(2);
    let chain = arm3();
    let zero_g = LinkChain::new(*chain.links(), Vector3::zeros(), 0.05).unwrap();
    let mut worst = 0.0f64;
    for _ in 0..500 {
        let q = rng.vector::<3>(-4.0, 4.0);
        let h = chain.mass_matrix(&q);
        let z = SVector::zeros();
        for j in 0..3 {
            // Gravity off, qd = 0, qdd = e_j: column j of H.
            let col = zero_g.inverse_dynamics(&q, &z, &unit(j));
            // Same with gravity on, minus c(q).
            let col_g = chain.inverse_dynamics(&q, &z, &unit(j)) - chain.gravity_torque(&q);
            let hj: SVector<f64, 3> = h.column(j).into();
            worst = worst.max(rel(&col, &hj, 1e-3));
            assert!(
                rel(&col, &hj, 1e-3) < 1e-12,
                "column {j}: {col:?} vs {hj:?}"
            );
            assert!(rel(&col_g, &hj, 1e-3) < 1e-12, "column {j} with gravity");
        }
    }
    println!("CRBA vs RNEA columns: max relative difference {worst:.2e}");
}

#[test]
fn mass_matrix_matches_kinetic_energy_from_kinematics() {
    let mut rng = Lcg(3);
    let chain = arm3();
    let mut worst = 0.0f64;
    for _ in 0..300 {
        let q = rng.vector::<3>(-4.0, 4.0);
        let qd = rng.vector::<3>(-3.0, 3.0);
        let t_model = 0.5 * qd.dot(&(chain.mass_matrix(&q) * qd));
        let t_ref = kinetic(&chain, &q, &qd);
        let e = (t_model - t_ref).abs() / t_ref.max(1e-6);
        worst = worst.max(e);
        assert!(e < 1e-7, "kinetic energy {t_model} vs {t_ref}");
    }
    println!("kinetic energy: max relative difference {worst:.2e}");
}

// ---------------------------------------------------------------------------------------
// RNEA

#[test]
fn rnea_matches_closed_form_planar_two_link() {
    let mut rng = Lcg(4);
    let chain = planar2(PLANAR);
    let mut worst = 0.0f64;
    for _ in 0..1000 {
        let q = rng.vector::<2>(-4.0, 4.0);
        let qd = rng.vector::<2>(-5.0, 5.0);
        let qdd = rng.vector::<2>(-20.0, 20.0);
        let (m, cqd, g) = planar_closed_form(PLANAR, &q, &qd);
        let tau_ref = m * qdd + cqd + g;
        let tau = chain.inverse_dynamics(&q, &qd, &qdd);
        let e = [
            rel(&tau, &tau_ref, 1.0),
            rel(&chain.mass_matrix(&q), &m, 1.0),
            rel(&chain.bias(&q, &qd), &cqd, 1.0),
            rel(&chain.gravity_torque(&q), &g, 1.0),
        ];
        for (k, ek) in e.iter().enumerate() {
            worst = worst.max(*ek);
            assert!(*ek < 1e-12, "term {k}: error {ek:e} at q {q:?} qd {qd:?}");
        }
    }
    println!("planar closed form: max relative difference {worst:.2e}");
}

/// Christoffel symbols of the first kind from central differences of H:
/// C_ij = Σ_k ½ (∂H_ij/∂q_k + ∂H_ik/∂q_j - ∂H_jk/∂q_i) qd_k; also returns Hdot.
fn christoffel<const N: usize>(
    chain: &LinkChain<f64, N>,
    q: &SVector<f64, N>,
    qd: &SVector<f64, N>,
) -> (SMatrix<f64, N, N>, SMatrix<f64, N, N>) {
    let h = 1e-5;
    let dh: [SMatrix<f64, N, N>; N] = core::array::from_fn(|k| {
        let e = unit::<N>(k) * h;
        (chain.mass_matrix(&(q + e)) - chain.mass_matrix(&(q - e))) / (2.0 * h)
    });
    let mut c = SMatrix::<f64, N, N>::zeros();
    let mut hdot = SMatrix::<f64, N, N>::zeros();
    for i in 0..N {
        for j in 0..N {
            for k in 0..N {
                c[(i, j)] += 0.5 * (dh[k][(i, j)] + dh[j][(i, k)] - dh[i][(j, k)]) * qd[k];
                hdot[(i, j)] += dh[k][(i, j)] * qd[k];
            }
        }
    }
    (c, hdot)
}

fn check_christoffel<const N: usize>(chain: &LinkChain<f64, N>, rng: &mut Lcg) -> f64 {
    let mut worst = 0.0f64;
    for _ in 0..300 {
        let q = rng.vector::<N>(-4.0, 4.0);
        let qd = rng.vector::<N>(-3.0, 3.0);
        let (c, hdot) = christoffel(chain, &q, &qd);
        let b = chain.bias(&q, &qd);
        let e = rel(&(c * qd), &b, 1e-2);
        worst = worst.max(e);
        assert!(e < 1e-7, "C qd {:?} vs bias {b:?}", c * qd);
        let n = hdot - c * 2.0;
        let sym = max_abs(&(n + n.transpose()));
        assert!(
            sym <= 1e-9 * max_abs(&hdot).max(1e-3),
            "Hdot - 2C not skew: {sym:e}"
        );
        // Power identity qdᵀ (Hdot - 2C) qd = 0 with the RNEA bias in place of C qd
        // (not implied by the construction of C).
        let p = qd.dot(&(hdot * qd)) - 2.0 * qd.dot(&b);
        assert!(
            p.abs() <= 1e-7 * qd.dot(&(hdot * qd)).abs().max(1e-2),
            "power {p:e}"
        );
    }
    worst
}

#[test]
fn coriolis_from_christoffel_matches_bias_and_is_skew() {
    let mut rng = Lcg(5);
    let w3 = check_christoffel(&arm3(), &mut rng);
    let w2 = check_christoffel(&planar2(PLANAR), &mut rng);
    println!("Christoffel C qd vs bias: max relative difference arm3 {w3:.2e}, planar2 {w2:.2e}");
}

#[test]
fn gravity_torque_is_gradient_of_potential() {
    let mut rng = Lcg(6);
    let chain = arm3();
    let h = 1e-6;
    let mut worst = 0.0f64;
    for _ in 0..500 {
        let q = rng.vector::<3>(-4.0, 4.0);
        let grad = SVector::<f64, 3>::from_fn(|k, _| {
            let e = unit::<3>(k) * h;
            (potential(&chain, &(q + e)) - potential(&chain, &(q - e))) / (2.0 * h)
        });
        let c = chain.gravity_torque(&q);
        let e = rel(&c, &grad, 1e-1);
        worst = worst.max(e);
        assert!(e < 1e-7, "c(q) {c:?} vs grad V {grad:?}");
    }
    println!("gravity vs potential gradient: max relative difference {worst:.2e}");
}

#[test]
fn gravity_torque_equals_inverse_dynamics_at_rest_exactly() {
    // gravity_torque leaves out the RNEA terms that vanish at rest: the same values as the
    // full RNEA with qd = qdd = 0, not merely close (f64 and f32, wide angles).
    let mut rng = Lcg(16);
    let c64 = arm3();
    let c32 = c64.cast::<f32>();
    let p2 = planar2(PLANAR);
    for _ in 0..2000 {
        let q = rng.vector::<3>(-10.0, 10.0);
        let z = SVector::<f64, 3>::zeros();
        assert_eq!(
            c64.gravity_torque(&q),
            c64.inverse_dynamics(&q, &z, &z),
            "q {q:?}"
        );
        let q32 = q.map(|x| x as f32);
        let z32 = SVector::<f32, 3>::zeros();
        assert_eq!(
            c32.gravity_torque(&q32),
            c32.inverse_dynamics(&q32, &z32, &z32)
        );
        let q2 = q.fixed_rows::<2>(0).into_owned();
        let z2 = SVector::<f64, 2>::zeros();
        assert_eq!(p2.gravity_torque(&q2), p2.inverse_dynamics(&q2, &z2, &z2));
    }
}

#[test]
fn f32_and_f64_agree() {
    let mut rng = Lcg(7);
    let c64 = arm3();
    let c32 = c64.cast::<f32>();
    let to64 = |v: &SVector<f32, 3>| v.map(|x| x as f64);
    let mut worst = [0.0f64; 5];
    for _ in 0..2000 {
        let q = rng.vector::<3>(-3.2, 3.2);
        let qd = rng.vector::<3>(-3.0, 3.0);
        let qdd = rng.vector::<3>(-10.0, 10.0);
        // Evaluate f64 at the f32-rounded state, so only the arithmetic differs.
        let (q, qd, qdd) = (
            q.map(|x| x as f32 as f64),
            qd.map(|x| x as f32 as f64),
            qdd.map(|x| x as f32 as f64),
        );
        let (q32, qd32, qdd32) = (q.cast::<f32>(), qd.cast::<f32>(), qdd.cast::<f32>());
        let e = [
            rel(
                &to64(&c32.inverse_dynamics(&q32, &qd32, &qdd32)),
                &c64.inverse_dynamics(&q, &qd, &qdd),
                1e-2,
            ),
            rel(
                &c32.mass_matrix(&q32).map(|x| x as f64),
                &c64.mass_matrix(&q),
                1e-3,
            ),
            rel(&to64(&c32.bias(&q32, &qd32)), &c64.bias(&q, &qd), 1e-2),
            rel(
                &to64(&c32.gravity_torque(&q32)),
                &c64.gravity_torque(&q),
                1e-2,
            ),
            rel(
                &to64(&c32.coulomb_friction(&qd32)),
                &c64.coulomb_friction(&qd),
                1e-2,
            ),
        ];
        for k in 0..5 {
            worst[k] = worst[k].max(e[k]);
            assert!(e[k] < 1e-4, "quantity {k}: relative error {:e}", e[k]);
        }
    }
    println!(
        "f32 vs f64 max relative error: tau {:.1e}, H {:.1e}, b {:.1e}, c {:.1e}, f {:.1e}",
        worst[0], worst[1], worst[2], worst[3], worst[4]
    );
}

// ---------------------------------------------------------------------------------------
// Construction

#[test]
fn rotation_from_rpy_matches_elementary_rotations() {
    let mut rng = Lcg(8);
    for _ in 0..1000 {
        let (r, p, y) = (
            rng.uniform(-3.2, 3.2),
            rng.uniform(-1.6, 1.6),
            rng.uniform(-3.2, 3.2),
        );
        let m = LinkChain::<f64, 1>::rotation_from_rpy(r, p, y);
        assert!(max_abs(&(m - rpy(r, p, y))) < 1e-14, "rpy {r} {p} {y}");
        let na = Rotation3::from_euler_angles(r, p, y).into_inner();
        assert!(max_abs(&(m - na)) < 1e-14);
        let m32 = LinkChain::<f32, 1>::rotation_from_rpy(r as f32, p as f32, y as f32);
        assert!(max_abs(&(m32.map(|x| x as f64) - rpy(r, p, y))) < 2e-6);
    }
    // Yaw 90°: x goes to y.
    let m = LinkChain::<f64, 1>::rotation_from_rpy(0.0, 0.0, core::f64::consts::FRAC_PI_2);
    assert!((m * Vector3::x() - Vector3::y()).amax() < 1e-15);
}

#[test]
fn bad_links_are_rejected_with_field_names() {
    type Mutation = fn(&mut Link<f64>);
    let cases: [(Mutation, Error); 16] = [
        (|l| l.mass = f64::NAN, Error::NonFinite("link.mass")),
        (|l| l.mass = -0.1, Error::OutOfRange("link.mass")),
        (|l| l.coulomb = -1.0, Error::OutOfRange("link.coulomb")),
        (
            |l| l.coulomb = f64::INFINITY,
            Error::NonFinite("link.coulomb"),
        ),
        (
            |l| l.axis = Vector3::new(0.0, 1.01, 0.0),
            Error::OutOfRange("link.axis"),
        ),
        (
            |l| l.axis = Vector3::zeros(),
            Error::OutOfRange("link.axis"),
        ),
        (|l| l.axis[2] = f64::NAN, Error::NonFinite("link.axis")),
        (|l| l.com[0] = f64::NAN, Error::NonFinite("link.com")),
        (
            |l| l.origin_translation[1] = f64::INFINITY,
            Error::NonFinite("link.origin_translation"),
        ),
        (
            |l| l.origin_rotation[(0, 0)] = f64::NAN,
            Error::NonFinite("link.origin_rotation"),
        ),
        (
            |l| l.origin_rotation *= 1.01,
            Error::OutOfRange("link.origin_rotation"),
        ),
        // A reflection is orthonormal but not a rotation.
        (
            |l| l.origin_rotation = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0)),
            Error::OutOfRange("link.origin_rotation"),
        ),
        (
            |l| l.inertia[(0, 1)] += 1e-3,
            Error::OutOfRange("link.inertia"),
        ),
        (
            |l| l.inertia = Matrix3::from_diagonal(&Vector3::new(0.01, 0.01, 0.03)),
            Error::OutOfRange("link.inertia"),
        ),
        (
            |l| l.inertia = Matrix3::from_diagonal(&Vector3::new(-0.01, 0.02, 0.02)),
            Error::OutOfRange("link.inertia"),
        ),
        (
            |l| l.inertia[(2, 2)] = f64::NAN,
            Error::NonFinite("link.inertia"),
        ),
    ];
    for (k, (mutate, expected)) in cases.iter().enumerate() {
        for which in 0..3 {
            let mut links = arm3_links();
            mutate(&mut links[which]);
            let r = LinkChain::new(links, Vector3::new(0.0, 0.0, -G), 0.05);
            assert_eq!(r.err(), Some(*expected), "case {k}, link {which}");
        }
    }
    // Diagonal satisfies the triangle inequality but off-diagonals make it indefinite.
    let mut links = arm3_links();
    links[1].inertia = Matrix3::new(0.02, 0.03, 0.0, 0.03, 0.02, 0.0, 0.0, 0.0, 0.02);
    assert_eq!(
        LinkChain::new(links, Vector3::zeros(), 0.05).err(),
        Some(Error::OutOfRange("link.inertia"))
    );
    // Diagonal and every 2x2 principal minor of tr(I)/2 - I are fine, its determinant is
    // negative: the principal moments violate the triangle inequality.
    let mut links = arm3_links();
    links[2].inertia = Matrix3::new(2.0, -0.9, -0.9, -0.9, 2.0, 0.9, -0.9, 0.9, 2.0) * 0.01;
    assert_eq!(
        LinkChain::new(links, Vector3::zeros(), 0.05).err(),
        Some(Error::OutOfRange("link.inertia"))
    );
    let g = Vector3::new(0.0, 0.0, -G);
    assert_eq!(
        LinkChain::new(arm3_links(), g, 0.0).err(),
        Some(Error::OutOfRange("chain.coulomb_speed"))
    );
    assert_eq!(
        LinkChain::new(arm3_links(), g, f64::NAN).err(),
        Some(Error::NonFinite("chain.coulomb_speed"))
    );
    assert_eq!(
        LinkChain::new(arm3_links(), Vector3::new(0.0, f64::NAN, 0.0), 0.05).err(),
        Some(Error::NonFinite("chain.gravity"))
    );
    // Boundary cases that must pass: point mass, thin rod, massless link, axis off by 5e-4
    // (normalised), rotation off by 1e-5 (re-orthonormalised).
    let mut links = arm3_links();
    links[0].inertia = Matrix3::zeros();
    links[1].inertia = Matrix3::from_diagonal(&Vector3::new(0.0, 0.02, 0.02));
    links[2].mass = 0.0;
    links[2].axis = Vector3::new(0.0, 0.8, 0.6) * 1.0005;
    links[1].origin_rotation *= 1.0 + 1e-5;
    let chain = LinkChain::new(links, g, 0.05).unwrap();
    assert!((chain.links()[2].axis.norm() - 1.0).abs() < 1e-15);
    let e = chain.links()[1].origin_rotation;
    assert!(max_abs(&(e.transpose() * e - Matrix3::identity())) < 1e-15);
}

#[test]
fn coulomb_smoothing_is_odd_continuous_and_saturates() {
    let chain = arm3();
    let vs = chain.coulomb_speed();
    let fc = Vector3::<f64>::new(1.5, 1.0, 0.5);
    let dj = DecoupledJoints::new(SVector::repeat(1.0), SVector::zeros(), fc, vs).unwrap();
    let mut rng = Lcg(9);
    for _ in 0..1000 {
        let v = rng.vector::<3>(-10.0, 10.0);
        let f = chain.coulomb_friction(&v);
        // Odd.
        assert_eq!(chain.coulomb_friction(&-v), -f);
        // Formula, bounded by f_c, same sign as v.
        for i in 0..3 {
            let expected = fc[i] * v[i] / (v[i].abs() + vs);
            assert!((f[i] - expected).abs() <= 1e-15 * fc[i]);
            assert!(f[i].abs() < fc[i] && f[i] * v[i] >= 0.0);
        }
        assert_eq!(ManipulatorModel::coulomb_friction(&dj, &v), f);
        assert_eq!(ManipulatorModel::coulomb_friction(&chain, &v), f);
    }
    // Continuous through zero: Lipschitz with slope f_c / v_s.
    let z = chain.coulomb_friction(&SVector::zeros());
    assert_eq!(z, SVector::<f64, 3>::zeros());
    for eps in [1e-12, 1e-9, 1e-6] {
        let f = chain.coulomb_friction(&SVector::repeat(eps));
        let fm = chain.coulomb_friction(&SVector::repeat(-eps));
        for i in 0..3 {
            assert!(f[i] > 0.0 && f[i] <= fc[i] * eps / vs && fm[i] == -f[i]);
        }
    }
    // Saturates: within 0.1 % of ±f_c at 1000 v_s.
    let f = chain.coulomb_friction(&SVector::repeat(1000.0 * vs));
    for i in 0..3 {
        assert!((f[i] - fc[i]).abs() <= 1e-3 * fc[i] && f[i] < fc[i]);
    }
}

#[test]
fn perturbed_scales_mass_and_friction() {
    let mut rng = Lcg(10);
    let chain = arm3();
    let p = chain.perturbed(1.3, 0.5).unwrap();
    for _ in 0..200 {
        let q = rng.vector::<3>(-4.0, 4.0);
        let qd = rng.vector::<3>(-3.0, 3.0);
        let qdd = rng.vector::<3>(-10.0, 10.0);
        // H, b, c are linear in the mass parameters; friction in f_c.
        let t = chain.inverse_dynamics(&q, &qd, &qdd) * 1.3;
        assert!(rel(&p.inverse_dynamics(&q, &qd, &qdd), &t, 1e-2) < 1e-13);
        let f = chain.coulomb_friction(&qd) * 0.5;
        assert!(rel(&p.coulomb_friction(&qd), &f, 1e-3) < 1e-15);
    }
    assert_eq!(
        chain.perturbed(-1.0, 1.0).err(),
        Some(Error::OutOfRange("perturbed.mass_scale"))
    );
    assert_eq!(
        chain.perturbed(1.0, f64::NAN).err(),
        Some(Error::NonFinite("perturbed.friction_scale"))
    );
}

#[test]
fn payload_adds_point_mass_dynamics() {
    let mut rng = Lcg(11);
    let chain = arm3();
    let (mp, pp) = (0.8, Vector3::new(0.3, 0.05, -0.02));
    let loaded = chain.with_payload(mp, pp).unwrap();
    let h = 1e-6;
    let point = |q: &SVector<f64, 3>| {
        let (r, o) = fk(chain.links(), q)[2];
        o + r * pp
    };
    for _ in 0..200 {
        let q = rng.vector::<3>(-4.0, 4.0);
        // Linear Jacobian of the payload point by central differences.
        let mut jac = SMatrix::<f64, 3, 3>::zeros();
        for k in 0..3 {
            let e = unit::<3>(k) * h;
            jac.set_column(k, &((point(&(q + e)) - point(&(q - e))) / (2.0 * h)));
        }
        let dh = loaded.mass_matrix(&q) - chain.mass_matrix(&q);
        let dh_ref = jac.transpose() * jac * mp;
        assert!(max_abs(&(dh - dh_ref)) < 1e-8, "ΔH {dh:?} vs {dh_ref:?}");
        let dc = loaded.gravity_torque(&q) - chain.gravity_torque(&q);
        let dc_ref = -(jac.transpose() * chain.gravity()) * mp;
        assert!(max_abs(&(dc - dc_ref)) < 1e-8, "Δc {dc:?} vs {dc_ref:?}");
    }
    assert!(loaded.links()[2].mass == 1.2 + mp);
    assert_eq!(
        chain.with_payload(-1.0, pp).err(),
        Some(Error::OutOfRange("payload.mass"))
    );
    let empty = LinkChain::<f64, 0>::new([], Vector3::zeros(), 0.1).unwrap();
    assert_eq!(
        empty.with_payload(1.0, pp).err(),
        Some(Error::OutOfRange("payload.link"))
    );
}

// ---------------------------------------------------------------------------------------
// The model trait

fn model_torque<M: ManipulatorModel<f64, N>, const N: usize>(
    m: &M,
    q: &SVector<f64, N>,
    qd: &SVector<f64, N>,
    qdd: &SVector<f64, N>,
) -> SVector<f64, N> {
    m.inverse_dynamics(q, qd, qdd) + m.coulomb_friction(qd)
}

#[test]
fn decoupled_joints_model_and_validation() {
    let dj = DecoupledJoints::new(
        Vector2::<f64>::new(2.0, 0.5),
        Vector2::new(3.0, -1.0),
        Vector2::new(0.4, 0.2),
        0.1,
    )
    .unwrap();
    let q = Vector2::new(0.3, -0.2);
    let qd = Vector2::new(1.0, -0.1);
    let qdd = Vector2::new(4.0, 2.0);
    let t = model_torque(&dj, &q, &qd, &qdd);
    let expected = Vector2::<f64>::new(
        2.0 * 4.0 + 3.0 + 0.4 * 1.0 / 1.1,
        0.5 * 2.0 - 1.0 - 0.2 * 0.1 / 0.2,
    );
    assert!((t - expected).amax() < 1e-15, "{t:?}");
    let chain = planar2(PLANAR);
    let t = model_torque(&chain, &q, &qd, &qdd);
    let expected = chain.inverse_dynamics(&q, &qd, &qdd) + chain.coulomb_friction(&qd);
    assert_eq!(t, expected);
    let back = dj.cast::<f32>().cast::<f64>();
    assert!((back.inertia - dj.inertia).amax() < 1e-7 && (back.coulomb - dj.coulomb).amax() < 1e-7);
    assert!((back.coulomb_speed - dj.coulomb_speed).abs() < 1e-8);

    let ok = (
        SVector::<f64, 2>::repeat(1.0),
        SVector::zeros(),
        SVector::zeros(),
    );
    let e = |i: SVector<f64, 2>, l: SVector<f64, 2>, c: SVector<f64, 2>, vs: f64| {
        DecoupledJoints::new(i, l, c, vs).err()
    };
    assert_eq!(
        e(Vector2::new(1.0, 0.0), ok.1, ok.2, 0.1),
        Some(Error::OutOfRange("decoupled.inertia"))
    );
    assert_eq!(
        e(ok.0, Vector2::new(f64::NAN, 0.0), ok.2, 0.1),
        Some(Error::NonFinite("decoupled.load_torque"))
    );
    assert_eq!(
        e(ok.0, ok.1, Vector2::new(0.0, -0.1), 0.1),
        Some(Error::OutOfRange("decoupled.coulomb"))
    );
    assert_eq!(
        e(ok.0, ok.1, ok.2, -0.1),
        Some(Error::OutOfRange("decoupled.coulomb_speed"))
    );
}

#[test]
fn from_validated_parts_rebuilds_the_chain_bit_for_bit() {
    // f64, with a payload (a derived constructor), and f32 (the firmware's case).
    let chain = arm3()
        .with_payload(0.7, Vector3::new(0.25, 0.01, -0.02))
        .unwrap();
    let back = LinkChain::from_validated_parts(chain.parts());
    assert_eq!(back, chain);
    let links32 = arm3_links().map(|l| l.cast::<f32>());
    let chain32 = LinkChain::new(links32, Vector3::new(0.0, 0.0, -9.81f32), 0.01).unwrap();
    let back32 = LinkChain::from_validated_parts(chain32.parts());
    assert_eq!(back32, chain32);
    let mut rng = Lcg(7);
    for _ in 0..20 {
        let q = rng.vector::<3>(-3.0, 3.0).map(|x| x as f32);
        let qd = rng.vector::<3>(-2.0, 2.0).map(|x| x as f32);
        let qdd = rng.vector::<3>(-5.0, 5.0).map(|x| x as f32);
        let (a, b) = (
            chain32.inverse_dynamics(&q, &qd, &qdd),
            back32.inverse_dynamics(&q, &qd, &qdd),
        );
        assert!(a
            .iter()
            .zip(b.iter())
            .all(|(x, y)| x.to_bits() == y.to_bits()));
        assert_eq!(chain32.mass_matrix(&q), back32.mass_matrix(&q));
    }
    let parts = chain.parts();
    assert_eq!(parts.links, *chain.links());
    assert_eq!(parts.gravity, chain.gravity());
    assert_eq!(parts.coulomb_speed, chain.coulomb_speed());
    // The terms are the links' (what a build script exports with them), in f64 (with the
    // payload) and f32.
    for (l, t) in parts.links.iter().zip(parts.terms.iter()) {
        assert_eq!(LinkTerms::of(l), *t);
    }
    let parts32 = chain32.parts();
    for (l, t) in parts32.links.iter().zip(parts32.terms.iter()) {
        assert_eq!(LinkTerms::of(l), *t);
    }
}

/// The `*_lanes` calls of `W` states give each state's one-state results bit for bit.
fn check_lanes<T: softtouch_core::Real, const W: usize>(chain: &LinkChain<T, 3>, rng: &mut Lcg) {
    let draw = |rng: &mut Lcg, s: f64| -> [[T; W]; 3] {
        core::array::from_fn(|_| core::array::from_fn(|_| T::of(rng.uniform(-s, s))))
    };
    for _ in 0..200 {
        let (q, qd, qdd) = (draw(rng, 4.0), draw(rng, 3.0), draw(rng, 10.0));
        let lanes = |x: &[[T; W]; 3]| -> [Lanes<T, W>; 3] {
            core::array::from_fn(|j| Lanes(core::array::from_fn(|k| x[j][k])))
        };
        let (lq, lqd, lqdd) = (lanes(&q), lanes(&qd), lanes(&qdd));
        let id = chain.inverse_dynamics_lanes(&lq, &lqd, &lqdd);
        let b = chain.bias_lanes(&lq, &lqd);
        let g = chain.gravity_torque_lanes(&lq);
        let h = chain.mass_matrix_lanes(&lq);
        for k in 0..W {
            let one = |x: &[[T; W]; 3]| SVector::<T, 3>::from_fn(|j, _| x[j][k]);
            let (q1, qd1, qdd1) = (one(&q), one(&qd), one(&qdd));
            let bits = |v: T| v.to_f64().to_bits();
            let id1 = chain.inverse_dynamics(&q1, &qd1, &qdd1);
            let b1 = chain.bias(&q1, &qd1);
            let g1 = chain.gravity_torque(&q1);
            let h1 = chain.mass_matrix(&q1);
            for j in 0..3 {
                assert_eq!(bits(id[j].0[k]), bits(id1[j]));
                assert_eq!(bits(b[j].0[k]), bits(b1[j]));
                assert_eq!(bits(g[j].0[k]), bits(g1[j]));
                for i in 0..3 {
                    assert_eq!(bits(h[i][j].0[k]), bits(h1[(i, j)]));
                }
            }
        }
    }
}

#[test]
fn lanes_give_the_one_state_results_bit_for_bit() {
    let mut rng = Lcg(11);
    check_lanes::<f64, 4>(&arm3(), &mut rng);
    check_lanes::<f64, 3>(&arm3(), &mut rng);
    check_lanes::<f32, 4>(&arm3().cast(), &mut rng);
}

/// `inverse_dynamics_pair` gives the two one-state passes bit for bit (f64 and f32), and
/// the trait's default (two passes) for `DecoupledJoints` the same as its two calls.
#[test]
fn inverse_dynamics_pair_gives_two_passes_bit_for_bit() {
    fn check<T: softtouch_core::Real>(chain: &LinkChain<T, 3>, rng: &mut Lcg) {
        let bits = |v: T| v.to_f64().to_bits();
        for _ in 0..200 {
            let mut draw = |s: f64| SVector::<T, 3>::from_fn(|_, _| T::of(rng.uniform(-s, s)));
            let (q, qd, a, b) = (draw(4.0), draw(3.0), draw(10.0), draw(1e4));
            let [ta, tb] = chain.inverse_dynamics_pair(&q, &qd, [&a, &b]);
            let (ea, eb) = (
                chain.inverse_dynamics(&q, &qd, &a),
                chain.inverse_dynamics(&q, &qd, &b),
            );
            for j in 0..3 {
                assert_eq!(bits(ta[j]), bits(ea[j]));
                assert_eq!(bits(tb[j]), bits(eb[j]));
            }
        }
    }
    let mut rng = Lcg(13);
    check::<f64>(&arm3(), &mut rng);
    check::<f32>(&arm3().cast(), &mut rng);
    let joints = DecoupledJoints::new(
        Vector2::new(0.5, 0.2),
        Vector2::new(1.0, -2.0),
        Vector2::new(0.1, 0.0),
        0.01,
    )
    .expect("valid");
    let (q, qd, a, b) = (
        Vector2::new(0.1, 0.2),
        Vector2::new(-1.0, 1.0),
        Vector2::new(3.0, -4.0),
        Vector2::new(0.5, 7.0),
    );
    let [ta, tb] = ManipulatorModel::inverse_dynamics_pair(&joints, &q, &qd, [&a, &b]);
    assert_eq!(ta, joints.inverse_dynamics(&q, &qd, &a));
    assert_eq!(tb, joints.inverse_dynamics(&q, &qd, &b));
}
