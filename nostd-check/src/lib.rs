//! A `#![no_std]` user of cogdyn, built in CI: `cargo build -p nostd-check`.
//!
//! It defines a tree (the paper's two-link arm), an implicitly closed loop (a five-bar) and a
//! floating base (a one-legged hopper) with [`cog_mechanism!`] and exposes `f32` entry points,
//! the scalar of a microcontroller, for inverse dynamics, forward dynamics, a rigid contact and
//! one integrator step of each. The crate is a library,
//! so it needs no `#[panic_handler]`; cogdyn is used without its `std` feature, so nalgebra
//! computes `sin`, `cos` and `sqrt` with `libm`.
//!
//! If the generated code or the runtime named anything from `std` (or `alloc`), this crate
//! would not compile: neither is in scope here.
#![no_std]

use core::f32::consts::FRAC_PI_3;

use cogdyn::closed::ClosedMechanism;
use cogdyn::floating::{self, FloatingState};
use cogdyn::integrate::{State, rk4_step, semi_implicit_euler_step};
use cogdyn::nalgebra::{SVector, Vector2, Vector4};
use cogdyn::{DynamicsError, Mechanism, cog_mechanism};

cog_mechanism! {
    /// The paper's two-link arm (Fig. 4(a)) under gravity.
    pub struct TwoLink;

    /// Gravity along −y in m/s².
    param g = 9.81;
    gravity: [0.0, -g];

    link link1 { mass: 1.54e-2, inertia: 1.29e-5, cog: [0.05, 0.0] }
    link link2 { mass: 1.54e-2, inertia: 1.29e-5, cog: [0.05, 0.0], points { tip: [0.10, 0.0] } }

    joint th1: revolute { parent: ground, child: link1, at: [0.0, 0.0], active }
    joint th2: revolute { parent: link1, child: link2, at: [0.10, 0.0], active }
}

cog_mechanism! {
    /// A five-bar: ground pivots (0, 0) and (0.10, 0), proximal links 0.15 m driven at the
    /// ground, distal links 0.20 m meeting at the end effector (the cut loop joint `e`).
    pub struct FiveBar;

    /// Gravity along −y in m/s².
    param g = 9.81;
    gravity: [0.0, -g];

    link proximal_l { mass: 0.2, inertia: 0.2 * 0.15 * 0.15 / 12.0, cog: [0.075, 0.0] }
    link distal_l   { mass: 0.2, inertia: 0.2 * 0.20 * 0.20 / 12.0, cog: [0.10, 0.0] }
    link proximal_r { mass: 0.2, inertia: 0.2 * 0.15 * 0.15 / 12.0, cog: [0.075, 0.0] }
    link distal_r   { mass: 0.2, inertia: 0.2 * 0.20 * 0.20 / 12.0, cog: [0.10, 0.0] }

    joint a_l: revolute { parent: ground, child: proximal_l, at: [0.0, 0.0], active }
    joint b_l: revolute { parent: proximal_l, child: distal_l, at: [0.15, 0.0] }
    joint a_r: revolute { parent: ground, child: proximal_r, at: [0.10, 0.0], active }
    joint b_r: revolute { parent: proximal_r, child: distal_r, at: [0.15, 0.0] }

    loop e: revolute { parent: distal_l, child: distal_r, at: [0.20, 0.0], child_at: [0.20, 0.0] }
}

cog_mechanism! {
    /// A floating body with one leg: a free-flyer base (`NQ = 8`, `NV = 7`) and a foot frame.
    pub struct Hopper;

    spatial;
    gravity: [0.0, 0.0, -9.81];

    link body { mass: 2.0, inertia: [0.02, 0.03, 0.025], cog: [0.0, 0.0, 0.05] }
    link leg { mass: 0.3, inertia: [0.002, 0.002, 0.0005], cog: [0.0, 0.0, -0.1] }
    joint base: free { child: body }
    joint hip: revolute { parent: body, child: leg, axis: [0.0, 1.0, 0.0] }
    frame foot { link: leg, xyz: [0.0, 0.0, -0.2] }
}

