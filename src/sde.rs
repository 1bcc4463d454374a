//! The model role: an Itô SDE `dX = a(t, X) dt + Σ_j b^j(t, X) dW^j`.
//!
//! A model states its noise structure through the *type* of its diffusion
//! ([`Sde::Diffusion`]). Schemes state what they need as trait bounds on that type
//! ([`AdditiveNoise`], [`DiagonalNoise`], [`MilsteinCorrection`]), so an impossible pairing
//! does not compile. When names arrive at run time (CLI, scene files), each diffusion type
//! tells a [`NoiseVisitor`] which structure it has ([`Diffusion::accept`]) — double
//! dispatch: the scheme registry is such a visitor and builds the schemes that structure
//! supports by name, answering [`Error::Incompatible`](crate::Error::Incompatible) for the
//! rest. So this module knows nothing of schemes (the registry imports it, not the other way
//! round). The capability lives on the diffusion type rather than on the model because two
//! model impls differing only in an associated type conflict (E0119).

/// Noise structure of a model, as data (for listings, tables and expected orders).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum NoiseKind {
    /// No noise at all: an ODE written as an SDE with zero Wiener components.
    None,
    /// Additive noise: a diffusion matrix `B(t)` (`d × m`) independent of `X`; constant, or
    /// a function of time ([`AdditiveNoise::time_dependent`]).
    Additive,
    /// `m = d` and `b^k` depends on `X^k` only, acting on component `k` only.
    Diagonal,
    /// Anything else (state-dependent, non-diagonal `d × m`): Euler–Maruyama, stochastic Heun,
    /// the drift-implicit EM family; Milstein where its correction needs no Lévy areas
    /// (scalar noise `m = 1`, or noise declared commutative).
    General,
}

impl NoiseKind {
    /// Kebab-case name.
    pub fn name(self) -> &'static str {
        match self {
            NoiseKind::None => "none",
            NoiseKind::Additive => "additive",
            NoiseKind::Diagonal => "diagonal",
            NoiseKind::General => "general",
        }
    }
}

/// Structure of a problem, which fixes the orders a scheme should show on it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Structure {
    /// Noise kind.
    pub noise: NoiseKind,
    /// Linear drift (strong order 2 for the 1.5 schemes under additive noise).
    pub linear: bool,
}

/// Grouping of the noise columns for the grouped Platen form (methods.md §1.4.4).
///
/// Columns in one group must have vanishing mixed second derivatives of the drift,
/// `∂²a/∂b^j∂b^{j'} = 0` for `j ≠ j'` in the same group. Then
/// `Σ_{j∈g} a''(b^j, b^j) = a''(β^g, β^g)` with `β^g = Σ_{j∈g} b^j`, and the `h²` term of
/// Platen 1.5 needs two drift evaluations per group instead of two per column.
#[derive(Debug, Clone)]
pub struct NoiseGroups {
    /// `groups[g]` lists the noise columns of group `g`.
    pub groups: Vec<Vec<usize>>,
}

/// The model role.
///
/// Written by hand (closures: [`crate::fnsde::FnSde`]), an Ornstein–Uhlenbeck process
/// `dX = −θX dt + σ dW` with constant noise:
///
/// ```
/// use jetsde::sde::{ConstantNoise, Sde};
/// struct Ou { theta: f64, noise: ConstantNoise }
/// impl Sde for Ou {
///     type Diffusion = ConstantNoise; // the type declares the noise: additive
///     fn dim(&self) -> usize { 1 }
///     fn drift(&self, _t: f64, x: &[f64], out: &mut [f64]) { out[0] = -self.theta * x[0]; }
///     fn diffusion(&self) -> &ConstantNoise { &self.noise }
/// }
/// let ou = Ou { theta: 2.0, noise: ConstantNoise::from_columns(&[vec![0.3]]) };
/// let mut s = jetsde::scheme::build(&ou, jetsde::scheme::SchemeName::Sra3, "ou")?;
/// let mut x = [1.0];
/// s.step(&ou, 0.0, 0.01, &mut x, &[0.0], &[0.0]); // no noise in this step: RK3 on −2x
/// assert!((x[0] - (-0.02f64).exp()).abs() < 1e-8);
/// # Ok::<(), jetsde::Error>(())
/// ```
pub trait Sde: Sync {
    /// The diffusion, whose type declares the noise structure.
    type Diffusion: Diffusion;

    /// State dimension `d`.
    fn dim(&self) -> usize;

