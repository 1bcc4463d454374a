//! The jet scheme comparison (`src/study/jet/compare.rs`) on a small instance (a few seconds): the
//! stiff variant of case II (μ = 0.02 Pa s, τ = μ/G = 4e-6 s), 2 paths. The full study is
//! `cargo run --release --bin experiments -- --full --only jet_compare` (experiments/README.md).

use jetsde::study::jet::compare::{CompareConfig, compare};
use jetsde::jet::scene::Scene;

/// EM's real-axis interval is (−2, 0), so on the relaxation rate 1/τ = 2.5e5 s⁻¹ it is stable
/// at 8e-6 s = 2τ (the interval's edge) and unstable at 1.6e-5 s = 4τ (|1 − h/τ| = 3 per
/// step); the 5-ms stability run (hundreds of steps) must show both. IMEX-θ (θ = 1), implicit in the stress
/// block, must be stable at both, and its strong error must shrink when h halves (first order:
/// the ratio is ≈ 2; asked only to be > 1.3, since 2 paths give a noisy mean).
#[test]
fn stiff_variant_em_has_its_limit_and_imex_passes_it() {
    let mut sc = Scene::load(format!("{}/experiments/scenes/paper-case-2.toml", env!("CARGO_MANIFEST_DIR"))).unwrap();
    sc.material.viscosity = 0.02;
    sc.spec.jet.viscosity_pa_s = 0.02;
    let p = |s: &str| jetsde::jet::schemes::parse(s).unwrap();
    let c = CompareConfig {
        schemes: vec![p("em"), p("imex")],
        steps: vec![16, 32],
        window: 2.56e-4,
        t0: 2e-3,
        prerun: (p("legacy-jetspin"), 2e-7),
        reference: p("sra3"),
        reference_factor: 8,
        reference_check_paths: 1,
        paths: 2,
        seed: 7,
        v_cap: 1000.0,
        stability_span: 5e-3,
    };
    let r = compare(&sc, &c, &|| {}).unwrap();
    let pt = |s: &str, n: u64| r.points.iter().find(|q| q.scheme == s && q.steps == n).unwrap();
    assert!(pt("em", 32).long_stable, "{:?}", pt("em", 32));
    assert!(!pt("em", 16).long_stable, "{:?}", pt("em", 16));
    for n in [16, 32] {
        assert!(pt("imex", n).long_stable && pt("imex", n).diverged == 0, "{:?}", pt("imex", n));
    }
    let (e16, e32) = (pt("imex", 16).strong, pt("imex", 32).strong);
    assert!(e16.is_finite() && e32 > 0.0 && e16 / e32 > 1.3, "{e16:e} {e32:e}");
    // The reference against half its step must be far below the errors it measures.
    assert!(r.reference_check < e32 / 100.0, "{} vs {e32:e}", r.reference_check);
}
