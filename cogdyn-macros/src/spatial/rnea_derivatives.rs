//! `∂τ/∂q` and `∂τ/∂q̇` of any spatial tree (floating bases, ball joints and mimic joints
//! included) in closed form, by world-frame spatial algebra: the analytical structure of
//! Pinocchio's `computeRNEADerivatives` (Carpentier and Mansard, RSS 2018), derived here for
//! our slots and emitted unrolled.
//!
//! World frame, Plücker coordinates at the world origin (motions `[ω; v_O]`, forces `[n_O; f]`).
//! Each slot `s` (one velocity coordinate of a joint, [`Symbolic::slot`]) has its column `S_s`,
//! fixed in the joint's child body `b`; `λ` is the parent body (the ground: `v = 0`,
//! `a = −g`). Bodies: `v_k = v_λ + Σ S_s q̇_s`, `a_k = a_λ + Σ (S_s q̈_s + (v_k × S_s) q̇_s)`,
//! `f_k = I_k a_k + v_k ×* I_k v_k`; `τ_i = S_i · F_{b(i)}` with `F_d = Σ_{k ⪰ d} f_k`.
//!
//! Moving `q_s` turns the subtree of `b(s)` rigidly about `S_s`. A quantity fixed in it (`S_l`,
//! `I_k`) varies as `S_s ×` (motions), `S_s ×*` (forces); velocities and accelerations vary so
//! too, plus what the parent's unmoved state adds:
//!
//! ```text
//! ∂v_k/∂q_s = S_s × v_k + w_s,                 w_s = v_λ × S_s
//! ∂a_k/∂q_s = S_s × a_k + u_s + w_s × v_k,     u_s = a_λ × S_s + v_λ × w_s
//! ∂f_k/∂q_s = S_s ×* f_k + I_k u_s + 2 B_k w_s (k ⪰ b(s))
//! ∂v_k/∂q̇_s = S_s,   ∂a_k/∂q̇_s = S_s × v_k + w_s + ṡ_s,   ṡ_s = v_b × S_s
//! ∂f_k/∂q̇_s = 2 B_k S_s + I_k (w_s + ṡ_s)
//! ```
//!
//! with `2 B_k x = I_k (x × v_k) + x ×* I_k v_k + v_k ×* I_k x` (the matrix of
//! [`super::coriolis`]). The rigid part cancels in `τ_i` where `S_i` turns with the subtree
//! (`(S_s × S_i) · F + S_i · (S_s ×* F) = 0`), so with the composites `I^C_d = Σ_{k ⪰ d} I_k`,
//! `B^C_d = Σ_{k ⪰ d} B_k`:
//!
//! ```text
//! b(i) ⪰ b(s):  ∂τ_i/∂q_s = (I^C S_i)·u_s + 2 (B^Cᵀ S_i)·w_s       ∂τ_i/∂q̇_s = 2 (B^Cᵀ S_i)·S_s + (I^C S_i)·(w_s + ṡ_s)
//! b(i) ≺ b(s):  ∂τ_i/∂q_s = S_i · (S_s ×* F + I^C u_s + 2 B^C w_s)   ∂τ_i/∂q̇_s = S_i · (2 B^C S_s + I^C (w_s + ṡ_s))
//! ```
//!
//! (composites at the deeper body of the two; zero when neither body is below the other), then
//! summed into velocity coordinates with the slots' factors. `q ⊕ δ e_s` of a floating base or
//! ball joint turns the child frame about its own axes and moves the base along its own axes,
//! which is exactly the rigid motion by `S_s`: these are the tangent-space derivatives.

use super::coriolis::V6;
use super::kin::{M3, Symbolic, V3};
use super::model::JointKind;
use crate::sym::NodeId;

impl Symbolic {
    /// The accelerations of body `k`'s slots, in the order of [`Self::slot_columns`].
    fn slot_accelerations(&self, k: usize) -> Vec<NodeId> {
        match self.kind[k] {
            JointKind::Revolute | JointKind::Prismatic => vec![self.joint_qdd[k]],
            JointKind::Free => {
                let base = self.base.as_ref().expect("a free joint makes a base");
                base.lin_dot.iter().chain(&base.ang_dot).copied().collect()
            }
            JointKind::Spherical => self.sph[k]
                .as_ref()
                .expect("a spherical joint's symbols")
                .w_dot
                .to_vec(),
        }
    }

