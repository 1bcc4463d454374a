//! Weak order. Quick tier (default run): exact moment recursions on linear problems (no
//! Monte-Carlo error at all), the Monte-Carlo code path checked against them, and EM's weak
//! order 1 on GBM. Heavy tier (`cargo test --release -- --ignored`): Monte-Carlo weak order 2
//! of the 1.5 schemes and the drag Langevin's stationary law.

use jetsde::catalogue::{self, TestProblem, ou::Ou};
use jetsde::study::Problem;
use jetsde::scheme::SchemeName;
use jetsde::study::{Progress, WeakConfig, fit};

fn additive() -> [SchemeName; SchemeName::ALL.len()] {
    SchemeName::ALL
}

/// Weak orders from the exact recursion: EM/Milstein 1, Heun/Platen/SRA1/SRA3 2, on OU,
/// the dumbbell and the tilted-drag beads. No statistics: the tolerance ±0.15 on the OLS
/// slope over h = T/32 … T/512 only absorbs the approach to the asymptotic regime.
#[test]
fn exact_recursion_weak_orders() {
    for name in ["ou", "dumbbell", "tilted-drag"] {
        let p = jetsde::study::problem(name).unwrap();
        let steps = [32u64, 64, 128, 256, 512];
        for s in additive() {
            let pts = p.weak_exact(s, &steps).unwrap().expect("linear problem");
            // The second moment of the first component: sensitive to the noise treatment.
            let sel: Vec<_> = pts.iter().filter(|q| q.target == "E[x0^2]").collect();
            let h: Vec<f64> = sel.iter().map(|q| q.h).collect();
            let e: Vec<f64> = sel.iter().map(|q| q.error).collect();
            let slope = fit::ols_slope(&h, &e);
            let want = s.meta().weak_additive.unwrap();
            println!("{name} {s}: weak slope {slope:.3} (want {want})");
            assert!((slope - want).abs() <= 0.15, "{name} {s}: {slope} vs {want}");
        }
    }
}

/// Stationary variance ratios V_h/V on OU at x = λh = −0.5 (methods.md T1 table: EM 4/3,
/// Platen/SRA1 0.95726, SRA3 0.91866; SRA-Kutta3 1.05810 from its own closed form
/// −2x(1 + k + k²/3)/(1 − R²), k = x(1 + x/2)), from the exact recursion after 400 steps (the
/// transient R^400 is below 1e-70). Tolerance 5e-6: the table's rounding.
#[test]
fn ou_stationary_variance_ratios() {
    let p = Ou::new("ou-long", -1.0, 1.0, 0.0, 200.0);
    let cases = [(SchemeName::Em, 4.0 / 3.0), (SchemeName::Platen15, 0.95726), (SchemeName::Sra1, 0.95726), (SchemeName::Sra3, 0.91866), (SchemeName::SraKutta3, 1.05810)];
    for (s, want) in cases {
        let pts = p.weak_exact(s, &[400]).unwrap().unwrap();
        let v = pts.iter().find(|q| q.target == "E[x0^2]").unwrap().value;
        let ratio = v / 0.5;
        assert!((ratio - want).abs() < 5e-6, "{s}: {ratio} vs {want}");
    }
}

/// The Monte-Carlo weak estimator agrees with the exact recursion on OU: for every scheme and
/// level, |MC − recursion| ≤ 4.5 standard errors (a 4.5σ band: false alarms ~1e-5 per point).
#[test]
fn monte_carlo_matches_exact_recursion() {
    let p = jetsde::study::problem("ou").unwrap();
    let steps = vec![4, 8, 16];
    let cfg = WeakConfig { schemes: additive().to_vec(), steps: steps.clone(), paths: 20000, seed: 9 };
    let mc = p.weak(&cfg, &Progress::hidden()).unwrap();
    for s in additive() {
        let ex = p.weak_exact(s, &steps).unwrap().unwrap();
        for q in mc.points.iter().filter(|q| q.scheme == s.as_str()) {
            let e = ex.iter().find(|x| x.steps == q.steps && x.target == q.target).unwrap();
            assert!((q.estimate - e.value).abs() <= 4.5 * q.se, "{s} {} n={}: MC {} ± {} vs exact {}", q.target, q.steps, q.estimate, q.se, e.value);
        }
    }
}

