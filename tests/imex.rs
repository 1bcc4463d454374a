//! IMEX-θ for the jet (methods.md §1.8) and BAOAB-J's jet split (§1.11): reduction to the
//! explicit base step, consistency, the dissipative block's energy, the straight-jet system,
//! the exact stationary covariance at θ = ½, block Thomas against faer, no allocation per
//! step, stability on the paper's case II at large steps; the split's generators, the exact
//! exponential stress update and the exact drag flow.
//!
//! Run: `cargo test --release --test imex -- --nocapture` (about 10 s on two cores).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use jetsde::brownian::rng::KeyedRng;
use jetsde::jet::imex::{BlockCholesky, BlockTridiag, FaerCholesky, ImexSolver, ImexTheta};
use jetsde::jet::model::{JetModel, drag_flow_speed, maxwell_exponential};
use jetsde::jet::params::DragLaw;
use jetsde::jet::run::{self, RunConfig, Stop};
use jetsde::jet::scene::{NoiseTable, Scene, StressModel, ViscoelasticTable};
use jetsde::scheme::{Scheme, SchemeName, Theta};
use jetsde::sde::{Diffusion, Sde};
use nalgebra::{Matrix3, Vector3};

mod jet_states;
use jet_states::bent_state;

// Allocations are counted per thread, so the other tests running in parallel do not count.
struct Counting;
thread_local! {
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(p, l, n) }
    }
}
#[global_allocator]
static A: Counting = Counting;

