//! Scheme comparison on the jet (issue 4 item 6): strong and weak error against step size
//! and against run time, on a developed jet with the bead set fixed over the window, for the
//! scene as it is and a stiff variant (smaller viscosity, larger G/μ). See
//! `jetsde::study::jet::compare` for the method.
//!
//! Data: `jet_compare.csv`. Figures: `jet_compare_{strong,weak,work}_<case>.svg`.

use std::path::{Path, PathBuf};

use anyhow::Result;
use serde::{Deserialize, Serialize};

use jetsde::study::jet::compare::{CompareConfig, compare};
use jetsde::scheme::SchemeName;
use jetsde::jet::scene::Scene;
use jetsde::plot::{LogLog, Series};
use jetsde::report::CsvOut;

use crate::common::{self, Computed, Ctx, Loaded, Tier, num};

pub const NAME: &str = "jet_compare";

#[derive(Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    scene: String,
    stiff_viscosity_pa_s: f64,
    schemes: Vec<String>,
    steps: Vec<u64>,
    window_s: f64,
    t0_s: f64,
    prerun_scheme: String,
    prerun_dt_s: f64,
    reference: String,
    reference_factor: u64,
    reference_check_paths: usize,
    paths: usize,
    seed: u64,
    v_cap_m_s: f64,
    stability_span_s: f64,
}

type Plan = (Scene, Vec<SchemeName>, SchemeName, SchemeName);

fn check(cfg: &Loaded<Config>, t: Tier) -> Result<Plan> {
    let c = cfg.get(t);
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/scenes").join(&c.scene);
    let sc = Scene::load(&path).map_err(|e| common::invalid(cfg, t, "scene", &c.scene, e))?;
    let parse = |key: &str, s: &str| jetsde::jet::schemes::parse(s).map_err(|e| common::invalid(cfg, t, key, s, e));
    if c.schemes.is_empty() {
        return Err(common::invalid(cfg, t, "schemes", &c.schemes, "name at least one jet scheme"));
    }
    let schemes = c.schemes.iter().map(|s| parse("schemes", s)).collect::<Result<Vec<_>>>()?;
    common::steps(cfg, t, "steps", &c.steps)?;
    common::at_least(cfg, t, "paths", c.paths, 2)?;
    for (key, v) in [("window_s", c.window_s), ("t0_s", c.t0_s), ("prerun_dt_s", c.prerun_dt_s), ("stiff_viscosity_pa_s", c.stiff_viscosity_pa_s), ("v_cap_m_s", c.v_cap_m_s), ("stability_span_s", c.stability_span_s)] {
        if !(v > 0.0 && v.is_finite()) {
            return Err(common::invalid(cfg, t, key, v, "must be positive and finite"));
        }
    }
    Ok((sc, schemes, parse("prerun_scheme", &c.prerun_scheme)?, parse("reference", &c.reference)?))
}

pub const HEADER: &[&str] = &[
    "case", "scheme", "steps", "h", "strong_error", "strong_ci", "weak_error_lambda", "weak_ci", "diverged", "paths", "seconds_median", "drift_evals",
    "h_estimate", "beads", "h_ref", "reference_check", "lambda_ref", "long_run_stable",
];

