//! The benchmark models and their seeded random states, shared by `benches/dynamics.rs`
//! (criterion) and `benches/bench_timing.rs` (the Rust side of
//! `scripts/bench_vs_pinocchio.sh`, which writes the same states for the C++ side).
//!
//! two_link, four_bar and five_bar are the examples' models, number for number and with the
//! same names; panda is the 7-DOF Franka Panda read from `models/panda.urdf` with its fingers
//! locked at 0, as in `examples/panda_tracking.rs` and `tests/spatial_pinocchio.rs`. Gravity:
//! 9.81 m/s², along −y for the planar models and −z for the Panda (two_link's example default
//! is the paper's horizontal plane, `g = 0`; the bench sets `g = 9.81` at run time so that the
//! gravity terms are exercised on both sides).
#![allow(dead_code)]

use cogdyn::closed::ClosedMechanism;
use cogdyn::cog_mechanism;
use cogdyn::nalgebra::{SMatrix, SVector, Vector1, Vector2, Vector3, Vector4};

#[path = "../../tests/shared/mechanisms.rs"]
mod mechanisms;
pub use mechanisms::{FiveBar, FourBar};

cog_mechanism! {
    /// The paper's two-link arm (Fig. 4(a)), as in `examples/two_link.rs`.
    pub struct TwoLink;

    /// Gravity along −y in m/s².
    param g = 0.0;
    gravity: [0.0, -g];

    link link1 { mass: 1.54e-2, inertia: 1.29e-5, cog: [0.05, 0.0], points { elbow: [0.10, 0.0] } }
    link link2 { mass: 1.54e-2, inertia: 1.29e-5, cog: [0.05, 0.0], points { tip: [0.10, 0.0] } }

    joint th1: revolute { parent: ground, child: link1, at: [0.0, 0.0], active }
    joint th2: revolute { parent: link1, child: link2, at: [0.10, 0.0], active }
}

cog_mechanism! {
    /// Franka Emika Panda (example-robot-data's `panda.urdf`, copied to `models/`), fingers
    /// locked at 0: Pinocchio's `buildReducedModel` of the same file. Coordinates
    /// `panda_joint1` … `panda_joint7`, Pinocchio's order.
    pub struct Panda;
    urdf: "models/panda.urdf";
    root: "panda_link0";
    lock: { panda_finger_joint1: 0.0, panda_finger_joint2: 0.0 };
    frames: [panda_hand_tcp];
    /// Gravity along −z in m/s².
    param g = 9.81;
    gravity: [0.0, 0.0, -g];
}

/// Gravity used by every benchmark model (m/s²).
pub const GRAVITY: f64 = 9.81;

/// The gravity vector of the planar models (along −y), as the C++ side sets it.
pub const PLANAR_GRAVITY: [f64; 3] = [0.0, -GRAVITY, 0.0];

/// The gravity vector of the Panda (along −z, the URDF's world frame).
pub const SPATIAL_GRAVITY: [f64; 3] = [0.0, 0.0, -GRAVITY];

/// Pinocchio's joint order for the Panda (the URDF's depth-first order after the lock).
pub const PANDA_JOINTS: [&str; 7] = [
    "panda_joint1",
    "panda_joint2",
    "panda_joint3",
    "panda_joint4",
    "panda_joint5",
    "panda_joint6",
    "panda_joint7",
];

/// The Panda's joint limits (rad) from the URDF, `panda_joint1` … `panda_joint7`.
pub const PANDA_LIMITS: [(f64, f64); 7] = [
    (-2.8973, 2.8973),
    (-1.7628, 1.7628),
    (-2.8973, 2.8973),
    (-3.0718, -0.0698),
    (-2.8973, 2.8973),
    (-0.0175, 3.7525),
    (-2.8973, 2.8973),
];

/// Number of benchmark states per model.
pub const NUM_STATES: usize = 256;

/// Seed of the state generator (fixed: every run and both sides see the same states).
pub const SEED: u64 = 0x00C0_6D14;

/// A small deterministic generator (SplitMix64), so the states do not depend on a crate.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[lo, hi)`.
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        let u = (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * u
    }

    pub fn vector<const N: usize>(&mut self, lo: f64, hi: f64) -> SVector<f64, N> {
        SVector::from_fn(|_, _| self.uniform(lo, hi))
    }
}

/// A state of an open chain (`N` coordinates).
#[derive(Clone, Copy, Debug)]
pub struct TreeState<const N: usize> {
    pub q: SVector<f64, N>,
    pub qd: SVector<f64, N>,
    pub qdd: SVector<f64, N>,
    /// `inverse_dynamics(q, qd, qdd)`: the input of the forward-dynamics benchmarks.
    pub tau: SVector<f64, N>,
}

/// A state of a closed loop: `N` tree coordinates, `D` independent ones, `A` actuators.
#[derive(Clone, Copy, Debug)]
pub struct LoopState<const N: usize, const D: usize, const A: usize> {
    /// Independent coordinates and their rates.
    pub qa: SVector<f64, D>,
    pub qda: SVector<f64, D>,
    pub qdda: SVector<f64, D>,
    /// The closed tree configuration, `θ̇ = E θ̇a`, `θ̈ = E θ̈a + γ`.
    pub q: SVector<f64, N>,
    pub qd: SVector<f64, N>,
    pub qdd: SVector<f64, N>,
    /// `tree_inverse_dynamics(q, qd, qdd)`: the input of the tree forward-dynamics benchmarks.
    pub tau_tree: SVector<f64, N>,
    /// `inverse_dynamics_at(q, qda, qdda)`: the actuator torques of this motion.
    pub tau_act: SVector<f64, A>,
    /// Warm start: the closed configuration one 1 ms step earlier (`qa − qda · 1e-3`), as in
    /// a control loop that re-solves every millisecond.
    pub warm: SVector<f64, N>,
}

