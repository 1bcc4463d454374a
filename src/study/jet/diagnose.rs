//! Stability guard and divergence diagnosis for jet runs (methods.md §3.5).
//!
//! [`Guard`] is called after every step ([`crate::jet::run::run_guarded`]). A run is **stable**
//! when its state stays finite and every free bead's energy per unit mass stays below
//! `½ v_cap²`, counting both the kinetic part `½|v_k|²` and the elastic part
//! `σ_k²/(2Gρ)` of its element, i.e. the *speed equivalent*
//! `v_eq,k = max(|v_k|, |σ_k|/√(Gρ)) ≤ v_cap`. Otherwise the guard stops the run and writes a
//! [`Diagnosis`]: the time, the bead (its permanent id), which force term is largest at that
//! bead in the last finite state, and an estimate of the step that would be stable.
//!
//! # The stable-step estimate
//! Per free bead `k`, the drift is linearised into two modal systems whose rates come from
//! the bead's own geometry (segment `l_k`, cross-section `A_k = V_k/l_k`, mass `m_k`,
//! tangential air speed `u_k`, stresses):
//!
//! * **longitudinal** `(ξ, v, s)`: `ξ̇ = v`, `v̇ = −ω_c² ξ − s + λ_d v`, `ṡ = ω_e² v − s/τ` —
//!   the Maxwell element with the chain's highest (alternating) mode of the elastic
//!   neighbour coupling, `ω_e² = 2G(A_k/l_k + A_{k+1}/l_{k+1})/m_k` (the spring `G A/l` of each
//!   adjacent element, times 2 for the alternating mode); the relaxation `1/τ = G/μ`; the
//!   neighbour Coulomb stiffness `ω_c² = 2 k_e q_k²/(l_k³ m_k)` (methods.md §0.3); the
//!   linearised drag `λ_d = −1.19 c_D l_k^{0.905} |u_k|^{0.19}/m_k`;
//! * **transverse** `(η, w)`: `η̇ = w`, `ẇ = −ω_t² η`, `ω_t² = [8 α S_k/(l_k l̂_k) +
//!   2(A_k σ_k⁺/l_k + A_{k+1} σ_{k+1}⁺/l_{k+1})]/m_k`, `l̂_k = max(l_k, l_{k+1})` — surface
//!   tension (the discrete curvature `2δ/l²` of a displaced bead, ×4 for the alternating
//!   mode) and the tension string.
//!
//! Destabilising parts (transverse Coulomb repulsion, compressive buckling, JETSPIN's even
//! drag for `u < 0`) are physical growth, which no step size removes, and are left out.
//! Each scheme's *own* deterministic step is applied to these linear systems — Runge–Kutta
//! polynomials for the explicit schemes (`em`/`milstein` order 1; `heun-weak2`, `platen15`,
//! `sra1` order 2; `sra3` order 3), JETSPIN's legacy update (methods.md §1.4.5), the IMEX-θ
//! split (kinematics, stress coupling and relaxation implicit; Coulomb, drag, transverse
//! terms explicit; §1.8) and BAOAB-J's B·A·O·A·B with the exponential stress and the exact
//! (here linear) drag flow (§1.11) — and the estimate is the largest `h` on a grid of ratio
//! `2^{1/4}` from 1e-12 s such that the step map's spectral radius `ρ(h)` stays
//! `≤ exp(h/T)` for every bead, `T` the run's simulated time (growth by at most a factor e
//! over the run; for an undamped mode under EM this gives `h ≤ 2/(ω²T)`). It is computed
//! from the last *healthy* state, the newest of the snapshots taken every
//! [`GuardConfig::snapshot_every`] steps with every `v_eq ≤ v_cap/10`, because the state at
//! the stop is already dominated by the growing mode. It is a linear, bead-local estimate:
//! the experiment re-runs at it to check it.

use nalgebra::{Matrix3, Vector3};

use crate::jet::model::{JetModel, TermMask, Terms};
use crate::jet::params::{COULOMB_K, DragLaw};
use crate::jet::scene::StressModel;
use crate::error::{Error, Result};
use crate::scheme::SchemeName;

