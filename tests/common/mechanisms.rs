//! The issues' example mechanisms as plain data, with assembly guesses.
//!
//! Every link frame has its origin at the link's proximal joint and its x axis along the link,
//! so a link of length `l` with its COG at the midpoint has `cog = [l/2, 0]`. Gravity, where
//! present, is 9.81 m/s² along −y. Joint angles of ground joints are absolute (from +x).
#![allow(dead_code)]

use super::absolute::AbsModel;
use super::model::*;
use super::rnea::RefTree;
use nalgebra::DVector;
use std::f64::consts::PI;

/// Standard gravity used by the closed-loop examples, m/s² (along −y).
pub const G: f64 = 9.81;

/// Links, tree joints, loop joints and gravity.
#[derive(Clone, Debug)]
pub struct RefMechanism {
    pub links: Vec<RefLink>,
    pub joints: Vec<RefJoint>,
    pub loops: Vec<RefLoopJoint>,
    pub gravity: V2,
}

impl RefMechanism {
    /// The RNEA model (panics if the mechanism has loops).
    pub fn tree(&self) -> RefTree {
        assert!(self.loops.is_empty(), "RNEA needs a tree");
        RefTree::new(self.links.clone(), self.joints.clone(), self.gravity)
    }

    /// The absolute-coordinate model.
    pub fn absolute(&self) -> AbsModel {
        AbsModel::new(
            self.links.clone(),
            self.joints.clone(),
            self.loops.clone(),
            self.gravity,
        )
    }
}

/// A uniform bar of length `l`: `I = m l²/12`, COG at the midpoint.
pub fn bar(mass: f64, l: f64) -> RefLink {
    RefLink::new(mass, mass * l * l / 12.0, [0.5 * l, 0.0])
}

/// Absolute COG pose `[x, y, φ]` of `link` whose frame origin is `origin` at angle `phi`.
pub fn pose_of(link: &RefLink, origin: V2, phi: f64) -> [f64; 3] {
    let c = add(origin, rot(phi, link.cog));
    [c[0], c[1], phi]
}

/// Stacks poses into the absolute coordinate vector.
pub fn stack(poses: &[[f64; 3]]) -> DVector<f64> {
    DVector::from_iterator(3 * poses.len(), poses.iter().flatten().copied())
}

/// The intersection of circle (p0, r0) and circle (p1, r1) on the left of the ray p0 → p1
/// (`left = true`) or on its right; `None` if they do not meet.
pub fn circles(p0: V2, r0: f64, p1: V2, r1: f64, left: bool) -> Option<V2> {
    let d = norm(sub(p1, p0));
    if d == 0.0 || d > r0 + r1 || d < (r0 - r1).abs() {
        return None;
    }
    let e = scale(1.0 / d, sub(p1, p0));
    let a = (r0 * r0 - r1 * r1 + d * d) / (2.0 * d);
    let h = (r0 * r0 - a * a).max(0.0).sqrt();
    let base = add(p0, scale(a, e));
    Some(add(base, scale(if left { h } else { -h }, perp(e))))
}

fn angle_of(v: V2) -> f64 {
    v[1].atan2(v[0])
}

// ---------------------------------------------------------------------------------------------
// Issue 2: open chains and trees.

/// Paper Fig. 4(a): links 0.10 m, 1.54e-2 kg, 1.29e-5 kg m² about the COG, COG at the
/// midpoint; θ1 from the ground x axis, θ2 relative to link 1; both active; gravity `g` along −y
/// (0 for the paper's horizontal plane).
pub fn paper_two_link(g: f64) -> RefMechanism {
    let link = RefLink::new(1.54e-2, 1.29e-5, [0.05, 0.0]);
    RefMechanism {
        links: vec![link, link],
        joints: vec![
            RefJoint::revolute(None, 0, [0.0, 0.0]).active(),
            RefJoint::revolute(Some(0), 1, [0.10, 0.0]).active(),
        ],
        loops: vec![],
        gravity: [0.0, -g],
    }
}

