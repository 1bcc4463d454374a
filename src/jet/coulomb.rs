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
//! The sum for each `i` is one "row" that returns `(Σ_j w_ij dx_ij, …)`. Each kernel is a
//! different row:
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
//!   - neither: falls back to `Lanes`. It also falls back on non-x86_64 targets.
//!
//! The kernels differ only in summation order and in how `1/R` is rounded, never in which
//! pairs they include.
//!
//! # Cost
//! ns per ordered pair `(i, j)`, i.e. time / (n(n−1)), one thread, `benches/coulomb.rs`. These
//! were measured on the host at hand: AMD EPYC family 23 model 1 (**Zen 1**, AVX2+FMA, **no
//! AVX-512**), 2 vCPU, shared. So the AVX2 path is what [`Kernel::Simd`] runs there.
//!
//! | kernel | inverse-square n=150 | n=500 | n=2000 | n=5000 | softened n=2000 |
//! |---|---:|---:|---:|---:|---:|
//! | Scalar | 4.95 | 4.88 | 4.86 | 4.86 | 5.77 |
//! | Lanes (generic x86-64, SSE2) | 4.05 | 3.82 | 3.75 | 3.75 | 3.41 |
//! | Simd, AVX2+FMA path | 2.32 | 2.17 | 2.15 | 2.14 | 2.15 |
//! | Simd, AVX2, `forces_par` on 2 threads | 1.25 | 1.11 | 1.08 | 1.08 | 1.08 |
//! | Simd, AVX-512 path | not measured: no AVX-512 on this host | | | | |
//!
//! One Simd force evaluation at n = 2000 takes 8.6 ms there. For the AVX-512 path,
//! `../shared/deps.md` §4 gives 0.65 ns/pair on a Zen 4 host for a prototype of the same
//! algorithm (rsqrt14 + 2 Newton steps, masked). That is a figure for that prototype, not a
//! measurement of this code.
//!
//! # Accuracy
//! All kernels agree with `Scalar` to well under 1e-12 relative, per component, relative to
//! `|F_i|` (`tests/coulomb.rs`). The largest difference seen is 1.2e-14 (Lanes and AVX2,
//! random configurations up to n = 1000, both laws). It comes from reordering sums whose terms
//! partly cancel. The AVX2 weights differ from `Scalar`'s by an ulp or two (fused `R²`,
//! `r²·R` for `R·R·R`). The AVX-512 reciprocals after two Newton steps are within a few ulp
//! (error ≈ 2⁻⁵⁴ before rounding). The same tests cover that path on an AVX-512 machine.
//! **They have not run on one yet.**
//!
//! # Threads
//! [`Coulomb::forces_par`] splits the rows `i` into contiguous chunks (≥ 16 rows, about 4 per
//! thread) over the current rayon pool. Each row is computed by the same function as in
//! [`Coulomb::forces`], so the result is bit-identical to the serial one for the same kernel,
//! whatever the thread count (tested). Two threads on the two free cores of the host above
//! (AVX2 path, quiet machine, load ≈ 1): the speed-up is 0.85× at n = 30 (rayon's fork/join
//! costs more than the 3 µs of work), 1.4× at n = 60, 1.5× at 100, 1.85× at 150, 1.95× at 300
//! and 1.99× for n ≥ 2000. So it pays from n ≈ 50. A faster kernel (AVX-512) does less work
//! per row, so its crossover is at a larger n (not measured).
//! While another session keeps a core busy, Linux autogroup scheduling gives this process
//! about one core, and the parallel form gains nothing (measured 1.00×).
//!
//! # Allocation
//! The kernel has no scratch state. Everything lives in registers and on the stack.
//! [`Coulomb::forces`] does not allocate (tested). [`Coulomb::forces_par`] allocates nothing
//! itself; rayon's scheduling may.

use rayon::prelude::*;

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

/// Which Coulomb law (model.md §5 row 6): the scene's convention type, re-exported.
pub use super::params::CoulombLaw;

/// Which implementation of the row sum.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Kernel {
    /// Plain double loop; the oracle.
    Scalar,
    /// 8 accumulator lanes, auto-vectorised, portable.
    Lanes,
    /// Explicit SIMD chosen at run time (AVX-512F, else AVX2+FMA, else `Lanes`).
    Simd,
}

impl Kernel {
    /// The fastest kernel this CPU runs: `Simd` if AVX-512F or AVX2+FMA is present, else `Lanes`.
    pub fn best() -> Kernel {
        if SimdPath::detect().is_some() { Kernel::Simd } else { Kernel::Lanes }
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
}

impl SimdPath {
    /// Best path this CPU supports, if any.
    pub fn detect() -> Option<SimdPath> {
        [SimdPath::Avx512, SimdPath::Avx2].into_iter().find(|p| p.supported())
    }