/// Guard settings.
#[derive(Debug, Clone, Copy)]
pub struct GuardConfig {
    /// Speed-equivalent bound `v_cap` (m/s) of the energy test.
    pub v_cap: f64,
    /// The run's simulated time `T` (s), for the growth criterion of the estimate.
    pub window: f64,
    /// Steps between healthy snapshots.
    pub snapshot_every: u64,
    /// Diagnose this bead (permanent id) when the state turns non-finite, if it exists then,
    /// instead of the first non-finite bead upstream-first ([`diagnose_failure`] names the
    /// bead the solve loop found).
    pub focus: Option<u64>,
    /// Healthy snapshots (the stable-step estimate's states) are taken only where every bead's
    /// speed equivalent is at most this (m/s); `None`: a tenth of `v_cap`.
    pub healthy_v: Option<f64>,
}

impl Default for GuardConfig {
    /// `v_cap = 1000 m/s`: 50× the paper jet's ~20 m/s and 10× the strongest counterflow of the
    /// extreme suite; the field's work over the whole gap gives only `√(2 ρ_q V₀/ρ) ≈ 18 m/s`.
    fn default() -> Self {
        GuardConfig { v_cap: 1000.0, window: 1e-3, snapshot_every: 20, focus: None, healthy_v: None }
    }
}

/// How a scheme's deterministic step acts on the linearised modes: the class each scheme
/// declares in its own file ([`crate::scheme::Stability::class`]).
pub use crate::scheme::StepClass;

/// The linear rates of one bead (1/s or 1/s²), see the module docs.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BeadModes {
    /// Permanent id.
    pub id: u64,
    /// `1/τ` (0 without the viscoelastic term).
    pub inv_tau: f64,
    /// `ω_e²`.
    pub elastic2: f64,
    /// `ω_c²`.
    pub coulomb2: f64,
    /// `λ_d ≤ 0`.
    pub drag: f64,
    /// Surface-tension part of `ω_t²`.
    pub surface2: f64,
    /// Tension-string part of `ω_t²`.
    pub string2: f64,
}

impl BeadModes {
    /// The modes of every free bead of `x` at `t` into `out` (cleared first; no allocation
    /// once `out` has the capacity).
    pub fn collect(model: &JetModel, t: f64, x: &[f64], out: &mut Vec<BeadModes>) {
        out.clear();
        let n = model.n();
        let m = &model.material;
        let r0 = model.nozzle.position(t);
        let flow = Vector3::new(model.air.map_or(0.0, |a| a.velocity), 0.0, 0.0);
        let tm = &model.terms;
        let maxwell = tm.viscoelastic.is_some();
        let inv_tau = if tm.stress_law() == Some(StressModel::Maxwell) { m.elastic_modulus / m.viscosity } else { 0.0 };
        let seg = |k: usize| -> (f64, f64) {
            let rp = if k == 1 { r0 } else { JetModel::r(x, k - 1) };
            let l = (JetModel::r(x, k) - rp).norm();
            (l, model.beads.volume[k - 1] / l)
        };
        for k in 1..=n {
            if model.beads.frozen[k - 1] {
                continue;
            }
            let mk = model.beads.mass[k - 1];
            let (l, a) = seg(k);
            let next = (k < n).then(|| seg(k + 1));
            let sig = |j: usize| x[6 * n + j - 1].max(0.0);
            let mut b = BeadModes { id: model.beads.id[k - 1], inv_tau, ..Default::default() };
            if maxwell {
                let springs = a / l + next.map_or(0.0, |(l2, a2)| a2 / l2);
                b.elastic2 = 2.0 * m.elastic_modulus * springs / mk;
                b.string2 = 2.0 * (a * sig(k) / l + next.map_or(0.0, |(l2, a2)| a2 * sig(k + 1) / l2)) / mk;
            }
            let q = model.beads.charge[k - 1];
            if tm.coulomb.is_some() && q != 0.0 {
                b.coulomb2 = 2.0 * COULOMB_K * q * q / (l * l * l * mk);
            }
            if tm.drag.is_some() {
                let rp = if k == 1 { r0 } else { JetModel::r(x, k - 1) };
                let tk = (JetModel::r(x, k) - rp) / l;
                let u = (JetModel::v(x, n, k) - flow).dot(&tk);
                // The even legacy law is anti-dissipative for u < 0: physical growth, left out.
                if model.conventions.drag == DragLaw::Odd || u >= 0.0 {
                    b.drag = -1.19 * model.derived.drag_coefficient * l.powf(0.905) * u.abs().powf(0.19) / mk;
                }
            }
            if tm.surface_tension.is_some() {
                if let Some((l2, a2)) = next {
                    let s = 0.25 * (a.sqrt() + a2.sqrt()).powi(2);
                    b.surface2 = 8.0 * m.surface_tension * s / (l * l2.max(l) * mk);
                }
            }
            out.push(b);
        }
    }

