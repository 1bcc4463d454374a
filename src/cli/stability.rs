//! `jetsde stability`: the mean-square stability region of every scheme on
//! `dX = λX dt + μX dW` and the stationary-variance ratio on the stiff OU, measured by
//! simulation and drawn against the closed forms ([`crate::study::stability`]).

use std::path::{Path, PathBuf};
use std::time::Instant;

use plotters::prelude::*;

use crate::error::{Error, Result};
use crate::report::{self, CsvOut, num};
use crate::scheme::SchemeName;
use crate::study::Progress;
use crate::study::stability::{self, MsConfig, MsPoint, OuVarianceConfig, OuVariancePoint};

/// Options of `jetsde stability`.
#[derive(Debug, clap::Args)]
pub struct StabilityArgs {
    /// Output directory (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// Comma-separated schemes (default: every scheme, the θ-schemes at θ = 0.5 and 1).
    #[arg(long, value_delimiter = ',')]
    pub schemes: Option<Vec<String>>,
    /// Grid points in λh, at the cell centres of (-LAMBDA_MAX, 0).
    #[arg(long, default_value_t = 40)]
    pub nx: usize,
    /// Grid points in μ²h, from 0 to MU2_MAX inclusive (the default 40 makes the spacing
    /// 4/39, so that no grid point lies exactly on the boundaries of EM or θ-EM, where the
    /// measured and analytic answers are a coin toss).
    #[arg(long, default_value_t = 40)]
    pub ny: usize,
    /// Extent of the grid in -λh.
    #[arg(long, default_value_t = 4.0)]
    pub lambda_max: f64,
    /// Extent of the grid in μ²h.
    #[arg(long, default_value_t = 4.0)]
    pub mu2_max: f64,
    /// Increment pairs per grid point for the stratified Monte-Carlo E R² (the same ones at every point).
    #[arg(long, default_value_t = 4000)]
    pub samples: usize,
    /// Comma-separated λh values of the OU stationary-variance study
    /// (default -0.1,-0.5,-1,-1.5,-1.9,-3,-10,-100,-1000).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub ou_lambda_h: Option<Vec<f64>>,
    /// Independent chains per OU point.
    #[arg(long, default_value_t = 16)]
    pub chains: usize,
    /// Target relative standard error of each OU ratio (sets the chain length).
    #[arg(long, default_value_t = 0.01)]
    pub rel_se: f64,
    /// Cap on the sampled steps per OU chain.
    #[arg(long, default_value_t = 200_000)]
    pub max_steps: u64,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// Header of `ms_region.csv`.
pub const MS_HEADER: &[&str] = &[
    "scheme", "lambda_h", "mu2_h", "measured_stable", "analytic_stable", "er2_measured", "er2_se", "er2_analytic", "decided",
];

/// Header of `ou_variance.csv`.
pub const OU_HEADER: &[&str] = &[
    "scheme", "lambda_h", "ratio_measured", "ci_low", "ci_high", "ratio_analytic", "diverged", "r", "burn_in", "steps_per_chain", "chains",
];

/// Run the command.
pub fn run(a: &StabilityArgs) -> Result<()> {
    let start = Instant::now();
    let schemes = match &a.schemes {
        Some(names) => names.iter().filter(|s| !s.trim().is_empty()).map(|s| SchemeName::parse(s)).collect::<Result<Vec<_>>>()?,
        None => SchemeName::EVERY.to_vec(),
    };
    if schemes.is_empty() {
        return Err(Error::invalid("--schemes", "", "name at least one scheme"));
    }
    if a.nx == 0 || a.ny == 0 {
        return Err(Error::invalid("--nx/--ny", format!("{}/{}", a.nx, a.ny), "both must be at least 1"));
    }
    if !(a.lambda_max > 0.0 && a.lambda_max.is_finite()) || !(a.mu2_max >= 0.0 && a.mu2_max.is_finite()) {
        return Err(Error::invalid("--lambda-max/--mu2-max", format!("{}/{}", a.lambda_max, a.mu2_max), "need lambda-max > 0 and mu2-max ≥ 0"));
    }
    std::fs::create_dir_all(&a.out).map_err(|e| Error::io(&a.out, e))?;
    let ms_cfg = MsConfig::grid(schemes.clone(), a.nx, a.ny, a.lambda_max, a.mu2_max, a.samples, a.seed);
    let mut ou_cfg = OuVarianceConfig::standard(schemes.clone(), a.seed);
    if let Some(l) = &a.ou_lambda_h {
        ou_cfg.lambda_h = l.clone();
    }
    ou_cfg.chains = a.chains;
    ou_cfg.rel_se = a.rel_se;
    ou_cfg.max_steps = a.max_steps;

    let progress = Progress::bar(0, "");
    let ms = stability::ms_region(&ms_cfg, &progress)?;
    let mut csv = CsvOut::create(a.out.join("ms_region.csv"), MS_HEADER)?;
    for p in &ms {
        csv.row(ms_cells(p))?;
    }
    csv.flush()?;
    let mut figures = Vec::new();
    for s in &schemes {
        let label = s.to_string();
        let pts: Vec<&MsPoint> = ms.iter().filter(|p| p.scheme == label).collect();
        let file = format!("ms_region_{}.svg", label.replace(':', "_"));
        plot_region(&a.out.join(&file), *s, &pts, &ms_cfg)?;
        figures.push(file);
    }
    let ou = stability::ou_variance(&ou_cfg, &progress)?;
    progress.finish();
    let mut csv = CsvOut::create(a.out.join("ou_variance.csv"), OU_HEADER)?;
    for p in &ou {
        csv.row(ou_cells(p))?;
    }
    csv.flush()?;
    plot_ou(&a.out.join("ou_variance.svg"), &schemes, &ou)?;
    figures.push("ou_variance.svg".into());

    let summary = boundary_summary(&ms);
    let meta = serde_json::json!({
        "command": "stability",
        "ms_region": ms_cfg,
        "ou_variance": ou_cfg,
        "ou_problem": "stiff-ou (T2): lambda = -1e6, sigma = 1e3, V = 0.5, h = lambda_h / lambda",
        "decision_rule": "measured_stable iff the Monte-Carlo mean of X_1^2 over the increment pairs, one step from X_0 = 1 at h = 1, is below 1; decided iff it is more than 1.96 standard errors from 1; mu > 0",
        "mismatches": summary,
        "figures": figures,
        "run": report::run_facts(start.elapsed().as_secs_f64()),
    });
    report::write_json(a.out.join("meta.json"), &meta)?;
    println!("stability: wrote {} and {} ({} grid rows, {} OU rows)", a.out.join("ms_region.csv").display(), a.out.join("ou_variance.csv").display(), ms.len(), ou.len());
    for (scheme, n, mism) in summary.iter().map(|v| (v["scheme"].as_str().unwrap_or(""), v["points"].as_u64().unwrap_or(0), v["mismatches"].as_u64().unwrap_or(0))) {
        println!("  {scheme:<18} {n:>5} grid points, measured ≠ analytic at {mism}");
    }
    Ok(())
}

fn b(v: bool) -> String {
    if v { "true".into() } else { "false".into() }
}

fn ms_cells(p: &MsPoint) -> Vec<String> {
    vec![
        p.scheme.clone(),
        num(p.lambda_h),
        num(p.mu2_h),
        b(p.measured_stable),
        p.analytic_stable.map(b).unwrap_or_default(),
        num(p.er2_measured),
        num(p.er2_se),
        num(p.er2_analytic),
        b(p.decided),
    ]
}

fn ou_cells(p: &OuVariancePoint) -> Vec<String> {
    vec![
        p.scheme.clone(),
        num(p.lambda_h),
        num(p.ratio_measured),
        num(p.ci_low),
        num(p.ci_high),
        num(p.ratio_analytic),
        b(p.diverged),
        num(p.r),
        p.burn_in.to_string(),
        p.steps_per_chain.to_string(),
        p.chains.to_string(),
    ]
}

/// Per scheme: grid points and the number where the measured and analytic stability differ.
fn boundary_summary(ms: &[MsPoint]) -> Vec<serde_json::Value> {
    let mut names: Vec<&str> = Vec::new();
    for p in ms {
        if !names.contains(&p.scheme.as_str()) {
            names.push(&p.scheme);
        }
    }
    names
        .into_iter()
        .map(|n| {
            let pts: Vec<&MsPoint> = ms.iter().filter(|p| p.scheme == n).collect();
            let mism = pts.iter().filter(|p| p.analytic_stable.is_some_and(|a| a != p.measured_stable)).count();
            serde_json::json!({"scheme": n, "points": pts.len(), "mismatches": mism})
        })
        .collect()
}


/// Grid spacing of sorted distinct values (1 if there is one value).
fn spacing(v: &mut Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v.dedup();
    if v.len() < 2 { 1.0 } else { (v[v.len() - 1] - v[0]) / (v.len() - 1) as f64 }
}

/// Heat map of the measured region (cells coloured by measured × analytic stability) with
/// the analytic boundary `E R² = 1` (fine sign-change scan of [`stability::ms_second_moment`]).
fn plot_region(path: &Path, scheme: SchemeName, pts: &[&MsPoint], cfg: &MsConfig) -> Result<()> {
    let err = |e: String| Error::Plot { path: path.display().to_string(), reason: e };
    let dx = spacing(&mut cfg.lambda_h.clone());
    let dy = if stability::ms_applies(scheme) { spacing(&mut cfg.mu2_h.clone()) } else { spacing(&mut cfg.mu2_h.clone()).max(0.1) };
    let xmin = cfg.lambda_h.iter().copied().fold(0.0, f64::min) - 0.5 * dx;
    let ymax = cfg.mu2_h.iter().copied().fold(0.0, f64::max) + 0.5 * dy;
    let (ylo, yhi) = (-0.5 * dy, ymax.max(0.5 * dy));
    let root = SVGBackend::new(path, (820, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let title = if stability::ms_applies(scheme) {
        format!("MS stability of {scheme}: dX = λX dt + μX dW, μ > 0")
    } else {
        format!("{scheme} (additive noise only): μ = 0 axis")
    };
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(16)
        .x_label_area_size(50)
        .y_label_area_size(60)
        .build_cartesian_2d(xmin..0.0, ylo..yhi)
        .map_err(|e| err(e.to_string()))?;
    chart
        .configure_mesh()
        .x_desc("λh")
        .y_desc("μ²h")
        .disable_mesh()
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(|e| err(e.to_string()))?;
    type Class = (&'static str, RGBColor, fn(&MsPoint) -> bool);
    let classes: [Class; 4] = [
        ("stable (measured and analytic)", RGBColor(150, 205, 150), |p| p.measured_stable && p.analytic_stable != Some(false)),
        ("unstable (measured and analytic)", RGBColor(238, 238, 238), |p| !p.measured_stable && p.analytic_stable != Some(true)),
        ("measured stable, analytic unstable", RGBColor(255, 165, 0), |p| p.measured_stable && p.analytic_stable == Some(false)),
        ("measured unstable, analytic stable", RGBColor(220, 30, 30), |p| !p.measured_stable && p.analytic_stable == Some(true)),
    ];
    for (label, c, sel) in classes {
        let cells: Vec<_> = pts
            .iter()
            .filter(|p| sel(p))
            .map(|p| {
                Rectangle::new(
                    [(p.lambda_h - 0.5 * dx, p.mu2_h - 0.5 * dy), (p.lambda_h + 0.5 * dx, p.mu2_h + 0.5 * dy)],
                    c.filled(),
                )
            })
            .collect();
        chart
            .draw_series(cells)
            .map_err(|e| err(e.to_string()))?
            .label(label)
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], c.filled()));
    }
    // Analytic boundary: sign changes of E R² − 1 on a fine grid, along both axes.
    let n = 300usize;
    let fx = |i: usize| xmin + (0.0 - xmin) * i as f64 / n as f64;
    let fy = |j: usize| yhi * j as f64 / n as f64;
    let g = |x: f64, y2: f64| stability::ms_second_moment(scheme, x, y2.max(0.0).sqrt()).map(|v| v - 1.0);
    let mut bnd = Vec::new();
    if stability::ms_applies(scheme) {
        for i in 1..n {
            for j in 0..n {
                let (x, y0, y1) = (fx(i), fy(j), fy(j + 1));
                if let (Some(a), Some(b2)) = (g(x, y0), g(x, y1))
                    && (a < 0.0) != (b2 < 0.0)
                {
                    bnd.push((x, y0 + (y1 - y0) * a / (a - b2)));
                }
            }
        }
        for j in 0..n {
            for i in 0..n - 1 {
                let (y, x0, x1) = (fy(j), fx(i), fx(i + 1));
                if let (Some(a), Some(b2)) = (g(x0, y), g(x1, y))
                    && (a < 0.0) != (b2 < 0.0)
                {
                    bnd.push((x0 + (x1 - x0) * a / (a - b2), y));
                }
            }
        }
    } else {
        for i in 0..n - 1 {
            if let (Some(a), Some(b2)) = (g(fx(i), 0.0), g(fx(i + 1), 0.0))
                && (a < 0.0) != (b2 < 0.0)
            {
                let x = fx(i) + (fx(i + 1) - fx(i)) * a / (a - b2);
                bnd.extend((0..20).map(|k| (x, ylo + (yhi - ylo) * k as f64 / 19.0)));
            }
        }
    }
    chart
        .draw_series(bnd.iter().map(|&(x, y)| Circle::new((x, y), 1, BLACK.filled())))
        .map_err(|e| err(e.to_string()))?
        .label("analytic boundary E R² = 1")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], BLACK.stroke_width(2)));
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .label_font(("sans-serif", 13))
        .draw()
        .map_err(|e| err(e.to_string()))?;
    root.present().map_err(|e| err(e.to_string()))?;
    Ok(())
}

