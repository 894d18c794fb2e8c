//! Runtime support of [cogdyn](https://docs.rs/cogdyn): the [`Mechanism`] trait that every
//! generated mechanism implements, the [`DynamicsError`] type, the stack-only SPD solver
//! [`solve_spd`], time integrators ([`integrate`]) and applied-force helpers ([`forces`]).
//! Floating-base mechanisms (a free-flying base with Pinocchio's free-flyer conventions,
//! `q = [p, quat, θ]`, `v = [v_lin, ω, θ̇]`) have their own trait [`FloatingMechanism`], the
//! Lie-group maps `q ⊕ v` / `q₁ ⊖ q₀`, integrators on the manifold and rigid contacts by a KKT
//! solve in [`floating`].
//!
//! A mechanism with joint coordinates `θ ∈ Rᴺ` obeys
//!
//! ```text
//! H(θ) θ̈ + B(θ, θ̇) = τ,      H = Gᵀ M G,      B = Gᵀ (M Ġ θ̇ + b)   (gravity included in b)
//! ```
//!
//! where `G` stacks the COG Jacobians of all links. Forward dynamics solves
//! `θ̈ = H⁻¹ (τ − B)` by Cholesky, never by forming an inverse.
//!
//! The crate is `#![no_std]` and allocation-free: every vector and matrix is a fixed-size
//! nalgebra [`SVector`](nalgebra::SVector)/[`SMatrix`](nalgebra::SMatrix) on the
//! stack. The `std` feature (on by default) only
//! forwards `nalgebra/std`; without it nalgebra uses `libm`.
//!
//! # Example
//!
//! A hand-written point-mass pendulum (angle `θ` from the horizontal `x` axis, gravity along
//! `−y`), simulated with the adaptive Dormand–Prince integrator:
//!
//! ```
//! use cogdyn_runtime::integrate::{Dopri5Options, State, dopri5};
//! use cogdyn_runtime::{DynamicsError, Mechanism, solve_spd};
//! use nalgebra::{Matrix1, SMatrix, SVector, Vector1};
//!
//! /// Point mass `m` on a massless rod of length `l`.
//! struct Pendulum { m: f64, l: f64, g: f64 }
//!
//! impl Mechanism<f64, 1> for Pendulum {
//!     const JOINT_NAMES: [&'static str; 1] = ["theta"];
//!     fn mass_matrix(&self, _q: &SVector<f64, 1>) -> SMatrix<f64, 1, 1> {
//!         Matrix1::new(self.m * self.l * self.l)                  // H = m l²
//!     }
//!     fn bias(&self, q: &SVector<f64, 1>, _qd: &SVector<f64, 1>) -> SVector<f64, 1> {
//!         self.gravity_torques(q)                                 // no velocity terms
//!     }
//!     fn gravity_torques(&self, q: &SVector<f64, 1>) -> SVector<f64, 1> {
//!         Vector1::new(self.m * self.g * self.l * q[0].cos())     // ∂V/∂θ
//!     }
//!     fn inverse_dynamics(
//!         &self, q: &SVector<f64, 1>, qd: &SVector<f64, 1>, qdd: &SVector<f64, 1>,
//!     ) -> SVector<f64, 1> {
//!         self.mass_matrix(q) * qdd + self.bias(q, qd)
//!     }
//!     fn forward_dynamics(
//!         &self, q: &SVector<f64, 1>, qd: &SVector<f64, 1>, tau: &SVector<f64, 1>,
//!     ) -> Result<SVector<f64, 1>, DynamicsError> {
//!         solve_spd(&self.mass_matrix(q), &(tau - self.bias(q, qd)))
//!     }
//!     fn kinetic_energy(&self, q: &SVector<f64, 1>, qd: &SVector<f64, 1>) -> f64 {
//!         0.5 * qd.dot(&(self.mass_matrix(q) * qd))
//!     }
//!     fn potential_energy(&self, q: &SVector<f64, 1>) -> f64 {
//!         self.m * self.g * self.l * q[0].sin()                   // V = m g l sin θ
//!     }
//! }
//!
//! let pendulum = Pendulum { m: 1.0, l: 0.5, g: 9.81 };
//! let start = State::new(0.0, Vector1::new(0.0), Vector1::new(0.0));
//! let free = |_t: f64, _q: &SVector<f64, 1>, _qd: &SVector<f64, 1>| SVector::zeros();
//! let options = Dopri5Options { rtol: 1e-10, atol: 1e-10, ..Dopri5Options::default() };
//! let (end, stats) = dopri5(&pendulum, free, start, 2.0, &options)?;
//! assert_eq!(end.t, 2.0);
//! // Released from the horizontal, it swings down and back: energy is conserved.
//! let drift = pendulum.energy(&end.q, &end.qd) - pendulum.energy(&start.q, &start.qd);
//! assert!(drift.abs() < 1e-8, "drift {drift}");
//! assert!(stats.accepted > 0);
//! # Ok::<(), DynamicsError>(())
//! ```
#![no_std]
#![warn(missing_docs)]