    /// The explicit stiff term of this bead for `class` and its rate (1/s): the largest of
    /// the rates the scheme treats explicitly (IMEX: not the stress block; BAOAB-J: not the
    /// relaxation nor the drag, whose flows are exact). The Maxwell pair's rate is its
    /// fast root (relaxation) when overdamped and the scheme is explicit in it, its slow
    /// (viscous) root when only the relaxation is exact, and `ω_e` when underdamped.
    pub fn stiff_term(&self, class: StepClass) -> (&'static str, f64) {
        let half = 0.5 * self.inv_tau;
        let disc = half * half - self.elastic2;
        let over = disc > 0.0;
        let mut cands: Vec<(&'static str, f64)> = Vec::with_capacity(6);
        match class {
            StepClass::Imex(_) => {}
            StepClass::Baoab => cands.push(if over { ("elastic coupling (viscous)", half - disc.sqrt()) } else { ("elastic coupling", self.elastic2.sqrt()) }),
            _ => cands.push(if over { ("stress relaxation", half + disc.sqrt()) } else { ("elastic coupling", self.elastic2.sqrt()) }),
        }
        cands.push(("coulomb", self.coulomb2.sqrt()));
        if class != StepClass::Baoab {
            cands.push(("drag", -self.drag));
        }
        cands.push(("surface tension", self.surface2.sqrt()));
        cands.push(("tension string", self.string2.sqrt()));
        cands.into_iter().fold(("none", 0.0), |best, c| if c.1 > best.1 { c } else { best })
    }
}

/// Parameters of the linear modal system `(ξ, v, s)`: `ξ̇ = v`, `v̇ = −w2 ξ − a s + d v`,
/// `ṡ = b v − r s`.
#[derive(Debug, Clone, Copy)]
struct Modal {
    w2: f64,
    a: f64,
    b: f64,
    r: f64,
    d: f64,
}

impl Modal {
    fn jx(&self, x: Vector3<f64>) -> Vector3<f64> {
        Vector3::new(x[1], -self.w2 * x[0] - self.a * x[2] + self.d * x[1], self.b * x[1] - self.r * x[2])
    }

    /// One step of `class` of size `h` from `x`.
    fn step(&self, class: StepClass, h: f64, x: Vector3<f64>) -> Vector3<f64> {
        match class {
            StepClass::RungeKutta(p) => {
                let (mut y, mut term) = (x, x);
                for j in 1..=p {
                    term = self.jx(term) * (h / j as f64);
                    y += term;
                }
                y
            }
            StepClass::Legacy => {
                let f0 = self.jx(x);
                let ups = x + f0 * h;
                let fu = self.jx(ups);
                let v1 = x[1] + 0.5 * h * (f0[1] + fu[1]);
                let xi1 = x[0] + 0.5 * h * (x[1] + v1);
                let f1 = self.jx(Vector3::new(xi1, v1, x[2] + h * f0[2]));
                Vector3::new(xi1, v1, x[2] + 0.5 * h * (f0[2] + f1[2]))
            }
            StepClass::DriftImplicit(theta) => {
                // (I − θhJ) y = (I + (1−θ)hJ) x.
                let j = Matrix3::from_columns(&[self.jx(Vector3::x()), self.jx(Vector3::y()), self.jx(Vector3::z())]);
                let lhs = Matrix3::identity() - j * (theta * h);
                let rhs = (Matrix3::identity() + j * ((1.0 - theta) * h)) * x;
                lhs.lu().solve(&rhs).unwrap_or(Vector3::repeat(f64::INFINITY))
            }
            StepClass::Imex(theta) => {
                // (I − θhJ_I) y = (I + (1−θ)hJ_I) x + h J_E x.
                let ji = Matrix3::new(0.0, 1.0, 0.0, 0.0, 0.0, -self.a, 0.0, self.b, -self.r);
                let je = Matrix3::new(0.0, 0.0, 0.0, -self.w2, self.d, 0.0, 0.0, 0.0, 0.0);
                let lhs = Matrix3::identity() - ji * (theta * h);
                let rhs = (Matrix3::identity() + ji * ((1.0 - theta) * h) + je * h) * x;
                lhs.lu().solve(&rhs).unwrap_or(Vector3::repeat(f64::INFINITY))
            }
            StepClass::Baoab => {
                let s = 0.5 * h;
                let (mut xi, mut v, mut sg) = (x[0], x[1], x[2]);
                let kick = |xi: f64, sg: f64| -self.w2 * xi - self.a * sg;
                let z = -s * self.r;
                let phi1 = if z == 0.0 { 1.0 } else { z.exp_m1() / z };
                v += s * kick(xi, sg);
                xi += s * v;
                sg = z.exp() * sg + self.b * s * v * phi1;
                v *= (self.d * h).exp();
                xi += s * v;
                sg = z.exp() * sg + self.b * s * v * phi1;
                v += s * kick(xi, sg);
                Vector3::new(xi, v, sg)
            }
        }
    }