pub fn compute(ctx: &Ctx) -> Result<Computed> {
    let (cfg, (scene, schemes, prerun, reference)) = common::load_checked::<Config, _>(ctx, NAME, check)?;
    let t = ctx.tier;
    let c = cfg.get(t);
    let mut stiff = scene.clone();
    stiff.material.viscosity = c.stiff_viscosity_pa_s;
    stiff.spec.jet.viscosity_pa_s = c.stiff_viscosity_pa_s;
    stiff.spec.name = format!("{}-stiff", scene.spec.name);
    let cc = CompareConfig {
        schemes,
        steps: c.steps.clone(),
        window: c.window_s,
        t0: c.t0_s,
        prerun: (prerun, c.prerun_dt_s),
        reference,
        reference_factor: c.reference_factor,
        reference_check_paths: c.reference_check_paths,
        paths: c.paths,
        seed: c.seed,
        v_cap: c.v_cap_m_s,
        stability_span: c.stability_span_s,
    };
    let path = ctx.data_file("jet_compare.csv");
    let mut out = CsvOut::create(&path, HEADER)?;
    let mut facts = Vec::new();
    for (case, sc) in [("paper", &scene), ("stiff", &stiff)] {
        let start = std::time::Instant::now();
        let r = compare(sc, &cc, &|| {})?;
        eprintln!("   {case}: {} beads, h_ref {:.3e} s, reference check {:.3e} m, in {:.1} s", r.beads, r.h_ref, r.reference_check, start.elapsed().as_secs_f64());
        for p in &r.points {
            out.row([
                case.to_string(),
                p.scheme.clone(),
                p.steps.to_string(),
                num(p.h),
                num(p.strong),
                num(p.strong_ci),
                num(p.weak),
                num(p.weak_ci),
                p.diverged.to_string(),
                p.paths.to_string(),
                num(p.seconds),
                p.drift_evals.to_string(),
                num(p.h_estimate),
                r.beads.to_string(),
                num(r.h_ref),
                num(r.reference_check),
                num(r.lambda_ref),
                p.long_stable.to_string(),
            ])?;
        }
        out.flush()?;
        facts.push(serde_json::json!({"case": case, "viscosity_pa_s": sc.material.viscosity, "beads": r.beads, "h_ref": r.h_ref, "reference_check_m": r.reference_check, "lambda_ref_m": r.lambda_ref, "seconds": start.elapsed().as_secs_f64()}));
    }
    out.finish()?;
    Ok(Computed {
        config: cfg.meta(t),
        seeds: serde_json::json!({"prerun_and_paths": c.seed}),
        files: vec![path],
        extra: serde_json::json!({
            "cases": facts,
            "strong_error": "mean over paths of the RMS over beads of the position error at t0 + window (m), against the reference on the same Brownian tree",
            "weak_error_lambda": "mean over paths of lambda_h - lambda_ref (jet length, m), coupled on the same paths",
            "diverged": "paths stopped by the stability guard (non-finite, or a bead's speed equivalent above v_cap); errors are NaN then",
            "long_run_stable": "steps of size h over stability_span_s from the same start on path 0 stayed within the guard",
            "seconds_median": "wall seconds per path, median over paths; paths ran in parallel on a shared 2-core machine",
        }),
    })
}

#[derive(Debug, Deserialize)]
struct Row {
    case: String,
    scheme: String,
    h: f64,
    strong_error: f64,
    strong_ci: f64,
    weak_error_lambda: f64,
    weak_ci: f64,
    seconds_median: f64,
    beads: usize,
    paths: usize,
    steps: u64,
    diverged: usize,
    h_estimate: f64,
    long_run_stable: bool,
}

/// Least-squares slope of `ln e` against `ln h`.
fn slope(pts: &[(f64, f64)]) -> f64 {
    let n = pts.len() as f64;
    let (mx, my) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0.ln() / n, a.1 + p.1.ln() / n));
    let (sxy, sxx) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + (p.0.ln() - mx) * (p.1.ln() - my), a.1 + (p.0.ln() - mx).powi(2)));
    sxy / sxx
}

