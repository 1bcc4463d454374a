//! The extreme-case suite's guard and diagnosis (issue 4 item 5; `src/study/jet/diagnose.rs`), on
//! two scenes of `experiments/scenes/extreme/` for short windows (a few seconds in all). The
//! whole suite is `cargo run --release --bin experiments -- --full --only extreme`.

use jetsde::study::jet::diagnose::guarded;
use jetsde::scheme::SchemeName;
use jetsde::jet::scene::Scene;

fn scene(name: &str) -> Scene {
    Scene::load(format!("{}/experiments/scenes/extreme/{name}.toml", env!("CARGO_MANIFEST_DIR"))).unwrap()
}

fn scheme(s: &str) -> SchemeName {
    jetsde::jet::schemes::parse(s).unwrap()
}

/// τ = μ/G = 1e-8 s at h = 1e-7 s: explicit Euler has the relaxation factor |1 − h/τ| = 9 per
/// step, so EM must be stopped within a few steps, with the diagnosis naming the relaxation as
/// the stiff term and a stable-step estimate below 2τ (EM's real-axis interval is (−2, 0));
/// re-running at that estimate must then be stable (the estimate is predictive, not only
/// smaller). IMEX-θ, implicit in the stress block, must be stable at the scene's step.
#[test]
fn near_newtonian_em_is_stopped_and_diagnosed_and_its_estimate_runs() {
    let sc = scene("near-newtonian");
    let until = 1e-4; // 1000 steps at 1e-7 s (one bead: insertions start near 0.5 ms)
    let o = guarded(&sc, scheme("em"), 1e-7, until, 1000.0);
    assert_eq!(o.status, "stopped", "{o:?}");
    let d = o.diagnosis.as_ref().unwrap();
    assert!(d.t > 0.0 && d.t <= until, "{d:?}");
    assert!(d.reason == "energy above cap" || d.reason.starts_with("non-finite"), "{d:?}");
    assert_eq!(d.stiff_term, "stress relaxation", "{d:?}");
    assert!((d.stiff_rate - 1e8).abs() < 1e6, "{d:?}");
    assert!(d.h_stable > 1e-8 && d.h_stable <= 2e-8, "{d:?}");
    assert_ne!(d.force_term, "none", "{d:?}");
    let v = guarded(&sc, scheme("em"), d.h_stable, until, 1000.0);
    assert_eq!(v.status, "stable", "EM at the estimated step {:e}: {v:?}", d.h_stable);
    assert!(v.max_veq.is_finite() && v.max_veq < 1000.0);

    for s in ["imex", "imex:0.5"] {
        let o = guarded(&sc, scheme(s), 1e-7, until, 1000.0);
        assert_eq!(o.status, "stable", "{s}: {o:?}");
        assert!(o.max_veq.is_finite() && o.max_veq < 1000.0, "{s}: {o:?}");
    }
}

/// h = 1e-4 s to 1e-2 s (100 steps, insertions and the first collector contacts): whatever
/// each scheme does, the run must end as `stable` or `stopped` with a diagnosis — never a
/// panic, another error, or a non-finite state reported as stable.
#[test]
fn large_step_runs_end_stable_or_diagnosed() {
    let sc = scene("large-step");
    for s in ["em", "legacy-jetspin", "sra3", "baoab-j", "imex"] {
        let o = guarded(&sc, scheme(s), 1e-4, 1e-2, 1000.0);
        match o.status {
            "stable" => assert!(o.max_veq.is_finite() && o.max_veq <= 1000.0, "{s}: {o:?}"),
            "stopped" => assert!(o.diagnosis.is_some(), "{s}: {o:?}"),
            _ => panic!("{s}: {o:?}"),
        }
    }
}
