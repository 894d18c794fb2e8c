//! URDF import options on real files: `actuated` and `lock` against the full model's
//! sub-matrices, `tip` keeping one chain, and the physics checks of `spatial_common` on the
//! imports.

mod spatial_common;

use cogdyn::cog_mechanism;
use cogdyn::nalgebra::{SMatrix, SVector};
use spatial_common::{Rng, assert_close, spatial_checks};

cog_mechanism! {
    pub struct Ur5;
    urdf: "models/ur5_robot.urdf";
    frames: [tool0, forearm_link];
}

cog_mechanism! {
    /// Three coordinates; the other joints locked at fixed angles.
    pub struct Ur5Three;
    urdf: "models/ur5_robot.urdf";
    actuated: [shoulder_pan_joint, elbow_joint, wrist_2_joint];
    lock: { shoulder_lift_joint: 0.3, wrist_1_joint: -0.5, wrist_3_joint: 1.0 };
    frames: [tool0];
}

cog_mechanism! {
    /// The Panda arm up to its flange: the hand and fingers are dropped.
    pub struct PandaArm;
    urdf: "models/panda.urdf";
    root: "panda_link0";
    tip: "panda_link8";
}

#[test]
fn locked_joints_give_the_full_model_restricted() {
    let (full, three) = (Ur5::new(), Ur5Three::new());
    let act = [0, 2, 4];
    let locked = [(1, 0.3), (3, -0.5), (5, 1.0)];
    let mut rng = Rng(11);
    for _ in 0..6 {
        let q3: SVector<f64, 3> = rng.vector(2.0);
        let qd3: SVector<f64, 3> = rng.vector(2.0);
        let qdd3: SVector<f64, 3> = rng.vector(2.0);
        let mut q = SVector::<f64, 6>::zeros();
        let (mut qd, mut qdd) = (SVector::<f64, 6>::zeros(), SVector::<f64, 6>::zeros());
        for (k, &j) in act.iter().enumerate() {
            q[j] = q3[k];
            qd[j] = qd3[k];
            qdd[j] = qdd3[k];
        }
        for (j, v) in locked {
            q[j] = v;
        }
        let h = full.mass_matrix(&q);
        let sub = SMatrix::<f64, 3, 3>::from_fn(|r, c| h[(act[r], act[c])]);
        assert_close(&three.mass_matrix(&q3), &sub, 1e-12, "H restricted");
        let tau = full.inverse_dynamics(&q, &qd, &qdd);
        let tau3 = SVector::<f64, 3>::from_fn(|r, _| tau[act[r]]);
        assert_close(
            &three.inverse_dynamics(&q3, &qd3, &qdd3),
            &tau3,
            1e-12,
            "τ restricted",
        );
        let j = full.frame_jacobian_tool0(&q);
        let j3 = SMatrix::<f64, 6, 3>::from_fn(|r, c| j[(r, act[c])]);
        assert_close(&three.frame_jacobian_tool0(&q3), &j3, 1e-12, "J restricted");
    }
    assert_eq!(
        Ur5Three::<f64>::JOINT_NAMES,
        ["shoulder_pan_joint", "elbow_joint", "wrist_2_joint"]
    );
}

#[test]
fn tip_keeps_one_chain_and_names_its_frame() {
    assert_eq!(PandaArm::<f64>::DOF, 7);
    assert_eq!(PandaArm::<f64>::FRAME_NAMES, ["panda_link8"]);
    // Without the hand, the flange carries no mass: the last body is link 7 alone.
    assert_eq!(PandaArm::<f64>::LINK_NAMES[6], "panda_link7");
}

#[test]
fn ur5_independent_checks() {
    spatial_checks!(
        Ur5::new(),
        6,
        2,
        [
            (
                frame_position_tool0,
                frame_rotation_tool0,
                frame_jacobian_tool0,
                frame_acceleration_bias_tool0
            ),
            (
                frame_position_forearm_link,
                frame_rotation_forearm_link,
                frame_jacobian_forearm_link,
                frame_acceleration_bias_forearm_link
            )
        ],
        5
    );
}

#[test]
fn panda_arm_independent_checks() {
    spatial_checks!(
        PandaArm::new(),
        7,
        1,
        [(
            frame_position_panda_link8,
            frame_rotation_panda_link8,
            frame_jacobian_panda_link8,
            frame_acceleration_bias_panda_link8
        )],
        9
    );
}

#[test]
fn f32_build_of_a_urdf_import() {
    let (m64, m32) = (PandaArm::new(), PandaArm::<f32>::default());
    let mut rng = Rng(21);
    for _ in 0..4 {
        let q: SVector<f64, 7> = rng.vector(2.0);
        let qd: SVector<f64, 7> = rng.vector(2.0);
        let qdd: SVector<f64, 7> = rng.vector(2.0);
        let t64 = m64.inverse_dynamics(&q, &qd, &qdd);
        let t32 = m32.inverse_dynamics(&q.cast(), &qd.cast(), &qdd.cast());
        assert_close(&t32.cast::<f64>(), &t64, 1e-5, "f32 τ");
        let h32 = m32.mass_matrix(&q.cast());
        assert_close(&h32.cast::<f64>(), &m64.mass_matrix(&q), 1e-5, "f32 H");
    }
}
