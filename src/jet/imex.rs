//! IMEX-θ for the jet (methods.md §1.8): the linear `(v, σ)` block of the viscoelastic
//! coupling implicit, every other force explicit, the noise inside the implicit solve.
//!
//! # Splitting
//! With the geometry `(t_k, l_k, A_k = V_k/l_k)` frozen at `X_n`, the stress relaxation and
//! the viscoelastic neighbour coupling form the linear, dissipative block of methods.md §0.2
//! item 4, `m_k v̇_k ⊃ −A_k σ_k t_k + A_{k+1} σ_{k+1} t_{k+1} = −(Dᵀ𝒜σ)_k`,
//! `σ̇_k = G l̇_k/l_k − σ_k/τ`, `l̇_k = d_k v = t_k·(v_k − v_{k−1})`. It is taken by the θ-rule;
//! Coulomb, field, surface tension, gravity, drag and lift are explicit at `X_n`.
//!
//! # Step (θ ∈ [½, 1], default 1)
//! With `β = 1/(1 + θh/τ)`, per free element
//! `σ^{n+1} = s* + βθhG/l · d v^{n+1}`, `s* = β[(1 − (1−θ)h/τ)σ^n + (1−θ)hG/l · d v^n]`.
//! Eliminating σ leaves one SPD block-tridiagonal system (3×3 blocks)
//! `S v^{n+1} = M v^n + h M a(X_n) − hθ Dᵀ𝒜(s* − σ^n) + M B ΔW`,
//! `S = M + βθ²h² Σ_k κ_k d_k d_kᵀ`, `κ_k = G A_k/l_k`, where `a(X_n)` is the model's **full**
//! drift: `h M a(X_n)` carries the explicit forces and the viscoelastic force at `σ^n`, and
//! `−hθ Dᵀ𝒜(s* − σ^n)` turns the latter into `θF(σ^{n+1}) + (1−θ)F(σ^n)` (the force is linear in
//! σ). So no force formula is restated here: this is methods.md §1.8's right-hand side,
//! `−hθDᵀ𝒜s* − h(1−θ)Dᵀ𝒜σ^n + hMa_E`, written with `a_E = a − a_ve`. Then
//! `r^{n+1} = r^n + h[θv^{n+1} + (1−θ)v^n]` and σ from the first line. `s* − σ^n =
//! βh[(1−θ)G l̇^n/l − σ^n/τ]` is formed directly (no cancellation).
//!
//! **Boundaries.** The nozzle velocity at `t + h` is prescribed: segment 1 adds
//! `+βθ²h²κ₁t₁t₁ᵀv₀^{n+1}` to row 1 (and `v₀^n` enters `l̇₁^n`). A frozen bead is a Dirichlet
//! node at its stored velocity (the model keeps the impact velocity, model.md §4.5): its row is
//! the identity-like `m I` with `m v` on the right (so both solvers keep one pattern per bead
//! count) and its solution is discarded; a free element whose upstream bead is frozen takes
//! that velocity to the right-hand side like the nozzle's. A frozen bead's own element keeps
//! its stress (the model's `σ̇ = 0` for frozen beads — methods.md §1.8 lets it relax, but then
//! IMEX would integrate another SDE than every other scheme; its force, at that constant
//! stress, is in the explicit drift). A pending bead is not in the state: its charge and
//! position enter the explicit drift only, as in the model.
//!
//! **Tension-only stress** (`σ → max(σ, 0)` in the force, under some conventions): the force
//! is then piecewise linear, and the active set is lagged: an element whose `σ^n > 0` is
//! implicit as above; one with `σ^n ≤ 0` transmits no force in this step (the drift's
//! `max(σ^n, 0) = 0`, no implicit part) while its stress still follows the first line with
//! the new velocities. This errs only in the step where a stress changes sign (O(h) there).
//!
//! **Without the viscoelastic term** `S = M` and the step is the explicit base step
//! `v^{n+1} = v^n + h a(X_n) + BΔW`, `r^{n+1} = r^n + h[θv^{n+1} + (1−θ)v^n]`, σ unchanged:
//! Euler–Maruyama in v with the θ-weighted position update (θ = 1: symplectic Euler).
//!
//! # Orders, stability
//! Strong 1 for additive noise (the geometry is lagged), weak 1; order 1 on ODEs. A-stable
//! on the stiff block for θ ≥ ½ (the block is dissipative), L-stable at θ = 1. With the noise
//! inside, a stiff OU mode gets `V_h/V = 1/(1 + (1−2θ)x/2)`: exact at θ = ½ (θ = ½ is the
//! trapezoidal rule, which preserves the stationary covariance of any linear additive-noise
//! system; tests/imex.rs checks it on the 1-bead (v, σ) block), damped at θ = 1. The explicit
//! forces bound the step: neighbour Coulomb `ω_c ≈ 3·10⁴ s⁻¹` and the bending instability.
//!
//! # Cost
//! One drift evaluation (the O(N²) Coulomb sum) plus an O(N) assembly and one solve:
//! the block Cholesky ("block Thomas", [`BlockCholesky`], the default `imex`) or faer's sparse
//! Cholesky with the symbolic factorisation made once per bead count ([`FaerCholesky`],
//! `imex-faer`; the runner rebuilds the scheme when the bead set changes) and a numeric
//! refactorisation per step. Both are allocation-free per step.
//!
//! # θ on the command line
//! `imex` (θ = 1), `imex:0.5`, `imex-faer`, `imex-faer:0.75`: θ after a colon, in [½, 1].
//!
//! # Requirements
//! The Maxwell stress law (or no viscoelastic term). Kelvin–Voigt is refused: its rate
//! `G l̇/l + μ l̈/l` has no relaxation term and couples σ to the accelerations of all explicit
//! forces, so the split above does not apply. The imposed stretch is refused: its motion is
//! prescribed, no force acts, so there is no implicit coupling to take.
//!
//! # Reference
//! methods.md §1.8 (IMEX / split-implicit θ-scheme for the jet), §0.2 item 4, §5.3.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::cholesky::{CholeskySymbolicParams, LltRef, SymbolicCholesky, SymmetricOrdering, factorize_symbolic_cholesky};
use faer::linalg::solvers::LltError;
use faer::sparse::{SparseColMat, SymbolicSparseColMat};
use faer::{Conj, MatMut, Par, Side};
use nalgebra::{Matrix3, Vector3};

