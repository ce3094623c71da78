//! Rigid-body dynamics of the link side: the manipulator model of eq. 1 and eq. 5.
//!
//! Eq. 1 of the paper is the link-side equation of motion
//! `τ_dyna = H(θ_L) dω_L/dt + D_L ω_L + b(θ_L, ω_L) + c(θ_L) + f(ω_L)`
//! (N·m, link side). This module computes `H`, `b`, `c` and `f` for a serial chain of
//! revolute joints ([`LinkChain`]) and for N independent joints ([`DecoupledJoints`]);
//! the viscous term `D_L ω_L` belongs to the drive ([`crate::JointDrive::link_damping`]).
//! The controller's load-torque observer and its feed-forward (eq. 5) only need
//! `H dω_L/dt + b + c` and `f`, which is what [`ManipulatorModel`] exposes.
//!
//! # Algorithms
//! * [`LinkChain::inverse_dynamics`]: recursive Newton-Euler (RNEA), O(N). Forward pass
//!   from the base: angular velocity, angular acceleration and linear acceleration of
//!   each link-frame origin, then the link's net force and net moment about its own
//!   origin (`F = m a_O + α × h + ω × (ω × h)`, `N_O = Ī α + ω × Ī ω + h × a_O` with
//!   `h = m c` the first moment and `Ī` the inertia about the frame origin, both
//!   precomputed in [`LinkChain::new`]). Backward pass from the tip: the joint wrench is
//!   the link's net wrench plus the child's joint wrench, and the torque is its moment
//!   projected on the joint axis. Gravity enters as a base acceleration `-g`, so the
//!   result contains `c(q)` with no extra pass.
//! * [`LinkChain::mass_matrix`]: composite-rigid-body algorithm (CRBA), O(N²): composite
//!   inertias from the tip, then the force each unit joint acceleration needs,
//!   propagated towards the base.
//! * Joint rotations are Rodrigues' formula, rearranged so that the per-step work is
//!   one `(sin q, cos q)` from [`Real::sin_cos_fast`] and (in the general form; the plane
//!   form below needs no matrix) two scaled matrix additions:
//!   `E Rot(a, q) = E a aᵀ + cos q (E - E a aᵀ) + sin q E [a]×` with the three constant
//!   matrices precomputed in [`LinkChain::new`].
//! * A joint with `E = 1` and its axis on `±x`, `±y` or `±z`
//!   (URDF's common `rpy="0 0 0"` with `axis` `0 0 1`, `0 -1 0`, ...; found by exact
//!   comparisons at construction) is applied as a plane rotation: six multiplications
//!   and additions per rotated vector instead of the matrix and its fifteen, and `a q̇`,
//!   `ω × a`, `a · n` read one component times the axis's sign; a link inertia `Ī` with
//!   exact-zero off-diagonal entries is applied as three products. For finite inputs the
//!   general form's extra terms are products with an exact zero or `±1`, so the results
//!   are the same values (at most the sign of a zero differs; test
//!   `plane_rotations_give_the_general_values`). Every joint of the bundled and example
//!   arms is of that form: the host's 3-DOF control step went from 2,697 to 2,305
//!   instructions in force mode (callgrind, `benches/README.md`), the firmware's
//!   (`touch3`, Cortex-M4F) from 2,666 to 2,274, for 1.4 KB more in `inverse_dynamics`
//!   (0.8 KB net: the chain's terms are built on the host, [`ChainParts::terms`], and the
//!   image no longer derives them; `firmware/README.md`).
//!
//! * Work that is an exact zero is left out: at the base link (`ω = α = 0`), the base's
//!   share of the backward pass, and in the CRBA link 0's rotation and composite transform
//!   (`H` does not depend on `q_0`).
//! * The recursions are written once, over a value type [`Lane`]: the scalar `T` for one
//!   state (the `SVector` calls), or [`Lanes`] of `W` states for the batched `*_lanes`
//!   calls (the same operations on every lane, which the compiler turns into SIMD
//!   instructions). Each lane gets exactly the operations of the one-state call, so the
//!   same values bit for bit; the one-state calls keep nalgebra's order of operations.
//!
//! Everything runs on the stack (arrays of `N` 3×3 matrices and 3-vectors), without
//! allocation and without libm trigonometry. The loops are fixed `0..N` loops over
//! arrays of length `N`, which the optimiser proves in bounds.
//!
//! The firmware's 3-DOF step (`bash firmware/run.sh`, `touch3`, median per step) went
//! from 2,905 to 2,827 instructions with the [`Lane`] rewrite against its branch point
//! (`touch3_momentum` 4,315 to 4,166; flash +112 B), and from 2,863 to 2,791 merged onto
//! the flash work (`firmware/README.md`), the same touch results. Measured before it in the firmware's `touch3` (thumbv7em-none-eabihf, f32, opt-level 3, LTO,
//! rustc 1.95; `firmware/`): `inverse_dynamics` for N = 3 compiles to one function of
//! 2,328 B, 603 instructions in the image (200 of them FP multiplies, no divisions),
//! with the link loops rolled. That is code size, not time: each call executes about
//! 1,300 instructions (1,297 on average over the 8,001 calls of a touch, counted per
//! instruction with `qemu-system-arm -singlestep -d exec`), plus about 140 more in
//! its three `__aeabi_memclr4` calls (zeroing the stack arrays), its only calls. No
//! panic path, no libm symbol. (With the plane forms on the target it is 3,794 B and
//! 812 instructions per call, the mean over the 8,001 calls of a `touch3` touch.)
//! (`mass_matrix` is not in that firmware: it builds the arm on the host.)
//!
//! # Frames and conventions
//! URDF conventions: link `i`'s frame is its joint frame,
//! `parent frame · Trans(origin_translation) · origin_rotation · Rot(axis, q_i)`;
//! link 0's parent is the base frame. Gravity is given in the base frame as the
//! acceleration of gravity (for example `(0, 0, -9.81)` m/s²), so a link at rest needs a
//! torque opposing it. Positive joint torque accelerates the joint positively about its
//! axis (right-hand rule). Inertias are about the centre of mass, expressed in the
//! link frame. Angles rad, speeds rad/s, accelerations rad/s², torques N·m (link side).
//!
//! # Limitations
//! Revolute joints only (no prismatic, no closed chains, no branching). The links are
//! rigid: the joint flexibility is the drive's business ([`crate::JointDrive`]), and
//! the rotor inertia of the motors, including the gyroscopic coupling of downstream
//! rotors carried by the links, is not included (add reflected rotor inertia to the
//! diagonal of `H` in the drive model if it matters). Friction is Coulomb only,
//! smoothed as `f_c v / (|v| + v_s)`, per joint and independent of load; viscous
//! friction is `D_L` in the drive. Inputs are not checked in the hot path: a
//! non-finite state gives non-finite torques (the plane forms leave out terms that
//! are exact zeros for finite inputs, so some joints' torques may stay finite with a
//! non-finite speed), so callers guard their inputs.
//! [`LinkChain::cast`] does not re-validate, so a chain with values beyond the range of
//! the target type (beyond about 3e38 for f32) becomes non-finite.

use core::ops::{Add, Mul, Sub};

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use crate::drive::libm_free_sqrt;
use crate::error::{check_non_negative, check_positive, Error};
use crate::Real;

/// One revolute joint and the link it moves, in URDF convention: joint frame = parent link
/// frame · Trans(origin_translation) · origin_rotation · Rot(axis, q); the child link
/// frame is the joint frame. A term of `H`, `b`, `c` and `f` in eq. 1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Link<T> {
    /// Joint frame in the parent link frame at q = 0 (URDF origin rpy; see
    /// [`LinkChain::rotation_from_rpy`]). Orthonormal with determinant +1.
    pub origin_rotation: Matrix3<T>,
    /// Joint origin in the parent link frame (URDF origin xyz), m.
    pub origin_translation: Vector3<T>,
    /// Unit joint axis in the joint frame (URDF axis), dimensionless.
    pub axis: Vector3<T>,
    /// Link mass, kg.
    pub mass: T,
    /// Centre of mass in the link frame, m.
    pub com: Vector3<T>,
    /// Inertia tensor about the centre of mass, expressed in the link frame, kg·m².
    pub inertia: Matrix3<T>,
    /// Coulomb friction magnitude `f_c` of this joint (link side), N·m: the `f(ω_L)` of eq. 1.
    pub coulomb: T,
}

impl<T: Real> Link<T> {
    /// The same link in another scalar type (no validation).
    pub fn cast<U: Real>(&self) -> Link<U> {
        Link {
            origin_rotation: self.origin_rotation.map(|x| U::of(x.to_f64())),
            origin_translation: self.origin_translation.map(|x| U::of(x.to_f64())),
            axis: self.axis.map(|x| U::of(x.to_f64())),
            mass: U::of(self.mass.to_f64()),
            com: self.com.map(|x| U::of(x.to_f64())),
            inertia: self.inertia.map(|x| U::of(x.to_f64())),
            coulomb: U::of(self.coulomb.to_f64()),
        }
    }
}

