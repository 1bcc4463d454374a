//! Weak convergence (methods.md §3.2): `e_w(h) = |E f(X_h(T)) − E f(X(T))|` against exact
//! moments, with the Monte-Carlo standard error reported separately from the bias.
//!
//! Two estimators:
//! - [`run`]: Monte Carlo over paths. Each point reports the bias estimate, its standard
//!   error and the 95 % half-width; points whose bias is within two half-widths of zero are
//!   noise-dominated and left out of the order fit.
//! - [`exact_recursion`]: for linear autonomous problems, no Monte Carlo at all. Every scheme
//!   here is then an affine Gaussian map `X_{n+1} = R X_n + c + S ξ` with
//!   `ξ = (ΔW, ΔZ)`, so mean and covariance follow `m ← R m + c`,
//!   `P ← R P Rᵀ + S C_ξ Sᵀ` exactly. `R`, `c`, `S` are read off the scheme's own `step` by
//!   probing it with unit inputs, so this checks the implementation, not a transcription.

use rayon::prelude::*;

use super::fit::{self, OrderFit};
use super::{Progress, Runner, mean_se, noise_keys};
use crate::brownian::{BrownianTree, TreeSpec, rng::trajectory_key};
use crate::catalogue::{ProblemInfo, TestProblem};
use crate::error::{Error, Result};
use crate::scheme::{self, SchemeName};
use crate::sde::Diffusion;

/// Configuration of a Monte-Carlo weak study.
#[derive(Debug, Clone, serde::Serialize)]
pub struct WeakConfig {
    /// Schemes.
    pub schemes: Vec<SchemeName>,
    /// Step counts.
    pub steps: Vec<u64>,
    /// Paths.
    pub paths: usize,
    /// Seed.
    pub seed: u64,
}

/// One (scheme, target, step) point.
#[derive(Debug, Clone, serde::Serialize)]
pub struct WeakPoint {
    /// Scheme.
    pub scheme: String,
    /// Weak target name.
    pub target: String,
    /// Step count.
    pub steps: u64,
    /// Step size.
    pub h: f64,
    /// Monte-Carlo estimate of `E f(X_h(T))`.
    pub estimate: f64,
    /// Exact `E f(X(T))`.
    pub exact: f64,
    /// `estimate − exact`.
    pub bias: f64,
    /// Monte-Carlo standard error of the estimate.
    pub se: f64,
    /// `|bias|` (the plotted error).
    pub error: f64,
    /// `max(|bias| − 1.96 SE, 0)`.
    pub ci_low: f64,
    /// `|bias| + 1.96 SE`.
    pub ci_high: f64,
    /// Whether the bias is resolved (`|bias| > 2 · 1.96 SE`) and used in the fit.
    pub resolved: bool,
    /// Paths.
    pub paths: usize,
}

/// A coupled difference `Δ_k = E[f(X_{h_k}) − f(X_{h_{k+1}})]` between neighbouring levels
/// on the same paths (methods.md §3.2 item 2). Its variance is of the order of the strong
/// error², far below that of either level's estimate, so weak orders are resolved at steps
/// where the plain bias is lost in Monte-Carlo noise.
#[derive(Debug, Clone, serde::Serialize)]
pub struct WeakDiffPoint {
    /// Scheme.
    pub scheme: String,
    /// Target.
    pub target: String,
    /// The coarser step `h_k`.
    pub h: f64,
    /// The finer step `h_{k+1}`.
    pub h_fine: f64,
    /// Estimate of `Δ_k`.
    pub diff: f64,
    /// Its Monte-Carlo standard error.
    pub se: f64,
    /// Whether `|Δ_k| > 2 · 1.96 SE` (used in the fit).
    pub resolved: bool,
}

