//! Time-step selection and work–precision on a jet scene (issue 5, methods.md §3.1, §3.4,
//! §5.5): the strong error of the **first-hit observables** `t_first` and `λ(t_first)`
//! against a fine reference on the same exact Brownian path.
//!
//! # Error
//! Path `p` is trajectory `p` of `seed` on a [`JetPath::Tree`] with one lattice cell for every
//! run, so a fixed step, the reference and an adaptive run of `p` see **one Brownian path**
//! (and one nozzle phase). For an observable `q` the per-path error is **relative**,
//! `e_p = |q_h(p) − q_ref(p)| / |q_ref(p)|` (dimensionless; `t_first` in s and `λ` in m have
//! no common absolute scale, and both are far from zero: ≈ 10 ms and ≈ 2 m in case II), and
//! the mean absolute error is reported beside it in the observable's unit. Over `M` paths the
//! error is `ē = mean e_p` with the Student t interval `ē ± t_{0.975, M−1} s/√M`: the paths are
//! independent, and with the few paths a jet allows the t quantile (2.2 at `M = 12`) rather
//! than 1.96; the per-path errors are skewed, so the interval is approximate, and every path's
//! values are in `dt_paths.csv` for a bootstrap.
//!
//! # Reference
//! The reference is a fixed step `h_ref` of a stated scheme (by default the scheme under test,
//! at [`JetRuns::reference_dt`], by default the finest ladder step / 4). Its own error is
//! estimated on the first [`JetRuns::reference_check_paths`] paths by the
//! reference-of-reference difference `|q(h_ref) − q(h_ref/2)|/|q(h_ref/2)|`, which must be
//! below a tenth of the tolerance (a note otherwise).
//!
//! **Event conventions.** Fixed steps release a bead at the step end that crosses `2 l_step`
//! and locate collector contacts inside the step; adaptive steps locate both and cut the step
//! there ([`crate::jet::run::JetAdaptive`]). Releasing at step ends is an `O(h)` error of the fixed
//! step against the model, so it is part of the fixed runs' (and the reference's) error; an
//! adaptive run measured against a fixed reference carries the reference's share of it
//! (≈ 30·h_ref s in case II's `t_first`, from ~3 µs at 1e-7 s), which the reference check
//! bounds.
//!
//! # Selection ([`select`])
//! 1. Reference (and its check) on every path, and every ladder step `h` on every path.
//! 2. A step *meets* the tolerance when, for every controlled observable, the upper end of the
//!    95 % interval is at most its tolerance and no path failed (divergence, no hit by
//!    `max_time`); the recommended step is the coarsest one from which every finer ladder step
//!    meets it (so a lucky coarse step is not picked).
//! 3. The adaptive tolerance (of [`JetDtConfig::adaptive_scheme`]) on the same paths: from
//!    `tol_start` up or down by `√10` until the criterion flips, then `tol_bisections`
//!    bisections in `log tol`; the largest tolerance found that meets it is reported.
//! 4. Verification (`verify > 0`): on `verify` **independent** paths (seed `verify_seed`) the
//!    reference, the recommended step and the chosen tolerance are run again and their errors
//!    and intervals reported, so the recommendation is tested on paths it was not chosen on.
//!    It passes when the independent mean error is within the tolerance: the selection's
//!    interval puts the true error below the tolerance with 97.5 % confidence, so an unbiased
//!    independent estimate exceeds it only by chance; whether the independent interval's upper
//!    end is within it too is reported beside (with few paths it is a much stricter test).
//!
//! Costs are measured per path: drift evaluations (rejected steps and the initial-step rule
//! included) and the CPU time of the worker thread that ran the path (approximate: the
//! Coulomb sum can hand part of a long jet's work to the other rayon worker).
//!
//! The scene's `[outputs]` are dropped: first-hit runs never open the late window, and
//! adaptive runs refuse late observables and snapshots.

use std::path::Path;
use std::sync::Mutex;

use rayon::prelude::*;
use statrs::distribution::{ContinuousCDF, StudentsT};

use crate::jet::run::{self, JetAdaptive, JetPath, RunConfig, Stop};
use crate::scheme::SchemeName;
use crate::jet::scene::Scene;
use crate::error::{Error, Result};
use crate::output::{self, CsvOut, num};
use crate::study::Progress;

mod work_precision;
pub use work_precision::{JetWp, JetWpConfig, work_precision};

