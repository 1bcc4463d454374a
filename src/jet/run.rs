//! Running a jet: the run options ([`RunConfig`], [`JetPath`],
//! [`JetAdaptive`]), one trajectory ([`run`]); ensembles are [`crate::study::jet::ensemble`].
//!
//! A run is the one time loop, [`crate::solve::solve_events`], on the jet model with the
//! jet's events ([`super::events::JetEvents`]: insertion, release, freezing and removal at the
//! collector, JETSPIN's order after each step, located inside adaptive steps) and its
//! observers ([`super::record::JetRecorder`]: series, first hit, impacts, late window,
//! snapshots). Fixed steps keep JETSPIN's lattice (`t_n = n·Δt`, every step exactly Δt,
//! [`crate::control::ConstantStep::lattice`]); adaptive ones are PI-controlled on the exact
//! Brownian tree. When the bead set changes, the loop rebuilds the scheme, the path's
//! component keys and the controller's norm — between steps, never inside one. A non-finite
//! state stops the run with the bead and block named, and whatever the late window had
//! accumulated is written first.

use std::path::Path;

use super::events::JetEvents;
use super::model::JetModel;
use super::observables::{Observations, Stationary};
use super::record::{JetRecorder, RecorderFiles, Sampling};
use super::scene::{Scene, Until};
use crate::brownian::{BridgedTree, BrownianPath, GridPath, Prefetch, TreeSpec, rng::trajectory_key};
use crate::control::{ConstantStep, ErrorBlock, ErrorNorm, HMax, PiConfig, PiController};
use crate::error::{Error, Result};

use crate::scheme::{self, Scheme, SchemeName};
use crate::sde::{Diffusion, Sde};
use crate::solve::{Resizable, SolveOptions, Workspace, solve_events};

/// End condition.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Stop {
    /// Until the first bead touches the collector (or `max_time`, then an error).
    FirstHit {
        /// Safety limit (s).
        max_time: f64,
    },
    /// Until a time (s).
    Time(f64),
}

/// Which Brownian path a run draws its noise from.
///
/// Both are keyed the same way: per trajectory by [`trajectory_key`]`(seed, trajectory)` and
/// per Wiener component by the permanent id [`Sde::noise_key`] (`3·bead id + axis`), so a bead
/// keeps its noise whatever the bead set and whenever it was created (methods.md §2.4, §5.5).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum JetPath {
    /// A [`GridPath`] with one cell per step (the default; fast). Each cell's `(ΔW, H)` is
    /// drawn directly, so runs at different Δt see *different* Brownian paths.
    #[default]
    Grid,
    /// An exact Brownian tree ([`BridgedTree`] over a [`crate::brownian::BrownianTree`]) whose
    /// lattice has cell `cell` (s): root intervals of `cell·2^TREE_DEPTH` from `t = 0`,
    /// refined dyadically [`TREE_DEPTH`] levels. Every run with the same `cell`, seed and
    /// trajectory sees **one Brownian path**, whatever its Δt, end time or step sequence:
    /// a fixed step that is a whole number of cells is answered by the tree (Chen
    /// composition of its nodes); any other interval — off-lattice fixed steps, adaptive steps,
    /// retries of rejected steps, steps cut at an event — by the exact `(W, ∫W)` bridge
    /// between revealed points of the same path. Use it for strong-error comparisons: runs at
    /// several Δt (and adaptive runs) of one seed then converge to each other.
    ///
    /// From library code: `RunConfig { path: JetPath::Tree { cell: 1e-9 }, ..cfg }`, or
    /// [`JetPath::tree_for`] for the coarsest cell on which a set of steps lands.
    Tree {
        /// Lattice cell (s); fixed steps that are whole multiples of it stay on the lattice.
        cell: f64,
    },
}

/// Dyadic levels below each root of a [`JetPath::Tree`]: a root spans `2^16` cells (so the
/// root length, and with it every node's value, depends on the cell alone).
pub const TREE_DEPTH: u32 = 16;