/// Result of a weak study.
#[derive(Debug, Clone, serde::Serialize)]
pub struct WeakStudy {
    /// Problem.
    pub problem: ProblemInfo,
    /// Configuration.
    pub config: WeakConfig,
    /// Points.
    pub points: Vec<WeakPoint>,
    /// Fits per (scheme, target) of the bias against the exact value.
    pub fits: Vec<OrderFit>,
    /// Coupled differences between neighbouring levels.
    pub diffs: Vec<WeakDiffPoint>,
    /// Fits of `|Δ_k| ≈ C(1 − r^{−p}) h_k^p` per (scheme, target), target suffixed
    /// `" coupled"`; only when every neighbouring ratio `h_k/h_{k+1}` is the same `r` (then
    /// the slope of `|Δ_k|` against `h_k` is `p`).
    pub diff_fits: Vec<OrderFit>,
}

/// Monte-Carlo weak study.
pub fn run<P: TestProblem>(problem: &P, cfg: &WeakConfig, progress: &Progress) -> Result<WeakStudy> {
    crate::catalogue::check_structure(problem)?;
    let info = problem.info();
    let targets = problem.weak_targets();
    if targets.is_empty() {
        return Err(Error::invalid(
            "problem",
            info.name,
            "has no exact weak targets at its end time; pick a problem with exact moments \
             (`jetsde list` marks them)",
        ));
    }
    if cfg.paths < 2 {
        return Err(Error::invalid("paths", cfg.paths, "a weak study needs at least 2 paths"));
    }
    let mut steps = cfg.steps.clone();
    steps.sort_unstable();
    steps.dedup();
    for &s in &cfg.schemes {
        scheme::build(problem, s, info.name)?;
    }
    let x0 = problem.x0();
    let t_end = info.t_end;
    let spec = TreeSpec::for_step_counts(0.0, t_end, &steps, 0)?;
    let keys = noise_keys(problem);
    let (ns, nl, nt) = (cfg.schemes.len(), steps.len(), targets.len());
    progress.phase(cfg.paths as u64, format!("weak {}", info.name));
    let vals: Vec<Result<Vec<f64>>> = (0..cfg.paths)
        .into_par_iter()
        .map(|p| {
            let mut path = BrownianTree::new(spec, trajectory_key(cfg.seed, p as u64), &keys)?;
            let mut x = vec![0.0; x0.len()];
            let mut out = vec![f64::NAN; ns * nl * nt];
            for (si, &s) in cfg.schemes.iter().enumerate() {
                let mut r = Runner::new(problem, s, info.name)?;
                for (k, &n) in steps.iter().enumerate() {
                    match r.run(problem, &mut path, &x0, t_end, n, &mut x) {
                        Ok(_) => {
                            for (q, t) in targets.iter().enumerate() {
                                out[(si * nl + k) * nt + q] = (t.f)(&x);
                            }
                        }
                        Err(Error::Diverged { .. }) => {}
                        Err(e) => return Err(e),
                    }
                }
            }
            progress.inc(1);
            Ok(out)
        })
        .collect();
    let vals: Vec<Vec<f64>> = vals.into_iter().collect::<Result<_>>()?;
    let mut points = Vec::new();
    let mut fits = Vec::new();
    let mut diffs = Vec::new();
    let mut diff_fits = Vec::new();
    let ratios: Vec<f64> = steps.windows(2).map(|w| w[1] as f64 / w[0] as f64).collect();
    let constant_ratio = !ratios.is_empty() && ratios.iter().all(|r| (r - ratios[0]).abs() < 1e-12);
    for (si, &s) in cfg.schemes.iter().enumerate() {
        for (q, t) in targets.iter().enumerate() {
            let mut pts = Vec::new();
            for (k, &n) in steps.iter().enumerate() {
                let col: Vec<f64> = vals.iter().map(|v| v[(si * nl + k) * nt + q]).collect();
                let finite = col.iter().all(|v| v.is_finite());
                let (est, se) = if finite { mean_se(&col) } else { (f64::NAN, f64::NAN) };
                let bias = est - t.exact;
                let hw = 1.96 * se;
                pts.push(WeakPoint {
                    scheme: s.to_string(),
                    target: t.name.to_string(),
                    steps: n,
                    h: t_end / n as f64,
                    estimate: est,
                    exact: t.exact,
                    bias,
                    se,
                    error: bias.abs(),
                    ci_low: (bias.abs() - hw).max(0.0),
                    ci_high: bias.abs() + hw,
                    resolved: bias.abs() > 2.0 * hw,
                    paths: col.len(),
                });
            }
            let used: Vec<&WeakPoint> = pts.iter().filter(|p| p.resolved).collect();
            let h: Vec<f64> = used.iter().map(|p| p.h).collect();
            let e: Vec<f64> = used.iter().map(|p| p.error).collect();
            let se: Vec<f64> = used.iter().map(|p| p.se).collect();
            fits.push(weak_fit(s, t.name, &h, &e, &se, s.meta().expected_weak(&info.structure)));
            points.extend(pts);
            let mut dp = Vec::new();
            for k in 0..nl.saturating_sub(1) {
                let d: Vec<f64> = vals
                    .iter()
                    .map(|v| v[(si * nl + k) * nt + q] - v[(si * nl + k + 1) * nt + q])
                    .collect();
                let (mean, se) = if d.iter().all(|x| x.is_finite()) { mean_se(&d) } else { (f64::NAN, f64::NAN) };
                dp.push(WeakDiffPoint {
                    scheme: s.to_string(),
                    target: t.name.to_string(),
                    h: t_end / steps[k] as f64,
                    h_fine: t_end / steps[k + 1] as f64,
                    diff: mean,
                    se,
                    resolved: mean.abs() > 2.0 * 1.96 * se,
                });
            }
            if constant_ratio {
                let used: Vec<&WeakDiffPoint> = dp.iter().filter(|p| p.resolved).collect();
                let h: Vec<f64> = used.iter().map(|p| p.h).collect();
                let e: Vec<f64> = used.iter().map(|p| p.diff.abs()).collect();
                let se: Vec<f64> = used.iter().map(|p| p.se).collect();
                diff_fits.push(weak_fit(s, &format!("{} coupled", t.name), &h, &e, &se, s.meta().expected_weak(&info.structure)));
            }
            diffs.extend(dp);
        }
    }
    Ok(WeakStudy {
        problem: info,
        config: cfg.clone(),
        points,
        fits,
        diffs,
        diff_fits,
    })
}

