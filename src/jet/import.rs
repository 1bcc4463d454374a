//! `jetsde import-jetspin`: JETSPIN input files (CGS-Gaussian units, JETSPIN's keyword
//! format) converted into scene files (SI, [`super::scene`]).
//!
//! *Length*: about 1100 lines for one concern — JETSPIN's keyword table. The reader (words,
//! Fortran numbers, prefixes) and each keyword's conversion, refusal or drop are kept in one
//! file so that a keyword's whole treatment reads in one place, next to the list below.
//!
//! # Format read
//! One directive per line, keywords of one or more words, case-insensitive, values in
//! Fortran notation (`1.d-8`, `0.5d0`, `1.d+4`, `10000.d`). Blank lines, lines starting with
//! `!` or `#`, and everything after an `!` or `#` on a line are comments; reading stops at
//! `finish`, which must be present (as in JETSPIN). The words JETSPIN itself abbreviates are
//! matched by prefix (`perturb…`, `freq…`, `ampl…`, `displ…`, `maxnum…`, `dynam…`, `refin…`).
//!
//! # What happens to each keyword
//! - **Converted**: the material, geometry, field, air, perturbation, events and run keywords
//!   (model.md §4.1), CGS → SI exactly (1 statC = 1/2.99792458e9 C, 1 statV = 299.792458 V,
//!   powers of ten applied to the decimal as written, so `0.839253525` g/cm³ becomes exactly
//!   `839.253525` kg/m³). `system 3` gives no `[air]` and no noise; `system 4` (with
//!   `airdrag yes`) gives `[air]`, drag, lift and the noise with JETSPIN's rule
//!   `D_v = amplitude · γ` (`[forces.noise] jetspin_amplitude`). `system 1` (the 1-D model)
//!   becomes a 3-D scene with neither perturbation nor surface tension: with every bead on the
//!   x axis and every force along x, y and z stay exactly zero, which is the 1-D model.
//!   `dragvel yes/no` becomes the `launch` convention override; `kvfluid yes` the Kelvin–Voigt
//!   stress model; `units real` (C/L and V instead of statC/cm³ and statV) is honoured.
//! - **Integrators** → `[run] scheme`: 1 Euler → `em` (explicit Euler without noise),
//!   2 Heun → `heun`, 4 Platen → `legacy-jetspin`; 3 (classical RK4) has no equivalent and
//!   becomes `sra3` (deterministic part SSP-RK3, the highest-order explicit scheme here), said
//!   in the scene and in [`Imported::notes`]. The scheme is only the run default (`jetsde run
//!   --scheme` overrides it); the model is unchanged.
//! - **Not converted, harmless**: output directives (`print …`, `printstat …`, `restart dump`) — except `print xyz T`, which becomes `[outputs.snapshots] every_s = T`;
//!   and job control (`job time`, `close time`); parameters of features that are off
//!   (`primary cutoff` without `multiple step yes`, …); `cutoff` outside the 1-D model, which
//!   JETSPIN ignores there. Each is listed in the scene's header.
//! - **Multiple time stepping** (`multiple step yes`, `multiple step every`, `primary cutoff`,
//!   `maximum displacement`; model.md §4.10) with `integrator 4` becomes `[forces.coulomb]
//!   multiple_step` (lengths cm → m), which `legacy-jetspin` runs (src/jet/mts.rs). With any
//!   other integrator it is dropped-or-refused as below: jetsde has it only in that scheme.
//! - **Dropped only with `drop_unsupported`**: numerical approximations jetsde does not have:
//!   `multiple step yes` with an integrator other than 4 (jetsde then evaluates the exact direct
//!   sum that it approximates), `dynamic refinement yes` (§4.11; jetsde's beads are equal and never
//!   resampled), and a 1-D Coulomb `cutoff` below the collector distance. Without the option
//!   they are refused by name.
//! - **Refused**, always: physics jetsde does not model (Herschel–Bulkley `hbfluid yes`, a
//!   nonzero `yield stress`, a time-dependent or tilted field, evaporation, JETSPIN's separate
//!   `noise`, restart files, initial chains of more than one bead) and the developer-only
//!   options (Lorentz force, magnetic field, soft wall, `mirror` image charges, breakup,
//!   ultimate strength, variable bead mass, `dragvel … type`). Dropping physics would give a
//!   scene that is not the input's model.
//! - Anything else is an unknown keyword: an error naming the file, the line and the keyword.
//!
//! The input does not say which JETSPIN version it was written for, so the convention set is
//! a choice ([`ImportOptions::conventions`], default `jetspin-1.20`, the paper's).

use std::path::Path;

use super::model::JetModel;
use super::params::Conventions;
use super::scene::Scene;
use crate::error::{Error, Result};

/// Statcoulombs per coulomb (the speed of light in cm/s / 10).
const STATC_PER_C: f64 = 2.997_924_58e9;
/// Volts per statvolt.
const V_PER_STATV: f64 = 299.792_458;
/// JETSPIN's gravity (cm/s²) is the standard 980.665 cm/s².
const G_M_S2: f64 = 9.80665;

/// Options of the conversion.
#[derive(Debug, Clone)]
pub struct ImportOptions {
    /// Named convention set written into the scene (see [`Conventions::NAMES`]).
    pub conventions: String,
    /// Scene name; default: the input's file stem, or its directory's name for `input.dat`.
    pub name: Option<String>,
    /// Import inputs that enable a numerical feature jetsde lacks (multiple time stepping,
    /// dynamic refinement, a 1-D cutoff below `h`), dropping it and saying so in the scene.
    pub drop_unsupported: bool,
}

impl Default for ImportOptions {
    fn default() -> Self {
        ImportOptions { conventions: "jetspin-1.20".into(), name: None, drop_unsupported: false }
    }
}

/// A converted input.
#[derive(Debug, Clone)]
pub struct Imported {
    /// The scene file's text (TOML, with the mapping decisions as comments at the top).
    pub text: String,
    /// The same text, parsed and validated.
    pub scene: Scene,
    /// What the user should hear about: substitutions and dropped features (also in `text`).
    pub notes: Vec<String>,
}

/// Convert the JETSPIN input file at `path`.
pub fn import_file(path: impl AsRef<Path>, opts: &ImportOptions) -> Result<Imported> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    // Lossy: JETSPIN reads bytes, and a Latin-1 degree sign in a comment must not stop us.
    let text = String::from_utf8_lossy(&bytes);
    let default_name = default_name(path);
    let opts = ImportOptions { name: opts.name.clone().or(default_name), ..opts.clone() };
    import_str(&text, &path.display().to_string(), &opts)
}

/// Convert JETSPIN input text; `file` names it in messages and in the scene's header.
pub fn import_str(text: &str, file: &str, opts: &ImportOptions) -> Result<Imported> {
    if Conventions::named(&opts.conventions).is_none() {
        return Err(Error::Unknown { what: "convention set", name: opts.conventions.clone(), valid: Conventions::NAMES.join(", ") });
    }
    let mut input = Input::new(file);
    input.read(text)?;
    let (mut text, mut notes) = Converter::new(&input, opts)?.write()?;
    // A failure here is a range JETSPIN accepts but the scene format does not (e.g. h ≤ 2 l_step).
    let scene = Scene::parse(&text, &format!("{file} (converted)")).map_err(|e| Error::Import {
        file: file.to_string(),
        line: None,
        reason: format!("the converted scene does not validate: {e}"),
    })?;
    // A valid scene can still name a term the jet model does not build yet; say so rather
    // than let the first `jetsde run` be the surprise.
    if let Err(e) = JetModel::from_scene(&scene, 1, 0) {
        let n = format!("the scene is valid, but `jetsde run` cannot build its model yet: {e}");
        text.push_str(&format!("\n# NOTE: {}\n", clean(&n)));
        notes.push(n);
    }
    Ok(Imported { text, scene, notes })
}

