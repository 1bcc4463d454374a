//! Barnes–Hut far field for the inverse-square Coulomb sum (issue 6 item 4): an octree over
//! the charges, each cell's charges replaced far away by their multipole expansion to
//! quadrupole order, with the opening angle θ as the error control.
//!
//! # Sum
//! The same bare sum as [`super::coulomb`] for [`CoulombLaw::InverseSquare`]:
//! `F_i = q_i E_i`, `E_i = Σ_{j≠i} q_j (r_i − r_j)/R_ij³`, pairs with `R_ij² < TINY_R2` skipped,
//! `F_i = 0` exactly for an uncharged (frozen) bead; the caller applies the physical constant.
//! The softened law of JETSPIN 1.21, `D_ij = R_ij + a_{min(i,j)}`, is a different kernel for
//! every pair (it depends on which bead is upstream), so a cell of charges has no multipole
//! expansion for it: [`super::coulomb::Coulomb::with_far_field`] refuses it.
//!
//! # Tree
//! Cells are the tight bounding boxes of their points, split at the box's midpoint in every
//! axis of non-zero extent (up to eight children; a split that leaves one child non-empty
//! makes the cell a leaf, so every inner cell has at least two children and there are at most
//! `2n − 1` cells). A cell with at most [`LEAF`] points, or at depth [`MAX_DEPTH`], is a leaf.
//! Each cell stores, for its charged points, the expansion centre `c = Σ|q_j| r_j / Σ|q_j|`,
//! the radius `b = max |r_j − c|`, and the moments about `c` (`d_j = r_j − c`):
//! `Q = Σ q_j`, `p = Σ q_j d_j`, `Θ = Σ q_j (3 d_j d_jᵀ − |d_j|² I)` (traceless).
//!
//! # Expansion (quadrupole order, `p = 2`)
//! With `R = x − c`, `r = |R|`, the field of a cell at `x` is replaced by
//! `E ≈ Q R/r³ + (3 (p·R) R/r⁵ − p/r³) + ((5/2)(R·ΘR) R/r⁷ − ΘR/r⁵)`,
//! minus the gradient of `Q/r + p·R/r³ + R·ΘR/(2r⁵)`, the terms `l ≤ 2` of
//! `Σ_j q_j/|R − d_j| = Σ_j q_j Σ_l |d_j|^l P_l(cos γ_j)/r^{l+1}`. For charges of one sign
//! (the jet) `p = 0` about `c` up to rounding, so the first omitted term is the octupole.
//!
//! # Opening criterion and error bound
//! Targets are taken a leaf at a time: a target leaf `T` (centre `c_T`, radius `b_T`) walks
//! the tree and takes a cell `S` as a multipole when `b_S < θ (|c_S − c_T| − b_T)`; then every
//! target `x` of `T` has `b_S/|x − c_S| < θ`. Otherwise an inner cell is opened and a leaf is
//! summed directly (pair by pair, as the direct kernel). Since
//! `|∇(P_l(cos γ)/r^{l+1})| ≤ (l + 1)/r^{l+2}`, the field error of one accepted cell with
//! `A = Σ|q_j|` at distance `r` is at most
//!
//! `|δE| ≤ (A/r²) Σ_{l≥3} (l + 1) t^l = (A/r²) t³ (4 − 3t)/(1 − t)²`, `t = b_S/r < θ`,
//!
//! so the error is third order in θ (about `4θ³` for small θ). Summed over cells, with
//! `r ≥ R_ij/(1 + θ)` for every charge j of the cell, the force error of bead i is bounded by
//! `|δF_i| ≤ g(θ) |q_i| Σ_{j≠i} |q_j|/R_ij²`, `g(θ) = (1 + θ)² θ³ (4 − 3θ)/(1 − θ)²`
//! (g = 0.29 at θ = 0.3, 2.8 at θ = 0.5, none at θ = 1): a worst case, which the measured
//! errors stay far below (experiment `farfield`, experiments/README.md). θ = 0 opens every cell
//! and is the direct sum in another order (equal to rounding); `θ ≤ 1` keeps a cell that
//! contains a target from ever being accepted. θ is limited to `[0, 1]`.
//!
//! # Measured (experiment `farfield`, experiments/README.md)
//! One thread on the Zen 1 host, the jet-like helix [`jet_helix`], against the direct SIMD sum:
//! at N = 20 000, θ = 0.3 / 0.5 / 0.7 give RMS relative force errors 1.3e-4 / 1.6e-3 / 1.0e-2
//! at 2.2× / 3.7× / 5.2× the direct sum's speed (0.57 s per evaluation); at N = 2000,
//! 1.3× / 1.7× / 2.1×; below N ≈ 500 nothing is gained. The coil is a dense surface at large
//! N, so the work per bead grows (θ = 0.5: 71 cells and 241 pair terms at N = 2000, 336 and
//! 1314 at N = 20 000).
//!
//! # Cost and allocation
//! Building the tree costs `O(n log n)`, the walk about `O(n log n / θ³)` cell interactions
//! plus `O(n · LEAF)` direct pairs; the direct sum costs `O(n²)`. All buffers (the points in
//! tree order, the cells, the walk's stack and interaction lists) live in the [`BarnesHut`]
//! behind a lock and are sized by [`BarnesHut::reserve`]; with them in place an evaluation
//! allocates nothing.

