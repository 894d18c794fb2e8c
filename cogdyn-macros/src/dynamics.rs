//! Symbolic kinematics and dynamics of a checked planar tree.
//!
//! Everything here is expressions in one [`Graph`]; nothing is emitted yet.
//!
//! - Poses are built parent-first: a child frame reuses its parent's origin and absolute angle,
//!   so `sin`/`cos` appear of absolute angles (`θ1 + θ2` → `s12`, `c12`) exactly as the paper
//!   writes them, and a link shares every expression of its parent.
//! - `G_i = ∂q_i/∂θ` by scalar differentiation of these compact poses. In the plane, rotations
//!   commute, so this already yields the geometric form `∂p_i/∂θ_k = z × (p_i − o_k)`.
//! - `Ġ_i θ̇ = Σ_k ∂(G_i θ̇)/∂θ_k · θ̇_k` (chain rule over θ only; θ̇ is an independent input).
//! - Inverse dynamics takes the matrix–vector path `τ = Σ_i G_iᵀ (M_i (G_i θ̈ + Ġ_i θ̇) + b_i)`;
//!   `H` is formed only for the mass-matrix and forward-dynamics functions.

use crate::model::{Closure, JointKind, Mechanism, Scalar, Vec2};
use crate::sym::{Graph, NodeId};

/// `(x, ẋ)` pairs of a total time derivative.
type Chain = Vec<(NodeId, NodeId)>;

/// A planar pose: origin and absolute angle of a frame in the ground frame.
#[derive(Clone, Copy)]
struct Frame {
    x: NodeId,
    y: NodeId,
    phi: NodeId,
}

/// Symbols of one coordinate the kernels take as input.
#[derive(Clone, Copy)]
pub struct Coord {
    /// The joint it belongs to.
    pub joint: usize,
    pub q: NodeId,
    pub qd: NodeId,
    pub qdd: NodeId,
}

/// The symbolic model: one graph and the node ids of every generated quantity.
pub struct Symbolic {
    pub g: Graph,
    /// The kernels' input coordinates, in argument order: every joint (tree and implicit
    /// closure), or the independent joints (explicit closure).
    pub coords: Vec<Coord>,
    /// Per joint (declaration order): its coordinate, a symbol or a `follows` formula.
    pub joint_q: Vec<NodeId>,
    /// Per parameter (declaration order).
    pub params: Vec<NodeId>,
    /// Per link: COG pose `q_i = [x, y, φ]`.
    pub poses: Vec<[NodeId; 3]>,
    /// Per link: `G_i`, row-major `[row][coordinate]`.
    pub jac: Vec<[Vec<NodeId>; 3]>,
    /// Per link: `Ġ_i`, row-major.
    pub jac_dot: Vec<[Vec<NodeId>; 3]>,
    /// Per link: `Ġ_i θ̇`.
    pub jac_dot_qd: Vec<[NodeId; 3]>,
    /// Per link: mass and inertia about the COG.
    pub mass: Vec<NodeId>,
    pub inertia: Vec<NodeId>,
    pub gravity: [NodeId; 2],
    /// Named points: (link index, name, position [x, y], Jacobian rows, J̇θ̇).
    pub points: Vec<PointSym>,
    /// Loop-closure residual `Φ`, two rows per loop joint.
    pub loop_rows: Vec<NodeId>,
    /// The loop rows left out of `loop_rows` as redundant (`Mechanism::redundant_rows`), for
    /// the run-time check that the solve stayed on their branch.
    pub loop_redundant: Vec<NodeId>,
    /// `Φ_θ`, row-major.
    pub loop_jac: Vec<Vec<NodeId>>,
    /// `(d/dt Φ_θ) θ̇`.
    pub loop_bias: Vec<NodeId>,
    /// Coordinates `H` does not depend on: those of joints on the ground. Moving such a
    /// joint moves its whole subtree rigidly, which leaves the kinetic energy unchanged, so `H`
    /// may be evaluated with them at zero (one `sin_cos` fewer per ground joint).
    pub base_coords: Vec<NodeId>,
    /// Per link: its frame (origin, absolute angle) in the ground frame.
    link_frames: Vec<Frame>,
    /// Per joint: world vector from the parent frame's origin to the child frame's origin.
    joint_rel: Vec<[NodeId; 2]>,
    /// Per link: world vector from its frame's origin to its COG, `R(φ_i) c_i`.
    cog_rel: Vec<[NodeId; 2]>,
    /// Per joint: the world direction `∂o_child/∂q` of a prismatic joint.
    prismatic_dir: Vec<Option<[NodeId; 2]>>,
    /// Joint tree: parent link of each joint (`None` = ground), child link, topological order.
    tree: Vec<(Option<usize>, usize)>,
    topo: Vec<usize>,
}