fn default_name(path: &Path) -> Option<String> {
    let stem = path.file_stem()?.to_string_lossy().into_owned();
    if stem.eq_ignore_ascii_case("input") {
        if let Some(dir) = path.canonicalize().ok().as_deref().and_then(Path::parent).and_then(Path::file_name) {
            return Some(dir.to_string_lossy().into_owned());
        }
    }
    Some(stem)
}

/// A Fortran real as written, kept as decimal mantissa and exponent so that unit changes by
/// powers of ten are exact decimal shifts (one rounding, at the final parse).
#[derive(Debug, Clone)]
struct Num {
    mantissa: String,
    exponent: i32,
}

impl Num {
    /// Parse `[+-]digits[.digits][(e|d)[[+-]digits]]`; `10000.d` (no exponent digits) is
    /// accepted, as JETSPIN does.
    fn parse(tok: &str) -> Option<Num> {
        Self::parse_any(tok).filter(|n| n.value().is_finite())
    }

    /// [`Num::parse`] without the finiteness check (to tell `1.d999` from `1.x-8`).
    fn parse_any(tok: &str) -> Option<Num> {
        let (sign, body) = match tok.as_bytes().first()? {
            b'+' => ("", &tok[1..]),
            b'-' => ("-", &tok[1..]),
            _ => ("", tok),
        };
        let (mant, exp) = match body.find(['e', 'E', 'd', 'D']) {
            Some(i) => (&body[..i], Some(&body[i + 1..])),
            None => (body, None),
        };
        let digits = mant.bytes().filter(u8::is_ascii_digit).count();
        let dots = mant.bytes().filter(|&b| b == b'.').count();
        if digits == 0 || dots > 1 || digits + dots != mant.len() {
            return None;
        }
        let exponent = match exp {
            None | Some("") => 0,
            Some(e) => {
                let d = e.strip_prefix(['+', '-']).unwrap_or(e);
                if d.is_empty() || d.len() > 4 || !d.bytes().all(|b| b.is_ascii_digit()) {
                    return None;
                }
                e.parse::<i32>().ok()?
            }
        };
        let mut m = String::from(sign);
        if mant.starts_with('.') {
            m.push('0');
        }
        m.push_str(mant);
        if mant.ends_with('.') {
            m.push('0');
        }
        Some(Num { mantissa: m, exponent })
    }

    /// The value × 10^k, correctly rounded from the decimal as written.
    fn pow10(&self, k: i32) -> f64 {
        format!("{}e{}", self.mantissa, self.exponent + k).parse().unwrap_or(f64::NAN)
    }

    fn value(&self) -> f64 {
        self.pow10(0)
    }
}

/// A value together with the line it came from and the directive as written.
#[derive(Debug, Clone)]
struct At<T> {
    v: T,
    line: usize,
    text: String,
}

/// A numerical feature jetsde lacks, droppable only on request.
#[derive(Debug, Clone)]
struct Droppable {
    line: usize,
    text: String,
    why: String,
}

/// One non-comment line.
struct Line {
    no: usize,
    text: String,
    raw: Vec<String>,
    words: Vec<String>,
}

impl Line {
    /// The raw tokens of the suffix `v` of `words` (for messages in the input's own case).
    fn raw_of(&self, v: &[&str]) -> String {
        self.raw[self.raw.len() - v.len()..].join(" ")
    }

    fn at<T>(&self, v: T) -> At<T> {
        At { v, line: self.no, text: self.text.clone() }
    }
}

/// Everything read from the input, keyed by meaning.
#[derive(Default)]
struct Input {
    file: String,
    system: Option<At<i64>>,
    integrator: Option<At<i64>>,
    units_real: Option<At<bool>>,
    seed: Option<At<i64>>,
    resolution: Option<At<Num>>,
    points: Option<At<i64>>,
    inserting: Option<At<bool>>,
    removing: Option<At<bool>>,
    gravity: Option<At<bool>>,
    density_mass: Option<At<Num>>,
    density_charge: Option<At<Num>>,
    initial_length: Option<At<Num>>,
    nozzle_cross: Option<At<Num>>,
    nozzle_stress: Option<At<Num>>,
    nozzle_velocity: Option<At<Num>>,
    yield_stress: Option<At<Num>>,
    viscosity: Option<At<Num>>,
    elastic_modulus: Option<At<Num>>,
    collector_distance: Option<At<Num>>,
    potential: Option<At<Num>>,
    field_type: Option<At<i64>>,
    surface_tension: Option<At<Num>>,
    timestep: Option<At<Num>>,
    final_time: Option<At<Num>>,
    print_time: Option<At<Num>>,
    /// `print xyz T`: the snapshot interval (the other `print xyz …` keys are output details).
    print_xyz: Option<At<Num>>,
    perturbation: Option<At<bool>>,
    pert_freq: Option<At<Num>>,
    pert_ampl: Option<At<Num>>,
    airdrag: Option<At<bool>>,
    air_amp: Option<At<Num>>,
    air_density: Option<At<Num>>,
    air_viscosity: Option<At<Num>>,
    air_velocity: Option<At<Num>>,
    cutoff: Option<At<Num>>,
    kvfluid: Option<At<bool>>,
    hbfluid: Option<At<bool>>,
    dragvel: Option<At<bool>>,
    multiple_step: Option<At<bool>>,
    /// `multiple step every`, `primary cutoff`, `maximum displacement`.
    ms_every: Option<At<i64>>,
    ms_cutoff: Option<At<Num>>,
    ms_displacement: Option<At<Num>>,
    refinement: Option<At<bool>>,
    /// Parameters of optional features, inert unless the feature is on: (feature, line, text).
    params: Vec<(&'static str, usize, String)>,
    /// Output and job-control directives, not converted: (line, text).
    output: Vec<(usize, String)>,
}

/// Words JETSPIN matches by prefix, mapped to one spelling.
fn norm_word(w: &str) -> String {
    let w = w.to_ascii_lowercase();
    const PREFIXES: [(&str, &str); 8] = [
        ("perturb", "perturbation"),
        ("freq", "frequency"),
        ("ampl", "amplitude"),
        ("displ", "displacement"),
        ("maxnum", "maxnumber"),
        ("dynam", "dynamic"),
        ("refin", "refinement"),
        ("tagbead", "tagbeads"),
    ];
    PREFIXES.iter().find(|(p, _)| w.starts_with(p)).map_or(w.clone(), |(_, c)| c.to_string())
}

fn is_number(w: &str) -> bool {
    Num::parse(w).is_some()
}

impl Input {
    fn new(file: &str) -> Self {
        Input { file: file.to_string(), ..Default::default() }
    }

