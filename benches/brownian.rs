//! Brownian increments `(ΔW, ΔZ)`: fixed grid, exact tree at fixed steps, and the path store
//! at adaptive steps, per step of a run.
//!
//! For m = 1, 300 and 495 Wiener components (keys 0..m; 495 = the jet's 3n at n = 165), each
//! iteration is one *accepted step* over `[0, 1]` on a lattice of `n = 2^16` cells, with `ΔZ`
//! requested (the criterion throughput is `m` component-increments):
//!
//! - `grid`: `GridPath` with cell `1/n`, sequential one-cell steps `k = 0, 1, 2, …`;
//! - `tree-fixed`: `BrownianTree` (1 root, depth 16), the same sequential one-cell steps;
//! - `store-fixed`: `BridgedTree` on that tree, the same steps each followed by `advance` (what
//!   a jet run on `--path tree` does at fixed steps);
//! - `store-adaptive`: `BridgedTree`, steps of irregular off-lattice length (1.37 cells on
//!   average, cycling through 0.61–2.3 cells) followed by `advance`, as an adaptive run asks;
//! - `store-adaptive-rej`: the same, but every fourth step is first tried at twice its length
//!   and rejected (no `advance`) before the accepted one: two queries per such step;
//! - `tree-rand`: the tree queried at one-cell steps in a fixed random order (worst case of
//!   the descent cache; all step indices shuffled once outside the timed loop).
//!
//! The path is called through `&mut dyn BrownianPath`, as `solve` does.
//!
//! Run: `cargo bench --bench brownian -- --noplot`

mod common;

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use jetsde::brownian::rng::trajectory_key;
use jetsde::brownian::{BridgedTree, BrownianPath, BrownianTree, GridPath, TreeSpec};

const DEPTH: u32 = 16;
const CELLS: u64 = 1 << DEPTH;
/// Adaptive step lengths in cells (mean 1.37): off the lattice, never a whole cell.
const ADAPTIVE: [f64; 8] = [1.13, 0.61, 2.3, 1.71, 0.87, 1.49, 1.05, 1.8];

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

struct Buf {
    dw: Vec<f64>,
    dz: Vec<f64>,
}

impl Buf {
    fn query(&mut self, path: &mut dyn BrownianPath, t0: f64, t1: f64) {
        path.increment(black_box(t0), black_box(t1), &mut self.dw, Some(&mut self.dz))
            .expect("query inside the path's span");
        black_box((&self.dw, &self.dz));
    }
}

/// One-cell steps, sequential or in `order`, `advance` after each if `store` (a pass that
/// wraps to 0 is a new solve: the store forgets its revealed points by itself).
fn bench_cells(b: &mut criterion::Bencher<'_>, path: &mut dyn BrownianPath, order: Option<&[u64]>, store: bool, buf: &mut Buf) {
    let nf = CELLS as f64;
    let mut i = 0u64;
    b.iter(|| {
        let k = order.map_or(i, |o| o[i as usize]);
        let (t0, t1) = (k as f64 / nf, (k + 1) as f64 / nf);
        buf.query(path, t0, t1);
        if store {
            path.advance(t1);
        }
        i = (i + 1) % CELLS;
    });
}

/// Adaptive steps of `ADAPTIVE` lengths; with `reject`, every fourth step is first tried at
/// twice its length and rejected.
fn bench_adaptive(b: &mut criterion::Bencher<'_>, path: &mut dyn BrownianPath, reject: bool, buf: &mut Buf) {
    let cell = 1.0 / CELLS as f64;
    let mut t = 0.0f64;
    let mut i = 0usize;
    b.iter(|| {
        let h = ADAPTIVE[i % ADAPTIVE.len()] * cell;
        if t + 2.0 * h >= 1.0 {
            t = 0.0; // a new solve from 0 (the store forgets its revealed points)
        }
        if reject && i % 4 == 3 {
            buf.query(path, t, t + 2.0 * h);
        }
        buf.query(path, t, t + h);
        t += h;
        path.advance(t);
        i += 1;
    });
}

fn brownian(c: &mut Criterion) {
    let traj = trajectory_key(42, 0);
    let spec = TreeSpec::for_step_counts(0.0, 1.0, &[CELLS], 0).unwrap();
    assert_eq!((spec.roots, spec.depth), (1, DEPTH));
    for &m in &[1usize, 300, 495] {
        let keys: Vec<u64> = (0..m as u64).collect();
        let mut buf = Buf { dw: vec![0.0; m], dz: vec![0.0; m] };
        let mut group = c.benchmark_group(format!("brownian/m={m}"));
        group.throughput(Throughput::Elements(m as u64));

        let mut grid = GridPath::new(0.0, 1.0 / CELLS as f64, traj, &keys).unwrap();
        group.bench_function(BenchmarkId::from_parameter("grid"), |b| bench_cells(b, &mut grid, None, false, &mut buf));

        let mut tree = BrownianTree::new(spec, traj, &keys).unwrap();
        group.bench_function(BenchmarkId::from_parameter("tree-fixed"), |b| bench_cells(b, &mut tree, None, false, &mut buf));

        let mut store = BridgedTree::new(spec, traj, &keys).unwrap();
        group.bench_function(BenchmarkId::from_parameter("store-fixed"), |b| bench_cells(b, &mut store, None, true, &mut buf));

        let mut store = BridgedTree::new(spec, traj, &keys).unwrap();
        group.bench_function(BenchmarkId::from_parameter("store-adaptive"), |b| bench_adaptive(b, &mut store, false, &mut buf));

        let mut store = BridgedTree::new(spec, traj, &keys).unwrap();
        group.bench_function(BenchmarkId::from_parameter("store-adaptive-rej"), |b| bench_adaptive(b, &mut store, true, &mut buf));

        let order = shuffled(CELLS);
        let mut tree = BrownianTree::new(spec, traj, &keys).unwrap();
        group.bench_function(BenchmarkId::from_parameter("tree-rand"), |b| bench_cells(b, &mut tree, Some(&order), false, &mut buf));
        group.finish();
    }
}

criterion_group! {
    name = benches;
    config = common::quick();
    targets = brownian
}
criterion_main!(benches);
