//! The state a closed-loop simulation's control callback sees at each integrator stage, and what
//! it costs: the four-bar (one independent coordinate) and the five-bar (two) of issue 3.
//!
//! The loop solves and velocity maps are counted by [`Counted`], a wrapper that implements
//! `ClosedMechanism` by forwarding to the generated type and counting its `assemble` (one
//! Newton run each), `velocity_map` (one factorisation of `Φp` each) and loop-kernel calls.

mod common;

use std::cell::Cell;

use cogdyn::DynamicsError;
use cogdyn::closed::{
    Assembly, ClosedMechanism, JointState, LoopKernels, LoopOptions, Partition, TreeKernels,
};
use cogdyn::integrate::{Dopri5Options, State, dopri5, rk4, semi_implicit_euler};
use cogdyn::nalgebra::{SMatrix, SVector, Vector1, Vector2, Vector4};
use common::checks::max_angle_diff;
use common::mechanisms::{FOUR_BAR_I, FOUR_BAR_L, FOUR_BAR_M, G};
use std::f64::consts::PI;

#[path = "shared/mechanisms.rs"]
mod mechanisms;
use mechanisms::{FiveBar, FourBar};

fn deg(x: f64) -> f64 {
    x.to_radians()
}

/// A closed mechanism that counts what the runtime asks of it.
struct Counted<M> {
    inner: M,
    /// Calls of `assemble` (Newton runs).
    solves: Cell<usize>,
    /// Calls of `velocity_map` (factorisations of `Φp` for `E`).
    maps: Cell<usize>,
    /// Calls of the kernels `loop_residual` and `loop_jacobian`.
    residuals: Cell<usize>,
    jacobians: Cell<usize>,
}

impl<M> Counted<M> {
    fn new(inner: M) -> Self {
        Self {
            inner,
            solves: Cell::new(0),
            maps: Cell::new(0),
            residuals: Cell::new(0),
            jacobians: Cell::new(0),
        }
    }
    /// `(solves, maps, residuals, jacobians)` since the last call, and reset.
    fn take(&self) -> [usize; 4] {
        [
            self.solves.take(),
            self.maps.take(),
            self.residuals.take(),
            self.jacobians.take(),
        ]
    }
}

fn bump(c: &Cell<usize>) {
    c.set(c.get() + 1);
}

impl<M: TreeKernels<f64, N>, const N: usize> TreeKernels<f64, N> for Counted<M> {
    fn tree_mass_matrix(&self, q: &SVector<f64, N>) -> SMatrix<f64, N, N> {
        self.inner.tree_mass_matrix(q)
    }
    fn tree_inverse_dynamics(
        &self,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        qdd: &SVector<f64, N>,
    ) -> SVector<f64, N> {
        self.inner.tree_inverse_dynamics(q, qd, qdd)
    }
    fn tree_kinetic_energy(&self, q: &SVector<f64, N>, qd: &SVector<f64, N>) -> f64 {
        self.inner.tree_kinetic_energy(q, qd)
    }
    fn tree_potential_energy(&self, q: &SVector<f64, N>) -> f64 {
        self.inner.tree_potential_energy(q)
    }
}

impl<M: LoopKernels<f64, N, L>, const N: usize, const L: usize> LoopKernels<f64, N, L>
    for Counted<M>
{
    fn loop_residual(&self, q: &SVector<f64, N>) -> SVector<f64, L> {
        bump(&self.residuals);
        self.inner.loop_residual(q)
    }
    fn loop_jacobian(&self, q: &SVector<f64, N>) -> SMatrix<f64, L, N> {
        bump(&self.jacobians);
        self.inner.loop_jacobian(q)
    }
    fn loop_bias(&self, q: &SVector<f64, N>, qd: &SVector<f64, N>) -> SVector<f64, L> {
        self.inner.loop_bias(q, qd)
    }
    fn loop_flipped(&self, q: &SVector<f64, N>) -> Option<usize> {
        self.inner.loop_flipped(q)
    }
}