/// Serialise a scheme by its full spelling ([`SchemeName`]'s `Display`).
fn ser_scheme<S: serde::Serializer>(s: &SchemeName, ser: S) -> std::result::Result<S::Ok, S::Error> {
    ser.collect_str(s)
}

fn ser_scheme_opt<S: serde::Serializer>(s: &Option<SchemeName>, ser: S) -> std::result::Result<S::Ok, S::Error> {
    match s {
        Some(s) => ser.collect_str(s),
        None => ser.serialize_none(),
    }
}

fn ser_schemes<S: serde::Serializer>(s: &[SchemeName], ser: S) -> std::result::Result<S::Ok, S::Error> {
    ser.collect_seq(s.iter().map(|s| s.to_string()))
}

/// A first-hit observable whose error is controlled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum JetObservable {
    /// The leading bead's contact time `t_first` (s).
    TFirst,
    /// The jet length `λ(t_first)` (m).
    Lambda,
}

impl JetObservable {
    /// Both, in command-line order.
    pub const ALL: [JetObservable; 2] = [JetObservable::TFirst, JetObservable::Lambda];

    /// Command-line and CSV spelling.
    pub fn name(self) -> &'static str {
        match self {
            JetObservable::TFirst => "t_first",
            JetObservable::Lambda => "lambda",
        }
    }

    /// Unit of the observable (and of its absolute error).
    pub fn unit(self) -> &'static str {
        match self {
            JetObservable::TFirst => "s",
            JetObservable::Lambda => "m",
        }
    }

    fn get(self, s: &Sample) -> f64 {
        match self {
            JetObservable::TFirst => s.t_first,
            JetObservable::Lambda => s.lambda,
        }
    }

    fn parse(s: &str) -> Result<Self> {
        match s.trim() {
            "t_first" => Ok(JetObservable::TFirst),
            "lambda" => Ok(JetObservable::Lambda),
            other => Err(Error::Unknown { what: "jet observable (--observable)", name: other.to_string(), valid: "t_first, lambda (comma-separated; default both)".into() }),
        }
    }
}

/// The controlled observables and their relative tolerances, from `--observable` and
/// `--tol`: `--tol E` gives every observable the tolerance `E`; `--tol t_first=E1,lambda=E2`
/// one each (then `--observable` defaults to the named ones). Errors name the flag and value.
pub fn parse_targets(observable: Option<&str>, tol: &str) -> Result<Vec<(JetObservable, f64)>> {
    let check = |name: &str, v: &str| -> Result<f64> {
        let e: f64 = v.trim().parse().map_err(|_| Error::invalid("--tol", format!("{name}{v}"), "must be a number (a relative error, e.g. 1e-3) or observable=value pairs, e.g. t_first=5e-4,lambda=2e-3"))?;
        if !(e > 0.0 && e.is_finite()) {
            return Err(Error::invalid("--tol", format!("{name}{v}"), "must be a positive finite relative error, e.g. 1e-3"));
        }
        Ok(e)
    };
    let listed: Option<Vec<JetObservable>> = observable
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.split(',').map(JetObservable::parse).collect::<Result<Vec<_>>>())
        .transpose()?;
    let mut out: Vec<(JetObservable, f64)> = Vec::new();
    if tol.contains('=') {
        for part in tol.split(',') {
            let (k, v) = part.split_once('=').ok_or_else(|| Error::invalid("--tol", part, "mix of pairs and a bare number; write every entry as observable=value"))?;
            let o = JetObservable::parse(k)?;
            if out.iter().any(|(p, _)| *p == o) {
                return Err(Error::invalid("--tol", part, "observable named twice"));
            }
            out.push((o, check(&format!("{}=", k.trim()), v)?));
        }
        if let Some(l) = &listed {
            if let Some(o) = l.iter().find(|o| !out.iter().any(|(p, _)| p == *o)) {
                return Err(Error::invalid("--tol", tol, format!("gives no tolerance for the --observable `{}`", o.name())));
            }
            out.retain(|(p, _)| l.contains(p));
        }
    } else {
        let e = check("", tol)?;
        for o in listed.unwrap_or_else(|| JetObservable::ALL.to_vec()) {
            if !out.iter().any(|(p, _)| *p == o) {
                out.push((o, e));
            }
        }
    }
    Ok(out)
}

/// How a run steps.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Stepping {
    /// Fixed step (s).
    Fixed(f64),
    /// Adaptive at this dimensionless tolerance ([`JetAdaptive::tol`]).
    Adaptive(f64),
}

