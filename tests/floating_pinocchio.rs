//! Floating-base robots against Pinocchio 4.1.0 (`buildModelFromUrdf(path, JointModelFreeFlyer())`),
//! entry by entry at 1e-9 relative: `τ` (rnea), `H` (crba), `B` (nonLinearEffects), gravity
//! (computeGeneralizedGravity), forward dynamics (aba), energies, centre of mass and its Jacobian,
//! the centroidal momentum and its matrix (ccrba), and the named frames' placement,
//! world-aligned Jacobian and `J̇v`. The references are written by
//! `scripts/pinocchio_floating_fixtures.py` (8 random states per robot, random unit quaternions).

use cogdyn::nalgebra::{SMatrix, SVector};
use cogdyn::{FloatingMechanism, cog_mechanism, floating};

cog_mechanism! {
    /// Solo-12 (example-robot-data's `solo12.urdf`) on a free-flyer.
    pub struct Solo12;
    urdf: "models/solo12.urdf";
    base: floating;
    frames: [FL_FOOT, FR_FOOT, HL_FOOT, HR_FOOT];
}

cog_mechanism! {
    /// PAL Robotics' Talos humanoid (example-robot-data's `talos_reduced.urdf`) on a free-flyer,
    /// grippers locked: 30 joints, NQ = 37, NV = 36.
    pub struct Talos;
    urdf: "models/talos_reduced.urdf";
    base: floating;
    lock: { gripper_left_joint: 0.0, gripper_right_joint: 0.0 };
    frames: [left_sole_link, right_sole_link, gripper_left_base_link, gripper_right_base_link];
    /// Gravity along −z (m/s²): Pinocchio's default, 0 for the free-floating test.
    param g = 9.81;
    gravity: [0.0, 0.0, -g];
}

cog_mechanism! {
    /// The Panda (fingers locked) on a free-flyer: `panda_link0` is the floating base.
    pub struct PandaFloating;
    urdf: "models/panda.urdf";
    base: floating;
    lock: { panda_finger_joint1: 0.0, panda_finger_joint2: 0.0 };
    frames: [panda_hand_tcp];
}

/// One fixture file: metadata rows (state −1) and per-state quantities.
struct Fixture {
    joints: Vec<String>,
    frames: Vec<String>,
    params: Vec<f64>,
    states: Vec<Vec<(String, Vec<f64>)>>,
}

impl Fixture {
    fn parse(text: &str) -> Fixture {
        let mut fx = Fixture {
            joints: Vec::new(),
            frames: Vec::new(),
            params: Vec::new(),
            states: Vec::new(),
        };
        for line in text.lines().skip(2) {
            let mut cells = line.split(',');
            let state: i64 = cells.next().unwrap().parse().unwrap();
            let key = cells.next().unwrap().to_string();
            let rest: Vec<&str> = cells.collect();
            if state < 0 {
                match key.as_str() {
                    "joints" => fx.joints = rest.iter().map(|s| s.to_string()).collect(),
                    "frames" => fx.frames = rest.iter().map(|s| s.to_string()).collect(),
                    "params" => fx.params = rest.iter().map(|v| v.parse().unwrap()).collect(),
                    _ => {}
                }
                continue;
            }
            let s = state as usize;
            if fx.states.len() <= s {
                fx.states.resize_with(s + 1, Vec::new);
            }
            let values = rest.iter().map(|v| v.parse().unwrap()).collect();
            fx.states[s].push((key, values));
        }
        fx
    }
}