impl<M, const N: usize, const D: usize, const L: usize, const A: usize>
    ClosedMechanism<f64, N, D, L, A> for Counted<M>
where
    M: ClosedMechanism<f64, N, D, L, A>,
{
    const PARTITION: Partition<D, L> = M::PARTITION;
    const ACTUATED: [usize; A] = M::ACTUATED;
    const COORDINATE_NAMES: [&'static str; D] = M::COORDINATE_NAMES;
    fn actuator_weights(&self) -> SVector<f64, A> {
        self.inner.actuator_weights()
    }
    fn loop_options(&self) -> LoopOptions<f64> {
        self.inner.loop_options()
    }
    fn assembly_mode(&self) -> SVector<f64, N> {
        self.inner.assembly_mode()
    }
    // The two provided methods every other one goes through, counted; the bodies are the
    // provided ones (the runtime's free functions on `self`, so that the kernels are counted).
    fn assemble(
        &self,
        qa: &SVector<f64, D>,
        guess: &SVector<f64, N>,
    ) -> Result<Assembly<f64, N>, DynamicsError> {
        bump(&self.solves);
        cogdyn::closed::assemble(self, &Self::PARTITION, qa, guess, &self.loop_options())
    }
    fn velocity_map(&self, q: &SVector<f64, N>) -> Result<SMatrix<f64, N, D>, DynamicsError> {
        bump(&self.maps);
        cogdyn::closed::velocity_map(self, &Self::PARTITION, q)
    }
}

/// The four-bar's open parallelogram at `θD = th` (tree coordinates `(θA, θB, θD)`).
fn parallelogram(th: f64) -> SVector<f64, 3> {
    SVector::from([th, -th, th])
}

/// The torsional spring–damper at the four-bar's passive joint B (tree coordinate 1), from the
/// assembled state: `Q_B = −k (θB − θB0) − c θ̇B` on the tree coordinates.
fn spring_tree(q: &SVector<f64, 3>, qd: &SVector<f64, 3>, rest: f64) -> SVector<f64, 3> {
    let mut f = SVector::<f64, 3>::zeros();
    f[1] = -SPRING_K * (q[1] - rest) - SPRING_C * qd[1];
    f
}
const SPRING_K: f64 = 0.3;
const SPRING_C: f64 = 0.01;

/// [`spring_tree`] as a generalized force on `θD`: `Eᵀ Q`.
fn spring_at_b(
    e: &SMatrix<f64, 3, 1>,
    q: &SVector<f64, 3>,
    qd: &SVector<f64, 3>,
    rest: f64,
) -> Vector1<f64> {
    e.transpose() * spring_tree(q, qd, rest)
}

/// Solves and velocity maps per integrator stage when the control closure asks the tracker for
/// the assembled state itself (`Tracking::joint_state`), then forward dynamics runs.
#[test]
fn loop_solves_per_stage_through_joint_state() {
    let m = Counted::new(FourBar::new());
    let th0 = deg(-40.0);
    let sim = m.tracking(parallelogram(th0));
    let stages = Cell::new(0usize);
    let control = |_t: f64, qa: &Vector1<f64>, qda: &Vector1<f64>| {
        bump(&stages);
        let (q, qd) = sim.joint_state(qa, qda)?;
        let e = m.velocity_map(&q)?;
        Ok(spring_at_b(&e, &q, &qd, -th0))
    };
    let start = State::new(0.0, Vector1::new(th0), Vector1::new(0.0));
    m.take();
    let end = rk4(&sim, control, start, 1e-3, 100).unwrap();
    let [solves, maps, residuals, jacobians] = m.take();
    let n = stages.get();
    assert_eq!(n, 400);
    let per = |x: usize| x as f64 / n as f64;
    println!(
        "four-bar, RK4 through joint_state: per stage {:.2} Newton runs, {:.2} velocity maps \
         (one of them the closure's own), {:.2} loop_residual, {:.2} loop_jacobian calls",
        per(solves),
        per(maps),
        per(residuals),
        per(jacobians)
    );
    // Still the open parallelogram (the last configuration is the last stage's, at θD =
    // configuration[2]), swung away from the start.
    let q = sim.configuration();
    assert!(max_angle_diff(q.as_slice(), parallelogram(q[2]).as_slice()) < 1e-9);
    assert!((end.q[0] - th0).abs() > 1e-3);
    // One solve per stage (`Tracking` reuses it in forward dynamics), none at all at the first
    // step's second stage, whose θa = θ0 + 0·h/2 is the first's; the velocity maps are the
    // tracker's (one per solve) and the closure's own (`m.velocity_map`, for `Eᵀ Q`). Before
    // the tracker kept its last solve: 2 solves and 3 velocity maps per stage.
    assert_eq!((solves, maps), (n - 1, 2 * n - 1));
}

/// The four-bar of [`FourBar`] in its open parallelogram, counted, with its assembly mode there
/// (so that its stateless `solve` is an independent reference at any stage).
fn four_bar(th0: f64) -> Counted<FourBar> {
    let mut m = FourBar::new();
    m.assembly_mode = parallelogram(th0);
    Counted::new(m)
}

/// The motor torque at D: `a sin(ω t)`.
fn motor(t: f64) -> Vector1<f64> {
    Vector1::new(0.15 * (2.0 * PI * 1.5 * t).sin())
}

/// The same per-stage force on the four-bar, written three ways: through `Tracking::control`
/// (`Assembled`), a closure that asks the tracker for the state (`JointState`), and a closure
/// that closes the loops itself from its own warm start, as a user of the stateless API would
/// (`TwoSolves`: forward dynamics then solves again).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Path {
    Assembled,
    JointState,
    TwoSolves,
}