use super::model::JetModel;
use super::scene::StressModel;
use crate::error::{Error, Result};
use crate::scheme::{ParamSpec, Scheme, SchemeMeta, Stability, StepClass};
use crate::sde::{Diffusion, NoiseKind, Sde};

type V3 = Vector3<f64>;
type M3 = Matrix3<f64>;

/// Metadata of `imex` (block Cholesky).
pub static META: SchemeMeta = SchemeMeta {
    name: "imex",
    title: "IMEX-θ for the jet: implicit (v, σ) viscoelastic block, block-Thomas solve",
    strong_additive: Some(1.0),
    strong_additive_linear: Some(1.0),
    strong_diagonal: None,
    strong_general: None,
    weak_additive: Some(1.0),
    weak_diagonal: None,
    weak_general: None,
    ode_order: 1.0,
    drift_evals: "1 (+ one SPD block-tridiagonal solve)",
    needs_dz: false,
    embedded_estimate: false,
    noise: &[NoiseKind::None, NoiseKind::Additive],
    reference: "methods.md §1.8",
    param: Some(THETA),
    // It runs on the jet's state layout only: no scalar closed forms (on a stiff OU mode of
    // the (v, σ) block, V_h/V = 1/(1 + (1−2θ)x/2); tests/imex.rs).
    stability: Stability { class: StepClass::Imex, factor: None, ms_second_moment: None, ou_ratio: None },
};

/// θ of IMEX-θ: in [½, 1], 1 by default (L-stable).
pub const THETA: ParamSpec = ParamSpec {
    symbol: "θ",
    default: 1.0,
    min: 0.5,
    max: 1.0,
    why: "IMEX-θ is A-stable on the stiff block only for θ ≥ ½ (methods.md §1.8)",
};


