//! The jet's cost per drift evaluation and per step of each jet scheme (issue 6, item 5).
//!
//! States: the paper's case II (`experiments/scenes/paper-case-2.toml`, seed 317) run with
//! `legacy-jetspin` at Δt = 1e-7 s to t = 12 ms (≈ 154 beads, bent, stressed, moving, past
//! the first hit), and a 400-bead case II chain built by `JetModel::with_beads` (straight,
//! at rest, unstressed: case II only reaches ≈ 400 beads after a much longer run; its Coulomb
//! sum, which dominates there, costs the same for any geometry). Nothing is cached on disk.
//!
//! For each state, group `jet_step/case2 n=<n>`: `drift` (one `JetModel::drift`), and one
//! `step` of every scheme `jetsde run --scheme` accepts: `legacy-jetspin`, `em`, `milstein`,
//! `platen15` (grouped), `sra1`, `sra3`, `heun-weak2`, `baoab-j`, `imex` (θ = 1, block
//! Cholesky), `imex-faer`. Each step starts from the same state (copied back before every
//! step, 7n values) at `t`, with h = 1e-8 s and fixed increments `ΔW = √h U₁`,
//! `ΔZ = h(ΔW/2 + √(h/12) U₂)` drawn once. The Coulomb sum runs on the rayon pool from 100
//! points (as in a run), so `RAYON_NUM_THREADS=1` gives the one-core figures.
//!
//! Run: `RAYON_NUM_THREADS=1 cargo bench --bench jet_step -- --noplot` (and `=2`).

mod common;
#[path = "common/jet.rs"]
mod jet;

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use jetsde::sde::{Diffusion, Sde};
use jet::H;

fn bench(c: &mut Criterion) {
    let states = jet::states();
    eprintln!("jet_step: rayon threads = {}", rayon::current_num_threads());
    for (m, x0, t) in &states {
        let (m, x0, t) = (m, x0, *t);
        let n = m.n();
        let mut g = c.benchmark_group(format!("jet_step/case2 n={n}"));
        let mut out = vec![0.0; x0.len()];
        // Timed loops run on a worker of the global pool (`rayon::scope`): from outside it, each
        // Coulomb row-block join would inject its job into the pool and sleep on it.
        g.bench_function("drift", |b| rayon::scope(|_| b.iter(|| m.drift(black_box(t), black_box(x0), &mut out))));
        let (dw, dz) = jet::increments(m.diffusion().noise_dim());
        let mut x = x0.clone();
        for (name, mut s) in jet::schemes(m) {
            let dz: &[f64] = if s.meta().needs_dz { &dz } else { &[] };
            eprintln!("jet_step: n = {n}, {name}: {} drift evaluations per step", s.drift_evals_per_step());
            g.bench_function(name.as_str(), |b| {
                rayon::scope(|_| {
                    b.iter(|| {
                        x.copy_from_slice(x0);
                        s.step(m, black_box(t), H, &mut x, &dw, dz);
                    })
                })
            });
            assert!(x.iter().all(|v| v.is_finite()), "{name}: non-finite state after one step");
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
