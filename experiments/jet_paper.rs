//! The paper's jet results (Lauricella, Pisignano & Succi 2016): Tables 2 and 3 and the data
//! of its Figs. 3–8, for cases I–III (`experiments/scenes/paper-case-{1,2,3}.toml`,
//! `jetspin-1.20` conventions, `legacy-jetspin`).
//!
//! Per case, one ensemble of `trajectories` runs to `late_until_s` at `late_dt_s` with the
//! scene's late observables and the time series (`jetsde ensemble --until T --series`): its
//! first hits, its stationary means (window `[t_first + after_first_hit_s, T]`, the paper's
//! `t_lim ≈ 2 t_first`), the time-dependent means `<λ(t)>`, `<Λ(t)>`, `<υ(t)>` (Figs. 3, 4),
//! the density field projected on (x, y) (Fig. 5), the deposition map (Fig. 6), the
//! deposited-fibre radius histogram (Fig. 7) and the radius along s (Fig. 8). With
//! `table2_dt_s` a separate first-hit ensemble at that step gives Table 2 (the issue's
//! Δt = 1e-8 s); without it Table 2 comes from the late runs' first hits.
//!
//! The comparison rules are `jetsde::jet::paper::{table2_tolerance, table3_tolerance}`.
//! Data: `jet_paper_table2.csv`, `jet_paper_table3.csv`, `jet_paper_series.csv`,
//! `jet_paper_density_xy.csv`, `jet_paper_deposition.csv` (sparse maps; their grids in
//! `jet_paper_grids.csv`),
//! `jet_paper_fibre_radius.csv`, `jet_paper_profiles.csv`. Figures: `jet_paper.md` (the
//! tables) and `jet_paper_*.svg`. The ensembles' own directories (per-trajectory series,
//! `density.vtk` for ParaView) stay under `target/jet_paper-work/<tier>/`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};

use jetsde::jet::paper::{self, TABLE2, TABLE3};
use jetsde::study::jet::ensemble::{self, EnsembleOutputs};
use jetsde::jet::run::{self, RunConfig, Stop};
use jetsde::jet::scene::Scene;
use jetsde::plot::maps;
use jetsde::report::CsvOut;

use crate::common::{self, Computed, Ctx, Loaded, Tier, num};

pub const NAME: &str = "jet_paper";

#[derive(Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Paper cases (1, 2, 3).
    cases: Vec<u32>,
    /// Trajectories per case of the late runs.
    trajectories: u64,
    /// Time step of the late runs (s); with `late_tol` unused (and may be omitted).
    late_dt_s: Option<f64>,
    /// Scheme of the late runs (default `legacy-jetspin`; `jetsde list` and `jetsde run
    /// --help` name the others).
    late_scheme: Option<String>,
    /// Adaptive tolerance of the late runs (`jetsde run --adaptive --tol`), on the exact
    /// Brownian tree of `tree_cell_s`; omit for fixed steps of `late_dt_s`.
    late_tol: Option<f64>,
    /// End time of the late runs (s); the paper ran 0.5 s.
    late_until_s: f64,
    /// The stationary window opens this long after each trajectory's first hit (s).
    after_first_hit_s: f64,
    /// Interval of the time series (s).
    print_every_s: f64,
    /// Table 2 from a separate first-hit ensemble at this step (s); omit to take it from the
    /// late runs.
    table2_dt_s: Option<f64>,
    /// Trajectories of that ensemble (default: `trajectories`).
    table2_trajectories: Option<u64>,
    /// Scheme of that ensemble (default `legacy-jetspin`).
    table2_scheme: Option<String>,
    /// Adaptive tolerance of that ensemble (then `table2_dt_s` is unused).
    table2_tol: Option<f64>,
    /// Lattice cell of the Brownian tree of adaptive runs (s; default 1e-9).
    tree_cell_s: Option<f64>,
    /// Seed (default: the scenes' `[run] seed`).
    seed: Option<u64>,
}

struct Plan {
    scenes: Vec<(u32, Scene)>,
}

fn scene_path(case: u32) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("experiments/scenes/paper-case-{case}.toml"))
}