/// Metadata of `imex-faer` (faer sparse Cholesky; the same step).
pub static META_FAER: SchemeMeta = SchemeMeta {
    name: "imex-faer",
    title: "IMEX-θ for the jet: implicit (v, σ) viscoelastic block, faer sparse Cholesky",
    ..META
};

/// The linear solver of the IMEX step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ImexSolver {
    /// Block Cholesky of the block-tridiagonal matrix ([`BlockCholesky`]): `imex`.
    BlockThomas,
    /// faer's sparse Cholesky, symbolic factorisation reused ([`FaerCholesky`]): `imex-faer`.
    Faer,
}

/// A symmetric block-tridiagonal matrix with 3×3 blocks: `diag[k] = S_kk`,
/// `sub[k] = S_{k,k−1}` (`sub[0]` is unused and zero); `S_{k−1,k} = sub[k]ᵀ`.
#[derive(Debug, Clone, PartialEq)]
pub struct BlockTridiag {
    /// Diagonal blocks.
    pub diag: Vec<M3>,
    /// Sub-diagonal blocks `S_{k,k−1}` (index 0 unused).
    pub sub: Vec<M3>,
}

impl BlockTridiag {
    /// `nb` zero blocks on each diagonal.
    pub fn zeros(nb: usize) -> Self {
        BlockTridiag { diag: vec![M3::zeros(); nb], sub: vec![M3::zeros(); nb] }
    }

    /// Number of block rows.
    pub fn blocks(&self) -> usize {
        self.diag.len()
    }

    /// `out ← S x` (length `3·blocks`).
    pub fn mul(&self, x: &[f64], out: &mut [f64]) {
        let nb = self.blocks();
        let at = |k: usize| V3::new(x[3 * k], x[3 * k + 1], x[3 * k + 2]);
        for k in 0..nb {
            let mut y = self.diag[k] * at(k);
            if k > 0 {
                y += self.sub[k] * at(k - 1);
            }
            if k + 1 < nb {
                y += self.sub[k + 1].transpose() * at(k + 1);
            }
            out[3 * k..3 * k + 3].copy_from_slice(y.as_slice());
        }
    }

    /// The dense matrix, row-major `3nb × 3nb` (for tests and small checks).
    pub fn to_dense(&self) -> Vec<f64> {
        let d = 3 * self.blocks();
        let mut a = vec![0.0; d * d];
        for k in 0..self.blocks() {
            for i in 0..3 {
                for j in 0..3 {
                    a[(3 * k + i) * d + 3 * k + j] = self.diag[k][(i, j)];
                    if k > 0 {
                        a[(3 * k + i) * d + 3 * (k - 1) + j] = self.sub[k][(i, j)];
                        a[(3 * (k - 1) + j) * d + 3 * k + i] = self.sub[k][(i, j)];
                    }
                }
            }
        }
        a
    }
}

/// Block Cholesky ("block Thomas") of an SPD block-tridiagonal matrix: `S = L Lᵀ` with `L`
/// block lower bidiagonal, `L_kk Lᵀ_kk = S_kk − L_{k,k−1}Lᵀ_{k,k−1}`,
/// `L_{k,k−1} = S_{k,k−1} L_{k−1,k−1}^{−T}`. Stores `L_kk⁻¹` (lower triangular) and
/// `L_{k,k−1}`; about 100 flops per block to factor, 40 to solve; no pivoting is needed (SPD).
#[derive(Debug, Clone)]
pub struct BlockCholesky {
    linv: Vec<M3>,
    lsub: Vec<M3>,
}

impl BlockCholesky {
    /// Storage for `nb` blocks.
    pub fn new(nb: usize) -> Self {
        BlockCholesky { linv: vec![M3::zeros(); nb], lsub: vec![M3::zeros(); nb] }
    }

