//! A convergence or work–precision study of a catalogue problem (or any [`Problem`]) written
//! into a directory: `convergence.csv`, `orders.csv` (and `weak_differences.csv`), or
//! `work_precision.csv`, their SVG figure and `meta.json`. Rows are written and flushed as the
//! study returns them, so a later failure loses nothing already computed. The command line
//! (`jetsde convergence`, `jetsde work-precision`, `jetsde showcase`) only parses into these
//! plans.

use std::path::PathBuf;
use std::time::Instant;

use super::{CsvOut, run_facts, write_json};
use crate::error::{Error, Result};
use crate::scheme::SchemeName;
use crate::study::{self, OrderFit, Problem, Progress, StrongConfig, TimingConfig, WeakConfig};

/// Strong (pathwise) or weak (moments) convergence.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConvergenceKind {
    /// Pathwise error against the exact solution or a fine reference on the same path.
    Strong,
    /// Error of exact moments.
    Weak,
}

impl ConvergenceKind {
    fn name(self) -> &'static str {
        match self {
            ConvergenceKind::Strong => "strong",
            ConvergenceKind::Weak => "weak",
        }
    }
}

/// What a convergence study runs.
#[derive(Debug, Clone)]
pub struct ConvergencePlan {
    /// Strong or weak.
    pub kind: ConvergenceKind,
    /// Schemes, each checked against the problem.
    pub schemes: Vec<SchemeName>,
    /// Step counts `n` (`h = T/n`), at least two.
    pub steps: Vec<u64>,
    /// Paths (at least 2); replaced by the planned count with `ci_rel`.
    pub paths: usize,
    /// Seed: path `i` of a seed always sees the same Brownian path.
    pub seed: u64,
    /// Reference scheme for problems without a pathwise exact solution (strong only).
    pub reference: Option<SchemeName>,
    /// Plan the paths for this relative 95 % CI half-width of the finest-level error, from a
    /// pilot of 100 paths.
    pub ci_rel: Option<f64>,
    /// Output directory (created if missing).
    pub out: PathBuf,
}

/// Checks shared by the studies of a catalogue problem (convergence, work–precision fixed and
/// adaptive): at least one scheme, each one applicable, at least two positive step counts and
/// two paths.
pub(crate) fn check(problem: &dyn Problem, schemes: &[SchemeName], steps: &[u64], paths: usize) -> Result<()> {
    if schemes.is_empty() {
        return Err(Error::invalid("--schemes", "", "name at least one scheme"));
    }
    for &s in schemes {
        problem.check_scheme(s)?;
    }
    if steps.len() < 2 || steps.contains(&0) {
        return Err(Error::invalid("--steps", format!("{steps:?}"), "give at least two positive step counts, e.g. 8,16,32,64"));
    }
    if paths < 2 {
        return Err(Error::invalid("--paths", paths, "need at least 2"));
    }
    Ok(())
}

/// Run the convergence study of `plan` on `problem` and write its directory. Returns the
/// fitted orders.
pub fn convergence(problem: &dyn Problem, plan: &ConvergencePlan) -> Result<Vec<OrderFit>> {
    let start = Instant::now();
    check(problem, &plan.schemes, &plan.steps, plan.paths)?;
    let out = &plan.out;
    crate::output::create_out_dir(out)?;
    let info = problem.info();
    let mut paths = plan.paths;
    if let Some(rel) = plan.ci_rel {
        if !(rel > 0.0 && rel < 1.0) {
            return Err(Error::invalid("--ci-rel", rel, "must be in (0, 1), e.g. 0.05"));
        }
        paths = plan_paths(problem, &plan.schemes, &plan.steps, plan.seed, rel)?;
        eprintln!("planned {paths} paths for a relative 95% half-width of {rel}");
    }
    let strong = plan.kind == ConvergenceKind::Strong;
    let progress = Progress::bar(paths as u64, "");
    let mut fits = Vec::new();
    let mut conv = CsvOut::create(out.join("convergence.csv"), if strong { super::STRONG_HEADER } else { super::WEAK_HEADER })?;
    let mut orders = CsvOut::create(out.join("orders.csv"), super::ORDERS_HEADER)?;
    let mut diffs = if strong { None } else { Some(CsvOut::create(out.join("weak_differences.csv"), super::DIFF_HEADER)?) };
    let mut strong_pts = Vec::new();
    let mut weak_pts = Vec::new();
    let mut extra = Vec::new();
    // One study for all schemes: every scheme runs on the same paths and the fine reference
    // is computed once per path. Results are written (and flushed) as soon as it returns.
    match plan.kind {
        ConvergenceKind::Strong => {
            let mut cfg = StrongConfig::new(plan.schemes.clone(), plan.steps.clone(), paths, plan.seed);
            cfg.reference_scheme = plan.reference;
            let st = problem.strong(&cfg, &progress)?;
            super::strong_rows(&mut conv, &st.points)?;
            super::order_rows(&mut orders, &st.fits)?;
            super::warn_heavy_tails(&st.points);
            extra.push(serde_json::json!({"reference": st.reference, "reference_check": st.reference_check}));
            if let Some(rc) = &st.reference_check {
                if !rc.passed {
                    eprintln!(
                        "warning: reference check failed: |ref(h) - ref(h/2)| = {:e} is not below a tenth of the smallest error {:e}; \
                         use a finer reference (--reference) or coarser steps",
                        rc.difference, rc.min_error
                    );
                }
            }
            strong_pts.extend(st.points);
            fits.extend(st.fits);
        }
        ConvergenceKind::Weak => {
            let cfg = WeakConfig { schemes: plan.schemes.clone(), steps: plan.steps.clone(), paths, seed: plan.seed };
            let st = problem.weak(&cfg, &progress)?;
            super::weak_rows(&mut conv, &st.points)?;
            super::order_rows(&mut orders, &st.fits)?;
            super::order_rows(&mut orders, &st.diff_fits)?;
            if let Some(d) = diffs.as_mut() {
                super::diff_rows(d, &st.diffs)?;
            }
            weak_pts.extend(st.points);
            fits.extend(st.fits);
            fits.extend(st.diff_fits);
        }
    }
    progress.finish();
    conv.finish()?;
    orders.finish()?;
    if let Some(d) = diffs {
        d.finish()?;
    }
    let title = format!("{} convergence: {}", plan.kind.name(), info.name);
    match plan.kind {
        ConvergenceKind::Strong => super::plot_strong(&out.join("convergence.svg"), &title, &strong_pts, &fits)?,
        ConvergenceKind::Weak => super::plot_weak(&out.join("convergence.svg"), &title, &weak_pts, &fits)?,
    }
    let meta = serde_json::json!({
        "command": "convergence",
        "kind": plan.kind.name(),
        "problem": info,
        "schemes": plan.schemes,
        "steps": plan.steps,
        "paths": paths,
        "seed": plan.seed,
        "reference": extra,
        "run": run_facts(start.elapsed().as_secs_f64()),
    });
    write_json(out.join("meta.json"), &meta)?;
    Ok(fits)
}

