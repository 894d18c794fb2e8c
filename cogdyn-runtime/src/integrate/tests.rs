//! Convergence orders, energy drift, adaptive error control, error propagation, allocations.
//!
//! The figures are printed; see them with
//! `cargo test -p cogdyn-runtime --release -- --nocapture --test-threads 1 integrate::`.

use core::cell::RefCell;
use nalgebra::{SVector, Vector1, Vector2};
use std::println;
use std::vec::Vec;

use super::*;
use crate::test_models::{Broken, Pendulum, TwoLinkArm, allocations_in};

/// Smooth, time-dependent drive of the arm, so that stage times matter for the order.
fn arm_drive(t: f64, _q: &Vector2<f64>, _qd: &Vector2<f64>) -> Vector2<f64> {
    Vector2::new(0.5 * (2.0 * t).sin(), 0.2 * (3.0 * t).cos())
}

fn arm_start() -> State<f64, 2> {
    State::new(0.1, Vector2::new(-0.8, 0.6), Vector2::new(0.5, -1.0))
}

/// Max-norm distance of two states.
fn dist<const N: usize>(a: &State<f64, N>, b: &State<f64, N>) -> f64 {
    (a.q - b.q).abs().max().max((a.qd - b.qd).abs().max())
}

const SPAN: f64 = 1.0;

/// Reference at `t = 0.1 + SPAN`: Dormand–Prince with 20 000 steps, cross-checked by RK4
/// with 20 000 steps (the two agree to ~1e-13).
fn arm_reference() -> State<f64, 2> {
    let arm = TwoLinkArm::new();
    let n = 20_000;
    let dp = dopri5_fixed(&arm, arm_drive, arm_start(), SPAN / n as f64, n).unwrap();
    let rk = rk4(&arm, arm_drive, arm_start(), SPAN / n as f64, n).unwrap();
    assert!(
        dist(&dp, &rk) < 1e-11,
        "references disagree: {}",
        dist(&dp, &rk)
    );
    dp
}

type Fixed = fn(&TwoLinkArm<f64>, State<f64, 2>, f64, usize) -> State<f64, 2>;

/// Errors at `steps, 2·steps, 4·steps` and the observed orders `log₂(e(h)/e(h/2))`.
fn observed_orders(name: &str, method: Fixed, steps: usize) -> [f64; 2] {
    let arm = TwoLinkArm::new();
    let reference = arm_reference();
    let errors: [f64; 3] = core::array::from_fn(|k| {
        let n = steps << k;
        let end = method(&arm, arm_start(), SPAN / n as f64, n);
        assert!((end.t - reference.t).abs() < 1e-14);
        dist(&end, &reference)
    });
    let orders = [
        (errors[0] / errors[1]).log2(),
        (errors[1] / errors[2]).log2(),
    ];
    println!(
        "order {name:>22}: h = 1/{}, 1/{}, 1/{}: error {:.3e}, {:.3e}, {:.3e}; order {:.3}, {:.3}",
        steps,
        2 * steps,
        4 * steps,
        errors[0],
        errors[1],
        errors[2],
        orders[0],
        orders[1]
    );
    orders
}

#[test]
fn semi_implicit_euler_is_first_order() {
    let [_, p] = observed_orders(
        "semi-implicit Euler",
        |m, s, h, n| semi_implicit_euler(m, arm_drive, s, h, n).unwrap(),
        1000,
    );
    assert!((p - 1.0).abs() < 0.05, "order {p}");
}

#[test]
fn rk4_is_fourth_order() {
    let [_, p] = observed_orders("RK4", |m, s, h, n| rk4(m, arm_drive, s, h, n).unwrap(), 50);
    assert!((p - 4.0).abs() < 0.15, "order {p}");
}

#[test]
fn dormand_prince_fixed_step_is_fifth_order() {
    let [_, p] = observed_orders(
        "Dormand-Prince (fixed)",
        |m, s, h, n| dopri5_fixed(m, arm_drive, s, h, n).unwrap(),
        40,
    );
    assert!((p - 5.0).abs() < 0.3, "order {p}");
}