use std::sync::Mutex;

use super::coulomb::lanes::{SimdPath, TINY_R2};
use super::coulomb::segment::inv_square_segment;
use super::params::CoulombLaw;
use crate::error::{Error, Result};

/// Most points in a leaf: the fastest of 8, 16, 32, 64 on the study's helix at N = 2000,
/// θ = 0.3 (7.6, 4.9, 4.5, 5.6 ms per evaluation, one thread; direct sum 5.7 ms).
pub const LEAF: usize = 32;
/// Deepest level; a cell there is a leaf whatever its size (coincident or nearly coincident
/// points), so the build's recursion is bounded.
pub const MAX_DEPTH: usize = 48;

/// The far-field approximation of [`super::coulomb::Coulomb`] (module docs).
pub struct BarnesHut {
    theta: f64,
    /// Most points per leaf ([`LEAF`] unless set by [`BarnesHut::with_leaf`]).
    leaf: usize,
    /// AVX2 + FMA for the leaves' direct sums (else the portable lanes).
    avx2: bool,
    buf: Mutex<Buffers>,
}

impl Clone for BarnesHut {
    fn clone(&self) -> Self {
        BarnesHut { theta: self.theta, leaf: self.leaf, avx2: self.avx2, buf: Mutex::new(Buffers::default()) }
    }
}

impl std::fmt::Debug for BarnesHut {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BarnesHut").field("theta", &self.theta).finish()
    }
}

impl PartialEq for BarnesHut {
    fn eq(&self, o: &Self) -> bool {
        (self.theta.to_bits(), self.leaf) == (o.theta.to_bits(), o.leaf)
    }
}

impl Eq for BarnesHut {}

/// One cell: its points `lo..hi` in tree order, children `first..first + count` in the cell
/// array, and the expansion of its charged points.
#[derive(Debug, Clone, Copy, Default)]
struct Cell {
    lo: u32,
    hi: u32,
    first: u32,
    count: u32,
    /// Expansion centre.
    c: [f64; 3],
    /// Radius of the charged points about `c`.
    b: f64,
    /// `Σ|q|`: 0 for a cell without charge, which is skipped.
    abs_q: f64,
    q: f64,
    p: [f64; 3],
    /// Θ as (xx, yy, zz, xy, xz, yz).
    quad: [f64; 6],
}

#[derive(Debug, Default)]
struct Buffers {
    tree: Tree,
    /// The walk's stack and interaction lists, one set per half of the leaves.
    lists: [Lists; 2],
    /// Forces in tree order.
    f: [Vec<f64>; 3],
}

#[derive(Debug, Default)]
struct Tree {
    /// Tree order → input index.
    perm: Vec<u32>,
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    q: Vec<f64>,
    cells: Vec<Cell>,
    /// Leaf cells in tree order.
    leaves: Vec<u32>,
}

