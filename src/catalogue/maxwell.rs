//! T7: Maxwell element under imposed stretch (a deterministic ODE with exact solution).
//!
//! `σ' = G d/dt ln l − σ/τ`, `τ = μ/G`. Oscillatory strain `ln(l/l₀) = ε₀ sin ωt` gives
//! `σ(t) = (σ₀ − A)e^{−t/τ} + A cos ωt + B sin ωt` with `A = Gε₀ωτ/(1+ω²τ²)`,
//! `B = Gε₀ω²τ²/(1+ω²τ²)`. Parameters G = 5·10³ Pa, μ = 2 Pa·s (τ = 4·10⁻⁴ s),
//! ε₀ = 0.1, ω = 2π·500 s⁻¹, σ₀ = 0, T = 2·10⁻³ s. The drift depends on time, so this
//! problem checks the stage times of every scheme; with no noise each scheme shows its
//! deterministic order.

use super::{CatalogueInfo, Structure, TestProblem, WeakTarget};
use crate::sde::{ConstantNoise, DriftJacobian, NoiseKind, Sde};

/// Maxwell element under oscillatory imposed strain.
#[derive(Debug, Clone)]
pub struct Maxwell {
    /// Elastic modulus G (Pa).
    pub g: f64,
    /// Relaxation time τ (s).
    pub tau: f64,
    /// Strain amplitude ε₀.
    pub eps0: f64,
    /// Angular frequency ω (1/s).
    pub omega: f64,
    /// End time (s).
    pub t_end: f64,
    noise: ConstantNoise,
}

impl Maxwell {
    /// The T7(b) parameters.
    pub fn oscillatory() -> Self {
        let g = 5e3;
        let mu = 2.0;
        Maxwell {
            g,
            tau: mu / g,
            eps0: 0.1,
            omega: 2.0 * std::f64::consts::PI * 500.0,
            t_end: 2e-3,
            noise: ConstantNoise::none(),
        }
    }

    fn exact_at(&self, t: f64) -> f64 {
        let wt = self.omega * self.tau;
        let a = self.g * self.eps0 * wt / (1.0 + wt * wt);
        let b = self.g * self.eps0 * wt * wt / (1.0 + wt * wt);
        -a * (-t / self.tau).exp() + a * (self.omega * t).cos() + b * (self.omega * t).sin()
    }
}

impl Sde for Maxwell {
    type Diffusion = ConstantNoise;
    fn dim(&self) -> usize {
        1
    }
    fn drift(&self, t: f64, x: &[f64], out: &mut [f64]) {
        out[0] = self.g * self.eps0 * self.omega * (self.omega * t).cos() - x[0] / self.tau;
    }
    fn diffusion(&self) -> &ConstantNoise {
        &self.noise
    }
    fn jacobian(&self) -> Option<&dyn DriftJacobian> {
        Some(self)
    }
}

impl DriftJacobian for Maxwell {
    fn drift_jacobian(&self, _t: f64, _x: &[f64], out: &mut [f64]) {
        out[0] = -1.0 / self.tau;
    }
}

impl TestProblem for Maxwell {
    fn name(&self) -> &'static str {
        "maxwell"
    }
    fn t_end(&self) -> f64 {
        self.t_end
    }
    fn structure(&self) -> Structure {
        Structure {
            noise: NoiseKind::None,
            linear: true,
        }
    }
    fn catalogue(&self) -> Option<CatalogueInfo> {
        Some(CatalogueInfo {
            title: "T7 Maxwell element, oscillatory stretch: s' = G eps0 w cos(wt) - s/tau, T = 2e-3 s",
            label: "T7",
            default_steps: &[128, 256, 512, 1024, 2048, 4096],
            note: None,
            strong_table: true,
        })
    }
    fn x0(&self) -> Vec<f64> {
        vec![0.0]
    }
    fn exact(&self, t: f64, _w: &[f64], out: &mut [f64]) -> bool {
        out[0] = self.exact_at(t);
        true
    }
    fn weak_targets(&self) -> Vec<WeakTarget> {
        vec![WeakTarget { name: "sigma", f: |x| x[0], exact: self.exact_at(self.t_end) }]
    }
}
