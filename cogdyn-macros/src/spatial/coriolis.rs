//! The Coriolis matrix of any spatial tree, floating bases and ball joints included, by
//! world-frame spatial algebra.
//!
//! With every body's spatial velocity `v_k = J_k v` (world frame, Plücker coordinates
//! `[ω; v_O]`, `v_O` the velocity of the body point at the world origin), the mass matrix is
//! `H = Σ_k J_kᵀ I_k J_k` and the velocity part of the bias is
//! `Σ_k J_kᵀ (I_k J̇_k v + v_k ×* I_k v_k)`. The matrix
//!
//! ```text
//! C = Σ_k J_kᵀ (I_k J̇_k + B_k J_k),   B_k = ½ ((v_k ×*) I_k − I_k (v_k ×) + (I_k v_k) ×̄*)
//! ```
//!
//! (`(f ×̄*) x = x ×* f`) has `C v` = that velocity part, because `B_k v_k = v_k ×* I_k v_k`;
//! and `Ḣ − 2C` is skew-symmetric, because `İ_k = (v_k ×*) I_k − I_k (v_k ×)` makes
//! `İ_k − 2 B_k = −(I_k v_k) ×̄*` skew. Both hold for any velocity coordinates with
//! `v_k = J_k v`, so also for a floating base's body-frame twist and a ball joint's child-frame
//! angular velocity, where `½ ∂B/∂v` (the Christoffel form of holonomic coordinates) is not
//! skew. It is the matrix Pinocchio's `computeCoriolisMatrix` computes.
//!
//! Evaluated without forming `J`: a joint's column `S_s` (one per velocity coordinate of the
//! joint, "slot") is fixed in its child body, so `Ṡ_s = v_b × S_s` with `b` that body; the sum
//! over the bodies `k` that both columns move is over the subtree of the deeper body `d`, so
//! with the composites `I^C_d = Σ_{k ⪰ d} I_k`, `B^C_d = Σ_{k ⪰ d} B_k`:
//!
//! ```text
//! C_{s1 s2} = S_s1 · (I^C_d Ṡ_s2 + B^C_d S_s2)              body(s1) ⪯ body(s2) = d
//!           = (I^C_d S_s1) · Ṡ_s2 + (B^C_dᵀ S_s1) · S_s2     body(s2) ≺ body(s1) = d
//!           = 0                                              otherwise
//! ```
//!
//! then summed into velocity coordinates with the slots' factors (mimic multipliers).

use super::kin::{Symbolic, V3};
use super::model::JointKind;
use crate::sym::NodeId;

pub(super) type V6 = [NodeId; 6];
pub(super) type M6 = [[NodeId; 6]; 6];

impl Symbolic {
    /// The columns `S_s` (world, `[ω; v_O]`) of body `k`'s joint, one per slot, with the slot's
    /// rate (`v_b = v_parent + Σ_s S_s rate_s`).
    pub(super) fn slot_columns(&mut self, k: usize) -> Vec<(V6, NodeId)> {
        let zero = self.g.zero();
        let b = self.bodies[k].clone();
        // `[e; p × e]`: a rotation about the axis `e` through the body origin `p`.
        let turn = |s: &mut Self, e: V3| {
            let m = s.cross(&b.pos, &e);
            [e[0], e[1], e[2], m[0], m[1], m[2]]
        };
        // The body frame's axes, world.
        let e: [V3; 3] = [0, 1, 2].map(|c| [0, 1, 2].map(|r| b.rot[r][c]));
        match self.kind[k] {
            JointKind::Revolute => vec![(turn(self, b.axis), self.joint_qd[k])],
            JointKind::Prismatic => {
                let z = b.axis;
                vec![([zero, zero, zero, z[0], z[1], z[2]], self.joint_qd[k])]
            }
            JointKind::Free => {
                let base = self.base.clone().expect("a free joint makes a base");
                let mut out: Vec<(V6, NodeId)> = (0..3)
                    .map(|m| ([zero, zero, zero, e[m][0], e[m][1], e[m][2]], base.lin[m]))
                    .collect();
                for (em, rate) in e.iter().zip(base.ang) {
                    out.push((turn(self, *em), rate));
                }
                out
            }
            JointKind::Spherical => {
                let w = self.sph[k].as_ref().expect("a spherical joint's symbols").w;
                (0..3).map(|m| (turn(self, e[m]), w[m])).collect()
            }
        }
    }

