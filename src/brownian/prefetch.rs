//! A path that draws the next step's increments ahead, beside the step.
//!
//! A path's increments are pure functions of its keys and the interval (grid cells, tree
//! nodes and bridges of one seed), so computing them a step early changes no value: a run
//! with the wrapper on two threads is bit-identical to one without it on one. The solve loop
//! asks for it on fixed steps only ([`crate::control::StepController::peek`] says where the
//! next step ends), running [`BrownianPath::prefetch`] beside the scheme's step with
//! `rayon::join`; the next [`BrownianPath::increment`] of exactly that interval is then a
//! copy. Any other query goes to the inner path, and new keys discard what was drawn.
//!
//! **When it pays.** A draw costs ≈ 15 ns per Wiener component on a [`super::GridPath`]
//! and a `rayon::join` about 1 µs on a pool whose other worker is awake, so the wrapper
//! draws ahead only from `min_dim` components and on a pool of more than one thread (the
//! jet: from 32 beads, 96 components, `crate::jet::run::NOISE_AHEAD_MIN`).

use super::BrownianPath;
use crate::error::Result;

/// [`BrownianPath`] wrapper that prefetches one interval (module docs).
#[derive(Debug)]
pub struct Prefetch<P> {
    inner: P,
    min_dim: usize,
    threads: bool,
    dw: Vec<f64>,
    dz: Vec<f64>,
    /// The interval the buffers hold, if any.
    ready: Option<(f64, f64)>,
}

impl<P: BrownianPath> Prefetch<P> {
    /// Wrap `inner`; prefetch only with at least `min_dim` components and on a rayon pool of
    /// more than one thread (read now: build it where it will run).
    pub fn new(inner: P, min_dim: usize) -> Self {
        let m = inner.dim();
        Prefetch { inner, min_dim, threads: rayon::current_num_threads() > 1, dw: vec![0.0; m], dz: vec![0.0; m], ready: None }
    }

}

impl<P: BrownianPath> BrownianPath for Prefetch<P> {
    fn dim(&self) -> usize {
        self.inner.dim()
    }

    fn increment(&mut self, t0: f64, t1: f64, dw: &mut [f64], dz: Option<&mut [f64]>) -> Result<()> {
        if self.ready.take() == Some((t0, t1)) {
            dw.copy_from_slice(&self.dw);
            if let Some(dz) = dz {
                dz.copy_from_slice(&self.dz);
            }
            return Ok(());
        }
        self.inner.increment(t0, t1, dw, dz)
    }

    fn set_keys(&mut self, keys: &[u64]) {
        self.inner.set_keys(keys);
        self.dw.resize(keys.len(), 0.0);
        self.dz.resize(keys.len(), 0.0);
        self.ready = None;
    }

    fn advance(&mut self, t: f64) {
        self.inner.advance(t);
    }

    fn prefetches(&self) -> bool {
        self.threads && self.inner.dim() >= self.min_dim && self.inner.dim() > 0
    }

    fn prefetch(&mut self, t0: f64, t1: f64) -> Result<()> {
        self.ready = None;
        self.inner.increment(t0, t1, &mut self.dw, Some(&mut self.dz))?;
        self.ready = Some((t0, t1));
        Ok(())
    }
}