/// The values the recursions compute with: the chain's scalar `T` itself (one state), or
/// [`Lanes`] of several states at once (the batched calls: the same operations on every
/// lane, which the compiler maps to SIMD instructions). The chain's constants are `T` and
/// enter by [`Lane::splat`]; the formulas of this module are written once, for any `Lane`.
pub trait Lane<T: Real>:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self>
{
    /// `x` in every lane.
    fn splat(x: T) -> Self;
    /// `(sin x, cos x)` in every lane, by [`Real::sin_cos_fast`].
    fn sin_cos(self) -> (Self, Self);
}

impl<T: Real> Lane<T> for T {
    #[inline(always)]
    fn splat(x: T) -> T {
        x
    }
    #[inline(always)]
    fn sin_cos(self) -> (T, T) {
        self.sin_cos_fast()
    }
}

/// `W` values of `T`, one per state, operated on lane by lane: the [`Lane`] of the
/// batched calls ([`LinkChain::inverse_dynamics_lanes`] and the others). Each lane gets
/// exactly the operations of the one-state call, so the same values bit for bit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lanes<T, const W: usize>(pub [T; W]);

macro_rules! lanes_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<T: Real, const W: usize> $tr for Lanes<T, W> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                let mut r = self;
                for k in 0..W {
                    r.0[k] = self.0[k] $op o.0[k];
                }
                r
            }
        }
    };
}
lanes_op!(Add, add, +);
lanes_op!(Sub, sub, -);
lanes_op!(Mul, mul, *);

impl<T: Real, const W: usize> Lane<T> for Lanes<T, W> {
    #[inline(always)]
    fn splat(x: T) -> Self {
        Lanes([x; W])
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        let (mut s, mut c) = (self, self);
        for k in 0..W {
            (s.0[k], c.0[k]) = self.0[k].sin_cos_fast();
        }
        (s, c)
    }
}

/// What the vector helpers below need of a value type (every [`Lane`] has it).
trait Arith: Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> {}
impl<L: Copy + Add<Output = L> + Sub<Output = L> + Mul<Output = L>> Arith for L {}

/// A 3-vector of lane values.
type V3<L> = [L; 3];
/// A 3×3 matrix of lane values, by rows.
type M3<L> = [[L; 3]; 3];

// The 3-vector operations of the recursions, each with nalgebra's order of operations
// (so the one-state results are those of the nalgebra formulation they replace).

#[inline(always)]
fn add<L: Arith>(a: V3<L>, b: V3<L>) -> V3<L> {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

#[inline(always)]
fn scale<L: Arith>(a: V3<L>, s: L) -> V3<L> {
    [a[0] * s, a[1] * s, a[2] * s]
}

#[inline(always)]
fn dot<L: Arith>(a: V3<L>, b: V3<L>) -> L {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline(always)]
fn cross<L: Arith>(a: V3<L>, b: V3<L>) -> V3<L> {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `m v`.
#[inline(always)]
fn mul_mv<L: Arith>(m: &M3<L>, v: V3<L>) -> V3<L> {
    [dot(m[0], v), dot(m[1], v), dot(m[2], v)]
}

/// `mᵀ v`.
#[inline(always)]
fn mul_tv<L: Arith>(m: &M3<L>, v: V3<L>) -> V3<L> {
    let e = |i: usize| m[0][i] * v[0] + m[1][i] * v[1] + m[2][i] * v[2];
    [e(0), e(1), e(2)]
}

/// `a b`.
#[inline(always)]
fn mul_mm<L: Arith>(a: &M3<L>, b: &M3<L>) -> M3<L> {
    [mul_tv(b, a[0]), mul_tv(b, a[1]), mul_tv(b, a[2])]
}

/// `a bᵀ`.
#[inline(always)]
fn mul_mt<L: Arith>(a: &M3<L>, b: &M3<L>) -> M3<L> {
    [mul_mv(b, a[0]), mul_mv(b, a[1]), mul_mv(b, a[2])]
}

/// A constant vector in every lane.
#[inline(always)]
fn splat_v<T: Real, L: Lane<T>>(v: &Vector3<T>) -> V3<L> {
    [L::splat(v[0]), L::splat(v[1]), L::splat(v[2])]
}

/// A constant matrix in every lane.
#[inline(always)]
fn splat_m<T: Real, L: Lane<T>>(m: &Matrix3<T>) -> M3<L> {
    let e = |i: usize, j: usize| L::splat(m[(i, j)]);
    [
        [e(0, 0), e(0, 1), e(0, 2)],
        [e(1, 0), e(1, 1), e(1, 2)],
        [e(2, 0), e(2, 1), e(2, 2)],
    ]
}

/// One link's part of an RNEA pass: its joint rotation `parent_R_i`, its net force
/// and its net moment about its frame origin (link frame).
type LinkWrench<L> = (JointRotation<L>, V3<L>, V3<L>);

/// How a joint's rotation `parent_R_child(q) = E Rot(a, q)` is applied, decided once
/// from the validated link by exact comparisons ([`LinkTerms::of`]). Trusted, as the
/// rest of [`LinkTerms`]: a plane form skips the rotation's matrices and the link's axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RotationForm {
    /// `E = 1` and `a = ±e_x` exactly (`negative`: `-e_x`): a plane rotation about x.
    PlaneX {
        /// The axis is `-e_x`.
        negative: bool,
    },
    /// `E = 1` and `a = ±e_y` exactly.
    PlaneY {
        /// The axis is `-e_y`.
        negative: bool,
    },
    /// `E = 1` and `a = ±e_z` exactly.
    PlaneZ {
        /// The axis is `-e_z`.
        negative: bool,
    },
    /// Anything else: the 3×3 matrix `E a aᵀ + cos q (E - E a aᵀ) + sin q E [a]×`.
    General,
}

impl RotationForm {
    /// The plane form for `E = 1` and `a` a coordinate axis or its negative (URDF's
    /// common `rpy="0 0 0"` with `axis` `0 0 1`, `0 -1 0`, ...; exact comparisons), else
    /// [`RotationForm::General`].
    fn of<T: Real>(origin_rotation: &Matrix3<T>, axis: &Vector3<T>) -> Self {
        let (zero, one) = (T::zero(), T::one());
        let is = |k: usize, x: T| (0..3).all(|i| axis[i] == if i == k { x } else { zero });
        let on = |k: usize| {
            if is(k, one) {
                Some(false)
            } else if is(k, -one) {
                Some(true)
            } else {
                None
            }
        };
        if *origin_rotation != Matrix3::identity() {
            return RotationForm::General;
        }
        match (on(0), on(1), on(2)) {
            (Some(negative), _, _) => RotationForm::PlaneX { negative },
            (_, Some(negative), _) => RotationForm::PlaneY { negative },
            (_, _, Some(negative)) => RotationForm::PlaneZ { negative },
            _ => RotationForm::General,
        }
    }
}

/// One joint's rotation `parent_R_child` and axis `a` (child frame) at one sample.
///
/// The plane forms give the general form's values for finite inputs: with `E = 1` and
/// `a = ±e_k` the general matrix's entries are exactly `1`, `cos q`, `±sin q` and zeros,
/// and `a`'s are `±1` and zeros, so the general form's extra terms are products with an
/// exact zero or `±1`; adding such a zero changes at most the sign of a zero result.
/// (With a non-finite input the general form's `0 · ∞` gives NaN where the plane form
/// leaves the term out.) Every result of the recursions is the same value either way (test
/// `plane_rotations_give_the_general_values`), in six multiplications and additions per
/// rotated vector instead of fifteen, and without building the matrix.
#[derive(Clone, Copy)]
enum JointRotation<L> {
    /// About `a = sign e_x` (`sign` ±1) by the angle with sine `s` and cosine `c`, `s`
    /// with the axis's sign (`Rot(-e_x, q) = Rot(e_x, -q)`).
    PlaneX { s: L, c: L, sign: L },
    /// About y.
    PlaneY { s: L, c: L, sign: L },
    /// About z.
    PlaneZ { s: L, c: L, sign: L },
    /// The full matrix, by rows.
    General(M3<L>),
}

/// `Rᵀ v` for a rotation about the axis after `I`, `J` (cyclic order), sine `s`, cosine `c`.
#[inline(always)]
fn plane_to_child<L: Arith, const I: usize, const J: usize>(v: V3<L>, s: L, c: L) -> V3<L> {
    let mut out = v;
    out[I] = c * v[I] + s * v[J];
    out[J] = c * v[J] - s * v[I];
    out
}

/// `R v` for the rotation of [`plane_to_child`].
#[inline(always)]
fn plane_to_parent<L: Arith, const I: usize, const J: usize>(v: V3<L>, s: L, c: L) -> V3<L> {
    let mut out = v;
    out[I] = c * v[I] - s * v[J];
    out[J] = s * v[I] + c * v[J];
    out
}

/// `v + e_K x`.
#[inline(always)]
fn plus_on_axis<L: Arith, const K: usize>(v: V3<L>, x: L) -> V3<L> {
    let mut out = v;
    out[K] = v[K] + x;
    out
}

/// `v + (w × e_K) x` for the axis `K` before `I`, `J` (cyclic order): `(w × e_K)` has
/// `w[J]` at `I`, `-w[I]` at `J` and zero at `K`.
#[inline(always)]
fn plane_add_cross<L: Arith, const I: usize, const J: usize>(v: V3<L>, w: V3<L>, x: L) -> V3<L> {
    let mut out = v;
    out[I] = v[I] + w[J] * x;
    out[J] = v[J] - w[I] * x;
    out
}

impl<L: Arith> JointRotation<L> {
    /// A placeholder for arrays written link by link (a plane form at zero sine and
    /// cosine).
    #[inline(always)]
    fn placeholder(zero: L) -> Self {
        JointRotation::PlaneX {
            s: zero,
            c: zero,
            sign: zero,
        }
    }

    /// `Rᵀ v`: a parent-frame vector in the child frame.
    #[inline(always)]
    fn in_child(&self, v: V3<L>) -> V3<L> {
        match *self {
            JointRotation::PlaneX { s, c, .. } => plane_to_child::<L, 1, 2>(v, s, c),
            JointRotation::PlaneY { s, c, .. } => plane_to_child::<L, 2, 0>(v, s, c),
            JointRotation::PlaneZ { s, c, .. } => plane_to_child::<L, 0, 1>(v, s, c),
            JointRotation::General(ref r) => mul_tv(r, v),
        }
    }

    /// `R v`: a child-frame vector in the parent frame.
    #[inline(always)]
    fn in_parent(&self, v: V3<L>) -> V3<L> {
        match *self {
            JointRotation::PlaneX { s, c, .. } => plane_to_parent::<L, 1, 2>(v, s, c),
            JointRotation::PlaneY { s, c, .. } => plane_to_parent::<L, 2, 0>(v, s, c),
            JointRotation::PlaneZ { s, c, .. } => plane_to_parent::<L, 0, 1>(v, s, c),
            JointRotation::General(ref r) => mul_mv(r, v),
        }
    }
}

/// The joint axis `a` (child frame) in the form of its [`JointRotation`]: a plane form's
/// axis is `±e_k`, whose products are one component times the sign; a general form's is
/// `axis`.
impl<L: Arith> JointRotation<L> {
    /// `v + a x`.
    #[inline(always)]
    fn add_axis<T: Real>(&self, axis: &Vector3<T>, v: V3<L>, x: L) -> V3<L>
    where
        L: Lane<T>,
    {
        match *self {
            JointRotation::PlaneX { sign, .. } => plus_on_axis::<L, 0>(v, x * sign),
            JointRotation::PlaneY { sign, .. } => plus_on_axis::<L, 1>(v, x * sign),
            JointRotation::PlaneZ { sign, .. } => plus_on_axis::<L, 2>(v, x * sign),
            JointRotation::General(_) => add(v, scale(splat_v(axis), x)),
        }
    }

    /// `a x`.
    #[inline(always)]
    fn axis_times<T: Real>(&self, axis: &Vector3<T>, x: L) -> V3<L>
    where
        L: Lane<T>,
    {
        match *self {
            JointRotation::General(_) => scale(splat_v(axis), x),
            _ => self.add_axis(axis, [L::splat(T::zero()); 3], x),
        }
    }

    /// `v + (w × a) x`.
    #[inline(always)]
    fn add_cross_axis<T: Real>(&self, axis: &Vector3<T>, v: V3<L>, w: V3<L>, x: L) -> V3<L>
    where
        L: Lane<T>,
    {
        match *self {
            JointRotation::PlaneX { sign, .. } => plane_add_cross::<L, 1, 2>(v, w, x * sign),
            JointRotation::PlaneY { sign, .. } => plane_add_cross::<L, 2, 0>(v, w, x * sign),
            JointRotation::PlaneZ { sign, .. } => plane_add_cross::<L, 0, 1>(v, w, x * sign),
            JointRotation::General(_) => add(v, scale(cross(w, splat_v(axis)), x)),
        }
    }

    /// `a · n`.
    #[inline(always)]
    fn axis_dot<T: Real>(&self, axis: &Vector3<T>, n: V3<L>) -> L
    where
        L: Lane<T>,
    {
        match *self {
            JointRotation::PlaneX { sign, .. } => n[0] * sign,
            JointRotation::PlaneY { sign, .. } => n[1] * sign,
            JointRotation::PlaneZ { sign, .. } => n[2] * sign,
            JointRotation::General(_) => dot(splat_v(axis), n),
        }
    }
}

/// The constants of one link's part of the recursions, derived from its validated
/// [`Link`] by [`LinkTerms::of`] (which [`LinkChain::new`] runs; see the module docs).
///
/// Public so that a chain built on a host can be compiled into a firmware whole
/// ([`ChainParts`]). Trusted: the recursions take the terms as they are (a plane
/// [`RotationForm`] on a link whose rotation is not one, or terms of another link, give
/// wrong torques, never a panic), so they are meant to be generated from
/// [`LinkChain::parts`], not written or edited by hand. The fields may change with the
/// recursions: regenerate them with the core they are compiled into.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkTerms<T> {
    /// `E a aᵀ` (dimensionless): the part of the joint rotation that does not depend on
    /// q; `parent_R_child(q) = rot_const + cos q rot_cos + sin q rot_sin`.
    pub rot_const: Matrix3<T>,
    /// `E - E a aᵀ` (dimensionless): multiplied by `cos q`.
    pub rot_cos: Matrix3<T>,
    /// `E [a]×` (dimensionless): multiplied by `sin q`.
    pub rot_sin: Matrix3<T>,
    /// First moment of mass `h = m c` in the link frame, kg·m.
    pub first_moment: Vector3<T>,
    /// Inertia about the link-frame origin, `Ī = I_c + m (|c|² 1 - c cᵀ)`, kg·m².
    pub inertia_origin: Matrix3<T>,
    /// How the recursions apply the joint rotation.
    pub form: RotationForm,
    /// Whether `Ī`'s off-diagonal entries are exact zeros (a diagonal inertia with the
    /// centre of mass on a frame axis, as URDF links usually are): then `Ī v` is three
    /// products, the same values as the full product.
    pub inertia_diagonal: bool,
}

