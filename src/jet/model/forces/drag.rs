//! Air drag along the tangent, `−c_D l^0.905 |u|^p (sign) t_k` (model.md §4.4 item 6).

use super::super::super::params::DragLaw;
use super::super::V3;

/// Air drag with coefficient `c_D` and its law (even, as JETSPIN, or odd).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drag {
    /// `c_D` (SI).
    pub coefficient: f64,
    /// Even (`|u|^1.19`, JETSPIN) or odd (`|u|^0.19 u`).
    pub law: DragLaw,
}

impl Drag {
    /// The exponent `p` of `|u|`.
    pub fn exponent(&self) -> f64 {
        match self.law {
            DragLaw::EvenLegacy => 1.19,
            DragLaw::Odd => 0.19,
        }
    }

    /// `l^0.905 |u|^p` for every segment at once, into `dmag`, from the tangential air speeds
    /// `du` and the segment lengths' logarithms `lnlen`: as `exp(0.905 ln l + p ln|u|)` with
    /// `vmath`'s slice ln/exp, 4 lanes wide (the scalar C-library calls were ≈ 23 % of a
    /// multiple-time-stepping run; benches/README.md). `u = 0` gives `ln 0 = −∞` and
    /// `exp(−∞) = 0`, as `powf(0, p)` does; `l > 0` for a live segment.
    pub fn magnitudes(&self, dmag: &mut [f64], du: &[f64], lnlen: &[f64]) {
        let p = self.exponent();
        for (m, u) in dmag.iter_mut().zip(du) {
            *m = u.abs();
        }
        crate::vmath::ln_in_place(dmag);
        for (m, ll) in dmag.iter_mut().zip(lnlen) {
            *m = 0.905 * ll + p * *m;
        }
        crate::vmath::exp_in_place(dmag);
    }

    /// Adds the drag on a bead with tangent `tan`, `l^0.905 |u|^p = dmag` and tangential air
    /// speed `u` to `f`.
    #[inline(always)]
    pub fn add(&self, f: &mut V3, tan: V3, dmag: f64, u: f64) {
        let mag = match self.law {
            DragLaw::EvenLegacy => self.coefficient * dmag,
            DragLaw::Odd => self.coefficient * dmag * u,
        };
        *f -= tan * mag;
    }
}
