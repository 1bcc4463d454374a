//! Arbitrary-time queries on an exact Brownian tree: the path store of methods.md §2.4, for
//! adaptive steps and for retrying rejected steps on the *same* path.

use super::bridge::{SplitCoef, dz_of};
use super::rng::{KeyedRng, combine, combine_mixed, mix_field};
use super::tree::{BrownianTree, TreeSpec};
use super::{BrownianPath, chen_append, find_forward};
use crate::error::{Error, Result};

const STORE_TAG: u64 = 0x0053_544F_5245; // "STORE"

/// Where a time lies on the tree's lattice.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Pos {
    /// Lattice point `u` (within the tree's round-off window).
    Lattice(u64),
    /// Strictly inside leaf cell `k`.
    Inside(u64),
}

/// A revealed sub-lattice piece `[a, b]`; its `(ΔW, H)` per component live in slot `slot`.
#[derive(Debug, Clone, Copy)]
struct Piece {
    a: f64,
    b: f64,
    slot: usize,
}

/// An exact Brownian path that answers *any* interval: a [`BrownianTree`] for the lattice,
/// plus a store of revealed points between lattice nodes (RSwM-type memory, extended exactly
/// to `(W, Z)`; methods.md §2.4).
///
/// A query `[t0, t1]` whose ends are lattice points and which touches no revealed piece is
/// passed to the tree unchanged, so a fixed-step run on a `BridgedTree` is bit-identical to
/// one on the tree itself, and an adaptive run sees *the same path* at every lattice point.
///
/// An end `t` strictly inside leaf cell `[τ_k, τ_{k+1}]` is *revealed*: the cell's exact
/// `(ΔW, H)` (from the tree) is split at `t` by the general-fraction bridge
/// ([`super::bridge::split_at`], conditioning by kriging), which samples
/// `(W(t) − W(τ_k), H₁, H₂)` from their exact law given the cell's `(ΔW, H)`. The two
/// pieces are stored as interval records `(a, b, ΔW, H)` — never as cumulative `∫W`, which
/// would lose precision (methods.md §2.4, item 1). A later point inside a stored piece splits
/// that piece the same way, so every revealed point is conditioned on all revealed neighbours
/// (the pair `(W, ∫W)` is Gauss–Markov: only the two adjacent revealed points matter).
///
/// Consequences for the solve loop:
/// - a **rejected** step's retry `[t_n, t_n + h']` with `h' < h` bridges inside the records
///   revealed by the rejected attempt: the retry sees the exact conditional increment of the
///   same path, never fresh noise (methods.md §2.4, items 2–3);
/// - on acceptance of a step ending at `t` ([`BrownianPath::advance`]) the pieces ending at
///   or before `t` are dropped (item 4), so memory is bounded by the pending revealed points
///   ahead of the current time; a rejected attempt drops nothing, so its retry — and, for
///   step doubling, the retry's own halves — bridge inside everything it revealed.
///
/// The bridge normals of a split are keyed by (trajectory, component key, split time, piece),
/// so a run is reproducible: the same seed and the same sequence of queries give the same
/// answers. A query that starts *before* the last accepted time (a new solve from `t0`)
/// forgets every revealed sub-lattice point first; the new solve then sees the same lattice
/// values and a fresh exact refinement between them. Without `advance` calls nothing is
/// forgotten and every answer stays consistent with every point revealed so far.
///
/// Cost: a lattice query costs what the tree costs; revealing a point costs one leaf lookup
/// and three normals per component. No allocation once the store has grown to the largest
/// number of pending pieces (64 are reserved up front).
#[derive(Debug, Clone)]
pub struct BridgedTree {
    tree: BrownianTree,
    traj_key: u64,
    keys: Vec<u64>,
    t0: f64,
    t1: f64,
    cells: u64,
    scale: f64,
    pieces: Vec<Piece>,
    // Slab of piece values, slot-major: component c of slot s at s·m + c.
    w: Vec<f64>,
    hh: Vec<f64>,
    free: Vec<usize>,
    slots: usize,
    accepted: f64,
    acc_w: Vec<f64>,
    acc_z: Vec<f64>,
    tw: Vec<f64>,
    tz: Vec<f64>,
    splits: u64,
    // Scratch of `set_keys` (swapped with `keys`, `w`, `hh`).
    old_keys: Vec<u64>,
    spare_w: Vec<f64>,
    spare_hh: Vec<f64>,
}

/// Field of the split of piece `[a, b]` at `t`.
#[inline]
fn split_field(t: f64, a: f64, b: f64) -> u64 {
    combine(combine(t.to_bits(), a.to_bits()), b.to_bits())
}