fn scene(name: &str) -> Scene {
    Scene::load(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/scenes").join(name)).unwrap()
}

fn cfg(scheme: SchemeName, dt: f64, until: f64, seed: u64) -> RunConfig {
    RunConfig { scheme, dt, stop: Stop::Time(until), seed, trajectory: 0, print_every: until, ..Default::default() }
}

fn imex(theta: f64, solver: ImexSolver) -> SchemeName {
    jetsde::jet::schemes::imex(Theta::new(theta).unwrap(), solver)
}

/// Case II with only the named force tables (nozzle still perturbed unless `still`).
fn only(terms: &[&str], still: bool) -> Scene {
    let mut sc = scene("paper-case-2.toml");
    if still {
        sc.spec.perturbation = None;
        sc.material.nozzle_velocity = 0.0;
    }
    let f = &mut sc.spec.forces;
    let keep = |t: &str| terms.contains(&t);
    if !keep("gravity") { f.gravity = None; }
    if !keep("field") { f.field = None; }
    if !keep("coulomb") { f.coulomb = None; }
    if !keep("viscoelastic") { f.viscoelastic = None; }
    if !keep("surface_tension") { f.surface_tension = None; }
    if !keep("drag") { f.drag = None; }
    if !keep("lift") { f.lift = None; }
    if !keep("noise") { f.noise = None; }
    sc
}

/// Standard normal increments `√h N(0,1)` for the model's noise columns.
fn increments(model: &JetModel, h: f64, seed: u64) -> Vec<f64> {
    let mut rng = KeyedRng::new(seed);
    (0..model.diffusion().noise_dim()).map(|_| h.sqrt() * rng.normal()).collect()
}

/// The noise coefficient of each velocity row (0 without noise and for frozen beads).
fn noise_rows(model: &JetModel) -> Vec<f64> {
    let n = model.n();
    let mut b = vec![0.0; 3 * n];
    let d = model.diffusion();
    for j in 0..d.noise_dim() {
        for (row, v) in d.column(j) {
            b[row - 3 * n] += v;
        }
    }
    b
}

fn step(model: &JetModel, theta: f64, solver: ImexSolver, t: f64, h: f64, x: &mut [f64], dw: &[f64]) -> ImexTheta {
    let mut s = ImexTheta::new(model, theta, solver).unwrap();
    s.step(model, t, h, x, dw, &[]);
    assert!(s.take_failure().is_none());
    s
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

// ---------------------------------------------------------------------------------------------
// Names and refusals
// ---------------------------------------------------------------------------------------------

/// `imex[:θ]` and `imex-faer[:θ]` parse with θ = 1 by default; θ outside [½, 1], Kelvin–Voigt
/// and the imposed stretch are clear errors (no panic).
#[test]
fn names_and_refusals() {
    assert_eq!(jetsde::jet::schemes::parse("imex").unwrap(), imex(1.0, ImexSolver::BlockThomas));
    assert_eq!(jetsde::jet::schemes::parse("imex:0.5").unwrap(), imex(0.5, ImexSolver::BlockThomas));
    assert_eq!(jetsde::jet::schemes::parse(" imex-faer:0.75 ").unwrap(), imex(0.75, ImexSolver::Faer));
    assert_eq!(jetsde::jet::schemes::parse("imex-faer").unwrap().as_str(), "imex-faer");
    for bad in ["imex:0.3", "imex:1.5", "imex:x"] {
        let e = jetsde::jet::schemes::parse(bad).unwrap_err().to_string();
        assert!(e.contains("θ of scheme `imex`") && e.contains("[0.5, 1]"), "{bad}: {e}");
    }
    for name in ["imex", "imex:0.5", "imex-faer:0.75", "legacy-jetspin", "baoab-j", "theta-em:1"] {
        // `theta-em` is refused on the jet, but its spelling is SchemeName's.
        if let Ok(s) = jetsde::jet::schemes::parse(name) {
            assert_eq!(s.to_string(), name, "Display reads back");
        }
    }
    let e = jetsde::jet::schemes::parse("imexx").unwrap_err().to_string();
    assert!(e.contains("imex[:θ]"), "{e}");
    // Kelvin–Voigt (allowed only without noise by the scene) is refused by the scheme.
    let mut kv = scene("no-air-jet.toml");
    kv.spec.forces.viscoelastic = Some(ViscoelasticTable { model: StressModel::KelvinVoigt });
    let e = run::run(&kv, &cfg(imex(1.0, ImexSolver::BlockThomas), 1e-6, 1e-5, 1), None, &|_| {}).unwrap_err().to_string();
    assert!(e.contains("Kelvin–Voigt") && e.contains("Maxwell"), "{e}");
    let e = run::run(&scene("maxwell-stretch.toml"), &cfg(imex(1.0, ImexSolver::Faer), 1e-5, 1e-4, 1), None, &|_| {}).unwrap_err().to_string();
    assert!(e.contains("imposed stretch"), "{e}");
    let (m, _) = JetModel::with_beads(&scene("paper-case-2.toml"), 1, 0, 3).unwrap();
    assert!(ImexTheta::new(&m, 0.49, ImexSolver::BlockThomas).is_err());
}

// ---------------------------------------------------------------------------------------------
// The step itself
// ---------------------------------------------------------------------------------------------

/// Without the viscoelastic table `S = M` and IMEX-θ is its explicit base step: Euler–Maruyama
/// in v, `v' = v + h a(X_n) + bΔW`, the θ-weighted position update `r' = r + h(θv' + (1−θ)v)`,
/// σ unchanged; frozen beads keep their state bit for bit. Tolerance: the solve computes
/// `(m(v + ha) + m bΔW)/m`, a few roundings of `v'` — 8 ulp of the summands' size.
#[test]
fn without_viscoelastic_imex_is_the_explicit_base_step() {
    let sc = only(&["gravity", "field", "coulomb", "surface_tension", "drag", "lift", "noise"], false);
    let (mut m, mut x0) = JetModel::with_beads(&sc, 1, 0, 7).unwrap();
    bent_state(&m, &mut x0);
    m.beads.frozen[6] = true;
    m.rebuild_noise();
    let n = m.n();
    let (t, h) = (3e-4, 1e-5);
    let dw = increments(&m, h, 11);
    let b = noise_rows(&m);
    let mut a = vec![0.0; 7 * n];
    m.drift(t, &x0, &mut a);
    for theta in [1.0, 0.7] {
        for solver in [ImexSolver::BlockThomas, ImexSolver::Faer] {
            let mut x = x0.clone();
            step(&m, theta, solver, t, h, &mut x, &dw);
            for k in 0..n {
                for c in 0..3 {
                    let (ir, iv) = (3 * k + c, 3 * n + 3 * k + c);
                    if m.beads.frozen[k] {
                        assert_eq!((x[ir].to_bits(), x[iv].to_bits()), (x0[ir].to_bits(), x0[iv].to_bits()));
                        continue;
                    }
                    let noise = b[3 * k + c] * dw[3 * k + c];
                    let v = x0[iv] + h * a[iv] + noise;
                    let tol = 8.0 * f64::EPSILON * (x0[iv].abs() + (h * a[iv]).abs() + noise.abs());
                    assert!((x[iv] - v).abs() <= tol, "θ = {theta}: v[{iv}] = {} vs {v}", x[iv]);
                    let r = x0[ir] + h * (theta * v + (1.0 - theta) * x0[iv]);
                    assert!((x[ir] - r).abs() <= 4.0 * f64::EPSILON * x0[ir].abs() + h * tol, "r[{ir}]");
                }
            }
            assert_eq!(&x[6 * n..], &x0[6 * n..], "σ unchanged");
        }
    }
}

/// With every term of case II, a frozen bead and the nozzle moving: `(x₁ − x₀)/h → a(x₀)` at
/// first order (noise off), i.e. the step integrates the model's drift. The error ratio
/// over a factor 4 in h is 4 ± 0.5, and the error is small at h = 1e-10.
#[test]
fn step_is_consistent_with_the_drift() {
    let mut sc = scene("paper-case-2.toml");
    sc.spec.forces.noise = None;
    let (mut m, mut x0) = JetModel::with_beads(&sc, 1, 0, 6).unwrap();
    bent_state(&m, &mut x0);
    m.beads.frozen[5] = true;
    m.rebuild_noise();
    let n = m.n();
    let t = 2e-4;
    let mut a = vec![0.0; 7 * n];
    m.drift(t, &x0, &mut a);
    for theta in [1.0, 0.5] {
        let err = |h: f64| {
            let mut x = x0.clone();
            step(&m, theta, ImexSolver::BlockThomas, t, h, &mut x, &[]);
            // Relative to each block's scale (positions, velocities, stresses).
            let mut e = 0.0f64;
            for (lo, hi) in [(0, 3 * n), (3 * n, 6 * n), (6 * n, 7 * n)] {
                let scale = max_abs(&a[lo..hi]);
                for i in lo..hi {
                    e = e.max(((x[i] - x0[i]) / h - a[i]).abs() / scale);
                }
            }
            e
        };
        let (e1, e2) = (err(4e-10), err(1e-10));
        eprintln!("consistency θ = {theta}: error {e1:e} at h = 4e-10, {e2:e} at 1e-10, ratio {}", e1 / e2);
        // The O(h) coefficient is largest in the position rows, `θh a/v` relative: ~2e6 s⁻¹.
        assert!(e2 < 1e-3 && (e1 / e2 - 4.0).abs() < 0.5, "θ = {theta}: {e1:e}, {e2:e}");
    }
}

/// Deterministic orders on a fixed bead set (case II without noise, a bent, moving 6-bead
/// chain with the nozzle circling, 2e-4 s): IMEX-θ is first order at θ = 1 and at θ = ½ (the
/// geometry is lagged and the explicit part is Euler), BAOAB-J with the jet's split second
/// order (Strang composition of exact or second-order sub-flows; this checks the split's
/// time conventions, the nozzle point's slip velocity in A and D's midpoint nozzle time).
/// Error against the same scheme at h/64, max over the state relative to each block's size;
/// observed order over h = 4e-6 → 1e-6 within 0.15 of the claim.
#[test]
fn deterministic_orders_on_a_fixed_jet() {
    let mut sc = scene("paper-case-2.toml");
    sc.spec.forces.noise = None;
    let (m, mut x0) = JetModel::with_beads(&sc, 1, 0, 6).unwrap();
    bent_state(&m, &mut x0);
    let n = m.n();
    let t_end = 2e-4;
    let solve = |name: &str, h: f64| -> Vec<f64> {
        let mut s: Box<dyn Scheme<JetModel>> = match name {
            "baoab-j" => jetsde::scheme::build(&m, SchemeName::BaoabJ, "jet").unwrap(),
            "imex" => Box::new(ImexTheta::new(&m, 1.0, ImexSolver::BlockThomas).unwrap()),
            _ => Box::new(ImexTheta::new(&m, 0.5, ImexSolver::BlockThomas).unwrap()),
        };
        let mut x = x0.clone();
        let steps = (t_end / h).round() as usize;
        let mut t = 0.0;
        for _ in 0..steps {
            s.step(&m, t, h, &mut x, &[], &[]);
            t += h;
        }
        x
    };
    for (name, order) in [("imex", 1.0), ("imex:0.5", 1.0), ("baoab-j", 2.0)] {
        let hs = [4e-6, 2e-6, 1e-6];
        let reference = solve(name, hs[2] / 64.0);
        let errs: Vec<f64> = hs
            .iter()
            .map(|&h| {
                let x = solve(name, h);
                let mut e = 0.0f64;
                for (lo, hi) in [(0, 3 * n), (3 * n, 6 * n), (6 * n, 7 * n)] {
                    let scale = max_abs(&reference[lo..hi]);
                    for i in lo..hi {
                        e = e.max((x[i] - reference[i]).abs() / scale);
                    }
                }
                e
            })
            .collect();
        let p = (errs[0] / errs[2]).log2() / 2.0;
        eprintln!("{name}: errors {errs:?}, observed order {p:.3}");
        assert!((p - order).abs() < 0.15, "{name}: order {p}");
    }
}

/// The dissipative block (methods.md §5.3): with only the viscoelastic term, the nozzle at
/// rest and no noise, `E = ½Σ m v² + Σ V σ²/(2G)` does not depend on the geometry and the
/// frozen-geometry block is dissipative in that norm, so every θ ≥ ½ step has `E' ≤ E`
/// whatever h (`E' − E = −h·Σ Vσ̄²/μ·(…) + (½ − θ)h²|Jσ̄|²`, ≤ 0). Checked step by step at
/// h up to 1e-3 s (h/τ = 2.5, hω₀ ≈ 12), to round-off (1e-13 relative).
#[test]
fn viscoelastic_energy_never_increases() {
    let sc = only(&["viscoelastic"], true);
    let (m, mut x0) = JetModel::with_beads(&sc, 1, 0, 8).unwrap();
    bent_state(&m, &mut x0);
    let n = m.n();
    let (mass, vol, g) = (m.derived.mass, m.derived.volume, m.material.elastic_modulus);
    let energy = |x: &[f64]| -> f64 {
        let kin: f64 = x[3 * n..6 * n].iter().map(|v| 0.5 * mass * v * v).sum();
        let el: f64 = x[6 * n..].iter().map(|s| vol * s * s / (2.0 * g)).sum();
        kin + el
    };
    for theta in [0.5, 0.75, 1.0] {
        for h in [1e-5, 1e-4, 1e-3] {
            let mut x = x0.clone();
            let mut s = ImexTheta::new(&m, theta, ImexSolver::BlockThomas).unwrap();
            let e0 = energy(&x);
            let mut e = e0;
            for i in 0..200 {
                s.step(&m, i as f64 * h, h, &mut x, &[], &[]);
                let e1 = energy(&x);
                assert!(e1 <= e * (1.0 + 1e-13), "θ = {theta}, h = {h}: step {i}: E {e} -> {e1}");
                e = e1;
            }
            assert!(e < 0.99 * e0, "θ = {theta}, h = {h}: the block dissipates ({e0} -> {e})");
        }
    }
}

/// Tension-only stress (`σ → max(σ, 0)` in the force): the active set is lagged — an element
/// with `σ^n ≤ 0` has no implicit part in the step (straight 3-bead chain, σ₁ < 0: S's x block
/// has only element 2's `cκ₂`), its stress still evolves, and the step stays consistent with
/// the clipped drift (`(x₁ − x₀)/h → a` at first order). Case II under `jetspin-1.21`
/// (tension-only with air) runs at 1e-5 s.
#[test]
fn tension_only_lags_the_active_set() {
    use jetsde::jet::params::TensionOnly;
    let mut sc = only(&["viscoelastic", "gravity"], true);
    sc.conventions.tension_only = TensionOnly::Always;
    let (m, mut x0) = JetModel::with_beads(&sc, 1, 0, 3).unwrap();
    assert!(m.tension_only());
    x0[9..18].copy_from_slice(&[0.2, 0.0, 0.0, 0.3, 0.01, 0.0, 0.5, 0.0, -0.02]);
    x0[18..21].copy_from_slice(&[-50.0, 80.0, 10.0]);
    let (h, theta) = (1e-5, 1.0);
    let mut x = x0.clone();
    let s = step(&m, theta, ImexSolver::BlockThomas, 0.0, h, &mut x, &[]);
    let (g, tau, vol, mass) = (m.material.elastic_modulus, m.derived.tau, m.derived.volume, m.derived.mass);
    let c = theta * theta * h * h / (1.0 + theta * h / tau);
    let kap2 = g * vol / (x0[3] - x0[0]).powi(2);
    let mat = s.matrix();
    assert!((mat.diag[0][(0, 0)] - (mass + c * kap2)).abs() < 1e-14 * mass, "element 1 inactive");
    assert!((mat.sub[1][(0, 0)] + c * kap2).abs() < 1e-14 * c * kap2);
    assert!(x[18] != x0[18], "the inactive element's stress still evolves");
    let mut a = vec![0.0; 21];
    m.drift(0.0, &x0, &mut a);
    let err = |h: f64| {
        let mut x = x0.clone();
        step(&m, theta, ImexSolver::BlockThomas, 0.0, h, &mut x, &[]);
        (9..21).map(|i| ((x[i] - x0[i]) / h - a[i]).abs() / max_abs(&a[9..18]).max(a[i].abs())).fold(0.0, f64::max)
    };
    let (e1, e2) = (err(4e-10), err(1e-10));
    assert!(e2 < 1e-4 && (e1 / e2 - 4.0).abs() < 0.5, "{e1:e}, {e2:e}");
    let mut case = scene("paper-case-2.toml");
    case.conventions = jetsde::jet::params::Conventions::jetspin_1_21();
    // (Its launch at v_s delays the jet: no hit yet at 12 ms.)
    let r = finite_run(&case, imex(1.0, ImexSolver::BlockThomas), 1e-5, 0.012, 3);
    assert!(r.last.n > 10, "{:?}", r.last);
}

/// Straight jet along x̂ (methods.md §1.8 unit test): S's x-components form a scalar SPD
/// tridiagonal matrix `m + c(κ_k + κ_{k+1})`, `−cκ_k`, and `S = M` in y and z. The solution
/// then is: y, z velocities by explicit Euler–Maruyama; x velocities by a scalar Thomas solve
/// of §1.8's right-hand side written out here (nozzle term `cκ₁v₀ₓ` in row 1); σ by §1.8's
/// first line in its original form. Tolerance 1e-12 relative (a few roundings in different
/// orders).
#[test]
fn straight_jet_is_scalar_tridiagonal_in_x() {
    let mut sc = only(&["viscoelastic", "gravity", "field", "noise"], true);
    sc.material.nozzle_velocity = 0.3;
    let (m, mut x0) = JetModel::with_beads(&sc, 1, 0, 6).unwrap();
    let n = m.n();
    for k in 0..n {
        x0[3 * n + 3 * k] = 0.4 + 0.1 * k as f64; // stretching along x
        x0[3 * n + 3 * k + 1] = 0.02 * (k as f64).sin();
        x0[3 * n + 3 * k + 2] = -0.01 * k as f64;
        x0[6 * n + k] = 100.0 + 20.0 * k as f64;
    }
    let (t, h, theta) = (0.0, 2e-5, 0.8);
    let dw = increments(&m, h, 5);
    let b = noise_rows(&m);
    let mut a = vec![0.0; 7 * n];
    m.drift(t, &x0, &mut a);
    let mut x = x0.clone();
    let s = step(&m, theta, ImexSolver::BlockThomas, t, h, &mut x, &dw);
    let (g, tau, vol, mass) = (m.material.elastic_modulus, m.derived.tau, m.derived.volume, m.derived.mass);
    let beta = 1.0 / (1.0 + theta * h / tau);
    let c = beta * theta * theta * h * h;
    let len: Vec<f64> = (0..n).map(|k| x0[3 * k] - if k == 0 { 0.0 } else { x0[3 * (k - 1)] }).collect();
    let kap: Vec<f64> = len.iter().map(|l| g * vol / (l * l)).collect();
    let mat = s.matrix();
    for k in 0..n {
        let want = mass + c * (kap[k] + if k + 1 < n { kap[k + 1] } else { 0.0 });
        let d = mat.diag[k];
        assert!((d[(0, 0)] - want).abs() < 1e-14 * want);
        assert!(d[(1, 1)] == mass && d[(2, 2)] == mass, "S = M in y, z");
        assert!(d[(0, 1)] == 0.0 && d[(0, 2)] == 0.0 && d[(1, 2)] == 0.0 && d[(1, 0)] == 0.0);
        if k > 0 {
            let o = mat.sub[k];
            assert!((o[(0, 0)] + c * kap[k]).abs() < 1e-14 * c * kap[k]);
            assert!((0..3).all(|i| (0..3).all(|j| (i, j) == (0, 0) || o[(i, j)] == 0.0)));
        }
    }
    // y, z: explicit.
    for k in 0..n {
        for comp in 1..3 {
            let iv = 3 * n + 3 * k + comp;
            let want = x0[iv] + h * a[iv] + b[3 * k + comp] * dw[3 * k + comp];
            assert!((x[iv] - want).abs() < 1e-14 * want.abs().max(1e-3), "v_yz[{iv}]");
        }
    }
    // x: §1.8's right-hand side and a scalar Thomas solve.
    let v0 = 0.3;
    let vx = |k: usize| if k == 0 { v0 } else { x0[3 * n + 3 * (k - 1)] };
    let ldot: Vec<f64> = (1..=n).map(|k| vx(k) - vx(k - 1)).collect();
    let sig = |k: usize| x0[6 * n + k];
    let sstar: Vec<f64> = (0..n).map(|k| beta * ((1.0 - (1.0 - theta) * h / tau) * sig(k) + (1.0 - theta) * h * g * ldot[k] / len[k])).collect();
    let area: Vec<f64> = len.iter().map(|l| vol / l).collect();
    // −Dᵀ𝒜y: bead k gets −A_k y_k + A_{k+1} y_{k+1}.
    let dta = |y: &dyn Fn(usize) -> f64, k: usize| -area[k] * y(k) + if k + 1 < n { area[k + 1] * y(k + 1) } else { 0.0 };
    // The drift's x acceleration minus its viscoelastic part is a_E.
    let ae = |k: usize| a[3 * n + 3 * k] - dta(&|j| sig(j), k) / mass;
    let mut rhs: Vec<f64> = (0..n)
        .map(|k| {
            mass * vx(k + 1) + h * theta * dta(&|j| sstar[j], k) + h * (1.0 - theta) * dta(&|j| sig(j), k) + h * mass * ae(k) + mass * b[3 * k] * dw[3 * k]
        })
        .collect();
    rhs[0] += c * kap[0] * v0;
    let (mut dd, mut sol) = (vec![0.0; n], vec![0.0; n]);
    let diag = |k: usize| mass + c * (kap[k] + if k + 1 < n { kap[k + 1] } else { 0.0 });
    dd[0] = diag(0);
    sol[0] = rhs[0];
    for k in 1..n {
        let w = -c * kap[k] / dd[k - 1];
        dd[k] = diag(k) - w * (-c * kap[k]);
        sol[k] = rhs[k] - w * sol[k - 1];
    }
    sol[n - 1] /= dd[n - 1];
    for k in (0..n - 1).rev() {
        sol[k] = (sol[k] + c * kap[k + 1] * sol[k + 1]) / dd[k];
    }
    for k in 0..n {
        let got = x[3 * n + 3 * k];
        assert!((got - sol[k]).abs() < 1e-12 * sol[k].abs(), "v_x[{k}] = {got} vs {}", sol[k]);
        let vnew = |j: usize| if j == 0 { v0 } else { sol[j - 1] };
        let want = sstar[k] + beta * theta * h * g * (vnew(k + 1) - vnew(k)) / len[k];
        assert!((x[6 * n + k] - want).abs() < 1e-12 * want.abs(), "σ[{k}] = {} vs {want}", x[6 * n + k]);
    }
}

/// Stationary covariance of the 1-bead (v, σ) element with noise (the smallest jet case with
/// a stiff OU-like mode, eigenvalues −1/(2τ) ± iω₀, ω₀ ≈ 1.2·10⁴ s⁻¹): positions held at
/// `(l, 0, 0)` (the step lags the geometry, so resetting r after each step gives exactly the
/// frozen-geometry linear SDE `d(v, σ) = J(v, σ)dt + (b dW, 0)`, `J = [[0, −A/m], [G/l, −1/τ]]`).
/// The step is then the affine map `X' = R X + g ΔW`, read off the scheme by unit inputs, and
/// its stationary covariance solves `C = R C Rᵀ + h g gᵀ`; the exact one solves
/// `J C + C Jᵀ + b b ᵀ = 0`. θ = ½ gives the exact C at every h (to 1e-9 relative: the 3×3
/// solves of stiff maps); θ = 1 under-estimates ⟨v²⟩ increasingly with h (methods.md §1.8,
/// §5.3: `V_h/V = 1/(1 + (1−2θ)x/2)` on a scalar stiff mode). A Monte-Carlo run of the actual
/// step with Gaussian increments agrees with the exact ⟨v²⟩ within 4 batch-means standard errors.
#[test]
fn theta_half_keeps_the_stationary_covariance() {
    let mut sc = only(&["viscoelastic"], true);
    sc.spec.forces.noise = Some(NoiseTable { intensity_m2_s3: Some(1e-3), jetspin_amplitude: None });
    let (m, x0) = JetModel::with_beads(&sc, 1, 0, 1).unwrap();
    let l = x0[0];
    let (g, tau, mass, vol) = (m.material.elastic_modulus, m.derived.tau, m.derived.mass, m.derived.volume);
    let b = noise_rows(&m)[0];
    // Lyapunov operators on symmetric 2×2 C = [[p, q], [q, s]] as 3×3 linear maps.
    let sym = |c: [f64; 3]| Matrix3::new(c[0], c[1], 0.0, c[1], c[2], 0.0, 0.0, 0.0, 0.0);
    let solve = |op: &dyn Fn(&Matrix3<f64>) -> Matrix3<f64>, rhs: Matrix3<f64>| {
        let mut a = Matrix3::zeros();
        for (j, e) in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]].iter().enumerate() {
            let y = op(&sym(*e));
            a.set_column(j, &Vector3::new(y[(0, 0)], y[(0, 1)], y[(1, 1)]));
        }
        a.lu().solve(&Vector3::new(rhs[(0, 0)], rhs[(0, 1)], rhs[(1, 1)])).unwrap()
    };
    let area = vol / l;
    let j = Matrix3::new(0.0, -area / mass, 0.0, g / l, -1.0 / tau, 0.0, 0.0, 0.0, 0.0);
    let exact = solve(&|c| j * c + c * j.transpose(), sym([-b * b, 0.0, 0.0]));
    let state = |v: f64, s: f64| {
        let mut x = x0.clone();
        x[3] = v;
        x[6] = s;
        x
    };
    for h in [1e-5, 1e-4, 1e-3, 1e-2] {
        for theta in [0.5, 1.0] {
            let mut sch = ImexTheta::new(&m, theta, ImexSolver::BlockThomas).unwrap();
            let mut map = |x: &mut Vec<f64>, dw: [f64; 3]| {
                sch.step(&m, 0.0, h, x, &dw, &[]);
                (x[3], x[6])
            };
            let c1 = map(&mut state(1.0, 0.0), [0.0; 3]);
            let c2 = map(&mut state(0.0, 1.0), [0.0; 3]);
            let gv = map(&mut state(0.0, 0.0), [1.0, 0.0, 0.0]);
            let r = Matrix3::new(c1.0, c2.0, 0.0, c1.1, c2.1, 0.0, 0.0, 0.0, 0.0);
            let gg = Vector3::new(gv.0, gv.1, 0.0);
            let disc = solve(&|c| c - r * c * r.transpose(), (gg * gg.transpose()) * h);
            let rel = |i: usize| (disc[i] - exact[i]).abs() / exact[i].abs();
            eprintln!(
                "θ = {theta}, h = {h:e} (hω₀ = {:.3}, h/τ = {:.3}): <v²>_h/<v²> = {:.6}, <vσ> ratio {:.6}, <σ²> ratio {:.6}",
                h * (g / (m.material.density * l * l)).sqrt(),
                h / tau,
                disc[0] / exact[0],
                disc[1] / exact[1],
                disc[2] / exact[2]
            );
            if theta == 0.5 {
                assert!(rel(0) < 1e-9 && rel(1) < 1e-9 && rel(2) < 1e-9, "h = {h}: {disc:?} vs {exact:?}");
            } else if h >= 1e-3 {
                assert!(disc[0] < 0.9 * exact[0], "θ = 1 damps the stiff mode's variance");
            }
        }
    }
    // Monte Carlo at θ = ½, h = 1e-3 (stiff): 100 batches of 2000 steps after 2000 burn-in;
    // the map's correlation time is ~30 steps (|R| ≈ 0.97), far below a batch.
    let h: f64 = 1e-3;
    let mut sch = ImexTheta::new(&m, 0.5, ImexSolver::BlockThomas).unwrap();
    let mut rng = KeyedRng::new(2024);
    let mut x = x0.clone();
    let (nb, len) = (100, 2000);
    let mut means = Vec::new();
    for batch in 0..=nb {
        let mut acc = 0.0;
        for _ in 0..len {
            let dw = [h.sqrt() * rng.normal(), 0.0, 0.0];
            sch.step(&m, 0.0, h, &mut x, &dw, &[]);
            x[..3].copy_from_slice(&x0[..3]);
            if batch > 0 {
                acc += x[3] * x[3];
            }
        }
        if batch > 0 {
            means.push(acc / len as f64);
        }
    }
    let mean = means.iter().sum::<f64>() / nb as f64;
    let se = (means.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (nb - 1) as f64 / nb as f64).sqrt();
    eprintln!("MC θ = ½, h = 1e-3: <v²> = {mean:e} ± {se:e}, exact {:e}", exact[0]);
    assert!((mean - exact[0]).abs() < 4.0 * se, "MC {mean:e} ± {se:e} vs exact {:e}", exact[0]);
}

