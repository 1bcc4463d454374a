//! The strong-order table: every catalogue problem with `strong_table = true` × every
//! compatible scheme, strong study on the problem's default ladder (exact Brownian tree,
//! same path at every level, exact or fine reference).
//!
//! Data: `strong_orders.csv` (one row per problem × scheme: fitted order, WLS and bootstrap
//! 95 % intervals, expected order, whether each interval contains it) and `strong_points.csv`
//! (problem + the library's strong-point columns). Figures: `strong_<problem>.svg`, drawn
//! from those two CSVs.

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::Result;
use serde::{Deserialize, Serialize};

use jetsde::report::{CsvOut, STRONG_HEADER};
use jetsde::study::{OrderFit, Progress, StrongConfig, StrongPoint};

use jetsde::scheme::SchemeName;

use crate::common::{self, Computed, Ctx, Loaded, Tier, num, opt};

pub const NAME: &str = "strong_orders";

#[derive(Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Paths per problem.
    paths: usize,
    /// Seed of every study.
    seed: u64,
    /// Bootstrap replicates for the order interval over paths.
    bootstrap: usize,
    /// Fine reference at `h_min / reference_factor` (problems without a pathwise solution).
    reference_factor: u64,
    /// Paths on which the fine reference is checked against half its step.
    reference_check_paths: usize,
    /// Schemes tried on every problem; incompatible pairs are skipped (and recorded).
    schemes: Vec<String>,
}

const ORDERS_HEADER: &[&str] = &[
    "problem", "label", "noise", "linear", "scheme", "order", "ci_low", "ci_high", "boot_low", "boot_high", "expected",
    "paths", "levels", "in_ci", "in_boot", "reference_check",
];

#[derive(Debug, Deserialize)]
struct OrderRow {
    problem: String,
    label: String,
    noise: String,
    linear: bool,
    scheme: String,
    order: f64,
    ci_low: f64,
    ci_high: f64,
    boot_low: Option<f64>,
    boot_high: Option<f64>,
    expected: Option<f64>,
    paths: usize,
    #[allow(dead_code)]
    levels: usize,
    #[allow(dead_code)]
    in_ci: bool,
    #[allow(dead_code)]
    in_boot: Option<bool>,
    #[allow(dead_code)]
    reference_check: String,
}

#[derive(Debug, Deserialize)]
struct PointRow {
    problem: String,
    scheme: String,
    h: f64,
    error: f64,
    ci_low: f64,
    ci_high: f64,
    paths: usize,
    steps: u64,
    se: f64,
    rms: f64,
    diverged: usize,
    drift_evals: u64,
}

/// Check tier `t` of the config; returns its schemes.
fn check(cfg: &Loaded<Config>, t: Tier) -> Result<Vec<SchemeName>> {
    let c = cfg.get(t);
    common::at_least(cfg, t, "paths", c.paths, 2)?;
    common::at_least(cfg, t, "reference_factor", c.reference_factor as usize, 1)?;
    common::schemes(cfg, t, "schemes", &c.schemes)
}

