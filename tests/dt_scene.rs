//! `jetsde dt --scene` and `jetsde work-precision --scene`: time-step selection and
//! work–precision on a jet scene, by the relative error of the first-hit observables t_first
//! and λ(t_first) against a fine reference on the same exact Brownian tree path.
//!
//! The scene is the paper's case II with the collector at 2 cm (t_first ≈ 1.4 ms, λ ≈ 2.2 cm,
//! ~0.3 s CPU per run at Δt = 1e-7 s), written to a temporary file: every event of the full
//! case (releases, the leading bead's contact) happens, at a hundredth of its cost.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use jetsde::jet::run::{self, JetPath, RunConfig, Stop};
use jetsde::jet::scene::Scene;

mod csv_rows;
use csv_rows::read_csv;

fn jetsde() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_jetsde"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("jetsde-dt-scene-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Case II with the collector at `distance` (its `[outputs]` table kept: the studies drop it).
fn short_scene(dir: &Path, distance: f64, collector: bool) -> PathBuf {
    let src = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/scenes/paper-case-2.toml")).unwrap();
    let mut s = src.replace("collector_distance_m = 0.16", &format!("collector_distance_m = {distance}"));
    assert_ne!(s, src, "the case II scene no longer spells its collector distance as expected");
    if !collector {
        s = s.replace("collector = true", "collector = false");
    }
    let p = dir.join(if collector { "short.toml" } else { "no-collector.toml" });
    std::fs::write(&p, s).unwrap();
    p
}

fn f(r: &HashMap<String, String>, k: &str) -> f64 {
    r.get(k).unwrap_or_else(|| panic!("column {k} missing")).parse().unwrap_or_else(|_| panic!("{k} = {:?}", r[k]))
}

