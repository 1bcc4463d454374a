//! Late-dynamics observables of the paper (§ "Late dynamics", Tables 3, Figs. 5–8): the
//! stationary means of Θ, λ, Λ, the radius and curvature of the jet along its normalised
//! arclength `s`, the bead density field in the paper's 16×8×8 cm box with 1 mm cells, the
//! deposition map on the collector over (y, z), and the histogram of the deposited-fibre
//! radius; plus snapshot series and the log of every collector contact and removal.
//!
//! An observable exists only when its table is present in the scene's `[outputs]`:
//!
//! ```toml
//! [outputs]
//! after_first_hit_s = 0.01   # the stationary window starts this long after t_first
//! sample_every_s = 1e-6      # default: every step
//! [outputs.stationary]       # Θ, λ, Λ time means (Table 3)
//! [outputs.profiles]         # radius and curvature along s (Fig. 8)
//! s_bins = 20
//! [outputs.density]          # the paper's box: x ∈ [0, 16] cm, y, z ∈ [−4, 4] cm
//! box_m = [0.16, 0.08, 0.08]
//! cell_m = 1.0e-3
//! [outputs.deposition]       # collector map over y, z ∈ [−half_width, half_width]
//! [outputs.fibre_radius]     # histogram of the radius of removed (deposited) beads
//! [outputs.snapshots]        # XYZ + VTK frames during the run
//! every_s = 1.0e-3
//! [outputs.impacts]          # every collector contact and removal, a row each (impacts.csv)
//! ```
//!
//! **Impacts** (`[outputs.impacts]`, no keys; absent ⇒ nothing is recorded). Unlike the late
//! observables it is not windowed: from t = 0 to the end of the run (a first-hit run included,
//! whose last row is the leading bead's contact) every event is one row of `impacts.csv`
//! ([`IMPACTS_HEADER`]), written and flushed the step it happens (`jetsde run`: `OUT/impacts.csv`;
//! `jetsde ensemble`: `OUT/impacts/trajectory_NNNN.csv`, one file per trajectory):
//! * `event = contact`: a free bead reached x = h and froze (model.md §4.7). `t` is the contact
//!   time located inside the step (the same as `t_first` for the leading bead's contact);
//!   `speed`, `v_x`, `v_y`, `v_z` its velocity at the end of the step, which it keeps while
//!   frozen (JETSPIN's impact velocity, model.md §4.5); `y`, `z` the contact point. `tip = 1`
//!   when the bead was the leading one (JETSPIN's first bead i0) as the step began: the first
//!   such row is the first hit (`result.json`, `first_hit.csv`), other contacts have `tip = 0`.
//! * `event = removal`: the leading bead was removed because it and the bead behind it are
//!   both frozen (model.md §4.7); `t` is the end of that step, `speed` and `v_*` the velocity
//!   it carried (the `vc` of JETSPIN's print, model.md §4.12, is the mean `speed` of the
//!   removals of a print interval), `y`, `z` its position, `radius` its deposited-fibre radius
//!   `a0 √(l_step/l)` (JETSPIN's `rc`). Removal rows have `tip = 1` (the removed bead is
//!   always the leading one); contact rows have `radius` empty.
//!
//! `bead_id` is the bead's permanent id (0 the initial bead, then in order of creation), so a
//! removal row names the contact row of the same bead.
//!
//! **The stationary window.** The paper discards "the early dynamics" before averaging but
//! does not say where it ends. JETSPIN's input-3 log is stationary from 0.02 s on with
//! t_first ≈ 0.0104 s, i.e. about one t_first after the first contact; the default
//! `after_first_hit_s = 0.01` s follows that. Every late observable (all but snapshots)
//! samples only inside the window `[t_first + after_first_hit_s, end]`; a run that ends
//! before the window opens reports zero samples (and the CLI warns), never a mean of nothing.
//!
//! **Definitions** (bead 1 is the newest bead next to the nozzle, bead N the leading one):
//! * `s_k = Σ_{j≤k} l_j / λ` with `l_j = |r_j − r_{j−1}|`, `r_0` the nozzle point: `s = 0`
//!   at the nozzle, `s = 1` at the leading bead ("the filament at the collector").
//! * radius of bead k: the radius of its upstream element, `a_k = √(V_k/(π l_k))` (model.md §4.3).
//! * curvature of bead k < N: the circumcircle through r_{k+1}, r_k, r_{k−1} as the model
//!   computes it (the pending bead, if any, as bead 1's upstream point); the leading bead has
//!   none and is not counted in the curvature profile.
//! * density: positions of the free (not frozen) beads; frozen beads sit on the plane x = h,
//!   the box's face, and are deposited fibre, not jet. ρ̃ = count / (beads sampled inside the
//!   box), so ρ̃ sums to 1 over the box; the fraction outside the box is reported.
//! * deposition: the (y, z) contact point of every bead that freezes inside the window.
//! * fibre radius: `a0 √(l_step/l)` of every bead removed inside the window, `l` its distance
//!   to the next bead at removal (JETSPIN's `rc`, model.md §4.12).
//! * stationary means: time means over the window of Θ (both the paper's `atan` half angle
//!   and the full aperture `2 atan`, the one Table 3 reports), λ and Λ (both λ/|r_lead| and
//!   λ/h, JETSPIN's `rlp`, the one Table 3 reports: [`Stationary::tortuosity_collector`]), with their time
//!   standard deviation. Across an ensemble, the mean is the mean of the trajectories' time
//!   means; the paper's "standard deviation of distribution" is read as the SD of all samples
//!   pooled over trajectories (Θ's ±1.2–2.9° cannot be a spread of 0.5-s time means), and the
//!   standard error of the mean comes from the spread of the trajectory means.

