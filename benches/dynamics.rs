//! Criterion benchmarks of the generated dynamics: inverse dynamics, mass matrix, bias, forward
//! dynamics and, for the closed loops, the configuration solve (warm-started, cold, and the
//! stateless `solve` that walks from `assembly_mode` by continuation), over
//! the seeded random states of `benches/common/mod.rs` (the models are defined there with
//! `cog_mechanism!`: two_link, four_bar and five_bar number for number as in the examples, and
//! the 7-DOF Panda from `models/panda.urdf` with its fingers locked).
//!
//! ```text
//! cargo bench -p cogdyn-benches --bench dynamics                 # everything
//! cargo bench -p cogdyn-benches --bench dynamics -- two_link/    # one model (two_link, panda, four_bar, five_bar)
//! cargo bench -p cogdyn-benches --bench dynamics -- batch/       # Panda over 4096 states: f64 calls vs F64x4 lanes
//! cargo bench -p cogdyn-benches --bench dynamics -- panda          # the Panda with constant and with runtime inertial parameters
//! cargo bench -p cogdyn-benches --bench dynamics -- derivatives    # the closed loops' derivatives (ClosedDerivatives)
//! ```
//!
//! Each iteration is one call on the next state (cycling through all of them), so criterion's
//! time is ns per call. The side-by-side comparison with Pinocchio is
//! `scripts/bench_vs_pinocchio.sh` (`docs/performance.md`).

mod common;

use std::hint::black_box;

use cogdyn::Mechanism;
use cogdyn::closed::{ClosedDerivatives, ClosedMechanism};
use cogdyn::cog_mechanism;
use criterion::{Criterion, criterion_group, criterion_main};

/// Times `f` on the states in turn: one state per iteration.
fn cycle<S, R>(c: &mut Criterion, id: &str, states: &[S], f: impl Fn(&S) -> R) {
    c.bench_function(id, |b| {
        let mut i = 0;
        b.iter(|| {
            i = if i + 1 == states.len() { 0 } else { i + 1 };
            f(black_box(&states[i]))
        })
    });
}

/// The `Mechanism` kernels of an open chain: inverse dynamics, mass matrix, bias, forward
/// dynamics.
fn tree<const N: usize>(
    c: &mut Criterion,
    name: &str,
    m: &impl Mechanism<f64, N>,
    st: &[common::TreeState<N>],
) {
    cycle(c, &format!("{name}/inverse_dynamics"), st, |s| {
        m.inverse_dynamics(&s.q, &s.qd, &s.qdd)
    });
    cycle(c, &format!("{name}/mass_matrix"), st, |s| {
        m.mass_matrix(&s.q)
    });
    cycle(c, &format!("{name}/bias"), st, |s| m.bias(&s.q, &s.qd));
    cycle(c, &format!("{name}/forward_dynamics"), st, |s| {
        m.forward_dynamics(&s.q, &s.qd, &s.tau)
    });
}

cog_mechanism! {
    /// `common::Panda` with its inertial parameters a runtime field (the file's values): what
    /// `#[cogdyn(inertial_parameters = runtime)]` costs (`panda_runtime_inertia/*` beside
    /// `panda/*`).
    #[cogdyn(inertial_parameters = runtime, derivatives = false)]
    pub struct PandaRuntimeInertia;
    urdf: "models/panda.urdf";
    root: "panda_link0";
    lock: { panda_finger_joint1: 0.0, panda_finger_joint2: 0.0 };
    frames: [panda_hand_tcp];
    param g = 9.81;
    gravity: [0.0, 0.0, -g];
}

fn open_chains(c: &mut Criterion) {
    let m = common::two_link();
    tree(c, "two_link", &m, &common::two_link_states(&m));
    // The 7-DOF Panda from models/panda.urdf, fingers locked.
    let m = common::panda();
    let states = common::panda_states(&m);
    tree(c, "panda", &m, &states);
    let m = PandaRuntimeInertia::new();
    tree(c, "panda_runtime_inertia", &m, &states);
}

