//! Dense O(n²) Coulomb sum over the jet's beads (model.md §4.4 item 3, §5 row 6).
//!
//! # Law
//! For beads `i = 0..n` at `r_i = (x_i, y_i, z_i)` with charges `q_i`,
//!
//! `F_i = q_i Σ_{j≠i} q_j û_ij / D_ij² = q_i Σ_{j≠i} q_j (r_i − r_j) / (R_ij D_ij²)`,
//!
//! with `R_ij = |r_i − r_j|`, `û_ij = (r_i − r_j)/R_ij` and
//! * [`CoulombLaw::InverseSquare`]: `D_ij = R_ij` (the paper, JETSPIN v1.20);
//! * [`CoulombLaw::Softened`]: `D_ij = R_ij + a_{min(i,j)}` (JETSPIN v1.21). `a_J` is the
//!   cross-section radius of the *upstream* member of the pair. In jetsde's indexing bead 0 is
//!   the nozzle and indices grow downstream, so upstream is the smaller index. (JETSPIN counts
//!   the other way and writes `a_{max(k,j)}`; it is the same bead.) `D_ij = D_ji`, so the pair
//!   force stays antisymmetric and `Σ_i F_i = 0` up to round-off.
//!
//! **The physical constant is not applied.** The kernel returns the bare sum above; the caller
//! multiplies by `1/(4πε₀)` in SI, by 1 in Gaussian units, or by whatever its
//! nondimensionalisation leaves (model.md §4.2).
//!
//! Pairs with `R_ij < 1e-30` are skipped, as JETSPIN skips them (tested as `R_ij² < 1e-60`).
//! This also removes the self-term `j = i`. A pair of coincident beads therefore exerts
//! nothing on each other, rather than returning NaN.
//!
//! **Frozen beads are excluded by charge.** A bead with `q = 0` feels no force (`F_i` is
//! written as exactly `0`, and its row is not computed). It exerts none either: each of its
//! terms is `0 · (finite)`, an exact zero. So the caller freezes a bead by passing
//! `q_i = 0` in the charge slice it hands to the kernel. It does not need to compact the arrays.
//!
//! # Implementations ([`Kernel`])
//! **Full rows.** The sum for each `i` is one "row" that returns `(Σ_j w_ij dx_ij, …)` over all
//! `j ≠ i`, so every ordered pair is evaluated: n(n−1) weights. Each kernel is a different row:
//! * `Scalar`: the plain double loop, written as the formula reads. It is the test oracle.
//! * `Lanes`: the same sum split over 8 independent accumulator lanes (`[f64; 8]`), which
//!   the compiler auto-vectorises on any target (written stage by stage over `[f64; 8]`
//!   chunks, so the SLP vectoriser packs it). Tail elements go to lanes `0..rem`.
//! * `Simd`: explicit intrinsics, chosen at run time ([`SimdPath`]):
//!   - AVX-512F: 8 pairs per vector. `1/R` comes from `_mm512_rsqrt14_pd` (rel. error
//!     < 2⁻¹⁴) refined by two Newton steps `y ← y (3/2 − r²y²/2)` (error ~2⁻⁵⁴). For the
//!     softened law, `1/(R + a)` comes from `_mm512_rcp14_pd` and two Newton steps
//!     `t ← t (2 − s t)`. No sqrt or div instructions are used. The `R < 1e-30` test is a lane
//!     mask, which also masks the self-term. Tails use masked loads.
//!   - AVX2+FMA: 4 pairs per vector with `_mm256_sqrt_pd` and one `_mm256_div_pd` per vector
//!     (`q / (r² R)` or `q / (R s²)`). This is exact to IEEE rounding and needs no range guard.
//!     Measured alternatives were all slower on the AMD Zen 1 host available
//!     (inverse-square, n = 2000, ns/pair): sqrt+div 2.15; an f32 `_mm_rsqrt_ps` seed, one
//!     Newton and one third-order step 3.64; an integer "magic constant" seed and Newton steps
//!     3.64; sqrt plus an f32 `_mm_rcp_ps` seed refined instead of the div 4.45; half the
//!     vectors each way 2.63. Zen 1 splits every 256-bit op in two and has only two 128-bit
//!     FMA pipes, so the Newton chains cost more than the divider. On newer AVX2 cores the
//!     balance may differ (not measured).
//!   - AVX2 reciprocal square root ([`SimdPath::Avx2Rsqrt`], pinned or chosen by
//!     [`Coulomb::new`] for `Symmetric` with 1/R²): `r²` narrowed to f32, the 12-bit
//!     `_mm_rsqrt_ps` seed `y₀` and one f32 Newton step `u = y₀(3 − r²y₀²) ≈ 2/R`
//!     (relative error ≲ 5e-7), widened; then exactly `R⁻³ = (u/2)³(1 − e)^{−3/2}` with
//!     `e = 1 − r²u²/4`, summed to `O(e²)` (the rest ≲ 2.2e³ ≈ 1e-18), and for the softened
//!     law `1/R = (u/2)(1 − e)^{−1/2}` to `O(e²)`, `R = r²·(1/R)` and one
//!     division `q/(R(R + a)²)`. The seed is only used where every lane's `r²` (as f32) is
//!     a normal in `[f32::MIN_POSITIVE, 1e37]`; a vector with any other lane (a skipped pair,
//!     the self-term, NaN, `R > 3e18` or `R < 1.1e-19`) is computed by the exact AVX2 code
//!     instead (tested at both ends). Four vectors go through each stage together: one
//!     vector's chain from `r²` to `w` (≈ 80 cycles on Zen 1) is longer than the
//!     out-of-order window covers (one vector at a time: 2.2 ns per ordered pair, symmetric,
//!     against 1.38 with four; eight spill registers: 1.46).
//!   - neither: falls back to `Lanes`. It also falls back on non-x86_64 targets.
//!
//! **Each pair once** (Newton's third law). Both laws give `F_ij = −F_ji`: `D_ij` depends only
//! on the pair (`a_{min(i,j)}` names the same bead from either side). The symmetric kernels
//! therefore walk the triangle `j > i`: for each charged `i` and `j = i+1 .. n` in vector
//! chunks they form `t_ij = q_i q_j (r_i − r_j)/(R_ij D_ij²)` once (one sqrt and one division
//! per pair, the numerator `q_i q_j` in the division), add it to `f_i` in registers and
//! subtract it from the stored, contiguous `f_j[j..j+L]` (vector load, FMA, store). After the
//! row, `f_i += Σ_lanes`. In row i every pair's upstream member is i, so the softened law
//! needs the single radius `a_i` per row. n(n−1)/2 weights:
//! * `SymmetricLanes`: 8 lanes, auto-vectorised, portable (as `Lanes`).
//! * `Symmetric`: explicit intrinsics by run-time [`SimdPath`], as `Simd`: AVX-512F
//!   (`rsqrt14`/`rcp14` + two Newton steps each, masked tails; the same weights as `Simd`'s
//!   AVX-512 path times `q_i`) or AVX2+FMA (sqrt + div; unmasked loads and stores for full
//!   vectors, `vmaskmovpd` for the tail). Without either, `SymmetricLanes`.
//!
//! The kernels differ only in summation order and in how the weights are rounded, never in
//! which pairs they include. The jet uses [`Kernel::best`] = `Symmetric`.
//!
//! # Cost
//! ns per **ordered** pair `(i, j)`, i.e. time / (n(n−1)), for every kernel (the symmetric
//! ones evaluate n(n−1)/2 pairs, so their time per evaluated pair is twice the figure). One
//! thread. Host: AMD EPYC family 23 model 1 (**Zen 1**, AVX2+FMA, **no AVX-512**), 2 vCPU,
//! shared; so `Simd` and `Symmetric` run their AVX2 paths there. The table is per-thread CPU
//! time (the minimum over repeated single calls, kernels interleaved, three runs within 1 %),
//! which the other tenants' load (3.0–3.2 during the runs) does not inflate; criterion's
//! wall-clock medians of `benches/coulomb.rs` on that loaded machine (`benches/README.md`) give
//! the same ratios.
//!
//! | kernel | 1/R², n=150 | 500 | 2000 | 5000 | softened, n=150 | 500 | 2000 | 5000 |
//! |---|---:|---:|---:|---:|---:|---:|---:|---:|
//! | Scalar | 5.09 | 5.05 | 5.06 | 5.06 | 5.80 | 5.74 | 5.75 | 5.76 |
//! | Lanes (generic x86-64, SSE2) | 3.98 | 3.74 | 3.74 | 3.73 | 3.68 | 3.44 | 3.39 | 3.38 |
//! | Simd, AVX2+FMA path | 2.29 | 2.12 | 2.12 | 2.13 | 2.39 | 2.18 | 2.14 | 2.13 |
//! | SymmetricLanes (SSE2) | 2.61 | 2.30 | 2.23 | 2.21 | 2.99 | 2.64 | 2.56 | 2.54 |
//! | **Symmetric, AVX2+FMA path** | **1.74** | **1.57** | **1.51** | **1.49** | **1.94** | **1.80** | **1.78** | **1.77** |
//! | Simd, AVX2 rsqrt path | 2.33 | 2.13 | 2.09 | 2.07 | 3.45 | 3.17 | 3.08 | 3.06 |
//! | **Symmetric, AVX2 rsqrt path** | **1.49** | **1.32** | **1.27** | **1.26** | 2.17 | 2.01 | 1.96 | 1.93 |
//! | Simd / Symmetric, AVX-512 paths | not measured: no AVX-512 on this host | | | | | | | |
//!
//! (The two rsqrt rows: `cargo bench --bench coulomb_cpu`, per-thread CPU time, min of 15
//! interleaved samples, after the tail change of benches/README.md "seventh pass"; the sqrt + div
//! rows of that run agreed with the table's within 1 %.) So for 1/R² the rsqrt form is 0.83–0.85 of the
//! sqrt + div time of the symmetric kernel, and `Coulomb::new` uses it there; for the softened
//! law (which keeps a division) it is slower, and it keeps sqrt + div, as do full rows (not the
//! jet's kernel). The rsqrt loop is bound by Zen 1's out-of-order window (its ≈ 80-cycle chain
//! from `r²` to the weight against a 192-entry reorder buffer), so its speed follows its
//! instruction count rather than its multiplies.
//!
//! So the symmetric AVX2 kernel takes 0.70–0.76 of the full-row time for 1/R² and 0.81–0.83
//! for the softened law (2 × 1.49 … 2 × 1.94 = 3.0 to 3.9 ns per evaluated pair), not the ideal
//! 0.5: on Zen 1 the loop is bound by the shared divider (sqrt + div: 8.5 ns per 4 pairs
//! alone), and the extra FMAs and stores of the `f_j` update (11 multiply/FMA per vector
//! against 7) do not overlap with it; the softened law has one more multiply. Below n = 150
//! it is not slower either: 0.91 at n = 40, 0.81 at n = 100 (n ≤ 20 is below the timer's
//! resolution). One force evaluation at n = 2000 takes 6.0 ms (Simd: 8.5 ms). For the AVX-512
//! paths, `../shared/deps.md` §4 gives 0.65 ns/pair on a Zen 4 host for a prototype of the
//! full-row algorithm (rsqrt14 + 2 Newton steps, masked); that is a figure for that prototype,
//! not a measurement of this code.
//!
//! # Accuracy
//! All kernels agree with `Scalar` to well under 1e-12 relative, per component, relative to
//! `|F_i|` (`tests/coulomb.rs`). The largest difference seen on random configurations (both
//! charge signs, up to n = 2999, both laws) is 1.2e-14 for the full-row kernels and 3.2e-14 for
//! the symmetric ones; on jet-like chains (nozzle point, pending bead with a ramped charge,
//! nearly collinear close neighbours, a frozen tail; n = 2 … 2999) 1.3e-13 for either family,
//! because the forces there are sums of terms that cancel to 1 part in 50–500. The differences
//! come from reordering those sums. The AVX2 weights differ from `Scalar`'s by an ulp or two
//! (fused `R²`, `r²·R` for `R·R·R`, `q_i q_j / den` for `q_i (q_j / den)`). The AVX-512
//! reciprocals after two Newton steps are within a few ulp (error ≈ 2⁻⁵⁴ before rounding). The
//! same tests cover the AVX-512 paths on an AVX-512 machine. **They have not run on one yet.**
//!
//! # Threads
//! **Full rows**: [`Coulomb::forces_par`] splits the rows `i` into contiguous chunks (≥ 16 rows,
//! about 4 per thread) over the current rayon pool. Each row is computed by the same function as
//! in [`Coulomb::forces`], so the result is bit-identical to the serial one for the same kernel,
//! whatever the thread count (tested). Two threads on the two free cores of the host above
//! (AVX2 path, quiet machine, load ≈ 1): the speed-up is 0.85× at n = 30 (rayon's fork/join
//! costs more than the 3 µs of work), 1.4× at n = 60, 1.5× at 100, 1.85× at 150, 1.95× at 300
//! and 1.99× for n ≥ 2000. So it pays from n ≈ 50.
//! While another session keeps a core busy, Linux autogroup scheduling gives this process
//! about one core, and the parallel form gains nothing (measured 1.00×).
//!
//! **Symmetric**: rows near the top have more pairs, and each `j` is written by every row above
//! it, so rows cannot simply be shared out. From [`SYM_SPLIT_MIN`] beads on, the triangle is
//! cut into `SYM_BLOCKS` = 2 row blocks of about equal work (`sym_bounds`: row i costs
//! `n − 1 − i` pairs plus a fixed overhead, so the first block has ≈ 29 % of the rows; measured
//! CPU times of the two blocks within 1 % for n ≥ 150). Block 0 accumulates into the outputs,
//! block 1 into its own buffer (beads `s_1..n`, the only ones it touches), and the buffer is
//! then added into the outputs. The blocks are a function of n alone and every value sees the
//! same operations in the same order, so the result is bit-identical for `forces` and
//! `forces_par`, for any thread count and any scheduling (tested). `forces_par` runs the blocks
//! through `rayon::join`; below `SYM_SPLIT_MIN` it is the serial call. On two free cores
//! (best of back-to-back calls, in the windows of a few seconds when the host's other tenants
//! left both cores idle): 1.2× at n = 100, 1.3× at 150, 1.7× at 200, 1.8× at 300, 1.9× from 500
//! (full rows in the same windows: 1.3×, 1.45×, 1.7×, 1.9×, 1.9×). Its fork/join (≈ 6–10 µs)
//! weighs more against its smaller work, but in absolute time it stays ahead (n = 150: 30 µs
//! against 35 µs for full rows on two threads, 39 µs serial). A later measurement on free cores
//! gave 1.5× at 100 (see [`SYM_SPLIT_MIN`]): hence `SYM_SPLIT_MIN` = 100, the jet's threshold
//! for `forces_par` too. With the faster rsqrt loop and the row cost re-tuned
//! (`SYM_ROW_COST`), free cores give 1.53× at 100, 1.70× at 148, 1.79× at 200, 1.87× at 300,
//! 1.92× at 500, 1.98× at 2000 (benches/README.md, seventh pass). Four blocks instead of two
//! measured the same. While
//! another tenant keeps a core busy the second thread only adds its wake-up: median 0.8× at
//! n = 150, 1.0× from n ≈ 500.
//!
//! # Allocation
//! The full-row kernels have no scratch state: everything lives in registers and on the
//! stack. The symmetric kernels keep the block buffer (`3 n` values) in the [`Coulomb`],
//! behind a lock (uncontended unless one `Coulomb` is shared by concurrent callers, who then
//! take turns). [`Coulomb::reserve`] sizes it for up to n beads; the jet calls it whenever its
//! bead set is rebuilt, so its drift does not allocate. A call with more beads than reserved
//! grows the buffer once. Below `SYM_SPLIT_MIN` beads no buffer is used. With the buffer in
//! place neither [`Coulomb::forces`] nor (on the calling thread) [`Coulomb::forces_par`]
//! allocates (tested); rayon's scheduling may, on its own threads.

