//! `jetsde sweep` (issue 18): a 3 × 3 sweep over the field potential and the air's flow
//! speed, 4 trajectories a point, on the paper's case II with the collector at 2 cm (t_first
//! ≈ 1.4 ms; 36 first-hit trajectories take a few seconds). Its table and figures; 4 shards
//! merged are the unsharded sweep byte for byte; a sweep run again reuses its finished points
//! and writes the same bytes.

use std::path::Path;

mod cli_run;
mod csv_rows;
use cli_run::{assert_same_files, run};
use csv_rows::read_csv;

#[test]
fn a_sweep_writes_its_table_and_figures_and_shards_merge_to_it() {
    let dir = std::env::temp_dir().join(format!("jetsde-sweep-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let src = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/scenes/paper-case-2.toml")).unwrap();
    let short = src.replace("collector_distance_m = 0.16", "collector_distance_m = 0.02");
    assert_ne!(short, src);
    std::fs::write(dir.join("short.toml"), short).unwrap();
    std::fs::write(
        dir.join("sweep.toml"),
        r#"scene = "short.toml"
trajectories = 4
until = "first-hit"
dt = 1e-7
observables = ["t_first", "lambda", "v_jet"]
[[grid]]
key = "forces.field.potential_v"
values = [8.0e3, 9.0e3, 1.0e4]
[[grid]]
key = "air.velocity_m_s"
values = [-5.0, -10.0, -15.0]
"#,
    )
    .unwrap();
    let d = |n: &str| dir.join(n).to_str().unwrap().to_string();
    let sweep = d("sweep.toml");
    let out = run(&["--threads", "2", "sweep", &sweep, "--out", &d("full")]);
    // Not a terminal: progress lines, not bars.
    assert!(String::from_utf8_lossy(&out.stderr).contains("sweep: 100% (36/36 trajectories)"), "{}", String::from_utf8_lossy(&out.stderr));

    let rows = read_csv(&dir.join("full/sweep.csv"));
    assert_eq!(rows.len(), 27, "9 points x 3 observables");
    for (k, r) in rows.iter().enumerate() {
        let p: usize = r["point"].parse().unwrap();
        assert_eq!(p, k / 3);
        // Product order, the first key outermost.
        assert_eq!(r["forces.field.potential_v"], ["8e3", "9e3", "1e4"][p / 3]);
        assert_eq!(r["air.velocity_m_s"], ["-5e0", "-1e1", "-1.5e1"][p % 3]);
        assert_eq!(r["trajectories"], "4");
        let f = |c: &str| r[c].parse::<f64>().unwrap();
        assert!(f("ci_low") < f("mean") && f("mean") < f("ci_high"), "{r:?}");
        // The interval is mean ± t(0.975, 3)·se, t = 3.182446.
        assert!(((f("ci_high") - f("mean")) / f("se") - 3.182446).abs() < 1e-5, "{r:?}");
        // The table repeats the point's own summary.csv.
        let summary = read_csv(&dir.join(format!("full/points/point_{p:03}/summary.csv")));
        let s = summary.iter().find(|s| s["observable"] == r["observable"]).unwrap();
        assert_eq!(s["mean"], r["mean"]);
    }
    for o in ["t_first", "lambda", "v_jet"] {
        let svg = std::fs::read_to_string(dir.join(format!("full/sweep_{o}.svg"))).unwrap();
        for curve in ["air.velocity_m_s = -5e0", "air.velocity_m_s = -1e1", "air.velocity_m_s = -1.5e1"] {
            assert!(svg.contains(curve), "sweep_{o}.svg lacks the curve {curve}");
        }
    }

    // Four shards (each runs 9 of the 36 trajectories), merged in any order.
    for i in 0..4 {
        run(&["--threads", "1", "sweep", &sweep, "--shard", &format!("{i}/4"), "--out", &d(&format!("s{i}"))]);
    }
    run(&["merge", &d("s3"), &d("s1"), &d("s0"), &d("s2"), "--out", &d("merged")]);
    assert_same_files(&dir.join("full"), &dir.join("merged"));

    // Resume: a point and the table lost, the sweep run again recomputes that point only.
    std::fs::remove_dir_all(dir.join("full/points/point_004")).unwrap();
    std::fs::remove_file(dir.join("full/sweep.csv")).unwrap();
    let out = run(&["--threads", "2", "sweep", &sweep, "--out", &d("full")]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("(8 finished points reused)"), "{}", String::from_utf8_lossy(&out.stdout));
    assert_same_files(&dir.join("full"), &dir.join("merged"));
}

/// The three ways to give points: a product (first axis outermost), a zip (values side by
/// side) and an explicit list; each point's scene has its keys set.
#[test]
fn product_zip_and_list_give_the_points_they_say() {
    use jetsde::report::sweep::{Sweep, value_text};
    let dir = std::env::temp_dir().join(format!("jetsde-sweep-load-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/scenes/paper-case-2.toml");
    let head = format!("scene = {:?}\ntrajectories = 2\n", scene.to_str().unwrap());
    let grid = "[[grid]]\nkey = \"jet.viscosity_pa_s\"\nvalues = [1.0, 2.0]\n[[grid]]\nkey = \"air.velocity_m_s\"\nvalues = [-5.0, -10.0]\n";
    let cases = [
        ("product", format!("{head}{grid}"), vec![("1e0", "-5e0"), ("1e0", "-1e1"), ("2e0", "-5e0"), ("2e0", "-1e1")]),
        ("zip", format!("{head}mode = \"zip\"\n{grid}"), vec![("1e0", "-5e0"), ("2e0", "-1e1")]),
        ("list", format!("{head}keys = [\"jet.viscosity_pa_s\", \"air.velocity_m_s\"]\npoints = [[3.0, -1.0]]\n"), vec![("3e0", "-1e0")]),
    ];
    for (name, text, want) in cases {
        let f = dir.join(format!("{name}.toml"));
        std::fs::write(&f, text).unwrap();
        let sw = Sweep::load(&f).unwrap();
        let got: Vec<(String, String)> = sw.points.iter().map(|p| (value_text(&p[0]), value_text(&p[1]))).collect();
        let want: Vec<(String, String)> = want.iter().map(|(a, b)| (a.to_string(), b.to_string())).collect();
        assert_eq!(got, want, "{name}");
        for (p, sc) in sw.scenes.iter().enumerate() {
            assert_eq!(value_text(&toml::Value::Float(sc.spec.jet.viscosity_pa_s)), got[p].0, "{name} point {p}");
            assert_eq!(value_text(&toml::Value::Float(sc.spec.air.as_ref().unwrap().velocity_m_s)), got[p].1, "{name} point {p}");
        }
    }
}
