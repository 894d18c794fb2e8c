//! The spatial tree as written (DSL or URDF) and the resolved mechanism after locking joints
//! and merging fixed joints. Plain data: no `syn` types, only spans for error reporting.
//!
//! Placements (`xyz`, `rpy`, axes) are numbers, so that rotations are known at compile time
//! and multiples of π/2 become exact 0/±1. Masses, inertias and COG positions, and gravity,
//! are [`Value`]s: literals fold, runtime parameters stay symbols.

use proc_macro2::Span;

/// A scalar of the definition: the value language both front ends share
/// ([`crate::value::Scalar`]; no joint coordinates here).
pub type Value = crate::value::Scalar;

/// A runtime parameter: a public field of the generated struct (the same in both languages).
pub use crate::model::Param;

/// Mass properties of one link, in the link frame.
#[derive(Clone, Debug)]
pub struct Inertial {
    pub mass: Value,
    /// COG position in the link frame.
    pub com: [Value; 3],
    /// Inertia tensor about the COG, link-frame axes (symmetric).
    pub inertia: [[Value; 3]; 3],
}

/// Where a definition item came from, for error messages.
#[derive(Clone, Debug)]
pub struct Origin {
    pub span: Span,
    /// URDF line, when the item came from a file.
    pub line: Option<usize>,
}

#[derive(Clone, Debug)]
pub struct RawLink {
    pub name: String,
    /// `None`: a massless frame (allowed only where something else gives the body mass).
    pub inertial: Option<Inertial>,
    pub origin: Origin,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    Revolute,
    Prismatic,
    /// A free-flyer: the floating base's six degrees of freedom (position and unit quaternion
    /// in `q`, body-frame twist in `v`). Only between the ground and the one root body.
    Free,
    /// A ball joint (Pinocchio's `JointModelSpherical`): a unit quaternion `[qx, qy, qz, qw]`
    /// in `q` (child frame in the joint frame), the child's angular velocity relative to the
    /// parent, in the child frame, in `v`. Not lockable, never a mimic joint.
    Spherical,
}

/// What one joint contributes to `q` and `v`, in order ([`Mechanism::layout`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dof {
    /// The free-flyer of body 0: 7 entries of `q`, 6 of `v`.
    Free,
    /// Scalar coordinate `c` (`Mechanism::coordinates[c]`): 1 and 1.
    Scalar(usize),
    /// The spherical joint of body `b`: 4 and 3.
    Spherical(usize),
}

impl Dof {
    /// Entries in `q` and in `v`.
    pub fn sizes(self) -> (usize, usize) {
        match self {
            Dof::Free => (7, 6),
            Dof::Scalar(_) => (1, 1),
            Dof::Spherical(_) => (4, 3),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RawKind {
    Moving(JointKind),
    Fixed,
}

/// A joint as written: the child frame is `T(xyz)·R(rpy)·R(axis, θ)` (revolute) or
/// `T(xyz)·R(rpy)·T(θ·axis)` (prismatic) in the parent frame (URDF convention).
#[derive(Clone, Debug)]
pub struct RawJoint {
    pub name: String,
    pub kind: RawKind,
    /// Parent link, `None` for the ground.
    pub parent: Option<usize>,
    pub child: usize,
    pub placement: Placement,
    /// Unit axis in the joint frame.
    pub axis: [f64; 3],
}

/// A named frame requested on a link (its own frame, or at an offset).
#[derive(Clone, Debug)]
pub struct RawFrame {
    pub name: String,
    pub link: usize,
    pub placement: Placement,
}

/// The tree as written, after names were resolved.
#[derive(Clone, Debug)]
pub struct Tree {
    pub links: Vec<RawLink>,
    pub joints: Vec<RawJoint>,
    pub frames: Vec<RawFrame>,
}

/// A rigid placement with numeric entries: `x_parent = rot · x_child + xyz`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Placement {
    pub rot: [[f64; 3]; 3],
    pub xyz: [f64; 3],
}

/// Sine and cosine, exact for multiples of π/2 (within 1e-12 rad): exact zeros and ones keep
/// the generated code short.
pub fn sin_cos_exact(a: f64) -> (f64, f64) {
    let k = a / std::f64::consts::FRAC_PI_2;
    let r = k.round();
    if (k - r).abs() * std::f64::consts::FRAC_PI_2 < 1e-12 {
        match (r as i64).rem_euclid(4) {
            0 => (0.0, 1.0),
            1 => (1.0, 0.0),
            2 => (0.0, -1.0),
            _ => (-1.0, 0.0),
        }
    } else {
        a.sin_cos()
    }
}

fn matmul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut out = [[0.0; 3]; 3];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, e) in row.iter_mut().enumerate() {
            *e = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    out
}

fn matvec(a: &[[f64; 3]; 3], v: &[f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| (0..3).map(|k| a[i][k] * v[k]).sum())
}

impl Placement {
    pub const IDENTITY: Placement = Placement {
        rot: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        xyz: [0.0; 3],
    };

