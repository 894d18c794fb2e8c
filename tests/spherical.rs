//! Spherical joints (Pinocchio's `JointModelSpherical`) in a tree, with a fixed base and on a
//! floating base, against Pinocchio 4.1 models built joint by joint by
//! `scripts/pinocchio_floating_fixtures.py` (`SPHERICAL_MODELS`; the DSL below is the one the
//! script prints): `τ` (rnea), `H` (crba), `B` (nonLinearEffects), gravity, forward dynamics
//! (aba), energies, centre of mass and its Jacobian, centroidal momentum and its matrix, named
//! frames (placement, world-aligned and local Jacobians, `J̇v`), `integrate` / `difference`,
//! the tangent-space derivatives and the regressor, entry by entry at 1e-9 relative, at 8
//! random states with random unit quaternions. Then physics identities: a passive swing through
//! `floating::rk4` keeps its energy and its quaternions unit, a driven one obeys `dE/dt = τ·v`,
//! `H` is symmetric positive definite, `difference(q, integrate(q, v)) = v`; and the checked
//! entry points reject a spherical joint's non-unit quaternion.

use cogdyn::nalgebra::{SMatrix, SVector};
use cogdyn::{DynamicsError, FloatingMechanism, cog_mechanism, floating};
use spatial_common::{Rng, assert_close};

mod spatial_common;

cog_mechanism! {
    /// A fixed-base chain: revolute `j1` (z), spherical `j2`, revolute `j3` (y).
    pub struct SphericalChain;
    spatial;
    gravity: [0.0, 0.0, -9.81];
    link l1 { mass: 1.2, cog: [0.02, -0.01, 0.15], inertia: [0.011, 0.0012, -0.0008, 0.013, 0.0005, 0.009] }
    link l2 { mass: 0.8, cog: [0.1, 0.02, -0.03], inertia: [0.004, -0.0003, 0.0002, 0.006, 0.0004, 0.005] }
    link l3 { mass: 0.5, cog: [0.0, 0.03, -0.12], inertia: [0.003, 0.0001, -0.0002, 0.0025, 0.0003, 0.002] }
    joint j1: revolute { parent: ground, child: l1, xyz: [0.0, 0.0, 0.1], rpy: [0.0, 0.0, 0.0], axis: [0.0, 0.0, 1.0] }
    joint j2: spherical { parent: l1, child: l2, xyz: [0.05, 0.02, 0.3], rpy: [0.2, -0.1, 0.3] }
    joint j3: revolute { parent: l2, child: l3, xyz: [0.25, 0.0, -0.05], rpy: [0.0, 0.3, 0.0], axis: [0.0, 1.0, 0.0] }
    frame tip { link: l3, xyz: [0.0, 0.05, -0.2], rpy: [0.1, 0.2, -0.3] }
}

cog_mechanism! {
    /// A free-flyer `base` with two branches: spherical `shoulder` – revolute `elbow` (x) and
    /// spherical `hip` – revolute `knee` (y).
    pub struct SphericalFloating;
    spatial;
    gravity: [0.0, 0.0, -9.81];
    link base { mass: 3.0, cog: [0.01, 0.0, 0.02], inertia: [0.05, 0.001, 0.0, 0.06, -0.002, 0.04] }
    link upper { mass: 1.0, cog: [0.0, 0.0, -0.15], inertia: [0.01, 0.0, 0.0005, 0.012, 0.0, 0.003] }
    link lower { mass: 0.6, cog: [0.0, 0.01, -0.12], inertia: [0.005, 0.0002, 0.0, 0.005, 0.0001, 0.001] }
    link leg { mass: 0.9, cog: [0.0, 0.0, -0.1], inertia: [0.008, 0.0, 0.0, 0.008, 0.0, 0.002] }
    link shin { mass: 0.4, cog: [0.0, 0.0, -0.1], inertia: [0.003, 0.0, 0.0, 0.003, 0.0, 0.0005] }
    joint root: free { child: base }
    joint shoulder: spherical { parent: base, child: upper, xyz: [0.1, 0.15, 0.05], rpy: [0.3, 0.0, -0.2] }
    joint elbow: revolute { parent: upper, child: lower, xyz: [0.0, 0.0, -0.3], rpy: [0.0, 0.0, 0.0], axis: [1.0, 0.0, 0.0] }
    joint hip: spherical { parent: base, child: leg, xyz: [0.0, -0.1, -0.1], rpy: [0.0, 0.0, 0.5] }
    joint knee: revolute { parent: leg, child: shin, xyz: [0.0, 0.0, -0.25], rpy: [0.0, 0.0, 0.0], axis: [0.0, 1.0, 0.0] }
    frame hand { link: lower, xyz: [0.0, 0.0, -0.25], rpy: [0.0, 0.0, 0.0] }
    frame foot { link: shin, xyz: [0.02, 0.0, -0.22], rpy: [0.0, 0.1, 0.0] }
}

