//! The error type of the dynamics routines and integrators.

use core::fmt;

/// Why a dynamics computation or an integration could not produce a result.
///
/// Every fallible routine of the crate returns this type; none of them panics.
///
/// It is `PartialEq` but not `Eq`: [`LoopNotClosed`](Self::LoopNotClosed),
/// [`NonFiniteAt`](Self::NonFiniteAt) and [`NotUnitQuaternion`](Self::NotUnitQuaternion) carry
/// an `f64`.
#[non_exhaustive]
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DynamicsError {
    /// The mass matrix is not positive definite (its `L D Lᵀ` factorisation failed at this pivot).
    ///
    /// `pivot` is the 0-based row `j` at which the `L D Lᵀ` pivot `d_j` was `≤ 0` or not finite.
    NotPositiveDefinite {
        /// 0-based index of the failing Cholesky pivot.
        pivot: usize,
    },
    /// An input had a NaN or infinite entry.
    ///
    /// `argument` is the parameter name (`"q"`, `"qd"`, `"qdd"`, `"tau"`); a non-finite result
    /// of forward dynamics is reported as `"qdd"`. [`solve_spd`](crate::solve_spd), the solve of
    /// `H θ̈ = τ − B`, reports a non-finite right-hand side `τ − B` as `"tau"` (through the
    /// unchecked `forward_dynamics` that is `τ` itself, or a `B` made non-finite by a bad `q̇`;
    /// the `*_checked` entry points name the input precisely). A derivative or inverse that
    /// overflows names itself: `"mass_matrix_inverse"`, `"dqdd_dq"`, `"dqdd_dqd"` (index in
    /// column-major order).
    NonFinite {
        /// Name of the offending argument.
        argument: &'static str,
        /// 0-based index of the first non-finite entry.
        index: usize,
    },
    /// A NaN or infinite entry met by a time integrator, at the stage time `t`.
    ///
    /// The integrators of [`integrate`](crate::integrate) and [`floating`](crate::floating)
    /// report a [`NonFinite`](Self::NonFinite) of a stage (a non-finite state, a torque from the
    /// control closure, a non-finite `θ̈`, or a configuration that cannot be renormalised) as
    /// this variant, so that the report says when it happened. `argument` and `index` are those
    /// of `NonFinite` (`"q"`, `"qd"`, `"tau"`, `"qdd"`); no other routine returns it.
    NonFiniteAt {
        /// Name of the offending quantity.
        argument: &'static str,
        /// 0-based index of the first non-finite entry.
        index: usize,
        /// The stage time (the time the control closure was called with), converted to `f64`
        /// (NaN when the scalar type cannot say).
        t: f64,
    },
    /// An adaptive integrator could not meet its tolerance above the minimum step.
    StepSizeUnderflow,
    /// An adaptive integrator used its step budget (`max_steps`) before reaching the end time.
    MaxStepsExceeded {
        /// The step budget that was exhausted (accepted plus rejected steps).
        steps: usize,
    },
    /// The loop-closure equations `Φ(θ) = 0` could not be solved for the dependent joints:
    /// the configuration cannot be assembled (e.g. a crank angle outside the workspace), or
    /// Newton's method did not converge within its iteration budget.
    LoopNotClosed {
        /// Newton iterations spent.
        iterations: usize,
        /// `max |Φ_k|` at the last iterate (metres or radians, converted to `f64`; NaN or ∞
        /// when `Φ` was not finite there).
        residual: f64,
        /// The row `k` of that largest `|Φ_k|`: `LOOP_ROWS[row]` of the generated type names the
        /// loop joint and the direction.
        row: usize,
    },
    /// The loop solve reached a root of `Φ` at which a loop joint is closed turned over: a
    /// slide's or weld's child frame rotated by half a turn about one of its axes (see
    /// `LoopKernels::loop_flipped`). Not an assembly of the mechanism as defined; start the
    /// solve closer to the intended assembly (e.g. [`ClosedMechanism::solve`]'s continuation
    /// from `assembly_mode`, or the previous solution).
    ///
    /// [`ClosedMechanism::solve`]: crate::closed::ClosedMechanism::solve
    LoopFlipped {
        /// A row of the flipped loop: `LOOP_ROWS[row]` of the generated type names the loop.
        row: usize,
    },
    /// The loop solve closed the kept rows (`LOOP_ROWS`) of an over-constrained linkage, but a
    /// row the macro dropped as redundant does not vanish there (`LoopKernels::loop_redundant`):
    /// the solve left the branch on which that row depends on the others (near a singular
    /// configuration, such as a parallelogram through its collinear position, it may reach an
    /// anti-parallelogram). Not an assembly of the mechanism as defined; start the solve closer
    /// to the intended assembly, or take smaller steps.
    RedundantRowNotClosed {
        /// The dropped row: `REDUNDANT_LOOP_ROWS[row]` of the generated type names it.
        row: usize,
        /// `|Φ_row|` there (metres or radians, converted to `f64`).
        residual: f64,
    },
    /// The constraint Jacobian of the dependent joints `Φ_p` is singular here (a dead-centre or
    /// change-point configuration): the dependent velocities are not determined. Also the
    /// error of [`contact_dynamics`](crate::floating::contact_dynamics) when the contact rows `J`
    /// are (numerically) linearly dependent, so that the contact forces are not determined.
    SingularConstraint,
    /// The actuators cannot drive the mechanism here: `Sᵀ W⁻¹ S` (actuator map `S`) is singular.
    SingularActuation,
    /// The base orientation of a floating-base configuration is not a unit quaternion:
    /// `|‖(qx, qy, qz, qw)‖ − 1|` exceeds the tolerance of
    /// [`check_configuration`](crate::floating::check_configuration).
    ///
    /// Renormalise with [`floating::normalize`](crate::floating::normalize).
    NotUnitQuaternion {
        /// `‖(qx, qy, qz, qw)‖`, converted to `f64` (NaN when the scalar type cannot say).
        norm: f64,
    },
    /// Inertial parameters that no mass distribution has: the pseudo-inertia of this link (its
    /// index in `LINK_NAMES`) is not positive semidefinite
    /// ([`inertial::check_parameters`](crate::inertial::check_parameters)).
    NonPhysicalInertia {
        /// 0-based index of the first link that fails.
        link: usize,
    },
}