    /// URDF `<origin xyz rpy>`: `R = Rz(yaw)·Ry(pitch)·Rx(roll)`.
    pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Placement {
        let (sr, cr) = sin_cos_exact(rpy[0]);
        let (sp, cp) = sin_cos_exact(rpy[1]);
        let (sy, cy) = sin_cos_exact(rpy[2]);
        let rz = [[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]];
        let ry = [[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]];
        let rx = [[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]];
        Placement {
            rot: matmul(&matmul(&rz, &ry), &rx),
            xyz,
        }
    }

    /// `self ∘ other`: `other` expressed in `self`'s parent.
    pub fn then(&self, other: &Placement) -> Placement {
        let p = matvec(&self.rot, &other.xyz);
        Placement {
            rot: matmul(&self.rot, &other.rot),
            xyz: [0, 1, 2].map(|i| self.xyz[i] + p[i]),
        }
    }

    /// The placement of a joint locked at `value`: rotation about / translation along `axis`.
    pub fn locked(kind: JointKind, axis: [f64; 3], value: f64) -> Placement {
        match kind {
            JointKind::Prismatic => Placement {
                rot: Placement::IDENTITY.rot,
                xyz: axis.map(|a| a * value),
            },
            // Never locked (the front ends give it no name to lock); its neutral pose.
            JointKind::Free | JointKind::Spherical => Placement::IDENTITY,
            JointKind::Revolute => {
                let (s, c) = sin_cos_exact(value);
                let [x, y, z] = axis;
                let t = 1.0 - c;
                Placement {
                    rot: [
                        [c + t * x * x, t * x * y - s * z, t * x * z + s * y],
                        [t * x * y + s * z, c + t * y * y, t * y * z - s * x],
                        [t * x * z - s * y, t * y * z + s * x, c + t * z * z],
                    ],
                    xyz: [0.0; 3],
                }
            }
        }
    }
}

/// One part of a body: a link's inertial, placed in the body frame.
#[derive(Clone, Debug)]
pub struct Part {
    pub inertial: Inertial,
    pub placement: Placement,
}

/// A moving rigid body after merging: the child link of a coordinate joint plus every link
/// fixed to it.
#[derive(Clone, Debug)]
pub struct Body {
    /// Name of the link the joint moves.
    pub name: String,
    pub parts: Vec<Part>,
}

/// The joint that moves body `k` (same index). Its value is `multiplier · θ_coordinate + offset`:
/// `1 · θ_c + 0` for a coordinate joint, the URDF `<mimic>` factors for a mimic joint.
#[derive(Clone, Debug)]
pub struct Joint {
    pub name: String,
    pub kind: JointKind,
    /// Index of the coordinate that drives it.
    pub coordinate: usize,
    pub multiplier: f64,
    pub offset: f64,
    /// Parent body, `None` for the ground.
    pub parent: Option<usize>,
    /// Joint frame in the parent body frame.
    pub placement: Placement,
    /// Unit axis in the joint frame.
    pub axis: [f64; 3],
}

/// A named frame on a body (or the ground).
#[derive(Clone, Debug)]
pub struct Frame {
    pub name: String,
    pub body: Option<usize>,
    pub placement: Placement,
}

/// The resolved spatial mechanism: bodies and joints parent-first, one joint per body, one
/// coordinate per joint except mimic joints.
#[derive(Clone, Debug)]
pub struct Mechanism {
    pub attrs: proc_macro2::TokenStream,
    /// `#[cogdyn(max_statements = N)]`: longest generated function before it is split.
    pub max_statements: usize,
    /// `#[cogdyn(derivatives = false)]`: no derivative, Coriolis or regressor methods.
    pub derivatives: bool,
    /// `#[cogdyn(inertial_parameters = runtime)]`: the inertial parameters are the field
    /// `inertial_parameters` (per body, `[m, m·cx, m·cy, m·cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]` in
    /// the body frame, inertia about the body origin), with the definition's values as defaults.
    pub runtime_inertia: bool,
    pub vis: proc_macro2::TokenStream,
    pub name: String,
    /// The struct name's token, where errors about the whole mechanism point.
    pub name_span: proc_macro2::Span,
    pub params: Vec<Param>,
    pub gravity: [Value; 3],
    pub bodies: Vec<Body>,
    pub joints: Vec<Joint>,
    pub frames: Vec<Frame>,
    /// Coordinate names (the coordinate joints, body order; mimic joints have none).
    pub coordinates: Vec<String>,
    /// Absolute path of the URDF file the mechanism was read from (for `include_bytes!`).
    pub source_file: Option<String>,
    /// Lines describing where the model came from (doc comment).
    pub provenance: Vec<String>,
    /// Loop-closing joints (empty: a tree).
    pub loops: Vec<Loop>,
    /// Per coordinate: whether it is actuated (used with loops only).
    pub active: Vec<bool>,
    /// The coordinates chosen as independent (`independent` flags, URDF `independent:`) and
    /// where each was named; empty: the first `DOF` actuated ones (loops only).
    pub independent: Vec<(usize, proc_macro2::Span)>,
}

impl Mechanism {
    /// Whether body 0 is a floating base (a free-flyer joint to the ground).
    pub fn floating(&self) -> bool {
        self.joints
            .first()
            .is_some_and(|j| j.kind == JointKind::Free)
    }