    /// `ln ρ` of the step map `Φ`: the eigenvalues of `Φ = I + M` are `1 + μ` with `μ` those
    /// of `M = Φ − I`, and `ln|1 + μ| = ½ ln(1 + 2 Re μ + |μ|²)` is evaluated without
    /// forming `|1 + μ|`, whose deviation from 1 (≈ `h/T`) would drown in round-off at small
    /// `h`. `M` is balanced by a diagonal similarity first: its entries span many orders of
    /// magnitude (`h` against `ω² h`), which costs the unbalanced eigensolver accuracy.
    fn log_growth(&self, class: StepClass, h: f64) -> f64 {
        let basis = [Vector3::x(), Vector3::y(), Vector3::z()];
        let cols = basis.map(|e| self.step(class, h, e) - e);
        let mut m = Matrix3::from_columns(&cols);
        if !m.iter().all(|v| v.is_finite()) {
            return f64::INFINITY;
        }
        for _ in 0..8 {
            for i in 0..3 {
                let (mut c, mut r) = (0.0, 0.0);
                for j in (0..3).filter(|&j| j != i) {
                    c += m[(j, i)].abs();
                    r += m[(i, j)].abs();
                }
                if c > 0.0 && r > 0.0 {
                    let f = (r / c).sqrt();
                    for j in 0..3 {
                        m[(j, i)] *= f;
                        m[(i, j)] /= f;
                    }
                }
            }
        }
        m.complex_eigenvalues().iter().map(|mu| 0.5 * (2.0 * mu.re + mu.norm_sqr()).ln_1p()).fold(f64::NEG_INFINITY, f64::max)
    }
}

/// Largest `h` of the grid `1e-12 · 2^{i/4}` up to `h_max` at which both modal maps of `b`
/// have `ρ(h) ≤ exp(h/T)`; scanning stops at the first failure; `h_max` if none fails.
fn bead_stable_step(b: &BeadModes, class: StepClass, window: f64, h_max: f64) -> f64 {
    let long = Modal { w2: b.coulomb2, a: 1.0, b: b.elastic2, r: b.inv_tau, d: b.drag };
    let trans = Modal { w2: b.surface2 + b.string2, a: 0.0, b: 0.0, r: 0.0, d: 0.0 };
    let ratio = 2f64.powf(0.25);
    let mut h = 1e-12;
    let mut last_ok = 0.0;
    while h <= h_max {
        // Slack 1e-13 in ln ρ: eigenvalue round-off of the balanced M.
        let bound = h / window + 1e-13;
        if long.log_growth(class, h) > bound || trans.log_growth(class, h) > bound {
            return last_ok;
        }
        last_ok = h;
        h *= ratio;
    }
    h_max
}

/// The estimate over all beads: `(h, index into modes)` of the most limiting bead, `h`
/// capped at `h_max` (then no bead limits it below `h_max`).
pub fn stable_step(modes: &[BeadModes], class: StepClass, window: f64, h_max: f64) -> (f64, Option<usize>) {
    let mut best = (h_max, None);
    for (i, b) in modes.iter().enumerate() {
        // Only a step below the current best can lower it.
        let h = bead_stable_step(b, class, window, best.0);
        if h < best.0 {
            best = (h, Some(i));
        }
    }
    best
}

/// Why a run stopped.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Diagnosis {
    /// End of the step at which the guard stopped the run (s).
    pub t: f64,
    /// `non-finite position|velocity|stress` or `energy above cap`.
    pub reason: String,
    /// Permanent id of the bead where it happened.
    pub bead_id: u64,
    /// Largest force term at that bead in the last finite state (the step's start).
    pub force_term: &'static str,
    /// Its magnitude (N).
    pub force_n: f64,
    /// Estimated stable step (s), module docs; `NaN` if there was no healthy snapshot.
    pub h_stable: f64,
    /// Bead limiting the estimate.
    pub limiting_bead_id: Option<u64>,
    /// The explicit stiff term at that bead and its rate (1/s).
    pub stiff_term: &'static str,
    /// Its rate (1/s).
    pub stiff_rate: f64,
    /// Time of the healthy snapshot the estimate comes from (s).
    pub estimate_t: f64,
}

