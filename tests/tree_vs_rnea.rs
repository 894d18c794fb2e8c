//! Generated tree dynamics against planar recursive Newton–Euler (`tests/common/rnea.rs`, a
//! different method written independently of the generator), on issue 2's three-link arm with a
//! prismatic joint and its branched tree (the numbers of `tests/common/mechanisms.rs`).
//!
//! Tolerances (relative to the largest entry of the reference, floor 1 where the reference may
//! vanish):
//! - τ, H, B, gravity torques, energies vs RNEA: 1e-10 at 150 seeded random states;
//! - `G_i`, `Ġ_i` vs the reference's exact velocity/acceleration passes: 1e-12;
//! - forward(inverse(θ̈)) = θ̈: 1e-10; inverse(forward(τ)) = τ: 1e-10;
//! - power balance τ·θ̇ = dE/dt along quintic motions, 4th-order central difference of the
//!   generated energies with h = 1e-3 s: 1e-8 of the peak power;
//! - free RK4 simulation (dt = 1 ms, 3 s, τ = 0, gravity on): energy drift ≤ 1e-9 of the
//!   energy scale (total weight × 0.8 m reach ≈ 19.6 J, i.e. 2e-8 J), and the final state
//!   within 1e-6 of an RK4 run on the RNEA reference's own forward dynamics;
//! - point Jacobians vs central differences of the generated point positions (h = 1e-6):
//!   1e-8; positions vs the reference: 1e-13; `J̇θ̇` vs the reference's exact acceleration:
//!   1e-12.

mod common;

use cogdyn::Mechanism;
use cogdyn::cog_mechanism;
use cogdyn::integrate::{State, rk4};
use cogdyn::nalgebra::{SMatrix, SVector, Vector2};
use common::checks::*;
use common::mechanisms::{branched_tree, three_link_prismatic};
use common::model::{RefJointKind, V2, add, perp, rot, scale, sub};
use common::profile::quintic_all;
use common::rnea::RefTree;
use common::rng::XorShift64;
use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;

cog_mechanism! {
    /// `common::mechanisms::three_link_prismatic`: revolute – prismatic – revolute, all active.
    pub struct ThreeLink;

    param g = 9.81;
    gravity: [0.0, -g];

    link l0 { mass: 1.2, inertia: 0.011, cog: [0.15, 0.02], points { mount: [0.3, 0.05] } }
    link l1 { mass: 0.8, inertia: 0.006, cog: [0.1, -0.01], points { carriage: [-0.05, 0.04] } }
    link l2 { mass: 0.5, inertia: 0.003, cog: [0.12, 0.0], points { tip: [0.25, 0.03] } }

    joint j0: revolute { parent: ground, child: l0, at: [0.0, 0.0], active }
    joint j1: prismatic { parent: l0, child: l1, at: [0.3, 0.0], axis: [1.0, 0.0], active }
    joint j2: revolute { parent: l1, child: l2, at: [0.2, 0.0], active }
}

cog_mechanism! {
    /// `common::mechanisms::branched_tree`: a root link with two two-link branches.
    pub struct Branched;

    param g = 9.81;
    gravity: [0.0, -g];

    link root { mass: 2.0, inertia: 0.05, cog: [0.1, 0.0], points { nose: [-0.05, 0.1] } }
    link a1 { mass: 0.6, inertia: 0.004, cog: [0.12, 0.0] }
    link a2 { mass: 0.4, inertia: 0.002, cog: [0.1, 0.01], points { hand_a: [0.2, 0.02] } }
    link b1 { mass: 0.7, inertia: 0.005, cog: [0.12, 0.0] }
    link b2 { mass: 0.3, inertia: 0.0015, cog: [0.08, -0.01], points { hand_b: [0.18, -0.03] } }

    joint r: revolute { parent: ground, child: root, at: [0.0, 0.0], active }
    joint ja1: revolute { parent: root, child: a1, at: [0.2, 0.1], angle: PI / 4.0, active }
    joint ja2: revolute { parent: a1, child: a2, at: [0.25, 0.0], active }
    joint jb1: revolute { parent: root, child: b1, at: [0.2, -0.1], angle: -PI / 4.0, active }
    joint jb2: revolute { parent: b1, child: b2, at: [0.25, 0.0], active }
}

