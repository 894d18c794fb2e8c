//! Floating-base mechanisms: configurations on `SE(3) × Rⁿ`, the [`FloatingMechanism`] trait,
//! integrators on the manifold, and rigid bilateral contacts ([`contact_dynamics`]).
//!
//! # Conventions (Pinocchio's free-flyer)
//!
//! The conventions are those of a Pinocchio model whose root joint is a `JointModelFreeFlyer`
//! followed by `n` one-degree-of-freedom joints, so that every vector compares entry by entry:
//!
//! ```text
//! q = [x, y, z, qx, qy, qz, qw, θ₁ … θₙ] ∈ R^NQ,   NQ = 7 + n
//! v = [v_lin (3), ω (3), θ̇₁ … θ̇ₙ]          ∈ R^NV,   NV = 6 + n
//! τ = [f (3), m (3), τ₁ … τₙ]               ∈ R^NV
//! ```
//!
//! - `p = (x, y, z)` is the base origin in the world, `(qx, qy, qz, qw)` the base orientation
//!   as a unit quaternion, **scalar last**; the base pose is `M = (R(q), p)` with `R` the
//!   rotation from base to world coordinates ([`base_rotation`]).
//! - `v_lin` is the velocity of the base origin and `ω` the angular velocity, both in **base
//!   coordinates**: `ṗ = R v_lin`, `Ṙ = R [ω]×`, quaternion rate `q̇uat = ½ quat ⊗ (ω, 0)`.
//! - accelerations are `v̇`, the time derivatives of these base-frame components (Pinocchio's
//!   `a`, the spatial acceleration in the base frame, not the classical one);
//! - `τ` rows 0–5 are the wrench applied to the base, force then moment about the base origin,
//!   in base coordinates; rows 6… are the joint torques.
//!
//! The configuration space is a manifold: `q + v dt` is meaningless for the base, so positions
//! advance by [`integrate`] (`q ⊕ v`, the exponential map of `SE(3)`) and two configurations
//! are compared by [`difference`] (`q₁ ⊖ q₀`, the logarithm). The equation of motion is
//!
//! ```text
//! H(q) v̇ + B(q, v) = τ (+ Jᵀ λ with contacts)
//! ```
//!
//! with `H` the `NV × NV` mass matrix in the velocity coordinates above.
//!
//! # Spherical joints: configuration layouts
//!
//! A spherical joint (Pinocchio's `JointModelSpherical`) adds a unit quaternion `[qx, qy, qz,
//! qw]` (4 entries) to `q` and the child's angular velocity relative to its parent, in the child
//! frame (3 entries), to `v` and `τ`, wherever it is in the tree, with or without a floating
//! base. Where the quaternions are is a layout, a list of [`QuaternionJoint`]s (the generated
//! `CONFIGURATION`, [`FloatingMechanism::CONFIGURATION`]); [`integrate_with`],
//! [`difference_with`], [`normalize_with`], [`check_configuration_with`] and [`neutral_with`]
//! take one (a spherical joint integrates as `quat ⊗ exp3(ω)`), the trait's methods and the
//! integrators below use the mechanism's. The free functions without `_with` ([`integrate`],
//! [`difference`], [`normalize`], [`check_configuration`], [`neutral`], [`base_rotation`]) are
//! the free-flyer layout `q = [p, quat, θ]` ([`FREE_FLYER_LAYOUT`]).
//!
//! # Sizes
//!
//! Every function that takes both a configuration and a velocity checks at compile time that
//! `NQ = NV + 1` and `NV ≥ 6`; those that take only a configuration check `NQ ≥ 7`. A
//! mismatch does not build (error E0080 where the function is instantiated; being
//! post-monomorphisation, it is reported by `cargo build`, not by `cargo check`):
//!
//! ```compile_fail,E0080
//! use cogdyn_runtime::floating::integrate;
//! use nalgebra::SVector;
//! // NQ = 7 needs NV = 6, not 7.
//! let _ = integrate(&SVector::<f64, 7>::zeros(), &SVector::<f64, 7>::zeros());
//! ```
//!
//! while the right sizes do:
//!
//! ```
//! use cogdyn_runtime::floating::{difference, integrate, neutral};
//! use nalgebra::SVector;
//! let q = neutral::<f64, 8>();                          // free flyer + one joint
//! let v = SVector::<f64, 7>::from([0.1, 0.0, 0.0, 0.0, 0.0, 0.5, 1.0]);
//! let q1 = integrate(&q, &v);
//! assert!((difference(&q, &q1) - v).abs().max() < 1e-15);
//! ```
//!
//! Everything is on the stack and nothing panics; no routine allocates.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3, Vector4};

use crate::integrate::{ControlOutput, at_time};
use crate::solve::Ldlt;
use crate::{DynamicsError, Real, check_finite};

/// `NQ = NV + 1` and `NV ≥ 6`, at compile time (post-monomorphisation).
#[inline(always)]
fn check_sizes<const NQ: usize, const NV: usize>() {
    const {
        assert!(
            NQ == NV + 1 && NV >= 6,
            "a floating base needs NQ = NV + 1 and NV >= 6 (q = [p, quat, θ], v = [v_lin, ω, θ̇])"
        )
    }
}

/// `NQ ≥ 7`, at compile time.
#[inline(always)]
fn check_nq<const NQ: usize>() {
    const {
        assert!(
            NQ >= 7,
            "a floating-base configuration needs NQ >= 7 (q = [p, quat, θ])"
        )
    }
}

/// Below `θ² < SERIES_THETA2` (`θ < 10⁻²`) the trigonometric coefficients of `exp` and `log`
/// are evaluated by their Taylor series in `θ²` (up to `θ⁶`, truncation below `10⁻²⁰`
/// relative), so they stay accurate at tiny angles, are exact at zero, and remain smooth for
/// dual numbers (no `√` of zero).
const SERIES_THETA2: f64 = 1e-4;

/// `(x, y, z)` of `q`.
#[inline]
fn position<T: Real, const NQ: usize>(q: &SVector<T, NQ>) -> Vector3<T> {
    Vector3::new(q[0], q[1], q[2])
}

/// `(qx, qy, qz, qw)` of `q`.
#[inline]
fn quaternion<T: Real, const NQ: usize>(q: &SVector<T, NQ>) -> Vector4<T> {
    Vector4::new(q[3], q[4], q[5], q[6])
}

/// Hamilton product `a ⊗ b` of scalar-last quaternions:
/// `(a_w b_v + b_w a_v + a_v × b_v, a_w b_w − a_v · b_v)`.
#[inline]
fn quat_mul<T: Real>(a: &Vector4<T>, b: &Vector4<T>) -> Vector4<T> {
    let (av, aw) = (Vector3::new(a[0], a[1], a[2]), a[3]);
    let (bv, bw) = (Vector3::new(b[0], b[1], b[2]), b[3]);
    let v = bv * aw + av * bw + av.cross(&bv);
    Vector4::new(v[0], v[1], v[2], aw * bw - av.dot(&bv))
}

