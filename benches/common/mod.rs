//! Shared by every bench file: the short criterion configuration that keeps a full
//! `cargo bench` run to minutes on the 2-core machine (see benches/README.md).

use std::time::Duration;

use criterion::Criterion;

/// Warm-up 0.5 s, measurement 2 s, 20 samples.
pub fn quick() -> Criterion {
    Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .sample_size(20)
}
