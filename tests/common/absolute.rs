//! Lagrange multipliers in absolute coordinates (Haug, *Computer Aided Kinematics and Dynamics of
//! Mechanical Systems*): a second, independent reference for trees, closed loops and redundant
//! actuation.
//!
//! # Coordinates and constraints
//! Link i has `q_i = (x_i, y_i, φ_i)`, its COG position and absolute angle; `q` stacks them
//! (`q[3i..3i+3]`). Every joint, tree or loop-closing, becomes a *pair* between side a and side b
//! (ground: fixed world frame) with a point `s_a` on a and `s_b` on b:
//!
//! - revolute: 2 rows `p_b − p_a = 0`;
//! - prismatic: 2 rows, `φ_b − φ_a − angle = 0` and `n·(p_b − p_a) = 0`, `n = R(φ_a)·perp(axis_a)`;
//! - driving rows, one per active joint (tree joints in index order, then loop joints in index
//!   order): `θ_j(q) − θ_j(t) = 0` with the joint coordinate `θ_j(q) = φ_b − φ_a − angle`
//!   (revolute) or `(p_b − p_a)·u/|u|²`, `u = R(φ_a)·axis_a` (prismatic).
//!
//! A tree joint `parent → child` is the pair a = parent, `s_a = at`, b = child, `s_b` = the child
//! frame origin, `axis_a = R(angle)·axis`.
//!
//! The Jacobian `Φ_q` and `γ` (with `Φ_q q̈ = γ`, `γ = −(Φ_q q̇)_q q̇ − Φ_tt`) are written out by
//! hand: for a point `p = r + R(φ)s'`, `∂p/∂φ = perp(w)` with `w = R(φ)s'`, and
//! `p̈ = r̈ + perp(w)φ̈ − wφ̇²`; for a projection `f = v·d` with `v = R(φ_a)v'`, `d = p_b − p_a`,
//! `f̈ = Φ_q q̈ + c`, `c = −φ̇_a² v·d + 2φ̇_a perp(v)·ḋ + v·(w_a φ̇_a² − w_b φ̇_b²)`.
//!
//! # Dynamics and sign convention
//! `M q̈ − Q = Φ_qᵀ λ`, `M = diag(m, m, I)` per link, `Q = (m g, 0)` per link. With this sign,
//! `Φ_qᵀλ` is the generalised force the joints exert on the links, so:
//!
//! - an actuator effort is `τ_j = λ` of its driving row: the torque the actuator applies to the
//!   distal link (side b), positive CCW (reaction −τ on side a), or for a prismatic joint the
//!   effort conjugate to its coordinate (`f·u`, the force along the axis for a unit axis);
//! - a joint reaction ([`Reaction`]) is the force side a exerts on side b at b's joint point,
//!   world frame, plus (prismatic only) the couple on b; the actuator effort is not included.
//!
//! # Applied elements and simulation
//! [`PointSpring`] (a linear spring–damper between two points) and [`JointSpring`] (a torsional
//! one on a revolute joint) are written directly in absolute coordinates:
//! [`AbsModel::applied_force`] gives their generalised force `Q_e` (per link the force and its
//! moment about the COG, on the same side as gravity), [`AbsModel::elements_potential`] their
//! potential and [`AbsModel::dissipated_power`] their dampers' power. [`AbsModel::simulate`]
//! integrates `M q̈ − Φ_jᵀ μ = Q + Q_e + Φ_dᵀ τ`, `Φ_j q̈ = γ_j` by classical RK4 on `(q, q̇)`
//! with a coordinate projection onto `Φ_j = 0`, `Φ_q q̇ = 0` after every step.
//!
//! # Redundant actuation
//! With more driving rows than the mobility, `Φ_qᵀ λ = M q̈ − Q` has a family of solutions
//! `λ = λ_p + N z` (`λ_p` the minimum-norm solution and `N` an orthonormal basis of
//! `null(Φ_qᵀ)`, both from one SVD of `[Φ_q 0]`, `Φ_q` padded with zero columns to a square
//! matrix so that U is complete). [`AbsModel::inverse_dynamics`]
//! picks `z` minimising `Σ_j w_j τ_j²` over the driving rows (SVD least squares of
//! `W^{1/2} N_d z = −W^{1/2} λ_{p,d}`), then, among what is left (statically indeterminate
//! reactions), the minimum-Euclidean-norm `λ`. This equals `τ = W⁻¹S(SᵀW⁻¹S)⁻¹τ_indep` of
//! `DESIGN.md` §2. The preload directions (actuator efforts that move nothing) span the driving
//! rows of `N`; they are returned orthonormalised.
#![allow(dead_code)]

use super::model::*;
use super::profile::quintic_all;
use nalgebra::{DMatrix, DVector};

/// Failure of a reference computation (never a silent NaN).
#[derive(Clone, Debug, PartialEq)]
pub enum RefError {
    /// Newton did not reach a zero residual (the configuration cannot be assembled, or the guess
    /// is too far).
    NotConverged { iterations: usize, residual: f64 },
    /// `Φ_q` has rank below the number of coordinates: a singular configuration, or too few
    /// drives to fix the motion.
    RankDeficient { rank: usize, needed: usize },
    /// A linear system has no exact solution (e.g. inconsistent redundant drive rates).
    Inconsistent { residual: f64 },
}

/// A kinematic state in absolute coordinates (3 per link).
#[derive(Clone, Debug, PartialEq)]
pub struct AbsState {
    pub q: DVector<f64>,
    pub qd: DVector<f64>,
    pub qdd: DVector<f64>,
}

/// Constraint force of one joint: what side a exerts on side b, world frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Reaction {
    /// Force on b, applied at `point`.
    pub force: V2,
    /// Couple on b (prismatic joints; 0 for revolute).
    pub moment: f64,
    /// World position of b's joint point.
    pub point: V2,
}

/// Result of [`AbsModel::inverse_dynamics`].
#[derive(Clone, Debug, PartialEq)]
pub struct AbsDynamics {
    /// Actuator efforts, one per active joint (order of [`AbsModel::active_joints`]).
    pub tau: Vec<f64>,
    /// Reaction of every tree joint (index of `joints`).
    pub reactions_tree: Vec<Reaction>,
    /// Reaction of every loop joint (index of `loops`).
    pub reactions_loop: Vec<Reaction>,
    /// All multipliers: 2 rows per joint (tree joints, then loop joints), then the driving rows.
    pub lambda: DVector<f64>,
    /// Orthonormal basis (n_active × k) of actuator preloads that move nothing; k = 0 unless the
    /// actuation is redundant.
    pub actuator_null_space: DMatrix<f64>,
}

/// Values of every joint coordinate (or its rate/acceleration).
#[derive(Clone, Debug, PartialEq)]
pub struct JointValues {
    pub tree: Vec<f64>,
    pub loops: Vec<f64>,
}

/// Which joint.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointId {
    Tree(usize),
    Loop(usize),
}

/// One sample of [`AbsModel::track_quintic`].
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    pub t: f64,
    /// `[θ, θ̇, θ̈]` of every active joint.
    pub drive: Vec<[f64; 3]>,
    pub state: AbsState,
    pub dynamics: AbsDynamics,
}

#[derive(Clone, Copy, Debug)]
struct Pair {
    a: Option<usize>,
    /// Joint point on a relative to a's COG, a's frame (world point if a is ground).
    sa: V2,
    b: Option<usize>,
    sb: V2,
    offset: f64,
    /// Prismatic axis in a's frame.
    axis: Option<V2>,
    active: bool,
}

/// `Φ̈_row = ja·q̈_a + jb·q̈_b + c`; `val` the row's value.
#[derive(Clone, Copy, Debug)]
struct Row {
    val: f64,
    a: Option<usize>,
    ja: [f64; 3],
    b: Option<usize>,
    jb: [f64; 3],
    c: f64,
}

/// Newton iteration bound of [`AbsModel::assemble`].
pub const ASSEMBLY_MAX_ITER: usize = 100;
/// Relative singular-value threshold below which `Φ_q` is called rank deficient.
pub const RANK_TOL: f64 = 1e-9;

/// A mechanism in absolute coordinates.
#[derive(Clone, Debug)]
pub struct AbsModel {
    pub links: Vec<RefLink>,
    pub joints: Vec<RefJoint>,
    pub loops: Vec<RefLoopJoint>,
    pub gravity: V2,
    pairs: Vec<Pair>,
    /// Pair indices of the active joints, in driving-row order.
    active: Vec<usize>,
}

fn body(q: &DVector<f64>, i: Option<usize>) -> (V2, f64) {
    match i {
        None => ([0.0, 0.0], 0.0),
        Some(i) => ([q[3 * i], q[3 * i + 1]], q[3 * i + 2]),
    }
}