/// The embedded estimate `y⁽⁵⁾ − y⁽⁴⁾` is dominated by the 4th-order solution's local error
/// `O(h⁵)`, and the 5th-order solution's local error is `O(h⁶)`, so it is an upper estimate.
#[test]
fn dormand_prince_error_estimate_scales_as_h5_and_bounds_the_local_error() {
    let arm = TwoLinkArm::new();
    let s = arm_start();
    let est = |h: f64| {
        let step = dopri5_step(&arm, arm_drive, &s, h).unwrap();
        let exact = rk4(&arm, arm_drive, s, h / 2000.0, 2000).unwrap();
        let e = step.error_q.abs().max().max(step.error_qd.abs().max());
        (e, dist(&step.state, &exact))
    };
    // (At h = 0.04 the local error is not yet asymptotic: its ratio to h = 0.02 is 18, not 64.)
    let (e1, l1) = est(0.02);
    let (e2, l2) = est(0.01);
    let p = (e1 / e2).log2();
    println!(
        "order  DP5(4) error estimate: {e1:.3e} → {e2:.3e}, order {p:.3}; \
         true local error {l1:.3e} → {l2:.3e}, order {:.3}",
        (l1 / l2).log2()
    );
    assert!((p - 5.0).abs() < 0.3, "estimate order {p}");
    assert!(l1 < e1 && l2 < e2);
}

#[test]
fn adaptive_dormand_prince_meets_its_tolerance() {
    let arm = TwoLinkArm::new();
    let reference = arm_reference();
    let mut previous = f64::INFINITY;
    for tol in [1e-5, 1e-7, 1e-9, 1e-11] {
        let opts = Dopri5Options {
            rtol: tol,
            atol: tol,
            ..Dopri5Options::default()
        };
        let (end, stats) = dopri5(&arm, arm_drive, arm_start(), 0.1 + SPAN, &opts).unwrap();
        assert_eq!(end.t, 0.1 + SPAN, "lands exactly on t_end");
        let err = dist(&end, &reference);
        println!(
            "adaptive DP5(4) tol {tol:.0e}: global error {err:.3e} ({:.2}·tol), \
             {} accepted, {} rejected, {} evaluations",
            err / tol,
            stats.accepted,
            stats.rejected,
            stats.evaluations
        );
        // The tolerance bounds the local error of each step; the global error after one
        // second of this chaotic system is a small multiple of it.
        assert!(err < 20.0 * tol, "tol {tol}: error {err}");
        assert!(err < previous);
        previous = err;
        assert_eq!(stats.evaluations, 2 + 6 * (stats.accepted + stats.rejected));
    }
}

#[test]
fn adaptive_dormand_prince_rejects_a_bad_first_step_and_recovers() {
    let arm = TwoLinkArm::new();
    let opts = Dopri5Options {
        rtol: 1e-8,
        atol: 1e-8,
        h_init: Some(0.5),
        ..Dopri5Options::default()
    };
    let (end, stats) = dopri5(&arm, arm_drive, arm_start(), 0.1 + SPAN, &opts).unwrap();
    assert!(stats.rejected >= 1, "{stats:?}");
    assert!(dist(&end, &arm_reference()) < 5e-8);
    assert_eq!(stats.evaluations, 1 + 6 * (stats.accepted + stats.rejected));
    // Continuing with the proposed step: a second span costs about the same.
    let opts2 = Dopri5Options {
        h_init: Some(stats.next_step),
        ..opts
    };
    let (end2, stats2) = dopri5(&arm, arm_drive, end, 2.1, &opts2).unwrap();
    assert!(stats.next_step > 1e-3 && stats.next_step < 0.5);
    assert_eq!(end2.t, 2.1);
    assert_eq!(
        stats2.evaluations,
        1 + 6 * (stats2.accepted + stats2.rejected)
    );
}

#[test]
fn adaptive_dormand_prince_honours_step_bounds_and_budget() {
    let arm = TwoLinkArm::new();
    let tight = Dopri5Options {
        rtol: 1e-14,
        atol: 1e-14,
        h_min: 1e-2,
        ..Dopri5Options::default()
    };
    assert_eq!(
        dopri5(&arm, arm_drive, arm_start(), 5.0, &tight),
        Err(DynamicsError::StepSizeUnderflow)
    );
    let budget = Dopri5Options {
        max_steps: 10,
        ..Dopri5Options::default()
    };
    assert_eq!(
        dopri5(&arm, arm_drive, arm_start(), 50.0, &budget),
        Err(DynamicsError::MaxStepsExceeded { steps: 10 })
    );
    let capped = Dopri5Options {
        h_max: 0.01,
        ..Dopri5Options::default()
    };
    let (_, stats) = dopri5(&arm, arm_drive, arm_start(), 1.1, &capped).unwrap();
    assert!(stats.accepted >= 100, "{stats:?}");
    // Nothing to do when t_end is not ahead.
    let (same, stats) = dopri5(&arm, arm_drive, arm_start(), 0.1, &capped).unwrap();
    assert_eq!(
        (same, stats.accepted, stats.evaluations),
        (arm_start(), 0, 0)
    );
}

