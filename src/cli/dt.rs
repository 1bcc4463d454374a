//! `jetsde dt` (time-step selection) and the adaptive half of `jetsde work-precision`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use super::{Common, Kind, make_dir, parse_schemes};
use crate::catalogue::TestProblem;
use crate::error::{Error, Result};
use crate::plot::{self, LogLog, Series};
use crate::report::{self, CsvOut, num};
use crate::scheme::SchemeName;
use crate::study::work_precision::{AdaptiveWp, AdaptiveWpConfig, adaptive_study};
use crate::study::{self, AdaptiveConfig, DtConfig, DtKind, DtResult, Estimator, Observable, ProblemVisitor, Progress};

/// Options of `jetsde dt`.
#[derive(Debug, clap::Args)]
pub(super) struct DtArgs {
    /// Catalogue problem (see `jetsde list`).
    #[arg(long, required_unless_present = "scene", conflicts_with = "scene")]
    problem: Option<String>,
    /// A jet scene: the strong (or, with --kind weak, the weak) error of the first-hit observables t_first and λ(t_first),
    /// relative (|q_h − q_ref|/|q_ref| per path), against a fine fixed-step reference on the
    /// same exact Brownian tree path; the scene's [outputs] are dropped.
    #[arg(long)]
    scene: Option<PathBuf>,
    /// Scheme (see `jetsde list`; for --scene also legacy-jetspin, imex[:θ], baoab-j, …).
    #[arg(long)]
    scheme: String,
    /// Target error E: the recommended step's error must have a 95 % CI upper end ≤ E. With
    /// --scene a relative error, one for every observable (`1e-3`) or one each
    /// (`t_first=5e-4,lambda=2e-3`).
    #[arg(long, allow_hyphen_values = true)]
    tol: String,
    /// strong (pathwise error against the exact or a fine reference on the same path) or weak
    /// (error of an exact moment; with --scene the bias |mean (q_h − q_ref)/|q_ref|| of the
    /// first-hit observables, coupled on the same paths).
    #[arg(long, value_enum, default_value_t = Kind::Strong)]
    kind: Kind,
    /// The controlled quantity: strong `norm` (default) or a component `x0`, `x1`, …; weak a
    /// target name such as `E[x0^2]` (see `jetsde list`), or `all` (default). With --scene:
    /// `t_first`, `lambda` or `t_first,lambda` (default: both).
    #[arg(long)]
    observable: Option<String>,
    /// Paths per error estimate [default: 1000; 12 with --scene].
    #[arg(long)]
    paths: Option<usize>,
    /// --scene: the ladder of fixed steps in seconds.
    #[arg(long, value_delimiter = ',', default_value = "8e-7,4e-7,2e-7,1e-7")]
    dts: Vec<f64>,
    /// --scene: scheme of the adaptive-tolerance search [default: --scheme].
    #[arg(long)]
    adaptive_scheme: Option<String>,
    /// --scene: reference scheme [default: --scheme].
    #[arg(long)]
    reference: Option<String>,
    /// --scene: reference step in seconds [default: the finest --dts / 4].
    #[arg(long)]
    reference_dt: Option<f64>,
    /// --scene: paths on which the reference is also run at half its step (its own error).
    #[arg(long, default_value_t = 2)]
    reference_check_paths: usize,
    /// --scene: lattice cell of the Brownian tree in seconds [default: the coarsest dyadic
    /// cell ≤ 1e-9 s on which every fixed step lands].
    #[arg(long)]
    tree_cell: Option<f64>,
    /// --scene: first adaptive tolerance probed (dimensionless, as `jetsde run --tol`).
    #[arg(long, default_value_t = 1e-3)]
    tol_start: f64,
    /// --scene: bisections of log tol after bracketing the adaptive tolerance.
    #[arg(long, default_value_t = 2)]
    tol_bisections: usize,
    /// --scene: re-test the recommended step and the chosen tolerance on N independent paths
    /// (seed --verify-seed, their own references) and report whether they meet --tol.
    #[arg(long, default_value_t = 0)]
    verify: usize,
    /// --scene: seed of the --verify paths [default: --seed + 1].
    #[arg(long)]
    verify_seed: Option<u64>,
    /// --scene: a path that has not hit the collector by this time (s) fails.
    #[arg(long, default_value_t = 1.0)]
    max_time: f64,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Error estimator of the adaptive runs: auto (embedded where the scheme has one, else
    /// step doubling), embedded, doubling.
    #[arg(long, default_value = "auto")]
    estimator: String,
    /// Skip the adaptive-tolerance search.
    #[arg(long)]
    no_adaptive: bool,
    /// Finest step count the ladder may reach (h = T/n).
    #[arg(long, default_value_t = 1 << 18)]
    n_max: u64,
    /// Output directory (created if missing).
    #[arg(long)]
    out: PathBuf,
}

/// Header of `dt.csv`.
pub const DT_HEADER: &[&str] = &[
    "scheme",
    "h_recommended",
    "steps",
    "error",
    "ci_low",
    "ci_high",
    "target",
    "adaptive_tol",
    "adaptive_error",
    "adaptive_ci_high",
    "drift_evals_fixed",
    "drift_evals_adaptive",
    "kind",
    "observable",
    "paths",
    "seed",
];

struct Select<'a>(&'a DtConfig);

impl ProblemVisitor for Select<'_> {
    type Output = Result<DtResult>;
    fn visit<P: TestProblem>(self, problem: &P) -> Result<DtResult> {
        let pb = Progress::bar(1, "");
        let r = study::dt::select(problem, self.0, &pb);
        pb.finish();
        r
    }
}

