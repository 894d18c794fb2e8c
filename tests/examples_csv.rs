//! The examples' `--csv` contract (issue 2 item 7, issue 3 item 5) and their torques against
//! independent computations: the textbook closed form and Newton–Euler for the two-link arm,
//! Lagrange multipliers in absolute coordinates for the closed loops (`tests/common`).
//!
//! Each example binary is built by `cargo build --example …` with this test's profile (a no-op
//! after `cargo test`, which builds the examples first; needed when only this test target is
//! built) and run from the path cargo reports.
//!
//! Checked: the header exactly; 101 rows of 17-significant-digit numbers; `t = k/100` exactly;
//! the motion columns against the quintic profile to 1e-13 (floor 1); the torques to 1e-9
//! relative to the largest magnitude of each torque column.

mod common;

use common::absolute::Sample;
use common::checks::assert_close;
use common::mechanisms::*;
use common::profile::{example_times, quintic};
use std::collections::HashMap;
use std::f64::consts::PI;
use std::path::PathBuf;
use std::process::Command;
use std::sync::OnceLock;

const EXAMPLES: [&str; 8] = [
    "two_link",
    "four_bar",
    "redundant_four_bar",
    "slider_crank",
    "five_bar",
    "solo12_standing",
    "passive_four_bar",
    "four_bar_wall",
];

/// Builds the examples once (same profile as this test) and returns their executables by name.
fn executables() -> &'static HashMap<String, PathBuf> {
    static EXES: OnceLock<HashMap<String, PathBuf>> = OnceLock::new();
    EXES.get_or_init(|| {
        // This test runs as target/<profile dir>/deps/examples_csv-<hash>.
        let exe = std::env::current_exe().expect("test executable path");
        let dir = exe
            .parent()
            .and_then(|deps| deps.parent())
            .and_then(|p| p.file_name())
            .and_then(|n| n.to_str())
            .expect("target/<profile>/deps layout");
        let profile = if dir == "debug" { "dev" } else { dir };
        let mut cmd = Command::new(env!("CARGO"));
        // `--workspace`, as the README's `cargo test --workspace`: the same feature set for the
        // workspace members (cogdyn-runtime's `default`), so the examples that run built are
        // reused instead of rebuilt (2–3 minutes on a clean CI machine).
        cmd.args([
            "build",
            "--workspace",
            "--offline",
            "--message-format=json",
            "--profile",
            profile,
        ])
        .args([
            "--manifest-path",
            concat!(env!("CARGO_MANIFEST_DIR"), "/Cargo.toml"),
        ]);
        for name in EXAMPLES {
            cmd.args(["--example", name]);
        }
        let out = cmd.output().expect("run cargo");
        assert!(
            out.status.success(),
            "building the examples failed:\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let mut map = HashMap::new();
        for line in String::from_utf8_lossy(&out.stdout).lines() {
            if let Some(path) = json_string(line, "\"executable\":\"") {
                let path = PathBuf::from(path);
                let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("");
                map.insert(stem.to_owned(), path);
            }
        }
        for name in EXAMPLES {
            assert!(
                map.contains_key(name),
                "cargo reported no executable for `{name}`"
            );
        }
        map
    })
}

/// The JSON string value after `key` in `line` (escapes `\\` and `\"` undone).
fn json_string(line: &str, key: &str) -> Option<String> {
    let start = line.find(key)? + key.len();
    let mut out = String::new();
    let mut chars = line[start..].chars();
    while let Some(c) = chars.next() {
        match c {
            '"' => return Some(out),
            '\\' => out.push(chars.next()?),
            c => out.push(c),
        }
    }
    None
}

/// Runs an example with `args`; returns its stdout (asserting success).
fn run(name: &str, args: &[&str]) -> String {
    let out = Command::new(&executables()[name])
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("running {name}: {e}"));
    assert!(
        out.status.success(),
        "{name} {args:?} failed: {}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("UTF-8 output")
}