use std::io::Write;
use std::path::Path;

use serde::Serialize;

use super::model::JetModel;
pub use super::outputs::{DensityTable, DepositionTable, FibreRadiusTable, ImpactsTable, OutputsTable, ProfilesTable, SnapshotsTable, StationaryTable};
use crate::error::{Error, Result};
use crate::output::{num, CsvOut};

mod state;
mod write;

pub use state::ObservationsState;

type V3 = nalgebra::Vector3<f64>;


/// Columns of `impacts.csv` (see the module docs).
pub const IMPACTS_HEADER: &[&str] = &["event", "t", "bead_id", "tip", "speed", "v_x", "v_y", "v_z", "y", "z", "radius"];

/// Writer of `impacts.csv`: a row per collector contact or removal, flushed at every event.
#[derive(Debug)]
pub struct Impacts {
    out: CsvOut,
}

impl Impacts {
    /// Create (truncate) the file at `path` and write the header.
    pub fn create(path: &Path) -> Result<Self> {
        Ok(Impacts { out: CsvOut::create(path, IMPACTS_HEADER)? })
    }

    #[allow(clippy::too_many_arguments)]
    fn row(&mut self, event: &str, t: f64, id: u64, tip: bool, v: [f64; 3], y: f64, z: f64, radius: Option<f64>) -> Result<()> {
        let speed = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        self.out.row([
            event.to_string(),
            num(t),
            id.to_string(),
            (tip as u8).to_string(),
            num(speed),
            num(v[0]),
            num(v[1]),
            num(v[2]),
            num(y),
            num(z),
            radius.map(num).unwrap_or_default(),
        ])
    }

    /// Bead `id` froze at the collector at time `t` (located contact) with velocity `v` at
    /// (y, z); `tip`: it was the leading bead.
    pub fn contact(&mut self, t: f64, id: u64, tip: bool, v: [f64; 3], y: f64, z: f64) -> Result<()> {
        self.row("contact", t, id, tip, v, y, z, None)
    }

    /// Bead `id` (the leading one) was removed at `t` carrying velocity `v`, at (y, z), with
    /// deposited-fibre radius `radius`.
    pub fn removal(&mut self, t: f64, id: u64, v: [f64; 3], y: f64, z: f64, radius: f64) -> Result<()> {
        self.row("removal", t, id, true, v, y, z, Some(radius))
    }

