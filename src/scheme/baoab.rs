//! BAOAB-J: the Langevin splitting BAOAB (Leimkuhler & Matthews 2013) adapted to a kinetic
//! model with a nonlinear dissipative flow (methods.md §1.11), for additive noise.
//!
//! # Update
//! With the model's [`crate::sde::KineticSplit`] (conservative part `a_B`, kinematic flow
//! `A`, dissipative flow `D`) and `N: x += BΔW`:
//! `B(h/2) · A(h/2) · D(h/2) · N(h) · D(h/2) · A(h/2) · B(h/2)`, where
//! `B(s): x += s·a_B(x)`. The O step of BAOAB is the Strang sub-splitting `D(h/2) N(h) D(h/2)`
//! with the model's exact dissipative flow — for the drag law `−γ|u|^{0.19}u` that is
//! `u(s) = sgn(u₀)(|u₀|^{−0.19} + 0.19γs)^{−1/0.19}`, which preserves sign, contracts and
//! needs no derivative of `|u|^{0.19}`. `a_B` does not depend on what B and D change, so the
//! closing B of one step and the opening B of the next share one evaluation
//! (first-same-as-last; recomputed when the state or time does not continue the last step).
//! Sub-flow times: `A, D` over `[t, t + h/2]` before N and over `[t + h/2, t + h]` after it;
//! `a_B` at `t` and `t + h`.
//!
//! # Requirements
//! Additive noise and a model with a kinetic split ([`crate::sde::Sde::kinetic`]). Without
//! one the scheme is **refused** when it is built ([`crate::Error::Incompatible`], naming
//! the model): another algorithm under the name BAOAB-J (a midpoint split of the whole drift,
//! as an earlier version silently ran) would give the user something they did not ask for.
//!
//! # Orders
//! Additive noise: strong 1 (the position noise is `(h/2)bΔW` instead of `bΔZ`), weak 2
//! expected (Strang splitting of exact or second-order flows); order 2 on ODEs. The drag
//! kink may lower the weak order (methods.md §1.11: measure it).
//!
//! # Cost
//! One evaluation of `a_B` per step (two on the first step); the flows A and D are cheap and
//! model-specific. [`super::Scheme::drift_evals_per_step`] counts `a_B` evaluations (the
//! expensive, `O(N²)` Coulomb part for the jet) plus drift evaluations, for the last step.
//!
//! # Stability
//! Limited by the explicit conservative part (`hω < 2` for an oscillator). On OU with the
//! linear drag as D (the catalogue's split), `X_{n+1} = e^{x}X_n + e^{x/2}σΔW`: stable for
//! every h, OU ratio `V_h/V = x/sinh x` (→ 0: under-dispersed at large |x|).
//!
//! # Reference
//! Leimkuhler & Matthews, AMRX 2013; methods.md §1.11 (BAOAB-J, proposed there).

use super::{Scheme, SchemeMeta, Stability, StepClass};
use crate::error::{Error, Result};
use crate::sde::{AdditiveNoise, NoiseKind, Sde};

/// Metadata.
pub static META: SchemeMeta = SchemeMeta {
    name: "baoab-j",
    title: "BAOAB-J Langevin splitting (exact drag flow)",
    strong_additive: Some(1.0),
    strong_additive_linear: Some(1.0),
    strong_diagonal: None,
    strong_general: None,
    weak_additive: Some(2.0),
    weak_diagonal: None,
    weak_general: None,
    ode_order: 2.0,
    drift_evals: "1 conservative-force evaluation (FSAL; 2 on a first step)",
    needs_dz: false,
    embedded_estimate: false,
    noise: &[NoiseKind::None, NoiseKind::Additive],
    reference: "Leimkuhler & Matthews (2013); methods.md §1.11",
    param: None,
    // On the catalogue OU's split (linear drag as the exact dissipative flow):
    // X' = e^x X + e^{x/2}σΔW, so R = e^x and V_h/V = x/sinh x.
    stability: Stability {
        class: |_| StepClass::Baoab,
        factor: Some(|_, x| x.exp()),
        ms_second_moment: None,
        ou_ratio: Some(|_, x| {
            let s = x.sinh();
            if s.is_finite() { x / s } else { 0.0 }
        }),
    },
};

/// BAOAB-J cache.
#[derive(Debug, Clone)]
pub struct BaoabJ {
    acc: Vec<f64>,
    x_end: Vec<f64>,
    t_end: f64,
    fsal: bool,
    evals: usize,
    /// The model had no kinetic split at a step.
    failed: bool,
}

impl BaoabJ {
    /// Cache for `model`, or [`Error::Incompatible`] if the model has no kinetic split.
    pub fn new<M: Sde>(model: &M) -> Result<Self> {
        if model.kinetic().is_none() {
            return Err(super::incompatible(
                super::SchemeName::BaoabJ,
                "BAOAB-J needs the model's kinetic (Langevin) split of the drift, and this model has none; \
                 use sra3, sra1 or heun-weak2 for additive noise (or imex on the jet)",
            ));
        }
        let d = model.dim();
        Ok(BaoabJ { acc: vec![0.0; d], x_end: vec![0.0; d], t_end: f64::NAN, fsal: false, evals: 1, failed: false })
    }
}

impl<M> Scheme<M> for BaoabJ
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
    fn step(&mut self, model: &M, t: f64, h: f64, x: &mut [f64], dw: &[f64], _dz: &[f64]) {
        let half = 0.5 * h;
        let b = model.diffusion();
        let Some(k) = model.kinetic() else {
            // `new` refused such a model; a model whose split disappeared since is an error.
            self.failed = true;
            self.evals = 0;
            return;
        };
        self.evals = 0;
        // FSAL: a_B at the start equals the closing value of the previous step when this step
        // continues it (same time, same state: no rejection or restart in between). The time
        // test allows a few ulps: a caller's `t_{n+1} = (n+1)h` and our `t_n + h` differ in
        // the last bit on about a third of the steps, and the state equality already pins the
        // continuation (the conservative force's explicit time dependence — the nozzle point —
        // moves by ~ulp·ω over such a difference).
        let same_time = (t - self.t_end).abs() <= 8.0 * f64::EPSILON * t.abs().max(h);
        if !(self.fsal && same_time && x == &self.x_end[..]) {
            k.conservative(t, x, &mut self.acc);
            self.evals += 1;
        }
        for i in 0..x.len() {
            x[i] += half * self.acc[i];
        }
        k.advect(t, half, x);
        k.dissipate(t, half, x);
        // The noise kick at the middle of the step (where it acts), so a time-dependent B is
        // read at t + h/2; a constant B does not read t.
        b.add_scaled(t + half, dw, 1.0, x);
        k.dissipate(t + half, half, x);
        k.advect(t + half, half, x);
        k.conservative(t + h, x, &mut self.acc);
        self.evals += 1;
        for i in 0..x.len() {
            x[i] += half * self.acc[i];
        }
        self.x_end.copy_from_slice(x);
        self.t_end = t + h;
        self.fsal = true;
    }
    fn take_failure(&mut self) -> Option<Error> {
        std::mem::take(&mut self.failed).then(|| super::incompatible(super::SchemeName::BaoabJ, "the model lost its kinetic split after the scheme was built"))
    }
}
