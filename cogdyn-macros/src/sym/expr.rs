//! The expression arena: hash-consed nodes in topological order, simplified at construction.
//!
//! Every constructor returns the canonical node of its value's form, so structurally equal
//! expressions share one [`NodeId`] and the arena doubles as structural CSE. The canonical forms:
//!
//! - `Add(c, [t…])` is `c + Σ t`: terms sorted by id, none an `Add` or a constant, like terms
//!   combined (`2x + 3x → 5x`), never a lone term with `c = 0`.
//! - `Mul(k, [f…])` is `k · Π f`: factors sorted by id, none a `Mul` or a constant, equal bases
//!   merged into one `Powi` (`x·x → x²`, `x·x⁻¹ → 1`), `k ≠ 0`, never a lone factor with `k = 1`,
//!   and never `−1 · (sum)` (negation is distributed over sums, so `−(a − b)` is `b − a`).
//!   Subtraction is an `Add` with a `−1` coefficient; division is a `Mul` with a `Powi(·, −1)`.
//! - `Powi(b, n)` has `n ∉ {0, 1}` and `b` neither a constant, a `Mul`, a `Powi` nor a
//!   negative-looking sum (`(k·x·y)ⁿ = kⁿ·xⁿ·yⁿ`, `(xᵐ)ⁿ = xᵐⁿ`, `√x²ᵏ = xᵏ`, `(−a − b)² = (a + b)²`).
//! - `Sin`/`Cos` never take a constant or a negative-looking argument (`sin(−x) = −sin x`,
//!   `cos(−x) = cos x`); `Sqrt` and `Atan2` never take only constants.
//!
//! Constants are stored by bit pattern (with `−0.0` folded into `0.0`). Folding never creates a
//! NaN or an infinity: a division by the constant zero or the root of a negative constant panics
//! with a message naming the operation, since it can only come from a malformed mechanism.

use std::collections::{HashMap, HashSet};

/// Index of a node in its [`Graph`]. Children always have smaller ids than their parents.
#[derive(Copy, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Debug)]
pub struct NodeId(u32);

impl NodeId {
    /// Position in the arena (creation order).
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// One arena node. Constants are `f64` bit patterns so that nodes can be hashed.
#[derive(Clone, PartialEq, Eq, Hash, Debug)]
pub(super) enum Node {
    Const(u64),
    /// Index into `Graph::vars`.
    Var(u32),
    /// `constant + Σ terms`.
    Add(u64, Box<[NodeId]>),
    /// `coefficient · Π factors`.
    Mul(u64, Box<[NodeId]>),
    Powi(NodeId, i32),
    Sin(NodeId),
    Cos(NodeId),
    Sqrt(NodeId),
    /// `atan2(y, x)` as `[y, x]`.
    Atan2([NodeId; 2]),
    /// A sum kept whole: it is not flattened into the sums and products that use it, so an
    /// expression built from it (a child's position from its parent's) shares it instead of
    /// repeating its terms. Value, derivative and emission are those of the sum.
    Hold(NodeId),
}

/// What the caller told us about a variable.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(super) struct VarInfo {
    pub(super) rust_name: String,
    pub(super) display: String,
    pub(super) trig_label: Option<String>,
}

/// One arena of hash-consed expression nodes, stored children before parents.
#[derive(Clone, Debug)]
pub struct Graph {
    pub(super) nodes: Vec<Node>,
    pub(super) vars: Vec<VarInfo>,
    interned: HashMap<Node, NodeId>,
    var_by_name: HashMap<String, NodeId>,
    /// `d node / d var`, filled by `diff` and `define_derivative`.
    pub(super) diff_memo: HashMap<(NodeId, NodeId), NodeId>,
    /// Time symbols of `time_derivative`, one per chain.
    pub(super) time_vars: HashMap<Vec<(NodeId, NodeId)>, NodeId>,
    pub(super) zero: NodeId,
    pub(super) one: NodeId,
}

impl Default for Graph {
    fn default() -> Self {
        Self::new()
    }
}

