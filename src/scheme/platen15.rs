//! Explicit Platen strong order 1.5 (Kloeden & Platen §11.2), for additive and diagonal noise.
//!
//! # Update, additive noise (K&P 11.2.19; methods.md §1.4.2)
//! With `Υ^j_± = X_n + a h/m ± b^j √h` evaluated at `t_n + h/m`:
//! `X_{n+1} = X_n + a h + BΔW + (1/(2√h)) Σ_j [a(Υ^j_+) − a(Υ^j_−)] ΔZ^j
//!            + (h/4) Σ_j [a(Υ^j_+) − 2a + a(Υ^j_−)]`.
//! The last two sums equal `J_a B ΔZ + ½ L⁰a h² + O(h^{5/2})`. The `1/m` in `Υ` is essential.
//!
//! **Grouped form** (methods.md §1.4.4), used when the model declares
//! [`crate::sde::NoiseGroups`] (columns whose mixed second drift derivatives vanish):
//! the `ΔZ` term is one central difference along `w = BΔZ`,
//! `(h/2)[a(X + w/h) − a(X − w/h)] = J_a w + O(h^{5/2})`, and the `h²` term runs over the `G`
//! groups with `β^g = Σ_{j∈g} b^j`, `Υ^g_± = X + a h/G ± √h β^g` at `t_n + h/G`. Cost
//! `2G + 3` drift evaluations instead of `2m + 1` (9 for the jet's three groups, whatever `N`).
//!
//! With time-dependent `B(t)` the step adds `[B(t_n+h) − B(t_n)](ΔW − ΔZ/h)`, the
//! `L⁰b I_(0,j) = ∂_t b^j (hΔW^j − ΔZ^j)` term to `O(h^{5/2})` (methods.md §1.4.1's
//! `I_(0,1)` line for state-independent `b`), and keeps it in the embedded estimate.
//!
//! With no Wiener components (an ODE) the step uses one group with `β = 0`, which makes it
//! Heun's method (order 2), the deterministic part of the scheme.
//!
//! # Update, diagonal noise (methods.md §1.4.3)
//! With `Υ^j_± = X + (h/m) a ± √h b^j(X^j) e_j`, `Φ^k_± = Υ^k_+ ± √h b^k(Υ^k_+) e_k`, per
//! component `k`:
//! `X^k_{n+1} = X^k + a^k h + b^k ΔW^k + (1/(2√h)) Σ_j [a^k(Υ^j_+) − a^k(Υ^j_−)] ΔZ^j
//!   + (h/4) Σ_j [a^k(Υ^j_+) − 2a^k + a^k(Υ^j_−)]
//!   + (1/(4√h)) [b^k(Υ^k_+) − b^k(Υ^k_−)] ((ΔW^k)² − h)
//!   + (1/(2h)) Σ_j [b^k(Υ^j_+) − 2b^k + b^k(Υ^j_−)] (hΔW^k − ΔZ^k)
//!   + (1/(4h)) [b^k(Φ^k_+) − b^k(Φ^k_−) − b^k(Υ^k_+) + b^k(Υ^k_−)] ((ΔW^k)²/3 − h) ΔW^k`,
//! using `b^k(Υ^j_±) = b^k(X^k + h a^k/m)` for `j ≠ k`.
//!
//! # Orders
//! Additive: strong 1.5, weak 2 (strong 2 on linear drift). Diagonal: strong 1.5, weak 2
//! expected. ODE: 2.
//!
//! # Cost
//! Additive: `2m + 1` drift evaluations, or `2G + 3` grouped. Diagonal: `2m + 1` drift
//! evaluations plus `6m` scalar diffusion evaluations.
//!
//! # Requirements
//! Additive or diagonal noise; uses `ΔZ`.
//!
//! # Stability
//! Deterministic part RK2, `(−2, 0)`. OU ratio `8(x²+3x+3)/(3(x+2)(x²+2x+4))`. Diagonal MS:
//! `E R² = (1+x+x²/2)² + y²(1+x)² + y⁴/2 + y⁴(x+y)²/6` with `y = μ√h` signed (the region
//! depends on sign μ).
//!
//! # Reference
//! Kloeden & Platen (1992) §11.2 (11.2.1, 11.2.19).

