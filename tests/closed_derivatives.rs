//! Derivatives of closed-loop dynamics in the independent coordinates
//! (`cogdyn::closed::ClosedDerivatives`: the chain rule through the loops, with the generated
//! `tree_inverse_dynamics_derivatives` and `loop_bias_derivative`).
//!
//! Independent references:
//! - finite differences along the loop manifold: every perturbed `θa` is closed again by
//!   `solve_from`, and `generalized_forces_at`, `inverse_dynamics_at` and `forward_dynamics_at`
//!   are differenced with a five-point stencil (error `O(h⁴)`, about 1e-12 here);
//! - the same mechanism closed in closed form (`follows`): its derivatives are the symbolic
//!   engine's, taken through the closure formulas, with no loop solve and no chain rule at run
//!   time. (The open parallelogram's `E` is constant and its `γ` zero, so this checks the
//!   projection of the tree derivatives; the second- and third-order loop terms are checked by
//!   the differences.)
//!
//! The closed Coriolis matrix (`coriolis_matrix_at`) is checked by its two defining identities
//! (`C_a θ̇a` = the velocity part of the bias; `Ḣ_a − 2 C_a` skew, `Ḣ_a` differenced along the
//! manifold), against `½ ∂B/∂θ̇a` by differences, and against the closed form's symbolic one.
//!
//! Mechanisms: planar four-bar (1 DOF), five-bar (2), redundantly actuated four-bar (2
//! actuators, 1 DOF), slider-crank (a prismatic joint), a spatial seven-axis loop (1 DOF), the
//! same loop closed by a spherical joint (3 DOF) and the four-bar on a turntable about x (2 DOF,
//! the loop carried by a moving body).

#[path = "shared/mechanisms.rs"]
mod mechanisms;

#[path = "shared/spatial_loops.rs"]
mod spatial_loops;

use cogdyn::closed::{ClosedDerivatives, ClosedMechanism};
use cogdyn::cog_mechanism;
use cogdyn::nalgebra::{SMatrix, SVector, Vector1};
use mechanisms::{FiveBar, FourBar};
use spatial_loops::{SpatialLoop, SpatialLoopSpherical, TurntableFourBar};

cog_mechanism! {
    /// The four-bar's open parallelogram in closed form (as in `tests/closed_loops.rs`).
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
    /// Both ground joints of the four-bar driven (Fig. 4(c)), offset COGs.
    pub struct RedundantFourBar;
    param g = 9.81;
    gravity: [0.0, -g];
    link crank   { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.01] }
    link coupler { mass: 0.9, inertia: 3.0e-3, cog: [0.12, -0.02] }
    link rocker  { mass: 0.5, inertia: 1.5e-3, cog: [0.08, 0.0] }
    joint A: revolute { parent: ground, child: crank, at: [0.0, 0.0], active }
    joint B: revolute { parent: crank, child: coupler, at: [0.20, 0.0] }
    joint D: revolute { parent: ground, child: rocker, at: [0.30, 0.05], active }
    loop C: revolute { parent: coupler, child: rocker, at: [0.25, 0.0], child_at: [0.22, 0.0] }
}

cog_mechanism! {
    /// Crank 0.05 m, rod 0.20 m, slider on a line 0.01 m above the crank pivot.
    pub struct SliderCrank;
    param g = 9.81;
    gravity: [0.0, -g];
    link crank  { mass: 0.5, inertia: 1e-4, cog: [0.025, 0.0] }
    link rod    { mass: 1.0, inertia: 4e-3, cog: [0.10, 0.01] }
    link slider { mass: 2.0, inertia: 1e-3, cog: [0.0, 0.0] }
    joint crank: revolute { parent: ground, child: crank, at: [0.0, 0.0], active }
    joint A: revolute { parent: crank, child: rod, at: [0.05, 0.0] }
    joint slide: prismatic { parent: ground, child: slider, at: [0.0, 0.01], axis: [1.0, 0.0] }
    loop B: revolute { parent: rod, child: slider, at: [0.20, 0.0] }
}