    /// `a ×* f` of a motion `a = [ω; v]` and a force `f = [n; f]`: `[ω × n + v × f; ω × f]`.
    fn force_cross(&mut self, a: &V6, f: &V6) -> V6 {
        let (w, v) = ([a[0], a[1], a[2]], [a[3], a[4], a[5]]);
        let (n, l) = ([f[0], f[1], f[2]], [f[3], f[4], f[5]]);
        let x = self.cross(&w, &n);
        let y = self.cross(&v, &l);
        let top = self.vadd(&x, &y);
        let bottom = self.cross(&w, &l);
        [top[0], top[1], top[2], bottom[0], bottom[1], bottom[2]]
    }

    fn add6(&mut self, a: &V6, b: &V6) -> V6 {
        [0, 1, 2, 3, 4, 5].map(|r| self.g.add(a[r], b[r]))
    }

    /// `[top; bottom]`.
    fn join(top: V3, bottom: V3) -> V6 {
        [top[0], top[1], top[2], bottom[0], bottom[1], bottom[2]]
    }

    /// `A x` of a symmetric `3 × 3`.
    fn sym_vec(&mut self, a: &M3, x: &V3) -> V3 {
        self.mat_vec(a, x)
    }

    /// `I x = [I_O ω + h × v; m v − h × ω]` of a spatial inertia `(I_O, h, m)` (world, about
    /// the origin) and a motion `x = [ω; v]`.
    fn inertia_times(&mut self, i: &Inertia, x: &V6) -> V6 {
        let (w, v) = ([x[0], x[1], x[2]], [x[3], x[4], x[5]]);
        let iw = self.sym_vec(&i.io, &w);
        let hv = self.cross(&i.h, &v);
        let top = self.vadd(&iw, &hv);
        let mv = self.scale(i.m, &v);
        let hw = self.cross(&i.h, &w);
        Self::join(top, self.vsub(&mv, &hw))
    }

    /// `2 B x = [D ω − L × ω; −2 p × ω]` (see [`Rate`]), `x = [ω; v]`.
    fn rate_times(&mut self, r: &Rate, x: &V6) -> V6 {
        let w = [x[0], x[1], x[2]];
        let dw = self.sym_vec(&r.d, &w);
        let lw = self.cross(&r.l, &w);
        let pw = self.cross(&r.p, &w);
        Self::join(self.vsub(&dw, &lw), pw.map(|e| self.g.scale(-2.0, e)))
    }

    /// `(2 B)ᵀ x = [D ω + L × ω + 2 p × v; 0]`: the top half (the bottom is zero).
    fn rate_transpose_times(&mut self, r: &Rate, x: &V6) -> V3 {
        let (w, v) = ([x[0], x[1], x[2]], [x[3], x[4], x[5]]);
        let dw = self.sym_vec(&r.d, &w);
        let lw = self.cross(&r.l, &w);
        let pv = self.cross(&r.p, &v);
        let pv2 = pv.map(|e| self.g.scale(2.0, e));
        let t = self.vadd(&dw, &lw);
        self.vadd(&t, &pv2)
    }

    /// Body `k`'s `2 B_k` from its velocity `v = [ω; v_O]`, inertia `(I_O, h, m)` and momentum
    /// `I v = [L; p]`. `İ = (v ×*) I − I (v ×)` has the blocks `[[D, [p]×], [−[p]×, 0]]` with
    /// `D = [ω]× I_O − I_O [ω]× − h v_Oᵀ − v_O hᵀ + 2 (v_O · h) 1` (symmetric; the top right is
    /// `[ω × h + m v_O]× = [p]×`), and `(I v) ×̄* = [[−[L]×, −[p]×], [−[p]×, 0]]`, so
    /// `2 B = İ + (I v) ×̄* = [[D − [L]×, 0], [−2 [p]×, 0]]`: three 3-vectors' worth of
    /// composites instead of 36 entries.
    fn rate(&mut self, i: &Inertia, v: &V6, momentum: &V6) -> Rate {
        let zero = self.g.zero();
        let (w, vo) = ([v[0], v[1], v[2]], [v[3], v[4], v[5]]);
        let wx = self.skew(&w);
        // `W I_O` (W skew), then `D = W I_O + (W I_O)ᵀ − h vᵀ − v hᵀ + 2 (v · h) 1`.
        let wi = self.mat_mul(&wx, &i.io);
        let vh = self.dot(&vo, &i.h);
        let vh2 = self.g.scale(2.0, vh);
        let mut d = [[zero; 3]; 3];
        for r in 0..3 {
            for c in r..3 {
                let x = self.g.mul(i.h[r], vo[c]);
                let y = self.g.mul(vo[r], i.h[c]);
                let mut e = self.g.add(wi[r][c], wi[c][r]);
                e = self.g.sub(e, x);
                e = self.g.sub(e, y);
                if r == c {
                    e = self.g.add(e, vh2);
                }
                d[r][c] = e;
                d[c][r] = e;
            }
        }
        Rate {
            d,
            l: [momentum[0], momentum[1], momentum[2]],
            p: [momentum[3], momentum[4], momentum[5]],
        }
    }

