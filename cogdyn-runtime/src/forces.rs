//! Applied forces: `Jᵀ f` for point forces and wrenches, spring–dampers, joint friction, and
//! drives (rotor inertia, gear ratio) as a [`Mechanism`] wrapper.
//!
//! # Sign conventions
//!
//! There are two sides of the equation of motion, and each helper says which one it returns:
//!
//! ```text
//! H θ̈ + B + τ_f = τ + Q
//! ```
//!
//! - **Applied** generalized forces `Q` (the force helpers and [`SpringDamper`]) are the
//!   virtual-work image of forces acting *on* the mechanism: `Q = Jᵀ f` for a force `f` applied
//!   at a point whose velocity is `v = J θ̇`. Add them to `τ` (for example in the control
//!   closure of an integrator). The paper's eq. (19) `τ = H θ̈ + B + Jᵀ f_e` writes the force
//!   `f_e` that the end effector exerts *on the environment*, i.e. `f = −f_e`.
//! - **Resistive** torques `τ_f` ([`JointFriction`], and the friction inside [`WithDrives`])
//!   have the sign of `θ̇` and sit beside `B`: the actuators must supply them, and the power
//!   they dissipate is `τ_f · θ̇ ≥ 0`. As an [`Element`] ([`Friction`]) the same law enters on
//!   the applied side, `Q_j = −τ_f(θ̇_j)`.

use nalgebra::{SMatrix, SVector, Vector2, Vector3, Vector6};

use crate::{DynamicsError, Mechanism, Real, solve_spd};

/// Generalized force `Q = Jᵀ f` of a force (or wrench) `f ∈ Rᴿ` acting where the velocity is
/// `v = J θ̇`, `J ∈ Rᴿˣᴺ`. By virtual work `Q · θ̇ = f · v`.
///
/// The named helpers below are this function with the usual row counts.
#[inline]
pub fn generalized_force<T: Real, const R: usize, const N: usize>(
    j: &SMatrix<T, R, N>,
    f: &SVector<T, R>,
) -> SVector<T, N> {
    j.tr_mul(f)
}

/// Planar point force: `Q = Jᵀ f` with `J = ∂p/∂θ ∈ R²ˣᴺ` the Jacobian of the point's position
/// `p = (x, y)` and `f = (f_x, f_y)`.
#[inline]
pub fn planar_point_force<T: Real, const N: usize>(
    j: &SMatrix<T, 2, N>,
    f: &Vector2<T>,
) -> SVector<T, N> {
    generalized_force(j, f)
}

/// Planar wrench `w = (f_x, f_y, m_z)` on a body: `Q = Jᵀ w` with `J ∈ R³ˣᴺ` mapping `θ̇` to
/// `(ẋ, ẏ, φ̇)` of the point where the force acts (rows as in a planar COG Jacobian `G_i`).
/// The moment `m_z` is free; the force acts at that point.
#[inline]
pub fn planar_wrench<T: Real, const N: usize>(
    j: &SMatrix<T, 3, N>,
    w: &Vector3<T>,
) -> SVector<T, N> {
    generalized_force(j, w)
}

/// Spatial point force: `Q = Jᵀ f` with `J = ∂p/∂θ ∈ R³ˣᴺ` and `f ∈ R³`, both in the world frame.
#[inline]
pub fn spatial_point_force<T: Real, const N: usize>(
    j: &SMatrix<T, 3, N>,
    f: &Vector3<T>,
) -> SVector<T, N> {
    generalized_force(j, f)
}

/// Spatial wrench `w = (f, n)` (force, then moment, world frame): `Q = Jᵀ w` with
/// `J = [J_v; J_ω] ∈ R⁶ˣᴺ`, linear rows first, where `J_v θ̇` is the velocity of the point at
/// which `f` acts and `J_ω θ̇` the body's angular velocity (the row order of a spatial COG
/// Jacobian `G_i`). `n` is the moment about that same point.
#[inline]
pub fn spatial_wrench<T: Real, const N: usize>(
    j: &SMatrix<T, 6, N>,
    w: &Vector6<T>,
) -> SVector<T, N> {
    generalized_force(j, w)
}

