//! Weak orders, two ways.
//!
//! 1. Exact moment recursion (no Monte Carlo): on the linear additive problems every scheme
//!    is an affine Gaussian map, so `E f(X_h(T))` for the mean and second moment follows
//!    exactly from the scheme's own step (`Problem::weak_exact`). The order is the OLS slope
//!    of `|E x0² _h − E x0²|` against `h` over the asymptotic levels; there is no sampling
//!    error, so no confidence interval.
//! 2. Monte Carlo with coupled differences on GBM (diagonal noise): `Δ_k = E[f(X_{h_k}) −
//!    f(X_{h_{k+1}})]` on the same paths, fitted with its 95 % interval (`WeakStudy::diff_fits`);
//!    the plain bias fits are reported too (often unresolved: the bias sinks into the MC noise).
//!
//! Data: `weak_orders.csv` (one row per fit), `weak_exact_points.csv`, `weak_mc_points.csv`,
//! `weak_mc_diffs.csv`. Figures: `weak_exact.svg` (recursion errors on one problem, per
//! scheme) and `weak_mc_coupled.svg` (coupled differences), both drawn from the CSVs.

use std::path::PathBuf;

use anyhow::{Result, bail};
use serde::{Deserialize, Serialize};

use jetsde::plot::{LogLog, RefSlope, Series};
use jetsde::report::{self, CsvOut};
use jetsde::study::{Progress, WeakConfig, fit};

use jetsde::study::Problem;
use jetsde::scheme::SchemeName;

use crate::common::{self, Computed, Ctx, Loaded, Tier, num, opt};

pub const NAME: &str = "weak_orders";

#[derive(Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Linear additive problems for the exact recursion.
    exact_problems: Vec<String>,
    /// Schemes for the recursion; incompatible pairs are skipped (and recorded).
    exact_schemes: Vec<String>,
    /// Step ladder of the recursion.
    exact_steps: Vec<u64>,
    /// Target of the recursion fits (a target name of `weak_exact`, e.g. "E[x0^2]").
    exact_target: String,
    /// Problem drawn in `weak_exact.svg` (one of `exact_problems`).
    figure_problem: String,
    /// Problem of the Monte-Carlo coupled study.
    mc_problem: String,
    /// Schemes of the Monte-Carlo study.
    mc_schemes: Vec<String>,
    /// Step ladder of the Monte-Carlo study (constant ratio, so coupled fits exist).
    mc_steps: Vec<u64>,
    /// Monte-Carlo paths.
    mc_paths: usize,
    /// Monte-Carlo seed.
    mc_seed: u64,
}

const ORDERS_HEADER: &[&str] = &[
    "method", "problem", "scheme", "target", "order", "ci_low", "ci_high", "local_order", "expected", "levels", "h_min",
    "h_max", "paths", "matches",
];
const EXACT_HEADER: &[&str] = &["problem", "scheme", "target", "steps", "h", "value", "exact", "error"];

/// Agreement tolerance of the exact recursion's finest local slope with the expected order.
/// There is no sampling error: the deviation is the approach to the asymptotic regime only,
/// which the finest pair of levels shows best (the OLS slope over all asymptotic levels still
/// carries the coarse levels' curvature).
const EXACT_TOL: f64 = 0.05;

#[derive(Debug, Deserialize)]
struct ExactRow {
    problem: String,
    scheme: String,
    target: String,
    #[allow(dead_code)]
    steps: u64,
    h: f64,
    #[allow(dead_code)]
    value: f64,
    #[allow(dead_code)]
    exact: f64,
    error: f64,
}

#[derive(Debug, Deserialize)]
struct DiffRow {
    scheme: String,
    target: String,
    h: f64,
    h_fine: f64,
    diff: f64,
    se: f64,
    #[allow(dead_code)]
    resolved: bool,
}

#[derive(Debug, Deserialize)]
struct FitRow {
    method: String,
    problem: String,
    scheme: String,
    target: String,
    order: f64,
    expected: Option<f64>,
    paths: Option<usize>,
}

