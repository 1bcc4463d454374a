//! The explicit-SIMD Coulomb kernels for x86_64: AVX-512F (`*512`, 8 lanes, `rsqrt14` +
//! Newton) and AVX2 + FMA (`*256`, 4 lanes, `sqrt` + `div` or the f32 `rsqrt` seed), full
//! rows and the symmetric triangle, behind the two dispatchers [`row`] and [`sym_rows`] that
//! the front end ([`super::Coulomb`]) calls after checking the CPU. The maths and the
//! measurements are in the parent module's docs.

use std::arch::x86_64::*;

use super::lanes::{Beads, INV, SOFT_CONST, SOFT_SLICE, SimdPath, TINY_R2};
use crate::jet::params::CoulombLaw;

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
