//! Step doubling: a local error estimate for any scheme (methods.md §2.1, E3).
//!
//! # Update
//! From `X_n`, one step of the wrapped scheme over `[t, t + h]` gives `X^(h)`; two steps over
//! the halves `[t, t + h/2]`, `[t + h/2, t + h]` give `X^(h/2,h/2)`, which is the result.
//! The estimate is `e = X^(h/2,h/2) − X^(h)`. The half-step increments come from the path
//! itself (the solve loop queries both halves, [`super::Scheme::needs_halves`]), so the
//! midpoint `(W, Z)` is the exact bridge value of the same path and the whole-step increment is
//! their Chen composition `ΔW = ΔW₁ + ΔW₂`, `ΔZ = ΔZ₁ + ΔZ₂ + (h/2)ΔW₁` (methods.md §1.1).
//!
//! In the deterministic limit the fine result's error is `e/(2^p − 1)`, but the leading
//! stochastic part of the local error does not extrapolate, so `e` itself is the estimate and
//! no Richardson extrapolation is applied (methods.md §2.1).
//!
//! # Orders
//! Those of the wrapped scheme (the accepted solution is the wrapped scheme at `h/2`).
//!
//! # Cost
//! Three steps of the wrapped scheme per attempted step (×1.5 of two fine steps); the count is
//! the sum of the wrapped scheme's counts, read after each of its steps.
//!
//! # Requirements
//! Those of the wrapped scheme; works with any scheme, implicit and splitting ones included.
//!
//! # Stability
//! That of the wrapped scheme at `h/2` (the coarse step is only compared, never kept; a
//! non-finite coarse result gives a non-finite estimate, which the controller rejects).
//!
//! # Reference
//! Kloeden & Platen (1992) §10.4 (Richardson-type estimates); diffrax `HalfSolver`.

use super::{Halves, Scheme, SchemeMeta, SchemeName};
use crate::error::{Error, Result};
use crate::sde::{Diffusion, Sde};

/// Step doubling around a scheme.
pub struct StepDoubling<M: Sde> {
    inner: Box<dyn Scheme<M>>,
    x0: Vec<f64>,
    coarse: Vec<f64>,
    est: Vec<f64>,
    h1: f64,
    h2: f64,
    dw1: Vec<f64>,
    dz1: Vec<f64>,
    dw2: Vec<f64>,
    dz2: Vec<f64>,
    evals: usize,
    failure: Option<Error>,
}

impl<M: Sde> std::fmt::Debug for StepDoubling<M> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StepDoubling").field("inner", &self.inner.meta().name).finish()
    }
}

impl<M: Sde> StepDoubling<M> {
    /// Wrap `inner` (built for `model`).
    pub fn new(model: &M, inner: Box<dyn Scheme<M>>) -> Self {
        let d = model.dim();
        let m = model.diffusion().noise_dim();
        let evals = 3 * inner.drift_evals_per_step();
        StepDoubling {
            inner,
            x0: vec![0.0; d],
            coarse: vec![0.0; d],
            est: vec![0.0; d],
            h1: f64::NAN,
            h2: f64::NAN,
            dw1: vec![0.0; m],
            dz1: vec![0.0; m],
            dw2: vec![0.0; m],
            dz2: vec![0.0; m],
            evals,
            failure: None,
        }
    }

    /// The wrapped scheme.
    pub fn inner(&self) -> &dyn Scheme<M> {
        self.inner.as_ref()
    }

    /// Stop the step after a failed inner step: state back to the start, failure kept.
    fn fail(&mut self, x: &mut [f64], e: Error) {
        x.copy_from_slice(&self.x0);
        self.failure = Some(e);
    }
}