pub struct PointSym {
    pub link: usize,
    pub name: String,
    pub pos: [NodeId; 2],
    pub jac: [Vec<NodeId>; 2],
    pub jac_dot_qd: [NodeId; 2],
}

/// Display name of a coordinate: `th1` and `theta1` read as `θ1`.
fn pretty(name: &str) -> String {
    for prefix in ["theta", "th"] {
        if let Some(rest) = name.strip_prefix(prefix)
            && !rest.is_empty()
            && rest.chars().all(|c| c.is_ascii_digit() || c == '_')
        {
            return format!("θ{}", rest.trim_start_matches('_'));
        }
    }
    name.to_string()
}

/// `name` with a combining mark after its first character (θ̇1, θ̈1).
fn with_mark(name: &str, mark: char) -> String {
    let mut chars = name.chars();
    match chars.next() {
        Some(first) => format!("{first}{mark}{}", chars.as_str()),
        None => String::new(),
    }
}

impl Symbolic {
    pub fn build(m: &Mechanism, names: &crate::codegen::Names) -> Self {
        let mut g = Graph::new();
        let explicit = m.closure == Closure::Explicit;
        let coords: Vec<Coord> = m
            .joints
            .iter()
            .enumerate()
            .filter(|(k, _)| !explicit || m.independent.contains(k))
            .map(|(k, j)| {
                let label = (k + 1).to_string();
                let disp = pretty(&j.name);
                Coord {
                    joint: k,
                    q: g.var(&names.q[k], &disp, Some(&label)),
                    qd: g.var(&names.qd[k], &with_mark(&disp, '\u{307}'), None),
                    qdd: g.var(&names.qdd[k], &with_mark(&disp, '\u{308}'), None),
                }
            })
            .collect();
        let params: Vec<NodeId> = m
            .params
            .iter()
            .zip(&names.params)
            .map(|(p, rust)| g.var(rust, &p.name, None))
            .collect();
        let zero = g.constant(0.0);
        let mut sym = Symbolic {
            g,
            coords,
            joint_q: Vec::new(),
            params,
            poses: Vec::new(),
            jac: Vec::new(),
            jac_dot: Vec::new(),
            jac_dot_qd: Vec::new(),
            mass: Vec::new(),
            inertia: Vec::new(),
            gravity: [zero, zero],
            points: Vec::new(),
            loop_rows: Vec::new(),
            loop_redundant: Vec::new(),
            loop_jac: Vec::new(),
            loop_bias: Vec::new(),
            base_coords: Vec::new(),
            link_frames: Vec::new(),
            prismatic_dir: vec![None; m.joints.len()],
            joint_rel: vec![[zero, zero]; m.joints.len()],
            cog_rel: Vec::new(),
            tree: m.joints.iter().map(|j| (j.parent, j.child)).collect(),
            topo: m.topo.clone(),
        };
        sym.gravity = [sym.scalar(&m.gravity[0]), sym.scalar(&m.gravity[1])];
        // Symbols first, then the `follows` formulas, which refer to symbols only.
        let zero = sym.g.constant(0.0);
        sym.joint_q = vec![zero; m.joints.len()];
        for c in sym.coords.clone() {
            sym.joint_q[c.joint] = c.q;
        }
        for (k, j) in m.joints.iter().enumerate() {
            if let (true, Some(f)) = (explicit, &j.follows) {
                sym.joint_q[k] = sym.scalar(f);
            }
        }
        if !explicit {
            // With `follows`, a ground joint's coordinate also drives other joints, so the
            // motion it causes is not a rigid motion of its subtree: only trees and cut trees.
            sym.base_coords = sym
                .coords
                .iter()
                .filter(|c| m.joints[c.joint].parent.is_none())
                .map(|c| c.q)
                .collect();
        }
        let frames = sym.kinematics(m);
        sym.loops(m, &frames);
        sym
    }

