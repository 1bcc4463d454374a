//! The extreme-case suite (issue 4 item 5; methods.md §3.5): every jet scheme on every scene
//! of `experiments/scenes/extreme/`, at the scene's `[run] dt_s` for a short fixed simulated
//! time, under the stability guard of `jetsde::study::jet::diagnose`.
//!
//! Each run ends **stable** (finite, every bead's speed equivalent `v_eq ≤ v_cap` to the end),
//! **stopped** with the guard's diagnosis (time, bead id, largest force term at that bead, the
//! explicit stiff term and the estimated stable step), **error** (any other error, with its
//! message) or **panic** (caught and reported, so one bad case cannot hide the others). A
//! stopped run whose estimate lies below its step is re-run at the estimate (`verify_*`
//! columns) when that takes at most `max_verify_steps` steps; stable runs report the estimate
//! too, which shows how conservative it is.
//!
//! Data: `extreme.csv`. Table: `extreme.md` (figures directory, drawn from the CSV).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use jetsde::study::jet::diagnose::guarded;
use jetsde::scheme::SchemeName;
use jetsde::jet::scene::Scene;
use jetsde::report::CsvOut;

use crate::common::{self, Computed, Ctx, Loaded, Tier, num};

pub const NAME: &str = "extreme";

#[derive(Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Scene stems in `experiments/scenes/extreme/`.
    cases: Vec<String>,
    /// Jet scheme names (`jetsde run --scheme` spellings).
    schemes: Vec<String>,
    /// Simulated time (s); omit for each scene's `[run] until`.
    until_s: Option<f64>,
    /// Time step (s) for every case; omit for each scene's `[run] dt_s`.
    dt_s: Option<f64>,
    /// Speed-equivalent bound of the energy test (m/s).
    v_cap_m_s: f64,
    /// Re-run stopped cases at the estimated stable step, up to this many steps (0: never).
    max_verify_steps: u64,
}

/// The scenes' directory.
pub fn scene_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/scenes/extreme")
}

type Plan = (Vec<(String, Scene)>, Vec<SchemeName>);

fn check(cfg: &Loaded<Config>, t: Tier) -> Result<Plan> {
    let c = cfg.get(t);
    if c.cases.is_empty() {
        return Err(common::invalid(cfg, t, "cases", &c.cases, "name at least one scene of experiments/scenes/extreme/"));
    }
    let mut scenes = Vec::new();
    for name in &c.cases {
        let path = scene_dir().join(format!("{name}.toml"));
        let sc = Scene::load(&path).map_err(|e| common::invalid(cfg, t, "cases", name, e))?;
        if sc.spec.run.is_none() {
            return Err(common::invalid(cfg, t, "cases", name, "the scene has no [run] table (dt_s, until)"));
        }
        scenes.push((name.clone(), sc));
    }
    if c.schemes.is_empty() {
        return Err(common::invalid(cfg, t, "schemes", &c.schemes, "name at least one jet scheme"));
    }
    let schemes = c.schemes.iter().map(|s| jetsde::jet::schemes::parse(s).map_err(|e| common::invalid(cfg, t, "schemes", s, e))).collect::<Result<Vec<_>>>()?;
    for (key, v) in [("until_s", c.until_s), ("dt_s", c.dt_s)] {
        if let Some(u) = v {
            if !(u > 0.0 && u.is_finite()) {
                return Err(common::invalid(cfg, t, key, u, "must be a positive time in seconds"));
            }
        }
    }
    if !(c.v_cap_m_s > 0.0 && c.v_cap_m_s.is_finite()) {
        return Err(common::invalid(cfg, t, "v_cap_m_s", c.v_cap_m_s, "must be a positive speed in m/s"));
    }
    Ok((scenes, schemes))
}

pub const HEADER: &[&str] = &[
    "case", "scheme", "dt_s", "until_s", "status", "steps", "max_speed_eq_m_s", "t_stop_s", "reason", "bead_id", "force_term", "force_n",
    "stiff_term", "stiff_rate_s", "h_stable_est_s", "limiting_bead_id", "estimate_t_s", "verify_dt_s", "verify_status",
    "verify_max_speed_eq_m_s", "wall_s", "message",
];

