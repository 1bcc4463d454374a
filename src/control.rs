//! The step-controller role: proposes the next step end and accepts or rejects a step.
//!
//! A controller sees only times, the states before and after a step and the scheme's error
//! estimate; it never sees the model or the noise. Adaptive controllers (PI on an embedded
//! or step-doubling estimate) plug in here without touching schemes or the solve loop.
//!
//! - [`ConstantStep`]: fixed steps on the lattice `t0 + n h`.
//! - [`PiController`]: the PI controller of methods.md §2.3 on the weighted RMS error norm
//!   of §2.2 ([`ErrorNorm`], absolute and relative tolerances per block of components), with
//!   the SDE initial-step rule [`initial_step`], growth/shrink limits, `h_min` (a clear
//!   [`Error::StepSizeTooSmall`] instead of a hang) and `h_max(tol) → 0`.
//!
//! Rejected steps are retried on the same Brownian path: the retry asks the path for the
//! shorter interval, and a [`crate::brownian::BridgedTree`] answers it with the exact bridge
//! inside what the rejected attempt revealed (methods.md §2.4). Nothing here draws noise.

use crate::error::Error;
use crate::sde::{Diffusion, Sde};

/// The step-controller role.
///
/// A controller proposes where each step ends and judges it. A user controller that halves
/// its step after every step and never rejects, run through the one loop:
///
/// ```
/// use jetsde::brownian::{BridgedTree, TreeSpec};
/// use jetsde::catalogue::{TestProblem, ou::Ou};
/// use jetsde::control::StepController;
/// use jetsde::observe::NoObserver;
/// use jetsde::scheme::{self, SchemeName};
/// use jetsde::solve::{SolveOptions, Workspace, solve};
///
/// struct Halving { h: f64 }
/// impl StepController for Halving {
///     fn reset(&mut self, _t0: f64, _t_end: f64) { self.h = 0.25; }
///     fn propose(&mut self, t: f64) -> f64 { t + self.h }
///     fn judge(&mut self, _t: f64, _tn: f64, _x0: &[f64], _x1: &[f64], _e: Option<&[f64]>) -> bool {
///         self.h = (0.5 * self.h).max(1e-3);
///         true
///     }
///     fn may_reject(&self) -> bool { false }
/// }
///
/// let p = Ou::standard();
/// let mut sch = scheme::build(&p, SchemeName::Em, "ou").unwrap();
/// // Steps fall between lattice points: the path store answers any time exactly.
/// let mut path = BridgedTree::new(TreeSpec { t0: 0.0, t1: 1.0, roots: 1, depth: 4 }, 7, &[0]).unwrap();
/// let mut x = p.x0();
/// let st = solve(&p, sch.as_mut(), &mut path, &mut Halving { h: 0.0 }, &mut NoObserver,
///                &mut Workspace::for_model(&p), &mut x, 0.0, 1.0, SolveOptions::default()).unwrap();
/// assert!(st.accepted > 8 && x[0].is_finite());
/// ```
pub trait StepController: Send {
    /// Start a new solve on `[t0, t_end]`.
    fn reset(&mut self, t0: f64, t_end: f64);

    /// Proposed end of the step that starts at `t`.
    fn propose(&mut self, t: f64) -> f64;

    /// Judge an attempted step `[t, t_next]` from `x0` to `x1` with the scheme's error
    /// estimate (if any). `true` accepts it.
    fn judge(&mut self, t: f64, t_next: f64, x0: &[f64], x1: &[f64], estimate: Option<&[f64]>) -> bool;

    /// Whether this controller can reject steps (the solve loop then keeps a copy of the
    /// state before each step).
    fn may_reject(&self) -> bool;

    /// An error that must stop the solve, taken (a second call gives `None`). The solve loop
    /// asks after every [`judge`](Self::judge); an adaptive controller reports here that the
    /// step it needs is below its `h_min` ([`Error::StepSizeTooSmall`]). `None` by default.
    fn take_failure(&mut self) -> Option<Error> {
        None
    }

    /// The scheme's step `[t, t_next]` failed (a Newton failure). `true` asks the loop to
    /// restore the state and retry with the shorter step this controller will propose next;
    /// `false` (the default) stops the solve with the scheme's error.
    fn retry_failed(&mut self, _t: f64, _t_next: f64) -> bool {
        false
    }

