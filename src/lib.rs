//! # cogdyn
//!
//! Closed-form rigid-mechanism dynamics generated at compile time with per-link COG Jacobians
//! (Sonoda, Ishii, Isobe: *Unified Dynamics Calculation employing COG Jacobian for Link
//! Mechanisms*).
//!
//! Write a mechanism with [`cog_mechanism!`]; the macro builds every link's COG pose `g_i(θ)`
//! symbolically, differentiates it and emits straight-line code for the COG Jacobians `G_i`,
//! `Ġ_i`, the mass matrix `H = GᵀMG`, the bias `B = Gᵀ(MĠθ̇ + b)`, inverse dynamics
//! `τ = Gᵀ(M(Gθ̈ + Ġθ̇) + b)` and forward dynamics `θ̈ = H⁻¹(τ − B)`.
//!
//! The languages (planar, spatial, URDF import), their defaults and the generated API are
//! described in [`language`].
//!
//! The runtime pieces (the [`Mechanism`] trait, errors, integrators) live in
//! [`cogdyn_runtime`] and are re-exported here.
#![no_std]

#[cfg(feature = "std")]
extern crate std;

/// The language reference: [`language`].
#[doc(inline)]
pub use cogdyn_macros::cog_mechanism;

/// The reference of the `cog_mechanism!` language (planar, spatial and URDF) and of the
/// generated API (`docs/language.md`; its example is a doctest).
#[doc = include_str!("../docs/language.md")]
pub mod language {}
pub use cogdyn_runtime::*;
pub use nalgebra;

/// Items the generated code refers to. Not a public API.
#[doc(hidden)]
pub mod __private {
    pub use nalgebra::{SMatrix, SVector};
}

/// Operations one generated kernel executes, as counted by the generator.
///
/// Every generated mechanism lists them in its `OPERATION_COUNTS` constant, so a change in
/// the generated code's cost shows up in review and in tests.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct OpCount {
    /// The generated method.
    pub function: &'static str,
    /// Additions and subtractions.
    pub add: usize,
    /// Multiplications.
    pub mul: usize,
    /// Divisions.
    pub div: usize,
    /// `sin`, `cos`, `sin_cos` (one call) and `atan2` calls.
    pub trig: usize,
    /// Square roots.
    pub sqrt: usize,
}

impl OpCount {
    /// Additions, multiplications and divisions together (the arithmetic a reviewer compares).
    pub const fn arithmetic(&self) -> usize {
        self.add + self.mul + self.div
    }
}

/// The README's example, compiled and run as a doctest.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