pub fn compute(ctx: &Ctx) -> Result<Computed> {
    let (cfg, (scenes, schemes)) = common::load_checked::<Config, _>(ctx, NAME, check)?;
    let t = ctx.tier;
    let c = cfg.get(t);
    let jobs: Vec<(usize, usize)> = (0..scenes.len()).flat_map(|i| (0..schemes.len()).map(move |j| (i, j))).collect();
    let path = ctx.data_file("extreme.csv");
    let csv = std::sync::Mutex::new(CsvOut::create(&path, HEADER)?);
    // Each run is deterministic (fixed seed), so the thread count changes only the order in
    // which rows are written; they are sorted when the table is drawn.
    jobs.par_iter().try_for_each(|&(i, j)| -> Result<()> {
        let (name, sc) = &scenes[i];
        let run = sc.spec.run.as_ref().context("checked")?;
        let scheme = &schemes[j];
        let until = c.until_s.unwrap_or(match run.until {
            jetsde::jet::scene::Until::Time(u) => u,
            _ => 3e-3,
        });
        let dt = c.dt_s.unwrap_or(run.dt_s);
        let o = guarded(sc, *scheme, dt, until, c.v_cap_m_s);
        let (mut vdt, mut vstatus, mut vmax) = (f64::NAN, String::new(), f64::NAN);
        if let Some(d) = &o.diagnosis {
            if d.h_stable.is_finite() && d.h_stable > 0.0 && d.h_stable < dt {
                vdt = d.h_stable;
                if (until / d.h_stable) as u64 <= c.max_verify_steps {
                    let v = guarded(sc, *scheme, d.h_stable, until, c.v_cap_m_s);
                    vstatus = v.status.to_string();
                    vmax = v.max_veq;
                } else {
                    vstatus = format!("skipped ({:.0} steps > max_verify_steps)", until / d.h_stable);
                }
            } else if d.h_stable.is_finite() {
                vstatus = "estimate >= dt: not explained by the linear modes".into();
            }
        }
        let d = o.diagnosis.as_ref();
        let est = d.map(|d| (d.h_stable, d.limiting_bead_id, d.stiff_term, d.stiff_rate)).or(o.estimate);
        eprintln!("   {name} × {scheme}: {} ({:.1} s){}", o.status, o.wall, d.map(|d| format!(" at t = {:.3e} s, bead {}, {}; h* = {:.2e} s {vstatus}", d.t, d.bead_id, d.force_term, d.h_stable)).unwrap_or_default());
        let mut w = csv.lock().unwrap_or_else(|p| p.into_inner());
        w.row([
            name.clone(),
            scheme.to_string(),
            num(dt),
            num(until),
            o.status.to_string(),
            o.steps.to_string(),
            num(o.max_veq),
            common::opt(d.map(|d| d.t)),
            d.map(|d| d.reason.clone()).unwrap_or_default(),
            d.map(|d| d.bead_id.to_string()).unwrap_or_default(),
            d.map(|d| d.force_term.to_string()).unwrap_or_default(),
            common::opt(d.map(|d| d.force_n)),
            est.map(|e| e.2.to_string()).unwrap_or_default(),
            common::opt(est.map(|e| e.3)),
            common::opt(est.map(|e| e.0)),
            est.and_then(|e| e.1).map(|b| b.to_string()).unwrap_or_default(),
            common::opt(d.map(|d| d.estimate_t)),
            if vdt.is_finite() { num(vdt) } else { String::new() },
            vstatus,
            if vmax.is_finite() { num(vmax) } else { String::new() },
            format!("{:.3}", o.wall),
            o.message.replace(['\n', ','], ";"),
        ])?;
        Ok(w.flush()?)
    })?;
    csv.into_inner().unwrap_or_else(|p| p.into_inner()).finish()?;
    Ok(Computed {
        config: cfg.meta(t),
        seeds: serde_json::json!({"scenes": scenes.iter().map(|(n, s)| (n.clone(), s.spec.run.as_ref().map(|r| r.seed))).collect::<Vec<_>>()}),
        files: vec![path],
        extra: serde_json::json!({
            "stable": "finite state and max over beads and steps of v_eq = max(|v_k|, |sigma_k|/sqrt(G rho)) <= v_cap",
            "h_stable_est": "largest h with spectral radius of the scheme's step on the per-bead linearised modes <= exp(h/T) (src/study/jet/diagnose.rs)",
            "wall_s": "per run, two runs in parallel on a shared machine",
        }),
    })
}