/// A three-link arm with a prismatic middle joint, all active, gravity 9.81 along −y:
/// link 0 (1.2 kg, 0.011 kg m², COG (0.15, 0.02)) on a revolute joint at the origin;
/// link 1 (0.8 kg, 0.006, COG (0.1, −0.01)) slides along link 0's x axis from (0.3, 0);
/// link 2 (0.5 kg, 0.003, COG (0.12, 0)) on a revolute joint at (0.2, 0) of link 1.
pub fn three_link_prismatic() -> RefMechanism {
    RefMechanism {
        links: vec![
            RefLink::new(1.2, 0.011, [0.15, 0.02]),
            RefLink::new(0.8, 0.006, [0.1, -0.01]),
            RefLink::new(0.5, 0.003, [0.12, 0.0]),
        ],
        joints: vec![
            RefJoint::revolute(None, 0, [0.0, 0.0]).active(),
            RefJoint::prismatic(Some(0), 1, [0.3, 0.0], [1.0, 0.0]).active(),
            RefJoint::revolute(Some(1), 2, [0.2, 0.0]).active(),
        ],
        loops: vec![],
        gravity: [0.0, -G],
    }
}

/// A branched tree, all revolute and active, gravity 9.81 along −y: root link 0 (2.0 kg, 0.05,
/// COG (0.1, 0)) at the origin; branch A: link 1 (0.6 kg, 0.004, COG (0.12, 0)) at (0.2, 0.1) of
/// link 0 with joint-frame angle +π/4, link 2 (0.4 kg, 0.002, COG (0.1, 0.01)) at (0.25, 0) of
/// link 1; branch B: link 3 (0.7 kg, 0.005, COG (0.12, 0)) at (0.2, −0.1) of link 0 with angle
/// −π/4, link 4 (0.3 kg, 0.0015, COG (0.08, −0.01)) at (0.25, 0) of link 3.
pub fn branched_tree() -> RefMechanism {
    RefMechanism {
        links: vec![
            RefLink::new(2.0, 0.05, [0.1, 0.0]),
            RefLink::new(0.6, 0.004, [0.12, 0.0]),
            RefLink::new(0.4, 0.002, [0.1, 0.01]),
            RefLink::new(0.7, 0.005, [0.12, 0.0]),
            RefLink::new(0.3, 0.0015, [0.08, -0.01]),
        ],
        joints: vec![
            RefJoint::revolute(None, 0, [0.0, 0.0]).active(),
            RefJoint::revolute(Some(0), 1, [0.2, 0.1])
                .with_angle(PI / 4.0)
                .active(),
            RefJoint::revolute(Some(1), 2, [0.25, 0.0]).active(),
            RefJoint::revolute(Some(0), 3, [0.2, -0.1])
                .with_angle(-PI / 4.0)
                .active(),
            RefJoint::revolute(Some(3), 4, [0.25, 0.0]).active(),
        ],
        loops: vec![],
        gravity: [0.0, -G],
    }
}

// ---------------------------------------------------------------------------------------------
// Issue 3: closed loops.

/// Four-bar link length, m.
pub const FOUR_BAR_L: f64 = 0.20;
/// Four-bar link mass, kg.
pub const FOUR_BAR_M: f64 = 0.628;
/// Four-bar link inertia about the COG, kg m².
pub const FOUR_BAR_I: f64 = 2.11e-3;

fn four_bar_with(active_a: bool) -> RefMechanism {
    let link = RefLink::new(FOUR_BAR_M, FOUR_BAR_I, [0.5 * FOUR_BAR_L, 0.0]);
    let mut a = RefJoint::revolute(None, 0, [0.0, 0.0]);
    a.active = active_a;
    RefMechanism {
        links: vec![link, link, link],
        joints: vec![
            a,
            RefJoint::revolute(Some(0), 1, [FOUR_BAR_L, 0.0]),
            RefJoint::revolute(None, 2, [0.20, 0.0]).active(),
        ],
        loops: vec![RefLoopJoint::revolute(
            Some(1),
            [FOUR_BAR_L, 0.0],
            Some(2),
            [FOUR_BAR_L, 0.0],
        )],
        gravity: [0.0, -G],
    }
}

/// Issue 3 `four_bar` (paper Fig. 4b): links 0 = crank AB (ground pivot A = (0, 0)),
/// 1 = coupler BC (on AB at B), 2 = rocker DC (ground pivot D = (0.2, 0)), loop joint C between
/// the coupler's and the rocker's far ends; only D is active. Tree joints: 0 = A, 1 = B, 2 = D.
pub fn four_bar() -> RefMechanism {
    four_bar_with(false)
}

/// Issue 3 `redundant_four_bar` (Fig. 4c): [`four_bar`] with A active too (active order A, D).
pub fn redundant_four_bar() -> RefMechanism {
    four_bar_with(true)
}

