//! Your own SDE from closures: [`FnSde`] and one diffusion type per noise shape.
//!
//! | shape | type | closure | schemes |
//! |---|---|---|---|
//! | additive `B(t)`, `d × m` | [`AdditiveFn`] | `b(t, out)`, `out[i·m + j] = B_ij(t)` | every additive scheme (SRA1/SRA3/Platen read `B` at their stage times) |
//! | scalar noise, one `W` for all `d` components | [`ScalarNoise`] | `b(t, x, out)`, `out[i] = b_i(t, x)` | EM, Milstein, θ-EM, θ-Milstein, SSBE |
//! | diagonal, `m = d`, `b^k(t, x_k)` | [`DiagonalFn`] | `b(t, k, x_k) -> f64` | EM, Milstein, Platen 1.5, the implicit schemes |
//! | general `d × m`, `B(t, x)` | [`GeneralNoise`] | `b(t, x, out)`, `out[i·m + j] = B_ij(t, x)` | EM, θ-EM, SSBE; Milstein and θ-Milstein if declared [`GeneralNoise::commutative`] |
//!
//! A constant `B` is [`crate::sde::ConstantNoise`]. The registry ([`crate::scheme::build`])
//! checks the shape when a scheme is built: a diffusion declared for another state dimension,
//! diagonal noise with `m ≠ d`, a scheme that needs another noise structure, and Milstein on
//! non-commutative `d × m` noise are [`crate::Error::Incompatible`] with a sentence naming both
//! shapes.
//!
//! # The Milstein correction
//! From a derivative you supply (`with_derivative`, `with_jacobian`) or by central finite
//! differences: along a direction `v`, `D b[v] ≈ (b(x + s v) − b(x − s v)) / (2s)` with
//! `s = ε^{1/3} max(‖x‖∞, 1) / ‖v‖∞` (ε the f64 machine epsilon), which balances truncation
//! `O(s²‖v‖³ b''')` against round-off `O(ε‖b‖/s)`: relative accuracy `≈ ε^{2/3} ≈ 4e-11` for
//! well-scaled smooth `b`. The correction is `O(h)` per step, so this error adds about
//! `4e-11 · h` per step — far below the Milstein scheme's own `O(h^{3/2})` local error at any
//! practical step.
//!
//! # Buffers
//! Closures write whole vectors or matrices; the diffusion types assemble them in a per-thread
//! scratch buffer that grows once (no allocation in the step loop after the first step on a
//! thread; a closure that itself runs a solve gets a fresh buffer rather than a panic).
//!
//! # Example
//! ```
//! use jetsde::fnsde::{FnSde, ScalarNoise};
//! use jetsde::scheme::{self, SchemeName};
//! // dX = −X dt + 0.3 (X₁, X₀) dW: one Wiener process drives both components.
//! let model = FnSde::new(
//!     2,
//!     |_t, x: &[f64], out: &mut [f64]| { out[0] = -x[0]; out[1] = -x[1]; },
//!     ScalarNoise::new(2, |_t, x: &[f64], out: &mut [f64]| { out[0] = 0.3 * x[1]; out[1] = 0.3 * x[0]; }),
//! );
//! assert!(scheme::build(&model, SchemeName::Milstein, "mine").is_ok());
//! // SRA needs additive noise: refused with a sentence, not a panic.
//! let e = scheme::build(&model, SchemeName::Sra1, "mine").err().unwrap();
//! assert!(e.to_string().contains("additive"));
//! ```

use std::cell::RefCell;

use crate::sde::{AdditiveNoise, DiagonalNoise, Diffusion, MilsteinCorrection, NoiseKind, NoiseVisitor, Sde};

thread_local! {
    static SCRATCH: RefCell<Vec<f64>> = const { RefCell::new(Vec::new()) };
}

