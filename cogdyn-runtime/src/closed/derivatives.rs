//! Derivatives of closed-loop dynamics in the independent coordinates: the chain rule through the
//! loop constraints, written once for every generated closed mechanism.
//!
//! # The chain rule
//! Tree coordinates `θ` (`N`), loop rows `Φ(θ) = 0` (`L`), independent coordinates `θa` (`D`),
//! `Φ_θ = [Φa Φp]`. On the loop manifold
//!
//! ```text
//! θ̇ = E θ̇a,   θ̈ = E θ̈a + γ,   Φ_θ E = 0,   Φ_θ γ = −b(θ, θ̇),   E_a = 1,  γ_a = 0,
//! Q(θa, θ̇a, θ̈a) = Eᵀ τ_tree(θ, θ̇, θ̈)                 (the generalized forces on θa),
//! ```
//!
//! with `b(θ, v) = (d/dt Φ_θ) v = Φ''(v, v)`, the second derivative of `Φ` contracted twice with
//! `v` (`LoopKernels::loop_bias`). Moving along the manifold in direction `k` moves `θ` by
//! `u = E e_k`; with `δ` that derivative,
//!
//! ```text
//! Φp (δE_j)_p = −Φ''(u, E_j),                               (δE)_a = 0,
//! δθ̇ = δE θ̇a,
//! Φp (δγ)_p = −(Φ''(u, γ) + (∂b/∂θ) u + 2 Φ''(θ̇, δθ̇)),       (δγ)_a = 0,
//! δθ̈ = δE θ̈a + δγ,
//! ∂Q/∂θa_k = δEᵀ τ_tree + Eᵀ (∂τ/∂θ · u + ∂τ/∂θ̇ · δθ̇ + H_tree δθ̈),
//! ∂Q/∂θ̇a_k = Eᵀ (∂τ/∂θ̇ · E_k + H_tree ∂γ/∂θ̇a_k),   Φp (∂γ/∂θ̇a_k)_p = −2 Φ''(θ̇, E_k),
//! ```
//!
//! and `∂Q/∂θ̈a = Eᵀ H_tree E`, the closed mass matrix. The bilinear form comes from the loop bias
//! by polarization, `Φ''(u, w) = ¼ (b(θ, u + w) − b(θ, u − w))` (exact: `b` is quadratic in its
//! velocity), and `∂b/∂θ` (third derivatives of `Φ`) and `∂τ/∂θ`, `∂τ/∂θ̇` are generated
//! ([`DerivativeKernels`]).
//!
//! Actuator torques `τ` act on `θa` as `Sᵀ τ` with `S` the actuated rows of `E`, so `δS` is the
//! actuated rows of `δE`. Inverse dynamics distributes `Q` as `τ = W⁻¹ S λ`, `G λ = Q`,
//! `G = Sᵀ W⁻¹ S` (the unique torques when `A = D`, else the weighted minimum-norm ones):
//!
//! ```text
//! δτ = W⁻¹ δS λ + W⁻¹ S G⁻¹ (δQ − δSᵀ τ − Sᵀ W⁻¹ δS λ).
//! ```
//!
//! # The Coriolis matrix
//! `θa` are coordinates of the closed mechanism, so its Coriolis matrix in the Christoffel form
//! is `½ ∂B/∂θ̇a = ½ ∂Q/∂θ̇a` (`B` the closed bias; `Q` depends on `θ̇a` only through it):
//!
//! ```text
//! C_a = Eᵀ C_tree E + Eᵀ H_tree Ė,   C_tree = ½ ∂τ_tree/∂θ̇,   Φp (Ė e_k)_p = −Φ''(θ̇, E_k),
//! ```
//!
//! with `Ė = d/dt E` along the motion (so `Ė θ̇a = γ`). Then `C_a θ̇a = Eᵀ (C_tree θ̇ + H_tree γ)`,
//! the velocity part of `B`, and `Ḣ_a − 2 C_a = Ėᵀ H_tree E − Eᵀ H_tree Ė + Eᵀ (Ḣ_tree − 2 C_tree) E`
//! is skew-symmetric.
//!
//! Forward dynamics `θ̈a = H⁻¹ (Sᵀ τ − B)` satisfies `Q(θa, θ̇a, θ̈a) = Sᵀ τ`, so
//! `∂θ̈a/∂θa_k = H⁻¹ (δSᵀ τ − ∂Q/∂θa_k)` and `∂θ̈a/∂θ̇a = −H⁻¹ ∂Q/∂θ̇a`, both at that `θ̈a`
//! (`∂θ̈a/∂τ = H⁻¹ Sᵀ`).

