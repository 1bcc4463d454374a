//! `jetsde sweep`: ensembles over a grid of scene parameters (issue 18).
//!
//! A sweep file names a base scene and the scene keys it varies:
//!
//! ```toml
//! scene = "paper-case-2.toml"        # relative to the sweep file
//! trajectories = 4                   # per point
//! until = "first-hit"                # or an end time in seconds (late observables)
//! # scheme, dt, seed: as `jetsde ensemble` (default: the scene's [run])
//! observables = ["t_first", "lambda"]   # rows of summary.csv (default: all)
//! mode = "product"                   # or "zip" (the axes' values side by side)
//! [[grid]]
//! key = "forces.field.potential_v"
//! values = [8.0e3, 9.0e3, 1.0e4]
//! [[grid]]
//! key = "air.velocity_m_s"
//! values = [-5.0, -10.0, -15.0]
//! ```
//!
//! or, instead of `[[grid]]`, an explicit list: `keys = ["a.b", "c.d"]` and
//! `points = [[1.0, 2.0], [3.0, 4.0]]`. A product runs the points with the first axis
//! outermost. Each point is the base scene with its keys set, validated like any scene file.
//!
//! Output: `DIR/sweep.csv` (one row per point × observable: `point`, the swept keys,
//! `observable, unit, mean, sd, se, ci_low, ci_high, trajectories`, the 95 % interval
//! `mean ± t_{0.975, n−1}·se` over the n trajectories), each point's ensemble files in
//! `DIR/points/point_NNN/`, `DIR/sweep_<observable>.svg` (the mean with its 95 % bars against
//! the first swept key, one curve per value of the other keys) and `DIR/meta.json`. Every
//! point uses trajectories 0..n of the same seed: the points differ by their parameters, not
//! their noise.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use serde::Deserialize;
use serde_json::Value;

use crate::error::{Error, Result};
use crate::jet::run::RunConfig;
use crate::jet::scene::Scene;
use crate::output::{CsvOut, num, run_facts, write_json};
use crate::study::jet::ensemble::{self, EnsembleOutputs, ShardPlan};
use crate::study::shard::{Shard, fingerprint};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct GridAxis {
    key: String,
    values: Vec<toml::Value>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    scene: String,
    trajectories: u64,
    until: Option<String>,
    scheme: Option<String>,
    dt: Option<f64>,
    seed: Option<u64>,
    observables: Option<Vec<String>>,
    mode: Option<String>,
    grid: Option<Vec<GridAxis>>,
    keys: Option<Vec<String>>,
    points: Option<Vec<Vec<toml::Value>>>,
}

/// The first-hit rows of an ensemble's summary.csv.
pub const FIRST_HIT_OBSERVABLES: &[&str] = &["t_first", "t_any", "v_jet", "v_jet_x", "lambda", "tortuosity"];
/// Its stationary rows (runs to an end time with `[outputs.stationary]`).
pub const STATIONARY_OBSERVABLES: &[&str] = &["theta_full_deg", "theta_paper_deg", "lambda_stationary", "tortuosity_stationary", "tortuosity_collector"];

/// A loaded, validated sweep.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// The sweep file (for messages).
    pub file: String,
    /// The base scene file.
    pub scene_file: PathBuf,
    base: toml::Table,
    /// Swept keys (dotted scene keys), in the file's order.
    pub keys: Vec<String>,
    /// Each point's values, one per key.
    pub points: Vec<Vec<toml::Value>>,
    /// Trajectories per point.
    pub trajectories: u64,
    /// End of each trajectory, as `--until` takes it.
    pub until: String,
    /// Scheme (default: the scene's).
    pub scheme: Option<String>,
    /// Step (default: the scene's).
    pub dt: Option<f64>,
    /// Seed (default: the scene's).
    pub seed: Option<u64>,
    /// Observables of the table and figures.
    pub observables: Vec<String>,
    /// Each point's scene (validated at load).
    pub scenes: Vec<Scene>,
    /// Fingerprint of the sweep file's content and the base scene's.
    pub hash: String,
}

/// A TOML value as a table cell and label.
pub fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::Float(f) => num(*f),
        toml::Value::Integer(i) => i.to_string(),
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

