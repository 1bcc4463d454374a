//! Writing study results: CSV tables (written and flushed as each scheme finishes, so a
//! failure later loses nothing already computed), `meta.json`, and the SVG figures.

pub mod convergence;
pub mod dt;
pub mod jet;
pub mod merge;
pub mod sweep;
pub mod stability;

use std::path::Path;

pub use crate::output::{CsvOut, commit, num, run_facts, thread_cpu_ns, thread_cpu_seconds, write_json};
use crate::error::Result;
use crate::plot::{self, LogLog, RefSlope, Series};
use crate::study::{OrderFit, StrongPoint, Timing, WeakPoint};

fn opt(v: Option<f64>) -> String {
    v.map(num).unwrap_or_default()
}

/// Header of `convergence.csv` for strong studies.
pub const STRONG_HEADER: &[&str] = &[
    "scheme", "h", "error", "ci_low", "ci_high", "paths", "steps", "se", "rms", "diverged", "drift_evals", "median", "q05", "q95",
    "max", "max_path", "heavy_tail",
];

/// The cells of one strong point, in [`STRONG_HEADER`] order.
pub fn strong_cells(p: &StrongPoint) -> Vec<String> {
    vec![
        p.scheme.clone(),
        num(p.h),
        num(p.error),
        num(p.ci_low),
        num(p.ci_high),
        p.paths.to_string(),
        p.steps.to_string(),
        num(p.se),
        num(p.rms),
        p.diverged.to_string(),
        p.drift_evals.to_string(),
        num(p.median),
        num(p.q05),
        num(p.q95),
        num(p.max),
        p.max_path.to_string(),
        p.heavy_tail.to_string(),
    ]
}

/// Warn about strong levels whose per-path errors have a heavy tail (a few paths dominate the
/// mean), naming the path.
pub fn warn_heavy_tails(points: &[StrongPoint]) {
    for p in points.iter().filter(|p| p.heavy_tail) {
        eprintln!(
            "warning: {} at h = {:e}: path {} has error {:e}, more than {}× the median {:e} (mean {:e}); a few paths dominate the mean",
            p.scheme,
            p.h,
            p.max_path,
            p.max,
            crate::study::strong::HEAVY_TAIL_RATIO,
            p.median,
            p.error
        );
    }
}
/// Strong points as CSV rows.
pub fn strong_rows(out: &mut CsvOut, pts: &[StrongPoint]) -> Result<()> {
    for p in pts {
        out.row(strong_cells(p))?;
    }
    out.flush()
}

/// Header of `convergence.csv` for weak studies.
pub const WEAK_HEADER: &[&str] = &[
    "scheme", "h", "error", "ci_low", "ci_high", "paths", "steps", "target", "bias", "se", "estimate", "exact", "resolved",
];

/// Weak points as CSV rows.
pub fn weak_rows(out: &mut CsvOut, pts: &[WeakPoint]) -> Result<()> {
    for p in pts {
        out.row([
            p.scheme.clone(),
            num(p.h),
            num(p.error),
            num(p.ci_low),
            num(p.ci_high),
            p.paths.to_string(),
            p.steps.to_string(),
            p.target.clone(),
            num(p.bias),
            num(p.se),
            num(p.estimate),
            num(p.exact),
            p.resolved.to_string(),
        ])?;
    }
    out.flush()
}

/// Header of `weak_differences.csv`.
pub const DIFF_HEADER: &[&str] = &["scheme", "target", "h", "h_fine", "diff", "se", "resolved"];

/// Coupled weak differences as CSV rows.
pub fn diff_rows(out: &mut CsvOut, pts: &[crate::study::WeakDiffPoint]) -> Result<()> {
    for p in pts {
        out.row([
            p.scheme.clone(),
            p.target.clone(),
            num(p.h),
            num(p.h_fine),
            num(p.diff),
            num(p.se),
            p.resolved.to_string(),
        ])?;
    }
    out.flush()
}

/// Header of `orders.csv`.
pub const ORDERS_HEADER: &[&str] = &[
    "scheme", "order", "ci_low", "ci_high", "target", "se", "constant", "boot_low", "boot_high", "expected", "levels", "dropped",
];

/// Fits as CSV rows.
pub fn order_rows(out: &mut CsvOut, fits: &[OrderFit]) -> Result<()> {
    for f in fits {
        out.row([
            f.scheme.clone(),
            num(f.order),
            num(f.ci_low),
            num(f.ci_high),
            f.target.clone(),
            num(f.se),
            num(f.constant),
            opt(f.boot_low),
            opt(f.boot_high),
            opt(f.expected),
            f.h_used.len().to_string(),
            f.dropped.join("; "),
        ])?;
    }
    out.flush()
}

