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
//!   negative-looking sum (`(k·x·y)ⁿ = kⁿ·xⁿ·yⁿ`, `(xᵐ)ⁿ = xᵐⁿ`, `(√x)²ᵏ = xᵏ`, `(−a − b)² = (a + b)²`).
//! - `Sin`/`Cos` never take a constant or a negative-looking argument (`sin(−x) = −sin x`,
//!   `cos(−x) = cos x`); `Sqrt` and `Atan2` never take only constants.
//!
//! # No input makes the engine panic
//!
//! Constants are stored by bit pattern (with `−0.0` folded into `0.0`), and every stored
//! constant is finite. When an operation cannot be folded to a finite constant — a negative
//! power of the constant zero, the root of a negative constant, a given or folded constant that
//! is not finite, an integer exponent outside `i32` — the graph records a [`Fault`] (the first
//! one is kept: [`Graph::fault`], [`Graph::take_fault`]) and the operation yields the constant 0
//! in place of its result; enclosing operations go on with that 0. A variable declared twice
//! with different names, or under a Rust name that is not an identifier, is a fault too (see
//! [`Graph::var`]). The one precondition of every method: a [`NodeId`] passed to a graph was
//! returned by that graph (ids are indices; an id of another graph is a bug of the caller, not
//! an input, and may index out of bounds).
//!
//! # Simplification rules
//!
//! Applied at construction: `add`, `sub`, `sum` go through the sum rules (S), `mul`, `div`,
//! `neg`, `product`, `scale` through the product rules (P), `powi` through W, and `div(a, b)`
//! is `a · b⁻¹`. Every rule is exact in real arithmetic wherever its left side is defined; every
//! rule may change the floating-point rounding (operands are sorted by id, reassociated and
//! folded), and with it where an intermediate result overflows or underflows. The last column
//! lists what a rule takes for granted **at run time**: where that fails, the left side would be
//! NaN or ∞ in IEEE arithmetic and the right side is not.
//!
//! | rule | rewrite | side condition (checked at construction) | assumes at run time |
//! |---|---|---|---|
//! | S1 | `a + (b + c) → a + b + c`, terms sorted by id | — | — |
//! | S2 | `c₁ + c₂ → c`, constants summed in ascending order | the sum is finite, else `Fault::NonFinite` | — |
//! | S3 | `k₁·m + k₂·m → (k₁ + k₂)·m` for terms with the same non-constant factors `m` (a term `t` that is not a product is `1·t`) | the coefficient sum is finite, else `Fault::NonFinite` | `m` finite if the `kᵢ` have opposite signs (`3x − x → 2x`; `∞ − ∞` is NaN) |
//! | S4 | a term whose coefficients sum to 0 is dropped: `x − x → 0`, `2x − x − x → 0` | — | **`x` finite** |
//! | S5 | `k·r·sin²a + k·r·cos²a → k·r` | both terms in the same sum, bit-equal `k`, equal rest `r` | `a` finite |
//! | S6 | `0 + t → t`; the empty sum is `0` | — | — |
//! | P1 | `a·(b·c) → a·b·c`, factors sorted by id; constants and coefficients multiplied in ascending order | the product is finite, else `Fault::NonFinite`; the factor `scale(k, ·)` is finite, else `Fault::NonFinite` | — |
//! | P2 | `xᵐ·xⁿ → xᵐ⁺ⁿ` with `m`, `n` of the same sign: `x·x → x²`, `x⁻¹·x⁻² → x⁻³`, `√x·√x → (√x)²` (then W5) | `m + n` fits `i32`, else `Fault::ExponentOverflow` | — |
//! | P3 | the same with `m`, `n` of opposite signs: `x·x⁻¹ → 1`, `x/x → 1`, `x²/x → x`, `(a − b)/(a − b) → 1` | as P2 | **`x ≠ 0`** (and finite) |
//! | P4 | `0·e → 0`: a zero coefficient or constant factor (`x·0`, `0/x`, `scale(0, e)`), or constants whose product underflows to 0 | — | **`e` finite**: every denominator inside `e` non-zero |
//! | P5 | `1·f → f`; the empty product is `1` | — | — |
//! | P6 | `−1·(c + Σ t) → −c + Σ(−t)` (negation distributed over a lone sum) | — | — |
//! | W1 | `x⁰ → 1`, `x¹ → x` | — | — (`powi(x, 0)` is 1 for every `x`) |
//! | W2 | `cⁿ → c'` for a constant `c` | `c ≠ 0` or `n > 0`, else `Fault::DivisionByZero`; `cⁿ` finite, else `Fault::NonFinite` | — |
//! | W3 | `(xᵐ)ⁿ → xᵐⁿ` | `m·n` fits `i32`, else `Fault::ExponentOverflow` | — |
//! | W4 | `(k·Π f)ⁿ → kⁿ·Π fⁿ` | `kⁿ` finite, else `Fault::NonFinite` | — |
//! | W5 | `(√x)²ᵏ → xᵏ` for every integer `k ≠ 0` | — | **`x ≥ 0`** (for `x < 0`, `√x` is NaN and `xᵏ` is not) |
//! | W6 | `(−s)ⁿ → sⁿ` (`n` even) or `−sⁿ` (`n` odd) for a sum `−s` that reads as a negation | — | — |
//! | T1 | `sin c`, `cos c`, `atan2(c₁, c₂)`, `√c` folded for constants | `√c`: `c ≥ 0`, else `Fault::NegativeSqrt` (`atan2(0, 0) = 0` is finite) | — |
//! | T2 | `sin(−a) → −sin a`, `cos(−a) → cos a` | `−a` reads as a negation: a negative constant or coefficient, or a sum of such terms with a constant ≤ 0 | — |
//! | H1 | `hold(a) → a` unless `a` is a sum | — | — |
//!
//! Not applied: `√(x²)` stays as it is (no `|x|` or `x`), odd powers of `√x` stay, `sin`/`cos` of
//! sums are never expanded, and no rule looks at the value of a symbolic operand. Emission
//! (`emit.rs`) adds one rewrite, `k·a ± k·b → k·(a ± b)` (exact; rounding only), and writes
//! `x²` as `x * x`, `xⁿ` as `x.powi(n)`, `x⁻ⁿ` as `1 / x.powi(n)`.
//!
//! The derivative rules (`diff.rs`) add their own conditions: `(√a)' = a'/(2√a)` assumes
//! **`a > 0`**, `atan2(y, x)' = (x y' − y x')/(x² + y²)` assumes **`(x, y) ≠ (0, 0)`**,
//! `(aⁿ)' = n·aⁿ⁻¹·a'` records `Fault::ExponentOverflow` for `n = i32::MIN`, and a node whose
//! operands all have derivative zero has derivative zero (P4: `∂(1/y)/∂x = 0` also where `y = 0`).
//!
//! **What the generated code assumes.** The marked rules replace a NaN or ∞ of the formula as
//! written by a finite number, and so cannot be checked at construction when the operand is
//! symbolic. The generated code therefore assumes, wherever it is evaluated, that every
//! subexpression of the expressions the caller built is finite: every expression written as a
//! denominator (or the base of a negative power) is non-zero, every expression under a square
//! root is non-negative (positive where it is differentiated), and `atan2` is not differentiated
//! at the origin. Where that fails the generated value can be finite and wrong (`x/x` gives 1 at
//! `x = 0`) rather than NaN. Only constant operands are checked, by the faults above; at run
//! time, `cogdyn-runtime`'s `*_checked` methods reject non-finite inputs and a non-finite
//! `forward_dynamics` result, which catches the NaN/∞ that survive but not a finite wrong value.