fn set_key(t: &mut toml::Table, key: &str, v: toml::Value) -> std::result::Result<(), String> {
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err("is not a dotted scene key like forces.field.potential_v".into());
    }
    let mut cur = t;
    for (i, p) in parts[..parts.len() - 1].iter().enumerate() {
        let e = cur.entry(p.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
        cur = match e {
            toml::Value::Table(t) => t,
            _ => return Err(format!("{} is a value, not a table", parts[..=i].join("."))),
        };
    }
    cur.insert(parts[parts.len() - 1].to_string(), v);
    Ok(())
}

impl Sweep {
    /// Read and validate a sweep file: its structure, its observables and every point's scene
    /// (a bad key or value names the sweep file, the point and the key), before anything runs.
    pub fn load(path: &Path) -> Result<Self> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let bad = |key: &str, value: &dyn std::fmt::Display, why: String| Error::invalid(format!("{file}: {key}"), value, why);
        let f: SweepFile = toml::from_str(&text).map_err(|e| Error::invalid(&file, "content", e.message().to_string()))?;
        if f.trajectories == 0 {
            return Err(bad("trajectories", &0, "need at least 1 per point".into()));
        }
        let (keys, points) = match (f.grid, f.keys, f.points) {
            (Some(grid), None, None) => {
                if grid.is_empty() {
                    return Err(bad("grid", &"[]", "name at least one [[grid]] key with its values".into()));
                }
                for a in &grid {
                    if a.values.is_empty() {
                        return Err(bad(&format!("grid {}", a.key), &"values = []", "give at least one value".into()));
                    }
                }
                let keys: Vec<String> = grid.iter().map(|a| a.key.clone()).collect();
                let mode = f.mode.as_deref().unwrap_or("product");
                let points: Vec<Vec<toml::Value>> = match mode {
                    "product" => {
                        let mut pts: Vec<Vec<toml::Value>> = vec![Vec::new()];
                        for a in &grid {
                            pts = pts.into_iter().flat_map(|p| a.values.iter().map(move |v| [p.clone(), vec![v.clone()]].concat())).collect();
                        }
                        pts
                    }
                    "zip" => {
                        let n = grid[0].values.len();
                        if let Some(a) = grid.iter().find(|a| a.values.len() != n) {
                            return Err(bad(&format!("grid {}", a.key), &format!("{} values", a.values.len()), format!("mode = \"zip\" needs as many values on every axis ({} has {n})", grid[0].key)));
                        }
                        (0..n).map(|i| grid.iter().map(|a| a.values[i].clone()).collect()).collect()
                    }
                    m => return Err(bad("mode", &format!("\"{m}\""), "valid: \"product\", \"zip\"".into())),
                };
                (keys, points)
            }
            (None, Some(keys), Some(points)) => {
                if keys.is_empty() || points.is_empty() {
                    return Err(bad("points", &points.len(), "give keys and at least one point".into()));
                }
                if let Some((i, p)) = points.iter().enumerate().find(|(_, p)| p.len() != keys.len()) {
                    return Err(bad(&format!("points[{i}]"), &format!("{} values", p.len()), format!("each point gives one value per key ({} keys)", keys.len())));
                }
                (keys, points)
            }
            _ => return Err(Error::invalid(&file, "grid/points", "give either [[grid]] tables (key, values) or keys = [...] with points = [[...], ...]")),
        };
        let scene_file = path.parent().unwrap_or(Path::new(".")).join(&f.scene);
        let scene_text = std::fs::read_to_string(&scene_file).map_err(|e| bad("scene", &scene_file.display(), format!("cannot read it ({e})")))?;
        let base: toml::Table = toml::from_str(&scene_text).map_err(|e| bad("scene", &scene_file.display(), format!("not a TOML scene ({})", e.message())))?;
        let until = f.until.unwrap_or_else(|| "first-hit".into());
        let observables = f.observables.unwrap_or_else(|| {
            let mut v: Vec<String> = FIRST_HIT_OBSERVABLES.iter().map(|s| s.to_string()).collect();
            if until != "first-hit" {
                v.extend(STATIONARY_OBSERVABLES.iter().map(|s| s.to_string()));
            }
            v
        });
        for o in &observables {
            if !FIRST_HIT_OBSERVABLES.contains(&o.as_str()) && !STATIONARY_OBSERVABLES.contains(&o.as_str()) {
                return Err(bad("observables", &format!("\"{o}\""), format!("valid: {}, {}", FIRST_HIT_OBSERVABLES.join(", "), STATIONARY_OBSERVABLES.join(", "))));
            }
        }
        let mut sw = Sweep { file, scene_file, base, keys, points, trajectories: f.trajectories, until, scheme: f.scheme, dt: f.dt, seed: f.seed, observables, scenes: Vec::new(), hash: String::new() };
        sw.scenes = (0..sw.points.len()).map(|p| sw.point_scene(p)).collect::<Result<_>>()?;
        // Every point's run configuration is checked now too (scheme, dt, until).
        for p in 0..sw.points.len() {
            sw.config(p)?;
        }
        sw.hash = fingerprint(format!("{text}\n{scene_text}").as_bytes());
        Ok(sw)
    }

    /// `k1 = v1, k2 = v2` of point `p`.
    pub fn label(&self, p: usize) -> String {
        self.keys.iter().zip(&self.points[p]).map(|(k, v)| format!("{k} = {}", value_text(v))).collect::<Vec<_>>().join(", ")
    }

    /// The scene of point `p`: the base with the point's keys set one after the other, the
    /// scene validated after each (so an error names the key that made it invalid).
    fn point_scene(&self, p: usize) -> Result<Scene> {
        let mut t = self.base.clone();
        let mut scene = None;
        for (k, v) in self.keys.iter().zip(&self.points[p]) {
            let at = || format!("{}: point {p} ({})", self.file, self.label(p));
            set_key(&mut t, k, v.clone()).map_err(|why| Error::invalid(at(), format!("key {k}"), why))?;
            let text = toml::to_string(&t).map_err(|e| Error::invalid(at(), format!("key {k}"), e.to_string()))?;
            let sc = Scene::parse(&text, &format!("{} point {p}", self.file)).map_err(|e| {
                Error::invalid(at(), format!("key {k} = {}", value_text(v)), format!("the changed scene is not valid: {e}; the key must be a scene key (see `jetsde scene show`) with a valid value"))
            })?;
            scene = Some(sc);
        }
        Ok(scene.expect("a point has at least one key"))
    }

    /// The run configuration of point `p`.
    pub fn config(&self, p: usize) -> Result<RunConfig> {
        RunConfig::from_scene(&self.scenes[p], self.scheme.as_deref(), self.dt, Some(&self.until), self.seed)
            .map_err(|e| Error::invalid(format!("{}: point {p} ({})", self.file, self.label(p)), "run", e.to_string()))
    }
}

