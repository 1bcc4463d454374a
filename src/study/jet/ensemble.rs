//! Ensembles of jet trajectories (the paper's Tables 2 and 3, Figs. 3–8): independent runs
//! of one scene in parallel, each trajectory keyed by its global index, their first hits,
//! late-window observables merged in trajectory order, and the ensemble's files.

use std::path::Path;

use crate::jet::observables::Observations;
use crate::jet::record::FirstHit;
use crate::jet::run::{RunConfig, SERIES_HEADER, Stop, run_inner};
use crate::jet::scene::Scene;
use crate::error::{Error, Result};
use crate::output::{CsvOut, num};
use crate::study::mean_sd;

/// Header of `first_hit.csv`.
pub const FIRST_HIT_HEADER: &[&str] = &["trajectory", "t_first", "v_jet", "lambda", "tortuosity", "y", "z", "phase", "v_jet_x", "t_any"];

/// Header of `stationary_trajectories.csv`: each trajectory's time means over its window.
pub const STATIONARY_HEADER: &[&str] = &["trajectory", "theta_full_deg", "theta_paper_deg", "lambda", "tortuosity", "tortuosity_collector", "samples"];

/// What an ensemble returns.
#[derive(Debug, Clone)]
pub struct EnsembleResult {
    /// First hits `(trajectory, hit, phase)`, sorted by trajectory (trajectories that never
    /// hit within an end time are absent).
    pub hits: Vec<(u64, FirstHit, f64)>,
    /// Late observables merged over all trajectories in trajectory order, if any.
    pub late: Option<Observations>,
}

/// Run `trajectories` independent trajectories of `scene` in parallel (rayon over
/// trajectories; trajectory `i` always gets the noise and nozzle phase of global index `i`).
///
/// With `Stop::FirstHit` each stops at its first hit; with `Stop::Time(T)` each runs to `T`
/// and the scene's late observables (`[outputs]`) are accumulated, merged over trajectories
/// in trajectory order (so results do not depend on the thread count) and written into
/// `out`. Each first hit is written to `first_hit.csv` the moment it happens, each
/// trajectory's stationary means to `stationary_trajectories.csv` when it ends; then
/// `summary.csv` has mean, SD and SE of every first-hit observable (the paper's Table 2) and,
/// when present, of the stationary ones (Table 3; see [`crate::jet::observables`] for how the SD is
/// defined there). A scene with `[outputs.impacts]` gets every trajectory's collector
/// contacts and removals in `OUT/impacts/trajectory_NNNN.csv` ([`impacts_path`]), a row per
/// event as it happens.
pub fn ensemble(scene: &Scene, cfg: &RunConfig, trajectories: u64, out: &Path, progress: &(dyn Fn() + Sync)) -> Result<EnsembleResult> {
    ensemble_with(scene, cfg, trajectories, out, EnsembleOutputs::default(), progress)
}

/// Optional outputs of [`ensemble_with`].
#[derive(Debug, Clone, Copy, Default)]
pub struct EnsembleOutputs {
    /// Each trajectory's time series (a row every `print_every`, [`SERIES_HEADER`]) in
    /// `OUT/series/trajectory_NNNN.csv`, written as it runs, and at the end
    /// `OUT/mean_series.csv` ([`MEAN_SERIES_HEADER`]): mean and SD over the trajectories of
    /// the instantaneous λ, Λ, leading-bead speed, full aperture and bead count at every print
    /// time (the paper's time-dependent means `<λ(t)>`, `<Λ(t)>`, `<υ(t)>`, its Figs. 3 and
    /// 4). A trajectory contributes at the print times it reached: in a first-hit ensemble
    /// the late rows average only the trajectories still flying (the `trajectories` column
    /// says how many).
    pub series: bool,
}

/// Header of `mean_series.csv`.
pub const MEAN_SERIES_HEADER: &[&str] = &[
    "t", "trajectories", "lambda_mean", "lambda_sd", "tortuosity_mean", "tortuosity_sd", "speed_lead_mean", "speed_lead_sd",
    "theta_full_deg_mean", "theta_full_deg_sd", "n_mean",
];

/// The per-trajectory series file of trajectory `i` under an ensemble's output directory.
pub fn series_path(out: &Path, i: u64) -> std::path::PathBuf {
    out.join("series").join(format!("trajectory_{i:04}.csv"))
}