/// A random state: revolute angles in [−π, π), prismatic displacements in [−0.5, 0.5) m,
/// rates in [−2, 2), accelerations in [−4, 4).
fn random_state<const N: usize>(
    rng: &mut XorShift64,
    tree: &RefTree,
) -> (SVector<f64, N>, SVector<f64, N>, SVector<f64, N>) {
    let q = SVector::from_fn(|k, _| match tree.joints[k].kind {
        RefJointKind::Revolute => rng.uniform(-PI, PI),
        RefJointKind::Prismatic { .. } => rng.uniform(-0.5, 0.5),
    });
    let qd = SVector::from_fn(|_, _| rng.uniform(-2.0, 2.0));
    let qdd = SVector::from_fn(|_, _| rng.uniform(-4.0, 4.0));
    (q, qd, qdd)
}

/// τ, H (every entry), B, gravity torques and energies against RNEA; H positive definite;
/// forward/inverse round trips.
fn check_dynamics<M: Mechanism<f64, N>, const N: usize>(m: &M, tree: &RefTree, seed: u64) {
    assert_eq!(tree.dof(), N);
    let mut rng = XorShift64::new(seed);
    let mut worst = [0.0f64; 4];
    for _ in 0..150 {
        let (q, qd, qdd) = random_state::<N>(&mut rng, tree);
        let (qs, qds, qdds) = (q.as_slice(), qd.as_slice(), qdd.as_slice());
        let tau_ref = tree.inverse_dynamics(qs, qds, qdds);
        let tau = m.inverse_dynamics(&q, &qd, &qdd);
        worst[0] = worst[0].max(assert_close(tau.as_slice(), &tau_ref, 1e-10, 0.0, "τ"));
        let h_ref = tree.mass_matrix(qs);
        let h = m.mass_matrix(&q);
        worst[1] = worst[1].max(assert_close_sm(&h, &h_ref, 1e-10, 0.0, "H"));
        let b = m.bias(&q, &qd);
        worst[2] = worst[2].max(assert_close(
            b.as_slice(),
            tree.bias(qs, qds).as_slice(),
            1e-10,
            0.0,
            "B",
        ));
        assert_close(
            m.gravity_torques(&q).as_slice(),
            tree.gravity_torques(qs).as_slice(),
            1e-10,
            0.0,
            "gravity torques",
        );
        // Kinetic energy scale: the same state's; potential energy may vanish, floor 1 J.
        let t_ref = tree.kinetic_energy(qs, qds);
        assert_close(&[m.kinetic_energy(&q, &qd)], &[t_ref], 1e-10, 0.0, "T");
        let v_ref = tree.potential_energy(qs);
        assert_close(&[m.potential_energy(&q)], &[v_ref], 1e-10, 1.0, "V");

        // H positive definite. (Its symmetry is not tested here: the generated `H` mirrors its
        // upper triangle by construction, and every entry is compared with the reference above.)
        let eig = DMatrix::from_column_slice(N, N, h.as_slice()).symmetric_eigenvalues();
        assert!(eig.min() > 0.0, "H not positive definite: {eig}");
        assert!(h.cholesky().is_some(), "H has no Cholesky factor");

        // Round trips.
        let back = m.forward_dynamics(&q, &qd, &tau).expect("forward dynamics");
        worst[3] = worst[3].max(assert_close(
            back.as_slice(),
            qdd.as_slice(),
            1e-10,
            1.0,
            "forward(inverse(θ̈))",
        ));
        let tau2 = SVector::<f64, N>::from_fn(|_, _| rng.uniform(-5.0, 5.0));
        let acc = m
            .forward_dynamics(&q, &qd, &tau2)
            .expect("forward dynamics");
        assert_close(
            m.inverse_dynamics(&q, &qd, &acc).as_slice(),
            tau2.as_slice(),
            1e-10,
            1.0,
            "inverse(forward(τ))",
        );
    }
    println!(
        "worst relative errors vs RNEA: τ {:.1e}, H {:.1e}, B {:.1e}; forward(inverse) {:.1e}",
        worst[0], worst[1], worst[2], worst[3]
    );
}

#[test]
fn three_link_dynamics_match_rnea() {
    check_dynamics(&ThreeLink::new(), &three_link_prismatic().tree(), 21);
}

#[test]
fn branched_tree_dynamics_match_rnea() {
    check_dynamics(&Branched::new(), &branched_tree().tree(), 22);
}

