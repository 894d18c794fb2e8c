//! A branched hand like the paper's Fig. 3(b): a wrist, a palm and two two-joint fingers that
//! hold an object between their tips. Prints the zero blocks of the stacked COG Jacobian `G`
//! (the fingers are independent branches) and the joint torques that hold the object,
//! `τ = g(θ) + Σ_f J_fᵀ w_f` (eq. 19 with `θ̇ = θ̈ = 0`).
//!
//! ```text
//! cargo run --example two_finger_hand
//! ```

use cogdyn::cog_mechanism;
use cogdyn::nalgebra::{SVector, Vector6};

cog_mechanism! {
    /// Wrist (about z), palm, and fingers `a` (at +y) and `b` (at −y) that curl towards each
    /// other about their x axes. Lengths in m, masses in kg.
    pub struct Hand;
    spatial;
    /// Gravity along −z in m/s².
    param g = 9.81;
    gravity: [0.0, 0.0, -g];

    link palm { mass: 0.40, inertia: [4.0e-4, 3.0e-4, 5.0e-4], cog: [0.0, 0.0, 0.04] }
    link a1 { mass: 0.05, inertia: [2.0e-5, 2.0e-5, 4.0e-6], cog: [0.0, 0.0, 0.025] }
    link a2 { mass: 0.04, inertia: [1.5e-5, 1.5e-5, 3.0e-6], cog: [0.0, 0.0, 0.02] }
    link b1 { mass: 0.05, inertia: [2.0e-5, 2.0e-5, 4.0e-6], cog: [0.0, 0.0, 0.025] }
    link b2 { mass: 0.04, inertia: [1.5e-5, 1.5e-5, 3.0e-6], cog: [0.0, 0.0, 0.02] }

    joint wrist: revolute { parent: ground, child: palm, axis: [0.0, 0.0, 1.0] }
    joint a_base: revolute { parent: palm, child: a1, xyz: [0.0, 0.04, 0.08], axis: [1.0, 0.0, 0.0] }
    joint a_tip: revolute { parent: a1, child: a2, xyz: [0.0, 0.0, 0.05], axis: [1.0, 0.0, 0.0] }
    joint b_base: revolute { parent: palm, child: b1, xyz: [0.0, -0.04, 0.08], rpy: [0.0, 0.0, PI], axis: [1.0, 0.0, 0.0] }
    joint b_tip: revolute { parent: b1, child: b2, xyz: [0.0, 0.0, 0.05], axis: [1.0, 0.0, 0.0] }

    frame tip_a { link: a2, xyz: [0.0, 0.0, 0.04] }
    frame tip_b { link: b2, xyz: [0.0, 0.0, 0.04] }
}

fn main() {
    let hand = Hand::new();
    let joints = Hand::<f64>::JOINT_NAMES;
    let links = Hand::<f64>::LINK_NAMES;

    // Fingers curled towards each other (joint a: positive about +x bends towards −y; finger b
    // is turned by π about z, so the same signs bend it towards +y).
    let q = SVector::<f64, 5>::from_column_slice(&[0.2, 0.5, 0.6, 0.5, 0.6]);
    let g = hand.cog_jacobians(&q);

    println!(
        "Stacked COG Jacobian G ({} × {}), one 6-row block per link:",
        6 * links.len(),
        joints.len()
    );
    print!("{:>8} ", "");
    for j in joints {
        print!("{j:>8} ");
    }
    println!();
    let mut zero_blocks = 0;
    for (i, link) in links.iter().enumerate() {
        print!("{link:>8} ");
        for k in 0..joints.len() {
            let block = g[i].column(k).amax();
            let structural = Hand::<f64>::COG_JACOBIAN_STRUCTURE[i][k];
            assert_eq!(structural, block != 0.0, "structure of G_{i}, column {k}");
            if structural {
                print!("{:>8} ", "■");
            } else {
                print!("{:>8} ", "0");
                zero_blocks += 1;
            }
        }
        println!();
    }
    println!(
        "{zero_blocks} zero blocks (6 × 1 each): finger a's links do not move with finger b's joints and vice versa."
    );

    // Holding an object of mass m_o between the tips: each tip pushes on the object with the
    // squeeze force along the line between the tips and carries half its weight.
    let (pa, pb) = (hand.frame_position_tip_a(&q), hand.frame_position_tip_b(&q));
    let u = (pb - pa).normalize();
    let (squeeze, m_o) = (2.0, 0.1);
    let lift = cogdyn::nalgebra::Vector3::new(0.0, 0.0, 0.5 * m_o * hand.g);
    let force_a = u * squeeze + lift;
    let force_b = -u * squeeze + lift;
    // The wrenches the hand exerts on the environment (the object), at each tip.
    let wrenches = [
        Vector6::new(force_a.x, force_a.y, force_a.z, 0.0, 0.0, 0.0),
        Vector6::new(force_b.x, force_b.y, force_b.z, 0.0, 0.0, 0.0),
    ];
    let zero = SVector::<f64, 5>::zeros();
    let tau = hand.inverse_dynamics_with_wrenches(&q, &zero, &zero, &wrenches);
    let hold_only = hand.gravity_torques(&q);
    println!();
    println!(
        "tips {:.1} mm apart; holding a {m_o} kg object with a {squeeze} N squeeze:",
        1e3 * (pb - pa).norm()
    );
    for (k, j) in joints.iter().enumerate() {
        println!(
            "  {j:>7}: τ = {:+.5} N m  (own weight only: {:+.5} N m)",
            tau[k], hold_only[k]
        );
    }
    let ja = hand.frame_jacobian_tip_a(&q);
    let jb = hand.frame_jacobian_tip_b(&q);
    let check = hold_only + ja.transpose() * wrenches[0] + jb.transpose() * wrenches[1];
    assert!((tau - check).amax() < 1e-12, "τ = g + Σ Jᵀ w");
}
