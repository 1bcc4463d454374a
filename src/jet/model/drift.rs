//! The drift's two passes (methods.md §0.2): [`JetModel::position_part`] — the geometry pass,
//! the curvature vectors, the Coulomb sum and the velocity-independent forces — and
//! [`JetModel::velocity_part`] — `l̇`, drag and lift, the velocity, position and stress rows —
//! and the entry points built from them (`drift_with`, `drift_mts`, `drift_pair`).

use super::*;

impl JetModel {
    /// The drift with only the force terms in `mask` in the velocity rows (a term the scene
    /// does not have stays absent). The position rows (`ṙ = v`) and the stress rows are
    /// always the full drift's: the geometry and the stress rates do not depend on the mask.
    /// (Under Kelvin–Voigt the stress rate reads the accelerations of this evaluation, so it
    /// is only meaningful with [`TermMask::ALL`]; the splitting schemes refuse that law.)
    /// `drift` is `drift_with(.., TermMask::ALL)`; the splittings use the parts, so that no
    /// force formula exists twice. Allocation-free like the drift.
    pub(crate) fn drift_with(&self, t: f64, x: &[f64], out: &mut [f64], mask: TermMask) {
        let mut guard = self.scratch.lock().unwrap_or_else(|p| p.into_inner());
        let s = &mut *guard;
        let act = self.position_part(t, x, mask, s, None);
        self.velocity_part(t, x, out, &act, s);
    }

    /// The full drift with the Coulomb sum by multiple time stepping ([`super::mts`]): the
    /// base evaluation of a `legacy-jetspin` step. Allocation-free like the drift (but see
    /// [`MtsState::forces`]).
    pub(crate) fn drift_mts(&self, t: f64, x: &[f64], out: &mut [f64], mts: &mut MtsState, stage: Stage) {
        let mut guard = self.scratch.lock().unwrap_or_else(|p| p.into_inner());
        let s = &mut *guard;
        let act = self.position_part(t, x, TermMask::ALL, s, Some((mts, stage)));
        self.velocity_part(t, x, out, &act, s);
    }

    /// The full drift at two states that differ only in their velocities,
    /// `out_p = a(t, x_p)` and `out_m = a(t, x_m)`: the legacy step's supporting values
    /// `Υ±` (legacy.rs). Everything that reads only positions and stresses — the geometry
    /// (lengths, tangents, cross-sections, curvature), the Coulomb sum and the gravity, field,
    /// viscoelastic and surface-tension forces — is computed once, from `x_p`; the drag, the
    /// lift, `l̇` and the stress rates, which read velocities, once per state. Each output
    /// equals the corresponding [`Sde::drift`] call as `f64` values (every value goes through
    /// the same operations in the same order; tests/legacy.rs). The position and stress rows
    /// of `x_m` are not read: they must equal `x_p`'s. With `mts` the Coulomb sum is that of
    /// multiple time stepping's supporting values ([`super::mts`]). Allocation-free like the
    /// drift.
    pub(crate) fn drift_pair(&self, t: f64, x_p: &[f64], x_m: &[f64], out_p: &mut [f64], out_m: &mut [f64], mts: Option<&mut MtsState>) {
        let n = self.n();
        debug_assert!(x_p[..3 * n] == x_m[..3 * n] && x_p[6 * n..] == x_m[6 * n..], "drift_pair: states differ off the velocities");
        let mut guard = self.scratch.lock().unwrap_or_else(|p| p.into_inner());
        let s = &mut *guard;
        let act = self.position_part(t, x_p, TermMask::ALL, s, mts.map(|m| (m, Stage::Support)));
        self.velocity_part(t, x_p, out_p, &act, s);
        self.velocity_part(t, x_m, out_m, &act, s);
    }

