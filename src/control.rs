//! The step-controller role: proposes the next step end and accepts or rejects a step.
//!
//! A controller sees only times, the states before and after a step and the scheme's error
//! estimate; it never sees the model or the noise. Adaptive controllers (PI on an embedded
//! or step-doubling estimate) plug in here without touching schemes or the solve loop.

/// The step-controller role.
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
}

/// Fixed step `h`. Step ends are computed as `t0 + n·h` from the step index, not by
/// accumulation, so they land exactly on the lattice of a Brownian tree or grid.
#[derive(Debug, Clone)]
pub struct ConstantStep {
    h: f64,
    t0: f64,
}

impl ConstantStep {
    /// Fixed step `h > 0`.
    pub fn new(h: f64) -> Self {
        ConstantStep { h, t0: 0.0 }
    }

    /// The step.
    pub fn h(&self) -> f64 {
        self.h
    }
}

impl StepController for ConstantStep {
    fn reset(&mut self, t0: f64, _t_end: f64) {
        self.t0 = t0;
    }
    fn propose(&mut self, t: f64) -> f64 {
        let n = ((t - self.t0) / self.h + 1e-6).floor();
        self.t0 + (n + 1.0) * self.h
    }
    fn judge(&mut self, _t: f64, _tn: f64, _x0: &[f64], _x1: &[f64], _e: Option<&[f64]>) -> bool {
        true
    }
    fn may_reject(&self) -> bool {
        false
    }
}