/// RK4 of the sprung, motor-driven four-bar from `θD = th0`, `θ̇D = w0` along `path`; the final
/// state, the tracker's last configuration, and the counts `[solves, maps, residuals,
/// jacobians]` with the number of stages.
fn run(
    path: Path,
    th0: f64,
    w0: f64,
    dt: f64,
    steps: usize,
) -> (State<f64, 1>, SVector<f64, 3>, [usize; 4], usize) {
    let m = four_bar(th0);
    let sim = m.tracking(parallelogram(th0));
    let stages = Cell::new(0usize);
    let start = State::new(0.0, Vector1::new(th0), Vector1::new(w0));
    m.take();
    let end = match path {
        Path::Assembled => rk4(
            &sim,
            sim.control(|s| {
                bump(&stages);
                motor(s.t) + s.independent_force(&spring_tree(&s.q, &s.qd, -th0))
            }),
            start,
            dt,
            steps,
        ),
        Path::JointState => rk4(
            &sim,
            |t: f64, qa: &Vector1<f64>, qda: &Vector1<f64>| {
                bump(&stages);
                let (q, qd) = sim.joint_state(qa, qda)?;
                let e = m.velocity_map(&q)?;
                Ok(motor(t) + spring_at_b(&e, &q, &qd, -th0))
            },
            start,
            dt,
            steps,
        ),
        Path::TwoSolves => {
            let warm = Cell::new(parallelogram(th0));
            rk4(
                &sim,
                |t: f64, qa: &Vector1<f64>, qda: &Vector1<f64>| {
                    bump(&stages);
                    let mut q = warm.get();
                    m.solve_from(qa, &mut q)?;
                    warm.set(q);
                    let e = m.velocity_map(&q)?;
                    Ok(motor(t) + spring_at_b(&e, &q, &(e * qda), -th0))
                },
                start,
                dt,
                steps,
            )
        }
    }
    .unwrap();
    (end, sim.configuration(), m.take(), stages.get())
}

