//! Summary statistics shared by the studies and the jet's ensembles: mean, sample standard
//! deviation and standard error. (Two spellings of the same estimator remain, `mean_sd` and
//! `mean_se`; they differ in the last bit — `powi(2)` against a product — and pinned outputs
//! depend on each, so they are kept apart until the pins are retaken.)

/// Summary statistic of an ensemble: mean, sample standard deviation and standard error
/// (the jet's ensembles, Tables 2 and 3).
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct MeanSd {
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation.
    pub sd: f64,
    /// Standard error of the mean.
    pub se: f64,
    /// Number of trajectories.
    pub n: usize,
}

/// Mean ± standard deviation of `v`.
pub fn mean_sd(v: &[f64]) -> MeanSd {
    let n = v.len();
    let mean = v.iter().sum::<f64>() / n as f64;
    let sd = if n > 1 { (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt() } else { f64::NAN };
    MeanSd { mean, sd, se: sd / (n as f64).sqrt(), n }
}

/// Mean and standard error of the mean (the studies' error levels; [`mean_sd`] gives the SD
/// too).
pub fn mean_se(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    if v.len() < 2 {
        return (mean, f64::NAN);
    }
    let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}
