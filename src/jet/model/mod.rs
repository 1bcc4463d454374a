//! The jet as an SDE: state layout, the geometry pass, the force terms and the drift
//! (`../shared/spec/model.md` §4.3–§4.6; methods.md §0.2).
//!
//! # Indexing and state
//! Bead 0 is the nozzle point (prescribed, not in the state); jet beads `k = 1..N` run from
//! the nozzle outward, so `k = N` is the leading bead nearest the collector. Segment `k`
//! joins beads `k−1` and `k` and carries the stress `σ_k`; its tangent
//! `t_k = (r_k − r_{k−1})/l_k` points downstream (JETSPIN's `t`, the paper's `t_{i−1}`).
//! The flat state is `[r_1 … r_N | v_1 … v_N | σ_1 … σ_N]` with per-bead `(x, y, z)` triples,
//! dimension `7N`. Every bead carries a permanent id, which keys its noise.
//!
//! # Terms
//! Each present scene table adds one term ([`forces`]: one type per term, in its own file,
//! and [`Terms`], one slot per term built from the scene); absent terms are never evaluated.
//! Per free bead:
//! gravity `m g x̂`; field `q (V₀/h) x̂`; Coulomb (direct sum over non-frozen beads, the
//! nozzle point with charge `q*`, and the pending bead with its ramped charge);
//! viscoelastic `−A_k σ_k t_k + A_{k+1} σ_{k+1} t_{k+1}` (`σ → max(σ, 0)` under tension-only);
//! surface tension `α κ_k S_k ĉ_k`; drag along `−t_k`; lift `−ρ_a S_k L κ_k u_k² ĉ_k`; the
//! additive random force on the velocities. `κ_k`, `ĉ_k` are the circumcircle curvature and
//! the unit vector to its centre through (upstream point, bead k, bead k+1), `S_k` the mean
//! cross-section `(√A_k + √A_{k+1})²/4`; the leading bead has no curvature terms and only its
//! upstream element. Frozen beads have zero derivatives and no charge in the Coulomb sum.
//!
//! # Stress (model.md §4.6), for every non-frozen bead
//! * Maxwell: `σ̇_k = G l̇_k/l_k − σ_k/τ`, `τ = μ/G`.
//! * Kelvin–Voigt: `σ̇_k = G l̇_k/l_k + μ l̈_k/l_k` with `l̈_k ≈ (a_k − a_{k−1})·t_k`, the
//!   accelerations of the *same* drift evaluation (computed first; explicit, as JETSPIN).
//!   The sign is `+`, as JETSPIN's code (and manual eq. 2.7); the manual's eq. 2.28 has `−`
//!   (model.md §5 row 15). `(a_k − a_{k−1})·t_k` is `l̈` without the transverse term
//!   `(|v_k − v_{k−1}|² − l̇_k²)/l_k`, again as JETSPIN; it is exact for motion along the
//!   segment. The law is the rate form of `σ = G ε + μ ε̇` with the reference length updated
//!   to the current `l` (`dσ = G dl/l + μ dl̇/l`); it is *not* the derivative of the Hencky
//!   form `σ = G ln(l/l₀) + μ l̇/l`, from which it differs by `μ (l̇/l)²`.
//!
//! # Imposed stretch (methods.md T7)
//! With `[imposed_stretch] strain_rate_s = ε̇` the model is one segment from the nozzle
//! point at rest at the origin to bead 1, whose motion is prescribed: the drift gives
//! `ṙ = v`, `v̇ = ε̇² r` (no force is evaluated), started on the eigenvector
//! `r = l_step x̂`, `v = ε̇ l_step x̂`, so `r(t) = l_step e^{ε̇t} x̂`; a Runge–Kutta step maps
//! an eigenvector of a linear system to a multiple of itself, so `l̇/l = ε̇` and
//! `l̈/l = ε̇²` hold in the integrated state to round-off, and the stress equation the scheme
//! integrates is exactly `σ̇ = G ε̇ − σ/τ` (Maxwell) or `σ̇ = G ε̇ + μ ε̇²` (Kelvin–Voigt),
//! through the same geometry and stress code as the jet.

