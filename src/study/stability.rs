//! Stability studies (methods.md §1.12, §3.5 items 1–3): the mean-square stability region of
//! every scheme on `dX = λX dt + μX dW`, and the stationary-variance ratio `V_h/V` on the
//! stiff OU test, each measured by simulating the implementation and set against the closed
//! forms.
//!
//! # Mean-square stability
//! On the test equation every scheme here is linear and homogeneous: one step is
//! `X_{n+1} = R_n X_n`, with amplification factors `R_n` that are i.i.d. (they depend only on
//! the step's increments) and independent of `X_n`. Hence `E X_n² = (E R²)ⁿ X₀²` exactly, and
//! the scheme is MS-stable iff `E R² < 1`. The analytic `E R²(x, y)`, `x = λh`, `y = μ√h`, is
//! [`ms_second_moment`].
//!
//! **Measurement** ([`ms_region`]): at each grid point `(λh, μ²h)` (h = 1, μ > 0) the
//! scheme's own `step` is run once from `X₀ = 1` for `K` random increment pairs
//! `(ΔW, ΔZ)` ([`unit_increments`]), and `E R²` is estimated by the mean of `X₁²`, with its
//! standard error. **Decision rule**: measured stable iff the estimate is `< 1`; a point is
//! *decided* when the estimate is more than 1.96 standard errors from 1.
//!
//! Sampling ([`unit_increments`]): stratified Monte Carlo in `ΔW` — `K/2` strata of equal
//! width on `[−8, 8]`, two independent uniform draws in each, weighted by the normal density
//! (`E f(ΔW) ≈ Σ_k w_k f(ΔW_k)`, `w_k = δφ(ΔW_k)/2`, `δ` the stratum width) — and the Lévy
//! area drawn from its own law, independently. The estimate is unbiased up to the omitted
//! tails `|ΔW| > 8` (below 1e-8 relative for the polynomial `R²` here) and its standard error
//! comes from the two draws of each stratum. Plain Monte Carlo would not do: `R` contains
//! `ΔW³` terms (Milstein, Platen, trapezoidal 1.5), so `E R²` needs `E ΔW⁶ = 15`, which a
//! sample mean estimates badly (15 % standard error at `K = 2000`, skewed by rare large
//! draws: the Platen and trapezoidal boundaries came out one or two grid cells off, and
//! equiprobable strata still left them 1 % low). The same `K` draws (fixed seed) are used at
//! every grid point and for every scheme (common random numbers), so the measured `E R²` is
//! a smooth function on the grid and the measured boundary a curve.
//!
//! Why one step and not `E X_n²` after `n` steps by Monte Carlo: the `n`-step estimator is a
//! mean of products of `n` factors, heavy-tailed, and dominated by rare paths. Where
//! `E R² > 1` but `E ln R² < 0` (much of the region near the boundary) the typical path
//! decays: for EM at `(λh, μ²h) = (−1.1, 1.1)`, `E R² = 1.11` and `E X₅₀² = 185`, but the
//! Monte-Carlo estimate from 10⁵ paths was 2·10⁻⁶ (seen). The one-step estimate involves no
//! product. [`second_moment_after`] runs the `n`-step experiment through the full solve loop;
//! the tests use it with few steps (n = 5) to confirm `E X_n² = (E R²)ⁿ` at points on each
//! side of the boundary (§3.5.1).
//!
//! Schemes for additive noise only (`sra1`, `sra3`, `heun-weak2`, `baoab-j`) do not apply to
//! multiplicative noise; for them the region is evaluated on the `μ = 0` axis only (the
//! deterministic stability `R(x)² < 1`, simulated on OU with σ = 0; `baoab-j` with the OU's
//! exact linear-drag flow, `R = e^x`).
//!
//! # OU stationary variance
//! [`ou_variance`]: on T2 (`λ = −10⁶`, `σ = 10³`, `V = 0.5`) with `h = x/λ`, independent
//! chains started at 0 run through the solve loop (grid path, fixed step); after a burn-in of
//! `40/(1 − R²)` steps (`R` the scheme's deterministic factor, probed from its step with zero
//! increments, so the transient `R^{2n}` is below `e^{−40}`) each chain averages `X_n²` over
//! `N` steps. Chains are independent batches: the ratio is the mean over chains divided by
//! `V`, with a Student-t 95 % interval from their spread. `N` is chosen from the integrated
//! autocorrelation time of `X²`, `(1 + R²)/(1 − R²)`, for a target relative standard error.
//! A scheme with `|R| ≥ 1` is run until it trips the solve loop's blow-up check
//! (`|X| > 1e100` or NaN) and reported as diverged (ratio `inf`).