/// OLS slope over the asymptotic levels (levels by decreasing h), the finest local slope,
/// and the h range used.
fn exact_fit(h: &[f64], e: &[f64]) -> (f64, f64, usize, f64, f64) {
    let ok: Vec<usize> = (0..h.len()).filter(|&k| e[k].is_finite() && e[k] > 0.0).collect();
    if ok.len() < 2 {
        return (f64::NAN, f64::NAN, ok.len(), f64::NAN, f64::NAN);
    }
    let hh: Vec<f64> = ok.iter().map(|&k| h[k]).collect();
    let ee: Vec<f64> = ok.iter().map(|&k| e[k]).collect();
    let start = fit::asymptotic_start(&hh, &ee);
    let (hu, eu) = (&hh[start..], &ee[start..]);
    let n = hu.len();
    let local = (eu[n - 2].ln() - eu[n - 1].ln()) / (hu[n - 2].ln() - hu[n - 1].ln());
    (fit::ols_slope(hu, eu), local, n, hu[n - 1], hu[0])
}

/// Tier `t` of the config, checked: problems, schemes and ladders resolved.
struct Plan {
    exact_problems: Vec<Box<dyn Problem>>,
    exact_schemes: Vec<SchemeName>,
    exact_steps: Vec<u64>,
    mc_problem: Box<dyn Problem>,
    mc_schemes: Vec<SchemeName>,
    mc_steps: Vec<u64>,
}

fn check(cfg: &Loaded<Config>, t: Tier) -> Result<Plan> {
    let c = cfg.get(t);
    let exact_schemes = common::schemes(cfg, t, "exact_schemes", &c.exact_schemes)?;
    let mc_schemes = common::schemes(cfg, t, "mc_schemes", &c.mc_schemes)?;
    common::steps(cfg, t, "exact_steps", &c.exact_steps)?;
    common::steps(cfg, t, "mc_steps", &c.mc_steps)?;
    common::at_least(cfg, t, "mc_paths", c.mc_paths, 2)?;
    if c.exact_problems.is_empty() {
        return Err(common::invalid(cfg, t, "exact_problems", &c.exact_problems, "name at least one linear problem"));
    }
    if !c.exact_problems.contains(&c.figure_problem) {
        return Err(common::invalid(cfg, t, "figure_problem", &c.figure_problem, format!("must be one of exact_problems {:?}", c.exact_problems)));
    }
    let mut exact_steps = c.exact_steps.clone();
    exact_steps.sort_unstable();
    exact_steps.dedup();
    let mut exact_problems = Vec::new();
    for name in &c.exact_problems {
        let p = common::problem(cfg, t, "exact_problems", name)?;
        // The recursion needs a linear form; the target must be one of its moments.
        let Some(pts) = p.weak_exact(SchemeName::Em, &exact_steps[..1])? else {
            return Err(common::invalid(cfg, t, "exact_problems", name, "is not linear: it has no exact moment recursion"));
        };
        if !pts.iter().any(|q| q.target == c.exact_target) {
            let have: Vec<&str> = pts.iter().map(|q| q.target.as_str()).collect();
            return Err(common::invalid(cfg, t, "exact_target", &c.exact_target, format!("is not a target of `{name}`; valid: {}", have.join(", "))));
        }
        exact_problems.push(p);
    }
    let mut mc_steps = c.mc_steps.clone();
    mc_steps.sort_unstable();
    mc_steps.dedup();
    let ratios: Vec<f64> = mc_steps.windows(2).map(|w| w[1] as f64 / w[0] as f64).collect();
    if ratios.len() < 2 || ratios.iter().any(|r| (r - ratios[0]).abs() > 1e-12) {
        return Err(common::invalid(cfg, t, "mc_steps", &c.mc_steps, "needs at least three levels with a constant ratio (e.g. doubling) for the coupled fit"));
    }
    let mc_problem = common::problem(cfg, t, "mc_problem", &c.mc_problem)?;
    for &s in &mc_schemes {
        mc_problem.check_scheme(s).map_err(|e| common::invalid(cfg, t, "mc_schemes", s.as_str(), e))?;
    }
    Ok(Plan { exact_problems, exact_schemes, exact_steps, mc_problem, mc_schemes, mc_steps })
}

