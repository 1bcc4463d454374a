//! The electrospinning jet model (Lauricella, Pisignano & Succi 2016), as JETSPIN computes it
//! (`../shared/spec/model.md`).
//!
//! Status: parameters, conventions and scene files ([`params`], [`scene`]) and the Coulomb
//! kernel ([`coulomb`]) are in place; the drift, the events and the legacy scheme follow.

pub mod compare;
pub mod coulomb;
pub mod diagnose;
pub mod export;
pub mod imex;
pub mod import;
pub mod legacy;
pub mod model;
pub mod observables;
pub mod params;
pub mod run;
pub mod scene;
