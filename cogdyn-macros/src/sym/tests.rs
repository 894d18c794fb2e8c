//! Property tests on random expression DAGs, the emitted-code fixture, and totality: every
//! former panic is a fault, and random programs over hostile constants, exponents and names
//! never panic (`no_input_makes_the_engine_panic`).
//!
//! A random "program" is a list of operations over earlier results (so results are shared, a
//! DAG). It is evaluated directly by `Program::eval`, an independent reference that knows
//! nothing of the graph, and built into a [`Graph`] through its public constructors. Every
//! operation is smooth everywhere (denominators ≥ 1, roots of `1 + x²`, `atan2` away from its
//! cut), so finite differences apply at any point.

use std::collections::HashSet;

use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::quote;

use super::*;

/// xorshift64* (Vigna), seeded through a multiplication so that small seeds spread.
struct Rng(u64);

impl Rng {
    fn new(seed: u64) -> Self {
        Rng(seed.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    fn next(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next() >> 11) as f64 / (1u64 << 53) as f64)
    }
}

#[derive(Clone, Copy, Debug)]
enum Op {
    Var(usize),
    Const(f64),
    Add(usize, usize),
    Sub(usize, usize),
    Mul(usize, usize),
    /// `a / (2 + b²)`
    Div(usize, usize),
    Neg(usize),
    /// `k · a`
    Scale(usize, f64),
    /// `(a + b) − b`, for cancellation.
    Cancel(usize, usize),
    Sin(usize),
    Cos(usize),
    /// `√(1 + a²)`
    Sqrt(usize),
    Powi(usize, i32),
    /// `(1.5 + a²)^(−n)`
    Recip(usize, i32),
    /// `atan2(a, 1 + b²)`
    AtanA(usize, usize),
    /// `atan2(1 + a², b)`
    AtanB(usize, usize),
}

struct Program {
    nvars: usize,
    ops: Vec<Op>,
}

/// One operation on already computed values.
fn apply(op: Op, v: &[f64], x: &[f64]) -> f64 {
    match op {
        Op::Var(i) => x[i],
        Op::Const(c) => c,
        Op::Add(a, b) => v[a] + v[b],
        Op::Sub(a, b) => v[a] - v[b],
        Op::Mul(a, b) => v[a] * v[b],
        Op::Div(a, b) => v[a] / (2.0 + v[b] * v[b]),
        Op::Neg(a) => -v[a],
        Op::Scale(a, k) => k * v[a],
        Op::Cancel(a, b) => (v[a] + v[b]) - v[b],
        Op::Sin(a) => v[a].sin(),
        Op::Cos(a) => v[a].cos(),
        Op::Sqrt(a) => (1.0 + v[a] * v[a]).sqrt(),
        Op::Powi(a, n) => v[a].powi(n),
        Op::Recip(a, n) => (1.5 + v[a] * v[a]).powi(-n),
        Op::AtanA(a, b) => v[a].atan2(1.0 + v[b] * v[b]),
        Op::AtanB(a, b) => (1.0 + v[a] * v[a]).atan2(v[b]),
    }
}

impl Program {
    /// A random program over `nvars` variables with `nops` operations whose values stay within
    /// ±20 at every point of `points`.
    fn random(rng: &mut Rng, nvars: usize, nops: usize, points: &[Vec<f64>]) -> Program {
        let mut ops: Vec<Op> = (0..nvars).map(Op::Var).collect();
        ops.push(Op::Const(0.5));
        ops.push(Op::Const(-2.0));
        let mut vals: Vec<Vec<f64>> = points
            .iter()
            .map(|x| ops.iter().map(|&op| apply(op, &[], x)).collect())
            .collect();
        while ops.len() < nvars + 2 + nops {
            let n = ops.len();
            let pick = |rng: &mut Rng| {
                if rng.below(2) == 0 {
                    n - 1 - rng.below(n.min(4))
                } else {
                    rng.below(n)
                }
            };
            let (a, b) = (pick(rng), pick(rng));
            let op = match rng.below(16) {
                0 | 1 => Op::Add(a, b),
                2 => Op::Sub(a, b),
                3 | 4 => Op::Mul(a, b),
                5 => Op::Div(a, b),
                6 => Op::Neg(a),
                7 => Op::Scale(a, [0.5, -3.0, 0.1, 2.0][rng.below(4)]),
                8 => Op::Cancel(a, b),
                9 => Op::Sin(a),
                10 => Op::Cos(a),
                11 => Op::Sqrt(a),
                12 => Op::Powi(a, [2, 3, 2, -1][rng.below(4)]),
                13 => Op::Recip(a, 1 + rng.below(3) as i32),
                14 => Op::AtanA(a, b),
                _ => Op::AtanB(a, b),
            };
            // Powi(a, −1) needs a bounded away from 0: only on positive-definite operands.
            if let Op::Powi(a, -1) = op
                && !matches!(ops[a], Op::Sqrt(_) | Op::Recip(..))
            {
                continue;
            }
            let new: Vec<f64> = vals
                .iter()
                .zip(points)
                .map(|(v, x)| apply(op, v, x))
                .collect();
            if new.iter().all(|y| y.is_finite() && y.abs() <= 20.0) {
                for (v, y) in vals.iter_mut().zip(new) {
                    v.push(y);
                }
                ops.push(op);
            }
        }
        Program { nvars, ops }
    }

    /// The reference: every value, evaluated directly.
    fn eval(&self, x: &[f64]) -> Vec<f64> {
        let mut v = Vec::with_capacity(self.ops.len());
        for &op in &self.ops {
            let y = apply(op, &v, x);
            v.push(y);
        }
        v
    }

    fn vars(&self, g: &mut Graph) -> Vec<NodeId> {
        (0..self.nvars)
            .map(|i| g.var(&format!("x{i}"), &format!("x{i}"), Some(&i.to_string())))
            .collect()
    }

    /// The same program in `g`; `swap` builds commutative operations with swapped operands.
    fn build(&self, g: &mut Graph, vars: &[NodeId], swap: bool) -> Vec<NodeId> {
        let mut n: Vec<NodeId> = Vec::with_capacity(self.ops.len());
        let sq = |g: &mut Graph, a: NodeId| if swap { g.powi(a, 2) } else { g.mul(a, a) };
        let add =
            |g: &mut Graph, a: NodeId, b: NodeId| if swap { g.add(b, a) } else { g.add(a, b) };
        let mul =
            |g: &mut Graph, a: NodeId, b: NodeId| if swap { g.mul(b, a) } else { g.mul(a, b) };
        for &op in &self.ops {
            let id = match op {
                Op::Var(i) => vars[i],
                Op::Const(c) => g.constant(c),
                Op::Add(a, b) => add(g, n[a], n[b]),
                Op::Sub(a, b) => g.sub(n[a], n[b]),
                Op::Mul(a, b) => mul(g, n[a], n[b]),
                Op::Div(a, b) => {
                    let two = g.constant(2.0);
                    let b2 = sq(g, n[b]);
                    let d = add(g, two, b2);
                    g.div(n[a], d)
                }
                Op::Neg(a) => g.neg(n[a]),
                Op::Scale(a, k) => {
                    let k = g.constant(k);
                    mul(g, k, n[a])
                }
                Op::Cancel(a, b) => {
                    let s = add(g, n[a], n[b]);
                    g.sub(s, n[b])
                }
                Op::Sin(a) => g.sin(n[a]),
                Op::Cos(a) => g.cos(n[a]),
                Op::Sqrt(a) => {
                    let a2 = sq(g, n[a]);
                    let one = g.constant(1.0);
                    let s = add(g, one, a2);
                    g.sqrt(s)
                }
                Op::Powi(a, k) => g.powi(n[a], k),
                Op::Recip(a, k) => {
                    let a2 = sq(g, n[a]);
                    let c = g.constant(1.5);
                    let s = add(g, c, a2);
                    g.powi(s, -k)
                }
                Op::AtanA(a, b) => {
                    let b2 = sq(g, n[b]);
                    let s = add(g, g.one, b2);
                    g.atan2(n[a], s)
                }
                Op::AtanB(a, b) => {
                    let a2 = sq(g, n[a]);
                    let s = add(g, g.one, a2);
                    g.atan2(s, n[b])
                }
            };
            n.push(id);
        }
        n
    }
}