pub fn compute(ctx: &Ctx) -> Result<Computed> {
    let (cfg, plan) = common::load_checked::<Config, _>(ctx, NAME, check)?;
    let t = ctx.tier;
    let c = cfg.get(t);

    let orders_path = ctx.data_file("weak_orders.csv");
    let exact_path = ctx.data_file("weak_exact_points.csv");
    let mc_path = ctx.data_file("weak_mc_points.csv");
    let diff_path = ctx.data_file("weak_mc_diffs.csv");
    let mut orders = CsvOut::create(&orders_path, ORDERS_HEADER)?;
    let mut exact_out = CsvOut::create(&exact_path, EXACT_HEADER)?;

    // 1. Exact recursion.
    let mut skipped = Vec::new();
    for p in &plan.exact_problems {
        let info = p.info();
        let name = info.name.to_string();
        let (schemes, skip) = common::compatible(&**p, &plan.exact_schemes);
        skipped.extend(skip.iter().map(|s| format!("{name}/{s}")));
        for s in schemes {
            let pts = p.weak_exact(s, &plan.exact_steps)?.expect("checked: the problem is linear");
            for q in &pts {
                exact_out.row([
                    name.clone(),
                    q.scheme.clone(),
                    q.target.clone(),
                    q.steps.to_string(),
                    num(q.h),
                    num(q.value),
                    num(q.exact),
                    num(q.error),
                ])?;
            }
            let sel: Vec<_> = pts.iter().filter(|q| q.target == c.exact_target).collect();
            let h: Vec<f64> = sel.iter().map(|q| q.h).collect();
            let e: Vec<f64> = sel.iter().map(|q| q.error).collect();
            let (order, local, levels, h_min, h_max) = exact_fit(&h, &e);
            let expected = s.meta().expected_weak(&info.structure);
            let matches = expected.is_some_and(|x| (local - x).abs() <= EXACT_TOL);
            eprintln!(
                "   exact {:<14} {:<11} {} p = {:6.3} (finest pair {:6.3}) expected {}",
                name,
                s,
                c.exact_target,
                order,
                local,
                expected.map(|x| x.to_string()).unwrap_or_else(|| "-".into())
            );
            orders.row([
                "exact-recursion".into(),
                name.clone(),
                s.to_string(),
                c.exact_target.clone(),
                num(order),
                String::new(),
                String::new(),
                num(local),
                opt(expected),
                levels.to_string(),
                num(h_min),
                num(h_max),
                String::new(),
                matches.to_string(),
            ])?;
        }
        exact_out.flush()?;
        orders.flush()?;
    }

    // 2. Monte Carlo, coupled differences.
    let p = &plan.mc_problem;
    let info = p.info();
    let wc = WeakConfig { schemes: plan.mc_schemes.clone(), steps: plan.mc_steps.clone(), paths: c.mc_paths, seed: c.mc_seed };
    let progress = Progress::bar(c.mc_paths as u64, "");
    let start = std::time::Instant::now();
    let st = p.weak(&wc, &progress)?;
    progress.finish();
    eprintln!("   MC weak study on {} ({} paths) in {:.1} s", info.name, c.mc_paths, start.elapsed().as_secs_f64());
    let mut mc_out = CsvOut::create(&mc_path, report::WEAK_HEADER)?;
    report::weak_rows(&mut mc_out, &st.points)?;
    let mut diff_out = CsvOut::create(&diff_path, report::DIFF_HEADER)?;
    report::diff_rows(&mut diff_out, &st.diffs)?;
    for (method, fits) in [("mc-coupled", &st.diff_fits), ("mc-bias", &st.fits)] {
        for f in fits.iter() {
            let matches = f.expected.is_some_and(|x| f.ci_low <= x && x <= f.ci_high);
            let (h_min, h_max) = f
                .h_used
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &h| (lo.min(h), hi.max(h)));
            let target = f.target.trim_end_matches(" coupled").to_string();
            eprintln!(
                "   {:<10} {:<14} {:<9} {:<7} p = {:6.3} [{:6.3}, {:6.3}] on {} levels, expected {}",
                method,
                info.name,
                f.scheme,
                target,
                f.order,
                f.ci_low,
                f.ci_high,
                f.h_used.len(),
                f.expected.map(|x| x.to_string()).unwrap_or_else(|| "-".into())
            );
            orders.row([
                method.to_string(),
                info.name.to_string(),
                f.scheme.clone(),
                target,
                num(f.order),
                num(f.ci_low),
                num(f.ci_high),
                String::new(),
                opt(f.expected),
                f.h_used.len().to_string(),
                if f.h_used.is_empty() { String::new() } else { num(h_min) },
                if f.h_used.is_empty() { String::new() } else { num(h_max) },
                c.mc_paths.to_string(),
                matches.to_string(),
            ])?;
        }
    }
    for f in [orders, exact_out, mc_out, diff_out] {
        f.finish()?;
    }
    Ok(Computed {
        config: cfg.meta(t),
        seeds: serde_json::json!({"mc": c.mc_seed, "exact_recursion": "none (no sampling)"}),
        files: vec![orders_path, exact_path, mc_path, diff_path],
        extra: serde_json::json!({
            "skipped_incompatible": skipped,
            "exact_tolerance": EXACT_TOL,
            "exact_fit": "order: OLS slope of ln|error| on ln h over the asymptotic levels (methods.md §3.3 level selection); local_order: slope between the two finest levels; matches: |local_order - expected| <= exact_tolerance",
            "mc_matches": "the 95% interval of the fitted order contains the expected order",
            "mc_problem": info,
        }),
    })
}