impl<T: Real> LinkTerms<T> {
    /// The terms of a validated link ([`LinkChain::new`] validates and cleans links): the
    /// rotation's three matrices, `h`, `Ī`, and the forms found by exact comparisons.
    pub fn of(link: &Link<T>) -> Self {
        let e = link.origin_rotation;
        let a = link.axis;
        let rot_const = e * (a * a.transpose());
        let rot_sin = e * a.cross_matrix();
        let c = link.com;
        let m = link.mass;
        let inertia_origin =
            link.inertia + (Matrix3::identity() * c.norm_squared() - c * c.transpose()) * m;
        LinkTerms {
            rot_const,
            rot_cos: e - rot_const,
            rot_sin,
            first_moment: c * m,
            inertia_origin,
            form: RotationForm::of(&e, &a),
            inertia_diagonal: (0..3)
                .all(|i| (0..3).all(|j| i == j || inertia_origin[(i, j)] == T::zero())),
        }
    }

    /// `Ī v`, kg·m² times `v`.
    #[inline(always)]
    fn inertia_times<L: Lane<T>>(&self, v: V3<L>) -> V3<L> {
        let m = &self.inertia_origin;
        if self.inertia_diagonal {
            [
                L::splat(m[(0, 0)]) * v[0],
                L::splat(m[(1, 1)]) * v[1],
                L::splat(m[(2, 2)]) * v[2],
            ]
        } else {
            mul_mv(&splat_m(m), v)
        }
    }

    /// The joint rotation at `(sin q, cos q)` in the form the recursions apply.
    #[inline(always)]
    fn joint_rotation<L: Lane<T>>(&self, s: L, c: L) -> JointRotation<L> {
        // `Rot(-e_k, q) = Rot(e_k, -q)`: the general form's sine terms are `(-1) sin q`,
        // and the axis's products `(±1) x`; `±1` is exact in every product.
        let sign = |negative: bool| L::splat(if negative { -T::one() } else { T::one() });
        match self.form {
            RotationForm::PlaneX { negative } => JointRotation::PlaneX {
                s: s * sign(negative),
                c,
                sign: sign(negative),
            },
            RotationForm::PlaneY { negative } => JointRotation::PlaneY {
                s: s * sign(negative),
                c,
                sign: sign(negative),
            },
            RotationForm::PlaneZ { negative } => JointRotation::PlaneZ {
                s: s * sign(negative),
                c,
                sign: sign(negative),
            },
            _ => JointRotation::General(self.rotation(s, c)),
        }
    }

    /// `parent_R_child(q) = E Rot(a, q)` from `(sin q, cos q)`.
    #[inline(always)]
    fn rotation<L: Lane<T>>(&self, s: L, c: L) -> M3<L> {
        let e = |i: usize, j: usize| {
            L::splat(self.rot_const[(i, j)])
                + L::splat(self.rot_cos[(i, j)]) * c
                + L::splat(self.rot_sin[(i, j)]) * s
        };
        [
            [e(0, 0), e(0, 1), e(0, 2)],
            [e(1, 0), e(1, 1), e(1, 2)],
            [e(2, 0), e(2, 1), e(2, 2)],
        ]
    }

