//! Claims about the Brownian-path role (methods.md §0.1 and §1.1), tested one claim per test.
//!
//! Conventions used throughout:
//! - every Monte-Carlo check compares an estimator with its exact expectation in units of the
//!   estimator's exact standard error (SE), derived in the comment next to it, and accepts
//!   |deviation| ≤ `BAND` = 5 SE. For a Gaussian-like estimator a 5-SE excursion has
//!   probability ≈ 5.7e-7; the file makes ≈ 220 such checks, so an honest library passes with
//!   probability > 0.9998 for a random seed (the seeds here are fixed, so the outcome is
//!   deterministic), while a variance, covariance or bridge coefficient that is off by a few
//!   per cent or more shows up as tens to thousands of SEs.
//! - Moments with a known zero mean are estimated by raw sample means (no centring), so each
//!   estimator is an average of n i.i.d. terms and its SE is exactly sqrt(Var(term)/n).
//!   For centred jointly normal X, Y: Var(X²) = 2 Var(X)², Var(XY) = Var X Var Y + Cov(X,Y)²
//!   (from E[X²Y²] = Var X Var Y + 2 Cov²).
//! - Round-off checks use a tolerance that is a stated multiple of the unit round-off times the
//!   magnitude of the terms involved; a wrong formula misses by many orders of magnitude more.

use jetsde::Error;
use jetsde::brownian::bridge::{Split, dz_of, midpoint, split_at};
use jetsde::brownian::rng::{KeyedRng, combine, trajectory_key};
use jetsde::brownian::{BrownianPath, BrownianTree, GridPath, TreeSpec};

/// Acceptance band, in standard errors, of every Monte-Carlo check.
const BAND: f64 = 5.0;
const EPS: f64 = f64::EPSILON;

/// Assert `|est − expect| ≤ BAND·se`.
#[track_caller]
fn check(name: &str, est: f64, expect: f64, se: f64) {
    let dev = (est - expect) / se;
    assert!(
        dev.abs() <= BAND,
        "{name}: estimate {est:.6e}, expected {expect:.6e}, SE {se:.3e} -> deviation {dev:+.2} SE \
         (band ±{BAND} SE)"
    );
}

/// Sample mean of `f` over `s`.
fn mean<T: Copy>(s: &[T], f: impl Fn(T) -> f64) -> f64 {
    s.iter().map(|&x| f(x)).sum::<f64>() / s.len() as f64
}

/// A uniform integer in `0..n` from a hash of `(key, i)` (modulo bias ≲ n/2⁶⁴, irrelevant).
fn uniform_below(key: u64, i: u64, n: u64) -> u64 {
    combine(key, i) % n
}

/// Number of lattice cells of a tree.
fn cells(spec: &TreeSpec) -> u64 {
    spec.roots << spec.depth
}

/// Lattice time `i` of a tree, computed the way a user would compute it.
fn tt(spec: &TreeSpec, i: u64) -> f64 {
    spec.t0 + (spec.t1 - spec.t0) * i as f64 / cells(spec) as f64
}

/// `(ΔW, ΔZ)` of component 0 over `[t0, t1]`.
fn inc1(p: &mut dyn BrownianPath, t0: f64, t1: f64) -> (f64, f64) {
    let mut dw = vec![0.0; p.dim()];
    let mut dz = vec![0.0; p.dim()];
    p.increment(t0, t1, &mut dw, Some(&mut dz)).unwrap();
    (dw[0], dz[0])
}

/// `ΔW` then `ΔZ` of every component over `[t0, t1]`, as bit patterns.
fn inc_bits(p: &mut dyn BrownianPath, t0: f64, t1: f64) -> Vec<u64> {
    let m = p.dim();
    let mut dw = vec![0.0; m];
    let mut dz = vec![0.0; m];
    p.increment(t0, t1, &mut dw, Some(&mut dz)).unwrap();
    dw.iter().chain(dz.iter()).map(|x| x.to_bits()).collect()
}

// ---------------------------------------------------------------------------------------------
// Claim 1: one interval of length h has the joint law of methods.md §0.1 / §1.1.
// ---------------------------------------------------------------------------------------------

/// Check, from n i.i.d. samples of `(ΔW, ΔZ)` over an interval of length `h`:
/// E ΔW = 0, E ΔZ = 0, Var ΔW = h, Var ΔZ = h³/3, Cov(ΔW, ΔZ) = h²/2, and for
/// H = ΔZ/h − ΔW/2: Var H = h/12, Cov(ΔW, H) = 0, E[ΔW² H²] = h²/12 (independence, not just
/// zero correlation).
fn check_pair_law(name: &str, h: f64, s: &[(f64, f64)]) {
    let n = s.len() as f64;
    let hl = |w: f64, z: f64| z / h - 0.5 * w;
    let (vw, vz, cwz, vh) = (h, h * h * h / 3.0, h * h / 2.0, h / 12.0);
    // E ΔW = 0, SE = sqrt(Var ΔW / n).
    check(
        &format!("{name}: E dW"),
        mean(s, |(w, _)| w),
        0.0,
        (vw / n).sqrt(),
    );
    // E ΔZ = 0, SE = sqrt(Var ΔZ / n).
    check(
        &format!("{name}: E dZ"),
        mean(s, |(_, z)| z),
        0.0,
        (vz / n).sqrt(),
    );
    // E ΔW² = h; Var(ΔW²) = 2h².
    check(
        &format!("{name}: Var dW"),
        mean(s, |(w, _)| w * w),
        vw,
        vw * (2.0 / n).sqrt(),
    );
    // E ΔZ² = h³/3; Var(ΔZ²) = 2(h³/3)².
    check(
        &format!("{name}: Var dZ"),
        mean(s, |(_, z)| z * z),
        vz,
        vz * (2.0 / n).sqrt(),
    );
    // E ΔWΔZ = h²/2; Var(ΔWΔZ) = Var ΔW Var ΔZ + Cov² = h⁴/3 + h⁴/4 = 7h⁴/12.
    check(
        &format!("{name}: Cov(dW,dZ)"),
        mean(s, |(w, z)| w * z),
        cwz,
        ((vw * vz + cwz * cwz) / n).sqrt(),
    );
    // E H² = h/12; Var(H²) = 2(h/12)².
    check(
        &format!("{name}: Var H"),
        mean(s, |(w, z)| hl(w, z).powi(2)),
        vh,
        vh * (2.0 / n).sqrt(),
    );
    // E[ΔW H] = 0; Var(ΔW H) = Var ΔW Var H = h²/12.
    check(
        &format!("{name}: Cov(dW,H)"),
        mean(s, |(w, z)| w * hl(w, z)),
        0.0,
        (vw * vh / n).sqrt(),
    );
    // E[ΔW² H²] = h·h/12 if independent; Var(ΔW²H²) = E ΔW⁴ E H⁴ − (h²/12)² = 9h⁴/144 − h⁴/144.
    check(
        &format!("{name}: E[dW^2 H^2]"),
        mean(s, |(w, z)| (w * hl(w, z)).powi(2)),
        vw * vh,
        ((9.0 - 1.0) * (vw * vh).powi(2) / n).sqrt(),
    );
}

/// Check that adjacent intervals A (length ha) and B (length hb) are independent at second
/// order: E[ΔW_A ΔW_B] = E[H_A H_B] = E[ΔW_A H_B] = E[H_A ΔW_B] = 0, each with
/// SE = sqrt(Var X Var Y / n) (product of independent centred variables).
fn check_adjacent_independent(name: &str, ha: f64, a: &[(f64, f64)], hb: f64, b: &[(f64, f64)]) {
    assert_eq!(a.len(), b.len());
    let n = a.len() as f64;
    let pairs: Vec<(f64, f64, f64, f64)> = a
        .iter()
        .zip(b)
        .map(|(&(wa, za), &(wb, zb))| (wa, za / ha - 0.5 * wa, wb, zb / hb - 0.5 * wb))
        .collect();
    let se = |va: f64, vb: f64| (va * vb / n).sqrt();
    check(
        &format!("{name}: E[dW_A dW_B]"),
        mean(&pairs, |p| p.0 * p.2),
        0.0,
        se(ha, hb),
    );
    check(
        &format!("{name}: E[H_A H_B]"),
        mean(&pairs, |p| p.1 * p.3),
        0.0,
        se(ha / 12.0, hb / 12.0),
    );
    check(
        &format!("{name}: E[dW_A H_B]"),
        mean(&pairs, |p| p.0 * p.3),
        0.0,
        se(ha, hb / 12.0),
    );
    check(
        &format!("{name}: E[H_A dW_B]"),
        mean(&pairs, |p| p.1 * p.2),
        0.0,
        se(ha / 12.0, hb),
    );
}

/// For trajectories `0..n` of `seed`, the samples of component `key` of a tree over each of
/// the lattice intervals `ivs` (in cells).
fn tree_samples(spec: TreeSpec, seed: u64, key: u64, n: u64, ivs: &[(u64, u64)]) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = (0..ivs.len()).map(|_| Vec::with_capacity(n as usize)).collect();
    for i in 0..n {
        let mut tree = BrownianTree::new(spec, trajectory_key(seed, i), &[key]).unwrap();
        for (k, &(a, b)) in ivs.iter().enumerate() {
            out[k].push(inc1(&mut tree, tt(&spec, a), tt(&spec, b)));
        }
    }
    out
}

