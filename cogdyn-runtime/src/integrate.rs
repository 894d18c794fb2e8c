//! Time integrators for `H(θ) θ̈ + B(θ, θ̇) = τ(t, θ, θ̇)`.
//!
//! All integrators work on the first-order system `y = (θ, θ̇)`, `ẏ = (θ̇, θ̈)` with
//! `θ̈ = H⁻¹ (τ − B)` from [`Mechanism::forward_dynamics_checked`], and take the applied generalized
//! forces from a *control* closure `τ = control(t, θ, θ̇)` evaluated at every stage.
//!
//! | method | function | order | force evaluations per step |
//! |---|---|---|---|
//! | semi-implicit (symplectic) Euler | [`semi_implicit_euler`], [`semi_implicit_euler_step`] | 1 | 1 |
//! | classic Runge–Kutta | [`rk4`], [`rk4_step`] | 4 | 4 |
//! | Dormand–Prince 5(4), fixed step | [`dopri5_fixed`], [`dopri5_step`] | 5 (error estimate of order 4) | 6 (FSAL) |
//! | Dormand–Prince 5(4), adaptive | [`dopri5`] | 5, local error ≤ `atol + rtol·|y|` | 6 per attempt (FSAL) |
//!
//! Nothing allocates and nothing panics. Errors end the integration at the stage where they
//! occur, and are returned as follows:
//!
//! - **Non-finite values** are reported with the time at which they were met:
//!   [`DynamicsError::NonFiniteAt`] `{ argument, index, t }`, with `argument` `"q"` or `"qd"` for
//!   the stage state (checked before the control closure is called, so a controller never sees
//!   a NaN state), `"tau"` for the closure's torque, `"qdd"` for a non-finite acceleration, and
//!   `t` the stage time converted to `f64` (the time the closure was called with: for RK4 one of
//!   `t`, `t + h/2`, `t + h/2`, `t + h`; a NaN start state is reported at the start time). The
//!   message reads e.g. "`tau[1]` is NaN or infinite at t = 0.015 s". A NaN never reaches the
//!   factorisation. (The state a step returns is not checked again: should the combination of
//!   finite stages overflow, it is returned, and the next step reports it at its start time.)
//!   The integrators on the manifold of [`floating`](crate::floating) do the same, and also
//!   report a configuration whose quaternion cannot be renormalised as `NonFiniteAt` (`"q"`).
//! - **An error of the control closure** (one returning `Result`, see [`ControlOutput`]) is
//!   returned unchanged, without a time.
//! - **Other errors of forward dynamics** (for example [`DynamicsError::NotPositiveDefinite`],
//!   or a closed mechanism's [`DynamicsError::LoopNotClosed`]) are returned as they occur,
//!   without a time.
//! - The adaptive method reports [`DynamicsError::StepSizeUnderflow`] or
//!   [`DynamicsError::MaxStepsExceeded`] instead of looping forever.
//!
//! The control closure returns anything that is [`ControlOutput`]: a torque `SVector<T, N>`,
//! or `Result<SVector<T, N>, DynamicsError>` to be able to stop the integration:
//!
//! ```
//! # use cogdyn_runtime::integrate::{State, rk4};
//! # use cogdyn_runtime::{DynamicsError, Mechanism, solve_spd};
//! # use nalgebra::{Matrix1, SMatrix, SVector, Vector1};
//! # /// A unit inertia on a frictionless axle.
//! # struct Wheel;
//! # type V = SVector<f64, 1>;
//! # impl Mechanism<f64, 1> for Wheel {
//! #     const JOINT_NAMES: [&'static str; 1] = ["theta"];
//! #     fn mass_matrix(&self, _q: &V) -> SMatrix<f64, 1, 1> { Matrix1::new(1.0) }
//! #     fn bias(&self, _q: &V, _qd: &V) -> V { V::zeros() }
//! #     fn gravity_torques(&self, _q: &V) -> V { V::zeros() }
//! #     fn inverse_dynamics(&self, _q: &V, _qd: &V, qdd: &V) -> V { *qdd }
//! #     fn forward_dynamics(&self, q: &V, qd: &V, tau: &V) -> Result<V, DynamicsError> {
//! #         solve_spd(&self.mass_matrix(q), &(tau - self.bias(q, qd)))
//! #     }
//! #     fn kinetic_energy(&self, _q: &V, qd: &V) -> f64 { 0.5 * qd[0] * qd[0] }
//! #     fn potential_energy(&self, _q: &V) -> f64 { 0.0 }
//! # }
//! let start = State::new(0.0, Vector1::new(0.0), Vector1::new(0.0));
//! // A constant torque on a unit inertia, stopped by the controller once θ̇ exceeds 1 rad/s.
//! let end = rk4(&Wheel, |_t, _q, qd| {
//!     if qd[0] > 1.0 { Err(DynamicsError::SingularActuation) } else { Ok(Vector1::new(2.0)) }
//! }, start, 0.01, 100);
//! assert_eq!(end, Err(DynamicsError::SingularActuation));
//! // A torque that goes NaN at t ≥ 0.0125: reported at RK4's stage time t = 0.01 + 0.005.
//! let late = |t: f64, _q: &SVector<f64, 1>, _qd: &SVector<f64, 1>| {
//!     Vector1::new(if t >= 0.0125 { f64::NAN } else { 0.0 })
//! };
//! let err = rk4(&Wheel, late, start, 0.01, 100).unwrap_err();
//! assert_eq!(err, DynamicsError::NonFiniteAt { argument: "tau", index: 0, t: 0.01 + 0.005 });
//! assert_eq!(err.to_string(), "`tau[0]` is NaN or infinite at t = 0.015 s");
//! ```
//!
//! The control closure may be `FnMut` (to log, or to hold a zero-order-hold command), but the
//! higher-order methods evaluate it at intermediate stage times and states, and their order is
//! only attained when `τ` is a smooth function of `(t, θ, θ̇)`. The adaptive method re-uses the
//! last stage of an accepted step as the first stage of the next one (FSAL), so it assumes the
//! closure returns the same `τ` when called again with the same arguments.
//!
//! Closed-loop mechanisms integrate in their independent coordinates; re-solving the passive
//! joints is the job of the [`Mechanism`] impl. Pass
//! [`ClosedMechanism::tracking`](crate::closed::ClosedMechanism::tracking) to warm-start every
//! solve from the previous stage's (the generated type itself solves each call from its
//! `assembly_mode`, which is deterministic but walks there every time). Its
//! [`control`](crate::closed::Tracking::control) makes the control closure from a closure of the
//! stage's assembled [`JointState`](crate::closed::JointState) (time, `θa`, `θ̇a`, every tree
//! joint's `θ` and `θ̇`, the velocity map), solved once per stage for the closure and forward
//! dynamics together.