/// Rotation matrix of a scalar-last quaternion by Eigen's formula (exact for unit norm):
///
/// ```text
/// R = [ 1 − 2(y² + z²)   2(xy − wz)       2(xz + wy)
///       2(xy + wz)       1 − 2(x² + z²)   2(yz − wx)
///       2(xz − wy)       2(yz + wx)       1 − 2(x² + y²) ]
/// ```
#[inline]
fn quat_to_matrix<T: Real>(q: &Vector4<T>) -> Matrix3<T> {
    let two = T::lit(2.0);
    let (x, y, z, w) = (q[0], q[1], q[2], q[3]);
    let (tx, ty, tz) = (two * x, two * y, two * z);
    let (twx, twy, twz) = (tx * w, ty * w, tz * w);
    let (txx, txy, txz) = (tx * x, ty * x, tz * x);
    let (tyy, tyz, tzz) = (ty * y, tz * y, tz * z);
    let one = T::one();
    Matrix3::new(
        one - (tyy + tzz),
        txy - twz,
        txz + twy,
        txy + twz,
        one - (txx + tzz),
        tyz - twx,
        txz - twy,
        tyz + twx,
        one - (txx + tyy),
    )
}

/// `SE(3)` exponential of the body twist `(u, ω)`: the rotation as the quaternion
/// `exp3(ω) = (sin(θ/2)/θ · ω, cos(θ/2))` and the translation `V(ω) u`, with `θ = ‖ω‖` and
/// the left Jacobian of `SO(3)`
///
/// ```text
/// V(ω) = I + (1 − cos θ)/θ² [ω]× + (θ − sin θ)/θ³ [ω]×².
/// ```
///
/// `(1 − cos θ)/θ² = 2 (sin(θ/2)/θ)²` has no cancellation; the other coefficients are series
/// below [`SERIES_THETA2`].
fn exp6<T: Real>(u: &Vector3<T>, w: &Vector3<T>) -> (Vector4<T>, Vector3<T>) {
    let th2 = w.norm_squared();
    let (sinc_half, cos_half, b) = if th2 < T::lit(SERIES_THETA2) {
        let t4 = th2 * th2;
        let t6 = t4 * th2;
        (
            // sin(θ/2)/θ = ½ (1 − θ²/24 + θ⁴/1920 − θ⁶/322560)
            T::lit(0.5)
                * (T::one() - th2 / T::lit(24.0) + t4 / T::lit(1920.0) - t6 / T::lit(322_560.0)),
            // cos(θ/2) = 1 − θ²/8 + θ⁴/384 − θ⁶/46080
            T::one() - th2 / T::lit(8.0) + t4 / T::lit(384.0) - t6 / T::lit(46_080.0),
            // (θ − sin θ)/θ³ = 1/6 − θ²/120 + θ⁴/5040 − θ⁶/362880
            T::one() / T::lit(6.0) - th2 / T::lit(120.0) + t4 / T::lit(5040.0)
                - t6 / T::lit(362_880.0),
        )
    } else {
        let th = th2.sqrt();
        let (s, c) = (th * T::lit(0.5)).sin_cos();
        (s / th, c, (th - th.sin()) / (th2 * th))
    };
    let a = T::lit(2.0) * sinc_half * sinc_half;
    let wu = w.cross(u);
    let t = u + wu * a + w.cross(&wu) * b;
    let v = w * sinc_half;
    (Vector4::new(v[0], v[1], v[2], cos_half), t)
}

/// `SE(3)` logarithm of the relative pose `(dq, t)` (rotation as a quaternion, any sign):
/// `ω = θ n` with `θ ∈ [0, π]` from `dq` taken with `dq_w ≥ 0`, `θ = 2 atan2(‖dq_v‖, dq_w)`,
/// and `u = V(ω)⁻¹ t`,
///
/// ```text
/// V(ω)⁻¹ = I − ½ [ω]× + (1 − (θ/2) cot(θ/2))/θ² [ω]×²,
/// ```
///
/// with series below [`SERIES_THETA2`] (`θ/‖dq_v‖` by the series of `atan`, the last
/// coefficient `1/12 + θ²/720 + θ⁴/30240 + θ⁶/1209600`).
fn log6<T: Real>(dq: &Vector4<T>, t: &Vector3<T>) -> (Vector3<T>, Vector3<T>) {
    let dq = if dq[3] < T::zero() { -dq } else { *dq };
    let xyz = Vector3::new(dq[0], dq[1], dq[2]);
    let w = dq[3];
    let s2 = xyz.norm_squared();
    let (factor, c) = if s2 < T::lit(SERIES_THETA2) * w * w {
        // θ/s = 2 atan(s/w)/s = (2/w)(1 − r/3 + r²/5 − r³/7), r = (s/w)².
        let r = s2 / (w * w);
        let f = T::lit(2.0) / w
            * (T::one() - r / T::lit(3.0) + r * r / T::lit(5.0) - r * r * r / T::lit(7.0));
        let th2 = f * f * s2;
        let t4 = th2 * th2;
        let c = T::one() / T::lit(12.0)
            + th2 / T::lit(720.0)
            + t4 / T::lit(30_240.0)
            + t4 * th2 / T::lit(1_209_600.0);
        (f, c)
    } else {
        let s = s2.sqrt();
        let half = s.atan2(w);
        let th = T::lit(2.0) * half;
        (th / s, (T::one() - half * w / s) / (th * th))
    };
    let omega = xyz * factor;
    let wt = omega.cross(t);
    let u = t - wt * T::lit(0.5) + omega.cross(&wt) * c;
    (u, omega)
}

/// The neutral configuration: base at the origin, identity orientation `(0, 0, 0, 1)`, all
/// joints zero (Pinocchio's `neutral`).
pub fn neutral<T: Real, const NQ: usize>() -> SVector<T, NQ> {
    check_nq::<NQ>();
    let mut q = SVector::<T, NQ>::zeros();
    q[6] = T::one();
    q
}

/// The base rotation `R(q)` (base to world coordinates) of the quaternion
/// `(qx, qy, qz, qw) = q[3..7]`, by Eigen's formula, which assumes unit norm:
///
/// ```text
/// R = [ 1 − 2(qy² + qz²)     2(qx qy − qw qz)     2(qx qz + qw qy)
///       2(qx qy + qw qz)     1 − 2(qx² + qz²)     2(qy qz − qw qx)
///       2(qx qz − qw qy)     2(qy qz + qw qx)     1 − 2(qx² + qy²) ]
/// ```
pub fn base_rotation<T: Real, const NQ: usize>(q: &SVector<T, NQ>) -> Matrix3<T> {
    check_nq::<NQ>();
    quat_to_matrix(&quaternion(q))
}

/// `q` with its quaternion divided by its norm, `quat / ‖quat‖` (position and joints unchanged).
///
/// # Errors
/// [`DynamicsError::NonFinite`] with `argument: "q"` and the index (3–6) of the first
/// non-finite quaternion entry, or index 3 when the quaternion is zero or its norm overflows.
pub fn normalize<T: Real, const NQ: usize>(
    q: &SVector<T, NQ>,
) -> Result<SVector<T, NQ>, DynamicsError> {
    check_nq::<NQ>();
    if let Some(k) = (3..7).find(|&k| !q[k].is_finite()) {
        return Err(DynamicsError::NonFinite {
            argument: "q",
            index: k,
        });
    }
    let n = quaternion(q).norm();
    if !(n > T::zero() && n.is_finite()) {
        return Err(DynamicsError::NonFinite {
            argument: "q",
            index: 3,
        });
    }
    let mut out = *q;
    for k in 3..7 {
        out[k] /= n;
    }
    Ok(out)
}