    /// Whether the input's multiple time stepping becomes `[forces.coulomb] multiple_step`:
    /// on, with `integrator 4` (legacy-jetspin, the only scheme that has it).
    fn multiple_step_converted(&self) -> bool {
        self.multiple_step.as_ref().is_some_and(|m| m.v) && self.integrator.as_ref().is_some_and(|i| i.v == 4)
    }

    fn err(&self, line: usize, reason: impl Into<String>) -> Error {
        Error::Import { file: self.file.clone(), line: Some(line), reason: reason.into() }
    }

    fn read(&mut self, text: &str) -> Result<()> {
        for (i, raw_line) in text.lines().enumerate() {
            let no = i + 1;
            let body = raw_line.split(['!', '#']).next().unwrap_or("").trim();
            if body.is_empty() {
                continue;
            }
            // Control characters would corrupt the comments we echo into the scene.
            let text: String = body.chars().map(|c| if c.is_control() { ' ' } else { c }).collect();
            let raw: Vec<String> = text.split_whitespace().map(str::to_string).collect();
            let words: Vec<String> = raw.iter().map(|w| norm_word(w)).collect();
            let line = Line { no, text, raw, words };
            if line.words.first().is_some_and(|w| w == "finish") {
                return Ok(());
            }
            self.directive(&line)?;
        }
        Err(Error::Import {
            file: self.file.clone(),
            line: None,
            reason: "no `finish` line: JETSPIN reads directives up to `finish`, so the file is incomplete".into(),
        })
    }

    fn real(&self, l: &Line, kw: &str, v: &[&str]) -> Result<At<Num>> {
        match v {
            [] => Err(self.err(l.no, format!("`{kw}`: missing value; expected a number (Fortran reals such as 1.d-8 or 0.5d0 are accepted)"))),
            [t] => match Num::parse_any(t) {
                Some(n) if n.value().is_finite() => Ok(l.at(n)),
                Some(_) => Err(self.err(l.no, format!("`{kw}`: value `{}` is out of range: valid magnitudes are below 1.8d308", l.raw_of(v)))),
                None => Err(self.err(
                    l.no,
                    format!("`{kw}`: value `{}` is not a number (Fortran reals such as 1.d-8 or 0.5d0 are accepted)", l.raw_of(v)),
                )),
            },
            [_, rest @ ..] => Err(self.err(l.no, format!("`{kw}`: unexpected `{}` after the value", l.raw_of(rest)))),
        }
    }

    fn int(&self, l: &Line, kw: &str, v: &[&str]) -> Result<At<i64>> {
        match v {
            [] => Err(self.err(l.no, format!("`{kw}`: missing value; expected an integer"))),
            [t] => t.parse::<i64>().ok().map(|n| l.at(n)).ok_or_else(|| {
                self.err(l.no, format!("`{kw}`: value `{}` is not an integer", l.raw_of(v)))
            }),
            [_, rest @ ..] => Err(self.err(l.no, format!("`{kw}`: unexpected `{}` after the value", l.raw_of(rest)))),
        }
    }

    fn yes_no(&self, l: &Line, kw: &str, v: &[&str]) -> Result<At<bool>> {
        match v {
            ["yes"] => Ok(l.at(true)),
            ["no"] => Ok(l.at(false)),
            [] => Err(self.err(l.no, format!("`{kw}`: missing value; expected yes or no"))),
            [_] => Err(self.err(l.no, format!("`{kw}`: value `{}`: expected yes or no", l.raw_of(v)))),
            _ => Err(self.unknown(l)),
        }
    }

    fn unknown(&self, l: &Line) -> Error {
        // Name the word that is not understood: the first, or the first after a known one.
        const KNOWN_FIRST: &[&str] = &[
            "system", "integrator", "units", "seed", "resolution", "points", "inserting", "removing", "gravity", "density",
            "initial", "nozzle", "yield", "viscosity", "elastic", "collector", "external", "surface", "timestep", "final",
            "perturbation", "airdrag", "cutoff", "kvfluid", "hbfluid", "dragvel", "multiple", "dynamic", "primary", "maximum",
            "restart", "print", "printstat", "job", "close",
        ];
        let first = l.words.first().map(String::as_str).unwrap_or("");
        let n = if KNOWN_FIRST.contains(&first) { 3 } else { 1 };
        let kw: Vec<&str> = l.raw.iter().map(String::as_str).take_while(|w| !is_number(w)).take(n).collect();
        self.err(l.no, format!("unknown keyword `{}` (in `{}`)", kw.join(" "), l.text))
    }

    /// A keyword for something jetsde does not model: refused by name, with the reason.
    fn refuse(&self, l: &Line, kw: &str, why: &str) -> Error {
        self.err(l.no, format!("`{kw}` is not supported: {why}"))
    }

    fn param(&mut self, feature: &'static str, l: &Line) {
        self.params.push((feature, l.no, l.text.clone()));
    }

