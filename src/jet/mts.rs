//! Multiple time stepping of the Coulomb sum for `legacy-jetspin` (model.md §4.10), scene
//! table `[forces.coulomb.multiple_step]`.
//!
//! # Method
//! The pairs are split at a *list step* into inner pairs (`R ≤ r_p`, the primary cutoff, kept
//! as a pair list) and the rest. With `F` the exact direct sum and `F_in` the sum over the
//! listed pairs only, the outer force `F_out = F − F_in` changes slowly (distant beads), so
//! between list steps every evaluation uses
//!
//! `F(t) ≈ F_in(r(t)) + F_out(t₀) + s·(t − t₀)`,
//!
//! the inner pairs exactly at the evaluated positions and the outer force extrapolated
//! linearly from the list time `t₀`. The slope `s` comes from the two latest list steps,
//! both outer forces taken with the *current* list (the previous list step's positions and
//! exact sum are kept for that): `s = (F_out(t₀) − F_out(t₋))/(t₀ − t₋)`. Right after the
//! bead set changed (insertion, release, contact, removal: the scheme is rebuilt and this
//! state starts afresh) there is no previous list step; that step's supporting values `Υ±`
//! then get the exact sum too and `s` comes from `t₀` and `t₀ + h` (JETSPIN's two consecutive
//! full sums).
//!
//! A list step happens every `every` steps, on the first step of a new bead set, and, with
//! `max_displacement_m = Δr`, as soon as two or more Coulomb points have moved more than
//! `Δr/2` since the list (JETSPIN's rule). At each list step the extrapolated force of that
//! step is compared with the exact sum before the list is rebuilt; the largest
//! `max_k |F_extrap,k − F_k| / max_k |F_k|` is kept ([`MtsStats::max_rel_error`]).
//!
//! # Accuracy and order
//! The outer force's extrapolation error is `O((every·h)²)·F̈_out` plus a noise part: the
//! slope over `every·h` sees the velocities' Brownian increments, `O(b √h)` in `ṙ`, which
//! enter `F_out` only through the distant (small) part of `∇F`. With `r_p` large enough that
//! every pair is inner, the approximation is exact up to summation order (tested). The
//! deterministic order of the step (2) is kept when `every` is fixed and `h → 0`. What it
//! costs in the observables is measured against the exact scheme on the same Brownian path
//! (`tests/mts.rs`, benches/README.md).
//!
//! # Differences from JETSPIN
//! JETSPIN's slope is taken between the list step's two consecutive calls (`t₀` and the
//! supporting values at `t₀ + h`), which carries the noise of one step into a slope used for
//! `every` steps; here that only happens on the first list step of a bead set. JETSPIN also
//! forces a full sum on the step before each list step and logs its error; here the list step
//! itself measures it. The `Υ±` positions are `r_n + h v_n`, evaluated at time `t_n + h`.
//!
//! # Cost
//! A list step: one exact sum, an O(n²) scan for the list (squared distances, no root) and
//! inner sums at the current and the previous positions. Other evaluations: the inner pairs
//! (scalar, a few ns each) and 6n multiply-adds. Memory: the pair list grows to the largest
//! inner count seen (amortised growth at list steps only; it never shrinks).

use super::coulomb::{Coulomb, CoulombLaw, TINY_R2};
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// `[forces.coulomb.multiple_step]` (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MultipleStep {
    /// Steps between list steps (JETSPIN's `multiple step every`), ≥ 1.
    pub every: u32,
    /// Primary cutoff `r_p` (m): pairs closer than this at a list step are summed exactly at
    /// every evaluation (JETSPIN's `primary cutoff`), ≥ 0.
    pub primary_cutoff_m: f64,
    /// Displacement `Δr` (m) that triggers a list step once two points moved more than `Δr/2`
    /// (JETSPIN's `maximum displacement`); absent: only `every` and bead-set changes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_displacement_m: Option<f64>,
}