#[test]
fn integrators_propagate_forward_dynamics_errors() {
    let s = State::new(0.0, Vector1::new(0.0), Vector1::new(0.0));
    let free = |_t: f64, _q: &Vector1<f64>, _qd: &Vector1<f64>| Vector1::zeros();
    let npd = Err(DynamicsError::NotPositiveDefinite { pivot: 0 });
    assert_eq!(semi_implicit_euler(&Broken, free, s, 0.1, 3), npd);
    assert_eq!(rk4(&Broken, free, s, 0.1, 3), npd);
    assert_eq!(dopri5_fixed(&Broken, free, s, 0.1, 3), npd);
    assert_eq!(dopri5_step(&Broken, free, &s, 0.1).map(|x| x.state), npd);
    assert_eq!(
        dopri5(&Broken, free, s, 1.0, &Dopri5Options::default()).map(|x| x.0),
        npd
    );
}

// ---------------------------------------------------------------------------------------------
// Non-finite values and control errors: what every integrator reports, and when.

/// Start time and step of the error tests: a start away from 0 and a step that is not a power
/// of two, so that a wrong stage time cannot pass by accident.
const T0: f64 = 1.0;
const DT: f64 = 0.01;

/// Runs every integrator of the module on `$mech` from `$start` with the control closure
/// `$control` (written out at each call, so that its argument types are inferred from each
/// integrator's signature): the multi-step ones for 10 steps of `DT` (the adaptive one to
/// `start.t + 10·DT`, from a given first step `DT` and from its own choice), the single-step
/// ones for one step of `2·DT`. Each row is the name, the result (the final state) and the
/// times the closure was called with, taken from `$log` after the run.
macro_rules! every_integrator {
    ($mech:expr, $start:expr, $log:expr, $control:expr) => {{
        let (m, s) = ($mech, $start);
        let given = Dopri5Options {
            h_init: Some(DT),
            ..Dopri5Options::default()
        };
        let picked = Dopri5Options::default();
        let end = s.t + 10.0 * DT;
        [
            (
                "semi_implicit_euler",
                semi_implicit_euler(m, $control, s, DT, 10),
                $log.take(),
            ),
            (
                "semi_implicit_euler_step",
                semi_implicit_euler_step(m, $control, &s, 2.0 * DT),
                $log.take(),
            ),
            ("rk4", rk4(m, $control, s, DT, 10), $log.take()),
            ("rk4_step", rk4_step(m, $control, &s, 2.0 * DT), $log.take()),
            (
                "dopri5_fixed",
                dopri5_fixed(m, $control, s, DT, 10),
                $log.take(),
            ),
            (
                "dopri5_step",
                dopri5_step(m, $control, &s, 2.0 * DT).map(|x| x.state),
                $log.take(),
            ),
            (
                "dopri5, given first step",
                dopri5(m, $control, s, end, &given).map(|x| x.0),
                $log.take(),
            ),
            (
                "dopri5, own first step",
                dopri5(m, $control, s, end, &picked).map(|x| x.0),
                $log.take(),
            ),
        ]
    }};
}

/// The time at which something goes wrong in the tests below, between stages of every method.
const T_STAR: f64 = T0 + 0.0125;

