//! Exact virtual Brownian tree for `(W, Z)` jointly.

use super::bridge::{dz_of, midpoint_scaled};
use super::rng::{KeyedRng, combine};
use super::{BrownianPath, chen_append, lattice_coord};
use crate::error::{Error, Result};

const TREE_TAG: u64 = 0x5452_4545; // "TREE"
const ROOT_FIELD: u64 = 0;

/// Geometry of a [`BrownianTree`]: `[t0, t1]` cut into `roots` equal root intervals, each
/// refined dyadically to `depth` levels. Representable times are
/// `t0 + (t1 − t0)·i / (roots·2^depth)`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct TreeSpec {
    /// Start of the path.
    pub t0: f64,
    /// End of the path.
    pub t1: f64,
    /// Number of root intervals (drawn independently; any integer ≥ 1).
    pub roots: u64,
    /// Dyadic levels below each root.
    pub depth: u32,
}

impl TreeSpec {
    /// The smallest tree on which every fixed step `(t1 − t0)/n` for `n` in `counts` lands on
    /// nodes: `roots` is the least common multiple of the odd parts of the counts and `depth`
    /// the largest power of two among them plus `extra_depth` spare levels.
    pub fn for_step_counts(t0: f64, t1: f64, counts: &[u64], extra_depth: u32) -> Result<Self> {
        if !(t1 > t0) || !t0.is_finite() || !t1.is_finite() {
            return Err(Error::invalid("time span", format!("[{t0}, {t1}]"), "need finite t0 < t1"));
        }
        let mut roots = 1u64;
        let mut depth = 0u32;
        for &n in counts {
            if n == 0 {
                return Err(Error::invalid("step count", n, "must be at least 1"));
            }
            let tz = n.trailing_zeros();
            let odd = n >> tz;
            roots = lcm(roots, odd);
            depth = depth.max(tz);
            if roots > 1 << 20 {
                return Err(Error::invalid(
                    "step counts",
                    format!("{counts:?}"),
                    "their odd parts have a least common multiple above 2^20; use step counts \
                     of the form c·2^k with a common small c",
                ));
            }
        }
        let spec = TreeSpec {
            t0,
            t1,
            roots,
            depth: depth + extra_depth,
        };
        spec.validate()?;
        Ok(spec)
    }

    fn validate(&self) -> Result<()> {
        if self.roots == 0 {
            return Err(Error::invalid("tree roots", self.roots, "must be at least 1"));
        }
        // Keep `roots·2^depth` ≤ 2^42 so that float round-off of lattice times stays far below
        // the 1e-3-cell acceptance window of `lattice_coord`.
        let bits = 64 - self.roots.leading_zeros();
        if self.depth > 60 || bits + self.depth > 42 {
            return Err(Error::invalid(
                "tree depth",
                self.depth,
                format!("roots·2^depth must not exceed 2^42 (roots = {})", self.roots),
            ));
        }
        Ok(())
    }

    fn root_len(&self) -> f64 {
        (self.t1 - self.t0) / self.roots as f64
    }

    /// Number of leaf cells, `roots·2^depth`: the lattice has `cells() + 1` points.
    pub(crate) fn cells(&self) -> u64 {
        self.roots << self.depth
    }
}

fn gcd(mut a: u64, mut b: u64) -> u64 {
    while b != 0 {
        (a, b) = (b, a % b);
    }
    a
}

fn lcm(a: u64, b: u64) -> u64 {
    a / gcd(a, b) * b
}

/// An exact, seeded virtual Brownian tree (Gaines–Lyons; methods.md §2.4) carrying the
/// space-time Lévy area, so `(ΔW, ΔZ)` are refined *jointly and exactly*.
///
/// Each root interval draws `(ΔW, H)` from its key; each node draws the two normals of the
/// midpoint bridge ([`super::bridge::midpoint`]) from the key
/// `(trajectory, component, root, (index, level))`. A node's value is therefore a pure function
/// of the seed and the node: the same seed gives the same path whatever the query order,
/// any interval is the exact Chen composition of its canonical dyadic nodes, and `ΔZ` is the
/// time integral of the same `W` at every level.
///
/// Cost: a descent of `O(depth)` bridge samples per node, amortised to `O(1)` for sequential
/// queries by a per-component cache of the last descent (the cache only memoises pure values,
/// so it never changes an answer).
#[derive(Debug, Clone)]
pub struct BrownianTree {
    spec: TreeSpec,
    traj_key: u64,
    keys: Vec<u64>,
    levels: usize,
    // Per level e: (√(len_e/16), √(len_e/12)), the scales of the midpoint bridge's normals.
    scales: Vec<(f64, f64)>,
    // Per-component descent cache, `levels` entries per component.
    cw: Vec<f64>,
    ch: Vec<f64>,
    cidx: Vec<u64>,
    croot: Vec<u64>,
    crootkey: Vec<u64>,
    cdepth: Vec<u32>,
}

impl BrownianTree {
    /// Tree for trajectory key `traj_key` (see [`super::rng::trajectory_key`]) and component
    /// ids `keys`.
    pub fn new(spec: TreeSpec, traj_key: u64, keys: &[u64]) -> Result<Self> {
        spec.validate()?;
        let mut t = BrownianTree {
            spec,
            traj_key,
            keys: Vec::new(),
            levels: spec.depth as usize + 1,
            scales: (0..=spec.depth)
                .map(|e| {
                    let len = spec.root_len() / (1u64 << e) as f64;
                    ((len / 16.0).sqrt(), (len / 12.0).sqrt())
                })
                .collect(),
            cw: Vec::new(),
            ch: Vec::new(),
            cidx: Vec::new(),
            croot: Vec::new(),
            crootkey: Vec::new(),
            cdepth: Vec::new(),
        };
        t.set_keys(keys);
        Ok(t)
    }