/// n = 200000 trajectories per configuration: with the bands above, the relative SE of a
/// variance estimate is sqrt(2/n) ≈ 0.32%, of the ΔW–ΔZ covariance sqrt(7/3)/sqrt(n) ≈ 0.34%,
/// so the 5-SE band is ≈ ±1.7% — a factor-of-two (or a 1/2 ↔ 1/3) error cannot pass.
const N_LAW: u64 = 200_000;

#[test]
fn law_tree_root_interval() {
    // A single root, depth 0: the root draw itself, h = 1.
    let spec = TreeSpec {
        t0: 0.0,
        t1: 1.0,
        roots: 1,
        depth: 0,
    };
    let s = tree_samples(spec, 101, 0, N_LAW, &[(0, 1)]);
    check_pair_law("tree root h=1", 1.0, &s[0]);
}

#[test]
fn law_tree_non_dyadic_roots() {
    // 5 roots on [0, 1.3] (root length 0.26), depth 3. Query a whole root (root 2) and a
    // depth-1 node of root 4, and check that adjacent roots are independent.
    let spec = TreeSpec {
        t0: 0.0,
        t1: 1.3,
        roots: 5,
        depth: 3,
    };
    let ivs = [(16, 24), (24, 32), (36, 40)];
    let s = tree_samples(spec, 102, 7, N_LAW, &ivs);
    let root = 1.3 / 5.0;
    check_pair_law("tree roots=5 root 2", root, &s[0]);
    check_pair_law("tree roots=5 root 3", root, &s[1]);
    check_pair_law("tree roots=5 half of root 4", root / 2.0, &s[2]);
    check_adjacent_independent("tree roots=5 roots 2|3", root, &s[0], root, &s[1]);
}

#[test]
fn law_tree_deep_level() {
    // 5 roots on [0, 1.3], depth 12. In root 3, the depth-10 nodes 516, 517 (siblings) and
    // 518 (a cousin of 517) — each is reached by 10 midpoint bridges, so this tests the bridge
    // law, not the root draw — and a 7-cell interval [4·517 + 1, 4·518 + 4) made of depth-12,
    // depth-11 and depth-10 nodes of different ancestors (its law must be that of length 7δ).
    let spec = TreeSpec {
        t0: 0.0,
        t1: 1.3,
        roots: 5,
        depth: 12,
    };
    let d = 1.3 / cells(&spec) as f64; // depth-12 cell
    let base = 3 << 12;
    let node = |j: u64| (base + 4 * j, base + 4 * j + 4);
    let ivs = [
        node(516),
        node(517),
        node(518),
        (base + 4 * 517 + 1, base + 4 * 518 + 4),
    ];
    let s = tree_samples(spec, 103, 11, N_LAW, &ivs);
    let h10 = 4.0 * d;
    check_pair_law("tree depth-10 node 516", h10, &s[0]);
    check_pair_law("tree depth-10 node 517", h10, &s[1]);
    check_pair_law("tree depth-10 node 518", h10, &s[2]);
    check_pair_law("tree 7-cell composite", 7.0 * d, &s[3]);
    check_adjacent_independent("tree siblings 516|517", h10, &s[0], h10, &s[1]);
    check_adjacent_independent("tree cousins 517|518", h10, &s[1], h10, &s[2]);
}

#[test]
fn law_tree_across_root_boundary() {
    // for_step_counts(0, 2, [3, 12], 4): roots 3, depth 2 + 4 = 6, 192 cells. The interval
    // [60, 70) straddles the boundary between roots 0 and 1 (cell 64): its law is that of a
    // length-10δ interval only if the roots are independent and the pieces compose correctly.
    let spec = TreeSpec::for_step_counts(0.0, 2.0, &[3, 12], 4).unwrap();
    assert_eq!((spec.roots, spec.depth), (3, 6));
    let d = 2.0 / 192.0;
    let s = tree_samples(spec, 104, 2, N_LAW, &[(60, 70)]);
    check_pair_law("tree across roots", 10.0 * d, &s[0]);
}

#[test]
fn law_grid() {
    // Grid with origin 0.1 and cell 0.003: one cell (n = 1234), the next cell, and 17 cells.
    let (origin, cell) = (0.1, 0.003);
    let t = |k: u64| origin + k as f64 * cell;
    let mut one = Vec::new();
    let mut next = Vec::new();
    let mut many = Vec::new();
    for i in 0..N_LAW {
        let mut g = GridPath::new(origin, cell, trajectory_key(105, i), &[5]).unwrap();
        one.push(inc1(&mut g, t(1234), t(1235)));
        next.push(inc1(&mut g, t(1235), t(1236)));
        many.push(inc1(&mut g, t(3000), t(3017)));
    }
    check_pair_law("grid one cell", cell, &one);
    check_pair_law("grid next cell", cell, &next);
    check_pair_law("grid 17 cells", 17.0 * cell, &many);
    check_adjacent_independent("grid cells 1234|1235", cell, &one, cell, &next);
}

// ---------------------------------------------------------------------------------------------
// Claim 2: intervals compose by Chen's relation.
// ---------------------------------------------------------------------------------------------

/// Check ΔW_ac = ΔW_ab + ΔW_bc and ΔZ_ac = ΔZ_ab + ΔZ_bc + (c − b)ΔW_ab to 1e-12 relative.
///
/// Tolerance: both sides are sums of at most ~2·(depth + 1) ≈ 20 node values (tree) or of
/// ≤ 400 cells (grid) in different groupings; recursive summation errs by at most
/// (terms)·eps·Σ|terms|, i.e. ≲ 400·2.2e-16 ≈ 1e-13 relative to the magnitudes below
/// (magnitudes of the pieces plus a floor of the interval's natural size, so a chance
/// cancellation does not make the tolerance vanish). A wrong Chen weight (e.g. (c − a) or
/// omitted) errs by O((c − b)|ΔW_ab|), i.e. O(1) relative.
/// Returns the largest observed error relative to its tolerance scale.
fn check_chen(p: &mut dyn BrownianPath, a: f64, b: f64, c: f64) -> f64 {
    let m = p.dim();
    let (mut wab, mut zab) = (vec![0.0; m], vec![0.0; m]);
    let (mut wbc, mut zbc) = (vec![0.0; m], vec![0.0; m]);
    let (mut wac, mut zac) = (vec![0.0; m], vec![0.0; m]);
    p.increment(a, b, &mut wab, Some(&mut zab)).unwrap();
    p.increment(b, c, &mut wbc, Some(&mut zbc)).unwrap();
    p.increment(a, c, &mut wac, Some(&mut zac)).unwrap();
    let mut worst = 0.0f64;
    for j in 0..m {
        let sw = wab[j].abs() + wbc[j].abs() + (c - a).sqrt();
        let sz = zab[j].abs() + zbc[j].abs() + (c - b) * wab[j].abs() + (c - a).powf(1.5);
        let ew = (wac[j] - (wab[j] + wbc[j])).abs() / sw;
        let ez = (zac[j] - (zab[j] + zbc[j] + (c - b) * wab[j])).abs() / sz;
        assert!(
            ew <= 1e-12,
            "Chen dW fails on [{a}, {b}, {c}] comp {j}: rel err {ew:e}"
        );
        assert!(
            ez <= 1e-12,
            "Chen dZ fails on [{a}, {b}, {c}] comp {j}: rel err {ez:e}"
        );
        worst = worst.max(ew).max(ez);
    }
    worst
}

#[test]
fn chen_composition_tree() {
    // 3 roots on [−0.4, 1.1], depth 9 (1536 cells), two components, several trajectories;
    // 3000 random lattice triples a < b < c plus structured ones (whole roots split at their
    // midpoint, so [a, c] is a single node and [a, b], [b, c] its children; and a triple
    // spanning all three roots).
    let spec = TreeSpec {
        t0: -0.4,
        t1: 1.1,
        roots: 3,
        depth: 9,
    };
    let nc = cells(&spec);
    let mut worst = 0.0f64;
    for traj in 0..4 {
        let mut tree = BrownianTree::new(spec, trajectory_key(201, traj), &[5, 6]).unwrap();
        for r in 0..3 {
            let a = r * 512;
            worst = worst.max(check_chen(
                &mut tree,
                tt(&spec, a),
                tt(&spec, a + 256),
                tt(&spec, a + 512),
            ));
            worst = worst.max(check_chen(
                &mut tree,
                tt(&spec, a),
                tt(&spec, a + 1),
                tt(&spec, a + 512),
            ));
        }
        worst = worst.max(check_chen(&mut tree, tt(&spec, 0), tt(&spec, 700), tt(&spec, nc)));
        for i in 0..750 {
            let key = combine(202, traj);
            let mut p = [
                uniform_below(key, 3 * i, nc + 1),
                uniform_below(key, 3 * i + 1, nc + 1),
                uniform_below(key, 3 * i + 2, nc + 1),
            ];
            p.sort_unstable();
            if p[0] == p[1] || p[1] == p[2] {
                continue;
            }
            worst = worst.max(check_chen(
                &mut tree,
                tt(&spec, p[0]),
                tt(&spec, p[1]),
                tt(&spec, p[2]),
            ));
        }
    }
    eprintln!("chen_composition_tree: worst relative error {worst:.2e}");
}