    /// The part of the drift that reads only positions and stresses: the geometry of segments
    /// `1..=N` (no `l̇`), the curvature vectors, the Coulomb sum, and per free bead the sum of
    /// the velocity-independent forces (gravity, field, Coulomb, viscoelastic, surface tension,
    /// in that order) into `s.fpos`. Returns the terms this evaluation includes.
    /// With `mts` the Coulomb sum comes from multiple time stepping for that stage.
    fn position_part(&self, t: f64, x: &[f64], mask: TermMask, s: &mut Scratch, mts: Option<(&mut MtsState, Stage)>) -> Terms {
        let n = self.n();
        // Sized by rebuild_noise; growing here is only a fallback (it would allocate).
        s.grow_segments(n + 2);
        let r0 = self.nozzle.position(t);
        // Geometry of segments 1..=N (index k), computed once per evaluation for every term
        // that reads it; a scene with none of them (e.g. gravity and field only, or the
        // inverse-square Coulomb sum, which needs no radii) skips it.
        let geometry = self.needs_geometry();
        let drag = self.terms.drag.is_some();
        if geometry {
            // (Slices cut to their lengths first: no bounds checks in the loop.)
            let xr = &x[..3 * n];
            let vol = &self.beads.volume[..n];
            let (len, ilen, lnlen) = (&mut s.len[..=n], &mut s.ilen[..=n], &mut s.lnlen[..=n]);
            let (tan, area, sarea) = (&mut s.tan[..=n], &mut s.area[..=n], &mut s.sarea[..=n]);
            for k in 1..=n {
                let rp = if k == 1 { r0 } else { Self::r(xr, k - 1) };
                let e = Self::r(xr, k) - rp;
                let l = e.norm();
                // One division per segment (nalgebra's `e / l` divides each component).
                let il = 1.0 / l;
                len[k] = l;
                ilen[k] = il;
                if drag {
                    lnlen[k] = l; // its logarithm below, for the whole slice at once
                }
                tan[k] = e * il;
                let a = vol[k - 1] * il;
                area[k] = a;
                sarea[k] = a.sqrt();
            }
        }
        if geometry && drag {
            crate::vmath::ln_in_place(&mut s.lnlen[1..=n]);
        }
        let pending_r = self.pending.map(|_| self.pending_position(r0, if n > 0 { Self::r(x, 1) } else { r0 }));
        // The force terms this evaluation includes.
        let act = self.terms.masked(mask);
        // Curvature vectors at beads 1..N−1 (upstream point: pending bead, nozzle, or k−1).
        if act.surface_tension.is_some() || act.lift.is_some() {
            for k in 1..n {
                let up = if k == 1 { pending_r.unwrap_or(r0) } else { Self::r(x, k - 1) };
                s.kappa_c[k] = Self::curvature_vector(Self::r(x, k + 1), Self::r(x, k), up);
            }
        }
        // Coulomb: beads 1..N, the nozzle point, and the pending bead.
        if act.coulomb.is_some() {
            self.coulomb_pass(t, x, r0, pending_r, geometry, s, mts);
        }
        if self.stretch.is_some() {
            return act; // prescribed motion, no forces (module docs)
        }
        // Per-bead arrays cut to their lengths first, so the loop indexes without bounds checks
        // the compiler cannot remove.
        let sigma = &x[6 * n..7 * n];
        let sig = |k: usize| {
            let v = sigma[k - 1];
            if self.clip { v.max(0.0) } else { v }
        };
        let (frozen, mass, charge) = (&self.beads.frozen[..n], &self.beads.mass[..n], &self.beads.charge[..n]);
        let (tan, area, sarea, kappa_c) = (&s.tan[..=n], &s.area[..=n], &s.sarea[..=n], &s.kappa_c[..=n]);
        // (The Coulomb buffers exist only with the Coulomb term.)
        let (cfx, cfy, cfz) = if act.coulomb.is_some() { (&s.fx[..n], &s.fy[..n], &s.fz[..n]) } else { (&[][..], &[][..], &[][..]) };
        let fpos = &mut s.fpos[..=n];
        for k in 1..=n {
            if frozen[k - 1] {
                continue;
            }
            let mut f = V3::zeros();
            if let Some(g) = &act.gravity {
                g.add(&mut f, mass[k - 1]);
            }
            if let Some(e) = &act.field {
                e.add(&mut f, charge[k - 1]);
            }
            if let Some(c) = &act.coulomb {
                c.add(&mut f, cfx, cfy, cfz, k);
            }
            if let Some(ve) = &act.viscoelastic {
                ve.add(&mut f, tan, area, sig, k, n);
            }
            if let Some(st) = &act.surface_tension {
                st.add(&mut f, kappa_c, sarea, k, n);
            }
            fpos[k] = f;
        }
        act
    }

    /// Whether a present term reads the geometry pass (lengths, tangents, radii).
    fn needs_geometry(&self) -> bool {
        let tm = &self.terms;
        tm.viscoelastic.is_some()
            || tm.surface_tension.is_some()
            || tm.drag.is_some()
            || tm.lift.is_some()
            || (tm.coulomb.is_some() && self.coulomb.law() == CoulombLaw::Softened)
    }

