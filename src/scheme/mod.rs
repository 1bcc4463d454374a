//! The scheme role: one step from `t` to `t + h` given the model, the Brownian increments
//! and the scheme's own cache.
//!
//! Schemes never draw random numbers; everything random arrives as `(ΔW, ΔZ)` from a
//! [`crate::brownian::BrownianPath`]. Each scheme lives in one file with its documentation
//! (update formula, orders per noise kind, cost, requirements, stability, reference) and its
//! metadata as data ([`SchemeMeta`]: orders, cost, its parameter, and its [`Stability`] —
//! the step class and the closed forms the stability study checks), which tests, listings,
//! the stability study, the jet's step-size diagnosis and the expected-order tables read.
//!
//! # The registry
//! One list of names, [`SchemeName`]: the generic schemes (a variant each, built for any model
//! whose noise structure they support, through the diffusion type's [`NoiseVisitor`]) and the
//! schemes a model brings with it ([`SchemeName::Own`], a row [`OwnRow`] defined beside the
//! model: JETSPIN's `legacy-jetspin` and the jet's IMEX-θ). [`build`] is the one constructor;
//! it refuses an incompatible pair with [`Error::Incompatible`] and a sentence — the noise
//! structure, a missing capability (BAOAB-J's kinetic split), another model's own scheme, or
//! the model's own refusal ([`Sde::refuses`]) — and never substitutes another algorithm.
//! Adding a generic scheme = its file (update, [`SchemeMeta`] with its stability closed
//! forms) + a module line + a variant with its [`SchemeName::meta`] arm and constructor arm
//! + its place in [`SchemeName::EVERY`].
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
pub mod sra_kutta3;
pub mod trapezoidal15;

use crate::error::{Error, Result};
use std::any::Any;

use crate::sde::{AdditiveNoise, DiagonalNoise, Diffusion, MilsteinCorrection, NoiseKind, NoiseVisitor, SchemeFacts, Sde};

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
/// back. A model's own schemes are [`SchemeName::Own`] (read by [`SchemeName::parse_with`]
/// given the model's rows).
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
    /// SRA with Kutta's RK3 drift part.
    SraKutta3,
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
    /// A scheme a model brings with it ([`OwnRow`]), with its parameter.
    Own(OwnScheme),
}

/// A model's own scheme as a name: its row and its parameter (θ), if it takes one.
#[derive(Debug, Clone, Copy)]
pub struct OwnScheme {
    /// The row.
    pub row: &'static OwnRow,
    /// The parameter, `None` for a row without one.
    pub theta: Option<Theta>,
}

impl PartialEq for OwnScheme {
    fn eq(&self, o: &Self) -> bool {
        self.row.meta.name == o.row.meta.name && self.theta == o.theta
    }
}
impl Eq for OwnScheme {}
impl std::hash::Hash for OwnScheme {
    fn hash<H: std::hash::Hasher>(&self, h: &mut H) {
        self.row.meta.name.hash(h);
        self.theta.hash(h);
    }
}

/// A registry row for a scheme that belongs to one model type (JETSPIN's scheme and the
/// jet's IMEX-θ, defined beside the jet model): its metadata and a constructor that accepts
/// only that model type. The model arrives type-erased (`&dyn Any`), so the generic registry
/// needs no knowledge of the model: `build` answers `None` for any other type (the registry
/// then refuses with [`Error::Incompatible`]) and otherwise a boxed `Box<dyn Scheme<M>>`.
#[derive(Debug)]
pub struct OwnRow {
    /// Metadata (its [`SchemeMeta::param`] is the parameter the name takes).
    pub meta: &'static SchemeMeta,
    /// The model it belongs to, as the refusal names it ("the jet model").
    pub model: &'static str,
    /// The constructor: `None` when `model` is not this row's model type.
    pub build: fn(model: &dyn Any, theta: Option<f64>) -> Option<Result<Box<dyn Any>>>,
}

