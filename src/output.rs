//! Files a run writes, below everything that writes them: CSV tables appended and flushed
//! row group by row group (so a failure later loses nothing already computed), `meta.json`,
//! and the facts about the run (version, commit, threads, CPU clocks). The study-specific
//! tables and figures are [`crate::report`]'s.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// A CSV file that is appended to and flushed row group by row group, written under
/// `NAME.partial` until [`CsvOut::finish`] renames it to `NAME`: a run that is killed or stops
/// with an error leaves the rows it computed, under a name that says the file is not complete.
#[derive(Debug)]
pub struct CsvOut {
    path: PathBuf,
    partial: PathBuf,
    w: BufWriter<File>,
}

impl CsvOut {
    /// Create (truncate) `path.partial` and write the header; a complete `path` left by an
    /// earlier run is removed, so that it cannot pass for this run's.
    pub fn create(path: impl AsRef<Path>, header: &[&str]) -> Result<Self> {
        let path = path.as_ref().to_path_buf();
        let partial = partial_path(&path);
        remove_stale(&path)?;
        let f = File::create(&partial).map_err(|e| Error::io(&partial, e))?;
        let mut c = CsvOut { path, partial, w: BufWriter::new(f) };
        c.row(header.iter().map(|s| s.to_string()))?;
        c.flush()?;
        Ok(c)
    }

    /// Write one row.
    pub fn row(&mut self, cells: impl IntoIterator<Item = String>) -> Result<()> {
        let line = cells.into_iter().collect::<Vec<_>>().join(",");
        writeln!(self.w, "{line}").map_err(|e| Error::io(&self.partial, e))
    }

    /// Flush to disk (the file keeps its `.partial` name).
    pub fn flush(&mut self) -> Result<()> {
        self.w.flush().map_err(|e| Error::io(&self.partial, e))
    }

    /// [`CsvOut::finish`] if `complete`, else flush and keep the `.partial` name (the rows of a
    /// run that stopped with an error).
    pub fn close(mut self, complete: bool) -> Result<()> {
        if complete { self.finish() } else { self.flush() }
    }

    /// The file is complete: flush, sync and rename `NAME.partial` to `NAME`.
    pub fn finish(mut self) -> Result<()> {
        self.flush()?;
        self.w.get_ref().sync_all().map_err(|e| Error::io(&self.partial, e))?;
        std::fs::rename(&self.partial, &self.path).map_err(|e| Error::io(&self.path, e))
    }
}

/// `NAME.partial`, the name of `NAME` while it is being written.
fn partial_path(path: &Path) -> PathBuf {
    let mut name = path.to_path_buf().into_os_string();
    name.push(".partial");
    PathBuf::from(name)
}

/// Remove a complete `path` left by an earlier run, if any, so that it cannot pass for the
/// output of the run now writing (or failing to write) it.
pub fn remove_stale(path: &Path) -> Result<()> {
    match std::fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(Error::io(path, e)),
        _ => Ok(()),
    }
}

/// Format a float for CSV (full precision, `NaN`/`inf` spelled out).
pub fn num(v: f64) -> String {
    if v.is_finite() { format!("{v:e}") } else if v.is_nan() { "NaN".into() } else if v > 0.0 { "inf".into() } else { "-inf".into() }
}

/// Write `value` as pretty JSON to `path`.
pub fn write_json(path: impl AsRef<Path>, value: &serde_json::Value) -> Result<()> {
    let s = serde_json::to_string_pretty(value).expect("JSON values serialise");
    write_atomic(path.as_ref(), (s + "\n").as_bytes())
}

/// Write `bytes` to `path` atomically: into `path.partial`, synced, then renamed, so that
/// `path` is either absent, the old file, or complete — never half written.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = partial_path(path);
    let mut f = File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
    f.write_all(bytes).and_then(|_| f.sync_all()).map_err(|e| Error::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

/// The git commit of the source tree this binary was built from, with `-dirty` if tracked
/// files differ from it; `unknown` outside a git checkout. Read at run time from the
/// crate's source directory (no build script).
pub fn commit() -> String {
    let dir = env!("CARGO_MANIFEST_DIR");
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .arg("-C")
            .arg(dir)
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    match git(&["rev-parse", "--short=12", "HEAD"]) {
        Some(c) => {
            let dirty = git(&["status", "--porcelain", "--untracked-files=no"]).is_some_and(|s| !s.is_empty());
            if dirty { format!("{c}-dirty") } else { c }
        }
        None => "unknown".into(),
    }
}

/// The calling thread's CPU clock (Linux `CLOCK_THREAD_CPUTIME_ID`) as (seconds, nanoseconds).
fn thread_cpu_timespec() -> std::io::Result<(i64, i64)> {
    #[repr(C)]
    struct Timespec {
        sec: i64,
        nsec: i64,
    }
    unsafe extern "C" {
        fn clock_gettime(clock: i32, ts: *mut Timespec) -> i32;
    }
    /// Linux `CLOCK_THREAD_CPUTIME_ID`.
    const THREAD_CPU: i32 = 3;
    let mut t = Timespec { sec: 0, nsec: 0 };
    // SAFETY: `t` is a valid, writable timespec (64-bit Linux layout); the clock id is Linux's
    // thread CPU clock.
    let rc = unsafe { clock_gettime(THREAD_CPU, &mut t) };
    if rc != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok((t.sec, t.nsec))
}

/// CPU time of the calling thread in seconds (Linux `CLOCK_THREAD_CPUTIME_ID`): the time it
/// ran, which being descheduled on a shared machine does not inflate. Differences of two calls
/// on the same thread time the work between them. An error if the clock fails.
pub fn thread_cpu_seconds() -> std::io::Result<f64> {
    thread_cpu_timespec().map(|(s, ns)| s as f64 + 1e-9 * ns as f64)
}

/// [`thread_cpu_seconds`] in nanoseconds.
pub fn thread_cpu_ns() -> std::io::Result<f64> {
    // Whole seconds scaled, not `thread_cpu_seconds() * 1e9`: exact nanoseconds below 2^53.
    thread_cpu_timespec().map(|(s, ns)| s as f64 * 1e9 + ns as f64)
}

/// Facts about the run for `meta.json`.
pub fn run_facts(wall_seconds: f64) -> serde_json::Value {
    serde_json::json!({
        "jetsde_version": env!("CARGO_PKG_VERSION"),
        "commit": commit(),
        "wall_seconds": wall_seconds,
        "threads": rayon::current_num_threads(),
        "available_cores": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
        "os": std::env::consts::OS,
        "arch": std::env::consts::ARCH,
        "profile": if cfg!(debug_assertions) { "debug" } else { "release" },
    })
}

/// Create the output directory `dir` (and its parents) of a command, or say that `--out`
/// cannot be used.
pub fn create_out_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir)
        .map_err(|e| Error::invalid("--out", dir.display(), format!("cannot create the output directory ({e}); give a directory that can be created and written")))
}