    /// `C(q, v)`, row-major `nv × nv` (see the module docs).
    pub fn coriolis_spatial(&mut self) -> Vec<NodeId> {
        let n = self.bodies.len();
        let zero = self.g.zero();
        let mut cols: Vec<Vec<(V6, NodeId)>> = Vec::with_capacity(n);
        let mut vel: Vec<V6> = Vec::with_capacity(n);
        let mut inertia: Vec<M6> = Vec::with_capacity(n);
        let mut coriolis: Vec<M6> = Vec::with_capacity(n);
        for k in 0..n {
            let c = self.slot_columns(k);
            let mut v = self.parent[k].map_or([zero; 6], |p| vel[p]);
            for (s, rate) in &c {
                for r in 0..6 {
                    let t = self.g.mul(s[r], *rate);
                    v[r] = self.g.add(v[r], t);
                }
            }
            let i6 = self.spatial_inertia(k);
            coriolis.push(self.body_coriolis(&i6, &v));
            inertia.push(i6);
            cols.push(c);
            vel.push(v);
        }
        // Composites, leaves first (parents come before their children).
        for k in (0..n).rev() {
            if let Some(p) = self.parent[k] {
                for r in 0..6 {
                    for c in 0..6 {
                        inertia[p][r][c] = self.g.add(inertia[p][r][c], inertia[k][r][c]);
                        coriolis[p][r][c] = self.g.add(coriolis[p][r][c], coriolis[k][r][c]);
                    }
                }
            }
        }
        // Per slot: S, Ṡ = v_b × S, y = I^C Ṡ + B^C S, p = I^C S, r = B^Cᵀ S.
        struct Slot {
            body: usize,
            s: V6,
            sd: V6,
            y: V6,
            p: V6,
            r: V6,
        }
        let mut slots: Vec<Slot> = Vec::new();
        for (b, c) in cols.iter().enumerate() {
            for (s, _) in c {
                let sd = self.motion_cross(&vel[b], s);
                let isd = self.mat6_vec(&inertia[b], &sd, false);
                let bs = self.mat6_vec(&coriolis[b], s, false);
                let y = [0, 1, 2, 3, 4, 5].map(|r| self.g.add(isd[r], bs[r]));
                let p = self.mat6_vec(&inertia[b], s, false);
                let r = self.mat6_vec(&coriolis[b], s, true);
                slots.push(Slot {
                    body: b,
                    s: *s,
                    sd,
                    y,
                    p,
                    r,
                });
            }
        }
        let nv = self.nv();
        let mut out = vec![zero; nv * nv];
        for (i, a) in slots.iter().enumerate() {
            for (j, b) in slots.iter().enumerate() {
                let entry = if self.path[b.body].contains(&a.body) {
                    self.dot6(&a.s, &b.y)
                } else if self.path[a.body].contains(&b.body) {
                    let x = self.dot6(&a.p, &b.sd);
                    let y = self.dot6(&a.r, &b.s);
                    self.g.add(x, y)
                } else {
                    continue;
                };
                let (ci, ki) = self.slot_coordinate(i);
                let (cj, kj) = self.slot_coordinate(j);
                let t = self.g.scale(ki * kj, entry);
                out[ci * nv + cj] = self.g.add(out[ci * nv + cj], t);
            }
        }
        out
    }

