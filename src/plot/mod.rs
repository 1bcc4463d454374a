//! Figures: log–log SVG plots with error bars, reference-slope lines, legend and labelled
//! axes (plotters, SVG backend; no system fonts needed).

pub mod maps;

use plotters::prelude::*;

use crate::error::{Error, Result};

/// One curve: points `(x, y, y_low, y_high)`.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Points.
    pub points: Vec<(f64, f64, f64, f64)>,
}

/// A reference slope `y ∝ x^order` drawn dashed through an anchor point.
#[derive(Debug, Clone)]
pub struct RefSlope {
    /// Order.
    pub order: f64,
    /// Anchor `(x, y)` the line passes through.
    pub anchor: (f64, f64),
}

/// Log–log figure description.
#[derive(Debug, Clone)]
pub struct LogLog {
    /// Title.
    pub title: String,
    /// x-axis label.
    pub x_label: String,
    /// y-axis label.
    pub y_label: String,
    /// Curves.
    pub series: Vec<Series>,
    /// Reference slopes.
    pub slopes: Vec<RefSlope>,
}

/// Series colour `i`: 13 distinct colours (one per registered scheme), then repeating.
pub(crate) fn palette(i: usize) -> RGBColor {
    const C: [RGBColor; 13] = [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(148, 103, 189),
        RGBColor(255, 127, 14),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(23, 190, 207),
        RGBColor(188, 189, 34),
        RGBColor(0, 0, 0),
        RGBColor(120, 120, 120),
        RGBColor(0, 90, 50),
        RGBColor(100, 0, 140),
    ];
    C[i % C.len()]
}

fn log_range(vals: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite() && *v > 0.0) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return None;
    }
    if hi <= lo {
        hi = lo * 10.0;
    }
    Some((lo / 1.6, hi * 1.6))
}

/// Draw `fig` to the SVG file `path`.
pub fn loglog(path: &std::path::Path, fig: &LogLog) -> Result<()> {
    let err = |e: String| Error::Plot {
        path: path.display().to_string(),
        reason: e,
    };
    let xs = fig.series.iter().flat_map(|s| s.points.iter().map(|p| p.0));
    let ys = fig
        .series
        .iter()
        .flat_map(|s| s.points.iter().flat_map(|p| [p.1, p.2, p.3]));
    let (Some(xr), Some(yr)) = (log_range(xs), log_range(ys)) else {
        return Err(err("no finite positive data to plot".into()));
    };
    let root = SVGBackend::new(path, (900, 640)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(&fig.title, ("sans-serif", 22))
        .margin(16)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d((xr.0..xr.1).log_scale(), (yr.0..yr.1).log_scale())
        .map_err(|e| err(e.to_string()))?;
    chart
        .configure_mesh()
        .x_desc(&fig.x_label)
        .y_desc(&fig.y_label)
        .x_labels(7)
        .y_labels(8)
        .light_line_style(RGBColor(240, 240, 240))
        .x_label_formatter(&|v| format!("{v:.0e}"))
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(|e| err(e.to_string()))?;
    for (i, s) in fig.series.iter().enumerate() {
        let c = palette(i);
        let pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .filter(|p| p.0 > 0.0 && p.1 > 0.0 && p.1.is_finite())
            .map(|p| (p.0, p.1))
            .collect();
        chart
            .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
            .map_err(|e| err(e.to_string()))?
            .label(&s.label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        chart
            .draw_series(pts.iter().map(|&(x, y)| Circle::new((x, y), 4, c.filled())))
            .map_err(|e| err(e.to_string()))?;
        chart
            .draw_series(
                s.points
                    .iter()
                    .filter(|p| p.0 > 0.0 && p.1 > 0.0 && p.1.is_finite())
                    .map(|p| {
                        let lo = if p.2 > 0.0 && p.2.is_finite() { p.2 } else { yr.0 };
                        let hi = if p.3.is_finite() { p.3.min(yr.1) } else { yr.1 };
                        ErrorBar::new_vertical(p.0, lo, p.1, hi, c.stroke_width(1), 8)
                    }),
            )
            .map_err(|e| err(e.to_string()))?;
    }
    for (i, r) in fig.slopes.iter().enumerate() {
        let (x0, y0) = r.anchor;
        let line = [xr.0, xr.1].map(|x| (x, y0 * (x / x0).powf(r.order)));
        let style = ShapeStyle::from(&BLACK.mix(0.5)).stroke_width(1);
        chart
            .draw_series(DashedLineSeries::new(line, 6, 4, style))
            .map_err(|e| err(e.to_string()))?
            .label(format!("slope {}", r.order))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], BLACK.mix(0.3 + 0.1 * i as f64).stroke_width(1))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::LowerRight)
        .label_font(("sans-serif", 15))
        .draw()
        .map_err(|e| err(e.to_string()))?;
    root.present().map_err(|e| err(e.to_string()))?;
    Ok(())
}
