//! Work–precision (methods.md §3.4): for each scheme and step, run time per path (median and
//! interquartile range of repeated timed runs, warm-up excluded) on the same paths as the
//! error study, and the drift-evaluation count.
//!
//! Timing runs on the calling thread only (single-threaded, as the methodology asks), and
//! includes the Brownian tree's RNG and bridge cost; no I/O happens inside the timed region.
//!
//! [`adaptive_study`] puts adaptive runs (PI control on an embedded or step-doubling estimate,
//! a tolerance ladder) next to the fixed steps *on the same paths* — the adaptive runs bridge
//! inside the fixed runs' tree — with errors, drift evaluations, rejection rates and timings,
//! and the calibration of the error against the tolerance.

use std::time::Instant;

use super::fit::{self, OrderFit, percentile};
use super::strong::SamePaths;
use super::{AdaptiveConfig, AdaptiveRunner, AdaptiveStats, Progress, ReferenceCheck, Runner, StrongPoint, dist, mean_se, noise_keys};
use crate::brownian::{BridgedTree, BrownianTree, TreeSpec, rng::trajectory_key};
use crate::catalogue::{ProblemInfo, TestProblem};
use crate::error::{Error, Result};
use crate::scheme::SchemeName;

/// Configuration of the timed runs.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TimingConfig {
    /// Schemes.
    pub schemes: Vec<SchemeName>,
    /// Step counts.
    pub steps: Vec<u64>,
    /// Paths per timed run (the first paths of the error study: same trajectory keys).
    pub paths: usize,
    /// Seed (must equal the error study's to time the same paths).
    pub seed: u64,
    /// Timed repetitions (at least 5 for a meaningful median).
    pub repeats: usize,
    /// Untimed warm-up runs before the timed ones.
    pub warmup: usize,
}

/// Timing of one (scheme, step) point.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Timing {
    /// Scheme.
    pub scheme: String,
    /// Step count.
    pub steps: u64,
    /// Step size.
    pub h: f64,
    /// Median over repetitions of the seconds per path.
    pub seconds_median: f64,
    /// Interquartile range of the seconds per path.
    pub seconds_iqr: f64,
    /// Drift evaluations per path (counted by the solve loop).
    pub drift_evals: u64,
    /// Repetitions timed.
    pub repeats: usize,
}

/// Time every (scheme, step) of `cfg`.
pub fn time_runs<P: TestProblem>(problem: &P, cfg: &TimingConfig) -> Result<Vec<Timing>> {
    if cfg.repeats == 0 || cfg.paths == 0 {
        return Err(Error::invalid("timing repeats/paths", format!("{}/{}", cfg.repeats, cfg.paths), "need at least one of each"));
    }
    let info = problem.info();
    let x0 = problem.x0();
    let keys = noise_keys(problem);
    let mut x = x0.clone();
    let mut out = Vec::new();
    for &s in &cfg.schemes {
        let mut runner = Runner::new(problem, s, info.name)?;
        for &n in &cfg.steps {
            let spec = TreeSpec::for_step_counts(0.0, info.t_end, &[n], 0)?;
            let mut samples = Vec::with_capacity(cfg.repeats);
            let mut evals = 0;
            for rep in 0..cfg.warmup + cfg.repeats {
                let start = Instant::now();
                let mut total = 0;
                for p in 0..cfg.paths {
                    let mut path = BrownianTree::new(spec, trajectory_key(cfg.seed, p as u64), &keys)?;
                    match runner.run(problem, &mut path, &x0, info.t_end, n, &mut x) {
                        Ok(st) => total += st.drift_evals,
                        Err(Error::Diverged { .. }) => {}
                        Err(e) => return Err(e),
                    }
                }
                let secs = start.elapsed().as_secs_f64() / cfg.paths as f64;
                std::hint::black_box(&x);
                if rep >= cfg.warmup {
                    samples.push(secs);
                }
                evals = total / cfg.paths as u64;
            }
            samples.sort_by(|a, b| a.total_cmp(b));
            out.push(Timing {
                scheme: s.to_string(),
                steps: n,
                h: info.t_end / n as f64,
                seconds_median: percentile(&samples, 0.5),
                seconds_iqr: percentile(&samples, 0.75) - percentile(&samples, 0.25),
                drift_evals: evals,
                repeats: cfg.repeats,
            });
        }
    }
    Ok(out)
}