    /// Factor `a`; `Err(k)` if the pivot block `k` is not (numerically) positive definite.
    pub fn factor(&mut self, a: &BlockTridiag) -> std::result::Result<(), usize> {
        for k in 0..a.blocks() {
            let mut d = a.diag[k];
            if k > 0 {
                let l = a.sub[k] * self.linv[k - 1].transpose();
                d -= l * l.transpose();
                self.lsub[k] = l;
            }
            self.linv[k] = chol3_inverse(&d).ok_or(k)?;
        }
        Ok(())
    }

    /// Solve `S x = b` in place with the last factorisation.
    pub fn solve_in_place(&self, b: &mut [f64]) {
        let nb = self.linv.len();
        let at = |b: &[f64], k: usize| V3::new(b[3 * k], b[3 * k + 1], b[3 * k + 2]);
        let put = |b: &mut [f64], k: usize, y: V3| b[3 * k..3 * k + 3].copy_from_slice(y.as_slice());
        // L y = b.
        let mut prev = V3::zeros();
        for k in 0..nb {
            let mut r = at(b, k);
            if k > 0 {
                r -= self.lsub[k] * prev;
            }
            prev = self.linv[k] * r;
            put(b, k, prev);
        }
        // Lᵀ x = y.
        let mut next = V3::zeros();
        for k in (0..nb).rev() {
            let mut r = at(b, k);
            if k + 1 < nb {
                r -= self.lsub[k + 1].transpose() * next;
            }
            next = self.linv[k].transpose() * r;
            put(b, k, next);
        }
    }
}

/// `L⁻¹` for the Cholesky factor `L` of a symmetric 3×3 matrix (its lower triangle is read);
/// `None` unless every pivot is positive and finite.
fn chol3_inverse(a: &M3) -> Option<M3> {
    let ok = |p: f64| p > 0.0 && p.is_finite();
    let p0 = a[(0, 0)];
    if !ok(p0) {
        return None;
    }
    let l00 = p0.sqrt();
    let (l10, l20) = (a[(1, 0)] / l00, a[(2, 0)] / l00);
    let p1 = a[(1, 1)] - l10 * l10;
    if !ok(p1) {
        return None;
    }
    let l11 = p1.sqrt();
    let l21 = (a[(2, 1)] - l20 * l10) / l11;
    let p2 = a[(2, 2)] - l20 * l20 - l21 * l21;
    if !ok(p2) {
        return None;
    }
    let l22 = p2.sqrt();
    let (i00, i11, i22) = (1.0 / l00, 1.0 / l11, 1.0 / l22);
    let i10 = -l10 * i00 * i11;
    let i21 = -l21 * i11 * i22;
    let i20 = -(l20 * i00 + l21 * i10) * i22;
    Some(M3::new(i00, 0.0, 0.0, i10, i11, 0.0, i20, i21, i22))
}

/// faer's sparse Cholesky of the same matrix, in CSC with the upper triangle stored (faer's
/// simplicial factor works on the upper side, so no transpose is made). The pattern and the
/// symbolic factorisation (natural ordering: a block-tridiagonal matrix has no fill outside
/// its blocks) are built once for a block count; each [`FaerCholesky::factor`] writes the
/// values in place and refactors numerically into preallocated storage.
pub struct FaerCholesky {
    nb: usize,
    mat: SparseColMat<usize, f64>,
    sym: SymbolicCholesky<usize>,
    lval: Vec<f64>,
    fbuf: MemBuffer,
    sbuf: MemBuffer,
}

impl std::fmt::Debug for FaerCholesky {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FaerCholesky").field("blocks", &self.nb).field("factor_len", &self.lval.len()).finish()
    }
}

