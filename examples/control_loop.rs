//! Computed-torque control of a five-bar in a 1 kHz loop, against a simulated plant.
//!
//! The five-bar: ground pivots (0, 0) and (0.10, 0); proximal links 0.15 m, both driven at the
//! ground; distal links 0.20 m meeting at the end effector above the base (the loop is cut
//! there and closed at run time). Every link 0.2 kg, `I = mL²/12` about its midpoint COG;
//! gravity 9.81 m/s² along −y. The plant carries a 0.1 kg payload at the end effector.
//!
//! - **Plant**: the generated `FiveBar` through its `Mechanism` impl in the independent
//!   coordinates `θa = (a_l, a_r)` (the passive joints re-solved from the loop at every stage),
//!   integrated by RK4, four 0.25 ms steps per control period, torques held between samples.
//! - **Controller**: a second `FiveBar` whose masses (links and payload) are all 10 % too
//!   heavy (runtime parameters). Every 1 ms it closes its loop (warm-started `solve`) and
//!   computes `τ = inverse_dynamics_at(θ, θ̇a, θ̈ref + Kd ė + Kp e)`, i.e.
//!   `τ = Ĥ(θ̈ref + Kd ė + Kp e) + B̂`, with `e = θref − θa`, `Kp = ω²`, `Kd = 2ω`, `ω = 40 rad/s`.
//! - **Reference**: quintic rest-to-rest moves of both driven joints through three waypoints,
//!   one second each (C² smooth).
//!
//! It prints the controller's compute time per step (median and max of `Instant` around the
//! controller call only), the tracking error, and the same run with an exact model for
//! comparison; it plots the tracking error.
//!
//! ```text
//! cargo run --release --example control_loop            # summary + target/plots/control_loop.svg
//! cargo run --release --example control_loop -- --csv   # t, reference, actual, error on stdout
//! ```

mod support;

use std::time::Instant;

use cogdyn::DynamicsError;
use cogdyn::closed::ClosedMechanism;
use cogdyn::cog_mechanism;
use cogdyn::integrate::{State, rk4_step};
use cogdyn::nalgebra::{Vector2, Vector4};

cog_mechanism! {
    /// A five-bar with both ground joints driven; the distal links meet at the end effector
    /// `e`, where a point payload rides on the left distal link's tip.
    pub struct FiveBar;

    /// Gravity along −y in m/s².
    param g = 9.81;
    /// Mass of every link in kg.
    param m = 0.2;
    /// Point mass at the end effector in kg.
    param payload = 0.0;
    gravity: [0.0, -g];

    link proximal_l { mass: m, inertia: m * 0.15 * 0.15 / 12.0, cog: [0.075, 0.0] }
    /// The link and the payload at its tip: COG shifted towards the tip by `p d / (m + p)`,
    /// inertia `m L²/12 + (m p / (m + p)) d²` with `d = 0.10` m.
    link distal_l {
        mass: m + payload,
        inertia: m * 0.20 * 0.20 / 12.0 + m * payload / (m + payload) * 0.10 * 0.10,
        cog: [0.10 + payload * 0.10 / (m + payload), 0.0],
        points { effector: [0.20, 0.0] }
    }
    link proximal_r { mass: m, inertia: m * 0.15 * 0.15 / 12.0, cog: [0.075, 0.0] }
    link distal_r   { mass: m, inertia: m * 0.20 * 0.20 / 12.0, cog: [0.10, 0.0] }

    /// Left proximal angle at (0, 0), driven.
    joint a_l: revolute { parent: ground, child: proximal_l, at: [0.0, 0.0], active }
    /// Left distal angle relative to the proximal link, passive.
    joint b_l: revolute { parent: proximal_l, child: distal_l, at: [0.15, 0.0] }
    /// Right proximal angle at (0.10, 0), driven.
    joint a_r: revolute { parent: ground, child: proximal_r, at: [0.10, 0.0], active }
    /// Right distal angle relative to the proximal link, passive.
    joint b_r: revolute { parent: proximal_r, child: distal_r, at: [0.15, 0.0] }

    /// The end effector: the distal links' far ends meet.
    loop e: revolute { parent: distal_l, child: distal_r, at: [0.20, 0.0], child_at: [0.20, 0.0] }
}

