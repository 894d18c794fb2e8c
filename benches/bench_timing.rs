//! The Rust side of `scripts/bench_vs_pinocchio.sh` (see `docs/performance.md`).
//!
//! ```text
//! cargo run --release -p cogdyn-benches --bin bench_timing -- states DIR
//!     writes DIR/<model>.csv: the seeded benchmark states and cogdyn's results for them
//!     (the C++ side reads them, checks Pinocchio against them and times the same calls), and
//!     for the open chains that have derivative methods DIR/<model>.derivatives.csv: cogdyn's
//!     derivatives at the same states
//! cargo run --release -p cogdyn-benches --bin bench_timing -- time SAMPLES OUT.csv [MODEL...]
//!     appends `model,function,algorithm,ns` rows: SAMPLES samples of ns per call
//! ```
//!
//! A sample is `reps` passes over all states (`reps` calibrated to about 2 ms per sample), the
//! same loop as `scripts/pinocchio_bench.cpp`; `std::hint::black_box` on every input and result.
//! The models and states are `benches/common/mod.rs` (the criterion benchmarks use them too).
//!
//! Models: two_link, panda and the synthetic scaling models chain8, chain16, chain32, tree31
//! (`benches/common/synthetic.rs`, release builds only; open chains: any `cogdyn::Mechanism`,
//! see [`Derivatives`]; chain32 is built with `#[cogdyn(derivatives = false)]` and has no
//! derivative rows), four_bar and five_bar (closed loops, no derivative methods), and the
//! floating-base robots solo12 and panda_floating (`benches/common/floating.rs`, release builds
//! only; `cogdyn::FloatingMechanism`, `q` of `NQ = NV + 1` entries with a unit quaternion, no
//! derivative rows; their states files say `nq=NQ base=floating`). Adding an
//! open chain is one `tree_model!` line in `models()` below (with its gravity vector, as the
//! C++ side must set it), one type in the `derivatives!` (or `no_derivatives!`) list, plus a
//! row in the script's `MODELS` table; its states file names the coordinates (`joints=`), which
//! the C++ side checks against its model, and says whether it has derivatives (`derivatives=`).

mod common;
// The scaling models are large (tree31, chain32: 12 s and 34 s of release build alone): only the
// optimised build that the benchmark script runs compiles them, not `cargo test`'s debug one.
#[cfg(not(debug_assertions))]
#[path = "common/synthetic.rs"]
mod synthetic;
// The floating-base robots likewise (Solo-12: 12 joints on a free-flyer).
#[cfg(not(debug_assertions))]
#[path = "common/floating.rs"]
mod floating;

use std::fmt::Write as _;
use std::hint::black_box;
use std::io::Write as _;
use std::path::Path;
use std::time::Instant;

#[cfg(not(debug_assertions))]
use cogdyn::FloatingMechanism;
use cogdyn::closed::ClosedMechanism;
use cogdyn::nalgebra::{SMatrix, SVector};
use cogdyn::{DynamicsError, Mechanism};
use common::TreeState;

/// Target length of one sample in ns (same constant as the C++ side).
const SAMPLE_NS: f64 = 2e6;

/// ns per call over `reps` passes over `states`.
fn sample<S, R>(states: &[S], reps: usize, f: &impl Fn(&S) -> R) -> f64 {
    let t0 = Instant::now();
    for _ in 0..reps {
        for s in states {
            black_box(f(black_box(s)));
        }
    }
    t0.elapsed().as_nanos() as f64 / (reps * states.len()) as f64
}

struct Timer {
    samples: usize,
    out: String,
}

impl Timer {
    fn time<S, R>(&mut self, model: &str, function: &str, states: &[S], f: impl Fn(&S) -> R) {
        sample(states, 1, &f); // warm-up
        let per = sample(states, 1, &f);
        let reps = ((SAMPLE_NS / (per * states.len() as f64)) as usize).max(1);
        for _ in 0..self.samples {
            let ns = sample(states, reps, &f);
            writeln!(self.out, "{model},{function},cogdyn,{ns:.3}").unwrap();
        }
    }
}

fn join(v: impl IntoIterator<Item = f64>) -> String {
    v.into_iter()
        .map(|x| format!("{x:e}"))
        .collect::<Vec<_>>()
        .join(",")
}