/// The exact split of a piece with `(ΔW, H) = (w, hh)` at the offset `coef` was made for
/// (`SplitCoef::new(len, a)`, shared by the components), drawn from the component's hashed
/// `key` and the split's `mix_field(field)`: `(left, right)`.
#[inline]
fn split_piece(key: u64, mixed_field: u64, coef: &SplitCoef, w: f64, hh: f64) -> ((f64, f64), (f64, f64)) {
    let (a, b) = coef.offsets();
    if a > 0.0 && b > 0.0 {
        let mut rng = KeyedRng::new(combine_mixed(key, mixed_field));
        let u = [rng.normal(), rng.normal(), rng.normal()];
        let s = coef.split(w, hh, u);
        (s.left, s.right)
    } else if a > 0.0 {
        // The point is within round-off of the piece's end: the right piece is empty.
        ((w, hh), (0.0, 0.0))
    } else {
        ((0.0, 0.0), (w, hh))
    }
}

/// Pieces reserved up front (a step attempt reveals at most two points).
const RESERVE: usize = 64;

impl BridgedTree {
    /// Tree `spec` for trajectory key `traj_key` (see [`super::rng::trajectory_key`]) and
    /// component ids `keys`; the lattice values are those of `BrownianTree::new(spec, traj_key,
    /// keys)`.
    pub fn new(spec: TreeSpec, traj_key: u64, keys: &[u64]) -> Result<Self> {
        let tree = BrownianTree::new(spec, traj_key, keys)?;
        let cells = spec.cells();
        let mut s = BridgedTree {
            tree,
            traj_key,
            keys: Vec::new(),
            t0: spec.t0,
            t1: spec.t1,
            cells,
            scale: cells as f64 / (spec.t1 - spec.t0),
            pieces: Vec::with_capacity(RESERVE),
            w: Vec::new(),
            hh: Vec::new(),
            free: Vec::with_capacity(RESERVE),
            slots: 0,
            accepted: f64::NEG_INFINITY,
            acc_w: Vec::new(),
            acc_z: Vec::new(),
            tw: Vec::new(),
            tz: Vec::new(),
            splits: 0,
            old_keys: Vec::new(),
            spare_w: Vec::new(),
            spare_hh: Vec::new(),
        };
        s.set_keys(keys);
        s.w.reserve(RESERVE * keys.len());
        s.hh.reserve(RESERVE * keys.len());
        Ok(s)
    }

    /// The underlying tree (its lattice values are this path's values at lattice points).
    pub fn tree(&self) -> &BrownianTree {
        &self.tree
    }

    /// Number of revealed sub-lattice pieces currently stored.
    pub fn pending(&self) -> usize {
        self.pieces.len()
    }

    /// Number of bridge splits made since construction (a measure of how often queries fell
    /// between lattice points).
    pub fn splits(&self) -> u64 {
        self.splits
    }

    /// Forget every revealed sub-lattice point (the lattice values never change).
    pub fn reset(&mut self) {
        self.pieces.clear();
        self.free.clear();
        self.free.extend((0..self.slots).rev());
        self.accepted = f64::NEG_INFINITY;
    }

    fn m(&self) -> usize {
        self.keys.len()
    }

    /// Lattice time of point `u` (the same float for every caller, so piece boundaries
    /// compare exactly).
    fn lattice_time(&self, u: u64) -> f64 {
        if u >= self.cells {
            self.t1
        } else {
            self.t0 + (self.t1 - self.t0) * (u as f64 / self.cells as f64)
        }
    }

    /// Locate `t` on the lattice: within `min(1e-13·u, 1e-3)` cells of point `u` it *is*
    /// that point. The window covers the round-off of lattice times computed as `t0 + n h`
    /// (a few ulps) but is a thousand times narrower than the tree's own acceptance window
    /// ([`super::lattice_coord`]): an adaptive step may end a hair before a lattice point,
    /// and snapping it would make the next, hair-long step an empty interval.
    fn locate(&self, t: f64) -> Option<Pos> {
        let c = (t - self.t0) * self.scale;
        if !c.is_finite() {
            return None;
        }
        let r = c.round();
        let tol = (1e-13 * r.abs().max(1.0)).min(1e-3);
        if (c - r).abs() <= tol && r >= 0.0 && r <= self.cells as f64 {
            return Some(Pos::Lattice(r as u64));
        }
        if c > 0.0 && c < self.cells as f64 {
            return Some(Pos::Inside((c.floor() as u64).min(self.cells - 1)));
        }
        None
    }

    /// Canonical float of `t` (lattice points snap to their lattice time) and its position.
    fn canon(&self, t: f64) -> Option<(f64, Pos)> {
        match self.locate(t)? {
            Pos::Lattice(u) => Some((self.lattice_time(u), Pos::Lattice(u))),
            p => Some((t, p)),
        }
    }

