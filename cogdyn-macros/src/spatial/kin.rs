//! Symbolic spatial kinematics and dynamics, built the way DESIGN §5 measured to be fast.
//!
//! - Poses parent-first: `R_i = R_p·R_fixed·R(axis, θ_i)`, `p_i = p_p + R_p·xyz_i` (`+ z_i θ_i`
//!   for a prismatic joint), so every body shares its parent's expressions, and fixed rotations
//!   with exact 0/±1 entries cost nothing.
//! - COG Jacobian columns are geometric, never scalar derivatives of expanded poses:
//!   `G_i[:, k] = [z_k × (c_i − p_k); z_k]` (revolute), `[z_k; 0]` (prismatic), with
//!   `c_i − p_k` accumulated as a sum of the parent-to-child offsets on the path.
//! - Velocities and accelerations recursively, parent-first (with `r_i = p_i − p_p`,
//!   `ρ_i = c_i − p_i = R_i·com_i`):
//!
//!   ```text
//!   ω_i = ω_p + z_i θ̇_i                     (revolute; prismatic: ω_i = ω_p)
//!   ω̇_i = ω̇_p + z_i θ̈_i + ω_p × z_i θ̇_i
//!   a_i = a_p + ω̇_p × r_i + ω_p × (ω_p × r_i)   (+ 2 ω_p × z_i θ̇_i + z_i θ̈_i, prismatic)
//!   a_ci = a_i + ω̇_i × ρ_i + ω_i × (ω_i × ρ_i)
//!   ```
//!
//!   with `a_ground = −g`, so that `m_i a_ci` already is `m_i (c̈_i − g)`. With `θ̈ = 0` and no
//!   gravity this is exactly `Ġ_i θ̇` (the velocity-product terms).
//!   A spherical joint turns the child by `R(quat)` after its placement (`R_i = R_p·R_fixed·
//!   R(quat)`, no trigonometry) and moves it with the child-frame rate `w`: `ω_i = ω_p + R_i w`,
//!   `ω̇_i = ω̇_p + R_i ẇ + ω_p × R_i w`; its three Jacobian columns are `[R_i e_k × (p − p_i);
//!   R_i e_k]`.
//! - World inertia applied as `R (I (Rᵀ x))`, both terms of the moment with one rotation back:
//!   `F_i = [m_i (c̈_i − g); I_w ω̇_i + ω_i × I_w ω_i]`, `I_w ω̇ + ω × I_w ω = R (I α + w × I w)`,
//!   `w = Rᵀ ω`, `α = Rᵀ ω̇`.
//! - `τ = Σ_i G_iᵀ F_i` re-associated as a backward sum over distal bodies:
//!   `F_k = f_k + Σ_children F_c`, `N_k = ρ_k × f_k + n_k + Σ_children (N_c + r_c × F_c)`
//!   (moment about `p_k`), `τ_k = z_k · N_k` (revolute) or `z_k · F_k` (prismatic).
//! - `H = Σ_i G_iᵀ M_i G_i` by composite inertias about the world origin (backward sums of
//!   `m`, `m c`, `R I Rᵀ + m [c]×ᵀ[c]×`), `H_kl = S_kᵀ I_l^c S_l` with the world joint motions
//!   `S_k` (half the operations of the column-by-column backward sum, kept as a test reference).
//!
//! The world-frame `τ` and `H` above are the paper's definition and stay here as the unit
//! tests' reference (`rnea_world`, `mass_matrix_upper_world`); the generated `τ`, `B`, gravity
//! torques and `H` come from the same recursions in link frames ([`super::link_frame`]: about
//! half the operations of `τ` and a quarter of those of `H` on the Panda). `G_i`, `Ġ_i θ̇`,
//! poses, frames and loop rows are built here.

use super::model::{Dof, JointKind, Mechanism, Placement, Value};
use crate::sym::{Graph, NodeId};

pub type V3 = [NodeId; 3];
pub type M3 = [[NodeId; 3]; 3];

/// Symbols of one coordinate.
#[derive(Clone, Copy)]
pub struct Coord {
    pub q: NodeId,
    pub qd: NodeId,
    pub qdd: NodeId,
}

/// Per body: pose and mass properties (world frame unless noted).
#[derive(Clone)]
pub struct BodySym {
    pub rot: M3,
    pub pos: V3,
    /// `p_i − p_parent`.
    pub offset: V3,
    /// Joint axis in the world frame.
    pub axis: V3,
    /// `ρ_i = c_i − p_i`.
    pub rho: V3,
    pub cog: V3,
    pub mass: NodeId,
    /// Inertia about the COG in the body frame.
    pub inertia: M3,
}

/// Symbols of a floating base (a free-flyer root, Pinocchio's conventions): position and unit
/// quaternion (scalar last) in `q`, the base twist and its rate in the base frame in `v`, `v̇`.
#[derive(Clone)]
pub struct BaseSym {
    pub pos: V3,
    pub quat: [NodeId; 4],
    /// `R(q)` from the quaternion (the unit-norm formula).
    pub rot: M3,
    /// Linear velocity of the base origin and angular velocity, base frame.
    pub lin: V3,
    pub ang: V3,
    /// Their time derivatives (the base rows of `v̇`).
    pub lin_dot: V3,
    pub ang_dot: V3,
}

/// Rust names of the base's configuration locals (`q[0..7]`), velocity locals (`qd[0..6]`) and
/// acceleration locals (`qdd[0..6]`).
pub const BASE_Q: [&str; 7] = ["bx", "by", "bz", "qx", "qy", "qz", "qw"];
pub const BASE_V: [&str; 6] = ["vx", "vy", "vz", "wx", "wy", "wz"];
pub const BASE_A: [&str; 6] = ["ax", "ay", "az", "dwx", "dwy", "dwz"];

/// Names of the six velocity coordinates of a floating base, as in `VELOCITY_NAMES`.
pub const BASE_VELOCITY_NAMES: [&str; 6] = [
    "base_vx", "base_vy", "base_vz", "base_wx", "base_wy", "base_wz",
];

impl BaseSym {
    fn new(g: &mut Graph) -> BaseSym {
        let var = |g: &mut Graph, n: &str, d: &str| g.var(n, d, None);
        let disp_q = ["x", "y", "z", "q_x", "q_y", "q_z", "q_w"];
        let q: Vec<NodeId> = (0..7).map(|k| var(g, BASE_Q[k], disp_q[k])).collect();
        let disp_v = ["v_x", "v_y", "v_z", "ω_x", "ω_y", "ω_z"];
        let v: Vec<NodeId> = (0..6).map(|k| var(g, BASE_V[k], disp_v[k])).collect();
        let disp_a = ["v̇_x", "v̇_y", "v̇_z", "ω̇_x", "ω̇_y", "ω̇_z"];
        let a: Vec<NodeId> = (0..6).map(|k| var(g, BASE_A[k], disp_a[k])).collect();
        let [x, y, z, w] = [q[3], q[4], q[5], q[6]];
        let rot = quaternion_rotation(g, [x, y, z, w]);
        BaseSym {
            pos: [q[0], q[1], q[2]],
            quat: [x, y, z, w],
            rot,
            lin: [v[0], v[1], v[2]],
            ang: [v[3], v[4], v[5]],
            lin_dot: [a[0], a[1], a[2]],
            ang_dot: [a[3], a[4], a[5]],
        }
    }
}

/// `R = 1 + 2 w [u]× + 2 [u]×²` of the unit quaternion `(u, w)`, `u = (x, y, z)` (Eigen's
/// formula: no trigonometry, no normalisation).
fn quaternion_rotation(g: &mut Graph, [x, y, z, w]: [NodeId; 4]) -> M3 {
    let two = |g: &mut Graph, a: NodeId, b: NodeId| {
        let p = g.mul(a, b);
        g.scale(2.0, p)
    };
    let (xx, yy, zz) = (two(g, x, x), two(g, y, y), two(g, z, z));
    let (xy, xz, yz) = (two(g, x, y), two(g, x, z), two(g, y, z));
    let (xw, yw, zw) = (two(g, x, w), two(g, y, w), two(g, z, w));
    let one = g.one();
    let diag = |g: &mut Graph, a: NodeId, b: NodeId| {
        let s = g.add(a, b);
        g.sub(one, s)
    };
    [
        [diag(g, yy, zz), g.sub(xy, zw), g.add(xz, yw)],
        [g.add(xy, zw), diag(g, xx, zz), g.sub(yz, xw)],
        [g.sub(xz, yw), g.add(yz, xw), diag(g, xx, yy)],
    ]
}

/// Tangent directions of a unit quaternion `u = (x, y, z, w)` perturbed on the right,
/// `u ⊗ exp(δθ)`: `∂u/∂δθ_k = ½ u ⊗ (e_k, 0) = ½ (w e_k + (x, y, z) × e_k, −(x, y, z)·e_k)`.
fn quaternion_directions(g: &mut Graph, quat: [NodeId; 4]) -> Vec<crate::derivatives::Direction> {
    let [x, y, z, w] = quat;
    // e_x: (w, z, −y, −x)/2; e_y: (−z, w, x, −y)/2; e_z: (y, −x, w, −z)/2.
    let cols = [[w, z, y, x], [z, w, x, y], [y, x, w, z]];
    let signs = [
        [1.0, 1.0, -1.0, -1.0],
        [-1.0, 1.0, 1.0, -1.0],
        [1.0, -1.0, 1.0, -1.0],
    ];
    cols.iter()
        .zip(signs)
        .map(|(col, sign)| {
            (0..4)
                .map(|m| {
                    let c = g.scale(sign[m], col[m]);
                    (quat[m], g.scale(0.5, c))
                })
                .collect()
        })
        .collect()
}