/// One fixture file: metadata rows (state −1) and per-state quantities.
struct Fixture {
    meta: Vec<(String, Vec<String>)>,
    states: Vec<Vec<(String, Vec<f64>)>>,
}

impl Fixture {
    fn parse(text: &str) -> Fixture {
        let mut fx = Fixture {
            meta: Vec::new(),
            states: Vec::new(),
        };
        for line in text.lines().skip(2) {
            let mut cells = line.split(',');
            let state: i64 = cells.next().unwrap().parse().unwrap();
            let key = cells.next().unwrap().to_string();
            let rest: Vec<&str> = cells.collect();
            if state < 0 {
                fx.meta
                    .push((key, rest.iter().map(|s| s.to_string()).collect()));
                continue;
            }
            let s = state as usize;
            if fx.states.len() <= s {
                fx.states.resize_with(s + 1, Vec::new);
            }
            fx.states[s].push((key, rest.iter().map(|v| v.parse().unwrap()).collect()));
        }
        fx
    }

    fn meta(&self, key: &str) -> &[String] {
        &self.meta.iter().find(|(k, _)| k == key).unwrap().1
    }
}

fn get<'a>(state: &'a [(String, Vec<f64>)], key: &str) -> &'a [f64] {
    state
        .iter()
        .find(|(k, _)| k == key)
        .map(|(_, v)| v.as_slice())
        .unwrap_or_else(|| panic!("no row {key}"))
}

/// `‖a − b‖∞ / max(‖b‖∞, 1e-3)`, asserted `≤ 1e-9`; returned for the summary.
fn check(a: &[f64], b: &[f64], what: &str) -> f64 {
    assert_eq!(a.len(), b.len(), "{what}: length");
    let scale = b.iter().fold(1e-3f64, |m, x| m.max(x.abs()));
    let err = a
        .iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    assert!(
        err <= 1e-9 * scale,
        "{what}: error {err:e} relative {:e}\n ours {a:?}\n pin  {b:?}",
        err / scale
    );
    err / scale
}

fn row_major<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> Vec<f64> {
    (0..R)
        .flat_map(|r| (0..C).map(move |c| m[(r, c)]))
        .collect()
}