#[derive(Debug, Default)]
struct Lists {
    stack: Vec<u32>,
    far: Vec<u32>,
    /// Point ranges of the leaves summed directly (adjacent ranges merged).
    near: Vec<(u32, u32)>,
    /// Multipole evaluations and direct pairs of the last evaluation (for the study).
    cells_used: u64,
    pairs_used: u64,
}

/// From this many points [`BarnesHut::forces_par`] walks the two halves of the leaves
/// concurrently (below, serially).
pub const PAR_MIN: usize = 1000;

impl BarnesHut {
    /// Opening angle `θ ∈ [0, 1]` (module docs); anything else is an [`Error::Invalid`].
    pub fn new(theta: f64) -> Result<Self> {
        if !(0.0..=1.0).contains(&theta) {
            return Err(Error::invalid("barnes-hut theta", theta, "the opening angle must lie in [0, 1] (0: exact; 0.5 is usual)"));
        }
        Ok(BarnesHut { theta, leaf: LEAF, avx2: SimdPath::Avx2.supported(), buf: Mutex::new(Buffers::default()) })
    }

    /// Another leaf size (at least 1): the balance of direct pairs against cells and tree
    /// depth, for the study (experiment `farfield`, key `leaf`).
    #[doc(hidden)]
    pub fn with_leaf(mut self, leaf: usize) -> Self {
        self.leaf = leaf.max(1);
        self
    }

    /// The opening angle.
    pub fn theta(&self) -> f64 {
        self.theta
    }

    /// The worst-case relative bound `g(θ) = (1 + θ)² θ³ (4 − 3θ)/(1 − θ)²` of the module docs:
    /// `|δF_i| ≤ g(θ) |q_i| Σ_{j≠i} |q_j|/R_ij²` (infinite at θ = 1).
    pub fn bound(theta: f64) -> f64 {
        if theta >= 1.0 {
            return f64::INFINITY;
        }
        (1.0 + theta).powi(2) * theta.powi(3) * (4.0 - 3.0 * theta) / (1.0 - theta).powi(2)
    }

    /// Multipole evaluations and direct pair terms (self-terms included) of the last
    /// evaluation, summed over its targets: the work the opening angle leaves.
    pub fn last_work(&self) -> (u64, u64) {
        let b = self.buf.lock().unwrap_or_else(|p| p.into_inner());
        b.lists.iter().fold((0, 0), |a, l| (a.0 + l.cells_used, a.1 + l.pairs_used))
    }

    /// Size the buffers for up to `n` points, so that later evaluations with at most `n`
    /// points allocate nothing. Never shrinks.
    pub fn reserve(&mut self, n: usize) {
        let b = self.buf.get_mut().unwrap_or_else(|p| p.into_inner());
        b.reserve(n);
    }

    /// Overwrite `fx, fy, fz` with the approximate bare sum (module docs). All slices have
    /// length `n = x.len()` (else [`Error::Invalid`], outputs untouched). Serial.
    #[allow(clippy::too_many_arguments)]
    pub fn forces(&self, x: &[f64], y: &[f64], z: &[f64], q: &[f64], fx: &mut [f64], fy: &mut [f64], fz: &mut [f64]) -> Result<()> {
        self.eval(x, y, z, q, fx, fy, fz, false)
    }

    /// [`BarnesHut::forces`] with the walk over the current rayon pool: the leaves in two
    /// halves (by points) from [`PAR_MIN`] points on. Every force is computed by the same code
    /// in the same order whatever the split, so the result is bit-identical to `forces`.
    #[allow(clippy::too_many_arguments)]
    pub fn forces_par(&self, x: &[f64], y: &[f64], z: &[f64], q: &[f64], fx: &mut [f64], fy: &mut [f64], fz: &mut [f64]) -> Result<()> {
        self.eval(x, y, z, q, fx, fy, fz, x.len() >= PAR_MIN)
    }