/// The stored form of a constant: `−0.0` becomes `0.0`; non-finite values are refused.
pub(super) fn bits(x: f64, what: &str) -> u64 {
    assert!(
        x.is_finite(),
        "cogdyn symbolic engine: {what} gives the non-finite constant {x}"
    );
    if x == 0.0 {
        0.0f64.to_bits()
    } else {
        x.to_bits()
    }
}

pub(super) fn val(b: u64) -> f64 {
    f64::from_bits(b)
}

/// Sum in ascending order, so that the result does not depend on the order of the operands.
fn sum_sorted(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs.into_iter().sum()
}

/// Product in ascending order, for the same reason.
fn product_sorted(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs.into_iter().product()
}

impl Graph {
    pub fn new() -> Self {
        let mut g = Graph {
            nodes: Vec::new(),
            vars: Vec::new(),
            interned: HashMap::new(),
            var_by_name: HashMap::new(),
            diff_memo: HashMap::new(),
            time_vars: HashMap::new(),
            zero: NodeId(0),
            one: NodeId(0),
        };
        g.zero = g.constant(0.0);
        g.one = g.constant(1.0);
        g
    }

    /// The id of `node`, adding it if it is new.
    fn intern(&mut self, node: Node) -> NodeId {
        if let Some(&id) = self.interned.get(&node) {
            return id;
        }
        let id = NodeId(
            u32::try_from(self.nodes.len()).expect("cogdyn symbolic engine: more than 2³² nodes"),
        );
        self.nodes.push(node.clone());
        self.interned.insert(node, id);
        id
    }

    /// The id of `node` if it already exists.
    pub(super) fn lookup(&self, node: &Node) -> Option<NodeId> {
        self.interned.get(node).copied()
    }

    pub(super) fn node(&self, id: NodeId) -> &Node {
        &self.nodes[id.index()]
    }

    /// Operands of a node, in stored order.
    pub(super) fn children(&self, id: NodeId) -> &[NodeId] {
        match self.node(id) {
            Node::Const(_) | Node::Var(_) => &[],
            Node::Add(_, ts) | Node::Mul(_, ts) => ts,
            Node::Powi(b, _) => std::slice::from_ref(b),
            Node::Sin(a) | Node::Cos(a) | Node::Sqrt(a) | Node::Hold(a) => std::slice::from_ref(a),
            Node::Atan2(yx) => yx,
        }
    }

    /// `root` and everything below it, ascending (children first), not descending below or
    /// including nodes for which `stop` holds (the root is always included).
    pub(super) fn collect(&self, roots: &[NodeId], stop: impl Fn(NodeId) -> bool) -> Vec<NodeId> {
        let mut seen: HashSet<NodeId> = HashSet::new();
        let mut stack: Vec<NodeId> = Vec::new();
        for &r in roots {
            if seen.insert(r) {
                stack.push(r);
            }
        }
        let mut out = Vec::new();
        while let Some(id) = stack.pop() {
            out.push(id);
            for &c in self.children(id) {
                if !stop(c) && seen.insert(c) {
                    stack.push(c);
                }
            }
        }
        out.sort_unstable();
        out
    }

    /// A symbol. `rust_name` is the identifier emitted in code (e.g. `th1`), `display` the name
    /// in doc strings (e.g. `θ1`), and `trig_label` (e.g. `Some("1")`) names sine and cosine
    /// temporaries: `sin(th1) → s1`, `cos(th1 + th2) → c12` (labels are concatenated when all
    /// are one character long, else joined with `_`: `s1_10`). Arguments that are not a plain
    /// variable or a sum of labelled variables with coefficient +1 get generic names.
    ///
    /// Asking again for the same `rust_name` returns the same node; asking with a different
    /// `display` or `trig_label` is a bug of the caller and panics.
    pub fn var(&mut self, rust_name: &str, display: &str, trig_label: Option<&str>) -> NodeId {
        let info = VarInfo {
            rust_name: rust_name.to_owned(),
            display: display.to_owned(),
            trig_label: trig_label.map(str::to_owned),
        };
        if let Some(&id) = self.var_by_name.get(rust_name) {
            let Node::Var(i) = *self.node(id) else {
                unreachable!()
            };
            assert_eq!(
                self.vars[i as usize], info,
                "cogdyn symbolic engine: variable `{rust_name}` declared twice with different names"
            );
            return id;
        }
        let index = u32::try_from(self.vars.len()).expect("too many variables");
        self.vars.push(info);
        let id = self.intern(Node::Var(index));
        self.var_by_name.insert(rust_name.to_owned(), id);
        id
    }