/// The loops are closed and `Φp` factorised once per stage through `Tracking::control`, half as
/// often as with a closure that closes them itself.
#[test]
fn one_loop_solve_and_one_velocity_map_per_stage() {
    let (th0, w0, dt, steps) = (deg(-40.0), 0.5, 1e-3, 100);
    let mut per_stage = Vec::new();
    for path in [Path::Assembled, Path::JointState, Path::TwoSolves] {
        let (_, _, [solves, maps, residuals, jacobians], n) = run(path, th0, w0, dt, steps);
        assert_eq!(n, 4 * steps);
        let per = |x: usize| x as f64 / n as f64;
        println!(
            "four-bar, RK4, {path:?}: per stage {:.2} Newton runs, {:.2} velocity maps, \
             {:.2} loop_residual and {:.2} loop_jacobian calls",
            per(solves),
            per(maps),
            per(residuals),
            per(jacobians)
        );
        per_stage.push([solves, maps, residuals, jacobians].map(per));
        // Started moving, every stage has its own θa.
        let want = match path {
            Path::Assembled => (n, n),
            // The closure's own `m.velocity_map` for `Eᵀ Q`.
            Path::JointState => (n, 2 * n),
            Path::TwoSolves => (2 * n, 2 * n),
        };
        assert_eq!((solves, maps), want, "{path:?}");
    }
    // Kernel calls: the second solve (warm-started at the solution) costs one loop_residual,
    // the second velocity map one loop_jacobian.
    let ([_, _, r1, j1], [_, _, r2, j2]) = (per_stage[0], per_stage[2]);
    assert!(r1 < r2 && j1 < j2, "{r1} {r2} {j1} {j2}");
}

