//! Every noise shape a user brings (issue 19, build point 2), through the public API only:
//! time-dependent additive `B(t)`, scalar noise on a vector state, diagonal (`m = d`), general
//! `d × m`. Shapes are checked when a scheme is built; a mismatch is `Incompatible` naming both
//! shapes; no scheme panics on any shape.

use jetsde::Error;
use jetsde::catalogue::{Structure, TestProblem};
use jetsde::fnsde::{AdditiveFn, DiagonalFn, FnSde, GeneralNoise, ScalarNoise};
use jetsde::scheme::{self, Scheme, SchemeName};
use jetsde::sde::{ConstantNoise, Diffusion, LinearDiagonalNoise, MilsteinCorrection, NoiseKind, Sde};
use jetsde::study::{Progress, StrongConfig};

/// SciML's `prob_sde_additive`: `dX = (β/√(1+t) − X/(2(1+t))) dt + αβ/√(1+t) dW`, α = 0.1,
/// β = 0.5, X₀ = 1 on [0, 1], exact `X = X₀/√(1+t) + β(t + αW)/√(1+t)` (√(1+t)·X is
/// `X₀ + βt + αβW`). Written as time-dependent additive noise.
struct ProbSdeAdditive {
    inner: FnSde<fn(f64, &[f64], &mut [f64]), AdditiveFn<fn(f64, &mut [f64])>>,
}

const ALPHA: f64 = 0.1;
const BETA: f64 = 0.5;

fn additive() -> ProbSdeAdditive {
    let drift: fn(f64, &[f64], &mut [f64]) = |t, x, out| out[0] = BETA / (1.0 + t).sqrt() - x[0] / (2.0 * (1.0 + t));
    let noise: fn(f64, &mut [f64]) = |t, b| b[0] = ALPHA * BETA / (1.0 + t).sqrt();
    ProbSdeAdditive { inner: FnSde::new(1, drift, AdditiveFn::new(1, 1, noise)) }
}

impl Sde for ProbSdeAdditive {
    type Diffusion = AdditiveFn<fn(f64, &mut [f64])>;
    fn dim(&self) -> usize {
        1
    }
    fn drift(&self, t: f64, x: &[f64], out: &mut [f64]) {
        self.inner.drift(t, x, out)
    }
    fn diffusion(&self) -> &Self::Diffusion {
        self.inner.diffusion()
    }
}

impl TestProblem for ProbSdeAdditive {
    fn name(&self) -> &'static str {
        "prob_sde_additive"
    }
    fn x0(&self) -> Vec<f64> {
        vec![1.0]
    }
    fn t_end(&self) -> f64 {
        1.0
    }
    fn exact(&self, t: f64, w: &[f64], out: &mut [f64]) -> bool {
        out[0] = (1.0 + BETA * (t + ALPHA * w[0])) / (1.0 + t).sqrt();
        true
    }
    // The drift is linear in X: strong order 2 expected of the 1.5 schemes.
    fn structure(&self) -> Structure {
        Structure { noise: NoiseKind::Additive, linear: true }
    }
}

/// SRA1, SRA3 and Platen 1.5 reach strong order 2 on `prob_sde_additive` declared as
/// time-dependent additive noise (its drift is linear in X, so the order-1.5 terms vanish);
/// EM shows its additive-noise order 1.
///
/// Tolerance: the fit is WLS over 8…128 steps on 400 paths, fixed seed. The noise is small
/// (αβ = 0.05), so the errors are dominated by the deterministic RK part and the per-level
/// relative SE is a few per cent; ±0.2 around the expected order is several fit SEs and still
/// excludes the order a scheme that froze B(t) at t_n would show (1: the `∂_tB (hΔW − ΔZ)`
/// term would be missing, a local error O(h^{3/2})).
#[test]
fn prob_sde_additive_reaches_order_two_on_sra_as_time_dependent_additive_noise() {
    let p = additive();
    let schemes = vec![SchemeName::Sra1, SchemeName::Sra3, SchemeName::Platen15, SchemeName::Em];
    let cfg = StrongConfig { bootstrap: 0, ..StrongConfig::new(schemes, vec![8, 16, 32, 64, 128], 400, 19) };
    let st = jetsde::study::strong::run(&p, &cfg, &Progress::hidden()).unwrap();
    assert_eq!(st.reference, "exact solution on the same path");
    for f in &st.fits {
        eprintln!("{}: order {:.3} [{:.3}, {:.3}]", f.scheme, f.order, f.ci_low, f.ci_high);
        let want = if f.scheme == "em" { 1.0 } else { 2.0 };
        assert_eq!(f.expected, Some(want), "{}", f.scheme);
        assert!((f.order - want).abs() < 0.2, "{}: order {} [{}, {}], expected {want}", f.scheme, f.order, f.ci_low, f.ci_high);
    }
}

