//! Strong convergence (methods.md §3.1): `e(h) = E‖X_h(T) − X_ref(T)‖` on the same path at
//! every level.
//!
//! Every path is an exact [`BrownianTree`] keyed by the trajectory's global index; every
//! step size of the ladder and the reference run on that one path. The reference is the
//! exact solution where the problem has one pathwise (it needs only `W(T)`), otherwise the
//! highest-order compatible scheme at `h_ref = h_min / reference_factor`, checked against
//! `h_ref/2` on the first paths (the check must be below a tenth of the smallest error).

use rayon::prelude::*;

use super::fit::{self, OrderFit};
use super::{Progress, Runner, default_reference, dist, mean_se, noise_keys};
use crate::brownian::{BrownianPath, BrownianTree, TreeSpec, rng::trajectory_key};
use crate::catalogue::{ProblemInfo, TestProblem};
use crate::error::{Error, Result};
use crate::scheme::SchemeName;
use crate::sde::Diffusion;

/// Configuration of a strong study.
#[derive(Debug, Clone, serde::Serialize)]
pub struct StrongConfig {
    /// Schemes to study.
    pub schemes: Vec<SchemeName>,
    /// Step counts `n` (`h = T/n`); any ladder, sorted internally.
    pub steps: Vec<u64>,
    /// Number of paths.
    pub paths: usize,
    /// Seed.
    pub seed: u64,
    /// Reference scheme for problems without a pathwise exact solution (default: the
    /// highest-order compatible scheme).
    pub reference_scheme: Option<SchemeName>,
    /// `h_ref = h_min / reference_factor`.
    pub reference_factor: u64,
    /// Paths on which the reference is checked against `h_ref/2`.
    pub reference_check_paths: usize,
    /// Bootstrap replicates for the order CI (0 = none).
    pub bootstrap: usize,
}

impl StrongConfig {
    /// Defaults for `schemes` on the problem's default ladder.
    pub fn new(schemes: Vec<SchemeName>, steps: Vec<u64>, paths: usize, seed: u64) -> Self {
        StrongConfig {
            schemes,
            steps,
            paths,
            seed,
            reference_scheme: None,
            reference_factor: 16,
            reference_check_paths: 50,
            bootstrap: 1000,
        }
    }
}

/// One (scheme, step) point.
#[derive(Debug, Clone, serde::Serialize)]
pub struct StrongPoint {
    /// Scheme name.
    pub scheme: String,
    /// Step count.
    pub steps: u64,
    /// Step size.
    pub h: f64,
    /// Mean error `E‖X_h − X_ref‖`.
    pub error: f64,
    /// Standard error of the mean error.
    pub se: f64,
    /// 95 % CI of the mean error (normal, `± 1.96 SE`).
    pub ci_low: f64,
    /// Upper end.
    pub ci_high: f64,
    /// Root-mean-square error.
    pub rms: f64,
    /// Paths used (finite runs).
    pub paths: usize,
    /// Paths on which the scheme diverged (excluded; the point is then not fitted).
    pub diverged: usize,
    /// Drift evaluations per path.
    pub drift_evals: u64,
    /// Median of the per-path errors (finite paths).
    pub median: f64,
    /// 5 % quantile of the per-path errors.
    pub q05: f64,
    /// 95 % quantile of the per-path errors.
    pub q95: f64,
    /// Largest per-path error.
    pub max: f64,
    /// Index of the path with the largest error (its trajectory index in the study).
    pub max_path: usize,
    /// Heavy tail: the largest path error exceeds [`HEAVY_TAIL_RATIO`] × the median, so a
    /// few paths dominate the mean (look at that path, or report the median).
    pub heavy_tail: bool,
}

/// A level's errors have a heavy tail when its largest path error exceeds this multiple of
/// the median ([`StrongPoint::heavy_tail`]).
pub const HEAVY_TAIL_RATIO: f64 = 100.0;

/// Median, 5 % and 95 % quantiles, maximum and its path index of the finite entries of `errs`
/// (indexed by path).
pub(crate) fn spread(errs: &[f64]) -> (f64, f64, f64, f64, usize) {
    let mut sorted: Vec<f64> = errs.iter().copied().filter(|e| e.is_finite()).collect();
    sorted.sort_by(|a, b| a.total_cmp(b));
    let (max, max_path) = errs
        .iter()
        .enumerate()
        .filter(|(_, e)| e.is_finite())
        .fold((f64::NAN, 0), |(m, i), (j, &e)| if !(e <= m) { (e, j) } else { (m, i) });
    (fit::percentile(&sorted, 0.5), fit::percentile(&sorted, 0.05), fit::percentile(&sorted, 0.95), max, max_path)
}

