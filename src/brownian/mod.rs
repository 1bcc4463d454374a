//! The Brownian-path role: the only source of randomness, queried by interval.
//!
//! A path answers `increment(t0, t1)` with, per Wiener component,
//! `ΔW = W(t1) − W(t0)` and, when asked, `ΔZ = ∫_{t0}^{t1} (W(s) − W(t0)) ds` (the integral
//! `I_(1,0)`; methods.md §0.1). Internally both implementations store the pair
//! `(ΔW, H)` with the space-time Lévy area `H = ΔZ/h − ΔW/2 ~ N(0, h/12)`, independent of
//! `ΔW`, and combine intervals with Chen's relation
//! `ΔZ[a,c] = ΔZ[a,b] + ΔZ[b,c] + (c − b) ΔW[a,b]` (methods.md §1.1).
//!
//! - [`GridPath`]: fixed cells, each cell's pair drawn directly; queries must be unions of
//!   whole cells (fast; fixed steps).
//! - [`BrownianTree`]: an exact virtual Brownian tree; any interval on its dyadic lattice is
//!   answered exactly, refining by the exact joint `(W, Z)` bridge and coarsening by Chen.
//! - [`BridgedTree`]: a tree plus a store of revealed points between its lattice nodes, so
//!   that *any* interval is answered exactly (adaptive steps, and retries of rejected steps on
//!   the same path; methods.md §2.4).
//!
//! - [`Prefetch`]: any path, drawing the next fixed step's increments on a second thread
//!   while the current step runs (the same values, earlier).
//!
//! Noise is keyed per component by a permanent id ([`crate::sde::Sde::noise_key`]) and per
//! trajectory by its global index ([`rng::trajectory_key`]).

pub mod bridge;
pub mod grid;
pub mod prefetch;
pub mod replay;
pub mod rng;
pub mod store;
pub mod tree;

pub use grid::GridPath;
pub use prefetch::Prefetch;
pub use replay::Replay;
pub use store::BridgedTree;
pub use tree::{BrownianTree, TreeSpec};

use crate::error::Result;

/// The Brownian-path role.
pub trait BrownianPath: Send {
    /// Number of Wiener components answered.
    fn dim(&self) -> usize;

    /// Write `ΔW` over `[t0, t1]` into `dw` and, if given, `ΔZ` into `dz` (both length
    /// [`dim`](Self::dim)). The answer depends only on the seed, the trajectory, the
    /// component keys and the interval, never on earlier queries.
    fn increment(&mut self, t0: f64, t1: f64, dw: &mut [f64], dz: Option<&mut [f64]>) -> Result<()>;

    /// Replace the component keys (when the model's dimension changes between steps).
    fn set_keys(&mut self, keys: &[u64]);

    /// The solve loop has accepted every step up to `t`: until a new solve starts (by asking
    /// about a time before `t`) no query will start before `t`, so a path that remembers
    /// revealed points ([`BridgedTree`]) may forget the earlier ones. Rejected steps do not
    /// call this, so everything a rejected attempt revealed stays available to its retry.
    /// Paths that remember nothing ignore it (the default).
    fn advance(&mut self, _t: f64) {}

    /// Whether [`prefetch`](Self::prefetch) does anything (a [`Prefetch`] wrapper worth its
    /// thread); the solve loop then draws a fixed step's successor beside the step. `false`
    /// by default.
    fn prefetches(&self) -> bool {
        false
    }

    /// Compute the increments over `[t0, t1]` now, to answer a later
    /// [`increment`](Self::increment) of exactly that interval from memory. Called by the solve
    /// loop on another thread while the current step runs. A no-op by default.
    fn prefetch(&mut self, _t0: f64, _t1: f64) -> Result<()> {
        Ok(())
    }
}

/// Chen's relation: append interval 2 (length `len2`) to the accumulated interval 1.
/// `(w, z)` of interval 1 become those of the union.
#[inline]
pub fn chen_append(w: &mut f64, z: &mut f64, w2: f64, z2: f64, len2: f64) {
    *z += z2 + len2 * *w;
    *w += w2;
}

/// The position of `key` in `old`, scanning forward from `*from`, which moves past a match.
/// Components keep their order across a bead-set change (beads are inserted and removed, not
/// permuted), so matching a new key list against the old one this way is O(1) amortised per
/// key; a key not found ahead is reported new, which is correct in any case (the caller
/// computes it afresh: path values are pure functions of the key).
#[inline]
pub(crate) fn find_forward(old: &[u64], key: u64, from: &mut usize) -> Option<usize> {
    let q = (*from..old.len()).find(|&q| old[q] == key)?;
    *from = q + 1;
    Some(q)
}

/// Convert a float time to an integer lattice coordinate, or fail if it is not on the lattice.
///
/// `scale` is the number of lattice cells per unit time from the lattice origin `origin`.
/// A time is accepted only within `min(1e-10·c, 1e-3)` cells of lattice point `c`: the
/// round-off of a time computed as `t0 + n h` is a few ulps, i.e. ~1e-16·c cells, far inside
/// that window, while an off-lattice time (say 0.3 on a dyadic lattice, or 1e-4 on a lattice
/// of unit cells) is an error, never a silent rounding.
pub(crate) fn lattice_coord(t: f64, origin: f64, scale: f64, max: u64) -> Option<u64> {
    let c = (t - origin) * scale;
    if !c.is_finite() {
        return None;
    }
    let r = c.round();
    let tol = (1e-10 * r.abs().max(1.0)).min(1e-3);
    if r < 0.0 || (c - r).abs() > tol || r > max as f64 {
        return None;
    }
    Some(r as u64)
}

/// A boxed path is a path (the jet chooses grid or tree at run time and wraps either in
/// [`Prefetch`]).
impl<P: BrownianPath + ?Sized> BrownianPath for Box<P> {
    fn dim(&self) -> usize {
        (**self).dim()
    }
    fn increment(&mut self, t0: f64, t1: f64, dw: &mut [f64], dz: Option<&mut [f64]>) -> Result<()> {
        (**self).increment(t0, t1, dw, dz)
    }
    fn set_keys(&mut self, keys: &[u64]) {
        (**self).set_keys(keys)
    }
    fn advance(&mut self, t: f64) {
        (**self).advance(t)
    }
    fn prefetches(&self) -> bool {
        (**self).prefetches()
    }
    fn prefetch(&mut self, t0: f64, t1: f64) -> Result<()> {
        (**self).prefetch(t0, t1)
    }
}