fn check(cfg: &Loaded<Config>, t: Tier) -> Result<Plan> {
    let c = cfg.get(t);
    if c.cases.is_empty() || c.cases.iter().any(|k| !(1..=3).contains(k)) {
        return Err(common::invalid(cfg, t, "cases", &c.cases, "give paper cases among 1, 2, 3"));
    }
    if c.trajectories < 2 {
        return Err(common::invalid(cfg, t, "trajectories", c.trajectories, "must be at least 2 (a standard deviation needs two)"));
    }
    for (key, v) in [("late_dt_s", c.late_dt_s), ("late_until_s", Some(c.late_until_s)), ("print_every_s", Some(c.print_every_s)), ("table2_dt_s", c.table2_dt_s), ("tree_cell_s", c.tree_cell_s)] {
        if let Some(v) = v {
            if !(v > 0.0 && v.is_finite()) {
                return Err(common::invalid(cfg, t, key, v, "must be a positive time in seconds"));
            }
        }
    }
    for (key, v) in [("late_tol", c.late_tol), ("table2_tol", c.table2_tol)] {
        if let Some(v) = v {
            if !(v > 0.0 && v.is_finite()) {
                return Err(common::invalid(cfg, t, key, v, "must be a positive (dimensionless) tolerance, e.g. 2.37e-3"));
            }
        }
    }
    if c.late_dt_s.is_none() && c.late_tol.is_none() {
        return Err(common::invalid(cfg, t, "late_dt_s", "missing", "give late_dt_s (fixed steps) or late_tol (adaptive)"));
    }
    for (key, v) in [("late_scheme", &c.late_scheme), ("table2_scheme", &c.table2_scheme)] {
        if let Some(s) = v {
            jetsde::jet::schemes::parse(s).map_err(|e| common::invalid(cfg, t, key, s, e))?;
        }
    }
    if !(c.after_first_hit_s >= 0.0 && c.after_first_hit_s.is_finite()) {
        return Err(common::invalid(cfg, t, "after_first_hit_s", c.after_first_hit_s, "must be a non-negative time in seconds"));
    }
    if let (Some(dt), None) = (c.late_dt_s, c.late_tol) {
        if c.print_every_s < dt {
            return Err(common::invalid(cfg, t, "print_every_s", c.print_every_s, format!("must be at least late_dt_s = {dt}")));
        }
    }
    if let Some(n) = c.table2_trajectories {
        if n < 2 || (c.table2_dt_s.is_none() && c.table2_tol.is_none()) {
            return Err(common::invalid(cfg, t, "table2_trajectories", n, "needs table2_dt_s or table2_tol and at least 2 trajectories"));
        }
    }
    let mut scenes = Vec::new();
    for &k in &c.cases {
        let mut sc = Scene::load(scene_path(k)).map_err(|e| common::invalid(cfg, t, "cases", k, e))?;
        let Some(o) = sc.spec.outputs.as_mut() else {
            return Err(common::invalid(cfg, t, "cases", k, "the scene has no [outputs] table"));
        };
        if o.stationary.is_none() || o.profiles.is_none() || o.density.is_none() || o.deposition.is_none() || o.fibre_radius.is_none() {
            return Err(common::invalid(cfg, t, "cases", k, "the scene's [outputs] must have stationary, profiles, density, deposition and fibre_radius"));
        }
        o.after_first_hit_s = c.after_first_hit_s;
        scenes.push((k, sc));
    }
    Ok(Plan { scenes })
}

/// Where the ensembles' own directories go (not committed: per-trajectory series and VTK).
fn work_dir(t: Tier, case: u32) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("target/jet_paper-work").join(t.as_str()).join(format!("case-{case}"))
}

const ROMAN: [&str; 4] = ["", "I", "II", "III"];

/// `dt_s` is NaN for adaptive runs, whose tolerance is `tol` (NaN for fixed steps).
pub const TABLE2_HEADER: &[&str] = &["case", "source", "observable", "unit", "mean", "sd", "se", "trajectories", "dt_s", "paper_mean", "paper_sd", "delta", "tolerance", "inside", "scheme", "tol"];
pub const TABLE3_HEADER: &[&str] = &[
    "case", "observable", "unit", "mean", "sd_pooled", "se", "trajectories", "samples", "dt_s", "until_s", "paper_mean", "paper_sd", "delta", "tolerance", "inside", "sd_ratio",
    "scheme", "tol",
];

/// How an ensemble steps: its scheme and a fixed step or an adaptive tolerance.
#[derive(Debug, Clone)]
struct Stepping {
    scheme: String,
    dt: Option<f64>,
    tol: Option<f64>,
    cell: f64,
}

