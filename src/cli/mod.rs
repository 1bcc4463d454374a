//! The `jetsde` command line.

mod dt;
mod import;
mod print;
mod slurm;
mod stability;

use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::{Parser, Subcommand, ValueEnum};

use crate::study::Problem;
use crate::error::{Error, Result};
use crate::report;
use crate::report::convergence::{ConvergenceKind, ConvergencePlan, WorkPrecisionPlan};
use crate::scheme::SchemeName;
use crate::study::{self, Progress};

use print::{list, print_fits, print_stationary, scene_show};

/// jetsde: SDE schemes, convergence and work–precision studies, built around the 3-D
/// electrospinning jet model.
///
/// Run with no arguments to do the showcase study (strong convergence of every scheme on
/// OU, a nonlinear additive problem and GBM) into ./jetsde-out. Start with `jetsde list`,
/// then e.g. `jetsde convergence --problem ou --schemes em,sra1 --out out/ou`; the jet:
/// `jetsde scene show experiments/scenes/paper-case-2.toml`, `jetsde run SCENE --out DIR`.
#[derive(Debug, Parser)]
#[command(name = "jetsde", version, about, long_about)]
pub struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// Worker threads (default: all cores): ensembles run trajectories side by side; a single run draws the next step's noise and, from 100 points, half of each Coulomb sum on a second thread (use 1 on a busy machine). Results do not depend on it.
    #[arg(long, global = true, allow_negative_numbers = true)]
    threads: Option<usize>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// List the catalogue problems and the schemes with their metadata.
    List,
    /// Strong or weak convergence study: errors with 95 % CIs and fitted orders.
    ///
    /// Writes DIR/convergence.csv, DIR/orders.csv, DIR/convergence.svg and DIR/meta.json
    /// (weak studies also DIR/weak_differences.csv: coupled differences between neighbouring
    /// levels on the same paths, whose fits appear in orders.csv as "<target> coupled").
    /// Strong errors are E|X_h(T) - X_ref(T)| on the same exact Brownian path at every level;
    /// weak errors are |E f(X_h(T)) - E f(X(T))| against exact moments, with the Monte-Carlo
    /// half-width reported separately from the bias.
    /// Example: jetsde convergence --problem ou --schemes em,sra1 --kind strong --out out/ou
    Convergence(ConvArgs),
    /// Work–precision: error (with CI) against run time per path and drift evaluations.
    ///
    /// Writes DIR/work_precision.csv, DIR/work_precision.svg and DIR/meta.json. With
    /// --adaptive also the adaptive runs at each of --tols, on the same paths (they bridge
    /// inside the fixed runs' Brownian tree): DIR/work_precision_adaptive.csv,
    /// DIR/calibration.csv (error against tol), and fixed and adaptive on one figure against
    /// run time (DIR/work_precision.svg) and against drift evaluations
    /// (DIR/work_precision_evals.svg).
    /// With --scene FILE (a jet) instead of --problem: the relative error of t_first and
    /// λ(t_first) against one reference on the same paths, fixed steps --dts (seconds) and
    /// --adaptive --tols, CPU seconds per path and drift evaluations (same file names; every
    /// run in DIR/work_precision_paths.csv).
    /// Example: jetsde work-precision --problem double-well --schemes sra1,em --adaptive --tols 1e-2,1e-3,1e-4 --out out/wp
    WorkPrecision(WpArgs),
    /// Time-step selection: the largest fixed step whose error meets --tol with 95 %
    /// confidence (CI upper end ≤ tol; a ladder of h, then refined), the adaptive tolerance
    /// that gives the same error, and the drift evaluations of each.
    ///
    /// Writes DIR/dt.csv (scheme,h_recommended,steps,error,ci_low,ci_high,target,adaptive_tol,
    /// adaptive_error,adaptive_ci_high,drift_evals_fixed,drift_evals_adaptive,...),
    /// DIR/dt_levels.csv, DIR/dt_adaptive.csv, DIR/dt.svg (error against h, the chosen point
    /// marked) and DIR/meta.json.
    /// With --scene FILE (a jet): the relative error of t_first and λ(t_first) against a fine
    /// fixed-step reference on the same Brownian tree path, over a ladder --dts, one dt.csv
    /// row per observable (error_kind = relative), every run in DIR/dt_paths.csv; --verify N
    /// re-tests the recommended step and the chosen tolerance on N independent paths.
    /// Example: jetsde dt --problem ou --scheme em --tol 1e-2 --out out/dt
    /// Example: jetsde dt --scene experiments/scenes/paper-case-2.toml --scheme legacy-jetspin --adaptive-scheme sra3 --tol t_first=5e-4,lambda=1e-2 --dts 2e-7,1e-7,5e-8 --reference-dt 1.25e-8 --paths 8 --verify 6 --out out/dt-case2
    Dt(dt::DtArgs),
    /// Run one jet trajectory of a scene (see experiments/scenes/).
    ///
    /// Writes DIR/timeseries.csv (flushed as the run goes), DIR/result.json (first hit, final
    /// observables, stationary means, nozzle phase), DIR/meta.json and the final snapshot as
    /// DIR/final.xyz (VMD) and DIR/final.vtk (ParaView polyline). The scene's [outputs] add
    /// the late observables after t_first + after_first_hit_s (stationary.csv, profiles.csv,
    /// density.csv/.vtk, deposition.csv, fibre_radius.csv and SVGs) and
    /// DIR/snapshots/frame_NNNNNN.{xyz,vtk} every [outputs.snapshots] every_s. With
    /// [outputs.impacts], DIR/impacts.csv has a row per collector contact and removal.
    Run {
        /// Scene file (TOML).
        scene: PathBuf,
        /// Scheme: any explicit or splitting scheme `jetsde list` shows, or one of the jet's own
        /// (legacy-jetspin, imex[:θ], imex-faer[:θ]); heun is heun-weak2.
        #[arg(long)]
        scheme: Option<String>,
        /// Time step in seconds (default: the scene's run.dt_s).
        // Hyphen values reach the range checks, which say what is valid (clap would take
        // `-1e-8` for the flags `-1`, `-e`, …); the same on the other numeric flags.
        #[arg(long, allow_hyphen_values = true)]
        dt: Option<f64>,
        /// first-hit, or an end time in seconds (default: the scene's run.until).
        #[arg(long, allow_hyphen_values = true)]
        until: Option<String>,
        /// Seed (default: the scene's run.seed).
        #[arg(long, allow_negative_numbers = true)]
        seed: Option<u64>,
        /// Time-series interval in seconds.
        #[arg(long, default_value_t = 1e-4, allow_hyphen_values = true)]
        print_every: f64,
        #[command(flatten)]
        stepping: dt::JetStepArgs,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
    },
    /// Run an ensemble of independent trajectories of a scene (in parallel): to their first
    /// hit of the collector (the paper's Table 2), or to an end time with the late
    /// observables of the scene's [outputs] (Table 3, profiles, density, deposition, fibre
    /// radius) merged over the trajectories.
    ///
    /// Writes DIR/first_hit.csv (trajectory,t_first,v_jet,lambda,tortuosity,y,z,phase,v_jet_x,
    /// t_any, a row the moment each trajectory hits: t_first is the leading bead's contact,
    /// as the paper defines it; t_any the first contact of any bead), DIR/summary.csv (observable,unit,mean,sd,se,
    /// trajectories,samples: first-hit rows with the SD between trajectories; stationary rows
    /// with the SD of all samples pooled, the paper's "standard deviation of distribution"),
    /// DIR/stationary_trajectories.csv, the merged late-observable files and DIR/meta.json.
    /// With [outputs.impacts], DIR/impacts/trajectory_NNNN.csv has each trajectory's
    /// collector contacts and removals, a row per event as it happens.
    Ensemble {
        /// Scene file (TOML).
        scene: PathBuf,
        /// Number of trajectories (trajectory i always sees the noise of global index i).
        #[arg(long, allow_negative_numbers = true)]
        trajectories: u64,
        /// Scheme (default: the scene's run.scheme, else legacy-jetspin).
        #[arg(long)]
        scheme: Option<String>,
        /// Time step in seconds (default: the scene's run.dt_s).
        // Hyphen values reach the range checks, which say what is valid (clap would take
        // `-1e-8` for the flags `-1`, `-e`, …); the same on the other numeric flags.
        #[arg(long, allow_hyphen_values = true)]
        dt: Option<f64>,
        /// first-hit (Table 2), or an end time in seconds: every trajectory runs to it and
        /// the scene's [outputs] late observables (stationary Θ, λ, Λ of Table 3, profiles,
        /// density, deposition, fibre radius) are merged over the ensemble.
        #[arg(long, default_value = "first-hit", allow_hyphen_values = true)]
        until: String,
        /// Seed (default: the scene's run.seed).
        #[arg(long, allow_negative_numbers = true)]
        seed: Option<u64>,
        #[command(flatten)]
        stepping: dt::JetStepArgs,
        /// Also write each trajectory's time series (DIR/series/trajectory_NNNN.csv, the
        /// columns of `jetsde run`'s timeseries.csv) and their mean and SD at every print time
        /// (DIR/mean_series.csv: <λ(t)>, <Λ(t)>, <υ(t)> of the leading bead, the paper's
        /// Figs. 3 and 4).
        #[arg(long)]
        series: bool,
        /// Time-series interval in seconds with --series.
        #[arg(long, default_value_t = 1e-4, requires = "series", allow_hyphen_values = true)]
        print_every: f64,
        /// Run only shard I of N (I/N, I from 0): the trajectories i with i mod N = I, with
        /// the noise they have in the unsharded run. DIR gets their first_hit.csv,
        /// stationary_trajectories.csv, series and impacts, each trajectory's record
        /// (DIR/records/) and meta.json; `jetsde merge` makes the unsharded run's files from
        /// all N shards. Run again into the same DIR, a shard skips the trajectories it finished.
        #[arg(long)]
        shard: Option<String>,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
    },
    /// Merge the shards of a sharded `ensemble` or `sweep` (run with --shard I/N) into the
    /// files one unsharded run writes (byte for byte; DIR/meta.json lists the shards).
    ///
    /// Refuses shards of different scenes, versions, seeds, configurations or N, and a set
    /// with a shard missing or given twice, naming the directory and what differs.
    /// Example: jetsde merge out/shard-0 out/shard-1 --out out/merged
    Merge {
        /// Shard directories (one per shard, in any order).
        #[arg(required = true)]
        shards: Vec<PathBuf>,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
    },
    /// Ensembles over a grid (or list) of scene parameters: one ensemble per point.
    ///
    /// The sweep file (TOML) names a base scene, the swept dotted scene keys and their values
    /// ([[grid]] key/values, mode = "product" or "zip"; or keys = [...] and points = [[...]]),
    /// the trajectories per point, until, observables and optionally scheme, dt and seed.
    /// Writes DIR/sweep.csv (point, the swept keys, observable, unit, mean, sd, se, ci_low,
    /// ci_high, trajectories; 95 % intervals), DIR/points/point_NNN/ (each point's ensemble
    /// files), DIR/sweep_<observable>.svg (against the first key, a curve per value of the
    /// others) and DIR/meta.json. Run again into the same DIR, finished points are reused.
    /// Example: jetsde sweep experiments/sweeps/potential-flow.toml --out out/sweep
    Sweep {
        /// Sweep file (TOML).
        sweep: PathBuf,
        /// Run only shard I of N: the trajectories of global index point·trajectories + i
        /// with index mod N = I (`jetsde merge` makes the unsharded sweep's files).
        #[arg(long)]
        shard: Option<String>,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
    },
    /// Write Slurm batch scripts for a sharded ensemble (SCENE --trajectories T) or sweep
    /// (SWEEP.toml): DIR/array.sbatch (a job array, one shard per task, --cpus-per-task
    /// threads each), DIR/merge.sbatch (`jetsde merge` of the shards into DIR/merged) and
    /// DIR/submit.sh, which submits the array and the merge with --dependency=afterok.
    /// Example: jetsde slurm experiments/sweeps/potential-flow.toml --shards 16 --cpus-per-task 4 --time 04:00:00 --out runs/pf
    Slurm(slurm::SlurmArgs),
    /// Inspect scene files.
    Scene {
        #[command(subcommand)]
        action: SceneCmd,
    },
    /// Convert a JETSPIN input file (CGS units, keyword format) into a scene file (SI TOML).
    ///
    /// The mapping decisions are written as comments at the top of the scene. Unknown keywords
    /// are errors naming the line; physics jetsde does not model and JETSPIN's developer-only
    /// options are refused by name.
    /// Example: jetsde import-jetspin ../shared/jetspin/input-4/input.dat -o case.toml
    ImportJetspin {
        /// JETSPIN input file (e.g. input.dat).
        input: PathBuf,
        /// Scene file to write.
        #[arg(short = 'o', long)]
        out: PathBuf,
        /// Convention set: jetspin-1.20 (the paper's), jetspin-1.21, physical. The input does
        /// not say which JETSPIN version it was written for.
        #[arg(long, default_value = "jetspin-1.20")]
        conventions: String,
        /// Scene name (default: the file stem, or the directory's name for input.dat).
        #[arg(long)]
        name: Option<String>,
        /// Import inputs that use multiple time stepping, dynamic refinement or a 1-D Coulomb
        /// cutoff below h, dropping them (noted in the scene); refused otherwise.
        #[arg(long)]
        drop_unsupported: bool,
    },
    /// Mean-square stability regions and stiff-OU stationary variances of every scheme,
    /// measured by simulation and set against the closed forms.
    ///
    /// Writes DIR/ms_region.csv (scheme,lambda_h,mu2_h,measured_stable,analytic_stable,
    /// er2_measured,er2_se,er2_analytic,decided: one row per grid point), one
    /// DIR/ms_region_<scheme>.svg per scheme, DIR/ou_variance.csv (scheme,lambda_h,
    /// ratio_measured,ci_low,ci_high,ratio_analytic,diverged,...), DIR/ou_variance.svg and
    /// DIR/meta.json. The default grid runs in well under a minute on 2 cores.
    /// Example: jetsde stability --out out/stability
    Stability(stability::StabilityArgs),
    /// The showcase study that `jetsde` with no arguments runs.
    Showcase {
        /// Output directory.
        #[arg(long, default_value = "jetsde-out")]
        out: PathBuf,
        /// Paths per study.
        #[arg(long, default_value_t = 1000)]
        paths: usize,
        /// Seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
}