/// The state the closure sees at each stage is the stage's: `θa`, `θ̇a` and `t` as the integrator
/// passes them, `θ` and `E` equal to an independent stateless solve (`solve`, walking from
/// `assembly_mode`) and `velocity_map` there, `θ̇ = E θ̇a`; on the four-bar also the open
/// parallelogram's closed form `θ = (θD, −θD, θD)`, `E = (1, −1, 1)`.
#[test]
fn the_callback_sees_each_stages_assembled_state() {
    fn check<M, const N: usize, const D: usize, const L: usize, const A: usize>(
        m: &M,
        seen: &[JointState<f64, N, D>],
        args: &[(f64, SVector<f64, D>, SVector<f64, D>)],
    ) -> f64
    where
        M: ClosedMechanism<f64, N, D, L, A>,
    {
        assert_eq!(seen.len(), args.len());
        let mut worst = 0.0f64;
        for (s, (t, qa, qda)) in seen.iter().zip(args) {
            assert_eq!((s.t, s.qa, s.qda), (*t, *qa, *qda));
            let q = m.solve(qa).unwrap().q;
            let e = m.velocity_map(&q).unwrap();
            worst = worst
                .max(max_angle_diff(s.q.as_slice(), q.as_slice()))
                .max((s.velocity_map - e).amax())
                .max((s.qd - e * qda).amax());
            // The loops are closed, and `Φ_θ E = 0`: E moves along them.
            assert!(m.loop_residual(&s.q).amax() <= 1e-12);
            assert!(s.jacobian(&m.loop_jacobian(&s.q)).amax() <= 1e-12);
            // `jacobian` and `independent_force` against the runtime's `jacobian_at` and virtual
            // work `Q · θ̇ = (Eᵀ Q) · θ̇a`.
            let j = SMatrix::<f64, 2, N>::from_fn(|r, c| (1 + r + 2 * c) as f64 * 0.1);
            assert!((s.jacobian(&j) - m.jacobian_at(&s.q, &j).unwrap()).amax() <= 1e-15);
            let f = SVector::<f64, N>::from_fn(|r, _| 1.0 - 0.3 * r as f64);
            let power = f.dot(&s.qd);
            assert!(
                (s.independent_force(&f).dot(qda) - power).abs() <= 1e-14 * (1.0 + power.abs())
            );
        }
        worst
    }

    // The four-bar under the motor and the spring, RK4.
    let th0 = deg(-40.0);
    let m = four_bar(th0);
    let sim = m.tracking(parallelogram(th0));
    let (seen, args) = (
        std::cell::RefCell::new(Vec::new()),
        std::cell::RefCell::new(Vec::new()),
    );
    let mut inner = sim.control(|s| {
        seen.borrow_mut().push(*s);
        motor(s.t) + s.independent_force(&spring_tree(&s.q, &s.qd, -th0))
    });
    let control = |t: f64, qa: &Vector1<f64>, qda: &Vector1<f64>| {
        args.borrow_mut().push((t, *qa, *qda));
        inner(t, qa, qda)
    };
    let (dt, steps) = (1e-2, 50);
    let start = State::new(0.0, Vector1::new(th0), Vector1::new(0.5));
    rk4(&sim, control, start, dt, steps).unwrap();
    let (seen, args) = (seen.take(), args.take());
    let worst = check(&m, &seen, &args);
    let mut closed_form = 0.0f64;
    for (k, s) in seen.iter().enumerate() {
        // RK4's stage times t, t + h/2, t + h/2, t + h.
        let t = (k / 4) as f64 * dt + [0.0, 0.5, 0.5, 1.0][k % 4] * dt;
        assert!((s.t - t).abs() <= 1e-15, "{} vs {t}", s.t);
        let (th, w) = (s.qa[0], s.qda[0]);
        closed_form = closed_form
            .max(max_angle_diff(s.q.as_slice(), parallelogram(th).as_slice()))
            .max((s.velocity_map - SVector::from([1.0, -1.0, 1.0])).amax())
            .max((s.qd - SVector::from([w, -w, w])).amax());
    }
    println!(
        "four-bar, {} RK4 stages: the callback's state vs a stateless solve + velocity_map \
         {worst:.1e}, vs the parallelogram's closed form {closed_form:.1e}",
        seen.len()
    );
    assert!(
        worst <= 1e-12 && closed_form <= 1e-12,
        "{worst:e} {closed_form:e}"
    );

    // The five-bar (two independent coordinates) under gravity compensation from the assembled
    // configuration (`g = Eᵀ g_tree`, the controller's own velocity map), dopri5.
    let mut five = FiveBar::new();
    five.assembly_mode = Vector4::new(
        120f64.to_radians(),
        -1.198_730_308_535_33,
        60f64.to_radians(),
        1.198_730_308_535_33,
    );
    let sim = five.tracking(five.assembly_mode);
    let (seen, args) = (
        std::cell::RefCell::new(Vec::new()),
        std::cell::RefCell::new(Vec::new()),
    );
    let mut inner = sim.control(|s| {
        seen.borrow_mut().push(*s);
        five.gravity_torques_at(&s.q)
    });
    let control = |t: f64, qa: &Vector2<f64>, qda: &Vector2<f64>| {
        args.borrow_mut().push((t, *qa, *qda));
        inner(t, qa, qda)
    };
    let start = State::new(
        0.0,
        Vector2::new(120f64.to_radians(), 60f64.to_radians()),
        Vector2::new(0.2, -0.1),
    );
    let opts = Dopri5Options {
        rtol: 1e-10,
        atol: 1e-10,
        ..Dopri5Options::default()
    };
    let (end, stats) = dopri5(&sim, control, start, 1.0, &opts).unwrap();
    let (seen, args) = (seen.take(), args.take());
    assert_eq!(seen.len(), stats.evaluations);
    let worst = check(&five, &seen, &args);
    println!(
        "five-bar, {} dopri5 stages to θa = {:.3?}: the callback's state vs a stateless solve + \
         velocity_map {worst:.1e}",
        seen.len(),
        end.q.as_slice()
    );
    assert!(worst <= 1e-12, "{worst:e}");
}