/// A runtime parameter reaches the generated code: gravity off and scaled.
#[test]
fn gravity_parameter_matches_rnea() {
    let mech = three_link_prismatic();
    let mut rng = XorShift64::new(23);
    for g in [0.0, 1.62, 24.79] {
        let arm = ThreeLink { g };
        let tree = RefTree::new(mech.links.clone(), mech.joints.clone(), [0.0, -g]);
        for _ in 0..20 {
            let (q, qd, qdd) = random_state::<3>(&mut rng, &tree);
            let want = tree.inverse_dynamics(q.as_slice(), qd.as_slice(), qdd.as_slice());
            let got = arm.inverse_dynamics(&q, &qd, &qdd);
            assert_close(
                got.as_slice(),
                &want,
                1e-10,
                0.0,
                "τ with gravity parameter",
            );
        }
    }
}

/// Every `G_i` and `Ġ_i` (per-link functions, the arrays and the stacked `G`) against the
/// reference's exact Jacobians; `q_i` against the reference's poses.
fn check_jacobians<const N: usize, const L: usize, const R: usize>(
    tree: &RefTree,
    seed: u64,
    poses: impl Fn(&SVector<f64, N>) -> [[f64; 3]; L],
    jacs: impl Fn(&SVector<f64, N>) -> [SMatrix<f64, 3, N>; L],
    stacked: impl Fn(&SVector<f64, N>) -> SMatrix<f64, R, N>,
    dots: impl Fn(&SVector<f64, N>, &SVector<f64, N>) -> [SMatrix<f64, 3, N>; L],
) {
    assert_eq!((tree.links.len(), 3 * L), (L, R));
    let mut rng = XorShift64::new(seed);
    for _ in 0..120 {
        let (q, qd, _) = random_state::<N>(&mut rng, tree);
        let ref_poses = tree.cog_poses(q.as_slice());
        let (p, g, gs, gd) = (poses(&q), jacs(&q), stacked(&q), dots(&q, &qd));
        for i in 0..L {
            assert_close(&p[i], &ref_poses[i], 1e-13, 1.0, &format!("q_{i}"));
            let g_ref = tree.cog_jacobian(q.as_slice(), i);
            assert_close_sm(&g[i], &g_ref, 1e-12, 1.0, &format!("G_{i}"));
            let rows = gs.fixed_rows::<3>(3 * i).into_owned();
            assert_close_sm(&rows, &g_ref, 1e-12, 1.0, &format!("stacked G, link {i}"));
            let gd_ref = tree.cog_jacobian_dot(q.as_slice(), qd.as_slice(), i);
            assert_close_sm(&gd[i], &gd_ref, 1e-12, 1.0, &format!("Ġ_{i}"));
        }
    }
}

#[test]
fn three_link_cog_jacobians_match_reference() {
    let arm = ThreeLink::new();
    let tree = three_link_prismatic().tree();
    check_jacobians::<3, 3, 9>(
        &tree,
        31,
        |q| arm.cog_poses(q).map(|p| [p[0], p[1], p[2]]),
        |q| arm.cog_jacobians(q),
        |q| arm.cog_jacobian(q),
        |q, qd| arm.cog_jacobian_dots(q, qd),
    );
    // The per-link functions are the same kernels.
    let q = SVector::from([0.3, -0.2, 1.1]);
    let qd = SVector::from([-0.7, 0.4, 1.3]);
    assert_eq!(arm.cog_jacobian_l1(&q), arm.cog_jacobians(&q)[1]);
    assert_eq!(
        arm.cog_jacobian_dot_l2(&q, &qd),
        arm.cog_jacobian_dots(&q, &qd)[2]
    );
    assert_eq!(arm.cog_pose_l0(&q), arm.cog_poses(&q)[0]);
}

#[test]
fn branched_tree_cog_jacobians_match_reference() {
    let tree_m = Branched::new();
    let tree = branched_tree().tree();
    check_jacobians::<5, 5, 15>(
        &tree,
        32,
        |q| tree_m.cog_poses(q).map(|p| [p[0], p[1], p[2]]),
        |q| tree_m.cog_jacobians(q),
        |q| tree_m.cog_jacobian(q),
        |q, qd| tree_m.cog_jacobian_dots(q, qd),
    );
}