    fn cast<U: Real>(&self) -> LinkTerms<U> {
        let f = |x: T| U::of(x.to_f64());
        LinkTerms {
            rot_const: self.rot_const.map(f),
            rot_cos: self.rot_cos.map(f),
            rot_sin: self.rot_sin.map(f),
            first_moment: self.first_moment.map(f),
            inertia_origin: self.inertia_origin.map(f),
            form: self.form,
            inertia_diagonal: self.inertia_diagonal,
        }
    }
}

/// What a validated [`LinkChain`] is made of: its cleaned links, their precomputed
/// terms, gravity and Coulomb smoothing speed, as [`LinkChain::parts`] exports them and
/// [`LinkChain::from_validated_parts`] takes them back (for example generated at build
/// time on a host and compiled into a firmware as constants, so that the target runs
/// neither the links' validation nor [`LinkTerms`]' derivation).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChainParts<T, const N: usize> {
    /// The validated links (unit axes, orthonormal origin rotations, symmetric inertias).
    pub links: [Link<T>; N],
    /// Each link's constant terms: [`LinkTerms::of`] of `links[i]` (from
    /// [`LinkChain::new`]), or cast with the chain ([`LinkChain::cast`]). Trusted, with
    /// `links`: both must come from one [`LinkChain::parts`] call and not be edited (the
    /// recursions read `h` and `Ī` here and the mass, axis and offsets in `links`).
    pub terms: [LinkTerms<T>; N],
    /// Acceleration of gravity in the base frame, m/s².
    pub gravity: Vector3<T>,
    /// Smoothing speed `v_s` of the Coulomb friction, rad/s.
    pub coulomb_speed: T,
}

/// A serial chain of `N` revolute joints: the rigid-body part `H`, `b`, `c`, `f` of eq. 1.
///
/// Built by [`LinkChain::new`] (or the derived constructors), which validates every
/// link and precomputes the constant parts of the recursion, or by
/// [`LinkChain::from_validated_parts`] from the [`LinkChain::parts`] of such a chain.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkChain<T, const N: usize> {
    links: [Link<T>; N],
    pre: [LinkTerms<T>; N],
    /// Acceleration of gravity in the base frame, m/s².
    gravity: Vector3<T>,
    /// Smoothing speed `v_s` of the Coulomb friction, rad/s.
    coulomb_speed: T,
}

/// A state vector's entries as an array.
#[inline(always)]
fn arr<T: Real, const N: usize>(v: &SVector<T, N>) -> [T; N] {
    v.data.0[0]
}

fn all_finite<T: Real, const R: usize, const C: usize>(m: &SMatrix<T, R, C>) -> bool {
    m.iter().all(|x| x.to_f64().is_finite())
}

fn to_f64_mat3<T: Real>(m: &Matrix3<T>) -> Matrix3<f64> {
    m.map(|x| x.to_f64())
}

/// Checks and cleans one link: returns it with a unit axis, an exactly orthonormal
/// origin rotation and a symmetric inertia.
fn validate_link<T: Real>(link: &Link<T>) -> Result<Link<T>, Error> {
    // Origin rotation: finite, orthonormal within 1e-4, right-handed.
    if !all_finite(&link.origin_rotation) {
        return Err(Error::NonFinite("link.origin_rotation"));
    }
    let e = to_f64_mat3(&link.origin_rotation);
    if (e.transpose() * e - Matrix3::identity()).amax() > 1e-4 || e.determinant() <= 0.0 {
        return Err(Error::OutOfRange("link.origin_rotation"));
    }
    // Re-orthonormalise (Björck iteration R <- R (3 - RᵀR) / 2, quadratic near SO(3)).
    let mut e_clean = e;
    for _ in 0..4 {
        e_clean = e_clean * (Matrix3::identity() * 3.0 - e_clean.transpose() * e_clean) * 0.5;
    }

    if !all_finite(&link.origin_translation) {
        return Err(Error::NonFinite("link.origin_translation"));
    }

    // Axis: finite, |a| within 1e-3 of 1, then normalised.
    if !all_finite(&link.axis) {
        return Err(Error::NonFinite("link.axis"));
    }
    let a = link.axis.map(|x| x.to_f64());
    let norm = libm_free_sqrt(a.norm_squared());
    if norm.is_nan() || (norm - 1.0).abs() > 1e-3 {
        return Err(Error::OutOfRange("link.axis"));
    }
    let a = a / norm;

    check_non_negative(link.mass.to_f64(), "link.mass")?;
    if !all_finite(&link.com) {
        return Err(Error::NonFinite("link.com"));
    }

    // Inertia: finite, symmetric, physically consistent.
    if !all_finite(&link.inertia) {
        return Err(Error::NonFinite("link.inertia"));
    }
    let i = to_f64_mat3(&link.inertia);
    let trace = i.trace();
    let scale = i.amax();
    if (i - i.transpose()).amax() > 1e-6 * scale {
        return Err(Error::OutOfRange("link.inertia"));
    }
    let i = (i + i.transpose()) * 0.5;
    if scale > 0.0 {
        // The principal moments are non-negative and satisfy the triangle inequality
        // exactly when the second moment of the mass distribution,
        // Σ = tr(I)/2 · 1 - I, is positive semi-definite: all principal minors >= 0
        // (with a relative tolerance for rounding).
        if trace.is_nan() || trace <= 0.0 {
            return Err(Error::OutOfRange("link.inertia"));
        }
        let s = (Matrix3::identity() * (0.5 * trace) - i) / trace;
        let tol = 1e-9;
        let d = [s[(0, 0)], s[(1, 1)], s[(2, 2)]];
        let minors2 = [
            s[(0, 0)] * s[(1, 1)] - s[(0, 1)] * s[(1, 0)],
            s[(0, 0)] * s[(2, 2)] - s[(0, 2)] * s[(2, 0)],
            s[(1, 1)] * s[(2, 2)] - s[(1, 2)] * s[(2, 1)],
        ];
        let diag_ok = [i[(0, 0)], i[(1, 1)], i[(2, 2)]]
            .iter()
            .all(|&x| x >= -tol * trace);
        if !diag_ok
            || d.iter().any(|&x| x < -tol)
            || minors2.iter().any(|&x| x < -tol)
            || s.determinant() < -tol
        {
            return Err(Error::OutOfRange("link.inertia"));
        }
    }

    check_non_negative(link.coulomb.to_f64(), "link.coulomb")?;

    let back = |x: f64| T::of(x);
    Ok(Link {
        origin_rotation: e_clean.map(back),
        origin_translation: link.origin_translation,
        axis: a.map(back),
        mass: link.mass,
        com: link.com,
        inertia: i.map(back),
        coulomb: link.coulomb,
    })
}

/// Smoothed Coulomb friction of one joint, `f_c v / (|v| + v_s)`, N·m.
#[inline(always)]
fn smoothed_coulomb<T: Real>(f_c: T, v: T, v_s: T) -> T {
    f_c * v / (v.abs() + v_s)
}

/// How the one-state calls collect their per-link results ([`LinkChain::per_link`]): by
/// `from_fn` on 32-bit ARM (the Cortex-M4F, where the loop's zeroed array is a `memclr`
/// call per pass: +23 instructions on the firmware's 3-DOF step), by the loop elsewhere
/// (x86-64: `from_fn` hands each element back through memory). The same values either way.
const ONE_STATE_IN_PLACE: bool = !cfg!(target_arch = "arm");

/// Whether [`ManipulatorModel::inverse_dynamics_pair`] of a [`LinkChain`] shares the work
/// that does not depend on `q̈` ([`LinkChain::inverse_dynamics_pair`]) or runs two passes:
/// the same values either way. Shared off ARM (the host's momentum step: 4,283 -> 3,436
/// instructions, callgrind); two passes on the Cortex-M4F, where with the plane forms
/// sharing costs: `touch3_momentum` median 3,214 -> 3,524 instructions, and 6.3 KB more
/// code in every 3-DOF image (the pair's own straight-line function), over the 32 KiB
/// flash goal (`firmware/README.md`; before the plane forms it took 4,113 -> 3,649 for
/// 4.0 KB).
const SHARED_PAIR: bool = !cfg!(target_arch = "arm");

/// `[f(0), f(1), .., f(N - 1)]`, called in that order: by a loop into an array of `zero`
/// (`IN_PLACE`) or by `from_fn` (see [`ONE_STATE_IN_PLACE`]).
#[inline(always)]
fn collect<E: Copy, const N: usize, const IN_PLACE: bool>(
    zero: E,
    mut f: impl FnMut(usize) -> E,
) -> [E; N] {
    if IN_PLACE {
        let mut out = [zero; N];
        for (i, x) in out.iter_mut().enumerate() {
            *x = f(i);
        }
        out
    } else {
        core::array::from_fn(f)
    }
}