/// The output directory of point `p`.
pub fn point_dir(out: &Path, p: usize) -> PathBuf {
    out.join("points").join(format!("point_{p:03}"))
}

/// Progress of a sweep: one bar for the points and one for the trajectories of the running
/// point on a terminal; elsewhere (a batch log) a line every 5 % of all trajectories.
struct SweepProgress {
    bars: Option<(indicatif::MultiProgress, indicatif::ProgressBar, indicatif::ProgressBar)>,
    total: u64,
    done: AtomicU64,
    start: Instant,
}

impl SweepProgress {
    fn new(points: u64, total: u64, label: &str) -> Self {
        let bars = std::io::stderr().is_terminal().then(|| {
            let mp = indicatif::MultiProgress::new();
            let style = indicatif::ProgressStyle::with_template("{msg:36} [{bar:40}] {pos}/{len} {elapsed_precise} eta {eta}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                .progress_chars("=> ");
            let pp = mp.add(indicatif::ProgressBar::new(points).with_style(style.clone()).with_message(format!("{label}: points")));
            let tp = mp.add(indicatif::ProgressBar::new(0).with_style(style).with_message("trajectories"));
            (mp, pp, tp)
        });
        SweepProgress { bars, total, done: AtomicU64::new(0), start: Instant::now() }
    }
    fn point(&self, p: usize, trajectories: u64, label: &str) {
        if let Some((_, _, tp)) = &self.bars {
            tp.set_length(trajectories);
            tp.set_position(0);
            tp.set_message(format!("point {p}: {label}"));
        }
    }
    fn point_done(&self) {
        if let Some((_, pp, _)) = &self.bars {
            pp.inc(1);
        }
    }
    fn trajectory(&self) {
        let d = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        match &self.bars {
            Some((_, _, tp)) => tp.inc(1),
            None => {
                // A line at every 5 % step crossed.
                let (pct, prev) = (100 * d / self.total.max(1), 100 * (d - 1) / self.total.max(1));
                if pct / 5 != prev / 5 || d == self.total {
                    let el = self.start.elapsed().as_secs_f64();
                    let eta = el / d as f64 * (self.total - d) as f64;
                    eprintln!("sweep: {pct:3}% ({d}/{} trajectories), {el:.0} s elapsed, eta {eta:.0} s", self.total);
                }
            }
        }
    }
    fn finish(&self) {
        if let Some((_, pp, tp)) = &self.bars {
            tp.finish_and_clear();
            pp.finish_and_clear();
        }
    }
}

/// The ensemble `meta.json` content of point `p` (its identity decides whether a finished
/// point can be reused).
fn point_meta(sw: &Sweep, p: usize, cfg: &RunConfig, shard: Option<Shard>, seconds: f64) -> Value {
    let mut m = crate::report::jet::ensemble_meta_value(&format!("{} point {p}", sw.file), &sw.scenes[p], cfg, &sw.until, sw.trajectories, None, shard, seconds);
    m["sweep_point"] = serde_json::json!({ "point": p, "label": sw.label(p) });
    m
}

fn read_meta(path: &Path) -> Option<Value> {
    std::fs::read_to_string(path).ok().and_then(|t| serde_json::from_str(&t).ok())
}

/// The sweep's fingerprint of one run: its file and scene, and every point's run identity.
fn sweep_identity(sw: &Sweep) -> Result<String> {
    let mut s = sw.hash.clone();
    for p in 0..sw.points.len() {
        s.push('\n');
        s.push_str(&ensemble::identity(&sw.scenes[p], &sw.config(p)?, sw.trajectories, None).1);
    }
    Ok(fingerprint(s.as_bytes()))
}

fn top_meta(sw: &Sweep, shard: Option<Shard>, seconds: f64) -> Result<Value> {
    let mut m = serde_json::json!({
        "command": "sweep",
        "sweep": sw.file,
        "scene": sw.scene_file.display().to_string(),
        "sweep_hash": sw.hash,
        "identity": sweep_identity(sw)?,
        "keys": sw.keys,
        "points": (0..sw.points.len()).map(|p| serde_json::json!({ "point": p, "values": sw.points[p].iter().map(value_text).collect::<Vec<_>>() })).collect::<Vec<_>>(),
        "trajectories": sw.trajectories,
        "until": sw.until,
        "seed": sw.seed,
        "observables": sw.observables,
        "run": run_facts(seconds),
    });
    if let Some(s) = shard {
        m["shard"] = serde_json::json!(s);
    }
    Ok(m)
}

/// Run the sweep `sw` into `out` (or, with `shard`, that shard of it: the trajectories of
/// global index `p·trajectories + i ≡ I mod N`). Finished points of an earlier run into the
/// same `out` (their `meta.json` names the same run) are not recomputed; a shard also keeps
/// the finished trajectories of an unfinished point. Returns a one-line report.
pub fn run(sw: &Sweep, out: &Path, shard: Option<Shard>) -> Result<String> {
    let start = Instant::now();
    crate::output::create_out_dir(out)?;
    crate::output::remove_stale(&out.join("meta.json"))?;
    let np = sw.points.len();
    let t = sw.trajectories;
    let mine = |p: usize| -> u64 {
        match shard {
            Some(s) => (0..t).filter(|&i| s.holds(p as u64 * t + i)).count() as u64,
            None => t,
        }
    };
    let total: u64 = (0..np).map(mine).sum();
    let pr = SweepProgress::new(np as u64, total, &format!("{} x{np}", Path::new(&sw.file).file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default()));
    let mut reused = 0;
    let res = (|| -> Result<()> {
        for p in 0..np {
            let dir = point_dir(out, p);
            let cfg = sw.config(p)?;
            let identity = ensemble::identity(&sw.scenes[p], &cfg, t, None).1;
            let meta_path = dir.join("meta.json");
            if read_meta(&meta_path).is_some_and(|m| m["identity"] == identity.as_str() && m.get("shard") == shard.map(|s| serde_json::json!(s)).as_ref()) {
                reused += 1;
                for _ in 0..mine(p) {
                    pr.trajectory();
                }
                pr.point_done();
                continue;
            }
            crate::output::create_out_dir(&dir)?;
            crate::output::remove_stale(&meta_path)?;
            pr.point(p, mine(p), &sw.label(p));
            let ps = Instant::now();
            match shard {
                Some(s) => {
                    let plan = ShardPlan { shard: s, offset: p as u64 * t, identity };
                    ensemble::ensemble_shard(&sw.scenes[p], &cfg, t, &dir, EnsembleOutputs::default(), &plan, &|| pr.trajectory())?;
                }
                None => {
                    ensemble::ensemble_with(&sw.scenes[p], &cfg, t, &dir, EnsembleOutputs::default(), &|| pr.trajectory())?;
                }
            }
            write_json(&meta_path, &point_meta(sw, p, &cfg, shard, ps.elapsed().as_secs_f64()))?;
            pr.point_done();
        }
        Ok(())
    })();
    pr.finish();
    res?;
    let note = if reused > 0 { format!(" ({reused} finished points reused)") } else { String::new() };
    if let Some(s) = shard {
        write_json(out.join("meta.json"), &top_meta(sw, Some(s), start.elapsed().as_secs_f64())?)?;
        return Ok(format!("sweep shard {s}: {total} trajectories of {np} points in {}{note}; `jetsde merge` the {} shards", out.display(), s.count));
    }
    table_and_figures(sw, out)?;
    write_json(out.join("meta.json"), &top_meta(sw, None, start.elapsed().as_secs_f64())?)?;
    Ok(format!("sweep: {np} points x {t} trajectories; wrote {} and its figures{note}", out.join("sweep.csv").display()))
}

/// `t_{0.975, n−1}` (NaN below two trajectories).
fn t975(n: u64) -> f64 {
    use statrs::distribution::{ContinuousCDF, StudentsT};
    if n < 2 {
        return f64::NAN;
    }
    StudentsT::new(0.0, 1.0, (n - 1) as f64).map(|d| d.inverse_cdf(0.975)).unwrap_or(f64::NAN)
}

/// One summary.csv row of a point: (unit, mean, sd, se, trajectories).
type SummaryRow = (String, f64, f64, f64, u64);

fn read_summary(path: &Path) -> Result<Vec<(String, SummaryRow)>> {
    let name = path.display().to_string();
    let mut rd = csv::Reader::from_path(path).map_err(|e| Error::invalid(&name, "read", e.to_string()))?;
    let mut rows = Vec::new();
    for (k, rec) in rd.records().enumerate() {
        let rec = rec.map_err(|e| Error::invalid(&name, format!("row {}", k + 2), e.to_string()))?;
        let f = |j: usize| -> Result<f64> { rec.get(j).and_then(|v| v.parse::<f64>().ok()).ok_or_else(|| Error::invalid(&name, format!("row {} column {}", k + 2, j + 1), "not a number")) };
        let n = rec.get(5).and_then(|v| v.parse::<u64>().ok()).ok_or_else(|| Error::invalid(&name, format!("row {} column trajectories", k + 2), "not a count"))?;
        rows.push((rec.get(0).unwrap_or("").to_string(), (rec.get(1).unwrap_or("").to_string(), f(2)?, f(3)?, f(4)?, n)));
    }
    Ok(rows)
}

/// `sweep.csv` and the figures, from every point's `summary.csv` (read back, so a resumed or
/// merged sweep writes the bytes an uninterrupted one does: the CSV numbers round-trip).
fn table_and_figures(sw: &Sweep, out: &Path) -> Result<()> {
    let mut header: Vec<&str> = vec!["point"];
    header.extend(sw.keys.iter().map(String::as_str));
    header.extend(["observable", "unit", "mean", "sd", "se", "ci_low", "ci_high", "trajectories"]);
    let mut w = CsvOut::create(out.join("sweep.csv"), &header)?;
    // obs -> (unit, [(point, mean, lo, hi)])
    let mut fig: Vec<(String, String, Vec<(usize, f64, f64, f64)>)> = sw.observables.iter().map(|o| (o.clone(), String::new(), Vec::new())).collect();
    for p in 0..sw.points.len() {
        let rows = read_summary(&point_dir(out, p).join("summary.csv"))?;
        for (o, fo) in sw.observables.iter().zip(fig.iter_mut()) {
            let (_, (unit, mean, sd, se, n)) = rows.iter().find(|r| &r.0 == o).ok_or_else(|| {
                Error::invalid(format!("{}: observables", sw.file), format!("\"{o}\""), format!("point {p} has no such summary row (stationary observables need an end time `until` and [outputs.stationary] in the scene)"))
            })?;
            let h = t975(*n) * se;
            let mut cells = vec![p.to_string()];
            cells.extend(sw.points[p].iter().map(value_text));
            cells.extend([o.clone(), unit.clone(), num(*mean), num(*sd), num(*se), num(mean - h), num(mean + h), n.to_string()]);
            w.row(cells)?;
            fo.1 = unit.clone();
            fo.2.push((p, *mean, mean - h, mean + h));
        }
        w.flush()?;
    }
    w.finish()?;
    let x_of = |p: usize| match &sw.points[p][0] {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    };
    if (0..sw.points.len()).any(|p| x_of(p).is_none()) {
        eprintln!("note: {} is not numeric: no sweep figures", sw.keys[0]);
        return Ok(());
    }
    let rest = |p: usize| sw.keys[1..].iter().zip(&sw.points[p][1..]).map(|(k, v)| format!("{k} = {}", value_text(v))).collect::<Vec<_>>().join(", ");
    for (o, unit, pts) in &fig {
        let mut curves: Vec<(String, Vec<(f64, f64, f64, f64)>)> = Vec::new();
        for &(p, m, lo, hi) in pts {
            let label = if sw.keys.len() > 1 { rest(p) } else { o.clone() };
            let q = (x_of(p).expect("checked numeric"), m, lo, hi);
            match curves.iter_mut().find(|c| c.0 == label) {
                Some(c) => c.1.push(q),
                None => curves.push((label, vec![q])),
            }
        }
        for c in &mut curves {
            c.1.sort_by(|a, b| a.0.total_cmp(&b.0));
        }
        if !pts.iter().any(|q| q.1.is_finite()) {
            continue;
        }
        let series: Vec<(&str, Vec<(f64, f64, f64, f64)>)> = curves.iter().map(|c| (c.0.as_str(), c.1.clone())).collect();
        crate::plot::maps::lines(&out.join(format!("sweep_{o}.svg")), &format!("{o} against {} (mean, 95 % CI)", sw.keys[0]), &sw.keys[0], &format!("{o} ({unit})"), &series, false)?;
    }
    Ok(())
}

/// Merge the shards of a sweep (`jetsde merge`, after [`crate::report::merge::read_shards`]):
/// every point's ensemble shards merged into `out/points/point_NNN`, then the table and
/// figures as an unsharded sweep writes them.
pub fn merge(shards: &[crate::report::merge::ShardDir], out: &Path, start: Instant) -> Result<String> {
    use crate::report::merge::{ShardDir, merge_ensemble_dirs, merged_meta};
    let s0 = &shards[0];
    let sweep_file = s0.meta["sweep"].as_str().unwrap_or("").to_string();
    let sw = Sweep::load(Path::new(&sweep_file)).map_err(|e| Error::invalid(s0.dir.join("meta.json").display().to_string(), format!("sweep {sweep_file}"), format!("the shards' sweep file must be readable from here to merge them: {e}")))?;
    if s0.meta["sweep_hash"] != sw.hash.as_str() {
        return Err(Error::invalid(&sweep_file, "content", format!("changed since the shards in {} ran (the sweep or its scene differ); merge with the files they ran", s0.dir.display())));
    }
    crate::output::create_out_dir(out)?;
    for p in 0..sw.points.len() {
        let mut ps = Vec::with_capacity(shards.len());
        for s in shards {
            let d = point_dir(&s.dir, p);
            let meta = read_meta(&d.join("meta.json")).ok_or_else(|| Error::invalid(d.display().to_string(), "no meta.json", "this shard's point did not finish; run the shard again"))?;
            ps.push(ShardDir { dir: d, meta, shard: s.shard });
        }
        let pd = point_dir(out, p);
        merge_ensemble_dirs(&ps, p as u64 * sw.trajectories, &pd)?;
        write_json(pd.join("meta.json"), &merged_meta(&ps, 0.0))?;
    }
    table_and_figures(&sw, out)?;
    write_json(out.join("meta.json"), &merged_meta(shards, start.elapsed().as_secs_f64()))?;
    Ok(format!("merged {} sweep shards: {} points; wrote {}", shards.len(), sw.points.len(), out.join("sweep.csv").display()))
}
