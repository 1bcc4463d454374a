//! Error type shared by the library. Every variant carries the data a user needs to act on it;
//! the library returns these instead of panicking on user input.

use thiserror::Error;

/// Errors produced by jetsde.
#[derive(Debug, Error)]
pub enum Error {
    /// A scheme was paired with a model whose noise structure it cannot integrate.
    #[error("scheme `{scheme}` cannot integrate problem `{problem}`: {reason}")]
    Incompatible {
        scheme: String,
        problem: String,
        reason: String,
    },
    /// A name given on the command line or in a file is not known.
    #[error("unknown {what} `{name}`; valid: {valid}")]
    Unknown {
        what: &'static str,
        name: String,
        valid: String,
    },
    /// A numeric or structural argument is out of its valid range.
    #[error("invalid {key} = {value}: {reason}")]
    Invalid {
        key: String,
        value: String,
        reason: String,
    },
    /// A Brownian path was queried at a time it cannot represent exactly.
    #[error("Brownian path cannot answer the interval [{t0}, {t1}]: {reason}")]
    PathQuery { t0: f64, t1: f64, reason: String },
    /// The state became non-finite or exceeded the blow-up bound.
    #[error(
        "solution diverged at t = {t:e} (step {step}, h = {h:e}): component {component} = {value:e}; \
         reduce the step size or use a more stable scheme"
    )]
    Diverged {
        /// End of the step that diverged.
        t: f64,
        /// Its length.
        h: f64,
        /// Its number among the accepted steps (1-based).
        step: u64,
        /// First offending component of the state.
        component: usize,
        /// Its value (non-finite, or above the blow-up bound).
        value: f64,
    },
    /// A jet run's state became non-finite at a bead: [`Error::Diverged`] named by the bead's
    /// permanent id and the block (`position`, `velocity`, `stress`), and, when diagnosed
    /// (`study::jet::diagnose::diagnose_failure`, which `jetsde run` calls), the largest force
    /// term at that bead in the last finite state and an estimated stable step.
    #[error("{}", non_finite_message(*.trajectory, *.t, *.h, *.step, *.bead, .block, *.value, .diagnosis))]
    NonFinite {
        /// Trajectory index (its noise is fixed by it; 0 for a single run).
        trajectory: u64,
        /// End of the step that diverged (s).
        t: f64,
        /// Its length (s).
        h: f64,
        /// Its number among the accepted steps (1-based).
        step: u64,
        /// Permanent id of the bead.
        bead: u64,
        /// `position`, `velocity` or `stress`.
        block: &'static str,
        /// The offending value.
        value: f64,
        /// The diagnosis, if one was made.
        diagnosis: Option<FailureDiagnosis>,
    },
    /// The Newton iteration of a drift-implicit scheme did not converge within a step (no
    /// solution near the predictor, a singular `I − γJ`, or too few iterations). The state is
    /// left at the start of the failed step.
    #[error(
        "Newton iteration of scheme `{scheme}` failed in the step from t = {t:e} (h = {h:e}): \
         {iterations} iterations, residual max|F(Y)| = {residual:e}; reduce the step size, \
         raise the iteration limit, or check the drift Jacobian"
    )]
    NewtonFailed {
        scheme: &'static str,
        t: f64,
        h: f64,
        iterations: usize,
        residual: f64,
    },
    /// The step controller asked for a step smaller than allowed.
    #[error("step size too small at t = {t:e}: h = {h:e}")]
    StepSizeTooSmall { t: f64, h: f64 },
    /// The solve loop hit its step budget.
    #[error("step budget of {max_steps} exhausted at t = {t:e}")]
    MaxSteps { t: f64, max_steps: u64 },
    /// I/O on an output file failed.
    #[error("I/O error on `{path}`: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// A scene file is malformed or a value is out of range.
    #[error("scene `{file}`: {key}: {reason}")]
    Scene {
        file: String,
        key: String,
        reason: String,
    },
    /// Writing a figure failed.
    #[error("plotting `{path}` failed: {reason}")]
    Plot { path: String, reason: String },
    /// A JETSPIN input file cannot be converted into a scene (`jetsde import-jetspin`).
    #[error("JETSPIN input `{file}`{}: {reason}", at_line(.line))]
    Import {
        file: String,
        /// 1-based line of the directive at fault; `None` for the file as a whole.
        line: Option<usize>,
        reason: String,
    },
}

/// Why a jet run's state became non-finite, from a guarded re-run of the same path
/// (`study::jet::diagnose::diagnose_failure`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct FailureDiagnosis {
    /// The largest force term at the bead in the last finite state (the failing step's
    /// start): `gravity`, `field`, `coulomb`, `viscoelastic`, `surface tension`, `drag`, `lift`.
    pub term: &'static str,
    /// Its magnitude (N).
    pub force_n: f64,
    /// The estimated stable step (s) of the scheme on the last healthy state; NaN if none
    /// (the message then gives none).
    pub stable_h: f64,
}

#[allow(clippy::too_many_arguments)]
fn non_finite_message(trajectory: u64, t: f64, h: f64, step: u64, bead: u64, block: &str, value: f64, d: &Option<FailureDiagnosis>) -> String {
    let mut m = format!("the jet's state (trajectory {trajectory}) became non-finite at t = {t:e} s (step {step}, h = {h:e} s): bead id {bead}, {block} = {value:e}");
    if let Some(d) = d {
        m += &format!("; largest force at that bead in the last finite state: {} ({:e} N)", d.term, d.force_n);
        if d.stable_h.is_finite() && d.stable_h > 0.0 {
            m += &format!("; estimated stable step {:e} s", d.stable_h);
        }
    }
    m + "; reduce the step (--dt), or use a scheme with a larger stability region (e.g. imex, or --adaptive)"
}

fn at_line(line: &Option<usize>) -> String {
    line.map(|l| format!(", line {l}")).unwrap_or_default()
}

impl Error {
    /// Wrap an I/O error together with the file it concerns.
    pub fn io(path: impl AsRef<std::path::Path>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.as_ref().display().to_string(),
            source,
        }
    }

    /// Convenience constructor for [`Error::Invalid`].
    pub fn invalid(key: impl Into<String>, value: impl ToString, reason: impl Into<String>) -> Self {
        Error::Invalid {
            key: key.into(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }
}

/// Result alias.
pub type Result<T, E = Error> = std::result::Result<T, E>;
