//! `jet_step.rs` in per-thread CPU time, for a loaded machine (benches/README.md): the same
//! states, schemes and increments; for each, the **minimum** over 15 samples of the CPU time
//! (`CLOCK_THREAD_CPUTIME_ID`) of one drift evaluation or one step, a sample being ≥ 5 ms of
//! back-to-back calls, the variants interleaved sample by sample. One thread: everything runs
//! inside a 1-thread rayon pool. Two-thread figures need wall time on free cores:
//! `jet_step.rs` with `RAYON_NUM_THREADS=2`.
//!
//! Run: `cargo bench --bench jet_step_cpu` (about two minutes).

#[path = "common/jet.rs"]
mod jet;
#[path = "common/timing.rs"]
mod timing;

use std::hint::black_box;

use jet::H;
use timing::cpu_ns;
use jetsde::jet::model::JetModel;
use jetsde::sde::{Diffusion, Sde};

type V3 = nalgebra::Vector3<f64>;

fn main() {
    // Everything runs on the single worker of a 1-thread pool: there `rayon::join` runs both
    // halves inline, so the thread's CPU time is the whole cost. (From outside a pool, the
    // Coulomb sum's join would run on the pool's worker and escape this thread's clock.)
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("1-thread pool");
    pool.install(measure);
}

fn measure() {
    for (mut m, x0, t) in jet::states() {
        let n = m.n();
        let (dw, dz) = jet::increments(m.diffusion().noise_dim());
        let mut x = x0.clone();
        let mut out = vec![0.0; x0.len()];
        let mut names = vec!["drift".to_string()];
        let mut schemes = jet::schemes(&m);
        // The plain three-evaluation legacy step (a± by two independent drifts), next to the
        // shared one: the gain of sharing the supporting values' position-only work.
        schemes.insert(1, ("legacy-jetspin-plain".into(), Box::new(jetsde::jet::legacy::LegacyJetspin::plain(&m))));
        // With Coulomb multiple time stepping (src/jet/mts.rs): a list every 100 steps, inner
        // pairs within 1 cm (JETSPIN's examples 5 and 6) or 2 mm. Every call restarts from the
        // same state and time, so each list step finds no earlier list at an earlier time and
        // also sums the supporting values exactly: two exact sums per 100 steps where a run
        // has one, which makes these figures a slight overestimate of a run's.
        for (label, rp) in [("legacy-jetspin+mts100/1cm", 0.01), ("legacy-jetspin+mts100/2mm", 0.002)] {
            m.multiple_step = Some(jetsde::jet::mts::MultipleStep { every: 100, primary_cutoff_m: rp, max_displacement_m: None });
            schemes.insert(2, (label.into(), Box::new(jetsde::jet::legacy::LegacyJetspin::new(&m))));
            m.multiple_step = None;
        }
        names.extend(schemes.iter().map(|(s, _)| s.clone()));
        // One call of variant v (0: the drift, then the schemes).
        let mut call = |v: usize| {
            if v == 0 {
                m.drift(black_box(t), black_box(&x0), &mut out);
            } else {
                let s = &mut schemes[v - 1].1;
                let dz: &[f64] = if s.meta().needs_dz { &dz } else { &[] };
                x.copy_from_slice(&x0);
                s.step(&m, black_box(t), H, &mut x, &dw, dz);
                assert!(x.iter().all(|v| v.is_finite()), "non-finite state after one step");
            }
        };
        // Samples of ≥ 5 ms (CPU ns), 15 rounds.
        let best = timing::min_per_call(names.len(), 5e6, 1.0, 15, |v, reps| {
            let t0 = cpu_ns();
            for _ in 0..reps {
                call(v);
            }
            cpu_ns() - t0
        });
        for (name, b) in names.iter().zip(&best) {
            println!("n={n} {name}: {:.1} µs", b / 1e3);
        }
        // The curvature of the drift's geometry pass: the centre construction (three square
        // roots, the drift's until 081a779) against the sqrt-free vector, over the state's
        // consecutive bead triples, ns per bead (min over 15 samples of 2000 sweeps).
        let r = |k: usize| JetModel::r(&x0, k);
        let triples: Vec<_> = (2..n).map(|k| (r(k + 1), r(k), r(k - 1))).collect();
        let mut sink = nalgebra::Vector3::zeros();
        let mut per_bead = |f: &dyn Fn(&(V3, V3, V3)) -> V3| {
            let mut b = f64::INFINITY;
            for _ in 0..15 {
                let t0 = cpu_ns();
                for _ in 0..2000 {
                    for p in black_box(&triples) {
                        sink += f(p);
                    }
                }
                b = b.min((cpu_ns() - t0) / (2000 * triples.len()) as f64);
            }
            b
        };
        let old = per_bead(&|&(a, b, c)| {
            let (k, d) = JetModel::curvature(a, b, c);
            d * k
        });
        let new = per_bead(&|&(a, b, c)| JetModel::curvature_vector(a, b, c));
        println!("n={n} curvature per bead: centre construction {old:.1} ns, sqrt-free vector {new:.1} ns ({:e})", sink.norm());
    }
}