fn weak_fit(s: SchemeName, target: &str, h: &[f64], e: &[f64], se: &[f64], expected: Option<f64>) -> OrderFit {
    let line = fit::wls(h, e, se);
    let (order, lo, hi, sse, c) = match line {
        Some(l) => (l.slope, l.slope - l.half_width, l.slope + l.half_width, l.se, l.intercept.exp()),
        None => (f64::NAN, f64::NAN, f64::NAN, f64::NAN, f64::NAN),
    };
    OrderFit {
        scheme: s.to_string(),
        target: target.to_string(),
        order,
        ci_low: lo,
        ci_high: hi,
        se: sse,
        constant: c,
        boot_low: None,
        boot_high: None,
        expected,
        h_used: h.to_vec(),
        dropped: Vec::new(),
    }
}

/// A weak error without Monte-Carlo error.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ExactWeakPoint {
    /// Scheme.
    pub scheme: String,
    /// Target.
    pub target: String,
    /// Step count.
    pub steps: u64,
    /// Step size.
    pub h: f64,
    /// `E f(X_h(T))` from the scheme's exact moment recursion.
    pub value: f64,
    /// Exact `E f(X(T))`.
    pub exact: f64,
    /// `|value − exact|`.
    pub error: f64,
}

/// Weak errors of `scheme` on a linear autonomous problem from the scheme's exact moment
/// recursion (targets: mean and second moment of each of the first four components).
/// `Ok(None)` if the problem is not linear.
pub fn exact_recursion<P: TestProblem>(problem: &P, name: SchemeName, steps: &[u64]) -> Result<Option<Vec<ExactWeakPoint>>> {
    let Some(lf) = problem.linear_form() else { return Ok(None) };
    let info = problem.info();
    let t_end = info.t_end;
    let d = problem.dim();
    let m = problem.diffusion().noise_dim();
    let x0 = problem.x0();
    let exact = lf.moments(&x0, t_end);
    let mut out = Vec::new();
    for &n in steps {
        let h = t_end / n as f64;
        let mut sch = scheme::build(problem, name, info.name)?;
        let mut probe = super::StepProbe::new(problem);
        let mut step = |x: &mut [f64], dw: &[f64], dz: &[f64]| probe.step(problem, sch.as_mut(), h, x, dw, dz);
        let zw = vec![0.0; m];
        let mut x = vec![0.0; d];
        // c = step(0, 0, 0)
        step(&mut x, &zw, &zw)?;
        let c = x.clone();
        let mut r = vec![0.0; d * d];
        for j in 0..d {
            x.fill(0.0);
            x[j] = 1.0;
            step(&mut x, &zw, &zw)?;
            for i in 0..d {
                r[i * d + j] = x[i] - c[i];
            }
        }
        // Noise map columns: ΔW_j then ΔZ_j.
        let mut sw = vec![0.0; d * m];
        let mut sz = vec![0.0; d * m];
        let mut e = vec![0.0; m];
        for j in 0..m {
            e.fill(0.0);
            e[j] = 1.0;
            x.fill(0.0);
            step(&mut x, &e, &zw)?;
            for i in 0..d {
                sw[i * m + j] = x[i] - c[i];
            }
            x.fill(0.0);
            step(&mut x, &zw, &e)?;
            for i in 0..d {
                sz[i * m + j] = x[i] - c[i];
            }
        }
        // Q = S C_ξ Sᵀ with per-component Cov(ΔW, ΔZ) = [[h, h²/2], [h²/2, h³/3]].
        let (cww, cwz, czz) = (h, h * h / 2.0, h * h * h / 3.0);
        let mut q = vec![0.0; d * d];
        for i in 0..d {
            for k in 0..d {
                let mut s = 0.0;
                for j in 0..m {
                    let (wi, zi, wk, zk) = (sw[i * m + j], sz[i * m + j], sw[k * m + j], sz[k * m + j]);
                    s += cww * wi * wk + cwz * (wi * zk + zi * wk) + czz * zi * zk;
                }
                q[i * d + k] = s;
            }
        }
        let mut mean = x0.clone();
        let mut p = vec![0.0; d * d];
        let mut tmp = vec![0.0; d * d];
        let mut mn = vec![0.0; d];
        for _ in 0..n {
            for i in 0..d {
                mn[i] = c[i] + (0..d).map(|k| r[i * d + k] * mean[k]).sum::<f64>();
            }
            mean.copy_from_slice(&mn);
            // tmp = R P; P = tmp Rᵀ + Q
            for i in 0..d {
                for k in 0..d {
                    tmp[i * d + k] = (0..d).map(|l| r[i * d + l] * p[l * d + k]).sum();
                }
            }
            for i in 0..d {
                for k in 0..d {
                    p[i * d + k] = (0..d).map(|l| tmp[i * d + l] * r[k * d + l]).sum::<f64>() + q[i * d + k];
                }
            }
        }
        for i in 0..d.min(4) {
            let second = p[i * d + i] + mean[i] * mean[i];
            for (target, value, ex) in [
                (format!("E[x{i}]"), mean[i], exact.mean[i]),
                (format!("E[x{i}^2]"), second, exact.second(i)),
            ] {
                out.push(ExactWeakPoint {
                    scheme: name.to_string(),
                    target,
                    steps: n,
                    h,
                    value,
                    exact: ex,
                    error: (value - ex).abs(),
                });
            }
        }
    }
    Ok(Some(out))
}
