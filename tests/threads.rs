//! Ensembles are bit-identical for 1 and 2 threads: each trajectory's noise is fixed by its
//! global index and reductions run in index order.

use jetsde::scheme::SchemeName;
use jetsde::study::{Progress, StrongConfig, WeakConfig};

fn pool(n: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap()
}

#[test]
fn strong_and_weak_studies_do_not_depend_on_thread_count() {
    let p = jetsde::study::problem("double-well").unwrap();
    let cfg = StrongConfig::new(vec![SchemeName::Em, SchemeName::Sra3], vec![16, 32, 64], 64, 5);
    let a = pool(1).install(|| p.strong(&cfg, &Progress::hidden()).unwrap());
    let b = pool(2).install(|| p.strong(&cfg, &Progress::hidden()).unwrap());
    assert_eq!(a.errors, b.errors);
    for (x, y) in a.points.iter().zip(&b.points) {
        assert_eq!(x.error.to_bits(), y.error.to_bits());
        assert_eq!(x.se.to_bits(), y.se.to_bits());
    }
    for (x, y) in a.fits.iter().zip(&b.fits) {
        assert_eq!(x.order.to_bits(), y.order.to_bits());
        assert_eq!(x.boot_low.map(f64::to_bits), y.boot_low.map(f64::to_bits));
    }
    let g = jetsde::study::problem("gbm-weak").unwrap();
    let wc = WeakConfig { schemes: vec![SchemeName::Em, SchemeName::Platen15], steps: vec![4, 8], paths: 100, seed: 3 };
    let a = pool(1).install(|| g.weak(&wc, &Progress::hidden()).unwrap());
    let b = pool(2).install(|| g.weak(&wc, &Progress::hidden()).unwrap());
    for (x, y) in a.points.iter().zip(&b.points) {
        assert_eq!(x.estimate.to_bits(), y.estimate.to_bits());
    }
}

/// One jet trajectory gives the same state on 1 and 2 threads, whether it is started inside a
/// pool or from a plain thread (then it moves onto a worker of the global pool and keeps the
/// other worker spinning for its joins, jet/run.rs `with_hot_helper`). Case II to 7.5 ms at
/// Δt = 1e-7 s passes every parallel branch of a fixed-step run: the next step's increments
/// drawn beside the step from 32 beads on (and discarded at each of the ~100 insertions,
/// whose new bead changes the keys), and the two-block Coulomb sum from 100 points on
/// (n = 105 at the end).
#[test]
fn one_jet_trajectory_does_not_depend_on_thread_count() {
    use jetsde::jet::run::{self, RunConfig, Stop};
    use jetsde::jet::scene::Scene;
    let sc = Scene::load(concat!(env!("CARGO_MANIFEST_DIR"), "/experiments/scenes/paper-case-2.toml")).unwrap();
    let c = RunConfig { scheme: jetsde::jet::schemes::LEGACY, dt: 1e-7, stop: Stop::Time(7.5e-3), seed: 5, trajectory: 0, ..Default::default() };
    let (m1, x1) = pool(1).install(|| run::run_to_state(&sc, &c)).unwrap();
    assert!(m1.n() >= 103, "n = {}: the two-block Coulomb sum needs ≥ 100 points", m1.n());
    let (m2, x2) = pool(2).install(|| run::run_to_state(&sc, &c)).unwrap();
    let (m3, x3) = run::run_to_state(&sc, &c).unwrap();
    for (m, x) in [(&m2, &x2), (&m3, &x3)] {
        assert_eq!(m.beads.id, m1.beads.id);
        assert_eq!(x.len(), x1.len());
        for (a, b) in x.iter().zip(&x1) {
            assert_eq!(a.to_bits(), b.to_bits());
        }
    }
}

/// The spinning helper stops when the work it accompanies panics: the panic reaches the caller
/// instead of leaving the helper spinning and the join waiting on it forever (without the stop
/// on unwind this test hangs). And on a 2-thread pool the work's result comes back.
#[test]
fn the_spinning_helper_stops_when_its_work_panics() {
    use jetsde::jet::run::with_hot_helper;
    let p = pool(2);
    assert_eq!(p.install(|| with_hot_helper(|| rayon::join(|| 20, || 22))), (20, 22));
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| p.install(|| with_hot_helper(|| -> u32 { panic!("work failed") }))));
    let msg = r.expect_err("the panic must propagate");
    assert_eq!(msg.downcast_ref::<&str>(), Some(&"work failed"));
}
