//! The one time loop.
//!
//! `solve` advances a model from `t0` to `t_end` with a scheme, a Brownian path, a step
//! controller and an observer. It owns nothing that allocates per step: the increment
//! buffers and the reject copy live in a [`Workspace`] built once per model size.

use crate::brownian::BrownianPath;
use crate::control::StepController;
use crate::error::{Error, Result};
use crate::observe::Observer;
use crate::scheme::Scheme;
use crate::sde::{Diffusion, Sde};

/// Buffers reused across steps and solves.
#[derive(Debug, Clone, Default)]
pub struct Workspace {
    dw: Vec<f64>,
    dz: Vec<f64>,
    x_prev: Vec<f64>,
}

impl Workspace {
    /// Buffers for a model of state dimension `d` with `m` Wiener components.
    pub fn new(d: usize, m: usize) -> Self {
        Workspace {
            dw: vec![0.0; m],
            dz: vec![0.0; m],
            x_prev: vec![0.0; d],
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
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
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
    let may_reject = controller.may_reject();
    controller.reset(t0, t_end);
    let mut stats = SolveStats::default();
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
        {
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
            return Err(e);
        }
        if let Some((i, &v)) = x.iter().enumerate().find(|(_, v)| !(v.abs() <= opts.blowup)) {
            return Err(Error::Diverged {
                t: tn,
                h,
                component: i,
                value: v,
            });
        }
        let est = scheme.error_estimate();
        if may_reject && !controller.judge(t, tn, &ws.x_prev, x, est) {
            x.copy_from_slice(&ws.x_prev);
            stats.rejected += 1;
            continue;
        }
        if !may_reject {
            controller.judge(t, tn, &[], x, est);
        }
        stats.accepted += 1;
        t = tn;
        observer.observe(t, x);
    }
    Ok(stats)
}