/// The closed-loop functions of one model: at a closed configuration (`*_at`), the cut tree's
/// kernels, and the position solve.
macro_rules! closed_loop {
    ($c:expr, $name:literal, $m:expr, $states:expr, $nominal:expr) => {{
        let c: &mut Criterion = &mut *$c;
        let m = $m;
        let st = $states(&m);
        let nominal = $nominal;
        cycle(c, concat!($name, "/inverse_dynamics"), &st, |s| {
            m.inverse_dynamics_at(&s.q, &s.qda, &s.qdda)
        });
        cycle(c, concat!($name, "/mass_matrix"), &st, |s| {
            m.mass_matrix_at(&s.q)
        });
        cycle(c, concat!($name, "/bias"), &st, |s| m.bias_at(&s.q, &s.qda));
        cycle(c, concat!($name, "/forward_dynamics"), &st, |s| {
            m.forward_dynamics_at(&s.q, &s.qda, &s.tau_act)
        });
        cycle(c, concat!($name, "/solve_warm"), &st, |s| {
            m.assemble(&s.qa, &s.warm)
        });
        cycle(c, concat!($name, "/solve_cold"), &st, |s| {
            m.assemble(&s.qa, &nominal)
        });
        // The stateless solve: continuation from `assembly_mode` (the cold start's nominal
        // assembly) to each state; a failure would stop the bench.
        let mut stateless = m;
        stateless.assembly_mode = nominal;
        cycle(c, concat!($name, "/solve_stateless"), &st, |s| {
            stateless
                .solve(&s.qa)
                .expect("the benchmark states are reachable")
        });
        cycle(
            c,
            concat!($name, "/generalized_forces_derivatives"),
            &st,
            |s| m.generalized_forces_derivatives_at(&s.q, &s.qda, &s.qdda),
        );
        cycle(
            c,
            concat!($name, "/forward_dynamics_derivatives"),
            &st,
            |s| m.forward_dynamics_derivatives_at(&s.q, &s.qda, &s.tau_act),
        );
        cycle(c, concat!($name, "/tree_inverse_dynamics"), &st, |s| {
            m.tree_inverse_dynamics(&s.q, &s.qd, &s.qdd)
        });
        cycle(c, concat!($name, "/tree_mass_matrix"), &st, |s| {
            m.tree_mass_matrix(&s.q)
        });
        cycle(c, concat!($name, "/tree_bias"), &st, |s| {
            m.tree_bias(&s.q, &s.qd)
        });
        cycle(c, concat!($name, "/tree_forward_dynamics"), &st, |s| {
            m.tree_forward_dynamics(&s.q, &s.qd, &s.tau_tree)
        });
    }};
}

fn closed_loops(c: &mut Criterion) {
    closed_loop!(
        c,
        "four_bar",
        common::four_bar(),
        common::four_bar_states,
        common::four_bar_nominal()
    );
    closed_loop!(
        c,
        "five_bar",
        common::five_bar(),
        common::five_bar_states,
        common::five_bar_nominal()
    );
}

/// Batch throughput: the Panda's `τ`, `H` and `B` over 4096 states, one state per scalar call
/// or four per `F64x4` call (`batch/panda/<kernel>/{f64,f64x4}`). Criterion reports the time of
/// the whole pass, so the two ids compare per state directly.
fn batch(c: &mut Criterion) {
    use cogdyn::nalgebra::SVector;
    use cogdyn::simd::F64x4;
    const STATES: usize = 4096;
    let m = common::panda();
    let ml = common::Panda::<F64x4> {
        g: F64x4::from([common::GRAVITY; 4]),
    };
    let mut rng = common::Rng::new(common::SEED ^ 0xBA7C);
    let st: Vec<[SVector<f64, 7>; 3]> = (0..STATES)
        .map(|_| {
            [
                rng.vector(-2.8, 2.8),
                rng.vector(-2.0, 2.0),
                rng.vector(-5.0, 5.0),
            ]
        })
        .collect();
    let lanes: Vec<[SVector<F64x4, 7>; 3]> = st
        .chunks(4)
        .map(|c| {
            std::array::from_fn(|k| {
                SVector::from_fn(|i, _| {
                    F64x4::from([c[0][k][i], c[1][k][i], c[2][k][i], c[3][k][i]])
                })
            })
        })
        .collect();
    let mut g = c.benchmark_group("batch/panda");
    g.throughput(criterion::Throughput::Elements(STATES as u64));
    g.bench_function("inverse_dynamics/f64", |b| {
        b.iter(|| {
            for s in &st {
                black_box(m.inverse_dynamics(black_box(&s[0]), &s[1], &s[2]));
            }
        })
    });
    g.bench_function("inverse_dynamics/f64x4", |b| {
        b.iter(|| {
            for s in &lanes {
                black_box(ml.inverse_dynamics(black_box(&s[0]), &s[1], &s[2]));
            }
        })
    });
    g.bench_function("mass_matrix/f64", |b| {
        b.iter(|| {
            for s in &st {
                black_box(m.mass_matrix(black_box(&s[0])));
            }
        })
    });
    g.bench_function("mass_matrix/f64x4", |b| {
        b.iter(|| {
            for s in &lanes {
                black_box(ml.mass_matrix(black_box(&s[0])));
            }
        })
    });
    g.bench_function("bias/f64", |b| {
        b.iter(|| {
            for s in &st {
                black_box(m.bias(black_box(&s[0]), &s[1]));
            }
        })
    });
    g.bench_function("bias/f64x4", |b| {
        b.iter(|| {
            for s in &lanes {
                black_box(ml.bias(black_box(&s[0]), &s[1]));
            }
        })
    });
    g.finish();
}

criterion_group!(benches, open_chains, closed_loops, batch);
criterion_main!(benches);