    /// Converts a definition scalar to a node (literals fold, parameters stay symbols).
    pub fn scalar(&mut self, s: &Scalar) -> NodeId {
        s.to_node(&mut self.g, &self.params, &self.joint_q)
    }

    fn vec2(&mut self, v: &Vec2) -> [NodeId; 2] {
        [self.scalar(&v[0]), self.scalar(&v[1])]
    }

    /// `origin + R(φ)·v`, kept whole ([`Graph::hold`]) so that positions built from it share
    /// it (parent-first) instead of repeating the parent's terms.
    fn transform(&mut self, f: Frame, v: [NodeId; 2]) -> [NodeId; 2] {
        let r = self.rotate(f.phi, v);
        let (x, y) = (self.g.add(f.x, r[0]), self.g.add(f.y, r[1]));
        [self.g.hold(x), self.g.hold(y)]
    }

    /// `R(φ)·v`.
    fn rotate(&mut self, phi: NodeId, v: [NodeId; 2]) -> [NodeId; 2] {
        let g = &mut self.g;
        let (s, c) = (g.sin(phi), g.cos(phi));
        let (cx, sy) = (g.mul(c, v[0]), g.mul(s, v[1]));
        let (sx, cy) = (g.mul(s, v[0]), g.mul(c, v[1]));
        [g.sub(cx, sy), g.add(sx, cy)]
    }

    /// Poses parent-first; returns every link's frame.
    fn kinematics(&mut self, m: &Mechanism) -> Vec<Frame> {
        let zero = self.g.constant(0.0);
        let ground = Frame {
            x: zero,
            y: zero,
            phi: zero,
        };
        let mut frames: Vec<Option<Frame>> = vec![None; m.links.len()];
        for &j in &m.topo {
            let joint = &m.joints[j];
            let parent = match joint.parent {
                None => ground,
                Some(p) => frames[p].expect("topological order puts parents first"),
            };
            let at = self.vec2(&joint.at);
            let r_at = self.rotate(parent.phi, at);
            let offset = self.scalar(&joint.angle);
            let phi_j = self.g.add(parent.phi, offset);
            let q = self.joint_q[j];
            let (rel, phi) = match &joint.kind {
                JointKind::Revolute => (r_at, self.g.add(phi_j, q)),
                JointKind::Prismatic { axis } => {
                    let axis = self.vec2(axis);
                    let d = self.rotate(phi_j, axis);
                    self.prismatic_dir[j] = Some(d);
                    let (dx, dy) = (self.g.mul(q, d[0]), self.g.mul(q, d[1]));
                    ([self.g.add(r_at[0], dx), self.g.add(r_at[1], dy)], phi_j)
                }
            };
            let (x, y) = (self.g.add(parent.x, rel[0]), self.g.add(parent.y, rel[1]));
            let child = Frame {
                x: self.g.hold(x),
                y: self.g.hold(y),
                phi,
            };
            self.joint_rel[j] = rel;
            frames[joint.child] = Some(child);
        }
        let frames: Vec<Frame> = frames
            .into_iter()
            .map(|f| f.expect("every link has a parent joint"))
            .collect();
        self.link_quantities(m, &frames);
        self.link_frames = frames.clone();
        frames
    }

    /// COG poses, `G_i`, `Ġ_i`, masses and named points of every link.
    fn link_quantities(&mut self, m: &Mechanism, frames: &[Frame]) {
        for (i, link) in m.links.iter().enumerate() {
            let cog = self.vec2(&link.cog);
            let rel = self.rotate(frames[i].phi, cog);
            let (x, y) = (
                self.g.add(frames[i].x, rel[0]),
                self.g.add(frames[i].y, rel[1]),
            );
            let pose = [self.g.hold(x), self.g.hold(y), frames[i].phi];
            self.cog_rel.push(rel);
            let jac = pose.map(|e| self.jacobian_row(e));
            let jac_dot = jac.clone().map(|row| {
                row.iter()
                    .map(|&e| self.time_derivative(e))
                    .collect::<Vec<_>>()
            });
            let jac_dot_qd = [0, 1, 2].map(|r| self.jdot_qd(&jac[r]));
            self.poses.push(pose);
            self.jac.push(jac);
            self.jac_dot.push(jac_dot);
            self.jac_dot_qd.push(jac_dot_qd);
            let mass = self.scalar(&link.mass);
            let inertia = self.scalar(&link.inertia);
            self.mass.push(mass);
            self.inertia.push(inertia);
            for p in &link.points {
                let at = self.vec2(&p.at);
                let pos = self.transform(frames[i], at);
                let jac = pos.map(|e| self.jacobian_row(e));
                let jac_dot_qd = [self.jdot_qd(&jac[0]), self.jdot_qd(&jac[1])];
                self.points.push(PointSym {
                    link: i,
                    name: p.name.clone(),
                    pos,
                    jac,
                    jac_dot_qd,
                });
            }
        }
    }

