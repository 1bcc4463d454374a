//! Dense Coulomb kernel: **per-thread CPU time** per ordered pair, for a machine whose other
//! tenants make wall-clock medians unreliable (benches/README.md, "coulomb").
//!
//! For N = 150, 500, 2000, 5000 (the states of `benches/coulomb.rs`: uniform in the unit cube,
//! charges in [0.5, 1.5), radii in [0.01, 0.11), fixed seed) and both laws, every kernel is
//! timed by `CLOCK_THREAD_CPUTIME_ID` (time this thread ran, which being descheduled does not
//! inflate). One sample is `k` back-to-back calls of `Coulomb::forces` with `k` chosen so a
//! sample takes ≥ 2 ms; the kernels are interleaved sample by sample (so a slow phase of the
//! machine hits all of them), and the figure is the **minimum** over `REPEATS` samples of
//! time / (k · N(N−1)), ns per ordered pair. Symmetric kernels evaluate N(N−1)/2 pairs, so their
//! time per evaluated pair is twice the figure.
//!
//! Run: `cargo bench --bench coulomb_cpu` (about a minute); `-- 150 500` restricts N.

#[path = "common/cloud.rs"]
mod cloud;
#[path = "common/timing.rs"]
mod timing;

use std::hint::black_box;

use cloud::cloud;
use jetsde::jet::coulomb::{Coulomb, CoulombLaw, Kernel, SimdPath};
use timing::cpu_ns;

const SIZES: [usize; 4] = [150, 500, 2000, 5000];
const REPEATS: usize = 15;


fn main() {
    let args: Vec<usize> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let sizes: Vec<usize> = if args.is_empty() { SIZES.to_vec() } else { args };
    println!("best SIMD path: {:?}; ns per ordered pair, min CPU time over {REPEATS} samples", SimdPath::detect());
    for law in [CoulombLaw::InverseSquare, CoulombLaw::Softened] {
        for &n in &sizes {
            let s = cloud(n);
            let mut ks: Vec<(String, Coulomb)> = vec![
                ("scalar".into(), Coulomb::new(law, Kernel::Scalar)),
                ("lanes".into(), Coulomb::new(law, Kernel::Lanes)),
                ("sym-lanes".into(), Coulomb::new(law, Kernel::SymmetricLanes)),
            ];
            for p in SimdPath::ALL {
                if let Ok(k) = Coulomb::with_simd_path(law, p) {
                    ks.push((format!("simd-{}", p.name()), k));
                }
                if let Ok(k) = Coulomb::symmetric_with_simd_path(law, p) {
                    ks.push((format!("sym-{}", p.name()), k));
                }
            }
            for (_, k) in &mut ks {
                k.reserve(n);
            }
            let (mut fx, mut fy, mut fz) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            let mut call = |k: &Coulomb| {
                k.forces(black_box(&s.x), &s.y, &s.z, &s.q, &s.a, &mut fx, &mut fy, &mut fz).expect("lengths");
                black_box(&fx);
            };
            // Samples of ≥ 2 ms (CPU ns); per call, then per ordered pair.
            let best: Vec<f64> = timing::min_per_call(ks.len(), 2e6, 1.0, REPEATS, |i, reps| {
                let t0 = cpu_ns();
                for _ in 0..reps {
                    call(&ks[i].1);
                }
                cpu_ns() - t0
            })
            .into_iter()
            .map(|t| t / (n * (n - 1)) as f64)
            .collect();
            let row: Vec<String> = ks.iter().zip(&best).map(|((name, _), t)| format!("{name} {t:.3}")).collect();
            println!("{law:?} N={n}: {}", row.join(" | "));
        }
    }
}
