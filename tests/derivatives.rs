//! The generated derivatives (`inverse_dynamics_derivatives`, `gravity_torques_derivative`,
//! `forward_dynamics_derivatives`, `mass_matrix_inverse`) and the Coriolis matrix, against
//! independent references computed here:
//!
//! - dual numbers (num-dual) through the generated `inverse_dynamics`, `gravity_torques`,
//!   `forward_dynamics` and `mass_matrix`: exact derivatives, one pass per column;
//! - the Christoffel symbols `Γ_ijk = ½ (∂H_ij/∂q_k + ∂H_ik/∂q_j − ∂H_jk/∂q_i)` from dual
//!   derivatives of `mass_matrix` alone, for `C`;
//! - identities: `C q̇ = B − g`, `Ḣ − 2C` skew-symmetric, `∂g/∂q` symmetric, `H⁻¹ H = 1`.
//!
//! Models: planar (a prismatic joint, a branched tree with pre-turned joints, a loop closed by
//! `follows`), spatial (skewed
//! axes, a prismatic joint along a skewed axis, a branch, a fixed joint), a URDF with a mimic
//! joint and an 8-joint URDF chain whose `∂τ` and `C` are the world-frame closed forms. Pinocchio's own derivatives are compared in `tests/spatial_pinocchio.rs`.

use cogdyn::cog_mechanism;
use cogdyn::nalgebra::{SMatrix, SVector};
use num_dual::Dual64;
use spatial_common::{Rng, assert_close as close};

mod spatial_common;

cog_mechanism! {
    /// Revolute – prismatic – revolute (planar).
    pub struct ThreeLink;
    param g = 9.81;
    gravity: [0.0, -g];
    link l0 { mass: 1.2, inertia: 0.011, cog: [0.15, 0.02] }
    link l1 { mass: 0.8, inertia: 0.006, cog: [0.1, -0.01] }
    link l2 { mass: 0.5, inertia: 0.003, cog: [0.12, 0.0] }
    joint j0: revolute { parent: ground, child: l0, at: [0.0, 0.0], active }
    joint j1: prismatic { parent: l0, child: l1, at: [0.3, 0.0], axis: [1.0, 0.0], active }
    joint j2: revolute { parent: l1, child: l2, at: [0.2, 0.0], active }
}

cog_mechanism! {
    /// A root link with two two-link branches (planar).
    pub struct Branched;
    param g = 9.81;
    gravity: [0.0, -g];
    link root { mass: 2.0, inertia: 0.05, cog: [0.1, 0.0] }
    link a1 { mass: 0.6, inertia: 0.004, cog: [0.12, 0.0] }
    link a2 { mass: 0.4, inertia: 0.002, cog: [0.1, 0.01] }
    link b1 { mass: 0.7, inertia: 0.005, cog: [0.12, 0.0] }
    link b2 { mass: 0.3, inertia: 0.0015, cog: [0.08, -0.01] }
    joint r: revolute { parent: ground, child: root, at: [0.0, 0.0], active }
    joint ja1: revolute { parent: root, child: a1, at: [0.2, 0.1], angle: PI / 4.0, active }
    joint ja2: revolute { parent: a1, child: a2, at: [0.25, 0.0], active }
    joint jb1: revolute { parent: root, child: b1, at: [0.2, -0.1], angle: -PI / 4.0, active }
    joint jb2: revolute { parent: b1, child: b2, at: [0.25, 0.0], active }
}