/// Position, velocity and Jacobian of one point of a link, in `D = 2` (planar) or `D = 3`
/// (spatial) world coordinates: `velocity = J θ̇`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointMotion<T, const D: usize, const N: usize> {
    /// World position `p`.
    pub position: SVector<T, D>,
    /// World velocity `ṗ = J θ̇`.
    pub velocity: SVector<T, D>,
    /// `J = ∂p/∂θ ∈ Rᴰˣᴺ`.
    pub jacobian: SMatrix<T, D, N>,
}

impl<T: Real, const D: usize, const N: usize> PointMotion<T, D, N> {
    /// The point at `position` with Jacobian `jacobian`, moving with `θ̇ = qd`
    /// (`velocity = jacobian · qd`).
    pub fn new(position: SVector<T, D>, jacobian: SMatrix<T, D, N>, qd: &SVector<T, N>) -> Self {
        Self {
            position,
            velocity: jacobian * qd,
            jacobian,
        }
    }
}

/// Linear spring–damper along the line between two points.
///
/// With `d = p_b − p_a`, length `L = |d|`, unit direction `u = d / L` and rate
/// `L̇ = u · (ṗ_b − ṗ_a)`, the tension is
///
/// ```text
/// s = k (L − L₀) + c L̇
/// ```
///
/// and the element pulls `a` by `+s u` and `b` by `−s u`. Its applied generalized force is
/// `Q = s (J_a − J_b)ᵀ u`; its potential energy `½ k (L − L₀)²`; it dissipates `c L̇²`.
/// When the points coincide (`L = 0`) the direction is undefined and the force is zero
/// (no NaN); with `L₀ = 0` the elastic part `k d` is continuous there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpringDamper<T> {
    /// Stiffness `k` (force per length).
    pub stiffness: T,
    /// Damping `c` (force per speed).
    pub damping: T,
    /// Rest length `L₀`.
    pub rest_length: T,
}

impl<T: Real> SpringDamper<T> {
    /// A spring–damper with stiffness `k`, damping `c` and rest length `L₀`.
    pub fn new(stiffness: T, damping: T, rest_length: T) -> Self {
        Self {
            stiffness,
            damping,
            rest_length,
        }
    }

    /// Tension `s = k (L − L₀) + c L̇` (positive when it pulls the ends together).
    #[inline]
    pub fn tension(&self, length: T, length_rate: T) -> T {
        self.stiffness * (length - self.rest_length) + self.damping * length_rate
    }

    /// Force on point `a` for end positions and velocities (`−` of it acts on `b`): `s u`.
    #[inline]
    pub fn force_on_a<const D: usize>(
        &self,
        pa: &SVector<T, D>,
        va: &SVector<T, D>,
        pb: &SVector<T, D>,
        vb: &SVector<T, D>,
    ) -> SVector<T, D> {
        let d = pb - pa;
        let length = d.norm();
        if length > T::zero() {
            let u = d / length;
            let rate = u.dot(&(vb - va));
            u * self.tension(length, rate)
        } else {
            // Coincident points (or a NaN position): no direction, no force.
            SVector::zeros()
        }
    }

    /// Applied generalized force `Q = (J_a − J_b)ᵀ s u` of the element between two points of
    /// the mechanism (of two links, or of one link).
    #[inline]
    pub fn between<const D: usize, const N: usize>(
        &self,
        a: &PointMotion<T, D, N>,
        b: &PointMotion<T, D, N>,
    ) -> SVector<T, N> {
        let f = self.force_on_a(&a.position, &a.velocity, &b.position, &b.velocity);
        (a.jacobian - b.jacobian).tr_mul(&f)
    }

    /// Applied generalized force `Q = J_aᵀ s u` of the element between a point of the mechanism
    /// and a fixed ground anchor.
    #[inline]
    pub fn to_ground<const D: usize, const N: usize>(
        &self,
        a: &PointMotion<T, D, N>,
        anchor: &SVector<T, D>,
    ) -> SVector<T, N> {
        let f = self.force_on_a(&a.position, &a.velocity, anchor, &SVector::zeros());
        a.jacobian.tr_mul(&f)
    }

    /// Elastic energy `½ k (L − L₀)²` stored for ends at `pa` and `pb`.
    #[inline]
    pub fn potential_energy<const D: usize>(&self, pa: &SVector<T, D>, pb: &SVector<T, D>) -> T {
        let stretch = (pb - pa).norm() - self.rest_length;
        T::lit(0.5) * self.stiffness * stretch * stretch
    }
}

