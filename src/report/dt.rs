//! The tables and figures of the time-step studies: `jetsde dt` on a catalogue problem
//! ([`crate::study::dt`]) and on a jet scene ([`crate::study::jet::dt`]), and the adaptive and
//! scene halves of `jetsde work-precision` — the CSV schemas (headers, cells) and the figure
//! assembly, so the command line only parses and dispatches.

use std::path::Path;

use crate::error::Result;
use crate::jet::scene::Scene;
use crate::output::{CsvOut, num, run_facts, write_json};
use crate::plot::{self, LogLog, Series};
use crate::scheme::SchemeName;
use crate::study::DtResult;
use crate::study::jet::dt::{self as jdt, JetDtResult, JetPoint, JetWp, Stepping};
use crate::study::work_precision::{AdaptiveWp, AdaptiveWpConfig};

/// Header of `dt.csv`.
pub const DT_HEADER: &[&str] = &[
    "scheme",
    "h_recommended",
    "steps",
    "error",
    "ci_low",
    "ci_high",
    "target",
    "adaptive_tol",
    "adaptive_error",
    "adaptive_ci_high",
    "drift_evals_fixed",
    "drift_evals_adaptive",
    "kind",
    "observable",
    "paths",
    "seed",
];

/// `dt.csv`, `dt_levels.csv`, `dt_adaptive.csv` and `dt.svg` of `jetsde dt --problem`.
pub fn dt(out: &Path, r: &DtResult) -> Result<()> {
    let mut c = CsvOut::create(out.join("dt.csv"), DT_HEADER)?;
    c.row([
        r.config.scheme.to_string(),
        num(r.h_recommended),
        r.steps_recommended.to_string(),
        num(r.error),
        num(r.ci_low),
        num(r.ci_high),
        num(r.config.tol),
        num(r.adaptive_tol),
        num(r.adaptive_error),
        num(r.adaptive_ci_high),
        num(r.drift_evals_fixed),
        num(r.drift_evals_adaptive),
        r.config.kind.name().to_string(),
        r.config.observable.name(),
        r.config.paths.to_string(),
        r.config.seed.to_string(),
    ])?;
    c.finish()?;
    let mut l = CsvOut::create(
        out.join("dt_levels.csv"),
        &["stage", "steps", "h", "error", "se", "ci_high", "meets", "diverged", "drift_evals", "target"],
    )?;
    for v in &r.levels {
        l.row([
            v.stage.to_string(),
            v.steps.to_string(),
            num(v.h),
            num(v.error),
            num(v.se),
            num(v.ci_high),
            v.meets.to_string(),
            v.diverged.to_string(),
            num(v.drift_evals),
            v.target.clone(),
        ])?;
    }
    l.finish()?;
    let mut p = CsvOut::create(
        out.join("dt_adaptive.csv"),
        &["tol", "error", "se", "ci_high", "meets", "failed", "drift_evals", "accepted", "rejected", "h_mean"],
    )?;
    for v in &r.probes {
        p.row([
            num(v.tol),
            num(v.error),
            num(v.se),
            num(v.ci_high),
            v.meets.to_string(),
            v.failed.to_string(),
            num(v.drift_evals),
            num(v.accepted),
            num(v.rejected),
            num(v.h_mean),
        ])?;
    }
    p.finish()?;
    // Error against h with the chosen point marked.
    let pt = |e: f64, se: f64, hi: f64| (e, e - 1.96 * se, hi);
    let stage = |s: u32| -> Vec<(f64, f64, f64, f64)> {
        r.levels
            .iter()
            .filter(|v| v.stage == s)
            .map(|v| {
                let (e, lo, hi) = pt(v.error, v.se, v.ci_high);
                (v.h, e, lo, hi)
            })
            .collect()
    };
    let hs: Vec<f64> = r.levels.iter().map(|v| v.h).collect();
    let (hmin, hmax) = hs.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &h| (a.min(h), b.max(h)));
    let e = r.config.tol;
    let mut series = vec![Series {
        label: "fixed h, ladder (95% CI)".into(),
        points: stage(1),
    }];
    let s2 = stage(2);
    if !s2.is_empty() {
        series.push(Series {
            label: "fixed h, refinement (independent paths)".into(),
            points: s2,
        });
    }
    series.push(Series {
        label: format!("target E = {e:.1e}"),
        points: vec![(hmin, e, e, e), (hmax, e, e, e)],
    });
    // The chosen step as a vertical line across the plotted errors, its CI as the middle bar.
    let errs = r.levels.iter().map(|v| v.error).filter(|e| e.is_finite() && *e > 0.0);
    let (ylo, yhi) = errs.fold((e, e), |(a, b), y| (a.min(y), b.max(y)));
    let h = r.h_recommended;
    series.push(Series {
        label: format!("recommended h = {h:.3e} (n = {})", r.steps_recommended),
        points: vec![(h, ylo, ylo, ylo), (h, r.error, r.ci_low, r.ci_high), (h, yhi, yhi, yhi)],
    });
    let ad: Vec<(f64, f64, f64, f64)> = r
        .probes
        .iter()
        .filter(|p| p.h_mean.is_finite())
        .map(|p| {
            let (e, lo, hi) = pt(p.error, p.se, p.ci_high);
            (p.h_mean, e, lo, hi)
        })
        .collect();
    if !ad.is_empty() {
        series.push(Series {
            label: "adaptive, at its mean step".into(),
            points: ad,
        });
    }
    plot::loglog(
        &out.join("dt.svg"),
        &LogLog {
            title: format!("dt: {} {} ({} error, {})", r.problem.name, r.config.scheme, r.config.kind.name(), r.config.observable.name()),
            x_label: "step size h".into(),
            y_label: "error (bars: 95% CI)".into(),
            series,
            slopes: Vec::new(),
        },
    )
}

