//! The electrospinning jet model (Lauricella, Pisignano & Succi 2016), as JETSPIN computes it
//! (`../shared/spec/model.md`).
//!
//! Parameters and conventions ([`params`]), scene files ([`scene`]), the drift and its
//! terms ([`model`], [`coulomb`]), JETSPIN's scheme ([`legacy`]) and the implicit one
//! ([`imex`]) as the registry's rows ([`schemes`]), runs ([`run`]) through the one time loop
//! ([`crate::solve::solve_events`]) with the jet's events ([`events`]) and observers
//! ([`record`]), the `[outputs]` table ([`outputs`]), observables ([`observables`],
//! [`export`]), JETSPIN input import ([`import`]) and the paper's published tables
//! ([`paper`]). The jet's studies — ensembles, time-step selection, the scheme comparison and
//! the stability guard — are in [`crate::study::jet`].

pub mod coulomb;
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
