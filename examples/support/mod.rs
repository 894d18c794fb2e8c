//! Shared by the examples: the quintic rest-to-rest motion, the command line, CSV output with
//! 17 significant digits, and an SVG plot of torque curves.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// Quintic rest-to-rest profile `θ(t) = θ0 + (θf − θ0)(10u³ − 15u⁴ + 6u⁵)`, `u = t/T`:
/// returns `(θ, θ̇, θ̈)`.
pub fn quintic(theta0: f64, thetaf: f64, period: f64, t: f64) -> (f64, f64, f64) {
    let u = t / period;
    let d = thetaf - theta0;
    let s = u * u * u * (10.0 + u * (-15.0 + 6.0 * u));
    let ds = 30.0 * u * u * (1.0 - u) * (1.0 - u) / period;
    let dds = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / (period * period);
    (theta0 + d * s, d * ds, d * dds)
}

/// The sample times `t = 0, 0.01, …, 1.00` (computed as `k/100`, not by accumulation).
pub fn sample_times() -> impl Iterator<Item = f64> {
    (0..=100).map(|k| k as f64 / 100.0)
}

/// Command-line options shared by the examples.
pub struct Options {
    /// Print CSV on stdout instead of the summary and plot.
    pub csv: bool,
    /// Gravity along −y in m/s².
    pub gravity: f64,
    /// Where the plot goes.
    pub plot: PathBuf,
}

impl Options {
    /// Parses `--csv`, `--gravity G` and `--plot PATH`; exits with a message on anything else.
    pub fn parse(default_gravity: f64, default_plot: &str) -> Options {
        let mut opts = Options {
            csv: false,
            gravity: default_gravity,
            plot: PathBuf::from(default_plot),
        };
        let mut args = std::env::args().skip(1);
        while let Some(arg) = args.next() {
            match arg.as_str() {
                "--csv" => opts.csv = true,
                "--gravity" => {
                    let v = args.next().and_then(|v| v.parse::<f64>().ok());
                    match v {
                        Some(g) if g.is_finite() => opts.gravity = g,
                        _ => fail("--gravity needs a finite number (m/s² along −y)"),
                    }
                }
                "--plot" => match args.next() {
                    Some(p) => opts.plot = PathBuf::from(p),
                    None => fail("--plot needs a path"),
                },
                "-h" | "--help" => {
                    println!(
                        "options: --csv (CSV on stdout)  --gravity G (m/s² along −y)  --plot PATH (SVG)"
                    );
                    std::process::exit(0);
                }
                other => fail(&format!("unknown argument `{other}` (try --help)")),
            }
        }
        opts
    }
}

fn fail(msg: &str) -> ! {
    eprintln!("error: {msg}");
    std::process::exit(2);
}

/// One CSV row with 17 significant digits per value.
pub fn csv_row(values: &[f64]) -> String {
    values
        .iter()
        .map(|v| format!("{v:.16e}"))
        .collect::<Vec<_>>()
        .join(",")
}

/// Writes the plot of [`plot_torques`] and says where; on failure, says why and exits with
/// status 1 (the examples' shared ending).
pub fn write_plot(path: &Path, title: &str, t: &[f64], series: &[(&str, Vec<f64>)], y_label: &str) {
    match plot_torques(path, title, t, series, y_label) {
        Ok(()) => println!("plot: {}", path.display()),
        Err(e) => {
            eprintln!("error: could not write the plot {}: {e}", path.display());
            std::process::exit(1);
        }
    }
}

/// Plots torque curves (one series per joint) against time as an SVG file.
pub fn plot_torques(
    path: &Path,
    title: &str,
    t: &[f64],
    series: &[(&str, Vec<f64>)],
    y_label: &str,
) -> Result<(), Box<dyn std::error::Error>> {
    use plotters::prelude::*;
    static FONT: &[u8] = include_bytes!("fonts/DejaVuSans.ttf");
    // Registering twice (several plots in one run) is harmless.
    let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);

    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (_, ys) in series {
        for &y in ys {
            lo = lo.min(y);
            hi = hi.max(y);
        }
    }
    let pad = 0.05 * (hi - lo).max(1e-12);
    let root = SVGBackend::new(path, (800, 500)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d(t[0]..t[t.len() - 1], (lo - pad)..(hi + pad))?;
    chart
        .configure_mesh()
        .x_desc("time t (s)")
        .y_desc(y_label)
        .label_style(("sans-serif", 14))
        .draw()?;
    // Ten distinct colours (the "tab10" palette), so that a 7-joint arm's curves differ.
    let colors = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
    ];
    for (k, (name, ys)) in series.iter().enumerate() {
        let color = colors[k % colors.len()];
        chart
            .draw_series(LineSeries::new(
                t.iter().copied().zip(ys.iter().copied()),
                color.stroke_width(2),
            ))?
            .label(*name)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], color.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()?;
    root.present()?;
    Ok(())
}