/// The tolerance of [`check_configuration`]: `max(10⁻⁸, 64 ε)` with `ε` the machine epsilon of
/// `T` (`10⁻⁸` in `f64`, Pinocchio's default quaternion-norm tolerance; `7.6·10⁻⁶` in `f32`).
pub fn quaternion_norm_tolerance<T: Real>() -> T {
    T::lit(1e-8).max(T::default_epsilon() * T::lit(64.0))
}

/// `Ok` when every entry of `q` is finite and its quaternion has unit norm,
/// `|‖(qx, qy, qz, qw)‖ − 1| ≤ tol` with `tol =` [`quaternion_norm_tolerance`].
///
/// # Errors
/// [`DynamicsError::NonFinite`] (`"q"`, first bad index) for a NaN or infinite entry;
/// [`DynamicsError::NotUnitQuaternion`] with the norm otherwise.
pub fn check_configuration<T: Real, const NQ: usize>(
    q: &SVector<T, NQ>,
) -> Result<(), DynamicsError> {
    check_nq::<NQ>();
    check_finite("q", q)?;
    let n = quaternion(q).norm();
    if (n - T::one()).abs() <= quaternion_norm_tolerance::<T>() {
        Ok(())
    } else {
        Err(DynamicsError::NotUnitQuaternion {
            // Every `Real` embeds f64 (`SupersetOf<f64>`); NaN if a scalar type cannot say.
            norm: nalgebra::try_convert::<T, f64>(n).unwrap_or(f64::NAN),
        })
    }
}

/// `q ⊕ v`: the configuration reached from `q` by following the velocity `v` for unit time,
/// Pinocchio's `integrate` for a free-flyer model.
///
/// The base pose moves by the `SE(3)` exponential of the body twist `(v_lin, ω) = v[0..6]`,
/// `M(q) · exp6(v_lin, ω)`:
///
/// ```text
/// R⁺ = R · exp3(ω),          quat⁺ = ± quat ⊗ (sin(θ/2)/θ · ω, cos(θ/2)),   θ = ‖ω‖
/// p⁺ = p + R · V(ω) · v_lin,  V(ω) = I + (1 − cos θ)/θ² [ω]× + (θ − sin θ)/θ³ [ω]×²
/// θᵢ⁺ = θᵢ + θ̇ᵢ
/// ```
///
/// with `R = R(q)` of [`base_rotation`]. The coefficients are Taylor series for `θ < 10⁻²`,
/// so a tiny or zero `ω` is exact (no NaN, no cancellation). The result quaternion is divided
/// by its norm, and its sign is Pinocchio's: the one with `quat⁺ · quat ≥ 0` (for `θ < π`
/// that is the `+` sign; for `π < θ < 2π` the `−` one, the same rotation). For a unit `quat`
/// the result matches Pinocchio's to rounding (Pinocchio normalises to first order, here
/// exactly).
pub fn integrate<T: Real, const NQ: usize, const NV: usize>(
    q: &SVector<T, NQ>,
    v: &SVector<T, NV>,
) -> SVector<T, NQ> {
    check_sizes::<NQ, NV>();
    let quat = quaternion(q);
    let u = Vector3::new(v[0], v[1], v[2]);
    let w = Vector3::new(v[3], v[4], v[5]);
    let (dq, t) = exp6(&u, &w);
    let p = position(q) + quat_to_matrix(&quat) * t;
    let mut quat1 = quat_mul(&quat, &dq);
    if quat1.dot(&quat) < T::zero() {
        quat1 = -quat1;
    }
    let n = quat1.norm();
    let mut out = *q;
    for k in 0..3 {
        out[k] = p[k];
    }
    for k in 0..4 {
        out[3 + k] = quat1[k] / n;
    }
    for k in 6..NV {
        out[k + 1] = q[k + 1] + v[k];
    }
    out
}

/// `q₁ ⊖ q₀`: the velocity that takes `q₀` to `q₁` in unit time, Pinocchio's
/// `difference(q₀, q₁)` for a free-flyer model, so that `difference(q, integrate(q, v)) = v`
/// (for `‖ω‖ < π`).
///
/// ```text
/// (v_lin, ω) = log6(M₀⁻¹ M₁),   M₀⁻¹ M₁ = (R₀ᵀ R₁, R₀ᵀ (p₁ − p₀))
/// ω = θ n from quat₀⁻¹ ⊗ quat₁ (taken with non-negative scalar part, so θ ∈ [0, π])
/// v_lin = V(ω)⁻¹ R₀ᵀ (p₁ − p₀),  V(ω)⁻¹ = I − ½ [ω]× + (1 − (θ/2) cot(θ/2))/θ² [ω]×²
/// θ̇ᵢ = θ₁ᵢ − θ₀ᵢ
/// ```
///
/// with `R₀ = R(q₀)` of [`base_rotation`] and the conjugate for `quat₀⁻¹` (unit quaternions);
/// series for `θ < 10⁻²` as in [`integrate`].
pub fn difference<T: Real, const NQ: usize, const NV: usize>(
    q0: &SVector<T, NQ>,
    q1: &SVector<T, NQ>,
) -> SVector<T, NV> {
    check_sizes::<NQ, NV>();
    let a = quaternion(q0);
    let conj = Vector4::new(-a[0], -a[1], -a[2], a[3]);
    let dq = quat_mul(&conj, &quaternion(q1));
    let t = quat_to_matrix(&a).transpose() * (position(q1) - position(q0));
    let (u, w) = log6(&dq, &t);
    let mut out = SVector::<T, NV>::zeros();
    for k in 0..3 {
        out[k] = u[k];
        out[3 + k] = w[k];
    }
    for k in 6..NV {
        out[k] = q1[k + 1] - q0[k + 1];
    }
    out
}

/// What a quaternion of the configuration belongs to ([`QuaternionJoint`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum QuaternionKind {
    /// A free-flyer (Pinocchio's `JointModelFreeFlyer`): `[x, y, z, qx, qy, qz, qw]` in `q`,
    /// the body twist `[v_lin, ω]` (6) in `v`, integrated on `SE(3)`.
    FreeFlyer,
    /// A spherical joint (Pinocchio's `JointModelSpherical`): `[qx, qy, qz, qw]` in `q`, the
    /// child's angular velocity relative to its parent in the child frame (3) in `v`,
    /// integrated on `SO(3)` (`quat ⊗ exp3(ω)`).
    Spherical,
}

/// One joint of a configuration with quaternions: where its entries start in `q` and in `v`.
///
/// A configuration layout is a list of them in increasing order (a generated type's
/// `CONFIGURATION`, [`FloatingMechanism::CONFIGURATION`]); every entry of `q` and `v` outside
/// them is a scalar coordinate, the same one in both (`θ` in `q`, `θ̇` in `v`), so the scalar
/// runs between two joints have the same length in `q` and in `v`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct QuaternionJoint {
    /// Free-flyer or spherical joint.
    pub kind: QuaternionKind,
    /// Index of its first entry in `q` (a free-flyer's `x`, a spherical joint's `qx`).
    pub q: usize,
    /// Index of its first entry in `v`.
    pub v: usize,
}

impl QuaternionJoint {
    /// A free-flyer at the start of `q` and `v`: the layout of every floating base.
    pub const FREE_FLYER: QuaternionJoint = QuaternionJoint {
        kind: QuaternionKind::FreeFlyer,
        q: 0,
        v: 0,
    };

    /// Entries in `q` and in `v`: `(7, 6)` or `(4, 3)`.
    pub const fn sizes(&self) -> (usize, usize) {
        match self.kind {
            QuaternionKind::FreeFlyer => (7, 6),
            QuaternionKind::Spherical => (4, 3),
        }
    }