/// Every quantity of the fixture against the generated kernels; prints the largest relative
/// error per quantity.
macro_rules! compare {
    ($ty:ty, $nq:literal, $nv:literal, $file:literal, [$(($f:literal, $pos:ident, $rot:ident, $jac:ident, $jl:ident, $acc:ident)),*]) => {{
        let fx = Fixture::parse(include_str!($file));
        assert_eq!(fx.meta("nq"), [stringify!($nq)]);
        assert_eq!(fx.meta("nv"), [stringify!($nv)]);
        assert_eq!((<$ty>::NQ, <$ty>::NV), ($nq, $nv));
        assert!(fx.states.len() >= 8);
        let m = <$ty>::new();
        let mut worst: Vec<(&str, f64)> = Vec::new();
        let mut note = |what: &'static str, e: f64| match worst.iter_mut().find(|(w, _)| *w == what) {
            Some((_, x)) => *x = x.max(e),
            None => worst.push((what, e)),
        };
        let params: Vec<f64> = fx.meta("params").iter().map(|x| x.parse().unwrap()).collect();
        note("inertial parameters", check(m.inertial_parameters().as_slice(), &params, "inertial parameters"));
        for (s, st) in fx.states.iter().enumerate() {
            let q = SVector::<f64, $nq>::from_column_slice(get(st, "q"));
            let v = SVector::<f64, $nv>::from_column_slice(get(st, "v"));
            let a = SVector::<f64, $nv>::from_column_slice(get(st, "a"));
            let tau_in = SVector::<f64, $nv>::from_column_slice(get(st, "tau_in"));
            let w = |k: &str| format!("{} state {s}: {k}", stringify!($ty));
            note("tau (rnea)", check(m.inverse_dynamics(&q, &v, &a).as_slice(), get(st, "tau"), &w("tau")));
            note("M (crba)", check(&row_major(&m.mass_matrix(&q)), get(st, "M"), &w("M")));
            note("nle", check(m.bias(&q, &v).as_slice(), get(st, "nle"), &w("nle")));
            note("g", check(m.gravity_torques(&q).as_slice(), get(st, "g"), &w("g")));
            let (h, b) = m.mass_matrix_and_bias(&q, &v);
            note("M, nle (one pass)", check(&row_major(&h), get(st, "M"), &w("one-pass M")).max(
                check(b.as_slice(), get(st, "nle"), &w("one-pass nle"))));
            let qdd = m.forward_dynamics(&q, &v, &tau_in).expect("H is positive definite");
            note("qdd (aba)", check(qdd.as_slice(), get(st, "qdd"), &w("aba")));
            let qdd = FloatingMechanism::forward_dynamics_checked(&m, &q, &v, &tau_in).expect("valid");
            note("qdd (aba)", check(qdd.as_slice(), get(st, "qdd"), &w("checked aba")));
            note("kinetic", check(&[m.kinetic_energy(&q, &v)], get(st, "kinetic"), &w("kinetic")));
            note("potential", check(&[m.potential_energy(&q)], get(st, "potential"), &w("potential")));
            note("com", check(m.center_of_mass(&q).as_slice(), get(st, "com"), &w("com")));
            note("Jcom", check(&row_major(&m.center_of_mass_jacobian(&q)), get(st, "Jcom"), &w("Jcom")));
            note("Ag (ccrba)", check(&row_major(&m.centroidal_momentum_matrix(&q)), get(st, "Ag"), &w("Ag")));
            note("hg", check(m.centroidal_momentum(&q, &v).as_slice(), get(st, "hg"), &w("hg")));
            let (dq, dv) = m.inverse_dynamics_derivatives(&q, &v, &a);
            note("dtau_dq", check(&row_major(&dq), get(st, "dtau_dq"), &w("dtau_dq")));
            note("dtau_dv", check(&row_major(&dv), get(st, "dtau_dv"), &w("dtau_dv")));
            let (fq, fv, minv) = m.forward_dynamics_derivatives(&q, &v, &tau_in).expect("regular");
            note("ddq_dq", check(&row_major(&fq), get(st, "ddq_dq"), &w("ddq_dq")));
            note("ddq_dv", check(&row_major(&fv), get(st, "ddq_dv"), &w("ddq_dv")));
            note("Minv", check(&row_major(&minv), get(st, "Minv"), &w("Minv")));
            note("C", check(&row_major(&m.coriolis_matrix(&q, &v)), get(st, "C"), &w("C")));
            let y = m.regressor(&q, &v, &a);
            note("Y pi vs tau", check((y * m.inertial_parameters()).as_slice(), get(st, "tau"), &w("Y π")));
            let dq = v * 0.1;
            note("integrate", check(m.integrate(&q, &dq).as_slice(), get(st, "integ"), &w("integrate")));
            let q1 = SVector::<f64, $nq>::from_column_slice(get(st, "integ"));
            note("difference", check(m.difference(&q, &q1).as_slice(), get(st, "diff"), &w("difference")));
            $(
                note("frame position", check(m.$pos(&q).as_slice(), get(st, concat!("pos_", $f)), &w("frame position")));
                note("frame rotation", check(&row_major(&m.$rot(&q)), get(st, concat!("rot_", $f)), &w("frame rotation")));
                note("frame Jacobian (world-aligned)", check(&row_major(&m.$jac(&q)), get(st, concat!("Jwa_", $f)), &w("frame Jacobian")));
                note("frame Jacobian (local)", check(&row_major(&m.$jl(&q)), get(st, concat!("Jl_", $f)), &w("local frame Jacobian")));
                note("frame Jdot v", check(m.$acc(&q, &v).as_slice(), get(st, concat!("acc_", $f)), &w("frame J̇v")));
            )*
        }
        for (what, e) in &worst {
            eprintln!("{}: {what}: max relative error {e:.1e}", stringify!($ty));
        }
    }};
}