/// A field with 17 significant digits as `{:.16e}` writes it: `-d.dddddddddddddddde[-]x`.
fn parse_field(field: &str) -> f64 {
    let v: f64 = field
        .parse()
        .unwrap_or_else(|_| panic!("`{field}` is not a number"));
    let (mantissa, exponent) = field.split_once('e').expect("exponent notation");
    let digits = mantissa.strip_prefix('-').unwrap_or(mantissa);
    assert!(
        digits.len() == 18
            && digits.as_bytes()[1] == b'.'
            && digits.chars().filter(|c| c.is_ascii_digit()).count() == 17,
        "`{field}`: not 17 significant digits"
    );
    assert!(exponent.parse::<i32>().is_ok(), "`{field}`: exponent");
    assert_eq!(format!("{v:.16e}"), field, "`{field}` does not round-trip");
    v
}

/// Parses the CSV, checks the header and the row count; returns the columns.
fn parse_csv(name: &str, text: &str, header: &str) -> Vec<Vec<f64>> {
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(header), "{name}: header");
    let ncols = header.split(',').count();
    let mut cols = vec![Vec::new(); ncols];
    for (k, line) in lines.enumerate() {
        let fields: Vec<&str> = line.split(',').collect();
        assert_eq!(
            fields.len(),
            ncols,
            "{name}: row {k} has {} fields",
            fields.len()
        );
        for (c, f) in fields.iter().enumerate() {
            cols[c].push(parse_field(f));
        }
    }
    assert_eq!(cols[0].len(), 101, "{name}: rows");
    for (k, &t) in cols[0].iter().enumerate() {
        assert_eq!(t, k as f64 / 100.0, "{name}: t at row {k}");
    }
    cols
}

/// Checks the motion columns (`th_j`, `dth_j`, `ddth_j` for each of the `n` active joints)
/// against the quintic profiles.
fn check_motion(name: &str, cols: &[Vec<f64>], profiles: &[(f64, f64)]) {
    let n = profiles.len();
    for (j, &(a, b)) in profiles.iter().enumerate() {
        for d in 0..3 {
            let want: Vec<f64> = example_times()
                .iter()
                .map(|&t| quintic(a, b, 1.0, t)[d])
                .collect();
            assert_close(
                &cols[1 + d * n + j],
                &want,
                1e-13,
                1.0,
                &format!("{name}: motion column {}", 1 + d * n + j),
            );
        }
    }
}

/// Checks the torque columns (the last `n`) against `want[j][k]` (joint j, sample k).
fn check_torques(name: &str, cols: &[Vec<f64>], want: &[Vec<f64>]) {
    let n = want.len();
    for (j, w) in want.iter().enumerate() {
        let rel = assert_close(
            &cols[1 + 3 * n + j],
            w,
            1e-9,
            0.0,
            &format!("{name}: τ of active joint {j}"),
        );
        println!("{name}: τ_{j} max error {rel:.1e} of its peak");
    }
}

/// The reference's actuator efforts, one column per active joint.
fn torque_columns(samples: &[Sample]) -> Vec<Vec<f64>> {
    let n = samples[0].dynamics.tau.len();
    (0..n)
        .map(|j| samples.iter().map(|s| s.dynamics.tau[j]).collect())
        .collect()
}

/// The textbook two-link arm (Lagrange): `τ = H θ̈ + C θ̇ + g(θ)` with link length `l1`, COG
/// distances `c1`, `c2`, masses `m`, inertias `i`, gravity `g` along −y.
fn two_link_textbook(q: [f64; 2], qd: [f64; 2], qdd: [f64; 2], g: f64) -> [f64; 2] {
    let (l1, c1, c2, m, i) = (0.10, 0.05, 0.05, 1.54e-2, 1.29e-5);
    let cos2 = q[1].cos();
    let h11 = 2.0 * i + m * c1 * c1 + m * (l1 * l1 + c2 * c2 + 2.0 * l1 * c2 * cos2);
    let h12 = i + m * (c2 * c2 + l1 * c2 * cos2);
    let h22 = i + m * c2 * c2;
    let h = m * l1 * c2 * q[1].sin();
    let g2 = m * c2 * g * (q[0] + q[1]).cos();
    let g1 = (m * c1 + m * l1) * g * q[0].cos() + g2;
    [
        h11 * qdd[0] + h12 * qdd[1] - h * (2.0 * qd[0] * qd[1] + qd[1] * qd[1]) + g1,
        h12 * qdd[0] + h22 * qdd[1] + h * qd[0] * qd[0] + g2,
    ]
}

