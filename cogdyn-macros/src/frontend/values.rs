//! The value language both front ends share: numbers, `PI`, names, `+ - * /`, parentheses and
//! the functions `sin`, `cos`, `sqrt`, `atan2`, read from `syn` expressions into [`Scalar`]s.
//!
//! What a bare name means is the language's business (a parameter, a joint coordinate in a
//! planar `follows`, …): the [`Converter`] asks its `names` callback, which reports its own
//! errors. Everything else (unsupported operators, suffixed literals, wrong arities, method
//! calls, macros) is reported here, each on its token, and every part of a value is checked
//! even after the first error.

use quote::ToTokens;
use syn::{BinOp, Expr, Lit, UnOp};

use super::Ctxt;
use super::suggest::edit_distance;
use crate::value::{Func, Scalar};

pub const VALUE_HELP: &str = "a value is made of numbers, parameters, `PI`, `+`, `-`, `*`, `/`, \
                          parentheses and the functions sin, cos, sqrt, atan2";

pub const FUNCS: &[(&str, Func, &[&str])] = &[
    ("sin", Func::Sin, &["x"]),
    ("cos", Func::Cos, &["x"]),
    ("sqrt", Func::Sqrt, &["x"]),
    ("atan2", Func::Atan2, &["y", "x"]),
];

/// Reads value expressions; `names` resolves a bare name (and reports it if unknown).
pub struct Converter<'a> {
    pub cx: &'a Ctxt,
    pub names: &'a dyn Fn(&syn::ExprPath) -> Option<Scalar>,
}

/// Deepest value accepted, in nested operations: far beyond any mechanism's numbers, and far
/// below what the recursive passes over a value (conversion, folding, emission) can take on
/// the compiler's stack.
pub const MAX_DEPTH: usize = 200;

/// How deeply `expr` nests (iteratively, so that the measure itself cannot overflow).
fn depth(expr: &Expr) -> usize {
    let mut deepest = 0;
    let mut stack = vec![(expr, 1usize)];
    while let Some((e, d)) = stack.pop() {
        deepest = deepest.max(d);
        match e {
            Expr::Paren(p) => stack.push((&p.expr, d + 1)),
            Expr::Group(g) => stack.push((&g.expr, d + 1)),
            Expr::Unary(u) => stack.push((&u.expr, d + 1)),
            Expr::Binary(b) => {
                stack.push((&b.left, d + 1));
                stack.push((&b.right, d + 1));
            }
            Expr::Call(c) => stack.extend(c.args.iter().map(|a| (a, d + 1))),
            Expr::Array(a) => stack.extend(a.elems.iter().map(|x| (x, d + 1))),
            _ => {}
        }
    }
    deepest
}

