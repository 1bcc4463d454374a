//! Implicit strong order-1.5 scheme with trapezoidal drift (Kloeden & Platen §12.3,
//! derivative-free; methods.md §1.9), for additive and diagonal noise.
//!
//! # Update
//! `X_{n+1} = X_n + (h/2)[a(t_{n+1}, X_{n+1}) + a(t_n, X_n)] + BΔW + J_a B (ΔZ − ½hΔW)
//!  (+ the three b-difference lines of Platen 1.5 for diagonal noise)`.
//!
//! The `J_a B(ΔZ − ½hΔW)` term (K&P write it per column as
//! `(1/(2√h)) [a(Υ^j_+) − a(Υ^j_−)](ΔZ^j − ½hΔW^j)`) is computed as **one** central difference
//! along `w = Σ_j b^j(X_n)(ΔZ^j − ½hΔW^j)`: `(h/2)[a(X_n + w/h) − a(X_n − w/h)] = J_a w + O(h^{5/2})`
//! (`w/h = O(h^{1/2})`), exact for linear drift, two drift evaluations whatever `m`. Note
//! `ΔZ − ½hΔW = hH` with the Lévy area `H ~ N(0, h/12)`, independent of `ΔW`.
//!
//! Diagonal noise adds, per component `k` (as Platen 1.5, methods.md §1.4.3, with
//! `Υ^k_± = X^k + h a^k/m ± √h b^k`, `Φ^k_± = Υ^k_+ ± √h b^k(Υ^k_+)`):
//! `(1/(4√h))[b^k(Υ^k_+) − b^k(Υ^k_−)]((ΔW^k)² − h)
//!  + (1/(2h))Σ_j[b^k(Υ^j_+) − 2b^k + b^k(Υ^j_−)](hΔW^k − ΔZ^k)
//!  + (1/(4h))[b^k(Φ^k_+) − b^k(Φ^k_−) − b^k(Υ^k_+) + b^k(Υ^k_−)]((ΔW^k)²/3 − h)ΔW^k`.
//!
//! The stage equation `Y = c + (h/2) a(t_{n+1}, Y)` is solved by Newton
//! ([`super::newton`]) from the predictor `Y₀ = c`.
//!
//! # Orders
//! Strong 1.5, weak 2 (additive and diagonal); strong 2 on linear drift with additive noise
//! (the leading error term needs `a'' ≠ 0`); order 2 on ODEs (the trapezoidal rule).
//!
//! # Cost
//! `3` drift evaluations (`1` with no Wiener components) plus one per Newton iteration (two
//! on a linear drift; `+ d` each without an analytic Jacobian); diagonal noise also `6d`
//! scalar diffusion evaluations.
//!
//! # Stability (`x = λh`, `y = μ√h`, signed)
//! Drift: `R = (1 + x/2)/(1 − x/2)`, A-stable, not L-stable (`R → −1`).
//! MS on `dX = λX dt + μX dW`: `E R² = [(1+x/2)²(1+y²) + y⁴/2 + y⁴(x+y)²/6] / (1 − x/2)²`
//! (the `ΔZ` of the `J_a b` term cancels against that of the `L⁰b I_(0,1)` line, leaving the
//! noise `yΔW(1 + x/2)`); not MS-stable for large `|x|` when `y ≠ 0`.
//! OU: `V_h/V = 1 + x²/12` — the `λσhH` term passes with gain → 2 while `R → −1`.
//!
//! # Reference
//! Kloeden & Platen (1992) §12.3.

use super::implicit::{Failed, nominal_evals};
use super::newton::{Newton, NewtonOptions};
use super::{Scheme, SchemeMeta, Stability, StepClass};
use crate::error::Error;
use crate::sde::{AdditiveNoise, DiagonalNoise, Diffusion, NoiseKind, Sde};

/// Metadata.
pub static META: SchemeMeta = SchemeMeta {
    name: "trapezoidal15",
    title: "Implicit trapezoidal strong order 1.5",
    strong_additive: Some(1.5),
    strong_additive_linear: Some(2.0),
    strong_diagonal: Some(1.5),
    strong_general: None,
    weak_additive: Some(2.0),
    weak_diagonal: Some(2.0),
    weak_general: None,
    ode_order: 2.0,
    drift_evals: "3 + Newton iterations (1 + … without noise); + d per iteration without an analytic Jacobian",
    needs_dz: true,
    embedded_estimate: false,
    noise: &[NoiseKind::None, NoiseKind::Additive, NoiseKind::Diagonal],
    reference: "Kloeden & Platen (1992) §12.3",
    param: None,
    stability: Stability {
        class: |_| StepClass::DriftImplicit(0.5),
        factor: Some(|_, x| (1.0 + 0.5 * x) / (1.0 - 0.5 * x)),
        // Noise coefficient y(1+x/2)/(1−x/2): the ΔZ terms cancel as in Platen 1.5.
        ms_second_moment: Some(|_, x, y| {
            let y2 = y * y;
            let y4 = y2 * y2;
            ((1.0 + 0.5 * x).powi(2) * (1.0 + y2) + 0.5 * y4 + y4 * (x + y).powi(2) / 6.0) / (1.0 - 0.5 * x).powi(2)
        }),
        ou_ratio: Some(|_, x| 1.0 + x * x / 12.0),
    },
};

/// Shared buffers of both noise forms.
#[derive(Debug)]
struct Core {
    a0: Vec<f64>,
    ap: Vec<f64>,
    am: Vec<f64>,
    w: Vec<f64>,
    xs: Vec<f64>,
    c: Vec<f64>,
    y: Vec<f64>,
    newton: Newton,
    evals: usize,
    failed: Option<Failed>,
}

