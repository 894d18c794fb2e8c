//! Generated closed-loop dynamics (implicit closure: cut tree + run-time loop solve; explicit
//! closure: `follows`) against Lagrange multipliers in absolute coordinates
//! (`tests/common/absolute.rs`, Haug's method: a different formulation and a different solver),
//! on issue 3's mechanisms: the four-bar driven at D, the redundant four-bar (A and D), the
//! slider-crank, the five-bar, and a Watt six-bar (two independent loops), each along its quintic
//! motion at the 101 sample times t = 0, 0.01, …, 1.
//!
//! Tolerances:
//! - actuator torques (the weighted minimum-norm ones when redundant) and loop-joint reactions:
//!   1e-9 relative to the largest magnitude of the column over the motion;
//! - tree joint positions (mod 2π), rates and accelerations: 1e-10 (floor 1; the loop solve
//!   stops at max |Φ| ≤ 2.2e-13 m, which leaves the passive angles ~1e-12 rad off);
//! - reduced `H`, `B` and COG Jacobians of the closed mechanism: 1e-10; energies: 1e-12;
//! - forward(inverse(θ̈a)) = θ̈a: 1e-10; inverse(forward(τ)) = the minimum-norm part of τ: 1e-10;
//! - power balance τ·θ̇ = dE/dt with the generated energies (4th-order central difference,
//!   h = 5e-4 s): 1e-8 of the peak power;
//! - explicit (`follows`) vs implicit parallelogram: τ, H, B, E to 1e-10; the explicit τ vs the
//!   closed form (2I + 1.5mL²)θ̈ + 2mgL cos θ to 1e-13;
//! - 10 s free simulation of the four-bar (RK4, 1 ms, through `Mechanism`): loop residual ≤ 1e-12,
//!   energy drift ≤ 1e-8 of `2mgL`, the angle within 1e-9 rad of RK4 on the closed-form
//!   parallelogram equation.

mod common;

use cogdyn::closed::ClosedMechanism;
use cogdyn::integrate::{State, rk4};
use cogdyn::nalgebra::{SMatrix, SVector, Vector1, Vector2};
use cogdyn::{DynamicsError, Mechanism, cog_mechanism};
use common::absolute::{JointId, Sample};
use common::checks::*;
use common::mechanisms::*;
use common::model::{RefJoint, RefLoopJoint, perp};
use common::profile::{example_times, quintic_all};
use nalgebra::DVector;
use std::f64::consts::PI;

#[path = "shared/mechanisms.rs"]
mod mechanisms;
use mechanisms::{FiveBar, FourBar};

// ---------------------------------------------------------------------------------------------
// The mechanisms, written from issue 3's text (numbers as in tests/common/mechanisms.rs).