    /// Drift `a(t, x)`, written into `out` (length `d`; overwrite, do not accumulate).
    fn drift(&self, t: f64, x: &[f64], out: &mut [f64]);

    /// The diffusion.
    fn diffusion(&self) -> &Self::Diffusion;

    /// Permanent identifier of Wiener component `j`. The Brownian path keys its noise by this
    /// id, so a component keeps its path when the model's dimension changes (the jet inserts
    /// and removes beads). Defaults to `j`.
    fn noise_key(&self, j: usize) -> u64 {
        j as u64
    }

    /// Noise groups for grouped Platen 1.5, if the model's structure allows them
    /// (velocity dependence of the drift is component-local; methods.md §0.2 items 2–3).
    fn noise_groups(&self) -> Option<&NoiseGroups> {
        None
    }

    /// The model's analytic drift Jacobian, if it has one. Drift-implicit schemes use it in
    /// their Newton iterations; with `None` (the default) they fall back to
    /// [`FiniteDifferenceJacobian`] (`d` extra drift evaluations per iteration).
    fn jacobian(&self) -> Option<&dyn DriftJacobian> {
        None
    }

    /// The model's kinetic (Langevin) splitting, if it has one, for BAOAB-type schemes
    /// (methods.md §1.11). `None` by default.
    fn kinetic(&self) -> Option<&dyn KineticSplit> {
        None
    }

    /// Why this model refuses a scheme the registry could otherwise build for it, as a
    /// sentence naming what to use instead (the registry answers `Error::Incompatible` with
    /// it); `None` (the default) admits every scheme its noise structure allows. A model
    /// refuses where a scheme would run but be the wrong tool: the jet refuses drift-implicit
    /// schemes (a dense finite-difference Jacobian of the whole jet per Newton iteration).
    fn refuses(&self, _scheme: &SchemeFacts<'_>) -> Option<String> {
        None
    }
}

/// What a model is told about a scheme it may refuse ([`Sde::refuses`]).
#[derive(Debug, Clone, Copy)]
pub struct SchemeFacts<'a> {
    /// The scheme's name on the command line.
    pub name: &'a str,
    /// Whether the scheme treats the whole drift implicitly (Newton on `I − γJ_a`).
    pub drift_implicit: bool,
}

/// Optional model capability: the drift Jacobian `J_a(t, x) = ∂a/∂x`.
///
/// A model that has it returns itself from [`Sde::jacobian`]. Implicit schemes solve
/// `F(Y) = Y − c − γ a(t, Y) = 0` by Newton with the matrix `I − γ J_a(t, Y)`.
pub trait DriftJacobian {
    /// Write `J_a(t, x)` into `out`, row-major `d × d`: `out[i·d + j] = ∂a_i/∂x_j`
    /// (overwrite every entry, zeros included).
    fn drift_jacobian(&self, t: f64, x: &[f64], out: &mut [f64]);
}

/// The fallback drift Jacobian by forward differences, with buffers allocated once.
///
/// Column `j` is `(a(t, x + δ_j e_j) − a(t, x)) / δ_j` with the step rule
/// `δ_j = √ε · max(|x_j|, scale)` (ε the f64 machine epsilon, `scale` the typical magnitude
/// of a component, 1 by default), rounded so that `x_j + δ_j` is exactly representable.
/// This balances truncation `O(δ‖a''‖)` against round-off `O(ε‖a‖/δ)`: relative error
/// `≈ √ε ≈ 1.5e-8` for well-scaled components. Newton only needs an approximate Jacobian —
/// an error `ΔJ` slows it to linear convergence at the rate `≈ γ‖ΔJ‖‖(I − γJ)⁻¹‖`, here about
/// 1e-8 per iteration. Cost: `d` drift evaluations (the value `a(t, x)` is passed in).
#[derive(Debug, Clone)]
pub struct FiniteDifferenceJacobian {
    xp: Vec<f64>,
    ap: Vec<f64>,
    /// Typical magnitude of a state component (the floor of `|x_j|` in the step rule).
    pub scale: f64,
}

impl FiniteDifferenceJacobian {
    /// Buffers for state dimension `d`, `scale = 1`.
    pub fn new(d: usize) -> Self {
        FiniteDifferenceJacobian {
            xp: vec![0.0; d],
            ap: vec![0.0; d],
            scale: 1.0,
        }
    }

