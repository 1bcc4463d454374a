//! How do I define my own SDE and measure its strong and weak orders?
//!
//! Geometric Brownian motion `dX = λX dt + μX dW` as a user problem: a drift closure, a
//! diagonal-noise closure, and three facts (name, initial value and horizon, the exact
//! solution `X₀ exp((λ − μ²/2)t + μW(t))` and exact moments).
//!
//! `cargo run --release --example user_sde`
use jetsde::catalogue::{TestProblem, WeakTarget};
use jetsde::fnsde::{DiagonalFn, FnSde};
use jetsde::scheme::SchemeName;
use jetsde::sde::Sde;
use jetsde::study::{Progress, StrongConfig, WeakConfig, strong, weak};

const LAMBDA: f64 = 0.5;
const MU: f64 = 1.0;

type Noise = DiagonalFn<fn(f64, usize, f64) -> f64>;
struct Gbm(FnSde<fn(f64, &[f64], &mut [f64]), Noise>);

impl Sde for Gbm {
    type Diffusion = Noise;
    fn dim(&self) -> usize { 1 }
    fn drift(&self, t: f64, x: &[f64], out: &mut [f64]) { self.0.drift(t, x, out) }
    fn diffusion(&self) -> &Noise { self.0.diffusion() }
}

impl TestProblem for Gbm {
    fn name(&self) -> &'static str { "my-gbm" }
    fn x0(&self) -> Vec<f64> { vec![1.0] }
    fn t_end(&self) -> f64 { 1.0 }
    fn exact(&self, t: f64, w: &[f64], out: &mut [f64]) -> bool {
        out[0] = ((LAMBDA - 0.5 * MU * MU) * t + MU * w[0]).exp();
        true
    }
    fn weak_targets(&self) -> Vec<WeakTarget> {
        vec![WeakTarget { name: "E[X(1)]", f: |x| x[0], exact: LAMBDA.exp() }]
    }
}

fn main() -> jetsde::Result<()> {
    let p = Gbm(FnSde::new(1, |_t, x, out| out[0] = LAMBDA * x[0], DiagonalFn::new(1, |_t, _k, x| MU * x)));
    let schemes = vec![SchemeName::Em, SchemeName::Milstein];
    let st = strong::run(&p, &StrongConfig::new(schemes.clone(), vec![16, 32, 64, 128, 256], 1000, 1), &Progress::hidden())?;
    for f in &st.fits {
        println!("strong {:9} order {:.2} [{:.2}, {:.2}] (expected {:?})", f.scheme, f.order, f.ci_low, f.ci_high, f.expected);
    }
    let wk = weak::run(&p, &WeakConfig { schemes, steps: vec![4, 8, 16, 32], paths: 200_000, seed: 2 }, &Progress::hidden())?;
    // From differences of neighbouring levels on the same paths (`wk.diff_fits`): their
    // Monte-Carlo variance is far below that of the bias against the exact mean (`wk.fits`),
    // which these paths do not resolve (its fit is NaN then).
    for f in &wk.diff_fits {
        println!("weak   {:9} order {:.2} [{:.2}, {:.2}] (expected {:?}) on {}", f.scheme, f.order, f.ci_low, f.ci_high, f.expected, f.target);
    }
    Ok(())
}
