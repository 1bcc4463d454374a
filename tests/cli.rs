//! The command-line contract that other tools script against.

use std::process::Command;

fn jetsde() -> Command {
    Command::new(env!("CARGO_BIN_EXE_jetsde"))
}

fn header(path: &std::path::Path) -> Vec<String> {
    let s = std::fs::read_to_string(path).unwrap();
    s.lines().next().unwrap().split(',').map(String::from).collect()
}

#[test]
fn convergence_writes_the_four_files() {
    let dir = std::env::temp_dir().join(format!("jetsde-cli-conv-{}", std::process::id()));
    let out = jetsde()
        .args(["convergence", "--problem", "ou", "--schemes", "em,sra1", "--kind", "strong", "--steps", "8,16,32,64", "--paths", "50", "--seed", "3", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let h = header(&dir.join("convergence.csv"));
    for c in ["scheme", "h", "error", "ci_low", "ci_high", "paths"] {
        assert!(h.contains(&c.to_string()), "convergence.csv lacks {c}: {h:?}");
    }
    assert_eq!(std::fs::read_to_string(dir.join("convergence.csv")).unwrap().lines().count(), 1 + 2 * 4);
    let h = header(&dir.join("orders.csv"));
    assert_eq!(&h[..4], &["scheme", "order", "ci_low", "ci_high"]);
    let svg = std::fs::read_to_string(dir.join("convergence.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("step size h") && svg.contains("sra1"));
    let meta: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("meta.json")).unwrap()).unwrap();
    assert_eq!(meta["seed"], 3);
    assert!(meta["run"]["commit"].is_string() && meta["run"]["wall_seconds"].is_number());
    assert_eq!(meta["problem"]["name"], "ou");
}

#[test]
fn weak_convergence_and_work_precision() {
    let dir = std::env::temp_dir().join(format!("jetsde-cli-wp-{}", std::process::id()));
    let out = jetsde()
        .args(["convergence", "--problem", "gbm-weak", "--schemes", "em", "--kind", "weak", "--steps", "4,8,16", "--paths", "200", "--out"])
        .arg(dir.join("weak"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(header(&dir.join("weak/convergence.csv")).contains(&"bias".to_string()));
    let out = jetsde()
        .args(["work-precision", "--problem", "ou", "--schemes", "em,sra3", "--steps", "8,16,32", "--paths", "40", "--timing-paths", "10", "--repeats", "3", "--out"])
        .arg(dir.join("wp"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let h = header(&dir.join("wp/work_precision.csv"));
    for c in ["scheme", "h", "error", "ci_low", "ci_high", "seconds_median", "seconds_iqr", "drift_evals"] {
        assert!(h.contains(&c.to_string()), "work_precision.csv lacks {c}");
    }
    let body = std::fs::read_to_string(dir.join("wp/work_precision.csv")).unwrap();
    // sra3 costs three drift evaluations per step: 3 · 32 at n = 32.
    assert!(body.lines().any(|l| l.starts_with("sra3,") && l.split(',').nth(7) == Some("96")), "{body}");
    assert!(dir.join("wp/work_precision.svg").exists());
}

#[test]
fn bad_arguments_say_what_is_valid() {
    let out = jetsde().args(["convergence", "--problem", "ou", "--schemes", "rk4", "--out", "/tmp/x"]).output().unwrap();
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("rk4") && e.contains("sra3") && e.contains("platen15"), "{e}");

    let out = jetsde().args(["convergence", "--problem", "gbm", "--schemes", "sra1", "--out", "/tmp/x"]).output().unwrap();
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("sra1") && e.contains("gbm") && e.contains("additive"), "{e}");

    let out = jetsde().args(["convergence", "--problem", "bogus", "--schemes", "em", "--out", "/tmp/x"]).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("double-well"));

    let out = jetsde().args(["convergence", "--problem", "ou", "--schemes", "em", "--steps", "8", "--out", "/tmp/x"]).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("at least two"));

    let out = jetsde().args(["convergence", "--problem", "ou", "--schemes", "em", "--kind", "medium", "--out", "/tmp/x"]).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("strong"));
}

/// A run without end (`--until inf`, `nan`) or a non-finite `--print-every` is refused before
/// it starts, naming the flag and what is valid (it used to run forever).
#[test]
fn endless_runs_are_refused() {
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/experiments/scenes/paper-case-2.toml");
    let dir = std::env::temp_dir().join(format!("jetsde-endless-{}", std::process::id()));
    for (flag, value) in [("--until", "inf"), ("--until", "NaN"), ("--until", "0"), ("--print-every", "inf"), ("--print-every", "0")] {
        let out = jetsde().args(["run", scene, "--dt", "1e-6", flag, value, "--out"]).arg(&dir).output().unwrap();
        assert!(!out.status.success(), "{flag} {value} was accepted");
        let e = String::from_utf8_lossy(&out.stderr);
        assert!(e.contains(flag) && e.contains("finite"), "{flag} {value}: `{e}`");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn list_and_help() {
    let out = jetsde().arg("list").output().unwrap();
    let s = String::from_utf8_lossy(&out.stdout);
    for n in ["em", "milstein", "platen15", "sra1", "sra3", "heun-weak2", "ou", "gbm", "kubo", "maxwell", "dumbbell", "tilted-drag", "drag-langevin"] {
        assert!(s.contains(n), "list lacks {n}");
    }
    let out = jetsde().arg("--help").output().unwrap();
    let s = String::from_utf8_lossy(&out.stdout);
    for c in ["convergence", "work-precision", "list"] {
        assert!(s.contains(c), "--help lacks {c}");
    }
}

/// An ensemble's summary line names how it stepped: the tolerance of an adaptive ensemble (its
/// `dt` is unused), the step of a fixed one.
#[test]
fn ensemble_summary_names_adaptive_tolerance_or_step() {
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/experiments/scenes/drag-bead.toml");
    for (extra, want) in [(&["--path", "tree", "--adaptive", "--tol", "1e-2", "--scheme", "sra3"][..], "adaptive, tol = 1e-2"), (&["--dt", "1e-5"][..], "dt = 1e-5 s")] {
        let dir = std::env::temp_dir().join(format!("jetsde-cli-ens-{}-{}", std::process::id(), want.len()));
        let out = jetsde().args(["ensemble", scene, "--trajectories", "2", "--until", "0.0005"]).args(extra).arg("--out").arg(&dir).output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let stdout = String::from_utf8_lossy(&out.stdout);
        let line = stdout.lines().find(|l| l.contains("trajectories")).unwrap_or_else(|| panic!("no summary line: {stdout}"));
        assert!(line.contains(want), "{line}");
        assert_eq!(line.contains("dt ="), !extra.contains(&"--adaptive"), "{line}");
    }
}

/// `jetsde list` names the jet's own schemes beside the generic ones (they are accepted by
/// `run`, `ensemble` and `dt --scene`).
#[test]
fn list_names_the_jet_schemes() {
    let out = jetsde().arg("list").output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    let jet = text.split("Jet-only schemes").nth(1).expect("a jet-only section");
    for name in ["legacy-jetspin", "imex ", "imex-faer"] {
        assert!(jet.lines().any(|l| l.trim_start().starts_with(name)), "no row for {name}:\n{jet}");
    }
    for name in ["sra3", "baoab-j"] {
        assert!(text.split("Jet-only schemes").next().unwrap().contains(name), "{name} missing");
    }
}

/// A run whose state overflows (tests/jet_scenes/diverges.toml: τ = 1e-8 s under EM at
/// h = 1e-6 s, no collector) stops non-zero with the typed divergence: the time, step, bead
/// and block, the largest force at that bead and (when the last healthy state allows one) a
/// stable step, in the message and in error.json; the series written so far stays (as
/// `timeseries.csv.partial`), and no result.json claims a finished run (one from an earlier
/// run into the directory is removed).
#[test]
fn a_divergence_is_named_diagnosed_and_keeps_what_was_written() {
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/jet_scenes/diverges.toml");
    let dir = std::env::temp_dir().join(format!("jetsde-diverges-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("result.json"), "{}").unwrap(); // as if left by an earlier run
    let out = jetsde().args(["run", scene, "--scheme", "em", "--dt", "1e-6", "--until", "0.01", "--out"]).arg(&dir).output().unwrap();
    assert!(!out.status.success(), "the diverging run exited 0");
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(!e.contains("panicked"), "{e}");
    for want in ["became non-finite", "step ", "bead id ", "largest force at that bead", "reduce the step (--dt)"] {
        assert!(e.contains(want), "missing `{want}`: {e}");
    }
    assert!(!dir.join("result.json").exists(), "a failed run must not leave a result.json");
    // The series so far is kept, under the name of a file that is not complete.
    assert!(!dir.join("timeseries.csv").exists(), "an incomplete series must not look finished");
    assert!(std::fs::read_to_string(dir.join("timeseries.csv.partial")).unwrap().lines().count() > 1, "the series so far is kept");
    let j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("error.json")).unwrap()).unwrap();
    assert_eq!(j["status"], "failed");
    let nf = &j["non_finite"];
    assert!(nf["step"].as_u64().unwrap() >= 1 && nf["t"].as_f64().unwrap() > 0.0, "{nf}");
    let term = nf["diagnosis"]["term"].as_str().expect("diagnosed");
    assert!(jetsde::jet::model::Terms::NAMES.contains(&term), "{term}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A run killed with SIGKILL mid-way leaves its rows under `.partial` names and no file that
/// looks finished (no `timeseries.csv`, no `result.json`); a file from an earlier, complete
/// run of the same name is gone as soon as the new run opens its own.
#[test]
fn a_killed_run_leaves_no_file_that_looks_finished() {
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/experiments/scenes/paper-case-2.toml");
    let dir = std::env::temp_dir().join(format!("jetsde-killed-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("timeseries.csv"), "t\n").unwrap(); // as if left by an earlier run
    // 1e-7 s steps to 0.05 s take tens of seconds: long enough to be killed mid-way.
    let mut child = jetsde()
        .args(["run", scene, "--dt", "1e-7", "--until", "0.05", "--print-every", "1e-5", "--threads", "1", "--out"])
        .arg(&dir)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let partial = dir.join("timeseries.csv.partial");
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    while std::fs::read_to_string(&partial).map_or(0, |s| s.lines().count()) < 3 {
        assert!(std::time::Instant::now() < deadline, "no series rows within 60 s");
        assert!(child.try_wait().unwrap().is_none(), "the run ended before it could be killed");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL on Unix
    child.wait().unwrap();
    assert!(!dir.join("timeseries.csv").exists(), "a killed run left a timeseries.csv");
    assert!(!dir.join("result.json").exists(), "a killed run left a result.json");
    assert!(std::fs::read_to_string(&partial).unwrap().lines().count() >= 3);
    let _ = std::fs::remove_dir_all(&dir);
}

/// An ensemble whose trajectories diverge stops non-zero with the typed, diagnosed divergence
/// naming the trajectory; its tables keep their `.partial` names.
#[test]
fn a_diverging_ensemble_names_the_trajectory_and_the_force() {
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/jet_scenes/diverges.toml");
    let dir = std::env::temp_dir().join(format!("jetsde-diverges-ens-{}", std::process::id()));
    let out = jetsde().args(["ensemble", scene, "--trajectories", "2", "--scheme", "em", "--dt", "1e-6", "--until", "0.01", "--out"]).arg(&dir).output().unwrap();
    assert!(!out.status.success(), "the diverging ensemble exited 0");
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(!e.contains("panicked"), "{e}");
    for want in ["(trajectory ", "became non-finite", "largest force at that bead"] {
        assert!(e.contains(want), "missing `{want}`: {e}");
    }
    assert!(!dir.join("summary.csv").exists() && dir.join("summary.csv.partial").exists(), "an incomplete summary must say so");
    let _ = std::fs::remove_dir_all(&dir);
}
