//! Heavy: the paper's Table 2 (Lauricella, Pisignano & Succi 2016) for cases I–III with the
//! `jetspin-1.20` conventions, `legacy-jetspin` and Δt = 1e-8 s, ten trajectories each —
//! about 17 minutes per case on two cores. Ignored by default; run with
//!
//! ```sh
//! cargo test --release --test paper_table2 -- --ignored --nocapture
//! ```
//!
//! (`JETSDE_TABLE2_TRAJECTORIES`, `JETSDE_TABLE2_CASES=1,3` and `JETSDE_TABLE2_DT=1e-7` shrink
//! it; on one Brownian path, case III's t_first at 1e-7 s is 3.5–3.9 µs earlier than at
//! 1e-8 / 2e-8 s and λ 0.2 cm longer, a tenth of the ensemble spread.) Each of our means
//! must lie within the paper's bar widened by the Monte-Carlo error of both sides:
//! `|ours − paper| ≤ sd_paper + 1.96 √(se_ours² + (sd_paper/√10)²)`, where the paper's bar
//! is the standard deviation over its ten trajectories (its caption) and `se_ours` ours over
//! √N. The comparison table is printed whatever the outcome.

use jetsde::study::jet::ensemble;
use jetsde::jet::paper::{TABLE2, table2_tolerance};
use jetsde::jet::run::{self, RunConfig, Stop};
use jetsde::jet::scene::Scene;

#[test]
#[ignore = "heavy: ~17 min per case on 2 cores"]
fn table2_cases_within_the_papers_bars() {
    let trajectories: u64 = std::env::var("JETSDE_TABLE2_TRAJECTORIES").ok().and_then(|s| s.parse().ok()).unwrap_or(10);
    let cases: Vec<u32> = std::env::var("JETSDE_TABLE2_CASES").ok().map(|s| s.split(',').filter_map(|c| c.trim().parse().ok()).collect()).unwrap_or(vec![1, 2, 3]);
    let mut failures = Vec::new();
    for (case, rows) in TABLE2.iter().filter(|(c, _)| cases.contains(c)) {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("experiments/scenes/paper-case-{case}.toml"));
        let sc = Scene::load(&path).unwrap();
        let dt: Option<f64> = std::env::var("JETSDE_TABLE2_DT").ok().and_then(|s| s.parse().ok());
        let cfg = RunConfig::from_scene(&sc, None, dt, Some("first-hit"), None).unwrap();
        assert_eq!(cfg.dt, dt.unwrap_or(1e-8));
        assert!(matches!(cfg.stop, Stop::FirstHit { .. }));
        let out = std::env::temp_dir().join(format!("jetsde-table2-{case}-{}", std::process::id()));
        std::fs::create_dir_all(&out).unwrap();
        let res = ensemble::ensemble(&sc, &cfg, trajectories, &out, &|| {}).unwrap();
        assert_eq!(res.hits.len() as u64, trajectories);
        println!("case {case} ({trajectories} trajectories, {} s step):", cfg.dt);
        for pb in rows {
            let (name, paper, sd_paper) = (pb.observable, pb.mean, pb.sd);
            let v: Vec<f64> = res.hits.iter().map(|h| pb.of_first_hit(&h.1).unwrap()).collect();
            let s = run::mean_sd(&v);
            let tol = table2_tolerance(sd_paper, s.se);
            let ok = (s.mean - paper).abs() <= tol;
            println!("  {name:10} ours {:.5e} ± {:.1e} (se {:.1e})  paper {paper:.5e} ± {sd_paper:.1e}  |Δ| {:.1e} ≤ {tol:.1e}: {}", s.mean, s.sd, s.se, (s.mean - paper).abs(), if ok { "ok" } else { "NO" });
            if !ok {
                failures.push(format!("case {case} {name}: {:.5e} vs {paper:.5e} (tolerance {tol:.1e})", s.mean));
            }
        }
        std::fs::remove_dir_all(&out).ok();
    }
    assert!(failures.is_empty(), "outside the widened bars:\n{}", failures.join("\n"));
}
