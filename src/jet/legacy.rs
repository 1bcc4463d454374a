//! JETSPIN's own integrator (`integrator 4`, subroutine `platen`), as the named scheme
//! `legacy-jetspin`, so the paper can be reproduced the paper's way (model.md §4.9 item 4;
//! methods.md §1.4.5).
//!
//! # Update
//! With `f⁰ = a(t_n, y_n)` and the per-component noise `b`:
//! - supporting values `Υ_±`: `r = r_n + h v_n`, `σ = σ_n + h σ̇_n`, `v = v_n + h f⁰_v ± b√h`
//!   (every velocity component of every bead moves by the same `±b√h`: one group);
//! - `a_± = a(t_n + h, Υ_±)`;
//! - `v_{n+1} = v_n + bΔW + (a_{+,v} − a_{−,v}) ΔZ/(2√h) + (h/4)(a_{+,v} + 2f⁰_v + a_{−,v})`;
//! - `r_{n+1} = r_n + (h/2)(v_n + v_{n+1})` (trapezoid with the new velocity, no `bΔZ`);
//! - `σ_{n+1} = σ_n + (h/2)(σ̇(y_n) + σ̇(r_{n+1}, v_{n+1}, σ_n + h σ̇_n))`.
//!
//! # Orders
//! Strong 1 (the position update misses `b hH`, standard deviation `b h^{3/2}/√12` per step);
//! weak 1 in general (the ΔZ term and the one-group second difference are attached to the
//! wrong components when tangents are not axis-aligned); methods.md §1.4.5 measured slope 1.00
//! on T11. Deterministically it is a second-order Runge–Kutta method.
//!
//! # Cost
//! Three drift evaluations plus one stress-rate evaluation (no Coulomb) per step, but only two
//! Coulomb sums and two geometry passes: `Υ₊` and `Υ₋` have the same positions and stresses
//! (only the velocities differ, by `±b√h`), so `a₊` and `a₋` share everything that reads
//! positions alone — lengths, tangents, cross-sections, curvature, the Coulomb sum, gravity,
//! field, the viscoelastic and surface-tension forces — and differ only in drag, lift, `l̇` and
//! the stress rates (`JetModel::drift_pair`). Without noise (`b = 0`) `Υ₊ = Υ₋` and `a₋` is a
//! copy of `a₊`. Both give the same values as the plain three-evaluation form (kept as
//! [`LegacyJetspin::plain`] for the test in tests/legacy.rs). Under
//! Kelvin–Voigt the stress rate needs the accelerations at the corrector state, so it is a
//! fourth full drift evaluation (JETSPIN itself refuses Kelvin–Voigt with this integrator;
//! jetsde allows it because Kelvin–Voigt is refused with noise, where this scheme reduces to a
//! deterministic second-order Runge–Kutta method).
//!
//! # Coulomb multiple time stepping
//! With the scene's `[forces.coulomb.multiple_step]` the Coulomb sums of `f⁰` and `Υ±` come
//! from [`super::mts`] (JETSPIN's `multiple step yes`, model.md §4.10): the exact sum only at
//! list steps, the inner pairs exactly and the outer force extrapolated in between. The plain
//! form ignores it. Only this scheme has it: it evaluates the drift in time order, once at
//! `t_n` and once at `t_n + h`, which the extrapolation relies on.
//!
//! # Requirements
//! The jet model (its state layout `[r | v | σ]`).
//!
//! # Stability
//! RK2-like, about `(−2, 0)` on the real axis; the explicit limit on the paper's jet is
//! ≈ 2·10⁻⁵ s (methods.md §0.3).
//!
//! # Reference
//! JETSPIN `integrator_mod.f90`, subroutine `platen` (v1.20); Kloeden & Platen §11.2.

use super::model::JetModel;
use super::mts::{MtsState, MtsStats, Stage};
use super::scene::StressModel;
use crate::scheme::{Scheme, SchemeMeta, Stability, StepClass};
use crate::sde::{NoiseKind, Sde};

