//! A path that answers one prescribed interval with given increments.
//!
//! The stability and weak studies probe a scheme's one-step map `X₁ = Φ_h(X₀; ΔW, ΔZ)` with
//! chosen increments (stratified `ΔW` with its Lévy area, unit vectors, zeros). Running that
//! step through the solve loop on this path, rather than calling the scheme directly, keeps the
//! studies on the one loop (its failure and divergence checks included). Any other interval is
//! a [`Error::PathQuery`], never an invented draw.

use super::BrownianPath;
use crate::error::{Error, Result};

/// The increments of one interval `[t0, t1]` (module docs).
#[derive(Debug, Clone)]
pub struct Replay {
    t0: f64,
    t1: f64,
    dw: Vec<f64>,
    dz: Vec<f64>,
}

impl Replay {
    /// `dim` Wiener components, no interval set yet.
    pub fn new(dim: usize) -> Self {
        Replay { t0: f64::NAN, t1: f64::NAN, dw: vec![0.0; dim], dz: vec![0.0; dim] }
    }

    /// Answer `[t0, t1]` with `ΔW = dw` and `ΔZ = dz` (each of length [`BrownianPath::dim`]).
    pub fn set(&mut self, t0: f64, t1: f64, dw: &[f64], dz: &[f64]) {
        self.t0 = t0;
        self.t1 = t1;
        self.dw.copy_from_slice(dw);
        self.dz.copy_from_slice(dz);
    }
}

impl BrownianPath for Replay {
    fn dim(&self) -> usize {
        self.dw.len()
    }

    fn increment(&mut self, t0: f64, t1: f64, dw: &mut [f64], dz: Option<&mut [f64]>) -> Result<()> {
        if t0 != self.t0 || t1 != self.t1 {
            return Err(Error::PathQuery {
                t0,
                t1,
                reason: format!("this path replays the increments of [{:e}, {:e}] only", self.t0, self.t1),
            });
        }
        dw.copy_from_slice(&self.dw);
        if let Some(dz) = dz {
            dz.copy_from_slice(&self.dz);
        }
        Ok(())
    }

    fn set_keys(&mut self, _keys: &[u64]) {}
}