/// The noise of `prob_sde_additive` with its time dependence hidden from the schemes
/// (`time_dependent() = false`): each step then reads `B(t_n)` only, as a constant-noise step
/// would — the control that shows the order test above can fail.
struct Frozen(AdditiveFn<fn(f64, &mut [f64])>);

impl Diffusion for Frozen {
    fn kind(&self) -> NoiseKind {
        NoiseKind::Additive
    }
    fn noise_dim(&self) -> usize {
        1
    }
    fn apply(&self, t: f64, x: &[f64], dw: &[f64], out: &mut [f64]) {
        self.0.apply(t, x, dw, out)
    }
    fn accept<M: Sde<Diffusion = Self>, V: jetsde::sde::NoiseVisitor<M>>(model: &M, visitor: V) -> V::Output {
        visitor.additive(model)
    }
}
impl jetsde::sde::AdditiveNoise for Frozen {
    fn add_column(&self, t: f64, j: usize, scale: f64, out: &mut [f64]) {
        self.0.add_column(t, j, scale, out)
    }
}
impl MilsteinCorrection for Frozen {
    fn add_milstein(&self, _t: f64, _x: &[f64], _dw: &[f64], _h: f64, _out: &mut [f64]) {}
}

struct FrozenProblem(ProbSdeAdditive, Frozen);
impl Sde for FrozenProblem {
    type Diffusion = Frozen;
    fn dim(&self) -> usize {
        1
    }
    fn drift(&self, t: f64, x: &[f64], out: &mut [f64]) {
        self.0.drift(t, x, out)
    }
    fn diffusion(&self) -> &Frozen {
        &self.1
    }
}
impl TestProblem for FrozenProblem {
    fn name(&self) -> &'static str {
        "prob_sde_additive, B frozen"
    }
    fn x0(&self) -> Vec<f64> {
        self.0.x0()
    }
    fn t_end(&self) -> f64 {
        1.0
    }
    fn exact(&self, t: f64, w: &[f64], out: &mut [f64]) -> bool {
        self.0.exact(t, w, out)
    }
    fn structure(&self) -> Structure {
        self.0.structure()
    }
}

/// With `B` frozen at `t_n` in each step SRA1 drops to strong order 1 on the same problem,
/// paths and ladder (the missing `∂_tB (hΔW − ΔZ)` is a local error of O(h^{3/2})).
/// Tolerance as above: the fit is ≈ 1 within a few SEs, and < 1.5 separates it from the
/// time-aware step's 2.
#[test]
fn sra1_with_b_frozen_at_the_step_start_drops_to_order_one() {
    let noise: fn(f64, &mut [f64]) = |t, b| b[0] = ALPHA * BETA / (1.0 + t).sqrt();
    let p = FrozenProblem(additive(), Frozen(AdditiveFn::new(1, 1, noise)));
    let cfg = StrongConfig { bootstrap: 0, ..StrongConfig::new(vec![SchemeName::Sra1], vec![8, 16, 32, 64, 128], 400, 19) };
    let st = jetsde::study::strong::run(&p, &cfg, &Progress::hidden()).unwrap();
    let f = &st.fits[0];
    eprintln!("frozen sra1: order {:.3} [{:.3}, {:.3}]", f.order, f.ci_low, f.ci_high);
    assert!(f.order < 1.5, "frozen-B SRA1 order {}", f.order);
}

