//! The viscoelastic force `−A_k σ_k t_k + A_{k+1} σ_{k+1} t_{k+1}` and the stress rates
//! (model.md §4.4 item 4, §4.6; the laws are in the module docs of `super::super`).

use super::super::super::scene::StressModel;
use super::super::{JetModel, V3};

/// The viscoelastic term: the stress law and its constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Viscoelastic {
    /// Maxwell or Kelvin–Voigt.
    pub law: StressModel,
    /// `G` (Pa).
    pub elastic_modulus: f64,
    /// `μ` (Pa s).
    pub viscosity: f64,
    /// `τ = μ/G` (s).
    pub tau: f64,
}

impl Viscoelastic {
    /// Adds bead `k`'s viscoelastic force to `f`: its own segment pulls upstream, the next
    /// one (none for the leading bead `k = n`) downstream. `sig(k)` is the stress the force
    /// transmits (clipped at 0 under tension-only).
    #[inline(always)]
    pub fn add(&self, f: &mut V3, tan: &[V3], area: &[f64], sig: impl Fn(usize) -> f64, k: usize, n: usize) {
        *f -= tan[k] * (area[k] * sig(k));
        if k < n {
            *f += tan[k + 1] * (area[k + 1] * sig(k + 1));
        }
    }

    /// The stress rates of the non-frozen segments into `out[6n..7n]`, after every
    /// acceleration of this evaluation is in `out[3n..6n]` (Kelvin–Voigt reads `a_k` and its
    /// upstream `a_{k−1}`; frozen beads have `a = 0` there, the nozzle its prescribed `a0`).
    /// `ldot`, `ilen`, `tan`, `len` are the segments' `l̇`, `1/l`, tangents and lengths.
    #[allow(clippy::too_many_arguments)]
    pub(in super::super) fn stress_rates(
        &self,
        out: &mut [f64],
        x: &[f64],
        frozen: &[bool],
        ldot: &[f64],
        ilen: &[f64],
        tan: &[V3],
        len: &[f64],
        a0: V3,
    ) {
        let n = frozen.len();
        let itau = 1.0 / self.tau;
        for k in 1..=n {
            if frozen[k - 1] {
                continue;
            }
            let elastic = self.elastic_modulus * ldot[k] * ilen[k];
            out[6 * n + k - 1] = match self.law {
                StressModel::Maxwell => elastic - x[6 * n + k - 1] * itau,
                StressModel::KelvinVoigt => {
                    let acc = |j: usize| {
                        let o = 3 * n + 3 * (j - 1);
                        V3::new(out[o], out[o + 1], out[o + 2])
                    };
                    let up = if k == 1 { a0 } else { acc(k - 1) };
                    // + sign: JETSPIN's code, not the manual's eq. 2.28 (model.md §4.6).
                    elastic + self.viscosity * (acc(k) - up).dot(&tan[k]) / len[k]
                }
            };
        }
    }
}

impl JetModel {
    /// `l̇_k = (v_k − v_{k−1})·t_k` of segments `1..=n` into `ldot` (the stress rates read it).
    pub(in super::super) fn segment_rates(&self, xv: &[f64], v0: V3, tan: &[V3], ldot: &mut [f64]) {
        let n = self.n();
        let vel = |k: usize| Self::r(xv, k);
        for k in 1..=n {
            let vp = if k == 1 { v0 } else { vel(k - 1) };
            ldot[k] = (vel(k) - vp).dot(&tan[k]);
        }
    }
}
