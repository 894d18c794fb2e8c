//! The examples' computations in `f32` (the scalar of a microcontroller) against the same code
//! in `f64`.
//!
//! Errors are relative to the run's peak magnitude, `max_k |x_f32,k − x_f64,k| / max_k |x_f64,k|`:
//!
//! | run | quantity | tolerance |
//! |---|---|---|
//! | two-link, quintic 0 → π/2 in 1 s (paper, g = 0; and g = 9.81) | inverse-dynamics `τ` | 1e-5 |
//! | the same | forward dynamics of the f64 `τ`, `θ̈` | 1e-4 |
//! | four-bar, θD quintic 60° → 120° in 1 s (g = 9.81), loop closed + `inverse_dynamics_at` | `τD` | 2e-3 |
//! | the same | closed tree joints `θ` | 2e-3 rad (absolute) |
//! | the same, f32 loop tolerance 1e-7 instead of the default | `τD`; `θ` | 1e-5; 1e-5 rad |
//! | two-link pendulum (g = 9.81), 1 s of RK4 at 1 ms | `θ`, `θ̇` at the end | 1e-4 |
//! | four-bar on a spring at D, 1 s of RK4 at 1 ms (independent coordinate, loop re-solved) | `θD`, `θ̇D` | 1e-3 |
//!
//! The closed loop is looser with the default options (what `solve` and the `Mechanism` impl
//! use) because the `f32` Newton solve stops at `max |Φ| ≤ 1000 ε`, an absolute 1.2e-4 m, not
//! at the `f32` rounding level; with `assemble_with` and a 1e-7 tolerance it matches `f64` to
//! about 5e-7 rad (and `τD` to 3e-7 of its peak).

use cogdyn::closed::{ClosedMechanism, LoopOptions};
use cogdyn::cog_mechanism;
use cogdyn::integrate::{State, rk4};
use cogdyn::nalgebra::{SVector, Vector1, Vector2, Vector3};
use cogdyn::{Mechanism, Real};

#[path = "shared/mechanisms.rs"]
mod mechanisms;
use mechanisms::FourBar;

cog_mechanism! {
    /// The paper's two-link arm (Fig. 4(a)).
    pub struct TwoLink;
    param g = 0.0;
    gravity: [0.0, -g];
    link link1 { mass: 1.54e-2, inertia: 1.29e-5, cog: [0.05, 0.0] }
    link link2 { mass: 1.54e-2, inertia: 1.29e-5, cog: [0.05, 0.0], points { tip: [0.10, 0.0] } }
    joint th1: revolute { parent: ground, child: link1, at: [0.0, 0.0], active }
    joint th2: revolute { parent: link1, child: link2, at: [0.10, 0.0], active }
}

/// Quintic rest-to-rest `(θ, θ̇, θ̈)` from `a` to `b` in 1 s, the examples' motion.
fn quintic(a: f64, b: f64, t: f64) -> (f64, f64, f64) {
    let d = b - a;
    let s = t * t * t * (10.0 + t * (-15.0 + 6.0 * t));
    let ds = 30.0 * t * t * (1.0 - t) * (1.0 - t);
    let dds = 60.0 * t * (1.0 - t) * (1.0 - 2.0 * t);
    (a + d * s, d * ds, d * dds)
}

/// The examples' samples `t = k/100`, `k = 0..=100`.
fn times() -> impl Iterator<Item = f64> {
    (0..=100).map(|k| k as f64 / 100.0)
}

fn v32<const N: usize>(v: &SVector<f64, N>) -> SVector<f32, N> {
    v.map(|x| x as f32)
}

fn v64<const N: usize>(v: &SVector<f32, N>) -> SVector<f64, N> {
    v.map(f64::from)
}

/// `max |a − b|` and `max |b|` over paired series.
fn deviation<const N: usize>(
    pairs: impl IntoIterator<Item = (SVector<f64, N>, SVector<f64, N>)>,
) -> (f64, f64) {
    pairs.into_iter().fold((0.0, 0.0), |(err, peak), (a, b)| {
        (err.max((a - b).amax()), peak.max(b.amax()))
    })
}

