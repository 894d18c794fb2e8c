//! Planar recursive Newton–Euler inverse dynamics for open chains and branched trees.
//!
//! Coordinates: one per tree joint, in the order of `joints` (revolute: rad, prismatic: units of
//! `|axis|`). Everything is computed in world coordinates:
//!
//! - forward pass (parents first): absolute angle φ, angular velocity ω and acceleration α, the
//!   frame origin's position, velocity and acceleration, then the COG's;
//! - backward pass (children first): the force `f_j` and moment `n_j` (about the child frame
//!   origin) that joint j's parent exerts on its child, `f_j = m(a_G − g) + Σ f_k`,
//!   `n_j = I α + (p_G − o)×m(a_G − g) + Σ (n_k + (o_k − o)×f_k)` over the child joints k;
//! - `τ_j = n_j` (revolute, positive CCW) or `τ_j = f_j·u_j` (prismatic, `u_j` the axis in world
//!   coordinates): the effort the joint's actuator applies to its distal link.
#![allow(dead_code)]

use super::model::*;
use nalgebra::{DMatrix, DVector};

/// A planar tree mechanism (every link is the child of exactly one joint).
#[derive(Clone, Debug)]
pub struct RefTree {
    pub links: Vec<RefLink>,
    pub joints: Vec<RefJoint>,
    pub gravity: V2,
    /// Joint indices, parents before children.
    order: Vec<usize>,
    /// For each link, the joints whose parent it is.
    child_joints: Vec<Vec<usize>>,
}

/// World-frame kinematics of one link.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LinkState {
    pub phi: f64,
    pub omega: f64,
    pub alpha: f64,
    pub origin: V2,
    pub origin_vel: V2,
    pub origin_acc: V2,
    pub cog: V2,
    pub cog_vel: V2,
    pub cog_acc: V2,
}

/// What a joint's parent exerts on its child, world frame: `force` at the child frame origin and
/// `moment` about that origin (actuator effort included).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointWrench {
    pub force: V2,
    pub moment: f64,
}

impl RefTree {
    /// Validates the tree (one joint per link, indices in range, no cycle) and orders it.
    pub fn new(links: Vec<RefLink>, joints: Vec<RefJoint>, gravity: V2) -> Self {
        let n = links.len();
        assert_eq!(joints.len(), n, "a tree has exactly one joint per link");
        let mut has_joint = vec![false; n];
        for jt in &joints {
            assert!(jt.child < n, "child link out of range");
            assert!(!has_joint[jt.child], "link {} has two joints", jt.child);
            has_joint[jt.child] = true;
            if let Some(p) = jt.parent {
                assert!(p < n && p != jt.child, "bad parent of link {}", jt.child);
            }
        }
        let mut placed = vec![false; n];
        let mut order = Vec::with_capacity(n);
        while order.len() < n {
            let before = order.len();
            for (j, jt) in joints.iter().enumerate() {
                if !placed[jt.child] && jt.parent.is_none_or(|p| placed[p]) {
                    placed[jt.child] = true;
                    order.push(j);
                }
            }
            assert!(order.len() > before, "the joints contain a cycle");
        }
        let mut child_joints = vec![Vec::new(); n];
        for (j, jt) in joints.iter().enumerate() {
            if let Some(p) = jt.parent {
                child_joints[p].push(j);
            }
        }
        RefTree {
            links,
            joints,
            gravity,
            order,
            child_joints,
        }
    }

    /// Number of joint coordinates (= number of links).
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// World axis of prismatic joint `j` (unnormalised), from the parent's angle.
    fn axis_world(&self, j: usize, parent_phi: f64) -> V2 {
        match self.joints[j].kind {
            RefJointKind::Prismatic { axis } => rot(parent_phi + self.joints[j].angle, axis),
            RefJointKind::Revolute => [0.0, 0.0],
        }
    }