    /// Whether some joint is spherical.
    pub fn has_spherical(&self) -> bool {
        self.joints.iter().any(|j| j.kind == JointKind::Spherical)
    }

    /// Whether `q` differs from `v` in size (a free-flyer or a spherical joint): the type then
    /// implements `FloatingMechanism` instead of `Mechanism`.
    pub fn manifold(&self) -> bool {
        self.floating() || self.has_spherical()
    }

    /// The joints' entries of `q` and `v` in order, with their offsets `(dof, q, v)`: the
    /// free-flyer first, then, body by body, every coordinate joint (its coordinate, at the
    /// body of the joint that owns it; mimic joints add nothing) and every spherical joint.
    /// This is Pinocchio's order for a model whose joints are added in body order.
    pub fn layout(&self) -> Vec<(Dof, usize, usize)> {
        let mut out = Vec::new();
        let (mut q, mut v) = (0, 0);
        for (k, j) in self.joints.iter().enumerate() {
            let dof = match j.kind {
                JointKind::Free => Dof::Free,
                JointKind::Spherical => Dof::Spherical(k),
                _ if self.coordinates.get(j.coordinate) == Some(&j.name) => {
                    Dof::Scalar(j.coordinate)
                }
                _ => continue,
            };
            out.push((dof, q, v));
            let (nq, nv) = dof.sizes();
            q += nq;
            v += nv;
        }
        out
    }

    /// Velocity coordinates: the free-flyer's 6 (if any), 3 per spherical joint, one per
    /// coordinate joint.
    pub fn nv(&self) -> usize {
        self.layout().iter().map(|(d, _, _)| d.sizes().1).sum()
    }

