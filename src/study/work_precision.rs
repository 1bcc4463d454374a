//! Work–precision (methods.md §3.4): for each scheme and step, run time per path (median and
//! interquartile range of repeated timed runs, warm-up excluded) on the same paths as the
//! error study, and the drift-evaluation count.
//!
//! Timing runs on the calling thread only (single-threaded, as the methodology asks), and
//! includes the Brownian tree's RNG and bridge cost; no I/O happens inside the timed region.

use std::time::Instant;

use super::fit::percentile;
use super::{Runner, noise_keys};
use crate::brownian::{BrownianTree, TreeSpec, rng::trajectory_key};
use crate::catalogue::TestProblem;
use crate::error::{Error, Result};
use crate::scheme::SchemeName;

/// Configuration of the timed runs.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TimingConfig {
    /// Schemes.
    pub schemes: Vec<SchemeName>,
    /// Step counts.
    pub steps: Vec<u64>,
    /// Paths per timed run (the first paths of the error study: same trajectory keys).
    pub paths: usize,
    /// Seed (must equal the error study's to time the same paths).
    pub seed: u64,
    /// Timed repetitions (at least 5 for a meaningful median).
    pub repeats: usize,
    /// Untimed warm-up runs before the timed ones.
    pub warmup: usize,
}

/// Timing of one (scheme, step) point.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Timing {
    /// Scheme.
    pub scheme: String,
    /// Step count.
    pub steps: u64,
    /// Step size.
    pub h: f64,
    /// Median over repetitions of the seconds per path.
    pub seconds_median: f64,
    /// Interquartile range of the seconds per path.
    pub seconds_iqr: f64,
    /// Drift evaluations per path (counted by the solve loop).
    pub drift_evals: u64,
    /// Repetitions timed.
    pub repeats: usize,
}

/// Time every (scheme, step) of `cfg`.
pub fn time_runs<P: TestProblem>(problem: &P, cfg: &TimingConfig) -> Result<Vec<Timing>> {
    if cfg.repeats == 0 || cfg.paths == 0 {
        return Err(Error::invalid("timing repeats/paths", format!("{}/{}", cfg.repeats, cfg.paths), "need at least one of each"));
    }
    let info = problem.info();
    let x0 = problem.x0();
    let keys = noise_keys(problem);
    let mut x = x0.clone();
    let mut out = Vec::new();
    for &s in &cfg.schemes {
        let mut runner = Runner::new(problem, s, info.name)?;
        for &n in &cfg.steps {
            let spec = TreeSpec::for_step_counts(0.0, info.t_end, &[n], 0)?;
            let mut samples = Vec::with_capacity(cfg.repeats);
            let mut evals = 0;
            for rep in 0..cfg.warmup + cfg.repeats {
                let start = Instant::now();
                let mut total = 0;
                for p in 0..cfg.paths {
                    let mut path = BrownianTree::new(spec, trajectory_key(cfg.seed, p as u64), &keys)?;
                    match runner.run(problem, &mut path, &x0, info.t_end, n, &mut x) {
                        Ok(st) => total += st.drift_evals,
                        Err(Error::Diverged { .. }) => {}
                        Err(e) => return Err(e),
                    }
                }
                let secs = start.elapsed().as_secs_f64() / cfg.paths as f64;
                std::hint::black_box(&x);
                if rep >= cfg.warmup {
                    samples.push(secs);
                }
                evals = total / cfg.paths as u64;
            }
            samples.sort_by(|a, b| a.total_cmp(b));
            out.push(Timing {
                scheme: s.to_string(),
                steps: n,
                h: info.t_end / n as f64,
                seconds_median: percentile(&samples, 0.5),
                seconds_iqr: percentile(&samples, 0.75) - percentile(&samples, 0.25),
                drift_evals: evals,
                repeats: cfg.repeats,
            });
        }
    }
    Ok(out)
}