/// The per-step guard; see the module docs.
#[derive(Debug)]
pub struct Guard {
    cfg: GuardConfig,
    class: StepClass,
    dt: f64,
    steps: u64,
    snap: Vec<BeadModes>,
    snap_t: f64,
    snap_n: Option<usize>,
    max_veq: f64,
    diagnosis: Option<Diagnosis>,
}


impl Guard {
    /// A guard for a run of `scheme` at step `dt`.
    pub fn new(scheme: SchemeName, dt: f64, cfg: GuardConfig) -> Self {
        Guard { cfg, class: scheme.step_class(), dt, steps: 0, snap: Vec::new(), snap_t: f64::NAN, snap_n: None, max_veq: 0.0, diagnosis: None }
    }

    /// The largest speed equivalent `v_eq` seen over the run (m/s).
    pub fn max_speed_equivalent(&self) -> f64 {
        self.max_veq
    }

    /// The diagnosis, if the guard stopped the run.
    pub fn diagnosis(&self) -> Option<&Diagnosis> {
        self.diagnosis.as_ref()
    }

    /// Steps checked.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The stable-step estimate (s) from the newest healthy snapshot, capped at `h_max`, with
    /// the limiting bead's id and its explicit stiff term and rate; `None` without a snapshot.
    /// For a run that ended stable this says how
    /// conservative the estimate is.
    pub fn estimate(&self, h_max: f64) -> Option<(f64, Option<u64>, &'static str, f64)> {
        let c = self.class;
        self.snap_n?;
        let (h, i) = stable_step(&self.snap, c, self.cfg.window, h_max);
        let b = i.map(|i| self.snap[i]);
        let st = b.map_or(("none", 0.0), |b| b.stiff_term(c));
        Some((h, b.map(|b| b.id), st.0, st.1))
    }

    /// Check the step `[t0, t1]` from `x0` to `x1` (same bead set: before the events).
    pub fn check(&mut self, model: &JetModel, t0: f64, t1: f64, x0: &[f64], x1: &[f64]) -> Result<()> {
        self.steps += 1;
        let n = model.n();
        let g_rho = model.material.elastic_modulus * model.material.density;
        let mut worst = (0.0f64, 0usize);
        let mut nonfinite: Option<usize> = None;
        for k in 1..=n {
            if model.beads.frozen[k - 1] {
                continue;
            }
            let idx = [3 * (k - 1), 3 * (k - 1) + 1, 3 * (k - 1) + 2, 3 * n + 3 * (k - 1), 3 * n + 3 * (k - 1) + 1, 3 * n + 3 * (k - 1) + 2, 6 * n + k - 1];
            if let Some(&i) = idx.iter().find(|&&i| !x1[i].is_finite()) {
                nonfinite = Some(i);
                worst = (f64::INFINITY, k);
                break;
            }
            let v2 = JetModel::v(x1, n, k).norm_squared();
            let s = x1[6 * n + k - 1];
            let veq = v2.max(s * s / g_rho).sqrt();
            if veq > worst.0 {
                worst = (veq, k);
            }
        }
        self.max_veq = self.max_veq.max(worst.0);
        if nonfinite.is_none() && worst.0 <= self.cfg.v_cap {
            let fresh = self.snap_n != Some(n) || self.steps % self.cfg.snapshot_every.max(1) == 0;
            if fresh && worst.0 <= self.cfg.healthy_v.unwrap_or(0.1 * self.cfg.v_cap) {
                BeadModes::collect(model, t1, x1, &mut self.snap);
                self.snap_t = t1;
                self.snap_n = Some(n);
            }
            return Ok(());
        }
        let focus = self.cfg.focus.filter(|_| nonfinite.is_some()).and_then(|id| model.beads.id.iter().position(|&b| b == id));
        let k = focus.map_or(worst.1, |i| i + 1);
        let reason = match nonfinite {
            Some(i) if i < 3 * n => "non-finite position",
            Some(i) if i < 6 * n => "non-finite velocity",
            Some(_) => "non-finite stress",
            None => "energy above cap",
        };
        let d = self.diagnose(model, t0, t1, x0, k, reason);
        let msg = format!(
            "guard stopped the run at t = {:e} s: {} at bead id {} (largest force there: {}); estimated stable step {:e} s",
            d.t, d.reason, d.bead_id, d.force_term, d.h_stable
        );
        self.diagnosis = Some(d);
        Err(Error::invalid("run", format!("{} at h = {:e} s", model.name, self.dt), msg))
    }