use std::sync::Mutex;

use nalgebra::Vector3;

use super::coulomb::{Coulomb, Kernel};
use super::mts::{MtsState, MultipleStep, Stage};
use super::params::{
    Air, Conventions, CoulombLaw, Derived, DragLaw, Material, NozzleVelocity, TensionOnly,
};
use super::scene::{Scene, StressModel};
use crate::error::{Error, Result};
use crate::sde::{ConstantNoise, KineticSplit, NoiseGroups, Sde};

/// The name of JETSPIN's scheme ([`super::legacy`], whose metadata spells it with this
/// constant): the only scheme that runs with Coulomb multiple time stepping.
pub const LEGACY_NAME: &str = "legacy-jetspin";

type V3 = Vector3<f64>;

mod drift;
pub mod forces;
mod kinetic;

pub use forces::Terms;
pub(crate) use forces::TermMask;

pub use kinetic::{drag_flow_speed, maxwell_exponential};

/// The prescribed nozzle point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Nozzle {
    /// Angular frequency ω (rad/s).
    pub omega: f64,
    /// Amplitude A (m).
    pub amplitude: f64,
    /// Phase φ (rad).
    pub phase: f64,
    /// `v_x` of the nozzle point (the launch speed `v_s`).
    pub vx: f64,
    /// Velocity convention.
    pub velocity: NozzleVelocity,
}

impl Nozzle {
    /// Position `(0, A cos(ωt+φ), A sin(ωt+φ))`.
    pub fn position(&self, t: f64) -> V3 {
        let th = self.omega * t + self.phase;
        V3::new(0.0, self.amplitude * th.cos(), self.amplitude * th.sin())
    }

    /// Velocity: the exact derivative, or JETSPIN's (exact plus the constant offset
    /// `ωA(sin φ, −cos φ)` its ODE start from rest in y, z leaves).
    pub fn velocity(&self, t: f64) -> V3 {
        let th = self.omega * t + self.phase;
        let wa = self.omega * self.amplitude;
        let mut v = V3::new(self.vx, -wa * th.sin(), wa * th.cos());
        if self.velocity == NozzleVelocity::JetspinOffset {
            v.y += wa * self.phase.sin();
            v.z -= wa * self.phase.cos();
        }
        v
    }

    /// The time derivative of [`Nozzle::position`], `(0, −ωA sin(ωt+φ), ωA cos(ωt+φ))`. The
    /// model's [`Nozzle::velocity`] differs from it by a constant: `v_s` along x (material
    /// leaves the fixed nozzle at the launch speed) and JETSPIN's offset in (y, z).
    pub fn path_velocity(&self, t: f64) -> V3 {
        let th = self.omega * t + self.phase;
        let wa = self.omega * self.amplitude;
        V3::new(0.0, -wa * th.sin(), wa * th.cos())
    }

    /// Acceleration `(0, −ω² y, −ω² z)`, the same under both velocity conventions (the
    /// JETSPIN offset is constant); the upstream `a` of segment 1 in the Kelvin–Voigt `l̈`.
    pub fn acceleration(&self, t: f64) -> V3 {
        -self.position(t) * (self.omega * self.omega)
    }
}

/// Bead arrays (structure of arrays), jet beads `1..=N` at positions `0..N`.
#[derive(Debug, Clone, Default)]
pub struct Beads {
    /// Permanent ids.
    pub id: Vec<u64>,
    /// Masses (kg).
    pub mass: Vec<f64>,
    /// Charges (C).
    pub charge: Vec<f64>,
    /// Volumes (m³).
    pub volume: Vec<f64>,
    /// Frozen at the collector.
    pub frozen: Vec<bool>,
}

impl Beads {
    /// Number of jet beads.
    pub fn len(&self) -> usize {
        self.id.len()
    }

    /// No beads.
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }
}

/// A bead created at the nozzle but not yet released (model.md §4.8).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pending {
    /// Its permanent id.
    pub id: u64,
}