    /// Configuration entries: the free-flyer's 7 (position, unit quaternion), 4 per spherical
    /// joint (unit quaternion), one per coordinate joint.
    pub fn nq(&self) -> usize {
        self.layout().iter().map(|(d, _, _)| d.sizes().0).sum()
    }
}

/// Bodies, joints (one per body), named frames, parent-first, and the coordinate names.
pub type Resolved = (Vec<Body>, Vec<Joint>, Vec<Frame>, Vec<String>);

/// Where every link ended up after merging: its body (`None`: the ground) and its placement in
/// that body's frame; `None` for links not reachable from the ground.
pub type LinkPlaces = Vec<Option<(Option<usize>, Placement)>>;

/// What a loop-closing joint constrains.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LoopKind {
    /// Coincident points (3 rows) and parallel axes (2 rows).
    Revolute,
    /// Coincident points (3 rows).
    Spherical,
    /// The child's point on the parent's axis line (2 rows) and the joint frames' relative
    /// rotation kept (3 rows).
    Prismatic,
    /// A weld: coincident points (3 rows) and the relative rotation kept (3 rows).
    Fixed,
}

impl LoopKind {
    /// The kind as written.
    pub fn word(self) -> &'static str {
        match self {
            LoopKind::Revolute => "revolute",
            LoopKind::Spherical => "spherical",
            LoopKind::Prismatic => "prismatic",
            LoopKind::Fixed => "fixed",
        }
    }
}

/// A loop-closing joint as written, between two links of the tree.
#[derive(Clone, Debug)]
pub struct RawLoop {
    pub name: String,
    pub kind: LoopKind,
    /// Parent link, `None` for the ground.
    pub parent: Option<usize>,
    pub child: usize,
    /// The joint frame on the parent link (`xyz`, `rpy`).
    pub placement: Placement,
    /// The joint point on the child link, child link frame.
    pub child_xyz: [f64; 3],
    /// Unit axis in the joint frame (revolute, prismatic).
    pub axis: [f64; 3],
    /// Unit axis in the child link frame (revolute): `child_axis`, or by default the joint
    /// axis's components in the parent link frame, `R(rpy)·axis`.
    pub child_axis: [f64; 3],
    /// The child's joint frame in the child link frame (prismatic, fixed): `R(child_rpy)`, by
    /// default `R(rpy)` (the child link frame parallel to the parent's when closed).
    pub child_rot: [[f64; 3]; 3],
    pub origin: Origin,
}

/// A loop-closing joint between two bodies of the resolved tree.
#[derive(Clone, Debug)]
pub struct Loop {
    pub name: String,
    pub kind: LoopKind,
    /// Parent body, `None` for the ground.
    pub parent: Option<usize>,
    /// Joint frame in the parent body frame (its origin is the parent's joint point).
    pub parent_placement: Placement,
    pub child: Option<usize>,
    /// The child's joint point in the child body frame.
    pub child_point: [f64; 3],
    /// Unit axis in the joint frame.
    pub axis: [f64; 3],
    /// Unit axis in the child body frame.
    pub child_axis: [f64; 3],
    /// The child's joint frame in the child body frame.
    pub child_rot: [[f64; 3]; 3],
    pub span: Span,
}

impl Loop {
    /// Resolves a loop written on links to the bodies they were merged into.
    pub fn resolve(raw: &RawLoop, at: &LinkPlaces) -> Option<Loop> {
        let (parent, pplace) = match raw.parent {
            None => (None, Placement::IDENTITY),
            Some(l) => at[l]?,
        };
        let (child, cplace) = at[raw.child]?;
        let child_point = {
            let p = matvec(&cplace.rot, &raw.child_xyz);
            [0, 1, 2].map(|i| cplace.xyz[i] + p[i])
        };
        Some(Loop {
            name: raw.name.clone(),
            kind: raw.kind,
            parent,
            parent_placement: pplace.then(&raw.placement),
            child,
            child_point,
            axis: raw.axis,
            child_axis: matvec(&cplace.rot, &raw.child_axis),
            child_rot: cplace
                .then(&Placement {
                    rot: raw.child_rot,
                    xyz: [0.0; 3],
                })
                .rot,
            span: raw.origin.span,
        })
    }
}

