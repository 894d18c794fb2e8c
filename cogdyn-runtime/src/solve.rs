//! Stack-only linear algebra for forward dynamics.

use nalgebra::{SMatrix, SVector};

use crate::{DynamicsError, Real};

/// Solves `H x = rhs` for symmetric positive definite `H` by an in-place square-root-free
/// Cholesky factorisation (`L D Lᵀ`) on the stack; no allocation, no panic.
///
/// Only the lower triangle of `h` is read (`H_ij` for `i ≥ j`); the upper triangle is assumed to
/// mirror it. The factor is computed column by column, with `w_k = L_jk d_k`,
///
/// ```text
/// d_j = H_jj − Σ_{k<j} L_jk w_k,      L_ij = (H_ij − Σ_{k<j} L_ik w_k) / d_j   (i > j),
/// ```
///
/// then `L z = rhs` is solved forwards, `y = D⁻¹ z`, and `Lᵀ x = y` backwards. Cost about
/// `N³/6 + N²` multiply-adds and `N` divisions (one reciprocal per pivot), no square root.
///
/// It is the solve of forward dynamics, `H θ̈ = τ − B`, and names its errors accordingly; it
/// never returns `Ok` with a NaN or infinite entry. The two finiteness checks are `O(N)`
/// each and do not allocate.
///
/// # Errors
/// - [`DynamicsError::NotPositiveDefinite`] with the 0-based pivot `j` when the pivot
///   `d_j = H_jj − Σ L_jk w_k` is `≤ 0`, NaN or infinite (checked first);
/// - [`DynamicsError::NonFinite`] with `argument: "tau"` and the index of the first bad entry
///   when `rhs` (the right-hand side `τ − B`) has a NaN or infinite entry;
/// - [`DynamicsError::NonFinite`] with `argument: "qdd"` when the solution `x = θ̈` overflows
///   (a positive definite but badly conditioned `H`, or a huge `rhs`).
pub fn solve_spd<T: Real, const N: usize>(
    h: &SMatrix<T, N, N>,
    rhs: &SVector<T, N>,
) -> Result<SVector<T, N>, DynamicsError> {
    let factor =
        Ldlt::factor(h, T::zero()).map_err(|pivot| DynamicsError::NotPositiveDefinite { pivot })?;
    crate::check_finite("tau", rhs)?;
    let x = factor.solve(rhs);
    crate::check_finite("qdd", &x)?;
    Ok(x)
}

/// The square-root-free Cholesky factor `H = L D Lᵀ` of a symmetric positive definite matrix,
/// kept for several solves with one factorisation (the contact solve of
/// [`floating::contact_dynamics`](crate::floating::contact_dynamics) needs `H⁻¹ τ` and
/// `H⁻¹ Jᵀ`). It is the factorisation of [`solve_spd`], which is `factor` followed by one
/// `solve`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Ldlt<T, const N: usize> {
    /// Unit lower-triangular `L` in the strict lower triangle (the rest is stale input).
    l: SMatrix<T, N, N>,
    /// `1 / d_j`.
    inv_d: SVector<T, N>,
}

impl<T: Real, const N: usize> Ldlt<T, N> {
    /// Factors `h` (lower triangle read), column by column with `w_k = L_jk d_k`:
    /// `d_j = H_jj − Σ_{k<j} L_jk w_k`, `L_ij = (H_ij − Σ_{k<j} L_ik w_k) / d_j`.
    ///
    /// A pivot is accepted when `d_j > 0`, `d_j` is finite and `d_j > min_ratio · H_jj`
    /// (`min_ratio = 0` is plain positive definiteness; a positive `min_ratio` rejects pivots
    /// at the rounding level of their own diagonal, i.e. rows that are numerically dependent
    /// on the rows before them).
    ///
    /// # Errors
    /// The 0-based row `j` of the first rejected pivot.
    pub(crate) fn factor(h: &SMatrix<T, N, N>, min_ratio: T) -> Result<Self, usize> {
        // H = L D Lᵀ with unit lower-triangular L (overwriting the strict lower triangle of a
        // copy) and D kept as reciprocals: one division per pivot and no square root, which is
        // what a control loop pays for on every call. Positive pivots d_j ⇔ H positive definite.
        let mut l = *h;
        let mut d_all = SVector::<T, N>::zeros();
        let mut inv_d = SVector::<T, N>::zeros();
        let mut w = SVector::<T, N>::zeros();
        for j in 0..N {
            // w_k = L_jk d_k for k < j.
            let mut d = l[(j, j)];
            for k in 0..j {
                w[k] = l[(j, k)] * d_all[k];
                d -= l[(j, k)] * w[k];
            }
            // `!(d > 0)` also catches NaN; an infinite pivot would make the factor meaningless.
            if !(d > T::zero() && d.is_finite() && d > min_ratio * h[(j, j)]) {
                return Err(j);
            }
            let r = T::one() / d;
            d_all[j] = d;
            inv_d[j] = r;
            for i in (j + 1)..N {
                let mut s = l[(i, j)];
                for k in 0..j {
                    s -= l[(i, k)] * w[k];
                }
                l[(i, j)] = s * r;
            }
        }
        Ok(Self { l, inv_d })
    }