fn check_two_link(g: f64, args: &[&str]) {
    let name = format!("two_link {}", args.join(" "));
    let text = run("two_link", args);
    let cols = parse_csv(
        &name,
        &text,
        "t,th_1,th_2,dth_1,dth_2,ddth_1,ddth_2,tau_1,tau_2",
    );
    let profiles = [(0.0, PI / 2.0), (0.0, PI / 2.0)];
    check_motion(&name, &cols, &profiles);
    let tree = paper_two_link(g).tree();
    let samples = tree.track_quintic(&profiles, 1.0, &example_times());
    let rnea: Vec<Vec<f64>> = (0..2)
        .map(|j| samples.iter().map(|s| s.tau[j]).collect())
        .collect();
    check_torques(&format!("{name} vs RNEA"), &cols, &rnea);
    let textbook: Vec<[f64; 2]> = samples
        .iter()
        .map(|s| {
            two_link_textbook(
                [s.q[0], s.q[1]],
                [s.qd[0], s.qd[1]],
                [s.qdd[0], s.qdd[1]],
                g,
            )
        })
        .collect();
    let textbook: Vec<Vec<f64>> = (0..2)
        .map(|j| textbook.iter().map(|t| t[j]).collect())
        .collect();
    check_torques(&format!("{name} vs textbook"), &cols, &textbook);
}

#[test]
fn two_link_csv_horizontal_plane() {
    check_two_link(0.0, &["--csv"]);
}

#[test]
fn two_link_csv_with_gravity() {
    check_two_link(9.81, &["--csv", "--gravity", "9.81"]);
}

#[test]
fn four_bar_csv() {
    let text = run("four_bar", &["--csv"]);
    let cols = parse_csv("four_bar", &text, "t,th_D,dth_D,ddth_D,tau_D");
    let (th0, thf) = (60f64.to_radians(), 120f64.to_radians());
    check_motion("four_bar", &cols, &[(th0, thf)]);
    let samples = four_bar()
        .absolute()
        .track_quintic(
            &four_bar_guess(th0),
            &[(th0, thf)],
            1.0,
            &example_times(),
            None,
        )
        .expect("reference");
    check_torques(
        "four_bar vs absolute coordinates",
        &cols,
        &torque_columns(&samples),
    );
    // The parallelogram's closed form: τ = (2I + 1.5mL²)θ̈ + 2mgL cos θ.
    let (l, m, i) = (FOUR_BAR_L, FOUR_BAR_M, FOUR_BAR_I);
    let closed: Vec<f64> = example_times()
        .iter()
        .map(|&t| {
            let [th, _, thdd] = quintic(th0, thf, 1.0, t);
            (2.0 * i + 1.5 * m * l * l) * thdd + 2.0 * m * G * l * th.cos()
        })
        .collect();
    check_torques("four_bar vs closed form", &cols, &[closed]);
}

#[test]
fn redundant_four_bar_csv() {
    let text = run("redundant_four_bar", &["--csv"]);
    let cols = parse_csv(
        "redundant_four_bar",
        &text,
        "t,th_A,th_D,dth_A,dth_D,ddth_A,ddth_D,tau_A,tau_D",
    );
    let (th0, thf) = (60f64.to_radians(), 120f64.to_radians());
    let profiles = [(th0, thf), (th0, thf)];
    check_motion("redundant_four_bar", &cols, &profiles);
    let samples = redundant_four_bar()
        .absolute()
        .track_quintic(&four_bar_guess(th0), &profiles, 1.0, &example_times(), None)
        .expect("reference");
    check_torques(
        "redundant_four_bar vs absolute coordinates (minimum norm)",
        &cols,
        &torque_columns(&samples),
    );
}