/// The open parallelogram assembly at rocker angle `theta_d`: crank angle = θ_D, coupler angle 0.
pub fn four_bar_guess(theta_d: f64) -> DVector<f64> {
    let m = four_bar();
    let b = rot(theta_d, [FOUR_BAR_L, 0.0]);
    stack(&[
        pose_of(&m.links[0], [0.0, 0.0], theta_d),
        pose_of(&m.links[1], b, 0.0),
        pose_of(&m.links[2], [0.2, 0.0], theta_d),
    ])
}

/// Slider-crank crank length, m.
pub const SLIDER_CRANK_R: f64 = 0.05;
/// Slider-crank rod length, m.
pub const SLIDER_CRANK_L: f64 = 0.20;
/// The slider's rotational inertia: irrelevant (the slider does not rotate), any positive value.
pub const SLIDER_INERTIA: f64 = 1e-3;

/// Issue 3 `slider_crank`: links 0 = crank OA (0.05 m, 0.5 kg, 1e-4 kg m², active at the
/// origin), 1 = rod AB (0.20 m, 1.0 kg, 4e-3 kg m², on the crank at A), 2 = slider (2.0 kg, COG
/// at B, prismatic along the ground x axis through the origin, coordinate = x_B); loop joint B
/// (revolute) between the rod's far end and the slider. Tree joints: 0 = crank, 1 = A,
/// 2 = slider.
pub fn slider_crank() -> RefMechanism {
    RefMechanism {
        links: vec![
            RefLink::new(0.5, 1e-4, [0.5 * SLIDER_CRANK_R, 0.0]),
            RefLink::new(1.0, 4e-3, [0.5 * SLIDER_CRANK_L, 0.0]),
            RefLink::new(2.0, SLIDER_INERTIA, [0.0, 0.0]),
        ],
        joints: vec![
            RefJoint::revolute(None, 0, [0.0, 0.0]).active(),
            RefJoint::revolute(Some(0), 1, [SLIDER_CRANK_R, 0.0]),
            RefJoint::prismatic(None, 2, [0.0, 0.0], [1.0, 0.0]),
        ],
        loops: vec![RefLoopJoint::revolute(
            Some(1),
            [SLIDER_CRANK_L, 0.0],
            Some(2),
            [0.0, 0.0],
        )],
        gravity: [0.0, -G],
    }
}

/// The slider-crank assembly with x_B > 0 at crank angle `theta` (closed form).
pub fn slider_crank_guess(theta: f64) -> DVector<f64> {
    let m = slider_crank();
    let (r, l) = (SLIDER_CRANK_R, SLIDER_CRANK_L);
    let a = rot(theta, [r, 0.0]);
    let beta = (-r * theta.sin() / l).asin();
    let xb = a[0] + l * beta.cos();
    stack(&[
        pose_of(&m.links[0], [0.0, 0.0], theta),
        pose_of(&m.links[1], a, beta),
        pose_of(&m.links[2], [xb, 0.0], 0.0),
    ])
}

/// Five-bar proximal link length, m.
pub const FIVE_BAR_PROXIMAL: f64 = 0.15;
/// Five-bar distal link length, m.
pub const FIVE_BAR_DISTAL: f64 = 0.20;
/// Five-bar right ground pivot, m.
pub const FIVE_BAR_BASE: V2 = [0.10, 0.0];

/// Issue 3 `five_bar`: links 0 = left proximal (active at (0, 0)), 1 = left distal,
/// 2 = right proximal (active at (0.1, 0)), 3 = right distal; every link 0.2 kg, I = mL²/12, COG
/// at the midpoint; loop joint at the end effector (far ends of both distal links). Tree joints
/// 0 = left, 1, 2 = right, 3; active order left, right.
pub fn five_bar() -> RefMechanism {
    let (lp, ld) = (FIVE_BAR_PROXIMAL, FIVE_BAR_DISTAL);
    RefMechanism {
        links: vec![bar(0.2, lp), bar(0.2, ld), bar(0.2, lp), bar(0.2, ld)],
        joints: vec![
            RefJoint::revolute(None, 0, [0.0, 0.0]).active(),
            RefJoint::revolute(Some(0), 1, [lp, 0.0]),
            RefJoint::revolute(None, 2, FIVE_BAR_BASE).active(),
            RefJoint::revolute(Some(2), 3, [lp, 0.0]),
        ],
        loops: vec![RefLoopJoint::revolute(
            Some(1),
            [ld, 0.0],
            Some(3),
            [ld, 0.0],
        )],
        gravity: [0.0, -G],
    }
}