impl<T: Real, const N: usize> LinkChain<T, N> {
    /// Builds the chain of eq. 1 from its links, the acceleration of gravity `gravity`
    /// (m/s², base frame, e.g. `(0, 0, -9.81)`) and the Coulomb smoothing speed
    /// `coulomb_speed` (rad/s, > 0).
    ///
    /// Validates every link: everything finite; `origin_rotation` orthonormal within 1e-4
    /// with determinant +1 (then re-orthonormalised); `axis` norm within 1e-3 of 1 (then
    /// normalised); `mass >= 0`; `inertia` symmetric (relative 1e-6, then symmetrised)
    /// with non-negative principal moments satisfying the triangle inequality
    /// (checked as positive semi-definiteness of `tr(I)/2 · 1 - I`); `coulomb >= 0`.
    /// Errors name the field: `"link.origin_rotation"`, `"link.origin_translation"`,
    /// `"link.axis"`, `"link.mass"`, `"link.com"`, `"link.inertia"`, `"link.coulomb"`,
    /// `"chain.gravity"`, `"chain.coulomb_speed"`.
    pub fn new(links: [Link<T>; N], gravity: Vector3<T>, coulomb_speed: T) -> Result<Self, Error> {
        let mut links = links;
        for link in links.iter_mut() {
            *link = validate_link(link)?;
        }
        if !all_finite(&gravity) {
            return Err(Error::NonFinite("chain.gravity"));
        }
        check_positive(coulomb_speed.to_f64(), "chain.coulomb_speed")?;
        let pre = links.map(|l| LinkTerms::of(&l));
        Ok(LinkChain {
            links,
            pre,
            gravity,
            coulomb_speed,
        })
    }

    /// The chain rebuilt from the [`LinkChain::parts`] of a chain that
    /// [`LinkChain::new`] (or a derived constructor) validated, without validating or
    /// computing anything: `LinkChain::from_validated_parts(c.parts()) == c` bit for bit
    /// for every validated chain `c`. Links none of the f64 validation code (about
    /// 6.5 KB on a Cortex-M4F) and none of [`LinkTerms`]' derivation (920 B there without
    /// the forms' detection, which adds 324 B), which is what it is for: validate on a
    /// host (or in a build script), export the parts as constants, rebuild on the target.
    ///
    /// Trusted input: the parts are taken as they are. Parts that did not come from a
    /// validated chain (a non-unit axis, a non-orthonormal rotation, an inconsistent
    /// inertia, terms that are not the links', a non-positive `coulomb_speed`) cannot
    /// cause a panic or undefined behaviour, but give meaningless (possibly non-finite)
    /// dynamics. Use
    /// [`LinkChain::new`] for anything not produced by [`LinkChain::parts`].
    pub fn from_validated_parts(parts: ChainParts<T, N>) -> Self {
        let ChainParts {
            links,
            terms: pre,
            gravity,
            coulomb_speed,
        } = parts;
        LinkChain {
            links,
            pre,
            gravity,
            coulomb_speed,
        }
    }

    /// The validated links, their terms, gravity and Coulomb smoothing speed, for
    /// [`LinkChain::from_validated_parts`].
    pub fn parts(&self) -> ChainParts<T, N> {
        ChainParts {
            links: self.links,
            terms: self.pre,
            gravity: self.gravity,
            coulomb_speed: self.coulomb_speed,
        }
    }

    /// The validated links (unit axes, orthonormal origin rotations, symmetric inertias).
    pub fn links(&self) -> &[Link<T>; N] {
        &self.links
    }

    /// Acceleration of gravity in the base frame, m/s² (enters `c(θ_L)` of eq. 1).
    pub fn gravity(&self) -> Vector3<T> {
        self.gravity
    }

    /// Smoothing speed `v_s` of the Coulomb friction `f(ω_L)` of eq. 1, rad/s.
    pub fn coulomb_speed(&self) -> T {
        self.coulomb_speed
    }

    /// URDF rpy (rad) to a rotation matrix: `R = Rz(yaw) · Ry(pitch) · Rx(roll)`, via
    /// [`Real::sin_cos_fast`]. Used for `Link::origin_rotation`.
    pub fn rotation_from_rpy(roll: T, pitch: T, yaw: T) -> Matrix3<T> {
        let (sr, cr) = roll.sin_cos_fast();
        let (sp, cp) = pitch.sin_cos_fast();
        let (sy, cy) = yaw.sin_cos_fast();
        Matrix3::new(
            cy * cp,
            cy * sp * sr - sy * cr,
            cy * sp * cr + sy * sr,
            sy * cp,
            sy * sp * sr + cy * cr,
            sy * sp * cr - cy * sr,
            -sp,
            cp * sr,
            cp * cr,
        )
    }

    /// Collects `link(i)` for `i = 0, 1, .., N - 1`, in that order: by `from_fn`
    /// (`IN_PLACE` false: no zeroed array, which is a `memclr` call per pass on the
    /// Cortex-M4F; one state on ARM), or by a loop into a zeroed array (`IN_PLACE` true:
    /// `from_fn` hands each large element back through memory; lanes, and one state
    /// elsewhere, [`ONE_STATE_IN_PLACE`]). The same values either way.
    #[inline(always)]
    fn per_link<L: Lane<T>, const IN_PLACE: bool>(
        mut link: impl FnMut(usize) -> LinkWrench<L>,
    ) -> [LinkWrench<L>; N] {
        if IN_PLACE {
            let zero = L::splat(T::zero());
            let none = JointRotation::placeholder(zero);
            let mut links = [(none, [zero; 3], [zero; 3]); N];
            #[allow(clippy::needless_range_loop)]
            for i in 0..N {
                links[i] = link(i);
            }
            links
        } else {
            core::array::from_fn(link)
        }
    }

    /// RNEA with base (frame-origin) linear acceleration `base_acc` (base frame); no
    /// `qdd` is `q̈ = 0`. `IN_PLACE`: see [`Self::per_link`].
    #[inline(always)]
    fn rnea<L: Lane<T>, const IN_PLACE: bool>(
        &self,
        q: &[L; N],
        qd: &[L; N],
        qdd: Option<&[L; N]>,
        base_acc: V3<L>,
    ) -> [L; N] {
        let zero = L::splat(T::zero());
        // State of the parent (in the parent frame): ω, α, and the linear acceleration
        // of the parent frame origin.
        let mut w = [zero; 3];
        let mut dw = [zero; 3];
        let mut acc = base_acc;
        // Per link (in order 0..N): its rotation, net force and moment.
        let links = Self::per_link::<L, IN_PLACE>(
            #[inline(always)]
            |i| {
                let link = &self.links[i];
                let pre = &self.pre[i];
                let (s, c) = q[i].sin_cos();
                let r = pre.joint_rotation(s, c);
                let axis = &link.axis;
                let (acc_i, w_i, dw_i) = if i == 0 {
                    // The base is at rest (ω = α = 0): the general step below without the
                    // terms that are exact zeros there.
                    (
                        r.in_child(acc),
                        r.axis_times(axis, qd[i]),
                        match qdd {
                            Some(qdd) => r.axis_times(axis, qdd[i]),
                            None => [zero; 3],
                        },
                    )
                } else {
                    let p = splat_v(&link.origin_translation);
                    // Acceleration of this joint's origin, parent frame, then in this frame.
                    let acc_parent = add(add(acc, cross(dw, p)), cross(w, cross(w, p)));
                    let w_in = r.in_child(w);
                    let dw_in = match qdd {
                        Some(qdd) => r.add_axis(axis, r.in_child(dw), qdd[i]),
                        None => r.in_child(dw),
                    };
                    (
                        r.in_child(acc_parent),
                        r.add_axis(axis, w_in, qd[i]),
                        r.add_cross_axis(axis, dw_in, w_in, qd[i]),
                    )
                };
                // Net wrench of the link about its frame origin.
                let h = splat_v(&pre.first_moment);
                let force = add(
                    add(scale(acc_i, L::splat(link.mass)), cross(dw_i, h)),
                    cross(w_i, cross(w_i, h)),
                );
                let moment = add(
                    add(pre.inertia_times(dw_i), cross(w_i, pre.inertia_times(w_i))),
                    cross(h, acc_i),
                );
                w = w_i;
                dw = dw_i;
                acc = acc_i;
                (r, force, moment)
            },
        );
        self.backward(&links)
    }

    /// The RNEA's backward pass: joint torques from each link's joint rotation
    /// `parent_R_i`, net force and net moment about its origin (link frame).
    #[inline(always)]
    fn backward<L: Lane<T>>(&self, links: &[LinkWrench<L>; N]) -> [L; N] {
        let zero = L::splat(T::zero());
        let mut tau = [zero; N];
        // Wrench the child applies through its joint, already in this link's frame.
        let mut f_child = [zero; 3];
        let mut n_child = [zero; 3];
        for i in (0..N).rev() {
            let (r, force, moment) = &links[i];
            let f = add(*force, f_child);
            let n = add(*moment, n_child);
            tau[i] = r.axis_dot(&self.links[i].axis, n);
            // The base's share (i = 0) is not needed.
            if i > 0 {
                let f_parent = r.in_parent(f);
                let p = splat_v(&self.links[i].origin_translation);
                n_child = add(r.in_parent(n), cross(p, f_parent));
                f_child = f_parent;
            }
        }
        tau
    }

