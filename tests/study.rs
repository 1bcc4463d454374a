//! The study engine's statistics: order fitting, its confidence intervals, level selection
//! and path planning.

use jetsde::brownian::rng::KeyedRng;
use jetsde::scheme::SchemeName;
use jetsde::study::{Progress, StrongConfig, fit, plan_paths};

#[test]
fn wls_recovers_an_exact_power_law() {
    let h: Vec<f64> = (0..6).map(|k| 0.1 / 2f64.powi(k)).collect();
    let e: Vec<f64> = h.iter().map(|h| 3.0 * h.powf(1.5)).collect();
    let se: Vec<f64> = e.iter().map(|e| 0.01 * e).collect();
    let f = fit::wls(&h, &e, &se).unwrap();
    assert!((f.slope - 1.5).abs() < 1e-12 && (f.intercept.exp() - 3.0).abs() < 1e-10);
    // Known relative SE 1 %, no misfit: half-width = 1.96 · 0.01/√(Σ(x − x̄)²).
    let xs: Vec<f64> = h.iter().map(|h| h.ln()).collect();
    let xb = xs.iter().sum::<f64>() / 6.0;
    let sxx: f64 = xs.iter().map(|x| (x - xb).powi(2)).sum();
    let want = 1.959963985 * 0.01 / sxx.sqrt();
    assert!((f.half_width - want).abs() < 1e-6 * want, "{} vs {want}", f.half_width);
    assert!(fit::wls(&h[..2], &e[..2], &se[..2]).is_none(), "two levels cannot give a CI");
}

/// Coverage of the 95 % interval on synthetic data `e_k = C h_k^p e^{ε_k}`, `ε_k ~ N(0, s²)`
/// with the true `s` as SE: over 4000 replicates the interval must cover p in 94–98 % of
/// them (the binomial standard error of a 95 % rate is 0.34 %; the scale factor never
/// shrinks the interval, which makes it slightly conservative, hence the upper band).
#[test]
fn wls_interval_covers_at_the_nominal_rate() {
    let h: Vec<f64> = (0..6).map(|k| 0.2 / 2f64.powi(k)).collect();
    let s = 0.05;
    let mut covered = 0;
    let reps = 4000;
    for r in 0..reps {
        let mut rng = KeyedRng::new(1000 + r);
        let e: Vec<f64> = h.iter().map(|h| 2.0 * h.powf(1.0) * (s * rng.normal()).exp()).collect();
        let se: Vec<f64> = e.iter().map(|e| s * e).collect();
        let f = fit::wls(&h, &e, &se).unwrap();
        if (f.slope - f.half_width..=f.slope + f.half_width).contains(&1.0) {
            covered += 1;
        }
    }
    let rate = covered as f64 / reps as f64;
    println!("coverage {rate}");
    assert!((0.94..=0.98).contains(&rate), "coverage {rate}");
}

#[test]
fn asymptotic_start_drops_a_pre_asymptotic_level() {
    let h = [0.5, 0.25, 0.125, 0.0625, 0.03125];
    // Coarsest neighbour slope 0.2, then exactly 1.
    let e = [0.0625 * 2f64.powf(0.2) * 4.0, 0.0625 * 4.0, 0.0625 * 2.0, 0.0625, 0.03125];
    assert_eq!(fit::asymptotic_start(&h, &e), 1);
    let clean: Vec<f64> = h.iter().map(|h| h * h).collect();
    assert_eq!(fit::asymptotic_start(&h, &clean), 0);
}

