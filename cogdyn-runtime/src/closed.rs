//! Closed loops solved at run time: the numeric part of the implicit closure.
//!
//! A closed-loop mechanism is cut into a tree with coordinates `θ ∈ Rᴺ`, split into `D`
//! independent coordinates `θa` and `L = N − D` dependent ones `θp`; the loop-closing joints give
//! `Φ(θ) = 0 ∈ Rᴸ`. Everything symbolic (`Φ`, `Φ_θ`, `(d/dt Φ_θ) θ̇` and the tree's dynamics) is
//! generated at compile time; what is left for run time is small and lives here:
//!
//! - position: Newton on `Φ(θa, θp) = 0` for `θp`, warm-started (which keeps the assembly mode),
//!   with a bounded number of iterations and step halving ([`assemble`]);
//! - velocity: `θ̇p = W θ̇a`, `W = −Φp⁻¹ Φa`, collected in `θ̇ = E θ̇a` ([`velocity_map`]);
//! - acceleration: `θ̈ = E θ̈a + γ`, `γp = −Φp⁻¹ (d/dt Φ_θ) θ̇` ([`acceleration_bias`]);
//! - redundant actuation: the weighted minimum-norm actuator torques ([`distribute`]) and the
//!   null space that moves nothing ([`null_space_projector`]).
//!
//! With `E` and `γ`, the closed mechanism's dynamics are the tree's, projected by virtual work:
//! `τa = Eᵀ τ_tree(θ, E θ̇a, E θ̈a + γ)`, `H = Eᵀ H_tree E`, `B = Eᵀ (H_tree γ + B_tree)`.
//!
//! [`ClosedMechanism`] puts these together once: the generated closed types implement its
//! required items (their kernels, constants and fields) and get every closed-loop method from it.
//! The types hold no hidden state; [`Tracking`] is the caller's warm start for a simulation.
//!
//! # Applied forces in a simulation
//! Forces enter a closed-loop simulation in two ways, both on the assembled state of every tree
//! joint:
//!
//! - [`Element`](crate::forces::Element)s (springs, friction, `ForceFn` closures of `(θ, θ̇)`)
//!   through [`Tracking::with_forces`], on the tree coordinates, part of the dynamics (inverse
//!   dynamics and energies include them);
//! - the integrator's control closure through [`Tracking::control`], which receives each
//!   stage's [`JointState`]: the time `t`, `θa`, `θ̇a`, every tree joint's `θ` and
//!   `θ̇ = E θ̇a`, and `E` for the Jacobians `J E` of points and frames. It returns the
//!   generalized force on `θa` (`JointState::independent_force` maps a tree force `Q` to `Eᵀ Q`),
//!   or an error that ends the integration. The stage's loops are closed and `E` factorised
//!   once, for the closure and for forward dynamics: the tracker reuses its last solve at the
//!   same `θa`.
//!
//! Everything is fixed-size and on the stack; nothing panics for finite inputs.

use nalgebra::{SMatrix, SVector};

use crate::{DynamicsError, Real};

mod derivatives;
mod mechanism;
pub use derivatives::{ClosedDerivatives, DerivativeKernels};
pub use mechanism::{ClosedMechanism, JointState, Tracking, TreeKernels, Via};