/// Control period (1 kHz) and plant integration steps per period.
const DT: f64 = 1e-3;
const SUBSTEPS: usize = 4;
/// Closed-loop bandwidth of the error dynamics `ë + Kd ė + Kp e = 0` (critically damped).
const OMEGA: f64 = 40.0;
/// Plant payload, and the controller's mass error (all masses scaled by 1 + this).
const PAYLOAD: f64 = 0.1;
const MODEL_ERROR: f64 = 0.10;

/// Waypoints of `θa = (a_l, a_r)` in degrees; one quintic move of 1 s between each pair.
const WAYPOINTS: [[f64; 2]; 4] = [[120.0, 60.0], [140.0, 80.0], [105.0, 40.0], [120.0, 60.0]];

/// The reference `(θ, θ̇, θ̈)` at `t`.
fn reference(t: f64) -> (Vector2<f64>, Vector2<f64>, Vector2<f64>) {
    let moves = WAYPOINTS.len() - 1;
    let k = (t.max(0.0) as usize).min(moves - 1);
    let tau = (t - k as f64).clamp(0.0, 1.0);
    let mut out = [[0.0; 2]; 3];
    for j in 0..2 {
        let (a, b) = (
            WAYPOINTS[k][j].to_radians(),
            WAYPOINTS[k + 1][j].to_radians(),
        );
        let (q, qd, qdd) = support::quintic(a, b, 1.0, tau);
        (out[0][j], out[1][j], out[2][j]) = (q, qd, qdd);
    }
    (out[0].into(), out[1].into(), out[2].into())
}

/// The five-bar in the assembly mode with the elbows outward and the end effector above the
/// base, at `θa = (120°, 60°)`.
fn five_bar(m: f64, payload: f64, g: f64) -> FiveBar {
    let mut linkage = FiveBar::new();
    (linkage.m, linkage.payload, linkage.g) = (m, payload, g);
    // Distal links at ±51.3° from the horizontal: b_l = 51.3° − 120°, b_r = 128.7° − 60°.
    let b = 1.198_730_308_535_33;
    linkage.assembly_mode = Vector4::new(120f64.to_radians(), -b, 60f64.to_radians(), b);
    linkage
}

/// Computed torque: `τ = Ĥ(θ̈ref + Kd ė + Kp e) + B̂` from the controller's model, whose loop
/// solve is warm-started from the controller's last closed configuration `warm`.
fn control(
    model: &FiveBar,
    warm: &mut Vector4<f64>,
    t: f64,
    q: &Vector2<f64>,
    qd: &Vector2<f64>,
) -> Result<Vector2<f64>, DynamicsError> {
    let (r, rd, rdd) = reference(t);
    let command = rdd + (rd - qd) * (2.0 * OMEGA) + (r - q) * (OMEGA * OMEGA);
    let closed = model.solve_from(q, warm)?;
    model.inverse_dynamics_at(&closed.q, qd, &command)
}

/// One run: per control step `[t, ref_l, ref_r, q_l, q_r, err_l, err_r]` and the
/// controller's compute time in nanoseconds.
struct Run {
    rows: Vec<[f64; 7]>,
    compute_ns: Vec<u64>,
    /// `max |Φ|` of the plant's closed configuration at the end (m).
    final_residual: f64,
}

fn simulate(model_error: f64, g: f64) -> Result<Run, DynamicsError> {
    let plant = five_bar(0.2, PAYLOAD, g);
    let scale = 1.0 + model_error;
    let model = five_bar(0.2 * scale, PAYLOAD * scale, g);
    // The plant follows the motion with a warm-started tracker, the controller keeps its own
    // last closed configuration.
    let sim = plant.tracking(plant.assembly_mode);
    let mut warm = model.assembly_mode;
    let duration = (WAYPOINTS.len() - 1) as f64;
    let steps = (duration / DT).round() as usize;

    let (q0, _, _) = reference(0.0);
    let mut state = State::new(0.0, q0, Vector2::zeros());
    let mut rows = Vec::with_capacity(steps + 1);
    let mut compute_ns = Vec::with_capacity(steps);
    let h = DT / SUBSTEPS as f64;
    for k in 0..=steps {
        let t = k as f64 * DT;
        state.t = t;
        let (r, _, _) = reference(t);
        let e = r - state.q;
        rows.push([t, r[0], r[1], state.q[0], state.q[1], e[0], e[1]]);
        if k == steps {
            break;
        }
        let start = Instant::now();
        let tau = control(&model, &mut warm, t, &state.q, &state.qd);
        compute_ns.push(start.elapsed().as_nanos() as u64);
        // Zero-order hold: `τ` acts on the plant until the next sample. The actuators are the
        // independent coordinates, so the actuator torques are the generalized forces on θa.
        let tau = tau?;
        for _ in 0..SUBSTEPS {
            state = rk4_step(&sim, |_, _, _| tau, &state, h)?;
        }
    }
    let closed = sim.solve(&state.q)?;
    let final_residual = plant.loop_residual(&closed.q).amax();
    Ok(Run {
        rows,
        compute_ns,
        final_residual,
    })
}