/// The reference check `E‖X_ref(h_ref) − X_ref(h_ref/2)‖`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ReferenceCheck {
    /// Mean difference between the reference and its half-step run.
    pub difference: f64,
    /// Smallest mean error of the study.
    pub min_error: f64,
    /// `difference < min_error / 10`.
    pub passed: bool,
}

/// Result of a strong study.
#[derive(Debug, Clone, serde::Serialize)]
pub struct StrongStudy {
    /// Problem.
    pub problem: ProblemInfo,
    /// Configuration.
    pub config: StrongConfig,
    /// Reference description.
    pub reference: String,
    /// Reference check (fine references only).
    pub reference_check: Option<ReferenceCheck>,
    /// Points, scheme-major, step counts ascending.
    pub points: Vec<StrongPoint>,
    /// Fitted orders, one per scheme.
    pub fits: Vec<OrderFit>,
    /// Per-path errors `[scheme][level][path]` (diverged = ∞), for bootstraps and plots.
    #[serde(skip)]
    pub errors: Vec<Vec<Vec<f64>>>,
}

struct PathResult {
    errs: Vec<Vec<f64>>,
    check: Option<f64>,
}

/// What every study that compares schemes with a reference on the same exact Brownian
/// paths shares (the strong study and the adaptive work–precision study): the reference
/// (the exact solution if the problem has one, else a fine fixed run with
/// `reference_factor × n_max` steps, checked against twice as many), and one tree whose
/// lattice holds every step count, so the same seed gives the same paths in both.
pub(crate) struct SamePaths {
    pub(crate) name: &'static str,
    pub(crate) x0: Vec<f64>,
    pub(crate) t_end: f64,
    m: usize,
    pub(crate) exact: bool,
    ref_scheme: SchemeName,
    pub(crate) n_ref: u64,
    /// Human-readable description of the reference.
    pub(crate) reference: String,
    pub(crate) spec: TreeSpec,
    pub(crate) keys: Vec<u64>,
}

impl SamePaths {
    /// For the sorted, deduplicated, non-empty `steps`.
    pub(crate) fn new<P: TestProblem>(problem: &P, steps: &[u64], reference_scheme: Option<SchemeName>, reference_factor: u64) -> Result<Self> {
        crate::catalogue::check_structure(problem)?;
        let name = problem.name();
        let x0 = problem.x0();
        let t_end = problem.t_end();
        let m = problem.diffusion().noise_dim();
        let exact = problem.has_exact();
        // The default is the highest-order scheme of the noise kind; where the model refuses it
        // (Milstein on non-commutative d × m noise) Euler–Maruyama, which every model takes.
        let ref_scheme = reference_scheme.unwrap_or_else(|| {
            let best = default_reference(problem.diffusion().kind());
            if crate::scheme::build(problem, best, name).is_ok() { best } else { SchemeName::Em }
        });
        let n_ref = *steps.last().expect("non-empty steps") * reference_factor.max(1);
        let reference = if exact {
            "exact solution on the same path".to_string()
        } else {
            crate::scheme::build(problem, ref_scheme, name)?;
            format!("{} with {} steps (h = {:e}) on the same path", ref_scheme, n_ref, t_end / n_ref as f64)
        };
        let mut counts = steps.to_vec();
        counts.extend([n_ref, 2 * n_ref]);
        let spec = if exact {
            // No reference run, so the reference levels are not needed, and any ladder the
            // tree can hold is accepted (7, 11, 13, …). The lattice they would have given is
            // kept where it is valid, so that one seed gives the same paths as before (a
            // tree's values between coarse points depend on its lattice); a ladder valid only
            // without them gets the ladder's own lattice.
            TreeSpec::for_step_counts(0.0, t_end, &counts, 0).or_else(|_| TreeSpec::for_step_counts(0.0, t_end, steps, 0))?
        } else {
            TreeSpec::for_step_counts(0.0, t_end, &counts, 0)?
        };
        Ok(SamePaths { name, x0, t_end, m, exact, ref_scheme, n_ref, reference, spec, keys: noise_keys(problem) })
    }

