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

use super::{LinearForm, ProblemInfo, StrongReference, Structure, TestProblem};
use crate::sde::{ConstantNoise, NoiseGroups, NoiseKind, Sde};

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
}

impl TestProblem for TiltedDrag {
    fn info(&self) -> ProblemInfo {
        ProblemInfo {
            name: self.name,
            title: if self.beads() == 1 {
                "T11 tilted drag: dr = v dt, dv = (-4r - 3 t t^T v) dt + dW, theta = 0.6, T = 1"
            } else {
                "T11 three tilted-drag beads with springs, grouped noise (x, y), T = 1"
            },
            label: "T11",
            t_end: 1.0,
            structure: Structure {
                noise: NoiseKind::Additive,
                linear: true,
            },
            reference: StrongReference::Fine,
            default_steps: &[64, 128, 256, 512, 1024, 2048],
            note: None,
            strong_table: true,
        }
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
