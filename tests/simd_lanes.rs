//! Batch evaluation: the generated kernels with SIMD lanes (`cogdyn::simd::F64x4`, four states
//! per call) agree lane by lane with the scalar `f64` calls, for a planar arm, a spatial tree
//! with a prismatic joint and the Panda from its URDF.

use cogdyn::cog_mechanism;
use cogdyn::nalgebra::{SMatrix, SVector, SimdValue};
use cogdyn::simd::F64x4;

/// xorshift64*: reproducible states without extra crates.
struct Rng(u64);

impl Rng {
    /// Uniform in `[-scale, scale)`, entry by entry.
    fn vector<const N: usize>(&mut self, scale: f64) -> SVector<f64, N> {
        SVector::from_fn(|_, _| {
            let mut x = self.0;
            x ^= x >> 12;
            x ^= x << 25;
            x ^= x >> 27;
            self.0 = x;
            let u = (x.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64;
            scale * (2.0 * u - 1.0)
        })
    }
}

cog_mechanism! {
    /// The paper's two-link arm.
    pub struct Arm;
    param g = 9.81;
    gravity: [0.0, -g];
    link link1 { mass: 0.2, inertia: 0.0001, cog: [0.05, 0.0] }
    link link2 { mass: 0.154, inertia: 0.00077, cog: [0.05, 0.0] }
    joint th1: revolute { parent: ground, child: link1, at: [0.0, 0.0], active }
    joint th2: revolute { parent: link1, child: link2, at: [0.1, 0.0], active }
}

cog_mechanism! {
    /// A branched spatial tree with a prismatic joint and a skew axis.
    pub struct Tree3;
    spatial;
    param g = 9.81;
    gravity: [0.0, 0.0, -g];
    link a { mass: 2.0, inertia: [0.02, 0.001, -0.002, 0.03, 0.0015, 0.025], cog: [0.01, 0.02, 0.1] }
    link b { mass: 0.4, inertia: [0.001, 0.002, 0.0015], cog: [0.02, 0.0, 0.0] }
    link c { mass: 0.7, inertia: [0.004, 0.005, 0.006], cog: [0.05, 0.01, -0.02] }
    joint ja: revolute { parent: ground, child: a, axis: [0.0, 0.0, 1.0] }
    joint jb: prismatic { parent: a, child: b, xyz: [0.0, 0.0, 0.3], rpy: [0.1, -0.2, 0.4], axis: [0.0, 0.6, 0.8] }
    joint jc: revolute { parent: a, child: c, xyz: [0.1, 0.0, 0.15], axis: [1.0, 1.0, 0.0] }
}

cog_mechanism! {
    /// Franka Panda, fingers locked.
    pub struct Panda;
    urdf: "models/panda.urdf";
    root: "panda_link0";
    lock: { panda_finger_joint1: 0.0, panda_finger_joint2: 0.0 };
    param g = 9.81;
    gravity: [0.0, 0.0, -g];
}

/// Four random states, and the same states as lanes.
fn lanes<const N: usize>(rng: &mut Rng, scale: f64) -> ([SVector<f64, N>; 4], SVector<F64x4, N>) {
    let s: [SVector<f64, N>; 4] = std::array::from_fn(|_| rng.vector::<N>(scale));
    let v = SVector::<F64x4, N>::from_fn(|i, _| F64x4::from([s[0][i], s[1][i], s[2][i], s[3][i]]));
    (s, v)
}

fn same<const R: usize, const C: usize>(
    lanes: &SMatrix<F64x4, R, C>,
    scalar: [SMatrix<f64, R, C>; 4],
    what: &str,
) {
    for (l, want) in scalar.iter().enumerate() {
        let got = lanes.map(|x| x.extract(l));
        let err = (got - want).amax();
        assert!(
            err <= 1e-12 * want.amax().max(1.0),
            "{what}, lane {l}: error {err:e}"
        );
    }
}

macro_rules! check_lanes {
    ($ty:ident, $n:literal) => {{
        let (m, ml) = ($ty::<f64>::default(), $ty::<F64x4>::default());
        let mut rng = Rng(0xA11CE ^ $n);
        for _ in 0..25 {
            let (q, ql) = lanes::<$n>(&mut rng, 3.0);
            let (qd, qdl) = lanes::<$n>(&mut rng, 2.0);
            let (qdd, qddl) = lanes::<$n>(&mut rng, 5.0);
            let name = stringify!($ty);
            same(
                &ml.inverse_dynamics(&ql, &qdl, &qddl),
                std::array::from_fn(|l| m.inverse_dynamics(&q[l], &qd[l], &qdd[l])),
                &format!("{name} τ"),
            );
            same(
                &ml.mass_matrix(&ql),
                std::array::from_fn(|l| m.mass_matrix(&q[l])),
                &format!("{name} H"),
            );
            same(
                &ml.bias(&ql, &qdl),
                std::array::from_fn(|l| m.bias(&q[l], &qd[l])),
                &format!("{name} B"),
            );
            same(
                &ml.gravity_torques(&ql),
                std::array::from_fn(|l| m.gravity_torques(&q[l])),
                &format!("{name} g"),
            );
            let (h, b) = ml.mass_matrix_and_bias(&ql, &qdl);
            same(
                &h,
                std::array::from_fn(|l| m.mass_matrix(&q[l])),
                &format!("{name} one-pass H"),
            );
            same(
                &b,
                std::array::from_fn(|l| m.bias(&q[l], &qd[l])),
                &format!("{name} one-pass B"),
            );
            let e = SMatrix::<F64x4, 1, 1>::new(
                ml.kinetic_energy(&ql, &qdl) + ml.potential_energy(&ql),
            );
            same(
                &e,
                std::array::from_fn(|l| {
                    SMatrix::<f64, 1, 1>::new(
                        m.kinetic_energy(&q[l], &qd[l]) + m.potential_energy(&q[l]),
                    )
                }),
                &format!("{name} energy"),
            );
        }
    }};
}

#[test]
fn planar_arm_in_lanes() {
    check_lanes!(Arm, 2);
    let (m, ml) = (Arm::<f64>::default(), Arm::<F64x4>::default());
    let mut rng = Rng(3);
    let (q, ql) = lanes::<2>(&mut rng, 3.0);
    same(
        &ml.cog_jacobian(&ql),
        std::array::from_fn(|l| m.cog_jacobian(&q[l])),
        "stacked G",
    );
}

#[test]
fn spatial_tree_in_lanes() {
    check_lanes!(Tree3, 3);
    let (m, ml) = (Tree3::<f64>::default(), Tree3::<F64x4>::default());
    let mut rng = Rng(4);
    let (q, ql) = lanes::<3>(&mut rng, 3.0);
    for (i, gi) in ml.cog_jacobians(&ql).iter().enumerate() {
        same(
            gi,
            std::array::from_fn(|l| m.cog_jacobians(&q[l])[i]),
            "G_i",
        );
    }
}

#[test]
fn panda_in_lanes() {
    check_lanes!(Panda, 7);
}
