//! A closed loop pushed by a contact: the passive four-bar of `passive_four_bar` swinging under
//! gravity until its coupler's midpoint hits a wall at x = 0, which pushes back with a stiff
//! penalty force `f = k·max(0, −x)` along +x. The contact is an applied element written here
//! (`impl Element`): it acts on the assembled tree coordinates through the point's Jacobian,
//! `Q = J_sᵀ f`, and stores `½ k·max(0, −x)²`, so the total energy stays constant through the
//! impacts.
//!
//! ```text
//! cargo run --release --example four_bar_wall            # summary + target/plots/four_bar_wall.svg
//! cargo run --release --example four_bar_wall -- --csv   # CSV on stdout
//! ```

mod passive;
mod support;

use passive::PassiveFourBar;

use cogdyn::forces::{Element, planar_point_force};
use cogdyn::integrate::Dopri5Options;
use cogdyn::nalgebra::{SVector, Vector2, Vector3};
use cogdyn::prelude::*;

/// Penalty stiffness of the wall (N/m).
const WALL_STIFFNESS: f64 = 2.0e4;

/// The wall x ≥ 0 against the coupler's midpoint: `f = (k·max(0, −x), 0)`.
struct Wall<'a> {
    linkage: &'a PassiveFourBar,
}

impl Wall<'_> {
    /// Penetration `max(0, −x)` of the point at the tree configuration `q`.
    fn penetration(&self, q: &SVector<f64, 3>) -> f64 {
        (-self.linkage.tree_point_s(q)[0]).max(0.0)
    }
}

impl Element<f64, 3> for Wall<'_> {
    fn force(&self, q: &SVector<f64, 3>, _qd: &SVector<f64, 3>) -> SVector<f64, 3> {
        let f = Vector2::new(WALL_STIFFNESS * self.penetration(q), 0.0);
        planar_point_force(&self.linkage.tree_point_jacobian_s(q), &f)
    }
    fn potential(&self, q: &SVector<f64, 3>) -> f64 {
        0.5 * WALL_STIFFNESS * self.penetration(q).powi(2)
    }
}

fn main() {
    let opts = support::Options::parse(9.81, "target/plots/four_bar_wall.svg");
    let mut linkage = PassiveFourBar::new();
    linkage.g = opts.gravity;
    // Released from rest at θD = −30°, in the open parallelogram: it swings down and to the
    // left until the coupler's midpoint reaches x = 0 (θD ≈ −120°).
    let th0 = (-30f64).to_radians();
    let wall = Wall { linkage: &linkage };
    let sim = linkage
        .tracking(Vector3::new(th0, -th0, th0))
        .with_forces(wall);
    let dopri = Dopri5Options {
        rtol: 1e-10,
        atol: 1e-12,
        // The contact lasts a few milliseconds: keep the steps below it.
        h_max: 1e-3,
        ..Dopri5Options::default()
    };

    let mut rows = Vec::new();
    let steps = passive::swing(&sim, th0, &dopri, |t, state| {
        let q = sim.configuration();
        let x = linkage.tree_point_s(&q)[0];
        let penetration = sim.elements().penetration(&q);
        let energy = sim.energy(&state.q, &state.qd);
        rows.push([t, state.q[0], x, WALL_STIFFNESS * penetration, energy]);
    });

    if opts.csv {
        println!("t,th_D,x_s,wall_force,energy");
        for r in &rows {
            println!("{}", support::csv_row(r));
        }
        return;
    }
    let e0 = rows[0][4];
    let drift = rows.iter().map(|r| (r[4] - e0).abs()).fold(0.0, f64::max);
    let peak = rows.iter().map(|r| r[3]).fold(0.0, f64::max);
    let deepest = rows.iter().map(|r| -r[2]).fold(0.0, f64::max);
    println!(
        "passive four-bar against a wall at x = 0 (penalty {WALL_STIFFNESS:.0} N/m), gravity {} m/s²",
        opts.gravity
    );
    println!(
        "dopri5 (rtol 1e-10, steps ≤ 1 ms): {steps} steps in 1 s; peak sampled wall force {peak:.3} N, \
         deepest sampled penetration {:.3} mm",
        1e3 * deepest
    );
    println!("energy (kinetic + gravity + contact): max |E − E0| = {drift:.2e} J");
    let t: Vec<f64> = rows.iter().map(|r| r[0]).collect();
    let series = [
        ("θD (rad)", rows.iter().map(|r| r[1]).collect()),
        (
            "x of the coupler's midpoint (dm)",
            rows.iter().map(|r| 10.0 * r[2]).collect(),
        ),
        (
            "wall force (10 N)",
            rows.iter().map(|r| 0.1 * r[3]).collect(),
        ),
    ];
    support::write_plot(
        &opts.plot,
        "Four-bar against a wall",
        &t,
        &series,
        "value (scaled)",
    );
}