#[test]
fn chen_composition_grid() {
    // Grid with origin 0.25 and the non-binary cell 0.01; 3000 random whole-cell triples with
    // a in 0..5000 and pieces of 1..200 cells.
    let (origin, cell) = (0.25, 0.01);
    let t = |k: u64| origin + k as f64 * cell;
    let mut worst = 0.0f64;
    for traj in 0..3 {
        let mut g = GridPath::new(origin, cell, trajectory_key(203, traj), &[1, 2, 3]).unwrap();
        for i in 0..1000 {
            let key = combine(204, traj);
            let a = uniform_below(key, 3 * i, 5000);
            let b = a + 1 + uniform_below(key, 3 * i + 1, 200);
            let c = b + 1 + uniform_below(key, 3 * i + 2, 200);
            worst = worst.max(check_chen(&mut g, t(a), t(b), t(c)));
        }
    }
    eprintln!("chen_composition_grid: worst relative error {worst:.2e}");
}

// ---------------------------------------------------------------------------------------------
// Claim 3: ΔZ is the time integral of the same W.
// ---------------------------------------------------------------------------------------------

#[test]
fn dz_is_integral_of_w_exact_piecewise() {
    // Tree with one root on [0, 2], depth 14. At level k (r = 2^k steps of δ = 2/r) query the
    // fine (ΔW_i, ΔZ_i), build W(t_i) by cumulative sum and integrate W exactly piecewise:
    //   ∫_0^T W ds = Σ_i [ΔZ_i + δ W(t_i)]    (= Σ_i [ΔZ_i + (r − 1 − i) δ ΔW_i], Chen's form
    //                                           with the weight measured from the *end* of
    //                                           step i),
    // which must equal the coarse ΔZ over [0, T] and W(T) the coarse ΔW; likewise on an inner
    // sub-interval [t_p, t_q]: Σ_{i=p}^{q−1} [ΔZ_i + δ (W(t_i) − W(t_p))].
    //
    // Tolerance: recursive summation of r terms errs by ≤ (r − 1)·eps·Σ|terms|; the tree's own
    // composition adds ≲ 20·eps relative. We allow 4·(r + 20)·eps·Σ|terms| (≈ 1.5e-11·Σ|terms| at
    // r = 2^14). The classic slip — weight (r − i)δ instead of (r − 1 − i)δ — errs by δ·W(T)
    // ~ 1e-4, and a ΔZ not tied to W errs by O(δ^{1/2}) ≳ 1e-2.
    let (t0, t1, depth) = (0.0, 2.0, 14u32);
    let spec = TreeSpec {
        t0,
        t1,
        roots: 1,
        depth,
    };
    let mut worst = 0.0f64;
    for traj in 0..3 {
        let mut tree = BrownianTree::new(spec, trajectory_key(301, traj), &[21]).unwrap();
        let (wc, zc) = inc1(&mut tree, t0, t1);
        for k in [1u32, 3, 7, 11, 14] {
            let r = 1u64 << k;
            let step = 1u64 << (depth - k);
            let delta = (t1 - t0) / r as f64;
            let fine: Vec<(f64, f64)> = (0..r)
                .map(|i| inc1(&mut tree, tt(&spec, i * step), tt(&spec, (i + 1) * step)))
                .collect();
            let mut wpath = vec![0.0; r as usize + 1];
            for i in 0..r as usize {
                wpath[i + 1] = wpath[i] + fine[i].0;
            }
            let tol = |scale: f64, nterms: u64| 4.0 * (nterms + 20) as f64 * EPS * scale;
            // W(T).
            let sw: f64 = fine.iter().map(|f| f.0.abs()).sum();
            let e = (wpath[r as usize] - wc).abs();
            assert!(
                e <= tol(sw, r),
                "k={k}: W(T) = {} vs coarse dW {wc}",
                wpath[r as usize]
            );
            worst = worst.max(e / (4.0 * (r + 20) as f64 * EPS * sw));
            // Piecewise-exact integral, W-form and Chen-weight form.
            let iw: f64 = (0..r as usize).map(|i| fine[i].1 + delta * wpath[i]).sum();
            let ic: f64 = (0..r as usize)
                .map(|i| fine[i].1 + (r as usize - 1 - i) as f64 * delta * fine[i].0)
                .sum();
            let sz: f64 = (0..r as usize)
                .map(|i| {
                    fine[i].1.abs()
                        + delta * wpath[i].abs()
                        + (r as usize - 1 - i) as f64 * delta * fine[i].0.abs()
                })
                .sum();
            for (form, val) in [("W-form", iw), ("Chen-weight form", ic)] {
                let e = (val - zc).abs();
                assert!(
                    e <= tol(sz, r),
                    "k={k}: ∫W ({form}) = {val:.17e} vs coarse dZ {zc:.17e}"
                );
                worst = worst.max(e / (4.0 * (r + 20) as f64 * EPS * sz));
            }
            // Inner sub-interval [t_p, t_q].
            if r >= 8 {
                let (p, q) = (r / 8 + 1, 7 * r / 8 - 1);
                let (ws, zs) = inc1(&mut tree, tt(&spec, p * step), tt(&spec, q * step));
                let (p, q) = (p as usize, q as usize);
                let iz: f64 = (p..q).map(|i| fine[i].1 + delta * (wpath[i] - wpath[p])).sum();
                let sz: f64 = (p..q)
                    .map(|i| fine[i].1.abs() + delta * (wpath[i] - wpath[p]).abs())
                    .sum();
                let e = (iz - zs).abs();
                assert!(e <= tol(sz, r), "k={k}: inner ∫W = {iz:.17e} vs dZ {zs:.17e}");
                let ew = (wpath[q] - wpath[p] - ws).abs();
                assert!(ew <= tol(sw, r), "k={k}: inner W difference vs dW");
            }
        }
    }
    eprintln!("dz_is_integral_of_w_exact_piecewise: worst error / tolerance {worst:.2e}");
}

#[test]
fn dz_is_integral_of_w_trapezoid_convergence() {
    // The coarse ΔZ over [0, T] against the trapezoid quadrature Q_k of the fine path W(t_i) at
    // level k (r = 2^k steps of δ = T/r). The quadrature error is
    //   E_k = ΔZ − Q_k = Σ_i [ΔZ_i − δ ΔW_i / 2] = Σ_i δ H_i,
    // with the H_i i.i.d. N(0, δ/12): each step contributes an error of standard deviation
    // δ^{3/2}/√12, and r = T/δ independent steps give E_k ~ N(0, r δ³/12) = N(0, T δ²/12).
    // So the RMS error is ∝ δ (halves per level) and the mean-square error quarters per level.
    // If ΔZ were not the integral of the same W (e.g. an independently bridged auxiliary
    // process), E_k would not tend to 0 and the ratio below would grow like 4^k.
    //
    // Check: over n = 2000 trajectories, mean(E_k²) / (T δ_k² / 12) = 1 at every level
    // k = 0..10 (which pins both the constant and the 4x-per-level decrease); E_k² / Var is χ²₁
    // (variance 2), so SE = sqrt(2/n) ≈ 0.032, band ±0.16. (The levels share a path, so the
    // eleven checks are correlated; each one is still a valid 5-SE check.)
    let (t0, t1, depth) = (0.0, 1.5, 10u32);
    let big_t = t1 - t0;
    let spec = TreeSpec {
        t0,
        t1,
        roots: 1,
        depth,
    };
    let n = 2000u64;
    let mut ms = vec![0.0; depth as usize + 1];
    for traj in 0..n {
        let mut tree = BrownianTree::new(spec, trajectory_key(302, traj), &[4]).unwrap();
        let (_, zc) = inc1(&mut tree, t0, t1);
        for k in 0..=depth {
            let r = 1u64 << k;
            let step = 1u64 << (depth - k);
            let delta = big_t / r as f64;
            let (mut w, mut q) = (0.0, 0.0);
            for i in 0..r {
                let (dw, _) = inc1(&mut tree, tt(&spec, i * step), tt(&spec, (i + 1) * step));
                q += delta * (w + 0.5 * dw); // δ (W(t_i) + W(t_{i+1})) / 2
                w += dw;
            }
            ms[k as usize] += (zc - q).powi(2) / n as f64;
        }
    }
    for k in 0..=depth {
        let delta = big_t / (1u64 << k) as f64;
        let var = big_t * delta * delta / 12.0;
        check(
            &format!("trapezoid MS error / (T delta^2/12) at level {k}"),
            ms[k as usize] / var,
            1.0,
            (2.0 / n as f64).sqrt(),
        );
    }
    eprintln!("trapezoid MS errors by level: {ms:?}");
}

// ---------------------------------------------------------------------------------------------
// Claim 4: answers do not depend on the order of queries.
// ---------------------------------------------------------------------------------------------