    /// The error norm the initial-step rule ([`initial_step`]) should use, if this controller
    /// wants the solve loop to compute its first step from the model (`None` by default and
    /// when a first step was given).
    fn initial_step_norm(&self) -> Option<&ErrorNorm> {
        None
    }

    /// The first step computed by the solve loop with [`initial_step`].
    fn set_initial_step(&mut self, _h: f64) {}

    /// The step length the scheme is given for the step `[t, t_next]` this controller
    /// proposed (not shortened by the loop): `t_next − t` by default. A lattice controller
    /// ([`ConstantStep::lattice`]) gives its `h` exactly, as JETSPIN does (`t_n = n·Δt`, every
    /// step of length `Δt`), where `t_next − t` differs from `h` in the last bits.
    fn step_length(&self, t: f64, t_next: f64) -> f64 {
        t_next - t
    }

    /// The number of steps of a lattice controller ([`ConstantStep::lattice`]) from `t0` to
    /// `t_end`: `round((t_end − t0)/h)`, JETSPIN's step count. The loop then takes exactly
    /// that many steps on the lattice, never shortened by the end or an output time (an
    /// observer samples at lattice points). `None` (the default): steps end at `t_end` exactly.
    fn lattice_steps(&self, _t0: f64, _t_end: f64) -> Option<u64> {
        None
    }

    /// The end of the step from `t` that [`propose`](Self::propose) would give, without
    /// changing the controller, if it is known in advance (fixed steps). The loop uses it to
    /// prefetch the next step's increments ([`crate::brownian::Prefetch`]). `None` by default.
    fn peek(&self, _t: f64) -> Option<f64> {
        None
    }

    /// The state's dimension changed to `dim` at `t` (an event resized it). An error-norm
    /// controller rebuilds its norm for the new layout and forgets its error memory; the
    /// step size carries over. Nothing by default.
    fn resize(&mut self, _t: f64, _dim: usize) -> Result<(), Error> {
        Ok(())
    }
}

/// Fixed step `h`. Step ends are computed as `t0 + n·h` from the step index, not by
/// accumulation, so they land exactly on the lattice of a Brownian tree or grid.
#[derive(Debug, Clone)]
pub struct ConstantStep {
    h: f64,
    t0: f64,
    lattice: bool,
}

impl ConstantStep {
    /// Fixed step `h > 0`; the scheme is given `t_{n+1} − t_n`.
    pub fn new(h: f64) -> Self {
        ConstantStep { h, t0: 0.0, lattice: false }
    }

    /// Fixed step `h > 0` on the lattice `t0 + n·h` with every step of length exactly `h`
    /// ([`StepController::step_length`]), `round((t_end − t0)/h)` of them
    /// ([`StepController::lattice_steps`]): JETSPIN's convention (`nstep = time/Δt`), which
    /// the jet's fixed-step runs keep (their results are those of the jet's earlier loop bit
    /// for bit). Its steps are never cut, so a grid path with one cell per step answers
    /// every one of them.
    pub fn lattice(h: f64) -> Self {
        ConstantStep { h, t0: 0.0, lattice: true }
    }

    /// The step.
    pub fn h(&self) -> f64 {
        self.h
    }

    /// The lattice point after `t`, `t0 + (n + 1)·h` from the step index `n` of `t`.
    fn next_point(&self, t: f64) -> f64 {
        let n = ((t - self.t0) / self.h + 1e-6).floor();
        self.t0 + (n + 1.0) * self.h
    }
}

impl StepController for ConstantStep {
    fn reset(&mut self, t0: f64, _t_end: f64) {
        self.t0 = t0;
    }
    fn propose(&mut self, t: f64) -> f64 {
        self.next_point(t)
    }
    fn judge(&mut self, _t: f64, _tn: f64, _x0: &[f64], _x1: &[f64], _e: Option<&[f64]>) -> bool {
        true
    }
    fn may_reject(&self) -> bool {
        false
    }
    fn step_length(&self, t: f64, t_next: f64) -> f64 {
        if self.lattice { self.h } else { t_next - t }
    }
    fn lattice_steps(&self, t0: f64, t_end: f64) -> Option<u64> {
        self.lattice.then(|| ((t_end - t0) / self.h).round().max(0.0) as u64)
    }
    fn peek(&self, t: f64) -> Option<f64> {
        Some(self.next_point(t))
    }
}