/// Run `f` on a scratch buffer of length `n` (zeroed), the thread's own when it is free.
fn with_scratch<R>(n: usize, f: impl FnOnce(&mut [f64]) -> R) -> R {
    SCRATCH.with(|c| match c.try_borrow_mut() {
        Ok(mut v) => {
            if v.len() < n {
                v.resize(n, 0.0);
            }
            let buf = &mut v[..n];
            buf.fill(0.0);
            f(buf)
        }
        // Re-entered (a closure that runs another solve): a buffer of its own.
        Err(_) => f(&mut vec![0.0; n]),
    })
}

/// The finite-difference step along `v` at `x` (module docs), or `None` for `v = 0`.
fn fd_step(x: &[f64], v: &[f64]) -> Option<f64> {
    let vn = v.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    if vn == 0.0 || !vn.is_finite() {
        return None;
    }
    let xn = x.iter().fold(1.0f64, |a, b| a.max(b.abs()));
    Some(f64::EPSILON.cbrt() * xn / vn)
}

/// A user SDE `dX = a(t, X) dt + (diffusion)`: a state dimension, a drift closure
/// `a(t, x, out)` (overwrite `out`, length `d`) and one of the diffusion types of this module
/// (or any [`Diffusion`]).
///
/// ```
/// use jetsde::fnsde::{AdditiveFn, FnSde};
/// use jetsde::sde::Sde;
/// // dX = −X dt + e^{−t} dW.
/// let m = FnSde::new(1, |_t, x: &[f64], out: &mut [f64]| out[0] = -x[0], AdditiveFn::new(1, 1, |t, b: &mut [f64]| b[0] = (-t).exp()));
/// let mut a = [0.0];
/// m.drift(0.0, &[2.0], &mut a);
/// assert_eq!(a[0], -2.0);
/// ```
pub struct FnSde<A, D> {
    dim: usize,
    drift: A,
    diffusion: D,
}

impl<A, D> FnSde<A, D>
where
    A: Fn(f64, &[f64], &mut [f64]) + Sync,
    D: Diffusion,
{
    /// The model of dimension `dim` with drift `drift` and diffusion `diffusion`.
    pub fn new(dim: usize, drift: A, diffusion: D) -> Self {
        FnSde { dim, drift, diffusion }
    }
}

impl<A, D> Sde for FnSde<A, D>
where
    A: Fn(f64, &[f64], &mut [f64]) + Sync,
    D: Diffusion,
{
    type Diffusion = D;
    fn dim(&self) -> usize {
        self.dim
    }
    fn drift(&self, t: f64, x: &[f64], out: &mut [f64]) {
        (self.drift)(t, x, out)
    }
    fn diffusion(&self) -> &D {
        &self.diffusion
    }
}

/// Time-dependent additive noise `B(t)`, `d × m`: the closure writes `B(t)` row-major,
/// `out[i·m + j] = B_ij(t)` (every entry; the buffer arrives zeroed).
///
/// ```
/// use jetsde::fnsde::AdditiveFn;
/// use jetsde::sde::{AdditiveNoise, Diffusion};
/// let b = AdditiveFn::new(2, 1, |t, out: &mut [f64]| { out[0] = 1.0 + t; out[1] = 2.0; });
/// let mut x = [0.0, 0.0];
/// b.add_scaled(1.0, &[0.5], 1.0, &mut x); // x += B(1) · 0.5
/// assert_eq!(x, [1.0, 1.0]);
/// assert!(b.time_dependent() && b.noise_dim() == 1);
/// ```
pub struct AdditiveFn<F> {
    d: usize,
    m: usize,
    b: F,
}

impl<F: Fn(f64, &mut [f64]) + Sync> AdditiveFn<F> {
    /// `d × m` noise `B(t)` given by `b(t, out)`.
    pub fn new(d: usize, m: usize, b: F) -> Self {
        AdditiveFn { d, m, b }
    }
}