/// The per-trajectory impacts file of trajectory `i` under an ensemble's output directory
/// (written when the scene has `[outputs.impacts]`; [`crate::jet::observables`] has its columns).
pub fn impacts_path(out: &Path, i: u64) -> std::path::PathBuf {
    out.join("impacts").join(format!("trajectory_{i:04}.csv"))
}

/// Average the per-trajectory series of `ids` (as [`EnsembleOutputs::series`] wrote them)
/// row by row into `OUT/mean_series.csv`. Rows are matched by index, so every trajectory
/// must print at the same times (same `dt` and `print_every`): a time that differs by more
/// than 1e-9 relative is an error naming the file.
pub fn write_mean_series(out: &Path, ids: &[u64]) -> Result<()> {
    // Columns of SERIES_HEADER used here: t, n, speed_lead, lambda, tortuosity, theta_full_deg.
    const COLS: [&str; 6] = ["t", "n", "speed_lead", "lambda", "tortuosity", "theta_full_deg"];
    let idx: Vec<usize> = COLS.iter().map(|c| SERIES_HEADER.iter().position(|h| h == c).expect("series column")).collect();
    // acc[row] = (t, count, Σ and Σ² of λ, Λ, speed, Θ, Σ n)
    let mut acc: Vec<(f64, u64, [f64; 4], [f64; 4], f64)> = Vec::new();
    for &i in ids {
        let f = series_path(out, i);
        let mut rd = csv::Reader::from_path(&f).map_err(|e| Error::invalid(f.display().to_string(), "read", e.to_string()))?;
        for (k, rec) in rd.records().enumerate() {
            let rec = rec.map_err(|e| Error::invalid(f.display().to_string(), format!("row {}", k + 2), e.to_string()))?;
            let get = |j: usize| -> Result<f64> {
                rec.get(idx[j]).and_then(|v| v.parse::<f64>().ok()).ok_or_else(|| {
                    Error::invalid(f.display().to_string(), format!("row {} column {}", k + 2, COLS[j]), "not a number")
                })
            };
            let (t, n, vals) = (get(0)?, get(1)?, [get(3)?, get(4)?, get(2)?, get(5)?]);
            if k == acc.len() {
                acc.push((t, 0, [0.0; 4], [0.0; 4], 0.0));
            } else if (acc[k].0 - t).abs() > 1e-9 * t.abs().max(1e-300) {
                return Err(Error::invalid(f.display().to_string(), format!("row {} t = {t}", k + 2), format!("other trajectories print at t = {} here; the series of an ensemble must share dt and print_every", acc[k].0)));
            }
            let a = &mut acc[k];
            a.1 += 1;
            for j in 0..4 {
                a.2[j] += vals[j];
                a.3[j] += vals[j] * vals[j];
            }
            a.4 += n;
        }
    }
    let mut w = CsvOut::create(out.join("mean_series.csv"), MEAN_SERIES_HEADER)?;
    for (t, c, s, s2, n) in acc {
        let cf = c as f64;
        let mut cells = vec![num(t), c.to_string()];
        for j in 0..4 {
            let m = s[j] / cf;
            // Sample SD from the sums; clamp the rounding residue of a zero variance at 0.
            let sd = if c > 1 { ((s2[j] - cf * m * m) / (cf - 1.0)).max(0.0).sqrt() } else { f64::NAN };
            cells.push(num(m));
            cells.push(num(sd));
        }
        cells.push(num(n / cf));
        w.row(cells)?;
    }
    w.finish()
}

/// [`ensemble`] with optional outputs.
pub fn ensemble_with(scene: &Scene, cfg: &RunConfig, trajectories: u64, out: &Path, opts: EnsembleOutputs, progress: &(dyn Fn() + Sync)) -> Result<EnsembleResult> {
    let t = Tables::of(scene, cfg, opts);
    let ids: Vec<u64> = (0..trajectories).collect();
    let (records, err) = run_set(scene, cfg, &ids, Vec::new(), out, t, progress, &|_| Ok(()))?;
    let res = finish_tables(out, &scene.spec.name, t, &records, err.is_none())?;
    match err {
        Some(e) => Err(e),
        None => Ok(res),
    }
}

/// One trajectory's part of an ensemble: its first hit and nozzle phase, its stationary time
/// means (the row of `stationary_trajectories.csv`: Θ full, Θ paper, λ, Λ, Λ_collector and
/// the sample count) and its late-window accumulators.
#[derive(Debug, Clone)]
pub struct TrajectoryRecord {
    /// Global trajectory index.
    pub trajectory: u64,
    /// First hit and nozzle phase, if it hit.
    pub hit: Option<(FirstHit, f64)>,
    /// Stationary time means and samples, if the scene asks for them.
    pub stationary: Option<([f64; 5], u64)>,
    /// Late accumulators, if any late observable is on.
    pub late: Option<Observations>,
}

