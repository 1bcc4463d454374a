//! The scheme role: one step from `t` to `t + h` given the model, the Brownian increments
//! and the scheme's own cache.
//!
//! Schemes never draw random numbers; everything random arrives as `(ΔW, ΔZ)` from a
//! [`crate::brownian::BrownianPath`]. Each scheme lives in one file with its documentation
//! (update formula, orders per noise kind, cost, requirements, stability, reference) and its
//! metadata as data ([`SchemeMeta`]), which tests, listings and the expected-order tables
//! read. Adding a scheme = that file + a module line + a [`SchemeName`] variant + a
//! registry line in the `build_*` functions below.

pub mod em;
pub mod heun;
pub mod milstein;
pub mod platen15;
pub mod sra;
pub mod sra1;
pub mod sra3;

use crate::error::{Error, Result};
use crate::sde::{AdditiveNoise, DiagonalNoise, MilsteinCorrection, NoiseKind, Sde};

/// Registered scheme names (kebab-case on the command line).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SchemeName {
    /// Euler–Maruyama.
    Em,
    /// Milstein.
    Milstein,
    /// Explicit Platen strong order 1.5.
    Platen15,
    /// Rößler SRA1.
    Sra1,
    /// Rößler SRA3.
    Sra3,
    /// Stochastic Heun, weak order 2 (additive noise).
    HeunWeak2,
}

impl SchemeName {
    /// Every registered scheme.
    pub const ALL: [SchemeName; 6] = [
        SchemeName::Em,
        SchemeName::Milstein,
        SchemeName::Platen15,
        SchemeName::Sra1,
        SchemeName::Sra3,
        SchemeName::HeunWeak2,
    ];

    /// Command-line name.
    pub fn as_str(self) -> &'static str {
        self.meta().name
    }

    /// Parse a command-line name; the error lists the valid names.
    pub fn parse(s: &str) -> Result<Self> {
        Self::ALL
            .iter()
            .copied()
            .find(|n| n.as_str() == s.trim())
            .ok_or_else(|| Error::Unknown {
                what: "scheme",
                name: s.to_string(),
                valid: Self::ALL.iter().map(|n| n.as_str()).collect::<Vec<_>>().join(", "),
            })
    }

    /// Metadata of this scheme.
    pub fn meta(self) -> &'static SchemeMeta {
        match self {
            SchemeName::Em => &em::META,
            SchemeName::Milstein => &milstein::META,
            SchemeName::Platen15 => &platen15::META,
            SchemeName::Sra1 => &sra1::META,
            SchemeName::Sra3 => &sra3::META,
            SchemeName::HeunWeak2 => &heun::META,
        }
    }
}

impl std::fmt::Display for SchemeName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// What a scheme is, as data.
///
/// Orders are `None` where the scheme does not apply to that noise kind. "Linear additive"
/// is the order seen on *linear* drift with additive noise, where the leading error terms of
/// the order-1.5 schemes (`L¹L¹a I_(1,1,0)`, which needs `a'' ≠ 0`) vanish and the remaining
/// local error `λ²σ ∫(h−s)²dW/2` (mean zero, standard deviation `O(h^{5/2})`) gives global
/// strong order 2. "ODE" is the deterministic order (no Wiener components).
#[derive(Debug, Clone, serde::Serialize)]
pub struct SchemeMeta {
    /// Command-line name.
    pub name: &'static str,
    /// Human-readable title.
    pub title: &'static str,
    /// Strong order, additive noise (nonlinear drift).
    pub strong_additive: Option<f64>,
    /// Strong order, additive noise and linear drift.
    pub strong_additive_linear: Option<f64>,
    /// Strong order, diagonal noise.
    pub strong_diagonal: Option<f64>,
    /// Strong order, general noise.
    pub strong_general: Option<f64>,
    /// Weak order, additive noise.
    pub weak_additive: Option<f64>,
    /// Weak order, diagonal noise.
    pub weak_diagonal: Option<f64>,
    /// Weak order, general noise.
    pub weak_general: Option<f64>,
    /// Order on ODEs (no noise).
    pub ode_order: f64,
    /// Drift evaluations per step, as a formula in `m` (Wiener components) and `G` (groups).
    pub drift_evals: &'static str,
    /// Whether the step uses `ΔZ`.
    pub needs_dz: bool,
    /// Whether the step provides an embedded error estimate.
    pub embedded_estimate: bool,
    /// Supported noise kinds.
    pub noise: &'static [NoiseKind],
    /// Literature reference.
    pub reference: &'static str,
}