    /// Write the forward-difference Jacobian of `model`'s drift at `(t, x)` into `out`
    /// (row-major `d × d`), given `ax = a(t, x)`. Returns the drift evaluations made (`d`).
    pub fn eval<M: Sde + ?Sized>(&mut self, model: &M, t: f64, x: &[f64], ax: &[f64], out: &mut [f64]) -> usize {
        let d = x.len();
        let sqrt_eps = f64::EPSILON.sqrt();
        self.xp.copy_from_slice(x);
        for j in 0..d {
            let xj = x[j];
            let step = sqrt_eps * xj.abs().max(self.scale);
            // Forward difference in the direction away from zero; exactly representable.
            let xs = if xj >= 0.0 { xj + step } else { xj - step };
            let delta = xs - xj;
            self.xp[j] = xs;
            model.drift(t, &self.xp, &mut self.ap);
            self.xp[j] = xj;
            for i in 0..d {
                out[i * d + j] = (self.ap[i] - ax[i]) / delta;
            }
        }
        d
    }
}

/// Optional model capability: a kinetic (Langevin) splitting of the drift, for BAOAB-J
/// (methods.md §1.11). The model returns itself from [`Sde::kinetic`].
///
/// The drift must be the sum of the three generators,
/// `a(t, x) = conservative(t, x) + ∂_s advect(t, s, x)|_{s=0} + ∂_s dissipate(t, s, x)|_{s=0}`,
/// and the noise `B` (constant: BAOAB-J needs additive noise) may act only on components the
/// dissipative flow treats as velocities. BAOAB-J composes
/// `B(h/2) A(h/2) D(h/2) N(h) D(h/2) A(h/2) B(h/2)` with `N: x += BΔW`.
pub trait KineticSplit {
    /// `out ←` the velocity-independent ("conservative") part of the drift at `(t, x)`, full
    /// length `d`, zero in the components it does not drive (B step: `v += (h/2)·out`). It
    /// must not depend on the components that B or D change, so that the value at the end of
    /// one step is the value at the start of the next (first-same-as-last).
    fn conservative(&self, t: f64, x: &[f64], out: &mut [f64]);

    /// A flow: advance `x` over `[t, t + s]` under the kinematic part only — positions move
    /// with the velocities held fixed, and configuration-slaved components (stresses) follow,
    /// exactly or by an exponential integrator. Velocities are not changed.
    fn advect(&self, t: f64, s: f64, x: &mut [f64]);

    /// D flow: advance the velocities over `[t, t + s]` under the velocity-dependent
    /// dissipative part of the drift, everything else frozen; exact where the model can.
    fn dissipate(&self, t: f64, s: f64, x: &mut [f64]);
}

/// The diffusion of a model.
///
/// ```
/// use jetsde::sde::{ConstantNoise, Diffusion, NoiseKind};
/// let b = ConstantNoise::from_columns(&[vec![1.0, 0.0], vec![0.5, 2.0]]); // 2 × 2, constant
/// assert_eq!((b.kind(), b.noise_dim()), (NoiseKind::Additive, 2));
/// let mut out = [0.0, 0.0];
/// b.apply(0.0, &[9.0, 9.0], &[1.0, 1.0], &mut out); // out += B dw
/// assert_eq!(out, [1.5, 2.0]);
/// ```
pub trait Diffusion: Sync + Sized {
    /// Structure class of this diffusion.
    fn kind(&self) -> NoiseKind;

    /// Number of Wiener components `m`.
    fn noise_dim(&self) -> usize;

    /// The state dimension `d` this diffusion was declared for, if it knows one (a `d × m`
    /// matrix does; a column-sparse [`ConstantNoise`] does not). The registry refuses a model
    /// whose [`Sde::dim`] differs, naming both shapes, instead of indexing past a buffer.
    fn declared_dim(&self) -> Option<usize> {
        None
    }

    /// The smallest state dimension this diffusion can act on (a column-sparse
    /// [`ConstantNoise`] writes into its listed rows, so it needs `max row + 1`); `0` if it
    /// knows none. The registry refuses a model whose [`Sde::dim`] is smaller.
    fn min_state_dim(&self) -> usize {
        0
    }

    /// `out += Σ_j b^j(t, x) dw_j`.
    fn apply(&self, t: f64, x: &[f64], dw: &[f64], out: &mut [f64]);

    /// Tell `visitor` which noise structure a model `M` with this diffusion has, by calling
    /// the one visitor method whose bounds this type meets (double dispatch on the type).
    fn accept<M: Sde<Diffusion = Self>, V: NoiseVisitor<M>>(model: &M, visitor: V) -> V::Output;
}