#[test]
fn slider_crank_csv() {
    let text = run("slider_crank", &["--csv"]);
    let cols = parse_csv(
        "slider_crank",
        &text,
        "t,th_crank,dth_crank,ddth_crank,tau_crank",
    );
    let profiles = [(0.0, 2.0 * PI)];
    check_motion("slider_crank", &cols, &profiles);
    let samples = slider_crank()
        .absolute()
        .track_quintic(
            &slider_crank_guess(0.0),
            &profiles,
            1.0,
            &example_times(),
            None,
        )
        .expect("reference");
    check_torques(
        "slider_crank vs absolute coordinates",
        &cols,
        &torque_columns(&samples),
    );
}

#[test]
fn five_bar_csv() {
    let text = run("five_bar", &["--csv"]);
    let cols = parse_csv(
        "five_bar",
        &text,
        "t,th_left,th_right,dth_left,dth_right,ddth_left,ddth_right,tau_left,tau_right",
    );
    let deg = f64::to_radians;
    let profiles = [(deg(120.0), deg(90.0)), (deg(60.0), deg(45.0))];
    check_motion("five_bar", &cols, &profiles);
    let guess = five_bar_guess(profiles[0].0, profiles[1].0).expect("reachable");
    let samples = five_bar()
        .absolute()
        .track_quintic(&guess, &profiles, 1.0, &example_times(), None)
        .expect("reference");
    check_torques(
        "five_bar vs absolute coordinates",
        &cols,
        &torque_columns(&samples),
    );
}

/// The quadruped on four bilateral contacts: the ground carries its weight at rest, the feet
/// stay put (Baumgarte-stabilised to micrometres), and the squat shifts load between the
/// feet. Each `fz` is the contact solve's; their sum is checked against `m g` here.
#[test]
fn solo12_standing_csv() {
    let text = run("solo12_standing", &["--csv"]);
    let cols = parse_csv(
        "solo12_standing",
        &text,
        "t,fz_FL,fz_FR,fz_HL,fz_HR,fz_sum,base_z,max_foot_drift",
    );
    let weight = 2.50000279 * 9.81;
    assert!(
        (cols[5][0] - weight).abs() < 1e-9 * weight,
        "Σ fz at rest {}",
        cols[5][0]
    );
    for fz in &cols[1..5] {
        assert!((fz[0] - weight / 4.0).abs() < 1e-9, "fz at rest");
        assert!(fz.iter().all(|&x| x > 0.0), "the feet push");
    }
    assert!(cols[7].iter().all(|&d| d < 1e-4), "feet stay put");
    let (lo, hi) = cols[6]
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &z| {
            (a.min(z), b.max(z))
        });
    assert!(hi - lo > 0.05, "the base squats: {lo}..{hi}");
}