/// Symbols of a spherical joint (Pinocchio's `JointModelSpherical`): the unit quaternion
/// `[qx, qy, qz, qw]` of the child frame in the joint frame, and the child's angular velocity
/// relative to the parent and its rate, child frame.
#[derive(Clone)]
pub struct SphericalSym {
    pub quat: [NodeId; 4],
    /// `R(quat)`: the child frame in the joint frame.
    pub rot: M3,
    pub w: V3,
    pub w_dot: V3,
    /// Rust names of the locals of `quat`, `w`, `w_dot`, in that order (4 + 3 + 3).
    pub names: Vec<String>,
}

impl SphericalSym {
    /// The symbols of the `n`-th spherical joint (from 1), named `s<n>_qx … s<n>_qw`,
    /// `s<n>_wx …`, `s<n>_dwx …`.
    fn new(g: &mut Graph, n: usize) -> SphericalSym {
        let mut names = Vec::new();
        let mut vars = Vec::new();
        for (prefix, disp, axes) in [
            ("q", "q", &["x", "y", "z", "w"][..]),
            ("w", "ω", &["x", "y", "z"][..]),
            ("dw", "ω̇", &["x", "y", "z"][..]),
        ] {
            for a in axes {
                let name = format!("s{n}_{prefix}{a}");
                vars.push(g.var(&name, &format!("{disp}{n}_{a}"), None));
                names.push(name);
            }
        }
        let quat = [vars[0], vars[1], vars[2], vars[3]];
        SphericalSym {
            quat,
            rot: quaternion_rotation(g, quat),
            w: [vars[4], vars[5], vars[6]],
            w_dot: [vars[7], vars[8], vars[9]],
            names,
        }
    }
}

/// Motion of every body for given `θ̇`, `θ̈` (possibly zero) and gravity on/off.
pub struct Motion {
    pub omega: Vec<V3>,
    pub omega_dot: Vec<V3>,
    /// Acceleration of the body origin (minus gravity, if on).
    pub acc: Vec<V3>,
    /// Acceleration of the COG (minus gravity, if on).
    pub acc_cog: Vec<V3>,
}

pub struct Symbolic {
    pub g: Graph,
    pub coords: Vec<Coord>,
    pub params: Vec<NodeId>,
    pub gravity: V3,
    pub bodies: Vec<BodySym>,
    /// Parent body per body.
    pub parent: Vec<Option<usize>>,
    pub kind: Vec<JointKind>,
    /// For each body, the bodies on its path from the ground, root first, ending with itself.
    pub path: Vec<Vec<usize>>,
    /// Per body: the coordinate driving its joint and the factor `∂θ_joint/∂θ_coordinate`.
    #[allow(dead_code)] // read by the unit tests
    pub coord_of: Vec<usize>,
    pub mult: Vec<f64>,
    /// Per body: joint value, rate and acceleration (`k θ_c + o`, `k θ̇_c`, `k θ̈_c`).
    pub joint_q: Vec<NodeId>,
    pub joint_qd: Vec<NodeId>,
    pub joint_qdd: Vec<NodeId>,
    /// Per body: the aligned-frame constants of the link-frame recursions
    /// ([`super::link_frame`]).
    pub local: Vec<super::link_frame::LocalBody>,
    /// The floating base (body 0's free-flyer), if any.
    pub base: Option<BaseSym>,
    /// Per body: its spherical joint's symbols, if it is one.
    pub sph: Vec<Option<SphericalSym>>,
    /// The entries of `q` and `v` ([`Mechanism::layout`]).
    pub layout: Vec<(Dof, usize, usize)>,
    /// Per coordinate: its index in `q` and in `v`.
    pub coord_q: Vec<usize>,
    pub coord_v: Vec<usize>,
    /// Per body: the first velocity coordinate its joint moves, and how many (6 for the
    /// free-flyer, 3 spherical, 1 otherwise; a mimic joint's are its master's).
    pub vstart: Vec<usize>,
    pub vcount: Vec<usize>,
    /// Per body: its first slot ([`Self::slot`]); per slot: its velocity coordinate and factor.
    pub slot_start: Vec<usize>,
    pub slot_map: Vec<(usize, f64)>,
    /// `#[cogdyn(inertial_parameters = runtime)]`: the symbols of the field.
    pub runtime_inertia: Option<RuntimeInertia>,
}

/// The inertial parameters as symbols read from the field `inertial_parameters` (body `k`'s
/// entries `10 k … 10 k + 9`), with the definition's values as the field's defaults.
pub struct RuntimeInertia {
    /// Per body: `[m, m·cx, m·cy, m·cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]` (body frame, inertia
    /// about the body origin).
    pub vars: Vec<[NodeId; 10]>,
    /// Per body: `1/m`, or 0 for `m = 0` (`SimdReal::recip_or_zero`), for the COG forms.
    pub inv_mass: Vec<NodeId>,
    /// Per body: the definition's values of the ten parameters.
    pub defaults: Vec<[f64; 10]>,
}

/// Rust names (and displayed names) of body `k`'s ten runtime inertial parameters and of its
/// inverse mass: `m3, mcx3, …, izz3, inv_m3` for `k = 2`.
pub fn inertia_param_names(k: usize) -> ([String; 10], String) {
    let i = k + 1;
    (
        [
            "m", "mcx", "mcy", "mcz", "ixx", "ixy", "iyy", "ixz", "iyz", "izz",
        ]
        .map(|n| format!("{n}{i}")),
        format!("inv_m{i}"),
    )
}

/// Rust name of the local variable of coordinate `k` (`q1`, `qd1`, `qdd1`).
pub fn coord_names(k: usize) -> [String; 3] {
    [
        format!("q{}", k + 1),
        format!("qd{}", k + 1),
        format!("qdd{}", k + 1),
    ]
}

/// Rust name of the local of parameter `name`.
pub fn param_local(name: &str) -> String {
    format!("p_{name}")
}

impl Symbolic {
    pub fn build(m: &Mechanism) -> Symbolic {
        let mut g = Graph::new();
        let coords: Vec<Coord> = (0..m.coordinates.len())
            .map(|k| {
                let [q, qd, qdd] = coord_names(k);
                let label = (k + 1).to_string();
                Coord {
                    q: g.var(&q, &format!("θ{}", k + 1), Some(&label)),
                    qd: g.var(&qd, &format!("θ̇{}", k + 1), None),
                    qdd: g.var(&qdd, &format!("θ̈{}", k + 1), None),
                }
            })
            .collect();
        let params = m
            .params
            .iter()
            .map(|p| g.var(&param_local(&p.name), &p.name, None))
            .collect();
        let zero = g.zero();
        let mut s = Symbolic {
            g,
            coords,
            params,
            gravity: [zero; 3],
            bodies: Vec::new(),
            parent: m.joints.iter().map(|j| j.parent).collect(),
            kind: m.joints.iter().map(|j| j.kind).collect(),
            path: Vec::new(),
            coord_of: m.joints.iter().map(|j| j.coordinate).collect(),
            mult: m.joints.iter().map(|j| j.multiplier).collect(),
            joint_q: Vec::new(),
            joint_qd: Vec::new(),
            joint_qdd: Vec::new(),
            local: Vec::new(),
            base: None,
            sph: Vec::new(),
            layout: m.layout(),
            coord_q: vec![0; m.coordinates.len()],
            coord_v: vec![0; m.coordinates.len()],
            vstart: Vec::new(),
            vcount: Vec::new(),
            slot_start: Vec::new(),
            slot_map: Vec::new(),
            runtime_inertia: m.runtime_inertia.then(|| RuntimeInertia {
                vars: Vec::new(),
                inv_mass: Vec::new(),
                defaults: Vec::new(),
            }),
        };
        if m.floating() {
            s.base = Some(BaseSym::new(&mut s.g));
        }
        let mut n_sph = 0;
        for j in &m.joints {
            let sym = (j.kind == JointKind::Spherical).then(|| {
                n_sph += 1;
                SphericalSym::new(&mut s.g, n_sph)
            });
            s.sph.push(sym);
        }
        let mut sph_v = vec![0; m.joints.len()];
        for &(dof, q, v) in &s.layout {
            match dof {
                Dof::Scalar(c) => (s.coord_q[c], s.coord_v[c]) = (q, v),
                Dof::Spherical(b) => sph_v[b] = v,
                Dof::Free => {}
            }
        }
        for (k, j) in m.joints.iter().enumerate() {
            let (start, count) = match j.kind {
                JointKind::Free => (0, 6),
                JointKind::Spherical => (sph_v[k], 3),
                _ => (s.coord_v[j.coordinate], 1),
            };
            s.vstart.push(start);
            s.vcount.push(count);
            s.slot_start.push(s.slot_map.len());
            for r in 0..count {
                let factor = if count == 1 { j.multiplier } else { 1.0 };
                s.slot_map.push((start + r, factor));
            }
        }
        for j in &m.joints {
            if matches!(j.kind, JointKind::Free | JointKind::Spherical) {
                // The base's (a ball joint's) motion is `BaseSym`'s (`SphericalSym`'s); it has no
                // joint value.
                s.joint_q.push(zero);
                s.joint_qd.push(zero);
                s.joint_qdd.push(zero);
                continue;
            }
            let c = s.coords[j.coordinate];
            let q = s.g.scale(j.multiplier, c.q);
            let o = s.g.constant(j.offset);
            let q = s.g.add(q, o);
            let qd = s.g.scale(j.multiplier, c.qd);
            let qdd = s.g.scale(j.multiplier, c.qdd);
            s.joint_q.push(q);
            s.joint_qd.push(qd);
            s.joint_qdd.push(qdd);
        }
        s.gravity = [0, 1, 2].map(|i| s.value(&m.gravity[i]));
        for (k, joint) in m.joints.iter().enumerate() {
            let mut path = joint.parent.map_or(Vec::new(), |p| s.path[p].clone());
            path.push(k);
            s.path.push(path);
            let (prot, ppos) = match joint.parent {
                None => (s.identity(), [zero; 3]),
                Some(p) => (s.bodies[p].rot, s.bodies[p].pos),
            };
            let fixed = s.const_mat(&joint.placement.rot);
            let rj = s.mat_mul(&prot, &fixed);
            let xyz = s.const_vec(&joint.placement.xyz);
            let mut offset = s.mat_vec(&prot, &xyz);
            let axis_local = s.const_vec(&joint.axis);
            let axis = s.mat_vec(&rj, &axis_local);
            let q = s.joint_q[k];
            let mut axis = axis;
            let rot = match joint.kind {
                JointKind::Revolute => {
                    let r = s.axis_rotation(joint.axis, q);
                    s.mat_mul(&rj, &r)
                }
                JointKind::Prismatic => {
                    let d = s.scale(q, &axis);
                    offset = s.vadd(&offset, &d);
                    rj
                }
                JointKind::Free => {
                    // A root with an identity placement: its pose is the configuration.
                    let b = s.base.clone().expect("a free joint makes a base");
                    offset = b.pos;
                    axis = [zero; 3];
                    b.rot
                }
                JointKind::Spherical => {
                    // R_i = R_p R_fixed R(quat): the quaternion turns the child in the joint frame.
                    let r = s.sph[k].as_ref().expect("a spherical joint's symbols").rot;
                    axis = [zero; 3];
                    s.mat_mul(&rj, &r)
                }
            };
            let pos = s.vadd(&ppos, &offset);
            let (mut mass, mut com, mut inertia) = s.merge(&m.bodies[k].parts);
            let given = if s.runtime_inertia.is_some() {
                let (pi, props) = s.runtime_body(k, (mass, com, inertia));
                (mass, com, inertia) = props;
                Some(pi)
            } else {
                None
            };
            let local = s.local_body(k, &joint.placement, joint.axis, (mass, com, inertia), given);
            s.local.push(local);
            let rho = s.mat_vec(&rot, &com);
            let cog = s.vadd(&pos, &rho);
            s.bodies.push(BodySym {
                rot,
                pos,
                offset,
                axis,
                rho,
                cog,
                mass,
                inertia,
            });
        }
        s
    }

