//! Observers: record the solution at requested times without allocating in the step loop.
//!
//! The observer role of [`crate::solve::solve`] and [`crate::solve::solve_events`] (diffrax's
//! `SaveAt`, SciML's saving callbacks). The loop calls, in this order:
//!
//! - [`Observer::observe`] once with the initial state (the record is the events' record
//!   before any step, normally empty);
//! - per accepted step `[t0, t1]`, before the divergence check and before any event:
//!   [`Observer::step`] with both ends on one state layout (so an observer can interpolate
//!   inside the step, or check it, and stop the solve with an error);
//! - after the step's events: [`Observer::observe`] with the state at `t1` and what the events
//!   did there (`record`, the [`crate::solve::Events::Record`]; `()` without events).
//!
//! **Times.** The loop shortens a step so that it ends exactly on the next requested time
//! ([`Observer::next_time`]): a time asked for this way is *stepped onto* on the same Brownian
//! path (the path's exact bridge answers the shortened step), so the value there carries no
//! interpolation error. An observer that samples densely on an adaptive mesh may instead
//! interpolate inside [`Observer::step`] and leave the steps alone (the jet's late-window
//! sampler does: `crate::jet::record`).

use crate::error::Result;

/// The observer role, for models `M` and event records `R` (`()` when there are no events).
///
/// An observer of your own — here the running maximum of `|X|` at every accepted step,
/// without asking the loop for any particular time:
///
/// ```
/// use jetsde::brownian::{BrownianTree, TreeSpec};
/// use jetsde::control::ConstantStep;
/// use jetsde::fnsde::FnSde;
/// use jetsde::observe::Observer;
/// use jetsde::scheme::{self, SchemeName};
/// use jetsde::sde::ConstantNoise;
/// use jetsde::solve::{SolveOptions, Workspace, solve};
///
/// struct MaxAbs(f64);
/// impl<M> Observer<M> for MaxAbs {
///     fn next_time(&self) -> Option<f64> { None }
///     fn observe(&mut self, _m: &M, _t: f64, x: &[f64], _r: &()) -> jetsde::Result<()> {
///         self.0 = self.0.max(x[0].abs());
///         Ok(())
///     }
/// }
/// let ou = FnSde::new(1, |_t, x: &[f64], out: &mut [f64]| out[0] = -x[0], ConstantNoise::from_columns(&[vec![0.5]]));
/// let mut s = scheme::build(&ou, SchemeName::Sra1, "ou")?;
/// let mut path = BrownianTree::new(TreeSpec::for_step_counts(0.0, 1.0, &[100], 0)?, 1, &[0])?;
/// let (mut obs, mut x) = (MaxAbs(0.0), vec![1.0]);
/// solve(&ou, s.as_mut(), &mut path, &mut ConstantStep::new(0.01), &mut obs, &mut Workspace::for_model(&ou), &mut x, 0.0, 1.0, SolveOptions::default())?;
/// assert!(obs.0 >= 1.0); // the initial state is observed too
/// # Ok::<(), jetsde::Error>(())
/// ```
pub trait Observer<M: ?Sized, R: ?Sized = ()> {
    /// Next time at which the observer wants the state, if any (the loop ends a step there).
    fn next_time(&self) -> Option<f64>;
    /// Called with the initial state and at every accepted step end `t` after its events
    /// (whether or not `t` is a requested time). An error stops the solve.
    fn observe(&mut self, model: &M, t: f64, x: &[f64], record: &R) -> Result<()>;
    /// Called after every accepted step `[t0, t1]` from `x0` to `x1` (same model, same
    /// layout), before the divergence check and the events; an error stops the solve.
    /// The loop keeps `x0` for it only if [`Observer::wants_steps`] (or the controller or
    /// the events need it anyway). Nothing by default.
    fn step(&mut self, _model: &M, _t0: f64, _t1: f64, _x0: &[f64], _x1: &[f64]) -> Result<()> {
        Ok(())
    }
    /// Whether [`Observer::step`] needs `x0` (`false` by default).
    fn wants_steps(&self) -> bool {
        false
    }
}

/// Observes nothing.
#[derive(Debug, Default, Clone, Copy)]
pub struct NoObserver;

impl<M: ?Sized, R: ?Sized> Observer<M, R> for NoObserver {
    fn next_time(&self) -> Option<f64> {
        None
    }
    fn observe(&mut self, _model: &M, _t: f64, _x: &[f64], _record: &R) -> Result<()> {
        Ok(())
    }
}

/// Saves the state at a fixed list of times into storage allocated up front
/// (`examples/adaptive_saveat.rs` saves at arbitrary times on an adaptive mesh).
#[derive(Debug, Clone)]
pub struct SaveAt {
    times: Vec<f64>,
    dim: usize,
    data: Vec<f64>,
    next: usize,
}

impl SaveAt {
    /// Save the `dim`-dimensional state at `times` (sorted ascending).
    pub fn new(times: Vec<f64>, dim: usize) -> Self {
        let data = vec![f64::NAN; times.len() * dim];
        SaveAt { times, dim, data, next: 0 }
    }

    /// Requested times.
    pub fn times(&self) -> &[f64] {
        &self.times
    }

    /// Saved state at requested time index `i` (NaN if not reached).
    pub fn state(&self, i: usize) -> &[f64] {
        &self.data[i * self.dim..(i + 1) * self.dim]
    }

    /// Number of requested times reached so far.
    pub fn saved(&self) -> usize {
        self.next
    }

    /// Forget saved values (keep storage) before a new solve.
    pub fn clear(&mut self) {
        self.next = 0;
        self.data.fill(f64::NAN);
    }
}

impl<M: ?Sized, R: ?Sized> Observer<M, R> for SaveAt {
    fn next_time(&self) -> Option<f64> {
        self.times.get(self.next).copied()
    }
    fn observe(&mut self, _model: &M, t: f64, x: &[f64], _record: &R) -> Result<()> {
        // A time within round-off of the request counts as it (the loop steps onto it).
        while self.next < self.times.len() && t >= self.times[self.next] - 1e-12 * t.abs().max(1.0) {
            let i = self.next;
            self.data[i * self.dim..(i + 1) * self.dim].copy_from_slice(x);
            self.next += 1;
        }
        Ok(())
    }
}