use rayon::prelude::*;
use statrs::distribution::{ContinuousCDF, StudentsT};

use super::Progress;
use crate::brownian::{GridPath, rng::{KeyedRng, combine, trajectory_key}};
use crate::catalogue::{gbm::Gbm, ou::Ou};
use crate::control::ConstantStep;
use crate::error::{Error, Result};
use crate::observe::Observer;
use crate::scheme::{self, SchemeName};
use crate::sde::Sde;
use crate::solve::{SolveOptions, Workspace, solve};

/// The scheme's deterministic amplification `R(x)` on `x' = λx`, `x = λh`
/// ([`Stability::factor`](crate::scheme::Stability) in the scheme's file; NaN for a scheme
/// without a scalar form — a model's own).
///
/// `baoab-j` is given for the catalogue OU's split (linear drag as the exact dissipative
/// flow): `R = e^x`.
pub fn deterministic_factor(name: SchemeName, x: f64) -> f64 {
    name.meta().stability.factor.map_or(f64::NAN, |r| r(theta(name), x))
}

/// θ of the name, NaN for a scheme without a parameter (what the closed forms take).
fn theta(name: SchemeName) -> f64 {
    name.theta().unwrap_or(f64::NAN)
}

/// Whether the scheme integrates the multiplicative test equation (diagonal noise).
pub fn ms_applies(name: SchemeName) -> bool {
    name.meta().noise.contains(&crate::sde::NoiseKind::Diagonal)
}

/// Analytic `E R²` of one step on `dX = λX dt + μX dW`, with `x = λh` and `y = μ√h` (signed),
/// where it is known (methods.md §1.2–§1.9; each scheme's
/// [`Stability::ms_second_moment`](crate::scheme::Stability)):
///
/// | scheme | `E R²` |
/// |---|---|
/// | em | `(1+x)² + y²` |
/// | milstein | `(1+x)² + y² + y⁴/2` |
/// | platen15 | `(1+x+x²/2)² + y²(1+x)² + y⁴/2 + y⁴(x+y)²/6` |
/// | theta-em | `((1+(1−θ)x)² + y²)/(1−θx)²` |
/// | theta-milstein | `((1+(1−θ)x)² + y² + y⁴/2)/(1−θx)²` |
/// | ssbe | `(1+y²)/(1−x)²` |
/// | trapezoidal15 | `[(1+x/2)²(1+y²) + y⁴/2 + y⁴(x+y)²/6]/(1−x/2)²` |
///
/// In the 1.5 schemes the `ΔZ` of the `J_a b` term cancels against the `ΔZ` of the
/// `L⁰b I_(0,1)` term on this equation (both are `λμX`), leaving `λμX hΔW`: the noise
/// coefficient is `y(1+x)` (Platen) and `y(1+x/2)/(1−x/2)` (trapezoidal), and `R` depends on
/// `ΔW` only. Schemes for additive noise only have `R(x)²` at `y = 0` and `None` otherwise.
pub fn ms_second_moment(name: SchemeName, x: f64, y: f64) -> Option<f64> {
    let st = name.meta().stability;
    match st.ms_second_moment {
        Some(f) => Some(f(theta(name), x, y)),
        None if y == 0.0 => st.factor.map(|r| r(theta(name), x).powi(2)),
        None => None,
    }
}

/// Analytic stationary-variance ratio `V_h/V` on OU `dX = λX dt + σ dW`, `x = λh < 0`
/// (methods.md §1.12 and T1; `inf` where the scheme is unstable, `|R(x)| ≥ 1`; each scheme's
/// [`Stability::ou_ratio`](crate::scheme::Stability), NaN for one without it):
///
/// | scheme | `V_h/V` |
/// |---|---|
/// | em, milstein | `1/(1 + x/2)` |
/// | platen15, sra1 | `8(x²+3x+3)/(3(x+2)(x²+2x+4))` |
/// | sra3 | `24(x²+3x+3)/((x²+3x+6)(x³+3x²+6x+12))` |
/// | heun-weak2 | `(2+x)/(2+x+x²/2)` |
/// | theta-em, theta-milstein | `1/(1 + (1−2θ)x/2)` |
/// | ssbe | `2(1−x)²/(2−x)` |
/// | trapezoidal15 | `1 + x²/12` |
/// | baoab-j | `x/sinh x` (linear drag as the exact D flow: `X' = e^x X + e^{x/2}σΔW`) |
pub fn ou_ratio(name: SchemeName, x: f64) -> f64 {
    if deterministic_factor(name, x).abs() >= 1.0 {
        return f64::INFINITY;
    }
    name.meta().stability.ou_ratio.map_or(f64::NAN, |v| v(theta(name), x))
}

