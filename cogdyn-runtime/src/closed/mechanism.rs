//! The closed-loop API written once: [`ClosedMechanism`]'s provided methods turn the generated
//! tree and loop kernels into the dynamics of the closed mechanism, and [`Tracking`] carries the
//! warm start of a simulation.

use core::cell::Cell;

use nalgebra::{SMatrix, SVector};

use super::{
    Assembly, LoopKernels, LoopOptions, Partition, acceleration_bias, assemble, distribute,
    null_space_projector, solve_lu, velocity_map,
};
use crate::forces::Element;
use crate::integrate::{ControlOutput, at_time};
use crate::{DynamicsError, Mechanism, Real, check_finite, solve_spd};

/// The generated kernels of the cut tree (`N` coordinates `θ`) that a closed mechanism's dynamics
/// are projected from.
pub trait TreeKernels<T: Real, const N: usize> {
    /// `H_tree(θ)`.
    fn tree_mass_matrix(&self, q: &SVector<T, N>) -> SMatrix<T, N, N>;
    /// `τ_tree(θ, θ̇, θ̈) = H_tree θ̈ + B_tree`.
    fn tree_inverse_dynamics(
        &self,
        q: &SVector<T, N>,
        qd: &SVector<T, N>,
        qdd: &SVector<T, N>,
    ) -> SVector<T, N>;
    /// `½ θ̇ᵀ H_tree θ̇`.
    fn tree_kinetic_energy(&self, q: &SVector<T, N>, qd: &SVector<T, N>) -> T;
    /// Gravity potential of the tree.
    fn tree_potential_energy(&self, q: &SVector<T, N>) -> T;
}