use std::sync::Mutex;

use rayon::prelude::*;

use super::farfield::BarnesHut;
use crate::error::{Error, Result};

/// `R² < TINY_R2` ⇔ `R < 1e-30`: the pair is skipped (JETSPIN's test).
pub const TINY_R2: f64 = 1e-60;

/// Accumulator lanes of [`Kernel::Lanes`].
const LANES: usize = 8;

/// Row-softening modes of the vector kernels (const generic): no softening, radius per `j`
/// (the pair's upstream bead is `j < i`), or one radius for the whole segment (`j > i`, the
/// upstream bead is `i`).
const INV: u8 = 0;
const SOFT_SLICE: u8 = 1;
const SOFT_CONST: u8 = 2;

/// Row blocks of the symmetric kernels from [`SYM_SPLIT_MIN`] beads on (module docs,
/// "Threads"). A constant, not the thread count, so that the result does not depend on it.
const SYM_BLOCKS: usize = 2;

/// From this many beads on the symmetric kernels split the triangle into `SYM_BLOCKS` (2) blocks
/// (concurrent in [`Coulomb::forces_par`]); below it they use one block and no buffer.
///
/// Two free cores (earlier session, module docs "Threads"): 1.22× at n = 100, 1.31× at 150,
/// 1.68× at 200. Re-measured 2026-12-13 with `benches/coulomb_split.rs` (one block serial
/// against two blocks on a 2-thread pool, wall time, 41 interleaved samples), twice, while two
/// other sessions kept both cores busy: min/min 0.96 at n = 40, 0.98 at 60–80, 0.99 at
/// 100–300, 1.00 at 500 — the second thread never ran alongside, so these runs show only the
/// split's cost (≤ 1 % from n = 100) and no gain. Then, the same bench at 12:16 UTC with both
/// cores free (load 0.2): 0.92× at n = 40, 1.18× at 60, 1.38× at 80, **1.50× at 100**, 1.57×
/// at 120, 1.65× at 148, 1.71× at 200, 1.85× at 300. Hence 100: the split pays half again on
/// free cores and costs ≤ 1 % on busy ones (below 80 the gain is small and the busy-core cost
/// reaches 2–4 %).
pub const SYM_SPLIT_MIN: usize = 100;

/// Buffer values per bead: three components for each block after the first.
const SYM_BUF_PER_BEAD: usize = 3 * (SYM_BLOCKS - 1);

/// Cost of one row beyond its pairs, in pair evaluations (horizontal sums, the part-empty tail
/// vector, loop set-up), for balancing the blocks. Re-tuned after the rsqrt loop got faster
/// per pair (`benches/coulomb_split.rs`, three interleaved rounds, split/serial min/min at
/// n = 100 / 148 / 200 / 300): 10 gave 1.46–1.48 / 1.54–1.64 / 1.69–1.71 / 1.79–1.81, 24 gave
/// 1.49–1.57 / 1.63–1.68 / 1.75–1.76 / 1.84–1.85, 32 about the same as 24, 48 worse again.
const SYM_ROW_COST: f64 = 24.0;

/// Which Coulomb law (model.md §5 row 6): the scene's convention type, re-exported.
pub use super::params::CoulombLaw;

/// Which implementation of the sum.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Kernel {
    /// Plain double loop over full rows; the oracle.
    Scalar,
    /// Full rows, 8 accumulator lanes, auto-vectorised, portable.
    Lanes,
    /// Full rows, explicit SIMD chosen at run time (AVX-512F, else AVX2+FMA, else `Lanes`).
    Simd,
    /// Each unordered pair once (Newton's third law), 8 lanes, auto-vectorised, portable.
    SymmetricLanes,
    /// Each unordered pair once, explicit SIMD chosen at run time (AVX-512F, else AVX2+FMA,
    /// else `SymmetricLanes`).
    Symmetric,
}

impl Kernel {
    /// The fastest kernel, which the jet uses: `Symmetric` (it resolves to this CPU's best SIMD
    /// path, or to `SymmetricLanes` without one). On the AVX2 host it is faster than `Simd` at
    /// every n measured (0.70–0.83 of its time from n = 100 on), and `SymmetricLanes` takes
    /// 0.6–0.75 of `Lanes`' time (module docs, "Cost"). Not measured on AVX-512.
    pub fn best() -> Kernel {
        Kernel::Symmetric
    }

    /// Whether the kernel evaluates each unordered pair once (and so needs the block buffers
    /// of [`Coulomb::reserve`] from [`SYM_SPLIT_MIN`] beads on).
    pub fn is_symmetric(self) -> bool {
        matches!(self, Kernel::SymmetricLanes | Kernel::Symmetric)
    }
}

/// The instruction set behind [`Kernel::Simd`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SimdPath {
    /// AVX-512F: `rsqrt14`/`rcp14` + Newton, 8 lanes.
    Avx512,
    /// AVX2 + FMA: `sqrt` + `div`, 4 lanes.
    Avx2,
    /// AVX2 + FMA without the divider for `1/R`: an f32 `rsqrt` seed, one f32 Newton step and
    /// an f64 series correction (module docs, "AVX2 reciprocal square root"), 4 lanes; the
    /// softened law keeps one `div` per vector. Exact `Avx2` code for pairs outside the seed's
    /// range.
    Avx2Rsqrt,
}

impl SimdPath {
    /// Every path.
    pub const ALL: [SimdPath; 3] = [SimdPath::Avx512, SimdPath::Avx2, SimdPath::Avx2Rsqrt];

    /// Best path this CPU supports for any kernel and law, if any: AVX-512F, else AVX2 + FMA
    /// (sqrt + div). [`Coulomb::new`] upgrades `Symmetric` with the 1/R² law from `Avx2` to
    /// `Avx2Rsqrt`, the one case where that is faster (module docs, "Cost").
    pub fn detect() -> Option<SimdPath> {
        [SimdPath::Avx512, SimdPath::Avx2].into_iter().find(|p| p.supported())
    }

    /// Whether this CPU (and target) can run the path.
    pub fn supported(self) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            match self {
                SimdPath::Avx512 => is_x86_feature_detected!("avx512f"),
                SimdPath::Avx2 | SimdPath::Avx2Rsqrt => is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma"),
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let _ = self;
            false
        }
    }

    /// Kebab-case name.
    pub fn name(self) -> &'static str {
        match self {
            SimdPath::Avx512 => "avx512",
            SimdPath::Avx2 => "avx2",
            SimdPath::Avx2Rsqrt => "avx2-rsqrt",
        }
    }
}

/// The implementation actually used, after run-time resolution of [`Kernel::Simd`] and
/// [`Kernel::Symmetric`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Path {
    Scalar,
    Lanes,
    /// Only constructed after `SimdPath::supported()` returned true.
    Simd(SimdPath),
    SymLanes,
    /// Only constructed after `SimdPath::supported()` returned true.
    SymSimd(SimdPath),
}

/// Borrowed bead state, lengths already checked.
#[derive(Clone, Copy)]
struct Beads<'a> {
    x: &'a [f64],
    y: &'a [f64],
    z: &'a [f64],
    q: &'a [f64],
    /// Length n for the softened law, unused (may be empty) otherwise.
    a: &'a [f64],
}

