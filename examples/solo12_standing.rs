//! Solo-12 (example-robot-data's quadruped) standing on its four feet, then squatting.
//!
//! The robot floats (`base: floating;`): 19 configuration entries (base position, unit
//! quaternion, 12 joints) and 18 velocities. The feet are rigid bilateral point contacts: at
//! every step `cogdyn::floating::contact_dynamics` solves
//!
//! ```text
//! H v̇ = τ − B + Jᵀ λ,      J v̇ + J̇v = −2ζω (J v) − ω² (p − p₀)      (Baumgarte)
//! ```
//!
//! with `J` the stacked linear rows of the four generated foot Jacobians (12 × 18) and `λ` the
//! ground's force on each foot. The joints follow a squat (hips ±0.25 rad, knees ±0.5 rad at 1 Hz)
//! by PD around the torques that hold the standing pose, which are computed first from the
//! same equations with `v̇ = 0` (the minimum-norm contact forces that carry the base).
//!
//! Prints the holding torques, the contact forces and their sum against `m g`, the base height
//! and the contact drift; writes `target/plots/solo12_standing.svg` (the four vertical forces).
//! `--csv` prints a sample every 10 ms instead; `--gravity G` sets gravity (m/s², along −z here).

mod support;

use cogdyn::nalgebra::{SMatrix, SVector, Vector3};
use cogdyn::{FloatingMechanism, cog_mechanism, floating};

cog_mechanism! {
    /// Solo-12 on a free-flyer, its feet as named frames.
    pub struct Solo12;
    urdf: "models/solo12.urdf";
    base: floating;
    frames: [FL_FOOT, FR_FOOT, HL_FOOT, HR_FOOT];
    /// Gravity along −z (m/s²).
    param g = 9.81;
    gravity: [0.0, 0.0, -g];
}

type Q = SVector<f64, 19>;
type V = SVector<f64, 18>;

/// The SRDF's `standing` pose: base 0.235 m above the feet, legs bent.
fn standing() -> Q {
    let mut q = floating::neutral::<f64, 19>();
    q[2] = 0.235;
    let legs = [
        0.1, 0.8, -1.6, -0.1, 0.8, -1.6, 0.1, -0.8, 1.6, -0.1, -0.8, 1.6,
    ];
    q.fixed_rows_mut::<12>(7).copy_from_slice(&legs);
    q
}

/// The feet's positions, the stacked linear rows of their Jacobians and of `J̇v`.
fn feet(m: &Solo12, q: &Q, v: &V) -> ([Vector3<f64>; 4], SMatrix<f64, 12, 18>, SVector<f64, 12>) {
    let pos = [
        m.frame_position_FL_FOOT(q),
        m.frame_position_FR_FOOT(q),
        m.frame_position_HL_FOOT(q),
        m.frame_position_HR_FOOT(q),
    ];
    let jac = [
        m.frame_jacobian_FL_FOOT(q),
        m.frame_jacobian_FR_FOOT(q),
        m.frame_jacobian_HL_FOOT(q),
        m.frame_jacobian_HR_FOOT(q),
    ];
    let acc = [
        m.frame_acceleration_bias_FL_FOOT(q, v),
        m.frame_acceleration_bias_FR_FOOT(q, v),
        m.frame_acceleration_bias_HL_FOOT(q, v),
        m.frame_acceleration_bias_HR_FOOT(q, v),
    ];
    let mut j = SMatrix::<f64, 12, 18>::zeros();
    let mut gamma = SVector::<f64, 12>::zeros();
    for f in 0..4 {
        j.fixed_rows_mut::<3>(3 * f)
            .copy_from(&jac[f].fixed_rows::<3>(0));
        gamma
            .fixed_rows_mut::<3>(3 * f)
            .copy_from(&acc[f].fixed_rows::<3>(0));
    }
    (pos, j, gamma)
}

/// Joint torques holding `q` still on four feet: `g = [0; τ] + Jᵀ λ` with the minimum-norm
/// `λ` that balances the base rows (`g_base = J_baseᵀ λ`), then `τ = g_joints − J_jointsᵀ λ`.
fn holding_torques(m: &Solo12, q: &Q) -> (V, SVector<f64, 12>) {
    let g = m.gravity_torques(q);
    let (_, j, _) = feet(m, q, &V::zeros());
    let jt = j.transpose();
    let a = jt.fixed_rows::<6>(0).into_owned(); // 6 × 12
    let g_base = g.fixed_rows::<6>(0).into_owned();
    let aat = a * a.transpose();
    let lambda = a.transpose()
        * aat
            .cholesky()
            .expect("the feet carry the base")
            .solve(&g_base);
    let mut tau = g - jt * lambda;
    tau.fixed_rows_mut::<6>(0).fill(0.0);
    (tau, lambda)
}

