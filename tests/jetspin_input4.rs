//! The paper's case II against JETSPIN v1.20's own noisy run of it.
//!
//! JETSPIN's example input-4 *is* the paper's case II (air at −10 m/s, noise, Platen,
//! Δt = 1e-8 s). The v1.20 release (nanojets/jetspin `dd9b520`, the version behind the paper)
//! ships the log that run printed: `examples/input-4/log.txt`, one trajectory (seed 317, 24
//! MPI ranks, so a noise realisation we cannot replay). Its first printed row, t = 0.01 s
//! (0.5 ms before the first hit), is the only number JETSPIN itself gives us for a noisy jet
//! before the collector; the six values it prints there are below (CGS, as printed).
//!
//! Being one realisation, the row is checked against the *distribution* of our trajectories:
//! each value must lie in the 99 % prediction interval of one new draw from our sample,
//! `mean ± t₀.₉₉₅,ₙ₋₁ · sd · √(1 + 1/n)` (Student t, n trajectories). `n` is an exact count
//! and must be equal. The launch speed `vn` is nearly deterministic (sd ≈ 0.02 cm/s) but
//! depends on Δt, so it gets a relative bound instead (see [`VN_REL`]).

use jetsde::jet::run::{self, RunConfig, Stop};
use jetsde::jet::scene::Scene;

/// JETSPIN v1.20, `examples/input-4/log.txt`, the row at t = 0.01 s:
/// x (cm), vn (cm/s), yz (cm), n, angl (degrees), lp (cm).
const JETSPIN_X_CM: f64 = 14.89776911;
const JETSPIN_VN_CM_S: f64 = 226.6252852;
const JETSPIN_YZ_CM: f64 = 1.505495254;
const JETSPIN_N: f64 = 139.0;
const JETSPIN_ANGL_DEG: f64 = 11.54087996;
const JETSPIN_LP_CM: f64 = 54.78826804;

/// Trajectories (at Δt = 1e-7 s each costs ~5 s of CPU).
const TRAJECTORIES: u64 = 6;
/// Student t quantile 0.995 with 5 degrees of freedom.
const T_995_5: f64 = 4.032;
/// Relative bound on the launch speed. A bead is released by the test after a step, so at
/// Δt = 1e-7 s its launch velocity is taken up to one step late, while the bead behind it
/// accelerates at ~1e7 cm/s² near the nozzle: measured `vn` = 226.83–226.89 cm/s at 1e-7
/// (eight seeds) and 226.59 at 1e-8 (one seed; JETSPIN 226.63 at 1e-8), a 0.1 % step effect.
/// 2e-3 is twice that; a wrong launch rule (v_s instead of the half-drag velocity) gives
/// 0.28 cm/s, and a wrong near-nozzle force field moves it by percents.
const VN_REL: f64 = 2e-3;

fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    (m, (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt())
}

/// Columns of the row at t = 0.01 s of our `timeseries.csv` (SI), by name.
fn row_at_end(dir: &std::path::Path) -> std::collections::HashMap<String, f64> {
    let text = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let last = lines.last().unwrap();
    header.iter().zip(last.split(',')).map(|(h, v)| (h.to_string(), v.parse::<f64>().unwrap())).collect()
}

#[test]
fn case_ii_at_10_ms_matches_jetspin_v120_log() {
    let sc = Scene::load(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/scenes/paper-case-2.toml")).unwrap();
    let base = std::env::temp_dir().join(format!("jetsde-input4-{}", std::process::id()));
    let rows: Vec<_> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..TRAJECTORIES)
            .map(|i| {
                let (sc, base) = (&sc, &base);
                s.spawn(move || {
                    let mut c = RunConfig::from_scene(sc, None, Some(1e-7), None, Some(317)).unwrap();
                    c.scheme = jetsde::jet::schemes::LEGACY;
                    c.stop = Stop::Time(0.01);
                    c.trajectory = i;
                    // One print interval over the whole run: JETSPIN's `lp` and `vn` are means
                    // over its print interval, which starts at t = 0 for the first row.
                    c.print_every = 0.01;
                    let dir = base.join(format!("t{i}"));
                    std::fs::create_dir_all(&dir).unwrap();
                    run::run(sc, &c, Some(&dir), &|_| {}).unwrap();
                    row_at_end(&dir)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let _ = std::fs::remove_dir_all(&base);
    let col = |name: &str, scale: f64| rows.iter().map(|r| r[name] * scale).collect::<Vec<f64>>();
    for r in &rows {
        assert!((r["t"] - 0.01).abs() < 1e-12, "last row is at t = {}", r["t"]);
    }
    let n = col("n", 1.0);
    assert!(n.iter().all(|&k| k == JETSPIN_N), "bead counts {n:?}, JETSPIN {JETSPIN_N}");
    let k = (1.0 + 1.0 / TRAJECTORIES as f64).sqrt() * T_995_5;
    for (name, scale, jetspin) in [
        ("x_lead", 100.0, JETSPIN_X_CM),
        ("yz", 100.0, JETSPIN_YZ_CM),
        ("theta_full_deg", 1.0, JETSPIN_ANGL_DEG),
        ("lambda_mean", 100.0, JETSPIN_LP_CM),
    ] {
        let (m, sd) = mean_sd(&col(name, scale));
        println!("{name}: ours {m:.4} ± {sd:.4} (n = {TRAJECTORIES}), JETSPIN v1.20 {jetspin}");
        assert!((jetspin - m).abs() <= k * sd, "{name}: JETSPIN's {jetspin} is outside our 99 % prediction interval {m} ± {}", k * sd);
    }
    let (vn, _) = mean_sd(&col("vn_mean", 100.0));
    println!("vn: ours {vn:.3} cm/s, JETSPIN v1.20 {JETSPIN_VN_CM_S}");
    assert!((vn / JETSPIN_VN_CM_S - 1.0).abs() < VN_REL, "vn {vn} vs JETSPIN {JETSPIN_VN_CM_S}");
}