/// One semi-implicit Euler step of the hopper on the manifold (`q ⊕ h v`), hip torque held.
///
/// # Errors
/// Any error of forward dynamics (`NotUnitQuaternion` for a bad start configuration).
pub fn hopper_step(
    hopper: &Hopper<f32>,
    state: &FloatingState<f32, 8, 7>,
    hip_torque: f32,
    dt: f32,
) -> Result<FloatingState<f32, 8, 7>, DynamicsError> {
    let mut tau = SVector::<f32, 7>::zeros();
    tau[6] = hip_torque;
    floating::semi_implicit_euler_step(hopper, |_, _, _| tau, state, dt)
}

/// `(v̇, λ)` of the hopper standing on its foot (a rigid point contact: the ground force `λ`).
///
/// # Errors
/// As [`floating::contact_dynamics`].
pub fn hopper_on_its_foot(
    hopper: &Hopper<f32>,
    q: &SVector<f32, 8>,
    v: &SVector<f32, 7>,
    hip_torque: f32,
) -> Result<(SVector<f32, 7>, SVector<f32, 3>), DynamicsError> {
    let (h, b) = hopper.mass_matrix_and_bias(q, v);
    let j = hopper
        .frame_jacobian_foot(q)
        .fixed_rows::<3>(0)
        .into_owned();
    let gamma = hopper
        .frame_acceleration_bias_foot(q, v)
        .fixed_rows::<3>(0)
        .into_owned();
    let mut tau = SVector::<f32, 7>::zeros();
    tau[6] = hip_torque;
    floating::contact_dynamics(&h, &(tau - b), &j, &gamma)
}

/// The two-link arm in `f32` with gravity 9.81 m/s².
pub fn two_link() -> TwoLink<f32> {
    TwoLink::default()
}

/// Inverse dynamics of the arm: joint torques for `(θ, θ̇, θ̈)`.
pub fn two_link_inverse_dynamics(
    arm: &TwoLink<f32>,
    q: [f32; 2],
    qd: [f32; 2],
    qdd: [f32; 2],
) -> [f32; 2] {
    arm.inverse_dynamics(&q.into(), &qd.into(), &qdd.into())
        .into()
}

/// Forward dynamics of the arm: `θ̈` for the torques `tau`, with the typed error for NaN or
/// infinite inputs.
///
/// # Errors
/// `NonFinite` for a NaN or infinite input; `NotPositiveDefinite` from the solve.
pub fn two_link_forward_dynamics(
    arm: &TwoLink<f32>,
    q: [f32; 2],
    qd: [f32; 2],
    tau: [f32; 2],
) -> Result<[f32; 2], DynamicsError> {
    Mechanism::forward_dynamics_checked(arm, &q.into(), &qd.into(), &tau.into()).map(Into::into)
}

/// One classic Runge–Kutta step of `dt` with the torques `tau` held constant.
///
/// # Errors
/// Any error of forward dynamics.
pub fn two_link_step(
    arm: &TwoLink<f32>,
    state: &State<f32, 2>,
    tau: [f32; 2],
    dt: f32,
) -> Result<State<f32, 2>, DynamicsError> {
    let tau = Vector2::from(tau);
    rk4_step(arm, |_, _, _| tau, state, dt)
}

/// The five-bar in `f32`, in the assembly mode with the elbows outward and the end effector
/// above the base (`θa = (120°, 60°)`, end effector at (0.05, 0.286) m).
pub fn five_bar() -> FiveBar<f32> {
    let mut linkage = FiveBar::default();
    // (a_l, b_l, a_r, b_r): the distal links at ±51.3° from the horizontal.
    let (a_l, a_r, b) = (2.0 * FRAC_PI_3, FRAC_PI_3, 1.198_73);
    linkage.assembly_mode = Vector4::new(a_l, -b, a_r, b);
    linkage
}

/// Actuator torques `(τ_l, τ_r)` of the five-bar for the motion `(θa, θ̇a, θ̈a)` of the two
/// driven joints: closes the loop (in the assembly mode) and runs the closed-loop inverse
/// dynamics.
///
/// # Errors
/// `LoopNotClosed` outside the workspace, `SingularConstraint` at a dead centre, `NonFinite`.
pub fn five_bar_inverse_dynamics(
    linkage: &FiveBar<f32>,
    qa: [f32; 2],
    qda: [f32; 2],
    qdda: [f32; 2],
) -> Result<[f32; 2], DynamicsError> {
    let asm = linkage.solve(&qa.into())?;
    linkage
        .inverse_dynamics_at(&asm.q, &qda.into(), &qdda.into())
        .map(Into::into)
}