impl Core {
    fn new<M: Sde>(model: &M) -> Self {
        let d = model.dim();
        let m = model.diffusion().noise_dim();
        Core {
            a0: vec![0.0; d],
            ap: vec![0.0; d],
            am: vec![0.0; d],
            w: vec![0.0; d],
            xs: vec![0.0; d],
            c: vec![0.0; d],
            y: vec![0.0; d],
            newton: Newton::new(d, NewtonOptions::default()),
            evals: nominal_evals(model, if m > 0 { 3 } else { 1 }),
            failed: None,
        }
    }

    /// `c += (h/2)[a(t, x + w/h) − a(t, x − w/h)]` with `w` in `self.w`.
    fn central<M: Sde>(&mut self, model: &M, t: f64, h: f64, x: &[f64]) {
        for i in 0..x.len() {
            self.xs[i] = x[i] + self.w[i] / h;
        }
        model.drift(t, &self.xs, &mut self.ap);
        for i in 0..x.len() {
            self.xs[i] = x[i] - self.w[i] / h;
        }
        model.drift(t, &self.xs, &mut self.am);
        self.evals += 2;
        for i in 0..x.len() {
            self.c[i] += 0.5 * h * (self.ap[i] - self.am[i]);
        }
    }

    fn implicit<M: Sde>(&mut self, model: &M, t: f64, h: f64, x: &mut [f64]) {
        self.y.copy_from_slice(&self.c);
        let res = self.newton.solve(model, t + h, 0.5 * h, &self.c, &mut self.y);
        self.evals += self.newton.evals;
        match res {
            Ok(()) => x.copy_from_slice(&self.y),
            Err(why) => self.failed = Some(Failed { t, h, why }),
        }
    }
}

/// Trapezoidal 1.5 for additive noise (and ODEs).
#[derive(Debug)]
pub struct TrapezoidalAdditive(Core);

impl TrapezoidalAdditive {
    /// Cache for `model`.
    pub fn new<M: Sde>(model: &M) -> Self {
        TrapezoidalAdditive(Core::new(model))
    }
}

impl<M> Scheme<M> for TrapezoidalAdditive
where
    M: Sde,
    M::Diffusion: AdditiveNoise,
{
    fn meta(&self) -> &'static SchemeMeta {
        &META
    }
    fn drift_evals_per_step(&self) -> usize {
        self.0.evals
    }
    fn step(&mut self, model: &M, t: f64, h: f64, x: &mut [f64], dw: &[f64], dz: &[f64]) {
        let s = &mut self.0;
        let b = model.diffusion();
        model.drift(t, x, &mut s.a0);
        s.evals = 1;
        for i in 0..x.len() {
            s.c[i] = x[i] + 0.5 * h * s.a0[i];
        }
        b.add_scaled(t, dw, 1.0, &mut s.c);
        if b.time_dependent() {
            // L⁰b I_(0,j) = ∂_t b^j (hΔW^j − ΔZ^j), by the difference of B over the step
            // (as in Platen 1.5), explicit: it does not depend on the state.
            b.add_scaled(t + h, dw, 1.0, &mut s.c);
            b.add_scaled(t + h, dz, -1.0 / h, &mut s.c);
            b.add_scaled(t, dw, -1.0, &mut s.c);
            b.add_scaled(t, dz, 1.0 / h, &mut s.c);
        }
        if b.noise_dim() > 0 {
            // w = B(ΔZ − ½hΔW), column by column (no buffer of length m needed).
            s.w.fill(0.0);
            for j in 0..dw.len() {
                b.add_column(t, j, dz[j] - 0.5 * h * dw[j], &mut s.w);
            }
            s.central(model, t, h, x);
        }
        s.implicit(model, t, h, x);
    }
    fn take_failure(&mut self) -> Option<Error> {
        self.0.failed.take().map(|f| f.into_error("trapezoidal15"))
    }
}

/// Trapezoidal 1.5 for diagonal noise.
#[derive(Debug)]
pub struct TrapezoidalDiagonal(Core);

impl TrapezoidalDiagonal {
    /// Cache for `model`.
    pub fn new<M: Sde>(model: &M) -> Self {
        TrapezoidalDiagonal(Core::new(model))
    }
}

impl<M> Scheme<M> for TrapezoidalDiagonal
where
    M: Sde,
    M::Diffusion: DiagonalNoise,
{
    fn meta(&self) -> &'static SchemeMeta {
        &META
    }
    fn drift_evals_per_step(&self) -> usize {
        self.0.evals
    }
    fn step(&mut self, model: &M, t: f64, h: f64, x: &mut [f64], dw: &[f64], dz: &[f64]) {
        let s = &mut self.0;
        let b = model.diffusion();
        let d = x.len();
        let m = d as f64;
        model.drift(t, x, &mut s.a0);
        s.evals = 1;
        for k in 0..d {
            s.w[k] = b.b(t, k, x[k]) * (dz[k] - 0.5 * h * dw[k]);
            s.c[k] = x[k] + 0.5 * h * s.a0[k];
        }
        s.central(model, t, h, x);
        // The b-difference lines, exactly as in Platen 1.5 (diagonal form).
        for k in 0..d {
            let [bw, t1, t2, t3] = super::platen15::diagonal_noise_terms(b, t, h, m, k, x[k], s.a0[k], dw[k], dz[k]);
            s.c[k] += bw + t1 + t2 + t3;
        }
        s.implicit(model, t, h, x);
    }
    fn take_failure(&mut self) -> Option<Error> {
        self.0.failed.take().map(|f| f.into_error("trapezoidal15"))
    }
}