impl FaerCholesky {
    /// Pattern and symbolic factorisation for `nb ≥ 1` blocks.
    pub fn new(nb: usize) -> Result<Self> {
        if nb == 0 {
            return Err(Error::invalid("imex-faer", 0, "needs at least one bead"));
        }
        let n = 3 * nb;
        // Column 3J + q holds S_{J−1,J}(:, q) (rows of block J−1), then S_JJ(0..=q, q).
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::new();
        col_ptr.push(0usize);
        for j in 0..nb {
            for q in 0..3 {
                if j > 0 {
                    row_idx.extend((0..3).map(|i| 3 * (j - 1) + i));
                }
                row_idx.extend((0..=q).map(|i| 3 * j + i));
                col_ptr.push(row_idx.len());
            }
        }
        let nnz = row_idx.len();
        let pattern = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
        let mat = SparseColMat::new(pattern, vec![0.0; nnz]);
        let fail = |e: faer::sparse::FaerError| Error::invalid("imex-faer", nb, format!("faer symbolic Cholesky failed: {e:?}"));
        let sym = factorize_symbolic_cholesky(mat.symbolic(), Side::Upper, SymmetricOrdering::Identity, CholeskySymbolicParams::default())
            .map_err(fail)?;
        let lval = vec![0.0; sym.len_val()];
        let fbuf = MemBuffer::new(sym.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()));
        let sbuf = MemBuffer::new(sym.solve_in_place_scratch::<f64>(1, Par::Seq));
        Ok(FaerCholesky { nb, mat, sym, lval, fbuf, sbuf })
    }

    /// Write `a`'s values and factor; faer's error if it finds `a` not positive definite.
    pub fn factor(&mut self, a: &BlockTridiag) -> std::result::Result<(), LltError> {
        assert_eq!(a.blocks(), self.nb, "FaerCholesky built for another block count");
        let vals = self.mat.val_mut();
        let mut p = 0;
        for j in 0..self.nb {
            for q in 0..3 {
                if j > 0 {
                    // S_{J−1,J}(i, q) = S_{J,J−1}(q, i).
                    for i in 0..3 {
                        vals[p] = a.sub[j][(q, i)];
                        p += 1;
                    }
                }
                for i in 0..=q {
                    vals[p] = a.diag[j][(i, q)];
                    p += 1;
                }
            }
        }
        self.sym
            .factorize_numeric_llt(
                &mut self.lval,
                self.mat.as_ref(),
                Side::Upper,
                Default::default(),
                Par::Seq,
                MemStack::new(&mut self.fbuf),
                Default::default(),
            )
            .map(|_| ())
    }

    /// Solve `S x = b` in place with the last factorisation.
    pub fn solve_in_place(&mut self, b: &mut [f64]) {
        let n = b.len();
        let llt = LltRef::new(&self.sym, &self.lval);
        llt.solve_in_place_with_conj(Conj::No, MatMut::from_column_major_slice_mut(b, n, 1), Par::Seq, MemStack::new(&mut self.sbuf));
    }
}

#[derive(Debug)]
enum Solver {
    Block(BlockCholesky),
    Faer(Box<FaerCholesky>),
}

/// The IMEX-θ scheme for a jet of `N` beads (module docs).
#[derive(Debug)]
pub struct ImexTheta {
    theta: f64,
    kind: ImexSolver,
    n: usize,
    solver: Solver,
    mat: BlockTridiag,
    rhs: Vec<f64>,
    f0: Vec<f64>,
    tan: Vec<V3>,
    len: Vec<f64>,
    /// `s* − σ^n` of each element (0 if its stress does not evolve).
    ds: Vec<f64>,
    failure: Option<Error>,
}

