//! Independent checks of generated spatial mechanisms written in the `spatial;` language:
//! finite differences of the generated poses, the Lagrangian form of `B`, power balance,
//! `H` symmetric positive definite, fixed-joint merging, the forward/inverse round trip and an
//! `f32` build.

mod spatial_common;

use cogdyn::cog_mechanism;
use cogdyn::nalgebra::{SVector, Vector3, Vector6};
use spatial_common::{Rng, assert_close, spatial_checks};

cog_mechanism! {
    /// A 4-coordinate tree: yaw, a pitch joint placed with rpy, a prismatic joint along a
    /// skewed axis (with a tool fixed to it), and a branch with a diagonal revolute axis.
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
    frame tcp { link: tool, xyz: [0.0, 0.0, 0.08] }
    frame elbow { link: upper, xyz: [0.0, 0.0, 0.3], rpy: [0.2, 0.0, 0.0] }
}

#[test]
fn tree4_independent_checks() {
    spatial_checks!(
        Tree4::new(),
        4,
        2,
        [
            (
                frame_position_tcp,
                frame_rotation_tcp,
                frame_jacobian_tcp,
                frame_acceleration_bias_tcp
            ),
            (
                frame_position_elbow,
                frame_rotation_elbow,
                frame_jacobian_elbow,
                frame_acceleration_bias_elbow
            )
        ],
        7
    );
}

#[test]
fn structure_and_names() {
    assert_eq!(
        Tree4::<f64>::JOINT_NAMES,
        ["yaw", "pitch", "extend", "branch"]
    );
    assert_eq!(
        Tree4::<f64>::LINK_NAMES,
        ["base", "upper", "slider", "side"]
    );
    assert_eq!(Tree4::<f64>::FRAME_NAMES, ["tcp", "elbow"]);
    assert_eq!(Tree4::<f64>::PARENTS, [None, Some(0), Some(1), Some(0)]);
    assert_eq!(Tree4::<f64>::PRISMATIC, [false, false, true, false]);
    // The branch `side` is independent of `pitch` and `extend`: zero blocks in G.
    assert_eq!(
        Tree4::<f64>::COG_JACOBIAN_STRUCTURE,
        [
            [true, false, false, false],
            [true, true, false, false],
            [true, true, true, false],
            [true, false, false, true],
        ]
    );
    let m = Tree4::new();
    let q = SVector::<f64, 4>::new(0.3, -0.4, 0.05, 0.8);
    let g = m.cog_jacobians(&q);
    for (i, row) in Tree4::<f64>::COG_JACOBIAN_STRUCTURE.iter().enumerate() {
        for (k, &nonzero) in row.iter().enumerate() {
            if !nonzero {
                assert_eq!(g[i].column(k).amax(), 0.0, "G_{i} column {k}");
            }
        }
    }
    assert!(
        Tree4::<f64>::OPERATION_COUNTS
            .iter()
            .any(|c| c.function == "inverse_dynamics")
    );
}

cog_mechanism! {
    /// One link with a second link fixed to it at an offset and a rotation.
    pub struct WithFixed;
    spatial;
    link a { mass: 1.0, inertia: [0.01, 0.02, 0.03], cog: [0.1, 0.0, 0.0] }
    link b { mass: 0.5, inertia: [0.004, 0.005, 0.006], cog: [0.0, 0.02, 0.0] }
    joint j: revolute { parent: ground, child: a, axis: [0.0, 1.0, 0.0] }
    joint weld: fixed { parent: a, child: b, xyz: [0.3, 0.0, 0.1], rpy: [0.0, 0.0, PI / 2.0] }
    frame f { link: b }
}