    /// `x = H⁻¹ rhs`: `L z = rhs` forwards, `y = D⁻¹ z`, `Lᵀ x = y` backwards. No checks.
    pub(crate) fn solve(&self, rhs: &SVector<T, N>) -> SVector<T, N> {
        let l = &self.l;
        let mut x = *rhs;
        // L z = rhs (unit diagonal), then y = D⁻¹ z.
        for i in 0..N {
            let mut s = x[i];
            for k in 0..i {
                s -= l[(i, k)] * x[k];
            }
            x[i] = s;
        }
        for i in 0..N {
            x[i] *= self.inv_d[i];
        }
        // Lᵀ x = y (unit diagonal).
        for i in (0..N).rev() {
            let mut s = x[i];
            for k in (i + 1)..N {
                s -= l[(k, i)] * x[k];
            }
            x[i] = s;
        }
        x
    }
}

/// Solves `H x = rhs` for a symmetric positive definite `H` with the sparsity of a kinematic
/// tree: `H_ij` (`i < j`) can be non-zero only when coordinate `i` is an ancestor of `j` in
/// `parent` (the joint-space mass matrix of a tree numbered parent-first). No allocation, no
/// panic.
///
/// `parent[k]` is the parent coordinate of `k`, smaller than `k`; any entry that is not (for
/// example `usize::MAX`) makes `k` a root. Only the entries `H_ki` with `i` an ancestor of `k`
/// (and the diagonal) are read. The factorisation is `H = Lᵀ D L`, eliminated from the last row
/// up (Featherstone's `LTDL`, *Rigid Body Dynamics Algorithms*, §6.5), which keeps every zero of
/// the tree's branches zero:
///
/// ```text
/// for k = N−1 … 0:  d_k = H_kk;  for i ancestor of k:  L_ki = H_ki / d_k,
///                                  H_ij −= L_ki H_kj  for j = i and every ancestor of i
/// ```
///
/// then `Lᵀ y = rhs` (from the leaves down), `z = D⁻¹ y`, `L x = z` (from the roots up). Cost
/// about `Σ_k depth_k²/2` multiply-adds: for a chain it is [`solve_spd`]'s, for a branched tree
/// far less. The generated `solve_mass_matrix` of a large mechanism calls it.
///
/// # Errors
/// As [`solve_spd`]: [`DynamicsError::NotPositiveDefinite`] with the row `k` whose pivot is
/// `≤ 0`, NaN or infinite (rows are eliminated from the last one up), then
/// [`DynamicsError::NonFinite`] for a non-finite `rhs` (`"tau"`) or solution (`"qdd"`).
pub fn solve_spd_tree<T: Real, const N: usize>(
    h: &SMatrix<T, N, N>,
    rhs: &SVector<T, N>,
    parent: &[usize; N],
) -> Result<SVector<T, N>, DynamicsError> {
    // The ancestor after `i` on the way to the root, or `None` (a parent not below `i` is none).
    let up = |i: usize| {
        let p = parent[i];
        (p < i).then_some(p)
    };
    let mut a = *h;
    for k in (0..N).rev() {
        let d = a[(k, k)];
        // `!(d > 0)` also catches NaN.
        if !(d > T::zero() && d.is_finite()) {
            return Err(DynamicsError::NotPositiveDefinite { pivot: k });
        }
        let r = T::one() / d;
        let mut i = up(k);
        while let Some(ii) = i {
            let l = a[(k, ii)] * r;
            let mut j = Some(ii);
            while let Some(jj) = j {
                let akj = a[(k, jj)];
                a[(ii, jj)] -= l * akj;
                j = up(jj);
            }
            a[(k, ii)] = l;
            i = up(ii);
        }
    }
    crate::check_finite("tau", rhs)?;
    let mut x = *rhs;
    // Lᵀ y = rhs: a finished y_k goes to its ancestors.
    for k in (0..N).rev() {
        let xk = x[k];
        let mut i = up(k);
        while let Some(ii) = i {
            x[ii] -= a[(k, ii)] * xk;
            i = up(ii);
        }
    }
    for k in 0..N {
        x[k] /= a[(k, k)];
    }
    // L x = z: each x_k from its finished ancestors.
    for k in 0..N {
        let mut s = x[k];
        let mut j = up(k);
        while let Some(jj) = j {
            s -= a[(k, jj)] * x[jj];
            j = up(jj);
        }
        x[k] = s;
    }
    crate::check_finite("qdd", &x)?;
    Ok(x)
}