    /// Index of the quaternion's `qx` in `q`.
    pub const fn quaternion(&self) -> usize {
        match self.kind {
            QuaternionKind::FreeFlyer => self.q + 3,
            QuaternionKind::Spherical => self.q,
        }
    }

    /// Index of the angular velocity's first entry in `v`.
    pub const fn angular(&self) -> usize {
        match self.kind {
            QuaternionKind::FreeFlyer => self.v + 3,
            QuaternionKind::Spherical => self.v,
        }
    }
}

/// The layout of a free-flyer followed by scalar joints (`q = [p, quat, θ]`).
pub const FREE_FLYER_LAYOUT: &[QuaternionJoint] = &[QuaternionJoint::FREE_FLYER];

/// Whether `layout` describes vectors of sizes `nq` and `nv`: joints in increasing order,
/// within the vectors, and scalar runs of equal length in `q` and `v` between and after them.
pub const fn layout_fits(layout: &[QuaternionJoint], nq: usize, nv: usize) -> bool {
    let (mut iq, mut iv, mut k) = (0, 0, 0);
    while k < layout.len() {
        let j = layout[k];
        if j.q < iq || j.v < iv || j.q - iq != j.v - iv {
            return false;
        }
        let (a, b) = j.sizes();
        iq = j.q + a;
        iv = j.v + b;
        k += 1;
    }
    iq <= nq && iv <= nv && nq - iq == nv - iv
}

/// One entry of a layout walk ([`walk`]).
enum Step<'a> {
    /// A scalar coordinate at `q[iq]`, `v[iv]`.
    Scalar(usize, usize),
    Joint(&'a QuaternionJoint),
}

/// Walks a layout: every scalar coordinate and every quaternion joint, in order. Stops at the
/// first joint that does not fit (never indexes outside `nq`, `nv`).
fn walk(layout: &[QuaternionJoint], nq: usize, nv: usize, mut f: impl FnMut(Step)) {
    let (mut iq, mut iv) = (0, 0);
    for j in layout {
        let (a, b) = j.sizes();
        if j.q < iq || j.v < iv || j.q - iq != j.v - iv || j.q + a > nq || j.v + b > nv {
            return;
        }
        while iq < j.q {
            f(Step::Scalar(iq, iv));
            iq += 1;
            iv += 1;
        }
        f(Step::Joint(j));
        iq += a;
        iv += b;
    }
    while iq < nq && iv < nv {
        f(Step::Scalar(iq, iv));
        iq += 1;
        iv += 1;
    }
}

/// The quaternion at `q[k..k + 4]`.
#[inline]
fn quaternion_at<T: Real, const NQ: usize>(q: &SVector<T, NQ>, k: usize) -> Vector4<T> {
    Vector4::new(q[k], q[k + 1], q[k + 2], q[k + 3])
}

/// `SO(3)` exponential as a quaternion, `exp3(ω) = (sin(θ/2)/θ · ω, cos(θ/2))`, `θ = ‖ω‖`
/// (series below [`SERIES_THETA2`], as in [`exp6`]).
fn exp3<T: Real>(w: &Vector3<T>) -> Vector4<T> {
    let (dq, _) = exp6(&Vector3::zeros(), w);
    dq
}

/// `SO(3)` logarithm of a quaternion (any sign): `ω = θ n`, `θ ∈ [0, π]` ([`log6`]).
fn log3<T: Real>(dq: &Vector4<T>) -> Vector3<T> {
    let (_, w) = log6(dq, &Vector3::zeros());
    w
}

/// `quat ⊗ dq`, with Pinocchio's sign (`quat⁺ · quat ≥ 0`) and divided by its norm.
fn rotate_quaternion<T: Real>(quat: &Vector4<T>, dq: &Vector4<T>) -> Vector4<T> {
    let mut quat1 = quat_mul(quat, dq);
    if quat1.dot(quat) < T::zero() {
        quat1 = -quat1;
    }
    let n = quat1.norm();
    quat1 / n
}

/// The neutral configuration of a layout: identity quaternions `(0, 0, 0, 1)`, everything else
/// zero (Pinocchio's `neutral`).
pub fn neutral_with<T: Real, const NQ: usize>(layout: &[QuaternionJoint]) -> SVector<T, NQ> {
    let mut q = SVector::<T, NQ>::zeros();
    walk(layout, NQ, NQ, |step| {
        if let Step::Joint(j) = step {
            q[j.quaternion() + 3] = T::one();
        }
    });
    q
}

/// `q ⊕ v` for a configuration layout (Pinocchio's `integrate`): each free-flyer by
/// [`integrate`]'s `SE(3)` exponential, each spherical joint by
/// `quat⁺ = ± quat ⊗ exp3(ω)` (normalised, Pinocchio's sign: `quat⁺ · quat ≥ 0`), every
/// scalar coordinate `θ⁺ = θ + θ̇`. `layout` must fit ([`layout_fits`]; the trait's methods
/// check it at compile time); entries past a joint that does not fit are left as in `q`.
pub fn integrate_with<T: Real, const NQ: usize, const NV: usize>(
    layout: &[QuaternionJoint],
    q: &SVector<T, NQ>,
    v: &SVector<T, NV>,
) -> SVector<T, NQ> {
    let mut out = *q;
    walk(layout, NQ, NV, |step| match step {
        Step::Scalar(iq, iv) => out[iq] = q[iq] + v[iv],
        Step::Joint(j) => {
            let k = j.quaternion();
            let quat = quaternion_at(q, k);
            let w = Vector3::new(v[j.angular()], v[j.angular() + 1], v[j.angular() + 2]);
            let quat1 = match j.kind {
                QuaternionKind::FreeFlyer => {
                    let u = Vector3::new(v[j.v], v[j.v + 1], v[j.v + 2]);
                    let (dq, t) = exp6(&u, &w);
                    let p =
                        Vector3::new(q[j.q], q[j.q + 1], q[j.q + 2]) + quat_to_matrix(&quat) * t;
                    for m in 0..3 {
                        out[j.q + m] = p[m];
                    }
                    rotate_quaternion(&quat, &dq)
                }
                QuaternionKind::Spherical => rotate_quaternion(&quat, &exp3(&w)),
            };
            for m in 0..4 {
                out[k + m] = quat1[m];
            }
        }
    });
    out
}

/// `q₁ ⊖ q₀` for a configuration layout (Pinocchio's `difference(q₀, q₁)`), the inverse of
/// [`integrate_with`]: each free-flyer by [`difference`]'s `SE(3)` logarithm, each spherical
/// joint `ω = log3(quat₀⁻¹ ⊗ quat₁)` (`θ ∈ [0, π]`), scalars `θ̇ = θ₁ − θ₀`.
pub fn difference_with<T: Real, const NQ: usize, const NV: usize>(
    layout: &[QuaternionJoint],
    q0: &SVector<T, NQ>,
    q1: &SVector<T, NQ>,
) -> SVector<T, NV> {
    let mut out = SVector::<T, NV>::zeros();
    walk(layout, NQ, NV, |step| match step {
        Step::Scalar(iq, iv) => out[iv] = q1[iq] - q0[iq],
        Step::Joint(j) => {
            let k = j.quaternion();
            let a = quaternion_at(q0, k);
            let conj = Vector4::new(-a[0], -a[1], -a[2], a[3]);
            let dq = quat_mul(&conj, &quaternion_at(q1, k));
            let w = match j.kind {
                QuaternionKind::FreeFlyer => {
                    let dp = Vector3::new(
                        q1[j.q] - q0[j.q],
                        q1[j.q + 1] - q0[j.q + 1],
                        q1[j.q + 2] - q0[j.q + 2],
                    );
                    let t = quat_to_matrix(&a).transpose() * dp;
                    let (u, w) = log6(&dq, &t);
                    for m in 0..3 {
                        out[j.v + m] = u[m];
                    }
                    w
                }
                QuaternionKind::Spherical => log3(&dq),
            };
            for m in 0..3 {
                out[j.angular() + m] = w[m];
            }
        }
    });
    out
}

