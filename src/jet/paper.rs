//! The paper's published numbers (Lauricella, Pisignano & Succi 2016, Tables 2 and 3) in SI,
//! and the rule by which jetsde's ensembles are compared with them.
//!
//! Both tables give mean ± "standard deviation of distribution" over ten trajectories per
//! case. For Table 2 that SD is between the ten first-hit values; for Table 3 it is the SD of
//! the pooled stationary samples (the fluctuation of Θ(t), λ(t), Λ(t)), not an error of the
//! mean.

/// A published value: observable name (the `summary.csv` spelling), unit, mean, SD.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Published {
    /// Observable, as jetsde's `summary.csv` names it.
    pub observable: &'static str,
    /// SI unit.
    pub unit: &'static str,
    /// The paper's mean.
    pub mean: f64,
    /// The paper's ± (standard deviation of the distribution).
    pub sd: f64,
}

impl Published {
    /// This Table 2 observable of a first hit (`None` for a Table 3 observable).
    pub fn of_first_hit(&self, h: &super::run::FirstHit) -> Option<f64> {
        match self.observable {
            "t_first" => Some(h.t_first),
            "v_jet" => Some(h.v_jet),
            "lambda" => Some(h.lambda),
            "tortuosity" => Some(h.tortuosity),
            _ => None,
        }
    }
}

const fn p(observable: &'static str, unit: &'static str, mean: f64, sd: f64) -> Published {
    Published { observable, unit, mean, sd }
}

/// Trajectories per case behind both tables.
pub const PAPER_TRAJECTORIES: f64 = 10.0;

/// Table 2 (first hit), cases I, II, III (v_flow = 0, −10, −20 m/s).
pub const TABLE2: [(u32, [Published; 4]); 3] = [
    (1, [p("t_first", "s", 1.0385e-2, 8e-6), p("v_jet", "m/s", 19.6, 0.2), p("lambda", "m", 1.728, 0.002), p("tortuosity", "1", 10.8, 0.1)]),
    (2, [p("t_first", "s", 1.058e-2, 1e-5), p("v_jet", "m/s", 19.3, 0.3), p("lambda", "m", 1.944, 0.007), p("tortuosity", "1", 12.1, 0.3)]),
    (3, [p("t_first", "s", 1.101e-2, 2e-5), p("v_jet", "m/s", 19.5, 0.4), p("lambda", "m", 2.148, 0.008), p("tortuosity", "1", 13.1, 0.4)]),
];

/// Table 3 (stationary regime): the full aperture Θ (the code's `angl`, model.md §4.12),
/// λ, and Λ as λ/h, JETSPIN's printed `rlp` (`tortuosity_collector`; see
/// [`super::observables::Stationary::tortuosity_collector`] for why not λ/|r_lead|).
pub const TABLE3: [(u32, [Published; 3]); 3] = [
    (1, [p("theta_full_deg", "deg", 28.1, 1.2), p("lambda_stationary", "m", 2.138, 0.022), p("tortuosity_collector", "1", 13.4, 0.1)]),
    (2, [p("theta_full_deg", "deg", 30.1, 2.8), p("lambda_stationary", "m", 2.66, 0.12), p("tortuosity_collector", "1", 16.7, 0.8)]),
    (3, [p("theta_full_deg", "deg", 29.6, 2.9), p("lambda_stationary", "m", 2.79, 0.13), p("tortuosity_collector", "1", 17.5, 0.9)]),
];

/// Table 2's tolerance for our mean: the paper's bar widened by the Monte-Carlo error of both
/// sides, `sd_paper + 1.96 √(se_ours² + (sd_paper/√10)²)`. The paper's bar is the SD over its
/// ten trajectories, so its own mean carries `sd_paper/√10`; `se_ours` is our SD over √N.
pub fn table2_tolerance(sd_paper: f64, se_ours: f64) -> f64 {
    sd_paper + 1.96 * (se_ours.powi(2) + (sd_paper / PAPER_TRAJECTORIES.sqrt()).powi(2)).sqrt()
}

/// Table 3's tolerance for our mean: `1.96 √(se_ours² + (sd_paper/√10)²)`, a 95 % bound on
/// the difference of the two means. The paper's ± is a fluctuation SD, not an error; its
/// mean's error is at most `sd_paper/√10` (each trajectory's time mean counted as one
/// sample, which overstates it when the fluctuations decorrelate within a run). `se_ours` is
/// the SD of our trajectories' time means over √N. The SDs themselves are compared as a
/// ratio, not tested.
pub fn table3_tolerance(sd_paper: f64, se_ours: f64) -> f64 {
    1.96 * (se_ours.powi(2) + (sd_paper / PAPER_TRAJECTORIES.sqrt()).powi(2)).sqrt()
}