#[test]
fn spherical_chain_matches_pinocchio() {
    let fx = Fixture::parse(include_str!("fixtures/pinocchio/spherical_chain.csv"));
    assert_eq!(fx.meta("joints"), ["j1", "j2", "j3"]);
    assert_eq!(fx.meta("joint_nq"), ["1", "4", "1"]);
    compare!(
        SphericalChain,
        6,
        5,
        "fixtures/pinocchio/spherical_chain.csv",
        [(
            "tip",
            frame_position_tip,
            frame_rotation_tip,
            frame_jacobian_tip,
            frame_jacobian_local_tip,
            frame_acceleration_bias_tip
        )]
    );
}

#[test]
fn spherical_floating_matches_pinocchio() {
    let fx = Fixture::parse(include_str!("fixtures/pinocchio/spherical_floating.csv"));
    assert_eq!(
        fx.meta("joints"),
        ["root", "shoulder", "elbow", "hip", "knee"]
    );
    assert_eq!(fx.meta("joint_nv"), ["6", "3", "1", "3", "1"]);
    compare!(
        SphericalFloating,
        17,
        14,
        "fixtures/pinocchio/spherical_floating.csv",
        [
            (
                "hand",
                frame_position_hand,
                frame_rotation_hand,
                frame_jacobian_hand,
                frame_jacobian_local_hand,
                frame_acceleration_bias_hand
            ),
            (
                "foot",
                frame_position_foot,
                frame_rotation_foot,
                frame_jacobian_foot,
                frame_jacobian_local_foot,
                frame_acceleration_bias_foot
            )
        ]
    );
}

/// A random unit quaternion in every quaternion slot of `q` (the others uniform in ±1.5).
fn random_q<M: FloatingMechanism<f64, NQ, NV>, const NQ: usize, const NV: usize>(
    rng: &mut Rng,
) -> SVector<f64, NQ> {
    let mut q: SVector<f64, NQ> = rng.vector(1.5);
    for j in M::CONFIGURATION {
        let quat: SVector<f64, 4> = rng.vector(1.0);
        q.fixed_rows_mut::<4>(j.quaternion())
            .copy_from(&quat.normalize());
    }
    q
}

/// The largest deviation from unit norm of the quaternions of `q`.
fn quaternion_defect<M: FloatingMechanism<f64, NQ, NV>, const NQ: usize, const NV: usize>(
    q: &SVector<f64, NQ>,
) -> f64 {
    M::CONFIGURATION
        .iter()
        .map(|j| (q.fixed_rows::<4>(j.quaternion()).norm() - 1.0).abs())
        .fold(0.0, f64::max)
}

/// `dE/dt = τ · v` along `q(t) = q ⊕ (t v + t²/2 v̇)`, `v(t) = v + t v̇` by central differences;
/// `H` symmetric positive definite, `H v̇ + B = τ`, forward(inverse) and
/// `difference(q, integrate(q, v)) = v` with unit quaternions after `integrate`.
fn identities<M: FloatingMechanism<f64, NQ, NV>, const NQ: usize, const NV: usize>(
    m: &M,
    seed: u64,
) -> (f64, f64) {
    let mut rng = Rng(seed);
    let (mut power_err, mut round_trip) = (0.0f64, 0.0f64);
    for _ in 0..8 {
        let q = random_q::<M, NQ, NV>(&mut rng);
        let v: SVector<f64, NV> = rng.vector(1.0);
        let a: SVector<f64, NV> = rng.vector(1.0);
        let tau = m.inverse_dynamics(&q, &v, &a);
        let h = 1e-5;
        let e = |t: f64| {
            let qt = m.integrate(&q, &(v * t + a * (0.5 * t * t)));
            m.energy(&qt, &(v + a * t))
        };
        let de = (e(h) - e(-h)) / (2.0 * h);
        let power = tau.dot(&v);
        let rel = (de - power).abs() / power.abs().max(1.0);
        assert!(rel < 1e-7, "dE/dt {de} vs τ·v {power}");
        power_err = power_err.max(rel);
        let qdd = m.forward_dynamics(&q, &v, &tau).expect("regular");
        assert_close(&qdd, &a, 1e-9, "forward(inverse(a))");
        let hm = m.mass_matrix(&q);
        assert_close(&hm, &hm.transpose(), 0.0, "H symmetric");
        assert!(hm.cholesky().is_some(), "H positive definite");
        assert_close(&(hm * a + m.bias(&q, &v)), &tau, 1e-12, "τ = H v̇ + B");
        let ke = 0.5 * (hm * v).dot(&v);
        assert!(
            (m.kinetic_energy(&q, &v) - ke).abs() <= 1e-12 * ke.max(1.0),
            "T = ½ vᵀ H v"
        );
        let q1 = m.integrate(&q, &v);
        assert!(quaternion_defect::<M, NQ, NV>(&q1) < 1e-15, "unit after ⊕");
        let back = m.difference(&q, &q1);
        round_trip = round_trip.max((back - v).amax());
        assert_close(&back, &v, 1e-13, "difference(q, integrate(q, v))");
    }
    (power_err, round_trip)
}