/// Per-evaluation scratch (geometry and Coulomb arrays), reused across evaluations.
#[derive(Debug, Default)]
struct Scratch {
    len: Vec<f64>,
    /// `1/l` per segment (the geometry pass's one division, reused by the stress rate).
    ilen: Vec<f64>,
    /// `ln l` per segment when the drag is present (its power law reads it once per velocity
    /// state; `a±` share one geometry pass, so it is computed once for both).
    lnlen: Vec<f64>,
    /// Per bead, the tangential air speed `u` and then the drag magnitude (velocity part).
    du: Vec<f64>,
    dmag: Vec<f64>,
    tan: Vec<V3>,
    ldot: Vec<f64>,
    area: Vec<f64>,
    /// `√area` per segment: read twice per bead (mean area) and for the radius.
    sarea: Vec<f64>,
    kappa_c: Vec<V3>,
    /// Per bead, the sum of the velocity-independent forces (`JetModel::position_part`).
    fpos: Vec<V3>,
    cx: Vec<f64>,
    cy: Vec<f64>,
    cz: Vec<f64>,
    cq: Vec<f64>,
    ca: Vec<f64>,
    fx: Vec<f64>,
    fy: Vec<f64>,
    fz: Vec<f64>,
}

/// Grow `v` to `len` entries of `fill` (never shrink: a later growth back would allocate
/// inside a step).
fn grow_to<T: Clone>(v: &mut Vec<T>, len: usize, fill: T) {
    if v.len() < len {
        v.resize(len, fill);
    }
}

impl Scratch {
    /// Grow the per-segment arrays to `len` entries.
    fn grow_segments(&mut self, len: usize) {
        for v in [&mut self.len, &mut self.ilen, &mut self.lnlen, &mut self.du, &mut self.dmag, &mut self.ldot, &mut self.area, &mut self.sarea] {
            grow_to(v, len, 0.0);
        }
        for v in [&mut self.tan, &mut self.kappa_c, &mut self.fpos] {
            grow_to(v, len, V3::zeros());
        }
    }

    /// Grow the Coulomb point and force buffers to `len` points.
    fn grow_coulomb(&mut self, len: usize) {
        for v in [&mut self.cx, &mut self.cy, &mut self.cz, &mut self.cq, &mut self.ca, &mut self.fx, &mut self.fy, &mut self.fz] {
            grow_to(v, len, 0.0);
        }
    }
}

/// The electrospinning jet.
#[derive(Debug)]
pub struct JetModel {
    /// Scene name.
    pub name: String,
    /// Material (SI).
    pub material: Material,
    /// Air, if any.
    pub air: Option<Air>,
    /// Derived quantities.
    pub derived: Derived,
    /// Conventions.
    pub conventions: Conventions,
    /// Terms.
    pub terms: Terms,
    /// Collector distance `h` (m).
    pub collector: f64,
    /// Nozzle point.
    pub nozzle: Nozzle,
    /// Jet beads.
    pub beads: Beads,
    /// Pending bead.
    pub pending: Option<Pending>,
    /// Next permanent id.
    pub next_id: u64,
    /// Tension-only clipping in force.
    clip: bool,
    /// Imposed strain rate ε̇ (1/s) of the prescribed single element, if any.
    stretch: Option<f64>,
    coulomb: Coulomb,
    /// `[forces.coulomb.multiple_step]`: Coulomb multiple time stepping, read by
    /// `legacy-jetspin` ([`super::mts`]); other schemes refuse a scene that has it.
    pub multiple_step: Option<MultipleStep>,
    noise: ConstantNoise,
    groups: NoiseGroups,
    scratch: Mutex<Scratch>,
    /// Full drift for [`JetModel::stress_rate`] under Kelvin–Voigt (it needs the
    /// accelerations); a separate lock from `scratch`, which the drift takes.
    kv_drift: Mutex<Vec<f64>>,
    /// Lift midpoint of the kinetic split's D flow: the half-step state and the lift
    /// acceleration, `2·7N` (a separate lock from `scratch`, which the drift takes).
    split: Mutex<Vec<f64>>,
    /// Incremented by every [`JetModel::rebuild_noise`], so a scheme that caches the noise
    /// coefficients can tell they changed.
    noise_generation: u64,
}

