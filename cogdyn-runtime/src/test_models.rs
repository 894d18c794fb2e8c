//! Hand-written mechanisms (textbook closed forms from the Lagrangian) and test utilities.
//!
//! Angles are measured from the world `x` axis, gravity points along `−y`, as in the paper's
//! two-link example (eqs. 23–24).

use core::alloc::{GlobalAlloc, Layout};
use core::cell::Cell;
use std::alloc::System;

use nalgebra::{SMatrix, SVector, Vector2};

use crate::{DynamicsError, Mechanism, Real, solve_spd};

/// One rigid link on a revolute joint at the origin: mass `m`, COG at distance `lc` from the
/// joint, inertia `i` about the COG.
///
/// COG `p = lc (cos θ, sin θ)`, so `T = ½ (i + m lc²) θ̇²`, `V = m g lc sin θ` and
/// `H = i + m lc²`, `B = g(θ) = m g lc cos θ`.
#[derive(Clone, Copy, Debug)]
pub struct Pendulum<T> {
    pub m: T,
    pub lc: T,
    pub i: T,
    pub g: T,
}

impl<T: Real> Pendulum<T> {
    pub fn new() -> Self {
        Self {
            m: T::lit(1.3),
            lc: T::lit(0.45),
            i: T::lit(0.02),
            g: T::lit(9.81),
        }
    }
}

impl<T: Real> Mechanism<T, 1> for Pendulum<T> {
    const JOINT_NAMES: [&'static str; 1] = ["theta"];

    fn mass_matrix(&self, _q: &SVector<T, 1>) -> SMatrix<T, 1, 1> {
        SMatrix::<T, 1, 1>::new(self.i + self.m * self.lc * self.lc)
    }

    fn bias(&self, q: &SVector<T, 1>, _qd: &SVector<T, 1>) -> SVector<T, 1> {
        self.gravity_torques(q)
    }

    fn gravity_torques(&self, q: &SVector<T, 1>) -> SVector<T, 1> {
        SVector::<T, 1>::new(self.m * self.g * self.lc * q[0].cos())
    }

    fn inverse_dynamics(
        &self,
        q: &SVector<T, 1>,
        qd: &SVector<T, 1>,
        qdd: &SVector<T, 1>,
    ) -> SVector<T, 1> {
        self.mass_matrix(q) * qdd + self.bias(q, qd)
    }

    fn forward_dynamics(
        &self,
        q: &SVector<T, 1>,
        qd: &SVector<T, 1>,
        tau: &SVector<T, 1>,
    ) -> Result<SVector<T, 1>, DynamicsError> {
        solve_spd(&self.mass_matrix(q), &(tau - self.bias(q, qd)))
    }

    fn kinetic_energy(&self, q: &SVector<T, 1>, qd: &SVector<T, 1>) -> T {
        T::lit(0.5) * qd.dot(&(self.mass_matrix(q) * qd))
    }

    fn potential_energy(&self, q: &SVector<T, 1>) -> T {
        self.m * self.g * self.lc * q[0].sin()
    }
}

/// Planar two-link arm with revolute joints (`θ₂` relative to link 1): link `k` has mass `mk`,
/// length `lk`, COG at `lck` from its joint and COG inertia `ik`.
///
/// From `p₁ = lc1 (c₁, s₁)`, `p₂ = l1 (c₁, s₁) + lc2 (c₁₂, s₁₂)`:
///
/// ```text
/// |ṗ₂|² = l1² θ̇₁² + lc2² (θ̇₁ + θ̇₂)² + 2 l1 lc2 c₂ θ̇₁ (θ̇₁ + θ̇₂)
/// T = ½ (m1 lc1² + i1) θ̇₁² + ½ m2 |ṗ₂|² + ½ i2 (θ̇₁ + θ̇₂)²
/// V = (m1 lc1 + m2 l1) g s₁ + m2 lc2 g s₁₂
/// H₁₁ = i1 + i2 + m1 lc1² + m2 (l1² + lc2² + 2 l1 lc2 c₂)
/// H₁₂ = i2 + m2 (lc2² + l1 lc2 c₂),   H₂₂ = i2 + m2 lc2²
/// h = m2 l1 lc2 s₂
/// B₁ = −h (2 θ̇₁ θ̇₂ + θ̇₂²) + g₁,   B₂ = h θ̇₁² + g₂
/// g₁ = (m1 lc1 + m2 l1) g c₁ + m2 lc2 g c₁₂,   g₂ = m2 lc2 g c₁₂
/// ```
#[derive(Clone, Copy, Debug)]
pub struct TwoLinkArm<T> {
    pub m1: T,
    pub m2: T,
    pub l1: T,
    pub l2: T,
    pub lc1: T,
    pub lc2: T,
    pub i1: T,
    pub i2: T,
    pub g: T,
}

impl<T: Real> TwoLinkArm<T> {
    pub fn new() -> Self {
        Self {
            m1: T::lit(1.0),
            m2: T::lit(0.8),
            l1: T::lit(1.0),
            l2: T::lit(0.9),
            lc1: T::lit(0.5),
            lc2: T::lit(0.45),
            i1: T::lit(1.0 / 12.0),
            i2: T::lit(0.8 * 0.81 / 12.0),
            g: T::lit(9.81),
        }
    }

