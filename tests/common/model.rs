//! Plain numeric mechanism data and 2-D vector helpers shared by the references.
//!
//! Kinematics convention (the generator must match it): the child frame's pose in the parent
//! frame is `T(at)·R(angle)·R(θ)` for a revolute joint and `T(at)·R(angle)·T(θ·axis)` for a
//! prismatic joint (axis expressed in the frame already turned by `angle`). A link's COG sits at
//! `cog` in its own frame. Gravity is an acceleration vector; `V = −Σ m g·p_G`.
#![allow(dead_code)]

/// A planar vector `[x, y]`.
pub type V2 = [f64; 2];

/// One rigid link.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RefLink {
    /// Mass, kg.
    pub mass: f64,
    /// Rotational inertia about the COG, kg m².
    pub inertia: f64,
    /// COG position in the link frame, m.
    pub cog: V2,
}

impl RefLink {
    pub fn new(mass: f64, inertia: f64, cog: V2) -> Self {
        RefLink { mass, inertia, cog }
    }
}

/// Joint type. A prismatic joint's coordinate θ is the displacement along `axis` in units of
/// `|axis|` (the child origin moves by `θ·axis`); the actuator effort conjugate to θ is `f·axis`,
/// which is the force along the axis when `axis` is a unit vector.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RefJointKind {
    Revolute,
    Prismatic { axis: V2 },
}

/// A tree joint: places link `child` relative to `parent` (`None` = ground = world frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RefJoint {
    pub parent: Option<usize>,
    pub child: usize,
    /// Joint origin in the parent frame.
    pub at: V2,
    /// Fixed rotation of the joint frame, rad (added to a revolute θ).
    pub angle: f64,
    pub kind: RefJointKind,
    pub active: bool,
}

impl RefJoint {
    /// A passive revolute joint with `angle = 0`.
    pub fn revolute(parent: Option<usize>, child: usize, at: V2) -> Self {
        RefJoint {
            parent,
            child,
            at,
            angle: 0.0,
            kind: RefJointKind::Revolute,
            active: false,
        }
    }

    /// A passive prismatic joint with `angle = 0`.
    pub fn prismatic(parent: Option<usize>, child: usize, at: V2, axis: V2) -> Self {
        RefJoint {
            kind: RefJointKind::Prismatic { axis },
            ..RefJoint::revolute(parent, child, at)
        }
    }

    /// The same joint, actuated.
    pub fn active(self) -> Self {
        RefJoint {
            active: true,
            ..self
        }
    }

    /// The same joint with a fixed frame rotation `angle`.
    pub fn with_angle(self, angle: f64) -> Self {
        RefJoint { angle, ..self }
    }
}

/// A loop-closing joint between side `a` and side `b` (`None` = ground, points then in world
/// coordinates). `at_a`/`at_b` are the joint point in the link frame of each side.
///
/// - Revolute: the two points coincide; the joint coordinate is `φ_b − φ_a − angle`.
/// - Prismatic: `axis` is given in side a's link frame; the relative angle `φ_b − φ_a` stays
///   equal to `angle`, and point b stays on the line through point a along the axis; the joint
///   coordinate is `s = (p_b − p_a)·u / |u|²` with `u` the axis in world coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RefLoopJoint {
    pub a: Option<usize>,
    pub at_a: V2,
    pub b: Option<usize>,
    pub at_b: V2,
    pub angle: f64,
    pub kind: RefJointKind,
    pub active: bool,
}

impl RefLoopJoint {
    /// A passive revolute loop joint with `angle = 0`.
    pub fn revolute(a: Option<usize>, at_a: V2, b: Option<usize>, at_b: V2) -> Self {
        RefLoopJoint {
            a,
            at_a,
            b,
            at_b,
            angle: 0.0,
            kind: RefJointKind::Revolute,
            active: false,
        }
    }

    /// A passive prismatic loop joint; `axis` in side a's frame, reference relative angle `angle`.
    pub fn prismatic(
        a: Option<usize>,
        at_a: V2,
        b: Option<usize>,
        at_b: V2,
        axis: V2,
        angle: f64,
    ) -> Self {
        RefLoopJoint {
            angle,
            kind: RefJointKind::Prismatic { axis },
            ..RefLoopJoint::revolute(a, at_a, b, at_b)
        }
    }

    /// The same joint, actuated.
    pub fn active(self) -> Self {
        RefLoopJoint {
            active: true,
            ..self
        }
    }
}

/// `R(phi)·v`.
pub fn rot(phi: f64, v: V2) -> V2 {
    let (s, c) = phi.sin_cos();
    [c * v[0] - s * v[1], s * v[0] + c * v[1]]
}

/// `v` turned by +90°: `[−v_y, v_x]` (so `ω × r = ω·perp(r)` in the plane).
pub fn perp(v: V2) -> V2 {
    [-v[1], v[0]]
}

pub fn dot(a: V2, b: V2) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// The z component of `a × b`.
pub fn cross(a: V2, b: V2) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

pub fn add(a: V2, b: V2) -> V2 {
    [a[0] + b[0], a[1] + b[1]]
}

pub fn sub(a: V2, b: V2) -> V2 {
    [a[0] - b[0], a[1] - b[1]]
}

pub fn scale(k: f64, v: V2) -> V2 {
    [k * v[0], k * v[1]]
}

pub fn norm(v: V2) -> f64 {
    v[0].hypot(v[1])
}
