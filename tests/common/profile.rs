//! The quintic rest-to-rest profile used by every example:
//! `θ(t) = θ0 + (θf − θ0)·s(u)`, `s(u) = 10u³ − 15u⁴ + 6u⁵`, `u = t/T`,
//! with exact derivatives `θ̇ = Δ·s′(u)/T`, `θ̈ = Δ·s″(u)/T²`,
//! `s′ = 30u² − 60u³ + 30u⁴`, `s″ = 60u − 180u² + 120u³`.
#![allow(dead_code)]

/// `[θ, θ̇, θ̈]` at time `t` (held at rest outside `[0, T]`; the profile is C² there).
pub fn quintic(theta0: f64, thetaf: f64, duration: f64, t: f64) -> [f64; 3] {
    let delta = thetaf - theta0;
    let u = (t / duration).clamp(0.0, 1.0);
    let u2 = u * u;
    let u3 = u2 * u;
    let s = u3 * (10.0 - 15.0 * u + 6.0 * u2);
    let ds = 30.0 * u2 * (1.0 - 2.0 * u + u2);
    let dds = 60.0 * u * (1.0 - 3.0 * u + 2.0 * u2);
    [
        theta0 + delta * s,
        delta * ds / duration,
        delta * dds / (duration * duration),
    ]
}

/// `[θ, θ̇, θ̈]` for several joints at once, one `(θ0, θf)` pair per joint.
pub fn quintic_all(profiles: &[(f64, f64)], duration: f64, t: f64) -> Vec<[f64; 3]> {
    profiles
        .iter()
        .map(|&(a, b)| quintic(a, b, duration, t))
        .collect()
}

/// `t_k = k·T/steps`, `k = 0..=steps` (computed as `k as f64 * T / steps as f64`).
pub fn sample_times(duration: f64, steps: usize) -> Vec<f64> {
    (0..=steps)
        .map(|k| k as f64 * duration / steps as f64)
        .collect()
}

/// The examples' sampling: `t = 0, 0.01, …, 1.00` (101 samples, `t_k = k / 100`).
pub fn example_times() -> Vec<f64> {
    sample_times(1.0, 100)
}
