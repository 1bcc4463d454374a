//! Test problems with exact solutions or exact moments (methods.md §4), shared by tests,
//! benches and experiments.
//!
//! Every problem implements [`TestProblem`] (an [`Sde`] plus its exact answers). The
//! object-safe [`Problem`] trait, implemented for every `TestProblem`, is what the CLI and the
//! studies use to run a problem chosen by name ([`problem`], [`all`]).

pub mod drag;
pub mod dumbbell;
pub mod gbm;
pub mod kubo;
pub mod linear;
pub mod maxwell;
pub mod nonlinear;
pub mod ou;
pub mod tilted;

use crate::error::{Error, Result};
use crate::sde::{Diffusion, NoiseKind, Sde};
pub use linear::{LinearForm, Moments};

pub use crate::sde::Structure;

/// How strong errors are measured on a problem.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum StrongReference {
    /// Against the exact solution on the same path (needs only `W(T)`).
    Exact,
    /// Against a fine reference solution on the same path.
    Fine,
}

/// Descriptive data of a problem.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ProblemInfo {
    /// Command-line name.
    pub name: &'static str,
    /// One-line description with the equation.
    pub title: &'static str,
    /// Catalogue label in methods.md §4.
    pub label: &'static str,
    /// End time of the convergence studies.
    pub t_end: f64,
    /// Structure (noise kind, linearity).
    pub structure: Structure,
    /// Strong-error reference.
    pub reference: StrongReference,
    /// Default step counts for convergence studies (`h = t_end / n`).
    pub default_steps: &'static [u64],
    /// A regime note that changes the expected orders, if any (e.g. order reduction).
    pub note: Option<&'static str>,
    /// Whether the strong-order conformance table includes this problem (false for
    /// parameter sets meant for weak or stability studies, whose strong errors are
    /// pre-asymptotic at practical steps).
    pub strong_table: bool,
}

/// A weak-error target: `E f(X(T))` with its exact value.
#[derive(Debug, Clone, Copy)]
pub struct WeakTarget {
    /// Name of the functional.
    pub name: &'static str,
    /// The functional.
    pub f: fn(&[f64]) -> f64,
    /// Exact `E f(X(T))`.
    pub exact: f64,
}

/// A catalogue problem: an SDE with exact answers.
pub trait TestProblem: Sde + Send + Sync + 'static {
    /// Descriptive data.
    fn info(&self) -> ProblemInfo;

    /// Initial state at `t = 0`.
    fn x0(&self) -> Vec<f64>;

    /// Exact solution at `t` given `W(t) − W(0)` (length `m`; empty for an ODE), where the
    /// problem has one in closed form. Returns `false` otherwise.
    fn exact(&self, _t: f64, _w: &[f64], _out: &mut [f64]) -> bool {
        false
    }

    /// Linear form, for linear problems (exact moments and scheme moment recursions).
    fn linear_form(&self) -> Option<LinearForm> {
        None
    }

    /// Weak targets at `info().t_end` with exact values. Linear problems get the mean and
    /// second moment of each component from [`LinearForm::moments`] by default.
    fn weak_targets(&self) -> Vec<WeakTarget> {
        default_weak_targets(self)
    }
}

fn component_fns() -> [(fn(&[f64]) -> f64, fn(&[f64]) -> f64, &'static str, &'static str); 4] {
    [
        (|x| x[0], |x| x[0] * x[0], "E[x0]", "E[x0^2]"),
        (|x| x[1], |x| x[1] * x[1], "E[x1]", "E[x1^2]"),
        (|x| x[2], |x| x[2] * x[2], "E[x2]", "E[x2^2]"),
        (|x| x[3], |x| x[3] * x[3], "E[x3]", "E[x3^2]"),
    ]
}

/// Mean and second moment of the first (up to four) components, exact from the linear form.
pub fn default_weak_targets<P: TestProblem + ?Sized>(p: &P) -> Vec<WeakTarget> {
    let Some(lf) = p.linear_form() else { return Vec::new() };
    let mom = lf.moments(&p.x0(), p.info().t_end);
    let mut out = Vec::new();
    for (i, (f1, f2, n1, n2)) in component_fns().into_iter().enumerate().take(lf.d) {
        out.push(WeakTarget { name: n1, f: f1, exact: mom.mean[i] });
        out.push(WeakTarget { name: n2, f: f2, exact: mom.second(i) });
    }
    out
}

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
        crate::scheme::build(self, scheme, TestProblem::info(self).name).map(|_| ())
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

/// Every catalogue problem, in listing order.
pub fn all() -> Vec<Box<dyn Problem>> {
    vec![
        Box::new(ou::Ou::standard()),
        Box::new(ou::Ou::stiff()),
        Box::new(ou::OuBeads::new(4)),
        Box::new(gbm::Gbm::strong_set()),
        Box::new(gbm::Gbm::weak_set()),
        Box::new(kubo::Kubo::standard()),
        Box::new(nonlinear::DoubleWell::standard()),
        Box::new(drag::DragLangevin::kink()),
        Box::new(drag::DragLangevin::stationary()),
        Box::new(maxwell::Maxwell::oscillatory()),
        Box::new(dumbbell::Dumbbell::standard()),
        Box::new(tilted::TiltedDrag::standard()),
        Box::new(tilted::TiltedDrag::three_beads()),
    ]
}

/// The catalogue problem called `name`.
pub fn problem(name: &str) -> Result<Box<dyn Problem>> {
    let list = all();
    let valid = list.iter().map(|p| p.info().name).collect::<Vec<_>>().join(", ");
    list.into_iter()
        .find(|p| p.info().name == name.trim())
        .ok_or_else(|| Error::Unknown {
            what: "problem",
            name: name.to_string(),
            valid,
        })
}
