//! The fast path: inverse dynamics and the mass matrix in link frames.
//!
//! The paper's quantities (`G_i`, `Ġ_i θ̇`, `H = Σ G_iᵀ M_i G_i`, `τ = Σ G_iᵀ F_i`) are
//! world-frame sums; here the same numbers come from recursions in each body's own frame,
//! where inertias are constants and every joint turns about (or slides along) its frame's
//! `z` axis:
//!
//! - **Aligned frames.** Body `i`'s frame is turned by a constant rotation `A_i` with
//!   `A_i e_z = axis_i` (exact 0/±1 entries for coordinate axes), so that
//!   `R(axis, θ)·A_i = A_i·R_z(θ)`. The joint then places the aligned child frame in the
//!   aligned parent frame as `ᵖR_i = E_i R_z(θ_i)` (revolute) or `E_i` (prismatic, origin
//!   moved by `θ_i e_z`), with the constant `E_i = A_pᵀ R_joint A_i` and offset
//!   `r_i = A_pᵀ xyz_i`. Mass properties become constants of the aligned frame: `m_i`,
//!   `h_i = m_i A_iᵀ com_i`, `Ī_i = A_iᵀ I_i A_i + m_i (|c|² 1 − c cᵀ)` about the origin.
//! - **Forward pass** (revolute; `u = ᵖR_iᵀ x` needs 4 products for `R_z` and none for a
//!   signed-permutation `E_i`):
//!
//!   ```text
//!   ω_i = ᵖR_iᵀ ω_p + e_z θ̇_i
//!   ω̇_i = ᵖR_iᵀ ω̇_p + e_z θ̈_i + (ᵖR_iᵀ ω_p) × e_z θ̇_i
//!   a_i = ᵖR_iᵀ (a_p + ω̇_p × r_i + ω_p × (ω_p × r_i))          a_ground = −g
//!   f_i = m_i a_i + ω̇_i × h_i + ω_i × (ω_i × h_i)               force
//!   n_i = Ī_i ω̇_i + ω_i × Ī_i ω_i + h_i × a_i                   moment about the origin
//!   ```
//!
//!   (prismatic: `ω`, `ω̇` only turn; `a_i` gains `ω̇_i × d + ω_i × (ω_i × d) + 2 ω_i × e_z θ̇_i
//!   + e_z θ̈_i` with `d = θ_i e_z`).
//!   A spherical joint's child keeps its own frame (`A_i = 1`, `ᵖR_i = E_i R(quat)`):
//!   `ω_i = ᵖR_iᵀ ω_p + w`, `ω̇_i = ᵖR_iᵀ ω̇_p + ẇ + (ᵖR_iᵀ ω_p) × w`, `τ_i = n_i` (three rows), and
//!   in `H` three columns `S = [e_k; 0]`.
//! - **Backward pass**: `τ_i = e_z · n_i` (revolute) or `e_z · f_i` (prismatic), then the
//!   parent receives `ᵖR_i f_i` and `ᵖR_i n_i + r_i × ᵖR_i f_i`.
//! - **Mass matrix** by composite inertias carried the same way, `H_kl = S_kᵀ (ᵏX_l* I_l^c S_l)`,
//!   `S = [e_z; 0]` or `[0; e_z]`: the root joint's angle never appears in `H`.
//!
//! The world-frame forms in [`super::kin`] stay the documented definition (and the unit tests'
//! reference); these recursions give the same numbers with a fraction of the operations.

use super::kin::{M3, Symbolic, V3};
use super::model::{JointKind, Placement};
use crate::sym::NodeId;

