//! Kernels split into helper functions (`#[cogdyn(max_statements = N)]`; by default above 800
//! statements, as the brief's stack and compile-time limits ask) compute exactly what the
//! unsplit kernels compute. The limit here is tiny so that every kernel of a small mechanism is
//! split several times; a unit test in `cogdyn-macros` checks that helpers are emitted.

mod common;

use cogdyn::cog_mechanism;
use cogdyn::nalgebra::SVector;
use common::rng::XorShift64;

cog_mechanism! {
    pub struct Whole;
    gravity: [0.0, -9.81];
    link a { mass: 1.2, inertia: 0.011, cog: [0.15, 0.02] }
    link b { mass: 0.8, inertia: 0.006, cog: [0.1, -0.01] }
    link c { mass: 0.5, inertia: 0.003, cog: [0.12, 0.0] }
    link d { mass: 0.4, inertia: 0.002, cog: [0.08, 0.01] }
    joint j1: revolute { parent: ground, child: a, at: [0.0, 0.0], active }
    joint j2: prismatic { parent: a, child: b, at: [0.3, 0.0], axis: [1.0, 0.0], active }
    joint j3: revolute { parent: b, child: c, at: [0.2, 0.0], active }
    joint j4: revolute { parent: c, child: d, at: [0.25, 0.0], angle: 0.3, active }
}

cog_mechanism! {
    #[cogdyn(max_statements = 4)]
    pub struct Split;
    gravity: [0.0, -9.81];
    link a { mass: 1.2, inertia: 0.011, cog: [0.15, 0.02] }
    link b { mass: 0.8, inertia: 0.006, cog: [0.1, -0.01] }
    link c { mass: 0.5, inertia: 0.003, cog: [0.12, 0.0] }
    link d { mass: 0.4, inertia: 0.002, cog: [0.08, 0.01] }
    joint j1: revolute { parent: ground, child: a, at: [0.0, 0.0], active }
    joint j2: prismatic { parent: a, child: b, at: [0.3, 0.0], axis: [1.0, 0.0], active }
    joint j3: revolute { parent: b, child: c, at: [0.2, 0.0], active }
    joint j4: revolute { parent: c, child: d, at: [0.25, 0.0], angle: 0.3, active }
}

#[test]
fn split_kernels_compute_what_whole_ones_do() {
    let (whole, split) = (Whole::new(), Split::new());
    let mut rng = XorShift64::new(99);
    let mut v = |r: f64| SVector::<f64, 4>::from_fn(|_, _| rng.uniform(-r, r));
    for _ in 0..50 {
        let (q, qd, qdd) = (v(2.0), v(2.0), v(5.0));
        // Same expressions, same order of operations: identical to the last bit.
        assert_eq!(
            whole.inverse_dynamics(&q, &qd, &qdd),
            split.inverse_dynamics(&q, &qd, &qdd)
        );
        assert_eq!(whole.mass_matrix(&q), split.mass_matrix(&q));
        assert_eq!(whole.bias(&q, &qd), split.bias(&q, &qd));
        assert_eq!(whole.cog_jacobian(&q), split.cog_jacobian(&q));
        assert_eq!(whole.kinetic_energy(&q, &qd), split.kinetic_energy(&q, &qd));
    }
    // And both are right: the reference is Newton–Euler.
    let reference = common::rnea::RefTree::new(
        vec![
            common::model::RefLink::new(1.2, 0.011, [0.15, 0.02]),
            common::model::RefLink::new(0.8, 0.006, [0.1, -0.01]),
            common::model::RefLink::new(0.5, 0.003, [0.12, 0.0]),
            common::model::RefLink::new(0.4, 0.002, [0.08, 0.01]),
        ],
        vec![
            common::model::RefJoint::revolute(None, 0, [0.0, 0.0]).active(),
            common::model::RefJoint::prismatic(Some(0), 1, [0.3, 0.0], [1.0, 0.0]).active(),
            common::model::RefJoint::revolute(Some(1), 2, [0.2, 0.0]).active(),
            common::model::RefJoint::revolute(Some(2), 3, [0.25, 0.0])
                .with_angle(0.3)
                .active(),
        ],
        [0.0, -9.81],
    );
    for _ in 0..20 {
        let (q, qd, qdd) = (v(2.0), v(2.0), v(5.0));
        let tau = split.inverse_dynamics(&q, &qd, &qdd);
        let want = reference.inverse_dynamics(q.as_slice(), qd.as_slice(), qdd.as_slice());
        for k in 0..4 {
            assert!(
                (tau[k] - want[k]).abs() <= 1e-10 * (1.0 + want[k].abs()),
                "τ{k}"
            );
        }
    }
}