use core::cmp::Ordering;

use nalgebra::SVector;

use crate::{DynamicsError, Mechanism, Real, check_finite};

/// State of a mechanism at time `t`: joint positions `q = θ` and velocities `qd = θ̇`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State<T, const N: usize> {
    /// Time.
    pub t: T,
    /// Joint positions `θ`.
    pub q: SVector<T, N>,
    /// Joint velocities `θ̇`.
    pub qd: SVector<T, N>,
}

impl<T: Real, const N: usize> State<T, N> {
    /// The state `(t, θ, θ̇)`.
    pub fn new(t: T, q: SVector<T, N>, qd: SVector<T, N>) -> Self {
        Self { t, q, qd }
    }
}

/// What a control closure may return: a torque, or a torque or an error.
///
/// The integrators take `control: impl FnMut(T, &SVector<T, N>, &SVector<T, N>) -> C` with
/// `C: ControlOutput<T, N>`, so a closure may return
///
/// - [`SVector<T, N>`]: the generalized forces `τ`, always applied;
/// - `Result<SVector<T, N>, DynamicsError>`: `Ok(τ)`, or `Err(e)` to stop the integration with
///   `e`, which the integrator returns unchanged (for example a controller whose own solve
///   failed, or a supervisor that detects a limit violation).
///
/// The closure's argument types are still inferred from the integrator's signature, so
/// `|t, q, qd| …` needs no annotations either way.
///
/// ```
/// use cogdyn_runtime::DynamicsError;
/// use cogdyn_runtime::integrate::ControlOutput;
/// use nalgebra::Vector2;
///
/// let tau = Vector2::new(0.5, -0.5);
/// assert_eq!(tau.into_torque(), Ok(tau));
/// let stop: Result<Vector2<f64>, _> = Err(DynamicsError::SingularActuation);
/// assert_eq!(stop.into_torque(), Err(DynamicsError::SingularActuation));
/// ```
pub trait ControlOutput<T, const N: usize> {
    /// The torque `τ` to apply, or the error that ends the integration.
    ///
    /// # Errors
    /// The closure's own error, unchanged.
    fn into_torque(self) -> Result<SVector<T, N>, DynamicsError>;
}