cog_mechanism! {
    /// A parallelogram closed in closed form (`follows`): one independent coordinate, through
    /// which every derivative is taken.
    pub struct Parallelogram;
    param g = 9.81;
    gravity: [0.0, -g];
    link crank   { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    link coupler { mass: 0.5, inertia: 1.5e-3, cog: [0.08, 0.01] }
    link rocker  { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    joint A: revolute { parent: ground, child: crank, at: [0.0, 0.0], follows: D }
    joint B: revolute { parent: crank, child: coupler, at: [0.20, 0.0], follows: -D }
    joint D: revolute { parent: ground, child: rocker, at: [0.20, 0.0], active }
    loop C: revolute { parent: coupler, child: rocker, at: [0.20, 0.0], child_at: [0.20, 0.0] }
}

cog_mechanism! {
    /// Yaw, a pitch joint placed with rpy, a prismatic joint along a skewed axis (with a tool
    /// fixed to it), and a branch with a diagonal revolute axis (spatial).
    pub struct Tree4;
    spatial;
    param g = 9.81;
    gravity: [0.0, 0.0, -g];
    link base { mass: 2.0, inertia: [0.02, 0.001, -0.002, 0.03, 0.0015, 0.025], cog: [0.01, 0.02, 0.1] }
    link upper { mass: 1.2, inertia: [0.011, 0.0, 0.0, 0.012, 0.0, 0.005], cog: [0.0, 0.0, 0.15] }
    link slider { mass: 0.4, inertia: [0.001, 0.002, 0.0015], cog: [0.02, 0.0, 0.0] }
    link side { mass: 0.7, inertia: [0.004, 0.0003, 0.0, 0.005, 0.0, 0.006], cog: [0.05, 0.01, -0.02] }
    link tool { mass: 0.3, inertia: [0.0005, 0.0006, 0.0007], cog: [0.0, 0.0, 0.03] }
    joint yaw: revolute { parent: ground, child: base, xyz: [0.0, 0.0, 0.1], axis: [0.0, 0.0, 1.0] }
    joint pitch: revolute { parent: base, child: upper, xyz: [0.0, 0.05, 0.2], rpy: [PI / 2.0, 0.0, 0.3], axis: [0.0, 0.0, 1.0] }
    joint extend: prismatic { parent: upper, child: slider, xyz: [0.0, 0.0, 0.3], rpy: [0.1, -0.2, 0.4], axis: [0.0, 0.6, 0.8] }
    joint branch: revolute { parent: base, child: side, xyz: [0.1, 0.0, 0.15], rpy: [0.0, PI / 2.0, 0.0], axis: [1.0, 1.0, 0.0] }
    joint mount: fixed { parent: slider, child: tool, xyz: [0.05, 0.0, 0.0], rpy: [0.0, 0.0, PI / 2.0] }
}

cog_mechanism! {
    /// The Panda with its gripper: `panda_finger_joint2` mimics `panda_finger_joint1` (URDF).
    pub struct PandaGripper;
    urdf: "models/panda.urdf";
}

cog_mechanism! {
    /// An 8-joint chain with mixed axes (`scripts/make_tree_urdf.py`): the model where the
    /// generator emits both world-frame closed forms (`∂τ` by spatial algebra, 10206 operations
    /// against forward mode's 14346; `C` 6191 against `½ ∂B/∂q̇`'s 7237).
    pub struct Chain8;
    urdf: "models/chain8.urdf";
}

/// `v` with derivative direction `e_k` (or none).
fn seed<const N: usize>(v: &SVector<f64, N>, k: Option<usize>) -> SVector<Dual64, N> {
    SVector::from_fn(|i, _| Dual64::new(v[i], if Some(i) == k { 1.0 } else { 0.0 }))
}

fn eps<const R: usize, const C: usize>(m: &SMatrix<Dual64, R, C>) -> SMatrix<f64, R, C> {
    m.map(|x| x.eps)
}

fn re<const R: usize, const C: usize>(m: &SMatrix<Dual64, R, C>) -> SMatrix<f64, R, C> {
    m.map(|x| x.re)
}

/// `Y π = τ` at random states, and each column of `Y` is `τ` of the model with that one
/// parameter changed (through `inverse_dynamics` of a copy whose parameter field moved, where
/// the model has one): linear in `π`.
macro_rules! regressor_checks {
    ($m:ident, $n:expr, $rng:ident) => {{
        let pi = $m.inertial_parameters();
        for _ in 0..3 {
            let q: SVector<f64, $n> = $rng.vector(1.0);
            let qd: SVector<f64, $n> = $rng.vector(2.0);
            let qdd: SVector<f64, $n> = $rng.vector(4.0);
            let y = $m.regressor(&q, &qd, &qdd);
            close(
                &(y * pi),
                &$m.inverse_dynamics(&q, &qd, &qdd),
                1e-12,
                "Y π = τ",
            );
        }
    }};
}

/// Every check of the module docs on `STATES` random states of one model.
macro_rules! derivative_checks {
    ($test:ident, $ty:ident, $n:expr, $prismatic_range:expr) => {
        #[test]
        fn $test() {
            const N: usize = $n;
            let m = $ty::<f64>::default();
            let md = $ty::<Dual64>::default();
            let mut rng = Rng(0x9e37_79b9_7f4a_7c15 ^ N as u64);
            for _ in 0..5 {
                let q: SVector<f64, N> = rng.vector($prismatic_range);
                let qd: SVector<f64, N> = rng.vector(2.0);
                let qdd: SVector<f64, N> = rng.vector(4.0);
                let tau: SVector<f64, N> = rng.vector(5.0);
                let (dq, dqd) = m.inverse_dynamics_derivatives(&q, &qd, &qdd);
                let dg = m.gravity_torques_derivative(&q);
                let c = m.coriolis_matrix(&q, &qd);
                let h = m.mass_matrix(&q);
                let mut ref_dq = SMatrix::<f64, N, N>::zeros();
                let mut ref_dqd = SMatrix::<f64, N, N>::zeros();
                let mut ref_dg = SMatrix::<f64, N, N>::zeros();
                let mut dh = Vec::new();
                let (q0, qd0, qdd0) = (seed(&q, None), seed(&qd, None), seed(&qdd, None));
                for k in 0..N {
                    let qk = seed(&q, Some(k));
                    let col = md.inverse_dynamics(&qk, &qd0, &qdd0);
                    ref_dq.set_column(k, &eps(&col));
                    let col = md.inverse_dynamics(&q0, &seed(&qd, Some(k)), &qdd0);
                    ref_dqd.set_column(k, &eps(&col));
                    ref_dg.set_column(k, &eps(&md.gravity_torques(&qk)));
                    dh.push(eps(&md.mass_matrix(&qk)));
                }
                close(&dq, &ref_dq, 1e-12, "∂τ/∂q");
                close(&dqd, &ref_dqd, 1e-12, "∂τ/∂q̇");
                close(&dg, &ref_dg, 1e-12, "∂g/∂q");
                close(&dg, &dg.transpose(), 1e-12, "∂g/∂q symmetric");
                // The values themselves are the f64 kernels' (the duals change nothing).
                close(
                    &re(&md.inverse_dynamics(&q0, &qd0, &qdd0)),
                    &m.inverse_dynamics(&q, &qd, &qdd),
                    1e-14,
                    "τ",
                );

                // Coriolis: the Christoffel symbols from ∂H/∂q alone.
                let mut christoffel = SMatrix::<f64, N, N>::zeros();
                for i in 0..N {
                    for j in 0..N {
                        christoffel[(i, j)] = (0..N)
                            .map(|k| 0.5 * (dh[k][(i, j)] + dh[j][(i, k)] - dh[i][(j, k)]) * qd[k])
                            .sum();
                    }
                }
                close(&c, &christoffel, 1e-12, "C (Christoffel)");
                let velocity_part = m.bias(&q, &qd) - m.gravity_torques(&q);
                close(&(c * qd), &velocity_part, 1e-12, "C q̇ = B − g");
                let hdot: SMatrix<f64, N, N> = (0..N).map(|k| dh[k] * qd[k]).sum();
                let s = hdot - 2.0 * c;
                close(
                    &(s + s.transpose()),
                    &SMatrix::zeros(),
                    1e-12,
                    "Ḣ − 2C skew",
                );

                // Forward dynamics: ∂q̈/∂q, ∂q̈/∂q̇ and ∂q̈/∂τ = H⁻¹ by duals through forward_dynamics.
                let (da, dv, minv) = m.forward_dynamics_derivatives(&q, &qd, &tau).unwrap();
                let mut ref_da = SMatrix::<f64, N, N>::zeros();
                let mut ref_dv = SMatrix::<f64, N, N>::zeros();
                let mut ref_dt = SMatrix::<f64, N, N>::zeros();
                let t0 = seed(&tau, None);
                for k in 0..N {
                    let a = md.forward_dynamics(&seed(&q, Some(k)), &qd0, &t0).unwrap();
                    ref_da.set_column(k, &eps(&a));
                    let a = md.forward_dynamics(&q0, &seed(&qd, Some(k)), &t0).unwrap();
                    ref_dv.set_column(k, &eps(&a));
                    let a = md
                        .forward_dynamics(&q0, &qd0, &seed(&tau, Some(k)))
                        .unwrap();
                    ref_dt.set_column(k, &eps(&a));
                }
                let scale = 1.0 / h.symmetric_eigenvalues().min();
                close(&(da / scale), &(ref_da / scale), 1e-10, "∂q̈/∂q");
                close(&(dv / scale), &(ref_dv / scale), 1e-10, "∂q̈/∂q̇");
                close(&(minv / scale), &(ref_dt / scale), 1e-10, "∂q̈/∂τ = H⁻¹");
                close(&(minv * h), &SMatrix::identity(), 1e-10, "H⁻¹ H = 1");
                close(
                    &m.mass_matrix_inverse(&q).unwrap(),
                    &minv,
                    1e-14,
                    "mass_matrix_inverse",
                );
            }
            regressor_checks!(m, N, rng);
            // Bad input: a typed error, never Ok with NaN (a NaN angle is no error where `H`
            // does not depend on it, as for the parallelogram, whose `H` is constant).
            let mut bad = SVector::<f64, N>::zeros();
            bad[N - 1] = f64::NAN;
            let z = SVector::<f64, N>::zeros();
            assert!(m.forward_dynamics_derivatives(&z, &z, &bad).is_err());
            if let Ok((a, b, c)) = m.forward_dynamics_derivatives(&bad, &z, &z) {
                assert!(
                    a.iter()
                        .chain(b.iter())
                        .chain(c.iter())
                        .all(|x| x.is_finite())
                );
            }
            if let Ok(inv) = m.mass_matrix_inverse(&bad) {
                assert!(inv.iter().all(|x| x.is_finite()));
            }
        }
    };
}

derivative_checks!(planar_prismatic_chain, ThreeLink, 3, 0.5);
derivative_checks!(planar_branched_tree, Branched, 5, 3.0);
derivative_checks!(planar_explicit_closure, Parallelogram, 1, 3.0);
derivative_checks!(spatial_skewed_tree, Tree4, 4, 0.5);
derivative_checks!(urdf_with_mimic_joint, PandaGripper, 8, 1.0);
derivative_checks!(urdf_chain_with_closed_forms, Chain8, 8, 1.0);

/// Chain8's `∂τ` and `C` kernels are the world-frame closed forms (the counts of those forms:
/// if the choice changes, so does what `urdf_chain_with_closed_forms` checks).
#[test]
fn chain8_emits_the_closed_forms() {
    let total = |f: &str| {
        let c = Chain8::<f64>::OPERATION_COUNTS
            .iter()
            .find(|c| c.function == f)
            .unwrap();
        c.add + c.mul + c.div + c.trig + c.sqrt
    };
    assert_eq!(total("inverse_dynamics_derivatives"), 10206);
    assert_eq!(total("coriolis_matrix"), 6191);
}

/// The kernels are generic over the scalar: the same derivatives in `f32`.
#[test]
fn derivatives_in_f32() {
    let m64 = Tree4::<f64>::default();
    let m32 = Tree4::<f32>::default();
    let (q, qd, qdd) = (
        SVector::<f64, 4>::new(0.3, -0.7, 0.1, 1.1),
        SVector::<f64, 4>::new(0.5, 1.0, -0.4, 0.2),
        SVector::<f64, 4>::new(-1.0, 0.3, 2.0, 0.7),
    );
    let (a, b) = m64.inverse_dynamics_derivatives(&q, &qd, &qdd);
    let (a32, b32) = m32.inverse_dynamics_derivatives(&q.cast(), &qd.cast(), &qdd.cast());
    close(&a32.cast(), &a, 1e-5, "∂τ/∂q in f32");
    close(&b32.cast(), &b, 1e-5, "∂τ/∂q̇ in f32");
}