/// `q` with every quaternion of the layout divided by its norm (other entries unchanged).
///
/// # Errors
/// [`DynamicsError::NonFinite`] with `argument: "q"` and the index of the first non-finite
/// quaternion entry, or of the quaternion's first entry when it is zero or its norm overflows.
pub fn normalize_with<T: Real, const NQ: usize>(
    layout: &[QuaternionJoint],
    q: &SVector<T, NQ>,
) -> Result<SVector<T, NQ>, DynamicsError> {
    let mut out = *q;
    let mut err = None;
    walk(layout, NQ, NQ, |step| {
        let Step::Joint(j) = step else { return };
        let k = j.quaternion();
        if err.is_some() {
            return;
        }
        if let Some(i) = (k..k + 4).find(|&i| !q[i].is_finite()) {
            err = Some(i);
            return;
        }
        let n = quaternion_at(q, k).norm();
        if !(n > T::zero() && n.is_finite()) {
            err = Some(k);
            return;
        }
        for i in k..k + 4 {
            out[i] /= n;
        }
    });
    match err {
        Some(index) => Err(DynamicsError::NonFinite {
            argument: "q",
            index,
        }),
        None => Ok(out),
    }
}

/// `Ok` when every entry of `q` is finite and every quaternion of the layout has unit norm
/// within [`quaternion_norm_tolerance`].
///
/// # Errors
/// [`DynamicsError::NonFinite`] (`"q"`, first bad index); [`DynamicsError::NotUnitQuaternion`]
/// with the norm of the first quaternion that is not of unit norm.
pub fn check_configuration_with<T: Real, const NQ: usize>(
    layout: &[QuaternionJoint],
    q: &SVector<T, NQ>,
) -> Result<(), DynamicsError> {
    check_finite("q", q)?;
    let mut bad = None;
    walk(layout, NQ, NQ, |step| {
        let Step::Joint(j) = step else { return };
        let k = j.quaternion();
        if bad.is_some() {
            return;
        }
        let n = quaternion_at(q, k).norm();
        if (n - T::one()).abs() > quaternion_norm_tolerance::<T>() {
            bad = Some(n);
        }
    });
    match bad {
        None => Ok(()),
        Some(n) => Err(DynamicsError::NotUnitQuaternion {
            // Every `Real` embeds f64 (`SupersetOf<f64>`); NaN if a scalar type cannot say.
            norm: nalgebra::try_convert::<T, f64>(n).unwrap_or(f64::NAN),
        }),
    }
}