/// `τ` of the two-link quintic (both joints 0 → π/2) in scalar `T`, from `f64` samples.
fn two_link_torques<T: Real>(arm: &TwoLink<T>, convert: impl Fn(f64) -> T) -> Vec<SVector<T, 2>> {
    times()
        .map(|t| {
            let (q, qd, qdd) = quintic(0.0, std::f64::consts::FRAC_PI_2, t);
            let v = |x: f64| Vector2::new(convert(x), convert(x));
            arm.inverse_dynamics(&v(q), &v(qd), &v(qdd))
        })
        .collect()
}

#[test]
fn two_link_inverse_and_forward_dynamics_in_f32() {
    for g in [0.0, 9.81] {
        let arm64 = TwoLink::<f64> { g };
        let arm32 = TwoLink::<f32> { g: g as f32 };
        let tau64 = two_link_torques(&arm64, |x| x);
        let tau32 = two_link_torques(&arm32, |x| x as f32);
        let (err, peak) = deviation(tau32.iter().map(v64).zip(tau64.iter().copied()));
        eprintln!(
            "two-link g = {g}: τ f32 vs f64: max error {err:.3e} N m, peak {peak:.3e} N m, relative {:.3e}",
            err / peak
        );
        assert!(
            err <= 1e-5 * peak,
            "g = {g}: τ relative error {}",
            err / peak
        );

        // Forward dynamics of the f64 torques recovers θ̈ in both precisions.
        let mut pairs = Vec::new();
        for (t, tau) in times().zip(&tau64) {
            let (q, qd, _) = quintic(0.0, std::f64::consts::FRAC_PI_2, t);
            let (q, qd) = (Vector2::new(q, q), Vector2::new(qd, qd));
            let a64 = arm64.forward_dynamics(&q, &qd, tau).unwrap();
            let a32 = arm32
                .forward_dynamics(&v32(&q), &v32(&qd), &v32(tau))
                .unwrap();
            pairs.push((v64(&a32), a64));
        }
        let (err, peak) = deviation(pairs);
        eprintln!(
            "two-link g = {g}: θ̈ f32 vs f64: max error {err:.3e} rad/s², peak {peak:.3e}, relative {:.3e}",
            err / peak
        );
        assert!(
            err <= 1e-4 * peak,
            "g = {g}: θ̈ relative error {}",
            err / peak
        );
    }
}

/// The four-bar example's run in scalar `T`: `(θ of the closed tree, τD)` per sample. The loop
/// is closed warm-started from the last sample (as `solve_from` does) with `options`.
fn four_bar_run<T: Real>(
    linkage: &FourBar<T>,
    options: &LoopOptions<T>,
    convert: impl Fn(f64) -> T,
) -> Vec<(SVector<T, 3>, SVector<T, 1>)> {
    let (start, end) = (60f64.to_radians(), 120f64.to_radians());
    let mut warm = Vector3::new(convert(start), convert(-start), convert(start));
    times()
        .map(|t| {
            let (th, dth, ddth) = quintic(start, end, t);
            let qa = Vector1::new(convert(th));
            let asm = linkage.assemble_with(&qa, &warm, options).unwrap();
            warm = asm.q;
            let tau = linkage
                .inverse_dynamics_at(
                    &asm.q,
                    &Vector1::new(convert(dth)),
                    &Vector1::new(convert(ddth)),
                )
                .unwrap();
            (asm.q, tau)
        })
        .collect()
}

/// `max |τD error| / peak |τD|` and `max |θ error|` of an `f32` run against the `f64` one.
fn four_bar_errors(tolerance32: f32) -> (f64, f64) {
    let run64 = four_bar_run(&FourBar::<f64>::default(), &LoopOptions::default(), |x| x);
    let options = LoopOptions {
        tolerance: tolerance32,
        ..LoopOptions::default()
    };
    let run32 = four_bar_run(&FourBar::<f32>::default(), &options, |x| x as f32);
    let (err, peak) = deviation(run32.iter().zip(&run64).map(|(a, b)| (v64(&a.1), b.1)));
    let (err_q, _) = deviation(run32.iter().zip(&run64).map(|(a, b)| (v64(&a.0), b.0)));
    eprintln!(
        "four-bar, f32 loop tolerance {tolerance32:.1e}: τD max error {err:.3e} N m, \
         peak {peak:.3e} N m, relative {:.3e}; closed θ max error {err_q:.3e} rad",
        err / peak
    );
    (err / peak, err_q)
}