    pub fn constant(&mut self, x: f64) -> NodeId {
        let b = bits(x, "a constant");
        self.intern(Node::Const(b))
    }

    pub fn add(&mut self, a: NodeId, b: NodeId) -> NodeId {
        self.add_n(&[a, b])
    }

    pub fn sub(&mut self, a: NodeId, b: NodeId) -> NodeId {
        let nb = self.neg(b);
        self.add_n(&[a, nb])
    }

    pub fn mul(&mut self, a: NodeId, b: NodeId) -> NodeId {
        self.mul_n(1.0, &[a, b])
    }

    /// `a / b`; panics if `b` is the constant zero.
    pub fn div(&mut self, a: NodeId, b: NodeId) -> NodeId {
        let inv = self.powi(b, -1);
        self.mul_n(1.0, &[a, inv])
    }

    pub fn neg(&mut self, a: NodeId) -> NodeId {
        self.mul_n(-1.0, &[a])
    }

    /// `Σ terms` (0 when empty).
    pub fn sum(&mut self, terms: &[NodeId]) -> NodeId {
        self.add_n(terms)
    }

    /// `Π factors` (1 when empty).
    pub fn product(&mut self, factors: &[NodeId]) -> NodeId {
        self.mul_n(1.0, factors)
    }

    /// `k · a` for a number `k`, without creating a constant node for `k`.
    pub fn scale(&mut self, k: f64, a: NodeId) -> NodeId {
        self.mul_n(k, &[a])
    }

    /// `aⁿ`; panics for a negative power of the constant zero.
    pub fn powi(&mut self, a: NodeId, n: i32) -> NodeId {
        if n == 0 {
            return self.one;
        }
        if n == 1 {
            return a;
        }
        match self.node(a).clone() {
            Node::Const(c) => {
                let c = val(c);
                assert!(
                    !(c == 0.0 && n < 0),
                    "cogdyn symbolic engine: division by the constant zero"
                );
                let b = bits(c.powi(n), "a constant power");
                self.intern(Node::Const(b))
            }
            Node::Powi(b, m) => {
                let mn = m
                    .checked_mul(n)
                    .expect("cogdyn symbolic engine: exponent overflow");
                self.powi(b, mn)
            }
            Node::Mul(k, fs) => {
                let k = val(k).powi(n);
                bits(k, "a coefficient power");
                let fs: Vec<NodeId> = fs.iter().map(|&f| self.powi(f, n)).collect();
                self.mul_n(k, &fs)
            }
            Node::Sqrt(b) if n % 2 == 0 => self.powi(b, n / 2),
            // (−s)ⁿ = ±sⁿ for a sum that reads as a negation.
            Node::Add(..) if self.is_negative(a) => {
                let na = self.neg(a);
                let p = self.powi(na, n);
                if n % 2 == 0 { p } else { self.neg(p) }
            }
            _ => self.intern(Node::Powi(a, n)),
        }
    }

    pub fn sin(&mut self, a: NodeId) -> NodeId {
        if let Some(c) = self.as_const(a) {
            return self.constant(c.sin());
        }
        if self.is_negative(a) {
            let na = self.neg(a);
            let s = self.sin(na);
            return self.neg(s);
        }
        self.intern(Node::Sin(a))
    }

    pub fn cos(&mut self, a: NodeId) -> NodeId {
        if let Some(c) = self.as_const(a) {
            return self.constant(c.cos());
        }
        if self.is_negative(a) {
            let na = self.neg(a);
            return self.cos(na);
        }
        self.intern(Node::Cos(a))
    }

    /// `√a`; panics for a negative constant.
    pub fn sqrt(&mut self, a: NodeId) -> NodeId {
        if let Some(c) = self.as_const(a) {
            assert!(
                c >= 0.0,
                "cogdyn symbolic engine: square root of the negative constant {c}"
            );
            return self.constant(c.sqrt());
        }
        self.intern(Node::Sqrt(a))
    }

