//! Sharded ensembles (`jetsde ensemble --shard I/N`) merged by `jetsde merge` write exactly
//! the files of one unsharded run (issue 18): every CSV, SVG and VTK byte for byte, for a
//! scene with every late observable, impacts and series on. The scene is the paper's case II
//! with the collector at 2 cm (t_first ≈ 1.4 ms) and the late window from t_first + 0.5 ms to
//! 2.5 ms: four trajectories take about a second.

use std::path::{Path, PathBuf};

mod cli_run;
use cli_run::{assert_same_files, files, jetsde, run};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("jetsde-shards-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Case II shortened (see the module docs), with `[outputs.impacts]`.
fn short_scene(dir: &Path) -> PathBuf {
    let src = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/scenes/paper-case-2.toml")).unwrap();
    let s = src.replace("collector_distance_m = 0.16", "collector_distance_m = 0.02").replace("after_first_hit_s = 0.01", "after_first_hit_s = 0.0005");
    assert_eq!(s.matches("0.0005").count() + s.matches("0.02\n").count(), 2, "case II no longer spells its collector and window as expected");
    let p = dir.join("short.toml");
    std::fs::write(&p, s + "\n[outputs.impacts]\n").unwrap();
    p
}

fn fails(args: &[&str]) -> String {
    let out = jetsde().args(args).output().unwrap();
    assert!(!out.status.success(), "jetsde {} succeeded", args.join(" "));
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// `b` has the files of `a` with the same bytes, `meta.json` aside (its run facts differ),
/// and they are a full ensemble's.
fn assert_same_ensemble(a: &Path, b: &Path) {
    let fa = files(a);
    assert!(fa.len() > 10, "too few files to be a full ensemble: {fa:?}");
    assert_same_files(a, b);
}

#[test]
fn merged_shards_are_the_unsharded_ensemble_byte_for_byte() {
    let dir = tmp("ensemble");
    let scene = short_scene(&dir);
    let sc = scene.to_str().unwrap();
    let d = |n: &str| dir.join(n).to_str().unwrap().to_string();
    let common = ["ensemble", sc, "--trajectories", "4", "--dt", "1e-7", "--until", "0.0025", "--series", "--print-every", "1e-4"];
    // The unsharded run on 2 threads (its trajectories finish in any order), the shards on 1.
    run(&[&["--threads", "2"][..], &common, &["--out", &d("full")]].concat());
    for i in 0..3 {
        run(&[&["--threads", "1"][..], &common, &["--shard", &format!("{i}/3"), "--out", &d(&format!("s{i}"))]].concat());
    }
    // Shards in any order.
    run(&["merge", &d("s2"), &d("s0"), &d("s1"), "--out", &d("merged")]);
    assert_same_ensemble(&dir.join("full"), &dir.join("merged"));
    for f in ["summary.csv", "stationary.csv", "density.vtk", "deposition.csv", "profiles.csv", "mean_series.csv", "impacts/trajectory_0003.csv", "series/trajectory_0002.csv"] {
        assert!(dir.join("merged").join(f).exists(), "{f} missing");
    }
    let meta: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("merged/meta.json")).unwrap()).unwrap();
    let shards: Vec<&str> = meta["shards"].as_array().unwrap().iter().map(|s| s["shard"].as_str().unwrap()).collect();
    assert_eq!(shards, ["0/3", "1/3", "2/3"]);
    assert!(meta.get("shard").is_none());

    // A shard run again skips what it finished: with one record removed, only that trajectory
    // runs again, and the shard's files are the same bytes as before.
    let s0 = dir.join("s0");
    let before: Vec<Vec<u8>> = ["first_hit.csv", "stationary_trajectories.csv", "records/trajectory_0003.json"].iter().map(|f| std::fs::read(s0.join(f)).unwrap()).collect();
    std::fs::remove_file(s0.join("records/trajectory_0003.json")).unwrap();
    let out = run(&[&["--threads", "1"][..], &common, &["--shard", "0/3", "--out", &d("s0")]].concat());
    assert!(String::from_utf8_lossy(&out.stdout).contains("2 of 4 trajectories"));
    let after: Vec<Vec<u8>> = ["first_hit.csv", "stationary_trajectories.csv", "records/trajectory_0003.json"].iter().map(|f| std::fs::read(s0.join(f)).unwrap()).collect();
    assert!(before == after, "a resumed shard wrote different files");

    // Refusals: a missing shard, a shard given twice, a shard of another seed, a non-shard.
    let e = fails(&["merge", &d("s0"), &d("s1"), "--out", &d("m1")]);
    assert!(e.contains("missing shard(s) 2/3"), "{e}");
    let e = fails(&["merge", &d("s0"), &d("s1"), &d("s1"), "--out", &d("m2")]);
    assert!(e.contains("given twice") && e.contains("shard 1/3"), "{e}");
    run(&[&["--threads", "1"][..], &common, &["--seed", "9", "--shard", "2/3", "--out", &d("other")]].concat());
    let e = fails(&["merge", &d("s0"), &d("s1"), &d("other"), "--out", &d("m3")]);
    assert!(e.contains("seed 9") && e.contains("differs"), "{e}");
    let e = fails(&["merge", &d("s0"), &d("full"), "--out", &d("m4")]);
    assert!(e.contains("not a shard"), "{e}");
    for m in ["m1", "m2", "m3", "m4"] {
        assert!(!dir.join(m).exists(), "a refused merge created {m}");
    }
}