    /// Loop residuals `Φ` (see [`crate::model::LoopJoint`]), `Φ_θ` and `(d/dt Φ_θ) θ̇`.
    fn loops(&mut self, m: &Mechanism, frames: &[Frame]) {
        let zero = self.g.constant(0.0);
        let ground = Frame {
            x: zero,
            y: zero,
            phi: zero,
        };
        for lj in &m.loops {
            let parent = lj.parent.map_or(ground, |p| frames[p]);
            let child = frames[lj.child];
            let at = self.vec2(&lj.at);
            let child_at = self.vec2(&lj.child_at);
            let pa = self.transform(parent, at);
            let pb = self.transform(child, child_at);
            let angle = self.scalar(&lj.angle);
            let rows = match &lj.kind {
                JointKind::Revolute => [self.g.sub(pa[0], pb[0]), self.g.sub(pa[1], pb[1])],
                JointKind::Prismatic { axis } => {
                    let axis = self.vec2(axis);
                    let phi_j = self.g.add(parent.phi, angle);
                    let u = self.rotate(phi_j, axis);
                    // Parent minus child, like the revolute rows, so that λ is what the child
                    // exerts on the parent: the offset n·(p_a − p_b) across the axis,
                    // n = (−u_y, u_x), and the relative angle φ_a + angle − φ_b.
                    let (dx, dy) = (self.g.sub(pa[0], pb[0]), self.g.sub(pa[1], pb[1]));
                    let (a, b) = (self.g.mul(u[0], dy), self.g.mul(u[1], dx));
                    [self.g.sub(a, b), self.g.sub(phi_j, child.phi)]
                }
            };
            for r in rows {
                // Rows dependent on the others where the loops close are left out.
                let index = self.loop_rows.len() + self.loop_redundant.len();
                if m.redundant_rows.contains(&index) {
                    self.loop_redundant.push(r);
                    continue;
                }
                let jac = self.jacobian_row(r);
                let bias = self.jdot_qd(&jac);
                self.loop_rows.push(r);
                self.loop_jac.push(jac);
                self.loop_bias.push(bias);
            }
        }
    }

    /// `[∂e/∂θ_1, …, ∂e/∂θ_M]`.
    fn jacobian_row(&mut self, e: NodeId) -> Vec<NodeId> {
        (0..self.coords.len())
            .map(|k| self.g.diff(e, self.coords[k].q))
            .collect()
    }

    /// `d e/dt = Σ_k ∂e/∂θ_k θ̇_k`.
    fn time_derivative(&mut self, e: NodeId) -> NodeId {
        let chain: Vec<(NodeId, NodeId)> = self.coords.iter().map(|c| (c.q, c.qd)).collect();
        self.g.time_derivative(e, &chain)
    }

    /// `J̇ θ̇ = d/dt(J θ̇)` with θ̇ held as an input.
    fn jdot_qd(&mut self, row: &[NodeId]) -> NodeId {
        let v = self.dot_qd(row);
        self.time_derivative(v)
    }

    /// `row · θ̇`.
    pub fn dot_qd(&mut self, row: &[NodeId]) -> NodeId {
        let terms: Vec<NodeId> = row
            .iter()
            .zip(&self.coords)
            .map(|(&a, c)| self.g.mul(a, c.qd))
            .collect();
        self.g.sum(&terms)
    }