impl Fixture {
    /// Puts every row into our coordinate order. Pinocchio numbers sibling subtrees by joint
    /// name (Talos: legs, torso, arms, head), we in file order: `perm[k]` is Pinocchio's index of
    /// our joint `k`. Velocity-sized rows and the rows and columns of `nv × nv` matrices move
    /// with it, configuration-sized rows by the same map after the base's 7 entries, the columns
    /// of the `r × nv` Jacobians too, and the inertial parameters per body (10 each).
    fn reorder_to(&mut self, ours: &[&str], nq: usize, nv: usize) {
        let mut sorted: Vec<&str> = ours.to_vec();
        sorted.sort_unstable();
        let mut theirs: Vec<&str> = self.joints.iter().map(String::as_str).collect();
        theirs.sort_unstable();
        assert_eq!(sorted, theirs, "the same joints");
        let perm: Vec<usize> = (ours.iter())
            .map(|n| self.joints.iter().position(|t| t == n).unwrap())
            .collect();
        let pv: Vec<usize> = (0..nv)
            .map(|i| if i < 6 { i } else { 6 + perm[i - 6] })
            .collect();
        let pq: Vec<usize> = (0..nq)
            .map(|i| if i < 7 { i } else { 7 + perm[i - 7] })
            .collect();
        let pick = |x: &[f64], map: &[usize]| map.iter().map(|&i| x[i]).collect::<Vec<f64>>();
        let cols = |x: &[f64], r: usize| -> Vec<f64> {
            (0..r)
                .flat_map(|i| pv.iter().map(move |&j| x[i * nv + j]))
                .collect()
        };
        for st in &mut self.states {
            for (key, x) in st.iter_mut() {
                let square = ["M", "dtau_dq", "dtau_dv", "ddq_dq", "ddq_dv", "Minv", "C"];
                *x = if square.contains(&key.as_str()) {
                    (0..nv)
                        .flat_map(|i| pv.iter().map(move |&j| (i, j)))
                        .map(|(i, j)| x[pv[i] * nv + j])
                        .collect()
                } else if x.len() == nq && ["q", "integ", "contact_q"].contains(&key.as_str()) {
                    pick(x, &pq)
                } else if x.len() == nv {
                    pick(x, &pv)
                } else if x.len() == 3 * nv || x.len() == 6 * nv {
                    cols(x, x.len() / nv)
                } else {
                    x.clone()
                };
            }
        }
        let bodies: Vec<usize> = std::iter::once(0)
            .chain(perm.iter().map(|&p| p + 1))
            .collect();
        self.params = (bodies.iter())
            .flat_map(|&b| self.params[10 * b..10 * b + 10].to_vec())
            .collect();
    }
}

fn get<'a>(state: &'a [(String, Vec<f64>)], key: &str) -> &'a [f64] {
    state
        .iter()
        .find(|(k, _)| k == key)
        .map(|(_, v)| v.as_slice())
        .unwrap_or_else(|| panic!("no row {key}"))
}

/// `‖a − b‖∞ ≤ 1e-9 max(‖b‖∞, 1e-3)`.
fn check(a: &[f64], b: &[f64], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: length");
    let scale = b.iter().fold(1e-3f64, |m, x| m.max(x.abs()));
    let err = a
        .iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    assert!(
        err <= 1e-9 * scale,
        "{what}: error {err:e} relative {:e}\n ours {a:?}\n pin  {b:?}",
        err / scale
    );
}

fn row_major<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> Vec<f64> {
    (0..R)
        .flat_map(|r| (0..C).map(move |c| m[(r, c)]))
        .collect()
}

