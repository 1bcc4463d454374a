//! Scene files: one versioned TOML file per physical setup.
//!
//! A force table present means the term exists; absent means it is never constructed nor
//! evaluated. All values are SI, with the unit in the key name (`viscosity_pa_s`). Loading
//! validates every value and reports errors naming the file, the key, the value and what
//! would be valid; unknown keys are errors (a typo never silently drops a term).
//!
//! ```toml
//! version = 1
//! name = "paper-case-2"
//! conventions = "jetspin-1.20"          # or "jetspin-1.21", "physical"
//!
//! [jet]
//! nozzle_radius_m = 5e-5
//! segment_length_m = 2e-4
//! density_kg_m3 = 839.253525
//! charge_density_c_m3 = 14.67682
//! viscosity_pa_s = 2.0
//! elastic_modulus_pa = 5000.0
//! surface_tension_n_m = 0.021133
//! nozzle_velocity_m_s = 2.82942121e-3
//!
//! [setup]
//! collector_distance_m = 0.16
//!
//! [air]
//! density_kg_m3 = 1.21
//! kinematic_viscosity_m2_s = 1.511e-5
//! velocity_m_s = -10.0
//!
//! [perturbation]
//! frequency_rad_s = 1e4
//! amplitude_m = 1e-5
//!
//! [forces.gravity]
//! g_m_s2 = 9.80665
//! [forces.field]
//! potential_v = 9000.0
//! [forces.coulomb]
//! [forces.viscoelastic]
//! [forces.surface_tension]
//! [forces.drag]
//! [forces.lift]
//! [forces.noise]
//! jetspin_amplitude = 1.0            # D_v = amplitude·γ in CGS numbers (the paper's rule)
//!
//! [events]
//! insertion = true
//! collector = true
//!
//! [run]
//! dt_s = 1e-8
//! until = "first-hit"                # or a time in seconds, e.g. 0.02
//! seed = 317
//! ```

use serde::{Deserialize, Serialize};

use super::params::{Air, Conventions, CoulombLaw, DragLaw, LaunchVelocity, LiftLength, Material, NozzleVelocity, TensionOnly};
use crate::error::{Error, Result};

/// Scene file format version understood by this build.
pub const SCENE_VERSION: u32 = 1;

/// Most segments `h / l_step` between nozzle and collector a scene may have (the paper's
/// scenes have 800).
pub const MAX_SEGMENTS: f64 = 1e7;

/// The largest char boundary of `text` at or below `i` (a span may end inside a character).
fn floor_char_boundary(text: &str, i: usize) -> usize {
    let mut i = i.min(text.len());
    while !text.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// The `[jet]` table.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JetTable {
    /// `a₀` (m).
    pub nozzle_radius_m: f64,
    /// `l_step` (m).
    pub segment_length_m: f64,
    /// ρ (kg/m³).
    pub density_kg_m3: f64,
    /// ρ_q (C/m³).
    pub charge_density_c_m3: f64,
    /// μ (Pa s).
    pub viscosity_pa_s: f64,
    /// G (Pa).
    pub elastic_modulus_pa: f64,
    /// α (N/m).
    pub surface_tension_n_m: f64,
    /// `v_s` (m/s).
    pub nozzle_velocity_m_s: f64,
    /// σ₀ (Pa).
    #[serde(default)]
    pub nozzle_stress_pa: f64,
}

/// The `[setup]` table.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SetupTable {
    /// Nozzle–collector distance `h` (m); the collector is the plane `x = h`.
    pub collector_distance_m: f64,
}

/// The `[air]` table.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AirTable {
    /// ρ_a (kg/m³).
    pub density_kg_m3: f64,
    /// ν_a (m²/s).
    pub kinematic_viscosity_m2_s: f64,
    /// Gas velocity along +x (m/s); negative is a counterflow.
    #[serde(default)]
    pub velocity_m_s: f64,
}