// ---------------------------------------------------------------------------------------------
// Error norm (methods.md §2.2)
// ---------------------------------------------------------------------------------------------

/// Tolerances of one block of state components `start .. start + len` (a block shares units:
/// positions, velocities, stresses).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ErrorBlock {
    /// Name, for messages and reports.
    pub name: String,
    /// First component.
    pub start: usize,
    /// Number of components (`usize::MAX`: to the end of the state).
    pub len: usize,
    /// Absolute tolerance, in the block's units (> 0).
    pub atol: f64,
    /// Relative tolerance (≥ 0).
    pub rtol: f64,
}

/// The weighted RMS error norm of methods.md §2.2:
/// `err = ( (1/d) Σ_i ( e_i / (atol_i + rtol_i·max(|X_{n,i}|, |X_{n+1,i}|)) )² )^{1/2}`,
/// with `atol_i`, `rtol_i` those of the block containing component `i`. A step is accepted
/// if `err ≤ 1`.
///
/// *Meaning*: the tolerances bound the per-step local error of the lower-order companion in
/// this norm, not the global error. For E1 (`err ∝ h^{3/2}`) the step is `h ∝ tol^{2/3}` and
/// the global strong error of the order-1.5 solution scales like `tol` (measured by the
/// calibration curves of the adaptive work–precision study).
///
/// A model with components in different units declares one block per unit (e.g. the jet's
/// positions, velocities and stresses, with `atol_r = 1e-3 l_step`, `atol_v = 1e-3 v_s`,
/// `atol_σ = 1e-3 G` as starting points); the default is one block over the whole state.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ErrorNorm {
    blocks: Vec<ErrorBlock>,
}

impl ErrorNorm {
    /// One block over the whole state.
    pub fn uniform(atol: f64, rtol: f64) -> Result<Self, Error> {
        Self::from_blocks(vec![ErrorBlock {
            name: "state".into(),
            start: 0,
            len: usize::MAX,
            atol,
            rtol,
        }])
    }

    /// One block over the whole state with `atol = rtol = tol` (the catalogue's convention:
    /// its states are of order one).
    pub fn tol(tol: f64) -> Result<Self, Error> {
        Self::uniform(tol, tol)
    }

    /// Blocks given explicitly. They must not overlap; components covered by no block are an
    /// error when the norm is used on a state ([`ErrorNorm::check_dim`]).
    pub fn from_blocks(mut blocks: Vec<ErrorBlock>) -> Result<Self, Error> {
        if blocks.is_empty() {
            return Err(Error::invalid("error norm", "no blocks", "give at least one block of components"));
        }
        for b in &blocks {
            if !(b.atol > 0.0 && b.atol.is_finite()) {
                return Err(Error::invalid(format!("atol of block `{}`", b.name), b.atol, "must be a positive finite tolerance"));
            }
            if !(b.rtol >= 0.0 && b.rtol.is_finite()) {
                return Err(Error::invalid(format!("rtol of block `{}`", b.name), b.rtol, "must be a finite tolerance ≥ 0"));
            }
            if b.len == 0 {
                return Err(Error::invalid(format!("length of block `{}`", b.name), 0, "a block needs at least one component"));
            }
        }
        blocks.sort_by_key(|b| b.start);
        for w in blocks.windows(2) {
            if w[0].start.saturating_add(w[0].len) > w[1].start {
                return Err(Error::invalid(
                    "error blocks",
                    format!("`{}` and `{}`", w[0].name, w[1].name),
                    "overlap; each component belongs to one block",
                ));
            }
        }
        Ok(ErrorNorm { blocks })
    }

    /// The blocks, by start.
    pub fn blocks(&self) -> &[ErrorBlock] {
        &self.blocks
    }

    /// Every tolerance multiplied by `f` (a tolerance ladder keeps the blocks' proportions).
    pub fn scaled(&self, f: f64) -> Self {
        let mut n = self.clone();
        for b in &mut n.blocks {
            b.atol *= f;
            b.rtol *= f;
        }
        n
    }

    /// The largest tolerance of any block, `max(atol, rtol)`: the "tol" of the `h_max(tol)`
    /// rule.
    pub fn max_tol(&self) -> f64 {
        self.blocks.iter().map(|b| b.atol.max(b.rtol)).fold(0.0, f64::max)
    }