/// Configuration of the mean-square region.
#[derive(Debug, Clone, serde::Serialize)]
pub struct MsConfig {
    /// Schemes.
    pub schemes: Vec<SchemeName>,
    /// `λh` values (negative).
    pub lambda_h: Vec<f64>,
    /// `μ²h` values (non-negative; include 0 for the additive-only schemes).
    pub mu2_h: Vec<f64>,
    /// Increment pairs `K` per grid point.
    pub samples: usize,
    /// Seed of the increments.
    pub seed: u64,
}

impl MsConfig {
    /// `nx × ny` grid: `λh = −L(i + ½)/nx` (cell centres, so no point sits on a simple
    /// analytic boundary such as EM's `x = −1`), `μ²h = Y j/(ny − 1)` (from the μ = 0 axis).
    pub fn grid(schemes: Vec<SchemeName>, nx: usize, ny: usize, lambda_max: f64, mu2_max: f64, samples: usize, seed: u64) -> Self {
        MsConfig {
            schemes,
            lambda_h: (0..nx).map(|i| -lambda_max * (i as f64 + 0.5) / nx as f64).collect(),
            mu2_h: (0..ny).map(|j| if ny > 1 { mu2_max * j as f64 / (ny - 1) as f64 } else { 0.0 }).collect(),
            samples,
            seed,
        }
    }
}

/// One grid point of the mean-square region.
#[derive(Debug, Clone, serde::Serialize)]
pub struct MsPoint {
    /// Scheme.
    pub scheme: String,
    /// `λh`.
    pub lambda_h: f64,
    /// `μ²h`.
    pub mu2_h: f64,
    /// Monte-Carlo `E R²` of the implementation's step.
    pub er2_measured: f64,
    /// Its standard error.
    pub er2_se: f64,
    /// Analytic `E R²` (NaN where unknown).
    pub er2_analytic: f64,
    /// `er2_measured < 1`.
    pub measured_stable: bool,
    /// `er2_analytic < 1` (`None` where unknown).
    pub analytic_stable: Option<bool>,
    /// `|er2_measured − 1| > 1.96 · er2_se`.
    pub decided: bool,
}

/// Half-width of the stratified range of `ΔW` (unit step).
const STRATA_RANGE: f64 = 8.0;

/// Weighted increments `(ΔW, ΔZ, w)` of a unit step for the stratified estimator
/// `E f ≈ Σ_k w_k f(ΔW_k, ΔZ_k)`: draws `2s, 2s + 1` lie in stratum `s` of `S = ⌈samples/2⌉`
/// strata of width `δ = 16/S` on `[−8, 8]`, `ΔW = −8 + (s + u)δ` with `u ~ U(0, 1)`, weight
/// `w = δφ(ΔW)/2`; `ΔZ = ½(ΔW + U₂/√3)` with `U₂ ~ N(0, 1)` independent (methods.md §1.1).
/// From the keyed stream of `seed`; `2S` draws.
pub fn unit_increments(samples: usize, seed: u64) -> Vec<(f64, f64, f64)> {
    use rand_core::Rng;
    let strata = samples.div_ceil(2).max(1);
    let width = 2.0 * STRATA_RANGE / strata as f64;
    let inv_sqrt_2pi = 1.0 / (2.0 * std::f64::consts::PI).sqrt();
    (0..2 * strata)
        .map(|k| {
            let mut r = KeyedRng::new(combine(combine(seed, 0x4D53), k as u64));
            let u = (r.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
            let dw = -STRATA_RANGE + ((k / 2) as f64 + u) * width;
            let w = 0.5 * width * inv_sqrt_2pi * (-0.5 * dw * dw).exp();
            let u2 = r.normal();
            (dw, 0.5 * (dw + u2 / 3f64.sqrt()), w)
        })
        .collect()
}

/// Stratified estimate and standard error of `E R²` from `incs` ([`unit_increments`]; the
/// variance of stratum `s` is estimated from its two draws, `Var = Σ_s (w₁R₁² − w₂R₂²)²`),
/// for one step of `name` at `h = 1` from `X₀ = 1` on the scalar `model`.
fn one_step_r2<M: Sde + 'static>(model: &M, name: SchemeName, incs: &[(f64, f64, f64)]) -> Result<(f64, f64)> {
    let mut s = scheme::build(model, name, "stability test equation")?;
    let mut probe = super::StepProbe::new(model);
    let (mut sum, mut var) = (0.0, 0.0);
    let mut x = [0.0];
    for pair in incs.chunks_exact(2) {
        let mut f = [0.0; 2];
        for (q, &(dw, dz, w)) in pair.iter().enumerate() {
            x[0] = 1.0;
            probe.step(model, s.as_mut(), 1.0, &mut x, &[dw], &[dz])?;
            f[q] = w * x[0] * x[0];
        }
        sum += f[0] + f[1];
        var += (f[0] - f[1]) * (f[0] - f[1]);
    }
    Ok((sum, var.sqrt()))
}

