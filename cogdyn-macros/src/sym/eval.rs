//! Numeric evaluation, for tests and for folding checks.

use std::collections::HashMap;

use super::expr::{Graph, Node, NodeId, val};

impl Graph {
    /// Value of `e` with the given variable values. Panics, naming the variable, if `e`
    /// depends on a variable that has no value.
    pub fn eval(&self, e: NodeId, values: &[(NodeId, f64)]) -> f64 {
        self.eval_many(&[e], values)[0]
    }

    /// Values of several expressions at once (shared nodes are evaluated once).
    pub fn eval_many(&self, es: &[NodeId], values: &[(NodeId, f64)]) -> Vec<f64> {
        let given: HashMap<NodeId, f64> = values.iter().copied().collect();
        let mut v: HashMap<NodeId, f64> = HashMap::new();
        for id in self.collect(es, |_| false) {
            let x = |c: &NodeId| v[c];
            let value = match self.node(id) {
                Node::Const(c) => val(*c),
                Node::Var(i) => *given.get(&id).unwrap_or_else(|| {
                    panic!(
                        "eval: no value for variable `{}`",
                        self.vars[*i as usize].rust_name
                    )
                }),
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
        es.iter().map(|e| v[e]).collect()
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
        let err = std::panic::catch_unwind(|| g.eval(e, &[(x, 0.5)])).unwrap_err();
        let msg = err.downcast_ref::<String>().unwrap();
        assert!(msg.contains("`y`"), "{msg}");
    }
}
