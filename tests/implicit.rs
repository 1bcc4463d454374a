//! Drift-implicit schemes (θ-EM, θ-Milstein, SSBE, trapezoidal 1.5), BAOAB-J and the
//! stability tools (methods.md §1.6–§1.12, §3.5).
//!
//! Claims, by test:
//! - names: `theta-em[:θ]` parses, prints and serialises round-trip; bad θ is an error;
//! - conformance of the new schemes on every catalogue problem (deterministic, declared noise
//!   kinds, incompatibility errors), declared drift evaluations = real ones, `solve` counts
//!   them, and no allocation in the step loop (faer LU, finite-difference Jacobian, BAOAB-J);
//! - Newton: converges to the implicit equation's root; its failure is `Error::NewtonFailed`
//!   through `solve`, not a panic (no root, singular `I − γJ`, scalar and faer paths);
//! - analytic Jacobians agree with finite differences; kinetic splits sum to the drift; the
//!   exact drag flow is exact;
//! - θ = ½ gives the exact OU stationary variance (exact recursion and Monte Carlo), and
//!   every scheme's measured `V_h/V` matches its closed form;
//! - the closed forms reproduce methods.md's tables;
//! - strong orders with fitted CIs (θ-EM 1 on OU, 0.5 on GBM; θ-Milstein 1 on GBM; SSBE;
//!   trapezoidal 1.5/2; BAOAB-J 1 on the drag Langevin and the tilted drag); weak orders
//!   from the exact recursion;
//! - the MS-stability boundary measured by `jetsde stability` agrees with the analytic one
//!   within the grid resolution for EM and θ-EM, and `E X_n² = (E R²)ⁿ` through `solve`.

use std::sync::atomic::{AtomicUsize, Ordering};

use jetsde::Error;
use jetsde::brownian::{BrownianTree, GridPath, TreeSpec, rng::trajectory_key};
use jetsde::catalogue::{self, TestProblem, drag::DragLangevin, dumbbell::Dumbbell, gbm::Gbm, kubo::Kubo, maxwell::Maxwell, nonlinear::DoubleWell, ou::Ou, tilted::TiltedDrag};
use jetsde::study::Problem;
use jetsde::control::ConstantStep;
use jetsde::observe::{NoObserver, SaveAt};
use jetsde::scheme::{self, SchemeName, Theta};
use jetsde::sde::{ConstantNoise, Diffusion, DriftJacobian, FiniteDifferenceJacobian, KineticSplit, NoiseKind, Sde};
use jetsde::solve::{SolveOptions, Workspace, solve};
use jetsde::study::stability::{self, OuVarianceConfig};
use jetsde::study::{Progress, StrongConfig, fit};
use statrs::distribution::{ContinuousCDF, Normal};

// ---------------------------------------------------------------------------------------------
// Allocation counting, per thread (other tests of this binary run in parallel on other threads).
// ---------------------------------------------------------------------------------------------

mod common;
use common::allocs;

// ---------------------------------------------------------------------------------------------
// Model wrappers
// ---------------------------------------------------------------------------------------------

/// Forwards drift and diffusion only: no Jacobian (finite-difference path) and no kinetic
/// split (BAOAB-J is refused). Counts drift evaluations. Owns the model (the registry builds
/// for `'static` models).
struct Bare<P> {
    inner: P,
    evals: AtomicUsize,
}

impl<P> Bare<P> {
    fn new(inner: P) -> Self {
        Bare { inner, evals: AtomicUsize::new(0) }
    }
}

impl<P: Sde> Sde for Bare<P> {
    type Diffusion = P::Diffusion;
    fn dim(&self) -> usize {
        self.inner.dim()
    }
    fn drift(&self, t: f64, x: &[f64], out: &mut [f64]) {
        self.evals.fetch_add(1, Ordering::Relaxed);
        self.inner.drift(t, x, out)
    }
    fn diffusion(&self) -> &P::Diffusion {
        self.inner.diffusion()
    }
}

/// Forwards every capability; counts drift and conservative-force evaluations together.
struct Caps<P> {
    inner: P,
    evals: AtomicUsize,
}

impl<P: Sde> Sde for Caps<P> {
    type Diffusion = P::Diffusion;
    fn dim(&self) -> usize {
        self.inner.dim()
    }
    fn drift(&self, t: f64, x: &[f64], out: &mut [f64]) {
        self.evals.fetch_add(1, Ordering::Relaxed);
        self.inner.drift(t, x, out)
    }
    fn diffusion(&self) -> &P::Diffusion {
        self.inner.diffusion()
    }
    fn jacobian(&self) -> Option<&dyn DriftJacobian> {
        self.inner.jacobian()
    }
    fn kinetic(&self) -> Option<&dyn KineticSplit> {
        self.inner.kinetic().map(|_| self as &dyn KineticSplit)
    }
}

impl<P: Sde> KineticSplit for Caps<P> {
    fn conservative(&self, t: f64, x: &[f64], out: &mut [f64]) {
        self.evals.fetch_add(1, Ordering::Relaxed);
        self.inner.kinetic().unwrap().conservative(t, x, out)
    }
    fn advect(&self, t: f64, s: f64, x: &mut [f64]) {
        self.inner.kinetic().unwrap().advect(t, s, x)
    }
    fn dissipate(&self, t: f64, s: f64, x: &mut [f64]) {
        self.inner.kinetic().unwrap().dissipate(t, s, x)
    }
}

// ---------------------------------------------------------------------------------------------
// Names
// ---------------------------------------------------------------------------------------------