/// Closed-form rigid-body dynamics of a mechanism whose configuration has quaternions: a
/// free-flying base and/or spherical joints next to one-degree-of-freedom joints,
/// configuration `q ∈ R^NQ`, velocity `v ∈ R^NV`, `NQ ≠ NV` (conventions in the
/// [module documentation](self); [`CONFIGURATION`](Self::CONFIGURATION) says where the
/// quaternions are).
///
/// A fixed-base tree with spherical joints implements this trait too, not
/// [`Mechanism`](crate::Mechanism): its `q` and `v` differ in size, and its configurations
/// must be integrated, compared and normalised on the manifold exactly like a floating
/// base's, which is what this trait's provided methods and the integrators of this module do.
///
/// The equation of motion is
///
/// ```text
/// τ = H(q) v̇ + B(q, v)
/// ```
///
/// with `H` the mass matrix in the velocity coordinates `v = [v_lin, ω, θ̇]` (for the base
/// alone, its spatial inertia about the base origin in base coordinates) and `B` the
/// Coriolis, centrifugal and gravity terms. Arguments: `q` the configuration, `v` the velocity
/// (named `"qd"` in errors, as in [`Mechanism`](crate::Mechanism)), `a = v̇` (named `"qdd"`),
/// `tau = τ` (rows 0–5 the base wrench in base coordinates, force then moment about the base
/// origin).
///
/// Implementations must not panic and must not allocate for finite inputs; they may assume
/// a unit quaternion (the `*_checked` methods check it). `T` is any [`Real`] scalar.
pub trait FloatingMechanism<T: Real, const NQ: usize, const NV: usize> {
    /// Velocity-coordinate names in order (with a floating base, the first six are the base's).
    const VELOCITY_NAMES: [&'static str; NV];

    /// The quaternions of `q` ([`QuaternionJoint`]), by default one free-flyer at the start
    /// ([`FREE_FLYER_LAYOUT`]: `q = [p, quat, θ]`). It must fit `NQ` and `NV`
    /// ([`layout_fits`]): the provided methods check it at compile time.
    const CONFIGURATION: &'static [QuaternionJoint] = FREE_FLYER_LAYOUT;

    /// Mass matrix `H(q)` (`NV × NV`): symmetric, positive definite for a valid model;
    /// `½ vᵀ H v` is the kinetic energy.
    fn mass_matrix(&self, q: &SVector<T, NQ>) -> SMatrix<T, NV, NV>;

    /// Bias forces `B(q, v)`: Coriolis, centrifugal and gravity terms, so that `τ = H v̇ + B`.
    fn bias(&self, q: &SVector<T, NQ>, v: &SVector<T, NV>) -> SVector<T, NV>;

    /// Gravity forces `g(q) = B(q, 0)`: the generalised forces that hold the mechanism still
    /// (for the base, minus the gravity wrench in base coordinates).
    fn gravity_torques(&self, q: &SVector<T, NQ>) -> SVector<T, NV>;

    /// Inverse dynamics `τ = H v̇ + B`.
    fn inverse_dynamics(
        &self,
        q: &SVector<T, NQ>,
        v: &SVector<T, NV>,
        a: &SVector<T, NV>,
    ) -> SVector<T, NV>;

    /// Forward dynamics `v̇ = H⁻¹ (τ − B)`, by a factorisation of `H`.
    ///
    /// # Errors
    /// [`DynamicsError::NotPositiveDefinite`] when `H` is not positive definite;
    /// [`DynamicsError::NonFinite`] from the solve (as [`solve_spd`](crate::solve_spd)). To
    /// have every input checked, call [`forward_dynamics_checked`](Self::forward_dynamics_checked).
    fn forward_dynamics(
        &self,
        q: &SVector<T, NQ>,
        v: &SVector<T, NV>,
        tau: &SVector<T, NV>,
    ) -> Result<SVector<T, NV>, DynamicsError>;

    /// Kinetic energy `T = ½ vᵀ H v`.
    fn kinetic_energy(&self, q: &SVector<T, NQ>, v: &SVector<T, NV>) -> T;

    /// Potential energy `V(q)` of gravity (and of any modelled springs).
    fn potential_energy(&self, q: &SVector<T, NQ>) -> T;

    /// Total mechanical energy `E = T + V`; along a motion `dE/dt = τ · v`.
    fn energy(&self, q: &SVector<T, NQ>, v: &SVector<T, NV>) -> T {
        self.kinetic_energy(q, v) + self.potential_energy(q)
    }

    /// `q ⊕ v` on the manifold of [`CONFIGURATION`](Self::CONFIGURATION)
    /// ([`integrate_with`]; for the default layout, the free-flyer [`integrate`]).
    fn integrate(&self, q: &SVector<T, NQ>, v: &SVector<T, NV>) -> SVector<T, NQ> {
        const {
            assert!(
                layout_fits(Self::CONFIGURATION, NQ, NV),
                "CONFIGURATION does not fit NQ and NV"
            )
        }
        integrate_with(Self::CONFIGURATION, q, v)
    }

    /// `q₁ ⊖ q₀` ([`difference_with`]), the inverse of [`integrate`](Self::integrate).
    fn difference(&self, q0: &SVector<T, NQ>, q1: &SVector<T, NQ>) -> SVector<T, NV> {
        const {
            assert!(
                layout_fits(Self::CONFIGURATION, NQ, NV),
                "CONFIGURATION does not fit NQ and NV"
            )
        }
        difference_with(Self::CONFIGURATION, q0, q1)
    }

    /// The neutral configuration: identity quaternions, zero elsewhere ([`neutral_with`]).
    fn neutral(&self) -> SVector<T, NQ> {
        const {
            assert!(
                layout_fits(Self::CONFIGURATION, NQ, NV),
                "CONFIGURATION does not fit NQ and NV"
            )
        }
        neutral_with(Self::CONFIGURATION)
    }

    /// `q` with every quaternion divided by its norm ([`normalize_with`]).
    ///
    /// # Errors
    /// [`DynamicsError::NonFinite`] (`"q"`) for a quaternion that cannot be normalised.
    fn normalize(&self, q: &SVector<T, NQ>) -> Result<SVector<T, NQ>, DynamicsError> {
        const {
            assert!(
                layout_fits(Self::CONFIGURATION, NQ, NV),
                "CONFIGURATION does not fit NQ and NV"
            )
        }
        normalize_with(Self::CONFIGURATION, q)
    }

    /// `Ok` when `q` is finite and every quaternion has unit norm
    /// ([`check_configuration_with`]).
    ///
    /// # Errors
    /// [`DynamicsError::NonFinite`] or [`DynamicsError::NotUnitQuaternion`].
    fn check_configuration(&self, q: &SVector<T, NQ>) -> Result<(), DynamicsError> {
        const {
            assert!(
                layout_fits(Self::CONFIGURATION, NQ, NV),
                "CONFIGURATION does not fit NQ and NV"
            )
        }
        check_configuration_with(Self::CONFIGURATION, q)
    }

    /// [`inverse_dynamics`](Self::inverse_dynamics) after checking the inputs.
    ///
    /// # Errors
    /// [`DynamicsError::NonFinite`] naming the first non-finite argument (`"q"`, `"qd"` for
    /// `v`, `"qdd"` for `a`) and entry; [`DynamicsError::NotUnitQuaternion`] for a quaternion
    /// that is not of unit norm ([`check_configuration`]).
    fn inverse_dynamics_checked(
        &self,
        q: &SVector<T, NQ>,
        v: &SVector<T, NV>,
        a: &SVector<T, NV>,
    ) -> Result<SVector<T, NV>, DynamicsError> {
        self.check_configuration(q)?;
        check_finite("qd", v)?;
        check_finite("qdd", a)?;
        Ok(self.inverse_dynamics(q, v, a))
    }

    /// [`forward_dynamics`](Self::forward_dynamics) after checking the inputs, rejecting a
    /// non-finite result.
    ///
    /// # Errors
    /// [`DynamicsError::NonFinite`] naming `"q"`, `"qd"` (for `v`) or `"tau"` for an input,
    /// `"qdd"` for the result; [`DynamicsError::NotUnitQuaternion`] from
    /// [`check_configuration`]; [`DynamicsError::NotPositiveDefinite`] from the solve.
    fn forward_dynamics_checked(
        &self,
        q: &SVector<T, NQ>,
        v: &SVector<T, NV>,
        tau: &SVector<T, NV>,
    ) -> Result<SVector<T, NV>, DynamicsError> {
        self.check_configuration(q)?;
        check_finite("qd", v)?;
        check_finite("tau", tau)?;
        let a = self.forward_dynamics(q, v, tau)?;
        check_finite("qdd", &a)?;
        Ok(a)
    }
}

/// State of a floating-base mechanism at time `t`: configuration `q` and velocity `v`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FloatingState<T, const NQ: usize, const NV: usize> {
    /// Time.
    pub t: T,
    /// Configuration `q = [p, quat, θ]`.
    pub q: SVector<T, NQ>,
    /// Velocity `v = [v_lin, ω, θ̇]` (base part in base coordinates).
    pub v: SVector<T, NV>,
}

impl<T: Real, const NQ: usize, const NV: usize> FloatingState<T, NQ, NV> {
    /// The state `(t, q, v)`.
    pub fn new(t: T, q: SVector<T, NQ>, v: SVector<T, NV>) -> Self {
        Self { t, q, v }
    }
}

/// `v̇ = H⁻¹ (τ − B)` with `τ = control(t, q, v)`, through
/// [`FloatingMechanism::forward_dynamics_checked`]. As the flat integrators' (see
/// [`integrate`](crate::integrate)): the stage state is checked for NaN and ∞ before the closure
/// sees it, a non-finite state, torque or `v̇` is [`DynamicsError::NonFiniteAt`] at `t`, the
/// closure's own error is passed on unchanged.
#[inline]
fn accel<T: Real, const NQ: usize, const NV: usize, C: ControlOutput<T, NV>>(
    mech: &impl FloatingMechanism<T, NQ, NV>,
    control: &mut impl FnMut(T, &SVector<T, NQ>, &SVector<T, NV>) -> C,
    t: T,
    q: &SVector<T, NQ>,
    v: &SVector<T, NV>,
) -> Result<SVector<T, NV>, DynamicsError> {
    check_finite("q", q)
        .and_then(|()| check_finite("qd", v))
        .map_err(|e| at_time(e, t))?;
    let tau = control(t, q, v).into_torque()?;
    mech.forward_dynamics_checked(q, v, &tau)
        .map_err(|e| at_time(e, t))
}

/// `q ⊕ dq` by the mechanism, then the quaternion renormalised; a quaternion that cannot be
/// renormalised is [`DynamicsError::NonFiniteAt`] (`"q"`) the time `t` of the new
/// configuration.
#[inline]
fn advance<T: Real, const NQ: usize, const NV: usize>(
    mech: &impl FloatingMechanism<T, NQ, NV>,
    q: &SVector<T, NQ>,
    dq: &SVector<T, NV>,
    t: T,
) -> Result<SVector<T, NQ>, DynamicsError> {
    mech.normalize(&mech.integrate(q, dq))
        .map_err(|e| at_time(e, t))
}

/// The mechanism's [`FloatingMechanism::CONFIGURATION`].
#[inline]
fn configuration_of<T: Real, const NQ: usize, const NV: usize, M: FloatingMechanism<T, NQ, NV>>(
    _: &M,
) -> &'static [QuaternionJoint] {
    M::CONFIGURATION
}

/// Time after `k` steps of `dt` from `t0`, as `t0 + k·dt` (no accumulated rounding).
#[inline]
fn time_after<T: Real>(t0: T, k: usize, dt: T) -> T {
    t0 + T::lit(k as f64) * dt
}

