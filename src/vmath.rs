//! Batch natural logarithm and exponential over slices, with the same bits on every CPU.
//!
//! The jet's air drag needs `l^0.905 |u|^p = exp(0.905 ln l + p ln|u|)` per bead and drift
//! evaluation; through the C library's scalar `log` and `exp` that was about a quarter of a
//! multiple-time-stepping run (perf, `benches/README.md`). These routines evaluate a whole
//! slice at once so that the compiler can use the CPU's vector units (4 lanes with AVX2).
//!
//! **Reproducibility.** Each element in the domains below is computed by one fixed sequence of
//! IEEE-754 additions, multiplications, one division and bit operations — no fused
//! multiply–add, no table, no call — so the result does not depend on the vector width the
//! loop was compiled for or on the CPU: the AVX2 loop and the portable loop give identical
//! bits (tested). The results are *not* bit-equal to the C library's (within 0.5–1 ulp):
//! they are within 2 ulp of `f64::ln` / `f64::exp` (tested over every binade), far under
//! anything the model resolves, but a chaotic trajectory amplifies the difference.
//!
//! **ln(x)** for positive normal `x`: `x = 2^e m` with `m ∈ [√2/2, √2)` (by adding
//! `1 − √2/2`'s bit pattern offset, a shift and a mask), `f = m − 1` (exact), `s = f/(2 + f)`,
//! and `ln m = 2 atanh s = 2s (1 + s²/3 + s⁴/5 + … + s²⁰/21)`: `|s| ≤ 0.1716`, so the first
//! omitted term is below 1e-18 relative. `ln x = e·ln2_hi + (ln m + e·ln2_lo)` with `ln2_hi`
//! carrying 25 significant bits (its product with `e` is exact).
//!
//! **exp(a)** for `|a| ≤ 700`: `n = round(a / ln2)` (by adding and subtracting 1.5·2⁵²),
//! `r = (a − n ln2_hi) − n ln2_lo` (`|r| ≤ 0.35`; the first product is exact, the difference
//! exact by Sterbenz), `exp r = 1 + (r + r² q(r))` with `q` the Taylor polynomial to `r¹¹/13!`
//! (first omitted term < 5e-18), times `2^n` built from its bits (a normal number for
//! `|n| ≤ 1010`).
//!
//! Polynomials are evaluated by Estrin's scheme and 16 elements at a time (four AVX2
//! vectors): the dependency chains, not the operation count, bound a one-vector loop on
//! Zen 1, which was slower than the C library. Any block holding an input outside those
//! domains (ln: zero, subnormal, negative, infinite, NaN; exp: `|a| > 700` or NaN) computes
//! those lanes with `f64::ln` / `f64::exp`, in every loop alike, so special values are the C
//! library's and the bits still do not depend on the vector width.
//!
//! Measured (`cargo bench --bench vmath`, 160 elements, Zen 1): ln 5.0 ns per element
//! against the C library's 6.2, exp 4.1 against 6.5; in the jet's drift the gain is larger
//! (the calls were ≈ 23 % of a multiple-time-stepping run, the slices ≈ 10 % less run time:
//! `benches/README.md`).

use std::f64::consts::LN_2;

/// `ln 2` rounded to 25 significant bits (the low 28 bits of its f64 cleared): `n · LN2_HI` is
/// exact for every `|n| < 2²⁸`.
const LN2_HI: f64 = f64::from_bits(LN_2.to_bits() & !((1u64 << 28) - 1));
/// `ln 2 − LN2_HI`, rounded from a 60-digit `ln 2` (Python `decimal`).
const LN2_LO: f64 = 2.7897668087737545e-8;
/// 1.5 · 2⁵²: adding it to `|y| < 2⁵¹` rounds `y` to the nearest integer (ties to even), which
/// then sits in the low bits of the sum.
const SHIFT: f64 = 6755399441055744.0;
const SHIFT_BITS: i64 = SHIFT.to_bits() as i64;
/// The bits of √2/2 (rounded), where the logarithm's mantissa range starts.
const SQRT1_2_BITS: u64 = std::f64::consts::FRAC_1_SQRT_2.to_bits();

/// Round to the nearest integer (ties to even) for `|y| < 2⁵¹`: the integer and its f64.
#[inline(always)]
fn round_int(y: f64) -> (i64, f64) {
    let t = y + SHIFT;
    (t.to_bits() as i64 - SHIFT_BITS, t - SHIFT)
}