    pub fn atan2(&mut self, y: NodeId, x: NodeId) -> NodeId {
        if let (Some(cy), Some(cx)) = (self.as_const(y), self.as_const(x)) {
            return self.constant(cy.atan2(cx));
        }
        self.intern(Node::Atan2([y, x]))
    }

    /// `a` kept whole (see [`Node::Hold`]) if it is a sum; anything else is returned as is,
    /// since only sums lose sharing by flattening.
    pub fn hold(&mut self, a: NodeId) -> NodeId {
        match self.node(a) {
            Node::Add(..) => self.intern(Node::Hold(a)),
            _ => a,
        }
    }

    /// `Some(value)` if the node is a constant.
    pub fn as_const(&self, a: NodeId) -> Option<f64> {
        match self.node(a) {
            Node::Const(c) => Some(val(*c)),
            _ => None,
        }
    }

    /// The constant 0 (always present).
    pub fn zero(&self) -> NodeId {
        self.zero
    }

    /// The constant 1 (always present).
    pub fn one(&self) -> NodeId {
        self.one
    }

    pub fn is_zero(&self, a: NodeId) -> bool {
        a == self.zero
    }

    /// `true` if the node is the constant one.
    pub fn is_one(&self, a: NodeId) -> bool {
        a == self.one
    }

    /// Number of nodes in the arena.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Never true: a graph always holds the constants 0 and 1.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// `true` if the node is a variable.
    pub fn is_var(&self, a: NodeId) -> bool {
        matches!(self.node(a), Node::Var(_))
    }

    /// The `rust_name` of a variable node.
    pub fn var_name(&self, a: NodeId) -> Option<&str> {
        self.var_info(a).map(|v| v.rust_name.as_str())
    }

    pub(super) fn var_info(&self, a: NodeId) -> Option<&VarInfo> {
        match self.node(a) {
            Node::Var(i) => Some(&self.vars[*i as usize]),
            _ => None,
        }
    }

    /// Variables that `e` depends on, in creation order.
    pub fn free_vars(&self, e: NodeId) -> Vec<NodeId> {
        self.collect(&[e], |_| false)
            .into_iter()
            .filter(|&id| self.is_var(id))
            .collect()
    }

    /// `roots` with every variable of `map` replaced by its value node, rebuilt through the
    /// simplifying constructors (so, e.g., `sin(θ1 + θ2)` at `θ1 = 0` becomes `sin(θ2)`).
    pub fn substitute(&mut self, roots: &[NodeId], map: &[(NodeId, NodeId)]) -> Vec<NodeId> {
        let mut new: HashMap<NodeId, NodeId> = map.iter().copied().collect();
        for id in self.collect(roots, |_| false) {
            if new.contains_key(&id) {
                continue;
            }
            let get = |c: &NodeId| new[c];
            let rebuilt = match self.node(id).clone() {
                Node::Const(_) | Node::Var(_) => id,
                Node::Add(c, ts) => {
                    let mut items: Vec<NodeId> = ts.iter().map(get).collect();
                    items.push(self.constant(val(c)));
                    self.add_n(&items)
                }
                Node::Mul(k, fs) => {
                    let items: Vec<NodeId> = fs.iter().map(get).collect();
                    self.mul_n(val(k), &items)
                }
                Node::Powi(b, n) => self.powi(get(&b), n),
                Node::Sin(a) => self.sin(get(&a)),
                Node::Cos(a) => self.cos(get(&a)),
                Node::Sqrt(a) => self.sqrt(get(&a)),
                Node::Atan2([y, x]) => self.atan2(get(&y), get(&x)),
                Node::Hold(a) => self.hold(get(&a)),
            };
            new.insert(id, rebuilt);
        }
        roots.iter().map(|r| new[r]).collect()
    }

