//! Physical parameters of the jet (SI), the quantities derived from them
//! (`../shared/spec/model.md` §4.1–§4.2), and the named convention sets that pick between
//! the paper's and JETSPIN's versions of the model (§5).

use serde::{Deserialize, Serialize};

/// Coulomb constant `1/(4πε₀)` (N m² C⁻²).
pub const COULOMB_K: f64 = 8.987_551_792_3e9;
/// One statcoulomb in coulombs.
pub const STATC: f64 = 3.335_640_951_981_52e-10;
/// One statvolt in volts.
pub const STATV: f64 = 299.792_458;

/// Coulomb law between beads (model.md §4.4 item 3, §5 row 6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CoulombLaw {
    /// `q_i q_j / R²` (the paper; JETSPIN v1.20).
    InverseSquare,
    /// `q_i q_j / (R + a_J)²`, `a_J` the radius of the upstream bead of the pair (JETSPIN v1.21).
    Softened,
}

/// Air-drag law along the tangent (model.md §4.4 item 6, methods.md §0.4 item 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DragLaw {
    /// `−c_D l^0.905 |u|^1.19 t`: always along `−t`, even in `u` (JETSPIN, both versions);
    /// anti-dissipative for `u < 0`.
    EvenLegacy,
    /// `−c_D l^0.905 |u|^0.19 u t`: odd in `u`, dissipative (jetsde's physical choice).
    Odd,
}

/// When the viscoelastic force transmits only tension (`σ → max(σ, 0)`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TensionOnly {
    /// Never clip (the paper; JETSPIN v1.20; v1.21 without air).
    Never,
    /// Clip only when air drag is present (JETSPIN v1.21 `system 4`).
    WithAir,
    /// Always clip.
    Always,
}

/// Length factor of the lift force (model.md §4.4 item 7, §5 row 9).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LiftLength {
    /// The segment length `l_k` (paper; JETSPIN v1.21).
    Segment,
    /// JETSPIN v1.20's form. Its scaled lift is `Λ' S̄ κ̄ ū²` with the group
    /// `Λ' = ρ_a L₀²/m*` (L₀ in cm) and no `l̄`; back in physical units that is
    /// `ρ_a S κ u²` with no length at all, i.e. the paper's formula with `l_k` = one unit of
    /// length of the code's CGS system, **1 cm**. (model.md §4.4 item 7 reads it as `l → L₀`;
    /// that would need the group `ρ_a L₀³/m*`, which is v1.21's, together with `l̄ = 1`. The
    /// two readings differ by `1 cm / L₀ ≈ 28.7`.)
    LengthUnit,
}

/// Launch velocity of a released bead (model.md §4.8 item 3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LaunchVelocity {
    /// `v = v_s x̂ + ½(v_prev − v_s x̂)` (manual eq. 2.23; JETSPIN v1.20 default).
    HalfDrag,
    /// `v = v_s x̂` (JETSPIN v1.21 default).
    Nozzle,
}

/// Velocity of the nozzle point (model.md §4.5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NozzleVelocity {
    /// JETSPIN: the rotation ODE started from `v = v_s x̂`, i.e. the circular velocity plus
    /// the constant offset `ωA(sin φ, −cos φ)` in (y, z), and `v_x = v_s`.
    JetspinOffset,
    /// The exact derivative of the prescribed circle, `v_x = v_s`.
    Exact,
}

/// A named, documented set of the model's discrepant choices.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Conventions {
    /// Coulomb law.
    pub coulomb: CoulombLaw,
    /// Drag law.
    pub drag: DragLaw,
    /// Tension-only stress.
    pub tension_only: TensionOnly,
    /// Lift length factor.
    pub lift_length: LiftLength,
    /// Launch velocity of released beads.
    pub launch: LaunchVelocity,
    /// Nozzle velocity.
    pub nozzle_velocity: NozzleVelocity,
}

