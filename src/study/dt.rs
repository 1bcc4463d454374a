//! Time-step selection: the largest fixed step whose error on a chosen quantity is at most a
//! target `E` with 95 % confidence, the adaptive tolerance that gives the same error, and the
//! cost of each.
//!
//! # Criterion
//! A step `h` *meets* `E` when the upper end of the 95 % confidence interval of its error is at
//! most `E`:
//! - strong: `ē + 1.96·SE ≤ E` with `ē` the mean over `M` paths of `|φ(X_h(T)) − φ(X_ref(T))|`
//!   (`φ` = the state, measured by the Euclidean norm, or one component), `X_ref` the exact
//!   solution on the same path or a fine reference on it (methods.md §3.1);
//! - weak: `|b̂| + 1.96·SE ≤ E` with `b̂ = mean f(X_h(T)) − E f(X(T))` against the exact moment
//!   (methods.md §3.2); for "every target" all of them must meet it.
//!
//! # Search
//! 1. **Ladder**: `n = n_start·2^k` steps (`h = T/n`), all on the same paths; the bracket is
//!    the coarsest level from which *every finer level* meets `E` (so a lucky coarse level
//!    cannot be picked), and the next coarser one, which fails. The ladder is extended by
//!    octaves (with a new, finer reference) until some level meets `E` or `n_max` is reached.
//! 2. **Refinement** inside the bracket `(n_fail, 2n_fail]`: the counts `n_fail·(8 + j)/8`,
//!    `j = 0..8` (every integer in between when `n_fail` is not a multiple of 8) and `4n_fail`,
//!    on a second, independent set of paths (a new tree: the counts' odd parts change its
//!    geometry); the recommended step is the coarsest count from which all finer ones meet `E`.
//!    Its error and CI are reported from this second set, which makes them an honest re-test of
//!    the bracket rather than the minimum over many noisy candidates.
//! 3. **Adaptive tolerance** on the refinement's paths (the adaptive runs bridge inside the
//!    same tree, so they see the same path): starting from `tol = E`, up or down by `√10` until
//!    the criterion flips, then bisection in `log tol` (`tol_bisections` halvings, default 4:
//!    a factor `10^{1/32} ≈ 1.07`); the largest tolerance found that meets `E` is reported.
//!
//! Costs are measured: the mean drift evaluations per path at the recommended step and at the
//! chosen tolerance (rejected steps and the initial-step rule included).

use rayon::prelude::*;

use super::{AdaptiveConfig, AdaptiveRunner, Progress, Runner, default_reference, dist, mean_se, noise_keys};
use crate::brownian::{BridgedTree, BrownianPath, BrownianTree, TreeSpec, rng::trajectory_key};
use crate::catalogue::{ProblemInfo, StrongReference, TestProblem, WeakTarget};
use crate::error::{Error, Result};
use crate::scheme::SchemeName;
use crate::sde::Diffusion;

/// Strong (pathwise) or weak (moment) error.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum DtKind {
    /// `E|φ(X_h(T)) − φ(X_ref(T))|`.
    Strong,
    /// `|E f(X_h(T)) − E f(X(T))|`.
    Weak,
}

impl DtKind {
    /// Command-line spelling.
    pub fn name(self) -> &'static str {
        match self {
            DtKind::Strong => "strong",
            DtKind::Weak => "weak",
        }
    }
}

/// The quantity whose error is controlled.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Observable {
    /// Strong: the Euclidean norm of the state error.
    Norm,
    /// Strong: the error of state component `i`.
    Component(usize),
    /// Weak: one exact weak target of the problem, by name (e.g. `E[x0^2]`).
    Target(String),
    /// Weak: every exact weak target must meet the tolerance.
    AllTargets,
}

impl Observable {
    /// Parse the command-line spelling for `kind`: strong `norm` (default) or `x<i>`; weak a
    /// target name of the problem or `all` (default).
    pub fn parse(kind: DtKind, s: Option<&str>) -> Result<Self> {
        let s = s.map(str::trim).filter(|s| !s.is_empty());
        match (kind, s) {
            (DtKind::Strong, None | Some("norm")) => Ok(Observable::Norm),
            (DtKind::Strong, Some(v)) => v
                .strip_prefix('x')
                .and_then(|i| i.parse().ok())
                .map(Observable::Component)
                .ok_or_else(|| Error::invalid("--observable", v, "for a strong error use `norm` or a component `x0`, `x1`, …")),
            (DtKind::Weak, None | Some("all")) => Ok(Observable::AllTargets),
            (DtKind::Weak, Some(v)) => Ok(Observable::Target(v.to_string())),
        }
    }

