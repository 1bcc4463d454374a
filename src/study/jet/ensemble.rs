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
    use rayon::prelude::*;
    if opts.series {
        let d = out.join("series");
        std::fs::create_dir_all(&d).map_err(|e| Error::io(&d, e))?;
    }
    let impacts_on = scene.spec.outputs.as_ref().is_some_and(|o| o.impacts.is_some());
    if impacts_on {
        let d = out.join("impacts");
        std::fs::create_dir_all(&d).map_err(|e| Error::io(&d, e))?;
    }
    let csv = std::sync::Mutex::new(CsvOut::create(out.join("first_hit.csv"), FIRST_HIT_HEADER)?);
    let late_on = matches!(cfg.stop, Stop::Time(_)) && scene.spec.outputs.as_ref().is_some_and(|o| o.has_late());
    let stat_csv = match late_on && scene.spec.outputs.as_ref().is_some_and(|o| o.stationary.is_some()) {
        true => Some(std::sync::Mutex::new(CsvOut::create(out.join("stationary_trajectories.csv"), STATIONARY_HEADER)?)),
        false => None,
    };
    // Snapshots are a single-run output; an ensemble would write one series per trajectory.
    // A first-hit ensemble ends before any late window opens: build no accumulators.
    let mut scene_run = scene.clone();
    if !late_on {
        scene_run.spec.outputs = None;
    }
    if let Some(o) = scene_run.spec.outputs.as_mut() {
        o.snapshots = None;
    }
    let results: Vec<Result<(u64, Option<FirstHit>, f64, Option<Observations>)>> = (0..trajectories)
        .into_par_iter()
        .map(|i| {
            let mut c = cfg.clone();
            c.trajectory = i;
            if opts.series {
                c.series_file = Some(series_path(out, i));
            }
            if impacts_on {
                c.impacts_file = Some(impacts_path(out, i));
            }
            let write_hit = |f: &FirstHit, phase: f64| -> Result<()> {
                let mut w = csv.lock().unwrap_or_else(|p| p.into_inner());
                w.row([i.to_string(), num(f.t_first), num(f.v_jet), num(f.lambda), num(f.tortuosity), num(f.y), num(f.z), num(phase), num(f.v_jet_x), num(f.t_any)])?;
                w.flush()
            };
            // A divergence is diagnosed by a guarded re-run of this trajectory (only then).
            let (r, _, _) = run_inner(&scene_run, &c, None, &|_| {}, &write_hit, None).map_err(|e| super::diagnose::diagnose_failure(&scene_run, &c, e))?;
            if let (Some(w), Some(s)) = (&stat_csv, &r.stationary) {
                let mut w = w.lock().unwrap_or_else(|p| p.into_inner());
                w.row([i.to_string(), num(s.theta_full_deg.mean_or_nan()), num(s.theta_paper_deg.mean_or_nan()), num(s.lambda.mean_or_nan()), num(s.tortuosity.mean_or_nan()), num(s.tortuosity_collector.mean_or_nan()), s.lambda.n.to_string()])?;
                w.flush()?;
            }
            progress();
            Ok((i, r.first_hit, r.phase, r.late))
        })
        .collect();
    let mut done = Vec::with_capacity(results.len());
    let mut first_err = None;
    for r in results {
        match r {
            Ok(v) => done.push(v),
            Err(e) => {
                first_err.get_or_insert(e);
            }
        }
    }
    done.sort_by_key(|h| h.0);
    let mut late: Option<Observations> = None;
    for (_, _, _, o) in &done {
        if let Some(o) = o {
            match late.as_mut() {
                Some(l) => l.merge(o),
                None => late = Some(o.clone()),
            }
        }
    }
    // Whatever finished is written even if another trajectory failed.
    if let Some(l) = &late {
        l.write(out, &scene.spec.name, first_err.is_none())?;
    }
    if opts.series {
        write_mean_series(out, &done.iter().map(|d| d.0).collect::<Vec<_>>())?;
    }
    let hits: Vec<(u64, FirstHit, f64)> = done.iter().filter_map(|(i, f, p, _)| f.map(|f| (*i, f, *p))).collect();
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
    let complete = first_err.is_none();
    summary.close(complete)?;
    csv.into_inner().unwrap_or_else(|p| p.into_inner()).close(complete)?;
    if let Some(w) = stat_csv {
        w.into_inner().unwrap_or_else(|p| p.into_inner()).close(complete)?;
    }
    if let Some(e) = first_err {
        return Err(e);
    }
    Ok(EnsembleResult { hits, late })
}