use super::{Scheme, SchemeMeta, Stability, StepClass};
use crate::sde::{AdditiveNoise, DiagonalNoise, Diffusion, NoiseKind, Sde};

/// Metadata.
pub static META: SchemeMeta = SchemeMeta {
    name: "platen15",
    title: "Platen explicit strong order 1.5",
    strong_additive: Some(1.5),
    strong_additive_linear: Some(2.0),
    strong_diagonal: Some(1.5),
    strong_general: None,
    weak_additive: Some(2.0),
    weak_diagonal: Some(2.0),
    weak_general: None,
    ode_order: 2.0,
    drift_evals: "2m+1 (additive, naive; diagonal), 2G+3 (additive, grouped)",
    needs_dz: true,
    embedded_estimate: true,
    noise: &[NoiseKind::None, NoiseKind::Additive, NoiseKind::Diagonal],
    reference: "Kloeden & Platen (1992) §11.2",
    param: None,
    stability: Stability {
        class: |_| StepClass::RungeKutta(2),
        factor: Some(|_, x| super::rk_polynomial(2, x)),
        // The ΔZ of the J_a b term cancels against that of L⁰b I_(0,1) on this equation (both
        // λμX): the noise coefficient is y(1+x) and R depends on ΔW only.
        ms_second_moment: Some(|_, x, y| {
            let y2 = y * y;
            let y4 = y2 * y2;
            (1.0 + x + 0.5 * x * x).powi(2) + y2 * (1.0 + x).powi(2) + 0.5 * y4 + y4 * (x + y).powi(2) / 6.0
        }),
        ou_ratio: Some(ou_ratio),
    },
};

/// `V_h/V` on OU: `8(x²+3x+3)/(3(x+2)(x²+2x+4))` (also SRA1's: the two agree on linear
/// problems).
pub fn ou_ratio(_theta: f64, x: f64) -> f64 {
    8.0 * (x * x + 3.0 * x + 3.0) / (3.0 * (x + 2.0) * (x * x + 2.0 * x + 4.0))
}


/// Platen 1.5 for additive noise (naive or grouped form, chosen from the model's structure).
#[derive(Debug, Clone)]
pub struct PlatenAdditive {
    a0: Vec<f64>,
    ap: Vec<f64>,
    am: Vec<f64>,
    y: Vec<f64>,
    beta: Vec<f64>,
    est: Vec<f64>,
    /// Grouped columns; `None` = naive form (one column per group, shared ΔZ evaluations).
    groups: Option<Vec<Vec<usize>>>,
    evals: usize,
}

impl PlatenAdditive {
    /// Cache for `model`.
    pub fn new<M>(model: &M) -> Self
    where
        M: Sde,
        M::Diffusion: AdditiveNoise,
    {
        let d = model.dim();
        let m = model.diffusion().noise_dim();
        let groups = model
            .noise_groups()
            .filter(|g| g.groups.len() < m)
            .map(|g| g.groups.clone());
        let evals = match &groups {
            Some(g) => 2 * g.len() + 3,
            None => 2 * m.max(1) + 1,
        };
        PlatenAdditive {
            a0: vec![0.0; d],
            ap: vec![0.0; d],
            am: vec![0.0; d],
            y: vec![0.0; d],
            beta: vec![0.0; d],
            est: vec![0.0; d],
            groups,
            evals,
        }
    }

    /// Accumulate `(h/4)[a(Υ_+) − 2a + a(Υ_−)]` for `Υ_± = x + a h/g ± √h β` (β in
    /// `self.beta`) at `t + h/g`, and, if `dz_weight` is given, the naive ΔZ term
    /// `[a(Υ_+) − a(Υ_−)] dz_weight/(2√h)`, into `est`.
    fn pair<M: Sde>(&mut self, model: &M, t: f64, h: f64, g: f64, x: &[f64], dz_weight: Option<f64>) {
        let sh = h.sqrt();
        for i in 0..x.len() {
            self.y[i] = x[i] + self.a0[i] * h / g + sh * self.beta[i];
        }
        model.drift(t + h / g, &self.y, &mut self.ap);
        for i in 0..x.len() {
            self.y[i] = x[i] + self.a0[i] * h / g - sh * self.beta[i];
        }
        model.drift(t + h / g, &self.y, &mut self.am);
        for i in 0..x.len() {
            self.est[i] += 0.25 * h * (self.ap[i] - 2.0 * self.a0[i] + self.am[i]);
        }
        if let Some(w) = dz_weight {
            let c = w / (2.0 * sh);
            for i in 0..x.len() {
                self.est[i] += c * (self.ap[i] - self.am[i]);
            }
        }
    }
}