impl<T, const N: usize> ControlOutput<T, N> for SVector<T, N> {
    #[inline(always)]
    fn into_torque(self) -> Result<SVector<T, N>, DynamicsError> {
        Ok(self)
    }
}

impl<T, const N: usize> ControlOutput<T, N> for Result<SVector<T, N>, DynamicsError> {
    #[inline(always)]
    fn into_torque(self) -> Result<SVector<T, N>, DynamicsError> {
        self
    }
}

/// `t` as an `f64` for an error report: every [`Real`] embeds `f64` (`SupersetOf<f64>`); NaN
/// if a scalar type cannot say.
#[inline]
pub(crate) fn time_to_f64<T: Real>(t: T) -> f64 {
    nalgebra::try_convert::<T, f64>(t).unwrap_or(f64::NAN)
}

/// `e` with the stage time: [`DynamicsError::NonFinite`] becomes
/// [`DynamicsError::NonFiniteAt`] at `t`; every other error is returned as it is.
#[inline]
pub(crate) fn at_time<T: Real>(e: DynamicsError, t: T) -> DynamicsError {
    match e {
        DynamicsError::NonFinite { argument, index } => DynamicsError::NonFiniteAt {
            argument,
            index,
            t: time_to_f64(t),
        },
        e => e,
    }
}

/// `θ̈ = H⁻¹ (τ − B)` with `τ = control(t, θ, θ̇)`, by
/// [`Mechanism::forward_dynamics_checked`].
///
/// The stage state is checked before the closure sees it, so a controller is never called with
/// a NaN or infinite `θ` or `θ̇`. A non-finite state, torque or `θ̈` is reported as
/// [`DynamicsError::NonFiniteAt`] at `t` naming `"q"`, `"qd"`, `"tau"` or `"qdd"` and the
/// first bad entry (`O(N)` checks per stage, no allocation); an error returned by the closure is
/// passed on unchanged.
#[inline]
fn accel<T: Real, const N: usize, C: ControlOutput<T, N>>(
    mech: &impl Mechanism<T, N>,
    control: &mut impl FnMut(T, &SVector<T, N>, &SVector<T, N>) -> C,
    t: T,
    q: &SVector<T, N>,
    qd: &SVector<T, N>,
) -> Result<SVector<T, N>, DynamicsError> {
    check_finite("q", q)
        .and_then(|()| check_finite("qd", qd))
        .map_err(|e| at_time(e, t))?;
    let tau = control(t, q, qd).into_torque()?;
    mech.forward_dynamics_checked(q, qd, &tau)
        .map_err(|e| at_time(e, t))
}

/// Time after `k` steps of `dt` from `t0`, computed as `t0 + k·dt` so that long fixed-step runs
/// do not accumulate rounding in `t`.
#[inline]
fn time_after<T: Real>(t0: T, k: usize, dt: T) -> T {
    t0 + T::lit(k as f64) * dt
}

