//! Writing study results: CSV tables (written and flushed as each scheme finishes, so a
//! failure later loses nothing already computed), `meta.json`, and the SVG figures.

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::plot::{self, LogLog, RefSlope, Series};
use crate::study::{OrderFit, StrongPoint, Timing, WeakPoint};

/// A CSV file that is appended to and flushed row group by row group.
#[derive(Debug)]
pub struct CsvOut {
    path: PathBuf,
    w: BufWriter<File>,
}

impl CsvOut {
    /// Create (truncate) `path` and write the header.
    pub fn create(path: impl AsRef<Path>, header: &[&str]) -> Result<Self> {
        let path = path.as_ref().to_path_buf();
        let f = File::create(&path).map_err(|e| Error::io(&path, e))?;
        let mut c = CsvOut { path, w: BufWriter::new(f) };
        c.row(header.iter().map(|s| s.to_string()))?;
        c.flush()?;
        Ok(c)
    }

    /// Reopen `path` for appending (header already written).
    pub fn append(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref().to_path_buf();
        let f = OpenOptions::new().append(true).open(&path).map_err(|e| Error::io(&path, e))?;
        Ok(CsvOut { path, w: BufWriter::new(f) })
    }

    /// Write one row.
    pub fn row(&mut self, cells: impl IntoIterator<Item = String>) -> Result<()> {
        let line = cells.into_iter().collect::<Vec<_>>().join(",");
        writeln!(self.w, "{line}").map_err(|e| Error::io(&self.path, e))
    }

    /// Flush to disk.
    pub fn flush(&mut self) -> Result<()> {
        self.w.flush().map_err(|e| Error::io(&self.path, e))
    }
}

/// Format a float for CSV (full precision, `NaN`/`inf` spelled out).
pub fn num(v: f64) -> String {
    if v.is_finite() { format!("{v:e}") } else if v.is_nan() { "NaN".into() } else if v > 0.0 { "inf".into() } else { "-inf".into() }
}

fn opt(v: Option<f64>) -> String {
    v.map(num).unwrap_or_default()
}

/// Header of `convergence.csv` for strong studies.
pub const STRONG_HEADER: &[&str] = &[
    "scheme", "h", "error", "ci_low", "ci_high", "paths", "steps", "se", "rms", "diverged", "drift_evals",
];

/// The cells of one strong point, in [`STRONG_HEADER`] order.
pub fn strong_cells(p: &StrongPoint) -> Vec<String> {
    vec![
        p.scheme.clone(),
        num(p.h),
        num(p.error),
        num(p.ci_low),
        num(p.ci_high),
        p.paths.to_string(),
        p.steps.to_string(),
        num(p.se),
        num(p.rms),
        p.diverged.to_string(),
        p.drift_evals.to_string(),
    ]
}

/// Strong points as CSV rows.
pub fn strong_rows(out: &mut CsvOut, pts: &[StrongPoint]) -> Result<()> {
    for p in pts {
        out.row(strong_cells(p))?;
    }
    out.flush()
}

/// Header of `convergence.csv` for weak studies.
pub const WEAK_HEADER: &[&str] = &[
    "scheme", "h", "error", "ci_low", "ci_high", "paths", "steps", "target", "bias", "se", "estimate", "exact", "resolved",
];

/// Weak points as CSV rows.
pub fn weak_rows(out: &mut CsvOut, pts: &[WeakPoint]) -> Result<()> {
    for p in pts {
        out.row([
            p.scheme.clone(),
            num(p.h),
            num(p.error),
            num(p.ci_low),
            num(p.ci_high),
            p.paths.to_string(),
            p.steps.to_string(),
            p.target.clone(),
            num(p.bias),
            num(p.se),
            num(p.estimate),
            num(p.exact),
            p.resolved.to_string(),
        ])?;
    }
    out.flush()
}

/// Header of `weak_differences.csv`.
pub const DIFF_HEADER: &[&str] = &["scheme", "target", "h", "h_fine", "diff", "se", "resolved"];

/// Coupled weak differences as CSV rows.
pub fn diff_rows(out: &mut CsvOut, pts: &[crate::study::WeakDiffPoint]) -> Result<()> {
    for p in pts {
        out.row([
            p.scheme.clone(),
            p.target.clone(),
            num(p.h),
            num(p.h_fine),
            num(p.diff),
            num(p.se),
            p.resolved.to_string(),
        ])?;
    }
    out.flush()
}

/// Header of `orders.csv`.
pub const ORDERS_HEADER: &[&str] = &[
    "scheme", "order", "ci_low", "ci_high", "target", "se", "constant", "boot_low", "boot_high", "expected", "levels",
];

/// Fits as CSV rows.
pub fn order_rows(out: &mut CsvOut, fits: &[OrderFit]) -> Result<()> {
    for f in fits {
        out.row([
            f.scheme.clone(),
            num(f.order),
            num(f.ci_low),
            num(f.ci_high),
            f.target.clone(),
            num(f.se),
            num(f.constant),
            opt(f.boot_low),
            opt(f.boot_high),
            opt(f.expected),
            f.h_used.len().to_string(),
        ])?;
    }
    out.flush()
}

