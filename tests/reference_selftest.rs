//! Self-tests of the numeric references in `tests/common`, independent of cogdyn: each reference
//! is checked against hand-derived closed forms, against the other reference (RNEA vs absolute
//! coordinates), and against physics identities.
//!
//! Tolerances: closed forms 1e-12 (two-link) / 1e-10 (loops, relative to the largest value);
//! RNEA vs absolute coordinates 1e-10 relative; central finite differences 1e-7…1e-6 relative
//! (4th-order stencil, h = 1e-3 in time for power balance).

mod common;

use common::absolute::*;
use common::mechanisms::*;
use common::model::*;
use common::profile::*;
use common::rnea::*;
use common::rng::XorShift64;
use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;

fn max_abs<'a>(v: impl IntoIterator<Item = &'a f64>) -> f64 {
    v.into_iter().fold(0.0, |m, x| m.max(x.abs()))
}

/// `|a − b|∞ ≤ tol · max(|b|∞, floor)`.
fn assert_close(a: &[f64], b: &[f64], tol: f64, floor: f64, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    let scale = max_abs(b).max(floor);
    let err = a
        .iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    assert!(
        err <= tol * scale,
        "{what}: error {err:e} > {tol:e} × {scale:e}\n  got  {a:?}\n  want {b:?}"
    );
}

fn assert_close_m(a: &DMatrix<f64>, b: &DMatrix<f64>, tol: f64, floor: f64, what: &str) {
    assert_eq!(a.shape(), b.shape(), "{what}: shapes");
    assert_close(a.as_slice(), b.as_slice(), tol, floor, what);
}

/// 4th-order central difference of `f` at `t`.
fn fd4(f: &mut impl FnMut(f64) -> f64, t: f64, h: f64) -> f64 {
    (-f(t + 2.0 * h) + 8.0 * f(t + h) - 8.0 * f(t - h) + f(t - 2.0 * h)) / (12.0 * h)
}

