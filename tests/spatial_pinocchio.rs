//! The generated URDF imports against Pinocchio (`rnea`, `crba`, `aba`, frame Jacobians,
//! energies, and the derivatives of issue 11) at the fixed-seed states of `tests/fixtures/pinocchio/*.csv`, written by
//! `scripts/pinocchio_fixtures.py`. Every quantity must agree to 1e-9 relative to its largest
//! entry.

use cogdyn::cog_mechanism;
use cogdyn::nalgebra::{SMatrix, SVector};

cog_mechanism! {
    /// Universal Robots UR5 (example-robot-data's `ur5_robot.urdf`).
    pub struct Ur5;
    urdf: "models/ur5_robot.urdf";
    frames: [tool0];
}

cog_mechanism! {
    /// Franka Emika Panda, fingers locked at 0 (example-robot-data's `panda.urdf`).
    pub struct Panda;
    urdf: "models/panda.urdf";
    root: "panda_link0";
    lock: { panda_finger_joint1: 0.0, panda_finger_joint2: 0.0 };
    frames: [panda_hand_tcp];
}

cog_mechanism! {
    /// The Panda with its gripper: `panda_finger_joint2` mimics `panda_finger_joint1`.
    pub struct PandaGripper;
    urdf: "models/panda.urdf";
    frames: [panda_rightfinger];
}

cog_mechanism! {
    /// A test tree: skewed axes, a prismatic joint, a branch, a massless link, rotated fixed
    /// joints and inertial frames (`tests/fixtures/urdf/skew_tree.urdf`).
    pub struct SkewTree;
    urdf: "tests/fixtures/urdf/skew_tree.urdf";
    frames: [tool];
}

cog_mechanism! {
    /// `Panda` with its inertial parameters as a runtime field (defaults: the file's), without
    /// the derivative kernels (the skew tree below checks those with runtime parameters; this
    /// keeps the test build light).
    #[cogdyn(inertial_parameters = runtime, derivatives = false)]
    pub struct PandaRuntime;
    urdf: "models/panda.urdf";
    root: "panda_link0";
    lock: { panda_finger_joint1: 0.0, panda_finger_joint2: 0.0 };
    frames: [panda_hand_tcp];
}

cog_mechanism! {
    /// `SkewTree` with runtime inertial parameters: its massless link has `m = 0`, `m·c = 0`
    /// in the field (the COG forms read `1/m` as 0 there).
    #[cogdyn(inertial_parameters = runtime)]
    pub struct SkewTreeRuntime;
    urdf: "tests/fixtures/urdf/skew_tree.urdf";
    frames: [tool];
}

cog_mechanism! {
    /// PUMA 560 from published parameters (`models/puma560.urdf`).
    pub struct Puma560;
    urdf: "models/puma560.urdf";
    frames: [tool];
}

/// One fixture file: metadata rows (state −1) and per-state quantities.
struct Fixture {
    joints: Vec<String>,
    frame: String,
    /// Inertial parameters per Pinocchio joint body (`toDynamicParameters`).
    params: Vec<f64>,
    states: Vec<Vec<(String, Vec<f64>)>>,
}

impl Fixture {
    fn parse(text: &str) -> Fixture {
        let mut fx = Fixture {
            joints: Vec::new(),
            frame: String::new(),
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
                    "frame" => fx.frame = rest[0].to_string(),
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

fn get<'a>(state: &'a [(String, Vec<f64>)], key: &str) -> &'a [f64] {
    try_get(state, key).unwrap_or_else(|| panic!("no row {key}"))
}

fn try_get<'a>(state: &'a [(String, Vec<f64>)], key: &str) -> Option<&'a [f64]> {
    state
        .iter()
        .find(|(k, _)| k == key)
        .map(|(_, v)| v.as_slice())
}