    /// The reference end state on `path` into `xref`; with `check`, also the fine run at
    /// `2 n_ref` (into the scratch `x`) and its distance to the reference.
    pub(crate) fn reference<P: TestProblem>(&self, problem: &P, path: &mut BrownianTree, check: bool, xref: &mut [f64], x: &mut [f64]) -> Result<Option<f64>> {
        if self.exact {
            let mut w = vec![0.0; self.m];
            if self.m > 0 {
                path.increment(0.0, self.t_end, &mut w, None)?;
            }
            problem.exact(self.t_end, &w, xref);
            return Ok(None);
        }
        let mut r = Runner::new(problem, self.ref_scheme, self.name)?;
        r.run(problem, path, &self.x0, self.t_end, self.n_ref, xref)?;
        if !check {
            return Ok(None);
        }
        r.run(problem, path, &self.x0, self.t_end, 2 * self.n_ref, x)?;
        Ok(Some(dist(x, xref)))
    }

    /// End-state errors `[scheme][level]` of the fixed-step runs on `path` (∞ for a run
    /// that diverged).
    pub(crate) fn fixed_errors<P: TestProblem>(&self, problem: &P, path: &mut BrownianTree, schemes: &[SchemeName], steps: &[u64], xref: &[f64], x: &mut [f64]) -> Result<Vec<Vec<f64>>> {
        let mut errs = vec![vec![0.0; steps.len()]; schemes.len()];
        for (si, &s) in schemes.iter().enumerate() {
            let mut r = Runner::new(problem, s, self.name)?;
            for (k, &n) in steps.iter().enumerate() {
                errs[si][k] = match r.run(problem, path, &self.x0, self.t_end, n, x) {
                    Ok(_) => dist(x, xref),
                    Err(Error::Diverged { .. }) => f64::INFINITY,
                    Err(e) => return Err(e),
                };
            }
        }
        Ok(errs)
    }
}

