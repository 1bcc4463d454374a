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

pub(crate) mod lanes;
pub(crate) mod segment;
#[cfg(target_arch = "x86_64")]
mod x86;

pub use lanes::{SimdPath, TINY_R2};
use lanes::*;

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