/// The motor torque `a sin(ωt)` and the spring at B on the assembled state, integrated through
/// `Tracking::control`: bit for bit the trajectory of a closure that asks the tracker for the
/// state (`joint_state`) and of one that closes the loops itself (a second, independent warm
/// start), and within 1e-9 of RK4 on the open parallelogram's closed-form equation
/// `(2I + 1.5 m L²) θ̈ = −2 m g L cos θ + a sin(ωt) − k (θ − θ0) − c θ̇` (to 1e-12 over 3 s).
#[test]
fn a_time_dependent_force_matches_the_two_solve_closure_and_the_closed_form() {
    let (th0, w0, dt, steps) = (deg(-40.0), 0.0, 1e-3, 3000);
    let (a, cfg_a, ..) = run(Path::Assembled, th0, w0, dt, steps);
    let (b, cfg_b, ..) = run(Path::JointState, th0, w0, dt, steps);
    let (c, cfg_c, ..) = run(Path::TwoSolves, th0, w0, dt, steps);
    assert_eq!((a, cfg_a), (b, cfg_b), "control vs joint_state");
    let diff = (a.q - c.q).amax().max((a.qd - c.qd).amax());
    assert!(diff <= 1e-14, "control vs two solves: {diff:e}");
    assert!(max_angle_diff(cfg_a.as_slice(), cfg_c.as_slice()) <= 1e-14);

    // The closed form: E = (1, −1, 1), Eᵀ Q = −Q_B = −k (θ − θ0) − c θ̇ (θB = −θ, rest −θ0).
    let (l, m, i) = (FOUR_BAR_L, FOUR_BAR_M, FOUR_BAR_I);
    let f = |t: f64, th: f64, w: f64| {
        (-2.0 * m * G * l * th.cos() + motor(t)[0] - SPRING_K * (th - th0) - SPRING_C * w)
            / (2.0 * i + 1.5 * m * l * l)
    };
    let (mut th, mut w, mut lowest, mut highest) = (th0, w0, th0, th0);
    for k in 0..steps {
        let t = k as f64 * dt;
        let a1 = f(t, th, w);
        let (t2, w2) = (th + 0.5 * dt * w, w + 0.5 * dt * a1);
        let a2 = f(t + 0.5 * dt, t2, w2);
        let (t3, w3) = (th + 0.5 * dt * w2, w + 0.5 * dt * a2);
        let a3 = f(t + 0.5 * dt, t3, w3);
        let (t4, w4) = (th + dt * w3, w + dt * a3);
        let a4 = f(t + dt, t4, w4);
        th += dt / 6.0 * (w + 2.0 * (w2 + w3) + w4);
        w += dt / 6.0 * (a1 + 2.0 * (a2 + a3) + a4);
        (lowest, highest) = (lowest.min(th), highest.max(th));
    }
    let (dq, dv) = ((a.q[0] - th).abs(), (a.qd[0] - w).abs());
    println!(
        "four-bar with a motor 0.15 sin(3πt) N·m and a spring at B, RK4 1 ms to t = {:.1} s \
         (θD in [{:.1}°, {:.1}°]): control vs two solves {diff:.1e}; vs the closed form \
         |Δθ| = {dq:.1e} rad, |Δθ̇| = {dv:.1e} rad/s",
        a.t,
        lowest.to_degrees(),
        highest.to_degrees()
    );
    assert!(highest - lowest > deg(20.0), "it moves");
    assert!(dq <= 1e-12 && dv <= 1e-12, "{dq:e} {dv:e}");

    // The adaptive method too (FSAL: the closure at the same arguments gives the same τ).
    let opts = Dopri5Options {
        rtol: 1e-10,
        atol: 1e-10,
        ..Dopri5Options::default()
    };
    let start = State::new(0.0, Vector1::new(th0), Vector1::new(w0));
    let m1 = four_bar(th0);
    let sim = m1.tracking(parallelogram(th0));
    let control =
        sim.control(|s| motor(s.t) + s.independent_force(&spring_tree(&s.q, &s.qd, -th0)));
    let (x, stats) = dopri5(&sim, control, start, 1.0, &opts).unwrap();
    let [solves, maps, ..] = m1.take();
    let m2 = four_bar(th0);
    let sim2 = m2.tracking(parallelogram(th0));
    let warm = Cell::new(parallelogram(th0));
    let reference = |t: f64, qa: &Vector1<f64>, qda: &Vector1<f64>| {
        let mut q = warm.get();
        m2.solve_from(qa, &mut q)?;
        warm.set(q);
        let e = m2.velocity_map(&q)?;
        Ok::<_, DynamicsError>(motor(t) + spring_at_b(&e, &q, &(e * qda), -th0))
    };
    let (y, _) = dopri5(&sim2, reference, start, 1.0, &opts).unwrap();
    let [solves2, maps2, ..] = m2.take();
    println!(
        "dopri5 to 1 s ({} evaluations): control vs two solves |Δθ| {:.1e}; {solves} vs {solves2} \
         Newton runs, {maps} vs {maps2} velocity maps",
        stats.evaluations,
        (x.q - y.q).amax()
    );
    assert!((x.q - y.q).amax() <= 1e-14 && (x.qd - y.qd).amax() <= 1e-14);
    // One solve per evaluation but where two stages share θa (from rest, the start-step
    // probe's θa is the start's), against two.
    assert!(solves < stats.evaluations && maps == solves && solves2 >= 2 * solves);
}

