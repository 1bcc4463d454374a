//! The object-safe face of a test problem, and the catalogue's problems by name: what the
//! CLI and the experiments use to run a problem chosen at run time.

use crate::catalogue::{ProblemInfo, TestProblem};
use crate::error::{Error, Result};
use crate::sde::{Diffusion, NoiseKind};

/// The object-safe face of a catalogue problem, used by the CLI and the studies.
pub trait Problem: Send + Sync {
    /// Descriptive data.
    fn info(&self) -> ProblemInfo;
    /// `Ok` if `scheme` can integrate this problem, else [`Error::Incompatible`].
    fn check_scheme(&self, scheme: crate::scheme::SchemeName) -> Result<()>;
    /// Noise kind (from the diffusion type).
    fn noise_kind(&self) -> NoiseKind;
    /// Strong convergence study.
    fn strong(&self, cfg: &crate::study::StrongConfig, progress: &crate::study::Progress)
        -> Result<crate::study::StrongStudy>;
    /// Weak convergence study by Monte Carlo.
    fn weak(&self, cfg: &crate::study::WeakConfig, progress: &crate::study::Progress)
        -> Result<crate::study::WeakStudy>;
    /// Weak errors without Monte Carlo, from the scheme's exact moment recursion
    /// (linear problems only; `None` otherwise).
    fn weak_exact(&self, scheme: crate::scheme::SchemeName, steps: &[u64])
        -> Result<Option<Vec<crate::study::ExactWeakPoint>>>;
    /// Timed runs for work–precision.
    fn time_runs(&self, cfg: &crate::study::TimingConfig) -> Result<Vec<crate::study::Timing>>;
    /// One trajectory on the exact tree path: the final state and the solve counters.
    fn run_one(&self, scheme: crate::scheme::SchemeName, steps: u64, seed: u64, trajectory: u64)
        -> Result<(Vec<f64>, crate::solve::SolveStats)>;
}

impl<P: TestProblem> Problem for P {
    fn info(&self) -> ProblemInfo {
        TestProblem::info(self)
    }
    fn check_scheme(&self, scheme: crate::scheme::SchemeName) -> Result<()> {
        crate::scheme::build(self, scheme, TestProblem::name(self)).map(|_| ())
    }
    fn noise_kind(&self) -> NoiseKind {
        self.diffusion().kind()
    }
    fn strong(&self, cfg: &crate::study::StrongConfig, progress: &crate::study::Progress)
        -> Result<crate::study::StrongStudy> {
        crate::study::strong::run(self, cfg, progress)
    }
    fn weak(&self, cfg: &crate::study::WeakConfig, progress: &crate::study::Progress)
        -> Result<crate::study::WeakStudy> {
        crate::study::weak::run(self, cfg, progress)
    }
    fn weak_exact(&self, scheme: crate::scheme::SchemeName, steps: &[u64])
        -> Result<Option<Vec<crate::study::ExactWeakPoint>>> {
        crate::study::weak::exact_recursion(self, scheme, steps)
    }
    fn time_runs(&self, cfg: &crate::study::TimingConfig) -> Result<Vec<crate::study::Timing>> {
        crate::study::work_precision::time_runs(self, cfg)
    }
    fn run_one(&self, scheme: crate::scheme::SchemeName, steps: u64, seed: u64, trajectory: u64)
        -> Result<(Vec<f64>, crate::solve::SolveStats)> {
        crate::study::run_one(self, scheme, steps, seed, trajectory)
    }
}

/// Every catalogue problem, in listing order (`jetsde list`).
pub fn all_problems() -> Vec<Box<dyn Problem>> {
    vec![
        Box::new(crate::catalogue::ou::Ou::standard()),
        Box::new(crate::catalogue::ou::Ou::stiff()),
        Box::new(crate::catalogue::ou::OuBeads::new(4)),
        Box::new(crate::catalogue::gbm::Gbm::strong_set()),
        Box::new(crate::catalogue::gbm::Gbm::weak_set()),
        Box::new(crate::catalogue::kubo::Kubo::standard()),
        Box::new(crate::catalogue::nonlinear::DoubleWell::standard()),
        Box::new(crate::catalogue::drag::DragLangevin::kink()),
        Box::new(crate::catalogue::drag::DragLangevin::stationary()),
        Box::new(crate::catalogue::maxwell::Maxwell::oscillatory()),
        Box::new(crate::catalogue::dumbbell::Dumbbell::standard()),
        Box::new(crate::catalogue::tilted::TiltedDrag::standard()),
        Box::new(crate::catalogue::tilted::TiltedDrag::three_beads()),
    ]
}

/// The catalogue problem called `name`.
pub fn problem(name: &str) -> Result<Box<dyn Problem>> {
    let list = all_problems();
    let valid = list.iter().map(|p| p.info().name).collect::<Vec<_>>().join(", ");
    list.into_iter()
        .find(|p| p.info().name == name.trim())
        .ok_or_else(|| Error::Unknown {
            what: "problem",
            name: name.to_string(),
            valid,
        })
}