/// The Coulomb force kernel: a law, an implementation and, for the symmetric kernels, the
/// per-block force buffers (module docs, "Threads"). Cloning gives empty buffers.
pub struct Coulomb {
    law: CoulombLaw,
    kernel: Kernel,
    path: Path,
    /// Blocks `1..SYM_BLOCKS` of the symmetric kernels: `3 (SYM_BLOCKS − 1) n` values, grown
    /// (never shrunk) by [`Coulomb::reserve`] or, failing that, by the first call at a larger n.
    /// The lock is uncontended unless one `Coulomb` is shared by concurrent callers, which
    /// then take turns.
    blocks: Mutex<Vec<f64>>,
    /// The Barnes–Hut far field, if selected ([`Coulomb::with_far_field`]): it then replaces
    /// the kernel.
    far: Option<BarnesHut>,
    /// Beads from which the symmetric kernels use two blocks ([`SYM_SPLIT_MIN`] unless
    /// overridden by [`Coulomb::with_split_min`]).
    split_min: usize,
}

impl Clone for Coulomb {
    fn clone(&self) -> Self {
        Coulomb { law: self.law, kernel: self.kernel, path: self.path, blocks: Mutex::new(Vec::new()), far: self.far.clone(), split_min: self.split_min }
    }
}

impl std::fmt::Debug for Coulomb {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // The buffers are scratch: not part of the value.
        f.debug_struct("Coulomb").field("law", &self.law).field("kernel", &self.kernel).field("path", &self.path).field("far", &self.far).finish()
    }
}

impl PartialEq for Coulomb {
    fn eq(&self, o: &Self) -> bool {
        (self.law, self.kernel, self.path, self.split_min) == (o.law, o.kernel, o.path, o.split_min) && self.far == o.far
    }
}

impl Eq for Coulomb {}

impl Coulomb {
    /// Kernel for `law` using `kernel`. `Kernel::Simd` and `Kernel::Symmetric` are resolved
    /// here, once, to the best [`SimdPath`] of this CPU, or to their portable lanes form if
    /// there is none. Allocates nothing; see [`Coulomb::reserve`].
    pub fn new(law: CoulombLaw, kernel: Kernel) -> Self {
        let path = match kernel {
            Kernel::Scalar => Path::Scalar,
            Kernel::Lanes => Path::Lanes,
            Kernel::Simd => SimdPath::detect().map_or(Path::Lanes, Path::Simd),
            Kernel::SymmetricLanes => Path::SymLanes,
            Kernel::Symmetric => match (SimdPath::detect(), law) {
                // 0.91–0.95 of the sqrt + div time for 1/R²; slower for the softened law and for
                // full rows (module docs, "Cost").
                (Some(SimdPath::Avx2), CoulombLaw::InverseSquare) => Path::SymSimd(SimdPath::Avx2Rsqrt),
                (p, _) => p.map_or(Path::SymLanes, Path::SymSimd),
            },
        };
        Coulomb { law, kernel, path, blocks: Mutex::new(Vec::new()), far: None, split_min: SYM_SPLIT_MIN }
    }

    /// The same law, summed by the Barnes–Hut octree of [`super::farfield`] with opening angle
    /// `theta` instead of the direct kernel (every call then goes to the tree). Fails with [`Error::Invalid`] for the softened law (no multipole expansion)
    /// or θ outside `[0, 1]`.
    pub fn with_far_field(mut self, theta: f64) -> Result<Self> {
        super::farfield::check_law(self.law)?;
        self.far = Some(BarnesHut::new(theta)?);
        Ok(self)
    }

    /// The symmetric kernels' two-block threshold moved from [`SYM_SPLIT_MIN`] to `n` beads:
    /// for measuring where the split pays (`benches/coulomb_split.rs`). The blocks change the
    /// summation order, so results differ in the last bits from the default's for n between
    /// the two thresholds; `forces` and `forces_par` still agree bit for bit.
    #[doc(hidden)]
    pub fn with_split_min(mut self, n: usize) -> Self {
        self.split_min = n;
        self
    }

    /// The Barnes–Hut opening angle, if the far field is in use.
    pub fn far_field_theta(&self) -> Option<f64> {
        self.far.as_ref().map(|f| f.theta())
    }

    /// `Kernel::Simd` pinned to a given instruction set, e.g. to test or time the AVX2 path on
    /// an AVX-512 machine. Fails with [`Error::Invalid`] if this CPU cannot run it.
    pub fn with_simd_path(law: CoulombLaw, simd: SimdPath) -> Result<Self> {
        Self::pinned(law, Kernel::Simd, Path::Simd(simd), simd)
    }

    /// `Kernel::Symmetric` pinned to a given instruction set (as [`Coulomb::with_simd_path`]).
    pub fn symmetric_with_simd_path(law: CoulombLaw, simd: SimdPath) -> Result<Self> {
        Self::pinned(law, Kernel::Symmetric, Path::SymSimd(simd), simd)
    }

    fn pinned(law: CoulombLaw, kernel: Kernel, path: Path, simd: SimdPath) -> Result<Self> {
        if !simd.supported() {
            return Err(Error::invalid("coulomb simd path", simd.name(), "not supported by this CPU"));
        }
        Ok(Coulomb { law, kernel, path, blocks: Mutex::new(Vec::new()), far: None, split_min: SYM_SPLIT_MIN })
    }

    /// Size the block buffers of the symmetric kernels for up to `n` beads, so that later calls
    /// with at most `n` beads allocate nothing. A no-op for the full-row kernels and below
    /// [`SYM_SPLIT_MIN`] beads (one block, no buffer); never shrinks.
    pub fn reserve(&mut self, n: usize) {
        if let Some(f) = &mut self.far {
            f.reserve(n);
            return;
        }
        if self.kernel.is_symmetric() && n >= self.split_min {
            let v = self.blocks.get_mut().unwrap_or_else(|p| p.into_inner());
            let need = SYM_BUF_PER_BEAD * n;
            if v.len() < need {
                v.resize(need, 0.0);
            }
        }
    }

    /// The law.
    pub fn law(&self) -> CoulombLaw {
        self.law
    }

    /// The kernel as requested.
    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// The SIMD instruction set in use, or `None` for `Scalar`, `Lanes` and the `Lanes` fallback
    /// of `Simd`.
    pub fn simd_path(&self) -> Option<SimdPath> {
        match self.path {
            Path::Simd(p) | Path::SymSimd(p) => Some(p),
            _ => None,
        }
    }

    /// Overwrite `fx, fy, fz` with the bare Coulomb sum `F_i / (physical constant)` (module docs).
    ///
    /// All slices have length `n = x.len()`, except `a` (bead radii), which needs length `n` for
    /// [`CoulombLaw::Softened`] (each `a_i ≥ 0`) and is ignored (may be empty) for
    /// `InverseSquare`. A length mismatch or a negative radius is an [`Error::Invalid`], and the
    /// outputs are then left untouched. NaN in any input is not an error: it propagates to the
    /// forces it touches, in every kernel. Serial. Allocation-free, except that a symmetric
    /// kernel grows its block buffers on the first call with `n ≥ SYM_SPLIT_MIN` beads beyond
    /// what [`Coulomb::reserve`] provided.
    #[allow(clippy::too_many_arguments)]
    pub fn forces(
        &self,
        x: &[f64],
        y: &[f64],
        z: &[f64],
        q: &[f64],
        a: &[f64],
        fx: &mut [f64],
        fy: &mut [f64],
        fz: &mut [f64],
    ) -> Result<()> {
        let b = self.check(x, y, z, q, a, fx, fy, fz)?;
        if let Some(f) = &self.far {
            return f.forces(x, y, z, q, fx, fy, fz);
        }
        if self.kernel.is_symmetric() {
            self.symmetric(b, false, fx, fy, fz);
        } else {
            self.rows(b, 0, fx, fy, fz);
        }
        Ok(())
    }

    /// [`Coulomb::forces`] over the current rayon pool, bit-identical to the serial result of
    /// the same kernel whatever the thread count. Full-row kernels split the rows `i` (pays from
    /// n ≈ 50 on two free cores); symmetric kernels run their fixed blocks concurrently (from
    /// [`SYM_SPLIT_MIN`] beads; below that this is the serial call). Module docs, "Threads".
    #[allow(clippy::too_many_arguments)]
    pub fn forces_par(
        &self,
        x: &[f64],
        y: &[f64],
        z: &[f64],
        q: &[f64],
        a: &[f64],
        fx: &mut [f64],
        fy: &mut [f64],
        fz: &mut [f64],
    ) -> Result<()> {
        let b = self.check(x, y, z, q, a, fx, fy, fz)?;
        let n = x.len();
        if n == 0 {
            return Ok(());
        }
        if let Some(f) = &self.far {
            return f.forces_par(x, y, z, q, fx, fy, fz);
        }
        if self.kernel.is_symmetric() {
            self.symmetric(b, true, fx, fy, fz);
            return Ok(());
        }
        // Every row costs the same (a full sum over j), so a few chunks per thread balance the
        // load; the floor keeps the per-chunk overhead small against ≥ 16 n pair evaluations.
        let chunk = n.div_ceil(4 * rayon::current_num_threads()).max(16);
        fx.par_chunks_mut(chunk)
            .zip(fy.par_chunks_mut(chunk))
            .zip(fz.par_chunks_mut(chunk))
            .enumerate()
            .for_each(|(c, ((fx, fy), fz))| self.rows(b, c * chunk, fx, fy, fz));
        Ok(())
    }

