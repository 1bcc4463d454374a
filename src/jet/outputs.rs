//! The scene's `[outputs]` table: which observables a run records, and their settings
//! (what each one is: [`super::observables`]). Plain configuration, validated on load, so
//! that the scene can hold it without knowing the observers.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

fn default_after() -> f64 {
    0.01
}

/// The `[outputs]` table of a scene.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputsTable {
    /// Start of the stationary window after the first hit (s).
    #[serde(default = "default_after")]
    pub after_first_hit_s: f64,
    /// Sampling interval of the late observables (s); every step when absent.
    pub sample_every_s: Option<f64>,
    /// Stationary Θ, λ, Λ.
    pub stationary: Option<StationaryTable>,
    /// Radius and curvature along s.
    pub profiles: Option<ProfilesTable>,
    /// Bead density field.
    pub density: Option<DensityTable>,
    /// Collector deposition map.
    pub deposition: Option<DepositionTable>,
    /// Deposited-fibre radius histogram.
    pub fibre_radius: Option<FibreRadiusTable>,
    /// Snapshot series.
    pub snapshots: Option<SnapshotsTable>,
    /// Log of every collector contact and removal (`impacts.csv`).
    pub impacts: Option<ImpactsTable>,
}

impl Default for OutputsTable {
    fn default() -> Self {
        OutputsTable {
            after_first_hit_s: default_after(),
            sample_every_s: None,
            stationary: None,
            profiles: None,
            density: None,
            deposition: None,
            fibre_radius: None,
            snapshots: None,
            impacts: None,
        }
    }
}

/// `[outputs.stationary]` (no keys).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StationaryTable {}

fn default_s_bins() -> usize {
    20
}

/// `[outputs.profiles]`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProfilesTable {
    /// Number of equal bins of s on [0, 1].
    #[serde(default = "default_s_bins")]
    pub s_bins: usize,
}

fn default_box() -> [f64; 3] {
    [0.16, 0.08, 0.08]
}
fn default_cell() -> f64 {
    1e-3
}

/// `[outputs.density]`: box `[0, L_x] × [−L_y/2, L_y/2] × [−L_z/2, L_z/2]`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DensityTable {
    /// Box edge lengths (m).
    #[serde(default = "default_box")]
    pub box_m: [f64; 3],
    /// Cubic cell edge (m).
    #[serde(default = "default_cell")]
    pub cell_m: f64,
}

fn default_half_width() -> f64 {
    0.04
}

/// `[outputs.deposition]`: square map `[−w, w]²` over (y, z).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DepositionTable {
    /// Half width `w` (m).
    #[serde(default = "default_half_width")]
    pub half_width_m: f64,
    /// Square cell edge (m).
    #[serde(default = "default_cell")]
    pub cell_m: f64,
}

fn default_rmax() -> f64 {
    2e-5
}
fn default_rbins() -> usize {
    80
}

/// `[outputs.fibre_radius]`: equal bins on `[0, max_m]`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FibreRadiusTable {
    /// Upper end of the histogram (m); larger radii are counted as overflow.
    #[serde(default = "default_rmax")]
    pub max_m: f64,
    /// Number of bins.
    #[serde(default = "default_rbins")]
    pub bins: usize,
}

/// `[outputs.snapshots]`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SnapshotsTable {
    /// Interval between frames (s).
    pub every_s: f64,
}

/// `[outputs.impacts]` (no keys).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImpactsTable {}

/// Largest field the density/deposition grids may allocate (cells): 8·10⁷ cells of u32 is
/// 320 MB per trajectory, beyond which a finer grid is almost certainly a typo.
const MAX_CELLS: f64 = 8e7;

impl OutputsTable {
    /// Validate; errors name `file` and the key.
    pub fn validate(&self, file: &str) -> Result<()> {
        let err = |key: &str, value: String, reason: &str| Error::Scene { file: file.to_string(), key: key.to_string(), reason: format!("value {value}: {reason}") };
        let positive = |key: &str, v: f64| if v > 0.0 && v.is_finite() { Ok(()) } else { Err(err(key, v.to_string(), "must be a positive finite number")) };
        if !(self.after_first_hit_s >= 0.0 && self.after_first_hit_s.is_finite()) {
            return Err(err("outputs.after_first_hit_s", self.after_first_hit_s.to_string(), "must be zero or a positive time in seconds"));
        }
        if let Some(s) = self.sample_every_s {
            positive("outputs.sample_every_s", s)?;
        }
        if let Some(p) = &self.profiles {
            if p.s_bins == 0 || p.s_bins > 10_000 {
                return Err(err("outputs.profiles.s_bins", p.s_bins.to_string(), "must be between 1 and 10000"));
            }
        }
        if let Some(d) = &self.density {
            for (i, l) in d.box_m.iter().enumerate() {
                positive(&format!("outputs.density.box_m[{i}]"), *l)?;
            }
            positive("outputs.density.cell_m", d.cell_m)?;
            let cells: f64 = d.box_m.iter().map(|l| (l / d.cell_m).ceil()).product();
            if cells > MAX_CELLS {
                return Err(err("outputs.density.cell_m", d.cell_m.to_string(), &format!("gives {cells:.3e} cells; at most {MAX_CELLS:.0e} (use a coarser cell or a smaller box)")));
            }
        }
        if let Some(d) = &self.deposition {
            positive("outputs.deposition.half_width_m", d.half_width_m)?;
            positive("outputs.deposition.cell_m", d.cell_m)?;
            let cells = (2.0 * d.half_width_m / d.cell_m).ceil().powi(2);
            if cells > MAX_CELLS {
                return Err(err("outputs.deposition.cell_m", d.cell_m.to_string(), &format!("gives {cells:.3e} cells; at most {MAX_CELLS:.0e}")));
            }
        }
        if let Some(f) = &self.fibre_radius {
            positive("outputs.fibre_radius.max_m", f.max_m)?;
            if f.bins == 0 || f.bins > 1_000_000 {
                return Err(err("outputs.fibre_radius.bins", f.bins.to_string(), "must be between 1 and 1000000"));
            }
        }
        if let Some(s) = &self.snapshots {
            positive("outputs.snapshots.every_s", s.every_s)?;
        }
        Ok(())
    }

    /// Whether any observable samples the stationary window.
    pub fn has_late(&self) -> bool {
        self.stationary.is_some() || self.profiles.is_some() || self.density.is_some() || self.deposition.is_some() || self.fibre_radius.is_some()
    }
}