/// The paths for a relative 95 % half-width `rel` of the finest-level strong error, from a
/// pilot of 100 paths per scheme (the largest need over the schemes).
pub fn plan_paths(problem: &dyn Problem, schemes: &[SchemeName], steps: &[u64], seed: u64, rel: f64) -> Result<usize> {
    let mut need = 2;
    for &sch in schemes {
        let mut cfg = StrongConfig::new(vec![sch], steps.to_vec(), 100, seed);
        cfg.bootstrap = 0;
        cfg.reference_check_paths = 0;
        let st = problem.strong(&cfg, &Progress::hidden())?;
        let Some(p) = st.points.last() else { continue };
        let sd = p.se * (p.paths as f64).sqrt();
        need = need.max(study::plan_paths(sd, rel * p.error));
    }
    Ok(need)
}

/// What a fixed-step work–precision study runs: the strong error of each scheme at each step
/// on `paths` paths, then each scheme timed on the first `timing_paths` of them.
#[derive(Debug, Clone)]
pub struct WorkPrecisionPlan {
    /// Schemes, each checked against the problem.
    pub schemes: Vec<SchemeName>,
    /// Step counts `n` (`h = T/n`), at least two.
    pub steps: Vec<u64>,
    /// Paths of the error study (at least 2).
    pub paths: usize,
    /// Seed.
    pub seed: u64,
    /// Paths per timed run (at most `paths`).
    pub timing_paths: usize,
    /// Timed repetitions after one warm-up (median and IQR are reported).
    pub repeats: usize,
    /// Output directory (created if missing).
    pub out: PathBuf,
}

/// Run the fixed-step work–precision study of `plan` on `problem` and write its directory.
pub fn work_precision(problem: &dyn Problem, plan: &WorkPrecisionPlan) -> Result<()> {
    let start = Instant::now();
    check(problem, &plan.schemes, &plan.steps, plan.paths)?;
    if plan.repeats == 0 || plan.timing_paths == 0 {
        return Err(Error::invalid("--repeats/--timing-paths", format!("{}/{}", plan.repeats, plan.timing_paths), "both must be at least 1"));
    }
    let out = &plan.out;
    crate::output::create_out_dir(out)?;
    let info = problem.info();
    let timing_paths = plan.timing_paths.min(plan.paths);
    let progress = Progress::bar(plan.paths as u64, "");
    let mut wp = CsvOut::create(out.join("work_precision.csv"), super::WP_HEADER)?;
    let mut all_t = Vec::new();
    let cfg = StrongConfig::new(plan.schemes.clone(), plan.steps.clone(), plan.paths, plan.seed);
    let st = problem.strong(&cfg, &progress)?;
    progress.finish();
    // Timing after the error study, on the calling thread, one scheme at a time; each scheme's
    // rows are written as soon as it is timed.
    for &sch in &plan.schemes {
        eprintln!("timing {sch} ...");
        let tc = TimingConfig { schemes: vec![sch], steps: plan.steps.clone(), paths: timing_paths, seed: plan.seed, repeats: plan.repeats, warmup: 1 };
        let t = problem.time_runs(&tc)?;
        super::wp_rows(&mut wp, &st.points, &t, timing_paths)?;
        all_t.extend(t);
    }
    wp.finish()?;
    super::plot_wp(&out.join("work_precision.svg"), &format!("work-precision: {}", info.name), &st.points, &all_t)?;
    let meta = serde_json::json!({
        "command": "work-precision",
        "problem": info,
        "schemes": plan.schemes,
        "steps": plan.steps,
        "paths": plan.paths,
        "timing_paths": timing_paths,
        "repeats": plan.repeats,
        "seconds": "per path, single thread, median of the repeats after one warm-up",
        "seed": plan.seed,
        "run": run_facts(start.elapsed().as_secs_f64()),
    });
    write_json(out.join("meta.json"), &meta)
}