impl<M: Sde> Scheme<M> for StepDoubling<M> {
    fn meta(&self) -> &'static SchemeMeta {
        self.inner.meta()
    }
    fn drift_evals_per_step(&self) -> usize {
        self.evals
    }
    fn needs_halves(&self) -> bool {
        true
    }
    fn set_halves(&mut self, s: &Halves<'_>) {
        self.h1 = s.h1;
        self.h2 = s.h2;
        self.dw1.copy_from_slice(s.dw1);
        self.dw2.copy_from_slice(s.dw2);
        if !s.dz1.is_empty() {
            self.dz1.copy_from_slice(s.dz1);
            self.dz2.copy_from_slice(s.dz2);
        }
    }
    fn step(&mut self, model: &M, t: f64, h: f64, x: &mut [f64], dw: &[f64], dz: &[f64]) {
        self.failure = None;
        // Without halves from the loop (a caller that ignores `needs_halves`), the estimate
        // cannot be formed on the same path: fail loudly rather than invent a midpoint.
        if !(self.h1 > 0.0 && self.h2 > 0.0) {
            self.failure = Some(Error::invalid(
                "step doubling",
                self.inner.meta().name,
                "the half-step increments were not provided (the solve loop must honour Scheme::needs_halves)",
            ));
            return;
        }
        let needs_dz = !dz.is_empty();
        self.x0.copy_from_slice(x);
        self.coarse.copy_from_slice(x);
        self.inner.step(model, t, h, &mut self.coarse, dw, dz);
        self.evals = self.inner.drift_evals_per_step();
        if let Some(e) = self.inner.take_failure() {
            return self.fail(x, e);
        }
        let (dz1, dz2): (&[f64], &[f64]) = if needs_dz { (&self.dz1, &self.dz2) } else { (&[], &[]) };
        self.inner.step(model, t, self.h1, x, &self.dw1, dz1);
        self.evals += self.inner.drift_evals_per_step();
        if let Some(e) = self.inner.take_failure() {
            return self.fail(x, e);
        }
        self.inner.step(model, t + self.h1, self.h2, x, &self.dw2, dz2);
        self.evals += self.inner.drift_evals_per_step();
        if let Some(e) = self.inner.take_failure() {
            return self.fail(x, e);
        }
        for ((e, &f), &c) in self.est.iter_mut().zip(x.iter()).zip(&self.coarse) {
            *e = f - c;
        }
        // Halves are consumed: the next step needs its own.
        self.h1 = f64::NAN;
        self.h2 = f64::NAN;
    }
    fn error_estimate(&self) -> Option<&[f64]> {
        Some(&self.est)
    }
    fn take_failure(&mut self) -> Option<Error> {
        self.failure.take()
    }
}

/// How an adaptive run estimates its local error (methods.md §2.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Estimator {
    /// The scheme's embedded estimate if it has one ([`crate::scheme::SchemeMeta::embedded_estimate`]:
    /// Platen 1.5, SRA1, SRA3), else step doubling.
    Auto,
    /// The embedded lower-order companion (E1); an error for schemes without one.
    Embedded,
    /// Step doubling (E3), for any scheme.
    Doubling,
}

impl Estimator {
    /// Parse `auto`, `embedded` or `doubling`.
    pub fn parse(s: &str) -> Result<Self> {
        match s.trim() {
            "auto" => Ok(Estimator::Auto),
            "embedded" => Ok(Estimator::Embedded),
            "doubling" => Ok(Estimator::Doubling),
            other => Err(Error::Unknown {
                what: "error estimator",
                name: other.to_string(),
                valid: "auto, embedded, doubling".into(),
            }),
        }
    }

    /// Command-line spelling.
    pub fn name(self) -> &'static str {
        match self {
            Estimator::Auto => "auto",
            Estimator::Embedded => "embedded",
            Estimator::Doubling => "doubling",
        }
    }

    /// The estimator `self` resolves to for `scheme` (never `Auto`), or an error if the scheme
    /// has no embedded estimate and one was asked for.
    pub fn resolve(self, scheme: SchemeName) -> Result<Estimator> {
        let has = scheme.meta().embedded_estimate;
        match self {
            Estimator::Auto if has => Ok(Estimator::Embedded),
            Estimator::Auto => Ok(Estimator::Doubling),
            Estimator::Embedded if !has => Err(Error::invalid(
                "estimator",
                "embedded",
                format!(
                    "scheme `{scheme}` has no embedded error estimate ({} have one); use `doubling` or `auto`",
                    SchemeName::names_where(|m| m.embedded_estimate).join(", ")
                ),
            )),
            e => Ok(e),
        }
    }
}
