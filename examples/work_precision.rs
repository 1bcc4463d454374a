//! How do I compare schemes by work and precision on my own problem?
//!
//! The stochastic Ginzburg–Landau equation `dX = (X − X³) dt + 0.3 dW` (additive noise, no
//! exact solution): fixed steps against adaptive tolerances for EM and SRA3, on the same
//! paths and a fine reference run; error, drift evaluations and seconds per path.
//!
//! `cargo run --release --example work_precision`
use jetsde::catalogue::TestProblem;
use jetsde::fnsde::FnSde;
use jetsde::scheme::SchemeName;
use jetsde::sde::{ConstantNoise, Sde};
use jetsde::study::work_precision::adaptive_study;
use jetsde::study::{AdaptiveWpConfig, Progress};

type F = fn(f64, &[f64], &mut [f64]);
struct Gl(FnSde<F, ConstantNoise>);

impl Sde for Gl {
    type Diffusion = ConstantNoise;
    fn dim(&self) -> usize { 1 }
    fn drift(&self, t: f64, x: &[f64], out: &mut [f64]) { self.0.drift(t, x, out) }
    fn diffusion(&self) -> &ConstantNoise { self.0.diffusion() }
}

impl TestProblem for Gl {
    fn name(&self) -> &'static str { "ginzburg-landau" }
    fn x0(&self) -> Vec<f64> { vec![0.2] }
    fn t_end(&self) -> f64 { 2.0 }
}

fn main() -> jetsde::Result<()> {
    let p = Gl(FnSde::new(1, |_t, x, out| out[0] = x[0] - x[0].powi(3), ConstantNoise::from_columns(&[vec![0.3]])));
    let mut cfg = AdaptiveWpConfig::new(vec![SchemeName::Em, SchemeName::Sra3], vec![16, 64, 256], vec![1e-2, 1e-3, 1e-4], 200, 3);
    cfg.timing_paths = 20;
    let wp = adaptive_study(&p, &cfg, &Progress::hidden())?;
    println!("reference: {}", wp.reference);
    println!("{:6} {:>12} {:>10} {:>12} {:>12}", "scheme", "steps/tol", "error", "drift evals", "s/path");
    for (q, t) in wp.fixed.iter().zip(&wp.fixed_timings) {
        println!("{:6} {:>12} {:>10.2e} {:>12} {:>12.2e}", q.scheme, q.steps, q.error, q.drift_evals, t.seconds_median);
    }
    for a in &wp.adaptive {
        println!("{:6} {:>12.0e} {:>10.2e} {:>12.0} {:>12.2e}", a.scheme, a.tol, a.error, a.drift_evals, a.seconds_median);
    }
    Ok(())
}