    /// Body `k`'s runtime inertial parameters `π` (declared here, their defaults from the merged
    /// constant mass properties), and the mass, COG and inertia about the COG (body frame) as
    /// expressions of them: `c = h/m`, `I_C = I_O − (|h|² 1 − h hᵀ)/m`, with `1/m` read as 0 for
    /// a massless body (whose `h` is then 0 as well, if the parameters are physical).
    fn runtime_body(
        &mut self,
        k: usize,
        (mass, com, inertia): (NodeId, V3, M3),
    ) -> ([NodeId; 10], (NodeId, V3, M3)) {
        // The same parameters as a constant build's (`LocalBody::params`); the front end
        // refuses `param`s in mass properties here, so they fold to constants.
        let constants = self.dynamic_parameters((mass, com, inertia));
        let defaults = constants.map(|x| {
            self.g
                .as_const(x)
                .expect("the front end refuses `param`s in mass properties with runtime inertia")
        });
        let (names, inv_name) = inertia_param_names(k);
        let pi = names.map(|n| self.g.var(&n, &n, None));
        let inv_m = self.g.var(&inv_name, &format!("1/m{}", k + 1), None);
        let (h, i_o) = super::link_frame::moments(&pi);
        let com = self.scale(inv_m, &h);
        let h2 = self.dot(&h, &h);
        let mut i_c = i_o;
        for r in 0..3 {
            for col in 0..3 {
                let hh = self.g.mul(h[r], h[col]);
                let shift = if r == col {
                    self.g.sub(h2, hh)
                } else {
                    self.g.neg(hh)
                };
                let shift = self.g.mul(inv_m, shift);
                i_c[r][col] = self.g.sub(i_o[r][col], shift);
            }
        }
        let ri = self.runtime_inertia.as_mut().expect("runtime inertia");
        ri.vars.push(pi);
        ri.inv_mass.push(inv_m);
        ri.defaults.push(defaults);
        (pi, (pi[0], com, i_c))
    }

    /// Converts a definition value (literals fold, parameters stay symbols).
    pub fn value(&mut self, v: &Value) -> NodeId {
        v.to_node(&mut self.g, &self.params, &[])
    }

    /// Mass, COG (body frame) and inertia about the COG (body frame) of merged parts:
    /// `m = Σ m_l`, `c = Σ m_l c_l / m`, `I = Σ R_l I_l R_lᵀ + m_l (|d_l|² 1 − d_l d_lᵀ)`,
    /// `d_l = c_l − c`.
    fn merge(&mut self, parts: &[super::model::Part]) -> (NodeId, V3, M3) {
        let mut placed = Vec::new();
        for part in parts {
            let m = self.value(&part.inertial.mass);
            let com_l = part.inertial.com.clone().map(|v| self.value(&v));
            let i_l = part
                .inertial
                .inertia
                .clone()
                .map(|r| r.map(|v| self.value(&v)));
            let rot = self.const_mat(&part.placement.rot);
            let xyz = self.const_vec(&part.placement.xyz);
            let rc = self.mat_vec(&rot, &com_l);
            let c = self.vadd(&xyz, &rc);
            let ri = self.mat_mul(&rot, &i_l);
            let rt = transpose(&rot);
            let i = self.mat_mul(&ri, &rt);
            placed.push((m, c, i));
        }
        if placed.is_empty() {
            // A massless link between two joints.
            let zero = self.g.zero();
            return (zero, [zero; 3], [[zero; 3]; 3]);
        }
        let masses: Vec<NodeId> = placed.iter().map(|p| p.0).collect();
        let mass = self.g.sum(&masses);
        if placed.len() == 1 {
            let (_, c, i) = placed.pop().expect("one part");
            return (mass, c, i);
        }
        // Massless parts merged (a URDF `world` link, tool frames): no COG to average, and
        // every parallel-axis shift below is zero. A symbolic total mass is a parameter sum,
        // positive at its defaults (checked by the front end).
        let massless = self.g.as_const(mass) == Some(0.0);
        let com = [0, 1, 2].map(|r| {
            if massless {
                return self.g.zero();
            }
            let terms: Vec<NodeId> = placed.iter().map(|p| self.g.mul(p.0, p.1[r])).collect();
            let s = self.g.sum(&terms);
            self.g.div(s, mass)
        });
        let zero = self.g.zero();
        let mut inertia = [[zero; 3]; 3];
        for (m, c, i) in &placed {
            let d = self.vsub(c, &com);
            let d2 = self.dot(&d, &d);
            for r in 0..3 {
                for col in 0..3 {
                    let dd = self.g.mul(d[r], d[col]);
                    let shift = if r == col {
                        self.g.sub(d2, dd)
                    } else {
                        self.g.neg(dd)
                    };
                    let shift = self.g.mul(*m, shift);
                    let e = self.g.add(i[r][col], shift);
                    inertia[r][col] = self.g.add(inertia[r][col], e);
                }
            }
        }
        (mass, com, inertia)
    }

    fn identity(&mut self) -> M3 {
        let (z, o) = (self.g.zero(), self.g.one());
        [[o, z, z], [z, o, z], [z, z, o]]
    }

    pub fn const_vec(&mut self, v: &[f64; 3]) -> V3 {
        v.map(|x| self.g.constant(x))
    }

    pub fn const_mat(&mut self, m: &[[f64; 3]; 3]) -> M3 {
        m.map(|r| r.map(|x| self.g.constant(x)))
    }

    /// `R(a, θ) = cos θ·1 + sin θ·[a]× + (1 − cos θ)·a aᵀ` for a numeric unit axis.
    fn axis_rotation(&mut self, a: [f64; 3], q: NodeId) -> M3 {
        let (s, c) = (self.g.sin(q), self.g.cos(q));
        let one = self.g.one();
        let t = self.g.sub(one, c);
        let cross = [[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]];
        let mut out = [[self.g.zero(); 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                let diag = if i == j { c } else { self.g.zero() };
                let sk = self.g.scale(cross[i][j], s);
                let tk = self.g.scale(a[i] * a[j], t);
                out[i][j] = self.g.sum(&[diag, sk, tk]);
            }
        }
        out
    }

    pub fn mat_mul(&mut self, a: &M3, b: &M3) -> M3 {
        let mut out = [[self.g.zero(); 3]; 3];
        for (i, row) in out.iter_mut().enumerate() {
            for (j, e) in row.iter_mut().enumerate() {
                let terms: Vec<NodeId> = (0..3).map(|k| self.g.mul(a[i][k], b[k][j])).collect();
                *e = self.g.sum(&terms);
            }
        }
        out
    }

    pub fn mat_vec(&mut self, a: &M3, v: &V3) -> V3 {
        [0, 1, 2].map(|i| {
            let terms: Vec<NodeId> = (0..3).map(|k| self.g.mul(a[i][k], v[k])).collect();
            self.g.sum(&terms)
        })
    }

    /// `Rᵀ v`.
    pub fn mat_tr_vec(&mut self, a: &M3, v: &V3) -> V3 {
        let t = transpose(a);
        self.mat_vec(&t, v)
    }

    pub fn vadd(&mut self, a: &V3, b: &V3) -> V3 {
        [0, 1, 2].map(|i| self.g.add(a[i], b[i]))
    }

    pub fn vsub(&mut self, a: &V3, b: &V3) -> V3 {
        [0, 1, 2].map(|i| self.g.sub(a[i], b[i]))
    }

    pub fn scale(&mut self, k: NodeId, v: &V3) -> V3 {
        v.map(|x| self.g.mul(k, x))
    }

    pub fn dot(&mut self, a: &V3, b: &V3) -> NodeId {
        let terms: Vec<NodeId> = (0..3).map(|i| self.g.mul(a[i], b[i])).collect();
        self.g.sum(&terms)
    }