    /// Diagonal of `M_i`: `[m, m, I]`.
    fn link_mass(&self, i: usize) -> [NodeId; 3] {
        [self.mass[i], self.mass[i], self.inertia[i]]
    }

    /// `b_i = [−m g_x, −m g_y, 0]`: gravity moved to the left-hand side, as in eq. (10).
    fn link_bias(&mut self, i: usize) -> [NodeId; 3] {
        let m = self.mass[i];
        let (gx, gy) = (self.gravity[0], self.gravity[1]);
        let (fx, fy) = (self.g.mul(m, gx), self.g.mul(m, gy));
        [self.g.neg(fx), self.g.neg(fy), self.g.constant(0.0)]
    }

    /// `τ = Σ_i G_iᵀ F_i`, `F_i = M_i (G_i θ̈ + Ġ_i θ̇) + b_i` (eqs. 9, 13, 15), with the sum
    /// re-associated as a backward accumulation over distal links (the structure of eq. 21):
    /// for joint `k` with child frame origin `o_k`,
    /// `f_k = f_child + Σ_j f_j` and `n_k = n_child + (p_child − o_k) × f_child + Σ_j (n_j + (o_j − o_k) × f_j)`
    /// over the joints `j` on its child link; then `τ_k = n_k` (revolute) or `d_k · f_k`
    /// (prismatic, `d_k = ∂o_k/∂q_k`). This is `Σ_i G_iᵀ F_i` exactly, since the columns of `G_i`
    /// are `[−(p_i − o_k)_y, (p_i − o_k)_x, 1]` and `[d_k; 0]`, but each link's force is used
    /// once per joint instead of once per (link, joint) entry. With `follows`, the tree torques
    /// are then projected on the independent coordinates, `τa = (∂θ/∂θa)ᵀ τ_tree`.
    pub fn inverse_dynamics(&mut self) -> Vec<NodeId> {
        let n_links = self.mass.len();
        let (first, second) = self.time_chains();
        let forces: Vec<[NodeId; 3]> = (0..n_links)
            .map(|i| {
                let mass = self.link_mass(i);
                let bias = self.link_bias(i);
                [0, 1, 2].map(|r| {
                    // q̈_i = d²q_i/dt² (= G_i θ̈ + Ġ_i θ̇): forward-mode through the kept
                    // parent-first sums, so each link's acceleration reuses its parent's.
                    let v = self.g.time_derivative(self.poses[i][r], &first);
                    let acc = self.g.time_derivative(v, &second);
                    let inertial = self.g.mul(mass[r], acc);
                    self.g.add(inertial, bias[r])
                })
            })
            .collect();
        self.backward(&forces, true)
    }

    /// The backward accumulation of [`Self::inverse_dynamics`] over per-link wrenches
    /// `[f_x, f_y, n]` (world frame), `n` about the link's COG (`at_cog`) or its frame origin,
    /// then the projection on the independent coordinates.
    fn backward(&mut self, forces: &[[NodeId; 3]], at_cog: bool) -> Vec<NodeId> {
        let n_joints = self.tree.len();
        // (f_x, f_y, n about the joint's child-frame origin) of each joint's subtree.
        let mut sub: Vec<Option<[NodeId; 3]>> = vec![None; n_joints];
        let mut tau_tree = vec![self.g.zero(); n_joints];
        for &k in self.topo.clone().iter().rev() {
            let c = self.tree[k].1;
            let f = forces[c];
            let mut fx = vec![f[0]];
            let mut fy = vec![f[1]];
            let mut n = vec![f[2]];
            if at_cog {
                n.push(self.cross(self.cog_rel[c], [f[0], f[1]]));
            }
            let children: Vec<usize> = (0..n_joints)
                .filter(|&j| self.tree[j].0 == Some(c))
                .collect();
            for j in children {
                let [sx, sy, sn] = sub[j].expect("children are accumulated first");
                fx.push(sx);
                fy.push(sy);
                n.push(sn);
                n.push(self.cross(self.joint_rel[j], [sx, sy]));
            }
            let total = [self.g.sum(&fx), self.g.sum(&fy), self.g.sum(&n)];
            tau_tree[k] = match self.prismatic_dir[k] {
                None => total[2],
                Some(d) => {
                    let (a, b) = (self.g.mul(d[0], total[0]), self.g.mul(d[1], total[1]));
                    self.g.add(a, b)
                }
            };
            sub[k] = Some([total[0], total[1], self.g.hold(total[2])]);
        }
        // Independent coordinates: identity for trees, ∂θ/∂θa for `follows`.
        (0..self.coords.len())
            .map(|a| {
                let qa = self.coords[a].q;
                let terms: Vec<NodeId> = (0..n_joints)
                    .filter_map(|j| {
                        let d = self.g.diff(self.joint_q[j], qa);
                        (!self.g.is_zero(d)).then(|| self.g.mul(d, tau_tree[j]))
                    })
                    .collect();
                self.g.sum(&terms)
            })
            .collect()
    }