    /// Flush the rows written so far.
    pub fn flush(&mut self) -> Result<()> {
        self.out.flush()
    }

    /// The run ended: the file is complete (renamed from `.partial`).
    pub fn finish(self) -> Result<()> {
        self.out.finish()
    }
}


/// Running mean and variance (Welford), mergeable (Chan et al.).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Moments {
    /// Samples.
    pub n: u64,
    /// Mean.
    pub mean: f64,
    /// Sum of squared deviations.
    pub m2: f64,
}

impl Moments {
    /// Add a sample.
    pub fn push(&mut self, x: f64) {
        self.n += 1;
        let d = x - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (x - self.mean);
    }
    /// Combine with another accumulator.
    pub fn merge(&mut self, o: &Moments) {
        if o.n == 0 {
            return;
        }
        if self.n == 0 {
            *self = *o;
            return;
        }
        let n = self.n + o.n;
        let d = o.mean - self.mean;
        self.mean += d * o.n as f64 / n as f64;
        self.m2 += o.m2 + d * d * (self.n as f64 * o.n as f64) / n as f64;
        self.n = n;
    }
    /// Sample standard deviation (NaN below two samples).
    pub fn sd(&self) -> f64 {
        if self.n > 1 { (self.m2 / (self.n - 1) as f64).sqrt() } else { f64::NAN }
    }
    /// Mean, NaN without samples.
    pub fn mean_or_nan(&self) -> f64 {
        if self.n > 0 { self.mean } else { f64::NAN }
    }
}

/// Histogram on log-spaced bins over `[lo, hi]`, with separate counts of zeros, of values in
/// `(0, lo)` and above `hi`; quantiles by interpolation linear in log x inside a bin.
#[derive(Debug, Clone, PartialEq)]
pub struct LogHist {
    lo: f64,
    hi: f64,
    counts: Vec<u64>,
    zeros: u64,
    under: u64,
    over: u64,
}

impl LogHist {
    /// `bins` log-spaced bins on `[lo, hi]`.
    pub fn new(lo: f64, hi: f64, bins: usize) -> Self {
        LogHist { lo, hi, counts: vec![0; bins], zeros: 0, under: 0, over: 0 }
    }
    /// Add a sample (NaN is ignored by the caller's contract: it is counted as overflow so a
    /// NaN cannot disappear silently).
    pub fn push(&mut self, x: f64) {
        if x == 0.0 {
            self.zeros += 1;
        } else if x < self.lo && x > 0.0 {
            self.under += 1;
        } else if !(x < self.hi) || x < 0.0 {
            self.over += 1;
        } else {
            let nb = self.counts.len();
            let i = (((x / self.lo).ln() / (self.hi / self.lo).ln()) * nb as f64) as usize;
            self.counts[i.min(nb - 1)] += 1;
        }
    }
    /// Total samples.
    pub fn total(&self) -> u64 {
        self.zeros + self.under + self.over + self.counts.iter().sum::<u64>()
    }
    /// Samples outside `[lo, hi)` other than zeros.
    pub fn out_of_range(&self) -> u64 {
        self.under + self.over
    }
    /// Add another histogram of the same bins.
    pub fn merge(&mut self, o: &LogHist) {
        for (a, b) in self.counts.iter_mut().zip(&o.counts) {
            *a += b;
        }
        self.zeros += o.zeros;
        self.under += o.under;
        self.over += o.over;
    }
    /// The `q`-quantile (NaN if empty). Quantiles falling among zeros are 0; among the
    /// under/overflow they are clamped to `lo`/`hi` (the out-of-range count is reported).
    pub fn quantile(&self, q: f64) -> f64 {
        let total = self.total();
        if total == 0 {
            return f64::NAN;
        }
        let target = q * total as f64;
        let mut c = self.zeros as f64;
        if target <= c {
            return 0.0;
        }
        c += self.under as f64;
        if target <= c {
            return self.lo;
        }
        let nb = self.counts.len();
        let ratio = (self.hi / self.lo).ln() / nb as f64;
        for (i, &k) in self.counts.iter().enumerate() {
            if k > 0 && target <= c + k as f64 {
                let frac = (target - c) / k as f64;
                return self.lo * ((i as f64 + frac) * ratio).exp();
            }
            c += k as f64;
        }
        self.hi
    }
}