    pub fn cross(&mut self, a: &V3, b: &V3) -> V3 {
        [(1, 2), (2, 0), (0, 1)].map(|(i, j)| {
            let x = self.g.mul(a[i], b[j]);
            let y = self.g.mul(a[j], b[i]);
            self.g.sub(x, y)
        })
    }

    #[cfg(test)]
    fn is_zero_vec(&self, v: &V3) -> bool {
        v.iter().all(|&x| self.g.is_zero(x))
    }

    /// `R (I (Rᵀ x))` of body `i`: its world-frame inertia about the COG applied to `x`.
    #[cfg(test)]
    pub fn inertia_apply(&mut self, i: usize, x: &V3) -> V3 {
        if self.is_zero_vec(x) {
            return *x;
        }
        let b = self.bodies[i].clone();
        let local = self.mat_tr_vec(&b.rot, x);
        let il = self.mat_vec(&b.inertia, &local);
        self.mat_vec(&b.rot, &il)
    }

    /// `(p_i + local) − p_k` for an ancestor-or-self `k` of body `i`.
    pub fn point_from(&mut self, i: usize, k: usize, local: V3) -> V3 {
        let mut v = local;
        let path = self.path[i].clone();
        let start = path.iter().position(|&j| j == k).expect("k is on the path");
        for &j in &path[start + 1..] {
            let r = self.bodies[j].offset;
            v = self.vadd(&v, &r);
        }
        v
    }

    /// Column `k` of the 6-row Jacobian of a point `p_i + local` of body `i`:
    /// `[z_k × (p − p_k); z_k]` (revolute), `[z_k; 0]` (prismatic), zero off the path.
    pub fn column(&mut self, i: usize, k: usize, local: V3) -> [NodeId; 6] {
        let zero = self.g.zero();
        if !self.path[i].contains(&k) {
            return [zero; 6];
        }
        let z = self.bodies[k].axis;
        match self.kind[k] {
            JointKind::Revolute => {
                let d = self.point_from(i, k, local);
                let v = self.cross(&z, &d);
                [v[0], v[1], v[2], z[0], z[1], z[2]]
            }
            JointKind::Prismatic => [z[0], z[1], z[2], zero, zero, zero],
            // Six (three) columns, not one: [`Self::point_jacobian`] writes the base's (the
            // ball joint's).
            JointKind::Free | JointKind::Spherical => [zero; 6],
        }
    }

    /// Columns per coordinate of a point `p_i + local` of body `i`: the body columns of the
    /// joints on its path, each times `∂θ_joint/∂θ_coordinate` (1, or a mimic multiplier).
    pub fn point_jacobian(&mut self, i: usize, local: V3) -> Vec<[NodeId; 6]> {
        let zero = self.g.zero();
        let mut cols = vec![[zero; 6]; self.nv()];
        for b in self.path[i].clone() {
            if self.kind[b] == JointKind::Free {
                // Base twist [v; ω] in the base frame: [R e_k; 0] and [R e_k × (p − p_b); R e_k].
                let rot = self.bodies[b].rot;
                let d = self.point_from(i, b, local);
                for k in 0..3 {
                    let e = [rot[0][k], rot[1][k], rot[2][k]];
                    cols[k] = [e[0], e[1], e[2], zero, zero, zero];
                    let v = self.cross(&e, &d);
                    cols[3 + k] = [v[0], v[1], v[2], e[0], e[1], e[2]];
                }
                continue;
            }
            if self.kind[b] == JointKind::Spherical {
                // Child-frame angular velocity: [R e_k × (p − p_b); R e_k], R the child's rotation.
                let rot = self.bodies[b].rot;
                let d = self.point_from(i, b, local);
                for k in 0..3 {
                    let e = [rot[0][k], rot[1][k], rot[2][k]];
                    let v = self.cross(&e, &d);
                    cols[self.vstart[b] + k] = [v[0], v[1], v[2], e[0], e[1], e[2]];
                }
                continue;
            }
            let col = self.column(i, b, local);
            let c = self.vstart[b];
            let k = self.mult[b];
            for r in 0..6 {
                let t = self.g.scale(k, col[r]);
                cols[c][r] = self.g.add(cols[c][r], t);
            }
        }
        cols
    }

    /// `Σ_b k_b x_b` per coordinate: body-level (slot-level, [`Self::slot`]) generalized
    /// forces to velocity coordinates.
    pub fn contract(&mut self, per_slot: &[NodeId]) -> Vec<NodeId> {
        let mut out = self.zeros();
        for (s, &x) in per_slot.iter().enumerate() {
            let (c, k) = self.slot_coordinate(s);
            let t = self.g.scale(k, x);
            out[c] = self.g.add(out[c], t);
        }
        out
    }

    /// Number of velocity coordinates ([`Mechanism::nv`]).
    pub fn nv(&self) -> usize {
        self.layout.iter().map(|(d, _, _)| d.sizes().1).sum()
    }

    /// Body-level results are indexed by slots: one per body, six for a free-flyer (body 0,
    /// force then moment), three for a spherical joint (moment, child frame). The first slot
    /// of body `i`.
    pub fn slot(&self, i: usize) -> usize {
        self.slot_start[i]
    }

    /// Number of slots.
    pub fn slots(&self) -> usize {
        self.slot_map.len()
    }

    /// The velocity coordinate of slot `s` and its factor (a mimic multiplier, or 1).
    pub fn slot_coordinate(&self, s: usize) -> (usize, f64) {
        self.slot_map[s]
    }

    /// Whether velocity coordinate `c` moves body `i`.
    pub fn moves(&self, i: usize, c: usize) -> bool {
        (self.path[i].iter())
            .any(|&b| (self.vstart[b]..self.vstart[b] + self.vcount[b]).contains(&c))
    }

    /// `G_i`, one 6-row column per coordinate.
    pub fn cog_jacobian(&mut self, i: usize) -> Vec<[NodeId; 6]> {
        let rho = self.bodies[i].rho;
        self.point_jacobian(i, rho)
    }

    /// The parent-first recursion with the joint rates and accelerations (or zero where not
    /// `with_qd` / `with_qdd`), the ground accelerating at `−g` when `gravity`.
    pub fn motion(&mut self, with_qd: bool, with_qdd: bool, gravity: bool) -> Motion {
        let zero = self.g.zero();
        let n = self.bodies.len();
        let qd = if with_qd {
            self.joint_qd.clone()
        } else {
            vec![zero; n]
        };
        let qdd = if with_qdd {
            self.joint_qdd.clone()
        } else {
            vec![zero; n]
        };
        let mut mo = Motion {
            omega: Vec::with_capacity(n),
            omega_dot: Vec::with_capacity(n),
            acc: Vec::with_capacity(n),
            acc_cog: Vec::with_capacity(n),
        };
        let a_ground = if gravity {
            self.gravity.map(|x| self.g.neg(x))
        } else {
            [zero; 3]
        };
        for i in 0..n {
            let (w_p, wd_p, a_p) = match self.parent[i] {
                None => ([zero; 3], [zero; 3], a_ground),
                Some(p) => (mo.omega[p], mo.omega_dot[p], mo.acc[p]),
            };
            let b = self.bodies[i].clone();
            let zqd = self.scale(qd[i], &b.axis);
            let zqdd = self.scale(qdd[i], &b.axis);
            // a_i = a_p + ω̇_p × r + ω_p × (ω_p × r)
            let t1 = self.cross(&wd_p, &b.offset);
            let wr = self.cross(&w_p, &b.offset);
            let t2 = self.cross(&w_p, &wr);
            let mut acc = self.vadd(&a_p, &t1);
            acc = self.vadd(&acc, &t2);
            let (w, wd) = match self.kind[i] {
                JointKind::Free => {
                    // World ω = R ω_b, ω̇ = R ω̇_b; origin a = R (v̇_b + ω_b × v_b) (− g).
                    let base = self.base.clone().expect("a free joint makes a base");
                    let (w_b, v_b) = if with_qd {
                        (base.ang, base.lin)
                    } else {
                        ([zero; 3], [zero; 3])
                    };
                    let (wd_b, vd_b) = if with_qdd {
                        (base.ang_dot, base.lin_dot)
                    } else {
                        ([zero; 3], [zero; 3])
                    };
                    let wv = self.cross(&w_b, &v_b);
                    let a_b = self.vadd(&vd_b, &wv);
                    let a_w = self.mat_vec(&base.rot, &a_b);
                    acc = self.vadd(&a_ground, &a_w);
                    (
                        self.mat_vec(&base.rot, &w_b),
                        self.mat_vec(&base.rot, &wd_b),
                    )
                }
                JointKind::Revolute => {
                    let w = self.vadd(&w_p, &zqd);
                    let c = self.cross(&w_p, &zqd);
                    let wd = self.vadd(&wd_p, &zqdd);
                    (w, self.vadd(&wd, &c))
                }
                JointKind::Spherical => {
                    // ω = ω_p + R w_rel, ω̇ = ω̇_p + R ẇ_rel + ω_p × R w_rel (child-frame rates).
                    let sp = self.sph[i].clone().expect("a spherical joint's symbols");
                    let w_rel = if with_qd { sp.w } else { [zero; 3] };
                    let wd_rel = if with_qdd { sp.w_dot } else { [zero; 3] };
                    let rw = self.mat_vec(&b.rot, &w_rel);
                    let rwd = self.mat_vec(&b.rot, &wd_rel);
                    let w = self.vadd(&w_p, &rw);
                    let c = self.cross(&w_p, &rw);
                    let wd = self.vadd(&wd_p, &rwd);
                    (w, self.vadd(&wd, &c))
                }
                JointKind::Prismatic => {
                    let c = self.cross(&w_p, &zqd);
                    let two = self.g.constant(2.0);
                    let c2 = self.scale(two, &c);
                    acc = self.vadd(&acc, &c2);
                    acc = self.vadd(&acc, &zqdd);
                    (w_p, wd_p)
                }
            };
            let t3 = self.cross(&wd, &b.rho);
            let wr = self.cross(&w, &b.rho);
            let t4 = self.cross(&w, &wr);
            let ac = self.vadd(&acc, &t3);
            let ac = self.vadd(&ac, &t4);
            mo.omega.push(w);
            mo.omega_dot.push(wd);
            mo.acc.push(acc);
            mo.acc_cog.push(ac);
        }
        mo
    }

