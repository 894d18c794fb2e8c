//! The symbolic expression engine: a hash-consed DAG of scalar expressions with simplification
//! at construction, memoised derivatives, numeric evaluation, and emission as straight-line Rust.
//!
//! - `expr`: the arena ([`Graph`], [`NodeId`]), constructors, canonical forms and the table of
//!   simplification rules with their assumptions.
//! - `fault`: [`Fault`], what the engine records instead of panicking (no input makes it panic).
//! - [`diff`](Graph::diff): partial and total time derivatives.
//! - [`eval`](Graph::eval): numeric values (tests).
//! - [`emit()`]: CSE'd `let` statements, `sin_cos` pairs, helper splitting, op counts.
//! - [`display`](Graph::display): math-notation strings for doc comments.
//!
//! Nothing here refers to the rest of the crate, so it is tested on its own.

// The engine's API is wider than what any one caller uses; unused parts are still exercised
// by the tests.
#![cfg_attr(not(test), allow(dead_code))]

mod diff;
mod display;
mod emit;
mod eval;
mod expr;
mod fault;
#[cfg(test)]
mod tests;

// A caller may leave some of these unused.
#[allow(unused_imports)]
pub use emit::{EmitOptions, Emitted, OpCount, emit, pretty};
#[allow(unused_imports)]
pub use expr::{Graph, NodeId};
#[allow(unused_imports)]
pub use fault::Fault;