#[cfg(test)]
mod tests {
    use nalgebra::{Cholesky, SMatrix, SVector};

    use super::solve_spd;
    use crate::DynamicsError;
    use crate::test_models::{Lcg, allocations_in};

    /// Random SPD `A Aᵀ + N·1` against nalgebra's Cholesky.
    fn against_nalgebra<const N: usize>(rng: &mut Lcg) {
        for _ in 0..50 {
            let a = SMatrix::<f64, N, N>::from_fn(|_, _| rng.next());
            let h = a * a.transpose() + SMatrix::<f64, N, N>::identity() * N as f64;
            let rhs = rng.vector::<N>(10.0);
            let x = solve_spd(&h, &rhs).unwrap();
            let reference = Cholesky::new(h).unwrap().solve(&rhs);
            let scale = reference.abs().max().max(1.0);
            assert!((x - reference).abs().max() < 1e-13 * scale, "N = {N}");
            assert!((h * x - rhs).abs().max() < 1e-12 * rhs.abs().max().max(1.0));
        }
    }

    #[test]
    fn matches_nalgebra_cholesky_on_random_spd_matrices() {
        let mut rng = Lcg(42);
        against_nalgebra::<1>(&mut rng);
        against_nalgebra::<2>(&mut rng);
        against_nalgebra::<3>(&mut rng);
        against_nalgebra::<6>(&mut rng);
        against_nalgebra::<7>(&mut rng);
        against_nalgebra::<12>(&mut rng);
    }

    /// A random SPD matrix with the zeros of the tree `parent`: `Σ_k S_k S_kᵀ`-like sums over
    /// root-to-node paths (each `v vᵀ` with `v` supported on one path), plus a diagonal.
    fn tree_spd<const N: usize>(rng: &mut Lcg, parent: &[usize; N]) -> SMatrix<f64, N, N> {
        let mut h = SMatrix::<f64, N, N>::identity() * 0.5;
        for k in 0..N {
            for _ in 0..3 {
                let mut v = SVector::<f64, N>::zeros();
                let mut i = Some(k);
                while let Some(ii) = i {
                    v[ii] = rng.next();
                    i = (parent[ii] < ii).then_some(parent[ii]);
                }
                h += v * v.transpose();
            }
        }
        h
    }

    #[test]
    fn tree_solve_matches_nalgebra_and_keeps_the_zeros() {
        const NONE: usize = usize::MAX;
        let mut rng = Lcg(7);
        // Two branches on a root, one of them forked: 0 → {1 → 2 → {3, 4}, 5 → 6}.
        let parent = [NONE, 0, 1, 2, 2, 0, 5];
        for _ in 0..50 {
            let h = tree_spd(&mut rng, &parent);
            assert_eq!((h[(1, 5)], h[(3, 4)], h[(2, 6)]), (0.0, 0.0, 0.0));
            let rhs = rng.vector::<7>(10.0);
            let x = super::solve_spd_tree(&h, &rhs, &parent).unwrap();
            let reference = Cholesky::new(h).unwrap().solve(&rhs);
            let scale = reference.abs().max().max(1.0);
            assert!((x - reference).abs().max() < 1e-13 * scale);
        }
        // A chain is the dense case; a forest (two roots) works too.
        let chain = [NONE, 0, 1, 2];
        let forest = [NONE, 0, NONE, 2];
        for parent in [chain, forest] {
            let h = tree_spd(&mut rng, &parent);
            let rhs = rng.vector::<4>(3.0);
            let x = super::solve_spd_tree(&h, &rhs, &parent).unwrap();
            assert!((x - solve_spd(&h, &rhs).unwrap()).abs().max() < 1e-13);
        }
        // Errors as solve_spd's: an indefinite matrix, a NaN right-hand side.
        let h = tree_spd(&mut rng, &parent);
        assert_eq!(
            super::solve_spd_tree(&(-h), &SVector::<f64, 7>::zeros(), &parent),
            Err(DynamicsError::NotPositiveDefinite { pivot: 6 })
        );
        let mut rhs = SVector::<f64, 7>::zeros();
        rhs[3] = f64::NAN;
        assert_eq!(
            super::solve_spd_tree(&h, &rhs, &parent),
            Err(DynamicsError::NonFinite {
                argument: "tau",
                index: 3
            })
        );
        // A parent that is not below its child is a root, never an out-of-bounds index.
        let odd = [5, 0, 99, 2, 2, 0, 5];
        let _ = super::solve_spd_tree(&h, &rhs, &odd);
    }