#[test]
fn spherical_identities() {
    let (p1, r1) = identities(&SphericalChain::new(), 11);
    let (p2, r2) = identities(&SphericalFloating::new(), 12);
    eprintln!("chain: dE/dt vs τ·v {p1:.1e}, round trip {r1:.1e}; floating: {p2:.1e}, {r2:.1e}");
}

/// A passive swing under gravity (τ = 0) through `floating::rk4` on the manifold keeps its
/// energy and its quaternions unit; the final configuration converges at fourth order (the
/// `so(3)` `dexp⁻¹` correction of the spherical joint's stage tangents: without it a tumbling
/// ball joint is only second-order accurate).
#[test]
fn passive_swing_conserves_energy() {
    fn run<M: FloatingMechanism<f64, NQ, NV>, const NQ: usize, const NV: usize>(
        m: &M,
        seed: u64,
        what: &str,
    ) {
        let mut rng = Rng(seed);
        let q0 = random_q::<M, NQ, NV>(&mut rng);
        let v0: SVector<f64, NV> = rng.vector(2.0);
        let s0 = floating::FloatingState::new(0.0, q0, v0);
        let free = |_t: f64, _q: &SVector<f64, NQ>, _v: &SVector<f64, NV>| SVector::zeros();
        let e0 = m.energy(&q0, &v0);
        // Energy along 1 s, sampled every 10 ms; relative to the largest kinetic energy.
        let drift = |dt: f64| {
            let mut s = s0;
            let (mut drift, mut t_max) = (0.0f64, 0.0f64);
            let per_sample = (0.01 / dt).round() as usize;
            for _ in 0..100 {
                s = floating::rk4(m, free, s, dt, per_sample).expect("a regular motion");
                drift = drift.max((m.energy(&s.q, &s.v) - e0).abs());
                t_max = t_max.max(m.kinetic_energy(&s.q, &s.v));
                assert!(
                    quaternion_defect::<M, NQ, NV>(&s.q) < 1e-15,
                    "unit quaternions"
                );
            }
            assert!((s.t - 1.0).abs() < 1e-12);
            assert!(m.difference(&q0, &s.q).amax() > 0.3, "{what}: it did move");
            drift / t_max
        };
        let (d1, d2) = (drift(1e-3), drift(5e-4));
        assert!(d2 <= 1e-8, "{what}: energy drift {d2:e} of max T");
        assert!(
            d1 / d2 > 12.0,
            "{what}: the drift is RK4's: {d1:e} → {d2:e}"
        );
        // Fourth order: the end configuration at 0.5 s against a fine reference.
        let end = |dt: f64, steps: usize| floating::rk4(m, free, s0, dt, steps).expect("regular");
        let reference = end(2.5e-4, 2000);
        let err = |s: floating::FloatingState<f64, NQ, NV>| m.difference(&reference.q, &s.q).amax();
        let (coarse, fine) = (err(end(1e-2, 50)), err(end(5e-3, 100)));
        eprintln!(
            "{what}: energy drift over 1 s (RK4) {d1:.1e} of max T at 1 ms, {d2:.1e} at 0.5 ms; q error at 0.5 s {coarse:.1e} at 10 ms, {fine:.1e} at 5 ms (ratio {:.1})",
            coarse / fine
        );
        assert!(
            coarse / fine > 12.0,
            "{what}: fourth order: {coarse:e} → {fine:e}"
        );
        // Semi-implicit Euler stays on the manifold too.
        let se = floating::semi_implicit_euler(m, free, s0, 1e-3, 200).expect("regular");
        assert!(quaternion_defect::<M, NQ, NV>(&se.q) < 1e-15);
    }
    run(&SphericalChain::new(), 21, "chain");
    run(&SphericalFloating::new(), 22, "floating");
}