fn drive_of(theta: &[f64], thd: &[f64], thdd: &[f64]) -> Vec<[f64; 3]> {
    (0..theta.len())
        .map(|k| [theta[k], thd[k], thdd[k]])
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Profile

#[test]
fn quintic_profile_values_and_derivatives() {
    let (a, b, t_f) = (0.3, -1.1, 1.7);
    assert_eq!(quintic(a, b, t_f, 0.0), [a, 0.0, 0.0]);
    let end = quintic(a, b, t_f, t_f);
    assert!((end[0] - b).abs() < 1e-15 && end[1].abs() < 1e-15 && end[2].abs() < 1e-13);
    let mid = quintic(a, b, t_f, 0.5 * t_f);
    assert!((mid[0] - 0.5 * (a + b)).abs() < 1e-15);
    assert!((mid[1] - 1.875 * (b - a) / t_f).abs() < 1e-14);
    assert!(mid[2].abs() < 1e-13);
    let h = 1e-3;
    for k in 1..20 {
        let t = k as f64 * t_f / 20.0;
        let [_, v, acc] = quintic(a, b, t_f, t);
        let dv = fd4(&mut |s| quintic(a, b, t_f, s)[0], t, h);
        let da = fd4(&mut |s| quintic(a, b, t_f, s)[1], t, h);
        assert!((dv - v).abs() < 1e-9, "θ̇ at {t}");
        assert!((da - acc).abs() < 1e-8, "θ̈ at {t}");
    }
    let ts = example_times();
    assert_eq!(ts.len(), 101);
    assert_eq!(ts[1], 0.01);
    assert_eq!(ts[100], 1.0);
}

// ---------------------------------------------------------------------------------------------
// RNEA against closed forms

fn two_link(l1: f64, lc1: f64, lc2: f64, m: [f64; 2], inertia: [f64; 2], g: f64) -> RefTree {
    RefTree::new(
        vec![
            RefLink::new(m[0], inertia[0], [lc1, 0.0]),
            RefLink::new(m[1], inertia[1], [lc2, 0.0]),
        ],
        vec![
            RefJoint::revolute(None, 0, [0.0, 0.0]).active(),
            RefJoint::revolute(Some(0), 1, [l1, 0.0]).active(),
        ],
        [0.0, -g],
    )
}

#[test]
fn rnea_matches_textbook_two_link() {
    let mut rng = XorShift64::new(1);
    for _ in 0..200 {
        let (l1, lc1, lc2) = (
            rng.uniform(0.1, 1.0),
            rng.uniform(0.05, 0.5),
            rng.uniform(0.05, 0.5),
        );
        let (m1, m2) = (rng.uniform(0.1, 3.0), rng.uniform(0.1, 3.0));
        let (i1, i2) = (rng.uniform(1e-3, 0.1), rng.uniform(1e-3, 0.1));
        let g = rng.uniform(0.0, 10.0);
        let tree = two_link(l1, lc1, lc2, [m1, m2], [i1, i2], g);
        let q = rng.vec(2, -PI, PI);
        let qd = rng.vec(2, -3.0, 3.0);
        let qdd = rng.vec(2, -5.0, 5.0);
        let (c2, s2) = (q[1].cos(), q[1].sin());
        let h11 = i1 + i2 + m1 * lc1 * lc1 + m2 * (l1 * l1 + lc2 * lc2 + 2.0 * l1 * lc2 * c2);
        let h12 = i2 + m2 * (lc2 * lc2 + l1 * lc2 * c2);
        let h22 = i2 + m2 * lc2 * lc2;
        let hh = m2 * l1 * lc2 * s2;
        let g1 = (m1 * lc1 + m2 * l1) * g * q[0].cos() + m2 * lc2 * g * (q[0] + q[1]).cos();
        let g2 = m2 * lc2 * g * (q[0] + q[1]).cos();
        let b1 = -hh * (2.0 * qd[0] * qd[1] + qd[1] * qd[1]) + g1;
        let b2 = hh * qd[0] * qd[0] + g2;
        let want_h = DMatrix::from_row_slice(2, 2, &[h11, h12, h12, h22]);
        assert_close_m(&tree.mass_matrix(&q), &want_h, 1e-12, 0.0, "H");
        assert_close(tree.bias(&q, &qd).as_slice(), &[b1, b2], 1e-12, h11, "B");
        let tau = [
            h11 * qdd[0] + h12 * qdd[1] + b1,
            h12 * qdd[0] + h22 * qdd[1] + b2,
        ];
        assert_close(&tree.inverse_dynamics(&q, &qd, &qdd), &tau, 1e-12, h11, "τ");
    }
}

#[test]
fn paper_two_link_profile_matches_textbook() {
    // The issue 2 example: θ1, θ2: 0 → π/2 in T = 1 s, sampled at 0, 0.01, …, 1.
    for g in [0.0, 9.81] {
        let tree = paper_two_link(g).tree();
        let samples =
            tree.track_quintic(&[(0.0, PI / 2.0), (0.0, PI / 2.0)], 1.0, &example_times());
        assert_eq!(samples.len(), 101);
        let (l1, lc, m, i) = (0.10, 0.05, 1.54e-2, 1.29e-5);
        for s in &samples {
            let (q, qd, qdd) = (&s.q, &s.qd, &s.qdd);
            let c2 = q[1].cos();
            let h11 = 2.0 * i + m * lc * lc + m * (l1 * l1 + lc * lc + 2.0 * l1 * lc * c2);
            let h12 = i + m * (lc * lc + l1 * lc * c2);
            let h22 = i + m * lc * lc;
            let hh = m * l1 * lc * q[1].sin();
            let g2 = m * lc * g * (q[0] + q[1]).cos();
            let g1 = (m * lc + m * l1) * g * q[0].cos() + g2;
            let tau = [
                h11 * qdd[0] + h12 * qdd[1] - hh * (2.0 * qd[0] * qd[1] + qd[1] * qd[1]) + g1,
                h12 * qdd[0] + h22 * qdd[1] + hh * qd[0] * qd[0] + g2,
            ];
            assert_close(&s.tau, &tau, 1e-12, 1e-6, "two-link τ");
        }
    }
}

#[test]
fn cog_jacobians_match_paper_eqs_26_to_35() {
    let tree = paper_two_link(0.0).tree();
    let (l1, lg1, lg2) = (0.10, 0.05, 0.05);
    let mut rng = XorShift64::new(2);
    for _ in 0..100 {
        let q = rng.vec(2, -PI, PI);
        let qd = rng.vec(2, -3.0, 3.0);
        let (s1, c1) = q[0].sin_cos();
        let (s12, c12) = (q[0] + q[1]).sin_cos();
        let w12 = qd[0] + qd[1];
        let g1 = DMatrix::from_row_slice(3, 2, &[-lg1 * s1, 0.0, lg1 * c1, 0.0, 1.0, 0.0]);
        let g2 = DMatrix::from_row_slice(
            3,
            2,
            &[
                -lg2 * s12 - l1 * s1,
                -lg2 * s12,
                lg2 * c12 + l1 * c1,
                lg2 * c12,
                1.0,
                1.0,
            ],
        );
        let g1d = DMatrix::from_row_slice(
            3,
            2,
            &[-lg1 * qd[0] * c1, 0.0, -lg1 * qd[0] * s1, 0.0, 0.0, 0.0],
        );
        // K12 with the dot the paper's eq. 33 drops.
        let g2d = DMatrix::from_row_slice(
            3,
            2,
            &[
                -lg2 * w12 * c12 - qd[0] * l1 * c1,
                -lg2 * w12 * c12,
                -lg2 * w12 * s12 - qd[0] * l1 * s1,
                -lg2 * w12 * s12,
                0.0,
                0.0,
            ],
        );
        assert_close_m(&tree.cog_jacobian(&q, 0), &g1, 1e-12, 1.0, "G1");
        assert_close_m(&tree.cog_jacobian(&q, 1), &g2, 1e-12, 1.0, "G2");
        assert_close_m(&tree.cog_jacobian_dot(&q, &qd, 0), &g1d, 1e-12, 1.0, "Ġ1");
        assert_close_m(&tree.cog_jacobian_dot(&q, &qd, 1), &g2d, 1e-12, 1.0, "Ġ2");
        assert_close_m(
            &tree.cog_jacobian_fd(&q, 1, 1e-6),
            &g2,
            1e-9,
            1.0,
            "G2 by FD",
        );
    }
}

#[test]
fn cog_jacobians_agree_with_finite_differences_on_trees() {
    let mut rng = XorShift64::new(3);
    for mech in [three_link_prismatic(), branched_tree()] {
        let tree = mech.tree();
        let n = tree.dof();
        for _ in 0..20 {
            let q = rng.vec(n, -1.0, 1.0);
            let qd = rng.vec(n, -2.0, 2.0);
            for link in 0..n {
                let g = tree.cog_jacobian(&q, link);
                assert_close_m(&tree.cog_jacobian_fd(&q, link, 1e-6), &g, 1e-8, 1.0, "G FD");
                // Ġ by a central difference in time of G along θ + tθ̇.
                let h = 1e-5;
                let qp: Vec<f64> = (0..n).map(|k| q[k] + h * qd[k]).collect();
                let qm: Vec<f64> = (0..n).map(|k| q[k] - h * qd[k]).collect();
                let gd_fd =
                    (tree.cog_jacobian(&qp, link) - tree.cog_jacobian(&qm, link)) / (2.0 * h);
                let gd = tree.cog_jacobian_dot(&q, &qd, link);
                assert_close_m(&gd, &gd_fd, 1e-7, 1.0, "Ġ FD");
                // q̇ = Gθ̇ and q̈ = Gθ̈ + Ġθ̇.
                let qdd = rng.vec(n, -3.0, 3.0);
                let acc = tree.cog_accelerations(&q, &qd, &qdd)[link];
                let want = &g * DVector::from_vec(qdd) + &gd * DVector::from_vec(qd.clone());
                assert_close(&acc, want.as_slice(), 1e-12, 1.0, "q̈ = Gθ̈ + Ġθ̇");
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// RNEA against the absolute-coordinate method

fn random_link(rng: &mut XorShift64) -> RefLink {
    RefLink::new(
        rng.uniform(0.2, 2.0),
        rng.uniform(1e-3, 5e-2),
        [rng.uniform(-0.1, 0.3), rng.uniform(-0.1, 0.1)],
    )
}

fn random_joint(
    rng: &mut XorShift64,
    parent: Option<usize>,
    child: usize,
    prismatic: bool,
) -> RefJoint {
    let at = [rng.uniform(-0.1, 0.4), rng.uniform(-0.1, 0.1)];
    let j = if prismatic {
        let axis = rot(rng.uniform(-PI, PI), [rng.uniform(0.5, 2.0), 0.0]);
        RefJoint::prismatic(parent, child, at, axis)
    } else {
        RefJoint::revolute(parent, child, at)
    };
    j.with_angle(rng.uniform(-PI, PI)).active()
}

fn random_three_link(rng: &mut XorShift64) -> RefMechanism {
    RefMechanism {
        links: (0..3).map(|_| random_link(rng)).collect(),
        joints: vec![
            random_joint(rng, None, 0, false),
            random_joint(rng, Some(0), 1, true),
            random_joint(rng, Some(1), 2, false),
        ],
        loops: vec![],
        gravity: [rng.uniform(-3.0, 3.0), rng.uniform(-10.0, -5.0)],
    }
}

/// Root link with two 2-link branches; joint kinds random (each branch joint prismatic with
/// probability ½).
fn random_branched(rng: &mut XorShift64) -> RefMechanism {
    let parents = [None, Some(0), Some(1), Some(0), Some(3)];
    let mut joints = Vec::new();
    for (c, &p) in parents.iter().enumerate() {
        let prismatic = c > 0 && rng.coin();
        joints.push(random_joint(rng, p, c, prismatic));
    }
    RefMechanism {
        links: (0..5).map(|_| random_link(rng)).collect(),
        joints,
        loops: vec![],
        gravity: [rng.uniform(-3.0, 3.0), rng.uniform(-10.0, -5.0)],
    }
}

/// The same mechanism with tree joints `cut` turned into loop-closing joints.
fn with_cut_joints(mech: &RefMechanism, cut: &[usize]) -> RefMechanism {
    let mut m = mech.clone();
    m.joints.clear();
    for (j, jt) in mech.joints.iter().enumerate() {
        if !cut.contains(&j) {
            m.joints.push(*jt);
            continue;
        }
        m.loops.push(RefLoopJoint {
            a: jt.parent,
            at_a: jt.at,
            b: Some(jt.child),
            at_b: [0.0, 0.0],
            angle: jt.angle,
            kind: match jt.kind {
                RefJointKind::Revolute => RefJointKind::Revolute,
                RefJointKind::Prismatic { axis } => RefJointKind::Prismatic {
                    axis: rot(jt.angle, axis),
                },
            },
            active: jt.active,
        });
    }
    m
}

fn random_state(rng: &mut XorShift64, tree: &RefTree) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let q = tree
        .joints
        .iter()
        .map(|j| match j.kind {
            RefJointKind::Revolute => rng.uniform(-PI, PI),
            RefJointKind::Prismatic { .. } => rng.uniform(-0.5, 0.5),
        })
        .collect();
    (
        q,
        rng.vec(tree.dof(), -2.0, 2.0),
        rng.vec(tree.dof(), -4.0, 4.0),
    )
}

/// Checks RNEA against the absolute method on `mech` (all joints active), at one random state,
/// with the absolute model built from the tree and from the tree with `cut` joints as loops.
fn compare_rnea_absolute(rng: &mut XorShift64, mech: &RefMechanism, cut: &[usize]) {
    let tree = mech.tree();
    let (q, qd, qdd) = random_state(rng, &tree);
    let tau = tree.inverse_dynamics(&q, &qd, &qdd);
    let wrench = tree.joint_wrenches(&q, &qd, &qdd);
    let states = tree.link_states(&q, &qd, &qdd);
    let poses = tree.cog_poses(&q);
    let mut guess = DVector::from_iterator(3 * poses.len(), poses.iter().flatten().copied());
    for x in guess.iter_mut() {
        *x += rng.uniform(-1e-3, 1e-3);
    }
    let force_scale = wrench
        .iter()
        .map(|w| max_abs(&w.force).max(w.moment.abs()))
        .fold(0.0, f64::max);
    for variant in [mech.clone(), with_cut_joints(mech, cut)] {
        let abs = variant.absolute();
        // Driving-row order: remaining tree joints, then the cut ones.
        let order: Vec<usize> = (0..tree.dof())
            .filter(|j| !cut.contains(j) || variant.loops.is_empty())
            .chain(if variant.loops.is_empty() {
                vec![]
            } else {
                cut.to_vec()
            })
            .collect();
        let pick = |v: &[f64]| order.iter().map(|&j| v[j]).collect::<Vec<f64>>();
        let st = abs
            .solve_motion(&guess, &drive_of(&pick(&q), &pick(&qd), &pick(&qdd)))
            .expect("tree assembles");
        let dy = abs.inverse_dynamics(&st, None).expect("inverse dynamics");
        assert_close(&dy.tau, &pick(&tau), 1e-10, 0.0, "τ absolute vs RNEA");
        // Same COG poses and accelerations.
        let acc = tree.cog_accelerations(&q, &qd, &qdd);
        for (i, p) in poses.iter().enumerate() {
            assert_close(&st.q.as_slice()[3 * i..3 * i + 3], p, 1e-12, 1.0, "pose");
            assert_close(
                &st.qdd.as_slice()[3 * i..3 * i + 3],
                &acc[i],
                1e-10,
                1.0,
                "q̈",
            );
        }
        // Joint reactions: RNEA's parent-on-child wrench minus the actuator effort.
        for (k, &j) in order.iter().enumerate() {
            let jt = &tree.joints[j];
            let r = if k < variant.joints.len() {
                dy.reactions_tree[k]
            } else {
                dy.reactions_loop[k - variant.joints.len()]
            };
            let mut f = r.force;
            let mut n = r.moment;
            match jt.kind {
                RefJointKind::Revolute => n += dy.tau[k],
                RefJointKind::Prismatic { axis } => {
                    let pphi = jt.parent.map_or(0.0, |p| states[p].phi);
                    let u = rot(pphi + jt.angle, axis);
                    f = add(f, scale(dy.tau[k] / dot(u, u), u));
                }
            }
            assert_close(
                &[f[0], f[1], n],
                &[wrench[j].force[0], wrench[j].force[1], wrench[j].moment],
                1e-10,
                force_scale,
                "joint wrench",
            );
            assert_close(
                &r.point,
                &states[jt.child].origin,
                1e-12,
                1.0,
                "reaction point",
            );
        }
        // Joint coordinates read back.
        let jc = abs.joint_coords(&st.q);
        let jr = abs.joint_rates(&st.q, &st.qd);
        let ja = abs.joint_accels(&st.q, &st.qd, &st.qdd);
        let all = |v: &JointValues| [v.tree.clone(), v.loops.clone()].concat();
        assert_close(&all(&jc), &pick(&q), 1e-12, 1.0, "joint coordinates");
        assert_close(&all(&jr), &pick(&qd), 1e-12, 1.0, "joint rates");
        assert_close(&all(&ja), &pick(&qdd), 1e-10, 1.0, "joint accelerations");
        // Reduced dynamics H = GᵀMG, B = Gᵀ(MĠθ̇ − Q) against RNEA's.
        let (h, b) = abs.reduced_dynamics(&st.q, &pick(&qd)).expect("reduced");
        let hr = tree.mass_matrix(&q);
        let br = tree.bias(&q, &qd);
        let hp = DMatrix::from_fn(order.len(), order.len(), |r, c| hr[(order[r], order[c])]);
        assert_close_m(&h, &hp, 1e-10, 0.0, "H absolute vs RNEA");
        assert_close(
            b.as_slice(),
            &pick(br.as_slice()),
            1e-10,
            max_abs(&tau),
            "B",
        );
        // Energies.
        let t_abs = abs.kinetic_energy(&st.qd);
        let t_rnea = tree.kinetic_energy(&q, &qd);
        assert!((t_abs - t_rnea).abs() <= 1e-12 * t_rnea.max(1.0), "T");
        let v_abs = abs.potential_energy(&st.q);
        let v_rnea = tree.potential_energy(&q);
        assert!((v_abs - v_rnea).abs() <= 1e-12 * v_rnea.abs().max(1.0), "V");
        // Ġ of the absolute method against RNEA's, link by link.
        let gd = abs.cog_jacobian_dot(&st.q, &pick(&qd)).expect("Ġ");
        for link in 0..tree.dof() {
            let gr = tree.cog_jacobian_dot(&q, &qd, link);
            let grp = DMatrix::from_fn(3, order.len(), |r, c| gr[(r, order[c])]);
            assert_close_m(&gd.rows(3 * link, 3).into_owned(), &grp, 1e-9, 1.0, "Ġ");
        }
    }
}

#[test]
fn rnea_matches_absolute_on_three_link_prismatic_arm() {
    let mut rng = XorShift64::new(4);
    for _ in 0..10 {
        compare_rnea_absolute(&mut rng, &three_link_prismatic(), &[1, 2]);
    }
    for _ in 0..40 {
        let mech = random_three_link(&mut rng);
        compare_rnea_absolute(&mut rng, &mech, &[1, 2]);
    }
}

#[test]
fn rnea_matches_absolute_on_branched_tree() {
    let mut rng = XorShift64::new(5);
    for _ in 0..10 {
        compare_rnea_absolute(&mut rng, &branched_tree(), &[2, 3]);
    }
    for _ in 0..40 {
        let mech = random_branched(&mut rng);
        compare_rnea_absolute(&mut rng, &mech, &[1, 4]);
    }
}

#[test]
fn mass_matrix_is_spd_and_the_hessian_of_kinetic_energy() {
    let mut rng = XorShift64::new(6);
    for _ in 0..30 {
        let mech = if rng.coin() {
            random_three_link(&mut rng)
        } else {
            random_branched(&mut rng)
        };
        let tree = mech.tree();
        let n = tree.dof();
        let (q, _, _) = random_state(&mut rng, &tree);
        let h = tree.mass_matrix(&q);
        let asym = (&h - h.transpose()).amax();
        assert!(asym <= 1e-14 * h.amax(), "H not symmetric: {asym:e}");
        assert!(h.clone().cholesky().is_some(), "H not positive definite");
        let ke = |v: &[f64]| tree.kinetic_energy(&q, v);
        for i in 0..n {
            for j in 0..n {
                let mut ei = vec![0.0; n];
                let mut ej = vec![0.0; n];
                let mut eij = vec![0.0; n];
                ei[i] = 1.0;
                ej[j] = 1.0;
                eij[i] += 1.0;
                eij[j] += 1.0;
                // T is quadratic: H_ij = T(e_i + e_j) − T(e_i) − T(e_j) (halved on the diagonal).
                let want = if i == j {
                    2.0 * ke(&ei)
                } else {
                    ke(&eij) - ke(&ei) - ke(&ej)
                };
                assert!((h[(i, j)] - want).abs() <= 1e-12 * h.amax(), "H = ∂²T/∂θ̇²");
            }
        }
        // Gravity torques are ∂V/∂θ.
        let gt = tree.gravity_torques(&q);
        for k in 0..n {
            let dv = fd4(
                &mut |s| {
                    let mut qq = q.clone();
                    qq[k] = s;
                    tree.potential_energy(&qq)
                },
                q[k],
                1e-3,
            );
            assert!((dv - gt[k]).abs() <= 1e-8 * gt.amax().max(1.0), "∂V/∂θ");
        }
    }
}

#[test]
fn power_balance_on_trees() {
    let mut rng = XorShift64::new(7);
    for mech in [
        three_link_prismatic(),
        branched_tree(),
        random_branched(&mut rng),
    ] {
        let tree = mech.tree();
        let n = tree.dof();
        let profiles: Vec<(f64, f64)> = (0..n)
            .map(|_| (rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0)))
            .collect();
        let state = |t: f64| {
            let d = quintic_all(&profiles, 1.0, t);
            (
                d.iter().map(|x| x[0]).collect::<Vec<f64>>(),
                d.iter().map(|x| x[1]).collect::<Vec<f64>>(),
                d.iter().map(|x| x[2]).collect::<Vec<f64>>(),
            )
        };
        let mut worst = 0.0f64;
        let mut p_max = 0.0f64;
        for k in 5..=95 {
            let t = k as f64 / 100.0;
            let (q, qd, qdd) = state(t);
            let tau = tree.inverse_dynamics(&q, &qd, &qdd);
            let p: f64 = tau.iter().zip(&qd).map(|(a, b)| a * b).sum();
            let de = fd4(
                &mut |s| {
                    let (q, qd, _) = state(s);
                    tree.energy(&q, &qd)
                },
                t,
                1e-3,
            );
            worst = worst.max((p - de).abs());
            p_max = p_max.max(p.abs());
        }
        assert!(
            worst <= 1e-7 * p_max,
            "τ·θ̇ vs dE/dt: {worst:e} (max |P| {p_max:e})"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Absolute method: analytic Φ_q and γ

/// A model exercising every pair type: revolute ground–link and link–link, prismatic
/// link–link (non-unit axis, angle offset), ground–link and link–ground; arbitrary (not
/// assembled) states are fine for derivative checks.
fn all_pairs_model() -> AbsModel {
    let links = vec![
        RefLink::new(1.0, 0.01, [0.1, 0.02]),
        RefLink::new(0.7, 0.02, [0.05, -0.03]),
        RefLink::new(0.4, 0.005, [0.0, 0.0]),
    ];
    let joints = vec![
        RefJoint::revolute(None, 0, [0.1, -0.2])
            .with_angle(0.3)
            .active(),
        RefJoint::prismatic(Some(0), 1, [0.3, 0.05], [1.5, 0.4])
            .with_angle(-0.7)
            .active(),
        RefJoint::revolute(Some(1), 2, [0.2, 0.1]).with_angle(1.1),
    ];
    let loops = vec![
        RefLoopJoint::prismatic(None, [0.2, 0.3], Some(2), [0.05, 0.02], [0.3, 0.9], 0.4).active(),
        RefLoopJoint::prismatic(Some(2), [0.1, 0.0], None, [0.4, -0.1], [0.8, -0.2], -0.2),
        RefLoopJoint::revolute(Some(0), [0.25, 0.1], Some(1), [0.1, 0.1]).active(),
        RefLoopJoint::revolute(Some(1), [0.25, 0.1], None, [0.1, 0.5]),
    ];
    AbsModel::new(links, joints, loops, [0.3, -9.81])
}

#[test]
fn constraint_jacobian_and_gamma_match_finite_differences() {
    let abs = all_pairs_model();
    let n = abs.n_coords();
    let na = abs.n_active();
    let mut rng = XorShift64::new(8);
    for _ in 0..50 {
        let q = DVector::from_vec(rng.vec(n, -1.0, 1.0));
        let qd = DVector::from_vec(rng.vec(n, -2.0, 2.0));
        let theta = rng.vec(na, -1.0, 1.0);
        let thdd = rng.vec(na, -3.0, 3.0);
        let jac = abs.jacobian(&q);
        let h = 1e-6;
        for k in 0..n {
            let mut qp = q.clone();
            let mut qm = q.clone();
            qp[k] += h;
            qm[k] -= h;
            let col = (abs.residual(&qp, &theta) - abs.residual(&qm, &theta)) / (2.0 * h);
            assert_close(col.as_slice(), jac.column(k).as_slice(), 1e-8, 1.0, "Φ_q");
        }
        // γ = −d/ds[Φ_q(q + s q̇) q̇] + θ̈ on driving rows.
        let h = 1e-5;
        let jp = abs.jacobian(&(&q + &qd * h));
        let jm = abs.jacobian(&(&q - &qd * h));
        let mut want = -((jp - jm) * &qd) / (2.0 * h);
        let nj = abs.n_joint_rows();
        for j in 0..na {
            want[nj + j] += thdd[j];
        }
        let gamma = abs.gamma(&q, &qd, &thdd);
        assert_close(gamma.as_slice(), want.as_slice(), 1e-7, 1.0, "γ");
        // Joint rates are the Jacobian rows times q̇; accelerations add the c term.
        let qdd = DVector::from_vec(rng.vec(n, -3.0, 3.0));
        let coord = |qq: &DVector<f64>| {
            let v = abs.joint_coords(qq);
            [v.tree, v.loops].concat()
        };
        let rates = abs.joint_rates(&q, &qd);
        let rates = [rates.tree, rates.loops].concat();
        let fd: Vec<f64> = coord(&(&q + &qd * h))
            .iter()
            .zip(coord(&(&q - &qd * h)))
            .map(|(a, b)| (a - b) / (2.0 * h))
            .collect();
        assert_close(&rates, &fd, 1e-7, 1.0, "joint rates");
        // θ̈ along q(s) = q + s q̇ + s²/2 q̈.
        let path = |s: f64| &q + &qd * s + &qdd * (0.5 * s * s);
        let acc = abs.joint_accels(&q, &qd, &qdd);
        let acc = [acc.tree, acc.loops].concat();
        let c0 = coord(&q);
        let fd2: Vec<f64> = coord(&path(1e-4))
            .iter()
            .zip(coord(&path(-1e-4)))
            .zip(&c0)
            .map(|((a, b), c)| (a - 2.0 * c + b) / 1e-8)
            .collect();
        assert_close(&acc, &fd2, 1e-5, 1.0, "joint accelerations");
    }
}

// ---------------------------------------------------------------------------------------------
// Closed loops

/// Power balance τ·θ̇ = dE/dt (4th-order FD in time, h = 1e-3) and kinematic consistency
/// (q̇ and q̈ against FD of q and q̇) along quintic profiles; returns the samples.
fn check_closed_loop_motion(
    abs: &AbsModel,
    guess: &DVector<f64>,
    profiles: &[(f64, f64)],
    weights: Option<&[f64]>,
) -> Vec<Sample> {
    let times = example_times();
    let samples = abs
        .track_quintic(guess, profiles, 1.0, &times, weights)
        .expect("motion tracks");
    let h = 1e-3;
    let mut worst_p = 0.0f64;
    let mut p_max = 0.0f64;
    for s in samples
        .iter()
        .step_by(2)
        .filter(|s| s.t >= 0.02 && s.t <= 0.98)
    {
        let at = |t: f64| {
            abs.solve_motion(&s.state.q, &quintic_all(profiles, 1.0, t))
                .expect("neighbour assembles")
        };
        let p: f64 = s
            .dynamics
            .tau
            .iter()
            .zip(&s.drive)
            .map(|(a, d)| a * d[1])
            .sum();
        let de = fd4(&mut |t| abs.energy(&at(t)), s.t, h);
        worst_p = worst_p.max((p - de).abs());
        p_max = p_max.max(p.abs());
        let (sp, sm) = (at(s.t + 1e-5), at(s.t - 1e-5));
        let qd_fd = (&sp.q - &sm.q) / 2e-5;
        let qdd_fd = (&sp.qd - &sm.qd) / 2e-5;
        assert_close(
            qd_fd.as_slice(),
            s.state.qd.as_slice(),
            1e-7,
            1e-3,
            "q̇ vs FD",
        );
        assert_close(
            qdd_fd.as_slice(),
            s.state.qdd.as_slice(),
            1e-6,
            1e-2,
            "q̈ vs FD",
        );
        let res = abs
            .residual(
                &s.state.q,
                &s.drive.iter().map(|d| d[0]).collect::<Vec<f64>>(),
            )
            .amax();
        assert!(res < 1e-13, "residual {res:e}");
    }
    assert!(
        worst_p <= 1e-7 * p_max,
        "τ·θ̇ vs dE/dt: {worst_p:e} (max |P| {p_max:e})"
    );
    samples
}

#[test]
fn four_bar_parallelogram_matches_energy_closed_form() {
    let abs = four_bar().absolute();
    let (th0, thf) = (60f64.to_radians(), 120f64.to_radians());
    let samples = check_closed_loop_motion(&abs, &four_bar_guess(th0 + 0.05), &[(th0, thf)], None);
    let (l, m, i) = (FOUR_BAR_L, FOUR_BAR_M, FOUR_BAR_I);
    // Parallelogram: crank and rocker turn by θ, the coupler translates with B:
    // T = (I + ¾mL²)θ̇², V = 2mgL sin θ, so τ = (2I + 1.5mL²)θ̈ + 2mgL cos θ.
    let want: Vec<f64> = samples
        .iter()
        .map(|s| {
            (2.0 * i + 1.5 * m * l * l) * s.drive[0][2] + 2.0 * m * G * l * s.drive[0][0].cos()
        })
        .collect();
    let got: Vec<f64> = samples.iter().map(|s| s.dynamics.tau[0]).collect();
    assert_close(&got, &want, 1e-10, 0.0, "four-bar τ_D");
    for s in &samples {
        let th = s.drive[0][0];
        let jc = abs.joint_coords(&s.state.q);
        assert_close(&jc.tree, &[th, -th, th], 1e-12, 1.0, "passive angles");
        assert!(
            s.state.q[5].abs() < 1e-13,
            "coupler stays parallel to the ground"
        );
        assert_eq!(abs.mobility(&s.state.q), 1);
        // G of the parallelogram in closed form.
        let g = abs.cog_jacobian(&s.state.q).expect("G");
        let (sn, cs) = th.sin_cos();
        let want_g = [
            -0.5 * l * sn,
            0.5 * l * cs,
            1.0,
            -l * sn,
            l * cs,
            0.0,
            -0.5 * l * sn,
            0.5 * l * cs,
            1.0,
        ];
        assert_close(g.as_slice(), &want_g, 1e-12, 1.0, "four-bar G");
    }
}

#[test]
fn redundant_four_bar_min_norm_torques() {
    let single = four_bar().absolute();
    let double = redundant_four_bar().absolute();
    let (th0, thf) = (60f64.to_radians(), 120f64.to_radians());
    let guess = four_bar_guess(th0);
    let one = single
        .track_quintic(&guess, &[(th0, thf)], 1.0, &example_times(), None)
        .unwrap();
    let two = check_closed_loop_motion(&double, &guess, &[(th0, thf), (th0, thf)], None);
    let w = [1.0, 3.0];
    let two_w = double
        .track_quintic(
            &guess,
            &[(th0, thf), (th0, thf)],
            1.0,
            &example_times(),
            Some(&w),
        )
        .unwrap();
    for ((a, b), c) in one.iter().zip(&two).zip(&two_w) {
        // S = ∂(θ_A, θ_D)/∂θ_D from the single-actuator velocity analysis.
        let qd = single.velocities(&a.state.q, &[1.0]).unwrap();
        let s = [single.joint_rates(&a.state.q, &qd).tree[0], 1.0];
        assert_close(&s, &[1.0, 1.0], 1e-12, 1.0, "parallelogram S");
        let tau1 = a.dynamics.tau[0];
        let tau2 = &b.dynamics.tau;
        // Virtual work: Sᵀτ equals the single actuator's torque for the same motion.
        let st = s[0] * tau2[0] + s[1] * tau2[1];
        assert!(
            (st - tau1).abs() <= 1e-10 * tau1.abs().max(1.0),
            "Sᵀτ = τ_single"
        );
        // Minimum norm: τ = S (SᵀS)⁻¹ τ_single = τ_single/2 each.
        assert_close(tau2, &[0.5 * tau1, 0.5 * tau1], 1e-10, 1.0, "min-norm τ");
        // Weighted: τ = W⁻¹S (SᵀW⁻¹S)⁻¹ τ_single.
        let den = s[0] * s[0] / w[0] + s[1] * s[1] / w[1];
        let want_w = [s[0] / w[0] * tau1 / den, s[1] / w[1] * tau1 / den];
        assert_close(&c.dynamics.tau, &want_w, 1e-10, 1.0, "weighted min-norm τ");
        // Preload direction ∝ (1, −1): null space of Sᵀ.
        let nsp = &b.dynamics.actuator_null_space;
        assert_eq!(nsp.shape(), (2, 1));
        assert!((nsp[0] + nsp[1]).abs() < 1e-12 && (nsp[0].abs() - 0.5f64.sqrt()).abs() < 1e-12);
        // A preload moves nothing: forward dynamics gives the same q̈.
        let st_b = &b.state;
        let pre = [tau2[0] + 0.7 * nsp[0], tau2[1] + 0.7 * nsp[1]];
        let (qdd, _) = double.forward_dynamics(&st_b.q, &st_b.qd, &pre).unwrap();
        assert_close(
            qdd.as_slice(),
            st_b.qdd.as_slice(),
            1e-9,
            1.0,
            "preload moves nothing",
        );
    }
}

#[test]
fn redundant_five_bar_weighted_min_norm_identity() {
    // Five-bar with a third actuator at the left distal joint: S is a general 3×2 matrix.
    let two = five_bar();
    let mut three = two.clone();
    three.joints[1].active = true;
    let (a2, a3) = (two.absolute(), three.absolute());
    let profiles = [
        (120f64.to_radians(), 90f64.to_radians()),
        (60f64.to_radians(), 45f64.to_radians()),
    ];
    let guess = five_bar_guess(profiles[0].0, profiles[1].0).unwrap();
    let samples = a2
        .track_quintic(&guess, &profiles, 1.0, &example_times(), None)
        .unwrap();
    let mut rng = XorShift64::new(9);
    for s in samples.iter().step_by(5) {
        let st = &s.state;
        // The third actuator's prescribed motion: the left distal joint's actual motion.
        let th3 = [
            a2.joint_coords(&st.q).tree[1],
            a2.joint_rates(&st.q, &st.qd).tree[1],
            a2.joint_accels(&st.q, &st.qd, &st.qdd).tree[1],
        ];
        let drive3 = vec![s.drive[0], th3, s.drive[1]]; // active order: joints 0, 1, 2
        let st3 = a3.solve_motion(&st.q, &drive3).unwrap();
        assert_close(
            st3.qdd.as_slice(),
            st.qdd.as_slice(),
            1e-10,
            1.0,
            "same motion",
        );
        // S = ∂(θ_0, θ_1, θ_2)/∂(θ_0, θ_2).
        let mut smat = DMatrix::zeros(3, 2);
        for k in 0..2 {
            let mut e = [0.0; 2];
            e[k] = 1.0;
            let qd = a2.velocities(&st.q, &e).unwrap();
            let r = a2.joint_rates(&st.q, &qd).tree;
            smat[(0, k)] = r[0];
            smat[(1, k)] = r[1];
            smat[(2, k)] = r[2];
        }
        let w = rng.vec(3, 0.2, 5.0);
        let d3 = a3.inverse_dynamics(&st3, Some(&w)).unwrap();
        let tau_ind = DVector::from_vec(s.dynamics.tau.clone());
        let winv = DMatrix::from_diagonal(&DVector::from_iterator(3, w.iter().map(|x| 1.0 / x)));
        let want =
            &winv * &smat * (smat.transpose() * &winv * &smat).try_inverse().unwrap() * &tau_ind;
        assert_close(&d3.tau, want.as_slice(), 1e-9, 0.0, "W⁻¹S(SᵀW⁻¹S)⁻¹τ");
        let back = smat.transpose() * DVector::from_vec(d3.tau.clone());
        assert_close(
            back.as_slice(),
            tau_ind.as_slice(),
            1e-9,
            0.0,
            "Sᵀτ = τ_indep",
        );
        let nsp = &d3.actuator_null_space;
        assert_eq!(nsp.ncols(), 1);
        assert!(
            (smat.transpose() * nsp).amax() < 1e-10,
            "preloads span null(Sᵀ)"
        );
    }
}

#[test]
fn slider_crank_matches_hand_derived_closed_form() {
    let abs = slider_crank().absolute();
    let samples =
        check_closed_loop_motion(&abs, &slider_crank_guess(0.0), &[(0.0, 2.0 * PI)], None);
    let (r, l) = (SLIDER_CRANK_R, SLIDER_CRANK_L);
    let (m1, i1, m2, i2, m3) = (0.5, 1e-4, 1.0, 4e-3, 2.0);
    let mut want_tau = Vec::new();
    let mut got_tau = Vec::new();
    for smp in &samples {
        let [th, thd, thdd] = smp.drive[0];
        let (s, c) = th.sin_cos();
        let rr = (l * l - r * r * s * s).sqrt(); // L cos β
        let k = r * r * s * c;
        let x = r * c + rr;
        let xd = -r * s * thd - k * thd / rr;
        let xdd = -r * c * thd * thd
            - r * s * thdd
            - (r * r * (2.0 * th).cos() * thd * thd + k * thdd) / rr
            - k * k * thd * thd / (rr * rr * rr);
        let beta = (-r * s / l).asin();
        let bd = -r * c * thd / rr;
        let bdd = (r * s * thd * thd - r * c * thdd) / rr - r * c * thd * k * thd / (rr * rr * rr);
        let q = &smp.state;
        assert_close(
            &[q.q[6], q.qd[6], q.qdd[6]],
            &[x, xd, xdd],
            1e-10,
            1.0,
            "slider x",
        );
        assert_close(
            &[q.q[5], q.qd[5], q.qdd[5]],
            &[beta, bd, bdd],
            1e-10,
            1.0,
            "rod angle",
        );
        assert!(
            q.q[7].abs() < 1e-14 && q.q[8].abs() < 1e-14,
            "slider on the x axis"
        );
        // Torque by virtual work with the hand kinematics: τ = Σ J_iᵀ(m a_i − m g) + I ω′ α.
        let (sb, cb) = beta.sin_cos();
        let a1 = [
            0.5 * r * (-c * thd * thd - s * thdd),
            0.5 * r * (-s * thd * thd + c * thdd),
        ];
        let j1 = [-0.5 * r * s, 0.5 * r * c];
        let a2 = [
            r * (-c * thd * thd - s * thdd) + 0.5 * l * (-cb * bd * bd - sb * bdd),
            r * (-s * thd * thd + c * thdd) + 0.5 * l * (-sb * bd * bd + cb * bdd),
        ];
        let bprime = -r * c / rr;
        let j2 = [
            -r * s - 0.5 * l * sb * bprime,
            r * c + 0.5 * l * cb * bprime,
        ];
        let xprime = -r * s - k / rr;
        let g = [0.0, -G];
        let tau = dot(j1, scale(m1, sub(a1, g)))
            + i1 * thdd
            + dot(j2, scale(m2, sub(a2, g)))
            + i2 * bprime * bdd
            + xprime * m3 * xdd;
        want_tau.push(tau);
        got_tau.push(smp.dynamics.tau[0]);
    }
    assert_close(&got_tau, &want_tau, 1e-10, 0.0, "slider-crank τ");
}

#[test]
fn slider_crank_torque_does_not_depend_on_where_the_loop_is_cut() {
    let base = slider_crank();
    let (r, l) = (SLIDER_CRANK_R, SLIDER_CRANK_L);
    // Variant 1: tree ground → crank → rod → slider, loop = prismatic slider on the ground.
    let mut v1 = base.clone();
    v1.joints[2] = RefJoint::revolute(Some(1), 2, [l, 0.0]);
    v1.loops = vec![RefLoopJoint::prismatic(
        None,
        [0.0, 0.0],
        Some(2),
        [0.0, 0.0],
        [1.0, 0.0],
        0.0,
    )];
    // Variant 2: the same loop joint seen from the slider (a = slider, b = ground).
    let mut v2 = v1.clone();
    v2.loops = vec![RefLoopJoint::prismatic(
        Some(2),
        [0.0, 0.0],
        None,
        [0.0, 0.0],
        [1.0, 0.0],
        0.0,
    )];
    let times = example_times();
    let profile = [(0.0, 2.0 * PI)];
    let reference = base
        .absolute()
        .track_quintic(&slider_crank_guess(0.0), &profile, 1.0, &times, None)
        .unwrap();
    for v in [v1, v2] {
        let got = v
            .absolute()
            .track_quintic(&slider_crank_guess(0.0), &profile, 1.0, &times, None)
            .unwrap();
        let a: Vec<f64> = got.iter().map(|s| s.dynamics.tau[0]).collect();
        let b: Vec<f64> = reference.iter().map(|s| s.dynamics.tau[0]).collect();
        assert_close(&a, &b, 1e-10, 0.0, "τ across cuts");
    }
    let _ = r;
}

/// Newton–Euler per link with every reaction and actuator effort applied as documented.
fn assert_free_body_balance(abs: &AbsModel, st: &AbsState, dy: &AbsDynamics) {
    let n = abs.links.len();
    let mut f = vec![[0.0, 0.0]; n];
    let mut mo = vec![0.0; n];
    let mut apply = |side: Option<usize>, sign: f64, force: V2, point: V2, couple: f64| {
        if let Some(i) = side {
            let c = [st.q[3 * i], st.q[3 * i + 1]];
            f[i] = add(f[i], scale(sign, force));
            mo[i] += sign * (cross(sub(point, c), force) + couple);
        }
    };
    let sides: Vec<(Option<usize>, Option<usize>)> = abs
        .joints
        .iter()
        .map(|j| (j.parent, Some(j.child)))
        .chain(abs.loops.iter().map(|j| (j.a, j.b)))
        .collect();
    let reactions: Vec<Reaction> = [dy.reactions_tree.clone(), dy.reactions_loop.clone()].concat();
    for (k, r) in reactions.iter().enumerate() {
        apply(sides[k].1, 1.0, r.force, r.point, r.moment);
        apply(sides[k].0, -1.0, r.force, r.point, r.moment);
    }
    for (k, id) in abs.active_joints().iter().enumerate() {
        let (idx, kind) = match *id {
            JointId::Tree(j) => (j, abs.joints[j].kind),
            JointId::Loop(j) => (abs.joints.len() + j, abs.loops[j].kind),
        };
        let tau = dy.tau[k];
        match kind {
            RefJointKind::Revolute => {
                apply(sides[idx].1, 1.0, [0.0, 0.0], [0.0, 0.0], tau);
                apply(sides[idx].0, -1.0, [0.0, 0.0], [0.0, 0.0], tau);
            }
            RefJointKind::Prismatic { .. } => panic!("revolute actuators only here"),
        }
    }
    let scale_f = abs.links.iter().map(|l| l.mass).sum::<f64>() * 10.0;
    for (i, link) in abs.links.iter().enumerate() {
        let acc = [st.qdd[3 * i], st.qdd[3 * i + 1]];
        let want = scale(link.mass, sub(acc, abs.gravity));
        assert_close(&f[i], &want, 1e-10, scale_f, "Σ F = m(a − g)");
        let alpha = st.qdd[3 * i + 2];
        assert!(
            (mo[i] - link.inertia * alpha).abs() <= 1e-10 * scale_f,
            "Σ M = I α"
        );
    }
}

#[test]
fn joint_reactions_balance_every_link() {
    type Case = (AbsModel, DVector<f64>, Vec<(f64, f64)>);
    let cases: Vec<Case> = vec![
        (
            four_bar().absolute(),
            four_bar_guess(PI / 3.0),
            vec![(PI / 3.0, 2.0 * PI / 3.0)],
        ),
        (
            redundant_four_bar().absolute(),
            four_bar_guess(PI / 3.0),
            vec![(PI / 3.0, 2.0 * PI / 3.0); 2],
        ),
        (
            slider_crank().absolute(),
            slider_crank_guess(0.0),
            vec![(0.0, 2.0 * PI)],
        ),
        (
            five_bar().absolute(),
            five_bar_guess(120f64.to_radians(), 60f64.to_radians()).unwrap(),
            vec![
                (120f64.to_radians(), 90f64.to_radians()),
                (60f64.to_radians(), 45f64.to_radians()),
            ],
        ),
        (
            watt_six_bar().absolute(),
            watt_six_bar_guess(0.0).unwrap(),
            vec![(0.0, 2.0 * PI)],
        ),
    ];
    for (abs, guess, profiles) in cases {
        let samples = abs
            .track_quintic(&guess, &profiles, 1.0, &example_times(), None)
            .unwrap();
        for s in samples.iter().step_by(10) {
            assert_free_body_balance(&abs, &s.state, &s.dynamics);
        }
    }
}

#[test]
fn five_bar_tracks_power_balance_and_round_trips() {
    let abs = five_bar().absolute();
    let profiles = [
        (120f64.to_radians(), 90f64.to_radians()),
        (60f64.to_radians(), 45f64.to_radians()),
    ];
    let guess = five_bar_guess(profiles[0].0, profiles[1].0).unwrap();
    let samples = check_closed_loop_motion(&abs, &guess, &profiles, None);
    for s in &samples {
        let ee = abs.point_position(&s.state.q, 1, [FIVE_BAR_DISTAL, 0.0]);
        assert!(ee[1] > 0.1, "end effector above the base");
        let (qdd, _) = abs
            .forward_dynamics(&s.state.q, &s.state.qd, &s.dynamics.tau)
            .unwrap();
        assert_close(
            qdd.as_slice(),
            s.state.qdd.as_slice(),
            1e-9,
            1.0,
            "forward(inverse)",
        );
        let th: Vec<f64> = s.drive.iter().map(|d| d[1]).collect();
        let (h, b) = abs.reduced_dynamics(&s.state.q, &th).unwrap();
        assert!(
            h.clone().cholesky().is_some(),
            "reduced H positive definite"
        );
        let thdd = DVector::from_iterator(2, s.drive.iter().map(|d| d[2]));
        let tau = h * thdd + b;
        assert_close(tau.as_slice(), &s.dynamics.tau, 1e-10, 0.0, "Hθ̈ + B = τ");
    }
}

#[test]
fn watt_six_bar_assembles_and_balances_power() {
    let abs = watt_six_bar().absolute();
    let guess = watt_six_bar_guess(0.0).unwrap();
    assert_eq!(abs.mobility(&guess), 1);
    assert_eq!(abs.n_joint_rows() + abs.n_active(), abs.n_coords());
    let samples = check_closed_loop_motion(&abs, &guess, &[(0.0, 2.0 * PI)], None);
    for s in samples.iter().step_by(10) {
        // The assembly mode is kept: the closed-form guess at the same crank angle is the
        // same configuration (angles compared modulo 2π: tracking unwraps them).
        let g = watt_six_bar_guess(s.drive[0][0]).unwrap();
        let fresh = abs.assemble(&g, &[s.drive[0][0]]).unwrap();
        for (k, (a, b)) in s.state.q.iter().zip(fresh.iter()).enumerate() {
            let d = if k % 3 == 2 {
                (a - b + PI).rem_euclid(2.0 * PI) - PI
            } else {
                a - b
            };
            assert!(
                d.abs() < 1e-10,
                "assembly mode changed: coordinate {k} differs by {d:e}"
            );
        }
        let (qdd, _) = abs
            .forward_dynamics(&s.state.q, &s.state.qd, &s.dynamics.tau)
            .unwrap();
        assert_close(
            qdd.as_slice(),
            s.state.qdd.as_slice(),
            1e-9,
            1.0,
            "forward(inverse)",
        );
    }
}

#[test]
fn assembly_failures_are_reported() {
    // Out of reach: a five-bar with its right pivot moved to (0.3, 0), proximal links folded
    // outwards: the tips are 0.6 m apart, the distal links reach 0.4 m.
    let mut wide = five_bar();
    wide.joints[2].at = [0.3, 0.0];
    let guess = five_bar_guess(120f64.to_radians(), 60f64.to_radians()).unwrap();
    let err = wide.absolute().assemble(&guess, &[PI, 0.0]).unwrap_err();
    assert!(matches!(err, RefError::NotConverged { .. }), "{err:?}");
    // Singular: the equal-link four-bar folded flat (θ_D = 0) is a change point.
    let four = four_bar().absolute();
    let err = four.assemble(&four_bar_guess(0.0), &[0.0]).unwrap_err();
    assert!(matches!(err, RefError::RankDeficient { .. }), "{err:?}");
    // Too few drives: the four-bar with no actuator is not determined.
    let mut free = four_bar();
    free.joints[2].active = false;
    let err = free
        .absolute()
        .assemble(&four_bar_guess(1.0), &[])
        .unwrap_err();
    assert!(
        matches!(err, RefError::RankDeficient { rank: 8, needed: 9 }),
        "{err:?}"
    );
    // Inconsistent redundant rates.
    let red = redundant_four_bar().absolute();
    let q = red.assemble(&four_bar_guess(1.0), &[1.0, 1.0]).unwrap();
    let err = red.velocities(&q, &[1.0, 0.0]).unwrap_err();
    assert!(matches!(err, RefError::Inconsistent { .. }), "{err:?}");
}

// ---------------------------------------------------------------------------------------------
// Applied elements and forward simulation

#[test]
fn applied_elements_are_minus_the_gradient_of_their_potential() {
    // Every side combination: point springs ground–link, link–link, link–ground; joint springs
    // on tree joints (ground–link with an angle offset, link–link) and loop joints (link–link,
    // link–ground). Arbitrary (not assembled) states: these are pointwise identities.
    let abs = all_pairs_model();
    let n = abs.n_coords();
    let point = |a, sa, b, sb, k: f64, c: f64| {
        Element::from(PointSpring {
            a,
            sa,
            b,
            sb,
            stiffness: k,
            damping: c,
            rest_length: 0.15,
        })
    };
    let joint = |joint, k: f64, c: f64| {
        Element::from(JointSpring {
            joint,
            stiffness: k,
            damping: c,
            rest: 0.2,
        })
    };
    let elements = |c: f64| {
        vec![
            point(None, [0.5, 0.4], Some(2), [0.1, -0.05], 30.0, c),
            point(Some(0), [0.2, 0.1], Some(1), [-0.1, 0.05], 12.0, 0.5 * c),
            point(Some(1), [0.3, 0.0], None, [-0.2, -0.3], 7.0, 2.0 * c),
            joint(JointId::Tree(0), 3.0, c),
            joint(JointId::Tree(2), 1.5, 0.3 * c),
            joint(JointId::Loop(2), 0.8, 0.7 * c),
            joint(JointId::Loop(3), 2.2, 1.1 * c),
        ]
    };
    let (spring, damped) = (elements(0.0), elements(0.9));
    let mut rng = XorShift64::new(10);
    for _ in 0..30 {
        let q = DVector::from_vec(rng.vec(n, -1.0, 1.0));
        let qd = DVector::from_vec(rng.vec(n, -2.0, 2.0));
        // Q_e = −∂V_e/∂q without damping.
        let qe = abs.applied_force(&spring, &q, &DVector::zeros(n));
        let h = 1e-6;
        let grad: Vec<f64> = (0..n)
            .map(|k| {
                let mut qp = q.clone();
                let mut qm = q.clone();
                qp[k] += h;
                qm[k] -= h;
                (abs.elements_potential(&spring, &qp) - abs.elements_potential(&spring, &qm))
                    / (2.0 * h)
            })
            .collect();
        let minus_grad: Vec<f64> = grad.iter().map(|g| -g).collect();
        assert_close(qe.as_slice(), &minus_grad, 1e-8, 1.0, "Q_e = −∂V/∂q");
        // The springs do not depend on q̇; the damping part's power is −D.
        let qe_v = abs.applied_force(&spring, &q, &qd);
        assert_close(qe_v.as_slice(), qe.as_slice(), 0.0, 1.0, "springs ignore q̇");
        let p_damp = (abs.applied_force(&damped, &q, &qd) - &qe).dot(&qd);
        let d = abs.dissipated_power(&damped, &q, &qd);
        assert!(d > 0.0);
        assert!(
            (p_damp + d).abs() <= 1e-12 * d,
            "damper power {p_damp} vs −D = {}",
            -d
        );
        // A link–link spring is internal: no net force, no net moment about the origin.
        let internal = [damped[1]];
        let qi = abs.applied_force(&internal, &q, &qd);
        let (mut f, mut m) = ([0.0, 0.0], 0.0);
        for i in 0..abs.links.len() {
            let fi = [qi[3 * i], qi[3 * i + 1]];
            f = add(f, fi);
            m += qi[3 * i + 2] + cross([q[3 * i], q[3 * i + 1]], fi);
        }
        assert!(
            max_abs(&f) < 1e-12 && m.abs() < 1e-12,
            "internal spring: {f:?}, {m}"
        );
        // A joint spring is a pair of opposite couples.
        let qj = abs.applied_force(&damped[5..6], &q, &qd);
        assert!((qj[2] + qj[5]).abs() < 1e-14 && max_abs(&qj.as_slice()[6..]) == 0.0);
    }
}

/// The passive four-bar (the drive at D removed: `n_active() = 0`) with a spring from the
/// ground point (0.35, 0.05) to the coupler's midpoint (k = 40 N/m, ℓ0 = 0.05 m) and a
/// torsional spring at the loop joint C (k = 0.3 N m/rad, θ0 = its initial angle); damping `c`
/// on both (N s/m and, ×0.01, N m s/rad). Released from rest at θ_D = −30°, open
/// (parallelogram) mode.
fn sprung_four_bar(c: f64) -> (AbsModel, Vec<Element>, DVector<f64>) {
    let driven = four_bar().absolute();
    let th0 = -30f64.to_radians();
    let q0 = driven.assemble(&four_bar_guess(th0), &[th0]).unwrap();
    let mut mech = four_bar();
    mech.joints[2].active = false;
    let abs = mech.absolute();
    assert_eq!(abs.n_active(), 0);
    let rest_c = abs.joint_coords(&q0).loops[0];
    let elements = vec![
        Element::from(PointSpring {
            a: None,
            sa: [0.35, 0.05],
            b: Some(1),
            sb: [0.5 * FOUR_BAR_L, 0.0],
            stiffness: 40.0,
            damping: c,
            rest_length: 0.05,
        }),
        Element::from(JointSpring {
            joint: JointId::Loop(0),
            stiffness: 0.3,
            damping: 0.01 * c,
            rest: rest_c,
        }),
    ];
    (abs, elements, q0)
}

/// `max_k |Φ_j(q_k)|∞`.
fn worst_residual(abs: &AbsModel, samples: &[SimSample]) -> f64 {
    samples
        .iter()
        .map(|s| abs.joint_residual(&s.state.q).amax())
        .fold(0.0, f64::max)
}

#[test]
fn passive_four_bar_with_a_spring_conserves_energy() {
    let (abs, elements, q0) = sprung_four_bar(0.0);
    let zero = DVector::zeros(abs.n_coords());
    let (dt, steps) = (1e-4, 10_000);
    let samples = abs
        .simulate_passive(&q0, &zero, &elements, dt, steps)
        .unwrap();
    assert_eq!(samples.len(), steps + 1);
    assert!((samples[steps].t - 1.0).abs() < 1e-15);
    let energy: Vec<f64> = samples
        .iter()
        .map(|s| abs.total_energy(&elements, &s.state.q, &s.state.qd))
        .collect();
    let t_max = samples
        .iter()
        .map(|s| abs.kinetic_energy(&s.state.qd))
        .fold(0.0, f64::max);
    let drift = energy
        .iter()
        .map(|e| (e - energy[0]).abs())
        .fold(0.0, f64::max);
    let res = worst_residual(&abs, &samples);
    // A visible swing that stays clear of the change points θ_D = 0, −π (links collinear).
    let theta: Vec<f64> = samples
        .iter()
        .map(|s| abs.joint_coords(&s.state.q).tree[2])
        .collect();
    let (lo, hi) = theta
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
    println!(
        "sprung four-bar, dt = {dt:e}: energy drift {:.1e} of max T = {t_max:.3} J ({:.1e} of |E0|), \
         residual {res:.1e}, θ_D in [{:.1}°, {:.1}°]",
        drift / t_max,
        drift / energy[0].abs(),
        lo.to_degrees(),
        hi.to_degrees()
    );
    assert!(hi - lo > 0.5, "swing {:.3} rad", hi - lo);
    assert!(lo > -PI + 0.3 && hi < -0.3, "near a change point");
    assert!(
        drift <= 1e-9 * t_max,
        "energy drift {drift:e}, max T {t_max:e}"
    );
    assert!(res <= 1e-12, "constraint residual {res:e}");
    // The velocity projection holds Φ_q q̇ = 0 to rounding.
    let vres = samples
        .iter()
        .map(|s| (abs.joint_jacobian(&s.state.q) * &s.state.qd).amax())
        .fold(0.0, f64::max);
    assert!(vres <= 1e-12, "velocity residual {vres:e}");
    // The simulation's Schur-complement solve against the SVD solve of the full KKT system.
    for s in samples.iter().step_by(500) {
        let (q, qd) = (&s.state.q, &s.state.qd);
        let qa = abs.applied_force(&elements, q, qd);
        let (qdd, _) = abs.forward_dynamics_applied(q, qd, &[], &qa).unwrap();
        assert_close(
            s.state.qdd.as_slice(),
            qdd.as_slice(),
            1e-12,
            1.0,
            "Schur vs SVD",
        );
    }
    // The same mechanism with its drive at D kept but zero effort: the same motion.
    let driven = four_bar().absolute();
    let same = driven
        .simulate(&q0, &zero, &elements, &|_, _, _| vec![0.0], dt, 200)
        .unwrap();
    for (a, b) in same.iter().zip(&samples) {
        assert_close(a.state.q.as_slice(), b.state.q.as_slice(), 1e-14, 1.0, "q");
        assert_close(
            a.state.qd.as_slice(),
            b.state.qd.as_slice(),
            1e-13,
            1.0,
            "q̇",
        );
    }
}

#[test]
fn damped_four_bar_dissipates_what_the_dampers_absorb() {
    let (abs, elements, q0) = sprung_four_bar(0.4);
    let zero = DVector::zeros(abs.n_coords());
    let (dt, steps) = (1e-4, 10_000);
    let samples = abs
        .simulate_passive(&q0, &zero, &elements, dt, steps)
        .unwrap();
    let energy: Vec<f64> = samples
        .iter()
        .map(|s| abs.total_energy(&elements, &s.state.q, &s.state.qd))
        .collect();
    let e_scale = energy.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    // Monotone (up to rounding where the motion stops at a turning point).
    let worst_rise = energy
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(f64::MIN, f64::max);
    assert!(
        worst_rise <= 1e-14 * e_scale,
        "energy rose by {worst_rise:e}"
    );
    let lost = energy[0] - energy[steps];
    // −dE/dt (4th-order central differences of the samples) against D = Σ c ℓ̇² + Σ c θ̇².
    let mut worst = 0.0f64;
    let mut d_max = 0.0f64;
    for k in 2..steps - 1 {
        let de = (-energy[k + 2] + 8.0 * energy[k + 1] - 8.0 * energy[k - 1] + energy[k - 2])
            / (12.0 * dt);
        let d = abs.dissipated_power(&elements, &samples[k].state.q, &samples[k].state.qd);
        worst = worst.max((d + de).abs());
        d_max = d_max.max(d);
    }
    println!(
        "damped four-bar: {lost:.4} J dissipated in 1 s, |D + dE/dt| {:.1e} of peak D = {d_max:.3} W, \
         largest one-step change {worst_rise:.1e} J, residual {:.1e}",
        worst / d_max,
        worst_residual(&abs, &samples)
    );
    let t_max = samples
        .iter()
        .map(|s| abs.kinetic_energy(&s.state.qd))
        .fold(0.0, f64::max);
    assert!(
        lost > 0.2 * t_max,
        "visible damping: lost {lost:e} J, max T {t_max:e} J"
    );
    assert!(
        worst <= 1e-6 * d_max,
        "power balance {worst:e}, peak D {d_max:e}"
    );
    assert!(worst_residual(&abs, &samples) <= 1e-12);
}

/// The root of the cubic Hermite interpolant of `(f0, d0)` at 0 and `(f1, d1)` at `h` (a
/// sign change `f0 < 0 ≤ f1` assumed), by bisection.
fn hermite_root(f0: f64, d0: f64, f1: f64, d1: f64, h: f64) -> f64 {
    let at = |s: f64| {
        let (s2, s3) = (s * s, s * s * s);
        (2.0 * s3 - 3.0 * s2 + 1.0) * f0
            + (s3 - 2.0 * s2 + s) * h * d0
            + (-2.0 * s3 + 3.0 * s2) * f1
            + (s3 - s2) * h * d1
    };
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if at(mid) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi) * h
}

#[test]
fn joint_spring_pendulum_period() {
    // One link on a ground revolute joint (off-axis COG, a joint-frame angle offset), no
    // gravity: I_O θ̈ = −k (θ − θ0) exactly (linear at every amplitude), I_O = I_G + m|c|².
    let link = RefLink::new(0.8, 0.004, [0.15, 0.02]);
    let joint = RefJoint::revolute(None, 0, [0.1, -0.05]).with_angle(0.4);
    let abs = AbsModel::new(vec![link], vec![joint], vec![], [0.0, 0.0]);
    assert_eq!(abs.n_active(), 0);
    let (k, th0) = (2.0, 0.3);
    let i_o = 0.004 + 0.8 * (0.15f64 * 0.15 + 0.02 * 0.02);
    let omega = (k / i_o).sqrt();
    let period = 2.0 * PI / omega;
    let spring = [Element::from(JointSpring {
        joint: JointId::Tree(0),
        stiffness: k,
        damping: 0.0,
        rest: th0,
    })];
    let dt = 1e-4;
    let steps = (2.2 * period / dt) as usize;
    for amp in [1e-2, 1.0] {
        let q0 = abs.pose_from_tree(&[th0 + amp]);
        let zero = DVector::zeros(3);
        let samples = abs
            .simulate_passive(&q0, &zero, &spring, dt, steps)
            .unwrap();
        let f: Vec<(f64, f64)> = samples
            .iter()
            .map(|s| {
                (
                    abs.joint_coords(&s.state.q).tree[0] - th0,
                    abs.joint_rates(&s.state.q, &s.state.qd).tree[0],
                )
            })
            .collect();
        // Upward zero crossings of θ − θ0, refined by Hermite interpolation.
        let crossings: Vec<f64> = (0..steps)
            .filter(|&j| f[j].0 < 0.0 && f[j + 1].0 >= 0.0)
            .map(|j| samples[j].t + hermite_root(f[j].0, f[j].1, f[j + 1].0, f[j + 1].1, dt))
            .collect();
        assert_eq!(crossings.len(), 2, "two upward crossings in 2.2 periods");
        let measured = crossings[1] - crossings[0];
        let period_err = (measured - period).abs() / period;
        // The whole motion: θ − θ0 = A cos ωt.
        let traj_err = samples
            .iter()
            .zip(&f)
            .map(|(s, x)| (x.0 - amp * (omega * s.t).cos()).abs())
            .fold(0.0, f64::max)
            / amp;
        let energy: Vec<f64> = samples
            .iter()
            .map(|s| abs.total_energy(&spring, &s.state.q, &s.state.qd))
            .collect();
        let e_drift = energy
            .iter()
            .map(|e| (e - energy[0]).abs())
            .fold(0.0, f64::max)
            / energy[0];
        println!(
            "joint-spring pendulum, A = {amp}: period {measured:.12} s vs 2π√(I_O/k) = {period:.12} s \
             (rel. {period_err:.1e}), |θ − θ0 − A cos ωt| {traj_err:.1e} A, energy drift {e_drift:.1e}"
        );
        assert!(period_err <= 1e-6, "period error {period_err:e}");
        assert!(traj_err <= 1e-8, "trajectory error {traj_err:e}");
        assert!(e_drift <= 1e-9, "energy drift {e_drift:e}");
        assert!(worst_residual(&abs, &samples) <= 1e-12);
        // The pivot stays put: the link frame origin is the joint point.
        let pivot = abs.point_position(&samples[steps].state.q, 0, [0.0, 0.0]);
        assert_close(&pivot, &[0.1, -0.05], 1e-13, 1.0, "pivot");
    }
}

#[test]
fn rk4_converges_at_fourth_order_on_the_four_bar() {
    // End states at t = 1 s for dt = 1/100 … 1/800: successive differences shrink by 2⁴.
    let (abs, elements, q0) = sprung_four_bar(0.4);
    let zero = DVector::zeros(abs.n_coords());
    let ends: Vec<DVector<f64>> = [100usize, 200, 400, 800]
        .iter()
        .map(|&steps| {
            let s = abs
                .simulate_passive(&q0, &zero, &elements, 1.0 / steps as f64, steps)
                .unwrap();
            let last = &s[steps].state;
            DVector::from_iterator(
                2 * abs.n_coords(),
                last.q.iter().chain(last.qd.iter()).copied(),
            )
        })
        .collect();
    let diffs: Vec<f64> = ends.windows(2).map(|w| (&w[0] - &w[1]).amax()).collect();
    let ratios: Vec<f64> = diffs.windows(2).map(|w| w[0] / w[1]).collect();
    let shown: Vec<String> = diffs.iter().map(|d| format!("{d:.2e}")).collect();
    println!("RK4 end-state differences {shown:?}, ratios {ratios:.2?}");
    for r in &ratios {
        assert!((14.0..18.0).contains(r), "ratio {r} (want ≈ 16)");
    }
}

#[test]
fn redundant_constraints_fall_back_to_the_svd_solve() {
    // The loop joint C twice: 10 joint rows of rank 8, so Φ_j M⁻¹ Φ_jᵀ is singular and every
    // solve takes the SVD path (minimum-norm multipliers); the motion is the same.
    let (abs, elements, q0) = sprung_four_bar(0.4);
    let mut mech = four_bar();
    mech.joints[2].active = false;
    mech.loops.push(mech.loops[0]);
    let twice = mech.absolute();
    assert_eq!(twice.n_joint_rows(), 10);
    assert_eq!(twice.mobility(&q0), 1);
    let zero = DVector::zeros(abs.n_coords());
    let (dt, steps) = (1e-3, 20);
    let a = abs
        .simulate_passive(&q0, &zero, &elements, dt, steps)
        .unwrap();
    let b = twice
        .simulate_passive(&q0, &zero, &elements, dt, steps)
        .unwrap();
    for (x, y) in a.iter().zip(&b) {
        assert_close(y.state.q.as_slice(), x.state.q.as_slice(), 1e-13, 1.0, "q");
        assert_close(
            y.state.qd.as_slice(),
            x.state.qd.as_slice(),
            1e-11,
            1.0,
            "q̇",
        );
        assert_close(
            y.state.qdd.as_slice(),
            x.state.qdd.as_slice(),
            1e-10,
            1.0,
            "q̈",
        );
    }
    assert!(worst_residual(&twice, &b) <= 1e-12);
}
