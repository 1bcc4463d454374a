//! Exact virtual Brownian tree for `(W, Z)` jointly.

use super::bridge::{Split, dz_of, midpoint_scaled};
use super::rng::{KeyedRng, combine, combine_mixed, mix_field};
use super::{BrownianPath, chen_append, find_forward, lattice_coord};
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
/// time integral of the same `W` at every level. Two trees with the same span and roots but
/// different depths agree on every node of the shallower one (the keys and scales of a node
/// depend on its level and index only).
///
/// **Cost: one bridge split per step, like a grid draw.** One query answers every component
/// of the interval at once (the jet's 3n components share one interval), so the walk through
/// the tree — which nodes, which are cached — is done once per query, not per component.
/// The cache holds, per level, *both* children of the last node split there: a split costs one
/// keyed stream and two normals per component and yields two nodes, so consecutive steps
/// (sequential queries at any one level) cost one split per step amortised, the price of a
/// [`super::GridPath`] cell; a random-order query costs up to `depth` splits. The cache only
/// memoises pure values, so it never changes an answer.
///
/// **Changing the components** ([`BrownianPath::set_keys`]) keeps the cached values of the
/// components that stay (matched by key, in place) and computes for a new component only the
/// chain of nodes the cache holds (at most `depth` splits), so a bead-set change costs a copy
/// of the cache, not a rebuild.
#[derive(Debug, Clone)]
pub struct BrownianTree {
    spec: TreeSpec,
    traj_key: u64,
    /// Hashed component keys `combine(combine(traj, TREE), key)`.
    keys: Vec<u64>,
    // Per level e: (√(len_e/16), √(len_e/12)), the scales of the midpoint bridge's normals.
    scales: Vec<(f64, f64)>,
    /// Root whose values the cache holds (`NONE`: no root yet).
    root: u64,
    /// Per component: the key of the cached root, `combine(keys[c], root)`.
    rootkey: Vec<u64>,
    /// Per level `e ≥ 1`: the index at level `e − 1` of the node whose two children level `e`
    /// holds (`NONE`: nothing). Entry 0 is unused (level 0 holds the root).
    parent: Vec<u64>,
    /// Node values, level-major: component `c` at level `e` is `vals[e·m + c]` =
    /// `[ΔW_left, H_left, ΔW_right, H_right]` of the children of `parent[e]`; level 0 holds the
    /// root in the first two lanes.
    vals: Vec<[f64; 4]>,
    // Scratch of `set_keys` (swapped with `keys`, `rootkey`, `vals`; no allocation once grown).
    old_keys: Vec<u64>,
    spare_rootkey: Vec<u64>,
    spare_vals: Vec<[f64; 4]>,
}

const NONE: u64 = u64::MAX;

impl BrownianTree {
    /// Tree for trajectory key `traj_key` (see [`super::rng::trajectory_key`]) and component
    /// ids `keys`.
    pub fn new(spec: TreeSpec, traj_key: u64, keys: &[u64]) -> Result<Self> {
        spec.validate()?;
        let levels = spec.depth as usize + 1;
        let mut t = BrownianTree {
            spec,
            traj_key,
            keys: Vec::new(),
            scales: (0..=spec.depth)
                .map(|e| {
                    let len = spec.root_len() / (1u64 << e) as f64;
                    ((len / 16.0).sqrt(), (len / 12.0).sqrt())
                })
                .collect(),
            root: NONE,
            rootkey: Vec::new(),
            parent: vec![NONE; levels],
            vals: Vec::new(),
            old_keys: Vec::new(),
            spare_rootkey: Vec::new(),
            spare_vals: Vec::new(),
        };
        t.set_keys(keys);
        Ok(t)
    }

    /// The geometry.
    pub fn spec(&self) -> &TreeSpec {
        &self.spec
    }

    fn levels(&self) -> usize {
        self.spec.depth as usize + 1
    }

    /// `(ΔW, H)` of leaf cell `k` (`0 ≤ k < roots·2^depth`) of every component, exactly as the
    /// tree stores them, into `w[c]`, `h[c]`. [`super::BridgedTree`] splits leaf cells with the
    /// general-fraction bridge from these values.
    pub(crate) fn leaves(&mut self, k: u64, w: &mut [f64], h: &mut [f64]) {
        let l = self.spec.depth;
        let m = self.keys.len();
        let side = self.ensure(k >> l, l, k & ((1u64 << l) - 1));
        let base = l as usize * m;
        for c in 0..m {
            let v = &self.vals[base + c];
            w[c] = v[side];
            h[c] = v[side + 1];
        }
    }

