//! The hot path does not touch the heap: a counting global allocator shows zero allocations in
//! the generated inverse and forward dynamics of a tree, the closed-loop `solve` +
//! `inverse_dynamics_at` / `forward_dynamics_at`, and one step of each integrator (also through
//! the closed loop's `Mechanism` impl, which re-solves the passive joints at every stage, and
//! with `Tracking::control`'s closure of the assembled stage state).
//!
//! `checked_entry_points_reject_non_finite_inputs` shows the `*_checked` entry points of the
//! generated types (tree and closed loop, `f64` and `f32`) return `NonFinite` naming the
//! argument and entry, without allocating.
//!
//! Counting is per thread (the test harness allocates on other threads while tests run), and
//! only inside [`allocations`]; `counter_counts_a_real_allocation` shows the counter works.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::hint::black_box;

use cogdyn::closed::ClosedMechanism;
use cogdyn::cog_mechanism;
use cogdyn::forces::{JointDrive, JointFriction, WithDrives};
use cogdyn::integrate::{
    Dopri5Options, State, dopri5, dopri5_step, rk4_step, semi_implicit_euler_step,
};
use cogdyn::nalgebra::{SVector, Vector1, Vector2, Vector3, Vector4};
use cogdyn::{DynamicsError, Mechanism};

#[path = "shared/mechanisms.rs"]
mod mechanisms;
use mechanisms::{FiveBar, FourBar};

/// The system allocator, counting the allocations (and reallocations) of the current thread
/// while [`COUNTING`] is set.
struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<usize> = const { Cell::new(0) };
}

fn note() {
    // `try_with`: the allocator may run while a thread's locals are being torn down.
    if COUNTING.try_with(Cell::get).unwrap_or(false) {
        let _ = COUNT.try_with(|c| c.set(c.get() + 1));
    }
}

// SAFETY: every call is forwarded unchanged to `System`; the bookkeeping does not allocate.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// Runs `f` and returns its result with the number of heap allocations it made on this thread.
fn allocations<R>(f: impl FnOnce() -> R) -> (R, usize) {
    COUNT.with(|c| c.set(0));
    COUNTING.with(|c| c.set(true));
    let r = black_box(f());
    COUNTING.with(|c| c.set(false));
    (r, COUNT.with(Cell::get))
}

cog_mechanism! {
    /// The paper's two-link arm under gravity (a tree).
    pub struct TwoLink;
    param g = 9.81;
    gravity: [0.0, -g];
    link link1 { mass: 1.54e-2, inertia: 1.29e-5, cog: [0.05, 0.0] }
    link link2 { mass: 1.54e-2, inertia: 1.29e-5, cog: [0.05, 0.0], points { tip: [0.10, 0.0] } }
    joint th1: revolute { parent: ground, child: link1, at: [0.0, 0.0], active }
    joint th2: revolute { parent: link1, child: link2, at: [0.10, 0.0], active }
}

fn four_bar() -> FourBar {
    let mut linkage = FourBar::new();
    let start = 60f64.to_radians();
    linkage.assembly_mode = Vector3::new(start, -start, start);
    linkage
}

fn five_bar() -> FiveBar {
    let mut linkage = FiveBar::new();
    // θa = (120°, 60°): elbows outward, end effector at (0.05, 0.286) above the base.
    linkage.assembly_mode = Vector4::new(
        120f64.to_radians(),
        -1.198_730_308_535_33,
        60f64.to_radians(),
        1.198_730_308_535_33,
    );
    linkage
}

#[test]
fn counter_counts_a_real_allocation() {
    let (b, n) = allocations(|| Box::new(black_box(42u64)));
    assert_eq!((*b, n), (42, 1));
    let (v, n) = allocations(|| {
        let mut v: Vec<u8> = Vec::with_capacity(1);
        v.extend_from_slice(black_box(&[1, 2, 3, 4, 5]));
        v
    });
    assert_eq!(v.len(), 5);
    assert_eq!(n, 2, "an allocation and a reallocation");
    let ((), n) = allocations(|| ());
    assert_eq!(n, 0);
}

#[test]
fn tree_dynamics_do_not_allocate() {
    let arm = TwoLink::new();
    let (q, qd, qdd) = (
        black_box(Vector2::new(0.3, 0.5)),
        black_box(Vector2::new(1.0, -2.0)),
        black_box(Vector2::new(0.1, 0.2)),
    );
    let (tau, n) = allocations(|| arm.inverse_dynamics(&q, &qd, &qdd));
    assert_eq!(n, 0, "inverse dynamics");
    let (back, n) = allocations(|| arm.forward_dynamics(&q, &qd, &tau));
    assert_eq!(n, 0, "forward dynamics");
    assert!((back.unwrap() - qdd).norm() < 1e-9);
    let (_, n) = allocations(|| {
        (
            arm.mass_matrix(&q),
            arm.bias(&q, &qd),
            arm.gravity_torques(&q),
            arm.kinetic_energy(&q, &qd),
            arm.potential_energy(&q),
            arm.cog_jacobians(&q),
            arm.point_jacobian_tip(&q),
        )
    });
    assert_eq!(n, 0, "mass matrix, bias, energies, Jacobians");
    let (r, n) = allocations(|| {
        (
            Mechanism::inverse_dynamics_checked(&arm, &q, &qd, &qdd),
            Mechanism::forward_dynamics_checked(&arm, &q, &qd, &tau),
            Mechanism::forward_dynamics_checked(&arm, &q, &Vector2::new(f64::NAN, 0.0), &tau),
        )
    });
    assert_eq!(n, 0, "checked entry points, including the error path");
    assert!(r.0.is_ok() && r.1.is_ok() && r.2.is_err());
}