#[test]
fn four_bar_closed_loop_in_f32() {
    // What `solve` does: the default tolerance, 1000 ε = 1.2e-4 (m) in f32.
    let (tau, q) = four_bar_errors(LoopOptions::<f32>::default().tolerance);
    // Measured 6.6e-4 and 6.3e-4 rad: where Newton stops below 1.2e-4 m decides the error.
    assert!(tau <= 2e-3, "τD relative error {tau}");
    assert!(q <= 2e-3, "closed configuration error {q} rad");
    // A tighter f32 tolerance (about 4 ε · 0.2 m) still converges and is far more accurate.
    let (tau, q) = four_bar_errors(1e-7);
    assert!(tau <= 1e-5, "τD relative error {tau}");
    assert!(q <= 1e-5, "closed configuration error {q} rad");
}

/// 1 s of RK4 at 1 ms from `start` under the generalized forces `control`.
fn simulate<T: Real, const N: usize, M: Mechanism<T, N>>(
    mech: &M,
    control: impl FnMut(T, &SVector<T, N>, &SVector<T, N>) -> SVector<T, N>,
    start: State<T, N>,
) -> State<T, N> {
    rk4(mech, control, start, T::lit(1e-3), 1000).unwrap()
}

/// A torsional spring at D, `τ = −k (θD − 90°)`, `k = 20 N m/rad`: the four-bar oscillates
/// about the vertical instead of falling through its change point at θD = 0.
fn spring<T: Real>(_t: T, q: &SVector<T, 1>, _qd: &SVector<T, 1>) -> SVector<T, 1> {
    Vector1::new(-T::lit(20.0) * (q[0] - T::lit(std::f64::consts::FRAC_PI_2)))
}

fn free<T: Real, const N: usize>(_t: T, _q: &SVector<T, N>, _qd: &SVector<T, N>) -> SVector<T, N> {
    SVector::zeros()
}

#[test]
fn simulations_in_f32() {
    // The arm as a double pendulum, released from the horizontal.
    let q0 = Vector2::new(0.0, 0.3);
    let end64 = simulate(
        &TwoLink::<f64> { g: 9.81 },
        free,
        State::new(0.0, q0, Vector2::zeros()),
    );
    let end32 = simulate(
        &TwoLink::<f32> { g: 9.81 },
        free,
        State::new(0.0, v32(&q0), Vector2::zeros()),
    );
    let (eq, pq) = deviation([(v64(&end32.q), end64.q)]);
    let (ev, pv) = deviation([(v64(&end32.qd), end64.qd)]);
    eprintln!(
        "two-link pendulum 1 s RK4: θ error {eq:.3e} rad (peak {pq:.3e}), θ̇ error {ev:.3e} rad/s (peak {pv:.3e})"
    );
    assert!(eq <= 1e-4 * pq && ev <= 1e-4 * pv, "{eq} {ev}");

    // The four-bar on a spring at D, released from rest at θD = 60° under gravity.
    let start = 60f64.to_radians();
    let fb64 = FourBar::<f64>::default();
    let fb32 = FourBar::<f32>::default();
    let end64 = simulate(
        &fb64.tracking(Vector3::new(start, -start, start)),
        spring,
        State::new(0.0, Vector1::new(start), Vector1::zeros()),
    );
    let end32 = simulate(
        &fb32.tracking(v32(&Vector3::new(start, -start, start))),
        spring,
        State::new(0.0, Vector1::new(start as f32), Vector1::zeros()),
    );
    let (eq, pq) = deviation([(v64(&end32.q), end64.q)]);
    let (ev, pv) = deviation([(v64(&end32.qd), end64.qd)]);
    eprintln!(
        "four-bar 1 s RK4: θD error {eq:.3e} rad (peak {pq:.3e}), θ̇D error {ev:.3e} rad/s (peak {pv:.3e})"
    );
    assert!(eq <= 1e-3 * pq && ev <= 1e-3 * pv, "{eq} {ev}");
}