use nalgebra::{SMatrix, SVector};

use super::mechanism::actuated_rows;
use super::{ClosedMechanism, acceleration_bias, solve_lu, winv_times};
use crate::solve::Ldlt;
use crate::{DynamicsError, Real, check_finite};

/// The generated kernels the closed-loop derivatives need besides [`ClosedMechanism`]'s:
/// implemented by `cog_mechanism!` for every implicitly closed mechanism built with
/// derivatives (the default; `#[cogdyn(derivatives = false)]` leaves them out).
pub trait DerivativeKernels<T: Real, const N: usize, const L: usize> {
    /// `(∂τ_tree/∂θ, ∂τ_tree/∂θ̇)` of the cut tree at `(θ, θ̇, θ̈)` (`∂τ/∂θ̈` is `H_tree`).
    #[allow(clippy::type_complexity)]
    fn tree_inverse_dynamics_derivatives(
        &self,
        q: &SVector<T, N>,
        qd: &SVector<T, N>,
        qdd: &SVector<T, N>,
    ) -> (SMatrix<T, N, N>, SMatrix<T, N, N>);
    /// `∂b/∂θ` of the loop bias `b(θ, θ̇) = (d/dt Φ_θ) θ̇`, at fixed `θ̇`.
    fn loop_bias_derivative(&self, q: &SVector<T, N>, qd: &SVector<T, N>) -> SMatrix<T, L, N>;
}

/// `∂Q/∂θa`, `∂Q/∂θ̇a` and what the actuator derivatives reuse.
struct Parts<T, const N: usize, const D: usize> {
    e: SMatrix<T, N, D>,
    /// `Q = Eᵀ τ_tree`.
    q: SVector<T, D>,
    /// `δ_k E` per independent coordinate `k`.
    de: [SMatrix<T, N, D>; D],
    dq: SMatrix<T, D, D>,
    dqd: SMatrix<T, D, D>,
}