/// Header of `work_precision_adaptive.csv`.
pub const WP_ADAPTIVE_HEADER: &[&str] = &[
    "scheme",
    "estimator",
    "tol",
    "error",
    "ci_low",
    "ci_high",
    "seconds_median",
    "seconds_iqr",
    "drift_evals",
    "accepted",
    "rejected",
    "rejection_rate",
    "h_mean",
    "h_smallest",
    "paths",
    "failed",
    "repeats",
];

/// `work_precision.csv`, `work_precision_adaptive.csv`, `calibration.csv` and the two
/// work–precision figures of `jetsde work-precision --adaptive`.
pub fn adaptive_wp(out: &Path, r: &AdaptiveWp, schemes: &[SchemeName], timing_paths: usize) -> Result<()> {
    let mut wp = CsvOut::create(out.join("work_precision.csv"), super::WP_HEADER)?;
    super::wp_rows(&mut wp, &r.fixed, &r.fixed_timings, timing_paths)?;
    wp.finish()?;
    let mut ad = CsvOut::create(out.join("work_precision_adaptive.csv"), WP_ADAPTIVE_HEADER)?;
    for p in &r.adaptive {
        ad.row([
            p.scheme.clone(),
            p.estimator.clone(),
            num(p.tol),
            num(p.error),
            num(p.ci_low),
            num(p.ci_high),
            num(p.seconds_median),
            num(p.seconds_iqr),
            num(p.drift_evals),
            num(p.accepted),
            num(p.rejected),
            num(p.rejection_rate),
            num(p.h_mean),
            num(p.h_smallest),
            p.paths.to_string(),
            p.failed.to_string(),
            p.repeats.to_string(),
        ])?;
    }
    ad.finish()?;
    let mut cal = CsvOut::create(out.join("calibration.csv"), super::ORDERS_HEADER)?;
    super::order_rows(&mut cal, &r.calibration)?;
    cal.finish()?;
    for (x_label, file, evals) in [
        ("run time per path (s, median)", "work_precision.svg", false),
        ("drift evaluations per path", "work_precision_evals.svg", true),
    ] {
        let mut series = Vec::new();
        for &s in schemes {
            let name = s.to_string();
            let fixed: Vec<(f64, f64, f64, f64)> = r
                .fixed
                .iter()
                .filter(|p| p.scheme == name)
                .filter_map(|p| {
                    let x = if evals {
                        Some(p.drift_evals as f64)
                    } else {
                        r.fixed_timings.iter().find(|t| t.scheme == name && t.steps == p.steps).map(|t| t.seconds_median)
                    };
                    x.map(|x| (x, p.error, p.ci_low, p.ci_high))
                })
                .collect();
            series.push(Series { label: format!("{name} fixed h"), points: fixed });
            let adaptive: Vec<(f64, f64, f64, f64)> = r
                .adaptive
                .iter()
                .filter(|p| p.scheme == name)
                .map(|p| (if evals { p.drift_evals } else { p.seconds_median }, p.error, p.ci_low, p.ci_high))
                .collect();
            let est = r.adaptive.iter().find(|p| p.scheme == name).map(|p| p.estimator.clone()).unwrap_or_default();
            series.push(Series { label: format!("{name} adaptive ({est})"), points: adaptive });
        }
        plot::loglog(
            &out.join(file),
            &LogLog {
                title: format!("work-precision, fixed vs adaptive: {}", r.problem.name),
                x_label: x_label.into(),
                y_label: "strong error E|X(T) - X_ref(T)| (bars: 95% CI)".into(),
                series,
                slopes: Vec::new(),
            },
        )?;
    }
    Ok(())
}

