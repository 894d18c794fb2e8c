//! The rank of loop constraints where the loops are closed, found at expansion time.
//!
//! A row of `Φ(θ) = 0` that vanishes identically is easy to drop; an over-constrained linkage
//! (a parallelogram with a redundant bar, two loops through the same parallel links) has rows
//! that are independent at a generic configuration of the cut tree but dependent wherever the
//! loops are closed. Counting rows would then give too few degrees of freedom (often zero) and
//! a loop solve whose constraint Jacobian is singular everywhere on the manifold.
//!
//! [`assembled_rank`] closes the loops numerically from eight configurations (zero and seven
//! pseudo-random ones; damped Gauss–Newton, i.e. Levenberg–Marquardt, on all rows at once, so
//! redundant rows do no harm) and takes the rank of `Φ_θ` at each that closes. A closed
//! configuration counts if it is regular: closing again from two small random displacements
//! gives the same rank (at a dead centre it does not). Of those, the one of smallest rank
//! (largest mobility: an over-constrained linkage may also close at isolated configurations,
//! where all rows are independent) decides: its rows independent of the rows before them are
//! kept, and must stay so at the two nearby configurations, where every dropped row must
//! depend on them. Rows are compared after scaling each to unit length, with a relative
//! tolerance of 1e-8. Without a regular closed configuration every row is kept.

use crate::sym::{Graph, NodeId};

/// What [`assembled_rank`] found.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Rank {
    /// Indices of the rows kept (ascending).
    pub kept: Vec<usize>,
    /// Indices of the rows dependent on the kept ones wherever the loops were closed.
    pub dropped: Vec<usize>,
    /// How many of the tried configurations closed the loops.
    pub closed: usize,
    /// How many configurations were tried.
    pub tried: usize,
    /// The rank at each regular closed configuration found (isolated ones left out).
    pub ranks: Vec<usize>,
    /// Whether they decided the rows: at least one, all of the same rank (else every row is
    /// kept).
    pub checked: bool,
}