macro_rules! compare {
    ($ty:ty, $nq:literal, $nv:literal, $file:literal, [$(($pos:ident, $rot:ident, $jac:ident, $jl:ident, $acc:ident)),*]) => {{
        let mut fx = Fixture::parse(include_str!($file));
        fx.reorder_to(&<$ty>::JOINT_NAMES, $nq, $nv);
        assert_eq!(<$ty>::FRAME_NAMES.to_vec(), fx.frames);
        assert_eq!((<$ty>::NQ, <$ty>::NV), ($nq, $nv));
        assert!(fx.states.len() >= 8);
        let m = <$ty>::new();
        // Pinocchio's toDynamicParameters of each joint body, the free-flyer's first.
        check(m.inertial_parameters().as_slice(), &fx.params, "inertial parameters");
        for (s, st) in fx.states.iter().enumerate() {
            let q = SVector::<f64, $nq>::from_column_slice(get(st, "q"));
            let v = SVector::<f64, $nv>::from_column_slice(get(st, "v"));
            let a = SVector::<f64, $nv>::from_column_slice(get(st, "a"));
            let what = |k: &str| format!("{} state {s}: {k}", stringify!($ty));
            check(&[m.potential_energy(&q)], get(st, "potential"), &what("potential"));
            check(&row_major(&m.mass_matrix(&q)), get(st, "M"), &what("M"));
            check(m.gravity_torques(&q).as_slice(), get(st, "g"), &what("g"));
            check(m.bias(&q, &v).as_slice(), get(st, "nle"), &what("nle"));
            check(m.inverse_dynamics(&q, &v, &a).as_slice(), get(st, "tau"), &what("tau"));
            let (h, b) = m.mass_matrix_and_bias(&q, &v);
            check(&row_major(&h), get(st, "M"), &what("one-pass M"));
            check(b.as_slice(), get(st, "nle"), &what("one-pass nle"));
            let tau_in = SVector::<f64, $nv>::from_column_slice(get(st, "tau_in"));
            let qdd = m.forward_dynamics(&q, &v, &tau_in).expect("H is positive definite");
            check(qdd.as_slice(), get(st, "qdd"), &what("aba"));
            check(&[m.kinetic_energy(&q, &v)], get(st, "kinetic"), &what("kinetic"));
            check(&[m.potential_energy(&q)], get(st, "potential"), &what("potential"));
            check(m.center_of_mass(&q).as_slice(), get(st, "com"), &what("com"));
            check(&row_major(&m.center_of_mass_jacobian(&q)), get(st, "Jcom"), &what("Jcom"));
            check(&row_major(&m.centroidal_momentum_matrix(&q)), get(st, "Ag"), &what("Ag"));
            check(m.centroidal_momentum(&q, &v).as_slice(), get(st, "hg"), &what("hg"));
            // Derivatives in the tangent space (Pinocchio's: along q ⊕ dq).
            let (dq, dv) = m.inverse_dynamics_derivatives(&q, &v, &a);
            check(&row_major(&dq), get(st, "dtau_dq"), &what("dtau_dq"));
            check(&row_major(&dv), get(st, "dtau_dv"), &what("dtau_dv"));
            let (fq, fv, minv) = m
                .forward_dynamics_derivatives(&q, &v, &tau_in)
                .expect("regular");
            check(&row_major(&fq), get(st, "ddq_dq"), &what("ddq_dq"));
            check(&row_major(&fv), get(st, "ddq_dv"), &what("ddq_dv"));
            check(&row_major(&minv), get(st, "Minv"), &what("Minv"));
            // Pinocchio's computeCoriolisMatrix (the spatial-algebra form, Ḣ − 2C skew).
            check(&row_major(&m.coriolis_matrix(&q, &v)), get(st, "C"), &what("C"));
            // The regressor against τ, with Pinocchio's inertial parameters.
            let y = m.regressor(&q, &v, &a);
            check((y * m.inertial_parameters()).as_slice(), get(st, "tau"), &what("Y π"));
            // q ⊕ 0.1 v on SE(3) × Rⁿ, and back.
            let dq = v * 0.1;
            check(floating::integrate(&q, &dq).as_slice(), get(st, "integ"), &what("integrate"));
            check(m.integrate(&q, &dq).as_slice(), get(st, "integ"), &what("trait integrate"));
            let q1 = SVector::<f64, $nq>::from_column_slice(get(st, "integ"));
            check(floating::difference::<f64, $nq, $nv>(&q, &q1).as_slice(), get(st, "diff"), &what("difference"));
            $(
                let f = stringify!($pos).trim_start_matches("frame_position_");
                check(m.$pos(&q).as_slice(), get(st, &format!("pos_{f}")), &what("frame position"));
                check(&row_major(&m.$rot(&q)), get(st, &format!("rot_{f}")), &what("frame rotation"));
                check(&row_major(&m.$jac(&q)), get(st, &format!("Jwa_{f}")), &what("frame Jacobian"));
                check(&row_major(&m.$jl(&q)), get(st, &format!("Jl_{f}")), &what("local frame Jacobian"));
                check(m.$acc(&q, &v).as_slice(), get(st, &format!("acc_{f}")), &what("frame J̇v"));
            )*
        }
    }};
}