/// One run to the first hit.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct Sample {
    /// Leading bead's contact time (s).
    pub t_first: f64,
    /// Jet length at the contact (m).
    pub lambda: f64,
    /// Drift evaluations.
    pub drift_evals: u64,
    /// Steps (accepted ones for adaptive runs).
    pub steps: u64,
    /// Rejected steps (adaptive).
    pub rejected: u64,
    /// CPU seconds of the worker thread.
    pub cpu_seconds: f64,
}

/// One observable's error over the paths of a level or probe.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct ErrorStat {
    /// Observable.
    pub observable: JetObservable,
    /// Mean relative error `ē`.
    pub error: f64,
    /// Its standard error `s/√M`.
    pub se: f64,
    /// Lower end of the 95 % t interval.
    pub ci_low: f64,
    /// Upper end.
    pub ci_high: f64,
    /// Mean absolute error in the observable's unit.
    pub abs_error: f64,
    /// The tolerance.
    pub tol: f64,
    /// `ci_high ≤ tol`.
    pub meets: bool,
}

/// The errors and costs of one (scheme, stepping) on one set of paths.
#[derive(Debug, Clone, serde::Serialize)]
pub struct JetPoint {
    /// Scheme (full spelling).
    pub scheme: String,
    /// Stepping.
    pub stepping: Stepping,
    /// Which path set: 1 = selection, 2 = verification (independent paths).
    pub stage: u32,
    /// Paths run.
    pub paths: usize,
    /// Paths that failed (diverged, no hit by `max_time`, step budget); the point then fails.
    pub failed: usize,
    /// Errors, one per controlled observable (∞ when a path failed).
    pub stats: Vec<ErrorStat>,
    /// Every observable meets its tolerance and no path failed.
    pub meets: bool,
    /// Mean drift evaluations per path.
    pub drift_evals: f64,
    /// Mean steps per path (accepted steps for adaptive runs).
    pub steps: f64,
    /// Mean rejected steps per path.
    pub rejected: f64,
    /// Mean step `t_first/steps` over the paths (s).
    pub h_mean: f64,
    /// Median CPU seconds per path.
    pub seconds_median: f64,
    /// Interquartile range of the CPU seconds per path.
    pub seconds_iqr: f64,
}

impl JetPoint {
    /// The stat of `o`.
    pub fn stat(&self, o: JetObservable) -> Option<&ErrorStat> {
        self.stats.iter().find(|s| s.observable == o)
    }
}

/// Settings shared by [`select`] and [`work_precision`].
#[derive(Debug, Clone, serde::Serialize)]
pub struct JetRuns {
    /// Controlled observables with their relative tolerances (for work–precision only the
    /// observables matter).
    pub targets: Vec<(JetObservable, f64)>,
    /// Paths.
    pub paths: usize,
    /// Seed.
    pub seed: u64,
    /// Reference scheme.
    #[serde(serialize_with = "ser_scheme")]
    pub reference: SchemeName,
    /// Reference step (s).
    pub reference_dt: f64,
    /// Paths on which the reference is run at `reference_dt/2` too.
    pub reference_check_paths: usize,
    /// Tree cell (s).
    pub cell: f64,
    /// A run that has not hit by this time fails (s).
    pub max_time: f64,
    /// Adaptive settings other than the tolerance (estimator, PI, atol overrides).
    pub adaptive: JetAdaptive,
    /// Weak instead of strong error: `|(1/M) Σ_i d_i|` with the signed relative differences
    /// `d_i = (q_h − q_ref)/|q_ref|` on the same paths (the bias of the mean; coupling the two
    /// runs on one path cancels most of the Monte-Carlo noise of each mean), against the
    /// strong `(1/M) Σ_i |d_i|`. Its 95 % interval is `|d̄| ± t s_d/√M`, the lower end clipped
    /// at 0.
    pub weak: bool,
}

/// The reference and its check on one path set.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ReferenceInfo {
    /// Description.
    pub description: String,
    /// Per observable: mean relative `|q(h_ref) − q(h_ref/2)|/|q(h_ref/2)|` over the check paths.
    pub check: Vec<(JetObservable, f64)>,
    /// Check paths that ran.
    pub check_paths: usize,
    /// Every check value is below a tenth of its tolerance.
    pub check_passed: bool,
}