/// For each row of [`every_integrator!`] from `T0`, the first stage time at or after `T_STAR`,
/// worked out by hand from each method's stage times (`None`: no stage reaches it). The
/// adaptive rows' steps are the controller's, so only the log can say (`Some(NAN)`: check the
/// log alone).
fn first_stage_at_or_after_t_star() -> [Option<f64>; 8] {
    [
        // Euler: stages T0 + k·DT; 1.01 < 1.0125 ≤ 1.02.
        Some(T0 + 2.0 * DT),
        // One Euler step has one stage, at T0.
        None,
        // RK4 step 1 from T0 + DT: stages at +0, +DT/2 (1.015 ≥ 1.0125).
        Some((T0 + DT) + DT * 0.5),
        // One RK4 step of 2·DT: stages T0, T0 + DT, T0 + DT, T0 + 2·DT.
        Some(T0 + 2.0 * DT),
        // Dormand–Prince step 1 from T0 + DT: c = 0, 1/5, 3/10 (1.012 < 1.0125 ≤ 1.013).
        Some((T0 + DT) + 0.3 * DT),
        // One Dormand–Prince step of 2·DT: c·2DT = 0, 0.004, 0.006, 0.016.
        Some(T0 + 0.8 * (2.0 * DT)),
        Some(f64::NAN),
        Some(f64::NAN),
    ]
}

/// The closure was last called at the first stage at or after `T_STAR` (every call before it was
/// earlier), and that time is `expected` (if known). Returns that time.
fn last_call_is_the_first_at_or_after_t_star(name: &str, log: &[f64], expected: f64) -> f64 {
    let (&last, earlier) = log.split_last().expect(name);
    assert!(last >= T_STAR, "{name}: last call at {last} < {T_STAR}");
    assert!(
        earlier.iter().all(|&t| t < T_STAR),
        "{name}: called at {earlier:?} before"
    );
    if !expected.is_nan() {
        assert_eq!(last, expected, "{name}: last call");
    }
    last
}

/// A NaN torque from the closure, first at the stage time `T0 + 0.0125` or later, ends every
/// integration with `NonFiniteAt { "tau", 1, t }` at the first such stage time: the hand-worked
/// time for the fixed-step methods, the time of the closure's last call for all.
#[test]
fn a_nan_torque_is_reported_at_its_stage_time() {
    let arm = TwoLinkArm::new();
    let start = State::new(T0, Vector2::new(-0.8, 0.6), Vector2::new(0.5, -1.0));
    let log = RefCell::new(Vec::new());
    let rows = every_integrator!(&arm, start, log, |t, _q, _qd| {
        log.borrow_mut().push(t);
        Vector2::new(0.1, if t >= T_STAR { f64::NAN } else { -0.2 })
    });
    for ((name, result, log), expected) in rows.into_iter().zip(first_stage_at_or_after_t_star()) {
        let Some(expected) = expected else {
            assert!(result.is_ok(), "{name}: {result:?}");
            assert!(log.iter().all(|&t| t < T_STAR), "{name}: {log:?}");
            continue;
        };
        let t = last_call_is_the_first_at_or_after_t_star(name, &log, expected);
        assert_eq!(
            result,
            Err(DynamicsError::NonFiniteAt {
                argument: "tau",
                index: 1,
                t
            }),
            "{name}"
        );
        println!("non-finite torque from t = {T_STAR}: {name} reports t = {t}");
    }
}

/// A closure that returns `Err(e)` ends every integration with exactly `e`, at the first stage
/// at or after the time it starts to; a `NonFinite` of the closure's own is not given a time.
#[test]
fn a_control_error_ends_the_integration_unchanged() {
    let arm = TwoLinkArm::new();
    let start = State::new(T0, Vector2::new(-0.8, 0.6), Vector2::new(0.5, -1.0));
    let log = RefCell::new(Vec::new());
    let own_nan = DynamicsError::NonFinite {
        argument: "tau",
        index: 7,
    };
    for e in [DynamicsError::SingularActuation, own_nan] {
        let rows = every_integrator!(&arm, start, log, |t, _q, _qd| {
            log.borrow_mut().push(t);
            if t >= T_STAR {
                Err(e)
            } else {
                Ok(Vector2::new(0.1, -0.2))
            }
        });
        for ((name, result, log), expected) in
            rows.into_iter().zip(first_stage_at_or_after_t_star())
        {
            match expected {
                None => assert!(result.is_ok(), "{name}: {result:?}"),
                Some(expected) => {
                    last_call_is_the_first_at_or_after_t_star(name, &log, expected);
                    assert_eq!(result, Err(e), "{name}");
                }
            }
        }
    }
}

