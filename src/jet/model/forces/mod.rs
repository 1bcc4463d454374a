//! The force terms of the jet's drift as a closed list built from the scene
//! (model.md §4.4; the formulas are in the module docs of [`super`]).
//!
//! Each term is a type in its own file holding its constants (fixed when the model is built)
//! and its per-bead formula; [`Terms`] has one optional slot per term, filled from the
//! scene's `[forces]` tables, so an absent term is never evaluated. The drift
//! (`super::drift`) sums the present terms in one fused pass over the beads, in JETSPIN's
//! order (gravity, field, Coulomb, viscoelastic, surface tension; then drag and lift, which
//! read velocities), each term adding into the bead's force in place so that the sum is the
//! same sequence of `f64` operations as a hand-written loop.
//!
//! Why slots and not a `Vec` of terms: a list of term objects summed per bead cost 5.8 %
//! (one pass per term: 8.8 %) more instructions per step than the fused loop, and the
//! slots cost none (benches/README.md, "Issue 15"). The set of terms is closed (the model's
//! equations), so a slot per term loses nothing a list would give.

mod coulomb;
mod drag;
mod field;
mod gravity;
mod lift;
mod surface_tension;
mod viscoelastic;

pub use coulomb::CoulombTerm;
pub use drag::Drag;
pub use field::Field;
pub use gravity::Gravity;
pub use lift::Lift;
pub use surface_tension::SurfaceTension;
pub use viscoelastic::Viscoelastic;

use super::super::params::{Derived, DragLaw};
use super::super::scene::{Scene, StressModel};

/// The force terms a scene has (one slot per term; `None` = absent, never evaluated), and the
/// noise intensity, which is not a drift term.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Terms {
    /// Gravity along +x.
    pub gravity: Option<Gravity>,
    /// The collector's field along +x.
    pub field: Option<Field>,
    /// The Coulomb sum.
    pub coulomb: Option<CoulombTerm>,
    /// The viscoelastic force and its stress law.
    pub viscoelastic: Option<Viscoelastic>,
    /// Surface tension.
    pub surface_tension: Option<SurfaceTension>,
    /// Air drag.
    pub drag: Option<Drag>,
    /// Lift.
    pub lift: Option<Lift>,
    /// Noise intensity `D_v` (m² s⁻³).
    pub noise: Option<f64>,
}

impl Terms {
    /// The terms of `scene`, with `derived` its derived constants and `noise` its intensity.
    /// (The caller has validated the scene; a term's constants come from the scene's
    /// material, air and conventions as they are now.)
    pub fn from_scene(scene: &Scene, derived: &Derived, noise: Option<f64>) -> Terms {
        let f = &scene.spec.forces;
        let m = &scene.material;
        Terms {
            gravity: f.gravity.as_ref().map(|g| Gravity { g: g.g_m_s2 }),
            field: f.field.as_ref().map(|e| Field { e0: e.potential_v / scene.spec.setup.collector_distance_m }),
            coulomb: f.coulomb.as_ref().map(|_| CoulombTerm),
            viscoelastic: f.viscoelastic.as_ref().map(|v| Viscoelastic {
                law: v.model,
                elastic_modulus: m.elastic_modulus,
                viscosity: m.viscosity,
                tau: derived.tau,
            }),
            surface_tension: f.surface_tension.as_ref().map(|_| SurfaceTension { alpha: m.surface_tension }),
            drag: f.drag.as_ref().map(|_| Drag { coefficient: derived.drag_coefficient, law: scene.conventions.drag }),
            lift: f.lift.as_ref().map(|_| Lift {
                density: scene.air.map_or(0.0, |a| a.density),
                length: scene.conventions.lift_length,
            }),
            noise,
        }
    }

    /// The stress law, if the viscoelastic term exists.
    pub fn stress_law(&self) -> Option<StressModel> {
        self.viscoelastic.map(|v| v.law)
    }

    /// The drag law, if the drag term exists.
    pub fn drag_law(&self) -> Option<DragLaw> {
        self.drag.map(|d| d.law)
    }

    /// The terms that are both present and in `mask` (the noise is not a drift term: kept).
    pub(crate) fn masked(&self, mask: TermMask) -> Terms {
        Terms {
            gravity: self.gravity.filter(|_| mask.gravity),
            field: self.field.filter(|_| mask.field),
            coulomb: self.coulomb.filter(|_| mask.coulomb),
            viscoelastic: self.viscoelastic.filter(|_| mask.viscoelastic),
            surface_tension: self.surface_tension.filter(|_| mask.surface_tension),
            drag: self.drag.filter(|_| mask.drag),
            lift: self.lift.filter(|_| mask.lift),
            noise: self.noise,
        }
    }

    /// Names of the drift's force terms, in the order of [`TermMask::only`].
    pub const NAMES: [&'static str; 7] = ["gravity", "field", "coulomb", "viscoelastic", "surface tension", "drag", "lift"];
}

/// Which force terms a drift evaluation includes (`JetModel::drift_with`); a term the
/// scene does not have stays absent whatever the mask says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct TermMask {
    pub gravity: bool,
    pub field: bool,
    pub coulomb: bool,
    pub viscoelastic: bool,
    pub surface_tension: bool,
    pub drag: bool,
    pub lift: bool,
}

impl TermMask {
    /// Every term: the drift.
    pub const ALL: TermMask =
        TermMask { gravity: true, field: true, coulomb: true, viscoelastic: true, surface_tension: true, drag: true, lift: true };
    /// No term.
    pub const NONE: TermMask =
        TermMask { gravity: false, field: false, coulomb: false, viscoelastic: false, surface_tension: false, drag: false, lift: false };
    /// The velocity-independent forces (BAOAB-J's B step, methods.md §1.11).
    pub const CONSERVATIVE: TermMask = TermMask { drag: false, lift: false, ..TermMask::ALL };
    /// The lift alone (inside BAOAB-J's D step).
    pub const LIFT: TermMask = TermMask { lift: true, ..TermMask::NONE };

    /// Term `i` of [`Terms::NAMES`] alone.
    pub fn only(i: usize) -> TermMask {
        let mut m = TermMask::NONE;
        match i {
            0 => m.gravity = true,
            1 => m.field = true,
            2 => m.coulomb = true,
            3 => m.viscoelastic = true,
            4 => m.surface_tension = true,
            5 => m.drag = true,
            _ => m.lift = true,
        }
        m
    }
}