/// `A x = b` in the least-squares, minimum-norm sense (SVD, relative cut 1e-13).
fn lstsq(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    if a.nrows() == 0 || a.ncols() == 0 {
        return DMatrix::zeros(a.ncols(), b.ncols());
    }
    let svd = a.clone().svd(true, true);
    let smax = svd.singular_values.max();
    svd.solve(b, smax * 1e-13).expect("u and v computed")
}

fn lstsq_v(a: &DMatrix<f64>, b: &DVector<f64>) -> DVector<f64> {
    let x = lstsq(a, &DMatrix::from_column_slice(b.len(), 1, b.as_slice()));
    DVector::from_column_slice(x.as_slice())
}

/// Rank with the relative threshold [`RANK_TOL`].
fn rank(a: &DMatrix<f64>) -> usize {
    if a.nrows() == 0 || a.ncols() == 0 {
        return 0;
    }
    let sv = a.clone().singular_values();
    let smax = sv.max();
    sv.iter().filter(|&&s| s > smax * RANK_TOL).count()
}

/// Orthonormal basis (ncols × k) of `{x : A x = 0}`.
fn null_space(a: &DMatrix<f64>) -> DMatrix<f64> {
    let c = a.ncols();
    if c == 0 {
        return DMatrix::zeros(0, 0);
    }
    let r = a.nrows().max(c);
    let mut sq = DMatrix::zeros(r, c);
    sq.rows_mut(0, a.nrows()).copy_from(a);
    let svd = sq.svd(false, true);
    let smax = svd.singular_values.max();
    let vt = svd.v_t.expect("v computed");
    let cols: Vec<DVector<f64>> = (0..c)
        .filter(|&i| smax == 0.0 || svd.singular_values[i] <= smax * RANK_TOL)
        .map(|i| vt.row(i).transpose())
        .collect();
    if cols.is_empty() {
        DMatrix::zeros(c, 0)
    } else {
        DMatrix::from_columns(&cols)
    }
}

/// Orthonormal basis of the column space of `a`.
fn range_space(a: &DMatrix<f64>) -> DMatrix<f64> {
    if a.nrows() == 0 || a.ncols() == 0 {
        return DMatrix::zeros(a.nrows(), 0);
    }
    let svd = a.clone().svd(true, false);
    let smax = svd.singular_values.max();
    let u = svd.u.expect("u computed");
    let cols: Vec<DVector<f64>> = (0..svd.singular_values.len())
        .filter(|&i| svd.singular_values[i] > smax * RANK_TOL)
        .map(|i| u.column(i).into_owned())
        .collect();
    if cols.is_empty() {
        DMatrix::zeros(a.nrows(), 0)
    } else {
        DMatrix::from_columns(&cols)
    }
}

/// One SVD of a system matrix, reused for several right-hand sides (generic nalgebra code is
/// instantiated in the test crate, unoptimised, so SVDs are what costs time here).
struct Factor {
    a: DMatrix<f64>,
    svd: nalgebra::SVD<f64, nalgebra::Dyn, nalgebra::Dyn>,
    rank: usize,
}

impl Factor {
    fn new(a: DMatrix<f64>) -> Self {
        let svd = a.clone().svd(true, true);
        let smax = svd.singular_values.max();
        let rank = svd
            .singular_values
            .iter()
            .filter(|&&s| s > smax * RANK_TOL)
            .count();
        Factor { a, svd, rank }
    }

    /// The exact solution of `A X = B` (full column rank and consistency checked).
    fn solve(&self, b: &DMatrix<f64>) -> Result<DMatrix<f64>, RefError> {
        let n = self.a.ncols();
        if self.rank < n {
            return Err(RefError::RankDeficient {
                rank: self.rank,
                needed: n,
            });
        }
        let smax = self.svd.singular_values.max();
        let x = self.svd.solve(b, smax * 1e-13).expect("u and v computed");
        let residual = (&self.a * &x - b).norm();
        let scale = b.norm() + self.a.norm() * x.norm();
        if residual > 1e-9 * scale.max(f64::MIN_POSITIVE) {
            return Err(RefError::Inconsistent { residual });
        }
        Ok(x)
    }

    fn solve_v(&self, b: &DVector<f64>) -> Result<DVector<f64>, RefError> {
        let x = self.solve(&DMatrix::from_column_slice(b.len(), 1, b.as_slice()))?;
        Ok(DVector::from_column_slice(x.as_slice()))
    }
}

impl AbsModel {
    /// Builds the constraint pairs. `joints` need not cover every link (then
    /// [`AbsModel::pose_from_tree`] is unavailable).
    pub fn new(
        links: Vec<RefLink>,
        joints: Vec<RefJoint>,
        loops: Vec<RefLoopJoint>,
        gravity: V2,
    ) -> Self {
        let n = links.len();
        let local = |side: Option<usize>, p: V2| match side {
            None => p,
            Some(i) => {
                assert!(i < n, "link index out of range");
                sub(p, links[i].cog)
            }
        };
        let mut pairs = Vec::new();
        for jt in &joints {
            assert!(jt.child < n, "link index out of range");
            pairs.push(Pair {
                a: jt.parent,
                sa: local(jt.parent, jt.at),
                b: Some(jt.child),
                sb: local(Some(jt.child), [0.0, 0.0]),
                offset: jt.angle,
                axis: match jt.kind {
                    RefJointKind::Revolute => None,
                    RefJointKind::Prismatic { axis } => Some(rot(jt.angle, axis)),
                },
                active: jt.active,
            });
        }
        for lj in &loops {
            assert!(lj.a != lj.b, "a loop joint needs two different sides");
            pairs.push(Pair {
                a: lj.a,
                sa: local(lj.a, lj.at_a),
                b: lj.b,
                sb: local(lj.b, lj.at_b),
                offset: lj.angle,
                axis: match lj.kind {
                    RefJointKind::Revolute => None,
                    RefJointKind::Prismatic { axis } => Some(axis),
                },
                active: lj.active,
            });
        }
        let active = (0..pairs.len()).filter(|&k| pairs[k].active).collect();
        AbsModel {
            links,
            joints,
            loops,
            gravity,
            pairs,
            active,
        }
    }

    /// Number of absolute coordinates, 3 per link.
    pub fn n_coords(&self) -> usize {
        3 * self.links.len()
    }

    /// Number of joint constraint rows (2 per joint), driving rows excluded.
    pub fn n_joint_rows(&self) -> usize {
        2 * self.pairs.len()
    }

    /// Number of active joints (= driving rows).
    pub fn n_active(&self) -> usize {
        self.active.len()
    }

    /// The active joints in driving-row order: tree joints by index, then loop joints by index.
    pub fn active_joints(&self) -> Vec<JointId> {
        self.active.iter().map(|&k| self.joint_id(k)).collect()
    }

    fn joint_id(&self, pair: usize) -> JointId {
        if pair < self.joints.len() {
            JointId::Tree(pair)
        } else {
            JointId::Loop(pair - self.joints.len())
        }
    }

    /// Degrees of freedom at `q`: `n_coords − rank(joint rows of Φ_q)`.
    pub fn mobility(&self, q: &DVector<f64>) -> usize {
        let jac = self.jacobian_rows(&self.joint_rows(q, &DVector::zeros(self.n_coords())));
        self.n_coords() - rank(&jac)
    }

    fn point_rows(&self, p: &Pair, q: &DVector<f64>, qd: &DVector<f64>) -> [Row; 2] {
        let (ra, pha) = body(q, p.a);
        let (rb, phb) = body(q, p.b);
        let (_, wa_dot) = body(qd, p.a);
        let (_, wb_dot) = body(qd, p.b);
        let wa = rot(pha, p.sa);
        let wb = rot(phb, p.sb);
        let d = sub(add(rb, wb), add(ra, wa));
        let (pa, pb) = (perp(wa), perp(wb));
        let mut rows = [Row {
            val: 0.0,
            a: p.a,
            ja: [0.0; 3],
            b: p.b,
            jb: [0.0; 3],
            c: 0.0,
        }; 2];
        for (k, row) in rows.iter_mut().enumerate() {
            row.val = d[k];
            row.jb[k] = 1.0;
            row.jb[2] = pb[k];
            row.ja[k] = -1.0;
            row.ja[2] = -pa[k];
            row.c = -wb[k] * wb_dot * wb_dot + wa[k] * wa_dot * wa_dot;
        }
        rows
    }

    fn angle_row(&self, p: &Pair, q: &DVector<f64>) -> Row {
        let (_, pha) = body(q, p.a);
        let (_, phb) = body(q, p.b);
        Row {
            val: phb - pha - p.offset,
            a: p.a,
            ja: [0.0, 0.0, -1.0],
            b: p.b,
            jb: [0.0, 0.0, 1.0],
            c: 0.0,
        }
    }