cog_mechanism! {
    /// Fig. 4(c): the four-bar with both ground joints driven.
    pub struct RedundantFourBar;
    param g = 9.81;
    gravity: [0.0, -g];
    link crank   { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    link coupler { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    link rocker  { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    joint A: revolute { parent: ground, child: crank, at: [0.0, 0.0], active }
    joint B: revolute { parent: crank, child: coupler, at: [0.20, 0.0] }
    joint D: revolute { parent: ground, child: rocker, at: [0.20, 0.0], active }
    loop C: revolute { parent: coupler, child: rocker, at: [0.20, 0.0], child_at: [0.20, 0.0] }
}

cog_mechanism! {
    /// The four-bar's open parallelogram in closed form (explicit closure, the paper's
    /// "θ1 = θ1(θ3)"): the crank stays parallel to the rocker, the coupler to the ground.
    pub struct Parallelogram;
    param g = 9.81;
    gravity: [0.0, -g];
    link crank   { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    link coupler { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    link rocker  { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    joint A: revolute { parent: ground, child: crank, at: [0.0, 0.0], follows: D }
    joint B: revolute { parent: crank, child: coupler, at: [0.20, 0.0], follows: -D }
    joint D: revolute { parent: ground, child: rocker, at: [0.20, 0.0], active }
    loop C: revolute { parent: coupler, child: rocker, at: [0.20, 0.0], child_at: [0.20, 0.0] }
}

cog_mechanism! {
    /// Crank OA 0.05 m, rod AB 0.20 m, slider B on the line y = `offset` (the issue's: 0).
    pub struct SliderCrank;
    param g = 9.81;
    param offset = 0.0;
    gravity: [0.0, -g];
    link crank  { mass: 0.5, inertia: 1e-4, cog: [0.025, 0.0] }
    link rod    { mass: 1.0, inertia: 4e-3, cog: [0.10, 0.0] }
    link slider { mass: 2.0, inertia: 1e-3, cog: [0.0, 0.0] }
    joint crank: revolute { parent: ground, child: crank, at: [0.0, 0.0], active }
    joint A: revolute { parent: crank, child: rod, at: [0.05, 0.0] }
    joint slide: prismatic { parent: ground, child: slider, at: [0.0, offset], axis: [1.0, 0.0] }
    loop B: revolute { parent: rod, child: slider, at: [0.20, 0.0] }
}

cog_mechanism! {
    /// The slider-crank cut at the slide instead: a prismatic loop joint, its points off the
    /// pin (the pin runs along y = 0.03).
    pub struct SliderCrankCutAtSlide;
    param g = 9.81;
    gravity: [0.0, -g];
    link crank  { mass: 0.5, inertia: 1e-4, cog: [0.025, 0.0] }
    link rod    { mass: 1.0, inertia: 4e-3, cog: [0.10, 0.0] }
    link slider { mass: 2.0, inertia: 1e-3, cog: [0.0, 0.0] }
    joint crank: revolute { parent: ground, child: crank, at: [0.0, 0.0], active }
    joint A: revolute { parent: crank, child: rod, at: [0.05, 0.0] }
    joint B: revolute { parent: rod, child: slider, at: [0.20, 0.0] }
    loop slide: prismatic {
        parent: ground, child: slider, at: [0.1, 0.01], child_at: [0.03, -0.02], axis: [1.0, 0.0]
    }
}

cog_mechanism! {
    /// `common::mechanisms::watt_six_bar`: two four-bar loops in series sharing the ternary
    /// rocker O2–C–E.
    pub struct WattSixBar;
    param g = 9.81;
    gravity: [0.0, -g];
    link crank    { mass: 0.3, inertia: 0.3 * 0.10 * 0.10 / 12.0, cog: [0.05, 0.0] }
    link coupler  { mass: 0.5, inertia: 0.5 * 0.35 * 0.35 / 12.0, cog: [0.175, 0.0] }
    link rocker   { mass: 0.6, inertia: 4e-3, cog: [0.12, 0.05] }
    link coupler2 { mass: 0.4, inertia: 0.4 * 0.30 * 0.30 / 12.0, cog: [0.15, 0.0] }
    link rocker2  { mass: 0.3, inertia: 0.3 * 0.20 * 0.20 / 12.0, cog: [0.10, 0.0] }
    joint O1: revolute { parent: ground, child: crank, at: [0.0, 0.0], active }
    joint B: revolute { parent: crank, child: coupler, at: [0.10, 0.0] }
    joint O2: revolute { parent: ground, child: rocker, at: [0.30, 0.0] }
    joint E: revolute { parent: rocker, child: coupler2, at: [0.10, 0.15] }
    joint O3: revolute { parent: ground, child: rocker2, at: [0.45, 0.35] }
    loop C: revolute { parent: coupler, child: rocker, at: [0.35, 0.0], child_at: [0.25, 0.0] }
    loop F: revolute { parent: coupler2, child: rocker2, at: [0.30, 0.0], child_at: [0.20, 0.0] }
}

cog_mechanism! {
    /// The four-bar with no actuator: its coordinate is the rocker angle at D (`independent`).
    pub struct PassiveFourBar;
    param g = 9.81;
    gravity: [0.0, -g];
    link crank   { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    link coupler { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    link rocker  { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    joint A: revolute { parent: ground, child: crank, at: [0.0, 0.0] }
    joint B: revolute { parent: crank, child: coupler, at: [0.20, 0.0] }
    joint D: revolute { parent: ground, child: rocker, at: [0.20, 0.0], independent }
    loop C: revolute { parent: coupler, child: rocker, at: [0.20, 0.0], child_at: [0.20, 0.0] }
}

cog_mechanism! {
    /// The four-bar in the crank angle A, driven at D: coordinate and actuator apart.
    pub struct CrankCoordinateFourBar;
    param g = 9.81;
    gravity: [0.0, -g];
    link crank   { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    link coupler { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    link rocker  { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    joint A: revolute { parent: ground, child: crank, at: [0.0, 0.0], independent }
    joint B: revolute { parent: crank, child: coupler, at: [0.20, 0.0] }
    joint D: revolute { parent: ground, child: rocker, at: [0.20, 0.0], active }
    loop C: revolute { parent: coupler, child: rocker, at: [0.20, 0.0], child_at: [0.20, 0.0] }
}

cog_mechanism! {
    /// The five-bar driven at the left pivot only (underactuated), in both pivot angles.
    pub struct UnderactuatedFiveBar;
    param g = 9.81;
    gravity: [0.0, -g];
    link lprox { mass: 0.2, inertia: 0.2 * 0.15 * 0.15 / 12.0, cog: [0.075, 0.0] }
    link ldist { mass: 0.2, inertia: 0.2 * 0.20 * 0.20 / 12.0, cog: [0.10, 0.0] }
    link rprox { mass: 0.2, inertia: 0.2 * 0.15 * 0.15 / 12.0, cog: [0.075, 0.0] }
    link rdist { mass: 0.2, inertia: 0.2 * 0.20 * 0.20 / 12.0, cog: [0.10, 0.0] }
    joint left: revolute { parent: ground, child: lprox, at: [0.0, 0.0], active, independent }
    joint lelbow: revolute { parent: lprox, child: ldist, at: [0.15, 0.0] }
    joint right: revolute { parent: ground, child: rprox, at: [0.10, 0.0], independent }
    joint relbow: revolute { parent: rprox, child: rdist, at: [0.15, 0.0] }
    loop tip: revolute { parent: ldist, child: rdist, at: [0.20, 0.0], child_at: [0.20, 0.0] }
}

cog_mechanism! {
    /// The passive four-bar with a point `s` at the coupler's midpoint, for a spring.
    pub struct SpringFourBar;
    param g = 9.81;
    gravity: [0.0, -g];
    link crank   { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    link coupler { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0], points { s: [0.10, 0.0] } }
    link rocker  { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    joint A: revolute { parent: ground, child: crank, at: [0.0, 0.0] }
    joint B: revolute { parent: crank, child: coupler, at: [0.20, 0.0] }
    joint D: revolute { parent: ground, child: rocker, at: [0.20, 0.0], independent }
    loop C: revolute { parent: coupler, child: rocker, at: [0.20, 0.0], child_at: [0.20, 0.0] }
}

cog_mechanism! {
    /// The four-bar with its loop joint written on named points (`at: end`).
    pub struct NamedPointFourBar;
    param g = 9.81;
    gravity: [0.0, -g];
    link crank   { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    link coupler { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0], points { c_end: [0.20, 0.0] } }
    link rocker  { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0], points { r_end: [0.20, 0.0] } }
    joint A: revolute { parent: ground, child: crank, at: [0.0, 0.0] }
    joint B: revolute { parent: crank, child: coupler, at: [0.20, 0.0] }
    joint D: revolute { parent: ground, child: rocker, at: [0.20, 0.0], active }
    loop C: revolute { parent: coupler, child: rocker, at: c_end, child_at: r_end }
}

cog_mechanism! {
    /// The five-bar in both pivot angles, driven at the left elbow only (a dependent joint):
    /// `S` has no zero entry, and one actuator still cannot produce a general motion.
    pub struct ElbowDrivenFiveBar;
    param g = 9.81;
    gravity: [0.0, -g];
    link lprox { mass: 0.2, inertia: 0.2 * 0.15 * 0.15 / 12.0, cog: [0.075, 0.0] }
    link ldist { mass: 0.2, inertia: 0.2 * 0.20 * 0.20 / 12.0, cog: [0.10, 0.0] }
    link rprox { mass: 0.2, inertia: 0.2 * 0.15 * 0.15 / 12.0, cog: [0.075, 0.0] }
    link rdist { mass: 0.2, inertia: 0.2 * 0.20 * 0.20 / 12.0, cog: [0.10, 0.0] }
    joint left: revolute { parent: ground, child: lprox, at: [0.0, 0.0], independent }
    joint lelbow: revolute { parent: lprox, child: ldist, at: [0.15, 0.0], active }
    joint right: revolute { parent: ground, child: rprox, at: [0.10, 0.0], independent }
    joint relbow: revolute { parent: rprox, child: rdist, at: [0.15, 0.0] }
    loop tip: revolute { parent: ldist, child: rdist, at: [0.20, 0.0], child_at: [0.20, 0.0] }
}

// ---------------------------------------------------------------------------------------------
// The generated closed-loop types share `cogdyn::closed::ClosedMechanism`; this adds the one
// inherent method whose array length (the link count) a trait cannot carry, so that the checks
// are written once. `N` tree coordinates (= links here), `D` independent coordinates, `A`
// actuators, `C` loop rows.

trait Closed<const N: usize, const D: usize, const A: usize, const C: usize>:
    ClosedMechanism<f64, N, D, C, A>
{
    fn cog_jacobians_at(
        &self,
        q: &SVector<f64, N>,
    ) -> Result<[SMatrix<f64, 3, D>; N], DynamicsError>;
}

macro_rules! closed {
    ($ty:ident, $n:literal, $d:literal, $a:literal, $c:literal) => {
        impl Closed<$n, $d, $a, $c> for $ty {
            fn cog_jacobians_at(
                &self,
                q: &SVector<f64, $n>,
            ) -> Result<[SMatrix<f64, 3, $d>; $n], DynamicsError> {
                <$ty>::cog_jacobians_at(self, q)
            }
        }
    };
}

closed!(FourBar, 3, 1, 1, 2);
closed!(RedundantFourBar, 3, 1, 2, 2);
closed!(SliderCrank, 3, 1, 1, 2);
closed!(SliderCrankCutAtSlide, 3, 1, 1, 2);
closed!(FiveBar, 4, 2, 2, 2);
closed!(WattSixBar, 5, 1, 1, 4);

// ---------------------------------------------------------------------------------------------
// The comparison along a quintic motion.

/// What one tracked motion produced, for further checks.
struct Tracked<const N: usize, const A: usize> {
    reference: Vec<Sample>,
    q: Vec<SVector<f64, N>>,
    tau: Vec<SVector<f64, A>>,
    iterations: Vec<usize>,
}

/// Samples of the independent coordinates from the drives of the active joints.
fn independent<const D: usize, const A: usize>(
    independent: &[usize; D],
    actuated: &[usize; A],
    drive: &[[f64; 3]],
    k: usize,
) -> SVector<f64, D> {
    SVector::from_fn(|i, _| {
        let pos = actuated
            .iter()
            .position(|&a| a == independent[i])
            .expect("independent coordinates are actuated");
        drive[pos][k]
    })
}

/// Runs the reference along `profiles` from `guess` (absolute coordinates, selects the
/// assembly mode), and the generated mechanism from a perturbed copy of the same guess in tree
/// coordinates, warm-starting every solve from the previous one; compares everything the
/// generated API returns. `revolute_loops` marks the loop joints whose reactions are compared
/// (two force rows each).
fn track<M, const N: usize, const D: usize, const A: usize, const C: usize>(
    name: &str,
    m: &M,
    mech: &RefMechanism,
    guess: &DVector<f64>,
    profiles: &[(f64, f64)],
    weights: Option<&[f64]>,
) -> Tracked<N, A>
where
    M: Closed<N, D, A, C> + Mechanism<f64, D>,
{
    let abs = mech.absolute();
    let reference = abs
        .track_quintic(guess, profiles, 1.0, &example_times(), weights)
        .expect("the reference tracks the motion");
    assert_eq!(reference.len(), 101);
    let want_active: Vec<JointId> = M::ACTUATED.iter().map(|&j| JointId::Tree(j)).collect();
    assert_eq!(abs.active_joints(), want_active, "{name}: actuator order");
    let redundant = A > D;

    // Start from the reference's assembly mode, perturbed so that Newton has work to do.
    let start = abs.joint_coords(guess).tree;
    let mut q0 = SVector::<f64, N>::from_column_slice(&start);
    for (k, x) in q0.iter_mut().enumerate() {
        if !M::PARTITION.independent.contains(&k) {
            *x += 0.02;
        }
    }
    // The caller owns the warm start; the stateless `solve` starts from `assembly_mode`.
    let mut warm = q0;

    let mut out = Tracked {
        reference: Vec::new(),
        q: Vec::new(),
        tau: Vec::new(),
        iterations: Vec::new(),
    };
    let mut forces: Vec<(Vec<f64>, Vec<f64>)> = Vec::new();
    for s in &reference {
        let qa = independent(&M::PARTITION.independent, &M::ACTUATED, &s.drive, 0);
        let qda = independent(&M::PARTITION.independent, &M::ACTUATED, &s.drive, 1);
        let qdda = independent(&M::PARTITION.independent, &M::ACTUATED, &s.drive, 2);
        let asm = m
            .solve_from(&qa, &mut warm)
            .unwrap_or_else(|e| panic!("{name} at t = {}: {e}", s.t));
        let q = asm.q;
        assert!(
            m.loop_residual(&q).amax() <= 1e-12,
            "{name}: loops not closed"
        );
        assert_eq!(warm, q, "{name}: solve_from keeps the configuration");
        let at = |what: &str| format!("{name}, t = {}: {what}", s.t);

        // Joint positions, rates, accelerations of the cut tree.
        let st = &s.state;
        let (jc, jr, ja) = (
            abs.joint_coords(&st.q).tree,
            abs.joint_rates(&st.q, &st.qd).tree,
            abs.joint_accels(&st.q, &st.qd, &st.qdd).tree,
        );
        let dq = max_angle_diff(q.as_slice(), &jc);
        assert!(dq <= 1e-10, "{}: {dq:e}", at("tree coordinates"));
        let (qd, qdd) = m.joint_motion(&q, &qda, &qdda).expect("joint motion");
        assert_close(qd.as_slice(), &jr, 1e-10, 1.0, &at("tree joint rates"));
        assert_close(
            qdd.as_slice(),
            &ja,
            1e-10,
            1.0,
            &at("tree joint accelerations"),
        );
        // The actuated joints move as prescribed.
        for (k, &j) in M::ACTUATED.iter().enumerate() {
            assert!(
                (wrap(q[j] - s.drive[k][0])).abs() <= 1e-10,
                "{}",
                at("actuated θ")
            );
            assert!(
                (qd[j] - s.drive[k][1]).abs() <= 1e-10,
                "{}",
                at("actuated θ̇")
            );
            assert!(
                (qdd[j] - s.drive[k][2]).abs() <= 1e-9,
                "{}",
                at("actuated θ̈")
            );
        }

        // Energies.
        let e = m.kinetic_energy_at(&q, &qda).unwrap() + m.tree_potential_energy(&q);
        assert_close(&[e], &[abs.energy(st)], 1e-12, 1.0, &at("energy"));

        // Reduced dynamics and COG Jacobians (the reference's are in the actuated coordinates:
        // comparable when they are the independent ones).
        if !redundant {
            let th_dot: Vec<f64> = s.drive.iter().map(|d| d[1]).collect();
            let (h_ref, b_ref) = abs.reduced_dynamics(&st.q, &th_dot).unwrap();
            let h = m.mass_matrix_at(&q).unwrap();
            assert_close_sm(&h, &h_ref, 1e-10, 0.0, &at("H"));
            let b = m.bias_at(&q, &qda).unwrap();
            assert_close(b.as_slice(), b_ref.as_slice(), 1e-10, h.amax(), &at("B"));
            let g_ref = abs.cog_jacobian(&st.q).unwrap();
            let g = m.cog_jacobians_at(&q).unwrap();
            for (i, gi) in g.iter().enumerate() {
                let rows = g_ref.rows(3 * i, 3).into_owned();
                assert_close_sm(gi, &rows, 1e-10, 1.0, &at("closed-loop G_i"));
            }
        }

        // Torques (compared column-wise after the loop).
        let tau = m
            .inverse_dynamics_at(&q, &qda, &qdda)
            .expect("inverse dynamics");

        // Loop reactions: the generated value is what the child exerts on the parent; the
        // reference's is what side a (= parent) exerts on side b (= child).
        let lam = m
            .constraint_forces_at(&q, &qda, &qdda, &tau)
            .expect("constraint forces");
        let want: Vec<f64> = s
            .dynamics
            .reactions_loop
            .iter()
            .flat_map(|r| [-r.force[0], -r.force[1]])
            .collect();
        forces.push((lam.as_slice().to_vec(), want));

        // Round trips: forward(inverse) and inverse(forward).
        let back = m
            .forward_dynamics_at(&q, &qda, &tau)
            .expect("forward dynamics");
        assert_close(
            back.as_slice(),
            qdda.as_slice(),
            1e-10,
            1.0,
            &at("forward(inverse)"),
        );
        let p = m.null_space_at(&q).expect("null space");
        let s_map = m.actuator_map(&q).expect("actuator map");
        assert!(
            (s_map.transpose() * p).amax() <= 1e-12 * p.amax().max(1.0),
            "{}",
            at("preloads move nothing")
        );
        let probe = SVector::<f64, A>::from_fn(|k, _| 0.7 - 1.3 * k as f64);
        let acc = m
            .forward_dynamics_at(&q, &qda, &probe)
            .expect("forward dynamics");
        let tau_back = m
            .inverse_dynamics_at(&q, &qda, &acc)
            .expect("inverse dynamics");
        let min_norm_part = probe - p * probe;
        assert_close(
            tau_back.as_slice(),
            min_norm_part.as_slice(),
            1e-10,
            1.0,
            &at("inverse(forward(τ))"),
        );
        if redundant {
            // A preload changes no acceleration.
            let pre = tau + p * SVector::<f64, A>::from_fn(|k, _| 2.0 + k as f64);
            let acc = m.forward_dynamics_at(&q, &qda, &pre).unwrap();
            assert_close(acc.as_slice(), qdda.as_slice(), 1e-10, 1.0, &at("preload"));
        }

        // The `Mechanism` impl (independent coordinates, generalized forces `Sᵀτ`), through a
        // tracker warm-started at the closed `q` (so it closes to exactly `q`).
        let sim = m.tracking(q);
        let tau_a = s_map.transpose() * tau;
        let tau_m = Mechanism::inverse_dynamics(&sim, &qa, &qda, &qdda);
        assert_close(
            tau_m.as_slice(),
            tau_a.as_slice(),
            1e-10,
            1.0,
            &at("Mechanism τa"),
        );
        let h = m.mass_matrix_at(&q).unwrap();
        assert_eq!(
            Mechanism::mass_matrix(&sim, &qa),
            h,
            "{}",
            at("Mechanism H")
        );
        assert_eq!(
            Mechanism::bias(&sim, &qa, &qda),
            m.bias_at(&q, &qda).unwrap()
        );
        let g0 = m.bias_at(&q, &SVector::zeros()).unwrap();
        assert_eq!(
            Mechanism::gravity_torques(&sim, &qa),
            g0,
            "{}",
            at("Mechanism g")
        );
        let e_mech = Mechanism::energy(&sim, &qa, &qda);
        assert_close(
            &[e_mech],
            &[abs.energy(st)],
            1e-12,
            1.0,
            &at("Mechanism energy"),
        );

        out.q.push(q);
        out.tau.push(tau);
        out.iterations.push(asm.iterations);
    }

    // Torques against the reference, column by column.
    let mut worst_tau = 0.0f64;
    for k in 0..A {
        let got: Vec<f64> = out.tau.iter().map(|t| t[k]).collect();
        let want: Vec<f64> = reference.iter().map(|s| s.dynamics.tau[k]).collect();
        worst_tau = worst_tau.max(assert_close(
            &got,
            &want,
            1e-9,
            0.0,
            &format!("{name}: τ_{k}"),
        ));
    }
    let mut worst_f = 0.0f64;
    for r in 0..C {
        let got: Vec<f64> = forces.iter().map(|f| f.0[r]).collect();
        let want: Vec<f64> = forces.iter().map(|f| f.1[r]).collect();
        worst_f = worst_f.max(assert_close(
            &got,
            &want,
            1e-9,
            0.0,
            &format!("{name}: loop reaction row {r}"),
        ));
    }
    let mean_it = out.iterations[1..].iter().sum::<usize>() as f64 / 100.0;
    println!(
        "{name}: τ rel. error {worst_tau:.1e}, loop reactions {worst_f:.1e}, Newton {mean_it:.2} \
         iterations per warm-started sample (first: {})",
        out.iterations[0]
    );
    out.reference = reference;
    check_power_balance(name, m, &out, profiles);
    out
}

/// τ·θ̇ = dE/dt along the motion, with the generated energies (neighbouring times assembled
/// from the sample's configuration, without touching the remembered one).
fn check_power_balance<M, const N: usize, const D: usize, const A: usize, const C: usize>(
    name: &str,
    m: &M,
    run: &Tracked<N, A>,
    profiles: &[(f64, f64)],
) where
    M: Closed<N, D, A, C>,
{
    let (mut worst, mut p_max) = (0.0f64, 0.0f64);
    for (i, s) in run.reference.iter().enumerate() {
        if s.t < 0.02 || s.t > 0.98 {
            continue;
        }
        let power: f64 = (0..A).map(|k| run.tau[i][k] * s.drive[k][1]).sum();
        let de = fd4(
            &mut |t| {
                let drive = quintic_all(profiles, 1.0, t);
                let qa = independent(&M::PARTITION.independent, &M::ACTUATED, &drive, 0);
                let qda = independent(&M::PARTITION.independent, &M::ACTUATED, &drive, 1);
                let q = m.assemble(&qa, &run.q[i]).expect("neighbour assembles").q;
                m.kinetic_energy_at(&q, &qda).unwrap() + m.tree_potential_energy(&q)
            },
            s.t,
            5e-4,
        );
        worst = worst.max((power - de).abs());
        p_max = p_max.max(power.abs());
    }
    println!("{name}: power balance |τ·θ̇ − dE/dt| = {worst:.2e} W (peak |P| {p_max:.3} W)");
    assert!(worst <= 1e-8 * p_max, "{name}: τ·θ̇ vs dE/dt {worst:e}");
}

fn deg(x: f64) -> f64 {
    x.to_radians()
}

// ---------------------------------------------------------------------------------------------
// The mechanisms against the reference.

#[test]
fn four_bar_matches_absolute_coordinates() {
    let fb = FourBar::new();
    let (th0, thf) = (deg(60.0), deg(120.0));
    let run = track(
        "four-bar",
        &fb,
        &four_bar(),
        &four_bar_guess(th0),
        &[(th0, thf)],
        None,
    );
    // And the parallelogram's closed form: τ = (2I + 1.5mL²)θ̈ + 2mgL cos θ.
    let (l, m, i) = (FOUR_BAR_L, FOUR_BAR_M, FOUR_BAR_I);
    let got: Vec<f64> = run.tau.iter().map(|t| t[0]).collect();
    let want: Vec<f64> = run
        .reference
        .iter()
        .map(|s| {
            (2.0 * i + 1.5 * m * l * l) * s.drive[0][2] + 2.0 * m * G * l * s.drive[0][0].cos()
        })
        .collect();
    assert_close(&got, &want, 1e-10, 0.0, "four-bar τ vs closed form");
    // Open parallelogram kept: B = −A, A = D.
    for q in &run.q {
        assert!(wrap(q[0] - q[2]).abs() < 1e-10 && wrap(q[1] + q[2]).abs() < 1e-10);
    }
}

#[test]
fn redundant_four_bar_gives_the_minimum_norm_torques() {
    let mut fb = RedundantFourBar::new();
    let (th0, thf) = (deg(60.0), deg(120.0));
    let profiles = [(th0, thf), (th0, thf)];
    let run = track(
        "redundant four-bar",
        &fb,
        &redundant_four_bar(),
        &four_bar_guess(th0),
        &profiles,
        None,
    );
    // Parallelogram: S = [1, 1]ᵀ, so the minimum-norm split is half the single actuator's
    // torque each.
    let mut single = FourBar::new();
    single.assembly_mode = run.q[0];
    for (q, tau) in run.q.iter().zip(&run.tau) {
        let s = fb.actuator_map(q).unwrap();
        assert_close(s.as_slice(), &[1.0, 1.0], 1e-10, 1.0, "S");
        assert!((tau[0] - tau[1]).abs() <= 1e-10 * tau.amax(), "equal split");
        let p = fb.null_space_at(q).unwrap();
        assert_close(
            p.as_slice(),
            &[0.5, -0.5, -0.5, 0.5],
            1e-10,
            1.0,
            "null-space projector",
        );
    }
    let k = 37;
    let s = &run.reference[k];
    let t_single = single
        .actuator_torques(
            &Vector1::new(s.drive[1][0]),
            &Vector1::new(s.drive[1][1]),
            &Vector1::new(s.drive[1][2]),
        )
        .unwrap();
    assert!((run.tau[k][0] + run.tau[k][1] - t_single[0]).abs() <= 1e-10 * t_single[0].abs());

    // Weighted minimum norm, W = diag(1, 3), against the reference's.
    fb.actuator_weights = Vector2::new(1.0, 3.0);
    let run_w = track(
        "redundant four-bar, W = diag(1, 3)",
        &fb,
        &redundant_four_bar(),
        &four_bar_guess(th0),
        &profiles,
        Some(&[1.0, 3.0]),
    );
    for (tw, t) in run_w.tau.iter().zip(&run.tau) {
        // τ = W⁻¹S(SᵀW⁻¹S)⁻¹ τa with S = [1, 1]ᵀ: (3/4, 1/4) of the total.
        let total = t[0] + t[1];
        assert_close(
            tw.as_slice(),
            &[0.75 * total, 0.25 * total],
            1e-10,
            1.0,
            "weighted split",
        );
    }
}

#[test]
fn slider_crank_matches_absolute_coordinates() {
    let sc = SliderCrank::new();
    let run = track(
        "slider-crank",
        &sc,
        &slider_crank(),
        &slider_crank_guess(0.0),
        &[(0.0, 2.0 * PI)],
        None,
    );
    for q in &run.q {
        assert!(q[2] > 0.0, "slider on the x_B > 0 side");
    }
}

/// The slider-crank cut at the slide (a prismatic loop joint) with the slide's points off the
/// pin: ground point (0.1, 0.01), slider point (0.03, −0.02) in the slider frame, so the pin
/// runs along y = 0.03 and the slide carries a couple. The reference: the same cut in absolute
/// coordinates.
fn slider_crank_cut_at_the_slide() -> RefMechanism {
    let mut mech = slider_crank();
    mech.joints[2] = RefJoint::revolute(Some(1), 2, [SLIDER_CRANK_L, 0.0]);
    mech.loops = vec![RefLoopJoint::prismatic(
        None,
        [0.1, 0.01],
        Some(2),
        [0.03, -0.02],
        [1.0, 0.0],
        0.0,
    )];
    mech
}

/// Samples of the cut slider-crank: (reference, generated q, generated τ).
fn track_cut_slider_crank() -> (Vec<Sample>, Vec<SVector<f64, 3>>, Vec<f64>) {
    let abs = slider_crank_cut_at_the_slide().absolute();
    // Crank at 0: the rod rises by 0.03 m over its 0.2 m to the pin, the slider stays level.
    let beta = (0.03f64 / SLIDER_CRANK_L).asin();
    let guess = abs.pose_from_tree(&[0.0, beta, -beta]);
    let reference = abs
        .track_quintic(&guess, &[(0.0, 2.0 * PI)], 1.0, &example_times(), None)
        .unwrap();
    let cut = SliderCrankCutAtSlide::new();
    let mut warm = SVector::from_column_slice(&abs.joint_coords(&guess).tree);
    let (mut qs, mut taus) = (vec![], vec![]);
    for s in &reference {
        let [th, thd, thdd] = s.drive[0];
        let q = cut.solve_from(&Vector1::new(th), &mut warm).unwrap().q;
        let tau = cut
            .inverse_dynamics_at(&q, &Vector1::new(thd), &Vector1::new(thdd))
            .unwrap();
        qs.push(q);
        taus.push(tau[0]);
    }
    (reference, qs, taus)
}

#[test]
fn slider_crank_cut_at_the_slide_gives_the_same_torques() {
    let (reference, qs, tau_cut) = track_cut_slider_crank();
    let abs = slider_crank_cut_at_the_slide().absolute();
    for (s, q) in reference.iter().zip(&qs) {
        let jc = abs.joint_coords(&s.state.q).tree;
        assert!(
            max_angle_diff(q.as_slice(), &jc) <= 1e-10,
            "tree coordinates"
        );
    }
    let tau_ref: Vec<f64> = reference.iter().map(|s| s.dynamics.tau[0]).collect();
    assert_close(
        &tau_cut,
        &tau_ref,
        1e-9,
        0.0,
        "cut at the slide vs reference",
    );
    // The pin cut with the slide's line at y = 0.03: the same linkage.
    let mut pin = SliderCrank::new();
    pin.offset = 0.03;
    let beta = (0.03f64 / SLIDER_CRANK_L).asin();
    let mut warm = SVector::from([0.0, beta, SLIDER_CRANK_R + SLIDER_CRANK_L * beta.cos()]);
    let tau_pin: Vec<f64> = reference
        .iter()
        .map(|s| {
            let [th, thd, thdd] = s.drive[0];
            let q = pin.solve_from(&Vector1::new(th), &mut warm).unwrap().q;
            pin.inverse_dynamics_at(&q, &Vector1::new(thd), &Vector1::new(thdd))
                .unwrap()[0]
        })
        .collect();
    assert_close(
        &tau_cut,
        &tau_pin,
        1e-9,
        0.0,
        "cut at the slide vs cut at the pin",
    );
}

/// The documented convention of `constraint_forces_at` for a prismatic loop joint: "the force
/// perpendicular to the axis on the parent, then the moment on the parent" (the revolute rows
/// are what the child exerts on the parent). The reference gives what the ground (side a, the
/// parent) exerts on the slider (side b, the child) at the slider's point: force along
/// `n = R(φ_a)·perp(axis)` and the couple; on the parent they are the negatives.
#[test]
fn prismatic_loop_reactions_act_on_the_parent_as_documented() {
    let (reference, qs, taus) = track_cut_slider_crank();
    let cut = SliderCrankCutAtSlide::new();
    let n = perp([1.0, 0.0]);
    let (mut got, mut want) = ([vec![], vec![]], [vec![], vec![]]);
    for ((s, q), tau) in reference.iter().zip(&qs).zip(&taus) {
        let [_, thd, thdd] = s.drive[0];
        let lam = cut
            .constraint_forces_at(
                q,
                &Vector1::new(thd),
                &Vector1::new(thdd),
                &Vector1::new(*tau),
            )
            .unwrap();
        let r = s.dynamics.reactions_loop[0];
        got[0].push(lam[0]);
        got[1].push(lam[1]);
        want[0].push(-(r.force[0] * n[0] + r.force[1] * n[1]));
        want[1].push(-r.moment);
    }
    assert_close(
        &got[0],
        &want[0],
        1e-9,
        0.0,
        "prismatic loop: force across the axis",
    );
    assert_close(&got[1], &want[1], 1e-9, 0.0, "prismatic loop: couple");
}

#[test]
fn five_bar_matches_absolute_coordinates() {
    let fb = FiveBar::new();
    let profiles = [(deg(120.0), deg(90.0)), (deg(60.0), deg(45.0))];
    let guess = five_bar_guess(profiles[0].0, profiles[1].0).unwrap();
    let run = track("five-bar", &fb, &five_bar(), &guess, &profiles, None);
    let abs = five_bar().absolute();
    for s in &run.reference {
        let tip = abs.point_position(&s.state.q, 1, [FIVE_BAR_DISTAL, 0.0]);
        assert!(tip[1] > 0.0, "end effector above the base");
    }
}

#[test]
fn watt_six_bar_matches_absolute_coordinates() {
    let w = WattSixBar::new();
    let run = track(
        "Watt six-bar",
        &w,
        &watt_six_bar(),
        &watt_six_bar_guess(0.0).unwrap(),
        &[(0.0, 2.0 * PI)],
        None,
    );
    assert_eq!(run.q.len(), 101);
}

// ---------------------------------------------------------------------------------------------
// Explicit and implicit closure.

#[test]
fn explicit_parallelogram_gives_the_implicit_four_bar_torques() {
    let explicit = Parallelogram::new();
    let implicit = FourBar::new();
    let (th0, thf) = (deg(60.0), deg(120.0));
    let mut warm = SVector::from([th0, -th0, th0]);
    let (mut got, mut want) = (vec![], vec![]);
    for t in example_times() {
        let [th, thd, thdd] = quintic_all(&[(th0, thf)], 1.0, t)[0];
        let (qa, qda, qdda) = (Vector1::new(th), Vector1::new(thd), Vector1::new(thdd));
        let q = implicit.solve_from(&qa, &mut warm).unwrap().q;
        assert_close(
            explicit.joint_positions(&qa).as_slice(),
            q.as_slice(),
            1e-10,
            1.0,
            "joint positions",
        );
        assert!(
            explicit.loop_residual(&qa).amax() <= 1e-15,
            "explicit residual"
        );
        got.push(explicit.inverse_dynamics(&qa, &qda, &qdda)[0]);
        want.push(implicit.inverse_dynamics_at(&q, &qda, &qdda).unwrap()[0]);
        assert_close(
            explicit.mass_matrix(&qa).as_slice(),
            implicit.mass_matrix_at(&q).unwrap().as_slice(),
            1e-10,
            0.0,
            "H",
        );
        assert_close(
            explicit.bias(&qa, &qda).as_slice(),
            implicit.bias_at(&q, &qda).unwrap().as_slice(),
            1e-10,
            1.0,
            "B",
        );
        let e_exp = explicit.energy(&qa, &qda);
        let e_imp =
            implicit.kinetic_energy_at(&q, &qda).unwrap() + implicit.tree_potential_energy(&q);
        assert!(
            (e_exp - e_imp).abs() <= 1e-10 * e_imp.abs().max(1.0),
            "energy"
        );
    }
    let rel = assert_close(&got, &want, 1e-10, 0.0, "explicit vs implicit τ");
    // The explicit form is exact: the parallelogram's closed form to rounding.
    let (l, m, i) = (FOUR_BAR_L, FOUR_BAR_M, FOUR_BAR_I);
    let closed: Vec<f64> = example_times()
        .iter()
        .map(|&t| {
            let [th, _, thdd] = quintic_all(&[(th0, thf)], 1.0, t)[0];
            (2.0 * i + 1.5 * m * l * l) * thdd + 2.0 * m * G * l * th.cos()
        })
        .collect();
    assert_close(&got, &closed, 1e-13, 0.0, "explicit τ vs closed form");
    println!("explicit vs implicit parallelogram: τ rel. error {rel:.1e}");
}

// ---------------------------------------------------------------------------------------------
// Simulation and the loop solve.

/// A generated closed type is a plain value: `Copy + Send + Sync` (checked at compile time), the
/// same call gives the same answer whatever was called before, it can be shared across threads,
/// and the stateless `Mechanism` impl (every solve from `assembly_mode`) integrates the same
/// motion as a warm-started tracker while the motion stays in the mode's basin.
#[test]
fn closed_types_are_stateless_values() {
    const fn value<T: Copy + Send + Sync>() {}
    const _: () = {
        value::<FourBar>();
        value::<PassiveFourBar>();
        value::<UnderactuatedFiveBar>();
        value::<RedundantFourBar>();
        value::<SliderCrank>();
        value::<SliderCrankCutAtSlide>();
        value::<FiveBar>();
        value::<WattSixBar>();
        value::<Parallelogram>();
        value::<FourBar<f32>>();
    };
    let mut fb = FourBar::new();
    let th0 = deg(-40.0);
    fb.assembly_mode = SVector::from([th0, -th0, th0]);
    let (qa1, qa2) = (Vector1::new(deg(-60.0)), Vector1::new(deg(-120.0)));
    let first = fb.solve(&qa1).unwrap();
    let other = fb.solve(&qa2).unwrap();
    assert_eq!(fb.solve(&qa1).unwrap(), first, "no history");
    assert_ne!(first.q, other.q);
    // Shared by two threads at once: the answers of a serial run.
    let h = |qa: &Vector1<f64>| Mechanism::mass_matrix(&fb, qa);
    let (h1, h2) = std::thread::scope(|sc| {
        let a = sc.spawn(|| h(&qa1));
        let b = sc.spawn(|| h(&qa2));
        (a.join().unwrap(), b.join().unwrap())
    });
    assert_eq!((h1, h2), (h(&qa1), h(&qa2)));
    assert!(h1[0] > 0.0 && h2[0] > 0.0);
    // Stateless vs tracking: the same free swing for 1 s.
    let start = State::new(0.0, Vector1::new(th0), Vector1::new(0.0));
    let free = |_t: f64, _q: &SVector<f64, 1>, _qd: &SVector<f64, 1>| SVector::<f64, 1>::zeros();
    let sim = fb.tracking(fb.assembly_mode);
    let (mut a, mut b, mut lowest) = (start, start, 0.0f64);
    for _ in 0..10 {
        a = rk4(&fb, free, a, 1e-3, 100).unwrap();
        b = rk4(&sim, free, b, 1e-3, 100).unwrap();
        assert!(
            (a.q - b.q).amax() <= 1e-12 && (a.qd - b.qd).amax() <= 1e-11,
            "{a:?} {b:?}"
        );
        lowest = lowest.min(a.q[0]);
    }
    assert!(
        lowest < deg(-135.0),
        "it swung through the bottom: {lowest}"
    );
}

/// Coordinates apart from actuators (`independent`): a passive four-bar is the driven one with
/// the actuator removed (the same dynamics in the same coordinate, no actuator to drive it);
/// the four-bar in its crank angle needs, at D, the torque of the four-bar in D's angle; the
/// five-bar driven at one pivot simulates, and has no inverse dynamics for a general motion.
#[test]
fn independent_coordinates_apart_from_actuators() {
    assert_eq!(PassiveFourBar::<f64>::ACTUATED, [0usize; 0]);
    assert_eq!(PassiveFourBar::<f64>::INDEPENDENT, [2]);
    assert_eq!(CrankCoordinateFourBar::<f64>::INDEPENDENT, [0]);
    assert_eq!(CrankCoordinateFourBar::<f64>::ACTUATED, [2]);
    assert_eq!(UnderactuatedFiveBar::<f64>::INDEPENDENT, [0, 2]);
    assert_eq!(UnderactuatedFiveBar::<f64>::ACTUATED, [0]);
    assert_eq!(
        UnderactuatedFiveBar::<f64>::COORDINATE_NAMES,
        ["left", "right"]
    );

    // Passive vs driven: the same H, B and free motion; no actuator torque can be found.
    let (driven, passive) = (FourBar::new(), PassiveFourBar::new());
    let th0 = deg(-40.0);
    let q0 = SVector::from([th0, -th0, th0]);
    let start = State::new(0.0, Vector1::new(th0), Vector1::new(0.0));
    let free = |_t: f64, _q: &SVector<f64, 1>, _qd: &SVector<f64, 1>| SVector::<f64, 1>::zeros();
    let a = rk4(&driven.tracking(q0), free, start, 1e-3, 500).unwrap();
    let b = rk4(&passive.tracking(q0), free, start, 1e-3, 500).unwrap();
    assert_eq!((a.q, a.qd), (b.q, b.qd));
    assert!((a.q[0] - th0).abs() > 0.3, "it moved");
    let q = driven.solve_from(&a.q, &mut q0.clone()).unwrap().q;
    assert_eq!(passive.mass_matrix_at(&q), driven.mass_matrix_at(&q));
    assert_eq!(
        passive.inverse_dynamics_at(&q, &a.qd, &Vector1::new(1.0)),
        Err(DynamicsError::SingularActuation)
    );
    let qdd = passive
        .forward_dynamics_at(&q, &a.qd, &SVector::<f64, 0>::zeros())
        .unwrap();
    let want = driven
        .forward_dynamics_at(&q, &a.qd, &Vector1::new(0.0))
        .unwrap();
    assert!((qdd - want).amax() <= 1e-12 * (1.0 + want.amax()));

    // Crank coordinate, actuator at D: the torque at D for a motion of the crank equals the
    // D-coordinate four-bar's for the same motion (θ̇D = S θ̇A, θ̈D = S θ̈A + Ṡ θ̇A).
    let crank = CrankCoordinateFourBar::new();
    let mut warm_a = SVector::from([deg(70.0), deg(-70.0), deg(70.0)]);
    let mut warm_d = warm_a;
    for k in 0..10 {
        let th = deg(65.0 + 5.0 * k as f64);
        let (qda, qdda) = (
            Vector1::new(1.3 - 0.2 * k as f64),
            Vector1::new(-2.0 + 0.5 * k as f64),
        );
        let qa = crank.solve_from(&Vector1::new(th), &mut warm_a).unwrap().q;
        let (qd, qdd) = crank.joint_motion(&qa, &qda, &qdda).unwrap();
        let qd_ = driven
            .solve_from(&Vector1::new(qa[2]), &mut warm_d)
            .unwrap()
            .q;
        assert!((qd_ - qa).amax() <= 1e-10);
        let tau_a = crank.inverse_dynamics_at(&qa, &qda, &qdda).unwrap();
        let tau_d = driven
            .inverse_dynamics_at(&qa, &Vector1::new(qd[2]), &Vector1::new(qdd[2]))
            .unwrap();
        assert!(
            (tau_a[0] - tau_d[0]).abs() <= 1e-10 * (1.0 + tau_d[0].abs()),
            "{tau_a} {tau_d}"
        );
        // And forward dynamics from that torque gives back the crank's acceleration.
        let back = crank.forward_dynamics_at(&qa, &qda, &tau_a).unwrap();
        assert!((back - qdda).amax() <= 1e-9 * (1.0 + qdda.amax()));
    }

    // Underactuated five-bar: forward dynamics from the one motor torque, and no inverse
    // dynamics for a general motion.
    let five = UnderactuatedFiveBar::new();
    let b = 1.198_730_308_535_33;
    let guess = SVector::from([deg(120.0), -b, deg(60.0), b]);
    let qa0 = Vector2::new(deg(120.0), deg(60.0));
    let q5 = five.assemble(&qa0, &guess).unwrap().q;
    let qda = Vector2::new(0.4, -0.2);
    let motor = Vector1::new(0.05);
    let qdda = five.forward_dynamics_at(&q5, &qda, &motor).unwrap();
    let tau_a = five.generalized_forces_at(&q5, &qda, &qdda).unwrap();
    let s = five.actuator_map(&q5).unwrap();
    assert!((tau_a - s.transpose() * motor).amax() <= 1e-12);
    assert_eq!(
        five.inverse_dynamics_at(&q5, &qda, &Vector2::new(1.0, 1.0)),
        Err(DynamicsError::SingularActuation)
    );
    // 0.2 s under the constant motor torque at `left` (an independent coordinate, so
    // `Sᵀτ = (τ, 0)`): the energy grows by the motor's work τ·Δθ_left.
    let sim = five.tracking(q5);
    let drive = |_t: f64, _q: &SVector<f64, 2>, _qd: &SVector<f64, 2>| Vector2::new(motor[0], 0.0);
    let start = State::new(0.0, qa0, qda);
    let e0 = sim.energy(&start.q, &start.qd);
    let end = rk4(&sim, drive, start, 1e-4, 2000).unwrap();
    let work = motor[0] * (end.q[0] - start.q[0]);
    let gain = sim.energy(&end.q, &end.qd) - e0;
    println!(
        "underactuated five-bar, 0.2 s: ΔE = {gain:.6} J, motor work {work:.6} J, θa {:?}",
        end.q.as_slice()
    );
    assert!(
        (gain - work).abs() <= 1e-9 * work.abs().max(1e-3),
        "{gain} vs {work}"
    );
    assert!(five.loop_residual(&sim.configuration()).amax() <= 1e-12);

    // An actuator at a dependent joint: `S` is a full row, `Sᵀ W⁻¹ S` singular (rank 1 of 2),
    // and inverse dynamics is refused for every motion, never answered with noise.
    let elbow = ElbowDrivenFiveBar::new();
    let s = elbow.actuator_map(&q5).unwrap();
    assert!(s[(0, 0)].abs() > 0.1 && s[(0, 1)].abs() > 0.1, "{s}");
    for qdda in [
        Vector2::new(1.0, 1.0),
        Vector2::new(-0.3, 2.0),
        Vector2::zeros(),
    ] {
        assert_eq!(
            elbow.inverse_dynamics_at(&q5, &qda, &qdda),
            Err(DynamicsError::SingularActuation)
        );
    }
    assert_eq!(
        elbow.null_space_at(&q5),
        Err(DynamicsError::SingularActuation)
    );
    assert!(
        elbow
            .forward_dynamics_at(&q5, &qda, &Vector1::new(0.1))
            .is_ok()
    );
}

/// A passive four-bar swinging under gravity, a spring–damper from a ground anchor to the
/// coupler's midpoint and a torsional spring–damper at B, simulated with the adaptive
/// integrator through `tracking(…).with_forces(…)`, against Lagrange multipliers in absolute
/// coordinates with the same springs written there (`AbsModel::simulate`, RK4 at 0.1 ms with
/// projection): the trajectory to 1e-8 over 1 s at every 0.1 s; without damping the energy
/// (kinetic + gravity + springs) is conserved to 1e-9 and equals the reference's; with damping
/// it decreases.
#[test]
fn spring_loaded_passive_four_bar_matches_absolute_coordinates() {
    use cogdyn::forces::{JointSpring, PointSpring, SpringDamper};
    use cogdyn::integrate::{Dopri5Options, dopri5};
    use common::absolute::{Element, JointSpring as RefJointSpring, PointSpring as RefPointSpring};
    let (anchor, k, l0, kb) = ([0.35, 0.05], 40.0, 0.05, 0.3);
    for c in [0.0, 0.4] {
        // The reference: the driven four-bar's model with its drive removed.
        let th0 = deg(-30.0);
        let q0 = four_bar()
            .absolute()
            .assemble(&four_bar_guess(th0), &[th0])
            .unwrap();
        let mut mech = four_bar();
        mech.joints[2].active = false;
        let abs = mech.absolute();
        let rest_b = abs.joint_coords(&q0).tree[1];
        let elements = [
            Element::from(RefPointSpring {
                a: None,
                sa: anchor,
                b: Some(1),
                sb: [0.5 * FOUR_BAR_L, 0.0],
                stiffness: k,
                damping: c,
                rest_length: l0,
            }),
            Element::from(RefJointSpring {
                joint: JointId::Tree(1),
                stiffness: kb,
                damping: 0.01 * c,
                rest: rest_b,
            }),
        ];
        let zero = DVector::zeros(abs.n_coords());
        let reference = abs
            .simulate_passive(&q0, &zero, &elements, 1e-4, 10_000)
            .unwrap();

        // The generated mechanism with the same elements on its tree coordinates.
        let m = SpringFourBar::new();
        let point = |q: &SVector<f64, 3>| (m.tree_point_s(q), m.tree_point_jacobian_s(q));
        let springs = (
            PointSpring::new(
                SpringDamper::new(k, c, l0),
                Vector2::new(anchor[0], anchor[1]),
                point,
            ),
            JointSpring {
                joint: 1,
                stiffness: kb,
                damping: 0.01 * c,
                rest: rest_b,
            },
        );
        let q_tree = SVector::from_column_slice(&abs.joint_coords(&q0).tree);
        let sim = m.tracking(q_tree).with_forces(springs);
        let free =
            |_t: f64, _q: &SVector<f64, 1>, _qd: &SVector<f64, 1>| SVector::<f64, 1>::zeros();
        let opts = Dopri5Options {
            rtol: 1e-12,
            atol: 1e-12,
            ..Dopri5Options::default()
        };
        let mut s = State::new(0.0, Vector1::new(th0), Vector1::new(0.0));
        let e0 = sim.energy(&s.q, &s.qd);
        let e0_ref = abs.total_energy(&elements, &q0, &zero);
        assert!(
            (e0 - e0_ref).abs() <= 1e-12 * (1.0 + e0_ref.abs()),
            "{e0} vs {e0_ref}"
        );
        let (mut worst_q, mut worst_v, mut drift, mut t_max, mut steps) =
            (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0);
        let mut last = e0;
        for seg in 1..=10 {
            let (next, stats) = dopri5(&sim, free, s, 0.1 * seg as f64, &opts).unwrap();
            s = next;
            steps += stats.accepted;
            let r = &reference[1000 * seg];
            assert!((r.t - s.t).abs() < 1e-12);
            let jc = abs.joint_coords(&r.state.q).tree;
            let jr = abs.joint_rates(&r.state.q, &r.state.qd).tree;
            worst_q = worst_q.max(max_angle_diff(sim.configuration().as_slice(), &jc));
            worst_v = worst_v.max((s.qd[0] - jr[2]).abs());
            let e = sim.energy(&s.q, &s.qd);
            let e_ref = abs.total_energy(&elements, &r.state.q, &r.state.qd);
            assert!(
                (e - e_ref).abs() <= 1e-8 * (1.0 + e_ref.abs()),
                "E {e} vs {e_ref}"
            );
            drift = drift.max((e - e0).abs());
            t_max = t_max.max(sim.kinetic_energy(&s.q, &s.qd));
            if c > 0.0 {
                assert!(e < last, "damped: the energy decreases");
            }
            last = e;
        }
        println!(
            "sprung passive four-bar, c = {c}: dopri5 (rtol 1e-12, {steps} steps) vs absolute coordinates: \
             θ {worst_q:.1e} rad, θ̇D {worst_v:.1e} rad/s; energy drift {:.1e} of max T = {t_max:.3} J",
            drift / t_max
        );
        assert!(t_max > 0.05, "it swings");
        assert!(
            worst_q <= 1e-8 && worst_v <= 1e-8,
            "{worst_q:e} {worst_v:e}"
        );
        if c == 0.0 {
            assert!(drift <= 1e-9 * t_max, "energy drift {drift:e}");
        }
        assert!(m.loop_residual(&sim.configuration()).amax() <= 1e-12);
    }
}

/// Joint friction on every joint of the passive four-bar, the passive ones included, through
/// `tracking(…).with_forces(…)`: the power balance `dE/dt = Q·θ̇ = −Σ τ_f(θ̇_j) θ̇_j` over the
/// tree joints' assembled rates (`dE/dt` by central differences of the closed-loop energy along
/// the motion that forward dynamics gives), and the friction slows a free swing down.
#[test]
fn friction_on_passive_loop_joints_dissipates_its_power() {
    use cogdyn::forces::{Friction, JointFriction};
    let m = SpringFourBar::new();
    let law = JointFriction::new(0.01, 0.02, 0.05);
    let elements = [0, 1, 2].map(|j| Friction::at(j, law));
    let mut warm = SVector::from([deg(-60.0), deg(60.0), deg(-60.0)]);
    let mut worst = 0.0f64;
    for k in 0..10 {
        let th = deg(-80.0 + 4.0 * k as f64);
        let qa = Vector1::new(th);
        let qda = Vector1::new(2.0 - 0.45 * k as f64);
        let q0 = m.solve_from(&qa, &mut warm).unwrap().q;
        let sim = m.tracking(q0).with_forces(elements);
        let qdda = sim.forward_dynamics(&qa, &qda, &Vector1::zeros()).unwrap();
        let h = 1e-5;
        let de_dt = (sim.energy(&(qa + qda * h), &(qda + qdda * h))
            - sim.energy(&(qa - qda * h), &(qda - qdda * h)))
            / (2.0 * h);
        let (_, qd_tree) = sim.joint_state(&qa, &qda).unwrap();
        let lost: f64 = qd_tree.iter().map(|&w| law.torque(w) * w).sum();
        assert!(lost > 0.0);
        worst = worst.max((de_dt + lost).abs() / lost);
        // Inverse dynamics with the same elements: the free motion needs no generalized force.
        let with = sim.inverse_dynamics_checked(&qa, &qda, &qdda).unwrap();
        assert_eq!(
            sim.bias(&qa, &qda),
            sim.inverse_dynamics(&qa, &qda, &Vector1::zeros())
        );
        assert!(
            with.amax() <= 1e-9,
            "the free motion needs no force: {with}"
        );
    }
    println!(
        "friction on the passive four-bar's joints: worst |dE/dt + τ_f·θ̇| / τ_f·θ̇ = {worst:.1e}"
    );
    assert!(worst <= 1e-6, "{worst:e}");
}

cog_mechanism! {
    /// The four-bar driven at D, cut at C, with the coupler's inertial data as parameters.
    pub struct ParamFourBar;
    param g = 9.81;
    param m2 = 0.628;
    param i2 = 2.11e-3;
    param c2 = 0.10;
    gravity: [0.0, -g];
    link crank   { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    link coupler { mass: m2, inertia: i2, cog: [c2, 0.02] }
    link rocker  { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    joint A: revolute { parent: ground, child: crank, at: [0.0, 0.0] }
    joint B: revolute { parent: crank, child: coupler, at: [0.20, 0.0] }
    joint D: revolute { parent: ground, child: rocker, at: [0.20, 0.0], active }
    loop C: revolute { parent: coupler, child: rocker, at: [0.20, 0.0], child_at: [0.20, 0.0] }
}

/// The closed-loop regressor `Y_a = Eᵀ Y_tree(θ, E θ̇a, E θ̈a + γ)`: for two sets of the
/// coupler's inertial data, `Y_a` is the same (it does not depend on `π`) and `Y_a π` is each
/// set's generalized force on `θa` and actuator torque (the closed-loop inverse dynamics,
/// checked against absolute coordinates in `four_bar_matches_absolute_coordinates`).
#[test]
fn closed_loop_regressor_is_linear_in_the_inertial_parameters() {
    let start = deg(60.0);
    let mut a = ParamFourBar::new();
    a.assembly_mode = SVector::from([start, -start, start]);
    let mut b = a;
    (b.m2, b.i2, b.c2) = (1.1, 4.0e-3, 0.07);
    assert_eq!(
        ParamFourBar::<f64>::LINK_NAMES.len() * 4,
        a.inertial_parameters().len()
    );
    assert!((a.inertial_parameters() - b.inertial_parameters()).amax() > 0.1);
    let mut worst = 0.0f64;
    for k in 0..12 {
        let qa = Vector1::new(start + 0.05 * k as f64);
        let (qda, qdda) = (
            Vector1::new(1.5 - 0.3 * k as f64),
            Vector1::new(2.0 - 0.4 * k as f64),
        );
        let q = a.solve(&qa).unwrap().q;
        let (ya, yb) = (
            a.regressor_at(&q, &qda, &qdda).unwrap(),
            b.regressor_at(&q, &qda, &qdda).unwrap(),
        );
        assert!((ya - yb).amax() <= 1e-12 * (1.0 + ya.amax()));
        for m in [&a, &b] {
            let tau = m.generalized_forces_at(&q, &qda, &qdda).unwrap();
            let act = m.inverse_dynamics_at(&q, &qda, &qdda).unwrap();
            let y_pi = ya * m.inertial_parameters();
            worst = worst.max((y_pi - tau).amax() / (1.0 + tau.amax()));
            assert!((act - tau).amax() <= 1e-12 * (1.0 + tau.amax()));
        }
    }
    println!("closed-loop regressor: |Y_a π − τ_a| ≤ {worst:.1e} (relative)");
    assert!(worst <= 1e-12, "{worst:e}");
}

/// A named point of a closed mechanism in the independent coordinate: `J E` against central
/// differences of its position along the loop manifold, and `J̇θ̇` with the loops' term
/// (`J γ + J̇θ̇`) against the second difference of its position along a motion; the
/// absolute-coordinate reference places the point at the same spot.
#[test]
fn points_of_a_closed_mechanism_in_its_coordinate() {
    let m = SpringFourBar::new();
    let abs = four_bar().absolute();
    let mut warm = SVector::from([deg(-60.0), deg(60.0), deg(-60.0)]);
    let at = |th: f64, warm: &mut SVector<f64, 3>| m.solve_from(&Vector1::new(th), warm).unwrap().q;
    let (mut worst_j, mut worst_b) = (0.0f64, 0.0f64);
    for k in 0..12 {
        // θD(t) = a + b t + c t², sampled at t = 0: θ̇ = b, θ̈ = 2c.
        let (a, b, c) = (deg(-80.0 + 4.0 * k as f64), 1.3 - 0.2 * k as f64, 0.7);
        let q = at(a, &mut warm);
        let j = m.point_jacobian_s_at(&q).unwrap();
        let h = 1e-5;
        let (mut wp, mut wm) = (warm, warm);
        let dp =
            (m.tree_point_s(&at(a + h, &mut wp)) - m.tree_point_s(&at(a - h, &mut wm))) / (2.0 * h);
        worst_j = worst_j.max((j.column(0) - dp).amax());
        let acc = j * Vector1::new(2.0 * c)
            + m.point_acceleration_bias_s_at(&q, &Vector1::new(b))
                .unwrap();
        let th = |t: f64| a + b * t + c * t * t;
        let hs = 1e-4;
        let (mut w1, mut w2) = (warm, warm);
        let pp = m.tree_point_s(&at(th(hs), &mut w1));
        let pm = m.tree_point_s(&at(th(-hs), &mut w2));
        let fd = (pp - 2.0 * m.tree_point_s(&q) + pm) / (hs * hs);
        worst_b = worst_b.max((acc - fd).amax() / (1.0 + fd.amax()));
        // The reference's coupler midpoint at the same configuration.
        let r = abs.assemble(&four_bar_guess(a), &[a]).unwrap();
        let want = abs.point_position(&r, 1, [0.5 * FOUR_BAR_L, 0.0]);
        let got = m.tree_point_s(&q);
        assert!((got[0] - want[0]).abs() < 1e-10 && (got[1] - want[1]).abs() < 1e-10);
    }
    println!(
        "closed point: J E vs central differences {worst_j:.1e}, J̇θ̇ (with γ) vs second differences {worst_b:.1e}"
    );
    assert!(worst_j <= 1e-8, "J E {worst_j:e}");
    assert!(worst_b <= 1e-5, "bias {worst_b:e}");
}

/// A loop joint may be written on the links' named points: the same mechanism.
#[test]
fn loop_joints_on_named_points() {
    let (named, plain) = (NamedPointFourBar::new(), FourBar::new());
    let q = plain
        .assemble(
            &Vector1::new(deg(70.0)),
            &SVector::from([deg(70.0), deg(-70.0), deg(70.0)]),
        )
        .unwrap()
        .q;
    assert_eq!(named.loop_residual(&q), plain.loop_residual(&q));
    assert_eq!(named.mass_matrix_at(&q), plain.mass_matrix_at(&q));
    // The two named points coincide where the loop is closed.
    assert!((named.tree_point_c_end(&q) - named.tree_point_r_end(&q)).amax() < 1e-12);
}

/// `solve` walks from the assembly mode to far crank angles and stays in the open
/// parallelogram (`θA = θD`, `θB = −θD`); a single Newton solve from the same guess does not.
#[test]
fn stateless_solve_keeps_the_assembly_mode_far_from_it() {
    let mut fb = FourBar::new();
    let th0 = deg(-40.0);
    fb.assembly_mode = SVector::from([th0, -th0, th0]);
    let mut flips = 0;
    for k in 0..36 {
        let th = deg(-175.0 + 10.0 * k as f64);
        if th.abs() < deg(6.0) {
            continue; // the flat change point
        }
        let q = fb.solve(&Vector1::new(th)).unwrap().q;
        let open = wrap(q[0] - th).abs() < 1e-9 && wrap(q[1] + th).abs() < 1e-9;
        assert!(open, "θD = {:.0}°: {q:?}", th.to_degrees());
        let one_shot = fb.assemble(&Vector1::new(th), &fb.assembly_mode);
        flips += usize::from(one_shot.is_ok_and(|a| wrap(a.q[0] - th).abs() > 1e-6));
    }
    println!("four-bar: {flips} of 34 one-shot Newton solves left the open mode");
    assert!(flips > 0, "the continuation is needed");
}

#[test]
fn free_four_bar_stays_closed_and_conserves_energy() {
    let fb = FourBar::new();
    // Released from rest 40° below the ground line: it swings between −40° and −140°, clear of
    // the flat change points 0 and ±180°.
    let th0 = deg(-40.0);
    let sim = fb.tracking(SVector::from([th0, -th0, th0]));
    let start = State::new(0.0, Vector1::new(th0), Vector1::new(0.0));
    let e0 = sim.energy(&start.q, &start.qd);
    // (`f64::max` ignores NaN: a failed solve must not pass for zero drift.)
    assert!(e0.is_finite());
    let (dt, chunk, chunks) = (1e-3, 100, 100);
    let free = |_t: f64, _q: &SVector<f64, 1>, _qd: &SVector<f64, 1>| SVector::<f64, 1>::zeros();
    let mut s = start;
    let (mut drift, mut residual, mut lowest) = (0.0f64, 0.0f64, 0.0f64);
    for _ in 0..chunks {
        s = rk4(&sim, free, s, dt, chunk).expect("integration");
        drift = drift.max((sim.energy(&s.q, &s.qd) - e0).abs());
        residual = residual.max(fb.loop_residual(&sim.configuration()).amax());
        lowest = lowest.min(s.q[0]);
    }
    let residual_end = fb.loop_residual(&sim.configuration()).amax();
    let scale = 2.0 * FOUR_BAR_M * G * FOUR_BAR_L;
    println!(
        "free four-bar, RK4 dt = {dt} s to t = {:.3} s: loop residual after 10 s {residual_end:.2e} m \
         (max {residual:.2e}), energy drift max |E − E0| = {drift:.2e} J ({:.1e} of 2mgL), \
         lowest θD {:.1}°",
        s.t,
        drift / scale,
        lowest.to_degrees()
    );
    assert!((s.t - 10.0).abs() < 1e-9);
    assert!(residual <= 1e-12, "loop residual {residual:e}");
    assert!(drift <= 1e-8 * scale, "energy drift {drift:e} J");
    assert!(lowest < deg(-135.0), "it swung through the bottom");
    // Still the open parallelogram.
    let q = sim.configuration();
    assert!(wrap(q[0] - q[2]).abs() < 1e-9 && wrap(q[1] + q[2]).abs() < 1e-9);
    // The same RK4 on the parallelogram's closed-form equation (2I + 1.5mL²)θ̈ = −2mgL cos θ.
    let (l, m, i) = (FOUR_BAR_L, FOUR_BAR_M, FOUR_BAR_I);
    let f = |th: f64| -2.0 * m * G * l * th.cos() / (2.0 * i + 1.5 * m * l * l);
    let (mut th, mut w) = (th0, 0.0);
    for _ in 0..chunk * chunks {
        let a1 = f(th);
        let (t2, w2) = (th + 0.5 * dt * w, w + 0.5 * dt * a1);
        let a2 = f(t2);
        let (t3, w3) = (th + 0.5 * dt * w2, w + 0.5 * dt * a2);
        let a3 = f(t3);
        let (t4, w4) = (th + dt * w3, w + dt * a3);
        let a4 = f(t4);
        th += dt / 6.0 * (w + 2.0 * (w2 + w3) + w4);
        w += dt / 6.0 * (a1 + 2.0 * (a2 + a3) + a4);
    }
    println!(
        "vs closed-form RK4: |Δθ| = {:.2e} rad, |Δθ̇| = {:.2e} rad/s",
        (s.q[0] - th).abs(),
        (s.qd[0] - w).abs()
    );
    assert!((s.q[0] - th).abs() <= 1e-9 && (s.qd[0] - w).abs() <= 1e-8);
}

#[test]
fn warm_started_newton_iterations_along_the_four_bar_motion() {
    let fb = FourBar::new();
    let (th0, thf) = (deg(60.0), deg(120.0));
    let mut warm = SVector::from([th0, -th0, th0]);
    let mut its = Vec::new();
    for t in example_times() {
        let th = quintic_all(&[(th0, thf)], 1.0, t)[0][0];
        let asm = fb.solve_from(&Vector1::new(th), &mut warm).unwrap();
        assert!(asm.residual <= 2.3e-13);
        its.push(asm.iterations);
    }
    let warm = &its[1..];
    let mean = warm.iter().sum::<usize>() as f64 / warm.len() as f64;
    let max = warm.iter().max().unwrap();
    println!("four-bar: {mean:.2} Newton iterations per warm-started solve (max {max}, 100 calls)");
    assert!(
        mean <= 4.0 && *max <= 5,
        "Newton iterations: mean {mean}, max {max}"
    );
    // From a poor guess (20° off in both passive joints) it still finds the open mode.
    let asm = fb
        .assemble(
            &Vector1::new(th0),
            &SVector::from([th0 + 0.35, -th0 - 0.35, 0.0]),
        )
        .unwrap();
    assert!(
        max_angle_diff(asm.q.as_slice(), &[th0, -th0, th0]) < 1e-10,
        "{:?}",
        asm.q
    );
}

// ---------------------------------------------------------------------------------------------
// Run-time errors.

#[test]
fn unreachable_configurations_are_loop_not_closed() {
    // The slide 0.3 m above the crank pivot: out of reach of the 0.25 m crank + rod.
    let mut sc = SliderCrank::new();
    sc.offset = 0.3;
    let guess = SVector::from([0.5, 0.5, 0.2]);
    let mut warm = guess;
    let err = sc.solve_from(&Vector1::new(0.5), &mut warm).unwrap_err();
    assert!(
        matches!(err, DynamicsError::LoopNotClosed { .. }),
        "{err:?}"
    );
    // The error carries the residual reached: at least the vertical gap between the slide
    // (y = 0.3) and the farthest the rod's end gets (crank tip 0.05 sin 0.5 plus the 0.2 rod).
    if let DynamicsError::LoopNotClosed { residual, row, .. } = err {
        // The vertical gap is what cannot close.
        assert_eq!(SliderCrank::<f64>::LOOP_ROWS[row], "B: y gap");
        let gap = 0.3 - 0.05 * 0.5f64.sin() - 0.2;
        assert!(
            residual.is_finite() && residual >= gap - 1e-12,
            "{residual} vs {gap}"
        );
    }
    assert_eq!(warm, guess, "the warm start is kept on error");
    // Offset 0.18 m: reachable with the crank up, not with the crank down (needs
    // sin θ ≥ −0.4).
    sc.offset = 0.18;
    sc.assembly_mode = SVector::from([PI / 2.0, -0.9, 0.1]);
    let up = sc.solve(&Vector1::new(PI / 2.0)).unwrap();
    assert!(sc.loop_residual(&up.q).amax() <= 1e-12);
    let err = sc.solve(&Vector1::new(-PI / 2.0)).unwrap_err();
    assert!(
        matches!(err, DynamicsError::LoopNotClosed { .. }),
        "{err:?}"
    );
    // Through the `Mechanism` impl: the typed error from the fallible methods, NaN from the
    // infallible ones.
    let e = Mechanism::forward_dynamics(
        &sc,
        &Vector1::new(-PI / 2.0),
        &Vector1::new(0.0),
        &Vector1::new(0.0),
    );
    assert!(
        matches!(e, Err(DynamicsError::LoopNotClosed { .. })),
        "{e:?}"
    );
    let e = sc.inverse_dynamics_checked(
        &Vector1::new(-PI / 2.0),
        &Vector1::new(0.0),
        &Vector1::new(0.0),
    );
    assert!(
        matches!(e, Err(DynamicsError::LoopNotClosed { .. })),
        "{e:?}"
    );
    assert!(Mechanism::mass_matrix(&sc, &Vector1::new(-PI / 2.0))[0].is_nan());
}

#[test]
fn the_flat_parallelogram_is_a_singular_constraint() {
    // θD = 0 with the crank along the ground: A, B, D, C collinear, where the open and the
    // crossed assembly modes meet; Φp = ∂C/∂(A, B) has two parallel columns.
    let fb = FourBar::new();
    let flat = SVector::from([0.0, 0.0, 0.0]);
    assert_eq!(
        fb.loop_residual(&flat).amax(),
        0.0,
        "a closed configuration"
    );
    let z = Vector1::new(0.0);
    let one = Vector1::new(1.0);
    assert_eq!(
        fb.velocity_map(&flat),
        Err(DynamicsError::SingularConstraint)
    );
    assert_eq!(
        fb.joint_motion(&flat, &one, &z),
        Err(DynamicsError::SingularConstraint)
    );
    assert_eq!(
        fb.mass_matrix_at(&flat),
        Err(DynamicsError::SingularConstraint)
    );
    assert_eq!(
        fb.inverse_dynamics_at(&flat, &one, &z),
        Err(DynamicsError::SingularConstraint)
    );
    assert_eq!(
        fb.forward_dynamics_at(&flat, &one, &z),
        Err(DynamicsError::SingularConstraint)
    );
    assert_eq!(
        fb.constraint_forces_at(&flat, &one, &z, &z),
        Err(DynamicsError::SingularConstraint)
    );
    let mut fb = fb;
    fb.assembly_mode = flat;
    assert_eq!(
        fb.actuator_torques(&z, &one, &z),
        Err(DynamicsError::SingularConstraint)
    );
    assert_eq!(
        Mechanism::forward_dynamics(&fb, &z, &one, &z),
        Err(DynamicsError::SingularConstraint)
    );
    // The redundant four-bar there: the same.
    let red = RedundantFourBar::new();
    assert_eq!(
        red.actuator_map(&flat),
        Err(DynamicsError::SingularConstraint)
    );
    // Just off the change point everything is finite again.
    let q = fb
        .assemble(&Vector1::new(0.05), &SVector::from([0.05, -0.05, 0.05]))
        .unwrap()
        .q;
    assert!(fb.inverse_dynamics_at(&q, &one, &z).unwrap()[0].is_finite());
}

/// A tolerance below rounding (1e-20, used to report `LoopNotClosed` with |Φ| ≈ 1e-17) still
/// closes the loops: |Φ| at rounding level, and the default-tolerance configuration to 1e-12.
#[test]
fn a_loop_tolerance_below_rounding_still_converges() {
    let fb = FourBar::new();
    let tiny = cogdyn::closed::LoopOptions {
        tolerance: 1e-20,
        ..cogdyn::closed::LoopOptions::default()
    };
    let (mut checked, mut above_tolerance) = (0, 0);
    for k in 0..24 {
        let th = deg(15.0 * k as f64);
        let guess = SVector::from([th, -th, th]);
        let qa = Vector1::new(th);
        let Ok(d) = fb.assemble(&qa, &guess) else {
            continue;
        };
        let a = fb
            .assemble_with(&qa, &guess, &tiny)
            .unwrap_or_else(|e| panic!("θ = {th}: {e}"));
        assert!((a.q - d.q).amax() <= 1e-12, "θ = {th}");
        let phi = fb.loop_residual(&a.q).amax();
        assert_eq!(a.residual, phi);
        assert!(phi <= 1e-15, "θ = {th}: |Φ| = {phi:e}");
        above_tolerance += usize::from(phi > tiny.tolerance);
        checked += 1;
    }
    // The cases with |Φ| > 1e-20 are those the absolute tolerance alone used to reject.
    assert!(
        checked >= 12 && above_tolerance >= 1,
        "{checked} {above_tolerance}"
    );
}

#[test]
fn non_finite_inputs_are_typed_errors() {
    let nan = f64::NAN;
    let mut fb = FourBar::new();
    let (th0, z) = (deg(60.0), Vector1::new(0.0));
    fb.assembly_mode = SVector::from([th0, -th0, th0]);
    let nf = |argument: &'static str, index: usize| DynamicsError::NonFinite { argument, index };
    assert_eq!(fb.solve(&Vector1::new(nan)).unwrap_err(), nf("q", 0));
    assert_eq!(
        fb.assemble(&Vector1::new(th0), &SVector::from([th0, nan, th0]))
            .unwrap_err(),
        nf("guess", 1)
    );
    assert_eq!(
        fb.actuator_torques(&Vector1::new(f64::INFINITY), &z, &z)
            .unwrap_err(),
        nf("q", 0)
    );
    let q = Vector1::new(th0);
    assert_eq!(
        fb.inverse_dynamics_checked(&q, &Vector1::new(nan), &z)
            .unwrap_err(),
        nf("qd", 0)
    );
    assert_eq!(
        fb.inverse_dynamics_checked(&q, &z, &Vector1::new(nan))
            .unwrap_err(),
        nf("qdd", 0)
    );
    assert_eq!(
        fb.forward_dynamics_checked(&q, &z, &Vector1::new(nan))
            .unwrap_err(),
        nf("tau", 0)
    );
    assert!(Mechanism::inverse_dynamics(&fb, &Vector1::new(nan), &z, &z)[0].is_nan());
    // A tracker's warm start survives every failure.
    let sim = fb.tracking(fb.assembly_mode);
    assert!(
        sim.inverse_dynamics_checked(&Vector1::new(nan), &z, &z)
            .is_err()
    );
    assert!(
        sim.forward_dynamics_checked(&q, &Vector1::new(nan), &z)
            .is_err()
    );
    assert!(Mechanism::mass_matrix(&sim, &Vector1::new(nan))[0].is_nan());
    assert_eq!(sim.configuration(), fb.assembly_mode);
    let five = FiveBar::new();
    assert_eq!(five.solve(&Vector2::new(1.0, nan)).unwrap_err(), nf("q", 1));

    // The unchecked paths: a typed error, not `Ok` with NaN entries (the NaN torque used to
    // pass through `solve_spd`).
    assert_eq!(
        Mechanism::forward_dynamics(&fb, &q, &z, &Vector1::new(nan)),
        Err(nf("tau", 0))
    );
    let closed = fb.solve(&q).unwrap().q;
    assert_eq!(
        fb.forward_dynamics_at(&closed, &z, &Vector1::new(f64::INFINITY)),
        Err(nf("tau", 0))
    );
    assert_eq!(
        fb.forward_dynamics_at(&closed, &Vector1::new(nan), &z),
        Err(nf("qd", 0))
    );
    // Every `_at` method checks its rates: no `Ok` holds a NaN.
    let bad = Vector1::new(nan);
    assert_eq!(fb.bias_at(&closed, &bad), Err(nf("qd", 0)));
    assert_eq!(fb.kinetic_energy_at(&closed, &bad), Err(nf("qd", 0)));
    assert_eq!(fb.joint_motion(&closed, &z, &bad), Err(nf("qdd", 0)));
    assert_eq!(
        fb.generalized_forces_at(&closed, &bad, &z),
        Err(nf("qd", 0))
    );
    assert_eq!(
        fb.constraint_forces_at(&closed, &z, &z, &bad),
        Err(nf("tau", 0))
    );
    assert_eq!(
        fb.forward_dynamics_at(&SVector::from([nan, 0.0, 0.0]), &z, &z),
        Err(nf("q", 0))
    );
    assert_eq!(
        fb.inverse_dynamics_at(&closed, &z, &Vector1::new(nan)),
        Err(nf("qdd", 0))
    );
    let mut bad_tree = closed;
    bad_tree[2] = nan;
    assert_eq!(fb.forward_dynamics_at(&bad_tree, &z, &z), Err(nf("q", 2)));
}