    /// Display name.
    pub fn name(&self) -> String {
        match self {
            Observable::Norm => "norm".into(),
            Observable::Component(i) => format!("x{i}"),
            Observable::Target(t) => t.clone(),
            Observable::AllTargets => "all".into(),
        }
    }
}

/// Configuration of a step selection.
#[derive(Debug, Clone, serde::Serialize)]
pub struct DtConfig {
    /// Scheme.
    pub scheme: SchemeName,
    /// Target error `E`.
    pub tol: f64,
    /// Strong or weak.
    pub kind: DtKind,
    /// The controlled quantity.
    pub observable: Observable,
    /// Paths per error estimate.
    pub paths: usize,
    /// Seed.
    pub seed: u64,
    /// Coarsest step count of the ladder (`h = T/n_start`).
    pub n_start: u64,
    /// Finest step count the ladder may reach.
    pub n_max: u64,
    /// Octaves of the first ladder (later extensions add 4 at a time).
    pub octaves: u32,
    /// Adaptive settings for the tolerance search.
    pub adaptive: AdaptiveConfig,
    /// Search the adaptive tolerance too.
    pub search_adaptive: bool,
    /// Bisections of `log tol` after bracketing.
    pub tol_bisections: usize,
    /// Reference scheme for problems without a pathwise exact solution.
    pub reference_scheme: Option<SchemeName>,
    /// `h_ref = h_finest / reference_factor`.
    pub reference_factor: u64,
    /// Paths on which the reference is checked against `h_ref/2`.
    pub reference_check_paths: usize,
}

impl DtConfig {
    /// Defaults: strong error of the state norm, 1000 paths, ladder from `h = T` over 8
    /// octaves up to `T/2^18`, adaptive search on, reference factor 16.
    pub fn new(scheme: SchemeName, tol: f64) -> Self {
        DtConfig {
            scheme,
            tol,
            kind: DtKind::Strong,
            observable: Observable::Norm,
            paths: 1000,
            seed: 1,
            n_start: 1,
            n_max: 1 << 18,
            octaves: 8,
            adaptive: AdaptiveConfig::default(),
            search_adaptive: true,
            tol_bisections: 4,
            reference_scheme: None,
            reference_factor: 16,
            reference_check_paths: 50,
        }
    }
}

/// One fixed step count's error estimate.
#[derive(Debug, Clone, serde::Serialize)]
pub struct DtLevel {
    /// Which path set: 1 = ladder, 2 = refinement (independent paths).
    pub stage: u32,
    /// Step count.
    pub steps: u64,
    /// Step `T/n`.
    pub h: f64,
    /// Error (strong: mean; weak: |bias|), of the binding target for "every target".
    pub error: f64,
    /// Its standard error.
    pub se: f64,
    /// Upper end of the 95 % CI (`error + 1.96 SE`).
    pub ci_high: f64,
    /// `ci_high ≤ E` (and no path diverged).
    pub meets: bool,
    /// Paths that diverged (the level then fails).
    pub diverged: usize,
    /// Mean drift evaluations per path (measured).
    pub drift_evals: f64,
    /// The weak target that binds (weak only).
    pub target: String,
}

/// One adaptive tolerance's error estimate.
#[derive(Debug, Clone, serde::Serialize)]
pub struct DtProbe {
    /// Tolerance.
    pub tol: f64,
    /// Error (as for [`DtLevel::error`]).
    pub error: f64,
    /// Its standard error.
    pub se: f64,
    /// Upper end of the 95 % CI.
    pub ci_high: f64,
    /// `ci_high ≤ E` and no path failed.
    pub meets: bool,
    /// Paths whose solve failed.
    pub failed: usize,
    /// Mean drift evaluations per path.
    pub drift_evals: f64,
    /// Mean accepted steps per path.
    pub accepted: f64,
    /// Mean rejected steps per path.
    pub rejected: f64,
    /// Mean step `T/accepted`.
    pub h_mean: f64,
}