    /// Forward pass: world kinematics of every link (indexed by link).
    pub fn link_states(&self, q: &[f64], qd: &[f64], qdd: &[f64]) -> Vec<LinkState> {
        let n = self.dof();
        assert!(q.len() == n && qd.len() == n && qdd.len() == n);
        let mut st = vec![LinkState::default(); n];
        for &j in &self.order {
            let jt = &self.joints[j];
            let p = jt.parent.map(|p| st[p]).unwrap_or_default();
            let r = rot(p.phi, jt.at);
            let o_j = add(p.origin, r);
            let v_j = add(p.origin_vel, scale(p.omega, perp(r)));
            let a_j = add(
                p.origin_acc,
                sub(scale(p.alpha, perp(r)), scale(p.omega * p.omega, r)),
            );
            let mut s = LinkState::default();
            match jt.kind {
                RefJointKind::Revolute => {
                    s.phi = p.phi + jt.angle + q[j];
                    s.omega = p.omega + qd[j];
                    s.alpha = p.alpha + qdd[j];
                    s.origin = o_j;
                    s.origin_vel = v_j;
                    s.origin_acc = a_j;
                }
                RefJointKind::Prismatic { .. } => {
                    let u = self.axis_world(j, p.phi);
                    let d = scale(q[j], u);
                    s.phi = p.phi + jt.angle;
                    s.omega = p.omega;
                    s.alpha = p.alpha;
                    s.origin = add(o_j, d);
                    s.origin_vel = add(add(v_j, scale(p.omega, perp(d))), scale(qd[j], u));
                    // a = a_j + α×d − ω²d + 2ω×(θ̇u) + θ̈u
                    s.origin_acc = add(
                        add(
                            a_j,
                            sub(scale(p.alpha, perp(d)), scale(p.omega * p.omega, d)),
                        ),
                        add(scale(2.0 * p.omega * qd[j], perp(u)), scale(qdd[j], u)),
                    );
                }
            }
            let rc = rot(s.phi, self.links[jt.child].cog);
            s.cog = add(s.origin, rc);
            s.cog_vel = add(s.origin_vel, scale(s.omega, perp(rc)));
            s.cog_acc = add(
                s.origin_acc,
                sub(scale(s.alpha, perp(rc)), scale(s.omega * s.omega, rc)),
            );
            st[jt.child] = s;
        }
        st
    }

    /// Backward pass with an explicit gravity vector: wrench of every joint (indexed by joint).
    pub fn joint_wrenches_with_gravity(
        &self,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        gravity: V2,
    ) -> Vec<JointWrench> {
        let st = self.link_states(q, qd, qdd);
        let mut wr = vec![JointWrench::default(); self.dof()];
        for &j in self.order.iter().rev() {
            let c = self.joints[j].child;
            let link = &self.links[c];
            let s = &st[c];
            let f_in = scale(link.mass, sub(s.cog_acc, gravity));
            let mut f = f_in;
            let mut n = link.inertia * s.alpha + cross(sub(s.cog, s.origin), f_in);
            for &k in &self.child_joints[c] {
                let ck = self.joints[k].child;
                f = add(f, wr[k].force);
                n += wr[k].moment + cross(sub(st[ck].origin, s.origin), wr[k].force);
            }
            wr[j] = JointWrench {
                force: f,
                moment: n,
            };
        }
        wr
    }

    /// Joint wrenches under the model's gravity.
    pub fn joint_wrenches(&self, q: &[f64], qd: &[f64], qdd: &[f64]) -> Vec<JointWrench> {
        self.joint_wrenches_with_gravity(q, qd, qdd, self.gravity)
    }

    /// RNEA with an explicit gravity vector.
    pub fn rnea_with_gravity(&self, q: &[f64], qd: &[f64], qdd: &[f64], gravity: V2) -> Vec<f64> {
        let wr = self.joint_wrenches_with_gravity(q, qd, qdd, gravity);
        let st = self.link_states(q, qd, qdd);
        (0..self.dof())
            .map(|j| match self.joints[j].kind {
                RefJointKind::Revolute => wr[j].moment,
                RefJointKind::Prismatic { .. } => {
                    let pphi = self.joints[j].parent.map_or(0.0, |p| st[p].phi);
                    dot(wr[j].force, self.axis_world(j, pphi))
                }
            })
            .collect()
    }

