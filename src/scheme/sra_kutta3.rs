//! SRA-Kutta3: a strong-order-1.5 SRA scheme for additive noise with Kutta's third-order
//! Runge–Kutta method as its deterministic part (the registry's worked example: one file, one
//! row, one test row).
//!
//! # Update
//! `H_2 = X_n + ½h a(X_n) + (3/2) BΔZ/h`, `H_3 = X_n + h[−a(X_n) + 2a(H_2)]`,
//! `X_{n+1} = X_n + h[⅙a(X_n) + ⅔a(H_2) + ⅙a(H_3)] + BΔW`.
//! Tableau: `A_21 = ½`, `A_31 = −1`, `A_32 = 2`, `B_21 = 3/2`, `α = (⅙, ⅔, ⅙)`,
//! `c⁽⁰⁾ = (0, ½, 1)` (the stage engine of [`super::sra`]).
//!
//! # Derivation
//! With constant `B` only the row sums `β_i = Σ_j B_ij` of the noise stages matter. Expanding
//! `h Σ α_i a(H_i)` about `X_n` and matching the strong-1.5 Itô–Taylor scheme for additive
//! noise, `X + ah + BΔW + a'B ΔZ + ½(a'a + ½a''(B,B))h²`, needs `Σα = 1`, `Σαc = ½` (the
//! `a'a h²/2` term), `Σαβ = 1` (the `a'BΔZ` term) and `Σαβ² = 3/2` (the `a''(B,B)` term, in
//! mean: `½·(3/2)·E[ΔZ²]/h = h²/4`; the mean-zero rest is O(h²) per step, so O(h^{3/2})
//! globally). Kutta's weights fix α and c; with `β_1 = 0`, `⅔β_2 + ⅙β_3 = 1` and
//! `⅔β_2² + ⅙β_3² = 3/2` give `β_2 ∈ {3/2, 9/10}`; this is `β = (0, 3/2, 0)`, the noise in the
//! middle stage only (SRA3 puts it in the last).
//!
//! # Orders
//! Strong 1.5, weak 2 for additive noise (the `ΔZ` terms meet the second moments through
//! `E[ΔWΔZ] = h²/2` with coefficient `Σαβ = 1`); strong 2 on linear drift (the local noise error
//! `−(λ²/2)∫(h−s)s dW` has mean zero and standard deviation O(h^{5/2})); order 3 on ODEs.
//! The strong-order table, the weak studies and the conformance tests measure all of them
//! (every scheme of [`super::SchemeName::ALL`]).
//!
//! # Cost
//! Three drift evaluations; embedded Euler–Maruyama estimate `e = h[Σ α_i a(H_i) − a(X_n)]`.
//!
//! # Stability
//! Deterministic part a three-stage third-order RK: `R = 1 + x + x²/2 + x³/6`, as SRA3 (stable
//! on `(−2.51, 0)`). On OU the noise enters as `σ(ΔW + k ΔZ/h)` with `k = x(1 + x/2)` (the
//! middle stage's `3/2` carried through `A_32 = 2`), so
//! `V_h/V = −2x(1 + k + k²/3)/(1 − R²)`: it overestimates the stationary variance where SRA3
//! (`k = x`) underestimates it (1.058 against 0.919 at `x = −½`).
//!
//! # Reference
//! Conditions: A. Rößler, SIAM J. Numer. Anal. 48 (2010) 922–952 (SRA family); Kutta's
//! tableau: Hairer, Nørsett & Wanner, Solving ODEs I, Table II.1.1.

use super::sra::SraTableau;
use super::{SchemeMeta, Stability, StepClass};
use crate::sde::NoiseKind;

/// Metadata.
pub static META: SchemeMeta = SchemeMeta {
    name: "sra-kutta3",
    title: "SRA with Kutta's RK3 drift part",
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
    reference: "derived here from Rößler's SRA conditions (2010) and Kutta's RK3",
    param: None,
    stability: Stability {
        class: |_| StepClass::RungeKutta(3),
        factor: Some(|_, x| super::rk_polynomial(3, x)),
        ms_second_moment: None,
        ou_ratio: Some(|_, x| {
            let r = super::rk_polynomial(3, x);
            let k = x * (1.0 + 0.5 * x);
            -2.0 * x * (1.0 + k + k * k / 3.0) / (1.0 - r * r)
        }),
    },
};

/// The tableau.
pub static TABLEAU: SraTableau = SraTableau {
    meta: &META,
    a: &[&[], &[0.5], &[-1.0, 2.0]],
    b: &[&[], &[1.5], &[0.0, 0.0]],
    alpha: &[1.0 / 6.0, 2.0 / 3.0, 1.0 / 6.0],
    c: &[0.0, 0.5, 1.0],
    // Time-dependent B: SRA1's noise stage times and weights, which meet the four conditions
    // Σβ⁽¹⁾ = 1, Σβ⁽²⁾ = 0, β⁽¹⁾·c⁽¹⁾ = 1, β⁽²⁾·c⁽¹⁾ = −1 (methods.md §1.5).
    c1: &[1.0, 0.0, 0.0],
    beta1: &[1.0, 0.0, 0.0],
    beta2: &[-1.0, 1.0, 0.0],
};
