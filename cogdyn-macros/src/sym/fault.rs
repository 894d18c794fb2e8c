//! Faults: what the engine records instead of panicking.
//!
//! A constructor whose operands cannot be folded (a negative power of the constant zero, the root
//! of a negative constant, a fold that overflows to infinity, an exponent outside `i32`, …)
//! records a [`Fault`] in its [`Graph`](super::Graph) and returns the constant 0 in place of its
//! result, so that construction goes on and every node stays finite. Only the first fault is
//! kept: [`Graph::fault`](super::Graph::fault) reads it, [`Graph::take_fault`](super::Graph::take_fault)
//! clears it. A caller checks after building the expressions of one user item and reports the
//! fault there; an expression built after a fault has no meaning and must not be emitted.

use std::fmt;

/// Why an operation of the engine could not be carried out. `Display` gives a message that fits
/// after "cannot build the dynamics: " (e.g. "division by the constant zero").
#[derive(Clone, Debug, PartialEq)]
pub enum Fault {
    /// A negative power of the constant zero: `a / 0`, `0⁻²` (also `a / (x − x)`, since the
    /// denominator folds to zero).
    DivisionByZero,
    /// The square root of a negative constant (the constant).
    NegativeSqrt(f64),
    /// A constant that is not finite, given (`constant(∞)`, `scale(NaN, x)`) or produced by
    /// folding (`1e308 · 10`, `1e308 + 1e308`, `(1e200)²`); `what` names the operation.
    NonFinite { what: &'static str, value: f64 },
    /// An integer exponent outside `i32`: `(xᵐ)ⁿ`, `xᵐ · xⁿ`, or the derivative of `x^i32::MIN`.
    ExponentOverflow,
    /// A derivative with respect to a node that is not a variable.
    NotAVariable,
    /// A variable whose Rust name is not an identifier that can be emitted (`"1x"`, `"r#type"`,
    /// `"fn"`, `"a-b"`); the variable exists under a sanitized name.
    InvalidName(String),
    /// A Rust name declared again with another display name or trig label; the first
    /// declaration is kept.
    Redeclared(String),
    /// The arena is full (2³² nodes).
    TooManyNodes,
    /// [`Graph::eval_checked`](super::Graph::eval_checked): a variable without a value.
    MissingValue(String),
}

impl fmt::Display for Fault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Fault::DivisionByZero => write!(f, "division by the constant zero"),
            Fault::NegativeSqrt(c) => write!(f, "square root of the negative constant {c}"),
            Fault::NonFinite { what, value } => {
                write!(f, "{what} gives the non-finite constant {value}")
            }
            Fault::ExponentOverflow => {
                write!(f, "integer exponent overflow (the power is beyond ±2³¹)")
            }
            Fault::NotAVariable => write!(
                f,
                "derivative with respect to an expression that is not a variable"
            ),
            Fault::InvalidName(n) => write!(f, "`{n}` is not a Rust identifier"),
            Fault::Redeclared(n) => {
                write!(f, "variable `{n}` declared twice with different names")
            }
            Fault::TooManyNodes => write!(f, "expression too large (2³² nodes)"),
            Fault::MissingValue(n) => write!(f, "no value for variable `{n}`"),
        }
    }
}

impl std::error::Error for Fault {}