/// Extra columns of the jet's `dt.csv`, after [`DT_HEADER`] (one row per observable).
pub const JET_DT_EXTRA: &[&str] = &[
    "error_kind",
    "unit",
    "abs_error",
    "adaptive_scheme",
    "adaptive_abs_error",
    "reference",
    "reference_dt",
    "reference_check",
    "verify_paths",
    "verify_seed",
    "verify_error",
    "verify_ci_high",
    "verify_meets",
    "verify_adaptive_error",
    "verify_adaptive_ci_high",
    "verify_adaptive_meets",
    "verify_ci_meets",
    "verify_adaptive_ci_meets",
];

/// The step of a point: h (fixed) or the tolerance (adaptive).
pub fn step_value(p: &JetPoint) -> f64 {
    match p.stepping {
        Stepping::Fixed(h) | Stepping::Adaptive(h) => h,
    }
}

/// A cell of a row of `dt_levels.csv` or `dt_adaptive.csv`: one (point, observable) pair.
#[derive(Debug, Clone, Copy)]
enum PointCol {
    /// The step `h` (fixed) or the tolerance (adaptive).
    Step,
    /// Mean steps per path, rounded to a whole number.
    StepsWhole,
    Steps,
    Rejected,
    HMean,
    Error,
    Se,
    CiLow,
    CiHigh,
    AbsError,
    Tol,
    Meets,
    Observable,
    Unit,
    Scheme,
    Stage,
    Failed,
    DriftEvals,
    /// Every observable of the point meets its tolerance.
    PointMeets,
    SecondsMedian,
    Paths,
}

/// `dt_levels.csv`: the fixed-step ladder, then the fixed-step verification.
const LEVEL_COLS: &[(&str, PointCol)] = {
    use PointCol::*;
    &[
        ("stage", Stage), ("steps", StepsWhole), ("h", Step), ("error", Error), ("se", Se), ("ci_high", CiHigh), ("meets", Meets), ("diverged", Failed),
        ("drift_evals", DriftEvals), ("target", Observable), ("scheme", Scheme), ("ci_low", CiLow), ("tol", Tol), ("abs_error", AbsError), ("unit", Unit),
        ("level_meets", PointMeets), ("seconds_median", SecondsMedian), ("paths", Paths),
    ]
};