impl JetPath {
    /// The largest cell `Δt_min/2^k` (`k ≥ 0`) of which every step in `dts` is a whole
    /// multiple (to 1e-9 relative), or an error naming the step that fits no dyadic refinement
    /// of the smallest one (e.g. `1e-7` and `3e-8`; use steps related by powers of two, or
    /// give the cell yourself).
    pub fn tree_for(dts: &[f64]) -> Result<Self> {
        let min = dts.iter().copied().fold(f64::INFINITY, f64::min);
        if !(min > 0.0 && min.is_finite()) {
            return Err(Error::invalid("steps", format!("{dts:?}"), "need positive finite time steps"));
        }
        for k in 0..=20 {
            let cell = min / (1u64 << k) as f64;
            if dts.iter().all(|&d| {
                let r = d / cell;
                (r - r.round()).abs() <= 1e-9 * r
            }) {
                return Ok(JetPath::Tree { cell });
            }
        }
        Err(Error::invalid("steps", format!("{dts:?}"), "are not all whole multiples of a dyadic fraction min(dt)/2^k (k ≤ 20); give the tree cell explicitly"))
    }

    /// Parse the command-line spelling: `grid`, or `tree` with the cell `cell`.
    pub fn parse(s: &str, cell: f64) -> Result<Self> {
        match s.trim() {
            "grid" => Ok(JetPath::Grid),
            "tree" => {
                if !(cell > 0.0 && cell.is_finite()) {
                    return Err(Error::invalid("--tree-cell", cell, "must be a positive lattice cell in seconds, e.g. 1e-9"));
                }
                Ok(JetPath::Tree { cell })
            }
            other => Err(Error::invalid("--path", other, "valid: grid (one random cell per step, the default), tree (an exact Brownian tree shared by every Δt)")),
        }
    }

    /// Build the path for a run to `end` (s) with the component `keys`.
    fn build(&self, dt: f64, end: f64, tkey: u64, keys: &[u64]) -> Result<Box<dyn BrownianPath>> {
        Ok(match *self {
            JetPath::Grid => Box::new(GridPath::new(0.0, dt, tkey, keys)?),
            JetPath::Tree { cell } => Box::new(BridgedTree::new(tree_spec(cell, end)?, tkey, keys)?),
        })
    }
}

/// The [`TreeSpec`] of a [`JetPath::Tree`] with lattice cell `cell` covering `[0, end]`: roots
/// of length `cell·2^TREE_DEPTH` from 0, as many as cover `end`. Two specs with the same cell
/// have the same roots (a root's values depend on its index and length only), so they answer
/// every common interval identically.
pub fn tree_spec(cell: f64, end: f64) -> Result<TreeSpec> {
    if !(cell > 0.0 && cell.is_finite()) {
        return Err(Error::invalid("tree cell", cell, "must be a positive finite time in seconds"));
    }
    let root = cell * (1u64 << TREE_DEPTH) as f64;
    let roots = ((end / root) * (1.0 + 1e-12)).ceil().max(1.0);
    if roots > (1u64 << 26) as f64 {
        return Err(Error::invalid("tree cell", cell, format!("is too fine for a run to {end} s (more than 2^42 lattice cells); use a coarser cell")));
    }
    let roots = roots as u64;
    Ok(TreeSpec { t0: 0.0, t1: roots as f64 * root, roots, depth: TREE_DEPTH })
}

/// Run options.
///
/// Construct with [`RunConfig::from_scene`], or as a literal ending in
/// `..RunConfig::default()` so that later options keep their defaults.
#[derive(Debug, Clone)]
pub struct RunConfig {
    /// Scheme.
    pub scheme: SchemeName,
    /// Time step (s).
    pub dt: f64,
    /// End condition.
    pub stop: Stop,
    /// Seed.
    pub seed: u64,
    /// Trajectory index (its noise is fixed by this global index).
    pub trajectory: u64,
    /// Time-series output interval (s); JETSPIN's `print time`.
    pub print_every: f64,
    /// The Brownian path ([`JetPath::Grid`] by default; [`JetPath::Tree`] for one path
    /// shared by every Δt).
    pub path: JetPath,
    /// Adaptive time stepping (`None`: fixed steps `dt`). Needs a [`JetPath::Tree`]; `dt`
    /// is then unused.
    pub adaptive: Option<JetAdaptive>,
    /// Where the time series ([`SERIES_HEADER`], a row every `print_every`) is written;
    /// `None`: `OUT/timeseries.csv` when the run has an output directory, else nowhere.
    pub series_file: Option<std::path::PathBuf>,
    /// Where the collector contacts and removals ([`super::observables::IMPACTS_HEADER`], a
    /// row per event) are written; `None`: `OUT/impacts.csv` when the scene has
    /// `[outputs.impacts]` and the run has an output directory, else nowhere.
    pub impacts_file: Option<std::path::PathBuf>,
}