/// The generated loop kernels of a tree with `N` coordinates and `L` loop-constraint rows.
pub trait LoopKernels<T: Real, const N: usize, const L: usize> {
    /// `Φ(θ)`: zero when every loop is closed.
    fn loop_residual(&self, q: &SVector<T, N>) -> SVector<T, L>;
    /// `Φ_θ = ∂Φ/∂θ`.
    fn loop_jacobian(&self, q: &SVector<T, N>) -> SMatrix<T, L, N>;
    /// `(d/dt Φ_θ) θ̇`, the velocity-product term of `Φ̈ = Φ_θ θ̈ + (d/dt Φ_θ) θ̇`.
    fn loop_bias(&self, q: &SVector<T, N>, qd: &SVector<T, N>) -> SVector<T, L>;
    /// At a root `q` of `Φ`: `Some(row)` when a loop joint is closed turned over, `row` being a
    /// row of that loop (`LOOP_ROWS[row]` names it); `None` at a correct assembly.
    ///
    /// A spatial slide's or weld's twist rows also vanish with the child's joint frame turned
    /// over, rotated by half a turn about one of its axes (a revolute closure's axis sign is
    /// not part of its definition, so both of its roots are assemblies). Newton's
    /// method started far from the assembly can land there; [`assemble`] rejects such a root
    /// with [`DynamicsError::LoopFlipped`]. The default, for mechanisms whose loops cannot
    /// close turned over (planar loops, revolute and spherical closures), is `None`.
    fn loop_flipped(&self, q: &SVector<T, N>) -> Option<usize> {
        let _ = q;
        None
    }
    /// At a root `q` of `Φ`: `Some((row, |Φ_row|))` for the first row the macro dropped as
    /// redundant (an over-constrained linkage's rows that depend on the others where the loops
    /// close; `REDUNDANT_LOOP_ROWS[row]` names it) whose value exceeds `bound`: the root is on
    /// another branch, where that row is not implied by the kept ones. [`assemble`] rejects
    /// such a root with [`DynamicsError::RedundantRowNotClosed`]. The default, for mechanisms
    /// without redundant rows, is `None`.
    fn loop_redundant(&self, q: &SVector<T, N>, bound: T) -> Option<(usize, T)> {
        let _ = (q, bound);
        None
    }
}

/// Which tree coordinates are independent (`D`) and which are dependent (`L = N − D`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Partition<const D: usize, const L: usize> {
    /// Indices of `θa` in `θ`.
    pub independent: [usize; D],
    /// Indices of `θp` in `θ`.
    pub dependent: [usize; L],
}

/// Options of the position solve.
///
/// # Convergence
/// [`assemble`] accepts an iterate `θ` when
///
/// - `max |Φ_k(θ)| ≤ tolerance`, or
/// - `max |Φ_k(θ)| ≤ 64 ε (1 + max |θ_i|)` (the rounding level of evaluating `Φ` at `θ`, with
///   `ε` the machine epsilon of `T`) and Newton's method can make no further progress: no
///   step along the Newton direction (full or halved, 8 tries) reduces `max |Φ_k|`, or the
///   iteration budget is used up.
///
/// The second rule makes a tolerance set below rounding (say `1e-20` in `f64`) converge to
/// the best configuration that the arithmetic can represent instead of failing; it never
/// accepts a residual above the rounding level, so it cannot accept a configuration that is
/// not closed. The reached `max |Φ_k|` is [`Assembly::residual`], or the `residual` of
/// [`DynamicsError::LoopNotClosed`] on failure.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoopOptions<T> {
    /// Converged when `max |Φ_k| ≤ tolerance` (metres or radians); see the type's
    /// documentation for a tolerance below rounding.
    pub tolerance: T,
    /// Newton iterations before [`DynamicsError::LoopNotClosed`].
    pub max_iterations: usize,
    /// Largest change of any independent coordinate (radians or metres) per continuation step
    /// of [`ClosedMechanism::solve`], which walks from the `assembly_mode` to the requested
    /// `θa` so that it stays in that mode.
    pub continuation_step: T,
}

impl<T: Real> Default for LoopOptions<T> {
    /// `64 ε` (1.4e-14 in `f64`, 7.6e-6 in `f32`; metres or radians: a few ulps of
    /// link-sized numbers), 50 iterations, continuation steps of 0.1 (rad or m).
    fn default() -> Self {
        LoopOptions {
            tolerance: T::default_epsilon() * T::lit(64.0),
            max_iterations: 50,
            continuation_step: T::lit(0.1),
        }
    }
}

/// A closed configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Assembly<T: Real, const N: usize> {
    /// The full tree coordinates, loops closed.
    pub q: SVector<T, N>,
    /// Newton iterations used (0 when the guess was already closed).
    pub iterations: usize,
    /// `max |Φ_k|` at `q`.
    pub residual: T,
}

fn max_abs<T: Real, const L: usize>(v: &SVector<T, L>) -> T {
    let mut m = T::zero();
    for &x in v.iter() {
        // A NaN or ∞ must not hide behind a comparison: report it as the maximum.
        if !x.is_finite() {
            return x.abs();
        }
        if x.abs() > m {
            m = x.abs();
        }
    }
    m
}

/// The index of the largest `|v_k|` (the first non-finite entry, if any).
fn argmax_abs<T: Real, const L: usize>(v: &SVector<T, L>) -> usize {
    let mut best = 0;
    for (k, &x) in v.iter().enumerate() {
        if !x.is_finite() {
            return k;
        }
        if x.abs() > v[best].abs() {
            best = k;
        }
    }
    best
}

