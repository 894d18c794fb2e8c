//! The hand-written test models against their Lagrangian, and the provided methods.

use nalgebra::{SMatrix, SVector, Vector2};
use std::format;

use crate::test_models::{Lcg, Pendulum, TwoLinkArm};
use crate::{DynamicsError, Mechanism, Real, check_finite};

/// `∂²T/∂q̇_i∂q̇_j` by central differences (T is quadratic in q̇, so this is exact up to rounding).
fn hessian_of_kinetic<M: Mechanism<f64, N>, const N: usize>(
    m: &M,
    q: &SVector<f64, N>,
    qd: &SVector<f64, N>,
) -> SMatrix<f64, N, N> {
    let e = 1e-3;
    SMatrix::from_fn(|i, j| {
        let f = |di: f64, dj: f64| {
            let mut v = *qd;
            v[i] += di;
            v[j] += dj;
            m.kinetic_energy(q, &v)
        };
        (f(e, e) - f(e, -e) - f(-e, e) + f(-e, -e)) / (4.0 * e * e)
    })
}

/// `B_i = Σ_jk (∂H_ij/∂q_k − ½ ∂H_jk/∂q_i) q̇_j q̇_k + ∂V/∂q_i`, derivatives by central
/// differences: the Euler–Lagrange equations, independent of the hand-written `bias`.
fn lagrange_bias<M: Mechanism<f64, N>, const N: usize>(
    m: &M,
    q: &SVector<f64, N>,
    qd: &SVector<f64, N>,
) -> SVector<f64, N> {
    let e = 1e-6;
    let dh = |k: usize| {
        let (mut qp, mut qm) = (*q, *q);
        qp[k] += e;
        qm[k] -= e;
        (m.mass_matrix(&qp) - m.mass_matrix(&qm)) / (2.0 * e)
    };
    let dv = |k: usize| {
        let (mut qp, mut qm) = (*q, *q);
        qp[k] += e;
        qm[k] -= e;
        (m.potential_energy(&qp) - m.potential_energy(&qm)) / (2.0 * e)
    };
    SVector::from_fn(|i, _| {
        let mut b = dv(i);
        let dhi = dh(i);
        for k in 0..N {
            let dhk = dh(k);
            for j in 0..N {
                b += (dhk[(i, j)] - 0.5 * dhi[(j, k)]) * qd[j] * qd[k];
            }
        }
        b
    })
}

fn check_model<M: Mechanism<f64, N>, const N: usize>(m: &M, seed: u64) {
    let mut rng = Lcg(seed);
    for _ in 0..20 {
        let q = rng.vector::<N>(3.0);
        let qd = rng.vector::<N>(4.0);
        let qdd = rng.vector::<N>(5.0);
        let h = m.mass_matrix(&q);
        assert!((h - h.transpose()).abs().max() < 1e-15, "H symmetric");
        assert!(nalgebra::Cholesky::new(h).is_some(), "H positive definite");
        assert!(
            (hessian_of_kinetic(m, &q, &qd) - h).abs().max() < 1e-8,
            "H = ∂²T/∂q̇²"
        );
        let b = m.bias(&q, &qd);
        let bl = lagrange_bias(m, &q, &qd);
        assert!((b - bl).abs().max() < 1e-6, "B {b} vs Lagrange {bl}");
        let g = m.gravity_torques(&q);
        assert!(
            (m.bias(&q, &SVector::zeros()) - g).abs().max() < 1e-14,
            "g = B(q, 0)"
        );
        let tau = m.inverse_dynamics(&q, &qd, &qdd);
        assert!((tau - (h * qdd + b)).abs().max() < 1e-12, "τ = Hq̈ + B");
        let back = m.forward_dynamics(&q, &qd, &tau).unwrap();
        assert!((back - qdd).abs().max() < 1e-10, "forward ∘ inverse = id");
        let e = m.energy(&q, &qd);
        let parts = m.kinetic_energy(&q, &qd) + m.potential_energy(&q);
        assert_eq!(e, parts);
    }
}

#[test]
fn pendulum_matches_its_lagrangian() {
    check_model(&Pendulum::<f64>::new(), 1);
}

#[test]
fn two_link_arm_matches_its_lagrangian() {
    check_model(&TwoLinkArm::<f64>::new(), 2);
}

