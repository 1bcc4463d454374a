//! IMEX-θ on the jet: one step of `imex` (block Thomas), `imex-faer`, `baoab-j` and
//! `legacy-jetspin` on the paper's case II at N ≈ 130 beads, and the linear solve alone
//! (factor + solve of the step's S) by block Thomas and by faer's sparse Cholesky.
//!
//! State: case II run with `legacy-jetspin` at Δt = 1e-7 s to t = 9.5 ms (a bent, stressed,
//! moving jet shortly before the first hit; ~15 s to prepare). Steps of h = 1e-7 s follow
//! each other from that state (reset every 4096 steps), with fixed increments drawn once. The Coulomb sum, which dominates every drift evaluation, splits
//! over two threads from 150 points on; on a loaded 2-core machine the numbers vary with the
//! other jobs — compare within one run.
//!
//! Run: `cargo bench --bench imex -- --noplot`

mod common;

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use jetsde::brownian::rng::KeyedRng;
use jetsde::jet::imex::{BlockCholesky, FaerCholesky, ImexSolver, ImexTheta};
use jetsde::jet::model::JetModel;
use jetsde::jet::legacy::LegacyJetspin;
use jetsde::jet::run::{self, RunConfig, Stop};
use jetsde::jet::scene::Scene;
use jetsde::scheme::{self, Scheme, SchemeName};
use jetsde::sde::{Diffusion, Sde};

const T: f64 = 9.5e-3;
const H: f64 = 1e-7;
/// The state evolves step after step (so that BAOAB-J's first-same-as-last evaluation is
/// reused, as in a run) and is reset every 4096 steps (4e-4 s of jet time: no bead event is
/// applied, and none is needed for the cost).
const RESET_EVERY: u32 = 4096;

fn state() -> (JetModel, Vec<f64>) {
    let sc = Scene::load(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/scenes/paper-case-2.toml")).expect("bundled scene");
    let c = RunConfig { scheme: jetsde::jet::schemes::LEGACY, dt: 1e-7, stop: Stop::Time(T), seed: 317, trajectory: 0, print_every: T, ..Default::default() };
    run::run_to_state(&sc, &c).expect("case II runs")
}

fn imex(c: &mut Criterion) {
    let (m, x0) = state();
    let n = m.n();
    eprintln!("imex bench: case II at t = {T} s: N = {n} beads (pending: {})", m.pending.is_some());
    let mut rng = KeyedRng::new(0x1e3e);
    let dw: Vec<f64> = (0..m.diffusion().noise_dim()).map(|_| H.sqrt() * rng.normal()).collect();
    let mut dz = vec![0.0; dw.len()];
    for z in dz.iter_mut().zip(&dw) {
        *z.0 = H * (0.5 * z.1 + (H / 12.0).sqrt() * rng.normal());
    }
    let mut group = c.benchmark_group(format!("jet_step/N={n}"));
    let schemes: Vec<(&str, Box<dyn Scheme<JetModel>>)> = vec![
        ("legacy-jetspin", Box::new(LegacyJetspin::new(&m))),
        ("imex", Box::new(ImexTheta::new(&m, 1.0, ImexSolver::BlockThomas).unwrap())),
        ("imex-faer", Box::new(ImexTheta::new(&m, 1.0, ImexSolver::Faer).unwrap())),
        ("baoab-j", scheme::build(&m, SchemeName::BaoabJ, "case II").unwrap()),
    ];
    for (name, mut s) in schemes {
        let dz_used: &[f64] = if s.meta().needs_dz { &dz } else { &[] };
        let mut x = x0.clone();
        let (mut t, mut k) = (T, 0u32);
        group.bench_function(name, |b| {
            b.iter(|| {
                s.step(&m, black_box(t), black_box(H), black_box(&mut x[..]), black_box(&dw), black_box(dz_used));
                t += H;
                k += 1;
                if k == RESET_EVERY {
                    (t, k) = (T, 0);
                    x.copy_from_slice(&x0);
                }
            })
        });
        assert!(s.take_failure().is_none() && x.iter().all(|v| v.is_finite()), "{name}");
        eprintln!("imex bench: {name}: {} drift evaluations in the last step", s.drift_evals_per_step());
    }
    group.finish();

    // The linear algebra alone, on the step's own S.
    let mut sch = ImexTheta::new(&m, 1.0, ImexSolver::BlockThomas).unwrap();
    let mut x = x0.clone();
    sch.step(&m, T, H, &mut x, &dw, &[]);
    let s = sch.matrix().clone();
    let rhs: Vec<f64> = x0[3 * n..6 * n].iter().map(|v| v * m.derived.mass).collect();
    let mut group = c.benchmark_group(format!("imex_solve/N={n}"));
    let mut bt = BlockCholesky::new(n);
    let mut b = rhs.clone();
    group.bench_function("block-thomas factor+solve", |bch| {
        bch.iter(|| {
            b.copy_from_slice(&rhs);
            bt.factor(black_box(&s)).unwrap();
            bt.solve_in_place(black_box(&mut b));
        })
    });
    let mut fc = FaerCholesky::new(n).unwrap();
    let mut b2 = rhs.clone();
    group.bench_function("faer factor+solve", |bch| {
        bch.iter(|| {
            b2.copy_from_slice(&rhs);
            fc.factor(black_box(&s)).unwrap();
            fc.solve_in_place(black_box(&mut b2));
        })
    });
    group.bench_function("faer symbolic (once per bead count)", |bch| bch.iter(|| FaerCholesky::new(black_box(n)).unwrap()));
    group.finish();
    let d = b.iter().zip(&b2).fold(0.0f64, |e, (p, q)| e.max((p - q).abs()));
    assert!(d <= 1e-10 * b.iter().fold(0.0f64, |e, p| e.max(p.abs())), "solvers disagree: {d:e}");
}

criterion_group! {
    name = benches;
    config = common::quick();
    targets = imex
}
criterion_main!(benches);