    /// Row of `f = v·(p_b − p_a)`, `v = R(φ_a)·v_local`.
    fn projection_row(&self, p: &Pair, v_local: V2, q: &DVector<f64>, qd: &DVector<f64>) -> Row {
        let (ra, pha) = body(q, p.a);
        let (rb, phb) = body(q, p.b);
        let (ra_dot, wa_dot) = body(qd, p.a);
        let (rb_dot, wb_dot) = body(qd, p.b);
        let wa = rot(pha, p.sa);
        let wb = rot(phb, p.sb);
        let v = rot(pha, v_local);
        let d = sub(add(rb, wb), add(ra, wa));
        let dd = sub(
            add(rb_dot, scale(wb_dot, perp(wb))),
            add(ra_dot, scale(wa_dot, perp(wa))),
        );
        let c = -wa_dot * wa_dot * dot(v, d)
            + 2.0 * wa_dot * dot(perp(v), dd)
            + dot(
                v,
                sub(scale(wa_dot * wa_dot, wa), scale(wb_dot * wb_dot, wb)),
            );
        Row {
            val: dot(v, d),
            a: p.a,
            ja: [-v[0], -v[1], dot(perp(v), d) - dot(v, perp(wa))],
            b: p.b,
            jb: [v[0], v[1], dot(v, perp(wb))],
            c,
        }
    }

    /// The row whose value is the joint coordinate of pair `p`.
    fn coordinate_row(&self, p: &Pair, q: &DVector<f64>, qd: &DVector<f64>) -> Row {
        match p.axis {
            None => self.angle_row(p, q),
            Some(ax) => {
                let l2 = dot(ax, ax);
                self.projection_row(p, scale(1.0 / l2, ax), q, qd)
            }
        }
    }

    /// Joint rows (2 per pair), in pair order.
    fn joint_rows(&self, q: &DVector<f64>, qd: &DVector<f64>) -> Vec<Row> {
        let mut rows = Vec::with_capacity(self.n_joint_rows());
        for p in &self.pairs {
            match p.axis {
                None => rows.extend(self.point_rows(p, q, qd)),
                Some(ax) => {
                    rows.push(self.angle_row(p, q));
                    rows.push(self.projection_row(p, perp(ax), q, qd));
                }
            }
        }
        rows
    }

    /// Joint rows then driving rows (value = joint coordinate, not yet minus θ(t)).
    fn all_rows(&self, q: &DVector<f64>, qd: &DVector<f64>) -> Vec<Row> {
        let mut rows = self.joint_rows(q, qd);
        for &k in &self.active {
            rows.push(self.coordinate_row(&self.pairs[k], q, qd));
        }
        rows
    }

    fn jacobian_rows(&self, rows: &[Row]) -> DMatrix<f64> {
        let mut jac = DMatrix::zeros(rows.len(), self.n_coords());
        for (r, row) in rows.iter().enumerate() {
            if let Some(a) = row.a {
                for k in 0..3 {
                    jac[(r, 3 * a + k)] += row.ja[k];
                }
            }
            if let Some(b) = row.b {
                for k in 0..3 {
                    jac[(r, 3 * b + k)] += row.jb[k];
                }
            }
        }
        jac
    }

    /// `Φ(q)`: joint rows, then `θ_j(q) − theta[j]` for the active joints.
    pub fn residual(&self, q: &DVector<f64>, theta: &[f64]) -> DVector<f64> {
        assert_eq!(theta.len(), self.n_active());
        let rows = self.all_rows(q, &DVector::zeros(self.n_coords()));
        let nj = self.n_joint_rows();
        DVector::from_iterator(
            rows.len(),
            rows.iter().enumerate().map(|(r, row)| {
                if r < nj {
                    row.val
                } else {
                    row.val - theta[r - nj]
                }
            }),
        )
    }

    /// `Φ_q` (joint rows then driving rows) × n_coords, analytic.
    pub fn jacobian(&self, q: &DVector<f64>) -> DMatrix<f64> {
        self.jacobian_rows(&self.all_rows(q, &DVector::zeros(self.n_coords())))
    }

    /// `γ` with `Φ_q q̈ = γ`: `−c` for joint rows, `θ̈_j − c` for driving rows.
    pub fn gamma(&self, q: &DVector<f64>, qd: &DVector<f64>, theta_ddot: &[f64]) -> DVector<f64> {
        assert_eq!(theta_ddot.len(), self.n_active());
        let rows = self.all_rows(q, qd);
        let nj = self.n_joint_rows();
        DVector::from_iterator(
            rows.len(),
            rows.iter().enumerate().map(|(r, row)| {
                if r < nj {
                    -row.c
                } else {
                    theta_ddot[r - nj] - row.c
                }
            }),
        )
    }

    /// Absolute coordinates from tree joint coordinates by forward kinematics (an assembly guess;
    /// requires `joints` to cover every link).
    pub fn pose_from_tree(&self, theta_tree: &[f64]) -> DVector<f64> {
        let n = self.links.len();
        assert_eq!(theta_tree.len(), self.joints.len());
        let mut frame: Vec<Option<(V2, f64)>> = vec![None; n];
        let mut left = self.joints.len();
        while left > 0 {
            let before = left;
            for (j, jt) in self.joints.iter().enumerate() {
                if frame[jt.child].is_some() {
                    continue;
                }
                let parent = match jt.parent {
                    None => Some(([0.0, 0.0], 0.0)),
                    Some(p) => frame[p],
                };
                let Some((po, pphi)) = parent else { continue };
                let oj = add(po, rot(pphi, jt.at));
                frame[jt.child] = Some(match jt.kind {
                    RefJointKind::Revolute => (oj, pphi + jt.angle + theta_tree[j]),
                    RefJointKind::Prismatic { axis } => (
                        add(oj, scale(theta_tree[j], rot(pphi + jt.angle, axis))),
                        pphi + jt.angle,
                    ),
                });
                left -= 1;
            }
            assert!(left < before, "tree joints do not reach every link");
        }
        let mut q = DVector::zeros(3 * n);
        for (i, f) in frame.iter().enumerate() {
            let (o, phi) = f.expect("every link placed");
            let c = add(o, rot(phi, self.links[i].cog));
            q[3 * i] = c[0];
            q[3 * i + 1] = c[1];
            q[3 * i + 2] = phi;
        }
        q
    }

    /// Newton (Gauss–Newton, backtracking) solve of `Φ(q) = 0` from `guess`, the active joints
    /// at `theta`. The guess selects the assembly mode. Fails with `NotConverged` after
    /// [`ASSEMBLY_MAX_ITER`] iterations or when the residual stops decreasing above 1e-10, and
    /// with `RankDeficient` when the solution is a singular configuration (or the drives do not
    /// fix the motion). Converged means `|Φ| ≤ 1e-14`, or the rounding floor below 1e-10.
    pub fn assemble(&self, guess: &DVector<f64>, theta: &[f64]) -> Result<DVector<f64>, RefError> {
        let q = self.newton(guess, theta)?;
        self.check_rank(&q).map(|_| q)
    }

    /// Newton steps: `(JᵀJ) Δq = −JᵀΦ` by LU (J square or overdetermined); SVD least squares
    /// when that system is singular.
    fn newton(&self, guess: &DVector<f64>, theta: &[f64]) -> Result<DVector<f64>, RefError> {
        assert_eq!(guess.len(), self.n_coords());
        let mut q = guess.clone();
        let mut res = self.residual(&q, theta).norm();
        for it in 0..ASSEMBLY_MAX_ITER {
            if res <= 1e-14 {
                return Ok(q);
            }
            let phi = self.residual(&q, theta);
            let jac = self.jacobian(&q);
            let jt = jac.transpose();
            let dq = match (&jt * &jac).lu().solve(&(-(&jt * &phi))) {
                Some(dq) if dq.iter().all(|x| x.is_finite()) => dq,
                _ => lstsq_v(&jac, &(-phi)),
            };
            let mut step = 1.0;
            let mut improved = false;
            while step >= 1.0 / 1024.0 {
                let qn = &q + &dq * step;
                let rn = self.residual(&qn, theta).norm();
                if rn < res {
                    q = qn;
                    res = rn;
                    improved = true;
                    break;
                }
                step *= 0.5;
            }
            if !improved {
                // No descent left: either the rounding floor of a solution, or a residual
                // minimum that is not a solution (cannot be assembled).
                if res < 1e-10 {
                    return Ok(q);
                }
                return Err(RefError::NotConverged {
                    iterations: it + 1,
                    residual: res,
                });
            }
        }
        Err(RefError::NotConverged {
            iterations: ASSEMBLY_MAX_ITER,
            residual: res,
        })
    }

    fn check_rank(&self, q: &DVector<f64>) -> Result<(), RefError> {
        let r = rank(&self.jacobian(q));
        if r < self.n_coords() {
            Err(RefError::RankDeficient {
                rank: r,
                needed: self.n_coords(),
            })
        } else {
            Ok(())
        }
    }