/// A fixed-seed generator in [−1, 1).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
    fn vector<const N: usize>(&mut self, scale: f64) -> SVector<f64, N> {
        SVector::from_fn(|_, _| scale * self.next())
    }
}

/// `|a − b| ≤ tol · max(max|b|, floor)`: `floor` is the size of the differenced quantity
/// itself (some derivatives vanish by symmetry, and their differences then hold only the
/// rounding of that quantity, `ε |f| / h`).
fn close<const R: usize, const C: usize>(
    a: &SMatrix<f64, R, C>,
    b: &SMatrix<f64, R, C>,
    tol: f64,
    floor: f64,
    what: &str,
) -> f64 {
    let err = (a - b).amax();
    let scale = b.amax().max(floor).max(1e-12);
    assert!(
        err <= tol * scale,
        "{what}: error {err:e} (scale {scale:e})\n{a}\n{b}"
    );
    err / scale
}

/// Five-point central difference of `f` along unit direction `k` with step `h`, column `k`.
fn stencil<const R: usize, const D: usize>(
    f: &mut impl FnMut(&SVector<f64, D>) -> SVector<f64, R>,
    h: f64,
) -> SMatrix<f64, R, D> {
    let mut out = SMatrix::<f64, R, D>::zeros();
    for k in 0..D {
        let mut e = SVector::<f64, D>::zeros();
        e[k] = h;
        let d = (f(&(-e * 2.0)) - f(&(e * 2.0))) + (f(&e) - f(&-e)) * 8.0;
        out.set_column(k, &(d / (12.0 * h)));
    }
    out
}

/// Every closed-loop derivative of `m` at random motions around the closed configuration
/// `q0`, against finite differences along the loop manifold; returns the largest relative
/// error seen.
fn check_against_differences<M, const N: usize, const D: usize, const L: usize, const A: usize>(
    m: &M,
    q0: SVector<f64, N>,
    seed: u64,
) -> f64
where
    M: ClosedDerivatives<f64, N, D, L, A>,
{
    let mut rng = Rng(seed);
    let part = M::PARTITION;
    let qa0 = SVector::<f64, D>::from_fn(|k, _| q0[part.independent[k]]);
    let mut worst = 0.0f64;
    let h = 5e-4;
    for _ in 0..4 {
        let qa = qa0 + rng.vector::<D>(0.1);
        let mut q = q0;
        m.solve_from(&qa, &mut q).expect("closes near q0");
        let (qda, qdda) = (rng.vector::<D>(1.5), rng.vector::<D>(2.0));
        // The closed configuration at `qa + δ`, warm-started from `q`.
        let closed = |d: &SVector<f64, D>| {
            let mut w = q;
            m.solve_from(&(qa + d), &mut w).expect("closes").q
        };
        let (dq, dqd) = m
            .generalized_forces_derivatives_at(&q, &qda, &qdda)
            .unwrap();
        let fd_q = stencil(
            &mut |d| m.generalized_forces_at(&closed(d), &qda, &qdda).unwrap(),
            h,
        );
        let fd_qd = stencil(
            &mut |d| m.generalized_forces_at(&q, &(qda + d), &qdda).unwrap(),
            h,
        );
        let f0 = m.generalized_forces_at(&q, &qda, &qdda).unwrap().amax();
        worst = worst.max(close(&dq, &fd_q, 1e-9, f0, "∂Q/∂θa"));
        worst = worst.max(close(&dqd, &fd_qd, 1e-9, f0, "∂Q/∂θ̇a"));
        if A >= D {
            let (tq, tqd) = m.inverse_dynamics_derivatives_at(&q, &qda, &qdda).unwrap();
            let fd_q = stencil(
                &mut |d| m.inverse_dynamics_at(&closed(d), &qda, &qdda).unwrap(),
                h,
            );
            let fd_qd = stencil(
                &mut |d| m.inverse_dynamics_at(&q, &(qda + d), &qdda).unwrap(),
                h,
            );
            let f0 = m.inverse_dynamics_at(&q, &qda, &qdda).unwrap().amax();
            worst = worst.max(close(&tq, &fd_q, 1e-9, f0, "∂τ/∂θa"));
            worst = worst.max(close(&tqd, &fd_qd, 1e-9, f0, "∂τ/∂θ̇a"));
        } else {
            assert_eq!(
                m.inverse_dynamics_derivatives_at(&q, &qda, &qdda),
                Err(cogdyn::DynamicsError::SingularActuation)
            );
        }
        let tau = rng.vector::<A>(2.0);
        let (aq, aqd, minv) = m.forward_dynamics_derivatives_at(&q, &qda, &tau).unwrap();
        let fd_q = stencil(
            &mut |d| m.forward_dynamics_at(&closed(d), &qda, &tau).unwrap(),
            h,
        );
        let fd_qd = stencil(
            &mut |d| m.forward_dynamics_at(&q, &(qda + d), &tau).unwrap(),
            h,
        );
        let f0 = m.forward_dynamics_at(&q, &qda, &tau).unwrap().amax();
        worst = worst.max(close(&aq, &fd_q, 1e-9, f0, "∂θ̈a/∂θa"));
        worst = worst.max(close(&aqd, &fd_qd, 1e-9, f0, "∂θ̈a/∂θ̇a"));
        let hm = m.mass_matrix_at(&q).unwrap();
        close(&(minv * hm), &SMatrix::identity(), 1e-12, 0.0, "H⁻¹ H");
        // ∂θ̈a/∂τ = H⁻¹ Sᵀ, against the differences in τ.
        let s = m.actuator_map(&q).unwrap();
        let fd_tau: SMatrix<f64, D, A> = stencil(
            &mut |d| m.forward_dynamics_at(&q, &qda, &(tau + d)).unwrap(),
            h,
        );
        worst = worst.max(close(&(minv * s.transpose()), &fd_tau, 1e-9, f0, "∂θ̈a/∂τ"));
    }
    worst
}

