//! T11: kinetic non-diagonal drag, the structure test for the jet schemes.
//!
//! Per bead `k` (2-D): `dr = v dt`, `dv = (−ω² r − c t_k t_kᵀ v + spring) dt + b dW`, with a
//! fixed tilted tangent `t_k = (cos θ_k, sin θ_k)`, so the drag couples the x and y velocity
//! components of a bead as in the jet (its block is `∝ t tᵀ`). One bead: ω = 2, c = 3,
//! b = 1, θ = 0.6, r₀ = (1, 0), v₀ = 0, T = 1. The three-bead variant adds neighbour springs
//! (stiffness κ = 1) and declares the jet's noise groups (one per axis, across beads), so
//! Platen 1.5 runs in its grouped form. Linear: exact moments from the linear form.
//!
//! State layout: `[r_x0, r_y0, …, v_x0, v_y0, …]`; noise column `2k + g` drives `v_g` of
//! bead `k`.

use super::{LinearForm, CatalogueInfo, Structure, TestProblem};
use crate::sde::{ConstantNoise, DriftJacobian, KineticSplit, NoiseGroups, NoiseKind, Sde};

/// Tilted-drag beads.
#[derive(Debug, Clone)]
pub struct TiltedDrag {
    name: &'static str,
    /// ω.
    pub omega: f64,
    /// Drag c.
    pub c: f64,
    /// Noise b.
    pub b: f64,
    /// Neighbour spring stiffness.
    pub kappa: f64,
    /// Tangent angles θ_k.
    pub theta: Vec<f64>,
    tangents: Vec<(f64, f64)>,
    noise: ConstantNoise,
    groups: Option<NoiseGroups>,
}

impl TiltedDrag {
    fn build(name: &'static str, theta: Vec<f64>, kappa: f64, grouped: bool) -> Self {
        let n = theta.len();
        let b = 1.0;
        let rows: Vec<usize> = (0..2 * n).map(|j| 2 * n + j).collect();
        let groups = grouped.then(|| NoiseGroups {
            groups: (0..2).map(|g| (0..n).map(|k| 2 * k + g).collect()).collect(),
        });
        TiltedDrag {
            name,
            omega: 2.0,
            c: 3.0,
            b,
            kappa,
            tangents: theta.iter().map(|t| (t.cos(), t.sin())).collect(),
            theta,
            noise: ConstantNoise::on_components(&rows, &vec![b; 2 * n]),
            groups,
        }
    }

    /// One bead, θ = 0.6 (T11).
    pub fn standard() -> Self {
        Self::build("tilted-drag", vec![0.6], 0.0, false)
    }

    /// Three beads with θ = (0.6, 1.1, −0.4), springs κ = 1, grouped noise.
    pub fn three_beads() -> Self {
        Self::build("tilted-drag-3", vec![0.6, 1.1, -0.4], 1.0, true)
    }

    fn beads(&self) -> usize {
        self.theta.len()
    }
}

impl Sde for TiltedDrag {
    type Diffusion = ConstantNoise;
    fn dim(&self) -> usize {
        4 * self.beads()
    }
    fn drift(&self, _t: f64, x: &[f64], out: &mut [f64]) {
        let n = self.beads();
        let (r, v) = x.split_at(2 * n);
        let w2 = self.omega * self.omega;
        for k in 0..n {
            let (tx, ty) = self.tangents[k];
            let u = tx * v[2 * k] + ty * v[2 * k + 1];
            for g in 0..2 {
                let mut f = -w2 * r[2 * k + g] - self.c * u * [tx, ty][g];
                if k > 0 {
                    f += self.kappa * (r[2 * (k - 1) + g] - r[2 * k + g]);
                }
                if k + 1 < n {
                    f += self.kappa * (r[2 * (k + 1) + g] - r[2 * k + g]);
                }
                out[2 * n + 2 * k + g] = f;
                out[2 * k + g] = v[2 * k + g];
            }
        }
    }
    fn diffusion(&self) -> &ConstantNoise {
        &self.noise
    }
    fn noise_groups(&self) -> Option<&NoiseGroups> {
        self.groups.as_ref()
    }
    fn jacobian(&self) -> Option<&dyn DriftJacobian> {
        Some(self)
    }
    fn kinetic(&self) -> Option<&dyn KineticSplit> {
        Some(self)
    }
}

