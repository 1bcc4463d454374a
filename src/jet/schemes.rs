//! The jet's own schemes as rows of the one registry ([`crate::scheme::OwnRow`]): JETSPIN's
//! `legacy-jetspin` ([`super::legacy`]) and IMEX-θ with its two linear solvers, `imex`
//! (block Cholesky) and `imex-faer` (faer sparse Cholesky) ([`super::imex`]). Each row is its
//! scheme's metadata plus a constructor that builds for [`JetModel`] only; every other name the
//! jet runs is a generic scheme, built through its noise structure, and the jet's refusals
//! (drift-implicit schemes; anything but `legacy-jetspin` under Coulomb multiple time
//! stepping) are [`JetModel`]'s [`Sde::refuses`](crate::sde::Sde::refuses).

use std::any::Any;

use super::imex::{self, ImexSolver, ImexTheta};
use super::legacy::{self, LegacyJetspin};
use super::model::JetModel;
use crate::error::Result;
use crate::scheme::{OwnRow, OwnScheme, Scheme, SchemeName, Theta};

/// The model as the rows' refusal names it.
const MODEL: &str = "the jet model";

/// `legacy-jetspin`.
pub static LEGACY_ROW: OwnRow = OwnRow { meta: &legacy::META, model: MODEL, build: build_legacy };
/// `imex[:θ]`.
pub static IMEX_ROW: OwnRow = OwnRow { meta: &imex::META, model: MODEL, build: build_imex };
/// `imex-faer[:θ]`.
pub static IMEX_FAER_ROW: OwnRow = OwnRow { meta: &imex::META_FAER, model: MODEL, build: build_imex_faer };

/// The jet's rows, as [`SchemeName::parse_with`] and the listing take them.
pub static ROWS: [&OwnRow; 3] = [&LEGACY_ROW, &IMEX_ROW, &IMEX_FAER_ROW];

/// `legacy-jetspin` as a name.
pub const LEGACY: SchemeName = SchemeName::Own(OwnScheme { row: &LEGACY_ROW, theta: None });

/// IMEX-θ with `solver` as a name (θ ∈ [½, 1]: [`parse`] checks it; a θ outside is refused
/// when the scheme is built).
pub fn imex(theta: Theta, solver: ImexSolver) -> SchemeName {
    let row = match solver {
        ImexSolver::BlockThomas => &IMEX_ROW,
        ImexSolver::Faer => &IMEX_FAER_ROW,
    };
    SchemeName::Own(OwnScheme { row, theta: Some(theta) })
}

/// Parse a scheme name the jet runs: any generic one, or one of [`ROWS`].
pub fn parse(s: &str) -> Result<SchemeName> {
    SchemeName::parse_with(s, &ROWS)
}

/// Box a jet scheme for the registry, which unboxes it as `Box<dyn Scheme<JetModel>>`.
fn boxed(s: Box<dyn Scheme<JetModel>>) -> Box<dyn Any> {
    Box::new(s)
}

fn build_legacy(model: &dyn Any, _theta: Option<f64>) -> Option<Result<Box<dyn Any>>> {
    let model = model.downcast_ref::<JetModel>()?;
    Some(Ok(boxed(Box::new(LegacyJetspin::new(model)))))
}

fn build_imex_with(model: &dyn Any, theta: Option<f64>, solver: ImexSolver) -> Option<Result<Box<dyn Any>>> {
    let model = model.downcast_ref::<JetModel>()?;
    let theta = theta.unwrap_or(imex::THETA.default);
    Some(ImexTheta::new(model, theta, solver).map(|s| boxed(Box::new(s))))
}

fn build_imex(model: &dyn Any, theta: Option<f64>) -> Option<Result<Box<dyn Any>>> {
    build_imex_with(model, theta, ImexSolver::BlockThomas)
}

fn build_imex_faer(model: &dyn Any, theta: Option<f64>) -> Option<Result<Box<dyn Any>>> {
    build_imex_with(model, theta, ImexSolver::Faer)
}