/// How each movable joint of the tree is treated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Use {
    Coordinate,
    Locked(f64),
    /// `θ = multiplier · θ_master + offset`, `master` a tree joint that is a coordinate.
    Mimic {
        master: usize,
        multiplier: f64,
        offset: f64,
    },
}

/// An error of the resolution, with the origin it refers to.
pub struct ResolveError {
    pub origin: Origin,
    pub message: String,
}

/// Whether a value is the literal zero.
fn is_zero(v: &Value) -> bool {
    v.number() == Some(0.0)
}

/// Adds a link's inertial to a body. A part of zero mass and zero inertia (URDF's `world`,
/// tool and sensor frames) contributes nothing and is left out.
fn add_part(parts: &mut Vec<Part>, part: Part) {
    let i = &part.inertial;
    if is_zero(&i.mass) && i.inertia.iter().flatten().all(is_zero) {
        return;
    }
    parts.push(part);
}

/// The merged COG `Σ m_l c_l / Σ m_l` is undefined when every part is massless (literal zero
/// masses; masses are never negative). Such parts have rotational inertia only, the same about
/// every point (no parallel-axis term), so they become one massless part at the body origin
/// holding `Σ R_l I_l R_lᵀ` (or none, if that is zero): the dynamics never divides by the zero
/// mass, and a body with a single part needs no COG average.
fn merge_massless(parts: &mut Vec<Part>) {
    if parts.len() < 2 || !parts.iter().all(|p| is_zero(&p.inertial.mass)) {
        return;
    }
    let zero = || Value::Lit(0.0);
    let mut inertia: [[Value; 3]; 3] = std::array::from_fn(|_| std::array::from_fn(|_| zero()));
    for (r, row) in inertia.iter_mut().enumerate() {
        for (c, e) in row.iter_mut().enumerate() {
            let mut sum = zero();
            for p in parts.iter() {
                let rot = &p.placement.rot;
                for a in 0..3 {
                    for b in 0..3 {
                        let k = rot[r][a] * rot[c][b];
                        let v = &p.inertial.inertia[a][b];
                        if k == 0.0 || is_zero(v) {
                            continue;
                        }
                        let term = Value::Mul(Box::new(Value::Lit(k)), Box::new(v.clone()));
                        sum = Value::Add(Box::new(sum), Box::new(term));
                    }
                }
            }
            *e = sum.number().map_or(sum, Value::Lit);
        }
    }
    parts.clear();
    if inertia.iter().flatten().all(is_zero) {
        return;
    }
    parts.push(Part {
        inertial: Inertial {
            mass: zero(),
            com: [zero(), zero(), zero()],
            inertia,
        },
        placement: Placement::IDENTITY,
    });
}

/// Locks joints, merges fixed joints into their parents and orders the bodies parent-first
/// (stable: definition order wherever that is already parent-first).
///
/// `uses[j]` says how movable joint `j` is treated (ignored for fixed joints). Links not
/// reachable from the ground are dropped (the caller decides what the ground is).
#[cfg(test)]
pub fn resolve(tree: &Tree, uses: &[Use]) -> Result<Resolved, ResolveError> {
    resolve_with_links(tree, uses).map(|(r, _)| r)
}

