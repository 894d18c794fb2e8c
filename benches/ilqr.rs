//! One iLQR iteration of the acrobot swing-up (`examples/acrobot/mod.rs`, the model and solver of
//! `examples/acrobot_ilqr.rs`), with the discrete dynamics linearised from the generated
//! `forward_dynamics_derivatives` against the same iteration linearised by central finite
//! differences of `forward_dynamics` (ten calls per step instead of one derivative call).
//!
//! ```text
//! cargo bench -p cogdyn-benches --bench ilqr                                          # both groups
//! cargo bench -p cogdyn-benches --bench ilqr -- --measurement-time 3 --warm-up-time 1 # a shorter run
//! ```
//!
//! - `ilqr/linearize/{generated,finite_difference}`: the linearisation along the whole
//!   trajectory (400 steps), i.e. the derivative evaluations of one backward pass.
//! - `ilqr/iteration/{generated,finite_difference}`: the whole iteration (linearisation,
//!   backward pass, line-search rollouts) from the same nominal trajectory; the copy of the
//!   solver state each iteration starts from is made outside the timed routine.
//!
//! The nominal trajectory is the one after ten iterations from zero torque (mid swing-up).

#[path = "../examples/acrobot/mod.rs"]
mod acrobot;

use std::hint::black_box;

use acrobot::{FD_STEP, Ilqr, Linearization, Problem};
use criterion::{BatchSize, Criterion, criterion_group, criterion_main};

const METHODS: [(&str, Linearization); 2] = [
    ("generated", Linearization::Generated),
    (
        "finite_difference",
        Linearization::FiniteDifference { h: FD_STEP },
    ),
];

fn nominal() -> Ilqr {
    let problem = Problem::swing_up();
    let mut solver = Ilqr::new(problem, vec![0.0; problem.steps]).expect("rollout");
    for _ in 0..10 {
        solver.iterate(Linearization::Generated).expect("iteration");
    }
    // Both linearisations take the same step from here.
    let steps = METHODS.map(|(_, how)| {
        let mut s = solver.clone();
        let it = s.iterate(how).expect("iteration");
        (it.alpha, it.cost)
    });
    assert_eq!(steps[0].0, steps[1].0, "same line-search step");
    assert!(
        (steps[0].1 - steps[1].1).abs() <= 1e-6 * steps[0].1,
        "same cost"
    );
    solver
}

fn ilqr(c: &mut Criterion) {
    let solver = nominal();
    let mut g = c.benchmark_group("ilqr/linearize");
    for (name, how) in METHODS {
        let mut s = solver.clone();
        g.bench_function(name, |b| b.iter(|| s.linearize(black_box(how))));
    }
    g.finish();
    let mut g = c.benchmark_group("ilqr/iteration");
    for (name, how) in METHODS {
        g.bench_function(name, |b| {
            b.iter_batched(
                || solver.clone(),
                |mut s| s.iterate(black_box(how)).map(|it| (it, s)),
                BatchSize::SmallInput,
            )
        });
    }
    g.finish();
}

criterion_group!(benches, ilqr);
criterion_main!(benches);
