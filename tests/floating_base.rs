//! Independent checks of floating-base mechanisms: a free rigid body against its hand-derived
//! spatial inertia and gravity wrench, power balance `dE/dt = τ·v` by central differences along
//! a path on the manifold, conservation of the centroidal momentum and of the energy of a
//! free-floating Solo-12 without gravity (RK4 on the manifold, 1 s), typed errors for a bad
//! quaternion, and an `f32` build.

mod spatial_common;

use cogdyn::floating::{self, FloatingState};
use cogdyn::nalgebra::{Matrix3, SMatrix, SVector, UnitQuaternion, Vector3};
use cogdyn::{DynamicsError, FloatingMechanism, cog_mechanism};
use spatial_common::{Rng, assert_close};

cog_mechanism! {
    /// One rigid body on a free-flyer, COG off its origin, a full inertia tensor.
    pub struct Brick;
    spatial;
    gravity: [0.0, 0.0, -9.81];
    link body { mass: 2.0, inertia: [0.05, 0.002, -0.003, 0.06, 0.001, 0.04], cog: [0.1, -0.05, 0.2] }
    joint root: free { child: body }
}

cog_mechanism! {
    /// Solo-12; `g = 0` puts it in space, where nothing outside acts on it.
    pub struct Solo12;
    urdf: "models/solo12.urdf";
    base: floating;
    frames: [FL_FOOT];
    param g = 9.81;
    gravity: [0.0, 0.0, -g];
}

fn cross(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v[2], v[1], v[2], 0.0, -v[0], -v[1], v[0], 0.0)
}

/// A random configuration: position in [−1, 1]³, a random unit quaternion, joints in ±1.5.
fn random_q<const NQ: usize>(rng: &mut Rng) -> SVector<f64, NQ> {
    let mut q: SVector<f64, NQ> = rng.vector(1.5);
    let quat: SVector<f64, 4> = rng.vector(1.0);
    let quat = quat.normalize();
    q.fixed_rows_mut::<4>(3).copy_from(&quat);
    q
}

#[test]
fn free_body_matches_its_spatial_inertia() {
    let m = Brick::new();
    let (mass, c) = (2.0, Vector3::new(0.1, -0.05, 0.2));
    let ic = Matrix3::new(0.05, 0.002, -0.003, 0.002, 0.06, 0.001, -0.003, 0.001, 0.04);
    // About the body origin, body frame: [[m 1, −m[c]×], [m[c]×, I_c + m [c]×ᵀ[c]×]].
    let mut h = SMatrix::<f64, 6, 6>::zeros();
    h.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(Matrix3::identity() * mass));
    h.fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&(-cross(&c) * mass));
    h.fixed_view_mut::<3, 3>(3, 0)
        .copy_from(&(cross(&c) * mass));
    h.fixed_view_mut::<3, 3>(3, 3)
        .copy_from(&(ic + cross(&c).transpose() * cross(&c) * mass));
    let mut rng = Rng(71);
    for _ in 0..8 {
        let q: SVector<f64, 7> = random_q(&mut rng);
        assert_close(&m.mass_matrix(&q), &h, 1e-14, "H of a free body");
        // Holding it still takes f = −m Rᵀ g, n = c × f (base frame).
        let rot = UnitQuaternion::from_quaternion(cogdyn::nalgebra::Quaternion::new(
            q[6], q[3], q[4], q[5],
        ));
        let g_body = rot.inverse() * Vector3::new(0.0, 0.0, -9.81);
        let f = -g_body * mass;
        let n = c.cross(&f);
        let expect = SVector::<f64, 6>::from_column_slice(&[f[0], f[1], f[2], n[0], n[1], n[2]]);
        assert_close(&m.gravity_torques(&q), &expect, 1e-13, "gravity wrench");
        // Newton–Euler in the body frame: f = m (v̇ + ω × v + ω̇ × c + ω × (ω × c) − Rᵀ g),
        // n = I_o ω̇ + ω × I_o ω + m c × (v̇ + ω × v − Rᵀ g).
        let v: SVector<f64, 6> = rng.vector(2.0);
        let a: SVector<f64, 6> = rng.vector(2.0);
        let (lin, w) = (
            Vector3::new(v[0], v[1], v[2]),
            Vector3::new(v[3], v[4], v[5]),
        );
        let (dl, dw) = (
            Vector3::new(a[0], a[1], a[2]),
            Vector3::new(a[3], a[4], a[5]),
        );
        let io = ic + cross(&c).transpose() * cross(&c) * mass;
        let acc = dl + w.cross(&lin) - g_body;
        let f = (acc + dw.cross(&c) + w.cross(&w.cross(&c))) * mass;
        let n = io * dw + w.cross(&(io * w)) + c.cross(&acc) * mass;
        let expect = SVector::<f64, 6>::from_column_slice(&[f[0], f[1], f[2], n[0], n[1], n[2]]);
        assert_close(
            &m.inverse_dynamics(&q, &v, &a),
            &expect,
            1e-13,
            "Newton–Euler",
        );
    }
}