/// The tree cell for a set of fixed steps: the coarsest dyadic fraction of the smallest on
/// which every step lands ([`JetPath::tree_for`]), halved until it is at most 1e-9 s — the
/// adaptive runs forget the sub-lattice points revealed beyond a bead-set change (inside one
/// cell), so a fine cell keeps that perturbation small.
pub fn default_cell(dts: &[f64]) -> Result<f64> {
    let JetPath::Tree { mut cell } = JetPath::tree_for(dts)? else { unreachable!("tree_for returns a tree") };
    while cell > 1e-9 * (1.0 + 1e-9) {
        cell *= 0.5;
    }
    Ok(cell)
}

/// The scene as the studies run it: `[outputs]` dropped; an error if it has no collector.
pub fn prepare_scene(scene: &Scene, file: &str) -> Result<Scene> {
    if !scene.spec.events.collector {
        return Err(Error::invalid(
            "--scene",
            file,
            "has no collector ([events] collector = false): the first-hit observables t_first and lambda need one; valid: a scene with the collector on",
        ));
    }
    let mut s = scene.clone();
    s.spec.outputs = None;
    Ok(s)
}

/// CPU time of the calling thread in seconds; NaN if the clock fails (only the timing
/// columns then lack a value).
fn thread_cpu() -> f64 {
    output::thread_cpu_seconds().unwrap_or(f64::NAN)
}

/// One job: a (scheme, stepping) on trajectory `path` of `seed`.
#[derive(Debug, Clone, Copy)]
struct Job {
    scheme: SchemeName,
    stepping: Stepping,
    seed: u64,
    path: u64,
}

/// Runs jobs on one scene and writes each as it ends to `dt_paths.csv`.
struct Runner<'a> {
    scene: &'a Scene,
    runs: &'a JetRuns,
    csv: Mutex<CsvOut>,
    notes: Mutex<Vec<String>>,
}

/// Header of `dt_paths.csv` (and `work_precision_paths.csv`): every run of every path.
pub const PATHS_HEADER: &[&str] = &["seed", "trajectory", "scheme", "stepping", "h", "tol", "status", "t_first", "lambda", "drift_evals", "steps", "rejected", "cpu_seconds"];

impl<'a> Runner<'a> {
    fn new(scene: &'a Scene, runs: &'a JetRuns, csv_path: &Path) -> Result<Self> {
        Ok(Runner { scene, runs, csv: Mutex::new(CsvOut::create(csv_path, PATHS_HEADER)?), notes: Mutex::new(Vec::new()) })
    }

    fn config(&self, j: &Job) -> RunConfig {
        let (dt, adaptive) = match j.stepping {
            Stepping::Fixed(h) => (h, None),
            Stepping::Adaptive(tol) => (self.runs.reference_dt, Some(JetAdaptive { tol, ..self.runs.adaptive })),
        };
        RunConfig {
            scheme: j.scheme,
            dt,
            stop: Stop::FirstHit { max_time: self.runs.max_time },
            seed: j.seed,
            trajectory: j.path,
            print_every: self.runs.max_time,
            path: JetPath::Tree { cell: self.runs.cell },
            adaptive,
            ..RunConfig::default()
        }
    }

    /// One run; a path that fails (divergence, no hit, step budget) is `None` and noted.
    fn one(&self, j: &Job) -> Result<Option<Sample>> {
        let c = self.config(j);
        let t0 = thread_cpu();
        let r = run::run(self.scene, &c, None, &|_| {});
        let secs = thread_cpu() - t0;
        let (h, tol) = match j.stepping {
            Stepping::Fixed(h) => (h, f64::NAN),
            Stepping::Adaptive(t) => (f64::NAN, t),
        };
        let kind = if matches!(j.stepping, Stepping::Fixed(_)) { "fixed" } else { "adaptive" };
        let sample = match r {
            Ok(r) => r.first_hit.map(|f| Sample {
                t_first: f.t_first,
                lambda: f.lambda,
                drift_evals: r.drift_evals,
                steps: r.adaptive.map_or(r.steps, |a| a.accepted),
                rejected: r.adaptive.map_or(0, |a| a.rejected),
                cpu_seconds: secs,
            }),
            Err(e) => {
                let mut n = self.notes.lock().unwrap_or_else(|p| p.into_inner());
                if n.len() < 20 {
                    n.push(format!("{} {kind} h={} tol={} seed {} trajectory {} failed: {e}", j.scheme, num(h), num(tol), j.seed, j.path));
                }
                None
            }
        };
        let mut w = self.csv.lock().unwrap_or_else(|p| p.into_inner());
        let s = sample.unwrap_or_default();
        let nan = |v: f64| if sample.is_some() { num(v) } else { "NaN".into() };
        w.row([
            j.seed.to_string(),
            j.path.to_string(),
            j.scheme.to_string(),
            kind.to_string(),
            num(h),
            num(tol),
            if sample.is_some() { "ok".into() } else { "failed".into() },
            nan(s.t_first),
            nan(s.lambda),
            s.drift_evals.to_string(),
            s.steps.to_string(),
            s.rejected.to_string(),
            num(secs),
        ])?;
        w.flush()?;
        Ok(sample)
    }