    /// `(ΔW, H)` of leaf cell `k` of component `c` alone, computed from its root without the
    /// cache (`depth` splits): for a component that joins a path store mid-run.
    pub(crate) fn leaf_uncached(&self, c: usize, k: u64) -> (f64, f64) {
        let l = self.spec.depth;
        let (root, index) = (k >> l, k & ((1u64 << l) - 1));
        let rk = combine(self.keys[c], root);
        let (mut w, mut h) = self.root_value(rk);
        for e in 0..l {
            let j = index >> (l - e);
            let s = self.split_value(rk, e, j, w, h);
            (w, h) = if (index >> (l - e - 1)) & 1 == 1 { s.right } else { s.left };
        }
        (w, h)
    }

    /// `(ΔW, H)` of a root from its key `combine(keys[c], root)`.
    #[inline]
    fn root_value(&self, rootkey: u64) -> (f64, f64) {
        let root_len = self.spec.root_len();
        let mut rng = KeyedRng::new(combine(rootkey, ROOT_FIELD));
        let u1 = rng.normal();
        let u2 = rng.normal();
        (root_len.sqrt() * u1, (root_len / 12.0).sqrt() * u2)
    }

    /// The midpoint split of node `j` at level `e` (values `(w, h)`) of the root keyed `rootkey`.
    #[inline]
    fn split_value(&self, rootkey: u64, e: u32, j: u64, w: f64, h: f64) -> Split {
        split_keyed(rootkey, mix_field(node_field(e, j)), self.scales[e as usize], w, h)
    }

    /// Cache root `root` for every component (and forget the levels below the old one).
    fn load_root(&mut self, root: u64) {
        for c in 0..self.keys.len() {
            let rk = combine(self.keys[c], root);
            self.rootkey[c] = rk;
            let (w, h) = self.root_value(rk);
            self.vals[c] = [w, h, 0.0, 0.0];
        }
        self.root = root;
        self.parent.fill(NONE);
    }

    /// Make node `(root, depth, index)` available for every component; returns its lane
    /// offset (0 or 2) at level `depth` of `vals`.
    #[inline]
    fn ensure(&mut self, root: u64, depth: u32, index: u64) -> usize {
        if self.root != root {
            self.load_root(root);
        }
        if depth == 0 {
            return 0;
        }
        // Deepest level holding the requested node's ancestor (level 0 always holds the root).
        let mut e = depth;
        while e > 0 && self.parent[e as usize] != index >> (depth - e + 1) {
            e -= 1;
        }
        while e < depth {
            let anc = index >> (depth - e);
            self.split_level(e, anc);
            e += 1;
        }
        2 * (index & 1) as usize
    }

    /// Split node `anc` of level `e` (held at level `e`) for every component into level `e + 1`.
    fn split_level(&mut self, e: u32, anc: u64) {
        let m = self.keys.len();
        let side = if e == 0 { 0 } else { 2 * (anc & 1) as usize };
        let mixed = mix_field(node_field(e, anc));
        let scales = self.scales[e as usize];
        let (src, dst) = self.vals.split_at_mut((e as usize + 1) * m);
        let src = &src[e as usize * m..];
        for c in 0..m {
            let p = src[c];
            dst[c] = lanes(split_keyed(self.rootkey[c], mixed, scales, p[side], p[side + 1]));
        }
        self.parent[e as usize + 1] = anc;
    }

    /// Levels `1..=E` that form one chain from the root (each holds the children of a node
    /// the level above holds): `E`.
    fn chain(&self) -> u32 {
        if self.root == NONE {
            return 0;
        }
        let mut e = 1usize;
        while e < self.levels() {
            let p = self.parent[e];
            let ok = p != NONE && if e == 1 { p == 0 } else { p >> 1 == self.parent[e - 1] };
            if !ok {
                break;
            }
            e += 1;
        }
        e as u32 - 1
    }
}

