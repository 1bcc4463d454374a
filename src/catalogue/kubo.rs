//! T4: Kubo oscillator, scalar noise on a 2-vector (general noise).
//!
//! Itô form `dX = (ωJX − σ²X/2) dt + σJX dW`, `J = [[0, −1], [1, 0]]`; exact pathwise
//! `X(t) = Rot(ωt + σW(t)) X₀`, `|X(t)| = |X₀|`. With `X₀ = (1, 0)`:
//! `E X = e^{−σ²t/2}(cos ωt, sin ωt)`.

use super::{CatalogueInfo, Structure, TestProblem, WeakTarget};
use crate::sde::{DriftJacobian, LinearNoise, NoiseKind, Sde};

/// Kubo oscillator.
#[derive(Debug, Clone)]
pub struct Kubo {
    /// Frequency ω.
    pub omega: f64,
    /// Noise σ.
    pub sigma: f64,
    /// End time.
    pub t_end: f64,
    noise: LinearNoise,
}

impl Kubo {
    /// ω = 1, σ = 1, X₀ = (1, 0), T = 1.
    pub fn standard() -> Self {
        let sigma = 1.0;
        Kubo {
            omega: 1.0,
            sigma,
            t_end: 1.0,
            noise: LinearNoise::new(2, vec![vec![0.0, -sigma, sigma, 0.0]]),
        }
    }
}

impl Sde for Kubo {
    type Diffusion = LinearNoise;
    fn dim(&self) -> usize {
        2
    }
    fn drift(&self, _t: f64, x: &[f64], out: &mut [f64]) {
        let c = 0.5 * self.sigma * self.sigma;
        out[0] = -self.omega * x[1] - c * x[0];
        out[1] = self.omega * x[0] - c * x[1];
    }
    fn diffusion(&self) -> &LinearNoise {
        &self.noise
    }
    fn jacobian(&self) -> Option<&dyn DriftJacobian> {
        Some(self)
    }
}

impl DriftJacobian for Kubo {
    fn drift_jacobian(&self, _t: f64, _x: &[f64], out: &mut [f64]) {
        let c = 0.5 * self.sigma * self.sigma;
        out.copy_from_slice(&[-c, -self.omega, self.omega, -c]);
    }
}

impl TestProblem for Kubo {
    fn name(&self) -> &'static str {
        "kubo"
    }
    fn t_end(&self) -> f64 {
        self.t_end
    }
    fn structure(&self) -> Structure {
        Structure {
            noise: NoiseKind::General,
            linear: true,
        }
    }
    fn catalogue(&self) -> Option<CatalogueInfo> {
        Some(CatalogueInfo {
            title: "T4 Kubo oscillator: dX = (J - X/2) dt + JX dW, X0 = (1, 0), T = 1",
            label: "T4",
            default_steps: &[64, 128, 256, 512, 1024, 2048],
            note: None,
            strong_table: true,
        })
    }
    fn x0(&self) -> Vec<f64> {
        vec![1.0, 0.0]
    }
    fn exact(&self, t: f64, w: &[f64], out: &mut [f64]) -> bool {
        let th = self.omega * t + self.sigma * w[0];
        out[0] = th.cos();
        out[1] = th.sin();
        true
    }
    fn weak_targets(&self) -> Vec<WeakTarget> {
        let t = self.t_end;
        let damp = (-0.5 * self.sigma * self.sigma * t).exp();
        vec![
            WeakTarget { name: "E[x0]", f: |x| x[0], exact: damp * (self.omega * t).cos() },
            WeakTarget { name: "E[x1]", f: |x| x[1], exact: damp * (self.omega * t).sin() },
            WeakTarget { name: "E[|x|^2]", f: |x| x[0] * x[0] + x[1] * x[1], exact: 1.0 },
        ]
    }
}
