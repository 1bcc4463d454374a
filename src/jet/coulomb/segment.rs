//! The direct near field of the Barnes–Hut tree's leaves ([`super::super::farfield`]): one
//! segment of the inverse-square sum, on the AVX2 vectors where the CPU has them.

use super::lanes::{Beads, INV, LANES, lanes_reduce, lanes_segment};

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
        return unsafe { super::x86::segment_inv256(b, lo, hi, r) };
    }
    let _ = avx2;
    let mut acc = [[0.0; LANES]; 3];
    lanes_segment::<INV>(b, lo, hi, r[0], r[1], r[2], 0.0, &mut acc);
    lanes_reduce(&acc)
}