    /// The study ended: its per-path table is complete (renamed from `.partial`).
    pub(super) fn finish(self) -> Result<()> {
        self.csv.into_inner().unwrap_or_else(|p| p.into_inner()).finish()
    }

    /// Every job, in parallel over jobs (rayon); results in job order.
    fn batch(&self, jobs: &[Job], progress: &Progress) -> Result<Vec<Option<Sample>>> {
        let out: Vec<Result<Option<Sample>>> = jobs
            .par_iter()
            .map(|j| {
                let r = self.one(j);
                progress.inc(1);
                r
            })
            .collect();
        out.into_iter().collect()
    }

    fn take_notes(&self) -> Vec<String> {
        std::mem::take(&mut *self.notes.lock().unwrap_or_else(|p| p.into_inner()))
    }
}

/// `t_{0.975, m−1}` (1.96 for large `m`).
fn t975(m: usize) -> f64 {
    if m < 2 {
        return f64::INFINITY;
    }
    StudentsT::new(0.0, 1.0, (m - 1) as f64).map(|d| d.inverse_cdf(0.975)).unwrap_or(1.96)
}

fn median_iqr(v: &[f64]) -> (f64, f64) {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if s.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    s.sort_by(|a, b| a.total_cmp(b));
    let p = |q: f64| crate::study::fit::percentile(&s, q);
    (p(0.5), p(0.75) - p(0.25))
}

/// The point of `samples` (one per path) against the references `refs`.
fn point(runs: &JetRuns, scheme: &SchemeName, stepping: Stepping, stage: u32, samples: &[Option<Sample>], refs: &[Option<Sample>]) -> JetPoint {
    let m = samples.len();
    let ok: Vec<(&Sample, &Sample)> = samples.iter().zip(refs).filter_map(|(s, r)| Some((s.as_ref()?, r.as_ref()?))).collect();
    let failed = m - ok.len();
    let tq = t975(ok.len());
    let stats: Vec<ErrorStat> = runs
        .targets
        .iter()
        .map(|&(o, tol)| {
            // Strong: the mean of |d_i|; weak: |mean of d_i| (see `JetRuns::weak`).
            let fold = |d: f64| if runs.weak { d } else { d.abs() };
            let rel: Vec<f64> = ok.iter().map(|(s, r)| fold((o.get(s) - o.get(r)) / o.get(r).abs())).collect();
            let abs = (ok.iter().map(|(s, r)| fold(o.get(s) - o.get(r))).sum::<f64>() / ok.len().max(1) as f64).abs();
            let (e, se) = if failed == 0 && rel.len() >= 2 { crate::study::mean_se(&rel) } else { (f64::INFINITY, f64::NAN) };
            let e = e.abs();
            let hi = if failed == 0 { e + tq * se } else { f64::INFINITY };
            let lo = if runs.weak { (e - tq * se).max(0.0) } else { e - tq * se };
            ErrorStat { observable: o, error: e, se, ci_low: lo, ci_high: hi, abs_error: abs, tol, meets: hi <= tol }
        })
        .collect();
    let n = ok.len().max(1) as f64;
    let all: Vec<&Sample> = samples.iter().flatten().collect();
    let na = all.len().max(1) as f64;
    let secs: Vec<f64> = all.iter().map(|s| s.cpu_seconds).collect();
    let (med, iqr) = median_iqr(&secs);
    JetPoint {
        scheme: scheme.to_string(),
        stepping,
        stage,
        paths: m,
        failed,
        meets: failed == 0 && stats.iter().all(|s| s.meets),
        stats,
        drift_evals: all.iter().map(|s| s.drift_evals as f64).sum::<f64>() / na,
        steps: all.iter().map(|s| s.steps as f64).sum::<f64>() / na,
        rejected: all.iter().map(|s| s.rejected as f64).sum::<f64>() / na,
        h_mean: ok.iter().map(|(s, _)| s.t_first / s.steps.max(1) as f64).sum::<f64>() / n,
        seconds_median: med,
        seconds_iqr: iqr,
    }
}