/// τ·θ̇ = dE/dt along quintic rest-to-rest motions (random end points per joint).
fn check_power_balance<M: Mechanism<f64, N>, const N: usize>(m: &M, seed: u64) -> f64 {
    let mut rng = XorShift64::new(seed);
    let profiles: Vec<(f64, f64)> = (0..N)
        .map(|_| (rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5)))
        .collect();
    let state = |t: f64| {
        let d = quintic_all(&profiles, 1.0, t);
        (
            SVector::<f64, N>::from_fn(|k, _| d[k][0]),
            SVector::<f64, N>::from_fn(|k, _| d[k][1]),
            SVector::<f64, N>::from_fn(|k, _| d[k][2]),
        )
    };
    let (mut worst, mut p_max) = (0.0f64, 0.0f64);
    for k in 2..=98 {
        let t = k as f64 / 100.0;
        let (q, qd, qdd) = state(t);
        let power = m.inverse_dynamics(&q, &qd, &qdd).dot(&qd);
        let de = fd4(
            &mut |s| {
                let (q, qd, _) = state(s);
                m.energy(&q, &qd)
            },
            t,
            1e-3,
        );
        worst = worst.max((power - de).abs());
        p_max = p_max.max(power.abs());
    }
    let rel = worst / p_max;
    assert!(
        rel <= 1e-8,
        "τ·θ̇ vs dE/dt: {worst:e} W (peak |P| {p_max:e} W)"
    );
    rel
}

#[test]
fn power_balance_along_smooth_motions() {
    let r3 = check_power_balance(&ThreeLink::new(), 41);
    let r5 = check_power_balance(&Branched::new(), 42);
    println!("power balance |τ·θ̇ − dE/dt| / peak |P|: three-link {r3:.1e}, branched {r5:.1e}");
}

/// RNEA-based forward dynamics `θ̈ = H⁻¹(τ − B)` (H column by column from RNEA), for an
/// independent integration.
fn rnea_forward(tree: &RefTree, q: &[f64], qd: &[f64]) -> DVector<f64> {
    let h = tree.mass_matrix(q);
    let b = tree.bias(q, qd);
    h.cholesky().expect("H positive definite").solve(&(-b))
}

/// Classic RK4 on the RNEA reference, written out here (not the runtime's integrator).
fn rnea_rk4(
    tree: &RefTree,
    q0: &[f64],
    qd0: &[f64],
    dt: f64,
    steps: usize,
) -> (Vec<f64>, Vec<f64>) {
    let n = q0.len();
    let (mut q, mut v) = (
        DVector::from_column_slice(q0),
        DVector::from_column_slice(qd0),
    );
    let f = |q: &DVector<f64>, v: &DVector<f64>| rnea_forward(tree, q.as_slice(), v.as_slice());
    for _ in 0..steps {
        let a1 = f(&q, &v);
        let (q2, v2) = (&q + &v * (0.5 * dt), &v + &a1 * (0.5 * dt));
        let a2 = f(&q2, &v2);
        let (q3, v3) = (&q + &v2 * (0.5 * dt), &v + &a2 * (0.5 * dt));
        let a3 = f(&q3, &v3);
        let (q4, v4) = (&q + &v3 * dt, &v + &a3 * dt);
        let a4 = f(&q4, &v4);
        q += (&v + (&v2 + &v3) * 2.0 + &v4) * (dt / 6.0);
        v += (&a1 + (&a2 + &a3) * 2.0 + &a4) * (dt / 6.0);
    }
    assert_eq!(q.len(), n);
    (q.as_slice().to_vec(), v.as_slice().to_vec())
}

#[test]
fn free_simulation_conserves_energy() {
    let arm = ThreeLink::new();
    let tree = three_link_prismatic().tree();
    let (dt, steps) = (1e-3, 3000);
    let q0 = SVector::from([0.4, 0.05, -0.6]);
    let qd0 = SVector::from([0.0, 0.2, 0.5]);
    let e0 = arm.energy(&q0, &qd0);
    // Energy scale: the total weight times the arm's reach (about 0.8 m).
    let weight: f64 = tree.links.iter().map(|l| l.mass).sum::<f64>() * 9.81;
    let e_scale = weight * 0.8;
    let zero = |_t: f64, _q: &SVector<f64, 3>, _qd: &SVector<f64, 3>| SVector::<f64, 3>::zeros();
    let mut s = State::new(0.0, q0, qd0);
    let mut drift = 0.0f64;
    for _ in 0..(steps / 100) {
        s = rk4(&arm, zero, s, dt, 100).expect("integration");
        drift = drift.max((arm.energy(&s.q, &s.qd) - e0).abs());
    }
    assert!((s.t - 3.0).abs() < 1e-12);
    println!(
        "three-link free RK4 (dt = {dt} s, {} s): max |E − E0| = {drift:.3e} J (E0 = {e0:.6} J, \
         scale {e_scale:.3} J)",
        s.t
    );
    assert!(drift <= 1e-9 * e_scale, "energy drift {drift:e} J");
    // The same motion from the RNEA reference's forward dynamics.
    let (q_ref, qd_ref) = rnea_rk4(&tree, q0.as_slice(), qd0.as_slice(), dt, steps);
    let dq = max_diff(s.q.as_slice(), &q_ref);
    let dqd = max_diff(s.qd.as_slice(), &qd_ref);
    println!("final state vs RK4 on RNEA: |Δθ| = {dq:.2e}, |Δθ̇| = {dqd:.2e}");
    assert!(
        dq <= 1e-6 && dqd <= 1e-6,
        "trajectories differ: {dq:e}, {dqd:e}"
    );
}