    /// The joint-torque regressor `τ = Y π`, one column per inertial parameter, 4 per link
    /// ([`Self::inertial_parameters`]): `τ` with that parameter at 1 and every other at 0.
    ///
    /// With the link frame's origin `o`, angle `φ` and `a = ö − g` (world frame), a link's wrench
    /// about `o` is linear in `(m, h = m c, I_o)`: `f = m a + φ̈ k × h_w − φ̇² h_w`,
    /// `n = I_o φ̈ + h_w × a`, with `h_w = R(φ) h` (since `(R c) × m c̈ = h_w × a + m |c|² φ̈`).
    /// Each parameter's wrench goes through the backward pass of `τ`.
    pub fn regressor(&mut self) -> Vec<Vec<NodeId>> {
        let n_links = self.mass.len();
        let (first, second) = self.time_chains();
        let zero = self.g.zero();
        let mut columns = Vec::with_capacity(4 * n_links);
        for i in 0..n_links {
            let f = self.link_frames[i];
            let mut acc = [f.x, f.y, f.phi].map(|e| {
                let v = self.g.time_derivative(e, &first);
                self.g.time_derivative(v, &second)
            });
            let rate = self.g.time_derivative(f.phi, &first);
            for (a, &g) in acc.iter_mut().zip(&self.gravity) {
                *a = self.g.sub(*a, g);
            }
            let (a, alpha) = ([acc[0], acc[1]], acc[2]);
            let mut wrenches = vec![[a[0], a[1], zero]];
            for e in [[1.0, 0.0], [0.0, 1.0]] {
                let e = [self.g.constant(e[0]), self.g.constant(e[1])];
                let h = self.rotate(f.phi, e);
                let w2 = self.g.mul(rate, rate);
                // φ̈ k × h − φ̇² h, k × h = (−h_y, h_x).
                let fx = self.g.mul(alpha, h[1]);
                let fx = self.g.neg(fx);
                let fx2 = self.g.mul(w2, h[0]);
                let fy = self.g.mul(alpha, h[0]);
                let fy2 = self.g.mul(w2, h[1]);
                let n = self.cross(h, a);
                wrenches.push([self.g.sub(fx, fx2), self.g.sub(fy, fy2), n]);
            }
            wrenches.push([zero, zero, alpha]);
            for w in wrenches {
                let mut per_link = vec![[zero; 3]; n_links];
                per_link[i] = w;
                columns.push(self.backward(&per_link, false));
            }
        }
        columns
    }

    /// The inertial parameters of every link in its own frame, `[m, m·cx, m·cy, I_o]`, with
    /// `I_o = I + m |c|²` the inertia about the frame origin.
    pub fn inertial_parameters(&mut self, m: &Mechanism) -> Vec<NodeId> {
        let mut out = Vec::with_capacity(4 * m.links.len());
        for (i, link) in m.links.iter().enumerate() {
            let (mass, inertia) = (self.mass[i], self.inertia[i]);
            let c = self.vec2(&link.cog);
            let (hx, hy) = (self.g.mul(mass, c[0]), self.g.mul(mass, c[1]));
            let (xx, yy) = (self.g.mul(hx, c[0]), self.g.mul(hy, c[1]));
            let io = self.g.sum(&[inertia, xx, yy]);
            out.extend([mass, hx, hy, io]);
        }
        out
    }