/// The summary table of one case: per scheme the measured stability range (the long runs and
/// every path of the window), the estimate, the strong error at three steps, the slope over
/// the four smallest steps and the cost at `steps_at`.
fn summary(rs: &[&Row], names: &[&str]) -> String {
    let mut s = String::from("| scheme | stable up to (s) | first unstable (s) | estimate h* (s) | strong error at 8e-6 / 1.6e-5 / 6.4e-5 / 2.56e-4 s (m) | weak error λ at 8e-6 s (m, ±95 %) | strong slope (4 smallest h) | s per path at 8e-6 s |\n|---|---|---|---|---|---|---|---|\n");
    for n in names {
        let mut v: Vec<&&Row> = rs.iter().filter(|r| r.scheme == *n).collect();
        v.sort_by(|a, b| a.h.total_cmp(&b.h));
        let ok = |r: &Row| r.long_run_stable && r.diverged == 0;
        // Stable up to: the largest h below the first failure, scanning upwards.
        let first_bad = v.iter().find(|r| !ok(r)).map(|r| r.h);
        let up_to = v.iter().take_while(|r| ok(r)).last().map(|r| r.h);
        // "unst." where the step is unstable (a diverged path, or the long run stopped): a
        // window of one or two such steps can still end finite, its error means nothing.
        let at = |steps: u64| v.iter().find(|r| r.steps == steps).filter(|r| ok(r)).map_or("unst.".to_string(), |r| format!("{:.1e}", r.strong_error));
        let weak = v.iter().find(|r| r.steps == 32).filter(|r| ok(r)).map_or("unst.".to_string(), |r| format!("{:+.1e} ± {:.0e}", r.weak_error_lambda, r.weak_ci));
        let small: Vec<(f64, f64)> = v.iter().take(4).filter(|r| r.strong_error > 0.0).map(|r| (r.h, r.strong_error)).collect();
        let secs = v.iter().find(|r| r.steps == 32).filter(|r| ok(r)).map_or(f64::NAN, |r| r.seconds_median);
        s.push_str(&format!(
            "| {n} | {} | {} | {:.1e} | {} / {} / {} / {} | {weak} | {:.2} | {secs:.1e} |\n",
            up_to.map_or("—".into(), |h| format!("{h:.2e}")),
            first_bad.map_or("none ≤ 2.56e-4".into(), |h| format!("{h:.2e}")),
            v[0].h_estimate,
            at(32),
            at(16),
            at(4),
            at(1),
            if small.len() == 4 { slope(&small) } else { f64::NAN },
        ));
    }
    s
}

pub fn plot(ctx: &Ctx) -> Result<Vec<PathBuf>> {
    let rows: Vec<Row> = common::read_csv(&ctx.data_file("jet_compare.csv"))?;
    let mut files = Vec::new();
    let mut cases: Vec<&str> = rows.iter().map(|r| r.case.as_str()).collect();
    cases.dedup();
    let mut md = String::new();
    for case in cases {
        let rs: Vec<&Row> = rows.iter().filter(|r| r.case == case).collect();
        let mut names: Vec<&str> = rs.iter().map(|r| r.scheme.as_str()).collect();
        names.dedup();
        let (beads, paths) = (rs[0].beads, rs[0].paths);
        md.push_str(&format!("### {case} ({beads} beads, {paths} paths)\n\n{}\n", summary(&rs, &names)));
        let series = |f: &dyn Fn(&Row) -> Option<(f64, f64, f64, f64)>| -> Vec<Series> {
            names.iter().map(|n| Series { label: n.to_string(), points: rs.iter().filter(|r| r.scheme == *n).filter_map(|r| f(r)).collect() }).collect()
        };
        let ok = |v: f64| v.is_finite() && v > 0.0;
        let figs = [
            ("strong", "step h (s)", "strong error: RMS position error (m), 95% CI", series(&|r| ok(r.strong_error).then(|| (r.h, r.strong_error, (r.strong_error - r.strong_ci).max(r.strong_error * 1e-3), r.strong_error + r.strong_ci)))),
            ("weak", "step h (s)", "|weak error of jet length| (m), 95% CI", series(&|r| {
                let w = r.weak_error_lambda.abs();
                ok(w).then(|| (r.h, w, (w - r.weak_ci).max(w * 1e-3), w + r.weak_ci))
            })),
            ("work", "wall seconds per path (median)", "strong error (m)", series(&|r| (ok(r.strong_error) && ok(r.seconds_median)).then(|| (r.seconds_median, r.strong_error, r.strong_error, r.strong_error)))),
        ];
        for (kind, xl, yl, s) in figs {
            let path = ctx.figure_file(&format!("jet_compare_{kind}_{case}.svg"));
            jetsde::plot::loglog(&path, &LogLog { title: format!("jet, {case} case: {beads} beads, {paths} paths (diverged points omitted)"), x_label: xl.into(), y_label: yl.into(), series: s, slopes: Vec::new() })?;
            files.push(path);
        }
    }
    let path = ctx.figure_file("jet_compare.md");
    std::fs::write(&path, md).map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
    files.push(path);
    Ok(files)
}