/// Adaptive stepping of a jet run (methods.md §2): PI control (§2.3) of the weighted RMS
/// norm (§2.2) of a local error estimate (§2.1), rejected steps retried on the exact bridge
/// of the same path (§2.4), events located inside steps and the step cut there (§2.5).
///
/// **Tolerances.** `tol` is dimensionless; the absolute tolerance of each block is `tol`
/// times the jet's own scale, `err = ((1/d) Σ_i (e_i/atol_i)²)^{1/2} ≤ 1`:
/// - positions: `atol_r = tol·l_step` (the segment length);
/// - velocities: `atol_v = tol·l_step/τ` (`τ = μ/G`, the speed that stretches a segment by
///   its length in one relaxation time; 0.5 m/s for the paper's cases);
/// - stresses: `atol_σ = tol·G`.
///
/// Each can be overridden; `rtol` (default 0: positions have no natural origin, and the
/// state's size says nothing about its accuracy) applies to every block. The largest step is
/// `h_max = 4τ·tol^{2/3}` (E1's `h ∝ tol^{2/3}`; `→ 0` with `tol`, which makes the adaptive
/// mesh converge pathwise, methods.md §2.2), or `h_max` if given; the smallest is
/// `PiConfig::h_min_rel` of the run's span.
///
/// **Events** (methods.md §2.5). After an accepted step `[t, t']` the release of the pending
/// bead (`|r_1 − r_0(t)| = 2 l_step`) and every collector contact (`x_k = h`) are located on
/// the cubic Hermite interpolant of `(r, v)` at both ends; the earliest `t*` inside the step
/// cuts it: the step is redone over `[t, t*]` on the bridge of the same path, and the event
/// is applied at `t*`. So `t_first` and `λ(t_first)` are those at the located contact, not at
/// a step end. The pending bead's creation at `1.5 l_step` is not located: its charge ramp
/// starts at zero with zero slope, so the drift is C¹ there.
///
/// **Dimension changes.** At a bead-set change the scheme, the path's keys, the error norm's
/// blocks and the controller's PI memory are rebuilt (this allocates, at events only); the
/// step size carries over. The path's values at lattice points never change; sub-lattice
/// points it had revealed beyond the event are forgotten (they lie inside one lattice cell
/// past `t*`, which is why the cell should be much finer than the steps).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct JetAdaptive {
    /// Dimensionless tolerance.
    pub tol: f64,
    /// Error estimator.
    pub estimator: crate::scheme::doubling::Estimator,
    /// `atol_r` (m); `None` = `tol·l_step`.
    pub atol_r: Option<f64>,
    /// `atol_v` (m/s); `None` = `tol·l_step/τ`.
    pub atol_v: Option<f64>,
    /// `atol_σ` (Pa); `None` = `tol·G`.
    pub atol_sigma: Option<f64>,
    /// Relative tolerance of every block.
    pub rtol: f64,
    /// Largest step (s); `None` = `4τ·tol^{2/3}`.
    pub h_max: Option<f64>,
    /// PI-controller settings (its `h_max` is replaced by the above).
    pub pi: PiConfig,
    /// Step budget, accepted plus rejected ([`Error::MaxSteps`] beyond it).
    pub max_steps: u64,
}