    /// `(∂τ/∂q, ∂τ/∂q̇)`, each row-major `nv × nv` (see the module docs).
    pub fn rnea_derivatives_spatial(&mut self) -> (Vec<NodeId>, Vec<NodeId>) {
        let n = self.bodies.len();
        let zero = self.g.zero();
        let down = self.gravity.map(|x| self.g.neg(x));
        let a_ground = [zero, zero, zero, down[0], down[1], down[2]];
        let mut vel: Vec<V6> = Vec::with_capacity(n);
        let mut acc: Vec<V6> = Vec::with_capacity(n);
        let mut inertia: Vec<Inertia> = Vec::with_capacity(n);
        let mut rate: Vec<Rate> = Vec::with_capacity(n);
        let mut force: Vec<V6> = Vec::with_capacity(n);
        // Per slot: body, S, w = v_λ × S, ṡ = v_b × S, u = a_λ × S + v_λ × w.
        let mut slots: Vec<(usize, V6, V6, V6, V6)> = Vec::new();
        for k in 0..n {
            let cols = self.slot_columns(k);
            let rates = self.slot_accelerations(k);
            let (vp, ap) = self.parent[k].map_or(([zero; 6], a_ground), |p| (vel[p], acc[p]));
            let mut v = vp;
            for (s, rate) in &cols {
                let t = s.map(|x| self.g.mul(x, *rate));
                v = self.add6(&v, &t);
            }
            let mut a = ap;
            for ((s, rate), qdd) in cols.iter().zip(&rates) {
                let t = s.map(|x| self.g.mul(x, *qdd));
                a = self.add6(&a, &t);
                let sd = self.motion_cross(&v, s);
                let t = sd.map(|x| self.g.mul(x, *rate));
                a = self.add6(&a, &t);
            }
            for (s, _) in &cols {
                let w = self.motion_cross(&vp, s);
                let sd = self.motion_cross(&v, s);
                let x = self.motion_cross(&ap, s);
                let y = self.motion_cross(&vp, &w);
                let u = self.add6(&x, &y);
                slots.push((k, *s, w, sd, u));
            }
            let i6 = self.spatial_inertia(k);
            let b = self.bodies[k].clone();
            let body = Inertia {
                io: [0, 1, 2].map(|r| [i6[r][0], i6[r][1], i6[r][2]]),
                h: self.scale(b.mass, &b.cog),
                m: b.mass,
            };
            let iv = self.inertia_times(&body, &v);
            let ia = self.inertia_times(&body, &a);
            let gyro = self.force_cross(&v, &iv);
            force.push(self.add6(&ia, &gyro));
            rate.push(self.rate(&body, &v, &iv));
            inertia.push(body);
            vel.push(v);
            acc.push(a);
        }
        // Composites, leaves first (parents come before their children).
        for k in (0..n).rev() {
            if let Some(p) = self.parent[k] {
                let (c, r) = (inertia[k].clone(), rate[k].clone());
                let into = &mut inertia[p];
                for a in 0..3 {
                    for b in a..3 {
                        let e = self.g.add(into.io[a][b], c.io[a][b]);
                        (into.io[a][b], into.io[b][a]) = (e, e);
                        let e = self.g.add(rate[p].d[a][b], r.d[a][b]);
                        (rate[p].d[a][b], rate[p].d[b][a]) = (e, e);
                    }
                }
                let into = &mut inertia[p];
                into.h = [0, 1, 2].map(|a| self.g.add(into.h[a], c.h[a]));
                into.m = self.g.add(into.m, c.m);
                rate[p].l = [0, 1, 2].map(|a| self.g.add(rate[p].l[a], r.l[a]));
                rate[p].p = [0, 1, 2].map(|a| self.g.add(rate[p].p[a], r.p[a]));
                force[p] = self.add6(&force[p], &force[k]);
            }
        }
        // Row vectors `I^C S_i`, `(2 B^C)ᵀ S_i` (top half); column vectors
        // `z_s = S_s ×* F + I^C u_s + 2 B^C w_s`, `y_s = 2 B^C S_s + I^C (w_s + ṡ_s)`.
        struct Slot {
            body: usize,
            s: V6,
            w: V6,
            u: V6,
            wsd: V6,
            p: V6,
            r2: V3,
            z: V6,
            y: V6,
        }
        let mut out: Vec<Slot> = Vec::with_capacity(slots.len());
        for (b, s, w, sd, u) in slots {
            let (ic, bc) = (inertia[b].clone(), rate[b].clone());
            let p = self.inertia_times(&ic, &s);
            let r2 = self.rate_transpose_times(&bc, &s);
            let sf = self.force_cross(&s, &force[b]);
            let iu = self.inertia_times(&ic, &u);
            let bw = self.rate_times(&bc, &w);
            let z = self.add6(&sf, &iu);
            let z = self.add6(&z, &bw);
            let wsd = self.add6(&w, &sd);
            let bs = self.rate_times(&bc, &s);
            let iw = self.inertia_times(&ic, &wsd);
            let y = self.add6(&bs, &iw);
            out.push(Slot {
                body: b,
                s,
                w,
                u,
                wsd,
                p,
                r2,
                z,
                y,
            });
        }
        let nv = self.nv();
        let (mut dq, mut dqd) = (vec![zero; nv * nv], vec![zero; nv * nv]);
        for (i, a) in out.iter().enumerate() {
            for (j, b) in out.iter().enumerate() {
                let (x, y) = if self.path[a.body].contains(&b.body) {
                    let top = |v: &V6| [v[0], v[1], v[2]];
                    let x1 = self.dot6(&a.p, &b.u);
                    let x2 = self.dot(&a.r2, &top(&b.w));
                    let y1 = self.dot(&a.r2, &top(&b.s));
                    let y2 = self.dot6(&a.p, &b.wsd);
                    (self.g.add(x1, x2), self.g.add(y1, y2))
                } else if self.path[b.body].contains(&a.body) {
                    (self.dot6(&a.s, &b.z), self.dot6(&a.s, &b.y))
                } else {
                    continue;
                };
                let (ci, ki) = self.slot_coordinate(i);
                let (cj, kj) = self.slot_coordinate(j);
                let at = ci * nv + cj;
                let (x, y) = (self.g.scale(ki * kj, x), self.g.scale(ki * kj, y));
                dq[at] = self.g.add(dq[at], x);
                dqd[at] = self.g.add(dqd[at], y);
            }
        }
        (dq, dqd)
    }
}

