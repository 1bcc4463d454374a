//! The tables and figures of `jetsde stability` ([`crate::study::stability`]): `ms_region.csv`
//! and `ou_variance.csv` (their headers and cells), the per-scheme heat maps of the measured
//! mean-square region against the analytic boundary, and the OU variance-ratio chart.

use std::path::Path;

use plotters::prelude::*;

use crate::error::{Error, Result};
use crate::output::num;
use crate::scheme::SchemeName;
use crate::study::stability::{self, MsConfig, MsPoint, OuVariancePoint};

/// Header of `ms_region.csv`.
pub const MS_HEADER: &[&str] = &[
    "scheme", "lambda_h", "mu2_h", "measured_stable", "analytic_stable", "er2_measured", "er2_se", "er2_analytic", "decided",
];

/// Header of `ou_variance.csv`.
pub const OU_HEADER: &[&str] = &[
    "scheme", "lambda_h", "ratio_measured", "ci_low", "ci_high", "ratio_analytic", "diverged", "r", "burn_in", "steps_per_chain", "chains",
];

fn b(v: bool) -> String {
    if v { "true".into() } else { "false".into() }
}

pub fn ms_cells(p: &MsPoint) -> Vec<String> {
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

pub fn ou_cells(p: &OuVariancePoint) -> Vec<String> {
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
pub fn boundary_summary(ms: &[MsPoint]) -> Vec<serde_json::Value> {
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
pub fn plot_region(path: &Path, scheme: SchemeName, pts: &[&MsPoint], cfg: &MsConfig) -> Result<()> {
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
pub fn plot_ou(path: &Path, schemes: &[SchemeName], pts: &[OuVariancePoint]) -> Result<()> {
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