/// The `[perturbation]` table: the nozzle point circles with `A(cos(ωt+φ), sin(ωt+φ))` in
/// (y, z).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerturbationTable {
    /// ω (rad/s).
    pub frequency_rad_s: f64,
    /// A (m).
    pub amplitude_m: f64,
    /// φ (rad); drawn from the seed when absent (and reported).
    pub phase_rad: Option<f64>,
}

/// `[forces.gravity]`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GravityTable {
    /// g along +x (nozzle above the collector), m/s².
    #[serde(default = "default_g")]
    pub g_m_s2: f64,
}

fn default_g() -> f64 {
    9.80665
}

/// `[forces.field]`: uniform field `V₀/h` along +x.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FieldTable {
    /// Nozzle–collector potential difference V₀ (V).
    pub potential_v: f64,
}

/// `[forces.coulomb]`: the exact direct sum, or with `far_field = "barnes-hut"` the octree
/// approximation of [`super::farfield`] with opening angle `theta` (default 0.5, in `[0, 1]`;
/// inverse-square law only).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CoulombTable {
    /// `"barnes-hut"`, or absent for the direct sum.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub far_field: Option<String>,
    /// Opening angle θ of the far field.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub theta: Option<f64>,
    /// `[forces.coulomb.multiple_step]`: JETSPIN's Coulomb multiple time stepping
    /// (model.md §4.10, [`super::mts`]), `legacy-jetspin` only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub multiple_step: Option<super::mts::MultipleStep>,
}

/// Default opening angle of `far_field = "barnes-hut"`.
pub const DEFAULT_THETA: f64 = 0.5;

impl CoulombTable {
    /// The Barnes–Hut opening angle if the far field is selected (validated by `Scene::parse`).
    pub fn barnes_hut_theta(&self) -> Option<f64> {
        self.far_field.as_ref().map(|_| self.theta.unwrap_or(DEFAULT_THETA))
    }
}

/// Stress constitutive law (model.md §4.6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StressModel {
    /// Maxwell: `σ̇ = G l̇/l − σ/τ`, `τ = μ/G`.
    #[default]
    Maxwell,
    /// Kelvin–Voigt in JETSPIN's rate form `σ̇ = G l̇/l + μ l̈/l`, `l̈` from the accelerations
    /// of the same drift evaluation. `+` as JETSPIN's code; the manual's eq. 2.28 has `−`.
    /// Refused with `[forces.noise]`: see [`Scene::check_combinations`].
    KelvinVoigt,
}

/// `[forces.viscoelastic]`.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ViscoelasticTable {
    /// Constitutive law.
    #[serde(default)]
    pub model: StressModel,
}

/// `[forces.surface_tension]`.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurfaceTensionTable {}

/// `[forces.drag]` (needs `[air]`).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DragTable {}

/// `[forces.lift]` (needs `[air]`).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LiftTable {}

/// `[forces.noise]`: additive random force `dv ⊃ √(2 D_v m*/m_k) dW`. Exactly one of the
/// keys: an explicit intensity, or JETSPIN's rule `D_v = amplitude · γ` (numerically, in
/// CGS units), which needs `[air]`.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseTable {
    /// D_v (m² s⁻³).
    pub intensity_m2_s3: Option<f64>,
    /// JETSPIN's `amplitude` keyword.
    pub jetspin_amplitude: Option<f64>,
}

/// The `[forces]` table: present sub-tables are the terms that exist.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ForcesTable {
    /// Gravity.
    pub gravity: Option<GravityTable>,
    /// External field.
    pub field: Option<FieldTable>,
    /// Coulomb repulsion (direct sum or Barnes–Hut far field, nozzle charge included).
    pub coulomb: Option<CoulombTable>,
    /// Viscoelastic stress.
    pub viscoelastic: Option<ViscoelasticTable>,
    /// Surface tension.
    pub surface_tension: Option<SurfaceTensionTable>,
    /// Air drag.
    pub drag: Option<DragTable>,
    /// Lift.
    pub lift: Option<LiftTable>,
    /// Random force.
    pub noise: Option<NoiseTable>,
}