/// A spatial inertia about the world origin, world axes: `[[I_O, [h]×], [[h]×ᵀ, m 1]]`.
#[derive(Clone)]
struct Inertia {
    io: M3,
    h: V3,
    m: NodeId,
}

/// `2 B = [[D − [L]×, 0], [−2 [p]×, 0]]` of a body or a composite ([`Symbolic::rate`]).
#[derive(Clone)]
struct Rate {
    d: M3,
    l: V3,
    p: V3,
}

#[cfg(test)]
mod tests {
    use super::super::coriolis::tests::{ball_tree, build, fixed_tree, state};
    use super::super::kin::Symbolic;
    use crate::sym::NodeId;
    use quote::quote;

    /// The closed form against forward-mode derivatives of the link-frame `τ` (along the
    /// tangent directions, so a floating base's and a ball joint's too).
    fn check(mut s: Symbolic, seeds: &[f64]) {
        let n = s.nv();
        let (dq, dqd) = s.rnea_derivatives_spatial();
        let tau = s.rnea(true, true, true, &[]);
        let dirs = s.tangent_directions();
        let v = s.velocity_symbols();
        let mut want_q = Vec::new();
        let mut want_v = Vec::new();
        for &t in &tau {
            for dir in &dirs {
                let terms: Vec<NodeId> = dir
                    .iter()
                    .map(|&(x, c)| {
                        let d = s.g.diff(t, x);
                        s.g.mul(c, d)
                    })
                    .collect();
                want_q.push(s.g.sum(&terms));
            }
            for &x in &v {
                want_v.push(s.g.diff(t, x));
            }
        }
        for &seed in seeds {
            let values = state(&s, seed);
            let eval =
                |e: &[NodeId]| -> Vec<f64> { e.iter().map(|&x| s.g.eval(x, &values)).collect() };
            for (name, got, want) in [("∂τ/∂q", &dq, &want_q), ("∂τ/∂q̇", &dqd, &want_v)]
            {
                let (got, want) = (eval(got), eval(want));
                let scale = want.iter().fold(1.0f64, |m, x| m.max(x.abs()));
                for k in 0..n * n {
                    assert!(
                        (got[k] - want[k]).abs() < 1e-12 * scale,
                        "{name} ({}, {}) at seed {seed}: {} vs {}",
                        k / n,
                        k % n,
                        got[k],
                        want[k]
                    );
                }
            }
        }
    }