/// Five-bar assembly with the end effector above the base (`None` if out of reach).
pub fn five_bar_guess(left: f64, right: f64) -> Option<DVector<f64>> {
    let m = five_bar();
    let (lp, ld) = (FIVE_BAR_PROXIMAL, FIVE_BAR_DISTAL);
    let p = rot(left, [lp, 0.0]);
    let q = add(FIVE_BAR_BASE, rot(right, [lp, 0.0]));
    // Left of the ray P → Q is "up" while P is left of Q.
    let e = circles(p, ld, q, ld, p[0] <= q[0])?;
    Some(stack(&[
        pose_of(&m.links[0], [0.0, 0.0], left),
        pose_of(&m.links[1], p, angle_of(sub(e, p))),
        pose_of(&m.links[2], FIVE_BAR_BASE, right),
        pose_of(&m.links[3], q, angle_of(sub(e, q))),
    ]))
}

/// Watt six-bar ground pivots, m.
pub const WATT_O2: V2 = [0.30, 0.0];
pub const WATT_O3: V2 = [0.45, 0.35];
/// The third pivot E of the ternary rocker, in the rocker's frame (x along O2 → C).
pub const WATT_E: V2 = [0.10, 0.15];

/// A Watt six-bar: two four-bar loops in series sharing the ternary rocker, ternary ground.
/// Links: 0 = crank O1B (0.10 m, active at O1 = (0, 0)), 1 = coupler BC (0.35 m), 2 = ternary
/// rocker O2–C–E (O2 = (0.3, 0), C at (0.25, 0) and E at (0.10, 0.15) in its frame),
/// 3 = link EF (0.30 m), 4 = link O3F (0.20 m, O3 = (0.45, 0.35)). Masses 0.3, 0.5, 0.6, 0.4,
/// 0.3 kg, uniform bars (the rocker: 0.6 kg, I = 4e-3, COG (0.12, 0.05)). Loop joints: C
/// (coupler end – rocker) and F (link 3 end – link 4 end). Tree joints 0 = O1, 1 = B, 2 = O2,
/// 3 = E, 4 = O3.
pub fn watt_six_bar() -> RefMechanism {
    RefMechanism {
        links: vec![
            bar(0.3, 0.10),
            bar(0.5, 0.35),
            RefLink::new(0.6, 4e-3, [0.12, 0.05]),
            bar(0.4, 0.30),
            bar(0.3, 0.20),
        ],
        joints: vec![
            RefJoint::revolute(None, 0, [0.0, 0.0]).active(),
            RefJoint::revolute(Some(0), 1, [0.10, 0.0]),
            RefJoint::revolute(None, 2, WATT_O2),
            RefJoint::revolute(Some(2), 3, WATT_E),
            RefJoint::revolute(None, 4, WATT_O3),
        ],
        loops: vec![
            RefLoopJoint::revolute(Some(1), [0.35, 0.0], Some(2), [0.25, 0.0]),
            RefLoopJoint::revolute(Some(3), [0.30, 0.0], Some(4), [0.20, 0.0]),
        ],
        gravity: [0.0, -G],
    }
}

/// Watt six-bar assembly at crank angle `theta`: C above the ground line, F on the left of
/// E → O3 (`None` if out of reach).
pub fn watt_six_bar_guess(theta: f64) -> Option<DVector<f64>> {
    let m = watt_six_bar();
    let b = rot(theta, [0.10, 0.0]);
    let c = circles(b, 0.35, WATT_O2, 0.25, true)?;
    let phi2 = angle_of(sub(c, WATT_O2));
    let e = add(WATT_O2, rot(phi2, WATT_E));
    let f = circles(e, 0.30, WATT_O3, 0.20, true)?;
    Some(stack(&[
        pose_of(&m.links[0], [0.0, 0.0], theta),
        pose_of(&m.links[1], b, angle_of(sub(c, b))),
        pose_of(&m.links[2], WATT_O2, phi2),
        pose_of(&m.links[3], e, angle_of(sub(f, e))),
        pose_of(&m.links[4], WATT_O3, angle_of(sub(f, WATT_O3))),
    ]))
}