    #[allow(clippy::too_many_arguments)]
    fn eval(&self, x: &[f64], y: &[f64], z: &[f64], q: &[f64], fx: &mut [f64], fy: &mut [f64], fz: &mut [f64], par: bool) -> Result<()> {
        let n = x.len();
        for (name, len) in [("y", y.len()), ("z", z.len()), ("q", q.len()), ("fx", fx.len()), ("fy", fy.len()), ("fz", fz.len())] {
            if len != n {
                return Err(Error::invalid(format!("barnes-hut: length of `{name}`"), len, format!("must equal length of `x` = {n}")));
            }
        }
        if n == 0 {
            return Ok(());
        }
        let mut guard = self.buf.lock().unwrap_or_else(|p| p.into_inner());
        let b = &mut *guard;
        b.reserve(n); // a no-op after `reserve` (the fallback allocates once)
        b.tree.build(x, y, z, q, self.leaf);
        for f in &mut b.f {
            f.resize(n, 0.0); // within the reserved capacity
        }
        let tree = &b.tree;
        let [l0, l1] = &mut b.lists;
        let [f0, f1, f2] = &mut b.f;
        let (theta, avx2) = (self.theta, self.avx2);
        if par {
            // Split the leaves where their points pass n/2.
            let m = tree.leaves.partition_point(|&c| (tree.cells[c as usize].lo as usize) < n / 2).max(1);
            let at = if m < tree.leaves.len() { tree.cells[tree.leaves[m] as usize].lo as usize } else { n };
            let (a0, b0) = f0.split_at_mut(at);
            let (a1, b1) = f1.split_at_mut(at);
            let (a2, b2) = f2.split_at_mut(at);
            let (la, lb) = tree.leaves.split_at(m);
            rayon::join(|| tree.walk(la, theta, avx2, l0, [a0, a1, a2], 0), || tree.walk(lb, theta, avx2, l1, [b0, b1, b2], at));
        } else {
            tree.walk(&tree.leaves, theta, avx2, l0, [f0, f1, f2], 0);
        }
        for (k, &o) in tree.perm.iter().enumerate() {
            let o = o as usize;
            (fx[o], fy[o], fz[o]) = (f0[k], f1[k], f2[k]);
        }
        Ok(())
    }
}

impl Buffers {
    fn reserve(&mut self, n: usize) {
        let t = &mut self.tree;
        let [f0, f1, f2] = &mut self.f;
        for v in [&mut t.x, &mut t.y, &mut t.z, &mut t.q, f0, f1, f2] {
            v.reserve(n.saturating_sub(v.len()));
        }
        t.perm.reserve(n.saturating_sub(t.perm.len()));
        // At most 2n − 1 cells (module docs) and n leaves; the stack and the lists hold at most
        // every cell.
        let cells = 2 * n + 1;
        t.cells.reserve(cells.saturating_sub(t.cells.len()));
        t.leaves.reserve(n.saturating_sub(t.leaves.len()));
        for l in &mut self.lists {
            l.stack.reserve(cells.saturating_sub(l.stack.len()));
            l.far.reserve(cells.saturating_sub(l.far.len()));
            l.near.reserve(cells.saturating_sub(l.near.len()));
        }
    }
}

impl Tree {
    /// Copy the points and build the tree (cells, moments, leaves).
    fn build(&mut self, x: &[f64], y: &[f64], z: &[f64], q: &[f64], leaf: usize) {
        let n = x.len();
        self.perm.clear();
        self.perm.extend(0..n as u32);
        for (dst, src) in [(&mut self.x, x), (&mut self.y, y), (&mut self.z, z), (&mut self.q, q)] {
            dst.clear();
            dst.extend_from_slice(src);
        }
        self.cells.clear();
        self.leaves.clear();
        self.cells.push(Cell { lo: 0, hi: n as u32, ..Cell::default() });
        self.split(0, 0, leaf);
    }