/// Metadata.
pub static META: SchemeMeta = SchemeMeta {
    name: super::model::LEGACY_NAME,
    title: "JETSPIN's Platen-on-velocities scheme",
    strong_additive: Some(1.0),
    strong_additive_linear: Some(1.0),
    strong_diagonal: None,
    strong_general: None,
    weak_additive: Some(1.0),
    weak_diagonal: None,
    weak_general: None,
    ode_order: 2.0,
    drift_evals: "3 (+ a stress-rate evaluation)",
    needs_dz: true,
    embedded_estimate: false,
    noise: &[NoiseKind::None, NoiseKind::Additive],
    reference: "JETSPIN v1.20 integrator_mod.f90 (platen)",
    param: None,
    // It runs on the jet's state layout only: no scalar closed forms.
    stability: Stability { class: |_| StepClass::Legacy, factor: None, ms_second_moment: None, ou_ratio: None },
};

/// Cache of the legacy step for a jet of `N` beads.
#[derive(Debug, Clone)]
pub struct LegacyJetspin {
    f0: Vec<f64>,
    ap: Vec<f64>,
    am: Vec<f64>,
    y: Vec<f64>,
    /// `Υ₋` (`y` holds `Υ₊`).
    ym: Vec<f64>,
    b: Vec<f64>,
    srate: Vec<f64>,
    /// Kelvin–Voigt stress: the corrector's stress rate is a full drift evaluation.
    kv: bool,
    /// `a±` by `JetModel::drift_pair` (and `a₋ = a₊` without noise); `false` is the plain
    /// form, two independent drift evaluations.
    shared: bool,
    /// Coulomb multiple time stepping (the scene's `[forces.coulomb.multiple_step]`).
    mts: Option<MtsState>,
    /// The model's noise generation and bead count `b` was filled for, and whether any
    /// entry is nonzero (the diffusion only changes through `rebuild_noise`).
    b_for: Option<(u64, usize)>,
    noisy: bool,
}

impl LegacyJetspin {
    /// Cache for `model` at its current size.
    pub fn new(model: &JetModel) -> Self {
        let d = model.dim();
        LegacyJetspin {
            f0: vec![0.0; d],
            ap: vec![0.0; d],
            am: vec![0.0; d],
            y: vec![0.0; d],
            ym: vec![0.0; d],
            b: vec![0.0; d],
            srate: vec![0.0; model.n()],
            kv: model.terms.stress_law() == Some(StressModel::KelvinVoigt),
            shared: true,
            mts: model.multiple_step.filter(|_| model.terms.coulomb.is_some()).map(|p| MtsState::new(p, model.conventions.coulomb)),
            b_for: None,
            noisy: false,
        }
    }

    /// Multiple time stepping's counters for the current bead set (the run rebuilds the scheme
    /// when the bead set changes), if the scene has it.
    pub fn mts_stats(&self) -> Option<MtsStats> {
        self.mts.as_ref().map(MtsState::stats)
    }

    /// The plain form: `a₊` and `a₋` by two full, independent drift evaluations (three Coulomb
    /// sums per step). The reference for the shared form's test; not for production use.
    #[doc(hidden)]
    pub fn plain(model: &JetModel) -> Self {
        LegacyJetspin { shared: false, mts: None, ..Self::new(model) }
    }
}