/// Which of an ensemble's tables a scene and run configuration produce.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Tables {
    /// Per-trajectory series and `mean_series.csv`.
    pub series: bool,
    /// Per-trajectory `impacts/` files.
    pub impacts: bool,
    /// Late observables (a run to an end time with late `[outputs]`).
    pub late: bool,
    /// `stationary_trajectories.csv`.
    pub stationary: bool,
}

impl Tables {
    /// The tables of an ensemble of `scene` run with `cfg` and `opts`.
    pub fn of(scene: &Scene, cfg: &RunConfig, opts: EnsembleOutputs) -> Self {
        let o = scene.spec.outputs.as_ref();
        let late = matches!(cfg.stop, Stop::Time(_)) && o.is_some_and(|o| o.has_late());
        Tables { series: opts.series, impacts: o.is_some_and(|o| o.impacts.is_some()), late, stationary: late && o.is_some_and(|o| o.stationary.is_some()) }
    }
}

fn hit_cells(i: u64, f: &FirstHit, phase: f64) -> Vec<String> {
    vec![i.to_string(), num(f.t_first), num(f.v_jet), num(f.lambda), num(f.tortuosity), num(f.y), num(f.z), num(phase), num(f.v_jet_x), num(f.t_any)]
}

fn stationary_cells(i: u64, s: &([f64; 5], u64)) -> Vec<String> {
    let mut c = vec![i.to_string()];
    c.extend(s.0.iter().map(|&v| num(v)));
    c.push(s.1.to_string());
    c
}

/// Run the trajectories `ids` (in parallel, each keyed by its global index), after `prior`
/// records of the same ensemble loaded from an earlier run. `first_hit.csv` and
/// `stationary_trajectories.csv` get a row the moment it is known (under `.partial`, in
/// completion order); [`finish_tables`] writes them complete and sorted. `on_done` sees each
/// finished trajectory. Returns all records sorted by trajectory and the first error, if a
/// trajectory failed (the others still finish and are returned).
#[allow(clippy::too_many_arguments)]
fn run_set(
    scene: &Scene,
    cfg: &RunConfig,
    ids: &[u64],
    prior: Vec<TrajectoryRecord>,
    out: &Path,
    t: Tables,
    progress: &(dyn Fn() + Sync),
    on_done: &(dyn Fn(&TrajectoryRecord) -> Result<()> + Sync),
) -> Result<(Vec<TrajectoryRecord>, Option<Error>)> {
    use rayon::prelude::*;
    for (on, name) in [(t.series, "series"), (t.impacts, "impacts")] {
        if on {
            let d = out.join(name);
            std::fs::create_dir_all(&d).map_err(|e| Error::io(&d, e))?;
        }
    }
    let mut first = CsvOut::create(out.join("first_hit.csv"), FIRST_HIT_HEADER)?;
    let mut stat = match t.stationary {
        true => Some(CsvOut::create(out.join("stationary_trajectories.csv"), STATIONARY_HEADER)?),
        false => None,
    };
    for r in &prior {
        if let Some((f, p)) = &r.hit {
            first.row(hit_cells(r.trajectory, f, *p))?;
        }
        if let (Some(w), Some(s)) = (stat.as_mut(), &r.stationary) {
            w.row(stationary_cells(r.trajectory, s))?;
        }
    }
    first.flush()?;
    if let Some(w) = stat.as_mut() {
        w.flush()?;
    }
    let csv = std::sync::Mutex::new(first);
    let stat_csv = stat.map(std::sync::Mutex::new);
    // Snapshots are a single-run output; an ensemble would write one series per trajectory.
    // A first-hit ensemble ends before any late window opens: build no accumulators.
    let mut scene_run = scene.clone();
    if !t.late {
        scene_run.spec.outputs = None;
    }
    if let Some(o) = scene_run.spec.outputs.as_mut() {
        o.snapshots = None;
    }
    let results: Vec<Result<TrajectoryRecord>> = ids
        .par_iter()
        .map(|&i| {
            let mut c = cfg.clone();
            c.trajectory = i;
            if t.series {
                c.series_file = Some(series_path(out, i));
            }
            if t.impacts {
                c.impacts_file = Some(impacts_path(out, i));
            }
            let write_hit = |f: &FirstHit, phase: f64| -> Result<()> {
                let mut w = csv.lock().unwrap_or_else(|p| p.into_inner());
                w.row(hit_cells(i, f, phase))?;
                w.flush()
            };
            // A divergence is diagnosed by a guarded re-run of this trajectory (only then).
            let (r, _, _) = run_inner(&scene_run, &c, None, &|_| {}, &write_hit, None).map_err(|e| super::diagnose::diagnose_failure(&scene_run, &c, e))?;
            let stationary = match (&stat_csv, &r.stationary) {
                (Some(w), Some(s)) => {
                    let row = ([s.theta_full_deg.mean_or_nan(), s.theta_paper_deg.mean_or_nan(), s.lambda.mean_or_nan(), s.tortuosity.mean_or_nan(), s.tortuosity_collector.mean_or_nan()], s.lambda.n);
                    let mut w = w.lock().unwrap_or_else(|p| p.into_inner());
                    w.row(stationary_cells(i, &row))?;
                    w.flush()?;
                    Some(row)
                }
                _ => None,
            };
            let rec = TrajectoryRecord { trajectory: i, hit: r.first_hit.map(|f| (f, r.phase)), stationary, late: r.late };
            on_done(&rec)?;
            progress();
            Ok(rec)
        })
        .collect();
    let mut done = prior;
    let mut first_err = None;
    for r in results {
        match r {
            Ok(v) => done.push(v),
            Err(e) => {
                first_err.get_or_insert(e);
            }
        }
    }
    done.sort_by_key(|r| r.trajectory);
    // The rows stay under `.partial` here: the complete tables are written sorted.
    csv.into_inner().unwrap_or_else(|p| p.into_inner()).close(false)?;
    if let Some(w) = stat_csv {
        w.into_inner().unwrap_or_else(|p| p.into_inner()).close(false)?;
    }
    Ok((done, first_err))
}