    /// Whether `a` reads as a negation: a negative constant or coefficient, or a sum whose
    /// terms and constant are all negative. `sin` and `cos` pull such signs out of their
    /// argument so that `sin(−θ1 − θ2)` and `−sin(θ1 + θ2)` are one node.
    fn is_negative(&self, a: NodeId) -> bool {
        match self.node(a) {
            Node::Const(c) => val(*c) < 0.0,
            Node::Mul(k, _) => val(*k) < 0.0,
            Node::Add(c, ts) => {
                val(*c) <= 0.0
                    && ts
                        .iter()
                        .all(|&t| matches!(self.node(t), Node::Mul(k, _) if val(*k) < 0.0))
            }
            _ => false,
        }
    }

    /// `c + Σ items`, flattened, with like terms combined.
    pub(super) fn add_n(&mut self, items: &[NodeId]) -> NodeId {
        let mut consts: Vec<f64> = Vec::new();
        // Like terms are keyed by their non-numeric factors, in first-seen order.
        let mut keys: Vec<Box<[NodeId]>> = Vec::new();
        let mut coefs: HashMap<Box<[NodeId]>, Vec<f64>> = HashMap::new();
        let mut push_term = |g: &Graph, t: NodeId| {
            let (k, key): (f64, Box<[NodeId]>) = match g.node(t) {
                Node::Mul(k, fs) => (val(*k), fs.clone()),
                _ => (1.0, Box::new([t])),
            };
            coefs
                .entry(key)
                .or_insert_with_key(|key| {
                    keys.push(key.clone());
                    Vec::new()
                })
                .push(k);
        };
        for &t in items {
            match self.node(t) {
                Node::Const(c) => consts.push(val(*c)),
                Node::Add(c, ts) => {
                    consts.push(val(*c));
                    for &u in ts.iter() {
                        push_term(self, u);
                    }
                }
                _ => push_term(self, t),
            }
        }
        let constant = sum_sorted(consts);
        bits(constant, "a sum of constants");
        let mut summed: Vec<(Box<[NodeId]>, f64)> = keys
            .into_iter()
            .map(|key| {
                let k = sum_sorted(coefs.remove(&key).unwrap_or_default());
                bits(k, "a sum of coefficients");
                (key, k)
            })
            .collect();
        let mut extra = self.pythagoras(&mut summed);
        let mut terms: Vec<NodeId> = Vec::with_capacity(summed.len());
        let mut renest = !extra.is_empty();
        for (key, k) in summed {
            if k == 0.0 {
                continue;
            }
            let t = if key.len() == 1 {
                self.mul_n(k, &key)
            } else {
                self.intern_mul(k, key)
            };
            // A distributed negation can give back a sum, which must be flattened again.
            renest |= matches!(self.node(t), Node::Add(..) | Node::Const(_));
            terms.push(t);
        }
        if renest {
            let c = self.constant(constant);
            terms.push(c);
            terms.append(&mut extra);
            return self.add_n(&terms);
        }
        terms.sort_unstable();
        match terms.len() {
            0 => self.constant(constant),
            1 if constant == 0.0 => terms[0],
            _ => self.intern(Node::Add(bits(constant, ""), terms.into_boxed_slice())),
        }
    }

    /// `k·r·sin²a + k·r·cos²a → k·r`: finds such pairs among summed terms, zeroes their
    /// coefficients and returns the replacement terms. Mass matrices are full of them (the
    /// squared speed of a point on a rotating link).
    fn pythagoras(&mut self, summed: &mut [(Box<[NodeId]>, f64)]) -> Vec<NodeId> {
        let mut out = Vec::new();
        for i in 0..summed.len() {
            let (key, k) = (summed[i].0.clone(), summed[i].1);
            if k == 0.0 {
                continue;
            }
            for (pos, &f) in key.iter().enumerate() {
                let Node::Powi(b, 2) = *self.node(f) else {
                    continue;
                };
                let Node::Sin(a) = *self.node(b) else {
                    continue;
                };
                let Some(cos_a) = self.lookup(&Node::Cos(a)) else {
                    continue;
                };
                let Some(cos2) = self.lookup(&Node::Powi(cos_a, 2)) else {
                    continue;
                };
                let mut partner: Vec<NodeId> = key.to_vec();
                partner[pos] = cos2;
                partner.sort_unstable();
                let found = summed
                    .iter()
                    .position(|(kk, kc)| **kk == *partner && *kc == k);
                if let Some(j) = found {
                    let rest: Vec<NodeId> = key
                        .iter()
                        .enumerate()
                        .filter(|&(p, _)| p != pos)
                        .map(|(_, &x)| x)
                        .collect();
                    summed[i].1 = 0.0;
                    summed[j].1 = 0.0;
                    out.push(self.mul_n(k, &rest));
                    break;
                }
            }
        }
        out
    }

