//! Where splitting the symmetric Coulomb kernel over two threads pays (`SYM_SPLIT_MIN`,
//! src/jet/coulomb.rs "Threads"): for each n, **wall** time per call of
//! - `serial`: `Kernel::Symmetric` (1/R², this CPU's best path) in one block, `forces`;
//! - `split`: the same kernel in two row blocks, `forces_par` on a 2-thread rayon pool;
//!
//! both called from inside that pool (as the jet's drift is, in a run with `--threads 2`).
//! One sample is k back-to-back calls (k chosen so a sample takes ≥ 1 ms); the two variants
//! alternate sample by sample, `SAMPLES` samples each. Printed: the minimum and the median
//! time per call of each, and the speed-ups min/min (what two free cores give) and
//! median/median (what the shared machine gave during the run). The states are those of
//! `benches/coulomb.rs` (uniform in the unit cube, fixed seed).
//!
//! Run: `cargo bench --bench coulomb_split` (about a minute); `-- 100 150` restricts n.

#[path = "common/cloud.rs"]
mod cloud;

use std::hint::black_box;
use std::time::Instant;

use cloud::{Cloud, cloud};
use jetsde::jet::coulomb::{Coulomb, CoulombLaw, Kernel};

const SIZES: [usize; 9] = [40, 60, 80, 100, 120, 148, 200, 300, 500];
const SAMPLES: usize = 41;

fn main() {
    let args: Vec<usize> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let sizes: Vec<usize> = if args.is_empty() { SIZES.to_vec() } else { args };
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().expect("2-thread pool");
    println!("n, serial min µs, split min µs, speed-up (min/min), serial median µs, split median µs, speed-up (median/median)");
    for n in sizes {
        let Cloud { x, y, z, q, .. } = cloud(n);
        let one = Coulomb::new(CoulombLaw::InverseSquare, Kernel::Symmetric).with_split_min(usize::MAX);
        let mut two = Coulomb::new(CoulombLaw::InverseSquare, Kernel::Symmetric).with_split_min(0);
        two.reserve(n);
        let (mut fx, mut fy, mut fz) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let times = pool.install(|| {
            let mut call = |v: usize| {
                let r = if v == 0 {
                    one.forces(black_box(&x), &y, &z, &q, &[], &mut fx, &mut fy, &mut fz)
                } else {
                    two.forces_par(black_box(&x), &y, &z, &q, &[], &mut fx, &mut fy, &mut fz)
                };
                r.expect("coulomb");
            };
            let reps: Vec<usize> = (0..2)
                .map(|v| {
                    call(v);
                    let t0 = Instant::now();
                    call(v);
                    (1e-3 / t0.elapsed().as_secs_f64().max(1e-9)).ceil() as usize
                })
                .collect();
            let mut t = [Vec::new(), Vec::new()];
            for _ in 0..SAMPLES {
                for v in 0..2 {
                    let t0 = Instant::now();
                    for _ in 0..reps[v] {
                        call(v);
                    }
                    t[v].push(t0.elapsed().as_secs_f64() / reps[v] as f64 * 1e6);
                }
            }
            t
        });
        let stat = |v: &[f64]| {
            let mut s = v.to_vec();
            s.sort_by(f64::total_cmp);
            (s[0], s[s.len() / 2])
        };
        let ((smin, smed), (pmin, pmed)) = (stat(&times[0]), stat(&times[1]));
        println!("{n}, {smin:.2}, {pmin:.2}, {:.2}, {smed:.2}, {pmed:.2}, {:.2}", smin / pmin, smed / pmed);
    }
}