impl JetAdaptive {
    /// Defaults at tolerance `tol`: automatic estimator (embedded for platen15/sra1/sra3,
    /// step doubling otherwise), the block scales above, the PI defaults, 10⁸ steps.
    pub fn new(tol: f64) -> Self {
        JetAdaptive {
            tol,
            estimator: crate::scheme::doubling::Estimator::Auto,
            atol_r: None,
            atol_v: None,
            atol_sigma: None,
            rtol: 0.0,
            h_max: None,
            pi: PiConfig::default(),
            max_steps: 100_000_000,
        }
    }

    /// `Ok` if every setting is in range (errors name the setting).
    pub fn validate(&self) -> Result<()> {
        if !(self.tol > 0.0 && self.tol.is_finite()) {
            return Err(Error::invalid("--tol", self.tol, "must be a positive finite (dimensionless) tolerance, e.g. 1e-3"));
        }
        for (k, v) in [("--atol-r", self.atol_r), ("--atol-v", self.atol_v), ("--atol-sigma", self.atol_sigma), ("--h-max", self.h_max)] {
            if let Some(v) = v {
                if !(v > 0.0 && v.is_finite()) {
                    return Err(Error::invalid(k, v, "must be a positive finite number"));
                }
            }
        }
        if !(self.rtol >= 0.0 && self.rtol.is_finite()) {
            return Err(Error::invalid("--rtol", self.rtol, "must be a finite tolerance ≥ 0"));
        }
        if self.max_steps == 0 {
            return Err(Error::invalid("--max-steps", 0, "must be at least 1"));
        }
        self.pi.validate()
    }

    /// The absolute tolerances `(atol_r, atol_v, atol_σ)` for `model`.
    pub fn atols(&self, model: &JetModel) -> (f64, f64, f64) {
        let m = &model.material;
        let tau = m.viscosity / m.elastic_modulus;
        (
            self.atol_r.unwrap_or(self.tol * m.segment_length),
            self.atol_v.unwrap_or(self.tol * m.segment_length / tau),
            self.atol_sigma.unwrap_or(self.tol * m.elastic_modulus),
        )
    }

    /// The largest step for `model` (s).
    pub fn h_max(&self, model: &JetModel) -> f64 {
        let m = &model.material;
        self.h_max.unwrap_or(4.0 * m.viscosity / m.elastic_modulus * self.tol.powf(2.0 / 3.0))
    }

    /// The error norm of `model`'s state: three blocks (positions, velocities, stresses).
    pub fn norm(&self, model: &JetModel) -> Result<ErrorNorm> {
        self.norm_for(model.n(), self.atols(model))
    }

    /// The error norm of a state of `n` beads with the absolute tolerances `atol =
    /// (atol_r, atol_v, atol_σ)`.
    pub fn norm_for(&self, n: usize, atol: (f64, f64, f64)) -> Result<ErrorNorm> {
        let (ar, av, asg) = atol;
        let b = |name: &str, start: usize, len: usize, atol: f64| ErrorBlock { name: name.into(), start, len, atol, rtol: self.rtol };
        ErrorNorm::from_blocks(vec![b("positions", 0, 3 * n, ar), b("velocities", 3 * n, 3 * n, av), b("stresses", 6 * n, n, asg)])
    }

    /// The estimator this resolves to for `scheme` (never `Auto`).
    pub fn resolve(&self, scheme: SchemeName) -> Result<crate::scheme::doubling::Estimator> {
        self.estimator.resolve(scheme)
    }
}

/// Legacy JETSPIN scheme at 1e-8 s to the first hit (1 s safety limit), seed 1, trajectory 0,
/// output every 1e-4 s, grid path: the values [`RunConfig::from_scene`] falls back to.
impl Default for RunConfig {
    fn default() -> Self {
        RunConfig {
            scheme: super::schemes::LEGACY,
            dt: 1e-8,
            stop: Stop::FirstHit { max_time: 1.0 },
            seed: 1,
            trajectory: 0,
            print_every: 1e-4,
            path: JetPath::Grid,
            adaptive: None,
            series_file: None,
            impacts_file: None,
        }
    }
}