/// Fisher–Yates permutation of `0..n` from hashed randomness.
fn shuffled(n: usize, key: u64) -> Vec<usize> {
    let mut v: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        let j = uniform_below(key, i as u64, i as u64 + 1) as usize;
        v.swap(i, j);
    }
    v
}

/// Query `ivs` in the order `order` on `p`; result indexed like `ivs`.
fn answers(p: &mut dyn BrownianPath, ivs: &[(f64, f64)], order: &[usize]) -> Vec<Vec<u64>> {
    let mut out = vec![Vec::new(); ivs.len()];
    for &k in order {
        out[k] = inc_bits(p, ivs[k].0, ivs[k].1);
    }
    out
}

/// Run the order-independence protocol: forward on a fresh path, then reverse, shuffled and
/// interleaved (with `distractors`) on reused and fresh paths; all bit-identical.
fn check_order_independence(
    make: &dyn Fn() -> Box<dyn BrownianPath>,
    ivs: &[(f64, f64)],
    distractors: &[(f64, f64)],
) {
    let n = ivs.len();
    let fwd: Vec<usize> = (0..n).collect();
    let rev: Vec<usize> = (0..n).rev().collect();
    let shuf = shuffled(n, 401);
    let mut p = make();
    let reference = answers(p.as_mut(), ivs, &fwd);
    // Reused path (warm cache), reverse and shuffled.
    assert!(
        answers(p.as_mut(), ivs, &rev) == reference,
        "reverse order on a reused path differs"
    );
    assert!(
        answers(p.as_mut(), ivs, &shuf) == reference,
        "shuffled order on a reused path differs"
    );
    // Fresh paths, reverse and shuffled.
    assert!(
        answers(make().as_mut(), ivs, &rev) == reference,
        "reverse order on a fresh path differs"
    );
    assert!(
        answers(make().as_mut(), ivs, &shuf) == reference,
        "shuffled order on a fresh path differs"
    );
    // Interleaved with queries at other depths / places, and without ΔZ requested.
    let mut q = make();
    let m = q.dim();
    for (j, &k) in shuf.iter().enumerate() {
        let d = distractors[j % distractors.len()];
        let _ = inc_bits(q.as_mut(), d.0, d.1);
        let mut dw = vec![0.0; m];
        q.increment(ivs[k].0, ivs[k].1, &mut dw, None).unwrap();
        let dw_bits: Vec<u64> = dw.iter().map(|x| x.to_bits()).collect();
        assert_eq!(
            dw_bits[..],
            reference[k][..m],
            "interleaved dW-only query {k} differs"
        );
        let d2 = distractors[(7 * j + 3) % distractors.len()];
        let _ = inc_bits(q.as_mut(), d2.0, d2.1);
        assert_eq!(
            inc_bits(q.as_mut(), ivs[k].0, ivs[k].1),
            reference[k],
            "interleaved query {k} differs"
        );
    }
}

#[test]
fn query_order_independence_tree() {
    // 3 roots on [0.2, 1.7], depth 9, three components. Intervals: every depth-5 step (16
    // cells) and 200 random lattice intervals; distractors: 300 random intervals at all depths.
    let spec = TreeSpec {
        t0: 0.2,
        t1: 1.7,
        roots: 3,
        depth: 9,
    };
    let nc = cells(&spec);
    let rand_iv = |key: u64, i: u64| {
        let a = uniform_below(key, 2 * i, nc);
        let b = a + 1 + uniform_below(key, 2 * i + 1, nc - a);
        (tt(&spec, a), tt(&spec, b))
    };
    let mut ivs: Vec<(f64, f64)> = (0..nc / 16)
        .map(|i| (tt(&spec, 16 * i), tt(&spec, 16 * (i + 1))))
        .collect();
    ivs.extend((0..200).map(|i| rand_iv(402, i)));
    let distractors: Vec<(f64, f64)> = (0..300).map(|i| rand_iv(403, i)).collect();
    let key = trajectory_key(404, 17);
    let make = || Box::new(BrownianTree::new(spec, key, &[4, 8, 15]).unwrap()) as Box<dyn BrownianPath>;
    check_order_independence(&make, &ivs, &distractors);
}

#[test]
fn query_order_independence_grid() {
    // Grid with origin −1 and cell 1/30; steps of 4 cells and 200 random whole-cell intervals.
    let (origin, cell) = (-1.0, 1.0 / 30.0);
    let t = |k: u64| origin + k as f64 * cell;
    let rand_iv = |key: u64, i: u64| {
        let a = uniform_below(key, 2 * i, 2000);
        let b = a + 1 + uniform_below(key, 2 * i + 1, 300);
        (t(a), t(b))
    };
    let mut ivs: Vec<(f64, f64)> = (0..200).map(|i| (t(4 * i), t(4 * i + 4))).collect();
    ivs.extend((0..200).map(|i| rand_iv(405, i)));
    let distractors: Vec<(f64, f64)> = (0..300).map(|i| rand_iv(406, i)).collect();
    let key = trajectory_key(407, 3);
    let make = || Box::new(GridPath::new(origin, cell, key, &[4, 8, 15]).unwrap()) as Box<dyn BrownianPath>;
    check_order_independence(&make, &ivs, &distractors);
}

// ---------------------------------------------------------------------------------------------
// Claim 5: the bridges sample the exact conditional law and satisfy Chen exactly.
// ---------------------------------------------------------------------------------------------

/// Chen's relation in H form, hH = aH₁ + bH₂ + ½(bΔW₁ − aΔW₂), and ΔW = ΔW₁ + ΔW₂, to
/// round-off: each side is a handful (< 10) of flops on terms of the magnitudes summed in
/// `scale`, so the error is ≲ 10·eps·scale; we allow 32·eps·scale.
#[track_caller]
fn check_split_chen(h: f64, a: f64, w: f64, hh: f64, s: &Split) {
    let b = h - a;
    let ((w1, h1), (w2, h2)) = (s.left, s.right);
    let rhs = a * h1 + b * h2 + 0.5 * (b * w1 - a * w2);
    let scale = (h * hh).abs() + (a * h1).abs() + (b * h2).abs() + 0.5 * ((b * w1).abs() + (a * w2).abs());
    assert!(
        (h * hh - rhs).abs() <= 32.0 * EPS * scale,
        "Chen H-form: {} vs {rhs}",
        h * hh
    );
    let sw = w.abs() + w1.abs() + w2.abs();
    assert!(
        (w - (w1 + w2)).abs() <= 4.0 * EPS * sw,
        "dW split: {w} vs {w1} + {w2}"
    );
    // The same in ΔZ form (methods.md Chen): ΔZ = ΔZ₁ + ΔZ₂ + bΔW₁.
    let (z, z1, z2) = (dz_of(h, w, hh), dz_of(a, w1, h1), dz_of(b, w2, h2));
    let szz = z.abs() + z1.abs() + z2.abs() + (b * w1).abs() + scale;
    assert!(
        (z - (z1 + z2 + b * w1)).abs() <= 64.0 * EPS * szz,
        "Chen dZ-form: {z} vs {}",
        z1 + z2 + b * w1
    );
}

/// Conditional-law checks of a split of the parent `(w, hh)` over `[0, h]` at `a`, from
/// `n` samples of `draw(rng) -> Split`.
///
/// Claims (methods.md §1.1, derived from the independent-pieces law: ξ = (b/h)ΔW₁ − (a/h)ΔW₂
/// has Var ab/h, Cov(ξ, H) = ab/(2h), Cov(H₁, H) = a²/(12h), Var H = h/12):
///   E[ξ|H] = 6ab/h² H, Var(ξ|H) = ab(a³ + b³)/h⁴,
///   E[H₁|H] = a²/h² H, Var(H₁|H) = (a/12)(1 − a³/h³),
///   E[H₂|H] = b²/h² H, Var(H₂|H) = (b/12)(1 − b³/h³),
///   Cov(ξ, H₁|H) = −a³b/(2h³).
/// SEs: mean — sqrt(Var/n); variance about the known mean — Var·sqrt(2/n);
/// covariance about the known means — sqrt((Var ξ Var H₁ + Cov²)/n).
fn check_split_conditional(
    name: &str,
    h: f64,
    a: f64,
    w: f64,
    hh: f64,
    n: usize,
    draw: &dyn Fn(&mut KeyedRng) -> Split,
) {
    let b = h - a;
    let mut rng = KeyedRng::new(combine(501, (h.to_bits() ^ a.to_bits()) ^ hh.to_bits()));
    let mut xs = Vec::with_capacity(n);
    for _ in 0..n {
        let s = draw(&mut rng);
        check_split_chen(h, a, w, hh, &s);
        xs.push((s.left.0 - a / h * w, s.left.1, s.right.1));
    }
    let nf = n as f64;
    let (m_xi, m_h1, m_h2) = (
        6.0 * a * b / (h * h) * hh,
        a * a / (h * h) * hh,
        b * b / (h * h) * hh,
    );
    let v_xi = a * b * (a.powi(3) + b.powi(3)) / h.powi(4);
    let v_h1 = a / 12.0 * (1.0 - (a / h).powi(3));
    let v_h2 = b / 12.0 * (1.0 - (b / h).powi(3));
    let c_xh1 = -a.powi(3) * b / (2.0 * h.powi(3));
    check(
        &format!("{name}: E[xi|H]"),
        mean(&xs, |x| x.0),
        m_xi,
        (v_xi / nf).sqrt(),
    );
    check(
        &format!("{name}: E[H1|H]"),
        mean(&xs, |x| x.1),
        m_h1,
        (v_h1 / nf).sqrt(),
    );
    check(
        &format!("{name}: E[H2|H]"),
        mean(&xs, |x| x.2),
        m_h2,
        (v_h2 / nf).sqrt(),
    );
    check(
        &format!("{name}: Var(xi|H)"),
        mean(&xs, |x| (x.0 - m_xi).powi(2)),
        v_xi,
        v_xi * (2.0 / nf).sqrt(),
    );
    check(
        &format!("{name}: Var(H1|H)"),
        mean(&xs, |x| (x.1 - m_h1).powi(2)),
        v_h1,
        v_h1 * (2.0 / nf).sqrt(),
    );
    check(
        &format!("{name}: Var(H2|H)"),
        mean(&xs, |x| (x.2 - m_h2).powi(2)),
        v_h2,
        v_h2 * (2.0 / nf).sqrt(),
    );
    check(
        &format!("{name}: Cov(xi,H1|H)"),
        mean(&xs, |x| (x.0 - m_xi) * (x.1 - m_h1)),
        c_xh1,
        ((v_xi * v_h1 + c_xh1 * c_xh1) / nf).sqrt(),
    );
}