/// The text of a CSV table as [`CsvOut`] writes it.
fn csv_text(header: &[&str], rows: impl IntoIterator<Item = Vec<String>>) -> String {
    let mut s = header.join(",");
    s.push('\n');
    for r in rows {
        s.push_str(&r.join(","));
        s.push('\n');
    }
    s
}

/// `first_hit.csv` and (if on) `stationary_trajectories.csv` of `records` (sorted by
/// trajectory), complete: so the files do not depend on which trajectory finished first, and
/// a merge of shards writes the same bytes. The `.partial` rows written during the run are
/// removed once the complete file is in place.
fn write_sorted(out: &Path, t: Tables, records: &[TrajectoryRecord]) -> Result<()> {
    let mut tables = vec![(
        "first_hit.csv",
        csv_text(FIRST_HIT_HEADER, records.iter().filter_map(|r| r.hit.as_ref().map(|(f, p)| hit_cells(r.trajectory, f, *p)))),
    )];
    if t.stationary {
        tables.push(("stationary_trajectories.csv", csv_text(STATIONARY_HEADER, records.iter().filter_map(|r| r.stationary.as_ref().map(|s| stationary_cells(r.trajectory, s))))));
    }
    for (name, text) in tables {
        let path = out.join(name);
        crate::output::write_atomic(&path, text.as_bytes())?;
        crate::output::remove_stale(&path.with_file_name(format!("{name}.partial")))?;
    }
    Ok(())
}