use std::collections::{HashMap, HashSet};

use super::fault::Fault;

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
    /// Invariant: `Node::Var(i)` exists only after `vars[i]` (pushed just before), so
    /// `vars[i]` never goes out of bounds.
    pub(super) vars: Vec<VarInfo>,
    interned: HashMap<Node, NodeId>,
    var_by_name: HashMap<String, NodeId>,
    /// `d node / d var`, filled by `diff` and `define_derivative`.
    pub(super) diff_memo: HashMap<(NodeId, NodeId), NodeId>,
    /// Time symbols of `time_derivative`, one per chain.
    pub(super) time_vars: HashMap<Vec<(NodeId, NodeId)>, NodeId>,
    pub(super) zero: NodeId,
    pub(super) one: NodeId,
    /// The first fault recorded (see the module docs).
    fault: Option<Fault>,
}

impl Default for Graph {
    fn default() -> Self {
        Self::new()
    }
}

/// The stored form of a constant: `−0.0` becomes `0.0`. Every caller passes a finite value
/// (checked by `Graph::constant_from` or the other folds, or the negation of a stored constant);
/// a non-finite one would be stored as 0 rather than break the invariant that constants are
/// finite.
pub(super) fn bits(x: f64) -> u64 {
    if x == 0.0 || !x.is_finite() {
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

/// Product in ascending order, for the same reason; exactly 0 if a factor is 0 (the factors
/// are finite, so this is the value, and it does not depend on whether the others overflow).
fn product_sorted(mut xs: Vec<f64>) -> f64 {
    if xs.contains(&0.0) {
        return 0.0;
    }
    xs.sort_by(f64::total_cmp);
    xs.into_iter().product()
}

/// Whether `s` can be emitted as a binding: an identifier, not a keyword, not `_`, not raw
/// (`r#x`, which `Ident::new` refuses). Checked by `syn`, whose parser does not panic (it
/// validates with proc-macro2's own lexer before asking the compiler).
pub(super) fn valid_ident(s: &str) -> bool {
    let Some(first) = s.chars().next() else {
        return false;
    };
    if s.contains('#') || first.is_ascii_digit() {
        return false;
    }
    if s.is_ascii() && !s.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_') {
        return false;
    }
    syn::parse_str::<syn::Ident>(s).is_ok_and(|i| i == s)
}

/// `s` made into a valid identifier with ASCII letters, digits and `_` only (every other
/// character becomes `_`, a leading digit gets a `_` before it, a trailing `_` avoids keywords).
fn sanitize_ident(s: &str) -> String {
    let mut out: String = s
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    if out.is_empty() || out.starts_with(|c: char| c.is_ascii_digit()) {
        out.insert(0, '_');
    }
    out.push('_');
    out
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
            fault: None,
        };
        // The first two nodes of an empty arena: `intern` cannot fail here.
        g.zero = g.constant(0.0);
        g.one = g.constant(1.0);
        g
    }

    /// The first fault recorded since the graph was made or [`Graph::take_fault`] was last
    /// called, if any (see the module docs). Expressions built after it are not meaningful.
    pub fn fault(&self) -> Option<&Fault> {
        self.fault.as_ref()
    }

    /// The first fault recorded, clearing it so that the next one is recorded.
    pub fn take_fault(&mut self) -> Option<Fault> {
        self.fault.take()
    }

    /// Records `f` unless a fault is already recorded.
    pub(super) fn record(&mut self, f: Fault) {
        if self.fault.is_none() {
            self.fault = Some(f);
        }
    }

    /// The id of `node`, adding it if it is new; the constant 0 (and `Fault::TooManyNodes`) if
    /// the arena is full.
    fn intern(&mut self, node: Node) -> NodeId {
        if let Some(&id) = self.interned.get(&node) {
            return id;
        }
        let Ok(index) = u32::try_from(self.nodes.len()) else {
            self.record(Fault::TooManyNodes);
            return self.zero;
        };
        let id = NodeId(index);
        self.nodes.push(node.clone());
        self.interned.insert(node, id);
        id
    }

    /// The id of `node` if it already exists.
    pub(super) fn lookup(&self, node: &Node) -> Option<NodeId> {
        self.interned.get(node).copied()
    }

    /// Panics only for an id of another graph (see the module docs).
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
    /// variable or a sum of labelled variables with coefficient +1 get generic names, and so
    /// do labels that would not make an identifier.
    ///
    /// Asking again for the same `rust_name` returns the same node; asking with a different
    /// `display` or `trig_label` records `Fault::Redeclared` (the first declaration stays). A
    /// `rust_name` that is not an identifier (see `valid_ident`) records `Fault::InvalidName`
    /// and the variable is emitted under a sanitized ASCII name.
    pub fn var(&mut self, rust_name: &str, display: &str, trig_label: Option<&str>) -> NodeId {
        if let Some(&id) = self.var_by_name.get(rust_name) {
            let same = self
                .var_info(id)
                .is_some_and(|v| v.display == display && v.trig_label.as_deref() == trig_label);
            if !same {
                self.record(Fault::Redeclared(rust_name.to_owned()));
            }
            return id;
        }
        let mut emitted = rust_name.to_owned();
        if !valid_ident(rust_name) {
            self.record(Fault::InvalidName(rust_name.to_owned()));
            emitted = sanitize_ident(rust_name);
            while self.var_name_taken(&emitted) {
                emitted.push('_');
            }
        }
        let Ok(index) = u32::try_from(self.vars.len()) else {
            self.record(Fault::TooManyNodes);
            return self.zero;
        };
        self.vars.push(VarInfo {
            rust_name: emitted,
            display: display.to_owned(),
            trig_label: trig_label.map(str::to_owned),
        });
        let id = self.intern(Node::Var(index));
        if self.is_var(id) {
            self.var_by_name.insert(rust_name.to_owned(), id);
        }
        id
    }

    /// The constant `x`; a non-finite `x` records `Fault::NonFinite` and gives 0.
    pub fn constant(&mut self, x: f64) -> NodeId {
        self.constant_from(x, "a constant")
    }

    /// The constant `x`, the result of the fold `what`; 0 and `Fault::NonFinite` if `x` is not
    /// finite.
    fn constant_from(&mut self, x: f64, what: &'static str) -> NodeId {
        if !x.is_finite() {
            self.record(Fault::NonFinite { what, value: x });
            return self.zero;
        }
        self.intern(Node::Const(bits(x)))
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

    /// `a / b`, i.e. `a · b⁻¹`; `Fault::DivisionByZero` (and 0) if `b` is the constant zero.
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

    /// `k · a` for a number `k`, without creating a constant node for `k`; a non-finite `k`
    /// records `Fault::NonFinite` and gives 0.
    pub fn scale(&mut self, k: f64, a: NodeId) -> NodeId {
        self.mul_n(k, &[a])
    }

    /// `aⁿ`. A negative power of the constant zero records `Fault::DivisionByZero`, a power
    /// that overflows records `Fault::NonFinite` or `Fault::ExponentOverflow`; each gives 0.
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
                if c == 0.0 && n < 0 {
                    self.record(Fault::DivisionByZero);
                    return self.zero;
                }
                self.constant_from(c.powi(n), "a constant power")
            }
            // `b` is not a `Powi` (canonical form), so this recurses once.
            Node::Powi(b, m) => match m.checked_mul(n) {
                Some(mn) => self.powi(b, mn),
                None => {
                    self.record(Fault::ExponentOverflow);
                    self.zero
                }
            },
            Node::Mul(k, fs) => {
                let k = val(k).powi(n);
                if !k.is_finite() {
                    self.record(Fault::NonFinite {
                        what: "a coefficient power",
                        value: k,
                    });
                    return self.zero;
                }
                let fs: Vec<NodeId> = fs.iter().map(|&f| self.powi(f, n)).collect();
                self.mul_n(k, &fs)
            }
            // `n / 2` and `n % 2` cannot overflow (the divisor is 2).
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
            // The sine of a finite number is finite.
            return self.constant_from(c.sin(), "a sine");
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
            return self.constant_from(c.cos(), "a cosine");
        }
        if self.is_negative(a) {
            let na = self.neg(a);
            return self.cos(na);
        }
        self.intern(Node::Cos(a))
    }

    /// `√a`; the root of a negative constant records `Fault::NegativeSqrt` and gives 0.
    pub fn sqrt(&mut self, a: NodeId) -> NodeId {
        if let Some(c) = self.as_const(a) {
            if c < 0.0 {
                self.record(Fault::NegativeSqrt(c));
                return self.zero;
            }
            return self.constant_from(c.sqrt(), "a square root");
        }
        self.intern(Node::Sqrt(a))
    }

    /// `atan2(y, x)` (folded for two constants; `atan2(0, 0) = 0`).
    pub fn atan2(&mut self, y: NodeId, x: NodeId) -> NodeId {
        if let (Some(cy), Some(cx)) = (self.as_const(y), self.as_const(x)) {
            return self.constant_from(cy.atan2(cx), "an atan2");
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

    /// Whether a variable was declared, or is emitted, under `rust_name`.
    pub(super) fn var_name_taken(&self, rust_name: &str) -> bool {
        self.var_by_name.contains_key(rust_name)
            || self.vars.iter().any(|v| v.rust_name == rust_name)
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
    /// Rebuilding can fault like any construction (`1/θ1` at `θ1 = 0`).
    pub fn substitute(&mut self, roots: &[NodeId], map: &[(NodeId, NodeId)]) -> Vec<NodeId> {
        let mut new: HashMap<NodeId, NodeId> = map.iter().copied().collect();
        for id in self.collect(roots, |_| false) {
            if new.contains_key(&id) {
                continue;
            }
            // `collect` is ascending and children are older than their parents, so every
            // child is in `new` by now (the fallback is never taken).
            let get = |c: &NodeId| new.get(c).copied().unwrap_or(*c);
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
        // Every root is in `collect`'s result, hence in `new`.
        roots
            .iter()
            .map(|r| new.get(r).copied().unwrap_or(*r))
            .collect()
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

    /// `c + Σ items`, flattened, with like terms combined (rules S1–S6); 0 and
    /// `Fault::NonFinite` if the constants or the coefficients of a term sum to ±∞.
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
        if !constant.is_finite() {
            self.record(Fault::NonFinite {
                what: "a sum of constants",
                value: constant,
            });
            return self.zero;
        }
        let mut summed: Vec<(Box<[NodeId]>, f64)> = keys
            .into_iter()
            .map(|key| {
                let k = sum_sorted(coefs.remove(&key).unwrap_or_default());
                (key, k)
            })
            .collect();
        if let Some(&(_, k)) = summed.iter().find(|(_, k)| !k.is_finite()) {
            self.record(Fault::NonFinite {
                what: "a sum of coefficients",
                value: k,
            });
            return self.zero;
        }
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
            _ => self.intern(Node::Add(bits(constant), terms.into_boxed_slice())),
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

    /// `k · Π items`, flattened, with equal bases merged into powers (rules P1–P6); 0 and a
    /// fault for a non-finite `k` or product of constants, or an exponent sum outside `i32`.
    pub(super) fn mul_n(&mut self, k: f64, items: &[NodeId]) -> NodeId {
        if !k.is_finite() {
            self.record(Fault::NonFinite {
                what: "a scale factor",
                value: k,
            });
            return self.zero;
        }
        let mut consts: Vec<f64> = vec![k];
        let mut bases: Vec<NodeId> = Vec::new();
        let mut exps: HashMap<NodeId, i32> = HashMap::new();
        let mut overflow = false;
        let mut push_factor = |g: &Graph, f: NodeId| {
            let (b, n) = match g.node(f) {
                Node::Powi(b, n) => (*b, *n),
                _ => (f, 1),
            };
            let e = exps.entry(b).or_insert_with(|| {
                bases.push(b);
                0
            });
            match e.checked_add(n) {
                Some(sum) => *e = sum,
                None => overflow = true,
            }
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
        if overflow {
            self.record(Fault::ExponentOverflow);
            return self.zero;
        }
        if !k.is_finite() {
            self.record(Fault::NonFinite {
                what: "a product of constants",
                value: k,
            });
            return self.zero;
        }
        if k == 0.0 {
            return self.zero;
        }
        let mut factors: Vec<NodeId> = Vec::with_capacity(bases.len());
        let mut renest = false;
        for b in bases {
            // Every base was entered in `exps` when it was pushed.
            let n = exps.get(&b).copied().unwrap_or(0);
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
        if let [f] = factors[..] {
            if k == 1.0 {
                return f;
            }
            if k == -1.0
                && let Node::Add(c, ts) = self.node(f).clone()
            {
                let mut negated: Vec<NodeId> = ts.iter().map(|&t| self.mul_n(-1.0, &[t])).collect();
                negated.push(self.constant(-val(c)));
                return self.add_n(&negated);
            }
        }
        if factors.is_empty() {
            return self.constant(k);
        }
        self.intern_mul(k, factors.into_boxed_slice())
    }

    /// Interns `k · Π fs`, and first the monomial `Π fs` when `k ≠ 1`: the emitter computes
    /// `2·a·b` and `−a·b` from one `a·b`, and needs that node to exist.
    fn intern_mul(&mut self, k: f64, fs: Box<[NodeId]>) -> NodeId {
        if k != 1.0 && fs.len() >= 2 {
            self.intern(Node::Mul(bits(1.0), fs.clone()));
        }
        self.intern(Node::Mul(bits(k), fs))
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
    fn zero_over_zero_is_a_fault() {
        let mut g = Graph::new();
        let z = g.zero;
        assert_eq!(g.div(z, z), g.zero);
        assert_eq!(g.fault(), Some(&Fault::DivisionByZero));
        assert_eq!(g.take_fault(), Some(Fault::DivisionByZero));
        assert_eq!(g.fault(), None);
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