    fn directive(&mut self, l: &Line) -> Result<()> {
        const DEV: &str = "a JETSPIN developer-only option (compiled-in developer mode), not part of the published model";
        let w: Vec<&str> = l.words.iter().map(String::as_str).collect();
        match w.as_slice() {
            ["system", v @ ..] => self.system = Some(self.int(l, "system", v)?),
            ["integrator", v @ ..] => self.integrator = Some(self.int(l, "integrator", v)?),
            ["units", "cgs"] => self.units_real = Some(l.at(false)),
            ["units", "real"] => self.units_real = Some(l.at(true)),
            ["units", v @ ..] => {
                return Err(self.err(l.no, format!("`units`: value `{}`: expected cgs or real", l.raw_of(v))));
            }
            ["seed", v @ ..] => self.seed = Some(self.int(l, "seed", v)?),
            ["resolution", v @ ..] => self.resolution = Some(self.real(l, "resolution", v)?),
            ["points", v @ ..] => self.points = Some(self.int(l, "points", v)?),
            ["inserting", v @ ..] => self.inserting = Some(self.yes_no(l, "inserting", v)?),
            ["removing", v @ ..] => self.removing = Some(self.yes_no(l, "removing", v)?),
            ["gravity", v @ ..] => self.gravity = Some(self.yes_no(l, "gravity", v)?),
            ["density", "mass", v @ ..] => self.density_mass = Some(self.real(l, "density mass", v)?),
            ["density", "charge", v @ ..] => self.density_charge = Some(self.real(l, "density charge", v)?),
            ["initial", "length", v @ ..] => self.initial_length = Some(self.real(l, "initial length", v)?),
            ["nozzle", "cross", "section", v @ ..] | ["nozzle", "cross", v @ ..] => {
                self.nozzle_cross = Some(self.real(l, "nozzle cross", v)?)
            }
            ["nozzle", "stress", v @ ..] => self.nozzle_stress = Some(self.real(l, "nozzle stress", v)?),
            ["nozzle", "velocity", v @ ..] => self.nozzle_velocity = Some(self.real(l, "nozzle velocity", v)?),
            ["yield", "stress", v @ ..] => self.yield_stress = Some(self.real(l, "yield stress", v)?),
            ["viscosity", v @ ..] => self.viscosity = Some(self.real(l, "viscosity", v)?),
            ["elastic", "modulus", v @ ..] => self.elastic_modulus = Some(self.real(l, "elastic modulus", v)?),
            ["collector", "distance", v @ ..] => self.collector_distance = Some(self.real(l, "collector distance", v)?),
            ["external", "potential", "type", v @ ..] => self.field_type = Some(self.int(l, "external potential type", v)?),
            ["external", "potential", kw @ ("frequency" | "time" | "phase"), v @ ..] => {
                self.real(l, &format!("external potential {kw}"), v)?;
                self.param("a time-dependent field (`external potential type` 1 or 2)", l);
            }
            ["external", "potential", "vector", ..] => {
                return Err(self.refuse(l, "external potential vector", "jetsde's field is uniform along +x (nozzle to collector)"));
            }
            ["external", "potential", v @ ..] => self.potential = Some(self.real(l, "external potential", v)?),
            ["surface", "tension", v @ ..] => self.surface_tension = Some(self.real(l, "surface tension", v)?),
            ["timestep", v @ ..] => self.timestep = Some(self.real(l, "timestep", v)?),
            ["final", "time", v @ ..] => self.final_time = Some(self.real(l, "final time", v)?),
            ["perturbation", "frequency", v @ ..] => self.pert_freq = Some(self.real(l, "perturbation frequency", v)?),
            ["perturbation", "amplitude", v @ ..] => self.pert_ampl = Some(self.real(l, "perturbation amplitude", v)?),
            ["perturbation", v @ ..] => self.perturbation = Some(self.yes_no(l, "perturbation", v)?),
            ["airdrag", "amplitude", v @ ..] => self.air_amp = Some(self.real(l, "airdrag amplitude", v)?),
            ["airdrag", "airdensity", v @ ..] => self.air_density = Some(self.real(l, "airdrag airdensity", v)?),
            ["airdrag", "airviscosity", v @ ..] => self.air_viscosity = Some(self.real(l, "airdrag airviscosity", v)?),
            ["airdrag", "airvelocity", v @ ..] => self.air_velocity = Some(self.real(l, "airdrag airvelocity", v)?),
            ["airdrag", v @ ..] => self.airdrag = Some(self.yes_no(l, "airdrag", v)?),
            // `cutoff` (older releases; input-2 writes `cutoff points 1000`) is a distance.
            ["cutoff", "points", v @ ..] | ["cutoff", v @ ..] => self.cutoff = Some(self.real(l, "cutoff", v)?),
            ["kvfluid", v @ ..] => self.kvfluid = Some(self.yes_no(l, "kvfluid", v)?),
            ["hbfluid", "yes"] => {
                return Err(self.refuse(l, "hbfluid yes", "the Herschel–Bulkley stress law; jetsde has Maxwell and Kelvin–Voigt (`kvfluid`)"));
            }
            ["hbfluid", kw @ ("consistency" | "index"), v @ ..] => {
                self.real(l, &format!("hbfluid {kw}"), v)?;
                self.param("the Herschel–Bulkley law (`hbfluid yes`)", l);
            }
            ["hbfluid", v @ ..] => self.hbfluid = Some(self.yes_no(l, "hbfluid", v)?),
            ["dragvel", "yes", "type", ..] => return Err(self.refuse(l, "dragvel yes type", DEV)),
            ["dragvel", v @ ..] => self.dragvel = Some(self.yes_no(l, "dragvel", v)?),
            ["multiple", "step", "every", v @ ..] => {
                self.ms_every = Some(self.int(l, "multiple step every", v)?);
                self.param("multiple time stepping (`multiple step yes`)", l);
            }
            ["multiple", "step", v @ ..] => self.multiple_step = Some(self.yes_no(l, "multiple step", v)?),
            ["primary", "cutoff", v @ ..] => {
                self.ms_cutoff = Some(self.real(l, "primary cutoff", v)?);
                self.param("multiple time stepping (`multiple step yes`)", l);
            }
            ["maximum", "displacement", v @ ..] => {
                self.ms_displacement = Some(self.real(l, "maximum displacement", v)?);
                self.param("multiple time stepping (`multiple step yes`)", l);
            }
            ["dynamic", "refinement", "capacity", v @ ..] => {
                self.int(l, "dynamic refinement capacity", v)?;
                self.param("dynamic refinement (`dynamic refinement yes`)", l);
            }
            ["dynamic", "refinement", kw @ ("threshold" | "anchor" | "every" | "start"), v @ ..] => {
                self.real(l, &format!("dynamic refinement {kw}"), v)?;
                self.param("dynamic refinement (`dynamic refinement yes`)", l);
            }
            ["dynamic", "refinement", v @ ..] => self.refinement = Some(self.yes_no(l, "dynamic refinement", v)?),
            ["restart", "yes"] => {
                return Err(self.refuse(l, "restart yes", "jetsde starts every run from JETSPIN's initial state (`points 1`), not from a restart file"));
            }
            ["restart", "no" | "reset"] | ["restart", "dump", ..] => self.output.push((l.no, l.text.clone())),
            // Output only: jetsde run writes its own time series and snapshots.
            ["print", "time", v @ ..] => self.print_time = Some(self.real(l, "print time", v)?),
            ["print", "xyz", v] if v.chars().next().is_some_and(|c| c.is_ascii_digit() || c == '.') => {
                self.print_xyz = Some(self.real(l, "print xyz", &[*v])?)
            }
            ["print", "xyz" | "pdb" | "binary" | "list", ..] | ["printstat", "list" | "binary", ..] => {
                self.output.push((l.no, l.text.clone()))
            }
            // Wall-clock job control of JETSPIN itself.
            ["job", "time", ..] | ["close", "time", ..] => self.output.push((l.no, l.text.clone())),
            ["lorentz", ..] => return Err(self.refuse(l, "lorentz", &format!("the Lorentz force is {DEV}"))),
            ["magnetic", ..] => return Err(self.refuse(l, "magnetic field", &format!("the magnetic field of the Lorentz force is {DEV}"))),
            ["wall", ..] => return Err(self.refuse(l, "wall", &format!("the soft wall at x < 0 is {DEV}"))),
            ["mirror", ..] => return Err(self.refuse(l, "mirror", &format!("image charges at the collector are {DEV}"))),
            ["breakup", ..] => return Err(self.refuse(l, "breakup", &format!("jet breakup is {DEV}"))),
            ["ultimate", ..] => return Err(self.refuse(l, "ultimate strength", &format!("the breakup strength is {DEV}"))),
            ["variable", ..] => {
                return Err(self.refuse(l, "variable mass", &format!("beads of variable mass or charge are {DEV}; jetsde's beads all carry m* and q*")));
            }
            ["evaporation", ..] => return Err(self.refuse(l, "evaporation", "solvent evaporation is not modelled by jetsde")),
            ["noise", ..] => {
                return Err(self.refuse(l, "noise", "JETSPIN's separate noise model; jetsde's random force is system 4's (airdrag amplitude, D_v = amplitude·γ)"));
            }
            _ => return Err(self.unknown(l)),
        }
        Ok(())
    }
}

/// The conversion: checks JETSPIN's own requirements, then writes the scene text.
struct Converter<'a> {
    inp: &'a Input,
    opts: &'a ImportOptions,
    system: i64,
    notes: Vec<String>,
    decisions: Vec<String>,
    dropped: Vec<Droppable>,
}

fn f(x: f64) -> String {
    // Debug gives the shortest round-trip form with a `.0` or an exponent: valid TOML floats.
    format!("{x:?}")
}