#[test]
fn solo12_matches_pinocchio() {
    compare!(
        Solo12,
        19,
        18,
        "fixtures/pinocchio/solo12_floating.csv",
        [
            (
                frame_position_FL_FOOT,
                frame_rotation_FL_FOOT,
                frame_jacobian_FL_FOOT,
                frame_jacobian_local_FL_FOOT,
                frame_acceleration_bias_FL_FOOT
            ),
            (
                frame_position_FR_FOOT,
                frame_rotation_FR_FOOT,
                frame_jacobian_FR_FOOT,
                frame_jacobian_local_FR_FOOT,
                frame_acceleration_bias_FR_FOOT
            ),
            (
                frame_position_HL_FOOT,
                frame_rotation_HL_FOOT,
                frame_jacobian_HL_FOOT,
                frame_jacobian_local_HL_FOOT,
                frame_acceleration_bias_HL_FOOT
            ),
            (
                frame_position_HR_FOOT,
                frame_rotation_HR_FOOT,
                frame_jacobian_HR_FOOT,
                frame_jacobian_local_HR_FOOT,
                frame_acceleration_bias_HR_FOOT
            )
        ]
    );
}

#[test]
fn floating_panda_matches_pinocchio() {
    compare!(
        PandaFloating,
        14,
        13,
        "fixtures/pinocchio/panda_floating.csv",
        [(
            frame_position_panda_hand_tcp,
            frame_rotation_panda_hand_tcp,
            frame_jacobian_panda_hand_tcp,
            frame_jacobian_local_panda_hand_tcp,
            frame_acceleration_bias_panda_hand_tcp
        )]
    );
}

/// Solo-12 on its four feet (bilateral point contacts, world-aligned linear rows of the foot
/// Jacobians): `cogdyn::floating::contact_dynamics` against Pinocchio's `constraintDynamics`,
/// accelerations and contact forces (the force of the ground on each foot). State 0 is the
/// SRDF's standing pose with the torques that hold it (`λ_z = m g / 4` per foot, `v̇ = 0`).
#[test]
fn solo12_contacts_match_pinocchio() {
    let fx = Fixture::parse(include_str!("fixtures/pinocchio/solo12_floating.csv"));
    let m = Solo12::new();
    for (s, st) in fx.states.iter().enumerate() {
        let q = SVector::<f64, 19>::from_column_slice(get(st, "contact_q"));
        let v = SVector::<f64, 18>::from_column_slice(get(st, "contact_v"));
        let tau = SVector::<f64, 18>::from_column_slice(get(st, "contact_tau"));
        let jacobians = [
            m.frame_jacobian_FL_FOOT(&q),
            m.frame_jacobian_FR_FOOT(&q),
            m.frame_jacobian_HL_FOOT(&q),
            m.frame_jacobian_HR_FOOT(&q),
        ];
        let biases = [
            m.frame_acceleration_bias_FL_FOOT(&q, &v),
            m.frame_acceleration_bias_FR_FOOT(&q, &v),
            m.frame_acceleration_bias_HL_FOOT(&q, &v),
            m.frame_acceleration_bias_HR_FOOT(&q, &v),
        ];
        let mut j = SMatrix::<f64, 12, 18>::zeros();
        let mut gamma = SVector::<f64, 12>::zeros();
        for f in 0..4 {
            j.fixed_rows_mut::<3>(3 * f)
                .copy_from(&jacobians[f].fixed_rows::<3>(0));
            gamma
                .fixed_rows_mut::<3>(3 * f)
                .copy_from(&biases[f].fixed_rows::<3>(0));
        }
        let (h, b) = m.mass_matrix_and_bias(&q, &v);
        let (a, lambda) =
            floating::contact_dynamics(&h, &(tau - b), &j, &gamma).expect("four feet, full rank");
        // State 0's accelerations are zero up to rounding: compare them absolutely.
        let what = |k: &str| format!("Solo12 contact state {s}: {k}");
        let ddq = get(st, "contact_ddq");
        let scale = ddq.iter().fold(1.0f64, |m, x| m.max(x.abs()));
        let err = a
            .iter()
            .zip(ddq)
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        assert!(err <= 1e-9 * scale, "{}: {err:e}", what("ddq"));
        check(
            lambda.as_slice(),
            get(st, "contact_lambda"),
            &what("lambda"),
        );
        if s == 0 {
            let weight = 2.50000279 * 9.81;
            for f in 0..4 {
                assert!(
                    (lambda[3 * f + 2] - weight / 4.0).abs() < 1e-9,
                    "{}",
                    what("λz")
                );
            }
        }
    }
}