impl fmt::Display for DynamicsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::NotPositiveDefinite { pivot } => write!(
                f,
                "mass matrix is not positive definite (factorisation failed at pivot {pivot})"
            ),
            Self::NonFinite { argument, index } => {
                write!(f, "`{argument}[{index}]` is NaN or infinite")
            }
            Self::NonFiniteAt { argument, index, t } => {
                write!(f, "`{argument}[{index}]` is NaN or infinite at t = {t} s")
            }
            Self::StepSizeUnderflow => f.write_str(
                "adaptive integrator could not meet its tolerance above the minimum step size",
            ),
            Self::MaxStepsExceeded { steps } => write!(
                f,
                "adaptive integrator used its budget of {steps} steps before the end time"
            ),
            Self::LoopNotClosed {
                iterations,
                residual,
                row,
            } => write!(
                f,
                "the loops could not be closed (no assembly found in {iterations} Newton \
                 iterations; max |Φ| = {residual:e}, in loop row {row})"
            ),
            Self::LoopFlipped { row } => write!(
                f,
                "the loop solve reached a configuration with the loop joint of loop row {row} \
                 closed half a turn round; start closer to the assembly"
            ),
            Self::RedundantRowNotClosed { row, residual } => write!(
                f,
                "the loop solve closed the kept loop rows, but redundant row {row} is not closed \
                 (|Φ| = {residual:e}): the solve left the over-constrained branch; start closer \
                 to the assembly"
            ),
            Self::SingularConstraint => f.write_str(
                "the constraints are singular (loop constraints at a dead centre for the dependent \
                 joints, or linearly dependent contact rows)",
            ),
            Self::SingularActuation => {
                f.write_str("the actuators cannot drive the mechanism in this configuration")
            }
            Self::NonPhysicalInertia { link } => write!(
                f,
                "the inertial parameters of link {link} are not physical (its pseudo-inertia [[tr(I)/2·1 − I, m·c], [(m·c)ᵀ, m]] is not positive semidefinite: a negative mass, a first moment without mass, or principal moments that break the triangle inequality)"
            ),
            Self::NotUnitQuaternion { norm } => write!(
                f,
                "a quaternion of the configuration (the base orientation or a spherical joint) is not of unit norm (norm {norm})"
            ),
        }
    }
}

/// `core::error::Error` is `std::error::Error`, so this holds with and without `std`.
impl core::error::Error for DynamicsError {}
