//! The electrospinning jet model (Lauricella, Pisignano & Succi 2016), as JETSPIN computes it
//! (`../shared/spec/model.md`).
//!
//! Parameters and conventions ([`params`]), scene files ([`scene`]), the drift and its
//! terms ([`model`], [`coulomb`]), JETSPIN's scheme ([`legacy`]) and the implicit one
//! ([`imex`]) as the registry's rows ([`schemes`]), runs and ensembles ([`run`]) through the one time loop
//! ([`crate::solve::solve_events`]) with the jet's events ([`events`]) and observers
//! ([`record`]), the `[outputs]` table ([`outputs`]), observables ([`observables`],
//! [`export`]), the stability guard ([`diagnose`]), the scheme comparison
//! ([`compare`]), JETSPIN input import ([`import`]) and the paper's published tables
//! ([`paper`]).

pub mod compare;
pub mod coulomb;
pub mod diagnose;
pub mod dt;
pub mod ensemble;
pub mod events;
pub mod export;
pub mod farfield;
pub mod imex;
pub mod import;
pub mod legacy;
pub mod model;
pub mod mts;
pub mod observables;
pub mod outputs;
pub mod paper;
pub mod params;
pub mod record;
pub mod run;
pub mod scene;
pub mod schemes;