/// [`resolve`], and where every link ended up (for loop-closing joints).
pub fn resolve_with_links(
    tree: &Tree,
    uses: &[Use],
) -> Result<(Resolved, LinkPlaces), ResolveError> {
    let mut bodies: Vec<Body> = Vec::new();
    let mut joints: Vec<Joint> = Vec::new();
    // For every link: (body, placement in the body frame), once reached.
    let mut at: Vec<Option<(Option<usize>, Placement)>> = vec![None; tree.links.len()];
    let mut done = vec![false; tree.joints.len()];
    // Per body: its tree joint and how that joint is used.
    let mut source: Vec<(usize, Use)> = Vec::new();
    // Stable topological order: the first joint (definition order) whose parent is placed.
    while let Some(j) = (0..tree.joints.len())
        .find(|&j| !done[j] && tree.joints[j].parent.is_none_or(|p| at[p].is_some()))
    {
        done[j] = true;
        let joint = &tree.joints[j];
        let (pbody, pplace) = match joint.parent {
            None => (None, Placement::IDENTITY),
            Some(p) => at[p].expect("parents are reached first"),
        };
        let frame = pplace.then(&joint.placement);
        let (body, place) = match (joint.kind, uses[j]) {
            (RawKind::Fixed, _) => (pbody, frame),
            (RawKind::Moving(kind), Use::Locked(v)) => {
                (pbody, frame.then(&Placement::locked(kind, joint.axis, v)))
            }
            (RawKind::Moving(kind), u) => {
                let k = bodies.len();
                bodies.push(Body {
                    name: tree.links[joint.child].name.clone(),
                    parts: Vec::new(),
                });
                let (multiplier, offset) = match u {
                    Use::Mimic {
                        multiplier, offset, ..
                    } => (multiplier, offset),
                    _ => (1.0, 0.0),
                };
                source.push((j, u));
                joints.push(Joint {
                    name: joint.name.clone(),
                    kind,
                    coordinate: usize::MAX,
                    multiplier,
                    offset,
                    parent: pbody,
                    placement: frame,
                    axis: joint.axis,
                });
                (Some(k), Placement::IDENTITY)
            }
        };
        at[joint.child] = Some((body, place));
        if let (Some(b), Some(inertial)) = (body, &tree.links[joint.child].inertial) {
            add_part(
                &mut bodies[b].parts,
                Part {
                    inertial: inertial.clone(),
                    placement: place,
                },
            );
        }
    }
    for body in &mut bodies {
        merge_massless(&mut body.parts);
    }
    // Coordinates in body order; mimic joints take their master's.
    let mut coordinates: Vec<String> = Vec::new();
    let mut coordinate_of: Vec<Option<usize>> = vec![None; tree.joints.len()];
    for (k, &(j, u)) in source.iter().enumerate() {
        // The free-flyer's six velocity coordinates come before the others (`Mechanism::nv`).
        // Spherical joints have their own entries too ([`Mechanism::layout`]).
        if u == Use::Coordinate && matches!(joints[k].kind, JointKind::Free | JointKind::Spherical)
        {
            joints[k].coordinate = 0;
        } else if u == Use::Coordinate {
            coordinate_of[j] = Some(coordinates.len());
            joints[k].coordinate = coordinates.len();
            coordinates.push(joints[k].name.clone());
        }
    }
    for (k, &(_, u)) in source.iter().enumerate() {
        if let Use::Mimic { master, .. } = u {
            joints[k].coordinate = coordinate_of[master].expect("the caller checks mimic masters");
        }
    }
    // A massless body is fine between two joints (URDF's "virtual" links of multi-axis
    // joints), but a joint that moves no mass at all would make `H` singular.
    let mut massive: Vec<bool> = bodies.iter().map(|b| !b.parts.is_empty()).collect();
    for k in (0..bodies.len()).rev() {
        if let Some(p) = joints[k].parent {
            massive[p] |= massive[k];
        }
    }
    if let Some(k) = massive.iter().position(|&m| !m) {
        let name = &bodies[k].name;
        let link = tree
            .links
            .iter()
            .position(|l| &l.name == name)
            .expect("bodies are links");
        // A link with an <inertial> of zero mass and inertia has no part either.
        let what = if tree.links[link].inertial.is_some() {
            "has zero mass and inertia"
        } else {
            "has no <inertial>"
        };
        return Err(ResolveError {
            origin: tree.links[link].origin.clone(),
            message: format!(
                "link `{name}` {what} (nor has any link fixed to it or moved after it), but joint `{}` moves it: give it mass and inertia, or lock the joint",
                joints[k].name
            ),
        });
    }
    let frames = tree
        .frames
        .iter()
        .filter_map(|f| {
            let (body, place) = at[f.link]?;
            Some(Frame {
                name: f.name.clone(),
                body,
                placement: place.then(&f.placement),
            })
        })
        .collect();
    Ok(((bodies, joints, frames, coordinates), at))
}