/// A closed-loop mechanism: a tree with `N` coordinates `θ`, `L` loop rows `Φ(θ) = 0`, `D`
/// independent coordinates `θa` and `A` actuated joints.
///
/// `cog_mechanism!` implements the required items for every implicitly closed mechanism (its
/// kernels, constants and fields); everything else is provided here, once, from
/// [`assemble`], [`velocity_map`] and [`acceleration_bias`]:
///
/// | method | what |
/// |---|---|
/// | [`solve`](Self::solve), [`solve_from`](Self::solve_from), [`assemble`](Self::assemble) | close the loops for `θa` |
/// | [`velocity_map`](Self::velocity_map), [`joint_motion`](Self::joint_motion) | `θ̇ = E θ̇a`, `θ̈ = E θ̈a + γ` |
/// | [`mass_matrix_at`](Self::mass_matrix_at), [`bias_at`](Self::bias_at), [`gravity_torques_at`](Self::gravity_torques_at) | `H = Eᵀ H_tree E`, `B = Eᵀ (H_tree γ + B_tree)` |
/// | [`generalized_forces_at`](Self::generalized_forces_at) | `τa = Eᵀ τ_tree(θ, θ̇, θ̈)` |
/// | [`inverse_dynamics_at`](Self::inverse_dynamics_at), [`actuator_torques`](Self::actuator_torques) | actuator torques (minimum-norm when redundant) |
/// | [`forward_dynamics_at`](Self::forward_dynamics_at), [`forward_dynamics_actuated`](Self::forward_dynamics_actuated) | `θ̈a` from actuator torques |
/// | [`constraint_forces_at`](Self::constraint_forces_at) | loop-joint reactions `λ` |
/// | [`kinetic_energy_at`](Self::kinetic_energy_at), [`potential_energy_at`](Self::potential_energy_at) | energies |
///
/// Methods named `…_at` take a closed configuration `q` (tree coordinates, from `solve`);
/// `actuator_torques` and `forward_dynamics_actuated` solve the loops first.
///
/// # Assembly state
/// A generated closed type holds no hidden state: it is `Copy + Send + Sync`, and equal inputs
/// give equal outputs. [`solve`](Self::solve) (and through it the [`Mechanism`] impl) starts
/// Newton from the type's `assembly_mode` field, which chooses the assembly mode. A caller that
/// follows a motion keeps the last closed configuration itself: [`solve_from`](Self::solve_from)
/// takes it by `&mut`, and [`Tracking`] (from [`tracking`](Self::tracking)) does it for the
/// integrators.
pub trait ClosedMechanism<T: Real, const N: usize, const D: usize, const L: usize, const A: usize>:
    TreeKernels<T, N> + LoopKernels<T, N, L>
{
    /// The split of `θ` into `θa` and `θp`.
    const PARTITION: Partition<D, L>;
    /// Indices of the actuated joints in `θ` (the order of actuator torques).
    const ACTUATED: [usize; A];
    /// Names of the independent coordinates `θa`.
    const COORDINATE_NAMES: [&'static str; D];

    /// Weights `w` of the minimum-norm actuator torques, `min τᵀ diag(w) τ`.
    fn actuator_weights(&self) -> SVector<T, A>;
    /// Tolerance and iteration budget of the loop-closure solve.
    fn loop_options(&self) -> LoopOptions<T>;
    /// The tree configuration Newton starts from in [`solve`](Self::solve): it selects the
    /// assembly mode.
    fn assembly_mode(&self) -> SVector<T, N>;

    /// Closes the loops for `qa` starting from `guess` (tree coordinates; its dependent entries
    /// select the assembly mode), by a bounded Newton solve with `loop_options`.
    ///
    /// # Errors
    /// `LoopNotClosed` when `qa` cannot be assembled, `SingularConstraint` at a dead centre,
    /// `NonFinite` for NaN/∞ inputs.
    fn assemble(
        &self,
        qa: &SVector<T, D>,
        guess: &SVector<T, N>,
    ) -> Result<Assembly<T, N>, DynamicsError> {
        assemble(self, &Self::PARTITION, qa, guess, &self.loop_options())
    }

    /// [`assemble`](Self::assemble) with explicit tolerance and iteration budget.
    ///
    /// # Errors
    /// As [`assemble`](Self::assemble).
    fn assemble_with(
        &self,
        qa: &SVector<T, D>,
        guess: &SVector<T, N>,
        options: &LoopOptions<T>,
    ) -> Result<Assembly<T, N>, DynamicsError> {
        assemble(self, &Self::PARTITION, qa, guess, options)
    }

    /// Closes the loops for `qa` in the assembly mode of [`assembly_mode`](Self::assembly_mode):
    /// the same answer for the same `qa`, whatever was called before.
    ///
    /// Newton started far from its root can converge in another assembly mode (a four-bar's
    /// crossed form), so this walks there: it closes the loops at `assembly_mode`'s own
    /// independent coordinates `θa0`, then moves along the straight line to `qa` in steps of at
    /// most `loop_options.continuation_step` per coordinate, each predicted with `E` and
    /// corrected by Newton. The cost grows with `|qa − θa0|`; to follow a motion, warm-start
    /// from the last solution instead ([`solve_from`](Self::solve_from), [`tracking`](Self::tracking)).
    ///
    /// # Errors
    /// As [`assemble`](Self::assemble), also when the straight line from `θa0` leaves the
    /// workspace or meets a dead centre (then start from a closer `assembly_mode`, or use
    /// [`assemble`](Self::assemble) with a guess).
    fn solve(&self, qa: &SVector<T, D>) -> Result<Assembly<T, N>, DynamicsError> {
        check_finite("q", qa)?;
        let opts = self.loop_options();
        let part = Self::PARTITION;
        let mode = self.assembly_mode();
        let qa0 = SVector::<T, D>::from_fn(|k, _| mode[part.independent[k]]);
        let delta = qa - qa0;
        let h = opts.continuation_step;
        let far = delta
            .iter()
            .fold(T::zero(), |m, d| if d.abs() > m { d.abs() } else { m });
        // ⌈far / h⌉ steps, at least one, at most 2²⁰ (10⁵ rad or m at the default 0.1).
        let steps = if h > T::zero() && h.is_finite() {
            let ratio = nalgebra::try_convert::<T, f64>((far / h).ceil()).unwrap_or(1.0);
            ratio.clamp(1.0, (1u32 << 20) as f64) as usize
        } else {
            1
        };
        let start = assemble(self, &part, &qa0, &mode, &opts)?;
        let (mut q, mut at, mut total) = (start.q, qa0, start.iterations);
        // The first-order predictor `q + E Δθa`; where `E` does not exist (the start at a dead
        // centre, say) Newton starts from `q` itself.
        let predict = |q: &SVector<T, N>, step: SVector<T, D>| match self.velocity_map(q) {
            Ok(e) => q + e * step,
            Err(_) => *q,
        };
        for k in 1..steps {
            let next = qa0 + delta * T::lit(k as f64 / steps as f64);
            let asm = assemble(self, &part, &next, &predict(&q, next - at), &opts)?;
            (q, at, total) = (asm.q, next, total + asm.iterations);
        }
        let guess = if qa == &at { q } else { predict(&q, qa - at) };
        let asm = assemble(self, &part, qa, &guess, &opts)?;
        Ok(Assembly {
            iterations: total + asm.iterations,
            ..asm
        })
    }

    /// Closes the loops for `qa` warm-started from `q` (the caller's last closed configuration,
    /// which keeps the assembly mode along a motion) and stores the result in `q`.
    ///
    /// # Errors
    /// As [`assemble`](Self::assemble); `q` is unchanged on error.
    fn solve_from(
        &self,
        qa: &SVector<T, D>,
        q: &mut SVector<T, N>,
    ) -> Result<Assembly<T, N>, DynamicsError> {
        let asm = self.assemble(qa, q)?;
        *q = asm.q;
        Ok(asm)
    }

    /// A [`Mechanism`] in `θa` that warm-starts every loop solve from the last one, starting at
    /// the tree configuration `q0`: the one to integrate with.
    fn tracking(&self, q0: SVector<T, N>) -> Tracking<'_, Self, T, N, L, A>
    where
        Self: Sized,
    {
        Tracking {
            mechanism: self,
            configuration: Cell::new(q0),
            last: Cell::new(None),
            elements: (),
        }
    }

    /// `E` with `θ̇ = E θ̇a` at a closed configuration `q` (`W = −Φp⁻¹ Φa` in the dependent rows).
    ///
    /// # Errors
    /// `SingularConstraint` when `Φp` is singular at `q`.
    fn velocity_map(&self, q: &SVector<T, N>) -> Result<SMatrix<T, N, D>, DynamicsError> {
        velocity_map(self, &Self::PARTITION, q)
    }

    /// Tree velocities `θ̇ = E θ̇a` and accelerations `θ̈ = E θ̈a + γ` at a closed `q`.
    ///
    /// # Errors
    /// `SingularConstraint` when `Φp` is singular at `q`.
    fn joint_motion(
        &self,
        q: &SVector<T, N>,
        qda: &SVector<T, D>,
        qdda: &SVector<T, D>,
    ) -> Result<(SVector<T, N>, SVector<T, N>), DynamicsError> {
        let e = self.velocity_map(q)?;
        motion_with(self, &e, q, qda, qdda)
    }

    /// [`joint_motion`](Self::joint_motion) and the velocity map `E` it was computed with
    /// (one factorisation of `Φp` for both): `(E, θ̇, θ̈)`.
    ///
    /// # Errors
    /// As [`joint_motion`](Self::joint_motion).
    #[allow(clippy::type_complexity)]
    fn joint_motion_and_map(
        &self,
        q: &SVector<T, N>,
        qda: &SVector<T, D>,
        qdda: &SVector<T, D>,
    ) -> Result<(SMatrix<T, N, D>, SVector<T, N>, SVector<T, N>), DynamicsError> {
        let e = self.velocity_map(q)?;
        let (qd, qdd) = motion_with(self, &e, q, qda, qdda)?;
        Ok((e, qd, qdd))
    }

    /// `S = ∂θ_act/∂θa` (`ACTUATED` rows of `E`): actuator torques `τ` act on the independent
    /// coordinates as `Sᵀ τ`.
    ///
    /// # Errors
    /// `SingularConstraint` when `Φp` is singular at `q`.
    fn actuator_map(&self, q: &SVector<T, N>) -> Result<SMatrix<T, A, D>, DynamicsError> {
        Ok(actuated_rows::<T, N, D, A>(
            &self.velocity_map(q)?,
            &Self::ACTUATED,
        ))
    }

    /// `J E`: the Jacobian in `θa` of a quantity (a point, a frame) whose Jacobian in the tree
    /// coordinates at the closed `q` is `j` (its rate is `J E θ̇a`).
    ///
    /// # Errors
    /// `SingularConstraint` when `Φp` is singular at `q`.
    fn jacobian_at<const R: usize>(
        &self,
        q: &SVector<T, N>,
        j: &SMatrix<T, R, N>,
    ) -> Result<SMatrix<T, R, D>, DynamicsError> {
        Ok(j * self.velocity_map(q)?)
    }

    /// The velocity-product part of the same quantity's acceleration in `θa`:
    /// `ẍ = J E θ̈a + (J γ + J̇ θ̇)`, with `θ̇ = E θ̇a`, `γ` the loops' acceleration term and
    /// `tree_bias(θ̇) = J̇ θ̇` the tree's.
    ///
    /// # Errors
    /// `SingularConstraint` when `Φp` is singular at `q`.
    fn acceleration_bias_at<const R: usize>(
        &self,
        q: &SVector<T, N>,
        qda: &SVector<T, D>,
        j: &SMatrix<T, R, N>,
        tree_bias: impl FnOnce(&SVector<T, N>) -> SVector<T, R>,
    ) -> Result<SVector<T, R>, DynamicsError> {
        check_finite("qd", qda)?;
        let qd = self.velocity_map(q)? * qda;
        let gamma = acceleration_bias(self, &Self::PARTITION, q, &qd)?;
        Ok(j * gamma + tree_bias(&qd))
    }

    /// Mass matrix in the independent coordinates, `H = Eᵀ H_tree E`, at a closed `q`.
    ///
    /// # Errors
    /// `SingularConstraint` when `Φp` is singular at `q`.
    fn mass_matrix_at(&self, q: &SVector<T, N>) -> Result<SMatrix<T, D, D>, DynamicsError> {
        let e = self.velocity_map(q)?;
        Ok(e.transpose() * self.tree_mass_matrix(q) * e)
    }

    /// Bias in the independent coordinates, `B = Eᵀ (H_tree γ + B_tree(θ, E θ̇a))`.
    ///
    /// # Errors
    /// `SingularConstraint` when `Φp` is singular at `q`.
    fn bias_at(
        &self,
        q: &SVector<T, N>,
        qda: &SVector<T, D>,
    ) -> Result<SVector<T, D>, DynamicsError> {
        self.generalized_forces_at(q, qda, &SVector::zeros())
    }

    /// Gravity torques in the independent coordinates, `g = Eᵀ g_tree` (`B` at rest).
    ///
    /// # Errors
    /// `SingularConstraint` when `Φp` is singular at `q`.
    fn gravity_torques_at(&self, q: &SVector<T, N>) -> Result<SVector<T, D>, DynamicsError> {
        self.bias_at(q, &SVector::zeros())
    }

    /// Generalized forces on the independent coordinates `τa = Eᵀ τ_tree(θ, θ̇, θ̈)` that
    /// produce the motion `(θ̇a, θ̈a)` at a closed `q` (virtual work through the cut tree).
    ///
    /// # Errors
    /// `SingularConstraint` when `Φp` is singular at `q`.
    fn generalized_forces_at(
        &self,
        q: &SVector<T, N>,
        qda: &SVector<T, D>,
        qdda: &SVector<T, D>,
    ) -> Result<SVector<T, D>, DynamicsError> {
        let e = self.velocity_map(q)?;
        let (qd, qdd) = motion_with(self, &e, q, qda, qdda)?;
        Ok(e.transpose() * self.tree_inverse_dynamics(q, &qd, &qdd))
    }

    /// Actuator torques for the motion `(θ̇a, θ̈a)` at a closed `q`: the unique ones when there
    /// are as many actuators as degrees of freedom, else the weighted minimum-norm ones
    /// `τ = W⁻¹ S (Sᵀ W⁻¹ S)⁻¹ τa` (`W = diag(actuator_weights)`); add
    /// [`null_space_at`](Self::null_space_at)` · τ0` for a preload that moves nothing.
    ///
    /// # Errors
    /// `SingularConstraint` at a dead centre, `SingularActuation` when the actuators cannot
    /// drive the mechanism here, `NonFinite` (`"q"`, `"qd"`, `"qdd"`) for a NaN/∞ input.
    fn inverse_dynamics_at(
        &self,
        q: &SVector<T, N>,
        qda: &SVector<T, D>,
        qdda: &SVector<T, D>,
    ) -> Result<SVector<T, A>, DynamicsError> {
        check_finite("q", q)?;
        check_finite("qd", qda)?;
        check_finite("qdd", qdda)?;
        let e = self.velocity_map(q)?;
        let (qd, qdd) = motion_with(self, &e, q, qda, qdda)?;
        let tau_a = e.transpose() * self.tree_inverse_dynamics(q, &qd, &qdd);
        distribute(
            &actuated_rows(&e, &Self::ACTUATED),
            &self.actuator_weights(),
            &tau_a,
        )
    }

    /// Projector onto actuator torques that produce no motion (`Sᵀ P = 0`).
    ///
    /// # Errors
    /// As [`inverse_dynamics_at`](Self::inverse_dynamics_at).
    fn null_space_at(&self, q: &SVector<T, N>) -> Result<SMatrix<T, A, A>, DynamicsError> {
        null_space_projector(&self.actuator_map(q)?, &self.actuator_weights())
    }

    /// Forward dynamics from actuator torques at a closed `q`: `θ̈a = H⁻¹ (Sᵀ τ − B)`.
    ///
    /// # Errors
    /// `SingularConstraint`, `NotPositiveDefinite`, `NonFinite` (`"q"`, `"qd"`, `"tau"` for a
    /// NaN/∞ input, `"qdd"` for a result that overflows).
    fn forward_dynamics_at(
        &self,
        q: &SVector<T, N>,
        qda: &SVector<T, D>,
        tau: &SVector<T, A>,
    ) -> Result<SVector<T, D>, DynamicsError> {
        check_finite("q", q)?;
        check_finite("qd", qda)?;
        check_finite("tau", tau)?;
        let e = self.velocity_map(q)?;
        let s = actuated_rows::<T, N, D, A>(&e, &Self::ACTUATED);
        forward_with(self, &e, q, qda, &(s.transpose() * tau))
    }

    /// Loop-joint reaction forces `λ` at a closed `q` for the motion `(θ̇a, θ̈a)` driven by
    /// actuator torques `tau`, from the cut tree's equations
    /// `τ_tree(θ, θ̇, θ̈) = τ_applied + Φ_θᵀ λ` (dependent rows). What each entry is (which force
    /// on which link) is listed in the docs of the generated type's `ClosedMechanism` impl,
    /// and named by its `LOOP_ROWS`. Applied elements are not included (they enter the tree's
    /// equations as part of `τ_applied`).
    ///
    /// # Errors
    /// `SingularConstraint` when `Φp` is singular at `q`.
    fn constraint_forces_at(
        &self,
        q: &SVector<T, N>,
        qda: &SVector<T, D>,
        qdda: &SVector<T, D>,
        tau: &SVector<T, A>,
    ) -> Result<SVector<T, L>, DynamicsError> {
        check_finite("tau", tau)?;
        let (qd, qdd) = self.joint_motion(q, qda, qdda)?;
        let mut rhs = self.tree_inverse_dynamics(q, &qd, &qdd);
        for (k, &j) in Self::ACTUATED.iter().enumerate() {
            rhs[j] -= tau[k];
        }
        let dep = Self::PARTITION.dependent;
        let phi_q = self.loop_jacobian(q);
        let phi_p_t = SMatrix::<T, L, L>::from_fn(|r, c| phi_q[(c, dep[r])]);
        let rhs_p = SVector::<T, L>::from_fn(|r, _| rhs[dep[r]]);
        solve_lu(&phi_p_t, &rhs_p).ok_or(DynamicsError::SingularConstraint)
    }

    /// Kinetic energy of the closed mechanism `T = ½ θ̇ᵀ H_tree θ̇`, `θ̇ = E θ̇a`.
    ///
    /// # Errors
    /// `SingularConstraint` when `Φp` is singular at `q`.
    fn kinetic_energy_at(
        &self,
        q: &SVector<T, N>,
        qda: &SVector<T, D>,
    ) -> Result<T, DynamicsError> {
        check_finite("qd", qda)?;
        let qd = self.velocity_map(q)? * qda;
        Ok(self.tree_kinetic_energy(q, &qd))
    }

    /// Potential energy at a closed `q` (the tree's: the loops store none).
    fn potential_energy_at(&self, q: &SVector<T, N>) -> T {
        self.tree_potential_energy(q)
    }

    /// Solves the loops ([`solve`](Self::solve)) and returns the actuator torques of
    /// [`inverse_dynamics_at`](Self::inverse_dynamics_at).
    ///
    /// # Errors
    /// As [`solve`](Self::solve) and [`inverse_dynamics_at`](Self::inverse_dynamics_at).
    fn actuator_torques(
        &self,
        qa: &SVector<T, D>,
        qda: &SVector<T, D>,
        qdda: &SVector<T, D>,
    ) -> Result<SVector<T, A>, DynamicsError> {
        let q = self.solve(qa)?.q;
        self.inverse_dynamics_at(&q, qda, qdda)
    }

    /// Solves the loops ([`solve`](Self::solve)) and returns
    /// [`forward_dynamics_at`](Self::forward_dynamics_at).
    ///
    /// # Errors
    /// As [`solve`](Self::solve) and [`forward_dynamics_at`](Self::forward_dynamics_at).
    fn forward_dynamics_actuated(
        &self,
        qa: &SVector<T, D>,
        qda: &SVector<T, D>,
        tau: &SVector<T, A>,
    ) -> Result<SVector<T, D>, DynamicsError> {
        let q = self.solve(qa)?.q;
        self.forward_dynamics_at(&q, qda, tau)
    }
}

/// The `A` rows of `E` at the given tree indices.
pub(super) fn actuated_rows<T: Real, const N: usize, const D: usize, const A: usize>(
    e: &SMatrix<T, N, D>,
    rows: &[usize; A],
) -> SMatrix<T, A, D> {
    SMatrix::from_fn(|r, c| e[(rows[r], c)])
}

/// `(θ̇, θ̈)` from a velocity map already computed at `q` (one `E` per call).
fn motion_with<M, T, const N: usize, const D: usize, const L: usize, const A: usize>(
    m: &M,
    e: &SMatrix<T, N, D>,
    q: &SVector<T, N>,
    qda: &SVector<T, D>,
    qdda: &SVector<T, D>,
) -> Result<(SVector<T, N>, SVector<T, N>), DynamicsError>
where
    T: Real,
    M: ClosedMechanism<T, N, D, L, A> + ?Sized,
{
    // A non-finite rate must not pass through `solve_lu` (which checks pivots only) into an
    // `Ok`.
    check_finite("qd", qda)?;
    check_finite("qdd", qdda)?;
    let qd = e * qda;
    let gamma = acceleration_bias(m, &M::PARTITION, q, &qd)?;
    Ok((qd, e * qdda + gamma))
}

/// `θ̈a = H⁻¹ (τa − B)` at a closed `q` for generalized forces `tau_a` on `θa`, with the
/// velocity map `e` already computed at `q` (inputs checked by the caller).
fn forward_with<M, T, const N: usize, const D: usize, const L: usize, const A: usize>(
    m: &M,
    e: &SMatrix<T, N, D>,
    q: &SVector<T, N>,
    qda: &SVector<T, D>,
    tau_a: &SVector<T, D>,
) -> Result<SVector<T, D>, DynamicsError>
where
    T: Real,
    M: ClosedMechanism<T, N, D, L, A> + ?Sized,
{
    check_finite("tau", tau_a)?;
    let h = e.transpose() * m.tree_mass_matrix(q) * e;
    let (qd, gamma) = motion_with(m, e, q, qda, &SVector::zeros())?;
    let b = e.transpose() * m.tree_inverse_dynamics(q, &qd, &gamma);
    let qdd = solve_spd(&h, &(tau_a - b))?;
    check_finite("qdd", &qdd)?;
    Ok(qdd)
}

/// The result of a loop solve.
type Asm<T, const N: usize> = Result<Assembly<T, N>, DynamicsError>;

fn nan<T: Real, const R: usize, const C: usize>() -> SMatrix<T, R, C> {
    SMatrix::repeat(T::lit(f64::NAN))
}

/// The [`Mechanism`] methods of a closed mechanism in `θa`, given the result of their own loop
/// solve (`asm`): written once for the generated impls (which solve from `assembly_mode`) and for
/// [`Tracking`] (which warm-starts). `τ` is the generalized force on `θa`; the infallible
/// methods return NaN entries when the loops could not be closed. Implemented for every
/// [`ClosedMechanism`].
#[doc(hidden)]
pub trait Via<T: Real, const N: usize, const D: usize, const L: usize, const A: usize>:
    ClosedMechanism<T, N, D, L, A>
{
    /// `Mechanism::mass_matrix`.
    fn via_mass_matrix(&self, asm: Asm<T, N>) -> SMatrix<T, D, D> {
        asm.and_then(|a| self.mass_matrix_at(&a.q))
            .unwrap_or_else(|_| nan())
    }

    /// `Mechanism::bias`.
    fn via_bias(&self, asm: Asm<T, N>, qd: &SVector<T, D>) -> SVector<T, D> {
        asm.and_then(|a| self.bias_at(&a.q, qd))
            .unwrap_or_else(|_| nan())
    }

    /// `Mechanism::gravity_torques`.
    fn via_gravity_torques(&self, asm: Asm<T, N>) -> SVector<T, D> {
        asm.and_then(|a| self.gravity_torques_at(&a.q))
            .unwrap_or_else(|_| nan())
    }

    /// `Mechanism::inverse_dynamics_checked`.
    ///
    /// # Errors
    /// The loop solve's, `NonFinite` for `qd` or `qdd`, `SingularConstraint`.
    fn via_inverse_dynamics(
        &self,
        asm: Asm<T, N>,
        qd: &SVector<T, D>,
        qdd: &SVector<T, D>,
    ) -> Result<SVector<T, D>, DynamicsError> {
        let a = asm?;
        check_finite("qd", qd)?;
        check_finite("qdd", qdd)?;
        self.generalized_forces_at(&a.q, qd, qdd)
    }

    /// `Mechanism::inverse_dynamics`: NaN entries on error.
    fn via_inverse_dynamics_or_nan(
        &self,
        asm: Asm<T, N>,
        qd: &SVector<T, D>,
        qdd: &SVector<T, D>,
    ) -> SVector<T, D> {
        self.via_inverse_dynamics(asm, qd, qdd)
            .unwrap_or_else(|_| nan())
    }

    /// `Mechanism::forward_dynamics` (every input and the result checked).
    ///
    /// # Errors
    /// The loop solve's, `NonFinite`, `SingularConstraint`, `NotPositiveDefinite`.
    fn via_forward_dynamics(
        &self,
        asm: Asm<T, N>,
        qd: &SVector<T, D>,
        tau: &SVector<T, D>,
    ) -> Result<SVector<T, D>, DynamicsError> {
        let a = asm?;
        check_finite("qd", qd)?;
        let e = self.velocity_map(&a.q)?;
        forward_with(self, &e, &a.q, qd, tau)
    }

    /// `Mechanism::kinetic_energy`.
    fn via_kinetic_energy(&self, asm: Asm<T, N>, qd: &SVector<T, D>) -> T {
        asm.and_then(|a| self.kinetic_energy_at(&a.q, qd))
            .unwrap_or_else(|_| T::lit(f64::NAN))
    }

    /// `Mechanism::potential_energy`.
    fn via_potential_energy(&self, asm: Asm<T, N>) -> T {
        asm.map(|a| self.potential_energy_at(&a.q))
            .unwrap_or_else(|_| T::lit(f64::NAN))
    }
}

impl<M, T, const N: usize, const D: usize, const L: usize, const A: usize> Via<T, N, D, L, A> for M
where
    T: Real,
    M: ClosedMechanism<T, N, D, L, A> + ?Sized,
{
}

/// A closed mechanism seen as a [`Mechanism`] in its independent coordinates whose loop solves
/// are warm-started from the previous one: what an integrator needs to follow a motion through
/// any range (the crank of a four-bar turning round and round) in one assembly mode.
///
/// It is the caller's value, made by [`ClosedMechanism::tracking`] for one simulation; the
/// mechanism itself stays stateless. A warm start keeps the mode only for small steps: a call
/// far from the last one (the state at the start of a simulation, after the simulation has
/// run) may close the loops in another assembly mode; evaluate such states before, or with the
/// mechanism's own stateless methods. Read the last closed tree configuration with
/// [`configuration`](Self::configuration).
///
/// # The state of a stage, solved once
/// The tracker keeps its last solve together with the `θa` it was solved for, and the velocity
/// map `E` there once computed: a call at exactly the same `θa` (every entry `==`, with the
/// same sign of zero; bitwise for `f32` and `f64`) reuses them instead of solving again: it
/// returns that solve's configuration, with 0 iterations (what a warm start from it would
/// return, bit for bit, whenever the solve met `loop_options.tolerance`; with a tolerance below
/// rounding, the configuration it stopped at). So within one integrator stage, where the
/// control closure and forward dynamics see the same `θa`, the loops are closed and `Φp`
/// factorised once:
///
/// - [`control`](Self::control) turns a closure of the stage's [`JointState`] (time, `θa`,
///   `θ̇a`, the assembled `θ` and `θ̇ = E θ̇a` of every tree joint, and `E` itself for point and
///   frame Jacobians `J E`) into an integrator's control closure; it may return an error, which
///   ends the integration;
/// - [`assembled`](Self::assembled) is that state for one call, and
///   [`joint_state`](Self::joint_state) its `(θ, θ̇)`: inside a control closure both are the
///   stage's own solve, which forward dynamics then reuses (and after them
///   [`configuration`](Self::configuration) is the stage's too).
///
/// A scalar whose `==` compares part of its value only (forward-mode dual numbers compare their
/// real part) should not share a tracker between inputs that differ in the rest; use
/// [`set_configuration`](Self::set_configuration), which forgets the last solve, or the
/// mechanism's stateless methods.
///
/// The [`Mechanism`] methods' `τ` is the generalized force on `θa` (`Sᵀ τ_act` for actuator
/// torques). If the loops cannot be closed, the infallible methods return NaN entries; the
/// fallible ones (`forward_dynamics`, `*_checked`, so every integrator) the typed error. The
/// fallible ones check their inputs before solving, so a call with a non-finite input leaves the
/// warm start as it was.
#[derive(Clone, Debug)]
pub struct Tracking<'a, M, T: Copy, const N: usize, const L: usize, const A: usize, E = ()> {
    mechanism: &'a M,
    configuration: Cell<SVector<T, N>>,
    /// The last solve, for reuse at the same `θa`.
    last: Cell<Option<Solved<T, N>>>,
    elements: E,
}