    /// The symmetric kernels: the triangle `i < j` in [`sym_blocks`]`(n)` row blocks, block 0
    /// into the outputs and block `k ≥ 1` into its own buffer (which covers `j ≥ s_k`, the only
    /// beads it touches), then the buffers added into the outputs in the order k = 1, 2, …
    /// Every value therefore sees the same operations in the same order whether the blocks
    /// run serially or concurrently (`par`), and on however many threads.
    fn symmetric(&self, b: Beads<'_>, par: bool, fx: &mut [f64], fy: &mut [f64], fz: &mut [f64]) {
        let n = b.x.len();
        let nb = sym_blocks(n, self.split_min);
        if nb == 1 {
            self.sym_block(b, 0, n, [fx, fy, fz]);
        } else {
            let s = sym_bounds(n);
            let mut guard = self.blocks.lock().unwrap_or_else(|p| p.into_inner());
            let need = SYM_BUF_PER_BEAD * n;
            if guard.len() < need {
                guard.resize(need, 0.0); // only if `reserve` did not cover n
            }
            let mut rest: &mut [f64] = &mut guard[..need];
            let mut out = Some([fx, fy, fz]);
            let mut blocks: [Block<'_>; SYM_BLOCKS] = std::array::from_fn(|k| {
                let f = match k {
                    0 => out.take().expect("block 0 takes the outputs once"),
                    _ => std::array::from_fn(|_| {
                        let (h, t) = std::mem::take(&mut rest).split_at_mut(n - s[k]);
                        rest = t;
                        h
                    }),
                };
                Block { lo: s[k], hi: s[k + 1], f }
            });
            if par {
                self.sym_blocks_par(b, &mut blocks);
            } else {
                for blk in &mut blocks {
                    self.sym_block_in(b, blk);
                }
            }
            let [b0, tail @ ..] = &mut blocks;
            for blk in tail {
                for (o, g) in b0.f.iter_mut().zip(&blk.f) {
                    for (o, g) in o[blk.lo..].iter_mut().zip(g.iter()) {
                        *o += g;
                    }
                }
            }
        }
    }

    /// Blocks split in halves over `rayon::join`: no allocation, any thread count.
    fn sym_blocks_par(&self, b: Beads<'_>, blocks: &mut [Block<'_>]) {
        match blocks {
            [] => {}
            [blk] => self.sym_block_in(b, blk),
            _ => {
                let (l, r) = blocks.split_at_mut(blocks.len() / 2);
                rayon::join(|| self.sym_blocks_par(b, l), || self.sym_blocks_par(b, r));
            }
        }
    }

    fn sym_block_in(&self, b: Beads<'_>, blk: &mut Block<'_>) {
        let [fx, fy, fz] = &mut blk.f;
        self.sym_block(b, blk.lo, blk.hi, [fx, fy, fz]);
    }

    /// Rows `lo..hi` of the triangle into `f` (three slices covering beads `lo..n`), which this
    /// zeroes first. On return `f[c][j − lo]` holds, for bead j, the sum over this block's pairs
    /// that contain j. Beads with `q = 0` end as exact zeros (module docs, frozen beads).
    fn sym_block(&self, b: Beads<'_>, lo: usize, hi: usize, f: [&mut [f64]; 3]) {
        let [fx, fy, fz] = f;
        for v in [&mut *fx, &mut *fy, &mut *fz] {
            v.fill(0.0);
        }
        match (self.path, self.law) {
            (Path::SymLanes, CoulombLaw::InverseSquare) => sym_rows_lanes::<INV>(b, lo, hi, fx, fy, fz),
            (Path::SymLanes, CoulombLaw::Softened) => sym_rows_lanes::<SOFT_CONST>(b, lo, hi, fx, fy, fz),
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Path::SymSimd(p)` is only constructed after `p.supported()` returned true
            // on this CPU. Slice lengths were checked against n in `check`; `f` covers `lo..n`
            // and `lo ≤ hi ≤ n` (`sym_bounds`), as `sym_rows` requires.
            (Path::SymSimd(p), law) => unsafe { x86::sym_rows(p, law, b, lo, hi, fx, fy, fz) },
            #[cfg(not(target_arch = "x86_64"))]
            (Path::SymSimd(_), CoulombLaw::InverseSquare) => sym_rows_lanes::<INV>(b, lo, hi, fx, fy, fz),
            #[cfg(not(target_arch = "x86_64"))]
            (Path::SymSimd(_), CoulombLaw::Softened) => sym_rows_lanes::<SOFT_CONST>(b, lo, hi, fx, fy, fz),
            (Path::Scalar | Path::Lanes | Path::Simd(_), _) => unreachable!("full-row kernels do not use blocks"),
        }
        // An uncharged bead's entries hold ±0 sums of 0·(finite) terms, or NaN from a NaN
        // partner; it feels nothing, as in the full-row kernels.
        for (j, &qj) in b.q[lo..].iter().enumerate() {
            if qj == 0.0 {
                (fx[j], fy[j], fz[j]) = (0.0, 0.0, 0.0);
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn check<'a>(
        &self,
        x: &'a [f64],
        y: &'a [f64],
        z: &'a [f64],
        q: &'a [f64],
        a: &'a [f64],
        fx: &[f64],
        fy: &[f64],
        fz: &[f64],
    ) -> Result<Beads<'a>> {
        check_args(x.len(), y, z, q, a, fx, fy, fz, self.law)?;
        Ok(Beads { x, y, z, q, a })
    }

    /// Rows `i0 .. i0 + fx.len()` into `fx, fy, fz` (the chunk's slices).
    fn rows(&self, b: Beads<'_>, i0: usize, fx: &mut [f64], fy: &mut [f64], fz: &mut [f64]) {
        for (k, ((fx, fy), fz)) in fx.iter_mut().zip(fy.iter_mut()).zip(fz.iter_mut()).enumerate() {
            let i = i0 + k;
            let qi = b.q[i];
            // A frozen (uncharged) bead feels nothing; skipping also keeps F_i an exact +0.
            if qi == 0.0 {
                (*fx, *fy, *fz) = (0.0, 0.0, 0.0);
                continue;
            }
            let s = self.row(b, i);
            (*fx, *fy, *fz) = (qi * s[0], qi * s[1], qi * s[2]);
        }
    }

    /// `Σ_{j≠i} q_j (r_i − r_j)/(R_ij D_ij²)`, by the resolved path.
    #[inline]
    fn row(&self, b: Beads<'_>, i: usize) -> [f64; 3] {
        match (self.path, self.law) {
            (Path::Scalar, law) => row_scalar(b, i, law),
            (Path::Lanes, CoulombLaw::InverseSquare) => row_lanes_inv(b, i),
            (Path::Lanes, CoulombLaw::Softened) => row_lanes_soft(b, i),
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Path::Simd(p)` is only constructed after `p.supported()` returned true on
            // this CPU, which is what the `target_feature` functions require. Lengths of all
            // slices were checked against n in `check`.
            (Path::Simd(p), law) => unsafe { x86::row(p, law, b, i) },
            #[cfg(not(target_arch = "x86_64"))]
            (Path::Simd(_), CoulombLaw::InverseSquare) => row_lanes_inv(b, i),
            #[cfg(not(target_arch = "x86_64"))]
            (Path::Simd(_), CoulombLaw::Softened) => row_lanes_soft(b, i),
            (Path::SymLanes | Path::SymSimd(_), _) => unreachable!("symmetric kernels have no full rows"),
        }
    }
}

/// One row block of the symmetric kernels: rows `lo..hi`, forces of beads `lo..n` in `f`.
struct Block<'a> {
    lo: usize,
    hi: usize,
    f: [&'a mut [f64]; 3],
}

/// Number of row blocks for n beads: a function of n alone (module docs, "Threads").
fn sym_blocks(n: usize, split_min: usize) -> usize {
    if n >= split_min { SYM_BLOCKS } else { 1 }
}

/// Block boundaries `0 = s_0 < s_1 < … < s_B = n` of about equal work. Row i costs
/// `w_i = n − 1 − i + c` (its pairs plus [`SYM_ROW_COST`]), so the rows before s cost
/// `W(s) = s (n − 1/2 + c) − s²/2`, and `W(s_k) = (k/B) W(n)` gives
/// `s_k = m − √(m² − 2 (k/B) W(n))` with `m = n − 1/2 + c`. Top rows are longer, so the
/// first block has the fewest rows (for two blocks `s_1 ≈ 0.29 n`).
fn sym_bounds(n: usize) -> [usize; SYM_BLOCKS + 1] {
    let (nf, c) = (n as f64, SYM_ROW_COST);
    let m = nf - 0.5 + c;
    let total = nf * m - 0.5 * nf * nf;
    let mut s = [n; SYM_BLOCKS + 1];
    s[0] = 0;
    for k in 1..SYM_BLOCKS {
        let w = total * k as f64 / SYM_BLOCKS as f64;
        let sk = (m - (m * m - 2.0 * w).max(0.0).sqrt()).round() as usize;
        s[k] = sk.clamp(s[k - 1], n);
    }
    s
}

/// Argument checks of [`Coulomb::check`] (lengths, radii). The message is only built on
/// failure, so the success path does not allocate.
#[allow(clippy::too_many_arguments)]
fn check_args(
    n: usize,
    y: &[f64],
    z: &[f64],
    q: &[f64],
    a: &[f64],
    fx: &[f64],
    fy: &[f64],
    fz: &[f64],
    law: CoulombLaw,
) -> Result<()> {
    let lens = [("y", y.len()), ("z", z.len()), ("q", q.len()), ("fx", fx.len()), ("fy", fy.len()), ("fz", fz.len())];
    for (name, len) in lens {
        if len != n {
            return Err(Error::invalid(format!("coulomb: length of `{name}`"), len, format!("must equal length of `x` = {n}")));
        }
    }
    if law == CoulombLaw::Softened && a.len() != n {
        return Err(Error::invalid(
            "coulomb: length of `a`",
            a.len(),
            format!("the softened law needs one radius per bead, length of `x` = {n}"),
        ));
    }
    if law == CoulombLaw::Softened {
        // A negative radius can make D = 0 and the sum infinite (O(n) against the O(n²) sum).
        // NaN is let through on purpose: like a NaN position or charge it turns the affected
        // forces into NaN, which the solver's divergence check then reports.
        if let Some(i) = a.iter().position(|&r| r < 0.0) {
            return Err(Error::invalid(format!("coulomb: radius a[{i}]"), a[i], "bead radii must be ≥ 0"));
        }
    }
    Ok(())
}

/// Serial [`Coulomb::forces`] as a free function.
#[allow(clippy::too_many_arguments)]
pub fn coulomb(
    law: CoulombLaw,
    kernel: Kernel,
    x: &[f64],
    y: &[f64],
    z: &[f64],
    q: &[f64],
    a: &[f64],
    fx: &mut [f64],
    fy: &mut [f64],
    fz: &mut [f64],
) -> Result<()> {
    Coulomb::new(law, kernel).forces(x, y, z, q, a, fx, fy, fz)
}

/// Parallel [`Coulomb::forces_par`] as a free function (bit-identical to [`coulomb`]).
#[allow(clippy::too_many_arguments)]
pub fn coulomb_par(
    law: CoulombLaw,
    kernel: Kernel,
    x: &[f64],
    y: &[f64],
    z: &[f64],
    q: &[f64],
    a: &[f64],
    fx: &mut [f64],
    fy: &mut [f64],
    fz: &mut [f64],
) -> Result<()> {
    Coulomb::new(law, kernel).forces_par(x, y, z, q, a, fx, fy, fz)
}

/// `Σ_{j ∈ [lo, hi)} q_j (r − r_j)/|r − r_j|³` over a contiguous range of points, pairs with
/// `R² < TINY_R2` skipped (the self-term too): the direct near field of the Barnes–Hut tree's
/// leaves. `avx2` selects the AVX2 + FMA sqrt + div vectors and must only be true where
/// `SimdPath::Avx2.supported()`; else the portable 8 lanes. All slices have length ≥ `hi`.
#[allow(clippy::too_many_arguments)]
#[inline]
pub(crate) fn inv_square_segment(avx2: bool, x: &[f64], y: &[f64], z: &[f64], q: &[f64], lo: usize, hi: usize, r: [f64; 3]) -> [f64; 3] {
    assert!(hi <= x.len() && hi <= y.len() && hi <= z.len() && hi <= q.len() && lo <= hi);
    let b = Beads { x, y, z, q, a: &[] };
    #[cfg(target_arch = "x86_64")]
    if avx2 {
        // SAFETY: the caller only passes `avx2` where the CPU supports AVX2 + FMA; the range
        // lies in every slice (asserted).
        return unsafe { x86::segment_inv256(b, lo, hi, r) };
    }
    let _ = avx2;
    let mut acc = [[0.0; LANES]; 3];
    lanes_segment::<INV>(b, lo, hi, r[0], r[1], r[2], 0.0, &mut acc);
    lanes_reduce(&acc)
}

// ---------------------------------------------------------------------------------------------
// Scalar: the oracle
// ---------------------------------------------------------------------------------------------

fn row_scalar(b: Beads<'_>, i: usize, law: CoulombLaw) -> [f64; 3] {
    let (xi, yi, zi) = (b.x[i], b.y[i], b.z[i]);
    let mut s = [0.0; 3];
    for j in 0..b.x.len() {
        if j == i {
            continue;
        }
        let (dx, dy, dz) = (xi - b.x[j], yi - b.y[j], zi - b.z[j]);
        let r2 = dx * dx + dy * dy + dz * dz;
        if r2 < TINY_R2 {
            continue;
        }
        let r = r2.sqrt();
        let d = match law {
            CoulombLaw::InverseSquare => r,
            CoulombLaw::Softened => r + b.a[i.min(j)],
        };
        let w = b.q[j] / (r * d * d);
        s[0] += w * dx;
        s[1] += w * dy;
        s[2] += w * dz;
    }
    s
}

