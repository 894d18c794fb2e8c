//! The paper's Fig. 4(c): the four-bar of Fig. 4(b) driven at both ground joints — one degree
//! of freedom, two actuators (redundant actuation). The loop is closed at run time for the first
//! actuator's angle (the independent coordinate); inverse dynamics returns the minimum-norm
//! actuator torques `τ = S (SᵀS)⁻¹ τa` (weights `actuator_weights`, default all one).
//!
//! Ground pivots A = (0, 0) and D = (0.20, 0); crank AB, coupler BC and rocker DC, each
//! 0.20 m, 0.628 kg, 2.11e-3 kg m² about the COG at the midpoint; the open parallelogram
//! assembly; the crank angle at A and the rocker angle at D (both from the ground +x axis)
//! follow the same quintic 60° → 120° in 1 s under gravity 9.81 m/s² along −y.
//!
//! ```text
//! cargo run --release --example redundant_four_bar           # summary + target/plots/redundant_four_bar.svg
//! cargo run --release --example redundant_four_bar -- --csv  # CSV on stdout
//! ```

mod support;

use cogdyn::cog_mechanism;
use cogdyn::nalgebra::{Vector1, Vector2, Vector3};
use cogdyn::prelude::*;

cog_mechanism! {
    /// Fig. 4(c): a four-bar with actuators at A and D, cut at the coupler–rocker joint C.
    pub struct RedundantFourBar;

    /// Gravity along −y in m/s².
    param g = 9.81;
    gravity: [0.0, -g];

    link crank   { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    link coupler { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    link rocker  { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }

    /// Crank angle at A (absolute), an actuator (the independent coordinate).
    joint A: revolute { parent: ground, child: crank, at: [0.0, 0.0], active }
    /// Coupler angle relative to the crank, passive.
    joint B: revolute { parent: crank, child: coupler, at: [0.20, 0.0] }
    /// Rocker angle at D (absolute), the second actuator.
    joint D: revolute { parent: ground, child: rocker, at: [0.20, 0.0], active }

    /// C: the coupler's far end meets the rocker's far end.
    loop C: revolute { parent: coupler, child: rocker, at: [0.20, 0.0], child_at: [0.20, 0.0] }
}

fn main() {
    let opts = support::Options::parse(9.81, "target/plots/redundant_four_bar.svg");
    let mut linkage = RedundantFourBar::new();
    linkage.g = opts.gravity;
    let (start, end) = (60f64.to_radians(), 120f64.to_radians());
    // The open parallelogram: crank parallel to the rocker, coupler parallel to the ground.
    // Every solve is warm-started from the previous closed configuration.
    let mut warm = Vector3::new(start, -start, start);
    // The tree index of the second actuator, D; its motion follows from A's through the loop.
    let d = RedundantFourBar::<f64>::ACTUATED[1];

    let mut rows = Vec::new();
    let mut iterations = 0;
    for t in support::sample_times() {
        let (tha, dtha, ddtha) = support::quintic(start, end, 1.0, t);
        let (thd, dthd, ddthd) = support::quintic(start, end, 1.0, t);
        let (qa, qda, qdda) = (Vector1::new(tha), Vector1::new(dtha), Vector1::new(ddtha));
        let result = linkage.solve_from(&qa, &mut warm).and_then(|asm| {
            iterations += asm.iterations;
            // Two drives for one degree of freedom: they must describe the same motion.
            let (qd, qdd) = linkage.joint_motion(&asm.q, &qda, &qdda)?;
            let mismatch = [asm.q[d] - thd, qd[d] - dthd, qdd[d] - ddthd];
            if mismatch.iter().any(|e| e.abs() > 1e-9) {
                eprintln!("error at t = {t}: the drives at A and D disagree by {mismatch:?}");
                std::process::exit(1);
            }
            linkage.inverse_dynamics_at(&asm.q, &qda, &qdda)
        });
        match result {
            Ok(tau) => rows.push([t, tha, thd, dtha, dthd, ddtha, ddthd, tau[0], tau[1]]),
            Err(e) => {
                eprintln!("error at t = {t}: {e}");
                std::process::exit(1);
            }
        }
    }

    if opts.csv {
        println!("t,th_A,th_D,dth_A,dth_D,ddth_A,ddth_D,tau_A,tau_D");
        for r in &rows {
            println!("{}", support::csv_row(r));
        }
        return;
    }

    let peak = |k: usize| rows.iter().map(|r| r[k].abs()).fold(0.0, f64::max);
    println!(
        "redundant four-bar (paper Fig. 4(c)), gravity {} m/s² along −y",
        opts.gravity
    );
    println!(
        "motion: θA, θD quintic 60° → 120° in T = 1 s, {} samples",
        rows.len()
    );
    println!(
        "loop closure: {:.2} Newton iterations per warm-started sample",
        iterations as f64 / rows.len() as f64
    );
    println!(
        "minimum-norm torques: peak |τA| = {:.4} N m, peak |τD| = {:.4} N m",
        peak(7),
        peak(8)
    );
    // Preload: actuator torques P·τ0 that move nothing (here along (1, −1)).
    let q = warm;
    if let Ok(p) = linkage.null_space_at(&q) {
        let z = p * Vector2::new(1.0, 0.0);
        println!(
            "preload direction (moves nothing): [{:.3}, {:.3}]",
            z[0], z[1]
        );
    }
    let t: Vec<f64> = rows.iter().map(|r| r[0]).collect();
    let series = [
        ("τA (actuator at A)", rows.iter().map(|r| r[7]).collect()),
        ("τD (actuator at D)", rows.iter().map(|r| r[8]).collect()),
    ];
    support::write_plot(
        &opts.plot,
        "Redundant four-bar: minimum-norm actuator torques",
        &t,
        &series,
        "torque (N m)",
    );
}