/// `dE/dt = τ · v` along `q(t) = q ⊕ (t v + t²/2 v̇)`, `v(t) = v + t v̇` (whose base-frame twist
/// is `v + t v̇ + O(t²)`), by central differences.
#[test]
fn power_balance_on_the_manifold() {
    let m = Solo12::new();
    let mut rng = Rng(5);
    for _ in 0..8 {
        let q: SVector<f64, 19> = random_q(&mut rng);
        let v: SVector<f64, 18> = rng.vector(1.0);
        let a: SVector<f64, 18> = rng.vector(1.0);
        let tau = m.inverse_dynamics(&q, &v, &a);
        let h = 1e-5;
        let e = |t: f64| {
            let qt = floating::integrate(&q, &(v * t + a * (0.5 * t * t)));
            m.energy(&qt, &(v + a * t))
        };
        let de = (e(h) - e(-h)) / (2.0 * h);
        let power = tau.dot(&v);
        assert!(
            (de - power).abs() < 1e-6 * power.abs().max(1.0),
            "dE/dt {de} vs τ·v {power}"
        );
        // The round trip and H's symmetry and definiteness.
        let qdd = m.forward_dynamics(&q, &v, &tau).expect("regular");
        assert_close(&qdd, &a, 1e-9, "forward(inverse(a))");
        let hm = m.mass_matrix(&q);
        assert_close(&hm, &hm.transpose(), 0.0, "H symmetric");
        assert!(hm.cholesky().is_some(), "H positive definite");
        assert_close(&(hm * a + m.bias(&q, &v)), &tau, 1e-12, "τ = H v̇ + B");
    }
}

/// Joint torques are internal forces: without gravity the centroidal momentum (world frame) of
/// a floating robot stays constant, and with zero torques so does its energy.
#[test]
fn free_floating_solo_conserves_momentum_and_energy() {
    let mut m = Solo12::new();
    m.g = 0.0;
    let mut rng = Rng(9);
    let q0: SVector<f64, 19> = random_q(&mut rng);
    let v0: SVector<f64, 18> = rng.vector(1.0);
    let target: SVector<f64, 12> = rng.vector(1.0);
    // A PD law on the joints only (rows 0–5 of τ, the base wrench, stay zero).
    let pd = |_t: f64, q: &SVector<f64, 19>, v: &SVector<f64, 18>| {
        let mut tau = SVector::<f64, 18>::zeros();
        for k in 0..12 {
            tau[6 + k] = 0.5 * (target[k] - q[7 + k]) - 0.02 * v[6 + k];
        }
        tau
    };
    let s0 = FloatingState::new(0.0, q0, v0);
    let h0 = m.centroidal_momentum(&q0, &v0);
    let drift = |dt: f64, steps: usize| {
        let s1 = floating::rk4(&m, pd, s0, dt, steps).expect("a regular motion");
        (
            (m.centroidal_momentum(&s1.q, &s1.v) - h0).amax() / h0.amax(),
            s1,
        )
    };
    // Over 1 s the drift is RK4's own: it falls 16-fold when the step halves, and is below
    // 1e-10 (relative) at 0.25 ms.
    let (coarse, _) = drift(5e-4, 2000);
    let (fine, s1) = drift(2.5e-4, 4000);
    assert!(fine <= 1e-10, "momentum drift {fine:e} (relative)");
    assert!(
        (12.0..20.0).contains(&(coarse / fine)),
        "fourth order: {coarse:e} → {fine:e}"
    );
    // The joints did move (the check is not vacuous).
    assert!((s1.q - q0).fixed_rows::<12>(7).amax() > 0.05);
    let free = floating::rk4(&m, |_, _, _| SVector::zeros(), s0, 1e-3, 1000).expect("regular");
    let (e0, e1) = (m.energy(&q0, &v0), m.energy(&free.q, &free.v));
    assert!((e1 - e0).abs() <= 1e-9 * e0.abs(), "energy {e0} → {e1}");
}

