//! Partial and total time derivatives.
//!
//! `diff` memoises `d node / d var` for every node it visits, so a DAG is differentiated in
//! time linear in its size however much sharing it has, and the work is iterative (no
//! recursion), so deep expressions cannot overflow the stack. A rule that meets only zero
//! derivatives returns zero without building anything.
//!
//! Conditions of the rules (see the table in `expr.rs`): `(√a)' = a'/(2√a)` assumes `a > 0`,
//! `atan2(y, x)' = (x y' − y x')/(x² + y²)` assumes `(x, y) ≠ (0, 0)`. Nothing here panics:
//! a derivative with respect to a non-variable records `Fault::NotAVariable`, the derivative
//! of `x^i32::MIN` records `Fault::ExponentOverflow`, and both give 0.

use super::expr::{Graph, Node, NodeId, val};
use super::fault::Fault;

impl Graph {
    /// `∂e/∂v` for a variable node `v`; 0 and `Fault::NotAVariable` if `v` is not one.
    pub fn diff(&mut self, e: NodeId, v: NodeId) -> NodeId {
        if !self.is_var(v) {
            self.record(Fault::NotAVariable);
            return self.zero;
        }
        if let Some(&d) = self.diff_memo.get(&(e, v)) {
            return d;
        }
        let memo = &self.diff_memo;
        let todo = self.collect(&[e], |id| memo.contains_key(&(id, v)));
        for id in todo {
            let d = self.diff_node(id, v);
            self.diff_memo.insert((id, v), d);
        }
        // `collect` always includes its root, so `(e, v)` was just memoised.
        self.diff_memo.get(&(e, v)).copied().unwrap_or(self.zero)
    }

    /// Pre-seeds the memo with `∂e/∂v = d`: a structured derivative rule (e.g. a rotation's
    /// `dR/dθ = [z]× R`) that later `diff` calls through `e` use instead of the chain rule.
    ///
    /// Ignored, recording `Fault::NotAVariable`, if `v` is not a variable.
    pub fn define_derivative(&mut self, e: NodeId, v: NodeId, d: NodeId) {
        if !self.is_var(v) {
            self.record(Fault::NotAVariable);
            return;
        }
        self.diff_memo.insert((e, v), d);
    }

    /// Total time derivative `Σ_k ∂e/∂x_k · ẋ_k` over the `(x_k, ẋ_k)` pairs of `chain`
    /// (pass `(θ, θ̇)` and, where `e` depends on `θ̇`, also `(θ̇, θ̈)`).
    ///
    /// Computed forward-mode, as a derivative with respect to a time symbol whose derivative
    /// rules are `dx_k/dt = ẋ_k`: the chain rule then goes through each argument once, so
    /// `d/dt cos(θ1 + θ2)` comes out as `−sin(θ1 + θ2)·(θ̇1 + θ̇2)` (the paper's `K_ij` form, and
    /// fewer operations) rather than as a sum of one partial per coordinate.
    pub fn time_derivative(&mut self, e: NodeId, chain: &[(NodeId, NodeId)]) -> NodeId {
        let t = self.time_symbol(chain);
        self.diff(e, t)
    }

    /// The time symbol of one chain, created once with its derivative rules, under a name no
    /// variable of the caller has.
    fn time_symbol(&mut self, chain: &[(NodeId, NodeId)]) -> NodeId {
        if let Some(&t) = self.time_vars.get(chain) {
            return t;
        }
        let mut k = self.time_vars.len();
        let mut name = format!("__time{k}");
        while self.var_name_taken(&name) {
            k += 1;
            name = format!("__time{k}");
        }
        let t = self.var(&name, "t", None);
        for &(x, xd) in chain {
            self.define_derivative(x, t, xd);
        }
        self.time_vars.insert(chain.to_vec(), t);
        t
    }