    fn diagnose(&self, model: &JetModel, t0: f64, t1: f64, x0: &[f64], k: usize, reason: &str) -> Diagnosis {
        let n = model.n();
        // The largest force at bead k in the step's starting state (allocates once, at the stop).
        let mut buf = vec![0.0; 7 * n];
        let mk = model.beads.mass[k - 1];
        let mut force = ("none", 0.0);
        for (i, name) in Terms::NAMES.iter().enumerate() {
            model.drift_with(t0, x0, &mut buf, TermMask::only(i));
            let o = 3 * n + 3 * (k - 1);
            let f = mk * (buf[o].powi(2) + buf[o + 1].powi(2) + buf[o + 2].powi(2)).sqrt();
            if f.is_finite() && f > force.1 || (!f.is_finite() && force.1.is_finite()) {
                force = (name, f);
            }
        }
        let (h_stable, lim, stiff, estimate_t) = match self.estimate(1.0) {
            Some((h, id, term, rate)) => (h, id, (term, rate), self.snap_t),
            None => (f64::NAN, None, ("none", 0.0), f64::NAN),
        };
        Diagnosis {
            t: t1,
            reason: reason.to_string(),
            bead_id: model.beads.id[k - 1],
            force_term: force.0,
            force_n: force.1,
            h_stable,
            limiting_bead_id: lim,
            stiff_term: stiff.0,
            stiff_rate: stiff.1,
            estimate_t,
        }
    }
}

/// How a guarded run ended ([`guarded`]).
#[derive(Debug, Clone, Default)]
pub struct Outcome {
    /// `stable`, `stopped` (by the guard, with [`Outcome::diagnosis`]), `error` (any other
    /// error, in [`Outcome::message`]) or `panic` (caught; a bug).
    pub status: &'static str,
    /// Steps checked.
    pub steps: u64,
    /// Largest speed equivalent `v_eq` seen (m/s).
    pub max_veq: f64,
    /// The guard's diagnosis of a stopped run.
    pub diagnosis: Option<Diagnosis>,
    /// The stable-step estimate of a stable run: `(h, limiting bead id, stiff term, rate)`.
    pub estimate: Option<(f64, Option<u64>, &'static str, f64)>,
    /// Error or panic message.
    pub message: String,
    /// Wall time (s).
    pub wall: f64,
}

/// Run `scheme` on `scene` (noise, events and everything else as the scene says) at `dt` to
/// `until` under a [`Guard`] with speed cap `v_cap`; a panic is caught and reported as the
/// status `panic`, so one bad case cannot hide the others.
pub fn guarded(scene: &crate::jet::scene::Scene, scheme: SchemeName, dt: f64, until: f64, v_cap: f64) -> Outcome {
    use crate::jet::run::{RunConfig, run_guarded};
    let start = std::time::Instant::now();
    let res = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let mut cfg = RunConfig::from_scene(scene, Some(&scheme.to_string()), Some(dt), Some(&until.to_string()), None)?;
        cfg.print_every = until;
        let mut guard = Guard::new(scheme, dt, GuardConfig { v_cap, window: until, ..GuardConfig::default() });
        let r = run_guarded(scene, &cfg, &mut |m, t0, t1, x0, x1| guard.check(m, t0, t1, x0, x1));
        Ok::<_, Error>((r, guard))
    }));
    let mut o = Outcome::default();
    match res {
        Err(p) => {
            o.status = "panic";
            o.message = p.downcast_ref::<String>().cloned().or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string())).unwrap_or_default();
        }
        Ok(Err(e)) => {
            o.status = "error";
            o.message = e.to_string();
        }
        Ok(Ok((r, guard))) => {
            o.steps = guard.steps();
            o.max_veq = guard.max_speed_equivalent();
            match (r, guard.diagnosis()) {
                (Ok(_), _) => {
                    o.status = "stable";
                    o.estimate = guard.estimate(1.0);
                }
                (Err(e), Some(d)) => {
                    o.status = "stopped";
                    o.diagnosis = Some(d.clone());
                    o.message = e.to_string();
                }
                (Err(e), None) => {
                    o.status = "error";
                    o.message = e.to_string();
                }
            }
        }
    }
    o.wall = start.elapsed().as_secs_f64();
    o
}