impl RunConfig {
    /// Options from a scene's `[run]` table, with command-line overrides.
    pub fn from_scene(scene: &Scene, scheme: Option<&str>, dt: Option<f64>, until: Option<&str>, seed: Option<u64>) -> Result<Self> {
        let run = scene.spec.run.as_ref();
        let scheme_name = scheme.map(str::to_string).or_else(|| run.and_then(|r| r.scheme.clone())).unwrap_or_else(|| "legacy-jetspin".into());
        let dt = dt.or(run.map(|r| r.dt_s)).ok_or_else(|| Error::invalid("--dt", "missing", "the scene has no [run] dt_s; give --dt"))?;
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(Error::invalid("--dt", dt, "must be a positive, finite time step in seconds"));
        }
        let stop = match until {
            Some("first-hit") => Stop::FirstHit { max_time: 1.0 },
            // `inf` and `nan` parse as floats: a run without end is refused, not started.
            Some(s) => Stop::Time(s.parse::<f64>().ok().filter(|t| *t > 0.0 && t.is_finite()).ok_or_else(|| {
                Error::invalid("--until", s, "valid: first-hit, or a positive, finite end time in seconds")
            })?),
            None => match run.map(|r| &r.until) {
                Some(Until::Time(t)) => Stop::Time(*t),
                _ => Stop::FirstHit { max_time: 1.0 },
            },
        };
        Ok(RunConfig {
            scheme: super::schemes::parse(&scheme_name)?,
            dt,
            stop,
            seed: seed.or(run.map(|r| r.seed)).unwrap_or(1),
            trajectory: 0,
            print_every: 1e-4,
            path: JetPath::Grid,
            adaptive: None,
            series_file: None,
            impacts_file: None,
        })
    }
}

/// Result of a run.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RunResult {
    /// First contact, if reached.
    pub first_hit: Option<FirstHit>,
    /// Final snapshot.
    pub last: Snapshot,
    /// Steps taken.
    pub steps: u64,
    /// Nozzle phase used (rad).
    pub phase: f64,
    /// Drift evaluations (rejected and redone steps and the initial-step rule included).
    pub drift_evals: u64,
    /// Adaptive runs: the controller's record.
    pub adaptive: Option<AdaptiveRecord>,
    /// Stationary Θ, λ, Λ over the late window, if the scene asks for them.
    pub stationary: Option<Stationary>,
    /// Late-window samples taken, if any late observable is on.
    pub late_samples: Option<u64>,
    /// All late observables (for ensembles to merge).
    #[serde(skip)]
    pub late: Option<Observations>,
}

/// What an adaptive run did.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct AdaptiveRecord {
    /// Estimator used (`embedded` or `doubling`).
    pub estimator: &'static str,
    /// Accepted steps (steps cut at an event count once).
    pub accepted: u64,
    /// Rejected steps (error above tolerance, or a failed implicit step).
    pub rejected: u64,
    /// Steps cut at a located event and redone on the bridge.
    pub events_located: u64,
    /// Smallest accepted step (s).
    pub h_smallest: f64,
    /// Largest accepted step (s).
    pub h_largest: f64,
    /// `(atol_r, atol_v, atol_σ)` used (m, m/s, Pa).
    pub atol: (f64, f64, f64),
    /// Largest step allowed (s).
    pub h_max: f64,
}

pub use super::events::hermite_crossing;
pub use super::record::{FirstHit, SERIES_HEADER, Snapshot, StepCheck, snapshot};

/// Run one trajectory of `scene`; write `timeseries.csv` (flushed at every row) into `out`
/// if given, and the late observables and snapshots the scene's `[outputs]` asks for.
/// `progress` receives the simulated time.
pub fn run(scene: &Scene, cfg: &RunConfig, out: Option<&Path>, progress: &(dyn Fn(f64) + Sync)) -> Result<RunResult> {
    run_inner(scene, cfg, out, progress, &|_, _| Ok(()), None).map(|r| r.0)
}

/// [`run`] without output, returning the final model (bead set) and state as well.
pub fn run_to_state(scene: &Scene, cfg: &RunConfig) -> Result<(JetModel, Vec<f64>)> {
    run_inner(scene, cfg, None, &|_| {}, &|_, _| Ok(()), None).map(|r| (r.1, r.2))
}