impl<M> Scheme<M> for PlatenAdditive
where
    M: Sde,
    M::Diffusion: AdditiveNoise,
{
    fn meta(&self) -> &'static SchemeMeta {
        &META
    }
    fn drift_evals_per_step(&self) -> usize {
        self.evals
    }
    fn step(&mut self, model: &M, t: f64, h: f64, x: &mut [f64], dw: &[f64], dz: &[f64]) {
        let b = model.diffusion();
        let m = b.noise_dim();
        model.drift(t, x, &mut self.a0);
        self.est.fill(0.0);
        let groups = self.groups.take();
        match &groups {
            None if m == 0 => {
                self.beta.fill(0.0);
                self.pair(model, t, h, 1.0, x, None);
            }
            None => {
                for j in 0..m {
                    self.beta.fill(0.0);
                    b.add_column(t, j, 1.0, &mut self.beta);
                    self.pair(model, t, h, m as f64, x, Some(dz[j]));
                }
            }
            Some(gs) => {
                // ΔZ term: central difference along w = BΔZ.
                self.beta.fill(0.0);
                b.apply(t, x, dz, &mut self.beta);
                for i in 0..x.len() {
                    self.y[i] = x[i] + self.beta[i] / h;
                }
                model.drift(t, &self.y, &mut self.ap);
                for i in 0..x.len() {
                    self.y[i] = x[i] - self.beta[i] / h;
                }
                model.drift(t, &self.y, &mut self.am);
                for i in 0..x.len() {
                    self.est[i] += 0.5 * h * (self.ap[i] - self.am[i]);
                }
                let ng = gs.len() as f64;
                for g in gs {
                    self.beta.fill(0.0);
                    for &j in g {
                        b.add_column(t, j, 1.0, &mut self.beta);
                    }
                    self.pair(model, t, h, ng, x, None);
                }
            }
        }
        self.groups = groups;
        if b.time_dependent() {
            // L⁰b I_(0,j) = ∂_t b^j (hΔW^j − ΔZ^j) by the difference of B over the step:
            // [B(t+h) − B(t)](ΔW − ΔZ/h), error O(h²)·O(h^{1/2}) per step (methods.md §1.5).
            b.add_scaled(t + h, dw, 1.0, &mut self.est);
            b.add_scaled(t + h, dz, -1.0 / h, &mut self.est);
            b.add_scaled(t, dw, -1.0, &mut self.est);
            b.add_scaled(t, dz, 1.0 / h, &mut self.est);
        }
        for i in 0..x.len() {
            x[i] += self.a0[i] * h + self.est[i];
        }
        // Additive noise does not read the state, so BΔW goes straight into x.
        b.add_scaled(t, dw, 1.0, x);
    }
    fn error_estimate(&self) -> Option<&[f64]> {
        Some(&self.est)
    }
}

/// Platen 1.5 for diagonal noise.
///
/// Embedded estimate: the difference to the derivative-free Milstein companion
/// `X̂^k = X^k + a^k h + b^k ΔW^k + (1/(4√h))[b^k(Υ^k_+) − b^k(Υ^k_−)]((ΔW^k)² − h)` built from
/// the same stages, i.e. the `ΔZ`, `h²`, `I_(0,k)` and `I_(k,k,k)` terms. Against EM the
/// difference would be dominated by the Milstein term `O(h)`, which is the error of neither
/// solution; against Milstein it is `O(h^{3/2})`, the local error of the order-1 companion,
/// as E1 asks (methods.md §2.1; with constant `b` it reduces to the additive E1 estimate).
#[derive(Debug, Clone)]
pub struct PlatenDiagonal {
    a0: Vec<f64>,
    ap: Vec<f64>,
    am: Vec<f64>,
    y: Vec<f64>,
    acc: Vec<f64>,
    est: Vec<f64>,
}