/// The spherical joint's quaternion is checked like the base's: a non-unit one is
/// `NotUnitQuaternion`, a NaN `NonFinite`; `normalize` repairs the first.
#[test]
fn a_bad_spherical_quaternion_is_a_typed_error() {
    let m = SphericalChain::new();
    let mut q = m.neutral();
    assert_eq!(q.as_slice(), [0.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
    let v = SVector::<f64, 5>::zeros();
    assert!(m.forward_dynamics_checked(&q, &v, &v).is_ok());
    q[4] = 2.0;
    assert!(matches!(
        m.forward_dynamics_checked(&q, &v, &v),
        Err(DynamicsError::NotUnitQuaternion { norm }) if norm == 2.0
    ));
    assert!(matches!(
        m.inverse_dynamics_checked(&q, &v, &v),
        Err(DynamicsError::NotUnitQuaternion { .. })
    ));
    let fixed = m.normalize(&q).expect("finite");
    assert!(m.check_configuration(&fixed).is_ok());
    q[2] = f64::NAN;
    assert!(matches!(
        m.forward_dynamics_checked(&q, &v, &v),
        Err(DynamicsError::NonFinite {
            argument: "q",
            index: 2
        })
    ));
    // The floating model's second ball joint (`hip`, q[12..16]).
    let f = SphericalFloating::new();
    let mut q = f.neutral();
    let v = SVector::<f64, 14>::zeros();
    assert!(f.forward_dynamics_checked(&q, &v, &v).is_ok());
    q[15] = 0.5;
    assert!(matches!(
        f.forward_dynamics_checked(&q, &v, &v),
        Err(DynamicsError::NotUnitQuaternion { norm }) if norm == 0.5
    ));
}

#[test]
fn spherical_in_f32() {
    let (m64, m32) = (
        SphericalFloating::<f64>::new(),
        SphericalFloating::<f32>::default(),
    );
    let mut rng = Rng(3);
    let q = random_q::<SphericalFloating<f64>, 17, 14>(&mut rng);
    let v: SVector<f64, 14> = rng.vector(1.0);
    let a: SVector<f64, 14> = rng.vector(1.0);
    let t64 = m64.inverse_dynamics(&q, &v, &a);
    let t32 = m32.inverse_dynamics(&q.cast(), &v.cast(), &a.cast());
    assert!((t32.cast::<f64>() - t64).amax() < 1e-4 * t64.amax());
    let f32_fd = m32
        .forward_dynamics_checked(&q.cast(), &v.cast(), &t32)
        .expect("unit in f32");
    assert!((f32_fd.cast::<f64>() - a).amax() < 1e-2);
    let c = SphericalChain::<f32>::default();
    let q1 = c.integrate(&c.neutral(), &SVector::<f32, 5>::repeat(0.1));
    assert!((q1.fixed_rows::<4>(1).norm() - 1.0).abs() < 1e-6);
}

cog_mechanism! {
    /// A rod on a ball joint: nothing but a quaternion in `q`.
    pub struct BallPendulum;
    spatial;
    gravity: [0.0, 0.0, -9.81];
    link rod { mass: 1.0, inertia: [0.01, 0.01, 0.001], cog: [0.0, 0.0, -0.5] }
    joint ball: spherical { parent: ground, child: rod, xyz: [0.0, 0.0, 1.0] }
    frame tip { link: rod, xyz: [0.0, 0.0, -1.0] }
}

/// The ball joint's rotation comes from its quaternion: no kernel calls a trigonometric
/// function or a square root (nor normalises it).
#[test]
fn no_trigonometry_for_a_ball_joint() {
    for op in BallPendulum::<f64>::OPERATION_COUNTS {
        assert_eq!((op.trig, op.sqrt), (0, 0), "{}", op.function);
    }
    let m = BallPendulum::new();
    let q = m.integrate(&m.neutral(), &SVector::<f64, 3>::new(0.3, 0.0, 0.0));
    // Tilted by 0.3 rad about x: holding it takes m g l sin 0.3 about x.
    let tau = m.gravity_torques(&q);
    assert!((tau[0] - 9.81 * 0.5 * 0.3f64.sin()).abs() < 1e-12 && tau[1].abs() < 1e-15);
    for op in SphericalChain::<f64>::OPERATION_COUNTS
        .iter()
        .chain(&SphericalFloating::<f64>::OPERATION_COUNTS)
    {
        if [
            "inverse_dynamics",
            "mass_matrix",
            "forward_dynamics",
            "solve_mass_matrix",
        ]
        .contains(&op.function)
        {
            eprintln!(
                "{}: {} add, {} mul, {} div, {} trig",
                op.function, op.add, op.mul, op.div, op.trig
            );
        }
    }
}

#[test]
fn layout() {
    assert_eq!(
        (SphericalChain::<f64>::NQ, SphericalChain::<f64>::NV),
        (6, 5)
    );
    assert_eq!(
        SphericalChain::<f64>::VELOCITY_NAMES,
        ["j1", "j2_wx", "j2_wy", "j2_wz", "j3"]
    );
    use floating::{QuaternionJoint, QuaternionKind::*};
    let j = |kind, q, v| QuaternionJoint { kind, q, v };
    assert_eq!(SphericalChain::<f64>::CONFIGURATION, [j(Spherical, 1, 1)]);
    assert_eq!(
        SphericalFloating::<f64>::CONFIGURATION,
        [j(FreeFlyer, 0, 0), j(Spherical, 7, 6), j(Spherical, 12, 10)]
    );
    assert_eq!(SphericalFloating::<f64>::JOINT_NAMES, ["elbow", "knee"]);
    assert_eq!(
        SphericalFloating::<f64>::VELOCITY_NAMES[6..],
        [
            "shoulder_wx",
            "shoulder_wy",
            "shoulder_wz",
            "elbow",
            "hip_wx",
            "hip_wy",
            "hip_wz",
            "knee"
        ]
    );
}

/// The system allocator, counting this thread's allocations while `COUNTING` is set.
struct Counting;

thread_local! {
    static COUNTING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
    static COUNT: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

fn note_allocation() {
    if COUNTING.try_with(std::cell::Cell::get).unwrap_or(false) {
        let _ = COUNT.try_with(|c| c.set(c.get() + 1));
    }
}

// SAFETY: every call is forwarded unchanged to `System`; the bookkeeping does not allocate.
unsafe impl std::alloc::GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: std::alloc::Layout) -> *mut u8 {
        note_allocation();
        unsafe { std::alloc::System.alloc(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: std::alloc::Layout, size: usize) -> *mut u8 {
        note_allocation();
        unsafe { std::alloc::System.realloc(ptr, layout, size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: std::alloc::Layout) {
        unsafe { std::alloc::System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// The kernels and the manifold integrators of a tree with spherical joints do not allocate.
#[test]
fn spherical_kernels_do_not_allocate() {
    let m = SphericalFloating::new();
    let mut rng = Rng(41);
    let q = random_q::<SphericalFloating<f64>, 17, 14>(&mut rng);
    let v: SVector<f64, 14> = rng.vector(1.0);
    let a: SVector<f64, 14> = rng.vector(1.0);
    let s0 = floating::FloatingState::new(0.0, q, v);
    COUNT.with(|c| c.set(0));
    COUNTING.with(|c| c.set(true));
    let tau = std::hint::black_box(m.inverse_dynamics(&q, &v, &a));
    let qdd = m.forward_dynamics_checked(&q, &v, &tau);
    let s1 = floating::rk4_step(&m, |_, _, _| SVector::zeros(), &s0, 1e-3);
    let s2 = floating::semi_implicit_euler_step(&m, |_, _, _| SVector::zeros(), &s0, 1e-3);
    let back = m.difference(&q, &m.integrate(&q, &v));
    let frame = m.frame_jacobian_local_foot(&q);
    COUNTING.with(|c| c.set(false));
    assert_eq!(COUNT.with(std::cell::Cell::get), 0, "allocations");
    assert!(qdd.is_ok() && s1.is_ok() && s2.is_ok());
    std::hint::black_box((back, frame));
}