    #[test]
    fn a_fixed_base_tree_matches_forward_mode() {
        check(build(fixed_tree()), &[0.0, 0.7, -1.3]);
    }

    /// A mimic joint (URDF `<mimic>`: `θ = k θ_master + o`) drives its own slot with the factor
    /// `k`: both the rows and the columns of the master's coordinate collect it.
    #[test]
    fn a_mimic_joint_matches_forward_mode() {
        let inertial = |m: f64, c: &str| {
            format!(
                r#"<inertial><origin xyz="{c}" rpy="0.1 -0.2 0.3"/><mass value="{m}"/><inertia ixx="0.004" ixy="0.0003" ixz="-0.0002" iyy="0.005" iyz="0.0001" izz="0.003"/></inertial>"#
            )
        };
        let text = format!(
            r#"<?xml version="1.0"?>
<robot name="mimic">
  <link name="base"/>
  <link name="a">{}</link>
  <link name="b">{}</link>
  <link name="c">{}</link>
  <link name="d">{}</link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/><origin xyz="0 0 0.3" rpy="0 0 0"/><axis xyz="0 0.6 0.8"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="a"/><child link="b"/><origin xyz="0.1 0.2 0.1" rpy="0.2 0 0.4"/><axis xyz="1 0 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j3" type="revolute"><parent link="b"/><child link="c"/><origin xyz="0 0.25 0" rpy="0 0.3 0"/><axis xyz="0 0 1"/><mimic joint="j2" multiplier="-0.7" offset="0.1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j4" type="prismatic"><parent link="a"/><child link="d"/><origin xyz="0 -0.1 0.2" rpy="0 0 0"/><axis xyz="0.36 0.48 0.8"/><mimic joint="j1" multiplier="0.5"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
</robot>
"#,
            inertial(1.1, "0.05 0 0.1"),
            inertial(0.8, "0 0.1 0.02"),
            inertial(0.5, "0.03 0 0.01"),
            inertial(0.4, "0 0 -0.05"),
        );
        let dir =
            std::env::temp_dir().join(format!("cogdyn-rnea-derivatives-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("mimic.urdf");
        std::fs::write(&path, text).unwrap();
        let p = path.to_str().unwrap().to_string();
        let s = build(quote! { pub struct T; urdf: #p; });
        assert_eq!(s.nv(), 2, "two coordinates drive four joints");
        check(s, &[0.0, 0.6, -1.1]);
    }

    #[test]
    fn floating_bases_and_ball_joints_match_forward_mode_in_the_tangent_space() {
        let free = quote!(joint root: free { child: torso });
        let hinge = quote!(joint root: revolute { parent: ground, child: torso, xyz: [0.0, 0.0, 0.5], axis: [0.0, 0.6, 0.8] });
        for root in [free, hinge] {
            check(build(ball_tree(root)), &[0.0, 0.45, -0.8]);
        }
    }
}
