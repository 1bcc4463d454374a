//! The timing loop of the benches that report minima instead of criterion's medians
//! (`coulomb_cpu.rs`, `jet_step_cpu.rs`, `jet_step_threads.rs`; benches/README.md says why).

use jetsde::report::thread_cpu_ns;

/// CPU time of the calling thread (Linux `CLOCK_THREAD_CPUTIME_ID`), in ns.
pub fn cpu_ns() -> f64 {
    thread_cpu_ns().expect("clock_gettime(CLOCK_THREAD_CPUTIME_ID) failed")
}

/// Minimum time per call of each of `nv` variants. `time(v, reps)` runs `reps` back-to-back
/// calls of variant `v` and returns how long they took, in any clock and unit.
///
/// Each variant is first called once (warm-up) and timed once to choose its repetitions, so
/// that a sample lasts at least `sample` (a single call is taken to last at least
/// `resolution`, the clock's tick). Then `samples` rounds time every variant in turn: a slow
/// spell of a shared machine hits all variants alike, and the minimum over the rounds is what
/// a call costs when nothing interferes.
pub fn min_per_call(nv: usize, sample: f64, resolution: f64, samples: usize, mut time: impl FnMut(usize, usize) -> f64) -> Vec<f64> {
    let reps: Vec<usize> = (0..nv)
        .map(|v| {
            time(v, 1);
            (sample / time(v, 1).max(resolution)).ceil() as usize
        })
        .collect();
    let mut best = vec![f64::INFINITY; nv];
    for _ in 0..samples {
        for v in 0..nv {
            best[v] = best[v].min(time(v, reps[v]) / reps[v] as f64);
        }
    }
    best
}
