//! T8: linear Maxwell dumbbell — the nozzle bead fixed, one free bead joined to it by a
//! Maxwell segment, linearised at length `l₀`; kinetic, with noise on the velocity only.
//!
//! `dx = v dt`, `dv = (f − k₁σ) dt + √(2D) dW`, `dσ = (k₂v − σ/τ) dt`, `k₁ = 1/(ρl₀)`,
//! `k₂ = G/l₀`. Stationary covariance of `(v, σ)`: `Var v = Dτ + D/(τω₀²)`,
//! `Cov(v, σ) = Dρl₀`, `Var σ = μρD` (ω₀² = k₁k₂). Non-dimensional ρ = l₀ = D = μ = 1,
//! τ = 1 (G = 1), f = 1, zero start, T = 2. Exact transient moments from the linear form.

use super::{LinearForm, CatalogueInfo, Structure, TestProblem};
use crate::sde::{ConstantNoise, DriftJacobian, KineticSplit, NoiseKind, Sde};

/// Linear Maxwell dumbbell.
#[derive(Debug, Clone)]
pub struct Dumbbell {
    /// `k₁ = 1/(ρl₀)`.
    pub k1: f64,
    /// `k₂ = G/l₀`.
    pub k2: f64,
    /// Relaxation time τ.
    pub tau: f64,
    /// Constant force per unit mass f.
    pub force: f64,
    /// Noise intensity D.
    pub d: f64,
    /// End time.
    pub t_end: f64,
    noise: ConstantNoise,
}

impl Dumbbell {
    /// Parameters with ρ = l₀ = D = μ = 1 and relaxation time `tau` (G = 1/τ).
    pub fn with_tau(tau: f64) -> Self {
        let d = 1.0;
        Dumbbell {
            k1: 1.0,
            k2: 1.0 / tau,
            tau,
            force: 1.0,
            d,
            t_end: 2.0,
            noise: ConstantNoise::on_components(&[1], &[(2.0 * d).sqrt()]),
        }
    }

    /// τ = 1.
    pub fn standard() -> Self {
        Self::with_tau(1.0)
    }
}

impl Sde for Dumbbell {
    type Diffusion = ConstantNoise;
    fn dim(&self) -> usize {
        3
    }
    fn drift(&self, _t: f64, x: &[f64], out: &mut [f64]) {
        out[0] = x[1];
        out[1] = self.force - self.k1 * x[2];
        out[2] = self.k2 * x[1] - x[2] / self.tau;
    }
    fn diffusion(&self) -> &ConstantNoise {
        &self.noise
    }
    fn jacobian(&self) -> Option<&dyn DriftJacobian> {
        Some(self)
    }
    fn kinetic(&self) -> Option<&dyn KineticSplit> {
        Some(self)
    }
}

impl DriftJacobian for Dumbbell {
    fn drift_jacobian(&self, _t: f64, _x: &[f64], out: &mut [f64]) {
        out.copy_from_slice(&[0.0, 1.0, 0.0, 0.0, 0.0, -self.k1, 0.0, self.k2, -1.0 / self.tau]);
    }
}

/// The jet's splitting in its smallest setting: conservative `f − k₁σ` on `v`; kinematic
/// `x += s v` with the stress following exactly at frozen `v`,
/// `σ ← e^{−s/τ}σ + k₂vτ(1 − e^{−s/τ})` (the exponential update of methods.md §1.11); no
/// velocity-dependent force on `v`, so D is the identity.
impl KineticSplit for Dumbbell {
    fn conservative(&self, _t: f64, x: &[f64], out: &mut [f64]) {
        out[0] = 0.0;
        out[1] = self.force - self.k1 * x[2];
        out[2] = 0.0;
    }
    fn advect(&self, _t: f64, s: f64, x: &mut [f64]) {
        x[0] += s * x[1];
        let e = (-s / self.tau).exp();
        x[2] = e * x[2] - self.k2 * x[1] * self.tau * (-s / self.tau).exp_m1();
    }
    fn dissipate(&self, _t: f64, _s: f64, _x: &mut [f64]) {}
}

impl TestProblem for Dumbbell {
    fn name(&self) -> &'static str {
        "dumbbell"
    }
    fn t_end(&self) -> f64 {
        self.t_end
    }
    fn structure(&self) -> Structure {
        Structure {
            noise: NoiseKind::Additive,
            linear: true,
        }
    }
    fn catalogue(&self) -> Option<CatalogueInfo> {
        Some(CatalogueInfo {
            title: "T8 linear Maxwell dumbbell (x, v, sigma), noise on v, T = 2",
            label: "T8",
            default_steps: &[64, 128, 256, 512, 1024, 2048],
            note: None,
            strong_table: true,
        })
    }
    fn x0(&self) -> Vec<f64> {
        vec![0.0; 3]
    }
    fn linear_form(&self) -> Option<LinearForm> {
        Some(LinearForm {
            d: 3,
            m: 1,
            a: vec![0.0, 1.0, 0.0, 0.0, 0.0, -self.k1, 0.0, self.k2, -1.0 / self.tau],
            f: vec![0.0, self.force, 0.0],
            b: vec![0.0, (2.0 * self.d).sqrt(), 0.0],
        })
    }
}
