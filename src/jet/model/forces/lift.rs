//! Lift, `−ρ_a S_k L κ_k u_k² ĉ_k` (model.md §4.4 item 7, §5 row 9).

use super::super::super::params::LiftLength;
use super::super::{JetModel, V3};

/// Lift of the air on a curved jet.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lift {
    /// Air density `ρ_a` (kg m⁻³).
    pub density: f64,
    /// The length factor `L` (the segment's, or JETSPIN v1.20's unit length).
    pub length: LiftLength,
}

impl Lift {
    /// Adds bead `k`'s lift to `f`: `u` is its tangential air speed, `len` the segment
    /// lengths; the leading bead (`k = n`) has none.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn add(&self, f: &mut V3, kappa_c: &[V3], sarea: &[f64], len: &[f64], u: f64, k: usize, n: usize) {
        if k < n {
            let l = match self.length {
                LiftLength::Segment => len[k],
                // JETSPIN v1.20: l_k → 1 cm (see LiftLength::LengthUnit).
                LiftLength::LengthUnit => 0.01,
            };
            *f -= kappa_c[k] * (self.density * JetModel::mean_area(sarea, k) * l * u * u);
        }
    }
}