/// `jetsde dt`.
pub(super) fn run(a: &DtArgs) -> Result<()> {
    let start = Instant::now();
    if let Some(scene) = &a.scene {
        return scene_dt(a, scene);
    }
    if let Some(s) = &a.adaptive_scheme {
        return Err(Error::invalid("--adaptive-scheme", s, "is for --scene only; with --problem the adaptive search uses --scheme"));
    }
    let tol: f64 = a.tol.trim().parse().map_err(|_| Error::invalid("--tol", &a.tol, "must be a number, e.g. 1e-3 (observable=value pairs are for --scene)"))?;
    let name = a.problem.as_deref().unwrap_or_default();
    let scheme = SchemeName::parse(&a.scheme)?;
    let kind = match a.kind {
        Kind::Strong => DtKind::Strong,
        Kind::Weak => DtKind::Weak,
    };
    let mut cfg = DtConfig::new(scheme, tol);
    cfg.kind = kind;
    cfg.observable = Observable::parse(kind, a.observable.as_deref())?;
    cfg.paths = a.paths.unwrap_or(1000);
    cfg.seed = a.seed;
    cfg.n_max = a.n_max;
    cfg.search_adaptive = !a.no_adaptive;
    cfg.adaptive = AdaptiveConfig {
        estimator: Estimator::parse(&a.estimator)?,
        ..AdaptiveConfig::default()
    };
    // Check the problem name before creating anything on disk.
    crate::study::problem(name)?;
    make_dir(&a.out)?;
    let r = study::with_problem(name, Select(&cfg))??;
    write_dt(&a.out, &r)?;
    let meta = serde_json::json!({
        "command": "dt",
        "problem": r.problem,
        "config": r.config,
        "reference": r.reference,
        "reference_check": r.reference_check,
        "notes": r.notes,
        "criterion": "largest fixed h whose 95 % CI upper end of the error is <= target (every finer ladder level too); \
                      adaptive: largest tolerance probed with the same property, on the same paths",
        "run": report::run_facts(start.elapsed().as_secs_f64()),
    });
    report::write_json(a.out.join("meta.json"), &meta)?;
    println!(
        "{} {} ({} error of {}, target {:e}):",
        r.problem.name,
        scheme,
        kind.name(),
        cfg.observable.name(),
        tol
    );
    println!(
        "  fixed:    h = {:e} (n = {}), error {:.3e}, 95% CI [{:.3e}, {:.3e}], {:.0} drift evaluations per path",
        r.h_recommended, r.steps_recommended, r.error, r.ci_low, r.ci_high, r.drift_evals_fixed
    );
    if r.adaptive_tol.is_finite() {
        println!(
            "  adaptive: tol = {:.3e}, error {:.3e}, CI upper {:.3e}, {:.0} drift evaluations per path",
            r.adaptive_tol, r.adaptive_error, r.adaptive_ci_high, r.drift_evals_adaptive
        );
    }
    for n in &r.notes {
        eprintln!("note: {n}");
    }
    println!("wrote {}", a.out.join("dt.csv").display());
    Ok(())
}

fn write_dt(out: &Path, r: &DtResult) -> Result<()> {
    let mut c = CsvOut::create(out.join("dt.csv"), DT_HEADER)?;
    c.row([
        r.config.scheme.to_string(),
        num(r.h_recommended),
        r.steps_recommended.to_string(),
        num(r.error),
        num(r.ci_low),
        num(r.ci_high),
        num(r.config.tol),
        num(r.adaptive_tol),
        num(r.adaptive_error),
        num(r.adaptive_ci_high),
        num(r.drift_evals_fixed),
        num(r.drift_evals_adaptive),
        r.config.kind.name().to_string(),
        r.config.observable.name(),
        r.config.paths.to_string(),
        r.config.seed.to_string(),
    ])?;
    c.flush()?;
    let mut l = CsvOut::create(
        out.join("dt_levels.csv"),
        &["stage", "steps", "h", "error", "se", "ci_high", "meets", "diverged", "drift_evals", "target"],
    )?;
    for v in &r.levels {
        l.row([
            v.stage.to_string(),
            v.steps.to_string(),
            num(v.h),
            num(v.error),
            num(v.se),
            num(v.ci_high),
            v.meets.to_string(),
            v.diverged.to_string(),
            num(v.drift_evals),
            v.target.clone(),
        ])?;
    }
    l.flush()?;
    let mut p = CsvOut::create(
        out.join("dt_adaptive.csv"),
        &["tol", "error", "se", "ci_high", "meets", "failed", "drift_evals", "accepted", "rejected", "h_mean"],
    )?;
    for v in &r.probes {
        p.row([
            num(v.tol),
            num(v.error),
            num(v.se),
            num(v.ci_high),
            v.meets.to_string(),
            v.failed.to_string(),
            num(v.drift_evals),
            num(v.accepted),
            num(v.rejected),
            num(v.h_mean),
        ])?;
    }
    p.flush()?;
    // Error against h with the chosen point marked.
    let pt = |e: f64, se: f64, hi: f64| (e, e - 1.96 * se, hi);
    let stage = |s: u32| -> Vec<(f64, f64, f64, f64)> {
        r.levels
            .iter()
            .filter(|v| v.stage == s)
            .map(|v| {
                let (e, lo, hi) = pt(v.error, v.se, v.ci_high);
                (v.h, e, lo, hi)
            })
            .collect()
    };
    let hs: Vec<f64> = r.levels.iter().map(|v| v.h).collect();
    let (hmin, hmax) = hs.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &h| (a.min(h), b.max(h)));
    let e = r.config.tol;
    let mut series = vec![Series {
        label: "fixed h, ladder (95% CI)".into(),
        points: stage(1),
    }];
    let s2 = stage(2);
    if !s2.is_empty() {
        series.push(Series {
            label: "fixed h, refinement (independent paths)".into(),
            points: s2,
        });
    }
    series.push(Series {
        label: format!("target E = {e:.1e}"),
        points: vec![(hmin, e, e, e), (hmax, e, e, e)],
    });
    // The chosen step as a vertical line across the plotted errors, its CI as the middle bar.
    let errs = r.levels.iter().map(|v| v.error).filter(|e| e.is_finite() && *e > 0.0);
    let (ylo, yhi) = errs.fold((e, e), |(a, b), y| (a.min(y), b.max(y)));
    let h = r.h_recommended;
    series.push(Series {
        label: format!("recommended h = {h:.3e} (n = {})", r.steps_recommended),
        points: vec![(h, ylo, ylo, ylo), (h, r.error, r.ci_low, r.ci_high), (h, yhi, yhi, yhi)],
    });
    let ad: Vec<(f64, f64, f64, f64)> = r
        .probes
        .iter()
        .filter(|p| p.h_mean.is_finite())
        .map(|p| {
            let (e, lo, hi) = pt(p.error, p.se, p.ci_high);
            (p.h_mean, e, lo, hi)
        })
        .collect();
    if !ad.is_empty() {
        series.push(Series {
            label: "adaptive, at its mean step".into(),
            points: ad,
        });
    }
    plot::loglog(
        &out.join("dt.svg"),
        &LogLog {
            title: format!("dt: {} {} ({} error, {})", r.problem.name, r.config.scheme, r.config.kind.name(), r.config.observable.name()),
            x_label: "step size h".into(),
            y_label: "error (bars: 95% CI)".into(),
            series,
            slopes: Vec::new(),
        },
    )
}