/// `dt_adaptive.csv`: the tolerance probes, then the adaptive verification. (Its `tol` is the
/// controller's tolerance, `target` the observable's.)
const ADAPTIVE_COLS: &[(&str, PointCol)] = {
    use PointCol::*;
    &[
        ("tol", Step), ("error", Error), ("se", Se), ("ci_high", CiHigh), ("meets", Meets), ("failed", Failed), ("drift_evals", DriftEvals), ("accepted", Steps),
        ("rejected", Rejected), ("h_mean", HMean), ("observable", Observable), ("scheme", Scheme), ("stage", Stage), ("ci_low", CiLow), ("target", Tol),
        ("abs_error", AbsError), ("unit", Unit), ("probe_meets", PointMeets), ("seconds_median", SecondsMedian), ("paths", Paths),
    ]
};

fn point_cell(col: PointCol, p: &JetPoint, s: &jdt::ErrorStat) -> String {
    match col {
        PointCol::Step => num(step_value(p)),
        PointCol::StepsWhole => format!("{:.0}", p.steps),
        PointCol::Steps => num(p.steps),
        PointCol::Rejected => num(p.rejected),
        PointCol::HMean => num(p.h_mean),
        PointCol::Error => num(s.error),
        PointCol::Se => num(s.se),
        PointCol::CiLow => num(s.ci_low),
        PointCol::CiHigh => num(s.ci_high),
        PointCol::AbsError => num(s.abs_error),
        PointCol::Tol => num(s.tol),
        PointCol::Meets => s.meets.to_string(),
        PointCol::Observable => s.observable.name().into(),
        PointCol::Unit => s.observable.unit().into(),
        PointCol::Scheme => p.scheme.clone(),
        PointCol::Stage => p.stage.to_string(),
        PointCol::Failed => p.failed.to_string(),
        PointCol::DriftEvals => num(p.drift_evals),
        PointCol::PointMeets => p.meets.to_string(),
        PointCol::SecondsMedian => num(p.seconds_median),
        PointCol::Paths => p.paths.to_string(),
    }
}

/// Writes `path`: header and cells from `cols`, one row per (point, observable) of `points`.
fn point_rows<'a>(path: &Path, cols: &[(&str, PointCol)], points: impl Iterator<Item = &'a JetPoint>) -> Result<()> {
    let header: Vec<&str> = cols.iter().map(|&(name, _)| name).collect();
    let mut f = CsvOut::create(path, &header)?;
    for p in points {
        for s in &p.stats {
            f.row(cols.iter().map(|&(_, c)| point_cell(c, p, s)))?;
        }
    }
    f.finish()
}

