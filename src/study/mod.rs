//! Studies: strong and weak convergence with confidence intervals, order fitting,
//! path-count planning, and work–precision (methods.md §3).
//!
//! Ensembles run in parallel with rayon over trajectories. Every trajectory's noise is fixed
//! by its global index ([`crate::brownian::rng::trajectory_key`]) and results are reduced in
//! index order, so a study gives bit-identical numbers on 1 or 2 threads.

pub mod dt;
pub mod fit;
pub mod jet;
pub mod problem;
pub mod shard;
pub mod stability;
pub mod strong;
pub mod weak;
pub mod work_precision;

pub use dt::{DtConfig, DtKind, DtResult, Observable};
pub use fit::{OrderFit, plan_paths};
pub use problem::{Problem, all_problems, problem};
pub use strong::{ReferenceCheck, StrongConfig, StrongPoint, StrongStudy};
pub use weak::{ExactWeakPoint, WeakConfig, WeakDiffPoint, WeakPoint, WeakStudy};
pub use work_precision::{AdaptivePoint, AdaptiveWp, AdaptiveWpConfig, Timing, TimingConfig};

use crate::brownian::{BridgedTree, BrownianPath, BrownianTree, TreeSpec, rng::trajectory_key};
use crate::catalogue::TestProblem;
use crate::control::{ConstantStep, ErrorNorm, PiConfig, PiController, PiCounters};
use crate::error::{Error, Result};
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

/// A probe of a scheme's one-step map `x ← Φ_h(x; ΔW, ΔZ)` with chosen increments, through the
/// solve loop on a [`crate::brownian::Replay`] path: the stability and weak studies' exact
/// probes (stratified increments, unit vectors, zeros). The loop's divergence bound is off
/// (`inf`), as a direct step had none; a non-finite result or a Newton failure is an error.
pub(crate) struct StepProbe {
    path: crate::brownian::Replay,
    ws: Workspace,
}

impl StepProbe {
    /// For `model`'s dimensions.
    pub(crate) fn new<M: Sde>(model: &M) -> Self {
        StepProbe { path: crate::brownian::Replay::new(model.diffusion().noise_dim()), ws: Workspace::for_model(model) }
    }

    /// One step of `scheme` over `[0, h]` from `x` with increments `dw`, `dz`.
    pub(crate) fn step<M: Sde>(&mut self, model: &M, scheme: &mut dyn Scheme<M>, h: f64, x: &mut [f64], dw: &[f64], dz: &[f64]) -> Result<()> {
        self.path.set(0.0, h, dw, dz);
        let opts = SolveOptions { blowup: f64::INFINITY, max_steps: 1 };
        solve(model, scheme, &mut self.path, &mut ConstantStep::new(h), &mut NoObserver, &mut self.ws, x, 0.0, h, opts).map(|_| ())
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

impl<M: Sde + 'static> Runner<M> {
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

pub use crate::scheme::doubling::Estimator;

/// Settings of adaptive runs: the tolerance `tol` sets `atol = rtol = tol` on one block
/// ([`ErrorNorm::tol`]; catalogue states are of order one).
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct AdaptiveConfig {
    /// Error estimator.
    pub estimator: Estimator,
    /// PI-controller settings.
    pub pi: PiConfig,
    /// Step budget per solve, accepted plus rejected ([`Error::MaxSteps`] beyond it).
    pub max_steps: u64,
}

impl Default for AdaptiveConfig {
    fn default() -> Self {
        AdaptiveConfig {
            estimator: Estimator::Auto,
            pi: PiConfig::default(),
            max_steps: 10_000_000,
        }
    }
}

/// One adaptive solve's outcome.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct AdaptiveStats {
    /// The solve loop's counters (drift evaluations include rejected steps and the initial
    /// step rule).
    pub solve: SolveStats,
    /// The controller's counters.
    pub controller: PiCounters,
}

/// A reusable adaptive runner for one scheme on one problem: PI control on the chosen error
/// estimate, on a [`BridgedTree`] (rejections retried on the same path).
pub struct AdaptiveRunner<M: Sde> {
    scheme: Box<dyn Scheme<M>>,
    ctl: PiController,
    ws: Workspace,
    cfg: AdaptiveConfig,
    estimator: Estimator,
}

impl<M: Sde + 'static> AdaptiveRunner<M> {
    /// Runner for scheme `name` at tolerance `tol`.
    pub fn new(model: &M, name: SchemeName, problem: &str, tol: f64, cfg: AdaptiveConfig) -> Result<Self> {
        let estimator = cfg.estimator.resolve(name)?;
        let scheme = scheme::build_estimating(model, name, problem, estimator)?;
        let norm = ErrorNorm::tol(tol)?;
        norm.check_dim(model.dim())?;
        Ok(AdaptiveRunner {
            scheme,
            ctl: PiController::new(norm, cfg.pi)?,
            ws: Workspace::for_model(model),
            cfg,
            estimator,
        })
    }