    /// `Ok` if the blocks cover exactly the components `0 .. d`.
    pub fn check_dim(&self, d: usize) -> Result<(), Error> {
        let mut next = 0usize;
        for b in &self.blocks {
            if b.start != next {
                return Err(Error::invalid(
                    "error blocks",
                    format!("component {next}"),
                    format!("is in no block (state dimension {d}); blocks must cover every component"),
                ));
            }
            next = b.start.saturating_add(b.len).min(d);
            if next >= d {
                return Ok(());
            }
        }
        Err(Error::invalid(
            "error blocks",
            format!("components {next}..{d}"),
            "are in no block; blocks must cover every component",
        ))
    }

    /// Weight `atol_i + rtol_i·s_i` of every component, written into `out`, with `s` the
    /// per-component scale (e.g. `max(|X_n|, |X_{n+1}|)`).
    fn for_each(&self, d: usize, mut f: impl FnMut(usize, f64, f64)) {
        for b in &self.blocks {
            let end = b.start.saturating_add(b.len).min(d);
            for i in b.start.min(d)..end {
                f(i, b.atol, b.rtol);
            }
        }
    }

    /// The norm of the estimate `e` of a step from `x0` to `x1` (all length `d`). Non-finite
    /// inputs give `+∞` (a step that blew up is rejected, never accepted).
    pub fn norm(&self, e: &[f64], x0: &[f64], x1: &[f64]) -> f64 {
        let d = e.len();
        if d == 0 {
            return 0.0;
        }
        let mut acc = 0.0;
        self.for_each(d, |i, atol, rtol| {
            let s = atol + rtol * x0[i].abs().max(x1[i].abs());
            let r = e[i] / s;
            acc += r * r;
        });
        let err = (acc / d as f64).sqrt();
        if err.is_nan() { f64::INFINITY } else { err }
    }

    /// The same RMS norm of a vector `v` with weights taken at a single state `x`.
    fn norm_at(&self, v: &[f64], x: &[f64]) -> f64 {
        self.norm(v, x, x)
    }
}

// ---------------------------------------------------------------------------------------------
// Initial step (SDE version of the Hairer–Nørsett–Wanner starting-step rule)
// ---------------------------------------------------------------------------------------------

/// Scratch of [`initial_step`] (built once with the workspace, so the rule does not allocate).
#[derive(Debug, Clone, Default)]
pub struct InitialStepScratch {
    a0: Vec<f64>,
    a1: Vec<f64>,
    y: Vec<f64>,
    bw: Vec<f64>,
    ones: Vec<f64>,
}

impl InitialStepScratch {
    /// `(d, m)` these buffers are for.
    pub fn dim(&self) -> (usize, usize) {
        (self.a0.len(), self.ones.len())
    }

    /// Buffers for state dimension `d` and `m` Wiener components.
    pub fn new(d: usize, m: usize) -> Self {
        InitialStepScratch {
            a0: vec![0.0; d],
            a1: vec![0.0; d],
            y: vec![0.0; d],
            bw: vec![0.0; d],
            ones: vec![1.0; m],
        }
    }
}

/// Drift evaluations made by [`initial_step`].
pub const INITIAL_STEP_DRIFT_EVALS: u64 = 3;