#[test]
fn floating_talos_matches_pinocchio() {
    compare!(
        Talos,
        37,
        36,
        "fixtures/pinocchio/talos_floating.csv",
        [
            (
                frame_position_left_sole_link,
                frame_rotation_left_sole_link,
                frame_jacobian_left_sole_link,
                frame_jacobian_local_left_sole_link,
                frame_acceleration_bias_left_sole_link
            ),
            (
                frame_position_right_sole_link,
                frame_rotation_right_sole_link,
                frame_jacobian_right_sole_link,
                frame_jacobian_local_right_sole_link,
                frame_acceleration_bias_right_sole_link
            ),
            (
                frame_position_gripper_left_base_link,
                frame_rotation_gripper_left_base_link,
                frame_jacobian_gripper_left_base_link,
                frame_jacobian_local_gripper_left_base_link,
                frame_acceleration_bias_gripper_left_base_link
            ),
            (
                frame_position_gripper_right_base_link,
                frame_rotation_gripper_right_base_link,
                frame_jacobian_gripper_right_base_link,
                frame_jacobian_local_gripper_right_base_link,
                frame_acceleration_bias_gripper_right_base_link
            )
        ]
    );
}

/// The humanoid floating in space (no gravity), every joint driven by a PD law: internal
/// forces, so the centroidal momentum is constant. The relative drift of the momentum over
/// 1 s of RK4 at step `dt` (`steps` steps) is RK4's own error.
fn talos_momentum_drift(dt: f64, steps: usize) -> f64 {
    let mut m = Talos::new();
    m.g = 0.0;
    let fx = Fixture::parse(include_str!("fixtures/pinocchio/talos_floating.csv"));
    let st = &fx.states[0];
    let q0 = SVector::<f64, 37>::from_column_slice(get(st, "q"));
    let v0 = SVector::<f64, 36>::from_column_slice(get(st, "v")) * 0.25;
    let inertia = m.mass_matrix(&q0).diagonal();
    let pd = |_t: f64, q: &SVector<f64, 37>, v: &SVector<f64, 36>| {
        let mut tau = SVector::<f64, 36>::zeros();
        let wn = 2.0 * std::f64::consts::PI * 2.0;
        for k in 0..30 {
            let i = inertia[6 + k];
            tau[6 + k] = wn * wn * i * (q0[7 + k] - q[7 + k]) - 2.0 * wn * i * v[6 + k];
        }
        tau
    };
    let h0 = m.centroidal_momentum(&q0, &v0);
    let s0 = floating::FloatingState::new(0.0, q0, v0);
    let s1 = floating::rk4(&m, pd, s0, dt, steps).expect("a regular motion");
    (m.centroidal_momentum(&s1.q, &s1.v) - h0).amax() / h0.amax()
}

/// Over 1 s the drift falls about 16-fold per halving of the step; at 0.25 ms it stays below
/// 1e-8 of the momentum.
#[test]
fn free_floating_talos_conserves_momentum() {
    let (coarse, fine) = (
        talos_momentum_drift(5e-4, 2000),
        talos_momentum_drift(2.5e-4, 4000),
    );
    eprintln!("talos momentum drift: {coarse:e} at 0.5 ms, {fine:e} at 0.25 ms");
    assert!(fine <= 1e-8, "momentum drift {fine:e} (relative)");
    assert!(coarse / fine > 10.0, "fourth order: {coarse:e} → {fine:e}");
}

/// Issue 12's bound, 1e-10 of the momentum over 1 s, at 62.5 µs steps: 16,000 RK4 steps of the
/// 36-coordinate humanoid, a second or two in a release build but minutes in the debug test
/// run. `cargo test --release --test floating_pinocchio -- --ignored --nocapture`.
#[test]
#[ignore = "slow in a debug build: run with --release -- --ignored"]
fn free_floating_talos_conserves_momentum_to_1e_10() {
    let finest = talos_momentum_drift(6.25e-5, 16_000);
    eprintln!("talos momentum drift: {finest:e} at 62.5 µs");
    assert!(finest <= 1e-10, "momentum drift {finest:e} (relative)");
}