/// One step of semi-implicit (symplectic) Euler:
///
/// ```text
/// θ̈ₖ = H⁻¹(θₖ) (τ(tₖ, θₖ, θ̇ₖ) − B(θₖ, θ̇ₖ)),   θ̇ₖ₊₁ = θ̇ₖ + h θ̈ₖ,   θₖ₊₁ = θₖ + h θ̇ₖ₊₁.
/// ```
///
/// First order. It is symplectic when `H` is constant (and the forces conservative), so the
/// energy error then stays bounded (`O(h)`) instead of drifting; with configuration-dependent
/// `H` this velocity form is no longer exactly symplectic but still drifts far less than
/// explicit Euler.
///
/// # Errors
/// Any error of [`Mechanism::forward_dynamics_checked`], a non-finite one as
/// [`DynamicsError::NonFiniteAt`] with the stage time; any error of the control closure, unchanged
/// (see the [module docs](self)).
pub fn semi_implicit_euler_step<T: Real, const N: usize, C: ControlOutput<T, N>>(
    mech: &impl Mechanism<T, N>,
    mut control: impl FnMut(T, &SVector<T, N>, &SVector<T, N>) -> C,
    state: &State<T, N>,
    dt: T,
) -> Result<State<T, N>, DynamicsError> {
    let qdd = accel(mech, &mut control, state.t, &state.q, &state.qd)?;
    let qd = state.qd + qdd * dt;
    let q = state.q + qd * dt;
    Ok(State::new(state.t + dt, q, qd))
}

/// `steps` steps of [`semi_implicit_euler_step`] with step `dt`; the final time is
/// `state.t + steps·dt`.
///
/// # Errors
/// The first error of a step: of [`Mechanism::forward_dynamics_checked`], a
/// non-finite one as [`DynamicsError::NonFiniteAt`] with the stage time, or of the control closure,
/// unchanged.
pub fn semi_implicit_euler<T: Real, const N: usize, C: ControlOutput<T, N>>(
    mech: &impl Mechanism<T, N>,
    mut control: impl FnMut(T, &SVector<T, N>, &SVector<T, N>) -> C,
    state: State<T, N>,
    dt: T,
    steps: usize,
) -> Result<State<T, N>, DynamicsError> {
    let t0 = state.t;
    let mut s = state;
    for k in 0..steps {
        s = semi_implicit_euler_step(mech, &mut control, &s, dt)?;
        s.t = time_after(t0, k + 1, dt);
    }
    Ok(s)
}

/// One step of the classic fourth-order Runge–Kutta method on `y = (θ, θ̇)`, `f(t, y) = (θ̇, θ̈)`:
///
/// ```text
/// k₁ = f(t, y),  k₂ = f(t + h/2, y + h/2 k₁),  k₃ = f(t + h/2, y + h/2 k₂),  k₄ = f(t + h, y + h k₃),
/// yₖ₊₁ = y + h/6 (k₁ + 2k₂ + 2k₃ + k₄).
/// ```
///
/// # Errors
/// Any error of [`Mechanism::forward_dynamics_checked`], a non-finite one as
/// [`DynamicsError::NonFiniteAt`] with the stage time; any error of the control closure, unchanged
/// (see the [module docs](self)).
pub fn rk4_step<T: Real, const N: usize, C: ControlOutput<T, N>>(
    mech: &impl Mechanism<T, N>,
    mut control: impl FnMut(T, &SVector<T, N>, &SVector<T, N>) -> C,
    state: &State<T, N>,
    dt: T,
) -> Result<State<T, N>, DynamicsError> {
    let half = dt * T::lit(0.5);
    let (t, q, qd) = (state.t, state.q, state.qd);
    let a1 = accel(mech, &mut control, t, &q, &qd)?;
    let (q2, qd2) = (q + qd * half, qd + a1 * half);
    let a2 = accel(mech, &mut control, t + half, &q2, &qd2)?;
    let (q3, qd3) = (q + qd2 * half, qd + a2 * half);
    let a3 = accel(mech, &mut control, t + half, &q3, &qd3)?;
    let (q4, qd4) = (q + qd3 * dt, qd + a3 * dt);
    let a4 = accel(mech, &mut control, t + dt, &q4, &qd4)?;
    let sixth = dt / T::lit(6.0);
    let two = T::lit(2.0);
    Ok(State::new(
        t + dt,
        q + (qd + (qd2 + qd3) * two + qd4) * sixth,
        qd + (a1 + (a2 + a3) * two + a4) * sixth,
    ))
}

