//! The jet on an exact Brownian tree, adaptive jet runs, and time-step selection on a scene.

use jetsde::brownian::{BrownianPath, GridPath, rng::trajectory_key};
use jetsde::jet::model::JetModel;
use jetsde::jet::run::{self, JetPath, RunConfig, Stop};
use jetsde::jet::scene::Scene;
use jetsde::scheme::{self, SchemeName};
use jetsde::sde::{Diffusion, Sde};

fn scene(name: &str) -> Scene {
    Scene::load(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/scenes").join(name)).unwrap()
}

fn cfg(scheme: SchemeName, dt: f64, until: f64, seed: u64, path: JetPath) -> RunConfig {
    RunConfig { scheme, dt, stop: Stop::Time(until), seed, trajectory: 0, print_every: until, path, ..Default::default() }
}

/// Lead-bead position and velocity of a run.
fn lead(sc: &Scene, c: &RunConfig) -> (usize, [f64; 6]) {
    let (m, x) = run::run_to_state(sc, c).unwrap();
    let n = m.n();
    let r = JetModel::r(&x, n);
    let v = JetModel::v(&x, n, n);
    (n, [r.x, r.y, r.z, v.x, v.y, v.z])
}

/// The default path is the grid path, bit for bit: a run of `k` steps equals the same steps
/// taken by hand on a `GridPath` with one cell per step keyed by the trajectory and the
/// beads' permanent ids (before the first event, so no bead-set change intervenes).
#[test]
fn grid_default_is_the_grid_path_bit_for_bit() {
    let sc = scene("paper-case-2.toml");
    let (dt, k) = (1e-7, 200u64);
    let c = cfg(SchemeName::Sra3, dt, k as f64 * dt, 7, JetPath::default());
    assert_eq!(c.path, JetPath::Grid);
    let (m_run, x_run) = run::run_to_state(&sc, &c).unwrap();
    let (model, mut x) = JetModel::from_scene(&sc, 7, 0).unwrap();
    assert_eq!(m_run.n(), model.n(), "no bead-set change within the test span");
    let keys: Vec<u64> = (0..model.diffusion().noise_dim()).map(|j| model.noise_key(j)).collect();
    let mut path = GridPath::new(0.0, dt, trajectory_key(7, 0), &keys).unwrap();
    let mut sch = scheme::build(&model, SchemeName::Sra3, "jet").unwrap();
    let m = keys.len();
    let (mut dw, mut dz) = (vec![0.0; m], vec![0.0; m]);
    for i in 0..k {
        let (t0, t1) = (i as f64 * dt, (i + 1) as f64 * dt);
        path.increment(t0, t1, &mut dw, Some(&mut dz)).unwrap();
        sch.step(&model, t0, dt, &mut x, &dw, &dz);
    }
    assert_eq!(x.len(), x_run.len());
    for (a, b) in x.iter().zip(&x_run) {
        assert_eq!(a.to_bits(), b.to_bits());
    }
}

/// On a tree path, fixed-step runs at Δt, Δt/2, Δt/4 of one seed see one Brownian path, so
/// their distance from a fine reference (Δt/16) on that path shrinks as Δt falls; on the grid
/// path each Δt draws its own noise and the distance stays at the size of the noise.
///
/// Case II with insertion off (stage S1 of methods.md §5.5: one bead, every force and the
/// noise on, no events), SRA3, T = 2e-4 s, three seeds. Measured (lead-bead position, mean
/// over the seeds): tree 4.3e-14 m at 4e-8 s → 1.6e-15 m at 1e-8 s (slope ≈ 2.3); grid
/// ≈ 2e-7 m at every Δt. The assertions leave a wide margin: every seed's tree error must fall
/// from Δt to Δt/4, the mean by at least 4× (order ≥ 1 would give 4×), and the grid's
/// finest-step distance must exceed the tree's coarsest by 100× (it is ~10⁶×).
#[test]
fn tree_path_runs_converge_to_each_other() {
    let mut sc = scene("paper-case-2.toml");
    sc.spec.events.insertion = false;
    let t_end = 2e-4;
    let base = 4e-8;
    let s = SchemeName::Sra3;
    let tree = JetPath::tree_for(&[base, base / 16.0]).unwrap();
    assert_eq!(tree, JetPath::Tree { cell: base / 16.0 });
    let dist = |a: &[f64; 6], b: &[f64; 6]| (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt();
    let (mut tree_err, mut grid_err) = ([0.0; 3], [0.0; 3]);
    for seed in [1u64, 2, 3] {
        let (_, xr) = lead(&sc, &cfg(s, base / 16.0, t_end, seed, tree));
        let (_, xgr) = lead(&sc, &cfg(s, base / 16.0, t_end, seed, JetPath::Grid));
        let mut e = [0.0; 3];
        for (i, f) in [1.0, 2.0, 4.0].into_iter().enumerate() {
            let dt = base / f;
            e[i] = dist(&lead(&sc, &cfg(s, dt, t_end, seed, tree)).1, &xr);
            tree_err[i] += e[i] / 3.0;
            grid_err[i] += dist(&lead(&sc, &cfg(s, dt, t_end, seed, JetPath::Grid)).1, &xgr) / 3.0;
        }
        assert!(e[2] < e[0], "seed {seed}: tree errors {e:?} do not fall with Δt");
    }
    assert!(tree_err[2] * 4.0 < tree_err[0], "tree errors {tree_err:?}");
    assert!(grid_err[2] > 100.0 * tree_err[0], "grid {grid_err:?} vs tree {tree_err:?}");
}

/// Steps that are no dyadic refinement of each other have no common tree cell: a clear error.
#[test]
fn tree_for_rejects_unrelated_steps() {
    let e = JetPath::tree_for(&[1e-7, 3e-8]).unwrap_err().to_string();
    assert!(e.contains("steps") && e.contains("dyadic"), "{e}");
    assert!(JetPath::parse("lattice", 1e-9).unwrap_err().to_string().contains("grid"));
    assert!(JetPath::parse("tree", -1.0).unwrap_err().to_string().contains("--tree-cell"));
}

// ---------------------------------------------------------------------------------------------
// Adaptive jet runs
// ---------------------------------------------------------------------------------------------

use jetsde::jet::run::JetAdaptive;

/// Case II without its late-observable outputs (adaptive runs do not sample them).
fn case2() -> Scene {
    let mut sc = scene("paper-case-2.toml");
    sc.spec.outputs = None;
    sc
}

fn adaptive(scheme: SchemeName, tol: f64, until: Stop, seed: u64, path: JetPath) -> RunConfig {
    RunConfig { scheme, stop: until, seed, print_every: 1.0, path, adaptive: Some(JetAdaptive::new(tol)), ..Default::default() }
}

/// Adaptive runs on the tree converge to the fixed-step reference on the same path as the
/// tolerance falls (stage S1: case II, insertion off, noise on, T = 2e-4 s, SRA3 with its
/// embedded estimate). Measured (lead-bead position error against Δt = 2.5e-9 s, the same on
/// seeds 1–3 to two digits): 3.4e-8, 1.05e-9, 3.5e-11, 1.2e-12 m at tol 1e-2 … 1e-5 (34, 100,
/// 307, 958 steps): error ∝ tol^1.5. Asserted with margin: every decade of tol lowers the
/// error at least 5× on every seed, and tol 1e-5 is below 1e-11 m.
#[test]
fn adaptive_runs_converge_to_the_fixed_reference_on_the_same_path() {
    let mut sc = case2();
    sc.spec.events.insertion = false;
    let t_end = 2e-4;
    let s = SchemeName::Sra3;
    let tree = JetPath::Tree { cell: 2.5e-9 };
    let dist = |a: &[f64; 6], b: &[f64; 6]| (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt();
    for seed in [1u64, 2, 3] {
        let (_, xr) = lead(&sc, &cfg(s, 2.5e-9, t_end, seed, tree));
        let mut e = Vec::new();
        for tol in [1e-2, 1e-3, 1e-4, 1e-5] {
            let c = adaptive(s, tol, Stop::Time(t_end), seed, tree);
            let r = run::run(&sc, &c, None, &|_| {}).unwrap();
            let (_, x) = lead(&sc, &c);
            e.push(dist(&x, &xr));
            eprintln!("seed {seed} tol {tol:e}: error {:e} m, {:?}", e.last().unwrap(), r.adaptive.unwrap());
        }
        assert!(e.windows(2).all(|w| w[1] * 5.0 < w[0]) && e[3] < 1e-11, "seed {seed}: errors {e:?}");
    }
}

/// Collector contact inside adaptive steps (methods.md §2.5): the contact is located on the
/// Hermite interpolant, the step is cut there and redone on the bridge, so `t_first` is the
/// located time, not a step end. Case II with insertion off (one bead, noise on) and the
/// collector at 1 mm, first hit: the adaptive `t_first` at tol 1e-3 and 1e-5 against a fixed
/// Δt = 1e-8 s run on the same tree (itself locating the contact inside its step). Measured
/// (seed 4): t_first = 8.9709e-5 s; differences 1.3e-11 s (tol 1e-3, 79 steps) and 1.2e-14 s
/// (tol 1e-5, 760 steps, steps up to ~1e-7 s). Asserted: within 1e-10 s at tol 1e-5, with
/// steps longer than 1e-8 s, and the run ends at the located contact.
#[test]
fn collector_contact_is_located_inside_adaptive_steps() {
    let mut sc = case2();
    sc.spec.events.insertion = false;
    sc.spec.setup.collector_distance_m = 1e-3;
    let s = SchemeName::Sra3;
    let tree = JetPath::Tree { cell: 1e-9 };
    let first = Stop::FirstHit { max_time: 0.1 };
    let mut rc = cfg(s, 1e-8, 0.1, 4, tree);
    rc.stop = first;
    let r = run::run(&sc, &rc, None, &|_| {}).unwrap();
    let tf = r.first_hit.unwrap().t_first;
    for tol in [1e-3, 1e-5] {
        let a = run::run(&sc, &adaptive(s, tol, first, 4, tree), None, &|_| {}).unwrap();
        let rec = a.adaptive.unwrap();
        let ta = a.first_hit.unwrap().t_first;
        eprintln!("tol {tol:e}: t_first {ta:.12e} vs fixed {tf:.12e} (diff {:e}); {rec:?}", ta - tf);
        assert!(rec.events_located >= 1, "{rec:?}");
        assert_eq!(a.last.t, ta, "the run ends at the located contact");
        if tol == 1e-5 {
            assert!((ta - tf).abs() < 1e-10 && rec.h_largest > 1e-8, "{ta} vs {tf}, {rec:?}");
        }
    }
}

/// Bead insertion inside adaptive steps changes the state dimension: the release is located
/// and the step cut there, the path's keys follow the new bead set, and the run still
/// converges to the fixed-step reference on the same tree (common beads matched by id: the
/// oldest bead's position). Case II, noise on, T = 0.5 ms (7 releases), reference Δt = 2e-9 s.
/// Measured (seed 5): lead-bead error 1.0e-7 m at tol 1e-3 (469 steps), 2.7e-8 m at tol 1e-4
/// (1436 steps); at T = 1 ms the error stopped falling below tol 1e-4 (3.3e-8 m at 1e-4,
/// 3.9e-8 m at 1e-5): a floor from the events (the reference releases at its step ends, up to
/// 2e-9 s late, and the path forgets its sub-lattice points at each bead-set change).
/// Asserted: same bead count as the reference, every release located, error < 1e-6 m at 1e-4.
#[test]
fn insertion_inside_adaptive_steps_follows_the_bead_set() {
    let sc = case2();
    let s = SchemeName::Sra3;
    let tree = JetPath::Tree { cell: 1e-9 };
    let t_end = 5e-4;
    let (nr, xr) = lead(&sc, &cfg(s, 2e-9, t_end, 5, tree));
    let dist = |a: &[f64; 6], b: &[f64; 6]| (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt();
    let mut errs = Vec::new();
    for tol in [1e-3, 1e-4] {
        let c = adaptive(s, tol, Stop::Time(t_end), 5, tree);
        let r = run::run(&sc, &c, None, &|_| {}).unwrap();
        let (n, x) = lead(&sc, &c);
        let e = dist(&x, &xr);
        eprintln!("tol {tol:e}: n {n} vs {nr}, lead error {e:e} m; {:?}", r.adaptive.unwrap());
        assert_eq!(n, nr, "tol {tol}: bead count");
        assert!(r.adaptive.unwrap().events_located as usize + 1 >= n, "every release located");
        errs.push(e);
    }
    assert!(errs[1] < 1e-6, "lead-bead error {errs:?} m at tol 1e-4 (l_step = 2e-4 m)");
}

/// Bad adaptive settings are clear errors naming the key; the step budget and h_min stop a
/// run with their own errors instead of hanging.
#[test]
fn adaptive_errors_are_clear() {
    let sc = case2();
    let s = SchemeName::Sra3;
    let stop = Stop::Time(1e-4);
    let e = run::run(&sc, &adaptive(s, 1e-3, stop, 1, JetPath::Grid), None, &|_| {}).unwrap_err().to_string();
    assert!(e.contains("--path") && e.contains("tree"), "{e}");
    let e = run::run(&sc, &adaptive(s, -1.0, stop, 1, JetPath::Tree { cell: 1e-9 }), None, &|_| {}).unwrap_err().to_string();
    assert!(e.contains("--tol"), "{e}");
    let mut c = adaptive(jetsde::jet::schemes::LEGACY, 1e-3, stop, 1, JetPath::Tree { cell: 1e-9 });
    c.adaptive.as_mut().unwrap().estimator = jetsde::study::Estimator::Embedded;
    let e = run::run(&sc, &c, None, &|_| {}).unwrap_err().to_string();
    assert!(e.contains("embedded") && e.contains("doubling"), "{e}");
    let mut c = adaptive(s, 1e-3, stop, 1, JetPath::Tree { cell: 1e-9 });
    c.adaptive.as_mut().unwrap().max_steps = 5;
    assert!(matches!(run::run(&sc, &c, None, &|_| {}), Err(jetsde::error::Error::MaxSteps { .. })));
    let mut c = adaptive(s, 1e-14, stop, 1, JetPath::Tree { cell: 1e-9 });
    c.adaptive.as_mut().unwrap().pi.h_min_rel = 1e-3;
    assert!(matches!(run::run(&sc, &c, None, &|_| {}), Err(jetsde::error::Error::StepSizeTooSmall { .. })));
    // An adaptive run samples the late window at fixed times: without an interval it is
    // refused, naming the key.
    let mut late = scene("paper-case-2.toml");
    late.spec.outputs.as_mut().unwrap().sample_every_s = None;
    let e = run::run(&late, &adaptive(s, 1e-3, stop, 1, JetPath::Tree { cell: 1e-9 }), None, &|_| {}).unwrap_err().to_string();
    assert!(e.contains("outputs.sample_every_s"), "{e}");
}

/// Per trajectory: (stationary Θ, λ, Λ_collector; deposited contacts, their mean distance from
/// the axis; λ of the series at its last print time), and whether every late output was built.
fn late_record(sc: &Scene, c: &RunConfig, dir: &std::path::Path) -> ([f64; 6], bool) {
    let mut c = c.clone();
    c.series_file = Some(dir.join("series.csv"));
    std::fs::create_dir_all(dir).unwrap();
    let r = run::run(sc, &c, Some(dir), &|_| {}).unwrap();
    let late = r.late.as_ref().unwrap();
    let st = r.stationary.unwrap();
    let dep = late.deposition.as_ref().unwrap();
    let (mut n, mut rsum) = (0u64, 0.0);
    for (k, &cnt) in dep.counts.iter().enumerate() {
        let (iy, iz) = (k % dep.side, k / dep.side);
        let (y, z) = (-dep.half_width + (iy as f64 + 0.5) * dep.cell, -dep.half_width + (iz as f64 + 0.5) * dep.cell);
        n += cnt;
        rsum += cnt as f64 * (y * y + z * z).sqrt();
    }
    let series = std::fs::read_to_string(dir.join("series.csv")).unwrap();
    let last = series.lines().last().unwrap().split(',').nth(7).unwrap().parse::<f64>().unwrap();
    let all = late.profiles.is_some() && late.density.is_some() && late.fibre_radius.is_some() && dir.join("deposition.csv").exists() && dir.join("stationary.csv").exists();
    ([st.theta_full_deg.mean, st.lambda.mean, st.tortuosity_collector.mean, n as f64, rsum / n.max(1) as f64, last], all)
}

/// Adaptive and fixed jet runs write the same outputs (issue 15 item 2): the late window's
/// stationary Θ, λ, Λ, the deposition map and the series of an adaptive SRA3 run agree with
/// fixed legacy-jetspin at Δt = 1e-7 s on the same Brownian trees, within their 95 % intervals.
/// Case II shortened to a 4 cm collector (t_first ≈ 3.4 ms), the window from t_first + 3 ms to
/// 12 ms, four trajectories, tol 2.37e-3 (the tolerance `jetsde dt --scene` chose for case
/// II's first hit, README). Each ensemble's 95 % interval is mean ± t(0.975, 3)·SE with the SE
/// between the four trajectories (t = 3.182: four values give a wide interval, which is what
/// four trajectories can say); asserted: each ensemble's mean lies inside the other's
/// interval, for every quantity. The full-size run (`jetsde ensemble paper-case-2.toml
/// --trajectories 4 --adaptive --tol 2.37e-3 --scheme sra3 --until 0.05`) is in the README.
#[test]
fn adaptive_and_fixed_runs_record_the_same_late_window() {
    use rayon::prelude::*;
    let src = std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/scenes/paper-case-2.toml")).unwrap();
    let text = src.replace("collector_distance_m = 0.16", "collector_distance_m = 0.04").replace("after_first_hit_s = 0.01", "after_first_hit_s = 0.003");
    assert_ne!(text, src);
    let sc = Scene::parse(&text, "case-2-4cm").unwrap();
    let tree = JetPath::Tree { cell: 1e-9 };
    let until = Stop::Time(0.012);
    let root = std::env::temp_dir().join(format!("jetsde-late-adaptive-{}", std::process::id()));
    let runs: Vec<(bool, u64)> = (0..4).flat_map(|i| [(false, i), (true, i)]).collect();
    let out: Vec<([f64; 6], bool)> = runs
        .par_iter()
        .map(|&(ad, i)| {
            let mut c = if ad { adaptive(SchemeName::Sra3, 2.37e-3, until, 21, tree) } else { cfg(jetsde::jet::schemes::LEGACY, 1e-7, 0.012, 21, tree) };
            c.trajectory = i;
            c.print_every = 1e-3;
            late_record(&sc, &c, &root.join(format!("{}-{i}", if ad { "adaptive" } else { "fixed" })))
        })
        .collect();
    assert!(out.iter().all(|o| o.1), "every run writes every late output");
    let names = ["theta_full_deg", "lambda_stationary", "tortuosity_collector", "deposited", "deposition_radius", "series_lambda_last"];
    let t975 = 3.182;
    for (q, name) in names.iter().enumerate() {
        let stats = |ad: bool| {
            let v: Vec<f64> = runs.iter().zip(&out).filter(|(r, _)| r.0 == ad).map(|(_, o)| o.0[q]).collect();
            let m = v.iter().sum::<f64>() / 4.0;
            let sd = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / 3.0).sqrt();
            (m, t975 * sd / 2.0, v)
        };
        let ((ma, ha, va), (mf, hf, vf)) = (stats(true), stats(false));
        eprintln!("{name}: adaptive {ma:.5e} ± {ha:.2e} {va:?}; fixed {mf:.5e} ± {hf:.2e} {vf:?}");
        assert!((ma - mf).abs() <= ha.min(hf), "{name}: adaptive {ma} ± {ha}, fixed {mf} ± {hf}");
    }
    let _ = std::fs::remove_dir_all(&root);
}
