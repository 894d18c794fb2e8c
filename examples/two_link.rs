//! The paper's Fig. 4(a): a planar two-link arm in the horizontal plane, both joints driven
//! through a quintic rest-to-rest motion; prints a summary and plots both torque curves
//! (the paper's Fig. 6).
//!
//! ```text
//! cargo run --release --example two_link                   # summary + target/plots/two_link.svg
//! cargo run --release --example two_link -- --csv          # CSV on stdout
//! cargo run --release --example two_link -- --gravity 9.81 # gravity along −y
//! ```

mod support;

use cogdyn::cog_mechanism;
use cogdyn::nalgebra::Vector2;

cog_mechanism! {
    /// The paper's two-link arm (Fig. 4(a)): links 0.10 m long, 1.54e-2 kg,
    /// 1.29e-5 kg m² about the COG, COG at the midpoint.
    pub struct TwoLink;

    /// Gravity along −y in m/s² (0: the paper's horizontal plane).
    param g = 0.0;

    gravity: [0.0, -g];

    link link1 { mass: 1.54e-2, inertia: 1.29e-5, cog: [0.05, 0.0], points { elbow: [0.10, 0.0] } }
    link link2 { mass: 1.54e-2, inertia: 1.29e-5, cog: [0.05, 0.0], points { tip: [0.10, 0.0] } }

    /// θ1, measured from the ground x axis.
    joint th1: revolute { parent: ground, child: link1, at: [0.0, 0.0], active }
    /// θ2, relative to link 1.
    joint th2: revolute { parent: link1, child: link2, at: [0.10, 0.0], active }
}

fn main() {
    let opts = support::Options::parse(0.0, "target/plots/two_link.svg");
    let arm = TwoLink { g: opts.gravity };
    let half_pi = std::f64::consts::FRAC_PI_2;

    let mut rows = Vec::new();
    for t in support::sample_times() {
        let (q1, dq1, ddq1) = support::quintic(0.0, half_pi, 1.0, t);
        let (q2, dq2, ddq2) = support::quintic(0.0, half_pi, 1.0, t);
        let (q, qd, qdd) = (
            Vector2::new(q1, q2),
            Vector2::new(dq1, dq2),
            Vector2::new(ddq1, ddq2),
        );
        let tau = arm.inverse_dynamics(&q, &qd, &qdd);
        rows.push([t, q1, q2, dq1, dq2, ddq1, ddq2, tau[0], tau[1]]);
    }

    if opts.csv {
        println!("t,th_1,th_2,dth_1,dth_2,ddth_1,ddth_2,tau_1,tau_2");
        for r in &rows {
            println!("{}", support::csv_row(r));
        }
        return;
    }

    let peak = |k: usize| rows.iter().map(|r| r[k].abs()).fold(0.0, f64::max);
    println!(
        "two-link arm (paper Fig. 4(a)), gravity {} m/s² along −y",
        opts.gravity
    );
    println!(
        "motion: θ1, θ2 quintic 0 → π/2 in T = 1 s, {} samples",
        rows.len()
    );
    println!(
        "peak |τ1| = {:.4e} N m, peak |τ2| = {:.4e} N m",
        peak(7),
        peak(8)
    );
    let last = rows.last().expect("samples");
    // `+ 0.0` turns a −0 (a torque that cancels exactly) into 0 for the reader.
    println!(
        "τ at t = 1 s: [{:.4e}, {:.4e}] N m (gravity only)",
        last[7] + 0.0,
        last[8] + 0.0
    );
    let t: Vec<f64> = rows.iter().map(|r| r[0]).collect();
    let series = [
        ("τ1 (joint 1)", rows.iter().map(|r| r[7]).collect()),
        ("τ2 (joint 2)", rows.iter().map(|r| r[8]).collect()),
    ];
    support::write_plot(
        &opts.plot,
        "Two-link arm: joint torques",
        &t,
        &series,
        "torque (N m)",
    );
}
