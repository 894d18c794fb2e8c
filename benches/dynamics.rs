//! Criterion benchmarks of the generated dynamics: inverse dynamics, mass matrix, bias, forward
//! dynamics and, for the closed loops, the configuration solve (warm-started and cold), over
//! the seeded random states of `benches/common/mod.rs` (the models are defined there with
//! `cog_mechanism!`: two_link, four_bar and five_bar number for number as in the examples, and
//! the 7-DOF Panda from `models/panda.urdf` with its fingers locked).
//!
//! ```text
//! cargo bench --bench dynamics                 # everything
//! cargo bench --bench dynamics -- two_link/    # one model (two_link, panda, four_bar, five_bar)
//! ```
//!
//! Each iteration is one call on the next state (cycling through all of them), so criterion's
//! time is ns per call. The side-by-side comparison with Pinocchio is
//! `scripts/bench_vs_pinocchio.sh` (`docs/performance.md`).

mod common;

use std::hint::black_box;

use cogdyn::Mechanism;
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

fn open_chains(c: &mut Criterion) {
    let m = common::two_link();
    tree(c, "two_link", &m, &common::two_link_states(&m));
    // The 7-DOF Panda from models/panda.urdf, fingers locked.
    let m = common::panda();
    tree(c, "panda", &m, &common::panda_states(&m));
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

criterion_group!(benches, open_chains, closed_loops);
criterion_main!(benches);