impl MultipleStep {
    /// Check the values; `key` is the table's path for the messages.
    pub fn validate(&self, key: &str) -> Result<()> {
        if self.every == 0 {
            return Err(Error::invalid(format!("{key}.every"), 0, "must be ≥ 1 (steps between exact Coulomb sums; 1 = a list every step)"));
        }
        let c = self.primary_cutoff_m;
        if !(c.is_finite() && c >= 0.0) {
            return Err(Error::invalid(format!("{key}.primary_cutoff_m"), c, "must be a finite length ≥ 0 in metres (0: every pair extrapolated)"));
        }
        if let Some(d) = self.max_displacement_m {
            if !(d.is_finite() && d > 0.0) {
                return Err(Error::invalid(format!("{key}.max_displacement_m"), d, "must be a finite length > 0 in metres, or absent"));
            }
        }
        Ok(())
    }
}

/// Which evaluation of the legacy step a Coulomb sum belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// `f⁰ = a(t_n, y_n)`: a list step may happen here.
    Base,
    /// The supporting values `Υ±` at `t_n + h`.
    Support,
}

/// Counters of one [`MtsState`] (one bead set).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MtsStats {
    /// Steps begun.
    pub steps: u64,
    /// List steps (exact sums at the base point).
    pub list_steps: u64,
    /// Exact sums in all (list steps plus the first supporting values of a bead set).
    pub exact_sums: u64,
    /// Inner pairs of the current list.
    pub inner_pairs: usize,
    /// Largest relative error of the extrapolated force at a list step (module docs); 0 if
    /// none was measured yet.
    pub max_rel_error: f64,
}

/// The Coulomb points of one evaluation (SoA, upstream first; see `JetModel`).
#[derive(Clone, Copy)]
pub(crate) struct Points<'a> {
    pub x: &'a [f64],
    pub y: &'a [f64],
    pub z: &'a [f64],
    pub q: &'a [f64],
    pub a: &'a [f64],
}

/// The state of multiple time stepping for one bead set (module docs).
#[derive(Debug, Clone)]
pub struct MtsState {
    p: MultipleStep,
    law: CoulombLaw,
    /// Points of the current list; 0 = no list yet.
    np: usize,
    pairs: Vec<(u32, u32)>,
    /// Time of the latest list step.
    t0: f64,
    /// `F_out(t₀)` and the slope, per component.
    fout: [Vec<f64>; 3],
    slope: [Vec<f64>; 3],
    have_slope: bool,
    /// The latest list step's points (positions, charges, radii; with the inverse-square law,
    /// which reads no radii, the x positions stand in) and exact sum: the next list step's
    /// slope baseline, and the displacement rule's reference.
    list_pts: [Vec<f64>; 5],
    list_f: [Vec<f64>; 3],
    since_list: u32,
    list_now: bool,
    inner: [Vec<f64>; 3],
    stats: MtsStats,
}

impl MtsState {
    /// A fresh state (no list: the first step is a list step).
    pub fn new(p: MultipleStep, law: CoulombLaw) -> Self {
        let e = || [Vec::new(), Vec::new(), Vec::new()];
        MtsState {
            p,
            law,
            np: 0,
            pairs: Vec::new(),
            t0: 0.0,
            fout: e(),
            slope: e(),
            have_slope: false,
            list_pts: [Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new()],
            list_f: e(),
            since_list: 0,
            list_now: true,
            inner: e(),
            stats: MtsStats::default(),
        }
    }

    /// The parameters.
    pub fn params(&self) -> MultipleStep {
        self.p
    }

    /// Counters so far.
    pub fn stats(&self) -> MtsStats {
        MtsStats { inner_pairs: self.pairs.len(), ..self.stats }
    }

    /// Start a step: decide whether its base evaluation is a list step.
    pub fn begin_step(&mut self) {
        self.stats.steps += 1;
        self.list_now = self.np == 0 || self.since_list >= self.p.every;
        self.since_list += 1;
    }

