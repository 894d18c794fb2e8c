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
