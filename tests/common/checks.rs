//! Comparison helpers shared by the tests of generated code against the references: tolerance
//! checks with a stated scale, finite differences in time, and angle wrapping.
#![allow(dead_code)]

use nalgebra::{DMatrix, SMatrix};
use std::f64::consts::PI;

/// `max |v_k|`.
pub fn max_abs<'a>(v: impl IntoIterator<Item = &'a f64>) -> f64 {
    v.into_iter().fold(0.0, |m, x| m.max(x.abs()))
}

/// `max |a_k − b_k|`.
pub fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len(), "lengths");
    a.iter().zip(b).fold(0.0, |m, (x, y)| m.max((x - y).abs()))
}

/// Asserts `max |a − b| ≤ tol · max(max |b|, floor)`: relative to the largest reference entry
/// (entries that cross zero are not compared to themselves), `floor` guarding references that
/// are all (nearly) zero. Returns the relative error.
pub fn assert_close(a: &[f64], b: &[f64], tol: f64, floor: f64, what: &str) -> f64 {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    assert!(
        a.iter().all(|x| x.is_finite()),
        "{what}: non-finite result {a:?}"
    );
    let scale = max_abs(b).max(floor);
    let err = max_diff(a, b);
    assert!(
        err <= tol * scale,
        "{what}: error {err:e} > {tol:e} × {scale:e}\n  got  {a:?}\n  want {b:?}"
    );
    if scale > 0.0 { err / scale } else { err }
}

/// [`assert_close`] for a fixed-size generated matrix against a dynamic reference.
pub fn assert_close_sm<const R: usize, const C: usize>(
    got: &SMatrix<f64, R, C>,
    want: &DMatrix<f64>,
    tol: f64,
    floor: f64,
    what: &str,
) -> f64 {
    assert_eq!(want.shape(), (R, C), "{what}: shapes");
    assert_close(got.as_slice(), want.as_slice(), tol, floor, what)
}

/// 4th-order central difference of `f` at `t` with step `h` (error `O(h⁴)`).
pub fn fd4(f: &mut impl FnMut(f64) -> f64, t: f64, h: f64) -> f64 {
    (-f(t + 2.0 * h) + 8.0 * f(t + h) - 8.0 * f(t - h) + f(t - 2.0 * h)) / (12.0 * h)
}

/// `x` wrapped into `(−π, π]`.
pub fn wrap(x: f64) -> f64 {
    let y = (x + PI).rem_euclid(2.0 * PI) - PI;
    if y == -PI { PI } else { y }
}

/// `max |wrap(a_k − b_k)|`: angles equal modulo 2π.
pub fn max_angle_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len(), "lengths");
    a.iter()
        .zip(b)
        .fold(0.0, |m, (x, y)| m.max(wrap(x - y).abs()))
}
