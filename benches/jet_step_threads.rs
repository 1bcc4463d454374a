//! One fixed `legacy-jetspin` step as a run takes it, on one thread and on two (issue 6's
//! step targets): the step plus drawing the grid path's increments for a step. One thread:
//! the draw, then the step (`jetsde run --threads 1`). Two threads: the next step's draw
//! beside the step (`run::step_drawing_ahead`) and the Coulomb sum's two row blocks from 100
//! points, with the second worker kept spinning by `run::with_hot_helper` (what `jetsde run
//! --threads 2` does). Variants: the exact step, and Coulomb multiple time stepping every 100
//! steps with inner pairs within 1 cm and 2 mm (`jet_step_cpu.rs` explains why restarting
//! every call from one state slightly overestimates those). States: `jet_step.rs`'s.
//!
//! Wall time (`Instant`), **minimum** over 15 samples of ≥ 5 ms of back-to-back steps, the
//! variants and the two pools interleaved sample by sample. The two-thread figures need both
//! cores free: run it on an idle machine (`uptime`), and read the one-thread column against
//! `jet_step_cpu.rs` (CPU time) to see whether the machine was.
//!
//! Run: `cargo bench --bench jet_step_threads` (about 10 s once built; the states take most).

#[allow(dead_code)] // this bench uses only the states
#[path = "common/jet.rs"]
mod jet;
#[allow(dead_code)] // the wall clock here, not cpu_ns
#[path = "common/timing.rs"]
mod timing;

use std::time::Instant;

use jet::H;
use jetsde::brownian::{BrownianPath, GridPath};
use jetsde::jet::legacy::LegacyJetspin;
use jetsde::jet::mts::MultipleStep;
use jetsde::jet::run::{step_drawing_ahead, with_hot_helper};
use jetsde::jet::model::JetModel;
use jetsde::scheme::Scheme;
use jetsde::sde::{Diffusion, Sde};

/// JETSPIN v1.20's step at N ≈ 150 on one core (issue 6).
const JETSPIN_STEP_US: f64 = 500.0;

fn main() {
    let pools = [1, 2].map(|n| rayon::ThreadPoolBuilder::new().num_threads(n).build().expect("pool"));
    for (mut m, x0, t) in jet::states() {
        let n = m.n();
        let dim = m.diffusion().noise_dim();
        let keys: Vec<u64> = (0..dim).map(|j| m.noise_key(j)).collect();
        let mut path = GridPath::new(0.0, H, 0x5EED, &keys).expect("grid path");
        let mut schemes: Vec<(String, Box<dyn Scheme<JetModel>>)> = vec![("exact".into(), Box::new(LegacyJetspin::new(&m)))];
        for (label, rp) in [("mts 100 / 1 cm", 0.01), ("mts 100 / 2 mm", 0.002)] {
            m.multiple_step = Some(MultipleStep { every: 100, primary_cutoff_m: rp, max_displacement_m: None });
            schemes.push((label.into(), Box::new(LegacyJetspin::new(&m))));
            m.multiple_step = None;
        }
        let m = &m;
        let names: Vec<String> = schemes.iter().map(|(s, _)| s.clone()).collect();
        let nv = names.len();
        let mut bufs = [vec![0.0; dim], vec![0.0; dim], vec![0.0; dim], vec![0.0; dim]];
        let mut x = x0.clone();
        let mut k = 0u64;
        // `reps` steps of variant v on the calling worker, drawing ahead when `ahead`; seconds.
        let mut run = |v: usize, ahead: bool, reps: usize| -> f64 {
            let s = &mut schemes[v].1;
            let [dw, dz, dw2, dz2] = &mut bufs;
            let t0 = Instant::now();
            for _ in 0..reps {
                let (ta, tb, tc) = (k as f64 * H, (k + 1) as f64 * H, (k + 2) as f64 * H);
                if !ahead {
                    path.increment(ta, tb, dw, Some(dz)).expect("draw");
                }
                x.copy_from_slice(&x0);
                let next = ahead.then(|| (&mut path as &mut (dyn BrownianPath + 'static), tb, tc, &mut dw2[..], &mut dz2[..]));
                assert_eq!(step_drawing_ahead(s.as_mut(), m, t, H, &mut x, dw, dz, next), ahead);
                if ahead {
                    std::mem::swap(dw, dw2);
                    std::mem::swap(dz, dz2);
                }
                k = (k + 1) % 4096;
            }
            assert!(x.iter().all(|v| v.is_finite()), "non-finite state after one step");
            t0.elapsed().as_secs_f64()
        };
        // Variant 2v: scheme v on one thread; 2v + 1: on two, drawing ahead with the helper
        // spinning. Samples of ≥ 5 ms (seconds), 15 rounds.
        let best = timing::min_per_call(2 * nv, 5e-3, 1e-9, 15, |w, reps| {
            let v = w / 2;
            if w % 2 == 0 {
                pools[0].install(|| run(v, false, reps))
            } else {
                pools[1].install(|| with_hot_helper(|| run(v, true, reps)))
            }
        });
        for (v, name) in names.iter().enumerate() {
            let (one, two) = (best[2 * v] * 1e6, best[2 * v + 1] * 1e6);
            println!(
                "n={n} legacy-jetspin {name}: 1 thread {one:.1} µs ({:.1}× JETSPIN), 2 threads {two:.1} µs ({:.1}×), 2/1 speed-up {:.2}",
                JETSPIN_STEP_US / one,
                JETSPIN_STEP_US / two,
                one / two
            );
        }
    }
}
