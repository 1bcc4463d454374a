//! T5: the 1-D nonlinear-drag Langevin equation, the jet's non-smooth drift.
//!
//! `dv = (F − γ|v|^{0.19} v) dt + √(2D) dW`. Stationary density (zero-flux Fokker–Planck)
//! `p(v) ∝ exp((F v − γ|v|^{2.19}/2.19)/D)`, whose moments are computed here by quadrature.
//! Exact generator identities for any F: `E[|v|^{0.19} v] = F/γ` and
//! `γ E|v|^{2.19} = D + F E v`.
//!
//! `|v|^{0.19} v` is C¹ with `g'' ~ |v|^{−0.81}`: on paths that cross `v = 0` the 1.5
//! schemes lose order (methods.md §5.1; heuristic `1.25 + 0.19/2 ≈ 1.35`, measured 1.32
//! for Platen and 1.35 for SRA1 with F = 0, v₀ = 0).

use super::{CatalogueInfo, Structure, TestProblem, WeakTarget};
use crate::sde::{ConstantNoise, DriftJacobian, KineticSplit, NoiseKind, Sde};

/// Exponent of the drag law beyond linear.
pub const DRAG_EXPONENT: f64 = 0.19;

/// Nonlinear-drag Langevin equation.
#[derive(Debug, Clone)]
pub struct DragLangevin {
    name: &'static str,
    title: &'static str,
    /// Constant force F.
    pub force: f64,
    /// Drag coefficient γ.
    pub gamma: f64,
    /// Noise intensity D.
    pub d: f64,
    /// Initial velocity.
    pub v0: f64,
    /// End time.
    pub t_end: f64,
    noise: ConstantNoise,
}

impl DragLangevin {
    /// General parameters.
    pub fn new(name: &'static str, title: &'static str, force: f64, gamma: f64, d: f64, v0: f64, t_end: f64) -> Self {
        DragLangevin {
            name,
            title,
            force,
            gamma,
            d,
            v0,
            t_end,
            noise: ConstantNoise::on_components(&[0], &[(2.0 * d).sqrt()]),
        }
    }

    /// F = 0, γ = D = 1, v₀ = 0, T = 1: many crossings of the kink (order reduction).
    pub fn kink() -> Self {
        Self::new("drag-langevin", "T5 drag Langevin at the kink: dv = -|v|^0.19 v dt + sqrt(2) dW, v0 = 0, T = 1", 0.0, 1.0, 1.0, 0.0, 1.0)
    }

    /// F = 1, γ = D = 1, v₀ = 0, T = 10 (relaxed to the stationary law to ~1e-5).
    pub fn stationary() -> Self {
        Self::new("drag-stationary", "T5 drag Langevin, stationary: dv = (1 - |v|^0.19 v) dt + sqrt(2) dW, v0 = 0, T = 10", 1.0, 1.0, 1.0, 0.0, 10.0)
    }

    /// Stationary moments `(E v, E v², E|v|)` by composite Simpson quadrature of the
    /// stationary density on a range covering 60 e-folds of it.
    pub fn stationary_moments(&self) -> (f64, f64, f64) {
        let logp = |v: f64| (self.force * v - self.gamma * v.abs().powf(2.0 + DRAG_EXPONENT) / (2.0 + DRAG_EXPONENT)) / self.d;
        // Range where log p falls 60 below its maximum on both sides.
        let mut hi = 1.0;
        while logp(hi) > -60.0 || logp(-hi) > -60.0 {
            hi *= 1.5;
        }
        let n = 200_000usize;
        let dx = 2.0 * hi / n as f64;
        let (mut z, mut m1, mut m2, mut ma) = (0.0, 0.0, 0.0, 0.0);
        for i in 0..=n {
            let v = -hi + i as f64 * dx;
            let w = if i == 0 || i == n { 1.0 } else if i % 2 == 1 { 4.0 } else { 2.0 };
            let p = logp(v).exp() * w;
            z += p;
            m1 += p * v;
            m2 += p * v * v;
            ma += p * v.abs();
        }
        (m1 / z, m2 / z, ma / z)
    }
}

impl Sde for DragLangevin {
    type Diffusion = ConstantNoise;
    fn dim(&self) -> usize {
        1
    }
    fn drift(&self, _t: f64, x: &[f64], out: &mut [f64]) {
        let v = x[0];
        out[0] = self.force - self.gamma * v.abs().powf(DRAG_EXPONENT) * v;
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

/// `∂a/∂v = −1.19 γ |v|^{0.19}` (continuous, zero at the kink `v = 0`).
impl DriftJacobian for DragLangevin {
    fn drift_jacobian(&self, _t: f64, x: &[f64], out: &mut [f64]) {
        out[0] = -(1.0 + DRAG_EXPONENT) * self.gamma * x[0].abs().powf(DRAG_EXPONENT);
    }
}

impl DragLangevin {
    /// The exact flow of the drag alone, `dv/ds = −γ|v|^{0.19}v`, over a time `s ≥ 0`:
    /// `|v|^{−0.19}` grows linearly at the rate `0.19γ`, so
    /// `v(s) = sgn(v₀)(|v₀|^{−0.19} + 0.19γs)^{−1/0.19}`, and `v₀ = 0` stays 0
    /// (methods.md §1.11, the D step of BAOAB-J).
    pub fn drag_flow(&self, v0: f64, s: f64) -> f64 {
        if v0 == 0.0 {
            return 0.0;
        }
        let p = DRAG_EXPONENT;
        v0.signum() * (v0.abs().powf(-p) + p * self.gamma * s).powf(-1.0 / p)
    }
}

/// The constant force `F` is the conservative part, the drag the dissipative one (exact
/// flow [`DragLangevin::drag_flow`]); there are no positions.
impl KineticSplit for DragLangevin {
    fn conservative(&self, _t: f64, _x: &[f64], out: &mut [f64]) {
        out[0] = self.force;
    }
    fn advect(&self, _t: f64, _s: f64, _x: &mut [f64]) {}
    fn dissipate(&self, _t: f64, s: f64, x: &mut [f64]) {
        x[0] = self.drag_flow(x[0], s);
    }
}

impl TestProblem for DragLangevin {
    fn name(&self) -> &'static str {
        self.name
    }
    fn t_end(&self) -> f64 {
        self.t_end
    }
    fn structure(&self) -> Structure {
        Structure {
            noise: NoiseKind::Additive,
            linear: false,
        }
    }
    fn catalogue(&self) -> Option<CatalogueInfo> {
        Some(CatalogueInfo {
            title: self.title,
            label: "T5",
            default_steps: if self.t_end > 5.0 { &[40, 80, 160, 320, 640] } else { &[64, 128, 256, 512, 1024, 2048] },
            note: Some(
                "non-smooth drift |v|^0.19 v: the order-1.5 schemes reduce to about 1.32-1.35 on \
                 paths crossing v = 0 (methods.md §5.1)",
            ),
            strong_table: false,
        })
    }
    fn x0(&self) -> Vec<f64> {
        vec![self.v0]
    }
    fn weak_targets(&self) -> Vec<WeakTarget> {
        if self.t_end < 5.0 {
            return Vec::new();
        }
        let (m1, m2, _) = self.stationary_moments();
        let force = self.force / self.gamma;
        vec![
            WeakTarget { name: "E[v]", f: |x| x[0], exact: m1 },
            WeakTarget { name: "E[v^2]", f: |x| x[0] * x[0], exact: m2 },
            WeakTarget { name: "E[|v|^0.19 v]", f: |x| x[0].abs().powf(DRAG_EXPONENT) * x[0], exact: force },
        ]
    }
}