impl<F: Fn(f64, &mut [f64]) + Sync> Diffusion for AdditiveFn<F> {
    fn kind(&self) -> NoiseKind {
        if self.m == 0 { NoiseKind::None } else { NoiseKind::Additive }
    }
    fn noise_dim(&self) -> usize {
        self.m
    }
    fn declared_dim(&self) -> Option<usize> {
        Some(self.d)
    }
    fn apply(&self, t: f64, _x: &[f64], dw: &[f64], out: &mut [f64]) {
        self.add_scaled(t, dw, 1.0, out);
    }
    fn accept<M: Sde<Diffusion = Self>, V: NoiseVisitor<M>>(model: &M, visitor: V) -> V::Output {
        visitor.additive(model)
    }
}

impl<F: Fn(f64, &mut [f64]) + Sync> AdditiveNoise for AdditiveFn<F> {
    fn add_column(&self, t: f64, j: usize, scale: f64, out: &mut [f64]) {
        let (d, m) = (self.d, self.m);
        with_scratch(d * m, |bm| {
            (self.b)(t, bm);
            for i in 0..d {
                out[i] += scale * bm[i * m + j];
            }
        })
    }
    fn add_scaled(&self, t: f64, w: &[f64], scale: f64, out: &mut [f64]) {
        let (d, m) = (self.d, self.m);
        with_scratch(d * m, |bm| {
            (self.b)(t, bm);
            for i in 0..d {
                let row = &bm[i * m..(i + 1) * m];
                out[i] += scale * row.iter().zip(w).map(|(b, w)| b * w).sum::<f64>();
            }
        })
    }
    fn time_dependent(&self) -> bool {
        true
    }
}

impl<F: Fn(f64, &mut [f64]) + Sync> MilsteinCorrection for AdditiveFn<F> {
    /// Additive noise: `L^j b = 0`, no correction.
    fn add_milstein(&self, _t: f64, _x: &[f64], _dw: &[f64], _h: f64, _out: &mut [f64]) {}
}

/// A derivative closure as the diffusion types store it.
type Derivative<S> = Option<Box<S>>;

/// Scalar noise on a vector state: one Wiener process drives every component through
/// `b(t, x) ∈ ℝ^d` (`d × 1` general noise). The closure writes `out[i] = b_i(t, x)`.
///
/// The Milstein correction `½ (J_b b)((ΔW)² − h)` uses the Jacobian from
/// [`ScalarNoise::with_jacobian`], or a central difference along `b` (module docs).
///
/// ```
/// use jetsde::fnsde::ScalarNoise;
/// use jetsde::sde::{Diffusion, MilsteinCorrection};
/// // b(x) = (x₀, x₀): J_b b = (x₀, x₀); correction ½ x₀ (ΔW² − h) in both components.
/// let b = ScalarNoise::new(2, |_t, x: &[f64], out: &mut [f64]| { out[0] = x[0]; out[1] = x[0]; });
/// let mut c = [0.0, 0.0];
/// b.add_milstein(0.0, &[2.0, 5.0], &[1.0], 0.5, &mut c);
/// assert!((c[0] - 0.5).abs() < 1e-9 && (c[1] - 0.5).abs() < 1e-9, "{c:?}");
/// ```
pub struct ScalarNoise<F> {
    d: usize,
    b: F,
    jac: Derivative<dyn Fn(f64, &[f64], &mut [f64]) + Send + Sync>,
}

impl<F: Fn(f64, &[f64], &mut [f64]) + Sync> ScalarNoise<F> {
    /// Scalar noise `b(t, x, out)` on a state of dimension `d`.
    pub fn new(d: usize, b: F) -> Self {
        ScalarNoise { d, b, jac: None }
    }

    /// Supply the Jacobian `J_b(t, x)`, written row-major `d × d` (`out[i·d + l] = ∂b_i/∂x_l`),
    /// for the Milstein correction instead of the finite difference.
    pub fn with_jacobian(mut self, jac: impl Fn(f64, &[f64], &mut [f64]) + Send + Sync + 'static) -> Self {
        self.jac = Some(Box::new(jac));
        self
    }
}