// ---------------------------------------------------------------------------------------------
// Adaptive against fixed steps, on the same paths
// ---------------------------------------------------------------------------------------------

/// Configuration of an adaptive-versus-fixed work–precision study.
#[derive(Debug, Clone, serde::Serialize)]
pub struct AdaptiveWpConfig {
    /// Schemes (each run with fixed steps and adaptively).
    pub schemes: Vec<SchemeName>,
    /// Fixed step counts.
    pub steps: Vec<u64>,
    /// Adaptive tolerances (`atol = rtol = tol`).
    pub tols: Vec<f64>,
    /// Paths of the error study.
    pub paths: usize,
    /// Seed.
    pub seed: u64,
    /// Adaptive settings (estimator, PI controller, step budget).
    pub adaptive: AdaptiveConfig,
    /// Reference scheme for problems without a pathwise exact solution (default: the
    /// highest-order compatible scheme).
    pub reference_scheme: Option<SchemeName>,
    /// `h_ref = h_min / reference_factor` (16, as in the strong study).
    pub reference_factor: u64,
    /// Paths on which the reference is checked against `h_ref/2`.
    pub reference_check_paths: usize,
    /// Paths per timed run (the error study's first paths); 0 = no timing.
    pub timing_paths: usize,
    /// Timed repetitions.
    pub repeats: usize,
    /// Untimed warm-up runs.
    pub warmup: usize,
}

impl AdaptiveWpConfig {
    /// Defaults: 5 timed repetitions of 50 paths after one warm-up, reference factor 16.
    pub fn new(schemes: Vec<SchemeName>, steps: Vec<u64>, tols: Vec<f64>, paths: usize, seed: u64) -> Self {
        AdaptiveWpConfig {
            schemes,
            steps,
            tols,
            paths,
            seed,
            adaptive: AdaptiveConfig::default(),
            reference_scheme: None,
            reference_factor: 16,
            reference_check_paths: 50,
            timing_paths: 50,
            repeats: 5,
            warmup: 1,
        }
    }
}

/// One (scheme, tolerance) point of the adaptive runs.
#[derive(Debug, Clone, serde::Serialize)]
pub struct AdaptivePoint {
    /// Scheme.
    pub scheme: String,
    /// Estimator used (`embedded` or `doubling`).
    pub estimator: String,
    /// Tolerance.
    pub tol: f64,
    /// Mean strong error `E‖X_tol(T) − X_ref(T)‖` (∞ if any path failed).
    pub error: f64,
    /// Standard error of the mean error.
    pub se: f64,
    /// 95 % CI, lower end (`error − 1.96 SE`).
    pub ci_low: f64,
    /// Upper end.
    pub ci_high: f64,
    /// RMS error over the finite paths.
    pub rms: f64,
    /// Paths with a finite error.
    pub paths: usize,
    /// Paths whose solve failed (step size too small, step budget, divergence).
    pub failed: usize,
    /// Mean drift evaluations per path (rejected steps and the initial-step rule included).
    pub drift_evals: f64,
    /// Mean accepted steps per path.
    pub accepted: f64,
    /// Mean rejected steps per path.
    pub rejected: f64,
    /// Rejected / (accepted + rejected).
    pub rejection_rate: f64,
    /// Mean step `T / accepted`.
    pub h_mean: f64,
    /// Smallest accepted step over all paths.
    pub h_smallest: f64,
    /// Median seconds per path (NaN when not timed).
    pub seconds_median: f64,
    /// Interquartile range of the seconds per path.
    pub seconds_iqr: f64,
    /// Timed repetitions.
    pub repeats: usize,
}