#[test]
fn integrator_steps_do_not_allocate() {
    let arm = TwoLink::new();
    let drives = WithDrives::new(
        arm,
        [JointDrive {
            rotor_inertia: 1e-6,
            gear_ratio: 10.0,
            friction: JointFriction {
                viscous: 1e-3,
                coulomb: 1e-3,
                smoothing_velocity: 1e-2,
            },
        }; 2],
    );
    let start = State::new(0.0, Vector2::new(0.3, 0.5), Vector2::new(1.0, -2.0));
    let state = black_box(start);
    // A PD law as the control closure.
    let control = |_t: f64, q: &SVector<f64, 2>, qd: &SVector<f64, 2>| -(q * 0.1 + qd * 0.01);
    let (s, n) = allocations(|| semi_implicit_euler_step(&arm, control, &state, 1e-3));
    assert_eq!(n, 0, "semi-implicit Euler step");
    assert!(s.is_ok());
    let (s, n) = allocations(|| rk4_step(&arm, control, &state, 1e-3));
    assert_eq!(n, 0, "RK4 step");
    assert!(s.is_ok());
    let (s, n) = allocations(|| dopri5_step(&arm, control, &state, 1e-3));
    assert_eq!(n, 0, "Dormand–Prince step");
    assert!(s.is_ok());
    let (s, n) = allocations(|| dopri5(&arm, control, state, 0.05, &Dopri5Options::default()));
    assert_eq!(n, 0, "adaptive Dormand–Prince run");
    assert!(s.unwrap().1.accepted > 1);
    let (s, n) = allocations(|| rk4_step(&drives, control, &state, 1e-3));
    assert_eq!(n, 0, "RK4 step with drives (armature, gear, friction)");
    assert!(s.is_ok());
}

#[test]
fn closed_loop_solve_and_dynamics_do_not_allocate() {
    let linkage = four_bar();
    let (qa, qda, qdda) = (
        black_box(Vector1::new(65f64.to_radians())),
        black_box(Vector1::new(0.5)),
        black_box(Vector1::new(-1.0)),
    );
    let (tau, n) = allocations(|| {
        let asm = linkage.solve(&qa)?;
        linkage.inverse_dynamics_at(&asm.q, &qda, &qdda)
    });
    assert_eq!(n, 0, "four-bar solve + inverse_dynamics_at");
    let tau = tau.unwrap();
    let (back, n) = allocations(|| {
        let asm = linkage.solve(&qa)?;
        linkage.forward_dynamics_at(&asm.q, &qda, &tau)
    });
    assert_eq!(n, 0, "four-bar solve + forward_dynamics_at");
    assert!((back.unwrap() - qdda).norm() < 1e-8);

    let linkage = five_bar();
    let (qa, qda, qdda) = (
        black_box(Vector2::new(118f64.to_radians(), 62f64.to_radians())),
        black_box(Vector2::new(0.5, -0.3)),
        black_box(Vector2::new(1.0, 2.0)),
    );
    let (tau, n) = allocations(|| {
        let asm = linkage.solve(&qa)?;
        linkage.inverse_dynamics_at(&asm.q, &qda, &qdda)
    });
    assert_eq!(n, 0, "five-bar solve + inverse_dynamics_at");
    let tau = tau.unwrap();
    let (back, n) = allocations(|| linkage.forward_dynamics_actuated(&qa, &qda, &tau));
    assert_eq!(
        n, 0,
        "five-bar forward_dynamics_actuated (solve + forward_dynamics_at)"
    );
    assert!((back.unwrap() - qdda).norm() < 1e-8);
    // The error path does not allocate either.
    let (r, n) = allocations(|| linkage.solve(&Vector2::new(f64::NAN, 1.0)));
    assert_eq!(n, 0, "five-bar solve that fails");
    assert!(r.is_err());
}