    /// Body `k`'s spatial inertia about the world origin, world axes:
    /// `[[I_O, [h]×], [[h]×ᵀ, m 1]]` with `h = m c` and `I_O = R I_C Rᵀ + m (|c|² 1 − c cᵀ)`.
    #[allow(clippy::needless_range_loop)] // a symmetric 3 × 3 by index
    pub(super) fn spatial_inertia(&mut self, k: usize) -> M6 {
        let b = self.bodies[k].clone();
        let zero = self.g.zero();
        // `R I_C Rᵀ`, upper triangle, mirrored.
        let ri = self.mat_mul(&b.rot, &b.inertia);
        let mut io = [[zero; 3]; 3];
        for r in 0..3 {
            for c in r..3 {
                let terms: Vec<NodeId> =
                    (0..3).map(|l| self.g.mul(ri[r][l], b.rot[c][l])).collect();
                let ic = self.g.sum(&terms);
                // + m (|c|² δ_rc − c_r c_c)
                let shift = if r == c {
                    let (a, d) = ((r + 1) % 3, (r + 2) % 3);
                    let x = self.g.mul(b.cog[a], b.cog[a]);
                    let y = self.g.mul(b.cog[d], b.cog[d]);
                    self.g.add(x, y)
                } else {
                    let x = self.g.mul(b.cog[r], b.cog[c]);
                    self.g.neg(x)
                };
                let shift = self.g.mul(b.mass, shift);
                io[r][c] = self.g.add(ic, shift);
                io[c][r] = io[r][c];
            }
        }
        let h = self.scale(b.mass, &b.cog);
        let hx = self.skew(&h);
        let mut out = [[zero; 6]; 6];
        for r in 0..3 {
            for c in 0..3 {
                out[r][c] = io[r][c];
                out[r][3 + c] = hx[r][c];
                out[3 + r][c] = hx[c][r];
            }
            out[3 + r][3 + r] = b.mass;
        }
        out
    }

    /// `B = ½ ((v ×*) I − I (v ×) + (I v) ×̄*)` of one body, as `½ (M + Mᵀ + F)` with
    /// `M = (v ×*) I` (so `Mᵀ = −I (v ×)`, `I` being symmetric) and `F x = x ×* (I v)`.
    pub(super) fn body_coriolis(&mut self, i6: &M6, v: &V6) -> M6 {
        let zero = self.g.zero();
        let w = [v[0], v[1], v[2]];
        let lin = [v[3], v[4], v[5]];
        let (wx, vx) = (self.skew(&w), self.skew(&lin));
        // (v ×*) = [[ω×, v×], [0, ω×]].
        let mut cross = [[zero; 6]; 6];
        for r in 0..3 {
            for c in 0..3 {
                cross[r][c] = wx[r][c];
                cross[r][3 + c] = vx[r][c];
                cross[3 + r][3 + c] = wx[r][c];
            }
        }
        let mut m = [[zero; 6]; 6];
        for r in 0..6 {
            for c in 0..6 {
                let terms: Vec<NodeId> =
                    (0..6).map(|l| self.g.mul(cross[r][l], i6[l][c])).collect();
                m[r][c] = self.g.sum(&terms);
            }
        }
        // x ×* [L; p] = [a × L + b × p; a × p] = [[−[L]×, −[p]×], [−[p]×, 0]] x.
        let f = self.mat6_vec(i6, v, false);
        let (lx, px) = (
            self.skew(&[f[0], f[1], f[2]]),
            self.skew(&[f[3], f[4], f[5]]),
        );
        let mut fm = [[zero; 6]; 6];
        for r in 0..3 {
            for c in 0..3 {
                fm[r][c] = self.g.neg(lx[r][c]);
                fm[r][3 + c] = self.g.neg(px[r][c]);
                fm[3 + r][c] = self.g.neg(px[r][c]);
            }
        }
        let mut out = [[zero; 6]; 6];
        for r in 0..6 {
            for c in 0..6 {
                let s = self.g.sum(&[m[r][c], m[c][r], fm[r][c]]);
                out[r][c] = self.g.scale(0.5, s);
            }
        }
        out
    }

    /// `[a]×`.
    pub(super) fn skew(&mut self, a: &V3) -> [[NodeId; 3]; 3] {
        let zero = self.g.zero();
        let n = a.map(|x| self.g.neg(x));
        [[zero, n[2], a[1]], [a[2], zero, n[0]], [n[1], a[0], zero]]
    }

    /// `a × b` of motions `[ω; v]`: `[ω_a × ω_b; ω_a × v_b + v_a × ω_b]`.
    pub(super) fn motion_cross(&mut self, a: &V6, b: &V6) -> V6 {
        let (wa, va) = ([a[0], a[1], a[2]], [a[3], a[4], a[5]]);
        let (wb, vb) = ([b[0], b[1], b[2]], [b[3], b[4], b[5]]);
        let w = self.cross(&wa, &wb);
        let x = self.cross(&wa, &vb);
        let y = self.cross(&va, &wb);
        let v = self.vadd(&x, &y);
        [w[0], w[1], w[2], v[0], v[1], v[2]]
    }