#[test]
fn theta_names_round_trip() {
    assert_eq!(SchemeName::parse("theta-em").unwrap(), SchemeName::ThetaEm(Theta::HALF));
    assert_eq!(SchemeName::parse(" theta-em:1.0 ").unwrap(), SchemeName::ThetaEm(Theta::ONE));
    assert_eq!(SchemeName::parse("theta-em:1").unwrap().to_string(), "theta-em:1");
    assert_eq!(SchemeName::parse("theta-milstein:0.75").unwrap().to_string(), "theta-milstein:0.75");
    assert_eq!(SchemeName::parse("theta-em:0.5").unwrap().to_string(), "theta-em");
    assert_eq!(SchemeName::parse("theta-milstein:0.75").unwrap().theta(), Some(0.75));
    for s in SchemeName::EVERY {
        assert_eq!(SchemeName::parse(&s.to_string()).unwrap(), s, "{s}");
        assert_eq!(serde_json::to_value(s).unwrap(), serde_json::Value::String(s.to_string()));
    }
    // The explicit names serialise as before (kebab-case strings).
    assert_eq!(serde_json::to_string(&SchemeName::HeunWeak2).unwrap(), "\"heun-weak2\"");
    for bad in ["theta-em:2", "theta-em:-0.1", "theta-em:abc", "theta-em:nan", "ssbe:1", "em:0.5"] {
        let e = SchemeName::parse(bad).unwrap_err();
        assert!(matches!(e, Error::Invalid { .. }), "{bad}: {e}");
    }
    let e = SchemeName::parse("backward-euler").unwrap_err().to_string();
    for s in SchemeName::EVERY {
        assert!(e.contains(s.as_str()), "{e}");
    }
}

// ---------------------------------------------------------------------------------------------
// Conformance of the new schemes
// ---------------------------------------------------------------------------------------------

/// Every implicit/splitting scheme × every catalogue problem: runs deterministically or
/// refuses with an `Incompatible` error naming both (never a panic), consistently with its
/// declared noise kinds (only BAOAB-J and trapezoidal 1.5 refuse, on non-additive resp.
/// general noise, and θ-Milstein on general noise with m > 1, of which the catalogue has none).
#[test]
fn implicit_matrix_runs_deterministically_or_refuses() {
    let mut ran = 0;
    let mut no_split_refusals = 0;
    for p in jetsde::study::all_problems() {
        let info = p.info();
        let kind = p.noise_kind();
        for s in SchemeName::IMPLICIT {
            let declared = s.meta().noise.contains(&kind);
            match p.check_scheme(s) {
                Ok(()) => {
                    assert!(declared, "{s} runs on {} but does not declare {kind:?}", info.name);
                    let (a, st) = p.run_one(s, 64, 7, 3).unwrap();
                    let (b, _) = p.run_one(s, 64, 7, 3).unwrap();
                    assert_eq!(a, b, "{s} on {} is not deterministic", info.name);
                    assert_eq!(st.accepted, 64);
                    assert!(a.iter().all(|v| v.is_finite()), "{s} on {}: {a:?}", info.name);
                    let (c, _) = p.run_one(s, 64, 7, 4).unwrap();
                    if kind != NoiseKind::None {
                        assert_ne!(a, c, "{s} on {}", info.name);
                    } else {
                        assert_eq!(a, c, "{s} on the ODE {}", info.name);
                    }
                    ran += 1;
                }
                Err(Error::Incompatible { scheme, problem, reason }) => {
                    assert_eq!(scheme, s.to_string());
                    assert_eq!(problem, info.name);
                    // BAOAB-J also needs a kinetic split, which a declared noise kind does
                    // not promise: it refuses additive problems without one, by name.
                    let no_split = s == SchemeName::BaoabJ && reason.contains("kinetic");
                    no_split_refusals += no_split as usize;
                    assert!(!declared || no_split, "{s} refuses {} despite declaring {kind:?}: {reason}", info.name);
                }
                Err(e) => panic!("unexpected error for {s} on {}: {e}", info.name),
            }
        }
    }
    // 13 problems × 7 schemes, minus BAOAB-J on the 3 non-additive ones and on the additive
    // ones without a kinetic split (maxwell, double well), trapezoidal on kubo.
    assert_eq!(no_split_refusals, 2, "BAOAB-J refusals for want of a split");
    assert_eq!(ran, 13 * 7 - 3 - no_split_refusals - 1);
}

/// θ-Milstein is θ-EM bit for bit on additive noise (its correction vanishes), and differs on
/// multiplicative noise; θ-EM with θ = 0 is EM up to the order of the additions (1e-14).
#[test]
fn theta_identities() {
    let probs: Vec<Box<dyn Problem>> = vec![Box::new(Ou::standard()), Box::new(Dumbbell::standard()), Box::new(TiltedDrag::three_beads())];
    for p in &probs {
        for (em, mil) in [(SchemeName::ThetaEm(Theta::HALF), SchemeName::ThetaMilstein(Theta::HALF)), (SchemeName::ThetaEm(Theta::ONE), SchemeName::ThetaMilstein(Theta::ONE))] {
            let (a, _) = p.run_one(em, 50, 11, 2).unwrap();
            let (b, _) = p.run_one(mil, 50, 11, 2).unwrap();
            assert_eq!(a, b, "{}", p.info().name);
        }
    }
    let g = Gbm::strong_set();
    let (a, _) = g.run_one(SchemeName::ThetaEm(Theta::HALF), 50, 11, 0).unwrap();
    let (b, _) = g.run_one(SchemeName::ThetaMilstein(Theta::HALF), 50, 11, 0).unwrap();
    assert_ne!(a, b);
    let zero = SchemeName::ThetaEm(Theta::new(0.0).unwrap());
    for p in [&Gbm::strong_set() as &dyn Problem, &Kubo::standard(), &TiltedDrag::three_beads()] {
        let (a, _) = p.run_one(zero, 64, 3, 1).unwrap();
        let (b, _) = p.run_one(SchemeName::Em, 64, 3, 1).unwrap();
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() <= 1e-14 * (1.0 + y.abs()), "{}: {x} vs {y}", p.info().name);
        }
    }
}

