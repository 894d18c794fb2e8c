//! The resolved mechanism: plain data, no `syn` types.
//!
//! `check` produces a [`Mechanism`] only when every name resolves, the joints form a tree rooted
//! at the ground, and every literal mass and inertia is positive. Everything downstream
//! (kinematics, dynamics, emission) may rely on these invariants without re-checking them.

use proc_macro2::TokenStream;

/// A scalar written in the definition: numeric literals, runtime parameters and arithmetic.
///
/// Kept as a tree so that the symbolic layer decides how to fold it.
#[derive(Clone, Debug, PartialEq)]
pub enum Scalar {
    /// A numeric literal (integer literals are accepted and converted).
    Lit(f64),
    /// A runtime parameter, by index into [`Mechanism::params`].
    Param(usize),
    Neg(Box<Scalar>),
    Add(Box<Scalar>, Box<Scalar>),
    Sub(Box<Scalar>, Box<Scalar>),
    Mul(Box<Scalar>, Box<Scalar>),
    Div(Box<Scalar>, Box<Scalar>),
}

impl Scalar {
    /// Evaluates with every parameter at its default value.
    pub fn eval_default(&self, params: &[Param]) -> f64 {
        match self {
            Scalar::Lit(x) => *x,
            Scalar::Param(i) => params[*i].default,
            Scalar::Neg(a) => -a.eval_default(params),
            Scalar::Add(a, b) => a.eval_default(params) + b.eval_default(params),
            Scalar::Sub(a, b) => a.eval_default(params) - b.eval_default(params),
            Scalar::Mul(a, b) => a.eval_default(params) * b.eval_default(params),
            Scalar::Div(a, b) => a.eval_default(params) / b.eval_default(params),
        }
    }
}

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
}

/// A checked planar tree mechanism.
#[derive(Clone, Debug)]
pub struct Mechanism {
    /// Outer attributes written before `struct` (doc comments, derives are ours).
    pub attrs: TokenStream,
    /// Visibility of the generated struct.
    pub vis: TokenStream,
    pub name: String,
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
}