/// `steps` steps of [`rk4_step`] with step `dt`; the final time is `state.t + steps·dt`.
///
/// # Errors
/// The first error of a step: of [`Mechanism::forward_dynamics_checked`], a
/// non-finite one as [`DynamicsError::NonFiniteAt`] with the stage time, or of the control closure,
/// unchanged.
pub fn rk4<T: Real, const N: usize, C: ControlOutput<T, N>>(
    mech: &impl Mechanism<T, N>,
    mut control: impl FnMut(T, &SVector<T, N>, &SVector<T, N>) -> C,
    state: State<T, N>,
    dt: T,
    steps: usize,
) -> Result<State<T, N>, DynamicsError> {
    let t0 = state.t;
    let mut s = state;
    for k in 0..steps {
        s = rk4_step(mech, &mut control, &s, dt)?;
        s.t = time_after(t0, k + 1, dt);
    }
    Ok(s)
}

// Dormand–Prince 5(4) tableau (Dormand & Prince 1980; Hairer, Nørsett & Wanner, Table II.5.2).
// Row i of A holds a_ij for j < i; row 6 equals the 5th-order weights B5, so the 7th stage is
// evaluated at the new solution and is the first stage of the next step (FSAL).
const DP_C: [f64; 7] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0];
const DP_A: [[f64; 6]; 7] = [
    [0.0; 6],
    [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
        0.0,
    ],
    [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
    ],
];
/// `b⁽⁵⁾ − b⁽⁴⁾`: weights of the embedded error estimate `y⁽⁵⁾ − y⁽⁴⁾`.
const DP_E: [f64; 7] = [
    71.0 / 57600.0,
    0.0,
    -71.0 / 16695.0,
    71.0 / 1920.0,
    -17253.0 / 339200.0,
    22.0 / 525.0,
    -1.0 / 40.0,
];

/// Result of one Dormand–Prince step: the 5th-order solution and its embedded local error
/// estimate `y⁽⁵⁾ − y⁽⁴⁾`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dopri5Step<T, const N: usize> {
    /// The 5th-order solution at `t + h`.
    pub state: State<T, N>,
    /// Local error estimate of the positions, `θ⁽⁵⁾ − θ⁽⁴⁾`.
    pub error_q: SVector<T, N>,
    /// Local error estimate of the velocities, `θ̇⁽⁵⁾ − θ̇⁽⁴⁾`.
    pub error_qd: SVector<T, N>,
    /// `θ̈` at the new state (the FSAL stage, with `τ` from the control closure).
    pub qdd: SVector<T, N>,
}

/// One Dormand–Prince step from `(t, q, qd)` with known first stage acceleration `a1`.
/// Six force evaluations.
fn dp_step<T: Real, const N: usize, C: ControlOutput<T, N>>(
    mech: &impl Mechanism<T, N>,
    control: &mut impl FnMut(T, &SVector<T, N>, &SVector<T, N>) -> C,
    state: &State<T, N>,
    a1: &SVector<T, N>,
    h: T,
) -> Result<Dopri5Step<T, N>, DynamicsError> {
    // Stage derivatives: kq[i] = θ̇ at stage i, kv[i] = θ̈ at stage i.
    let mut kq = [SVector::<T, N>::zeros(); 7];
    let mut kv = [SVector::<T, N>::zeros(); 7];
    kq[0] = state.qd;
    kv[0] = *a1;
    let (mut q_new, mut qd_new) = (state.q, state.qd);
    for i in 1..7 {
        let (mut yq, mut yv) = (state.q, state.qd);
        for j in 0..i {
            let a = DP_A[i][j];
            if a != 0.0 {
                let ah = T::lit(a) * h;
                yq += kq[j] * ah;
                yv += kv[j] * ah;
            }
        }
        kv[i] = accel(mech, control, state.t + T::lit(DP_C[i]) * h, &yq, &yv)?;
        kq[i] = yv;
        if i == 6 {
            (q_new, qd_new) = (yq, yv);
        }
    }
    let (mut eq, mut ev) = (SVector::<T, N>::zeros(), SVector::<T, N>::zeros());
    for j in 0..7 {
        let e = DP_E[j];
        if e != 0.0 {
            let eh = T::lit(e) * h;
            eq += kq[j] * eh;
            ev += kv[j] * eh;
        }
    }
    Ok(Dopri5Step {
        state: State::new(state.t + h, q_new, qd_new),
        error_q: eq,
        error_qd: ev,
        qdd: kv[6],
    })
}

