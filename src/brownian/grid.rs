//! Fixed-grid Brownian path.

use super::rng::{KeyedRng, combine, combine_mixed, mix_field};
use super::{BrownianPath, chen_append, lattice_coord};
use crate::error::{Error, Result};

const GRID_TAG: u64 = 0x4752_4944; // "GRID"

/// A Brownian path on a fixed grid `t_n = t0 + n·cell`.
///
/// Cell `n` of component `c` holds `(ΔW, H)` drawn as `ΔW = √cell U₁`, `H = √(cell/12) U₂`
/// from the keyed stream `(trajectory, component key, n)` (methods.md §1.1, joint sampling),
/// so cells are random-access and independent of query order. A query must cover whole cells;
/// several cells are combined exactly by Chen's relation, so coarser fixed steps that are
/// multiples of `cell` see the same path.
#[derive(Debug, Clone)]
pub struct GridPath {
    origin: f64,
    cell: f64,
    /// `√cell` and `√(cell/12)`, the two scales of a cell's pair, kept so the per-component
    /// query does no square root (the same values as computed per call).
    sqrt_cell: f64,
    sqrt_cell12: f64,
    keys: Vec<u64>,
    traj_key: u64,
}

impl GridPath {
    /// Path with grid origin `origin` and cell length `cell`, for trajectory key `traj_key`
    /// (see [`super::rng::trajectory_key`]) and component ids `keys`.
    pub fn new(origin: f64, cell: f64, traj_key: u64, keys: &[u64]) -> Result<Self> {
        if !(cell > 0.0 && cell.is_finite()) {
            return Err(Error::invalid("grid cell", cell, "must be a positive finite step"));
        }
        let mut p = GridPath {
            origin,
            cell,
            sqrt_cell: cell.sqrt(),
            sqrt_cell12: (cell / 12.0).sqrt(),
            keys: Vec::new(),
            traj_key,
        };
        p.set_keys(keys);
        Ok(p)
    }

    /// Cell length.
    pub fn cell(&self) -> f64 {
        self.cell
    }

    /// Cell `n` of component `comp`; `mn` is `mix_field(n)` (the same for every component).
    #[inline]
    fn cell_pair(&self, comp: usize, mn: u64) -> (f64, f64) {
        let mut rng = KeyedRng::new(combine_mixed(self.keys[comp], mn));
        let u1 = rng.normal();
        let u2 = rng.normal();
        (self.sqrt_cell * u1, self.sqrt_cell12 * u2)
    }
}

impl BrownianPath for GridPath {
    fn dim(&self) -> usize {
        self.keys.len()
    }

    fn set_keys(&mut self, keys: &[u64]) {
        self.keys.clear();
        self.keys
            .extend(keys.iter().map(|&k| combine(combine(self.traj_key, GRID_TAG), k)));
    }

    fn increment(&mut self, t0: f64, t1: f64, dw: &mut [f64], mut dz: Option<&mut [f64]>) -> Result<()> {
        let scale = 1.0 / self.cell;
        let bad = |reason: &str| Error::PathQuery {
            t0,
            t1,
            reason: reason.to_string(),
        };
        let n0 = lattice_coord(t0, self.origin, scale, u64::MAX >> 12)
            .ok_or_else(|| bad("start is not a grid time (GridPath serves whole cells only)"))?;
        let n1 = lattice_coord(t1, self.origin, scale, u64::MAX >> 12)
            .ok_or_else(|| bad("end is not a grid time (GridPath serves whole cells only)"))?;
        if n1 <= n0 {
            return Err(bad("empty or reversed interval"));
        }
        let h = self.cell;
        // A fixed step is one cell: its field mix is shared by all components.
        let single = (n1 == n0 + 1).then(|| mix_field(n0));
        for c in 0..self.keys.len() {
            let (mut w, mut z) = (0.0, 0.0);
            for n in n0..n1 {
                let (w2, hh) = self.cell_pair(c, single.unwrap_or_else(|| mix_field(n)));
                chen_append(&mut w, &mut z, w2, h * (0.5 * w2 + hh), h);
            }
            dw[c] = w;
            if let Some(dz) = dz.as_deref_mut() {
                dz[c] = z;
            }
        }
        Ok(())
    }
}
