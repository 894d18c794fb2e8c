//! The resolved mechanism: plain data, no `syn` types.
//!
//! `check` produces a [`Mechanism`] only when every name resolves, the joints form a tree rooted
//! at the ground, and every literal mass and inertia is positive. Also: a loop joint never joins
//! a link to itself and spans at least two tree joints; `dof ≥ 1` and
//! `independent.len() == dof`; [`Scalar::Coord`] appears only in `follows` formulas and only for
//! independent joints. Everything downstream (kinematics, dynamics, emission) may rely on these
//! invariants without re-checking them.

use proc_macro2::TokenStream;

pub use crate::value::Scalar;

/// A planar vector `[x, y]` in some frame.
pub type Vec2 = [Scalar; 2];

/// A runtime parameter: a public field of the generated struct.
#[derive(Clone, Debug)]
pub struct Param {
    pub name: String,
    pub default: f64,
    /// Doc comments written on the parameter, forwarded to the field.
    pub docs: Vec<String>,
}

#[derive(Clone, Debug)]
pub struct Link {
    pub name: String,
    pub mass: Scalar,
    /// Rotational inertia about the COG (planar: about the z axis).
    pub inertia: Scalar,
    /// COG position in the link frame.
    pub cog: Vec2,
    /// Named points in the link frame.
    pub points: Vec<Point>,
}

#[derive(Clone, Debug)]
pub struct Point {
    pub name: String,
    pub at: Vec2,
}

#[derive(Clone, Debug, PartialEq)]
pub enum JointKind {
    /// Rotation of the child frame about the joint origin.
    Revolute,
    /// Translation of the child frame along `axis` (a direction in the joint frame, i.e. the
    /// parent frame turned by the joint's `angle`); the coordinate is the signed distance.
    Prismatic { axis: Vec2 },
}

/// A joint. The child frame is placed as `T(at) · R(angle) · R(θ)` (revolute) or
/// `T(at) · R(angle) · T(θ·axis)` (prismatic) in the parent frame.
#[derive(Clone, Debug)]
pub struct Joint {
    pub name: String,
    pub kind: JointKind,
    /// Parent link index, `None` for the ground.
    pub parent: Option<usize>,
    /// Child link index.
    pub child: usize,
    /// Joint origin in the parent frame.
    pub at: Vec2,
    /// Fixed rotation of the joint frame in the parent frame (radians).
    pub angle: Scalar,
    /// Driven by an actuator. Passive joints of a tree are still coordinates (zero torque).
    pub active: bool,
    /// Explicit passive form `θ = f(θ_independent)` (the paper's `θ1 = θ1(θ3)`), if given.
    pub follows: Option<Scalar>,
}

/// A loop-closing joint between two links already in the tree (or a link and the ground).
///
/// Revolute: the point `at` of `parent` (parent frame) and the point `child_at` of `child`
/// (child frame) coincide: 2 constraint rows `Φ = p_parent(at) − p_child(child_at)`.
/// Prismatic: the point `child_at` of `child` stays on the line through `at` along
/// `R(angle)·axis` of the parent, and the child's angle stays `φ_parent + angle`:
/// 2 rows (perpendicular offset `n·(p_parent − p_child)`, relative angle
/// `φ_parent + angle − φ_child`), parent minus child like the revolute rows.
#[derive(Clone, Debug)]
pub struct LoopJoint {
    pub name: String,
    pub kind: JointKind,
    /// `None` for the ground.
    pub parent: Option<usize>,
    pub child: usize,
    pub at: Vec2,
    pub child_at: Vec2,
    pub angle: Scalar,
}

/// How the passive coordinates of the loops are found.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Closure {
    /// No loops and no `follows`: every joint is a coordinate.
    Tree,
    /// Some joints have `follows` formulas: one per loop constraint row (2 per loop joint), or
    /// any number without loops (coupled joints). All kinematics is closed form in the
    /// independent coordinates; the formulas are trusted to close the loops (the generated
    /// `loop_residual` lets a test check them).
    Explicit,
    /// Loops solved at run time (Newton on `Φ(θ) = 0` for the dependent coordinates).
    Implicit,
}

/// A checked planar tree mechanism.
#[derive(Clone, Debug)]
pub struct Mechanism {
    /// Outer attributes written before `struct` (doc comments, derives are ours).
    pub attrs: TokenStream,
    /// Visibility of the generated struct.
    pub vis: TokenStream,
    /// Longest generated function, in `let` statements, before the emitter splits it into
    /// helpers (`#[cogdyn(max_statements = N)]`, default 800).
    pub max_statements: usize,
    /// Whether the derivative, Coriolis and regressor methods are generated
    /// (`#[cogdyn(derivatives = false)]` turns them off).
    pub derivatives: bool,
    pub name: String,
    /// The struct name's token, where errors about the whole mechanism point.
    pub name_span: proc_macro2::Span,
    pub params: Vec<Param>,
    /// Gravity acceleration vector in the ground frame (m/s²).
    pub gravity: Vec2,
    /// Links in declaration order (the order of the stacked `G`).
    pub links: Vec<Link>,
    /// Joints in declaration order (the order of the coordinates `θ`).
    pub joints: Vec<Joint>,
    /// Joint indices ordered parent-first: every joint comes after the joint of its parent link.
    pub topo: Vec<usize>,
    /// For each link, the index of the joint whose child it is.
    pub parent_joint: Vec<usize>,
    /// Loop-closing joints, declaration order.
    pub loops: Vec<LoopJoint>,
    pub closure: Closure,
    /// Degrees of freedom: tree joints − `follows` joints (explicit), or tree joints − 2·loops
    /// plus the redundant rows (implicit: Grübler's count for planar loops, less the rows that
    /// depend on the others where the loops close).
    pub dof: usize,
    /// Independent coordinates (joint indices, ascending), `dof` of them: the joints without
    /// `follows` (explicit and tree), or the first `dof` active joints (implicit).
    pub independent: Vec<usize>,
    /// Implicit closure: the loop rows (2 per loop joint, in order) dropped as dependent on the
    /// others where the loops close ([`crate::rank`]), and what the rank test found.
    pub redundant_rows: Vec<usize>,
    pub loop_rank: Option<crate::rank::Rank>,
}