/// The parameter a scheme takes after a colon (`theta-em:1`, `imex:0.5`).
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct ParamSpec {
    /// Its symbol (`θ`).
    pub symbol: &'static str,
    /// The value of the bare name.
    pub default: f64,
    /// Smallest valid value.
    pub min: f64,
    /// Largest valid value.
    pub max: f64,
    /// Why the range is what it is, for the error message (may be empty).
    pub why: &'static str,
}

/// How a scheme's deterministic step acts on a linear system `x' = Ax`: the class the jet's
/// step-size diagnosis maps its linearised bead modes through (`study::jet::diagnose`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub enum StepClass {
    /// Explicit Runge–Kutta with stability polynomial `Σ_{j≤p} z^j/j!` (every explicit
    /// p-stage method of order p ≤ 4 has it).
    RungeKutta(u32),
    /// JETSPIN's legacy step (methods.md §1.4.5).
    Legacy,
    /// IMEX-θ with the viscoelastic block implicit (methods.md §1.8).
    Imex(f64),
    /// BAOAB-J (methods.md §1.11).
    Baoab,
    /// Drift-implicit with weight θ (θ-schemes; SSBE θ = 1, implicit trapezoidal 1.5 θ = ½):
    /// `(I − θhA) y = (I + (1−θ)hA) x`.
    DriftImplicit(f64),
}

/// A scheme's stability facts, next to its update formula (methods.md §1.12): the closed forms
/// the stability study sets its measurements against. `θ` is passed to every function (the
/// value of the name's parameter, NaN for a scheme without one); `x = λh`, `y = μ√h`.
#[derive(Debug, Clone, Copy)]
pub struct Stability {
    /// The step class, given θ.
    pub class: fn(theta: f64) -> StepClass,
    /// The deterministic amplification `R(x)` on `x' = λx`; `None` where the scheme does not
    /// run on a scalar equation (the jet's own schemes need the jet's state layout).
    pub factor: Option<fn(theta: f64, x: f64) -> f64>,
    /// `E R²` of one step on `dX = λX dt + μX dW`, for schemes that take multiplicative
    /// (diagonal) noise; schemes for additive noise have `R(x)²` at `y = 0` only.
    pub ms_second_moment: Option<fn(theta: f64, x: f64, y: f64) -> f64>,
    /// The stationary-variance ratio `V_h/V` on OU `dX = λX dt + σ dW` where `|R(x)| < 1`.
    pub ou_ratio: Option<fn(theta: f64, x: f64) -> f64>,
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
    pub const ALL: [SchemeName; 7] = [
        SchemeName::Em,
        SchemeName::Milstein,
        SchemeName::Platen15,
        SchemeName::Sra1,
        SchemeName::Sra3,
        SchemeName::HeunWeak2,
        SchemeName::SraKutta3,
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

    /// [`SchemeName::ALL`] followed by [`SchemeName::IMPLICIT`]: every generic scheme.
    pub const EVERY: [SchemeName; 14] = [
        SchemeName::Em,
        SchemeName::Milstein,
        SchemeName::Platen15,
        SchemeName::Sra1,
        SchemeName::Sra3,
        SchemeName::HeunWeak2,
        SchemeName::SraKutta3,
        SchemeName::ThetaEm(Theta::HALF),
        SchemeName::ThetaEm(Theta::ONE),
        SchemeName::ThetaMilstein(Theta::HALF),
        SchemeName::ThetaMilstein(Theta::ONE),
        SchemeName::Ssbe,
        SchemeName::Trapezoidal15,
        SchemeName::BaoabJ,
    ];

    /// The command-line names of the generic schemes whose metadata satisfies `keep`, each once
    /// (the θ-schemes stand in [`SchemeName::EVERY`] twice), in registry order: what the
    /// refusals and the unknown-name error list.
    pub fn names_where(keep: impl Fn(&SchemeMeta) -> bool) -> Vec<&'static str> {
        let mut v: Vec<&'static str> = Self::EVERY.iter().map(|n| n.meta()).filter(|m| keep(m)).map(|m| m.name).collect();
        v.dedup();
        v
    }