/// A closure returning `Ok(τ)` integrates exactly as one returning `τ`.
#[test]
fn a_fallible_control_that_succeeds_changes_nothing() {
    let arm = TwoLinkArm::new();
    let log = RefCell::new(Vec::<f64>::new());
    let plain = every_integrator!(&arm, arm_start(), log, arm_drive);
    let wrapped = every_integrator!(&arm, arm_start(), log, |t, q, qd| Ok(arm_drive(t, q, qd)));
    for ((name, a, _), (_, b, _)) in plain.into_iter().zip(wrapped) {
        assert!(a.is_ok(), "{name}: {a:?}");
        assert!(a.unwrap().t > arm_start().t, "{name}");
        assert_eq!(a, b, "{name}");
    }
}

/// NaN or ∞ in the start state or in the first torque is reported as `NonFiniteAt` naming `q`,
/// `qd` or `tau`, the first bad entry and the start time, by every integrator; a bad state is
/// found before the control closure is called (it used to reach the Cholesky pivot and be
/// reported as `NotPositiveDefinite { pivot: 0 }`, then as `NonFinite` without a time).
#[test]
fn integrators_name_a_non_finite_start_state_or_torque_and_the_start_time() {
    let arm = TwoLinkArm::new();
    let t0 = 0.75;
    let (q, qd) = (Vector2::new(-0.8, 0.6), Vector2::new(0.5, -1.0));
    let at = |argument, index| DynamicsError::NonFiniteAt {
        argument,
        index,
        t: t0,
    };
    let bad_states = [
        (State::new(t0, Vector2::new(0.1, f64::NAN), qd), at("q", 1)),
        (
            State::new(t0, q, Vector2::new(f64::INFINITY, 0.0)),
            at("qd", 0),
        ),
        (
            State::new(t0, q, Vector2::new(0.0, f64::NEG_INFINITY)),
            at("qd", 1),
        ),
    ];
    let log = RefCell::new(Vec::<f64>::new());
    for (s, expected) in bad_states {
        let rows = every_integrator!(&arm, s, log, |t, _q, _qd| {
            log.borrow_mut().push(t);
            Vector2::new(0.1, -0.2)
        });
        for (name, result, log) in rows {
            assert_eq!(result, Err(expected), "{name}, {s:?}");
            assert!(log.is_empty(), "{name}: the closure saw a bad state");
        }
    }
    let rows = every_integrator!(&arm, State::new(t0, q, qd), log, |t, _q, _qd| {
        log.borrow_mut().push(t);
        Vector2::new(0.1, f64::NAN)
    });
    for (name, result, log) in rows {
        assert_eq!(result, Err(at("tau", 1)), "{name}");
        assert_eq!(log, [t0], "{name}");
    }
}

/// A torque that turns non-finite part-way through a fixed-step run, at an RK4 stage time
/// (0.015) and a Dormand–Prince one (0.013); in `f32` the time is the `f32` stage time.
#[test]
fn a_late_infinite_torque_is_reported_with_its_time() {
    let arm = TwoLinkArm::new();
    let start = State::new(0.0, Vector2::new(-0.8, 0.6), Vector2::new(0.5, -1.0));
    let late = |t: f64, _q: &Vector2<f64>, _qd: &Vector2<f64>| {
        Vector2::new(if t > 0.0125 { f64::INFINITY } else { 0.0 }, 0.0)
    };
    let at = |t| DynamicsError::NonFiniteAt {
        argument: "tau",
        index: 0,
        t,
    };
    assert_eq!(rk4(&arm, late, start, 1e-2, 10), Err(at(0.01 + 0.005)));
    assert_eq!(
        dopri5_fixed(&arm, late, start, 1e-2, 10),
        Err(at(0.01 + 0.3 * 0.01))
    );
    let p = Pendulum::<f32>::new();
    let s32 = State::new(0.0f32, Vector1::new(0.0), Vector1::new(0.0));
    let r = rk4(
        &p,
        |t, _, _| Vector1::new(if t > 0.0125 { f32::NAN } else { 0.0 }),
        s32,
        1e-2,
        10,
    );
    assert_eq!(r, Err(at(f64::from(0.01f32 + 0.005f32))));
}