/// Result of a step selection.
#[derive(Debug, Clone, serde::Serialize)]
pub struct DtResult {
    /// Problem.
    pub problem: ProblemInfo,
    /// Configuration.
    pub config: DtConfig,
    /// Reference description.
    pub reference: String,
    /// `E‖X_ref(h_ref) − X_ref(h_ref/2)‖` of the final reference (fine references only); it
    /// should be below `E/10`.
    pub reference_check: Option<f64>,
    /// Recommended step count.
    pub steps_recommended: u64,
    /// Recommended step `T/n`.
    pub h_recommended: f64,
    /// Its error.
    pub error: f64,
    /// Lower end of its 95 % CI.
    pub ci_low: f64,
    /// Upper end of its 95 % CI (≤ E).
    pub ci_high: f64,
    /// Mean drift evaluations per path at the recommended step.
    pub drift_evals_fixed: f64,
    /// The largest tolerance found that meets `E` (NaN if the search found none or was off).
    pub adaptive_tol: f64,
    /// The adaptive error at that tolerance.
    pub adaptive_error: f64,
    /// Upper end of its 95 % CI.
    pub adaptive_ci_high: f64,
    /// Mean drift evaluations per path at that tolerance.
    pub drift_evals_adaptive: f64,
    /// Every level evaluated (ladder and refinement).
    pub levels: Vec<DtLevel>,
    /// Every tolerance probed, in probing order.
    pub probes: Vec<DtProbe>,
    /// Notes on anything a reader must know (failed reference check, unconfirmed bracket, …).
    pub notes: Vec<String>,
}

/// The estimator behind one level or probe, from per-path values.
struct Estimate {
    error: f64,
    se: f64,
    ci_high: f64,
    target: String,
}

/// One set of paths on one tree, with its references (strong) computed once per path.
struct Session<'a, P: TestProblem> {
    problem: &'a P,
    cfg: &'a DtConfig,
    spec: TreeSpec,
    keys: Vec<u64>,
    seed: u64,
    refs: Vec<Vec<f64>>,
    targets: Vec<WeakTarget>,
    check: Option<f64>,
}

impl<'a, P: TestProblem> Session<'a, P> {
    /// Paths of `seed` on the tree for `counts` (plus the reference counts), and the reference
    /// on each (strong), at `h_ref = T/(max(counts)·reference_factor)`.
    fn new(problem: &'a P, cfg: &'a DtConfig, counts: &[u64], seed: u64, reference: &mut String) -> Result<Self> {
        let info = problem.info();
        let t_end = info.t_end;
        let keys = noise_keys(problem);
        let x0 = problem.x0();
        let m = problem.diffusion().noise_dim();
        let n_max = counts.iter().copied().max().unwrap_or(1);
        let mut all = counts.to_vec();
        let (refs, check, spec) = if cfg.kind == DtKind::Strong {
            let exact = info.reference == StrongReference::Exact && {
                let mut tmp = vec![0.0; x0.len()];
                problem.exact(t_end, &vec![0.0; m], &mut tmp)
            };
            let ref_scheme = cfg.reference_scheme.unwrap_or_else(|| default_reference(problem.diffusion().kind()));
            let n_ref = n_max * cfg.reference_factor.max(1);
            if !exact {
                all.extend([n_ref, 2 * n_ref]);
            }
            let spec = TreeSpec::for_step_counts(0.0, t_end, &all, 0)?;
            *reference = if exact {
                "exact solution on the same path".to_string()
            } else {
                format!("{ref_scheme} with {n_ref} steps (h = {:e}) on the same path", t_end / n_ref as f64)
            };
            let out: Vec<Result<(Vec<f64>, Option<f64>)>> = (0..cfg.paths)
                .into_par_iter()
                .map(|p| {
                    let mut path = BrownianTree::new(spec, trajectory_key(seed, p as u64), &keys)?;
                    let mut xref = vec![0.0; x0.len()];
                    if exact {
                        let mut w = vec![0.0; m];
                        if m > 0 {
                            path.increment(0.0, t_end, &mut w, None)?;
                        }
                        problem.exact(t_end, &w, &mut xref);
                        return Ok((xref, None));
                    }
                    let mut r = Runner::new(problem, ref_scheme, info.name)?;
                    r.run(problem, &mut path, &x0, t_end, n_ref, &mut xref)?;
                    let mut check = None;
                    if p < cfg.reference_check_paths {
                        let mut x = vec![0.0; x0.len()];
                        r.run(problem, &mut path, &x0, t_end, 2 * n_ref, &mut x)?;
                        check = Some(dist(&x, &xref));
                    }
                    Ok((xref, check))
                })
                .collect();
            let out: Vec<(Vec<f64>, Option<f64>)> = out.into_iter().collect::<Result<_>>()?;
            let checks: Vec<f64> = out.iter().filter_map(|o| o.1).collect();
            let check = if checks.is_empty() { None } else { Some(mean_se(&checks).0) };
            (out.into_iter().map(|o| o.0).collect(), check, spec)
        } else {
            *reference = "exact moments".to_string();
            (Vec::new(), None, TreeSpec::for_step_counts(0.0, t_end, &all, 0)?)
        };
        let targets = match &cfg.observable {
            Observable::Target(name) => {
                let all = problem.weak_targets();
                let valid = all.iter().map(|t| t.name).collect::<Vec<_>>().join(", ");
                vec![*all.iter().find(|t| t.name == name).ok_or_else(|| Error::Unknown {
                    what: "weak target",
                    name: name.clone(),
                    valid: if valid.is_empty() { "none (this problem has no exact weak targets)".into() } else { valid },
                })?]
            }
            Observable::AllTargets => problem.weak_targets(),
            _ => Vec::new(),
        };
        Ok(Session { problem, cfg, spec, keys, seed, refs, targets, check })
    }

