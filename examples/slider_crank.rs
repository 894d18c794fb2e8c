//! A slider-crank driven at the crank, solved as a closed loop at run time (implicit closure):
//! the slider is a prismatic joint on the ground x axis, the loop is closed at the rod–slider
//! pin B by a warm-started Newton solve at every sample.
//!
//! Crank OA 0.05 m about the origin (0.5 kg, 1e-4 kg m²), rod AB 0.20 m (1.0 kg, 4e-3 kg m²),
//! COGs at the midpoints; slider B (2.0 kg) on the x axis with x_B > 0. The crank angle (from
//! the ground +x axis) follows a quintic 0 → 2π in 1 s under gravity 9.81 m/s² along −y.
//!
//! ```text
//! cargo run --release --example slider_crank             # summary + target/plots/slider_crank.svg
//! cargo run --release --example slider_crank -- --csv    # CSV on stdout
//! ```

mod support;

use cogdyn::cog_mechanism;
use cogdyn::nalgebra::{Vector1, Vector3};
use cogdyn::prelude::*;

cog_mechanism! {
    /// A slider-crank with the crank driven, cut at the rod–slider pin B.
    pub struct SliderCrank;

    /// Gravity along −y in m/s².
    param g = 9.81;
    gravity: [0.0, -g];

    link crank  { mass: 0.5, inertia: 1e-4, cog: [0.025, 0.0] }
    link rod    { mass: 1.0, inertia: 4e-3, cog: [0.10, 0.0] }
    /// The slider does not rotate; its rotational inertia is immaterial (but must be positive).
    link slider { mass: 2.0, inertia: 1e-3, cog: [0.0, 0.0] }

    /// Crank angle about the origin (absolute), the actuator.
    joint crank: revolute { parent: ground, child: crank, at: [0.0, 0.0], active }
    /// Rod angle relative to the crank, passive.
    joint A: revolute { parent: crank, child: rod, at: [0.05, 0.0] }
    /// Slider position x_B along the ground x axis, passive.
    joint slide: prismatic { parent: ground, child: slider, at: [0.0, 0.0], axis: [1.0, 0.0] }

    /// B: the rod's far end is pinned to the slider.
    loop B: revolute { parent: rod, child: slider, at: [0.20, 0.0] }
}

fn main() {
    let opts = support::Options::parse(9.81, "target/plots/slider_crank.svg");
    let mut linkage = SliderCrank::new();
    linkage.g = opts.gravity;
    let (start, end) = (0.0, 2.0 * std::f64::consts::PI);
    // Crank and rod stretched along +x: x_B = 0.05 + 0.20 (the x_B > 0 assembly).
    // Every solve is warm-started from the previous closed configuration.
    let mut warm = Vector3::new(0.0, 0.0, 0.25);

    let mut rows = Vec::new();
    let mut iterations = 0;
    let (mut x_min, mut x_max) = (f64::INFINITY, f64::NEG_INFINITY);
    for t in support::sample_times() {
        let (th, dth, ddth) = support::quintic(start, end, 1.0, t);
        let result = linkage
            .solve_from(&Vector1::new(th), &mut warm)
            .and_then(|asm| {
                iterations += asm.iterations;
                x_min = x_min.min(asm.q[2]);
                x_max = x_max.max(asm.q[2]);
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
        println!("t,th_crank,dth_crank,ddth_crank,tau_crank");
        for r in &rows {
            println!("{}", support::csv_row(r));
        }
        return;
    }

    let peak = rows.iter().map(|r| r[4].abs()).fold(0.0, f64::max);
    println!("slider-crank, gravity {} m/s² along −y", opts.gravity);
    println!(
        "motion: crank quintic 0 → 2π in T = 1 s, {} samples; slider x_B from {x_min:.4} m to \
         {x_max:.4} m",
        rows.len()
    );
    println!(
        "loop closure: {:.2} Newton iterations per warm-started sample",
        iterations as f64 / rows.len() as f64
    );
    println!("peak |τcrank| = {peak:.4} N m");
    let t: Vec<f64> = rows.iter().map(|r| r[0]).collect();
    let series = [("τ (crank)", rows.iter().map(|r| r[4]).collect())];
    support::write_plot(
        &opts.plot,
        "Slider-crank: crank torque",
        &t,
        &series,
        "torque (N m)",
    );
}