/// The paper's eq. (17) route for the arm: H = Σ G_iᵀ M_i G_i with the planar COG Jacobians of
/// eqs. (26)–(27), as a cross-check of the textbook H.
#[test]
fn two_link_arm_h_equals_g_transpose_m_g() {
    let a = TwoLinkArm::<f64>::new();
    let mut rng = Lcg(3);
    for _ in 0..10 {
        let q = rng.vector::<2>(3.0);
        let (s1, c1) = q[0].sin_cos();
        let (s12, c12) = (q[0] + q[1]).sin_cos();
        let g1 = SMatrix::<f64, 3, 2>::new(-a.lc1 * s1, 0.0, a.lc1 * c1, 0.0, 1.0, 0.0);
        let g2 = SMatrix::<f64, 3, 2>::new(
            -a.lc2 * s12 - a.l1 * s1,
            -a.lc2 * s12,
            a.lc2 * c12 + a.l1 * c1,
            a.lc2 * c12,
            1.0,
            1.0,
        );
        let m1 = SMatrix::<f64, 3, 3>::from_diagonal(&nalgebra::Vector3::new(a.m1, a.m1, a.i1));
        let m2 = SMatrix::<f64, 3, 3>::from_diagonal(&nalgebra::Vector3::new(a.m2, a.m2, a.i2));
        let h = g1.transpose() * m1 * g1 + g2.transpose() * m2 * g2;
        assert!((h - a.mass_matrix(&q)).abs().max() < 1e-14);
    }
}

#[test]
fn inverse_dynamics_checked_names_the_argument_and_index() {
    let arm = TwoLinkArm::<f64>::new();
    let ok = Vector2::new(0.1, 0.2);
    let nan1 = Vector2::new(0.1, f64::NAN);
    let inf0 = Vector2::new(f64::INFINITY, 0.0);
    assert_eq!(
        arm.inverse_dynamics_checked(&ok, &ok, &ok),
        Ok(arm.inverse_dynamics(&ok, &ok, &ok))
    );
    let err = |argument, index| Err(DynamicsError::NonFinite { argument, index });
    assert_eq!(arm.inverse_dynamics_checked(&nan1, &ok, &ok), err("q", 1));
    assert_eq!(arm.inverse_dynamics_checked(&ok, &inf0, &ok), err("qd", 0));
    assert_eq!(arm.inverse_dynamics_checked(&ok, &ok, &nan1), err("qdd", 1));
    // The first bad argument wins.
    assert_eq!(
        arm.inverse_dynamics_checked(&ok, &inf0, &nan1),
        err("qd", 0)
    );
}

#[test]
fn forward_dynamics_checked_names_the_argument_and_rejects_a_non_finite_result() {
    let arm = TwoLinkArm::<f64>::new();
    let ok = Vector2::new(0.1, 0.2);
    let bad = Vector2::new(f64::NEG_INFINITY, f64::NAN);
    let err = |argument, index| Err(DynamicsError::NonFinite { argument, index });
    assert_eq!(
        arm.forward_dynamics_checked(&ok, &ok, &ok),
        arm.forward_dynamics(&ok, &ok, &ok)
    );
    assert_eq!(arm.forward_dynamics_checked(&bad, &ok, &ok), err("q", 0));
    assert_eq!(arm.forward_dynamics_checked(&ok, &bad, &ok), err("qd", 0));
    assert_eq!(arm.forward_dynamics_checked(&ok, &ok, &bad), err("tau", 0));
    // Finite inputs whose θ̈ = (τ − B)/H overflows: H ≈ 0.28, τ = f64::MAX.
    let p = Pendulum::<f64>::new();
    let tau = SVector::<f64, 1>::new(f64::MAX);
    let zero = SVector::<f64, 1>::zeros();
    // The unchecked path reports it too (from `solve_spd`), rather than `Ok([∞])`.
    assert_eq!(
        p.forward_dynamics(&zero, &zero, &tau),
        Err(DynamicsError::NonFinite {
            argument: "qdd",
            index: 0
        })
    );
    assert_eq!(
        p.forward_dynamics_checked(&zero, &zero, &tau),
        Err(DynamicsError::NonFinite {
            argument: "qdd",
            index: 0
        })
    );
    // Errors of the solve pass through.
    let broken = crate::test_models::Broken;
    assert_eq!(
        broken.forward_dynamics_checked(&zero, &zero, &zero),
        Err(DynamicsError::NotPositiveDefinite { pivot: 0 })
    );
}