cog_mechanism! {
    /// `WithFixed` merged by hand: b's COG in a's frame is (0.3 − 0.02, 0, 0.1) (Rz(π/2)
    /// maps y to −x), the combined COG and the parallel-axis theorem give the inertia.
    pub struct Merged;
    spatial;
    link a {
        mass: 1.5,
        inertia: [
            0.01 + 0.005 + 1.0 * 0.0 + 0.5 * 0.0 + (1.0 * 0.5 / 1.5) * 0.1 * 0.1,
            -(1.0 * 0.5 / 1.5) * (0.28 - 0.1) * 0.1 * 0.0,
            -(1.0 * 0.5 / 1.5) * (0.28 - 0.1) * 0.1,
            0.02 + 0.004 + (1.0 * 0.5 / 1.5) * ((0.28 - 0.1) * (0.28 - 0.1) + 0.1 * 0.1),
            0.0,
            0.03 + 0.006 + (1.0 * 0.5 / 1.5) * (0.28 - 0.1) * (0.28 - 0.1)
        ],
        cog: [(0.1 + 0.5 * 0.28) / 1.5, 0.0, 0.5 * 0.1 / 1.5]
    }
    joint j: revolute { parent: ground, child: a, axis: [0.0, 1.0, 0.0] }
    frame f { link: a, xyz: [0.3, 0.0, 0.1], rpy: [0.0, 0.0, PI / 2.0] }
}

#[test]
fn fixed_joints_merge_by_the_parallel_axis_theorem() {
    let (a, b) = (WithFixed::new(), Merged::new());
    let mut rng = Rng(3);
    for _ in 0..5 {
        let q: SVector<f64, 1> = rng.vector(2.0);
        let qd: SVector<f64, 1> = rng.vector(2.0);
        let qdd: SVector<f64, 1> = rng.vector(2.0);
        assert_close(&a.mass_matrix(&q), &b.mass_matrix(&q), 1e-14, "H");
        assert_close(
            &a.inverse_dynamics(&q, &qd, &qdd),
            &b.inverse_dynamics(&q, &qd, &qdd),
            1e-14,
            "τ",
        );
        assert_close(&a.frame_jacobian_f(&q), &b.frame_jacobian_f(&q), 1e-15, "J");
    }
    assert_eq!(WithFixed::<f64>::NUM_LINKS, 1);
}

#[test]
fn gravity_is_a_runtime_parameter() {
    let mut m = Tree4::new();
    let q = SVector::<f64, 4>::new(0.1, 0.2, 0.03, -0.4);
    let g1 = m.gravity_torques(&q);
    m.g = 2.0 * 9.81;
    assert_close(&m.gravity_torques(&q), &(g1 * 2.0), 1e-14, "linear in g");
    m.g = 0.0;
    assert_eq!(m.gravity_torques(&q).amax(), 0.0);
}

#[test]
fn f32_build_agrees_with_f64() {
    let m64 = Tree4::new();
    let m32 = Tree4::<f32>::default();
    let q = SVector::<f64, 4>::new(0.3, -0.7, 0.04, 1.1);
    let qd = SVector::<f64, 4>::new(-0.5, 0.9, 0.2, 0.3);
    let qdd = SVector::<f64, 4>::new(1.0, -2.0, 0.5, 0.1);
    let tau64 = m64.inverse_dynamics(&q, &qd, &qdd);
    let tau32 = m32.inverse_dynamics(&q.cast(), &qd.cast(), &qdd.cast());
    assert_close(&tau32.cast::<f64>(), &tau64, 1e-5, "f32 τ");
    let qdd32 = m32
        .forward_dynamics(&q.cast(), &qd.cast(), &tau32)
        .expect("positive definite");
    assert_close(&qdd32.cast::<f64>(), &qdd, 1e-3, "f32 forward");
    let p: Vector3<f32> = m32.frame_position_tcp(&q.cast());
    assert_close(
        &p.cast::<f64>(),
        &m64.frame_position_tcp(&q),
        1e-6,
        "f32 frame",
    );
    let _: Vector6<f32> = m32.frame_acceleration_bias_tcp(&q.cast(), &qd.cast());
}

#[test]
fn implements_the_mechanism_trait() {
    fn generic<M: cogdyn::Mechanism<f64, 4>>(m: &M, q: &SVector<f64, 4>) -> f64 {
        m.energy(q, &SVector::repeat(0.5))
    }
    let m = Tree4::new();
    let q = SVector::<f64, 4>::new(0.1, 0.2, 0.3, 0.4);
    let e = generic(&m, &q);
    let direct = m.kinetic_energy(&q, &SVector::repeat(0.5)) + m.potential_energy(&q);
    assert!((e - direct).abs() < 1e-14);
}

