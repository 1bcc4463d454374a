//! The paper's published tables as jetsde holds them (`jetsde::jet::paper`), checked against
//! the paper's own text, and the ensemble's time series (`EnsembleOutputs::series`), whose
//! means are the paper's Figs. 3 and 4.

use std::path::{Path, PathBuf};

use jetsde::jet::paper::{TABLE2, TABLE3};
use jetsde::study::jet::ensemble::{self, EnsembleOutputs};
use jetsde::jet::run::{self, RunConfig, Stop};
use jetsde::jet::scene::Scene;

/// Tables 2 and 3 of the paper's LaTeX source, kept in the repository (provenance in
/// tests/data/paper/README.md) so that the test needs nothing outside it.
fn paper_tex() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/paper/lauricella2016-tables.tex")
}

/// `1.0385\cdot10^{-2}` or `19.6` → value.
fn tex_number(s: &str) -> f64 {
    let s = s.trim();
    match s.split_once("\\cdot10^{") {
        Some((m, e)) => m.trim().parse::<f64>().unwrap() * 10f64.powi(e.trim_end_matches('}').parse::<i32>().unwrap()),
        None => s.parse().unwrap(),
    }
}

/// The `mean ± sd` cells of the table row whose first cell starts with `label`.
fn tex_row(tex: &str, label: &str) -> Vec<(f64, f64)> {
    let line = tex.lines().find(|l| l.trim_start().starts_with(label)).unwrap_or_else(|| panic!("no row {label}"));
    line.split('&')
        .skip(1)
        .map(|c| {
            let c = c.replace("\\tabularnewline", "").replace('$', "");
            let (m, s) = c.split_once("\\pm").unwrap_or_else(|| panic!("no ± in {c}"));
            (tex_number(m), tex_number(s))
        })
        .collect()
}

/// Every mean and bar of Tables 2 and 3 as `jetsde::jet::paper` holds them (SI) equals the
/// paper's text (its units: s, m/s, cm, degrees), to rounding.
#[test]
fn published_tables_match_the_papers_text() {
    let tex = std::fs::read_to_string(paper_tex()).expect("tests/data/paper/lauricella2016-tables.tex");
    let rows2 = [("$<t_{first}>$", 1.0), ("$<\\upsilon_{jet}", 1.0), ("$<\\lambda\\left(t_{first}", 0.01), ("$<\\Lambda\\left(t_{first}", 1.0)];
    for (j, (label, to_si)) in rows2.iter().enumerate() {
        let cells = tex_row(&tex, label);
        assert_eq!(cells.len(), 3, "{label}");
        for (case, (m, s)) in cells.iter().enumerate() {
            let p = TABLE2[case].1[j];
            assert_eq!(TABLE2[case].0, case as u32 + 1);
            assert!((p.mean - m * to_si).abs() <= 1e-12 * p.mean.abs(), "Table 2 {label} case {}: {} vs {}", case + 1, p.mean, m * to_si);
            assert!((p.sd - s * to_si).abs() <= 1e-12 * p.sd.abs(), "Table 2 {label} bar case {}", case + 1);
        }
    }
    let rows3 = [("$<\\Theta>$", 1.0), ("$<\\lambda>$", 0.01), ("$<\\Lambda>$", 1.0)];
    for (j, (label, to_si)) in rows3.iter().enumerate() {
        let cells = tex_row(&tex, label);
        assert_eq!(cells.len(), 3, "{label}");
        for (case, (m, s)) in cells.iter().enumerate() {
            let p = TABLE3[case].1[j];
            assert!((p.mean - m * to_si).abs() <= 1e-12 * p.mean.abs(), "Table 3 {label} case {}: {} vs {}", case + 1, p.mean, m * to_si);
            assert!((p.sd - s * to_si).abs() <= 1e-12 * p.sd.abs(), "Table 3 {label} bar case {}", case + 1);
        }
    }
}