/// The measured and analytic mean-square region of every scheme in `cfg` (rows scheme-major,
/// then `λh`, then `μ²h`). Additive-only schemes get the `μ²h = 0` row only.
pub fn ms_region(cfg: &MsConfig, progress: &Progress) -> Result<Vec<MsPoint>> {
    if cfg.samples < 2 {
        return Err(Error::invalid("samples", cfg.samples, "need at least 2 increment pairs per grid point"));
    }
    if let Some(&x) = cfg.lambda_h.iter().find(|x| !(x.is_finite() && **x < 0.0)) {
        return Err(Error::invalid("λh", x, "the test equation needs λ < 0"));
    }
    if let Some(&y) = cfg.mu2_h.iter().find(|y| !(y.is_finite() && **y >= 0.0)) {
        return Err(Error::invalid("μ²h", y, "must be a finite number ≥ 0"));
    }
    let incs = unit_increments(cfg.samples, cfg.seed);
    let mut out = Vec::new();
    for &name in &cfg.schemes {
        let diag = ms_applies(name);
        let grid: Vec<(f64, f64)> = cfg
            .lambda_h
            .iter()
            .flat_map(|&x| cfg.mu2_h.iter().filter(move |&&y2| diag || y2 == 0.0).map(move |&y2| (x, y2)))
            .collect();
        progress.phase(grid.len() as u64, format!("MS region {name}"));
        let pts: Vec<Result<MsPoint>> = grid
            .par_iter()
            .map(|&(x, y2)| {
                let mu = y2.sqrt();
                let (m, se) = if diag {
                    one_step_r2(&Gbm::new("ms-test", "dX = λX dt + μX dW", x, mu, 1.0, 1.0), name, &incs)?
                } else {
                    one_step_r2(&Ou::new("ms-test", x, 0.0, 1.0, 1.0), name, &incs)?
                };
                let an = ms_second_moment(name, x, mu);
                progress.inc(1);
                Ok(MsPoint {
                    scheme: name.to_string(),
                    lambda_h: x,
                    mu2_h: y2,
                    er2_measured: m,
                    er2_se: se,
                    er2_analytic: an.unwrap_or(f64::NAN),
                    measured_stable: m < 1.0,
                    analytic_stable: an.map(|v| v < 1.0),
                    decided: (m - 1.0).abs() > 1.96 * se,
                })
            })
            .collect();
        for p in pts {
            out.push(p?);
        }
    }
    Ok(out)
}

