//! User names reach the generated code as written: parameters keep their declared field names
//! even when they look like the emitter's temporaries (`s1`, `c0`) or its arguments (`b`), and
//! raw identifiers (`r#type`) are names like any other. Checked against the same mechanism
//! written with plain names: both must give the same dynamics.

use cogdyn::cog_mechanism;
use cogdyn::nalgebra::Vector2;

cog_mechanism! {
    pub struct Odd;
    param s1 = 1.5;
    param c0 = 0.02;
    param b = 9.81;
    param r#match = 0.7;
    gravity: [0.0, -b];
    link r#loop { mass: s1, inertia: c0, cog: [0.1, 0.0], points { r#fn: [0.2, 0.0] } }
    link t3 { mass: r#match, inertia: 0.01, cog: [0.05, 0.01] }
    joint r#type: revolute { parent: ground, child: r#loop, active }
    joint q: revolute { parent: r#loop, child: t3, at: [0.2, 0.0], active }
}

cog_mechanism! {
    pub struct Plain;
    param mass1 = 1.5;
    param inertia1 = 0.02;
    param g = 9.81;
    param mass2 = 0.7;
    gravity: [0.0, -g];
    link first { mass: mass1, inertia: inertia1, cog: [0.1, 0.0], points { tip: [0.2, 0.0] } }
    link second { mass: mass2, inertia: 0.01, cog: [0.05, 0.01] }
    joint j1: revolute { parent: ground, child: first, active }
    joint j2: revolute { parent: first, child: second, at: [0.2, 0.0], active }
}

#[test]
fn declared_names_are_the_fields_and_the_dynamics_match() {
    let mut odd = Odd::new();
    let mut plain = Plain::new();
    // The fields are the declared names, raw where they are keywords.
    assert_eq!((odd.s1, odd.c0, odd.b, odd.r#match), (1.5, 0.02, 9.81, 0.7));
    odd.s1 = 2.0;
    plain.mass1 = 2.0;
    odd.r#match = 0.4;
    plain.mass2 = 0.4;
    assert_eq!(Odd::<f64>::JOINT_NAMES, ["type", "q"]);
    assert_eq!(Odd::<f64>::LINK_NAMES, ["loop", "t3"]);
    let (q, qd, qdd) = (
        Vector2::new(0.4, -1.1),
        Vector2::new(0.7, 2.0),
        Vector2::new(-0.3, 0.9),
    );
    let scale = plain.inverse_dynamics(&q, &qd, &qdd).norm();
    assert!(scale > 0.1);
    assert!(
        (odd.inverse_dynamics(&q, &qd, &qdd) - plain.inverse_dynamics(&q, &qd, &qdd)).norm()
            <= 1e-14 * scale
    );
    assert!((odd.mass_matrix(&q) - plain.mass_matrix(&q)).norm() <= 1e-15);
    // Generated items named after raw names drop the prefix.
    assert!((odd.cog_pose_loop(&q) - plain.cog_pose_first(&q)).norm() <= 1e-15);
    assert!((odd.point_fn(&q) - plain.point_tip(&q)).norm() <= 1e-15);
}
