//! Shared plumbing of the experiments: tiers, config loading with located errors, the
//! config hash, output paths, CSV read-back and the metadata file.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use serde::Serialize;
use serde::de::DeserializeOwned;

use jetsde::study::Problem;
use jetsde::scheme::SchemeName;

/// Both tiers: every config is checked whole, so a broken full tier fails the quick run too.
pub const TIERS: [Tier; 2] = [Tier::Quick, Tier::Full];

/// Which tier of a config runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tier {
    Quick,
    Full,
}

impl Tier {
    pub fn as_str(self) -> &'static str {
        match self {
            Tier::Quick => "quick",
            Tier::Full => "full",
        }
    }
}

/// Where an experiment reads its config and writes its outputs.
#[derive(Debug, Clone)]
pub struct Ctx {
    pub tier: Tier,
    pub configs: PathBuf,
    pub data: PathBuf,
    pub figures: PathBuf,
}

impl Ctx {
    pub fn data_file(&self, file: &str) -> PathBuf {
        self.data.join(file)
    }

    pub fn figure_file(&self, file: &str) -> PathBuf {
        self.figures.join(file)
    }
}

/// A config file with both tiers, `[quick]` and `[full]`; unknown keys are errors.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct Tiers<T> {
    quick: T,
    full: T,
}

/// A loaded config: both tiers plus what the metadata records about the file.
#[derive(Debug)]
pub struct Loaded<T> {
    pub path: PathBuf,
    pub text: String,
    pub hash: String,
    pub quick: T,
    pub full: T,
}

impl<T: Serialize> Loaded<T> {
    /// The values of tier `t`.
    pub fn get(&self, t: Tier) -> &T {
        match t {
            Tier::Quick => &self.quick,
            Tier::Full => &self.full,
        }
    }

    /// Metadata fields describing the config and the values of tier `t`.
    pub fn meta(&self, t: Tier) -> serde_json::Value {
        serde_json::json!({
            "file": display_path(&self.path),
            "hash_fnv1a64": self.hash,
            "tier_values": serde_json::to_value(self.get(t)).unwrap_or(serde_json::Value::Null),
            "text": self.text,
        })
    }
}

/// `path` relative to the crate root when it lies below it (metadata stays machine-neutral).
pub fn display_path(path: &Path) -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    path.strip_prefix(root).unwrap_or(path).display().to_string()
}

/// 64-bit FNV-1a of `bytes` (stable across Rust versions and platforms, unlike
/// `DefaultHasher`).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Load `<configs>/<name>.toml` with both tiers. Syntax errors, missing, unknown and
/// mistyped keys (in either tier) name the file, the table, the key's line and the value.
pub fn load<T: DeserializeOwned>(ctx: &Ctx, name: &str) -> Result<Loaded<T>> {
    let path = ctx.configs.join(format!("{name}.toml"));
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read the config of experiment `{name}` at {}", path.display()))?;
    let tiers: Tiers<T> = toml::from_str(&text).map_err(|e| locate(&path, &text, &e))?;
    let hash = format!("{:016x}", fnv1a64(text.as_bytes()));
    Ok(Loaded { path, text, hash, quick: tiers.quick, full: tiers.full })
}

/// Load an experiment's config and validate *both* tiers with `check` before anything runs
/// (a bad full tier is reported even on a quick run); returns the config and the checked
/// plan of the tier being run.
pub fn load_checked<T: DeserializeOwned, P>(
    ctx: &Ctx,
    name: &str,
    check: impl Fn(&Loaded<T>, Tier) -> Result<P>,
) -> Result<(Loaded<T>, P)> {
    let cfg = load::<T>(ctx, name)?;
    for t in TIERS {
        check(&cfg, t)?;
    }
    let plan = check(&cfg, ctx.tier)?;
    Ok((cfg, plan))
}

/// Turn a TOML error into "file: \[table\] line N `key = value`: message".
fn locate(path: &Path, text: &str, e: &toml::de::Error) -> anyhow::Error {
    let msg = e.message().trim().to_string();
    let Some(span) = e.span() else {
        return anyhow!("{}: {msg}", path.display());
    };
    let start = span.start.min(text.len());
    let line_no = text[..start].matches('\n').count() + 1;
    let lines: Vec<&str> = text.lines().collect();
    let line = lines.get(line_no - 1).copied().unwrap_or("").trim();
    // The enclosing table: the nearest `[header]` at or above the line.
    let table = lines[..line_no.min(lines.len())]
        .iter()
        .rev()
        .map(|l| l.trim())
        .find(|l| l.starts_with('[') && l.ends_with(']'))
        .unwrap_or("(top level)");
    if line.starts_with('[') {
        anyhow!("{}: table {table} (line {line_no}): {msg}", path.display())
    } else {
        anyhow!("{}: table {table}, line {line_no} `{line}`: {msg}", path.display())
    }
}