/// One Dormand–Prince 5(4) step of size `dt`, with the embedded error estimate.
///
/// Stages `kᵢ = f(t + cᵢh, y + h Σⱼ aᵢⱼ kⱼ)`, `i = 1..7`; the solution is the 5th-order
/// `y⁽⁵⁾ = y + h Σ bᵢ⁽⁵⁾ kᵢ` (equal to the 7th stage point), the error estimate is
/// `h Σ (bᵢ⁽⁵⁾ − bᵢ⁽⁴⁾) kᵢ`. Seven force evaluations (six when chained with FSAL, as
/// [`dopri5_fixed`] and [`dopri5`] do).
///
/// # Errors
/// Any error of [`Mechanism::forward_dynamics_checked`], a non-finite one as
/// [`DynamicsError::NonFiniteAt`] with the stage time; any error of the control closure, unchanged
/// (see the [module docs](self)).
pub fn dopri5_step<T: Real, const N: usize, C: ControlOutput<T, N>>(
    mech: &impl Mechanism<T, N>,
    mut control: impl FnMut(T, &SVector<T, N>, &SVector<T, N>) -> C,
    state: &State<T, N>,
    dt: T,
) -> Result<Dopri5Step<T, N>, DynamicsError> {
    let a1 = accel(mech, &mut control, state.t, &state.q, &state.qd)?;
    dp_step(mech, &mut control, state, &a1, dt)
}

/// `steps` fixed steps of Dormand–Prince (5th-order solution, no error control); the final
/// time is `state.t + steps·dt`. `6·steps + 1` force evaluations.
///
/// # Errors
/// The first error of a step: of [`Mechanism::forward_dynamics_checked`], a
/// non-finite one as [`DynamicsError::NonFiniteAt`] with the stage time, or of the control closure,
/// unchanged.
pub fn dopri5_fixed<T: Real, const N: usize, C: ControlOutput<T, N>>(
    mech: &impl Mechanism<T, N>,
    mut control: impl FnMut(T, &SVector<T, N>, &SVector<T, N>) -> C,
    state: State<T, N>,
    dt: T,
    steps: usize,
) -> Result<State<T, N>, DynamicsError> {
    let t0 = state.t;
    let mut s = state;
    let mut a = accel(mech, &mut control, s.t, &s.q, &s.qd)?;
    for k in 0..steps {
        let step = dp_step(mech, &mut control, &s, &a, dt)?;
        s = step.state;
        s.t = time_after(t0, k + 1, dt);
        a = step.qdd;
    }
    Ok(s)
}

/// Settings of the adaptive [`dopri5`] integrator.
///
/// A step is accepted when the RMS norm of the scaled error estimate is at most one:
///
/// ```text
/// err = √( 1/(2N) Σᵢ ( eᵢ / (atol + rtol · max(|y₀ᵢ|, |y₁ᵢ|)) )² ) ≤ 1,   y = (θ, θ̇),
/// ```
///
/// and the next step is `h · clamp(safety · err^(−1/5), fac_min, fac_max)` (never growing right
/// after a rejection), bounded by `h_max`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dopri5Options<T> {
    /// Relative tolerance (default `1e-6`).
    pub rtol: T,
    /// Absolute tolerance, in the units of `θ` and `θ̇` alike (default `1e-9`).
    pub atol: T,
    /// First step to try; `None` (default) picks one from the derivatives at the start
    /// (Hairer, Nørsett & Wanner, II.4), at the cost of one force evaluation.
    pub h_init: Option<T>,
    /// Minimum step (default `1e-12`): a step rejected at or below it ends the integration with
    /// [`DynamicsError::StepSizeUnderflow`]. The final step may be shorter, to land on `t_end`.
    pub h_min: T,
    /// Maximum step (default `+∞`).
    pub h_max: T,
    /// Budget of attempted (accepted plus rejected) steps per call (default `100 000`).
    pub max_steps: usize,
    /// Safety factor of the step-size controller (default `0.9`).
    pub safety: T,
    /// Smallest factor by which one step may shrink the next (default `0.2`).
    pub fac_min: T,
    /// Largest factor by which one step may grow the next (default `10`).
    pub fac_max: T,
}