/// An error returned by the callback ends the integration with that error, at the stage where
/// it occurs; a NaN torque is `NonFiniteAt` with the stage time; the tracker's own error (a dead
/// centre, before the callback is called) ends it too.
#[test]
fn errors_of_the_callback_end_the_integration() {
    let th0 = deg(-40.0);
    let m = four_bar(th0);
    let start = State::new(0.0, Vector1::new(th0), Vector1::new(0.0));
    let stop = DynamicsError::SingularActuation;

    // A supervisor that stops the run at t ≥ 0.05 (RK4, h = 0.01: the fifth step's last stage,
    // at t + h = 0.04 + 0.01).
    let sim = m.tracking(parallelogram(th0));
    let (calls, last) = (Cell::new(0usize), Cell::new(0.0f64));
    let control = sim.control(|s| {
        bump(&calls);
        last.set(s.t);
        if s.t >= 0.05 {
            Err(stop)
        } else {
            Ok(motor(s.t))
        }
    });
    assert_eq!(rk4(&sim, control, start, 0.01, 100), Err(stop));
    assert_eq!((calls.get(), last.get()), (4 * 5, 0.05));
    // The same through the adaptive and the symplectic integrators.
    let sim = m.tracking(parallelogram(th0));
    let control = sim.control(|s| if s.t > 0.3 { Err(stop) } else { Ok(motor(s.t)) });
    assert_eq!(
        dopri5(&sim, control, start, 1.0, &Dopri5Options::default()).map(|_| ()),
        Err(stop)
    );
    let sim = m.tracking(parallelogram(th0));
    let control = sim.control(|s| if s.t > 0.3 { Err(stop) } else { Ok(motor(s.t)) });
    assert_eq!(
        semi_implicit_euler(&sim, control, start, 1e-3, 1000),
        Err(stop)
    );

    // A torque that goes NaN at t ≥ 0.0125: RK4's stage time t = 0.01 + 0.005.
    let sim = m.tracking(parallelogram(th0));
    let control = sim.control(|s| Vector1::new(if s.t >= 0.0125 { f64::NAN } else { 0.0 }));
    let err = rk4(&sim, control, start, 0.01, 100).unwrap_err();
    assert_eq!(
        err,
        DynamicsError::NonFiniteAt {
            argument: "tau",
            index: 0,
            t: 0.01 + 0.005
        }
    );
    // A NaN in a `Result`'s `Ok` is no different.
    let sim = m.tracking(parallelogram(th0));
    let control = sim.control(|s| {
        Ok::<_, DynamicsError>(Vector1::new(if s.t >= 0.0125 { f64::NAN } else { 0.0 }))
    });
    assert_eq!(rk4(&sim, control, start, 0.01, 100).unwrap_err(), err);

    // At the flat dead centre θD = 0 the velocity map does not exist: the tracker's error,
    // before the callback sees a state.
    let sim = m.tracking(SVector::zeros());
    let calls = Cell::new(0usize);
    let control = sim.control(|_| {
        bump(&calls);
        Vector1::new(0.0)
    });
    let flat = State::new(0.0, Vector1::new(0.0), Vector1::new(0.0));
    assert_eq!(
        rk4(&sim, control, flat, 0.01, 10),
        Err(DynamicsError::SingularConstraint)
    );
    assert_eq!(calls.get(), 0);
    // `assembled` called directly checks its inputs before solving: a NaN is `NonFinite`
    // naming it (the integrators never pass one: they report a NaN state at its stage time),
    // and leaves the warm start as it was.
    let sim = m.tracking(parallelogram(th0));
    m.take();
    let (qa, nan) = (Vector1::new(th0), Vector1::new(f64::NAN));
    let non_finite = |argument| Err(DynamicsError::NonFinite { argument, index: 0 });
    assert_eq!(sim.assembled(0.0, &nan, &qa).map(|_| ()), non_finite("q"));
    assert_eq!(sim.assembled(0.0, &qa, &nan).map(|_| ()), non_finite("qd"));
    assert_eq!(
        (m.take(), sim.configuration()),
        ([0; 4], parallelogram(th0))
    );
    assert!(sim.assembled(0.0, &qa, &qa).is_ok());
}

