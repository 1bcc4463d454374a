//! Drift-implicit one-step schemes: θ-Euler–Maruyama, θ-Milstein and split-step backward
//! Euler (methods.md §1.6–§1.7), solved by Newton ([`super::newton`]).
//!
//! # Update
//! - **θ-EM**: `X_{n+1} = X_n + h[θ a(t_{n+1}, X_{n+1}) + (1−θ) a(t_n, X_n)] + Σ_j b^j(t_n, X_n) ΔW^j`.
//!   The noise sits inside the implicit equation, so stiff noise-driven modes are damped
//!   (methods.md §5.3).
//! - **θ-Milstein**: θ-EM plus the Milstein correction at `X_n`, taken explicitly
//!   (diagonal: `½ b^k ∂_k b^k ((ΔW^k)² − h)`; scalar general noise: `½ (J_b b)((ΔW)² − h)`).
//!   For additive noise the correction vanishes and the step is θ-EM bit for bit.
//! - **SSBE** (Higham, Mao & Stuart 2002): `Y* = X_n + h a(t_{n+1}, Y*)`,
//!   `X_{n+1} = Y* + Σ_j b^j(t_n, Y*) ΔW^j`: the noise is added *after* the implicit step.
//!
//! The stage equation `Y = c + γ a(t_{n+1}, Y)` (`γ = θh`, resp. `h`) is solved by Newton
//! from the predictor `Y₀ = c` (the explicit part; it contains no drift term with the stiff
//! factor `h J`, which keeps the predictor bounded for stiff drifts).
//!
//! # Names
//! `theta-em` and `theta-milstein` take θ after a colon: `theta-em:1`, `theta-em:0.75`;
//! without it θ = ½ (the trapezoidal drift, exact OU stationary variance). θ ∈ [0, 1].
//!
//! # Orders
//! θ-EM: strong 1 / weak 1 for additive noise, weak 2 at θ = ½ (the trapezoid reproduces the
//! weak-2 moments); strong 0.5 / weak 1 otherwise. θ-Milstein: strong 1 / weak 1 on diagonal
//! and scalar noise; as θ-EM for additive noise. SSBE: strong 1 (additive), 0.5 otherwise;
//! weak 1. Deterministic order: 2 at θ = ½, else 1.
//!
//! # Cost
//! One drift evaluation at `X_n` (none for θ = 1 or SSBE) plus one per Newton iteration —
//! two iterations on a linear drift — and, without an analytic Jacobian, `d` more per
//! iteration for the finite-difference Jacobian; one `d × d` LU per iteration.
//! [`super::Scheme::drift_evals_per_step`] reports the count of the last step.
//!
//! # Stability (`x = λh`, `y = μ√h`)
//! θ-EM: `E R² = ((1+(1−θ)x)² + y²)/(1−θx)²`, MS-stable for every h when `2λ + μ² < 0` for
//! θ ≥ ½; OU ratio `V_h/V = 1/(1 + (1−2θ)x/2)` (exact at θ = ½; `2/(2−x)` at θ = 1).
//! θ-Milstein: `E R² = ((1+(1−θ)x)² + y² + y⁴/2)/(1−θx)²`. SSBE: `E R² = (1+y²)/(1−x)²`,
//! OU ratio `2(1−x)²/(2−x)` (grows like 2|x|: the added noise is never damped).
//!
//! # Reference
//! Kloeden & Platen (1992) §12.2 (implicit Euler/Milstein); Higham, SIAM J. Numer. Anal. 38
//! (2000); Higham, Mao & Stuart, SIAM J. Numer. Anal. 40 (2002).

use super::newton::{Newton, NewtonFailure, NewtonOptions};
use super::{ParamSpec, Scheme, SchemeMeta, Stability, StepClass};
use crate::error::Error;
use crate::sde::{Diffusion, MilsteinCorrection, NoiseKind, Sde};

const ALL_NOISE: &[NoiseKind] = &[NoiseKind::None, NoiseKind::Additive, NoiseKind::Diagonal, NoiseKind::General];