/// Elements per block: four AVX2 vectors, so that four independent dependency chains (each
/// ≈ 100 cycles from input to result on Zen 1) overlap in the out-of-order window. One
/// vector at a time was slower than the C library's scalar calls (latency-bound).
const B: usize = 16;

/// `c[0] + c[1] z + … + c[7] z⁷` by Estrin's scheme (three levels instead of seven Horner
/// steps: the chains are latency-bound). The same expression in every loop, so the same bits.
#[inline(always)]
fn estrin8(z: f64, c: &[f64; 8]) -> f64 {
    let z2 = z * z;
    let z4 = z2 * z2;
    let q0 = c[0] + c[1] * z;
    let q1 = c[2] + c[3] * z;
    let q2 = c[4] + c[5] * z;
    let q3 = c[6] + c[7] * z;
    (q0 + q1 * z2) + (q2 + q3 * z2) * z4
}

/// `(atanh(s)/s − 1)/s² = 1/3 + z/5 + … + z⁹/21`, `z = s² ≤ 0.0295`: the first omitted
/// term, `z¹⁰/23`, is < 2e-17 of the sum's 1/3, and the sum enters `ln m` weighted by
/// `z/3 ≤ 1 %`. (Eight terms leave 9e-14 of the sum: 7 ulp of `ln m` near `m = √2`.)
const LN_C: [f64; 8] = [1.0 / 3.0, 1.0 / 5.0, 1.0 / 7.0, 1.0 / 9.0, 1.0 / 11.0, 1.0 / 13.0, 1.0 / 15.0, 1.0 / 17.0];
const LN_C_HI: [f64; 2] = [1.0 / 19.0, 1.0 / 21.0];

/// `(exp(r) − 1 − r)/r² = 1/2! + r/3! + … + r¹¹/13!` in two halves of 8 and 4 terms.
const EXP_C: [f64; 12] = [
    1.0 / 2.0,
    1.0 / 6.0,
    1.0 / 24.0,
    1.0 / 120.0,
    1.0 / 720.0,
    1.0 / 5040.0,
    1.0 / 40320.0,
    1.0 / 362880.0,
    1.0 / 3628800.0,
    1.0 / 39916800.0,
    1.0 / 479001600.0,
    1.0 / 6227020800.0,
];

/// `x` is a positive normal number (the vector path's domain; everything else goes to
/// the C library, lane by lane). As signed integers, exactly the bit patterns of
/// `[f64::MIN_POSITIVE, ∞)` lie in `[MIN_POSITIVE_BITS, INFINITY_BITS)`; the block tests
/// the minimum and maximum of its patterns, a reduction that vectorises (a per-lane `bool`
/// did not).
#[inline(always)]
fn ln_plain(x: f64) -> bool {
    (f64::MIN_POSITIVE..f64::INFINITY).contains(&x)
}
const MIN_POSITIVE_BITS: i64 = f64::MIN_POSITIVE.to_bits() as i64;
const INFINITY_BITS: i64 = f64::INFINITY.to_bits() as i64;

/// ln of one block (module docs).
#[inline(always)]
fn ln_block(x: &mut [f64; B]) {
    let mut y = [0.0; B];
    let (mut lo, mut hi) = (i64::MAX, i64::MIN);
    for i in 0..B {
        let b = x[i].to_bits() as i64;
        lo = lo.min(b);
        hi = hi.max(b);
        // x = 2^e m with m ∈ [√2/2, √2): offsetting the bits by 1 − √2/2's pattern moves the
        // binade boundary to √2/2, so e and m come out by shifts and masks, no compare.
        let u = x[i].to_bits().wrapping_add(0x3ff0_0000_0000_0000 - SQRT1_2_BITS);
        let m = f64::from_bits((u & 0x000f_ffff_ffff_ffff) + SQRT1_2_BITS);
        // e as f64 by the bit trick of round_int (no i64 → f64 vector conversion before
        // AVX-512): SHIFT's pattern plus the biased exponent, minus SHIFT and the bias.
        let ef = f64::from_bits((SHIFT_BITS as u64) + (u >> 52)) - (SHIFT + 1023.0);
        let f = m - 1.0;
        let s = f / (2.0 + f);
        let z = s * s;
        let two_s = s + s;
        let z4 = (z * z) * (z * z);
        let p = estrin8(z, &LN_C) + (LN_C_HI[0] + LN_C_HI[1] * z) * (z4 * z4);
        let lnm = two_s + two_s * (z * p);
        y[i] = ef * LN2_HI + (lnm + ef * LN2_LO);
    }
    if lo < MIN_POSITIVE_BITS || hi >= INFINITY_BITS {
        // Zero, subnormal, infinite, negative or NaN somewhere in the block: those lanes
        // take `f64::ln` (the same in every loop, so the bits still do not depend on it).
        for i in 0..B {
            if !ln_plain(x[i]) {
                y[i] = x[i].ln();
            }
        }
    }
    *x = y;
}