/// The Panda under gravity (9.81 m/s² along −z).
pub fn panda() -> Panda {
    Panda { g: GRAVITY }
}

/// The two-link arm under gravity.
pub fn two_link() -> TwoLink {
    TwoLink { g: GRAVITY }
}

pub fn four_bar() -> FourBar {
    let mut m = FourBar::new();
    m.g = GRAVITY;
    m
}

pub fn five_bar() -> FiveBar {
    let mut m = FiveBar::new();
    m.g = GRAVITY;
    m
}

/// The four-bar's open parallelogram assembly at θD = 90°: the cold-start guess.
pub fn four_bar_nominal() -> Vector3<f64> {
    let a = 90f64.to_radians();
    Vector3::new(a, -a, a)
}

/// The five-bar's assembly at θleft = 120°, θright = 60° (tip above the base): the cold-start
/// guess.
pub fn five_bar_nominal() -> Vector4<f64> {
    // Elbows at (−0.075, 0.1299) and (0.175, 0.1299), tip at (0.05, 0.2860): the distal links
    // point at 51.3° and 128.7° from the ground x axis.
    let d = 51.34f64.to_radians();
    Vector4::new(
        120f64.to_radians(),
        d - 120f64.to_radians(),
        60f64.to_radians(),
        (180f64.to_radians() - d) - 60f64.to_radians(),
    )
}

/// Two-link states: angles over the full circle, rates in ±2 rad/s, accelerations ±5 rad/s².
pub fn two_link_states(arm: &TwoLink) -> Vec<TreeState<2>> {
    let mut rng = Rng::new(SEED);
    (0..NUM_STATES)
        .map(|_| {
            let q: Vector2<f64> = rng.vector(-std::f64::consts::PI, std::f64::consts::PI);
            let qd = rng.vector(-2.0, 2.0);
            let qdd = rng.vector(-5.0, 5.0);
            let tau = arm.inverse_dynamics(&q, &qd, &qdd);
            TreeState { q, qd, qdd, tau }
        })
        .collect()
}

/// Panda states: angles uniform within the URDF's joint limits, rates in ±2 rad/s,
/// accelerations ±5 rad/s²; coordinates in Pinocchio's order (checked here, and by the C++
/// side against its model's joint names).
pub fn panda_states(arm: &Panda) -> Vec<TreeState<7>> {
    assert_eq!(
        Panda::<f64>::JOINT_NAMES,
        PANDA_JOINTS,
        "the Panda's coordinates are not in Pinocchio's order"
    );
    let mut rng = Rng::new(SEED ^ 7);
    (0..NUM_STATES)
        .map(|_| {
            let q = SVector::<f64, 7>::from_fn(|k, _| {
                rng.uniform(PANDA_LIMITS[k].0, PANDA_LIMITS[k].1)
            });
            let qd = rng.vector(-2.0, 2.0);
            let qdd = rng.vector(-5.0, 5.0);
            let tau = arm.inverse_dynamics(&q, &qd, &qdd);
            TreeState { q, qd, qdd, tau }
        })
        .collect()
}

/// Closes a loop state for `qa` from the cold-start guess, with its warm start.
macro_rules! loop_state {
    ($m:expr, $nominal:expr, $qa:expr, $qda:expr, $qdda:expr) => {{
        let (m, nominal, qa, qda, qdda) = ($m, $nominal, $qa, $qda, $qdda);
        let q = m
            .assemble(&qa, &nominal)
            .expect("benchmark state assembles")
            .q;
        let warm = m
            .assemble(&(qa - qda * 1e-3), &q)
            .expect("warm start assembles")
            .q;
        let (qd, qdd) = m.joint_motion(&q, &qda, &qdda).expect("regular state");
        LoopState {
            qa,
            qda,
            qdda,
            q,
            qd,
            qdd,
            tau_tree: m.tree_inverse_dynamics(&q, &qd, &qdd),
            tau_act: m
                .inverse_dynamics_at(&q, &qda, &qdda)
                .expect("regular state"),
            warm,
        }
    }};
}

/// Four-bar states: θD in [60°, 120°] (the example's motion), rates ±2 rad/s, ±5 rad/s².
pub fn four_bar_states(m: &FourBar) -> Vec<LoopState<3, 1, 1>> {
    let mut rng = Rng::new(SEED ^ 4);
    (0..NUM_STATES)
        .map(|_| {
            let qa = Vector1::new(rng.uniform(60f64.to_radians(), 120f64.to_radians()));
            let qda = Vector1::new(rng.uniform(-2.0, 2.0));
            let qdda = Vector1::new(rng.uniform(-5.0, 5.0));
            loop_state!(m, four_bar_nominal(), qa, qda, qdda)
        })
        .collect()
}

/// Five-bar states: θleft in 120° ± 15°, θright in 60° ± 15°, rates ±2 rad/s, ±5 rad/s².
pub fn five_bar_states(m: &FiveBar) -> Vec<LoopState<4, 2, 2>> {
    let mut rng = Rng::new(SEED ^ 5);
    (0..NUM_STATES)
        .map(|_| {
            let qa = Vector2::new(
                rng.uniform(105f64.to_radians(), 135f64.to_radians()),
                rng.uniform(45f64.to_radians(), 75f64.to_radians()),
            );
            let qda = rng.vector(-2.0, 2.0);
            let qdda = rng.vector(-5.0, 5.0);
            loop_state!(m, five_bar_nominal(), qa, qda, qdda)
        })
        .collect()
}

/// Row-major entries of a matrix.
pub fn row_major<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> Vec<f64> {
    (0..R)
        .flat_map(|r| (0..C).map(move |c| m[(r, c)]))
        .collect()
}