/// Solves `A x = b` by Gaussian elimination with partial pivoting; `None` when a pivot is
/// below `1e-10 · max |A|` (numerically singular) or not finite.
pub fn solve_lu<T: Real, const L: usize>(
    a: &SMatrix<T, L, L>,
    b: &SVector<T, L>,
) -> Option<SVector<T, L>> {
    let (mut a, mut b) = (*a, *b);
    let scale = a
        .iter()
        .fold(T::zero(), |m, &x| if x.abs() > m { x.abs() } else { m });
    if !(scale > T::zero() && scale.is_finite()) {
        return None;
    }
    let threshold = scale * T::lit(1e-10);
    for col in 0..L {
        let mut piv = col;
        for r in (col + 1)..L {
            if a[(r, col)].abs() > a[(piv, col)].abs() {
                piv = r;
            }
        }
        let pivot = a[(piv, col)].abs();
        if !pivot.is_finite() || pivot <= threshold {
            return None;
        }
        if piv != col {
            a.swap_rows(piv, col);
            b.swap_rows(piv, col);
        }
        for r in (col + 1)..L {
            let f = a[(r, col)] / a[(col, col)];
            for c in col..L {
                let v = a[(col, c)];
                a[(r, c)] -= f * v;
            }
            let v = b[col];
            b[r] -= f * v;
        }
    }
    for r in (0..L).rev() {
        let mut s = b[r];
        for c in (r + 1)..L {
            s -= a[(r, c)] * b[c];
        }
        b[r] = s / a[(r, r)];
    }
    Some(b)
}

/// The columns of `Φ_θ` of the given coordinates.
fn columns<T: Real, const N: usize, const L: usize, const K: usize>(
    phi_q: &SMatrix<T, L, N>,
    idx: &[usize; K],
) -> SMatrix<T, L, K> {
    SMatrix::from_fn(|r, c| phi_q[(r, idx[c])])
}

/// Closes the loops for the independent coordinates `qa`, starting from `guess` (whose
/// dependent entries select the assembly mode; pass the previous solution to keep it).
///
/// Newton's method on `Φ(θa, θp) = 0` for `θp`; a step that does not reduce `max |Φ|` is halved
/// (up to 8 times) so that a poor guess does not jump to the other assembly mode.
///
/// # Errors
/// [`DynamicsError::NonFinite`] for a non-finite input, [`DynamicsError::SingularConstraint`] when
/// `Φp` is singular at an iterate, [`DynamicsError::LoopNotClosed`] when no closed configuration
/// is reached within `max_iterations` (e.g. `qa` outside the workspace),
/// [`DynamicsError::LoopFlipped`] when the root reached closes a loop joint turned over
/// ([`LoopKernels::loop_flipped`]).
pub fn assemble<T, K, const N: usize, const D: usize, const L: usize>(
    kernels: &K,
    part: &Partition<D, L>,
    qa: &SVector<T, D>,
    guess: &SVector<T, N>,
    opts: &LoopOptions<T>,
) -> Result<Assembly<T, N>, DynamicsError>
where
    T: Real,
    K: LoopKernels<T, N, L> + ?Sized,
{
    crate::check_finite("q", qa)?;
    crate::check_finite("guess", guess)?;
    let mut q = *guess;
    for (k, &i) in part.independent.iter().enumerate() {
        q[i] = qa[k];
    }
    let mut r = kernels.loop_residual(&q);
    let mut err = max_abs(&r);
    // The rows dropped as redundant are implied by the kept ones to first order where they
    // were dropped: they must vanish to about `√tolerance` (not `tolerance`: near a singular
    // configuration the implied row closes less exactly); off the branch they are of the order
    // of the links.
    let bound = opts.tolerance.sqrt().max(opts.tolerance * T::lit(100.0));
    let done = |q: SVector<T, N>, iterations: usize, residual: T| {
        if let Some(row) = kernels.loop_flipped(&q) {
            return Err(DynamicsError::LoopFlipped { row });
        }
        if let Some((row, value)) = kernels.loop_redundant(&q, bound) {
            return Err(DynamicsError::RedundantRowNotClosed {
                row,
                residual: nalgebra::try_convert::<T, f64>(value).unwrap_or(f64::NAN),
            });
        }
        Ok(Assembly {
            q,
            iterations,
            residual,
        })
    };
    let failed = |iterations: usize, residual: T, r: &SVector<T, L>| {
        Err(DynamicsError::LoopNotClosed {
            iterations,
            // Every `Real` embeds f64 (`SupersetOf<f64>`); NaN if a scalar type cannot say.
            residual: nalgebra::try_convert::<T, f64>(residual).unwrap_or(f64::NAN),
            row: argmax_abs(r),
        })
    };
    for it in 0..opts.max_iterations {
        if err <= opts.tolerance {
            return done(q, it, err);
        }
        if !err.is_finite() {
            return failed(it, err, &r);
        }
        let phi_p = columns(&kernels.loop_jacobian(&q), &part.dependent);
        let step = solve_lu(&phi_p, &(-r)).ok_or(DynamicsError::SingularConstraint)?;
        let mut lambda = T::one();
        let mut accepted = false;
        for _ in 0..8 {
            let mut trial = q;
            for (k, &i) in part.dependent.iter().enumerate() {
                trial[i] += lambda * step[k];
            }
            let r_trial = kernels.loop_residual(&trial);
            let e_trial = max_abs(&r_trial);
            if e_trial < err {
                (q, r, err) = (trial, r_trial, e_trial);
                accepted = true;
                break;
            }
            lambda *= T::lit(0.5);
        }
        if !accepted {
            // No descent along the Newton direction: either |Φ| is at the rounding level (a
            // root, as well as the arithmetic can tell) or a minimum of |Φ| that is not a root.
            return if err <= rounding_level(&q) {
                done(q, it + 1, err)
            } else {
                failed(it + 1, err, &r)
            };
        }
    }
    if err <= opts.tolerance || err <= rounding_level(&q) {
        return done(q, opts.max_iterations, err);
    }
    failed(opts.max_iterations, err, &r)
}