// ---------------------------------------------------------------------------------------------
// work-precision --adaptive
// ---------------------------------------------------------------------------------------------

struct Wp<'a>(&'a AdaptiveWpConfig);

impl ProblemVisitor for Wp<'_> {
    type Output = Result<AdaptiveWp>;
    fn visit<P: TestProblem>(self, problem: &P) -> Result<AdaptiveWp> {
        let pb = Progress::bar(self.0.paths as u64, "");
        let r = adaptive_study(problem, self.0, &pb);
        pb.finish();
        r
    }
}

/// Header of `work_precision_adaptive.csv`.
pub const WP_ADAPTIVE_HEADER: &[&str] = &[
    "scheme",
    "estimator",
    "tol",
    "error",
    "ci_low",
    "ci_high",
    "seconds_median",
    "seconds_iqr",
    "drift_evals",
    "accepted",
    "rejected",
    "rejection_rate",
    "h_mean",
    "h_smallest",
    "paths",
    "failed",
    "repeats",
];

/// `jetsde work-precision --adaptive`: fixed steps and adaptive tolerances on the same paths.
pub(super) fn adaptive_work_precision(c: &Common, tols: &[f64], estimator: &str, timing_paths: usize, repeats: usize) -> Result<()> {
    let start = Instant::now();
    let problem = crate::study::problem(c.problem()?)?;
    let schemes = parse_schemes(&c.schemes)?;
    if schemes.is_empty() {
        return Err(Error::invalid("--schemes", "", "name at least one scheme"));
    }
    let steps = c.steps.clone().unwrap_or_else(|| problem.info().default_steps.to_vec());
    let mut cfg = AdaptiveWpConfig::new(schemes.clone(), steps.clone(), tols.to_vec(), c.paths(), c.seed);
    cfg.adaptive.estimator = Estimator::parse(estimator)?;
    cfg.timing_paths = timing_paths.min(c.paths());
    cfg.repeats = repeats;
    make_dir(&c.out)?;
    let r = study::with_problem(c.problem()?, Wp(&cfg))??;
    let out = &c.out;
    let mut wp = CsvOut::create(out.join("work_precision.csv"), report::WP_HEADER)?;
    report::wp_rows(&mut wp, &r.fixed, &r.fixed_timings, cfg.timing_paths)?;
    let mut ad = CsvOut::create(out.join("work_precision_adaptive.csv"), WP_ADAPTIVE_HEADER)?;
    for p in &r.adaptive {
        ad.row([
            p.scheme.clone(),
            p.estimator.clone(),
            num(p.tol),
            num(p.error),
            num(p.ci_low),
            num(p.ci_high),
            num(p.seconds_median),
            num(p.seconds_iqr),
            num(p.drift_evals),
            num(p.accepted),
            num(p.rejected),
            num(p.rejection_rate),
            num(p.h_mean),
            num(p.h_smallest),
            p.paths.to_string(),
            p.failed.to_string(),
            p.repeats.to_string(),
        ])?;
    }
    ad.flush()?;
    let mut cal = CsvOut::create(out.join("calibration.csv"), report::ORDERS_HEADER)?;
    report::order_rows(&mut cal, &r.calibration)?;
    for (x_label, file, evals) in [
        ("run time per path (s, median)", "work_precision.svg", false),
        ("drift evaluations per path", "work_precision_evals.svg", true),
    ] {
        let mut series = Vec::new();
        for &s in &schemes {
            let name = s.to_string();
            let fixed: Vec<(f64, f64, f64, f64)> = r
                .fixed
                .iter()
                .filter(|p| p.scheme == name)
                .filter_map(|p| {
                    let x = if evals {
                        Some(p.drift_evals as f64)
                    } else {
                        r.fixed_timings.iter().find(|t| t.scheme == name && t.steps == p.steps).map(|t| t.seconds_median)
                    };
                    x.map(|x| (x, p.error, p.ci_low, p.ci_high))
                })
                .collect();
            series.push(Series { label: format!("{name} fixed h"), points: fixed });
            let adaptive: Vec<(f64, f64, f64, f64)> = r
                .adaptive
                .iter()
                .filter(|p| p.scheme == name)
                .map(|p| (if evals { p.drift_evals } else { p.seconds_median }, p.error, p.ci_low, p.ci_high))
                .collect();
            let est = r.adaptive.iter().find(|p| p.scheme == name).map(|p| p.estimator.clone()).unwrap_or_default();
            series.push(Series { label: format!("{name} adaptive ({est})"), points: adaptive });
        }
        plot::loglog(
            &out.join(file),
            &LogLog {
                title: format!("work-precision, fixed vs adaptive: {}", r.problem.name),
                x_label: x_label.into(),
                y_label: "strong error E|X(T) - X_ref(T)| (bars: 95% CI)".into(),
                series,
                slopes: Vec::new(),
            },
        )?;
    }
    let meta = serde_json::json!({
        "command": "work-precision",
        "adaptive": true,
        "problem": r.problem,
        "schemes": schemes,
        "steps": steps,
        "tols": tols,
        "estimator": estimator,
        "paths": c.paths(),
        "timing_paths": cfg.timing_paths,
        "repeats": repeats,
        "seconds": "per path, single thread, median of the repeats after one warm-up",
        "seed": c.seed,
        "reference": r.reference,
        "reference_check": r.reference_check,
        "pi_controller": cfg.adaptive.pi,
        "same_paths": "adaptive runs bridge inside the fixed runs' Brownian tree (same lattice values, exact bridge in between)",
        "run": report::run_facts(start.elapsed().as_secs_f64()),
    });
    report::write_json(out.join("meta.json"), &meta)?;
    println!("{} (fixed and adaptive on the same paths):", r.problem.name);
    for p in &r.adaptive {
        println!(
            "  {:<10} {:<9} tol {:>8.1e}: error {:.3e} ± {:.1e}, {:.0} drift evals, {:.1} % rejected",
            p.scheme,
            p.estimator,
            p.tol,
            p.error,
            1.96 * p.se,
            p.drift_evals,
            100.0 * p.rejection_rate
        );
    }
    for f in &r.calibration {
        println!("  {:<10} calibration: error ∝ tol^{:.3} (95% CI [{:.3}, {:.3}])", f.scheme, f.order, f.ci_low, f.ci_high);
    }
    if let Some(rc) = r.reference_check.as_ref().filter(|rc| !rc.passed) {
        eprintln!("warning: reference check failed: {:e} is not below a tenth of the smallest error {:e}", rc.difference, rc.min_error);
    }
    println!("wrote {} and {}", out.join("work_precision.csv").display(), out.join("work_precision_adaptive.csv").display());
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Stepping options of `jetsde run` and `jetsde ensemble` (the jet's Brownian path and, later,
// adaptive steps)
// ---------------------------------------------------------------------------------------------

/// How a jet run steps and draws its noise (flattened into `run` and `ensemble`).
#[derive(Debug, Clone, clap::Args)]
pub(super) struct JetStepArgs {
    /// Brownian path: grid (one random cell per step; the default for fixed steps), or tree
    /// (an exact Brownian tree with lattice cell --tree-cell: runs at any Δt of one seed, and
    /// adaptive runs, see the same path; the default, and required, with --adaptive).
    #[arg(long)]
    path: Option<String>,
    /// Lattice cell of the tree path in seconds (fixed steps that are whole multiples of it
    /// are answered by the tree directly; any other interval by its exact bridge).
    #[arg(long, default_value_t = 1e-9)]
    tree_cell: f64,
    /// Adaptive time stepping (PI control on a local error estimate; --dt is then unused):
    /// rejected steps are retried on the same Brownian path, collector contacts and bead
    /// releases are located inside steps and the step is cut there.
    #[arg(long)]
    adaptive: bool,
    /// Dimensionless tolerance of --adaptive: atol = tol·l_step (positions), tol·l_step/τ
    /// (velocities, τ = μ/G), tol·G (stresses).
    #[arg(long, requires = "adaptive")]
    tol: Option<f64>,
    /// Error estimator of --adaptive: auto (embedded where the scheme has one, the `est`
    /// column of `jetsde list`; else step doubling), embedded, doubling.
    #[arg(long, default_value = "auto", requires = "adaptive")]
    estimator: String,
    /// Override atol of the positions (m).
    #[arg(long, requires = "adaptive")]
    atol_r: Option<f64>,
    /// Override atol of the velocities (m/s).
    #[arg(long, requires = "adaptive")]
    atol_v: Option<f64>,
    /// Override atol of the stresses (Pa).
    #[arg(long, requires = "adaptive")]
    atol_sigma: Option<f64>,
    /// Largest adaptive step in seconds (default 4τ·tol^(2/3)).
    #[arg(long, requires = "adaptive")]
    h_max: Option<f64>,
    /// Step budget of --adaptive (accepted plus rejected steps).
    #[arg(long, default_value_t = 100_000_000, requires = "adaptive")]
    max_steps: u64,
}

impl JetStepArgs {
    /// Apply the options to `cfg`.
    pub(super) fn apply(&self, cfg: &mut crate::jet::run::RunConfig) -> Result<()> {
        use crate::jet::run::{JetAdaptive, JetPath};
        let path = self.path.as_deref().unwrap_or(if self.adaptive { "tree" } else { "grid" });
        cfg.path = JetPath::parse(path, self.tree_cell)?;
        if self.adaptive {
            let tol = self.tol.ok_or_else(|| Error::invalid("--tol", "missing", "--adaptive needs a tolerance, e.g. --tol 1e-3"))?;
            let mut a = JetAdaptive::new(tol);
            a.estimator = Estimator::parse(&self.estimator)?;
            a.atol_r = self.atol_r;
            a.atol_v = self.atol_v;
            a.atol_sigma = self.atol_sigma;
            a.h_max = self.h_max;
            a.max_steps = self.max_steps;
            a.validate()?;
            a.resolve(cfg.scheme)?;
            cfg.adaptive = Some(a);
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// Jet scenes: `jetsde dt --scene` and `jetsde work-precision --scene`
// ---------------------------------------------------------------------------------------------

use crate::study::jet::dt::{self as jdt, JetDtConfig, JetDtResult, JetPoint, JetRuns, JetWp, JetWpConfig, Stepping};
use crate::jet::run::JetAdaptive;

/// Extra columns of the jet's `dt.csv`, after [`DT_HEADER`] (one row per observable).
pub const JET_DT_EXTRA: &[&str] = &[
    "error_kind",
    "unit",
    "abs_error",
    "adaptive_scheme",
    "adaptive_abs_error",
    "reference",
    "reference_dt",
    "reference_check",
    "verify_paths",
    "verify_seed",
    "verify_error",
    "verify_ci_high",
    "verify_meets",
    "verify_adaptive_error",
    "verify_adaptive_ci_high",
    "verify_adaptive_meets",
    "verify_ci_meets",
    "verify_adaptive_ci_meets",
];

/// The jet runs' shared settings from the command line.
#[allow(clippy::too_many_arguments)]
fn jet_runs(
    targets: Vec<(jdt::JetObservable, f64)>,
    paths: usize,
    seed: u64,
    reference: SchemeName,
    reference_dt: f64,
    check_paths: usize,
    cell: f64,
    max_time: f64,
    estimator: &str,
    weak: bool,
) -> Result<JetRuns> {
    let mut adaptive = JetAdaptive::new(1e-3);
    adaptive.estimator = Estimator::parse(estimator)?;
    Ok(JetRuns { targets, paths, seed, reference, reference_dt, reference_check_paths: check_paths, cell, max_time, adaptive, weak })
}

fn load_scene(file: &Path) -> Result<crate::jet::scene::Scene> {
    let sc = crate::jet::scene::Scene::load(file)?;
    jdt::prepare_scene(&sc, &file.display().to_string())
}

/// The step of a point: h (fixed) or the tolerance (adaptive).
fn step_value(p: &JetPoint) -> f64 {
    match p.stepping {
        Stepping::Fixed(h) | Stepping::Adaptive(h) => h,
    }
}

fn scene_dt(a: &DtArgs, file: &Path) -> Result<()> {
    let start = Instant::now();
    let targets = jdt::parse_targets(a.observable.as_deref(), &a.tol)?;
    let scheme = crate::jet::schemes::parse(&a.scheme)?;
    let adaptive_scheme = crate::jet::schemes::parse(a.adaptive_scheme.as_deref().unwrap_or(&a.scheme))?;
    let reference = crate::jet::schemes::parse(a.reference.as_deref().unwrap_or(&a.scheme))?;
    if let Some(d) = a.dts.iter().find(|d| !(**d > 0.0 && d.is_finite())) {
        return Err(Error::invalid("--dts", d, "steps must be positive times in seconds"));
    }
    let finest = a.dts.iter().copied().fold(f64::INFINITY, f64::min);
    let reference_dt = a.reference_dt.unwrap_or(finest / 4.0);
    let cell = match a.tree_cell {
        Some(c) => c,
        None => jdt::default_cell(&a.dts.iter().copied().chain([reference_dt, 0.5 * reference_dt]).collect::<Vec<_>>())?,
    };
    let sc = load_scene(file)?;
    let runs = jet_runs(targets, a.paths.unwrap_or(12), a.seed, reference, reference_dt, a.reference_check_paths, cell, a.max_time, &a.estimator, a.kind == Kind::Weak)?;
    let cfg = JetDtConfig {
        runs,
        scheme,
        dts: a.dts.clone(),
        adaptive_scheme: (!a.no_adaptive).then_some(adaptive_scheme),
        tol_start: a.tol_start,
        tol_bisections: a.tol_bisections,
        verify: a.verify,
        verify_seed: a.verify_seed.unwrap_or(a.seed.wrapping_add(1)),
    };
    make_dir(&a.out)?;
    let pb = Progress::bar(1, "");
    let r = jdt::select(&sc, &cfg, &a.out, &pb);
    pb.finish();
    let r = r?;
    write_scene_dt(&a.out, &r)?;
    let meta = serde_json::json!({
        "command": "dt",
        "scene": file.display().to_string(),
        "scene_name": sc.spec.name,
        "conventions": sc.conventions,
        "config": r.config,
        "error": "relative: |q_h - q_ref| / |q_ref| per path, mean over paths; abs_error in the observable's unit",
        "interval": "Student t: mean ± t_{0.975, M-1} s/sqrt(M) over the M paths",
        "reference": r.reference,
        "verify_reference": r.verify_reference,
        "outputs": "the scene's [outputs] are dropped (first-hit runs)",
        "criterion": "largest ladder step whose 95 % CI upper end is <= the tolerance for every observable, every finer ladder step too; \
                      adaptive: largest tolerance probed with the same property, on the same paths; verify: the same on independent paths",
        "notes": r.notes,
        "run": report::run_facts(start.elapsed().as_secs_f64()),
    });
    report::write_json(a.out.join("meta.json"), &meta)?;
    let tols = r.config.runs.targets.iter().map(|(o, t)| format!("{} {t:.1e}", o.name())).collect::<Vec<_>>().join(", ");
    println!("{} {} (relative strong error of first-hit observables; tolerance {tols}; {} paths):", sc.spec.name, scheme, r.config.runs.paths);
    println!("  reference: {}", r.reference.description);
    println!(
        "  reference check |q(h_ref) - q(h_ref/2)|/|q|: {}",
        r.reference.check.iter().map(|(o, v)| format!("{} {v:.2e}", o.name())).collect::<Vec<_>>().join(", ")
    );
    let line = |label: &str, p: &JetPoint| {
        let errs = p
            .stats
            .iter()
            .map(|s| format!("{} {:.2e} [{:.2e}, {:.2e}] ({:.2e} {})", s.observable.name(), s.error, s.ci_low, s.ci_high, s.abs_error, s.observable.unit()))
            .collect::<Vec<_>>()
            .join("; ");
        println!("  {label}: {errs}; {:.0} drift evaluations per path{}", p.drift_evals, if p.meets { "" } else { " — does NOT meet the tolerance" });
    };
    match r.recommended_point() {
        Some(p) => line(&format!("fixed    h = {:e} s", step_value(p)), p),
        None => println!("  fixed: no ladder step meets the tolerance"),
    }
    if let Some(p) = r.chosen_point() {
        line(&format!("adaptive {} tol = {:.3e}", p.scheme, step_value(p)), p);
        // The recommended step is the cheapest ladder step from which every finer one meets.
        if let Some(f) = r.recommended_point() {
            println!(
                "  adaptive / fixed drift evaluations: {:.0} / {:.0} = {:.3} ({})",
                p.drift_evals,
                f.drift_evals,
                p.drift_evals / f.drift_evals,
                if p.drift_evals < f.drift_evals { "adaptive is cheaper than the recommended fixed step, the cheapest safe one" } else { "adaptive is NOT cheaper" }
            );
        }
    }
    for p in &r.verify {
        let what = match p.stepping {
            Stepping::Fixed(h) => format!("verify   h = {h:e} s"),
            Stepping::Adaptive(t) => format!("verify   {} tol = {t:.3e}", p.scheme),
        };
        line(&format!("{what} ({} paths, seed {})", p.paths, r.config.verify_seed), p);
        let ok = p.failed == 0 && p.stats.iter().all(|s| s.error <= s.tol);
        println!("           independent mean error within the tolerance: {}", if ok { "yes" } else { "NO" });
    }
    for n in &r.notes {
        eprintln!("note: {n}");
    }
    println!("wrote {}", a.out.join("dt.csv").display());
    if r.recommended.is_none() {
        return Err(Error::invalid(
            "--tol",
            &a.tol,
            format!("no step of the ladder --dts meets it with 95 % confidence (see {}); add finer steps, use more --paths, or raise --tol", a.out.join("dt_levels.csv").display()),
        ));
    }
    Ok(())
}

/// A cell of a row of `dt_levels.csv` or `dt_adaptive.csv`: one (point, observable) pair.
#[derive(Debug, Clone, Copy)]
enum PointCol {
    /// The step `h` (fixed) or the tolerance (adaptive).
    Step,
    /// Mean steps per path, rounded to a whole number.
    StepsWhole,
    Steps,
    Rejected,
    HMean,
    Error,
    Se,
    CiLow,
    CiHigh,
    AbsError,
    Tol,
    Meets,
    Observable,
    Unit,
    Scheme,
    Stage,
    Failed,
    DriftEvals,
    /// Every observable of the point meets its tolerance.
    PointMeets,
    SecondsMedian,
    Paths,
}

/// `dt_levels.csv`: the fixed-step ladder, then the fixed-step verification.
const LEVEL_COLS: &[(&str, PointCol)] = {
    use PointCol::*;
    &[
        ("stage", Stage), ("steps", StepsWhole), ("h", Step), ("error", Error), ("se", Se), ("ci_high", CiHigh), ("meets", Meets), ("diverged", Failed),
        ("drift_evals", DriftEvals), ("target", Observable), ("scheme", Scheme), ("ci_low", CiLow), ("tol", Tol), ("abs_error", AbsError), ("unit", Unit),
        ("level_meets", PointMeets), ("seconds_median", SecondsMedian), ("paths", Paths),
    ]
};

/// `dt_adaptive.csv`: the tolerance probes, then the adaptive verification. (Its `tol` is the
/// controller's tolerance, `target` the observable's.)
const ADAPTIVE_COLS: &[(&str, PointCol)] = {
    use PointCol::*;
    &[
        ("tol", Step), ("error", Error), ("se", Se), ("ci_high", CiHigh), ("meets", Meets), ("failed", Failed), ("drift_evals", DriftEvals), ("accepted", Steps),
        ("rejected", Rejected), ("h_mean", HMean), ("observable", Observable), ("scheme", Scheme), ("stage", Stage), ("ci_low", CiLow), ("target", Tol),
        ("abs_error", AbsError), ("unit", Unit), ("probe_meets", PointMeets), ("seconds_median", SecondsMedian), ("paths", Paths),
    ]
};

fn point_cell(col: PointCol, p: &JetPoint, s: &jdt::ErrorStat) -> String {
    match col {
        PointCol::Step => num(step_value(p)),
        PointCol::StepsWhole => format!("{:.0}", p.steps),
        PointCol::Steps => num(p.steps),
        PointCol::Rejected => num(p.rejected),
        PointCol::HMean => num(p.h_mean),
        PointCol::Error => num(s.error),
        PointCol::Se => num(s.se),
        PointCol::CiLow => num(s.ci_low),
        PointCol::CiHigh => num(s.ci_high),
        PointCol::AbsError => num(s.abs_error),
        PointCol::Tol => num(s.tol),
        PointCol::Meets => s.meets.to_string(),
        PointCol::Observable => s.observable.name().into(),
        PointCol::Unit => s.observable.unit().into(),
        PointCol::Scheme => p.scheme.clone(),
        PointCol::Stage => p.stage.to_string(),
        PointCol::Failed => p.failed.to_string(),
        PointCol::DriftEvals => num(p.drift_evals),
        PointCol::PointMeets => p.meets.to_string(),
        PointCol::SecondsMedian => num(p.seconds_median),
        PointCol::Paths => p.paths.to_string(),
    }
}

/// Writes `path`: header and cells from `cols`, one row per (point, observable) of `points`.
fn point_rows<'a>(path: &Path, cols: &[(&str, PointCol)], points: impl Iterator<Item = &'a JetPoint>) -> Result<()> {
    let header: Vec<&str> = cols.iter().map(|&(name, _)| name).collect();
    let mut f = CsvOut::create(path, &header)?;
    for p in points {
        for s in &p.stats {
            f.row(cols.iter().map(|&(_, c)| point_cell(c, p, s)))?;
        }
    }
    f.flush()
}

fn write_scene_dt(out: &Path, r: &JetDtResult) -> Result<()> {
    let header: Vec<&str> = DT_HEADER.iter().chain(JET_DT_EXTRA).copied().collect();
    let mut c = CsvOut::create(out.join("dt.csv"), &header)?;
    let cfg = &r.config;
    let rec = r.recommended_point();
    let ch = r.chosen_point();
    let vf = r.verify.iter().find(|p| matches!(p.stepping, Stepping::Fixed(_)));
    let va = r.verify.iter().find(|p| matches!(p.stepping, Stepping::Adaptive(_)));
    let nan = f64::NAN;
    for &(o, tol) in &cfg.runs.targets {
        let st = |p: Option<&JetPoint>| p.and_then(|p| p.stat(o).copied());
        let (s, sa, svf, sva) = (st(rec), st(ch), st(vf), st(va));
        let check = r.reference.check.iter().find(|c| c.0 == o).map_or(nan, |c| c.1);
        c.row([
            cfg.scheme.to_string(),
            num(rec.map_or(nan, step_value)),
            rec.map_or(String::new(), |p| format!("{:.0}", p.steps)),
            num(s.map_or(nan, |s| s.error)),
            num(s.map_or(nan, |s| s.ci_low)),
            num(s.map_or(nan, |s| s.ci_high)),
            num(tol),
            num(ch.map_or(nan, step_value)),
            num(sa.map_or(nan, |s| s.error)),
            num(sa.map_or(nan, |s| s.ci_high)),
            num(rec.map_or(nan, |p| p.drift_evals)),
            num(ch.map_or(nan, |p| p.drift_evals)),
            if cfg.runs.weak { "weak" } else { "strong" }.into(),
            o.name().into(),
            cfg.runs.paths.to_string(),
            cfg.runs.seed.to_string(),
            "relative".into(),
            o.unit().into(),
            num(s.map_or(nan, |s| s.abs_error)),
            cfg.adaptive_scheme.map(|s| s.to_string()).unwrap_or_default(),
            num(sa.map_or(nan, |s| s.abs_error)),
            cfg.runs.reference.to_string(),
            num(cfg.runs.reference_dt),
            num(check),
            cfg.verify.to_string(),
            cfg.verify_seed.to_string(),
            num(svf.map_or(nan, |s| s.error)),
            num(svf.map_or(nan, |s| s.ci_high)),
            // Verified: the independent mean error is within the tolerance (the selection's CI
            // puts the true error below it with 97.5 % confidence); `*_ci_meets`: the stricter
            // independent CI upper end.
            svf.map_or(String::new(), |s| (s.error <= tol).to_string()),
            num(sva.map_or(nan, |s| s.error)),
            num(sva.map_or(nan, |s| s.ci_high)),
            sva.map_or(String::new(), |s| (s.error <= tol).to_string()),
            svf.map_or(String::new(), |s| s.meets.to_string()),
            sva.map_or(String::new(), |s| s.meets.to_string()),
        ])?;
    }
    c.flush()?;
    let fixed = r.verify.iter().filter(|p| matches!(p.stepping, Stepping::Fixed(_)));
    point_rows(&out.join("dt_levels.csv"), LEVEL_COLS, r.levels.iter().chain(fixed))?;
    let adaptive = r.verify.iter().filter(|p| matches!(p.stepping, Stepping::Adaptive(_)));
    point_rows(&out.join("dt_adaptive.csv"), ADAPTIVE_COLS, r.probes.iter().chain(adaptive))?;
    // Error against h, one curve per observable, the chosen step marked.
    let mut series = Vec::new();
    let hs: Vec<f64> = r.levels.iter().map(step_value).collect();
    let (hmin, hmax) = hs.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &h| (a.min(h), b.max(h)));
    let all_err = r.levels.iter().chain(&r.probes).flat_map(|p| p.stats.iter().map(|s| s.error)).filter(|e| e.is_finite() && *e > 0.0);
    let (mut ylo, mut yhi) = all_err.fold((f64::INFINITY, 0.0f64), |(a, b), y| (a.min(y), b.max(y)));
    for &(o, tol) in &cfg.runs.targets {
        ylo = ylo.min(tol);
        yhi = yhi.max(tol);
        let pts = r.levels.iter().filter_map(|p| p.stat(o).map(|s| (step_value(p), s.error, s.ci_low, s.ci_high))).collect();
        series.push(Series { label: format!("{} {}, fixed h (95% t-CI)", cfg.scheme, o.name()), points: pts });
        series.push(Series { label: format!("tolerance {} = {tol:.1e}", o.name()), points: vec![(hmin, tol, tol, tol), (hmax, tol, tol, tol)] });
        let mut ad: Vec<(f64, f64, f64, f64)> =
            r.probes.iter().filter(|p| p.h_mean.is_finite() && p.h_mean > 0.0).filter_map(|p| p.stat(o).map(|s| (p.h_mean, s.error, s.ci_low, s.ci_high))).collect();
        // Probes come in search order; the curve runs along the mean step.
        ad.sort_by(|a, b| a.0.total_cmp(&b.0));
        if !ad.is_empty() {
            let name = cfg.adaptive_scheme.map(|s| s.to_string()).unwrap_or_default();
            series.push(Series { label: format!("{name} adaptive {}, at its mean step", o.name()), points: ad });
        }
    }
    if let Some(p) = rec {
        let h = step_value(p);
        let (lo, hi) = p.stats.iter().fold((f64::INFINITY, 0.0f64), |(a, b), s| (a.min(s.error), b.max(s.ci_high)));
        series.push(Series {
            label: format!("recommended h = {h:.3e} s"),
            points: vec![(h, ylo, ylo, ylo), (h, lo.max(ylo), lo.max(ylo), hi.min(yhi)), (h, yhi, yhi, yhi)],
        });
    }
    plot::loglog(
        &out.join("dt.svg"),
        &LogLog {
            title: format!("dt: {} (relative error of t_first, lambda vs reference)", cfg.scheme),
            x_label: "step size h (s)".into(),
            y_label: "relative error (bars: 95% t-CI)".into(),
            series,
            slopes: Vec::new(),
        },
    )
}

/// `jetsde work-precision --scene`.
#[allow(clippy::too_many_arguments)]
pub(super) fn scene_work_precision(
    file: &Path,
    schemes: &[String],
    dts: &[f64],
    tols: &[f64],
    observable: Option<&str>,
    paths: usize,
    seed: u64,
    reference: Option<&str>,
    reference_dt: Option<f64>,
    check_paths: usize,
    tree_cell: Option<f64>,
    max_time: f64,
    estimator: &str,
    out: &Path,
) -> Result<()> {
    let start = Instant::now();
    let schemes: Vec<SchemeName> = schemes.iter().filter(|s| !s.trim().is_empty()).map(|s| crate::jet::schemes::parse(s)).collect::<Result<_>>()?;
    if schemes.is_empty() {
        return Err(Error::invalid("--schemes", "", "name at least one scheme"));
    }
    // Observables only: work–precision has no tolerance (NaN marks none).
    let targets: Vec<(jdt::JetObservable, f64)> = jdt::parse_targets(observable, "1")?.into_iter().map(|(o, _)| (o, f64::NAN)).collect();
    if let Some(d) = dts.iter().find(|d| !(**d > 0.0 && d.is_finite())) {
        return Err(Error::invalid("--dts", d, "steps must be positive times in seconds"));
    }
    let finest = dts.iter().copied().fold(f64::INFINITY, f64::min);
    let reference_dt = reference_dt.unwrap_or(finest / 4.0);
    let reference = crate::jet::schemes::parse(reference.unwrap_or(&schemes[0].to_string()))?;
    let cell = match tree_cell {
        Some(c) => c,
        None => jdt::default_cell(&dts.iter().copied().chain([reference_dt, 0.5 * reference_dt]).collect::<Vec<_>>())?,
    };
    let sc = load_scene(file)?;
    let runs = jet_runs(targets, paths, seed, reference, reference_dt, check_paths, cell, max_time, estimator, false)?;
    let cfg = JetWpConfig { runs, schemes: schemes.clone(), dts: dts.to_vec(), tols: tols.to_vec() };
    make_dir(out)?;
    let pb = Progress::bar(1, "");
    let r = jdt::work_precision(&sc, &cfg, out, &pb);
    pb.finish();
    let r: JetWp = r?;
    let rows = |file: &str, pts: &[JetPoint]| -> Result<()> {
        let mut c = CsvOut::create(
            out.join(file),
            &[
                "scheme", "h", "tol", "error", "ci_low", "ci_high", "seconds_median", "seconds_iqr", "drift_evals", "steps", "paths", "repeats", "observable", "error_kind",
                "abs_error", "unit", "rejected", "h_mean", "failed",
            ],
        )?;
        for p in pts {
            let (h, tol) = match p.stepping {
                Stepping::Fixed(h) => (h, f64::NAN),
                Stepping::Adaptive(t) => (f64::NAN, t),
            };
            for s in &p.stats {
                c.row([
                    p.scheme.clone(),
                    num(h),
                    num(tol),
                    num(s.error),
                    num(s.ci_low),
                    num(s.ci_high),
                    num(p.seconds_median),
                    num(p.seconds_iqr),
                    num(p.drift_evals),
                    num(p.steps),
                    p.paths.to_string(),
                    "1".into(),
                    s.observable.name().into(),
                    "relative".into(),
                    num(s.abs_error),
                    s.observable.unit().into(),
                    num(p.rejected),
                    num(p.h_mean),
                    p.failed.to_string(),
                ])?;
            }
        }
        c.flush()
    };
    rows("work_precision.csv", &r.fixed)?;
    if !tols.is_empty() {
        rows("work_precision_adaptive.csv", &r.adaptive)?;
    }
    for (x_label, file, evals) in [("CPU seconds per path (median)", "work_precision.svg", false), ("drift evaluations per path", "work_precision_evals.svg", true)] {
        let mut series = Vec::new();
        for s in &schemes {
            let name = s.to_string();
            for &(o, _) in &cfg.runs.targets {
                for (kind, pts) in [("fixed h", &r.fixed), ("adaptive", &r.adaptive)] {
                    let v: Vec<(f64, f64, f64, f64)> = pts
                        .iter()
                        .filter(|p| p.scheme == name)
                        .filter_map(|p| p.stat(o).map(|st| (if evals { p.drift_evals } else { p.seconds_median }, st.error, st.ci_low, st.ci_high)))
                        .collect();
                    if !v.is_empty() {
                        series.push(Series { label: format!("{name} {kind}: {}", o.name()), points: v });
                    }
                }
            }
        }
        plot::loglog(
            &out.join(file),
            &LogLog {
                title: format!("work-precision: {} (first-hit observables)", sc.spec.name),
                x_label: x_label.into(),
                y_label: "relative error vs reference (bars: 95% t-CI)".into(),
                series,
                slopes: Vec::new(),
            },
        )?;
    }
    let meta = serde_json::json!({
        "command": "work-precision",
        "scene": file.display().to_string(),
        "scene_name": sc.spec.name,
        "config": r.config,
        "reference": r.reference,
        "error": "relative: |q_h - q_ref| / |q_ref| per path, mean over paths, Student t 95 % interval",
        "seconds": "CPU time of the worker thread per path (one timed run per path), median and IQR over the paths",
        "same_paths": "every run of path p (fixed, adaptive, reference) draws from one exact Brownian tree",
        "notes": r.notes,
        "run": report::run_facts(start.elapsed().as_secs_f64()),
    });
    report::write_json(out.join("meta.json"), &meta)?;
    println!("{} (first-hit observables, {} paths, against {}):", sc.spec.name, cfg.runs.paths, r.reference.description);
    println!(
        "  reference check |q(h_ref) - q(h_ref/2)|/|q|: {}",
        r.reference.check.iter().map(|(o, v)| format!("{} {v:.2e}", o.name())).collect::<Vec<_>>().join(", ")
    );
    for p in r.fixed.iter().chain(&r.adaptive) {
        let what = match p.stepping {
            Stepping::Fixed(h) => format!("h {h:.2e} s"),
            Stepping::Adaptive(t) => format!("tol {t:.1e}"),
        };
        let errs = p.stats.iter().map(|s| format!("{} {:.2e} ± {:.1e}", s.observable.name(), s.error, s.ci_high - s.error)).collect::<Vec<_>>().join(", ");
        println!("  {:<16} {:<14} {errs}; {:.0} drift evals, {:.2} s CPU per path{}", p.scheme, what, p.drift_evals, p.seconds_median, if p.failed > 0 { format!(", {} paths failed", p.failed) } else { String::new() });
    }
    for n in &r.notes {
        eprintln!("note: {n}");
    }
    println!("wrote {}", out.join("work_precision.csv").display());
    Ok(())
}