    /// One differentiation step; the derivatives of the children are already memoised.
    fn diff_node(&mut self, id: NodeId, v: NodeId) -> NodeId {
        // Children are older than their parents and `diff` visits ascending, so every child's
        // derivative is memoised (the fallback is never taken).
        let d = |g: &Graph, c: NodeId| g.diff_memo.get(&(c, v)).copied().unwrap_or(g.zero);
        match self.node(id).clone() {
            Node::Const(_) => self.zero,
            Node::Var(_) => {
                if id == v {
                    self.one
                } else {
                    self.zero
                }
            }
            Node::Add(_, ts) => {
                let ds: Vec<NodeId> = ts.iter().map(|&t| d(self, t)).collect();
                self.add_n(&ds)
            }
            Node::Mul(k, fs) => {
                // k · Σ_i f_i' · Π_{j≠i} f_j
                let mut terms = Vec::new();
                for i in 0..fs.len() {
                    let di = d(self, fs[i]);
                    if self.is_zero(di) {
                        continue;
                    }
                    let mut factors = Vec::with_capacity(fs.len());
                    factors.push(di);
                    factors.extend(
                        fs.iter()
                            .enumerate()
                            .filter(|&(j, _)| j != i)
                            .map(|(_, &f)| f),
                    );
                    terms.push(self.mul_n(val(k), &factors));
                }
                self.add_n(&terms)
            }
            Node::Powi(b, n) => {
                let db = d(self, b);
                if self.is_zero(db) {
                    return self.zero;
                }
                let Some(m) = n.checked_sub(1) else {
                    self.record(Fault::ExponentOverflow);
                    return self.zero;
                };
                let p = self.powi(b, m);
                self.mul_n(f64::from(n), &[p, db])
            }
            Node::Sin(a) => {
                let da = d(self, a);
                if self.is_zero(da) {
                    return self.zero;
                }
                let c = self.cos(a);
                self.mul(c, da)
            }
            Node::Cos(a) => {
                let da = d(self, a);
                if self.is_zero(da) {
                    return self.zero;
                }
                let s = self.sin(a);
                self.mul_n(-1.0, &[s, da])
            }
            Node::Sqrt(a) => {
                // (√a)' = a' / (2√a)
                let da = d(self, a);
                if self.is_zero(da) {
                    return self.zero;
                }
                let inv = self.powi(id, -1);
                self.mul_n(0.5, &[da, inv])
            }
            // The derivative of a kept sum is kept too, so a child's Jacobian column shares
            // its parent's.
            Node::Hold(a) => {
                let da = d(self, a);
                self.hold(da)
            }
            Node::Atan2([y, x]) => {
                // atan2(y, x)' = (x y' − y x') / (x² + y²)
                let (dy, dx) = (d(self, y), d(self, x));
                if self.is_zero(dy) && self.is_zero(dx) {
                    return self.zero;
                }
                let a = self.mul(x, dy);
                let b = self.mul_n(-1.0, &[y, dx]);
                let num = self.add(a, b);
                let x2 = self.powi(x, 2);
                let y2 = self.powi(y, 2);
                let den = self.add(x2, y2);
                self.div(num, den)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, Instant};

    #[test]
    fn basic_rules() {
        let mut g = Graph::new();
        let x = g.var("x", "x", None);
        let y = g.var("y", "y", None);
        let s = g.sin(x);
        let c = g.cos(x);
        assert_eq!(g.diff(s, x), c);
        assert_eq!(g.diff(s, y), g.zero);
        let x3 = g.powi(x, 3);
        let x2 = g.powi(x, 2);
        let three = g.constant(3.0);
        assert_eq!(g.diff(x3, x), g.mul(three, x2));
        let xy = g.mul(x, y);
        assert_eq!(g.diff(xy, x), y);
        assert_eq!(g.diff(x, x), g.one);
    }

    #[test]
    fn define_derivative_overrides_the_chain_rule() {
        let mut g = Graph::new();
        let th = g.var("th", "θ", None);
        let r = g.var("r00", "R00", None);
        let marker = g.var("d_r00", "R00'", None);
        g.define_derivative(r, th, marker);
        let e = g.mul(r, r);
        let two = g.constant(2.0);
        let expected = g.product(&[two, r, marker]);
        assert_eq!(g.diff(e, th), expected);
    }

    /// `e_k = sin(x + e_{k−1})` and `f_k = sin(f_{k−1})·cos(f_{k−1})` (a tree of 2^k leaves):
    /// differentiation stays linear in the DAG size.
    #[test]
    fn deep_dags_differentiate_in_linear_time() {
        let mut g = Graph::new();
        let x = g.var("x", "x", None);
        let mut e = x;
        for _ in 0..60 {
            let s = g.add(x, e);
            e = g.sin(s);
        }
        let mut f = x;
        for _ in 0..60 {
            let s = g.sin(f);
            let c = g.cos(f);
            f = g.mul(s, c);
        }
        let before = g.len();
        let start = Instant::now();
        let de = g.diff(e, x);
        let df = g.diff(f, x);
        let d2e = g.diff(de, x);
        assert!(
            start.elapsed() < Duration::from_secs(2),
            "took {:?}",
            start.elapsed()
        );
        assert!(g.len() - before < 60 * 40, "{} new nodes", g.len() - before);
        assert_ne!(de, g.zero);
        assert_ne!(df, g.zero);
        assert_ne!(d2e, g.zero);
        // Much deeper than any recursion could take.
        let mut e = x;
        for _ in 0..20_000 {
            let s = g.add(x, e);
            e = g.sin(s);
        }
        let de = g.diff(e, x);
        assert!(g.eval(de, &[(x, 0.3)]).is_finite());
        g.check_invariants();
    }
}
