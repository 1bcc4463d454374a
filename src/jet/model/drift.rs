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
        let m = &self.material;
        let d = &self.derived;
        let r0 = self.nozzle.position(t);
        // Geometry of segments 1..=N (index k), computed once per evaluation for every term
        // that reads it; a scene with none of them (e.g. gravity and field only, or the
        // inverse-square Coulomb sum, which needs no radii) skips it.
        let geometry = self.needs_geometry();
        let drag = self.terms.drag;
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
        if act.surface_tension || act.lift {
            for k in 1..n {
                let up = if k == 1 { pending_r.unwrap_or(r0) } else { Self::r(x, k - 1) };
                s.kappa_c[k] = Self::curvature_vector(Self::r(x, k + 1), Self::r(x, k), up);
            }
        }
        // Coulomb: beads 1..N, the nozzle point, and the pending bead.
        if act.coulomb {
            let np = n + 1 + self.pending.is_some() as usize;
            s.grow_coulomb(np);
            // Upstream-first order (nozzle, pending, 1..N) so that min index = upstream member.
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
        let (cfx, cfy, cfz) = if act.coulomb { (&s.fx[..n], &s.fy[..n], &s.fz[..n]) } else { (&[][..], &[][..], &[][..]) };
        let fpos = &mut s.fpos[..=n];
        for k in 1..=n {
            if frozen[k - 1] {
                continue;
            }
            let mk = mass[k - 1];
            let qk = charge[k - 1];
            let mut f = V3::zeros();
            if let Some(g) = act.gravity {
                f.x += mk * g;
            }
            if let Some(e0) = act.field {
                f.x += qk * e0;
            }
            if act.coulomb {
                f += V3::new(cfx[k - 1], cfy[k - 1], cfz[k - 1]) * COULOMB_K;
            }
            if act.viscoelastic.is_some() {
                f -= tan[k] * (area[k] * sig(k));
                if k < n {
                    f += tan[k + 1] * (area[k + 1] * sig(k + 1));
                }
            }
            if act.surface_tension && k < n {
                f += kappa_c[k] * (m.surface_tension * Self::mean_area(sarea, k));
            }
            fpos[k] = f;
        }
        act
    }

    /// Whether a present term reads the geometry pass (lengths, tangents, radii).
    fn needs_geometry(&self) -> bool {
        let tm = &self.terms;
        tm.viscoelastic.is_some() || tm.surface_tension || tm.drag || tm.lift || (tm.coulomb && self.coulomb.law() == CoulombLaw::Softened)
    }

    /// Mean cross-section `S_k = (√A_k + √A_{k+1})²/4` of bead `k < N`.
    #[inline]
    fn mean_area(sarea: &[f64], k: usize) -> f64 {
        let sm = sarea[k] + sarea[k + 1];
        0.25 * (sm * sm)
    }

    /// The rest of the drift at `x`, after [`JetModel::position_part`] at a state with the same
    /// positions and stresses: `l̇`, the velocity rows (`s.fpos` plus drag and lift, over the
    /// mass), the position rows and the stress rates.
    fn velocity_part(&self, t: f64, x: &[f64], out: &mut [f64], act: &Terms, s: &mut Scratch) {
        let n = self.n();
        let m = &self.material;
        let d = &self.derived;
        let r0 = self.nozzle.position(t);
        let v0 = self.nozzle.velocity(t);
        // l̇ of segments 1..=N: only the stress rates read it.
        let xv = &x[3 * n..6 * n];
        // v_k from the velocity block cut to its length (laid out as the positions).
        let vel = |k: usize| Self::r(xv, k);
        if self.terms.viscoelastic.is_some() {
            let (ldot, tan) = (&mut s.ldot[..=n], &s.tan[..=n]);
            for k in 1..=n {
                let vp = if k == 1 { v0 } else { vel(k - 1) };
                ldot[k] = (vel(k) - vp).dot(&tan[k]);
            }
        }
        let (uflow, rho_a) = self.air.map_or((0.0, 0.0), |a| (a.velocity, a.density));
        let lift_len = |k: usize| match self.conventions.lift_length {
            LiftLength::Segment => s.len[k],
            // JETSPIN v1.20: l_k → 1 cm (see LiftLength::LengthUnit).
            LiftLength::LengthUnit => 0.01,
        };
        // Tangential air speed u per bead, then the drag's l^0.905 |u|^p = exp(0.905 ln l +
        // p ln|u|) for all beads at once: `vmath`'s slice ln/exp run 4 lanes wide (the scalar
        // C-library calls were ≈ 23 % of a multiple-time-stepping run; benches/README.md).
        // u = 0 gives ln 0 = −∞ and exp(−∞) = 0, as powf(0, p) does; l > 0 for a live
        // segment. Frozen beads get values too (their tangents are set), unread.
        if act.drag || act.lift {
            let (du, tan) = (&mut s.du[..=n], &s.tan[..=n]);
            for k in 1..=n {
                du[k] = (vel(k) - V3::new(uflow, 0.0, 0.0)).dot(&tan[k]);
            }
        }
        if act.drag {
            let p = match self.conventions.drag {
                DragLaw::EvenLegacy => 1.19,
                DragLaw::Odd => 0.19,
            };
            let dmag = &mut s.dmag[1..=n];
            for (m, u) in dmag.iter_mut().zip(&s.du[1..=n]) {
                *m = u.abs();
            }
            crate::vmath::ln_in_place(dmag);
            for (m, ll) in dmag.iter_mut().zip(&s.lnlen[1..=n]) {
                *m = 0.905 * ll + p * *m;
            }
            crate::vmath::exp_in_place(dmag);
        }
        // Rows by block, and every per-bead array cut to its length, so the loop below indexes
        // without bounds checks the compiler cannot remove.
        let (out_r, rest) = out[..7 * n].split_at_mut(3 * n);
        let (out_v, out_s) = rest.split_at_mut(3 * n);
        let xr = &x[..3 * n];
        let (frozen, mass) = (&self.beads.frozen[..n], &self.beads.mass[..n]);
        let (fpos, tan, du, dmag) = (&s.fpos[..=n], &s.tan[..=n], &s.du[..=n], &s.dmag[..=n]);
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
            if act.drag || act.lift {
                let u = du[k];
                if act.drag {
                    let mag = match self.conventions.drag {
                        DragLaw::EvenLegacy => d.drag_coefficient * dmag[k],
                        DragLaw::Odd => d.drag_coefficient * dmag[k] * u,
                    };
                    f -= tan[k] * mag;
                }
                if act.lift && k < n {
                    f -= s.kappa_c[k] * (rho_a * Self::mean_area(&s.sarea, k) * lift_len(k) * u * u);
                }
            }
            // One division per bead, not one per component (the divider is shared with sqrt
            // and is the scarce unit of this loop on Zen 1).
            let acc = f * (1.0 / mk);
            out_v[o..o + 3].copy_from_slice(acc.as_slice());
            out_s[k - 1] = 0.0;
        }
        // Stress rates after all accelerations: Kelvin–Voigt needs a_k and its upstream a_{k−1}
        // of this evaluation (frozen beads have a = 0 in `out`, the nozzle its prescribed a).
        let Some(law) = self.terms.viscoelastic else { return };
        let a0 = self.nozzle.acceleration(t);
        let itau = 1.0 / d.tau;
        for k in 1..=n {
            if self.beads.frozen[k - 1] {
                continue;
            }
            let elastic = m.elastic_modulus * s.ldot[k] * s.ilen[k];
            out[6 * n + k - 1] = match law {
                StressModel::Maxwell => elastic - x[6 * n + k - 1] * itau,
                StressModel::KelvinVoigt => {
                    let acc = |j: usize| {
                        let o = 3 * n + 3 * (j - 1);
                        V3::new(out[o], out[o + 1], out[o + 2])
                    };
                    let up = if k == 1 { a0 } else { acc(k - 1) };
                    // + sign: JETSPIN's code, not the manual's eq. 2.28 (model.md §4.6).
                    elastic + m.viscosity * (acc(k) - up).dot(&s.tan[k]) / s.len[k]
                }
            };
        }
    }
}