impl<F: Fn(f64, &[f64], &mut [f64]) + Sync> Diffusion for ScalarNoise<F> {
    fn kind(&self) -> NoiseKind {
        NoiseKind::General
    }
    fn noise_dim(&self) -> usize {
        1
    }
    fn declared_dim(&self) -> Option<usize> {
        Some(self.d)
    }
    fn apply(&self, t: f64, x: &[f64], dw: &[f64], out: &mut [f64]) {
        with_scratch(self.d, |b| {
            (self.b)(t, x, b);
            for (o, bi) in out.iter_mut().zip(b.iter()) {
                *o += bi * dw[0];
            }
        })
    }
    fn accept<M: Sde<Diffusion = Self>, V: NoiseVisitor<M>>(model: &M, visitor: V) -> V::Output {
        // One Wiener process: the double integral is ((ΔW)² − h)/2, no Lévy area.
        visitor.general(model, true)
    }
}

impl<F: Fn(f64, &[f64], &mut [f64]) + Sync> MilsteinCorrection for ScalarNoise<F> {
    /// `out += ½ (J_b b)(t, x) ((ΔW)² − h)`.
    fn add_milstein(&self, t: f64, x: &[f64], dw: &[f64], h: f64, out: &mut [f64]) {
        let d = self.d;
        let c = 0.5 * (dw[0] * dw[0] - h);
        with_scratch(3 * d + d * d, |buf| {
            let (b, rest) = buf.split_at_mut(d);
            let (y, rest) = rest.split_at_mut(d);
            let (bp, jm) = rest.split_at_mut(d);
            (self.b)(t, x, b);
            match &self.jac {
                Some(jac) => {
                    jac(t, x, jm);
                    for i in 0..d {
                        let s: f64 = (0..d).map(|l| jm[i * d + l] * b[l]).sum();
                        out[i] += c * s;
                    }
                }
                None => {
                    let Some(s) = fd_step(x, b) else { return };
                    for i in 0..d {
                        y[i] = x[i] + s * b[i];
                    }
                    (self.b)(t, y, bp);
                    for i in 0..d {
                        y[i] = x[i] - s * b[i];
                    }
                    // b(x − s b) into the Jacobian's space (unused on this branch).
                    let bm = &mut jm[..d];
                    bm.fill(0.0);
                    (self.b)(t, y, bm);
                    for i in 0..d {
                        out[i] += c * (bp[i] - bm[i]) / (2.0 * s);
                    }
                }
            }
        })
    }
}

/// Diagonal noise: `m = d`, component `k` driven by `W_k` alone through `b^k(t, x_k)`.
///
/// The Milstein correction `½ b^k ∂_k b^k ((ΔW^k)² − h)` uses the derivative from
/// [`DiagonalFn::with_derivative`], or the central difference with step
/// `ε^{1/3} max(|x_k|, 1)` (relative accuracy `≈ 4e-11`, module docs).
///
/// ```
/// use jetsde::fnsde::DiagonalFn;
/// use jetsde::sde::DiagonalNoise;
/// let b = DiagonalFn::new(2, |_t, _k, xk| 0.5 * xk * xk);
/// assert!((b.db(0.0, 1, 3.0) - 3.0).abs() < 1e-8); // ∂(x²/2)/∂x = x, by the difference
/// let b = b.with_derivative(|_t, _k, xk| xk);
/// assert_eq!(b.db(0.0, 1, 3.0), 3.0);
/// ```
pub struct DiagonalFn<B> {
    d: usize,
    b: B,
    db: Derivative<dyn Fn(f64, usize, f64) -> f64 + Send + Sync>,
}

impl<B: Fn(f64, usize, f64) -> f64 + Sync> DiagonalFn<B> {
    /// Diagonal noise on `d` components, `b(t, k, x_k)`.
    pub fn new(d: usize, b: B) -> Self {
        DiagonalFn { d, b, db: None }
    }