    /// Mean cross-section `S_k = (√A_k + √A_{k+1})²/4` of bead `k < N`.
    #[inline]
    pub(super) fn mean_area(sarea: &[f64], k: usize) -> f64 {
        let sm = sarea[k] + sarea[k + 1];
        0.25 * (sm * sm)
    }

    /// The rest of the drift at `x`, after [`JetModel::position_part`] at a state with the same
    /// positions and stresses: `l̇`, the velocity rows (`s.fpos` plus drag and lift, over the
    /// mass), the position rows and the stress rates.
    fn velocity_part(&self, t: f64, x: &[f64], out: &mut [f64], act: &Terms, s: &mut Scratch) {
        let n = self.n();
        let r0 = self.nozzle.position(t);
        let v0 = self.nozzle.velocity(t);
        // v_k from the velocity block cut to its length (laid out as the positions).
        let xv = &x[3 * n..6 * n];
        let vel = |k: usize| Self::r(xv, k);
        // l̇ of segments 1..=N: only the stress rates read it.
        if self.terms.viscoelastic.is_some() {
            self.segment_rates(xv, v0, &s.tan[..=n], &mut s.ldot[..=n]);
        }
        let uflow = self.air.map_or(0.0, |a| a.velocity);
        // Tangential air speed u per bead, then the drag's l^0.905 |u|^p for all beads at
        // once (Drag::magnitudes). Frozen beads get values too (their tangents are set),
        // unread.
        if act.drag.is_some() || act.lift.is_some() {
            let (du, tan) = (&mut s.du[..=n], &s.tan[..=n]);
            for k in 1..=n {
                du[k] = (vel(k) - V3::new(uflow, 0.0, 0.0)).dot(&tan[k]);
            }
        }
        if let Some(drag) = &act.drag {
            drag.magnitudes(&mut s.dmag[1..=n], &s.du[1..=n], &s.lnlen[1..=n]);
        }
        // Rows by block, and every per-bead array cut to its length, so the loop below indexes
        // without bounds checks the compiler cannot remove.
        let (out_r, rest) = out[..7 * n].split_at_mut(3 * n);
        let (out_v, out_s) = rest.split_at_mut(3 * n);
        let xr = &x[..3 * n];
        let (frozen, mass) = (&self.beads.frozen[..n], &self.beads.mass[..n]);
        let (fpos, tan, du, dmag) = (&s.fpos[..=n], &s.tan[..=n], &s.du[..=n], &s.dmag[..=n]);
        let (kappa_c, sarea, len) = (&s.kappa_c[..=n], &s.sarea[..=n], &s.len[..=n]);
        for k in 1..=n {
            let o = 3 * (k - 1);
            let vk = vel(k);
            if frozen[k - 1] {
                out_r[o..o + 3].fill(0.0);
                out_v[o..o + 3].fill(0.0);
                out_s[k - 1] = 0.0;
                continue;
            }
            out_r[o..o + 3].copy_from_slice(vk.as_slice());
            if let Some(e) = self.stretch {
                // Prescribed motion, no forces (module docs).
                let acc = (Self::r(xr, k) - r0) * (e * e);
                out_v[o..o + 3].copy_from_slice(acc.as_slice());
                out_s[k - 1] = 0.0;
                continue;
            }
            let mk = mass[k - 1];
            let mut f = fpos[k];
            if let Some(drag) = &act.drag {
                drag.add(&mut f, tan[k], dmag[k], du[k]);
            }
            if let Some(lift) = &act.lift {
                lift.add(&mut f, kappa_c, sarea, len, du[k], k, n);
            }
            // One division per bead, not one per component (the divider is shared with sqrt
            // and is the scarce unit of this loop on Zen 1).
            let acc = f * (1.0 / mk);
            out_v[o..o + 3].copy_from_slice(acc.as_slice());
            out_s[k - 1] = 0.0;
        }
        // Stress rates after all accelerations: Kelvin–Voigt needs a_k and its upstream a_{k−1}
        // of this evaluation.
        if let Some(ve) = &self.terms.viscoelastic {
            let a0 = self.nozzle.acceleration(t);
            ve.stress_rates(out, x, &self.beads.frozen[..n], &s.ldot[..=n], &s.ilen[..=n], &s.tan[..=n], &s.len[..=n], a0);
        }
    }
}