// ---------------------------------------------------------------------------------------------
// Lanes: fixed-width accumulators, auto-vectorised
// ---------------------------------------------------------------------------------------------

/// `q_j / (R D²)` for one pair, or 0 for a skipped pair. Written as a select of two finite-or-inf
/// values (no branch), so it vectorises; `r2 = 0` gives inf/NaN on the discarded side only.
#[inline(always)]
fn weight<const M: u8>(r2: f64, qj: f64, aj: f64) -> f64 {
    let w = if M == INV {
        qj / (r2 * r2.sqrt())
    } else {
        let r = r2.sqrt();
        let s = r + aj;
        qj / (r * s * s)
    };
    if r2 < TINY_R2 { 0.0 } else { w }
}

/// Add segment `j ∈ [lo, hi)` of row `(xi, yi, zi)` into the lane accumulators. The radius is
/// `a[j]` for `SOFT_SLICE`, `ai` for `SOFT_CONST`, unused for `INV`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn lanes_segment<const M: u8>(b: Beads<'_>, lo: usize, hi: usize, xi: f64, yi: f64, zi: f64, ai: f64, acc: &mut [[f64; LANES]; 3]) {
    let (x, y, z, q) = (&b.x[lo..hi], &b.y[lo..hi], &b.z[lo..hi], &b.q[lo..hi]);
    // The radius slice is only read for SOFT_SLICE; elsewhere `x` stands in, so every mode has
    // the same shape.
    let a = if M == SOFT_SLICE { &b.a[lo..hi] } else { x };
    let (xc, xr) = x.as_chunks::<LANES>();
    let (yc, yr) = y.as_chunks::<LANES>();
    let (zc, zr) = z.as_chunks::<LANES>();
    let (qc, qr) = q.as_chunks::<LANES>();
    let (ac, ar) = a.as_chunks::<LANES>();
    for ((((xs, ys), zs), qs), as_) in xc.iter().zip(yc).zip(zc).zip(qc).zip(ac) {
        // Straight-line lane code, one statement per stage, so the SLP vectoriser packs each
        // stage across the 8 lanes.
        let mut d = [[0.0; LANES]; 3];
        let mut w = [0.0; LANES];
        for l in 0..LANES {
            d[0][l] = xi - xs[l];
            d[1][l] = yi - ys[l];
            d[2][l] = zi - zs[l];
        }
        for l in 0..LANES {
            let r2 = d[0][l] * d[0][l] + d[1][l] * d[1][l] + d[2][l] * d[2][l];
            w[l] = weight::<M>(r2, qs[l], if M == SOFT_SLICE { as_[l] } else { ai });
        }
        for c in 0..3 {
            for l in 0..LANES {
                acc[c][l] += w[l] * d[c][l];
            }
        }
    }
    for l in 0..xr.len() {
        let (dx, dy, dz) = (xi - xr[l], yi - yr[l], zi - zr[l]);
        let r2 = dx * dx + dy * dy + dz * dz;
        let w = weight::<M>(r2, qr[l], if M == SOFT_SLICE { ar[l] } else { ai });
        acc[0][l] += w * dx;
        acc[1][l] += w * dy;
        acc[2][l] += w * dz;
    }
}

/// Fixed-order reduction of the lane accumulators.
#[inline(always)]
fn lanes_reduce(acc: &[[f64; LANES]; 3]) -> [f64; 3] {
    acc.map(|v| ((v[0] + v[4]) + (v[1] + v[5])) + ((v[2] + v[6]) + (v[3] + v[7])))
}

fn row_lanes_inv(b: Beads<'_>, i: usize) -> [f64; 3] {
    let mut acc = [[0.0; LANES]; 3];
    // The self-term j = i has R = 0 and is masked by the R test like any coincident pair.
    lanes_segment::<INV>(b, 0, b.x.len(), b.x[i], b.y[i], b.z[i], 0.0, &mut acc);
    lanes_reduce(&acc)
}

fn row_lanes_soft(b: Beads<'_>, i: usize) -> [f64; 3] {
    let mut acc = [[0.0; LANES]; 3];
    let (xi, yi, zi, ai) = (b.x[i], b.y[i], b.z[i], b.a[i]);
    // j < i: the upstream bead is j, radius a_j; j > i: it is i, radius a_i.
    lanes_segment::<SOFT_SLICE>(b, 0, i, xi, yi, zi, ai, &mut acc);
    lanes_segment::<SOFT_CONST>(b, i + 1, b.x.len(), xi, yi, zi, ai, &mut acc);
    lanes_reduce(&acc)
}

// ---------------------------------------------------------------------------------------------
// SymmetricLanes: each unordered pair once, auto-vectorised
// ---------------------------------------------------------------------------------------------

/// `q_i q_j / (R D²)` for one pair of the triangle (`j > i`, so the upstream radius is `a_i`),
/// or 0 for a skipped pair; branch-free like [`weight`].
#[inline(always)]
fn weight_pair<const M: u8>(r2: f64, qq: f64, ai: f64) -> f64 {
    let w = if M == INV {
        qq / (r2 * r2.sqrt())
    } else {
        let r = r2.sqrt();
        let s = r + ai;
        qq / (r * s * s)
    };
    if r2 < TINY_R2 { 0.0 } else { w }
}

/// Rows `lo..hi` of the triangle: for each charged `i`, the pairs `(i, j)`, `j ∈ (i, n)`, each
/// evaluated once as `t = q_i q_j (r_i − r_j)/(R D²)`: `t` is summed in lanes for bead i and
/// subtracted from the stored `f_j` (Newton's third law). `f*[k]` is bead `lo + k`.
fn sym_rows_lanes<const M: u8>(b: Beads<'_>, lo: usize, hi: usize, fx: &mut [f64], fy: &mut [f64], fz: &mut [f64]) {
    let n = b.x.len();
    for i in lo..hi {
        let qi = b.q[i];
        // An uncharged bead's pairs are all zero: nothing to add anywhere.
        if qi == 0.0 {
            continue;
        }
        let (xi, yi, zi, ai) = (b.x[i], b.y[i], b.z[i], if M == INV { 0.0 } else { b.a[i] });
        let k = i - lo;
        let (x, y, z, q) = (&b.x[i + 1..n], &b.y[i + 1..n], &b.z[i + 1..n], &b.q[i + 1..n]);
        let (gx, gy, gz) = (&mut fx[k + 1..], &mut fy[k + 1..], &mut fz[k + 1..]);
        let mut acc = [[0.0; LANES]; 3];
        let (xc, xr) = x.as_chunks::<LANES>();
        let (yc, yr) = y.as_chunks::<LANES>();
        let (zc, zr) = z.as_chunks::<LANES>();
        let (qc, qr) = q.as_chunks::<LANES>();
        let (gxc, gxr) = gx.as_chunks_mut::<LANES>();
        let (gyc, gyr) = gy.as_chunks_mut::<LANES>();
        let (gzc, gzr) = gz.as_chunks_mut::<LANES>();
        let g = gxc.iter_mut().zip(gyc.iter_mut()).zip(gzc.iter_mut());
        for ((((xs, ys), zs), qs), ((gx, gy), gz)) in xc.iter().zip(yc).zip(zc).zip(qc).zip(g) {
            // Stage by stage over the lanes, as in `lanes_segment`, so the SLP vectoriser packs it.
            let mut d = [[0.0; LANES]; 3];
            let mut w = [0.0; LANES];
            for l in 0..LANES {
                d[0][l] = xi - xs[l];
                d[1][l] = yi - ys[l];
                d[2][l] = zi - zs[l];
            }
            for l in 0..LANES {
                let r2 = d[0][l] * d[0][l] + d[1][l] * d[1][l] + d[2][l] * d[2][l];
                w[l] = weight_pair::<M>(r2, qi * qs[l], ai);
            }
            for (c, g) in [gx, gy, gz].into_iter().enumerate() {
                for l in 0..LANES {
                    let t = w[l] * d[c][l];
                    acc[c][l] += t;
                    g[l] -= t;
                }
            }
        }
        for l in 0..xr.len() {
            let (dx, dy, dz) = (xi - xr[l], yi - yr[l], zi - zr[l]);
            let w = weight_pair::<M>(dx * dx + dy * dy + dz * dz, qi * qr[l], ai);
            for (c, (d, g)) in [(dx, &mut gxr[l]), (dy, &mut gyr[l]), (dz, &mut gzr[l])].into_iter().enumerate() {
                let t = w * d;
                acc[c][l] += t;
                *g -= t;
            }
        }
        let s = lanes_reduce(&acc);
        fx[k] += s[0];
        fy[k] += s[1];
        fz[k] += s[2];
    }
}

// ---------------------------------------------------------------------------------------------
// Simd: x86_64 intrinsics
// ---------------------------------------------------------------------------------------------