    /// Eq. 1 without `D_L ω_L` and `f`: `τ = H(q) q̈ + b(q, q̇) + c(q)`, N·m, by RNEA.
    /// `q` rad, `qd` rad/s, `qdd` rad/s².
    pub fn inverse_dynamics(
        &self,
        q: &SVector<T, N>,
        qd: &SVector<T, N>,
        qdd: &SVector<T, N>,
    ) -> SVector<T, N> {
        self.rnea::<T, ONE_STATE_IN_PLACE>(
            &arr(q),
            &arr(qd),
            Some(&arr(qdd)),
            splat_v(&-self.gravity),
        )
        .into()
    }

    /// [`LinkChain::inverse_dynamics`] at one state `(q, q̇)` for two accelerations
    /// `qdd[0]`, `qdd[1]` (rad/s²): one forward pass computes what does not depend on
    /// `q̈` once (the joint rotations, `ω`, the velocity-product terms `ω × (ω × p)`,
    /// `ω × a q̇`, `ω × (ω × h)`, `ω × Ī ω`), the rest per acceleration. Each result gets
    /// exactly the operations of [`LinkChain::inverse_dynamics`], so the same values bit for
    /// bit (what the momentum observer's second pass needs: [`ManipulatorModel::inverse_dynamics_pair`]).
    pub fn inverse_dynamics_pair(
        &self,
        q: &SVector<T, N>,
        qd: &SVector<T, N>,
        qdd: [&SVector<T, N>; 2],
    ) -> [SVector<T, N>; 2] {
        let (q, qd) = (arr(q), arr(qd));
        let qdd = [arr(qdd[0]), arr(qdd[1])];
        /// What link `i`'s parent gives both accelerations.
        #[derive(Clone, Copy)]
        enum Parent<T> {
            /// Link 0: its origin acceleration (the base is at rest).
            Base(V3<T>),
            /// The parent's origin offset `p`, `ω × (ω × p)` and `(ω_in × a) q̇`.
            Moving { p: V3<T>, wwp: V3<T>, wa: V3<T> },
        }
        let zero = T::zero();
        let base_acc: V3<T> = splat_v(&-self.gravity);
        // The parent's ω (shared), α and origin acceleration (one per acceleration).
        let mut w = [zero; 3];
        let mut dw = [[zero; 3]; 2];
        let mut acc = [base_acc; 2];
        // Per link: its rotation, and per acceleration its net force and moment.
        let link_pair = |i: usize| {
            let link = &self.links[i];
            let pre = &self.pre[i];
            let (s, c) = q[i].sin_cos_fast();
            let r = pre.joint_rotation(s, c);
            let h = splat_v(&pre.first_moment);
            let m = link.mass;
            let (w_i, parent) = if i == 0 {
                // The base is at rest (ω = α = 0), as in `rnea`: the same origin
                // acceleration for both.
                (
                    r.axis_times(&link.axis, qd[i]),
                    Parent::Base(r.in_child(base_acc)),
                )
            } else {
                let p = splat_v(&link.origin_translation);
                let wwp = cross(w, cross(w, p));
                let w_in = r.in_child(w);
                let wa = r.add_cross_axis(&link.axis, [zero; 3], w_in, qd[i]);
                (
                    r.add_axis(&link.axis, w_in, qd[i]),
                    Parent::Moving { p, wwp, wa },
                )
            };
            let wwh = cross(w_i, cross(w_i, h));
            let wiw = cross(w_i, pre.inertia_times(w_i));
            let mut force = [[zero; 3]; 2];
            let mut moment = [[zero; 3]; 2];
            for k in 0..2 {
                let (acc_i, dw_i) = match parent {
                    Parent::Base(acc_i) => (acc_i, r.axis_times(&link.axis, qdd[k][i])),
                    Parent::Moving { p, wwp, wa } => {
                        let acc_parent = add(add(acc[k], cross(dw[k], p)), wwp);
                        let dw_in = r.add_axis(&link.axis, r.in_child(dw[k]), qdd[k][i]);
                        (r.in_child(acc_parent), add(dw_in, wa))
                    }
                };
                force[k] = add(add(scale(acc_i, m), cross(dw_i, h)), wwh);
                moment[k] = add(add(pre.inertia_times(dw_i), wiw), cross(h, acc_i));
                dw[k] = dw_i;
                acc[k] = acc_i;
            }
            w = w_i;
            (r, force, moment)
        };
        let none = JointRotation::placeholder(zero);
        let links =
            collect::<_, N, ONE_STATE_IN_PLACE>((none, [[zero; 3]; 2], [[zero; 3]; 2]), link_pair);
        // The backward pass, per acceleration (as `backward`).
        let mut tau = [[zero; N]; 2];
        let mut f_child = [[zero; 3]; 2];
        let mut n_child = [[zero; 3]; 2];
        for i in (0..N).rev() {
            let (r, force, moment) = &links[i];
            let p = splat_v(&self.links[i].origin_translation);
            for k in 0..2 {
                let f = add(force[k], f_child[k]);
                let n = add(moment[k], n_child[k]);
                tau[k][i] = r.axis_dot(&self.links[i].axis, n);
                if i > 0 {
                    let f_parent = r.in_parent(f);
                    n_child[k] = add(r.in_parent(n), cross(p, f_parent));
                    f_child[k] = f_parent;
                }
            }
        }
        [tau[0].into(), tau[1].into()]
    }

    /// [`LinkChain::inverse_dynamics`] of one state per lane of `L` (for example
    /// [`Lanes`]): `q[i]` holds joint `i` of every state. Lane by lane the same
    /// operations as the one-state call, so the same values bit for bit.
    #[inline(always)]
    pub fn inverse_dynamics_lanes<L: Lane<T>>(
        &self,
        q: &[L; N],
        qd: &[L; N],
        qdd: &[L; N],
    ) -> [L; N] {
        self.rnea::<L, true>(q, qd, Some(qdd), splat_v(&-self.gravity))
    }

    /// `H(θ_L)` of eq. 1: the joint-space inertia matrix, kg·m², by CRBA. Symmetric;
    /// positive definite when every joint moves some inertia.
    pub fn mass_matrix(&self, q: &SVector<T, N>) -> SMatrix<T, N, N> {
        let hm = self.mass_matrix_lanes(&arr(q));
        SMatrix::from_fn(|i, j| hm[i][j])
    }

    /// [`LinkChain::mass_matrix`] of one state per lane of `L` (see
    /// [`LinkChain::inverse_dynamics_lanes`]), by rows: `H[i][j]`.
    #[inline(always)]
    pub fn mass_matrix_lanes<L: Lane<T>>(&self, q: &[L; N]) -> [[L; N]; N] {
        let zero = L::splat(T::zero());
        // `parent_R_i` for i >= 1 (`H` does not depend on the base joint's angle).
        let mut rot: [M3<L>; N] = [[[zero; 3]; 3]; N];
        for i in 1..N {
            let (s, c) = q[i].sin_cos();
            rot[i] = self.pre[i].rotation(s, c);
        }
        // Composite first moment and inertia about each link origin, link frame.
        let mut comp_h = [[zero; 3]; N];
        let mut comp_i = [[[zero; 3]; 3]; N];
        let mut child_m = T::zero();
        let mut child_h = [zero; 3];
        let mut child_i = [[zero; 3]; 3];
        for i in (0..N).rev() {
            let m = self.links[i].mass + child_m;
            let h = add(splat_v(&self.pre[i].first_moment), child_h);
            let own = splat_m(&self.pre[i].inertia_origin);
            let ibar = [
                add(own[0], child_i[0]),
                add(own[1], child_i[1]),
                add(own[2], child_i[2]),
            ];
            comp_h[i] = h;
            comp_i[i] = ibar;
            if i == 0 {
                break;
            }
            // Express the composite body in the parent frame about the parent origin:
            // `R Ī Rᵀ - p gᵀ - g pᵀ - m p pᵀ + (2 g·p + m |p|²) 1` with `g = R h`.
            let r = &rot[i];
            let p = self.links[i].origin_translation;
            let g = mul_mv(r, h);
            let rir = mul_mt(&mul_mm(r, &ibar), r);
            let gp = dot(g, splat_v(&p));
            let diag = gp + gp + L::splat(p.norm_squared() * m);
            let e = |a: usize, b: usize| {
                rir[a][b]
                    - L::splat(p[a]) * g[b]
                    - L::splat(p[b]) * g[a]
                    - L::splat(p[a] * p[b] * m)
            };
            child_i = [
                [e(0, 0) + diag, e(0, 1), e(0, 2)],
                [e(1, 0), e(1, 1) + diag, e(1, 2)],
                [e(2, 0), e(2, 1), e(2, 2) + diag],
            ];
            child_h = add(g, splat_v(&(p * m)));
            child_m = m;
        }
        let mut hm = [[zero; N]; N];
        for i in 0..N {
            let a = splat_v(&self.links[i].axis);
            // Wrench that a unit acceleration of joint i needs from the composite body i.
            let mut f = cross(a, comp_h[i]);
            let mut n = mul_mv(&comp_i[i], a);
            hm[i][i] = dot(a, n);
            let mut j = i;
            while j > 0 {
                let r = &rot[j];
                let f_parent = mul_mv(r, f);
                let p = splat_v(&self.links[j].origin_translation);
                n = add(mul_mv(r, n), cross(p, f_parent));
                f = f_parent;
                j -= 1;
                let hji = dot(splat_v(&self.links[j].axis), n);
                hm[j][i] = hji;
                hm[i][j] = hji;
            }
        }
        hm
    }