    /// Per-body force `f_i = m_i a_ci` and moment about the COG
    /// `n_i = I_w ω̇_i + ω_i × I_w ω_i = R (I α + w × I w)` with `w = Rᵀ ω_i`, `α = Rᵀ ω̇_i`
    /// (one rotation back instead of two).
    #[cfg(test)]
    pub fn body_wrenches(&mut self, mo: &Motion) -> Vec<(V3, V3)> {
        (0..self.bodies.len())
            .map(|i| {
                let b = self.bodies[i].clone();
                let f = self.scale(b.mass, &mo.acc_cog[i]);
                let w = self.mat_tr_vec(&b.rot, &mo.omega[i]);
                let alpha = self.mat_tr_vec(&b.rot, &mo.omega_dot[i]);
                let ia = self.mat_vec(&b.inertia, &alpha);
                let iw = self.mat_vec(&b.inertia, &w);
                let gyro = self.cross(&w, &iw);
                let local = self.vadd(&ia, &gyro);
                (f, self.mat_vec(&b.rot, &local))
            })
            .collect()
    }

    /// `τ = Σ_i G_iᵀ [f_i; n_i]` by the backward sum over distal bodies, with `f_i` acting at
    /// the COG and `n_i` a moment. `extra[i]`, if given, adds a force and a moment about the
    /// body origin `p_i` (external wrenches moved there).
    #[cfg(test)]
    pub fn backward(&mut self, wrenches: &[(V3, V3)], extra: &[(V3, V3)]) -> Vec<NodeId> {
        let n = self.bodies.len();
        let mut force: Vec<V3> = Vec::with_capacity(n);
        let mut moment: Vec<V3> = Vec::with_capacity(n);
        for (i, (f, nm)) in wrenches.iter().enumerate() {
            let rho = self.bodies[i].rho;
            let rf = self.cross(&rho, f);
            let mut fi = *f;
            let mut mi = self.vadd(&rf, nm);
            if let Some((fe, ne)) = extra.get(i) {
                fi = self.vadd(&fi, fe);
                mi = self.vadd(&mi, ne);
            }
            force.push(fi);
            moment.push(mi);
        }
        let mut tau = vec![self.g.zero(); self.slots()];
        for i in (0..n).rev() {
            let z = self.bodies[i].axis;
            let s = self.slot(i);
            match self.kind[i] {
                JointKind::Revolute => tau[s] = self.dot(&z, &moment[i]),
                JointKind::Prismatic => tau[s] = self.dot(&z, &force[i]),
                // The moment about the joint point, child frame.
                JointKind::Spherical => {
                    let rot = self.bodies[i].rot;
                    let nm = self.mat_tr_vec(&rot, &moment[i]);
                    tau[s..s + 3].copy_from_slice(&nm);
                }
                // Force and moment about the base origin, turned into the base frame.
                JointKind::Free => {
                    let rot = self.bodies[i].rot;
                    let f = self.mat_tr_vec(&rot, &force[i]);
                    let nm = self.mat_tr_vec(&rot, &moment[i]);
                    tau[s..s + 3].copy_from_slice(&f);
                    tau[s + 3..s + 6].copy_from_slice(&nm);
                }
            }
            if let Some(p) = self.parent[i] {
                let r = self.bodies[i].offset;
                let rf = self.cross(&r, &force[i]);
                let mi = self.vadd(&moment[i], &rf);
                moment[p] = self.vadd(&moment[p], &mi);
                force[p] = self.vadd(&force[p], &force[i]);
            }
        }
        tau
    }

    pub fn zeros(&self) -> Vec<NodeId> {
        vec![self.g.zero(); self.nv()]
    }

    /// `τ(θ, θ̇, θ̈)` with optional velocity, acceleration and gravity, plus external wrenches
    /// (force, moment about the body origin, world frame) per body: the link-frame recursion
    /// ([`super::link_frame`]), mimic joints summed into their coordinates.
    pub fn rnea(
        &mut self,
        qd: bool,
        qdd: bool,
        gravity: bool,
        external: &[(V3, V3)],
    ) -> Vec<NodeId> {
        let tau = self.rnea_local(qd, qdd, gravity, external);
        self.contract(&tau)
    }

    /// [`Self::rnea`] by the world-frame form `Σ_i G_iᵀ F_i` (the paper's, re-associated as a
    /// backward sum): the unit tests' reference for the link-frame recursion.
    #[cfg(test)]
    pub fn rnea_world(
        &mut self,
        qd: bool,
        qdd: bool,
        gravity: bool,
        external: &[(V3, V3)],
    ) -> Vec<NodeId> {
        let mo = self.motion(qd, qdd, gravity);
        let w = self.body_wrenches(&mo);
        let tau = self.backward(&w, external);
        self.contract(&tau)
    }

    /// Upper triangle of `H` as `((k, l), node)`, `k ≤ l`, column by column: column `l` is the
    /// backward sum of `F_i = M_i G_i[:, l]` over the bodies distal to `l`. (The reference for
    /// [`Self::mass_matrix_upper`], which costs about half.)
    #[cfg(test)]
    pub fn mass_matrix_upper_by_columns(&mut self) -> Vec<((usize, usize), NodeId)> {
        let n = self.bodies.len();
        let zero = self.g.zero();
        let mut entries = Vec::new();
        for l in 0..n {
            let mut w: Vec<(V3, V3)> = vec![([zero; 3], [zero; 3]); n];
            for (i, wi) in w.iter_mut().enumerate() {
                if !self.path[i].contains(&l) {
                    continue;
                }
                let rho = self.bodies[i].rho;
                let col = self.column(i, l, rho);
                let v = [col[0], col[1], col[2]];
                let om = [col[3], col[4], col[5]];
                let m = self.bodies[i].mass;
                let f = self.scale(m, &v);
                let nm = self.inertia_apply(i, &om);
                *wi = (f, nm);
            }
            let tau = self.backward(&w, &[]);
            for &k in &self.path[l] {
                entries.push(((k, l), tau[k]));
            }
        }
        self.contract_matrix(&entries)
    }

    /// Upper triangle of `H` as `((k, l), node)`, `k ≤ l`, by composite inertias in the world
    /// frame (the composite-rigid-body form of `Σ_i G_iᵀ M_i G_i`):
    ///
    /// ```text
    /// body i about the world origin:  m_i,  h_i = m_i c_i,  Ī_i = R_i I_i R_iᵀ + m_i (|c_i|² 1 − c_i c_iᵀ)
    /// composite of the subtree of l:  (m, h, Ī)_l = Σ over the bodies distal to l (backward sum)
    /// joint motion (world, at the origin): S_l = [v_l; ω_l] = [p_l × z_l; z_l] (revolute), [z_l; 0] (prismatic)
    /// F_l = [m v − h × ω; Ī ω + h × v],   H_kl = S_kᵀ F_l for k on the path of l
    /// ```
    // Symmetric 3 × 3 blocks read best with explicit indices.
    #[allow(clippy::needless_range_loop)]
    #[cfg(test)]
    pub fn mass_matrix_upper_world(&mut self) -> Vec<((usize, usize), NodeId)> {
        let n = self.bodies.len();
        let zero = self.g.zero();
        // Per body: mass, first moment, rotational inertia about the world origin (symmetric).
        let mut mass: Vec<NodeId> = Vec::with_capacity(n);
        let mut first: Vec<V3> = Vec::with_capacity(n);
        let mut inertia: Vec<M3> = Vec::with_capacity(n);
        for i in 0..n {
            let b = self.bodies[i].clone();
            let ri = self.mat_mul(&b.rot, &b.inertia);
            let mut iw = [[zero; 3]; 3];
            for r in 0..3 {
                for c in r..3 {
                    let terms: Vec<NodeId> =
                        (0..3).map(|k| self.g.mul(ri[r][k], b.rot[c][k])).collect();
                    iw[r][c] = self.g.sum(&terms);
                }
            }
            let (_, iw) = self.shift_inertia(b.mass, &[zero; 3], &iw, &b.cog);
            let c = b.cog;
            mass.push(b.mass);
            first.push(self.scale(b.mass, &c));
            inertia.push(iw);
        }
        for i in (0..n).rev() {
            if let Some(p) = self.parent[i] {
                mass[p] = self.g.add(mass[p], mass[i]);
                first[p] = self.vadd(&first[p], &first[i]);
                for r in 0..3 {
                    for c in r..3 {
                        inertia[p][r][c] = self.g.add(inertia[p][r][c], inertia[i][r][c]);
                        inertia[p][c][r] = inertia[p][r][c];
                    }
                }
            }
        }
        // Joint motions at the world origin, per slot (six for a floating base: its base-frame
        // axes `R e_k`, sliding, then turning about the base origin).
        let mut motion: Vec<Vec<(usize, (V3, V3))>> = Vec::with_capacity(n);
        for k in 0..n {
            let z = self.bodies[k].axis;
            let p = self.bodies[k].pos;
            let s = self.slot(k);
            motion.push(match self.kind[k] {
                JointKind::Revolute => vec![(s, (self.cross(&p, &z), z))],
                JointKind::Prismatic => vec![(s, (z, [zero; 3]))],
                JointKind::Spherical => {
                    let rot = self.bodies[k].rot;
                    (0..3)
                        .map(|c| {
                            let e = [rot[0][c], rot[1][c], rot[2][c]];
                            (s + c, (self.cross(&p, &e), e))
                        })
                        .collect()
                }
                JointKind::Free => {
                    let rot = self.bodies[k].rot;
                    let axes: Vec<V3> = (0..3).map(|c| [rot[0][c], rot[1][c], rot[2][c]]).collect();
                    let mut m: Vec<(usize, (V3, V3))> =
                        (0..3).map(|c| (s + c, (axes[c], [zero; 3]))).collect();
                    for (c, e) in axes.iter().enumerate() {
                        m.push((s + 3 + c, (self.cross(&p, e), *e)));
                    }
                    m
                }
            });
        }
        let mut entries = Vec::new();
        for l in 0..n {
            for (sl, (v, w)) in motion[l].clone() {
                let h = first[l];
                let mv = self.scale(mass[l], &v);
                let hw = self.cross(&h, &w);
                let f = self.vsub(&mv, &hw);
                let iw = self.mat_vec(&inertia[l], &w);
                let hv = self.cross(&h, &v);
                let nm = self.vadd(&iw, &hv);
                for &k in &self.path[l].clone() {
                    for (sk, (vk, wk)) in motion[k].clone() {
                        if sk > sl {
                            continue;
                        }
                        let a = self.dot(&vk, &f);
                        let b = self.dot(&wk, &nm);
                        entries.push(((sk, sl), self.g.add(a, b)));
                    }
                }
            }
        }
        self.contract_matrix(&entries)
    }