/// Monte-Carlo `E X_n²` (and its standard error) after `steps` steps of `name` at `h = 1`
/// on `dX = λX dt + μX dW` from `X₀ = 1`, through the full solve loop on grid paths
/// (`paths` trajectories of `seed`). A diverged path counts as `+∞`.
pub fn second_moment_after(name: SchemeName, lambda_h: f64, mu2_h: f64, steps: u64, paths: usize, seed: u64) -> Result<(f64, f64)> {
    let model = Gbm::new("ms-test", "dX = λX dt + μX dW", lambda_h, mu2_h.sqrt(), 1.0, steps as f64);
    let keys = [model.noise_key(0)];
    let vals: Vec<Result<f64>> = (0..paths)
        .into_par_iter()
        .map(|p| {
            let mut s = scheme::build(&model, name, "stability test equation")?;
            let mut path = GridPath::new(0.0, 1.0, trajectory_key(seed, p as u64), &keys)?;
            let mut ws = Workspace::for_model(&model);
            let mut x = [1.0];
            let mut ctl = ConstantStep::new(1.0);
            match solve(&model, s.as_mut(), &mut path, &mut ctl, &mut crate::observe::NoObserver, &mut ws, &mut x, 0.0, steps as f64, SolveOptions::default()) {
                Ok(_) => Ok(x[0] * x[0]),
                Err(Error::Diverged { .. }) => Ok(f64::INFINITY),
                Err(e) => Err(e),
            }
        })
        .collect();
    let v: Vec<f64> = vals.into_iter().collect::<Result<_>>()?;
    Ok(super::mean_se(&v))
}

/// Configuration of the OU stationary-variance study.
#[derive(Debug, Clone, serde::Serialize)]
pub struct OuVarianceConfig {
    /// Schemes.
    pub schemes: Vec<SchemeName>,
    /// `x = λh` values (negative).
    pub lambda_h: Vec<f64>,
    /// Independent chains per point (at least 2).
    pub chains: usize,
    /// Target relative standard error of the ratio (sets the chain length).
    pub rel_se: f64,
    /// Cap on the sampled steps per chain.
    pub max_steps: u64,
    /// Seed.
    pub seed: u64,
}

impl OuVarianceConfig {
    /// Defaults: `x ∈ {−0.1, −0.5, −1, −1.5, −1.9, −3, −10, −100, −1000}` (T1/T2 and
    /// §3.5.2), 16 chains, 1 % relative standard error, at most 2·10⁵ steps per chain.
    pub fn standard(schemes: Vec<SchemeName>, seed: u64) -> Self {
        OuVarianceConfig {
            schemes,
            lambda_h: vec![-0.1, -0.5, -1.0, -1.5, -1.9, -3.0, -10.0, -100.0, -1000.0],
            chains: 16,
            rel_se: 0.01,
            max_steps: 200_000,
            seed,
        }
    }
}

/// One (scheme, `λh`) point of the OU study.
#[derive(Debug, Clone, serde::Serialize)]
pub struct OuVariancePoint {
    /// Scheme.
    pub scheme: String,
    /// `x = λh`.
    pub lambda_h: f64,
    /// Measured `V_h/V` (`inf` if diverged).
    pub ratio_measured: f64,
    /// Lower end of the 95 % interval.
    pub ci_low: f64,
    /// Upper end.
    pub ci_high: f64,
    /// Analytic `V_h/V` ([`ou_ratio`]).
    pub ratio_analytic: f64,
    /// The run tripped the blow-up check.
    pub diverged: bool,
    /// The scheme's deterministic factor `R`, probed from its step.
    pub r: f64,
    /// Burn-in steps per chain.
    pub burn_in: u64,
    /// Sampled steps per chain.
    pub steps_per_chain: u64,
    /// Chains.
    pub chains: usize,
}

/// Accumulates `Σ X²` over the steps after a burn-in.
struct SecondMoment {
    burn: u64,
    seen: u64,
    sum: f64,
    n: u64,
}

impl<M> Observer<M> for SecondMoment {
    fn next_time(&self) -> Option<f64> {
        None
    }
    fn observe(&mut self, _model: &M, _t: f64, x: &[f64], _record: &()) -> crate::Result<()> {
        // The first call is the initial state (step 0).
        if self.seen > self.burn {
            self.sum += x[0] * x[0];
            self.n += 1;
        }
        self.seen += 1;
        Ok(())
    }
}

/// Run `n_steps` steps of `name` on `model` at step `h` from `x0` on the grid path of chain
/// `chain`; `Σ X²` after `burn` steps and the count, or `None` if the run diverged.
#[allow(clippy::too_many_arguments)]
fn chain<M: Sde + 'static>(model: &M, name: SchemeName, h: f64, x0: f64, burn: u64, n_steps: u64, seed: u64, chain: u64) -> Result<Option<(f64, u64)>> {
    let mut s = scheme::build(model, name, "stiff-ou")?;
    let mut path = GridPath::new(0.0, h, trajectory_key(seed, chain), &[model.noise_key(0)])?;
    let mut ws = Workspace::for_model(model);
    let mut obs = SecondMoment { burn, seen: 0, sum: 0.0, n: 0 };
    let mut x = [x0];
    let mut ctl = ConstantStep::new(h);
    match solve(model, s.as_mut(), &mut path, &mut ctl, &mut obs, &mut ws, &mut x, 0.0, h * n_steps as f64, SolveOptions::default()) {
        Ok(_) => Ok(Some((obs.sum, obs.n))),
        Err(Error::Diverged { .. }) => Ok(None),
        Err(e) => Err(e),
    }
}