/// EM's weak order 1 on GBM (λ = 2, μ = 0.1). EM's mean is exactly `(1 + λh)^{1/h}`, so the
/// coupled differences between neighbouring levels on the same paths have the exact values
/// `(1 + λh_k)^{n_k} − (1 + λh_{k+1})^{n_{k+1}}`; their Monte-Carlo standard error is of the
/// order of the strong error over √M (≈ 1e-4 here against differences ≥ 4e-3), so
/// h = 1/256 … 1/4096 is resolved with 4000 paths. Claims: every coupled difference matches its
/// exact value within 4.5 standard errors; the fitted order is within 0.03 of 1 (the exact
/// differences have local slopes 1 − O(λh), 0.99 at these steps, so a CI around the estimate
/// need not contain exactly 1); and the plain bias at coarse levels is resolved with the right
/// sign.
#[test]
fn em_weak_order_one_on_gbm() {
    let p = jetsde::study::problem("gbm-weak").unwrap();
    let steps = vec![256u64, 512, 1024, 2048, 4096];
    let cfg = WeakConfig { schemes: vec![SchemeName::Em], steps: steps.clone(), paths: 4000, seed: 4 };
    let st = p.weak(&cfg, &Progress::hidden()).unwrap();
    let mean = |n: u64| (1.0 + 2.0 / n as f64).powi(n as i32);
    for d in st.diffs.iter().filter(|d| d.target == "E[X]") {
        let (nk, nf) = ((1.0 / d.h).round() as u64, (1.0 / d.h_fine).round() as u64);
        let exact = mean(nk) - mean(nf);
        assert!((d.diff - exact).abs() <= 4.5 * d.se, "h = {}: {} ± {} vs exact {exact}", d.h, d.diff, d.se);
    }
    let f = st.diff_fits.iter().find(|f| f.target == "E[X] coupled").unwrap();
    println!("{f:?}");
    assert_eq!(f.h_used.len(), 4, "every coupled difference is resolved");
    assert!((f.order - 1.0).abs() <= 0.03 && f.ci_high - f.ci_low <= 0.3, "{f:?}");
    let coarse = WeakConfig { schemes: vec![SchemeName::Em], steps: vec![8, 16], paths: 4000, seed: 4 };
    let st = p.weak(&coarse, &Progress::hidden()).unwrap();
    for q in st.points.iter().filter(|q| q.target == "E[X]") {
        assert!(q.resolved && q.bias < 0.0, "EM underestimates E X = e^2 at h = {}: {q:?}", q.h);
    }
}

/// Heavy: Monte-Carlo weak order 2 of the 1.5 schemes and Heun on OU's second moment.
/// 10⁶ paths put the 95 % half-width at ≈ 1.7e-3, below the bias at h = 1/2 … 1/8.
#[test]
#[ignore]
fn heavy_mc_weak_order_two_on_ou() {
    let p = Ou::standard();
    let schemes = vec![SchemeName::HeunWeak2, SchemeName::Platen15, SchemeName::Sra1, SchemeName::Sra3];
    let cfg = WeakConfig { schemes, steps: vec![2, 4, 8], paths: 1_000_000, seed: 12 };
    let st = p.weak(&cfg, &Progress::hidden()).unwrap();
    for f in st.fits.iter().filter(|f| f.target == "E[x0^2]") {
        println!("{f:?}");
        assert!(f.order.is_finite() && (f.order - 2.0).abs() <= 0.3, "{f:?}");
    }
}

/// Heavy: the drag Langevin's stationary law (F = 1, γ = D = 1) at T = 10 with SRA3 at
/// h = 1/160: `E v`, `E v²` from quadrature and the exact identity `E[|v|^0.19 v] = F/γ`
/// within 4.5 standard errors plus the scheme's bias (checked small against h/2).
#[test]
#[ignore]
fn heavy_drag_stationary_moments() {
    let p = catalogue::drag::DragLangevin::stationary();
    let (m1, m2, _) = p.stationary_moments();
    // Quadrature of the stationary density against methods.md T5's table.
    assert!((m1 - 0.916217).abs() < 2e-6 && (m2 - 1.716450).abs() < 2e-6, "{m1} {m2}");
    let cfg = WeakConfig { schemes: vec![SchemeName::Sra3], steps: vec![1600], paths: 200_000, seed: 13 };
    let st = p.weak(&cfg, &Progress::hidden()).unwrap();
    for q in &st.points {
        println!("{} {} ± {} (exact {})", q.target, q.estimate, q.se, q.exact);
        assert!((q.estimate - q.exact).abs() <= 4.5 * q.se + 2e-3, "{q:?}");
    }
    let _ = TestProblem::info(&p);
    let _: &dyn Problem = &p;
}
