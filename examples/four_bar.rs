//! The paper's Fig. 4(b): a four-bar linkage driven at one ground joint, solved as a closed
//! loop at run time (implicit closure): the cut tree's dynamics are generated in closed form,
//! the loop `Φ(θ) = 0` is closed by a warm-started Newton solve at every sample.
//!
//! Ground pivots A = (0, 0) and D = (0.20, 0); crank AB, coupler BC and rocker DC, each
//! 0.20 m, 0.628 kg, 2.11e-3 kg m² about the COG at the midpoint; the open parallelogram
//! assembly; the rocker angle at D (from the ground +x axis) follows a quintic 60° → 120° in
//! 1 s under gravity 9.81 m/s² along −y.
//!
//! ```text
//! cargo run --release --example four_bar             # summary + target/plots/four_bar.svg
//! cargo run --release --example four_bar -- --csv    # CSV on stdout
//! ```

mod support;

use cogdyn::cog_mechanism;
use cogdyn::nalgebra::{Vector1, Vector3};
use cogdyn::prelude::*;

cog_mechanism! {
    /// Fig. 4(b): a four-bar with one actuator at D, cut at the coupler–rocker joint C.
    pub struct FourBar;

    /// Gravity along −y in m/s².
    param g = 9.81;
    gravity: [0.0, -g];

    link crank   { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    link coupler { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }
    link rocker  { mass: 0.628, inertia: 2.11e-3, cog: [0.10, 0.0] }

    /// Crank angle at A (absolute), passive.
    joint A: revolute { parent: ground, child: crank, at: [0.0, 0.0] }
    /// Coupler angle relative to the crank, passive.
    joint B: revolute { parent: crank, child: coupler, at: [0.20, 0.0] }
    /// Rocker angle at D (absolute), the actuator.
    joint D: revolute { parent: ground, child: rocker, at: [0.20, 0.0], active }

    /// C: the coupler's far end meets the rocker's far end.
    loop C: revolute { parent: coupler, child: rocker, at: [0.20, 0.0], child_at: [0.20, 0.0] }
}

fn main() {
    let opts = support::Options::parse(9.81, "target/plots/four_bar.svg");
    let mut linkage = FourBar::new();
    linkage.g = opts.gravity;
    let (start, end) = (60f64.to_radians(), 120f64.to_radians());
    // The open parallelogram: crank parallel to the rocker, coupler parallel to the ground.
    // Every solve is warm-started from the previous closed configuration.
    let mut warm = Vector3::new(start, -start, start);

    let mut rows = Vec::new();
    let mut iterations = 0;
    for t in support::sample_times() {
        let (th, dth, ddth) = support::quintic(start, end, 1.0, t);
        let result = linkage
            .solve_from(&Vector1::new(th), &mut warm)
            .and_then(|asm| {
                iterations += asm.iterations;
                linkage.inverse_dynamics_at(&asm.q, &Vector1::new(dth), &Vector1::new(ddth))
            });
        match result {
            Ok(tau) => rows.push([t, th, dth, ddth, tau[0]]),
            Err(e) => {
                eprintln!("error at t = {t}: {e}");
                std::process::exit(1);
            }
        }
    }

    if opts.csv {
        println!("t,th_D,dth_D,ddth_D,tau_D");
        for r in &rows {
            println!("{}", support::csv_row(r));
        }
        return;
    }

    let peak = rows.iter().map(|r| r[4].abs()).fold(0.0, f64::max);
    println!(
        "four-bar (paper Fig. 4(b)), gravity {} m/s² along −y",
        opts.gravity
    );
    println!(
        "motion: θD quintic 60° → 120° in T = 1 s, {} samples",
        rows.len()
    );
    println!(
        "loop closure: {:.2} Newton iterations per warm-started sample",
        iterations as f64 / rows.len() as f64
    );
    println!("peak |τD| = {peak:.4} N m");
    let t: Vec<f64> = rows.iter().map(|r| r[0]).collect();
    let series = [("τD (actuator at D)", rows.iter().map(|r| r[4]).collect())];
    support::write_plot(
        &opts.plot,
        "Four-bar: actuator torque",
        &t,
        &series,
        "torque (N m)",
    );
}