/// The loops' rank at closed configurations (see the module docs): `rows` are `Φ`, `jac` its
/// rows of `∂Φ/∂θ` over `coords`; a closed configuration counts only where every `valid`
/// expression exceeds ½ (a spatial slide or weld not closed turned over); `fixed` gives every
/// other variable a value (parameters at their defaults). With no configuration closing the
/// loops, every row is kept.
pub fn assembled_rank(
    g: &Graph,
    rows: &[NodeId],
    jac: &[Vec<NodeId>],
    valid: &[NodeId],
    coords: &[NodeId],
    fixed: &[(NodeId, f64)],
) -> Rank {
    let (l, n) = (rows.len(), coords.len());
    let all = Rank {
        kept: (0..l).collect(),
        dropped: Vec::new(),
        closed: 0,
        tried: 0,
        ranks: Vec::new(),
        checked: false,
    };
    if l == 0 || n == 0 {
        return all;
    }
    let flat: Vec<NodeId> = rows
        .iter()
        .copied()
        .chain(jac.iter().flatten().copied())
        .collect();
    let eval = |q: &[f64]| -> Option<(Vec<f64>, Vec<Vec<f64>>)> {
        let mut values: Vec<(NodeId, f64)> =
            coords.iter().copied().zip(q.iter().copied()).collect();
        values.extend_from_slice(fixed);
        let v = g.eval_many(&flat, &values);
        if !v.iter().all(|x| x.is_finite()) {
            return None;
        }
        let r = v[..l].to_vec();
        let j = (0..l)
            .map(|i| v[l + i * n..l + (i + 1) * n].to_vec())
            .collect();
        Some((r, j))
    };
    let valid_at = |q: &[f64]| -> bool {
        if valid.is_empty() {
            return true;
        }
        let mut values: Vec<(NodeId, f64)> =
            coords.iter().copied().zip(q.iter().copied()).collect();
        values.extend_from_slice(fixed);
        g.eval_many(valid, &values).iter().all(|&a| a > 0.5)
    };
    let mut seed: u64 = 0x2545_F491_4F6C_DD1D;
    let mut starts: Vec<Vec<f64>> = vec![vec![0.0; n]];
    for _ in 0..7 {
        starts.push(
            (0..n)
                .map(|_| {
                    seed ^= seed << 13;
                    seed ^= seed >> 7;
                    seed ^= seed << 17;
                    ((seed >> 11) as f64 / (1u64 << 53) as f64) * 6.0 - 3.0
                })
                .collect(),
        );
    }
    // (rank, Jacobian rows) of every closed configuration that is regular: closing the loops
    // again from two small random displacements gives the same rank (at a dead centre it
    // does not: the nearby closed configurations have a larger rank).
    type Jacobian = Vec<Vec<f64>>;
    let mut regular: Vec<(usize, Jacobian, Vec<Jacobian>)> = Vec::new();
    let mut closed = 0;
    let tried = starts.len();
    for start in starts {
        let Some(q) = close(&eval, start).filter(|q| valid_at(q)) else {
            continue;
        };
        let Some((_, j)) = eval(&q) else { continue };
        closed += 1;
        let rank = independent_rows(&j).len();
        let mut near = Vec::new();
        for _ in 0..2 {
            let moved: Vec<f64> = q
                .iter()
                .map(|x| {
                    seed ^= seed << 13;
                    seed ^= seed >> 7;
                    seed ^= seed << 17;
                    x + 1e-3 * (((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0)
                })
                .collect();
            if let Some((_, j1)) = close(&eval, moved)
                .filter(|q1| valid_at(q1))
                .and_then(|q1| eval(&q1))
            {
                near.push(j1);
            }
        }
        // An isolated closure (rank = every coordinate) is no branch the mechanism moves on.
        if rank < n && near.len() == 2 && near.iter().all(|j1| independent_rows(j1).len() == rank) {
            regular.push((rank, j, near));
        }
    }
    let ranks: Vec<usize> = regular.iter().map(|r| r.0).collect();
    let undecided = Rank {
        closed,
        tried,
        ranks: ranks.clone(),
        ..all.clone()
    };
    // Every branch found must agree: equal link lengths can give a folded branch of larger
    // mobility than the intended one, and then nothing is dropped.
    if regular.is_empty() || ranks.iter().any(|&r| r != ranks[0]) {
        return undecided;
    }
    let mut kept = independent_rows(&regular[0].1);
    // The kept rows must stay independent at every closure found and near it, and the others
    // depend on them there.
    for (_, j, near) in &regular {
        for j1 in std::iter::once(j).chain(near) {
            let basis: Vec<Vec<f64>> = kept.iter().map(|&k| j1[k].clone()).collect();
            if independent_rows(&basis).len() < kept.len() {
                return undecided;
            }
            for (r, row) in j1.iter().enumerate() {
                if !kept.contains(&r) && !depends(&basis, row) {
                    kept.push(r);
                }
            }
        }
    }
    kept.sort_unstable();
    Rank {
        dropped: (0..l).filter(|r| !kept.contains(r)).collect(),
        kept,
        closed,
        tried,
        ranks,
        checked: true,
    }
}

/// The generated docs' sentence on the rank found; `labels` names every row.
pub fn doc_sentence(r: &Rank, labels: &[String]) -> String {
    let dropped: Vec<String> = r
        .dropped
        .iter()
        .map(|&k| format!("`{}`", labels[k]))
        .collect();
    if !r.checked {
        if r.ranks.len() > 1 {
            return format!(
                "Rank: not decided where the loops close: the regular closed configurations the macro found have ranks {:?} (branches of different mobility), so every row above is kept.",
                r.ranks
            );
        }
        return format!(
            "Rank: not checked where the loops close ({} of the {} configurations the macro tried closed them, none at a regular configuration of a moving branch); the rows above are taken as independent.",
            r.closed, r.tried
        );
    }
    let mut out = format!(
        "Rank of `Φ_θ` where the loops close: {}, the same at the {} regular closed configuration(s) the macro found ({} of the {} it tried closed the loops)",
        r.kept.len(),
        r.ranks.len(),
        r.closed,
        r.tried
    );
    if dropped.is_empty() {
        out.push_str(": no row is redundant.");
    } else {
        out.push_str(&format!(
            "; dropped as dependent on the kept rows there (an over-constrained linkage; the runtime checks them after every solve, `DynamicsError::RedundantRowNotClosed`): {}.",
            dropped.join(", ")
        ));
    }
    out
}

/// Levenberg–Marquardt on `Φ(θ) = 0` from `q`: the closed configuration, or `None` if the
/// residual does not fall below 1e-12 of the Jacobian's scale within 200 iterations.
#[allow(clippy::type_complexity, clippy::needless_range_loop)]
fn close(
    eval: &impl Fn(&[f64]) -> Option<(Vec<f64>, Vec<Vec<f64>>)>,
    mut q: Vec<f64>,
) -> Option<Vec<f64>> {
    let n = q.len();
    let mut mu = 1e-3;
    let (mut r, mut j) = eval(&q)?;
    let scale = j
        .iter()
        .flatten()
        .fold(0.0f64, |m, x| m.max(x.abs()))
        .max(1e-9);
    let norm = |r: &[f64]| r.iter().map(|x| x * x).sum::<f64>();
    for _ in 0..200 {
        if r.iter().all(|x| x.abs() < 1e-12 * scale) {
            return Some(q);
        }
        // (JᵀJ + μ diag(JᵀJ) + μ·scale²) δ = −Jᵀ r.
        let mut a = vec![vec![0.0; n]; n];
        let mut b = vec![0.0; n];
        for (row, &ri) in j.iter().zip(&r) {
            for c in 0..n {
                b[c] -= row[c] * ri;
                for d in 0..n {
                    a[c][d] += row[c] * row[d];
                }
            }
        }
        let f0 = norm(&r);
        let mut stepped = false;
        for _ in 0..30 {
            let mut m = a.clone();
            for c in 0..n {
                m[c][c] += mu * (a[c][c] + scale * scale);
            }
            let Some(d) = solve(m, b.clone()) else {
                mu *= 10.0;
                continue;
            };
            let trial: Vec<f64> = q.iter().zip(&d).map(|(x, dx)| x + dx).collect();
            if let Some((r1, j1)) = eval(&trial)
                && norm(&r1) < f0
            {
                (q, r, j) = (trial, r1, j1);
                mu = (mu * 0.3).max(1e-12);
                stepped = true;
                break;
            }
            mu *= 10.0;
        }
        if !stepped {
            return None;
        }
    }
    r.iter().all(|x| x.abs() < 1e-12 * scale).then_some(q)
}

/// Gaussian elimination with partial pivoting; `None` for a singular system.
#[allow(clippy::needless_range_loop)]
fn solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Option<Vec<f64>> {
    let n = b.len();
    for c in 0..n {
        let p = (c..n).max_by(|&x, &y| a[x][c].abs().total_cmp(&a[y][c].abs()))?;
        if a[p][c] == 0.0 || !a[p][c].is_finite() {
            return None;
        }
        a.swap(c, p);
        b.swap(c, p);
        for r in c + 1..n {
            let f = a[r][c] / a[c][c];
            for k in c..n {
                a[r][k] -= f * a[c][k];
            }
            b[r] -= f * b[c];
        }
    }
    let mut x = vec![0.0; n];
    for c in (0..n).rev() {
        let s: f64 = (c + 1..n).map(|k| a[c][k] * x[k]).sum();
        x[c] = (b[c] - s) / a[c][c];
    }
    Some(x)
}

/// The rows of `j` independent of the rows before them (greedy, in order).
fn independent_rows(j: &[Vec<f64>]) -> Vec<usize> {
    let mut basis: Vec<Vec<f64>> = Vec::new();
    let mut kept = Vec::new();
    for (r, row) in j.iter().enumerate() {
        if !depends(&basis, row) {
            basis.push(row.clone());
            kept.push(r);
        }
    }
    kept
}

/// Whether `row` (scaled to unit length) lies in the span of `basis` to 1e-8: its residual after
/// Gram–Schmidt (twice, for accuracy) against the orthonormalised basis. A zero row depends.
fn depends(basis: &[Vec<f64>], row: &[f64]) -> bool {
    let unit = |v: &[f64]| -> Option<Vec<f64>> {
        let len = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        (len > 0.0 && len.is_finite()).then(|| v.iter().map(|x| x / len).collect())
    };
    let Some(mut x) = unit(row) else {
        return true;
    };
    let mut ortho: Vec<Vec<f64>> = Vec::new();
    for b in basis {
        let mut v = b.clone();
        for _ in 0..2 {
            for o in &ortho {
                let d: f64 = v.iter().zip(o).map(|(a, b)| a * b).sum();
                v.iter_mut().zip(o).for_each(|(a, b)| *a -= d * b);
            }
        }
        if let Some(u) = unit(&v) {
            let len: f64 = v.iter().map(|x| x * x).sum::<f64>().sqrt();
            let orig: f64 = b.iter().map(|x| x * x).sum::<f64>().sqrt();
            if len > 1e-8 * orig {
                ortho.push(u);
            }
        }
    }
    for _ in 0..2 {
        for o in &ortho {
            let d: f64 = x.iter().zip(o).map(|(a, b)| a * b).sum();
            x.iter_mut().zip(o).for_each(|(a, b)| *a -= d * b);
        }
    }
    x.iter().map(|v| v * v).sum::<f64>().sqrt() < 1e-8
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linear_algebra() {
        assert!(depends(&[vec![1.0, 0.0], vec![0.0, 2.0]], &[3.0, 4.0]));
        assert!(!depends(&[vec![1.0, 1.0]], &[1.0, 1.0 + 1e-6]));
        assert!(depends(&[], &[0.0, 0.0]));
        assert_eq!(
            independent_rows(&[vec![1.0, 2.0], vec![2.0, 4.0], vec![0.0, 1.0]]),
            [0, 2]
        );
        let x = solve(vec![vec![2.0, 1.0], vec![1.0, 3.0]], vec![3.0, 5.0]).unwrap();
        assert!((x[0] - 0.8).abs() < 1e-15 && (x[1] - 1.4).abs() < 1e-15);
        assert_eq!(
            solve(vec![vec![1.0, 2.0], vec![2.0, 4.0]], vec![1.0, 1.0]),
            None
        );
    }

    /// A planar double parallelogram written by hand: crank `a`, rocker `d` and a third bar `e`
    /// of length 1 on the ground at x = 0, 1, 2, the coupler joining their tips; tree
    /// coordinates `[θa, θb (coupler relative to the crank), θd, θe]`, loops at the rocker's
    /// and the third bar's tips (2 rows each). Four rows, rank 3 where closed.
    #[test]
    fn double_parallelogram_has_rank_three() {
        let mut g = Graph::new();
        let q: Vec<NodeId> = (0..4).map(|k| g.var(&format!("q{k}"), "q", None)).collect();
        let (sa, ca) = (g.sin(q[0]), g.cos(q[0]));
        let ab = g.add(q[0], q[1]);
        let (sab, cab) = (g.sin(ab), g.cos(ab));
        let mut rows = Vec::new();
        for (k, (x0, len)) in [(1.0, 1.0), (2.0, 2.0)].into_iter().enumerate() {
            // Tip of the coupler at distance `len` along it, minus the tip of the bar at `x0`.
            let (s, c) = (g.sin(q[2 + k]), g.cos(q[2 + k]));
            let cl = g.scale(len, cab);
            let sl = g.scale(len, sab);
            let xc = g.add(ca, cl);
            let yc = g.add(sa, sl);
            let x0 = g.constant(x0);
            let xb = g.add(x0, c);
            rows.push(g.sub(xc, xb));
            rows.push(g.sub(yc, s));
        }
        let jac: Vec<Vec<NodeId>> = rows
            .iter()
            .map(|&r| q.iter().map(|&x| g.diff(r, x)).collect())
            .collect();
        let rank = assembled_rank(&g, &rows, &jac, &[], &q, &[]);
        assert!(rank.closed >= 1, "{rank:?}");
        assert_eq!(rank.kept.len(), 3, "{rank:?}");
        assert_eq!(rank.dropped.len(), 1, "{rank:?}");
        // A single four-bar: full rank.
        let rank = assembled_rank(&g, &rows[..2], &jac[..2], &[], &q[..3], &[(q[3], 0.0)]);
        assert_eq!((rank.kept, rank.dropped), (vec![0, 1], vec![]));
    }
}
