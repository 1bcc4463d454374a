//! Studies: strong and weak convergence with confidence intervals, order fitting,
//! path-count planning, and work–precision (methods.md §3).
//!
//! Ensembles run in parallel with rayon over trajectories. Every trajectory's noise is fixed
//! by its global index ([`crate::brownian::rng::trajectory_key`]) and results are reduced in
//! index order, so a study gives bit-identical numbers on 1 or 2 threads.

pub mod fit;
pub mod stability;
pub mod strong;
pub mod weak;
pub mod work_precision;

pub use fit::{OrderFit, plan_paths};
pub use strong::{ReferenceCheck, StrongConfig, StrongPoint, StrongStudy};
pub use weak::{ExactWeakPoint, WeakConfig, WeakDiffPoint, WeakPoint, WeakStudy};
pub use work_precision::{Timing, TimingConfig};

use crate::brownian::{BrownianPath, BrownianTree, TreeSpec, rng::trajectory_key};
use crate::catalogue::TestProblem;
use crate::control::ConstantStep;
use crate::error::Result;
use crate::observe::NoObserver;
use crate::scheme::{self, Scheme, SchemeName};
use crate::sde::{Diffusion, Sde};
use crate::solve::{SolveOptions, SolveStats, Workspace, solve};

/// A progress bar that may be hidden (tests, scripts).
#[derive(Debug, Clone)]
pub struct Progress(Option<indicatif::ProgressBar>);

impl Progress {
    /// No output.
    pub fn hidden() -> Self {
        Progress(None)
    }

    /// A bar on stderr (indicatif hides it when stderr is not a terminal).
    pub fn bar(len: u64, message: impl Into<String>) -> Self {
        let pb = indicatif::ProgressBar::new(len);
        pb.set_style(
            indicatif::ProgressStyle::with_template("{msg:30} [{bar:40}] {pos}/{len} {elapsed_precise} eta {eta}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                .progress_chars("=> "),
        );
        pb.set_message(message.into());
        Progress(Some(pb))
    }

    /// Set length and message for the next phase.
    pub fn phase(&self, len: u64, message: impl Into<String>) {
        if let Some(pb) = &self.0 {
            pb.set_length(len);
            pb.set_position(0);
            pb.set_message(message.into());
        }
    }

    /// Advance by `n`.
    pub fn inc(&self, n: u64) {
        if let Some(pb) = &self.0 {
            pb.inc(n);
        }
    }

    /// Finish and clear.
    pub fn finish(&self) {
        if let Some(pb) = &self.0 {
            pb.finish_and_clear();
        }
    }
}

/// Noise keys of a model's Wiener components.
pub(crate) fn noise_keys<M: Sde>(model: &M) -> Vec<u64> {
    (0..model.diffusion().noise_dim()).map(|j| model.noise_key(j)).collect()
}

/// A reusable fixed-step runner for one scheme on one problem.
pub(crate) struct Runner<M: Sde> {
    scheme: Box<dyn Scheme<M>>,
    ws: Workspace,
}

impl<M: Sde> Runner<M> {
    pub(crate) fn new(model: &M, name: SchemeName, problem: &str) -> Result<Self> {
        Ok(Runner {
            scheme: scheme::build(model, name, problem)?,
            ws: Workspace::for_model(model),
        })
    }

    /// Solve with `n` fixed steps on `[0, t_end]` from `x0` on `path`; the final state in `x`.
    pub(crate) fn run(
        &mut self,
        model: &M,
        path: &mut dyn BrownianPath,
        x0: &[f64],
        t_end: f64,
        n: u64,
        x: &mut [f64],
    ) -> Result<SolveStats> {
        x.copy_from_slice(x0);
        let mut ctl = ConstantStep::new(t_end / n as f64);
        solve(
            model,
            self.scheme.as_mut(),
            path,
            &mut ctl,
            &mut NoObserver,
            &mut self.ws,
            x,
            0.0,
            t_end,
            SolveOptions::default(),
        )
    }
}

/// One trajectory of `problem` with `scheme` and `steps` fixed steps on the exact tree path
/// of trajectory `trajectory` of `seed`.
pub fn run_one<P: TestProblem>(
    problem: &P,
    scheme: SchemeName,
    steps: u64,
    seed: u64,
    trajectory: u64,
) -> Result<(Vec<f64>, SolveStats)> {
    let info = problem.info();
    let spec = TreeSpec::for_step_counts(0.0, info.t_end, &[steps], 0)?;
    let mut path = BrownianTree::new(spec, trajectory_key(seed, trajectory), &noise_keys(problem))?;
    let mut runner = Runner::new(problem, scheme, info.name)?;
    let x0 = problem.x0();
    let mut x = x0.clone();
    let stats = runner.run(problem, &mut path, &x0, info.t_end, steps, &mut x)?;
    Ok((x, stats))
}

/// Euclidean distance.
pub(crate) fn dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt()
}

/// Mean and standard error of the mean.
pub(crate) fn mean_se(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    if v.len() < 2 {
        return (mean, f64::NAN);
    }
    let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

/// The default fine-reference scheme for a noise kind: the highest-order compatible one.
pub fn default_reference(kind: crate::sde::NoiseKind) -> SchemeName {
    use crate::sde::NoiseKind::*;
    match kind {
        None | Additive => SchemeName::Sra3,
        Diagonal => SchemeName::Platen15,
        General => SchemeName::Milstein,
    }
}