/// A [`Tracking`]'s last loop solve.
#[derive(Clone, Copy, Debug)]
struct Solved<T: Copy, const N: usize> {
    /// The closed configuration: its independent entries are the `θa` it was solved for
    /// ([`assemble`] copies them in and changes only the dependent ones).
    q: SVector<T, N>,
    /// `max |Φ_k|` at `q`.
    residual: T,
    /// The number `D` of independent coordinates of the solve.
    dof: usize,
    /// `E` at `q` once computed, in the first `dof` columns (`D ≤ N`; stored `N × N` because the
    /// tracker's type does not name `D`).
    map: Option<SMatrix<T, N, N>>,
}

/// `a` and `b` are the same value: equal, with the same sign (so `0.0` and `−0.0` differ; for
/// `f32` and `f64` this is equality of the bits of finite values).
#[inline]
fn same_value<T: Real>(a: T, b: T) -> bool {
    a == b && a.is_sign_negative() == b.is_sign_negative()
}

/// The state of a closed mechanism at one integrator stage, assembled: what the closure of
/// [`Tracking::control`] receives, and [`Tracking::assembled`] returns.
///
/// `q` and `qd` are every tree joint's (the generated type's inherent `JOINT_NAMES` order,
/// the order of its tree kernels `tree_point_*`, `tree_frame_*`), with the loops closed and
/// `θ̇ = E θ̇a`. A quantity whose Jacobian in the tree coordinates is `J` has the Jacobian
/// [`jacobian`](Self::jacobian)` = J E` in `θa`; a generalized force `Q` on the tree
/// coordinates (a spring on a passive joint, `Jᵀ f` of a point force) acts on `θa` as
/// [`independent_force`](Self::independent_force)` = Eᵀ Q`, which is what a control closure
/// returns.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointState<T, const N: usize, const D: usize> {
    /// The stage time.
    pub t: T,
    /// The independent coordinates `θa`.
    pub qa: SVector<T, D>,
    /// Their rates `θ̇a`.
    pub qda: SVector<T, D>,
    /// The tree coordinates `θ`, loops closed.
    pub q: SVector<T, N>,
    /// The tree rates `θ̇ = E θ̇a`.
    pub qd: SVector<T, N>,
    /// The velocity map `E = ∂θ/∂θa` at `q`.
    pub velocity_map: SMatrix<T, N, D>,
}