    /// The error estimate from the final states of every path (`None` = the path failed).
    fn estimate(&self, finals: &[Option<Vec<f64>>]) -> (Estimate, usize) {
        let failed = finals.iter().filter(|f| f.is_none()).count();
        let bad = Estimate {
            error: f64::INFINITY,
            se: f64::NAN,
            ci_high: f64::INFINITY,
            target: String::new(),
        };
        if failed > 0 {
            return (bad, failed);
        }
        let xs: Vec<&Vec<f64>> = finals.iter().map(|f| f.as_ref().expect("checked")).collect();
        match self.cfg.kind {
            DtKind::Strong => {
                let errs: Vec<f64> = xs
                    .iter()
                    .zip(&self.refs)
                    .map(|(x, r)| match self.cfg.observable {
                        Observable::Component(i) => (x[i] - r[i]).abs(),
                        _ => dist(x, r),
                    })
                    .collect();
                let (e, se) = mean_se(&errs);
                (Estimate { error: e, se, ci_high: e + 1.96 * se, target: self.cfg.observable.name() }, 0)
            }
            DtKind::Weak => {
                let mut worst: Option<Estimate> = None;
                for t in &self.targets {
                    let v: Vec<f64> = xs.iter().map(|x| (t.f)(x)).collect();
                    let (mean, se) = mean_se(&v);
                    let b = (mean - t.exact).abs();
                    let est = Estimate { error: b, se, ci_high: b + 1.96 * se, target: t.name.to_string() };
                    if worst.as_ref().is_none_or(|w| !(est.ci_high <= w.ci_high)) {
                        worst = Some(est);
                    }
                }
                (worst.unwrap_or(bad), 0)
            }
        }
    }

    /// Fixed steps `n` on every path.
    fn fixed(&self, n: u64, stage: u32) -> Result<DtLevel> {
        let info = self.problem.info();
        let x0 = self.problem.x0();
        let out: Vec<Result<(Option<Vec<f64>>, u64)>> = (0..self.cfg.paths)
            .into_par_iter()
            .map(|p| {
                let mut path = BrownianTree::new(self.spec, trajectory_key(self.seed, p as u64), &self.keys)?;
                let mut r = Runner::new(self.problem, self.cfg.scheme, info.name)?;
                let mut x = x0.clone();
                match r.run(self.problem, &mut path, &x0, info.t_end, n, &mut x) {
                    Ok(st) => Ok((Some(x), st.drift_evals)),
                    Err(Error::Diverged { .. }) => Ok((None, 0)),
                    Err(e) => Err(e),
                }
            })
            .collect();
        let out: Vec<(Option<Vec<f64>>, u64)> = out.into_iter().collect::<Result<_>>()?;
        let evals = out.iter().map(|o| o.1 as f64).sum::<f64>() / out.len() as f64;
        let finals: Vec<Option<Vec<f64>>> = out.into_iter().map(|o| o.0).collect();
        let (e, diverged) = self.estimate(&finals);
        Ok(DtLevel {
            stage,
            steps: n,
            h: info.t_end / n as f64,
            error: e.error,
            se: e.se,
            ci_high: e.ci_high,
            meets: diverged == 0 && e.ci_high <= self.cfg.tol,
            diverged,
            drift_evals: evals,
            target: e.target,
        })
    }