impl Stepping {
    /// The run options on `sc` to `until` (`first-hit` or a time).
    fn config(&self, sc: &Scene, until: &str, seed: Option<u64>) -> Result<RunConfig> {
        // A fixed step is needed to parse the scene's [run]; adaptive runs ignore it.
        let mut rc = RunConfig::from_scene(sc, Some(&self.scheme), Some(self.dt.unwrap_or(1e-7)), Some(until), seed)?;
        if let Some(tol) = self.tol {
            rc.adaptive = Some(run::JetAdaptive::new(tol));
            rc.path = run::JetPath::Tree { cell: self.cell };
        }
        Ok(rc)
    }
    /// `dt_s` and `tol` cells.
    fn cells(&self) -> [String; 3] {
        match self.tol {
            Some(t) => [num(f64::NAN), self.scheme.clone(), num(t)],
            None => [num(self.dt.unwrap_or(f64::NAN)), self.scheme.clone(), num(f64::NAN)],
        }
    }
    fn describe(&self) -> String {
        match self.tol {
            Some(t) => format!("{} adaptive at tol {t}", self.scheme),
            None => format!("{} at {} s", self.scheme, self.dt.unwrap_or(f64::NAN)),
        }
    }
}

/// Copy a CSV written by an ensemble into `w` with a leading `case` column; the header must
/// match `header` (the library's columns, so a format change is caught here).
fn append_csv(w: &mut CsvOut, src: &Path, case: u32, header: &[&str]) -> Result<()> {
    let mut rd = csv::Reader::from_path(src).with_context(|| format!("cannot read {}", src.display()))?;
    let h: Vec<String> = rd.headers()?.iter().map(str::to_string).collect();
    if h != header {
        bail!("{}: columns {h:?}, expected {header:?}", src.display());
    }
    for rec in rd.records() {
        let rec = rec.with_context(|| format!("cannot read {}", src.display()))?;
        w.row(std::iter::once(case.to_string()).chain(rec.iter().map(str::to_string)))?;
    }
    Ok(())
}

fn with_case<'a>(header: &[&'a str]) -> Vec<&'a str> {
    std::iter::once("case").chain(header.iter().copied()).collect()
}

/// A probability with 6 significant digits (the maps' files stay small; a figure needs no more).
fn short(p: f64) -> String {
    format!("{p:.5e}")
}
const FIBRE: &[&str] = &["radius_low_m", "radius_high_m", "count", "probability", "density_per_m"];
const PROFILES: &[&str] = &[
    "s_low", "s_high", "radius_median_m", "radius_q25_m", "radius_q75_m", "radius_samples", "radius_out_of_range", "curvature_mean_per_m",
    "curvature_median_per_m", "curvature_q25_per_m", "curvature_q75_per_m", "curvature_samples",
];

/// Table 2 rows of one case from first hits `hits` (`source`: which ensemble).
/// The paper's numbers this reproduction is known to miss, each with its reason. Every other
/// row of Tables 2 and 3 must be inside its tolerance, and each of these outside it: a change
/// either way fails the experiment (and CI, which runs the quick tier).
pub const EXPECTED_MISSES: &[(u32, &str, &str)] = &[(
    1,
    "v_jet",
    "the paper's 'jet velocity measured at the collector' is an impact speed averaged over an interval it does not \
     state. Measured with JETSPIN v1.20 on case I, seed 11, printing every 1e-6 s: 1 us before contact the lead bead \
     moves at 18.94 m/s (our ensemble: 18.97 +- 0.16); in the contact microsecond two beads are removed, and JETSPIN's \
     vc column (mean impact speed of the removed beads) reads 19.52 m/s, the bead left frozen at the collector 20.75 \
     m/s. The model agrees with JETSPIN; the paper's 19.6 +- 0.2 is not the lead bead's speed at first contact",
)];