fn main() {
    let opts = support::Options::parse(9.81, "target/plots/solo12_standing.svg");
    let mut m = Solo12::new();
    m.g = opts.gravity;
    let mass: f64 = 2.50000279; // the URDF's links (the fixture script prints the same)
    let q0 = standing();
    let (tau0, lambda0) = holding_torques(&m, &q0);
    // The holding torques do hold: v̇ = 0 and the same forces from the contact solve.
    let (h, b) = m.mass_matrix_and_bias(&q0, &V::zeros());
    let (_, j0, gamma0) = feet(&m, &q0, &V::zeros());
    let (a0, l0) = floating::contact_dynamics(&h, &(tau0 - b), &j0, &gamma0).expect("standing");
    let (feet0, _, _) = feet(&m, &q0, &V::zeros());

    let (dt, steps) = (1e-3, 1000);
    let (kp, kd) = (3.0, 0.1);
    let (omega, zeta) = (60.0, 1.0);
    let mut q = q0;
    let mut v = V::zeros();
    let mut rows: Vec<[f64; 8]> = Vec::with_capacity(steps + 1);
    for k in 0..=steps {
        let t = k as f64 / 1000.0; // k·dt, rounded once
        // The squat: hips and knees of every leg move together, the base follows.
        let s = 0.25 * (2.0 * core::f64::consts::PI * t).sin();
        let mut target = q0;
        for leg in 0..4 {
            let sign = if leg < 2 { 1.0 } else { -1.0 };
            target[7 + 3 * leg + 1] += sign * s;
            target[7 + 3 * leg + 2] -= 2.0 * sign * s;
        }
        let mut tau = tau0;
        for i in 0..12 {
            tau[6 + i] += kp * (target[7 + i] - q[7 + i]) - kd * v[6 + i];
        }
        let (pos, j, gamma) = feet(&m, &q, &v);
        let mut drift = SVector::<f64, 12>::zeros();
        for f in 0..4 {
            drift
                .fixed_rows_mut::<3>(3 * f)
                .copy_from(&(pos[f] - feet0[f]));
        }
        let stab = gamma + (j * v) * (2.0 * zeta * omega) + drift * (omega * omega);
        let (h, b) = m.mass_matrix_and_bias(&q, &v);
        let (a, lambda) = match floating::contact_dynamics(&h, &(tau - b), &j, &stab) {
            Ok(x) => x,
            Err(e) => {
                eprintln!("error: the contact solve failed at t = {t}: {e}");
                std::process::exit(1);
            }
        };
        let fz = [lambda[2], lambda[5], lambda[8], lambda[11]];
        rows.push([
            t,
            fz[0],
            fz[1],
            fz[2],
            fz[3],
            fz.iter().sum(),
            q[2],
            drift.amax(),
        ]);
        v += a * dt;
        q = match floating::normalize(&m.integrate(&q, &(v * dt))) {
            Ok(q) => q,
            Err(e) => {
                eprintln!("error: the configuration left the manifold at t = {t}: {e}");
                std::process::exit(1);
            }
        };
    }

    if opts.csv {
        println!("t,fz_FL,fz_FR,fz_HL,fz_HR,fz_sum,base_z,max_foot_drift");
        // Every 10 ms (101 rows).
        for r in rows.iter().step_by(10) {
            println!("{}", support::csv_row(r));
        }
        return;
    }
    println!(
        "Solo-12 (models/solo12.urdf) on a free-flyer: NQ = {}, NV = {}, mass {mass:.4} kg",
        Solo12::<f64>::NQ,
        Solo12::<f64>::NV
    );
    println!("standing pose, holding torques (N m):");
    for (leg, name) in ["FL", "FR", "HL", "HR"].iter().enumerate() {
        let t = tau0.fixed_rows::<3>(6 + 3 * leg);
        let f = lambda0.fixed_rows::<3>(3 * leg);
        println!(
            "  {name}: HAA {:+.4}  HFE {:+.4}  KFE {:+.4}   foot force [{:+.3}, {:+.3}, {:+.3}] N",
            t[0], t[1], t[2], f[0], f[1], f[2]
        );
    }
    println!(
        "  check: |v̇| = {:.1e} from the contact solve, forces differ by {:.1e} N, Σ fz = {:.4} N (m g = {:.4} N)",
        a0.amax(),
        (l0 - lambda0).amax(),
        l0[2] + l0[5] + l0[8] + l0[11],
        mass * opts.gravity
    );
    let fz_min = rows
        .iter()
        .flat_map(|r| r[1..5].to_vec())
        .fold(f64::INFINITY, f64::min);
    let fz_max = rows
        .iter()
        .flat_map(|r| r[1..5].to_vec())
        .fold(f64::NEG_INFINITY, f64::max);
    let z_min = rows.iter().map(|r| r[6]).fold(f64::INFINITY, f64::min);
    let z_max = rows.iter().map(|r| r[6]).fold(f64::NEG_INFINITY, f64::max);
    let drift = rows.iter().map(|r| r[7]).fold(0.0, f64::max);
    println!(
        "squat (hips ±0.25 rad, knees ±0.5 rad at 1 Hz, PD Kp = {kp}, Kd = {kd}), {} s at {} Hz, semi-implicit Euler:",
        steps as f64 * dt,
        1.0 / dt
    );
    println!(
        "  foot forces fz in [{fz_min:.3}, {fz_max:.3}] N, base height in [{z_min:.4}, {z_max:.4}] m, max foot drift {drift:.1e} m"
    );
    let t: Vec<f64> = rows.iter().map(|r| r[0]).collect();
    let series: Vec<(&str, Vec<f64>)> = ["fz FL", "fz FR", "fz HL", "fz HR"]
        .iter()
        .enumerate()
        .map(|(k, n)| (*n, rows.iter().map(|r| r[1 + k]).collect()))
        .collect();
    support::write_plot(
        &opts.plot,
        "Solo-12 squatting on four feet: ground forces",
        &t,
        &series,
        "vertical force on the foot (N)",
    );
}
