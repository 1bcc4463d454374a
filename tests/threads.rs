//! Ensembles are bit-identical for 1 and 2 threads: each trajectory's noise is fixed by its
//! global index and reductions run in index order.

use jetsde::catalogue;
use jetsde::scheme::SchemeName;
use jetsde::study::{Progress, StrongConfig, WeakConfig};

fn pool(n: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap()
}

#[test]
fn strong_and_weak_studies_do_not_depend_on_thread_count() {
    let p = catalogue::problem("double-well").unwrap();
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
    let g = catalogue::problem("gbm-weak").unwrap();
    let wc = WeakConfig { schemes: vec![SchemeName::Em, SchemeName::Platen15], steps: vec![4, 8], paths: 100, seed: 3 };
    let a = pool(1).install(|| g.weak(&wc, &Progress::hidden()).unwrap());
    let b = pool(2).install(|| g.weak(&wc, &Progress::hidden()).unwrap());
    for (x, y) in a.points.iter().zip(&b.points) {
        assert_eq!(x.estimate.to_bits(), y.estimate.to_bits());
    }
}