/// Profile of one s-bin.
#[derive(Debug, Clone, PartialEq)]
pub struct SBin {
    /// Radius samples (m).
    pub radius: LogHist,
    /// Curvature samples (1/m).
    pub curvature: LogHist,
    /// Curvature moments (1/m).
    pub curvature_moments: Moments,
}

/// Stationary means of one run or an ensemble.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Stationary {
    /// Full cone aperture `2 atan(yz/|x|)` (degrees): Table 3's Θ.
    pub theta_full_deg: Moments,
    /// The paper's formula `atan(yz/|x|)` (degrees), the half angle.
    pub theta_paper_deg: Moments,
    /// Jet length λ (m).
    pub lambda: Moments,
    /// Tortuosity Λ = λ/|r_lead| (model.md §4.12, the leading bead's distance from the
    /// origin; Table 2's definition).
    pub tortuosity: Moments,
    /// λ/h with h the collector distance: JETSPIN's printed `rlp`. Table 3's Λ is this one:
    /// in the stationary regime the leading bead is the frozen bead on the collector, ~4 cm
    /// off the axis, so `|r_lead|` exceeds h by ~3 % and the two differ by that much, and the
    /// paper's Table 3 Λ equals its λ/16 cm in all three cases (13.36, 16.6, 17.4 against
    /// 13.4, 16.7, 17.5) while its λ/|r_lead| would be ~3 % lower.
    pub tortuosity_collector: Moments,
}

impl Stationary {
    fn merge(&mut self, o: &Stationary) {
        self.theta_full_deg.merge(&o.theta_full_deg);
        self.theta_paper_deg.merge(&o.theta_paper_deg);
        self.lambda.merge(&o.lambda);
        self.tortuosity.merge(&o.tortuosity);
        self.tortuosity_collector.merge(&o.tortuosity_collector);
    }
}

/// A uniform 3-D grid of counts.
#[derive(Debug, Clone, PartialEq)]
pub struct Density {
    /// Cells along x, y, z.
    pub dims: [usize; 3],
    /// Cell edge (m).
    pub cell: f64,
    /// Lower corner (m).
    pub origin: [f64; 3],
    /// Counts, x fastest.
    pub counts: Vec<u32>,
    /// Samples inside the box.
    pub inside: u64,
    /// Samples outside.
    pub outside: u64,
}

impl Density {
    fn new(t: &DensityTable) -> Self {
        let dims = t.box_m.map(|l| (l / t.cell_m).round().max(1.0) as usize);
        Density {
            dims,
            cell: t.cell_m,
            origin: [0.0, -0.5 * t.box_m[1], -0.5 * t.box_m[2]],
            counts: vec![0; dims[0] * dims[1] * dims[2]],
            inside: 0,
            outside: 0,
        }
    }
    fn push(&mut self, r: V3) {
        let c = [r.x, r.y, r.z];
        let mut idx = [0usize; 3];
        for d in 0..3 {
            let f = (c[d] - self.origin[d]) / self.cell;
            if !(f >= 0.0 && f < self.dims[d] as f64) {
                self.outside += 1;
                return;
            }
            idx[d] = f as usize;
        }
        let i = idx[0] + self.dims[0] * (idx[1] + self.dims[1] * idx[2]);
        self.counts[i] = self.counts[i].saturating_add(1);
        self.inside += 1;
    }
    fn merge(&mut self, o: &Density) {
        for (a, b) in self.counts.iter_mut().zip(&o.counts) {
            *a = a.saturating_add(*b);
        }
        self.inside += o.inside;
        self.outside += o.outside;
    }
}

