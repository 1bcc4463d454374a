//! Shared stage engine of the Rößler SRA family (additive noise), used by
//! [`super::sra1`] and [`super::sra3`].
//!
//! `H_1 = X_n`, `H_i = X_n + h Σ_{j<i} A_ij a(t_n + c_j h, H_j) + Σ_{j<i} B_ij · BΔZ/h`,
//! `X_{n+1} = X_n + h Σ_i α_i a(t_n + c_i h, H_i) + BΔW` (methods.md §1.5; constant `B`).
//! The embedded Euler–Maruyama companion gives the local error estimate
//! `e = h[Σ α_i a(H_i) − a(H_1)]` at no extra cost (methods.md §2.1, E1).
//!
//! With time-dependent `B(t)` ([`AdditiveNoise::time_dependent`]) the noise is read at the
//! noise stage times `t_n + c⁽¹⁾_j h` (Rößler 2010; methods.md §1.5):
//! `H_i = X_n + h Σ_{j<i} A_ij a(t_n + c⁽⁰⁾_j h, H_j) + Σ_{j<i} B_ij B(t_n + c⁽¹⁾_j h) ΔZ/h` and
//! `X_{n+1} = X_n + h Σ α_i a(H_i) + Σ_i (β⁽¹⁾_i ΔW + β⁽²⁾_i ΔZ/h) B(t_n + c⁽¹⁾_i h)`. For SRA1 and
//! SRA3 (`c⁽¹⁾ = (1, 0, …)`, `β⁽¹⁾ = (1, 0, …)`, `β⁽²⁾ = (−1, 1, 0, …)`) the last sum is
//! `B(t_n+h)ΔW − [B(t_n+h) − B(t_n)] ΔZ/h = B(t_n)ΔW + ∂_tB (hΔW − ΔZ) + O(h^{5/2})`: the
//! `L⁰b I_(0,j)` term. The estimate then also holds the EM companion's missing part of it,
//! `Σ_i (β⁽¹⁾_i ΔW + β⁽²⁾_i ΔZ/h) B(t_n + c⁽¹⁾_i h) − B(t_n)ΔW`.

use super::{Scheme, SchemeMeta};
use crate::sde::{AdditiveNoise, Sde};

/// An SRA tableau for autonomous-noise additive SDEs.
#[derive(Debug)]
pub struct SraTableau {
    /// Metadata of the scheme this tableau defines.
    pub meta: &'static SchemeMeta,
    /// Drift coefficients `A_ij` (row `i`, `j < i`).
    pub a: &'static [&'static [f64]],
    /// Noise-stage coefficients `B_ij` multiplying `BΔZ/h`.
    pub b: &'static [&'static [f64]],
    /// Weights `α_i`.
    pub alpha: &'static [f64],
    /// Stage times `c⁽⁰⁾_i`.
    pub c: &'static [f64],
    /// Noise stage times `c⁽¹⁾_i` (read only for time-dependent `B`).
    pub c1: &'static [f64],
    /// Noise weights `β⁽¹⁾_i` of `ΔW` (time-dependent `B`).
    pub beta1: &'static [f64],
    /// Noise weights `β⁽²⁾_i` of `ΔZ/h` (time-dependent `B`).
    pub beta2: &'static [f64],
}

impl SraTableau {
    /// Number of stages.
    pub fn stages(&self) -> usize {
        self.alpha.len()
    }
}

/// SRA cache.
#[derive(Debug, Clone)]
pub struct Sra {
    tab: &'static SraTableau,
    k: Vec<Vec<f64>>,
    stage: Vec<f64>,
    w: Vec<f64>,
    est: Vec<f64>,
}

impl Sra {
    /// Cache for `model` with tableau `tab`.
    pub fn new<M: Sde>(model: &M, tab: &'static SraTableau) -> Self {
        let d = model.dim();
        Sra {
            tab,
            k: vec![vec![0.0; d]; tab.stages()],
            stage: vec![0.0; d],
            w: vec![0.0; d],
            est: vec![0.0; d],
        }
    }
}