/// The passive four-bar on a spring: its trajectory against Lagrange multipliers in absolute
/// coordinates with the same spring (RK4 at 0.1 ms with projection) to 1e-8 rad at every
/// sample, and its total energy constant to 1e-9 of the largest kinetic energy.
#[test]
fn passive_four_bar_csv() {
    use common::absolute::{Element, PointSpring};
    use nalgebra::DVector;
    let text = run("passive_four_bar", &["--csv"]);
    let cols = parse_csv(
        "passive_four_bar",
        &text,
        "t,th_D,dth_D,kinetic,gravity,spring,total",
    );
    let th0 = -30f64.to_radians();
    let q0 = four_bar()
        .absolute()
        .assemble(&four_bar_guess(th0), &[th0])
        .unwrap();
    let mut mech = four_bar();
    mech.joints[2].active = false;
    let abs = mech.absolute();
    let spring = [Element::from(PointSpring {
        a: None,
        sa: [0.35, 0.05],
        b: Some(1),
        sb: [0.5 * FOUR_BAR_L, 0.0],
        stiffness: 40.0,
        damping: 0.0,
        rest_length: 0.05,
    })];
    let zero = DVector::zeros(abs.n_coords());
    let reference = abs
        .simulate_passive(&q0, &zero, &spring, 1e-4, 10_000)
        .unwrap();
    let (mut worst, mut t_max) = (0.0f64, 0.0f64);
    for (k, (&th, &e)) in cols[1].iter().zip(&cols[6]).enumerate() {
        let r = &reference[100 * k];
        assert!((r.t - cols[0][k]).abs() < 1e-12);
        worst = worst.max((th - abs.joint_coords(&r.state.q).tree[2]).abs());
        let e_ref = abs.total_energy(&spring, &r.state.q, &r.state.qd);
        assert!(
            (e - e_ref).abs() <= 1e-8 * (1.0 + e_ref.abs()),
            "E {e} vs {e_ref}"
        );
        t_max = t_max.max(cols[3][k]);
    }
    let drift = cols[6]
        .iter()
        .map(|e| (e - cols[6][0]).abs())
        .fold(0.0, f64::max);
    println!(
        "passive_four_bar: θD vs absolute coordinates {worst:.1e} rad, energy drift {drift:.1e} J"
    );
    assert!(worst <= 1e-8, "θD {worst:e}");
    assert!(drift <= 1e-9 * t_max && t_max > 0.1, "{drift:e} of {t_max}");
}

/// The four-bar against a wall: the wall stops the swing (without it the rocker would reach
/// −150°) and pushes it back, never pulls, and the total energy (kinetic + gravity + the
/// contact's penalty potential) stays constant through the impacts.
#[test]
fn four_bar_wall_csv() {
    let text = run("four_bar_wall", &["--csv"]);
    let cols = parse_csv("four_bar_wall", &text, "t,th_D,x_s,wall_force,energy");
    let lowest = cols[1].iter().copied().fold(f64::INFINITY, f64::min);
    assert!(lowest > -2.4, "the wall stops the swing: θD ≥ {lowest}");
    assert!(cols[3].iter().all(|&f| f >= 0.0), "the wall only pushes");
    assert!(cols[3].iter().any(|&f| f > 1.0), "it is hit");
    assert!(cols[2].iter().all(|&x| x > -0.02), "shallow penetration");
    let e0 = cols[4][0];
    let drift = cols[4].iter().map(|e| (e - e0).abs()).fold(0.0, f64::max);
    assert!(drift <= 1e-7 * e0.abs(), "energy drift {drift:e} of {e0}");
    // It comes back: after the lowest point, θD rises again.
    let k = cols[1].iter().position(|&x| x == lowest).unwrap();
    assert!(k + 5 < cols[1].len() && cols[1][k + 5] > lowest + 0.1);
}

/// Without `--csv`: a summary on stdout and the SVG plot at `--plot`.
#[test]
fn summary_and_plot_modes() {
    let dir = std::env::temp_dir().join(format!("cogdyn-examples-{}", std::process::id()));
    for name in EXAMPLES {
        let plot = dir.join(format!("{name}.svg"));
        let text = run(name, &["--plot", plot.to_str().expect("UTF-8 path")]);
        assert!(text.contains("plot: "), "{name}: summary {text}");
        let svg = std::fs::read_to_string(&plot).expect("plot written");
        assert!(
            svg.starts_with("<svg") && svg.contains("</svg>"),
            "{name}: SVG"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Bad arguments: exit status 2 and a message, no CSV.
#[test]
fn bad_arguments_are_rejected() {
    for name in ["redundant_four_bar", "slider_crank", "five_bar"] {
        let out = Command::new(&executables()[name])
            .args(["--gravity", "lots"])
            .output()
            .expect("run");
        assert_eq!(out.status.code(), Some(2), "{name}");
        assert!(out.stdout.is_empty(), "{name}");
        assert!(
            String::from_utf8_lossy(&out.stderr).contains("--gravity"),
            "{name}"
        );
    }
}