    /// `A x`, or `Aᵀ x` when `transpose`.
    pub(super) fn mat6_vec(&mut self, a: &M6, x: &V6, transpose: bool) -> V6 {
        [0, 1, 2, 3, 4, 5].map(|r| {
            let terms: Vec<NodeId> = (0..6)
                .map(|c| {
                    let e = if transpose { a[c][r] } else { a[r][c] };
                    self.g.mul(e, x[c])
                })
                .collect();
            self.g.sum(&terms)
        })
    }

    pub(super) fn dot6(&mut self, a: &V6, b: &V6) -> NodeId {
        let terms: Vec<NodeId> = (0..6).map(|r| self.g.mul(a[r], b[r])).collect();
        self.g.sum(&terms)
    }
}

#[cfg(test)]
pub(super) mod tests {
    use super::super::kin::Symbolic;
    use crate::sym::NodeId;
    use quote::quote;

    pub(in crate::spatial) fn build(input: proc_macro2::TokenStream) -> Symbolic {
        let parsed: super::super::parse::Input = syn::parse2(input).unwrap();
        let m = super::super::build::build(&parsed).unwrap_or_else(|e| panic!("{e}"));
        Symbolic::build(&m)
    }

    /// A state from `seed`: coordinates, rates and accelerations, base pose, twist and its
    /// rate, ball-joint quaternions, rates and their rates.
    pub(in crate::spatial) fn state(s: &Symbolic, seed: f64) -> Vec<(NodeId, f64)> {
        let unit = |v: [f64; 4]| {
            let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
            v.map(|x| x / norm)
        };
        let mut values = Vec::new();
        for (k, c) in s.coords.iter().enumerate() {
            let k = k as f64;
            values.push((c.q, (0.4 - 0.37 * k + seed).sin() * 2.5));
            values.push((c.qd, (-0.6 + 0.29 * k - seed).cos() * 1.5));
            values.push((c.qdd, (0.3 + 0.71 * k + 2.0 * seed).sin() * 3.0));
        }
        if let Some(b) = &s.base {
            for k in 0..3 {
                let k = k as f64;
                values.push((b.pos[k as usize], 0.4 - 0.3 * k + seed));
                values.push((b.lin[k as usize], 0.7 - 0.5 * k - seed));
                values.push((b.ang[k as usize], -0.4 + 0.45 * k + 0.5 * seed));
                values.push((b.lin_dot[k as usize], 1.1 - 0.8 * k + seed));
                values.push((b.ang_dot[k as usize], -0.9 + 0.6 * k - seed));
            }
            values.extend(
                b.quat
                    .iter()
                    .copied()
                    .zip(unit([0.3, -0.5 + seed, 0.2, 0.79])),
            );
        }
        for (n, sp) in s.sph.iter().flatten().enumerate() {
            let f = n as f64 + seed;
            values.extend(
                sp.quat
                    .iter()
                    .copied()
                    .zip(unit([-0.2 + f, 0.6, 0.1 - f, 0.7])),
            );
            for k in 0..3 {
                values.push((sp.w[k], 0.5 - 0.4 * k as f64 + f));
                values.push((sp.w_dot[k], -1.5 + 0.9 * k as f64 - f));
            }
        }
        values
    }

    fn eval(s: &Symbolic, e: &[NodeId], values: &[(NodeId, f64)]) -> Vec<f64> {
        e.iter().map(|&x| s.g.eval(x, values)).collect()
    }

    fn full_mass_matrix(s: &mut Symbolic) -> Vec<NodeId> {
        let n = s.nv();
        let mut h = vec![s.g.zero(); n * n];
        for ((i, j), e) in s.mass_matrix_upper() {
            h[i * n + j] = e;
            h[j * n + i] = e;
        }
        h
    }