impl<T: Real, const N: usize, const D: usize> JointState<T, N, D> {
    /// `J E`: the Jacobian in `θa` of a quantity whose Jacobian in the tree coordinates is `j`
    /// (its rate is `j · qd`).
    #[inline]
    pub fn jacobian<const R: usize>(&self, j: &SMatrix<T, R, N>) -> SMatrix<T, R, D> {
        j * self.velocity_map
    }

    /// `Eᵀ Q`: the generalized force on `θa` of a generalized force `Q` on the tree
    /// coordinates (virtual work: `Q · θ̇ = Eᵀ Q · θ̇a`).
    #[inline]
    pub fn independent_force(&self, f: &SVector<T, N>) -> SVector<T, D> {
        self.velocity_map.tr_mul(f)
    }
}

impl<'a, M, T: Real, const N: usize, const L: usize, const A: usize, E>
    Tracking<'a, M, T, N, L, A, E>
{
    /// The last closed tree configuration (the start `q0` before any solve).
    pub fn configuration(&self) -> SVector<T, N> {
        self.configuration.get()
    }

    /// Restarts the warm start from `q` (for example to change the assembly mode), and forgets
    /// the last solve.
    pub fn set_configuration(&self, q: SVector<T, N>) {
        self.configuration.set(q);
        self.last.set(None);
    }

    /// The mechanism.
    pub fn mechanism(&self) -> &M {
        self.mechanism
    }

    /// The applied elements.
    pub fn elements(&self) -> &E {
        &self.elements
    }

    /// The same tracker with applied [`Element`]s on the **tree** coordinates (the generated
    /// type's inherent `JOINT_NAMES` order, not this tracker's `θa`): each sees the assembled state of every joint, `(θ, θ̇ = E θ̇a)`, and acts on the
    /// independent coordinates as `Eᵀ Q(θ, θ̇)`. Forward dynamics adds them to `τ`, inverse
    /// dynamics and the bias subtract them, and the potential energy includes theirs.
    pub fn with_forces<F>(self, elements: F) -> Tracking<'a, M, T, N, L, A, F> {
        Tracking {
            mechanism: self.mechanism,
            configuration: self.configuration,
            last: self.last,
            elements,
        }
    }

    /// Closes the loops for `qa` warm-started from the last configuration, and keeps the result.
    /// At the `θa` of the last solve, returns that solve's configuration (0 iterations) without
    /// solving again.
    ///
    /// # Errors
    /// As [`ClosedMechanism::assemble`]; the kept configuration is unchanged on error.
    pub fn solve<const D: usize>(&self, qa: &SVector<T, D>) -> Result<Assembly<T, N>, DynamicsError>
    where
        M: ClosedMechanism<T, N, D, L, A>,
    {
        let (s, iterations) = self.solved(qa)?;
        Ok(Assembly {
            q: s.q,
            iterations,
            residual: s.residual,
        })
    }

    /// The last solve if it was at exactly `qa`.
    fn last_at<const D: usize>(&self, qa: &SVector<T, D>) -> Option<Solved<T, N>>
    where
        M: ClosedMechanism<T, N, D, L, A>,
    {
        let s = self.last.get()?;
        let same = s.dof == D
            && M::PARTITION
                .independent
                .iter()
                .zip(qa.iter())
                .all(|(&i, &x)| s.q.get(i).is_some_and(|&y| same_value(x, y)));
        same.then_some(s)
    }

    /// The solve at `qa`: the last one if it was there, else a new one (kept), with its Newton
    /// iterations.
    fn solved<const D: usize>(
        &self,
        qa: &SVector<T, D>,
    ) -> Result<(Solved<T, N>, usize), DynamicsError>
    where
        M: ClosedMechanism<T, N, D, L, A>,
    {
        if let Some(s) = self.last_at(qa) {
            return Ok((s, 0));
        }
        let mut q = self.configuration.get();
        let asm = self.mechanism.solve_from(qa, &mut q)?;
        self.configuration.set(q);
        let s = Solved {
            q: asm.q,
            residual: asm.residual,
            dof: D,
            map: None,
        };
        self.last.set(Some(s));
        Ok((s, asm.iterations))
    }

    /// The closed configuration at `qa` and the velocity map there, each computed at most once
    /// per `θa`.
    #[allow(clippy::type_complexity)]
    fn solved_map<const D: usize>(
        &self,
        qa: &SVector<T, D>,
    ) -> Result<(SVector<T, N>, SMatrix<T, N, D>), DynamicsError>
    where
        M: ClosedMechanism<T, N, D, L, A>,
    {
        let (mut s, _) = self.solved(qa)?;
        if D <= N
            && let Some(map) = &s.map
        {
            return Ok((s.q, SMatrix::from_fn(|r, c| map[(r, c)])));
        }
        let e = self.mechanism.velocity_map(&s.q)?;
        if D <= N {
            let mut map = SMatrix::<T, N, N>::zeros();
            for c in 0..D {
                for r in 0..N {
                    map[(r, c)] = e[(r, c)];
                }
            }
            s.map = Some(map);
            self.last.set(Some(s));
        }
        Ok((s.q, e))
    }

    /// The assembled state `(θ, θ̇ = E θ̇a)` of every tree joint for `(θa, θ̇a)`, warm-started;
    /// at the `θa` of the last solve (in a control closure: the stage's), from that solve and
    /// its velocity map.
    ///
    /// # Errors
    /// As [`solve`](Self::solve); `SingularConstraint` at a dead centre.
    pub fn joint_state<const D: usize>(
        &self,
        qa: &SVector<T, D>,
        qda: &SVector<T, D>,
    ) -> Result<(SVector<T, N>, SVector<T, N>), DynamicsError>
    where
        M: ClosedMechanism<T, N, D, L, A>,
    {
        let (q, e) = self.solved_map(qa)?;
        Ok((q, e * qda))
    }

    /// The [`JointState`] at time `t` for `(θa, θ̇a)`: the loops closed (warm-started, or the last
    /// solve if it was at this `θa`), `E` and `θ̇ = E θ̇a`. The solve and `E` are kept, so
    /// forward dynamics at the same `θa` does not compute them again.
    ///
    /// # Errors
    /// `NonFinite` (`"q"`, `"qd"` with the entry of `θa`, `θ̇a`, or `"qd"` with the tree joint
    /// whose rate `E θ̇a` overflows), and as [`solve`](Self::solve); `SingularConstraint` at a
    /// dead centre.
    pub fn assembled<const D: usize>(
        &self,
        t: T,
        qa: &SVector<T, D>,
        qda: &SVector<T, D>,
    ) -> Result<JointState<T, N, D>, DynamicsError>
    where
        M: ClosedMechanism<T, N, D, L, A>,
    {
        check_finite("q", qa)?;
        check_finite("qd", qda)?;
        let (q, e) = self.solved_map(qa)?;
        let qd = e * qda;
        check_finite("qd", &qd)?;
        Ok(JointState {
            t,
            qa: *qa,
            qda: *qda,
            q,
            qd,
            velocity_map: e,
        })
    }

    /// An integrator's control closure `(t, θa, θ̇a) ↦ τ` from a closure `f` of the stage's
    /// assembled [`JointState`]; `f` returns the generalized force on `θa` (a `τ`, or a
    /// `Result` to stop the integration, as any [`ControlOutput`]).
    ///
    /// At each stage the loops are closed and `E` computed once, for `f` and for this tracker's
    /// forward dynamics, which the integrator calls next at the same `θa` (pass this tracker to
    /// the integrator). An error of `f` ends the integration with that error, unchanged; the
    /// tracker's own (the loops cannot be closed, a dead centre) ends it too, a non-finite one
    /// as [`DynamicsError::NonFiniteAt`] with the stage time, as does a NaN or ∞ in the `τ`
    /// that `f` returns. Nothing allocates.
    ///
    /// ```text
    /// let sim = linkage.tracking(q0);
    /// let motor = sim.control(|s| {
    ///     // A motor torque on θa, a spring on the passive joint 1 from the assembled state.
    ///     let mut spring = SVector::zeros();
    ///     spring[1] = -k * (s.q[1] - rest) - c * s.qd[1];
    ///     Vector1::new(a * (w * s.t).sin()) + s.independent_force(&spring)
    /// });
    /// let end = rk4(&sim, motor, start, 1e-3, 1000)?;
    /// ```
    pub fn control<const D: usize, C, F>(
        &self,
        mut f: F,
    ) -> impl FnMut(T, &SVector<T, D>, &SVector<T, D>) -> Result<SVector<T, D>, DynamicsError>
    where
        M: ClosedMechanism<T, N, D, L, A>,
        F: FnMut(&JointState<T, N, D>) -> C,
        C: ControlOutput<T, D>,
    {
        move |t, qa, qda| {
            let state = self.assembled(t, qa, qda).map_err(|e| at_time(e, t))?;
            f(&state).into_torque()
        }
    }

    /// `Eᵀ Q(θ, E θ̇a)`: the elements' generalized force on `θa` at a closed `q`.
    fn applied<const D: usize>(
        &self,
        q: &SVector<T, N>,
        qda: &SVector<T, D>,
    ) -> Result<SVector<T, D>, DynamicsError>
    where
        M: ClosedMechanism<T, N, D, L, A>,
        E: Element<T, N>,
    {
        if E::NONE {
            return Ok(SVector::zeros());
        }
        self.applied_with(&self.mechanism.velocity_map(q)?, q, qda)
    }

    /// [`applied`](Self::applied) with the velocity map `e` at `q` already computed.
    fn applied_with<const D: usize>(
        &self,
        e: &SMatrix<T, N, D>,
        q: &SVector<T, N>,
        qda: &SVector<T, D>,
    ) -> Result<SVector<T, D>, DynamicsError>
    where
        E: Element<T, N>,
    {
        if E::NONE {
            return Ok(SVector::zeros());
        }
        let f = self.elements.try_force(q, &(e * qda))?;
        check_finite("applied", &f)?;
        Ok(e.tr_mul(&f))
    }
}

