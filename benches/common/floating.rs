//! The floating-base benchmark models of `docs/performance.md` (`base: floating;`, Pinocchio's
//! free-flyer conventions: `q = [x, y, z, qx, qy, qz, qw, θ…]`, `v = [v_lin, ω (base frame),
//! θ̇…]`): Solo-12 (`models/solo12.urdf`, 12 joints, `NQ = 19`, `NV = 18`) and the Panda with
//! its fingers locked on a free-flyer (`models/panda.urdf`, `NQ = 14`, `NV = 13`). The C++ side
//! builds the same files with `pinocchio::urdf::buildModel(path, JointModelFreeFlyer(), model)`.
//! Gravity 9.81 m/s² along −z. Release builds only (see `benches/bench_timing.rs`).

use cogdyn::FloatingMechanism;
use cogdyn::cog_mechanism;
use cogdyn::nalgebra::SVector;

use crate::common::{GRAVITY, NUM_STATES, PANDA_JOINTS, PANDA_LIMITS, Rng, SEED};

cog_mechanism! {
    /// Solo-12 (example-robot-data's `solo12.urdf`) on a free-flyer.
    pub struct Solo12;
    urdf: "models/solo12.urdf";
    base: floating;
    /// Gravity along −z in m/s².
    param g = 9.81;
    gravity: [0.0, 0.0, -g];
}

cog_mechanism! {
    /// The Panda (fingers locked at 0) on a free-flyer: `panda_link0` is the floating base.
    pub struct PandaFloating;
    urdf: "models/panda.urdf";
    base: floating;
    lock: { panda_finger_joint1: 0.0, panda_finger_joint2: 0.0 };
    /// Gravity along −z in m/s².
    param g = 9.81;
    gravity: [0.0, 0.0, -g];
}

/// A state of a floating-base robot.
#[derive(Clone, Copy, Debug)]
pub struct FloatingState<const NQ: usize, const NV: usize> {
    /// `[x, y, z, qx, qy, qz, qw, θ…]`, unit quaternion.
    pub q: SVector<f64, NQ>,
    pub v: SVector<f64, NV>,
    pub a: SVector<f64, NV>,
    /// `inverse_dynamics(q, v, a)`: the input of the forward-dynamics benchmarks.
    pub tau: SVector<f64, NV>,
}

pub fn solo12() -> Solo12 {
    Solo12 { g: GRAVITY }
}

pub fn panda_floating() -> PandaFloating {
    PandaFloating { g: GRAVITY }
}

/// Seeded states: base position in ±1 m, a random unit quaternion (a 4-vector uniform in
/// `[−1, 1]⁴`, norm at least 0.1, normalised), joint angles from `joint(k, rng)`; all
/// velocities (base linear and angular, joint rates) in ±2, accelerations in ±5.
fn states<const NQ: usize, const NV: usize>(
    m: &impl FloatingMechanism<f64, NQ, NV>,
    seed: u64,
    joint: impl Fn(usize, &mut Rng) -> f64,
) -> Vec<FloatingState<NQ, NV>> {
    let mut rng = Rng::new(seed);
    (0..NUM_STATES)
        .map(|_| {
            let mut q = SVector::<f64, NQ>::zeros();
            for k in 0..3 {
                q[k] = rng.uniform(-1.0, 1.0);
            }
            let quat = loop {
                let c: [f64; 4] = std::array::from_fn(|_| rng.uniform(-1.0, 1.0));
                let n = c.iter().map(|x| x * x).sum::<f64>().sqrt();
                if n > 0.1 {
                    break c.map(|x| x / n);
                }
            };
            q.fixed_rows_mut::<4>(3).copy_from_slice(&quat);
            for k in 7..NQ {
                q[k] = joint(k - 7, &mut rng);
            }
            let v = rng.vector(-2.0, 2.0);
            let a = rng.vector(-5.0, 5.0);
            let tau = m.inverse_dynamics(&q, &v, &a);
            FloatingState { q, v, a, tau }
        })
        .collect()
}

/// Solo-12 states: joint angles in ±π.
pub fn solo12_states(m: &Solo12) -> Vec<FloatingState<19, 18>> {
    states(m, SEED ^ 12, |_, rng| {
        rng.uniform(-std::f64::consts::PI, std::f64::consts::PI)
    })
}

/// Floating Panda states: joint angles uniform within the URDF's limits.
pub fn panda_floating_states(m: &PandaFloating) -> Vec<FloatingState<14, 13>> {
    assert_eq!(
        PandaFloating::<f64>::JOINT_NAMES,
        PANDA_JOINTS,
        "the floating Panda's joints are not in Pinocchio's order"
    );
    states(m, SEED ^ 13, |k, rng| {
        rng.uniform(PANDA_LIMITS[k].0, PANDA_LIMITS[k].1)
    })
}