/// Result of [`adaptive_study`].
#[derive(Debug, Clone, serde::Serialize)]
pub struct AdaptiveWp {
    /// Problem.
    pub problem: ProblemInfo,
    /// Configuration.
    pub config: AdaptiveWpConfig,
    /// Reference description.
    pub reference: String,
    /// Reference check (fine references only).
    pub reference_check: Option<ReferenceCheck>,
    /// Fixed-step points (same numbers as [`super::strong::run`] with the same steps, paths,
    /// seed and reference: the same tree, the same reference).
    pub fixed: Vec<StrongPoint>,
    /// Fixed-step timings.
    pub fixed_timings: Vec<Timing>,
    /// Adaptive points, scheme-major, tolerances in the given order.
    pub adaptive: Vec<AdaptivePoint>,
    /// Calibration per scheme: the slope of the adaptive error against `tol` (WLS in
    /// log–log with its 95 % interval; methods.md §2.2 expects ≈ 1 for E1 on 1.5 schemes).
    pub calibration: Vec<OrderFit>,
}

struct PathOut {
    fixed: Vec<Vec<f64>>,
    adaptive: Vec<Vec<(f64, AdaptiveStats)>>,
    check: Option<f64>,
}

/// Whether an error ends one adaptive path (counted as failed) rather than the study.
fn path_failure(e: &Error) -> bool {
    matches!(e, Error::Diverged { .. } | Error::StepSizeTooSmall { .. } | Error::MaxSteps { .. } | Error::NewtonFailed { .. })
}