    /// Family name on the command line, without θ (`theta-em` for every θ; the full
    /// spelling is [`Display`](std::fmt::Display)).
    pub fn as_str(self) -> &'static str {
        self.meta().name
    }

    /// θ of a θ-scheme (generic or a model's own).
    pub fn theta(self) -> Option<f64> {
        match self {
            SchemeName::ThetaEm(t) | SchemeName::ThetaMilstein(t) => Some(t.value()),
            SchemeName::Own(o) => o.theta.map(Theta::value),
            _ => None,
        }
    }

    /// The step class ([`Stability::class`] at this name's θ).
    pub fn step_class(self) -> StepClass {
        (self.meta().stability.class)(self.theta().unwrap_or(f64::NAN))
    }

    /// Parse a generic scheme name (`theta-em:1` sets θ; `heun` is JETSPIN's name for
    /// `heun-weak2`, identical without noise); the error lists the valid names.
    pub fn parse(s: &str) -> Result<Self> {
        Self::parse_with(s, &[])
    }

    /// Parse a name among the generic schemes and a model's own rows `own`.
    pub fn parse_with(s: &str, own: &[&'static OwnRow]) -> Result<Self> {
        let s = s.trim();
        let (base, param) = match s.split_once(':') {
            Some((b, p)) => (b.trim(), Some(p.trim())),
            None => (s, None),
        };
        let base = if base == "heun" { "heun-weak2" } else { base };
        let unknown = || {
            let mut names = Self::names_where(|_| true);
            names.push("heun");
            let mut valid = names.join(", ");
            for r in own {
                valid.push_str(", ");
                valid.push_str(r.meta.name);
                if r.meta.param.is_some() {
                    valid.push_str("[:θ]");
                }
            }
            let params: Vec<String> = Self::EVERY
                .iter()
                .map(|n| n.meta())
                .chain(own.iter().map(|r| r.meta))
                .filter_map(|m| m.param.map(|p| (m.name, p)))
                .map(|(n, p)| format!("{n} takes an optional :{} in [{}, {}], default {}", p.symbol, p.min, p.max, p.default))
                .fold(Vec::new(), |mut v, x| {
                    if !v.contains(&x) {
                        v.push(x)
                    }
                    v
                });
            Error::Unknown { what: "scheme", name: s.to_string(), valid: format!("{valid} ({})", params.join("; ")) }
        };
        let generic = Self::EVERY.iter().copied().find(|n| n.as_str() == base);
        let row = own.iter().copied().find(|r| r.meta.name == base);
        let meta = match (generic, row) {
            (Some(n), _) => n.meta(),
            (None, Some(r)) => r.meta,
            (None, None) => return Err(unknown()),
        };
        let theta = match (meta.param, param) {
            (None, None) => None,
            (None, Some(_)) => {
                let mut with = Self::names_where(|m| m.param.is_some());
                with.extend(own.iter().filter(|r| r.meta.param.is_some()).map(|r| r.meta.name));
                return Err(Error::invalid("scheme", s, format!("only schemes with a parameter ({}) take `:θ`", with.join(", "))));
            }
            (Some(spec), None) => Some(Theta::new(spec.default)?),
            (Some(spec), Some(p)) => {
                let bad = || {
                    let why = if spec.why.is_empty() { String::new() } else { format!(": {}", spec.why) };
                    Error::invalid(
                        format!("{} of scheme `{base}`", spec.symbol),
                        p,
                        format!("must be a number in [{}, {}]{why}, e.g. {base}:{}", spec.min, spec.max, spec.max),
                    )
                };
                let v: f64 = p.parse().map_err(|_| bad())?;
                if !(spec.min..=spec.max).contains(&v) {
                    return Err(bad());
                }
                Some(Theta::new(v)?)
            }
        };
        Ok(match (generic, row) {
            (Some(SchemeName::ThetaEm(_)), _) => SchemeName::ThetaEm(theta.unwrap_or(Theta::HALF)),
            (Some(SchemeName::ThetaMilstein(_)), _) => SchemeName::ThetaMilstein(theta.unwrap_or(Theta::HALF)),
            (Some(n), _) => n,
            (None, Some(row)) => SchemeName::Own(OwnScheme { row, theta }),
            (None, None) => unreachable!("matched above"),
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
            SchemeName::SraKutta3 => &sra_kutta3::META,
            SchemeName::HeunWeak2 => &heun::META,
            SchemeName::ThetaEm(t) if t == Theta::HALF => &implicit::META_THETA_EM_HALF,
            SchemeName::ThetaEm(_) => &implicit::META_THETA_EM,
            SchemeName::ThetaMilstein(t) if t == Theta::HALF => &implicit::META_THETA_MILSTEIN_HALF,
            SchemeName::ThetaMilstein(_) => &implicit::META_THETA_MILSTEIN,
            SchemeName::Ssbe => &implicit::META_SSBE,
            SchemeName::Trapezoidal15 => &trapezoidal15::META,
            SchemeName::BaoabJ => &baoab::META,
            SchemeName::Own(o) => o.row.meta,
        }
    }
}

/// The full spelling, which [`SchemeName::parse_with`] reads back: the name, plus `:θ` where θ
/// is not the parameter's default.
impl std::fmt::Display for SchemeName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let default = self.meta().param.map(|p| p.default);
        match (self.theta(), default) {
            (Some(t), Some(d)) if t != d => write!(f, "{}:{}", self.as_str(), t),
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
    /// The parameter the name takes after a colon, if any.
    pub param: Option<ParamSpec>,
    /// Step class and stability closed forms.
    #[serde(skip)]
    pub stability: Stability,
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

/// The stability polynomial `Σ_{j≤p} x^j/j!` of an explicit p-stage Runge–Kutta method of
/// order p (1 ≤ p ≤ 4), each power written out (the stability study's CSVs are pinned to
/// these roundings).
pub fn rk_polynomial(p: u32, x: f64) -> f64 {
    match p {
        0 => 1.0,
        1 => 1.0 + x,
        2 => 1.0 + x + 0.5 * x * x,
        3 => 1.0 + x + 0.5 * x * x + x * x * x / 6.0,
        _ => 1.0 + x + 0.5 * x * x + x * x * x / 6.0 + x * x * x * x / 24.0,
    }
}

/// The scheme role.
///
/// Built by name for a model ([`build`]), then stepped with increments the caller supplies
/// (normally the solve loop, from a Brownian path):
///
/// ```
/// use jetsde::fnsde::{DiagonalFn, FnSde};
/// use jetsde::scheme::{self, SchemeName};
/// let gbm = FnSde::new(1, |_t, x: &[f64], out: &mut [f64]| out[0] = x[0], DiagonalFn::new(1, |_t, _k, x| x));
/// let mut s = scheme::build(&gbm, SchemeName::Milstein, "gbm")?;
/// let (h, dw) = (0.01, 0.1);
/// let mut x = [1.0];
/// s.step(&gbm, 0.0, h, &mut x, &[dw], &[]);
/// // X + X h + X ΔW + ½ X ((ΔW)² − h)
/// assert!((x[0] - (1.0 + h + dw + 0.5 * (dw * dw - h))).abs() < 1e-12);
/// assert_eq!(s.meta().strong_diagonal, Some(1.0));
/// # Ok::<(), jetsde::Error>(())
/// ```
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

/// Build scheme `name` for `model` with the local error estimate `est` asks for: wrapped in
/// step doubling for [`doubling::Estimator::Doubling`], the scheme itself (its embedded
/// estimate, or none) otherwise. `est` is a resolved estimator
/// ([`doubling::Estimator::resolve`]).
pub fn build_estimating<M: Sde + 'static>(model: &M, name: SchemeName, problem: &str, est: doubling::Estimator) -> Result<Box<dyn Scheme<M>>> {
    match est {
        doubling::Estimator::Doubling => build_doubled(model, name, problem),
        _ => build(model, name, problem),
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
        SchemeName::SraKutta3 => Box::new(sra::Sra::new(model, &sra_kutta3::TABLEAU)),
        SchemeName::HeunWeak2 => Box::new(heun::StochasticHeun::new(model)),
        SchemeName::ThetaEm(t) => Box::new(implicit::ThetaEm(implicit::ThetaStep::em(model, t.value()))),
        SchemeName::ThetaMilstein(t) => Box::new(implicit::ThetaMilstein(implicit::ThetaStep::milstein(model, t.value()))),
        SchemeName::Ssbe => Box::new(implicit::Ssbe::new(model)),
        SchemeName::Trapezoidal15 => Box::new(trapezoidal15::TrapezoidalAdditive::new(model)),
        SchemeName::BaoabJ => Box::new(baoab::BaoabJ::new(model)?),
        SchemeName::Own(_) => return Err(not_generic(name)),
    })
}