/// `(max |e|, RMS e)` of one column of the rows.
fn error_stats(rows: &[[f64; 7]], col: usize) -> (f64, f64) {
    let max = rows.iter().map(|r| r[col].abs()).fold(0.0, f64::max);
    let rms = (rows.iter().map(|r| r[col] * r[col]).sum::<f64>() / rows.len() as f64).sqrt();
    (max, rms)
}

fn run_or_exit(model_error: f64, g: f64) -> Run {
    simulate(model_error, g).unwrap_or_else(|e| {
        eprintln!("error: simulation failed: {e}");
        std::process::exit(1);
    })
}

fn main() {
    let opts = support::Options::parse(9.81, "target/plots/control_loop.svg");
    assert_eq!(
        FiveBar::<f64>::ACTUATED,
        FiveBar::<f64>::INDEPENDENT,
        "the actuated joints are the independent coordinates"
    );
    let run = run_or_exit(MODEL_ERROR, opts.gravity);

    if opts.csv {
        println!("t,ref_a_l,ref_a_r,q_a_l,q_a_r,err_a_l,err_a_r");
        for r in &run.rows {
            println!("{}", support::csv_row(r));
        }
        return;
    }
    let exact = run_or_exit(0.0, opts.gravity);

    let mut ns = run.compute_ns.clone();
    ns.sort_unstable();
    let median = ns[ns.len() / 2];
    let p99 = ns[ns.len() * 99 / 100];
    let max = ns[ns.len() - 1];
    println!(
        "five-bar computed-torque control, {} Hz, {:.1} s, gravity {} m/s² along −y",
        (1.0 / DT).round(),
        run.rows[run.rows.len() - 1][0],
        opts.gravity
    );
    println!(
        "plant: payload {PAYLOAD} kg, RK4 {SUBSTEPS} × {} ms per period; controller: masses +{:.0} %, ω = {OMEGA} rad/s",
        DT / SUBSTEPS as f64 * 1e3,
        MODEL_ERROR * 100.0
    );
    println!(
        "controller compute time per step ({} steps): median {:.2} µs, p99 {:.2} µs, max {:.2} µs",
        ns.len(),
        median as f64 / 1e3,
        p99 as f64 / 1e3,
        max as f64 / 1e3
    );
    for (name, r) in [("+10 % masses", &run), ("exact model ", &exact)] {
        let (max_l, rms_l) = error_stats(&r.rows, 5);
        let (max_r, rms_r) = error_stats(&r.rows, 6);
        let last = r.rows[r.rows.len() - 1];
        println!(
            "tracking error, {name}: a_l max {:.3} mrad (RMS {:.3}), a_r max {:.3} mrad (RMS {:.3}); at the end [{:.2e}, {:.2e}] rad",
            max_l * 1e3,
            rms_l * 1e3,
            max_r * 1e3,
            rms_r * 1e3,
            last[5],
            last[6]
        );
    }
    println!(
        "plant loop residual at the end: {:.1e} m",
        run.final_residual
    );

    let t: Vec<f64> = run.rows.iter().map(|r| r[0]).collect();
    let series = [
        (
            "a_l: θref − θ",
            run.rows.iter().map(|r| r[5] * 1e3).collect(),
        ),
        (
            "a_r: θref − θ",
            run.rows.iter().map(|r| r[6] * 1e3).collect(),
        ),
    ];
    support::write_plot(
        &opts.plot,
        "Five-bar computed-torque control: tracking error (controller masses +10 %)",
        &t,
        &series,
        "tracking error (mrad)",
    );
}
