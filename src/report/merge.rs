//! `jetsde merge`: the shards of one sharded run (`--shard I/N`) combined into the files one
//! unsharded run writes. Each shard directory must hold a finished shard (`meta.json` is
//! written last) of the same run: same command, scene, seed, version, configuration and
//! shard count N, every shard 0..N−1 exactly once.

use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::error::{Error, Result};
use crate::output::{run_facts, write_json};
use crate::study::jet::ensemble::{self, ShardPlan, Tables};
use crate::study::shard::Shard;

/// A finished shard directory and its `meta.json`.
#[derive(Debug, Clone)]
pub struct ShardDir {
    /// The directory.
    pub dir: PathBuf,
    /// Its `meta.json`.
    pub meta: Value,
    /// Which shard it is.
    pub shard: Shard,
}

/// The `meta.json` fields that must agree between the shards of one run, and how messages
/// name them.
const AGREE: &[(&str, &str)] = &[
    ("command", "/command"),
    ("jetsde version", "/run/jetsde_version"),
    ("scene", "/scene_hash"),
    ("sweep", "/sweep_hash"),
    ("seed", "/seed"),
    ("shard count N", "/shard/count"),
    ("trajectories", "/trajectories"),
    ("run configuration", "/identity"),
];

fn show(v: Option<&Value>) -> String {
    match v {
        None | Some(Value::Null) => "none".into(),
        Some(Value::String(s)) => s.clone(),
        Some(v) => v.to_string(),
    }
}

/// Read the shard directories `dirs` and check that they are the complete set of shards of
/// one run (errors name the directory and what differs, is missing or is given twice).
pub fn read_shards(dirs: &[PathBuf], out: &Path) -> Result<Vec<ShardDir>> {
    if dirs.is_empty() {
        return Err(Error::invalid("SHARD_DIR", "none", "name the shard directories to merge (each written by a run with --shard I/N)"));
    }
    let mut shards: Vec<ShardDir> = Vec::with_capacity(dirs.len());
    for d in dirs {
        if d == out {
            return Err(Error::invalid("--out", out.display(), "is one of the shard directories; merge into a new directory"));
        }
        let mp = d.join("meta.json");
        let text = std::fs::read_to_string(&mp).map_err(|e| {
            Error::invalid(d.display().to_string(), "no meta.json", format!("not a finished shard ({e}): a shard writes meta.json when all its trajectories have ended; run it (again) with the same --shard"))
        })?;
        let meta: Value = serde_json::from_str(&text).map_err(|e| Error::invalid(mp.display().to_string(), "content", format!("not JSON ({e})")))?;
        let shard: Shard = serde_json::from_value(meta.get("shard").cloned().unwrap_or(Value::Null))
            .map_err(|_| Error::invalid(d.display().to_string(), "not a shard", "its meta.json names no shard (it was run without --shard I/N); only shards are merged"))?;
        shards.push(ShardDir { dir: d.clone(), meta, shard });
    }
    let first = &shards[0];
    for s in &shards[1..] {
        for (what, ptr) in AGREE {
            let (a, b) = (first.meta.pointer(ptr), s.meta.pointer(ptr));
            if a != b {
                return Err(Error::invalid(
                    s.dir.display().to_string(),
                    format!("{what} {}", show(b)),
                    format!("differs from {} ({what} {}): the shards of one merge must come from one run", first.dir.display(), show(a)),
                ));
            }
        }
    }
    let n = first.shard.count;
    let mut seen: std::collections::BTreeMap<u64, &Path> = std::collections::BTreeMap::new();
    for s in &shards {
        if let Some(prev) = seen.insert(s.shard.index, &s.dir) {
            return Err(Error::invalid(s.dir.display().to_string(), format!("shard {}", s.shard), format!("given twice: {} and {} are both shard {}", prev.display(), s.dir.display(), s.shard)));
        }
    }
    if (seen.len() as u64) < n {
        // The first few missing ones (N comes from a file: never a list of N entries).
        let missing: Vec<String> = (0..n).filter(|i| !seen.contains_key(i)).take(8).map(|i| format!("{i}/{n}")).collect();
        let more = if n - seen.len() as u64 > missing.len() as u64 { ", ..." } else { "" };
        return Err(Error::invalid("merge", format!("{} of {n} shards", shards.len()), format!("missing shard(s) {}{more}: run them with --shard and merge all {n}", missing.join(", "))));
    }
    shards.sort_by_key(|s| s.shard.index);
    Ok(shards)
}