/// The SDE initial-step rule: a first step `h₀` at which the E1 error estimate is about
/// half the tolerance, from three drift evaluations and one diffusion application at `x0`.
///
/// The E1 estimate of every strong-1.5 scheme is `e ≈ J_a B ΔZ + ½ L⁰a h²` (methods.md §2.1),
/// with `ΔZ ~ N(0, h³/3)`. In the weighted norm `‖·‖` of `norm` at `x0` (tolerances inside
/// the weights):
/// - `g = ‖J_a B 1‖` by a forward difference along `B 1 = Σ_j b^j` (the noise directions
///   summed; equal to the Frobenius size `‖J_a B‖` when the columns act on different
///   components, as for the jet), with a perturbation of one tolerance unit;
/// - `c = ‖L⁰a‖ ≈ ‖(a(t₀ + ε, x₀ + ε a) − a)/ε‖` (the drift's rate of change along the flow,
///   its explicit time dependence included), with `ε = min(1/‖a‖, 10⁻³·span)`;
/// - the model `err(h) ≈ g h^{3/2}/√3 + ½ c h²` is 1 at `h_Z = (√3/g)^{2/3}` (noise term alone)
///   and `h_D = (2/c)^{1/2}` (drift term alone), and the rule takes
///   `h₀ = ½ min(h_Z, h_D, span)`; with both terms zero (constant drift) it takes the span.
///
/// It is the analogue of Hairer, Nørsett & Wanner's starting-step algorithm (Solving ODEs I,
/// §II.4) with the SDE's leading local-error terms in place of `h^{p+1} y^{(p+1)}`. It is a
/// first guess: a too-large `h₀` is rejected and retried on the same path at no statistical
/// cost. The caller clamps it to `[h_min, h_max]`.
pub fn initial_step<M: Sde>(model: &M, t0: f64, span: f64, x0: &[f64], norm: &ErrorNorm, s: &mut InitialStepScratch) -> f64 {
    let d = x0.len();
    if s.a0.len() != d || s.ones.len() != model.diffusion().noise_dim() {
        *s = InitialStepScratch::new(d, model.diffusion().noise_dim());
    }
    model.drift(t0, x0, &mut s.a0);
    s.bw.fill(0.0);
    model.diffusion().apply(t0, x0, &s.ones, &mut s.bw);
    let da = norm.norm_at(&s.a0, x0);
    let db = norm.norm_at(&s.bw, x0);
    // g = ‖J_a B 1‖ (units of the norm per time^{3/2}).
    let g = if db > 0.0 && db.is_finite() {
        let eps = 1.0 / db;
        for i in 0..d {
            s.y[i] = x0[i] + eps * s.bw[i];
        }
        model.drift(t0, &s.y, &mut s.a1);
        for i in 0..d {
            s.a1[i] -= s.a0[i];
        }
        norm.norm_at(&s.a1, x0) / eps
    } else {
        0.0
    };
    // c = ‖L⁰a‖ ≈ ‖da/dt along the drift flow‖ (per time²).
    let eps = if da > 0.0 && da.is_finite() { (1.0 / da).min(1e-3 * span) } else { 1e-3 * span };
    for i in 0..d {
        s.y[i] = x0[i] + eps * s.a0[i];
    }
    model.drift(t0 + eps, &s.y, &mut s.a1);
    for i in 0..d {
        s.a1[i] -= s.a0[i];
    }
    let c = norm.norm_at(&s.a1, x0) / eps;
    let hz = if g > 0.0 && g.is_finite() { (3f64.sqrt() / g).powf(2.0 / 3.0) } else { f64::INFINITY };
    let hd = if c > 0.0 && c.is_finite() { (2.0 / c).sqrt() } else { f64::INFINITY };
    let h = 0.5 * hz.min(hd);
    if h.is_finite() && h > 0.0 { h.min(span) } else { span }
}

// ---------------------------------------------------------------------------------------------
// PI controller (methods.md §2.3)
// ---------------------------------------------------------------------------------------------

/// What the controller does when a step at `h_min` is still rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum AtHMin {
    /// Stop with [`Error::StepSizeTooSmall`] (the default: the tolerance cannot be met).
    Error,
    /// Accept the step and count it ([`PiCounters::forced`]); methods.md §2.3's "accept and
    /// log a warning" — the caller reports the count.
    Accept,
}

/// The largest step allowed.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum HMax {
    /// `h_max = span` (no limit beyond the interval).
    Span,
    /// A fixed `h_max`.
    Fixed(f64),
    /// `h_max = c·span·tol^{2/3}` (capped at the span) with `tol` = [`ErrorNorm::max_tol`]:
    /// `h_max → 0` as `tol → 0`, which makes every adaptive mesh converge pathwise for
    /// additive noise (Doss–Sussmann; methods.md §2.2). The exponent matches E1's
    /// `h ∝ tol^{2/3}`, so with `c` of a few the limit binds only where the estimate is
    /// unusually small (e.g. near an equilibrium of the drift).
    TolPower(f64),
}