/// `|a|` is at most 700 (NaN is not): the vector path's domain, where `2^n` is one normal
/// power of two and the result is normal. The block tests the largest bit pattern of `|a|`
/// (NaN's lie above 700's).
#[inline(always)]
fn exp_plain(a: f64) -> bool {
    a.abs() <= 700.0
}
const ABS_MASK: u64 = !(1u64 << 63);
const EXP_LIMIT_BITS: i64 = 700f64.to_bits() as i64;

/// exp of one block (module docs).
#[inline(always)]
fn exp_block(a: &mut [f64; B]) {
    let mut y = [0.0; B];
    let mut hi = 0i64;
    for i in 0..B {
        let ai = a[i];
        hi = hi.max((ai.to_bits() & ABS_MASK) as i64);
        let (n, nf) = round_int(ai * std::f64::consts::LOG2_E);
        let r = (ai - nf * LN2_HI) - nf * LN2_LO;
        let r2 = r * r;
        let r4 = r2 * r2;
        let lo: &[f64; 8] = EXP_C[..8].try_into().unwrap();
        let hi = (EXP_C[8] + EXP_C[9] * r) + (EXP_C[10] + EXP_C[11] * r) * r2;
        let q = estrin8(r, lo) + hi * (r4 * r4);
        // 1 + (r + r²q): the leading 1 is added last, in one rounding.
        let p = 1.0 + (r + r2 * q);
        y[i] = p * f64::from_bits((n.wrapping_add(1023) as u64) << 52);
    }
    if hi > EXP_LIMIT_BITS {
        for i in 0..B {
            if !exp_plain(a[i]) {
                y[i] = a[i].exp();
            }
        }
    }
    *a = y;
}

/// Apply `$block` to `$x` in blocks of [`B`]; the tail is padded with `$pad` (a value the
/// vector path takes) and only its live part is written back. A macro, not a function taking
/// the block as a closure: the block must inline into each `target_feature` function.
macro_rules! by_blocks {
    ($x:expr, $pad:expr, $block:ident) => {{
        let mut chunks = $x.chunks_exact_mut(B);
        for c in &mut chunks {
            $block(c.try_into().unwrap());
        }
        let tail = chunks.into_remainder();
        if !tail.is_empty() {
            let mut t = [$pad; B];
            t[..tail.len()].copy_from_slice(tail);
            $block(&mut t);
            let k = tail.len();
            tail.copy_from_slice(&t[..k]);
        }
    }};
}

/// Replace every element `x` by `ln x` (module docs: method, special values, accuracy).
pub fn ln_in_place(x: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        unsafe { ln_avx2(x) };
        return;
    }
    ln_portable(x);
}

/// Replace every element `a` by `exp a` (module docs: method, special values, accuracy).
pub fn exp_in_place(a: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        unsafe { exp_avx2(a) };
        return;
    }
    exp_portable(a);
}

/// The baseline-target loop of [`ln_in_place`] (public for the test of equal bits).
pub fn ln_portable(x: &mut [f64]) {
    by_blocks!(x, 1.0, ln_block);
}

/// The baseline-target loop of [`exp_in_place`] (public for the test of equal bits).
pub fn exp_portable(a: &mut [f64]) {
    by_blocks!(a, 0.0, exp_block);
}