/// n = 1e6 samples per configuration: relative SE of a variance ≈ 0.14%, band ±0.7%; the parent
/// H is set to ±(1.5–2.5) of its standard deviation so that the conditional-mean slopes are
/// tested (a wrong slope coefficient of even 2% shifts a mean by ≫ 5 SE).
const N_BRIDGE: usize = 1_000_000;

#[test]
fn bridge_split_at_conditional_law() {
    for (name, h, a, wsd, hsd) in [
        ("split_at h=1 a=0.3", 1.0, 0.3, 0.7, 2.0),
        ("split_at h=0.02 a=0.013", 0.02, 0.013, -1.2, -1.5),
        ("split_at h=2 a=1.9", 2.0, 1.9, 0.0, 2.5),
    ] {
        let (w, hh) = (wsd * f64::sqrt(h), hsd * f64::sqrt(h / 12.0));
        check_split_conditional(name, h, a, w, hh, N_BRIDGE, &|r: &mut KeyedRng| {
            split_at(h, a, w, hh, [r.normal(), r.normal(), r.normal()])
        });
    }
}

#[test]
fn bridge_midpoint_conditional_law() {
    for (name, h, wsd, hsd) in [
        ("midpoint h=0.5", 0.5, 0.3, 2.2),
        ("midpoint h=1e-3", 1e-3, -2.0, -1.7),
    ] {
        let (w, hh) = (wsd * f64::sqrt(h), hsd * f64::sqrt(h / 12.0));
        check_split_conditional(name, h, h / 2.0, w, hh, N_BRIDGE, &|r: &mut KeyedRng| {
            midpoint(h, w, hh, r.normal(), r.normal())
        });
    }
}

#[test]
fn bridge_pieces_do_not_depend_on_parent_dw() {
    // ΔW is independent of (ξ, H₁, H₂): with the same normals, H₁ and H₂ must not change with
    // the parent ΔW at all (bit for bit) and ξ = ΔW₁ − (a/h)ΔW only by the round-off of
    // forming and removing (a/h)ΔW (≤ 4·eps·(|(a/h)ΔW| + |ΔW₁|)).
    let mut rng = KeyedRng::new(502);
    for i in 0..1000 {
        let (h, a) = if i % 2 == 0 {
            (0.7, 0.7 * 0.37)
        } else {
            (0.7, 0.35)
        };
        let hh = 0.1 * rng.normal();
        let u = [rng.normal(), rng.normal(), rng.normal()];
        for (sa, sb, a) in [
            (split_at(h, a, 0.0, hh, u), split_at(h, a, 1.9, hh, u), a),
            (
                midpoint(h, 0.0, hh, u[0], u[1]),
                midpoint(h, 1.9, hh, u[0], u[1]),
                h / 2.0,
            ),
        ] {
            assert_eq!(sa.left.1.to_bits(), sb.left.1.to_bits());
            assert_eq!(sa.right.1.to_bits(), sb.right.1.to_bits());
            let (xa, xb) = (sa.left.0, sb.left.0 - a / h * 1.9);
            assert!(
                (xa - xb).abs() <= 4.0 * EPS * (a / h * 1.9 + sb.left.0.abs()),
                "xi depends on dW"
            );
        }
    }
}