impl Conventions {
    /// Names of the built-in sets.
    pub const NAMES: [&'static str; 3] = ["jetspin-1.20", "jetspin-1.21", "physical"];

    /// `jetspin-1.20`: what produced the paper (JETSPIN v1.20, Dec 2015): `1/R²` Coulomb, the
    /// even drag, no tension clipping, the lift without `l_k`, half-drag launch velocity,
    /// JETSPIN's nozzle velocity.
    pub fn jetspin_1_20() -> Self {
        Conventions {
            coulomb: CoulombLaw::InverseSquare,
            drag: DragLaw::EvenLegacy,
            tension_only: TensionOnly::Never,
            lift_length: LiftLength::LengthUnit,
            launch: LaunchVelocity::HalfDrag,
            nozzle_velocity: NozzleVelocity::JetspinOffset,
        }
    }

    /// `jetspin-1.21`: the current JETSPIN release: softened Coulomb, even drag, tension-only
    /// stress with air, lift with `l_k`, launch at `v_s`, JETSPIN's nozzle velocity.
    pub fn jetspin_1_21() -> Self {
        Conventions {
            coulomb: CoulombLaw::Softened,
            drag: DragLaw::EvenLegacy,
            tension_only: TensionOnly::WithAir,
            lift_length: LiftLength::Segment,
            launch: LaunchVelocity::Nozzle,
            nozzle_velocity: NozzleVelocity::JetspinOffset,
        }
    }

    /// `physical`: jetsde's recommendation: the paper's `1/R²` Coulomb, the dissipative odd
    /// drag, no clipping, lift with `l_k` as the paper writes it, the half-drag launch
    /// velocity (continuous with the chain), and the exact nozzle velocity.
    pub fn physical() -> Self {
        Conventions {
            coulomb: CoulombLaw::InverseSquare,
            drag: DragLaw::Odd,
            tension_only: TensionOnly::Never,
            lift_length: LiftLength::Segment,
            launch: LaunchVelocity::HalfDrag,
            nozzle_velocity: NozzleVelocity::Exact,
        }
    }

    /// The set called `name`, if any.
    pub fn named(name: &str) -> Option<Self> {
        match name {
            "jetspin-1.20" => Some(Self::jetspin_1_20()),
            "jetspin-1.21" => Some(Self::jetspin_1_21()),
            "physical" => Some(Self::physical()),
            _ => None,
        }
    }
}

/// Jet material and geometry (SI).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Material {
    /// Fibre radius at the nozzle `a₀` (m).
    pub nozzle_radius: f64,
    /// Segment length `l_step` (m).
    pub segment_length: f64,
    /// Mass density ρ (kg/m³).
    pub density: f64,
    /// Charge density ρ_q (C/m³).
    pub charge_density: f64,
    /// Viscosity μ (Pa s).
    pub viscosity: f64,
    /// Elastic modulus G (Pa).
    pub elastic_modulus: f64,
    /// Surface tension α (N/m).
    pub surface_tension: f64,
    /// Launch speed `v_s` (m/s).
    pub nozzle_velocity: f64,
    /// Initial stress of new elements σ₀ (Pa).
    pub nozzle_stress: f64,
}

/// Air (SI).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Air {
    /// Density ρ_a (kg/m³).
    pub density: f64,
    /// Kinematic viscosity ν_a (m²/s).
    pub kinematic_viscosity: f64,
    /// Flow velocity along +x (m/s; negative = counterflow).
    pub velocity: f64,
}

/// Quantities derived from the parameters (model.md §4.1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Derived {
    /// Standard bead volume `V* = π a₀² l_step` (m³).
    pub volume: f64,
    /// Bead mass `m* = ρ V*` (kg).
    pub mass: f64,
    /// Bead charge `q* = ρ_q V*` (C).
    pub charge: f64,
    /// Relaxation time `τ = μ/G` (s).
    pub tau: f64,
    /// Length unit of JETSPIN's scaling `L₀ = √(k_e q*²/(π a₀² G))` (m).
    pub length_unit: f64,
    /// Drag coefficient `c_D = 0.65 π ρ_a (2/ν_a)^−0.81 l_step^0.095 a₀^0.19`
    /// (force = `c_D l^0.905 |u|^1.19`; SI), 0 without air.
    pub drag_coefficient: f64,
    /// `γ = c_D/m*` (m^−1.095 s^−0.81), 0 without air.
    pub gamma: f64,
}

impl Derived {
    /// Derive from the material and (optional) air.
    pub fn new(m: &Material, air: Option<&Air>) -> Self {
        let volume = std::f64::consts::PI * m.nozzle_radius * m.nozzle_radius * m.segment_length;
        let mass = m.density * volume;
        let charge = m.charge_density * volume;
        let length_unit =
            (COULOMB_K * charge * charge / (std::f64::consts::PI * m.nozzle_radius * m.nozzle_radius * m.elastic_modulus)).sqrt();
        let drag_coefficient = air.map_or(0.0, |a| {
            0.65 * std::f64::consts::PI
                * a.density
                * (2.0 / a.kinematic_viscosity).powf(-0.81)
                * m.segment_length.powf(0.095)
                * m.nozzle_radius.powf(0.19)
        });
        Derived {
            volume,
            mass,
            charge,
            tau: m.viscosity / m.elastic_modulus,
            length_unit,
            drag_coefficient,
            gamma: drag_coefficient / mass,
        }
    }

    /// `D_v` under JETSPIN's convention "`D_v = amplitude · γ` numerically, in CGS":
    /// the number `γ` takes in g–cm–s units, read as cm² s⁻³, converted to m² s⁻³.
    /// (γ has units m^−1.095 s^−0.81, so "D_v = γ" depends on the unit system; methods.md
    /// §0.4 item 3.)
    pub fn jetspin_noise_intensity(&self, amplitude: f64) -> f64 {
        let gamma_cgs = self.gamma * 100f64.powf(-1.095);
        amplitude * gamma_cgs * 1e-4
    }
}