/// Viscous plus smoothed Coulomb friction of one joint (resistive side, sign of `θ̇`):
///
/// ```text
/// τ_f(θ̇) = b θ̇ + τ_c tanh(θ̇ / v_s)
/// ```
///
/// `v_s > 0` is the *smoothing velocity*: below it the Coulomb part ramps linearly
/// (`≈ τ_c θ̇ / v_s`), above about `3 v_s` it is within 0.5% of `±τ_c`. The function is smooth,
/// so the error control and order of the integrators see a continuous right-hand side; pick
/// `v_s` well below the speeds of interest (a stiffer ramp forces smaller steps). With
/// `v_s ≤ 0` the ideal `τ_c sign(θ̇)` (zero at rest) is used. There is no stiction: at rest the
/// friction torque is zero.
///
/// Dissipated power `τ_f θ̇ = b θ̇² + τ_c θ̇ tanh(θ̇/v_s) ≥ 0` for `b, τ_c ≥ 0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointFriction<T> {
    /// Viscous coefficient `b` (torque per joint speed).
    pub viscous: T,
    /// Coulomb level `τ_c` (torque).
    pub coulomb: T,
    /// Smoothing velocity `v_s` of the Coulomb part (joint speed).
    pub smoothing_velocity: T,
}

impl<T: Real> JointFriction<T> {
    /// Friction with viscous coefficient `b`, Coulomb level `τ_c` and smoothing velocity `v_s`.
    pub fn new(viscous: T, coulomb: T, smoothing_velocity: T) -> Self {
        Self {
            viscous,
            coulomb,
            smoothing_velocity,
        }
    }

    /// No friction.
    pub fn none() -> Self {
        Self::new(T::zero(), T::zero(), T::zero())
    }

    /// Friction torque `τ_f(θ̇)` (same sign as `θ̇`).
    #[inline]
    pub fn torque(&self, qd: T) -> T {
        let coulomb = if self.smoothing_velocity > T::zero() {
            (qd / self.smoothing_velocity).tanh()
        } else if qd > T::zero() {
            T::one()
        } else if qd < T::zero() {
            -T::one()
        } else {
            T::zero()
        };
        self.viscous * qd + self.coulomb * coulomb
    }
}

/// Friction torques of all joints, `τ_f,i = friction[i].torque(θ̇_i)`.
#[inline]
pub fn joint_friction_torques<T: Real, const N: usize>(
    friction: &[JointFriction<T>; N],
    qd: &SVector<T, N>,
) -> SVector<T, N> {
    SVector::from_fn(|i, _| friction[i].torque(qd[i]))
}

/// Drive of one joint: gearbox ratio `r`, rotor inertia `I_r` and friction.
///
/// Convention: the motor angle is `r θ` (`r = 0` is not allowed), the gearbox is ideal, and the
/// joint-side torque is `τ = r τ_motor` (so `τ_motor = τ / r`). The rotor adds its reflected
/// inertia `r² I_r` to the joint (the rotor's gyroscopic coupling with the carrying link is
/// neglected, as in the usual simplified drive model). The friction is expressed at the joint
/// (output) side as a function of `θ̇`; motor-side friction `τ_fm(ω_m)` maps to
/// `r τ_fm(r θ̇)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointDrive<T> {
    /// Gear ratio `r = ω_motor / θ̇`.
    pub gear_ratio: T,
    /// Rotor inertia `I_r` about the motor axis (motor side).
    pub rotor_inertia: T,
    /// Joint-side friction.
    pub friction: JointFriction<T>,
}

impl<T: Real> JointDrive<T> {
    /// A drive with gear ratio `r`, rotor inertia `I_r` and joint-side friction.
    pub fn new(gear_ratio: T, rotor_inertia: T, friction: JointFriction<T>) -> Self {
        Self {
            gear_ratio,
            rotor_inertia,
            friction,
        }
    }

    /// A direct, massless, frictionless drive (`r = 1`, `I_r = 0`).
    pub fn ideal() -> Self {
        Self::new(T::one(), T::zero(), JointFriction::none())
    }