/// A square 2-D grid of counts over (y, z).
#[derive(Debug, Clone, PartialEq)]
pub struct Map2 {
    /// Cells per side.
    pub side: usize,
    /// Cell edge (m).
    pub cell: f64,
    /// Half width (m).
    pub half_width: f64,
    /// Counts, y fastest.
    pub counts: Vec<u64>,
    /// Contacts outside the map.
    pub outside: u64,
}

impl Map2 {
    fn new(t: &DepositionTable) -> Self {
        let side = (2.0 * t.half_width_m / t.cell_m).round().max(1.0) as usize;
        Map2 { side, cell: t.cell_m, half_width: t.half_width_m, counts: vec![0; side * side], outside: 0 }
    }
    fn push(&mut self, y: f64, z: f64) {
        let fy = (y + self.half_width) / self.cell;
        let fz = (z + self.half_width) / self.cell;
        let s = self.side as f64;
        if !(fy >= 0.0 && fy < s && fz >= 0.0 && fz < s) {
            self.outside += 1;
            return;
        }
        self.counts[fy as usize + self.side * fz as usize] += 1;
    }
    fn merge(&mut self, o: &Map2) {
        for (a, b) in self.counts.iter_mut().zip(&o.counts) {
            *a += b;
        }
        self.outside += o.outside;
    }
    /// Total contacts inside the map.
    pub fn inside(&self) -> u64 {
        self.counts.iter().sum()
    }
}

/// Equal bins on `[0, max]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Hist {
    /// Upper end (m).
    pub max: f64,
    /// Counts.
    pub counts: Vec<u64>,
    /// Samples above `max` (or not finite).
    pub over: u64,
    /// Moments of all samples.
    pub moments: Moments,
}

impl Hist {
    fn push(&mut self, x: f64) {
        self.moments.push(x);
        let f = x / self.max * self.counts.len() as f64;
        if f >= 0.0 && f < self.counts.len() as f64 {
            self.counts[f as usize] += 1;
        } else {
            self.over += 1;
        }
    }
    fn merge(&mut self, o: &Hist) {
        for (a, b) in self.counts.iter_mut().zip(&o.counts) {
            *a += b;
        }
        self.over += o.over;
        self.moments.merge(&o.moments);
    }
}

/// Accumulated late observables of one trajectory (or, merged, of an ensemble).
#[derive(Debug, Clone)]
pub struct Observations {
    /// Stationary Θ, λ, Λ.
    pub stationary: Option<Stationary>,
    /// Per-trajectory time means (for the ensemble's between-trajectory spread).
    pub trajectory_means: Vec<[f64; 5]>,
    /// Profiles along s.
    pub profiles: Option<Vec<SBin>>,
    /// Density field.
    pub density: Option<Density>,
    /// Deposition map.
    pub deposition: Option<Map2>,
    /// Fibre-radius histogram.
    pub fibre_radius: Option<Hist>,
    /// Late-window samples taken.
    pub samples: u64,
    /// Scratch: cumulative arclength per bead (reused, grows only).
    arc: Vec<f64>,
}

impl Observations {
    /// Empty accumulators for the tables present in `t`.
    pub fn new(t: &OutputsTable) -> Self {
        Observations {
            stationary: t.stationary.as_ref().map(|_| Stationary::default()),
            trajectory_means: Vec::new(),
            profiles: t.profiles.as_ref().map(|p| {
                (0..p.s_bins)
                    .map(|_| SBin {
                        // 1e-8..1e-2 m in 600 bins: 2.3 % per bin, far below the spread of a
                        // jet radius; quantiles interpolate inside a bin.
                        radius: LogHist::new(1e-8, 1e-2, 600),
                        // Curvature radii from 0.1 µm to 10 m.
                        curvature: LogHist::new(1e-1, 1e7, 800),
                        curvature_moments: Moments::default(),
                    })
                    .collect()
            }),
            density: t.density.as_ref().map(Density::new),
            deposition: t.deposition.as_ref().map(Map2::new),
            fibre_radius: t.fibre_radius.as_ref().map(|f| Hist { max: f.max_m, counts: vec![0; f.bins], over: 0, moments: Moments::default() }),
            samples: 0,
            arc: Vec::new(),
        }
    }