/// The closed Coriolis matrix `C_a` of `m` at random motions around `q0`: `C_a θ̇a` against
/// `bias_at − gravity_torques_at`, `C_a` against `½ ∂B/∂θ̇a` (differences; the Christoffel form
/// is the only one that is), and `Ḣ_a − 2 C_a` skew-symmetric with `Ḣ_a` the difference of
/// `mass_matrix_at` along the motion on the manifold. Returns the largest relative error.
fn check_coriolis<M, const N: usize, const D: usize, const L: usize, const A: usize>(
    m: &M,
    q0: SVector<f64, N>,
    seed: u64,
) -> f64
where
    M: ClosedDerivatives<f64, N, D, L, A>,
{
    let mut rng = Rng(seed);
    let part = M::PARTITION;
    let qa0 = SVector::<f64, D>::from_fn(|k, _| q0[part.independent[k]]);
    let mut worst = 0.0f64;
    let h = 5e-4;
    for _ in 0..4 {
        let qa = qa0 + rng.vector::<D>(0.1);
        let mut q = q0;
        m.solve_from(&qa, &mut q).expect("closes near q0");
        let qda = rng.vector::<D>(1.5);
        let c = m.coriolis_matrix_at(&q, &qda).unwrap();
        let b = m.bias_at(&q, &qda).unwrap() - m.gravity_torques_at(&q).unwrap();
        let f0 = b.amax().max(1e-3);
        worst = worst.max(close(&(c * qda), &b, 1e-12, f0, "C_a θ̇a"));
        let fd = stencil(&mut |d| m.bias_at(&q, &(qda + d)).unwrap(), h) * 0.5;
        worst = worst.max(close(&c, &fd, 1e-9, f0, "C_a vs ½ ∂B/∂θ̇a"));
        // Ḣ_a along θa(t) = θa + t θ̇a, each point closed again from `q`.
        let along = |t: f64| {
            let mut w = q;
            let qt = m.solve_from(&(qa + qda * t), &mut w).expect("closes").q;
            m.mass_matrix_at(&qt).unwrap()
        };
        let hdot = ((along(-2.0 * h) - along(2.0 * h)) + (along(h) - along(-h)) * 8.0) / (12.0 * h);
        let k = hdot - c * 2.0;
        let scale = k.amax().max(f0);
        let skew = (k + k.transpose()).amax() / scale;
        assert!(skew < 1e-9, "Ḣ_a − 2 C_a is not skew: {skew:e}\n{k}");
        assert!(k.amax() > 1e-6 * f0 || D == 1, "a trivially skew test");
        worst = worst.max(skew);
    }
    worst
}