/// Metadata of θ-EM for θ ≠ ½.
pub static META_THETA_EM: SchemeMeta = SchemeMeta {
    name: "theta-em",
    title: "Drift-implicit θ-Euler–Maruyama",
    strong_additive: Some(1.0),
    strong_additive_linear: Some(1.0),
    strong_diagonal: Some(0.5),
    strong_general: Some(0.5),
    weak_additive: Some(1.0),
    weak_diagonal: Some(1.0),
    weak_general: Some(1.0),
    ode_order: 1.0,
    drift_evals: "1 + Newton iterations (0 + … at θ = 1); + d per iteration without an analytic Jacobian",
    needs_dz: false,
    embedded_estimate: false,
    noise: ALL_NOISE,
    reference: "Kloeden & Platen (1992) §12.2; Higham (2000)",
    param: Some(THETA),
    stability: Stability {
        class: StepClass::DriftImplicit,
        factor: Some(theta_factor),
        ms_second_moment: Some(|th, x, y| ((1.0 + (1.0 - th) * x).powi(2) + y * y) / (1.0 - th * x).powi(2)),
        ou_ratio: Some(|th, x| 1.0 / (1.0 + (1.0 - 2.0 * th) * 0.5 * x)),
    },
};

/// θ of the θ-schemes: in [0, 1], ½ by default (trapezoidal drift).
pub const THETA: ParamSpec = ParamSpec { symbol: "θ", default: 0.5, min: 0.0, max: 1.0, why: "" };

/// `R(x) = (1 + (1−θ)x)/(1 − θx)` of the θ-schemes.
pub fn theta_factor(th: f64, x: f64) -> f64 {
    (1.0 + (1.0 - th) * x) / (1.0 - th * x)
}


/// Metadata of θ-EM at θ = ½ (trapezoidal drift: weak 2 for additive noise, order 2 on ODEs).
pub static META_THETA_EM_HALF: SchemeMeta = SchemeMeta {
    weak_additive: Some(2.0),
    ode_order: 2.0,
    ..META_THETA_EM
};

/// Metadata of θ-Milstein for θ ≠ ½.
pub static META_THETA_MILSTEIN: SchemeMeta = SchemeMeta {
    name: "theta-milstein",
    title: "Drift-implicit θ-Milstein",
    strong_additive: Some(1.0),
    strong_additive_linear: Some(1.0),
    strong_diagonal: Some(1.0),
    strong_general: Some(1.0),
    weak_additive: Some(1.0),
    weak_diagonal: Some(1.0),
    weak_general: Some(1.0),
    ode_order: 1.0,
    drift_evals: "1 + Newton iterations (0 + … at θ = 1); + d per iteration without an analytic Jacobian",
    needs_dz: false,
    embedded_estimate: false,
    noise: ALL_NOISE,
    reference: "Kloeden & Platen (1992) §12.2; Higham (2000)",
    param: Some(THETA),
    stability: Stability {
        class: StepClass::DriftImplicit,
        factor: Some(theta_factor),
        ms_second_moment: Some(|th, x, y| ((1.0 + (1.0 - th) * x).powi(2) + y * y + 0.5 * (y * y) * (y * y)) / (1.0 - th * x).powi(2)),
        ou_ratio: Some(|th, x| 1.0 / (1.0 + (1.0 - 2.0 * th) * 0.5 * x)),
    },
};

/// Metadata of θ-Milstein at θ = ½.
pub static META_THETA_MILSTEIN_HALF: SchemeMeta = SchemeMeta {
    weak_additive: Some(2.0),
    ode_order: 2.0,
    ..META_THETA_MILSTEIN
};