    /// Moments of cell `k` from its points, then its children (recursively).
    fn split(&mut self, k: usize, depth: usize, leaf: usize) {
        let (lo, hi) = (self.cells[k].lo as usize, self.cells[k].hi as usize);
        self.moments(k);
        let (mut bmin, mut bmax) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for i in lo..hi {
            for (c, v) in [self.x[i], self.y[i], self.z[i]].into_iter().enumerate() {
                bmin[c] = bmin[c].min(v);
                bmax[c] = bmax[c].max(v);
            }
        }
        let flat = (0..3).all(|c| !(bmax[c] > bmin[c]));
        if hi - lo <= leaf || depth >= MAX_DEPTH || flat {
            self.leaves.push(k as u32);
            return;
        }
        let mid: [f64; 3] = std::array::from_fn(|c| 0.5 * (bmin[c] + bmax[c]));
        // Partition by x, then each half by y, then each quarter by z: octant o = 4x + 2y + z
        // owns points bounds[o]..bounds[o + 1].
        let mut bounds = [lo; 9];
        bounds[8] = hi;
        let mx = self.partition(lo, hi, 0, mid[0]);
        bounds[4] = mx;
        for (a, b, at) in [(lo, mx, 2), (mx, hi, 6)] {
            let my = self.partition(a, b, 1, mid[1]);
            bounds[at] = my;
            bounds[at - 1] = self.partition(a, my, 2, mid[2]);
            bounds[at + 1] = self.partition(my, b, 2, mid[2]);
        }
        let non_empty = (0..8).filter(|&o| bounds[o + 1] > bounds[o]).count();
        if non_empty < 2 {
            // The midpoint did not separate the points (extents at the last bits).
            self.leaves.push(k as u32);
            return;
        }
        let first = self.cells.len();
        for o in 0..8 {
            if bounds[o + 1] > bounds[o] {
                self.cells.push(Cell { lo: bounds[o] as u32, hi: bounds[o + 1] as u32, ..Cell::default() });
            }
        }
        self.cells[k].first = first as u32;
        self.cells[k].count = non_empty as u32;
        for c in first..first + non_empty {
            self.split(c, depth + 1, leaf);
        }
    }

    /// Reorder points `lo..hi` so that those with coordinate `axis` ≤ `mid` come first; returns
    /// the split index.
    fn partition(&mut self, lo: usize, hi: usize, axis: usize, mid: f64) -> usize {
        let (mut i, mut j) = (lo, hi);
        while i < j {
            let v = match axis {
                0 => self.x[i],
                1 => self.y[i],
                _ => self.z[i],
            };
            if v <= mid {
                i += 1;
            } else {
                j -= 1;
                self.x.swap(i, j);
                self.y.swap(i, j);
                self.z.swap(i, j);
                self.q.swap(i, j);
                self.perm.swap(i, j);
            }
        }
        i
    }

    /// Centre, radius and moments of cell `k` from its charged points.
    fn moments(&mut self, k: usize) {
        let (lo, hi) = (self.cells[k].lo as usize, self.cells[k].hi as usize);
        let (mut a, mut s) = (0.0, [0.0; 3]);
        for i in lo..hi {
            let w = self.q[i].abs();
            a += w;
            s[0] += w * self.x[i];
            s[1] += w * self.y[i];
            s[2] += w * self.z[i];
        }
        let cell = &mut self.cells[k];
        cell.abs_q = a;
        if !(a > 0.0) {
            // No charge: the walk skips the cell. A NaN charge: a NaN radius makes the walk
            // open the cell down to its leaves, whose direct sums carry the NaN.
            if a.is_nan() {
                cell.b = f64::NAN;
            }
            return;
        }
        let c = s.map(|v| v / a);
        let (mut q, mut p, mut t, mut b2) = (0.0, [0.0; 3], [0.0; 6], 0.0f64);
        for i in lo..hi {
            let qi = self.q[i];
            if qi == 0.0 {
                continue;
            }
            let d = [self.x[i] - c[0], self.y[i] - c[1], self.z[i] - c[2]];
            let d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
            b2 = b2.max(d2);
            q += qi;
            for m in 0..3 {
                p[m] += qi * d[m];
            }
            t[0] += qi * (3.0 * d[0] * d[0] - d2);
            t[1] += qi * (3.0 * d[1] * d[1] - d2);
            t[2] += qi * (3.0 * d[2] * d[2] - d2);
            t[3] += qi * 3.0 * d[0] * d[1];
            t[4] += qi * 3.0 * d[0] * d[2];
            t[5] += qi * 3.0 * d[1] * d[2];
        }
        let cell = &mut self.cells[k];
        (cell.c, cell.b, cell.q, cell.p, cell.quad) = (c, b2.sqrt(), q, p, t);
    }

