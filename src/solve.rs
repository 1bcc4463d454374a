//! The one time loop.
//!
//! `solve` advances a model from `t0` to `t_end` with a scheme, a Brownian path, a step
//! controller and an observer. It owns nothing that allocates per step: the increment
//! buffers and the reject copy live in a [`Workspace`] built once per model size.

use crate::brownian::BrownianPath;
use crate::control::{INITIAL_STEP_DRIFT_EVALS, InitialStepScratch, StepController, initial_step};
use crate::error::{Error, Result};
use crate::observe::Observer;
use crate::scheme::{Halves, Scheme};
use crate::sde::{Diffusion, Sde};

/// Buffers reused across steps and solves.
#[derive(Debug, Clone, Default)]
pub struct Workspace {
    dw: Vec<f64>,
    dz: Vec<f64>,
    x_prev: Vec<f64>,
    // Half-step increments for step doubling (Scheme::needs_halves).
    dw1: Vec<f64>,
    dz1: Vec<f64>,
    dw2: Vec<f64>,
    dz2: Vec<f64>,
    init: InitialStepScratch,
}

impl Workspace {
    /// Buffers for a model of state dimension `d` with `m` Wiener components.
    pub fn new(d: usize, m: usize) -> Self {
        Workspace {
            dw: vec![0.0; m],
            dz: vec![0.0; m],
            x_prev: vec![0.0; d],
            dw1: vec![0.0; m],
            dz1: vec![0.0; m],
            dw2: vec![0.0; m],
            dz2: vec![0.0; m],
            init: InitialStepScratch::new(d, m),
        }
    }

    /// Buffers for `model`.
    pub fn for_model<M: Sde>(model: &M) -> Self {
        Self::new(model.dim(), model.diffusion().noise_dim())
    }
}

/// Options of a solve.
#[derive(Debug, Clone, Copy)]
pub struct SolveOptions {
    /// Largest allowed `|x_i|` before the solve stops as diverged (methods.md §3.5: 1e100).
    pub blowup: f64,
    /// Step budget (accepted plus rejected).
    pub max_steps: u64,
}

impl Default for SolveOptions {
    fn default() -> Self {
        SolveOptions {
            blowup: 1e100,
            max_steps: u64::MAX,
        }
    }
}

/// Counters of a finished solve.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct SolveStats {
    /// Accepted steps.
    pub accepted: u64,
    /// Rejected steps.
    pub rejected: u64,
    /// Drift evaluations (accepted and rejected steps).
    pub drift_evals: u64,
}