    /// Whether this CPU (and target) can run the path.
    pub fn supported(self) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            match self {
                SimdPath::Avx512 => is_x86_feature_detected!("avx512f"),
                SimdPath::Avx2 => is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma"),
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
        }
    }
}

/// The row function actually used, after run-time resolution of [`Kernel::Simd`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Path {
    Scalar,
    Lanes,
    /// Only constructed after `SimdPath::supported()` returned true.
    Simd(SimdPath),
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

/// The Coulomb force kernel: a law and an implementation. Cheap to copy; owns no buffers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Coulomb {
    law: CoulombLaw,
    kernel: Kernel,
    path: Path,
}

impl Coulomb {
    /// Kernel for `law` using `kernel`. `Kernel::Simd` is resolved here, once, to the best
    /// [`SimdPath`] of this CPU, or to `Lanes` if there is none.
    pub fn new(law: CoulombLaw, kernel: Kernel) -> Self {
        let path = match kernel {
            Kernel::Scalar => Path::Scalar,
            Kernel::Lanes => Path::Lanes,
            Kernel::Simd => SimdPath::detect().map_or(Path::Lanes, Path::Simd),
        };
        Coulomb { law, kernel, path }
    }

    /// `Kernel::Simd` pinned to a given instruction set, e.g. to test or time the AVX2 path on
    /// an AVX-512 machine. Fails with [`Error::Invalid`] if this CPU cannot run it.
    pub fn with_simd_path(law: CoulombLaw, simd: SimdPath) -> Result<Self> {
        if !simd.supported() {
            return Err(Error::invalid("coulomb simd path", simd.name(), "not supported by this CPU"));
        }
        Ok(Coulomb { law, kernel: Kernel::Simd, path: Path::Simd(simd) })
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
            Path::Simd(p) => Some(p),
            _ => None,
        }
    }

    /// Overwrite `fx, fy, fz` with the bare Coulomb sum `F_i / (physical constant)` (module docs).
    ///
    /// All slices have length `n = x.len()`, except `a` (bead radii), which needs length `n` for
    /// [`CoulombLaw::Softened`] (each `a_i ≥ 0`) and is ignored (may be empty) for
    /// `InverseSquare`. A length mismatch or a negative radius is an [`Error::Invalid`], and the
    /// outputs are then left untouched. NaN in any input is not an error: it propagates to the
    /// forces it touches, in every kernel. Serial, allocation-free.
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
        self.rows(b, 0, fx, fy, fz);
        Ok(())
    }

    /// [`Coulomb::forces`] with the rows `i` split over the current rayon pool. Bit-identical to
    /// the serial result of the same kernel. Pays from n ≈ 50 on two free cores (module docs).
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
        }
    }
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
// Simd: x86_64 intrinsics
// ---------------------------------------------------------------------------------------------

#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::*;

    use super::{Beads, CoulombLaw, INV, SOFT_CONST, SOFT_SLICE, SimdPath, TINY_R2};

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
                (SimdPath::Avx2, CoulombLaw::InverseSquare) => row256_inv(b, i),
                (SimdPath::Avx2, CoulombLaw::Softened) => row256_soft(b, i),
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
    unsafe fn segment256<const M: u8>(b: Beads<'_>, lo: usize, hi: usize, ri: [__m256d; 4], acc: &mut [__m256d; 3]) {
        let mut j = lo;
        // SAFETY: full vectors cover [j, j+4) ⊂ [lo, hi); the tail mask covers [j, hi).
        unsafe {
            while j + 4 <= hi {
                pairs256::<M>(b, j, _mm256_set1_epi64x(-1), ri, acc);
                j += 4;
            }
            if j < hi {
                let k = _mm256_cmpgt_epi64(_mm256_set1_epi64x((hi - j) as i64), _mm256_setr_epi64x(0, 1, 2, 3));
                pairs256::<M>(b, j, k, ri, acc);
            }
        }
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
    unsafe fn row256_inv(b: Beads<'_>, i: usize) -> [f64; 3] {
        let (ri, mut acc) = splat256(b, i, 0.0);
        // SAFETY: [0, n) is in bounds; the self-term is masked by the R test.
        unsafe { segment256::<INV>(b, 0, b.x.len(), ri, &mut acc) };
        reduce256(acc)
    }

    #[target_feature(enable = "avx2,fma")]
    unsafe fn row256_soft(b: Beads<'_>, i: usize) -> [f64; 3] {
        let (ri, mut acc) = splat256(b, i, b.a[i]);
        // SAFETY: both segments lie in [0, n); `a` has length n for the softened law.
        unsafe {
            segment256::<SOFT_SLICE>(b, 0, i, ri, &mut acc);
            segment256::<SOFT_CONST>(b, i + 1, b.x.len(), ri, &mut acc);
        }
        reduce256(acc)
    }
}