/// The error for a model's own scheme reaching a generic constructor (never, through
/// [`build`]).
fn not_generic(name: SchemeName) -> Error {
    incompatible(name, "it is a model's own scheme, not a generic one")
}

/// The sentence refusing `name` on noise of kind `kind`, listing the generic schemes that do
/// take it (from their metadata, so a new scheme appears without an edit here).
fn wrong_noise(name: SchemeName, kind: NoiseKind, what: &str) -> Error {
    let ok = SchemeName::names_where(|m| m.noise.contains(&kind));
    let needs: Vec<&str> = name.meta().noise.iter().filter(|k| **k != NoiseKind::None).map(|k| k.name()).collect();
    incompatible(name, &format!("it needs {} noise, and this model's noise is {what}; use {}", needs.join(" or "), ok.join(", ")))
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
        _ => Err(wrong_noise(name, NoiseKind::Diagonal, "diagonal (state-dependent)")),
    }
}

/// Schemes for general (state-dependent, non-diagonal `d × m`) noise: Euler–Maruyama, the
/// drift-implicit EM family, and the Milstein schemes where `milstein_valid` (scalar or
/// commutative noise; see [`NoiseVisitor::general`]). None of them reads the diffusion's
/// Milstein correction except the Milstein schemes. The stochastic Heun step is refused: its
/// weak order 2 needs additive noise (the general-noise weak-2 form, K&P 15.1.3, needs the
/// two-point variables `V_{j1,j2}` no path here samples).
pub fn build_general<M>(model: &M, name: SchemeName, milstein_valid: bool) -> Result<Box<dyn Scheme<M>>>
where
    M: Sde,
    M::Diffusion: MilsteinCorrection,
{
    let m = model.diffusion().noise_dim();
    match name {
        SchemeName::Em => Ok(Box::new(em::Em::new(model))),
        SchemeName::ThetaEm(t) => Ok(Box::new(implicit::ThetaEm(implicit::ThetaStep::em(model, t.value())))),
        SchemeName::Ssbe => Ok(Box::new(implicit::Ssbe::new(model))),
        // The Milstein correction of general noise is `Σ L^{j1} b^{j2} I_(j1,j2)`; without
        // commutativity the off-diagonal double integrals are Lévy areas, which no path here
        // samples, and a scheme that dropped them would be strong order ½ under a Milstein name.
        SchemeName::Milstein | SchemeName::ThetaMilstein(_) if !milstein_valid => Err(incompatible(
            name,
            &format!(
                "{} on general noise with m = {m} Wiener components needs Lévy areas unless the noise is \
                 commutative (L^i b^j = L^j b^i); declare it commutative if it is (GeneralNoise::commutative), \
                 or use em, theta-em or ssbe",
                name.as_str()
            ),
        )),
        SchemeName::Milstein => Ok(Box::new(milstein::Milstein::new(model))),
        SchemeName::ThetaMilstein(t) => Ok(Box::new(implicit::ThetaMilstein(implicit::ThetaStep::milstein(model, t.value())))),
        _ => Err(wrong_noise(name, NoiseKind::General, &format!("general (state-dependent, {}×{m})", model.dim()))),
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
    fn general(self, model: &M, milstein_valid: bool) -> Self::Output
    where
        M::Diffusion: MilsteinCorrection,
    {
        build_general(model, self.0, milstein_valid)
    }
}

/// Build scheme `name` for `model`, naming the problem in an incompatibility error.
///
/// The model may refuse first ([`Sde::refuses`], e.g. the jet refuses drift-implicit schemes
/// with the reason); a model's own scheme builds only for its model; a generic one builds for
/// the noise structure the diffusion type declares. Models are owned values (`'static`, as every
/// [`crate::catalogue::TestProblem`] is): a model's own row recognises its model by type. A
/// model that shares data with others holds it in an `Arc`.
pub fn build<M: Sde + 'static>(model: &M, name: SchemeName, problem: &str) -> Result<Box<dyn Scheme<M>>> {
    // A shape mismatch is refused here, naming both shapes, before any scheme can index past
    // a buffer (Platen 1.5 panicked on diagonal noise with m ≠ d) or leave components without
    // noise (EM ran silently wrong).
    let (d, m) = (model.dim(), model.diffusion().noise_dim());
    let shape = |reason: String| {
        Err(Error::Incompatible { scheme: name.to_string(), problem: problem.to_string(), reason })
    };
    if let Some(dd) = model.diffusion().declared_dim().filter(|&dd| dd != d) {
        return shape(format!(
            "the model's state has dimension d = {d} but its diffusion is declared {dd} × {m} (d × m); \
             give the diffusion one row per state component"
        ));
    }
    let need = model.diffusion().min_state_dim();
    if need > d {
        return shape(format!(
            "the diffusion writes into state component {} but the model's state has dimension d = {d}; \
             every noise row must be below d",
            need - 1
        ));
    }
    if model.diffusion().kind() == crate::sde::NoiseKind::Diagonal && m != d {
        return shape(format!(
            "the noise is declared diagonal with m = {m} Wiener components on a state of dimension d = {d}; \
             diagonal noise needs m = d (component k driven by W_k alone); noise shared by several components \
             (e.g. scalar noise, m = 1, a {d} × 1 diffusion) is general noise: declare it with a general diffusion \
             (ScalarNoise or GeneralNoise in jetsde::fnsde)"
        ));
    }
    let facts = SchemeFacts { name: name.as_str(), drift_implicit: matches!(name.step_class(), StepClass::DriftImplicit(_)) };
    let built = match (model.refuses(&facts), name) {
        (Some(reason), _) => Err(incompatible(name, &reason)),
        (None, SchemeName::Own(o)) => match (o.row.build)(model as &dyn Any, o.theta.map(Theta::value)) {
            None => Err(incompatible(
                name,
                &format!("it is {}'s own scheme ({}) and builds for that model only", o.row.model, o.row.meta.title),
            )),
            Some(Err(e)) => Err(e),
            Some(Ok(b)) => b.downcast::<Box<dyn Scheme<M>>>().map(|b| *b).map_err(|_| {
                Error::invalid("scheme", name, "its row built a scheme for another model type (a registry bug)")
            }),
        },
        (None, _) => M::Diffusion::accept(model, Builder(name)),
    };
    built.map_err(|e| match e {
        Error::Incompatible { scheme, reason, .. } => Error::Incompatible {
            scheme,
            problem: problem.to_string(),
            reason,
        },
        other => other,
    })
}