    /// `b(θ_L, ω_L)` of eq. 1: Coriolis and centrifugal torques, N·m (RNEA without
    /// gravity and with `q̈ = 0`). Quadratic in `qd` (rad/s).
    pub fn bias(&self, q: &SVector<T, N>, qd: &SVector<T, N>) -> SVector<T, N> {
        self.rnea::<T, ONE_STATE_IN_PLACE>(&arr(q), &arr(qd), None, [T::zero(); 3])
            .into()
    }

    /// [`LinkChain::bias`] of one state per lane of `L` (see
    /// [`LinkChain::inverse_dynamics_lanes`]).
    #[inline(always)]
    pub fn bias_lanes<L: Lane<T>>(&self, q: &[L; N], qd: &[L; N]) -> [L; N] {
        self.rnea::<L, true>(q, qd, None, [L::splat(T::zero()); 3])
    }

    /// `c(θ_L)` of eq. 1: gravity torques, N·m (the torque that holds the chain at rest).
    ///
    /// The RNEA at rest (`q̇ = q̈ = 0`), with the terms that vanish there left out: every
    /// `ω` and `α` is zero, so each link's net wrench is `F = m a_O`, `N_O = h × a_O`. The
    /// omitted terms are exact zeros, so the result equals
    /// `inverse_dynamics(q, 0, 0)` value for value (at most the sign of a zero differs),
    /// in about half the operations.
    pub fn gravity_torque(&self, q: &SVector<T, N>) -> SVector<T, N> {
        self.gravity_pass::<T, ONE_STATE_IN_PLACE>(&arr(q)).into()
    }

    /// [`LinkChain::gravity_torque`] of one state per lane of `L` (see
    /// [`LinkChain::inverse_dynamics_lanes`]).
    #[inline(always)]
    pub fn gravity_torque_lanes<L: Lane<T>>(&self, q: &[L; N]) -> [L; N] {
        self.gravity_pass::<L, true>(q)
    }

    /// [`LinkChain::gravity_torque`]; `IN_PLACE`: see [`Self::per_link`].
    #[inline(always)]
    fn gravity_pass<L: Lane<T>, const IN_PLACE: bool>(&self, q: &[L; N]) -> [L; N] {
        let mut acc = splat_v(&-self.gravity);
        let links = Self::per_link::<L, IN_PLACE>(
            #[inline(always)]
            |i| {
                let (s, c) = q[i].sin_cos();
                let r = self.pre[i].joint_rotation(s, c);
                let acc_i = r.in_child(acc);
                acc = acc_i;
                (
                    r,
                    scale(acc_i, L::splat(self.links[i].mass)),
                    cross(splat_v(&self.pre[i].first_moment), acc_i),
                )
            },
        );
        self.backward(&links)
    }

    /// `f(ω_L)` of eq. 1: smoothed Coulomb friction `f_c v / (|v| + v_s)` per joint, N·m.
    /// Odd and continuous in `v` (rad/s), tends to `±f_c` for `|v| >> v_s`.
    pub fn coulomb_friction(&self, qd: &SVector<T, N>) -> SVector<T, N> {
        let mut f = SVector::<T, N>::zeros();
        for i in 0..N {
            f[i] = smoothed_coulomb(self.links[i].coulomb, qd[i], self.coulomb_speed);
        }
        f
    }

    /// The same chain with every link mass and inertia scaled by `mass_scale` (so `H`,
    /// `b` and `c` of eq. 1 scale by it) and every Coulomb magnitude by `friction_scale`
    /// (both dimensionless, finite, >= 0): a deliberately wrong controller model.
    pub fn perturbed(&self, mass_scale: T, friction_scale: T) -> Result<Self, Error> {
        check_non_negative(mass_scale.to_f64(), "perturbed.mass_scale")?;
        check_non_negative(friction_scale.to_f64(), "perturbed.friction_scale")?;
        let mut links = self.links;
        for l in links.iter_mut() {
            l.mass *= mass_scale;
            l.inertia *= mass_scale;
            l.coulomb *= friction_scale;
        }
        Self::new(links, self.gravity, self.coulomb_speed)
    }

    /// The same chain carrying a payload: a point mass `mass` (kg, >= 0) at `position`
    /// (m, in the last link frame), merged into the last link's mass, centre of mass and
    /// inertia (parallel-axis theorem). Fails with `"payload.link"` for an empty chain.
    pub fn with_payload(&self, mass: T, position: Vector3<T>) -> Result<Self, Error> {
        check_non_negative(mass.to_f64(), "payload.mass")?;
        if !all_finite(&position) {
            return Err(Error::NonFinite("payload.position"));
        }
        let mut links = self.links;
        let Some(last) = links.last_mut() else {
            return Err(Error::OutOfRange("payload.link"));
        };
        // Merge in f64 (construction time).
        let m1 = last.mass.to_f64();
        let m2 = mass.to_f64();
        let m = m1 + m2;
        let c1 = last.com.map(|x| x.to_f64());
        let p = position.map(|x| x.to_f64());
        if m > 0.0 {
            let c = (c1 * m1 + p * m2) / m;
            let shift = |d: Vector3<f64>, mi: f64| {
                (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * mi
            };
            let i = to_f64_mat3(&last.inertia) + shift(c1 - c, m1) + shift(p - c, m2);
            last.mass = T::of(m);
            last.com = c.map(|x| T::of(x));
            last.inertia = i.map(|x| T::of(x));
        }
        Self::new(links, self.gravity, self.coulomb_speed)
    }

    /// The same chain in another scalar type (no re-validation; see the module docs).
    pub fn cast<U: Real>(&self) -> LinkChain<U, N> {
        LinkChain {
            links: self.links.map(|l| l.cast()),
            pre: self.pre.map(|p| p.cast()),
            gravity: self.gravity.map(|x| U::of(x.to_f64())),
            coulomb_speed: U::of(self.coulomb_speed.to_f64()),
        }
    }
}

/// What the controller needs of a manipulator model (eq. 1 and the feed-forward and
/// observer of eq. 5). Implemented by [`LinkChain`] and [`DecoupledJoints`].
pub trait ManipulatorModel<T: Real, const N: usize> {
    /// `H(θ_L) dω_L/dt + b(θ_L, ω_L) + c(θ_L)` of eq. 1, N·m (link side): `q` rad,
    /// `qd` rad/s, `qdd` rad/s².
    fn inverse_dynamics(
        &self,
        q: &SVector<T, N>,
        qd: &SVector<T, N>,
        qdd: &SVector<T, N>,
    ) -> SVector<T, N>;
    /// Coulomb friction `f(ω_L)` of eq. 1, N·m, for joint speeds `qd` (rad/s).
    fn coulomb_friction(&self, qd: &SVector<T, N>) -> SVector<T, N>;
    /// [`ManipulatorModel::inverse_dynamics`] at one state for two accelerations, the
    /// same values bit for bit as two calls (a model may share the work that does not
    /// depend on `qdd`, as [`LinkChain::inverse_dynamics_pair`] does).
    #[inline]
    fn inverse_dynamics_pair(
        &self,
        q: &SVector<T, N>,
        qd: &SVector<T, N>,
        qdd: [&SVector<T, N>; 2],
    ) -> [SVector<T, N>; 2] {
        [
            self.inverse_dynamics(q, qd, qdd[0]),
            self.inverse_dynamics(q, qd, qdd[1]),
        ]
    }
}

impl<T: Real, const N: usize> ManipulatorModel<T, N> for LinkChain<T, N> {
    #[inline]
    fn inverse_dynamics(
        &self,
        q: &SVector<T, N>,
        qd: &SVector<T, N>,
        qdd: &SVector<T, N>,
    ) -> SVector<T, N> {
        LinkChain::inverse_dynamics(self, q, qd, qdd)
    }
    #[inline]
    fn coulomb_friction(&self, qd: &SVector<T, N>) -> SVector<T, N> {
        LinkChain::coulomb_friction(self, qd)
    }
    #[inline]
    fn inverse_dynamics_pair(
        &self,
        q: &SVector<T, N>,
        qd: &SVector<T, N>,
        qdd: [&SVector<T, N>; 2],
    ) -> [SVector<T, N>; 2] {
        if SHARED_PAIR {
            LinkChain::inverse_dynamics_pair(self, q, qd, qdd)
        } else {
            [
                LinkChain::inverse_dynamics(self, q, qd, qdd[0]),
                LinkChain::inverse_dynamics(self, q, qd, qdd[1]),
            ]
        }
    }
}

/// N independent joints: diagonal constant inertia, constant gravity/load torque and
/// smoothed Coulomb friction, the model of the no_std reference plant. Eq. 1 with
/// `H = diag(inertia)`, `b = 0`, `c = load_torque`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DecoupledJoints<T, const N: usize> {
    /// Diagonal of `H`, kg·m² (link side), > 0.
    pub inertia: SVector<T, N>,
    /// Constant `c` (gravity or load torque), N·m (link side).
    pub load_torque: SVector<T, N>,
    /// Coulomb magnitudes `f_c`, N·m (link side), >= 0.
    pub coulomb: SVector<T, N>,
    /// Smoothing speed `v_s` of the Coulomb friction, rad/s, > 0.
    pub coulomb_speed: T,
}