/// The evaluations a scheme reports for its last step are the ones it made: on the bare
/// models (finite-difference Jacobian: `d` more per Newton iteration; BAOAB-J's fallback)
/// and with every capability (analytic Jacobian; BAOAB-J counts conservative-force
/// evaluations, two on a first step and one when the next step continues it). `solve`'s
/// counter is the sum over the run.
#[test]
fn declared_drift_evaluations_are_the_real_ones() {
    fn check<P: TestProblem + Clone>(p: &P) {
        let m = p.diffusion().noise_dim();
        let dw = vec![0.01; m];
        let dz = vec![0.001; m];
        for s in SchemeName::IMPLICIT {
            let bare = Bare::new(p.clone());
            if let Ok(mut sch) = scheme::build(&bare, s, "bare") {
                let mut x = p.x0();
                sch.step(&bare, 0.0, 0.01, &mut x, &dw, &dz);
                assert_eq!(bare.evals.load(Ordering::Relaxed), sch.drift_evals_per_step(), "{s} bare on {}", p.info().name);
            }
            let caps = Caps { inner: p.clone(), evals: AtomicUsize::new(0) };
            if let Ok(mut sch) = scheme::build(&caps, s, "caps") {
                let mut x = p.x0();
                for k in 0..3 {
                    caps.evals.store(0, Ordering::Relaxed);
                    sch.step(&caps, 0.01 * k as f64, 0.01, &mut x, &dw, &dz);
                    let n = caps.evals.load(Ordering::Relaxed);
                    assert_eq!(n, sch.drift_evals_per_step(), "{s} on {} step {k}", p.info().name);
                    if s == SchemeName::BaoabJ && p.kinetic().is_some() {
                        assert_eq!(n, if k == 0 { 2 } else { 1 }, "BAOAB-J FSAL on {}", p.info().name);
                    }
                }
                // A linear drift: two Newton iterations, one drift evaluation each.
                if p.info().structure.linear && matches!(s, SchemeName::Ssbe | SchemeName::ThetaEm(Theta::ONE)) {
                    assert_eq!(sch.drift_evals_per_step(), 2, "{s} on {}", p.info().name);
                }
            }
        }
    }
    check(&Ou::standard());
    check(&Gbm::strong_set());
    check(&Kubo::standard());
    check(&Maxwell::oscillatory());
    check(&TiltedDrag::three_beads());
    check(&DragLangevin::kink());
    check(&DoubleWell::standard());
    check(&Dumbbell::standard());

    // solve() sums the per-step counts.
    let p = DoubleWell::standard();
    let bare = Bare::new(p.clone());
    // BAOAB-J is refused on a model without a kinetic split (never a silent other algorithm).
    match scheme::build(&bare, SchemeName::BaoabJ, "bare") {
        Err(Error::Incompatible { reason, .. }) => assert!(reason.contains("kinetic"), "{reason}"),
        Err(e) => panic!("unexpected error {e}"),
        Ok(_) => panic!("baoab-j built on a model without a kinetic split"),
    }
    for s in [SchemeName::ThetaEm(Theta::HALF), SchemeName::Trapezoidal15] {
        bare.evals.store(0, Ordering::Relaxed);
        let mut sch = scheme::build(&bare, s, "bare").unwrap();
        let mut path = GridPath::new(0.0, 1.0 / 64.0, trajectory_key(1, 0), &[0]).unwrap();
        let mut x = p.x0();
        let st = solve(&bare, sch.as_mut(), &mut path, &mut ConstantStep::new(1.0 / 64.0), &mut NoObserver, &mut Workspace::for_model(&p), &mut x, 0.0, 1.0, SolveOptions::default()).unwrap();
        assert_eq!(st.drift_evals, bare.evals.load(Ordering::Relaxed) as u64, "{s}");
    }
}

/// No allocation in the step loop: Newton buffers, the faer LU (`d = 2` and `d = 12`) and its
/// `MemBuffer`, the finite-difference Jacobian and BAOAB-J's caches are built with the scheme.
/// Counted on this thread only.
#[test]
fn implicit_step_loop_does_not_allocate() {
    fn check<M: Sde + 'static>(p: &M, x0: &[f64], t_end: f64, label: &str) {
        let n = 500u64;
        let keys: Vec<u64> = (0..p.diffusion().noise_dim()).map(|j| p.noise_key(j)).collect();
        for s in SchemeName::IMPLICIT {
            let Ok(mut sch) = scheme::build(p, s, label) else { continue };
            let spec = TreeSpec::for_step_counts(0.0, t_end, &[n], 0).unwrap();
            let mut path = BrownianTree::new(spec, trajectory_key(1, 0), &keys).unwrap();
            let mut ws = Workspace::for_model(p);
            let mut obs = SaveAt::new(vec![t_end / 2.0, t_end], p.dim());
            let mut ctl = ConstantStep::new(t_end / n as f64);
            let mut x = x0.to_vec();
            let before = allocs();
            let st = solve(p, sch.as_mut(), &mut path, &mut ctl, &mut obs, &mut ws, &mut x, 0.0, t_end, SolveOptions::default()).unwrap();
            let after = allocs();
            assert_eq!(st.accepted, n);
            assert_eq!(after - before, 0, "{s} on {label}: {} allocations in the step loop", after - before);
        }
    }
    let t3 = TiltedDrag::three_beads();
    check(&t3, &t3.x0(), 1.0, "tilted-drag-3");
    check(&Bare::new(t3.clone()), &t3.x0(), 1.0, "tilted-drag-3 (finite differences, no split)");
    let k = Kubo::standard();
    check(&k, &k.x0(), 1.0, "kubo");
    check(&Bare::new(k.clone()), &k.x0(), 1.0, "kubo (finite differences)");
    let g = Gbm::strong_set();
    check(&g, &g.x0(), 1.0, "gbm");
    let d = DragLangevin::kink();
    check(&d, &d.x0(), 1.0, "drag-langevin");
    let m = Maxwell::oscillatory();
    check(&m, &m.x0(), m.t_end, "maxwell");
}

// ---------------------------------------------------------------------------------------------
// Newton
// ---------------------------------------------------------------------------------------------

/// The Newton iterate solves the implicit equation: for θ-EM on the double well (nonlinear,
/// analytic Jacobian) and on its Jacobian-free wrapper, `|Y − c − θh a(Y)| ≤ 1e-10` (the
/// increment tolerance rtol = 1e-10 bounds the residual at the root's scale, |Y| ≈ 1), and
/// the finite-difference path agrees with the analytic one to 1e-9.
#[test]
fn newton_solves_the_stage_equation() {
    let p = DoubleWell::standard();
    let bare = Bare::new(p.clone());
    let (h, theta) = (0.3, 0.7);
    let name = SchemeName::ThetaEm(Theta::new(theta).unwrap());
    for x0 in [-1.7, -0.2, 0.5, 1.3, 2.5] {
        for dw in [-0.4, 0.0, 0.9] {
            let a = |x: f64| x - x * x * x;
            let c = x0 + (1.0 - theta) * h * a(x0) + p.sigma * dw;
            let mut y = [x0];
            let mut s = scheme::build(&p, name, "dw").unwrap();
            s.step(&p, 0.0, h, &mut y, &[dw], &[]);
            assert!(s.take_failure().is_none());
            let r = y[0] - c - theta * h * a(y[0]);
            assert!(r.abs() <= 1e-10, "x0 = {x0}, dw = {dw}: residual {r}");
            let mut yf = [x0];
            let mut sf = scheme::build(&bare, name, "dw").unwrap();
            sf.step(&bare, 0.0, h, &mut yf, &[dw], &[]);
            assert!((yf[0] - y[0]).abs() <= 1e-9, "{} vs {}", yf[0], y[0]);
        }
    }
}

