//! The Coulomb force: the direct (or Barnes–Hut, or multiple-time-stepping) sum over the
//! non-frozen beads, the nozzle point with charge `q*` and the pending bead with its ramped
//! charge (model.md §4.4 item 3; the kernels are in `jet::coulomb`).

use super::super::super::coulomb::SYM_SPLIT_MIN;
use super::super::super::mts::{MtsState, Points, Stage};
use super::super::super::params::COULOMB_K;
use super::super::{JetModel, Scratch, V3};

/// The Coulomb term (its kernel and far-field choice are the model's `coulomb`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoulombTerm;

impl CoulombTerm {
    /// Adds bead `k`'s Coulomb force, `k_e` times the kernel's sum `(cfx, cfy, cfz)[k−1]`.
    #[inline(always)]
    pub fn add(&self, f: &mut V3, cfx: &[f64], cfy: &[f64], cfz: &[f64], k: usize) {
        *f += V3::new(cfx[k - 1], cfy[k - 1], cfz[k - 1]) * COULOMB_K;
    }
}

impl JetModel {
    /// The Coulomb sums of beads `1..=n` into `s.fx/fy/fz[0..n]` (without `k_e`): points in
    /// upstream-first order (nozzle at `r0`, the pending bead at `pending_r`, beads 1..N), so
    /// that the minimum index is a pair's upstream member. `geometry` says whether the
    /// geometry pass ran (the softened law reads the radii it computes). With `mts` the sums
    /// are multiple time stepping's for that stage.
    pub(in super::super) fn coulomb_pass(
        &self,
        t: f64,
        x: &[f64],
        r0: V3,
        pending_r: Option<V3>,
        geometry: bool,
        s: &mut Scratch,
        mts: Option<(&mut MtsState, Stage)>,
    ) {
        let n = self.n();
        let (m, d) = (&self.material, &self.derived);
        let np = n + 1 + self.pending.is_some() as usize;
        s.grow_coulomb(np);
        let put = |i: usize, p: V3, q: f64, a: f64, s: &mut Scratch| {
            s.cx[i] = p.x;
            s.cy[i] = p.y;
            s.cz[i] = p.z;
            s.cq[i] = q;
            s.ca[i] = a;
        };
        put(0, r0, d.charge, m.nozzle_radius, s);
        let off = if let Some(pr) = pending_r {
            let dist = if n > 0 { (Self::r(x, 1) - r0).norm() } else { 0.0 };
            put(1, pr, d.charge * self.charge_ramp(dist), m.nozzle_radius, s);
            2
        } else {
            1
        };
        for k in 1..=n {
            let q = if self.beads.frozen[k - 1] { 0.0 } else { self.beads.charge[k - 1] };
            // JETSPIN uses a0 for the newest bead (and the one next to a pending bead).
            // (Without the geometry pass the law is 1/R², which reads no radius.)
            // √(A/π) = √A / √π.
            let a = if k == 1 || !geometry { m.nozzle_radius } else { s.sarea[k] * (0.5 * std::f64::consts::FRAC_2_SQRT_PI) };
            put(off + k - 1, Self::r(x, k), q, a, s);
        }
        let (cx, cy, cz, cq, ca) = (&s.cx[..np], &s.cy[..np], &s.cz[..np], &s.cq[..np], &s.ca[..np]);
        let (fx, fy, fz) = (&mut s.fx[..np], &mut s.fy[..np], &mut s.fz[..np]);
        // Threads from the symmetric kernel's SYM_SPLIT_MIN points on (coulomb.rs,
        // "Threads"); bit-identical to the serial sum either way.
        let par = np >= SYM_SPLIT_MIN;
        let res = match mts {
            Some((st, stage)) => st.forces(stage, t, Points { x: cx, y: cy, z: cz, q: cq, a: ca }, [fx, fy, fz], &self.coulomb, par),
            None if par => self.coulomb.forces_par(cx, cy, cz, cq, ca, fx, fy, fz),
            None => self.coulomb.forces(cx, cy, cz, cq, ca, fx, fy, fz),
        };
        if res.is_err() {
            // Only a negative radius (an impossible geometry) is refused: poison the forces
            // so the solve loop's finiteness check stops the run, naming the bead.
            fx.fill(f64::NAN);
        }
        // Shift so that s.f*[k] is bead k's force.
        for k in 1..=n {
            s.fx[k - 1] = s.fx[off + k - 1];
            s.fy[k - 1] = s.fy[off + k - 1];
            s.fz[k - 1] = s.fz[off + k - 1];
        }
    }
}
