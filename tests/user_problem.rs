//! A user problem is three facts (issue 19, build point 3): a name, the initial value and
//! horizon, and optionally an exact solution. The catalogue's bookkeeping stays in the
//! catalogue; with an exact solution the strong study adds no reference levels.

use jetsde::catalogue::{StrongReference, Structure, TestProblem};
use jetsde::fnsde::{DiagonalFn, FnSde};
use jetsde::scheme::SchemeName;
use jetsde::sde::{Diffusion, NoiseKind, Sde};
use jetsde::study::{Progress, StrongConfig};

type Drift = fn(f64, &[f64], &mut [f64]);
type Noise = DiagonalFn<fn(f64, usize, f64) -> f64>;

/// SciML's `prob_sde_linear` with α = β = 1: `dX = X dt + X dW`, X₀ = ½, exact
/// `X₀ exp((α − β²/2)t + βW)`. `declared` is the structure it states (a wrong one must be
/// refused).
struct Linear {
    sde: FnSde<Drift, Noise>,
    declared: NoiseKind,
}

fn linear(declared: NoiseKind) -> Linear {
    let drift: Drift = |_t, x, out| out[0] = x[0];
    let b: fn(f64, usize, f64) -> f64 = |_t, _k, x| x;
    Linear { sde: FnSde::new(1, drift, DiagonalFn::new(1, b)), declared }
}

impl Sde for Linear {
    type Diffusion = Noise;
    fn dim(&self) -> usize {
        1
    }
    fn drift(&self, t: f64, x: &[f64], out: &mut [f64]) {
        self.sde.drift(t, x, out)
    }
    fn diffusion(&self) -> &Noise {
        self.sde.diffusion()
    }
}

impl TestProblem for Linear {
    fn name(&self) -> &'static str {
        "prob_sde_linear"
    }
    fn x0(&self) -> Vec<f64> {
        vec![0.5]
    }
    fn t_end(&self) -> f64 {
        1.0
    }
    fn exact(&self, t: f64, w: &[f64], out: &mut [f64]) -> bool {
        out[0] = 0.5 * (0.5 * t + w[0]).exp();
        true
    }
    fn structure(&self) -> Structure {
        Structure { noise: self.declared, linear: true }
    }
}

/// The defaults: the name is the title, no bookkeeping, the reference is the exact solution,
/// the declared noise kind is checked against the diffusion type.
#[test]
fn a_user_problem_needs_only_its_facts() {
    let p = linear(NoiseKind::Diagonal);
    let info = p.info();
    assert_eq!((info.name, info.title, info.label, info.note, info.strong_table), ("prob_sde_linear", "prob_sde_linear", "", None, false));
    assert!(info.default_steps.is_empty());
    assert_eq!(info.reference, StrongReference::Exact);
    assert_eq!(info.structure.noise, p.diffusion().kind());
}

/// With an exact solution the study runs the ladder it is given and nothing else — here the
/// odd 7, 11, 13, 17 — and reports Milstein's order 1 and EM's ½ on it. Tolerance: 600 paths
/// over a factor 2.4 in h give fit SEs of ≈ 0.1; ±0.3 is three of them and separates the two
/// orders. A ladder no tree can hold (odd parts with an lcm above 2^20) is refused naming the
/// user's step counts only, not reference levels (16·23 = 368, 32·23 = 736) the user never gave.
#[test]
fn with_an_exact_solution_any_ladder_is_accepted() {
    let p = linear(NoiseKind::Diagonal);
    let cfg = StrongConfig { bootstrap: 0, ..StrongConfig::new(vec![SchemeName::Em, SchemeName::Milstein], vec![7, 11, 13, 17], 600, 3) };
    let st = jetsde::study::strong::run(&p, &cfg, &Progress::hidden()).unwrap();
    assert_eq!(st.reference, "exact solution on the same path");
    assert!(st.reference_check.is_none());
    let steps: Vec<u64> = st.points.iter().map(|q| q.steps).collect();
    assert_eq!(steps, [7, 11, 13, 17, 7, 11, 13, 17]);
    for (f, want) in st.fits.iter().zip([0.5, 1.0]) {
        eprintln!("{}: {:.3} [{:.3}, {:.3}]", f.scheme, f.order, f.ci_low, f.ci_high);
        assert!((f.order - want).abs() < 0.3, "{}: {} vs {want}", f.scheme, f.order);
    }
    let cfg = StrongConfig::new(vec![SchemeName::Em], vec![7, 11, 13, 17, 19, 23], 10, 3);
    let e = jetsde::study::strong::run(&p, &cfg, &Progress::hidden()).err().unwrap().to_string();
    assert!(e.contains("[7, 11, 13, 17, 19, 23]") && !e.contains("368"), "{e}");
}

/// A declared noise kind that is not the diffusion type's is refused by the studies, naming
/// both (it would pick the wrong expected orders).
#[test]
fn a_wrong_declared_structure_is_refused() {
    let p = linear(NoiseKind::Additive);
    let cfg = StrongConfig::new(vec![SchemeName::Em], vec![8, 16], 10, 1);
    let e = jetsde::study::strong::run(&p, &cfg, &Progress::hidden()).err().unwrap().to_string();
    assert!(e.contains("prob_sde_linear") && e.contains("additive") && e.contains("diagonal"), "{e}");
}

/// Every catalogue problem declares the noise kind of its diffusion type, and keeps its
/// bookkeeping (title, default steps) in the catalogue.
#[test]
fn catalogue_problems_declare_their_diffusion_types_kind() {
    for p in jetsde::study::all_problems() {
        let info = p.info();
        assert_eq!(info.structure.noise, p.noise_kind(), "{}", info.name);
        assert_ne!(info.title, info.name, "{}: catalogue title missing", info.name);
        assert!(info.default_steps.len() >= 2, "{}", info.name);
    }
}
