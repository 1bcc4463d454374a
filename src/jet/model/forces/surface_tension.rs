//! Surface tension, `α κ_k S_k ĉ_k` (model.md §4.4 item 5).

use super::super::{JetModel, V3};

/// Surface tension with coefficient `α`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceTension {
    /// `α` (N m⁻¹).
    pub alpha: f64,
}

impl SurfaceTension {
    /// Adds bead `k`'s surface-tension force to `f`: `κ_k ĉ_k` is `kappa_c[k]`, `S_k` the
    /// mean cross-section from the root areas `sarea`; the leading bead (`k = n`) has none.
    #[inline(always)]
    pub fn add(&self, f: &mut V3, kappa_c: &[V3], sarea: &[f64], k: usize, n: usize) {
        if k < n {
            *f += kappa_c[k] * (self.alpha * JetModel::mean_area(sarea, k));
        }
    }
}
