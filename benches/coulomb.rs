//! Dense Coulomb kernel (`jetsde::jet::coulomb`): cost per pair interaction.
//!
//! For N = 150, 500, 2000, 5000 beads (uniform in the unit cube, charges in [0.5, 1.5), radii
//! in [0.01, 0.11), fixed seed), each iteration is one full force evaluation
//! `Coulomb::forces` (or `forces_par`), i.e. N(N−1) ordered pair interactions, whichever
//! kernel: the criterion throughput is `Elements(N(N−1))`, so `1/thrpt` is the time per
//! **ordered** pair, time / N(N−1). The full-row kernels evaluate each ordered pair; the
//! symmetric ones evaluate each unordered pair once, so their time per *evaluated* (unordered)
//! pair, time / (N(N−1)/2), is twice the figure criterion prints.
//!
//! Functions, for both laws (`inverse-square`, `softened`), one thread unless `par2`:
//! - `scalar`, `lanes`: the full-row kernels;
//! - `simd-<path>`: `Kernel::Simd` pinned to each SIMD path this CPU supports (`avx512`,
//!   `avx2`);
//! - `sym-lanes`: `Kernel::SymmetricLanes`;
//! - `sym-<path>`: `Kernel::Symmetric` pinned to each SIMD path this CPU supports;
//! - `simd-par2`, `sym-par2`: `Kernel::Simd` / `Kernel::Symmetric` (best path) through
//!   `forces_par` on a 2-thread rayon pool.
//!
//! Group `coulomb-threads/N=<n>` (inverse-square only, n = 50 … 300): `simd`, `sym` against
//! their `par2` forms, for the n from which two threads pay. (Below
//! `coulomb::SYM_SPLIT_MIN` the symmetric `forces_par` is the serial call.)
//!
//! Group `coulomb-farfield/N=<n>` (n = 2000, 5000, 20000; inverse-square, one thread): on the
//! jet-like helix `farfield::jet_helix(n)`, `direct` (`Kernel::Symmetric`, best path) against
//! the Barnes–Hut far field `bh-theta=<θ>` for θ = 0.3, 0.5, 0.7 (tree built in every call).
//! Only this group: `cargo bench --bench coulomb -- --noplot farfield`.
//!
//! The symmetric kernels' block buffers are reserved before timing (as the jet does).
//!
//! Run: `cargo bench --bench coulomb -- --noplot` (one group: append e.g. `'N=2000/'`).

mod common;
#[path = "common/cloud.rs"]
mod cloud;

use std::hint::black_box;

use criterion::{BenchmarkGroup, Criterion, Throughput, criterion_group, criterion_main, measurement::WallTime};
use cloud::{Cloud, cloud};
use jetsde::jet::coulomb::{Coulomb, CoulombLaw, Kernel, SimdPath};

const SIZES: [usize; 4] = [150, 500, 2000, 5000];
const THREAD_SIZES: [usize; 6] = [50, 100, 150, 200, 300, 500];


fn law_name(law: CoulombLaw) -> &'static str {
    match law {
        CoulombLaw::InverseSquare => "inverse-square",
        CoulombLaw::Softened => "softened",
    }
}

/// Time `k` on `s` (serial, or `forces_par` inside `pool`).
fn time(g: &mut BenchmarkGroup<'_, WallTime>, id: String, k: &Coulomb, s: &Cloud, pool: Option<&rayon::ThreadPool>) {
    let n = s.x.len();
    let (mut fx, mut fy, mut fz) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    g.bench_function(id, |b| match pool {
        None => b.iter(|| {
            k.forces(black_box(&s.x), &s.y, &s.z, &s.q, &s.a, &mut fx, &mut fy, &mut fz).expect("lengths");
            black_box(&fx);
        }),
        Some(p) => p.install(|| {
            b.iter(|| {
                k.forces_par(black_box(&s.x), &s.y, &s.z, &s.q, &s.a, &mut fx, &mut fy, &mut fz).expect("lengths");
                black_box(&fx);
            })
        }),
    });
    assert!(fx.iter().all(|v| v.is_finite()));
}

fn reserved(mut k: Coulomb, n: usize) -> Coulomb {
    k.reserve(n);
    k
}

fn bench(c: &mut Criterion) {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().expect("2-thread pool");
    eprintln!("coulomb bench: best SIMD path on this CPU = {:?}", SimdPath::detect());
    for n in SIZES {
        let s = cloud(n);
        let mut g = c.benchmark_group(format!("coulomb/N={n}"));
        g.throughput(Throughput::Elements((n * (n - 1)) as u64));
        for law in [CoulombLaw::InverseSquare, CoulombLaw::Softened] {
            let lname = law_name(law);
            let mut kernels = vec![
                ("scalar".to_string(), Coulomb::new(law, Kernel::Scalar)),
                ("lanes".to_string(), Coulomb::new(law, Kernel::Lanes)),
                ("sym-lanes".to_string(), reserved(Coulomb::new(law, Kernel::SymmetricLanes), n)),
            ];
            for p in SimdPath::ALL {
                if let Ok(k) = Coulomb::with_simd_path(law, p) {
                    kernels.push((format!("simd-{}", p.name()), k));
                }
                if let Ok(k) = Coulomb::symmetric_with_simd_path(law, p) {
                    kernels.push((format!("sym-{}", p.name()), reserved(k, n)));
                }
            }
            for (kname, k) in &kernels {
                time(&mut g, format!("{lname}/{kname}"), k, &s, None);
            }
            time(&mut g, format!("{lname}/simd-par2"), &Coulomb::new(law, Kernel::Simd), &s, Some(&pool));
            time(&mut g, format!("{lname}/sym-par2"), &reserved(Coulomb::new(law, Kernel::Symmetric), n), &s, Some(&pool));
        }
        g.finish();
    }
    let law = CoulombLaw::InverseSquare;
    for n in THREAD_SIZES {
        let s = cloud(n);
        let mut g = c.benchmark_group(format!("coulomb-threads/N={n}"));
        g.throughput(Throughput::Elements((n * (n - 1)) as u64));
        let (simd, sym) = (Coulomb::new(law, Kernel::Simd), reserved(Coulomb::new(law, Kernel::Symmetric), n));
        time(&mut g, "simd".into(), &simd, &s, None);
        time(&mut g, "simd-par2".into(), &simd, &s, Some(&pool));
        time(&mut g, "sym".into(), &sym, &s, None);
        time(&mut g, "sym-par2".into(), &sym, &s, Some(&pool));
        g.finish();
    }
    for n in [2000, 5000, 20000] {
        let [x, y, z, q] = jetsde::jet::farfield::jet_helix(n);
        let s = Cloud { x, y, z, q, a: vec![] };
        let mut g = c.benchmark_group(format!("coulomb-farfield/N={n}"));
        g.throughput(Throughput::Elements((n * (n - 1)) as u64));
        time(&mut g, "direct".into(), &reserved(Coulomb::new(law, Kernel::Symmetric), n), &s, None);
        for theta in [0.3, 0.5, 0.7] {
            let k = reserved(Coulomb::new(law, Kernel::Symmetric).with_far_field(theta).expect("1/R² law"), n);
            time(&mut g, format!("bh-theta={theta}"), &k, &s, None);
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