/// One compared number: (table, case, source, observable, inside its tolerance).
type Verdict = (u32, u32, String, &'static str, bool);

/// Check every verdict against [`EXPECTED_MISSES`]; the error lists each departure.
fn check_verdicts(verdicts: &[Verdict]) -> Result<()> {
    let mut bad = Vec::new();
    for (table, case, source, obs, inside) in verdicts {
        let expected_miss = EXPECTED_MISSES.iter().any(|m| m.0 == *case && m.1 == *obs);
        match (expected_miss, inside) {
            (false, false) => bad.push(format!("Table {table}, case {case} ({source}), {obs}: outside its tolerance")),
            (true, true) => bad.push(format!("Table {table}, case {case} ({source}), {obs}: an expected miss is now inside its tolerance; remove it from EXPECTED_MISSES if that is meant")),
            _ => {}
        }
    }
    if !bad.is_empty() {
        bail!("the paper's tables moved (tolerances from the trajectory count, jetsde::jet::paper; the data files are written):\n  {}", bad.join("\n  "));
    }
    Ok(())
}

fn table2_rows(w: &mut CsvOut, case: u32, source: &str, st: &Stepping, hits: &[(u64, run::FirstHit, f64)], verdicts: &mut Vec<Verdict>) -> Result<()> {
    let [dt, scheme, tol_step] = st.cells();
    let published = &TABLE2.iter().find(|r| r.0 == case).context("case")?.1;
    for pb in published {
        let v: Vec<f64> = hits.iter().filter_map(|h| pb.of_first_hit(&h.1)).collect();
        let s = run::mean_sd(&v);
        let tol = paper::table2_tolerance(pb.sd, s.se);
        let tol_cell = &tol_step;
        let d = s.mean - pb.mean;
        verdicts.push((2, case, source.to_string(), pb.observable, d.abs() <= tol));
        w.row([
            case.to_string(), source.to_string(), pb.observable.into(), pb.unit.into(), num(s.mean), num(s.sd), num(s.se), s.n.to_string(), dt.clone(),
            num(pb.mean), num(pb.sd), num(d), num(tol), (d.abs() <= tol).to_string(), scheme.clone(), tol_cell.clone(),
        ])?;
    }
    Ok(())
}

pub fn compute(ctx: &Ctx) -> Result<Computed> {
    let (cfg, plan) = common::load_checked::<Config, _>(ctx, NAME, check)?;
    let t = ctx.tier;
    let c = cfg.get(t);
    let mut verdicts: Vec<Verdict> = Vec::new();
    let mut t2 = CsvOut::create(ctx.data_file("jet_paper_table2.csv"), TABLE2_HEADER)?;
    let mut t3 = CsvOut::create(ctx.data_file("jet_paper_table3.csv"), TABLE3_HEADER)?;
    let mut series = CsvOut::create(ctx.data_file("jet_paper_series.csv"), &with_case(ensemble::MEAN_SERIES_HEADER))?;
    let mut dens = CsvOut::create(ctx.data_file("jet_paper_density_xy.csv"), &["case", "i", "j", "probability"])?;
    let mut grid = CsvOut::create(ctx.data_file("jet_paper_grids.csv"), &["case", "map", "nx", "ny", "x0_m", "y0_m", "cell_m", "inside", "outside"])?;
    let mut dep = CsvOut::create(ctx.data_file("jet_paper_deposition.csv"), &["case", "i", "j", "count", "probability"])?;
    let mut fib = CsvOut::create(ctx.data_file("jet_paper_fibre_radius.csv"), &with_case(FIBRE))?;
    let mut prof = CsvOut::create(ctx.data_file("jet_paper_profiles.csv"), &with_case(PROFILES))?;
    let mut details = Vec::new();
    let cell = c.tree_cell_s.unwrap_or(1e-9);
    let late_st = Stepping { scheme: c.late_scheme.clone().unwrap_or_else(|| "legacy-jetspin".into()), dt: c.late_dt_s, tol: c.late_tol, cell };
    for (case, sc) in &plan.scenes {
        let case = *case;
        let dir = work_dir(t, case);
        std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let mut rc = late_st.config(sc, &c.late_until_s.to_string(), c.seed)?;
        rc.print_every = c.print_every_s;
        eprintln!("   case {} late: {} trajectories to {} s, {} ({})", ROMAN[case as usize], c.trajectories, c.late_until_s, late_st.describe(), dir.display());
        let start = std::time::Instant::now();
        let res = ensemble::ensemble_with(sc, &rc, c.trajectories, &dir, EnsembleOutputs { series: true }, &|| eprint!("."))?;
        eprintln!(" {:.0} s", start.elapsed().as_secs_f64());
        let late = res.late.as_ref().context("the late runs returned no late observables")?;
        if late.samples == 0 {
            bail!("case {case}: the stationary window never opened (late_until_s = {} ≤ t_first + after_first_hit_s)", c.late_until_s);
        }
        // Table 2 rows from the late runs now; from the first-hit ensembles (below) after every
        // case's late runs, so the late results are complete first.
        table2_rows(&mut t2, case, "late-runs", &late_st, &res.hits, &mut verdicts)?;
        let published3 = &TABLE3.iter().find(|r| r.0 == case).context("case")?.1;
        let rows = late.stationary_rows();
        for pb in published3 {
            let Some(&(_, unit, mean, sd, se, nt, ns)) = rows.iter().find(|r| r.0 == pb.observable) else {
                bail!("case {case}: the ensemble has no stationary row {}", pb.observable);
            };
            let tol = paper::table3_tolerance(pb.sd, se);
            let d = mean - pb.mean;
            verdicts.push((3, case, "late-runs".into(), pb.observable, d.abs() <= tol));
            let [dt, scheme, tol_step] = late_st.cells();
            t3.row([
                case.to_string(), pb.observable.into(), unit.into(), num(mean), num(sd), num(se), nt.to_string(), ns.to_string(), dt, num(c.late_until_s),
                num(pb.mean), num(pb.sd), num(d), num(tol), (d.abs() <= tol).to_string(), num(sd / pb.sd), scheme, tol_step,
            ])?;
        }
        append_csv(&mut series, &dir.join("mean_series.csv"), case, ensemble::MEAN_SERIES_HEADER)?;
        // Fig. 6: the deposition map (sparse: non-empty cells only).
        let m = late.deposition.as_ref().context("deposition")?;
        let inside = m.inside();
        for j in 0..m.side {
            for i in 0..m.side {
                let cnt = m.counts[i + m.side * j];
                if cnt > 0 {
                    dep.row([case.to_string(), i.to_string(), j.to_string(), cnt.to_string(), short(cnt as f64 / inside as f64)])?;
                }
            }
        }
        grid.row([case.to_string(), "deposition_yz".into(), m.side.to_string(), m.side.to_string(), num(-m.half_width), num(-m.half_width), num(m.cell), inside.to_string(), String::new()])?;
        append_csv(&mut fib, &dir.join("fibre_radius.csv"), case, FIBRE)?;
        append_csv(&mut prof, &dir.join("profiles.csv"), case, PROFILES)?;
        // Fig. 5: the density field projected on (x, y) (sparse: non-empty columns only).
        let d = late.density.as_ref().context("density")?;
        let (nx, ny, nz) = (d.dims[0], d.dims[1], d.dims[2]);
        let tot = d.inside.max(1) as f64;
        for j in 0..ny {
            for i in 0..nx {
                let cnt: u64 = (0..nz).map(|k| d.counts[i + nx * (j + ny * k)] as u64).sum();
                if cnt > 0 {
                    dens.row([case.to_string(), i.to_string(), j.to_string(), short(cnt as f64 / tot)])?;
                }
            }
        }
        grid.row([case.to_string(), "density_xy".into(), nx.to_string(), ny.to_string(), num(d.origin[0]), num(d.origin[1]), num(d.cell), d.inside.to_string(), d.outside.to_string()])?;
        for w in [&mut t2, &mut t3, &mut series, &mut dens, &mut grid, &mut dep, &mut fib, &mut prof] {
            w.flush()?;
        }
        details.push(serde_json::json!({
            "case": case,
            "work_dir": common::display_path(&dir),
            "late_trajectories_hit": res.hits.len(),
            "late_samples": late.samples,
        }));
    }
    if c.table2_dt_s.is_some() || c.table2_tol.is_some() {
        let st2 = Stepping { scheme: c.table2_scheme.clone().unwrap_or_else(|| "legacy-jetspin".into()), dt: c.table2_dt_s, tol: c.table2_tol, cell };
        let n2 = c.table2_trajectories.unwrap_or(c.trajectories);
        for (case, sc) in &plan.scenes {
            let rc2 = st2.config(sc, "first-hit", c.seed)?;
            let d2 = work_dir(t, *case).join("table2");
            std::fs::create_dir_all(&d2).with_context(|| format!("cannot create {}", d2.display()))?;
            eprintln!("   case {} Table 2: {n2} trajectories to the first hit, {}", ROMAN[*case as usize], st2.describe());
            let start = std::time::Instant::now();
            let r2 = ensemble::ensemble(sc, &rc2, n2, &d2, &|| eprint!("."))?;
            eprintln!(" {:.0} s", start.elapsed().as_secs_f64());
            table2_rows(&mut t2, *case, "first-hit", &st2, &r2.hits, &mut verdicts)?;
            t2.flush()?;
        }
    }
    for f in [t2, t3, series, dens, grid, dep, fib, prof] {
        f.finish()?;
    }
    check_verdicts(&verdicts)?;
    let files = [
        "jet_paper_table2.csv", "jet_paper_table3.csv", "jet_paper_series.csv", "jet_paper_density_xy.csv", "jet_paper_grids.csv",
        "jet_paper_deposition.csv", "jet_paper_fibre_radius.csv", "jet_paper_profiles.csv",
    ]
    .iter()
    .map(|f| ctx.data_file(f))
    .collect();
    let seeds: Vec<u64> = plan.scenes.iter().map(|(_, sc)| c.seed.unwrap_or_else(|| sc.spec.run.as_ref().map(|r| r.seed).unwrap_or(1))).collect();
    Ok(Computed {
        config: cfg.meta(t),
        seeds: serde_json::json!({ "per_case": seeds, "trajectory_i": "trajectory i of a case sees the noise and nozzle phase of global index i" }),
        files,
        extra: serde_json::json!({ "cases": details, "late": late_st.describe(), "stop_table2": format!("{:?}", Stop::FirstHit { max_time: 1.0 }) }),
    })
}

#[derive(Debug, Deserialize)]
struct T2 {
    case: u32,
    source: String,
    observable: String,
    unit: String,
    mean: f64,
    sd: f64,
    se: f64,
    trajectories: usize,
    dt_s: f64,
    paper_mean: f64,
    paper_sd: f64,
    delta: f64,
    tolerance: f64,
    inside: bool,
    #[serde(default)]
    scheme: String,
    #[serde(default = "nan")]
    tol: f64,
}

fn nan() -> f64 {
    f64::NAN
}

/// The step cell of a table row: `Δt` or `tol T` (adaptive).
fn step_cell(scheme: &str, dt: f64, tol: f64) -> String {
    let s = if scheme.is_empty() { "legacy-jetspin" } else { scheme };
    if tol.is_finite() { format!("{s}, tol {tol:e}") } else { format!("{s}, {dt:e}") }
}

#[derive(Debug, Deserialize)]
struct T3 {
    case: u32,
    observable: String,
    unit: String,
    mean: f64,
    sd_pooled: f64,
    se: f64,
    trajectories: usize,
    samples: u64,
    dt_s: f64,
    until_s: f64,
    paper_mean: f64,
    paper_sd: f64,
    delta: f64,
    tolerance: f64,
    inside: bool,
    sd_ratio: f64,
    #[serde(default)]
    scheme: String,
    #[serde(default = "nan")]
    tol: f64,
}

#[derive(Debug, Deserialize)]
struct SeriesRow {
    case: u32,
    t: f64,
    #[allow(dead_code)]
    trajectories: u64,
    lambda_mean: f64,
    tortuosity_mean: f64,
    speed_lead_mean: f64,
}

/// Display factor and unit: metres shown as cm.
fn scale(unit: &str) -> (f64, &str) {
    match unit {
        "m" => (100.0, "cm"),
        u => (1.0, u),
    }
}

/// Five significant digits, in exponent form outside [0.01, 10⁴).
fn fmt(v: f64) -> String {
    if !v.is_finite() || v == 0.0 {
        return format!("{v}");
    }
    if v.abs() < 1e-2 || v.abs() >= 1e4 {
        return format!("{v:.4e}");
    }
    let digits = (4 - v.abs().log10().floor() as i32).max(0) as usize;
    format!("{v:.digits$}")
}

pub fn plot(ctx: &Ctx) -> Result<Vec<PathBuf>> {
    let t2: Vec<T2> = common::read_csv(&ctx.data_file("jet_paper_table2.csv"))?;
    let t3: Vec<T3> = common::read_csv(&ctx.data_file("jet_paper_table3.csv"))?;
    let mut out = Vec::new();
    // The tables as markdown.
    let mut md = String::from("# The paper's Tables 2 and 3 (`experiments/jet_paper.rs`)\n\n");
    md.push_str("Ours: mean ± SD (SE) over the trajectories; paper: mean ± its bar. `inside`: |Δ| ≤ tolerance (`jetsde::jet::paper`).\n\n");
    md.push_str("## Table 2 (first hit)\n\n| case | source | scheme, Δt (s) or tol | N | observable | ours | paper | Δ | tolerance | inside |\n|---|---|---|---|---|---|---|---|---|---|\n");
    for r in &t2 {
        let (k, u) = scale(&r.unit);
        let m = k * r.mean;
        md.push_str(&format!(
            "| {} | {} | {} | {} | {} ({u}) | {} ± {} ({}) | {} ± {} | {} | {} | {} |\n",
            ROMAN[r.case as usize], r.source, step_cell(&r.scheme, r.dt_s, r.tol), r.trajectories, r.observable, fmt(m), fmt(k * r.sd), fmt(k * r.se), fmt(k * r.paper_mean), fmt(k * r.paper_sd),
            fmt(k * r.delta), fmt(k * r.tolerance), if r.inside { "yes" } else { "**no**" }
        ));
    }
    md.push_str("\n## Table 3 (stationary regime; SD = pooled samples, the paper's \"standard deviation of distribution\")\n\n| case | scheme, Δt (s) or tol | until (s) | N | samples | observable | ours | paper | Δ | tolerance | inside | SD ratio |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for r in &t3 {
        let (k, u) = scale(&r.unit);
        md.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} ({u}) | {} ± {} ({}) | {} ± {} | {} | {} | {} | {:.2} |\n",
            ROMAN[r.case as usize], step_cell(&r.scheme, r.dt_s, r.tol), r.until_s, r.trajectories, r.samples, r.observable, fmt(k * r.mean), fmt(k * r.sd_pooled), fmt(k * r.se), fmt(k * r.paper_mean),
            fmt(k * r.paper_sd), fmt(k * r.delta), fmt(k * r.tolerance), if r.inside { "yes" } else { "**no**" }, r.sd_ratio
        ));
    }
    let p = ctx.figure_file("jet_paper.md");
    std::fs::write(&p, md).with_context(|| format!("cannot write {}", p.display()))?;
    out.push(p);

    // Figs. 3 and 4: time-dependent means, with a vertical mark at each case's <t_first>.
    let series: Vec<SeriesRow> = common::read_csv(&ctx.data_file("jet_paper_series.csv"))?;
    let cases: Vec<u32> = {
        let mut v: Vec<u32> = series.iter().map(|r| r.case).collect();
        v.dedup();
        v
    };
    let t_first = |case: u32| t2.iter().find(|r| r.case == case && r.source == "late-runs" && r.observable == "t_first").map(|r| r.mean);
    type Get = fn(&SeriesRow) -> f64;
    let figs: [(&str, &str, &str, Get); 3] = [
        ("jet_paper_lambda_t.svg", "Fig. 3a: mean jet length <λ(t)>", "<λ> (cm)", |r| 100.0 * r.lambda_mean),
        ("jet_paper_tortuosity_t.svg", "Fig. 3b: mean tortuosity <Λ(t)>", "<Λ>", |r| r.tortuosity_mean),
        ("jet_paper_speed_t.svg", "Fig. 4: mean speed of the leading bead <υ(t)>", "<υ> (m/s)", |r| r.speed_lead_mean),
    ];
    for (file, title, ylab, get) in figs {
        let mut lines: Vec<Line> = Vec::new();
        for &k in &cases {
            let pts: Vec<(f64, f64, f64, f64)> = series.iter().filter(|r| r.case == k).map(|r| (r.t, get(r), get(r), get(r))).collect();
            let (lo, hi) = pts.iter().filter(|p| p.1.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| (a.0.min(p.1), a.1.max(p.1)));
            lines.push((format!("case {}", ROMAN[k as usize]), pts));
            if let Some(tf) = t_first(k) {
                lines.push((format!("<t_first> case {}", ROMAN[k as usize]), vec![(tf, lo, lo, lo), (tf, hi, hi, hi)]));
            }
        }
        out.push(case_lines(ctx, file, title, "t (s)", ylab, &lines)?);
    }

    // Fig. 5: density projections; Fig. 6: deposition maps (sparse cells on their grids).
    #[derive(Deserialize)]
    struct Grid {
        case: u32,
        map: String,
        nx: usize,
        ny: usize,
        x0_m: f64,
        y0_m: f64,
        cell_m: f64,
    }
    #[derive(Deserialize)]
    struct Cell {
        case: u32,
        i: usize,
        j: usize,
        probability: f64,
    }
    let grids: Vec<Grid> = common::read_csv(&ctx.data_file("jet_paper_grids.csv"))?;
    let dens: Vec<Cell> = common::read_csv(&ctx.data_file("jet_paper_density_xy.csv"))?;
    let dep: Vec<Cell> = common::read_csv(&ctx.data_file("jet_paper_deposition.csv"))?;
    for g in &grids {
        let (cells, file, title, xl, yl) = match g.map.as_str() {
            "density_xy" => (&dens, format!("jet_paper_density_case{}.svg", g.case), format!("Fig. 5, case {}: bead density projected on (x, y)", ROMAN[g.case as usize]), "x (cm)", "y (cm)"),
            "deposition_yz" => (&dep, format!("jet_paper_deposition_case{}.svg", g.case), format!("Fig. 6, case {}: deposition on the collector", ROMAN[g.case as usize]), "y (cm)", "z (cm)"),
            other => bail!("jet_paper_grids.csv: unknown map `{other}`"),
        };
        let mut vals = vec![0.0; g.nx * g.ny];
        for c in cells.iter().filter(|c| c.case == g.case) {
            if c.i >= g.nx || c.j >= g.ny {
                bail!("{}: case {} cell ({}, {}) outside its {}×{} grid", g.map, g.case, c.i, c.j, g.nx, g.ny);
            }
            vals[c.i + g.nx * c.j] = c.probability;
        }
        let (x1, y1) = (g.x0_m + g.nx as f64 * g.cell_m, g.y0_m + g.ny as f64 * g.cell_m);
        let p = ctx.figure_file(&file);
        maps::heatmap(&p, &title, (xl, 100.0 * g.x0_m, 100.0 * x1, g.nx), (yl, 100.0 * g.y0_m, 100.0 * y1, g.ny), &vals)?;
        out.push(p);
    }

    // Fig. 7: deposited fibre radius; Fig. 8: jet radius along s (median and IQR).
    #[derive(Deserialize)]
    struct Fib {
        case: u32,
        radius_low_m: f64,
        radius_high_m: f64,
        probability: f64,
    }
    let fib: Vec<Fib> = common::read_csv(&ctx.data_file("jet_paper_fibre_radius.csv"))?;
    let lines = per_case(&cases, &fib, |f| f.case, |f| {
        let r = 0.5e6 * (f.radius_low_m + f.radius_high_m);
        f.radius_high_m.is_finite().then_some((r, f.probability, f.probability, f.probability))
    });
    out.push(case_lines(ctx, "jet_paper_fibre_radius.svg", "Fig. 7: deposited fibre radius", "radius (µm)", "probability per bin", &lines)?);
    #[derive(Deserialize)]
    struct Prof {
        case: u32,
        s_low: f64,
        s_high: f64,
        radius_median_m: f64,
        radius_q25_m: f64,
        radius_q75_m: f64,
    }
    let prof: Vec<Prof> = common::read_csv(&ctx.data_file("jet_paper_profiles.csv"))?;
    let lines = per_case(&cases, &prof, |f| f.case, |f| Some((0.5 * (f.s_low + f.s_high), 1e6 * f.radius_median_m, 1e6 * f.radius_q25_m, 1e6 * f.radius_q75_m)));
    out.push(case_lines(ctx, "jet_paper_radius_s.svg", "Fig. 8: jet radius along s (median, IQR)", "s (0 = nozzle, 1 = leading bead)", "radius a (µm)", &lines)?);
    Ok(out)
}