/// A direct one-step check that
/// SRA1 reads `B` at `t_n + h` and `B(t_n)` in the `ΔZ` term (methods.md §1.5):
/// `X₁ = X₀ + h[⅓a(X₀) + ⅔a(H₂)] + B(t+h)ΔW − [B(t+h) − B(t)]ΔZ/h`,
/// `H₂ = X₀ + ¾h a(X₀) + (3/2)B(t+h)ΔZ/h`.
#[test]
fn sra1_reads_time_dependent_noise_at_its_stage_times() {
    let p = additive();
    let mut s = scheme::build(&p, SchemeName::Sra1, "prob_sde_additive").unwrap();
    let (t, h, dw, dz) = (0.3, 0.1, 0.2, 0.004);
    let mut x = [0.7];
    s.step(&p, t, h, &mut x, &[dw], &[dz]);
    let a = |t: f64, x: f64| BETA / (1.0 + t).sqrt() - x / (2.0 * (1.0 + t));
    let b = |t: f64| ALPHA * BETA / (1.0 + t).sqrt();
    let h2 = 0.7 + 0.75 * h * a(t, 0.7) + 1.5 * b(t + h) * dz / h;
    let want = 0.7 + h * (a(t, 0.7) / 3.0 + 2.0 * a(t + 0.75 * h, h2) / 3.0) + b(t + h) * dw - (b(t + h) - b(t)) * dz / h;
    assert!((x[0] - want).abs() < 1e-15, "{} vs {want}", x[0]);
    // The estimate is the difference to the EM companion X₀ + h a(X₀) + B(t)ΔW.
    let em = 0.7 + h * a(t, 0.7) + b(t) * dw;
    let e = <dyn Scheme<ProbSdeAdditive>>::error_estimate(s.as_ref()).unwrap()[0];
    assert!((e - (want - em)).abs() < 1e-15, "{e} vs {}", want - em);
}

fn lin2(_t: f64, x: &[f64], out: &mut [f64]) {
    out[0] = -x[0] + 0.2 * x[1];
    out[1] = -0.5 * x[1];
}

/// SciML's "scalar noise" written as diagonal noise with m = 1 on a 2-D state is refused
/// (`Incompatible`, naming m = 1 and d = 2 and what to declare); written as `ScalarNoise` it
/// runs, and both components get the one Wiener increment.
#[test]
fn scalar_noise_declared_diagonal_is_incompatible_and_runs_as_scalar_noise() {
    let wrong = FnSde::new(2, lin2, DiagonalFn::new(1, |_t, _k, x| 0.3 * x));
    for name in SchemeName::EVERY {
        match scheme::build(&wrong, name, "scalar-as-diagonal") {
            Err(Error::Incompatible { reason, problem, .. }) => {
                assert_eq!(problem, "scalar-as-diagonal");
                assert!(reason.contains("m = 1") && reason.contains("d = 2") && reason.contains("ScalarNoise"), "{name}: {reason}");
            }
            Err(e) => panic!("{name}: not Incompatible: {e}"),
            Ok(_) => panic!("{name} built diagonal noise with m = 1 on d = 2"),
        }
    }
    let right = FnSde::new(2, lin2, ScalarNoise::new(2, |_t, x: &[f64], out: &mut [f64]| { out[0] = 0.3 * x[0]; out[1] = 0.1; }));
    let mut s = scheme::build(&right, SchemeName::Em, "scalar").unwrap();
    let mut x = [1.0, 2.0];
    s.step(&right, 0.0, 0.01, &mut x, &[0.5], &[]);
    let want = [1.0 + 0.01 * (-1.0 + 0.4) + 0.3 * 0.5, 2.0 + 0.01 * (-1.0) + 0.1 * 0.5];
    assert!((x[0] - want[0]).abs() < 1e-15 && (x[1] - want[1]).abs() < 1e-15, "{x:?} vs {want:?}");
}

