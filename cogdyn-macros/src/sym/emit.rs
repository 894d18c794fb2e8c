//! Rust emission: the DAG restricted to the requested outputs, as straight-line `let`s.
//!
//! - A node rendered twice or more gets a temporary `t1, t2, …`; the rest is inlined. Negations
//!   (`−x`) are never bound: they are free and fold into subtractions.
//! - So does an output requested at several positions of `outputs` (the mirrored entries of a
//!   symmetric matrix): it is computed once and its temporary returned at each (a negation at
//!   each, of a bound operand). A caller that instead copies one output's tokens to several
//!   places executes that expression at each, which [`OpCount`] does not count: request the
//!   node at every position.
//! - Every sine and cosine is bound to a named temporary (`s1`, `c12`, `s_1`); the two of one
//!   argument come from one `sin_cos()` call.
//! - Subtraction and division are recovered from the `−1` coefficients and negative powers of
//!   the canonical form: `a − 2b`, `a·b / (c·c)`.
//! - Signed variants share work: `k·a·b` is computed from a bound `a·b` (`-t3`, `2 * t3`), and a
//!   sum whose negation is also live is emitted as `-t4`.
//! - Above `max_stmts` statements the body is cut into `#[inline(never)]` helper functions that
//!   take and return their live values as arrays: `fn {prefix}_part1<__S: ::cogdyn::SimdReal>(inputs:
//!   [__S; n]) -> [__S; m]` for a generic scalar (its own parameter, so it fits inside an
//!   `impl<T: Real> X<T>` as well as beside generic methods), `[f64; n]` for a concrete one.
//!
//! - An inline expression is never nested deeper than [`MAX_INLINE_DEPTH`] operations: a
//!   node deeper than that gets a temporary, so that rendering (which recurses) cannot
//!   overflow the stack on deep expressions.
//!
//! [`OpCount`] counts what the emitted code executes.
//!
//! Nothing here panics for a graph built through the public constructors: every constant is
//! finite (so its literal parses), every variable's Rust name is a valid identifier (checked by
//! [`Graph::var`]), trig labels that would not make identifiers fall back to generic names, and
//! a `helper_prefix` that would not make identifiers is sanitized.

use std::collections::{HashMap, HashSet};

use proc_macro2::{Delimiter, Group, Ident, Literal, Spacing, Span, TokenStream, TokenTree};
use quote::quote;

use super::expr::{Graph, Node, NodeId, bits, val, valid_ident};

/// Inline nesting depth above which a node is bound to a temporary.
pub(super) const MAX_INLINE_DEPTH: usize = 64;

/// How to emit.
#[derive(Clone, Debug)]
pub struct EmitOptions {
    /// The scalar type, e.g. `T`; constants are emitted as `T::lit(0.05)`.
    pub scalar: TokenStream,
    /// Split into helper functions above this many `let`s.
    pub max_stmts: usize,
    /// Helper functions are named `{helper_prefix}_part1`, `…_part2`, …
    pub helper_prefix: String,
    /// How helpers are called, e.g. `Self::`.
    pub call_prefix: TokenStream,
}

impl Default for EmitOptions {
    /// `T`, 800 statements, `__sym_part{k}`, `Self::`.
    fn default() -> Self {
        EmitOptions {
            scalar: quote!(T),
            max_stmts: 800,
            helper_prefix: "__sym".to_owned(),
            call_prefix: quote!(Self::),
        }
    }
}

/// The emitted code.
#[derive(Clone, Debug)]
pub struct Emitted {
    /// `let` statements of the function body, in order (already including calls to helpers).
    pub stmts: Vec<TokenStream>,
    /// One expression per requested output, in order: a temporary's ident, an inline expression
    /// (parenthesize it before putting it next to an operator), or `T::lit(0.0)`.
    pub outputs: Vec<TokenStream>,
    /// Helper fn items (empty unless split); the caller places them in the same `impl` block.
    pub helpers: Vec<TokenStream>,
    pub ops: OpCount,
}

/// Arithmetic the emitted code executes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct OpCount {
    /// Binary additions and subtractions (negations are free and not counted).
    pub add: usize,
    /// Multiplications, including those of `x * x` and of `powi` by squaring.
    pub mul: usize,
    pub div: usize,
    /// `sin`, `cos`, a `sin_cos` pair (counted once) and `atan2`.
    pub trig: usize,
    pub sqrt: usize,
}

impl OpCount {
    pub fn total(&self) -> usize {
        self.add
            .saturating_add(self.mul)
            .saturating_add(self.div)
            .saturating_add(self.trig)
            .saturating_add(self.sqrt)
    }
}

impl std::ops::Add for OpCount {
    type Output = OpCount;
    fn add(self, o: OpCount) -> OpCount {
        OpCount {
            add: self.add.saturating_add(o.add),
            mul: self.mul.saturating_add(o.mul),
            div: self.div.saturating_add(o.div),
            trig: self.trig.saturating_add(o.trig),
            sqrt: self.sqrt.saturating_add(o.sqrt),
        }
    }
}

/// Emits straight-line code computing `outputs`.
pub fn emit(g: &Graph, outputs: &[NodeId], opts: &EmitOptions) -> Emitted {
    let mut em = Emitter::new(g, opts);
    let order = em.live(outputs);
    em.pair_negated_sums(&order);
    em.count_refs(&order, outputs);
    em.limit_depth(&order);
    let mut stmts = Vec::new();
    for &p in &order {
        if em.refs(p) == 0 || em.names.contains_key(&p) || !em.needs_let(p) {
            continue;
        }
        stmts.push(em.statement(p));
    }
    let mut out_uses = Vec::new();
    let mut outs = Vec::with_capacity(outputs.len());
    for &o in outputs {
        outs.push(em.render(o).ts);
        out_uses.extend(em.take_uses());
    }
    let ops = em.ops;
    let max = opts.max_stmts.max(1);
    if stmts.len() <= max {
        return Emitted {
            stmts: stmts.into_iter().map(|s| s.ts).collect(),
            outputs: outs,
            helpers: Vec::new(),
            ops,
        };
    }
    let (stmts, helpers) = split(stmts, &out_uses, max, opts);
    Emitted {
        stmts,
        outputs: outs,
        helpers,
        ops,
    }
}