/// `dt.csv`, `dt_levels.csv`, `dt_adaptive.csv` and `dt.svg` of `jetsde dt --scene`.
pub fn scene_dt(out: &Path, r: &JetDtResult) -> Result<()> {
    let header: Vec<&str> = DT_HEADER.iter().chain(JET_DT_EXTRA).copied().collect();
    let mut c = CsvOut::create(out.join("dt.csv"), &header)?;
    let cfg = &r.config;
    let rec = r.recommended_point();
    let ch = r.chosen_point();
    let vf = r.verify.iter().find(|p| matches!(p.stepping, Stepping::Fixed(_)));
    let va = r.verify.iter().find(|p| matches!(p.stepping, Stepping::Adaptive(_)));
    let nan = f64::NAN;
    for &(o, tol) in &cfg.runs.targets {
        let st = |p: Option<&JetPoint>| p.and_then(|p| p.stat(o).copied());
        let (s, sa, svf, sva) = (st(rec), st(ch), st(vf), st(va));
        let check = r.reference.check.iter().find(|c| c.0 == o).map_or(nan, |c| c.1);
        c.row([
            cfg.scheme.to_string(),
            num(rec.map_or(nan, step_value)),
            rec.map_or(String::new(), |p| format!("{:.0}", p.steps)),
            num(s.map_or(nan, |s| s.error)),
            num(s.map_or(nan, |s| s.ci_low)),
            num(s.map_or(nan, |s| s.ci_high)),
            num(tol),
            num(ch.map_or(nan, step_value)),
            num(sa.map_or(nan, |s| s.error)),
            num(sa.map_or(nan, |s| s.ci_high)),
            num(rec.map_or(nan, |p| p.drift_evals)),
            num(ch.map_or(nan, |p| p.drift_evals)),
            if cfg.runs.weak { "weak" } else { "strong" }.into(),
            o.name().into(),
            cfg.runs.paths.to_string(),
            cfg.runs.seed.to_string(),
            "relative".into(),
            o.unit().into(),
            num(s.map_or(nan, |s| s.abs_error)),
            cfg.adaptive_scheme.map(|s| s.to_string()).unwrap_or_default(),
            num(sa.map_or(nan, |s| s.abs_error)),
            cfg.runs.reference.to_string(),
            num(cfg.runs.reference_dt),
            num(check),
            cfg.verify.to_string(),
            cfg.verify_seed.to_string(),
            num(svf.map_or(nan, |s| s.error)),
            num(svf.map_or(nan, |s| s.ci_high)),
            // Verified: the independent mean error is within the tolerance (the selection's CI
            // puts the true error below it with 97.5 % confidence); `*_ci_meets`: the stricter
            // independent CI upper end.
            svf.map_or(String::new(), |s| (s.error <= tol).to_string()),
            num(sva.map_or(nan, |s| s.error)),
            num(sva.map_or(nan, |s| s.ci_high)),
            sva.map_or(String::new(), |s| (s.error <= tol).to_string()),
            svf.map_or(String::new(), |s| s.meets.to_string()),
            sva.map_or(String::new(), |s| s.meets.to_string()),
        ])?;
    }
    c.finish()?;
    let fixed = r.verify.iter().filter(|p| matches!(p.stepping, Stepping::Fixed(_)));
    point_rows(&out.join("dt_levels.csv"), LEVEL_COLS, r.levels.iter().chain(fixed))?;
    let adaptive = r.verify.iter().filter(|p| matches!(p.stepping, Stepping::Adaptive(_)));
    point_rows(&out.join("dt_adaptive.csv"), ADAPTIVE_COLS, r.probes.iter().chain(adaptive))?;
    // Error against h, one curve per observable, the chosen step marked.
    let mut series = Vec::new();
    let hs: Vec<f64> = r.levels.iter().map(step_value).collect();
    let (hmin, hmax) = hs.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &h| (a.min(h), b.max(h)));
    let all_err = r.levels.iter().chain(&r.probes).flat_map(|p| p.stats.iter().map(|s| s.error)).filter(|e| e.is_finite() && *e > 0.0);
    let (mut ylo, mut yhi) = all_err.fold((f64::INFINITY, 0.0f64), |(a, b), y| (a.min(y), b.max(y)));
    for &(o, tol) in &cfg.runs.targets {
        ylo = ylo.min(tol);
        yhi = yhi.max(tol);
        let pts = r.levels.iter().filter_map(|p| p.stat(o).map(|s| (step_value(p), s.error, s.ci_low, s.ci_high))).collect();
        series.push(Series { label: format!("{} {}, fixed h (95% t-CI)", cfg.scheme, o.name()), points: pts });
        series.push(Series { label: format!("tolerance {} = {tol:.1e}", o.name()), points: vec![(hmin, tol, tol, tol), (hmax, tol, tol, tol)] });
        let mut ad: Vec<(f64, f64, f64, f64)> =
            r.probes.iter().filter(|p| p.h_mean.is_finite() && p.h_mean > 0.0).filter_map(|p| p.stat(o).map(|s| (p.h_mean, s.error, s.ci_low, s.ci_high))).collect();
        // Probes come in search order; the curve runs along the mean step.
        ad.sort_by(|a, b| a.0.total_cmp(&b.0));
        if !ad.is_empty() {
            let name = cfg.adaptive_scheme.map(|s| s.to_string()).unwrap_or_default();
            series.push(Series { label: format!("{name} adaptive {}, at its mean step", o.name()), points: ad });
        }
    }
    if let Some(p) = rec {
        let h = step_value(p);
        let (lo, hi) = p.stats.iter().fold((f64::INFINITY, 0.0f64), |(a, b), s| (a.min(s.error), b.max(s.ci_high)));
        series.push(Series {
            label: format!("recommended h = {h:.3e} s"),
            points: vec![(h, ylo, ylo, ylo), (h, lo.max(ylo), lo.max(ylo), hi.min(yhi)), (h, yhi, yhi, yhi)],
        });
    }
    plot::loglog(
        &out.join("dt.svg"),
        &LogLog {
            title: format!("dt: {} (relative error of t_first, lambda vs reference)", cfg.scheme),
            x_label: "step size h (s)".into(),
            y_label: "relative error (bars: 95% t-CI)".into(),
            series,
            slopes: Vec::new(),
        },
    )
}

