//! # jetsde
//!
//! A research toolkit for stochastic differential equations built around the 3-D
//! electrospinning jet model of Lauricella, Pisignano & Succi (2016).
//!
//! # Your own SDE in thirty lines
//! A model is a drift closure and a diffusion of one of the noise shapes ([`fnsde`]); a
//! problem the studies can run adds a name, the initial value and horizon, and optionally an
//! exact solution `x(t, W(t))` ([`catalogue::TestProblem`]). Here geometric Brownian motion,
//! and its measured strong orders (`examples/user_sde.rs` adds the weak ones; every example
//! is `cargo run --release --example NAME`):
//!
//! ```
//! use jetsde::catalogue::TestProblem;
//! use jetsde::fnsde::{DiagonalFn, FnSde};
//! use jetsde::scheme::SchemeName;
//! use jetsde::sde::Sde;
//! use jetsde::study::{Progress, StrongConfig, strong};
//!
//! // dX = ½ X dt + X dW, X(0) = 1, exact X = exp((½ − 1²/2) t + W(t)) = exp(W(t)).
//! type Noise = DiagonalFn<fn(f64, usize, f64) -> f64>;
//! struct Gbm(FnSde<fn(f64, &[f64], &mut [f64]), Noise>);
//! impl Sde for Gbm {
//!     type Diffusion = Noise;
//!     fn dim(&self) -> usize { 1 }
//!     fn drift(&self, t: f64, x: &[f64], out: &mut [f64]) { self.0.drift(t, x, out) }
//!     fn diffusion(&self) -> &Noise { self.0.diffusion() }
//! }
//! impl TestProblem for Gbm {
//!     fn name(&self) -> &'static str { "my-gbm" }
//!     fn x0(&self) -> Vec<f64> { vec![1.0] }
//!     fn t_end(&self) -> f64 { 1.0 }
//!     fn exact(&self, t: f64, w: &[f64], out: &mut [f64]) -> bool {
//!         out[0] = w[0].exp();
//!         true
//!     }
//! }
//!
//! let p = Gbm(FnSde::new(1, |_t, x, out| out[0] = 0.5 * x[0], DiagonalFn::new(1, |_t, _k, x| x)));
//! let cfg = StrongConfig::new(vec![SchemeName::Em, SchemeName::Milstein], vec![16, 32, 64, 128, 256], 400, 1);
//! let study = strong::run(&p, &cfg, &Progress::hidden())?;
//! for f in &study.fits {
//!     println!("{}: strong order {:.2} [{:.2}, {:.2}]", f.scheme, f.order, f.ci_low, f.ci_high);
//! }
//! // EM ½ and Milstein 1: on 400 paths (fixed seed) the fits' 95 % half-widths are ≈ 0.1.
//! assert!((study.fits[0].order - 0.5).abs() < 0.2 && (study.fits[1].order - 1.0).abs() < 0.2);
//! # Ok::<(), jetsde::Error>(())
//! ```
//!
//! # Roles
//! An SDE solve has independent roles, each a trait, and one loop ([`solve::solve`], and
//! [`solve::solve_events`] for models whose events change them):
//!
//! | role | trait | implementations |
//! |---|---|---|
//! | model | [`sde::Sde`] (its [`sde::Diffusion`] type declares the noise structure) | [`catalogue`] problems, [`jet::model::JetModel`] |
//! | scheme | [`scheme::Scheme`] | EM, Milstein, Platen 1.5, SRA1, SRA3, stochastic Heun |
//! | Brownian path | [`brownian::BrownianPath`] | [`brownian::GridPath`], [`brownian::BrownianTree`] |
//! | step controller | [`control::StepController`] | [`control::ConstantStep`], [`control::PiController`] |
//! | events | [`solve::Events`] | [`solve::NoEvents`], [`jet::events::JetEvents`] |
//! | observer | [`observe::Observer`] | [`observe::SaveAt`], [`jet::record::JetRecorder`] |
//!
//! Studies ([`study`]) measure strong and weak convergence with confidence intervals and
//! work–precision; [`plot`] draws them as SVG.
//!
//! # The Brownian path role
//! Schemes never draw random numbers: a [`brownian::BrownianPath`] answers `(ΔW, ΔZ)` over
//! any interval it can represent, the same values however it is asked. A
//! [`brownian::BridgedTree`] answers any time (bridge-sampled between its lattice points):
//!
//! ```
//! use jetsde::brownian::{BridgedTree, BrownianPath, TreeSpec};
//! let spec = TreeSpec::for_step_counts(0.0, 1.0, &[8], 0)?;
//! let mut path = BridgedTree::new(spec, 42, &[0])?;
//! let (mut a, mut b, mut w) = ([0.0], [0.0], [0.0]);
//! path.increment(0.0, 0.3, &mut a, None)?; // off the lattice: bridged
//! path.increment(0.3, 1.0, &mut b, None)?;
//! path.increment(0.0, 1.0, &mut w, None)?;
//! assert!((a[0] + b[0] - w[0]).abs() < 1e-12); // increments add up: one path
//! # Ok::<(), jetsde::Error>(())
//! ```

pub mod brownian;
pub mod catalogue;
pub mod cli;
pub mod control;
pub mod error;
pub mod fnsde;
pub mod jet;
pub mod observe;
pub mod output;
pub mod plot;
pub mod report;
pub mod scheme;
pub mod sde;
pub mod solve;
pub mod stats;
pub mod study;
pub mod vmath;

pub use error::{Error, Result};