    /// Reflected inertia `r² I_r` seen at the joint.
    #[inline]
    pub fn reflected_inertia(&self) -> T {
        self.gear_ratio * self.gear_ratio * self.rotor_inertia
    }
}

/// A mechanism with a drive (gear ratio, rotor inertia, friction) on every joint; it is itself a
/// [`Mechanism`], so it plugs into the integrators.
///
/// With `D = diag(r_i² I_r,i)` and `τ_f` the joint friction torques:
///
/// ```text
/// H' = H + D,    B' = B + τ_f(θ̇),    T' = T + ½ θ̇ᵀ D θ̇,    V' = V,    g' = g,
/// τ  = H' θ̈ + B'  (joint-side torque; motor torque τ_motor,i = τ_i / r_i).
/// ```
///
/// Power balance: `τ · θ̇ = dE'/dt + τ_f · θ̇`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WithDrives<M, T, const N: usize> {
    /// The rigid mechanism.
    pub mechanism: M,
    /// One drive per joint, in joint order.
    pub drives: [JointDrive<T>; N],
}

impl<M, T: Real, const N: usize> WithDrives<M, T, N> {
    /// `mechanism` with `drives` on its joints.
    pub fn new(mechanism: M, drives: [JointDrive<T>; N]) -> Self {
        Self { mechanism, drives }
    }

    /// Reflected inertias `r_i² I_r,i`, the diagonal added to `H`.
    #[inline]
    pub fn reflected_inertia(&self) -> SVector<T, N> {
        SVector::from_fn(|i, _| self.drives[i].reflected_inertia())
    }

    /// Joint friction torques `τ_f(θ̇)` (resistive side).
    #[inline]
    pub fn friction_torques(&self, qd: &SVector<T, N>) -> SVector<T, N> {
        SVector::from_fn(|i, _| self.drives[i].friction.torque(qd[i]))
    }

    /// Power dissipated by friction, `τ_f(θ̇) · θ̇`.
    #[inline]
    pub fn friction_power(&self, qd: &SVector<T, N>) -> T {
        self.friction_torques(qd).dot(qd)
    }

    /// Motor torques `τ_motor,i = τ_i / r_i` for joint-side torques `τ`.
    #[inline]
    pub fn motor_torques(&self, tau: &SVector<T, N>) -> SVector<T, N> {
        SVector::from_fn(|i, _| tau[i] / self.drives[i].gear_ratio)
    }

    /// Joint-side torques `τ_i = r_i τ_motor,i`.
    #[inline]
    pub fn joint_torques(&self, motor: &SVector<T, N>) -> SVector<T, N> {
        SVector::from_fn(|i, _| motor[i] * self.drives[i].gear_ratio)
    }

    /// Motor speeds `ω_i = r_i θ̇_i`.
    #[inline]
    pub fn motor_velocities(&self, qd: &SVector<T, N>) -> SVector<T, N> {
        SVector::from_fn(|i, _| qd[i] * self.drives[i].gear_ratio)
    }
}

