//! How do I run SRA1/SRA3 on additive noise that depends on time?
//!
//! SciML's `prob_sde_additive`, `dX = (β/√(1+t) − X/(2(1+t))) dt + αβ/√(1+t) dW`, declared as
//! additive noise `B(t)` ([`AdditiveFn`]): the SRA schemes read `B` at their stage times, and
//! with the linear drift they reach strong order 2. Exact: `X = (X₀ + βt + αβW)/√(1+t)`.
//!
//! `cargo run --release --example time_dependent_additive`
use jetsde::catalogue::{Structure, TestProblem};
use jetsde::fnsde::{AdditiveFn, FnSde};
use jetsde::scheme::SchemeName;
use jetsde::sde::{NoiseKind, Sde};
use jetsde::study::{Progress, StrongConfig, strong};

const ALPHA: f64 = 0.1;
const BETA: f64 = 0.5;

type Model = FnSde<fn(f64, &[f64], &mut [f64]), AdditiveFn<fn(f64, &mut [f64])>>;
struct Additive(Model);

impl Sde for Additive {
    type Diffusion = AdditiveFn<fn(f64, &mut [f64])>;
    fn dim(&self) -> usize { 1 }
    fn drift(&self, t: f64, x: &[f64], out: &mut [f64]) { self.0.drift(t, x, out) }
    fn diffusion(&self) -> &Self::Diffusion { self.0.diffusion() }
}

impl TestProblem for Additive {
    fn name(&self) -> &'static str { "prob_sde_additive" }
    fn x0(&self) -> Vec<f64> { vec![1.0] }
    fn t_end(&self) -> f64 { 1.0 }
    fn exact(&self, t: f64, w: &[f64], out: &mut [f64]) -> bool {
        out[0] = (1.0 + BETA * t + ALPHA * BETA * w[0]) / (1.0 + t).sqrt();
        true
    }
    // Declaring the drift linear makes the expected order 2 for the 1.5 schemes.
    fn structure(&self) -> Structure { Structure { noise: NoiseKind::Additive, linear: true } }
}

fn main() -> jetsde::Result<()> {
    let drift: fn(f64, &[f64], &mut [f64]) = |t, x, out| out[0] = BETA / (1.0 + t).sqrt() - x[0] / (2.0 * (1.0 + t));
    let b: fn(f64, &mut [f64]) = |t, out| out[0] = ALPHA * BETA / (1.0 + t).sqrt();
    let p = Additive(FnSde::new(1, drift, AdditiveFn::new(1, 1, b)));
    let schemes = vec![SchemeName::Em, SchemeName::Sra1, SchemeName::Sra3];
    let st = strong::run(&p, &StrongConfig::new(schemes, vec![8, 16, 32, 64, 128], 500, 7), &Progress::hidden())?;
    for f in &st.fits {
        println!("{:5} strong order {:.2} [{:.2}, {:.2}] (expected {:?})", f.scheme, f.order, f.ci_low, f.ci_high, f.expected);
    }
    Ok(())
}
