//! Milstein.
//!
//! # Update
//! `X_{n+1} = EM step + Σ_{j1,j2} L^{j1} b^{j2} I_{(j1,j2)}`, which for diagonal noise is
//! `+ ½ b^k ∂_k b^k ((ΔW^k)² − h)` per component and for scalar noise
//! `+ ½ (J_b b) ((ΔW)² − h)` (methods.md §1.3). For additive noise the correction vanishes
//! and the step is *exactly* Euler–Maruyama (tested bit for bit).
//!
//! # Orders
//! Strong 1 / weak 1 (diagonal, scalar general); additive: as EM (strong 1, weak 1).
//!
//! # Cost
//! One drift evaluation plus the diffusion and its derivative.
//!
//! # Requirements
//! A diffusion implementing [`crate::sde::MilsteinCorrection`]: additive, diagonal, or
//! general with one Wiener component.
//!
//! # Stability
//! `E R² = (1+x)² + y² + y⁴/2`: smaller than EM's region (on `μ² = −λ`, `h|λ| < 2/3`).
//!
//! # Reference
//! Kloeden & Platen (1992) §10.3.

use super::{Scheme, SchemeMeta, Stability, StepClass};
use crate::sde::{Diffusion, MilsteinCorrection, NoiseKind, Sde};

/// Metadata.
pub static META: SchemeMeta = SchemeMeta {
    name: "milstein",
    title: "Milstein",
    strong_additive: Some(1.0),
    strong_additive_linear: Some(1.0),
    strong_diagonal: Some(1.0),
    strong_general: Some(1.0),
    weak_additive: Some(1.0),
    weak_diagonal: Some(1.0),
    weak_general: Some(1.0),
    ode_order: 1.0,
    drift_evals: "1",
    needs_dz: false,
    embedded_estimate: false,
    noise: &[NoiseKind::None, NoiseKind::Additive, NoiseKind::Diagonal, NoiseKind::General],
    reference: "Kloeden & Platen (1992) §10.3",
    param: None,
    stability: Stability {
        class: |_| StepClass::RungeKutta(1),
        factor: Some(|_, x| 1.0 + x),
        ms_second_moment: Some(|_, x, y| (1.0 + x).powi(2) + y * y + 0.5 * (y * y) * (y * y)),
        ou_ratio: Some(|_, x| 1.0 / (1.0 + 0.5 * x)),
    },
};

/// Milstein cache.
#[derive(Debug, Clone)]
pub struct Milstein {
    a: Vec<f64>,
    bw: Vec<f64>,
}

impl Milstein {
    /// Cache for `model`.
    pub fn new<M: Sde>(model: &M) -> Self {
        let d = model.dim();
        Milstein {
            a: vec![0.0; d],
            bw: vec![0.0; d],
        }
    }
}

impl<M> Scheme<M> for Milstein
where
    M: Sde,
    M::Diffusion: MilsteinCorrection,
{
    fn meta(&self) -> &'static SchemeMeta {
        &META
    }
    fn drift_evals_per_step(&self) -> usize {
        1
    }
    fn step(&mut self, model: &M, t: f64, h: f64, x: &mut [f64], dw: &[f64], _dz: &[f64]) {
        model.drift(t, x, &mut self.a);
        self.bw.fill(0.0);
        let b = model.diffusion();
        b.apply(t, x, dw, &mut self.bw);
        b.add_milstein(t, x, dw, h, &mut self.bw);
        for i in 0..x.len() {
            x[i] += self.a[i] * h + self.bw[i];
        }
    }
}