impl<M: Mechanism<T, N>, T: Real, const N: usize> Mechanism<T, N> for WithDrives<M, T, N> {
    const JOINT_NAMES: [&'static str; N] = M::JOINT_NAMES;

    /// `H + diag(r² I_r)`.
    fn mass_matrix(&self, q: &SVector<T, N>) -> SMatrix<T, N, N> {
        let mut h = self.mechanism.mass_matrix(q);
        for i in 0..N {
            h[(i, i)] += self.drives[i].reflected_inertia();
        }
        h
    }

    /// `B + τ_f(θ̇)`.
    fn bias(&self, q: &SVector<T, N>, qd: &SVector<T, N>) -> SVector<T, N> {
        self.mechanism.bias(q, qd) + self.friction_torques(qd)
    }

    /// `g(θ)` of the mechanism (friction vanishes at rest).
    fn gravity_torques(&self, q: &SVector<T, N>) -> SVector<T, N> {
        self.mechanism.gravity_torques(q)
    }

    /// `τ_mech(θ, θ̇, θ̈) + diag(r² I_r) θ̈ + τ_f(θ̇)`.
    fn inverse_dynamics(
        &self,
        q: &SVector<T, N>,
        qd: &SVector<T, N>,
        qdd: &SVector<T, N>,
    ) -> SVector<T, N> {
        self.mechanism.inverse_dynamics(q, qd, qdd)
            + self.reflected_inertia().component_mul(qdd)
            + self.friction_torques(qd)
    }

    /// `θ̈ = H'⁻¹ (τ − B')` by [`solve_spd`].
    fn forward_dynamics(
        &self,
        q: &SVector<T, N>,
        qd: &SVector<T, N>,
        tau: &SVector<T, N>,
    ) -> Result<SVector<T, N>, DynamicsError> {
        solve_spd(&self.mass_matrix(q), &(tau - self.bias(q, qd)))
    }

    /// `T + ½ Σ r_i² I_r,i θ̇_i²` (rigid links plus spinning rotors).
    fn kinetic_energy(&self, q: &SVector<T, N>, qd: &SVector<T, N>) -> T {
        let rotors = self.reflected_inertia().component_mul(qd).dot(qd);
        self.mechanism.kinetic_energy(q, qd) + T::lit(0.5) * rotors
    }

    /// `V` of the mechanism.
    fn potential_energy(&self, q: &SVector<T, N>) -> T {
        self.mechanism.potential_energy(q)
    }
}

/// An applied element: a generalized force on a mechanism's `N` coordinates from its state,
/// and the potential of its conservative part.
///
/// Elements are the one way applied forces enter the dynamics: [`WithForces`] adds them to a
/// tree, [`Tracking::with_forces`](crate::closed::Tracking::with_forces) to a closed loop (on
/// its tree coordinates, from the assembled state of every joint). Forward dynamics solves
/// `H θ̈ = τ + Q − B`, inverse dynamics returns `τ = H θ̈ + B − Q`, and the energies include
/// `V_e`, so that `τ·θ̇ = dE/dt + P_dissipated`. Tuples of elements and arrays of one kind are
/// elements too (their sum); `()` is none.
///
/// Ready-made: [`JointSpring`] (torsional or linear spring–damper on one coordinate),
/// [`PointSpring`] (a [`SpringDamper`] between two [`End`]s: points of the mechanism given by
/// their position and Jacobian, or fixed anchors). Anything else (contact models, point forces,
/// wrenches) implements the trait with the force helpers above.
pub trait Element<T: Real, const N: usize> {
    /// `true` only for `()`, the absence of elements (lets the closed-loop tracker skip `E`).
    #[doc(hidden)]
    const NONE: bool = false;

    /// Applied generalized force `Q(θ, θ̇)` (the applied side: it adds to `τ`).
    fn force(&self, q: &SVector<T, N>, qd: &SVector<T, N>) -> SVector<T, N>;

    /// [`force`](Self::force), or the reason it cannot be computed: what forward dynamics (and
    /// so every integrator) and the checked inverse dynamics call, so that an element's error
    /// ends the computation with that error. Default: `Ok(force)`.
    ///
    /// # Errors
    /// The element's own (see [`ForceFn`]).
    fn try_force(
        &self,
        q: &SVector<T, N>,
        qd: &SVector<T, N>,
    ) -> Result<SVector<T, N>, DynamicsError> {
        Ok(self.force(q, qd))
    }

    /// Potential `V_e(θ)` of the conservative part, with `Q = −∂V_e/∂θ` at rest; zero for an
    /// element that stores no energy.
    fn potential(&self, _q: &SVector<T, N>) -> T {
        T::zero()
    }
}

impl<T: Real, const N: usize> Element<T, N> for () {
    const NONE: bool = true;