    /// The Coulomb forces `F_i = Σ_j q_i q_j (r_i − r_j)/(R D²)` (no Coulomb constant) of
    /// `pts` at time `t` for `stage`, into `f`; exact sums by `coulomb` (threaded with `par`,
    /// as the model's drift does). An error is the kernel's (a negative radius).
    /// Allocation-free except when the bead set's size differs from the list's (a reset) or
    /// the pair list outgrows its capacity.
    pub(crate) fn forces(&mut self, stage: Stage, t: f64, pts: Points<'_>, f: [&mut [f64]; 3], coulomb: &Coulomb, par: bool) -> Result<()> {
        let n = pts.x.len();
        let [fx, fy, fz] = f;
        let exact = |fx: &mut [f64], fy: &mut [f64], fz: &mut [f64]| {
            if par {
                coulomb.forces_par(pts.x, pts.y, pts.z, pts.q, pts.a, fx, fy, fz)
            } else {
                coulomb.forces(pts.x, pts.y, pts.z, pts.q, pts.a, fx, fy, fz)
            }
        };
        if n != self.np && self.np != 0 {
            // A different point set than the list's (the scheme is normally rebuilt first).
            *self = MtsState::new(self.p, self.law);
        }
        if self.np == 0 && stage == Stage::Support {
            // No list yet (a reset between the base and the supporting values): exact.
            self.stats.exact_sums += 1;
            return exact(fx, fy, fz);
        }
        match stage {
            Stage::Base => {
                if !self.list_now && self.displaced(pts) {
                    self.list_now = true;
                }
                if self.list_now {
                    exact(&mut *fx, &mut *fy, &mut *fz)?;
                    self.list_step(t, pts, [fx, fy, fz]);
                    return Ok(());
                }
            }
            Stage::Support => {
                if self.list_now && !self.have_slope {
                    exact(&mut *fx, &mut *fy, &mut *fz)?;
                    self.stats.exact_sums += 1;
                    // s = (F_out(t₀ + h) − F_out(t₀)) / h with the current list.
                    self.inner_sum(pts);
                    let dt = t - self.t0;
                    let fs = [&*fx, &*fy, &*fz];
                    for c in 0..3 {
                        for i in 0..n {
                            self.slope[c][i] = if dt > 0.0 { (fs[c][i] - self.inner[c][i] - self.fout[c][i]) / dt } else { 0.0 };
                        }
                    }
                    self.have_slope = true;
                    return Ok(());
                }
            }
        }
        self.extrapolate(t, pts, [fx, fy, fz]);
        Ok(())
    }

    /// `F_in(pts) + F_out(t₀) + s (t − t₀)` into `f`.
    fn extrapolate(&mut self, t: f64, pts: Points<'_>, f: [&mut [f64]; 3]) {
        self.inner_sum(pts);
        let dt = t - self.t0;
        for (c, fc) in f.into_iter().enumerate() {
            for (i, o) in fc.iter_mut().enumerate() {
                *o = self.inner[c][i] + self.fout[c][i] + self.slope[c][i] * dt;
            }
        }
    }

    /// Whether two or more points moved more than `Δr/2` since the list.
    fn displaced(&self, pts: Points<'_>) -> bool {
        let Some(dr) = self.p.max_displacement_m else { return false };
        let lim = 0.25 * dr * dr;
        let mut moved = 0;
        for i in 0..pts.x.len() {
            let (dx, dy, dz) = (pts.x[i] - self.list_pts[0][i], pts.y[i] - self.list_pts[1][i], pts.z[i] - self.list_pts[2][i]);
            if dx * dx + dy * dy + dz * dz > lim {
                moved += 1;
                if moved >= 2 {
                    return true;
                }
            }
        }
        false
    }