/// End to end on the short scene: legacy-jetspin fixed, SRA3 adaptive, 5 paths, reference
/// legacy-jetspin at 5e-8 s (checked at 2.5e-8 s on 2 paths), tolerance t_first 5e-4 and
/// λ 3e-3 (relative).
///
/// Checked: the CSV columns (one row per observable, `error_kind` relative); the recommended
/// step meets the criterion on its own level data (CI upper end ≤ tolerance for both
/// observables at it and at every finer ladder step) and the next coarser step does not; the
/// error at the recommended step **recomputed here** from library runs (the same seed, tree
/// cell and trajectories, the reference at its step) equals the one reported, to round-off —
/// so the ladder ran on the documented paths against the documented reference; and the
/// adaptive run at the chosen tolerance meets the tolerance with fewer drift evaluations than
/// the recommended fixed step. Measured (this seed): h = 2e-7 s, t_first 3.6e-4 and λ 5.8e-4
/// (CI upper 5.0e-4, 9.5e-4; at 4e-7 s t_first's is 7.3e-4), 20 769 drift evaluations; SRA3
/// at tol 7.5e-3: t_first 1.6e-4, λ 6.6e-4 (CI upper 1.3e-3), 1 519 evaluations. Everything
/// is deterministic (fixed seed, results reduced in path order), so these comparisons cannot
/// flip from run to run; the assertions are the claims the command makes, not the measured
/// values.
#[test]
fn dt_scene_end_to_end_recommends_a_step_that_meets_its_criterion() {
    let dir = tmp("e2e");
    let scene = short_scene(&dir, 0.02, true);
    let out = dir.join("out");
    let o = jetsde()
        .args(["dt", "--scene"])
        .arg(&scene)
        .args(["--scheme", "legacy-jetspin", "--adaptive-scheme", "sra3", "--tol", "t_first=5e-4,lambda=3e-3"])
        .args(["--dts", "8e-7,4e-7,2e-7,1e-7", "--paths", "5", "--reference-dt", "5e-8", "--seed", "3", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}\n{stdout}", String::from_utf8_lossy(&o.stderr));
    let rows = read_csv(&out.join("dt.csv"));
    assert_eq!(rows.len(), 2, "one row per observable");
    for c in ["scheme", "h_recommended", "error", "ci_high", "adaptive_tol", "drift_evals_fixed", "drift_evals_adaptive", "observable", "error_kind", "unit", "target"] {
        assert!(rows[0].contains_key(c), "dt.csv lacks {c}");
    }
    let obs: Vec<&str> = rows.iter().map(|r| r["observable"].as_str()).collect();
    assert_eq!(obs, ["t_first", "lambda"]);
    assert!(rows.iter().all(|r| r["error_kind"] == "relative" && r["scheme"] == "legacy-jetspin" && r["adaptive_scheme"] == "sra3"));
    let h = f(&rows[0], "h_recommended");
    assert_eq!(h, f(&rows[1], "h_recommended"));
    let tol = |o: &str| if o == "t_first" { 5e-4 } else { 3e-3 };
    for r in &rows {
        assert_eq!(f(r, "target"), tol(&r["observable"]));
        assert!(f(r, "ci_high") <= f(r, "target") && f(r, "error") <= f(r, "ci_high"), "{r:?}");
        assert!(f(r, "adaptive_ci_high") <= f(r, "target"), "{r:?}");
        assert!(f(r, "drift_evals_adaptive") < f(r, "drift_evals_fixed"), "{r:?}");
    }

    // The criterion on the ladder's own data: at h and every finer step every observable
    // meets; the next coarser step has an observable that does not.
    let levels: Vec<_> = read_csv(&out.join("dt_levels.csv")).into_iter().filter(|l| l["stage"] == "1").collect();
    assert_eq!(levels.len(), 8, "4 steps × 2 observables");
    for l in &levels {
        let meets = f(l, "ci_high") <= tol(&l["target"]);
        assert_eq!(l["meets"], meets.to_string(), "{l:?}");
        if f(l, "h") <= h {
            assert!(meets, "a step at or below the recommended one fails: {l:?}");
        }
    }
    let coarser = levels.iter().filter(|l| f(l, "h") > h).map(|l| f(l, "h")).fold(f64::INFINITY, f64::min);
    if coarser.is_finite() {
        assert!(levels.iter().any(|l| f(l, "h") == coarser && l["meets"] == "false"), "the next coarser step {coarser} meets too");
    }

    // The error at h recomputed from library runs on the same paths.
    let meta: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("meta.json")).unwrap()).unwrap();
    let cell = meta["config"]["runs"]["cell"].as_f64().unwrap();
    let sc = Scene::load(&scene).unwrap();
    let hit = |dt: f64, p: u64| {
        let c = RunConfig { scheme: jetsde::jet::schemes::LEGACY, dt, stop: Stop::FirstHit { max_time: 1.0 }, seed: 3, trajectory: p, print_every: 1.0, path: JetPath::Tree { cell }, ..RunConfig::default() };
        run::run(&sc, &c, None, &|_| {}).unwrap().first_hit.unwrap()
    };
    let (mut et, mut el) = (0.0, 0.0);
    for p in 0..5 {
        let (a, r) = (hit(h, p), hit(5e-8, p));
        et += (a.t_first - r.t_first).abs() / r.t_first / 5.0;
        el += (a.lambda - r.lambda).abs() / r.lambda / 5.0;
    }
    for (r, e) in rows.iter().zip([et, el]) {
        assert!((f(r, "error") - e).abs() <= 1e-9 * e, "{}: reported {} vs recomputed {e}", r["observable"], r["error"]);
    }

    // The other files.
    let ad = read_csv(&out.join("dt_adaptive.csv"));
    assert!(ad.len() >= 4 && ad.iter().all(|r| r["scheme"] == "sra3"));
    let paths = read_csv(&out.join("dt_paths.csv"));
    assert!(paths.iter().all(|r| r["status"] == "ok"), "a path failed");
    let svg = std::fs::read_to_string(out.join("dt.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("recommended h") && svg.contains("tolerance t_first"));
    assert!(stdout.contains("fixed") && stdout.contains("adaptive sra3"), "{stdout}");
}

/// `--verify N` re-runs the recommended step and the chosen tolerance on N independent paths
/// (another seed) and reports their errors beside the selection's: the stage-2 rows exist, use
/// the verification seed, and the verification columns of dt.csv are filled.
#[test]
fn dt_scene_verify_runs_independent_paths() {
    let dir = tmp("verify");
    let scene = short_scene(&dir, 0.02, true);
    let out = dir.join("out");
    let o = jetsde()
        .args(["dt", "--scene"])
        .arg(&scene)
        .args(["--scheme", "legacy-jetspin", "--adaptive-scheme", "sra3", "--tol", "t_first=1e-3,lambda=1e-2", "--tol-bisections", "0"])
        .args(["--dts", "4e-7,2e-7", "--paths", "3", "--reference-dt", "5e-8", "--reference-check-paths", "1", "--verify", "3", "--verify-seed", "9", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = read_csv(&out.join("dt.csv"));
    for r in &rows {
        assert_eq!(r["verify_seed"], "9");
        assert_eq!(r["verify_paths"], "3");
        assert!(f(r, "verify_error").is_finite() && f(r, "verify_adaptive_error").is_finite(), "{r:?}");
        assert!(["true", "false"].contains(&r["verify_meets"].as_str()));
    }
    let paths = read_csv(&out.join("dt_paths.csv"));
    let verify: Vec<_> = paths.iter().filter(|r| r["seed"] == "9").collect();
    // 3 references + 3 at the recommended step + 3 adaptive.
    assert_eq!(verify.len(), 9, "{verify:?}");
    assert!(read_csv(&out.join("dt_levels.csv")).iter().any(|l| l["stage"] == "2"));
}

/// `--kind weak` on a scene: each level's error is `|mean_i (q_h − q_ref)/|q_ref||` over the
/// paths, recomputed here from the runs in `dt_paths.csv` (signed differences per trajectory,
/// reference at its step), and never above the strong error of the same runs (triangle
/// inequality), which a strong run on the same seed reports.
#[test]
fn dt_scene_weak_error_is_the_bias_of_the_mean() {
    let dir = tmp("weak");
    let scene = short_scene(&dir, 0.02, true);
    let run = |kind: &str| {
        let out = dir.join(kind);
        let o = jetsde()
            .args(["dt", "--scene"])
            .arg(&scene)
            .args(["--scheme", "legacy-jetspin", "--no-adaptive", "--kind", kind, "--tol", "1e-2"])
            .args(["--dts", "4e-7,2e-7", "--paths", "4", "--reference-dt", "5e-8", "--reference-check-paths", "1", "--seed", "5", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{kind}: {}", String::from_utf8_lossy(&o.stderr));
        out
    };
    let (weak, strong) = (run("weak"), run("strong"));
    assert!(read_csv(&weak.join("dt.csv")).iter().all(|r| r["kind"] == "weak"));
    let paths = read_csv(&weak.join("dt_paths.csv"));
    let at = |h: f64, traj: &str| paths.iter().find(|r| f(r, "h") == h && r["trajectory"] == traj && r["seed"] == "5").unwrap_or_else(|| panic!("no run h = {h}, trajectory {traj}"));
    let (wl, sl) = (read_csv(&weak.join("dt_levels.csv")), read_csv(&strong.join("dt_levels.csv")));
    for h in [4e-7, 2e-7] {
        for obs in ["t_first", "lambda"] {
            let d: Vec<f64> = (0..4).map(|i| {
                let (q, r) = (f(at(h, &i.to_string()), obs), f(at(5e-8, &i.to_string()), obs));
                (q - r) / r.abs()
            }).collect();
            let want = (d.iter().sum::<f64>() / 4.0).abs();
            let pick = |l: &[HashMap<String, String>]| f(l.iter().find(|r| f(r, "h") == h && r["target"] == obs && r["stage"] == "1").unwrap(), "error");
            let (w, st) = (pick(&wl), pick(&sl));
            assert!((w - want).abs() <= 1e-9 * want.max(1e-300), "{obs} at {h}: weak {w} vs recomputed {want}");
            assert!(w <= st * (1.0 + 1e-12), "{obs} at {h}: weak {w} above strong {st}");
        }
    }
}

/// `jetsde work-precision --scene` writes fixed and adaptive rows with intervals against run
/// time and drift evaluations, both figures, every path's runs and meta.json.
#[test]
fn work_precision_scene_writes_its_files() {
    let dir = tmp("wp");
    let scene = short_scene(&dir, 0.02, true);
    let out = dir.join("out");
    let o = jetsde()
        .args(["work-precision", "--scene"])
        .arg(&scene)
        .args(["--schemes", "legacy-jetspin,sra3", "--dts", "4e-7,2e-7", "--adaptive", "--tols", "1e-2,1e-3", "--paths", "3"])
        .args(["--reference-dt", "5e-8", "--reference-check-paths", "1", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let fixed = read_csv(&out.join("work_precision.csv"));
    assert_eq!(fixed.len(), 2 * 2 * 2, "schemes × steps × observables");
    for c in ["scheme", "h", "error", "ci_low", "ci_high", "seconds_median", "drift_evals", "observable", "error_kind"] {
        assert!(fixed[0].contains_key(c), "work_precision.csv lacks {c}");
    }
    assert!(fixed.iter().all(|r| f(r, "error").is_finite() && f(r, "drift_evals") > 0.0 && f(r, "seconds_median") > 0.0));
    let ad = read_csv(&out.join("work_precision_adaptive.csv"));
    assert_eq!(ad.len(), 2 * 2 * 2);
    assert!(ad.iter().all(|r| f(r, "tol") > 0.0 && f(r, "error").is_finite()));
    // A tenfold tighter tolerance costs more drift evaluations.
    let evals = |s: &str, t: &str| ad.iter().find(|r| r["scheme"] == s && r["tol"] == t).map(|r| f(r, "drift_evals")).unwrap();
    assert!(evals("sra3", "1e-3") > evals("sra3", "1e-2"));
    for fig in ["work_precision.svg", "work_precision_evals.svg"] {
        assert!(std::fs::read_to_string(out.join(fig)).unwrap().starts_with("<svg"), "{fig}");
    }
    // 3 references + 1 check + 3 paths × (2 steps + 2 tolerances) × 2 schemes.
    assert_eq!(read_csv(&out.join("work_precision_paths.csv")).len(), 3 + 1 + 3 * 4 * 2);
    let meta: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("meta.json")).unwrap()).unwrap();
    assert_eq!(meta["command"], "work-precision");
}

/// Bad input is a clear error naming the flag and what is valid, before any run.
#[test]
fn dt_scene_bad_input_is_a_clear_error() {
    let dir = tmp("bad");
    let scene = short_scene(&dir, 0.02, true);
    let nocoll = short_scene(&dir, 0.02, false);
    let out = dir.join("out");
    let err = |extra: &[&str], scene: &Path| -> String {
        let o = jetsde().args(["dt", "--scene"]).arg(scene).args(["--scheme", "legacy-jetspin"]).args(extra).arg("--out").arg(&out).output().unwrap();
        assert!(!o.status.success(), "{extra:?} succeeded");
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let e = err(&["--tol", "1e-3", "--observable", "speed"], &scene);
    assert!(e.contains("--observable") && e.contains("speed") && e.contains("t_first, lambda"), "{e}");
    for t in ["0", "-1e-3", "t_first=0", "inf"] {
        let e = err(&["--tol", t], &scene);
        assert!(e.contains("--tol") && e.contains("positive"), "{t}: {e}");
    }
    let e = err(&["--tol", "t_first=1e-3,speed=1"], &scene);
    assert!(e.contains("speed") && e.contains("t_first, lambda"), "{e}");
    let e = err(&["--tol", "t_first=1e-3", "--observable", "t_first,lambda"], &scene);
    assert!(e.contains("--tol") && e.contains("lambda"), "{e}");
    let e = err(&["--tol", "1e-3"], &nocoll);
    assert!(e.contains("--scene") && e.contains("collector") && e.contains("t_first"), "{e}");
    let e = err(&["--tol", "1e-3", "--dts", "1e-7,-1"], &scene);
    assert!(e.contains("--dts"), "{e}");
    let e = err(&["--tol", "1e-3"], &dir.join("missing.toml"));
    assert!(e.contains("missing.toml"), "{e}");
    let e = err(&["--tol", "1e-3", "--adaptive-scheme", "sra3", "--estimator", "embeded"], &scene);
    assert!(e.contains("embeded"), "{e}");
    // The same for work-precision.
    let o = jetsde().args(["work-precision", "--scene"]).arg(&scene).args(["--schemes", "sra3", "--observable", "speed", "--out"]).arg(&out).output().unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && e.contains("--observable") && e.contains("speed"), "{e}");
    let o = jetsde().args(["work-precision", "--scene"]).arg(&nocoll).args(["--schemes", "sra3", "--out"]).arg(&out).output().unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && e.contains("collector"), "{e}");
}
