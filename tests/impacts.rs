//! `[outputs.impacts]`: every collector contact and removal as a row of `impacts.csv`
//! (`jetsde run`) or `impacts/trajectory_NNNN.csv` (`jetsde ensemble`).
//!
//! The scene is the paper's case II with the collector at 2 cm (t_first ≈ 1.4 ms; the trick of
//! `tests/dt_scene.rs`): the leading bead's contact, the contacts behind it and the removals
//! all happen within a few milliseconds.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

mod csv_rows;
use csv_rows::read_csv;

fn jetsde() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_jetsde"))
}

fn f(r: &HashMap<String, String>, k: &str) -> f64 {
    r.get(k).unwrap_or_else(|| panic!("column {k} missing")).parse().unwrap_or_else(|_| panic!("{k} = {:?}", r[k]))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("jetsde-impacts-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Case II with the collector at 2 cm and `[outputs.impacts]` (or without it).
fn short_scene(dir: &Path, impacts: bool) -> PathBuf {
    let src = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/scenes/paper-case-2.toml")).unwrap();
    let mut s = src.replace("collector_distance_m = 0.16", "collector_distance_m = 0.02");
    assert_ne!(s, src, "the case II scene no longer spells its collector distance as expected");
    if impacts {
        s.push_str("\n[outputs.impacts]\n");
    }
    let p = dir.join(if impacts { "short-impacts.toml" } else { "short.toml" });
    std::fs::write(&p, s).unwrap();
    p
}

fn close(a: f64, b: f64, what: &str) {
    assert!((a - b).abs() <= 1e-14 * a.abs().max(b.abs()), "{what}: {a} vs {b}");
}

/// `jetsde run` to the first hit: `impacts.csv` ends with the leading bead's contact, and that
/// row is `result.json`'s first hit (time, speed, v_x, y, z); every row is a contact, at x = h
/// by construction, and the earlier ones (if any) are other beads (`tip = 0`) before t_first.
/// Without the table no file is written.
#[test]
fn run_first_hit_row_is_result_first_hit() {
    let dir = tmp("run");
    for on in [true, false] {
        let out = dir.join(if on { "on" } else { "off" });
        let st = jetsde()
            .args(["run", short_scene(&dir, on).to_str().unwrap(), "--dt", "1e-7", "--until", "first-hit", "--out", out.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
        if !on {
            assert!(!out.join("impacts.csv").exists(), "impacts.csv written without [outputs.impacts]");
            continue;
        }
        let res: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("result.json")).unwrap()).unwrap();
        let fh = &res["first_hit"];
        let rows = read_csv(&out.join("impacts.csv"));
        assert!(!rows.is_empty(), "no impacts written");
        let last = rows.last().unwrap();
        assert_eq!(last["event"], "contact");
        assert_eq!(last["tip"], "1", "the last row of a first-hit run is the leading bead's contact");
        close(f(last, "t"), fh["t_first"].as_f64().unwrap(), "t vs t_first");
        close(f(last, "speed"), fh["v_jet"].as_f64().unwrap(), "speed vs v_jet");
        close(f(last, "v_x"), fh["v_jet_x"].as_f64().unwrap(), "v_x vs v_jet_x");
        close(f(last, "y"), fh["y"].as_f64().unwrap(), "y");
        close(f(last, "z"), fh["z"].as_f64().unwrap(), "z");
        let (vx, vy, vz) = (f(last, "v_x"), f(last, "v_y"), f(last, "v_z"));
        close(f(last, "speed"), (vx * vx + vy * vy + vz * vz).sqrt(), "speed = |v|");
        for r in &rows[..rows.len() - 1] {
            assert_eq!(r["event"], "contact", "no removal before the tip lands");
            assert_eq!(r["tip"], "0");
            assert!(f(r, "t") <= f(last, "t"));
            close(f(r, "t"), fh["t_any"].as_f64().unwrap().max(f(r, "t")), "earlier contacts are at or after t_any");
        }
        if let Some(r) = rows.first() {
            close(f(r, "t"), fh["t_any"].as_f64().unwrap(), "the first row is t_any");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `jetsde ensemble` past the first hit with the time series: per trajectory, the first
/// `tip = 1` contact is that trajectory's row of `first_hit.csv`; every removal names a bead
/// that made contact earlier and carries exactly the velocity it had at contact (frozen beads
/// keep their impact velocity, model.md §4.5); bead ids are removed in increasing order and
/// each is removed once; and, per print interval `(t_prev, t]`, the number and mean speed of
/// the removals are the series' `removed` and `vc_mean` (JETSPIN's `vc`, model.md §4.12).
#[test]
fn ensemble_impacts_match_first_hit_and_vc() {
    let dir = tmp("ensemble");
    let out = dir.join("out");
    let st = jetsde()
        .args([
            "ensemble",
            short_scene(&dir, true).to_str().unwrap(),
            "--trajectories",
            "2",
            "--dt",
            "1e-7",
            "--until",
            "0.004",
            "--series",
            "--print-every",
            "1e-4",
            "--threads",
            "1",
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let hits = read_csv(&out.join("first_hit.csv"));
    assert_eq!(hits.len(), 2);
    let mut total_removed = 0;
    for h in &hits {
        let i: u64 = h["trajectory"].parse().unwrap();
        let rows = read_csv(&out.join("impacts").join(format!("trajectory_{i:04}.csv")));
        let tip = rows.iter().find(|r| r["event"] == "contact" && r["tip"] == "1").expect("a tip contact");
        close(f(tip, "t"), f(h, "t_first"), "t vs t_first");
        close(f(tip, "speed"), f(h, "v_jet"), "speed vs v_jet");
        close(f(tip, "v_x"), f(h, "v_jet_x"), "v_x vs v_jet_x");
        let first = rows.iter().find(|r| r["event"] == "contact").unwrap();
        close(f(first, "t"), f(h, "t_any"), "first contact vs t_any");
        let mut contact: HashMap<String, &HashMap<String, String>> = HashMap::new();
        let mut removals = Vec::new();
        let mut last_id = -1i64;
        for r in &rows {
            match r["event"].as_str() {
                "contact" => {
                    assert!(contact.insert(r["bead_id"].clone(), r).is_none(), "bead {} touched twice", r["bead_id"]);
                }
                "removal" => {
                    let c = contact.get(&r["bead_id"]).unwrap_or_else(|| panic!("bead {} removed before any contact", r["bead_id"]));
                    for k in ["speed", "v_x", "v_y", "v_z", "y", "z"] {
                        assert_eq!(f(c, k), f(r, k), "bead {}: {k} at removal differs from contact", r["bead_id"]);
                    }
                    assert!(f(r, "t") >= f(c, "t"));
                    assert!(f(r, "radius") > 0.0);
                    let id: i64 = r["bead_id"].parse().unwrap();
                    assert!(id > last_id, "removals out of order");
                    last_id = id;
                    removals.push((f(r, "t"), f(r, "speed")));
                }
                e => panic!("unknown event {e}"),
            }
        }
        assert!(!removals.is_empty(), "trajectory {i}: no removal by 4 ms");
        total_removed += removals.len();
        // The first removal is the tip's.
        let first_removal = rows.iter().find(|r| r["event"] == "removal").unwrap();
        assert_eq!(first_removal["bead_id"], tip["bead_id"]);
        let series = read_csv(&out.join("series").join(format!("trajectory_{i:04}.csv")));
        let mut prev = f64::NEG_INFINITY;
        let mut seen = 0;
        for s in &series {
            let t = f(s, "t");
            let inside: Vec<f64> = removals.iter().filter(|r| r.0 > prev && r.0 <= t).map(|r| r.1).collect();
            seen += inside.len();
            assert_eq!(f(s, "removed") as usize, inside.len(), "trajectory {i}, t = {t}: removal count");
            if !inside.is_empty() {
                let m = inside.iter().sum::<f64>() / inside.len() as f64;
                assert!((f(s, "vc_mean") - m).abs() <= 1e-12 * m, "trajectory {i}, t = {t}: vc_mean {} vs {m}", f(s, "vc_mean"));
            }
            prev = t;
        }
        assert_eq!(seen, removals.len(), "every removal falls in a print interval");
    }
    assert!(total_removed >= 4);
    let _ = std::fs::remove_dir_all(&dir);
}