/// Add the diagnosis to an undiagnosed [`Error::NonFinite`] of the run `cfg` on `scene`:
/// the run is repeated to the failing step under a [`Guard`] (same scheme, step, seed and
/// Brownian path, so the same states; the guard sees each step's start), which names the
/// largest force term at the bead in the last finite state and estimates a stable step from
/// the last healthy snapshot. Any other error, or a re-run that does not fail the same way,
/// is returned unchanged. Costs one more run up to the failure.
pub fn diagnose_failure(scene: &crate::jet::scene::Scene, cfg: &crate::jet::run::RunConfig, e: Error) -> Error {
    use crate::jet::run::{Stop, run_guarded};
    let Error::NonFinite { trajectory, t, h, step, bead, block, value, diagnosis: None } = e else { return e };
    let mut c = cfg.clone();
    c.stop = Stop::Time(t);
    c.series_file = None;
    c.impacts_file = None;
    // Stop only where the run failed (no speed cap), but estimate the stable step from states
    // as healthy as the extreme suite's (its default cap's tenth).
    let healthy_v = Some(0.1 * GuardConfig::default().v_cap);
    let gc = GuardConfig { v_cap: f64::INFINITY, window: t, focus: Some(bead), healthy_v, ..GuardConfig::default() };
    let mut guard = Guard::new(cfg.scheme, cfg.dt, gc);
    let rerun = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run_guarded(scene, &c, &mut |m, t0, t1, x0, x1| guard.check(m, t0, t1, x0, x1))));
    let diagnosis = match (rerun, guard.diagnosis()) {
        (Ok(Err(_)), Some(d)) if d.bead_id == bead => {
            Some(crate::error::FailureDiagnosis { term: d.force_term, force_n: d.force_n, stable_h: d.h_stable })
        }
        _ => None,
    };
    Error::NonFinite { trajectory, t, h, step, bead, block, value, diagnosis }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn relax_only(inv_tau: f64) -> BeadModes {
        BeadModes { inv_tau, ..Default::default() }
    }

    /// Pure relaxation (the (v, s) pair with ω_e = 0 has roots 0 and −1/τ): EM and RK2 are
    /// stable for h/τ ≤ 2, RK3 for h/τ ≤ 2.51 (methods.md §1.5); IMEX and BAOAB-J always.
    /// The grid has ratio 2^{1/4}, so the estimate lies within one grid factor below.
    #[test]
    fn relaxation_limits_match_the_real_axis_intervals() {
        let b = relax_only(1e8);
        let w = 1.0; // long window: the bound exp(h/T) is 1 to round-off
        for (class, limit) in [(StepClass::RungeKutta(1), 2e-8), (StepClass::RungeKutta(2), 2e-8), (StepClass::RungeKutta(3), 2.5127e-8)] {
            let (h, _) = stable_step(&[b], class, w, 1.0);
            assert!(h <= limit && h > limit / 2f64.powf(0.25), "{class:?}: {h:e} vs {limit:e}");
        }
        for class in [StepClass::Imex(1.0), StepClass::Imex(0.5), StepClass::Baoab] {
            assert_eq!(stable_step(&[b], class, w, 1e-2).0, 1e-2, "{class:?}");
        }
    }

    /// An undamped oscillator under EM grows by √(1+h²ω²) per step; the window criterion
    /// `(T/h) ln ρ ≤ 1` gives `h ≤ 2/(ω² T)` to leading order.
    #[test]
    fn undamped_mode_under_em_follows_the_window_rule() {
        let b = BeadModes { surface2: 1e8, ..Default::default() };
        let t = 1e-3;
        let (h, _) = stable_step(&[b], StepClass::RungeKutta(1), t, 1.0);
        let want = 2.0 / (1e8 * t);
        assert!(h <= want * 1.01 && h > want / 2f64.powf(0.25) / 1.01, "{h:e} vs {want:e}");
    }
}