/// A NaN torque from the controller at a stage ends the integration with an error naming it
/// and the stage time, not a NaN state or a hang.
#[test]
fn adaptive_dormand_prince_survives_a_nan_controller() {
    let p = Pendulum::new();
    let mut last = 0.0;
    let nan = |t: f64, _q: &Vector1<f64>, _qd: &Vector1<f64>| {
        last = t;
        Vector1::new(if t > 0.5 { f64::NAN } else { 0.0 })
    };
    let s = State::new(0.0, Vector1::new(0.0), Vector1::new(0.0));
    let r = dopri5(&p, nan, s, 1.0, &Dopri5Options::default());
    assert!(last > 0.5 && last < 0.6, "{last}");
    assert_eq!(
        r.map(|x| x.0),
        Err(DynamicsError::NonFiniteAt {
            argument: "tau",
            index: 0,
            t: last,
        })
    );
}

/// Energy of a conservative system over 10 s, sampled at every step (fixed) or every 100 ms
/// (adaptive); returns (max |E − E₀|, final E − E₀, max kinetic energy).
fn drift<M: Mechanism<f64, N>, const N: usize>(
    m: &M,
    start: State<f64, N>,
    mut step: impl FnMut(&M, State<f64, N>) -> State<f64, N>,
) -> (f64, f64, f64) {
    let e0 = m.energy(&start.q, &start.qd);
    let mut s = start;
    let (mut worst, mut t_max) = (0.0f64, 0.0f64);
    while s.t < start.t + 10.0 - 1e-9 {
        s = step(m, s);
        worst = worst.max((m.energy(&s.q, &s.qd) - e0).abs());
        t_max = t_max.max(m.kinetic_energy(&s.q, &s.qd));
    }
    assert!((s.t - (start.t + 10.0)).abs() < 1e-9);
    (worst, m.energy(&s.q, &s.qd) - e0, t_max)
}

fn free<const N: usize>(_t: f64, _q: &SVector<f64, N>, _qd: &SVector<f64, N>) -> SVector<f64, N> {
    SVector::zeros()
}

/// Runs every integrator on `m` from `start`, prints the drift, and checks it against `bounds`
/// (max |ΔE| in joules for Euler, RK4, DP fixed, DP adaptive).
fn energy_drift_of<M: Mechanism<f64, N>, const N: usize>(
    name: &str,
    m: &M,
    start: State<f64, N>,
    bounds: [f64; 4],
) {
    let opts = Dopri5Options {
        rtol: 1e-8,
        atol: 1e-8,
        ..Dopri5Options::default()
    };
    let mut h_next = None;
    let mut adaptive = (0, 0);
    let rows = [
        (
            "semi-implicit Euler h=1ms",
            drift(m, start, |m, s| {
                semi_implicit_euler_step(m, free, &s, 1e-3).unwrap()
            }),
        ),
        (
            "RK4 h=10ms",
            drift(m, start, |m, s| rk4_step(m, free, &s, 1e-2).unwrap()),
        ),
        (
            "DP5 fixed h=10ms",
            drift(m, start, |m, s| {
                dopri5_step(m, free, &s, 1e-2).unwrap().state
            }),
        ),
        (
            "DP5(4) adaptive tol=1e-8",
            drift(m, start, |m, s| {
                let o = Dopri5Options {
                    h_init: h_next,
                    ..opts
                };
                let (end, stats) = dopri5(m, free, s, s.t + 0.1, &o).unwrap();
                h_next = Some(stats.next_step);
                adaptive.0 += stats.accepted;
                adaptive.1 += stats.rejected;
                end
            }),
        ),
    ];
    for ((label, (worst, last, t_max)), bound) in rows.iter().zip(bounds) {
        println!(
            "energy drift {name:>8} {label:>25} over 10 s: max |ΔE| = {worst:.3e} J \
             ({:.1e} of max T = {t_max:.2} J), final ΔE = {last:+.3e} J, bound {bound:.0e} J",
            worst / t_max
        );
        assert!(*worst < bound, "{name} {label}: {worst} ≥ {bound}");
    }
    println!(
        "energy drift {name:>9} adaptive used {} accepted, {} rejected steps",
        adaptive.0, adaptive.1
    );
}

#[test]
fn energy_drift_pendulum() {
    // Released from the horizontal: swings through ±90°, E₀ = 0, m g lc ≈ 5.7 J.
    let start = State::new(0.0, Vector1::new(0.0), Vector1::new(0.0));
    energy_drift_of(
        "pendulum",
        &Pendulum::new(),
        start,
        [2e-2, 1e-5, 1e-7, 1e-5],
    );
}

