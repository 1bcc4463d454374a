//! Summary statistics shared by the studies and the jet's ensembles: mean, sample standard
//! deviation and standard error, one estimator for the whole crate.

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

/// Mean `x̄ = Σx/n`, sample standard deviation `s = √(Σ(x − x̄)²/(n − 1))` and standard error
/// `√(s²/n)` of `v` (`sd` and `se` NaN for fewer than two values). The one estimator of the
/// crate: the studies' error levels ([`mean_se`]) and the jet's ensembles use it.
pub fn mean_sd(v: &[f64]) -> MeanSd {
    let n = v.len();
    let nf = n as f64;
    let mean = v.iter().sum::<f64>() / nf;
    if n < 2 {
        return MeanSd { mean, sd: f64::NAN, se: f64::NAN, n };
    }
    let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (nf - 1.0);
    MeanSd { mean, sd: var.sqrt(), se: (var / nf).sqrt(), n }
}

/// Mean and standard error of the mean of `v`, as [`mean_sd`] computes them.
pub fn mean_se(v: &[f64]) -> (f64, f64) {
    let m = mean_sd(v);
    (m.mean, m.se)
}