    fn velocity_rhs(&self, theta_dot: &[f64]) -> DVector<f64> {
        assert_eq!(theta_dot.len(), self.n_active());
        let nj = self.n_joint_rows();
        let mut rhs = DVector::zeros(nj + self.n_active());
        for (k, &v) in theta_dot.iter().enumerate() {
            rhs[nj + k] = v;
        }
        rhs
    }

    /// Velocity analysis `Φ_q q̇ = −Φ_t` (joint rows 0, driving rows `θ̇_j`).
    pub fn velocities(
        &self,
        q: &DVector<f64>,
        theta_dot: &[f64],
    ) -> Result<DVector<f64>, RefError> {
        Factor::new(self.jacobian(q)).solve_v(&self.velocity_rhs(theta_dot))
    }

    /// Acceleration analysis `Φ_q q̈ = γ`.
    pub fn accelerations(
        &self,
        q: &DVector<f64>,
        qd: &DVector<f64>,
        theta_ddot: &[f64],
    ) -> Result<DVector<f64>, RefError> {
        Factor::new(self.jacobian(q)).solve_v(&self.gamma(q, qd, theta_ddot))
    }

    /// Position, velocity and acceleration analysis at once; `drive[j] = [θ, θ̇, θ̈]`.
    pub fn solve_motion(
        &self,
        guess: &DVector<f64>,
        drive: &[[f64; 3]],
    ) -> Result<AbsState, RefError> {
        let th: Vec<f64> = drive.iter().map(|d| d[0]).collect();
        let thd: Vec<f64> = drive.iter().map(|d| d[1]).collect();
        let thdd: Vec<f64> = drive.iter().map(|d| d[2]).collect();
        // The rank check of `assemble` happens in `Factor::solve`.
        let q = self.newton(guess, &th)?;
        let f = Factor::new(self.jacobian(&q));
        let qd = f.solve_v(&self.velocity_rhs(&thd))?;
        let qdd = f.solve_v(&self.gamma(&q, &qd, &thdd))?;
        Ok(AbsState { q, qd, qdd })
    }

    /// `diag(M)`: `(m, m, I)` per link.
    pub fn mass_diagonal(&self) -> DVector<f64> {
        DVector::from_iterator(
            self.n_coords(),
            self.links.iter().flat_map(|l| [l.mass, l.mass, l.inertia]),
        )
    }

    /// Gravity generalised force `Q = (m g_x, m g_y, 0)` per link.
    pub fn gravity_force(&self) -> DVector<f64> {
        DVector::from_iterator(
            self.n_coords(),
            self.links
                .iter()
                .flat_map(|l| [l.mass * self.gravity[0], l.mass * self.gravity[1], 0.0]),
        )
    }

    fn reactions(&self, q: &DVector<f64>, lambda: &DVector<f64>) -> (Vec<Reaction>, Vec<Reaction>) {
        let mut out = Vec::with_capacity(self.pairs.len());
        for (k, p) in self.pairs.iter().enumerate() {
            let (rb, phb) = body(q, p.b);
            let point = add(rb, rot(phb, p.sb));
            let (l0, l1) = (lambda[2 * k], lambda[2 * k + 1]);
            out.push(match p.axis {
                None => Reaction {
                    force: [l0, l1],
                    moment: 0.0,
                    point,
                },
                Some(ax) => {
                    let (_, pha) = body(q, p.a);
                    Reaction {
                        force: scale(l1, rot(pha, perp(ax))),
                        moment: l0,
                        point,
                    }
                }
            });
        }
        let loops = out.split_off(self.joints.len());
        (out, loops)
    }

    /// Inverse dynamics: `M q̈ − Q = Φ_qᵀ λ`; actuator efforts and joint reactions (see the
    /// module doc for signs and the redundant case). `weights` (one per active joint, > 0,
    /// default all 1) weigh the minimised `Σ w_j τ_j²`.
    pub fn inverse_dynamics(
        &self,
        st: &AbsState,
        weights: Option<&[f64]>,
    ) -> Result<AbsDynamics, RefError> {
        let n = self.n_coords();
        let nj = self.n_joint_rows();
        let na = self.n_active();
        let jac = self.jacobian(&st.q);
        let mrows = jac.nrows();
        if mrows < n {
            return Err(RefError::RankDeficient {
                rank: mrows,
                needed: n,
            });
        }
        let m = self.mass_diagonal();
        let rhs = m.component_mul(&st.qdd) - self.gravity_force();
        // One SVD of Φ_q padded with zero columns to a square matrix: [Φ_q 0] = U Σ Vᵀ with a
        // full U, whose columns for σ = 0 span null(Φ_qᵀ); λ_p = U Σ⁺ Vᵀ [r; 0].
        let mut pad = DMatrix::zeros(mrows, mrows);
        pad.columns_mut(0, n).copy_from(&jac);
        let svd = pad.svd(true, true);
        let (u, vt) = (svd.u.expect("u"), svd.v_t.expect("v"));
        let smax = svd.singular_values.max();
        let mut rhs_pad = DVector::zeros(mrows);
        rhs_pad.rows_mut(0, n).copy_from(&rhs);
        let mut lam_p = DVector::zeros(mrows);
        let mut null_cols = Vec::new();
        for i in 0..mrows {
            let s = svd.singular_values[i];
            if s > smax * RANK_TOL {
                lam_p += u.column(i) * (vt.row(i).transpose().dot(&rhs_pad) / s);
            } else {
                null_cols.push(u.column(i).into_owned());
            }
        }
        let r = mrows - null_cols.len();
        if r < n {
            return Err(RefError::RankDeficient { rank: r, needed: n });
        }
        let residual = (jac.transpose() * &lam_p - &rhs).norm();
        if residual > 1e-9 * (rhs.norm() + jac.norm() * lam_p.norm()).max(f64::MIN_POSITIVE) {
            return Err(RefError::Inconsistent { residual });
        }
        let w: Vec<f64> = match weights {
            Some(w) => {
                assert_eq!(w.len(), na);
                assert!(w.iter().all(|&x| x > 0.0), "weights must be positive");
                w.to_vec()
            }
            None => vec![1.0; na],
        };
        let basis = if null_cols.is_empty() {
            DMatrix::zeros(mrows, 0)
        } else {
            DMatrix::from_columns(&null_cols)
        };
        let mut lam = lam_p.clone();
        let mut act_null = DMatrix::zeros(na, 0);
        if basis.ncols() > 0 {
            let nd = basis.rows(nj, na).into_owned();
            let mut nd_w = nd.clone();
            let mut rhs_w = DVector::zeros(na);
            for j in 0..na {
                let s = w[j].sqrt();
                nd_w.row_mut(j).scale_mut(s);
                rhs_w[j] = -s * lam_p[nj + j];
            }
            let z = lstsq_v(&nd_w, &rhs_w);
            lam += &basis * z;
            // What is left moves no actuator (statically indeterminate reactions): take the
            // minimum-norm λ there.
            let k2 = null_space(&nd_w);
            if k2.ncols() > 0 {
                let n2 = &basis * k2;
                let proj = n2.transpose() * &lam;
                lam -= n2 * proj;
            }
            act_null = range_space(&nd);
        }
        let tau = (0..na).map(|j| lam[nj + j]).collect();
        let (reactions_tree, reactions_loop) = self.reactions(&st.q, &lam);
        Ok(AbsDynamics {
            tau,
            reactions_tree,
            reactions_loop,
            lambda: lam,
            actuator_null_space: act_null,
        })
    }

    /// Forward dynamics with the actuators applying efforts `tau` (no driving rows):
    /// `M q̈ − Φ_jᵀ μ = Q + Φ_dᵀ τ`, `Φ_j q̈ = γ_j` (Φ_j joint rows, Φ_d driving rows; μ are the
    /// joint multipliers with the same meaning as in `inverse_dynamics`). Returns `(q̈, μ)`.
    /// `tau` has one effort per active joint (empty for a mechanism without actuators).
    pub fn forward_dynamics(
        &self,
        q: &DVector<f64>,
        qd: &DVector<f64>,
        tau: &[f64],
    ) -> Result<(DVector<f64>, DVector<f64>), RefError> {
        self.forward_dynamics_applied(q, qd, tau, &DVector::zeros(self.n_coords()))
    }