/// A labelled curve of `(x, y, y_low, y_high)` points.
type Curve = (String, Vec<(f64, f64, f64, f64)>);

/// Curves that coincide within relative tolerance `rel` at every point (e.g. EM and Milstein
/// on additive noise, where they are the same scheme) are merged into one legend entry,
/// joined by `sep`, so no curve hides behind another unannounced.
fn merge_identical(series: Vec<Curve>, rel: f64, sep: &str) -> Vec<Curve> {
    let mut out: Vec<Curve> = Vec::new();
    for (label, pts) in series {
        let same = out.iter_mut().find(|(_, q)| {
            q.len() == pts.len() && q.iter().zip(&pts).all(|(a, b)| a.0 == b.0 && (a.1 - b.1).abs() <= rel * a.1.abs().max(1e-300))
        });
        match same {
            Some((l, _)) => *l = format!("{l}{sep}{label}"),
            None => out.push((label, pts)),
        }
    }
    out
}

fn ref_slopes(series: &[Curve], orders: &[(String, f64)]) -> Vec<RefSlope> {
    let mut out: Vec<RefSlope> = Vec::new();
    for (label, p) in orders {
        if out.iter().any(|r| (r.order - p).abs() < 1e-9) {
            continue;
        }
        // Anchor below the finest point of the first curve (merged labels included) that
        // expects this order.
        let curve = series.iter().find(|(l, _)| l.split(['=', '~']).any(|s| s.trim_start().starts_with(label.as_str())));
        if let Some(a) = curve.and_then(|(_, pts)| pts.iter().filter(|q| q.1 > 0.0).min_by(|a, b| a.0.total_cmp(&b.0))) {
            out.push(RefSlope { order: *p, anchor: (a.0, a.1 * 0.4) });
        }
    }
    out
}