/// Planning: a 100-path pilot's standard deviation sizes M for a target 95 % half-width of
/// the finest-level mean error; the study run with that M meets the target within 25 % (the
/// pilot's SD estimate has ≈ 7 % relative error, so 25 % is > 3 of its standard errors).
#[test]
fn planned_paths_meet_the_target_half_width() {
    let p = jetsde::study::problem("gbm").unwrap();
    let steps = vec![16, 32, 64];
    let mut pilot = StrongConfig::new(vec![SchemeName::Em], steps.clone(), 100, 5);
    pilot.bootstrap = 0;
    let st = p.strong(&pilot, &Progress::hidden()).unwrap();
    let last = st.points.last().unwrap();
    let sd = last.se * (last.paths as f64).sqrt();
    let target = 0.05 * last.error;
    let m = plan_paths(sd, target);
    assert!(m > 100, "a 5 % half-width needs more than the pilot ({m})");
    let mut cfg = StrongConfig::new(vec![SchemeName::Em], steps, m, 6);
    cfg.bootstrap = 0;
    let st = p.strong(&cfg, &Progress::hidden()).unwrap();
    let hw = 1.96 * st.points.last().unwrap().se;
    assert!(hw <= 1.25 * target, "half-width {hw} vs target {target} with {m} paths");
    assert_eq!(plan_paths(1.0, 0.1), 385);
}

/// The bootstrap-over-paths interval is reported and brackets the fitted order.
#[test]
fn bootstrap_interval_brackets_the_fit() {
    let p = jetsde::study::problem("gbm").unwrap();
    let cfg = StrongConfig::new(vec![SchemeName::Milstein], vec![16, 32, 64, 128], 400, 8);
    let st = p.strong(&cfg, &Progress::hidden()).unwrap();
    let f = &st.fits[0];
    let (lo, hi) = (f.boot_low.unwrap(), f.boot_high.unwrap());
    assert!(lo < f.order && f.order < hi && hi - lo < 0.5, "{f:?}");
}

/// An unreachable target with an `n_max` that is not `n_start·2^k` ends with the "no step
/// meets it" error at the finest power of two below `n_max` (it used to restart the ladder from
/// n = 1 without end).
#[test]
fn dt_with_an_off_ladder_n_max_ends() {
    use jetsde::study::{DtConfig, dt::select};
    let p = jetsde::catalogue::ou::Ou::standard();
    let mut cfg = DtConfig::new(jetsde::scheme::SchemeName::Em, 1e-12);
    cfg.paths = 20;
    cfg.n_start = 8;
    cfg.n_max = 300;
    cfg.search_adaptive = false;
    let e = select(&p, &cfg, &jetsde::study::Progress::hidden()).err().expect("1e-12 is unreachable at n ≤ 300").to_string();
    assert!(e.contains("--tol") && e.contains("T/256"), "{e}");
}

/// The fit window (issue 19): anchored at the three finest levels, it keeps coarser levels
/// while their local slope agrees with the window's, and drops the first that does not (a
/// crossover) and everything coarser, saying why; a clean power law loses nothing.
#[test]
fn fit_window_drops_the_levels_above_a_slope_crossover() {
    let h: Vec<f64> = (0..7).map(|k| 0.5f64.powi(k)).collect();
    // Slope 2 on the three coarsest levels, then slope 1; SE 1 % of each error.
    let mut e = vec![0.0; 7];
    e[6] = 1e-3;
    for k in (0..6).rev() {
        let slope = if k >= 3 { 1.0 } else { 2.0 };
        e[k] = e[k + 1] * 2f64.powf(slope);
    }
    let se: Vec<f64> = e.iter().map(|v| 0.01 * v).collect();
    let w = fit::fit_window(&h, &e, &se);
    assert_eq!(w.start, 3, "{w:?}");
    assert_eq!(w.dropped.len(), 3);
    assert!(w.dropped[2].contains("crossover") && w.dropped[2].contains("2.00") && w.dropped[2].contains("1.00"), "{w:?}");
    let clean: Vec<f64> = h.iter().map(|h| h * h).collect();
    assert_eq!(fit::fit_window(&h, &clean, &se), fit::FitWindow { start: 0, dropped: vec![] });
    // Noisy levels (SE 30 %) widen the tolerance to 3σ: a 0.4 kink is then within the noise.
    let mut kink = clean.clone();
    kink[0] *= 2f64.powf(0.4);
    let noisy: Vec<f64> = kink.iter().map(|v| 0.3 * v).collect();
    assert_eq!(fit::fit_window(&h, &kink, &noisy).start, 0);
    assert_eq!(fit::fit_window(&h, &kink, &se).start, 1);
}