/// The reference runs (and their check) of `paths` paths of `seed`: the jobs, then the info.
fn reference_jobs(runs: &JetRuns, seed: u64, paths: usize) -> Vec<Job> {
    let mut jobs: Vec<Job> = (0..paths as u64).map(|p| Job { scheme: runs.reference, stepping: Stepping::Fixed(runs.reference_dt), seed, path: p }).collect();
    for p in 0..runs.reference_check_paths.min(paths) as u64 {
        jobs.push(Job { scheme: runs.reference, stepping: Stepping::Fixed(0.5 * runs.reference_dt), seed, path: p });
    }
    jobs
}

fn reference_info(runs: &JetRuns, refs: &[Option<Sample>], checks: &[Option<Sample>]) -> ReferenceInfo {
    let pairs: Vec<(&Sample, &Sample)> = refs.iter().zip(checks).filter_map(|(r, c)| Some((r.as_ref()?, c.as_ref()?))).collect();
    let check: Vec<(JetObservable, f64)> = runs
        .targets
        .iter()
        .map(|&(o, _)| {
            let v = pairs.iter().map(|(r, c)| (o.get(r) - o.get(c)).abs() / o.get(c).abs()).sum::<f64>() / pairs.len().max(1) as f64;
            (o, if pairs.is_empty() { f64::NAN } else { v })
        })
        .collect();
    let passed = !pairs.is_empty() && check.iter().zip(&runs.targets).all(|((_, v), (_, tol))| *v < tol / 10.0);
    ReferenceInfo {
        description: format!("{} at fixed h_ref = {:e} s on the same tree path (cell {:e} s), checked against h_ref/2 on {} paths", runs.reference, runs.reference_dt, runs.cell, pairs.len()),
        check,
        check_paths: pairs.len(),
        check_passed: passed,
    }
}

fn validate(runs: &JetRuns) -> Result<()> {
    if runs.targets.is_empty() {
        return Err(Error::invalid("--observable", "", "name at least one of t_first, lambda"));
    }
    if runs.paths < 2 {
        return Err(Error::invalid("--paths", runs.paths, "need at least 2 paths for an interval"));
    }
    if !(runs.reference_dt > 0.0 && runs.reference_dt.is_finite()) {
        return Err(Error::invalid("--reference-dt", runs.reference_dt, "must be a positive time step in seconds"));
    }
    if !(runs.max_time > 0.0 && runs.max_time.is_finite()) {
        return Err(Error::invalid("--max-time", runs.max_time, "must be a positive time in seconds"));
    }
    JetPath::parse("tree", runs.cell)?;
    Ok(())
}

fn check_dts(dts: &[f64]) -> Result<Vec<f64>> {
    if dts.is_empty() {
        return Err(Error::invalid("--dts", "", "give at least one fixed step in seconds, e.g. 8e-7,4e-7,2e-7,1e-7"));
    }
    if let Some(d) = dts.iter().find(|d| !(**d > 0.0 && d.is_finite())) {
        return Err(Error::invalid("--dts", d, "steps must be positive times in seconds"));
    }
    let mut v = dts.to_vec();
    v.sort_by(|a, b| b.total_cmp(a));
    v.dedup();
    Ok(v)
}

// ---------------------------------------------------------------------------------------------
// Step selection
// ---------------------------------------------------------------------------------------------

/// Configuration of [`select`].
#[derive(Debug, Clone, serde::Serialize)]
pub struct JetDtConfig {
    /// Runs (targets, paths, reference, tree, adaptive settings).
    pub runs: JetRuns,
    /// Fixed-step scheme.
    #[serde(serialize_with = "ser_scheme")]
    pub scheme: SchemeName,
    /// Ladder of fixed steps (s), any order.
    pub dts: Vec<f64>,
    /// Scheme of the adaptive search (`None`: no search).
    #[serde(serialize_with = "ser_scheme_opt")]
    pub adaptive_scheme: Option<SchemeName>,
    /// First tolerance probed.
    pub tol_start: f64,
    /// Bisections of `log tol` after the bracket.
    pub tol_bisections: usize,
    /// Independent verification paths (0: none).
    pub verify: usize,
    /// Seed of the verification paths.
    pub verify_seed: u64,
}