#[test]
fn closed_loop_integrator_steps_do_not_allocate() {
    let linkage = five_bar();
    let state = black_box(State::new(
        0.0,
        Vector2::new(120f64.to_radians(), 60f64.to_radians()),
        Vector2::new(0.2, -0.1),
    ));
    let hold = |_t: f64, _q: &SVector<f64, 2>, _qd: &SVector<f64, 2>| Vector2::new(0.05, -0.05);
    let (s, n) = allocations(|| semi_implicit_euler_step(&linkage, hold, &state, 1e-3));
    assert_eq!(n, 0, "five-bar semi-implicit Euler step");
    assert!(s.is_ok());
    let (s, n) = allocations(|| rk4_step(&linkage, hold, &state, 1e-3));
    assert_eq!(n, 0, "five-bar RK4 step");
    assert!(s.is_ok());
    let (s, n) = allocations(|| dopri5_step(&linkage, hold, &state, 1e-3));
    assert_eq!(n, 0, "five-bar Dormand–Prince step");
    assert!(s.is_ok());
    let sim = linkage.tracking(linkage.assembly_mode);
    let (s, n) = allocations(|| rk4_step(&sim, hold, &state, 1e-3));
    assert_eq!(n, 0, "five-bar RK4 step, warm-started");
    assert!(s.is_ok());
    // A control closure of the assembled stage state (one solve per stage, shared with forward
    // dynamics): a spring on the passive elbow, a time-dependent torque.
    let assembled = sim.control(|s| {
        let mut spring = SVector::<f64, 4>::zeros();
        spring[1] = -0.1 * (s.q[1] + 1.2) - 0.01 * s.qd[1];
        Vector2::new(0.05 * s.t.sin(), -0.05) + s.independent_force(&spring)
    });
    let (s, n) = allocations(|| rk4_step(&sim, assembled, &state, 1e-3));
    assert_eq!(n, 0, "five-bar RK4 step, Tracking::control");
    assert!(s.is_ok());
}

fn non_finite<T>(argument: &'static str, index: usize) -> Result<T, DynamicsError> {
    Err(DynamicsError::NonFinite { argument, index })
}

#[test]
fn checked_entry_points_reject_non_finite_inputs() {
    let (q, qd, v) = (
        Vector2::new(0.3, 0.5),
        Vector2::new(1.0, -2.0),
        Vector2::new(0.1, 0.2),
    );
    let nan1 = Vector2::new(0.0, f64::NAN);
    let inf0 = Vector2::new(f64::INFINITY, 0.0);

    fn bad_calls(
        m: &impl Mechanism<f64, 2>,
        qa: &Vector2<f64>,
        (qd, v, nan1, inf0): (&Vector2<f64>, &Vector2<f64>, &Vector2<f64>, &Vector2<f64>),
    ) -> [Result<Vector2<f64>, DynamicsError>; 6] {
        [
            m.inverse_dynamics_checked(nan1, qd, v),
            m.inverse_dynamics_checked(qa, inf0, v),
            m.inverse_dynamics_checked(qa, qd, nan1),
            m.forward_dynamics_checked(inf0, qd, v),
            m.forward_dynamics_checked(qa, nan1, v),
            m.forward_dynamics_checked(qa, qd, inf0),
        ]
    }
    let want = [
        non_finite("q", 1),
        non_finite("qd", 0),
        non_finite("qdd", 1),
        non_finite("q", 0),
        non_finite("qd", 1),
        non_finite("tau", 0),
    ];
    let args = (&qd, &v, &nan1, &inf0);

    // The tree.
    let arm = TwoLink::new();
    let (r, n) = allocations(|| bad_calls(&arm, &q, args));
    assert_eq!((r, n), (want, 0));
    // Finite inputs pass through to the unchecked kernels.
    let tau = arm.inverse_dynamics(&q, &qd, &v);
    assert_eq!(
        Mechanism::inverse_dynamics_checked(&arm, &q, &qd, &v),
        Ok(tau)
    );
    assert_eq!(
        Mechanism::forward_dynamics_checked(&arm, &q, &qd, &tau),
        arm.forward_dynamics(&q, &qd, &tau)
    );

    // The closed loop, in its independent coordinates, stateless and tracking; a failed call
    // leaves the tracker's warm start unchanged.
    let linkage = five_bar();
    let sim = linkage.tracking(linkage.assembly_mode);
    let before = sim.configuration();
    let qa = Vector2::new(118f64.to_radians(), 62f64.to_radians());
    let (r, n) = allocations(|| bad_calls(&linkage, &qa, args));
    assert_eq!((r, n), (want, 0));
    let (r, n) = allocations(|| bad_calls(&sim, &qa, args));
    assert_eq!((r, n), (want, 0));
    assert_eq!(sim.configuration(), before);
    assert!(Mechanism::inverse_dynamics_checked(&sim, &qa, &qd, &v).is_ok());
    assert_ne!(sim.configuration(), before);
    assert!(Mechanism::inverse_dynamics_checked(&linkage, &qa, &qd, &v).is_ok());

    // In f32 too.
    let arm32 = TwoLink::<f32>::default();
    let (z, nan) = (Vector2::<f32>::zeros(), Vector2::new(f32::NAN, 0.0));
    assert_eq!(
        Mechanism::forward_dynamics_checked(&arm32, &z, &z, &nan),
        non_finite("tau", 0)
    );
    assert_eq!(
        Mechanism::inverse_dynamics_checked(&arm32, &nan, &z, &z),
        non_finite("q", 0)
    );
}