/// What a run-time caller does with each noise structure ([`Diffusion::accept`]): the scheme
/// registry builds a named scheme (`crate::scheme::build`). Each method may assume the bounds
/// it names, which the accepting diffusion type proves.
pub trait NoiseVisitor<M: Sde> {
    /// The result.
    type Output;
    /// Additive (constant) noise, or none.
    fn additive(self, model: &M) -> Self::Output
    where
        M::Diffusion: AdditiveNoise + MilsteinCorrection;
    /// Diagonal noise.
    fn diagonal(self, model: &M) -> Self::Output
    where
        M::Diffusion: DiagonalNoise + MilsteinCorrection;
    /// General (state-dependent, non-diagonal) noise. `milstein_valid`: whether the
    /// diffusion's [`MilsteinCorrection`] is the true Milstein term for this model — it is for
    /// scalar noise (`m = 1`) and for commutative noise (`L^{j1} b^{j2} = L^{j2} b^{j1}`), where
    /// the double integrals reduce to `ΔW^{j1}ΔW^{j2}`; otherwise they need Lévy areas, which
    /// no scheme here samples, and the Milstein schemes are refused.
    fn general(self, model: &M, milstein_valid: bool) -> Self::Output
    where
        M::Diffusion: MilsteinCorrection;
}

/// Additive noise: a matrix `B(t)` that does not depend on the state.
///
/// Schemes read `B` at the times their formulas name: SRA at its stage times
/// `t_n + c⁽¹⁾_i h` (methods.md §1.5), Platen 1.5 and the implicit trapezoid add the
/// `L⁰b I_(0,j) = ∂_t b^j (hΔW^j − ΔZ^j)` term by the difference `B(t_n + h) − B(t_n)`, the
/// stochastic Heun step averages `B(t_n)` and `B(t_n + h)`. For constant noise
/// ([`AdditiveNoise::time_dependent`] false) those terms vanish and are not computed, so the
/// constant-noise steps are unchanged to the last bit.
///
/// ```
/// use jetsde::sde::{AdditiveNoise, ConstantNoise};
/// let b = ConstantNoise::on_components(&[1], &[0.5]); // one column: 0.5 e₁
/// let mut x = [0.0, 0.0];
/// b.add_column(0.0, 0, 2.0, &mut x);
/// assert_eq!(x, [0.0, 1.0]);
/// assert!(!b.time_dependent());
/// ```
pub trait AdditiveNoise: Diffusion {
    /// `out += scale · b^j(t)` (column `j` of `B(t)`).
    fn add_column(&self, t: f64, j: usize, scale: f64, out: &mut [f64]);

    /// `out += scale · B(t) w` (the state is not needed: `B` does not depend on it).
    fn add_scaled(&self, t: f64, w: &[f64], scale: f64, out: &mut [f64]) {
        for (j, &v) in w.iter().enumerate() {
            self.add_column(t, j, scale * v, out);
        }
    }

    /// Whether `B` depends on `t` (false: constant, the default).
    fn time_dependent(&self) -> bool {
        false
    }
}

/// Diagonal noise: `m = d`, `b^k = b^k(t, x_k)` acting on component `k` only.
///
/// ```
/// use jetsde::sde::{DiagonalNoise, LinearDiagonalNoise};
/// let b = LinearDiagonalNoise { mu: vec![0.5, 2.0] }; // b^k = μ_k x_k
/// assert_eq!((b.b(0.0, 1, 3.0), b.db(0.0, 1, 3.0)), (6.0, 2.0));
/// ```
pub trait DiagonalNoise: Diffusion {
    /// `b^k(t, x_k)`.
    fn b(&self, t: f64, k: usize, xk: f64) -> f64;
    /// `∂b^k/∂x_k (t, x_k)`.
    fn db(&self, t: f64, k: usize, xk: f64) -> f64;
}

/// Diffusions that can supply the Milstein correction `Σ_{j1,j2} L^{j1} b^{j2} I_{(j1,j2)}`
/// for the structures where it needs only `ΔW` (additive: zero; diagonal; scalar noise;
/// commutative noise).
///
/// ```
/// use jetsde::sde::{LinearDiagonalNoise, MilsteinCorrection};
/// let b = LinearDiagonalNoise { mu: vec![0.5] };
/// let mut c = [0.0];
/// b.add_milstein(0.0, &[2.0], &[0.3], 0.01, &mut c); // ½ μ² x ((ΔW)² − h)
/// assert!((c[0] - 0.5 * 0.25 * 2.0 * (0.09 - 0.01)).abs() < 1e-15);
/// ```
pub trait MilsteinCorrection: Diffusion {
    /// `out += ` the Milstein correction at `(t, x)` for increments `dw` over a step `h`.
    fn add_milstein(&self, t: f64, x: &[f64], dw: &[f64], h: f64, out: &mut [f64]);
}

