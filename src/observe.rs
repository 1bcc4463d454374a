//! Observers: record the solution at requested times without allocating in the step loop.
//!
//! The solve loop shortens a step so that it ends exactly on the next requested time
//! ([`Observer::next_time`]), then calls [`Observer::observe`].

/// The observer role.
pub trait Observer {
    /// Next time at which the observer wants the state, if any.
    fn next_time(&self) -> Option<f64>;
    /// Called at every accepted step end `t` (whether or not it is a requested time).
    fn observe(&mut self, t: f64, x: &[f64]);
}

/// Observes nothing.
#[derive(Debug, Default, Clone, Copy)]
pub struct NoObserver;

impl Observer for NoObserver {
    fn next_time(&self) -> Option<f64> {
        None
    }
    fn observe(&mut self, _t: f64, _x: &[f64]) {}
}

/// Saves the state at a fixed list of times into storage allocated up front.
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

impl Observer for SaveAt {
    fn next_time(&self) -> Option<f64> {
        self.times.get(self.next).copied()
    }
    fn observe(&mut self, t: f64, x: &[f64]) {
        // A time within round-off of the request counts as it (the loop steps onto it).
        while self.next < self.times.len() && t >= self.times[self.next] - 1e-12 * t.abs().max(1.0) {
            let i = self.next;
            self.data[i * self.dim..(i + 1) * self.dim].copy_from_slice(x);
            self.next += 1;
        }
    }
}
