//! Rößler SRA1.
//!
//! # Update
//! `H_2 = X_n + ¾ h a(X_n) + (3/2) BΔZ/h`,
//! `X_{n+1} = X_n + h[⅓ a(X_n) + ⅔ a(t_n + ¾h, H_2)] + BΔW` (methods.md §1.5).
//! Tableau: `A_21 = ¾`, `B_21 = 3/2`, `α = (⅓, ⅔)`, `c⁽⁰⁾ = (0, ¾)`.
//!
//! # Orders
//! Strong 1.5, weak 2 for additive noise (strong 2 on linear drift); order 2 on ODEs.
//! SciML's tableau file labels it "order 2"; the literature value is strong 1.5.
//!
//! # Cost
//! Two drift evaluations; embedded EM estimate `e = (2h/3)[a(H_2) − a(X_n)]` for free.
//!
//! # Requirements
//! Additive noise; uses `ΔZ`.
//!
//! # Stability
//! Deterministic part RK2, stable on `(−2, 0)`; equals Platen 1.5 on linear problems (same
//! OU ratio `8(x²+3x+3)/(3(x+2)(x²+2x+4))`).
//!
//! # Reference
//! A. Rößler, SIAM J. Numer. Anal. 48 (2010) 922–952.

use super::{SchemeMeta, Stability, StepClass};
use super::sra::SraTableau;
use crate::sde::NoiseKind;

/// Metadata.
pub static META: SchemeMeta = SchemeMeta {
    name: "sra1",
    title: "Rößler SRA1",
    strong_additive: Some(1.5),
    strong_additive_linear: Some(2.0),
    strong_diagonal: None,
    strong_general: None,
    weak_additive: Some(2.0),
    weak_diagonal: None,
    weak_general: None,
    ode_order: 2.0,
    drift_evals: "2",
    needs_dz: true,
    embedded_estimate: true,
    noise: &[NoiseKind::None, NoiseKind::Additive],
    reference: "Rößler, SIAM J. Numer. Anal. 48 (2010)",
    param: None,
    stability: Stability {
        class: |_| StepClass::RungeKutta(2),
        factor: Some(|_, x| super::rk_polynomial(2, x)),
        ms_second_moment: None,
        ou_ratio: Some(super::platen15::ou_ratio),
    },
};

/// The SRA1 tableau.
pub static TABLEAU: SraTableau = SraTableau {
    meta: &META,
    a: &[&[], &[0.75]],
    b: &[&[], &[1.5]],
    alpha: &[1.0 / 3.0, 2.0 / 3.0],
    c: &[0.0, 0.75],
    c1: &[1.0, 0.0],
    beta1: &[1.0, 0.0],
    beta2: &[-1.0, 1.0],
};