    /// Supply `∂b^k/∂x_k (t, x_k)` instead of the finite difference.
    pub fn with_derivative(mut self, db: impl Fn(f64, usize, f64) -> f64 + Send + Sync + 'static) -> Self {
        self.db = Some(Box::new(db));
        self
    }
}

impl<B: Fn(f64, usize, f64) -> f64 + Sync> Diffusion for DiagonalFn<B> {
    fn kind(&self) -> NoiseKind {
        NoiseKind::Diagonal
    }
    fn noise_dim(&self) -> usize {
        self.d
    }
    fn apply(&self, t: f64, x: &[f64], dw: &[f64], out: &mut [f64]) {
        for k in 0..self.d {
            out[k] += (self.b)(t, k, x[k]) * dw[k];
        }
    }
    fn accept<M: Sde<Diffusion = Self>, V: NoiseVisitor<M>>(model: &M, visitor: V) -> V::Output {
        visitor.diagonal(model)
    }
}

impl<B: Fn(f64, usize, f64) -> f64 + Sync> DiagonalNoise for DiagonalFn<B> {
    fn b(&self, t: f64, k: usize, xk: f64) -> f64 {
        (self.b)(t, k, xk)
    }
    fn db(&self, t: f64, k: usize, xk: f64) -> f64 {
        match &self.db {
            Some(db) => db(t, k, xk),
            None => {
                let s = f64::EPSILON.cbrt() * xk.abs().max(1.0);
                // Exactly representable steps, so the quotient divides by the true spacing.
                let (xp, xm) = (xk + s, xk - s);
                ((self.b)(t, k, xp) - (self.b)(t, k, xm)) / (xp - xm)
            }
        }
    }
}

impl<B: Fn(f64, usize, f64) -> f64 + Sync> MilsteinCorrection for DiagonalFn<B> {
    /// `out_k += ½ b^k ∂_k b^k ((ΔW^k)² − h)`.
    fn add_milstein(&self, t: f64, x: &[f64], dw: &[f64], h: f64, out: &mut [f64]) {
        for k in 0..self.d {
            out[k] += 0.5 * self.b(t, k, x[k]) * self.db(t, k, x[k]) * (dw[k] * dw[k] - h);
        }
    }
}

/// General noise `B(t, x)`, `d × m`: the closure writes `B(t, x)` row-major,
/// `out[i·m + j] = B_ij(t, x)` (the buffer arrives zeroed, so zero entries may be skipped).
///
/// Euler–Maruyama, θ-EM and SSBE need nothing more. The Milstein schemes need the noise to be
/// commutative, `L^{j1} b^{j2} = L^{j2} b^{j1}` (e.g. `m = 1`, or each column a function of its
/// own components), stated by [`GeneralNoise::commutative`]; then the correction is
/// `½ Σ_{j2} D b^{j2}[BΔW] ΔW^{j2} − ½ h Σ_j D b^j[b^j]` by central differences (module docs),
/// `2m + 3` evaluations of `B`. Without the statement (and `m > 1`) they are refused: the
/// non-commutative correction needs Lévy areas.
///
/// ```
/// use jetsde::fnsde::{FnSde, GeneralNoise};
/// use jetsde::scheme::{self, SchemeName};
/// let noise = |_t, x: &[f64], out: &mut [f64]| { out[0] = x[1]; out[1] = 0.1; out[2] = 0.2; out[3] = x[0]; };
/// let model = FnSde::new(2, |_t, x: &[f64], out: &mut [f64]| { out[0] = -x[0]; out[1] = -x[1]; }, GeneralNoise::new(2, 2, noise));
/// assert!(scheme::build(&model, SchemeName::Em, "2x2").is_ok());
/// assert!(scheme::build(&model, SchemeName::Milstein, "2x2").is_err()); // not commutative
/// ```
pub struct GeneralNoise<F> {
    d: usize,
    m: usize,
    b: F,
    commutative: bool,
}