/// A body in its aligned frame: the constants of its joint and its mass properties.
#[derive(Clone)]
pub struct LocalBody {
    /// `A_i`: the aligned frame in the body frame (`A_i e_z = axis`).
    pub align: [[f64; 3]; 3],
    /// `E_i`: the aligned joint frame in the aligned parent frame (before `R_z(θ)`).
    pub rot: [[f64; 3]; 3],
    /// `r_i`: the joint origin in the aligned parent frame.
    pub xyz: [f64; 3],
    /// `sin θ_i`, `cos θ_i` (revolute) of the joint value.
    pub sin: NodeId,
    pub cos: NodeId,
    pub mass: NodeId,
    /// First moment `h = m c` (aligned frame).
    pub first: V3,
    /// Rotational inertia about the body origin (aligned frame, symmetric).
    pub inertia: M3,
    /// The inertial parameters in the body's own frame (not the aligned one), as Pinocchio's
    /// `Inertia::toDynamicParameters`: `[m, m cx, m cy, m cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]`,
    /// the inertia about the body origin.
    pub params: [NodeId; 10],
}

/// `(row, col)` of the inertia entries of [`LocalBody::params`] 4–9.
const INERTIA_ENTRIES: [(usize, usize); 6] = [(0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2)];

/// The first moment `h = m·c` and the inertia about the origin (symmetric) of `π`
/// ([`LocalBody::params`]).
pub(super) fn moments(pi: &[NodeId; 10]) -> (V3, M3) {
    let mut io = [[pi[0]; 3]; 3];
    for (k, &(r, c)) in INERTIA_ENTRIES.iter().enumerate() {
        (io[r][c], io[c][r]) = (pi[4 + k], pi[4 + k]);
    }
    ([pi[1], pi[2], pi[3]], io)
}

/// A rotation whose third column is the unit vector `a`: a signed permutation for a
/// coordinate axis (exact zeros and ones), otherwise completed by [`super::kin::perpendiculars`].
pub fn align_z(a: [f64; 3]) -> [[f64; 3]; 3] {
    let axis = (0..3).find(|&k| a[k].abs() == 1.0 && (0..3).all(|j| j == k || a[j] == 0.0));
    let (x, y) = match axis {
        // z' = ±e_z: x' = e_x, y' = ±e_y.
        Some(2) => ([1.0, 0.0, 0.0], [0.0, a[2], 0.0]),
        // z' = ±e_x: x' = e_y, y' = ±e_z.
        Some(0) => ([0.0, 1.0, 0.0], [0.0, 0.0, a[0]]),
        // z' = ±e_y: x' = e_z, y' = ±e_x.
        Some(_) => ([0.0, 0.0, 1.0], [a[1], 0.0, 0.0]),
        None => {
            let [b1, b2] = super::kin::perpendiculars(a);
            // perpendiculars gives b2 = a × b1: (b1, b2, a) is right-handed.
            (b1, b2)
        }
    };
    [0, 1, 2].map(|r| [x[r], y[r], a[r]])
}

fn tr(m: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    [0, 1, 2].map(|i| [0, 1, 2].map(|j| m[j][i]))
}

