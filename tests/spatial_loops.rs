//! Spatial closed loops (`loop NAME: revolute | spherical { … }` in the `spatial;` language),
//! through the same closed-loop machinery as the planar implicit closure (`cogdyn::closed`).
//!
//! - A spatial four-bar whose joint axes are all parallel (z) reproduces the planar four-bar of
//!   `examples/four_bar.rs` (defined here in the planar language): its revolute closure's
//!   out-of-plane rows vanish identically and are dropped, leaving 2 rows and 1 DOF; actuator
//!   torques along the example's quintic to 1e-9 (relative to the peak), `H`, `B` and energies
//!   to 1e-10.
//! - A genuinely spatial single loop (7 revolute axes in general position: a crank about z, a
//!   spherical joint made of three revolute joints, a revolute closure about a skew axis, a
//!   rocker about a tilted axis with a roll joint): loop residual after assembly ≤ 1e-12; power
//!   balance τ·θ̇ = dE/dt along a smooth motion (4th-order central difference, h = 1e-3 s) to
//!   1e-7 of the peak power; forward(inverse) round trip to 1e-9; the loop reactions satisfy
//!   every row of the cut tree's equations `τ_tree = τ_applied + Φ_θᵀ λ` to 1e-9.
//! - The planar four-bar driven at A and its spatial chain cut at the ground pivot D (a loop
//!   with `parent: ground` and a joint frame turned by `rpy`): torques to 1e-9 of the peak.
//! - A free 2 s swing of the spatial loop (RK4, 1 ms, through `Mechanism`): loop residual
//!   ≤ 1e-12, energy drift ≤ 1e-8 J; the spatial four-bar in `f32` matches `f64` to 1e-4.
//! - The four-bar's cut tree read from a URDF file with the `loop` item next to `urdf:` gives
//!   the DSL four-bar's torques (1e-12).
//! - A spherical closure (3 rows) of the same linkage, 3 DOF (the crank and two idle spins)
//!   with three actuators: the same checks.

#[path = "shared/spatial_loops.rs"]
#[macro_use]
mod spatial_loops;

use cogdyn::closed::ClosedMechanism;
use cogdyn::cog_mechanism;
use cogdyn::nalgebra::{SVector, Vector1, Vector2, Vector3, Vector4};
use spatial_loops::{SpatialLoop, SpatialLoopSpherical, TurntableFourBar};

