//! The Lie-group maps against closed forms and finite differences, hand-written floating
//! models against momentum and energy balances, the manifold integrators' conservation and
//! orders, and the contact solve against a dense KKT solve.
//!
//! The figures are printed; see them with
//! `cargo test -p cogdyn-runtime --release -- --nocapture --test-threads 1 floating::`.

use core::cell::{Cell, RefCell};
use nalgebra::{Matrix3, Matrix6, SMatrix, SVector, Vector3, Vector4, Vector6};
use std::println;
use std::vec::Vec;

use super::*;
use crate::solve_spd;
use crate::test_models::{Lcg, allocations_in};

// ---------------------------------------------------------------------------------------------
// Test-side geometry, written independently of the module's (Rodrigues, no quaternions).

fn skew(w: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -w[2], w[1], w[2], 0.0, -w[0], -w[1], w[0], 0.0)
}

/// `exp([w]×)` by Rodrigues' formula (for `‖w‖` not tiny).
fn rodrigues(w: &Vector3<f64>) -> Matrix3<f64> {
    let th = w.norm();
    if th == 0.0 {
        return Matrix3::identity();
    }
    let k = skew(&(w / th));
    Matrix3::identity() + k * th.sin() + k * k * (1.0 - th.cos())
}

/// Spatial inertia about the body origin, body coordinates, linear rows first (Pinocchio's):
/// `[[m I, −m [c]×], [m [c]×, I_c − m [c]×²]]`, from `T = ½ m ‖v + ω × c‖² + ½ ωᵀ I_c ω`.
fn spatial_inertia(m: f64, c: &Vector3<f64>, ic: &Matrix3<f64>) -> Matrix6<f64> {
    let cx = skew(c);
    let mut out = Matrix6::zeros();
    out.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(Matrix3::identity() * m));
    out.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-cx * m));
    out.fixed_view_mut::<3, 3>(3, 0).copy_from(&(cx * m));
    out.fixed_view_mut::<3, 3>(3, 3)
        .copy_from(&(ic - cx * cx * m));
    out
}

fn lin(x: &Vector6<f64>) -> Vector3<f64> {
    Vector3::new(x[0], x[1], x[2])
}

fn ang(x: &Vector6<f64>) -> Vector3<f64> {
    Vector3::new(x[3], x[4], x[5])
}

fn stack(a: &Vector3<f64>, b: &Vector3<f64>) -> Vector6<f64> {
    Vector6::new(a[0], a[1], a[2], b[0], b[1], b[2])
}

/// Spatial force cross product in body coordinates: `(v, ω) ×* (f, n) = (ω × f, v × f + ω × n)`.
fn cross_force(nu: &Vector6<f64>, f: &Vector6<f64>) -> Vector6<f64> {
    let (v, w) = (lin(nu), ang(nu));
    stack(&w.cross(&lin(f)), &(v.cross(&lin(f)) + w.cross(&ang(f))))
}

/// Spatial motion cross product: `(v, ω) × (u, φ) = (ω × u + v × φ, ω × φ)`.
fn cross_motion(nu: &Vector6<f64>, m: &Vector6<f64>) -> Vector6<f64> {
    let (v, w) = (lin(nu), ang(nu));
    stack(&(w.cross(&lin(m)) + v.cross(&ang(m))), &w.cross(&ang(m)))
}

/// A body wrench `(f, n)` (body coordinates, moment about the body origin) at pose `(r, x)`,
/// as a world wrench about the world origin: `(R f, x × R f + R n)`.
fn to_world(r: &Matrix3<f64>, x: &Vector3<f64>, w: &Vector6<f64>) -> Vector6<f64> {
    let f = r * lin(w);
    stack(&f, &(x.cross(&f) + r * ang(w)))
}

fn random_unit_quaternion(rng: &mut Lcg) -> Vector4<f64> {
    loop {
        let q = rng.vector::<4>(1.0);
        let n = q.norm();
        if n > 0.2 {
            return q / n;
        }
    }
}

fn random_q<const NQ: usize>(rng: &mut Lcg) -> SVector<f64, NQ> {
    let mut q = rng.vector::<NQ>(1.5);
    let quat = random_unit_quaternion(rng);
    for k in 0..4 {
        q[3 + k] = quat[k];
    }
    q
}

fn pose(q: &SVector<f64, 7>) -> (Matrix3<f64>, Vector3<f64>) {
    (base_rotation(q), Vector3::new(q[0], q[1], q[2]))
}

// ---------------------------------------------------------------------------------------------
// Models.

/// A free rigid body: mass `m`, COG `c` (body frame, off the base origin), inertia `ic` about
/// the COG (body frame), gravity `g` along world `−z`.
///
/// With `ν = (v, ω)` and `M` the spatial inertia about the base origin, the momentum is
/// `h = M ν = (p, L)` with `p = m (v + ω × c)` and `L = I_c ω + c × p`, and the body-frame
/// Newton–Euler equations `M ν̇ + ν ×* M ν = τ + w_g` give
///
/// ```text
/// B = (ω × p,  v × p + ω × L) − w_g,   ω × p = m (ω × v + ω × (ω × c)),
/// w_g = (m g_b, c × m g_b),  g_b = Rᵀ (0, 0, −g).
/// ```
#[derive(Clone, Copy, Debug)]
struct FreeBody<T> {
    m: T,
    c: Vector3<T>,
    ic: Matrix3<T>,
    g: T,
}

impl FreeBody<f64> {
    fn new(g: f64) -> Self {
        // An asymmetric body, principal axes not aligned with the base frame.
        let rot = rodrigues(&Vector3::new(0.3, -0.5, 0.2));
        let ic = rot * Matrix3::from_diagonal(&Vector3::new(0.08, 0.15, 0.21)) * rot.transpose();
        Self {
            m: 2.5,
            c: Vector3::new(0.12, -0.05, 0.3),
            ic,
            g,
        }
    }
}

impl<T: Real> FreeBody<T> {
    fn inertia(&self) -> SMatrix<T, 6, 6> {
        let c = self.c;
        let cx = Matrix3::new(
            T::zero(),
            -c[2],
            c[1],
            c[2],
            T::zero(),
            -c[0],
            -c[1],
            c[0],
            T::zero(),
        );
        let mut out = SMatrix::<T, 6, 6>::zeros();
        for i in 0..3 {
            out[(i, i)] = self.m;
            for k in 0..3 {
                out[(i, 3 + k)] = -cx[(i, k)] * self.m;
                out[(3 + i, k)] = cx[(i, k)] * self.m;
            }
        }
        let rot = self.ic - cx * cx * self.m;
        for i in 0..3 {
            for k in 0..3 {
                out[(3 + i, 3 + k)] = rot[(i, k)];
            }
        }
        out
    }

    fn gravity_body(&self, q: &SVector<T, 7>) -> Vector3<T> {
        base_rotation(q).transpose() * Vector3::new(T::zero(), T::zero(), -self.g)
    }
}