    /// Upper triangle of `H` as `((k, l), node)`, `k ≤ l`, sorted, per coordinate: composite
    /// inertias in link frames ([`super::link_frame`]).
    pub fn mass_matrix_upper(&mut self) -> Vec<((usize, usize), NodeId)> {
        let body = self.mass_matrix_local();
        self.contract_matrix(&body)
    }

    /// `Kᵀ H_body K` for the slot-level upper triangle `((a, b), node)` ([`Self::slot`]), `a`
    /// on the path of `b`: coordinate-level upper triangle, sorted, without structural zeros. A body-level
    /// off-diagonal entry counts twice when both bodies are driven by one coordinate (mimic).
    fn contract_matrix(
        &mut self,
        body: &[((usize, usize), NodeId)],
    ) -> Vec<((usize, usize), NodeId)> {
        let mut acc: std::collections::BTreeMap<(usize, usize), NodeId> = Default::default();
        for &((a, b), e) in body {
            let ((ca, ka), (cb, kb)) = (self.slot_coordinate(a), self.slot_coordinate(b));
            let mut k = ka * kb;
            if a != b && ca == cb {
                k *= 2.0;
            }
            let t = self.g.scale(k, e);
            let key = (ca.min(cb), ca.max(cb));
            let zero = self.g.zero();
            let prev = *acc.get(&key).unwrap_or(&zero);
            acc.insert(key, self.g.add(prev, t));
        }
        acc.into_iter().collect()
    }

    /// `T = ½ Σ_i (m_i |v_ci|² + ω_iᵀ I_w ω_i)` with velocities by the same recursion.
    pub fn kinetic_energy(&mut self) -> NodeId {
        let mut terms = Vec::new();
        for (i, (vc, w)) in self.body_velocities().into_iter().enumerate() {
            let b = self.bodies[i].clone();
            let v2 = self.dot(&vc, &vc);
            terms.push(self.g.mul(b.mass, v2));
            let local = self.mat_tr_vec(&b.rot, &w);
            let il = self.mat_vec(&b.inertia, &local);
            terms.push(self.dot(&local, &il));
        }
        let s = self.g.sum(&terms);
        self.g.scale(0.5, s)
    }

    /// Per body, world frame: the COG velocity `v_ci` and the angular velocity `ω_i`, by the
    /// parent-first recursion `v_i = v_p + ω_p × r_i (+ z_i θ̇_i)`, `ω_i = ω_p (+ z_i θ̇_i)`,
    /// `v_ci = v_i + ω_i × ρ_i` (a floating base starts at `R v_b`, `R ω_b`).
    pub fn body_velocities(&mut self) -> Vec<(V3, V3)> {
        let zero = self.g.zero();
        let n = self.bodies.len();
        let mut omega: Vec<V3> = Vec::with_capacity(n);
        let mut vel: Vec<V3> = Vec::with_capacity(n);
        let mut out = Vec::with_capacity(n);
        for i in 0..n {
            let (w_p, v_p) = match self.parent[i] {
                None => ([zero; 3], [zero; 3]),
                Some(p) => (omega[p], vel[p]),
            };
            let b = self.bodies[i].clone();
            let zqd = self.scale(self.joint_qd[i], &b.axis);
            let wr = self.cross(&w_p, &b.offset);
            let mut v = self.vadd(&v_p, &wr);
            let w = match self.kind[i] {
                JointKind::Free => {
                    let base = self.base.clone().expect("a free joint makes a base");
                    v = self.mat_vec(&base.rot, &base.lin);
                    self.mat_vec(&base.rot, &base.ang)
                }
                JointKind::Revolute => self.vadd(&w_p, &zqd),
                JointKind::Spherical => {
                    let sp = self.sph[i].clone().expect("a spherical joint's symbols");
                    let rw = self.mat_vec(&b.rot, &sp.w);
                    self.vadd(&w_p, &rw)
                }
                JointKind::Prismatic => {
                    v = self.vadd(&v, &zqd);
                    w_p
                }
            };
            let wrho = self.cross(&w, &b.rho);
            let vc = self.vadd(&v, &wrho);
            out.push((vc, w));
            omega.push(w);
            vel.push(v);
        }
        out
    }

    /// The centroidal momentum `h_g = [Σ m_i v_ci; Σ (m_i c_i × v_ci + R_i I_i R_iᵀ ω_i) − c × P]`
    /// (world axes, angular part about the centre of mass `com`), from the body velocities.
    pub fn centroidal_momentum(&mut self, com: &V3) -> [NodeId; 6] {
        let zero = self.g.zero();
        let (mut lin, mut ang) = ([zero; 3], [zero; 3]);
        for (i, (vc, w)) in self.body_velocities().into_iter().enumerate() {
            let b = self.bodies[i].clone();
            let p = self.scale(b.mass, &vc);
            lin = self.vadd(&lin, &p);
            let cp = self.cross(&b.cog, &p);
            let local = self.mat_tr_vec(&b.rot, &w);
            let il = self.mat_vec(&b.inertia, &local);
            let iw = self.mat_vec(&b.rot, &il);
            let a = self.vadd(&cp, &iw);
            ang = self.vadd(&ang, &a);
        }
        let cl = self.cross(com, &lin);
        let ang = self.vsub(&ang, &cl);
        [lin[0], lin[1], lin[2], ang[0], ang[1], ang[2]]
    }

    /// The velocity symbols in `v` order: the base's `[v; ω]` (floating), `θ̇` and the
    /// spherical joints' `ω` ([`Mechanism::layout`]).
    pub fn velocity_symbols(&self) -> Vec<NodeId> {
        let mut v: Vec<NodeId> = Vec::new();
        for &(dof, _, _) in &self.layout {
            match dof {
                Dof::Free => {
                    let b = self.base.as_ref().expect("a free joint makes a base");
                    v.extend(b.lin.iter().chain(&b.ang));
                }
                Dof::Scalar(c) => v.push(self.coords[c].qd),
                Dof::Spherical(b) => v.extend(self.sph[b].as_ref().expect("symbols").w),
            }
        }
        v
    }

    /// The configuration's tangent directions, one per velocity coordinate (Pinocchio's: the
    /// derivative along `q ⊕ δ e_k`): a floating base's translation `δp_k` (base frame) moves
    /// the position by `R e_k`; its rotation `δθ_k` (base frame) moves the quaternion
    /// `u = (x, y, z, w)` by `½ u ⊗ (e_k, 0) = ½ (w e_k + (x, y, z) × e_k, −(x, y, z)·e_k)`;
    /// a spherical joint's quaternion moves the same way; a joint is its own coordinate.
    pub fn tangent_directions(&mut self) -> Vec<crate::derivatives::Direction> {
        let mut dirs = Vec::new();
        let one = self.g.one();
        for (dof, _, _) in self.layout.clone() {
            match dof {
                Dof::Free => {
                    let b = self.base.clone().expect("a free joint makes a base");
                    for k in 0..3 {
                        dirs.push((0..3).map(|m| (b.pos[m], b.rot[m][k])).collect());
                    }
                    dirs.extend(quaternion_directions(&mut self.g, b.quat));
                }
                Dof::Scalar(c) => dirs.push(vec![(self.coords[c].q, one)]),
                Dof::Spherical(b) => {
                    let quat = self.sph[b].as_ref().expect("symbols").quat;
                    dirs.extend(quaternion_directions(&mut self.g, quat));
                }
            }
        }
        dirs
    }