    fn force(&self, _q: &SVector<T, N>, _qd: &SVector<T, N>) -> SVector<T, N> {
        SVector::zeros()
    }
}

impl<T: Real, const N: usize, E: Element<T, N>, const K: usize> Element<T, N> for [E; K] {
    fn force(&self, q: &SVector<T, N>, qd: &SVector<T, N>) -> SVector<T, N> {
        self.iter()
            .fold(SVector::zeros(), |acc, e| acc + e.force(q, qd))
    }
    fn try_force(
        &self,
        q: &SVector<T, N>,
        qd: &SVector<T, N>,
    ) -> Result<SVector<T, N>, DynamicsError> {
        let mut sum = SVector::zeros();
        for e in self {
            sum += e.try_force(q, qd)?;
        }
        Ok(sum)
    }
    fn potential(&self, q: &SVector<T, N>) -> T {
        self.iter().fold(T::zero(), |acc, e| acc + e.potential(q))
    }
}

macro_rules! element_tuple {
    ($($e:ident $i:tt),+) => {
        impl<T: Real, const N: usize, $($e: Element<T, N>),+> Element<T, N> for ($($e,)+) {
            fn force(&self, q: &SVector<T, N>, qd: &SVector<T, N>) -> SVector<T, N> {
                SVector::zeros() $(+ self.$i.force(q, qd))+
            }
            fn try_force(
                &self,
                q: &SVector<T, N>,
                qd: &SVector<T, N>,
            ) -> Result<SVector<T, N>, DynamicsError> {
                Ok(SVector::zeros() $(+ self.$i.try_force(q, qd)?)+)
            }
            fn potential(&self, q: &SVector<T, N>) -> T {
                T::zero() $(+ self.$i.potential(q))+
            }
        }
    };
}
element_tuple!(A 0);
element_tuple!(A 0, B 1);
element_tuple!(A 0, B 1, C 2);
element_tuple!(A 0, B 1, C 2, D 3);

/// An element from a closure of the state that may fail, `Q = f(θ, θ̇)?`: the force callback
/// of a simulation (for a closed loop through
/// [`Tracking::with_forces`](crate::closed::Tracking::with_forces), `θ, θ̇` are every tree
/// joint's, assembled). An error ends forward dynamics, and so the integration, with it; the
/// infallible paths (`inverse_dynamics`, `bias`) see NaN entries instead. It stores no energy.
/// It does not see the time: a force that depends on `t` belongs in the integrator's control
/// closure (for a closed loop [`Tracking::control`](crate::closed::Tracking::control), which
/// receives the assembled state with the time).
#[derive(Clone, Copy, Debug)]
pub struct ForceFn<F>(pub F);

impl<T: Real, const N: usize, F> Element<T, N> for ForceFn<F>
where
    F: Fn(&SVector<T, N>, &SVector<T, N>) -> Result<SVector<T, N>, DynamicsError>,
{
    fn force(&self, q: &SVector<T, N>, qd: &SVector<T, N>) -> SVector<T, N> {
        (self.0)(q, qd).unwrap_or_else(|_| SVector::repeat(T::lit(f64::NAN)))
    }
    fn try_force(
        &self,
        q: &SVector<T, N>,
        qd: &SVector<T, N>,
    ) -> Result<SVector<T, N>, DynamicsError> {
        (self.0)(q, qd)
    }
}

/// The error of a one-coordinate element whose `joint` is not a coordinate (`≥ N`).
fn coordinate_in_range<const N: usize>(joint: usize) -> Result<(), DynamicsError> {
    if joint >= N {
        return Err(DynamicsError::NonFinite {
            argument: "applied",
            index: joint,
        });
    }
    Ok(())
}

/// A spring–damper on one coordinate `θ_j`: `Q_j = −k (θ_j − θ₀) − c θ̇_j`, potential
/// `½ k (θ_j − θ₀)²` (a torsional spring on a revolute joint, a linear one on a prismatic
/// joint).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointSpring<T> {
    /// Index of the coordinate (for a closed loop: of the tree coordinate, `JOINT_NAMES` order).
    pub joint: usize,
    /// Stiffness `k` (torque per radian, or force per metre).
    pub stiffness: T,
    /// Damping `c`.
    pub damping: T,
    /// Rest value `θ₀`.
    pub rest: T,
}

/// A `joint` index out of range (`≥ N`) is an error, not a spring that silently does nothing:
/// `try_force` reports [`DynamicsError::NonFinite`] (`"applied"`, the index), `force` and
/// `potential` are NaN.
impl<T: Real, const N: usize> Element<T, N> for JointSpring<T> {
    fn force(&self, q: &SVector<T, N>, qd: &SVector<T, N>) -> SVector<T, N> {
        if self.joint >= N {
            return SVector::repeat(T::lit(f64::NAN));
        }
        let mut f = SVector::zeros();
        f[self.joint] =
            -self.stiffness * (q[self.joint] - self.rest) - self.damping * qd[self.joint];
        f
    }
    fn try_force(
        &self,
        q: &SVector<T, N>,
        qd: &SVector<T, N>,
    ) -> Result<SVector<T, N>, DynamicsError> {
        coordinate_in_range::<N>(self.joint)?;
        Ok(self.force(q, qd))
    }
    fn potential(&self, q: &SVector<T, N>) -> T {
        if self.joint >= N {
            return T::lit(f64::NAN);
        }
        let x = q[self.joint] - self.rest;
        T::lit(0.5) * self.stiffness * x * x
    }
}