#[test]
fn a_bad_quaternion_is_a_typed_error() {
    let m = Solo12::new();
    let mut q = floating::neutral::<f64, 19>();
    let v = SVector::<f64, 18>::zeros();
    assert!(m.forward_dynamics_checked(&q, &v, &v).is_ok());
    q[6] = 2.0;
    assert!(matches!(
        m.forward_dynamics_checked(&q, &v, &v),
        Err(DynamicsError::NotUnitQuaternion { .. })
    ));
    q[6] = f64::NAN;
    assert!(matches!(
        m.forward_dynamics_checked(&q, &v, &v),
        Err(DynamicsError::NonFinite { .. })
    ));
}

#[test]
fn floating_base_in_f32() {
    let (m64, m32) = (Solo12::<f64>::new(), Solo12::<f32>::default());
    let mut rng = Rng(3);
    let q: SVector<f64, 19> = random_q(&mut rng);
    let v: SVector<f64, 18> = rng.vector(1.0);
    let a: SVector<f64, 18> = rng.vector(1.0);
    let t64 = m64.inverse_dynamics(&q, &v, &a);
    let t32 = m32.inverse_dynamics(&q.cast(), &v.cast(), &a.cast());
    assert!((t32.cast::<f64>() - t64).amax() < 1e-4 * t64.amax());
}

/// `∂g/∂q` of a floating base (tangent space, Pinocchio's convention) against central
/// differences of `g(q ⊕ ±δ e_k)`, and `∂τ/∂v` against differences in `v`.
#[test]
fn floating_derivatives_by_differences() {
    let m = Solo12::new();
    let mut rng = Rng(17);
    for _ in 0..4 {
        let q: SVector<f64, 19> = random_q(&mut rng);
        let v: SVector<f64, 18> = rng.vector(1.0);
        let a: SVector<f64, 18> = rng.vector(1.0);
        let h = 1e-6;
        let dg = m.gravity_torques_derivative(&q);
        let (dq, dv) = m.inverse_dynamics_derivatives(&q, &v, &a);
        for k in 0..18 {
            let mut e = SVector::<f64, 18>::zeros();
            e[k] = h;
            let (qp, qm) = (floating::integrate(&q, &e), floating::integrate(&q, &-e));
            let fd = (m.gravity_torques(&qp) - m.gravity_torques(&qm)) / (2.0 * h);
            assert_close(&dg.column(k).into_owned(), &fd, 1e-7, "∂g/∂q column");
            let fd =
                (m.inverse_dynamics(&qp, &v, &a) - m.inverse_dynamics(&qm, &v, &a)) / (2.0 * h);
            assert_close(&dq.column(k).into_owned(), &fd, 1e-7, "∂τ/∂q column");
            let fd = (m.inverse_dynamics(&q, &(v + e), &a) - m.inverse_dynamics(&q, &(v - e), &a))
                / (2.0 * h);
            assert_close(&dv.column(k).into_owned(), &fd, 1e-7, "∂τ/∂v column");
        }
    }
}

/// `inverse_dynamics_with_wrenches` on a floating base: `τ + J_fᵀ w_f` with the frame's
/// world-aligned Jacobian (`w_f`: force and moment about the frame origin, world axes, what the
/// robot exerts on the environment there).
#[test]
fn floating_inverse_dynamics_with_wrenches() {
    let m = Solo12::new();
    let mut rng = Rng(23);
    for _ in 0..4 {
        let q: SVector<f64, 19> = random_q(&mut rng);
        let v: SVector<f64, 18> = rng.vector(1.0);
        let a: SVector<f64, 18> = rng.vector(1.0);
        let w: SVector<f64, 6> = rng.vector(5.0);
        let with = m.inverse_dynamics_with_wrenches(&q, &v, &a, &[w]);
        let expect = m.inverse_dynamics(&q, &v, &a) + m.frame_jacobian_FL_FOOT(&q).transpose() * w;
        assert_close(&with, &expect, 1e-12, "τ + Jᵀ w");
    }
}

cog_mechanism! {
    /// `tips:` keeps the path to `foot_a`; the battery fixed to the floating trunk stays.
    pub struct OneLeg;
    urdf: "tests/fixtures/urdf/floating_tips.urdf";
    base: floating;
    tips: [foot_a];
}

/// With a floating base, `tips:` drops the branches off the paths but not the links fixed to
/// the base: the mass is trunk + battery + leg a + foot a (leg b dropped).
#[test]
fn tips_keep_what_is_fixed_to_a_floating_base() {
    assert_eq!(OneLeg::<f64>::JOINT_NAMES, ["hip_a"]);
    let h = OneLeg::new().mass_matrix(&floating::neutral::<f64, 8>());
    assert!(
        (h[(0, 0)] - (3.0 + 0.7 + 0.4 + 0.1)).abs() < 1e-12,
        "mass {}",
        h[(0, 0)]
    );
}