/// `[imposed_stretch]`: a single segment whose length is prescribed,
/// `l(t) = l_step · exp(ε̇ t)` (the Maxwell-element test T7(a)); only σ is integrated.
/// Exact stress from `σ(0) = σ₀` (`jet.nozzle_stress_pa`), `τ = μ/G`:
/// * Maxwell, `σ̇ = G ε̇ − σ/τ`: `σ(t) = σ₀ e^{−t/τ} + μ ε̇ (1 − e^{−t/τ})`;
/// * Kelvin–Voigt, `σ̇ = G l̇/l + μ l̈/l = G ε̇ + μ ε̇²` (`l̈/l = ε̇²`):
///   `σ(t) = σ₀ + (G ε̇ + μ ε̇²) t`. (The Hencky Kelvin–Voigt body `σ = G ln(l/l₀) + μ l̇/l`
///   would give `G ε̇ t + μ ε̇`; JETSPIN's rate law is not its derivative.)
///
/// The element joins the nozzle point, at rest at the origin, to one bead; so the scene must
/// have `[forces.viscoelastic]` and no other force table, no `[perturbation]`, a zero
/// `jet.nozzle_velocity_m_s`, and both events off.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImposedStretchTable {
    /// Strain rate ε̇ (1/s).
    pub strain_rate_s: f64,
}

/// The `[events]` table.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EventsTable {
    /// Insert beads at the nozzle (model.md §4.8).
    #[serde(default = "yes")]
    pub insertion: bool,
    /// Freeze beads at the collector and remove them (model.md §4.7).
    #[serde(default = "yes")]
    pub collector: bool,
}

fn yes() -> bool {
    true
}

impl Default for EventsTable {
    fn default() -> Self {
        EventsTable {
            insertion: true,
            collector: true,
        }
    }
}

/// Explicit overrides of single conventions on top of the named set.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConventionOverrides {
    /// Coulomb law.
    pub coulomb: Option<CoulombLaw>,
    /// Drag law.
    pub drag: Option<DragLaw>,
    /// Tension-only stress.
    pub tension_only: Option<TensionOnly>,
    /// Lift length factor.
    pub lift_length: Option<LiftLength>,
    /// Launch velocity.
    pub launch: Option<LaunchVelocity>,
    /// Nozzle velocity.
    pub nozzle_velocity: Option<NozzleVelocity>,
}

/// End condition of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Until {
    /// A keyword: `"first-hit"`.
    Keyword(String),
    /// An end time (s).
    Time(f64),
}

/// The `[run]` table.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunTable {
    /// Time step (s).
    pub dt_s: f64,
    /// End condition.
    pub until: Until,
    /// Seed.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Scheme name.
    pub scheme: Option<String>,
}

fn default_seed() -> u64 {
    1
}

/// A parsed scene file.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// Format version (must be [`SCENE_VERSION`]).
    pub version: u32,
    /// Scene name.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// Named convention set.
    pub conventions: String,
    /// Overrides of single conventions.
    #[serde(default)]
    pub convention_overrides: ConventionOverrides,
    /// Material.
    pub jet: JetTable,
    /// Geometry.
    pub setup: SetupTable,
    /// Air, if any.
    pub air: Option<AirTable>,
    /// Nozzle perturbation, if any.
    pub perturbation: Option<PerturbationTable>,
    /// Prescribed stretch of a single element, if any.
    pub imposed_stretch: Option<ImposedStretchTable>,
    /// Force terms.
    #[serde(default)]
    pub forces: ForcesTable,
    /// Events.
    #[serde(default)]
    pub events: EventsTable,
    /// Run defaults.
    pub run: Option<RunTable>,
    /// Late observables and snapshot series; each present sub-table is one output
    /// ([`super::observables`]).
    pub outputs: Option<super::outputs::OutputsTable>,
}