/// `dX = (X² + 1) dt`: the θ = 1 stage equation `Y = c + h(Y² + 1)` has no real root for
/// `h = 1, c = 0` (discriminant `1 − 4h(h + c) < 0`).
struct NoRoot(ConstantNoise);
impl Sde for NoRoot {
    type Diffusion = ConstantNoise;
    fn dim(&self) -> usize {
        1
    }
    fn drift(&self, _t: f64, x: &[f64], out: &mut [f64]) {
        out[0] = x[0] * x[0] + 1.0;
    }
    fn diffusion(&self) -> &ConstantNoise {
        &self.0
    }
}

/// `dX = 2X dt` in `d` dimensions: `I − γJ = 0` for `γ = ½` (θ-EM at θ = ½ and h = 1, and
/// trapezoidal 1.5), a singular Newton matrix; `d = 2` takes the faer LU path.
struct Singular(usize, ConstantNoise);
impl Sde for Singular {
    type Diffusion = ConstantNoise;
    fn dim(&self) -> usize {
        self.0
    }
    fn drift(&self, _t: f64, x: &[f64], out: &mut [f64]) {
        for (o, v) in out.iter_mut().zip(x) {
            *o = 2.0 * v;
        }
    }
    fn diffusion(&self) -> &ConstantNoise {
        &self.1
    }
}

fn solve_once<M: Sde + 'static>(m: &M, s: SchemeName, x: &mut [f64]) -> jetsde::Result<jetsde::solve::SolveStats> {
    let mut sch = scheme::build(m, s, "newton-test")?;
    let keys: Vec<u64> = (0..m.diffusion().noise_dim()).map(|j| m.noise_key(j)).collect();
    let mut path = GridPath::new(0.0, 1.0, trajectory_key(1, 0), &keys)?;
    solve(m, sch.as_mut(), &mut path, &mut ConstantStep::new(1.0), &mut NoObserver, &mut Workspace::for_model(m), x, 0.0, 3.0, SolveOptions::default())
}

/// Newton failure is the `NewtonFailed` error through `solve` — never a panic — with the time
/// and step of the failed step, the iteration count and the residual; the state is left at
/// the start of that step.
#[test]
fn newton_failure_is_an_error_not_a_panic() {
    let m = NoRoot(ConstantNoise::none());
    for s in [SchemeName::ThetaEm(Theta::ONE), SchemeName::ThetaMilstein(Theta::ONE), SchemeName::Ssbe] {
        let mut x = [0.0];
        match solve_once(&m, s, &mut x) {
            Err(Error::NewtonFailed { scheme, t, h, iterations, residual }) => {
                assert_eq!(scheme, s.as_str());
                assert_eq!((t, h), (0.0, 1.0));
                assert_eq!(iterations, 20, "the default iteration limit");
                assert!(residual.is_finite() && residual > 0.5, "no root: |F| stays ≥ 3/4, got {residual}");
                assert_eq!(x, [0.0], "state left at the start of the failed step");
                let msg = Error::NewtonFailed { scheme, t, h, iterations, residual }.to_string();
                assert!(msg.contains("Newton") && msg.contains(s.as_str()), "{msg}");
            }
            other => panic!("{s}: expected NewtonFailed, got {other:?}"),
        }
    }
    for d in [1, 2] {
        let m = Singular(d, ConstantNoise::none());
        for s in [SchemeName::ThetaEm(Theta::HALF), SchemeName::Trapezoidal15] {
            let mut x = vec![1.0; d];
            match solve_once(&m, s, &mut x) {
                Err(Error::NewtonFailed { iterations, .. }) => assert_eq!(iterations, 1, "{s}, d = {d}: fails at the first solve"),
                other => panic!("{s}, d = {d}: expected NewtonFailed, got {other:?}"),
            }
        }
    }
    // With noise as well (the increment enters c; still no root near c = ±0.1).
    let mut x = [0.0];
    let noisy = NoRoot(ConstantNoise::on_components(&[0], &[0.1]));
    assert!(matches!(solve_once(&noisy, SchemeName::ThetaEm(Theta::ONE), &mut x), Err(Error::NewtonFailed { .. })));
}

// ---------------------------------------------------------------------------------------------
// Model capabilities
// ---------------------------------------------------------------------------------------------

/// Every analytic Jacobian of the catalogue equals the forward-difference one to 1e-6
/// (relative to `1 + |J|`; the difference step's truncation error is `O(√ε‖a''‖)`) at states
/// away from the drag kink.
#[test]
fn analytic_jacobians_match_finite_differences() {
    let mut checked = 0;
    fn check<P: Sde>(p: &P, x: &[f64]) -> bool {
        let Some(j) = p.jacobian() else { return false };
        let d = p.dim();
        let mut ja = vec![0.0; d * d];
        j.drift_jacobian(0.3, x, &mut ja);
        let mut a = vec![0.0; d];
        p.drift(0.3, x, &mut a);
        let mut jf = vec![0.0; d * d];
        FiniteDifferenceJacobian::new(d).eval(p, 0.3, x, &a, &mut jf);
        for (u, v) in ja.iter().zip(&jf) {
            assert!((u - v).abs() <= 1e-6 * (1.0 + u.abs()), "{u} vs {v}");
        }
        true
    }
    let t3 = TiltedDrag::three_beads();
    let x12: Vec<f64> = (0..12).map(|i| (i as f64 * 0.7).sin()).collect();
    for ok in [
        check(&Ou::standard(), &[0.4]),
        check(&Ou::stiff(), &[0.4]),
        check(&catalogue::ou::OuBeads::new(2), &[0.1, -0.2, 0.3, 0.4, 0.5, -0.6]),
        check(&Gbm::strong_set(), &[1.2]),
        check(&Kubo::standard(), &[0.3, -0.8]),
        check(&Maxwell::oscillatory(), &[10.0]),
        check(&DoubleWell::standard(), &[0.7]),
        check(&DragLangevin::kink(), &[-0.8]),
        check(&DragLangevin::stationary(), &[1.9]),
        check(&Dumbbell::standard(), &[0.1, 0.2, 0.3]),
        check(&t3, &x12),
        check(&TiltedDrag::standard(), &x12[..4]),
    ] {
        assert!(ok);
        checked += 1;
    }
    assert_eq!(checked, 12);
}

