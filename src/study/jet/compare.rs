//! Scheme comparison on the jet (issue 4 item 6; methods.md §3.1–§3.4, §5.5 stage S1).
//!
//! A scene is run with `legacy-jetspin`… (any scheme, [`CompareConfig::prerun`]) from its
//! initial bead to `t₀`; from that state `X₀` (N beads, a developed jet) every scheme
//! integrates the window `[t₀, t₀ + W]` with the **bead set fixed** (no insertion, no
//! collector: the events of §5.5 would cap every strong order at 1) and the noise on. Each
//! path `p` is an exact [`BrownianTree`] keyed by `(seed, p)` and the beads' permanent noise
//! keys, so every step size and the reference see **one Brownian path** per `p`.
//!
//! * strong error: `E‖r_h(T) − r_ref(T)‖`, `‖·‖` the RMS over beads of the position error
//!   (m), with a 95 % interval `±1.96 s/√M`;
//! * weak error of the jet length `λ(T)` (m): `E[λ_h − λ_ref]` on the same paths (coupled
//!   differences, methods.md §3.2 item 2), interval `±1.96 s_Δ/√M`;
//! * the reference is `reference` at `W/(n_max·reference_factor)`, checked against half its
//!   step on the first `reference_check_paths` paths;
//! * a (scheme, h) point **diverged** if any path was stopped by the stability guard
//!   ([`super::diagnose::Guard`]: non-finite, or a bead's speed equivalent above `v_cap`);
//! * cost: wall seconds per path (median over paths; paths run in parallel, on a possibly
//!   shared machine) and drift evaluations per path.

use rayon::prelude::*;

use super::diagnose::{BeadModes, Guard, GuardConfig, stable_step};
use crate::jet::model::JetModel;
use crate::jet::run::{RunConfig, run_to_state, snapshot};
use crate::scheme::SchemeName;
use crate::jet::scene::Scene;
use crate::brownian::{BrownianTree, TreeSpec, rng::trajectory_key};
use crate::control::ConstantStep;
use crate::error::{Error, Result};
use crate::observe::Observer;
use crate::sde::{Diffusion, Sde};
use crate::solve::{SolveOptions, Workspace, solve};

/// Comparison settings.
#[derive(Debug, Clone)]
pub struct CompareConfig {
    /// Schemes compared.
    pub schemes: Vec<SchemeName>,
    /// Step counts over the window (`h = W/n`).
    pub steps: Vec<u64>,
    /// Window length `W` (s).
    pub window: f64,
    /// Start time `t₀` of the window (s).
    pub t0: f64,
    /// Scheme and step of the run from the scene's start to `t₀`.
    pub prerun: (SchemeName, f64),
    /// Reference scheme.
    pub reference: SchemeName,
    /// `h_ref = W/(n_max · reference_factor)`.
    pub reference_factor: u64,
    /// Paths on which the reference is checked against `h_ref/2`.
    pub reference_check_paths: usize,
    /// Paths.
    pub paths: usize,
    /// Seed (pre-run and paths).
    pub seed: u64,
    /// Speed-equivalent cap of the guard (m/s).
    pub v_cap: f64,
    /// Span (s) of the stability run at each `h` (path 0, from `X₀`, bead set fixed): the
    /// window `W` is a few steps at the largest `h`, too few to show an instability. The same
    /// span for every `h`, so a failure at every `h` is the fixed-bead model's own, not the
    /// scheme's.
    pub stability_span: f64,
}

/// One (scheme, step) point.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ComparePoint {
    /// Scheme (full spelling).
    pub scheme: String,
    /// Steps over the window.
    pub steps: u64,
    /// Step (s).
    pub h: f64,
    /// Mean strong error (m); NaN if diverged.
    pub strong: f64,
    /// Half-width of its 95 % interval.
    pub strong_ci: f64,
    /// Weak error of λ (m), signed; NaN if diverged.
    pub weak: f64,
    /// Half-width of its 95 % interval.
    pub weak_ci: f64,
    /// Paths stopped by the guard.
    pub diverged: usize,
    /// Paths.
    pub paths: usize,
    /// Median wall seconds per path.
    pub seconds: f64,
    /// Drift evaluations per path.
    pub drift_evals: u64,
    /// The guard's stable-step estimate at `X₀` for this scheme (s), window `W`.
    pub h_estimate: f64,
    /// Whether steps of size `h` from `X₀` over [`CompareConfig::stability_span`] (path 0)
    /// stayed within the guard.
    pub long_stable: bool,
}

/// The whole comparison.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CompareResult {
    /// Points, by scheme then step.
    pub points: Vec<ComparePoint>,
    /// Beads in the window.
    pub beads: usize,
    /// Reference step (s).
    pub h_ref: f64,
    /// Mean position difference of the reference against half its step (m), on the check paths.
    pub reference_check: f64,
    /// Mean λ(T) of the reference (m).
    pub lambda_ref: f64,
}