pub fn compute(ctx: &Ctx) -> Result<Computed> {
    let (cfg, wanted) = common::load_checked::<Config, _>(ctx, NAME, check)?;
    let t = ctx.tier;
    let c = cfg.get(t);

    let orders_path = ctx.data_file("strong_orders.csv");
    let points_path = ctx.data_file("strong_points.csv");
    let mut orders = CsvOut::create(&orders_path, ORDERS_HEADER)?;
    let mut header = vec!["problem"];
    header.extend_from_slice(STRONG_HEADER);
    let mut points = CsvOut::create(&points_path, &header)?;

    let mut skipped = Vec::new();
    let mut references = serde_json::Map::new();
    for p in jetsde::study::all_problems() {
        let info = p.info();
        if !info.strong_table {
            continue;
        }
        let (schemes, skip) = common::compatible(&*p, &wanted);
        skipped.extend(skip.iter().map(|s| format!("{}/{}", info.name, s)));
        if schemes.is_empty() {
            continue;
        }
        let mut sc = StrongConfig::new(schemes, info.default_steps.to_vec(), c.paths, c.seed);
        sc.bootstrap = c.bootstrap;
        sc.reference_factor = c.reference_factor;
        sc.reference_check_paths = c.reference_check_paths.min(c.paths);
        let start = std::time::Instant::now();
        let progress = Progress::bar(c.paths as u64, "");
        let st = p.strong(&sc, &progress)?;
        progress.finish();
        let check = match &st.reference_check {
            None => "exact".to_string(),
            Some(rc) if rc.passed => "passed".to_string(),
            Some(rc) => {
                eprintln!(
                    "   warning: {}: reference check failed (|ref(h) - ref(h/2)| = {:e}, smallest error {:e})",
                    info.name, rc.difference, rc.min_error
                );
                "FAILED".to_string()
            }
        };
        references.insert(
            info.name.to_string(),
            serde_json::json!({"reference": st.reference, "check": st.reference_check, "steps": info.default_steps}),
        );
        let noise = p.noise_kind().name();
        for f in &st.fits {
            let in_ci = f.expected.is_some_and(|e| f.ci_low <= e && e <= f.ci_high);
            let in_boot = match (f.boot_low, f.boot_high, f.expected) {
                (Some(lo), Some(hi), Some(e)) => (lo <= e && e <= hi).to_string(),
                _ => String::new(),
            };
            orders.row([
                info.name.to_string(),
                info.label.to_string(),
                noise.to_string(),
                info.structure.linear.to_string(),
                f.scheme.clone(),
                num(f.order),
                num(f.ci_low),
                num(f.ci_high),
                opt(f.boot_low),
                opt(f.boot_high),
                opt(f.expected),
                c.paths.to_string(),
                f.h_used.len().to_string(),
                in_ci.to_string(),
                in_boot,
                check.clone(),
            ])?;
            eprintln!(
                "   {:<14} {:<11} p = {:6.3} [{:6.3}, {:6.3}] expected {}{}",
                info.name,
                f.scheme,
                f.order,
                f.ci_low,
                f.ci_high,
                f.expected.map(|e| e.to_string()).unwrap_or_else(|| "-".into()),
                if in_ci { "" } else { "  (outside CI)" }
            );
        }
        orders.flush()?;
        for q in &st.points {
            points.row(std::iter::once(info.name.to_string()).chain(jetsde::report::strong_cells(q)))?;
        }
        points.flush()?;
        eprintln!("   {} done in {:.1} s", info.name, start.elapsed().as_secs_f64());
    }
    orders.finish()?;
    points.finish()?;
    Ok(Computed {
        config: cfg.meta(t),
        seeds: serde_json::json!({"strong": c.seed, "bootstrap": c.seed}),
        files: vec![orders_path, points_path],
        extra: serde_json::json!({"skipped_incompatible": skipped, "references": references}),
    })
}

pub fn plot(ctx: &Ctx) -> Result<Vec<PathBuf>> {
    let fits: Vec<OrderRow> = common::read_csv(&ctx.data_file("strong_orders.csv"))?;
    let pts: Vec<PointRow> = common::read_csv(&ctx.data_file("strong_points.csv"))?;
    let mut by_problem: BTreeMap<&str, Vec<&OrderRow>> = BTreeMap::new();
    let mut order: Vec<&str> = Vec::new();
    for f in &fits {
        if !order.contains(&f.problem.as_str()) {
            order.push(&f.problem);
        }
        by_problem.entry(&f.problem).or_default().push(f);
    }
    let mut out = Vec::new();
    for name in order {
        let rows = &by_problem[name];
        let first = rows[0];
        let fits: Vec<OrderFit> = rows
            .iter()
            .map(|r| OrderFit {
                scheme: r.scheme.clone(),
                target: "strong".into(),
                order: r.order,
                ci_low: r.ci_low,
                ci_high: r.ci_high,
                se: f64::NAN,
                constant: f64::NAN,
                boot_low: r.boot_low,
                boot_high: r.boot_high,
                expected: r.expected,
                h_used: Vec::new(),
                dropped: Vec::new(),
            })
            .collect();
        let points: Vec<StrongPoint> = pts
            .iter()
            .filter(|q| q.problem == name)
            .map(|q| StrongPoint {
                scheme: q.scheme.clone(),
                steps: q.steps,
                h: q.h,
                error: q.error,
                se: q.se,
                ci_low: q.ci_low,
                ci_high: q.ci_high,
                rms: q.rms,
                paths: q.paths,
                diverged: q.diverged,
                drift_evals: q.drift_evals,
                // The figure needs only the mean and its interval.
                median: f64::NAN,
                q05: f64::NAN,
                q95: f64::NAN,
                max: f64::NAN,
                max_path: 0,
                heavy_tail: false,
            })
            .collect();
        if points.is_empty() {
            anyhow::bail!("strong_points.csv has no points for problem `{name}` listed in strong_orders.csv; recompute strong_orders");
        }
        let title = format!(
            "strong convergence: {name} ({}; {} noise{}; {} paths)",
            first.label,
            first.noise,
            if first.linear { ", linear drift" } else { "" },
            first.paths
        );
        let path = ctx.figure_file(&format!("strong_{name}.svg"));
        jetsde::report::plot_strong(&path, &title, &points, &fits)?;
        out.push(path);
    }
    Ok(out)
}
