//! PAL Robotics' Talos humanoid (example-robot-data's `talos_reduced.urdf`, grippers locked) on
//! a floating base: 30 joints, `NQ = 37`, `NV = 36`, read from the URDF at compile time.
//!
//! 1. The size of the generated code (`OPERATION_COUNTS`) and the time per call of the main
//!    kernels on this machine (a quick loop for orientation; the benchmark, side by side with
//!    Pinocchio, is `scripts/bench_vs_pinocchio.sh`, and the build time `scripts/build_times.sh
//!    models/talos_reduced.urdf`).
//! 2. Talos floating in space (no gravity by default), swinging its arms with PD-controlled
//!    joint torques: internal forces, so its centroidal momentum stays what it was while the
//!    base turns (a "falling cat" rotation). RK4 on the manifold at 4 kHz for 1 s (its error in
//!    the momentum falls 16-fold per halving of the step: 5e-4 at 1 kHz, 2e-6 at 4 kHz); prints
//!    the momentum drift and the base's rotation, plots the base's angular velocity.
//!
//! Options: `--gravity G` (m/s² along −z; with gravity the momentum is not conserved), `--plot
//! PATH`, `--csv` (samples every 10 ms).

mod support;

use std::hint::black_box;
use std::time::Instant;

use cogdyn::cog_mechanism;
use cogdyn::floating::{self, FloatingState};
use cogdyn::nalgebra::SVector;

cog_mechanism! {
    /// Talos on a free-flyer, grippers locked. Without the derivative kernels, which this
    /// example does not call (they are a third of the build; `tests/floating_pinocchio.rs`
    /// checks Talos's against Pinocchio).
    #[cogdyn(derivatives = false)]
    pub struct Talos;
    urdf: "models/talos_reduced.urdf";
    base: floating;
    lock: { gripper_left_joint: 0.0, gripper_right_joint: 0.0 };
    frames: [left_sole_link, right_sole_link];
    /// Gravity along −z (m/s²).
    param g = 0.0;
    gravity: [0.0, 0.0, -g];
}

type Q = SVector<f64, 37>;
type V = SVector<f64, 36>;

/// Median ns per call of `f` over a few thousand calls.
fn ns_per_call<R>(mut f: impl FnMut() -> R) -> f64 {
    let mut samples = Vec::with_capacity(31);
    for _ in 0..31 {
        let t0 = Instant::now();
        for _ in 0..100 {
            black_box(f());
        }
        samples.push(t0.elapsed().as_nanos() as f64 / 100.0);
    }
    samples.sort_by(f64::total_cmp);
    samples[15]
}

fn index(name: &str) -> usize {
    Talos::<f64>::JOINT_NAMES
        .iter()
        .position(|&n| n == name)
        .expect("a Talos joint")
}