/// Draw the nozzle phase when the scene does not fix it: `φ = 2π U`, `U` from the keyed
/// stream of (seed, trajectory), so every trajectory of an ensemble has its own phase and a
/// trajectory's phase does not depend on the worker (reported in the run's result).
pub fn phase_from_seed(seed: u64, trajectory: u64) -> f64 {
    use crate::brownian::rng::{KeyedRng, combine, trajectory_key};
    use rand_core::Rng;
    let mut r = KeyedRng::new(combine(trajectory_key(seed, trajectory), 0x5048_4153_45)); // "PHASE"
    2.0 * std::f64::consts::PI * ((r.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
}

impl JetModel {
    /// Build the model of `scene` for trajectory `trajectory` of `seed` with its initial state
    /// (JETSPIN's `points 1`: one bead at `(l_step, 0, 0)` moving at `v_s x̂`, stress σ₀).
    /// Returns the model and the state.
    pub fn from_scene(scene: &Scene, seed: u64, trajectory: u64) -> Result<(Self, Vec<f64>)> {
        let m = scene.material;
        let derived = Derived::new(&m, scene.air.as_ref());
        let f = &scene.spec.forces;
        let noise = match &f.noise {
            None => None,
            Some(n) => Some(match (n.intensity_m2_s3, n.jetspin_amplitude) {
                (Some(d), _) => d,
                (None, Some(a)) => derived.jetspin_noise_intensity(a),
                // Scene::parse refuses this; a scene edited in code is refused here.
                (None, None) => {
                    return Err(Error::Scene {
                        file: scene.file.clone(),
                        key: "forces.noise".into(),
                        reason: "give intensity_m2_s3 or jetspin_amplitude (the table has neither)".into(),
                    });
                }
            }),
        };
        let terms = Terms::from_scene(scene, &derived, noise);
        // Scene::parse checked these already; repeated for scenes edited in code.
        scene.check_combinations()?;
        let stretch = scene.spec.imposed_stretch.as_ref().map(|s| s.strain_rate_s);
        let nozzle = match &scene.spec.perturbation {
            Some(p) => Nozzle {
                omega: p.frequency_rad_s,
                amplitude: p.amplitude_m,
                phase: p.phase_rad.unwrap_or_else(|| phase_from_seed(seed, trajectory)),
                vx: m.nozzle_velocity,
                velocity: scene.conventions.nozzle_velocity,
            },
            None => Nozzle {
                omega: 0.0,
                amplitude: 0.0,
                phase: 0.0,
                vx: m.nozzle_velocity,
                velocity: scene.conventions.nozzle_velocity,
            },
        };
        let clip = match scene.conventions.tension_only {
            TensionOnly::Never => false,
            TensionOnly::WithAir => terms.drag.is_some(),
            TensionOnly::Always => true,
        };
        let law = scene.conventions.coulomb;
        let mut model = JetModel {
            name: scene.spec.name.clone(),
            material: m,
            air: scene.air,
            derived,
            conventions: scene.conventions,
            terms,
            collector: scene.spec.setup.collector_distance_m,
            nozzle,
            beads: Beads::default(),
            pending: None,
            next_id: 0,
            clip,
            stretch,
            coulomb: match f.coulomb.as_ref().and_then(|c| c.barnes_hut_theta()) {
                None => Coulomb::new(law, Kernel::best()),
                // Scene::parse checked θ and the law; repeated for scenes edited in code.
                Some(theta) => Coulomb::new(law, Kernel::best()).with_far_field(theta)?,
            },
            multiple_step: f.coulomb.as_ref().and_then(|c| c.multiple_step),
            noise: ConstantNoise::none(),
            groups: NoiseGroups { groups: vec![] },
            scratch: Mutex::new(Scratch::default()),
            kv_drift: Mutex::new(Vec::new()),
            split: Mutex::new(Vec::new()),
            noise_generation: 0,
        };
        let id = model.take_id();
        model.push_bead_front(id);
        model.rebuild_noise();
        let mut x = vec![0.0; 7];
        x[0] = m.segment_length;
        // Imposed stretch: on the growing eigenvector v = ε̇ r (see the module docs).
        x[3] = stretch.map_or(m.nozzle_velocity, |e| e * m.segment_length);
        x[6] = m.nozzle_stress;
        Ok((model, x))
    }

    /// The model of `scene` with `n` standard beads already released, on a straight line along
    /// +x at `l_step` spacing from the nozzle, at rest, unstressed (for tests, benches and
    /// studies that need a chain without running the insertions). Bead `k` gets id `n − k`,
    /// so ids grow downstream as after real insertions.
    pub fn with_beads(scene: &Scene, seed: u64, trajectory: u64, n: usize) -> Result<(Self, Vec<f64>)> {
        if n == 0 {
            return Err(Error::invalid("beads", 0, "need at least one bead"));
        }
        if scene.spec.imposed_stretch.is_some() {
            // The prescribed element is its own initial state (on the stretching eigenvector).
            if n != 1 {
                return Err(Error::invalid("beads", n, "an imposed-stretch scene is a single element (one bead)"));
            }
            return Self::from_scene(scene, seed, trajectory);
        }
        let (mut model, _) = Self::from_scene(scene, seed, trajectory)?;
        model.beads = Beads::default();
        model.next_id = 0;
        for _ in 0..n {
            let id = model.take_id();
            model.push_bead_front(id);
        }
        model.rebuild_noise();
        let mut x = vec![0.0; 7 * n];
        for k in 1..=n {
            x[3 * (k - 1)] = k as f64 * model.material.segment_length;
        }
        Ok((model, x))
    }

    /// A fresh permanent id.
    pub fn take_id(&mut self) -> u64 {
        let id = self.next_id;
        self.next_id += 1;
        id
    }

    /// Insert a standard bead at index 1 (next to the nozzle) in the bead arrays.
    pub(crate) fn push_bead_front(&mut self, id: u64) {
        let d = &self.derived;
        self.beads.id.insert(0, id);
        self.beads.mass.insert(0, d.mass);
        self.beads.charge.insert(0, d.charge);
        self.beads.volume.insert(0, d.volume);
        self.beads.frozen.insert(0, false);
    }

    /// Rebuild the diffusion (after a change of the bead set or of a frozen flag): noise on the
    /// three velocity components of every non-frozen bead, `√(2 D_v m*/m_k)`, keyed by id; and
    /// the three axis groups for grouped Platen. Also sizes the drift's scratch for the new
    /// bead count (and a pending bead), so that the drift itself never allocates.
    pub fn rebuild_noise(&mut self) {
        let n = self.beads.len();
        self.noise_generation += 1;
        self.size_scratch(n);
        match self.terms.noise {
            None => {
                self.noise = ConstantNoise::none();
                self.groups = NoiseGroups { groups: vec![] };
            }
            Some(dv) => {
                let rows: Vec<usize> = (0..3 * n).map(|j| 3 * n + j).collect();
                let vals: Vec<f64> = (0..3 * n)
                    .map(|j| {
                        let k = j / 3;
                        if self.beads.frozen[k] { 0.0 } else { (2.0 * dv * self.derived.mass / self.beads.mass[k]).sqrt() }
                    })
                    .collect();
                self.noise = ConstantNoise::on_components(&rows, &vals);
                self.groups = NoiseGroups {
                    groups: (0..3).map(|g| (0..n).map(|k| 3 * k + g).collect()).collect(),
                };
            }
        }
    }

    /// A counter that changes whenever the diffusion is rebuilt ([`JetModel::rebuild_noise`]).
    pub fn noise_generation(&self) -> u64 {
        self.noise_generation
    }

    /// Grow the scratch arrays to `n` beads plus the nozzle and a pending bead (never shrink:
    /// a later growth back would allocate inside a step).
    fn size_scratch(&mut self, n: usize) {
        let kv = self.terms.stress_law() == Some(StressModel::KelvinVoigt);
        let coulomb = self.terms.coulomb.is_some();
        let s = self.scratch.get_mut().unwrap_or_else(|p| p.into_inner());
        s.grow_segments(n + 2);
        if coulomb {
            s.grow_coulomb(n + 2);
            // The symmetric kernel's per-block force buffers, for the same n + 2 points.
            self.coulomb.reserve(n + 2);
        }
        if kv {
            let b = self.kv_drift.get_mut().unwrap_or_else(|p| p.into_inner());
            grow_to(b, 7 * n, 0.0);
        }
        if self.terms.lift.is_some() {
            grow_to(self.split.get_mut().unwrap_or_else(|p| p.into_inner()), 14 * n, 0.0);
        }
    }

    /// The Barnes–Hut opening angle when the scene selects the Coulomb far field
    /// (`[forces.coulomb] far_field = "barnes-hut"`); `None` for the exact direct sum.
    pub fn coulomb_far_field_theta(&self) -> Option<f64> {
        self.coulomb.far_field_theta()
    }

    /// Number of jet beads.
    pub fn n(&self) -> usize {
        self.beads.len()
    }

    /// The imposed strain rate ε̇ (1/s) when the scene prescribes a single stretched element.
    pub fn imposed_strain_rate(&self) -> Option<f64> {
        self.stretch
    }

    /// Whether the viscoelastic force transmits only tension (`σ → max(σ, 0)`) in this
    /// scene (its convention set and terms).
    pub fn tension_only(&self) -> bool {
        self.clip
    }

    /// Position of the pending bead given bead 1's position and the nozzle's.
    pub fn pending_position(&self, r0: V3, r1: V3) -> V3 {
        let d = r1 - r0;
        let l = d.norm();
        if l > 0.0 { r0 + d * (self.material.segment_length / l) } else { r0 }
    }

    /// Charge ramp of the pending bead, `f_cut(d) = ½ − ½cos(π(d − 1.5 l)/(0.5 l))` on
    /// `1.5 ≤ d/l < 2` (0 below, 1 above), `d = |r_1 − r_0|`.
    pub fn charge_ramp(&self, d: f64) -> f64 {
        let l = self.material.segment_length;
        if d < 1.5 * l {
            0.0
        } else if d >= 2.0 * l {
            1.0
        } else {
            0.5 - 0.5 * (std::f64::consts::PI * (d - 1.5 * l) / (0.5 * l)).cos()
        }
    }

    /// `r_k` from the flat state (k = 1..N).
    #[inline]
    pub fn r(x: &[f64], k: usize) -> V3 {
        V3::new(x[3 * (k - 1)], x[3 * (k - 1) + 1], x[3 * (k - 1) + 2])
    }

    /// `v_k` from the flat state.
    #[inline]
    pub fn v(x: &[f64], n: usize, k: usize) -> V3 {
        let o = 3 * n + 3 * (k - 1);
        V3::new(x[o], x[o + 1], x[o + 2])
    }

    /// Circumcircle curvature vector `κ ĉ` at `p2` through `(p1, p2, p3)` (model.md §4.3);
    /// zero for collinear or degenerate points.
    pub fn curvature(p1: V3, p2: V3, p3: V3) -> (f64, V3) {
        let d3 = p3 - p2;
        let a = d3.norm();
        if !(a > 0.0) {
            return (0.0, V3::zeros());
        }
        let e1 = d3 / a;
        let w = p1 - p2;
        let b = w.dot(&e1);
        let perp = w - e1 * b;
        let pn = perp.norm();
        // Collinear to round-off: the perpendicular part is noise, and its direction would
        // give a spurious curvature. κ ≈ 2·pn/|w|² there, so treating it as 0 is continuous.
        if !(pn > 1e-12 * w.norm()) {
            return (0.0, V3::zeros());
        }
        let e2 = perp / pn;
        let c = w.dot(&e2);
        if c == 0.0 {
            return (0.0, V3::zeros());
        }
        let centre = p2 + e1 * (a / 2.0) + e2 * ((b * b + c * c - a * b) / (2.0 * c));
        let to = centre - p2;
        let rad = to.norm();
        if !(rad > 0.0) || !rad.is_finite() {
            return (0.0, V3::zeros());
        }
        (1.0 / rad, to / rad)
    }

    /// The same `κ ĉ` as [`JetModel::curvature`]`(p1, p2, p3)` (curvature times the unit vector),
    /// without square roots or the centre. With `a = p1 − p2` and `b = p3 − p2`, the centre is
    /// `p2 + c`, `c = (|a|² b − |b|² a) × (a × b) / (2 |a × b|²)`, and the radius
    /// `R = |c| = |a| |b| |a − b| / (2 |a × b|)`, so
    ///
    /// `κ ĉ = c / R² = 2 (|a|² b − |b|² a) × (a × b) / (|a|² |b|² |a − b|²)`,
    ///
    /// symmetric in `a ↔ b`. Zero where `curvature` gives zero: coincident points and
    /// collinear to round-off, `|a × b| ≤ 1e-12 |a| |b|` (its `|a_⊥| ≤ 1e-12 |a|`, squared).
    /// One division instead of three square roots and a division (the drift's curvature).
    #[inline]
    pub fn curvature_vector(p1: V3, p2: V3, p3: V3) -> V3 {
        let (a, b) = (p1 - p2, p3 - p2);
        let (a2, b2) = (a.norm_squared(), b.norm_squared());
        let n = a.cross(&b);
        let n2 = n.norm_squared();
        let den = a2 * b2 * (a - b).norm_squared();
        if !(n2 > 1e-24 * a2 * b2) || !(den > 0.0) || !den.is_finite() {
            return V3::zeros();
        }
        (b * a2 - a * b2).cross(&n) * (2.0 / den)
    }

    /// Stress rate of every non-frozen element for the state `x` at `t`, into `out` (length N):
    /// Maxwell `σ̇_k = G l̇_k/l_k − σ_k/τ`; Kelvin–Voigt `σ̇_k = G l̇_k/l_k + μ l̈_k/l_k`
    /// (module docs), which needs the accelerations at `x`, so it costs one full drift
    /// evaluation (Coulomb included). Zero without the viscoelastic term and for frozen beads.
    pub fn stress_rate(&self, t: f64, x: &[f64], out: &mut [f64]) {
        let n = self.n();
        if self.terms.stress_law() == Some(StressModel::KelvinVoigt) {
            let mut buf = self.kv_drift.lock().unwrap_or_else(|p| p.into_inner());
            grow_to(&mut buf, 7 * n, 0.0); // only grows if the bead set grew without rebuild_noise
            self.drift(t, x, &mut buf[..7 * n]);
            out[..n].copy_from_slice(&buf[6 * n..7 * n]);
            return;
        }
        let (r0, v0) = (self.nozzle.position(t), self.nozzle.velocity(t));
        let g = self.material.elastic_modulus;
        let itau = 1.0 / self.derived.tau;
        for k in 1..=n {
            out[k - 1] = 0.0;
            if self.beads.frozen[k - 1] || self.terms.viscoelastic.is_none() {
                continue;
            }
            let (rp, vp) = if k == 1 { (r0, v0) } else { (Self::r(x, k - 1), Self::v(x, n, k - 1)) };
            let e = Self::r(x, k) - rp;
            // G l̇/l = G (Δv·e)/|e|²: one division and no square root.
            out[k - 1] = g * (Self::v(x, n, k) - vp).dot(&e) / e.norm_squared() - x[6 * n + k - 1] * itau;
        }
    }
}


impl Sde for JetModel {
    type Diffusion = ConstantNoise;

    fn dim(&self) -> usize {
        7 * self.n()
    }

    fn drift(&self, t: f64, x: &[f64], out: &mut [f64]) {
        self.drift_with(t, x, out, TermMask::ALL)
    }

    fn diffusion(&self) -> &ConstantNoise {
        &self.noise
    }

    fn noise_key(&self, j: usize) -> u64 {
        // Column j drives velocity component j % 3 of bead j / 3.
        3 * self.beads.id[j / 3] + (j % 3) as u64
    }

    fn noise_groups(&self) -> Option<&NoiseGroups> {
        if self.groups.groups.is_empty() { None } else { Some(&self.groups) }
    }

    fn kinetic(&self) -> Option<&dyn KineticSplit> {
        // Kelvin–Voigt's stress rate reads the accelerations, so there is neither a
        // velocity-independent B part nor an exponential A update for it: BAOAB-J is then
        // refused when it is built (Error::Incompatible).
        if self.terms.stress_law() == Some(StressModel::KelvinVoigt) { None } else { Some(self) }
    }

    fn refuses(&self, scheme: &crate::sde::SchemeFacts<'_>) -> Option<String> {
        if self.multiple_step.is_some() && scheme.name != LEGACY_NAME {
            return Some(
                "Coulomb multiple time stepping (the scene's [forces.coulomb.multiple_step]) is only in legacy-jetspin, \
                 which evaluates the drift in time order (t_n, then t_n + h); remove the table or use --scheme legacy-jetspin"
                    .into(),
            );
        }
        // The drift-implicit schemes would take the jet's Jacobian by finite differences: 7N
        // drift evaluations of O(N²) each and a dense 7N × 7N LU per Newton iteration (~0.3 s
        // a step at N = 150). The jet's implicit scheme is the IMEX-θ split of the stress
        // block (methods.md §1.8).
        scheme.drift_implicit.then(|| {
            "drift-implicit schemes are not offered on the jet (a dense finite-difference Jacobian of the whole jet per \
             Newton iteration); use imex (the jet's IMEX-θ), an explicit scheme, baoab-j, or legacy-jetspin"
                .into()
        })
    }
}
#[cfg(test)]
mod tests {
    use super::*;

    /// `curvature_vector` against `curvature` (centre construction, the reference) and by hand.
    #[test]
    fn curvature_vector_matches_the_circumcircle() {
        // By hand: three points of the circle of radius 2 about (1, −1, 3) in the plane z = 3:
        // κ = 1/2 and ĉ points from the middle point to the centre.
        let c0 = V3::new(1.0, -1.0, 3.0);
        let on = |t: f64| c0 + V3::new(2.0 * t.cos(), 2.0 * t.sin(), 0.0);
        let kc = JetModel::curvature_vector(on(0.3), on(1.1), on(2.9));
        let want = (c0 - on(1.1)) / 2.0 * 0.5;
        assert!((kc - want).norm() <= 1e-15 * want.norm(), "{kc:?} vs {want:?}");
        // Degenerate: collinear, coincident, and folded back onto itself: zero, as `curvature`.
        let p = V3::new(0.5, 0.25, -1.0);
        let d = V3::new(1.0, 2.0, 3.0);
        for (p1, p3) in [(p + d, p - d * 0.5), (p, p + d), (p + d, p + d)] {
            assert_eq!(JetModel::curvature_vector(p1, p, p3), V3::zeros());
            assert_eq!(JetModel::curvature(p1, p, p3).0, 0.0);
        }
        // Random triples (fixed seed: a deterministic sample of shapes, from nearly straight,
        // sin θ ≥ 1e-6, to sharp): relative agreement 1e-9. The two constructions round
        // differently and the error of either grows like ε/sin θ; at sin θ = 1e-6 that is ≈ 1e-10.
        let mut rng = crate::brownian::rng::KeyedRng::new(77);
        let mut u = || (rand_core::Rng::next_u64(&mut rng) >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
        let mut worst: f64 = 0.0;
        for _ in 0..20_000 {
            let (p1, p2, p3) = (V3::new(u(), u(), u()), V3::new(u(), u(), u()), V3::new(u(), u(), u()));
            let (a, b) = (p1 - p2, p3 - p2);
            if a.cross(&b).norm() < 1e-6 * a.norm() * b.norm() {
                continue;
            }
            let (kap, dir) = JetModel::curvature(p1, p2, p3);
            let want = dir * kap;
            let got = JetModel::curvature_vector(p1, p2, p3);
            worst = worst.max((got - want).norm() / want.norm());
        }
        assert!(worst <= 1e-9, "worst relative difference {worst:e}");
    }
}