/// `64 ε (1 + max |θ_i|)`: the residual below which `Φ(θ)` is rounding noise (see
/// [`LoopOptions`]).
fn rounding_level<T: Real, const N: usize>(q: &SVector<T, N>) -> T {
    T::default_epsilon() * T::lit(64.0) * (T::one() + max_abs(q))
}

/// `E` with `θ̇ = E θ̇a`: identity rows for `θa`, `W = −Φp⁻¹ Φa` for `θp`.
///
/// # Errors
/// [`DynamicsError::SingularConstraint`] when `Φp` is singular at `q`.
pub fn velocity_map<T, K, const N: usize, const D: usize, const L: usize>(
    kernels: &K,
    part: &Partition<D, L>,
    q: &SVector<T, N>,
) -> Result<SMatrix<T, N, D>, DynamicsError>
where
    T: Real,
    K: LoopKernels<T, N, L> + ?Sized,
{
    let phi_q = kernels.loop_jacobian(q);
    let phi_p = columns(&phi_q, &part.dependent);
    let phi_a = columns(&phi_q, &part.independent);
    let mut e = SMatrix::<T, N, D>::zeros();
    for (k, &i) in part.independent.iter().enumerate() {
        e[(i, k)] = T::one();
    }
    for c in 0..D {
        let w = solve_lu(&phi_p, &(-phi_a.column(c).into_owned()))
            .ok_or(DynamicsError::SingularConstraint)?;
        for (k, &i) in part.dependent.iter().enumerate() {
            e[(i, c)] = w[k];
        }
    }
    Ok(e)
}

/// `γ` with `θ̈ = E θ̈a + γ`: zero for `θa`, `−Φp⁻¹ (d/dt Φ_θ) θ̇` for `θp` (`qd` is the full,
/// consistent `θ̇ = E θ̇a`).
///
/// # Errors
/// [`DynamicsError::SingularConstraint`] when `Φp` is singular at `q`.
pub fn acceleration_bias<T, K, const N: usize, const D: usize, const L: usize>(
    kernels: &K,
    part: &Partition<D, L>,
    q: &SVector<T, N>,
    qd: &SVector<T, N>,
) -> Result<SVector<T, N>, DynamicsError>
where
    T: Real,
    K: LoopKernels<T, N, L> + ?Sized,
{
    let phi_p = columns(&kernels.loop_jacobian(q), &part.dependent);
    let gp =
        solve_lu(&phi_p, &(-kernels.loop_bias(q, qd))).ok_or(DynamicsError::SingularConstraint)?;
    let mut gamma = SVector::<T, N>::zeros();
    for (k, &i) in part.dependent.iter().enumerate() {
        gamma[i] = gp[k];
    }
    Ok(gamma)
}