/// A TOML basic string.
fn q(s: &str) -> String {
    let mut o = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => o.push_str("\\\""),
            '\\' => o.push_str("\\\\"),
            c if c.is_control() => o.push_str(&format!("\\u{:04X}", c as u32)),
            c => o.push(c),
        }
    }
    o.push('"');
    o
}

/// Comments must stay on one line and free of control characters.
fn clean(s: &str) -> String {
    s.chars().map(|c| if c.is_control() { ' ' } else { c }).collect()
}

fn src<T>(a: &At<T>) -> String {
    format!("line {}: {}", a.line, a.text)
}

impl<'a> Converter<'a> {
    fn err(&self, line: Option<usize>, reason: impl Into<String>) -> Error {
        Error::Import { file: self.inp.file.clone(), line, reason: reason.into() }
    }

    fn required<'b, T>(&self, v: &'b Option<At<T>>, kw: &str) -> Result<&'b At<T>> {
        v.as_ref().ok_or_else(|| self.err(None, format!("missing `{kw}` (JETSPIN requires it)")))
    }

    fn positive(&self, a: &At<Num>, kw: &str) -> Result<()> {
        if a.v.value() > 0.0 {
            Ok(())
        } else {
            Err(self.err(Some(a.line), format!("`{kw}`: value {}: must be positive", a.v.value())))
        }
    }

    fn new(inp: &'a Input, opts: &'a ImportOptions) -> Result<Self> {
        let mut c = Converter { inp, opts, system: 0, notes: vec![], decisions: vec![], dropped: vec![] };
        let sys = c.required(&inp.system, "system")?;
        c.system = sys.v;
        if ![1, 3, 4].contains(&sys.v) {
            return Err(c.err(Some(sys.line), format!("`system`: value {}: valid: 1 (1-D jet), 3 (3-D, no air), 4 (3-D with air drag and noise)", sys.v)));
        }
        let integ = c.required(&inp.integrator, "integrator")?;
        if !(1..=4).contains(&integ.v) {
            return Err(c.err(Some(integ.line), format!("`integrator`: value {}: valid: 1 (Euler), 2 (Heun), 3 (RK4), 4 (Platen)", integ.v)));
        }
        for (v, kw) in [
            (&inp.initial_length, "initial length"),
            (&inp.density_mass, "density mass"),
            (&inp.density_charge, "density charge"),
            (&inp.nozzle_cross, "nozzle cross"),
            (&inp.viscosity, "viscosity"),
            (&inp.elastic_modulus, "elastic modulus"),
            (&inp.collector_distance, "collector distance"),
            (&inp.timestep, "timestep"),
            (&inp.final_time, "final time"),
        ] {
            let a = c.required(v, kw)?;
            if kw != "density charge" {
                c.positive(a, kw)?;
            } else if !(a.v.value() >= 0.0) {
                return Err(c.err(Some(a.line), format!("`{kw}`: value {}: must be zero or positive", a.v.value())));
            }
        }
        c.check_discretisation()?;
        c.check_air()?;
        c.check_features()?;
        Ok(c)
    }

    /// jetsde's initial state is JETSPIN's `points 1`: one bead at `l_step`.
    fn check_discretisation(&mut self) -> Result<()> {
        let inp = self.inp;
        let len = self.required(&inp.initial_length, "initial length")?;
        match (&inp.points, &inp.resolution) {
            (None, None) => return Err(self.err(None, "missing `points` or `resolution` (JETSPIN requires one)")),
            (Some(p), Some(r)) => {
                return Err(self.err(Some(p.line.max(r.line)), "both `points` and `resolution` are given; JETSPIN accepts only one"));
            }
            (Some(p), None) if p.v != 1 => {
                return Err(self.err(
                    Some(p.line),
                    format!("`points {}` is not supported: jetsde scenes start from JETSPIN's `points 1` state (one bead at l_step = initial length)", p.v),
                ));
            }
            (None, Some(r)) => {
                self.positive(r, "resolution")?;
                let np = (len.v.value() / r.v.value()).round();
                if np != 1.0 {
                    return Err(self.err(
                        Some(r.line),
                        format!("`resolution {}` gives {np} initial points; only 1 is supported (jetsde scenes start from JETSPIN's `points 1` state)", r.v.value()),
                    ));
                }
                self.decisions.push(format!("{}: one initial point, so l_step = initial length", src(r)));
            }
            _ => {}
        }
        let a0 = self.required(&inp.nozzle_cross, "nozzle cross")?;
        if len.v.value() < a0.v.value() {
            return Err(self.err(Some(len.line), "`initial length` is below `nozzle cross`; JETSPIN refuses l_step < a0"));
        }
        // Scenes need h > 2 l_step (checked again by the scene); said here in the input's terms.
        let h = self.required(&inp.collector_distance, "collector distance")?;
        if !(h.v.value() > 2.0 * len.v.value()) {
            return Err(self.err(
                Some(h.line),
                format!(
                    "`collector distance`: value {}: must exceed two `initial length`s, 2 × {} cm",
                    h.v.value(),
                    len.v.value()
                ),
            ));
        }
        Ok(())
    }

    fn check_air(&mut self) -> Result<()> {
        let inp = self.inp;
        let on = inp.airdrag.as_ref().is_some_and(|a| a.v);
        let integ = self.required(&inp.integrator, "integrator")?;
        if on {
            let a = inp.airdrag.as_ref().map_or(0, |a| a.line);
            if self.system != 4 {
                return Err(self.err(Some(a), format!("`airdrag yes` needs `system 4` (JETSPIN refuses it with system {})", self.system)));
            }
            if integ.v != 4 {
                return Err(self.err(Some(a), format!("`airdrag yes` needs `integrator 4` (JETSPIN refuses it with integrator {})", integ.v)));
            }
            for (v, kw) in [(&inp.air_amp, "airdrag amplitude"), (&inp.air_density, "airdrag airdensity"), (&inp.air_viscosity, "airdrag airviscosity")] {
                let a = self.required(v, kw)?;
                if kw == "airdrag airviscosity" {
                    self.positive(a, kw)?;
                }
            }
        } else if self.system == 4 {
            let s = self.required(&inp.system, "system")?.line;
            return Err(self.err(Some(s), "`system 4` (the jet in air) needs `airdrag yes` with its airdensity, airviscosity and amplitude"));
        }
        Ok(())
    }

    fn check_features(&mut self) -> Result<()> {
        let inp = self.inp;
        if let Some(y) = &inp.yield_stress {
            if y.v.value() != 0.0 {
                return Err(self.err(
                    Some(y.line),
                    "`yield stress` other than 0 is not supported: it shifts JETSPIN's stress relaxation to σ_Y, which jetsde's Maxwell law does not have",
                ));
            }
        }
        if let Some(t) = &inp.field_type {
            if t.v != 0 {
                return Err(self.err(Some(t.line), format!("`external potential type {}` is not supported: jetsde's field is static (type 0)", t.v)));
            }
        }
        if inp.kvfluid.as_ref().is_some_and(|k| k.v) && self.system == 4 {
            return Err(self.err(inp.kvfluid.as_ref().map(|k| k.line), "`kvfluid yes` needs system 1 or 3 (JETSPIN refuses it with system 4)"));
        }
        if self.perturbation_on() {
            let p = inp.perturbation.as_ref().map_or(0, |p| p.line);
            let fr = inp.pert_freq.as_ref().ok_or_else(|| self.err(Some(p), "`perturbation yes` needs `perturbation frequency`"))?;
            let am = inp.pert_ampl.as_ref().ok_or_else(|| self.err(Some(p), "`perturbation yes` needs `perturbation amplitude`"))?;
            if fr.v.value() < 0.0 || am.v.value() < 0.0 {
                return Err(self.err(Some(fr.line.max(am.line)), "perturbation frequency and amplitude must be zero or positive"));
            }
            let len = self.required(&inp.initial_length, "initial length")?;
            if am.v.value() > len.v.value() {
                return Err(self.err(Some(am.line), "`perturbation amplitude` exceeds `initial length`; JETSPIN refuses it"));
            }
        }
        if let Some(m) = inp.multiple_step.as_ref().filter(|m| m.v) {
            let integ = inp.integrator.as_ref().map_or(0, |i| i.v);
            if inp.multiple_step_converted() {
                // Converted to `[forces.coulomb] multiple_step` (legacy-jetspin's, src/jet/mts.rs).
                let every = self.required(&inp.ms_every, "multiple step every")?;
                if every.v <= 2 {
                    return Err(self.err(Some(every.line), format!("`multiple step every`: value {}: JETSPIN needs more than 2 steps between lists", every.v)));
                }
                let rp = self.required(&inp.ms_cutoff, "primary cutoff")?;
                if !(rp.v.value() >= 0.0) {
                    return Err(self.err(Some(rp.line), format!("`primary cutoff`: value {}: must be a length ≥ 0 [cm]", rp.v.value())));
                }
                if let Some(d) = inp.ms_displacement.as_ref().filter(|d| !(d.v.value() > 0.0)) {
                    return Err(self.err(Some(d.line), format!("`maximum displacement`: value {}: must be a length > 0 [cm]", d.v.value())));
                }
                self.decisions.push(format!("{}: Coulomb multiple time stepping -> [forces.coulomb] multiple_step (legacy-jetspin)", src(m)));
            } else {
                self.dropped.push(Droppable {
                    line: m.line,
                    text: m.text.clone(),
                    why: format!(
                        "multiple time stepping of the Coulomb sum (model.md §4.10) with integrator {integ}; jetsde has it only in legacy-jetspin \
                         (JETSPIN's integrator 4, `[forces.coulomb] multiple_step`), whose step evaluates the drift in time order, \
                         and otherwise evaluates the exact direct sum that it approximates"
                    ),
                });
            }
        }
        if let Some(r) = inp.refinement.as_ref().filter(|r| r.v) {
            self.dropped.push(Droppable {
                line: r.line,
                text: r.text.clone(),
                why: "dynamic refinement (model.md §4.11); jetsde's beads are all equal and the chain is never resampled".into(),
            });
        }
        if self.system == 1 {
            if let Some(c) = &inp.cutoff {
                let h = self.required(&inp.collector_distance, "collector distance")?;
                if c.v.value() < h.v.value() {
                    self.dropped.push(Droppable {
                        line: c.line,
                        text: c.text.clone(),
                        why: "a 1-D Coulomb cutoff below the collector distance; jetsde sums every pair".into(),
                    });
                }
            }
        }
        self.dropped.sort_by_key(|d| d.line);
        if !self.dropped.is_empty() && !self.opts.drop_unsupported {
            let list: Vec<String> = self.dropped.iter().map(|d| format!("line {} `{}`: {}", d.line, d.text, d.why)).collect();
            return Err(self.err(
                Some(self.dropped[0].line),
                format!(
                    "not supported: {}. Pass --drop-unsupported to import without {} (noted in the scene)",
                    list.join("; "),
                    if self.dropped.len() == 1 { "it" } else { "them" }
                ),
            ));
        }
        for d in &self.dropped {
            self.notes.push(format!("dropped line {} `{}`: {}", d.line, d.text, d.why));
        }
        Ok(())
    }

    fn perturbation_on(&self) -> bool {
        self.system != 1 && self.inp.perturbation.as_ref().is_some_and(|p| p.v)
    }

    fn scheme(&mut self) -> &'static str {
        let i = self.inp.integrator.as_ref().map_or(0, |i| i.v);
        let line = self.inp.integrator.as_ref().map_or(0, |i| i.line);
        let (name, why) = match i {
            1 => ("em", "JETSPIN's explicit Euler; em is explicit Euler when there is no noise"),
            2 => ("heun", "JETSPIN's Heun (explicit trapezoid), the same method"),
            3 => {
                let n = format!(
                    "line {line} `integrator 3`: JETSPIN's classical RK4 has no equivalent in jetsde; the scene's run scheme is sra3 \
                     (deterministic part SSP-RK3, order 3, the highest-order explicit scheme here); choose another with `jetsde run --scheme`"
                );
                self.notes.push(n);
                ("sra3", "SUBSTITUTE: classical RK4 has no equivalent; sra3's deterministic part is SSP-RK3 (order 3 vs 4); override with `jetsde run --scheme`")
            }
            _ => ("legacy-jetspin", "JETSPIN's Platen scheme, the same method"),
        };
        self.decisions.push(format!("line {line}: integrator {i} -> scheme {name}: {why}"));
        name
    }

    /// The scene text and the notes for the user.
    fn write(mut self) -> Result<(String, Vec<String>)> {
        let inp = self.inp;
        let name = self.opts.name.clone().unwrap_or_else(|| "jetspin-import".into());
        let req = |v: &Option<At<Num>>| v.as_ref().map(|a| (a.v.clone(), src(a))).ok_or_else(|| self.err(None, "internal: missing value"));
        let (a0, a0_src) = req(&inp.nozzle_cross)?;
        let (len, len_src) = req(&inp.initial_length)?;
        let (rho, rho_src) = req(&inp.density_mass)?;
        let (rhoq, rhoq_src) = req(&inp.density_charge)?;
        let (mu, mu_src) = req(&inp.viscosity)?;
        let (g, g_src) = req(&inp.elastic_modulus)?;
        let (h, h_src) = req(&inp.collector_distance)?;
        let (dt, dt_src) = req(&inp.timestep)?;
        let (tend, tend_src) = req(&inp.final_time)?;
        let real_units = inp.units_real.as_ref().is_some_and(|u| u.v);
        let sys_line = inp.system.as_ref().map_or(0, |s| s.line);
        let integ = inp.integrator.as_ref().map_or(0, |i| i.v);

        // Mapping decisions, in the order a reader checks them.
        match self.system {
            1 => self.decisions.push(format!(
                "line {sys_line}: system 1 (JETSPIN's 1-D model) -> a 3-D scene without perturbation and without surface tension: every bead \
                 and the nozzle stay on the x axis and every force is along x, so y and z remain exactly 0 and the equations are the 1-D model's"
            )),
            3 => self.decisions.push(format!("line {sys_line}: system 3 -> the 3-D jet without air: no [air], no drag, lift or noise")),
            _ => self.decisions.push(format!(
                "line {sys_line}: system 4 -> the 3-D jet in air: [air], drag, lift, and the noise with JETSPIN's rule D_v = amplitude * gamma"
            )),
        }
        let scheme = self.scheme();
        match &inp.units_real {
            Some(u) if u.v => self.decisions.push(format!(
                "{}: density charge read in C/L and external potential in V (JETSPIN's `units real`), converted exactly; \
                 JETSPIN itself uses the rounded 2.99792e6 statC/cm3 per C/L, 1.5e-6 relative below the exact factor",
                src(u)
            )),
            _ => self.decisions.push("units: CGS-Gaussian (JETSPIN's default `units cgs`) -> SI: 1 statC = 1/2.99792458e9 C, 1 statV = 299.792458 V, \
                  cm -> m, g/cm3 -> kg/m3, P -> Pa s, dyn/cm -> N/m, g/(cm s2) -> Pa"
                .into()),
        }
        self.decisions.push(format!(
            "conventions: {} (the input does not say which JETSPIN version it was written for; jetspin-1.20 is the release behind the paper; \
             choose with --conventions)",
            self.opts.conventions
        ));
        match &inp.dragvel {
            Some(d) => self.decisions.push(format!(
                "{}: launch velocity override = {}",
                src(d),
                if d.v { "half-drag (manual eq. 2.23)" } else { "nozzle (v = v_s x)" }
            )),
            None => self.decisions.push(
                "dragvel absent: the launch velocity is the convention set's, which is that JETSPIN version's default \
                 (v1.20: half-drag; v1.21: the nozzle velocity)"
                    .into(),
            ),
        }
        let seed = match &inp.seed {
            Some(s) if s.v < 0 => return Err(self.err(Some(s.line), format!("`seed`: value {}: jetsde seeds are zero or positive", s.v))),
            Some(s) => {
                self.decisions.push(format!(
                    "{}: kept as the run seed; jetsde's random streams are its own (not gfortran's), so the nozzle phase and the noise differ \
                     from JETSPIN's for the same seed",
                    src(s)
                ));
                s.v as u64
            }
            None => {
                self.decisions.push("seed absent: 1, JETSPIN's default".into());
                1
            }
        };
        if let Some(y) = &inp.yield_stress {
            self.decisions.push(format!("{}: zero, as the Maxwell law has it", src(y)));
        }
        if let Some(t) = &inp.field_type {
            self.decisions.push(format!("{}: the static field", src(t)));
        }
        if inp.potential.is_none() {
            self.decisions.push("external potential absent: no external field (JETSPIN's default V0 = 0)".into());
        }
        if let Some(c) = &inp.cutoff {
            if self.system == 1 {
                if !self.dropped.iter().any(|d| d.line == c.line) {
                    self.decisions.push(format!(
                        "{}: 1-D Coulomb cutoff >= collector distance: no effect, as no two beads between nozzle and collector are farther apart than h{}",
                        src(c),
                        if inp.removing.as_ref().is_some_and(|r| r.v) { "" } else { " (with `removing no` beads can pass the collector; pairs beyond the cutoff would then interact here but not in JETSPIN)" }
                    ));
                }
            } else {
                self.decisions.push(format!("{}: ignored, as JETSPIN uses `cutoff` only in the 1-D model", src(c)));
            }
        } else if self.system == 1 {
            self.decisions.push(format!(
                "no cutoff: JETSPIN's 1-D default is the collector distance, which no pair between nozzle and collector exceeds{}",
                if inp.removing.as_ref().is_some_and(|r| r.v) { "" } else { " (with `removing no` beads can pass the collector and would feel charges beyond it here)" }
            ));
        }
        if self.system == 1 {
            if let Some(s) = &inp.surface_tension {
                self.decisions.push(format!("{}: ignored, as JETSPIN's 1-D model has no surface tension", src(s)));
            }
            if let Some(p) = inp.perturbation.as_ref().filter(|p| p.v) {
                self.decisions.push(format!("{}: ignored, as the 1-D jet has no transverse motion", src(p)));
            }
        }
        if let Some(k) = inp.kvfluid.as_ref().filter(|k| k.v) {
            self.decisions.push(format!("{}: the Kelvin-Voigt stress law (model.md §4.6)", src(k)));
        }
        for d in &self.dropped {
            self.decisions.push(format!("DROPPED (--drop-unsupported): line {}: {}: {}", d.line, d.text, d.why));
        }
        let on = |v: &Option<At<bool>>| v.as_ref().is_some_and(|a| a.v);
        let mut inert = Vec::new();
        for (feature, line, text) in &inp.params {
            let active = match *feature {
                name if name.starts_with("multiple") => on(&inp.multiple_step),
                name if name.starts_with("dynamic") => on(&inp.refinement),
                _ => false,
            };
            if feature.starts_with("multiple") && inp.multiple_step_converted() {
                continue; // in [forces.coulomb] multiple_step, with its own comment
            }
            // An active feature's parameters can only be here if the feature was dropped.
            inert.push(if active {
                format!("line {line}: {text} (dropped with {feature})")
            } else {
                format!("line {line}: {text} (inert: {feature} is off)")
            });
        }
        let air_on = on(&inp.airdrag);
        for v in [&inp.air_amp, &inp.air_density, &inp.air_viscosity, &inp.air_velocity].into_iter().flatten() {
            if !air_on {
                inert.push(format!("{} (inert: airdrag is off)", src(v)));
            }
        }
        if !self.perturbation_on() {
            for v in [&inp.pert_freq, &inp.pert_ampl].into_iter().flatten() {
                inert.push(format!("{} (inert: the perturbation is off)", src(v)));
            }
        }
        if let Some(p) = &inp.print_time {
            inert.push(format!("{}: JETSPIN's print interval; use `jetsde run --print-every {}`", src(p), f(p.v.value())));
        }
        for (line, text) in &inp.output {
            inert.push(format!("line {line}: {text}"));
        }

        let mut d = Doc::default();
        d.comment(&format!("Imported from the JETSPIN input `{}` by `jetsde import-jetspin`.", clean(&inp.file)));
        d.comment("Each value's comment gives the line and directive it came from.");
        d.comment("Mapping decisions:");
        for x in &self.decisions {
            d.bullet(x);
        }
        if !inert.is_empty() {
            d.comment("Not converted (output, job control, parameters of features that are off or dropped):");
            for x in &inert {
                d.bullet(x);
            }
        }
        d.blank();
        d.kv("version", "1".into(), "");
        d.kv("name", q(&name), "");
        let model = match self.system {
            1 => "the 1-D jet",
            3 => "the 3-D jet without air",
            _ => "the 3-D jet in air",
        };
        d.kv("description", q(&format!("imported from JETSPIN input {name}: system {} ({model}), integrator {integ}", self.system)), "");
        d.kv("conventions", q(&self.opts.conventions), "");
        if let Some(dv) = &inp.dragvel {
            d.blank();
            d.table("convention_overrides");
            d.kv("launch", q(if dv.v { "half-drag" } else { "nozzle" }), &src(dv));
        }

        d.blank();
        d.table("jet");
        d.kv("nozzle_radius_m", f(a0.pow10(-2)), &format!("{a0_src} [cm, a radius]"));
        d.kv("segment_length_m", f(len.pow10(-2)), &format!("{len_src} [cm], one point"));
        d.kv("density_kg_m3", f(rho.pow10(3)), &format!("{rho_src} [g/cm3]"));
        let (rhoq_si, rhoq_unit) = if real_units { (rhoq.pow10(3), "C/L") } else { (rhoq.pow10(6) / STATC_PER_C, "statC/cm3") };
        d.kv("charge_density_c_m3", f(rhoq_si), &format!("{rhoq_src} [{rhoq_unit}]"));
        d.kv("viscosity_pa_s", f(mu.pow10(-1)), &format!("{mu_src} [P]"));
        d.kv("elastic_modulus_pa", f(g.pow10(-1)), &format!("{g_src} [g/(cm s2)]"));
        match (&inp.surface_tension, self.system) {
            (Some(s), 3 | 4) => d.kv("surface_tension_n_m", f(s.v.pow10(-3)), &format!("{} [dyn/cm]", src(s))),
            (Some(_), _) => d.kv("surface_tension_n_m", "0.0".into(), "the 1-D model has none"),
            (None, _) => d.kv("surface_tension_n_m", "0.0".into(), "absent: JETSPIN's default 0"),
        }
        match &inp.nozzle_velocity {
            Some(v) => d.kv("nozzle_velocity_m_s", f(v.v.pow10(-2)), &format!("{} [cm/s]", src(v))),
            None => d.kv("nozzle_velocity_m_s", "0.0".into(), "absent: JETSPIN's default 0"),
        }
        match &inp.nozzle_stress {
            Some(s) => d.kv("nozzle_stress_pa", f(s.v.pow10(-1)), &format!("{} [g/(cm s2)]", src(s))),
            None => d.kv("nozzle_stress_pa", "0.0".into(), "absent: JETSPIN's default 0"),
        }

        d.blank();
        d.table("setup");
        d.kv("collector_distance_m", f(h.pow10(-2)), &format!("{h_src} [cm]"));

        if self.perturbation_on() {
            let (fr, am) = (inp.pert_freq.as_ref(), inp.pert_ampl.as_ref());
            if let (Some(fr), Some(am)) = (fr, am) {
                d.blank();
                d.table("perturbation");
                d.kv("frequency_rad_s", f(fr.v.value()), &format!("{} [rad/s]", src(fr)));
                d.kv("amplitude_m", f(am.v.pow10(-2)), &format!("{} [cm]; phase drawn from the seed", src(am)));
            }
        }

        if self.system == 4 {
            let get = |v: &Option<At<Num>>| v.as_ref().map(|a| (a.v.clone(), src(a)));
            if let (Some((rho_a, rs)), Some((nu, ns))) = (get(&inp.air_density), get(&inp.air_viscosity)) {
                d.blank();
                d.table("air");
                d.kv("density_kg_m3", f(rho_a.pow10(3)), &format!("{rs} [g/cm3]"));
                d.kv("kinematic_viscosity_m2_s", f(nu.pow10(-4)), &format!("{ns} [cm2/s]"));
                match get(&inp.air_velocity) {
                    Some((u, us)) => d.kv("velocity_m_s", f(u.pow10(-2)), &format!("{us} [cm/s] along +x; negative = counterflow")),
                    None => d.kv("velocity_m_s", "0.0".into(), "airvelocity absent: JETSPIN's default 0"),
                }
            }
        }

        d.blank();
        if let Some(gr) = inp.gravity.as_ref().filter(|g| g.v) {
            d.table("forces.gravity");
            d.kv("g_m_s2", f(G_M_S2), &format!("{}: 980.665 cm/s2 along +x (nozzle above collector)", src(gr)));
        }
        if let Some(v0) = &inp.potential {
            d.table("forces.field");
            let (v, unit) = if real_units { (v0.v.value(), "V") } else { (v0.v.value() * V_PER_STATV, "statV") };
            d.kv("potential_v", f(v), &format!("{} [{unit}]", src(v0)));
        }
        d.table("forces.coulomb");
        if let Some(m) = inp.multiple_step.as_ref().filter(|_| inp.multiple_step_converted()) {
            // Checked in `check`: every > 2, cutoff ≥ 0, displacement > 0 (all in cm).
            let every = inp.ms_every.as_ref().map_or(0, |e| e.v);
            let rp = inp.ms_cutoff.as_ref().map_or(0.0, |c| c.v.pow10(-2));
            let disp = inp.ms_displacement.as_ref().map(|d| format!(", max_displacement_m = {}", f(d.v.pow10(-2)))).unwrap_or_default();
            d.kv("multiple_step", format!("{{ every = {every}, primary_cutoff_m = {}{disp} }}", f(rp)), &format!("{} [cutoff and displacement in cm]", src(m)));
        }
        d.table("forces.viscoelastic");
        let kv = inp.kvfluid.as_ref().filter(|k| k.v);
        d.kv("model", q(if kv.is_some() { "kelvin-voigt" } else { "maxwell" }), &kv.map(src).unwrap_or_default());
        if matches!(self.system, 3 | 4) && inp.surface_tension.is_some() {
            d.table("forces.surface_tension");
        }
        if self.system == 4 {
            d.table("forces.drag");
            d.table("forces.lift");
            d.table("forces.noise");
            let amp = inp.air_amp.as_ref().ok_or_else(|| self.err(None, "missing `airdrag amplitude`"))?;
            d.kv("jetspin_amplitude", f(amp.v.value()), &format!("{}: D_v = amplitude * gamma (CGS numbers)", src(amp)));
        }

        d.blank();
        d.table("events");
        let ev = |v: &Option<At<bool>>, kw: &str| match v {
            Some(a) => src(a),
            None => format!("`{kw}` absent: JETSPIN's default no"),
        };
        d.kv("insertion", on(&inp.inserting).to_string(), &ev(&inp.inserting, "inserting"));
        d.kv("collector", on(&inp.removing).to_string(), &ev(&inp.removing, "removing"));

        d.blank();
        d.table("run");
        d.kv("dt_s", f(dt.value()), &format!("{dt_src} [s]"));
        d.kv("until", f(tend.value()), &format!("{tend_src} [s]"));
        d.kv("seed", seed.to_string(), "");
        d.kv("scheme", q(scheme), "");
        if let Some(p) = &inp.print_xyz {
            // JETSPIN's XYZ frames become jetsde's snapshot series (XYZ and VTK).
            d.blank();
            d.table("outputs");
            d.table("outputs.snapshots");
            d.kv("every_s", f(p.v.value()), &format!("{} [s]: JETSPIN's xyz frames", src(p)));
        }
        Ok((d.s, self.notes))
    }
}

/// The scene text being written.
#[derive(Default)]
struct Doc {
    s: String,
}

impl Doc {
    fn push(&mut self, l: &str) {
        self.s.push_str(l);
        self.s.push('\n');
    }

    fn blank(&mut self) {
        self.push("");
    }

    fn comment(&mut self, text: &str) {
        self.push(&format!("# {}", clean(text)));
    }

    /// A bullet, wrapped at about 100 columns.
    fn bullet(&mut self, text: &str) {
        let mut line = String::from("# -");
        for w in clean(text).split_whitespace() {
            if line.len() + 1 + w.len() > 100 && line.len() > 4 {
                self.push(&line);
                line = String::from("#  ");
            }
            line.push(' ');
            line.push_str(w);
        }
        self.push(&line);
    }

    fn table(&mut self, name: &str) {
        self.push(&format!("[{name}]"));
    }

    fn kv(&mut self, key: &str, value: String, note: &str) {
        let kv = format!("{key} = {value}");
        if note.is_empty() {
            self.push(&kv);
        } else {
            self.push(&format!("{kv:<38} # {}", clean(note)));
        }
    }
}