    /// The estimator in use (`Embedded` or `Doubling`).
    pub fn estimator(&self) -> Estimator {
        self.estimator
    }

    /// Change the tolerance (between runs).
    pub fn set_tol(&mut self, tol: f64) -> Result<()> {
        self.ctl = PiController::new(ErrorNorm::tol(tol)?, self.cfg.pi)?;
        Ok(())
    }

    /// Solve adaptively on `[0, t_end]` from `x0` on `path`; the final state in `x`.
    pub fn run(&mut self, model: &M, path: &mut dyn BrownianPath, x0: &[f64], t_end: f64, x: &mut [f64]) -> Result<AdaptiveStats> {
        x.copy_from_slice(x0);
        let opts = SolveOptions {
            max_steps: self.cfg.max_steps,
            ..SolveOptions::default()
        };
        let solve = solve(model, self.scheme.as_mut(), path, &mut self.ctl, &mut NoObserver, &mut self.ws, x, 0.0, t_end, opts)?;
        Ok(AdaptiveStats {
            solve,
            controller: self.ctl.counters(),
        })
    }
}

/// One adaptive trajectory of `problem` with `scheme` at tolerance `tol`, on the exact path
/// of trajectory `trajectory` of `seed`: the lattice of the tree `spec` (the tree a fixed
/// study with the same spec uses) refined between nodes by the exact bridge ([`BridgedTree`]).
pub fn run_adaptive_one<P: TestProblem>(
    problem: &P,
    scheme: SchemeName,
    tol: f64,
    cfg: AdaptiveConfig,
    spec: TreeSpec,
    seed: u64,
    trajectory: u64,
) -> Result<(Vec<f64>, AdaptiveStats)> {
    let info = problem.info();
    let mut path = BridgedTree::new(spec, trajectory_key(seed, trajectory), &noise_keys(problem))?;
    let mut runner = AdaptiveRunner::new(problem, scheme, info.name, tol, cfg)?;
    let x0 = problem.x0();
    let mut x = x0.clone();
    let stats = runner.run(problem, &mut path, &x0, info.t_end, &mut x)?;
    Ok((x, stats))
}

/// Code generic over the concrete problem type, run on a catalogue problem chosen by name
/// ([`with_problem`]). The object-safe [`Problem`] cannot carry generic
/// studies, so the adaptive studies dispatch through this visitor.
pub trait ProblemVisitor {
    /// What the visit returns.
    type Output;
    /// Run on `problem`.
    fn visit<P: TestProblem>(self, problem: &P) -> Self::Output;
}

/// Run `v` on the catalogue problem called `name` (the same problems, with the same
/// parameters, as [`all_problems`]; a test checks that the two lists agree).
pub fn with_problem<V: ProblemVisitor>(name: &str, v: V) -> Result<V::Output> {
    use crate::catalogue::{drag, dumbbell, gbm, kubo, maxwell, nonlinear, ou, tilted};
    Ok(match name.trim() {
        "ou" => v.visit(&ou::Ou::standard()),
        "stiff-ou" => v.visit(&ou::Ou::stiff()),
        "ou-beads" => v.visit(&ou::OuBeads::new(4)),
        "gbm" => v.visit(&gbm::Gbm::strong_set()),
        "gbm-weak" => v.visit(&gbm::Gbm::weak_set()),
        "kubo" => v.visit(&kubo::Kubo::standard()),
        "double-well" => v.visit(&nonlinear::DoubleWell::standard()),
        "drag-langevin" => v.visit(&drag::DragLangevin::kink()),
        "drag-stationary" => v.visit(&drag::DragLangevin::stationary()),
        "maxwell" => v.visit(&maxwell::Maxwell::oscillatory()),
        "dumbbell" => v.visit(&dumbbell::Dumbbell::standard()),
        "tilted-drag" => v.visit(&tilted::TiltedDrag::standard()),
        "tilted-drag-3" => v.visit(&tilted::TiltedDrag::three_beads()),
        other => {
            // Names not listed here fall through to the catalogue's own error message.
            problem(other)?;
            return Err(Error::invalid(
                "problem",
                other,
                "is in the catalogue but not yet wired into the adaptive studies (study::with_problem)",
            ));
        }
    })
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

pub use crate::stats::{MeanSd, mean_sd};
pub(crate) use crate::stats::mean_se;

/// The default fine-reference scheme for a noise kind: the highest-order compatible one.
pub fn default_reference(kind: crate::sde::NoiseKind) -> SchemeName {
    use crate::sde::NoiseKind::*;
    match kind {
        None | Additive => SchemeName::Sra3,
        Diagonal => SchemeName::Platen15,
        General => SchemeName::Milstein,
    }
}