    /// Skewed axes, a prismatic joint along a skewed axis, a branch.
    pub(in crate::spatial) fn fixed_tree() -> proc_macro2::TokenStream {
        quote! {
            pub struct T;
            spatial;
            gravity: [0.3, -1.2, -9.81];
            link torso { mass: 3.0, inertia: [0.05, 0.002, -0.003, 0.06, 0.001, 0.04], cog: [0.02, -0.01, 0.05] }
            link arm { mass: 0.8, inertia: [0.004, 0.005, 0.002], cog: [0.0, 0.1, 0.02] }
            link slide { mass: 0.4, inertia: [0.001, 0.0002, 0.0, 0.0012, 0.0, 0.0009], cog: [0.03, 0.0, 0.01] }
            link leg { mass: 1.1, inertia: [0.006, 0.007, 0.003], cog: [0.0, 0.0, -0.15] }
            joint root: revolute { parent: ground, child: torso, xyz: [0.0, 0.0, 0.5], axis: [0.0, 0.6, 0.8] }
            joint shoulder: revolute { parent: torso, child: arm, xyz: [0.1, 0.2, 0.3], rpy: [0.2, -0.1, 0.4], axis: [1.0, 0.0, 0.0] }
            joint extend: prismatic { parent: arm, child: slide, xyz: [0.0, 0.2, 0.0], axis: [0.36, 0.48, 0.8] }
            joint hip: revolute { parent: torso, child: leg, xyz: [0.0, -0.1, -0.2], rpy: [0.0, PI / 2.0, 0.0], axis: [0.0, 0.6, 0.8] }
        }
    }

    /// A torso on `root` (a free joint or a revolute one) with two ball joints, a prismatic
    /// joint and a revolute one.
    pub(in crate::spatial) fn ball_tree(
        root: proc_macro2::TokenStream,
    ) -> proc_macro2::TokenStream {
        quote! {
            pub struct T;
            spatial;
            gravity: [0.3, -1.2, -9.81];
            link torso { mass: 3.0, inertia: [0.05, 0.002, -0.003, 0.06, 0.001, 0.04], cog: [0.02, -0.01, 0.05] }
            link arm { mass: 0.8, inertia: [0.004, 0.0003, 0.0001, 0.005, -0.0002, 0.002], cog: [0.0, 0.1, 0.02] }
            link slide { mass: 0.4, inertia: [0.001, 0.0002, 0.0, 0.0012, 0.0, 0.0009], cog: [0.03, 0.0, 0.01] }
            link leg { mass: 1.1, inertia: [0.006, 0.007, 0.003], cog: [0.0, 0.0, -0.15] }
            link foot { mass: 0.3, inertia: [0.001, 0.002, 0.0015], cog: [0.05, 0.0, -0.02] }
            #root
            joint shoulder: spherical { parent: torso, child: arm, xyz: [0.1, 0.2, 0.3], rpy: [0.2, -0.1, 0.4] }
            joint extend: prismatic { parent: arm, child: slide, xyz: [0.0, 0.2, 0.0], axis: [0.36, 0.48, 0.8] }
            joint hip: spherical { parent: torso, child: leg, xyz: [0.0, -0.1, -0.2], rpy: [0.0, PI / 2.0, 0.0] }
            joint ankle: revolute { parent: leg, child: foot, xyz: [0.0, 0.0, -0.3], axis: [0.0, 1.0, 0.0] }
        }
    }

    /// `C v = B − g`, and `Ḣ − 2C` skew-symmetric with `Ḣ = Σ_k (∂H/∂δ_k) v_k` along the
    /// configuration's tangent directions (symbolic derivatives of the link-frame `H`).
    fn check_identities(s: &mut Symbolic, seeds: &[f64]) {
        let n = s.nv();
        let c = s.coriolis_spatial();
        let b = s.rnea(true, false, true, &[]);
        let g = s.rnea(false, false, true, &[]);
        let h = full_mass_matrix(s);
        let dirs = s.tangent_directions();
        let v = s.velocity_symbols();
        let mut hdot = Vec::with_capacity(n * n);
        for &e in &h {
            let mut terms = Vec::new();
            for (dir, &vk) in dirs.iter().zip(&v) {
                for &(x, coef) in dir {
                    let d = s.g.diff(e, x);
                    let t = s.g.mul(coef, d);
                    terms.push(s.g.mul(t, vk));
                }
            }
            hdot.push(s.g.sum(&terms));
        }
        for &seed in seeds {
            let values = state(s, seed);
            let (c, b, g, hdot) = (
                eval(s, &c, &values),
                eval(s, &b, &values),
                eval(s, &g, &values),
                eval(s, &hdot, &values),
            );
            let v = eval(s, &v, &values);
            let scale = c.iter().chain(&b).fold(1.0f64, |m, x| m.max(x.abs()));
            for i in 0..n {
                let cv: f64 = (0..n).map(|j| c[i * n + j] * v[j]).sum();
                let want = b[i] - g[i];
                assert!(
                    (cv - want).abs() < 1e-12 * scale,
                    "(C v)_{i}: {cv} vs {want}"
                );
                for j in 0..n {
                    let k = hdot[i * n + j] - 2.0 * c[i * n + j];
                    let kt = hdot[j * n + i] - 2.0 * c[j * n + i];
                    assert!(
                        (k + kt).abs() < 1e-12 * scale,
                        "Ḣ − 2C at ({i}, {j}): {k} vs {kt}"
                    );
                }
            }
        }
    }

