//! One step of every registered scheme on `OuBeads::new(n)` (state dimension 3N, 3N Wiener
//! components, three noise groups, so platen15 takes its grouped form).
//!
//! Only `scheme.step(...)` is timed: the increments `(ΔW, ΔZ)` are drawn once, outside the
//! loop, and reused every step (their values do not change the cost). With h = 1e-3 and
//! λ = −1 the state stays bounded anyway; it is also reset to its initial value every
//! 4096 steps (a copy of 3N doubles, negligible against 4096 steps).
//!
//! Run: `cargo bench --bench scheme_step -- --noplot`

mod common;

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use jetsde::brownian::rng::KeyedRng;
use jetsde::catalogue::ou::OuBeads;
use jetsde::scheme::{self, SchemeName};
use jetsde::sde::Sde;

const H: f64 = 1e-3;
const RESET_EVERY: u32 = 4096;

fn scheme_step(c: &mut Criterion) {
    for &n in &[10usize, 100, 1000] {
        let model = OuBeads::new(n);
        let d = model.dim();
        let m = 3 * n;

        // Increments with the right joint law: ΔW = √h U₁, ΔZ = h(ΔW/2 + √(h/12) U₂).
        let mut rng = KeyedRng::new(0x5eed_0000 + n as u64);
        let mut dw = vec![0.0; m];
        let mut dz = vec![0.0; m];
        for j in 0..m {
            let u1 = rng.normal();
            let u2 = rng.normal();
            dw[j] = H.sqrt() * u1;
            dz[j] = H * (0.5 * dw[j] + (H / 12.0).sqrt() * u2);
        }
        let x0 = vec![1.0; d];

        let mut group = c.benchmark_group(format!("scheme_step/N={n}"));
        group.throughput(Throughput::Elements(d as u64));
        for name in SchemeName::ALL {
            let mut s = scheme::build(&model, name, "ou-beads").expect("every scheme applies to additive noise");
            eprintln!(
                "scheme_step: N = {n} (d = {d}), {name}: drift_evals_per_step = {}",
                s.drift_evals_per_step()
            );
            let dz_used: &[f64] = if s.meta().needs_dz { &dz } else { &[] };
            let mut x = x0.clone();
            let mut t = 0.0;
            let mut k = 0u32;
            group.bench_function(BenchmarkId::from_parameter(name.as_str()), |b| {
                b.iter(|| {
                    s.step(&model, black_box(t), black_box(H), black_box(&mut x[..]), black_box(&dw), black_box(dz_used));
                    t += H;
                    k += 1;
                    if k == RESET_EVERY {
                        k = 0;
                        t = 0.0;
                        x.copy_from_slice(&x0);
                    }
                })
            });
            assert!(x.iter().all(|v| v.is_finite()), "{name}: state went non-finite");
        }
        group.finish();
    }
}

criterion_group! {
    name = benches;
    config = common::quick();
    targets = scheme_step
}
criterion_main!(benches);