/// `work_precision.csv` (and `work_precision_adaptive.csv` when `adaptive`) and the two
/// figures of `jetsde work-precision --scene`.
pub fn scene_wp(out: &Path, r: &JetWp, schemes: &[SchemeName], adaptive: bool, scene_name: &str) -> Result<()> {
    let rows = |file: &str, pts: &[JetPoint]| -> Result<()> {
        let mut c = CsvOut::create(
            out.join(file),
            &[
                "scheme", "h", "tol", "error", "ci_low", "ci_high", "seconds_median", "seconds_iqr", "drift_evals", "steps", "paths", "repeats", "observable", "error_kind",
                "abs_error", "unit", "rejected", "h_mean", "failed",
            ],
        )?;
        for p in pts {
            let (h, tol) = match p.stepping {
                Stepping::Fixed(h) => (h, f64::NAN),
                Stepping::Adaptive(t) => (f64::NAN, t),
            };
            for s in &p.stats {
                c.row([
                    p.scheme.clone(),
                    num(h),
                    num(tol),
                    num(s.error),
                    num(s.ci_low),
                    num(s.ci_high),
                    num(p.seconds_median),
                    num(p.seconds_iqr),
                    num(p.drift_evals),
                    num(p.steps),
                    p.paths.to_string(),
                    "1".into(),
                    s.observable.name().into(),
                    "relative".into(),
                    num(s.abs_error),
                    s.observable.unit().into(),
                    num(p.rejected),
                    num(p.h_mean),
                    p.failed.to_string(),
                ])?;
            }
        }
        c.finish()
    };
    rows("work_precision.csv", &r.fixed)?;
    if adaptive {
        rows("work_precision_adaptive.csv", &r.adaptive)?;
    }
    for (x_label, file, evals) in [("CPU seconds per path (median)", "work_precision.svg", false), ("drift evaluations per path", "work_precision_evals.svg", true)] {
        let mut series = Vec::new();
        for s in schemes {
            let name = s.to_string();
            for &(o, _) in &r.config.runs.targets {
                for (kind, pts) in [("fixed h", &r.fixed), ("adaptive", &r.adaptive)] {
                    let v: Vec<(f64, f64, f64, f64)> = pts
                        .iter()
                        .filter(|p| p.scheme == name)
                        .filter_map(|p| p.stat(o).map(|st| (if evals { p.drift_evals } else { p.seconds_median }, st.error, st.ci_low, st.ci_high)))
                        .collect();
                    if !v.is_empty() {
                        series.push(Series { label: format!("{name} {kind}: {}", o.name()), points: v });
                    }
                }
            }
        }
        plot::loglog(
            &out.join(file),
            &LogLog {
                title: format!("work-precision: {} (first-hit observables)", scene_name),
                x_label: x_label.into(),
                y_label: "relative error vs reference (bars: 95% t-CI)".into(),
                series,
                slopes: Vec::new(),
            },
        )?;
    }
    Ok(())
}