/// A call at the `θa` of the last solve reuses it without calling a loop kernel, and returns
/// what a fresh warm start from that solution returns (the old behaviour) bit for bit; another
/// `θa`, or `set_configuration`, solves again.
#[test]
fn a_repeated_theta_a_reuses_the_solve_bit_for_bit() {
    let th0 = deg(-40.0);
    let m = four_bar(th0);
    let sim = m.tracking(parallelogram(th0 + 0.01));
    let (qa, qda) = (Vector1::new(th0 - 0.02), Vector1::new(0.7));
    let first = sim.solve(&qa).unwrap();
    let (q1, qd1) = sim.joint_state(&qa, &qda).unwrap();
    assert!(first.iterations > 0);
    assert_eq!(m.take()[..2], [1, 1]);
    let again = sim.solve(&qa).unwrap();
    let (q2, qd2) = sim.joint_state(&qa, &qda).unwrap();
    let s = sim.assembled(0.5, &qa, &qda).unwrap();
    assert_eq!(m.take(), [0; 4], "no kernel calls");
    let fresh = m.tracking(first.q);
    let reference = fresh.solve(&qa).unwrap();
    assert_eq!((again, q2, qd2), (reference, q1, qd1));
    assert_eq!(reference.iterations, 0);
    assert_eq!(
        (s.q, s.qd, s.velocity_map),
        (q1, qd1, m.velocity_map(&q1).unwrap())
    );
    // −0.0 is not 0.0, another θa is another solve, and set_configuration forgets.
    m.take();
    let zero = m.tracking(parallelogram(0.3));
    let _ = zero.solve(&Vector1::new(0.3));
    let _ = zero.solve(&Vector1::new(0.3 + 1e-16));
    sim.set_configuration(first.q);
    let _ = sim.solve(&qa);
    assert_eq!(m.take()[0], 3);
    let flat = m.tracking(parallelogram(0.0));
    let _ = flat.solve(&Vector1::new(0.0));
    let _ = flat.solve(&Vector1::new(-0.0));
    assert_eq!(m.take()[0], 2);
}