    /// A list step at `t` with the exact sum `f` at `pts`: measure the extrapolation error,
    /// rebuild the list, and set `F_out(t₀)` and the slope.
    fn list_step(&mut self, t: f64, pts: Points<'_>, f: [&mut [f64]; 3]) {
        let n = pts.x.len();
        // `forces` resets the state when the point count changes, so np is 0 or n here.
        let had_list = self.np == n;
        self.stats.list_steps += 1;
        self.stats.exact_sums += 1;
        let fs = [&*f[0], &*f[1], &*f[2]];
        if self.have_slope && had_list {
            self.inner_sum(pts);
            let dt = t - self.t0;
            let (mut num, mut den) = (0.0f64, 0.0f64);
            for c in 0..3 {
                for i in 0..n {
                    let e = self.inner[c][i] + self.fout[c][i] + self.slope[c][i] * dt;
                    num = num.max((e - fs[c][i]).abs());
                    den = den.max(fs[c][i].abs());
                }
            }
            if den > 0.0 {
                self.stats.max_rel_error = self.stats.max_rel_error.max(num / den);
            }
        }
        if !had_list {
            for v in self.fout.iter_mut().chain(&mut self.slope).chain(&mut self.list_f).chain(&mut self.inner).chain(&mut self.list_pts) {
                v.resize(n, 0.0);
            }
            self.np = n;
        }
        // The new list: R ≤ r_p at the list positions.
        self.pairs.clear();
        let rc2 = self.p.primary_cutoff_m * self.p.primary_cutoff_m;
        for i in 0..n {
            for j in i + 1..n {
                let (dx, dy, dz) = (pts.x[i] - pts.x[j], pts.y[i] - pts.y[j], pts.z[i] - pts.z[j]);
                if dx * dx + dy * dy + dz * dz <= rc2 {
                    self.pairs.push((i as u32, j as u32));
                }
            }
        }
        self.inner_sum(pts);
        for c in 0..3 {
            for i in 0..n {
                self.fout[c][i] = fs[c][i] - self.inner[c][i];
            }
        }
        if had_list && t > self.t0 {
            // The previous list step's outer force under the current list.
            let [px, py, pz, pq, pa] = std::mem::take(&mut self.list_pts);
            self.inner_sum(Points { x: &px, y: &py, z: &pz, q: &pq, a: &pa });
            self.list_pts = [px, py, pz, pq, pa];
            let dt = t - self.t0;
            for c in 0..3 {
                for i in 0..n {
                    self.slope[c][i] = (self.fout[c][i] - (self.list_f[c][i] - self.inner[c][i])) / dt;
                }
            }
            self.have_slope = true;
        } else {
            self.have_slope = false;
        }
        self.t0 = t;
        for (d, s) in self.list_pts.iter_mut().zip([pts.x, pts.y, pts.z, pts.q, if pts.a.len() == n { pts.a } else { pts.x }]) {
            d.copy_from_slice(s);
        }
        for c in 0..3 {
            self.list_f[c].copy_from_slice(fs[c]);
        }
        self.since_list = 1;
        self.list_now = true; // the supporting values of this step may still need the slope
    }

    /// The sum over the listed pairs at `pts` into `self.inner` (the pair formula of the exact
    /// kernels: `q_i q_j (r_i − r_j)/(R D²)`, `D = R` or `R + a_i` with `i < j` the upstream
    /// point; pairs with `R² < TINY_R2` skipped).
    fn inner_sum(&mut self, pts: Points<'_>) {
        let n = pts.x.len();
        for c in &mut self.inner {
            c[..n].fill(0.0);
        }
        let soft = self.law == CoulombLaw::Softened;
        let [ix, iy, iz] = &mut self.inner;
        for &(i, j) in &self.pairs {
            let (i, j) = (i as usize, j as usize);
            let (dx, dy, dz) = (pts.x[i] - pts.x[j], pts.y[i] - pts.y[j], pts.z[i] - pts.z[j]);
            let r2 = dx * dx + dy * dy + dz * dz;
            if r2 < TINY_R2 {
                continue;
            }
            let r = r2.sqrt();
            let d = if soft { r + pts.a[i] } else { r };
            let w = pts.q[i] * pts.q[j] / (r * d * d);
            ix[i] += w * dx;
            iy[i] += w * dy;
            iz[i] += w * dz;
            ix[j] -= w * dx;
            iy[j] -= w * dy;
            iz[j] -= w * dz;
        }
    }
}