/// The derivatives of closed-loop dynamics in the independent coordinates `θa`, at a closed
/// configuration `q` (from `solve`), as the trees' `inverse_dynamics_derivatives` and
/// `forward_dynamics_derivatives` are in theirs. Provided for every generated closed mechanism
/// with [`DerivativeKernels`]; the [module](self) docs give the chain rule.
///
/// Exact up to rounding (no finite differences): checked in `tests/closed_derivatives.rs`
/// against finite differences along the loop manifold and against the symbolic derivatives of
/// the same mechanism closed in closed form (`follows`).
pub trait ClosedDerivatives<T: Real, const N: usize, const D: usize, const L: usize, const A: usize>:
    ClosedMechanism<T, N, D, L, A> + DerivativeKernels<T, N, L>
{
    /// `(∂Q/∂θa, ∂Q/∂θ̇a)` of [`generalized_forces_at`](ClosedMechanism::generalized_forces_at)
    /// `Q(θa, θ̇a, θ̈a)` at a closed `q`, moving along the loop manifold (`∂Q/∂θ̈a` is
    /// [`mass_matrix_at`](ClosedMechanism::mass_matrix_at)).
    ///
    /// # Errors
    /// `SingularConstraint` when `Φp` is singular at `q`; `NonFinite` (`"q"`, `"qd"`, `"qdd"`)
    /// for a NaN/∞ input, and naming `"dq"` or `"dqd"` for a derivative that overflows.
    #[allow(clippy::type_complexity)]
    fn generalized_forces_derivatives_at(
        &self,
        q: &SVector<T, N>,
        qda: &SVector<T, D>,
        qdda: &SVector<T, D>,
    ) -> Result<(SMatrix<T, D, D>, SMatrix<T, D, D>), DynamicsError> {
        check_finite("q", q)?;
        let e = self.velocity_map(q)?;
        let p = parts(self, q, e, &self.tree_mass_matrix(q), qda, qdda)?;
        Ok((p.dq, p.dqd))
    }

    /// `(∂τ/∂θa, ∂τ/∂θ̇a)` of the actuator torques of
    /// [`inverse_dynamics_at`](ClosedMechanism::inverse_dynamics_at) (the unique ones for as
    /// many actuators as degrees of freedom, else the weighted minimum-norm ones), at a closed
    /// `q`.
    ///
    /// # Errors
    /// As [`inverse_dynamics_at`](ClosedMechanism::inverse_dynamics_at) (`SingularActuation`
    /// with fewer actuators than degrees of freedom), and `NonFinite` naming `"dq"` or `"dqd"`.
    #[allow(clippy::type_complexity)]
    fn inverse_dynamics_derivatives_at(
        &self,
        q: &SVector<T, N>,
        qda: &SVector<T, D>,
        qdda: &SVector<T, D>,
    ) -> Result<(SMatrix<T, A, D>, SMatrix<T, A, D>), DynamicsError> {
        if A < D {
            return Err(DynamicsError::SingularActuation);
        }
        check_finite("q", q)?;
        let e = self.velocity_map(q)?;
        let p = parts(self, q, e, &self.tree_mass_matrix(q), qda, qdda)?;
        let s = actuated_rows::<T, N, D, A>(&p.e, &Self::ACTUATED);
        let w = self.actuator_weights();
        let winv_s = winv_times(&s, &w)?;
        let gram = s.transpose() * winv_s;
        let ldlt =
            Ldlt::factor(&gram, T::lit(1e-10)).map_err(|_| DynamicsError::SingularActuation)?;
        let lambda = ldlt.solve(&p.q);
        let tau = winv_s * lambda;
        let mut dtau = SMatrix::<T, A, D>::zeros();
        for k in 0..D {
            let ds = actuated_rows::<T, N, D, A>(&p.de[k], &Self::ACTUATED);
            let winv_ds_l = winv_times(&ds, &w)? * lambda;
            let rhs = p.dq.column(k) - ds.transpose() * tau - s.transpose() * winv_ds_l;
            dtau.set_column(k, &(winv_ds_l + winv_s * ldlt.solve(&rhs)));
        }
        let mut dtau_v = SMatrix::<T, A, D>::zeros();
        for k in 0..D {
            let col = p.dqd.column(k).into_owned();
            dtau_v.set_column(k, &(winv_s * ldlt.solve(&col)));
        }
        check_finite("dq", &dtau)?;
        check_finite("dqd", &dtau_v)?;
        Ok((dtau, dtau_v))
    }

    /// `(∂θ̈a/∂θa, ∂θ̈a/∂θ̇a, H⁻¹)` of
    /// [`forward_dynamics_at`](ClosedMechanism::forward_dynamics_at) at a closed `q` for actuator
    /// torques `tau` (`∂θ̈a/∂τ = H⁻¹ Sᵀ`, with `S` from
    /// [`actuator_map`](ClosedMechanism::actuator_map)); `H` is the closed mass matrix.
    ///
    /// # Errors
    /// As [`forward_dynamics_at`](ClosedMechanism::forward_dynamics_at), and `NonFinite`
    /// naming `"dqdd_dq"`, `"dqdd_dqd"` or `"minv"` for a result that overflows.
    #[allow(clippy::type_complexity)]
    fn forward_dynamics_derivatives_at(
        &self,
        q: &SVector<T, N>,
        qda: &SVector<T, D>,
        tau: &SVector<T, A>,
    ) -> Result<(SMatrix<T, D, D>, SMatrix<T, D, D>, SMatrix<T, D, D>), DynamicsError> {
        // `forward_dynamics_at`'s solve, with its `E`, `H_tree` and factorisation kept for the
        // derivatives and `H⁻¹`.
        check_finite("q", q)?;
        check_finite("qd", qda)?;
        check_finite("tau", tau)?;
        let e = self.velocity_map(q)?;
        let h_tree = self.tree_mass_matrix(q);
        let ldlt = Ldlt::factor(&(e.transpose() * h_tree * e), T::zero())
            .map_err(|pivot| DynamicsError::NotPositiveDefinite { pivot })?;
        let s = actuated_rows::<T, N, D, A>(&e, &Self::ACTUATED);
        let qd = e * qda;
        let gamma = acceleration_bias(self, &Self::PARTITION, q, &qd)?;
        let b = e.transpose() * self.tree_inverse_dynamics(q, &qd, &gamma);
        let qdda = ldlt.solve(&(s.transpose() * tau - b));
        check_finite("qdd", &qdda)?;
        let p = parts(self, q, e, &h_tree, qda, &qdda)?;
        let mut minv = SMatrix::<T, D, D>::zeros();
        for k in 0..D {
            let mut ek = SVector::<T, D>::zeros();
            ek[k] = T::one();
            minv.set_column(k, &ldlt.solve(&ek));
        }
        // Rounding leaves the two triangles a few ulps apart; `H⁻¹` is symmetric.
        let minv = (minv + minv.transpose()) * T::lit(0.5);
        let mut rhs = -p.dq;
        for k in 0..D {
            let ds = actuated_rows::<T, N, D, A>(&p.de[k], &Self::ACTUATED);
            let col = rhs.column(k) + ds.transpose() * tau;
            rhs.set_column(k, &col);
        }
        let (a, v) = (minv * rhs, -(minv * p.dqd));
        check_finite("dqdd_dq", &a)?;
        check_finite("dqdd_dqd", &v)?;
        check_finite("minv", &minv)?;
        Ok((a, v, minv))
    }
    /// The Coriolis matrix `C_a(θa, θ̇a)` of the closed mechanism in its independent
    /// coordinates, Christoffel form, at a closed `q`: `C_a θ̇a` is the velocity part of
    /// [`bias_at`](ClosedMechanism::bias_at) (`bias_at − gravity_torques_at`) and `Ḣ_a − 2 C_a`
    /// is skew-symmetric, `H_a` being [`mass_matrix_at`](ClosedMechanism::mass_matrix_at).
    /// `C_a = Eᵀ C_tree E + Eᵀ H_tree Ė` (see the [module](self) docs), with the cut tree's
    /// `C_tree = ½ ∂τ_tree/∂θ̇` from `tree_inverse_dynamics_derivatives`.
    ///
    /// # Errors
    /// `SingularConstraint` when `Φp` is singular at `q`; `NonFinite` (`"q"`, `"qd"`) for a
    /// NaN/∞ input, and naming `"coriolis"` for a result that overflows.
    fn coriolis_matrix_at(
        &self,
        q: &SVector<T, N>,
        qda: &SVector<T, D>,
    ) -> Result<SMatrix<T, D, D>, DynamicsError> {
        check_finite("q", q)?;
        check_finite("qd", qda)?;
        let part = Self::PARTITION;
        let e = self.velocity_map(q)?;
        let qd = e * qda;
        let (_, t_qd) = self.tree_inverse_dynamics_derivatives(q, &qd, &SVector::zeros());
        let h = self.tree_mass_matrix(q);
        let jac = self.loop_jacobian(q);
        let phi_p = SMatrix::<T, L, L>::from_fn(|r, c| jac[(r, part.dependent[c])]);
        let quarter = T::lit(0.25);
        let half = T::lit(0.5);
        let mut c = SMatrix::<T, D, D>::zeros();
        for k in 0..D {
            let ek = e.column(k).into_owned();
            // Φ''(θ̇, E_k) by polarization of the loop bias.
            let phi2 = (self.loop_bias(q, &(qd + ek)) - self.loop_bias(q, &(qd - ek))) * quarter;
            let x = solve_lu(&phi_p, &(-phi2)).ok_or(DynamicsError::SingularConstraint)?;
            let mut edot_k = SVector::<T, N>::zeros();
            for (r, &i) in part.dependent.iter().enumerate() {
                edot_k[i] = x[r];
            }
            c.set_column(k, &(e.transpose() * (t_qd * ek * half + h * edot_k)));
        }
        check_finite("coriolis", &c)?;
        Ok(c)
    }
}