impl ImexTheta {
    /// The scheme for `model` at its current bead count, θ ∈ [½, 1]; refuses Kelvin–Voigt and
    /// the imposed stretch (module docs).
    pub fn new(model: &JetModel, theta: f64, solver: ImexSolver) -> Result<Self> {
        if !(0.5..=1.0).contains(&theta) {
            return Err(Error::invalid(
                "θ of scheme `imex`",
                theta,
                "must be in [0.5, 1]: IMEX-θ is A-stable on the stiff viscoelastic block only for θ ≥ ½ (methods.md §1.8), e.g. imex:0.5",
            ));
        }
        if model.terms.stress_law() == Some(StressModel::KelvinVoigt) {
            return Err(Error::invalid(
                "--scheme",
                "imex",
                "IMEX-θ splits the Maxwell law (an implicit relaxation −σ/τ coupled to the velocities); Kelvin–Voigt's rate G l̇/l + μ l̈/l has no relaxation term and reads the accelerations of every force — use an explicit scheme or legacy-jetspin",
            ));
        }
        if model.imposed_strain_rate().is_some() {
            return Err(Error::invalid(
                "--scheme",
                "imex",
                "the imposed stretch prescribes the element's motion (no force acts), so there is no implicit coupling to take — use baoab-j (exact there) or an explicit scheme",
            ));
        }
        let n = model.n();
        let solver = match solver {
            ImexSolver::BlockThomas => Solver::Block(BlockCholesky::new(n)),
            ImexSolver::Faer => Solver::Faer(Box::new(FaerCholesky::new(n)?)),
        };
        Ok(ImexTheta {
            theta,
            kind: match solver {
                Solver::Block(_) => ImexSolver::BlockThomas,
                Solver::Faer(_) => ImexSolver::Faer,
            },
            n,
            solver,
            mat: BlockTridiag::zeros(n),
            rhs: vec![0.0; 3 * n],
            f0: vec![0.0; 7 * n],
            tan: vec![V3::zeros(); n],
            len: vec![0.0; n],
            ds: vec![0.0; n],
            failure: None,
        })
    }

    /// θ.
    pub fn theta(&self) -> f64 {
        self.theta
    }

    /// The solver.
    pub fn solver(&self) -> ImexSolver {
        self.kind
    }

    /// The matrix `S` of the last step (frozen beads' rows are `m I`).
    pub fn matrix(&self) -> &BlockTridiag {
        &self.mat
    }

    /// Assemble `S` and the right-hand side for the step from `(t, x)` over `h` with the
    /// increments `dw` (module docs); fills the element geometry and `s* − σ^n`.
    fn assemble(&mut self, model: &JetModel, t: f64, h: f64, x: &[f64], dw: &[f64]) {
        let n = self.n;
        let th = self.theta;
        let (g, tau) = (model.material.elastic_modulus, model.derived.tau);
        let maxwell = model.terms.stress_law() == Some(StressModel::Maxwell);
        let clip = model.tension_only();
        let beta = 1.0 / (1.0 + th * h / tau);
        let c = beta * th * th * h * h;
        let r0 = model.nozzle.position(t);
        let (v0, v0_next) = (model.nozzle.velocity(t), model.nozzle.velocity(t + h));
        let frozen = &model.beads.frozen;
        let mass = &model.beads.mass;
        model.drift(t, x, &mut self.f0);
        // Rows: M v^n + h M a(X_n) for free beads, m v for frozen (Dirichlet) ones.
        for k in 1..=n {
            let i = k - 1;
            let m = mass[i];
            self.mat.diag[i] = M3::identity() * m;
            self.mat.sub[i] = M3::zeros();
            for comp in 0..3 {
                let o = 3 * n + 3 * i + comp;
                self.rhs[3 * i + comp] = if frozen[i] { m * x[o] } else { m * (x[o] + h * self.f0[o]) };
            }
        }
        // M B ΔW (the jet's noise sits on the velocity rows; frozen beads have b = 0).
        let noise = model.diffusion();
        for (j, &w) in dw.iter().enumerate().take(noise.noise_dim()) {
            for (row, b) in noise.column(j) {
                let i = row - 3 * n;
                self.rhs[i] += mass[i / 3] * b * w;
            }
        }
        // Elements: geometry at X_n, then the implicit coupling of the active ones.
        for k in 1..=n {
            let i = k - 1;
            let (rp, vp) = if k == 1 { (r0, v0) } else { (JetModel::r(x, k - 1), JetModel::v(x, n, k - 1)) };
            let e = JetModel::r(x, k) - rp;
            let l = e.norm();
            let tk = e / l;
            self.tan[i] = tk;
            self.len[i] = l;
            self.ds[i] = 0.0;
            if !maxwell || frozen[i] {
                continue;
            }
            let sigma = x[6 * n + i];
            let ldot = (JetModel::v(x, n, k) - vp).dot(&tk);
            self.ds[i] = beta * h * ((1.0 - th) * g * ldot / l - sigma / tau);
            if clip && !(sigma > 0.0) {
                continue; // transmits no force this step (lagged active set)
            }
            let area = model.beads.volume[i] / l;
            let p = tk * tk.transpose() * (c * g * area / l);
            // −hθ Dᵀ𝒜(s* − σ^n): −t_k on bead k, +t_k on bead k−1.
            let corr = tk * (h * th * area * self.ds[i]);
            self.mat.diag[i] += p;
            for comp in 0..3 {
                self.rhs[3 * i + comp] -= corr[comp];
            }
            if k >= 2 && !frozen[k - 2] {
                self.mat.diag[k - 2] += p;
                self.mat.sub[i] = -p;
                for comp in 0..3 {
                    self.rhs[3 * (k - 2) + comp] += corr[comp];
                }
            } else {
                // Prescribed upstream velocity: the nozzle's at t + h, or a frozen bead's.
                let vb = if k == 1 { v0_next } else { JetModel::v(x, n, k - 1) };
                let add = p * vb;
                for comp in 0..3 {
                    self.rhs[3 * i + comp] += add[comp];
                }
            }
        }
    }
}