impl<T: Real> FloatingMechanism<T, 7, 6> for FreeBody<T> {
    const VELOCITY_NAMES: [&'static str; 6] = ["vx", "vy", "vz", "wx", "wy", "wz"];

    fn mass_matrix(&self, _q: &SVector<T, 7>) -> SMatrix<T, 6, 6> {
        self.inertia()
    }

    fn bias(&self, q: &SVector<T, 7>, v: &SVector<T, 6>) -> SVector<T, 6> {
        let h = self.inertia() * v;
        let (p, l) = (
            Vector3::new(h[0], h[1], h[2]),
            Vector3::new(h[3], h[4], h[5]),
        );
        let (u, w) = (
            Vector3::new(v[0], v[1], v[2]),
            Vector3::new(v[3], v[4], v[5]),
        );
        let f = w.cross(&p);
        let n = u.cross(&p) + w.cross(&l);
        SVector::<T, 6>::new(f[0], f[1], f[2], n[0], n[1], n[2]) + self.gravity_torques(q)
    }

    fn gravity_torques(&self, q: &SVector<T, 7>) -> SVector<T, 6> {
        let f = self.gravity_body(q) * self.m;
        let n = self.c.cross(&f);
        -SVector::<T, 6>::new(f[0], f[1], f[2], n[0], n[1], n[2])
    }

    fn inverse_dynamics(
        &self,
        q: &SVector<T, 7>,
        v: &SVector<T, 6>,
        a: &SVector<T, 6>,
    ) -> SVector<T, 6> {
        self.inertia() * a + self.bias(q, v)
    }

    fn forward_dynamics(
        &self,
        q: &SVector<T, 7>,
        v: &SVector<T, 6>,
        tau: &SVector<T, 6>,
    ) -> Result<SVector<T, 6>, DynamicsError> {
        solve_spd(&self.inertia(), &(tau - self.bias(q, v)))
    }

    fn kinetic_energy(&self, _q: &SVector<T, 7>, v: &SVector<T, 6>) -> T {
        T::lit(0.5) * v.dot(&(self.inertia() * v))
    }

    fn potential_energy(&self, q: &SVector<T, 7>) -> T {
        let cog = Vector3::new(q[0], q[1], q[2]) + base_rotation(q) * self.c;
        self.m * self.g * cog[2]
    }
}

impl FreeBody<f64> {
    /// World-frame spatial momentum `(R p, x × R p + R L)` (about the world origin).
    fn world_momentum(&self, q: &SVector<f64, 7>, v: &SVector<f64, 6>) -> Vector6<f64> {
        let (r, x) = pose(q);
        to_world(&r, &x, &(self.inertia() * v))
    }
}

/// A base body with a second body on a revolute joint (axis `axis` through `r`, both in base
/// coordinates; body 2 is rotated by `Rot(axis, θ)` from the base), by a recursive Newton–Euler
/// in body coordinates (gravity as a base acceleration `(−g_b, 0)`).
#[derive(Clone, Copy, Debug)]
struct Jointed {
    m1: Matrix6<f64>,
    m2: Matrix6<f64>,
    masses: [f64; 2],
    cogs: [Vector3<f64>; 2],
    r: Vector3<f64>,
    axis: Vector3<f64>,
    g: f64,
}

impl Jointed {
    fn new(g: f64) -> Self {
        let c1 = Vector3::new(0.05, 0.02, -0.1);
        let c2 = Vector3::new(0.3, 0.04, 0.0);
        let rot = rodrigues(&Vector3::new(-0.2, 0.4, 0.1));
        let i1 = rot * Matrix3::from_diagonal(&Vector3::new(0.1, 0.2, 0.25)) * rot.transpose();
        let i2 = Matrix3::from_diagonal(&Vector3::new(0.002, 0.03, 0.031));
        Self {
            m1: spatial_inertia(3.0, &c1, &i1),
            m2: spatial_inertia(0.7, &c2, &i2),
            masses: [3.0, 0.7],
            cogs: [c1, c2],
            r: Vector3::new(0.2, 0.0, 0.1),
            axis: Vector3::new(0.0, 0.6, 0.8),
            g,
        }
    }

    /// Body velocities `ν₁, ν₂` and the joint rotation `E = Rot(axis, θ)`.
    fn velocities(
        &self,
        q: &SVector<f64, 8>,
        v: &SVector<f64, 7>,
    ) -> (Vector6<f64>, Vector6<f64>, Matrix3<f64>) {
        let e = rodrigues(&(self.axis * q[7]));
        let nu1 = Vector6::new(v[0], v[1], v[2], v[3], v[4], v[5]);
        let nu2 = self.transform(&e, &nu1) + self.s() * v[6];
        (nu1, nu2, e)
    }

    fn s(&self) -> Vector6<f64> {
        stack(&Vector3::zeros(), &self.axis)
    }

    /// Motion transform base → body 2: `(Eᵀ (v + ω × r), Eᵀ ω)`.
    fn transform(&self, e: &Matrix3<f64>, m: &Vector6<f64>) -> Vector6<f64> {
        let (v, w) = (lin(m), ang(m));
        stack(
            &(e.transpose() * (v + w.cross(&self.r))),
            &(e.transpose() * w),
        )
    }

    fn rnea(
        &self,
        q: &SVector<f64, 8>,
        v: &SVector<f64, 7>,
        a: &SVector<f64, 7>,
        g: f64,
    ) -> SVector<f64, 7> {
        let (nu1, nu2, e) = self.velocities(q, v);
        let gb = base_rotation(q).transpose() * Vector3::new(0.0, 0.0, -g);
        let a1 = Vector6::new(a[0], a[1], a[2], a[3], a[4], a[5]) - stack(&gb, &Vector3::zeros());
        let s = self.s();
        let a2 = self.transform(&e, &a1) + s * a[6] + cross_motion(&nu2, &(s * v[6]));
        let f1 = self.m1 * a1 + cross_force(&nu1, &(self.m1 * nu1));
        let f2 = self.m2 * a2 + cross_force(&nu2, &(self.m2 * nu2));
        let f2l = e * lin(&f2);
        let base = f1 + stack(&f2l, &(self.r.cross(&f2l) + e * ang(&f2)));
        SVector::<f64, 7>::from_fn(|i, _| if i < 6 { base[i] } else { s.dot(&f2) })
    }

    /// World poses of the two bodies.
    fn poses(&self, q: &SVector<f64, 8>) -> [(Matrix3<f64>, Vector3<f64>); 2] {
        let r1 = base_rotation(q);
        let x1 = Vector3::new(q[0], q[1], q[2]);
        let e = rodrigues(&(self.axis * q[7]));
        [(r1, x1), (r1 * e, x1 + r1 * self.r)]
    }