impl Scheme<JetModel> for LegacyJetspin {
    fn meta(&self) -> &'static SchemeMeta {
        &META
    }
    fn drift_evals_per_step(&self) -> usize {
        3 + self.kv as usize
    }
    fn step(&mut self, model: &JetModel, t: f64, h: f64, x: &mut [f64], dw: &[f64], dz: &[f64]) {
        use crate::sde::Diffusion;
        let n = model.n();
        let (rv, sv) = (3 * n, 6 * n);
        // Per-component noise b on the velocity rows (zero for frozen beads and without noise),
        // refilled only when the model's diffusion was rebuilt since.
        let key = (model.noise_generation(), n);
        if self.b_for != Some(key) {
            self.b.fill(0.0);
            let noise = model.diffusion();
            for j in 0..noise.noise_dim() {
                for (row, val) in noise.column(j) {
                    self.b[row] = val;
                }
            }
            self.noisy = self.b.iter().any(|&b| b != 0.0);
            self.b_for = Some(key);
        }
        match self.mts.as_mut() {
            Some(m) => {
                m.begin_step();
                model.drift_mts(t, x, &mut self.f0, m, Stage::Base);
            }
            None => model.drift(t, x, &mut self.f0),
        }
        let sh = h.sqrt();
        let inv_2sh = 1.0 / (2.0 * sh);
        if self.shared {
            // Υ₊ into y, Υ₋ into ym: the same positions and stresses, velocities ± b√h.
            let len = x.len();
            let (y, ym, f0, b) = (&mut self.y[..len], &mut self.ym[..len], &self.f0[..len], &self.b[..len]);
            for i in (0..rv).chain(sv..len) {
                let v = x[i] + h * f0[i];
                y[i] = v;
                ym[i] = v;
            }
            for i in rv..sv {
                let v = x[i] + h * f0[i];
                y[i] = v + b[i] * sh;
                ym[i] = v + -b[i] * sh;
            }
            if self.noisy {
                model.drift_pair(t + h, &self.y, &self.ym, &mut self.ap, &mut self.am, self.mts.as_mut());
            } else {
                // Υ₊ = Υ₋ (up to the sign of a zero velocity, which changes no value of the step).
                match self.mts.as_mut() {
                    Some(m) => model.drift_mts(t + h, &self.y, &mut self.ap, m, Stage::Support),
                    None => model.drift(t + h, &self.y, &mut self.ap),
                }
                self.am.copy_from_slice(&self.ap);
            }
        } else {
            for sign in [1.0, -1.0] {
                for i in 0..rv {
                    self.y[i] = x[i] + h * self.f0[i];
                }
                for i in rv..sv {
                    self.y[i] = x[i] + h * self.f0[i] + sign * self.b[i] * sh;
                }
                for i in sv..x.len() {
                    self.y[i] = x[i] + h * self.f0[i];
                }
                let out = if sign > 0.0 { &mut self.ap } else { &mut self.am };
                model.drift(t + h, &self.y, out);
            }
        }
        // Velocities, then positions by the trapezoid with the new velocity; dw/dz column j
        // drives row 3n + j. Frozen beads keep their state (their stored velocity is the
        // impact velocity, which must not move them).
        // (Slices cut to their lengths first: no bounds checks in the loop.)
        let (xr, rest) = x[..sv].split_at_mut(rv);
        let xv = &mut rest[..rv];
        let (b, ap, am, f0) = (&self.b[rv..sv], &self.ap[rv..sv], &self.am[rv..sv], &self.f0[rv..sv]);
        let noise = if dw.is_empty() { None } else { Some((&dw[..rv], &dz[..rv])) };
        let frozen = &model.beads.frozen[..n];
        for k in 0..n {
            if frozen[k] {
                continue;
            }
            for c in 0..3 {
                let j = 3 * k + c;
                let (w, z) = noise.map_or((0.0, 0.0), |(dw, dz)| (dw[j], dz[j]));
                let vn = xv[j];
                let vnew = vn + b[j] * w + (ap[j] - am[j]) * z * inv_2sh + 0.25 * h * (ap[j] + 2.0 * f0[j] + am[j]);
                xr[j] += 0.5 * h * (vn + vnew);
                xv[j] = vnew;
            }
        }
        // Stress: Heun with the new geometry and the Euler-predicted stress.
        for k in 0..n {
            self.y[sv + k] = x[sv + k] + h * self.f0[sv + k];
        }
        self.y[..sv].copy_from_slice(&x[..sv]);
        model.stress_rate(t + h, &self.y, &mut self.srate);
        for k in 0..n {
            x[sv + k] += 0.5 * h * (self.f0[sv + k] + self.srate[k]);
        }
    }
}

