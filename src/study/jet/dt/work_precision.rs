//! `jetsde work-precision --scene`: every scheme at fixed steps and adaptive tolerances on the
//! same jet paths, against the same fine reference as the time-step selection of
//! [`super`] (whose runner, points and reference it shares).

use super::*;

// ---------------------------------------------------------------------------------------------
// Work–precision
// ---------------------------------------------------------------------------------------------

/// Configuration of [`work_precision`].
#[derive(Debug, Clone, serde::Serialize)]
pub struct JetWpConfig {
    /// Runs (observables, paths, reference, tree, adaptive settings).
    pub runs: JetRuns,
    /// Schemes, each at every fixed step and (if `tols` is not empty) adaptively.
    #[serde(serialize_with = "ser_schemes")]
    pub schemes: Vec<SchemeName>,
    /// Fixed steps (s).
    pub dts: Vec<f64>,
    /// Adaptive tolerances.
    pub tols: Vec<f64>,
}

/// Result of [`work_precision`].
#[derive(Debug, Clone, serde::Serialize)]
pub struct JetWp {
    /// Configuration.
    pub config: JetWpConfig,
    /// Reference.
    pub reference: ReferenceInfo,
    /// Fixed points, scheme-major, coarsest step first.
    pub fixed: Vec<JetPoint>,
    /// Adaptive points, scheme-major, tolerances in the given order.
    pub adaptive: Vec<JetPoint>,
    /// Notes.
    pub notes: Vec<String>,
}

/// Work–precision on a jet scene (methods.md §3.4): every scheme at every fixed step and every
/// tolerance, all against one reference on the same paths; errors of the first-hit
/// observables with 95 % t intervals, CPU seconds per path (median and IQR over the paths: one
/// timed run per path, as a jet path costs seconds to minutes) and drift evaluations.
/// `out` receives `work_precision_paths.csv`, written run by run.
pub fn work_precision(scene: &Scene, cfg: &JetWpConfig, out: &Path, progress: &Progress) -> Result<JetWp> {
    let runs = &cfg.runs;
    validate(runs)?;
    let dts = check_dts(&cfg.dts)?;
    if cfg.schemes.is_empty() {
        return Err(Error::invalid("--schemes", "", "name at least one scheme"));
    }
    if let Some(t) = cfg.tols.iter().find(|t| !(**t > 0.0 && t.is_finite())) {
        return Err(Error::invalid("--tols", t, "give positive finite tolerances, e.g. 1e-2,1e-3,1e-4"));
    }
    if !cfg.tols.is_empty() {
        for s in &cfg.schemes {
            runs.adaptive.resolve(*s)?;
        }
    }
    let runner = Runner::new(scene, runs, &out.join("work_precision_paths.csv"))?;
    let (m, seed) = (runs.paths, runs.seed);
    let mut jobs = reference_jobs(runs, seed, m);
    let nref = jobs.len();
    let mut keys = Vec::new();
    for s in &cfg.schemes {
        for st in dts.iter().map(|&h| Stepping::Fixed(h)).chain(cfg.tols.iter().map(|&t| Stepping::Adaptive(t))) {
            keys.push((*s, st));
            jobs.extend((0..m as u64).map(|p| Job { scheme: *s, stepping: st, seed, path: p }));
        }
    }
    progress.phase(jobs.len() as u64, format!("work-precision ({} runs)", jobs.len()));
    let res = runner.batch(&jobs, progress)?;
    let refs = &res[..m];
    let reference = reference_info(runs, refs, &res[m..nref]);
    let (mut fixed, mut adaptive) = (Vec::new(), Vec::new());
    for (i, (s, st)) in keys.iter().enumerate() {
        let p = point(runs, s, *st, 1, &res[nref + i * m..nref + (i + 1) * m], refs);
        match st {
            Stepping::Fixed(_) => fixed.push(p),
            Stepping::Adaptive(_) => adaptive.push(p),
        }
    }
    let notes = runner.take_notes();
    runner.finish()?;
    Ok(JetWp { config: cfg.clone(), reference, fixed, adaptive, notes })
}