/// Adaptive against fixed steps on the same paths (methods.md §3.4): per path one reference
/// (exact solution or fine fixed run on the path's tree), every fixed step count and every
/// tolerance; then timings on the first `timing_paths` paths (single thread, median of
/// `repeats`). The adaptive runs use a [`BridgedTree`] over the very tree of the fixed runs,
/// so they see the same path at every lattice point and its exact bridge in between.
pub fn adaptive_study<P: TestProblem>(problem: &P, cfg: &AdaptiveWpConfig, progress: &Progress) -> Result<AdaptiveWp> {
    use rayon::prelude::*;
    let info = problem.info();
    if cfg.paths < 2 {
        return Err(Error::invalid("paths", cfg.paths, "need at least 2"));
    }
    if cfg.schemes.is_empty() {
        return Err(Error::invalid("schemes", "", "name at least one scheme"));
    }
    if cfg.tols.is_empty() || cfg.tols.iter().any(|t| !(*t > 0.0 && t.is_finite())) {
        return Err(Error::invalid("tols", format!("{:?}", cfg.tols), "give positive finite tolerances, e.g. 1e-2,1e-3,1e-4"));
    }
    let mut steps = cfg.steps.clone();
    steps.sort_unstable();
    steps.dedup();
    if steps.is_empty() || steps[0] == 0 {
        return Err(Error::invalid("steps", format!("{:?}", cfg.steps), "give positive step counts"));
    }
    for &s in &cfg.schemes {
        crate::scheme::build(problem, s, info.name)?;
        cfg.adaptive.estimator.resolve(s)?;
    }
    cfg.adaptive.pi.validate()?;
    // The strong study's reference and tree: the same counts give the same lattice and the
    // same paths.
    let sp = SamePaths::new(problem, &steps, cfg.reference_scheme, cfg.reference_factor)?;
    let (x0, t_end, spec, keys) = (sp.x0.clone(), sp.t_end, sp.spec, &sp.keys);
    let reference = sp.reference.clone();
    let (ns, nt) = (cfg.schemes.len(), cfg.tols.len());

    progress.phase(cfg.paths as u64, format!("adaptive {}", info.name));
    let results: Vec<Result<PathOut>> = (0..cfg.paths)
        .into_par_iter()
        .map(|p| {
            let key = trajectory_key(cfg.seed, p as u64);
            let mut path = BrownianTree::new(spec, key, keys)?;
            let (mut x, mut xref) = (vec![0.0; x0.len()], vec![0.0; x0.len()]);
            let check = sp.reference(problem, &mut path, p < cfg.reference_check_paths, &mut xref, &mut x)?;
            let fixed = sp.fixed_errors(problem, &mut path, &cfg.schemes, &steps, &xref, &mut x)?;
            let mut bpath = BridgedTree::new(spec, key, keys)?;
            let mut adaptive = vec![Vec::with_capacity(nt); ns];
            for (si, &s) in cfg.schemes.iter().enumerate() {
                let mut r = AdaptiveRunner::new(problem, s, info.name, cfg.tols[0], cfg.adaptive)?;
                for &tol in &cfg.tols {
                    r.set_tol(tol)?;
                    adaptive[si].push(match r.run(problem, &mut bpath, &x0, t_end, &mut x) {
                        Ok(st) => (dist(&x, &xref), st),
                        Err(e) if path_failure(&e) => (f64::INFINITY, AdaptiveStats::default()),
                        Err(e) => return Err(e),
                    });
                }
            }
            progress.inc(1);
            Ok(PathOut { fixed, adaptive, check })
        })
        .collect();
    let results: Vec<PathOut> = results.into_iter().collect::<Result<_>>()?;

    // Fixed points, reduced in path order exactly as the strong study does.
    let mut fixed = Vec::new();
    let mut min_error = f64::INFINITY;
    for (si, &s) in cfg.schemes.iter().enumerate() {
        let evals = crate::scheme::build(problem, s, info.name)?.drift_evals_per_step() as u64;
        for (k, &n) in steps.iter().enumerate() {
            let all: Vec<f64> = results.iter().map(|r| r.fixed[si][k]).collect();
            let finite: Vec<f64> = all.iter().copied().filter(|e| e.is_finite()).collect();
            let diverged = cfg.paths - finite.len();
            let (mean, se) = if diverged == 0 { mean_se(&finite) } else { (f64::INFINITY, f64::NAN) };
            let rms = (finite.iter().map(|e| e * e).sum::<f64>() / finite.len().max(1) as f64).sqrt();
            if mean.is_finite() {
                min_error = min_error.min(mean);
            }
            let (median, q05, q95, max, max_path) = super::strong::spread(&all);
            fixed.push(StrongPoint {
                scheme: s.to_string(),
                steps: n,
                h: t_end / n as f64,
                error: mean,
                se,
                ci_low: mean - 1.96 * se,
                ci_high: mean + 1.96 * se,
                rms,
                paths: finite.len(),
                diverged,
                drift_evals: evals * n,
                median,
                q05,
                q95,
                max,
                max_path,
                heavy_tail: max > super::strong::HEAVY_TAIL_RATIO * median,
            });
        }
    }
    let mut adaptive = Vec::new();
    let mut calibration = Vec::new();
    for (si, &s) in cfg.schemes.iter().enumerate() {
        let est = cfg.adaptive.estimator.resolve(s)?;
        let mut pts = Vec::new();
        for (ti, &tol) in cfg.tols.iter().enumerate() {
            let col: Vec<&(f64, AdaptiveStats)> = results.iter().map(|r| &r.adaptive[si][ti]).collect();
            let ok: Vec<&(f64, AdaptiveStats)> = col.iter().copied().filter(|c| c.0.is_finite()).collect();
            let failed = cfg.paths - ok.len();
            let errs: Vec<f64> = ok.iter().map(|c| c.0).collect();
            let (mean, se) = if failed == 0 { mean_se(&errs) } else { (f64::INFINITY, f64::NAN) };
            let rms = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len().max(1) as f64).sqrt();
            if mean.is_finite() {
                min_error = min_error.min(mean);
            }
            let n = ok.len().max(1) as f64;
            let evals = ok.iter().map(|c| c.1.solve.drift_evals as f64).sum::<f64>() / n;
            let acc = ok.iter().map(|c| c.1.solve.accepted as f64).sum::<f64>() / n;
            let rej = ok.iter().map(|c| c.1.solve.rejected as f64).sum::<f64>() / n;
            pts.push(AdaptivePoint {
                scheme: s.to_string(),
                estimator: est.name().to_string(),
                tol,
                error: mean,
                se,
                ci_low: mean - 1.96 * se,
                ci_high: mean + 1.96 * se,
                rms,
                paths: ok.len(),
                failed,
                drift_evals: evals,
                accepted: acc,
                rejected: rej,
                rejection_rate: if acc + rej > 0.0 { rej / (acc + rej) } else { f64::NAN },
                h_mean: t_end / acc,
                h_smallest: ok.iter().map(|c| c.1.controller.h_smallest).fold(f64::INFINITY, f64::min),
                seconds_median: f64::NAN,
                seconds_iqr: f64::NAN,
                repeats: 0,
            });
        }
        let tl: Vec<f64> = pts.iter().map(|p| p.tol).collect();
        let el: Vec<f64> = pts.iter().map(|p| p.error).collect();
        let sl: Vec<f64> = pts.iter().map(|p| p.se).collect();
        calibration.push(match fit::wls(&tl, &el, &sl) {
            Some(l) => OrderFit {
                scheme: s.to_string(),
                target: "error vs tol".into(),
                order: l.slope,
                ci_low: l.slope - l.half_width,
                ci_high: l.slope + l.half_width,
                se: l.se,
                constant: l.intercept.exp(),
                boot_low: None,
                boot_high: None,
                expected: None,
                h_used: tl.clone(),
                dropped: Vec::new(),
            },
            None => OrderFit {
                scheme: s.to_string(),
                target: "error vs tol".into(),
                order: f64::NAN,
                ci_low: f64::NAN,
                ci_high: f64::NAN,
                se: f64::NAN,
                constant: f64::NAN,
                boot_low: None,
                boot_high: None,
                expected: None,
                h_used: tl.clone(),
                dropped: Vec::new(),
            },
        });
        adaptive.extend(pts);
    }
    let reference_check = if sp.exact {
        None
    } else {
        let diffs: Vec<f64> = results.iter().filter_map(|r| r.check).collect();
        let difference = mean_se(&diffs).0;
        Some(ReferenceCheck {
            difference,
            min_error,
            passed: difference < min_error / 10.0,
        })
    };
    let mut fixed_timings = Vec::new();
    if cfg.timing_paths > 0 {
        let tp = cfg.timing_paths.min(cfg.paths);
        fixed_timings = time_runs(
            problem,
            &TimingConfig {
                schemes: cfg.schemes.clone(),
                steps: steps.clone(),
                paths: tp,
                seed: cfg.seed,
                repeats: cfg.repeats.max(1),
                warmup: cfg.warmup,
            },
        )?;
        time_adaptive(problem, cfg, spec, tp, &mut adaptive)?;
    }
    Ok(AdaptiveWp {
        problem: info,
        config: cfg.clone(),
        reference,
        reference_check,
        fixed,
        fixed_timings,
        adaptive,
        calibration,
    })
}

