//! The state a closed-loop simulation's control callback sees at each integrator stage, and what
//! it costs: the four-bar (one independent coordinate) and the five-bar (two) of issue 3.
//!
//! The loop solves and velocity maps are counted by [`Counted`], a wrapper that implements
//! `ClosedMechanism` by forwarding to the generated type and counting its `assemble` (one
//! Newton run each), `velocity_map` (one factorisation of `Φp` each) and loop-kernel calls.

mod common;

use std::cell::Cell;

use cogdyn::DynamicsError;
use cogdyn::closed::{Assembly, ClosedMechanism, LoopKernels, LoopOptions, Partition, TreeKernels};
use cogdyn::integrate::{State, rk4};
use cogdyn::nalgebra::{SMatrix, SVector, Vector1};
use common::checks::max_angle_diff;

#[path = "shared/mechanisms.rs"]
mod mechanisms;
use mechanisms::FourBar;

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
    // Today: the closure's solve and forward dynamics' own (warm-started from the first, so 0
    // Newton iterations), and three velocity maps (joint_state's, the closure's, forward
    // dynamics').
    assert_eq!((solves, maps), (2 * n, 3 * n));
}
