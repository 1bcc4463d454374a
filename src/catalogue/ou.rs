//! T1 / T2: Ornstein–Uhlenbeck `dX = λX dt + σ dW` (additive, linear).
//!
//! Exact law `X(t) ~ N(e^{λt}X₀, σ²(e^{2λt} − 1)/(2λ))`; stationary variance `−σ²/(2λ)`.
//! Strong errors use a fine reference on the same path (the exact solution needs the whole
//! path, not only `W(T)`).

use super::{LinearForm, CatalogueInfo, Structure, TestProblem};
use crate::sde::{ConstantNoise, DriftJacobian, KineticSplit, NoiseKind, Sde};

/// Ornstein–Uhlenbeck process.
#[derive(Debug, Clone)]
pub struct Ou {
    name: &'static str,
    title: &'static str,
    label: &'static str,
    /// Drift rate λ (< 0).
    pub lambda: f64,
    /// Noise σ.
    pub sigma: f64,
    /// Initial value.
    pub x0: f64,
    /// End time.
    pub t_end: f64,
    steps: &'static [u64],
    noise: ConstantNoise,
}

impl Ou {
    /// General OU problem with a catalogue name.
    pub fn new(name: &'static str, lambda: f64, sigma: f64, x0: f64, t_end: f64) -> Self {
        Ou {
            name,
            title: "dX = λX dt + σ dW",
            label: "T1",
            lambda,
            sigma,
            x0,
            t_end,
            steps: &[64, 128, 256, 512, 1024, 2048],
            noise: ConstantNoise::on_components(&[0], &[sigma]),
        }
    }

    /// T1: λ = −1, σ = 1, X₀ = 1, T = 1 (mean 0.367879, variance 0.432332 at T).
    pub fn standard() -> Self {
        let mut p = Self::new("ou", -1.0, 1.0, 1.0, 1.0);
        p.title = "T1 OU: dX = -X dt + dW, X0 = 1, T = 1";
        p
    }

    /// T2: λ = −10⁶, σ = 10³ (stationary variance 0.5), X₀ = 1, T = 10⁻⁵.
    pub fn stiff() -> Self {
        let mut p = Self::new("stiff-ou", -1e6, 1e3, 1.0, 1e-5);
        p.title = "T2 stiff OU: dX = -1e6 X dt + 1e3 dW, X0 = 1, T = 1e-5";
        p.label = "T2";
        p.steps = &[128, 256, 512, 1024, 2048, 4096];
        p
    }
}

impl Sde for Ou {
    type Diffusion = ConstantNoise;
    fn dim(&self) -> usize {
        1
    }
    fn drift(&self, _t: f64, x: &[f64], out: &mut [f64]) {
        out[0] = self.lambda * x[0];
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

impl DriftJacobian for Ou {
    fn drift_jacobian(&self, _t: f64, _x: &[f64], out: &mut [f64]) {
        out[0] = self.lambda;
    }
}

/// OU as a "velocity" with linear drag λ: no conservative or kinematic part, and the exact
/// dissipative flow `X ← e^{λs} X`. BAOAB-J is then `X_{n+1} = e^{λh}X_n + e^{λh/2}σΔW`.
impl KineticSplit for Ou {
    fn conservative(&self, _t: f64, _x: &[f64], out: &mut [f64]) {
        out[0] = 0.0;
    }
    fn advect(&self, _t: f64, _s: f64, _x: &mut [f64]) {}
    fn dissipate(&self, _t: f64, s: f64, x: &mut [f64]) {
        x[0] *= (self.lambda * s).exp();
    }
}

impl TestProblem for Ou {
    fn name(&self) -> &'static str {
        self.name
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
            title: self.title,
            label: self.label,
            default_steps: self.steps,
            note: None,
            strong_table: true,
        })
    }
    fn x0(&self) -> Vec<f64> {
        vec![self.x0]
    }
    fn linear_form(&self) -> Option<LinearForm> {
        Some(LinearForm {
            d: 1,
            m: 1,
            a: vec![self.lambda],
            f: vec![0.0],
            b: vec![self.sigma],
        })
    }
}