/// `V_h/V` against `|λh|` (log–log): measured ratios with their 95 % intervals as markers,
/// the closed forms as lines of the same colour (dashed for every other scheme, and the
/// marker shape cycling, so that schemes identical on additive noise stay visible). Diverged
/// runs are drawn as crosses along the top edge; values outside `[1e-3, 1e6]` are not drawn
/// (they are in the CSV).
fn plot_ou(path: &Path, schemes: &[SchemeName], pts: &[OuVariancePoint]) -> Result<()> {
    let err = |e: String| Error::Plot { path: path.display().to_string(), reason: e };
    let (ymin, ymax) = (1e-3, 1e6);
    let xs: Vec<f64> = pts.iter().map(|p| -p.lambda_h).collect();
    let xlo = xs.iter().copied().fold(f64::INFINITY, f64::min).min(0.1) / 1.5;
    let xhi = xs.iter().copied().fold(0.0, f64::max).max(1.0) * 1.5;
    let root = SVGBackend::new(path, (1000, 720)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    root.draw(&Text::new(
        "identical on additive noise, so drawn on top of each other: milstein = em, sra1 = platen15, theta-milstein = theta-em",
        (100, 700),
        ("sans-serif", 13),
    ))
    .map_err(|e| err(e.to_string()))?;
    let mut chart = ChartBuilder::on(&root)
        .caption("stiff OU (λ = -1e6, σ = 1e3): stationary variance ratio V_h/V", ("sans-serif", 20))
        .margin(16)
        .margin_bottom(28)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d((xlo..xhi).log_scale(), (ymin..ymax).log_scale())
        .map_err(|e| err(e.to_string()))?;
    chart
        .configure_mesh()
        .x_desc("|λh|   (markers: measured, 95 % CI; lines: closed forms; × along the top: diverged)")
        .y_desc("V_h / V")
        .light_line_style(RGBColor(240, 240, 240))
        .x_label_formatter(&|v| format!("{v:.0e}"))
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(|e| err(e.to_string()))?;
    let inside = |y: f64| y.is_finite() && y >= ymin && y <= ymax;
    for (i, s) in schemes.iter().enumerate() {
        let c = crate::plot::palette(i);
        let label = s.to_string();
        // Closed form on a fine log grid, split where it leaves the range or the scheme is unstable.
        let mut runs: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
        for k in 0..=400 {
            let ax = xlo * (xhi / xlo).powf(k as f64 / 400.0);
            let y = stability::ou_ratio(*s, -ax);
            if inside(y) {
                runs.last_mut().expect("non-empty").push((ax, y));
            } else if !runs.last().expect("non-empty").is_empty() {
                runs.push(Vec::new());
            }
        }
        let mut first = true;
        for r in runs.into_iter().filter(|r| r.len() > 1) {
            let series = if i % 2 == 0 {
                chart.draw_series(LineSeries::new(r, c.stroke_width(2))).map_err(|e| err(e.to_string()))?
            } else {
                chart.draw_series(DashedLineSeries::new(r, 8, 5, c.stroke_width(2))).map_err(|e| err(e.to_string()))?
            };
            if first {
                series.label(label.clone()).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
                first = false;
            }
        }
        let meas: Vec<&OuVariancePoint> = pts.iter().filter(|p| p.scheme == label && !p.diverged && inside(p.ratio_measured)).collect();
        for p in &meas {
            let at = (-p.lambda_h, p.ratio_measured);
            match i % 4 {
                0 => chart.draw_series(std::iter::once(Circle::new(at, 4, c.filled()))).map(|_| ()),
                1 => chart.draw_series(std::iter::once(Cross::new(at, 6, c.stroke_width(2)))).map(|_| ()),
                2 => chart.draw_series(std::iter::once(TriangleMarker::new(at, 6, c.filled()))).map(|_| ()),
                _ => chart.draw_series(std::iter::once(Circle::new(at, 7, c.stroke_width(2)))).map(|_| ()),
            }
            .map_err(|e| err(e.to_string()))?;
        }
        chart
            .draw_series(
                pts.iter()
                    .filter(|p| p.scheme == label && p.diverged)
                    .map(|p| Cross::new((-p.lambda_h, ymax / 1.6_f64.powi(1 + (i % 6) as i32)), 5, c.stroke_width(2))),
            )
            .map_err(|e| err(e.to_string()))?;
        chart
            .draw_series(meas.iter().filter(|p| p.ci_low.is_finite() && p.ci_high.is_finite()).map(|p| {
                ErrorBar::new_vertical(-p.lambda_h, p.ci_low.max(ymin), p.ratio_measured, p.ci_high.min(ymax), c.stroke_width(1), 8)
            }))
            .map_err(|e| err(e.to_string()))?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .label_font(("sans-serif", 13))
        .draw()
        .map_err(|e| err(e.to_string()))?;
    root.present().map_err(|e| err(e.to_string()))?;
    Ok(())
}