    /// [`AbsModel::forward_dynamics`] with a further applied generalised force `q_applied`
    /// (absolute coordinates, on the same side as gravity, e.g. [`AbsModel::applied_force`]):
    /// `M q̈ − Φ_jᵀ μ = Q + q_applied + Φ_dᵀ τ`, `Φ_j q̈ = γ_j`.
    pub fn forward_dynamics_applied(
        &self,
        q: &DVector<f64>,
        qd: &DVector<f64>,
        tau: &[f64],
        q_applied: &DVector<f64>,
    ) -> Result<(DVector<f64>, DVector<f64>), RefError> {
        let n = self.n_coords();
        assert_eq!(q_applied.len(), n);
        let nj = self.n_joint_rows();
        let na = self.n_active();
        assert_eq!(tau.len(), na);
        let rows = self.all_rows(q, qd);
        let jac = self.jacobian_rows(&rows);
        let jj = jac.rows(0, nj).into_owned();
        let jd = jac.rows(nj, na).into_owned();
        let m = self.mass_diagonal();
        let mut k = DMatrix::zeros(n + nj, n + nj);
        for i in 0..n {
            k[(i, i)] = m[i];
        }
        k.view_mut((0, n), (n, nj)).copy_from(&(-jj.transpose()));
        k.view_mut((n, 0), (nj, n)).copy_from(&jj);
        let mut rhs = DVector::zeros(n + nj);
        let qa =
            self.gravity_force() + q_applied + jd.transpose() * DVector::from_column_slice(tau);
        rhs.rows_mut(0, n).copy_from(&qa);
        for (r, row) in rows.iter().take(nj).enumerate() {
            rhs[n + r] = -row.c;
        }
        let x = lstsq_v(&k, &rhs);
        let residual = (&k * &x - &rhs).norm();
        if residual > 1e-9 * (rhs.norm() + k.norm() * x.norm()) {
            return Err(RefError::Inconsistent { residual });
        }
        // q̈ must be unique: M positive definite on the null space of Φ_j.
        let z = null_space(&jj);
        if z.ncols() > 0 {
            let mz = DMatrix::from_diagonal(&m) * &z;
            let reduced = z.transpose() * mz;
            let r = rank(&reduced);
            if r < z.ncols() {
                return Err(RefError::RankDeficient {
                    rank: r,
                    needed: z.ncols(),
                });
            }
        }
        Ok((x.rows(0, n).into_owned(), x.rows(n, nj).into_owned()))
    }

    fn joint_values(
        &self,
        f: impl Fn(&Row) -> f64,
        q: &DVector<f64>,
        qd: &DVector<f64>,
    ) -> JointValues {
        let vals: Vec<f64> = self
            .pairs
            .iter()
            .map(|p| f(&self.coordinate_row(p, q, qd)))
            .collect();
        let (tree, loops) = vals.split_at(self.joints.len());
        JointValues {
            tree: tree.to_vec(),
            loops: loops.to_vec(),
        }
    }

    fn row_dot(row: &Row, x: &DVector<f64>) -> f64 {
        let mut s = 0.0;
        if let Some(a) = row.a {
            s += (0..3).map(|k| row.ja[k] * x[3 * a + k]).sum::<f64>();
        }
        if let Some(b) = row.b {
            s += (0..3).map(|k| row.jb[k] * x[3 * b + k]).sum::<f64>();
        }
        s
    }

    /// Every joint coordinate at `q` (revolute `φ_b − φ_a − angle`, unwrapped; prismatic `s`).
    pub fn joint_coords(&self, q: &DVector<f64>) -> JointValues {
        self.joint_values(|r| r.val, q, &DVector::zeros(self.n_coords()))
    }

    /// Every joint rate `θ̇ = (∂θ/∂q) q̇`.
    pub fn joint_rates(&self, q: &DVector<f64>, qd: &DVector<f64>) -> JointValues {
        self.joint_values(|r| Self::row_dot(r, qd), q, qd)
    }

    /// Every joint acceleration `θ̈ = (∂θ/∂q) q̈ + c`.
    pub fn joint_accels(
        &self,
        q: &DVector<f64>,
        qd: &DVector<f64>,
        qdd: &DVector<f64>,
    ) -> JointValues {
        self.joint_values(|r| Self::row_dot(r, qdd) + r.c, q, qd)
    }

    /// The coordinates of the active joints (driving-row order).
    pub fn active_coords(&self, q: &DVector<f64>) -> Vec<f64> {
        let zero = DVector::zeros(self.n_coords());
        self.active
            .iter()
            .map(|&k| self.coordinate_row(&self.pairs[k], q, &zero).val)
            .collect()
    }

    /// `T = ½ q̇ᵀ M q̇`.
    pub fn kinetic_energy(&self, qd: &DVector<f64>) -> f64 {
        0.5 * self.mass_diagonal().component_mul(qd).dot(qd)
    }

    /// `V = −Σ m g·p_G`.
    pub fn potential_energy(&self, q: &DVector<f64>) -> f64 {
        -self.gravity_force().dot(q)
    }

    /// `T + V`.
    pub fn energy(&self, st: &AbsState) -> f64 {
        self.kinetic_energy(&st.qd) + self.potential_energy(&st.q)
    }

    /// World position of a point given in `link`'s frame.
    pub fn point_position(&self, q: &DVector<f64>, link: usize, local: V2) -> V2 {
        let (r, phi) = body(q, Some(link));
        add(r, rot(phi, sub(local, self.links[link].cog)))
    }

    /// Stacked COG Jacobian `G = ∂q/∂θ_active` (n_coords × n_active): `Φ_q G = [0; I]`.
    /// `Inconsistent` under redundant actuation (a single unit rate is not a motion).
    pub fn cog_jacobian(&self, q: &DVector<f64>) -> Result<DMatrix<f64>, RefError> {
        self.cog_jacobian_with(&Factor::new(self.jacobian(q)))
    }

    fn cog_jacobian_with(&self, f: &Factor) -> Result<DMatrix<f64>, RefError> {
        let (nj, na) = (self.n_joint_rows(), self.n_active());
        let mut rhs = DMatrix::zeros(nj + na, na);
        for k in 0..na {
            rhs[(nj + k, k)] = 1.0;
        }
        f.solve(&rhs)
    }

    /// `Ġ(θ, θ̇)` (n_coords × n_active), exact up to rounding: `a(θ̇) = Ġθ̇` (accelerations at
    /// θ̈ = 0, velocities `Gθ̇`) is quadratic in θ̇ with symmetric coefficients, so
    /// `Ġ[:, k] = (a(θ̇ + e_k) − a(θ̇ − e_k)) / 4`.
    pub fn cog_jacobian_dot(
        &self,
        q: &DVector<f64>,
        theta_dot: &[f64],
    ) -> Result<DMatrix<f64>, RefError> {
        let na = self.n_active();
        let f = Factor::new(self.jacobian(q));
        let g = self.cog_jacobian_with(&f)?;
        let zero = vec![0.0; na];
        let mut cols = Vec::with_capacity(na);
        for k in 0..na {
            let mut td = DVector::from_column_slice(theta_dot);
            td[k] += 1.0;
            let ap = f.solve_v(&self.gamma(q, &(&g * &td), &zero))?;
            td[k] -= 2.0;
            let am = f.solve_v(&self.gamma(q, &(&g * &td), &zero))?;
            cols.push((ap - am) / 4.0);
        }
        Ok(DMatrix::from_columns(&cols))
    }

    /// Reduced dynamics in the active coordinates (non-redundant actuation):
    /// `H = GᵀMG`, `B = Gᵀ(M Ġθ̇ − Q)`, so `τ = Hθ̈ + B`.
    pub fn reduced_dynamics(
        &self,
        q: &DVector<f64>,
        theta_dot: &[f64],
    ) -> Result<(DMatrix<f64>, DVector<f64>), RefError> {
        let f = Factor::new(self.jacobian(q));
        let g = self.cog_jacobian_with(&f)?;
        let m = DMatrix::from_diagonal(&self.mass_diagonal());
        let qd = &g * DVector::from_column_slice(theta_dot);
        let gdot_td = f.solve_v(&self.gamma(q, &qd, &vec![0.0; self.n_active()]))?;
        let h = g.transpose() * &m * &g;
        let b = g.transpose() * (&m * gdot_td - self.gravity_force());
        Ok((h, b))
    }

    /// Follows quintic rest-to-rest profiles (one `(θ0, θf)` per active joint, duration
    /// `duration`) through `times`, warm-starting each assembly from the previous configuration
    /// (the first from `guess`), with inverse dynamics at every sample.
    pub fn track_quintic(
        &self,
        guess: &DVector<f64>,
        profiles: &[(f64, f64)],
        duration: f64,
        times: &[f64],
        weights: Option<&[f64]>,
    ) -> Result<Vec<Sample>, RefError> {
        assert_eq!(profiles.len(), self.n_active());
        let mut q = guess.clone();
        let mut out = Vec::with_capacity(times.len());
        for &t in times {
            let drive = quintic_all(profiles, duration, t);
            let state = self.solve_motion(&q, &drive)?;
            let dynamics = self.inverse_dynamics(&state, weights)?;
            q = state.q.clone();
            out.push(Sample {
                t,
                drive,
                state,
                dynamics,
            });
        }
        Ok(out)
    }
}