    /// Centre of mass `c = Σ m_i c_i / m` (world), its Jacobian columns `Σ m_i G_i,lin / m`,
    /// and the centroidal momentum matrix `A_g` (columns, linear rows then angular rows about
    /// `c`, world axes): `A_g[:, k] = [Σ m_i G_i,lin; Σ m_i (c_i − c) × G_i,lin + R_i I_i R_iᵀ
    /// G_i,ang]`, so that `h_g = A_g v`.
    pub fn centroidal(&mut self) -> (V3, Vec<V3>, Vec<[NodeId; 6]>) {
        let nb = self.bodies.len();
        let nv = self.nv();
        let zero = self.g.zero();
        let masses: Vec<NodeId> = self.bodies.iter().map(|b| b.mass).collect();
        let total = self.g.sum(&masses);
        let mut first = [zero; 3];
        for i in 0..nb {
            let b = self.bodies[i].clone();
            let mc = self.scale(b.mass, &b.cog);
            first = self.vadd(&first, &mc);
        }
        let com = first.map(|x| self.g.div(x, total));
        let mut lin = vec![[zero; 3]; nv];
        let mut ang = vec![[zero; 3]; nv];
        for i in 0..nb {
            let b = self.bodies[i].clone();
            let cols = self.cog_jacobian(i);
            let r = self.vsub(&b.cog, &com);
            for (k, col) in cols.iter().enumerate() {
                if col.iter().all(|&x| self.g.is_zero(x)) {
                    continue;
                }
                let v = [col[0], col[1], col[2]];
                let w = [col[3], col[4], col[5]];
                let mv = self.scale(b.mass, &v);
                lin[k] = self.vadd(&lin[k], &mv);
                let rm = self.cross(&r, &mv);
                let local = self.mat_tr_vec(&b.rot, &w);
                let il = self.mat_vec(&b.inertia, &local);
                let iw = self.mat_vec(&b.rot, &il);
                let a = self.vadd(&rm, &iw);
                ang[k] = self.vadd(&ang[k], &a);
            }
        }
        let jcom = lin
            .iter()
            .map(|c| c.map(|x| self.g.div(x, total)))
            .collect();
        let ag = (0..nv)
            .map(|k| {
                let (l, a) = (lin[k], ang[k]);
                [l[0], l[1], l[2], a[0], a[1], a[2]]
            })
            .collect();
        (com, jcom, ag)
    }

    /// `V = −Σ_i m_i g · c_i`.
    pub fn potential_energy(&mut self) -> NodeId {
        let mut terms = Vec::new();
        for i in 0..self.bodies.len() {
            let gc = self.dot(&self.gravity.clone(), &self.bodies[i].cog.clone());
            terms.push(self.g.mul(self.bodies[i].mass, gc));
        }
        let s = self.g.sum(&terms);
        self.g.neg(s)
    }

    /// World origin and rotation of a frame placed on body `b` (or the ground).
    pub fn frame_pose(&mut self, body: Option<usize>, pl: &Placement) -> (V3, M3) {
        let xyz = self.const_vec(&pl.xyz);
        let rot = self.const_mat(&pl.rot);
        match body {
            None => (xyz, rot),
            Some(b) => {
                let br = self.bodies[b].rot;
                let bp = self.bodies[b].pos;
                let r = self.mat_vec(&br, &xyz);
                (self.vadd(&bp, &r), self.mat_mul(&br, &rot))
            }
        }
    }

    /// `p_f − p_b` of a frame on body `b`: `R_b·xyz`.
    pub fn frame_offset(&mut self, b: usize, pl: &Placement) -> V3 {
        let xyz = self.const_vec(&pl.xyz);
        let br = self.bodies[b].rot;
        self.mat_vec(&br, &xyz)
    }

    /// `J` (6 × N, row-major by column list) and `J̇ θ̇` of a frame's origin.
    pub fn frame_jacobian(&mut self, body: Option<usize>, pl: &Placement) -> Vec<[NodeId; 6]> {
        let n = self.nv();
        match body {
            None => vec![[self.g.zero(); 6]; n],
            Some(b) => {
                let local = self.frame_offset(b, pl);
                self.point_jacobian(b, local)
            }
        }
    }

    /// `J̇ θ̇ = [a_b + β_b × r + ω_b × (ω_b × r); β_b]` from the recursion with `θ̈ = 0`, no
    /// gravity.
    pub fn frame_bias(&mut self, body: Option<usize>, pl: &Placement, mo: &Motion) -> [NodeId; 6] {
        let zero = self.g.zero();
        let Some(b) = body else {
            return [zero; 6];
        };
        let r = self.frame_offset(b, pl);
        let t1 = self.cross(&mo.omega_dot[b], &r);
        let wr = self.cross(&mo.omega[b], &r);
        let t2 = self.cross(&mo.omega[b], &wr);
        let a = self.vadd(&mo.acc[b], &t1);
        let a = self.vadd(&a, &t2);
        let wd = mo.omega_dot[b];
        [a[0], a[1], a[2], wd[0], wd[1], wd[2]]
    }
}

/// Loop-closure rows of a spatial closed mechanism: `Φ(θ)`, `Φ_θ` and `(d/dt Φ_θ) θ̇`.
pub struct LoopSym {
    /// `(label, Φ_r)` per row.
    pub rows: Vec<(String, NodeId)>,
    /// `Φ_θ`, row-major.
    pub jac: Vec<Vec<NodeId>>,
    pub bias: Vec<NodeId>,
    /// Orientation checks `(row, a)`: `a > 0` at a correct assembly of the loop whose first kept
    /// row is `rows[row]`. The twist rows of a prismatic or fixed loop also vanish with the
    /// child's joint frame rotated by half a turn: `a` is each `e_k·c_k` of the two joint
    /// frames, −1 (or 0) there. Checks that are constant in `θ` are dropped.
    pub alignment: Vec<(usize, NodeId)>,
    /// What the rank test found ([`crate::rank::assembled_rank`]): its `dropped` rows index
    /// `all_labels`, the rows before it dropped them.
    pub rank: crate::rank::Rank,
    pub all_labels: Vec<String>,
    /// The dropped rows' `Φ_r`, for the run-time check that a solve stayed on their branch.
    pub dropped_rows: Vec<NodeId>,
}

/// Two unit vectors perpendicular to the unit vector `a` (and to each other).
pub fn perpendiculars(a: [f64; 3]) -> [[f64; 3]; 2] {
    // Cross with the coordinate axis least aligned with `a`: exact for coordinate axes.
    let k = (0..3)
        .min_by(|&i, &j| a[i].abs().total_cmp(&a[j].abs()))
        .expect("three entries");
    let mut e = [0.0; 3];
    e[k] = 1.0;
    let cross = |u: [f64; 3], v: [f64; 3]| {
        [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ]
    };
    let b1 = cross(a, e);
    let norm = (b1[0] * b1[0] + b1[1] * b1[1] + b1[2] * b1[2]).sqrt();
    let b1 = b1.map(|x| x / norm);
    [b1, cross(a, b1)]
}