    /// Sample the state `x` at `t` (inside the window).
    pub fn sample(&mut self, model: &JetModel, x: &[f64], t: f64) {
        self.samples += 1;
        let n = model.n();
        if n == 0 {
            return;
        }
        let r0 = model.nozzle.position(t);
        if self.arc.len() < n + 1 {
            self.arc.resize(n + 1, 0.0);
        }
        self.arc[0] = 0.0;
        let mut prev = r0;
        for k in 1..=n {
            let r = JetModel::r(x, k);
            self.arc[k] = self.arc[k - 1] + (r - prev).norm();
            prev = r;
        }
        let lambda = self.arc[n];
        if let Some(st) = self.stationary.as_mut() {
            let lead = JetModel::r(x, n);
            let yz = (lead.y * lead.y + lead.z * lead.z).sqrt();
            let half = (yz / lead.x.abs()).atan().to_degrees();
            st.theta_paper_deg.push(half);
            st.theta_full_deg.push(2.0 * half);
            st.lambda.push(lambda);
            st.tortuosity.push(lambda / lead.norm());
            st.tortuosity_collector.push(lambda / model.collector);
        }
        if let Some(bins) = self.profiles.as_mut() {
            let nb = bins.len();
            let bin = |s: f64| ((s * nb as f64) as usize).min(nb - 1);
            let upstream0 = match model.pending {
                Some(_) => model.pending_position(r0, JetModel::r(x, 1)),
                None => r0,
            };
            for k in 1..=n {
                let l = self.arc[k] - self.arc[k - 1];
                let s = if lambda > 0.0 { self.arc[k] / lambda } else { 0.0 };
                let b = &mut bins[bin(s)];
                b.radius.push((model.beads.volume[k - 1] / (std::f64::consts::PI * l)).sqrt());
                if k < n {
                    let up = if k == 1 { upstream0 } else { JetModel::r(x, k - 1) };
                    let (kappa, _) = JetModel::curvature(JetModel::r(x, k + 1), JetModel::r(x, k), up);
                    b.curvature.push(kappa);
                    b.curvature_moments.push(kappa);
                }
            }
        }
        if let Some(d) = self.density.as_mut() {
            for k in 1..=n {
                if !model.beads.frozen[k - 1] {
                    d.push(JetModel::r(x, k));
                }
            }
        }
    }

    /// A bead froze at the collector at (y, z) inside the window.
    pub fn contact(&mut self, y: f64, z: f64) {
        if let Some(m) = self.deposition.as_mut() {
            m.push(y, z);
        }
    }

    /// A bead of deposited-fibre radius `a` was removed inside the window.
    pub fn removal(&mut self, a: f64) {
        if let Some(h) = self.fibre_radius.as_mut() {
            h.push(a);
        }
    }

    /// Close one trajectory: remember its time means for the ensemble spread.
    pub fn finish_trajectory(&mut self) {
        if let Some(s) = &self.stationary {
            self.trajectory_means.push([
                s.theta_full_deg.mean_or_nan(),
                s.theta_paper_deg.mean_or_nan(),
                s.lambda.mean_or_nan(),
                s.tortuosity.mean_or_nan(),
                s.tortuosity_collector.mean_or_nan(),
            ]);
        }
    }

    /// Add another trajectory's (or ensemble's) observations with the same tables.
    pub fn merge(&mut self, o: &Observations) {
        if let (Some(a), Some(b)) = (self.stationary.as_mut(), &o.stationary) {
            a.merge(b);
        }
        self.trajectory_means.extend_from_slice(&o.trajectory_means);
        if let (Some(a), Some(b)) = (self.profiles.as_mut(), &o.profiles) {
            for (x, y) in a.iter_mut().zip(b) {
                x.radius.merge(&y.radius);
                x.curvature.merge(&y.curvature);
                x.curvature_moments.merge(&y.curvature_moments);
            }
        }
        if let (Some(a), Some(b)) = (self.density.as_mut(), &o.density) {
            a.merge(b);
        }
        if let (Some(a), Some(b)) = (self.deposition.as_mut(), &o.deposition) {
            a.merge(b);
        }
        if let (Some(a), Some(b)) = (self.fibre_radius.as_mut(), &o.fibre_radius) {
            a.merge(b);
        }
        self.samples += o.samples;
    }