    /// `k · Π items`, flattened, with equal bases merged into powers.
    pub(super) fn mul_n(&mut self, k: f64, items: &[NodeId]) -> NodeId {
        let mut consts: Vec<f64> = vec![k];
        let mut bases: Vec<NodeId> = Vec::new();
        let mut exps: HashMap<NodeId, i32> = HashMap::new();
        let mut push_factor = |g: &Graph, f: NodeId| {
            let (b, n) = match g.node(f) {
                Node::Powi(b, n) => (*b, *n),
                _ => (f, 1),
            };
            let e = exps.entry(b).or_insert_with(|| {
                bases.push(b);
                0
            });
            *e = e
                .checked_add(n)
                .expect("cogdyn symbolic engine: exponent overflow");
        };
        for &f in items {
            match self.node(f) {
                Node::Const(c) => consts.push(val(*c)),
                Node::Mul(c, fs) => {
                    consts.push(val(*c));
                    for &u in fs.iter() {
                        push_factor(self, u);
                    }
                }
                _ => push_factor(self, f),
            }
        }
        let k = product_sorted(consts);
        bits(k, "a product of constants");
        if k == 0.0 {
            return self.zero;
        }
        let mut factors: Vec<NodeId> = Vec::with_capacity(bases.len());
        let mut renest = false;
        for b in bases {
            let n = exps[&b];
            if n == 0 {
                continue;
            }
            let p = self.powi(b, n);
            // `√x²` and friends simplify to something that may merge with the other factors.
            let plain = match self.node(p) {
                Node::Powi(pb, pn) => *pb == b && *pn == n,
                Node::Mul(..) | Node::Const(_) => false,
                _ => p == b && n == 1,
            };
            renest |= !plain;
            factors.push(p);
        }
        if renest {
            return self.mul_n(k, &factors);
        }
        factors.sort_unstable();
        match factors.len() {
            0 => self.constant(k),
            1 if k == 1.0 => factors[0],
            1 if k == -1.0 && matches!(self.node(factors[0]), Node::Add(..)) => {
                let Node::Add(c, ts) = self.node(factors[0]).clone() else {
                    unreachable!()
                };
                let mut negated: Vec<NodeId> = ts.iter().map(|&t| self.mul_n(-1.0, &[t])).collect();
                negated.push(self.constant(-val(c)));
                self.add_n(&negated)
            }
            _ => self.intern_mul(k, factors.into_boxed_slice()),
        }
    }

    /// Interns `k · Π fs`, and first the monomial `Π fs` when `k ≠ 1`: the emitter computes
    /// `2·a·b` and `−a·b` from one `a·b`, and needs that node to exist.
    fn intern_mul(&mut self, k: f64, fs: Box<[NodeId]>) -> NodeId {
        if k != 1.0 && fs.len() >= 2 {
            self.intern(Node::Mul(bits(1.0, ""), fs.clone()));
        }
        self.intern(Node::Mul(bits(k, "a coefficient"), fs))
    }

