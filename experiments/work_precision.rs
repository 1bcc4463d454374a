//! Work–precision on one problem: strong error (with its 95 % interval, on `error_paths`
//! paths) against the single-threaded run time per path (median and IQR of `repeats` timed
//! runs of the first `timing_paths` paths, after `warmup` untimed runs) and against the
//! drift-evaluation count (machine-independent).
//!
//! Data: `work_precision.csv`. Figures: `work_precision.svg` (error vs seconds, via
//! `jetsde::report::plot_wp`) and `work_precision_evals.svg` (error vs drift evaluations),
//! both drawn from the CSV.

use std::path::PathBuf;

use anyhow::Result;
use serde::{Deserialize, Serialize};

use jetsde::plot::{LogLog, Series};
use jetsde::report::{CsvOut, WP_HEADER};
use jetsde::study::{Progress, StrongConfig, StrongPoint, Timing, TimingConfig};

use jetsde::study::Problem;
use jetsde::scheme::SchemeName;

use crate::common::{self, Computed, Ctx, Loaded, Tier, num};

pub const NAME: &str = "work_precision";

#[derive(Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Catalogue problem.
    problem: String,
    /// Schemes.
    schemes: Vec<String>,
    /// Step counts; omit for the problem's default ladder.
    steps: Option<Vec<u64>>,
    /// Paths of the strong-error study.
    error_paths: usize,
    /// Paths per timed run (the first paths of the error study: same Brownian paths).
    timing_paths: usize,
    /// Timed repetitions (median and IQR reported).
    repeats: usize,
    /// Untimed warm-up runs before the timed ones.
    warmup: usize,
    /// Seed of the error study and the timed runs.
    seed: u64,
}

#[derive(Debug, Deserialize)]
struct Row {
    scheme: String,
    h: f64,
    error: f64,
    ci_low: f64,
    ci_high: f64,
    seconds_median: f64,
    seconds_iqr: f64,
    drift_evals: u64,
    steps: u64,
    paths: usize,
    repeats: usize,
    error_paths: usize,
    problem: String,
}

/// Tier `t` of the config, checked: the problem, its schemes and the step ladder.
type Plan = (Box<dyn Problem>, Vec<SchemeName>, Vec<u64>);

fn check(cfg: &Loaded<Config>, t: Tier) -> Result<Plan> {
    let c = cfg.get(t);
    let p = common::problem(cfg, t, "problem", &c.problem)?;
    let schemes = common::schemes(cfg, t, "schemes", &c.schemes)?;
    for &s in &schemes {
        p.check_scheme(s).map_err(|e| common::invalid(cfg, t, "schemes", s.as_str(), e))?;
    }
    let steps = c.steps.clone().unwrap_or_else(|| p.info().default_steps.to_vec());
    common::steps(cfg, t, "steps", &steps)?;
    common::at_least(cfg, t, "error_paths", c.error_paths, 2)?;
    common::at_least(cfg, t, "timing_paths", c.timing_paths, 1)?;
    common::at_least(cfg, t, "repeats", c.repeats, 1)?;
    if c.timing_paths > c.error_paths {
        return Err(common::invalid(cfg, t, "timing_paths", c.timing_paths, format!("must not exceed error_paths = {} (timed paths are the error study's first paths)", c.error_paths)));
    }
    Ok((p, schemes, steps))
}