impl<T: Real> Default for Dopri5Options<T> {
    fn default() -> Self {
        Self {
            rtol: T::lit(1e-6),
            atol: T::lit(1e-9),
            h_init: None,
            h_min: T::lit(1e-12),
            h_max: T::lit(f64::INFINITY),
            max_steps: 100_000,
            safety: T::lit(0.9),
            fac_min: T::lit(0.2),
            fac_max: T::lit(10.0),
        }
    }
}

/// What one call of [`dopri5`] did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dopri5Stats<T> {
    /// Accepted steps.
    pub accepted: usize,
    /// Rejected steps (error above tolerance, retried with a smaller step).
    pub rejected: usize,
    /// Calls of [`Mechanism::forward_dynamics`] (and of the control closure).
    pub evaluations: usize,
    /// A step size to pass as [`Dopri5Options::h_init`] when continuing from the returned state
    /// (the controller's proposal, before any shortening to land on `t_end`).
    pub next_step: T,
}

/// RMS norm of `e / (atol + rtol·max(|a|, |b|))` over both halves of the state.
fn scaled_rms<T: Real, const N: usize>(
    e: (&SVector<T, N>, &SVector<T, N>),
    a: (&SVector<T, N>, &SVector<T, N>),
    b: (&SVector<T, N>, &SVector<T, N>),
    rtol: T,
    atol: T,
) -> T {
    if N == 0 {
        return T::zero();
    }
    let mut sum = T::zero();
    for i in 0..N {
        let sq = atol + rtol * a.0[i].abs().max(b.0[i].abs());
        let sv = atol + rtol * a.1[i].abs().max(b.1[i].abs());
        let (rq, rv) = (e.0[i] / sq, e.1[i] / sv);
        sum += rq * rq + rv * rv;
    }
    (sum / T::lit((2 * N) as f64)).sqrt()
}

/// Initial step of Hairer, Nørsett & Wanner (II.4, "Starting step size"): `h₀ = 0.01 ‖y‖/‖f‖`,
/// an explicit Euler probe for `‖f′‖`, then `h = min(100 h₀, (0.01 / max(‖f‖, ‖f′‖))^(1/5))`.
fn initial_step<T: Real, const N: usize, C: ControlOutput<T, N>>(
    mech: &impl Mechanism<T, N>,
    control: &mut impl FnMut(T, &SVector<T, N>, &SVector<T, N>) -> C,
    s: &State<T, N>,
    a0: &SVector<T, N>,
    opts: &Dopri5Options<T>,
) -> Result<T, DynamicsError> {
    let y = (&s.q, &s.qd);
    let d0 = scaled_rms(y, y, y, opts.rtol, opts.atol);
    let d1 = scaled_rms((&s.qd, a0), y, y, opts.rtol, opts.atol);
    let small = T::lit(1e-5);
    let mut h0 = if d0 < small || d1 < small {
        T::lit(1e-6)
    } else {
        T::lit(0.01) * d0 / d1
    };
    h0 = h0.min(opts.h_max);
    let (q1, qd1) = (s.q + s.qd * h0, s.qd + a0 * h0);
    let a1 = accel(mech, control, s.t + h0, &q1, &qd1)?;
    let df = (qd1 - s.qd, a1 - a0);
    let d2 = scaled_rms((&df.0, &df.1), y, y, opts.rtol, opts.atol) / h0;
    let dmax = d1.max(d2);
    let h1 = if dmax <= T::lit(1e-15) {
        (h0 * T::lit(1e-3)).max(T::lit(1e-6))
    } else {
        (T::lit(0.01) / dmax).powf(T::lit(0.2))
    };
    let h = (h0 * T::lit(100.0)).min(h1).min(opts.h_max);
    // A NaN here (from a degenerate start) falls back to the minimum step.
    Ok(if h.is_finite() && h > T::zero() {
        h
    } else {
        opts.h_min
    })
}