/// The measured and analytic stationary-variance ratio on the stiff OU (T2) for every scheme
/// and `λh` of `cfg` (rows scheme-major).
pub fn ou_variance(cfg: &OuVarianceConfig, progress: &Progress) -> Result<Vec<OuVariancePoint>> {
    if cfg.chains < 2 {
        return Err(Error::invalid("chains", cfg.chains, "need at least 2 independent chains for an interval"));
    }
    if !(cfg.rel_se > 0.0) {
        return Err(Error::invalid("rel_se", cfg.rel_se, "must be positive"));
    }
    if let Some(&x) = cfg.lambda_h.iter().find(|x| !(x.is_finite() && **x < 0.0)) {
        return Err(Error::invalid("λh", x, "the OU test needs λh < 0"));
    }
    let model = Ou::stiff();
    let v = -model.sigma * model.sigma / (2.0 * model.lambda);
    let tq = StudentsT::new(0.0, 1.0, (cfg.chains - 1) as f64)
        .map(|d| d.inverse_cdf(0.975))
        .map_err(|e| Error::invalid("chains", cfg.chains, e.to_string()))?;
    let mut out = Vec::new();
    progress.phase((cfg.schemes.len() * cfg.lambda_h.len()) as u64, "OU stationary variance");
    for &name in &cfg.schemes {
        for &x in &cfg.lambda_h {
            let h = x / model.lambda;
            // R from the scheme's own step with zero increments.
            let r = {
                let mut s = scheme::build(&model, name, "stiff-ou")?;
                let mut y = [1.0];
                super::StepProbe::new(&model).step(&model, s.as_mut(), h, &mut y, &[0.0], &[0.0])?;
                y[0]
            };
            let analytic = ou_ratio(name, x);
            let mut point = OuVariancePoint {
                scheme: name.to_string(),
                lambda_h: x,
                ratio_measured: f64::INFINITY,
                ci_low: f64::NAN,
                ci_high: f64::NAN,
                ratio_analytic: analytic,
                diverged: false,
                r,
                burn_in: 0,
                steps_per_chain: 0,
                chains: cfg.chains,
            };
            if !(r.abs() < 1.0) {
                // Unstable: show that the solve loop detects the blow-up.
                let steps = 100_000u64;
                point.steps_per_chain = steps;
                point.chains = 1;
                match chain(&model, name, h, 1.0, 0, steps, cfg.seed, 0)? {
                    None => point.diverged = true,
                    Some((sum, n)) => point.ratio_measured = sum / n.max(1) as f64 / v,
                }
            } else {
                let r2 = r * r;
                let burn = ((40.0 / (1.0 - r2)).ceil() as u64).max(20);
                let tau = (1.0 + r2) / (1.0 - r2);
                let want = (2.0 * tau / (cfg.chains as f64 * cfg.rel_se * cfg.rel_se)).ceil() as u64;
                let n = want.clamp(2000, cfg.max_steps.max(2000));
                point.burn_in = burn;
                point.steps_per_chain = n;
                let means: Vec<Result<Option<f64>>> = (0..cfg.chains as u64)
                    .into_par_iter()
                    .map(|c| Ok(chain(&model, name, h, 0.0, burn, burn + n, cfg.seed, c)?.map(|(s, k)| s / k.max(1) as f64)))
                    .collect();
                let means: Vec<Option<f64>> = means.into_iter().collect::<Result<_>>()?;
                if means.iter().any(|m| m.is_none()) {
                    point.diverged = true;
                } else {
                    let m: Vec<f64> = means.into_iter().flatten().collect();
                    let (mean, se) = super::mean_se(&m);
                    point.ratio_measured = mean / v;
                    point.ci_low = (mean - tq * se) / v;
                    point.ci_high = (mean + tq * se) / v;
                }
            }
            progress.inc(1);
            out.push(point);
        }
    }
    Ok(out)
}