pub fn compute(ctx: &Ctx) -> Result<Computed> {
    let (cfg, (p, schemes, steps)) = common::load_checked::<Config, _>(ctx, NAME, check)?;
    let t = ctx.tier;
    let c = cfg.get(t);
    let info = p.info();

    let start = std::time::Instant::now();
    let progress = Progress::bar(c.error_paths as u64, "");
    let st = p.strong(&StrongConfig::new(schemes.clone(), steps.clone(), c.error_paths, c.seed), &progress)?;
    progress.finish();
    eprintln!("   error study ({} paths) in {:.1} s", c.error_paths, start.elapsed().as_secs_f64());
    if let Some(rc) = st.reference_check.as_ref().filter(|rc| !rc.passed) {
        eprintln!("   warning: reference check failed: {rc:?}");
    }

    let path = ctx.data_file("work_precision.csv");
    let mut header: Vec<&str> = WP_HEADER.to_vec();
    header.extend(["error_paths", "problem"]);
    let mut out = CsvOut::create(&path, &header)?;
    // Timing after the error study, on this thread only, one scheme at a time; each scheme's
    // rows are written as soon as it is timed.
    for &s in &schemes {
        let start = std::time::Instant::now();
        let tc = TimingConfig { schemes: vec![s], steps: steps.clone(), paths: c.timing_paths, seed: c.seed, repeats: c.repeats, warmup: c.warmup };
        let timings = p.time_runs(&tc)?;
        for tm in &timings {
            let Some(q) = st.points.iter().find(|q| q.scheme == tm.scheme && q.steps == tm.steps) else { continue };
            out.row([
                tm.scheme.clone(),
                num(tm.h),
                num(q.error),
                num(q.ci_low),
                num(q.ci_high),
                num(tm.seconds_median),
                num(tm.seconds_iqr),
                tm.drift_evals.to_string(),
                tm.steps.to_string(),
                c.timing_paths.to_string(),
                tm.repeats.to_string(),
                c.error_paths.to_string(),
                info.name.to_string(),
            ])?;
        }
        out.flush()?;
        eprintln!("   timed {s} in {:.1} s", start.elapsed().as_secs_f64());
    }
    out.finish()?;
    Ok(Computed {
        config: cfg.meta(t),
        seeds: serde_json::json!({"error_study": c.seed, "timing": c.seed}),
        files: vec![path],
        extra: serde_json::json!({
            "problem": info,
            "steps": steps,
            "reference": st.reference,
            "reference_check": st.reference_check,
            "fits": st.fits,
            "seconds": "per path, single thread, median (and IQR) of the repeats after the warm-up; the machine may be shared",
            "paths_column": "paths = timing paths per timed run; error_paths = paths of the error study",
        }),
    })
}

pub fn plot(ctx: &Ctx) -> Result<Vec<PathBuf>> {
    let rows: Vec<Row> = common::read_csv(&ctx.data_file("work_precision.csv"))?;
    let pts: Vec<StrongPoint> = rows
        .iter()
        .map(|r| StrongPoint {
            scheme: r.scheme.clone(),
            steps: r.steps,
            h: r.h,
            error: r.error,
            se: (r.ci_high - r.error) / 1.96,
            ci_low: r.ci_low,
            ci_high: r.ci_high,
            rms: f64::NAN,
            paths: r.error_paths,
            diverged: 0,
            drift_evals: r.drift_evals,
            // The figure needs only the mean and its interval.
            median: f64::NAN,
            q05: f64::NAN,
            q95: f64::NAN,
            max: f64::NAN,
            max_path: 0,
            heavy_tail: false,
        })
        .collect();
    let timings: Vec<Timing> = rows
        .iter()
        .map(|r| Timing {
            scheme: r.scheme.clone(),
            steps: r.steps,
            h: r.h,
            seconds_median: r.seconds_median,
            seconds_iqr: r.seconds_iqr,
            drift_evals: r.drift_evals,
            repeats: r.repeats,
        })
        .collect();
    let r0 = &rows[0];
    let mut out = Vec::new();
    let path = ctx.figure_file("work_precision.svg");
    let title = format!(
        "work-precision: {} ({} error paths; time of {} paths, median of {})",
        r0.problem, r0.error_paths, r0.paths, r0.repeats
    );
    jetsde::report::plot_wp(&path, &title, &pts, &timings)?;
    out.push(path);

    let mut names: Vec<&str> = rows.iter().map(|r| r.scheme.as_str()).collect();
    names.dedup();
    let series = names
        .iter()
        .map(|n| Series {
            label: n.to_string(),
            points: rows
                .iter()
                .filter(|r| r.scheme == *n)
                .map(|r| (r.drift_evals as f64, r.error, r.ci_low, r.ci_high))
                .collect(),
        })
        .collect();
    let path = ctx.figure_file("work_precision_evals.svg");
    jetsde::plot::loglog(
        &path,
        &LogLog {
            title: format!("work-precision: {} ({} error paths), cost in drift evaluations", r0.problem, r0.error_paths),
            x_label: "drift evaluations per path".into(),
            y_label: "strong error (bars: 95% CI)".into(),
            series,
            slopes: Vec::new(),
        },
    )?;
    out.push(path);
    Ok(out)
}