/// Each kinetic split generates the drift: `a = conservative + ∂_s advect|₀ + ∂_s dissipate|₀`,
/// checked by forward differences in `s` (s = 1e-7: truncation `O(s)`, tolerance 1e-5
/// relative); and `conservative` does not depend on what B and D change.
#[test]
fn kinetic_splits_sum_to_the_drift() {
    fn check<P: Sde>(p: &P, x: &[f64]) {
        let k = p.kinetic().expect("split");
        let d = p.dim();
        let s = 1e-7;
        let mut a = vec![0.0; d];
        p.drift(0.2, x, &mut a);
        let mut c = vec![0.0; d];
        k.conservative(0.2, x, &mut c);
        let mut xa = x.to_vec();
        k.advect(0.2, s, &mut xa);
        let mut xd = x.to_vec();
        k.dissipate(0.2, s, &mut xd);
        for i in 0..d {
            let g = c[i] + (xa[i] - x[i]) / s + (xd[i] - x[i]) / s;
            assert!((g - a[i]).abs() <= 1e-5 * (1.0 + a[i].abs()), "component {i}: {g} vs {a_i}", a_i = a[i]);
        }
        // Changing the velocities through D must leave the conservative part unchanged.
        let mut xd = x.to_vec();
        k.dissipate(0.2, 0.5, &mut xd);
        let mut c2 = vec![0.0; d];
        k.conservative(0.2, &xd, &mut c2);
        assert_eq!(c, c2);
    }
    check(&Ou::standard(), &[0.3]);
    check(&catalogue::ou::OuBeads::new(2), &[0.1, -0.2, 0.3, 0.4, 0.5, -0.6]);
    check(&DragLangevin::kink(), &[-0.7]);
    check(&DragLangevin::stationary(), &[1.3]);
    check(&Dumbbell::standard(), &[0.1, 0.2, 0.3]);
    let x12: Vec<f64> = (0..12).map(|i| (i as f64 * 0.7).sin()).collect();
    check(&TiltedDrag::three_beads(), &x12);
}

/// The exact drag flow (BAOAB-J's D step, methods.md T5): it is a flow
/// (`φ_{s+r} = φ_r ∘ φ_s` to 1e-14), keeps `v = 0` and the sign, and matches RK4 on
/// `v' = −γ|v|^{0.19}v` with 10⁵ steps over s = 2 (RK4 error ~1e-18 there) to 1e-12.
#[test]
fn drag_flow_is_exact() {
    let p = DragLangevin::kink();
    for v0 in [-3.0, -0.01, 0.2, 5.0] {
        let a = p.drag_flow(p.drag_flow(v0, 0.7), 1.3);
        let b = p.drag_flow(v0, 2.0);
        assert!((a - b).abs() <= 1e-14 * b.abs().max(1e-300), "{a} vs {b}");
        assert_eq!(a.signum(), v0.signum());
        let f = |v: f64| -p.gamma * v.abs().powf(0.19) * v;
        let (mut v, n) = (v0, 100_000);
        let h = 2.0 / n as f64;
        for _ in 0..n {
            let k1 = f(v);
            let k2 = f(v + 0.5 * h * k1);
            let k3 = f(v + 0.5 * h * k2);
            let k4 = f(v + h * k3);
            v += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        }
        assert!((v - b).abs() <= 1e-12 * v0.abs(), "v0 = {v0}: RK4 {v} vs exact {b}");
    }
    assert_eq!(p.drag_flow(0.0, 1.0), 0.0);
}

// ---------------------------------------------------------------------------------------------
// Closed forms against methods.md
// ---------------------------------------------------------------------------------------------

/// Largest `h|λ|` with `E R² < 1` on the ray `μ² = q|λ|` (`y = ±√(q·h|λ|)`), by bisection on
/// `[0, 10]`; ∞ if stable at 10.
fn ms_limit(s: SchemeName, q: f64, sign: f64) -> f64 {
    let er2 = |hl: f64| stability::ms_second_moment(s, -hl, sign * (q * hl).sqrt()).unwrap();
    if er2(10.0) < 1.0 {
        return f64::INFINITY;
    }
    let (mut lo, mut hi) = (1e-9, 10.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if er2(mid) < 1.0 { lo = mid } else { hi = mid }
    }
    lo
}