/// The midpoint split of `(ΔW, H) = (w, h)` with the two normals of the stream keyed
/// `combine_mixed(rootkey, mixed)`, scaled by the level's `(√(len/16), √(len/12))`.
#[inline]
fn split_keyed(rootkey: u64, mixed: u64, (sz, sn): (f64, f64), w: f64, h: f64) -> Split {
    let mut rng = KeyedRng::new(combine_mixed(rootkey, mixed));
    let z = sz * rng.normal();
    let n = sn * rng.normal();
    midpoint_scaled(w, h, z, n)
}

/// A split as the cache's lanes `[ΔW_left, H_left, ΔW_right, H_right]`.
#[inline]
fn lanes(s: Split) -> [f64; 4] {
    [s.left.0, s.left.1, s.right.0, s.right.1]
}

/// Field of the split of node `j` at level `e`: `(j << 6) | (e + 1)` is unique per node
/// (`e + 1 ≤ 61 < 64`, `j < 2^e`) and never equals `ROOT_FIELD = 0`.
#[inline]
fn node_field(e: u32, j: u64) -> u64 {
    (j << 6) | (e as u64 + 1)
}

impl BrownianPath for BrownianTree {
    fn dim(&self) -> usize {
        self.keys.len()
    }

    fn set_keys(&mut self, keys: &[u64]) {
        let m = keys.len();
        let levels = self.levels();
        std::mem::swap(&mut self.keys, &mut self.old_keys);
        self.keys.clear();
        self.keys
            .extend(keys.iter().map(|&k| combine(combine(self.traj_key, TREE_TAG), k)));
        // Only the chain from the root is rebuilt for new components; deeper cached levels
        // from earlier walks are forgotten for everyone.
        if self.root == NONE {
            // Nothing cached yet: only the shapes change.
            self.vals.clear();
            self.vals.resize(levels * m, [0.0; 4]);
            self.rootkey.clear();
            self.rootkey.resize(m, 0);
            return;
        }
        let e_chain = self.chain();
        for e in e_chain as usize + 1..levels {
            self.parent[e] = NONE;
        }
        let m_old = self.old_keys.len();
        self.spare_vals.clear();
        self.spare_vals.resize(levels * m, [0.0; 4]);
        self.spare_rootkey.clear();
        self.spare_rootkey.resize(m, 0);
        let mut from = 0usize;
        for c in 0..m {
            let key = self.keys[c];
            match find_forward(&self.old_keys, key, &mut from) {
                Some(q) => {
                    self.spare_rootkey[c] = self.rootkey[q];
                    for e in 0..=e_chain as usize {
                        self.spare_vals[e * m + c] = self.vals[e * m_old + q];
                    }
                }
                None => {
                    let rk = combine(key, self.root);
                    self.spare_rootkey[c] = rk;
                    let (mut w, mut h) = self.root_value(rk);
                    self.spare_vals[c] = [w, h, 0.0, 0.0];
                    for e in 0..e_chain {
                        let anc = self.parent[e as usize + 1];
                        if e > 0 {
                            let side = 2 * (anc & 1) as usize;
                            let v = self.spare_vals[e as usize * m + c];
                            (w, h) = (v[side], v[side + 1]);
                        }
                        self.spare_vals[(e as usize + 1) * m + c] = lanes(self.split_value(rk, e, anc, w, h));
                    }
                }
            }
        }
        std::mem::swap(&mut self.vals, &mut self.spare_vals);
        std::mem::swap(&mut self.rootkey, &mut self.spare_rootkey);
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
        let m = self.keys.len();
        let l = spec.depth;
        let cell_len = (spec.t1 - spec.t0) / cells as f64;
        let dw = &mut dw[..m];
        dw.fill(0.0);
        if let Some(dz) = dz.as_deref_mut() {
            dz[..m].fill(0.0);
        }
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
            let side = self.ensure(root, depth, off >> lg);
            let level = &self.vals[depth as usize * m..(depth as usize + 1) * m];
            let len = cell_len * (1u64 << lg) as f64;
            match dz.as_deref_mut() {
                Some(dz) => {
                    for ((v, w), z) in level.iter().zip(dw.iter_mut()).zip(dz.iter_mut()) {
                        let (wn, hn) = (v[side], v[side + 1]);
                        chen_append(w, z, wn, dz_of(len, wn, hn), len);
                    }
                }
                None => {
                    for (v, w) in level.iter().zip(dw.iter_mut()) {
                        *w += v[side];
                    }
                }
            }
            u += 1u64 << lg;
        }
        Ok(())
    }
}