/// A 1×2 non-commutative noise (`b = (x, 1)`: `L¹b² = 0 ≠ L²b¹ = 1`) refuses Milstein and
/// θ-Milstein with a sentence naming Lévy areas and what to use; EM and θ-EM build. Declared
/// commutative, `b = (x, 2x)` (`L¹b² = 2x = L²b¹`), Milstein builds and its finite-difference
/// correction matches the exact one, `½ Σ L^{j1}b^{j2}(ΔW^{j1}ΔW^{j2} − δh)`.
#[test]
fn general_noise_builds_em_and_refuses_non_commutative_milstein() {
    let drift = |_t, x: &[f64], out: &mut [f64]| out[0] = x[0] - x[0] * x[0] * x[0];
    let bistable = FnSde::new(1, drift, GeneralNoise::new(1, 2, |_t, x: &[f64], out: &mut [f64]| { out[0] = 0.3 * x[0]; out[1] = 0.2; }));
    for name in [SchemeName::Milstein, SchemeName::ThetaMilstein(jetsde::scheme::Theta::HALF)] {
        match scheme::build(&bistable, name, "bistable") {
            Err(Error::Incompatible { reason, .. }) => assert!(reason.contains("Lévy") && reason.contains("m = 2") && reason.contains("em"), "{reason}"),
            Err(e) => panic!("{e}"),
            Ok(_) => panic!("{name} built on non-commutative 1×2 noise"),
        }
    }
    for name in [SchemeName::Em, SchemeName::ThetaEm(jetsde::scheme::Theta::ONE), SchemeName::Ssbe] {
        scheme::build(&bistable, name, "bistable").unwrap();
    }
    let g = GeneralNoise::new(1, 2, |_t, x: &[f64], out: &mut [f64]| { out[0] = 0.3 * x[0]; out[1] = 0.6 * x[0]; }).commutative();
    let model = FnSde::new(1, drift, g);
    scheme::build(&model, SchemeName::Milstein, "commutative").unwrap();
    let (x, dw, h) = (1.3, [0.2, -0.1], 0.04);
    let mut c = [0.0];
    model.diffusion().add_milstein(0.0, &[x], &dw, h, &mut c);
    // L^{j1}b^{j2} = b^{j1} ∂b^{j2} = c_{j1} c_{j2} x with c = (0.3, 0.6).
    let cc = [0.3, 0.6];
    let mut want = 0.0;
    for j1 in 0..2 {
        for j2 in 0..2 {
            let delta = if j1 == j2 { h } else { 0.0 };
            want += 0.5 * cc[j1] * cc[j2] * x * (dw[j1] * dw[j2] - delta);
        }
    }
    // Finite differences of a linear b are exact up to round-off (module docs: ~1e-11 relative).
    assert!((c[0] - want).abs() < 1e-10 * want.abs().max(1.0), "{} vs {want}", c[0]);
}

/// `DiagonalFn`'s finite-difference Milstein correction matches the analytic one of
/// `LinearDiagonalNoise` to the documented accuracy (≈ 4e-11 relative).
#[test]
fn diagonal_closures_match_the_linear_diagonal_type() {
    let f = DiagonalFn::new(2, |_t, k, x| [0.4, -0.7][k] * x);
    let l = LinearDiagonalNoise { mu: vec![0.4, -0.7] };
    let (x, dw, h) = ([1.5, -2.0], [0.3, 0.05], 0.01);
    let (mut a, mut b) = ([0.0; 2], [0.0; 2]);
    f.add_milstein(0.0, &x, &dw, h, &mut a);
    l.add_milstein(0.0, &x, &dw, h, &mut b);
    for k in 0..2 {
        assert!((a[k] - b[k]).abs() <= 1e-10 * b[k].abs(), "{k}: {} vs {}", a[k], b[k]);
    }
}

/// A model whose diffusion is declared for another state dimension is refused at build time,
/// naming both shapes.
#[test]
fn a_diffusion_declared_for_another_dimension_is_refused() {
    let m = FnSde::new(2, lin2, GeneralNoise::new(3, 2, |_t, _x: &[f64], _out: &mut [f64]| {}));
    let e = scheme::build(&m, SchemeName::Em, "3x2-on-2").err().unwrap();
    assert!(matches!(e, Error::Incompatible { .. }));
    let s = e.to_string();
    assert!(s.contains("d = 2") && s.contains("3 × 2"), "{s}");
}

