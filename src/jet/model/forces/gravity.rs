//! Gravity, `m_k g x̂` (model.md §4.4 item 1).

use super::super::V3;

/// Gravity along +x (towards the collector).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gravity {
    /// `g` (m s⁻²).
    pub g: f64,
}

impl Gravity {
    /// Adds `m g x̂` to `f` for a bead of mass `mass`.
    #[inline(always)]
    pub fn add(&self, f: &mut V3, mass: f64) {
        f.x += mass * self.g;
    }
}