/// Result of [`select`].
#[derive(Debug, Clone, serde::Serialize)]
pub struct JetDtResult {
    /// Configuration.
    pub config: JetDtConfig,
    /// Reference of the selection paths.
    pub reference: ReferenceInfo,
    /// Ladder points, coarsest first (stage 1).
    pub levels: Vec<JetPoint>,
    /// Index in `levels` of the recommended step (`None`: no ladder step meets the tolerance).
    pub recommended: Option<usize>,
    /// Adaptive probes in probing order (stage 1).
    pub probes: Vec<JetPoint>,
    /// Index in `probes` of the chosen tolerance.
    pub chosen: Option<usize>,
    /// Verification: the reference check, the recommended step and the chosen tolerance on
    /// independent paths (stage 2).
    pub verify_reference: Option<ReferenceInfo>,
    /// Verification points (fixed first, then adaptive).
    pub verify: Vec<JetPoint>,
    /// Notes (failed paths, failed reference check, …).
    pub notes: Vec<String>,
}

impl JetDtResult {
    /// The recommended step's point.
    pub fn recommended_point(&self) -> Option<&JetPoint> {
        self.recommended.map(|i| &self.levels[i])
    }

    /// The chosen tolerance's point.
    pub fn chosen_point(&self) -> Option<&JetPoint> {
        self.chosen.map(|i| &self.probes[i])
    }
}