    /// The forces on the points of `leaves` (consecutive in tree order, from point `at`) into
    /// `f` (tree order, index 0 = point `at`). Per target leaf: the fields of its multipole
    /// cells over all its targets at once (a loop the compiler vectorises), then the direct
    /// sums of its near ranges per target, then `F = q E`.
    fn walk(&self, leaves: &[u32], theta: f64, avx2: bool, l: &mut Lists, f: [&mut [f64]; 3], at: usize) {
        let [fx, fy, fz] = f;
        (l.cells_used, l.pairs_used) = (0, 0);
        for &leaf in leaves {
            let t = &self.cells[leaf as usize];
            let (lo, hi) = (t.lo as usize, t.hi as usize);
            let charged = t.abs_q > 0.0;
            let (ex, ey, ez) = (&mut fx[lo - at..hi - at], &mut fy[lo - at..hi - at], &mut fz[lo - at..hi - at]);
            if !charged {
                // No charge, or a NaN charge (abs_q is NaN): zero or NaN forces.
                for (k, i) in (lo..hi).enumerate() {
                    let v = if self.q[i] == 0.0 { 0.0 } else { f64::NAN };
                    (ex[k], ey[k], ez[k]) = (v, v, v);
                }
                continue;
            }
            self.lists(theta, t, l);
            let targets = self.q[lo..hi].iter().filter(|&&q| q != 0.0).count() as u64;
            l.cells_used += targets * l.far.len() as u64;
            l.pairs_used += targets * l.near.iter().map(|r| (r.1 - r.0) as u64).sum::<u64>();
            ex.fill(0.0);
            ey.fill(0.0);
            ez.fill(0.0);
            let (tx, ty, tz) = (&self.x[lo..hi], &self.y[lo..hi], &self.z[lo..hi]);
            for &s in &l.far {
                let c = &self.cells[s as usize];
                #[cfg(target_arch = "x86_64")]
                if avx2 {
                    // SAFETY: `avx2` is only true where the CPU supports AVX2 + FMA.
                    unsafe { multipole_targets_avx2(c, tx, ty, tz, ex, ey, ez) };
                    continue;
                }
                multipole_targets(c, tx, ty, tz, ex, ey, ez);
            }
            for (k, i) in (lo..hi).enumerate() {
                let qi = self.q[i];
                if qi == 0.0 {
                    (ex[k], ey[k], ez[k]) = (0.0, 0.0, 0.0);
                    continue;
                }
                let xi = [tx[k], ty[k], tz[k]];
                let mut e = [ex[k], ey[k], ez[k]];
                for &(a, b) in &l.near {
                    let g = inv_square_segment(avx2, &self.x, &self.y, &self.z, &self.q, a as usize, b as usize, xi);
                    for c in 0..3 {
                        e[c] += g[c];
                    }
                }
                (ex[k], ey[k], ez[k]) = (qi * e[0], qi * e[1], qi * e[2]);
            }
        }
    }

    /// The interaction lists of target leaf `t`: multipole cells into `far`, leaves to sum
    /// directly into `near` (adjacent point ranges merged).
    fn lists(&self, theta: f64, t: &Cell, l: &mut Lists) {
        l.far.clear();
        l.near.clear();
        l.stack.clear();
        l.stack.push(0);
        while let Some(s) = l.stack.pop() {
            let c = &self.cells[s as usize];
            if c.abs_q == 0.0 {
                continue; // no charge: contributes exactly nothing
            }
            let d = [c.c[0] - t.c[0], c.c[1] - t.c[1], c.c[2] - t.c[2]];
            let dist = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            if c.b < theta * (dist - t.b) {
                l.far.push(s);
            } else if c.count == 0 {
                match l.near.last_mut() {
                    Some(r) if r.1 == c.lo => r.1 = c.hi,
                    _ => l.near.push((c.lo, c.hi)),
                }
            } else {
                // Children in reverse, so that they pop in tree order (longer merged ranges).
                for ch in (c.first..c.first + c.count).rev() {
                    l.stack.push(ch);
                }
            }
        }
    }
}

