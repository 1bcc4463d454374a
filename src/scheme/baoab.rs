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
//! **Without a kinetic split** (models that do not implement it) the whole drift is the D
//! flow, advanced by the explicit midpoint rule: `D(h/2) N(h) D(h/2)`, a Strang splitting of
//! drift and noise (strong 1 / weak 2 for additive noise, order 2 on ODEs, 4 drift
//! evaluations per step). It is there so that the scheme runs on every additive problem; it
//! has none of the stiffness benefits of an exact dissipative flow.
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

use super::{Scheme, SchemeMeta};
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
    drift_evals: "1 conservative-force evaluation (FSAL; 2 on a first step); 4 without a kinetic split",
    needs_dz: false,
    embedded_estimate: false,
    noise: &[NoiseKind::None, NoiseKind::Additive],
    reference: "Leimkuhler & Matthews (2013); methods.md §1.11",
};

/// BAOAB-J cache.
#[derive(Debug, Clone)]
pub struct BaoabJ {
    acc: Vec<f64>,
    x_end: Vec<f64>,
    t_end: f64,
    fsal: bool,
    a: Vec<f64>,
    xm: Vec<f64>,
    evals: usize,
}

impl BaoabJ {
    /// Cache for `model`.
    pub fn new<M: Sde>(model: &M) -> Self {
        let d = model.dim();
        BaoabJ {
            acc: vec![0.0; d],
            x_end: vec![0.0; d],
            t_end: f64::NAN,
            fsal: false,
            a: vec![0.0; d],
            xm: vec![0.0; d],
            evals: if model.kinetic().is_some() { 1 } else { 4 },
        }
    }

    /// Explicit midpoint step of the whole drift over `[t, t + s]` (the fallback D flow).
    fn midpoint<M: Sde>(&mut self, model: &M, t: f64, s: f64, x: &mut [f64]) {
        model.drift(t, x, &mut self.a);
        for i in 0..x.len() {
            self.xm[i] = x[i] + 0.5 * s * self.a[i];
        }
        model.drift(t + 0.5 * s, &self.xm, &mut self.a);
        for i in 0..x.len() {
            x[i] += s * self.a[i];
        }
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
            self.midpoint(model, t, half, x);
            b.add_scaled(dw, 1.0, x);
            self.midpoint(model, t + half, half, x);
            self.evals = 4;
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
        b.add_scaled(dw, 1.0, x);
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
}