    #[test]
    fn reads_only_the_lower_triangle() {
        let h = SMatrix::<f64, 2, 2>::new(4.0, 1e9, 2.0, 3.0);
        let sym = SMatrix::<f64, 2, 2>::new(4.0, 2.0, 2.0, 3.0);
        let rhs = SVector::<f64, 2>::new(1.0, 2.0);
        assert_eq!(solve_spd(&h, &rhs), solve_spd(&sym, &rhs));
    }

    #[test]
    fn indefinite_and_degenerate_matrices_are_rejected_at_their_pivot() {
        let rhs = SVector::<f64, 3>::new(1.0, 2.0, 3.0);
        let cases: [(SMatrix<f64, 3, 3>, usize); 6] = [
            // Eigenvalues 3, −1, 1: indefinite, fails when 1 − 2² < 0 at pivot 1.
            (
                nalgebra::Matrix3::new(1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0),
                1,
            ),
            (SMatrix::from_diagonal(&SVector::from([1.0, 2.0, -3.0])), 2),
            (SMatrix::zeros(), 0),
            // Positive semi-definite (rank 1): exact zero pivot.
            (SMatrix::from_element(1.0), 1),
            (
                SMatrix::from_diagonal(&SVector::from([f64::NAN, 1.0, 1.0])),
                0,
            ),
            (
                SMatrix::from_diagonal(&SVector::from([1.0, f64::INFINITY, 1.0])),
                1,
            ),
        ];
        for (h, pivot) in cases {
            assert_eq!(
                solve_spd(&h, &rhs),
                Err(DynamicsError::NotPositiveDefinite { pivot }),
                "{h}"
            );
        }
    }

    /// A finite positive definite `H` with a non-finite right-hand side, or a result that
    /// overflows: typed errors, not `Ok` with NaN or ∞ entries.
    #[test]
    fn non_finite_right_hand_side_or_result_is_a_typed_error() {
        let h = SMatrix::<f64, 3, 3>::new(4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0);
        let nf = |argument, index| DynamicsError::NonFinite { argument, index };
        for (rhs, index) in [
            (SVector::from([1.0, 2.0, f64::NAN]), 2),
            (SVector::from([f64::INFINITY, 2.0, 3.0]), 0),
            (SVector::from([1.0, f64::NEG_INFINITY, f64::NAN]), 1),
        ] {
            assert_eq!(solve_spd(&h, &rhs), Err(nf("tau", index)), "{rhs}");
        }
        // Finite rhs, but x₁ = 1e10 / 1e-300 overflows; the back substitution spreads it to x₀
        // (x₀ = 1 − 0·∞ = NaN), the first bad entry.
        let tiny = SMatrix::<f64, 2, 2>::from_diagonal(&SVector::from([1.0, 1e-300]));
        let rhs = SVector::<f64, 2>::new(1.0, 1e10);
        assert_eq!(solve_spd(&tiny, &rhs), Err(nf("qdd", 0)));
        // An indefinite H is still reported at its pivot, before the rhs is looked at.
        let zero = SMatrix::<f64, 3, 3>::zeros();
        assert_eq!(
            solve_spd(&zero, &SVector::from([f64::NAN; 3])),
            Err(DynamicsError::NotPositiveDefinite { pivot: 0 })
        );
    }

    #[test]
    fn works_in_f32_and_does_not_allocate() {
        let h = SMatrix::<f32, 3, 3>::new(4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0);
        let rhs = SVector::<f32, 3>::new(1.0, -1.0, 2.0);
        let (count, x) = allocations_in(|| solve_spd(&h, &rhs).unwrap());
        assert_eq!(count, 0);
        assert!((h * x - rhs).abs().max() < 1e-6);
    }
}