    /// Inverse dynamics `τ(q, q̇, q̈)` under the model's gravity, one effort per joint.
    pub fn inverse_dynamics(&self, q: &[f64], qd: &[f64], qdd: &[f64]) -> Vec<f64> {
        self.rnea_with_gravity(q, qd, qdd, self.gravity)
    }

    /// Joint-space mass matrix: column k = RNEA(q, 0, e_k) without gravity.
    pub fn mass_matrix(&self, q: &[f64]) -> DMatrix<f64> {
        let n = self.dof();
        let zero = vec![0.0; n];
        let mut h = DMatrix::zeros(n, n);
        for k in 0..n {
            let mut e = vec![0.0; n];
            e[k] = 1.0;
            let col = self.rnea_with_gravity(q, &zero, &e, [0.0, 0.0]);
            for i in 0..n {
                h[(i, k)] = col[i];
            }
        }
        h
    }

    /// Bias `B(q, q̇)` = RNEA(q, q̇, 0) with gravity (Coriolis, centrifugal and gravity terms).
    pub fn bias(&self, q: &[f64], qd: &[f64]) -> DVector<f64> {
        let zero = vec![0.0; self.dof()];
        DVector::from_vec(self.inverse_dynamics(q, qd, &zero))
    }

    /// Gravity torques `RNEA(q, 0, 0)`.
    pub fn gravity_torques(&self, q: &[f64]) -> DVector<f64> {
        let zero = vec![0.0; self.dof()];
        DVector::from_vec(self.inverse_dynamics(q, &zero, &zero))
    }

    /// Kinetic energy `Σ ½ m |v_G|² + ½ I ω²`.
    pub fn kinetic_energy(&self, q: &[f64], qd: &[f64]) -> f64 {
        let zero = vec![0.0; self.dof()];
        let st = self.link_states(q, qd, &zero);
        st.iter()
            .zip(&self.links)
            .map(|(s, l)| {
                0.5 * l.mass * dot(s.cog_vel, s.cog_vel) + 0.5 * l.inertia * s.omega.powi(2)
            })
            .sum()
    }

    /// Potential energy `−Σ m g·p_G`.
    pub fn potential_energy(&self, q: &[f64]) -> f64 {
        let zero = vec![0.0; self.dof()];
        let st = self.link_states(q, &zero, &zero);
        st.iter()
            .zip(&self.links)
            .map(|(s, l)| -l.mass * dot(self.gravity, s.cog))
            .sum()
    }

    /// Total energy `T + V`.
    pub fn energy(&self, q: &[f64], qd: &[f64]) -> f64 {
        self.kinetic_energy(q, qd) + self.potential_energy(q)
    }

    /// Absolute COG pose `[x, y, φ]` of every link (φ unwrapped: the sum of joint angles).
    pub fn cog_poses(&self, q: &[f64]) -> Vec<[f64; 3]> {
        let zero = vec![0.0; self.dof()];
        self.link_states(q, &zero, &zero)
            .iter()
            .map(|s| [s.cog[0], s.cog[1], s.phi])
            .collect()
    }

    /// COG velocities `[ẋ, ẏ, φ̇]` of every link.
    pub fn cog_velocities(&self, q: &[f64], qd: &[f64]) -> Vec<[f64; 3]> {
        let zero = vec![0.0; self.dof()];
        self.link_states(q, qd, &zero)
            .iter()
            .map(|s| [s.cog_vel[0], s.cog_vel[1], s.omega])
            .collect()
    }

    /// COG accelerations `[ẍ, ÿ, φ̈]` of every link.
    pub fn cog_accelerations(&self, q: &[f64], qd: &[f64], qdd: &[f64]) -> Vec<[f64; 3]> {
        self.link_states(q, qd, qdd)
            .iter()
            .map(|s| [s.cog_acc[0], s.cog_acc[1], s.alpha])
            .collect()
    }

