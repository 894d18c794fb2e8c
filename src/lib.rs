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

// The generated code names `::cogdyn`; the documentation example below expands inside this crate.
#[cfg(doc)]
extern crate self as cogdyn;

/// The language reference: [`language`].
#[doc(inline)]
pub use cogdyn_macros::cog_mechanism;

/// The reference of the `cog_mechanism!` language (planar, spatial and URDF) and of the
/// generated API (`docs/language.md`; its example is a doctest).
#[doc = include_str!("../docs/language.md")]
pub mod language {}

/// What `cargo doc` shows for your own mechanism: two generated types, rendered here (built for
/// the documentation only).
///
/// [`TwoLinkArm`](example::TwoLinkArm) is the planar arm of [`language`]'s example,
/// [`SpatialArm`](example::SpatialArm) a spatial arm with a named frame,
/// [`FourBar`](example::FourBar) a closed loop (its closed-loop API is the
/// [`ClosedMechanism`](crate::closed::ClosedMechanism) impl). Every method's doc shows its
/// formula and its operation count.
#[cfg(doc)]
pub mod example {
    crate::cog_mechanism! {
        /// The paper's two-link arm in a vertical plane (planar language).
        pub struct TwoLinkArm;
        /// Gravity in m/s², along −y.
        param g = 9.81;
        gravity: [0.0, -g];
        link link1 { mass: 0.2, inertia: 0.0001, cog: [0.05, 0.0] }
        link link2 { mass: 0.154, inertia: 0.00077, cog: [0.05, 0.0], points { tip: [0.1, 0.0] } }
        joint th1: revolute { parent: ground, child: link1, active }
        joint th2: revolute { parent: link1, child: link2, at: [0.1, 0.0], active }
    }

    crate::cog_mechanism! {
        /// A three-joint spatial arm (spatial language): yaw, then two pitch joints, a tool frame.
        pub struct SpatialArm;
        spatial;
        /// Gravity in m/s², along −z.
        param g = 9.81;
        gravity: [0.0, 0.0, -g];
        link base { mass: 1.0, inertia: [0.01, 0.01, 0.005], cog: [0.0, 0.0, 0.05] }
        link upper { mass: 0.8, inertia: [0.004, 0.004, 0.001], cog: [0.0, 0.0, 0.15] }
        link fore { mass: 0.5, inertia: [0.002, 0.002, 0.0005], cog: [0.0, 0.0, 0.12] }
        joint yaw: revolute { parent: ground, child: base, axis: [0.0, 0.0, 1.0] }
        joint shoulder: revolute { parent: base, child: upper, xyz: [0.0, 0.0, 0.1], axis: [0.0, 1.0, 0.0] }
        joint elbow: revolute { parent: upper, child: fore, xyz: [0.0, 0.0, 0.3], axis: [0.0, 1.0, 0.0] }
        frame tool { link: fore, xyz: [0.0, 0.0, 0.25] }
    }

    crate::cog_mechanism! {
        /// The paper's Fig. 4(b) four-bar, driven at D and closed at run time at C.
        pub struct FourBar;
        /// Gravity in m/s², along −y.
        param g = 9.81;
        gravity: [0.0, -g];
        link crank   { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
        link coupler { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
        link rocker  { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
        joint A: revolute { parent: ground, child: crank, at: [0.0, 0.0] }
        joint B: revolute { parent: crank, child: coupler, at: [0.20, 0.0] }
        joint D: revolute { parent: ground, child: rocker, at: [0.20, 0.0], active }
        loop C: revolute { parent: coupler, child: rocker, at: [0.20, 0.0], child_at: [0.20, 0.0] }
    }
}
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
