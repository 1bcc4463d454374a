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
    /// A jet scene (not yet supported: the jet's events inside adaptive steps come later).
    #[arg(long)]
    scene: Option<PathBuf>,
    /// Scheme (see `jetsde list`).
    #[arg(long)]
    scheme: String,
    /// Target error E: the recommended step's error must have a 95 % CI upper end ≤ E.
    #[arg(long)]
    tol: f64,
    /// strong (pathwise error against the exact or a fine reference on the same path) or weak
    /// (error of an exact moment).
    #[arg(long, value_enum, default_value_t = Kind::Strong)]
    kind: Kind,
    /// The controlled quantity: strong `norm` (default) or a component `x0`, `x1`, …; weak a
    /// target name such as `E[x0^2]` (see `jetsde list`), or `all` (default).
    #[arg(long)]
    observable: Option<String>,
    /// Paths per error estimate.
    #[arg(long, default_value_t = 1000)]
    paths: usize,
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
        return Err(Error::invalid(
            "--scene",
            scene.display(),
            "time-step selection for jet scenes is not available yet (the jet's events inside adaptive steps \
             are a later part); use a catalogue problem with --problem, or `jetsde run --dt` to try steps by hand",
        ));
    }
    let name = a.problem.as_deref().unwrap_or_default();
    let scheme = SchemeName::parse(&a.scheme)?;
    let kind = match a.kind {
        Kind::Strong => DtKind::Strong,
        Kind::Weak => DtKind::Weak,
    };
    let mut cfg = DtConfig::new(scheme, a.tol);
    cfg.kind = kind;
    cfg.observable = Observable::parse(kind, a.observable.as_deref())?;
    cfg.paths = a.paths;
    cfg.seed = a.seed;
    cfg.n_max = a.n_max;
    cfg.search_adaptive = !a.no_adaptive;
    cfg.adaptive = AdaptiveConfig {
        estimator: Estimator::parse(&a.estimator)?,
        ..AdaptiveConfig::default()
    };
    // Check the problem name before creating anything on disk.
    crate::catalogue::problem(name)?;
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
        a.tol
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
    let problem = crate::catalogue::problem(&c.problem)?;
    let schemes = parse_schemes(&c.schemes)?;
    if schemes.is_empty() {
        return Err(Error::invalid("--schemes", "", "name at least one scheme"));
    }
    let steps = c.steps.clone().unwrap_or_else(|| problem.info().default_steps.to_vec());
    let mut cfg = AdaptiveWpConfig::new(schemes.clone(), steps.clone(), tols.to_vec(), c.paths, c.seed);
    cfg.adaptive.estimator = Estimator::parse(estimator)?;
    cfg.timing_paths = timing_paths.min(c.paths);
    cfg.repeats = repeats;
    make_dir(&c.out)?;
    let r = study::with_problem(&c.problem, Wp(&cfg))??;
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
        "paths": c.paths,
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
    /// Error estimator of --adaptive: auto (embedded for platen15, sra1, sra3; else step
    /// doubling), embedded, doubling.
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
            a.resolve(&cfg.scheme)?;
            cfg.adaptive = Some(a);
        }
        Ok(())
    }
}