fn mul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    [0, 1, 2].map(|i| [0, 1, 2].map(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
}

fn mulv(a: &[[f64; 3]; 3], v: &[f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| (0..3).map(|k| a[i][k] * v[k]).sum())
}

/// Force and moment (about the frame origin) of one body or subtree, in its aligned frame.
type Wrench = (V3, V3);

impl Symbolic {
    /// The aligned-frame constants of body `k` (its parent already done), from its joint and its
    /// merged mass properties in the body frame (`com`, inertia about the COG). With runtime
    /// inertial parameters, `given` holds them (`π` in the body frame), and the aligned first
    /// moment and inertia are turned from them directly (`Aᵀ h`, `Aᵀ I_O A`: linear in `π`, no
    /// division by the mass).
    pub(super) fn local_body(
        &mut self,
        k: usize,
        placement: &Placement,
        axis: [f64; 3],
        (mass, com, inertia): (NodeId, V3, M3),
        given: Option<[NodeId; 10]>,
    ) -> LocalBody {
        // The floating base (a ball joint's child) keeps its own frame: `v` and `τ` are in it.
        let align = if matches!(self.kind[k], JointKind::Free | JointKind::Spherical) {
            Placement::IDENTITY.rot
        } else {
            align_z(axis)
        };
        let parent_align = self.parent[k].map_or(Placement::IDENTITY.rot, |p| self.local[p].align);
        let pt = tr(&parent_align);
        let rot = mul(&mul(&pt, &placement.rot), &align);
        let xyz = mulv(&pt, &placement.xyz);
        let q = self.joint_q[k];
        let (sin, cos) = match self.kind[k] {
            JointKind::Revolute => (self.g.sin(q), self.g.cos(q)),
            JointKind::Prismatic | JointKind::Free | JointKind::Spherical => {
                (self.g.zero(), self.g.one())
            }
        };
        let at = self.const_mat(&tr(&align));
        let a = self.const_mat(&align);
        if let Some(pi) = given {
            let (h, i_o) = moments(&pi);
            let first = self.mat_vec(&at, &h);
            let ia = self.mat_mul(&i_o, &a);
            let io = self.mat_mul(&at, &ia);
            return LocalBody {
                align,
                rot,
                xyz,
                sin,
                cos,
                mass: pi[0],
                first,
                inertia: io,
                params: pi,
            };
        }
        let c = self.mat_vec(&at, &com);
        let ia = self.mat_mul(&inertia, &a);
        let ic = self.mat_mul(&at, &ia);
        let first = self.scale(mass, &c);
        // About the origin: the parallel-axis shift of a body whose first moment about its COG is 0.
        let zero = self.g.zero();
        let (_, io) = self.shift_inertia(mass, &[zero; 3], &ic, &c);
        let params = self.dynamic_parameters((mass, com, inertia));
        LocalBody {
            align,
            rot,
            xyz,
            sin,
            cos,
            mass,
            first,
            inertia: io,
            params,
        }
    }

    /// `π = [m, m·c, I_O entries]` ([`LocalBody::params`]) of a body given by its mass, COG and
    /// inertia about the COG (body frame).
    pub(super) fn dynamic_parameters(
        &mut self,
        (mass, com, inertia): (NodeId, V3, M3),
    ) -> [NodeId; 10] {
        let zero = self.g.zero();
        let (h, io) = self.shift_inertia(mass, &[zero; 3], &inertia, &com);
        let mut params = [mass; 10];
        params[1..4].copy_from_slice(&h);
        for (k, &(r, c)) in INERTIA_ENTRIES.iter().enumerate() {
            params[4 + k] = io[r][c];
        }
        params
    }

    /// `ᵖR_iᵀ v`: a parent-frame vector in body `i`'s aligned frame.
    fn turn_down(&mut self, i: usize, v: &V3) -> V3 {
        let e = self.const_mat(&self.local[i].rot.clone());
        let u = self.mat_tr_vec(&e, v);
        if let Some(sp) = &self.sph[i] {
            // ᵖR_i = E_i R(quat).
            let r = sp.rot;
            return self.mat_tr_vec(&r, &u);
        }
        if self.kind[i] != JointKind::Revolute {
            return u;
        }
        let (s, c) = (self.local[i].sin, self.local[i].cos);
        // R_z(θ)ᵀ u = [c u0 + s u1, c u1 − s u0, u2]
        let a = self.g.mul(c, u[0]);
        let b = self.g.mul(s, u[1]);
        let x = self.g.add(a, b);
        let a = self.g.mul(c, u[1]);
        let b = self.g.mul(s, u[0]);
        let y = self.g.sub(a, b);
        [x, y, u[2]]
    }

    /// `ᵖR_i v`: a vector of body `i`'s aligned frame in its parent's.
    fn turn_up(&mut self, i: usize, v: &V3) -> V3 {
        let u = if let Some(sp) = &self.sph[i] {
            let r = sp.rot;
            self.mat_vec(&r, v)
        } else if self.kind[i] != JointKind::Revolute {
            *v
        } else {
            let (s, c) = (self.local[i].sin, self.local[i].cos);
            // R_z(θ) v = [c v0 − s v1, s v0 + c v1, v2]
            let a = self.g.mul(c, v[0]);
            let b = self.g.mul(s, v[1]);
            let x = self.g.sub(a, b);
            let a = self.g.mul(s, v[0]);
            let b = self.g.mul(c, v[1]);
            let y = self.g.add(a, b);
            [x, y, v[2]]
        };
        let e = self.const_mat(&self.local[i].rot.clone());
        self.mat_vec(&e, &u)
    }

    /// `θ_i e_z`: where a prismatic joint moved body `i`'s origin (aligned frame).
    fn slide(&mut self, i: usize) -> V3 {
        let zero = self.g.zero();
        [zero, zero, self.joint_q[i]]
    }

    /// A wrench of body `i`'s frame moved to its parent's: `(ᵖR f, ᵖR n' + r × ᵖR f)`, with
    /// `n' = n + d × f` for a prismatic joint's slide `d`.
    fn wrench_to_parent(&mut self, i: usize, (f, n): &Wrench) -> Wrench {
        let mut n = *n;
        if self.kind[i] == JointKind::Prismatic {
            let d = self.slide(i);
            let df = self.cross(&d, f);
            n = self.vadd(&n, &df);
        }
        let fp = self.turn_up(i, f);
        let np = self.turn_up(i, &n);
        let r = self.const_vec(&self.local[i].xyz.clone());
        let rf = self.cross(&r, &fp);
        (fp, self.vadd(&np, &rf))
    }

    /// Inverse dynamics by the recursive Newton–Euler algorithm in aligned link frames (the
    /// module docs), per body, before mimic joints are summed into their coordinates.
    /// `external[i]`, if given, is a force and a moment about body `i`'s origin, world frame.
    /// The forward pass of the Newton–Euler recursion in aligned link frames: per body
    /// `(ω, ω̇, a)` (angular velocity, angular acceleration, origin acceleration), with the
    /// joint rates and accelerations where `qd` / `qdd` (zero otherwise) and the ground
    /// accelerating at `−g` when `gravity`.
    fn kinematics(&mut self, qd: bool, qdd: bool, gravity: bool) -> Vec<(V3, V3, V3)> {
        let n = self.bodies.len();
        let zero = self.g.zero();
        let z3 = [zero; 3];
        let a_ground = if gravity {
            self.gravity.map(|x| self.g.neg(x))
        } else {
            z3
        };
        let mut out: Vec<(V3, V3, V3)> = Vec::with_capacity(n);
        for i in 0..n {
            if self.kind[i] == JointKind::Free {
                out.push(self.base_motion(qd, qdd, gravity));
                continue;
            }
            let (w_p, wd_p, a_p) = match self.parent[i] {
                None => (z3, z3, a_ground),
                Some(p) => out[p],
            };
            let rate = if qd { self.joint_qd[i] } else { zero };
            let accel = if qdd { self.joint_qdd[i] } else { zero };
            // Acceleration of the joint origin, parent frame: a_p + ω̇_p × r + ω_p × (ω_p × r).
            let r = self.const_vec(&self.local[i].xyz.clone());
            let t1 = self.cross(&wd_p, &r);
            let wr = self.cross(&w_p, &r);
            let t2 = self.cross(&w_p, &wr);
            let a_j = self.vadd(&a_p, &t1);
            let a_j = self.vadd(&a_j, &t2);
            let a_j = self.turn_down(i, &a_j);
            let w_in = self.turn_down(i, &w_p);
            let wd_in = self.turn_down(i, &wd_p);
            let (w, wd, a) = match self.kind[i] {
                JointKind::Revolute => {
                    let w = [w_in[0], w_in[1], self.g.add(w_in[2], rate)];
                    // (ᵖRᵀ ω_p) × e_z θ̇ = θ̇ [w1, −w0, 0]
                    let x = self.g.mul(w_in[1], rate);
                    let y0 = self.g.mul(w_in[0], rate);
                    let y = self.g.neg(y0);
                    let wd = [
                        self.g.add(wd_in[0], x),
                        self.g.add(wd_in[1], y),
                        self.g.add(wd_in[2], accel),
                    ];
                    (w, wd, a_j)
                }
                JointKind::Spherical => {
                    // ω = ᵖRᵀ ω_p + w_rel, ω̇ = ᵖRᵀ ω̇_p + ẇ_rel + (ᵖRᵀ ω_p) × w_rel (child frame).
                    let sp = self.sph[i].clone().expect("a spherical joint's symbols");
                    let w_rel = if qd { sp.w } else { z3 };
                    let wd_rel = if qdd { sp.w_dot } else { z3 };
                    let w = self.vadd(&w_in, &w_rel);
                    let c = self.cross(&w_in, &w_rel);
                    let wd = self.vadd(&wd_in, &wd_rel);
                    (w, self.vadd(&wd, &c), a_j)
                }
                JointKind::Prismatic => {
                    let d = self.slide(i);
                    let t1 = self.cross(&wd_in, &d);
                    let wdd = self.cross(&w_in, &d);
                    let t2 = self.cross(&w_in, &wdd);
                    let ez = [zero, zero, rate];
                    let cor = self.cross(&w_in, &ez);
                    let cor = cor.map(|x| self.g.scale(2.0, x));
                    let mut a = self.vadd(&a_j, &t1);
                    a = self.vadd(&a, &t2);
                    a = self.vadd(&a, &cor);
                    a[2] = self.g.add(a[2], accel);
                    (w_in, wd_in, a)
                }
                JointKind::Free => unreachable!("handled above"),
            };
            out.push((w, wd, a));
        }
        out
    }

    /// The floating base's `(ω, ω̇, a)` in its own frame: `ω_b`, `ω̇_b` and the classical
    /// acceleration of its origin `v̇_b + ω_b × v_b`, with `− Rᵀ g` when `gravity` (the world's
    /// `a_ground = −g` seen from the base).
    fn base_motion(&mut self, qd: bool, qdd: bool, gravity: bool) -> (V3, V3, V3) {
        let zero = self.g.zero();
        let b = self.base.clone().expect("a free joint makes a base");
        let (w, v) = if qd {
            (b.ang, b.lin)
        } else {
            ([zero; 3], [zero; 3])
        };
        let (wd, vd) = if qdd {
            (b.ang_dot, b.lin_dot)
        } else {
            ([zero; 3], [zero; 3])
        };
        let wv = self.cross(&w, &v);
        let mut a = self.vadd(&vd, &wv);
        if gravity {
            let g = self.gravity;
            let gb = self.mat_tr_vec(&b.rot, &g);
            a = self.vsub(&a, &gb);
        }
        (w, wd, a)
    }

    /// Inverse dynamics by the recursive Newton–Euler algorithm in aligned link frames (the
    /// module docs), per body, before mimic joints are summed into their coordinates.
    /// `external[i]`, if given, is a force and a moment about body `i`'s origin, world frame.
    pub fn rnea_local(
        &mut self,
        qd: bool,
        qdd: bool,
        gravity: bool,
        external: &[(V3, V3)],
    ) -> Vec<NodeId> {
        let n = self.bodies.len();
        let zero = self.g.zero();
        let motion = self.kinematics(qd, qdd, gravity);
        let mut wrench: Vec<Wrench> = Vec::with_capacity(n);
        for (i, &(w, wd, a)) in motion.iter().enumerate() {
            let b = self.local[i].clone();
            // f = m a + ω̇ × h + ω × (ω × h)
            let ma = self.scale(b.mass, &a);
            let wdh = self.cross(&wd, &b.first);
            let wh = self.cross(&w, &b.first);
            let wwh = self.cross(&w, &wh);
            let f = self.vadd(&ma, &wdh);
            let f = self.vadd(&f, &wwh);
            // n = Ī ω̇ + ω × Ī ω + h × a
            let iwd = self.mat_vec(&b.inertia, &wd);
            let iw = self.mat_vec(&b.inertia, &w);
            let gyro = self.cross(&w, &iw);
            let ha = self.cross(&b.first, &a);
            let nm = self.vadd(&iwd, &gyro);
            let mut nm = self.vadd(&nm, &ha);
            let mut f = f;
            if let Some((fe, ne)) = external.get(i)
                && !(fe.iter().chain(ne).all(|&x| self.g.is_zero(x)))
            {
                // World → aligned body frame: (R_i A_i)ᵀ.
                let rot = self.bodies[i].rot;
                let a = self.const_mat(&b.align);
                let ra = self.mat_mul(&rot, &a);
                let fl = self.mat_tr_vec(&ra, fe);
                let nl = self.mat_tr_vec(&ra, ne);
                f = self.vadd(&f, &fl);
                nm = self.vadd(&nm, &nl);
            }
            wrench.push((f, nm));
        }
        let mut tau = vec![zero; self.slots()];
        for i in (0..n).rev() {
            let (f, nm) = wrench[i];
            let s = self.slot(i);
            match self.kind[i] {
                JointKind::Revolute => tau[s] = nm[2],
                JointKind::Prismatic => tau[s] = f[2],
                // The moment about the joint point, child frame (`S = [0; 1]`).
                JointKind::Spherical => tau[s..s + 3].copy_from_slice(&nm),
                // The wrench on the base, base frame: force, then moment about its origin.
                JointKind::Free => {
                    tau[s..s + 3].copy_from_slice(&f);
                    tau[s + 3..s + 6].copy_from_slice(&nm);
                }
            }
            if let Some(p) = self.parent[i] {
                let (fp, np) = self.wrench_to_parent(i, &(f, nm));
                wrench[p].0 = self.vadd(&wrench[p].0, &fp);
                wrench[p].1 = self.vadd(&wrench[p].1, &np);
            }
        }
        tau
    }

    /// The joint-torque regressor `Y` with `τ = Y π`, per body before mimic joints are summed:
    /// column `10 j + p` is the torque of every joint when all inertial parameters are zero but
    /// parameter `p` of body `j` ([`LocalBody::params`], in the body's own frame) is 1.
    ///
    /// `τ` is linear in each body's `(m, h, Ī)`: `f = m a + ω̇ × h + ω × (ω × h)`,
    /// `n = Ī ω̇ + ω × Ī ω + h × a`. A body-frame parameter enters the aligned frame as
    /// `h = A_jᵀ e_k` or `Ī = A_jᵀ E A_j` (`E` the unit symmetric matrix of the entry); its
    /// wrench is carried to the root as in [`Self::rnea_local`], and `τ_i` read at every joint
    /// on the way.
    pub fn regressor_local(&mut self) -> Vec<Vec<NodeId>> {
        let n = self.bodies.len();
        let zero = self.g.zero();
        let z3 = [zero; 3];
        let motion = self.kinematics(true, true, true);
        let mut columns = Vec::with_capacity(10 * n);
        for (j, &(w, wd, a)) in motion.iter().enumerate() {
            let at = tr(&self.local[j].align);
            let mut wrenches: Vec<Wrench> = vec![(a, z3)];
            for k in 0..3 {
                // h = Aᵀ e_k: column k of Aᵀ, row k of A.
                let h = self.const_vec(&self.local[j].align[k].clone());
                let wdh = self.cross(&wd, &h);
                let wh = self.cross(&w, &h);
                let wwh = self.cross(&w, &wh);
                let f = self.vadd(&wdh, &wwh);
                let nm = self.cross(&h, &a);
                wrenches.push((f, nm));
            }
            for &(r, c) in &INERTIA_ENTRIES {
                let mut e = [[0.0; 3]; 3];
                e[r][c] = 1.0;
                e[c][r] = 1.0;
                let ia = self.const_mat(&mul(&mul(&at, &e), &self.local[j].align));
                let iwd = self.mat_vec(&ia, &wd);
                let iw = self.mat_vec(&ia, &w);
                let gyro = self.cross(&w, &iw);
                wrenches.push((z3, self.vadd(&iwd, &gyro)));
            }
            for mut wr in wrenches {
                let mut tau = vec![zero; self.slots()];
                let mut i = j;
                loop {
                    let s = self.slot(i);
                    match self.kind[i] {
                        JointKind::Revolute => tau[s] = wr.1[2],
                        JointKind::Prismatic => tau[s] = wr.0[2],
                        JointKind::Spherical => tau[s..s + 3].copy_from_slice(&wr.1),
                        JointKind::Free => {
                            tau[s..s + 3].copy_from_slice(&wr.0);
                            tau[s + 3..s + 6].copy_from_slice(&wr.1);
                        }
                    }
                    let Some(p) = self.parent[i] else { break };
                    wr = self.wrench_to_parent(i, &wr);
                    i = p;
                }
                columns.push(tau);
            }
        }
        columns
    }

    /// Body-level upper triangle of `H` by composite inertias in aligned link frames:
    /// `((k, l), H_kl)` for `k` on the path of `l`.
    // Symmetric 3 × 3 blocks read best with explicit indices.
    #[allow(clippy::needless_range_loop)]
    pub fn mass_matrix_local(&mut self) -> Vec<((usize, usize), NodeId)> {
        let n = self.bodies.len();
        let zero = self.g.zero();
        let mut mass: Vec<NodeId> = self.local.iter().map(|b| b.mass).collect();
        let mut first: Vec<V3> = self.local.iter().map(|b| b.first).collect();
        let mut inertia: Vec<M3> = self.local.iter().map(|b| b.inertia).collect();
        for i in (0..n).rev() {
            let Some(p) = self.parent[i] else { continue };
            let (m, mut h, mut io) = (mass[i], first[i], inertia[i]);
            if self.kind[i] == JointKind::Prismatic {
                let d = self.slide(i);
                (h, io) = self.shift_inertia(m, &h, &io, &d);
            }
            // Turn: h_R = ᵖR h, Ī_R = ᵖR Ī ᵖRᵀ (columns turned, then rows).
            let h_r = self.turn_up(i, &h);
            let cols: Vec<V3> = (0..3)
                .map(|c| {
                    let col = [io[0][c], io[1][c], io[2][c]];
                    self.turn_up(i, &col)
                })
                .collect();
            let mut turned = [[zero; 3]; 3];
            for r in 0..3 {
                let row = [cols[0][r], cols[1][r], cols[2][r]];
                let t = self.turn_up(i, &row);
                for c in r..3 {
                    turned[r][c] = t[c];
                    turned[c][r] = t[c];
                }
            }
            let r = self.const_vec(&self.local[i].xyz.clone());
            let (h_p, io_p) = self.shift_inertia(m, &h_r, &turned, &r);
            mass[p] = self.g.add(mass[p], m);
            first[p] = self.vadd(&first[p], &h_p);
            for a in 0..3 {
                for b in a..3 {
                    inertia[p][a][b] = self.g.add(inertia[p][a][b], io_p[a][b]);
                    inertia[p][b][a] = inertia[p][a][b];
                }
            }
        }
        let mut entries = Vec::new();
        for l in 0..n {
            let (h, io) = (first[l], inertia[l]);
            if self.kind[l] == JointKind::Free {
                entries.extend(self.base_block(mass[l], &h, &io));
                continue;
            }
            let sl = self.slot(l);
            // F = I^c S: revolute S = [e_z; 0] (angular first), prismatic [0; e_z], spherical
            // the three angular columns `[e_k; 0]` (f = e_k × h, n = Ī e_k).
            let columns: Vec<(usize, Wrench)> = match self.kind[l] {
                JointKind::Revolute => {
                    let f = [self.g.neg(h[1]), h[0], zero];
                    vec![(sl, (f, [io[0][2], io[1][2], io[2][2]]))]
                }
                JointKind::Prismatic => {
                    let nm = [h[1], self.g.neg(h[0]), zero];
                    vec![(sl, ([zero, zero, mass[l]], nm))]
                }
                JointKind::Spherical => (0..3)
                    .map(|k| {
                        let mut e = [zero; 3];
                        e[k] = self.g.one();
                        (sl + k, (self.cross(&e, &h), [io[0][k], io[1][k], io[2][k]]))
                    })
                    .collect(),
                JointKind::Free => unreachable!("handled above"),
            };
            for (sc, mut w) in columns {
                let mut j = l;
                loop {
                    let sj = self.slot(j);
                    match self.kind[j] {
                        JointKind::Revolute => entries.push(((sj, sc), w.1[2])),
                        JointKind::Prismatic => entries.push(((sj, sc), w.0[2])),
                        // A ball joint's three rows (its own block: the upper triangle).
                        JointKind::Spherical => {
                            for r in 0..3 {
                                if sj + r <= sc {
                                    entries.push(((sj + r, sc), w.1[r]));
                                }
                            }
                        }
                        // The base's rows of column l: the whole wrench, base frame.
                        JointKind::Free => {
                            for r in 0..6 {
                                let x = if r < 3 { w.0[r] } else { w.1[r - 3] };
                                entries.push(((sj + r, sc), x));
                            }
                            break;
                        }
                    }
                    let Some(p) = self.parent[j] else { break };
                    w = self.wrench_to_parent(j, &w);
                    j = p;
                }
            }
        }
        entries
    }

    /// The base's 6 × 6 block of `H`: the composite inertia of the whole mechanism about the
    /// base origin, base frame, `[[m 1, −[h]×], [[h]×, Ī]]` (rows force then moment, columns
    /// linear then angular velocity), upper triangle as `((r, c), node)`.
    fn base_block(&mut self, m: NodeId, h: &V3, io: &M3) -> Vec<((usize, usize), NodeId)> {
        let zero = self.g.zero();
        let mut cols: Vec<Wrench> = Vec::with_capacity(6);
        for k in 0..3 {
            // v = e_k: f = m e_k, n = h × e_k.
            let mut f = [zero; 3];
            f[k] = m;
            let mut e = [zero; 3];
            e[k] = self.g.one();
            cols.push((f, self.cross(h, &e)));
        }
        for k in 0..3 {
            // ω = e_k: f = e_k × h, n = Ī e_k.
            let mut e = [zero; 3];
            e[k] = self.g.one();
            cols.push((self.cross(&e, h), [io[0][k], io[1][k], io[2][k]]));
        }
        let mut out = Vec::new();
        for (c, (f, nm)) in cols.iter().enumerate() {
            for r in 0..=c {
                out.push(((r, c), if r < 3 { f[r] } else { nm[r - 3] }));
            }
        }
        out
    }

    /// Mass `m`, first moment `h` and inertia `Ī` about the origin of a body, expressed about a
    /// point `−r` instead (its origin moved to `r` in the new frame):
    /// `h' = h + m r`, `Ī' = Ī + m (|r|² 1 − r rᵀ) + 2 (r·h) 1 − h rᵀ − r hᵀ`.
    #[allow(clippy::needless_range_loop)]
    pub(super) fn shift_inertia(&mut self, m: NodeId, h: &V3, io: &M3, r: &V3) -> (V3, M3) {
        let mr = self.scale(m, r);
        let h2 = self.vadd(h, &mr);
        let r2 = self.dot(r, r);
        let rh = self.dot(r, h);
        let mr2 = self.g.mul(m, r2);
        let two_rh = self.g.scale(2.0, rh);
        let diag = self.g.add(mr2, two_rh);
        let mut out = *io;
        for a in 0..3 {
            for b in a..3 {
                let rr = self.g.mul(r[a], r[b]);
                let mrr = self.g.mul(m, rr);
                let hr = self.g.mul(h[a], r[b]);
                let rh_ = self.g.mul(r[a], h[b]);
                let mut terms = vec![io[a][b]];
                if a == b {
                    terms.push(diag);
                }
                let off = self.g.sum(&[mrr, hr, rh_]);
                let neg = self.g.neg(off);
                terms.push(neg);
                out[a][b] = self.g.sum(&terms);
                out[b][a] = out[a][b];
            }
        }
        (h2, out)
    }
}