pub fn plot(ctx: &Ctx) -> Result<Vec<PathBuf>> {
    let fits: Vec<FitRow> = common::read_csv(&ctx.data_file("weak_orders.csv"))?;
    let exact: Vec<ExactRow> = common::read_csv(&ctx.data_file("weak_exact_points.csv"))?;
    let diffs: Vec<DiffRow> = common::read_csv(&ctx.data_file("weak_mc_diffs.csv"))?;
    let mut out = Vec::new();

    // Recursion errors on the figure problem: the first exact-recursion problem with points.
    let ex_fits: Vec<&FitRow> = fits.iter().filter(|f| f.method == "exact-recursion").collect();
    let Some(first) = ex_fits.first() else { bail!("weak_orders.csv has no exact-recursion rows") };
    // Which problem to draw is a plotting choice: read it from the config.
    let problem = common::load::<Config>(ctx, NAME)?.get(ctx.tier).figure_problem.clone();
    if !ex_fits.iter().any(|f| f.problem == problem) {
        bail!("figure_problem `{problem}` has no exact-recursion rows in weak_orders.csv; recompute weak_orders");
    }
    let target = first.target.clone();
    let mut series = Vec::new();
    let mut orders = Vec::new();
    for f in ex_fits.iter().filter(|f| f.problem == problem) {
        let pts: Vec<_> = exact
            .iter()
            .filter(|q| q.problem == problem && q.scheme == f.scheme && q.target == target)
            .map(|q| (q.h, q.error, q.error, q.error))
            .collect();
        series.push((format!("{} (p = {:.2})", f.scheme, f.order), pts));
        if let Some(e) = f.expected {
            orders.push((f.scheme.clone(), e));
        }
    }
    let series = merge_identical(series, 1e-12, " = ");
    let slopes = ref_slopes(&series, &orders);
    let path = ctx.figure_file("weak_exact.svg");
    jetsde::plot::loglog(
        &path,
        &LogLog {
            title: format!("weak error of {target} on {problem}: exact moment recursion (no Monte Carlo)"),
            x_label: "step size h".into(),
            y_label: format!("|{target}_h - {target}|"),
            series: series.into_iter().map(|(label, points)| Series { label, points }).collect(),
            slopes,
        },
    )?;
    out.push(path);

    // Coupled Monte-Carlo differences.
    let mc_fits: Vec<&FitRow> = fits.iter().filter(|f| f.method == "mc-coupled").collect();
    if let Some(f0) = mc_fits.first() {
        let ratio = diffs.first().map(|d| format!("{}", (d.h / d.h_fine).round())).unwrap_or_else(|| "?".into());
        let mut series = Vec::new();
        let mut orders = Vec::new();
        for f in &mc_fits {
            let pts: Vec<_> = diffs
                .iter()
                .filter(|d| d.scheme == f.scheme && d.target == f.target)
                .map(|d| (d.h, d.diff.abs(), (d.diff.abs() - 1.96 * d.se).max(0.0), d.diff.abs() + 1.96 * d.se))
                .collect();
            series.push((format!("{} {} (p = {:.2})", f.scheme, f.target, f.order), pts));
            if let Some(e) = f.expected {
                orders.push((format!("{} {}", f.scheme, f.target), e));
            }
        }
        // Within 1 %: curves the eye cannot tell apart (EM and Milstein have the same
        // conditional mean on GBM; only their sampling noise differs).
        let series = merge_identical(series, 0.01, " ~ ");
        let slopes = ref_slopes(&series, &orders);
        let path = ctx.figure_file("weak_mc_coupled.svg");
        jetsde::plot::loglog(
            &path,
            &LogLog {
                title: format!(
                    "coupled weak differences on {} ({} paths)",
                    f0.problem,
                    f0.paths.map(|p| p.to_string()).unwrap_or_else(|| "?".into())
                ),
                x_label: format!("coarse step h_k (h_k+1 = h_k / {ratio})"),
                y_label: "|E f(X_h_k) - E f(X_h_k+1)| (bars: 95% MC)".into(),
                series: series.into_iter().map(|(label, points)| Series { label, points }).collect(),
                slopes,
            },
        )?;
        out.push(path);
    }
    Ok(out)
}
