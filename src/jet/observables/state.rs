//! The exact state of [`Observations`], for ensembles split into shards (`jetsde ensemble
//! --shard`, `jetsde merge`): each trajectory's accumulators are saved so that the merge folds
//! them in trajectory order exactly as one unsharded run does. Every float is stored as its
//! IEEE-754 bit pattern (JSON numbers cannot hold NaN, and bits make the round trip exact by
//! construction); count arrays are stored sparsely (the density box has ~10⁶ cells, nearly all
//! empty for one trajectory).

use serde::{Deserialize, Serialize};

use super::*;

/// `(n, mean bits, m2 bits)` of a [`Moments`].
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
struct MomentsState(u64, u64, u64);

impl From<&Moments> for MomentsState {
    fn from(m: &Moments) -> Self {
        MomentsState(m.n, m.mean.to_bits(), m.m2.to_bits())
    }
}

impl From<MomentsState> for Moments {
    fn from(s: MomentsState) -> Self {
        Moments { n: s.0, mean: f64::from_bits(s.1), m2: f64::from_bits(s.2) }
    }
}

/// Non-zero entries `(index, count)` of a count array.
fn sparse<T: Copy + Into<u64>>(v: &[T]) -> Vec<(usize, u64)> {
    v.iter().enumerate().filter_map(|(i, &c)| (c.into() != 0).then_some((i, c.into()))).collect()
}

/// The dense array of `len` counts from [`sparse`]'s entries; an index or count out of range
/// is an error naming `what`.
fn dense<T: Copy + Default + TryFrom<u64>>(entries: &[(usize, u64)], len: usize, what: &str) -> Result<Vec<T>> {
    let mut v = vec![T::default(); len];
    for &(i, c) in entries {
        let slot = v.get_mut(i).ok_or_else(|| Error::invalid(what, i, format!("index beyond the {len} cells of the table")))?;
        *slot = T::try_from(c).map_err(|_| Error::invalid(what, c, "count out of range"))?;
    }
    Ok(v)
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct LogHistState {
    lo: u64,
    hi: u64,
    bins: usize,
    counts: Vec<(usize, u64)>,
    zeros: u64,
    under: u64,
    over: u64,
}

impl LogHistState {
    fn of(h: &LogHist) -> Self {
        LogHistState { lo: h.lo.to_bits(), hi: h.hi.to_bits(), bins: h.counts.len(), counts: sparse(&h.counts), zeros: h.zeros, under: h.under, over: h.over }
    }
    fn restore(&self, what: &str) -> Result<LogHist> {
        Ok(LogHist { lo: f64::from_bits(self.lo), hi: f64::from_bits(self.hi), counts: dense(&self.counts, self.bins, what)?, zeros: self.zeros, under: self.under, over: self.over })
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct SBinState {
    radius: LogHistState,
    curvature: LogHistState,
    curvature_moments: MomentsState,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct DensityState {
    dims: [usize; 3],
    cell: u64,
    origin: [u64; 3],
    counts: Vec<(usize, u64)>,
    inside: u64,
    outside: u64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct Map2State {
    side: usize,
    cell: u64,
    half_width: u64,
    counts: Vec<(usize, u64)>,
    outside: u64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct HistState {
    max: u64,
    bins: usize,
    counts: Vec<(usize, u64)>,
    over: u64,
    moments: MomentsState,
}

/// The bit-exact, serialisable state of an [`Observations`] (see the module docs).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ObservationsState {
    /// Θ full, Θ paper, λ, Λ, Λ_collector.
    stationary: Option<[MomentsState; 5]>,
    trajectory_means: Vec<[u64; 5]>,
    profiles: Option<Vec<SBinState>>,
    density: Option<DensityState>,
    deposition: Option<Map2State>,
    fibre_radius: Option<HistState>,
    samples: u64,
}

impl Observations {
    /// The exact state of the accumulators ([`Observations::from_state`] restores them bit for
    /// bit; the scratch space is not part of it).
    pub fn state(&self) -> ObservationsState {
        ObservationsState {
            stationary: self.stationary.as_ref().map(|s| {
                [(&s.theta_full_deg).into(), (&s.theta_paper_deg).into(), (&s.lambda).into(), (&s.tortuosity).into(), (&s.tortuosity_collector).into()]
            }),
            trajectory_means: self.trajectory_means.iter().map(|m| m.map(f64::to_bits)).collect(),
            profiles: self.profiles.as_ref().map(|bins| {
                bins.iter()
                    .map(|b| SBinState { radius: LogHistState::of(&b.radius), curvature: LogHistState::of(&b.curvature), curvature_moments: (&b.curvature_moments).into() })
                    .collect()
            }),
            density: self.density.as_ref().map(|d| DensityState {
                dims: d.dims,
                cell: d.cell.to_bits(),
                origin: d.origin.map(f64::to_bits),
                counts: sparse(&d.counts),
                inside: d.inside,
                outside: d.outside,
            }),
            deposition: self.deposition.as_ref().map(|m| Map2State {
                side: m.side,
                cell: m.cell.to_bits(),
                half_width: m.half_width.to_bits(),
                counts: sparse(&m.counts),
                outside: m.outside,
            }),
            fibre_radius: self.fibre_radius.as_ref().map(|h| HistState { max: h.max.to_bits(), bins: h.counts.len(), counts: sparse(&h.counts), over: h.over, moments: (&h.moments).into() }),
            samples: self.samples,
        }
    }

    /// Restore accumulators saved by [`Observations::state`]; `file` names the source in
    /// errors (a count array whose entries do not fit its table).
    pub fn from_state(s: &ObservationsState, file: &str) -> Result<Self> {
        let what = |t: &str| format!("{file}: {t}");
        let profiles = match &s.profiles {
            Some(bins) => Some(
                bins.iter()
                    .map(|b| {
                        Ok(SBin { radius: b.radius.restore(&what("profiles radius"))?, curvature: b.curvature.restore(&what("profiles curvature"))?, curvature_moments: b.curvature_moments.into() })
                    })
                    .collect::<Result<Vec<_>>>()?,
            ),
            None => None,
        };
        let density = match &s.density {
            Some(d) => Some(Density {
                dims: d.dims,
                cell: f64::from_bits(d.cell),
                origin: d.origin.map(f64::from_bits),
                counts: dense(&d.counts, d.dims.iter().product(), &what("density"))?,
                inside: d.inside,
                outside: d.outside,
            }),
            None => None,
        };
        let deposition = match &s.deposition {
            Some(m) => Some(Map2 {
                side: m.side,
                cell: f64::from_bits(m.cell),
                half_width: f64::from_bits(m.half_width),
                counts: dense(&m.counts, m.side * m.side, &what("deposition"))?,
                outside: m.outside,
            }),
            None => None,
        };
        let fibre_radius = match &s.fibre_radius {
            Some(h) => Some(Hist { max: f64::from_bits(h.max), counts: dense(&h.counts, h.bins, &what("fibre_radius"))?, over: h.over, moments: h.moments.into() }),
            None => None,
        };
        Ok(Observations {
            stationary: s.stationary.map(|m| Stationary {
                theta_full_deg: m[0].into(),
                theta_paper_deg: m[1].into(),
                lambda: m[2].into(),
                tortuosity: m[3].into(),
                tortuosity_collector: m[4].into(),
            }),
            trajectory_means: s.trajectory_means.iter().map(|m| m.map(f64::from_bits)).collect(),
            profiles,
            density,
            deposition,
            fibre_radius,
            samples: s.samples,
            arc: Vec::new(),
        })
    }
}
