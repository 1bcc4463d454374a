//! Newton's method for the implicit stage equation of the drift-implicit schemes, with a dense
//! faer LU in preallocated storage (no allocation per step).
//!
//! Every implicit scheme here solves, once per step,
//! `F(Y) = Y − c − γ a(t₁, Y) = 0` for `Y`, with the explicit part `c` and `γ = θh` (θ-EM,
//! θ-Milstein), `γ = h` (split-step backward Euler) or `γ = h/2` (trapezoidal 1.5). Newton:
//! `(I − γ J_a(t₁, Y_k)) δ_k = F(Y_k)`, `Y_{k+1} = Y_k − δ_k`, with the Jacobian re-evaluated
//! at every iterate (analytic from [`crate::sde::DriftJacobian`] when the model provides it,
//! else [`crate::sde::FiniteDifferenceJacobian`]).
//!
//! **Convergence test** (on the increment, as in Hairer & Wanner IV.8):
//! `max_i |δ_i| / (atol + rtol·|Y_i|) ≤ 1`. For a linear drift the first iterate is exact and
//! the second increment is round-off, so a step costs two drift evaluations. **Failure**: a
//! non-finite residual or increment (e.g. a singular `I − γJ`, or a drift that overflows), or
//! no convergence in `max_iter` iterations, gives [`NewtonFailure`], which the schemes turn
//! into [`crate::Error::NewtonFailed`] through [`super::Scheme::take_failure`].
//!
//! **Linear algebra**: `faer::linalg::lu::partial_pivoting` (`lu_in_place`, `solve_in_place`)
//! on a `d × d` `faer::Mat` and a `MemBuffer` sized once, sequential (`Par::Seq`; ensembles
//! parallelise over trajectories). For `d = 1` the solve is a division, the same arithmetic
//! without the call overhead (most catalogue problems are scalar; the stability studies run
//! millions of scalar steps).

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::lu::partial_pivoting::{factor, solve};
use faer::{Mat, MatMut, Par};

use crate::sde::{FiniteDifferenceJacobian, Sde};

/// Tolerances of the Newton iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewtonOptions {
    /// Relative tolerance on the increment.
    pub rtol: f64,
    /// Absolute tolerance on the increment, in the units of the state.
    pub atol: f64,
    /// Iteration limit (each iteration costs one drift evaluation and one Jacobian).
    pub max_iter: usize,
}

impl Default for NewtonOptions {
    /// `rtol = 1e-10`, `atol = 1e-12`, 20 iterations: far below the local errors of any step
    /// size worth running, and quadratic convergence needs ≲ 6 iterations from a predictor
    /// within the basin.
    fn default() -> Self {
        NewtonOptions {
            rtol: 1e-10,
            atol: 1e-12,
            max_iter: 20,
        }
    }
}

/// Why a Newton solve failed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewtonFailure {
    /// Iterations made.
    pub iterations: usize,
    /// `max_i |F_i(Y)|` at the last evaluated iterate (NaN if it was not finite).
    pub residual: f64,
}

/// Newton solver with all buffers allocated at construction.
pub struct Newton {
    /// Tolerances.
    pub opts: NewtonOptions,
    ay: Vec<f64>,
    r: Vec<f64>,
    jac: Vec<f64>,
    lu: Mat<f64>,
    perm: Vec<usize>,
    perm_inv: Vec<usize>,
    stack: MemBuffer,
    fd: FiniteDifferenceJacobian,
    /// Drift evaluations of the last solve.
    pub evals: usize,
    /// Iterations of the last solve.
    pub iterations: usize,
}

impl std::fmt::Debug for Newton {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Newton")
            .field("opts", &self.opts)
            .field("dim", &self.ay.len())
            .field("evals", &self.evals)
            .field("iterations", &self.iterations)
            .finish()
    }
}

impl Newton {
    /// Solver for state dimension `d`.
    pub fn new(d: usize, opts: NewtonOptions) -> Self {
        let req = StackReq::or(
            factor::lu_in_place_scratch::<usize, f64>(d, d, Par::Seq, Default::default()),
            solve::solve_in_place_scratch::<usize, f64>(d, 1, Par::Seq),
        );
        Newton {
            opts,
            ay: vec![0.0; d],
            r: vec![0.0; d],
            jac: vec![0.0; d * d],
            lu: Mat::zeros(d, d),
            perm: vec![0; d],
            perm_inv: vec![0; d],
            stack: MemBuffer::new(req),
            fd: FiniteDifferenceJacobian::new(d),
            evals: 0,
            iterations: 0,
        }
    }

    /// Solve `Y = c + γ a(t₁, Y)` in place: `y` holds the initial guess on entry and the
    /// solution on success. With `γ = 0` the answer is `c` (no evaluation).
    pub fn solve<M: Sde>(&mut self, model: &M, t1: f64, gamma: f64, c: &[f64], y: &mut [f64]) -> Result<(), NewtonFailure> {
        let d = y.len();
        self.evals = 0;
        self.iterations = 0;
        if gamma == 0.0 {
            y.copy_from_slice(c);
            return Ok(());
        }
        let mut residual = f64::NAN;
        for k in 1..=self.opts.max_iter {
            self.iterations = k;
            model.drift(t1, y, &mut self.ay);
            self.evals += 1;
            residual = 0.0;
            for i in 0..d {
                self.r[i] = y[i] - c[i] - gamma * self.ay[i];
                residual = f64::max(residual, self.r[i].abs());
            }
            if !residual.is_finite() {
                return Err(NewtonFailure { iterations: k, residual: f64::NAN });
            }
            match model.jacobian() {
                Some(j) => j.drift_jacobian(t1, y, &mut self.jac),
                None => self.evals += self.fd.eval(model, t1, y, &self.ay, &mut self.jac),
            }
            if !self.linear_solve(gamma) {
                return Err(NewtonFailure { iterations: k, residual });
            }
            let mut err = 0.0f64;
            for i in 0..d {
                y[i] -= self.r[i];
                err = err.max(self.r[i].abs() / (self.opts.atol + self.opts.rtol * y[i].abs()));
            }
            if !err.is_finite() {
                return Err(NewtonFailure { iterations: k, residual });
            }
            if err <= 1.0 {
                return Ok(());
            }
        }
        Err(NewtonFailure { iterations: self.opts.max_iter, residual })
    }

    /// `r ← (I − γ J)⁻¹ r`; false if the result is not finite (singular matrix).
    fn linear_solve(&mut self, gamma: f64) -> bool {
        let d = self.r.len();
        if d == 1 {
            self.r[0] /= 1.0 - gamma * self.jac[0];
            return self.r[0].is_finite();
        }
        for j in 0..d {
            for i in 0..d {
                let id = if i == j { 1.0 } else { 0.0 };
                self.lu[(i, j)] = id - gamma * self.jac[i * d + j];
            }
        }
        let (_, perm) = factor::lu_in_place(
            self.lu.as_mut(),
            &mut self.perm,
            &mut self.perm_inv,
            Par::Seq,
            MemStack::new(&mut self.stack),
            Default::default(),
        );
        let rhs = MatMut::from_column_major_slice_mut(&mut self.r, d, 1);
        // The factors share storage: L is the strict lower triangle (unit diagonal implied),
        // U the upper triangle with the diagonal.
        solve::solve_in_place(self.lu.as_ref(), self.lu.as_ref(), perm, rhs, Par::Seq, MemStack::new(&mut self.stack));
        self.r.iter().all(|v| v.is_finite())
    }
}
