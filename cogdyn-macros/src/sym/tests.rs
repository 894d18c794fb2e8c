//! Property tests on random expression DAGs, and the emitted-code fixture.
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
        let want: Vec<TokenStream> = want.iter().map(|&x| f64_tokens(x)).collect();
        let label = case.name;
        checks.push(quote! {
            let _ = Fixtures::#name::<f32>(#(#at32),*);
            let got = Fixtures::#name::<f64>(#(#at),*);
            for (i, (g, w)) in got.iter().zip([#(#want),*]).enumerate() {
                out.push((format!("{}[{}]", #label, i), *g, w));
            }
        });
        if !helpers.is_empty() {
            let label = format!("{}(generic impl)", case.name);
            checks.push(quote! {
                let got = GenericFixtures::<f64>::#name(#(#at),*);
                for (i, (g, w)) in got.iter().zip([#(#want),*]).enumerate() {
                    out.push((format!("{}[{}]", #label, i), *g, w));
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
        /// `(output, emitted code's value, Graph::eval's value)` for every case.
        pub fn check_all() -> Vec<(String, f64, f64)> {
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