/// The ensemble's tables from its trajectories' `records` (sorted by trajectory): the late
/// observables merged in trajectory order, `mean_series.csv`, `summary.csv` and the sorted
/// per-trajectory tables. Unless `complete` (a trajectory failed) the tables keep `.partial`
/// names and the rows written during the run stay as they are.
fn finish_tables(out: &Path, name: &str, t: Tables, records: &[TrajectoryRecord], complete: bool) -> Result<EnsembleResult> {
    let mut late: Option<Observations> = None;
    for o in records.iter().filter_map(|r| r.late.as_ref()) {
        match late.as_mut() {
            Some(l) => l.merge(o),
            None => late = Some(o.clone()),
        }
    }
    // Whatever finished is written even if another trajectory failed.
    if let Some(l) = &late {
        l.write(out, name, complete)?;
    }
    if t.series {
        write_mean_series(out, &records.iter().map(|r| r.trajectory).collect::<Vec<_>>())?;
    }
    let hits: Vec<(u64, FirstHit, f64)> = records.iter().filter_map(|r| r.hit.map(|(f, p)| (r.trajectory, f, p))).collect();
    let mut summary = CsvOut::create(out.join("summary.csv"), &["observable", "unit", "mean", "sd", "se", "trajectories", "samples"])?;
    let cols: [(&str, &str, fn(&FirstHit) -> f64); 6] = [
        ("t_first", "s", |f| f.t_first),
        ("t_any", "s", |f| f.t_any),
        ("v_jet", "m/s", |f| f.v_jet),
        ("v_jet_x", "m/s", |f| f.v_jet_x),
        ("lambda", "m", |f| f.lambda),
        ("tortuosity", "1", |f| f.tortuosity),
    ];
    for (name, unit, get) in cols {
        let v: Vec<f64> = hits.iter().map(|h| get(&h.1)).collect();
        let s = mean_sd(&v);
        summary.row([name.to_string(), unit.to_string(), num(s.mean), num(s.sd), num(s.se), s.n.to_string(), s.n.to_string()])?;
    }
    if let Some(l) = &late {
        for (name, unit, mean, sd, se, nt, ns) in l.stationary_rows() {
            summary.row([name.to_string(), unit.to_string(), num(mean), num(sd), num(se), nt.to_string(), ns.to_string()])?;
        }
    }
    // A failed trajectory leaves the ensemble's tables incomplete: they keep `.partial`.
    summary.close(complete)?;
    if complete {
        write_sorted(out, t, records)?;
    }
    Ok(EnsembleResult { hits, late })
}

/// How one shard of an ensemble is chosen and recognised.
#[derive(Debug, Clone)]
pub struct ShardPlan {
    /// Which global indices it runs.
    pub shard: crate::study::shard::Shard,
    /// Global index of trajectory 0 (a sweep numbers the trajectories of all its points in
    /// one sequence; 0 for an ensemble).
    pub offset: u64,
    /// Fingerprint of the run (scene, configuration, trajectories): records of another run
    /// in the directory are refused, not mixed in.
    pub identity: String,
}

impl ShardPlan {
    /// The trajectories of an ensemble of `trajectories` that this shard runs.
    pub fn trajectories(&self, trajectories: u64) -> Vec<u64> {
        (0..trajectories).filter(|&i| self.shard.holds(self.offset + i)).collect()
    }
}

/// The saved record of trajectory `i` under a shard's output directory.
pub fn record_path(out: &Path, i: u64) -> std::path::PathBuf {
    out.join("records").join(format!("trajectory_{i:04}.json"))
}

/// The file of a [`TrajectoryRecord`]: floats as IEEE-754 bits, so that it restores exactly.
#[derive(serde::Serialize, serde::Deserialize)]
struct RecordFile {
    trajectory: u64,
    identity: String,
    /// t_first, t_any, v_jet, v_jet_x, lambda, tortuosity, y, z, phase.
    hit: Option<[u64; 9]>,
    stationary: Option<([u64; 5], u64)>,
    late: Option<crate::jet::observables::ObservationsState>,
}

fn write_record(out: &Path, r: &TrajectoryRecord, identity: &str) -> Result<()> {
    let f = RecordFile {
        trajectory: r.trajectory,
        identity: identity.to_string(),
        hit: r.hit.map(|(f, p)| [f.t_first, f.t_any, f.v_jet, f.v_jet_x, f.lambda, f.tortuosity, f.y, f.z, p].map(f64::to_bits)),
        stationary: r.stationary.map(|(v, n)| (v.map(f64::to_bits), n)),
        late: r.late.as_ref().map(|l| l.state()),
    };
    let text = serde_json::to_string(&f).expect("a record serialises");
    crate::output::write_atomic(&record_path(out, r.trajectory), text.as_bytes())
}

/// Read the record of trajectory `i` from a shard directory `out`, checking it belongs to the
/// run of fingerprint `identity`.
pub fn read_record(out: &Path, i: u64, identity: &str) -> Result<TrajectoryRecord> {
    let p = record_path(out, i);
    let name = p.display().to_string();
    let text = std::fs::read_to_string(&p).map_err(|e| Error::io(&p, e))?;
    let f: RecordFile = serde_json::from_str(&text).map_err(|e| Error::invalid(&name, "content", format!("not a trajectory record ({e}); remove it to re-run the trajectory")))?;
    if f.identity != identity || f.trajectory != i {
        return Err(Error::invalid(
            &name,
            format!("run {} trajectory {}", f.identity, f.trajectory),
            format!("belongs to another run than this one (run {identity}, trajectory {i}); use a fresh --out or remove the directory"),
        ));
    }
    let hit = f.hit.map(|b| {
        let v = b.map(f64::from_bits);
        (FirstHit { t_first: v[0], t_any: v[1], v_jet: v[2], v_jet_x: v[3], lambda: v[4], tortuosity: v[5], y: v[6], z: v[7] }, v[8])
    });
    let late = f.late.as_ref().map(|s| Observations::from_state(s, &name)).transpose()?;
    Ok(TrajectoryRecord { trajectory: i, hit, stationary: f.stationary.map(|(v, n)| (v.map(f64::from_bits), n)), late })
}