cog_mechanism! {
    /// A rod of length 0.5 m about the y axis, point-like mass at its end, tip frame there.
    pub struct Rod;
    spatial;
    gravity: [0.0, 0.0, -9.81];
    link rod { mass: 2.0, inertia: [1.0e-6, 1.0e-6, 1.0e-6], cog: [0.5, 0.0, 0.0] }
    joint hinge: revolute { parent: ground, child: rod, axis: [0.0, 1.0, 0.0] }
    frame tip { link: rod, xyz: [0.5, 0.0, 0.0] }
}

/// Eq. 19's sign by hand: a horizontal rod resting its tip on a table with 10 N. The rod
/// exerts `f_e = (0, 0, −10)` on the table, the table carries 10 N of the 19.62 N weight, and
/// the motor holds the rest: `τ = −(m g − 10 N)·0.5 m` about +y (a positive rotation about y
/// lowers the tip, so holding is negative).
#[test]
fn wrench_sign_by_hand() {
    let rod = Rod::new();
    let zero = SVector::<f64, 1>::zeros();
    let push_down = [Vector6::new(0.0, 0.0, -10.0, 0.0, 0.0, 0.0)];
    let tau = rod.inverse_dynamics_with_wrenches(&zero, &zero, &zero, &push_down);
    let weight = rod.gravity_torques(&zero)[0];
    assert!((weight - (-2.0 * 9.81 * 0.5)).abs() < 1e-12, "{weight}");
    assert!(
        (tau[0] - (-(2.0 * 9.81 - 10.0) * 0.5)).abs() < 1e-12,
        "{}",
        tau[0]
    );
    // A pure moment about +y that the rod applies to the environment costs the same torque.
    let twist = [Vector6::new(0.0, 0.0, 0.0, 0.0, 3.0, 0.0)];
    let tau = rod.inverse_dynamics_with_wrenches(&zero, &zero, &zero, &twist);
    assert!((tau[0] - (weight + 3.0)).abs() < 1e-12);
}

/// `forward_dynamics` runs on `mass_matrix_and_bias` and the unrolled tree solve: both agree
/// with the separate kernels and with nalgebra's Cholesky; the branch's structural zeros are
/// exact; a matrix that is not positive definite and a non-finite torque are typed errors.
#[test]
fn one_pass_forward_dynamics_and_the_tree_solve() {
    use cogdyn::DynamicsError;
    let m = Tree4::new();
    let mut rng = Rng(0x5EED_F00D);
    for _ in 0..20 {
        let (q, qd, rhs) = (
            rng.vector::<4>(2.0),
            rng.vector::<4>(3.0),
            rng.vector::<4>(5.0),
        );
        let h = m.mass_matrix(&q);
        let (h2, b2) = m.mass_matrix_and_bias(&q, &qd);
        assert_close(&h2, &h, 1e-13, "H of the one-pass kernel");
        assert_close(&b2, &m.bias(&q, &qd), 1e-13, "B of the one-pass kernel");
        // `branch` hangs off `base`: no coupling with `pitch` and `extend`.
        assert_eq!((h[(1, 3)], h[(2, 3)]), (0.0, 0.0));
        let x = m.solve_mass_matrix(&h, &rhs).unwrap();
        let want = h.cholesky().expect("H is positive definite").solve(&rhs);
        assert_close(&x, &want, 1e-12, "unrolled LTDL solve vs Cholesky");
        let tau = rng.vector::<4>(5.0);
        let qdd = m.forward_dynamics(&q, &qd, &tau).unwrap();
        assert_close(
            &m.inverse_dynamics(&q, &qd, &qdd),
            &tau,
            1e-11,
            "round trip",
        );
        assert!(matches!(
            m.solve_mass_matrix(&(-h), &rhs),
            Err(DynamicsError::NotPositiveDefinite { pivot: 3 })
        ));
        let mut bad = tau;
        bad[2] = f64::NAN;
        assert!(matches!(
            m.forward_dynamics(&q, &qd, &bad),
            Err(DynamicsError::NonFinite {
                argument: "tau",
                index: 2
            })
        ));
    }
}