// ---------------------------------------------------------------------------------------------
// Applied elements and forward simulation

/// A linear spring–damper between two points, acting along the line that joins them.
///
/// With `p_a`, `p_b` the world positions of the attachment points, `d = p_b − p_a`,
/// `ℓ = |d|`, `e = d/ℓ` and `ℓ̇ = e·(ṗ_b − ṗ_a)`, the *tension* is
/// `T = k (ℓ − ℓ0) + c ℓ̇` (positive: the spring pulls the two points towards each other). The
/// force on b is `F_b = −T e` at `p_b`, the force on a is `F_a = +T e` at `p_a`. The potential is
/// `V = ½ k (ℓ − ℓ0)²`; the damper dissipates `c ℓ̇²`. `ℓ = 0` (direction undefined) panics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointSpring {
    /// Side a: a link index, `None` = ground.
    pub a: Option<usize>,
    /// Attachment on a in a's *link frame* (the frame of [`RefLink::cog`], as for
    /// [`RefLoopJoint::at_a`] and [`AbsModel::point_position`]); a world point if a is ground.
    pub sa: V2,
    /// Side b: a link index, `None` = ground.
    pub b: Option<usize>,
    /// Attachment on b, as `sa`.
    pub sb: V2,
    /// `k`, N/m.
    pub stiffness: f64,
    /// `c`, N s/m.
    pub damping: f64,
    /// `ℓ0`, m.
    pub rest_length: f64,
}

/// A torsional spring–damper on a revolute joint (tree or loop).
///
/// With the joint coordinate `θ = φ_b − φ_a − angle` (unwrapped, as
/// [`AbsModel::joint_coords`]) and `θ̇ = φ̇_b − φ̇_a`, the torque on side b is
/// `τ_s = −k (θ − θ0) − c θ̇` (positive CCW), the reaction `−τ_s` acts on side a. The potential
/// is `V = ½ k (θ − θ0)²`; the damper dissipates `c θ̇²`. A prismatic joint panics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointSpring {
    pub joint: JointId,
    /// `k`, N m/rad.
    pub stiffness: f64,
    /// `c`, N m s/rad.
    pub damping: f64,
    /// `θ0`, rad.
    pub rest: f64,
}

/// An applied element of [`AbsModel::applied_force`] and [`AbsModel::simulate`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Element {
    Point(PointSpring),
    Joint(JointSpring),
}

impl From<PointSpring> for Element {
    fn from(s: PointSpring) -> Self {
        Element::Point(s)
    }
}

impl From<JointSpring> for Element {
    fn from(s: JointSpring) -> Self {
        Element::Joint(s)
    }
}

/// A point fixed on one side, at one state: world position `p = r + w`, lever arm
/// `w = R(φ) s'` from the COG (`s'` relative to the COG; zero for ground) and velocity
/// `ṗ = ṙ + φ̇ perp(w)`.
#[derive(Clone, Copy, Debug)]
struct Attached {
    p: V2,
    w: V2,
    v: V2,
}

/// Geometry of a [`PointSpring`] at one state.
#[derive(Clone, Copy, Debug)]
struct SpringLine {
    a: Attached,
    b: Attached,
    /// Unit vector from p_a to p_b.
    e: V2,
    /// `ℓ`.
    len: f64,
    /// `ℓ̇ = e·(ṗ_b − ṗ_a)`.
    rate: f64,
}

/// Actuator efforts of [`AbsModel::simulate`] as a function of `(t, q, q̇)`: one per active
/// joint, with the meaning of [`AbsModel::forward_dynamics`]'s `tau`.
pub type Efforts = dyn Fn(f64, &DVector<f64>, &DVector<f64>) -> Vec<f64>;

/// One sample of [`AbsModel::simulate`].
#[derive(Clone, Debug, PartialEq)]
pub struct SimSample {
    pub t: f64,
    /// `q`, `q̇` after the projection and `q̈` of the forward dynamics there.
    pub state: AbsState,
    /// The actuator efforts at `t` (one per active joint).
    pub efforts: Vec<f64>,
}

/// Gauss–Newton iteration bound of [`AbsModel::project`].
pub const PROJECTION_MAX_ITER: usize = 20;

/// Adds the generalised force of a force `f` acting at the point with lever arm `w` on
/// `side`: `(f_x, f_y, w × f)`, i.e. `(∂p/∂q)ᵀ f` with `∂p/∂φ = perp(w)`.
fn add_point_force(out: &mut DVector<f64>, side: Option<usize>, w: V2, f: V2) {
    if let Some(i) = side {
        out[3 * i] += f[0];
        out[3 * i + 1] += f[1];
        out[3 * i + 2] += cross(w, f);
    }
}

/// Adds a pure couple `m` on `side` (its φ component).
fn add_couple(out: &mut DVector<f64>, side: Option<usize>, m: f64) {
    if let Some(i) = side {
        out[3 * i + 2] += m;
    }
}

/// The two blocks of a row of `Φ_q` (at most two links): `(link, ∂row/∂q_link)`.
fn row_blocks(row: &Row) -> [(Option<usize>, &[f64; 3]); 2] {
    [(row.a, &row.ja), (row.b, &row.jb)]
}

/// `Σ_k J_r,k w_k J_s,k` for rows r, s of `Φ_q` (`w` diagonal weights per coordinate).
fn weighted_row_product(r: &Row, s: &Row, w: &[f64]) -> f64 {
    let mut sum = 0.0;
    for (side_r, jr) in row_blocks(r) {
        let Some(i) = side_r else { continue };
        for (side_s, js) in row_blocks(s) {
            if side_s == Some(i) {
                let w = &w[3 * i..3 * i + 3];
                sum += jr[0] * w[0] * js[0] + jr[1] * w[1] * js[1] + jr[2] * w[2] * js[2];
            }
        }
    }
    sum
}

/// The symmetric matrix `Φ W Φᵀ` of the rows `rows` (`W = diag(w)`), row-major.
fn weighted_gram(rows: &[Row], w: &[f64]) -> Vec<f64> {
    let k = rows.len();
    let mut g = vec![0.0; k * k];
    for r in 0..k {
        for c in r..k {
            let x = weighted_row_product(&rows[r], &rows[c], w);
            g[r * k + c] = x;
            g[c * k + r] = x;
        }
    }
    g
}

/// `Jᵀ x` for the rows `rows` of `Φ_q` (`n` coordinates).
fn rows_transpose_times(rows: &[Row], x: &DVector<f64>, n: usize) -> DVector<f64> {
    let mut out = DVector::zeros(n);
    for (row, &xr) in rows.iter().zip(x.iter()) {
        for (side, j) in row_blocks(row) {
            if let Some(i) = side {
                for c in 0..3 {
                    out[3 * i + c] += j[c] * xr;
                }
            }
        }
    }
    out
}

/// Pivot bound of [`SpdFactor::new`]: `min L_ii ≥ SPD_PIVOT_TOL · max L_ii`.
const SPD_PIVOT_TOL: f64 = 1e-6;

/// Cholesky factor `A = L Lᵀ` of a small symmetric positive definite matrix, plain row-major
/// storage (nalgebra's generic decomposition costs tens of µs in the unoptimised test build,
/// and [`AbsModel::simulate`] factors several times per step).
struct SpdFactor {
    n: usize,
    /// `L`, row-major (upper triangle zero).
    l: Vec<f64>,
}

impl SpdFactor {
    /// Factors the row-major `n × n` matrix `a`; `None` when `a` is not numerically positive
    /// definite or is near singular (`min L_ii < SPD_PIVOT_TOL · max L_ii`: the callers then
    /// fall back to the SVD solves, which check the rank).
    fn new(n: usize, a: &[f64]) -> Option<Self> {
        assert_eq!(a.len(), n * n);
        let mut l = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..=i {
                let s = a[i * n + j] - (0..j).map(|k| l[i * n + k] * l[j * n + k]).sum::<f64>();
                if i == j {
                    if s.is_nan() || s <= 0.0 {
                        return None;
                    }
                    l[i * n + i] = s.sqrt();
                } else {
                    l[i * n + j] = s / l[j * n + j];
                }
            }
        }
        let diag = (0..n).map(|i| l[i * n + i]);
        let (lo, hi) = diag.fold((f64::MAX, 0.0f64), |(lo, hi), d| (lo.min(d), hi.max(d)));
        (lo >= SPD_PIVOT_TOL * hi).then_some(SpdFactor { n, l })
    }

    /// `A⁻¹ b`: `L y = b` forwards, then `Lᵀ x = y` backwards.
    fn solve(&self, b: &DVector<f64>) -> DVector<f64> {
        let (n, l) = (self.n, &self.l);
        assert_eq!(b.len(), n);
        let mut x: Vec<f64> = b.iter().copied().collect();
        for i in 0..n {
            let s = x[i] - (0..i).map(|k| l[i * n + k] * x[k]).sum::<f64>();
            x[i] = s / l[i * n + i];
        }
        for i in (0..n).rev() {
            let s = x[i] - (i + 1..n).map(|k| l[k * n + i] * x[k]).sum::<f64>();
            x[i] = s / l[i * n + i];
        }
        DVector::from_vec(x)
    }
}