fn column(text: &str, name: &str) -> Vec<f64> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let j = header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no column {name}"));
    lines.map(|l| l.split(',').nth(j).unwrap().parse().unwrap()).collect()
}

/// `mean_series.csv` is the row-by-row mean and SD of the trajectories' own series files,
/// recomputed here from those files.
#[test]
fn ensemble_mean_series_averages_the_trajectories() {
    let sc = Scene::load(Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/scenes/paper-case-2.toml")).unwrap();
    let cfg = RunConfig { scheme: jetsde::jet::schemes::LEGACY, dt: 1e-6, stop: Stop::Time(1.5e-3), seed: 11, print_every: 1e-4, ..Default::default() };
    let out = std::env::temp_dir().join(format!("jetsde-series-{}", std::process::id()));
    std::fs::create_dir_all(&out).unwrap();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    pool.install(|| ensemble::ensemble_with(&sc, &cfg, 3, &out, EnsembleOutputs { series: true }, &|| {})).unwrap();
    let mean = std::fs::read_to_string(out.join("mean_series.csv")).unwrap();
    let trajs: Vec<String> = (0..3).map(|i| std::fs::read_to_string(ensemble::series_path(&out, i)).unwrap()).collect();
    let t = column(&mean, "t");
    // t = 0, 1e-4, …, 1.5e-3: sixteen print times.
    assert_eq!(t.len(), 16);
    assert!(column(&mean, "trajectories").iter().all(|&c| c == 3.0));
    for (series_col, mean_col, sd_col) in [("lambda", "lambda_mean", "lambda_sd"), ("speed_lead", "speed_lead_mean", "speed_lead_sd"), ("theta_full_deg", "theta_full_deg_mean", "theta_full_deg_sd")] {
        let per: Vec<Vec<f64>> = trajs.iter().map(|s| column(s, series_col)).collect();
        let (m, sd) = (column(&mean, mean_col), column(&mean, sd_col));
        for k in 0..t.len() {
            let v: Vec<f64> = per.iter().map(|p| p[k]).collect();
            let mu = v.iter().sum::<f64>() / 3.0;
            let s = (v.iter().map(|x| (x - mu).powi(2)).sum::<f64>() / 2.0).sqrt();
            assert!((m[k] - mu).abs() <= 1e-12 * mu.abs().max(1e-300), "{mean_col} row {k}: {} vs {mu}", m[k]);
            // The file's SD comes from running sums: agreement to rounding of Σx² − n x̄².
            assert!((sd[k] - s).abs() <= 1e-6 * mu.abs() + 1e-12, "{sd_col} row {k}: {} vs {s}", sd[k]);
        }
        // The trajectories differ (independent noise), so the SD is not trivially zero.
        assert!(sd.last().unwrap() > &0.0, "{sd_col}");
    }
    std::fs::remove_dir_all(&out).ok();
}

/// Series that do not share their print times are refused, naming the file.
#[test]
fn mean_series_refuses_mismatched_times() {
    let out = std::env::temp_dir().join(format!("jetsde-series-bad-{}", std::process::id()));
    std::fs::create_dir_all(out.join("series")).unwrap();
    let header = run::SERIES_HEADER.join(",");
    let row = |t: f64| {
        let mut cells = vec!["1".to_string(); run::SERIES_HEADER.len()];
        cells[0] = t.to_string();
        cells.join(",")
    };
    std::fs::write(ensemble::series_path(&out, 0), format!("{header}\n{}\n{}\n", row(0.0), row(1e-4))).unwrap();
    std::fs::write(ensemble::series_path(&out, 1), format!("{header}\n{}\n{}\n", row(0.0), row(2e-4))).unwrap();
    let e = ensemble::write_mean_series(&out, &[0, 1]).unwrap_err().to_string();
    assert!(e.contains("trajectory_0001.csv") && e.contains("print_every"), "{e}");
    std::fs::remove_dir_all(&out).ok();
}