/// The quadrupole-order field of cell `s` at `x` (module docs).
#[inline(always)]
fn multipole_field(s: &Cell, x: [f64; 3]) -> [f64; 3] {
    let r = [x[0] - s.c[0], x[1] - s.c[1], x[2] - s.c[2]];
    let r2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    let inv = 1.0 / r2.sqrt();
    let inv2 = inv * inv;
    let inv3 = inv * inv2;
    let inv5 = inv3 * inv2;
    let pr = s.p[0] * r[0] + s.p[1] * r[1] + s.p[2] * r[2];
    let t = &s.quad;
    let tr = [t[0] * r[0] + t[3] * r[1] + t[4] * r[2], t[3] * r[0] + t[1] * r[1] + t[5] * r[2], t[4] * r[0] + t[5] * r[1] + t[2] * r[2]];
    let rtr = r[0] * tr[0] + r[1] * tr[1] + r[2] * tr[2];
    // Radial coefficient: Q/r³ + 3(p·R)/r⁵ + (5/2)(R·ΘR)/r⁷.
    let radial = s.q * inv3 + 3.0 * pr * inv5 + 2.5 * rtr * inv5 * inv2;
    std::array::from_fn(|c| radial * r[c] - s.p[c] * inv3 - tr[c] * inv5)
}

/// Add the field of cell `s` at the targets `(tx, ty, tz)[k]` to `(ex, ey, ez)[k]`: straight-
/// line arithmetic per target, which the compiler vectorises across targets.
#[inline(always)]
fn multipole_targets_body(s: &Cell, tx: &[f64], ty: &[f64], tz: &[f64], ex: &mut [f64], ey: &mut [f64], ez: &mut [f64]) {
    let m = tx.len().min(ty.len()).min(tz.len()).min(ex.len()).min(ey.len()).min(ez.len());
    for k in 0..m {
        let g = multipole_field(s, [tx[k], ty[k], tz[k]]);
        ex[k] += g[0];
        ey[k] += g[1];
        ez[k] += g[2];
    }
}

/// [`multipole_targets_body`] for any x86-64 (SSE2) or other target.
fn multipole_targets(s: &Cell, tx: &[f64], ty: &[f64], tz: &[f64], ex: &mut [f64], ey: &mut [f64], ez: &mut [f64]) {
    multipole_targets_body(s, tx, ty, tz, ex, ey, ez)
}

/// [`multipole_targets_body`] compiled for AVX2 + FMA (4 targets per vector).
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn multipole_targets_avx2(s: &Cell, tx: &[f64], ty: &[f64], tz: &[f64], ex: &mut [f64], ey: &mut [f64], ez: &mut [f64]) {
    multipole_targets_body(s, tx, ty, tz, ex, ey, ez)
}

/// A jet-like test configuration of `n ≥ 1` points `[x, y, z, q]` for the tests, the
/// `farfield` study and the `coulomb` bench: the nozzle point at the origin, then `n − 1`
/// beads on a conical helix (the bending coil) along x from 0 to 0.16 m, its radius growing
/// linearly from 0.1 mm to 1 cm, consecutive beads ≈ 0.2 mm (one segment length) apart;
/// unit charges.
pub fn jet_helix(n: usize) -> [Vec<f64>; 4] {
    let mut c: [Vec<f64>; 4] = [vec![0.0], vec![0.0], vec![0.0], vec![1.0]];
    let mut phi: f64 = 0.0;
    let dx = 0.16 / n as f64;
    for k in 1..n {
        let s = k as f64 / n as f64;
        let r = 1e-4 + 1e-2 * s;
        phi += (4e-8 - dx * dx).max(0.0).sqrt() / r;
        c[0].push(0.16 * s);
        c[1].push(r * phi.cos());
        c[2].push(r * phi.sin());
        c[3].push(1.0);
    }
    c
}

