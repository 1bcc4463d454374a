//! T3: geometric Brownian motion `dX = λX dt + μX dW` (diagonal, multiplicative).
//!
//! Exact pathwise: `X(t) = X₀ exp((λ − μ²/2)t + μW(t))`, so strong errors need no
//! reference. `E X = X₀e^{λt}`, `E X² = X₀²e^{(2λ+μ²)t}`.

use super::{CatalogueInfo, Structure, TestProblem, WeakTarget};
use crate::sde::{DriftJacobian, LinearDiagonalNoise, NoiseKind, Sde};

/// Geometric Brownian motion.
#[derive(Debug, Clone)]
pub struct Gbm {
    name: &'static str,
    title: &'static str,
    /// Drift rate λ.
    pub lambda: f64,
    /// Volatility μ.
    pub mu: f64,
    /// Initial value.
    pub x0: f64,
    /// End time.
    pub t_end: f64,
    steps: &'static [u64],
    noise: LinearDiagonalNoise,
}

impl Gbm {
    /// GBM with a catalogue name.
    pub fn new(name: &'static str, title: &'static str, lambda: f64, mu: f64, x0: f64, t_end: f64) -> Self {
        Gbm {
            name,
            title,
            lambda,
            mu,
            x0,
            t_end,
            steps: &[16, 32, 64, 128, 256, 512],
            noise: LinearDiagonalNoise { mu: vec![mu] },
        }
    }

    /// Strong set: λ = 2, μ = 1, X₀ = 1, T = 1 (EM 0.5, Milstein 1, Platen 1.5).
    pub fn strong_set() -> Self {
        Self::new("gbm", "T3 GBM: dX = 2X dt + X dW, X0 = 1, T = 1", 2.0, 1.0, 1.0, 1.0)
    }

    /// Weak set: λ = 2, μ = 0.1, X₀ = 1, T = 1 (`E X(1) = e² = 7.389056`).
    pub fn weak_set() -> Self {
        let mut p = Self::new("gbm-weak", "T3 GBM weak set: dX = 2X dt + 0.1X dW, X0 = 1, T = 1", 2.0, 0.1, 1.0, 1.0);
        p.steps = &[4, 8, 16, 32, 64];
        p
    }
}

impl Sde for Gbm {
    type Diffusion = LinearDiagonalNoise;
    fn dim(&self) -> usize {
        1
    }
    fn drift(&self, _t: f64, x: &[f64], out: &mut [f64]) {
        out[0] = self.lambda * x[0];
    }
    fn diffusion(&self) -> &LinearDiagonalNoise {
        &self.noise
    }
    fn jacobian(&self) -> Option<&dyn DriftJacobian> {
        Some(self)
    }
}

impl DriftJacobian for Gbm {
    fn drift_jacobian(&self, _t: f64, _x: &[f64], out: &mut [f64]) {
        out[0] = self.lambda;
    }
}

impl TestProblem for Gbm {
    fn name(&self) -> &'static str {
        self.name
    }
    fn t_end(&self) -> f64 {
        self.t_end
    }
    fn structure(&self) -> Structure {
        Structure {
            noise: NoiseKind::Diagonal,
            linear: true,
        }
    }
    fn catalogue(&self) -> Option<CatalogueInfo> {
        Some(CatalogueInfo {
            title: self.title,
            label: "T3",
            default_steps: self.steps,
            note: None,
            strong_table: self.mu >= 0.5,
        })
    }
    fn x0(&self) -> Vec<f64> {
        vec![self.x0]
    }
    fn exact(&self, t: f64, w: &[f64], out: &mut [f64]) -> bool {
        out[0] = self.x0 * ((self.lambda - 0.5 * self.mu * self.mu) * t + self.mu * w[0]).exp();
        true
    }
    fn weak_targets(&self) -> Vec<WeakTarget> {
        let t = self.t_end;
        vec![
            WeakTarget {
                name: "E[X]",
                f: |x| x[0],
                exact: self.x0 * (self.lambda * t).exp(),
            },
            WeakTarget {
                name: "E[X^2]",
                f: |x| x[0] * x[0],
                exact: self.x0 * self.x0 * ((2.0 * self.lambda + self.mu * self.mu) * t).exp(),
            },
        ]
    }
}