/// An invalid value found after parsing: names the file, the tier's table, the key and the value.
pub fn invalid<T>(cfg: &Loaded<T>, tier: Tier, key: &str, value: impl std::fmt::Debug, reason: impl std::fmt::Display) -> anyhow::Error {
    anyhow!("{}: [{}].{key} = {value:?}: {reason}", cfg.path.display(), tier.as_str())
}

/// Parse scheme names from a config key.
pub fn schemes<T>(cfg: &Loaded<T>, tier: Tier, key: &str, names: &[String]) -> Result<Vec<SchemeName>> {
    if names.is_empty() {
        return Err(invalid(cfg, tier, key, names, "name at least one scheme"));
    }
    names
        .iter()
        .map(|n| SchemeName::parse(n).map_err(|e| invalid(cfg, tier, key, n, e)))
        .collect()
}

/// A catalogue problem named in a config key.
pub fn problem<T>(cfg: &Loaded<T>, tier: Tier, key: &str, name: &str) -> Result<Box<dyn Problem>> {
    jetsde::study::problem(name).map_err(|e| invalid(cfg, tier, key, name, e))
}

/// Check a step ladder from a config key.
pub fn steps<T>(cfg: &Loaded<T>, tier: Tier, key: &str, steps: &[u64]) -> Result<()> {
    if steps.len() < 2 || steps.contains(&0) {
        return Err(invalid(cfg, tier, key, steps, "give at least two positive step counts, e.g. [64, 128, 256]"));
    }
    Ok(())
}

/// Check a count from a config key.
pub fn at_least<T>(cfg: &Loaded<T>, tier: Tier, key: &str, value: usize, min: usize) -> Result<()> {
    if value < min {
        return Err(invalid(cfg, tier, key, value, format!("must be at least {min}")));
    }
    Ok(())
}

/// Read a CSV written by a compute step into typed rows; a missing file says how to make it.
pub fn read_csv<R: DeserializeOwned>(path: &Path) -> Result<Vec<R>> {
    if !path.exists() {
        bail!(
            "{} does not exist; compute it first (run without --plot-only, e.g. `cargo run --release --bin experiments -- --only …`)",
            path.display()
        );
    }
    let mut rd = csv::Reader::from_path(path).with_context(|| format!("cannot open {}", path.display()))?;
    let mut out = Vec::new();
    for (i, row) in rd.deserialize().enumerate() {
        out.push(row.with_context(|| format!("{}: row {} cannot be read", path.display(), i + 2))?);
    }
    if out.is_empty() {
        bail!("{} has a header but no rows", path.display());
    }
    Ok(out)
}

/// Float cell for CSV (the library's format: full precision, `NaN`/`inf` spelled out).
pub fn num(v: f64) -> String {
    jetsde::report::num(v)
}

/// Optional float cell (empty when absent).
pub fn opt(v: Option<f64>) -> String {
    v.map(num).unwrap_or_default()
}

/// Compatible schemes of `problem` among `wanted`, and the skipped ones.
pub fn compatible(problem: &dyn Problem, wanted: &[SchemeName]) -> (Vec<SchemeName>, Vec<SchemeName>) {
    wanted.iter().copied().partition(|s| problem.check_scheme(*s).is_ok())
}

/// What a compute step hands back for the metadata file.
#[derive(Debug)]
pub struct Computed {
    /// The config description ([`Loaded::meta`]).
    pub config: serde_json::Value,
    /// Every seed used.
    pub seeds: serde_json::Value,
    /// Data files written.
    pub files: Vec<PathBuf>,
    /// Experiment-specific facts (skipped pairs, reference checks, …).
    pub extra: serde_json::Value,
}

/// Write `<data>/<name>.json`: tier, config (file, FNV-1a hash, text, values), seeds, the
/// run facts (commit, machine, threads, wall time) and the experiment's own facts.
pub fn write_meta(ctx: &Ctx, name: &str, c: &Computed, wall: f64) -> Result<PathBuf> {
    let path = ctx.data_file(&format!("{name}.json"));
    let meta = serde_json::json!({
        "experiment": name,
        "tier": ctx.tier.as_str(),
        "config": c.config,
        "seeds": c.seeds,
        "data_files": c.files.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
        "run": jetsde::report::run_facts(wall),
        "command": std::env::args().collect::<Vec<_>>(),
        "details": c.extra,
    });
    jetsde::report::write_json(&path, &meta)?;
    Ok(path)
}