/// Reference point kinematics: position, and acceleration `a = a_o + α×r − ω²r` of a point
/// fixed at `local` on `link`.
fn ref_point(
    tree: &RefTree,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    link: usize,
    local: V2,
) -> (V2, V2) {
    let s = tree.link_states(q, qd, qdd)[link];
    let r = rot(s.phi, local);
    let acc = add(
        s.origin_acc,
        sub(scale(s.alpha, perp(r)), scale(s.omega * s.omega, r)),
    );
    (add(s.origin, r), acc)
}

/// Point position against the reference, `J` against central differences of the generated
/// position, `J θ̈ + J̇θ̇` against the reference's exact point acceleration.
fn check_point<const N: usize>(
    tree: &RefTree,
    seed: u64,
    link: usize,
    local: V2,
    pos: impl Fn(&SVector<f64, N>) -> Vector2<f64>,
    jac: impl Fn(&SVector<f64, N>) -> SMatrix<f64, 2, N>,
    bias: impl Fn(&SVector<f64, N>, &SVector<f64, N>) -> Vector2<f64>,
) {
    let mut rng = XorShift64::new(seed);
    for _ in 0..60 {
        let (q, qd, qdd) = random_state::<N>(&mut rng, tree);
        let (p_ref, a_ref) = ref_point(
            tree,
            q.as_slice(),
            qd.as_slice(),
            qdd.as_slice(),
            link,
            local,
        );
        assert_close(pos(&q).as_slice(), &p_ref, 1e-13, 1.0, "point position");
        let j = jac(&q);
        let h = 1e-6;
        let fd = DMatrix::from_fn(2, N, |r, c| {
            let mut qp = q;
            let mut qm = q;
            qp[c] += h;
            qm[c] -= h;
            (pos(&qp)[r] - pos(&qm)[r]) / (2.0 * h)
        });
        assert_close_sm(&j, &fd, 1e-8, 1.0, "point Jacobian vs finite differences");
        let acc = j * qdd + bias(&q, &qd);
        assert_close(acc.as_slice(), &a_ref, 1e-12, 1.0, "J θ̈ + J̇θ̇");
    }
}

#[test]
fn point_jacobians_match_finite_differences() {
    let arm = ThreeLink::new();
    let tree = three_link_prismatic().tree();
    check_point::<3>(
        &tree,
        51,
        0,
        [0.3, 0.05],
        |q| arm.point_mount(q),
        |q| arm.point_jacobian_mount(q),
        |q, qd| arm.point_acceleration_bias_mount(q, qd),
    );
    check_point::<3>(
        &tree,
        52,
        1,
        [-0.05, 0.04],
        |q| arm.point_carriage(q),
        |q| arm.point_jacobian_carriage(q),
        |q, qd| arm.point_acceleration_bias_carriage(q, qd),
    );
    check_point::<3>(
        &tree,
        53,
        2,
        [0.25, 0.03],
        |q| arm.point_tip(q),
        |q| arm.point_jacobian_tip(q),
        |q, qd| arm.point_acceleration_bias_tip(q, qd),
    );

    let br = Branched::new();
    let tree = branched_tree().tree();
    check_point::<5>(
        &tree,
        54,
        0,
        [-0.05, 0.1],
        |q| br.point_nose(q),
        |q| br.point_jacobian_nose(q),
        |q, qd| br.point_acceleration_bias_nose(q, qd),
    );
    check_point::<5>(
        &tree,
        55,
        2,
        [0.2, 0.02],
        |q| br.point_hand_a(q),
        |q| br.point_jacobian_hand_a(q),
        |q, qd| br.point_acceleration_bias_hand_a(q, qd),
    );
    check_point::<5>(
        &tree,
        56,
        4,
        [0.18, -0.03],
        |q| br.point_hand_b(q),
        |q| br.point_jacobian_hand_b(q),
        |q, qd| br.point_acceleration_bias_hand_b(q, qd),
    );
}