/// The merged `meta.json`: the shards' common record without the `shard`, the list of shards
/// (directory, shard, their run facts) and the merge's own run facts.
pub fn merged_meta(shards: &[ShardDir], seconds: f64) -> Value {
    let mut meta = shards[0].meta.clone();
    if let Some(m) = meta.as_object_mut() {
        m.remove("shard");
    }
    meta["shards"] = Value::Array(
        shards.iter().map(|s| serde_json::json!({ "dir": s.dir.display().to_string(), "shard": s.shard.to_string(), "run": s.meta.get("run") })).collect(),
    );
    meta["run"] = run_facts(seconds);
    meta
}

fn field<'a>(s: &'a ShardDir, key: &str) -> Result<&'a Value> {
    s.meta.get(key).ok_or_else(|| Error::invalid(s.dir.join("meta.json").display().to_string(), key, "missing: not a shard of this jetsde"))
}

fn copy_file(from: &Path, to: &Path) -> Result<()> {
    let bytes = std::fs::read(from).map_err(|e| Error::io(from, e))?;
    if let Some(d) = to.parent() {
        std::fs::create_dir_all(d).map_err(|e| Error::io(d, e))?;
    }
    crate::output::write_atomic(to, &bytes)
}

/// Merge the ensemble shards `shards` ([`read_shards`]) of an ensemble into `out` (records
/// read from `records/`, series and impacts files copied), then into `out`'s own tables
/// (see [`ensemble::finish_merged`]). `offset` is the global index of trajectory 0 (0 for
/// an ensemble; a sweep point's first index). Returns the result.
pub fn merge_ensemble_dirs(shards: &[ShardDir], offset: u64, out: &Path) -> Result<ensemble::EnsembleResult> {
    let s0 = &shards[0];
    let trajectories = field(s0, "trajectories")?.as_u64().unwrap_or(0);
    let identity = field(s0, "identity")?.as_str().unwrap_or("").to_string();
    let name = field(s0, "scene_name")?.as_str().unwrap_or("").to_string();
    let tables: Tables = serde_json::from_value(field(s0, "tables")?.clone()).map_err(|e| Error::invalid(s0.dir.join("meta.json").display().to_string(), "tables", e.to_string()))?;
    crate::output::create_out_dir(out)?;
    let mut records = Vec::with_capacity(trajectories as usize);
    for s in shards {
        let plan = ShardPlan { shard: s.shard, offset, identity: identity.clone() };
        for i in plan.trajectories(trajectories) {
            records.push(ensemble::read_record(&s.dir, i, &identity)?);
            if tables.series {
                copy_file(&ensemble::series_path(&s.dir, i), &ensemble::series_path(out, i))?;
            }
            if tables.impacts {
                copy_file(&ensemble::impacts_path(&s.dir, i), &ensemble::impacts_path(out, i))?;
            }
        }
    }
    ensemble::finish_merged(out, &name, tables, trajectories, records)
}

/// `jetsde merge`: merge the shard directories `dirs` into `out`. Returns a one-line report.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<String> {
    let start = std::time::Instant::now();
    let shards = read_shards(dirs, out)?;
    match shards[0].meta.get("command").and_then(Value::as_str) {
        Some("ensemble") => {
            let res = merge_ensemble_dirs(&shards, 0, out)?;
            write_json(out.join("meta.json"), &merged_meta(&shards, start.elapsed().as_secs_f64()))?;
            Ok(format!("merged {} shards: {} trajectories hit the collector; wrote {}", shards.len(), res.hits.len(), out.display()))
        }
        Some("sweep") => crate::report::sweep::merge(&shards, out, start),
        other => Err(Error::invalid(shards[0].dir.join("meta.json").display().to_string(), format!("command {}", show(other.map(|s| Value::String(s.into())).as_ref())), "only shards of `jetsde ensemble` and `jetsde sweep` are merged")),
    }
}
