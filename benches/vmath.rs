//! The drag's slice logarithm and exponential (`jetsde::vmath`) against the C library's
//! scalar `f64::ln` / `f64::exp` on the same 160 values (a jet's bead count): segment
//! lengths 0.1–6 mm for ln, the drag's exponents −12 … −4 for exp. Throughput is per element.
//!
//! Run: `cargo bench --bench vmath -- --noplot`

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use jetsde::vmath::{exp_in_place, exp_portable, ln_in_place, ln_portable};

const N: usize = 160;

fn vmath(c: &mut Criterion) {
    let lens: Vec<f64> = (0..N).map(|i| 1e-4 * (1.0 + 0.37 * i as f64)).collect();
    let args: Vec<f64> = (0..N).map(|i| -12.0 + 0.05 * i as f64).collect();
    let mut buf = vec![0.0; N];
    let mut g = c.benchmark_group("vmath");
    g.throughput(Throughput::Elements(N as u64));
    let variants: [(&str, &[f64], fn(&mut [f64])); 6] = [
        ("ln/slice", &lens, ln_in_place),
        ("ln/slice-portable", &lens, ln_portable),
        ("ln/libm", &lens, |x| x.iter_mut().for_each(|v| *v = v.ln())),
        ("exp/slice", &args, exp_in_place),
        ("exp/slice-portable", &args, exp_portable),
        ("exp/libm", &args, |x| x.iter_mut().for_each(|v| *v = v.exp())),
    ];
    for (id, input, f) in variants {
        // Each call refills the buffer from its input first (a 1.3 KB copy, the same in all).
        g.bench_function(id, |b| {
            b.iter(|| {
                buf.copy_from_slice(input);
                f(black_box(&mut buf));
            })
        });
    }
    g.finish();
}

criterion_group!(benches, vmath);
criterion_main!(benches);