/// Metadata of split-step backward Euler.
pub static META_SSBE: SchemeMeta = SchemeMeta {
    name: "ssbe",
    title: "Split-step backward Euler",
    strong_additive: Some(1.0),
    strong_additive_linear: Some(1.0),
    strong_diagonal: Some(0.5),
    strong_general: Some(0.5),
    weak_additive: Some(1.0),
    weak_diagonal: Some(1.0),
    weak_general: Some(1.0),
    ode_order: 1.0,
    drift_evals: "Newton iterations; + d per iteration without an analytic Jacobian",
    needs_dz: false,
    embedded_estimate: false,
    noise: ALL_NOISE,
    reference: "Higham, Mao & Stuart (2002)",
    param: None,
    stability: Stability {
        class: |_| StepClass::DriftImplicit(1.0),
        factor: Some(|_, x| 1.0 / (1.0 - x)),
        ms_second_moment: Some(|_, x, y| (1.0 + y * y) / (1.0 - x).powi(2)),
        ou_ratio: Some(|_, x| 2.0 * (1.0 - x).powi(2) / (2.0 - x)),
    },
};

/// A failed Newton solve, kept until the solve loop asks for it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Failed {
    pub(crate) t: f64,
    pub(crate) h: f64,
    pub(crate) why: NewtonFailure,
}

impl Failed {
    pub(crate) fn into_error(self, scheme: &'static str) -> Error {
        Error::NewtonFailed {
            scheme,
            t: self.t,
            h: self.h,
            iterations: self.why.iterations,
            residual: self.why.residual,
        }
    }
}

/// Drift evaluations of a step on a linear drift, the count reported before the first step:
/// `explicit` evaluations plus two Newton iterations (each `1 + d` without a Jacobian).
pub(crate) fn nominal_evals<M: Sde>(model: &M, explicit: usize) -> usize {
    let per_iter = if model.jacobian().is_some() { 1 } else { 1 + model.dim() };
    explicit + 2 * per_iter
}

/// θ-EM or θ-Milstein cache (the correction is chosen by the `Scheme` impl).
#[derive(Debug)]
pub struct ThetaStep {
    theta: f64,
    milstein: bool,
    a0: Vec<f64>,
    c: Vec<f64>,
    y: Vec<f64>,
    newton: Newton,
    evals: usize,
    failed: Option<Failed>,
}

impl ThetaStep {
    fn build<M: Sde>(model: &M, theta: f64, milstein: bool, opts: NewtonOptions) -> Self {
        let d = model.dim();
        ThetaStep {
            theta,
            milstein,
            a0: vec![0.0; d],
            c: vec![0.0; d],
            y: vec![0.0; d],
            newton: Newton::new(d, opts),
            evals: nominal_evals(model, usize::from(theta < 1.0)),
            failed: None,
        }
    }

    /// θ-Euler–Maruyama with `theta ∈ [0, 1]` and default Newton tolerances.
    pub fn em<M: Sde>(model: &M, theta: f64) -> Self {
        Self::build(model, theta, false, NewtonOptions::default())
    }

    /// θ-Milstein with `theta ∈ [0, 1]` and default Newton tolerances.
    pub fn milstein<M: Sde>(model: &M, theta: f64) -> Self {
        Self::build(model, theta, true, NewtonOptions::default())
    }

    /// Replace the Newton tolerances.
    pub fn with_newton(mut self, opts: NewtonOptions) -> Self {
        self.newton.opts = opts;
        self
    }

    /// θ.
    pub fn theta(&self) -> f64 {
        self.theta
    }

    /// Newton iterations of the last step.
    pub fn newton_iterations(&self) -> usize {
        self.newton.iterations
    }

    fn meta_of(&self) -> &'static SchemeMeta {
        match (self.milstein, self.theta == 0.5) {
            (false, true) => &META_THETA_EM_HALF,
            (false, false) => &META_THETA_EM,
            (true, true) => &META_THETA_MILSTEIN_HALF,
            (true, false) => &META_THETA_MILSTEIN,
        }
    }

    /// The explicit part `c = X_n + (1−θ)h a(t_n, X_n)`, without the noise.
    fn explicit_drift<M: Sde>(&mut self, model: &M, t: f64, h: f64, x: &[f64]) {
        self.c.copy_from_slice(x);
        self.evals = 0;
        if self.theta < 1.0 {
            model.drift(t, x, &mut self.a0);
            self.evals = 1;
            let w = (1.0 - self.theta) * h;
            for i in 0..x.len() {
                self.c[i] += w * self.a0[i];
            }
        }
    }

    fn implicit<M: Sde>(&mut self, model: &M, t: f64, h: f64, x: &mut [f64]) {
        self.y.copy_from_slice(&self.c);
        let res = self.newton.solve(model, t + h, self.theta * h, &self.c, &mut self.y);
        self.evals += self.newton.evals;
        match res {
            Ok(()) => x.copy_from_slice(&self.y),
            Err(why) => self.failed = Some(Failed { t, h, why }),
        }
    }
}