/// Run a strong study.
pub fn run<P: TestProblem>(problem: &P, cfg: &StrongConfig, progress: &Progress) -> Result<StrongStudy> {
    let info = problem.info();
    if cfg.paths < 2 {
        return Err(Error::invalid("paths", cfg.paths, "a strong study needs at least 2 paths"));
    }
    if cfg.steps.len() < 2 {
        return Err(Error::invalid("steps", format!("{:?}", cfg.steps), "give at least two step counts"));
    }
    let mut steps = cfg.steps.clone();
    steps.sort_unstable();
    steps.dedup();
    // Fail early, with the problem's name, on an incompatible scheme.
    for &s in &cfg.schemes {
        crate::scheme::build(problem, s, info.name)?;
    }
    let sp = SamePaths::new(problem, &steps, cfg.reference_scheme, cfg.reference_factor)?;
    let (x0, t_end, spec) = (sp.x0.clone(), sp.t_end, sp.spec);
    let reference = sp.reference.clone();
    let nlev = steps.len();
    let ns = cfg.schemes.len();

    progress.phase(cfg.paths as u64, format!("strong {}", info.name));
    let results: Vec<Result<PathResult>> = (0..cfg.paths)
        .into_par_iter()
        .map(|p| {
            let mut path = BrownianTree::new(spec, trajectory_key(cfg.seed, p as u64), &sp.keys)?;
            let (mut x, mut xref) = (vec![0.0; x0.len()], vec![0.0; x0.len()]);
            let check = sp.reference(problem, &mut path, p < cfg.reference_check_paths, &mut xref, &mut x)?;
            let errs = sp.fixed_errors(problem, &mut path, &cfg.schemes, &steps, &xref, &mut x)?;
            progress.inc(1);
            Ok(PathResult { errs, check })
        })
        .collect();
    let results: Vec<PathResult> = results.into_iter().collect::<Result<_>>()?;

    // Reduce in path order (bit-identical for any thread count).
    let mut errors = vec![vec![Vec::with_capacity(cfg.paths); nlev]; ns];
    for r in &results {
        for si in 0..ns {
            for k in 0..nlev {
                errors[si][k].push(r.errs[si][k]);
            }
        }
    }
    let mut points = Vec::new();
    let mut fits = Vec::new();
    let mut min_error = f64::INFINITY;
    for (si, &s) in cfg.schemes.iter().enumerate() {
        let scheme = crate::scheme::build(problem, s, info.name)?;
        let evals = scheme.drift_evals_per_step() as u64;
        let mut pts = Vec::new();
        for (k, &n) in steps.iter().enumerate() {
            let finite: Vec<f64> = errors[si][k].iter().copied().filter(|e| e.is_finite()).collect();
            let diverged = cfg.paths - finite.len();
            let (mean, se) = if diverged == 0 { mean_se(&finite) } else { (f64::INFINITY, f64::NAN) };
            let rms = (finite.iter().map(|e| e * e).sum::<f64>() / finite.len().max(1) as f64).sqrt();
            if mean.is_finite() {
                min_error = min_error.min(mean);
            }
            let (median, q05, q95, max, max_path) = spread(&errors[si][k]);
            pts.push(StrongPoint {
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
                heavy_tail: max > HEAVY_TAIL_RATIO * median,
            });
        }
        fits.push(fit_strong(
            s,
            &pts,
            &errors[si],
            cfg,
            crate::scheme::SchemeName::meta(s).expected_strong(&info.structure),
        ));
        points.extend(pts);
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
    Ok(StrongStudy {
        problem: info,
        config: cfg.clone(),
        reference,
        reference_check,
        points,
        fits,
        errors,
    })
}

/// Fit one scheme's order: WLS on the levels of the fit window ([`fit::fit_window`], which
/// names the levels it drops), plus a bootstrap over paths.
fn fit_strong(
    s: SchemeName,
    pts: &[super::StrongPoint],
    errors: &[Vec<f64>],
    cfg: &StrongConfig,
    expected: Option<f64>,
) -> OrderFit {
    // Levels by decreasing h (pts are by ascending steps = decreasing h).
    let usable: Vec<usize> = (0..pts.len())
        .filter(|&k| pts[k].error.is_finite() && pts[k].error > 0.0)
        .collect();
    let h: Vec<f64> = usable.iter().map(|&k| pts[k].h).collect();
    let e: Vec<f64> = usable.iter().map(|&k| pts[k].error).collect();
    let se: Vec<f64> = usable.iter().map(|&k| pts[k].se).collect();
    let window = fit::fit_window(&h, &e, &se);
    let start = window.start;
    let used = &usable[start..];
    let hu: Vec<f64> = used.iter().map(|&k| pts[k].h).collect();
    let eu: Vec<f64> = used.iter().map(|&k| pts[k].error).collect();
    let su: Vec<f64> = used.iter().map(|&k| pts[k].se).collect();
    let line = fit::wls(&hu, &eu, &su);
    let (boot_low, boot_high) = if cfg.bootstrap > 0 && used.len() >= 2 {
        let b = bootstrap(errors, used, &hu, cfg.bootstrap, cfg.seed);
        (Some(b.0), Some(b.1))
    } else {
        (None, None)
    };
    match line {
        Some(l) => OrderFit {
            scheme: s.to_string(),
            target: "strong".into(),
            order: l.slope,
            ci_low: l.slope - l.half_width,
            ci_high: l.slope + l.half_width,
            se: l.se,
            constant: l.intercept.exp(),
            boot_low,
            boot_high,
            expected,
            h_used: hu,
            dropped: window.dropped,
        },
        None => OrderFit {
            scheme: s.to_string(),
            target: "strong".into(),
            order: f64::NAN,
            ci_low: f64::NAN,
            ci_high: f64::NAN,
            se: f64::NAN,
            constant: f64::NAN,
            boot_low,
            boot_high,
            expected,
            h_used: hu,
            dropped: window.dropped,
        },
    }
}

/// Percentile bootstrap over paths of the OLS slope (methods.md §3.3 (c)): resample the path
/// indices with replacement, recompute every level's mean error on the *same* resample,
/// refit; 2.5–97.5 % percentiles. The resampling stream is keyed by the seed, so it is
/// reproducible.
fn bootstrap(errors: &[Vec<f64>], used: &[usize], h: &[f64], reps: usize, seed: u64) -> (f64, f64) {
    use crate::brownian::rng::{KeyedRng, combine};
    use rand_core::Rng;
    let m = errors[used[0]].len();
    let mut slopes = Vec::with_capacity(reps);
    let mut e = vec![0.0; used.len()];
    for r in 0..reps {
        let mut rng = KeyedRng::new(combine(combine(seed, 0xB007), r as u64));
        e.fill(0.0);
        for _ in 0..m {
            let i = ((rng.next_u64() as u128 * m as u128) >> 64) as usize;
            for (q, &k) in used.iter().enumerate() {
                e[q] += errors[k][i];
            }
        }
        let s = fit::ols_slope(h, &e);
        if s.is_finite() {
            slopes.push(s);
        }
    }
    slopes.sort_by(|a, b| a.total_cmp(b));
    (fit::percentile(&slopes, 0.025), fit::percentile(&slopes, 0.975))
}