    fn alloc_slot(&mut self) -> usize {
        if let Some(s) = self.free.pop() {
            return s;
        }
        let m = self.m();
        let s = self.slots;
        self.slots += 1;
        // Keep room for every slot in the free list, so `reset` never allocates.
        if self.free.capacity() < self.slots {
            self.free.reserve(self.slots - self.free.len());
        }
        self.w.resize(self.slots * m, 0.0);
        self.hh.resize(self.slots * m, 0.0);
        s
    }

    /// Make `t` (canonical, at position `pos`) a revealed point.
    fn reveal(&mut self, t: f64, pos: Pos) {
        let Pos::Inside(k) = pos else { return };
        let idx = self.pieces.partition_point(|p| p.a <= t);
        if idx > 0 {
            let p = self.pieces[idx - 1];
            if p.a == t || p.b == t {
                return;
            }
            if t < p.b {
                self.split(idx - 1, t);
                return;
            }
        }
        // `t` lies in a cell with no revealed point: take the cell from the tree, then split.
        let m = self.m();
        let slot = self.alloc_slot();
        self.tree.leaves(k, &mut self.w[slot * m..(slot + 1) * m], &mut self.hh[slot * m..(slot + 1) * m]);
        let piece = Piece {
            a: self.lattice_time(k),
            b: self.lattice_time(k + 1),
            slot,
        };
        self.pieces.insert(idx, piece);
        self.split(idx, t);
    }

    /// Split piece `i` at `t` (strictly inside it) by the exact general-fraction bridge.
    fn split(&mut self, i: usize, t: f64) {
        let m = self.m();
        let p = self.pieces[i];
        let right = self.alloc_slot();
        let len = p.b - p.a;
        let a = t - p.a;
        let field = mix_field(split_field(t, p.a, p.b));
        let coef = SplitCoef::new(len, a);
        for c in 0..m {
            let (w, hh) = (self.w[p.slot * m + c], self.hh[p.slot * m + c]);
            let (l, r) = split_piece(self.keys[c], field, &coef, w, hh);
            self.w[p.slot * m + c] = l.0;
            self.hh[p.slot * m + c] = l.1;
            self.w[right * m + c] = r.0;
            self.hh[right * m + c] = r.1;
        }
        self.pieces[i].b = t;
        self.pieces.insert(i + 1, Piece { a: t, b: p.b, slot: right });
        self.splits += 1;
    }

    /// Component `c`'s values on the live pieces (into `spare_w`, `spare_hh`, `m` components
    /// per slot), for a component that joins the path: per leaf cell holding pieces, the cell
    /// from the tree is split at the pieces' ends in time order by the same keyed bridge as
    /// [`Self::split`]. That is an exact sample of the component's path given its lattice
    /// values (its own earlier sub-lattice points were never asked for).
    fn fresh_component(&mut self, c: usize, m: usize) {
        let key = self.keys[c];
        let mut i = 0;
        while i < self.pieces.len() {
            let mid = 0.5 * (self.pieces[i].a + self.pieces[i].b);
            let k = (((mid - self.t0) * self.scale).floor() as u64).min(self.cells - 1);
            let (ca, cb) = (self.lattice_time(k), self.lattice_time(k + 1));
            let (w, hh) = self.tree.leaf_uncached(c, k);
            // The rest of the cell [cur, cb] with (ΔW, H) = (cw, ch), split at `t`.
            let split = |t: f64, cur: f64, cw: f64, ch: f64| {
                split_piece(key, mix_field(split_field(t, cur, cb)), &SplitCoef::new(cb - cur, t - cur), cw, ch)
            };
            // The rest of the cell not yet handed to a piece: [cur_a, cb] with (cw, ch).
            let (mut cur_a, mut cw, mut ch) = (ca, w, hh);
            while i < self.pieces.len() && self.pieces[i].a < cb {
                let p = self.pieces[i];
                if p.a > cur_a {
                    let (_, r) = split(p.a, cur_a, cw, ch);
                    (cur_a, cw, ch) = (p.a, r.0, r.1);
                }
                let v = if p.b < cb {
                    let (l, r) = split(p.b, cur_a, cw, ch);
                    (cur_a, cw, ch) = (p.b, r.0, r.1);
                    l
                } else {
                    (cw, ch)
                };
                self.spare_w[p.slot * m + c] = v.0;
                self.spare_hh[p.slot * m + c] = v.1;
                i += 1;
            }
        }
    }

    /// Drop the pieces that end at or before `s`.
    fn drop_before(&mut self, s: f64) {
        let k = self.pieces.partition_point(|p| p.b <= s);
        for p in &self.pieces[..k] {
            self.free.push(p.slot);
        }
        self.pieces.drain(..k);
    }
}