    /// World position of a point given in `link`'s frame.
    pub fn point_position(&self, q: &[f64], link: usize, local: V2) -> V2 {
        let zero = vec![0.0; self.dof()];
        let s = self.link_states(q, &zero, &zero)[link];
        add(s.origin, rot(s.phi, local))
    }

    /// COG Jacobian `G_i = ∂q_i/∂θ` (3 × dof) of `link`, exact: column k is the COG velocity for
    /// `θ̇ = e_k` (velocity is linear in θ̇).
    pub fn cog_jacobian(&self, q: &[f64], link: usize) -> DMatrix<f64> {
        let n = self.dof();
        let mut g = DMatrix::zeros(3, n);
        for k in 0..n {
            let mut e = vec![0.0; n];
            e[k] = 1.0;
            let v = self.cog_velocities(q, &e)[link];
            for r in 0..3 {
                g[(r, k)] = v[r];
            }
        }
        g
    }

    /// `G_i` by central finite differences of the COG poses with step `h` (error O(h²)).
    pub fn cog_jacobian_fd(&self, q: &[f64], link: usize, h: f64) -> DMatrix<f64> {
        let n = self.dof();
        let mut g = DMatrix::zeros(3, n);
        for k in 0..n {
            let mut qp = q.to_vec();
            let mut qm = q.to_vec();
            qp[k] += h;
            qm[k] -= h;
            let pp = self.cog_poses(&qp)[link];
            let pm = self.cog_poses(&qm)[link];
            for r in 0..3 {
                g[(r, k)] = (pp[r] - pm[r]) / (2.0 * h);
            }
        }
        g
    }

    /// `Ġ_i(θ, θ̇)` (3 × dof), exact up to rounding: the velocity-product acceleration
    /// `a(θ̇) = Ġθ̇` (forward pass with θ̈ = 0) is a quadratic form `Σ C_kl θ̇_k θ̇_l` with
    /// symmetric `C_kl = ∂²q_i/∂θ_k∂θ_l`, so `Ġ[:, k] = Σ_l C_kl θ̇_l = ½ ∂a/∂θ̇_k
    /// = (a(θ̇ + e_k) − a(θ̇ − e_k)) / 4` (a central difference is exact on a quadratic).
    pub fn cog_jacobian_dot(&self, q: &[f64], qd: &[f64], link: usize) -> DMatrix<f64> {
        let n = self.dof();
        let zero = vec![0.0; n];
        let mut g = DMatrix::zeros(3, n);
        for k in 0..n {
            let mut qp = qd.to_vec();
            let mut qm = qd.to_vec();
            qp[k] += 1.0;
            qm[k] -= 1.0;
            let ap = self.cog_accelerations(q, &qp, &zero)[link];
            let am = self.cog_accelerations(q, &qm, &zero)[link];
            for r in 0..3 {
                g[(r, k)] = (ap[r] - am[r]) / 4.0;
            }
        }
        g
    }
}

/// One sample of [`RefTree::track_quintic`].
#[derive(Clone, Debug, PartialEq)]
pub struct TreeSample {
    pub t: f64,
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub qdd: Vec<f64>,
    pub tau: Vec<f64>,
}

impl RefTree {
    /// Inverse dynamics along quintic rest-to-rest profiles (one `(θ0, θf)` per joint).
    pub fn track_quintic(
        &self,
        profiles: &[(f64, f64)],
        duration: f64,
        times: &[f64],
    ) -> Vec<TreeSample> {
        assert_eq!(profiles.len(), self.dof());
        times
            .iter()
            .map(|&t| {
                let d = super::profile::quintic_all(profiles, duration, t);
                let q: Vec<f64> = d.iter().map(|x| x[0]).collect();
                let qd: Vec<f64> = d.iter().map(|x| x[1]).collect();
                let qdd: Vec<f64> = d.iter().map(|x| x[2]).collect();
                let tau = self.inverse_dynamics(&q, &qd, &qdd);
                TreeSample { t, q, qd, qdd, tau }
            })
            .collect()
    }
}