/// Time the adaptive points on the first `paths` paths (single thread; each timed run builds
/// its paths, so the tree and bridge cost is included, as for the fixed runs).
fn time_adaptive<P: TestProblem>(problem: &P, cfg: &AdaptiveWpConfig, spec: TreeSpec, paths: usize, pts: &mut [AdaptivePoint]) -> Result<()> {
    let info = problem.info();
    let x0 = problem.x0();
    let keys = noise_keys(problem);
    let mut x = x0.clone();
    let nt = cfg.tols.len();
    for (si, &s) in cfg.schemes.iter().enumerate() {
        let mut r = AdaptiveRunner::new(problem, s, info.name, cfg.tols[0], cfg.adaptive)?;
        for (ti, &tol) in cfg.tols.iter().enumerate() {
            r.set_tol(tol)?;
            let mut samples = Vec::with_capacity(cfg.repeats.max(1));
            for rep in 0..cfg.warmup + cfg.repeats.max(1) {
                let start = Instant::now();
                for p in 0..paths {
                    let mut path = BridgedTree::new(spec, trajectory_key(cfg.seed, p as u64), &keys)?;
                    match r.run(problem, &mut path, &x0, info.t_end, &mut x) {
                        Ok(_) => {}
                        Err(e) if path_failure(&e) => {}
                        Err(e) => return Err(e),
                    }
                }
                let secs = start.elapsed().as_secs_f64() / paths as f64;
                std::hint::black_box(&x);
                if rep >= cfg.warmup {
                    samples.push(secs);
                }
            }
            samples.sort_by(|a, b| a.total_cmp(b));
            let pt = &mut pts[si * nt + ti];
            pt.seconds_median = percentile(&samples, 0.5);
            pt.seconds_iqr = percentile(&samples, 0.75) - percentile(&samples, 0.25);
            pt.repeats = samples.len();
        }
    }
    Ok(())
}
