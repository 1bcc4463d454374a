//! `jetsde dt` (time-step selection) and the adaptive half of `jetsde work-precision`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use super::{Common, Kind, make_dir, parse_schemes};
use crate::catalogue::TestProblem;
use crate::error::{Error, Result};
use crate::report;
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
    crate::report::dt::dt(&a.out, &r)?;
    report::dt::dt_meta(&a.out, &r, start.elapsed().as_secs_f64())?;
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


/// `jetsde work-precision --adaptive`: fixed steps and adaptive tolerances on the same paths.
pub(super) fn adaptive_work_precision(c: &Common, tols: &[f64], estimator: &str, timing_paths: usize, repeats: usize) -> Result<()> {
    let start = Instant::now();
    let problem = crate::study::problem(c.problem()?)?;
    let schemes = parse_schemes(&c.schemes)?;
    let steps = c.steps.clone().unwrap_or_else(|| problem.info().default_steps.to_vec());
    // The checks of the fixed-step study (they ran before this branch when the command line
    // still did them itself).
    crate::report::convergence::check(&*problem, &schemes, &steps, c.paths())?;
    let mut cfg = AdaptiveWpConfig::new(schemes.clone(), steps.clone(), tols.to_vec(), c.paths(), c.seed);
    cfg.adaptive.estimator = Estimator::parse(estimator)?;
    cfg.timing_paths = timing_paths.min(c.paths());
    cfg.repeats = repeats;
    make_dir(&c.out)?;
    let r = study::with_problem(c.problem()?, Wp(&cfg))??;
    let out = &c.out;
    crate::report::dt::adaptive_wp(out, &r, &schemes, cfg.timing_paths)?;
    report::dt::adaptive_wp_meta(out, &r, &cfg, estimator, start.elapsed().as_secs_f64())?;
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
    #[arg(long, requires = "adaptive", allow_hyphen_values = true)]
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

use crate::report::dt::step_value;
use crate::study::jet::dt::{self as jdt, JetDtConfig, JetPoint, JetRuns, JetWp, JetWpConfig, Stepping};
use crate::jet::run::JetAdaptive;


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
    crate::report::dt::scene_dt(&a.out, &r)?;
    report::dt::scene_dt_meta(&a.out, &r, &file.display().to_string(), &sc, start.elapsed().as_secs_f64())?;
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
    crate::report::dt::scene_wp(out, &r, &schemes, !tols.is_empty(), &sc.spec.name)?;
    report::dt::scene_wp_meta(out, &r, &file.display().to_string(), &sc, start.elapsed().as_secs_f64())?;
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