/// A branched spatial tree: `solve_mass_matrix` unrolled (whole) and, above a tiny statement
/// budget, the runtime's loop over the same tree (`cogdyn::solve_spd_tree`) give the same
/// solution, and so does nalgebra's Cholesky.
macro_rules! branched {
    ($name:ident $(, $attr:meta)?) => {
        cog_mechanism! {
            $(#[$attr])?
            pub struct $name;
            spatial;
            gravity: [0.0, 0.0, -9.81];
            link base { mass: 2.0, inertia: [0.02, 0.03, 0.025], cog: [0.01, 0.02, 0.1] }
            link l1 { mass: 1.2, inertia: [0.011, 0.012, 0.005], cog: [0.0, 0.0, 0.15] }
            link l2 { mass: 0.7, inertia: [0.004, 0.005, 0.006], cog: [0.05, 0.01, -0.02] }
            link r1 { mass: 0.9, inertia: [0.003, 0.004, 0.005], cog: [0.02, 0.0, 0.1] }
            link r2 { mass: 0.4, inertia: [0.001, 0.002, 0.0015], cog: [0.02, 0.0, 0.0] }
            joint yaw: revolute { parent: ground, child: base, axis: [0.0, 0.0, 1.0] }
            joint left1: revolute { parent: base, child: l1, xyz: [0.0, 0.1, 0.2], axis: [0.0, 1.0, 0.0] }
            joint left2: revolute { parent: l1, child: l2, xyz: [0.0, 0.0, 0.3], axis: [1.0, 0.0, 0.0] }
            joint right1: revolute { parent: base, child: r1, xyz: [0.0, -0.1, 0.2], axis: [0.0, 1.0, 0.0] }
            joint right2: prismatic { parent: r1, child: r2, xyz: [0.0, 0.0, 0.2], axis: [0.0, 0.6, 0.8] }
        }
    };
}
branched!(BranchedWhole);
branched!(BranchedSplit, cogdyn(max_statements = 4));

#[test]
fn tree_solve_above_the_budget_is_the_unrolled_one() {
    let (whole, split) = (BranchedWhole::new(), BranchedSplit::new());
    let mut rng = XorShift64::new(7);
    let mut v = |r: f64| SVector::<f64, 5>::from_fn(|_, _| rng.uniform(-r, r));
    for _ in 0..50 {
        let (q, qd, rhs) = (v(2.0), v(2.0), v(5.0));
        let h = whole.mass_matrix(&q);
        // The branches do not couple: zeros the solves skip.
        assert_eq!((h[(1, 3)], h[(2, 4)]), (0.0, 0.0));
        let x = whole.solve_mass_matrix(&h, &rhs).unwrap();
        let y = split.solve_mass_matrix(&h, &rhs).unwrap();
        let want = h.cholesky().unwrap().solve(&rhs);
        let scale = want.amax().max(1.0);
        assert!((x - want).amax() < 1e-12 * scale && (y - want).amax() < 1e-12 * scale);
        let tau = v(5.0);
        let (a, b) = (
            whole.forward_dynamics(&q, &qd, &tau).unwrap(),
            split.forward_dynamics(&q, &qd, &tau).unwrap(),
        );
        assert!((a - b).amax() < 1e-10 * a.amax().max(1.0));
        // `H⁻¹`: one unrolled factorisation (whole) or one solve per column (split, above the
        // budget), both against nalgebra's Cholesky inverse.
        let want = h.cholesky().unwrap().inverse();
        let scale = want.amax();
        for inv in [whole.mass_matrix_inverse(&q), split.mass_matrix_inverse(&q)] {
            let inv = inv.unwrap();
            assert!((inv - want).amax() < 1e-12 * scale, "{inv} vs {want}");
            assert_eq!(inv, inv.transpose());
        }
    }
    // The same typed error from both paths.
    let h = -whole.mass_matrix(&v(1.0));
    let rhs = v(1.0);
    assert_eq!(
        whole.solve_mass_matrix(&h, &rhs),
        split.solve_mass_matrix(&h, &rhs)
    );
    let mut bad = v(1.0);
    bad[1] = f64::NAN;
    let (a, b) = (
        whole.mass_matrix_inverse(&bad),
        split.mass_matrix_inverse(&bad),
    );
    assert!(a.is_err(), "{a:?}");
    assert_eq!(a, b);
}