/// [`run`] without output, calling `check` after every step ([`StepCheck`]);
/// [`crate::study::jet::diagnose::Guard`] is the stability guard of the extreme-case suite.
pub fn run_guarded(scene: &Scene, cfg: &RunConfig, check: &mut StepCheck<'_>) -> Result<RunResult> {
    run_inner(scene, cfg, None, &|_| {}, &|_, _| Ok(()), Some(check)).map(|r| r.0)
}

/// Beads from which a fixed-step run on more than one thread draws the next step's Brownian
/// increments beside the current step ([`crate::brownian::Prefetch`], 3 components a bead). A draw costs ≈ 15 ns per Wiener
/// component (3 per bead; `GridPath`), the join ≈ 1 µs: from 32 beads the draw is worth
/// moving off the step's thread.
pub const NOISE_AHEAD_MIN: usize = 32;

/// One fixed step of `sch` from `t` to `t + h` with the increments `dw`, `dz`; with `next =
/// (path, t1, t2, dw_next, dz_next)`, the path's increments over the next step `[t1, t2]` are
/// drawn into `dw_next`, `dz_next` beside it (`rayon::join`: on a second worker if one is free,
/// else in turn). Returns whether that draw succeeded (`false` without `next`). The same join
/// as the solve loop's with a [`crate::brownian::Prefetch`] path, as one call for the benches.
#[allow(clippy::type_complexity, clippy::too_many_arguments)]
pub fn step_drawing_ahead(
    sch: &mut dyn Scheme<JetModel>,
    model: &JetModel,
    t: f64,
    h: f64,
    x: &mut [f64],
    dw: &[f64],
    dz: &[f64],
    next: Option<(&mut (dyn BrownianPath + 'static), f64, f64, &mut [f64], &mut [f64])>,
) -> bool {
    match next {
        Some((path, t1, t2, dw_next, dz_next)) => {
            let (_, drawn) = rayon::join(|| sch.step(model, t, h, x, dw, dz), || path.increment(t1, t2, dw_next, Some(dz_next)));
            drawn.is_ok()
        }
        None => {
            sch.step(model, t, h, x, dw, dz);
            false
        }
    }
}

/// One trajectory, on a rayon worker. Called from outside the pool (the CLI's `run`, a test,
/// a library user's thread), it moves onto a worker for its whole length first: from outside,
/// every `rayon::join` of the step (the Coulomb row blocks, the noise drawn ahead) would inject
/// its job into the pool and sleep until it is done, tens of µs per join (measured: case II's
/// exact first hit at Δt = 1e-8 s on one thread, 71.6 s wall from outside, 57.0 s on a
/// worker); on a worker a join costs about a microsecond, and nothing at all on a 1-thread
/// pool.
pub(crate) fn run_inner(
    scene: &Scene,
    cfg: &RunConfig,
    out: Option<&Path>,
    progress: &(dyn Fn(f64) + Sync),
    on_hit: &(dyn Fn(&FirstHit, f64) -> Result<()> + Sync),
    check: Option<&mut StepCheck<'_>>,
) -> Result<(RunResult, JetModel, Vec<f64>)> {
    if rayon::current_thread_index().is_none() {
        return rayon::scope(|_| with_hot_helper(|| run_on_worker(scene, cfg, out, progress, on_hit, check)));
    }
    run_on_worker(scene, cfg, out, progress, on_hit, check)
}

/// `f()` with the pool's other workers kept awake for its whole length, taking the jobs its
/// `rayon::join`s leave. An idle rayon worker sleeps within ≈ 10 µs, and waking it on this
/// 2-vCPU VM costs 9–14 µs per join (measured with 13–270 µs of serial work between joins)
/// against 1.3–1.8 µs while it spins, so the joins of one trajectory's step, which come every
/// 20–100 µs, pay only with the helper awake. It spins (one core at 100 %, yielding to other
/// runnable threads every 64 empty polls) until `f` returns or unwinds. For a single
/// trajectory only: in an ensemble the workers run trajectories. Call it on a worker (inside
/// `install`); on a 1-thread pool it is `f()`.
pub fn with_hot_helper<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    use std::sync::atomic::{AtomicBool, Ordering};
    if rayon::current_num_threads() < 2 {
        return f();
    }
    struct Done<'a>(&'a AtomicBool);
    impl Drop for Done<'_> {
        fn drop(&mut self) {
            self.0.store(true, Ordering::Release); // also when `f` unwinds: the helper must stop
        }
    }
    let done = AtomicBool::new(false);
    let (r, ()) = rayon::join(
        || {
            let _d = Done(&done);
            f()
        },
        || {
            let mut idle = 0u32;
            while !done.load(Ordering::Acquire) {
                if rayon::yield_now() == Some(rayon::Yield::Executed) {
                    idle = 0;
                } else {
                    idle = idle.wrapping_add(1);
                    // Every 64 empty polls give the core to any other runnable thread (on a
                    // shared machine the spinning must not starve other work; with nothing
                    // else runnable `sched_yield` returns at once).
                    if idle.is_multiple_of(64) {
                        std::thread::yield_now();
                    } else {
                        std::hint::spin_loop();
                    }
                }
            }
        },
    );
    r
}