#[derive(Debug, Subcommand)]
enum SceneCmd {
    /// Print a scene's parameters, derived quantities, conventions and terms.
    Show {
        /// Scene file.
        scene: PathBuf,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Kind {
    Strong,
    Weak,
}

#[derive(Debug, clap::Args)]
struct Common {
    /// Catalogue problem (see `jetsde list`); work-precision takes --scene instead for a jet.
    #[arg(long)]
    problem: Option<String>,
    /// Comma-separated schemes (see `jetsde list`), e.g. em,milstein,platen15.
    #[arg(long, value_delimiter = ',', required = true)]
    schemes: Vec<String>,
    /// Comma-separated step counts n (h = T/n); default: the problem's ladder.
    #[arg(long, value_delimiter = ',')]
    steps: Option<Vec<u64>>,
    /// Number of paths [default: 1000; 8 with work-precision --scene].
    #[arg(long)]
    paths: Option<usize>,
    /// Seed; trajectory i of a seed always sees the same Brownian path.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output directory (created if missing).
    #[arg(long)]
    out: PathBuf,
}

impl Common {
    /// The catalogue problem's name (clap requires it unless a scene is given).
    fn problem(&self) -> Result<&str> {
        self.problem.as_deref().ok_or_else(|| Error::invalid("--problem", "missing", "name a catalogue problem (see `jetsde list`)"))
    }

    fn paths(&self) -> usize {
        self.paths.unwrap_or(1000)
    }
}

#[derive(Debug, clap::Args)]
struct ConvArgs {
    #[command(flatten)]
    common: Common,
    /// strong (pathwise error) or weak (error of exact moments).
    #[arg(long, value_enum, default_value_t = Kind::Strong)]
    kind: Kind,
    /// Reference scheme for problems without a pathwise exact solution.
    #[arg(long)]
    reference: Option<String>,
    /// Choose the number of paths for this 95 % CI half-width of the finest-level error
    /// (relative to that error), from a pilot of 100 paths; overrides --paths.
    #[arg(long)]
    ci_rel: Option<f64>,
}

#[derive(Debug, clap::Args)]
struct WpArgs {
    #[command(flatten)]
    common: Common,
    /// Paths per timed run (the first paths of the error study).
    #[arg(long, default_value_t = 200)]
    timing_paths: usize,
    /// Timed repetitions (median and IQR are reported).
    #[arg(long, default_value_t = 5)]
    repeats: usize,
    /// Also run adaptively (PI control) at each of --tols, on the same paths.
    #[arg(long)]
    adaptive: bool,
    /// Comma-separated adaptive tolerances (atol = rtol = tol).
    #[arg(long, value_delimiter = ',', requires = "adaptive", default_value = "1e-1,1e-2,1e-3,1e-4")]
    tols: Vec<f64>,
    /// Error estimator of the adaptive runs: auto, embedded, doubling.
    #[arg(long, default_value = "auto", requires = "adaptive")]
    estimator: String,
    /// A jet scene instead of --problem: the relative strong error of the first-hit
    /// observables against a fine fixed-step reference on the same exact Brownian tree path
    /// (see `jetsde dt --scene`); --schemes may name jet schemes (legacy-jetspin, imex, …).
    #[arg(long, conflicts_with = "problem")]
    scene: Option<PathBuf>,
    /// --scene: fixed steps in seconds (instead of --steps).
    #[arg(long, value_delimiter = ',', default_value = "8e-7,4e-7,2e-7,1e-7")]
    dts: Vec<f64>,
    /// --scene: observables, t_first, lambda or t_first,lambda (default both).
    #[arg(long)]
    observable: Option<String>,
    /// --scene: reference scheme [default: the first of --schemes].
    #[arg(long)]
    reference: Option<String>,
    /// --scene: reference step in seconds [default: the finest --dts / 4].
    #[arg(long)]
    reference_dt: Option<f64>,
    /// --scene: paths on which the reference is also run at half its step.
    #[arg(long, default_value_t = 2)]
    reference_check_paths: usize,
    /// --scene: lattice cell of the Brownian tree in seconds [default: the coarsest dyadic
    /// cell ≤ 1e-9 s on which every fixed step lands].
    #[arg(long)]
    tree_cell: Option<f64>,
    /// --scene: a path that has not hit the collector by this time (s) fails.
    #[arg(long, default_value_t = 1.0)]
    max_time: f64,
}

/// Entry point of the binary.
pub fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    if let Some(n) = cli.threads {
        if n == 0 {
            eprintln!("error: {}", Error::invalid("--threads", 0, "must be at least 1 (worker threads; omit it for all cores)"));
            return std::process::ExitCode::from(2);
        }
        if let Err(e) = rayon::ThreadPoolBuilder::new().num_threads(n).build_global() {
            eprintln!("error: cannot start {n} threads: {e}");
            return std::process::ExitCode::from(2);
        }
    }
    let res = match cli.command {
        None => showcase(Path::new("jetsde-out"), 1000, 1),
        Some(Command::Showcase { out, paths, seed }) => showcase(&out, paths, seed),
        Some(Command::List) => {
            list();
            Ok(())
        }
        Some(Command::Convergence(a)) => convergence(&a).map(|_| ()),
        Some(Command::WorkPrecision(a)) => work_precision(&a),
        Some(Command::Dt(a)) => dt::run(&a),
        Some(Command::Stability(a)) => stability::run(&a),
        Some(Command::Run { scene, scheme, dt, until, seed, print_every, stepping, out }) => {
            run_scene(&scene, scheme.as_deref(), dt, until.as_deref(), seed, print_every, &stepping, &out)
        }
        Some(Command::Scene { action: SceneCmd::Show { scene } }) => scene_show(&scene),
        Some(Command::ImportJetspin { input, out, conventions, name, drop_unsupported }) => {
            import::import_jetspin(&input, &out, &conventions, name.as_deref(), drop_unsupported)
        }
        Some(Command::Ensemble { scene, trajectories, scheme, dt, until, seed, stepping, series, print_every, shard, out }) => {
            let series = series.then_some(print_every);
            ensemble(&scene, trajectories, scheme.as_deref(), dt, &until, seed, &stepping, series, shard.as_deref(), &out)
        }
        Some(Command::Slurm(a)) => slurm::run(&a),
        Some(Command::Sweep { sweep, shard, out }) => sweep_cmd(&sweep, shard.as_deref(), &out),
        Some(Command::Merge { shards, out }) => report::merge::merge(&shards, &out).map(|m| println!("{m}")),
    };
    match res {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn parse_schemes(names: &[String]) -> Result<Vec<SchemeName>> {
    names.iter().filter(|s| !s.trim().is_empty()).map(|s| SchemeName::parse(s)).collect()
}

/// Create the `--out` directory (every caller passes its `--out`).
fn make_dir(dir: &Path) -> Result<()> {
    crate::output::create_out_dir(dir)
}

/// The catalogue problem, schemes and steps of `c` (checked against each other by the study).
fn setup(c: &Common) -> Result<(Box<dyn Problem>, Vec<SchemeName>, Vec<u64>)> {
    let problem = crate::study::problem(c.problem()?)?;
    let schemes = parse_schemes(&c.schemes)?;
    let steps = c.steps.clone().unwrap_or_else(|| problem.info().default_steps.to_vec());
    Ok((problem, schemes, steps))
}

/// `jetsde convergence`. Returns the fitted orders.
fn convergence(a: &ConvArgs) -> Result<Vec<study::OrderFit>> {
    let (problem, schemes, steps) = setup(&a.common)?;
    let plan = ConvergencePlan {
        kind: match a.kind {
            Kind::Strong => ConvergenceKind::Strong,
            Kind::Weak => ConvergenceKind::Weak,
        },
        schemes,
        steps,
        paths: a.common.paths(),
        seed: a.common.seed,
        reference: a.reference.as_deref().map(SchemeName::parse).transpose()?,
        ci_rel: a.ci_rel,
        out: a.common.out.clone(),
    };
    let fits = report::convergence::convergence(&*problem, &plan)?;
    print_fits(&problem.info().name, &fits);
    Ok(fits)
}

/// `jetsde work-precision`.
fn work_precision(a: &WpArgs) -> Result<()> {
    if let Some(scene) = &a.scene {
        if a.common.steps.is_some() {
            return Err(Error::invalid("--steps", "given", "with --scene give fixed steps in seconds with --dts"));
        }
        let tols: &[f64] = if a.adaptive { &a.tols } else { &[] };
        let c = &a.common;
        return dt::scene_work_precision(
            scene,
            &c.schemes,
            &a.dts,
            tols,
            a.observable.as_deref(),
            c.paths.unwrap_or(8),
            c.seed,
            a.reference.as_deref(),
            a.reference_dt,
            a.reference_check_paths,
            a.tree_cell,
            a.max_time,
            &a.estimator,
            &c.out,
        );
    }
    if a.adaptive {
        return dt::adaptive_work_precision(&a.common, &a.tols, &a.estimator, a.timing_paths, a.repeats);
    }
    let (problem, schemes, steps) = setup(&a.common)?;
    let plan = WorkPrecisionPlan {
        schemes,
        steps,
        paths: a.common.paths(),
        seed: a.common.seed,
        timing_paths: a.timing_paths,
        repeats: a.repeats,
        out: a.common.out.clone(),
    };
    report::convergence::work_precision(&*problem, &plan)?;
    println!("{}: wrote {}", problem.info().name, plan.out.join("work_precision.csv").display());
    Ok(())
}


/// The showcase: strong convergence on OU (all additive schemes), the double well (order 1.5
/// visible) and GBM (em, milstein, platen15).
fn showcase(out: &Path, paths: usize, seed: u64) -> Result<()> {
    let runs: [(&str, &[&str]); 3] = [
        ("ou", &["em", "milstein", "platen15", "sra1", "sra3", "heun-weak2"]),
        ("double-well", &["em", "platen15", "sra1", "sra3"]),
        ("gbm", &["em", "milstein", "platen15"]),
    ];
    println!("jetsde showcase: strong convergence, {paths} paths, seed {seed}, output in {}", out.display());
    for (problem, schemes) in runs {
        let a = ConvArgs {
            common: Common {
                problem: Some(problem.into()),
                schemes: schemes.iter().map(|s| s.to_string()).collect(),
                steps: None,
                paths: Some(paths),
                seed,
                out: out.join(problem),
            },
            kind: Kind::Strong,
            reference: None,
            ci_rel: None,
        };
        convergence(&a)?;
    }
    println!("figures: {}/*/convergence.svg", out.display());
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn run_scene(
    scene: &Path,
    scheme: Option<&str>,
    dt: Option<f64>,
    until: Option<&str>,
    seed: Option<u64>,
    print_every: f64,
    stepping: &dt::JetStepArgs,
    out: &Path,
) -> Result<()> {
    use crate::jet::{run, scene::Scene};
    let start = Instant::now();
    let sc = Scene::load(scene)?;
    let mut cfg = run::RunConfig::from_scene(&sc, scheme, dt, until, seed)?;
    stepping.apply(&mut cfg)?;
    if !(print_every > 0.0 && print_every.is_finite()) {
        return Err(Error::invalid("--print-every", print_every, "must be a positive, finite time in seconds"));
    }
    cfg.print_every = print_every;
    make_dir(out)?;
    // A finished run writes result.json, a failed one error.json: neither may be left over from
    // an earlier run into the same directory.
    for f in ["result.json", "error.json"] {
        crate::output::remove_stale(&out.join(f))?;
    }
    let end = match cfg.stop {
        run::Stop::FirstHit { max_time } => max_time,
        run::Stop::Time(t) => t,
    };
    let pb = Progress::bar((end / print_every).round() as u64, format!("{} ({})", sc.spec.name, cfg.scheme));
    let res = run::run(&sc, &cfg, Some(out), &|_t| pb.inc(1));
    pb.finish();
    let res = match res {
        Ok(r) => r,
        Err(e) => {
            // A divergence is diagnosed by a guarded re-run of the same path (the largest force
            // at the bead, a stable step); what the run wrote stays, beside error.json.
            let e = if matches!(e, Error::NonFinite { .. }) {
                eprintln!("diagnosing the divergence (re-running the same path under the stability guard) ...");
                crate::study::jet::diagnose::diagnose_failure(&sc, &cfg, e)
            } else {
                e
            };
            report::jet::error_file(out, &e)?;
            return Err(e);
        }
    };
    report::jet::run_files(out, &scene.display().to_string(), &sc, &cfg, &res, start.elapsed().as_secs_f64())?;
    match &res.first_hit {
        Some(f) => println!(
            "{}: t_first = {:.6e} s, v_jet = {:.3} m/s, lambda = {:.4} m, tortuosity = {:.3}; {} steps",
            sc.spec.name, f.t_first, f.v_jet, f.lambda, f.tortuosity, res.steps
        ),
        None => println!(
            "{}: t = {:.4e} s, n = {}, lambda = {:.4} m; {} steps",
            sc.spec.name, res.last.t, res.last.n, res.last.lambda, res.steps
        ),
    }
    if let Some(late) = &res.late {
        print_stationary(late);
    }
    Ok(())
}


#[allow(clippy::too_many_arguments)]
fn ensemble(scene: &Path, trajectories: u64, scheme: Option<&str>, dt: Option<f64>, until: &str, seed: Option<u64>, stepping: &dt::JetStepArgs, series: Option<f64>, shard: Option<&str>, out: &Path) -> Result<()> {
    use crate::jet::{run, scene::Scene};
    let start = Instant::now();
    if trajectories == 0 {
        return Err(Error::invalid("--trajectories", 0, "need at least 1"));
    }
    let shard = study::shard::parse_flag(shard)?;
    let sc = Scene::load(scene)?;
    let mut cfg = run::RunConfig::from_scene(&sc, scheme, dt, Some(until), seed)?;
    stepping.apply(&mut cfg)?;
    // A first-hit ensemble never opens the late window; that is the point of it, no note.
    if sc.spec.outputs.as_ref().is_some_and(|o| o.snapshots.is_some()) {
        eprintln!("note: [outputs.snapshots] is written by `jetsde run` only, not per ensemble trajectory");
    }
    if let Some(p) = series {
        if !(p > 0.0 && p.is_finite()) {
            return Err(Error::invalid("--print-every", p, "must be a positive interval in seconds"));
        }
        cfg.print_every = p;
    }
    make_dir(out)?;
    let opts = crate::study::jet::ensemble::EnsembleOutputs { series: series.is_some() };
    if let Some(shard) = shard {
        use crate::study::jet::ensemble::{ShardPlan, ensemble_shard, identity};
        // A meta.json left by an earlier run must not mark this shard finished before it is.
        crate::output::remove_stale(&out.join("meta.json"))?;
        let plan = ShardPlan { shard, offset: 0, identity: identity(&sc, &cfg, trajectories, series).1 };
        let mine = plan.trajectories(trajectories).len() as u64;
        let pb = Progress::bar(mine, format!("{} shard {shard}", sc.spec.name));
        let res = ensemble_shard(&sc, &cfg, trajectories, out, opts, &plan, &|| pb.inc(1));
        pb.finish();
        let records = res?;
        report::jet::ensemble_meta(out, &scene.display().to_string(), &sc, &cfg, until, trajectories, series, Some(shard), start.elapsed().as_secs_f64())?;
        let hits = records.iter().filter(|r| r.hit.is_some()).count();
        println!("{}: shard {shard}: {mine} of {trajectories} trajectories ({hits} hit the collector) in {}; `jetsde merge` the {} shards", sc.spec.name, out.display(), shard.count);
        return Ok(());
    }
    let pb = Progress::bar(trajectories, format!("{} x{}", sc.spec.name, trajectories));
    let res = crate::study::jet::ensemble::ensemble_with(&sc, &cfg, trajectories, out, opts, &|| pb.inc(1));
    pb.finish();
    let res = res?;
    report::jet::ensemble_meta(out, &scene.display().to_string(), &sc, &cfg, until, trajectories, series, None, start.elapsed().as_secs_f64())?;
    let hits = &res.hits;
    let col = |f: fn(&run::FirstHit) -> f64| run::mean_sd(&hits.iter().map(|h| f(&h.1)).collect::<Vec<_>>());
    let (t, v, l, q) = (col(|f| f.t_first), col(|f| f.v_jet), col(|f| f.lambda), col(|f| f.tortuosity));
    // Adaptive runs leave `dt` unused: name their tolerance instead.
    let steps = match &cfg.adaptive {
        Some(a) => format!("adaptive, tol = {:e}", a.tol),
        None => format!("dt = {:e} s", cfg.dt),
    };
    println!("{} ({} trajectories, {} hit the collector, {}, {steps}):", sc.spec.name, trajectories, hits.len(), cfg.scheme);
    println!("  t_first = {:.4e} ± {:.1e} s   v_jet = {:.2} ± {:.2} m/s   lambda = {:.1} ± {:.1} cm   Lambda = {:.2} ± {:.2}",
        t.mean, t.sd, v.mean, v.sd, 100.0 * l.mean, 100.0 * l.sd, q.mean, q.sd);
    if let Some(late) = &res.late {
        print_stationary(late);
    }
    Ok(())
}


/// `jetsde sweep`.
fn sweep_cmd(file: &Path, shard: Option<&str>, out: &Path) -> Result<()> {
    let shard = study::shard::parse_flag(shard)?;
    let sw = report::sweep::Sweep::load(file)?;
    println!("{}", report::sweep::run(&sw, out, shard)?);
    Ok(())
}