#[derive(Debug, Deserialize)]
struct Row {
    case: String,
    scheme: String,
    dt_s: f64,
    until_s: f64,
    status: String,
    max_speed_eq_m_s: f64,
    t_stop_s: Option<f64>,
    reason: String,
    bead_id: Option<u64>,
    force_term: String,
    stiff_term: String,
    stiff_rate_s: Option<f64>,
    h_stable_est_s: Option<f64>,
    verify_status: String,
    message: String,
}

/// The Markdown table of `rows` (cases × schemes), then one line per stopped run.
pub fn markdown(csv: &Path) -> Result<String> {
    let mut rows: Vec<Row> = common::read_csv(csv)?;
    rows.sort_by(|a, b| (a.case.as_str(), a.scheme.as_str()).cmp(&(b.case.as_str(), b.scheme.as_str())));
    let mut cases: Vec<&str> = Vec::new();
    let mut schemes: Vec<&str> = Vec::new();
    for r in &rows {
        if !cases.contains(&r.case.as_str()) {
            cases.push(&r.case);
        }
        if !schemes.contains(&r.scheme.as_str()) {
            schemes.push(&r.scheme);
        }
    }
    let mut s = String::new();
    s.push_str(&format!("| case (dt, T) | {} |\n|---|{}\n", schemes.join(" | "), "---|".repeat(schemes.len())));
    for c in &cases {
        let first = rows.iter().find(|r| r.case == *c).context("row")?;
        s.push_str(&format!("| {c} ({:.0e} s, {:.0e} s) |", first.dt_s, first.until_s));
        for sc in &schemes {
            let cell = match rows.iter().find(|r| r.case == *c && r.scheme == *sc) {
                None => "—".to_string(),
                Some(r) if r.status == "stable" => format!("stable ({:.0} m/s)", r.max_speed_eq_m_s),
                Some(r) if r.status == "stopped" => {
                    let v = match r.verify_status.as_str() {
                        "stable" => " ✓",
                        "stopped" => " ✗",
                        _ => "",
                    };
                    format!("**stopped** h\\*={}{v}", r.h_stable_est_s.map_or("?".into(), |h| format!("{h:.1e}")))
                }
                Some(r) => format!("**{}**", r.status),
            };
            s.push_str(&format!(" {cell} |"));
        }
        s.push('\n');
    }
    s.push_str("\nStopped runs (time, bead id, reason, largest force at that bead; explicit stiff term at the bead limiting the estimate):\n\n");
    for r in rows.iter().filter(|r| r.status == "stopped") {
        s.push_str(&format!(
            "- {} × {}: t = {:.3e} s, bead {}, {}, force {}; stiff term {} ({:.2e} 1/s), h* = {:.2e} s, re-run at h*: {}\n",
            r.case,
            r.scheme,
            r.t_stop_s.unwrap_or(f64::NAN),
            r.bead_id.map_or("?".into(), |b| b.to_string()),
            r.reason,
            r.force_term,
            r.stiff_term,
            r.stiff_rate_s.unwrap_or(f64::NAN),
            r.h_stable_est_s.unwrap_or(f64::NAN),
            if r.verify_status.is_empty() { "—" } else { &r.verify_status },
        ));
    }
    for r in rows.iter().filter(|r| r.status != "stopped" && r.status != "stable") {
        s.push_str(&format!("- {} × {}: **{}**: {}\n", r.case, r.scheme, r.status, r.message));
    }
    Ok(s)
}

pub fn plot(ctx: &Ctx) -> Result<Vec<PathBuf>> {
    let md = markdown(&ctx.data_file("extreme.csv"))?;
    let path = ctx.figure_file("extreme.md");
    std::fs::write(&path, md).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(vec![path])
}