/// A model equal to `src` (same beads, ids, pending bead, nozzle), built afresh from `scene`
/// so that each worker has its own drift scratch.
fn replicate(scene: &Scene, src: &JetModel, seed: u64) -> Result<JetModel> {
    let (mut m, _) = JetModel::from_scene(scene, seed, 0)?;
    m.beads = src.beads.clone();
    m.pending = src.pending;
    m.next_id = src.next_id;
    m.nozzle = src.nozzle;
    m.rebuild_noise();
    Ok(m)
}

/// The stability guard as an observer: it checks every step and stops the solve when it trips.
struct Guarded {
    guard: Guard,
    tripped: bool,
}

impl Observer<JetModel> for Guarded {
    fn next_time(&self) -> Option<f64> {
        None
    }
    fn observe(&mut self, _model: &JetModel, _t: f64, _x: &[f64], _record: &()) -> Result<()> {
        Ok(())
    }
    fn wants_steps(&self) -> bool {
        true
    }
    fn step(&mut self, model: &JetModel, t0: f64, t1: f64, x0: &[f64], x1: &[f64]) -> Result<()> {
        let r = self.guard.check(model, t0, t1, x0, x1);
        self.tripped |= r.is_err();
        r
    }
}

/// One run over the window on path `path` (fixed steps `w/n` through [`solve`], the bead
/// set fixed): the final state, or `None` if the guard stopped it or the state diverged.
fn window_run(model: &JetModel, s: SchemeName, x0: &[f64], t0: f64, w: f64, n: u64, path: &mut BrownianTree, v_cap: f64) -> Result<Option<Vec<f64>>> {
    let mut sch = crate::scheme::build(model, s, &model.name)?;
    let mut x = x0.to_vec();
    let h = w / n as f64;
    let mut obs = Guarded { guard: Guard::new(s, h, GuardConfig { v_cap, window: w, ..GuardConfig::default() }), tripped: false };
    let mut ctl = ConstantStep::new(h);
    let opts = SolveOptions { blowup: f64::MAX, ..SolveOptions::default() };
    match solve(model, sch.as_mut(), path, &mut ctl, &mut obs, &mut Workspace::for_model(model), &mut x, t0, t0 + w, opts) {
        Ok(_) => Ok(Some(x)),
        Err(_) if obs.tripped => Ok(None),
        Err(Error::Diverged { .. }) => Ok(None),
        Err(e) => Err(e),
    }
}

fn rms_position(model: &JetModel, a: &[f64], b: &[f64]) -> f64 {
    let n = model.n();
    ((0..3 * n).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>() / n as f64).sqrt()
}

/// Mean and 95 % half-width `1.96·SE`.
fn mean_ci(v: &[f64]) -> (f64, f64) {
    let (mean, se) = crate::study::mean_se(v);
    (mean, 1.96 * se)
}