impl PlatenDiagonal {
    /// Cache for `model`.
    pub fn new<M: Sde>(model: &M) -> Self {
        let d = model.dim();
        PlatenDiagonal {
            a0: vec![0.0; d],
            ap: vec![0.0; d],
            am: vec![0.0; d],
            y: vec![0.0; d],
            acc: vec![0.0; d],
            est: vec![0.0; d],
        }
    }
}

impl<M> Scheme<M> for PlatenDiagonal
where
    M: Sde,
    M::Diffusion: DiagonalNoise,
{
    fn meta(&self) -> &'static SchemeMeta {
        &META
    }
    fn drift_evals_per_step(&self) -> usize {
        2 * self.a0.len() + 1
    }
    fn step(&mut self, model: &M, t: f64, h: f64, x: &mut [f64], dw: &[f64], dz: &[f64]) {
        let b = model.diffusion();
        let d = x.len();
        let m = d as f64;
        let sh = h.sqrt();
        let ts = t + h / m;
        model.drift(t, x, &mut self.a0);
        self.acc.fill(0.0);
        for j in 0..d {
            let bj = b.b(t, j, x[j]);
            for i in 0..d {
                self.y[i] = x[i] + self.a0[i] * h / m;
            }
            self.y[j] += sh * bj;
            model.drift(ts, &self.y, &mut self.ap);
            self.y[j] -= 2.0 * sh * bj;
            model.drift(ts, &self.y, &mut self.am);
            let c = dz[j] / (2.0 * sh);
            for k in 0..d {
                self.acc[k] += c * (self.ap[k] - self.am[k])
                    + 0.25 * h * (self.ap[k] - 2.0 * self.a0[k] + self.am[k]);
            }
        }
        for k in 0..d {
            let xk = x[k];
            let [bw, t1, t2, t3] = diagonal_noise_terms(b, t, h, m, k, xk, self.a0[k], dw[k], dz[k]);
            x[k] = xk + self.a0[k] * h + bw + self.acc[k] + t1 + t2 + t3;
            self.est[k] = self.acc[k] + t2 + t3;
        }
    }
    fn error_estimate(&self) -> Option<&[f64]> {
        Some(&self.est)
    }
}

/// The noise part of Platen's order-1.5 step for component `k` of a diagonal noise
/// (K&P (11.2.1) in derivative-free form, `m = d` supporting values):
/// `b ΔW + (b₊ − b₋)/(4√h)(ΔW² − h) + [b₊ − 2b + b₋ + 2(m−1)(b̄ − b)]/(2h) (hΔW − ΔZ)
///  + (b₊₊ − b₊₋ − b₊ + b₋)/(4h)(ΔW²/3 − h)ΔW`, with `b̄ = b(x + h a/m)`,
/// `b± = b(x̄ ± √h b)` and `b₊± = b(x̄ + √h b ± √h b₊)` at `t + h/m`.
/// Shared by the explicit scheme and the implicit trapezoidal one (§1.9), whose noise
/// terms are the same. Returned as the four terms, so that callers keep their own order of
/// summation (results stay bit-identical to the former inline code).
#[allow(clippy::too_many_arguments)]
pub(crate) fn diagonal_noise_terms<B: DiagonalNoise>(b: &B, t: f64, h: f64, m: f64, k: usize, xk: f64, ak: f64, w: f64, dz: f64) -> [f64; 4] {
    let sh = h.sqrt();
    let ts = t + h / m;
    let b0 = b.b(t, k, xk);
    let xs = xk + h * ak / m;
    let up = xs + sh * b0;
    let dn = xs - sh * b0;
    let bu = b.b(ts, k, up);
    let bd = b.b(ts, k, dn);
    let bs = b.b(ts, k, xs);
    let t1 = (bu - bd) / (4.0 * sh) * (w * w - h);
    let second = (bu - 2.0 * b0 + bd) + 2.0 * (m - 1.0) * (bs - b0);
    let t2 = second / (2.0 * h) * (h * w - dz);
    let bpp = b.b(ts, k, up + sh * bu);
    let bpm = b.b(ts, k, up - sh * bu);
    let t3 = (bpp - bpm - bu + bd) / (4.0 * h) * (w * w / 3.0 - h) * w;
    [b0 * w, t1, t2, t3]
}