/// For the error checks of tests and the study: `|q_i| Σ_{j≠i} |q_j|/R_ij²` per point (the
/// scale of the bound `g(θ)`), by the plain double loop (pairs with `R² < TINY_R2` skipped).
pub fn abs_force_scale(x: &[f64], y: &[f64], z: &[f64], q: &[f64]) -> Vec<f64> {
    let n = x.len();
    (0..n)
        .map(|i| {
            let mut s = 0.0;
            for j in 0..n {
                let (dx, dy, dz) = (x[i] - x[j], y[i] - y[j], z[i] - z[j]);
                let r2 = dx * dx + dy * dy + dz * dz;
                if j != i && r2 >= TINY_R2 {
                    s += q[j].abs() / r2;
                }
            }
            q[i].abs() * s
        })
        .collect()
}

/// Only the inverse-square law has a multipole expansion (module docs).
pub(crate) fn check_law(law: CoulombLaw) -> Result<()> {
    match law {
        CoulombLaw::InverseSquare => Ok(()),
        CoulombLaw::Softened => Err(Error::invalid(
            "coulomb far field",
            "barnes-hut",
            "needs the inverse-square law: the softened law's D = R + a_min(i,j) depends on which bead of each pair is upstream, so a cell of charges has no multipole expansion",
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One cell's expansion against the exact field of its charges, along a ray: the error
    /// falls as r⁻⁵ (the octupole, first omitted term) for mixed charges, so monopole, dipole
    /// and quadrupole are all right (a wrong term of order l leaves an error ∝ r^{−(l+2)}), and
    /// it stays inside the per-cell bound `(A/r²) t³(4 − 3t)/(1 − t)²`.
    #[test]
    fn cell_expansion_error_is_octupole_order() {
        let mut b = Tree::default();
        // 12 charges of both signs in the unit ball about (0.3, −0.2, 0.1) (fixed pattern).
        let pts: Vec<[f64; 4]> = (0..12)
            .map(|k| {
                let a = k as f64;
                [0.3 + 0.5 * (1.3 * a).sin(), -0.2 + 0.5 * (2.1 * a + 0.4).cos(), 0.1 + 0.4 * (0.7 * a + 1.1).sin(), if k % 3 == 0 { -0.7 } else { 1.0 + 0.1 * a }]
            })
            .collect();
        let (x, y, z, q): (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) =
            (pts.iter().map(|p| p[0]).collect(), pts.iter().map(|p| p[1]).collect(), pts.iter().map(|p| p[2]).collect(), pts.iter().map(|p| p[3]).collect());
        b.x = x.clone();
        b.y = y.clone();
        b.z = z.clone();
        b.q = q.clone();
        b.cells.push(Cell { lo: 0, hi: 12, ..Cell::default() });
        b.moments(0);
        let cell = b.cells[0];
        let a: f64 = q.iter().map(|v| v.abs()).sum();
        let dir = [0.48, -0.6, 0.64];
        let mut errs = vec![];
        for r in [8.0, 16.0, 32.0, 64.0] {
            let xt = [cell.c[0] + r * dir[0], cell.c[1] + r * dir[1], cell.c[2] + r * dir[2]];
            let mut e = [0.0; 3];
            for j in 0..12 {
                let d = [xt[0] - x[j], xt[1] - y[j], xt[2] - z[j]];
                let d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                let w = q[j] / (d2 * d2.sqrt());
                for c in 0..3 {
                    e[c] += w * d[c];
                }
            }
            let f = multipole_field(&cell, xt);
            let err = ((0..3).map(|c| (f[c] - e[c]).powi(2)).sum::<f64>()).sqrt();
            let t = cell.b / r;
            let bound = a / (r * r) * t.powi(3) * (4.0 - 3.0 * t) / (1.0 - t).powi(2);
            assert!(err <= bound, "r = {r}: error {err:e} above the bound {bound:e}");
            errs.push(err);
        }
        // Doubling r divides the error by 2⁵ = 32 asymptotically; 24–40 allows for the
        // next (r⁻⁶) term at r = 8 … 64 with b ≈ 0.8.
        for w in errs.windows(2) {
            let ratio = w[0] / w[1];
            assert!((24.0..40.0).contains(&ratio), "error ratio {ratio} per doubling of r (errors {errs:?})");
        }
    }
}