/// `3N` independent OU components `dX_i = λX_i dt + σ dW_i`, laid out as `N` "beads" with
/// three axes each, and declaring one noise group per axis (valid: the drift is linear, so
/// every mixed second derivative vanishes). The size knob for benches and scaling tests.
#[derive(Debug, Clone)]
pub struct OuBeads {
    /// Beads `N` (state dimension `3N`).
    pub beads: usize,
    /// Drift rate λ.
    pub lambda: f64,
    /// Noise σ.
    pub sigma: f64,
    noise: ConstantNoise,
    groups: crate::sde::NoiseGroups,
}

impl OuBeads {
    /// `N` beads with λ = −1, σ = 1, X₀ = 1, T = 1.
    pub fn new(beads: usize) -> Self {
        let d = 3 * beads;
        let rows: Vec<usize> = (0..d).collect();
        OuBeads {
            beads,
            lambda: -1.0,
            sigma: 1.0,
            noise: ConstantNoise::on_components(&rows, &vec![1.0; d]),
            groups: crate::sde::NoiseGroups {
                groups: (0..3).map(|g| (0..beads).map(|k| 3 * k + g).collect()).collect(),
            },
        }
    }
}

impl Sde for OuBeads {
    type Diffusion = ConstantNoise;
    fn dim(&self) -> usize {
        3 * self.beads
    }
    fn drift(&self, _t: f64, x: &[f64], out: &mut [f64]) {
        for (o, &v) in out.iter_mut().zip(x) {
            *o = self.lambda * v;
        }
    }
    fn diffusion(&self) -> &ConstantNoise {
        &self.noise
    }
    fn noise_groups(&self) -> Option<&crate::sde::NoiseGroups> {
        Some(&self.groups)
    }
    fn jacobian(&self) -> Option<&dyn DriftJacobian> {
        Some(self)
    }
    fn kinetic(&self) -> Option<&dyn KineticSplit> {
        Some(self)
    }
}

impl DriftJacobian for OuBeads {
    fn drift_jacobian(&self, _t: f64, x: &[f64], out: &mut [f64]) {
        let d = x.len();
        out.fill(0.0);
        for i in 0..d {
            out[i * d + i] = self.lambda;
        }
    }
}

/// As [`Ou`]: every component a velocity with linear drag, exact flow `e^{λs}`.
impl KineticSplit for OuBeads {
    fn conservative(&self, _t: f64, _x: &[f64], out: &mut [f64]) {
        out.fill(0.0);
    }
    fn advect(&self, _t: f64, _s: f64, _x: &mut [f64]) {}
    fn dissipate(&self, _t: f64, s: f64, x: &mut [f64]) {
        let f = (self.lambda * s).exp();
        for v in x.iter_mut() {
            *v *= f;
        }
    }
}

impl TestProblem for OuBeads {
    fn name(&self) -> &'static str {
        "ou-beads"
    }
    fn t_end(&self) -> f64 {
        1.0
    }
    fn structure(&self) -> Structure {
        Structure {
            noise: NoiseKind::Additive,
            linear: true,
        }
    }
    fn catalogue(&self) -> Option<CatalogueInfo> {
        Some(CatalogueInfo {
            title: "3N independent OU components (N = 4 beads in the catalogue), grouped noise, T = 1",
            label: "T1",
            default_steps: &[64, 128, 256, 512, 1024, 2048],
            note: None,
            strong_table: true,
        })
    }
    fn x0(&self) -> Vec<f64> {
        vec![1.0; 3 * self.beads]
    }
    fn linear_form(&self) -> Option<LinearForm> {
        let d = self.dim();
        let mut a = vec![0.0; d * d];
        let mut b = vec![0.0; d * d];
        for i in 0..d {
            a[i * d + i] = self.lambda;
            b[i * d + i] = self.sigma;
        }
        Some(LinearForm { d, m: d, a, f: vec![0.0; d], b })
    }
}