/// `‖a − b‖∞ ≤ 1e-9 ‖b‖∞`.
fn check(a: &[f64], b: &[f64], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: length");
    let scale = b.iter().fold(0.0f64, |m, x| m.max(x.abs()));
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

/// Our coordinate order may differ from Pinocchio's for trees (it numbers a tree's joints in its
/// own depth-first order): `perm[k]` is Pinocchio's index of our joint `k`.
fn permutation(ours: &[&str], theirs: &[String]) -> Vec<usize> {
    let mut sorted_ours: Vec<&str> = ours.to_vec();
    sorted_ours.sort_unstable();
    let mut sorted_theirs: Vec<&str> = theirs.iter().map(String::as_str).collect();
    sorted_theirs.sort_unstable();
    assert_eq!(sorted_ours, sorted_theirs, "the same joints");
    ours.iter()
        .map(|n| theirs.iter().position(|t| t == n).unwrap())
        .collect()
}

macro_rules! compare {
    ($ty:ty, $n:literal, $file:literal, $jac:ident) => {{
        let fx = Fixture::parse(include_str!($file));
        let perm = permutation(&<$ty>::JOINT_NAMES, &fx.joints);
        assert_eq!(<$ty>::FRAME_NAMES, [fx.frame.as_str()]);
        assert!(fx.states.len() >= 8);
        let m = <$ty>::new();
        // A fixture vector in our order.
        let v = |s: &[f64]| SVector::<f64, $n>::from_fn(|k, _| s[perm[k]]);
        let mut derivatives_checked = 0;
        for (i, st) in fx.states.iter().enumerate() {
            let (q, qd, qdd) = (v(get(st, "q")), v(get(st, "v")), v(get(st, "a")));
            let tau = m.inverse_dynamics(&q, &qd, &qdd);
            check(
                tau.as_slice(),
                v(get(st, "tau")).as_slice(),
                &format!("state {i}: τ vs rnea"),
            );
            let pm = get(st, "M");
            let hm = SMatrix::<f64, $n, $n>::from_fn(|r, c| pm[perm[r] * $n + perm[c]]);
            check(
                &row_major(&m.mass_matrix(&q)),
                &row_major(&hm),
                &format!("state {i}: H vs crba"),
            );
            let acc = m
                .forward_dynamics(&q, &qd, &v(get(st, "tau_in")))
                .expect("positive definite");
            check(
                acc.as_slice(),
                v(get(st, "qdd")).as_slice(),
                &format!("state {i}: θ̈ vs aba"),
            );
            let pj = get(st, "J");
            let jm = SMatrix::<f64, 6, $n>::from_fn(|r, c| pj[r * $n + perm[c]]);
            check(
                &row_major(&m.$jac(&q)),
                &row_major(&jm),
                &format!("state {i}: frame J"),
            );
            check(
                &[m.kinetic_energy(&q, &qd)],
                get(st, "kinetic"),
                &format!("state {i}: kinetic energy"),
            );
            check(
                &[m.potential_energy(&q)],
                get(st, "potential"),
                &format!("state {i}: potential energy"),
            );
            // Derivatives and the Coriolis matrix (rows absent where Pinocchio refuses the model).
            let square = |key: &str| {
                try_get(st, key)
                    .map(|p| SMatrix::<f64, $n, $n>::from_fn(|r, c| p[perm[r] * $n + perm[c]]))
            };
            let (dq, dqd) = m.inverse_dynamics_derivatives(&q, &qd, &qdd);
            let (da, dv, minv) = m
                .forward_dynamics_derivatives(&q, &qd, &v(get(st, "tau_in")))
                .expect("positive definite");
            let coriolis = m.coriolis_matrix(&q, &qd);
            let dg = m.gravity_torques_derivative(&q);
            for (key, ours, what) in [
                ("dtau_dq", dq, "∂τ/∂q vs computeRNEADerivatives"),
                ("dtau_dv", dqd, "∂τ/∂q̇ vs computeRNEADerivatives"),
                ("ddq_dq", da, "∂q̈/∂q vs computeABADerivatives"),
                ("ddq_dv", dv, "∂q̈/∂q̇ vs computeABADerivatives"),
                ("Minv", minv, "H⁻¹ vs computeABADerivatives"),
                ("C", coriolis, "C vs computeCoriolisMatrix"),
                ("dg_dq", dg, "∂g/∂q vs computeGeneralizedGravityDerivatives"),
            ] {
                if let Some(theirs) = square(key) {
                    derivatives_checked += 1;
                    check(
                        &row_major(&ours),
                        &row_major(&theirs),
                        &format!("state {i}: {what}"),
                    );
                }
            }
            // The regressor: 10 columns per body, body k being the child of our joint k.
            if let Some(py) = try_get(st, "Y") {
                derivatives_checked += 1;
                let y = m.regressor(&q, &qd, &qdd);
                let cols = 10 * $n;
                let theirs: Vec<f64> = (0..$n)
                    .flat_map(|r| (0..cols).map(move |c| (r, c)))
                    .map(|(r, c)| py[perm[r] * cols + 10 * perm[c / 10] + c % 10])
                    .collect();
                check(
                    &row_major(&y),
                    &theirs,
                    &format!("state {i}: Y vs computeJointTorqueRegressor"),
                );
                let params = m.inertial_parameters();
                let pp = fx.params.as_slice();
                let theirs: Vec<f64> = (0..cols).map(|c| pp[10 * perm[c / 10] + c % 10]).collect();
                check(params.as_slice(), &theirs, "π vs toDynamicParameters");
                check(
                    (y * params).as_slice(),
                    tau.as_slice(),
                    &format!("state {i}: Y π = τ"),
                );
            }
        }
        derivatives_checked
    }};
}

#[test]
fn ur5_matches_pinocchio() {
    let n = compare!(Ur5, 6, "fixtures/pinocchio/ur5.csv", frame_jacobian_tool0);
    assert_eq!(n, 8 * 8, "every derivative row of every state");
}

#[test]
fn panda_matches_pinocchio() {
    let n = compare!(
        Panda,
        7,
        "fixtures/pinocchio/panda.csv",
        frame_jacobian_panda_hand_tcp
    );
    assert_eq!(n, 8 * 8, "every derivative row of every state");
}

#[test]
fn runtime_inertial_parameters_match_pinocchio() {
    // The Panda with runtime parameters against Pinocchio's rnea, crba, aba and energies.
    let fx = Fixture::parse(include_str!("fixtures/pinocchio/panda.csv"));
    let perm = permutation(&PandaRuntime::<f64>::JOINT_NAMES, &fx.joints);
    let m = PandaRuntime::new();
    let v = |s: &[f64]| SVector::<f64, 7>::from_fn(|k, _| s[perm[k]]);
    for (i, st) in fx.states.iter().enumerate() {
        let (q, qd, qdd) = (v(get(st, "q")), v(get(st, "v")), v(get(st, "a")));
        let tau = m.inverse_dynamics(&q, &qd, &qdd);
        check(
            tau.as_slice(),
            v(get(st, "tau")).as_slice(),
            &format!("state {i}: τ vs rnea"),
        );
        let pm = get(st, "M");
        let hm = SMatrix::<f64, 7, 7>::from_fn(|r, c| pm[perm[r] * 7 + perm[c]]);
        check(
            &row_major(&m.mass_matrix(&q)),
            &row_major(&hm),
            &format!("state {i}: H vs crba"),
        );
        let acc = m
            .forward_dynamics(&q, &qd, &v(get(st, "tau_in")))
            .expect("positive definite");
        check(
            acc.as_slice(),
            v(get(st, "qdd")).as_slice(),
            &format!("state {i}: θ̈ vs aba"),
        );
        check(
            &[m.kinetic_energy(&q, &qd)],
            get(st, "kinetic"),
            &format!("state {i}: T"),
        );
        check(
            &[m.potential_energy(&q)],
            get(st, "potential"),
            &format!("state {i}: V"),
        );
    }
    let pp = fx.params.as_slice();
    let theirs: Vec<f64> = (0..70).map(|c| pp[10 * perm[c / 10] + c % 10]).collect();
    check(
        m.inertial_parameters().as_slice(),
        &theirs,
        "π vs toDynamicParameters",
    );
    // Every kernel, derivatives and regressor included, on the skew tree.
    let n = compare!(
        SkewTreeRuntime,
        6,
        "fixtures/pinocchio/skew_tree.csv",
        frame_jacobian_tool
    );
    assert_eq!(n, 8 * 8, "every derivative row of every state");
    // A massless link keeps finite COG forms (`1/m` read as 0 for `m = 0`).
    let m = SkewTreeRuntime::new();
    let pi = m.inertial_parameters();
    let massless = (0..SkewTreeRuntime::<f64>::NUM_LINKS)
        .filter(|&k| pi.rows(10 * k, 4).iter().all(|&x| x == 0.0))
        .count();
    assert_eq!(
        massless, 1,
        "one massless body: m = 0 and m·c = 0 in the field"
    );
    let q = SVector::<f64, 6>::from_fn(|k, _| 0.3 * k as f64 - 0.7);
    assert!(
        m.cog_positions(&q)
            .iter()
            .all(|c| c.iter().all(|x| x.is_finite()))
    );
    assert!(m.center_of_mass(&q).iter().all(|x| x.is_finite()));
}

#[test]
fn puma560_matches_pinocchio() {
    let n = compare!(
        Puma560,
        6,
        "fixtures/pinocchio/puma560.csv",
        frame_jacobian_tool
    );
    assert_eq!(n, 8 * 8, "every derivative row of every state");
}

#[test]
fn skew_tree_matches_pinocchio() {
    let n = compare!(
        SkewTree,
        6,
        "fixtures/pinocchio/skew_tree.csv",
        frame_jacobian_tool
    );
    assert_eq!(n, 8 * 8, "every derivative row of every state");
}

#[test]
fn panda_with_mimic_gripper_matches_pinocchio() {
    assert_eq!(PandaGripper::<f64>::NUM_LINKS, 9);
    // Pinocchio 4.1 computes no derivatives for mimic joints (tests/derivatives.rs checks ours).
    let n = compare!(
        PandaGripper,
        8,
        "fixtures/pinocchio/panda_mimic.csv",
        frame_jacobian_panda_rightfinger
    );
    assert_eq!(n, 0);
}

/// What runtime inertial parameters cost: the Panda's kernels against the constant build's.
/// Products of two inertial constants no longer fold, and the COG forms multiply by `1/m`; the
/// link-frame kernels (`τ`, `H`, the one-pass `H` and `B`) must stay within a third more
/// arithmetic (`cargo test --test spatial_pinocchio cost -- --nocapture` prints the figures).
#[test]
fn runtime_inertial_parameters_cost() {
    let total = |c: &cogdyn::OpCount| c.add + c.mul + c.div + c.trig + c.sqrt;
    let find = |list: &[cogdyn::OpCount], f: &str| {
        list.iter()
            .find(|c| c.function == f)
            .map(total)
            .unwrap_or_else(|| panic!("kernel {f}"))
    };
    let (c, r) = (
        &Panda::<f64>::OPERATION_COUNTS[..],
        &PandaRuntime::<f64>::OPERATION_COUNTS[..],
    );
    for f in [
        "inverse_dynamics",
        "mass_matrix",
        "bias",
        "mass_matrix_and_bias",
        "gravity_torques",
        "kinetic_energy",
        "center_of_mass",
    ] {
        let (a, b) = (find(c, f), find(r, f));
        println!(
            "{f}: constant {a}, runtime {b} ({:.2}×)",
            b as f64 / a as f64
        );
        if ["inverse_dynamics", "mass_matrix", "mass_matrix_and_bias"].contains(&f) {
            assert!(3 * b <= 4 * a, "{f}: {b} operations against {a}");
        }
    }
}