/// Forward dynamics of the five-bar in its independent coordinates (the driven joints, so
/// the generalized forces are the actuator torques).
///
/// # Errors
/// As [`five_bar_inverse_dynamics`], and `NotPositiveDefinite`.
pub fn five_bar_forward_dynamics(
    linkage: &FiveBar<f32>,
    qa: [f32; 2],
    qda: [f32; 2],
    tau: [f32; 2],
) -> Result<[f32; 2], DynamicsError> {
    Mechanism::forward_dynamics_checked(linkage, &qa.into(), &qda.into(), &tau.into())
        .map(Into::into)
}

/// One semi-implicit Euler step of the five-bar in its independent coordinates (the passive
/// joints are re-solved from the loop at every evaluation), torques held constant.
///
/// # Errors
/// Any error of forward dynamics.
pub fn five_bar_step(
    linkage: &FiveBar<f32>,
    state: &State<f32, 2>,
    tau: [f32; 2],
    dt: f32,
) -> Result<State<f32, 2>, DynamicsError> {
    let tau = Vector2::from(tau);
    semi_implicit_euler_step(linkage, |_, _, _| tau, state, dt)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tree_entry_points_agree() {
        let arm = two_link();
        let (q, qd, qdd) = ([0.3, 0.5], [1.0, -2.0], [0.1, 0.2]);
        let tau = two_link_inverse_dynamics(&arm, q, qd, qdd);
        let back = two_link_forward_dynamics(&arm, q, qd, tau).unwrap();
        assert!((back[0] - qdd[0]).abs() < 1e-3 && (back[1] - qdd[1]).abs() < 1e-3);
        assert!(two_link_forward_dynamics(&arm, [f32::NAN, 0.0], qd, tau).is_err());
        // One step of 1 ms against two of 0.5 ms: RK4's local error is O(h⁵).
        let start = State::new(0.0, q.into(), qd.into());
        let one = two_link_step(&arm, &start, tau, 1e-3).unwrap();
        let half = two_link_step(&arm, &start, tau, 5e-4).unwrap();
        let two = two_link_step(&arm, &half, tau, 5e-4).unwrap();
        assert!((one.q - two.q).amax() < 1e-5 && (one.qd - two.qd).amax() < 1e-5);
        assert!((one.qd - start.qd).amax() > 1e-5, "the step moves");
    }

    #[test]
    fn floating_entry_points() {
        let hopper = Hopper::<f32>::default();
        let q = floating::neutral::<f32, 8>();
        let v = SVector::<f32, 7>::zeros();
        // On its foot, straight below the COG of the whole: the ground carries the weight.
        let (a, lambda) = hopper_on_its_foot(&hopper, &q, &v, 0.0).unwrap();
        assert!((lambda[2] - 2.3 * 9.81).abs() < 1e-3 && a.amax() < 1e-3);
        // In the air it falls at g.
        let next = hopper_step(&hopper, &FloatingState::new(0.0, q, v), 0.0, 1e-2).unwrap();
        assert!((next.v[2] + 9.81e-2).abs() < 1e-4);
    }

    #[test]
    fn closed_loop_entry_points_agree() {
        let linkage = five_bar();
        let (qa, qda, qdda) = ([2.0, 1.1], [0.5, -0.3], [1.0, 2.0]);
        let tau = five_bar_inverse_dynamics(&linkage, qa, qda, qdda).unwrap();
        let back = five_bar_forward_dynamics(&linkage, qa, qda, tau).unwrap();
        assert!((back[0] - qdda[0]).abs() < 1e-2 && (back[1] - qdda[1]).abs() < 1e-2);
        let start = State::new(0.0, qa.into(), qda.into());
        let next = five_bar_step(&linkage, &start, tau, 1e-3).unwrap();
        assert!((next.qd - start.qd - Vector2::from(qdda) * 1e-3).amax() < 1e-4);
    }
}