#[test]
fn closed_coriolis_matrices_keep_both_identities() {
    let th = 1.1f64;
    let e1 = check_coriolis(&FourBar::new(), SVector::from([th, -th, th]), 11);
    let mut five = FiveBar::new();
    let (left, right) = (120f64.to_radians(), 60f64.to_radians());
    let guess = SVector::from([left, -1.19873, right, 1.19873]);
    let q5 = five
        .assemble(&SVector::from([left, right]), &guess)
        .unwrap()
        .q;
    five.assembly_mode = q5;
    let e2 = check_coriolis(&five, q5, 12);
    let red = RedundantFourBar::new();
    let qr = red
        .assemble(&Vector1::new(1.4), &SVector::from([1.2, -1.0, 1.4]))
        .unwrap()
        .q;
    let e3 = check_coriolis(&red, qr, 13);
    let sc = SliderCrank::new();
    let qs = sc
        .assemble(&Vector1::new(0.7), &SVector::from([0.7, -0.9, 0.24]))
        .unwrap()
        .q;
    let e4 = check_coriolis(&sc, qs, 14);
    let q0 = SVector::<f64, 6>::zeros();
    let e5 = check_coriolis(&SpatialLoop::new(), q0, 15);
    let e6 = check_coriolis(&SpatialLoopSpherical::new(), q0, 16);
    let e7 = check_coriolis(
        &TurntableFourBar::new(),
        SVector::from([0.4, 1.0, -1.0, 1.0]),
        17,
    );
    println!(
        "closed Coriolis, largest relative error: four-bar {e1:.1e}, five-bar {e2:.1e}, redundant four-bar {e3:.1e}, slider-crank {e4:.1e}, seven-axis loop {e5:.1e}, spherical closure {e6:.1e}, turntable {e7:.1e}"
    );
}

#[test]
fn planar_loops_match_differences_along_the_manifold() {
    let th = 1.1f64;
    let four = FourBar::new();
    let e1 = check_against_differences(&four, SVector::from([th, -th, th]), 1);
    let mut five = FiveBar::new();
    let (left, right) = (120f64.to_radians(), 60f64.to_radians());
    let guess = SVector::from([left, -1.19873, right, 1.19873]);
    let q5 = five
        .assemble(&SVector::from([left, right]), &guess)
        .unwrap()
        .q;
    five.assembly_mode = q5;
    let e2 = check_against_differences(&five, q5, 2);
    let red = RedundantFourBar::new();
    let guess = SVector::from([1.2, -1.0, 1.4]);
    let qr = red.assemble(&Vector1::new(1.4), &guess).unwrap().q;
    let e3 = check_against_differences(&red, qr, 3);
    let sc = SliderCrank::new();
    let qs = sc
        .assemble(&Vector1::new(0.7), &SVector::from([0.7, -0.9, 0.24]))
        .unwrap()
        .q;
    let e4 = check_against_differences(&sc, qs, 4);
    println!(
        "largest relative error against differences: four-bar {e1:.1e}, five-bar {e2:.1e}, redundant four-bar {e3:.1e}, slider-crank {e4:.1e}"
    );
}

