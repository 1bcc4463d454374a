//! The collector's field, `q_k (V₀/h) x̂` (model.md §4.4 item 2).

use super::super::V3;

/// The uniform field `E₀ = V₀/h` along +x.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Field {
    /// `E₀ = V₀/h` (V m⁻¹).
    pub e0: f64,
}

impl Field {
    /// Adds `q E₀ x̂` to `f` for a bead of charge `charge`.
    #[inline(always)]
    pub fn add(&self, f: &mut V3, charge: f64) {
        f.x += charge * self.e0;
    }
}
