//! Linear-axis line plots with error bars, and heat maps (the jet's profiles, deposition map
//! and density projections). Same conventions as the log–log plots: SVG, no system fonts.

use plotters::prelude::*;

use crate::error::{Error, Result};

/// Line plot of `series` (label, points `(x, y, y_low, y_high)`), linear x, linear or log y.
/// Non-finite points are skipped.
pub fn lines(path: &std::path::Path, title: &str, x_label: &str, y_label: &str, series: &[(&str, Vec<(f64, f64, f64, f64)>)], log_y: bool) -> Result<()> {
    let err = |e: String| Error::Plot { path: path.display().to_string(), reason: e };
    let ok = |p: &&(f64, f64, f64, f64)| p.0.is_finite() && p.1.is_finite() && (!log_y || p.1 > 0.0);
    let pts = || series.iter().flat_map(|s| s.1.iter().filter(ok));
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for p in pts() {
        x0 = x0.min(p.0);
        x1 = x1.max(p.0);
        for y in [p.1, p.2, p.3] {
            if y.is_finite() && (!log_y || y > 0.0) {
                y0 = y0.min(y);
                y1 = y1.max(y);
            }
        }
    }
    if !x0.is_finite() || !y0.is_finite() {
        return Err(err("no finite data to plot".into()));
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    if log_y {
        if y1 <= y0 {
            y1 = y0 * 10.0;
        }
        y0 /= 1.3;
        y1 *= 1.3;
    } else {
        let pad = if y1 > y0 { 0.05 * (y1 - y0) } else { 0.5 * y0.abs().max(1.0) };
        y0 -= pad;
        y1 += pad;
        if y0 > 0.0 && y0 < pad * 4.0 {
            y0 = 0.0;
        }
    }
    let root = SVGBackend::new(path, (900, 640)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let mut b = ChartBuilder::on(&root);
    b.caption(title, ("sans-serif", 22)).margin(16).x_label_area_size(50).y_label_area_size(80);
    // One body for both y scales: the chart's coordinate type differs, so a macro.
    macro_rules! body {
        ($chart:expr) => {{
            let mut chart = $chart;
            chart
                .configure_mesh()
                .x_desc(x_label)
                .y_desc(y_label)
                .light_line_style(RGBColor(240, 240, 240))
                .label_style(("sans-serif", 15))
                .draw()
                .map_err(|e| err(e.to_string()))?;
            for (i, (label, p)) in series.iter().enumerate() {
                let c = super::palette(i);
                let good: Vec<(f64, f64, f64, f64)> = p.iter().filter(ok).copied().collect();
                chart
                    .draw_series(LineSeries::new(good.iter().map(|q| (q.0, q.1)), c.stroke_width(2)))
                    .map_err(|e| err(e.to_string()))?
                    .label(*label)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
                chart
                    .draw_series(good.iter().filter(|q| q.2.is_finite() && q.3.is_finite() && (q.2 != q.1 || q.3 != q.1)).map(|q| {
                        let lo = if log_y { q.2.max(y0) } else { q.2 };
                        ErrorBar::new_vertical(q.0, lo, q.1, q.3.min(y1), c.stroke_width(1), 6)
                    }))
                    .map_err(|e| err(e.to_string()))?;
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .position(SeriesLabelPosition::UpperRight)
                .label_font(("sans-serif", 15))
                .draw()
                .map_err(|e| err(e.to_string()))?;
        }};
    }
    if log_y {
        body!(b.build_cartesian_2d(x0..x1, (y0..y1).log_scale()).map_err(|e| err(e.to_string()))?);
    } else {
        body!(b.build_cartesian_2d(x0..x1, y0..y1).map_err(|e| err(e.to_string()))?);
    }
    root.present().map_err(|e| err(e.to_string()))?;
    Ok(())
}

/// Heat map of `vals` (x fastest, `nx × ny` cells spanning `[x0, x1] × [y0, y1]`), white at
/// zero through blue to dark red at the maximum; cells that are zero are left blank.
pub fn heatmap(path: &std::path::Path, title: &str, x: (&str, f64, f64, usize), y: (&str, f64, f64, usize), vals: &[f64]) -> Result<()> {
    let err = |e: String| Error::Plot { path: path.display().to_string(), reason: e };
    let (xl, x0, x1, nx) = x;
    let (yl, y0, y1, ny) = y;
    if vals.len() != nx * ny || nx == 0 || ny == 0 {
        return Err(err(format!("{} values for a {nx}×{ny} grid", vals.len())));
    }
    let vmax = vals.iter().copied().filter(|v| v.is_finite()).fold(0.0, f64::max);
    if !(vmax > 0.0) {
        return Err(err("nothing to draw: every cell is zero".into()));
    }
    // Aspect: keep cells square up to a sensible page.
    let (w, h) = if (x1 - x0) >= (y1 - y0) { (1000u32, (1000.0 * (y1 - y0) / (x1 - x0)).clamp(300.0, 1000.0) as u32 + 120) } else { (((900.0 * (x1 - x0) / (y1 - y0)).clamp(300.0, 900.0)) as u32 + 120, 900u32) };
    let root = SVGBackend::new(path, (w, h)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(format!("{title} (max {vmax:.3e})"), ("sans-serif", 20))
        .margin(16)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(e.to_string()))?;
    chart.configure_mesh().disable_mesh().x_desc(xl).y_desc(yl).label_style(("sans-serif", 14)).draw().map_err(|e| err(e.to_string()))?;
    let (dx, dy) = ((x1 - x0) / nx as f64, (y1 - y0) / ny as f64);
    let colour = |v: f64| {
        // sqrt scale: deposition maps are peaked, a linear scale would show one ring only.
        let f = (v / vmax).sqrt().clamp(0.0, 1.0);
        let (r, g, b) = if f < 0.5 {
            let u = f / 0.5;
            (255.0 * (1.0 - u) + 30.0 * u, 255.0 * (1.0 - u) + 90.0 * u, 255.0 * (1.0 - u) + 200.0 * u)
        } else {
            let u = (f - 0.5) / 0.5;
            (30.0 + 150.0 * u, 90.0 * (1.0 - u), 200.0 * (1.0 - u) + 30.0 * u)
        };
        RGBColor(r as u8, g as u8, b as u8)
    };
    chart
        .draw_series((0..ny).flat_map(|j| (0..nx).map(move |i| (i, j))).filter(|&(i, j)| vals[i + nx * j] > 0.0).map(|(i, j)| {
            let (a, b) = (x0 + i as f64 * dx, y0 + j as f64 * dy);
            Rectangle::new([(a, b), (a + dx, b + dy)], colour(vals[i + nx * j]).filled())
        }))
        .map_err(|e| err(e.to_string()))?;
    root.present().map_err(|e| err(e.to_string()))?;
    Ok(())
}