/// The MS formulas reproduce methods.md §1.4.3's tables (to their 3 decimals) and T3's
/// `E R²` values; the OU ratios reproduce the T1 table (to its rounding, half a unit of the
/// last printed digit) and T2's stiff values.
#[test]
fn closed_forms_reproduce_the_spec_tables() {
    let em = SchemeName::Em;
    // T3: λ = −3, μ² = 3: EM at h = 1/4 and 1/2.
    assert!((stability::ms_second_moment(em, -0.75, 0.75f64.sqrt()).unwrap() - 0.8125).abs() < 1e-12);
    assert!((stability::ms_second_moment(em, -1.5, 1.5f64.sqrt()).unwrap() - 1.75).abs() < 1e-12);
    // Largest stable h|λ| on μ² = q|λ| (§1.4.3 table).
    let table = [
        (0.5, [1.5, 1.333, 1.548, 1.357]),
        (1.0, [1.0, 0.667, 1.178, 0.840]),
        (1.5, [0.5, 0.235, 0.744, 0.471]),
        (1.9, [0.1, 0.036, 0.264, 0.184]),
    ];
    for (q, want) in table {
        let got = [ms_limit(em, q, 1.0), ms_limit(SchemeName::Milstein, q, 1.0), ms_limit(SchemeName::Platen15, q, 1.0), ms_limit(SchemeName::Platen15, q, -1.0)];
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() <= 5e-4 + 1e-9, "q = {q}: {got:?} vs {want:?}");
        }
        for s in [SchemeName::ThetaEm(Theta::HALF), SchemeName::ThetaEm(Theta::ONE), SchemeName::Ssbe] {
            assert_eq!(ms_limit(s, q, 1.0), f64::INFINITY, "{s} is MS-stable for every h when 2λ + μ² < 0");
        }
    }
    // Higham-type case λ = −3, μ = ±√3 (q = 1): largest stable h (h|λ| = 3h).
    let h = |s, sign| ms_limit(s, 1.0, sign) / 3.0;
    assert!((h(em, 1.0) - 1.0 / 3.0).abs() < 1e-9);
    assert!((h(SchemeName::Milstein, 1.0) - 2.0 / 9.0).abs() < 1e-9);
    assert!((h(SchemeName::Platen15, 1.0) - 0.393).abs() < 5e-4 && (h(SchemeName::Platen15, -1.0) - 0.280).abs() < 5e-4);
    assert!((h(SchemeName::Trapezoidal15, 1.0) - 0.905).abs() < 5e-4 && (h(SchemeName::Trapezoidal15, -1.0) - 0.425).abs() < 5e-4);
    assert_eq!(h(SchemeName::ThetaMilstein(Theta::ONE), 1.0), f64::INFINITY);
    // T1 table of V_h/V.
    let xs = [-0.1, -0.5, -1.0, -1.9];
    let rows: [(SchemeName, [f64; 4], f64); 6] = [
        (em, [1.0526, 1.3333, 2.0, 20.0], 5e-5),
        (SchemeName::Platen15, [0.99830, 0.95726, 0.8889, 6.369], 5e-4),
        (SchemeName::Sra3, [0.99664, 0.91866, 0.75, 1.2220], 5e-5),
        (SchemeName::ThetaEm(Theta::ONE), [0.9524, 0.8, 0.6667, 0.5128], 5e-5),
        (SchemeName::Ssbe, [1.1524, 1.8, 2.6667, 4.3128], 5e-5),
        (SchemeName::Trapezoidal15, [1.00083, 1.0208, 1.0833, 1.3008], 5e-5),
    ];
    for (s, want, tol) in rows {
        for (x, w) in xs.iter().zip(want) {
            let r = stability::ou_ratio(s, *x);
            assert!((r - w).abs() <= tol.max(5e-6 * w), "{s} at x = {x}: {r} vs {w}");
        }
    }
    for x in [-0.1, -1.0, -1000.0] {
        assert_eq!(stability::ou_ratio(SchemeName::ThetaEm(Theta::HALF), x), 1.0);
    }
    // T2 at x = −1000.
    assert!((stability::ou_ratio(SchemeName::ThetaEm(Theta::ONE), -1000.0) - 0.002).abs() < 5e-6);
    assert!((stability::ou_ratio(SchemeName::Ssbe, -1000.0) - 2000.0).abs() < 1.0);
    assert!((stability::ou_ratio(SchemeName::Trapezoidal15, -1000.0) - 83_334.0).abs() < 1.0);
    assert_eq!(stability::ou_ratio(em, -3.0), f64::INFINITY);
}

// ---------------------------------------------------------------------------------------------
// OU stationary variance
// ---------------------------------------------------------------------------------------------

/// Stationary second moment of `scheme` on OU(λ, σ) at `x = λh` from its exact moment
/// recursion (no Monte Carlo), started at 0 and run for `n` steps with `R^{2n} < e^{−60}`.
fn exact_stationary_ratio(s: SchemeName, lambda: f64, sigma: f64, x: f64) -> f64 {
    let r = stability::deterministic_factor(s, x);
    let n = ((60.0 / (1.0 - r * r)).ceil() as u64).max(10);
    let h = x / lambda;
    let p = Ou::new("ou-stationary", lambda, sigma, 0.0, h * n as f64);
    let pts = p.weak_exact(s, &[n]).unwrap().unwrap();
    let v = pts.iter().find(|q| q.target == "E[x0^2]").unwrap().value;
    v / (-sigma * sigma / (2.0 * lambda))
}

/// θ = ½ gives the exact OU stationary variance at every step size, on T1 and on the stiff
/// T2 (x down to −1000), from the scheme's own step through the exact moment recursion
/// (tolerance 1e-9: the recursion's round-off over up to 10⁴ steps); and every implicit or
/// splitting scheme's recursion gives its closed form (same tolerance).
#[test]
fn theta_half_gives_the_exact_ou_stationary_variance() {
    for (lambda, sigma) in [(-1.0, 1.0), (-1e6, 1e3)] {
        for x in [-0.1, -1.0, -10.0, -1000.0] {
            for s in [SchemeName::ThetaEm(Theta::HALF), SchemeName::ThetaMilstein(Theta::HALF)] {
                let r = exact_stationary_ratio(s, lambda, sigma, x);
                assert!((r - 1.0).abs() < 1e-9, "{s}, λ = {lambda}, x = {x}: V_h/V = {r}");
            }
            for s in SchemeName::IMPLICIT {
                let r = exact_stationary_ratio(s, lambda, sigma, x);
                let want = stability::ou_ratio(s, x);
                assert!((r - want).abs() <= 1e-9 * want.max(1e-300) + 1e-300, "{s}, λ = {lambda}, x = {x}: {r} vs {want}");
            }
        }
    }
}

/// Monte Carlo through the solve loop (`jetsde stability`'s OU study, 32 chains): every
/// scheme's measured `V_h/V` on T2 agrees with its closed form, θ = ½ included (ratio 1), and
/// explicit schemes beyond their stability limit are detected as diverged. Tolerance: 4.5
/// standard errors of the chain means (Student t with 31 d.o.f.: false alarm ≈ 1e-4 per
/// point, ≈ 5e-3 over the 52 points); the intervals are also at most ±6 % wide.
#[test]
fn ou_variance_measured_matches_closed_forms() {
    let mut cfg = OuVarianceConfig::standard(SchemeName::EVERY.to_vec(), 2026);
    cfg.lambda_h = vec![-0.5, -1.9, -10.0, -1000.0];
    cfg.chains = 32;
    cfg.rel_se = 0.015;
    let pts = stability::ou_variance(&cfg, &Progress::hidden()).unwrap();
    assert_eq!(pts.len(), SchemeName::EVERY.len() * 4);
    let t31 = 2.0395; // t_{0.975, 31}
    for p in &pts {
        if p.ratio_analytic.is_infinite() {
            assert!(p.diverged, "{} at {} must blow up: {p:?}", p.scheme, p.lambda_h);
            continue;
        }
        assert!(!p.diverged, "{p:?}");
        let se = (p.ci_high - p.ci_low) / (2.0 * t31);
        println!("{:<18} x = {:>7}: measured {:.5} ± {:.5}, analytic {:.5}", p.scheme, p.lambda_h, p.ratio_measured, se, p.ratio_analytic);
        if p.ratio_analytic == 0.0 {
            // BAOAB-J at x = −1000: e^{−500} underflows; the chains are exactly 0.
            assert_eq!(p.ratio_measured, 0.0);
            continue;
        }
        assert!((p.ratio_measured - p.ratio_analytic).abs() <= 4.5 * se, "{p:?}");
        assert!(se * t31 <= 0.06 * p.ratio_analytic, "interval too wide: {p:?}");
    }
}