/// Run shard `plan` of an ensemble of `trajectories` (the trajectories [`ShardPlan::trajectories`]
/// names) into `out`: their first hits, stationary rows, series and impacts files as
/// [`ensemble_with`] writes them, and each trajectory's record in
/// `OUT/records/trajectory_NNNN.json` ([`record_path`]) when it ends, for `jetsde merge`.
/// A trajectory whose record is already there (an interrupted shard run again) is not re-run.
/// No summary: that is the merge's.
pub fn ensemble_shard(scene: &Scene, cfg: &RunConfig, trajectories: u64, out: &Path, opts: EnsembleOutputs, plan: &ShardPlan, progress: &(dyn Fn() + Sync)) -> Result<Vec<TrajectoryRecord>> {
    let t = Tables::of(scene, cfg, opts);
    let d = out.join("records");
    std::fs::create_dir_all(&d).map_err(|e| Error::io(&d, e))?;
    let (mut prior, mut todo) = (Vec::new(), Vec::new());
    for i in plan.trajectories(trajectories) {
        if record_path(out, i).exists() {
            prior.push(read_record(out, i, &plan.identity)?);
            progress();
        } else {
            todo.push(i);
        }
    }
    let (records, err) = run_set(scene, cfg, &todo, prior, out, t, progress, &|r| write_record(out, r, &plan.identity))?;
    if let Some(e) = err {
        return Err(e);
    }
    write_sorted(out, t, &records)?;
    Ok(records)
}

/// The ensemble of `trajectories` whose records (from its shards) are `records`, written into
/// `out` as one unsharded run writes it: the records are folded in trajectory order, as
/// [`ensemble_with`] folds its trajectories, so the files are the same bytes. Each
/// trajectory's `series/` and `impacts/` files must already be in `out`. `name` titles the
/// figures (the scene's name).
pub fn finish_merged(out: &Path, name: &str, t: Tables, trajectories: u64, mut records: Vec<TrajectoryRecord>) -> Result<EnsembleResult> {
    records.sort_by_key(|r| r.trajectory);
    let ids: Vec<u64> = records.iter().map(|r| r.trajectory).collect();
    if ids != (0..trajectories).collect::<Vec<_>>() {
        let missing: Vec<String> = (0..trajectories).filter(|i| ids.binary_search(i).is_err()).map(|i| i.to_string()).collect();
        return Err(Error::invalid("merge", format!("{} records", ids.len()), format!("the ensemble has {trajectories} trajectories; missing: {}", missing.join(", "))));
    }
    finish_tables(out, name, t, &records, true)
}

/// Fingerprints of an ensemble: `(scene, run)`. The scene's is of its parsed content (so the
/// same scene read from another path, or a sweep point's changed scene, is recognised); the
/// run's adds the configuration (scheme, step, stop, seed, path, adaptivity), the trajectory
/// count and the series interval, and the build's version. Shards of one run agree on both.
pub fn identity(scene: &Scene, cfg: &RunConfig, trajectories: u64, series: Option<f64>) -> (String, String) {
    use crate::study::shard::fingerprint;
    let scene_hash = fingerprint(serde_json::to_string(&scene.spec).expect("a scene serialises").as_bytes());
    // Field by field, not `{cfg:?}`: a scheme's Debug shows its constructor's address, which
    // moves between processes. `{:?}` of a float is its shortest exact round trip.
    let run = format!(
        "{scene_hash}\nscheme {}\ndt {:?}\nstop {:?}\nseed {}\nprint_every {:?}\npath {}\nadaptive {}\ntrajectories {trajectories}\nseries {series:?}\nversion {}",
        cfg.scheme,
        cfg.dt,
        cfg.stop,
        cfg.seed,
        cfg.print_every,
        serde_json::to_string(&cfg.path).expect("a path serialises"),
        serde_json::to_string(&cfg.adaptive).expect("adaptivity serialises"),
        env!("CARGO_PKG_VERSION")
    );
    (scene_hash, fingerprint(run.as_bytes()))
}
