//! Test problems with exact solutions or exact moments (methods.md §4), shared by tests,
//! benches and experiments.
//!
//! Every problem implements [`TestProblem`] (an [`Sde`] plus its exact answers). The
//! object-safe [`crate::study::Problem`], implemented for every `TestProblem`, is what the CLI
//! and the studies use to run a problem chosen by name ([`crate::study::problem()`],
//! [`crate::study::all_problems`]); it lives with the studies it forwards to, so this module
//! imports none of them.

pub mod drag;
pub mod dumbbell;
pub mod gbm;
pub mod kubo;
pub mod linear;
pub mod maxwell;
pub mod nonlinear;
pub mod ou;
pub mod tilted;

use crate::sde::Sde;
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