    /// Adaptive runs at `tol` on every path (the same tree, bridged in between).
    fn adaptive(&self, tol: f64) -> Result<DtProbe> {
        let info = self.problem.info();
        let x0 = self.problem.x0();
        let out: Vec<Result<Option<(Vec<f64>, super::AdaptiveStats)>>> = (0..self.cfg.paths)
            .into_par_iter()
            .map(|p| {
                let mut path = BridgedTree::new(self.spec, trajectory_key(self.seed, p as u64), &self.keys)?;
                let mut r = AdaptiveRunner::new(self.problem, self.cfg.scheme, info.name, tol, self.cfg.adaptive)?;
                let mut x = x0.clone();
                match r.run(self.problem, &mut path, &x0, info.t_end, &mut x) {
                    Ok(st) => Ok(Some((x, st))),
                    Err(Error::Diverged { .. } | Error::StepSizeTooSmall { .. } | Error::MaxSteps { .. } | Error::NewtonFailed { .. }) => Ok(None),
                    Err(e) => Err(e),
                }
            })
            .collect();
        let out: Vec<Option<(Vec<f64>, super::AdaptiveStats)>> = out.into_iter().collect::<Result<_>>()?;
        let ok: Vec<&super::AdaptiveStats> = out.iter().flatten().map(|o| &o.1).collect();
        let n = ok.len().max(1) as f64;
        let evals = ok.iter().map(|s| s.solve.drift_evals as f64).sum::<f64>() / n;
        let acc = ok.iter().map(|s| s.solve.accepted as f64).sum::<f64>() / n;
        let rej = ok.iter().map(|s| s.solve.rejected as f64).sum::<f64>() / n;
        let finals: Vec<Option<Vec<f64>>> = out.into_iter().map(|o| o.map(|o| o.0)).collect();
        let (e, failed) = self.estimate(&finals);
        Ok(DtProbe {
            tol,
            error: e.error,
            se: e.se,
            ci_high: e.ci_high,
            meets: failed == 0 && e.ci_high <= self.cfg.tol,
            failed,
            drift_evals: evals,
            accepted: acc,
            rejected: rej,
            h_mean: info.t_end / acc,
        })
    }
}

/// Index of the coarsest level from which every finer level meets the target (levels sorted
/// coarse to fine), if any: a lucky coarse step with a failing finer one is not picked. The
/// catalogue's and the jet's step selection both use it.
pub(crate) fn first_safe<T>(levels: &[T], meets: impl Fn(&T) -> bool) -> Option<usize> {
    let mut k = levels.len();
    while k > 0 && meets(&levels[k - 1]) {
        k -= 1;
    }
    (k < levels.len()).then_some(k)
}