/// One step of semi-implicit (symplectic) Euler on the manifold:
///
/// ```text
/// v̇ₖ = H⁻¹(qₖ) (τ(tₖ, qₖ, vₖ) − B(qₖ, vₖ)),   vₖ₊₁ = vₖ + h v̇ₖ,   qₖ₊₁ = qₖ ⊕ h vₖ₊₁
/// ```
///
/// (`⊕` is the mechanism's [`integrate`](FloatingMechanism::integrate); the quaternion is
/// renormalised). First order.
///
/// # Errors
/// Any error of [`FloatingMechanism::forward_dynamics_checked`] (including
/// [`DynamicsError::NotUnitQuaternion`] for a bad start configuration), a non-finite state,
/// torque or `v̇` as [`DynamicsError::NonFiniteAt`] with the time `state.t`;
/// [`DynamicsError::NonFiniteAt`] (`"q"`, at `state.t + dt`) when the new quaternion cannot be
/// normalised; an error of the control closure ([`ControlOutput`]), unchanged.
pub fn semi_implicit_euler_step<
    T: Real,
    const NQ: usize,
    const NV: usize,
    C: ControlOutput<T, NV>,
>(
    mech: &impl FloatingMechanism<T, NQ, NV>,
    mut control: impl FnMut(T, &SVector<T, NQ>, &SVector<T, NV>) -> C,
    state: &FloatingState<T, NQ, NV>,
    dt: T,
) -> Result<FloatingState<T, NQ, NV>, DynamicsError> {
    let a = accel(mech, &mut control, state.t, &state.q, &state.v)?;
    let v = state.v + a * dt;
    let q = advance(mech, &state.q, &(v * dt), state.t + dt)?;
    Ok(FloatingState::new(state.t + dt, q, v))
}

/// `steps` steps of [`semi_implicit_euler_step`] with step `dt`; the final time is
/// `state.t + steps·dt`.
///
/// # Errors
/// The first error of a step.
pub fn semi_implicit_euler<T: Real, const NQ: usize, const NV: usize, C: ControlOutput<T, NV>>(
    mech: &impl FloatingMechanism<T, NQ, NV>,
    mut control: impl FnMut(T, &SVector<T, NQ>, &SVector<T, NV>) -> C,
    state: FloatingState<T, NQ, NV>,
    dt: T,
    steps: usize,
) -> Result<FloatingState<T, NQ, NV>, DynamicsError> {
    let t0 = state.t;
    let mut s = state;
    for k in 0..steps {
        s = semi_implicit_euler_step(mech, &mut control, &s, dt)?;
        s.t = time_after(t0, k + 1, dt);
    }
    Ok(s)
}

/// `[ξ, η]` of the layout's Lie algebra: on a free-flyer's six rows (twists `(v, ω)`,
/// `(u, φ)`) the `se(3)` bracket `(ω × u − φ × v, ω × φ)`, on a spherical joint's three the
/// `so(3)` one `ω × φ`; the scalar rows commute and give zero.
#[inline]
fn bracket<T: Real, const NV: usize>(
    layout: &[QuaternionJoint],
    xi: &SVector<T, NV>,
    eta: &SVector<T, NV>,
) -> SVector<T, NV> {
    let mut out = SVector::<T, NV>::zeros();
    let v3 = |x: &SVector<T, NV>, k: usize| Vector3::new(x[k], x[k + 1], x[k + 2]);
    walk(layout, usize::MAX, NV, |step| {
        let Step::Joint(j) = step else { return };
        let a = j.angular();
        let (w, p) = (v3(xi, a), v3(eta, a));
        let ang = w.cross(&p);
        if j.kind == QuaternionKind::FreeFlyer {
            let (v, u) = (v3(xi, j.v), v3(eta, j.v));
            let lin = w.cross(&u) - p.cross(&v);
            for k in 0..3 {
                out[j.v + k] = lin[k];
            }
        }
        for k in 0..3 {
            out[a + k] = ang[k];
        }
    });
    out
}

/// The tangent rate `ξ̇` of `q(t) = q₀ ⊕ ξ(t)` that gives the velocity `v` at `ξ`, to the order
/// fourth-order Runge–Kutta needs: `ξ̇ = dexp⁻¹_{−ξ}(v) ≈ v + ½ [ξ, v] + 1/12 [ξ, [ξ, v]]`
/// (exact on the joint rows, which commute).
#[inline]
fn dexp_inv<T: Real, const NV: usize>(
    layout: &[QuaternionJoint],
    xi: &SVector<T, NV>,
    v: &SVector<T, NV>,
) -> SVector<T, NV> {
    let b1 = bracket(layout, xi, v);
    let b2 = bracket(layout, xi, &b1);
    v + b1 * T::lit(0.5) + b2 / T::lit(12.0)
}

/// One step of fourth-order Runge–Kutta on the manifold (Runge–Kutta–Munthe-Kaas): the stage
/// structure of Crocoddyl's `IntegratedActionModelRK4` (every stage configuration reached from
/// `q` by `⊕`, the velocities combined as in the flat [`rk4_step`](crate::integrate::rk4_step)),
/// with the stage tangents `kᵢ` corrected by `dexp⁻¹` on the base:
///
/// ```text
/// k₁ = v,                                               v̇₁ = f(t, q, v)
/// ξ₂ = h/2 k₁,  q₂ = q ⊕ ξ₂,  v₂ = v + h/2 v̇₁,  k₂ = dexp⁻¹(ξ₂, v₂),  v̇₂ = f(t + h/2, q₂, v₂)
/// ξ₃ = h/2 k₂,  q₃ = q ⊕ ξ₃,  v₃ = v + h/2 v̇₂,  k₃ = dexp⁻¹(ξ₃, v₃),  v̇₃ = f(t + h/2, q₃, v₃)
/// ξ₄ = h k₃,    q₄ = q ⊕ ξ₄,  v₄ = v + h v̇₃,    k₄ = dexp⁻¹(ξ₄, v₄),  v̇₄ = f(t + h, q₄, v₄)
/// q⁺ = q ⊕ h/6 (k₁ + 2k₂ + 2k₃ + k₄),   v⁺ = v + h/6 (v̇₁ + 2v̇₂ + 2v̇₃ + v̇₄)
/// dexp⁻¹(ξ, v) = v + ½ [ξ, v] + 1/12 [ξ, [ξ, v]]   ([·,·] the se(3) bracket of the base rows,
///                                                  so(3) of a spherical joint's)
/// ```
///
/// with `f = H⁻¹ (τ − B)` and the quaternion renormalised after every `⊕`.
///
/// Why the correction: a body velocity `v` is not the rate of the exponential coordinates
/// `ξ` of `q(t) = q ⊕ ξ(t)` away from `ξ = 0` (`ξ̇ = dexp⁻¹(ξ, v)`). Without it (`kᵢ = vᵢ`,
/// Crocoddyl's scheme as written) the step misses the `h³/12 [v, v̇]` term of `ξ(h)` and the
/// configuration is only second-order accurate whenever `[v, v̇] ≠ 0` (a tumbling body); with
/// it the method is of order four. The joint rows commute, so for them it is exactly the flat
/// method. The correction follows [`FloatingMechanism::CONFIGURATION`]: every free-flyer and
/// spherical joint gets it (`so(3)` for the latter).
///
/// # Errors
/// Any error of [`FloatingMechanism::forward_dynamics_checked`], a non-finite state, torque or
/// `v̇` as [`DynamicsError::NonFiniteAt`] with the stage time (`t`, `t + h/2`, `t + h/2`,
/// `t + h`); [`DynamicsError::NonFiniteAt`] (`"q"`) with the time of the stage (or of the end,
/// `t + h`) whose quaternion cannot be normalised; an error of the control closure
/// ([`ControlOutput`]), unchanged.
pub fn rk4_step<T: Real, const NQ: usize, const NV: usize, C: ControlOutput<T, NV>>(
    mech: &impl FloatingMechanism<T, NQ, NV>,
    mut control: impl FnMut(T, &SVector<T, NQ>, &SVector<T, NV>) -> C,
    state: &FloatingState<T, NQ, NV>,
    dt: T,
) -> Result<FloatingState<T, NQ, NV>, DynamicsError> {
    let layout = configuration_of(mech);
    let half = dt * T::lit(0.5);
    let (t, q, v) = (state.t, state.q, state.v);
    let a1 = accel(mech, &mut control, t, &q, &v)?;
    let k1 = v;
    let xi2 = k1 * half;
    let (q2, v2) = (advance(mech, &q, &xi2, t + half)?, v + a1 * half);
    let a2 = accel(mech, &mut control, t + half, &q2, &v2)?;
    let k2 = dexp_inv(layout, &xi2, &v2);
    let xi3 = k2 * half;
    let (q3, v3) = (advance(mech, &q, &xi3, t + half)?, v + a2 * half);
    let a3 = accel(mech, &mut control, t + half, &q3, &v3)?;
    let k3 = dexp_inv(layout, &xi3, &v3);
    let xi4 = k3 * dt;
    let (q4, v4) = (advance(mech, &q, &xi4, t + dt)?, v + a3 * dt);
    let a4 = accel(mech, &mut control, t + dt, &q4, &v4)?;
    let k4 = dexp_inv(layout, &xi4, &v4);
    let sixth = dt / T::lit(6.0);
    let two = T::lit(2.0);
    let q_new = advance(mech, &q, &((k1 + (k2 + k3) * two + k4) * sixth), t + dt)?;
    Ok(FloatingState::new(
        t + dt,
        q_new,
        v + (a1 + (a2 + a3) * two + a4) * sixth,
    ))
}