// ---------------------------------------------------------------------------------------------
// Solvers
// ---------------------------------------------------------------------------------------------

/// Random SPD block-tridiagonal systems `S = B Bᵀ` (B block lower bidiagonal, diagonal blocks
/// `2I + 0.5·N(0,1)`, sub-diagonal `0.7·N(0,1)`; condition ~10²): block Thomas and faer agree
/// to 1e-10 relative and both have residual below 1e-12 relative, for 1 to 300 blocks.
#[test]
fn block_thomas_and_faer_agree_on_random_systems() {
    let mut rng = KeyedRng::new(99);
    let mut rand3 = |scale: f64| Matrix3::from_fn(|_, _| scale * rng.normal());
    for nb in [1usize, 2, 5, 50, 300] {
        let bd: Vec<Matrix3<f64>> = (0..nb).map(|_| Matrix3::identity() * 2.0 + rand3(0.5)).collect();
        let bs: Vec<Matrix3<f64>> = (0..nb).map(|_| rand3(0.7)).collect();
        let mut s = BlockTridiag::zeros(nb);
        for k in 0..nb {
            s.diag[k] = bd[k] * bd[k].transpose() + if k > 0 { bs[k] * bs[k].transpose() } else { Matrix3::zeros() };
            if k > 0 {
                s.sub[k] = bs[k] * bd[k - 1].transpose();
            }
        }
        let rhs: Vec<f64> = (0..3 * nb).map(|i| ((i * 7 + 3) as f64).sin()).collect();
        let mut x1 = rhs.clone();
        let mut bt = BlockCholesky::new(nb);
        bt.factor(&s).unwrap();
        bt.solve_in_place(&mut x1);
        let mut x2 = rhs.clone();
        let mut fc = FaerCholesky::new(nb).unwrap();
        fc.factor(&s).unwrap();
        fc.solve_in_place(&mut x2);
        let diff = x1.iter().zip(&x2).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
        let norm = x1.iter().map(|a| a * a).sum::<f64>().sqrt();
        let bnorm = rhs.iter().map(|a| a * a).sum::<f64>().sqrt();
        assert!(diff < 1e-10 * norm, "{nb} blocks: |x_bt − x_faer| = {diff:e}, |x| = {norm:e}");
        for x in [&x1, &x2] {
            let mut sx = vec![0.0; 3 * nb];
            s.mul(x, &mut sx);
            let res = sx.iter().zip(&rhs).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
            assert!(res < 1e-12 * bnorm, "{nb} blocks: residual {res:e}");
        }
        // The dense form is the same matrix (and symmetric).
        if nb == 5 {
            let d = s.to_dense();
            let mut e = vec![0.0; 15];
            e[4] = 1.0;
            let mut col = vec![0.0; 15];
            s.mul(&e, &mut col);
            assert!((0..15).all(|i| d[i * 15 + 4] == col[i] && d[4 * 15 + i] == col[i]));
        }
    }
    // Not positive definite: both refuse.
    let mut s = BlockTridiag::zeros(2);
    s.diag[0] = Matrix3::identity();
    s.diag[1] = -Matrix3::identity();
    assert_eq!(BlockCholesky::new(2).factor(&s), Err(1));
    assert!(FaerCholesky::new(2).unwrap().factor(&s).is_err());
}