fn random_points(rng: &mut Rng, nvars: usize, k: usize) -> Vec<Vec<f64>> {
    (0..k)
        .map(|_| (0..nvars).map(|_| rng.uniform(-1.5, 1.5)).collect())
        .collect()
}

/// Central difference with one Richardson step: O(h⁴).
fn derivative(f: impl Fn(f64) -> f64, t: f64) -> f64 {
    let h = 1e-3;
    let c = |h: f64| (f(t + h) - f(t - h)) / (2.0 * h);
    (4.0 * c(h / 2.0) - c(h)) / 3.0
}

/// A few result nodes worth checking: the last ones and some random ones.
fn roots(rng: &mut Rng, prog: &Program) -> Vec<usize> {
    let n = prog.ops.len();
    let mut r: Vec<usize> = vec![n - 1, n - 2, n - 3, rng.below(n), rng.below(n)];
    r.dedup();
    r
}

#[test]
fn simplification_never_changes_a_value() {
    for seed in 0..80 {
        let mut rng = Rng::new(seed);
        let nvars = 3 + (seed as usize % 2);
        let points = random_points(&mut rng, nvars, 4);
        let prog = Program::random(&mut rng, nvars, 40, &points);
        let mut g = Graph::new();
        let vars = prog.vars(&mut g);
        let nodes = prog.build(&mut g, &vars, false);
        g.check_invariants();
        for x in &points {
            let want = prog.eval(x);
            let values: Vec<(NodeId, f64)> = vars.iter().copied().zip(x.iter().copied()).collect();
            let got = g.eval_many(&nodes, &values);
            for (i, (w, v)) in want.iter().zip(&got).enumerate() {
                assert!(
                    (w - v).abs() <= 1e-9 * (1.0 + w.abs()),
                    "seed {seed} op {i} {:?}: {v} ≠ {w}",
                    prog.ops[i]
                );
            }
        }
    }
}

#[test]
fn hash_consing_is_structural_and_canonical() {
    for seed in 0..40 {
        let mut rng = Rng::new(1000 + seed);
        let points = random_points(&mut rng, 3, 2);
        let prog = Program::random(&mut rng, 3, 40, &points);
        let mut g = Graph::new();
        let vars = prog.vars(&mut g);
        let first = prog.build(&mut g, &vars, false);
        let len = g.len();
        assert_eq!(
            prog.build(&mut g, &vars, false),
            first,
            "seed {seed}: rebuild"
        );
        assert_eq!(g.len(), len, "seed {seed}: rebuild created nodes");
        assert_eq!(
            prog.build(&mut g, &vars, true),
            first,
            "seed {seed}: commuted operands"
        );
    }
}

#[test]
fn derivatives_agree_with_finite_differences() {
    for seed in 0..60 {
        let mut rng = Rng::new(2000 + seed);
        let nvars = 3 + (seed as usize % 2);
        let points = random_points(&mut rng, nvars, 3);
        let prog = Program::random(&mut rng, nvars, 30, &points);
        let mut g = Graph::new();
        let vars = prog.vars(&mut g);
        let nodes = prog.build(&mut g, &vars, false);
        for r in roots(&mut rng, &prog) {
            for (k, &v) in vars.iter().enumerate() {
                let d = g.diff(nodes[r], v);
                for x in &points {
                    let values: Vec<(NodeId, f64)> =
                        vars.iter().copied().zip(x.iter().copied()).collect();
                    let sym = g.eval(d, &values);
                    let fd = derivative(
                        |t| {
                            let mut y = x.clone();
                            y[k] += t;
                            prog.eval(&y)[r]
                        },
                        0.0,
                    );
                    assert!(
                        (sym - fd).abs() <= 1e-6 * (1.0 + sym.abs()),
                        "seed {seed} op {r} d/dx{k}: {sym} vs {fd}"
                    );
                }
            }
        }
        g.check_invariants();
    }
}

#[test]
fn time_derivatives_agree_along_a_trajectory() {
    for seed in 0..40 {
        let mut rng = Rng::new(3000 + seed);
        let nvars = 3 + (seed as usize % 2);
        let points = random_points(&mut rng, nvars, 1);
        let prog = Program::random(&mut rng, nvars, 30, &points);
        // x_k(t) = p_k + b_k t + c_k sin(ω_k t)
        let coef: Vec<[f64; 3]> = (0..nvars)
            .map(|_| {
                [
                    rng.uniform(-1.0, 1.0),
                    rng.uniform(-1.0, 1.0),
                    rng.uniform(0.5, 3.0),
                ]
            })
            .collect();
        let x = |t: f64| -> Vec<f64> {
            (0..nvars)
                .map(|k| points[0][k] + coef[k][0] * t + coef[k][1] * (coef[k][2] * t).sin())
                .collect()
        };
        let xd = |t: f64| -> Vec<f64> {
            (0..nvars)
                .map(|k| coef[k][0] + coef[k][1] * coef[k][2] * (coef[k][2] * t).cos())
                .collect()
        };
        let xdd = |t: f64| -> Vec<f64> {
            (0..nvars)
                .map(|k| -coef[k][1] * coef[k][2] * coef[k][2] * (coef[k][2] * t).sin())
                .collect()
        };
        let mut g = Graph::new();
        let vars = prog.vars(&mut g);
        let dvars: Vec<NodeId> = (0..nvars)
            .map(|i| g.var(&format!("dx{i}"), &format!("ẋ{i}"), None))
            .collect();
        let ddvars: Vec<NodeId> = (0..nvars)
            .map(|i| g.var(&format!("ddx{i}"), &format!("ẍ{i}"), None))
            .collect();
        let nodes = prog.build(&mut g, &vars, false);
        let chain1: Vec<(NodeId, NodeId)> =
            vars.iter().copied().zip(dvars.iter().copied()).collect();
        let chain2: Vec<(NodeId, NodeId)> = chain1
            .iter()
            .copied()
            .chain(dvars.iter().copied().zip(ddvars.iter().copied()))
            .collect();
        let values = |t: f64| -> Vec<(NodeId, f64)> {
            let (a, b, c) = (x(t), xd(t), xdd(t));
            (0..nvars)
                .flat_map(|k| [(vars[k], a[k]), (dvars[k], b[k]), (ddvars[k], c[k])])
                .collect()
        };
        let n = prog.ops.len();
        let (r1, r2) = (n - 1, rng.below(n));
        let t0 = rng.uniform(-0.2, 0.2);
        // First derivative of e(θ(t)).
        let td = g.time_derivative(nodes[r1], &chain1);
        let sym = g.eval(td, &values(t0));
        let fd = derivative(|t| prog.eval(&x(t))[r1], t0);
        assert!(
            (sym - fd).abs() <= 1e-6 * (1.0 + sym.abs()),
            "seed {seed}: {sym} vs {fd}"
        );
        // e2 = e·ẋ0 + sin(e'·ẋ1) depends on θ̇ too, so the chain needs (θ̇, θ̈).
        let a = g.mul(nodes[r1], dvars[0]);
        let b = g.mul(nodes[r2], dvars[1]);
        let b = g.sin(b);
        let e2 = g.add(a, b);
        let td2 = g.time_derivative(e2, &chain2);
        let sym = g.eval(td2, &values(t0));
        let fd = derivative(
            |t| {
                let (v, w) = (prog.eval(&x(t)), xd(t));
                v[r1] * w[0] + (v[r2] * w[1]).sin()
            },
            t0,
        );
        assert!(
            (sym - fd).abs() <= 1e-6 * (1.0 + sym.abs()),
            "seed {seed} (with θ̇): {sym} vs {fd}"
        );
    }
}