impl Scheme<JetModel> for ImexTheta {
    fn meta(&self) -> &'static SchemeMeta {
        match self.kind {
            ImexSolver::BlockThomas => &META,
            ImexSolver::Faer => &META_FAER,
        }
    }

    fn drift_evals_per_step(&self) -> usize {
        1
    }

    fn step(&mut self, model: &JetModel, t: f64, h: f64, x: &mut [f64], dw: &[f64], _dz: &[f64]) {
        let n = self.n;
        if model.n() != n || x.len() != 7 * n {
            self.failure = Some(Error::invalid("imex", model.n(), format!("the scheme was built for {n} beads; rebuild it when the bead set changes")));
            return;
        }
        self.assemble(model, t, h, x, dw);
        let ok = match &mut self.solver {
            Solver::Block(s) => s.factor(&self.mat).map_err(Some),
            Solver::Faer(s) => s.factor(&self.mat).map_err(|_| None),
        };
        if let Err(block) = ok {
            let at = block.map_or_else(|| "some bead".to_string(), |k| format!("bead id {}", model.beads.id[k]));
            self.failure = Some(Error::invalid(
                "imex",
                at,
                format!(
                    "the implicit matrix S = M + βθ²h²Σκ d dᵀ is not positive definite in the step from t = {t:e} (h = {h:e}): a non-finite or degenerate geometry (coincident beads?)"
                ),
            ));
            return;
        }
        match &mut self.solver {
            Solver::Block(s) => s.solve_in_place(&mut self.rhs),
            Solver::Faer(s) => s.solve_in_place(&mut self.rhs),
        }
        let th = self.theta;
        let frozen = &model.beads.frozen;
        for i in 0..n {
            if frozen[i] {
                continue;
            }
            for comp in 0..3 {
                let (ir, iv) = (3 * i + comp, 3 * n + 3 * i + comp);
                let vnew = self.rhs[3 * i + comp];
                x[ir] += h * (th * vnew + (1.0 - th) * x[iv]);
                x[iv] = vnew;
            }
        }
        if model.terms.stress_law() != Some(StressModel::Maxwell) {
            return;
        }
        let g = model.material.elastic_modulus;
        let beta = 1.0 / (1.0 + th * h / model.derived.tau);
        let v0_next = model.nozzle.velocity(t + h);
        for k in 1..=n {
            let i = k - 1;
            if frozen[i] {
                continue;
            }
            let up = if k == 1 { v0_next } else { JetModel::v(x, n, k - 1) };
            let ldot = (JetModel::v(x, n, k) - up).dot(&self.tan[i]);
            x[6 * n + i] += self.ds[i] + beta * th * h * g * ldot / self.len[i];
        }
    }

    fn take_failure(&mut self) -> Option<Error> {
        self.failure.take()
    }
}