impl Symbolic {
    /// Residual rows of the loop-closing joints, parent minus child (so that a multiplier is
    /// what the child exerts on the parent):
    ///
    /// - gaps `e·d`, `d = p_a − p_b` the joint point on the parent, `p_P + R_P·xyz`, minus the
    ///   one on the child, `p_C + R_C·child_xyz`, along directions `e` fixed in the parent's
    ///   joint frame: its three axes (revolute, spherical, fixed) or the two across a prismatic
    ///   axis;
    /// - orientation rows `(R_P e) · (R_C u)`: revolute, the child's axis `u_c` (child frame)
    ///   along two directions perpendicular to the joint axis (zero when the axes are
    ///   parallel); prismatic and fixed, the twists `e_y·c_z`, `e_z·c_x`, `e_x·c_y` of the two
    ///   joint frames.
    ///
    /// `Φ_θ` and `(d/dt Φ_θ) θ̇` by the structured rules of the tree (never by differentiating
    /// the expanded rows): the point rows from the two points' geometric Jacobians and their
    /// `J̇ θ̇` by the velocity recursion ([`Self::frame_jacobian`], [`Self::frame_bias`]) and
    /// `ė = ω_P × e`; the orientation rows from `d/dt (e·u) = (u × e)·(ω_C − ω_P)` (see the
    /// body). The unit tests check
    /// both against scalar differentiation of the rows. Rows that vanish identically (evaluated at several
    /// configurations, with their gradients) are dropped: in a planar arrangement of parallel
    /// axes the out-of-plane rows constrain nothing.
    pub fn loops(&mut self, loops: &[super::model::Loop], param_defaults: &[f64]) -> LoopSym {
        let n = self.coords.len();
        let zero = self.g.zero();
        let mo = self.motion(true, false, false);
        // (label, Φ_r, Φ_θ row, (d/dt Φ_θ) θ̇).
        let mut rows: Vec<(String, NodeId, Vec<NodeId>, NodeId)> = Vec::new();
        // (loop name, alignment) of the orientation checks.
        let mut alignment: Vec<(String, NodeId)> = Vec::new();
        for lp in loops {
            let child_pl = Placement {
                rot: Placement::IDENTITY.rot,
                xyz: lp.child_point,
            };
            let (pa, rp) = self.frame_pose(lp.parent, &lp.parent_placement);
            let (pb, rc) = self.frame_pose(lp.child, &child_pl);
            // Point Jacobians `[v; ω]` per coordinate and `J̇ θ̇` of both joint points.
            let ja = self.frame_jacobian(lp.parent, &lp.parent_placement);
            let jb = self.frame_jacobian(lp.child, &child_pl);
            let ba = self.frame_bias(lp.parent, &lp.parent_placement, &mo);
            let bb = self.frame_bias(lp.child, &child_pl, &mo);
            let (w_p, wd_p) = lp
                .parent
                .map_or(([zero; 3], [zero; 3]), |p| (mo.omega[p], mo.omega_dot[p]));
            // The gap `d = p_P − p_C` in the parent's joint frame (axes `e_r`, the columns of
            // `rp`), so that a row that only a moving frame makes redundant (the out-of-plane
            // gap of a planar loop carried by a turntable) vanishes identically and is dropped.
            // With `ė = ω_P × e`:
            //   Φ_r = e·d,   ∂Φ_r/∂θ_k = (ω_P,k × e)·d + e·(v_P,k − v_C,k),
            //   (d/dt Φ_θ) θ̇ = (ω̇_P × e + ω_P × (ω_P × e))·d + 2 (ω_P × e)·ḋ + e·(J̇_P − J̇_C) θ̇
            // (`ω̇_P` at θ̈ = 0, `ḋ = Σ_k (v_P,k − v_C,k) θ̇_k`).
            let d = self.vsub(&pa, &pb);
            let dv: Vec<V3> = (0..n)
                .map(|k| {
                    let (a, b) = (
                        [ja[k][0], ja[k][1], ja[k][2]],
                        [jb[k][0], jb[k][1], jb[k][2]],
                    );
                    self.vsub(&a, &b)
                })
                .collect();
            let mut d_dot = [zero; 3];
            for (k, v) in dv.iter().enumerate() {
                let qd = self.coords[k].qd;
                for r in 0..3 {
                    let t = self.g.mul(v[r], qd);
                    d_dot[r] = self.g.add(d_dot[r], t);
                }
            }
            let d_bias = [0, 1, 2].map(|r| self.g.sub(ba[r], bb[r]));
            use super::model::LoopKind;
            const AXES: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
            // Gap directions in the joint frame: all three, or across a prismatic axis.
            let gaps: Vec<(String, [f64; 3])> = match lp.kind {
                LoopKind::Prismatic => perpendiculars(lp.axis)
                    .iter()
                    .enumerate()
                    .map(|(k, e)| (format!("gap across the axis {}", k + 1), *e))
                    .collect(),
                _ => ["x", "y", "z"]
                    .iter()
                    .zip(AXES)
                    .map(|(a, e)| (format!("{a} gap"), e))
                    .collect(),
            };
            for (what, e_local) in gaps {
                let e_local = self.const_vec(&e_local);
                let e = self.mat_vec(&rp, &e_local);
                let row = self.dot(&e, &d);
                let jac = (0..n)
                    .map(|k| {
                        let wk = [ja[k][3], ja[k][4], ja[k][5]];
                        let we = self.cross(&wk, &e);
                        let turn = self.dot(&we, &d);
                        let slide = self.dot(&e, &dv[k]);
                        self.g.add(turn, slide)
                    })
                    .collect();
                let we = self.cross(&w_p, &e);
                let wde = self.cross(&wd_p, &e);
                let wwe = self.cross(&w_p, &we);
                let second = self.vadd(&wde, &wwe);
                let b1 = self.dot(&second, &d);
                let b2 = self.dot(&we, &d_dot);
                let b2 = self.g.add(b2, b2);
                let b3 = self.dot(&e, &d_bias);
                let bias = self.g.add(b1, b2);
                let bias = self.g.add(bias, b3);
                rows.push((format!("{}: {what}", lp.name), row, jac, bias));
            }
            // Orientation rows `(R_P e)·(R_C u)`, `e` fixed in the parent's joint frame, `u` in
            // the child body frame: revolute, the child's axis has no component across the
            // parent's (two rows); prismatic and fixed, the joint frames keep their relative
            // rotation, `e_y·c_z`, `e_z·c_x`, `e_x·c_y` (`c_k` the child joint frame's axes; the
            // rotation about x, y, z to first order).
            let pairs: Vec<(String, [f64; 3], [f64; 3])> = match lp.kind {
                LoopKind::Spherical => Vec::new(),
                LoopKind::Revolute => perpendiculars(lp.axis)
                    .iter()
                    .enumerate()
                    .map(|(k, e)| (format!("axis tilt {}", k + 1), *e, lp.child_axis))
                    .collect(),
                LoopKind::Prismatic | LoopKind::Fixed => {
                    let c = |k: usize| [0, 1, 2].map(|i| lp.child_rot[i][k]);
                    vec![
                        ("twist about x".to_string(), AXES[1], c(2)),
                        ("twist about y".to_string(), AXES[2], c(0)),
                        ("twist about z".to_string(), AXES[0], c(1)),
                    ]
                }
            };
            // A revolute closure's axis sign is not part of its definition (the rows accept the
            // child's axis either way, and `child_axis` may be declared reversed): no check. A
            // slide's or weld's frames are defined whole by `child_rpy`: each axis pair must agree.
            let checks: Vec<([f64; 3], [f64; 3])> = match lp.kind {
                LoopKind::Spherical | LoopKind::Revolute => Vec::new(),
                LoopKind::Prismatic | LoopKind::Fixed => (0..3)
                    .map(|k| (AXES[k], [0, 1, 2].map(|i| lp.child_rot[i][k])))
                    .collect(),
            };
            for (e, u) in checks {
                let e_local = self.const_vec(&e);
                let u_local = self.const_vec(&u);
                let ew = self.mat_vec(&rp, &e_local);
                let uw = self.mat_vec(&rc, &u_local);
                alignment.push((lp.name.clone(), self.dot(&ew, &uw)));
            }
            if !pairs.is_empty() {
                // `rp` is the joint frame's world rotation. With `ė = ω_P × e`, `u̇ = ω_C × u`:
                //   d/dt (e·u) = (u × e)·(ω_C − ω_P)
                //   (d/dt Φ_θ) θ̇ = ((ω_C × u) × e + u × (ω_P × e))·(ω_C − ω_P) + (u × e)·(ω̇_C − ω̇_P)|θ̈=0
                let (w_c, wd_c) = lp
                    .child
                    .map_or(([zero; 3], [zero; 3]), |c| (mo.omega[c], mo.omega_dot[c]));
                let dw = self.vsub(&w_c, &w_p);
                let dwd = self.vsub(&wd_c, &wd_p);
                for (what, e, u) in pairs {
                    let uc_local = self.const_vec(&u);
                    let uc = self.mat_vec(&rc, &uc_local);
                    let wu = self.cross(&w_c, &uc);
                    let e_local = self.const_vec(&e);
                    let ew = self.mat_vec(&rp, &e_local);
                    let row = self.dot(&ew, &uc);
                    let ue = self.cross(&uc, &ew);
                    let jac = (0..n)
                        .map(|c| {
                            let wa = [ja[c][3], ja[c][4], ja[c][5]];
                            let wb = [jb[c][3], jb[c][4], jb[c][5]];
                            let d = self.vsub(&wb, &wa);
                            self.dot(&ue, &d)
                        })
                        .collect();
                    let wue = self.cross(&wu, &ew);
                    let we = self.cross(&w_p, &ew);
                    let uwe = self.cross(&uc, &we);
                    let rate = self.vadd(&wue, &uwe);
                    let b1 = self.dot(&rate, &dw);
                    let b2 = self.dot(&ue, &dwd);
                    let bias = self.g.add(b1, b2);
                    rows.push((format!("{}: {what}", lp.name), row, jac, bias));
                }
            }
        }
        // Drop identically vanishing rows (in the joint frames, rows that a moving frame makes
        // redundant vanish identically too).
        let mut samples: Vec<Vec<(NodeId, f64)>> = Vec::new();
        let mut seed: u64 = 0x9E37_79B9_7F4A_7C15;
        for _ in 0..3 {
            let mut v = Vec::new();
            for c in &self.coords {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let x = ((seed >> 11) as f64 / (1u64 << 53) as f64) * 4.0 - 2.0;
                v.push((c.q, x));
            }
            v.extend(
                self.params
                    .iter()
                    .copied()
                    .zip(param_defaults.iter().copied()),
            );
            samples.push(v);
        }
        let mut out = LoopSym {
            rows: Vec::new(),
            jac: Vec::new(),
            bias: Vec::new(),
            alignment: Vec::new(),
            rank: crate::rank::Rank::default(),
            all_labels: Vec::new(),
            dropped_rows: Vec::new(),
        };
        // Relative to the mechanism's scale: the largest row value or Jacobian entry at each
        // sample (rounding in an identically vanishing row grows with the lengths involved).
        let scales: Vec<f64> = samples
            .iter()
            .map(|v| {
                rows.iter()
                    .flat_map(|(_, r, jac, _)| std::iter::once(*r).chain(jac.iter().copied()))
                    .map(|e| self.g.eval(e, v).abs())
                    .fold(1.0f64, f64::max)
            })
            .collect();
        for (label, r, jac, bias) in rows {
            let vanishes = self.g.is_zero(r)
                || samples.iter().zip(&scales).all(|(v, &scale)| {
                    std::iter::once(r)
                        .chain(jac.iter().copied())
                        .all(|e| self.g.eval(e, v).abs() < 1e-12 * scale)
                });
            if vanishes {
                continue;
            }
            out.rows.push((label, r));
            out.jac.push(jac);
            out.bias.push(bias);
        }
        // Rows that depend on the others wherever the loops close (over-constrained linkages).
        let coords: Vec<NodeId> = self.coords.iter().map(|c| c.q).collect();
        let fixed: Vec<(NodeId, f64)> = (self.params.iter().copied())
            .zip(param_defaults.iter().copied())
            .collect();
        let rows: Vec<NodeId> = out.rows.iter().map(|r| r.1).collect();
        // A slide or weld closed turned over is no assembly: its alignments must be positive.
        let valid: Vec<NodeId> = alignment.iter().map(|a| a.1).collect();
        let rank = crate::rank::assembled_rank(&self.g, &rows, &out.jac, &valid, &coords, &fixed);
        out.all_labels = out.rows.iter().map(|r| r.0.clone()).collect();
        for &r in rank.dropped.iter().rev() {
            out.dropped_rows.insert(0, out.rows.remove(r).1);
            out.jac.remove(r);
            out.bias.remove(r);
        }
        out.rank = rank;
        for (name, a) in alignment {
            let values: Vec<f64> = samples.iter().map(|v| self.g.eval(a, v)).collect();
            if values.iter().all(|x| (x - values[0]).abs() < 1e-12) {
                continue;
            }
            let prefix = format!("{name}: ");
            if let Some(row) = out.rows.iter().position(|(l, _)| l.starts_with(&prefix)) {
                out.alignment.push((row, a));
            }
        }
        out
    }
}

pub fn transpose(a: &M3) -> M3 {
    [0, 1, 2].map(|i| [0, 1, 2].map(|j| a[j][i]))
}
