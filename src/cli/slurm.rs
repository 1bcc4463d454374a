//! `jetsde slurm`: the batch scripts of a sharded ensemble or sweep on a Slurm cluster, one
//! shard per task of a job array and a merge job that runs when the whole array succeeded.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// `jetsde slurm` arguments.
#[derive(Debug, clap::Args)]
pub(super) struct SlurmArgs {
    /// A sweep file (a TOML file with `scene` and `trajectories`) or a scene file (an ensemble;
    /// give --trajectories).
    file: PathBuf,
    /// Shards: the array has tasks 0..N-1, one shard each.
    #[arg(long)]
    shards: u64,
    /// Trajectories of a scene's ensemble.
    #[arg(long)]
    trajectories: Option<u64>,
    /// Threads of each task (its --cpus-per-task).
    #[arg(long = "cpus-per-task", default_value_t = 1)]
    cpus: u64,
    /// Time limit of each task (#SBATCH --time), e.g. 02:00:00.
    #[arg(long)]
    time: Option<String>,
    /// Partition (#SBATCH --partition).
    #[arg(long)]
    partition: Option<String>,
    /// Directory of the scripts, the shards (DIR/shard-I), the logs and the merged result
    /// (DIR/merged).
    #[arg(long)]
    out: PathBuf,
    /// More arguments of `jetsde ensemble` (after --), e.g. -- --until 0.5 --dt 1e-7.
    #[arg(last = true)]
    extra: Vec<String>,
}

/// `'s'` for a POSIX shell.
fn quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

fn absolute(p: &Path) -> Result<PathBuf> {
    std::path::absolute(p).map_err(|e| Error::io(p, e))
}

/// Write DIR/array.sbatch, DIR/merge.sbatch and DIR/submit.sh.
pub(super) fn run(a: &SlurmArgs) -> Result<()> {
    if a.shards == 0 {
        return Err(Error::invalid("--shards", 0, "need at least 1 (the array's tasks)"));
    }
    if a.cpus == 0 {
        return Err(Error::invalid("--cpus-per-task", 0, "need at least 1"));
    }
    let file = absolute(&a.file)?;
    let text = std::fs::read_to_string(&file).map_err(|e| Error::io(&file, e))?;
    let table: toml::Table = toml::from_str(&text).map_err(|e| Error::invalid(a.file.display().to_string(), "content", format!("not TOML ({})", e.message())))?;
    let is_sweep = table.contains_key("trajectories") && table.contains_key("scene");
    let bin = std::env::current_exe().map_err(|e| Error::io("the jetsde binary", e))?;
    let mut cmd = vec![quote(&bin.display().to_string()), "--threads".into(), a.cpus.to_string()];
    if is_sweep {
        if a.trajectories.is_some() {
            return Err(Error::invalid("--trajectories", a.trajectories.unwrap_or(0), "a sweep file sets its trajectories per point itself"));
        }
        crate::report::sweep::Sweep::load(&a.file)?;
        cmd.extend(["sweep".into(), quote(&file.display().to_string())]);
    } else {
        let t = a.trajectories.ok_or_else(|| Error::invalid("--trajectories", "missing", "a scene's ensemble needs --trajectories (or give a sweep file)"))?;
        crate::jet::scene::Scene::load(&a.file)?;
        cmd.extend(["ensemble".into(), quote(&file.display().to_string()), "--trajectories".into(), t.to_string()]);
    }
    if let Some(bad) = a.extra.iter().find(|x| *x == "--out" || *x == "--shard" || x.starts_with("--out=") || x.starts_with("--shard=")) {
        return Err(Error::invalid("slurm -- arguments", bad, "--out and --shard are set by the scripts (DIR/shard-I)"));
    }
    cmd.extend(a.extra.iter().map(|x| quote(x)));
    crate::output::create_out_dir(&a.out)?;
    let dir = absolute(&a.out)?;
    let logs = dir.join("logs");
    std::fs::create_dir_all(&logs).map_err(|e| Error::io(&logs, e))?;
    let d = dir.display().to_string();
    let name = file.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "jetsde".into());
    let mut head = String::new();
    if let Some(t) = &a.time {
        head.push_str(&format!("#SBATCH --time={t}\n"));
    }
    if let Some(p) = &a.partition {
        head.push_str(&format!("#SBATCH --partition={p}\n"));
    }
    let n = a.shards;
    let array = format!(
        "#!/bin/bash\n# Written by `jetsde slurm`: shard $SLURM_ARRAY_TASK_ID of {n} per array task.\n#SBATCH --job-name=jetsde-{name}\n#SBATCH --array=0-{}\n#SBATCH --cpus-per-task={}\n#SBATCH --output={d}/logs/shard-%a.log\n{head}set -euo pipefail\nexec {} --shard \"${{SLURM_ARRAY_TASK_ID}}/{n}\" --out {}\"/shard-${{SLURM_ARRAY_TASK_ID}}\"\n",
        n - 1,
        a.cpus,
        cmd.join(" "),
        quote(&d),
    );
    let shard_dirs: Vec<String> = (0..n).map(|i| quote(&format!("{d}/shard-{i}"))).collect();
    let merge = format!(
        "#!/bin/bash\n# Written by `jetsde slurm`: merges the {n} shards once the array has succeeded.\n#SBATCH --job-name=jetsde-{name}-merge\n#SBATCH --cpus-per-task=1\n#SBATCH --output={d}/logs/merge.log\n{head}set -euo pipefail\nexec {} merge {} --out {}\n",
        quote(&bin.display().to_string()),
        shard_dirs.join(" "),
        quote(&format!("{d}/merged")),
    );
    let submit = format!(
        "#!/bin/sh\n# Written by `jetsde slurm`: submit the array, then the merge after it (afterok).\nset -eu\narray=$(sbatch --parsable {q}/array.sbatch)\narray=${{array%%;*}}\nmerge=$(sbatch --parsable --dependency=afterok:\"$array\" {q}/merge.sbatch)\nmerge=${{merge%%;*}}\necho \"array job $array ({n} shards), merge job $merge (runs after the array succeeds)\"\necho \"result: {d}/merged\"\n",
        q = quote(&d),
    );
    for (f, body) in [("array.sbatch", &array), ("merge.sbatch", &merge), ("submit.sh", &submit)] {
        let p = dir.join(f);
        crate::output::write_atomic(&p, body.as_bytes())?;
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).map_err(|e| Error::io(&p, e))?;
    }
    println!("wrote {d}/array.sbatch ({n} tasks x {} CPUs), {d}/merge.sbatch and {d}/submit.sh; submit with", a.cpus);
    println!("  jid=$(sbatch --parsable {d}/array.sbatch)");
    println!("  sbatch --dependency=afterok:$jid {d}/merge.sbatch");
    println!("(or {d}/submit.sh, which does both); the merged result goes to {d}/merged");
    Ok(())
}
