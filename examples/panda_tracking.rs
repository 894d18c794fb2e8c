//! The 7-DOF Franka Emika Panda, read from `models/panda.urdf` at compile time (fingers locked),
//! tracking a joint trajectory with computed-torque control:
//!
//! ```text
//! τ = H(θ) (θ̈_d + K_d (θ̇_d − θ̇) + K_p (θ_d − θ)) + B(θ, θ̇)
//! ```
//!
//! The plant is the same generated model, integrated with RK4 at 1 kHz from an initial error
//! of 0.05 rad on every joint. Prints the tracking error and writes the torques as an SVG plot.
//!
//! ```text
//! cargo run --release --example panda_tracking                   # summary + target/plots/panda_tracking.svg
//! cargo run --release --example panda_tracking -- --csv          # CSV on stdout
//! cargo run --release --example panda_tracking -- --gravity 0    # gravity (m/s², along −z)
//! ```

mod support;

use cogdyn::cog_mechanism;
use cogdyn::integrate::{State, rk4_step};
use cogdyn::nalgebra::SVector;

cog_mechanism! {
    /// Franka Emika Panda with its hand, fingers locked closed.
    pub struct Panda;
    urdf: "models/panda.urdf";
    root: "panda_link0";
    lock: { panda_finger_joint1: 0.0, panda_finger_joint2: 0.0 };
    frames: [panda_hand_tcp];
    /// Gravity along −z in m/s².
    param g = 9.81;
    gravity: [0.0, 0.0, -g];
}

type V7 = SVector<f64, 7>;

/// Desired motion: from `start` to `goal`, quintic rest-to-rest in `period` seconds.
fn desired(start: &V7, goal: &V7, period: f64, t: f64) -> (V7, V7, V7) {
    let t = t.clamp(0.0, period);
    let (mut q, mut qd, mut qdd) = (V7::zeros(), V7::zeros(), V7::zeros());
    for k in 0..7 {
        let (a, b, c) = support::quintic(start[k], goal[k], period, t);
        q[k] = a;
        qd[k] = b;
        qdd[k] = c;
    }
    (q, qd, qdd)
}

fn main() {
    let opts = support::Options::parse(9.81, "target/plots/panda_tracking.svg");
    let robot = Panda { g: opts.gravity };
    let start = V7::from_column_slice(&[0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]);
    let goal = V7::from_column_slice(&[1.0, 0.2, -0.5, -1.5, 0.6, 2.2, -0.3]);
    let period = 1.0;
    let (kp, kd) = (400.0, 40.0); // critically damped, ω = 20 rad/s
    let control = |t: f64, q: &V7, qd: &V7| {
        let (q_d, qd_d, qdd_d) = desired(&start, &goal, period, t);
        let v = qdd_d + (qd_d - qd) * kd + (q_d - q) * kp;
        robot.mass_matrix(q) * v + robot.bias(q, qd)
    };
    let dt = 1e-3;
    let mut state = State::new(0.0, start + V7::repeat(0.05), V7::zeros());
    let mut rows: Vec<Vec<f64>> = Vec::new();
    let steps = (1.5 / dt) as usize;
    for k in 0..=steps {
        let t = k as f64 * dt;
        state.t = t;
        if k % 10 == 0 {
            let tau = control(t, &state.q, &state.qd);
            let (q_d, _, _) = desired(&start, &goal, period, t);
            let err = (q_d - state.q).amax();
            let tcp = robot.frame_position_panda_hand_tcp(&state.q);
            let mut row = vec![t, err];
            row.extend(tau.iter());
            row.extend(tcp.iter());
            rows.push(row);
        }
        if k < steps {
            state = match rk4_step(&robot, control, &state, dt) {
                Ok(s) => s,
                Err(e) => {
                    eprintln!("error: the simulation failed at t = {t}: {e}");
                    std::process::exit(1);
                }
            };
        }
    }

    if opts.csv {
        println!("t,max_error,tau_1,tau_2,tau_3,tau_4,tau_5,tau_6,tau_7,tcp_x,tcp_y,tcp_z");
        for r in &rows {
            println!("{}", support::csv_row(r));
        }
        return;
    }
    let last = rows.last().expect("samples");
    let peak_err_after = rows
        .iter()
        .filter(|r| r[0] >= 0.3)
        .map(|r| r[1])
        .fold(0.0, f64::max);
    println!(
        "Franka Panda (models/panda.urdf, fingers locked), {} coordinates, gravity {} m/s² along −z",
        Panda::<f64>::DOF,
        opts.gravity
    );
    println!(
        "computed-torque tracking, Kp = {kp}, Kd = {kd}, RK4 at {} Hz, initial error 0.05 rad",
        1.0 / dt
    );
    println!(
        "max |θ_d − θ|: {:.3e} rad at t = 0, {:.3e} rad after t = 0.3 s, {:.3e} rad at t = {} s",
        rows[0][1], peak_err_after, last[1], last[0]
    );
    println!(
        "tool centre point at the end: [{:.4}, {:.4}, {:.4}] m",
        last[9], last[10], last[11]
    );
    let inverse = Panda::<f64>::OPERATION_COUNTS
        .iter()
        .find(|c| c.function == "inverse_dynamics")
        .expect("listed");
    println!(
        "generated inverse dynamics: {} arithmetic operations, {} trigonometric calls",
        inverse.arithmetic(),
        inverse.trig
    );
    let t: Vec<f64> = rows.iter().map(|r| r[0]).collect();
    let names = ["τ1", "τ2", "τ3", "τ4", "τ5", "τ6", "τ7"];
    let series: Vec<(&str, Vec<f64>)> = names
        .iter()
        .enumerate()
        .map(|(k, n)| (*n, rows.iter().map(|r| r[2 + k]).collect()))
        .collect();
    support::write_plot(
        &opts.plot,
        "Franka Panda: computed-torque tracking",
        &t,
        &series,
        "torque (N m)",
    );
    // The tracking error beside it: `<plot>_error.svg`.
    let error_plot = opts.plot.with_file_name(format!(
        "{}_error.svg",
        opts.plot
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("panda_tracking")
    ));
    let error = [("max |θ_d − θ|", rows.iter().map(|r| r[1]).collect())];
    support::write_plot(
        &error_plot,
        "Franka Panda: tracking error",
        &t,
        &error,
        "max joint error (rad)",
    );
}