    /// Rows of the stationary summary: (name, unit, mean of trajectory means, pooled sample
    /// SD, SE from the trajectory means, trajectories, samples).
    pub fn stationary_rows(&self) -> Vec<(&'static str, &'static str, f64, f64, f64, usize, u64)> {
        let Some(s) = &self.stationary else { return Vec::new() };
        let items: [(&str, &str, &Moments); 5] = [
            ("theta_full_deg", "deg", &s.theta_full_deg),
            ("theta_paper_deg", "deg", &s.theta_paper_deg),
            ("lambda_stationary", "m", &s.lambda),
            ("tortuosity_stationary", "1", &s.tortuosity),
            ("tortuosity_collector", "1", &s.tortuosity_collector),
        ];
        items
            .iter()
            .enumerate()
            .map(|(i, (name, unit, m))| {
                let means: Vec<f64> = self.trajectory_means.iter().map(|v| v[i]).filter(|v| v.is_finite()).collect();
                let nt = means.len();
                let (mean, se) = if nt > 0 {
                    let s = crate::stats::mean_sd(&means);
                    (s.mean, s.se)
                } else {
                    (m.mean_or_nan(), f64::NAN)
                };
                (*name, *unit, mean, m.sd(), se, nt, m.n)
            })
            .collect()
    }

}

/// The late-observable driver of a run: when the window opens, what to sample when.
#[derive(Debug, Clone)]
pub struct Late {
    /// Accumulators.
    pub obs: Observations,
    /// Seconds after t_first at which the window opens.
    pub after: f64,
    /// Steps between samples.
    pub every: u64,
}

impl Late {
    /// From the scene's table and the run's step.
    pub fn new(t: &OutputsTable, dt: f64) -> Self {
        let every = t.sample_every_s.map(|s| ((s / dt).round() as u64).max(1)).unwrap_or(1);
        Late { obs: Observations::new(t), after: t.after_first_hit_s, every }
    }
    /// Whether `t` is inside the window given the first hit (if any).
    pub fn open(&self, t: f64, t_first: Option<f64>) -> bool {
        t_first.is_some_and(|tf| t >= tf + self.after)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moments_merge_equals_pooled() {
        let xs: Vec<f64> = (0..50).map(|i| ((i * 37) % 11) as f64 * 0.3 - 1.0).collect();
        let mut all = Moments::default();
        xs.iter().for_each(|&x| all.push(x));
        let (mut a, mut b) = (Moments::default(), Moments::default());
        xs[..17].iter().for_each(|&x| a.push(x));
        xs[17..].iter().for_each(|&x| b.push(x));
        a.merge(&b);
        assert_eq!(a.n, all.n);
        assert!((a.mean - all.mean).abs() < 1e-14);
        assert!((a.sd() - all.sd()).abs() < 1e-13);
    }

    #[test]
    fn log_hist_quantiles_of_known_sample() {
        // 1..=1000 µm uniformly: the median is 500.5 µm; bins of 2.3 % bound the error.
        let mut h = LogHist::new(1e-8, 1e-2, 600);
        for i in 1..=1000 {
            h.push(i as f64 * 1e-6);
        }
        let m = h.quantile(0.5);
        assert!((m / 500.5e-6 - 1.0).abs() < 0.025, "median {m}");
        let q = h.quantile(0.25);
        assert!((q / 250.5e-6 - 1.0).abs() < 0.025, "q25 {q}");
        h.push(0.0);
        h.push(1.0);
        assert_eq!(h.total(), 1002);
        assert_eq!(h.out_of_range(), 1);
        assert_eq!(h.quantile(0.0), 0.0);
    }
}