impl SchemeMeta {
    /// Expected strong order on a problem with this structure.
    pub fn expected_strong(&self, s: &crate::catalogue::Structure) -> Option<f64> {
        match s.noise {
            NoiseKind::None => Some(self.ode_order),
            NoiseKind::Additive if s.linear => self.strong_additive_linear,
            NoiseKind::Additive => self.strong_additive,
            NoiseKind::Diagonal => self.strong_diagonal,
            NoiseKind::General => self.strong_general,
        }
    }

    /// Expected weak order on a problem with this structure.
    pub fn expected_weak(&self, s: &crate::catalogue::Structure) -> Option<f64> {
        match s.noise {
            NoiseKind::None => Some(self.ode_order),
            NoiseKind::Additive => self.weak_additive,
            NoiseKind::Diagonal => self.weak_diagonal,
            NoiseKind::General => self.weak_general,
        }
    }
}

/// The scheme role.
pub trait Scheme<M: Sde>: Send {
    /// Metadata.
    fn meta(&self) -> &'static SchemeMeta;

    /// Drift evaluations one step of this scheme costs on this model.
    fn drift_evals_per_step(&self) -> usize;

    /// Advance `x` in place from `t` to `t + h`, given the increments `dw` (length `m`) and
    /// `dz` (length `m`, or empty when [`SchemeMeta::needs_dz`] is false).
    fn step(&mut self, model: &M, t: f64, h: f64, x: &mut [f64], dw: &[f64], dz: &[f64]);

    /// The embedded local error estimate of the last step, if the scheme has one.
    fn error_estimate(&self) -> Option<&[f64]> {
        None
    }
}

/// The error for a scheme that does not apply to a model's noise structure.
pub fn incompatible(name: SchemeName, reason: &str) -> Error {
    Error::Incompatible {
        scheme: name.to_string(),
        problem: String::new(),
        reason: reason.to_string(),
    }
}

/// Schemes for additive noise (and ODEs): all of them.
pub fn build_additive<M>(model: &M, name: SchemeName) -> Result<Box<dyn Scheme<M>>>
where
    M: Sde,
    M::Diffusion: AdditiveNoise + MilsteinCorrection,
{
    Ok(match name {
        SchemeName::Em => Box::new(em::Em::new(model)),
        SchemeName::Milstein => Box::new(milstein::Milstein::new(model)),
        SchemeName::Platen15 => Box::new(platen15::PlatenAdditive::new(model)),
        SchemeName::Sra1 => Box::new(sra::Sra::new(model, &sra1::TABLEAU)),
        SchemeName::Sra3 => Box::new(sra::Sra::new(model, &sra3::TABLEAU)),
        SchemeName::HeunWeak2 => Box::new(heun::StochasticHeun::new(model)),
    })
}

/// Schemes for diagonal noise.
pub fn build_diagonal<M>(model: &M, name: SchemeName) -> Result<Box<dyn Scheme<M>>>
where
    M: Sde,
    M::Diffusion: DiagonalNoise + MilsteinCorrection,
{
    match name {
        SchemeName::Em => Ok(Box::new(em::Em::new(model))),
        SchemeName::Milstein => Ok(Box::new(milstein::Milstein::new(model))),
        SchemeName::Platen15 => Ok(Box::new(platen15::PlatenDiagonal::new(model))),
        SchemeName::Sra1 | SchemeName::Sra3 | SchemeName::HeunWeak2 => Err(incompatible(
            name,
            "it needs additive (constant) noise, and this model's noise is diagonal \
             (state-dependent); use em, milstein or platen15",
        )),
    }
}

/// Schemes for general noise: Euler–Maruyama, and Milstein where the diffusion can give
/// its correction.
pub fn build_general<M>(model: &M, name: SchemeName) -> Result<Box<dyn Scheme<M>>>
where
    M: Sde,
    M::Diffusion: MilsteinCorrection,
{
    match name {
        SchemeName::Em => Ok(Box::new(em::Em::new(model))),
        SchemeName::Milstein => Ok(Box::new(milstein::Milstein::new(model))),
        _ => Err(incompatible(
            name,
            "it needs additive or diagonal noise, and this model's noise is general \
             (state-dependent, non-diagonal); use em or milstein",
        )),
    }
}

/// Build scheme `name` for `model`, naming the problem in an incompatibility error.
pub fn build<M: Sde>(model: &M, name: SchemeName, problem: &str) -> Result<Box<dyn Scheme<M>>> {
    use crate::sde::Diffusion;
    M::Diffusion::build_scheme(model, name).map_err(|e| match e {
        Error::Incompatible { scheme, reason, .. } => Error::Incompatible {
            scheme,
            problem: problem.to_string(),
            reason,
        },
        other => other,
    })
}