#[test]
fn spatial_loops_match_differences_along_the_manifold() {
    let sl = SpatialLoop::new();
    let q0 = SVector::<f64, 6>::zeros();
    assert!(sl.loop_residual(&q0).amax() < 1e-12);
    let e1 = check_against_differences(&sl, q0, 5);
    let ss = SpatialLoopSpherical::new();
    let e2 = check_against_differences(&ss, q0, 6);
    let tt = TurntableFourBar::new();
    let th = 1.0f64;
    let e3 = check_against_differences(&tt, SVector::from([0.4, th, -th, th]), 7);
    println!(
        "largest relative error against differences: seven-axis loop {e1:.1e}, spherical closure {e2:.1e}, turntable {e3:.1e}"
    );
}

/// The implicit four-bar's run-time chain rule against the symbolic derivatives of the same
/// mechanism closed in closed form (the open parallelogram, `follows`).
#[test]
fn implicit_four_bar_matches_its_closed_form() {
    let explicit = Parallelogram::new();
    let implicit = FourBar::new();
    let mut rng = Rng(9);
    let mut worst = 0.0f64;
    for k in 0..8 {
        let th = 0.4 + 0.25 * f64::from(k);
        let qa = Vector1::new(th);
        let mut q = SVector::from([th, -th, th]);
        implicit.solve_from(&qa, &mut q).unwrap();
        let (qda, qdda) = (rng.vector::<1>(2.0), rng.vector::<1>(3.0));
        let (eq, eqd) = explicit.inverse_dynamics_derivatives(&qa, &qda, &qdda);
        let (iq, iqd) = implicit
            .inverse_dynamics_derivatives_at(&q, &qda, &qdda)
            .unwrap();
        let f0 = explicit.inverse_dynamics(&qa, &qda, &qdda).amax();
        worst = worst.max(close(&iq, &eq, 1e-12, f0, "∂τ/∂θa"));
        worst = worst.max(close(&iqd, &eqd, 1e-12, f0, "∂τ/∂θ̇a"));
        let (gq, gqd) = implicit
            .generalized_forces_derivatives_at(&q, &qda, &qdda)
            .unwrap();
        close(&gq, &eq, 1e-12, f0, "∂Q/∂θa (actuator = coordinate)");
        close(&gqd, &eqd, 1e-12, f0, "∂Q/∂θ̇a");
        let tau = rng.vector::<1>(1.0);
        let (ea, ev, em) = explicit
            .forward_dynamics_derivatives(&qa, &qda, &tau)
            .unwrap();
        let (ia, iv, im) = implicit
            .forward_dynamics_derivatives_at(&q, &qda, &tau)
            .unwrap();
        let f0 = explicit.forward_dynamics(&qa, &qda, &tau).unwrap().amax();
        worst = worst.max(close(&ia, &ea, 1e-12, f0, "∂θ̈a/∂θa"));
        worst = worst.max(close(&iv, &ev, 1e-12, f0, "∂θ̈a/∂θ̇a"));
        worst = worst.max(close(&im, &em, 1e-12, 0.0, "H⁻¹"));
        let ic = implicit.coriolis_matrix_at(&q, &qda).unwrap();
        let ec = explicit.coriolis_matrix(&qa, &qda);
        worst = worst.max(close(&ic, &ec, 1e-12, f0, "C_a"));
    }
    println!("implicit vs closed-form parallelogram: largest relative difference {worst:.1e}");
}

#[test]
fn bad_input_is_a_typed_error() {
    let four = FourBar::new();
    let th = 1.1;
    let q = SVector::from([th, -th, th]);
    let nan = Vector1::new(f64::NAN);
    let one = Vector1::new(1.0);
    assert_eq!(
        four.generalized_forces_derivatives_at(&q, &nan, &one),
        Err(cogdyn::DynamicsError::NonFinite {
            argument: "qd",
            index: 0
        })
    );
    assert_eq!(
        four.forward_dynamics_derivatives_at(&q, &one, &nan),
        Err(cogdyn::DynamicsError::NonFinite {
            argument: "tau",
            index: 0
        })
    );
    // The parallelogram's flat dead centre: Φp is singular.
    let flat = SVector::from([0.0, 0.0, 0.0]);
    assert_eq!(
        four.inverse_dynamics_derivatives_at(&flat, &one, &one),
        Err(cogdyn::DynamicsError::SingularConstraint)
    );
}