/// Constant (the drift is linear): `∂ṙ/∂v = I`; `∂v̇_k/∂r` from the trap and the springs;
/// `∂v̇_k/∂v_k = −c t_k t_kᵀ`.
impl DriftJacobian for TiltedDrag {
    fn drift_jacobian(&self, _t: f64, _x: &[f64], out: &mut [f64]) {
        let n = self.beads();
        let d = 4 * n;
        out.fill(0.0);
        let w2 = self.omega * self.omega;
        for k in 0..n {
            let (tx, ty) = self.tangents[k];
            let tk = [tx, ty];
            for g in 0..2 {
                let ri = 2 * k + g;
                let vi = 2 * n + 2 * k + g;
                out[ri * d + vi] = 1.0;
                let mut diag = -w2;
                if k > 0 {
                    out[vi * d + 2 * (k - 1) + g] = self.kappa;
                    diag -= self.kappa;
                }
                if k + 1 < n {
                    out[vi * d + 2 * (k + 1) + g] = self.kappa;
                    diag -= self.kappa;
                }
                out[vi * d + ri] = diag;
                for (q, tq) in tk.iter().enumerate() {
                    out[vi * d + 2 * n + 2 * k + q] = -self.c * tk[g] * tq;
                }
            }
        }
    }
}

/// Conservative: the trap and the springs (positions only); kinematic: `r += s v`;
/// dissipative: the drag along `t_k`, exact flow `u ← e^{−cs}u` for `u = t_k·v_k`.
impl KineticSplit for TiltedDrag {
    fn conservative(&self, _t: f64, x: &[f64], out: &mut [f64]) {
        let n = self.beads();
        let w2 = self.omega * self.omega;
        for k in 0..n {
            for g in 0..2 {
                let r = |j: usize| x[2 * j + g];
                let mut f = -w2 * r(k);
                if k > 0 {
                    f += self.kappa * (r(k - 1) - r(k));
                }
                if k + 1 < n {
                    f += self.kappa * (r(k + 1) - r(k));
                }
                out[2 * k + g] = 0.0;
                out[2 * n + 2 * k + g] = f;
            }
        }
    }
    fn advect(&self, _t: f64, s: f64, x: &mut [f64]) {
        let m = 2 * self.beads();
        let (r, v) = x.split_at_mut(m);
        for (ri, vi) in r.iter_mut().zip(v.iter()) {
            *ri += s * vi;
        }
    }
    fn dissipate(&self, _t: f64, s: f64, x: &mut [f64]) {
        let n = self.beads();
        let f = (-self.c * s).exp() - 1.0;
        for k in 0..n {
            let (tx, ty) = self.tangents[k];
            let i = 2 * n + 2 * k;
            let u = tx * x[i] + ty * x[i + 1];
            x[i] += f * u * tx;
            x[i + 1] += f * u * ty;
        }
    }
}

impl TestProblem for TiltedDrag {
    fn name(&self) -> &'static str {
        self.name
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
            title: if self.beads() == 1 {
                "T11 tilted drag: dr = v dt, dv = (-4r - 3 t t^T v) dt + dW, theta = 0.6, T = 1"
            } else {
                "T11 three tilted-drag beads with springs, grouped noise (x, y), T = 1"
            },
            label: "T11",
            default_steps: &[64, 128, 256, 512, 1024, 2048],
            note: None,
            strong_table: true,
        })
    }
    fn x0(&self) -> Vec<f64> {
        let n = self.beads();
        let mut x = vec![0.0; 4 * n];
        for k in 0..n {
            x[2 * k] = 1.0 + k as f64 * 0.5;
        }
        x
    }
    fn linear_form(&self) -> Option<LinearForm> {
        let d = self.dim();
        let m = 2 * self.beads();
        let mut a = vec![0.0; d * d];
        let mut e = vec![0.0; d];
        let mut col = vec![0.0; d];
        // Columns of A by probing the (linear, unforced) drift with unit vectors.
        for j in 0..d {
            e.fill(0.0);
            e[j] = 1.0;
            self.drift(0.0, &e, &mut col);
            for i in 0..d {
                a[i * d + j] = col[i];
            }
        }
        let mut b = vec![0.0; d * m];
        for j in 0..m {
            b[(m + j) * m + j] = self.b;
        }
        Some(LinearForm { d, m, a, f: vec![0.0; d], b })
    }
}
