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

use crate::sde::{Diffusion, Sde};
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

/// Descriptive data of a problem, as the studies report it (serialised into their outputs):
/// the problem's facts ([`TestProblem`]) and, for catalogue problems, their bookkeeping
/// ([`CatalogueInfo`]; a user problem gets its name as title and empty bookkeeping).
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

/// The catalogue's bookkeeping of one of its problems (listings, tables, CLI defaults); a
/// user problem has none ([`TestProblem::catalogue`]).
#[derive(Debug, Clone, Copy)]
pub struct CatalogueInfo {
    /// One-line description with the equation.
    pub title: &'static str,
    /// Label in methods.md §4.
    pub label: &'static str,
    /// Default step counts of the CLI's convergence studies.
    pub default_steps: &'static [u64],
    /// A regime note that changes the expected orders, if any.
    pub note: Option<&'static str>,
    /// Whether the strong-order conformance table includes this problem.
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

/// A problem the studies can run: an [`Sde`] and three facts — a name, the initial value and
/// horizon, and optionally an exact solution `x(t, W(t))` or exact moments.
///
/// The strong study ([`crate::study::strong::run`]) measures against the exact solution when
/// [`TestProblem::exact`] gives one (on any ladder of step counts), else against a fine
/// reference run on the same path; the weak study needs [`TestProblem::weak_targets`].
///
/// ```
/// use jetsde::catalogue::TestProblem;
/// use jetsde::fnsde::{FnSde, DiagonalFn};
/// use jetsde::sde::{Sde, Diffusion};
/// // Geometric Brownian motion dX = λX dt + μX dW, exact X₀ exp((λ − μ²/2)t + μW).
/// struct Gbm(FnSde<fn(f64, &[f64], &mut [f64]), DiagonalFn<fn(f64, usize, f64) -> f64>>);
/// impl Sde for Gbm {
///     type Diffusion = DiagonalFn<fn(f64, usize, f64) -> f64>;
///     fn dim(&self) -> usize { 1 }
///     fn drift(&self, t: f64, x: &[f64], out: &mut [f64]) { self.0.drift(t, x, out) }
///     fn diffusion(&self) -> &Self::Diffusion { self.0.diffusion() }
/// }
/// impl TestProblem for Gbm {
///     fn name(&self) -> &'static str { "my-gbm" }
///     fn x0(&self) -> Vec<f64> { vec![1.0] }
///     fn t_end(&self) -> f64 { 1.0 }
///     fn exact(&self, t: f64, w: &[f64], out: &mut [f64]) -> bool {
///         out[0] = ((1.0 - 0.5 * 0.25) * t + 0.5 * w[0]).exp();
///         true
///     }
/// }
/// let p = Gbm(FnSde::new(1, |_t, x, out| out[0] = x[0], DiagonalFn::new(1, |_t, _k, x| 0.5 * x)));
/// let info = p.info();
/// assert_eq!(info.reference, jetsde::catalogue::StrongReference::Exact);
/// assert_eq!(info.structure.noise, p.diffusion().kind());
/// ```
pub trait TestProblem: Sde + Send + Sync + 'static {
    /// Name, in errors and outputs.
    fn name(&self) -> &'static str;

    /// Initial state at `t = 0`.
    fn x0(&self) -> Vec<f64>;

    /// End time of the studies.
    fn t_end(&self) -> f64;

    /// Exact solution at `t` given `W(t) − W(0)` (length `m`; empty for an ODE), where the
    /// problem has one in closed form. Returns `false` otherwise.
    fn exact(&self, _t: f64, _w: &[f64], _out: &mut [f64]) -> bool {
        false
    }

    /// Linear form, for linear problems (exact moments and scheme moment recursions).
    fn linear_form(&self) -> Option<LinearForm> {
        None
    }

    /// Weak targets at [`TestProblem::t_end`] with exact values. Linear problems get the mean
    /// and second moment of each component from [`LinearForm::moments`] by default.
    fn weak_targets(&self) -> Vec<WeakTarget> {
        default_weak_targets(self)
    }

    /// Structure, which fixes the expected orders: the noise kind of the diffusion type and,
    /// by default, a drift not declared linear (override to declare it; strong order 2 of the
    /// 1.5 schemes on additive noise needs it). The studies refuse a declared noise kind that
    /// is not the diffusion type's.
    fn structure(&self) -> Structure {
        Structure { noise: self.diffusion().kind(), linear: false }
    }

    /// The catalogue's bookkeeping; `None` (the default) for a user problem.
    fn catalogue(&self) -> Option<CatalogueInfo> {
        None
    }

    /// Whether [`TestProblem::exact`] gives the solution (asked once at `t_end`, `W = 0`).
    fn has_exact(&self) -> bool {
        let mut tmp = vec![0.0; self.x0().len()];
        self.exact(self.t_end(), &vec![0.0; self.diffusion().noise_dim()], &mut tmp)
    }

    /// The facts and bookkeeping together, as the studies report them.
    fn info(&self) -> ProblemInfo {
        let name = self.name();
        let c = self.catalogue().unwrap_or(CatalogueInfo { title: name, label: "", default_steps: &[], note: None, strong_table: false });
        ProblemInfo {
            name,
            title: c.title,
            label: c.label,
            t_end: self.t_end(),
            structure: self.structure(),
            reference: if self.has_exact() { StrongReference::Exact } else { StrongReference::Fine },
            default_steps: c.default_steps,
            note: c.note,
            strong_table: c.strong_table,
        }
    }
}

/// `Ok` if `problem`'s declared noise kind is its diffusion type's, else [`Error::Invalid`]
/// naming both (a declared kind picks the expected orders; a wrong one would misreport them).
pub fn check_structure<P: TestProblem + ?Sized>(problem: &P) -> crate::error::Result<()> {
    let (declared, actual) = (problem.structure().noise, problem.diffusion().kind());
    if declared != actual {
        return Err(crate::error::Error::invalid(
            format!("the structure of problem `{}`", problem.name()),
            format!("noise {}", declared.name()),
            format!("its diffusion type declares {} noise; declare that (or change the diffusion type)", actual.name()),
        ));
    }
    Ok(())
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
    let mom = lf.moments(&p.x0(), p.t_end());
    let mut out = Vec::new();
    for (i, (f1, f2, n1, n2)) in component_fns().into_iter().enumerate().take(lf.d) {
        out.push(WeakTarget { name: n1, f: f1, exact: mom.mean[i] });
        out.push(WeakTarget { name: n2, f: f2, exact: mom.second(i) });
    }
    out
}