    /// The geometry.
    pub fn spec(&self) -> &TreeSpec {
        &self.spec
    }

    /// `(ΔW, H)` of leaf cell `k` (`0 ≤ k < roots·2^depth`) of component `c`, exactly as the
    /// tree stores it (no round trip through `ΔZ`). [`super::BridgedTree`] splits leaf cells
    /// with the general-fraction bridge from these values.
    pub(crate) fn leaf(&mut self, c: usize, k: u64) -> (f64, f64) {
        let l = self.spec.depth;
        self.node(c, k >> l, l, k & ((1u64 << l) - 1))
    }

    /// `(ΔW, H)` of node `(root, depth, index)` of component `c`.
    fn node(&mut self, c: usize, root: u64, depth: u32, index: u64) -> (f64, f64) {
        let base = c * self.levels;
        let root_len = self.spec.root_len();
        let mut e: u32;
        if self.croot[c] != root {
            self.crootkey[c] = combine(self.keys[c], root);
            let mut rng = KeyedRng::new(combine(self.crootkey[c], ROOT_FIELD));
            let u1 = rng.normal();
            let u2 = rng.normal();
            self.cw[base] = root_len.sqrt() * u1;
            self.ch[base] = (root_len / 12.0).sqrt() * u2;
            self.cidx[base] = 0;
            self.croot[c] = root;
            e = 0;
        } else {
            // Deepest cached ancestor of the requested node.
            e = self.cdepth[c].min(depth);
            while e > 0 && self.cidx[base + e as usize] != index >> (depth - e) {
                e -= 1;
            }
        }
        while e < depth {
            let j = index >> (depth - e);
            let right = (index >> (depth - e - 1)) & 1 == 1;
            // Node field `(j << 6) | (e + 1)` is unique per node (e + 1 ≤ 61 < 64, j < 2^e) and
            // never equals ROOT_FIELD = 0.
            let mut rng = KeyedRng::new(combine(self.crootkey[c], (j << 6) | (e as u64 + 1)));
            let (sz, sn) = self.scales[e as usize];
            let z = sz * rng.normal();
            let n = sn * rng.normal();
            let s = midpoint_scaled(self.cw[base + e as usize], self.ch[base + e as usize], z, n);
            let (w, h) = if right { s.right } else { s.left };
            e += 1;
            self.cw[base + e as usize] = w;
            self.ch[base + e as usize] = h;
            self.cidx[base + e as usize] = 2 * j + right as u64;
        }
        self.cdepth[c] = depth;
        (self.cw[base + depth as usize], self.ch[base + depth as usize])
    }
}

impl BrownianPath for BrownianTree {
    fn dim(&self) -> usize {
        self.keys.len()
    }

    fn set_keys(&mut self, keys: &[u64]) {
        let m = keys.len();
        self.keys.clear();
        self.keys
            .extend(keys.iter().map(|&k| combine(combine(self.traj_key, TREE_TAG), k)));
        self.cw = vec![0.0; m * self.levels];
        self.ch = vec![0.0; m * self.levels];
        self.cidx = vec![0; m * self.levels];
        self.croot = vec![u64::MAX; m];
        self.crootkey = vec![0; m];
        self.cdepth = vec![0; m];
    }

    fn increment(&mut self, t0: f64, t1: f64, dw: &mut [f64], mut dz: Option<&mut [f64]>) -> Result<()> {
        let spec = self.spec;
        let cells = spec.cells();
        let scale = cells as f64 / (spec.t1 - spec.t0);
        let bad = |reason: String| Error::PathQuery { t0, t1, reason };
        let lattice = || {
            format!(
                "times must be t0 + (t1 − t0)·i/{} with i integer on [{}, {}] (tree with {} roots, depth {})",
                cells, spec.t0, spec.t1, spec.roots, spec.depth
            )
        };
        let u0 = lattice_coord(t0, spec.t0, scale, cells).ok_or_else(|| bad(lattice()))?;
        let u1 = lattice_coord(t1, spec.t0, scale, cells).ok_or_else(|| bad(lattice()))?;
        if u1 <= u0 {
            return Err(bad("empty or reversed interval".into()));
        }
        let l = spec.depth;
        let cell_len = (spec.t1 - spec.t0) / cells as f64;
        for c in 0..self.keys.len() {
            let (mut w, mut z) = (0.0, 0.0);
            let mut u = u0;
            while u < u1 {
                let root = u >> l;
                let off = u & ((1u64 << l) - 1);
                // Largest aligned dyadic block starting at `u` that fits in [u, u1).
                let mut lg = if off == 0 { l } else { off.trailing_zeros() };
                while u + (1u64 << lg) > u1 {
                    lg -= 1;
                }
                let depth = l - lg;
                let (wn, hn) = self.node(c, root, depth, off >> lg);
                let len = cell_len * (1u64 << lg) as f64;
                chen_append(&mut w, &mut z, wn, dz_of(len, wn, hn), len);
                u += 1u64 << lg;
            }
            dw[c] = w;
            if let Some(dz) = dz.as_deref_mut() {
                dz[c] = z;
            }
        }
        Ok(())
    }
}