/// Run the comparison on `scene`; `progress` is called after each path.
pub fn compare(scene: &Scene, c: &CompareConfig, progress: &(dyn Fn() + Sync)) -> Result<CompareResult> {
    if c.steps.is_empty() || c.steps.contains(&0) || c.paths < 2 || !(c.window > 0.0) {
        return Err(Error::invalid("comparison", format!("steps {:?}, paths {}, window {}", c.steps, c.paths, c.window), "need positive step counts, at least 2 paths and a positive window"));
    }
    let mut pre = RunConfig::from_scene(scene, Some(&c.prerun.0.to_string()), Some(c.prerun.1), Some(&c.t0.to_string()), Some(c.seed))?;
    pre.print_every = c.t0;
    let (m0, x0) = run_to_state(scene, &pre)?;
    let t0 = c.t0;
    let n_max = *c.steps.iter().max().unwrap_or(&1);
    let n_ref = n_max * c.reference_factor.max(1);
    let mut counts = c.steps.clone();
    counts.extend([n_ref, 2 * n_ref]);
    let spec = TreeSpec::for_step_counts(t0, t0 + c.window, &counts, 0)?;
    let keys: Vec<u64> = (0..m0.diffusion().noise_dim()).map(|j| m0.noise_key(j)).collect();
    let mut modes = Vec::new();
    BeadModes::collect(&m0, t0, &x0, &mut modes);
    let lambda = |m: &JetModel, x: &[f64]| snapshot(m, x, t0 + c.window).lambda;
    // Per path: reference (and its check), then every (scheme, n): (error, Δλ, seconds) or None.
    type PathOut = (Vec<f64>, f64, Option<f64>, Vec<Option<(f64, f64, f64)>>);
    let per_path: Vec<Result<PathOut>> = (0..c.paths)
        .into_par_iter()
        .map(|p| -> Result<PathOut> {
            let model = replicate(scene, &m0, c.seed)?;
            let mut tree = BrownianTree::new(spec, trajectory_key(c.seed, p as u64), &keys)?;
            let xr = window_run(&model, c.reference, &x0, t0, c.window, n_ref, &mut tree, c.v_cap)?
                .ok_or_else(|| Error::invalid("reference", c.reference.to_string(), format!("was stopped by the stability guard at h = {:e} s on path {p}; use a smaller reference step", c.window / n_ref as f64)))?;
            let lr = lambda(&model, &xr);
            let check = if p < c.reference_check_paths {
                let xh = window_run(&model, c.reference, &x0, t0, c.window, 2 * n_ref, &mut tree, c.v_cap)?;
                xh.map(|xh| rms_position(&model, &xh, &xr))
            } else {
                None
            };
            let mut out = Vec::with_capacity(c.schemes.len() * c.steps.len());
            for s in &c.schemes {
                for &n in &c.steps {
                    let start = std::time::Instant::now();
                    let xh = window_run(&model, *s, &x0, t0, c.window, n, &mut tree, c.v_cap)?;
                    let secs = start.elapsed().as_secs_f64();
                    out.push(xh.map(|xh| (rms_position(&model, &xh, &xr), lambda(&model, &xh) - lr, secs)));
                }
            }
            progress();
            Ok((xr, lr, check, out))
        })
        .collect();
    let mut paths = Vec::with_capacity(per_path.len());
    for r in per_path {
        paths.push(r?);
    }
    let checks: Vec<f64> = paths.iter().filter_map(|p| p.2).collect();
    let reference_check = if checks.is_empty() { f64::NAN } else { checks.iter().sum::<f64>() / checks.len() as f64 };
    let lambda_ref = paths.iter().map(|p| p.1).sum::<f64>() / paths.len() as f64;
    // Stability runs: each h from X₀ over the stability span on path 0's noise.
    let jobs: Vec<(usize, u64)> = (0..c.schemes.len()).flat_map(|i| c.steps.iter().map(move |&n| (i, n))).collect();
    let long: Vec<Result<bool>> = jobs
        .par_iter()
        .map(|&(i, n)| -> Result<bool> {
            let model = replicate(scene, &m0, c.seed)?;
            let h = c.window / n as f64;
            let k = ((c.stability_span / h).round() as u64).max(1);
            let span = h * k as f64;
            let spec = TreeSpec::for_step_counts(t0, t0 + span, &[k], 0)?;
            let mut tree = BrownianTree::new(spec, trajectory_key(c.seed, 0), &keys)?;
            Ok(window_run(&model, c.schemes[i], &x0, t0, span, k, &mut tree, c.v_cap)?.is_some())
        })
        .collect();
    let mut long_ok = Vec::with_capacity(long.len());
    for r in long {
        long_ok.push(r?);
    }
    let mut points = Vec::new();
    for (si, s) in c.schemes.iter().enumerate() {
        let h_estimate = stable_step(&modes, s.step_class(), c.window, c.window).0;
        let evals_per_step = crate::scheme::build(&m0, *s, &m0.name)?.drift_evals_per_step() as u64;
        for (ni, &n) in c.steps.iter().enumerate() {
            let k = si * c.steps.len() + ni;
            let got: Vec<(f64, f64, f64)> = paths.iter().filter_map(|p| p.3[k]).collect();
            let diverged = paths.len() - got.len();
            let (strong, strong_ci, weak, weak_ci) = if diverged == 0 {
                let e: Vec<f64> = got.iter().map(|g| g.0).collect();
                let d: Vec<f64> = got.iter().map(|g| g.1).collect();
                let (a, b) = mean_ci(&e);
                let (w, wc) = mean_ci(&d);
                (a, b, w, wc)
            } else {
                (f64::NAN, f64::NAN, f64::NAN, f64::NAN)
            };
            let mut secs: Vec<f64> = got.iter().map(|g| g.2).collect();
            secs.sort_by(f64::total_cmp);
            let seconds = if secs.is_empty() { f64::NAN } else { secs[secs.len() / 2] };
            points.push(ComparePoint {
                scheme: s.to_string(),
                steps: n,
                h: c.window / n as f64,
                strong,
                strong_ci,
                weak,
                weak_ci,
                diverged,
                paths: paths.len(),
                seconds,
                drift_evals: evals_per_step * n,
                h_estimate,
                long_stable: long_ok[k],
            });
        }
    }
    Ok(CompareResult { points, beads: m0.n(), h_ref: c.window / n_ref as f64, reference_check, lambda_ref })
}