    #[test]
    fn fixed_base_equals_the_christoffel_form() {
        // Skewed axes, a prismatic joint, a branch: the Christoffel form `½ ∂B/∂q̇` is unique
        // for holonomic coordinates, and the spatial form must equal it entry by entry.
        let mut s = build(fixed_tree());
        let n = s.nv();
        let c = s.coriolis_spatial();
        let b = s.rnea(true, false, true, &[]);
        let qd = s.velocity_symbols();
        let mut christoffel = Vec::new();
        for &bi in &b {
            for &x in &qd {
                let d = s.g.diff(bi, x);
                christoffel.push(s.g.scale(0.5, d));
            }
        }
        for seed in [0.0, 0.7, -1.3] {
            let values = state(&s, seed);
            let (x, y) = (eval(&s, &c, &values), eval(&s, &christoffel, &values));
            for k in 0..n * n {
                assert!(
                    (x[k] - y[k]).abs() < 1e-12 * y[k].abs().max(1.0),
                    "C{k}: {} vs {}",
                    x[k],
                    y[k]
                );
            }
        }
        check_identities(&mut s, &[0.2]);
    }

    #[test]
    fn floating_and_ball_joints_keep_both_identities() {
        for floating in [true, false] {
            let root = if floating {
                quote!(joint root: free { child: torso })
            } else {
                quote!(joint root: revolute { parent: ground, child: torso, xyz: [0.0, 0.0, 0.5], axis: [0.0, 0.6, 0.8] })
            };
            let mut s = build(ball_tree(root));
            check_identities(&mut s, &[0.0, 0.45, -0.8]);
            // The holonomic Christoffel form `½ ∂B/∂v` does not pass: the identity test can
            // tell the two apart (body-frame twists and child-frame rates are not the rates
            // of coordinates).
            let n = s.nv();
            let b = s.rnea(true, false, true, &[]);
            let v = s.velocity_symbols();
            let half: Vec<NodeId> = b
                .iter()
                .flat_map(|&bi| v.iter().map(move |&x| (bi, x)))
                .collect::<Vec<_>>()
                .into_iter()
                .map(|(bi, x)| {
                    let d = s.g.diff(bi, x);
                    s.g.scale(0.5, d)
                })
                .collect();
            let h = full_mass_matrix(&mut s);
            let dirs = s.tangent_directions();
            let values = state(&s, 0.3);
            let vv = eval(&s, &v, &values);
            let mut worst = 0.0f64;
            let half = eval(&s, &half, &values);
            for i in 0..n {
                for j in 0..n {
                    let hd = |s: &mut Symbolic, e: NodeId| {
                        let mut acc = 0.0;
                        for (dir, vk) in dirs.iter().zip(&vv) {
                            for &(x, coef) in dir {
                                let d = s.g.diff(e, x);
                                acc += s.g.eval(d, &values) * s.g.eval(coef, &values) * vk;
                            }
                        }
                        acc
                    };
                    let (hij, hji) = (hd(&mut s, h[i * n + j]), hd(&mut s, h[j * n + i]));
                    let sum = hij - 2.0 * half[i * n + j] + hji - 2.0 * half[j * n + i];
                    worst = worst.max(sum.abs());
                }
            }
            assert!(worst > 1e-3, "½ ∂B/∂v is skew here too: {worst}");
        }
    }
}