impl<F: Fn(f64, &[f64], &mut [f64]) + Sync> GeneralNoise<F> {
    /// `d × m` noise `B(t, x)` given by `b(t, x, out)`.
    pub fn new(d: usize, m: usize, b: F) -> Self {
        GeneralNoise { d, m, b, commutative: false }
    }

    /// State that the noise is commutative (`L^{j1} b^{j2} = L^{j2} b^{j1}` for all `j1, j2`),
    /// which admits the Milstein schemes. Not checked: a wrong statement gives a Milstein step
    /// of strong order ½.
    pub fn commutative(mut self) -> Self {
        self.commutative = true;
        self
    }
}

impl<F: Fn(f64, &[f64], &mut [f64]) + Sync> Diffusion for GeneralNoise<F> {
    fn kind(&self) -> NoiseKind {
        NoiseKind::General
    }
    fn noise_dim(&self) -> usize {
        self.m
    }
    fn declared_dim(&self) -> Option<usize> {
        Some(self.d)
    }
    fn apply(&self, t: f64, x: &[f64], dw: &[f64], out: &mut [f64]) {
        let (d, m) = (self.d, self.m);
        with_scratch(d * m, |bm| {
            (self.b)(t, x, bm);
            for i in 0..d {
                out[i] += bm[i * m..(i + 1) * m].iter().zip(dw).map(|(b, w)| b * w).sum::<f64>();
            }
        })
    }
    fn accept<M: Sde<Diffusion = Self>, V: NoiseVisitor<M>>(model: &M, visitor: V) -> V::Output {
        let b = model.diffusion();
        visitor.general(model, b.commutative || b.m == 1)
    }
}

impl<F: Fn(f64, &[f64], &mut [f64]) + Sync> MilsteinCorrection for GeneralNoise<F> {
    /// Commutative noise: `out += ½ Σ_{j2} D b^{j2}[BΔW] ΔW^{j2} − ½ h Σ_j D b^j[b^j]`.
    fn add_milstein(&self, t: f64, x: &[f64], dw: &[f64], h: f64, out: &mut [f64]) {
        let (d, m) = (self.d, self.m);
        with_scratch(3 * d * m + 3 * d, |buf| {
            let (b0, rest) = buf.split_at_mut(d * m);
            let (bp, rest) = rest.split_at_mut(d * m);
            let (bn, rest) = rest.split_at_mut(d * m);
            let (v, rest) = rest.split_at_mut(d);
            let (y, acc) = rest.split_at_mut(d);
            (self.b)(t, x, b0);
            // B(y)·w for the matrix in `bm`, component i.
            let bw = |bm: &[f64], i: usize, w: &[f64]| -> f64 { bm[i * m..(i + 1) * m].iter().zip(w).map(|(b, w)| b * w).sum() };
            // Directional derivative of `B(·) w` along `dir` at x, into `acc` (scaled by `c`).
            let along = |dir: &[f64], w: Option<usize>, c: f64, bp: &mut [f64], bn: &mut [f64], y: &mut [f64], acc: &mut [f64]| {
                let Some(s) = fd_step(x, dir) else { return };
                for i in 0..d {
                    y[i] = x[i] + s * dir[i];
                }
                bp.fill(0.0);
                (self.b)(t, y, bp);
                for i in 0..d {
                    y[i] = x[i] - s * dir[i];
                }
                bn.fill(0.0);
                (self.b)(t, y, bn);
                for i in 0..d {
                    let diff = match w {
                        None => bw(bp, i, dw) - bw(bn, i, dw),
                        Some(j) => bp[i * m + j] - bn[i * m + j],
                    };
                    acc[i] += c * diff / (2.0 * s);
                }
            };
            for i in 0..d {
                v[i] = bw(b0, i, dw);
            }
            along(v, None, 0.5, bp, bn, y, acc);
            for j in 0..m {
                for i in 0..d {
                    v[i] = b0[i * m + j];
                }
                along(v, Some(j), -0.5 * h, bp, bn, y, acc);
            }
            for i in 0..d {
                out[i] += acc[i];
            }
        })
    }
}