/// Binding strength of an emitted expression, weakest first.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Prec {
    Add,
    Mul,
    Unary,
    /// Identifiers, calls, method calls, parenthesized expressions.
    Atom,
}

struct Expr {
    ts: TokenStream,
    prec: Prec,
}

impl Expr {
    fn new(ts: TokenStream, prec: Prec) -> Self {
        Expr { ts, prec }
    }
    /// The tokens, parenthesized if they bind weaker than `min`.
    fn at(self, min: Prec) -> TokenStream {
        let ts = self.ts;
        if self.prec < min { quote!((#ts)) } else { ts }
    }
}

/// One `let` statement with the names it defines and reads (for splitting).
struct Stmt {
    defs: Vec<Ident>,
    uses: Vec<Ident>,
    ts: TokenStream,
}

struct Emitter<'a> {
    g: &'a Graph,
    opts: &'a EmitOptions,
    /// How many times the emitted code mentions each node.
    refs: HashMap<NodeId, usize>,
    /// Bound nodes: temporaries and trig names.
    names: HashMap<NodeId, Ident>,
    /// Sums emitted as the negation of an older live sum: `−(a + b)` from `a + b`.
    neg_sum: HashMap<NodeId, NodeId>,
    /// Nodes bound to a temporary because they would be inlined too deep.
    deep: HashSet<NodeId>,
    taken: HashSet<String>,
    temps: usize,
    generic_trig: usize,
    ops: OpCount,
    /// Names read by the statement being rendered, in first-use order.
    uses: Vec<Ident>,
    used: HashSet<Ident>,
}

impl<'a> Emitter<'a> {
    fn new(g: &'a Graph, opts: &'a EmitOptions) -> Self {
        Emitter {
            g,
            opts,
            refs: HashMap::new(),
            names: HashMap::new(),
            neg_sum: HashMap::new(),
            deep: HashSet::new(),
            // Temporaries must never shadow a variable, live or not.
            taken: g
                .vars
                .iter()
                .map(|v| v.rust_name.clone())
                .chain(["inputs".to_owned()])
                .collect(),
            temps: 0,
            generic_trig: 0,
            ops: OpCount::default(),
            uses: Vec::new(),
            used: HashSet::new(),
        }
    }

    fn refs(&self, id: NodeId) -> usize {
        self.refs.get(&id).copied().unwrap_or(0)
    }

    /// `−x`: rendered inline at every use, so it never gets a temporary of its own.
    fn is_negation(&self, id: NodeId) -> bool {
        match self.g.node(id) {
            Node::Mul(k, fs) if val(*k) == -1.0 => {
                (fs.len() == 1 && self.denominator(fs[0]).is_none())
                    || self.monomial(-1.0, fs).is_some()
            }
            Node::Add(..) => self.neg_sum.contains_key(&id),
            _ => false,
        }
    }

    /// The node `Π fs` of a product `k · Π fs` with `k ≠ 1`, which the product is computed
    /// from: `2·a·b` and `−a·b` share one `a·b` (the graph creates it with the product).
    fn monomial(&self, k: f64, fs: &[NodeId]) -> Option<NodeId> {
        if k == 1.0 || fs.len() < 2 {
            return None;
        }
        self.g.lookup(&Node::Mul(bits(1.0), fs.into()))
    }

    /// The sum `−c − Σ t` of a sum `c + Σ t`, if the graph has it.
    fn negated_sum(&self, c: f64, ts: &[NodeId]) -> Option<NodeId> {
        let mut neg: Vec<NodeId> = ts
            .iter()
            .map(|&t| match self.g.node(t) {
                Node::Mul(k, fs) if val(*k) == -1.0 && fs.len() == 1 => Some(fs[0]),
                Node::Mul(k, fs) => self.g.lookup(&Node::Mul(bits(-val(*k)), fs.clone())),
                _ => self.g.lookup(&Node::Mul(bits(-1.0), Box::new([t]))),
            })
            .collect::<Option<_>>()?;
        neg.sort_unstable();
        self.g.lookup(&Node::Add(bits(-c), neg.into()))
    }

    /// The nodes the outputs depend on, ascending, with the monomials products are computed from.
    fn live(&self, outputs: &[NodeId]) -> Vec<NodeId> {
        let mut order = self.g.collect(outputs, |_| false);
        let monomials: Vec<NodeId> = order
            .iter()
            .filter_map(|&p| match self.g.node(p) {
                Node::Mul(k, fs) => self.monomial(val(*k), fs),
                _ => None,
            })
            .collect();
        // A monomial has the same children as its product, so the set stays closed.
        order.extend(monomials);
        order.sort_unstable();
        order.dedup();
        order
    }

    /// Fills `neg_sum`: of a sum and its negation, both live, the younger is emitted as `−older`.
    fn pair_negated_sums(&mut self, order: &[NodeId]) {
        let live: HashSet<NodeId> = order.iter().copied().collect();
        for &a in order {
            if let Node::Add(c, ts) = self.g.node(a)
                && let Some(b) = self.negated_sum(val(*c), ts)
                && b < a
                && live.contains(&b)
            {
                self.neg_sum.insert(a, b);
            }
        }
    }

    /// `(b, m)` for a factor `b⁻ᵐ` that a product renders in its denominator. Not `b^i32::MIN`,
    /// since `b.powi(2147483648)` would not fit `powi`'s `i32`: it stays in the numerator as
    /// `b.powi(-2147483648)`.
    fn denominator(&self, f: NodeId) -> Option<(NodeId, u32)> {
        match self.g.node(f) {
            Node::Powi(b, n) if *n < 0 && *n != i32::MIN => Some((*b, n.unsigned_abs())),
            _ => None,
        }
    }

    fn needs_let(&self, id: NodeId) -> bool {
        match self.g.node(id) {
            Node::Sin(_) | Node::Cos(_) => true,
            Node::Var(_) | Node::Const(_) => false,
            _ => (!self.is_negation(id) && self.refs(id) >= 2) || self.deep.contains(&id),
        }
    }

    /// The children a node's rendering mentions, with multiplicity (trig arguments excepted:
    /// see `count_refs`).
    fn rendered_children(&self, id: NodeId) -> Vec<(NodeId, usize)> {
        match self.g.node(id) {
            Node::Const(_) | Node::Var(_) | Node::Sin(_) | Node::Cos(_) => Vec::new(),
            Node::Add(_, ts) => match self.neg_sum.get(&id) {
                Some(&b) => vec![(b, 1)],
                None => ts.iter().map(|&t| (t, 1)).collect(),
            },
            Node::Mul(k, fs) => match self.monomial(val(*k), fs) {
                Some(m) => vec![(m, 1)],
                None => self.factor_mentions(fs),
            },
            Node::Powi(b, n) => vec![(*b, if n.unsigned_abs() == 2 { 2 } else { 1 })],
            Node::Sqrt(a) | Node::Hold(a) => vec![(*a, 1)],
            Node::Atan2([y, x]) => vec![(*y, 1), (*x, 1)],
        }
    }

    /// The mentions of the factors of a product written out (`b⁻²` is `b * b` below the line).
    fn factor_mentions(&self, fs: &[NodeId]) -> Vec<(NodeId, usize)> {
        fs.iter()
            .map(|&f| match self.denominator(f) {
                Some((b, 2)) => (b, 2),
                Some((b, _)) => (b, 1),
                None => (f, 1),
            })
            .collect()
    }

    /// Fills `refs`, visiting parents before children (descending ids).
    fn count_refs(&mut self, order: &[NodeId], outputs: &[NodeId]) {
        // An output requested at k positions is mentioned k times: repeated, it is bound
        // (`needs_let`) and computed once.
        for &o in outputs {
            *self.refs.entry(o).or_default() += 1;
        }
        for &p in order.iter().rev() {
            // The sine and cosine of `p` are younger than `p`, so their counts are final by now;
            // one `sin_cos()` (or one `sin()`) mentions `p` once.
            let trig_users = [Node::Sin(p), Node::Cos(p)]
                .iter()
                .filter_map(|n| self.g.lookup(n))
                .filter(|&t| self.refs(t) > 0)
                .count();
            if trig_users > 0 {
                *self.refs.entry(p).or_default() += 1;
            }
            let r = self.refs(p);
            if r == 0 {
                continue;
            }
            let mult = if self.is_negation(p) { r } else { 1 };
            for (c, n) in self.rendered_children(p) {
                let e = self.refs.entry(c).or_default();
                *e = e.saturating_add(n.saturating_mul(mult));
            }
        }
    }

    /// Fills `deep`: ascending, the inline height of each live node (0 if it is bound, else 1
    /// plus that of its highest rendered child); a node whose height would pass
    /// `MAX_INLINE_DEPTH` is bound instead. The height counts a product's monomial as one more
    /// level than its factors, so it may overestimate, never underestimate.
    fn limit_depth(&mut self, order: &[NodeId]) {
        let mut height: HashMap<NodeId, usize> = HashMap::new();
        for &p in order {
            if self.refs(p) == 0 {
                continue;
            }
            let mut h = 0;
            if !self.needs_let(p) {
                let mut kids = self.rendered_children(p);
                // A product whose monomial is not bound writes out the factors instead.
                if let Node::Mul(_, fs) = self.g.node(p) {
                    kids.extend(self.factor_mentions(fs));
                }
                h = 1 + kids
                    .iter()
                    .map(|(c, _)| height.get(c).copied().unwrap_or(0))
                    .max()
                    .unwrap_or(0);
                if h > MAX_INLINE_DEPTH && !matches!(self.g.node(p), Node::Var(_) | Node::Const(_))
                {
                    self.deep.insert(p);
                    h = 0;
                }
            }
            height.insert(p, h);
        }
    }

    /// A fresh identifier: `base`, or `base_2`, `base_3`, … if taken.
    fn fresh(&mut self, base: String) -> Ident {
        let mut name = base.clone();
        let mut k = 2;
        while self.taken.contains(&name) {
            name = format!("{base}_{k}");
            k += 1;
        }
        self.taken.insert(name.clone());
        Ident::new(&name, Span::call_site())
    }

    fn mention(&mut self, ident: &Ident) {
        if self.used.insert(ident.clone()) {
            self.uses.push(ident.clone());
        }
    }

    /// The names mentioned since the last call.
    fn take_uses(&mut self) -> Vec<Ident> {
        self.used.clear();
        std::mem::take(&mut self.uses)
    }

    /// `T::lit(x)` for `x ≥ 0`, with the shortest round-trip decimal.
    fn lit(&self, x: f64) -> TokenStream {
        let mut s = format!("{x:?}");
        if !s.contains(['.', 'e', 'E']) {
            s.push_str(".0");
        }
        // Every stored constant is finite, and the `Debug` form of a finite, non-negative
        // `f64` (`0.05`, `1e-7`, `1.5e300`) is a float literal, so the fallback is never taken.
        let l: Literal = s.parse().unwrap_or_else(|_| Literal::f64_unsuffixed(0.0));
        let scalar = &self.opts.scalar;
        quote!(#scalar::lit(#l))
    }

    /// The sine/cosine temporary name stem of an argument: its variable's label, or the labels
    /// of a plain sum of labelled variables.
    fn trig_label(&self, a: NodeId) -> Option<String> {
        let label = |t: NodeId| self.g.var_info(t).and_then(|v| v.trig_label.clone());
        match self.g.node(a) {
            Node::Var(_) => label(a),
            Node::Add(c, ts) if val(*c) == 0.0 => {
                let labels: Vec<String> = ts.iter().map(|&t| label(t)).collect::<Option<_>>()?;
                let sep = if labels.iter().all(|l| l.chars().count() == 1) {
                    ""
                } else {
                    "_"
                };
                Some(labels.join(sep))
            }
            _ => None,
        }
    }

    /// The `let` binding node `p` (and its trig partner).
    fn statement(&mut self, p: NodeId) -> Stmt {
        self.take_uses();
        let (defs, ts) = match *self.g.node(p) {
            Node::Sin(a) | Node::Cos(a) => {
                let live = |n: Node| self.g.lookup(&n).filter(|&t| self.refs(t) > 0);
                // `p` itself is one of the two (it is live: the caller checked its refs).
                let (sin, cos) = match self.g.node(p) {
                    Node::Sin(_) => (Some(p), live(Node::Cos(a))),
                    _ => (live(Node::Sin(a)), Some(p)),
                };
                let stem = match self.trig_label(a) {
                    Some(l) if valid_ident(&format!("s{l}")) && valid_ident(&format!("c{l}")) => l,
                    _ => {
                        self.generic_trig += 1;
                        format!("_{}", self.generic_trig)
                    }
                };
                let recv = self.render(a).at(Prec::Atom);
                self.ops.trig += 1;
                let si = sin.map(|s| {
                    let si = self.fresh(format!("s{stem}"));
                    self.names.insert(s, si.clone());
                    si
                });
                let ci = cos.map(|c| {
                    let ci = self.fresh(format!("c{stem}"));
                    self.names.insert(c, ci.clone());
                    ci
                });
                match (si, ci) {
                    (Some(si), Some(ci)) => (
                        vec![si.clone(), ci.clone()],
                        quote!(let (#si, #ci) = #recv.sin_cos();),
                    ),
                    (Some(si), None) => (vec![si.clone()], quote!(let #si = #recv.sin();)),
                    (None, Some(ci)) => (vec![ci.clone()], quote!(let #ci = #recv.cos();)),
                    // Not reached: `p` is one of the two.
                    (None, None) => (Vec::new(), TokenStream::new()),
                }
            }
            _ => {
                let e = self.render_def(p).ts;
                self.temps += 1;
                let t = self.fresh(format!("t{}", self.temps));
                self.names.insert(p, t.clone());
                (vec![t.clone()], quote!(let #t = #e;))
            }
        };
        Stmt {
            defs,
            uses: self.take_uses(),
            ts,
        }
    }

    /// A mention of `id`: its name if bound, else its inline expression.
    fn render(&mut self, id: NodeId) -> Expr {
        if let Some(name) = self.names.get(&id).cloned() {
            self.mention(&name);
            return Expr::new(quote!(#name), Prec::Atom);
        }
        match self.g.node(id) {
            Node::Var(_) => {
                // `Graph::var` checked the name with `valid_ident`; a `Var` always has its info.
                let rust_name = self.g.var_info(id).map_or("_", |v| v.rust_name.as_str());
                let name = Ident::new(rust_name, Span::call_site());
                self.mention(&name);
                Expr::new(quote!(#name), Prec::Atom)
            }
            Node::Const(c) => {
                let c = val(*c);
                let l = self.lit(c.abs());
                if c < 0.0 {
                    Expr::new(quote!(-#l), Prec::Unary)
                } else {
                    Expr::new(l, Prec::Atom)
                }
            }
            _ => self.render_def(id),
        }
    }

    /// The defining expression of a compound node.
    fn render_def(&mut self, id: NodeId) -> Expr {
        if let Some(&b) = self.neg_sum.get(&id) {
            let b = self.render(b).at(Prec::Unary);
            return Expr::new(quote!(-#b), Prec::Unary);
        }
        match self.g.node(id).clone() {
            Node::Add(c, ts) => self.render_add(val(c), &ts),
            Node::Mul(k, fs) => self.render_mul(val(k), &fs, true),
            Node::Powi(b, n) => self.render_powi(b, i64::from(n)),
            Node::Sqrt(a) => {
                let a = self.render(a).at(Prec::Atom);
                self.ops.sqrt += 1;
                Expr::new(quote!(#a.sqrt()), Prec::Atom)
            }
            Node::Atan2([y, x]) => {
                let y = self.render(y).at(Prec::Atom);
                let x = self.render(x).ts;
                self.ops.trig += 1;
                Expr::new(quote!(#y.atan2(#x)), Prec::Atom)
            }
            Node::Hold(a) => self.render(a),
            Node::Const(_) | Node::Var(_) => self.render(id),
            // Not reached (every live sine and cosine is bound by `statement` before it is
            // mentioned), but correct if it were.
            Node::Sin(a) => {
                let a = self.render(a).at(Prec::Atom);
                self.ops.trig += 1;
                Expr::new(quote!(#a.sin()), Prec::Atom)
            }
            Node::Cos(a) => {
                let a = self.render(a).at(Prec::Atom);
                self.ops.trig += 1;
                Expr::new(quote!(#a.cos()), Prec::Atom)
            }
        }
    }

    fn render_add(&mut self, c: f64, ts: &[NodeId]) -> Expr {
        // Positive terms first, then subtractions, then the constant. Inline products that
        // share a coefficient magnitude are written once as `|k| · (a ± b …)`: one
        // multiplication per group instead of one per term.
        let mut pos = Vec::new();
        let mut neg = Vec::new();
        let mut groups: Vec<(u64, Vec<NodeId>)> = Vec::new();
        for &t in ts {
            if let Node::Mul(k, _) = self.g.node(t)
                && val(*k).abs() != 1.0
                && !self.names.contains_key(&t)
            {
                let key = val(*k).abs().to_bits();
                match groups.iter_mut().find(|(g, _)| *g == key) {
                    Some((_, members)) => members.push(t),
                    None => groups.push((key, vec![t])),
                }
            }
        }
        let grouped: Vec<NodeId> = groups
            .iter()
            .filter(|(_, m)| m.len() > 1)
            .flat_map(|(_, m)| m.iter().copied())
            .collect();
        for &t in ts {
            if grouped.contains(&t) {
                continue;
            }
            match self.g.node(t) {
                Node::Mul(k, fs) if val(*k) < 0.0 && !self.names.contains_key(&t) => {
                    let fs = fs.clone();
                    neg.push(self.render_mul(val(*k), &fs, false).at(Prec::Mul));
                }
                _ => pos.push(self.render(t).at(Prec::Mul)),
            }
        }
        for (key, members) in groups.into_iter().filter(|(_, m)| m.len() > 1) {
            let (mut plus, mut minus) = (Vec::new(), Vec::new());
            for t in members {
                // Grouped terms are products (see above).
                let Node::Mul(k, fs) = self.g.node(t).clone() else {
                    continue;
                };
                let unit = self.render_unit(val(k), &fs).at(Prec::Mul);
                if val(k) < 0.0 {
                    minus.push(unit);
                } else {
                    plus.push(unit);
                }
            }
            let all_negative = plus.is_empty();
            let inner = if all_negative {
                self.join_sum(minus, Vec::new())
            } else {
                self.join_sum(plus, minus)
            };
            let l = self.lit(f64::from_bits(key));
            self.ops.mul += 1;
            let term = quote!(#l * (#inner));
            if all_negative {
                neg.push(term);
            } else {
                pos.push(term);
            }
        }
        if c > 0.0 {
            pos.push(self.lit(c));
        } else if c < 0.0 {
            neg.push(self.lit(-c));
        }
        let out = self.join_sum(pos, neg);
        Expr::new(out, Prec::Add)
    }

    /// `Π fs` of a product `k · Π fs` (its magnitude-one part), through its bound monomial if
    /// there is one.
    fn render_unit(&mut self, k: f64, fs: &[NodeId]) -> Expr {
        if let Some(m) = self.monomial(k, fs)
            && self.names.contains_key(&m)
        {
            return self.render(m);
        }
        self.render_mul(1.0, fs, true)
    }

    /// `a + b … − c − d …`, counting its additions.
    fn join_sum(&mut self, plus: Vec<TokenStream>, minus: Vec<TokenStream>) -> TokenStream {
        let items: Vec<(bool, TokenStream)> = plus
            .into_iter()
            .map(|t| (false, t))
            .chain(minus.into_iter().map(|t| (true, t)))
            .collect();
        self.ops.add += items.len().saturating_sub(1);
        let mut out = TokenStream::new();
        for (i, (minus, t)) in items.into_iter().enumerate() {
            out = match (i, minus) {
                (0, false) => t,
                (0, true) => quote!(-#t),
                (_, false) => quote!(#out + #t),
                (_, true) => quote!(#out - #t),
            };
        }
        out
    }

    /// `k · Π fs`, or `|k| · Π fs` when `!signed` (for a subtraction).
    fn render_mul(&mut self, k: f64, fs: &[NodeId], signed: bool) -> Expr {
        let negate = signed && k < 0.0;
        // A monomial mentioned only here is not bound: then writing the factors out directly
        // mentions the same names and saves `T::lit(1.0) *` in `2 / (x * y)`.
        if let Some(m) = self.monomial(k, fs)
            && self.names.contains_key(&m)
        {
            let e = self.render(m);
            let (mut out, mut prec) = if k.abs() == 1.0 {
                (e.ts, e.prec)
            } else {
                let l = self.lit(k.abs());
                let t = e.at(Prec::Mul);
                self.ops.mul += 1;
                (quote!(#l * #t), Prec::Mul)
            };
            if negate {
                // `-a * b` is `(-a) * b`, the same number as `-(a * b)`.
                out = quote!(-#out);
                prec = if prec == Prec::Atom {
                    Prec::Unary
                } else {
                    Prec::Mul
                };
            }
            return Expr::new(out, prec);
        }
        let mut num: Vec<Expr> = Vec::new();
        let mut den: Vec<Expr> = Vec::new();
        if k.abs() != 1.0 {
            num.push(Expr::new(self.lit(k.abs()), Prec::Atom));
        }
        for &f in fs {
            match self.denominator(f) {
                Some((b, 1)) => den.push(self.render(b)),
                Some((b, 2)) => {
                    // Mentioned twice, so `b` is an atom or a temporary.
                    let e = self.render(b).at(Prec::Unary);
                    den.push(Expr::new(e.clone(), Prec::Atom));
                    den.push(Expr::new(e, Prec::Atom));
                }
                Some((b, m)) => den.push(self.render_powi(b, i64::from(m))),
                None => num.push(self.render(f)),
            }
        }
        let single = num.len() == 1 && den.is_empty();
        self.ops.mul += num.len().saturating_sub(1) + den.len().saturating_sub(1);
        let mut prec = match (&num[..], den.is_empty()) {
            ([only], true) => only.prec,
            _ => Prec::Mul,
        };
        let mut out = if num.is_empty() {
            self.lit(1.0)
        } else {
            product(num.into_iter().map(|e| e.at(Prec::Mul)))
        };
        if !den.is_empty() {
            self.ops.div += 1;
            let d = match <[Expr; 1]>::try_from(den) {
                Ok([only]) => only.at(Prec::Unary),
                Err(den) => {
                    let p = product(den.into_iter().map(|e| e.at(Prec::Mul)));
                    quote!((#p))
                }
            };
            out = quote!(#out / #d);
        }
        if negate {
            // `-a * b` is `(-a) * b`, the same number as `-(a * b)`.
            out = quote!(-#out);
            prec = if single && prec == Prec::Atom {
                Prec::Unary
            } else {
                Prec::Mul
            };
        }
        Expr::new(out, prec)
    }

    /// `bⁿ` (`n` is an `i32` widened, so that `−n` cannot overflow).
    fn render_powi(&mut self, b: NodeId, n: i64) -> Expr {
        let m = n.unsigned_abs();
        if n == i64::from(i32::MIN) {
            // `1 / b.powi(2147483648)` would not fit `powi`'s `i32`.
            let e = self.render(b).at(Prec::Atom);
            self.ops.mul += powi_muls(m);
            self.ops.div += 1;
            let l = Literal::u64_unsuffixed(m);
            return Expr::new(quote!(#e.powi(-#l)), Prec::Atom);
        }
        let pos = match m {
            2 => {
                // Mentioned twice, so `b` is an atom or a temporary.
                let e = self.render(b).at(Prec::Unary);
                self.ops.mul += 1;
                Expr::new(quote!(#e * #e), Prec::Mul)
            }
            _ => {
                let e = self.render(b);
                if m == 1 {
                    e
                } else {
                    let e = e.at(Prec::Atom);
                    self.ops.mul += powi_muls(m);
                    let l = Literal::u64_unsuffixed(m);
                    Expr::new(quote!(#e.powi(#l)), Prec::Atom)
                }
            }
        };
        if n > 0 {
            return pos;
        }
        self.ops.div += 1;
        let one = self.lit(1.0);
        let d = pos.at(Prec::Unary);
        Expr::new(quote!(#one / #d), Prec::Mul)
    }
}

/// `a * b * …` (left-associated).
fn product(items: impl Iterator<Item = TokenStream>) -> TokenStream {
    items.reduce(|acc, t| quote!(#acc * #t)).unwrap_or_default()
}

/// Multiplications of `x.powi(m)` by repeated squaring (`⌊log₂ m⌋ + popcount(m) − 1`; 0 for
/// `m ≤ 1`).
fn powi_muls(m: u64) -> usize {
    match m.checked_ilog2() {
        Some(log) => (log + m.count_ones() - 1) as usize,
        None => 0,
    }
}

/// Cuts the statements into helper functions of at most `max` statements each.
fn split(
    stmts: Vec<Stmt>,
    out_uses: &[Ident],
    max: usize,
    opts: &EmitOptions,
) -> (Vec<TokenStream>, Vec<TokenStream>) {
    let chunks: Vec<&[Stmt]> = stmts.chunks(max).collect();
    // The last chunk reading each name (outputs read after every chunk).
    let mut last_use: HashMap<String, usize> = HashMap::new();
    for (ci, chunk) in chunks.iter().enumerate() {
        for u in chunk.iter().flat_map(|s| &s.uses) {
            last_use.insert(u.to_string(), ci);
        }
    }
    for u in out_uses {
        last_use.insert(u.to_string(), usize::MAX);
    }
    // A generic scalar (`T`) becomes the helper's own parameter `__S`, so that the helpers fit
    // both an `impl<T: Real> X<T>` (where redeclaring `T` is an error) and an impl whose methods
    // are generic; a concrete scalar (`f64`) is used as is.
    let mut tts = opts.scalar.clone().into_iter();
    let (generics, scalar, generic) = match (tts.next(), tts.next()) {
        (Some(TokenTree::Ident(i)), None) if i != "f32" && i != "f64" => {
            let s = Ident::new("__S", Span::call_site());
            (quote!(<#s: ::cogdyn::SimdReal>), quote!(#s), Some((i, s)))
        }
        _ => (TokenStream::new(), opts.scalar.clone(), None),
    };
    let call = &opts.call_prefix;
    let prefix = helper_prefix(&opts.helper_prefix);
    let mut body = Vec::with_capacity(chunks.len());
    let mut helpers = Vec::with_capacity(chunks.len());
    for (ci, chunk) in chunks.iter().enumerate() {
        let defined: HashSet<String> = chunk
            .iter()
            .flat_map(|s| &s.defs)
            .map(Ident::to_string)
            .collect();
        let mut inputs: Vec<&Ident> = Vec::new();
        let mut seen: HashSet<&Ident> = HashSet::new();
        for u in chunk.iter().flat_map(|s| &s.uses) {
            if !defined.contains(&u.to_string()) && seen.insert(u) {
                inputs.push(u);
            }
        }
        let outputs: Vec<&Ident> = chunk
            .iter()
            .flat_map(|s| &s.defs)
            .filter(|d| last_use.get(&d.to_string()).is_some_and(|&l| l > ci))
            .collect();
        let name = Ident::new(&format!("{prefix}_part{}", ci + 1), Span::call_site());
        let (n, m) = (
            Literal::usize_unsuffixed(inputs.len()),
            Literal::usize_unsuffixed(outputs.len()),
        );
        let lets = chunk.iter().map(|s| match &generic {
            Some((from, to)) => rename(s.ts.clone(), from, to),
            None => s.ts.clone(),
        });
        helpers.push(quote! {
            #[doc(hidden)]
            #[inline(never)]
            fn #name #generics(inputs: [#scalar; #n]) -> [#scalar; #m] {
                let [#(#inputs),*] = inputs;
                #(#lets)*
                [#(#outputs),*]
            }
        });
        body.push(quote!(let [#(#outputs),*] = #call #name([#(#inputs),*]);));
    }
    (body, helpers)
}

/// `prefix` if `{prefix}_part1` is an identifier, else `prefix` with every character but ASCII
/// letters, digits and `_` replaced by `_` (and a `_` before a leading digit), which makes
/// `{…}_part{k}` an identifier (never a keyword, because of `_part`).
fn helper_prefix(prefix: &str) -> String {
    if valid_ident(&format!("{prefix}_part1")) {
        return prefix.to_owned();
    }
    let mut out: String = prefix
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    if out.starts_with(|c: char| c.is_ascii_digit()) {
        out.insert(0, '_');
    }
    out
}

/// `ts` with every identifier `from` replaced by `to`.
fn rename(ts: TokenStream, from: &Ident, to: &Ident) -> TokenStream {
    ts.into_iter()
        .map(|tt| match tt {
            TokenTree::Ident(i) if i == *from => TokenTree::Ident(to.clone()),
            TokenTree::Group(g) => {
                let mut n = Group::new(g.delimiter(), rename(g.stream(), from, to));
                n.set_span(g.span());
                TokenTree::Group(n)
            }
            other => other,
        })
        .collect()
}

/// Formats tokens roughly as rustfmt would (for golden files and debugging): one statement a
/// line, braces indented, the usual spacing.
pub fn pretty(ts: &TokenStream) -> String {
    #[derive(Clone, PartialEq)]
    enum Tok {
        Word(String),
        Op(String),
        Open(char),
        Close(char),
    }
    fn flatten(ts: TokenStream, out: &mut Vec<Tok>) {
        let mut pending = String::new();
        for tt in ts {
            if let TokenTree::Punct(p) = &tt {
                pending.push(p.as_char());
                if p.spacing() == Spacing::Alone {
                    out.push(Tok::Op(std::mem::take(&mut pending)));
                }
                continue;
            }
            if !pending.is_empty() {
                out.push(Tok::Op(std::mem::take(&mut pending)));
            }
            match tt {
                TokenTree::Group(g) => {
                    let (o, c) = match g.delimiter() {
                        Delimiter::Parenthesis => ('(', ')'),
                        Delimiter::Bracket => ('[', ']'),
                        Delimiter::Brace => ('{', '}'),
                        Delimiter::None => {
                            flatten(g.stream(), out);
                            continue;
                        }
                    };
                    out.push(Tok::Open(o));
                    flatten(g.stream(), out);
                    out.push(Tok::Close(c));
                }
                TokenTree::Ident(i) => out.push(Tok::Word(i.to_string())),
                TokenTree::Literal(l) => out.push(Tok::Word(l.to_string())),
                TokenTree::Punct(p) => out.push(Tok::Op(p.as_char().to_string())),
            }
        }
        if !pending.is_empty() {
            out.push(Tok::Op(pending));
        }
    }
    let keyword = |w: &str| {
        matches!(
            w,
            "let" | "mut" | "in" | "return" | "if" | "match" | "as" | "for" | "while"
        )
    };
    let mut toks = Vec::new();
    flatten(ts.clone(), &mut toks);
    let mut out = String::new();
    let mut indent = 0usize;
    let mut line_start = true;
    // Open delimiters, with whether a `[` opens an attribute.
    let mut stack: Vec<(char, bool)> = Vec::new();
    let mut prev: Option<Tok> = None;
    let mut prev_unary = false;
    for tok in toks {
        let newline = |out: &mut String, line_start: &mut bool| {
            if !*line_start {
                out.push('\n');
                *line_start = true;
            }
        };
        if tok == Tok::Close('}') {
            newline(&mut out, &mut line_start);
            indent = indent.saturating_sub(1);
        }
        let space = match (&prev, &tok) {
            _ if line_start => false,
            (None, _) | (_, Tok::Close(_)) | (Some(Tok::Open(_)), _) => false,
            (_, Tok::Open('{')) => true,
            (_, Tok::Op(o)) if matches!(o.as_str(), "," | ";" | "." | ":") => false,
            (Some(Tok::Op(o)), _) if matches!(o.as_str(), "." | "::" | "#" | "<") => false,
            (Some(Tok::Op(_)), _) if prev_unary => false,
            (Some(Tok::Op(p)), Tok::Op(o)) if o == "::" => p != ">",
            (Some(p), Tok::Op(o)) if o == "::" => !matches!(p, Tok::Word(_)),
            (Some(Tok::Word(_)), Tok::Op(o)) if o == "!" => false,
            (Some(Tok::Op(o)), Tok::Open(_)) if o == "!" => false,
            (_, Tok::Op(o)) if o == ">" => false,
            (Some(Tok::Word(_)), Tok::Op(o)) if o == "<" => false,
            (Some(Tok::Word(w)), Tok::Open(_)) => keyword(w),
            (Some(Tok::Op(o)), Tok::Open('(')) if o == ">" => false,
            (Some(Tok::Close(_)), Tok::Open('(')) => false,
            _ => true,
        };
        prev_unary = matches!(&tok, Tok::Op(o) if matches!(o.as_str(), "-" | "*" | "&"))
            && matches!(prev, None | Some(Tok::Open(_)) | Some(Tok::Op(_)));
        if line_start {
            out.push_str(&"    ".repeat(indent));
            line_start = false;
        } else if space {
            out.push(' ');
        }
        match &tok {
            Tok::Word(w) | Tok::Op(w) => out.push_str(w),
            Tok::Open(c) | Tok::Close(c) => out.push(*c),
        }
        match &tok {
            Tok::Open(c) => {
                let attr = *c == '[' && prev == Some(Tok::Op("#".into()));
                stack.push((*c, attr));
                if *c == '{' {
                    indent += 1;
                    newline(&mut out, &mut line_start);
                }
            }
            Tok::Close(_) => {
                if let Some((o, attr)) = stack.pop()
                    && (o == '{' || attr)
                {
                    newline(&mut out, &mut line_start);
                }
            }
            Tok::Op(o) if o == ";" && matches!(stack.last(), None | Some(('{', _))) => {
                newline(&mut out, &mut line_start);
            }
            _ => {}
        }
        prev = Some(tok);
    }
    if !line_start {
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_link() -> (Graph, NodeId, NodeId, NodeId) {
        let mut g = Graph::new();
        let th1 = g.var("th1", "θ1", Some("1"));
        let th2 = g.var("th2", "θ2", Some("2"));
        let s12 = {
            let a = g.add(th1, th2);
            g.sin(a)
        };
        let s1 = g.sin(th1);
        let a = g.scale(-0.05, s12);
        let b = g.scale(0.1, s1);
        let e = g.sub(a, b);
        (g, th1, th2, e)
    }

    fn body(e: &Emitted) -> String {
        let stmts = &e.stmts;
        let outs = &e.outputs;
        pretty(&quote!(#(#stmts)* [#(#outs),*]))
    }

    #[test]
    fn two_link_golden() {
        let (mut g, th1, th2, e) = two_link();
        let opts = EmitOptions::default();
        let em = emit(&g, &[e], &opts);
        assert_eq!(
            body(&em),
            "let s12 = (th1 + th2).sin();\nlet s1 = th1.sin();\n[-T::lit(0.05) * s12 - T::lit(0.1) * s1]\n"
        );
        assert_eq!(
            em.ops,
            OpCount {
                add: 2,
                mul: 2,
                div: 0,
                trig: 2,
                sqrt: 0
            }
        );
        let d1 = g.diff(e, th1);
        let d2 = g.diff(e, th2);
        let em = emit(&g, &[e, d1, d2], &opts);
        assert_eq!(
            body(&em),
            "let (s12, c12) = (th1 + th2).sin_cos();\n\
             let (s1, c1) = th1.sin_cos();\n\
             let t1 = -T::lit(0.05) * c12;\n\
             [-T::lit(0.05) * s12 - T::lit(0.1) * s1, t1 - T::lit(0.1) * c1, t1]\n"
        );
        assert_eq!(
            em.ops,
            OpCount {
                add: 3,
                mul: 4,
                div: 0,
                trig: 2,
                sqrt: 0
            }
        );
        assert_eq!(em.ops.total(), 9);
    }

    #[test]
    fn sin_and_cos_of_one_argument_are_one_call() {
        let mut g = Graph::new();
        let x = g.var("x", "x", None);
        let y = g.var("y", "y", None);
        let xy = g.mul(x, y);
        let s = g.sin(xy);
        let c = g.cos(xy);
        let e = g.add(s, c);
        let em = emit(&g, &[e, s], &EmitOptions::default());
        let text = body(&em);
        assert_eq!(text.matches("sin_cos").count(), 1, "{text}");
        assert_eq!(
            text,
            "let (s_1, c_1) = (x * y).sin_cos();\n[s_1 + c_1, s_1]\n"
        );
        assert_eq!(
            em.ops,
            OpCount {
                add: 1,
                mul: 1,
                div: 0,
                trig: 1,
                sqrt: 0
            }
        );
    }

    #[test]
    fn operators_keep_their_precedence() {
        let mut g = Graph::new();
        let x = g.var("x", "x", None);
        let y = g.var("y", "y", None);
        let z = g.var("z", "z", None);
        let xy = g.add(x, y);
        let nxy = g.neg(xy);
        let q = g.div(z, xy);
        let r = g.powi(xy, 2);
        let rz = g.mul(r, z);
        let sq = g.sqrt(nxy);
        let p3 = g.powi(z, -3);
        let at = g.atan2(nxy, x);
        let d = g.sub(x, q);
        let k = g.constant(-2.5);
        let em = emit(
            &g,
            &[nxy, q, rz, sq, p3, at, d, k, g.zero],
            &EmitOptions::default(),
        );
        assert_eq!(
            body(&em),
            "let t1 = x + y;\n\
             let t2 = z / t1;\n\
             [-t1, t2, z * t1 * t1, (-t1).sqrt(), T::lit(1.0) / z.powi(3), (-t1).atan2(x), x - t2, -T::lit(2.5), T::lit(0.0)]\n"
        );
        // t1, x - t2; z * t1 * t1 and powi(3) by squaring; two divisions.
        assert_eq!(
            em.ops,
            OpCount {
                add: 2,
                mul: 4,
                div: 2,
                trig: 1,
                sqrt: 1
            }
        );
    }

    #[test]
    fn scaled_quotients_and_shared_monomials() {
        let mut g = Graph::new();
        let x = g.var("x", "x", None);
        let y = g.var("y", "y", None);
        let xy = g.mul(x, y);
        let two = g.constant(2.0);
        let q = g.div(two, xy);
        let em = emit(&g, &[q], &EmitOptions::default());
        assert_eq!(body(&em), "[T::lit(2.0) / (x * y)]\n");
        let m = g.scale(-3.0, xy);
        let em = emit(&g, &[q, m, xy], &EmitOptions::default());
        assert_eq!(
            body(&em),
            "let t1 = x * y;\n[T::lit(2.0) / (x * y), -T::lit(3.0) * t1, t1]\n"
        );
    }

    /// `∂x/∂θ1 = −y` for the planar arm tip: the products and the sum are computed once.
    #[test]
    fn signed_variants_share_work() {
        let mut g = Graph::new();
        let th1 = g.var("th1", "θ1", Some("1"));
        let th2 = g.var("th2", "θ2", Some("2"));
        let l1 = g.var("l1", "l1", None);
        let l2 = g.var("l2", "l2", None);
        let a = g.add(th1, th2);
        let (c1, s1, c12, s12) = (g.cos(th1), g.sin(th1), g.cos(a), g.sin(a));
        let (p, q, r, u) = (g.mul(l1, c1), g.mul(l2, c12), g.mul(l1, s1), g.mul(l2, s12));
        let x = g.add(p, q);
        let y = g.add(r, u);
        let dx = g.diff(x, th1);
        let dy2 = g.diff(y, th2);
        let twice = g.scale(2.0, u);
        let em = emit(&g, &[x, y, dx, dy2, twice], &EmitOptions::default());
        assert_eq!(
            body(&em),
            "let (s1, c1) = th1.sin_cos();\n\
             let (s12, c12) = (th1 + th2).sin_cos();\n\
             let t1 = l2 * c12;\n\
             let t2 = l2 * s12;\n\
             let t3 = l1 * s1 + t2;\n\
             [l1 * c1 + t1, t3, -t3, t1, T::lit(2.0) * t2]\n"
        );
    }

    #[test]
    fn temporaries_avoid_variable_names() {
        let mut g = Graph::new();
        let x = g.var("t1", "x", Some("1"));
        let y = g.var("s1", "y", None);
        let xy = g.mul(x, y);
        let e = g.sqrt(xy);
        let s = g.sin(x);
        let f = g.atan2(xy, s);
        let em = emit(&g, &[e, f], &EmitOptions::default());
        assert_eq!(
            body(&em),
            "let t1_2 = t1 * s1;\nlet s1_2 = t1.sin();\n[t1_2.sqrt(), t1_2.atan2(s1_2)]\n"
        );
    }

    #[test]
    fn splits_into_helpers() {
        let mut g = Graph::new();
        let x = g.var("x", "x", Some("x"));
        let mut e = x;
        let mut outs = Vec::new();
        for _ in 0..7 {
            let s = g.sin(e);
            e = g.add(x, s);
            let two = g.mul(e, e);
            outs.push(two);
        }
        let opts = EmitOptions {
            max_stmts: 5,
            helper_prefix: "__h".into(),
            ..EmitOptions::default()
        };
        let em = emit(&g, &outs, &opts);
        assert_eq!(em.helpers.len(), 3);
        let text = body(&em);
        assert_eq!(
            text,
            "let [t1, t2, s_2] = Self::__h_part1([x]);\n\
             let [t3, t4, t5] = Self::__h_part2([x, s_2]);\n\
             let [t6, t7] = Self::__h_part3([t5, x]);\n\
             [t1 * t1, t2 * t2, t3 * t3, t4 * t4, t5 * t5, t6 * t6, t7 * t7]\n"
        );
        assert_eq!(
            pretty(&em.helpers[0]),
            "#[doc(hidden)]\n\
             #[inline(never)]\n\
             fn __h_part1<__S: ::cogdyn::SimdReal>(inputs: [__S; 1]) -> [__S; 3] {\n\
            \x20   let [x] = inputs;\n\
            \x20   let sx = x.sin();\n\
            \x20   let t1 = x + sx;\n\
            \x20   let s_1 = t1.sin();\n\
            \x20   let t2 = x + s_1;\n\
            \x20   let s_2 = t2.sin();\n\
            \x20   [t1, t2, s_2]\n\
             }\n"
        );
    }
}
