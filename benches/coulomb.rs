//! Dense Coulomb kernel (`jetsde::jet::coulomb`): cost per pair interaction.
//!
//! For N = 150, 500, 2000, 5000 beads (uniform in the unit cube, charges in [0.5, 1.5), radii
//! in [0.01, 0.11), fixed seed), each iteration is one full force evaluation
//! `Coulomb::forces` (or `forces_par`), i.e. N(N−1) ordered pair interactions: the criterion
//! throughput is `Elements(N(N−1))`, so `1/thrpt` is the time per pair.
//!
//! Functions, for both laws (`inverse-square`, `softened`):
//! - `scalar`, `lanes`: those kernels, one thread;
//! - `simd-<path>`: `Kernel::Simd` pinned to each SIMD path this CPU supports (`avx512`,
//!   `avx2`), one thread;
//! - `simd-par2`: `Kernel::Simd` (best path) through `forces_par` on a 2-thread rayon pool.
//!
//! Run: `cargo bench --bench coulomb -- --noplot`

mod common;

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use jetsde::brownian::rng::KeyedRng;
use jetsde::jet::coulomb::{Coulomb, CoulombLaw, Kernel, SimdPath};
use rand_core::Rng;

const SIZES: [usize; 4] = [150, 500, 2000, 5000];

struct State {
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    q: Vec<f64>,
    a: Vec<f64>,
}

fn state(n: usize) -> State {
    let mut rng = KeyedRng::new(0xC0u64 ^ n as u64);
    let mut u = || (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
    let mut s = State { x: vec![], y: vec![], z: vec![], q: vec![], a: vec![] };
    for _ in 0..n {
        s.x.push(u());
        s.y.push(u());
        s.z.push(u());
        s.q.push(0.5 + u());
        s.a.push(0.01 + 0.1 * u());
    }
    s
}

fn bench(c: &mut Criterion) {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().expect("2-thread pool");
    eprintln!("coulomb bench: best SIMD path on this CPU = {:?}", SimdPath::detect());
    for n in SIZES {
        let s = state(n);
        let (mut fx, mut fy, mut fz) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let mut g = c.benchmark_group(format!("coulomb/N={n}"));
        g.throughput(Throughput::Elements((n * (n - 1)) as u64));
        for law in [CoulombLaw::InverseSquare, CoulombLaw::Softened] {
            let lname = match law {
                CoulombLaw::InverseSquare => "inverse-square",
                CoulombLaw::Softened => "softened",
            };
            let mut kernels = vec![
                ("scalar".to_string(), Coulomb::new(law, Kernel::Scalar)),
                ("lanes".to_string(), Coulomb::new(law, Kernel::Lanes)),
            ];
            for p in [SimdPath::Avx512, SimdPath::Avx2] {
                if let Ok(k) = Coulomb::with_simd_path(law, p) {
                    kernels.push((format!("simd-{}", p.name()), k));
                }
            }
            for (kname, k) in &kernels {
                g.bench_function(format!("{lname}/{kname}"), |b| {
                    b.iter(|| {
                        k.forces(black_box(&s.x), &s.y, &s.z, &s.q, &s.a, &mut fx, &mut fy, &mut fz).expect("lengths");
                        black_box(&fx);
                    })
                });
            }
            let k = Coulomb::new(law, Kernel::Simd);
            g.bench_function(format!("{lname}/simd-par2"), |b| {
                pool.install(|| {
                    b.iter(|| {
                        k.forces_par(black_box(&s.x), &s.y, &s.z, &s.q, &s.a, &mut fx, &mut fy, &mut fz).expect("lengths");
                        black_box(&fx);
                    })
                })
            });
            assert!(fx.iter().all(|v| v.is_finite()));
        }
        g.finish();
    }
}

criterion_group! {
    name = benches;
    config = common::quick();
    targets = bench
}
criterion_main!(benches);