/// Adaptive Dormand–Prince 5(4) from `state` to exactly `t_end` (forwards in time), with error
/// control by [`Dopri5Options`]; returns the final state (`t = t_end`) and [`Dopri5Stats`].
///
/// Local extrapolation: the 5th-order solution is propagated, the embedded 4th-order one only
/// estimates the error. First-same-as-last: an accepted step's 7th stage is the next step's
/// first, so each attempt costs six force evaluations. If `t_end ≤ state.t` (or is NaN) the
/// state is returned unchanged.
///
/// For a control loop, call it once per control period with `t_end = t + period` and carry
/// [`Dopri5Stats::next_step`] over into [`Dopri5Options::h_init`].
///
/// # Errors
/// - any error of [`Mechanism::forward_dynamics_checked`], a non-finite one as
///   [`DynamicsError::NonFiniteAt`] with the stage time (also of the start-step probe when
///   [`Dopri5Options::h_init`] is `None`: it evaluates the closure at `t + h₀`);
/// - any error of the control closure, unchanged;
/// - [`DynamicsError::StepSizeUnderflow`] when a step at or below `h_min` is rejected, or the
///   step no longer advances `t`;
/// - [`DynamicsError::MaxStepsExceeded`] after `max_steps` attempts.
pub fn dopri5<T: Real, const N: usize, C: ControlOutput<T, N>>(
    mech: &impl Mechanism<T, N>,
    mut control: impl FnMut(T, &SVector<T, N>, &SVector<T, N>) -> C,
    state: State<T, N>,
    t_end: T,
    opts: &Dopri5Options<T>,
) -> Result<(State<T, N>, Dopri5Stats<T>), DynamicsError> {
    let mut stats = Dopri5Stats {
        accepted: 0,
        rejected: 0,
        evaluations: 0,
        next_step: opts.h_init.unwrap_or(opts.h_min),
    };
    // Only forwards; NaN compares as unordered and also returns at once.
    if t_end.partial_cmp(&state.t) != Some(Ordering::Greater) {
        return Ok((state, stats));
    }
    let mut s = state;
    let mut a = accel(mech, &mut control, s.t, &s.q, &s.qd)?;
    stats.evaluations += 1;
    let mut h = match opts.h_init {
        Some(h) => h,
        None => {
            stats.evaluations += 1;
            initial_step(mech, &mut control, &s, &a, opts)?
        }
    };
    h = h.min(opts.h_max).max(opts.h_min);
    let mut last_rejected = false;
    loop {
        if stats.accepted + stats.rejected >= opts.max_steps {
            return Err(DynamicsError::MaxStepsExceeded {
                steps: opts.max_steps,
            });
        }
        let remaining = t_end - s.t;
        // Stretch a step by up to 1% rather than leave a sliver at the end (as DOPRI5 does).
        let last = h * T::lit(1.01) >= remaining;
        let h_try = if last { remaining } else { h };
        let step = dp_step(mech, &mut control, &s, &a, h_try)?;
        stats.evaluations += 6;
        let err = scaled_rms(
            (&step.error_q, &step.error_qd),
            (&s.q, &s.qd),
            (&step.state.q, &step.state.qd),
            opts.rtol,
            opts.atol,
        );
        // err^(−1/5) is +∞ for err = 0 and NaN for non-finite err; both are clamped below.
        let raw = opts.safety * err.powf(T::lit(-0.2));
        if err <= T::one() {
            stats.accepted += 1;
            // Accepted: err ∈ [0, 1], so `raw` is finite or +∞ (err = 0).
            let mut fac = raw.min(opts.fac_max).max(opts.fac_min);
            if last_rejected {
                fac = fac.min(T::one());
            }
            last_rejected = false;
            let h_new = (h_try * fac).min(opts.h_max).max(opts.h_min);
            s = step.state;
            a = step.qdd;
            if last {
                s.t = t_end;
                stats.next_step = if h_try < h { h } else { h_new };
                return Ok((s, stats));
            }
            h = h_new;
        } else {
            stats.rejected += 1;
            last_rejected = true;
            if h_try <= opts.h_min {
                return Err(DynamicsError::StepSizeUnderflow);
            }
            let fac = if raw.is_finite() {
                raw.min(T::one()).max(opts.fac_min)
            } else {
                opts.fac_min
            };
            h = (h_try * fac).max(opts.h_min);
            // The step no longer advances t (rounding at large t), or h is NaN.
            if (s.t + h).partial_cmp(&s.t) != Some(Ordering::Greater) {
                return Err(DynamicsError::StepSizeUnderflow);
            }
        }
    }
}

#[cfg(test)]
mod tests;