// ---------------------------------------------------------------------------------------------
// Concrete diffusion types
// ---------------------------------------------------------------------------------------------

/// Constant (additive) noise `B`, stored column-sparse: column `j` has entries
/// `(rows[p], vals[p])` for `p in col_ptr[j]..col_ptr[j+1]`.
///
/// With zero columns it is the noise of an ODE ([`NoiseKind::None`]), and every scheme for
/// additive noise reduces to its deterministic Runge–Kutta method.
#[derive(Debug, Clone)]
pub struct ConstantNoise {
    col_ptr: Vec<usize>,
    rows: Vec<usize>,
    vals: Vec<f64>,
}

impl ConstantNoise {
    /// No noise (an ODE).
    pub fn none() -> Self {
        ConstantNoise {
            col_ptr: vec![0],
            rows: Vec::new(),
            vals: Vec::new(),
        }
    }

    /// One column per listed state component: column `j` is `vals[j] e_{rows[j]}`.
    pub fn on_components(rows: &[usize], vals: &[f64]) -> Self {
        assert_eq!(rows.len(), vals.len(), "one value per row");
        ConstantNoise {
            col_ptr: (0..=rows.len()).collect(),
            rows: rows.to_vec(),
            vals: vals.to_vec(),
        }
    }

    /// Dense `d × m` matrix given column by column (`cols[j]` has length `d`); zeros are dropped.
    pub fn from_columns(cols: &[Vec<f64>]) -> Self {
        let mut col_ptr = vec![0];
        let mut rows = Vec::new();
        let mut vals = Vec::new();
        for c in cols {
            for (i, &v) in c.iter().enumerate() {
                if v != 0.0 {
                    rows.push(i);
                    vals.push(v);
                }
            }
            col_ptr.push(rows.len());
        }
        ConstantNoise { col_ptr, rows, vals }
    }

    /// Entries `(row, value)` of column `j`.
    pub fn column(&self, j: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let r = self.col_ptr[j]..self.col_ptr[j + 1];
        self.rows[r.clone()].iter().copied().zip(self.vals[r].iter().copied())
    }
}

impl Diffusion for ConstantNoise {
    fn kind(&self) -> NoiseKind {
        if self.noise_dim() == 0 { NoiseKind::None } else { NoiseKind::Additive }
    }
    fn noise_dim(&self) -> usize {
        self.col_ptr.len() - 1
    }
    fn min_state_dim(&self) -> usize {
        self.rows.iter().max().map_or(0, |&r| r + 1)
    }
    fn apply(&self, t: f64, _x: &[f64], dw: &[f64], out: &mut [f64]) {
        self.add_scaled(t, dw, 1.0, out);
    }
    fn accept<M: Sde<Diffusion = Self>, V: NoiseVisitor<M>>(model: &M, visitor: V) -> V::Output {
        visitor.additive(model)
    }
}

impl AdditiveNoise for ConstantNoise {
    #[inline]
    fn add_column(&self, _t: f64, j: usize, scale: f64, out: &mut [f64]) {
        for p in self.col_ptr[j]..self.col_ptr[j + 1] {
            out[self.rows[p]] += scale * self.vals[p];
        }
    }

    fn add_scaled(&self, t: f64, w: &[f64], scale: f64, out: &mut [f64]) {
        if self.rows.len() + 1 == self.col_ptr.len() {
            // One entry per column (noise on selected components, as for the jet).
            for ((&r, &v), &wj) in self.rows.iter().zip(&self.vals).zip(w) {
                out[r] += scale * v * wj;
            }
        } else {
            for (j, &wj) in w.iter().enumerate() {
                self.add_column(t, j, scale * wj, out);
            }
        }
    }
}

impl MilsteinCorrection for ConstantNoise {
    /// Additive noise: `L^j b = 0`, the correction vanishes and Milstein is exactly EM.
    fn add_milstein(&self, _t: f64, _x: &[f64], _dw: &[f64], _h: f64, _out: &mut [f64]) {}
}

/// Diagonal linear (multiplicative) noise `b^k(x_k) = μ_k x_k` (geometric Brownian motion).
#[derive(Debug, Clone)]
pub struct LinearDiagonalNoise {
    /// `μ_k`, one per state component.
    pub mu: Vec<f64>,
}