/// Weighted minimum-norm actuator torques for generalized forces `tau_indep` on `θa`.
///
/// The `A` actuators, with `S = ∂θ_act/∂θa` (`A × D`, the actuated rows of `E`), must satisfy
/// `Sᵀ τ_act = τa`. Among all solutions this returns the one minimising `τ_actᵀ W τ_act` for the
/// positive weights `w` (`W = diag(w)`):
/// `τ_act = W⁻¹ S (Sᵀ W⁻¹ S)⁻¹ τa`. With as many actuators as degrees of freedom and `S`
/// invertible, this is the unique `S⁻ᵀ τa`.
///
/// # Errors
/// [`DynamicsError::SingularActuation`] when `Sᵀ W⁻¹ S` is not positive definite to within
/// `1e-10` of its diagonal (the actuators cannot drive every independent direction here:
/// always with fewer actuators than degrees of freedom, `A < D`), or a weight is not positive;
/// [`DynamicsError::NonFinite`] (`"tau"`) when `tau_indep` or the result is not finite.
pub fn distribute<T: Real, const A: usize, const D: usize>(
    s: &SMatrix<T, A, D>,
    w: &SVector<T, A>,
    tau_indep: &SVector<T, D>,
) -> Result<SVector<T, A>, DynamicsError> {
    // Fewer actuators than degrees of freedom cannot produce a general motion: `Sᵀ W⁻¹ S` is
    // singular, and its last pivot would be rounding noise of either sign.
    if A < D {
        return Err(DynamicsError::SingularActuation);
    }
    let winv_s = winv_times(s, w)?;
    let gram = s.transpose() * winv_s;
    crate::check_finite("tau", tau_indep)?;
    // With a finite right-hand side, a failed solve (a pivot ≤ 0, or a y that overflows) means
    // the actuators cannot drive the mechanism here.
    // A pivot at the rounding level of its diagonal is a rank-deficient `S`, not a direction
    // the actuators can drive.
    let y = crate::solve::Ldlt::factor(&gram, T::lit(1e-10))
        .map_err(|_| DynamicsError::SingularActuation)?
        .solve(tau_indep);
    let tau = winv_s * y;
    crate::check_finite("tau", &tau)?;
    Ok(tau)
}

/// `W⁻¹ S` for diagonal positive weights.
pub(super) fn winv_times<T: Real, const A: usize, const D: usize>(
    s: &SMatrix<T, A, D>,
    w: &SVector<T, A>,
) -> Result<SMatrix<T, A, D>, DynamicsError> {
    let mut out = *s;
    for r in 0..A {
        if !(w[r] > T::zero() && w[r].is_finite()) {
            return Err(DynamicsError::SingularActuation);
        }
        for c in 0..D {
            out[(r, c)] /= w[r];
        }
    }
    Ok(out)
}

