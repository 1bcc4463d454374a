//! The portable Coulomb kernels and the types every kernel shares: the skipped-pair
//! threshold, the row-softening modes, the borrowed bead state, the instruction-set choice,
//! the scalar oracle and the 8-lane auto-vectorised rows and triangle (parent module docs).

use super::CoulombLaw;

/// `R² < TINY_R2` ⇔ `R < 1e-30`: the pair is skipped (JETSPIN's test).
pub const TINY_R2: f64 = 1e-60;

/// Accumulator lanes of [`Kernel::Lanes`].
pub(crate) const LANES: usize = 8;

/// Row-softening modes of the vector kernels (const generic): no softening, radius per `j`
/// (the pair's upstream bead is `j < i`), or one radius for the whole segment (`j > i`, the
/// upstream bead is `i`).
pub(crate) const INV: u8 = 0;
pub(crate) const SOFT_SLICE: u8 = 1;
pub(crate) const SOFT_CONST: u8 = 2;



/// The instruction set behind [`super::Kernel::Simd`].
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
    /// (sqrt + div). [`super::Coulomb::new`] upgrades `Symmetric` with the 1/R² law from `Avx2` to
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
pub(crate) enum Path {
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
pub(crate) struct Beads<'a> {
    pub(crate) x: &'a [f64],
    pub(crate) y: &'a [f64],
    pub(crate) z: &'a [f64],
    pub(crate) q: &'a [f64],
    /// Length n for the softened law, unused (may be empty) otherwise.
    pub(crate) a: &'a [f64],
}



// ---------------------------------------------------------------------------------------------
// Scalar: the oracle
// ---------------------------------------------------------------------------------------------

pub(crate) fn row_scalar(b: Beads<'_>, i: usize, law: CoulombLaw) -> [f64; 3] {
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
pub(crate) fn weight<const M: u8>(r2: f64, qj: f64, aj: f64) -> f64 {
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
pub(crate) fn lanes_segment<const M: u8>(b: Beads<'_>, lo: usize, hi: usize, xi: f64, yi: f64, zi: f64, ai: f64, acc: &mut [[f64; LANES]; 3]) {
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
pub(crate) fn lanes_reduce(acc: &[[f64; LANES]; 3]) -> [f64; 3] {
    acc.map(|v| ((v[0] + v[4]) + (v[1] + v[5])) + ((v[2] + v[6]) + (v[3] + v[7])))
}

pub(crate) fn row_lanes_inv(b: Beads<'_>, i: usize) -> [f64; 3] {
    let mut acc = [[0.0; LANES]; 3];
    // The self-term j = i has R = 0 and is masked by the R test like any coincident pair.
    lanes_segment::<INV>(b, 0, b.x.len(), b.x[i], b.y[i], b.z[i], 0.0, &mut acc);
    lanes_reduce(&acc)
}

pub(crate) fn row_lanes_soft(b: Beads<'_>, i: usize) -> [f64; 3] {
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
pub(crate) fn weight_pair<const M: u8>(r2: f64, qq: f64, ai: f64) -> f64 {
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
pub(crate) fn sym_rows_lanes<const M: u8>(b: Beads<'_>, lo: usize, hi: usize, fx: &mut [f64], fy: &mut [f64], fz: &mut [f64]) {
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