    /// Tip of link 2 (at distance `l2` from joint 2) and its Jacobian `∂p/∂θ`.
    pub fn tip(&self, q: &SVector<T, 2>) -> (Vector2<T>, SMatrix<T, 2, 2>) {
        let (s1, c1) = q[0].sin_cos();
        let (s12, c12) = (q[0] + q[1]).sin_cos();
        let p = Vector2::new(self.l1 * c1 + self.l2 * c12, self.l1 * s1 + self.l2 * s12);
        let j = SMatrix::<T, 2, 2>::new(
            -self.l1 * s1 - self.l2 * s12,
            -self.l2 * s12,
            self.l1 * c1 + self.l2 * c12,
            self.l2 * c12,
        );
        (p, j)
    }

    /// COG of link 1 and its Jacobian.
    pub fn cog1(&self, q: &SVector<T, 2>) -> (Vector2<T>, SMatrix<T, 2, 2>) {
        let (s1, c1) = q[0].sin_cos();
        let p = Vector2::new(self.lc1 * c1, self.lc1 * s1);
        let j = SMatrix::<T, 2, 2>::new(-self.lc1 * s1, T::zero(), self.lc1 * c1, T::zero());
        (p, j)
    }
}

impl<T: Real> Mechanism<T, 2> for TwoLinkArm<T> {
    const JOINT_NAMES: [&'static str; 2] = ["shoulder", "elbow"];

    fn mass_matrix(&self, q: &SVector<T, 2>) -> SMatrix<T, 2, 2> {
        let c2 = q[1].cos();
        let two = T::lit(2.0);
        let h11 = self.i1
            + self.i2
            + self.m1 * self.lc1 * self.lc1
            + self.m2 * (self.l1 * self.l1 + self.lc2 * self.lc2 + two * self.l1 * self.lc2 * c2);
        let h12 = self.i2 + self.m2 * (self.lc2 * self.lc2 + self.l1 * self.lc2 * c2);
        let h22 = self.i2 + self.m2 * self.lc2 * self.lc2;
        SMatrix::<T, 2, 2>::new(h11, h12, h12, h22)
    }

    fn bias(&self, q: &SVector<T, 2>, qd: &SVector<T, 2>) -> SVector<T, 2> {
        let h = self.m2 * self.l1 * self.lc2 * q[1].sin();
        let (w1, w2) = (qd[0], qd[1]);
        let c = SVector::<T, 2>::new(-h * (T::lit(2.0) * w1 * w2 + w2 * w2), h * w1 * w1);
        c + self.gravity_torques(q)
    }

    fn gravity_torques(&self, q: &SVector<T, 2>) -> SVector<T, 2> {
        let c1 = q[0].cos();
        let c12 = (q[0] + q[1]).cos();
        let g2 = self.m2 * self.lc2 * self.g * c12;
        SVector::<T, 2>::new(
            (self.m1 * self.lc1 + self.m2 * self.l1) * self.g * c1 + g2,
            g2,
        )
    }

    fn inverse_dynamics(
        &self,
        q: &SVector<T, 2>,
        qd: &SVector<T, 2>,
        qdd: &SVector<T, 2>,
    ) -> SVector<T, 2> {
        self.mass_matrix(q) * qdd + self.bias(q, qd)
    }

    fn forward_dynamics(
        &self,
        q: &SVector<T, 2>,
        qd: &SVector<T, 2>,
        tau: &SVector<T, 2>,
    ) -> Result<SVector<T, 2>, DynamicsError> {
        solve_spd(&self.mass_matrix(q), &(tau - self.bias(q, qd)))
    }

    fn kinetic_energy(&self, q: &SVector<T, 2>, qd: &SVector<T, 2>) -> T {
        T::lit(0.5) * qd.dot(&(self.mass_matrix(q) * qd))
    }

    fn potential_energy(&self, q: &SVector<T, 2>) -> T {
        let s1 = q[0].sin();
        let s12 = (q[0] + q[1]).sin();
        (self.m1 * self.lc1 + self.m2 * self.l1) * self.g * s1 + self.m2 * self.lc2 * self.g * s12
    }
}

/// A one-joint "mechanism" with a negative mass matrix, to see errors propagate.
pub struct Broken;

impl Mechanism<f64, 1> for Broken {
    const JOINT_NAMES: [&'static str; 1] = ["x"];
    fn mass_matrix(&self, _q: &SVector<f64, 1>) -> SMatrix<f64, 1, 1> {
        SMatrix::<f64, 1, 1>::new(-1.0)
    }
    fn bias(&self, _q: &SVector<f64, 1>, _qd: &SVector<f64, 1>) -> SVector<f64, 1> {
        SVector::zeros()
    }
    fn gravity_torques(&self, _q: &SVector<f64, 1>) -> SVector<f64, 1> {
        SVector::zeros()
    }
    fn inverse_dynamics(
        &self,
        q: &SVector<f64, 1>,
        _qd: &SVector<f64, 1>,
        qdd: &SVector<f64, 1>,
    ) -> SVector<f64, 1> {
        self.mass_matrix(q) * qdd
    }
    fn forward_dynamics(
        &self,
        q: &SVector<f64, 1>,
        qd: &SVector<f64, 1>,
        tau: &SVector<f64, 1>,
    ) -> Result<SVector<f64, 1>, DynamicsError> {
        solve_spd(&self.mass_matrix(q), &(tau - self.bias(q, qd)))
    }
    fn kinetic_energy(&self, _q: &SVector<f64, 1>, qd: &SVector<f64, 1>) -> f64 {
        -0.5 * qd[0] * qd[0]
    }
    fn potential_energy(&self, _q: &SVector<f64, 1>) -> f64 {
        0.0
    }
}

/// Deterministic pseudo-random numbers in `[-1, 1)` (64-bit LCG, high bits).
pub struct Lcg(pub u64);

impl Lcg {
    pub fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }

    pub fn vector<const N: usize>(&mut self, scale: f64) -> SVector<f64, N> {
        SVector::from_fn(|_, _| scale * self.next())
    }
}

/// Global allocator that counts allocations per thread, so parallel tests do not disturb one
/// another's counts.
struct CountingAlloc;

std::thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn bump() {
    // `try_with`: the thread-local has no destructor and never allocates itself.
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

// SAFETY: forwards to the system allocator unchanged; only counts calls.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        bump();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        bump();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        bump();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

/// Number of heap allocations made by `f` on this thread.
pub fn allocations_in<R>(f: impl FnOnce() -> R) -> (usize, R) {
    let before = ALLOCATIONS.with(Cell::get);
    let r = f();
    let after = ALLOCATIONS.with(Cell::get);
    (after - before, r)
}