/// Settings of the PI controller (defaults from methods.md §2.3, following SciML's SDE
/// settings).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PiConfig {
    /// Error exponent `q` (`err ∝ h^q`): 1.5 for E1 and E3.
    pub q: f64,
    /// Proportional weight: `k1 = beta1/q` (0.7).
    pub beta1: f64,
    /// Integral weight: `k2 = beta2/q` (0.4).
    pub beta2: f64,
    /// Safety factor `f_s` (0.9).
    pub safety: f64,
    /// Largest growth per step `f_max` (9/8: conservative, as the random part of `err`
    /// fluctuates from step to step and fast growth causes rejection cascades).
    pub f_max: f64,
    /// Largest shrink per step `f_min` (1/5; at most 0.9).
    pub f_min: f64,
    /// Floor of `err_{n−1}` in the PI term (1e-4).
    pub err_floor: f64,
    /// Smallest step, as a fraction of the span (1e-12: methods.md §5.7 warns against
    /// steps where finite differences lose their digits).
    pub h_min_rel: f64,
    /// Largest step.
    pub h_max: HMax,
    /// First step; `None` = the initial-step rule [`initial_step`].
    pub h0: Option<f64>,
    /// Behaviour at `h_min`.
    pub at_h_min: AtHMin,
}

impl Default for PiConfig {
    fn default() -> Self {
        PiConfig {
            q: 1.5,
            beta1: 0.7,
            beta2: 0.4,
            safety: 0.9,
            f_max: 9.0 / 8.0,
            f_min: 0.2,
            err_floor: 1e-4,
            h_min_rel: 1e-12,
            h_max: HMax::TolPower(4.0),
            h0: None,
            at_h_min: AtHMin::Error,
        }
    }
}

impl PiConfig {
    /// `Ok` if every setting is in range.
    pub fn validate(&self) -> Result<(), Error> {
        let pos = |k: &str, v: f64| {
            if v > 0.0 && v.is_finite() { Ok(()) } else { Err(Error::invalid(k, v, "must be a positive finite number")) }
        };
        pos("q", self.q)?;
        pos("beta1", self.beta1)?;
        if !(self.beta2 >= 0.0 && self.beta2.is_finite()) {
            return Err(Error::invalid("beta2", self.beta2, "must be a finite number ≥ 0"));
        }
        if !(self.safety > 0.0 && self.safety <= 1.0) {
            return Err(Error::invalid("safety", self.safety, "must be in (0, 1]"));
        }
        if !(self.f_max >= 1.0 && self.f_max.is_finite()) {
            return Err(Error::invalid("f_max", self.f_max, "must be a finite factor ≥ 1"));
        }
        if !(self.f_min > 0.0 && self.f_min <= REJECT_SHRINK_MIN) {
            return Err(Error::invalid("f_min", self.f_min, "must be in (0, 0.9] (a rejected step is retried at least 10 % shorter)"));
        }
        pos("err_floor", self.err_floor)?;
        if !(self.h_min_rel > 0.0 && self.h_min_rel < 1.0) {
            return Err(Error::invalid("h_min (relative to the span)", self.h_min_rel, "must be in (0, 1)"));
        }
        match self.h_max {
            HMax::Span => {}
            HMax::Fixed(h) => pos("h_max", h)?,
            HMax::TolPower(c) => pos("h_max coefficient", c)?,
        }
        if let Some(h) = self.h0 {
            pos("h0", h)?;
        }
        Ok(())
    }
}

/// Counters of the last solve of a [`PiController`].
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct PiCounters {
    /// Accepted steps.
    pub accepted: u64,
    /// Rejected steps (error above tolerance, or a failed implicit step retried).
    pub rejected: u64,
    /// Steps accepted at `h_min` with an error above tolerance ([`AtHMin::Accept`]).
    pub forced: u64,
    /// Smallest accepted step.
    pub h_smallest: f64,
    /// Largest accepted step.
    pub h_largest: f64,
    /// First step tried.
    pub h_first: f64,
}

/// Largest step factor after a rejection (a retry is at least 10 % shorter).
const REJECT_SHRINK_MIN: f64 = 0.9;