type Line = (String, Vec<(f64, f64, f64, f64)>);

/// One line per case: the points `point` makes of that case's rows.
fn per_case<R>(cases: &[u32], rows: &[R], case: fn(&R) -> u32, point: impl Fn(&R) -> Option<(f64, f64, f64, f64)>) -> Vec<Line> {
    cases.iter().map(|&k| (format!("case {}", ROMAN[k as usize]), rows.iter().filter(|r| case(r) == k).filter_map(&point).collect())).collect()
}

/// Draw `lines` into the figure `file`.
fn case_lines(ctx: &Ctx, file: &str, title: &str, x_label: &str, y_label: &str, lines: &[Line]) -> Result<PathBuf> {
    let refs: Vec<(&str, Vec<(f64, f64, f64, f64)>)> = lines.iter().map(|(l, p)| (l.as_str(), p.clone())).collect();
    let p = ctx.figure_file(file);
    maps::lines(&p, title, x_label, y_label, &refs, false)?;
    Ok(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rule the quick tier enforces: every number inside except the expected misses, which
    /// must stay outside; either departure is an error that names the row.
    #[test]
    fn verdicts_fail_on_a_new_miss_and_on_a_fixed_expected_one() {
        let ok: Vec<Verdict> = vec![(2, 1, "late-runs".into(), "v_jet", false), (2, 1, "late-runs".into(), "t_first", true), (3, 2, "late-runs".into(), "theta_full_deg", true)];
        check_verdicts(&ok).unwrap();
        let new_miss: Vec<Verdict> = vec![(3, 2, "late-runs".into(), "theta_full_deg", false)];
        let e = check_verdicts(&new_miss).unwrap_err().to_string();
        assert!(e.contains("Table 3, case 2") && e.contains("theta_full_deg") && e.contains("outside"), "{e}");
        let fixed: Vec<Verdict> = vec![(2, 1, "first-hit".into(), "v_jet", true)];
        let e = check_verdicts(&fixed).unwrap_err().to_string();
        assert!(e.contains("expected miss is now inside"), "{e}");
    }
}