/// [`JointFriction`] on one coordinate `θ_j` as an applied-force element:
/// `Q_j = −τ_f(θ̇_j)`, no potential; it dissipates the power `τ_f(θ̇_j) θ̇_j ≥ 0`.
///
/// For a closed loop the index is a tree coordinate's (`JOINT_NAMES` order), so friction can sit
/// on passive joints as well as on the independent ones:
/// `m.tracking(q0).with_forces([Friction::at(1, JointFriction::new(0.02, 0.1, 0.05))])`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Friction<T> {
    /// Index of the coordinate.
    pub joint: usize,
    /// Its friction law.
    pub friction: JointFriction<T>,
}

impl<T> Friction<T> {
    /// `friction` on coordinate `joint`.
    pub const fn at(joint: usize, friction: JointFriction<T>) -> Self {
        Self { joint, friction }
    }
}

/// As for [`JointSpring`], a `joint` index out of range is an error (`try_force`) or NaN
/// (`force`), never a friction that silently does nothing.
impl<T: Real, const N: usize> Element<T, N> for Friction<T> {
    fn force(&self, _q: &SVector<T, N>, qd: &SVector<T, N>) -> SVector<T, N> {
        if self.joint >= N {
            return SVector::repeat(T::lit(f64::NAN));
        }
        let mut f = SVector::zeros();
        f[self.joint] = -self.friction.torque(qd[self.joint]);
        f
    }
    fn try_force(
        &self,
        q: &SVector<T, N>,
        qd: &SVector<T, N>,
    ) -> Result<SVector<T, N>, DynamicsError> {
        coordinate_in_range::<N>(self.joint)?;
        Ok(self.force(q, qd))
    }
}

/// One end of a [`PointSpring`]: where it is and how it moves.
pub trait End<T: Real, const D: usize, const N: usize> {
    /// Position `p`, Jacobian `J = ∂p/∂θ` (zero for a fixed anchor) at `θ`.
    fn at(&self, q: &SVector<T, N>) -> (SVector<T, D>, SMatrix<T, D, N>);
}

/// A fixed anchor in the world.
impl<T: Real, const D: usize, const N: usize> End<T, D, N> for SVector<T, D> {
    fn at(&self, _q: &SVector<T, N>) -> (SVector<T, D>, SMatrix<T, D, N>) {
        (*self, SMatrix::zeros())
    }
}

/// A point of the mechanism, from its generated kernels, e.g.
/// `|q| (m.tree_point_s(q), m.tree_point_jacobian_s(q))`.
impl<T: Real, const D: usize, const N: usize, F> End<T, D, N> for F
where
    F: Fn(&SVector<T, N>) -> (SVector<T, D>, SMatrix<T, D, N>),
{
    fn at(&self, q: &SVector<T, N>) -> (SVector<T, D>, SMatrix<T, D, N>) {
        self(q)
    }
}

/// A [`SpringDamper`] between two [`End`]s `a` and `b` (points of the mechanism or anchors) in
/// `D = 2` (planar) or `3` (spatial) world coordinates: `Q = (J_a − J_b)ᵀ s u`, potential
/// `½ k (L − L₀)²`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointSpring<T, A, B, const D: usize> {
    /// Stiffness, damping and rest length.
    pub spring: SpringDamper<T>,
    /// End `a`.
    pub a: A,
    /// End `b`.
    pub b: B,
}

impl<T: Real, A, B, const D: usize> PointSpring<T, A, B, D> {
    /// The spring–damper `spring` between `a` and `b`.
    pub fn new(spring: SpringDamper<T>, a: A, b: B) -> Self {
        Self { spring, a, b }
    }
}