fn main() {
    let opts = support::Options::parse(0.0, "target/plots/talos_humanoid.svg");
    let mut m = Talos::new();
    m.g = opts.gravity;

    // A slightly bent stance; the arms start down.
    let mut q0 = floating::neutral::<f64, 37>();
    q0[2] = 1.0;
    for (name, value) in [
        ("leg_left_3_joint", -0.4),
        ("leg_left_4_joint", 0.8),
        ("leg_left_5_joint", -0.4),
        ("leg_right_3_joint", -0.4),
        ("leg_right_4_joint", 0.8),
        ("leg_right_5_joint", -0.4),
    ] {
        q0[7 + index(name)] = value;
    }
    let v0 = V::zeros();

    if !opts.csv {
        println!(
            "Talos (models/talos_reduced.urdf, grippers locked) on a free-flyer: NQ = {}, NV = {}, {} bodies",
            Talos::<f64>::NQ,
            Talos::<f64>::NV,
            Talos::<f64>::NUM_LINKS
        );
        let vr = SVector::<f64, 36>::from_fn(|i, _| 0.1 * ((i * 7 % 11) as f64 - 5.0));
        let ar = SVector::<f64, 36>::from_fn(|i, _| 0.2 * ((i * 5 % 13) as f64 - 6.0));
        let (qb, vb, ab) = (black_box(q0), black_box(vr), black_box(ar));
        let rows: [(&str, f64); 4] = [
            (
                "inverse_dynamics",
                ns_per_call(|| m.inverse_dynamics(&qb, &vb, &ab)),
            ),
            ("mass_matrix", ns_per_call(|| m.mass_matrix(&qb))),
            (
                "mass_matrix_and_bias",
                ns_per_call(|| m.mass_matrix_and_bias(&qb, &vb)),
            ),
            (
                "forward_dynamics",
                ns_per_call(|| m.forward_dynamics(&qb, &vb, &ab)),
            ),
        ];
        println!(
            "kernel                          operations   ns per call (this machine, quick loop)"
        );
        for (name, ns) in rows {
            let ops = Talos::<f64>::OPERATION_COUNTS
                .iter()
                .find(|c| c.function == name)
                .map_or(0, |c| c.arithmetic());
            println!("  {name:30} {ops:>9}   {ns:>9.0}");
        }
    }

    // The arms swing forward and up (shoulders and elbows), the legs hold the stance.
    let arms: Vec<(usize, f64)> = [
        ("arm_left_1_joint", 0.6),
        ("arm_left_2_joint", 0.4),
        ("arm_left_4_joint", -1.2),
        ("arm_right_1_joint", -0.6),
        ("arm_right_2_joint", -0.4),
        ("arm_right_4_joint", -1.2),
    ]
    .iter()
    .map(|&(n, x)| (index(n), x))
    .collect();
    let mut target = SVector::<f64, 30>::from_column_slice(&q0.as_slice()[7..]);
    for &(k, x) in &arms {
        target[k] = x;
    }
    // Gains from each joint's inertia (the diagonal of H at the start, which counts the distal
    // bodies with the base held): about a 4 Hz, well damped response on every joint, heavy hip
    // or light wrist alike (faster and more damped than that on the floating robot, whose
    // effective joint inertias are smaller).
    let (wn, zeta) = (2.0 * core::f64::consts::PI * 4.0, 1.0);
    let inertia = m.mass_matrix(&q0).diagonal();
    let (kp, kd): (Vec<f64>, Vec<f64>) = (0..30)
        .map(|k| (wn * wn * inertia[6 + k], 2.0 * zeta * wn * inertia[6 + k]))
        .unzip();
    let control = |_t: f64, q: &Q, v: &V| {
        let mut tau = V::zeros(); // no wrench on the base: only joint torques
        for k in 0..30 {
            tau[6 + k] = kp[k] * (target[k] - q[7 + k]) - kd[k] * v[6 + k];
        }
        tau
    };
    let (dt, steps) = (2.5e-4, 4000);
    let h0 = m.centroidal_momentum(&q0, &v0);
    let mut state = FloatingState::new(0.0, q0, v0);
    let mut rows: Vec<[f64; 8]> = Vec::new();
    let mut drift = 0.0f64;
    for k in 0..=steps {
        let h = m.centroidal_momentum(&state.q, &state.v);
        drift = drift.max((h - h0).amax());
        if k % 40 == 0 {
            // Every 10 ms.
            let w = state.v.fixed_rows::<3>(3);
            let quat = state.q.fixed_rows::<4>(3);
            rows.push([
                state.t, w[0], w[1], w[2], quat[0], quat[1], quat[2], quat[3],
            ]);
        }
        if k == steps {
            break;
        }
        state = match floating::rk4_step(&m, control, &state, dt) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("error: the simulation failed at t = {}: {e}", state.t);
                std::process::exit(1);
            }
        };
        state.t = (k + 1) as f64 / 4000.0; // k·dt, rounded once
    }

    if opts.csv {
        println!("t,wx,wy,wz,qx,qy,qz,qw");
        for r in &rows {
            println!("{}", support::csv_row(r));
        }
        return;
    }
    let quat = state.q.fixed_rows::<4>(3);
    let angle = 2.0 * quat.fixed_rows::<3>(0).norm().atan2(quat[3]);
    println!(
        "in space (gravity {} m/s²), arms swung by PD (gains for {} Hz from H's diagonal), RK4 at {} Hz for {} s:",
        opts.gravity,
        wn / (2.0 * core::f64::consts::PI),
        1.0 / dt,
        steps as f64 * dt
    );
    println!(
        "  centroidal momentum (N s, N m s): {:.1e} at the start, largest change {:.1e} (without gravity: the integrator's error)",
        h0.amax(),
        drift
    );
    println!(
        "  the base turned by {:.2}° (without gravity the total momentum stays zero); its angular velocity peaked at {:.3} rad/s",
        angle.to_degrees(),
        rows.iter()
            .map(|r| (r[1] * r[1] + r[2] * r[2] + r[3] * r[3]).sqrt())
            .fold(0.0, f64::max)
    );
    let t: Vec<f64> = rows.iter().map(|r| r[0]).collect();
    let series: Vec<(&str, Vec<f64>)> = ["ωx", "ωy", "ωz"]
        .iter()
        .enumerate()
        .map(|(k, n)| (*n, rows.iter().map(|r| r[1 + k]).collect()))
        .collect();
    support::write_plot(
        &opts.plot,
        "Talos in space swinging its arms: base angular velocity (base frame)",
        &t,
        &series,
        "angular velocity (rad/s)",
    );
}