impl AbsModel {
    /// The point `local` of `side` (link frame; world point for ground) at state `(q, q̇)`.
    fn attached(
        &self,
        q: &DVector<f64>,
        qd: &DVector<f64>,
        side: Option<usize>,
        local: V2,
    ) -> Attached {
        match side {
            None => Attached {
                p: local,
                w: [0.0, 0.0],
                v: [0.0, 0.0],
            },
            Some(i) => {
                let (r, phi) = body(q, Some(i));
                let (r_dot, phi_dot) = body(qd, Some(i));
                let w = rot(phi, sub(local, self.links[i].cog));
                Attached {
                    p: add(r, w),
                    w,
                    v: add(r_dot, scale(phi_dot, perp(w))),
                }
            }
        }
    }

    fn spring_line(&self, s: &PointSpring, q: &DVector<f64>, qd: &DVector<f64>) -> SpringLine {
        let a = self.attached(q, qd, s.a, s.sa);
        let b = self.attached(q, qd, s.b, s.sb);
        let d = sub(b.p, a.p);
        let len = norm(d);
        assert!(
            len > 0.0,
            "point spring of zero length: direction undefined"
        );
        let e = scale(1.0 / len, d);
        SpringLine {
            a,
            b,
            e,
            len,
            rate: dot(e, sub(b.v, a.v)),
        }
    }

    /// Sides `(a, b)` and fixed angle of a revolute joint (panics for a prismatic one).
    fn revolute_sides(&self, joint: JointId) -> (Option<usize>, Option<usize>, f64) {
        let (a, b, angle, kind) = match joint {
            JointId::Tree(j) => {
                let jt = &self.joints[j];
                (jt.parent, Some(jt.child), jt.angle, jt.kind)
            }
            JointId::Loop(j) => {
                let lj = &self.loops[j];
                (lj.a, lj.b, lj.angle, lj.kind)
            }
        };
        assert!(
            kind == RefJointKind::Revolute,
            "a joint spring needs a revolute joint, {joint:?} is prismatic"
        );
        (a, b, angle)
    }

    /// `(θ, θ̇)` of a revolute joint: `θ = φ_b − φ_a − angle`, `θ̇ = φ̇_b − φ̇_a`.
    fn revolute_state(
        &self,
        joint: JointId,
        q: &DVector<f64>,
        qd: &DVector<f64>,
    ) -> (Option<usize>, Option<usize>, f64, f64) {
        let (a, b, angle) = self.revolute_sides(joint);
        let (_, pha) = body(q, a);
        let (_, phb) = body(q, b);
        let (_, wa) = body(qd, a);
        let (_, wb) = body(qd, b);
        (a, b, phb - pha - angle, wb - wa)
    }

    /// Length `ℓ` and rate `ℓ̇` of a point spring.
    pub fn spring_length(
        &self,
        s: &PointSpring,
        q: &DVector<f64>,
        qd: &DVector<f64>,
    ) -> (f64, f64) {
        let l = self.spring_line(s, q, qd);
        (l.len, l.rate)
    }

    /// Generalised applied force `Q_e` of the elements, absolute coordinates, on the same side as
    /// gravity: `M q̈ = Q + Q_e + Φ_dᵀτ + Φ_jᵀμ` (see [`AbsModel::forward_dynamics_applied`]).
    /// Per link, `(F_x, F_y, M_G)`: the resultant force and its moment about the COG.
    ///
    /// - [`PointSpring`]: `F_b = −T e` at `p_b`, `F_a = +T e` at `p_a`, `T = k(ℓ − ℓ0) + cℓ̇`, each
    ///   entering as `(F, w × F)` (`w` the lever arm from the COG).
    /// - [`JointSpring`]: couple `τ_s = −k(θ − θ0) − cθ̇` on b, `−τ_s` on a.
    ///
    /// With zero damping `Q_e = −∂V_e/∂q` ([`AbsModel::elements_potential`]); the damping part
    /// has power `Q_e·q̇ = −`[`AbsModel::dissipated_power`].
    pub fn applied_force(
        &self,
        elements: &[Element],
        q: &DVector<f64>,
        qd: &DVector<f64>,
    ) -> DVector<f64> {
        let mut out = DVector::zeros(self.n_coords());
        for el in elements {
            match el {
                Element::Point(s) => {
                    let l = self.spring_line(s, q, qd);
                    let tension = s.stiffness * (l.len - s.rest_length) + s.damping * l.rate;
                    let f_b = scale(-tension, l.e);
                    add_point_force(&mut out, s.b, l.b.w, f_b);
                    add_point_force(&mut out, s.a, l.a.w, scale(-1.0, f_b));
                }
                Element::Joint(s) => {
                    let (a, b, th, th_dot) = self.revolute_state(s.joint, q, qd);
                    let torque = -s.stiffness * (th - s.rest) - s.damping * th_dot;
                    add_couple(&mut out, b, torque);
                    add_couple(&mut out, a, -torque);
                }
            }
        }
        out
    }

    /// Potential of the elements' springs: `Σ ½k(ℓ − ℓ0)² + Σ ½k(θ − θ0)²`.
    pub fn elements_potential(&self, elements: &[Element], q: &DVector<f64>) -> f64 {
        let zero = DVector::zeros(self.n_coords());
        elements
            .iter()
            .map(|el| match el {
                Element::Point(s) => {
                    let stretch = self.spring_line(s, q, &zero).len - s.rest_length;
                    0.5 * s.stiffness * stretch * stretch
                }
                Element::Joint(s) => {
                    let (_, _, th, _) = self.revolute_state(s.joint, q, &zero);
                    0.5 * s.stiffness * (th - s.rest) * (th - s.rest)
                }
            })
            .sum()
    }

    /// Power dissipated by the elements' dampers, `Σ c ℓ̇² + Σ c θ̇² ≥ 0`, from the rates.
    pub fn dissipated_power(
        &self,
        elements: &[Element],
        q: &DVector<f64>,
        qd: &DVector<f64>,
    ) -> f64 {
        elements
            .iter()
            .map(|el| match el {
                Element::Point(s) => s.damping * self.spring_line(s, q, qd).rate.powi(2),
                Element::Joint(s) => s.damping * self.revolute_state(s.joint, q, qd).3.powi(2),
            })
            .sum()
    }

    /// `E = T + V_gravity + V_elements`. Along a motion, `dE/dt = τ·θ̇_active − D` with `D`
    /// the [`AbsModel::dissipated_power`] (the joint constraint forces do no work).
    pub fn total_energy(&self, elements: &[Element], q: &DVector<f64>, qd: &DVector<f64>) -> f64 {
        self.kinetic_energy(qd) + self.potential_energy(q) + self.elements_potential(elements, q)
    }

    /// `Φ_j(q)`, the joint rows only (no driving rows).
    pub fn joint_residual(&self, q: &DVector<f64>) -> DVector<f64> {
        let rows = self.joint_rows(q, &DVector::zeros(self.n_coords()));
        DVector::from_iterator(rows.len(), rows.iter().map(|r| r.val))
    }

    /// `∂Φ_j/∂q`, the joint rows of [`AbsModel::jacobian`].
    pub fn joint_jacobian(&self, q: &DVector<f64>) -> DMatrix<f64> {
        self.jacobian_rows(&self.joint_rows(q, &DVector::zeros(self.n_coords())))
    }