impl Converter<'_> {
    /// Converts an expression, reporting every unsupported part of it; values nested deeper
    /// than [`MAX_DEPTH`] are refused.
    pub fn scalar(&self, expr: &Expr) -> Option<Scalar> {
        let d = depth(expr);
        if d > MAX_DEPTH {
            self.cx.error_spanned_by(
                expr,
                format!("this value nests {d} operations deep; at most {MAX_DEPTH} are supported"),
            );
            return None;
        }
        self.convert(expr)
    }

    fn convert(&self, expr: &Expr) -> Option<Scalar> {
        match expr {
            Expr::Lit(lit) => self.literal(&lit.lit),
            Expr::Path(path) => (self.names)(path),
            Expr::Paren(paren) => self.convert(&paren.expr),
            Expr::Group(group) => self.convert(&group.expr),
            Expr::Unary(unary) => {
                let operand = self.convert(&unary.expr);
                match unary.op {
                    UnOp::Neg(_) => Some(Scalar::Neg(Box::new(operand?))),
                    _ => {
                        self.cx.error_spanned_by(
                            unary.op,
                            format!(
                                "operator `{}` is not supported; {VALUE_HELP}",
                                op_str(&unary.op)
                            ),
                        );
                        None
                    }
                }
            }
            Expr::Binary(binary) => {
                let left = self.convert(&binary.left);
                let right = self.convert(&binary.right);
                let make = match binary.op {
                    BinOp::Add(_) => Scalar::Add,
                    BinOp::Sub(_) => Scalar::Sub,
                    BinOp::Mul(_) => Scalar::Mul,
                    BinOp::Div(_) => Scalar::Div,
                    _ => {
                        self.cx.error_spanned_by(
                            binary.op,
                            format!(
                                "operator `{}` is not supported; {VALUE_HELP}",
                                op_str(&binary.op)
                            ),
                        );
                        return None;
                    }
                };
                Some(make(Box::new(left?), Box::new(right?)))
            }
            Expr::Array(array) => {
                self.cx.error_at(
                    array.bracket_token.span.join(),
                    "expected a scalar, found a vector",
                );
                None
            }
            Expr::Call(call) => self.call(call),
            Expr::MethodCall(_) => {
                self.cx.error_spanned_by(
                    expr,
                    format!("method calls are not supported; {VALUE_HELP}"),
                );
                None
            }
            Expr::Macro(_) => {
                self.cx
                    .error_spanned_by(expr, format!("macros are not supported; {VALUE_HELP}"));
                None
            }
            _ => {
                self.cx
                    .error_spanned_by(expr, format!("unsupported value; {VALUE_HELP}"));
                None
            }
        }
    }

    fn literal(&self, lit: &Lit) -> Option<Scalar> {
        let parsed = match lit {
            Lit::Int(int) if int.suffix().is_empty() => int.base10_parse::<f64>(),
            Lit::Float(float) if float.suffix().is_empty() => float.base10_parse::<f64>(),
            Lit::Int(_) | Lit::Float(_) => {
                self.cx
                    .error_spanned_by(lit, "remove the type suffix: values are plain numbers");
                return None;
            }
            _ => {
                self.cx.error_spanned_by(
                    lit,
                    format!(
                        "expected a number, found `{}`; {VALUE_HELP}",
                        lit.to_token_stream()
                    ),
                );
                return None;
            }
        };
        match parsed {
            Ok(x) => Some(Scalar::Lit(x)),
            Err(err) => {
                self.cx.syn_error(err);
                None
            }
        }
    }

    /// `sin(x)`, `cos(x)`, `sqrt(x)` or `atan2(y, x)`.
    fn call(&self, call: &syn::ExprCall) -> Option<Scalar> {
        let cx = self.cx;
        let func = match ungroup(&call.func) {
            Expr::Path(path) if path.qself.is_none() => path,
            other => {
                cx.error_spanned_by(other, format!("unsupported function; {VALUE_HELP}"));
                return None;
            }
        };
        let Some(ident) = func.path.get_ident() else {
            let last = func.path.segments.last().map(|s| s.ident.to_string());
            let msg = match last {
                Some(name) if FUNCS.iter().any(|(f, ..)| *f == name) => {
                    format!("write `{name}` without a path")
                }
                _ => format!("paths are not supported; {VALUE_HELP}"),
            };
            cx.error_spanned_by(func, msg);
            return None;
        };
        let name = crate::frontend::naming::name(ident);
        let Some(&(_, f, params)) = FUNCS.iter().find(|(n, ..)| *n == name) else {
            // Only a near miss (`sine`, `atan`): `tan` or `exp` are real functions, and
            // "did you mean `sin`?" would mislead.
            let guess = FUNCS
                .iter()
                .map(|(f, ..)| *f)
                .find(|f| edit_distance(&name, f) == 1);
            let msg = match guess {
                Some(guess) => format!("unknown function `{name}`; did you mean `{guess}`?"),
                None => {
                    format!("unknown function `{name}`; the functions are sin, cos, sqrt and atan2")
                }
            };
            cx.error_spanned_by(ident, msg);
            return None;
        };
        let (n, arity) = (call.args.len(), params.len());
        if n != arity {
            let plural = if arity == 1 { "" } else { "s" };
            cx.error_spanned_by(
                call,
                format!(
                    "`{name}` takes {arity} argument{plural}, `{name}({})`, found {n}",
                    params.join(", ")
                ),
            );
            return None;
        }
        let args: Vec<Option<Scalar>> = call.args.iter().map(|a| self.convert(a)).collect();
        Some(Scalar::Call(f, args.into_iter().collect::<Option<_>>()?))
    }
}

/// `expr` without invisible groups (macro_rules! substitutions).
pub fn ungroup(expr: &Expr) -> &Expr {
    match expr {
        Expr::Group(group) => ungroup(&group.expr),
        _ => expr,
    }
}

fn op_str(op: &impl ToTokens) -> String {
    op.to_token_stream().to_string()
}
