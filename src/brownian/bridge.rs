//! Exact joint bridges of `(W, Z)` (methods.md §1.1), in `(ΔW, H)` form.
//!
//! Given an interval of length `h` with known `(ΔW, H)` and a split at `a` (`b = h − a`),
//! the pieces `(ΔW₁, H₁)`, `(ΔW₂, H₂)` are sampled from their exact conditional law, so that
//! Chen's relation `hH = aH₁ + bH₂ + ½(bΔW₁ − aΔW₂)` holds to round-off and the pieces are
//! the increments and time integrals of one path.

/// Pieces of a split interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Split {
    /// `(ΔW₁, H₁)` on the left piece `[0, a]`.
    pub left: (f64, f64),
    /// `(ΔW₂, H₂)` on the right piece `[a, h]`.
    pub right: (f64, f64),
}

/// Midpoint bridge (Foster's Thm 6.1.4/6.1.6; methods.md §1.1, midpoint case):
/// `ΔW₁ = ½ΔW + (3/2)H + z`, `H₁ = ¼H − z/2 + n/2`, `H₂ = ¼H − z/2 − n/2`,
/// `z ~ N(0, h/16)`, `n ~ N(0, h/12)`; `z0`, `n0` are the standard normals behind `z`, `n`.
#[inline]
pub fn midpoint(h: f64, w: f64, hh: f64, z0: f64, n0: f64) -> Split {
    midpoint_scaled(w, hh, (h / 16.0).sqrt() * z0, (h / 12.0).sqrt() * n0)
}

/// [`midpoint`] with the normals already scaled: `z ~ N(0, h/16)`, `n ~ N(0, h/12)`.
#[inline]
pub fn midpoint_scaled(w: f64, hh: f64, z: f64, n: f64) -> Split {
    let w1 = 0.5 * w + 1.5 * hh + z;
    Split {
        left: (w1, 0.25 * hh - 0.5 * z + 0.5 * n),
        right: (w - w1, 0.25 * hh - 0.5 * z - 0.5 * n),
    }
}

/// General-fraction bridge at `a ∈ (0, h)` by conditioning by kriging (methods.md §1.1):
/// draw independent `ξ' ~ N(0, ab/h)`, `H₁' ~ N(0, a/12)`, `H₂' ~ N(0, b/12)`, set
/// `L' = (h/2)ξ' + aH₁' + bH₂'`, `δ = (hH − L')/(h³/12)`, and correct
/// `ξ = ξ' + (ab/2)δ`, `H₁ = H₁' + (a²/12)δ`, `H₂ = H₂' + (b²/12)δ`; then
/// `ΔW₁ = (a/h)ΔW + ξ`. `u` are three standard normals.
pub fn split_at(h: f64, a: f64, w: f64, hh: f64, u: [f64; 3]) -> Split {
    SplitCoef::new(h, a).split(w, hh, u)
}

/// The coefficients of [`split_at`] for one `(h, a)`, which depend on the interval only: a path
/// that splits every Wiener component at one time computes them once (the square roots and
/// products are the same floats [`split_at`] computes, so the pieces are bit-identical).
#[derive(Debug, Clone, Copy)]
pub struct SplitCoef {
    h: f64,
    a: f64,
    b: f64,
    sd_xi: f64,
    sd_h1: f64,
    sd_h2: f64,
    half_h: f64,
    den: f64,
    c_xi: f64,
    c_h1: f64,
    c_h2: f64,
    a_over_h: f64,
}

impl SplitCoef {
    /// Coefficients of the split of an interval of length `h` at `a ∈ (0, h)`.
    #[inline]
    pub fn new(h: f64, a: f64) -> Self {
        let b = h - a;
        SplitCoef {
            h,
            a,
            b,
            sd_xi: (a * b / h).sqrt(),
            sd_h1: (a / 12.0).sqrt(),
            sd_h2: (b / 12.0).sqrt(),
            half_h: 0.5 * h,
            den: h * h * h / 12.0,
            c_xi: 0.5 * a * b,
            c_h1: a * a / 12.0,
            c_h2: b * b / 12.0,
            a_over_h: a / h,
        }
    }

    /// The split's offsets `(a, b = h − a)` from the two ends.
    #[inline]
    pub fn offsets(&self) -> (f64, f64) {
        (self.a, self.b)
    }

    /// The split of `(ΔW, H) = (w, hh)` with the three standard normals `u` ([`split_at`]).
    #[inline]
    pub fn split(&self, w: f64, hh: f64, u: [f64; 3]) -> Split {
        let xi_p = self.sd_xi * u[0];
        let h1_p = self.sd_h1 * u[1];
        let h2_p = self.sd_h2 * u[2];
        let l_p = self.half_h * xi_p + self.a * h1_p + self.b * h2_p;
        let delta = (self.h * hh - l_p) / self.den;
        let xi = xi_p + self.c_xi * delta;
        let h1 = h1_p + self.c_h1 * delta;
        let h2 = h2_p + self.c_h2 * delta;
        let w1 = self.a_over_h * w + xi;
        Split {
            left: (w1, h1),
            right: (w - w1, h2),
        }
    }
}

/// `ΔZ` from `(ΔW, H)` over a piece of length `h`: `ΔZ = h(ΔW/2 + H)`.
#[inline]
pub fn dz_of(h: f64, w: f64, hh: f64) -> f64 {
    h * (0.5 * w + hh)
}
