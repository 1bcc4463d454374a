//! How do I integrate a system with non-diagonal d × m noise?
//!
//! A 2-D linear system driven by three Wiener processes through a state-dependent 2×3
//! matrix, declared with [`GeneralNoise`]. EM and θ-EM need nothing more; Milstein is refused
//! with a sentence (non-commutative noise needs Lévy areas). No exact solution: the strong
//! study measures against a fine EM run on the same paths (EM, since Milstein is refused: at
//! 128× the finest step its own error is ≈ 1/11 of the finest level's, order ½).
//!
//! `cargo run --release --example non_diagonal`
use jetsde::catalogue::TestProblem;
use jetsde::fnsde::{FnSde, GeneralNoise};
use jetsde::scheme::{self, SchemeName, Theta};
use jetsde::sde::Sde;
use jetsde::study::{Progress, StrongConfig, strong};

type F = fn(f64, &[f64], &mut [f64]);
struct System(FnSde<F, GeneralNoise<F>>);

impl Sde for System {
    type Diffusion = GeneralNoise<F>;
    fn dim(&self) -> usize { 2 }
    fn drift(&self, t: f64, x: &[f64], out: &mut [f64]) { self.0.drift(t, x, out) }
    fn diffusion(&self) -> &GeneralNoise<F> { self.0.diffusion() }
}

impl TestProblem for System {
    fn name(&self) -> &'static str { "2x3-system" }
    fn x0(&self) -> Vec<f64> { vec![1.0, 0.5] }
    fn t_end(&self) -> f64 { 1.0 }
}

fn main() -> jetsde::Result<()> {
    let drift: F = |_t, x, out| { out[0] = -x[0] + 0.5 * x[1]; out[1] = -2.0 * x[1]; };
    // B(x), row-major 2 × 3: out[i * 3 + j] = B_ij.
    let b: F = |_t, x, out| { out[0] = 0.8 * x[0]; out[1] = 0.4; out[2] = 0.6 * x[1]; out[3] = 0.0; out[4] = 0.9 * x[1]; out[5] = 0.5 * x[0]; };
    let p = System(FnSde::new(2, drift, GeneralNoise::new(2, 3, b)));
    match scheme::build(&p, SchemeName::Milstein, p.name()) {
        Err(e) => println!("refused: {e}"),
        Ok(_) => unreachable!("non-commutative noise"),
    }
    let schemes = vec![SchemeName::Em, SchemeName::ThetaEm(Theta::ONE)];
    let cfg = StrongConfig { reference_factor: 128, ..StrongConfig::new(schemes, vec![16, 32, 64, 128], 300, 5) };
    let st = strong::run(&p, &cfg, &Progress::hidden())?;
    println!("reference: {} (check: {:?})", st.reference, st.reference_check);
    for f in &st.fits {
        println!("{:10} strong order {:.2} [{:.2}, {:.2}] (expected {:?})", f.scheme, f.order, f.ci_low, f.ci_high, f.expected);
    }
    Ok(())
}