impl BrownianPath for BridgedTree {
    fn dim(&self) -> usize {
        self.keys.len()
    }

    /// New components, keeping every revealed point: a component that stays (matched by key)
    /// keeps its values on every piece, so the path a step saw up to the current time goes on
    /// unchanged across a bead-set change; a new component gets an exact sample on the pieces
    /// ([`Self::fresh_component`]). Buffers are re-laid in place (no allocation once grown).
    fn set_keys(&mut self, keys: &[u64]) {
        self.tree.set_keys(keys);
        let m = keys.len();
        let m_old = self.keys.len();
        std::mem::swap(&mut self.keys, &mut self.old_keys);
        self.keys.clear();
        self.keys
            .extend(keys.iter().map(|&k| combine(combine(self.traj_key, STORE_TAG), k)));
        for v in [&mut self.acc_w, &mut self.acc_z, &mut self.tw, &mut self.tz] {
            v.clear();
            v.resize(m, 0.0);
        }
        self.spare_w.clear();
        self.spare_w.resize(self.slots * m, 0.0);
        self.spare_hh.clear();
        self.spare_hh.resize(self.slots * m, 0.0);
        if !self.pieces.is_empty() {
            let mut from = 0usize;
            for c in 0..m {
                match find_forward(&self.old_keys, self.keys[c], &mut from) {
                    Some(q) => {
                        for p in &self.pieces {
                            self.spare_w[p.slot * m + c] = self.w[p.slot * m_old + q];
                            self.spare_hh[p.slot * m + c] = self.hh[p.slot * m_old + q];
                        }
                    }
                    None => self.fresh_component(c, m),
                }
            }
        }
        std::mem::swap(&mut self.w, &mut self.spare_w);
        std::mem::swap(&mut self.hh, &mut self.spare_hh);
    }

    fn increment(&mut self, t0: f64, t1: f64, dw: &mut [f64], dz: Option<&mut [f64]>) -> Result<()> {
        let outside = || Error::PathQuery {
            t0,
            t1,
            reason: format!("the path spans [{}, {}] only", self.t0, self.t1),
        };
        let (s0, p0) = self.canon(t0).ok_or_else(outside)?;
        let (s1, p1) = self.canon(t1).ok_or_else(outside)?;
        if !(s1 > s0) {
            return Err(Error::PathQuery {
                t0,
                t1,
                reason: "empty or reversed interval".into(),
            });
        }
        if s0 < self.accepted {
            // A new solve from an earlier time: forget the previous run's sub-lattice points.
            self.reset();
        }
        self.reveal(s0, p0);
        self.reveal(s1, p1);
        // The first piece at or after s0 (pieces never straddle a revealed point).
        let mut i = self.pieces.partition_point(|p| p.b <= s0);
        // Nothing revealed inside [s0, s1]: both ends are lattice points, ask the tree.
        if self.pieces.get(i).is_none_or(|p| p.a >= s1) {
            return self.tree.increment(s0, s1, dw, dz);
        }
        let m = self.m();
        self.acc_w.fill(0.0);
        self.acc_z.fill(0.0);
        let mut cur = s0;
        while cur < s1 {
            if i < self.pieces.len() && self.pieces[i].a == cur {
                let p = self.pieces[i];
                let len = p.b - p.a;
                for c in 0..m {
                    let (w, h) = (self.w[p.slot * m + c], self.hh[p.slot * m + c]);
                    chen_append(&mut self.acc_w[c], &mut self.acc_z[c], w, dz_of(len, w, h), len);
                }
                cur = p.b;
                i += 1;
            } else {
                // A gap between revealed pieces: lattice-aligned (pieces cover whole cells
                // from the query start on), so the tree answers it exactly.
                let nb = match self.pieces.get(i) {
                    Some(p) if p.a < s1 => p.a,
                    _ => s1,
                };
                if !(nb > cur) {
                    return Err(Error::PathQuery {
                        t0,
                        t1,
                        reason: format!("internal: path store out of order at {cur}"),
                    });
                }
                self.tree.increment(cur, nb, &mut self.tw, Some(&mut self.tz))?;
                let len = nb - cur;
                for c in 0..m {
                    chen_append(&mut self.acc_w[c], &mut self.acc_z[c], self.tw[c], self.tz[c], len);
                }
                cur = nb;
            }
        }
        dw.copy_from_slice(&self.acc_w);
        if let Some(dz) = dz {
            dz.copy_from_slice(&self.acc_z);
        }
        Ok(())
    }

    fn advance(&mut self, t: f64) {
        let t = self.canon(t).map_or(t, |c| c.0);
        if t > self.accepted {
            self.accepted = t;
        }
        self.drop_before(self.accepted);
    }
}
