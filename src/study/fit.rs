//! Order fitting in log–log with confidence intervals (methods.md §3.3), and planning of
//! the number of paths (§3.2).

use statrs::distribution::{ContinuousCDF, StudentsT};

/// A fitted convergence order `error ≈ C h^p`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct OrderFit {
    /// Scheme name.
    pub scheme: String,
    /// What was fitted (`strong`, or a weak target's name).
    pub target: String,
    /// Fitted order `p` (weighted least squares in log–log).
    pub order: f64,
    /// Lower end of the 95 % confidence interval of `p`.
    pub ci_low: f64,
    /// Upper end of the 95 % confidence interval of `p`.
    pub ci_high: f64,
    /// Standard error of `p`.
    pub se: f64,
    /// Fitted constant `C`.
    pub constant: f64,
    /// Bootstrap-over-paths 95 % interval, where computed.
    pub boot_low: Option<f64>,
    /// Upper end of the bootstrap interval.
    pub boot_high: Option<f64>,
    /// Expected order for this scheme on this problem's structure.
    pub expected: Option<f64>,
    /// Step sizes used in the fit.
    pub h_used: Vec<f64>,
    /// Levels left out of the fit and why ([`fit_window`]), coarsest first; empty if none.
    pub dropped: Vec<String>,
}

/// Result of a weighted line fit `y = a + p x`.
#[derive(Debug, Clone, Copy)]
pub struct LineFit {
    /// Slope.
    pub slope: f64,
    /// Intercept.
    pub intercept: f64,
    /// Standard error of the slope.
    pub se: f64,
    /// Half-width of the 95 % interval (`t_{0.975, n−2} · se`).
    pub half_width: f64,
}

/// Weighted least squares of `ln e` on `ln h` with weights `1/Var(ln e_k) ≈ (e_k/SE_k)²`.
///
/// The slope's variance is `S²/Σw(x − x̄)²` with the scale factor `S² = max(1, χ²/(n−2))`
/// (Birge ratio; the Particle Data Group's convention): the known per-level variances when
/// the line fits within them, inflated by the misfit when it does not (pre-asymptotic
/// curvature). The 95 % half-width is `1.96 · S · σ_p`; when `S > 1` the scale is itself
/// estimated from `n − 2` residuals and Student's `t_{0.975, n−2}` replaces 1.96. On data
/// that follow the model this covers the true slope in ≈ 95–97 % of cases (tested); levels
/// sharing paths make the per-level errors positively correlated, which the bootstrap over
/// paths ([`crate::study::strong`]) accounts for. Levels with a non-positive or non-finite
/// error or standard error are skipped; `None` if fewer than three remain.
pub fn wls(h: &[f64], e: &[f64], se: &[f64]) -> Option<LineFit> {
    let pts: Vec<(f64, f64, f64)> = h
        .iter()
        .zip(e)
        .zip(se)
        .filter(|((h, e), s)| **h > 0.0 && **e > 0.0 && e.is_finite() && s.is_finite() && **s >= 0.0)
        .map(|((h, e), s)| {
            let rel = (s / e).max(1e-12);
            (h.ln(), e.ln(), 1.0 / (rel * rel))
        })
        .collect();
    let n = pts.len();
    if n < 3 {
        return None;
    }
    let sw: f64 = pts.iter().map(|p| p.2).sum();
    let xb = pts.iter().map(|p| p.2 * p.0).sum::<f64>() / sw;
    let yb = pts.iter().map(|p| p.2 * p.1).sum::<f64>() / sw;
    let sxx: f64 = pts.iter().map(|p| p.2 * (p.0 - xb) * (p.0 - xb)).sum();
    let sxy: f64 = pts.iter().map(|p| p.2 * (p.0 - xb) * (p.1 - yb)).sum();
    let slope = sxy / sxx;
    let intercept = yb - slope * xb;
    let chi2: f64 = pts
        .iter()
        .map(|p| p.2 * (p.1 - intercept - slope * p.0).powi(2))
        .sum();
    let dof = (n - 2) as f64;
    let ratio = chi2 / dof;
    let (s2, q) = if ratio > 1.0 {
        (ratio, StudentsT::new(0.0, 1.0, dof).map(|d| d.inverse_cdf(0.975)).unwrap_or(f64::NAN))
    } else {
        (1.0, 1.959963984540054)
    };
    let se_slope = (s2 / sxx).sqrt();
    let t = q;
    Some(LineFit {
        slope,
        intercept,
        se: se_slope,
        half_width: t * se_slope,
    })
}

