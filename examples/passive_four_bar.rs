//! A passive closed loop: the paper's four-bar with no actuator (its coordinate, the rocker
//! angle at D, marked `independent`), swinging under gravity and a spring from a ground anchor
//! to the coupler's midpoint, simulated with the adaptive Dormand–Prince integrator.
//!
//! The loop is closed at run time; the integrator sees the mechanism through
//! `tracking(…).with_forces(spring)`: each loop solve is warm-started from the previous one,
//! and the spring acts on the assembled tree coordinates (`Q = J_sᵀ f` at the coupler point,
//! mapped to the coordinate by `Eᵀ`). The energy (kinetic + gravity + spring) is conserved.
//!
//! ```text
//! cargo run --release --example passive_four_bar            # summary + target/plots/passive_four_bar.svg
//! cargo run --release --example passive_four_bar -- --csv   # CSV on stdout
//! ```

mod passive;
mod support;

use passive::PassiveFourBar;

use cogdyn::forces::{Element, PointSpring, SpringDamper};
use cogdyn::integrate::Dopri5Options;
use cogdyn::nalgebra::{SVector, Vector2, Vector3};
use cogdyn::prelude::*;

/// Spring anchor (m), stiffness (N/m), rest length (m).
const ANCHOR: [f64; 2] = [0.35, 0.05];
const STIFFNESS: f64 = 40.0;
const REST: f64 = 0.05;

fn main() {
    let opts = support::Options::parse(9.81, "target/plots/passive_four_bar.svg");
    let mut linkage = PassiveFourBar::new();
    linkage.g = opts.gravity;
    // Released from rest at θD = −30°, in the open parallelogram.
    let th0 = (-30f64).to_radians();
    let q0 = Vector3::new(th0, -th0, th0);
    let point = |q: &SVector<f64, 3>| (linkage.tree_point_s(q), linkage.tree_point_jacobian_s(q));
    let spring = PointSpring::new(
        SpringDamper::new(STIFFNESS, 0.0, REST),
        Vector2::new(ANCHOR[0], ANCHOR[1]),
        point,
    );
    let sim = linkage.tracking(q0).with_forces(spring);
    let dopri = Dopri5Options {
        rtol: 1e-10,
        atol: 1e-12,
        ..Dopri5Options::default()
    };

    let mut rows = Vec::new();
    let steps = passive::swing(&sim, th0, &dopri, |t, state| {
        let q = sim.configuration();
        let kinetic = sim.kinetic_energy(&state.q, &state.qd);
        let gravity = linkage.potential_energy_at(&q);
        let elastic = Element::potential(sim.elements(), &q);
        rows.push([
            t,
            state.q[0],
            state.qd[0],
            kinetic,
            gravity,
            elastic,
            kinetic + gravity + elastic,
        ]);
    });

    if opts.csv {
        println!("t,th_D,dth_D,kinetic,gravity,spring,total");
        for r in &rows {
            println!("{}", support::csv_row(r));
        }
        return;
    }

    let e0 = rows[0][6];
    let drift = rows.iter().map(|r| (r[6] - e0).abs()).fold(0.0, f64::max);
    let t_max = rows.iter().map(|r| r[3]).fold(0.0, f64::max);
    let (lo, hi) = rows
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), r| {
            (a.min(r[1]), b.max(r[1]))
        });
    println!(
        "passive four-bar under gravity {} m/s² and a spring (k = {STIFFNESS} N/m, rest {REST} m) \
         from ({}, {}) to the coupler's midpoint",
        opts.gravity, ANCHOR[0], ANCHOR[1]
    );
    println!(
        "dopri5 (rtol 1e-10): {steps} steps in 1 s; θD swings in [{:.1}°, {:.1}°]",
        lo.to_degrees(),
        hi.to_degrees()
    );
    println!(
        "energy: max |E − E0| = {drift:.2e} J ({:.1e} of the largest kinetic energy, {t_max:.4} J)",
        drift / t_max
    );
    let t: Vec<f64> = rows.iter().map(|r| r[0]).collect();
    let col = |k: usize| {
        rows.iter()
            .map(|r| r[k] - if k >= 4 { rows[0][k] } else { 0.0 })
            .collect()
    };
    let series = [
        ("kinetic", col(3)),
        ("gravity (from t = 0)", col(4)),
        ("spring (from t = 0)", col(5)),
        ("total − E0", col(6)),
    ];
    support::write_plot(
        &opts.plot,
        "Passive four-bar: energy exchange",
        &t,
        &series,
        "energy (J)",
    );
}