    /// Coordinate projection onto the joint constraints (the actuators are free):
    ///
    /// 1. `q ← q − Φ_q⁺ Φ_j(q)`: Gauss–Newton with the minimum-norm step,
    ///    `Φ_q⁺ = Φ_qᵀ(Φ_q Φ_qᵀ)⁻¹` (the SVD pseudo-inverse if `Φ_q` is row-rank deficient),
    ///    while `|Φ_j|∞ > 1e-15` and a step still lowers `|Φ_j|∞` (the rounding floor), at
    ///    most [`PROJECTION_MAX_ITER`] steps; `NotConverged` if `|Φ_j|∞ > 1e-12` is left;
    /// 2. `q̇ ← q̇ − Φ_q⁺ Φ_q q̇`, the nearest (Euclidean) `q̇` with `Φ_q q̇ = 0`.
    ///
    /// Both corrections are minimum-norm in the plain Euclidean metric of `(x, y, φ)`; after an
    /// RK4 step they are at the level of the local truncation error.
    pub fn project(
        &self,
        q: &DVector<f64>,
        qd: &DVector<f64>,
    ) -> Result<(DVector<f64>, DVector<f64>), RefError> {
        let mut q = q.clone();
        if self.n_joint_rows() == 0 {
            return Ok((q, qd.clone()));
        }
        let mut phi = self.joint_residual(&q);
        let mut res = phi.amax();
        let mut iterations = 0;
        while res > 1e-15 && iterations < PROJECTION_MAX_ITER {
            iterations += 1;
            let qn = &q - self.min_norm_solution(&q, &phi);
            let phin = self.joint_residual(&qn);
            if phin.amax() >= res {
                break;
            }
            q = qn;
            phi = phin;
            res = phi.amax();
        }
        if res > 1e-12 {
            return Err(RefError::NotConverged {
                iterations,
                residual: res,
            });
        }
        let jq = self.joint_jacobian(&q) * qd;
        let qd = qd - self.min_norm_solution(&q, &jq);
        Ok((q, qd))
    }

    /// The minimum-norm solution `x = Φ_qᵀ(Φ_q Φ_qᵀ)⁻¹ b` of `Φ_q x = b` (joint rows at `q`;
    /// Cholesky of the sparse product `Φ_q Φ_qᵀ`), or SVD least squares ([`lstsq_v`]) when
    /// `Φ_q` is (near) row-rank deficient.
    fn min_norm_solution(&self, q: &DVector<f64>, b: &DVector<f64>) -> DVector<f64> {
        let n = self.n_coords();
        let rows = self.joint_rows(q, &DVector::zeros(n));
        match SpdFactor::new(rows.len(), &weighted_gram(&rows, &vec![1.0; n])) {
            Some(ch) => rows_transpose_times(&rows, &ch.solve(b), n),
            None => lstsq_v(&self.jacobian_rows(&rows), b),
        }
    }

    /// `q̈` of the forward dynamics with the elements' forces and the efforts at `(t, q, q̇)`.
    fn sim_accel(
        &self,
        elements: &[Element],
        efforts: &Efforts,
        t: f64,
        q: &DVector<f64>,
        qd: &DVector<f64>,
    ) -> Result<(DVector<f64>, Vec<f64>), RefError> {
        let tau = efforts(t, q, qd);
        assert_eq!(tau.len(), self.n_active(), "one effort per active joint");
        let qa = self.applied_force(elements, q, qd);
        let qdd = match self.forward_dynamics_schur(q, qd, &tau, &qa) {
            Some(qdd) => qdd,
            None => self.forward_dynamics_applied(q, qd, &tau, &qa)?.0,
        };
        Ok((qdd, tau))
    }

    /// The KKT system of [`AbsModel::forward_dynamics_applied`] by its Schur complement, the
    /// fast path of [`AbsModel::simulate`] (the SVD solves cost milliseconds in the unoptimised
    /// test build): with `Q_t = Q + q_applied + Φ_dᵀτ`,
    /// `(Φ_j M⁻¹ Φ_jᵀ) μ = γ_j − Φ_j M⁻¹ Q_t` (Cholesky) and `q̈ = M⁻¹ (Q_t + Φ_jᵀ μ)`.
    /// `None` (then the SVD path decides) unless every mass and inertia is positive and
    /// `Φ_j M⁻¹ Φ_jᵀ` is well conditioned ([`SpdFactor::new`]), i.e. `Φ_j` has full row rank.
    fn forward_dynamics_schur(
        &self,
        q: &DVector<f64>,
        qd: &DVector<f64>,
        tau: &[f64],
        q_applied: &DVector<f64>,
    ) -> Option<DVector<f64>> {
        let (n, nj) = (self.n_coords(), self.n_joint_rows());
        let m = self.mass_diagonal();
        if !m.iter().all(|&x| x > 0.0) {
            return None;
        }
        let m_inv = m.map(|x| 1.0 / x);
        let rows = self.all_rows(q, qd);
        let (joint, drive) = rows.split_at(nj);
        let q_total = self.gravity_force()
            + q_applied
            + rows_transpose_times(drive, &DVector::from_column_slice(tau), n);
        let free = m_inv.component_mul(&q_total);
        if nj == 0 {
            return Some(free);
        }
        let schur = SpdFactor::new(nj, &weighted_gram(joint, m_inv.as_slice()))?;
        let rhs = DVector::from_iterator(nj, joint.iter().map(|r| -r.c - Self::row_dot(r, &free)));
        let mu = schur.solve(&rhs);
        Some(free + m_inv.component_mul(&rows_transpose_times(joint, &mu, n)))
    }

    /// Forward simulation from `(q0, q̇0)` at `t = 0` over `steps` steps of `dt`: classical RK4
    /// on `(q, q̇)` with `q̈` from the KKT system of [`AbsModel::forward_dynamics_applied`]
    /// (gravity, the elements' [`AbsModel::applied_force`], and the actuator efforts
    /// `efforts(t, q, q̇)`, one per active joint; see [`AbsModel::simulate_passive`]), solved by
    /// its Schur complement (Cholesky), by the SVD path when that is ill conditioned. Every
    /// step, with `h = dt`, `y = (q, q̇)`, `f(t, y) = (q̇, q̈)`:
    ///
    /// `k1 = f(t, y)`, `k2 = f(t + h/2, y + h/2 k1)`, `k3 = f(t + h/2, y + h/2 k2)`,
    /// `k4 = f(t + h, y + h k3)`, `y ← y + h/6 (k1 + 2k2 + 2k3 + k4)`,
    ///
    /// then [`AbsModel::project`], so that the joint constraints hold to rounding. `(q0, q̇0)`
    /// are projected first (q0 must be assembled up to small errors, e.g. by
    /// [`AbsModel::assemble`]). Returns `steps + 1` samples, `t = k·dt`; the `q̈` of a sample is
    /// the next step's `k1`.
    pub fn simulate(
        &self,
        q0: &DVector<f64>,
        qd0: &DVector<f64>,
        elements: &[Element],
        efforts: &Efforts,
        dt: f64,
        steps: usize,
    ) -> Result<Vec<SimSample>, RefError> {
        assert_eq!(q0.len(), self.n_coords());
        assert_eq!(qd0.len(), self.n_coords());
        assert!(dt > 0.0, "dt must be positive");
        let (mut q, mut v) = self.project(q0, qd0)?;
        let (mut acc, mut tau) = self.sim_accel(elements, efforts, 0.0, &q, &v)?;
        let mut out = Vec::with_capacity(steps + 1);
        out.push(SimSample {
            t: 0.0,
            state: AbsState {
                q: q.clone(),
                qd: v.clone(),
                qdd: acc.clone(),
            },
            efforts: tau.clone(),
        });
        let h = dt;
        for k in 0..steps {
            let t = k as f64 * h;
            let (q1, v1, a1) = (&q, &v, &acc);
            let q2 = q1 + v1 * (0.5 * h);
            let v2 = v1 + a1 * (0.5 * h);
            let (a2, _) = self.sim_accel(elements, efforts, t + 0.5 * h, &q2, &v2)?;
            let q3 = q1 + &v2 * (0.5 * h);
            let v3 = v1 + &a2 * (0.5 * h);
            let (a3, _) = self.sim_accel(elements, efforts, t + 0.5 * h, &q3, &v3)?;
            let q4 = q1 + &v3 * h;
            let v4 = v1 + &a3 * h;
            let (a4, _) = self.sim_accel(elements, efforts, t + h, &q4, &v4)?;
            let qn = q1 + (v1 + &v2 * 2.0 + &v3 * 2.0 + &v4) * (h / 6.0);
            let vn = v1 + (a1 + &a2 * 2.0 + &a3 * 2.0 + &a4) * (h / 6.0);
            (q, v) = self.project(&qn, &vn)?;
            let tn = (k + 1) as f64 * h;
            (acc, tau) = self.sim_accel(elements, efforts, tn, &q, &v)?;
            out.push(SimSample {
                t: tn,
                state: AbsState {
                    q: q.clone(),
                    qd: v.clone(),
                    qdd: acc.clone(),
                },
                efforts: tau.clone(),
            });
        }
        Ok(out)
    }

    /// [`AbsModel::simulate`] with zero actuator efforts: every joint is passive (the drives are
    /// ignored), also for `n_active() == 0`.
    pub fn simulate_passive(
        &self,
        q0: &DVector<f64>,
        qd0: &DVector<f64>,
        elements: &[Element],
        dt: f64,
        steps: usize,
    ) -> Result<Vec<SimSample>, RefError> {
        let na = self.n_active();
        self.simulate(q0, qd0, elements, &move |_, _, _| vec![0.0; na], dt, steps)
    }
}
