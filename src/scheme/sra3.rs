//! Rößler SRA3.
//!
//! # Update
//! `H_2 = X_n + h a(H_1)`, `H_3 = X_n + ¼h[a(H_1) + a(H_2)] + BΔZ/h·(1, ½)·(stage 1, 2)`, i.e.
//! `A_21 = 1`, `A_31 = A_32 = ¼`, `B_31 = 1`, `B_32 = ½`, `α = (⅙, ⅙, ⅔)`,
//! `c⁽⁰⁾ = (0, 1, ½)`; `X_{n+1} = X_n + h Σ α_i a(H_i) + BΔW` (methods.md §1.5).
//!
//! # Orders
//! Strong 1.5, weak 2 for additive noise (strong 2 on linear drift: the noise part is that of
//! SRA1); order 3 on ODEs (its deterministic part is SSP-RK3).
//!
//! # Cost
//! Three drift evaluations; embedded EM estimate `e = h[Σ α_i a(H_i) − a(X_n)]`.
//!
//! # Requirements
//! Additive noise; uses `ΔZ`.
//!
//! # Stability
//! Deterministic part SSP-RK3, stable on `(−2.51, 0)` and on part of the imaginary axis —
//! the recommended explicit 1.5 workhorse for the oscillatory bead chain. OU ratio
//! `24(x²+3x+3)/((x²+3x+6)(x³+3x²+6x+12))`.
//!
//! # Reference
//! A. Rößler, SIAM J. Numer. Anal. 48 (2010) 922–952.

use super::{SchemeMeta, Stability, StepClass};
use super::sra::SraTableau;
use crate::sde::NoiseKind;

/// Metadata.
pub static META: SchemeMeta = SchemeMeta {
    name: "sra3",
    title: "Rößler SRA3",
    strong_additive: Some(1.5),
    strong_additive_linear: Some(2.0),
    strong_diagonal: None,
    strong_general: None,
    weak_additive: Some(2.0),
    weak_diagonal: None,
    weak_general: None,
    ode_order: 3.0,
    drift_evals: "3",
    needs_dz: true,
    embedded_estimate: true,
    noise: &[NoiseKind::None, NoiseKind::Additive],
    reference: "Rößler, SIAM J. Numer. Anal. 48 (2010)",
    param: None,
    stability: Stability {
        class: |_| StepClass::RungeKutta(3),
        factor: Some(|_, x| super::rk_polynomial(3, x)),
        ms_second_moment: None,
        ou_ratio: Some(|_, x| {
            24.0 * (x * x + 3.0 * x + 3.0) / ((x * x + 3.0 * x + 6.0) * (x * x * x + 3.0 * x * x + 6.0 * x + 12.0))
        }),
    },
};

/// The SRA3 tableau.
pub static TABLEAU: SraTableau = SraTableau {
    meta: &META,
    a: &[&[], &[1.0], &[0.25, 0.25]],
    b: &[&[], &[0.0], &[1.0, 0.5]],
    alpha: &[1.0 / 6.0, 1.0 / 6.0, 2.0 / 3.0],
    c: &[0.0, 1.0, 0.5],
    c1: &[1.0, 0.0, 0.0],
    beta1: &[1.0, 0.0, 0.0],
    beta2: &[-1.0, 1.0, 0.0],
};