/// Time-step selection on a jet scene (see the module docs). `out` receives `dt_paths.csv`,
/// written run by run.
pub fn select(scene: &Scene, cfg: &JetDtConfig, out: &Path, progress: &Progress) -> Result<JetDtResult> {
    validate(&cfg.runs)?;
    let dts = check_dts(&cfg.dts)?;
    if let Some(s) = &cfg.adaptive_scheme {
        JetAdaptive { tol: cfg.tol_start, ..cfg.runs.adaptive }.validate()?;
        cfg.runs.adaptive.resolve(*s)?;
    }
    if !(cfg.tol_start > 0.0 && cfg.tol_start.is_finite()) {
        return Err(Error::invalid("--tol-start", cfg.tol_start, "must be a positive finite adaptive tolerance, e.g. 1e-3"));
    }
    let runs = &cfg.runs;
    let runner = Runner::new(scene, runs, &out.join("dt_paths.csv"))?;
    let m = runs.paths;
    let seed = runs.seed;

    // 1. Reference, its check and the ladder, in one batch.
    let mut jobs = reference_jobs(runs, seed, m);
    let nref = jobs.len();
    for &h in &dts {
        jobs.extend((0..m as u64).map(|p| Job { scheme: cfg.scheme, stepping: Stepping::Fixed(h), seed, path: p }));
    }
    progress.phase(jobs.len() as u64, format!("dt ladder ({} runs)", jobs.len()));
    let res = runner.batch(&jobs, progress)?;
    let refs = &res[..m];
    if refs.iter().all(|r| r.is_none()) {
        let notes = runner.take_notes();
        return Err(Error::invalid("reference", runs.reference.to_string(), format!("no reference run reached the collector: {}", notes.first().cloned().unwrap_or_default())));
    }
    let reference = reference_info(runs, refs, &res[m..nref]);
    let mut levels = Vec::new();
    for (k, &h) in dts.iter().enumerate() {
        let s = &res[nref + k * m..nref + (k + 1) * m];
        levels.push(point(runs, &cfg.scheme, Stepping::Fixed(h), 1, s, refs));
    }
    let recommended = crate::study::dt::first_safe(&levels, |l| l.meets);

    // 2. Adaptive tolerance on the same paths.
    let mut probes: Vec<JetPoint> = Vec::new();
    let mut chosen = None;
    if let Some(sa) = cfg.adaptive_scheme {
        let probe = |tol: f64, probes: &mut Vec<JetPoint>| -> Result<usize> {
            progress.phase(m as u64, format!("dt adaptive tol = {tol:.3e}"));
            let jobs: Vec<Job> = (0..m as u64).map(|p| Job { scheme: sa, stepping: Stepping::Adaptive(tol), seed, path: p }).collect();
            let s = runner.batch(&jobs, progress)?;
            probes.push(point(runs, &sa, Stepping::Adaptive(tol), 1, &s, refs));
            Ok(probes.len() - 1)
        };
        let step = 10f64.sqrt();
        let first = probe(cfg.tol_start, &mut probes)?;
        let (mut lo, mut hi): (Option<usize>, Option<f64>) = (None, None);
        let mut t = cfg.tol_start;
        if probes[first].meets {
            lo = Some(first);
            for _ in 0..6 {
                t *= step;
                let i = probe(t, &mut probes)?;
                if probes[i].meets {
                    lo = Some(i);
                } else {
                    hi = Some(t);
                    break;
                }
            }
        } else {
            hi = Some(t);
            for _ in 0..6 {
                t /= step;
                let i = probe(t, &mut probes)?;
                if probes[i].meets {
                    lo = Some(i);
                    break;
                }
                hi = Some(t);
            }
        }
        if let (Some(l), Some(h)) = (lo, hi) {
            let Stepping::Adaptive(mut a) = probes[l].stepping else { unreachable!() };
            let mut b = h;
            let mut good = l;
            for _ in 0..cfg.tol_bisections {
                let mid = (a * b).sqrt();
                let i = probe(mid, &mut probes)?;
                if probes[i].meets {
                    a = mid;
                    good = i;
                } else {
                    b = mid;
                }
            }
            lo = Some(good);
        }
        chosen = lo;
    }

    // 3. Verification on independent paths.
    let mut notes = runner.take_notes();
    let (mut verify_reference, mut verify) = (None, Vec::new());
    if cfg.verify > 0 {
        if cfg.verify < 2 {
            return Err(Error::invalid("--verify", cfg.verify, "need at least 2 independent paths for an interval (or 0 for none)"));
        }
        // The reference's own error is checked on the selection paths; the verification
        // paths do not repeat that check (it costs two reference runs per check path).
        let vr = JetRuns { paths: cfg.verify, seed: cfg.verify_seed, reference_check_paths: 0, ..runs.clone() };
        let v = cfg.verify;
        let mut jobs = reference_jobs(&vr, cfg.verify_seed, v);
        let nref = jobs.len();
        let rec_h = recommended.map(|i| levels[i].stepping);
        if let Some(st) = rec_h {
            jobs.extend((0..v as u64).map(|p| Job { scheme: cfg.scheme, stepping: st, seed: cfg.verify_seed, path: p }));
        }
        let ch = chosen.map(|i| probes[i].stepping);
        if let (Some(st), Some(sa)) = (ch, cfg.adaptive_scheme) {
            jobs.extend((0..v as u64).map(|p| Job { scheme: sa, stepping: st, seed: cfg.verify_seed, path: p }));
        }
        if jobs.len() > nref {
            progress.phase(jobs.len() as u64, format!("dt verify ({v} independent paths)"));
            let res = runner.batch(&jobs, progress)?;
            let vrefs = &res[..v];
            verify_reference = Some(reference_info(&vr, vrefs, &res[v..nref]));
            let mut at = nref;
            if let Some(st) = rec_h {
                verify.push(point(&vr, &cfg.scheme, st, 2, &res[at..at + v], vrefs));
                at += v;
            }
            if let (Some(st), Some(sa)) = (ch, cfg.adaptive_scheme) {
                verify.push(point(&vr, &sa, st, 2, &res[at..at + v], vrefs));
            }
        } else {
            notes.push("verification skipped: no recommended step and no chosen tolerance".into());
        }
        notes.extend(runner.take_notes());
    }
    for r in std::iter::once(&reference).chain(verify_reference.as_ref().filter(|r| r.check_paths > 0)) {
        if !r.check_passed {
            notes.push(format!(
                "reference check: {} against tolerance/10 {}; the reference may be too coarse (lower --reference-dt)",
                r.check.iter().map(|(o, v)| format!("{} {:.2e}", o.name(), v)).collect::<Vec<_>>().join(", "),
                runs.targets.iter().map(|(o, t)| format!("{} {:.2e}", o.name(), t / 10.0)).collect::<Vec<_>>().join(", ")
            ));
        }
    }
    if recommended.is_none() {
        notes.push(format!("no ladder step meets the tolerance (finest {:e} s); add finer --dts, use more --paths, or raise --tol", dts.last().copied().unwrap_or(f64::NAN)));
    }
    if cfg.adaptive_scheme.is_some() && chosen.is_none() {
        notes.push("no adaptive tolerance probed meets the tolerance".into());
    }
    runner.finish()?;
    Ok(JetDtResult { config: cfg.clone(), reference, levels, recommended, probes, chosen, verify_reference, verify, notes })
}