/// The PI step-size controller of methods.md §2.3 on the error norm of §2.2.
///
/// After an accepted step with error `err_n ≤ 1`:
/// `h_new = h·min(f_max, max(f_min, f_s·err_n^{−k1}·err_{n−1}^{k2}))`, `k1 = β₁/q`,
/// `k2 = β₂/q`, `err_{n−1}` floored at `err_floor` (and no growth on the step right after a
/// rejection, the usual guard against reject–accept oscillation).
/// After a rejection: `h_new = h·max(f_min, min(0.9, f_s·err^{−1/q}))`, with no PI memory
/// (the 0.9 keeps a retry at least 10 % shorter whatever `f_s`).
/// Steps are clamped to `[h_min, h_max]`. A rejected step at `h_min` ends the solve with
/// [`Error::StepSizeTooSmall`] (or is accepted and counted, [`AtHMin::Accept`]). A step cut
/// short by an output time or the end bases the next step on the proposal, not on the cut.
///
/// The controller never sees the noise. With a [`crate::brownian::BridgedTree`] a rejected
/// step is retried on the exact bridge of the same `(ΔW, ΔZ)`, so the path stays one
/// Brownian motion whatever the decisions (methods.md §2.4).
#[derive(Debug)]
pub struct PiController {
    norm: ErrorNorm,
    cfg: PiConfig,
    t_end: f64,
    h_min: f64,
    h_max: f64,
    h: f64,
    h0: Option<f64>,
    err_prev: f64,
    proposed: f64,
    after_reject: bool,
    failure: Option<Error>,
    counters: PiCounters,
    relayout: Option<Relayout>,
}

/// How a [`PiController`] builds its error norm for a state of a new dimension.
struct Relayout(Box<dyn Fn(usize) -> Result<ErrorNorm, Error> + Send>);

impl std::fmt::Debug for Relayout {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Relayout(..)")
    }
}

impl PiController {
    /// Controller on `norm` with settings `cfg`.
    pub fn new(norm: ErrorNorm, cfg: PiConfig) -> Result<Self, Error> {
        cfg.validate()?;
        Ok(PiController {
            norm,
            cfg,
            t_end: f64::NAN,
            h_min: f64::NAN,
            h_max: f64::NAN,
            h: f64::NAN,
            h0: cfg.h0,
            err_prev: 1.0,
            proposed: f64::NAN,
            after_reject: false,
            failure: None,
            counters: PiCounters::default(),
            relayout: None,
        })
    }

    /// The same controller, building its norm with `norm_for(dim)` when an event resizes the
    /// state ([`StepController::resize`]); without it a resize keeps the norm, which suits
    /// norms whose one block runs to the end of the state ([`ErrorNorm::uniform`]).
    pub fn with_relayout(mut self, norm_for: impl Fn(usize) -> Result<ErrorNorm, Error> + Send + 'static) -> Self {
        self.relayout = Some(Relayout(Box::new(norm_for)));
        self
    }

    /// Default settings with `atol = rtol = tol` on one block.
    pub fn with_tol(tol: f64) -> Result<Self, Error> {
        if !(tol > 0.0 && tol.is_finite()) {
            return Err(Error::invalid("tol", tol, "must be a positive finite tolerance, e.g. 1e-3"));
        }
        Self::new(ErrorNorm::tol(tol)?, PiConfig::default())
    }

    /// The norm.
    pub fn norm(&self) -> &ErrorNorm {
        &self.norm
    }

    /// The settings.
    pub fn config(&self) -> &PiConfig {
        &self.cfg
    }

    /// Counters of the current (or last) solve.
    pub fn counters(&self) -> PiCounters {
        self.counters
    }

    /// `[h_min, h_max]` of the current solve.
    pub fn limits(&self) -> (f64, f64) {
        (self.h_min, self.h_max)
    }

    fn clamp(&self, h: f64) -> f64 {
        h.max(self.h_min).min(self.h_max)
    }
}

impl StepController for PiController {
    fn reset(&mut self, t0: f64, t_end: f64) {
        let span = t_end - t0;
        self.t_end = t_end;
        // h_min also stays above the float resolution at t_end, so that t + h ≠ t.
        self.h_min = (self.cfg.h_min_rel * span).max(64.0 * f64::EPSILON * t_end.abs().max(t0.abs()));
        self.h_max = match self.cfg.h_max {
            HMax::Span => span,
            HMax::Fixed(h) => h.min(span),
            HMax::TolPower(c) => (c * span * self.norm.max_tol().powf(2.0 / 3.0)).min(span),
        }
        .max(self.h_min);
        self.h0 = self.cfg.h0;
        self.h = self.clamp(self.h0.unwrap_or(self.h_max));
        self.err_prev = 1.0;
        self.proposed = f64::NAN;
        self.after_reject = false;
        self.failure = None;
        self.counters = PiCounters {
            h_smallest: f64::INFINITY,
            h_largest: 0.0,
            h_first: self.h,
            ..PiCounters::default()
        };
    }

