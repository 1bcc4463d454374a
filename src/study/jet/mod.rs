//! The jet's studies, on the jet model of [`crate::jet`] and the studies' helpers: time-step
//! selection ([`dt`]), the scheme comparison on the paper scene ([`compare`]), the stability
//! guard and linear step-size diagnosis ([`diagnose`]) and ensembles ([`ensemble`]).

pub mod compare;
pub mod diagnose;
pub mod dt;
pub mod ensemble;