/// Ordinary least-squares slope of `ln e` on `ln h` (for bootstrap replicates).
pub fn ols_slope(h: &[f64], e: &[f64]) -> f64 {
    let n = h.len() as f64;
    let xs: Vec<f64> = h.iter().map(|v| v.ln()).collect();
    let ys: Vec<f64> = e.iter().map(|v| v.ln()).collect();
    let xb = xs.iter().sum::<f64>() / n;
    let yb = ys.iter().sum::<f64>() / n;
    let sxx: f64 = xs.iter().map(|x| (x - xb) * (x - xb)).sum();
    let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - xb) * (y - yb)).sum();
    sxy / sxx
}

/// Choose the asymptotic levels (methods.md §3.3): given levels sorted by decreasing `h`,
/// drop the coarsest while the slope between it and its neighbour departs from the median
/// neighbour slope by more than 0.3, keeping at least three levels. Returns the index of
/// the first level kept.
pub fn asymptotic_start(h: &[f64], e: &[f64]) -> usize {
    let n = h.len();
    if n < 4 {
        return 0;
    }
    let slopes: Vec<f64> = (0..n - 1)
        .map(|k| (e[k].ln() - e[k + 1].ln()) / (h[k].ln() - h[k + 1].ln()))
        .collect();
    let mut sorted: Vec<f64> = slopes.iter().copied().filter(|s| s.is_finite()).collect();
    if sorted.is_empty() {
        return 0;
    }
    sorted.sort_by(|a, b| a.total_cmp(b));
    let med = sorted[sorted.len() / 2];
    let mut start = 0;
    while start + 3 < n && !((slopes[start] - med).abs() <= 0.3) {
        start += 1;
    }
    start
}

/// The fit window a strong study uses, and what it left out.
#[derive(Debug, Clone, PartialEq)]
pub struct FitWindow {
    /// Index of the first (coarsest) level kept.
    pub start: usize,
    /// One sentence per dropped level, coarsest first.
    pub dropped: Vec<String>,
}

/// Choose the fit window by detecting a slope crossover, anchored at the fine end where the
/// asymptotic regime is (levels sorted by decreasing `h`, with mean errors `e` and their
/// standard errors `se`).
///
/// **Rule.** The finest three levels are always kept; their OLS slope is the window slope `p`.
/// Going to coarser levels one at a time, level `k` joins if the local slope `s_k` between it
/// and its finer neighbour is within `tol_k = max(0.25, 3σ_k)` of the slope `p` of the window so
/// far (`p` is refitted as levels join), where `σ_k = √(r_k² + r_{k+1}²)/|ln(h_k/h_{k+1})|` with
/// `r = se/e` is the local slope's standard error ignoring the positive correlation of levels
/// on the same paths (so `σ_k` is an upper bound and the rule errs towards keeping levels).
/// The first level that fails — a crossover, e.g. θ-EM's drift-dominated slope 2 above its
/// noise-dominated slope 1 — and every coarser level are dropped. Fewer than four levels:
/// nothing is dropped.
pub fn fit_window(h: &[f64], e: &[f64], se: &[f64]) -> FitWindow {
    let n = h.len();
    if n < 4 {
        return FitWindow { start: 0, dropped: Vec::new() };
    }
    let local = |k: usize| (e[k].ln() - e[k + 1].ln()) / (h[k].ln() - h[k + 1].ln());
    let sigma = |k: usize| {
        let r = |i: usize| if e[i] > 0.0 && se[i].is_finite() { se[i] / e[i] } else { 0.0 };
        (r(k).powi(2) + r(k + 1).powi(2)).sqrt() / (h[k] / h[k + 1]).ln().abs()
    };
    let mut start = n - 3;
    while start > 0 {
        let k = start - 1;
        let p = ols_slope(&h[start..], &e[start..]);
        let (s, tol) = (local(k), 0.25f64.max(3.0 * sigma(k)));
        if !((s - p).abs() <= tol) {
            let mut dropped = vec![format!(
                "h = {}: local slope {s:.2} to h = {} differs from the finer window's {p:.2} by more than {tol:.2} (crossover)",
                crate::output::num(h[k]),
                crate::output::num(h[k + 1])
            )];
            for j in (0..k).rev() {
                dropped.push(format!("h = {}: coarser than the crossover", crate::output::num(h[j])));
            }
            dropped.reverse();
            return FitWindow { start, dropped };
        }
        start = k;
    }
    FitWindow { start: 0, dropped: Vec::new() }
}

/// Number of paths for a 95 % CI half-width `target` given a pilot standard deviation `sd`:
/// `M = ⌈(1.96 sd / target)²⌉` (at least 2).
pub fn plan_paths(sd: f64, target: f64) -> usize {
    let m = (1.96 * sd / target).powi(2).ceil();
    if m.is_finite() { (m as usize).max(2) } else { usize::MAX }
}

/// Percentile (linear interpolation) of sorted data, `q ∈ [0, 1]`.
pub fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let pos = q * (sorted.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = pos.ceil() as usize;
    sorted[lo] + (pos - lo as f64) * (sorted[hi] - sorted[lo])
}
