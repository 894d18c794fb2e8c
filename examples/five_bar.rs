//! A five-bar parallel manipulator driven at both ground joints (two degrees of freedom), solved
//! as a closed loop at run time (implicit closure): the loop is cut at the end effector, where
//! the two distal links meet, and closed by a warm-started Newton solve at every sample.
//!
//! Ground pivots (0, 0) and (0.10, 0); proximal links 0.15 m, distal links 0.20 m; every link
//! 0.2 kg with I = mL²/12 about the COG at the midpoint; the assembly with the end effector above
//! the base. The left proximal angle follows a quintic 120° → 90° and the right one 60° → 45°
//! (both from the ground +x axis) in 1 s under gravity 9.81 m/s² along −y.
//!
//! ```text
//! cargo run --release --example five_bar             # summary + target/plots/five_bar.svg
//! cargo run --release --example five_bar -- --csv    # CSV on stdout
//! ```

mod support;

use cogdyn::cog_mechanism;
use cogdyn::nalgebra::{Vector2, Vector4};
use cogdyn::prelude::*;

cog_mechanism! {
    /// A five-bar with actuators at both ground pivots, cut at the end effector.
    pub struct FiveBar;

    /// Gravity along −y in m/s².
    param g = 9.81;
    gravity: [0.0, -g];

    link lprox { mass: 0.2, inertia: 0.2 * 0.15 * 0.15 / 12.0, cog: [0.075, 0.0] }
    link ldist { mass: 0.2, inertia: 0.2 * 0.20 * 0.20 / 12.0, cog: [0.10, 0.0] }
    link rprox { mass: 0.2, inertia: 0.2 * 0.15 * 0.15 / 12.0, cog: [0.075, 0.0] }
    link rdist { mass: 0.2, inertia: 0.2 * 0.20 * 0.20 / 12.0, cog: [0.10, 0.0] }

    /// Left proximal angle at (0, 0) (absolute), an actuator.
    joint left: revolute { parent: ground, child: lprox, at: [0.0, 0.0], active }
    /// Left distal link relative to the left proximal one, passive.
    joint lelbow: revolute { parent: lprox, child: ldist, at: [0.15, 0.0] }
    /// Right proximal angle at (0.10, 0) (absolute), an actuator.
    joint right: revolute { parent: ground, child: rprox, at: [0.10, 0.0], active }
    /// Right distal link relative to the right proximal one, passive.
    joint relbow: revolute { parent: rprox, child: rdist, at: [0.15, 0.0] }

    /// The end effector: the far ends of the two distal links.
    loop tip: revolute { parent: ldist, child: rdist, at: [0.20, 0.0], child_at: [0.20, 0.0] }
}

fn main() {
    let opts = support::Options::parse(9.81, "target/plots/five_bar.svg");
    let mut arm = FiveBar::new();
    arm.g = opts.gravity;
    let deg = f64::to_radians;
    let (left0, left1) = (deg(120.0), deg(90.0));
    let (right0, right1) = (deg(60.0), deg(45.0));
    // Elbows out, end effector above the base: a rough guess, the first solve refines it;
    // every solve is warm-started from the previous closed configuration.
    let mut warm = Vector4::new(left0, deg(-70.0), right0, deg(70.0));

    let mut rows = Vec::new();
    let mut iterations = 0;
    for t in support::sample_times() {
        let (l, dl, ddl) = support::quintic(left0, left1, 1.0, t);
        let (r, dr, ddr) = support::quintic(right0, right1, 1.0, t);
        let result = arm
            .solve_from(&Vector2::new(l, r), &mut warm)
            .and_then(|asm| {
                iterations += asm.iterations;
                arm.inverse_dynamics_at(&asm.q, &Vector2::new(dl, dr), &Vector2::new(ddl, ddr))
            });
        match result {
            // `+ 0.0` turns the −0 of a decreasing profile at rest into 0 for the CSV.
            Ok(tau) => rows.push([t, l, r, dl, dr, ddl, ddr, tau[0], tau[1]].map(|v| v + 0.0)),
            Err(e) => {
                eprintln!("error at t = {t}: {e}");
                std::process::exit(1);
            }
        }
    }

    if opts.csv {
        println!("t,th_left,th_right,dth_left,dth_right,ddth_left,ddth_right,tau_left,tau_right");
        for r in &rows {
            println!("{}", support::csv_row(r));
        }
        return;
    }

    let peak = |k: usize| rows.iter().map(|r| r[k].abs()).fold(0.0, f64::max);
    println!("five-bar, gravity {} m/s² along −y", opts.gravity);
    println!(
        "motion: left 120° → 90°, right 60° → 45°, quintic in T = 1 s, {} samples",
        rows.len()
    );
    println!(
        "loop closure: {:.2} Newton iterations per warm-started sample (the first from a rough \
         guess)",
        iterations as f64 / rows.len() as f64
    );
    println!(
        "peak |τleft| = {:.4} N m, peak |τright| = {:.4} N m",
        peak(7),
        peak(8)
    );
    let t: Vec<f64> = rows.iter().map(|r| r[0]).collect();
    let series = [
        (
            "τleft (actuator at (0, 0))",
            rows.iter().map(|r| r[7]).collect(),
        ),
        (
            "τright (actuator at (0.1, 0))",
            rows.iter().map(|r| r[8]).collect(),
        ),
    ];
    support::write_plot(
        &opts.plot,
        "Five-bar: actuator torques",
        &t,
        &series,
        "torque (N m)",
    );
}
