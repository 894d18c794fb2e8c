//! Pins the operation counts the generator reports (`OPERATION_COUNTS`) for the benchmark
//! models (two_link, four_bar, five_bar, panda), so that a change in the generated code's cost
//! shows up as a failing test: update the numbers here deliberately (and say why in the commit)
//! when the generator improves. Two structural checks hold independently of the numbers: the
//! Panda's inverse dynamics is cheaper than evaluating `H θ̈ + B` from the `H` and `B` kernels,
//! and no inverse-dynamics kernel calls more trigonometric functions than the bias kernel.
//!
//! `cargo test --test op_counts -- --nocapture` prints them.

#[path = "../benches/common/mod.rs"]
mod common;

use cogdyn::OpCount;
use common::{FiveBar, FourBar, Panda, TwoLink};

type Pinned = (&'static str, usize, usize, usize, usize, usize);

/// `TwoLink::OPERATION_COUNTS`: (function, add, mul, div, trig, sqrt).
const TWO_LINK: &[Pinned] = &[
    ("cog_pose_link1", 0, 2, 0, 1, 0),
    ("cog_jacobian_link1", 0, 2, 0, 1, 0),
    ("cog_jacobian_dot_link1", 0, 4, 0, 1, 0),
    ("cog_pose_link2", 3, 4, 0, 2, 0),
    ("cog_jacobian_link2", 3, 4, 0, 2, 0),
    ("cog_jacobian_dot_link2", 4, 8, 0, 2, 0),
    ("cog_jacobian", 3, 6, 0, 2, 0),
    ("mass_matrix", 5, 7, 0, 1, 0),
    ("bias", 11, 26, 0, 2, 0),
    ("gravity_torques", 2, 4, 0, 2, 0),
    ("inverse_dynamics", 20, 33, 0, 2, 0),
    ("kinetic_energy", 9, 18, 0, 2, 0),
    ("potential_energy", 3, 6, 0, 2, 0),
    ("point_elbow", 0, 2, 0, 1, 0),
    ("point_jacobian_elbow", 0, 2, 0, 1, 0),
    ("point_acceleration_bias_elbow", 0, 5, 0, 1, 0),
    ("point_tip", 3, 2, 0, 2, 0),
    ("point_jacobian_tip", 3, 4, 0, 2, 0),
    ("point_acceleration_bias_tip", 6, 14, 0, 2, 0),
    ("mass_matrix_and_bias", 16, 33, 0, 3, 0),
    ("solve_mass_matrix", 3, 6, 2, 0, 0),
    ("inverse_dynamics_derivatives", 30, 58, 0, 2, 0),
    ("gravity_torques_derivative", 2, 4, 0, 2, 0),
    ("coriolis_matrix", 8, 22, 0, 2, 0),
    ("regressor", 15, 27, 0, 2, 0),
    ("inertial_parameters", 0, 0, 0, 0, 0),
];

/// `FourBar::OPERATION_COUNTS`: (function, add, mul, div, trig, sqrt).
const FOUR_BAR: &[Pinned] = &[
    ("tree_cog_pose_crank", 0, 2, 0, 1, 0),
    ("tree_cog_jacobian_crank", 0, 2, 0, 1, 0),
    ("tree_cog_jacobian_dot_crank", 0, 4, 0, 1, 0),
    ("tree_cog_pose_coupler", 3, 4, 0, 2, 0),
    ("tree_cog_jacobian_coupler", 3, 4, 0, 2, 0),
    ("tree_cog_jacobian_dot_coupler", 4, 8, 0, 2, 0),
    ("tree_cog_pose_rocker", 1, 2, 0, 1, 0),
    ("tree_cog_jacobian_rocker", 0, 2, 0, 1, 0),
    ("tree_cog_jacobian_dot_rocker", 0, 4, 0, 1, 0),
    ("tree_cog_jacobian", 3, 8, 0, 3, 0),
    ("tree_mass_matrix", 5, 7, 0, 1, 0),
    ("tree_bias", 13, 34, 0, 3, 0),
    ("tree_gravity_torques", 2, 6, 0, 3, 0),
    ("tree_inverse_dynamics", 25, 46, 0, 3, 0),
    ("tree_kinetic_energy", 10, 19, 0, 2, 0),
    ("tree_potential_energy", 4, 7, 0, 3, 0),
    ("tree_loop_residual", 6, 4, 0, 3, 0),
    ("tree_loop_jacobian", 3, 6, 0, 3, 0),
    ("tree_loop_bias", 8, 17, 0, 3, 0),
    ("tree_loop_bias_derivative", 8, 25, 0, 3, 0),
    ("tree_inverse_dynamics_derivatives", 33, 67, 0, 3, 0),
    ("tree_mass_matrix_and_bias", 18, 41, 0, 4, 0),
    ("tree_solve_mass_matrix", 3, 7, 3, 0, 0),
    ("tree_regressor", 15, 29, 0, 3, 0),
    ("tree_inertial_parameters", 0, 0, 0, 0, 0),
];

/// `FiveBar::OPERATION_COUNTS`: (function, add, mul, div, trig, sqrt).
const FIVE_BAR: &[Pinned] = &[
    ("tree_cog_pose_lprox", 0, 2, 0, 1, 0),
    ("tree_cog_jacobian_lprox", 0, 2, 0, 1, 0),
    ("tree_cog_jacobian_dot_lprox", 0, 4, 0, 1, 0),
    ("tree_cog_pose_ldist", 3, 4, 0, 2, 0),
    ("tree_cog_jacobian_ldist", 3, 4, 0, 2, 0),
    ("tree_cog_jacobian_dot_ldist", 4, 8, 0, 2, 0),
    ("tree_cog_pose_rprox", 1, 2, 0, 1, 0),
    ("tree_cog_jacobian_rprox", 0, 2, 0, 1, 0),
    ("tree_cog_jacobian_dot_rprox", 0, 4, 0, 1, 0),
    ("tree_cog_pose_rdist", 4, 4, 0, 2, 0),
    ("tree_cog_jacobian_rdist", 3, 4, 0, 2, 0),
    ("tree_cog_jacobian_dot_rdist", 4, 8, 0, 2, 0),
    ("tree_cog_jacobian", 6, 12, 0, 4, 0),
    ("tree_mass_matrix", 10, 14, 0, 2, 0),
    ("tree_bias", 22, 51, 0, 4, 0),
    ("tree_gravity_torques", 4, 8, 0, 4, 0),
    ("tree_inverse_dynamics", 40, 65, 0, 4, 0),
    ("tree_kinetic_energy", 19, 32, 0, 4, 0),
    ("tree_potential_energy", 7, 10, 0, 4, 0),
    ("tree_loop_residual", 9, 8, 0, 4, 0),
    ("tree_loop_jacobian", 6, 10, 0, 4, 0),
    ("tree_loop_bias", 14, 30, 0, 4, 0),
    ("tree_loop_bias_derivative", 16, 44, 0, 4, 0),
    ("tree_inverse_dynamics_derivatives", 60, 117, 0, 4, 0),
    ("tree_mass_matrix_and_bias", 32, 65, 0, 6, 0),
    ("tree_solve_mass_matrix", 6, 12, 4, 0, 0),
    ("tree_regressor", 30, 54, 0, 4, 0),
    ("tree_inertial_parameters", 0, 0, 0, 0, 0),
];

/// `Panda::OPERATION_COUNTS` (fingers locked): (function, add, mul, div, trig, sqrt).
const PANDA: &[Pinned] = &[
    ("cog_positions", 113, 146, 0, 7, 0),
    ("link_rotations", 28, 74, 0, 7, 0),
    ("link_origins", 44, 61, 0, 6, 0),
    ("cog_jacobians", 287, 294, 0, 7, 0),
    ("cog_acceleration_biases", 410, 462, 0, 7, 0),
    ("mass_matrix", 234, 268, 0, 6, 0),
    ("inverse_dynamics", 437, 477, 0, 6, 0),
    ("bias", 411, 476, 0, 6, 0),
    ("gravity_torques", 103, 144, 0, 6, 0),
    ("kinetic_energy", 308, 398, 0, 7, 0),
    ("potential_energy", 45, 57, 0, 6, 0),
    ("frame_position_panda_hand_tcp", 35, 67, 0, 6, 0),
    ("frame_rotation_panda_hand_tcp", 34, 80, 0, 7, 0),
    ("frame_jacobian_panda_hand_tcp", 74, 112, 0, 6, 0),
    ("frame_jacobian_local_panda_hand_tcp", 152, 250, 0, 7, 0),
    ("center_of_mass", 131, 169, 0, 7, 0),
    ("center_of_mass_jacobian", 344, 388, 0, 7, 0),
    ("centroidal_momentum_matrix", 1119, 1328, 0, 7, 0),
    ("centroidal_momentum", 485, 542, 0, 7, 0),
    ("frame_acceleration_bias_panda_hand_tcp", 201, 277, 0, 6, 0),
    ("inverse_dynamics_with_wrenches", 495, 572, 0, 7, 0),
    ("mass_matrix_and_bias", 645, 744, 0, 6, 0),
    ("solve_mass_matrix", 98, 126, 7, 0, 0),
    ("inverse_dynamics_derivatives", 4042, 4557, 0, 6, 0),
    ("gravity_torques_derivative", 526, 727, 0, 6, 0),
    ("coriolis_matrix", 1976, 2352, 0, 6, 0),
    ("regressor", 872, 1209, 0, 6, 0),
    ("inertial_parameters", 0, 0, 0, 0, 0),
];

fn print(model: &str, counts: &[OpCount]) {
    println!("{model}:");
    println!(
        "  {:36} {:>5} {:>5} {:>5} {:>5} {:>5}",
        "function", "add", "mul", "div", "trig", "sqrt"
    );
    for c in counts {
        println!(
            "  {:36} {:>5} {:>5} {:>5} {:>5} {:>5}",
            c.function, c.add, c.mul, c.div, c.trig, c.sqrt
        );
    }
}

fn check(model: &str, counts: &[OpCount], pinned: &[Pinned]) {
    print(model, counts);
    let got: Vec<Pinned> = counts
        .iter()
        .map(|c| (c.function, c.add, c.mul, c.div, c.trig, c.sqrt))
        .collect();
    let mut diff = Vec::new();
    for g in &got {
        match pinned.iter().find(|p| p.0 == g.0) {
            Some(p) if p == g => {}
            Some(p) => diff.push(format!("  pinned {p:?}\n  now    {g:?}")),
            None => diff.push(format!("  {}: generated {:?}, not pinned", g.0, g)),
        }
    }
    for p in pinned {
        if !got.iter().any(|g| g.0 == p.0) {
            diff.push(format!("  {}: pinned, no longer generated", p.0));
        }
    }
    assert!(
        diff.is_empty(),
        "{model}: the operation counts changed (update the pinned numbers if intended):\n{}",
        diff.join("\n")
    );
}

#[test]
fn two_link_operation_counts() {
    check("two_link", &TwoLink::<f64>::OPERATION_COUNTS, TWO_LINK);
}

#[test]
fn four_bar_operation_counts() {
    check("four_bar", &FourBar::<f64>::OPERATION_COUNTS, FOUR_BAR);
}

#[test]
fn five_bar_operation_counts() {
    check("five_bar", &FiveBar::<f64>::OPERATION_COUNTS, FIVE_BAR);
}

#[test]
fn panda_operation_counts() {
    check("panda", &Panda::<f64>::OPERATION_COUNTS, PANDA);
}

fn count(counts: &[OpCount], function: &str) -> OpCount {
    *counts
        .iter()
        .find(|c| c.function == function)
        .unwrap_or_else(|| panic!("no kernel `{function}`"))
}

/// The benchmark models' kernels: (model, counts, prefix of the tree kernels).
fn models() -> [(&'static str, &'static [OpCount], &'static str); 4] {
    [
        ("two_link", &TwoLink::<f64>::OPERATION_COUNTS, ""),
        ("four_bar", &FourBar::<f64>::OPERATION_COUNTS, "tree_"),
        ("five_bar", &FiveBar::<f64>::OPERATION_COUNTS, "tree_"),
        ("panda", &Panda::<f64>::OPERATION_COUNTS, ""),
    ]
}

/// On the Panda, the generated `τ = Gᵀ(M(Gθ̈ + Ġθ̇) + b)` costs less arithmetic than getting τ
/// from the other kernels: `H` and `B`, then `H θ̈ + B` (N² multiplications and N² additions).
///
/// Not asserted for the planar models, where it is false by design: their `mass_matrix` kernel
/// is evaluated with the ground joints at zero (H does not depend on them), so it is far
/// smaller than the part of inverse dynamics that multiplies θ̈ (two_link: 59 ops vs
/// 12 + 37 + 8; the kernel is still faster in time, with two `sin_cos` instead of three).
#[test]
fn panda_inverse_dynamics_costs_less_than_h_qdd_plus_b() {
    let counts = &Panda::<f64>::OPERATION_COUNTS;
    let n = Panda::<f64>::DOF;
    let id = count(counts, "inverse_dynamics").arithmetic();
    let h = count(counts, "mass_matrix").arithmetic();
    let b = count(counts, "bias").arithmetic();
    let via_h = h + b + 2 * n * n;
    println!(
        "panda: inverse_dynamics {id} ops, mass_matrix {h} + bias {b} + 2·N² {} = {via_h} ops",
        2 * n * n
    );
    assert!(
        id < via_h,
        "panda: inverse_dynamics {id} ops ≥ mass_matrix {h} + bias {b} + 2·{n}² = {via_h} ops"
    );
}

/// Inverse dynamics needs the same angles as the bias (θ̈ enters linearly): it must not call
/// more `sin`/`cos`/`sin_cos` than the bias kernel, on every model.
#[test]
fn inverse_dynamics_uses_no_more_trig_than_bias() {
    let mut failed = Vec::new();
    for (model, counts, prefix) in models() {
        let id = count(counts, &format!("{prefix}inverse_dynamics"));
        let b = count(counts, &format!("{prefix}bias"));
        println!(
            "{model}: trig calls: inverse_dynamics {}, bias {}",
            id.trig, b.trig
        );
        if id.trig > b.trig {
            failed.push(format!(
                "{model}: inverse_dynamics {} trig calls > bias {}",
                id.trig, b.trig
            ));
        }
    }
    assert!(failed.is_empty(), "{}", failed.join("\n"));
}
