//! # jetsde
//!
//! A research toolkit for stochastic differential equations built around the 3-D
//! electrospinning jet model of Lauricella, Pisignano & Succi (2016).
//!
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