impl<M, T, const N: usize, const D: usize, const L: usize, const A: usize, E> Mechanism<T, D>
    for Tracking<'_, M, T, N, L, A, E>
where
    T: Real,
    M: ClosedMechanism<T, N, D, L, A>,
    E: Element<T, N>,
{
    const JOINT_NAMES: [&'static str; D] = M::COORDINATE_NAMES;

    fn mass_matrix(&self, q: &SVector<T, D>) -> SMatrix<T, D, D> {
        self.mechanism.via_mass_matrix(self.solve(q))
    }

    /// `B − Eᵀ Q`.
    fn bias(&self, q: &SVector<T, D>, qd: &SVector<T, D>) -> SVector<T, D> {
        if E::NONE {
            return self.mechanism.via_bias(self.solve(q), qd);
        }
        self.inverse_dynamics_checked(q, qd, &SVector::zeros())
            .unwrap_or_else(|_| nan())
    }

    /// `g − Eᵀ Q(θ, 0)`.
    fn gravity_torques(&self, q: &SVector<T, D>) -> SVector<T, D> {
        let asm = self.solve(q);
        let applied =
            (asm.as_ref().map_err(|e| *e)).and_then(|a| self.applied(&a.q, &SVector::zeros()));
        match applied {
            Ok(f) => self.mechanism.via_gravity_torques(asm) - f,
            Err(_) => nan(),
        }
    }

    fn inverse_dynamics(
        &self,
        q: &SVector<T, D>,
        qd: &SVector<T, D>,
        qdd: &SVector<T, D>,
    ) -> SVector<T, D> {
        self.inverse_dynamics_checked(q, qd, qdd)
            .unwrap_or_else(|_| nan())
    }

    /// `θ̈a = H⁻¹ (τ + Eᵀ Q − B)`.
    fn forward_dynamics(
        &self,
        q: &SVector<T, D>,
        qd: &SVector<T, D>,
        tau: &SVector<T, D>,
    ) -> Result<SVector<T, D>, DynamicsError> {
        // Inputs first, so that a bad call leaves the warm start as it was.
        check_finite("q", q)?;
        check_finite("qd", qd)?;
        check_finite("tau", tau)?;
        // One solve and velocity map for the elements and the dynamics (and the control
        // closure, when it asked for the same `θa`).
        let (q_tree, e) = self.solved_map(q)?;
        let f = self.applied_with(&e, &q_tree, qd)?;
        forward_with(self.mechanism, &e, &q_tree, qd, &(tau + f))
    }

    fn kinetic_energy(&self, q: &SVector<T, D>, qd: &SVector<T, D>) -> T {
        self.mechanism.via_kinetic_energy(self.solve(q), qd)
    }

    /// `V + V_e`.
    fn potential_energy(&self, q: &SVector<T, D>) -> T {
        match self.solve(q) {
            Ok(a) => self.mechanism.potential_energy_at(&a.q) + self.elements.potential(&a.q),
            Err(_) => T::lit(f64::NAN),
        }
    }

    /// `τa = Eᵀ τ_tree − Eᵀ Q`.
    fn inverse_dynamics_checked(
        &self,
        q: &SVector<T, D>,
        qd: &SVector<T, D>,
        qdd: &SVector<T, D>,
    ) -> Result<SVector<T, D>, DynamicsError> {
        check_finite("q", q)?;
        check_finite("qd", qd)?;
        check_finite("qdd", qdd)?;
        // One velocity map for the elements and the dynamics.
        let (q_tree, e) = self.solved_map(q)?;
        let tree_forces = |e: &SMatrix<T, N, D>| {
            let (qd_tree, qdd_tree) = motion_with(self.mechanism, e, &q_tree, qd, qdd)?;
            Ok::<_, DynamicsError>(
                self.mechanism
                    .tree_inverse_dynamics(&q_tree, &qd_tree, &qdd_tree),
            )
        };
        if E::NONE {
            // `generalized_forces_at`'s arithmetic.
            return Ok(e.transpose() * tree_forces(&e)?);
        }
        let f = self.applied_with(&e, &q_tree, qd)?;
        Ok(e.tr_mul(&tree_forces(&e)?) - f)
    }

    fn forward_dynamics_checked(
        &self,
        q: &SVector<T, D>,
        qd: &SVector<T, D>,
        tau: &SVector<T, D>,
    ) -> Result<SVector<T, D>, DynamicsError> {
        self.forward_dynamics(q, qd, tau)
    }
}