impl<T: Real, const N: usize> DecoupledJoints<T, N> {
    /// Validates: `inertia > 0` (kg·m²), `load_torque` finite (N·m), `coulomb >= 0` (N·m),
    /// `coulomb_speed > 0` (rad/s). Errors name `"decoupled.inertia"`,
    /// `"decoupled.load_torque"`, `"decoupled.coulomb"`, `"decoupled.coulomb_speed"`.
    pub fn new(
        inertia: SVector<T, N>,
        load_torque: SVector<T, N>,
        coulomb: SVector<T, N>,
        coulomb_speed: T,
    ) -> Result<Self, Error> {
        for x in inertia.iter() {
            check_positive(x.to_f64(), "decoupled.inertia")?;
        }
        if !all_finite(&load_torque) {
            return Err(Error::NonFinite("decoupled.load_torque"));
        }
        for x in coulomb.iter() {
            check_non_negative(x.to_f64(), "decoupled.coulomb")?;
        }
        check_positive(coulomb_speed.to_f64(), "decoupled.coulomb_speed")?;
        Ok(DecoupledJoints {
            inertia,
            load_torque,
            coulomb,
            coulomb_speed,
        })
    }

    /// The same joints in another scalar type (no re-validation).
    pub fn cast<U: Real>(&self) -> DecoupledJoints<U, N> {
        let f = |x: T| U::of(x.to_f64());
        DecoupledJoints {
            inertia: self.inertia.map(f),
            load_torque: self.load_torque.map(f),
            coulomb: self.coulomb.map(f),
            coulomb_speed: f(self.coulomb_speed),
        }
    }
}

impl<T: Real, const N: usize> ManipulatorModel<T, N> for DecoupledJoints<T, N> {
    /// `diag(inertia) q̈ + load_torque`, N·m (eq. 1 with `b = 0`, constant `c`).
    #[inline]
    fn inverse_dynamics(
        &self,
        _q: &SVector<T, N>,
        _qd: &SVector<T, N>,
        qdd: &SVector<T, N>,
    ) -> SVector<T, N> {
        self.inertia.component_mul(qdd) + self.load_torque
    }
    /// `f_c v / (|v| + v_s)` per joint, N·m.
    #[inline]
    fn coulomb_friction(&self, qd: &SVector<T, N>) -> SVector<T, N> {
        let mut f = SVector::<T, N>::zeros();
        for i in 0..N {
            f[i] = smoothed_coulomb(self.coulomb[i], qd[i], self.coulomb_speed);
        }
        f
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 4-link chain with one joint of each form: about x, y and z with `E = 1`, and one
    /// with a tilted origin (general); every `Ī` full (inertia and centre of mass off the
    /// axes) but the last, which is diagonal.
    fn mixed_chain<T: Real>() -> LinkChain<T, 4> {
        let v = |x: f64, y: f64, z: f64| Vector3::new(T::of(x), T::of(y), T::of(z));
        let inertia = |d: f64, o: f64| {
            Matrix3::new(d, o, -o, o, 1.3 * d, 0.5 * o, -o, 0.5 * o, 1.1 * d).map(T::of)
        };
        let link = |rot: Matrix3<T>, p: Vector3<T>, axis: Vector3<T>, m: f64, c: Vector3<T>| {
            let off = if c[1] == T::zero() && c[2] == T::zero() {
                0.0
            } else {
                0.001 * m
            };
            Link {
                origin_rotation: rot,
                origin_translation: p,
                axis,
                mass: T::of(m),
                com: c,
                inertia: inertia(0.02 * m, off),
                coulomb: T::of(0.5),
            }
        };
        let tilted = LinkChain::<T, 4>::rotation_from_rpy(T::of(0.2), T::of(-0.3), T::of(0.1));
        LinkChain::new(
            [
                link(
                    Matrix3::identity(),
                    v(0.0, 0.0, 0.1),
                    v(0.0, 0.0, 1.0),
                    4.0,
                    v(0.01, -0.02, 0.12),
                ),
                link(
                    Matrix3::identity(),
                    v(0.0, 0.25, 0.0),
                    v(0.0, -1.0, 0.0),
                    2.5,
                    v(0.2, 0.01, -0.015),
                ),
                link(
                    tilted,
                    v(0.4, -0.01, 0.02),
                    v(0.0, 0.8, 0.6),
                    1.2,
                    v(0.15, 0.0, 0.02),
                ),
                link(
                    Matrix3::identity(),
                    v(0.3, 0.0, 0.0),
                    v(1.0, 0.0, 0.0),
                    0.8,
                    v(0.05, 0.0, 0.0),
                ),
            ],
            v(0.0, 0.0, -9.81),
            T::of(0.05),
        )
        .expect("valid chain")
    }

    /// The same chain with every joint in the general form.
    fn all_general<T: Real, const N: usize>(chain: &LinkChain<T, N>) -> LinkChain<T, N> {
        let mut general = *chain;
        for p in general.pre.iter_mut() {
            p.form = RotationForm::General;
            p.inertia_diagonal = false;
        }
        general
    }

    #[test]
    fn the_forms_are_found_exactly() {
        let chain = mixed_chain::<f64>();
        let forms = chain.pre.map(|p| p.form);
        assert_eq!(
            forms,
            [
                RotationForm::PlaneZ { negative: false },
                RotationForm::PlaneY { negative: true },
                RotationForm::General,
                RotationForm::PlaneX { negative: false }
            ]
        );
        let arm = crate::example::arm3::<f64>().expect("valid");
        let forms = arm.pre.map(|p| p.form);
        assert_eq!(
            forms,
            [
                RotationForm::PlaneZ { negative: false },
                RotationForm::PlaneY { negative: false },
                RotationForm::PlaneY { negative: false }
            ]
        );
        assert_eq!(arm.pre.map(|p| p.inertia_diagonal), [true; 3]);
        assert_eq!(
            chain.pre.map(|p| p.inertia_diagonal),
            [false, false, false, true]
        );
        // An axis off a coordinate axis, or an origin rotation off the identity, by a
        // hair is general; a negative coordinate axis is a plane form.
        let y = RotationForm::of(&Matrix3::<f64>::identity(), &Vector3::new(1e-300, 1.0, 0.0));
        assert_eq!(y, RotationForm::General);
        let mut e = Matrix3::<f64>::identity();
        e[(0, 1)] = f64::EPSILON;
        assert_eq!(RotationForm::of(&e, &Vector3::z()), RotationForm::General);
        assert_eq!(
            RotationForm::of(&Matrix3::<f64>::identity(), &-Vector3::x()),
            RotationForm::PlaneX { negative: true }
        );
    }

    /// Every recursion gives the same values with the plane forms as with the general
    /// form (`==`: at most the sign of a zero may differ), one state and lanes, f64 and
    /// f32, over 500 random states.
    #[test]
    fn plane_rotations_give_the_general_values() {
        fn check<T: Real>(seed: u64) {
            let chain = mixed_chain::<T>();
            let general = all_general(&chain);
            let mut state = seed;
            let mut draw = |s: f64| {
                SVector::<T, 4>::from_fn(|_, _| {
                    state = state
                        .wrapping_mul(6_364_136_223_846_793_005)
                        .wrapping_add(1_442_695_040_888_963_407);
                    T::of(s * (2.0 * ((state >> 11) as f64 / (1u64 << 53) as f64) - 1.0))
                })
            };
            for _ in 0..500 {
                let (q, qd, a, b) = (draw(4.0), draw(3.0), draw(10.0), draw(1e3));
                assert_eq!(
                    chain.inverse_dynamics(&q, &qd, &a),
                    general.inverse_dynamics(&q, &qd, &a)
                );
                assert_eq!(chain.bias(&q, &qd), general.bias(&q, &qd));
                assert_eq!(chain.gravity_torque(&q), general.gravity_torque(&q));
                assert_eq!(
                    chain.inverse_dynamics_pair(&q, &qd, [&a, &b]),
                    general.inverse_dynamics_pair(&q, &qd, [&a, &b])
                );
                let lanes = |v: &SVector<T, 4>| -> [Lanes<T, 2>; 4] {
                    core::array::from_fn(|i| Lanes([v[i], -v[i]]))
                };
                let (lq, lqd, la) = (lanes(&q), lanes(&qd), lanes(&a));
                assert_eq!(
                    chain.inverse_dynamics_lanes(&lq, &lqd, &la),
                    general.inverse_dynamics_lanes(&lq, &lqd, &la)
                );
                assert_eq!(chain.bias_lanes(&lq, &lqd), general.bias_lanes(&lq, &lqd));
                assert_eq!(
                    chain.gravity_torque_lanes(&lq),
                    general.gravity_torque_lanes(&lq)
                );
            }
        }
        check::<f64>(1);
        check::<f32>(2);
    }
}