fn names(prefix: &str, n: usize) -> String {
    (0..n)
        .map(|i| format!("{prefix}{i}"))
        .collect::<Vec<_>>()
        .join(",")
}

/// The states file of a model; `rows` are (q, qd, qdd, tau, H, bias, tau_act). `joints`: the
/// coordinate names, for the C++ side to check its joint order (open chains). `derivatives`:
/// a `<model>.derivatives.csv` comes with it (the C++ side then checks and times them).
/// `NQ`: the length of `q`, `N` for every model but a floating base (`NQ = N + 1`, the first
/// line then also says `nq=NQ base=floating`, and `joints` are the joints after the free-flyer).
#[allow(clippy::type_complexity, clippy::too_many_arguments)]
fn write_states<const NQ: usize, const N: usize, const A: usize>(
    dir: &Path,
    model: &str,
    closed: bool,
    derivatives: bool,
    gravity: [f64; 3],
    joints: Option<&[&str]>,
    actuated: &[usize; A],
    rows: &[(
        SVector<f64, NQ>,
        SVector<f64, N>,
        SVector<f64, N>,
        SVector<f64, N>,
        SMatrix<f64, N, N>,
        SVector<f64, N>,
        SVector<f64, A>,
    )],
) {
    let mut s = String::new();
    let act: Vec<String> = actuated.iter().map(|i| i.to_string()).collect();
    write!(
        s,
        "# nv={N} nact={A} closed={} derivatives={} gravity={} actuated={}",
        closed as u8,
        derivatives as u8,
        join(gravity),
        act.join(",")
    )
    .unwrap();
    if let Some(j) = joints {
        write!(s, " joints={}", j.join(",")).unwrap();
    }
    if NQ != N {
        write!(s, " nq={NQ} base=floating").unwrap();
    }
    writeln!(s).unwrap();
    let header = [
        names("q", NQ),
        names("qd", N),
        names("qdd", N),
        names("tau", N),
        names("h", N * N),
        names("bias", N),
        names("tau_act", A),
    ];
    writeln!(s, "{}", header.join(",")).unwrap();
    for (q, qd, qdd, tau, h, b, ta) in rows {
        let fields = [
            join(q.iter().copied()),
            join(qd.iter().copied()),
            join(qdd.iter().copied()),
            join(tau.iter().copied()),
            join(common::row_major(h)),
            join(b.iter().copied()),
            join(ta.iter().copied()),
        ];
        writeln!(s, "{}", fields.join(",")).unwrap();
    }
    let path = dir.join(format!("{model}.csv"));
    std::fs::write(&path, s).unwrap_or_else(|e| panic!("cannot write {}: {e}", path.display()));
}

/// The derivative methods of a generated tree (inherent methods, not part of
/// `cogdyn::Mechanism`), so that the open-chain functions below can stay generic. A model built
/// with `#[cogdyn(derivatives = false)]` has none: `AVAILABLE` is false and nothing calls them.
trait Derivatives<const N: usize>: Mechanism<f64, N> {
    const AVAILABLE: bool = true;
    /// `(∂τ/∂q, ∂τ/∂q̇)`: `inverse_dynamics_derivatives`.
    fn id_derivatives(
        &self,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        qdd: &SVector<f64, N>,
    ) -> (SMatrix<f64, N, N>, SMatrix<f64, N, N>);
    /// `(∂q̈/∂q, ∂q̈/∂q̇, H⁻¹)`: `forward_dynamics_derivatives`.
    #[allow(clippy::type_complexity)]
    fn fd_derivatives(
        &self,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        tau: &SVector<f64, N>,
    ) -> Result<(SMatrix<f64, N, N>, SMatrix<f64, N, N>, SMatrix<f64, N, N>), DynamicsError>;
    /// `C(q, q̇)`: `coriolis_matrix`.
    fn coriolis(&self, q: &SVector<f64, N>, qd: &SVector<f64, N>) -> SMatrix<f64, N, N>;
}