impl<M> Scheme<M> for Sra
where
    M: Sde,
    M::Diffusion: AdditiveNoise,
{
    fn meta(&self) -> &'static SchemeMeta {
        self.tab.meta
    }
    fn drift_evals_per_step(&self) -> usize {
        self.tab.stages()
    }
    fn step(&mut self, model: &M, t: f64, h: f64, x: &mut [f64], dw: &[f64], dz: &[f64]) {
        let tab = self.tab;
        let bm = model.diffusion();
        if bm.time_dependent() {
            return self.step_time_dependent(model, t, h, x, dw, dz);
        }
        self.stages(model, t, h, x, dz, false);
        // x += h Σ α_i k_i, estimate e = h(Σ α_i k_i − k_1), accumulated stage by stage so
        // every loop is a contiguous axpy.
        for (e, &k0) in self.est.iter_mut().zip(&self.k[0]) {
            *e = -h * k0;
        }
        for i in 0..tab.stages() {
            let c = h * tab.alpha[i];
            for (e, &k) in self.est.iter_mut().zip(&self.k[i]) {
                *e += c * k;
            }
        }
        for (xq, &e) in x.iter_mut().zip(&self.est) {
            *xq += e;
        }
        let k0 = &self.k[0];
        for (xq, &k) in x.iter_mut().zip(k0) {
            *xq += h * k;
        }
        bm.add_scaled(t, dw, 1.0, x);
    }
    fn error_estimate(&self) -> Option<&[f64]> {
        Some(&self.est)
    }
}

impl Sra {
    /// The stages `k_i = a(t + c_i h, X_n + h Σ_j a_ij k_j + Σ_j b_ij B ΔZ/h)` into `self.k`.
    /// With constant `B` the noise term is `w = BΔZ/h`, formed once (the constant-noise step's
    /// operations, bit for bit); with `B(t)` (`time_dependent`) it is `B(t + c⁽¹⁾_j h)ΔZ/h`.
    fn stages<M>(&mut self, model: &M, t: f64, h: f64, x: &[f64], dz: &[f64], time_dependent: bool)
    where
        M: Sde,
        M::Diffusion: AdditiveNoise,
    {
        let tab = self.tab;
        let bm = model.diffusion();
        if !time_dependent {
            self.w.fill(0.0);
            bm.add_scaled(t, dz, 1.0 / h, &mut self.w);
        }
        model.drift(t, x, &mut self.k[0]);
        for i in 1..tab.stages() {
            self.stage.copy_from_slice(x);
            for j in 0..i {
                let (aij, bij) = (tab.a[i][j], tab.b[i][j]);
                if aij != 0.0 {
                    for (sq, &k) in self.stage.iter_mut().zip(&self.k[j]) {
                        *sq += h * aij * k;
                    }
                }
                if bij != 0.0 {
                    if time_dependent {
                        bm.add_scaled(t + tab.c1[j] * h, dz, bij / h, &mut self.stage);
                    } else {
                        for (sq, &w) in self.stage.iter_mut().zip(&self.w) {
                            *sq += bij * w;
                        }
                    }
                }
            }
            model.drift(t + tab.c[i] * h, &self.stage, &mut self.k[i]);
        }
    }

    /// The step with `B(t)` read at the noise stage times (module docs). A separate path so
    /// that the constant-noise step keeps its operations, and its results, bit for bit.
    fn step_time_dependent<M>(&mut self, model: &M, t: f64, h: f64, x: &mut [f64], dw: &[f64], dz: &[f64])
    where
        M: Sde,
        M::Diffusion: AdditiveNoise,
    {
        let tab = self.tab;
        let bm = model.diffusion();
        self.stages(model, t, h, x, dz, true);
        // est = h(Σ α_i k_i − k_1) + Σ_i (β⁽¹⁾_i ΔW + β⁽²⁾_i ΔZ/h) B(t + c⁽¹⁾_i h) − B(t)ΔW.
        for (e, &k0) in self.est.iter_mut().zip(&self.k[0]) {
            *e = -h * k0;
        }
        for i in 0..tab.stages() {
            let c = h * tab.alpha[i];
            for (e, &k) in self.est.iter_mut().zip(&self.k[i]) {
                *e += c * k;
            }
            let ti = t + tab.c1[i] * h;
            if tab.beta1[i] != 0.0 {
                bm.add_scaled(ti, dw, tab.beta1[i], &mut self.est);
            }
            if tab.beta2[i] != 0.0 {
                bm.add_scaled(ti, dz, tab.beta2[i] / h, &mut self.est);
            }
        }
        bm.add_scaled(t, dw, -1.0, &mut self.est);
        // x += h a(X_n) + B(t)ΔW + est: the EM companion plus the estimate.
        for (xq, (&k, &e)) in x.iter_mut().zip(self.k[0].iter().zip(&self.est)) {
            *xq += h * k + e;
        }
        bm.add_scaled(t, dw, 1.0, x);
    }
}