    /// Checks the canonical-form invariants of every node (tests only).
    #[cfg(test)]
    pub(super) fn check_invariants(&self) {
        for (i, node) in self.nodes.iter().enumerate() {
            let id = NodeId(i as u32);
            assert_eq!(
                self.interned.get(node),
                Some(&id),
                "interning map out of sync at {id:?}"
            );
            for &c in self.children(id) {
                assert!(c < id, "{id:?} has a child {c:?} that is not older");
            }
            let is = |c: NodeId, f: fn(&Node) -> bool| f(self.node(c));
            match node {
                Node::Add(c, ts) => {
                    assert!(ts.windows(2).all(|w| w[0] < w[1]), "unsorted Add {id:?}");
                    assert!(ts.len() >= 2 || val(*c) != 0.0, "trivial Add {id:?}");
                    assert!(
                        ts.iter()
                            .all(|&t| !is(t, |n| matches!(n, Node::Add(..) | Node::Const(_))))
                    );
                }
                Node::Mul(k, fs) => {
                    let k = val(*k);
                    assert!(fs.windows(2).all(|w| w[0] < w[1]), "unsorted Mul {id:?}");
                    assert!(
                        k != 0.0 && (fs.len() >= 2 || k != 1.0),
                        "trivial Mul {id:?}"
                    );
                    assert!(
                        fs.iter()
                            .all(|&f| !is(f, |n| matches!(n, Node::Mul(..) | Node::Const(_))))
                    );
                    assert!(
                        !(k == -1.0 && fs.len() == 1 && is(fs[0], |n| matches!(n, Node::Add(..))))
                    );
                }
                Node::Powi(b, n) => {
                    assert!(*n != 0 && *n != 1);
                    assert!(!is(*b, |n| matches!(
                        n,
                        Node::Const(_) | Node::Mul(..) | Node::Powi(..)
                    )));
                }
                Node::Sin(a) | Node::Cos(a) => {
                    assert!(self.as_const(*a).is_none() && !self.is_negative(*a))
                }
                Node::Sqrt(a) => assert!(self.as_const(*a).is_none()),
                Node::Const(c) => assert!(val(*c).is_finite() && *c != (-0.0f64).to_bits()),
                Node::Var(_) | Node::Atan2(_) => {}
                Node::Hold(a) => assert!(matches!(self.node(*a), Node::Add(..))),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn xy() -> (Graph, NodeId, NodeId) {
        let mut g = Graph::new();
        let x = g.var("x", "x", None);
        let y = g.var("y", "y", None);
        (g, x, y)
    }

    #[test]
    fn same_expression_twice_is_one_node() {
        let (mut g, x, y) = xy();
        let build = |g: &mut Graph| {
            let s = g.sin(x);
            let p = g.mul(s, y);
            let c = g.constant(0.5);
            let q = g.div(p, c);
            g.sub(q, x)
        };
        let a = build(&mut g);
        let n = g.len();
        assert!(!g.is_empty());
        let b = build(&mut g);
        assert_eq!(a, b);
        assert_eq!(g.len(), n, "second build created nodes");
        g.check_invariants();
    }

    #[test]
    fn commutative_operands_are_canonical() {
        let (mut g, x, y) = xy();
        assert_eq!(g.add(x, y), g.add(y, x));
        assert_eq!(g.mul(x, y), g.mul(y, x));
        let z = g.var("z", "z", None);
        let xy = g.add(x, y);
        let yz = g.add(y, z);
        assert_eq!(g.add(xy, z), g.add(x, yz), "sums are flattened");
        assert_eq!(g.sum(&[z, y, x]), g.add(x, yz));
        assert_eq!(g.sum(&[]), g.zero());
        let p = g.product(&[]);
        assert!(g.is_one(p) && p == g.one());
        let xy = g.mul(x, y);
        let yz = g.mul(y, z);
        assert_eq!(g.mul(xy, z), g.mul(x, yz), "products are flattened");
    }

    #[test]
    fn like_terms_and_factors_combine() {
        let (mut g, x, y) = xy();
        let (two, three, five) = (g.constant(2.0), g.constant(3.0), g.constant(5.0));
        let a = g.mul(two, x);
        let b = g.mul(three, x);
        assert_eq!(g.add(a, b), g.mul(five, x), "2x + 3x = 5x");
        assert_eq!(g.mul(x, x), g.powi(x, 2), "x·x = x²");
        let inv = g.powi(x, -1);
        assert_eq!(g.mul(x, inv), g.one, "x·x⁻¹ = 1");
        assert_eq!(g.div(y, y), g.one);
        assert_eq!(g.sub(x, x), g.zero);
        let z = g.mul(x, g.zero);
        assert!(g.is_zero(z), "x·0 = 0");
        assert_eq!(g.mul(x, g.one), x);
        assert_eq!(g.add(x, g.zero), x);
        assert_eq!(g.powi(x, 0), g.one);
        assert_eq!(g.powi(x, 1), x);
        // A single numeric coefficient: 2·(3·x·y) = 6·x·y.
        let xy = g.mul(x, y);
        let t = g.mul(three, xy);
        let u = g.mul(two, t);
        let six = g.constant(6.0);
        assert_eq!(u, g.mul(six, xy));
        g.check_invariants();
    }

    #[test]
    fn signs_and_trig_identities() {
        let (mut g, x, y) = xy();
        let nx = g.neg(x);
        assert_eq!(g.neg(nx), x, "double negation");
        let s = g.sin(x);
        assert_eq!(g.sin(nx), g.neg(s), "sin(−x) = −sin x");
        assert_eq!(g.cos(nx), g.cos(x), "cos(−x) = cos x");
        let xy = g.add(x, y);
        let nxy = g.neg(xy);
        assert_eq!(g.cos(nxy), g.cos(xy), "cos(−x − y) = cos(x + y)");
        let d = g.sub(x, y);
        let nd = g.neg(d);
        assert_eq!(nd, g.sub(y, x), "−(x − y) = y − x");
        assert_eq!(g.sin(g.zero), g.zero);
        assert_eq!(g.cos(g.zero), g.one);
        let four = g.constant(4.0);
        let r2 = g.sqrt(four);
        assert_eq!(g.as_const(r2), Some(2.0));
        let r = g.sqrt(x);
        assert_eq!(g.powi(r, 2), x, "√x² = x");
        let m0 = g.constant(-0.0);
        assert_eq!(m0, g.zero, "−0.0 is 0.0");
        g.check_invariants();
    }

    #[test]
    #[should_panic(expected = "division by the constant zero")]
    fn zero_over_zero_panics() {
        let mut g = Graph::new();
        let z = g.zero;
        g.div(z, z);
    }

    #[test]
    fn sin_squared_plus_cos_squared() {
        let (mut g, x, y) = xy();
        let (s, c) = (g.sin(x), g.cos(x));
        let (s2, c2) = (g.powi(s, 2), g.powi(c, 2));
        let a = g.mul(y, s2);
        let b = g.mul(y, c2);
        let a = g.scale(3.0, a);
        let b = g.scale(3.0, b);
        let e = g.add(a, b);
        let want = g.scale(3.0, y);
        assert_eq!(e, want);
        // Unequal coefficients are left alone.
        let b2 = g.scale(2.0, c2);
        let e2 = g.add(s2, b2);
        for xv in [0.3, -2.0] {
            let v = g.eval(e2, &[(x, xv)]);
            assert!((v - (xv.sin().powi(2) + 2.0 * xv.cos().powi(2))).abs() < 1e-15);
        }
    }

    #[test]
    fn substitution_evaluates_like_the_original() {
        let (mut g, x, y) = xy();
        let s = g.add(x, y);
        let e1 = g.sin(s);
        let c = g.cos(x);
        let e2 = g.mul(c, y);
        let e = g.add(e1, e2);
        let zero = g.zero();
        let sub = g.substitute(&[e], &[(x, zero)])[0];
        // sin(0 + y) + cos(0)·y = sin y + y, built canonically.
        let sy = g.sin(y);
        let want = g.add(sy, y);
        assert_eq!(sub, want);
        for yv in [-1.3, 0.2, 2.9] {
            let a = g.eval(e, &[(x, 0.0), (y, yv)]);
            assert!((g.eval(sub, &[(y, yv)]) - a).abs() < 1e-15);
        }
    }

    #[test]
    fn free_vars_in_creation_order() {
        let (mut g, x, y) = xy();
        let z = g.var("z", "z", None);
        let e = g.mul(z, x);
        let e = g.sin(e);
        assert_eq!(g.free_vars(e), vec![x, z]);
        assert_eq!(g.var("y", "y", None), y, "same variable again");
        assert_eq!(g.var_name(z), Some("z"));
    }
}
