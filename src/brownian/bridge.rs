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
    let b = h - a;
    let xi_p = (a * b / h).sqrt() * u[0];
    let h1_p = (a / 12.0).sqrt() * u[1];
    let h2_p = (b / 12.0).sqrt() * u[2];
    let l_p = 0.5 * h * xi_p + a * h1_p + b * h2_p;
    let delta = (h * hh - l_p) / (h * h * h / 12.0);
    let xi = xi_p + 0.5 * a * b * delta;
    let h1 = h1_p + a * a / 12.0 * delta;
    let h2 = h2_p + b * b / 12.0 * delta;
    let w1 = a / h * w + xi;
    Split {
        left: (w1, h1),
        right: (w - w1, h2),
    }
}

/// `ΔZ` from `(ΔW, H)` over a piece of length `h`: `ΔZ = h(ΔW/2 + H)`.
#[inline]
pub fn dz_of(h: f64, w: f64, hh: f64) -> f64 {
    h * (0.5 * w + hh)
}