#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::*;

    use super::{Beads, CoulombLaw, INV, SOFT_CONST, SOFT_SLICE, SimdPath, TINY_R2};

    /// Row `i` of the triangle: pointers to bead `i + 1` in the inputs and in the block's
    /// force slices; the row has `n − i − 1` pairs.
    struct RowPtrs {
        x: *const f64,
        y: *const f64,
        z: *const f64,
        q: *const f64,
        f: [*mut f64; 3],
    }

    /// Rows `lo..hi` of the triangle into `fx, fy, fz` (bead `lo + k` at index k), on path `p`:
    /// the intrinsics form of `super::sym_rows_lanes`, with the softening radius `a_i` (the
    /// upstream member of every pair in row i).
    ///
    /// # Safety
    /// The CPU must support `p`; `lo ≤ hi ≤ n = b.x.len()`; `b.y`, `b.z`, `b.q` (and `b.a` for
    /// the softened law) have length n; `fx`, `fy`, `fz` have length `n − lo`. No alignment is
    /// needed: every vector access is an unaligned (`loadu`/`storeu`) or masked one, and every
    /// lane it reads or writes lies in its slice (full vectors end at or before the row's end,
    /// the tail is masked). The slices do not overlap (`&mut` and `&`), so the stores into `f`
    /// cannot change an input.
    #[allow(clippy::too_many_arguments)]
    pub(super) unsafe fn sym_rows(
        p: SimdPath,
        law: CoulombLaw,
        b: Beads<'_>,
        lo: usize,
        hi: usize,
        fx: &mut [f64],
        fy: &mut [f64],
        fz: &mut [f64],
    ) {
        debug_assert!(lo <= hi && hi <= b.x.len() && [fx.len(), fy.len(), fz.len()] == [b.x.len() - lo; 3]);
        // SAFETY: forwarded from the caller's contract.
        unsafe {
            match (p, law) {
                (SimdPath::Avx512, CoulombLaw::InverseSquare) => sym512::<INV>(b, lo, hi, fx, fy, fz),
                (SimdPath::Avx512, CoulombLaw::Softened) => sym512::<SOFT_CONST>(b, lo, hi, fx, fy, fz),
                (SimdPath::Avx2, CoulombLaw::InverseSquare) => sym256::<INV, false>(b, lo, hi, fx, fy, fz),
                (SimdPath::Avx2, CoulombLaw::Softened) => sym256::<SOFT_CONST, false>(b, lo, hi, fx, fy, fz),
                (SimdPath::Avx2Rsqrt, CoulombLaw::InverseSquare) => sym256::<INV, true>(b, lo, hi, fx, fy, fz),
                (SimdPath::Avx2Rsqrt, CoulombLaw::Softened) => sym256::<SOFT_CONST, true>(b, lo, hi, fx, fy, fz),
            }
        }
    }

    /// Pointers for row `i` of a block starting at `lo`.
    ///
    /// # Safety
    /// `lo ≤ i < n`, the inputs have length n and the force slices length `n − lo`, so every
    /// pointer is at most one past the end of its slice.
    #[inline(always)]
    unsafe fn row_ptrs(b: Beads<'_>, lo: usize, i: usize, f: [&mut [f64]; 3]) -> RowPtrs {
        // SAFETY: `i + 1 ≤ n` and `i + 1 − lo ≤ n − lo` (caller's contract).
        unsafe {
            RowPtrs {
                x: b.x.as_ptr().add(i + 1),
                y: b.y.as_ptr().add(i + 1),
                z: b.z.as_ptr().add(i + 1),
                q: b.q.as_ptr().add(i + 1),
                f: f.map(|f| f.as_mut_ptr().add(i + 1 - lo)),
            }
        }
    }

    /// Row `i` on path `p`.
    ///
    /// # Safety
    /// The CPU must support `p` (`p.supported()`), and every slice of `b` that the law reads must
    /// have length `b.x.len() > i`.
    #[inline]
    pub(super) unsafe fn row(p: SimdPath, law: CoulombLaw, b: Beads<'_>, i: usize) -> [f64; 3] {
        // SAFETY: forwarded from the caller's contract.
        unsafe {
            match (p, law) {
                (SimdPath::Avx512, CoulombLaw::InverseSquare) => row512_inv(b, i),
                (SimdPath::Avx512, CoulombLaw::Softened) => row512_soft(b, i),
                (SimdPath::Avx2, CoulombLaw::InverseSquare) => row256_inv::<false>(b, i),
                (SimdPath::Avx2, CoulombLaw::Softened) => row256_soft::<false>(b, i),
                (SimdPath::Avx2Rsqrt, CoulombLaw::InverseSquare) => row256_inv::<true>(b, i),
                (SimdPath::Avx2Rsqrt, CoulombLaw::Softened) => row256_soft::<true>(b, i),
            }
        }
    }

    // ----- AVX-512F --------------------------------------------------------------------------

    /// One vector of 8 pairs: loads at `j` under lane mask `k`, accumulates into `acc`.
    #[target_feature(enable = "avx512f")]
    #[inline]
    unsafe fn pairs512<const M: u8>(b: Beads<'_>, j: usize, k: __mmask8, ri: [__m512d; 4], acc: &mut [__m512d; 3]) {
        // SAFETY: the caller guarantees lanes set in `k` index within the slices; masked-off
        // lanes are not accessed (AVX-512 masked loads suppress faults).
        unsafe {
            let xj = _mm512_maskz_loadu_pd(k, b.x.as_ptr().add(j));
            let yj = _mm512_maskz_loadu_pd(k, b.y.as_ptr().add(j));
            let zj = _mm512_maskz_loadu_pd(k, b.z.as_ptr().add(j));
            let qj = _mm512_maskz_loadu_pd(k, b.q.as_ptr().add(j));
            let dx = _mm512_sub_pd(ri[0], xj);
            let dy = _mm512_sub_pd(ri[1], yj);
            let dz = _mm512_sub_pd(ri[2], zj);
            let r2 = _mm512_fmadd_pd(dz, dz, _mm512_fmadd_pd(dy, dy, _mm512_mul_pd(dx, dx)));
            // Keep the lane unless R² < TINY (NLT_UQ: NaN is kept, so NaN input propagates as in
            // the scalar oracle).
            let ok = k & _mm512_cmp_pd_mask::<_CMP_NLT_UQ>(r2, _mm512_set1_pd(TINY_R2));
            // 1/R: 14-bit estimate, two Newton steps y ← y(3/2 − (r²/2) y²), 2⁻¹⁴ → 2⁻²⁷ → 2⁻⁵⁴.
            let h = _mm512_mul_pd(r2, _mm512_set1_pd(0.5));
            let c15 = _mm512_set1_pd(1.5);
            let mut y = _mm512_rsqrt14_pd(r2);
            y = _mm512_mul_pd(y, _mm512_fnmadd_pd(_mm512_mul_pd(h, y), y, c15));
            y = _mm512_mul_pd(y, _mm512_fnmadd_pd(_mm512_mul_pd(h, y), y, c15));
            let qy = _mm512_mul_pd(qj, y);
            let w = if M == INV {
                // q / R³
                _mm512_mul_pd(qy, _mm512_mul_pd(y, y))
            } else {
                let aj = if M == SOFT_SLICE { _mm512_maskz_loadu_pd(k, b.a.as_ptr().add(j)) } else { ri[3] };
                // s = R + a; 1/s: 14-bit estimate, two Newton steps t ← t(2 − s t).
                let s = _mm512_fmadd_pd(r2, y, aj);
                let c2 = _mm512_set1_pd(2.0);
                let mut t = _mm512_rcp14_pd(s);
                t = _mm512_mul_pd(t, _mm512_fnmadd_pd(s, t, c2));
                t = _mm512_mul_pd(t, _mm512_fnmadd_pd(s, t, c2));
                // q / (R s²)
                _mm512_mul_pd(qy, _mm512_mul_pd(t, t))
            };
            // Zero the skipped lanes (their w may be inf or NaN from R = 0).
            let w = _mm512_maskz_mov_pd(ok, w);
            acc[0] = _mm512_fmadd_pd(w, dx, acc[0]);
            acc[1] = _mm512_fmadd_pd(w, dy, acc[1]);
            acc[2] = _mm512_fmadd_pd(w, dz, acc[2]);
        }
    }

    /// Segment `j ∈ [lo, hi)`.
    #[target_feature(enable = "avx512f")]
    #[inline]
    unsafe fn segment512<const M: u8>(b: Beads<'_>, lo: usize, hi: usize, ri: [__m512d; 4], acc: &mut [__m512d; 3]) {
        let mut j = lo;
        // SAFETY: full vectors cover [j, j+8) ⊂ [lo, hi); the tail mask covers [j, hi).
        unsafe {
            while j + 8 <= hi {
                pairs512::<M>(b, j, 0xff, ri, acc);
                j += 8;
            }
            if j < hi {
                pairs512::<M>(b, j, ((1u32 << (hi - j)) - 1) as __mmask8, ri, acc);
            }
        }
    }

    #[target_feature(enable = "avx512f")]
    fn splat512(b: Beads<'_>, i: usize, ai: f64) -> ([__m512d; 4], [__m512d; 3]) {
        let ri = [_mm512_set1_pd(b.x[i]), _mm512_set1_pd(b.y[i]), _mm512_set1_pd(b.z[i]), _mm512_set1_pd(ai)];
        (ri, [_mm512_setzero_pd(); 3])
    }

    #[target_feature(enable = "avx512f")]
    fn reduce512(acc: [__m512d; 3]) -> [f64; 3] {
        acc.map(|v| _mm512_reduce_add_pd(v))
    }

    #[target_feature(enable = "avx512f")]
    unsafe fn row512_inv(b: Beads<'_>, i: usize) -> [f64; 3] {
        let (ri, mut acc) = splat512(b, i, 0.0);
        // SAFETY: [0, n) is in bounds; the self-term is masked by the R test.
        unsafe { segment512::<INV>(b, 0, b.x.len(), ri, &mut acc) };
        reduce512(acc)
    }

    #[target_feature(enable = "avx512f")]
    unsafe fn row512_soft(b: Beads<'_>, i: usize) -> [f64; 3] {
        let (ri, mut acc) = splat512(b, i, b.a[i]);
        // SAFETY: both segments lie in [0, n); `a` has length n for the softened law.
        unsafe {
            segment512::<SOFT_SLICE>(b, 0, i, ri, &mut acc);
            segment512::<SOFT_CONST>(b, i + 1, b.x.len(), ri, &mut acc);
        }
        reduce512(acc)
    }

    /// The symmetric form of [`pairs512`]: pairs `(i, i+1+t+l)` for the lanes l of `k`.
    ///
    /// # Safety
    /// Lanes set in `k` index within the row (`t + l < n − i − 1`); with `TAIL = false`, `k`
    /// must be all ones (full, unmasked loads and stores).
    #[target_feature(enable = "avx512f")]
    #[inline]
    unsafe fn sym_pairs512<const M: u8, const TAIL: bool>(p: &RowPtrs, t: usize, k: __mmask8, ri: [__m512d; 5], acc: &mut [__m512d; 3]) {
        // SAFETY: the caller guarantees the lanes of `k` are in bounds; masked loads and stores
        // do not touch (or fault on) the other lanes.
        unsafe {
            let ld = |q: *const f64| if TAIL { _mm512_maskz_loadu_pd(k, q) } else { _mm512_loadu_pd(q) };
            let xj = ld(p.x.add(t));
            let yj = ld(p.y.add(t));
            let zj = ld(p.z.add(t));
            let qj = ld(p.q.add(t));
            let d = [_mm512_sub_pd(ri[0], xj), _mm512_sub_pd(ri[1], yj), _mm512_sub_pd(ri[2], zj)];
            let r2 = _mm512_fmadd_pd(d[2], d[2], _mm512_fmadd_pd(d[1], d[1], _mm512_mul_pd(d[0], d[0])));
            let ok = k & _mm512_cmp_pd_mask::<_CMP_NLT_UQ>(r2, _mm512_set1_pd(TINY_R2));
            // 1/R and 1/(R + a_i) exactly as in `pairs512` (rsqrt14/rcp14, two Newton steps each).
            let h = _mm512_mul_pd(r2, _mm512_set1_pd(0.5));
            let c15 = _mm512_set1_pd(1.5);
            let mut y = _mm512_rsqrt14_pd(r2);
            y = _mm512_mul_pd(y, _mm512_fnmadd_pd(_mm512_mul_pd(h, y), y, c15));
            y = _mm512_mul_pd(y, _mm512_fnmadd_pd(_mm512_mul_pd(h, y), y, c15));
            let qy = _mm512_mul_pd(_mm512_mul_pd(ri[4], qj), y);
            let w = if M == INV {
                _mm512_mul_pd(qy, _mm512_mul_pd(y, y))
            } else {
                let s = _mm512_fmadd_pd(r2, y, ri[3]);
                let c2 = _mm512_set1_pd(2.0);
                let mut u = _mm512_rcp14_pd(s);
                u = _mm512_mul_pd(u, _mm512_fnmadd_pd(s, u, c2));
                u = _mm512_mul_pd(u, _mm512_fnmadd_pd(s, u, c2));
                _mm512_mul_pd(qy, _mm512_mul_pd(u, u))
            };
            let w = _mm512_maskz_mov_pd(ok, w);
            for c in 0..3 {
                acc[c] = _mm512_fmadd_pd(w, d[c], acc[c]);
                let f = p.f[c].add(t);
                let g = _mm512_fnmadd_pd(w, d[c], ld(f));
                if TAIL {
                    _mm512_mask_storeu_pd(f, k, g);
                } else {
                    _mm512_storeu_pd(f, g);
                }
            }
        }
    }

    /// AVX-512F rows of the triangle (see [`sym_rows`]).
    #[target_feature(enable = "avx512f")]
    unsafe fn sym512<const M: u8>(b: Beads<'_>, lo: usize, hi: usize, fx: &mut [f64], fy: &mut [f64], fz: &mut [f64]) {
        let n = b.x.len();
        for i in lo..hi {
            let qi = b.q[i];
            if qi == 0.0 {
                continue;
            }
            let ai = if M == INV { 0.0 } else { b.a[i] };
            let ri = [b.x[i], b.y[i], b.z[i], ai, qi].map(|v| _mm512_set1_pd(v));
            let mut acc = [_mm512_setzero_pd(); 3];
            let m = n - i - 1;
            // SAFETY: `lo ≤ i < n` and the lengths are the caller's contract; full vectors cover
            // [t, t+8) ⊂ [0, m), the tail mask covers [t, m).
            unsafe {
                let p = row_ptrs(b, lo, i, [&mut *fx, &mut *fy, &mut *fz]);
                let mut t = 0;
                while t + 8 <= m {
                    sym_pairs512::<M, false>(&p, t, 0xff, ri, &mut acc);
                    t += 8;
                }
                if t < m {
                    sym_pairs512::<M, true>(&p, t, ((1u32 << (m - t)) - 1) as __mmask8, ri, &mut acc);
                }
            }
            let s = reduce512(acc);
            let k = i - lo;
            fx[k] += s[0];
            fy[k] += s[1];
            fz[k] += s[2];
        }
    }

    // ----- AVX2 + FMA ------------------------------------------------------------------------

    /// One vector of 4 pairs at `j` under lane mask `k` (all-ones lanes are active).
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    unsafe fn pairs256<const M: u8>(b: Beads<'_>, j: usize, k: __m256i, ri: [__m256d; 4], acc: &mut [__m256d; 3]) {
        // SAFETY: active lanes of `k` index within the slices; `vmaskmovpd` does not touch (or
        // fault on) inactive lanes.
        unsafe {
            let xj = _mm256_maskload_pd(b.x.as_ptr().add(j), k);
            let yj = _mm256_maskload_pd(b.y.as_ptr().add(j), k);
            let zj = _mm256_maskload_pd(b.z.as_ptr().add(j), k);
            let qj = _mm256_maskload_pd(b.q.as_ptr().add(j), k);
            let dx = _mm256_sub_pd(ri[0], xj);
            let dy = _mm256_sub_pd(ri[1], yj);
            let dz = _mm256_sub_pd(ri[2], zj);
            let r2 = _mm256_fmadd_pd(dz, dz, _mm256_fmadd_pd(dy, dy, _mm256_mul_pd(dx, dx)));
            let ok = _mm256_and_pd(_mm256_castsi256_pd(k), _mm256_cmp_pd::<_CMP_NLT_UQ>(r2, _mm256_set1_pd(TINY_R2)));
            let r = _mm256_sqrt_pd(r2);
            let den = if M == INV {
                _mm256_mul_pd(r2, r)
            } else {
                let aj = if M == SOFT_SLICE { _mm256_maskload_pd(b.a.as_ptr().add(j), k) } else { ri[3] };
                let s = _mm256_add_pd(r, aj);
                _mm256_mul_pd(r, _mm256_mul_pd(s, s))
            };
            let w = _mm256_and_pd(ok, _mm256_div_pd(qj, den));
            acc[0] = _mm256_fmadd_pd(w, dx, acc[0]);
            acc[1] = _mm256_fmadd_pd(w, dy, acc[1]);
            acc[2] = _mm256_fmadd_pd(w, dz, acc[2]);
        }
    }

    #[target_feature(enable = "avx2,fma")]
    #[inline]
    unsafe fn segment256<const M: u8, const RS: bool>(b: Beads<'_>, lo: usize, hi: usize, ri: [__m256d; 4], acc: &mut [__m256d; 3]) {
        let mut j = lo;
        // SAFETY: full vectors cover [j, j+4) ⊂ [lo, hi); the tail mask covers [j, hi).
        unsafe {
            // The rsqrt form declines (and touches nothing) when a lane is out of its range.
            while RS && j + 4 * RS_U <= hi {
                if !pairs256_rs::<M, RS_U>(b, j, ri, acc) {
                    for k in 0..RS_U {
                        pairs256::<M>(b, j + 4 * k, _mm256_set1_epi64x(-1), ri, acc);
                    }
                }
                j += 4 * RS_U;
            }
            while j + 4 <= hi {
                if !RS || !pairs256_rs::<M, 1>(b, j, ri, acc) {
                    pairs256::<M>(b, j, _mm256_set1_epi64x(-1), ri, acc);
                }
                j += 4;
            }
            if j < hi {
                let k = _mm256_cmpgt_epi64(_mm256_set1_epi64x((hi - j) as i64), _mm256_setr_epi64x(0, 1, 2, 3));
                pairs256::<M>(b, j, k, ri, acc);
            }
        }
    }

    /// The inverse-square sum of `j ∈ [lo, hi)` at `r` by the exact AVX2 vectors.
    ///
    /// # Safety
    /// The CPU must support AVX2 + FMA; `lo ≤ hi ≤` every slice's length.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn segment_inv256(b: Beads<'_>, lo: usize, hi: usize, r: [f64; 3]) -> [f64; 3] {
        let ri = [_mm256_set1_pd(r[0]), _mm256_set1_pd(r[1]), _mm256_set1_pd(r[2]), _mm256_setzero_pd()];
        let mut acc = [_mm256_setzero_pd(); 3];
        // SAFETY: the caller's contract.
        unsafe { segment256::<INV, false>(b, lo, hi, ri, &mut acc) };
        reduce256(acc)
    }

    #[target_feature(enable = "avx2,fma")]
    fn splat256(b: Beads<'_>, i: usize, ai: f64) -> ([__m256d; 4], [__m256d; 3]) {
        let ri = [_mm256_set1_pd(b.x[i]), _mm256_set1_pd(b.y[i]), _mm256_set1_pd(b.z[i]), _mm256_set1_pd(ai)];
        (ri, [_mm256_setzero_pd(); 3])
    }

    /// Fixed-order horizontal sum `(v0 + v2) + (v1 + v3)`.
    #[target_feature(enable = "avx2,fma")]
    fn reduce256(acc: [__m256d; 3]) -> [f64; 3] {
        acc.map(|v| {
            let s = _mm_add_pd(_mm256_castpd256_pd128(v), _mm256_extractf128_pd::<1>(v));
            _mm_cvtsd_f64(_mm_add_sd(s, _mm_unpackhi_pd(s, s)))
        })
    }

    #[target_feature(enable = "avx2,fma")]
    unsafe fn row256_inv<const RS: bool>(b: Beads<'_>, i: usize) -> [f64; 3] {
        let (ri, mut acc) = splat256(b, i, 0.0);
        // SAFETY: [0, n) is in bounds; the self-term is masked by the R test (R = 0 is outside
        // the rsqrt range, so its vector takes the exact form).
        unsafe { segment256::<INV, RS>(b, 0, b.x.len(), ri, &mut acc) };
        reduce256(acc)
    }

    #[target_feature(enable = "avx2,fma")]
    unsafe fn row256_soft<const RS: bool>(b: Beads<'_>, i: usize) -> [f64; 3] {
        let (ri, mut acc) = splat256(b, i, b.a[i]);
        // SAFETY: both segments lie in [0, n); `a` has length n for the softened law.
        unsafe {
            segment256::<SOFT_SLICE, RS>(b, 0, i, ri, &mut acc);
            segment256::<SOFT_CONST, RS>(b, i + 1, b.x.len(), ri, &mut acc);
        }
        reduce256(acc)
    }

    /// The symmetric form of [`pairs256`]: pairs `(i, i+1+t+l)` for the active lanes l of `k`.
    ///
    /// # Safety
    /// Active lanes of `k` index within the row (`t + l < n − i − 1`); with `TAIL = false`, `k`
    /// must be all ones (full, unmasked loads and stores).
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    unsafe fn sym_pairs256<const M: u8, const TAIL: bool>(p: &RowPtrs, t: usize, k: __m256i, ri: [__m256d; 5], acc: &mut [__m256d; 3]) {
        // SAFETY: the caller guarantees the active lanes of `k` are in bounds; `vmaskmovpd`
        // neither touches nor faults on inactive lanes. Full vectors are plain unaligned
        // loads and stores (Zen 1's masked store is microcoded and slow).
        unsafe {
            let ld = |q: *const f64| if TAIL { _mm256_maskload_pd(q, k) } else { _mm256_loadu_pd(q) };
            let xj = ld(p.x.add(t));
            let yj = ld(p.y.add(t));
            let zj = ld(p.z.add(t));
            let qj = ld(p.q.add(t));
            let d = [_mm256_sub_pd(ri[0], xj), _mm256_sub_pd(ri[1], yj), _mm256_sub_pd(ri[2], zj)];
            let r2 = _mm256_fmadd_pd(d[2], d[2], _mm256_fmadd_pd(d[1], d[1], _mm256_mul_pd(d[0], d[0])));
            let mut ok = _mm256_cmp_pd::<_CMP_NLT_UQ>(r2, _mm256_set1_pd(TINY_R2));
            if TAIL {
                ok = _mm256_and_pd(ok, _mm256_castsi256_pd(k));
            }
            let r = _mm256_sqrt_pd(r2);
            let den = if M == INV {
                _mm256_mul_pd(r2, r)
            } else {
                let s = _mm256_add_pd(r, ri[3]);
                _mm256_mul_pd(r, _mm256_mul_pd(s, s))
            };
            let w = _mm256_and_pd(ok, _mm256_div_pd(_mm256_mul_pd(ri[4], qj), den));
            for c in 0..3 {
                acc[c] = _mm256_fmadd_pd(w, d[c], acc[c]);
                let f = p.f[c].add(t);
                let g = _mm256_fnmadd_pd(w, d[c], ld(f));
                if TAIL {
                    _mm256_maskstore_pd(f, k, g);
                } else {
                    _mm256_storeu_pd(f, g);
                }
            }
        }
    }

    /// Lane mask of the first `m` lanes (`1 ≤ m ≤ 3` in use).
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    fn first_lanes256(m: usize) -> __m256i {
        _mm256_cmpgt_epi64(_mm256_set1_epi64x(m as i64), _mm256_setr_epi64x(0, 1, 2, 3))
    }

    /// AVX2+FMA rows of the triangle (see [`sym_rows`]).
    ///
    /// Measured alternatives on Zen 1 (n = 2000, ns per unordered pair, this loop ≈ 2.9): a
    /// two-pass chunk (all `w` of 32 pairs first, then the updates) no better, since LLVM keeps
    /// the differences on the stack; two rows per `j` vector (shared loads and `f_j` update)
    /// ≈ the same, as it spills registers; `t = w d` with adds instead of FMAs 3.0; an f32
    /// `sqrtps` seed with a Heron step folded into the one division 3.45; one division shared by
    /// two vectors 4.0. Zen 1's divider does not overlap well with the extra FMAs this loop has
    /// over the full row (11 multiply/FMA per vector against 7). With `RS` (the rsqrt weights),
    /// tried again: two rows per `j` vector 1.40 against 1.28 ns per ordered pair, the
    /// differences reloaded instead of kept 1.35–1.60 (benches/README.md, seventh pass).
    #[target_feature(enable = "avx2,fma")]
    unsafe fn sym256<const M: u8, const RS: bool>(b: Beads<'_>, lo: usize, hi: usize, fx: &mut [f64], fy: &mut [f64], fz: &mut [f64]) {
        let n = b.x.len();
        for i in lo..hi {
            let qi = b.q[i];
            if qi == 0.0 {
                continue;
            }
            let ai = if M == INV { 0.0 } else { b.a[i] };
            let ri = [b.x[i], b.y[i], b.z[i], ai, qi].map(|v| _mm256_set1_pd(v));
            let mut acc = [_mm256_setzero_pd(); 3];
            let m = n - i - 1;
            // SAFETY: `lo ≤ i < n` and the lengths are the caller's contract; full vectors cover
            // [t, t+4) ⊂ [0, m), the tail mask covers [t, m).
            unsafe {
                let p = row_ptrs(b, lo, i, [&mut *fx, &mut *fy, &mut *fz]);
                let mut t = 0;
                // The rsqrt form declines (and touches nothing) when a lane is out of range.
                while RS && t + 4 * RS_U <= m {
                    if !sym_pairs256_rs::<M, RS_U>(&p, t, ri, None, &mut acc) {
                        for k in 0..RS_U {
                            sym_pairs256::<M, false>(&p, t + 4 * k, _mm256_set1_epi64x(-1), ri, &mut acc);
                        }
                    }
                    t += 4 * RS_U;
                }
                while t + 4 <= m {
                    if !RS || !sym_pairs256_rs::<M, 1>(&p, t, ri, None, &mut acc) {
                        sym_pairs256::<M, false>(&p, t, _mm256_set1_epi64x(-1), ri, &mut acc);
                    }
                    t += 4;
                }
                // The last 1–3 pairs: by the rsqrt route as the full vector that ends the row,
                // its first lanes (pairs already summed) weighted 0, which leaves their sums
                // exactly as they were (0·d = 0 for the finite d the route accepts). Zen 1's
                // masked store is microcoded: the masked exact tail cost 0.13 ns per ordered
                // pair at N = 150 (8 %). Rows shorter than a vector keep the masked tail.
                if RS && t < m && m >= 4 {
                    let keep = _mm256_castsi256_pd(_mm256_cmpgt_epi64(_mm256_setr_epi64x(0, 1, 2, 3), _mm256_set1_epi64x((3 - (m - t)) as i64)));
                    if sym_pairs256_rs::<M, 1>(&p, m - 4, ri, Some(keep), &mut acc) {
                        t = m;
                    }
                }
                if t < m {
                    sym_pairs256::<M, true>(&p, t, first_lanes256(m - t), ri, &mut acc);
                }
            }
            let s = reduce256(acc);
            let k = i - lo;
            fx[k] += s[0];
            fy[k] += s[1];
            fz[k] += s[2];
        }
    }

    // ----- AVX2 + FMA, reciprocal square root (no sqrt; no div for 1/R²) ---------------------

    /// Bits of the smallest and largest `r²` (as f32) the seed accepts. Below `f32::MIN_POSITIVE`
    /// `rsqrtps` sees a denormal or zero (result inf); above 1e37 the f32 Newton step would
    /// square a seed below 3e-19 into the f32 denormals. Both bounds keep every f32 value
    /// of the seed stage normal. NaN, inf, 0 and negative bits all fall outside.
    const RS_LO: u32 = f32::MIN_POSITIVE.to_bits();
    /// Vectors per step of the rsqrt loops (interleaved stage by stage, see [`rs_weight`]).
    const RS_U: usize = 4;
    const RS_HI: u32 = 1.0e37f32.to_bits();

    /// Whether every lane of every vector's `r²` (already narrowed to f32) lies in
    /// `[RS_LO, RS_HI]` as bits. One unsigned range test as a signed compare: `bits − RS_LO +
    /// 2³¹` (wrapping) is at most `i32::MIN + (RS_HI − RS_LO)` exactly for the bits in range;
    /// the `U` vectors are folded by a signed max first, so one compare and one branch serve
    /// them all (fewer instructions in flight: the loop is bound by its out-of-order window).
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    fn rs_in_range<const U: usize>(r2f: &[__m128; U]) -> bool {
        let bias = _mm_set1_epi32(i32::MIN.wrapping_sub(RS_LO as i32));
        let x = r2f.map(|v| _mm_add_epi32(_mm_castps_si128(v), bias));
        let m = x[1..].iter().fold(x[0], |m, &v| _mm_max_epi32(m, v));
        let bad = _mm_cmpgt_epi32(m, _mm_set1_epi32(i32::MIN.wrapping_add((RS_HI - RS_LO) as i32)));
        _mm_testz_si128(bad, bad) != 0
    }

    /// `u ≈ 2/R` from `r²` in f32: the 12-bit `rsqrtps` seed `y₀` and one Newton step written
    /// without the 1/2, `u = y₀ (3 − r² y₀²)`; relative error ≲ 1.5·(1.5·2⁻¹²)² + f32 rounding
    /// ≈ 5e-7. Widened to f64 (exactly).
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    fn rs_seed(r2f: __m128) -> __m256d {
        let y0 = _mm_rsqrt_ps(r2f);
        let u = _mm_mul_ps(y0, _mm_fnmadd_ps(_mm_mul_ps(r2f, y0), y0, _mm_set1_ps(3.0)));
        _mm256_cvtps_pd(u)
    }

    /// `q / R³` from `r²` (f64) and `u ≈ 2/R`. With `e = 1 − r² u²/4` (small: |e| ≲ 1e-6),
    /// exactly `R⁻³ = (u/2)³ (1 − e)^{−3/2} = (u/2)³ (1 + 3e/2 + 15e²/8 + O(e³))`; the omitted
    /// terms are ≲ 2.2 e³ ≈ 1e-18, below f64 rounding. In `E = 4e = 4 − r² u²` (one fused
    /// step) the factor becomes `u³ (1/8 + 3E/64 + 15E²/1024)`, all exact binary constants.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    fn rs_inv_cube(r2: __m256d, u: __m256d, q: __m256d) -> __m256d {
        let u2 = _mm256_mul_pd(u, u);
        let e4 = _mm256_fnmadd_pd(r2, u2, _mm256_set1_pd(4.0));
        let p = _mm256_fmadd_pd(_mm256_fmadd_pd(e4, _mm256_set1_pd(15.0 / 1024.0), _mm256_set1_pd(3.0 / 64.0)), e4, _mm256_set1_pd(0.125));
        _mm256_mul_pd(_mm256_mul_pd(_mm256_mul_pd(q, u), u2), p)
    }

    /// `1/R` from `r²` and `u ≈ 2/R`: `(u/2)(1 − e)^{−1/2} = (u/2)(1 + e/2 + 3e²/8 + O(e³))`
    /// (omitted ≲ 0.32 e³), in `E = 4e` as `u (1/2 + E/16 + 3E²/256)`.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    fn rs_inv_r(r2: __m256d, u: __m256d) -> __m256d {
        let e4 = _mm256_fnmadd_pd(r2, _mm256_mul_pd(u, u), _mm256_set1_pd(4.0));
        let p = _mm256_fmadd_pd(_mm256_fmadd_pd(e4, _mm256_set1_pd(3.0 / 256.0), _mm256_set1_pd(1.0 / 16.0)), e4, _mm256_set1_pd(0.5));
        _mm256_mul_pd(u, p)
    }

    /// The weights `q / (R D²)` of `U` vectors of 4 pairs by the rsqrt route, or `None`
    /// (nothing computed beyond `r²`) if a lane's `r²` is outside the seed's range, which
    /// includes the skipped pairs (`R² < TINY_R2`), NaN and the self-term; the caller then uses
    /// the exact form. Inverse square: `q R⁻³` without sqrt or div. Softened: `R = r²·(1/R)`
    /// from the series, then one division `q / (R (R + a)²)`. Each stage runs over the `U`
    /// vectors before the next: the chain from `r²` to `w` is ≈ 80 cycles on Zen 1, longer
    /// than its out-of-order window covers for one vector at a time.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    fn rs_weight<const M: u8, const U: usize>(r2: [__m256d; U], q: [__m256d; U], a: [__m256d; U]) -> Option<[__m256d; U]> {
        let r2f = r2.map(|v| _mm256_cvtpd_ps(v));
        if !rs_in_range(&r2f) {
            return None;
        }
        let u = r2f.map(|v| rs_seed(v));
        Some(std::array::from_fn(|k| {
            if M == INV {
                rs_inv_cube(r2[k], u[k], q[k])
            } else {
                let r = _mm256_mul_pd(r2[k], rs_inv_r(r2[k], u[k]));
                let s = _mm256_add_pd(r, a[k]);
                _mm256_div_pd(q[k], _mm256_mul_pd(r, _mm256_mul_pd(s, s)))
            }
        }))
    }

    /// [`pairs256`] for `U` full vectors at `j, j + 4, …` by the rsqrt route; returns false,
    /// having changed nothing, if [`rs_weight`] declines.
    ///
    /// # Safety
    /// `j + 4U ≤ n` (and `a` has length n for `SOFT_SLICE`).
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    unsafe fn pairs256_rs<const M: u8, const U: usize>(b: Beads<'_>, j: usize, ri: [__m256d; 4], acc: &mut [__m256d; 3]) -> bool {
        // SAFETY: [j, j+4U) is in bounds (caller).
        unsafe {
            let ld = |s: &[f64], k: usize| _mm256_loadu_pd(s.as_ptr().add(j + 4 * k));
            let d: [[__m256d; 3]; U] =
                std::array::from_fn(|k| [_mm256_sub_pd(ri[0], ld(b.x, k)), _mm256_sub_pd(ri[1], ld(b.y, k)), _mm256_sub_pd(ri[2], ld(b.z, k))]);
            let r2 = d.map(|d| _mm256_fmadd_pd(d[2], d[2], _mm256_fmadd_pd(d[1], d[1], _mm256_mul_pd(d[0], d[0]))));
            let qj = std::array::from_fn(|k| ld(b.q, k));
            let aj = std::array::from_fn(|k| if M == SOFT_SLICE { ld(b.a, k) } else { ri[3] });
            let Some(w) = rs_weight::<M, U>(r2, qj, aj) else { return false };
            for k in 0..U {
                for c in 0..3 {
                    acc[c] = _mm256_fmadd_pd(w[k], d[k][c], acc[c]);
                }
            }
            true
        }
    }

    /// [`sym_pairs256`] for `U` full vectors at `t, t + 4, …` by the rsqrt route; returns
    /// false, having changed nothing, if [`rs_weight`] declines. The two updates are FMAs
    /// (`acc + w d`, `f_j − w d`): on Zen 1 this loop is bound by its out-of-order window (the
    /// ≈ 80-cycle chain from `r²` to `w` against a 192-entry reorder buffer), not by the
    /// multiply pipes, so fewer instructions win: 1.32 against 1.41 ns per ordered pair at
    /// N = 2000 for a product and an add and a subtract.
    ///
    /// # Safety
    /// `t + 4U ≤ n − i − 1` for the row of `p`.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    unsafe fn sym_pairs256_rs<const M: u8, const U: usize>(p: &RowPtrs, t: usize, ri: [__m256d; 5], keep: Option<__m256d>, acc: &mut [__m256d; 3]) -> bool {
        // SAFETY: [t, t+4U) is in the row (caller); unaligned full loads and stores.
        unsafe {
            let ld = |s: *const f64, k: usize| _mm256_loadu_pd(s.add(t + 4 * k));
            let d: [[__m256d; 3]; U] =
                std::array::from_fn(|k| [_mm256_sub_pd(ri[0], ld(p.x, k)), _mm256_sub_pd(ri[1], ld(p.y, k)), _mm256_sub_pd(ri[2], ld(p.z, k))]);
            let r2 = d.map(|d| _mm256_fmadd_pd(d[2], d[2], _mm256_fmadd_pd(d[1], d[1], _mm256_mul_pd(d[0], d[0]))));
            let qq = std::array::from_fn(|k| _mm256_mul_pd(ri[4], ld(p.q, k)));
            let Some(mut w) = rs_weight::<M, U>(r2, qq, [ri[3]; U]) else { return false };
            if let Some(keep) = keep {
                w = w.map(|w| _mm256_and_pd(w, keep));
            }
            for k in 0..U {
                for c in 0..3 {
                    acc[c] = _mm256_fmadd_pd(w[k], d[k][c], acc[c]);
                    let f = p.f[c].add(t + 4 * k);
                    _mm256_storeu_pd(f, _mm256_fnmadd_pd(w[k], d[k][c], _mm256_loadu_pd(f)));
                }
            }
            true
        }
    }
}
