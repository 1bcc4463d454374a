//! How do I run an adaptive solve and save the solution at times of my choosing?
//!
//! A PI-controlled SRA3 solve of the double well `dX = (X − X³) dt + 0.5 dW` on a
//! [`BridgedTree`] (a Brownian path that answers any time by exact bridge sampling), saving at
//! irregular times with [`SaveAt`]: the loop steps onto each requested time.
//!
//! `cargo run --release --example adaptive_saveat`
use jetsde::brownian::{BridgedTree, TreeSpec};
use jetsde::control::{ErrorNorm, PiConfig, PiController};
use jetsde::fnsde::FnSde;
use jetsde::observe::SaveAt;
use jetsde::scheme::{self, SchemeName};
use jetsde::sde::ConstantNoise;
use jetsde::solve::{SolveOptions, Workspace, solve};

fn main() -> jetsde::Result<()> {
    let model = FnSde::new(1, |_t, x: &[f64], out: &mut [f64]| out[0] = x[0] - x[0].powi(3), ConstantNoise::from_columns(&[vec![0.5]]));
    let mut sch = scheme::build(&model, SchemeName::Sra3, "double-well")?;
    // The tree's lattice is only where its values are fixed once; any other time is bridged.
    let spec = TreeSpec::for_step_counts(0.0, 10.0, &[64], 0)?;
    let mut path = BridgedTree::new(spec, 42, &[0])?;
    let times = vec![0.1, 0.37, 1.0, std::f64::consts::PI, 7.77, 10.0];
    let mut save = SaveAt::new(times.clone(), 1);
    let mut ctl = PiController::new(ErrorNorm::tol(1e-3)?, PiConfig::default())?;
    let mut x = vec![0.5];
    let st = solve(&model, sch.as_mut(), &mut path, &mut ctl, &mut save, &mut Workspace::for_model(&model), &mut x, 0.0, 10.0, SolveOptions::default())?;
    println!("{} accepted, {} rejected steps", st.accepted, st.rejected);
    for (i, t) in times.iter().enumerate() {
        println!("X({t:.4}) = {:+.6}", save.state(i)[0]);
    }
    Ok(())
}
