//! Euler–Maruyama.
//!
//! # Update
//! `X_{n+1} = X_n + a(t_n, X_n) h + Σ_j b^j(t_n, X_n) ΔW^j` (methods.md §1.2).
//!
//! # Orders
//! Strong 0.5 / weak 1 for diagonal and general noise; strong 1 / weak 1 for additive noise
//! (linear or not); order 1 on ODEs.
//!
//! # Cost
//! One drift evaluation and one diffusion application per step.
//!
//! # Requirements
//! Any model.
//!
//! # Stability
//! Mean-square on `dX = λX dt + μX dW` with `x = λh`, `y = μ√h`: `E R² = (1+x)² + y² < 1`.
//! OU stationary variance ratio `V_h/V = 1/(1 + x/2)`; unstable for `|λh| > 2`.
//!
//! # Reference
//! Kloeden & Platen (1992) §9.1; Higham, SIAM Rev. 43 (2001).

use super::{Scheme, SchemeMeta, Stability, StepClass};
use crate::sde::{Diffusion, NoiseKind, Sde};

/// Metadata.
pub static META: SchemeMeta = SchemeMeta {
    name: "em",
    title: "Euler–Maruyama",
    strong_additive: Some(1.0),
    strong_additive_linear: Some(1.0),
    strong_diagonal: Some(0.5),
    strong_general: Some(0.5),
    weak_additive: Some(1.0),
    weak_diagonal: Some(1.0),
    weak_general: Some(1.0),
    ode_order: 1.0,
    drift_evals: "1",
    needs_dz: false,
    embedded_estimate: false,
    noise: &[NoiseKind::None, NoiseKind::Additive, NoiseKind::Diagonal, NoiseKind::General],
    reference: "Kloeden & Platen (1992) §9.1",
    param: None,
    stability: Stability {
        class: |_| StepClass::RungeKutta(1),
        factor: Some(|_, x| 1.0 + x),
        ms_second_moment: Some(|_, x, y| (1.0 + x).powi(2) + y * y),
        ou_ratio: Some(|_, x| 1.0 / (1.0 + 0.5 * x)),
    },
};

/// Euler–Maruyama cache.
#[derive(Debug, Clone)]
pub struct Em {
    a: Vec<f64>,
    bw: Vec<f64>,
}

impl Em {
    /// Cache for `model`.
    pub fn new<M: Sde>(model: &M) -> Self {
        let d = model.dim();
        Em {
            a: vec![0.0; d],
            bw: vec![0.0; d],
        }
    }
}

impl<M: Sde> Scheme<M> for Em {
    fn meta(&self) -> &'static SchemeMeta {
        &META
    }
    fn drift_evals_per_step(&self) -> usize {
        1
    }
    fn step(&mut self, model: &M, t: f64, h: f64, x: &mut [f64], dw: &[f64], _dz: &[f64]) {
        model.drift(t, x, &mut self.a);
        self.bw.fill(0.0);
        model.diffusion().apply(t, x, dw, &mut self.bw);
        for i in 0..x.len() {
            x[i] += self.a[i] * h + self.bw[i];
        }
    }
}