impl<T, A, B, const N: usize, const D: usize> Element<T, N> for PointSpring<T, A, B, D>
where
    T: Real,
    A: End<T, D, N>,
    B: End<T, D, N>,
{
    fn force(&self, q: &SVector<T, N>, qd: &SVector<T, N>) -> SVector<T, N> {
        let (pa, ja) = self.a.at(q);
        let (pb, jb) = self.b.at(q);
        let a = PointMotion::new(pa, ja, qd);
        let b = PointMotion::new(pb, jb, qd);
        self.spring.between(&a, &b)
    }
    fn potential(&self, q: &SVector<T, N>) -> T {
        let (pa, pb) = (self.a.at(q).0, self.b.at(q).0);
        self.spring.potential_energy(&pa, &pb)
    }
}

/// A mechanism with applied [`Element`]s: `H θ̈ + B − Q(θ, θ̇) = τ`, energies with `V_e`. A
/// [`Mechanism`], so it plugs into the integrators; the control closure's `τ` comes on top of
/// the elements'.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WithForces<M, E> {
    /// The rigid mechanism.
    pub mechanism: M,
    /// The applied elements.
    pub elements: E,
}

impl<M, E> WithForces<M, E> {
    /// `mechanism` with `elements` applied.
    pub fn new(mechanism: M, elements: E) -> Self {
        Self {
            mechanism,
            elements,
        }
    }
}

impl<M: Mechanism<T, N>, E: Element<T, N>, T: Real, const N: usize> Mechanism<T, N>
    for WithForces<M, E>
{
    const JOINT_NAMES: [&'static str; N] = M::JOINT_NAMES;

    fn mass_matrix(&self, q: &SVector<T, N>) -> SMatrix<T, N, N> {
        self.mechanism.mass_matrix(q)
    }

    /// `B − Q(θ, θ̇)`.
    fn bias(&self, q: &SVector<T, N>, qd: &SVector<T, N>) -> SVector<T, N> {
        self.mechanism.bias(q, qd) - self.elements.force(q, qd)
    }

    /// `g − Q(θ, 0)`: what holds the mechanism still against gravity and the elements.
    fn gravity_torques(&self, q: &SVector<T, N>) -> SVector<T, N> {
        self.mechanism.gravity_torques(q) - self.elements.force(q, &SVector::zeros())
    }

    /// `τ = H θ̈ + B − Q`.
    fn inverse_dynamics(
        &self,
        q: &SVector<T, N>,
        qd: &SVector<T, N>,
        qdd: &SVector<T, N>,
    ) -> SVector<T, N> {
        self.mechanism.inverse_dynamics(q, qd, qdd) - self.elements.force(q, qd)
    }

    /// `θ̈ = H⁻¹ (τ + Q − B)`, through the mechanism's own forward dynamics.
    ///
    /// # Errors
    /// The mechanism's; the elements' ([`Element::try_force`]); [`DynamicsError::NonFinite`]
    /// (`"applied"`) for a non-finite `Q`.
    fn forward_dynamics(
        &self,
        q: &SVector<T, N>,
        qd: &SVector<T, N>,
        tau: &SVector<T, N>,
    ) -> Result<SVector<T, N>, DynamicsError> {
        crate::check_finite("q", q)?;
        crate::check_finite("qd", qd)?;
        let f = self.elements.try_force(q, qd)?;
        crate::check_finite("applied", &f)?;
        self.mechanism.forward_dynamics(q, qd, &(tau + f))
    }

    /// `τ = H θ̈ + B − Q` with every input and `Q` checked.
    ///
    /// # Errors
    /// [`DynamicsError::NonFinite`] for an input or `Q` (`"applied"`); the elements' errors.
    fn inverse_dynamics_checked(
        &self,
        q: &SVector<T, N>,
        qd: &SVector<T, N>,
        qdd: &SVector<T, N>,
    ) -> Result<SVector<T, N>, DynamicsError> {
        let tau = self.mechanism.inverse_dynamics_checked(q, qd, qdd)?;
        let f = self.elements.try_force(q, qd)?;
        crate::check_finite("applied", &f)?;
        Ok(tau - f)
    }

    fn kinetic_energy(&self, q: &SVector<T, N>, qd: &SVector<T, N>) -> T {
        self.mechanism.kinetic_energy(q, qd)
    }

    /// `V + V_e`.
    fn potential_energy(&self, q: &SVector<T, N>) -> T {
        self.mechanism.potential_energy(q) + self.elements.potential(q)
    }
}

#[cfg(test)]
mod tests;