/// Header of `work_precision.csv`.
pub const WP_HEADER: &[&str] = &[
    "scheme", "h", "error", "ci_low", "ci_high", "seconds_median", "seconds_iqr", "drift_evals", "steps", "paths", "repeats",
];

/// Work–precision rows: each timing joined with the strong point of the same (scheme, h).
pub fn wp_rows(out: &mut CsvOut, pts: &[StrongPoint], timings: &[Timing], timing_paths: usize) -> Result<()> {
    for t in timings {
        let Some(p) = pts.iter().find(|p| p.scheme == t.scheme && p.steps == t.steps) else { continue };
        out.row([
            t.scheme.clone(),
            num(t.h),
            num(p.error),
            num(p.ci_low),
            num(p.ci_high),
            num(t.seconds_median),
            num(t.seconds_iqr),
            t.drift_evals.to_string(),
            t.steps.to_string(),
            timing_paths.to_string(),
            t.repeats.to_string(),
        ])?;
    }
    out.flush()
}

/// Write `value` as pretty JSON to `path`.
pub fn write_json(path: impl AsRef<Path>, value: &serde_json::Value) -> Result<()> {
    let path = path.as_ref();
    let s = serde_json::to_string_pretty(value).expect("JSON values serialise");
    std::fs::write(path, s + "\n").map_err(|e| Error::io(path, e))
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

fn slope_lines(fits: &[OrderFit], series_pts: &[(String, Vec<(f64, f64, f64, f64)>)]) -> Vec<RefSlope> {
    // One dashed line per distinct expected order, anchored at the finest point of the first
    // series that expects it.
    let mut out: Vec<RefSlope> = Vec::new();
    for f in fits {
        let Some(p) = f.expected else { continue };
        if out.iter().any(|r| (r.order - p).abs() < 1e-9) {
            continue;
        }
        if let Some((_, pts)) = series_pts.iter().find(|(l, _)| l.starts_with(&f.scheme)) {
            if let Some(a) = pts.iter().filter(|q| q.1.is_finite() && q.1 > 0.0).min_by(|a, b| a.0.total_cmp(&b.0)) {
                out.push(RefSlope { order: p, anchor: (a.0, a.1 * 0.5) });
            }
        }
    }
    out
}

/// Convergence figure of a strong study.
pub fn plot_strong(path: &Path, title: &str, pts: &[StrongPoint], fits: &[OrderFit]) -> Result<()> {
    let mut series: Vec<(String, Vec<(f64, f64, f64, f64)>)> = Vec::new();
    for f in fits {
        let p: Vec<_> = pts
            .iter()
            .filter(|p| p.scheme == f.scheme)
            .map(|p| (p.h, p.error, p.ci_low, p.ci_high))
            .collect();
        series.push((format!("{} (p = {:.2} ± {:.2})", f.scheme, f.order, 0.5 * (f.ci_high - f.ci_low)), p));
    }
    let slopes = slope_lines(fits, &series);
    plot::loglog(
        path,
        &LogLog {
            title: title.to_string(),
            x_label: "step size h".into(),
            y_label: "strong error E|X_h(T) - X(T)|".into(),
            series: series.into_iter().map(|(label, points)| Series { label, points }).collect(),
            slopes,
        },
    )
}

/// Convergence figure of a weak study (one curve per scheme and target).
pub fn plot_weak(path: &Path, title: &str, pts: &[WeakPoint], fits: &[OrderFit]) -> Result<()> {
    let mut series = Vec::new();
    for f in fits {
        let p: Vec<_> = pts
            .iter()
            .filter(|p| p.scheme == f.scheme && p.target == f.target)
            .map(|p| (p.h, p.error, p.ci_low, p.ci_high))
            .collect();
        if p.is_empty() {
            continue; // coupled-difference fits have no bias points of their own
        }
        series.push((format!("{} {} (p = {:.2})", f.scheme, f.target, f.order), p));
    }
    let slopes = slope_lines(fits, &series);
    plot::loglog(
        path,
        &LogLog {
            title: title.to_string(),
            x_label: "step size h".into(),
            y_label: "weak error |E f(X_h) - E f(X)| (bars: 95% MC)".into(),
            series: series.into_iter().map(|(label, points)| Series { label, points }).collect(),
            slopes,
        },
    )
}

/// Work–precision figure: error against seconds per path.
pub fn plot_wp(path: &Path, title: &str, pts: &[StrongPoint], timings: &[Timing]) -> Result<()> {
    let mut names: Vec<&str> = timings.iter().map(|t| t.scheme.as_str()).collect();
    names.dedup();
    let series = names
        .iter()
        .map(|n| Series {
            label: n.to_string(),
            points: timings
                .iter()
                .filter(|t| t.scheme == *n)
                .filter_map(|t| {
                    pts.iter()
                        .find(|p| p.scheme == t.scheme && p.steps == t.steps)
                        .map(|p| (t.seconds_median, p.error, p.ci_low, p.ci_high))
                })
                .collect(),
        })
        .collect();
    plot::loglog(
        path,
        &LogLog {
            title: title.to_string(),
            x_label: "run time per path (s, median)".into(),
            y_label: "strong error".into(),
            series,
            slopes: Vec::new(),
        },
    )
}