/// A real jet state (case II, `legacy-jetspin` at 2e-7 s to 6 ms, with its pending bead and
/// noise): one IMEX step with each solver from the same state and increments gives the same
/// matrix (bit for bit: one assembly) and the same new state to 1e-10 relative per block,
/// at θ = 1 and ½ and at h = 1e-6 and 1e-4.
#[test]
fn block_thomas_and_faer_agree_on_a_jet_state() {
    let sc = scene("paper-case-2.toml");
    let (m, x0) = run::run_to_state(&sc, &cfg(jetsde::jet::schemes::LEGACY, 2e-7, 6e-3, 4)).unwrap();
    let n = m.n();
    eprintln!("jet state: {n} beads, pending {:?}", m.pending.is_some());
    assert!(n > 20);
    for theta in [1.0, 0.5] {
        for h in [1e-6, 1e-4] {
            let dw = increments(&m, h, 8);
            let (mut xa, mut xb) = (x0.clone(), x0.clone());
            let sa = step(&m, theta, ImexSolver::BlockThomas, 6e-3, h, &mut xa, &dw);
            let sb = step(&m, theta, ImexSolver::Faer, 6e-3, h, &mut xb, &dw);
            assert_eq!(sa.matrix(), sb.matrix());
            for (lo, hi) in [(0, 3 * n), (3 * n, 6 * n), (6 * n, 7 * n)] {
                let scale = max_abs(&xa[lo..hi]);
                let d = xa[lo..hi].iter().zip(&xb[lo..hi]).fold(0.0f64, |e, (a, b)| e.max((a - b).abs()));
                assert!(d <= 1e-10 * scale, "θ = {theta}, h = {h}: block {lo}..{hi}: {d:e} vs scale {scale:e}");
            }
        }
    }
}