#[test]
fn bridge_unconditional_pieces_law() {
    // Parent drawn from its law (ΔW ~ N(0, h), H ~ N(0, h/12) independent), then split: the
    // pieces must have the independent-pieces law ΔW₁ ~ N(0, a), ΔW₂ ~ N(0, b),
    // H₁ ~ N(0, a/12), H₂ ~ N(0, b/12), all four mutually uncorrelated. Variance SEs
    // Var·sqrt(2/n); product SEs sqrt(Var X Var Y / n). n = 1e6.
    let n = N_BRIDGE;
    for (name, h, a, mid) in [
        ("split_at a=0.3h", 1.3f64, 0.39f64, false),
        ("midpoint", 0.8, 0.4, true),
    ] {
        let b = h - a;
        let mut rng = KeyedRng::new(combine(503, mid as u64));
        let mut xs = Vec::with_capacity(n);
        for _ in 0..n {
            let w = h.sqrt() * rng.normal();
            let hh = (h / 12.0).sqrt() * rng.normal();
            let s = if mid {
                midpoint(h, w, hh, rng.normal(), rng.normal())
            } else {
                split_at(h, a, w, hh, [rng.normal(), rng.normal(), rng.normal()])
            };
            xs.push([s.left.0, s.right.0, s.left.1, s.right.1]);
        }
        let var = [a, b, a / 12.0, b / 12.0];
        let labels = ["dW1", "dW2", "H1", "H2"];
        let nf = n as f64;
        for i in 0..4 {
            check(
                &format!("{name}: E {}", labels[i]),
                mean(&xs, |x| x[i]),
                0.0,
                (var[i] / nf).sqrt(),
            );
            check(
                &format!("{name}: Var {}", labels[i]),
                mean(&xs, |x| x[i] * x[i]),
                var[i],
                var[i] * (2.0 / nf).sqrt(),
            );
            for j in i + 1..4 {
                check(
                    &format!("{name}: Cov({},{})", labels[i], labels[j]),
                    mean(&xs, |x| x[i] * x[j]),
                    0.0,
                    (var[i] * var[j] / nf).sqrt(),
                );
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Claim 6: keying.
// ---------------------------------------------------------------------------------------------

#[test]
fn keying_component_noise_depends_only_on_its_key() {
    let spec = TreeSpec {
        t0: 0.0,
        t1: 3.0,
        roots: 3,
        depth: 8,
    };
    let nc = cells(&spec);
    let traj = trajectory_key(601, 5);
    let ivs: Vec<(f64, f64)> = (0..300)
        .map(|i| {
            let a = uniform_below(602, 2 * i, nc);
            (
                tt(&spec, a),
                tt(&spec, a + 1 + uniform_below(602, 2 * i + 1, nc - a)),
            )
        })
        .collect();
    // Component with key 3 among [7, 3, 9], alone, first of [3, 7], and after set_keys.
    let mut t_many = BrownianTree::new(spec, traj, &[7, 3, 9]).unwrap();
    let mut t_one = BrownianTree::new(spec, traj, &[3]).unwrap();
    let mut t_two = BrownianTree::new(spec, traj, &[3, 7]).unwrap();
    let mut t_reset = BrownianTree::new(spec, traj, &[1, 2]).unwrap();
    let _ = inc_bits(&mut t_reset, ivs[0].0, ivs[0].1);
    t_reset.set_keys(&[9, 3]);
    let (mut g_many, mut g_one) = (
        GridPath::new(0.0, 0.01, traj, &[7, 3, 9]).unwrap(),
        GridPath::new(0.0, 0.01, traj, &[3]).unwrap(),
    );
    for &(a, b) in &ivs {
        let m = inc_bits(&mut t_many, a, b); // [w7, w3, w9, z7, z3, z9]
        let o = inc_bits(&mut t_one, a, b); // [w3, z3]
        let t = inc_bits(&mut t_two, a, b); // [w3, w7, z3, z7]
        let r = inc_bits(&mut t_reset, a, b); // [w9, w3, z9, z3]
        assert_eq!(
            [m[1], m[4]],
            [o[0], o[1]],
            "tree key 3 in [7,3,9] vs [3] on [{a}, {b}]"
        );
        assert_eq!([t[0], t[2]], [o[0], o[1]], "tree key 3 in [3,7] vs [3]");
        assert_eq!([t[1], t[3]], [m[0], m[3]], "tree key 7 in [3,7] vs [7,3,9]");
        assert_eq!(
            [r[1], r[3], r[0], r[2]],
            [o[0], o[1], m[2], m[5]],
            "tree after set_keys"
        );
    }
    // Grid: the same with whole cells of 0.01.
    for i in 0..300u64 {
        let a = uniform_below(603, 2 * i, 5000);
        let b = a + 1 + uniform_below(603, 2 * i + 1, 100);
        let (ga, gb) = (a as f64 * 0.01, b as f64 * 0.01);
        let gm = inc_bits(&mut g_many, ga, gb);
        let go = inc_bits(&mut g_one, ga, gb);
        assert_eq!(
            [gm[1], gm[4]],
            [go[0], go[1]],
            "grid key 3 in [7,3,9] vs [3] on [{ga}, {gb}]"
        );
    }
}

#[test]
fn keying_different_trajectories_differ() {
    // Different trajectory keys (index or seed) give different paths: every queried ΔW and ΔZ
    // differs (a coincidence of two continuous random values has probability 0).
    let spec = TreeSpec {
        t0: 0.0,
        t1: 1.0,
        roots: 2,
        depth: 10,
    };
    let keys = [
        trajectory_key(603, 0),
        trajectory_key(603, 1),
        trajectory_key(604, 0),
    ];
    assert!(keys[0] != keys[1] && keys[0] != keys[2] && keys[1] != keys[2]);
    let mut trees: Vec<BrownianTree> = keys
        .iter()
        .map(|&k| BrownianTree::new(spec, k, &[0, 1]).unwrap())
        .collect();
    let mut grids: Vec<GridPath> = keys
        .iter()
        .map(|&k| GridPath::new(0.0, 0.5, k, &[0, 1]).unwrap())
        .collect();
    for i in 0..200 {
        let a = uniform_below(605, i, cells(&spec));
        let (t0, t1) = (tt(&spec, a), tt(&spec, a + 1));
        let r: Vec<Vec<u64>> = trees.iter_mut().map(|t| inc_bits(t, t0, t1)).collect();
        let g: Vec<Vec<u64>> = grids
            .iter_mut()
            .map(|p| inc_bits(p, 0.5 * i as f64, 0.5 * (i + 1) as f64))
            .collect();
        for (x, y) in [(0, 1), (0, 2), (1, 2)] {
            for c in 0..4 {
                assert_ne!(
                    r[x][c], r[y][c],
                    "tree trajectories {x} and {y} coincide at query {i}"
                );
                assert_ne!(
                    g[x][c], g[y][c],
                    "grid trajectories {x} and {y} coincide at query {i}"
                );
            }
        }
    }
}

/// Sample correlation of two equal-length series; for independent series it is ≈ N(0, 1/n).
fn corr(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx).powi(2);
        syy += (b - my).powi(2);
    }
    sxy / (sxx * syy).sqrt()
}

#[test]
fn keying_components_and_steps_uncorrelated() {
    // Adjacent component keys 3 and 4 (the weakest case for a poor hash), over many steps of
    // one trajectory. The sample correlation of independent series is ≈ N(0, 1/n), so the band
    // is 5/sqrt(n): n = 200000 grid cells → ±0.0112; n = 65536 tree cells → ±0.0195.
    // Also: lag-1 correlation within a component (independent increments) and between
    // trajectories 0 and 1 with the same component key.
    let n_grid = 200_000u64;
    let g = |traj: u64| GridPath::new(0.0, 1.0, trajectory_key(606, traj), &[3, 4]).unwrap();
    let (mut g0, mut g1) = (g(0), g(1));
    // Series: ΔW key 3, ΔW key 4, H key 3, H key 4 (trajectory 0); ΔW key 3, H key 3 (trajectory 1).
    let mut s: Vec<Vec<f64>> = (0..6).map(|_| Vec::with_capacity(n_grid as usize)).collect();
    for k in 0..n_grid {
        let (t0, t1) = (k as f64, (k + 1) as f64);
        let (mut dw, mut dz) = ([0.0; 2], [0.0; 2]);
        g0.increment(t0, t1, &mut dw, Some(&mut dz)).unwrap();
        s[0].push(dw[0]);
        s[1].push(dw[1]);
        s[2].push(dz[0] - 0.5 * dw[0]);
        s[3].push(dz[1] - 0.5 * dw[1]);
        g1.increment(t0, t1, &mut dw, Some(&mut dz)).unwrap();
        s[4].push(dw[0]);
        s[5].push(dz[0] - 0.5 * dw[0]);
    }
    let band = |n: usize| 1.0 / (n as f64).sqrt();
    let nn = n_grid as usize;
    check("grid corr(dW key3, dW key4)", corr(&s[0], &s[1]), 0.0, band(nn));
    check("grid corr(H key3, H key4)", corr(&s[2], &s[3]), 0.0, band(nn));
    check("grid corr(dW key3, H key4)", corr(&s[0], &s[3]), 0.0, band(nn));
    check("grid corr(dW, H) key3", corr(&s[0], &s[2]), 0.0, band(nn));
    check(
        "grid lag-1 corr dW key3",
        corr(&s[0][1..], &s[0][..nn - 1]),
        0.0,
        band(nn - 1),
    );
    check(
        "grid lag-1 corr H key4",
        corr(&s[3][1..], &s[3][..nn - 1]),
        0.0,
        band(nn - 1),
    );
    check("grid corr(dW traj0, dW traj1)", corr(&s[0], &s[4]), 0.0, band(nn));
    check("grid corr(H traj0, H traj1)", corr(&s[2], &s[5]), 0.0, band(nn));

    let spec = TreeSpec {
        t0: 0.0,
        t1: 1.0,
        roots: 1,
        depth: 16,
    };
    let nt = cells(&spec) as usize;
    let mut tree = BrownianTree::new(spec, trajectory_key(607, 0), &[3, 4]).unwrap();
    let mut tree1 = BrownianTree::new(spec, trajectory_key(607, 1), &[3]).unwrap();
    let mut u: Vec<Vec<f64>> = (0..5).map(|_| Vec::with_capacity(nt)).collect();
    let d = 1.0 / nt as f64;
    for k in 0..nt as u64 {
        let (t0, t1) = (tt(&spec, k), tt(&spec, k + 1));
        let (mut dw, mut dz) = ([0.0; 2], [0.0; 2]);
        tree.increment(t0, t1, &mut dw, Some(&mut dz)).unwrap();
        u[0].push(dw[0]);
        u[1].push(dw[1]);
        u[2].push(dz[0] / d - 0.5 * dw[0]);
        u[3].push(dz[1] / d - 0.5 * dw[1]);
        u[4].push(inc1(&mut tree1, t0, t1).0);
    }
    check("tree corr(dW key3, dW key4)", corr(&u[0], &u[1]), 0.0, band(nt));
    check("tree corr(H key3, H key4)", corr(&u[2], &u[3]), 0.0, band(nt));
    check(
        "tree lag-1 corr dW key3",
        corr(&u[0][1..], &u[0][..nt - 1]),
        0.0,
        band(nt - 1),
    );
    check(
        "tree lag-1 corr H key4",
        corr(&u[3][1..], &u[3][..nt - 1]),
        0.0,
        band(nt - 1),
    );
    check("tree corr(dW traj0, dW traj1)", corr(&u[0], &u[4]), 0.0, band(nt));
}

// ---------------------------------------------------------------------------------------------
// Claim 7: off-lattice and reversed queries are errors, not silent roundings.
// ---------------------------------------------------------------------------------------------

fn query(p: &mut dyn BrownianPath, t0: f64, t1: f64) -> Result<(), Error> {
    let mut dw = vec![0.0; p.dim()];
    let mut dz = vec![0.0; p.dim()];
    p.increment(t0, t1, &mut dw, Some(&mut dz))
}

#[track_caller]
fn assert_path_err(p: &mut dyn BrownianPath, t0: f64, t1: f64) {
    match query(p, t0, t1) {
        Err(Error::PathQuery { .. }) => {}
        other => panic!("query [{t0}, {t1}] should be a PathQuery error, got {other:?}"),
    }
}

#[test]
fn off_lattice_queries_are_errors() {
    // Tree, 1 root on [0, 1], depth 10 (lattice step 1/1024 ≈ 9.8e-4).
    let spec = TreeSpec {
        t0: 0.0,
        t1: 1.0,
        roots: 1,
        depth: 10,
    };
    let mut tree = BrownianTree::new(spec, trajectory_key(701, 0), &[0, 1]).unwrap();
    query(&mut tree, 0.25, 0.5).expect("lattice interval must be accepted");
    query(&mut tree, 0.0, 1.0).expect("whole span must be accepted");
    query(&mut tree, 3.0 / 1024.0, 1001.0 / 1024.0).expect("finest-lattice interval must be accepted");
    assert_path_err(&mut tree, 0.0, 0.3); // 307.2 cells
    assert_path_err(&mut tree, 0.3, 0.5);
    assert_path_err(&mut tree, 0.5, 0.5 + 1e-5); // 0.01 cell off the lattice
    assert_path_err(&mut tree, 0.5, 0.25); // reversed
    assert_path_err(&mut tree, 0.5, 0.5); // empty
    assert_path_err(&mut tree, 0.5, 1.5); // beyond the span
    assert_path_err(&mut tree, -0.25, 0.5); // before the span
    assert_path_err(&mut tree, f64::NAN, 0.5);
    assert_path_err(&mut tree, 0.0, f64::INFINITY);
    // An accepted query after errors still returns the same answer (errors leave no state).
    let mut fresh = BrownianTree::new(spec, trajectory_key(701, 0), &[0, 1]).unwrap();
    assert_eq!(inc_bits(&mut tree, 0.25, 0.5), inc_bits(&mut fresh, 0.25, 0.5));

    // Non-dyadic roots: 5 roots on [0, 1], depth 2 — the lattice is i/20.
    let spec5 = TreeSpec {
        t0: 0.0,
        t1: 1.0,
        roots: 5,
        depth: 2,
    };
    let mut t5 = BrownianTree::new(spec5, trajectory_key(701, 1), &[0]).unwrap();
    query(&mut t5, 0.05, 0.1).expect("1/20 and 2/20 are lattice times");
    query(&mut t5, 0.35, 0.95).expect("7/20 and 19/20 are lattice times");
    assert_path_err(&mut t5, 0.0, 0.125); // 2.5/20
    assert_path_err(&mut t5, 0.1, 1.0 / 3.0);

    // for_step_counts: every fixed step of every requested count lands on the lattice.
    let counts = [5u64, 12, 40];
    let s = TreeSpec::for_step_counts(0.0, 1.7, &counts, 2).unwrap();
    assert_eq!((s.roots, s.depth), (15, 5)); // lcm(5, 3, 5), max(0, 2, 3) + 2
    let mut ts = BrownianTree::new(s, trajectory_key(701, 2), &[0]).unwrap();
    for &n in &counts {
        let h = 1.7 / n as f64;
        for i in 0..n {
            query(&mut ts, i as f64 * h, (i + 1) as f64 * h).expect("fixed step must land on the lattice");
        }
    }
    assert_path_err(&mut ts, 0.0, 1.7 / 7.0);
    assert!(TreeSpec::for_step_counts(0.0, 1.0, &[0], 0).is_err());
    assert!(TreeSpec::for_step_counts(1.0, 1.0, &[4], 0).is_err());
    assert!(
        BrownianTree::new(
            TreeSpec {
                t0: 0.0,
                t1: 1.0,
                roots: 0,
                depth: 3
            },
            0,
            &[0]
        )
        .is_err()
    );
    assert!(
        BrownianTree::new(
            TreeSpec {
                t0: 0.0,
                t1: 1.0,
                roots: 1,
                depth: 50
            },
            0,
            &[0]
        )
        .is_err()
    );

    // Grid, origin 0, cell 0.1.
    let mut g = GridPath::new(0.0, 0.1, trajectory_key(702, 0), &[0]).unwrap();
    query(&mut g, 0.3, 0.7).expect("whole cells must be accepted");
    assert_path_err(&mut g, 0.0, 0.15);
    assert_path_err(&mut g, 0.15, 0.3);
    assert_path_err(&mut g, 0.3, 0.3 + 1e-6); // 1e-5 cell off
    assert_path_err(&mut g, 0.7, 0.3); // reversed
    assert_path_err(&mut g, 0.3, 0.3); // empty
    assert_path_err(&mut g, -0.1, 0.3); // before the origin
    assert!(GridPath::new(0.0, 0.0, 0, &[0]).is_err());
    assert!(GridPath::new(0.0, -0.1, 0, &[0]).is_err());
    assert!(GridPath::new(0.0, f64::NAN, 0, &[0]).is_err());
}

// ---------------------------------------------------------------------------------------------
// Claim 8: KeyedRng produces standard normals.
// ---------------------------------------------------------------------------------------------

/// Moments of n standard normals: E x = 0 (SE 1/√n), E x² = 1 (Var x² = 2), E x³ = 0
/// (Var x³ = E x⁶ = 15), E x⁴ = 3 (Var x⁴ = E x⁸ − 9 = 105 − 9 = 96), and the two-sided tail
/// P(|x| > 3) = 0.0026998 (binomial SE sqrt(p(1 − p)/n)). With n = 1e6 the bands are ±0.005,
/// ±0.0071, ±0.019, ±0.049, ±2.6e-4.
fn check_standard_normal(name: &str, x: &[f64]) {
    let n = x.len() as f64;
    check(&format!("{name}: mean"), mean(x, |v| v), 0.0, (1.0 / n).sqrt());
    check(
        &format!("{name}: E x^2"),
        mean(x, |v| v * v),
        1.0,
        (2.0 / n).sqrt(),
    );
    check(
        &format!("{name}: E x^3"),
        mean(x, |v| v.powi(3)),
        0.0,
        (15.0 / n).sqrt(),
    );
    check(
        &format!("{name}: E x^4"),
        mean(x, |v| v.powi(4)),
        3.0,
        (96.0 / n).sqrt(),
    );
    let p = 0.002_699_796_063_260_2;
    check(
        &format!("{name}: P(|x|>3)"),
        mean(x, |v| (v.abs() > 3.0) as u8 as f64),
        p,
        (p * (1.0 - p) / n).sqrt(),
    );
}

#[test]
fn keyed_rng_normals() {
    let n = 1_000_000u64;
    // One long stream.
    let mut r = KeyedRng::new(801);
    let stream: Vec<f64> = (0..n).map(|_| r.normal()).collect();
    check_standard_normal("one stream", &stream);
    check(
        "one stream: lag-1 corr",
        corr(&stream[1..], &stream[..n as usize - 1]),
        0.0,
        1.0 / ((n - 1) as f64).sqrt(),
    );
    // First draw of many streams with consecutive raw keys (as node keys are used: a few draws
    // per key), and the correlation between the first and second draw of each stream and
    // between first draws of neighbouring keys.
    let (mut first, mut second) = (Vec::with_capacity(n as usize), Vec::with_capacity(n as usize));
    for k in 0..n {
        let mut r = KeyedRng::new(k);
        first.push(r.normal());
        second.push(r.normal());
    }
    check_standard_normal("first draws, keys 0..n", &first);
    check_standard_normal("second draws, keys 0..n", &second);
    let band = 1.0 / (n as f64).sqrt();
    check("corr(first, second draw)", corr(&first, &second), 0.0, band);
    check(
        "corr(first draw key k, key k+1)",
        corr(&first[1..], &first[..n as usize - 1]),
        0.0,
        band,
    );
    // Same key, same stream (determinism).
    let (mut a, mut b) = (KeyedRng::new(802), KeyedRng::new(802));
    for _ in 0..1000 {
        assert_eq!(a.normal().to_bits(), b.normal().to_bits());
    }
}

/// On a coarse lattice the acceptance window shrinks with the coordinate: a time 1e-4 from a
/// lattice point of a unit-cell tree is refused (it was once accepted within 1e-3 cells).
#[test]
fn coarse_lattice_does_not_round_nearby_times() {
    let spec = TreeSpec { t0: 0.0, t1: 1.0, roots: 1, depth: 0 };
    let mut tree = BrownianTree::new(spec, trajectory_key(1, 0), &[0]).unwrap();
    let (mut w, mut z) = ([0.0], [0.0]);
    assert!(tree.increment(0.0, 1.0 - 1e-4, &mut w, Some(&mut z)).is_err());
    assert!(tree.increment(0.0, 1.0, &mut w, Some(&mut z)).is_ok());
    // A step end computed as n·h with round-off is still accepted on a fine lattice.
    let spec = TreeSpec::for_step_counts(0.0, 1.0, &[10], 0).unwrap();
    let mut tree = BrownianTree::new(spec, trajectory_key(1, 0), &[0]).unwrap();
    let h = 0.1;
    let t3 = 3.0 * h; // 0.30000000000000004
    assert!(tree.increment(t3, t3 + h, &mut w, Some(&mut z)).is_ok());
}

// ---------------------------------------------------------------------------------------------
// Claim: changing the components keeps the path; a tree's depth does not change its values.
// ---------------------------------------------------------------------------------------------

/// Answers of `p` to a fixed mixed sequence of lattice intervals (the leaf before `from`, which
/// a walk ending there left cached, sequential leaves, a random jump, composite intervals), as
/// bit patterns.
fn lattice_answers(p: &mut dyn BrownianPath, spec: &TreeSpec, from: u64) -> Vec<Vec<u64>> {
    let ivs = [(from - 1, from), (from, from + 1), (from + 1, from + 2), (from + 2, from + 9), (3, 4), (from + 9, from + 10), (0, cells(spec))];
    ivs.iter().map(|&(a, b)| inc_bits(p, tt(spec, a), tt(spec, b))).collect()
}

/// A tree whose keys change between queries (beads inserted and removed in order, then a
/// permutation) answers every later query bit for bit as a tree built with the new keys: the
/// values it keeps for staying components and computes for new ones are the pure values.
#[test]
fn tree_set_keys_keeps_values() {
    let spec = TreeSpec { t0: 0.0, t1: 2.0, roots: 2, depth: 12 };
    let old: Vec<u64> = (0..30).collect();
    let changes: [Vec<u64>; 4] = [
        (0..30).filter(|k| k % 7 != 3).chain([100, 101, 102]).collect(), // removed, appended
        [200].into_iter().chain(0..30).collect(),                         // prepended
        (0..12).chain([300, 301]).chain(12..30).collect(),                // inserted mid-way
        (0..30).rev().collect(),                                          // permuted
    ];
    for (i, new) in changes.iter().enumerate() {
        let key = trajectory_key(41, i as u64);
        let mut tree = BrownianTree::new(spec, key, &old).unwrap();
        // Walk sequential leaves so the cache holds a deep chain, then change the keys.
        for k in 500..520 {
            inc_bits(&mut tree, tt(&spec, k), tt(&spec, k + 1));
        }
        tree.set_keys(new);
        let mut fresh = BrownianTree::new(spec, key, new).unwrap();
        assert_eq!(lattice_answers(&mut tree, &spec, 520), lattice_answers(&mut fresh, &spec, 520), "change {i}");
    }
}

/// Issue 19 (point 4): two trees of one seed over the same span and roots, built to depths 6 and
/// 14, answer every interval of the shallow tree's lattice bit for bit alike (a node's key and
/// scale depend on its level and index only), in any query order.
#[test]
fn shallow_and_deep_trees_agree_on_the_shallow_lattice() {
    let shallow = TreeSpec { t0: 0.0, t1: 3.0, roots: 3, depth: 6 };
    let deep = TreeSpec { depth: 14, ..shallow };
    let keys = [1u64, 2, 99];
    let n = cells(&shallow);
    for traj in 0..20 {
        let key = trajectory_key(43, traj);
        let mut a = BrownianTree::new(shallow, key, &keys).unwrap();
        let mut b = BrownianTree::new(deep, key, &keys).unwrap();
        for q in 0..200 {
            let i = uniform_below(key, 2 * q, n);
            let j = uniform_below(key, 2 * q + 1, n + 1);
            let (i, j) = if i < j { (i, j) } else { (j, i + 1) };
            let (t0, t1) = (tt(&shallow, i), tt(&shallow, j));
            assert_eq!(inc_bits(&mut a, t0, t1), inc_bits(&mut b, t0, t1), "trajectory {traj}, [{t0}, {t1}]");
        }
    }
}

/// Off-lattice adaptive-like steps on a `BridgedTree` with an accepted time inside a leaf cell
/// (`advance`), then `set_keys` drops component B and adds D: the staying components A and C go
/// on bit for bit as on a store that only ever had them (the revealed points are kept, so
/// `W(t)` at the current time is the one the last step ended on), and D's first increment from
/// the off-lattice time has the exact law of methods.md §1.1.
#[test]
fn bridged_set_keys_keeps_the_path() {
    use jetsde::brownian::BridgedTree;
    let spec = TreeSpec { t0: 0.0, t1: 1.0, roots: 1, depth: 6 };
    let steps = [0.0, 0.0131, 0.0203, 0.0377];
    let after = [0.0377, 0.0401, 0.0659, 0.125];
    let n = 100_000u64;
    let mut d_first = Vec::with_capacity(n as usize);
    for traj in 0..n {
        let key = trajectory_key(47, traj);
        let mut full = BridgedTree::new(spec, key, &[10, 11, 12]).unwrap();
        let mut kept = BridgedTree::new(spec, key, &[10, 12]).unwrap();
        let check = traj < 200;
        for w in steps.windows(2) {
            let a = inc_bits(&mut full, w[0], w[1]);
            if check {
                let b = inc_bits(&mut kept, w[0], w[1]);
                assert_eq!([a[0], a[2], a[3], a[5]], [b[0], b[1], b[2], b[3]]);
                kept.advance(w[1]);
            }
            full.advance(w[1]);
        }
        full.set_keys(&[10, 12, 13]);
        for (s, w) in after.windows(2).enumerate() {
            let a = inc_bits(&mut full, w[0], w[1]);
            if check {
                let b = inc_bits(&mut kept, w[0], w[1]);
                assert_eq!([a[0], a[1], a[3], a[4]], [b[0], b[1], b[2], b[3]], "trajectory {traj}, step {s}");
                kept.advance(w[1]);
            }
            if s == 0 {
                d_first.push((f64::from_bits(a[2]), f64::from_bits(a[5])));
            }
            full.advance(w[1]);
        }
    }
    // n = 1e5 samples: the 5-SE bands of check_pair_law are ≈ ±2.2 % on the second moments.
    check_pair_law("new component after set_keys", after[1] - after[0], &d_first);
}

/// Adaptive steps inside one coarse lattice cell (the adaptive jet runs' default: steps far
/// shorter than the cell) bridge the cell's remaining piece once per step, hundreds of times
/// in a chain: a deep step of the chain, and two adjacent ones, keep the exact law of
/// methods.md §1.1, and the steps' ΔW add up to the cell's (a chain of splits loses nothing).
#[test]
fn chained_bridges_inside_one_cell_keep_the_law() {
    use jetsde::brownian::BridgedTree;
    let spec = TreeSpec { t0: 0.0, t1: 1.0, roots: 1, depth: 0 };
    // Irregular steps of 0.0007–0.0029, as an adaptive controller takes them.
    let hs: Vec<f64> = (0..400).map(|i| 0.0007 + 0.0022 * ((i * 37 % 101) as f64 / 100.0)).collect();
    let (deep, n) = (300usize, 40_000u64);
    let (mut a, mut b) = (Vec::with_capacity(n as usize), Vec::with_capacity(n as usize));
    let mut worst = 0.0f64;
    for traj in 0..n {
        let mut p = BridgedTree::new(spec, trajectory_key(53, traj), &[3]).unwrap();
        let mut t = 0.0;
        let mut sum_w = 0.0;
        for (i, &h) in hs.iter().enumerate() {
            let s = inc1(&mut p, t, t + h);
            sum_w += s.0;
            if i == deep {
                a.push(s);
            } else if i == deep + 1 {
                b.push(s);
            }
            t += h;
            p.advance(t);
        }
        let rest = inc1(&mut p, t, 1.0).0;
        let cell = inc1(&mut BridgedTree::new(spec, trajectory_key(53, traj), &[3]).unwrap(), 0.0, 1.0).0;
        worst = worst.max((sum_w + rest - cell).abs());
    }
    // 4e4 samples: the 5-SE bands of check_pair_law are ≈ ±3.5 % on the second moments.
    check_pair_law("step 300 of a chain", hs[deep], &a);
    check_pair_law("step 301 of a chain", hs[deep + 1], &b);
    check_adjacent_independent("steps 300|301", hs[deep], &a, hs[deep + 1], &b);
    // 401 pieces of |ΔW| ≲ 0.2 summed: round-off ≲ 401·eps·Σ|ΔW| ≈ 1e-13.
    assert!(worst < 1e-12, "chained pieces do not add up to the cell: {worst:e}");
}

/// A jet-like use of the path store: fixed steps of 1e-6 s on a lattice of cell 2^-15 s (≈ 30.5
/// steps per cell, steps straddling cell ends), a bead (three components) added every twenty
/// steps by `set_keys`, 1.5 ms. A component present throughout keeps Brownian increments: its
/// ΔW summed over the run has variance T, and a late step has the law of methods.md §1.1.
#[test]
fn store_with_growing_keys_keeps_the_law() {
    use jetsde::brownian::BridgedTree;
    let cell = 1.0 / (1u64 << 15) as f64;
    let spec = TreeSpec { t0: 0.0, t1: cell * 65536.0, roots: 1, depth: 16 };
    let (h, steps, n) = (1e-6, 1_500usize, 1_500u64);
    let mut totals = Vec::with_capacity(n as usize);
    let mut late = Vec::with_capacity(n as usize);
    let mut dw = Vec::new();
    let mut dz = Vec::new();
    for traj in 0..n {
        let mut keys: Vec<u64> = vec![0, 1, 2];
        let mut p = BridgedTree::new(spec, trajectory_key(59, traj), &keys).unwrap();
        let mut total = 0.0;
        for k in 0..steps {
            let (t0, t1) = (k as f64 * h, (k + 1) as f64 * h);
            dw.resize(keys.len(), 0.0);
            dz.resize(keys.len(), 0.0);
            p.increment(t0, t1, &mut dw, Some(&mut dz)).unwrap();
            total += dw[0];
            if k == steps - 1 {
                late.push((dw[0], dz[0]));
            }
            p.advance(t1);
            if k % 20 == 19 {
                let id = keys.len() as u64 / 3;
                keys.extend([3 * id, 3 * id + 1, 3 * id + 2]);
                p.set_keys(&keys);
            }
        }
        totals.push(total);
    }
    let t = steps as f64 * h;
    // n = 1500 (the run costs n·steps·m): the 5-SE bands are ≈ ±18 % on second moments, enough
    // to catch a redrawn or pinned path (the failure this guards against), not a few per cent.
    // E[(ΣΔW)²] = T, Var of the square 2T²: SE = T·sqrt(2/n).
    check("ΣΔW² over the run", mean(&totals, |w| w * w), t, t * (2.0 / n as f64).sqrt());
    check_pair_law("last step", h, &late);
}