macro_rules! derivatives {
    ($($(#[$attr:meta])* $ty:ty, $n:expr;)*) => {$(
        $(#[$attr])*
        impl Derivatives<$n> for $ty {
            #[inline]
            fn id_derivatives(
                &self,
                q: &SVector<f64, $n>,
                qd: &SVector<f64, $n>,
                qdd: &SVector<f64, $n>,
            ) -> (SMatrix<f64, $n, $n>, SMatrix<f64, $n, $n>) {
                self.inverse_dynamics_derivatives(q, qd, qdd)
            }
            #[inline]
            fn fd_derivatives(
                &self,
                q: &SVector<f64, $n>,
                qd: &SVector<f64, $n>,
                tau: &SVector<f64, $n>,
            ) -> Result<
                (SMatrix<f64, $n, $n>, SMatrix<f64, $n, $n>, SMatrix<f64, $n, $n>),
                DynamicsError,
            > {
                self.forward_dynamics_derivatives(q, qd, tau)
            }
            #[inline]
            fn coriolis(&self, q: &SVector<f64, $n>, qd: &SVector<f64, $n>) -> SMatrix<f64, $n, $n> {
                self.coriolis_matrix(q, qd)
            }
        }
    )*};
}

/// For a model built with `#[cogdyn(derivatives = false)]`: no rows, no derivatives file.
macro_rules! no_derivatives {
    ($($(#[$attr:meta])* $ty:ty, $n:expr;)*) => {$(
        $(#[$attr])*
        impl Derivatives<$n> for $ty {
            const AVAILABLE: bool = false;
            fn id_derivatives(
                &self,
                _: &SVector<f64, $n>,
                _: &SVector<f64, $n>,
                _: &SVector<f64, $n>,
            ) -> (SMatrix<f64, $n, $n>, SMatrix<f64, $n, $n>) {
                unreachable!("built with #[cogdyn(derivatives = false)]")
            }
            fn fd_derivatives(
                &self,
                _: &SVector<f64, $n>,
                _: &SVector<f64, $n>,
                _: &SVector<f64, $n>,
            ) -> Result<
                (SMatrix<f64, $n, $n>, SMatrix<f64, $n, $n>, SMatrix<f64, $n, $n>),
                DynamicsError,
            > {
                unreachable!("built with #[cogdyn(derivatives = false)]")
            }
            fn coriolis(&self, _: &SVector<f64, $n>, _: &SVector<f64, $n>) -> SMatrix<f64, $n, $n> {
                unreachable!("built with #[cogdyn(derivatives = false)]")
            }
        }
    )*};
}

derivatives! {
    common::TwoLink<f64>, 2;
    common::Panda<f64>, 7;
    #[cfg(not(debug_assertions))]
    synthetic::Chain8<f64>, 8;
    #[cfg(not(debug_assertions))]
    synthetic::Chain16<f64>, 16;
    #[cfg(not(debug_assertions))]
    synthetic::Tree31<f64>, 31;
}

no_derivatives! {
    // Straight-line derivatives of a 32-joint chain take minutes to compile.
    #[cfg(not(debug_assertions))]
    synthetic::Chain32<f64>, 32;
}

/// The derivatives file of an open chain, row by row the states of `<model>.csv`: cogdyn's
/// `inverse_dynamics_derivatives` at `(q, qd, qdd)`, `forward_dynamics_derivatives` at
/// `(q, qd, tau)` (the file's `tau`, so `q̈` is the file's `qdd`) and `coriolis_matrix` at
/// `(q, qd)`, each `N × N` row-major (entry `(i, k)` = `∂out_i/∂in_k`). `rows` are
/// (q, qd, qdd, tau).
#[allow(clippy::type_complexity)]
fn write_derivatives<const N: usize, M: Derivatives<N>>(
    dir: &Path,
    model: &str,
    m: &M,
    rows: &[(
        SVector<f64, N>,
        SVector<f64, N>,
        SVector<f64, N>,
        SVector<f64, N>,
    )],
) {
    let mut s = String::new();
    writeln!(s, "# nv={N} states={}", rows.len()).unwrap();
    let header = [
        names("dtau_dq", N * N),
        names("dtau_dqd", N * N),
        names("dqdd_dq", N * N),
        names("dqdd_dqd", N * N),
        names("minv", N * N),
        names("coriolis", N * N),
    ];
    writeln!(s, "{}", header.join(",")).unwrap();
    for (q, qd, qdd, tau) in rows {
        let (dq, dqd) = m.id_derivatives(q, qd, qdd);
        let (aq, aqd, minv) = m
            .fd_derivatives(q, qd, tau)
            .unwrap_or_else(|e| panic!("{model}: forward_dynamics_derivatives: {e:?}"));
        let c = m.coriolis(q, qd);
        let fields = [dq, dqd, aq, aqd, minv, c].map(|x| join(common::row_major(&x)));
        writeln!(s, "{}", fields.join(",")).unwrap();
    }
    let path = dir.join(format!("{model}.derivatives.csv"));
    std::fs::write(&path, s).unwrap_or_else(|e| panic!("cannot write {}: {e}", path.display()));
}

/// An open chain: the `Mechanism` trait's kernels (inverse dynamics, H, bias, forward dynamics)
/// and, where the model has them, the derivatives.
fn tree_states<const N: usize, M: Derivatives<N>>(
    dir: &Path,
    model: &str,
    gravity: [f64; 3],
    m: &M,
    states: &[TreeState<N>],
) {
    let actuated: [usize; N] = std::array::from_fn(|i| i);
    let rows: Vec<_> = states
        .iter()
        .map(|s| {
            let tau = m.inverse_dynamics(&s.q, &s.qd, &s.qdd);
            let (h, b) = (m.mass_matrix(&s.q), m.bias(&s.q, &s.qd));
            (s.q, s.qd, s.qdd, tau, h, b, tau)
        })
        .collect();
    write_states(
        dir,
        model,
        false,
        M::AVAILABLE,
        gravity,
        Some(&M::JOINT_NAMES[..]),
        &actuated,
        &rows,
    );
    if !M::AVAILABLE {
        return;
    }
    let inputs: Vec<_> = rows
        .iter()
        .map(|&(q, qd, qdd, tau, ..)| (q, qd, qdd, tau))
        .collect();
    write_derivatives(dir, model, m, &inputs);
}

fn tree_time<const N: usize, M: Derivatives<N>>(
    t: &mut Timer,
    model: &str,
    m: &M,
    states: &[TreeState<N>],
) {
    t.time(model, "inverse_dynamics", states, |s| {
        m.inverse_dynamics(&s.q, &s.qd, &s.qdd)
    });
    t.time(model, "mass_matrix", states, |s| m.mass_matrix(&s.q));
    t.time(model, "bias", states, |s| m.bias(&s.q, &s.qd));
    t.time(model, "forward_dynamics", states, |s| {
        m.forward_dynamics(&s.q, &s.qd, &s.tau)
    });
    if !M::AVAILABLE {
        return;
    }
    t.time(model, "inverse_dynamics_derivatives", states, |s| {
        m.id_derivatives(&s.q, &s.qd, &s.qdd)
    });
    t.time(model, "forward_dynamics_derivatives", states, |s| {
        m.fd_derivatives(&s.q, &s.qd, &s.tau)
    });
    t.time(model, "coriolis_matrix", states, |s| {
        m.coriolis(&s.q, &s.qd)
    });
}

/// A floating-base robot: its states file (`joints` = the joints after the free-flyer, `tau`
/// from `inverse_dynamics`, as for the open chains), after checking here that cogdyn's
/// `forward_dynamics(q, v, tau)` returns the state's `a` (to 1e-9 relative: the C++ side checks
/// aba against the same `a`).
#[cfg(not(debug_assertions))]
fn floating_states<const NQ: usize, const NV: usize, const NJ: usize>(
    dir: &Path,
    model: &str,
    gravity: [f64; 3],
    m: &impl FloatingMechanism<f64, NQ, NV>,
    joints: &[&str; NJ],
    states: &[floating::FloatingState<NQ, NV>],
) {
    let actuated: [usize; NV] = std::array::from_fn(|i| i);
    let mut worst = 0.0f64;
    let rows: Vec<_> = states
        .iter()
        .map(|s| {
            let tau = m.inverse_dynamics(&s.q, &s.v, &s.a);
            let (h, b) = (m.mass_matrix(&s.q), m.bias(&s.q, &s.v));
            let a = m
                .forward_dynamics(&s.q, &s.v, &tau)
                .unwrap_or_else(|e| panic!("{model}: forward_dynamics: {e:?}"));
            worst = worst.max((a - s.a).amax() / s.a.amax().max(1e-12));
            (s.q, s.v, s.a, tau, h, b, tau)
        })
        .collect();
    assert!(
        worst < 1e-9,
        "{model}: forward_dynamics(inverse_dynamics(a)) differs from a by {worst:e} relative"
    );
    println!("{model}: forward_dynamics round trip, max rel. difference {worst:.1e}");
    write_states(
        dir,
        model,
        false,
        false,
        gravity,
        Some(&joints[..]),
        &actuated,
        &rows,
    );
}

#[cfg(not(debug_assertions))]
fn floating_time<const NQ: usize, const NV: usize>(
    t: &mut Timer,
    model: &str,
    m: &impl FloatingMechanism<f64, NQ, NV>,
    states: &[floating::FloatingState<NQ, NV>],
) {
    t.time(model, "inverse_dynamics", states, |s| {
        m.inverse_dynamics(&s.q, &s.v, &s.a)
    });
    t.time(model, "mass_matrix", states, |s| m.mass_matrix(&s.q));
    t.time(model, "bias", states, |s| m.bias(&s.q, &s.v));
    t.time(model, "forward_dynamics", states, |s| {
        m.forward_dynamics(&s.q, &s.v, &s.tau)
    });
}

/// Every benchmark model: (name, write its states, time it).
fn models() -> Vec<(&'static str, Writer, Runner)> {
    let mut v: Vec<(&'static str, Writer, Runner)> = Vec::new();

    // An open chain: the `Mechanism` trait's kernels (inverse dynamics, H, bias, forward
    // dynamics) and, where the model has them, the derivatives (`Derivatives`); `$gravity` is
    // the gravity vector the C++ side sets.
    macro_rules! tree_model {
        ($name:expr, $m:expr, $states:expr, $gravity:expr) => {{
            let m = $m;
            let states = $states(&m);
            let (m2, s2) = (m.clone(), states.clone());
            v.push((
                $name,
                Box::new(move |dir: &Path| tree_states(dir, $name, $gravity, &m, &states)),
                Box::new(move |t: &mut Timer| tree_time(t, $name, &m2, &s2)),
            ));
        }};
    }

    // A floating-base robot: the `FloatingMechanism` kernels (inverse dynamics, H, bias,
    // forward dynamics); no derivatives.
    #[cfg(not(debug_assertions))]
    macro_rules! floating_model {
        ($name:expr, $m:expr, $states:expr, $joints:expr, $gravity:expr) => {{
            let m = $m;
            let states = $states(&m);
            let (m2, s2) = (m.clone(), states.clone());
            v.push((
                $name,
                Box::new(move |dir: &Path| {
                    floating_states(dir, $name, $gravity, &m, &$joints, &states)
                }),
                Box::new(move |t: &mut Timer| floating_time(t, $name, &m2, &s2)),
            ));
        }};
    }

    // A closed loop: the cut tree's kernels (`tree_*`, compared with Pinocchio's algorithms on
    // the same tree), the closed mechanism's (`forward_dynamics` is compared with Pinocchio's
    // constraintDynamics) and the configuration solve, warm-started and cold.
    macro_rules! loop_model {
        ($name:expr, $m:expr, $states:expr, $nominal:expr, $actuated:expr) => {{
            let m = $m;
            let states = $states(&m);
            let (m2, s2, nominal) = (m.clone(), states.clone(), $nominal);
            v.push((
                $name,
                Box::new(move |dir: &Path| {
                    let rows: Vec<_> = states
                        .iter()
                        .map(|s| {
                            let h = m.tree_mass_matrix(&s.q);
                            let b = m.tree_bias(&s.q, &s.qd);
                            (s.q, s.qd, s.qdd, s.tau_tree, h, b, s.tau_act)
                        })
                        .collect();
                    write_states(
                        dir,
                        $name,
                        true,
                        false,
                        common::PLANAR_GRAVITY,
                        None,
                        &$actuated,
                        &rows,
                    );
                    let iterations = |guess: &dyn Fn(&common::LoopState<_, _, _>) -> _| {
                        let n: usize = states
                            .iter()
                            .map(|s| m.assemble(&s.qa, &guess(s)).expect("assembles").iterations)
                            .sum();
                        n as f64 / states.len() as f64
                    };
                    println!(
                        "{}: Newton iterations per solve: warm {:.2}, cold {:.2}",
                        $name,
                        iterations(&|s| s.warm),
                        iterations(&|_| nominal)
                    );
                }),
                Box::new(move |t: &mut Timer| {
                    let (m, st, name) = (&m2, &s2[..], $name);
                    t.time(name, "tree_inverse_dynamics", st, |s| {
                        m.tree_inverse_dynamics(&s.q, &s.qd, &s.qdd)
                    });
                    t.time(name, "tree_mass_matrix", st, |s| m.tree_mass_matrix(&s.q));
                    t.time(name, "tree_bias", st, |s| m.tree_bias(&s.q, &s.qd));
                    t.time(name, "tree_forward_dynamics", st, |s| {
                        m.tree_forward_dynamics(&s.q, &s.qd, &s.tau_tree)
                    });
                    t.time(name, "inverse_dynamics", st, |s| {
                        m.inverse_dynamics_at(&s.q, &s.qda, &s.qdda)
                    });
                    t.time(name, "mass_matrix", st, |s| m.mass_matrix_at(&s.q));
                    t.time(name, "bias", st, |s| m.bias_at(&s.q, &s.qda));
                    t.time(name, "forward_dynamics", st, |s| {
                        m.forward_dynamics_at(&s.q, &s.qda, &s.tau_act)
                    });
                    t.time(name, "solve_warm", st, |s| m.assemble(&s.qa, &s.warm));
                    t.time(name, "solve_cold", st, |s| m.assemble(&s.qa, &nominal));
                }),
            ));
        }};
    }

    tree_model!(
        "two_link",
        common::two_link(),
        common::two_link_states,
        common::PLANAR_GRAVITY
    );
    tree_model!(
        "panda",
        common::panda(),
        common::panda_states,
        common::SPATIAL_GRAVITY
    );
    #[cfg(not(debug_assertions))]
    tree_model!(
        "chain8",
        synthetic::Chain8::new(),
        synthetic::states,
        common::SPATIAL_GRAVITY
    );
    #[cfg(not(debug_assertions))]
    tree_model!(
        "chain16",
        synthetic::Chain16::new(),
        synthetic::states,
        common::SPATIAL_GRAVITY
    );
    #[cfg(not(debug_assertions))]
    tree_model!(
        "chain32",
        synthetic::Chain32::new(),
        synthetic::states,
        common::SPATIAL_GRAVITY
    );
    #[cfg(not(debug_assertions))]
    tree_model!(
        "tree31",
        synthetic::Tree31::new(),
        synthetic::states,
        common::SPATIAL_GRAVITY
    );
    #[cfg(not(debug_assertions))]
    floating_model!(
        "solo12",
        floating::solo12(),
        floating::solo12_states,
        floating::Solo12::<f64>::JOINT_NAMES,
        common::SPATIAL_GRAVITY
    );
    #[cfg(not(debug_assertions))]
    floating_model!(
        "panda_floating",
        floating::panda_floating(),
        floating::panda_floating_states,
        floating::PandaFloating::<f64>::JOINT_NAMES,
        common::SPATIAL_GRAVITY
    );
    loop_model!(
        "four_bar",
        common::four_bar(),
        common::four_bar_states,
        common::four_bar_nominal(),
        common::FourBar::<f64>::ACTUATED
    );
    loop_model!(
        "five_bar",
        common::five_bar(),
        common::five_bar_states,
        common::five_bar_nominal(),
        common::FiveBar::<f64>::ACTUATED
    );
    v
}

type Writer = Box<dyn Fn(&Path)>;
type Runner = Box<dyn Fn(&mut Timer)>;

fn usage() -> ! {
    eprintln!(
        "usage: bench_timing states DIR | bench_timing time SAMPLES OUT.csv [MODEL...]\n\
         models: two_link four_bar five_bar panda chain8 chain16 chain32 tree31 solo12\n\
         panda_floating (chain8 … panda_floating: release builds only)"
    );
    std::process::exit(2);
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("states") if args.len() == 2 => {
            let dir = std::path::Path::new(&args[1]);
            std::fs::create_dir_all(dir).expect("states directory");
            for (name, write, _) in models() {
                write(dir);
                println!("{name}: {} states -> {}", common::NUM_STATES, dir.display());
            }
        }
        Some("time") if args.len() >= 3 => {
            let samples: usize = args[1].parse().unwrap_or_else(|_| usage());
            let wanted = &args[3..];
            let mut t = Timer {
                samples,
                out: String::new(),
            };
            for (name, _, run) in models() {
                if wanted.is_empty() || wanted.iter().any(|w| w == name) {
                    run(&mut t);
                }
            }
            let mut f = std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(&args[2])
                .unwrap_or_else(|e| panic!("cannot open {}: {e}", args[2]));
            f.write_all(t.out.as_bytes()).expect("write timings");
        }
        _ => usage(),
    }
}
