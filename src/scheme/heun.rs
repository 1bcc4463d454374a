//! Stochastic Heun: the Platen explicit weak order-2 scheme for additive noise.
//!
//! # Update
//! `Ῡ = X_n + a(t_n, X_n) h + B ΔW`,
//! `X_{n+1} = X_n + (h/2)[a(t_n, X_n) + a(t_{n+1}, Ῡ)] + B ΔW` (methods.md §1.10, K&P 15.1.1).
//! `ΔW` is the Gaussian increment of the path (the strong-convergent choice); the
//! three-point law would also give weak order 2 but is not a Brownian path.
//! With time-dependent `B(t)` the last `BΔW` is `½[B(t_n) + B(t_{n+1})]ΔW`, which carries the
//! weak part of `∂_tB I_(0,j)` (`E[I_(0,j) | ΔW] = hΔW/2`).
//!
//! # Orders
//! Weak 2, strong 1 (additive noise, linear or not); order 2 on ODEs (Heun's method).
//!
//! # Cost
//! Two drift evaluations per step.
//!
//! # Requirements
//! Additive noise (constant or `B(t)`). On general noise it is refused: the weak-2 form for
//! state-dependent `d × m` noise (K&P 15.1.3) needs two-point variables no path samples here.
//!
//! # Stability
//! Deterministic part RK2, stable for `λh ∈ (−2, 0)`. OU ratio `V_h/V = (2+x)/(2+x+x²/2)`.
//!
//! # Reference
//! Kloeden & Platen (1992) §15.1.

use super::{Scheme, SchemeMeta, Stability, StepClass};
use crate::sde::{AdditiveNoise, Diffusion, NoiseKind, Sde};

/// Metadata.
pub static META: SchemeMeta = SchemeMeta {
    name: "heun-weak2",
    title: "Stochastic Heun (weak order 2)",
    strong_additive: Some(1.0),
    strong_additive_linear: Some(1.0),
    strong_diagonal: None,
    strong_general: None,
    weak_additive: Some(2.0),
    weak_diagonal: None,
    weak_general: None,
    ode_order: 2.0,
    drift_evals: "2",
    needs_dz: false,
    embedded_estimate: false,
    noise: &[NoiseKind::None, NoiseKind::Additive],
    reference: "Kloeden & Platen (1992) §15.1 (15.1.1)",
    param: None,
    stability: Stability {
        class: |_| StepClass::RungeKutta(2),
        factor: Some(|_, x| super::rk_polynomial(2, x)),
        ms_second_moment: None,
        ou_ratio: Some(|_, x| (2.0 + x) / (2.0 + x + 0.5 * x * x)),
    },
};

/// Stochastic Heun cache.
#[derive(Debug, Clone)]
pub struct StochasticHeun {
    a0: Vec<f64>,
    a1: Vec<f64>,
    bw: Vec<f64>,
    y: Vec<f64>,
}

impl StochasticHeun {
    /// Cache for `model`.
    pub fn new<M: Sde>(model: &M) -> Self {
        let d = model.dim();
        StochasticHeun {
            a0: vec![0.0; d],
            a1: vec![0.0; d],
            bw: vec![0.0; d],
            y: vec![0.0; d],
        }
    }
}

impl<M> Scheme<M> for StochasticHeun
where
    M: Sde,
    M::Diffusion: AdditiveNoise,
{
    fn meta(&self) -> &'static SchemeMeta {
        &META
    }
    fn drift_evals_per_step(&self) -> usize {
        2
    }
    fn step(&mut self, model: &M, t: f64, h: f64, x: &mut [f64], dw: &[f64], _dz: &[f64]) {
        model.drift(t, x, &mut self.a0);
        self.bw.fill(0.0);
        model.diffusion().apply(t, x, dw, &mut self.bw);
        for i in 0..x.len() {
            self.y[i] = x[i] + self.a0[i] * h + self.bw[i];
        }
        model.drift(t + h, &self.y, &mut self.a1);
        let b = model.diffusion();
        if b.time_dependent() {
            // ½[B(t) + B(t+h)]ΔW: the mean of ∂_tB I_(0,j) given ΔW is ∂_tB hΔW/2, which the
            // weak order 2 needs (E[I_(0,j)ΔW^j] = h²/2); strong order 1 stays.
            for v in self.bw.iter_mut() {
                *v *= 0.5;
            }
            b.add_scaled(t + h, dw, 0.5, &mut self.bw);
        }
        for i in 0..x.len() {
            x[i] += 0.5 * h * (self.a0[i] + self.a1[i]) + self.bw[i];
        }
    }
}