#[cfg(any(test, feature = "std"))]
extern crate std;

pub mod closed;
mod error;
pub mod floating;
pub mod forces;
pub mod inertial;
pub mod integrate;
mod mechanism;
mod solve;

#[cfg(test)]
mod test_models;

pub use error::DynamicsError;
pub use floating::FloatingMechanism;
pub use mechanism::{Mechanism, check_finite};
pub use solve::{solve_spd, solve_spd_tree};

/// The traits whose methods every generated type has: `use cogdyn::prelude::*;`.
///
/// [`Mechanism`] (every fixed-base mechanism, and closed ones in their independent
/// coordinates), [`ClosedMechanism`](crate::closed::ClosedMechanism) (the closed-loop API:
/// `solve`, `mass_matrix_at`, `inverse_dynamics_at`, …) and [`FloatingMechanism`].
pub mod prelude {
    pub use crate::closed::{ClosedDerivatives, ClosedMechanism};
    pub use crate::{FloatingMechanism, Mechanism};
}

use nalgebra::RealField;

/// Scalar of the generated code: `f32`, `f64`, and any nalgebra [`RealField`] that is
/// [`Copy`] (for example forward-mode dual numbers).
///
/// Implemented for every `RealField + Copy` type; there is nothing to implement by hand.
pub trait Real: RealField + Copy {
    /// The literal `x` in this scalar type (`nalgebra::convert`; rounds for `f32`).
    ///
    /// Generated code writes every numeric constant as `T::lit(…)`.
    fn lit(x: f64) -> Self;
}

impl<T: RealField + Copy> Real for T {
    #[inline(always)]
    fn lit(x: f64) -> Self {
        nalgebra::convert(x)
    }
}

/// Scalar of the generated kernels (`τ`, `H`, `B`, Jacobians, poses, energies): every [`Real`]
/// type, and also SIMD lanes such as [`simd::F64x4`], which evaluate one kernel for several
/// states at once.
///
/// The kernels are straight-line arithmetic, so they need only what [`SimdRealField`] offers;
/// what compares or branches (solves, forward dynamics, loop closure, the [`Mechanism`] trait)
/// stays on [`Real`]. The methods are the ones generated code calls, under the names it
/// writes (`s1, c1 = q1.sin_cos()`), so that `cargo expand` output reads the same for every
/// scalar. Implemented for every `SimdRealField + Copy` type; for a [`Real`] type each method
/// is the scalar one.
///
/// [`SimdRealField`]: nalgebra::SimdRealField
pub trait SimdReal: nalgebra::SimdRealField + Copy {
    /// The literal `x` in every lane.
    fn lit(x: f64) -> Self;
    /// `(sin x, cos x)`.
    fn sin_cos(self) -> (Self, Self);
    /// `sin x`.
    fn sin(self) -> Self;
    /// `cos x`.
    fn cos(self) -> Self;
    /// `√x`.
    fn sqrt(self) -> Self;
    /// `atan2(self, x)`: the angle of `(x, self)`.
    fn atan2(self, x: Self) -> Self;
    /// `selfⁿ`.
    fn powi(self, n: i32) -> Self;
    /// `1/self`, or 0 where `self` is 0 (lane by lane): the inverse mass of a link whose
    /// inertial parameters are a runtime field, so that a massless link (`m = 0`, `m·c = 0`)
    /// has its COG at its origin instead of `0/0`.
    fn recip_or_zero(self) -> Self;
}

impl<T: nalgebra::SimdRealField + Copy> SimdReal for T {
    #[inline(always)]
    fn lit(x: f64) -> Self {
        nalgebra::convert(x)
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        self.simd_sin_cos()
    }
    #[inline(always)]
    fn sin(self) -> Self {
        self.simd_sin()
    }
    #[inline(always)]
    fn cos(self) -> Self {
        self.simd_cos()
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        self.simd_sqrt()
    }
    #[inline(always)]
    fn atan2(self, x: Self) -> Self {
        self.simd_atan2(x)
    }
    #[inline(always)]
    fn powi(self, n: i32) -> Self {
        self.simd_powi(n)
    }
    #[inline(always)]
    fn recip_or_zero(self) -> Self {
        let zero = Self::zero();
        // `select` keeps the left operand where the condition holds.
        (Self::one() / self).select(self.simd_ne(zero), zero)
    }
}

/// SIMD lane types for batch evaluation of the generated kernels (`std` only): simba's
/// `wide`-backed vectors, e.g. `Panda::<F64x4>::default().inverse_dynamics(&q, &qd, &qdd)` with
/// `SVector<F64x4, 7>` arguments computes four states' torques in one call. Build lanes with
/// `F64x4::from([a, b, c, d])` and read them with `.0.to_array()`, or per lane with
/// [`SimdValue::extract`](nalgebra::SimdValue::extract).
#[cfg(feature = "std")]
pub mod simd {
    pub use simba::simd::{WideF32x4 as F32x4, WideF32x8 as F32x8, WideF64x4 as F64x4};
}