/// The θ-EM step, for any model.
pub struct ThetaEm(pub ThetaStep);
/// The θ-Milstein step, for diffusions with a Milstein correction.
pub struct ThetaMilstein(pub ThetaStep);

impl<M: Sde> Scheme<M> for ThetaEm {
    fn meta(&self) -> &'static SchemeMeta {
        self.0.meta_of()
    }
    fn drift_evals_per_step(&self) -> usize {
        self.0.evals
    }
    fn step(&mut self, model: &M, t: f64, h: f64, x: &mut [f64], dw: &[f64], _dz: &[f64]) {
        let s = &mut self.0;
        s.explicit_drift(model, t, h, x);
        model.diffusion().apply(t, x, dw, &mut s.c);
        s.implicit(model, t, h, x);
    }
    fn take_failure(&mut self) -> Option<Error> {
        self.0.failed.take().map(|f| f.into_error("theta-em"))
    }
}

impl<M> Scheme<M> for ThetaMilstein
where
    M: Sde,
    M::Diffusion: MilsteinCorrection,
{
    fn meta(&self) -> &'static SchemeMeta {
        self.0.meta_of()
    }
    fn drift_evals_per_step(&self) -> usize {
        self.0.evals
    }
    fn step(&mut self, model: &M, t: f64, h: f64, x: &mut [f64], dw: &[f64], _dz: &[f64]) {
        let s = &mut self.0;
        s.explicit_drift(model, t, h, x);
        let b = model.diffusion();
        b.apply(t, x, dw, &mut s.c);
        b.add_milstein(t, x, dw, h, &mut s.c);
        s.implicit(model, t, h, x);
    }
    fn take_failure(&mut self) -> Option<Error> {
        self.0.failed.take().map(|f| f.into_error("theta-milstein"))
    }
}

/// Split-step backward Euler cache.
#[derive(Debug)]
pub struct Ssbe {
    y: Vec<f64>,
    newton: Newton,
    evals: usize,
    failed: Option<Failed>,
}

impl Ssbe {
    /// Cache for `model`, default Newton tolerances.
    pub fn new<M: Sde>(model: &M) -> Self {
        let d = model.dim();
        Ssbe {
            y: vec![0.0; d],
            newton: Newton::new(d, NewtonOptions::default()),
            evals: nominal_evals(model, 0),
            failed: None,
        }
    }
}

impl<M: Sde> Scheme<M> for Ssbe {
    fn meta(&self) -> &'static SchemeMeta {
        &META_SSBE
    }
    fn drift_evals_per_step(&self) -> usize {
        self.evals
    }
    fn step(&mut self, model: &M, t: f64, h: f64, x: &mut [f64], dw: &[f64], _dz: &[f64]) {
        self.y.copy_from_slice(x);
        let res = self.newton.solve(model, t + h, h, x, &mut self.y);
        self.evals = self.newton.evals;
        match res {
            Ok(()) => {
                x.copy_from_slice(&self.y);
                // X_{n+1} = Y* + Σ_j b^j(t_n, Y*) ΔW^j (the diffusion reads the stage value).
                model.diffusion().apply(t, &self.y, dw, x);
            }
            Err(why) => self.failed = Some(Failed { t, h, why }),
        }
    }
    fn take_failure(&mut self) -> Option<Error> {
        self.failed.take().map(|f| f.into_error("ssbe"))
    }
}