/// Build every registered scheme (generic and the jet's own) on every shape; each is `Ok` —
/// and then takes finite steps — or `Incompatible`. Never a panic, never another error.
#[test]
fn every_scheme_on_every_shape_builds_or_refuses() {
    fn try_all<M: Sde + 'static>(model: &M, shape: &str, ran: &mut usize) {
        let mut names: Vec<SchemeName> = SchemeName::EVERY.to_vec();
        for r in jetsde::jet::schemes::ROWS {
            names.push(jetsde::jet::schemes::parse(r.meta.name).unwrap());
        }
        let (d, m) = (model.dim(), model.diffusion().noise_dim());
        for name in names {
            match scheme::build(model, name, shape) {
                Ok(mut s) => {
                    let mut x: Vec<f64> = (0..d).map(|i| 0.5 + 0.1 * i as f64).collect();
                    let h: f64 = 0.01;
                    for n in 0..8 {
                        // Fixed, non-zero increments of the right sizes: this checks shapes and
                        // finiteness, not accuracy.
                        let dw: Vec<f64> = (0..m).map(|j| 0.1 * ((n + j) as f64).sin() * h.sqrt()).collect();
                        let dz: Vec<f64> = if name.meta().needs_dz { dw.iter().map(|w| 0.5 * h * w).collect() } else { Vec::new() };
                        s.step(model, n as f64 * h, h, &mut x, &dw, &dz);
                        assert!(s.take_failure().is_none(), "{name} on {shape} failed a step");
                    }
                    assert!(x.iter().all(|v| v.is_finite()), "{name} on {shape}: {x:?}");
                    *ran += 1;
                }
                Err(Error::Incompatible { reason, .. }) => assert!(!reason.is_empty()),
                Err(e) => panic!("{name} on {shape}: {e}"),
            }
        }
    }
    let mut ran = 0;
    try_all(&FnSde::new(2, lin2, ConstantNoise::from_columns(&[vec![0.1, 0.2]])), "constant 2×1", &mut ran);
    try_all(&FnSde::new(2, lin2, ConstantNoise::none()), "ODE", &mut ran);
    // A row past the state (component 5 of a 2-vector) is refused, never indexed.
    try_all(&FnSde::new(2, lin2, ConstantNoise::on_components(&[0, 5], &[0.1, 0.2])), "constant with row 5 on d = 2", &mut ran);
    try_all(&FnSde::new(2, lin2, AdditiveFn::new(2, 3, |t, b: &mut [f64]| b.iter_mut().enumerate().for_each(|(i, v)| *v = 0.1 * (i as f64 + t)))), "additive B(t) 2×3", &mut ran);
    try_all(&FnSde::new(2, lin2, ScalarNoise::new(2, |_t, x: &[f64], o: &mut [f64]| { o[0] = 0.2 * x[1]; o[1] = 0.1; })), "scalar 2×1", &mut ran);
    try_all(&FnSde::new(2, lin2, DiagonalFn::new(2, |_t, _k, x| 0.2 * x)), "diagonal 2×2", &mut ran);
    try_all(&FnSde::new(2, lin2, DiagonalFn::new(1, |_t, _k, x| 0.2 * x)), "diagonal m = 1 on d = 2", &mut ran);
    try_all(&FnSde::new(2, lin2, DiagonalFn::new(3, |_t, _k, x| 0.2 * x)), "diagonal m = 3 on d = 2", &mut ran);
    let g = |_t, x: &[f64], o: &mut [f64]| { o[0] = 0.1 * x[0]; o[1] = 0.2; o[2] = 0.0; o[3] = 0.1 * x[1]; o[4] = 0.05; o[5] = 0.1 };
    try_all(&FnSde::new(2, lin2, GeneralNoise::new(2, 3, g)), "general 2×3", &mut ran);
    try_all(&FnSde::new(2, lin2, GeneralNoise::new(2, 3, g).commutative()), "general 2×3 declared commutative", &mut ran);
    try_all(&FnSde::new(2, lin2, GeneralNoise::new(3, 2, |_t, _x: &[f64], _o: &mut [f64]| {})), "general 3×2 on d = 2", &mut ran);
    try_all(&FnSde::new(2, lin2, AdditiveFn::new(1, 1, |_t, b: &mut [f64]| b[0] = 1.0)), "additive 1×1 on d = 2", &mut ran);
    // Sanity: most (scheme, shape) pairs that should run did (EM alone runs on 7 shapes).
    assert!(ran >= 40, "only {ran} pairs ran");
}

/// `prob_sde_additive` with β = 0.05 (ten times less drift forcing and noise): the noise
/// αβ = 0.005 is so small that θ-EM's trapezoidal drift error (order 2) dominates its noise
/// error (order 1) down to fine steps.
struct SmallNoise(AdditiveFn<fn(f64, &mut [f64])>);
const BETA_SMALL: f64 = 0.05;
impl Sde for SmallNoise {
    type Diffusion = AdditiveFn<fn(f64, &mut [f64])>;
    fn dim(&self) -> usize {
        1
    }
    fn drift(&self, t: f64, x: &[f64], out: &mut [f64]) {
        out[0] = BETA_SMALL / (1.0 + t).sqrt() - x[0] / (2.0 * (1.0 + t));
    }
    fn diffusion(&self) -> &Self::Diffusion {
        &self.0
    }
}
impl TestProblem for SmallNoise {
    fn name(&self) -> &'static str {
        "prob_sde_additive, beta = 0.05"
    }
    fn x0(&self) -> Vec<f64> {
        vec![1.0]
    }
    fn t_end(&self) -> f64 {
        1.0
    }
    fn exact(&self, t: f64, w: &[f64], out: &mut [f64]) -> bool {
        out[0] = (1.0 + BETA_SMALL * (t + ALPHA * w[0])) / (1.0 + t).sqrt();
        true
    }
}