#[test]
fn energy_drift_two_link_arm() {
    let start = State::new(0.0, Vector2::new(0.0, 0.5), Vector2::new(0.0, 0.0));
    energy_drift_of("arm", &TwoLinkArm::new(), start, [2.0, 1e-3, 1e-5, 1e-5]);
}

/// Semi-implicit Euler keeps the pendulum's energy error bounded (symplectic for constant H):
/// the error after 100 s is no larger than after 10 s, while explicit Euler would grow.
#[test]
fn semi_implicit_euler_energy_error_stays_bounded_on_the_pendulum() {
    let p = Pendulum::new();
    let s0 = State::new(0.0, Vector1::new(0.0), Vector1::new(0.0));
    let e0 = p.energy(&s0.q, &s0.qd);
    let mut s = s0;
    let mut worst = [0.0f64; 2];
    for k in 0..100_000 {
        s = semi_implicit_euler_step(&p, free, &s, 1e-3).unwrap();
        let w = &mut worst[usize::from(k >= 10_000)];
        *w = w.max((p.energy(&s.q, &s.qd) - e0).abs());
    }
    println!(
        "energy drift pendulum semi-implicit Euler h=1ms: max |ΔE| {:.3e} J in 0–10 s, \
         {:.3e} J in 10–100 s",
        worst[0], worst[1]
    );
    assert!(worst[1] < 1.1 * worst[0], "{worst:?}");
}

/// The integrators are generic over the scalar: an f32 run of the pendulum.
#[test]
fn integrators_run_in_f32() {
    let p = Pendulum::<f32>::new();
    let s0 = State::new(0.0f32, Vector1::new(0.0), Vector1::new(0.0));
    let free32 = |_t: f32, _q: &Vector1<f32>, _qd: &Vector1<f32>| Vector1::zeros();
    let e0 = p.energy(&s0.q, &s0.qd);
    let s = rk4(&p, free32, s0, 1e-2, 200).unwrap();
    assert!((p.energy(&s.q, &s.qd) - e0).abs() < 1e-3);
    let opts = Dopri5Options {
        rtol: 1e-5f32,
        atol: 1e-5,
        ..Dopri5Options::default()
    };
    let (end, _) = dopri5(&p, free32, s0, 2.0, &opts).unwrap();
    assert_eq!(end.t, 2.0);
    assert!((end.q - s.q).abs().max() < 1e-3 && (end.qd - s.qd).abs().max() < 1e-2);
    let s = semi_implicit_euler(&p, free32, s0, 1e-3, 2000).unwrap();
    assert!((p.energy(&s.q, &s.qd) - e0).abs() < 0.05);
}

#[test]
fn control_closure_sees_stage_times_and_states() {
    let p = Pendulum::new();
    let s0 = State::new(1.0, Vector1::new(0.2), Vector1::new(0.0));
    let mut times = [0.0f64; 4];
    let mut calls = 0;
    let record = |t: f64, _q: &Vector1<f64>, _qd: &Vector1<f64>| {
        times[calls] = t;
        calls += 1;
        Vector1::zeros()
    };
    rk4_step(&p, record, &s0, 0.1).unwrap();
    assert_eq!(calls, 4);
    assert_eq!(times, [1.0, 1.05, 1.05, 1.1]);
}

/// The counter sees allocations (so the zero counts below mean something) …
#[test]
fn allocation_counter_counts() {
    let (n, v) = allocations_in(|| std::vec![1u8; 16]);
    assert!(n >= 1 && v.len() == 16);
}

/// … and inverse dynamics, forward dynamics and every integrator step allocate nothing.
#[test]
fn hot_path_does_not_allocate() {
    let arm = TwoLinkArm::new();
    let s = arm_start();
    let opts = Dopri5Options::default();
    let (n, ()) = allocations_in(|| {
        let tau = arm.inverse_dynamics_checked(&s.q, &s.qd, &s.qd).unwrap();
        arm.forward_dynamics_checked(&s.q, &s.qd, &tau).unwrap();
        semi_implicit_euler_step(&arm, arm_drive, &s, 1e-3).unwrap();
        rk4_step(&arm, arm_drive, &s, 1e-3).unwrap();
        dopri5_step(&arm, arm_drive, &s, 1e-3).unwrap();
        dopri5(&arm, arm_drive, s, s.t + 0.5, &opts).unwrap();
    });
    assert_eq!(n, 0);
}