cog_mechanism! {
    /// Fig. 4(b), as `examples/four_bar.rs` writes it.
    pub struct FourBar;
    param g = 9.81;
    gravity: [0.0, -g];
    link crank   { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    link coupler { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    link rocker  { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    joint A: revolute { parent: ground, child: crank, at: [0.0, 0.0] }
    joint B: revolute { parent: crank, child: coupler, at: [0.20, 0.0] }
    joint D: revolute { parent: ground, child: rocker, at: [0.20, 0.0], active }
    loop C: revolute { parent: coupler, child: rocker, at: [0.20, 0.0], child_at: [0.20, 0.0] }
}

cog_mechanism! {
    /// The same four-bar in the spatial language, every axis along z.
    pub struct SpatialFourBar;
    spatial;
    param g = 9.81;
    gravity: [0.0, -g, 0.0];
    link crank   { mass: 0.628, inertia: [1.0e-4, 2.2e-3, 2.11e-3], cog: [0.10, 0.0, 0.0] }
    link coupler { mass: 0.628, inertia: [2.0e-4, 2.3e-3, 2.11e-3], cog: [0.10, 0.0, 0.0] }
    link rocker  { mass: 0.628, inertia: [3.0e-4, 2.4e-3, 2.11e-3], cog: [0.10, 0.0, 0.0] }
    joint A: revolute { parent: ground, child: crank, axis: [0.0, 0.0, 1.0] }
    joint B: revolute { parent: crank, child: coupler, xyz: [0.20, 0.0, 0.0], axis: [0.0, 0.0, 1.0] }
    joint D: revolute { parent: ground, child: rocker, xyz: [0.20, 0.0, 0.0], axis: [0.0, 0.0, 1.0], active }
    loop C: revolute {
        parent: coupler, child: rocker, xyz: [0.20, 0.0, 0.0], child_xyz: [0.20, 0.0, 0.0],
        axis: [0.0, 0.0, 1.0]
    }
}

cog_mechanism! {
    /// The planar four-bar driven at A instead.
    pub struct FourBarA;
    param g = 9.81;
    gravity: [0.0, -g];
    link crank   { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    link coupler { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    link rocker  { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    joint A: revolute { parent: ground, child: crank, at: [0.0, 0.0], active }
    joint B: revolute { parent: crank, child: coupler, at: [0.20, 0.0] }
    joint D: revolute { parent: ground, child: rocker, at: [0.20, 0.0] }
    loop C: revolute { parent: coupler, child: rocker, at: [0.20, 0.0], child_at: [0.20, 0.0] }
}

cog_mechanism! {
    /// The spatial four-bar as a chain A → B → C cut at the ground pivot D (a loop whose parent
    /// is the ground), its joint frame turned by `rpy` so that the axis `x` of the joint frame is
    /// the ground's −z.
    pub struct SpatialFourBarCutAtD;
    spatial;
    param g = 9.81;
    gravity: [0.0, -g, 0.0];
    link crank   { mass: 0.628, inertia: [1.0e-4, 2.2e-3, 2.11e-3], cog: [0.10, 0.0, 0.0] }
    link coupler { mass: 0.628, inertia: [2.0e-4, 2.3e-3, 2.11e-3], cog: [0.10, 0.0, 0.0] }
    link rocker  { mass: 0.628, inertia: [3.0e-4, 2.4e-3, 2.11e-3], cog: [0.10, 0.0, 0.0] }
    joint A: revolute { parent: ground, child: crank, axis: [0.0, 0.0, 1.0], active }
    joint B: revolute { parent: crank, child: coupler, xyz: [0.20, 0.0, 0.0], axis: [0.0, 0.0, 1.0] }
    joint C: revolute { parent: coupler, child: rocker, xyz: [0.20, 0.0, 0.0], axis: [0.0, 0.0, 1.0] }
    loop D: revolute {
        parent: ground, child: rocker, xyz: [0.20, 0.0, 0.0], rpy: [0.0, PI / 2.0, 0.0],
        child_xyz: [0.20, 0.0, 0.0], axis: [1.0, 0.0, 0.0]
    }
}

cog_mechanism! {
    /// The four-bar's cut tree read from a URDF file, closed by a `loop` item next to it.
    pub struct UrdfFourBar;
    urdf: "tests/fixtures/urdf/four_bar_tree.urdf";
    param g = 9.81;
    gravity: [0.0, -g, 0.0];
    // With loops, `actuated` names the actuators; the other joints stay passive coordinates.
    actuated: [D];
    loop C: revolute {
        parent: coupler, child: rocker, xyz: [0.20, 0.0, 0.0], child_xyz: [0.20, 0.0, 0.0],
        axis: [0.0, 0.0, 1.0]
    }
}

cog_mechanism! {
    /// `SpatialLoop` with the closing joint's child axis declared reversed (the same joint).
    pub struct SpatialLoopReversedAxis;
    spatial;
    param g = 9.81;
    gravity: [0.0, 0.0, -g];
    link crank   { mass: 0.8, inertia: [0.001, 0.0001, 0.0, 0.002, 0.0, 0.0025], cog: [0.075, 0.01, 0.0] }
    link bx      { mass: 0.02, inertia: [1e-6, 1e-6, 1e-6] }
    link by      { mass: 0.02, inertia: [1e-6, 1e-6, 1e-6] }
    link coupler { mass: 1.1, inertia: [0.0005, 0.0, 0.0001, 0.008, 0.0, 0.0082], cog: [0.15, 0.0, 0.01] }
    link rocker  { mass: 0.6, inertia: [0.002, 0.0021, 0.0003], cog: [0.0, 0.0, 0.05] }
    link fork    { mass: 0.3, inertia: [0.0009, 0.0002, 0.0, 0.001, 0.0, 0.0005], cog: [0.01, 0.0, 0.15] }
    joint A: revolute { parent: ground, child: crank, axis: [0.0, 0.0, 1.0], active }
    joint Bx: revolute { parent: crank, child: bx, xyz: [0.15, 0.0, 0.0], axis: [1.0, 0.0, 0.0] }
    joint By: revolute { parent: bx, child: by, axis: [0.0, 1.0, 0.0] }
    joint Bz: revolute { parent: by, child: coupler, axis: [0.0, 0.0, 1.0] }
    joint D: revolute { parent: ground, child: rocker, xyz: [0.45, 0.0, -0.2], axis: [0.0, 1.0, 0.3] }
    joint E: revolute { parent: rocker, child: fork, axis: [0.0, 0.0, 1.0] }
    loop C: revolute {
        parent: coupler, child: fork, xyz: [0.3, 0.0, 0.0], child_xyz: [0.0, 0.0, 0.2],
        axis: [0.0, 0.6, 0.8], child_axis: [0.0, -0.6, -0.8]
    }
}

cog_mechanism! {
    /// `SpatialFourBar` with its loop points named by frames (`xyz: FRAME`, `child_xyz: FRAME`).
    pub struct SpatialFourBarFrames;
    spatial;
    param g = 9.81;
    gravity: [0.0, -g, 0.0];
    link crank   { mass: 0.628, inertia: [1.0e-4, 2.2e-3, 2.11e-3], cog: [0.10, 0.0, 0.0] }
    link coupler { mass: 0.628, inertia: [2.0e-4, 2.3e-3, 2.11e-3], cog: [0.10, 0.0, 0.0] }
    link rocker  { mass: 0.628, inertia: [3.0e-4, 2.4e-3, 2.11e-3], cog: [0.10, 0.0, 0.0] }
    joint A: revolute { parent: ground, child: crank, axis: [0.0, 0.0, 1.0] }
    joint B: revolute { parent: crank, child: coupler, xyz: [0.20, 0.0, 0.0], axis: [0.0, 0.0, 1.0] }
    joint D: revolute { parent: ground, child: rocker, xyz: [0.20, 0.0, 0.0], axis: [0.0, 0.0, 1.0], active }
    frame coupler_end { link: coupler, xyz: [0.20, 0.0, 0.0] }
    frame rocker_end { link: rocker, xyz: [0.20, 0.0, 0.0], rpy: [0.0, 0.0, 0.3] }
    loop C: revolute { parent: coupler, child: rocker, xyz: coupler_end, child_xyz: rocker_end, axis: [0.0, 0.0, 1.0] }
}

/// A loop point named by a frame is that frame's origin: the same loop as with the numbers.
#[test]
fn loop_points_may_name_frames() {
    let (numbers, frames) = (SpatialFourBar::new(), SpatialFourBarFrames::new());
    assert_eq!(
        SpatialFourBarFrames::<f64>::LOOP_ROWS,
        SpatialFourBar::<f64>::LOOP_ROWS
    );
    for k in 0..6 {
        let th = 0.5 + 0.3 * f64::from(k);
        let q = SVector::from([th, -th, th]);
        assert_eq!(frames.loop_residual(&q), numbers.loop_residual(&q));
        assert_eq!(frames.loop_jacobian(&q), numbers.loop_jacobian(&q));
        let (qda, qdda) = (Vector1::new(1.0 - 0.2 * f64::from(k)), Vector1::new(0.5));
        assert_eq!(
            frames.inverse_dynamics_at(&q, &qda, &qdda),
            numbers.inverse_dynamics_at(&q, &qda, &qdda)
        );
    }
}

/// Quintic rest-to-rest `a → b` in `T`: position, rate, acceleration at `t`.
fn quintic(a: f64, b: f64, t_end: f64, t: f64) -> (f64, f64, f64) {
    let s = t / t_end;
    let d = b - a;
    (
        a + d * (10.0 * s.powi(3) - 15.0 * s.powi(4) + 6.0 * s.powi(5)),
        d * (30.0 * s.powi(2) - 60.0 * s.powi(3) + 30.0 * s.powi(4)) / t_end,
        d * (60.0 * s - 180.0 * s.powi(2) + 120.0 * s.powi(3)) / (t_end * t_end),
    )
}

#[test]
fn parallel_axes_reproduce_the_planar_four_bar() {
    assert_eq!(SpatialFourBar::<f64>::DOF, 1);
    assert_eq!(SpatialFourBar::<f64>::NUM_JOINTS, 3);
    // The z gap and both axis tilts vanish identically for parallel axes.
    assert_eq!(SpatialFourBar::<f64>::LOOP_ROWS, ["C: x gap", "C: y gap"]);
    assert_eq!(SpatialFourBar::<f64>::COORDINATE_NAMES, ["D"]);
    let planar = FourBar::new();
    let spatial = SpatialFourBar::new();
    let (start, end) = (60f64.to_radians(), 120f64.to_radians());
    let (mut warm_p, mut warm_s) = (
        Vector3::new(start, -start, start),
        Vector3::new(start, -start, start),
    );
    let mut rows = Vec::new();
    for i in 0..=100 {
        let t = i as f64 * 0.01;
        let (th, dth, ddth) = quintic(start, end, 1.0, t);
        let (qa, qda, qdda) = (Vector1::new(th), Vector1::new(dth), Vector1::new(ddth));
        let qp = planar.solve_from(&qa, &mut warm_p).unwrap().q;
        let asm = spatial.solve_from(&qa, &mut warm_s).unwrap();
        assert!(asm.residual <= 1e-13, "residual {}", asm.residual);
        assert!((asm.q - qp).amax() < 1e-11, "t = {t}: {} vs {}", asm.q, qp);
        let tp = planar.inverse_dynamics_at(&qp, &qda, &qdda).unwrap()[0];
        let ts = spatial.inverse_dynamics_at(&asm.q, &qda, &qdda).unwrap()[0];
        rows.push((t, tp, ts));
        let (hp, hs) = (
            planar.mass_matrix_at(&qp).unwrap()[0],
            spatial.mass_matrix_at(&asm.q).unwrap()[0],
        );
        assert!((hp - hs).abs() <= 1e-10 * hp.abs(), "H: {hp} vs {hs}");
        let (bp, bs) = (
            planar.bias_at(&qp, &qda).unwrap()[0],
            spatial.bias_at(&asm.q, &qda).unwrap()[0],
        );
        assert!(
            (bp - bs).abs() <= 1e-10 * (1.0 + bp.abs()),
            "B: {bp} vs {bs}"
        );
        let (ep, es) = (
            planar.kinetic_energy_at(&qp, &qda).unwrap() + planar.tree_potential_energy(&qp),
            spatial.kinetic_energy_at(&asm.q, &qda).unwrap()
                + spatial.tree_potential_energy(&asm.q),
        );
        assert!(
            (ep - es).abs() <= 1e-12 * (1.0 + ep.abs()),
            "E: {ep} vs {es}"
        );
        // The loop reactions are the planar ones (x, y), the z-row dropped.
        let tau = Vector1::new(ts);
        let lp = planar
            .constraint_forces_at(&qp, &qda, &qdda, &Vector1::new(tp))
            .unwrap();
        let ls = spatial
            .constraint_forces_at(&asm.q, &qda, &qdda, &tau)
            .unwrap();
        assert!(
            (lp - ls).amax() <= 1e-9 * (1.0 + lp.amax()),
            "λ: {lp} vs {ls}"
        );
    }
    let peak = rows.iter().map(|r| r.1.abs()).fold(0.0, f64::max);
    let worst = rows.iter().map(|r| (r.1 - r.2).abs()).fold(0.0, f64::max);
    eprintln!("four-bar: peak |τ_D| = {peak:.6} N m, max |τ_planar − τ_spatial| = {worst:.3e}");
    assert!(worst <= 1e-9 * peak, "{worst} > 1e-9 · {peak}");
}

/// The checks of a spatial closed mechanism along `θa(t) = qa0 + amp · sin(ω t)`:
/// residual after assembly, power balance, forward(inverse), loop reactions in the tree's
/// equations. `$n`, `$d`, `$a`: tree coordinates, DOF, actuators (= DOF here).
macro_rules! closed_checks {
    ($mech:ident, $n:literal, $d:literal, $amp:expr, $omega:expr) => {{
        let m = $mech::new();
        let amp: SVector<f64, $d> = $amp;
        let omega: SVector<f64, $d> = $omega;
        let motion = |t: f64| {
            let qa = SVector::<f64, $d>::from_fn(|k, _| amp[k] * (omega[k] * t).sin());
            let qda = SVector::<f64, $d>::from_fn(|k, _| amp[k] * omega[k] * (omega[k] * t).cos());
            let qdda = SVector::<f64, $d>::from_fn(|k, _| {
                -amp[k] * omega[k] * omega[k] * (omega[k] * t).sin()
            });
            (qa, qda, qdda)
        };
        // Closed at q = 0 (the default `assembly_mode`): `solve` continues from there.
        let energy = |t: f64| {
            let (qa, qda, _) = motion(t);
            let q = m.solve(&qa).unwrap().q;
            m.kinetic_energy_at(&q, &qda).unwrap() + m.tree_potential_energy(&q)
        };
        let h = 1e-3;
        let (mut peak_power, mut worst_power) = (0.0f64, 0.0f64);
        let (mut worst_residual, mut worst_round_trip, mut worst_reaction) = (0.0f64, 0.0f64, 0.0f64);
        let mut iterations = 0;
        let samples = 60;
        for i in 0..=samples {
            let t = 0.05 + i as f64 * 1.5 / samples as f64;
            let (qa, qda, qdda) = motion(t);
            let asm = m.solve(&qa).unwrap();
            iterations += asm.iterations;
            let q = asm.q;
            let residual = m.loop_residual(&q).amax();
            worst_residual = worst_residual.max(residual);
            let tau = m.inverse_dynamics_at(&q, &qda, &qdda).unwrap();
            // Power balance: actuator power = dE/dt.
            let power = (m.actuator_map(&q).unwrap().transpose() * tau).dot(&qda);
            let de = (-energy(t + 2.0 * h) + 8.0 * energy(t + h) - 8.0 * energy(t - h)
                + energy(t - 2.0 * h))
                / (12.0 * h);
            peak_power = peak_power.max(power.abs());
            worst_power = worst_power.max((power - de).abs());
            // Forward(inverse).
            let back = m.forward_dynamics_at(&q, &qda, &tau).unwrap();
            worst_round_trip = worst_round_trip.max((back - qdda).amax() / (1.0 + qdda.amax()));
            // The reactions close the tree's equations in every row.
            let lambda = m.constraint_forces_at(&q, &qda, &qdda, &tau).unwrap();
            let (qd, qdd) = m.joint_motion(&q, &qda, &qdda).unwrap();
            let mut applied = SVector::<f64, $n>::zeros();
            for (k, &j) in $mech::<f64>::ACTUATED.iter().enumerate() {
                applied[j] = tau[k];
            }
            let tree = m.tree_inverse_dynamics(&q, &qd, &qdd);
            let rhs = applied + m.loop_jacobian(&q).transpose() * lambda;
            worst_reaction = worst_reaction.max((tree - rhs).amax() / (1.0 + tree.amax()));
        }
        eprintln!(
            "{}: residual ≤ {worst_residual:.2e}, power {worst_power:.2e} of peak {peak_power:.4}, round trip {worst_round_trip:.2e}, reactions {worst_reaction:.2e}, {:.2} Newton iterations per call",
            stringify!($mech),
            iterations as f64 / (samples + 1) as f64
        );
        assert!(worst_residual <= 1e-12, "residual {worst_residual}");
        assert!(worst_power <= 1e-7 * peak_power, "power {worst_power} vs {peak_power}");
        assert!(worst_round_trip <= 1e-9, "round trip {worst_round_trip}");
        assert!(worst_reaction <= 1e-9, "reactions {worst_reaction}");
    }};
}

#[test]
fn a_loop_on_the_ground_with_a_turned_joint_frame() {
    assert_eq!(
        SpatialFourBarCutAtD::<f64>::LOOP_ROWS,
        // Gap rows are along the parent joint frame's axes: pitched by 90°, its x is the
        // world's −z (the row that vanishes), its y and z the world's y and x.
        ["D: y gap", "D: z gap"]
    );
    let mut planar = FourBarA::new();
    let mut spatial = SpatialFourBarCutAtD::new();
    let (start, end) = (60f64.to_radians(), 120f64.to_radians());
    planar.assembly_mode = Vector3::new(start, -start, start);
    // Crank at φ, coupler level, rocker pointing from C down to D.
    spatial.assembly_mode = Vector3::new(start, -start, start + std::f64::consts::PI);
    let mut worst = 0.0f64;
    let mut peak = 0.0f64;
    for i in 0..=100 {
        let (th, dth, ddth) = quintic(start, end, 1.0, i as f64 * 0.01);
        let (qa, qda, qdda) = (Vector1::new(th), Vector1::new(dth), Vector1::new(ddth));
        let a = planar.actuator_torques(&qa, &qda, &qdda).unwrap()[0];
        let b = spatial.actuator_torques(&qa, &qda, &qdda).unwrap()[0];
        peak = peak.max(a.abs());
        worst = worst.max((a - b).abs());
        let q = spatial.solve(&qa).unwrap().q;
        // Still the parallelogram: the coupler stays level.
        assert!((q[0] + q[1]).abs() < 1e-11, "{q}");
    }
    eprintln!("four-bar driven at A, cut at D: peak |τ_A| = {peak:.6}, max diff {worst:.3e}");
    assert!(worst <= 1e-9 * peak, "{worst} vs {peak}");
}

#[test]
fn loop_next_to_a_urdf() {
    assert_eq!(UrdfFourBar::<f64>::JOINT_NAMES, ["A", "B", "D"]);
    assert_eq!(UrdfFourBar::<f64>::COORDINATE_NAMES, ["D"]);
    assert_eq!(UrdfFourBar::<f64>::LOOP_ROWS.len(), 2);
    let mut urdf = UrdfFourBar::new();
    let mut dsl = SpatialFourBar::new();
    let start = 60f64.to_radians();
    urdf.assembly_mode = Vector3::new(start, -start, start);
    dsl.assembly_mode = Vector3::new(start, -start, start);
    for i in 0..=20 {
        let (th, dth, ddth) = quintic(start, 120f64.to_radians(), 1.0, i as f64 * 0.05);
        let (qa, qda, qdda) = (Vector1::new(th), Vector1::new(dth), Vector1::new(ddth));
        let a = urdf.actuator_torques(&qa, &qda, &qdda).unwrap()[0];
        let b = dsl.actuator_torques(&qa, &qda, &qdda).unwrap()[0];
        assert!((a - b).abs() <= 1e-12 * (1.0 + b.abs()), "{a} vs {b}");
    }
}

cog_mechanism! {
    /// The URDF four-bar without an actuator: its coordinate named by `independent:`.
    pub struct UrdfPassiveFourBar;
    urdf: "tests/fixtures/urdf/four_bar_tree.urdf";
    param g = 9.81;
    gravity: [0.0, -g, 0.0];
    independent: [D];
    loop C: revolute {
        parent: coupler, child: rocker, xyz: [0.20, 0.0, 0.0], child_xyz: [0.20, 0.0, 0.0],
        axis: [0.0, 0.0, 1.0]
    }
}

/// A passive URDF loop (`independent:`, no `actuated:`) has the driven one's dynamics in the
/// same coordinate and no actuator.
#[test]
fn passive_urdf_loop() {
    assert_eq!(UrdfPassiveFourBar::<f64>::ACTUATED, [0usize; 0]);
    assert_eq!(UrdfPassiveFourBar::<f64>::COORDINATE_NAMES, ["D"]);
    let (passive, driven) = (UrdfPassiveFourBar::new(), UrdfFourBar::new());
    let start = 60f64.to_radians();
    let mut warm = Vector3::new(start, -start, start);
    for i in 0..=10 {
        let th = start + 0.05 * i as f64;
        let q = driven.solve_from(&Vector1::new(th), &mut warm).unwrap().q;
        assert_eq!(passive.mass_matrix_at(&q), driven.mass_matrix_at(&q));
        let qd = Vector1::new(0.7);
        assert_eq!(passive.bias_at(&q, &qd), driven.bias_at(&q, &qd));
        let qdd = passive
            .forward_dynamics_at(&q, &qd, &SVector::<f64, 0>::zeros())
            .unwrap();
        let want = driven
            .forward_dynamics_at(&q, &qd, &Vector1::new(0.0))
            .unwrap();
        assert!((qdd - want).amax() <= 1e-12 * (1.0 + want.amax()));
    }
}

/// The four-bar on a turntable about x has 2 degrees of freedom (the out-of-plane row, redundant
/// only in the turning frame, is dropped). Held at a table angle ψ (ψ̇ = ψ̈ = 0), the torque at D
/// is the planar four-bar's (Fig. 4(b), checked against absolute coordinates in `closed_loops`)
/// under the in-plane gravity `g cos ψ` ([`held_table_against_planar`]); a free 2-DOF motion (table spinning, linkage swinging) keeps the
/// loop closed and conserves energy.
#[test]
fn a_four_bar_on_a_turntable_about_x() {
    assert_eq!(TurntableFourBar::<f64>::DOF, 2);
    assert_eq!(TurntableFourBar::<f64>::COORDINATE_NAMES, ["T", "D"]);
    assert_eq!(TurntableFourBar::<f64>::LOOP_ROWS, ["C: x gap", "C: y gap"]);
    let table = TurntableFourBar::new();
    let worst = held_table_against_planar(&table, [1.0, 0.0, 0.0]);
    let start = 60f64.to_radians();
    assert!(worst <= 1e-10, "τD vs the planar four-bar: {worst:e}");

    // A frame of the closed mechanism in (ψ, θD): `J E` against central differences of its
    // position along each independent coordinate, and its local Jacobian's angular rows.
    let qa = Vector2::new(0.4, 1.2);
    let mut warm = Vector4::new(0.4, 1.2, -1.2, 1.2);
    let q = table.solve_from(&qa, &mut warm).unwrap().q;
    let j = table.frame_jacobian_mid_at(&q).unwrap();
    let jl = table.frame_jacobian_local_mid_at(&q).unwrap();
    let r = table.tree_frame_rotation_mid(&q);
    for k in 0..2 {
        let mut d = Vector2::zeros();
        d[k] = 1e-6;
        let (mut wp, mut wm) = (warm, warm);
        let pp = table.tree_frame_position_mid(&table.solve_from(&(qa + d), &mut wp).unwrap().q);
        let pm = table.tree_frame_position_mid(&table.solve_from(&(qa - d), &mut wm).unwrap().q);
        let fd = (pp - pm) / 2e-6;
        assert!(
            (j.fixed_view::<3, 1>(0, k) - fd).amax() <= 1e-8,
            "J E column {k}"
        );
        let w = r.transpose() * j.fixed_view::<3, 1>(3, k);
        assert!((jl.fixed_view::<3, 1>(3, k) - w).amax() <= 1e-12);
    }
    assert!(
        table
            .frame_acceleration_bias_mid_at(&q, &Vector2::new(1.0, -0.5))
            .is_ok()
    );

    use cogdyn::Mechanism;
    use cogdyn::integrate::{State, rk4};
    let q0 = table
        .assemble(
            &Vector2::new(0.3, start),
            &Vector4::new(0.3, start, -start, start),
        )
        .unwrap()
        .q;
    let sim = table.tracking(q0);
    let free = |_t: f64, _q: &Vector2<f64>, _qd: &Vector2<f64>| Vector2::zeros();
    let mut s = State::new(0.0, Vector2::new(0.3, start), Vector2::new(2.0, 0.0));
    let e0 = sim.energy(&s.q, &s.qd);
    assert!(e0.is_finite());
    let (mut drift, mut residual, mut swing) = (0.0f64, 0.0f64, 0.0f64);
    for _ in 0..10 {
        s = rk4(&sim, free, s, 1e-3, 100).expect("integration");
        drift = drift.max((sim.energy(&s.q, &s.qd) - e0).abs());
        residual = residual.max(table.loop_residual(&sim.configuration()).amax());
        swing = swing.max((s.q[1] - start).abs());
    }
    eprintln!(
        "turntable four-bar, 1 s free: |ΔE| ≤ {drift:.2e} J of {e0:.4} J, residual ≤ {residual:.2e}, rocker swing {swing:.3} rad, table at {:.3} rad; τD vs planar {worst:.1e}",
        s.q[0]
    );
    assert!(swing > 0.1 && (s.q[0] - 0.3).abs() > 0.5, "it moved");
    assert!(residual <= 1e-12, "residual {residual}");
    assert!(drift <= 1e-8 * e0.abs().max(1.0), "energy drift {drift}");
}

cog_mechanism! {
    /// `closed_loops`' planar slider-crank cut at the slide (a prismatic loop joint whose points
    /// are off the pin; the pin runs along y = 0.03).
    pub struct PlanarSliderCrankCutAtSlide;
    param g = 9.81;
    gravity: [0.0, -g];
    link crank  { mass: 0.5, inertia: 1e-4, cog: [0.025, 0.0] }
    link rod    { mass: 1.0, inertia: 4e-3, cog: [0.10, 0.0] }
    link slider { mass: 2.0, inertia: 1e-3, cog: [0.0, 0.0] }
    joint crank: revolute { parent: ground, child: crank, at: [0.0, 0.0], active }
    joint A: revolute { parent: crank, child: rod, at: [0.05, 0.0] }
    joint B: revolute { parent: rod, child: slider, at: [0.20, 0.0] }
    loop slide: prismatic {
        parent: ground, child: slider, at: [0.1, 0.01], child_at: [0.03, -0.02], axis: [1.0, 0.0]
    }
}

cog_mechanism! {
    /// The same slider-crank in the spatial language: a spatial prismatic loop joint.
    pub struct SpatialSliderCrankCutAtSlide;
    spatial;
    param g = 9.81;
    gravity: [0.0, -g, 0.0];
    link crank  { mass: 0.5, inertia: [3e-5, 9e-5, 1e-4], cog: [0.025, 0.0, 0.0] }
    link rod    { mass: 1.0, inertia: [1e-4, 4.1e-3, 4e-3], cog: [0.10, 0.0, 0.0] }
    link slider { mass: 2.0, inertia: [6e-4, 8e-4, 1e-3] }
    joint crank: revolute { parent: ground, child: crank, axis: [0.0, 0.0, 1.0], active }
    joint A: revolute { parent: crank, child: rod, xyz: [0.05, 0.0, 0.0], axis: [0.0, 0.0, 1.0] }
    joint B: revolute { parent: rod, child: slider, xyz: [0.20, 0.0, 0.0], axis: [0.0, 0.0, 1.0] }
    loop slide: prismatic {
        parent: ground, child: slider, xyz: [0.1, 0.01, 0.0], child_xyz: [0.03, -0.02, 0.0],
        axis: [1.0, 0.0, 0.0]
    }
}

cog_mechanism! {
    /// The four-bar as the chain A → B → C → D ending in a stub link welded to the ground at D
    /// (a fixed loop joint): the planar four-bar driven at A.
    pub struct WeldedFourBar;
    spatial;
    param g = 9.81;
    gravity: [0.0, -g, 0.0];
    link crank   { mass: 0.628, inertia: [1.0e-4, 2.2e-3, 2.11e-3], cog: [0.10, 0.0, 0.0] }
    link coupler { mass: 0.628, inertia: [2.0e-4, 2.3e-3, 2.11e-3], cog: [0.10, 0.0, 0.0] }
    link rocker  { mass: 0.628, inertia: [3.0e-4, 2.4e-3, 2.11e-3], cog: [0.10, 0.0, 0.0] }
    link stub    { mass: 0.3, inertia: [1e-4, 1e-4, 1e-4], cog: [0.02, 0.01, 0.0] }
    joint A: revolute { parent: ground, child: crank, axis: [0.0, 0.0, 1.0], active }
    joint B: revolute { parent: crank, child: coupler, xyz: [0.20, 0.0, 0.0], axis: [0.0, 0.0, 1.0] }
    joint C: revolute { parent: coupler, child: rocker, xyz: [0.20, 0.0, 0.0], axis: [0.0, 0.0, 1.0] }
    joint D: revolute { parent: rocker, child: stub, xyz: [0.20, 0.0, 0.0], axis: [0.0, 0.0, 1.0] }
    loop W: fixed { parent: ground, child: stub, xyz: [0.20, 0.0, 0.0] }
}

/// Spatial prismatic and fixed (weld) loop joints: with parallel axes they keep exactly the
/// planar rows, and the torques are the planar mechanisms' (which `closed_loops` checks
/// against absolute coordinates).
#[test]
fn prismatic_and_fixed_spatial_closures() {
    assert_eq!(SpatialSliderCrankCutAtSlide::<f64>::DOF, 1);
    assert_eq!(SpatialSliderCrankCutAtSlide::<f64>::LOOP_ROWS.len(), 2);
    assert!(SpatialSliderCrankCutAtSlide::<f64>::LOOP_ROWS.contains(&"slide: twist about z"));
    assert_eq!(WeldedFourBar::<f64>::DOF, 1);
    assert_eq!(
        WeldedFourBar::<f64>::LOOP_ROWS,
        ["W: x gap", "W: y gap", "W: twist about z"]
    );

    let (planar, spatial) = (
        PlanarSliderCrankCutAtSlide::new(),
        SpatialSliderCrankCutAtSlide::new(),
    );
    let beta = (0.03f64 / 0.20).asin();
    let mut warm_p = Vector3::new(0.0, beta, -beta);
    let mut warm_s = warm_p;
    let (mut worst, mut peak) = (0.0f64, 0.0f64);
    for i in 0..=100 {
        let (th, dth, ddth) = quintic(0.0, 2.0 * std::f64::consts::PI, 1.0, i as f64 * 0.01);
        let (qa, qda, qdda) = (Vector1::new(th), Vector1::new(dth), Vector1::new(ddth));
        let qp = planar.solve_from(&qa, &mut warm_p).unwrap().q;
        let qs = spatial.solve_from(&qa, &mut warm_s).unwrap().q;
        assert!((qp - qs).amax() <= 1e-10, "{qp} vs {qs}");
        let a = planar.inverse_dynamics_at(&qp, &qda, &qdda).unwrap()[0];
        let b = spatial.inverse_dynamics_at(&qs, &qda, &qdda).unwrap()[0];
        peak = peak.max(a.abs());
        worst = worst.max((a - b).abs());
    }
    eprintln!("prismatic loop: peak |τ| = {peak:.4} N m, spatial vs planar {worst:.1e}");
    assert!(worst <= 1e-9 * peak, "{worst} vs {peak}");

    let (planar, welded) = (FourBarA::new(), WeldedFourBar::new());
    let (start, end) = (60f64.to_radians(), 120f64.to_radians());
    let pi = std::f64::consts::PI;
    let mut warm_p = Vector3::new(start, -start, start);
    let mut warm_w = Vector4::new(start, -start, start + pi, -(start + pi));
    let (mut worst, mut peak) = (0.0f64, 0.0f64);
    for i in 0..=100 {
        let (th, dth, ddth) = quintic(start, end, 1.0, i as f64 * 0.01);
        let (qa, qda, qdda) = (Vector1::new(th), Vector1::new(dth), Vector1::new(ddth));
        let qp = planar.solve_from(&qa, &mut warm_p).unwrap().q;
        let qw = welded.solve_from(&qa, &mut warm_w).unwrap().q;
        // The stub stays welded: its absolute angle (A + B + C + D) is zero.
        assert!((qw.sum()).abs() <= 1e-12, "{qw}");
        let a = planar.inverse_dynamics_at(&qp, &qda, &qdda).unwrap()[0];
        let b = welded.inverse_dynamics_at(&qw, &qda, &qdda).unwrap()[0];
        peak = peak.max(a.abs());
        worst = worst.max((a - b).abs());
        // The weld's reaction closes the tree's equations in every row.
        let tau = Vector1::new(b);
        let lambda = welded.constraint_forces_at(&qw, &qda, &qdda, &tau).unwrap();
        let (qd, qdd) = welded.joint_motion(&qw, &qda, &qdda).unwrap();
        let mut applied = SVector::<f64, 4>::zeros();
        applied[0] = b;
        let lhs = welded.tree_inverse_dynamics(&qw, &qd, &qdd);
        let rhs = applied + welded.loop_jacobian(&qw).transpose() * lambda;
        assert!((lhs - rhs).amax() <= 1e-9 * (1.0 + lhs.amax()));
    }
    eprintln!("fixed (weld) loop: peak |τ| = {peak:.4} N m, welded vs planar {worst:.1e}");
    assert!(worst <= 1e-9 * peak, "{worst} vs {peak}");
}

/// A weld also "closes" with the stub turned by half a turn about the joint axis: the gap rows
/// and the one twist row (`e_x·c_y = sin(A + B + C + D)`) vanish there too. That root is
/// rejected as `LoopFlipped` (naming a row of the weld), while the true assembly, a warm start
/// from it and the stateless `solve` are accepted with the alignment checks at +1.
#[test]
fn a_weld_closed_turned_over_is_rejected() {
    use cogdyn::DynamicsError;
    let mut welded = WeldedFourBar::new();
    let start = 60f64.to_radians();
    let pi = std::f64::consts::PI;
    let mut warm = Vector4::new(start, -start, start + pi, -(start + pi));
    welded.assembly_mode = warm;
    let qa = Vector1::new(start + 0.3);
    let q = welded.solve_from(&qa, &mut warm).unwrap().q;
    let a = welded.loop_alignment(&q);
    assert!((a.add_scalar(-1.0)).amax() <= 1e-12, "{a}");
    assert!((welded.solve(&qa).unwrap().q - q).amax() <= 1e-12);
    assert_eq!(welded.assemble(&qa, &q).unwrap().q, q);
    let mut turned = q;
    turned[3] += pi;
    // A root of every kept row ...
    assert!(welded.loop_residual(&turned).amax() <= 1e-12);
    // ... that is not an assembly.
    assert!((welded.loop_alignment(&turned).add_scalar(1.0)).amax() <= 1e-12);
    match welded.assemble(&qa, &turned) {
        Err(DynamicsError::LoopFlipped { row }) => {
            assert!(WeldedFourBar::<f64>::LOOP_ROWS[row].starts_with("W: "));
        }
        other => panic!("{other:?}"),
    }
    // The closed-loop regressor of the spatial weld: `Y_a π` is the generalized force on θa.
    let (qda, qdda) = (Vector1::new(0.8), Vector1::new(-1.3));
    let y = welded.regressor_at(&q, &qda, &qdda).unwrap();
    let tau = welded.generalized_forces_at(&q, &qda, &qdda).unwrap();
    assert_eq!(y.ncols(), 10 * WeldedFourBar::<f64>::LINK_NAMES.len());
    assert!((y * welded.inertial_parameters() - tau).amax() <= 1e-12 * (1.0 + tau.amax()));
    // Near the turned-over root Newton converges to it: still rejected.
    turned[3] += 0.05;
    assert!(matches!(
        welded.assemble(&qa, &turned),
        Err(DynamicsError::LoopFlipped { .. })
    ));
}

#[test]
fn spatial_revolute_closure() {
    assert_eq!(SpatialLoop::<f64>::DOF, 1);
    assert_eq!(SpatialLoop::<f64>::NUM_JOINTS, 6);
    assert_eq!(SpatialLoop::<f64>::LOOP_ROWS.len(), 5);
    assert_eq!(SpatialLoop::<f64>::COORDINATE_NAMES, ["A"]);
    for c in SpatialLoop::<f64>::OPERATION_COUNTS
        .iter()
        .filter(|c| c.function.starts_with("loop_"))
    {
        eprintln!(
            "SpatialLoop {}: {} add, {} mul, {} trig",
            c.function, c.add, c.mul, c.trig
        );
    }
    // Closed at q = 0 by construction.
    let m = SpatialLoop::new();
    assert!(m.loop_residual(&SVector::zeros()).amax() < 1e-15);
    closed_checks!(SpatialLoop, 6, 1, Vector1::new(0.6), Vector1::new(2.0));
    // A revolute closure's axis sign is not part of its definition: declared reversed, the
    // same joint assembles the same way (no `LoopFlipped`) with the same dynamics.
    let r = SpatialLoopReversedAxis::new();
    let (mut wm, mut wr) = (SVector::zeros(), SVector::zeros());
    for k in 1..=6 {
        let qa = Vector1::new(0.1 * k as f64);
        let q = m.solve_from(&qa, &mut wm).unwrap().q;
        assert!((r.solve_from(&qa, &mut wr).unwrap().q - q).amax() <= 1e-12);
        let (qda, qdda) = (Vector1::new(1.0), Vector1::new(-0.5));
        let (a, b) = (
            m.generalized_forces_at(&q, &qda, &qdda).unwrap(),
            r.generalized_forces_at(&q, &qda, &qdda).unwrap(),
        );
        assert!((a - b).amax() <= 1e-12 * (1.0 + a.amax()), "{a} vs {b}");
    }
}

#[test]
fn spatial_spherical_closure() {
    assert_eq!(SpatialLoopSpherical::<f64>::DOF, 3);
    assert_eq!(SpatialLoopSpherical::<f64>::LOOP_ROWS.len(), 3);
    assert_eq!(
        SpatialLoopSpherical::<f64>::COORDINATE_NAMES,
        ["A", "Bx", "E"]
    );
    closed_checks!(
        SpatialLoopSpherical,
        6,
        3,
        Vector3::new(0.5, 0.3, 0.4),
        Vector3::new(2.0, 1.3, 3.1)
    );
}

#[test]
fn spatial_loop_through_the_mechanism_trait() {
    use cogdyn::Mechanism;
    let m = SpatialLoop::new();
    let q = Vector1::new(0.3);
    let qd = Vector1::new(-0.7);
    let qdd = Vector1::new(1.1);
    let tau = m.inverse_dynamics_checked(&q, &qd, &qdd).unwrap();
    let back = Mechanism::forward_dynamics(&m, &q, &qd, &tau).unwrap();
    assert!((back - qdd).amax() < 1e-9);
    // Out of reach: a typed error, not NaN.
    let far = m.inverse_dynamics_checked(&Vector1::new(f64::NAN), &qd, &qdd);
    assert!(far.is_err());
    let _ = Vector2::<f64>::zeros();
}

/// A free swing of the genuinely spatial loop under gravity (RK4, 1 ms, 2 s, through the
/// `Mechanism` impl in the independent coordinate): the loops stay closed and the energy is
/// conserved. (The crank reaches |θ_A| ≈ 1.08 rad only; with gravity reversed the swing from
/// 0.8 rad stays inside.)
#[test]
fn free_spatial_loop_conserves_energy() {
    use cogdyn::Mechanism;
    use cogdyn::integrate::{State, rk4};
    let mut m = SpatialLoop::new();
    m.g = -9.81;
    let free = |_t: f64, _q: &Vector1<f64>, _qd: &Vector1<f64>| Vector1::new(0.0);
    let sim = m.tracking(m.assembly_mode);
    let energy = |s: &State<f64, 1>| sim.kinetic_energy(&s.q, &s.qd) + sim.potential_energy(&s.q);
    let mut s = State::new(0.0, Vector1::new(0.8), Vector1::new(0.0));
    let e0 = energy(&s);
    assert!(e0.is_finite());
    let (mut drift, mut residual, mut range) = (0.0f64, 0.0f64, (f64::MAX, f64::MIN));
    for _ in 0..20 {
        s = rk4(&sim, free, s, 1e-3, 100).expect("integration");
        drift = drift.max((energy(&s) - e0).abs());
        residual = residual.max(m.loop_residual(&sim.configuration()).amax());
        range = (range.0.min(s.q[0]), range.1.max(s.q[0]));
    }
    eprintln!(
        "free spatial loop, 2 s: |ΔE| ≤ {drift:.2e} J (E0 = {e0:.4} J), residual ≤ {residual:.2e}, crank in [{:.3}, {:.3}] rad",
        range.0, range.1
    );
    assert!(range.1 - range.0 > 0.5, "it swings");
    assert!(residual <= 1e-12, "residual {residual}");
    assert!(drift <= 1e-8, "energy drift {drift}");
}

/// The generated code is generic: the spatial four-bar in `f32` gives the `f64` torques to
/// single precision.
#[test]
fn spatial_four_bar_in_f32() {
    let mut m64 = SpatialFourBar::new();
    let mut m32 = SpatialFourBar::<f32>::default();
    let start = 60f64.to_radians();
    m64.assembly_mode = Vector3::new(start, -start, start);
    m32.assembly_mode = Vector3::new(start as f32, -start as f32, start as f32);
    for i in 0..=10 {
        let (th, dth, ddth) = quintic(start, 120f64.to_radians(), 1.0, i as f64 * 0.1);
        let a = m64
            .actuator_torques(&Vector1::new(th), &Vector1::new(dth), &Vector1::new(ddth))
            .unwrap()[0];
        let b = m32
            .actuator_torques(
                &Vector1::new(th as f32),
                &Vector1::new(dth as f32),
                &Vector1::new(ddth as f32),
            )
            .unwrap()[0];
        assert!((a - b as f64).abs() <= 1e-4 * (1.0 + a.abs()), "{a} vs {b}");
    }
}

cog_mechanism! {
    /// A parallelogram with a redundant third bar: crank A, rocker D and bar E, all 0.2 m, on
    /// the ground at x = 0, 0.3, 0.6, the coupler joining their tips. Two loops, four in-plane
    /// rows, but only three independent where the loops close: 1 degree of freedom.
    pub struct DoubleParallelogram;
    spatial;
    param g = 9.81;
    gravity: [0.0, -g, 0.0];
    link crank   { mass: 0.5, inertia: [1.0e-4, 2.0e-3, 2.0e-3], cog: [0.01, 0.1, 0.0] }
    link coupler { mass: 0.9, inertia: [1.0e-4, 3.0e-3, 3.0e-3], cog: [0.3, 0.02, 0.0] }
    link rocker  { mass: 0.4, inertia: [1.0e-4, 1.5e-3, 1.5e-3], cog: [0.0, 0.1, 0.0] }
    link third   { mass: 0.3, inertia: [1.0e-4, 1.2e-3, 1.2e-3], cog: [-0.01, 0.12, 0.0] }
    joint A: revolute { parent: ground, child: crank, axis: [0.0, 0.0, 1.0] }
    joint B: revolute { parent: crank, child: coupler, xyz: [0.0, 0.2, 0.0], axis: [0.0, 0.0, 1.0] }
    joint D: revolute { parent: ground, child: rocker, xyz: [0.3, 0.0, 0.0], axis: [0.0, 0.0, 1.0], active }
    joint E: revolute { parent: ground, child: third, xyz: [0.6, 0.0, 0.0], axis: [0.0, 0.0, 1.0] }
    loop C1: revolute { parent: coupler, child: rocker, xyz: [0.3, 0.0, 0.0], child_xyz: [0.0, 0.2, 0.0], axis: [0.0, 0.0, 1.0] }
    loop C2: revolute { parent: coupler, child: third, xyz: [0.6, 0.0, 0.0], child_xyz: [0.0, 0.2, 0.0], axis: [0.0, 0.0, 1.0] }
}

cog_mechanism! {
    /// The same linkage in closed form (planar language): every bar turns with the rocker,
    /// the coupler translates (`follows`), so no loop is solved.
    pub struct DoubleParallelogramClosedForm;
    param g = 9.81;
    gravity: [0.0, -g];
    link crank   { mass: 0.5, inertia: 2.0e-3, cog: [0.01, 0.1] }
    link coupler { mass: 0.9, inertia: 3.0e-3, cog: [0.3, 0.02] }
    link rocker  { mass: 0.4, inertia: 1.5e-3, cog: [0.0, 0.1] }
    link third   { mass: 0.3, inertia: 1.2e-3, cog: [-0.01, 0.12] }
    joint A: revolute { parent: ground, child: crank, at: [0.0, 0.0], follows: D }
    joint B: revolute { parent: crank, child: coupler, at: [0.0, 0.2], follows: -D }
    joint D: revolute { parent: ground, child: rocker, at: [0.3, 0.0], active }
    joint E: revolute { parent: ground, child: third, at: [0.6, 0.0], follows: D }
}

cog_mechanism! {
    /// The double parallelogram in the planar language, closed at run time.
    pub struct PlanarDoubleParallelogram;
    param g = 9.81;
    gravity: [0.0, -g];
    link crank   { mass: 0.5, inertia: 2.0e-3, cog: [0.01, 0.1] }
    link coupler { mass: 0.9, inertia: 3.0e-3, cog: [0.3, 0.02] }
    link rocker  { mass: 0.4, inertia: 1.5e-3, cog: [0.0, 0.1] }
    link third   { mass: 0.3, inertia: 1.2e-3, cog: [-0.01, 0.12] }
    joint A: revolute { parent: ground, child: crank, at: [0.0, 0.0] }
    joint B: revolute { parent: crank, child: coupler, at: [0.0, 0.2] }
    joint D: revolute { parent: ground, child: rocker, at: [0.3, 0.0], active }
    joint E: revolute { parent: ground, child: third, at: [0.6, 0.0] }
    loop C1: revolute { parent: coupler, child: rocker, at: [0.3, 0.0], child_at: [0.0, 0.2] }
    loop C2: revolute { parent: coupler, child: third, at: [0.6, 0.0], child_at: [0.0, 0.2] }
}

/// An over-constrained linkage: the macro finds the loops' rank where they close (3 of 4 rows),
/// and the closed mechanism in its one coordinate reproduces the closed form, in both languages.
#[test]
fn a_redundant_bar_leaves_one_degree_of_freedom() {
    assert_eq!(DoubleParallelogram::<f64>::DOF, 1);
    assert_eq!(
        DoubleParallelogram::<f64>::LOOP_ROWS,
        ["C1: x gap", "C1: y gap", "C2: x gap"]
    );
    assert_eq!(PlanarDoubleParallelogram::<f64>::DOF, 1);
    assert_eq!(
        PlanarDoubleParallelogram::<f64>::LOOP_ROWS,
        ["C1: x gap", "C1: y gap", "C2: x gap"]
    );
    let worst = redundant_bar(&DoubleParallelogram::new());
    let planar = redundant_bar(&PlanarDoubleParallelogram::new());
    eprintln!(
        "double parallelogram vs closed form: largest relative difference {worst:.1e} (spatial), {planar:.1e} (planar)"
    );
}

/// From guesses all round, every solve of the double parallelogram either closes both loops
/// (its redundant row too) or reports that it reached the other branch; it does reach it.
#[test]
fn a_solve_off_the_redundant_branch_is_an_error() {
    let (spatial, planar) = (DoubleParallelogram::new(), PlanarDoubleParallelogram::new());
    assert_eq!(
        DoubleParallelogram::<f64>::REDUNDANT_LOOP_ROWS,
        ["C2: y gap"]
    );
    assert_eq!(
        PlanarDoubleParallelogram::<f64>::REDUNDANT_LOOP_ROWS,
        ["C2: y gap"]
    );
    let mut counts = [0usize; 3];
    for k in 0..40 {
        let th = 0.9;
        let a = -3.0 + 0.15 * f64::from(k);
        let guess = SVector::from([a, -0.7 * a, th, 1.3 - a]);
        for (result, redundant) in [
            (spatial.assemble(&Vector1::new(th), &guess), 0),
            (planar.assemble(&Vector1::new(th), &guess), 1),
        ] {
            match result {
                Ok(asm) => {
                    let r = if redundant == 0 {
                        spatial.loop_redundant_residual(&asm.q)[0]
                    } else {
                        planar.loop_redundant_residual(&asm.q)[0]
                    };
                    assert!(
                        r.abs() < 1e-9,
                        "Ok with the redundant row open: {r:e} at {}",
                        asm.q
                    );
                    counts[0] += 1;
                }
                Err(cogdyn::DynamicsError::RedundantRowNotClosed { row: 0, residual }) => {
                    assert!(residual > 1e-3, "{residual:e}");
                    counts[1] += 1;
                }
                Err(_) => counts[2] += 1,
            }
        }
    }
    eprintln!(
        "double parallelogram solves: {} closed, {} off the branch, {} other errors",
        counts[0], counts[1], counts[2]
    );
    assert!(counts[0] > 0 && counts[1] > 0, "{counts:?}");
}

fn redundant_bar<M: ClosedMechanism<f64, 4, 1, 3, 1>>(m: &M) -> f64 {
    let reference = DoubleParallelogramClosedForm::new();
    let mut warm = SVector::<f64, 4>::zeros();
    let mut worst = 0.0f64;
    for k in 0..12 {
        let th = -1.2 + 0.21 * f64::from(k);
        let (qa, qda, qdda) = (
            Vector1::new(th),
            Vector1::new(1.5 - 0.2 * f64::from(k)),
            Vector1::new(-2.0 + 0.37 * f64::from(k)),
        );
        let q = m.solve_from(&qa, &mut warm).unwrap().q;
        // The parallelogram: every bar at θ, the coupler level (both loops closed).
        assert!((q - SVector::from([th, -th, th, th])).amax() < 1e-12, "{q}");
        let pairs = [
            (
                m.mass_matrix_at(&q).unwrap()[0],
                reference.mass_matrix(&qa)[0],
            ),
            (
                m.bias_at(&q, &qda).unwrap()[0],
                reference.bias(&qa, &qda)[0],
            ),
            (
                m.gravity_torques_at(&q).unwrap()[0],
                reference.gravity_torques(&qa)[0],
            ),
            (
                m.inverse_dynamics_at(&q, &qda, &qdda).unwrap()[0],
                reference.inverse_dynamics(&qa, &qda, &qdda)[0],
            ),
            (
                m.forward_dynamics_at(&q, &qda, &Vector1::new(0.7)).unwrap()[0],
                reference
                    .forward_dynamics(&qa, &qda, &Vector1::new(0.7))
                    .unwrap()[0],
            ),
            (
                m.kinetic_energy_at(&q, &qda).unwrap() + m.tree_potential_energy(&q),
                reference.kinetic_energy(&qa, &qda) + reference.potential_energy(&qa),
            ),
        ];
        for (i, (a, b)) in pairs.iter().enumerate() {
            let err = (a - b).abs() / b.abs().max(1e-3);
            assert!(err < 1e-10, "quantity {i} at θ = {th}: {a} vs {b}");
            worst = worst.max(err);
        }
    }
    worst
}

turntable_four_bar!(
    "The turntable four-bar with the table turning about a skew axis: the loop's plane tilts out of every world plane as the table turns.",
    SkewTurntableFourBar,
    [0.36, 0.48, 0.8]
);

cog_mechanism! {
    /// The planar four-bar under any in-plane gravity.
    pub struct FourBarInPlaneGravity;
    param gx = 0.0;
    param gy = -9.81;
    gravity: [gx, gy];
    link crank   { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    link coupler { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    link rocker  { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    joint A: revolute { parent: ground, child: crank, at: [0.0, 0.0] }
    joint B: revolute { parent: crank, child: coupler, at: [0.20, 0.0] }
    joint D: revolute { parent: ground, child: rocker, at: [0.20, 0.0], active }
    loop C: revolute { parent: coupler, child: rocker, at: [0.20, 0.0], child_at: [0.20, 0.0] }
}

/// About a skew axis too, the turntable four-bar has 2 degrees of freedom, and held at a table
/// angle ψ its torque at D is the planar four-bar's under the in-plane part of gravity,
/// `R(a, ψ)ᵀ g` (Rodrigues) projected on the table's xy plane.
#[test]
fn a_four_bar_on_a_turntable_about_a_skew_axis() {
    assert_eq!(SkewTurntableFourBar::<f64>::DOF, 2);
    assert_eq!(
        SkewTurntableFourBar::<f64>::LOOP_ROWS,
        ["C: x gap", "C: y gap"]
    );
    let worst = held_table_against_planar(&SkewTurntableFourBar::new(), [0.36, 0.48, 0.8]);
    eprintln!("skew turntable: τD vs the planar four-bar under in-plane gravity, {worst:.1e}");
    assert!(worst <= 1e-10, "τD vs the planar four-bar: {worst:e}");
}

/// The turntable four-bar (table axis `axis`) held at table angles ψ (ψ̇ = ψ̈ = 0) along a quintic
/// crank motion, against the planar four-bar under the in-plane part of gravity, `R(a, ψ)ᵀ g`
/// (Rodrigues, with −ψ) projected on the table's xy plane: the same joint angles, and the
/// largest relative difference of the torque at D, which is returned.
fn held_table_against_planar<M: ClosedMechanism<f64, 4, 2, 2, 2>>(
    table: &M,
    axis: [f64; 3],
) -> f64 {
    let (start, end) = (60f64.to_radians(), 120f64.to_radians());
    let g = [0.0, -9.81, 0.0];
    let mut worst = 0.0f64;
    for psi in [0.0f64, 0.4, -1.1, 2.5] {
        let (s, c) = (-psi).sin_cos();
        let dot: f64 = (0..3).map(|k| axis[k] * g[k]).sum();
        let cross = [
            axis[1] * g[2] - axis[2] * g[1],
            axis[2] * g[0] - axis[0] * g[2],
            axis[0] * g[1] - axis[1] * g[0],
        ];
        let local: Vec<f64> = (0..3)
            .map(|k| g[k] * c + cross[k] * s + axis[k] * dot * (1.0 - c))
            .collect();
        let mut planar = FourBarInPlaneGravity::new();
        (planar.gx, planar.gy) = (local[0], local[1]);
        let mut warm_p = Vector3::new(start, -start, start);
        let mut warm_t = Vector4::new(psi, start, -start, start);
        for i in 0..=20 {
            let (th, dth, ddth) = quintic(start, end, 1.0, i as f64 * 0.05);
            let qp = planar.solve_from(&Vector1::new(th), &mut warm_p).unwrap().q;
            let qt = table
                .solve_from(&Vector2::new(psi, th), &mut warm_t)
                .unwrap()
                .q;
            assert!((qt.fixed_rows::<3>(1) - qp).amax() <= 1e-11, "{qt} vs {qp}");
            let want = planar
                .inverse_dynamics_at(&qp, &Vector1::new(dth), &Vector1::new(ddth))
                .unwrap()[0];
            let got = table
                .inverse_dynamics_at(&qt, &Vector2::new(0.0, dth), &Vector2::new(0.0, ddth))
                .unwrap();
            worst = worst.max((got[1] - want).abs() / (1.0 + want.abs()));
        }
    }
    worst
}