/// θ-EM (θ = ½) crosses over from slope 2 (drift error) to its additive-noise order 1 on
/// [`SmallNoise`]. A fit through every level of 8…4096 mixes the two; the fit window anchored
/// at the fine end drops the coarse levels, names the crossover, and fits ≈ 1. Tolerance:
/// 400 paths, fixed seed; ±0.2 is several fit SEs here and excludes the mixed slope.
#[test]
fn the_fit_window_detects_theta_ems_crossover() {
    let noise: fn(f64, &mut [f64]) = |t, b| b[0] = ALPHA * BETA_SMALL / (1.0 + t).sqrt();
    let p = SmallNoise(AdditiveFn::new(1, 1, noise));
    let steps = vec![8, 16, 32, 64, 128, 256, 512, 1024, 2048, 4096];
    let cfg = StrongConfig { bootstrap: 200, ..StrongConfig::new(vec![SchemeName::ThetaEm(jetsde::scheme::Theta::HALF)], steps.clone(), 400, 19) };
    let st = jetsde::study::strong::run(&p, &cfg, &Progress::hidden()).unwrap();
    let f = &st.fits[0];
    eprintln!("theta-em: {:.3} [{:.3}, {:.3}] boot [{:?}, {:?}] on {} levels; dropped {:?}", f.order, f.ci_low, f.ci_high, f.boot_low, f.boot_high, f.h_used.len(), f.dropped);
    for q in &st.points {
        eprintln!("  n = {:5}: mean {:.3e}, median {:.3e}", q.steps, q.error, q.median);
    }
    assert!((f.order - 1.0).abs() < 0.2, "{}", f.order);
    assert!(!f.dropped.is_empty() && f.dropped.last().unwrap().contains("crossover"), "{:?}", f.dropped);
    assert_eq!(f.dropped.len() + f.h_used.len(), steps.len());
}

/// Heavy tails are flagged with the path that causes them: EM on a strongly multiplicative
/// GBM (`dX = 2.5 X dW`, exact `exp(−3.125 t + 2.5 W)`) at 4 steps has log-normal-like path
/// errors whose largest exceeds 100 × the median; the additive problem's errors do not.
#[test]
fn heavy_tailed_levels_are_flagged_with_their_path() {
    struct Wild(FnSde<fn(f64, &[f64], &mut [f64]), DiagonalFn<fn(f64, usize, f64) -> f64>>);
    impl Sde for Wild {
        type Diffusion = DiagonalFn<fn(f64, usize, f64) -> f64>;
        fn dim(&self) -> usize {
            1
        }
        fn drift(&self, t: f64, x: &[f64], out: &mut [f64]) {
            self.0.drift(t, x, out)
        }
        fn diffusion(&self) -> &Self::Diffusion {
            self.0.diffusion()
        }
    }
    impl TestProblem for Wild {
        fn name(&self) -> &'static str {
            "wild-gbm"
        }
        fn x0(&self) -> Vec<f64> {
            vec![1.0]
        }
        fn t_end(&self) -> f64 {
            1.0
        }
        fn exact(&self, t: f64, w: &[f64], out: &mut [f64]) -> bool {
            out[0] = (-3.125 * t + 2.5 * w[0]).exp();
            true
        }
    }
    let p = Wild(FnSde::new(1, |_t, _x, out| out[0] = 0.0, DiagonalFn::new(1, |_t, _k, x| 2.5 * x)));
    let cfg = StrongConfig { bootstrap: 0, ..StrongConfig::new(vec![SchemeName::Em], vec![4, 8], 500, 5) };
    let st = jetsde::study::strong::run(&p, &cfg, &Progress::hidden()).unwrap();
    let q = &st.points[0];
    eprintln!("wild: mean {:e} median {:e} q95 {:e} max {:e} at path {}", q.error, q.median, q.q95, q.max, q.max_path);
    assert!(q.heavy_tail && q.max > 100.0 * q.median, "{q:?}");
    assert_eq!(st.errors[0][0][q.max_path], q.max);
    assert!(q.q05 <= q.median && q.median <= q.q95 && q.q95 <= q.max);
    let light = jetsde::study::strong::run(&additive(), &StrongConfig { bootstrap: 0, ..StrongConfig::new(vec![SchemeName::Em], vec![4, 8], 500, 5) }, &Progress::hidden()).unwrap();
    assert!(light.points.iter().all(|q| !q.heavy_tail), "{:?}", light.points);
}