/// `P = 1 − W⁻¹ S (Sᵀ W⁻¹ S)⁻¹ Sᵀ`: for any preload `τ0`, the actuator torques `P τ0` produce no
/// generalized force (`Sᵀ P τ0 = 0`), so they load the structure without moving it. Add them
/// to [`distribute`]'s result to preload a redundantly actuated mechanism.
///
/// # Errors
/// As [`distribute`].
pub fn null_space_projector<T: Real, const A: usize, const D: usize>(
    s: &SMatrix<T, A, D>,
    w: &SVector<T, A>,
) -> Result<SMatrix<T, A, A>, DynamicsError> {
    if A < D {
        return Err(DynamicsError::SingularActuation);
    }
    let winv_s = winv_times(s, w)?;
    let gram = s.transpose() * winv_s;
    let factor = crate::solve::Ldlt::factor(&gram, T::lit(1e-10))
        .map_err(|_| DynamicsError::SingularActuation)?;
    let mut p = SMatrix::<T, A, A>::identity();
    for c in 0..A {
        // Column c of W⁻¹S (SᵀW⁻¹S)⁻¹ Sᵀ is W⁻¹S (SᵀW⁻¹S)⁻¹ (row c of S)ᵀ.
        let sc = s.row(c).transpose();
        let y = factor.solve(&sc);
        let col = winv_s * y;
        for r in 0..A {
            p[(r, c)] -= col[r];
        }
    }
    Ok(p)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, SMatrix, Vector1, Vector2, Vector3};

    /// A unit circle `x² + y² = 1` as a "loop" on coordinates (x, y) with x independent.
    struct Circle;
    impl LoopKernels<f64, 2, 1> for Circle {
        fn loop_residual(&self, q: &SVector<f64, 2>) -> SVector<f64, 1> {
            Vector1::new(q[0] * q[0] + q[1] * q[1] - 1.0)
        }
        fn loop_jacobian(&self, q: &SVector<f64, 2>) -> SMatrix<f64, 1, 2> {
            SMatrix::<f64, 1, 2>::new(2.0 * q[0], 2.0 * q[1])
        }
        fn loop_bias(&self, _q: &SVector<f64, 2>, qd: &SVector<f64, 2>) -> SVector<f64, 1> {
            Vector1::new(2.0 * qd[0] * qd[0] + 2.0 * qd[1] * qd[1])
        }
    }
    const PART: Partition<1, 1> = Partition {
        independent: [0],
        dependent: [1],
    };

    #[test]
    fn newton_keeps_the_assembly_mode_of_the_guess() {
        let opts = LoopOptions::default();
        let up = assemble(
            &Circle,
            &PART,
            &Vector1::new(0.6),
            &Vector2::new(0.0, 0.5),
            &opts,
        )
        .unwrap();
        assert!((up.q[1] - 0.8).abs() < 1e-12 && up.residual <= opts.tolerance);
        let down = assemble(
            &Circle,
            &PART,
            &Vector1::new(0.6),
            &Vector2::new(0.0, -0.5),
            &opts,
        )
        .unwrap();
        assert!((down.q[1] + 0.8).abs() < 1e-12);
        // Warm start from the solution: no iteration needed.
        let warm = assemble(&Circle, &PART, &Vector1::new(0.6), &up.q, &opts).unwrap();
        assert_eq!(warm.iterations, 0);
    }

    #[test]
    fn outside_the_workspace_is_a_typed_error() {
        let r = assemble(
            &Circle,
            &PART,
            &Vector1::new(1.5),
            &Vector2::new(0.0, 0.5),
            &LoopOptions::default(),
        );
        // The closest the circle comes to x = 1.5 is |Φ| = x² − 1 = 1.25 (at y = 0); the start
        // y = 0.5 has |Φ| = 1.5. The error reports the residual reached, in between.
        match r {
            Err(DynamicsError::LoopNotClosed {
                iterations,
                residual,
                row,
            }) => {
                assert!(iterations >= 1 && row == 0);
                assert!((1.25..1.5).contains(&residual), "{residual}");
            }
            other => panic!("{other:?}"),
        }
        let nan = assemble(
            &Circle,
            &PART,
            &Vector1::new(f64::NAN),
            &Vector2::new(0.0, 0.5),
            &LoopOptions::default(),
        );
        assert!(matches!(nan, Err(DynamicsError::NonFinite { .. })));
    }

    /// The circle "closed" in its lower half counts as turned over (a stand-in for a loop joint
    /// closed turned over): the root there is `LoopFlipped`, the upper one an assembly.
    #[test]
    fn a_root_turned_over_is_a_typed_error() {
        struct UpperCircle;
        impl LoopKernels<f64, 2, 1> for UpperCircle {
            fn loop_residual(&self, q: &SVector<f64, 2>) -> SVector<f64, 1> {
                Circle.loop_residual(q)
            }
            fn loop_jacobian(&self, q: &SVector<f64, 2>) -> SMatrix<f64, 1, 2> {
                Circle.loop_jacobian(q)
            }
            fn loop_bias(&self, q: &SVector<f64, 2>, qd: &SVector<f64, 2>) -> SVector<f64, 1> {
                Circle.loop_bias(q, qd)
            }
            fn loop_flipped(&self, q: &SVector<f64, 2>) -> Option<usize> {
                (q[1] <= 0.0).then_some(0)
            }
        }
        let opts = LoopOptions::default();
        let qa = Vector1::new(0.6);
        let up = assemble(&UpperCircle, &PART, &qa, &Vector2::new(0.0, 0.5), &opts).unwrap();
        assert!((up.q[1] - 0.8).abs() < 1e-12);
        let down = assemble(&UpperCircle, &PART, &qa, &Vector2::new(0.0, -0.5), &opts);
        assert_eq!(down, Err(DynamicsError::LoopFlipped { row: 0 }));
        // The default: no loop is ever turned over.
        assert!(assemble(&Circle, &PART, &qa, &Vector2::new(0.0, -0.5), &opts).is_ok());
    }

    /// A tolerance below rounding (1e-20) still converges, to the default-tolerance solution
    /// and to the exact `y = √(1 − x²)`; the residual is at rounding level.
    #[test]
    fn a_tolerance_below_rounding_still_converges() {
        let tiny = LoopOptions {
            tolerance: 1e-20,
            ..LoopOptions::default()
        };
        let mut above_tolerance = 0;
        for k in 1..40 {
            let x = 0.025 * k as f64;
            let qa = Vector1::new(x);
            let guess = Vector2::new(0.0, 0.5);
            let a = assemble(&Circle, &PART, &qa, &guess, &tiny)
                .unwrap_or_else(|e| panic!("x = {x}: {e}"));
            let d = assemble(&Circle, &PART, &qa, &guess, &LoopOptions::default()).unwrap();
            assert!((a.q - d.q).amax() <= 1e-12, "x = {x}");
            assert!((a.q[1] - (1.0 - x * x).sqrt()).abs() <= 1e-15, "x = {x}");
            let phi = Circle.loop_residual(&a.q)[0].abs();
            assert_eq!(a.residual, phi);
            assert!(phi <= 4.0 * f64::EPSILON, "x = {x}: {phi:e}");
            above_tolerance += usize::from(phi > tiny.tolerance);
        }
        // These are the cases the absolute tolerance alone used to reject.
        assert!(above_tolerance >= 1);
    }

    #[test]
    fn singular_dependent_jacobian_is_a_typed_error() {
        // At y = 0 the circle's tangent is vertical: y is not a function of x.
        let r = velocity_map(&Circle, &PART, &Vector2::new(1.0, 0.0));
        assert_eq!(r, Err(DynamicsError::SingularConstraint));
    }

    #[test]
    fn velocity_and_acceleration_follow_the_circle() {
        // x = cos t, y = sin t: at t, ẋ = −sin t, ẏ = cos t, ẍ = −cos t, ÿ = −sin t.
        let t: f64 = 0.7;
        let q = Vector2::new(t.cos(), t.sin());
        let e = velocity_map(&Circle, &PART, &q).unwrap();
        let qd = e * Vector1::new(-t.sin());
        assert!((qd[1] - t.cos()).abs() < 1e-12);
        let gamma = acceleration_bias(&Circle, &PART, &q, &qd).unwrap();
        let qdd = e * Vector1::new(-t.cos()) + gamma;
        assert!((qdd[1] + t.sin()).abs() < 1e-12);
    }

    #[test]
    fn distribution_is_the_weighted_minimum_norm_solution() {
        let s = SMatrix::<f64, 3, 2>::new(1.0, 0.0, 0.5, 2.0, -1.0, 1.0);
        let w = Vector3::new(1.0, 2.0, 4.0);
        let tau = Vector2::new(0.3, -1.2);
        let act = distribute(&s, &w, &tau).unwrap();
        // It satisfies the constraint …
        assert!((s.transpose() * act - tau).norm() < 1e-12);
        // … and any null-space addition increases the weighted norm.
        let p = null_space_projector(&s, &w).unwrap();
        let wn = |x: &Vector3<f64>| x.component_mul(&w).dot(x);
        for z in [Vector3::new(1.0, 0.0, 0.0), Vector3::new(0.0, -2.0, 1.0)] {
            let n = p * z;
            assert!(
                (s.transpose() * n).norm() < 1e-12,
                "null space moves nothing"
            );
            assert!(wn(&(act + n)) > wn(&act));
        }
        // Square, invertible S: the unique solution.
        let sq = Matrix2::new(1.0, 0.5, 0.0, 2.0);
        let unique = distribute(&sq, &Vector2::new(1.0, 1.0), &tau).unwrap();
        assert!((sq.transpose() * unique - tau).norm() < 1e-12);
        assert!(distribute(&sq, &Vector2::new(1.0, 0.0), &tau).is_err());
    }
}
