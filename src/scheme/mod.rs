//! The scheme role: one step from `t` to `t + h` given the model, the Brownian increments
//! and the scheme's own cache.
//!
//! Schemes never draw random numbers; everything random arrives as `(ΔW, ΔZ)` from a
//! [`crate::brownian::BrownianPath`]. Each scheme lives in one file with its documentation
//! (update formula, orders per noise kind, cost, requirements, stability, reference) and its
//! metadata as data ([`SchemeMeta`]), which tests, listings and the expected-order tables
//! read. Adding a scheme = that file + a module line + a [`SchemeName`] variant + a
//! registry line in the `build_*` functions below.
//!
//! Drift-implicit schemes ([`implicit`], [`trapezoidal15`]) solve their stage equation by
//! Newton ([`newton`]); a Newton failure is reported through [`Scheme::take_failure`] and
//! stops the solve with [`Error::NewtonFailed`], never a panic. θ-schemes carry θ in their
//! name (`theta-em:1`; see [`Theta`]).

pub mod baoab;
pub mod doubling;
pub mod em;
pub mod heun;
pub mod implicit;
pub mod milstein;
pub mod newton;
pub mod platen15;
pub mod sra;
pub mod sra1;
pub mod sra3;
pub mod trapezoidal15;

use crate::error::{Error, Result};
use crate::sde::{AdditiveNoise, DiagonalNoise, Diffusion, MilsteinCorrection, NoiseKind, NoiseVisitor, Sde};

/// The parameter θ ∈ [0, 1] of the θ-schemes (stored by its bit pattern, so that scheme names
/// stay `Copy + Eq + Hash`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Theta(u64);

impl Theta {
    /// θ = ½ (the default: trapezoidal drift).
    pub const HALF: Theta = Theta(0.5f64.to_bits());
    /// θ = 1 (backward Euler drift).
    pub const ONE: Theta = Theta(1.0f64.to_bits());

    /// θ, or [`Error::Invalid`] outside `[0, 1]`.
    pub fn new(theta: f64) -> Result<Self> {
        if !(0.0..=1.0).contains(&theta) {
            return Err(Error::invalid("θ", theta, "must be a number in [0, 1]"));
        }
        // `+ 0.0` turns −0 into +0, so equal values have equal bits.
        Ok(Theta((theta + 0.0).to_bits()))
    }

    /// The value.
    pub fn value(self) -> f64 {
        f64::from_bits(self.0)
    }
}

/// Registered scheme names (kebab-case on the command line).
///
/// `theta-em` and `theta-milstein` take θ after a colon (`theta-em:1`, `theta-em:0.75`); the
/// bare name means θ = ½. [`Display`](std::fmt::Display) and serialisation give the same
/// spelling (`theta-em` for θ = ½, `theta-em:1` for θ = 1), and [`SchemeName::parse`] reads it
/// back.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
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
    /// Drift-implicit θ-Euler–Maruyama (`theta-em[:θ]`).
    ThetaEm(Theta),
    /// Drift-implicit θ-Milstein (`theta-milstein[:θ]`).
    ThetaMilstein(Theta),
    /// Split-step backward Euler.
    Ssbe,
    /// Implicit trapezoidal strong order 1.5.
    Trapezoidal15,
    /// BAOAB-J Langevin splitting.
    BaoabJ,
}

impl serde::Serialize for SchemeName {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(&self.to_string())
    }
}

impl SchemeName {
    /// The explicit schemes. [`SchemeName::IMPLICIT`] lists the drift-implicit and splitting
    /// ones and [`SchemeName::EVERY`] both (the existing conformance, order and identity
    /// tables iterate this list, whose entries share their assumptions: explicit
    /// Runge–Kutta deterministic parts, fixed cost per step).
    pub const ALL: [SchemeName; 6] = [
        SchemeName::Em,
        SchemeName::Milstein,
        SchemeName::Platen15,
        SchemeName::Sra1,
        SchemeName::Sra3,
        SchemeName::HeunWeak2,
    ];

    /// The drift-implicit and splitting schemes, the θ-schemes at θ = ½ and θ = 1.
    pub const IMPLICIT: [SchemeName; 7] = [
        SchemeName::ThetaEm(Theta::HALF),
        SchemeName::ThetaEm(Theta::ONE),
        SchemeName::ThetaMilstein(Theta::HALF),
        SchemeName::ThetaMilstein(Theta::ONE),
        SchemeName::Ssbe,
        SchemeName::Trapezoidal15,
        SchemeName::BaoabJ,
    ];

    /// [`SchemeName::ALL`] followed by [`SchemeName::IMPLICIT`].
    pub const EVERY: [SchemeName; 13] = [
        SchemeName::Em,
        SchemeName::Milstein,
        SchemeName::Platen15,
        SchemeName::Sra1,
        SchemeName::Sra3,
        SchemeName::HeunWeak2,
        SchemeName::ThetaEm(Theta::HALF),
        SchemeName::ThetaEm(Theta::ONE),
        SchemeName::ThetaMilstein(Theta::HALF),
        SchemeName::ThetaMilstein(Theta::ONE),
        SchemeName::Ssbe,
        SchemeName::Trapezoidal15,
        SchemeName::BaoabJ,
    ];

