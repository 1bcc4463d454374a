//! The files a jet run and a jet ensemble write when they end: `meta.json` (what ran) and,
//! for a run, `result.json` (its result). The run's own outputs (series, snapshots, the late
//! window) are written while it runs, by the run itself.

use std::path::Path;

use crate::error::{Error, Result};
use crate::jet::run::{RunConfig, RunResult};
use crate::jet::scene::Scene;
use crate::output::{run_facts, write_json};
use crate::study::jet::ensemble;
use crate::study::shard::Shard;

/// `meta.json` and `result.json` of `jetsde run` on the scene `sc` read from `file`.
pub fn run_files(out: &Path, file: &str, sc: &Scene, cfg: &RunConfig, res: &RunResult, seconds: f64) -> Result<()> {
    let meta = serde_json::json!({
        "command": "run",
        "scene": file,
        "scene_name": sc.spec.name,
        "conventions": sc.conventions,
        "scheme": cfg.scheme.to_string(),
        "dt": cfg.dt,
        "seed": cfg.seed,
        "path": cfg.path,
        "adaptive": cfg.adaptive,
        "nozzle_phase_rad": res.phase,
        "run": run_facts(seconds),
    });
    write_json(out.join("meta.json"), &meta)?;
    write_json(out.join("result.json"), &serde_json::to_value(res).expect("a run result serialises"))
}

/// `meta.json` of `jetsde ensemble` (`until` as the user gave it; `series` the series
/// interval, if series were written; `shard` the shard it ran, if sharded). The `scene_hash`
/// and `identity` fingerprints ([`crate::study::jet::ensemble::identity`]) and `tables` let
/// `jetsde merge` check that shards belong together and rebuild the ensemble's files.
#[allow(clippy::too_many_arguments)]
pub fn ensemble_meta(out: &Path, file: &str, sc: &Scene, cfg: &RunConfig, until: &str, trajectories: u64, series: Option<f64>, shard: Option<Shard>, seconds: f64) -> Result<()> {
    write_json(out.join("meta.json"), &ensemble_meta_value(file, sc, cfg, until, trajectories, series, shard, seconds))
}

/// The content of [`ensemble_meta`].
#[allow(clippy::too_many_arguments)]
pub fn ensemble_meta_value(file: &str, sc: &Scene, cfg: &RunConfig, until: &str, trajectories: u64, series: Option<f64>, shard: Option<Shard>, seconds: f64) -> serde_json::Value {
    let (scene_hash, identity) = ensemble::identity(sc, cfg, trajectories, series);
    let tables = ensemble::Tables::of(sc, cfg, ensemble::EnsembleOutputs { series: series.is_some() });
    let mut meta = serde_json::json!({
        "command": "ensemble",
        "scene": file,
        "scene_name": sc.spec.name,
        "scene_hash": scene_hash,
        "identity": identity,
        "conventions": sc.conventions,
        "scheme": cfg.scheme.to_string(),
        "dt": cfg.dt,
        "seed": cfg.seed,
        "until": until,
        "path": cfg.path,
        "adaptive": cfg.adaptive,
        "trajectories": trajectories,
        "series_print_every": series,
        "tables": tables,
        "run": run_facts(seconds),
    });
    if let Some(s) = shard {
        meta["shard"] = serde_json::json!(s);
    }
    meta
}

/// `error.json` of a run that stopped with `e`: the message and, for a divergence, its
/// fields (`t`, `h`, `step`, `bead`, `block`, `value` and the diagnosis), so that a script can
/// tell a failed run from a finished one (which writes `result.json` instead).
pub fn error_file(out: &Path, e: &Error) -> Result<()> {
    let mut v = serde_json::json!({ "status": "failed", "message": e.to_string() });
    if let Error::NonFinite { trajectory, t, h, step, bead, block, value, diagnosis } = e {
        v["non_finite"] = serde_json::json!({
            "trajectory": trajectory, "t": t, "h": h, "step": step, "bead": bead, "block": block,
            "value": value.to_string(), "diagnosis": diagnosis,
        });
    }
    write_json(out.join("error.json"), &v)
}
