//! The values of a definition, in both languages: numeric literals, runtime parameters,
//! joint coordinates (planar `follows` only) and arithmetic, kept as a tree so that the
//! symbolic layer decides how to fold them.

use crate::sym::{Fault, Graph, NodeId};

/// A scalar written in the definition: numeric literals, runtime parameters and arithmetic.
///
/// Kept as a tree so that the symbolic layer decides how to fold it.
#[derive(Clone, Debug, PartialEq)]
pub enum Scalar {
    /// A numeric literal (integer literals are accepted and converted).
    Lit(f64),
    /// A runtime parameter, by index into the mechanism's parameters.
    Param(usize),
    Neg(Box<Scalar>),
    Add(Box<Scalar>, Box<Scalar>),
    Sub(Box<Scalar>, Box<Scalar>),
    Mul(Box<Scalar>, Box<Scalar>),
    Div(Box<Scalar>, Box<Scalar>),
    /// A joint coordinate, by joint index. Only in a joint's `follows` formula, and only of a
    /// joint that has no `follows` itself.
    Coord(usize),
    /// `sin`, `cos`, `sqrt` (one argument) or `atan2(y, x)`.
    Call(Func, Vec<Scalar>),
}

/// Functions allowed in scalar expressions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Func {
    Sin,
    Cos,
    Sqrt,
    Atan2,
}

impl Scalar {
    /// Evaluates with every parameter at its default value.
    pub fn eval_default(&self, params: &[crate::model::Param]) -> f64 {
        match self {
            Scalar::Lit(x) => *x,
            Scalar::Param(i) => params[*i].default,
            Scalar::Neg(a) => -a.eval_default(params),
            Scalar::Add(a, b) => a.eval_default(params) + b.eval_default(params),
            Scalar::Sub(a, b) => a.eval_default(params) - b.eval_default(params),
            Scalar::Mul(a, b) => a.eval_default(params) * b.eval_default(params),
            Scalar::Div(a, b) => a.eval_default(params) / b.eval_default(params),
            // Coordinates have no default; `check` only evaluates coordinate-free scalars.
            Scalar::Coord(_) => f64::NAN,
            Scalar::Call(f, args) => {
                let a: Vec<f64> = args.iter().map(|a| a.eval_default(params)).collect();
                match (f, a.as_slice()) {
                    (Func::Sin, [x]) => x.sin(),
                    (Func::Cos, [x]) => x.cos(),
                    (Func::Sqrt, [x]) => x.sqrt(),
                    (Func::Atan2, [y, x]) => y.atan2(*x),
                    _ => f64::NAN,
                }
            }
        }
    }
    /// The number, when the value uses no parameter and no coordinate (placements, axes).
    pub fn number(&self) -> Option<f64> {
        self.eval_with(&|_| None, &|_| None)
    }

    /// Evaluates with parameter `i` at `param(i)` and coordinate `j` at `coord(j)`; `None`
    /// where either gives `None`. Non-finite results are returned as they are: the front
    /// ends check finiteness at the user's token.
    pub fn eval_with(
        &self,
        param: &dyn Fn(usize) -> Option<f64>,
        coord: &dyn Fn(usize) -> Option<f64>,
    ) -> Option<f64> {
        let ev = |s: &Scalar| s.eval_with(param, coord);
        Some(match self {
            Scalar::Lit(x) => *x,
            Scalar::Param(i) => param(*i)?,
            Scalar::Coord(j) => coord(*j)?,
            Scalar::Neg(a) => -ev(a)?,
            Scalar::Add(a, b) => ev(a)? + ev(b)?,
            Scalar::Sub(a, b) => ev(a)? - ev(b)?,
            Scalar::Mul(a, b) => ev(a)? * ev(b)?,
            Scalar::Div(a, b) => ev(a)? / ev(b)?,
            Scalar::Call(f, args) => {
                let a: Vec<f64> = args.iter().map(ev).collect::<Option<_>>()?;
                match (f, a.as_slice()) {
                    (Func::Sin, [x]) => x.sin(),
                    (Func::Cos, [x]) => x.cos(),
                    (Func::Sqrt, [x]) => x.sqrt(),
                    (Func::Atan2, [y, x]) => y.atan2(*x),
                    _ => f64::NAN,
                }
            }
        })
    }

    /// Whether some leaf (literal, parameter, coordinate) satisfies `pred`.
    pub fn any_leaf(&self, pred: &dyn Fn(&Scalar) -> bool) -> bool {
        match self {
            Scalar::Lit(_) | Scalar::Param(_) | Scalar::Coord(_) => pred(self),
            Scalar::Neg(a) => a.any_leaf(pred),
            Scalar::Add(a, b) | Scalar::Sub(a, b) | Scalar::Mul(a, b) | Scalar::Div(a, b) => {
                a.any_leaf(pred) || b.any_leaf(pred)
            }
            Scalar::Call(_, args) => args.iter().any(|a| a.any_leaf(pred)),
        }
    }

    /// The symbolic node of this value: literals fold, parameter `i` is `params[i]`,
    /// coordinate `j` is `coords[j]`.
    pub fn to_node(&self, g: &mut Graph, params: &[NodeId], coords: &[NodeId]) -> NodeId {
        let rec = |s: &Scalar, g: &mut Graph| s.to_node(g, params, coords);
        match self {
            Scalar::Lit(x) => g.constant(*x),
            Scalar::Param(i) => params[*i],
            Scalar::Coord(j) => coords[*j],
            Scalar::Neg(a) => {
                let a = rec(a, g);
                g.neg(a)
            }
            Scalar::Add(a, b) => {
                let (a, b) = (rec(a, g), rec(b, g));
                g.add(a, b)
            }
            Scalar::Sub(a, b) => {
                let (a, b) = (rec(a, g), rec(b, g));
                g.sub(a, b)
            }
            Scalar::Mul(a, b) => {
                let (a, b) = (rec(a, g), rec(b, g));
                g.mul(a, b)
            }
            Scalar::Div(a, b) => {
                let (a, b) = (rec(a, g), rec(b, g));
                g.div(a, b)
            }
            Scalar::Call(f, args) => {
                let args: Vec<NodeId> = args.iter().map(|a| rec(a, g)).collect();
                match (f, args.as_slice()) {
                    (Func::Sin, [x]) => g.sin(*x),
                    (Func::Cos, [x]) => g.cos(*x),
                    (Func::Sqrt, [x]) => g.sqrt(*x),
                    (Func::Atan2, [y, x]) => g.atan2(*y, *x),
                    // The front end checks arities.
                    _ => g.constant(0.0),
                }
            }
        }
    }

    /// What goes wrong when the symbolic engine folds this value with every parameter and
    /// coordinate a free symbol (`th1 / (th1 - th1)` divides by the constant zero, `1e308 *
    /// 10.0` overflows), so that the front end can report it at the value's token before the
    /// mechanism is built.
    pub fn fold_fault(&self, n_params: usize, n_coords: usize) -> Option<Fault> {
        let mut g = Graph::new();
        let params: Vec<NodeId> = (0..n_params)
            .map(|i| g.var(&format!("p{i}"), &format!("p{i}"), None))
            .collect();
        let coords: Vec<NodeId> = (0..n_coords)
            .map(|j| g.var(&format!("q{j}"), &format!("q{j}"), None))
            .collect();
        self.to_node(&mut g, &params, &coords);
        g.take_fault()
    }
}