/// Header of `work_precision.csv`.
pub const WP_HEADER: &[&str] = &[
    "scheme", "h", "error", "ci_low", "ci_high", "seconds_median", "seconds_iqr", "drift_evals", "steps", "paths", "repeats",
];

/// Work–precision rows: each timing joined with the strong point of the same (scheme, h).
pub fn wp_rows(out: &mut CsvOut, pts: &[StrongPoint], timings: &[Timing], timing_paths: usize) -> Result<()> {
    for t in timings {
        let Some(p) = pts.iter().find(|p| p.scheme == t.scheme && p.steps == t.steps) else { continue };
        out.row([
            t.scheme.clone(),
            num(t.h),
            num(p.error),
            num(p.ci_low),
            num(p.ci_high),
            num(t.seconds_median),
            num(t.seconds_iqr),
            t.drift_evals.to_string(),
            t.steps.to_string(),
            timing_paths.to_string(),
            t.repeats.to_string(),
        ])?;
    }
    out.flush()
}

fn slope_lines(fits: &[OrderFit], series_pts: &[(String, Vec<(f64, f64, f64, f64)>)]) -> Vec<RefSlope> {
    // One dashed line per distinct expected order, anchored at the finest point of the first
    // series that expects it.
    let mut out: Vec<RefSlope> = Vec::new();
    for f in fits {
        let Some(p) = f.expected else { continue };
        if out.iter().any(|r| (r.order - p).abs() < 1e-9) {
            continue;
        }
        if let Some((_, pts)) = series_pts.iter().find(|(l, _)| l.starts_with(&f.scheme)) {
            if let Some(a) = pts.iter().filter(|q| q.1.is_finite() && q.1 > 0.0).min_by(|a, b| a.0.total_cmp(&b.0)) {
                out.push(RefSlope { order: p, anchor: (a.0, a.1 * 0.5) });
            }
        }
    }
    out
}

/// Convergence figure of a strong study.
pub fn plot_strong(path: &Path, title: &str, pts: &[StrongPoint], fits: &[OrderFit]) -> Result<()> {
    let mut series: Vec<(String, Vec<(f64, f64, f64, f64)>)> = Vec::new();
    for f in fits {
        let p: Vec<_> = pts
            .iter()
            .filter(|p| p.scheme == f.scheme)
            .map(|p| (p.h, p.error, p.ci_low, p.ci_high))
            .collect();
        series.push((format!("{} (p = {:.2} ± {:.2})", f.scheme, f.order, 0.5 * (f.ci_high - f.ci_low)), p));
    }
    let slopes = slope_lines(fits, &series);
    plot::loglog(
        path,
        &LogLog {
            title: title.to_string(),
            x_label: "step size h".into(),
            y_label: "strong error E|X_h(T) - X(T)|".into(),
            series: series.into_iter().map(|(label, points)| Series { label, points }).collect(),
            slopes,
        },
    )
}

/// Convergence figure of a weak study (one curve per scheme and target).
pub fn plot_weak(path: &Path, title: &str, pts: &[WeakPoint], fits: &[OrderFit]) -> Result<()> {
    let mut series = Vec::new();
    for f in fits {
        let p: Vec<_> = pts
            .iter()
            .filter(|p| p.scheme == f.scheme && p.target == f.target)
            .map(|p| (p.h, p.error, p.ci_low, p.ci_high))
            .collect();
        if p.is_empty() {
            continue; // coupled-difference fits have no bias points of their own
        }
        series.push((format!("{} {} (p = {:.2})", f.scheme, f.target, f.order), p));
    }
    let slopes = slope_lines(fits, &series);
    plot::loglog(
        path,
        &LogLog {
            title: title.to_string(),
            x_label: "step size h".into(),
            y_label: "weak error |E f(X_h) - E f(X)| (bars: 95% MC)".into(),
            series: series.into_iter().map(|(label, points)| Series { label, points }).collect(),
            slopes,
        },
    )
}

/// Work–precision figure: error against seconds per path.
pub fn plot_wp(path: &Path, title: &str, pts: &[StrongPoint], timings: &[Timing]) -> Result<()> {
    let mut names: Vec<&str> = timings.iter().map(|t| t.scheme.as_str()).collect();
    names.dedup();
    let series = names
        .iter()
        .map(|n| Series {
            label: n.to_string(),
            points: timings
                .iter()
                .filter(|t| t.scheme == *n)
                .filter_map(|t| {
                    pts.iter()
                        .find(|p| p.scheme == t.scheme && p.steps == t.steps)
                        .map(|p| (t.seconds_median, p.error, p.ci_low, p.ci_high))
                })
                .collect(),
        })
        .collect();
    plot::loglog(
        path,
        &LogLog {
            title: title.to_string(),
            x_label: "run time per path (s, median)".into(),
            y_label: "strong error".into(),
            series,
            slopes: Vec::new(),
        },
    )
}
