//! Brownian increments `(ΔW, ΔZ)` per second: fixed grid vs exact Brownian tree.
//!
//! For m = 1 and m = 300 Wiener components (keys 0..m), each iteration is one
//! `increment(t_k, t_{k+1}, dw, Some(dz))` call over one step `1/n` of `[0, 1]`, so it
//! produces `m` component-increments (the criterion throughput):
//!
//! - `grid`: `GridPath` with cell `1/n` (n = 1024), sequential unit-cell queries;
//! - `tree-seq/depth=L`: `BrownianTree` on `TreeSpec::for_step_counts(0, 1, &[2^L], 0)`,
//!   queries of consecutive leaf steps `k = 0, 1, 2, …` (wrapping at `n`);
//! - `tree-rand/depth=L`: the same tree, steps in a fixed random order (all `n` step indices
//!   shuffled once, outside the timed loop), so the per-component descent cache rarely helps.
//!
//! Run: `cargo bench --bench brownian -- --noplot`

mod common;

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use jetsde::brownian::rng::trajectory_key;
use jetsde::brownian::{BrownianPath, BrownianTree, GridPath, TreeSpec};

const GRID_STEPS: u64 = 1024;
const DEPTHS: [u32; 2] = [10, 16];

/// Fisher–Yates shuffle of `0..n` with a fixed SplitMix64 stream (setup only).
fn shuffled(n: u64) -> Vec<u64> {
    let mut v: Vec<u64> = (0..n).collect();
    let mut s = 0x0123_4567_89ab_cdefu64;
    let mut next = || {
        s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
        jetsde::brownian::rng::mix64(s)
    };
    for i in (1..v.len()).rev() {
        let j = (next() % (i as u64 + 1)) as usize;
        v.swap(i, j);
    }
    v
}

/// Time one `increment` per iteration over step `order[i]` (cycling through `order`).
fn bench_path(
    b: &mut criterion::Bencher<'_>,
    path: &mut dyn BrownianPath,
    n: u64,
    order: Option<&[u64]>,
    dw: &mut [f64],
    dz: &mut [f64],
) {
    let nf = n as f64;
    let mut i = 0u64;
    b.iter(|| {
        let k = match order {
            Some(o) => o[i as usize],
            None => i,
        };
        let t0 = k as f64 / nf;
        let t1 = (k + 1) as f64 / nf;
        path.increment(black_box(t0), black_box(t1), &mut *dw, Some(&mut *dz))
            .expect("query on the lattice");
        black_box((&*dw, &*dz));
        i += 1;
        if i == n {
            i = 0;
        }
    });
}

fn brownian(c: &mut Criterion) {
    let traj = trajectory_key(42, 0);
    for &m in &[1usize, 300] {
        let keys: Vec<u64> = (0..m as u64).collect();
        let mut dw = vec![0.0; m];
        let mut dz = vec![0.0; m];
        let mut group = c.benchmark_group(format!("brownian/m={m}"));
        group.throughput(Throughput::Elements(m as u64));

        let mut grid = GridPath::new(0.0, 1.0 / GRID_STEPS as f64, traj, &keys).unwrap();
        group.bench_function(BenchmarkId::from_parameter("grid"), |b| {
            bench_path(b, &mut grid, GRID_STEPS, None, &mut dw, &mut dz)
        });

        for depth in DEPTHS {
            let n = 1u64 << depth;
            let spec = TreeSpec::for_step_counts(0.0, 1.0, &[n], 0).unwrap();
            assert_eq!((spec.roots, spec.depth), (1, depth));

            let mut tree = BrownianTree::new(spec, traj, &keys).unwrap();
            group.bench_function(BenchmarkId::from_parameter(format!("tree-seq/depth={depth}")), |b| {
                bench_path(b, &mut tree, n, None, &mut dw, &mut dz)
            });

            let order = shuffled(n);
            let mut tree = BrownianTree::new(spec, traj, &keys).unwrap();
            group.bench_function(BenchmarkId::from_parameter(format!("tree-rand/depth={depth}")), |b| {
                bench_path(b, &mut tree, n, Some(&order), &mut dw, &mut dz)
            });
        }
        group.finish();
    }
}

criterion_group! {
    name = benches;
    config = common::quick();
    targets = brownian
}
criterion_main!(benches);