/// Select the step (and the adaptive tolerance) for `problem` (see the module docs).
pub fn select<P: TestProblem>(problem: &P, cfg: &DtConfig, progress: &Progress) -> Result<DtResult> {
    let info = problem.info();
    if !(cfg.tol > 0.0 && cfg.tol.is_finite()) {
        return Err(Error::invalid("--tol", cfg.tol, "must be a positive finite error, e.g. 1e-3"));
    }
    if cfg.paths < 2 {
        return Err(Error::invalid("--paths", cfg.paths, "need at least 2"));
    }
    if cfg.n_start >= 1 && cfg.n_max < cfg.n_start {
        return Err(Error::invalid("--n-max", cfg.n_max, format!("must be at least the ladder's first step count n_start = {}", cfg.n_start)));
    }
    if cfg.n_start == 0 || cfg.n_max < cfg.n_start || cfg.octaves == 0 {
        return Err(Error::invalid("ladder", format!("n_start = {}, n_max = {}, octaves = {}", cfg.n_start, cfg.n_max, cfg.octaves), "need 1 ≤ n_start ≤ n_max and at least one octave"));
    }
    crate::scheme::build(problem, cfg.scheme, info.name)?;
    if cfg.search_adaptive {
        cfg.adaptive.estimator.resolve(cfg.scheme)?;
        cfg.adaptive.pi.validate()?;
    }
    match (&cfg.kind, &cfg.observable) {
        (DtKind::Strong, Observable::Component(i)) if *i >= problem.dim() => {
            return Err(Error::invalid("--observable", format!("x{i}"), format!("the state has {} components (x0 … x{})", problem.dim(), problem.dim() - 1)));
        }
        (DtKind::Strong, Observable::Target(_) | Observable::AllTargets) | (DtKind::Weak, Observable::Norm | Observable::Component(_)) => {
            return Err(Error::invalid("--observable", cfg.observable.name(), "does not match --kind (strong: norm or x<i>; weak: a weak target name or all)"));
        }
        _ => {}
    }
    if cfg.kind == DtKind::Weak && problem.weak_targets().is_empty() {
        return Err(Error::invalid("problem", info.name, "has no exact weak targets; use --kind strong or a problem with exact moments (`jetsde list`)"));
    }
    let mut notes = Vec::new();
    let mut levels: Vec<DtLevel> = Vec::new();
    let mut reference = String::new();

    // 1. Ladder, extended by octaves until some level meets E.
    let mut ladder: Vec<u64> = (0..cfg.octaves).map(|k| cfg.n_start << k).take_while(|&n| n <= cfg.n_max).collect();
    // The finest level of the previous ladder, kept so that the bracket can straddle two
    // ladders. (Ladders of powers of two share their tree's nodes, so an extension runs on the
    // same paths; only its reference is finer.)
    let mut carried: Option<DtLevel> = None;
    let bracket = loop {
        progress.phase(ladder.len() as u64, format!("dt ladder up to n = {}", ladder.last().copied().unwrap_or(0)));
        let s1 = Session::new(problem, cfg, &ladder, cfg.seed, &mut reference)?;
        let mut lv: Vec<DtLevel> = carried.take().into_iter().collect();
        for &n in &ladder {
            let l = s1.fixed(n, 1)?;
            levels.push(l.clone());
            lv.push(l);
            progress.inc(1);
        }
        let safe = first_safe(&lv, |l| l.meets);
        let finest = ladder.last().copied().unwrap_or(1);
        let check = s1.check;
        if let Some(k) = safe {
            break (k, lv, s1, check);
        }
        // A weak error's CI upper end is at least its Monte-Carlo half-width, which finer
        // steps do not shrink: if that alone exceeds E, refining cannot help.
        let last = lv.last().expect("non-empty ladder");
        let half = last.ci_high - last.error;
        if cfg.kind == DtKind::Weak && half > cfg.tol {
            let need = (cfg.paths as f64 * (half / (0.5 * cfg.tol)).powi(2)).ceil();
            return Err(Error::invalid(
                "--tol",
                cfg.tol,
                format!(
                    "the Monte-Carlo 95 % half-width of `{}` is {half:e} at {} paths, above the target, so no step can meet it; \
                     about {need:.0} paths would leave half the target for the bias (--paths), or raise the target",
                    last.target, cfg.paths
                ),
            ));
        }
        // The next octave beyond n_max ends the search too (an n_max that is not n_start·2^k
        // left the extension empty, and the loop restarted from n = 1 without end).
        if finest >= cfg.n_max || finest.saturating_mul(2) > cfg.n_max {
            let f = lv.last().expect("non-empty ladder");
            return Err(Error::invalid(
                "--tol",
                cfg.tol,
                format!(
                    "no step down to h = T/{finest} = {:e} (the finest n_start·2^k within --n-max {}) meets it with 95 % confidence: \
                     there the error is {:e} with CI upper end {:e} (95 % half-width {:e} at {} paths{}); raise the target or --n-max, \
                     use more paths, or a higher-order scheme",
                    f.h,
                    cfg.n_max,
                    f.error,
                    f.ci_high,
                    f.ci_high - f.error,
                    cfg.paths,
                    if f.diverged > 0 { format!(", {} paths diverged", f.diverged) } else { String::new() }
                ),
            ));
        }
        ladder = (1..=4).map(|k| finest << k).take_while(|&n| n <= cfg.n_max).collect();
        carried = lv.pop();
    };
    let (k, lv, s1, check1) = bracket;
    let mut rec = lv[k].clone();
    let mut session = s1;
    let mut final_check = check1;

    // 2. Refinement inside (n_fail, n_pass] on independent paths.
    if k > 0 {
        let n_fail = lv[k - 1].steps;
        let n_pass = lv[k].steps;
        let mut cand: Vec<u64> = if n_fail % 8 == 0 { (0..=8).map(|j| n_fail / 8 * (8 + j)).collect() } else { (n_fail..=n_pass).collect() };
        cand.push(2 * n_pass);
        cand.dedup();
        // A different seed stream for the refinement: an independent set of paths.
        let seed2 = crate::brownian::rng::combine(cfg.seed, 0xD7_2E_F1);
        progress.phase(cand.len() as u64, format!("dt refine {n_fail}..{n_pass}"));
        match Session::new(problem, cfg, &cand, seed2, &mut reference) {
            Ok(s2) => {
                let mut l2 = Vec::new();
                for &n in &cand {
                    l2.push(s2.fixed(n, 2)?);
                    progress.inc(1);
                }
                match first_safe(&l2, |l| l.meets) {
                    Some(j) => {
                        rec = l2[j].clone();
                        final_check = s2.check;
                        session = s2;
                    }
                    None => notes.push(format!(
                        "the refinement's independent paths did not confirm the bracket; reporting the ladder's n = {n_pass}"
                    )),
                }
                levels.extend(l2);
            }
            Err(e) => notes.push(format!("refinement skipped: {e}")),
        }
    } else if cfg.n_start > 1 {
        notes.push(format!("the coarsest ladder step h = T/{} already meets E; coarser steps were not tried (lower n_start)", cfg.n_start));
    }

    // 3. Adaptive tolerance on the final paths.
    let mut probes = Vec::new();
    let mut best: Option<DtProbe> = None;
    if cfg.search_adaptive {
        let s = &session;
        let step = 10f64.sqrt();
        let probe = |tol: f64, probes: &mut Vec<DtProbe>| -> Result<DtProbe> {
            progress.phase(1, format!("dt adaptive tol = {tol:.3e}"));
            let p = s.adaptive(tol)?;
            progress.inc(1);
            probes.push(p.clone());
            Ok(p)
        };
        let first = probe(cfg.tol, &mut probes)?;
        let (mut lo, mut hi) = (None::<DtProbe>, None::<f64>); // lo meets, hi fails
        if first.meets {
            let mut t = cfg.tol;
            lo = Some(first);
            for _ in 0..8 {
                t *= step;
                let p = probe(t, &mut probes)?;
                if p.meets {
                    lo = Some(p);
                } else {
                    hi = Some(t);
                    break;
                }
            }
        } else {
            let mut t = cfg.tol;
            hi = Some(t);
            for _ in 0..12 {
                t /= step;
                let p = probe(t, &mut probes)?;
                if p.meets {
                    lo = Some(p);
                    break;
                }
                hi = Some(t);
            }
        }
        if let (Some(l), Some(h)) = (&lo, hi) {
            let (mut a, mut b) = (l.tol, h);
            let mut good = l.clone();
            for _ in 0..cfg.tol_bisections {
                let mid = (a * b).sqrt();
                let p = probe(mid, &mut probes)?;
                if p.meets {
                    a = mid;
                    good = p;
                } else {
                    b = mid;
                }
            }
            lo = Some(good);
        }
        match &lo {
            Some(_) => best = lo,
            None => notes.push("no adaptive tolerance probed met E".into()),
        }
    }
    if let Some(c) = final_check {
        if !(c < cfg.tol / 10.0) {
            notes.push(format!(
                "reference check: |ref(h_ref) - ref(h_ref/2)| = {c:e} is not below E/10 = {:e}; the reference may be too coarse (raise reference_factor)",
                cfg.tol / 10.0
            ));
        }
    }
    let nan = f64::NAN;
    Ok(DtResult {
        problem: info.clone(),
        config: cfg.clone(),
        reference,
        reference_check: final_check,
        steps_recommended: rec.steps,
        h_recommended: rec.h,
        error: rec.error,
        ci_low: rec.error - 1.96 * rec.se,
        ci_high: rec.ci_high,
        drift_evals_fixed: rec.drift_evals,
        adaptive_tol: best.as_ref().map_or(nan, |b| b.tol),
        adaptive_error: best.as_ref().map_or(nan, |b| b.error),
        adaptive_ci_high: best.as_ref().map_or(nan, |b| b.ci_high),
        drift_evals_adaptive: best.as_ref().map_or(nan, |b| b.drift_evals),
        levels,
        probes,
        notes,
    })
}