// ---------------------------------------------------------------------------------------------
// Strong and weak orders
// ---------------------------------------------------------------------------------------------

/// Strong orders with fitted CIs on the default ladders (the machinery of
/// tests/strong_order.rs): θ-EM 1 on OU and 0.5 on GBM (diagonal multiplicative noise: θ-EM is
/// an Euler scheme), θ-Milstein 1 on GBM, SSBE 1 / 0.5, trapezoidal 1.5 on the double well and
/// GBM and 2 on linear additive problems, BAOAB-J 1 on the drag Langevin (F = 0, v₀ = 0:
/// many kink crossings) and on the tilted drag. Acceptance as in tests/strong_order.rs:
/// `|p̂ − p| ≤ z·se` with the Bonferroni `z` over all rows, and the 95 % half-width ≤ 0.15
/// (1000 paths: per-level relative SE 1–3 %). GBM runs on h = 1/64 … 1/2048 instead of its
/// default 1/16 … 1/512: with λ = 2 > 0 the θ = 1 schemes approach order 0.5 from above
/// (measured local slopes 0.82, 0.64, 0.67 between h = 1/16, 1/32, 1/64, 1/128), which biases
/// a fit that includes the coarse levels.
#[test]
fn strong_orders_of_the_implicit_schemes() {
    let te = SchemeName::ThetaEm(Theta::HALF);
    let te1 = SchemeName::ThetaEm(Theta::ONE);
    let tm = SchemeName::ThetaMilstein(Theta::HALF);
    let tm1 = SchemeName::ThetaMilstein(Theta::ONE);
    let (ss, tr, bj) = (SchemeName::Ssbe, SchemeName::Trapezoidal15, SchemeName::BaoabJ);
    let cases: Vec<(&str, Vec<SchemeName>)> = vec![
        ("ou", vec![te, te1, ss, tr, bj]),
        ("gbm", vec![te, te1, tm, tm1, ss, tr]),
        ("double-well", vec![te, te1, ss, tr]),
        ("drag-langevin", vec![te1, bj]),
        ("tilted-drag", vec![te, tr, bj]),
    ];
    let k: usize = cases.iter().map(|c| c.1.len()).sum();
    let z = Normal::standard().inverse_cdf(1.0 - 0.05 / (2.0 * k as f64));
    let mut failures = Vec::new();
    for (name, schemes) in cases {
        let p = jetsde::study::problem(name).unwrap();
        let info = p.info();
        let steps = if name == "gbm" { vec![64, 128, 256, 512, 1024, 2048] } else { info.default_steps.to_vec() };
        let cfg = StrongConfig::new(schemes, steps, 1000, 2026);
        let st = p.strong(&cfg, &Progress::hidden()).unwrap();
        if let Some(rc) = &st.reference_check {
            assert!(rc.passed, "{name}: {rc:?}");
        }
        for f in &st.fits {
            let want = f.expected.unwrap();
            let half = 0.5 * (f.ci_high - f.ci_low);
            let ok = (f.order - want).abs() <= z * f.se && half <= 0.15;
            println!("{name:<14} {:<16} p = {:.3} [{:.3}, {:.3}] expected {want}{}", f.scheme, f.order, f.ci_low, f.ci_high, if ok { "" } else { "  <-- FAIL" });
            if !ok {
                failures.push(format!("{name} {}: {:.3} ± {:.3} vs {want}", f.scheme, f.order, half));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Weak orders from the exact moment recursion (no Monte Carlo) on OU, the dumbbell and the
/// tilted drag: θ-EM/θ-Milstein 2 at θ = ½ and 1 at θ = 1, SSBE 1, trapezoidal 1.5 and
/// BAOAB-J 2 (as declared in their metadata). Tolerance ±0.15 on the OLS slope over
/// h = T/32 … T/512, as in tests/weak.rs (it absorbs the approach to the asymptotic regime).
#[test]
fn weak_orders_from_the_exact_recursion() {
    for name in ["ou", "dumbbell", "tilted-drag"] {
        let p = jetsde::study::problem(name).unwrap();
        let steps = [32u64, 64, 128, 256, 512];
        for s in SchemeName::IMPLICIT {
            let pts = p.weak_exact(s, &steps).unwrap().expect("linear problem");
            let sel: Vec<_> = pts.iter().filter(|q| q.target == "E[x0^2]").collect();
            let h: Vec<f64> = sel.iter().map(|q| q.h).collect();
            let e: Vec<f64> = sel.iter().map(|q| q.error).collect();
            let slope = fit::ols_slope(&h, &e);
            let want = s.meta().weak_additive.unwrap();
            println!("{name} {s}: weak slope {slope:.3} (want {want})");
            assert!((slope - want).abs() <= 0.15, "{name} {s}: {slope} vs {want}");
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Mean-square stability
// ---------------------------------------------------------------------------------------------

/// `E X_n² = (E R²)ⁿ` through the full solve loop (grid paths, 2·10⁵ trajectories, n = 5
/// steps) at three points on each side of EM's boundary on the ray μ² = |λ| (boundary at
/// h|λ| = 1), and for θ-EM at points where EM is unstable: the Monte-Carlo second moment
/// matches the prediction within 4.5 standard errors and decays or grows as predicted
/// (methods.md §3.5.1). Five steps, not fifty: the n-step estimator's relative variance grows
/// like `(E R⁴/(E R²)²)ⁿ` (≈ 250 here), so fifty steps would need ~10²⁴ paths.
#[test]
fn ms_second_moment_through_solve() {
    let n = 5u64;
    let theta = SchemeName::ThetaEm(Theta::HALF);
    let cases = [
        (SchemeName::Em, 0.6),
        (SchemeName::Em, 0.8),
        (SchemeName::Em, 0.9),
        (SchemeName::Em, 1.1),
        (SchemeName::Em, 1.25),
        (SchemeName::Em, 1.5),
        (theta, 1.5),
        (theta, 3.0),
        (SchemeName::ThetaEm(Theta::ONE), 3.0),
    ];
    for (s, hl) in cases {
        let (x, y2) = (-hl, hl);
        let er2 = stability::ms_second_moment(s, x, y2.sqrt()).unwrap();
        let want = er2.powi(n as i32);
        let (m, se) = stability::second_moment_after(s, x, y2, n, 200_000, 77).unwrap();
        println!("{s} h|λ| = {hl}: E R² = {er2:.4}, E X_5² = {m:.4} ± {se:.4} (predicted {want:.4})");
        assert!((m - want).abs() <= 4.5 * se, "{s} at h|λ| = {hl}: {m} ± {se} vs {want}");
        assert_eq!(m < 1.0, er2 < 1.0, "{s} at h|λ| = {hl}");
    }
}

fn read_csv(path: &std::path::Path) -> (Vec<String>, Vec<Vec<String>>) {
    let s = std::fs::read_to_string(path).unwrap();
    let mut lines = s.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    (header, lines.map(|l| l.split(',').map(String::from).collect()).collect())
}

/// `jetsde stability` on a small grid writes the documented files; the CSV has the required
/// columns, booleans spelled true/false, one row per grid point with λ < 0; and the measured
/// MS boundary of EM, θ-EM (θ = ½) and θ-EM (θ = 1) agrees with the analytic one within the
/// grid resolution: a grid point may disagree only if one of its four neighbours lies on the
/// other side of the analytic boundary. (On this grid none disagree; the rule is what the
/// resolution allows, independent of the seed.)
#[test]
fn stability_command_boundary_agrees() {
    let dir = std::env::temp_dir().join(format!("jetsde-stability-{}", std::process::id()));
    let (nx, ny) = (16usize, 14usize);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_jetsde"))
        .args(["stability", "--nx", &nx.to_string(), "--ny", &ny.to_string(), "--samples", "1000", "--ou-lambda-h=-0.5,-10", "--chains", "4", "--max-steps", "4000", "--seed", "5", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let (h, rows) = read_csv(&dir.join("ms_region.csv"));
    assert_eq!(&h[..5], &["scheme", "lambda_h", "mu2_h", "measured_stable", "analytic_stable"]);
    let col = |n: &str| h.iter().position(|c| c == n).unwrap();
    let (cs, cx, cy, cm, ca) = (col("scheme"), col("lambda_h"), col("mu2_h"), col("measured_stable"), col("analytic_stable"));
    // The schemes for multiplicative noise on the full grid, the additive-only ones on the
    // μ = 0 row.
    let multiplicative = SchemeName::EVERY.iter().filter(|s| stability::ms_applies(**s)).count();
    assert_eq!(rows.len(), multiplicative * nx * ny + (SchemeName::EVERY.len() - multiplicative) * nx);
    for r in &rows {
        assert!(r[cm] == "true" || r[cm] == "false");
        assert!(r[ca] == "true" || r[ca] == "false");
        assert!(r[cx].parse::<f64>().unwrap() < 0.0);
    }
    for s in SchemeName::EVERY {
        let f = dir.join(format!("ms_region_{}.svg", s.to_string().replace(':', "_")));
        assert!(std::fs::read_to_string(&f).unwrap().starts_with("<svg"), "{}", f.display());
    }
    for scheme in ["em", "theta-em", "theta-em:1"] {
        let pts: Vec<&Vec<String>> = rows.iter().filter(|r| r[cs] == scheme).collect();
        assert_eq!(pts.len(), nx * ny);
        let mut xs: Vec<f64> = pts.iter().map(|r| r[cx].parse().unwrap()).collect();
        let mut ys: Vec<f64> = pts.iter().map(|r| r[cy].parse().unwrap()).collect();
        for v in [&mut xs, &mut ys] {
            v.sort_by(|a, b| a.total_cmp(b));
            v.dedup();
        }
        let idx = |v: &[f64], a: f64| v.iter().position(|&b| b == a).unwrap();
        let mut analytic = vec![vec![false; ys.len()]; xs.len()];
        let mut measured = analytic.clone();
        for r in &pts {
            let (i, j) = (idx(&xs, r[cx].parse().unwrap()), idx(&ys, r[cy].parse().unwrap()));
            analytic[i][j] = r[ca] == "true";
            measured[i][j] = r[cm] == "true";
        }
        let stable = analytic.iter().flatten().filter(|v| **v).count();
        assert!(stable > 0 && stable < nx * ny, "{scheme}: the grid must straddle the boundary");
        let mut mismatches = 0;
        for i in 0..xs.len() {
            for j in 0..ys.len() {
                if measured[i][j] != analytic[i][j] {
                    mismatches += 1;
                    let nb = [(i.wrapping_sub(1), j), (i + 1, j), (i, j.wrapping_sub(1)), (i, j + 1)];
                    let adjacent = nb.iter().any(|&(a, b)| a < xs.len() && b < ys.len() && analytic[a][b] != analytic[i][j]);
                    assert!(adjacent, "{scheme}: measured ≠ analytic at λh = {}, μ²h = {} away from the boundary", xs[i], ys[j]);
                }
            }
        }
        println!("{scheme}: {stable} analytic-stable points, {mismatches} mismatches");
    }
    let (h, rows) = read_csv(&dir.join("ou_variance.csv"));
    assert_eq!(&h[..6], &["scheme", "lambda_h", "ratio_measured", "ci_low", "ci_high", "ratio_analytic"]);
    assert_eq!(rows.len(), SchemeName::EVERY.len() * 2);
    assert!(std::fs::read_to_string(dir.join("ou_variance.svg")).unwrap().starts_with("<svg"));
    let meta: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("meta.json")).unwrap()).unwrap();
    assert_eq!(meta["command"], "stability");
    assert_eq!(meta["ms_region"]["seed"], 5);
    let _ = std::fs::remove_dir_all(&dir);
}