/// The unchecked forward dynamics of a model that solves with `solve_spd` never returns `Ok`
/// with NaN entries: a non-finite torque is named (the right-hand side `τ − B` is `"tau"`).
#[test]
fn unchecked_forward_dynamics_rejects_a_non_finite_torque() {
    let arm = TwoLinkArm::<f64>::new();
    let ok = Vector2::new(0.1, 0.2);
    for (tau, index) in [
        (Vector2::new(0.0, f64::NAN), 1),
        (Vector2::new(f64::INFINITY, 0.0), 0),
    ] {
        assert_eq!(
            arm.forward_dynamics(&ok, &ok, &tau),
            Err(DynamicsError::NonFinite {
                argument: "tau",
                index
            })
        );
    }
    // A non-finite velocity reaches the solve through B: an error as well (the checked entry
    // point names it precisely).
    let bad_qd = Vector2::new(f64::NAN, 0.0);
    assert!(arm.forward_dynamics(&ok, &bad_qd, &ok).is_err());
    assert_eq!(
        arm.forward_dynamics_checked(&ok, &bad_qd, &ok),
        Err(DynamicsError::NonFinite {
            argument: "qd",
            index: 0
        })
    );
}

#[test]
fn check_finite_reports_the_first_bad_entry() {
    let v = SVector::<f64, 4>::new(1.0, 2.0, f64::NAN, f64::INFINITY);
    assert_eq!(
        check_finite("tau", &v),
        Err(DynamicsError::NonFinite {
            argument: "tau",
            index: 2
        })
    );
    assert_eq!(check_finite("q", &SVector::<f32, 3>::zeros()), Ok(()));
}

#[test]
fn error_messages() {
    let show = |e: DynamicsError| format!("{e}");
    assert_eq!(
        show(DynamicsError::NotPositiveDefinite { pivot: 3 }),
        "mass matrix is not positive definite (factorisation failed at pivot 3)"
    );
    assert_eq!(
        show(DynamicsError::NonFinite {
            argument: "tau",
            index: 1
        }),
        "`tau[1]` is NaN or infinite"
    );
    assert_eq!(
        show(DynamicsError::NonFiniteAt {
            argument: "tau",
            index: 2,
            t: 0.0125,
        }),
        "`tau[2]` is NaN or infinite at t = 0.0125 s"
    );
    assert_eq!(
        show(DynamicsError::NonFiniteAt {
            argument: "qd",
            index: 0,
            t: 12.0,
        }),
        "`qd[0]` is NaN or infinite at t = 12 s"
    );
    assert_eq!(
        show(DynamicsError::LoopNotClosed {
            iterations: 4,
            residual: 0.0625,
            row: 1,
        }),
        "the loops could not be closed (no assembly found in 4 Newton iterations; \
         max |Φ| = 6.25e-2, in loop row 1)"
    );
    assert_eq!(
        show(DynamicsError::LoopFlipped { row: 2 }),
        "the loop solve reached a configuration with the loop joint of loop row 2 closed half \
         a turn round; start closer to the assembly"
    );
    assert_eq!(
        show(DynamicsError::RedundantRowNotClosed {
            row: 0,
            residual: 0.25,
        }),
        "the loop solve closed the kept loop rows, but redundant row 0 is not closed \
         (|Φ| = 2.5e-1): the solve left the over-constrained branch; start closer to the assembly"
    );
    assert!(show(DynamicsError::StepSizeUnderflow).contains("minimum step"));
    assert!(show(DynamicsError::MaxStepsExceeded { steps: 7 }).contains("7 steps"));
    let boxed: std::boxed::Box<dyn core::error::Error> =
        std::boxed::Box::new(DynamicsError::StepSizeUnderflow);
    assert!(boxed.source().is_none());
}

#[test]
fn lit_converts_to_each_scalar() {
    assert_eq!(f64::lit(0.1), 0.1);
    assert_eq!(f32::lit(0.1), 0.1f32);
    assert_eq!(<f64 as Real>::lit(-2.5), -2.5);
}

#[test]
fn joint_names_are_in_order() {
    assert_eq!(
        <TwoLinkArm<f64> as Mechanism<f64, 2>>::JOINT_NAMES,
        ["shoulder", "elbow"]
    );
}

/// The same hand-written model runs in `f32`.
#[test]
fn models_run_in_f32() {
    let arm = TwoLinkArm::<f32>::new();
    let q = Vector2::new(0.3f32, -0.7);
    let qd = Vector2::new(1.0f32, 2.0);
    let qdd = Vector2::new(-0.5f32, 0.25);
    let tau = arm.inverse_dynamics_checked(&q, &qd, &qdd).unwrap();
    let back = arm.forward_dynamics_checked(&q, &qd, &tau).unwrap();
    assert!((back - qdd).abs().max() < 1e-4, "{back} vs {qdd}");
}