/// No allocation in the step (both solvers, θ = 1 and ½; 40 beads, so the Coulomb sum stays
/// on this thread: the counter counts this thread's allocations only).
#[test]
fn step_does_not_allocate() {
    let sc = scene("paper-case-2.toml");
    let (m, mut x0) = JetModel::with_beads(&sc, 1, 0, 40).unwrap();
    bent_state(&m, &mut x0);
    let h = 1e-6;
    let dw = increments(&m, h, 3);
    for solver in [ImexSolver::BlockThomas, ImexSolver::Faer] {
        for theta in [1.0, 0.5] {
            let mut s = ImexTheta::new(&m, theta, solver).unwrap();
            let mut x = x0.clone();
            s.step(&m, 0.0, h, &mut x, &dw, &[]); // first touch of every buffer
            let before = ALLOCS.with(|c| c.get());
            for i in 1..50 {
                s.step(&m, i as f64 * h, h, &mut x, &dw, &[]);
            }
            let after = ALLOCS.with(|c| c.get());
            assert_eq!(after - before, 0, "{solver:?}, θ = {theta}: {} allocations in 49 steps", after - before);
            assert!(x.iter().all(|v| v.is_finite()));
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Stability on the paper's case II
// ---------------------------------------------------------------------------------------------

fn finite_run(sc: &Scene, s: SchemeName, dt: f64, until: f64, seed: u64) -> run::RunResult {
    let r = run::run(sc, &cfg(s, dt, until, seed), None, &|_| {}).unwrap_or_else(|e| panic!("{} at {dt:e}: {e}", s.as_str()));
    assert!(r.last.lambda.is_finite() && r.last.lead.iter().all(|v| v.is_finite()));
    r
}

/// IMEX (both solvers, θ = 1 and ½) runs the paper's case II at h = 1e-4 s and 1e-5 s to
/// 0.02 s — through insertions, the first hit near 0.0105 s, freezing and removals — with a
/// finite state. What the explicit schemes do there is printed: on case II itself
/// `legacy-jetspin` does **not** diverge at 1e-4 or 1e-5 s (the §0.3 estimate of ≈ 2·10⁻⁵ s is
/// for a straight chain of l_step segments; in the jet a segment stays that short for only
/// ~1e-4 s after its release); its empirical limit is between 5e-4 and 1e-3 s, where it stops
/// with the typed divergence (Error::NonFinite) and IMEX still runs. On the stiff extreme case of
/// methods.md §3.5 (μ/100 at fixed G, τ = 4 µs, h/τ = 25 at 1e-4 s) it diverges at 1e-4 s;
/// IMEX runs.
#[test]
fn case_two_at_large_steps() {
    let sc = scene("paper-case-2.toml");
    for solver in [ImexSolver::BlockThomas, ImexSolver::Faer] {
        for theta in [1.0, 0.5] {
            for dt in [1e-4, 1e-5] {
                let r = finite_run(&sc, imex(theta, solver), dt, 0.02, 3);
                eprintln!("case II {:?} θ = {theta}, h = {dt:e}: n = {}, λ = {:.3} m, t_first = {:?}", solver, r.last.n, r.last.lambda, r.first_hit.map(|f| f.t_first));
                assert!(r.first_hit.is_some() && r.last.n > 20);
            }
        }
    }
    for dt in [1e-4, 1e-5] {
        let r = finite_run(&sc, jetsde::jet::schemes::LEGACY, dt, 0.02, 3);
        eprintln!("case II legacy-jetspin, h = {dt:e}: finite, n = {}, λ = {:.3} m, t_first = {:?}", r.last.n, r.last.lambda, r.first_hit.map(|f| f.t_first));
    }
    let e = run::run(&sc, &cfg(jetsde::jet::schemes::LEGACY, 1e-3, 0.05, 3), None, &|_| {}).unwrap_err();
    eprintln!("case II legacy-jetspin, h = 1e-3: {e}");
    assert!(matches!(e, jetsde::error::Error::NonFinite { .. }), "{e}");
    finite_run(&sc, imex(1.0, ImexSolver::BlockThomas), 1e-3, 0.05, 3);
    let mut stiff = sc.clone();
    stiff.material.viscosity /= 100.0;
    let e = run::run(&stiff, &cfg(jetsde::jet::schemes::LEGACY, 1e-4, 0.02, 3), None, &|_| {}).unwrap_err();
    eprintln!("case II, μ/100, legacy-jetspin, h = 1e-4: {e}");
    assert!(matches!(e, jetsde::error::Error::NonFinite { .. }) && e.to_string().contains("bead id"), "{e}");
    for dt in [1e-4, 1e-5] {
        let r = finite_run(&stiff, imex(1.0, ImexSolver::BlockThomas), dt, 0.02, 3);
        eprintln!("case II, μ/100, imex, h = {dt:e}: n = {}, λ = {:.3} m, t_first = {:?}", r.last.n, r.last.lambda, r.first_hit.map(|f| f.t_first));
        assert!(r.first_hit.is_some());
    }
    // At 1e-5 the explicit scheme stays finite on the stiff case but its jet is not one: the
    // first hit at ~0.5 ms instead of ~10 ms (every converged run, IMEX included, gives ~10 ms).
    if let Ok(r) = run::run(&stiff, &cfg(jetsde::jet::schemes::LEGACY, 1e-5, 0.02, 3), None, &|_| {}) {
        eprintln!("case II, μ/100, legacy-jetspin, h = 1e-5: finite, t_first = {:?}, λ = {:.3} m", r.first_hit.map(|f| f.t_first), r.last.lambda);
    }
}

// ---------------------------------------------------------------------------------------------
// BAOAB-J on the jet (the model's kinetic split)
// ---------------------------------------------------------------------------------------------

/// The split's generators add up to the drift: `a = a_B + ∂_s A(s)|₀ + ∂_s D(s)|₀`, by central
/// differences (error O(s²): 1e-6 relative per block at s = 1e-9 s), on a bent case-II chain
/// with every term, the nozzle moving, a pending bead and a frozen bead in the middle (whose
/// kept impact velocity the drift's `l̇` of the next element reads); B is zero in the position
/// and stress rows.
#[test]
fn kinetic_split_adds_up_to_the_drift() {
    let sc = scene("paper-case-2.toml");
    let (mut m, mut x) = JetModel::with_beads(&sc, 1, 0, 7).unwrap();
    bent_state(&m, &mut x);
    for k in 0..7 {
        x[21 + 3 * k] += 1.5; // a leading speed, so that drag and lift are not small
    }
    let id = m.take_id();
    m.pending = Some(jetsde::jet::model::Pending { id });
    m.beads.frozen[3] = true;
    m.rebuild_noise();
    let n = m.n();
    let t = 1e-4;
    let k = m.kinetic().expect("the Maxwell jet has a kinetic split");
    let mut a = vec![0.0; 7 * n];
    m.drift(t, &x, &mut a);
    let mut ab = vec![0.0; 7 * n];
    k.conservative(t, &x, &mut ab);
    assert!(ab[..3 * n].iter().chain(&ab[6 * n..]).all(|v| *v == 0.0));
    let s = 1e-9;
    let flow = |f: &dyn Fn(f64, &mut [f64])| -> Vec<f64> {
        let (mut p, mut q) = (x.clone(), x.clone());
        f(s, &mut p);
        f(-s, &mut q);
        p.iter().zip(&q).map(|(p, q)| (p - q) / (2.0 * s)).collect()
    };
    let da = flow(&|s, y| k.advect(t, s, y));
    let dd = flow(&|s, y| k.dissipate(t, s, y));
    for (lo, hi) in [(0, 3 * n), (3 * n, 6 * n), (6 * n, 7 * n)] {
        let scale = max_abs(&a[lo..hi]);
        for i in lo..hi {
            let sum = ab[i] + da[i] + dd[i];
            assert!((sum - a[i]).abs() < 1e-6 * scale, "row {i}: split {sum} vs drift {} (scale {scale:e})", a[i]);
        }
    }
    // The frozen bead does not move under A or D.
    let mut y = x.clone();
    k.advect(t, 1e-5, &mut y);
    k.dissipate(t, 1e-5, &mut y);
    for i in [9, 10, 11, 30, 31, 32, 45] {
        assert_eq!(y[i].to_bits(), x[i].to_bits(), "frozen bead 4, component {i}");
    }
    // Kelvin–Voigt has no split: baoab-j is refused, naming it.
    let mut kv = scene("no-air-jet.toml");
    kv.spec.forces.viscoelastic = Some(ViscoelasticTable { model: StressModel::KelvinVoigt });
    let kvm = JetModel::with_beads(&kv, 1, 0, 3).unwrap().0;
    assert!(kvm.kinetic().is_none());
    let e = jetsde::scheme::build(&kvm, SchemeName::BaoabJ, "kelvin-voigt jet").err().expect("baoab-j refused without a split").to_string();
    assert!(e.contains("kinetic") && e.contains("kelvin-voigt jet"), "{e}");
}

/// The exponential stress update is exact for exponential stretch: `baoab-j` through the
/// runner on `maxwell-stretch.toml` (A is the exact prescribed motion there, so `Δε = ε̇s` to
/// round-off) gives `σ(t) = σ₀e^{−t/τ} + με̇(1 − e^{−t/τ})` to 1e-12 relative at t = τ and
/// t = 5τ, at a step of τ/4 (where Heun's error would be ~0.3 %), and `x = l₀e^{ε̇t}`,
/// `v/x = ε̇` to 1e-13. The update alone composes exactly: n updates over s equal one over ns.
#[test]
fn exponential_stress_update_is_exact_on_the_maxwell_stretch() {
    let mut sc = scene("maxwell-stretch.toml");
    let (mu, g, rate, l0) = (2.0, 5000.0, 100.0, 2e-4);
    let tau = mu / g;
    for sigma0 in [0.0, -150.0] {
        sc.material.nozzle_stress = sigma0;
        for t in [tau, 5.0 * tau] {
            let (m, x) = run::run_to_state(&sc, &cfg(SchemeName::BaoabJ, tau / 4.0, t, 1)).unwrap();
            assert_eq!(m.n(), 1);
            let want = sigma0 * (-t / tau).exp() + mu * rate * (1.0 - (-t / tau).exp());
            eprintln!("baoab-j maxwell stretch σ₀ = {sigma0}, t = {t:e}: σ = {}, exact {want}", x[6]);
            assert!((x[6] - want).abs() < 1e-12 * (mu * rate), "σ = {} vs {want}", x[6]);
            assert!((x[0] / (l0 * (rate * t).exp()) - 1.0).abs() < 1e-13);
            assert!((x[3] / x[0] / rate - 1.0).abs() < 1e-13);
        }
    }
    let (s, de) = (1e-5, 3e-4);
    let mut sig = 40.0;
    for _ in 0..100 {
        sig = maxwell_exponential(sig, de, s, g, tau);
    }
    let one = maxwell_exponential(40.0, 100.0 * de, 100.0 * s, g, tau);
    assert!((sig - one).abs() < 1e-12 * one.abs(), "{sig} vs {one}");
    // Newtonian limit τ ≪ s: the viscous stress μ Δε/s.
    let nt = maxwell_exponential(0.0, de, 1.0, g, 1e-9);
    assert!((nt - g * 1e-9 * de).abs() < 1e-12 * nt);
}

/// The drag flow is exact: on the drag-only bead, `dissipate(s)` moves the tangential
/// relative speed u as the closed form `u(s) = sgn u₀(|u₀|^{−0.19} + 0.19Γs)^{−1/0.19}` and
/// agrees with an independent RK4 integration of `u̇ = −Γ|u|^{0.19}u` (10⁵ steps, error
/// < 1e-12 relative) to 1e-10; the transverse velocity and the position do not change; the flow
/// composes (`D(s₁)D(s₂) = D(s₁ + s₂)` to 1e-13); u < 0 keeps its sign under the odd law and
/// grows under JETSPIN's even law.
#[test]
fn drag_flow_is_exact() {
    let sc = scene("drag-bead.toml");
    let (m, mut x) = JetModel::from_scene(&sc, 1, 0).unwrap();
    let k = m.kinetic().unwrap();
    let gamma = m.derived.drag_coefficient * x[0].powf(0.905) / m.derived.mass;
    let rk4 = |u0: f64, s: f64, even: bool| {
        let f = |u: f64| if even { -gamma * u.abs().powf(1.19) } else { -gamma * u.abs().powf(0.19) * u };
        let nstep = 100_000;
        let dt = s / nstep as f64;
        let mut u = u0;
        for _ in 0..nstep {
            let k1 = f(u);
            let k2 = f(u + 0.5 * dt * k1);
            let k3 = f(u + 0.5 * dt * k2);
            let k4 = f(u + dt * k3);
            u += dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        }
        u
    };
    x[3..6].copy_from_slice(&[1.3, 0.4, -0.2]); // tangent x̂ (bead on the axis, nozzle at the origin)
    for s in [1e-3, 0.05, 0.5] {
        let mut y = x.clone();
        k.dissipate(0.0, s, &mut y);
        let closed = drag_flow_speed(1.3, gamma, s, DragLaw::Odd);
        let num = rk4(1.3, s, false);
        eprintln!("drag flow s = {s}: u = {}, closed form {closed}, RK4 {num}", y[3]);
        assert!((y[3] - closed).abs() < 1e-14 * closed && (y[3] - num).abs() < 1e-10 * num);
        assert!(y[3] < 1.3 && y[3] > 0.0);
        assert_eq!((&y[..3], &y[4..6]), (&x[..3], &x[4..6]), "position and transverse velocity unchanged");
        let mut z = x.clone();
        k.dissipate(0.0, 0.3 * s, &mut z);
        k.dissipate(0.0, 0.7 * s, &mut z);
        assert!((z[3] - y[3]).abs() < 1e-13 * y[3], "flow property: {} vs {}", z[3], y[3]);
    }
    for even in [false, true] {
        let law = if even { DragLaw::EvenLegacy } else { DragLaw::Odd };
        let u = drag_flow_speed(-0.8, gamma, 0.05, law);
        let num = rk4(-0.8, 0.05, even);
        assert!((u - num).abs() < 1e-10 * num.abs(), "{law:?}: {u} vs RK4 {num}");
        assert!(if even { u < -0.8 } else { u > -0.8 && u < 0.0 }, "{law:?}: {u}");
    }
    assert_eq!(drag_flow_speed(0.0, gamma, 1.0, DragLaw::Odd), 0.0);
    assert_eq!(drag_flow_speed(-1.0, 1.0, 1e3, DragLaw::EvenLegacy), f64::NEG_INFINITY, "past the blow-up time");
}

/// `baoab-j` with the jet's split runs case II at 1e-5 s and 1e-6 s to 0.02 s with a finite
/// state, and the stiff μ/100 case at 1e-4 s (the exponential stress update is L-stable),
/// where `legacy-jetspin` diverges. On a fixed bead set it costs one conservative-force
/// evaluation per step (FSAL; two on the first — and in a run on every step after a bead-set
/// change, which rebuilds the scheme).
#[test]
fn baoab_j_runs_on_case_two() {
    let sc = scene("paper-case-2.toml");
    let baoab = SchemeName::BaoabJ;
    let (m, mut x) = JetModel::with_beads(&sc, 1, 0, 10).unwrap();
    let mut s = jetsde::scheme::build(&m, SchemeName::BaoabJ, "case II").unwrap();
    let dw = increments(&m, 1e-7, 1);
    // Step times as a run loop makes them, t_n = n h: `t_n + h` and `t_{n+1}` differ in the
    // last bit on about a third of the steps at h = 1e-7, which must not defeat the FSAL reuse.
    let evals: Vec<usize> = (0..300)
        .map(|i| {
            s.step(&m, i as f64 * 1e-7, 1e-7, &mut x, &dw, &[]);
            s.drift_evals_per_step()
        })
        .collect();
    assert_eq!(evals[0], 2);
    assert!(evals[1..].iter().all(|&e| e == 1), "evaluations per step {evals:?}");
    for dt in [1e-5, 1e-6] {
        let r = finite_run(&sc, baoab, dt, 0.02, 3);
        eprintln!("case II baoab-j, h = {dt:e}: n = {}, λ = {:.3} m, t_first = {:?}, {} evaluations in {} steps", r.last.n, r.last.lambda, r.first_hit.map(|f| f.t_first), r.drift_evals, r.steps);
        assert!(r.first_hit.is_some());
        assert!(r.drift_evals <= 2 * r.steps);
    }
    let mut stiff = sc.clone();
    stiff.material.viscosity /= 100.0;
    let r = finite_run(&stiff, baoab, 1e-4, 0.02, 3);
    eprintln!("case II, μ/100, baoab-j, h = 1e-4: n = {}, t_first = {:?}", r.last.n, r.first_hit.map(|f| f.t_first));
}
