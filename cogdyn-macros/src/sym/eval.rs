//! Numeric evaluation, for tests and for folding checks.
//!
//! Never panics: a variable without a value evaluates to NaN in [`Graph::eval`] and
//! [`Graph::eval_many`] (so does everything that depends on it), and
//! [`Graph::eval_checked`] reports it as [`Fault::MissingValue`]. Otherwise the value is what
//! IEEE arithmetic gives for the stored form, NaN and ±∞ included.

use std::collections::HashMap;

use super::expr::{Graph, Node, NodeId, val};
use super::fault::Fault;

impl Graph {
    /// Value of `e` with the given variable values; NaN if `e` depends on a variable that has
    /// no value (use [`Graph::eval_checked`] to learn which).
    pub fn eval(&self, e: NodeId, values: &[(NodeId, f64)]) -> f64 {
        self.eval_inner(&[e], values)
            .0
            .first()
            .copied()
            .unwrap_or(f64::NAN)
    }

    /// Values of several expressions at once (shared nodes are evaluated once); NaN for those
    /// that depend on a variable without a value.
    pub fn eval_many(&self, es: &[NodeId], values: &[(NodeId, f64)]) -> Vec<f64> {
        self.eval_inner(es, values).0
    }

    /// Like [`Graph::eval_many`], but [`Fault::MissingValue`] naming the first variable (in
    /// creation order) that the expressions depend on and that has no value.
    pub fn eval_checked(&self, es: &[NodeId], values: &[(NodeId, f64)]) -> Result<Vec<f64>, Fault> {
        match self.eval_inner(es, values) {
            (v, None) => Ok(v),
            (_, Some(name)) => Err(Fault::MissingValue(name)),
        }
    }

    /// The values, and the name of the first variable without a value.
    fn eval_inner(&self, es: &[NodeId], values: &[(NodeId, f64)]) -> (Vec<f64>, Option<String>) {
        let given: HashMap<NodeId, f64> = values.iter().copied().collect();
        let mut v: HashMap<NodeId, f64> = HashMap::new();
        let mut missing = None;
        for id in self.collect(es, |_| false) {
            // `collect` is ascending and children are older than their parents, so every
            // child has its value by now (the NaN fallback is never taken).
            let x = |c: &NodeId| v.get(c).copied().unwrap_or(f64::NAN);
            let value = match self.node(id) {
                Node::Const(c) => val(*c),
                Node::Var(i) => match given.get(&id) {
                    Some(&x) => x,
                    None => {
                        if missing.is_none() {
                            missing = Some(
                                self.vars
                                    .get(*i as usize)
                                    .map_or_else(String::new, |v| v.rust_name.clone()),
                            );
                        }
                        f64::NAN
                    }
                },
                Node::Add(c, ts) => ts.iter().map(x).fold(val(*c), |a, b| a + b),
                Node::Mul(k, fs) => fs.iter().map(x).fold(val(*k), |a, b| a * b),
                Node::Powi(b, n) => x(b).powi(*n),
                Node::Sin(a) => x(a).sin(),
                Node::Cos(a) => x(a).cos(),
                Node::Sqrt(a) => x(a).sqrt(),
                Node::Atan2([y, xx]) => x(y).atan2(x(xx)),
                Node::Hold(a) => x(a),
            };
            v.insert(id, value);
        }
        let out = es
            .iter()
            .map(|e| v.get(e).copied().unwrap_or(f64::NAN))
            .collect();
        (out, missing)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn evaluates_and_names_missing_variables() {
        let mut g = Graph::new();
        let x = g.var("x", "x", None);
        let y = g.var("y", "y", None);
        let s = g.sin(x);
        let e = g.div(s, y);
        let v = g.eval(e, &[(x, 0.5), (y, 2.0)]);
        assert!((v - 0.5f64.sin() / 2.0).abs() < 1e-15);
        assert!(g.eval(e, &[(x, 0.5)]).is_nan(), "a missing value is NaN");
        assert_eq!(
            g.eval_checked(&[e, s], &[(x, 0.5)]),
            Err(Fault::MissingValue("y".into()))
        );
        assert_eq!(g.eval_checked(&[s], &[(x, 0.5)]), Ok(vec![0.5f64.sin()]));
        let msg = Fault::MissingValue("y".into()).to_string();
        assert!(msg.contains("`y`"), "{msg}");
    }
}