/// `meta.json` of `jetsde dt --problem`: the study's configuration, reference, notes, the
/// selection criterion, and the run's facts (`seconds` of wall time).
pub fn dt_meta(out: &Path, r: &DtResult, seconds: f64) -> Result<()> {
    let meta = serde_json::json!({
        "command": "dt",
        "problem": r.problem,
        "config": r.config,
        "reference": r.reference,
        "reference_check": r.reference_check,
        "notes": r.notes,
        "criterion": "largest fixed h whose 95 % CI upper end of the error is <= target (every finer ladder level too); \
                      adaptive: largest tolerance probed with the same property, on the same paths",
        "run": run_facts(seconds),
    });
    write_json(out.join("meta.json"), &meta)
}

/// `meta.json` of `jetsde work-precision --adaptive` (`estimator` as the user named it).
pub fn adaptive_wp_meta(out: &Path, r: &AdaptiveWp, cfg: &AdaptiveWpConfig, estimator: &str, seconds: f64) -> Result<()> {
    let meta = serde_json::json!({
        "command": "work-precision",
        "adaptive": true,
        "problem": r.problem,
        "schemes": cfg.schemes,
        "steps": cfg.steps,
        "tols": cfg.tols,
        "estimator": estimator,
        "paths": cfg.paths,
        "timing_paths": cfg.timing_paths,
        "repeats": cfg.repeats,
        "seconds": "per path, single thread, median of the repeats after one warm-up",
        "seed": cfg.seed,
        "reference": r.reference,
        "reference_check": r.reference_check,
        "pi_controller": cfg.adaptive.pi,
        "same_paths": "adaptive runs bridge inside the fixed runs' Brownian tree (same lattice values, exact bridge in between)",
        "run": run_facts(seconds),
    });
    write_json(out.join("meta.json"), &meta)
}

/// `meta.json` of `jetsde dt --scene` on the scene `sc` read from `file`.
pub fn scene_dt_meta(out: &Path, r: &JetDtResult, file: &str, sc: &Scene, seconds: f64) -> Result<()> {
    let meta = serde_json::json!({
        "command": "dt",
        "scene": file,
        "scene_name": sc.spec.name,
        "conventions": sc.conventions,
        "config": r.config,
        "error": "relative: |q_h - q_ref| / |q_ref| per path, mean over paths; abs_error in the observable's unit",
        "interval": "Student t: mean ± t_{0.975, M-1} s/sqrt(M) over the M paths",
        "reference": r.reference,
        "verify_reference": r.verify_reference,
        "outputs": "the scene's [outputs] are dropped (first-hit runs)",
        "criterion": "largest ladder step whose 95 % CI upper end is <= the tolerance for every observable, every finer ladder step too; \
                      adaptive: largest tolerance probed with the same property, on the same paths; verify: the same on independent paths",
        "notes": r.notes,
        "run": run_facts(seconds),
    });
    write_json(out.join("meta.json"), &meta)
}

/// `meta.json` of `jetsde work-precision --scene` on the scene `sc` read from `file`.
pub fn scene_wp_meta(out: &Path, r: &JetWp, file: &str, sc: &Scene, seconds: f64) -> Result<()> {
    let meta = serde_json::json!({
        "command": "work-precision",
        "scene": file,
        "scene_name": sc.spec.name,
        "config": r.config,
        "reference": r.reference,
        "error": "relative: |q_h - q_ref| / |q_ref| per path, mean over paths, Student t 95 % interval",
        "seconds": "CPU time of the worker thread per path (one timed run per path), median and IQR over the paths",
        "same_paths": "every run of path p (fixed, adaptive, reference) draws from one exact Brownian tree",
        "notes": r.notes,
        "run": run_facts(seconds),
    });
    write_json(out.join("meta.json"), &meta)
}