/// A validated scene, ready to build a model from.
#[derive(Debug, Clone, Serialize)]
pub struct Scene {
    /// The file it came from (for messages).
    pub file: String,
    /// Parsed content.
    pub spec: SceneFile,
    /// Conventions after overrides.
    pub conventions: Conventions,
    /// Material in SI.
    pub material: Material,
    /// Air in SI.
    pub air: Option<Air>,
}

impl Scene {
    /// Read and validate a scene file.
    pub fn load(path: impl AsRef<std::path::Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parse and validate scene text; `file` names it in messages.
    pub fn parse(text: &str, file: &str) -> Result<Self> {
        let spec: SceneFile = toml::from_str(text).map_err(|e| Error::Scene {
            file: file.to_string(),
            // Line, column and the text there: serde's messages ("missing field `x`") do not
            // say in which table, the span does.
            // The source line is quoted too: a syntax error's span is often empty or one
            // token, and only the line shows which key it belongs to.
            key: e
                .span()
                .map(|s| {
                    let start = floor_char_boundary(text, s.start);
                    let end = floor_char_boundary(text, s.end.max(start));
                    let line_start = text[..start].rfind('\n').map_or(0, |i| i + 1);
                    let line = text[..start].matches('\n').count() + 1;
                    let col = text[line_start..start].chars().count() + 1;
                    let source = text[line_start..].lines().next().unwrap_or("").trim();
                    let at = text[start..end].lines().next().unwrap_or("").trim();
                    // A span from 0 that is empty or runs over lines is the document as a
                    // whole (a missing top-level key), not its first line, maybe a comment.
                    let whole = start == 0 && (end == 0 || text[..end].contains('\n'));
                    match (source.is_empty() || whole, at.is_empty() || at == source) {
                        (true, _) => format!("line {line}, column {col}"),
                        (false, true) => format!("line {line}, column {col} (`{source}`)"),
                        (false, false) => format!("line {line}, column {col} (`{at}` in `{source}`)"),
                    }
                })
                .unwrap_or_else(|| "parse".into()),
            reason: e.message().to_string(),
        })?;
        let err = |key: &str, value: String, reason: &str| Error::Scene {
            file: file.to_string(),
            key: key.to_string(),
            reason: format!("value {value}: {reason}"),
        };
        if spec.version != SCENE_VERSION {
            return Err(err("version", spec.version.to_string(), &format!("this build reads version {SCENE_VERSION}")));
        }
        let mut conv = Conventions::named(&spec.conventions).ok_or_else(|| {
            err("conventions", format!("\"{}\"", spec.conventions), &format!("valid: {}", Conventions::NAMES.join(", ")))
        })?;
        let o = &spec.convention_overrides;
        if let Some(v) = o.coulomb { conv.coulomb = v; }
        if let Some(v) = o.drag { conv.drag = v; }
        if let Some(v) = o.tension_only { conv.tension_only = v; }
        if let Some(v) = o.lift_length { conv.lift_length = v; }
        if let Some(v) = o.launch { conv.launch = v; }
        if let Some(v) = o.nozzle_velocity { conv.nozzle_velocity = v; }

        let positive = |key: &str, v: f64| -> Result<()> {
            if v > 0.0 && v.is_finite() { Ok(()) } else { Err(err(key, v.to_string(), "must be a positive finite number")) }
        };
        let finite = |key: &str, v: f64| -> Result<()> {
            if v.is_finite() { Ok(()) } else { Err(err(key, v.to_string(), "must be finite")) }
        };
        let nonneg = |key: &str, v: f64| -> Result<()> {
            if v >= 0.0 && v.is_finite() { Ok(()) } else { Err(err(key, v.to_string(), "must be zero or a positive finite number")) }
        };
        let j = &spec.jet;
        positive("jet.nozzle_radius_m", j.nozzle_radius_m)?;
        positive("jet.segment_length_m", j.segment_length_m)?;
        positive("jet.density_kg_m3", j.density_kg_m3)?;
        nonneg("jet.charge_density_c_m3", j.charge_density_c_m3)?;
        positive("jet.viscosity_pa_s", j.viscosity_pa_s)?;
        positive("jet.elastic_modulus_pa", j.elastic_modulus_pa)?;
        nonneg("jet.surface_tension_n_m", j.surface_tension_n_m)?;
        finite("jet.nozzle_velocity_m_s", j.nozzle_velocity_m_s)?;
        finite("jet.nozzle_stress_pa", j.nozzle_stress_pa)?;
        if j.segment_length_m < j.nozzle_radius_m {
            return Err(err(
                "jet.segment_length_m",
                j.segment_length_m.to_string(),
                &format!("must be at least the nozzle radius {} m (JETSPIN refuses l_step < a0)", j.nozzle_radius_m),
            ));
        }
        positive("setup.collector_distance_m", spec.setup.collector_distance_m)?;
        if spec.setup.collector_distance_m <= 2.0 * j.segment_length_m {
            return Err(err(
                "setup.collector_distance_m",
                spec.setup.collector_distance_m.to_string(),
                &format!("must exceed two segment lengths, 2 × jet.segment_length_m = {} m", 2.0 * j.segment_length_m),
            ));
        }
        // A jet reaching the collector has at least h/l_step beads: beyond MAX_SEGMENTS the
        // run would not end in any useful time (the Coulomb sum alone is O(n²) per step).
        let segments = spec.setup.collector_distance_m / j.segment_length_m;
        if segments > MAX_SEGMENTS {
            return Err(err(
                "jet.segment_length_m",
                j.segment_length_m.to_string(),
                &format!(
                    "gives {segments:.3e} segments over setup.collector_distance_m = {} m, so a jet that reaches the collector has as many beads; \
                     at most {MAX_SEGMENTS:.0e} (use a longer segment or a shorter distance)",
                    spec.setup.collector_distance_m
                ),
            ));
        }
        if let Some(a) = &spec.air {
            nonneg("air.density_kg_m3", a.density_kg_m3)?;
            positive("air.kinematic_viscosity_m2_s", a.kinematic_viscosity_m2_s)?;
            finite("air.velocity_m_s", a.velocity_m_s)?;
        }
        if let Some(p) = &spec.perturbation {
            nonneg("perturbation.frequency_rad_s", p.frequency_rad_s)?;
            nonneg("perturbation.amplitude_m", p.amplitude_m)?;
            if let Some(ph) = p.phase_rad {
                finite("perturbation.phase_rad", ph)?;
            }
        }
        if let Some(st) = &spec.imposed_stretch {
            finite("imposed_stretch.strain_rate_s", st.strain_rate_s)?;
        }
        let f = &spec.forces;
        if let Some(g) = &f.gravity {
            finite("forces.gravity.g_m_s2", g.g_m_s2)?;
        }
        if let Some(e) = &f.field {
            finite("forces.field.potential_v", e.potential_v)?;
        }
        if let Some(c) = &f.coulomb {
            if let Some(ms) = &c.multiple_step {
                ms.validate("forces.coulomb.multiple_step").map_err(|e| match e {
                    Error::Invalid { key, value, reason } => Error::Scene { file: file.to_string(), key, reason: format!("value {value}: {reason}") },
                    e => e,
                })?;
                if c.far_field.is_some() {
                    return Err(err(
                        "forces.coulomb.multiple_step",
                        "a table".into(),
                        "cannot be combined with far_field: multiple time stepping extrapolates the exact direct sum; choose one of the two",
                    ));
                }
            }
            match c.far_field.as_deref() {
                None => {
                    if let Some(th) = c.theta {
                        return Err(err("forces.coulomb.theta", th.to_string(), "is the far field's opening angle: give far_field = \"barnes-hut\" too, or remove it (the direct sum is exact)"));
                    }
                }
                Some("barnes-hut") => {
                    if let Some(th) = c.theta {
                        if !(0.0..=1.0).contains(&th) {
                            return Err(err("forces.coulomb.theta", th.to_string(), "the opening angle must lie in [0, 1] (0: exact, 0.5 usual, larger: faster and less accurate)"));
                        }
                    }
                    if conv.coulomb != CoulombLaw::InverseSquare {
                        return Err(err(
                            "forces.coulomb.far_field",
                            "\"barnes-hut\"".into(),
                            "needs the inverse-square Coulomb law, but the conventions give the softened law (JETSPIN 1.21's D = R + a of each pair's upstream bead has no multipole expansion); use conventions \"jetspin-1.20\" or convention_overrides.coulomb = \"inverse-square\", or remove far_field",
                        ));
                    }
                }
                Some(other) => {
                    return Err(err("forces.coulomb.far_field", format!("\"{other}\""), "valid: \"barnes-hut\" (absent: the exact direct sum)"));
                }
            }
        }
        for (present, key) in [(f.drag.is_some(), "forces.drag"), (f.lift.is_some(), "forces.lift")] {
            if present && spec.air.is_none() {
                return Err(err(key, "present".into(), "needs an [air] table (density, kinematic viscosity, velocity)"));
            }
        }
        if let Some(n) = &f.noise {
            match (n.intensity_m2_s3, n.jetspin_amplitude) {
                (Some(d), None) => nonneg("forces.noise.intensity_m2_s3", d)?,
                (None, Some(a)) => {
                    nonneg("forces.noise.jetspin_amplitude", a)?;
                    if spec.air.is_none() {
                        return Err(err("forces.noise.jetspin_amplitude", a.to_string(), "JETSPIN's rule D_v = amplitude·γ needs an [air] table for γ; give intensity_m2_s3 instead"));
                    }
                }
                _ => {
                    return Err(err(
                        "forces.noise",
                        "{...}".into(),
                        "give exactly one of intensity_m2_s3 (D_v in m² s⁻³) or jetspin_amplitude",
                    ))
                }
            }
        }
        if let Some(o) = &spec.outputs {
            o.validate(file)?;
        }
        if let Some(r) = &spec.run {
            positive("run.dt_s", r.dt_s)?;
            match &r.until {
                Until::Keyword(k) if k == "first-hit" => {}
                Until::Keyword(k) => return Err(err("run.until", format!("\"{k}\""), "valid: \"first-hit\" or an end time in seconds")),
                Until::Time(t) => positive("run.until", *t)?,
            }
            // Checked here so that a typo fails on load, naming the file and key, not at the
            // first run (or never, when --scheme overrides it).
            if let Some(name) = &r.scheme {
                super::schemes::parse(name).map_err(|e| err("run.scheme", format!("\"{name}\""), &e.to_string()))?;
            }
        }
        check_combinations(&spec, j.nozzle_velocity_m_s, file)?;
        let tables = [
            spec.forces.gravity.is_some(),
            spec.forces.field.is_some(),
            spec.forces.coulomb.is_some(),
            spec.forces.viscoelastic.is_some(),
            spec.forces.surface_tension.is_some(),
            spec.forces.drag.is_some(),
            spec.forces.lift.is_some(),
            spec.forces.noise.is_some(),
        ];
        if !tables.contains(&true) {
            // A jet without any force only drifts at the nozzle velocity: a forgotten table,
            // never the intended model. Checked after the combinations, whose messages are
            // more specific (an imposed stretch without its [forces.viscoelastic]).
            return Err(err(
                "forces",
                "absent".into(),
                "a scene needs at least one force table: [forces.gravity], [forces.field], [forces.coulomb], [forces.viscoelastic], \
                 [forces.surface_tension], [forces.drag], [forces.lift] or [forces.noise]",
            ));
        }
        let material = Material {
            nozzle_radius: j.nozzle_radius_m,
            segment_length: j.segment_length_m,
            density: j.density_kg_m3,
            charge_density: j.charge_density_c_m3,
            viscosity: j.viscosity_pa_s,
            elastic_modulus: j.elastic_modulus_pa,
            surface_tension: j.surface_tension_n_m,
            nozzle_velocity: j.nozzle_velocity_m_s,
            nozzle_stress: j.nozzle_stress_pa,
        };
        let air = spec.air.as_ref().map(|a| Air {
            density: a.density_kg_m3,
            kinematic_viscosity: a.kinematic_viscosity_m2_s,
            velocity: a.velocity_m_s,
        });
        Ok(Scene {
            file: file.to_string(),
            spec,
            conventions: conv,
            material,
            air,
        })
    }

    /// Refuse combinations of tables that have no meaning (also run by
    /// `JetModel::from_scene`, for scenes edited in code after loading):
    /// * `kelvin-voigt` with `[forces.noise]`. The Kelvin–Voigt rate `μ l̈/l` takes `l̈` from
    ///   the accelerations; with the random force the velocity is a diffusion, so
    ///   `dσ = … + (μ/l)(dv_k − dv_{k−1})·t` would carry the noise with the state-dependent
    ///   weight `(μ/l) t` — a multiplicative noise on σ that the constant (additive)
    ///   diffusion of the jet cannot express. Dropping it would leave σ inconsistent with the
    ///   strain history. JETSPIN allows Kelvin–Voigt only in its noiseless systems 1 and 3
    ///   (model.md §4.6). Air drag and lift *without* noise are deterministic forces and are
    ///   allowed: they only enter the accelerations.
    /// * `[imposed_stretch]` with anything that would act on the prescribed element and be
    ///   ignored: another force table, `[perturbation]`, a moving nozzle point, the events;
    ///   and without `[forces.viscoelastic]`, since there would be no stress to integrate.
    pub fn check_combinations(&self) -> Result<()> {
        check_combinations(&self.spec, self.material.nozzle_velocity, &self.file)
    }
}

fn check_combinations(spec: &SceneFile, nozzle_velocity: f64, file: &str) -> Result<()> {
    let err = |key: &str, value: &str, reason: &str| Error::Scene {
        file: file.to_string(),
        key: key.to_string(),
        reason: format!("value {value}: {reason}"),
    };
    let f = &spec.forces;
    if f.viscoelastic.as_ref().is_some_and(|v| v.model == StressModel::KelvinVoigt) && f.noise.is_some() {
        return Err(err(
            "forces.viscoelastic.model",
            "\"kelvin-voigt\"",
            "cannot be combined with [forces.noise]: its rate μ l̈/l would carry the velocity noise \
             as a state-dependent (non-additive) noise on the stress (model.md §4.6: JETSPIN allows it \
             only without noise); use \"maxwell\" or remove [forces.noise]",
        ));
    }
    if spec.imposed_stretch.is_some() {
        if spec.events.insertion || spec.events.collector {
            return Err(err(
                "imposed_stretch",
                "present",
                "a prescribed single element needs [events] insertion = false and collector = false",
            ));
        }
        let others = [
            (f.gravity.is_some(), "forces.gravity"),
            (f.field.is_some(), "forces.field"),
            (f.coulomb.is_some(), "forces.coulomb"),
            (f.surface_tension.is_some(), "forces.surface_tension"),
            (f.drag.is_some(), "forces.drag"),
            (f.lift.is_some(), "forces.lift"),
            (f.noise.is_some(), "forces.noise"),
        ];
        if let Some((_, key)) = others.iter().find(|o| o.0) {
            return Err(err(
                key,
                "present",
                "the element's motion is prescribed by [imposed_stretch], so no force acts on it; remove this table",
            ));
        }
        if f.viscoelastic.is_none() {
            return Err(err("imposed_stretch", "present", "needs [forces.viscoelastic]: it integrates the element's stress"));
        }
        if spec.perturbation.is_some() {
            return Err(err("perturbation", "present", "the imposed-stretch element's upstream end is the nozzle point at rest"));
        }
        if nozzle_velocity != 0.0 {
            return Err(err(
                "jet.nozzle_velocity_m_s",
                &nozzle_velocity.to_string(),
                "must be 0 with [imposed_stretch]: the nozzle point is the element's fixed end (its velocity would enter l̇)",
            ));
        }
    }
    Ok(())
}