    fn propose(&mut self, t: f64) -> f64 {
        let h = self.h;
        // A remainder below 1 % of the step is absorbed rather than left as a sliver step.
        let tn = if self.t_end - (t + h) < 0.01 * h { self.t_end.max(t + h) } else { t + h };
        self.proposed = tn;
        tn
    }

    fn judge(&mut self, t: f64, t_next: f64, x0: &[f64], x1: &[f64], estimate: Option<&[f64]>) -> bool {
        let h = t_next - t;
        let Some(e) = estimate else {
            self.failure = Some(Error::invalid(
                "error estimate",
                "none",
                "the scheme gives no local error estimate; wrap it in step doubling (estimator `doubling`)",
            ));
            return false;
        };
        let err = self.norm.norm(e, x0, x1);
        let c = &self.cfg;
        // A step shortened by an output time or the end: base the next one on the proposal.
        let base = if t_next < self.proposed - 1e-12 * h.abs() { self.proposed - t } else { h };
        if err <= 1.0 {
            let fac = if err > 0.0 {
                c.safety * err.powf(-c.beta1 / c.q) * self.err_prev.max(c.err_floor).powf(c.beta2 / c.q)
            } else {
                c.f_max
            };
            let mut fac = fac.clamp(c.f_min, c.f_max);
            if self.after_reject {
                fac = fac.min(1.0);
            }
            self.err_prev = err.max(c.err_floor);
            self.after_reject = false;
            self.h = self.clamp(base * fac);
            self.counters.accepted += 1;
            self.counters.h_smallest = self.counters.h_smallest.min(h);
            self.counters.h_largest = self.counters.h_largest.max(h);
            return true;
        }
        // At least 10 % shorter: with f_s close to 1 and err just above 1 the retry would
        // otherwise creep down by tiny factors, each attempt rejected again.
        let fac = if err.is_finite() { (c.safety * err.powf(-1.0 / c.q)).clamp(c.f_min, REJECT_SHRINK_MIN) } else { c.f_min };
        let wanted = h * fac;
        if h <= self.h_min * (1.0 + 1e-9) {
            match c.at_h_min {
                AtHMin::Error => {
                    self.failure = Some(Error::StepSizeTooSmall { t, h: wanted });
                    self.counters.rejected += 1;
                    return false;
                }
                AtHMin::Accept if err.is_finite() => {
                    self.counters.forced += 1;
                    self.counters.accepted += 1;
                    self.counters.h_smallest = self.counters.h_smallest.min(h);
                    self.counters.h_largest = self.counters.h_largest.max(h);
                    self.err_prev = 1.0;
                    self.after_reject = false;
                    self.h = self.h_min;
                    return true;
                }
                AtHMin::Accept => {
                    // A non-finite step cannot be accepted, not even at h_min.
                    self.failure = Some(Error::StepSizeTooSmall { t, h: wanted });
                    self.counters.rejected += 1;
                    return false;
                }
            }
        }
        self.h = self.clamp(wanted);
        self.after_reject = true;
        self.counters.rejected += 1;
        false
    }

    fn may_reject(&self) -> bool {
        true
    }

    fn take_failure(&mut self) -> Option<Error> {
        self.failure.take()
    }

    fn retry_failed(&mut self, t: f64, t_next: f64) -> bool {
        let h = t_next - t;
        if h <= self.h_min * (1.0 + 1e-9) {
            return false;
        }
        self.h = self.clamp(h * self.cfg.f_min);
        self.after_reject = true;
        self.counters.rejected += 1;
        true
    }

    fn initial_step_norm(&self) -> Option<&ErrorNorm> {
        if self.h0.is_some() { None } else { Some(&self.norm) }
    }

    fn set_initial_step(&mut self, h: f64) {
        self.h = self.clamp(h);
        self.counters.h_first = self.h;
    }

    /// A new norm for the new layout (if the controller has a relayout), the PI memory and
    /// `[h_min, h_max]` reset on the remaining span `[t, t_end]` as at the start of a solve,
    /// and the step it would have proposed next kept as the first one. Counters carry on.
    fn resize(&mut self, t: f64, dim: usize) -> Result<(), Error> {
        let h_next = self.propose(t) - t;
        if let Some(f) = &self.relayout {
            self.norm = (f.0)(dim)?;
        }
        let counters = self.counters;
        self.reset(t, self.t_end);
        self.set_initial_step(h_next);
        self.counters = counters;
        Ok(())
    }
}