    /// Family name on the command line, without θ (`theta-em` for every θ; the full
    /// spelling is [`Display`](std::fmt::Display)).
    pub fn as_str(self) -> &'static str {
        self.meta().name
    }

    /// θ of a θ-scheme.
    pub fn theta(self) -> Option<f64> {
        match self {
            SchemeName::ThetaEm(t) | SchemeName::ThetaMilstein(t) => Some(t.value()),
            _ => None,
        }
    }

    /// Parse a command-line name (`theta-em:1` sets θ); the error lists the valid names.
    pub fn parse(s: &str) -> Result<Self> {
        let s = s.trim();
        let (base, param) = match s.split_once(':') {
            Some((b, p)) => (b.trim(), Some(p.trim())),
            None => (s, None),
        };
        let mut names: Vec<&str> = Self::EVERY.iter().map(|n| n.as_str()).collect();
        names.dedup();
        let name = Self::EVERY.iter().copied().find(|n| n.as_str() == base).ok_or_else(|| Error::Unknown {
            what: "scheme",
            name: s.to_string(),
            valid: format!("{} (theta-em and theta-milstein take an optional :θ in [0, 1], default 0.5)", names.join(", ")),
        })?;
        let theta = |p: &str| {
            let v: f64 = p
                .parse()
                .map_err(|_| Error::invalid(format!("θ of scheme `{base}`"), p, "must be a number in [0, 1], e.g. theta-em:1"))?;
            Theta::new(v)
        };
        match (name, param) {
            (_, None) => Ok(name),
            (SchemeName::ThetaEm(_), Some(p)) => Ok(SchemeName::ThetaEm(theta(p)?)),
            (SchemeName::ThetaMilstein(_), Some(p)) => Ok(SchemeName::ThetaMilstein(theta(p)?)),
            (_, Some(_)) => Err(Error::invalid(
                "scheme",
                s,
                "only theta-em and theta-milstein take a parameter (`:θ`)",
            )),
        }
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
            SchemeName::ThetaEm(t) if t == Theta::HALF => &implicit::META_THETA_EM_HALF,
            SchemeName::ThetaEm(_) => &implicit::META_THETA_EM,
            SchemeName::ThetaMilstein(t) if t == Theta::HALF => &implicit::META_THETA_MILSTEIN_HALF,
            SchemeName::ThetaMilstein(_) => &implicit::META_THETA_MILSTEIN,
            SchemeName::Ssbe => &implicit::META_SSBE,
            SchemeName::Trapezoidal15 => &trapezoidal15::META,
            SchemeName::BaoabJ => &baoab::META,
        }
    }
}

impl std::fmt::Display for SchemeName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            SchemeName::ThetaEm(t) | SchemeName::ThetaMilstein(t) if t != Theta::HALF => {
                write!(f, "{}:{}", self.as_str(), t.value())
            }
            _ => f.write_str(self.as_str()),
        }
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
    pub fn expected_strong(&self, s: &crate::sde::Structure) -> Option<f64> {
        match s.noise {
            NoiseKind::None => Some(self.ode_order),
            NoiseKind::Additive if s.linear => self.strong_additive_linear,
            NoiseKind::Additive => self.strong_additive,
            NoiseKind::Diagonal => self.strong_diagonal,
            NoiseKind::General => self.strong_general,
        }
    }

    /// Expected weak order on a problem with this structure.
    pub fn expected_weak(&self, s: &crate::sde::Structure) -> Option<f64> {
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

    /// The embedded local error estimate of the last step, if the scheme has one: the
    /// difference `X_{n+1} − X̂_{n+1}` between the scheme's result and a lower-order companion
    /// computed from the same stages and increments (methods.md §2.1, E1), or the
    /// step-doubling difference of [`doubling::StepDoubling`] (E3).
    fn error_estimate(&self) -> Option<&[f64]> {
        None
    }

    /// Whether each step needs the increments of its two halves `[t, t + h/2]` and
    /// `[t + h/2, t + h]` as well as of the whole step (step doubling). The solve loop then
    /// queries the path for both halves — so the midpoint is a point of the *same* path —
    /// composes the whole-step increments from them by Chen's relation, and hands the halves
    /// over with [`Scheme::set_halves`] before calling [`Scheme::step`]. `false` by default.
    fn needs_halves(&self) -> bool {
        false
    }

    /// The half-step increments of the next step (called only if [`Scheme::needs_halves`]).
    fn set_halves(&mut self, _halves: &Halves<'_>) {}

    /// The error of the last step if it failed, taken (a second call gives `None`). Implicit
    /// schemes report a Newton failure here ([`Error::NewtonFailed`]) and leave the state at
    /// the start of the step; the solve loop checks after every step. Explicit schemes never
    /// fail (the default).
    fn take_failure(&mut self) -> Option<Error> {
        None
    }
}

/// The increments of the two halves of a step, for [`Scheme::set_halves`].
#[derive(Debug, Clone, Copy)]
pub struct Halves<'a> {
    /// Length of the first half.
    pub h1: f64,
    /// `ΔW` over the first half.
    pub dw1: &'a [f64],
    /// `ΔZ` over the first half (empty when the scheme does not use `ΔZ`).
    pub dz1: &'a [f64],
    /// Length of the second half.
    pub h2: f64,
    /// `ΔW` over the second half.
    pub dw2: &'a [f64],
    /// `ΔZ` over the second half (empty when the scheme does not use `ΔZ`).
    pub dz2: &'a [f64],
}