#[test]
fn emitted_code_has_no_dangling_names() {
    // Every name read is a variable or was bound earlier; every statement is a `let`. The
    // fixture below proves the code compiles; this checks the same on many random DAGs.
    for seed in 0..30 {
        let mut rng = Rng::new(4000 + seed);
        let points = random_points(&mut rng, 4, 2);
        let prog = Program::random(&mut rng, 4, 40, &points);
        let mut g = Graph::new();
        let vars = prog.vars(&mut g);
        let nodes = prog.build(&mut g, &vars, false);
        let n = nodes.len();
        let d = g.diff(nodes[n - 1], vars[0]);
        let outs = [nodes[n - 1], nodes[n - 2], d, g.zero, vars[1]];
        let mut whole = 0;
        for max_stmts in [800, 4] {
            let em = emit(
                &g,
                &outs,
                &EmitOptions {
                    max_stmts,
                    ..EmitOptions::default()
                },
            );
            let mut bound: HashSet<String> = (0..4).map(|i| format!("x{i}")).collect();
            let idents = |ts: &TokenStream| -> Vec<String> {
                let text = ts.to_string();
                text.split(|c: char| !(c.is_alphanumeric() || c == '_'))
                    .filter(|w| {
                        w.starts_with(['t', 's', 'c', 'x'])
                            && w.len() > 1
                            && w[1..].starts_with(|c: char| c.is_ascii_digit() || c == '_')
                    })
                    .map(str::to_owned)
                    .collect()
            };
            for s in &em.stmts {
                let text = s.to_string();
                assert!(text.starts_with("let "), "{text}");
                let (lhs, rhs) = text.split_once('=').expect("a let");
                for u in idents(&rhs.parse().expect("tokens")) {
                    assert!(bound.contains(&u), "seed {seed}: {u} unbound in {text}");
                }
                bound.extend(idents(&lhs.parse().expect("tokens")));
            }
            for o in &em.outputs {
                for u in idents(o) {
                    assert!(bound.contains(&u), "seed {seed}: output reads unbound {u}");
                }
            }
            if max_stmts == 800 {
                whole = em.stmts.len();
            } else {
                assert_eq!(em.helpers.is_empty(), whole <= 4, "seed {seed}");
                eprintln!(
                    "seed {seed}: {whole} lets, {} helpers, {:?}",
                    em.helpers.len(),
                    em.ops
                );
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The emitted-code fixture: `testdata/emitted.rs` is real Rust, compiled and run elsewhere
// (it needs `::cogdyn::Real`), and must equal what the emitter produces now.

struct Case {
    name: &'static str,
    g: Graph,
    args: Vec<NodeId>,
    outputs: Vec<NodeId>,
    at: Vec<f64>,
    max_stmts: usize,
}

fn cases() -> Vec<Case> {
    let mut out = Vec::new();
    // The paper's two-link arm: x-coordinate velocity row of G2 with l1 = 0.1, l_G2 = 0.05.
    {
        let mut g = Graph::new();
        let th1 = g.var("th1", "θ1", Some("1"));
        let th2 = g.var("th2", "θ2", Some("2"));
        let dth1 = g.var("dth1", "θ̇1", None);
        let dth2 = g.var("dth2", "θ̇2", None);
        let a = g.add(th1, th2);
        let s12 = g.sin(a);
        let s1 = g.sin(th1);
        let t1 = g.scale(-0.05, s12);
        let t2 = g.scale(0.1, s1);
        let e = g.sub(t1, t2);
        let d1 = g.diff(e, th1);
        let d2 = g.diff(e, th2);
        let k11 = g.time_derivative(d1, &[(th1, dth1), (th2, dth2)]);
        out.push(Case {
            name: "two_link",
            g,
            args: vec![th1, th2, dth1, dth2],
            outputs: vec![e, d1, d2, k11],
            at: vec![0.3, -0.7, 1.1, -0.4],
            max_stmts: 800,
        });
    }
    // Every operator, sign and precedence case.
    {
        let mut g = Graph::new();
        let x = g.var("x", "x", Some("x"));
        let y = g.var("y", "y", Some("y"));
        let z = g.var("z", "z", None);
        let xy = g.add(x, y);
        let mut o = Vec::new();
        o.push(g.div(x, y));
        let p = g.powi(xy, -2);
        o.push(g.mul(p, z));
        o.push(g.powi(x, 3));
        o.push(g.powi(xy, -3));
        let x2 = g.powi(x, 2);
        let s = g.add(g.one, x2);
        o.push(g.sqrt(s));
        o.push(g.atan2(y, x));
        let n = g.neg(xy);
        o.push(n);
        o.push(g.constant(-2.5));
        o.push(g.zero);
        let m = g.mul(x, y);
        let sm = g.sin(m);
        let cm = g.cos(m);
        o.push(g.div(sm, cm));
        let y3 = g.scale(3.0, y);
        let d = g.sub(x, y3);
        o.push(g.add(d, g.one));
        let nx = g.neg(x);
        o.push(g.sin(nx));
        let q = g.mul(z, sm);
        let q = g.neg(q);
        o.push(g.div(q, s));
        o.push(g.sqrt(n));
        let h = g.constant(0.5);
        o.push(g.div(h, xy));
        let sz = g.sin(z);
        o.push(g.powi(sz, 2));
        out.push(Case {
            name: "operators",
            g,
            args: vec![x, y, z],
            outputs: o,
            at: vec![0.7, -1.3, -0.9],
            max_stmts: 800,
        });
    }
    // A mid-size random DAG and two derivatives, whole and split into helpers of 5 lets.
    for (name, max_stmts) in [("random_dag", 800), ("random_split", 5)] {
        let mut rng = Rng::new(77);
        let points = random_points(&mut rng, 4, 3);
        let prog = Program::random(&mut rng, 4, 60, &points);
        let mut g = Graph::new();
        let vars = prog.vars(&mut g);
        let nodes = prog.build(&mut g, &vars, false);
        let n = nodes.len();
        let d0 = g.diff(nodes[n - 1], vars[0]);
        let d1 = g.diff(nodes[n - 2], vars[1]);
        let outputs = vec![
            nodes[n - 1],
            nodes[n - 2],
            nodes[n - 3],
            nodes[n - 4],
            d0,
            d1,
        ];
        out.push(Case {
            name,
            g,
            args: vars,
            outputs,
            at: points[0].clone(),
            max_stmts,
        });
    }
    out
}

/// `x` as tokens that read back as the same `f64`.
fn f64_tokens(x: f64) -> TokenStream {
    assert!(x.is_finite(), "fixture value {x}");
    let l: Literal = format!("{:?}", x.abs()).parse().expect("a literal");
    if x < 0.0 { quote!(-#l) } else { quote!(#l) }
}

fn fixture() -> String {
    let mut items = Vec::new();
    let mut generic_items = Vec::new();
    let mut checks = Vec::new();
    for case in cases() {
        let opts = EmitOptions {
            max_stmts: case.max_stmts,
            helper_prefix: format!("__{}", case.name),
            ..EmitOptions::default()
        };
        let em = emit(&case.g, &case.outputs, &opts);
        let name = Ident::new(case.name, Span::call_site());
        let args: Vec<Ident> = case
            .args
            .iter()
            .map(|&a| Ident::new(case.g.var_name(a).expect("a variable"), Span::call_site()))
            .collect();
        let (stmts, outs, helpers) = (&em.stmts, &em.outputs, &em.helpers);
        let m = Literal::usize_unsuffixed(outs.len());
        let ops = format!(" ops: {:?}", em.ops);
        items.push(quote! {
            #(#helpers)*
            #[doc = #ops]
            #[allow(unused_variables)]
            pub fn #name<T: ::cogdyn::Real>(#(#args: T),*) -> [T; #m] {
                #(#stmts)*
                [#(#outs),*]
            }
        });
        // Split code also inside an impl that is itself generic over `T`, as the macro uses it.
        if !helpers.is_empty() {
            generic_items.push(quote! {
                #(#helpers)*
                #[allow(unused_variables)]
                pub fn #name(#(#args: T),*) -> [T; #m] {
                    #(#stmts)*
                    [#(#outs),*]
                }
            });
        }
        let values: Vec<(NodeId, f64)> = case
            .args
            .iter()
            .copied()
            .zip(case.at.iter().copied())
            .collect();
        let want = case.g.eval_many(&case.outputs, &values);
        let at: Vec<TokenStream> = case.at.iter().map(|&x| f64_tokens(x)).collect();
        let at32 = case.at.iter().map(|&x| {
            let l: Literal = format!("{:?}f64", x.abs()).parse().expect("a literal");
            if x < 0.0 {
                quote!(-#l as f32)
            } else {
                quote!(#l as f32)
            }
        });
        let at32: Vec<TokenStream> = at32.collect();
        let want: Vec<TokenStream> = want.iter().map(|&x| f64_tokens(x)).collect();
        let label = case.name;
        let label32 = format!("{}(f32)", case.name);
        checks.push(quote! {
            let got = Fixtures::#name::<f64>(#(#at),*);
            for (i, (g, w)) in got.iter().zip([#(#want),*]).enumerate() {
                out.push((format!("{}[{}]", #label, i), *g, w, F64_TOLERANCE));
            }
            let got = Fixtures::#name::<f32>(#(#at32),*);
            for (i, (g, w)) in got.iter().zip([#(#want),*]).enumerate() {
                out.push((format!("{}[{}]", #label32, i), f64::from(*g), w, F32_TOLERANCE));
            }
        });
        if !helpers.is_empty() {
            let label = format!("{}(generic impl)", case.name);
            let label32 = format!("{}(generic impl, f32)", case.name);
            checks.push(quote! {
                let got = GenericFixtures::<f64>::#name(#(#at),*);
                for (i, (g, w)) in got.iter().zip([#(#want),*]).enumerate() {
                    out.push((format!("{}[{}]", #label, i), *g, w, F64_TOLERANCE));
                }
                let got = GenericFixtures::<f32>::#name(#(#at32),*);
                for (i, (g, w)) in got.iter().zip([#(#want),*]).enumerate() {
                    out.push((format!("{}[{}]", #label32, i), f64::from(*g), w, F32_TOLERANCE));
                }
            });
        }
    }
    let file = quote! {
        pub struct Fixtures;
        impl Fixtures {
            #(#items)*
        }
        pub struct GenericFixtures<T>(::core::marker::PhantomData<T>);
        impl<T: ::cogdyn::Real> GenericFixtures<T> {
            #(#generic_items)*
        }
        /// Tolerance of the f64 code, relative to `1 + |eval|`.
        pub const F64_TOLERANCE: f64 = 1e-10;
        /// Tolerance of the f32 code (arguments rounded to f32, then f32 arithmetic), relative to
        /// `1 + |eval|`: 84 f32 epsilons (`f32::EPSILON` is 1.19e-7). The worst case when the
        /// fixture was written was 1.7e-7 (`operators[3]`, `1/(x + y)³`).
        pub const F32_TOLERANCE: f64 = 1e-5;
        /// `(output, emitted code's value, Graph::eval's value in f64, tolerance)` for every
        /// case, in f64 and in f32: `|emitted − eval| ≤ tolerance · (1 + |eval|)` must hold.
        pub fn check_all() -> Vec<(String, f64, f64, f64)> {
            let mut out = Vec::new();
            #(#checks)*
            out
        }
    };
    format!(
        "// @generated by `sym::tests::emitted_code_fixture`: do not edit.\n\
         // Regenerate with `SYM_BLESS=1 cargo test emitted_code_fixture`; compile it with `include!`\n\
         // where `::cogdyn::Real` exists and compare `check_all()`.\n\n{}",
        pretty(&file)
    )
}

#[test]
fn emitted_code_fixture() {
    let now = fixture();
    if std::env::var_os("SYM_BLESS").is_some() {
        let here = std::path::Path::new(file!());
        let path = if here.is_absolute() {
            here.to_path_buf()
        } else {
            std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("..")
                .join(here)
        };
        std::fs::write(path.with_file_name("testdata").join("emitted.rs"), &now)
            .expect("writing the fixture");
        return;
    }
    let expected = include_str!("testdata/emitted.rs");
    if now != expected {
        let line = now
            .lines()
            .zip(expected.lines())
            .position(|(a, b)| a != b)
            .unwrap_or(0);
        panic!(
            "emitted code changed (first difference at line {}); review and rerun with SYM_BLESS=1\n now: {}\n was: {}",
            line + 1,
            now.lines().nth(line).unwrap_or(""),
            expected.lines().nth(line).unwrap_or("")
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Totality: no input makes the engine panic. Each former panic is now a fault, and random
// programs over hostile constants, exponents and names never panic.

/// A fresh graph with two variables.
fn xy() -> (Graph, NodeId, NodeId) {
    let mut g = Graph::new();
    let x = g.var("x", "x", Some("x"));
    let y = g.var("y", "y", Some("y"));
    (g, x, y)
}

/// `op` on a fresh graph gives the constant 0 and records `want`, whose message contains
/// `msg`; the graph keeps its invariants, and emission and display of the result still work.
fn faults(
    what: &str,
    want: Fault,
    msg: &str,
    op: impl FnOnce(&mut Graph, NodeId, NodeId) -> NodeId,
) {
    let (mut g, x, y) = xy();
    let r = op(&mut g, x, y);
    assert_eq!(g.fault(), Some(&want), "{what}");
    let text = want.to_string();
    assert!(text.contains(msg), "{what}: {text:?} lacks {msg:?}");
    assert!(g.is_zero(r), "{what}: gives {}", g.display(r));
    g.check_invariants();
    let em = emit(&g, &[r, x], &EmitOptions::default());
    assert_eq!(em.outputs[0].to_string(), "T :: lit (0.0)", "{what}");
    assert_eq!(g.display(r), "0");
    assert_eq!(g.take_fault(), Some(want), "{what}");
    assert_eq!(g.fault(), None, "{what}: take_fault clears");
}

#[test]
fn former_panics_are_faults() {
    use Fault::*;
    faults(
        "x / 0",
        DivisionByZero,
        "division by the constant zero",
        |g, x, _| {
            let z = g.zero();
            g.div(x, z)
        },
    );
    faults(
        "0 / 0",
        DivisionByZero,
        "division by the constant zero",
        |g, _, _| {
            let z = g.zero();
            g.div(z, z)
        },
    );
    // The planar `follows: th1/(th1 - th1)` of issue 9.
    faults("x / (x − x)", DivisionByZero, "division", |g, x, _| {
        let d = g.sub(x, x);
        g.div(x, d)
    });
    faults("0⁻²", DivisionByZero, "division", |g, _, _| {
        let z = g.zero();
        g.powi(z, -2)
    });
    faults(
        "√−2",
        NegativeSqrt(-2.0),
        "square root of the negative constant -2",
        |g, _, _| {
            let c = g.constant(-2.0);
            g.sqrt(c)
        },
    );
    for (v, shown) in [(f64::INFINITY, "inf"), (f64::NEG_INFINITY, "-inf")] {
        faults(
            "constant(±∞)",
            NonFinite {
                what: "a constant",
                value: v,
            },
            &format!("a constant gives the non-finite constant {shown}"),
            |g, _, _| g.constant(v),
        );
    }
    // NaN ≠ NaN, so these are compared by pattern.
    let (mut g, x, _) = xy();
    let r = g.constant(f64::NAN);
    assert!(g.is_zero(r));
    assert!(matches!(
        g.take_fault(),
        Some(NonFinite { what: "a constant", value }) if value.is_nan()
    ));
    let r = g.scale(f64::NAN, x);
    assert!(g.is_zero(r));
    let f = g.take_fault();
    assert!(
        matches!(f, Some(NonFinite { what: "a scale factor", value }) if value.is_nan()),
        "{f:?}"
    );
    assert!(f.is_some_and(|f| f.to_string() == "a scale factor gives the non-finite constant NaN"));
    let r = g.scale(f64::INFINITY, g.zero());
    assert!(
        g.is_zero(r) && g.take_fault().is_some(),
        "∞ · 0 is a fault, not 0"
    );
    faults(
        "1e308 · 10",
        NonFinite {
            what: "a product of constants",
            value: f64::INFINITY,
        },
        "a product of constants gives the non-finite constant inf",
        |g, _, _| {
            let (a, b) = (g.constant(1e308), g.constant(10.0));
            g.mul(a, b)
        },
    );
    faults(
        "1e308·x · 10",
        NonFinite {
            what: "a product of constants",
            value: f64::INFINITY,
        },
        "product",
        |g, x, _| {
            let a = g.scale(1e308, x);
            g.scale(10.0, a)
        },
    );
    faults(
        "1e308 + 1e308",
        NonFinite {
            what: "a sum of constants",
            value: f64::INFINITY,
        },
        "a sum of constants",
        |g, _, _| {
            let a = g.constant(1e308);
            g.add(a, a)
        },
    );
    faults(
        "−1e308·x − 1e308·x",
        NonFinite {
            what: "a sum of coefficients",
            value: f64::NEG_INFINITY,
        },
        "a sum of coefficients",
        |g, x, _| {
            let a = g.scale(-1e308, x);
            g.add(a, a)
        },
    );
    faults(
        "(1e200)²",
        NonFinite {
            what: "a constant power",
            value: f64::INFINITY,
        },
        "a constant power",
        |g, _, _| {
            let a = g.constant(1e200);
            g.powi(a, 2)
        },
    );
    faults(
        "(1e-200)⁻²",
        NonFinite {
            what: "a constant power",
            value: f64::INFINITY,
        },
        "a constant power",
        |g, _, _| {
            let a = g.constant(1e-200);
            g.powi(a, -2)
        },
    );
    faults(
        "(1e200·x)²",
        NonFinite {
            what: "a coefficient power",
            value: f64::INFINITY,
        },
        "a coefficient power",
        |g, x, _| {
            let a = g.scale(1e200, x);
            g.powi(a, 2)
        },
    );
    faults(
        "(x^65536)^65536",
        ExponentOverflow,
        "exponent overflow",
        |g, x, _| {
            let a = g.powi(x, 1 << 16);
            g.powi(a, 1 << 16)
        },
    );
    faults(
        "x^i32::MAX · x",
        ExponentOverflow,
        "exponent overflow",
        |g, x, _| {
            let a = g.powi(x, i32::MAX);
            g.mul(a, x)
        },
    );
    faults(
        "x^i32::MIN / x",
        ExponentOverflow,
        "exponent overflow",
        |g, x, _| {
            let a = g.powi(x, i32::MIN);
            g.div(a, x)
        },
    );
    faults(
        "∂(x^i32::MIN)/∂x",
        ExponentOverflow,
        "exponent overflow",
        |g, x, _| {
            let a = g.powi(x, i32::MIN);
            g.diff(a, x)
        },
    );
    faults(
        "∂x/∂(x + y)",
        NotAVariable,
        "not a variable",
        |g, x, y| {
            let s = g.add(x, y);
            g.diff(x, s)
        },
    );
    faults(
        "define_derivative",
        NotAVariable,
        "not a variable",
        |g, x, y| {
            let s = g.add(x, y);
            g.define_derivative(x, s, y);
            g.zero()
        },
    );
}

#[test]
fn faults_keep_the_first_and_construction_goes_on() {
    let (mut g, x, y) = xy();
    let m2 = g.constant(-2.0);
    let z = g.zero();
    let a = g.div(x, z); // DivisionByZero
    let b = g.sqrt(m2); // NegativeSqrt, not recorded: the first fault stays
    let c = g.add(a, y); // 0 + y
    assert_eq!((a, b, c), (g.zero(), g.zero(), y));
    assert_eq!(g.fault(), Some(&Fault::DivisionByZero));
    assert_eq!(g.take_fault(), Some(Fault::DivisionByZero));
    g.sqrt(m2);
    assert_eq!(g.take_fault(), Some(Fault::NegativeSqrt(-2.0)));
    // What folds without a fault: atan2(0, 0), 0⁰, tiny products underflowing to 0,
    // 0·(a huge constant), 1e308 − 1e308.
    let big = g.constant(1e308);
    let tiny = g.constant(1e-308);
    assert_eq!(g.atan2(z, z), z);
    assert_eq!(g.powi(z, 0), g.one());
    assert_eq!(g.mul(tiny, tiny), z);
    let huge = g.product(&[big, big, z]);
    assert_eq!(
        huge, z,
        "a zero factor makes the product 0 whatever the others"
    );
    let nb = g.neg(big);
    assert_eq!(g.add(big, nb), z);
    assert_eq!(g.fault(), None);
    g.check_invariants();
}

#[test]
fn names_that_are_not_identifiers_are_faults() {
    for bad in [
        "1x", "r#type", "fn", "self", "_", "a-b", "", "x y", "Ⓐ", "x²",
    ] {
        let mut g = Graph::new();
        let v = g.var(bad, "v", Some("v"));
        assert_eq!(
            g.fault(),
            Some(&Fault::InvalidName(bad.to_owned())),
            "{bad:?}"
        );
        assert_eq!(
            g.var(bad, "v", Some("v")),
            v,
            "{bad:?} again is the same variable"
        );
        let s = g.sin(v);
        let e = g.mul(s, v);
        let em = emit(&g, &[e], &EmitOptions::default());
        let name = g.var_name(v).expect("a variable").to_owned();
        assert!(
            super::expr::valid_ident(&name),
            "{bad:?} emitted as {name:?}"
        );
        let text = body(&em);
        assert!(text.contains(&name), "{text}");
    }
    // Unicode identifiers are fine.
    let mut g = Graph::new();
    g.var("θ1", "θ1", Some("θ"));
    g.var("_x", "x", None);
    assert_eq!(g.fault(), None);
    // Redeclaration: the first declaration stays.
    let (mut g, x, _) = xy();
    assert_eq!(g.var("x", "ξ", Some("x")), x);
    assert_eq!(g.take_fault(), Some(Fault::Redeclared("x".into())));
    assert_eq!(g.var("x", "x", None), x);
    assert_eq!(g.take_fault(), Some(Fault::Redeclared("x".into())));
    assert_eq!(g.var("x", "x", Some("x")), x);
    assert_eq!(g.fault(), None);
    assert!(
        Fault::Redeclared("x".into())
            .to_string()
            .contains("declared twice")
    );
}

fn body(e: &Emitted) -> String {
    let stmts = &e.stmts;
    let outs = &e.outputs;
    pretty(&quote!(#(#stmts)* [#(#outs),*]))
}

#[test]
fn emission_survives_hostile_labels_prefixes_and_exponents() {
    let mut g = Graph::new();
    // Labels that would make `self`, `const` or no identifier at all get generic names.
    let a = g.var("a", "a", Some("elf"));
    let b = g.var("b", "b", Some("onst"));
    let c = g.var("c", "c", Some("1.5"));
    let (e, l, f) = (
        g.var("e", "e", Some("e")),
        g.var("l", "l", Some("l")),
        g.var("f", "f", Some("f")),
    );
    let elf = g.sum(&[e, l, f]); // the labels would name `sin(e + l + f)` `self`
    let outs: Vec<NodeId> = [a, b, c, elf]
        .iter()
        .flat_map(|&v| [g.sin(v), g.cos(v)])
        .collect();
    let big = g.powi(a, i32::MIN);
    let bigp = g.powi(a, i32::MAX);
    let q = g.mul(big, b);
    let mut outs = outs;
    outs.extend([big, bigp, q]);
    for prefix in ["__sym", "1bad-prefix", "", "fn", "Ⓐ"] {
        let em = emit(
            &g,
            &outs,
            &EmitOptions {
                max_stmts: 2,
                helper_prefix: prefix.to_owned(),
                ..EmitOptions::default()
            },
        );
        assert!(!em.helpers.is_empty());
        let mut text = body(&em);
        for h in &em.helpers {
            text.push_str(&pretty(h));
        }
        for kw in ["self", "const"] {
            assert!(
                !text
                    .split(|c: char| !(c.is_alphanumeric() || c == '_'))
                    .any(|w| w == kw),
                "{prefix:?}: {kw} in {text}"
            );
        }
        assert!(text.contains("a.powi(-2147483648)"), "{text}");
        assert!(text.contains("a.powi(2147483647)"), "{text}");
        // Everything parses as Rust.
        for h in &em.helpers {
            syn::parse2::<syn::ItemFn>(h.clone()).expect("a helper fn");
        }
        let stmts = &em.stmts;
        let outs = &em.outputs;
        syn::parse2::<syn::Block>(quote!({ #(#stmts)* [#(#outs),*] })).expect("a block");
    }
    assert_eq!(g.fault(), None);
    // A caller's variable named like a time symbol does not capture time derivatives.
    let mut g = Graph::new();
    let u = g.var("__time0", "u", None);
    let th = g.var("th", "θ", Some("1"));
    let dth = g.var("dth", "θ̇", None);
    let s = g.sin(th);
    let e = g.mul(u, s);
    let td = g.time_derivative(e, &[(th, dth)]);
    let c = g.cos(th);
    assert_eq!(td, g.product(&[u, c, dth]));
    assert_eq!(g.fault(), None);
}

/// An expression nested 5 000 operations deep (rendering it inline recursively would overflow
/// a test thread's 2 MiB stack): differentiation and evaluation are iterative, emission binds
/// a temporary every `MAX_INLINE_DEPTH` levels, display gives up.
#[test]
fn deep_expressions_do_not_overflow_the_stack() {
    const DEPTH: usize = 5_000;
    let (mut g, x, y) = xy();
    let mut e = x;
    for _ in 0..DEPTH / 2 {
        let s = g.add(e, g.one());
        e = g.mul(s, y);
    }
    let em = emit(&g, &[e], &EmitOptions::default());
    assert!(
        em.stmts.len() >= DEPTH / (2 * super::emit::MAX_INLINE_DEPTH),
        "{}",
        em.stmts.len()
    );
    assert_eq!(g.display(e), "…");
    assert_eq!(g.display_bounded(e, 1 << 20), None);
    let d = g.diff(e, y);
    let v = g.eval(d, &[(x, 0.5), (y, 1.0)]);
    assert!(v.is_finite(), "{v}");
    let em = emit(&g, &[d], &EmitOptions::default());
    assert!(!em.stmts.is_empty());
    // Shallow expressions are not affected.
    let s = g.add(x, y);
    let p = g.mul(s, y);
    let em = emit(&g, &[p], &EmitOptions::default());
    assert!(em.stmts.is_empty());
}

/// Constants that stress folding: zeros, ±1, the extremes of f64, and non-finite values.
const HOSTILE: [f64; 18] = [
    0.0,
    -0.0,
    1.0,
    -1.0,
    2.0,
    0.5,
    1e308,
    -1e308,
    1e-308,
    -1e-308,
    5e-324,
    f64::MAX,
    f64::MIN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    f64::NAN,
    std::f64::consts::PI,
    -3.0,
];

const EXPONENTS: [i32; 15] = [
    0,
    1,
    2,
    3,
    -1,
    -2,
    -3,
    31,
    1 << 16,
    -(1 << 16),
    i32::MAX,
    i32::MIN,
    i32::MAX - 1,
    i32::MIN + 1,
    1 << 30,
];

const NAMES: [&str; 8] = ["v0", "v1", "dv0", "1bad", "r#type", "fn", "a-b", "__time0"];

/// Builds a random program of `nops` operations through every public constructor (the
/// operands are earlier results, so the program is a DAG), then emits, displays and evaluates
/// it. Any panic propagates.
fn hostile_program(seed: u64, nops: usize) -> usize {
    let mut rng = Rng::new(seed);
    let mut g = Graph::new();
    let vars: Vec<NodeId> = (0..3)
        .map(|i| g.var(&format!("v{i}"), &format!("v{i}"), Some(&i.to_string())))
        .collect();
    let dvars: Vec<NodeId> = (0..3)
        .map(|i| g.var(&format!("dv{i}"), &format!("v̇{i}"), None))
        .collect();
    let mut n: Vec<NodeId> = vars.iter().chain(&dvars).copied().collect();
    n.extend([g.zero(), g.one()]);
    let mut nfaults = 0;
    for _ in 0..nops {
        let len = n.len();
        let pick = |rng: &mut Rng| {
            if rng.below(2) == 0 {
                n[len - 1 - rng.below(len.min(5))]
            } else {
                n[rng.below(len)]
            }
        };
        let (a, b, c) = (pick(&mut rng), pick(&mut rng), pick(&mut rng));
        let k = HOSTILE[rng.below(HOSTILE.len())];
        let e = if rng.below(4) == 0 {
            rng.next() as i32
        } else {
            EXPONENTS[rng.below(EXPONENTS.len())]
        };
        let v = vars[rng.below(3)];
        let id = match rng.below(24) {
            0 | 1 => g.constant(k),
            2 => g.add(a, b),
            3 => g.sub(a, b),
            4 => g.mul(a, b),
            5 => g.div(a, b),
            6 => g.neg(a),
            7 | 8 => g.powi(a, e),
            9 => g.sqrt(a),
            10 => g.sin(a),
            11 => g.cos(a),
            12 => g.atan2(a, b),
            13 => g.hold(a),
            14 => g.sum(&[a, b, c]),
            15 => g.product(&[a, b, c]),
            16 => g.scale(k, a),
            // With respect to a variable, or (a fault) to any node.
            17 => g.diff(a, if rng.below(4) == 0 { b } else { v }),
            18 => {
                let chain: Vec<(NodeId, NodeId)> =
                    vars.iter().copied().zip(dvars.iter().copied()).collect();
                g.time_derivative(a, &chain[..1 + rng.below(3)])
            }
            19 => g.substitute(&[a, b], &[(v, c)])[0],
            20 => {
                let name = NAMES[rng.below(NAMES.len())];
                let label = ["0", "elf", "1.5"][rng.below(3)];
                g.var(name, &format!("d{}", rng.below(2)), Some(label))
            }
            21 => {
                g.define_derivative(a, if rng.below(4) == 0 { b } else { v }, c);
                a
            }
            22 => {
                let x = g.add(a, b);
                let s2 = g.sin(x);
                let s2 = g.powi(s2, 2);
                let c2 = g.cos(x);
                let c2 = g.powi(c2, 2);
                let t = g.mul(s2, c);
                let u = g.mul(c2, c);
                g.add(t, u)
            }
            _ => {
                if g.take_fault().is_some() {
                    nfaults += 1;
                }
                g.powi(a, e.wrapping_neg())
            }
        };
        n.push(id);
    }
    if g.take_fault().is_some() {
        nfaults += 1;
    }
    g.check_invariants();
    let m = n.len();
    let mut outs: Vec<NodeId> = n[m.saturating_sub(6)..].to_vec();
    outs.extend((0..4).map(|_| n[rng.below(m)]));
    for (max_stmts, prefix) in [(800, "__sym"), (3, "1bad-prefix")] {
        let opts = EmitOptions {
            max_stmts,
            helper_prefix: prefix.to_owned(),
            ..EmitOptions::default()
        };
        let em = emit(&g, &outs, &opts);
        let _ = body(&em);
        for h in &em.helpers {
            let _ = pretty(h);
        }
        assert_eq!(token_ops(&em), em.ops, "seed {seed}: {}", body(&em));
    }
    for &o in &outs {
        if let Some(s) = g.display_bounded(o, 4000) {
            assert_eq!(g.display(o), s);
        }
    }
    let values: Vec<(NodeId, f64)> = vars
        .iter()
        .chain(&dvars)
        .map(|&v| (v, HOSTILE[rng.below(HOSTILE.len())]))
        .collect();
    let _ = g.eval_many(&outs, &values);
    let _ = g.eval_checked(&outs, &values[1..]);
    let _ = g.eval(outs[0], &[]);
    nfaults
}

#[test]
fn no_input_makes_the_engine_panic() {
    let start = std::time::Instant::now();
    let (programs, nops) = (400, 30);
    let mut panicked = Vec::new();
    let mut faults = 0;
    for seed in 0..programs {
        match std::panic::catch_unwind(|| hostile_program(seed, nops)) {
            Ok(f) => faults += f,
            Err(_) => panicked.push(seed),
        }
    }
    eprintln!(
        "{} expressions in {programs} programs, {faults} faults, {:?}",
        programs as usize * nops,
        start.elapsed()
    );
    assert!(panicked.is_empty(), "panicked for seeds {panicked:?}");
    assert!(
        faults > programs as usize / 2,
        "the programs hit faults ({faults})"
    );
}

// ---------------------------------------------------------------------------------------------
// Operation counts recounted from the emitted tokens, independently of the emitter's own
// bookkeeping, so that `OpCount` (which the generated docs and `OPERATION_COUNTS` report) is
// what the code executes.
//
// The convention, shared with `OpCount`:
// - every binary `+` and `-` is an addition; a unary `-` (a negation: `-t1`, `-T::lit(2.0) * x`,
//   `(-t1).sqrt()`) is free, since it folds into the neighbouring operation or into a constant;
//   a `-` is binary when the token before it ends an operand (an identifier, a literal, a group);
// - every `*` is a multiplication and every `/` a division;
// - `.sin()`, `.cos()`, `.sin_cos()` (one call for the pair) and `.atan2()` are trigonometric
//   calls, `.sqrt()` a square root;
// - `.powi(n)` is the multiplications of repeated squaring (`x¹³ = x⁸·x⁴·x`: 5), plus one
//   division when `n < 0`; `.mul_add(a, b)` would be one multiplication and one addition;
// - `T::lit(…)` is a constant, `->`, `::`, `;`, `=` and brackets are no operations.

/// Multiplications of `x.powi(m)` by square-and-multiply, counted by running it.
fn squaring_muls(m: u64) -> usize {
    let (mut muls, mut have_result, mut bits) = (0, false, m);
    // From the lowest bit: the running square doubles at each step after the first, and a set
    // bit multiplies it into the result (the first one just copies it).
    let mut first = true;
    while bits != 0 {
        if !first {
            muls += 1; // square
        }
        first = false;
        if bits & 1 == 1 {
            if have_result {
                muls += 1;
            }
            have_result = true;
        }
        bits >>= 1;
    }
    muls
}

/// Adds the operations of `ts` to `ops` (see the convention above).
fn count_tokens(ts: TokenStream, ops: &mut OpCount) {
    use proc_macro2::{Spacing, TokenTree};
    let toks: Vec<TokenTree> = ts.into_iter().collect();
    let mut after_operand = false;
    for (i, tt) in toks.iter().enumerate() {
        let next = toks.get(i + 1);
        match tt {
            TokenTree::Group(g) => {
                count_tokens(g.stream(), ops);
                after_operand = true;
            }
            TokenTree::Literal(_) => after_operand = true,
            TokenTree::Ident(id) => {
                let method =
                    i > 0 && matches!(&toks[i - 1], TokenTree::Punct(p) if p.as_char() == '.');
                if method {
                    match id.to_string().as_str() {
                        "sin" | "cos" | "sin_cos" | "atan2" => ops.trig += 1,
                        "sqrt" => ops.sqrt += 1,
                        "mul_add" => {
                            ops.mul += 1;
                            ops.add += 1;
                        }
                        "powi" => {
                            let Some(TokenTree::Group(arg)) = next else {
                                panic!("powi without an argument");
                            };
                            let n: i64 = arg
                                .stream()
                                .to_string()
                                .replace(' ', "")
                                .parse()
                                .expect("an integer exponent");
                            ops.mul += squaring_muls(n.unsigned_abs());
                            if n < 0 {
                                ops.div += 1;
                            }
                        }
                        other => panic!("unexpected method `{other}`"),
                    }
                }
                after_operand = true;
            }
            TokenTree::Punct(p) => {
                let arrow = p.as_char() == '-'
                    && p.spacing() == Spacing::Joint
                    && matches!(next, Some(TokenTree::Punct(q)) if q.as_char() == '>');
                match p.as_char() {
                    '+' => ops.add += 1,
                    '-' if after_operand && !arrow => ops.add += 1,
                    '*' => ops.mul += 1,
                    '/' => ops.div += 1,
                    _ => {}
                }
                after_operand = false;
            }
        }
    }
}

/// The operations of all the emitted code: statements, outputs and helper functions.
fn token_ops(em: &Emitted) -> OpCount {
    let mut ops = OpCount::default();
    for ts in em.stmts.iter().chain(&em.outputs).chain(&em.helpers) {
        count_tokens(ts.clone(), &mut ops);
    }
    ops
}

#[test]
fn token_counter_follows_the_convention() {
    let count = |s: &str| {
        let mut ops = OpCount::default();
        count_tokens(s.parse().expect("tokens"), &mut ops);
        (ops.add, ops.mul, ops.div, ops.trig, ops.sqrt)
    };
    assert_eq!(count("let t1 = -T::lit(2.0) * x - y;"), (1, 1, 0, 0, 0));
    assert_eq!(count("[-t1, (-t1).sqrt(), x - -y]"), (1, 0, 0, 0, 1));
    assert_eq!(count("let (s1, c1) = (a + b).sin_cos();"), (1, 0, 0, 1, 0));
    assert_eq!(
        count("x.powi(13) / y.powi(-2) + z.atan2(w)"),
        (1, 6, 2, 1, 0)
    );
    assert_eq!(
        count(
            "fn f<__S: ::cogdyn::Real>(inputs: [__S; 1]) -> [__S; 1] { let [x] = inputs; [x * x] }"
        ),
        (0, 1, 0, 0, 0)
    );
    for (m, muls) in [
        (0, 0),
        (1, 0),
        (2, 1),
        (3, 2),
        (4, 2),
        (13, 5),
        (1 << 31, 31),
    ] {
        assert_eq!(squaring_muls(m), muls, "x^{m}");
    }
}

/// `OpCount` equals the operations counted in the emitted tokens, for random kernels (whole
/// and split into helpers) whose outputs include repeats, negations of one another, constants
/// and variables.
#[test]
fn op_counts_match_the_emitted_tokens() {
    for seed in 0..60 {
        let mut rng = Rng::new(5000 + seed);
        let nvars = 3 + (seed as usize % 2);
        let points = random_points(&mut rng, nvars, 2);
        let prog = Program::random(&mut rng, nvars, 40, &points);
        let mut g = Graph::new();
        let vars = prog.vars(&mut g);
        let nodes = prog.build(&mut g, &vars, false);
        let n = nodes.len();
        let d = g.diff(nodes[n - 1], vars[0]);
        let mut outs = vec![nodes[n - 1], nodes[n - 2], d, g.zero, vars[1]];
        if seed % 2 == 1 {
            // Repeats: of an output, of a random node, and a node with its negation.
            let r = nodes[rng.below(n)];
            let nr = g.neg(r);
            outs.extend([nodes[n - 1], r, d, nr, r, nodes[rng.below(n)]]);
        }
        for max_stmts in [800, 4] {
            let opts = EmitOptions {
                max_stmts,
                ..EmitOptions::default()
            };
            let em = emit(&g, &outs, &opts);
            assert_eq!(
                token_ops(&em),
                em.ops,
                "seed {seed}, max_stmts {max_stmts}: {}",
                body(&em)
            );
        }
    }
}

/// A node requested at several output positions (a symmetric matrix: `H12` at `[0][1]` and
/// `[1][0]`) is computed once, bound to a temporary, and counted once.
#[test]
fn repeated_outputs_are_computed_once() {
    let mut g = Graph::new();
    let th2 = g.var("th2", "θ2", Some("2"));
    let c2 = g.cos(th2);
    let s2 = g.sin(th2);
    // H11 = a·s2² + b·(0.05·c2 + 0.1)² + c, H12 = a·s2² + d·c2·(0.05·c2 + 0.1) + e, H22 = k.
    let a = g.scale(0.05, c2);
    let k = g.constant(0.1);
    let t1 = g.add(a, k);
    let s22 = g.powi(s2, 2);
    let p = g.scale(3.85e-5, s22);
    let t12 = g.powi(t1, 2);
    let q = g.scale(0.0154, t12);
    let h11 = g.sum(&[p, q]);
    let k = g.constant(6.43e-5);
    let h11 = g.add(h11, k);
    let r = g.mul(c2, t1);
    let r = g.scale(7.7e-4, r);
    let h12 = g.sum(&[p, r]);
    let k = g.constant(1.29e-5);
    let h12 = g.add(h12, k);
    let h22 = g.constant(5.14e-5);
    let nh12 = g.neg(h12);
    let upper = emit(&g, &[h11, h12, h22], &EmitOptions::default());
    // Copying the tokens of the one `H12` to both positions (instead of requesting the node
    // twice) executes it twice: 2 additions and 2 multiplications more than counted.
    let mirrored = Emitted {
        outputs: [0, 1, 1, 2].map(|i| upper.outputs[i].clone()).to_vec(),
        ..upper.clone()
    };
    let extra = token_ops(&mirrored);
    assert_eq!((upper.ops.add, upper.ops.mul), (5, 7));
    assert_eq!((extra.add, extra.mul), (7, 9));
    let full = emit(&g, &[h11, h12, h12, h22], &EmitOptions::default());
    assert_eq!(full.ops, upper.ops, "{}", body(&full));
    assert_eq!(token_ops(&full), full.ops, "{}", body(&full));
    assert_eq!(full.outputs[1].to_string(), full.outputs[2].to_string());
    assert!(
        full.stmts.len() > upper.stmts.len(),
        "H12 is bound: {}",
        body(&full)
    );
    // The same with the repeat written as a negation (free) and split into helpers.
    for max_stmts in [800, 1] {
        let opts = EmitOptions {
            max_stmts,
            ..EmitOptions::default()
        };
        let em = emit(&g, &[h11, h12, nh12, h12, h22, h12], &opts);
        assert_eq!(em.ops, upper.ops, "{}", body(&em));
        assert_eq!(token_ops(&em), em.ops, "{}", body(&em));
    }
}