/// Integrate `x` in place from `t0` to `t_end`.
///
/// Each step ends at the controller's proposal, shortened to the next observer time and to
/// `t_end`; a proposal within `1e-9·h` of either snaps onto it. After each step the state is
/// checked: a non-finite component or one above `opts.blowup` stops the solve with
/// [`Error::Diverged`] naming the time, step and component (the state then holds the
/// offending values, so nothing computed is hidden). A scheme whose step failed (an implicit
/// scheme's Newton iteration, [`Scheme::take_failure`]) stops it with that error, the state
/// left at the start of the failed step.
///
/// **Adaptive controllers** ([`StepController::may_reject`]): the state before each step is
/// kept; the controller judges the step from the scheme's error estimate *before* the
/// divergence check, so a trial step that blew up is rejected (its error is infinite) and
/// retried shorter rather than ending the solve. A rejected step is retried by asking the
/// path for the shorter interval: on a [`crate::brownian::BridgedTree`] that is the exact
/// bridge of the same path (methods.md §2.4), never fresh noise. A Newton failure is retried
/// shorter if the controller agrees ([`StepController::retry_failed`]). A controller error
/// ([`StepController::take_failure`], e.g. [`Error::StepSizeTooSmall`]) stops the solve with
/// the state at the start of the failed step; [`Error::MaxSteps`] stops it when accepted plus
/// rejected steps reach `opts.max_steps`. Without a first step of its own the controller gets
/// one from [`initial_step`] (3 drift evaluations, counted).
///
/// **Step doubling** ([`Scheme::needs_halves`]): the path is asked for the two halves of each
/// step, so the midpoint is a point of the same path, and the whole-step increments are their
/// Chen composition `ΔW = ΔW₁ + ΔW₂`, `ΔZ = ΔZ₁ + ΔZ₂ + h₂ΔW₁` (methods.md §1.1).
///
/// With a fixed-step controller and an ordinary scheme the loop does exactly what it did
/// before adaptivity existed (results are bit-identical).
#[allow(clippy::too_many_arguments)]
pub fn solve<M: Sde>(
    model: &M,
    scheme: &mut dyn Scheme<M>,
    path: &mut dyn BrownianPath,
    controller: &mut dyn StepController,
    observer: &mut dyn Observer,
    ws: &mut Workspace,
    x: &mut [f64],
    t0: f64,
    t_end: f64,
    opts: SolveOptions,
) -> Result<SolveStats> {
    let m = model.diffusion().noise_dim();
    if x.len() != model.dim() {
        return Err(Error::invalid("state length", x.len(), format!("the model has dimension {}", model.dim())));
    }
    if ws.dw.len() != m || ws.x_prev.len() != x.len() {
        *ws = Workspace::new(x.len(), m);
    }
    if path.dim() != m {
        return Err(Error::invalid(
            "Brownian path dimension",
            path.dim(),
            format!("the model has {m} Wiener components"),
        ));
    }
    let needs_dz = scheme.meta().needs_dz;
    let halves = scheme.needs_halves();
    let may_reject = controller.may_reject();
    controller.reset(t0, t_end);
    let mut stats = SolveStats::default();
    if may_reject {
        let h0 = controller
            .initial_step_norm()
            .map(|norm| initial_step(model, t0, t_end - t0, x, norm, &mut ws.init));
        if let Some(h0) = h0 {
            stats.drift_evals += INITIAL_STEP_DRIFT_EVALS;
            controller.set_initial_step(h0);
        }
    }
    let mut t = t0;
    observer.observe(t, x);
    while t < t_end {
        if stats.accepted + stats.rejected >= opts.max_steps {
            return Err(Error::MaxSteps { t, max_steps: opts.max_steps });
        }
        let mut tn = controller.propose(t);
        let h_prop = tn - t;
        if !(h_prop > 0.0) {
            return Err(Error::StepSizeTooSmall { t, h: h_prop });
        }
        let mut cap = t_end;
        if let Some(ts) = observer.next_time() {
            if ts > t && ts < cap {
                cap = ts;
            }
        }
        if tn > cap - 1e-9 * h_prop {
            tn = cap;
        }
        let h = tn - t;
        if halves {
            let tm = t + 0.5 * h;
            {
                let (dz1, dz2) = if needs_dz { (Some(&mut ws.dz1[..]), Some(&mut ws.dz2[..])) } else { (None, None) };
                path.increment(t, tm, &mut ws.dw1, dz1)?;
                path.increment(tm, tn, &mut ws.dw2, dz2)?;
            }
            let h2 = tn - tm;
            for j in 0..m {
                ws.dw[j] = ws.dw1[j] + ws.dw2[j];
                if needs_dz {
                    ws.dz[j] = ws.dz1[j] + ws.dz2[j] + h2 * ws.dw1[j];
                }
            }
            let e: &[f64] = &[];
            scheme.set_halves(&Halves {
                h1: tm - t,
                dw1: &ws.dw1,
                dz1: if needs_dz { &ws.dz1 } else { e },
                h2,
                dw2: &ws.dw2,
                dz2: if needs_dz { &ws.dz2 } else { e },
            });
        } else {
            let dz = if needs_dz { Some(&mut ws.dz[..]) } else { None };
            path.increment(t, tn, &mut ws.dw, dz)?;
        }
        if may_reject {
            ws.x_prev.copy_from_slice(x);
        }
        let dz: &[f64] = if needs_dz { &ws.dz } else { &[] };
        scheme.step(model, t, h, x, &ws.dw, dz);
        // Read after the step: implicit schemes' cost varies with their Newton iterations.
        stats.drift_evals += scheme.drift_evals_per_step() as u64;
        if let Some(e) = scheme.take_failure() {
            if may_reject && controller.retry_failed(t, tn) {
                x.copy_from_slice(&ws.x_prev);
                stats.rejected += 1;
                continue;
            }
            return Err(e);
        }
        if may_reject {
            // Judge first: a trial step that blew up has an infinite error and is retried.
            let ok = controller.judge(t, tn, &ws.x_prev, x, scheme.error_estimate());
            if let Some(e) = controller.take_failure() {
                x.copy_from_slice(&ws.x_prev);
                return Err(e);
            }
            if !ok {
                x.copy_from_slice(&ws.x_prev);
                stats.rejected += 1;
                continue;
            }
            check_finite(x, tn, h, opts.blowup)?;
        } else {
            check_finite(x, tn, h, opts.blowup)?;
            controller.judge(t, tn, &[], x, scheme.error_estimate());
        }
        stats.accepted += 1;
        t = tn;
        path.advance(t);
        observer.observe(t, x);
    }
    Ok(stats)
}

/// [`Error::Diverged`] at the first component that is non-finite or above `blowup`.
#[inline]
fn check_finite(x: &[f64], t: f64, h: f64, blowup: f64) -> Result<()> {
    if let Some((i, &v)) = x.iter().enumerate().find(|(_, v)| !(v.abs() <= blowup)) {
        return Err(Error::Diverged {
            t,
            h,
            component: i,
            value: v,
        });
    }
    Ok(())
}