impl Diffusion for LinearDiagonalNoise {
    fn kind(&self) -> NoiseKind {
        NoiseKind::Diagonal
    }
    fn noise_dim(&self) -> usize {
        self.mu.len()
    }
    fn apply(&self, _t: f64, x: &[f64], dw: &[f64], out: &mut [f64]) {
        for k in 0..self.mu.len() {
            out[k] += self.mu[k] * x[k] * dw[k];
        }
    }
    fn accept<M: Sde<Diffusion = Self>, V: NoiseVisitor<M>>(model: &M, visitor: V) -> V::Output {
        visitor.diagonal(model)
    }
}

impl DiagonalNoise for LinearDiagonalNoise {
    #[inline]
    fn b(&self, _t: f64, k: usize, xk: f64) -> f64 {
        self.mu[k] * xk
    }
    #[inline]
    fn db(&self, _t: f64, k: usize, _xk: f64) -> f64 {
        self.mu[k]
    }
}

impl MilsteinCorrection for LinearDiagonalNoise {
    /// Diagonal noise: `½ b^k ∂_k b^k ((ΔW^k)² − h)` per component.
    fn add_milstein(&self, t: f64, x: &[f64], dw: &[f64], h: f64, out: &mut [f64]) {
        for k in 0..self.mu.len() {
            out[k] += 0.5 * self.b(t, k, x[k]) * self.db(t, k, x[k]) * (dw[k] * dw[k] - h);
        }
    }
}

/// Linear general noise `b^j(x) = G_j x` with `d × d` matrices `G_j` (row-major).
///
/// For one Wiener component (`m = 1`, e.g. the Kubo oscillator) the Milstein correction
/// `½ G² x ((ΔW)² − h)` needs only `ΔW`, and Milstein is offered; for `m > 1` it would need
/// Lévy areas unless the `G_j` commute, so only Euler–Maruyama is offered.
#[derive(Debug, Clone)]
pub struct LinearNoise {
    d: usize,
    mats: Vec<Vec<f64>>,
}

impl LinearNoise {
    /// Build from `m` row-major `d × d` matrices.
    pub fn new(d: usize, mats: Vec<Vec<f64>>) -> Self {
        for g in &mats {
            assert_eq!(g.len(), d * d, "each G_j is d × d");
        }
        LinearNoise { d, mats }
    }

    fn mat_vec_add(&self, j: usize, x: &[f64], scale: f64, out: &mut [f64]) {
        let g = &self.mats[j];
        for i in 0..self.d {
            let mut s = 0.0;
            for k in 0..self.d {
                s += g[i * self.d + k] * x[k];
            }
            out[i] += scale * s;
        }
    }
}

impl Diffusion for LinearNoise {
    fn kind(&self) -> NoiseKind {
        NoiseKind::General
    }
    fn noise_dim(&self) -> usize {
        self.mats.len()
    }
    fn declared_dim(&self) -> Option<usize> {
        Some(self.d)
    }
    fn apply(&self, _t: f64, x: &[f64], dw: &[f64], out: &mut [f64]) {
        for (j, &w) in dw.iter().enumerate() {
            self.mat_vec_add(j, x, w, out);
        }
    }
    fn accept<M: Sde<Diffusion = Self>, V: NoiseVisitor<M>>(model: &M, visitor: V) -> V::Output {
        // The correction below is the scalar-noise one; several G_j would need Lévy areas
        // (or commuting G_j and a correction this type does not implement).
        visitor.general(model, model.diffusion().mats.len() == 1)
    }
}

impl MilsteinCorrection for LinearNoise {
    /// Scalar noise: `L^1 b = G (G x)`, correction `½ G² x ((ΔW)² − h)`.
    /// Only valid for `m = 1` (enforced by the registry: [`NoiseVisitor::general`]).
    fn add_milstein(&self, _t: f64, x: &[f64], dw: &[f64], h: f64, out: &mut [f64]) {
        debug_assert_eq!(self.mats.len(), 1);
        let d = self.d;
        let g = &self.mats[0];
        let c = 0.5 * (dw[0] * dw[0] - h);
        for i in 0..d {
            let mut s = 0.0;
            for k in 0..d {
                let mut gx = 0.0;
                for l in 0..d {
                    gx += g[k * d + l] * x[l];
                }
                s += g[i * d + k] * gx;
            }
            out[i] += c * s;
        }
    }
}