    fn world_momentum(&self, q: &SVector<f64, 8>, v: &SVector<f64, 7>) -> Vector6<f64> {
        let (nu1, nu2, _) = self.velocities(q, v);
        let [(r1, x1), (r2, x2)] = self.poses(q);
        to_world(&r1, &x1, &(self.m1 * nu1)) + to_world(&r2, &x2, &(self.m2 * nu2))
    }
}

impl FloatingMechanism<f64, 8, 7> for Jointed {
    const VELOCITY_NAMES: [&'static str; 7] = ["vx", "vy", "vz", "wx", "wy", "wz", "theta"];

    fn mass_matrix(&self, q: &SVector<f64, 8>) -> SMatrix<f64, 7, 7> {
        let zero = SVector::<f64, 7>::zeros();
        SMatrix::from_fn(|i, k| {
            let mut e = zero;
            e[k] = 1.0;
            self.rnea(q, &zero, &e, 0.0)[i]
        })
    }

    fn bias(&self, q: &SVector<f64, 8>, v: &SVector<f64, 7>) -> SVector<f64, 7> {
        self.rnea(q, v, &SVector::zeros(), self.g)
    }

    fn gravity_torques(&self, q: &SVector<f64, 8>) -> SVector<f64, 7> {
        self.rnea(q, &SVector::zeros(), &SVector::zeros(), self.g)
    }

    fn inverse_dynamics(
        &self,
        q: &SVector<f64, 8>,
        v: &SVector<f64, 7>,
        a: &SVector<f64, 7>,
    ) -> SVector<f64, 7> {
        self.rnea(q, v, a, self.g)
    }

    fn forward_dynamics(
        &self,
        q: &SVector<f64, 8>,
        v: &SVector<f64, 7>,
        tau: &SVector<f64, 7>,
    ) -> Result<SVector<f64, 7>, DynamicsError> {
        solve_spd(&self.mass_matrix(q), &(tau - self.bias(q, v)))
    }

    fn kinetic_energy(&self, q: &SVector<f64, 8>, v: &SVector<f64, 7>) -> f64 {
        let (nu1, nu2, _) = self.velocities(q, v);
        0.5 * (nu1.dot(&(self.m1 * nu1)) + nu2.dot(&(self.m2 * nu2)))
    }

    fn potential_energy(&self, q: &SVector<f64, 8>) -> f64 {
        let poses = self.poses(q);
        (0..2)
            .map(|k| {
                let (r, x) = poses[k];
                self.masses[k] * self.g * (x + r * self.cogs[k])[2]
            })
            .sum()
    }
}

// ---------------------------------------------------------------------------------------------
// Lie-group maps.

/// Velocities with `‖ω‖` from 0 through the series threshold up to 3 (< π).
fn test_velocities<const NV: usize>(rng: &mut Lcg) -> std::vec::Vec<SVector<f64, NV>> {
    let mut out = std::vec::Vec::new();
    for scale in [
        0.0, 1e-12, 1e-9, 1e-6, 1e-3, 0.0099, 0.01, 0.0101, 0.1, 1.0, 2.0, 3.0,
    ] {
        for _ in 0..20 {
            let mut v = rng.vector::<NV>(2.0);
            let w = Vector3::new(v[3], v[4], v[5]);
            let w = if w.norm() > 0.0 {
                w * (scale / w.norm())
            } else {
                w
            };
            for k in 0..3 {
                v[3 + k] = w[k];
            }
            out.push(v);
        }
    }
    out
}

#[test]
fn difference_inverts_integrate_down_to_zero_rotation() {
    let mut rng = Lcg(11);
    let mut worst = 0.0f64;
    for v in test_velocities::<6>(&mut rng) {
        let q = random_q::<7>(&mut rng);
        let q1 = integrate(&q, &v);
        assert!(q1.iter().all(|x| x.is_finite()), "{v}");
        assert!((quaternion(&q1).norm() - 1.0).abs() < 1e-15);
        let back = difference(&q, &q1);
        let err = (back - v).abs().max() / v.abs().max().max(1.0);
        worst = worst.max(err);
        assert!(err < 1e-13, "v = {v}, back = {back}, err {err:e}");
        // Exactly zero in, exactly the same configuration out.
        if v == SVector::<f64, 6>::zeros() {
            assert_eq!(q1, q);
            assert_eq!(back, SVector::<f64, 6>::zeros());
        }
    }
    // With a joint: the joint part is plain addition.
    for v in test_velocities::<7>(&mut rng) {
        let q = random_q::<8>(&mut rng);
        let q1 = integrate(&q, &v);
        assert_eq!(q1[7], q[7] + v[6]);
        let err = (difference(&q, &q1) - v).abs().max() / v.abs().max().max(1.0);
        worst = worst.max(err);
        assert!(err < 1e-13);
    }
    println!("difference(q, integrate(q, v)) − v: worst relative {worst:.2e}");
}

#[test]
fn tiny_rotations_agree_with_the_limit_to_first_order() {
    // For ‖ω‖ = 1e-9 the motion is a pure translation to within ~1e-9 ‖v‖.
    let mut rng = Lcg(3);
    let q = random_q::<7>(&mut rng);
    let mut v = rng.vector::<6>(1.0);
    let w = Vector3::new(v[3], v[4], v[5]).normalize() * 1e-9;
    for k in 0..3 {
        v[3 + k] = w[k];
    }
    let q1 = integrate(&q, &v);
    let (r, x) = pose(&q);
    let expected = x + r * Vector3::new(v[0], v[1], v[2]);
    assert!((Vector3::new(q1[0], q1[1], q1[2]) - expected).norm() < 1e-8);
    // Quaternion: quat ⊗ (ω/2, 1) to first order.
    let dq = Vector4::new(w[0] / 2.0, w[1] / 2.0, w[2] / 2.0, 1.0);
    assert!((quaternion(&q1) - quat_mul(&quaternion(&q), &dq)).norm() < 1e-17);
}

#[test]
fn integrate_is_the_screw_motion_of_a_constant_twist() {
    let mut rng = Lcg(5);
    for _ in 0..50 {
        let q = random_q::<7>(&mut rng);
        let v = rng.vector::<6>(2.0);
        let (u, w) = (lin(&v), ang(&v));
        let (r0, x0) = pose(&q);
        // Rotation about the axis n through r = ω × u / ‖ω‖² (body frame) plus translation
        // along it: x(t) = Rot(ωt)(−r) + r + (n·u) t n, R(t) = R₀ Rot(ωt).
        let n = w.normalize();
        let axis_point = w.cross(&u) / w.norm_squared();
        for t in [0.3, 1.0, 2.5] {
            let rot = rodrigues(&(w * t));
            let x = rot * (-axis_point) + axis_point + n * (n.dot(&u) * t);
            let q1 = integrate(&q, &(v * t));
            let (r1, x1) = pose(&q1);
            assert!((r1 - r0 * rot).abs().max() < 1e-14, "t = {t}");
            assert!((x1 - (x0 + r0 * x)).abs().max() < 1e-13, "t = {t}");
        }
    }
}

/// `ṗ = R u`, `q̇uat = ½ quat ⊗ (ω, 0)` for a constant body twist, by the flat RK4 in R⁷.
fn screw_by_small_steps(q: &SVector<f64, 7>, v: &SVector<f64, 6>, steps: usize) -> SVector<f64, 7> {
    let f = |y: &SVector<f64, 7>| {
        let r = quat_to_matrix(&quaternion(y));
        let pd = r * lin(v);
        let w = ang(v);
        let qd = quat_mul(&quaternion(y), &Vector4::new(w[0], w[1], w[2], 0.0)) * 0.5;
        SVector::<f64, 7>::from([pd[0], pd[1], pd[2], qd[0], qd[1], qd[2], qd[3]])
    };
    let h = 1.0 / steps as f64;
    let mut y = *q;
    for _ in 0..steps {
        let k1 = f(&y);
        let k2 = f(&(y + k1 * (h / 2.0)));
        let k3 = f(&(y + k2 * (h / 2.0)));
        let k4 = f(&(y + k3 * h));
        y += (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0);
    }
    y
}

#[test]
fn integrate_matches_many_small_steps() {
    let mut rng = Lcg(8);
    for _ in 0..20 {
        let q = random_q::<7>(&mut rng);
        let v = rng.vector::<6>(1.5);
        let reference = screw_by_small_steps(&q, &v, 2000);
        let q1 = integrate(&q, &v);
        assert!(
            (q1 - reference).abs().max() < 1e-11,
            "{}",
            (q1 - reference).abs().max()
        );
        // The group property: n steps of v/n are one step of v.
        let mut qn = q;
        for _ in 0..64 {
            qn = integrate(&qn, &(v / 64.0));
        }
        assert!((qn - q1).abs().max() < 1e-13);
    }
}

#[test]
fn derivative_of_integrate_is_the_base_velocity() {
    let mut rng = Lcg(9);
    for _ in 0..20 {
        let q = random_q::<8>(&mut rng);
        let v = rng.vector::<7>(2.0);
        let e = 1e-6;
        let d = (integrate(&q, &(v * e)) - integrate(&q, &(v * -e))) / (2.0 * e);
        let r = base_rotation(&q);
        let pd = r * Vector3::new(v[0], v[1], v[2]);
        let quat_rate = quat_mul(&quaternion(&q), &Vector4::new(v[3], v[4], v[5], 0.0)) * 0.5;
        let mut expected = SVector::<f64, 8>::zeros();
        for k in 0..3 {
            expected[k] = pd[k];
        }
        for k in 0..4 {
            expected[3 + k] = quat_rate[k];
        }
        expected[7] = v[6];
        assert!((d - expected).abs().max() < 1e-8, "{d} vs {expected}");
    }
}

#[test]
fn integrate_takes_pinocchios_quaternion_sign() {
    // A rotation by more than π: the result is in the hemisphere of the input quaternion.
    let mut rng = Lcg(12);
    for _ in 0..20 {
        let q = random_q::<7>(&mut rng);
        let w = rng.vector::<3>(1.0).normalize() * 4.0;
        let v = Vector6::new(0.1, 0.2, 0.3, w[0], w[1], w[2]);
        let q1 = integrate(&q, &v);
        assert!(quaternion(&q1).dot(&quaternion(&q)) >= 0.0);
        // Same rotation as quat ⊗ exp3(ω) (which has scalar part cos 2 < 0).
        let r = base_rotation(&q) * rodrigues(&w);
        assert!((base_rotation(&q1) - r).abs().max() < 1e-14);
        // The log takes the short way round: ω' = −(2π − 4) n.
        let back = difference(&q, &q1);
        let short = w.normalize() * (4.0 - 2.0 * core::f64::consts::PI);
        assert!((ang(&back) - short).abs().max() < 1e-13, "{back}");
    }
}

#[test]
fn neutral_normalize_and_configuration_checks() {
    let q0 = neutral::<f64, 8>();
    assert_eq!(
        q0,
        SVector::<f64, 8>::from([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0])
    );
    assert_eq!(base_rotation(&q0), Matrix3::identity());
    assert_eq!(check_configuration(&q0), Ok(()));

    let mut q = q0;
    q[3] = 0.6;
    q[6] = 0.6;
    assert_eq!(
        check_configuration(&q),
        Err(DynamicsError::NotUnitQuaternion {
            norm: (0.72f64).sqrt()
        })
    );
    let n = normalize(&q).unwrap();
    assert_eq!(check_configuration(&n), Ok(()));
    assert!((n[3] - 0.5f64.sqrt()).abs() < 1e-15 && n[3] == n[6]);
    // Just inside and just outside the tolerance.
    let mut q = q0;
    q[6] = 1.0 + 0.5e-8;
    assert_eq!(check_configuration(&q), Ok(()));
    q[6] = 1.0 + 2e-8;
    assert!(matches!(
        check_configuration(&q),
        Err(DynamicsError::NotUnitQuaternion { .. })
    ));
    // Zero and non-finite quaternions, a non-finite joint.
    let mut q = q0;
    q[6] = 0.0;
    let nf = |index| DynamicsError::NonFinite {
        argument: "q",
        index,
    };
    assert_eq!(normalize(&q), Err(nf(3)));
    q[5] = f64::NAN;
    assert_eq!(normalize(&q), Err(nf(5)));
    assert_eq!(check_configuration(&q), Err(nf(5)));
    let mut q = q0;
    q[7] = f64::INFINITY;
    assert_eq!(check_configuration(&q), Err(nf(7)));
    // normalize leaves position and joints alone.
    assert_eq!(normalize(&q).map(|x| x[7]), Ok(f64::INFINITY));
    // f32: a normalised quaternion passes.
    let q32 = normalize(&SVector::<f32, 7>::from([
        1.0, 2.0, 3.0, 0.1, 0.2, 0.3, 0.9,
    ]))
    .unwrap();
    assert_eq!(check_configuration(&q32), Ok(()));
}

#[test]
fn base_rotation_is_the_rotation_of_the_quaternion() {
    // q = (sin(α/2) n, cos(α/2)) rotates by α about n.
    let mut rng = Lcg(13);
    for _ in 0..20 {
        let n = rng.vector::<3>(1.0).normalize();
        let alpha = 2.5 * rng.next();
        let s = (alpha / 2.0).sin();
        let mut q = neutral::<f64, 7>();
        for k in 0..3 {
            q[3 + k] = s * n[k];
        }
        q[6] = (alpha / 2.0).cos();
        assert!((base_rotation(&q) - rodrigues(&(n * alpha))).abs().max() < 1e-15);
    }
}

// ---------------------------------------------------------------------------------------------
// Models against momentum and energy.

/// Along the motion through `(q, v)` with `v̇ = a`: `(q ⊕ ±ε v + ε²/2 a, v ± ε a)`.
fn nearby<const NQ: usize, const NV: usize>(
    q: &SVector<f64, NQ>,
    v: &SVector<f64, NV>,
    a: &SVector<f64, NV>,
    e: f64,
) -> (SVector<f64, NQ>, SVector<f64, NV>) {
    (integrate(q, &(v * e + a * (e * e / 2.0))), v + a * e)
}

#[test]
fn free_body_mass_matrix_is_its_kinetic_energy() {
    // T from finite differences of the COG position and of the rotation, independent of H.
    let body = FreeBody::new(9.81);
    let mut rng = Lcg(21);
    for _ in 0..20 {
        let q = random_q::<7>(&mut rng);
        let v = rng.vector::<6>(2.0);
        let e = 1e-6;
        let at = |s: f64| pose(&integrate(&q, &(v * s)));
        let ((rp, xp), (rm, xm)) = (at(e), at(-e));
        let cog_rate = ((xp + rp * body.c) - (xm + rm * body.c)) / (2.0 * e);
        let rdot = (rp - rm) / (2.0 * e);
        let (r, _) = pose(&q);
        let wx = rdot * r.transpose();
        let w_world = Vector3::new(wx[(2, 1)], wx[(0, 2)], wx[(1, 0)]);
        let t = 0.5 * body.m * cog_rate.norm_squared()
            + 0.5 * w_world.dot(&(r * body.ic * r.transpose() * w_world));
        let t_model = body.kinetic_energy(&q, &v);
        assert!(
            (t - t_model).abs() < 1e-8 * t_model.max(1.0),
            "{t} vs {t_model}"
        );
    }
}

#[test]
fn free_body_dynamics_are_the_rate_of_world_momentum() {
    // d/dt (world momentum) = gravity wrench + applied wrench, both in the world.
    let body = FreeBody::new(9.81);
    let mut rng = Lcg(22);
    for _ in 0..20 {
        let q = random_q::<7>(&mut rng);
        let v = rng.vector::<6>(2.0);
        let tau = rng.vector::<6>(5.0);
        let a = body.forward_dynamics_checked(&q, &v, &tau).unwrap();
        let e = 1e-6;
        let (qp, vp) = nearby(&q, &v, &a, e);
        let (qm, vm) = nearby(&q, &v, &a, -e);
        let rate = (body.world_momentum(&qp, &vp) - body.world_momentum(&qm, &vm)) / (2.0 * e);
        let (r, x) = pose(&q);
        let fg = Vector3::new(0.0, 0.0, -body.m * body.g);
        let gravity = stack(&fg, &((x + r * body.c).cross(&fg)));
        let expected = gravity + to_world(&r, &x, &tau);
        let scale = expected.abs().max().max(1.0);
        assert!(
            (rate - expected).abs().max() < 1e-8 * scale,
            "{rate} vs {expected}"
        );
        // The trait's pieces agree with one another.
        let id = body.inverse_dynamics_checked(&q, &v, &a).unwrap();
        assert!((id - tau).abs().max() < 1e-12);
        assert_eq!(body.bias(&q, &SVector::zeros()), body.gravity_torques(&q));
        // Power balance: dE/dt = τ · v.
        let de = (body.energy(&qp, &vp) - body.energy(&qm, &vm)) / (2.0 * e);
        assert!((de - tau.dot(&v)).abs() < 1e-7);
    }
}

#[test]
fn jointed_body_dynamics_balance_momentum_and_power() {
    let mech = Jointed::new(9.81);
    let mut rng = Lcg(23);
    for _ in 0..20 {
        let q = random_q::<8>(&mut rng);
        let v = rng.vector::<7>(2.0);
        let tau = rng.vector::<7>(3.0);
        let a = mech.forward_dynamics_checked(&q, &v, &tau).unwrap();
        let e = 1e-6;
        let (qp, vp) = nearby(&q, &v, &a, e);
        let (qm, vm) = nearby(&q, &v, &a, -e);
        let rate = (mech.world_momentum(&qp, &vp) - mech.world_momentum(&qm, &vm)) / (2.0 * e);
        // The joint torque is internal: only gravity and the base wrench move the momentum.
        let poses = mech.poses(&q);
        let mut expected = to_world(&poses[0].0, &poses[0].1, &Vector6::from_fn(|i, _| tau[i]));
        for (k, (r, x)) in poses.iter().enumerate() {
            let fg = Vector3::new(0.0, 0.0, -mech.masses[k] * mech.g);
            expected += stack(&fg, &((x + r * mech.cogs[k]).cross(&fg)));
        }
        let scale = expected.abs().max().max(1.0);
        assert!(
            (rate - expected).abs().max() < 1e-8 * scale,
            "{rate} vs {expected}"
        );
        let de = (mech.energy(&qp, &vp) - mech.energy(&qm, &vm)) / (2.0 * e);
        assert!((de - tau.dot(&v)).abs() < 1e-7, "{de} vs {}", tau.dot(&v));
        // H is symmetric and ½ vᵀ H v is the kinetic energy of the two bodies.
        let h = mech.mass_matrix(&q);
        assert!((h - h.transpose()).abs().max() < 1e-14);
        assert!((0.5 * v.dot(&(h * v)) - mech.kinetic_energy(&q, &v)).abs() < 1e-12);
    }
}

// ---------------------------------------------------------------------------------------------
// Integrators.

fn free_start() -> FloatingState<f64, 7, 6> {
    let mut q = neutral::<f64, 7>();
    let quat = Vector4::new(0.2, -0.3, 0.1, 0.9).normalize();
    for k in 0..4 {
        q[3 + k] = quat[k];
    }
    q[0] = 0.5;
    // Tumbling about a non-principal axis, with the origin off the COG.
    FloatingState::new(0.0, q, SVector::from([0.4, -0.2, 0.3, 3.0, -1.5, 2.0]))
}

fn no_torque<const NQ: usize, const NV: usize>(
    _t: f64,
    _q: &SVector<f64, NQ>,
    _v: &SVector<f64, NV>,
) -> SVector<f64, NV> {
    SVector::zeros()
}

#[test]
fn rk4_conserves_energy_and_momentum_of_a_tumbling_body() {
    let body = FreeBody::new(0.0);
    let start = free_start();
    let (e0, p0) = (
        body.energy(&start.q, &start.v),
        body.world_momentum(&start.q, &start.v),
    );
    let end = rk4(&body, no_torque, start, 1e-3, 1000).unwrap();
    assert_eq!(end.t, 1.0);
    let de = (body.energy(&end.q, &end.v) - e0).abs();
    let dp = (body.world_momentum(&end.q, &end.v) - p0).abs().max();
    println!("rk4, tumbling body, h = 1e-3, 1 s: energy drift {de:.2e}, momentum drift {dp:.2e}");
    assert!(de < 1e-10 && dp < 1e-10, "{de:e} {dp:e}");
    assert!((quaternion(&end.q).norm() - 1.0).abs() < 1e-15);
    // The body did tumble.
    assert!(difference::<f64, 7, 6>(&start.q, &end.q).abs().max() > 1.0);

    // With a joint (and an internal joint torque): momentum is conserved, energy changes by the
    // joint's work, which is zero here for a zero torque.
    let mech = Jointed::new(0.0);
    let mut q = neutral::<f64, 8>();
    q[7] = 0.4;
    let start = FloatingState::new(0.0, q, SVector::from([0.1, 0.2, -0.1, 1.0, -2.0, 0.5, 3.0]));
    let (e0, p0) = (
        mech.energy(&start.q, &start.v),
        mech.world_momentum(&start.q, &start.v),
    );
    // (Fewer, longer steps than above: this model's RNEA-built H is slow without optimisation.)
    let end = rk4(&mech, no_torque, start, 2e-3, 500).unwrap();
    let de = (mech.energy(&end.q, &end.v) - e0).abs();
    let dp = (mech.world_momentum(&end.q, &end.v) - p0).abs().max();
    println!("rk4, jointed body, h = 2e-3, 1 s: energy drift {de:.2e}, momentum drift {dp:.2e}");
    assert!(de < 1e-10 && dp < 1e-10, "{de:e} {dp:e}");
    let spring = |_t: f64, q: &SVector<f64, 8>, _v: &SVector<f64, 7>| {
        SVector::<f64, 7>::from_fn(|i, _| if i == 6 { -2.0 * q[7] } else { 0.0 })
    };
    let end = rk4(&mech, spring, start, 1e-3, 250).unwrap();
    let dp = (mech.world_momentum(&end.q, &end.v) - p0).abs().max();
    assert!(dp < 1e-10, "{dp:e}");
}

/// Reference: the flat RK4 in `(p, quat, v) ∈ R¹³` with `ṗ = R u`, `q̇uat = ½ quat ⊗ (ω, 0)`,
/// `v̇ = H⁻¹ (τ − B)`: a classic fourth-order method, independent of `⊕`.
fn flat_reference(
    body: &FreeBody<f64>,
    start: &FloatingState<f64, 7, 6>,
    steps: usize,
) -> FloatingState<f64, 7, 6> {
    let f = |y: &SVector<f64, 13>| {
        let q = SVector::<f64, 7>::from_fn(|i, _| y[i]);
        let v = SVector::<f64, 6>::from_fn(|i, _| y[7 + i]);
        let qn = normalize(&q).unwrap();
        let a = body
            .forward_dynamics_checked(&qn, &v, &drive(0.0, &qn, &v))
            .unwrap();
        let pd = quat_to_matrix(&quaternion(&q)) * lin(&v);
        let w = ang(&v);
        let qd = quat_mul(&quaternion(&q), &Vector4::new(w[0], w[1], w[2], 0.0)) * 0.5;
        SVector::<f64, 13>::from_fn(|i, _| match i {
            0..3 => pd[i],
            3..7 => qd[i - 3],
            _ => a[i - 7],
        })
    };
    let h = 1.0 / steps as f64;
    let mut y = SVector::<f64, 13>::from_fn(|i, _| if i < 7 { start.q[i] } else { start.v[i - 7] });
    for _ in 0..steps {
        let k1 = f(&y);
        let k2 = f(&(y + k1 * (h / 2.0)));
        let k3 = f(&(y + k2 * (h / 2.0)));
        let k4 = f(&(y + k3 * h));
        y += (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0);
    }
    let q = normalize(&SVector::<f64, 7>::from_fn(|i, _| y[i])).unwrap();
    FloatingState::new(1.0, q, SVector::from_fn(|i, _| y[7 + i]))
}

/// A smooth state-dependent drive (time-independent, so the flat reference may ignore `t`).
fn drive(_t: f64, q: &SVector<f64, 7>, v: &SVector<f64, 6>) -> SVector<f64, 6> {
    SVector::from_fn(|i, _| 0.5 * (q[i] + q[i + 1]).sin() - 0.1 * v[i])
}

fn state_error(a: &FloatingState<f64, 7, 6>, b: &FloatingState<f64, 7, 6>) -> f64 {
    difference::<f64, 7, 6>(&a.q, &b.q)
        .abs()
        .max()
        .max((a.v - b.v).abs().max())
}

type Method = fn(&FreeBody<f64>, FloatingState<f64, 7, 6>, f64, usize) -> FloatingState<f64, 7, 6>;

fn observed_orders(name: &str, method: Method, steps: usize) -> [f64; 2] {
    let body = FreeBody::new(9.81);
    let start = free_start();
    // RK4's error at 50 steps is ~3e-6, so 5000 steps are ~3e-14 accurate.
    static REFERENCE: std::sync::OnceLock<FloatingState<f64, 7, 6>> = std::sync::OnceLock::new();
    let reference = *REFERENCE.get_or_init(|| flat_reference(&body, &start, 5000));
    let errors: [f64; 3] = core::array::from_fn(|k| {
        let n = steps << k;
        let end = method(&body, start, 1.0 / n as f64, n);
        assert!((end.t - 1.0).abs() < 1e-14);
        state_error(&end, &reference)
    });
    let orders = [
        (errors[0] / errors[1]).log2(),
        (errors[1] / errors[2]).log2(),
    ];
    println!(
        "order {name:>20}: h = 1/{}, 1/{}, 1/{}: error {:.3e}, {:.3e}, {:.3e}; order {:.3}, {:.3}",
        steps,
        steps * 2,
        steps * 4,
        errors[0],
        errors[1],
        errors[2],
        orders[0],
        orders[1]
    );
    orders
}

#[test]
fn rk4_on_the_manifold_is_fourth_order() {
    let orders = observed_orders("rk4", |b, s, h, n| rk4(b, drive, s, h, n).unwrap(), 50);
    for o in orders {
        assert!((o - 4.0).abs() < 0.3, "{orders:?}");
    }
}

/// Crocoddyl's RK4 as written (stage tangents `kᵢ = vᵢ`, no `dexp⁻¹`), test-side.
fn uncorrected_rk4(
    body: &FreeBody<f64>,
    start: FloatingState<f64, 7, 6>,
    h: f64,
    steps: usize,
) -> FloatingState<f64, 7, 6> {
    let f = |q: &SVector<f64, 7>, v: &SVector<f64, 6>| {
        body.forward_dynamics_checked(q, v, &drive(0.0, q, v))
            .unwrap()
    };
    let mut s = start;
    for k in 0..steps {
        let (q, v) = (s.q, s.v);
        let a1 = f(&q, &v);
        let v2 = v + a1 * (h / 2.0);
        let a2 = f(&integrate(&q, &(v * (h / 2.0))), &v2);
        let v3 = v + a2 * (h / 2.0);
        let a3 = f(&integrate(&q, &(v2 * (h / 2.0))), &v3);
        let v4 = v + a3 * h;
        let a4 = f(&integrate(&q, &(v3 * h)), &v4);
        s = FloatingState::new(
            (k + 1) as f64 * h,
            integrate(&q, &((v + (v2 + v3) * 2.0 + v4) * (h / 6.0))),
            v + (a1 + (a2 + a3) * 2.0 + a4) * (h / 6.0),
        );
    }
    s
}

/// Why [`rk4_step`] corrects its stage tangents: without `dexp⁻¹` the configuration of a
/// tumbling body is only second-order accurate.
#[test]
fn rk4_without_the_dexp_correction_is_second_order() {
    let orders = observed_orders("rk4 without dexp⁻¹", uncorrected_rk4, 50);
    for o in orders {
        assert!((o - 2.0).abs() < 0.2, "{orders:?}");
    }
}

#[test]
fn semi_implicit_euler_on_the_manifold_is_first_order() {
    let orders = observed_orders(
        "semi-implicit Euler",
        |b, s, h, n| semi_implicit_euler(b, drive, s, h, n).unwrap(),
        400,
    );
    for o in orders {
        assert!((o - 1.0).abs() < 0.15, "{orders:?}");
    }
}

#[test]
fn integrators_report_bad_states_and_do_not_allocate() {
    let body = FreeBody::new(9.81);
    let start = free_start();
    let (count, end) = allocations_in(|| rk4(&body, drive, start, 1e-3, 10));
    assert_eq!(count, 0);
    assert!(end.is_ok());
    let (count, end) = allocations_in(|| semi_implicit_euler(&body, drive, start, 1e-3, 10));
    assert_eq!(count, 0);
    assert!(end.is_ok());

    let mut bad = start;
    bad.q[6] += 0.01;
    assert!(matches!(
        rk4_step(&body, no_torque, &bad, 1e-3),
        Err(DynamicsError::NotUnitQuaternion { .. })
    ));
    assert!(matches!(
        semi_implicit_euler_step(&body, no_torque, &bad, 1e-3),
        Err(DynamicsError::NotUnitQuaternion { .. })
    ));
    let mut bad = start;
    bad.v[4] = f64::NAN;
    assert_eq!(
        rk4_step(&body, no_torque, &bad, 1e-3),
        Err(DynamicsError::NonFiniteAt {
            argument: "qd",
            index: 4,
            t: start.t,
        })
    );
    let nan_torque = |_t: f64, _q: &SVector<f64, 7>, _v: &SVector<f64, 6>| {
        SVector::<f64, 6>::from([0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0])
    };
    assert_eq!(
        rk4(&body, nan_torque, start, 1e-3, 3),
        Err(DynamicsError::NonFiniteAt {
            argument: "tau",
            index: 2,
            t: start.t,
        })
    );
    assert_eq!(
        body.inverse_dynamics_checked(&start.q, &start.v, &SVector::from([f64::NAN; 6])),
        Err(DynamicsError::NonFinite {
            argument: "qdd",
            index: 0
        })
    );
}

/// Start time and step of the error tests (as the flat integrators' tests).
const T0: f64 = 1.0;
const DT: f64 = 0.01;
/// Where the control starts to fail: between stages of both methods.
const T_STAR: f64 = T0 + 0.0125;

/// The four manifold integrators from `$start` with the control closure `$control` (written out
/// at each call, so that its argument types are inferred): 10 steps of `DT`, or one step of
/// `2·DT`. Each row: the name, the result, the times the closure saw (taken from `$log`), and
/// the first stage time at or after `T_STAR`, worked out by hand (`None`: none reaches it).
macro_rules! every_floating_integrator {
    ($mech:expr, $start:expr, $log:expr, $control:expr) => {{
        let (m, s) = ($mech, $start);
        [
            (
                "semi_implicit_euler",
                semi_implicit_euler(m, $control, s, DT, 10),
                $log.take(),
                // Stages T0 + k·DT: 1.01 < 1.0125 ≤ 1.02.
                Some(T0 + 2.0 * DT),
            ),
            (
                "semi_implicit_euler_step",
                semi_implicit_euler_step(m, $control, &s, 2.0 * DT),
                $log.take(),
                None,
            ),
            (
                "rk4",
                rk4(m, $control, s, DT, 10),
                $log.take(),
                // Step 1 from T0 + DT: stages +0, +DT/2.
                Some((T0 + DT) + DT * 0.5),
            ),
            (
                "rk4_step",
                rk4_step(m, $control, &s, 2.0 * DT),
                $log.take(),
                // Stages T0, T0 + DT, T0 + DT, T0 + 2·DT.
                Some(T0 + 2.0 * DT),
            ),
        ]
    }};
}

fn floating_error_start() -> FloatingState<f64, 7, 6> {
    FloatingState::new(T0, free_start().q, free_start().v)
}

/// A NaN torque at `t ≥ T_STAR` is `NonFiniteAt { "tau", 2, t }` at the first stage time at or
/// after it; a closure's `Err(e)` at `t ≥ T_STAR` is `e` unchanged (even a `NonFinite` of its
/// own), at the same stage.
#[test]
fn manifold_integrators_report_the_stage_time_and_pass_control_errors_on() {
    let body = FreeBody::new(9.81);
    let log = RefCell::new(Vec::new());
    let check_log = |name: &str, log: &[f64], expected: f64| {
        let (&last, earlier) = log.split_last().expect(name);
        assert_eq!(last, expected, "{name}: last call");
        assert!(earlier.iter().all(|&t| t < T_STAR), "{name}: {earlier:?}");
    };
    let rows = every_floating_integrator!(&body, floating_error_start(), log, |t, _q, _v| {
        log.borrow_mut().push(t);
        let x = if t >= T_STAR { f64::NAN } else { 0.1 };
        SVector::<f64, 6>::from([0.0, 0.0, x, 0.0, 0.0, 0.0])
    });
    for (name, result, log, expected) in rows {
        match expected {
            None => assert!(result.is_ok(), "{name}: {result:?}"),
            Some(t) => {
                check_log(name, &log, t);
                assert_eq!(
                    result,
                    Err(DynamicsError::NonFiniteAt {
                        argument: "tau",
                        index: 2,
                        t
                    }),
                    "{name}"
                );
            }
        }
    }
    let own_nan = DynamicsError::NonFinite {
        argument: "tau",
        index: 9,
    };
    for e in [DynamicsError::SingularActuation, own_nan] {
        let rows = every_floating_integrator!(&body, floating_error_start(), log, |t, _q, _v| {
            log.borrow_mut().push(t);
            if t >= T_STAR {
                Err(e)
            } else {
                Ok(SVector::zeros())
            }
        });
        for (name, result, log, expected) in rows {
            match expected {
                None => assert!(result.is_ok(), "{name}: {result:?}"),
                Some(t) => {
                    check_log(name, &log, t);
                    assert_eq!(result, Err(e), "{name}");
                }
            }
        }
    }
    // `Ok(τ)` integrates exactly as `τ`.
    let plain = every_floating_integrator!(&body, free_start(), log, drive);
    let wrapped =
        every_floating_integrator!(&body, free_start(), log, |t, q, v| Ok(drive(t, q, v)));
    for ((name, a, ..), (_, b, ..)) in plain.into_iter().zip(wrapped) {
        assert!(a.is_ok(), "{name}");
        assert_eq!(a, b, "{name}");
    }
}

/// A NaN start configuration or velocity is `NonFiniteAt` the start time, found before the
/// closure is called.
#[test]
fn manifold_integrators_report_a_nan_start_at_the_start_time() {
    let body = FreeBody::new(9.81);
    let log = RefCell::new(Vec::<f64>::new());
    let (mut bad_q, mut bad_v) = (floating_error_start(), floating_error_start());
    bad_q.q[5] = f64::NAN;
    bad_v.v[1] = f64::INFINITY;
    for (s, argument, index) in [(bad_q, "q", 5), (bad_v, "qd", 1)] {
        let rows = every_floating_integrator!(&body, s, log, |t, _q, _v| {
            log.borrow_mut().push(t);
            SVector::<f64, 6>::zeros()
        });
        for (name, result, log, _) in rows {
            assert_eq!(
                result,
                Err(DynamicsError::NonFiniteAt {
                    argument,
                    index,
                    t: T0
                }),
                "{name}"
            );
            assert!(log.is_empty(), "{name}: the closure saw a bad state");
        }
    }
}

/// [`FreeBody`] whose `integrate` returns a zero quaternion at its `fail_at`-th call (from 1),
/// which the integrators' renormalisation cannot repair.
struct ZeroQuaternionAt {
    body: FreeBody<f64>,
    calls: Cell<usize>,
    fail_at: usize,
}

impl FloatingMechanism<f64, 7, 6> for ZeroQuaternionAt {
    const VELOCITY_NAMES: [&'static str; 6] = FreeBody::<f64>::VELOCITY_NAMES;
    fn mass_matrix(&self, q: &SVector<f64, 7>) -> SMatrix<f64, 6, 6> {
        self.body.mass_matrix(q)
    }
    fn bias(&self, q: &SVector<f64, 7>, v: &SVector<f64, 6>) -> SVector<f64, 6> {
        self.body.bias(q, v)
    }
    fn gravity_torques(&self, q: &SVector<f64, 7>) -> SVector<f64, 6> {
        self.body.gravity_torques(q)
    }
    fn inverse_dynamics(
        &self,
        q: &SVector<f64, 7>,
        v: &SVector<f64, 6>,
        a: &SVector<f64, 6>,
    ) -> SVector<f64, 6> {
        self.body.inverse_dynamics(q, v, a)
    }
    fn forward_dynamics(
        &self,
        q: &SVector<f64, 7>,
        v: &SVector<f64, 6>,
        tau: &SVector<f64, 6>,
    ) -> Result<SVector<f64, 6>, DynamicsError> {
        self.body.forward_dynamics(q, v, tau)
    }
    fn kinetic_energy(&self, q: &SVector<f64, 7>, v: &SVector<f64, 6>) -> f64 {
        self.body.kinetic_energy(q, v)
    }
    fn potential_energy(&self, q: &SVector<f64, 7>) -> f64 {
        self.body.potential_energy(q)
    }
    fn integrate(&self, q: &SVector<f64, 7>, v: &SVector<f64, 6>) -> SVector<f64, 7> {
        let n = self.calls.get() + 1;
        self.calls.set(n);
        let mut out = integrate(q, v);
        if n == self.fail_at {
            out.fixed_rows_mut::<4>(3).fill(0.0);
        }
        out
    }
}

/// A configuration that cannot be renormalised is `NonFiniteAt { "q", 3, t }` at the time of
/// that configuration: RK4's `⊕`s are the stages at `t + h/2`, `t + h/2`, `t + h` and the end,
/// `t + h`; semi-implicit Euler's the end of the step.
#[test]
fn a_configuration_that_cannot_be_renormalised_is_reported_at_its_time() {
    let s = floating_error_start();
    let at = |t| {
        Err(DynamicsError::NonFiniteAt {
            argument: "q",
            index: 3,
            t,
        })
    };
    let body = |fail_at| ZeroQuaternionAt {
        body: FreeBody::new(9.81),
        calls: Cell::new(0),
        fail_at,
    };
    let rk4_times = [T0 + DT * 0.5, T0 + DT * 0.5, T0 + DT, T0 + DT];
    for (k, &t) in rk4_times.iter().enumerate() {
        let m = body(k + 1);
        assert_eq!(rk4_step(&m, no_torque, &s, DT), at(t), "⊕ number {}", k + 1);
        assert_eq!(m.calls.get(), k + 1);
    }
    // The second step's second stage (call 6 of 4 per step).
    assert_eq!(
        rk4(&body(6), no_torque, s, DT, 10),
        at((T0 + DT) + DT * 0.5)
    );
    assert_eq!(
        semi_implicit_euler(&body(3), no_torque, s, DT, 10),
        at((T0 + 2.0 * DT) + DT)
    );
    assert!(rk4(&body(0), no_torque, s, DT, 10).is_ok());
}

#[test]
fn works_in_f32() {
    let body = FreeBody::<f32> {
        m: 2.0,
        c: Vector3::new(0.1, 0.0, 0.2),
        ic: Matrix3::from_diagonal(&Vector3::new(0.1, 0.2, 0.3)),
        g: 9.81,
    };
    let q = normalize(&SVector::<f32, 7>::from([
        0.0, 0.0, 1.0, 0.1, 0.2, -0.3, 0.9,
    ]))
    .unwrap();
    let v = SVector::<f32, 6>::from([0.3, 0.1, -0.2, 1.0, 0.5, -0.7]);
    let back = difference(&q, &integrate(&q, &v));
    assert!((back - v).abs().max() < 1e-5, "{back}");
    let start = FloatingState::new(0.0f32, q, v);
    let free = |_t: f32, _q: &SVector<f32, 7>, _v: &SVector<f32, 6>| SVector::<f32, 6>::zeros();
    let end = rk4(&body, free, start, 1e-2, 100).unwrap();
    let drift = (body.energy(&end.q, &end.v) - body.energy(&q, &v)).abs();
    assert!(drift < 1e-3, "{drift}");
}

// ---------------------------------------------------------------------------------------------
// Contacts.

/// `[[H, −Jᵀ], [J, 0]] (v̇, λ) = (rhs, −γ)` by nalgebra's (dense, heap) LU.
fn dense_kkt<const NV: usize, const NC: usize>(
    h: &SMatrix<f64, NV, NV>,
    rhs: &SVector<f64, NV>,
    j: &SMatrix<f64, NC, NV>,
    gamma: &SVector<f64, NC>,
) -> (SVector<f64, NV>, SVector<f64, NC>) {
    let n = NV + NC;
    let mut k = nalgebra::DMatrix::<f64>::zeros(n, n);
    let mut b = nalgebra::DVector::<f64>::zeros(n);
    for r in 0..NV {
        b[r] = rhs[r];
        for c in 0..NV {
            k[(r, c)] = h[(r, c)];
        }
        for c in 0..NC {
            k[(r, NV + c)] = -j[(c, r)];
            k[(NV + c, r)] = j[(c, r)];
        }
    }
    for c in 0..NC {
        b[NV + c] = -gamma[c];
    }
    let x = k.lu().solve(&b).unwrap();
    (
        SVector::from_fn(|i, _| x[i]),
        SVector::from_fn(|i, _| x[NV + i]),
    )
}

#[test]
fn contact_dynamics_matches_the_dense_kkt_solve() {
    let mut rng = Lcg(31);
    for _ in 0..50 {
        let a = SMatrix::<f64, 7, 7>::from_fn(|_, _| rng.next());
        let h = a * a.transpose() + SMatrix::<f64, 7, 7>::identity() * 0.5;
        let rhs = rng.vector::<7>(5.0);
        let j = SMatrix::<f64, 4, 7>::from_fn(|_, _| rng.next());
        let gamma = rng.vector::<4>(2.0);
        let (acc, lambda) = contact_dynamics(&h, &rhs, &j, &gamma).unwrap();
        let (acc_ref, lambda_ref) = dense_kkt(&h, &rhs, &j, &gamma);
        let scale = acc_ref.abs().max().max(lambda_ref.abs().max()).max(1.0);
        assert!((acc - acc_ref).abs().max() < 1e-11 * scale);
        assert!((lambda - lambda_ref).abs().max() < 1e-11 * scale);
        // The equations themselves.
        assert!((h * acc - rhs - j.transpose() * lambda).abs().max() < 1e-11 * scale);
        assert!((j * acc + gamma).abs().max() < 1e-11 * scale);
    }
    // No constraints: plain forward dynamics.
    let h = SMatrix::<f64, 6, 6>::identity() * 2.0;
    let rhs = SVector::<f64, 6>::from([1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    let (acc, lambda) =
        contact_dynamics(&h, &rhs, &SMatrix::<f64, 0, 6>::zeros(), &SVector::zeros()).unwrap();
    assert_eq!(acc, rhs / 2.0);
    assert_eq!(lambda.len(), 0);
}

/// A body standing on a point contact at its base origin, COG straight above it: world-frame
/// point velocity `R v_lin`, so `J = [R 0]` and `γ = J̇ v = 0` at rest.
#[test]
fn a_resting_body_is_pushed_up_by_m_g() {
    let mut body = FreeBody::new(9.81);
    body.c = Vector3::new(0.0, 0.0, 0.4);
    for yaw in [0.0, 0.7, -2.0] {
        let mut q = neutral::<f64, 7>();
        q[5] = (yaw / 2.0f64).sin();
        q[6] = (yaw / 2.0f64).cos();
        let v = SVector::<f64, 6>::zeros();
        let r = base_rotation(&q);
        let mut j = SMatrix::<f64, 3, 6>::zeros();
        j.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
        let rhs = -body.bias(&q, &v);
        let (acc, lambda) =
            contact_dynamics(&body.mass_matrix(&q), &rhs, &j, &SVector::zeros()).unwrap();
        let weight = body.m * body.g;
        assert!(
            (lambda - Vector3::new(0.0, 0.0, weight)).abs().max() < 1e-12,
            "{lambda}"
        );
        assert!(acc.abs().max() < 1e-12, "{acc}");
    }
    // Tilted, the COG is no longer above the contact: it falls, and the ground pushes up with
    // less than its weight (and never pulls).
    let mut q = neutral::<f64, 7>();
    q[3] = (0.3f64).sin();
    q[6] = (0.3f64).cos();
    let r = base_rotation(&q);
    let mut j = SMatrix::<f64, 3, 6>::zeros();
    j.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
    let v = SVector::<f64, 6>::zeros();
    let (acc, lambda) = contact_dynamics(
        &body.mass_matrix(&q),
        &(-body.bias(&q, &v)),
        &j,
        &SVector::zeros(),
    )
    .unwrap();
    assert!(lambda[2] > 0.0 && lambda[2] < body.m * body.g, "{lambda}");
    assert!((j * acc).abs().max() < 1e-12);
    assert!(acc[3].abs() > 0.1);
}

#[test]
fn dependent_contact_rows_are_a_singular_constraint() {
    let mut rng = Lcg(32);
    let a = SMatrix::<f64, 6, 6>::from_fn(|_, _| rng.next());
    let h = a * a.transpose() + SMatrix::<f64, 6, 6>::identity();
    let rhs = rng.vector::<6>(1.0);
    let mut j = SMatrix::<f64, 4, 6>::from_fn(|_, _| rng.next());
    // Row 3 duplicates row 0.
    let row = j.row(0).into_owned();
    j.set_row(3, &row);
    let gamma = rng.vector::<4>(1.0);
    assert_eq!(
        contact_dynamics(&h, &rhs, &j, &gamma),
        Err(DynamicsError::SingularConstraint)
    );
    // A combination of two rows, and a zero row.
    let combo = j.row(1) * 0.3 - j.row(2) * 1.7;
    j.set_row(3, &combo);
    assert_eq!(
        contact_dynamics(&h, &rhs, &j, &gamma),
        Err(DynamicsError::SingularConstraint)
    );
    j.set_row(3, &SMatrix::<f64, 1, 6>::zeros());
    assert_eq!(
        contact_dynamics(&h, &rhs, &j, &gamma),
        Err(DynamicsError::SingularConstraint)
    );
    // Seven rows on six velocities can never be independent.
    let j7 = SMatrix::<f64, 7, 6>::from_fn(|_, _| rng.next());
    assert_eq!(
        contact_dynamics(&h, &rhs, &j7, &rng.vector::<7>(1.0)),
        Err(DynamicsError::SingularConstraint)
    );
    // An indefinite H is reported as such.
    assert!(matches!(
        contact_dynamics(&(-h), &rhs, &j, &gamma),
        Err(DynamicsError::NotPositiveDefinite { pivot: 0 })
    ));
}

#[test]
fn contact_dynamics_names_non_finite_inputs_and_does_not_allocate() {
    let h = SMatrix::<f64, 6, 6>::identity();
    let rhs = SVector::<f64, 6>::zeros();
    let j = SMatrix::<f64, 2, 6>::from_fn(|r, c| if r == c { 1.0 } else { 0.0 });
    let gamma = SVector::<f64, 2>::zeros();
    let nf = |argument, index| Err(DynamicsError::NonFinite { argument, index });
    let mut bad_h = h;
    bad_h[(1, 2)] = f64::NAN;
    assert_eq!(contact_dynamics(&bad_h, &rhs, &j, &gamma), nf("h", 13));
    let mut bad_rhs = rhs;
    bad_rhs[4] = f64::INFINITY;
    assert_eq!(contact_dynamics(&h, &bad_rhs, &j, &gamma), nf("tau", 4));
    let mut bad_j = j;
    bad_j[(1, 0)] = f64::NAN;
    assert_eq!(contact_dynamics(&h, &rhs, &bad_j, &gamma), nf("j", 1));
    let bad_gamma = SVector::<f64, 2>::from([0.0, f64::NAN]);
    assert_eq!(contact_dynamics(&h, &rhs, &j, &bad_gamma), nf("gamma", 1));
    // A result that overflows.
    let huge = SVector::<f64, 6>::from_element(1e308);
    let tiny_h = h * 1e-10;
    assert!(matches!(
        contact_dynamics(&tiny_h, &huge, &j, &gamma),
        Err(DynamicsError::NonFinite { .. })
    ));
    let (count, out) = allocations_in(|| contact_dynamics(&h, &rhs, &j, &gamma));
    assert_eq!(count, 0);
    assert!(out.is_ok());
}

// ---------------------------------------------------------------------------------------------
// Pinocchio, entry by entry.

/// The maps and both models against Pinocchio 4.1 (`integrate`, `difference`, `crba`,
/// `nonLinearEffects`, `aba`; values recorded by `cogdyn-runtime/scripts/pinocchio_reference.py`
/// for the same models, rotations from zero and 1e-9 up to 3.1 rad).
#[test]
fn maps_and_models_match_pinocchio() {
    use super::pinocchio_reference::{Case, FREE_BODY, JOINTED};

    fn check<M, const NQ: usize, const NV: usize, const NH: usize>(
        name: &str,
        mech: &M,
        cases: &[Case<NQ, NV, NH>],
    ) where
        M: FloatingMechanism<f64, NQ, NV>,
    {
        let close = |what: &str, k: usize, ours: &[f64], theirs: &[f64], tol: f64| {
            let scale = theirs.iter().fold(1.0f64, |m, x| m.max(x.abs()));
            let err = ours
                .iter()
                .zip(theirs)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            println!(
                "pinocchio {name} case {k} {what}: relative error {:.1e}",
                err / scale
            );
            assert!(
                err <= tol * scale,
                "{name} case {k} {what}: error {err:e}\nours   {ours:?}\ntheirs {theirs:?}"
            );
        };
        for (k, c) in cases.iter().enumerate() {
            let q = SVector::<f64, NQ>::from(c.q);
            let v = SVector::<f64, NV>::from(c.v);
            let tau = SVector::<f64, NV>::from(c.tau);
            let q1 = SVector::<f64, NQ>::from(c.q1);
            close(
                "integrate",
                k,
                integrate(&q, &v).as_slice(),
                &c.integrate,
                1e-13,
            );
            let d: SVector<f64, NV> = difference(&q, &q1);
            close("difference", k, d.as_slice(), &c.difference, 1e-13);
            let h = mech.mass_matrix(&q).transpose(); // row-major, as recorded
            close("mass matrix", k, h.as_slice(), &c.mass_matrix, 1e-13);
            close("bias", k, mech.bias(&q, &v).as_slice(), &c.bias, 1e-13);
            let a = mech.forward_dynamics_checked(&q, &v, &tau).unwrap();
            close(
                "forward dynamics",
                k,
                a.as_slice(),
                &c.forward_dynamics,
                1e-12,
            );
        }
    }
    check("free body", &FreeBody::new(9.81), &FREE_BODY);
    check("jointed", &Jointed::new(9.81), &JOINTED);
}

// ---------------------------------------------------------------------------------------------
// Configuration layouts with spherical joints.

/// `[θ, quat (spherical), θ, p, quat…]` is not a layout (a free-flyer after a joint is fine for
/// the functions, the generated code puts it first); the sizes must match.
#[test]
fn layouts_fit_their_vectors() {
    let sph = |q, v| QuaternionJoint {
        kind: QuaternionKind::Spherical,
        q,
        v,
    };
    assert!(layout_fits(FREE_FLYER_LAYOUT, 7, 6));
    assert!(layout_fits(FREE_FLYER_LAYOUT, 9, 8));
    assert!(!layout_fits(FREE_FLYER_LAYOUT, 8, 8));
    assert!(layout_fits(&[sph(1, 1)], 6, 5));
    assert!(layout_fits(
        &[QuaternionJoint::FREE_FLYER, sph(7, 6), sph(12, 10)],
        17,
        14
    ));
    assert!(!layout_fits(&[sph(1, 2)], 6, 5), "scalar runs differ");
    assert!(!layout_fits(&[sph(2, 2), sph(4, 4)], 10, 8), "overlap");
    assert!(!layout_fits(&[sph(0, 0)], 3, 2), "too short");
}

/// A spherical joint between two scalar joints: `integrate_with` is `quat ⊗ exp3(ω)` (checked
/// against Rodrigues' formula on the rotation matrices) and the scalars add, `difference_with`
/// inverts it, and the free-flyer layout gives exactly the free functions.
#[test]
fn spherical_layout_integrates_on_so3() {
    let layout = [QuaternionJoint {
        kind: QuaternionKind::Spherical,
        q: 1,
        v: 1,
    }];
    let mut rng = Lcg(31);
    for _ in 0..16 {
        let quat = random_unit_quaternion(&mut rng);
        let q = SVector::<f64, 6>::from_column_slice(&[
            rng.next(),
            quat[0],
            quat[1],
            quat[2],
            quat[3],
            rng.next(),
        ]);
        let v = SVector::<f64, 5>::from_fn(|_, _| 2.0 * rng.next());
        let q1 = integrate_with(&layout, &q, &v);
        let w = Vector3::new(v[1], v[2], v[3]);
        let expect = quat_to_matrix(&quaternion_at(&q, 1)) * rodrigues(&w);
        assert!((quat_to_matrix(&quaternion_at(&q1, 1)) - expect).amax() < 1e-14);
        assert!((q1[0] - q[0] - v[0]).abs() < 1e-15 && (q1[5] - q[5] - v[4]).abs() < 1e-15);
        assert!((quaternion_at(&q1, 1).norm() - 1.0).abs() < 1e-15);
        if w.norm() < 3.0 {
            assert!((difference_with(&layout, &q, &q1) - v).amax() < 1e-13);
        }
        let mut bad = q1;
        bad[2] *= 3.0;
        assert!(matches!(
            check_configuration_with(&layout, &bad),
            Err(DynamicsError::NotUnitQuaternion { .. })
        ));
        let fixed = normalize_with(&layout, &bad).expect("finite");
        assert!(check_configuration_with(&layout, &fixed).is_ok());
        let qf: SVector<f64, 9> = random_q(&mut rng);
        let vf = SVector::<f64, 8>::from_fn(|_, _| rng.next());
        assert_eq!(
            integrate_with(FREE_FLYER_LAYOUT, &qf, &vf),
            integrate(&qf, &vf)
        );
        let qf1 = integrate(&qf, &vf);
        assert_eq!(
            difference_with::<f64, 9, 8>(FREE_FLYER_LAYOUT, &qf, &qf1),
            difference::<f64, 9, 8>(&qf, &qf1)
        );
    }
    assert_eq!(
        neutral_with::<f64, 6>(&layout).as_slice(),
        [0.0, 0.0, 0.0, 0.0, 1.0, 0.0]
    );
}