/// `steps` steps of [`rk4_step`] with step `dt`; the final time is `state.t + steps·dt`.
///
/// # Errors
/// The first error of a step.
pub fn rk4<T: Real, const NQ: usize, const NV: usize, C: ControlOutput<T, NV>>(
    mech: &impl FloatingMechanism<T, NQ, NV>,
    mut control: impl FnMut(T, &SVector<T, NQ>, &SVector<T, NV>) -> C,
    state: FloatingState<T, NQ, NV>,
    dt: T,
    steps: usize,
) -> Result<FloatingState<T, NQ, NV>, DynamicsError> {
    let t0 = state.t;
    let mut s = state;
    for k in 0..steps {
        s = rk4_step(mech, &mut control, &s, dt)?;
        s.t = time_after(t0, k + 1, dt);
    }
    Ok(s)
}

/// Relative pivot threshold of the contact Schur complement: a pivot `d_j` of
/// `S = J H⁻¹ Jᵀ` at or below `max(10⁻¹⁰, 1000 ε) · S_jj` means row `j` of `J` is
/// (numerically) a combination of the rows before it.
fn constraint_pivot_ratio<T: Real>() -> T {
    T::lit(1e-10).max(T::default_epsilon() * T::lit(1000.0))
}

/// First non-finite entry of a matrix, in column-major order.
fn check_finite_matrix<T: Real, const R: usize, const C: usize>(
    argument: &'static str,
    m: &SMatrix<T, R, C>,
) -> Result<(), DynamicsError> {
    match m.iter().position(|x| !x.is_finite()) {
        None => Ok(()),
        Some(index) => Err(DynamicsError::NonFinite { argument, index }),
    }
}

/// Dynamics with `NC` rigid bilateral constraints (contacts) by the KKT system
///
/// ```text
/// H v̇ = τ − B + Jᵀ λ,      J v̇ + γ = 0
/// ```
///
/// where `rhs = τ − B`, `J` (`NC × NV`) maps `v` to the constrained velocities (for a point
/// contact, the world-frame velocity of the contact point), `γ = J̇ v` is their
/// velocity-product acceleration, and `λ` is the force (wrench) **the environment exerts on
/// the mechanism**, in the coordinates of the rows of `J`: a body standing on the ground with
/// `J` the world-frame point velocity gets `λ_z > 0` (upwards), `λ_z = m g` at rest. The
/// constraint holds at the acceleration level (`J v̇ = −γ`, so `d/dt (J v) = 0`); drift of the
/// position-level constraint is not corrected.
///
/// Solved by the Schur complement with one `L D Lᵀ` factorisation of `H`:
///
/// ```text
/// a₀ = H⁻¹ rhs,   Y = H⁻¹ Jᵀ,   S = J Y   (NC × NC, symmetric positive definite for full-rank J)
/// λ = S⁻¹ (−γ − J a₀)   (L D Lᵀ of S),      v̇ = a₀ + Y λ.
/// ```
///
/// # Errors
/// - [`DynamicsError::NonFinite`] for a non-finite input (`"h"`, `"tau"` for `rhs`, `"j"`,
///   `"gamma"`; matrix entries counted column-major) or result (`"qdd"`, `"lambda"`);
/// - [`DynamicsError::NotPositiveDefinite`] with the pivot when `H` is not positive definite;
/// - [`DynamicsError::SingularConstraint`] when the rows of `J` are linearly dependent in the
///   metric of `H⁻¹` (a pivot `d_j ≤ max(10⁻¹⁰, 1000 ε) · S_jj` in the factorisation of `S`):
///   the forces are then not determined (duplicated or redundant contacts).
pub fn contact_dynamics<T: Real, const NV: usize, const NC: usize>(
    h: &SMatrix<T, NV, NV>,
    rhs: &SVector<T, NV>,
    j: &SMatrix<T, NC, NV>,
    gamma: &SVector<T, NC>,
) -> Result<(SVector<T, NV>, SVector<T, NC>), DynamicsError> {
    check_finite_matrix("h", h)?;
    check_finite("tau", rhs)?;
    check_finite_matrix("j", j)?;
    check_finite("gamma", gamma)?;
    let factor =
        Ldlt::factor(h, T::zero()).map_err(|pivot| DynamicsError::NotPositiveDefinite { pivot })?;
    let a0 = factor.solve(rhs);
    // Y = H⁻¹ Jᵀ, one column per constraint row.
    let mut y = SMatrix::<T, NV, NC>::zeros();
    for c in 0..NC {
        let col = factor.solve(&j.row(c).transpose());
        y.set_column(c, &col);
    }
    // S = J Y: only the lower triangle is read by the factorisation.
    let s = j * y;
    let s_factor = Ldlt::factor(&s, constraint_pivot_ratio::<T>())
        .map_err(|_| DynamicsError::SingularConstraint)?;
    let lambda = s_factor.solve(&(-gamma - j * a0));
    let a = a0 + y * lambda;
    check_finite("qdd", &a)?;
    check_finite("lambda", &lambda)?;
    Ok((a, lambda))
}

#[cfg(test)]
mod pinocchio_reference;
#[cfg(test)]
mod tests;