/// Build scheme `name` for `model` wrapped in step doubling ([`doubling::StepDoubling`]),
/// which gives any scheme a local error estimate.
pub fn build_doubled<M: Sde + 'static>(model: &M, name: SchemeName, problem: &str) -> Result<Box<dyn Scheme<M>>> {
    Ok(Box::new(doubling::StepDoubling::new(model, build(model, name, problem)?)))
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
        SchemeName::ThetaEm(t) => Box::new(implicit::ThetaEm(implicit::ThetaStep::em(model, t.value()))),
        SchemeName::ThetaMilstein(t) => Box::new(implicit::ThetaMilstein(implicit::ThetaStep::milstein(model, t.value()))),
        SchemeName::Ssbe => Box::new(implicit::Ssbe::new(model)),
        SchemeName::Trapezoidal15 => Box::new(trapezoidal15::TrapezoidalAdditive::new(model)),
        SchemeName::BaoabJ => Box::new(baoab::BaoabJ::new(model)?),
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
        SchemeName::ThetaEm(t) => Ok(Box::new(implicit::ThetaEm(implicit::ThetaStep::em(model, t.value())))),
        SchemeName::ThetaMilstein(t) => Ok(Box::new(implicit::ThetaMilstein(implicit::ThetaStep::milstein(model, t.value())))),
        SchemeName::Ssbe => Ok(Box::new(implicit::Ssbe::new(model))),
        SchemeName::Trapezoidal15 => Ok(Box::new(trapezoidal15::TrapezoidalDiagonal::new(model))),
        SchemeName::Sra1 | SchemeName::Sra3 | SchemeName::HeunWeak2 | SchemeName::BaoabJ => Err(incompatible(
            name,
            "it needs additive (constant) noise, and this model's noise is diagonal \
             (state-dependent); use em, milstein, platen15, theta-em, theta-milstein, ssbe or \
             trapezoidal15",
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
        SchemeName::ThetaEm(t) => Ok(Box::new(implicit::ThetaEm(implicit::ThetaStep::em(model, t.value())))),
        SchemeName::Ssbe => Ok(Box::new(implicit::Ssbe::new(model))),
        // As for Milstein (checked by the diffusion type): the correction of general noise
        // needs Lévy areas unless there is one Wiener component.
        SchemeName::ThetaMilstein(_) if model.diffusion().noise_dim() != 1 => Err(incompatible(
            name,
            "θ-Milstein on general noise with several Wiener components needs Lévy areas; \
             only scalar noise (m = 1) is supported",
        )),
        SchemeName::ThetaMilstein(t) => Ok(Box::new(implicit::ThetaMilstein(implicit::ThetaStep::milstein(model, t.value())))),
        _ => Err(incompatible(
            name,
            "it needs additive or diagonal noise, and this model's noise is general \
             (state-dependent, non-diagonal); use em, milstein, theta-em, theta-milstein or ssbe",
        )),
    }
}

/// The registry as a [`NoiseVisitor`]: the diffusion type picks the `build_*` list of its
/// structure.
struct Builder(SchemeName);

impl<M: Sde> NoiseVisitor<M> for Builder {
    type Output = Result<Box<dyn Scheme<M>>>;
    fn additive(self, model: &M) -> Self::Output
    where
        M::Diffusion: AdditiveNoise + MilsteinCorrection,
    {
        build_additive(model, self.0)
    }
    fn diagonal(self, model: &M) -> Self::Output
    where
        M::Diffusion: DiagonalNoise + MilsteinCorrection,
    {
        build_diagonal(model, self.0)
    }
    fn general(self, model: &M, scalar_only_milstein: bool) -> Self::Output
    where
        M::Diffusion: MilsteinCorrection,
    {
        if scalar_only_milstein && self.0 == SchemeName::Milstein && model.diffusion().noise_dim() != 1 {
            return Err(incompatible(
                self.0,
                "Milstein on general noise with several Wiener components needs Lévy areas; \
                 only scalar noise (m = 1) is supported",
            ));
        }
        build_general(model, self.0)
    }
}

/// Build scheme `name` for `model`, naming the problem in an incompatibility error.
pub fn build<M: Sde>(model: &M, name: SchemeName, problem: &str) -> Result<Box<dyn Scheme<M>>> {
    M::Diffusion::accept(model, Builder(name)).map_err(|e| match e {
        Error::Incompatible { scheme, reason, .. } => Error::Incompatible {
            scheme,
            problem: problem.to_string(),
            reason,
        },
        other => other,
    })
}