impl<M, T: Real, const N: usize, const D: usize, const L: usize, const A: usize>
    ClosedDerivatives<T, N, D, L, A> for M
where
    M: ClosedMechanism<T, N, D, L, A> + DerivativeKernels<T, N, L>,
{
}

/// The chain rule of the [module](self) docs: `E` (given, computed at the closed `q`), every
/// `δ_k E`, `Q`, `∂Q/∂θa` and `∂Q/∂θ̇a`; `h` is `H_tree(q)`.
fn parts<M, T, const N: usize, const D: usize, const L: usize, const A: usize>(
    m: &M,
    q: &SVector<T, N>,
    e: SMatrix<T, N, D>,
    h: &SMatrix<T, N, N>,
    qda: &SVector<T, D>,
    qdda: &SVector<T, D>,
) -> Result<Parts<T, N, D>, DynamicsError>
where
    T: Real,
    M: ClosedMechanism<T, N, D, L, A> + DerivativeKernels<T, N, L> + ?Sized,
{
    check_finite("qd", qda)?;
    check_finite("qdd", qdda)?;
    let part = M::PARTITION;
    let qd = e * qda;
    let gamma = acceleration_bias(m, &part, q, &qd)?;
    let qdd = e * qdda + gamma;
    let tau = m.tree_inverse_dynamics(q, &qd, &qdd);
    let (t_q, t_qd) = m.tree_inverse_dynamics_derivatives(q, &qd, &qdd);
    let db = m.loop_bias_derivative(q, &qd);
    let jac = m.loop_jacobian(q);
    let phi_p = SMatrix::<T, L, L>::from_fn(|r, c| jac[(r, part.dependent[c])]);
    let quarter = T::lit(0.25);
    // Φ''(u, w) by polarization of the loop bias.
    let phi2 = |u: &SVector<T, N>, w: &SVector<T, N>| {
        (m.loop_bias(q, &(u + w)) - m.loop_bias(q, &(u - w))) * quarter
    };
    // The N-vector with dependent entries `Φp⁻¹ r` and zero independent ones.
    let lift = |r: &SVector<T, L>| -> Result<SVector<T, N>, DynamicsError> {
        let x = solve_lu(&phi_p, r).ok_or(DynamicsError::SingularConstraint)?;
        let mut out = SVector::<T, N>::zeros();
        for (k, &i) in part.dependent.iter().enumerate() {
            out[i] = x[k];
        }
        Ok(out)
    };
    let two = T::lit(2.0);
    let mut de = [SMatrix::<T, N, D>::zeros(); D];
    let (mut dq, mut dqd) = (SMatrix::<T, D, D>::zeros(), SMatrix::<T, D, D>::zeros());
    for (k, de_k) in de.iter_mut().enumerate() {
        let u = e.column(k).into_owned();
        for j in 0..D {
            let ej = e.column(j).into_owned();
            de_k.set_column(j, &lift(&(-phi2(&u, &ej)))?);
        }
        let dqd_k = *de_k * qda;
        let rhs = phi2(&u, &gamma) + db * u + phi2(&qd, &dqd_k) * two;
        let dgamma = lift(&(-rhs))?;
        let dqdd_k = *de_k * qdda + dgamma;
        let col = de_k.transpose() * tau + e.transpose() * (t_q * u + t_qd * dqd_k + h * dqdd_k);
        dq.set_column(k, &col);
        let dgamma_v = lift(&(-(phi2(&qd, &u) * two)))?;
        dqd.set_column(k, &(e.transpose() * (t_qd * u + h * dgamma_v)));
    }
    check_finite("dq", &dq)?;
    check_finite("dqd", &dqd)?;
    Ok(Parts {
        e,
        q: e.transpose() * tau,
        de,
        dq,
        dqd,
    })
}