fn run_on_worker(
    scene: &Scene,
    cfg: &RunConfig,
    out: Option<&Path>,
    progress: &(dyn Fn(f64) + Sync),
    on_hit: &(dyn Fn(&FirstHit, f64) -> Result<()> + Sync),
    check: Option<&mut StepCheck<'_>>,
) -> Result<(RunResult, JetModel, Vec<f64>)> {
    let (mut model, mut x) = JetModel::from_scene(scene, cfg.seed, cfg.trajectory)?;
    let phase = model.nozzle.phase;
    let outputs = scene.spec.outputs.clone().unwrap_or_default();
    let end = match cfg.stop {
        Stop::FirstHit { max_time } => max_time,
        Stop::Time(t) => t,
    };
    if let Some(a) = &cfg.adaptive {
        a.validate()?;
        if !matches!(cfg.path, JetPath::Tree { .. }) {
            return Err(Error::invalid("--path", "grid", "adaptive steps need the exact Brownian tree (--path tree): a grid path cannot answer steps between its cells, nor retry a rejected step on the same path"));
        }
    }
    let files = RecorderFiles {
        series: cfg.series_file.clone().or_else(|| out.map(|d| d.join("timeseries.csv"))),
        impacts: cfg.impacts_file.clone().or_else(|| out.filter(|_| outputs.impacts.is_some()).map(|d| d.join("impacts.csv"))),
        snapshots: out.map(|d| d.join("snapshots")),
        print_every: cfg.print_every,
        outputs: &outputs,
        // A first-hit run ends before any late window opens: no accumulators.
        late: outputs.has_late() && matches!(cfg.stop, Stop::Time(_)),
    };
    let sampling = if cfg.adaptive.is_some() { Sampling::Adaptive } else { Sampling::Fixed(cfg.dt) };
    let mut rec = JetRecorder::new(&model, sampling, files, phase, on_hit, progress, check)?;
    let tkey = trajectory_key(cfg.seed, cfg.trajectory);
    let keys: Vec<u64> = (0..model.diffusion().noise_dim()).map(|j| model.noise_key(j)).collect();
    // The next fixed step's increments are drawn beside the step from NOISE_AHEAD_MIN beads.
    let mut path = Prefetch::new(cfg.path.build(cfg.dt, end, tkey, &keys)?, 3 * NOISE_AHEAD_MIN);
    let mut events = JetEvents::new(scene.spec.events.insertion, scene.spec.events.collector, matches!(cfg.stop, Stop::FirstHit { .. }));
    let mut ws = Workspace::for_model(&model);
    // Divergence is a non-finite state (the jet has no blow-up bound of its own).
    let mut opts = SolveOptions { blowup: f64::MAX, max_steps: u64::MAX };
    let scheme = cfg.scheme;
    let (status, adaptive) = match &cfg.adaptive {
        None => {
            let mut sch = scheme::build(&model, scheme, &model.name)?;
            let rebuild = |m: &JetModel| scheme::build(m, scheme, &m.name);
            let target = Resizable { model: &mut model, x: &mut x, scheme: &mut sch, rebuild: &rebuild };
            (solve_events(target, &mut path, &mut ConstantStep::lattice(cfg.dt), &mut events, &mut rec, &mut ws, 0.0, end, opts), None)
        }
        Some(a) => {
            let est = a.resolve(scheme)?;
            let h_max = a.h_max(&model);
            let pi = PiConfig { h_max: HMax::Fixed(h_max), ..a.pi };
            let atol = a.atols(&model);
            let a = *a;
            let mut ctl = PiController::new(a.norm(&model)?, pi)?.with_relayout(move |d| a.norm_for(d / 7, atol));
            opts.max_steps = a.max_steps;
            let mut sch = scheme::build_estimating(&model, scheme, &model.name, est)?;
            let rebuild = |m: &JetModel| scheme::build_estimating(m, scheme, &m.name, est);
            let target = Resizable { model: &mut model, x: &mut x, scheme: &mut sch, rebuild: &rebuild };
            let status = solve_events(target, &mut path, &mut ctl, &mut events, &mut rec, &mut ws, 0.0, end, opts);
            (status, Some((est, atol, h_max)))
        }
    };
    // Whatever the late window accumulated is written even when the run stopped with an error
    // (divergence, I/O): results already computed are never lost.
    if let Some(l) = rec.late.as_mut() {
        l.obs.finish_trajectory();
        if let Some(dir) = out {
            let written = l.obs.write(dir, &scene.spec.name, status.is_ok());
            if status.is_ok() {
                written?;
            }
        }
    }
    let stats = status.map_err(|e| name_bead(&model, cfg.trajectory, e))?;
    rec.finish_files()?;
    let first_hit = rec.first_hit;
    if matches!(cfg.stop, Stop::FirstHit { .. }) && first_hit.is_none() {
        return Err(Error::invalid("--until", "first-hit", format!("the leading bead did not reach the collector within {end} s")));
    }
    let t = rec.t();
    let late = rec.late.take();
    let res = RunResult {
        first_hit,
        last: snapshot(&model, &x, t),
        steps: stats.accepted,
        phase,
        drift_evals: stats.drift_evals,
        adaptive: adaptive.map(|(est, atol, h_max)| AdaptiveRecord {
            estimator: est.name(),
            accepted: stats.accepted,
            rejected: stats.rejected,
            events_located: stats.events_located,
            h_smallest: rec.h_range().0,
            h_largest: rec.h_range().1,
            atol,
            h_max,
        }),
        stationary: late.as_ref().and_then(|l| l.obs.stationary),
        late_samples: late.as_ref().map(|l| l.obs.samples),
        late: late.map(|l| l.obs),
    };
    if let Some(dir) = out {
        super::export::write_xyz(&dir.join("final.xyz"), &model, &x, t)?;
        super::export::write_vtk(&dir.join("final.vtk"), &model, &x, t)?;
    }
    Ok((res, model, x))
}

/// A divergence of the state as [`Error::NonFinite`], named by its bead and block (the
/// model still has the bead set of the step that diverged: the check comes before the
/// events). Undiagnosed: `study::jet::diagnose::diagnose_failure` adds the force term and a
/// stable step.
fn name_bead(model: &JetModel, trajectory: u64, e: Error) -> Error {
    let Error::Diverged { t, h, step, component: i, value } = e else { return e };
    let n = model.n();
    let (block, k) = if i < 3 * n { ("position", i / 3) } else if i < 6 * n { ("velocity", (i - 3 * n) / 3) } else { ("stress", i - 6 * n) };
    match model.beads.id.get(k) {
        Some(&bead) => Error::NonFinite { trajectory, t, h, step, bead, block, value, diagnosis: None },
        None => Error::Diverged { t, h, step, component: i, value },
    }
}

pub use crate::stats::{MeanSd, mean_sd};