    /// The chains of [`Graph::time_derivative`]: `(θ, θ̇)` for velocities, and with `(θ̇, θ̈)`
    /// too for accelerations.
    fn time_chains(&self) -> (Chain, Chain) {
        let first: Vec<(NodeId, NodeId)> = self.coords.iter().map(|c| (c.q, c.qd)).collect();
        let mut second = first.clone();
        second.extend(self.coords.iter().map(|c| (c.qd, c.qdd)));
        (first, second)
    }

    /// The planar cross product `a × b = a_x b_y − a_y b_x`.
    fn cross(&mut self, a: [NodeId; 2], b: [NodeId; 2]) -> NodeId {
        let (p, q) = (self.g.mul(a[0], b[1]), self.g.mul(a[1], b[0]));
        self.g.sub(p, q)
    }

    /// `B = Gᵀ (M Ġ θ̇ + b)` (eq. 18 with its missing dot restored): the inverse dynamics at
    /// `θ̈ = 0`, by substitution into the same expressions.
    pub fn bias(&mut self, tau: &[NodeId]) -> Vec<NodeId> {
        let zero = self.g.zero();
        let at: Vec<(NodeId, NodeId)> = self.coords.iter().map(|c| (c.qdd, zero)).collect();
        self.g.substitute(tau, &at)
    }

    /// `Gᵀ b`: the generalized gravity forces, the inverse dynamics at `θ̇ = θ̈ = 0`.
    pub fn gravity_torques(&mut self, tau: &[NodeId]) -> Vec<NodeId> {
        let zero = self.g.zero();
        let at: Vec<(NodeId, NodeId)> = self
            .coords
            .iter()
            .flat_map(|c| [(c.qd, zero), (c.qdd, zero)])
            .collect();
        self.g.substitute(tau, &at)
    }

    /// Upper triangle of `H = Gᵀ M G`, row-major `(k, l)` with `l ≥ k`, with the ground
    /// joints' coordinates at zero (see [`Symbolic::base_coords`]).
    pub fn mass_matrix_upper(&mut self) -> Vec<((usize, usize), NodeId)> {
        let n = self.coords.len();
        let mut out = Vec::new();
        for k in 0..n {
            for l in k..n {
                let mut terms = Vec::new();
                for i in 0..self.mass.len() {
                    let mass = self.link_mass(i);
                    for (r, &mr) in mass.iter().enumerate() {
                        let (a, b) = (self.jac[i][r][k], self.jac[i][r][l]);
                        if !self.g.is_zero(a) && !self.g.is_zero(b) {
                            let ab = self.g.mul(a, b);
                            terms.push(self.g.mul(mr, ab));
                        }
                    }
                }
                out.push(((k, l), self.g.sum(&terms)));
            }
        }
        let zero = self.g.zero();
        let at_zero: Vec<(NodeId, NodeId)> = self.base_coords.iter().map(|&q| (q, zero)).collect();
        let entries: Vec<NodeId> = out.iter().map(|&(_, e)| e).collect();
        let entries = self.g.substitute(&entries, &at_zero);
        out.iter()
            .zip(entries)
            .map(|(&(kl, _), e)| (kl, e))
            .collect()
    }

    /// `T = ½ Σ_i (m_i |ṗ_i|² + I_i φ̇_i²)` with `q̇_i = G_i θ̇`.
    pub fn kinetic_energy(&mut self) -> NodeId {
        let mut terms = Vec::new();
        for i in 0..self.mass.len() {
            let mass = self.link_mass(i);
            for (r, &mr) in mass.iter().enumerate() {
                let row = self.jac[i][r].clone();
                let v = self.dot_qd(&row);
                let v2 = self.g.powi(v, 2);
                terms.push(self.g.mul(mr, v2));
            }
        }
        let twice = self.g.sum(&terms);
        let half = self.g.constant(0.5);
        self.g.mul(half, twice)
    }

    /// `V = −Σ_i m_i g·p_i`.
    pub fn potential_energy(&mut self) -> NodeId {
        let mut terms = Vec::new();
        for i in 0..self.mass.len() {
            let [x, y, _] = self.poses[i];
            let gx = self.g.mul(self.gravity[0], x);
            let gy = self.g.mul(self.gravity[1], y);
            let gp = self.g.add(gx, gy);
            terms.push(self.g.mul(self.mass[i], gp));
        }
        let sum = self.g.sum(&terms);
        self.g.neg(sum)
    }
}
