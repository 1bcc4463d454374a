//! A smooth nonlinear additive-noise problem on which the order-1.5 schemes show their
//! generic strong order 1.5 (on linear drift they show 2, see [`crate::scheme::SchemeMeta`]).
//!
//! Double well `dX = (X − X³) dt + σ dW`, σ = 0.5, X₀ = 0.5, T = 1. The leading local error
//! of the 1.5 schemes is `a'' b² I_(1,1,0)` with `a'' = −6X ≠ 0`, mean zero and standard
//! deviation `O(h²)`, hence global strong order 1.5. No closed form; strong errors use a
//! fine reference on the same path. SRA1/SRA3 capture part of that term through their
//! `ΔZ` stage, so their `h^{1.5}` constant is small and their local slopes approach 1.5 from
//! above (≈1.6 at h = 1/8 … 1/256, measured); the default ladder h = 2⁻⁷ … 2⁻¹² is in the
//! asymptotic regime for every scheme. Stationary density `∝ exp((X²/2 − X⁴/4)·2/σ²)`.

use super::{CatalogueInfo, Structure, TestProblem};
use crate::sde::{ConstantNoise, DriftJacobian, NoiseKind, Sde};

/// Double-well potential with additive noise.
#[derive(Debug, Clone)]
pub struct DoubleWell {
    /// Noise σ.
    pub sigma: f64,
    /// Initial value.
    pub x0: f64,
    noise: ConstantNoise,
}

impl DoubleWell {
    /// σ = 0.5, X₀ = 0.5, T = 1.
    pub fn standard() -> Self {
        let sigma = 0.5;
        DoubleWell {
            sigma,
            x0: 0.5,
            noise: ConstantNoise::on_components(&[0], &[sigma]),
        }
    }
}

impl Sde for DoubleWell {
    type Diffusion = ConstantNoise;
    fn dim(&self) -> usize {
        1
    }
    fn drift(&self, _t: f64, x: &[f64], out: &mut [f64]) {
        out[0] = x[0] - x[0] * x[0] * x[0];
    }
    fn diffusion(&self) -> &ConstantNoise {
        &self.noise
    }
    fn jacobian(&self) -> Option<&dyn DriftJacobian> {
        Some(self)
    }
}

impl DriftJacobian for DoubleWell {
    fn drift_jacobian(&self, _t: f64, x: &[f64], out: &mut [f64]) {
        out[0] = 1.0 - 3.0 * x[0] * x[0];
    }
}

impl TestProblem for DoubleWell {
    fn name(&self) -> &'static str {
        "double-well"
    }
    fn t_end(&self) -> f64 {
        1.0
    }
    fn structure(&self) -> Structure {
        Structure {
            noise: NoiseKind::Additive,
            linear: false,
        }
    }
    fn catalogue(&self) -> Option<CatalogueInfo> {
        Some(CatalogueInfo {
            title: "double well: dX = (X - X^3) dt + 0.5 dW, X0 = 0.5, T = 1",
            label: "extra",
            default_steps: &[128, 256, 512, 1024, 2048, 4096],
            note: None,
            strong_table: true,
        })
    }
    fn x0(&self) -> Vec<f64> {
        vec![self.x0]
    }
}