/// The same loops compiled for AVX2. Not `fma`: Rust never contracts `a * b + c`, and
/// leaving the feature off keeps the instruction selection visibly the same operations.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn ln_avx2(x: &mut [f64]) {
    by_blocks!(x, 1.0, ln_block);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn exp_avx2(a: &mut [f64]) {
    by_blocks!(a, 0.0, exp_block);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distance in units in the last place between two finite f64 of the same sign.
    fn ulps(a: f64, b: f64) -> u64 {
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
    }

    /// A deterministic spread of inputs: SplitMix64 bits mapped to the range asked for.
    fn inputs(n: usize, seed: u64, map: impl Fn(f64) -> f64) -> Vec<f64> {
        let mut s = seed;
        (0..n)
            .map(|_| {
                s = s.wrapping_add(0x9e37_79b9_7f4a_7c15);
                let mut z = s;
                z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
                z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
                z ^= z >> 31;
                map((z >> 11) as f64 / (1u64 << 53) as f64)
            })
            .collect()
    }

    #[test]
    fn ln_is_within_two_ulp_of_std_over_every_binade() {
        // Exponents −1074 … 1023 (subnormals included) and mantissas uniform: 2^-1074·2^(2098 u).
        let mut x = inputs(200_000, 1, |u| (u * 2098.0 - 1074.0).exp2());
        // Where the reduction switches (m near √2, √2/2) and where ln x ≈ 0 cancels.
        for k in -3..=3 {
            for base in [std::f64::consts::SQRT_2, std::f64::consts::FRAC_1_SQRT_2, 1.0, 2.0] {
                x.push(f64::from_bits(base.to_bits().wrapping_add_signed(k)));
            }
        }
        let want: Vec<f64> = x.iter().map(|v| v.ln()).collect();
        ln_in_place(&mut x);
        let worst = x.iter().zip(&want).map(|(&g, &w)| if w == 0.0 { (g != 0.0) as u64 * u64::MAX } else { ulps(g, w) }).max().unwrap();
        // 2 ulp: the method's bound (module docs) is ≈ 1.5 ulp from s = f/(2+f) and the final
        // sum; a Taylor truncation or constant error would show as thousands.
        assert!(worst <= 2, "worst {worst} ulp");
    }

    #[test]
    fn exp_is_within_two_ulp_of_std_over_its_whole_range() {
        let mut a = inputs(200_000, 2, |u| u * 1500.0 - 750.0);
        a.extend(inputs(50_000, 3, |u| u * 40.0 - 20.0)); // the drag's arguments
        a.extend([0.0, -0.0, 1e-300, -1e-300, 709.78, -708.39, -745.0, -744.4]);
        let want: Vec<f64> = a.iter().map(|v| v.exp()).collect();
        exp_in_place(&mut a);
        let mut worst = 0;
        for (&g, &w) in a.iter().zip(&want) {
            if w.is_infinite() || w == 0.0 {
                assert_eq!(g, w);
            } else if w < f64::MIN_POSITIVE {
                // Subnormal results have fewer bits: count ulps of the smallest normal.
                assert!((g - w).abs() <= 2.0 * f64::from_bits(1), "{g:e} vs {w:e}");
            } else {
                worst = worst.max(ulps(g, w));
            }
        }
        // 2 ulp: the reduction is exact up to 0.5 ulp of r and the Horner sum adds ≈ 1 ulp.
        assert!(worst <= 2, "worst {worst} ulp");
    }

    #[test]
    fn special_values() {
        let mut x = [0.0, -0.0, f64::INFINITY, -1.0, f64::NAN, f64::NEG_INFINITY, f64::from_bits(1), 1.0];
        ln_in_place(&mut x);
        assert_eq!(x[0], f64::NEG_INFINITY);
        assert_eq!(x[1], f64::NEG_INFINITY);
        assert_eq!(x[2], f64::INFINITY);
        assert!(x[3].is_nan() && x[4].is_nan() && x[5].is_nan());
        assert!(ulps(x[6], f64::from_bits(1).ln()) <= 2);
        assert_eq!(x[7], 0.0);
        let mut a = [f64::NEG_INFINITY, f64::INFINITY, f64::NAN, 0.0, 1e6, -1e6, 1.0];
        exp_in_place(&mut a);
        assert_eq!(a[..2], [0.0, f64::INFINITY]);
        assert!(a[2].is_nan());
        assert_eq!(a[3..6], [1.0, f64::INFINITY, 0.0]);
        assert!(ulps(a[6], std::f64::consts::E) <= 1);
    }

    #[test]
    fn vector_and_portable_loops_give_the_same_bits() {
        // Lengths that leave every remainder of a 4-lane (and 8-lane unrolled) loop.
        for n in [1, 3, 4, 7, 8, 13, 31, 1000] {
            let x = inputs(n, 10 + n as u64, |u| (u * 80.0 - 40.0).exp2());
            let (mut a, mut b) = (x.clone(), x.clone());
            ln_in_place(&mut a);
            ln_portable(&mut b);
            assert!(a.iter().zip(&b).all(|(p, q)| p.to_bits() == q.to_bits()), "ln, n = {n}");
            let y = inputs(n, 20 + n as u64, |u| u * 60.0 - 30.0);
            let (mut a, mut b) = (y.clone(), y.clone());
            exp_in_place(&mut a);
            exp_portable(&mut b);
            assert!(a.iter().zip(&b).all(|(p, q)| p.to_bits() == q.to_bits()), "exp, n = {n}");
        }
    }
}
