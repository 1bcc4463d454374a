//! The jet model: invariants, determinism, every scheme on the whole state, and (heavy) the
//! reproduction of JETSPIN's input-3 log.

use jetsde::study::jet::ensemble;
use jetsde::jet::model::JetModel;
use jetsde::jet::run::{self, RunConfig, Stop};
use jetsde::jet::scene::Scene;
use jetsde::scheme::SchemeName;
use jetsde::sde::Sde;

mod jet_states;
use jet_states::bent_state;

fn scene(name: &str) -> Scene {
    Scene::load(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/scenes").join(name)).unwrap()
}

fn cfg(scheme: SchemeName, dt: f64, until: f64, seed: u64) -> RunConfig {
    RunConfig { scheme, dt, stop: Stop::Time(until), seed, trajectory: 0, print_every: until, ..Default::default() }
}

/// The circumcircle curvature of three points on a circle of radius R is 1/R, pointing to the
/// centre; collinear points give zero.
#[test]
fn curvature_of_points_on_a_circle() {
    use nalgebra::Vector3;
    let (c, r) = (Vector3::new(0.3, -0.2, 0.5), 0.7);
    let at = |a: f64| c + Vector3::new(r * a.cos(), 0.0, r * a.sin());
    let (kap, dir) = JetModel::curvature(at(0.1), at(0.5), at(1.3));
    assert!((kap - 1.0 / r).abs() < 1e-12, "{kap}");
    assert!((dir - (c - at(0.5)) / r).norm() < 1e-12);
    let (k0, d0) = JetModel::curvature(Vector3::new(0.0, 0.0, 0.0), Vector3::new(1.0, 1.0, 1.0), Vector3::new(2.0, 2.0, 2.0));
    assert_eq!((k0, d0.norm()), (0.0, 0.0));
}

/// No nozzle perturbation and no noise: the problem is symmetric about the x axis, and every
/// bead stays exactly on it (y = z = 0 to the bit) through insertions.
#[test]
fn unperturbed_noiseless_jet_stays_on_axis() {
    let mut sc = scene("no-air-jet.toml");
    sc.spec.perturbation = None;
    let c = cfg(SchemeName::HeunWeak2, 1e-8, 1.5e-3, 1);
    let (model, x) = run_state(&sc, &c);
    let n = model.n();
    assert!(n > 10, "beads were inserted: {n}");
    for k in 1..=n {
        let r = JetModel::r(&x, k);
        assert!(r.y == 0.0 && r.z == 0.0, "bead {k} left the axis: {r:?}");
    }
}

fn run_state(sc: &Scene, c: &RunConfig) -> (JetModel, Vec<f64>) {
    let res = run::run(sc, c, None, &|_| {}).unwrap();
    // Re-run to the same end to get the model and state (run() returns observables only).
    let (m, x) = run::run_to_state(sc, c).unwrap();
    assert_eq!(run::snapshot(&m, &x, res.last.t).lambda.to_bits(), res.last.lambda.to_bits());
    (m, x)
}

/// Noise off ⇒ deterministic: with a fixed nozzle phase the seed does not matter.
#[test]
fn noiseless_runs_do_not_depend_on_the_seed() {
    let sc = scene("deterministic-jet.toml");
    let a = run::run(&sc, &cfg(jetsde::jet::schemes::LEGACY, 1e-8, 5e-4, 1), None, &|_| {}).unwrap();
    let b = run::run(&sc, &cfg(jetsde::jet::schemes::LEGACY, 1e-8, 5e-4, 99), None, &|_| {}).unwrap();
    assert_eq!(a.last.lambda.to_bits(), b.last.lambda.to_bits());
    assert_eq!(a.last.lead, b.last.lead);
}

/// With noise: the same seed and trajectory reproduce the run bit for bit; another seed gives
/// another run; the nozzle phase is drawn from the seed and reported.
#[test]
fn noisy_runs_are_reproducible() {
    let sc = scene("paper-case-2.toml");
    let a = run::run(&sc, &cfg(jetsde::jet::schemes::LEGACY, 1e-8, 3e-4, 5), None, &|_| {}).unwrap();
    let b = run::run(&sc, &cfg(jetsde::jet::schemes::LEGACY, 1e-8, 3e-4, 5), None, &|_| {}).unwrap();
    let c = run::run(&sc, &cfg(jetsde::jet::schemes::LEGACY, 1e-8, 3e-4, 6), None, &|_| {}).unwrap();
    assert_eq!(a.last.lead, b.last.lead);
    assert_eq!(a.phase, b.phase);
    assert_ne!(a.last.lead, c.last.lead);
    assert_ne!(a.phase, c.phase);
    assert!((0.0..2.0 * std::f64::consts::PI).contains(&a.phase));
}

/// Every explicit scheme runs on the jet as a whole state (positions, velocities, stresses),
/// with the noise, insertions and the grouped Platen form, and stays finite.
#[test]
fn every_scheme_runs_on_the_jet() {
    let sc = scene("paper-case-2.toml");
    // Every explicit scheme of the registry, and JETSPIN's.
    for s in std::iter::once(jetsde::jet::schemes::LEGACY).chain(SchemeName::ALL) {
        let r = run::run(&sc, &cfg(s, 1e-8, 2e-4, 3), None, &|_| {}).unwrap();
        assert!(r.last.lambda.is_finite() && r.last.n >= 2, "{}: {:?}", s.as_str(), r.last);
        if s == SchemeName::Platen15 {
            // Grouped form: at most 2·3 + 3 = 9 drift evaluations per step whatever the bead
            // count (the naive 2m + 1 = 6N + 1 is used only while it is cheaper, N = 1).
            assert!(r.drift_evals <= 9 * r.steps && 6 * r.last.n as u64 + 1 > 9, "{} evals in {} steps", r.drift_evals, r.steps);
        }
    }
}

/// Total charge of the released beads is n·q* after every insertion (the pending bead's ramped
/// charge is not part of it), and the noise keys follow the permanent ids.
#[test]
fn charge_and_ids_across_insertions() {
    let sc = scene("paper-case-2.toml");
    let (m, _x) = run::run_to_state(&sc, &cfg(jetsde::jet::schemes::LEGACY, 1e-8, 1e-3, 2)).unwrap();
    let n = m.n();
    let q: f64 = m.beads.charge.iter().sum();
    assert!((q - n as f64 * m.derived.charge).abs() < 1e-12 * q);
    // Ids are unique and decrease from the leading bead (oldest) to the newest.
    for w in m.beads.id.windows(2) {
        assert!(w[0] > w[1], "{:?}", m.beads.id);
    }
    assert_eq!(m.noise_key(3 * (n - 1) + 2), 3 * m.beads.id[n - 1] + 2);
}

/// Heavy (≈ 12 min): JETSPIN input-3 (no air, Heun, 1e-8 s, v1.20 conventions) against its
/// printed log (`../shared/jetspin/input-3/log.txt`): every printed column at 0.01 s and
/// 0.02 s, averaged over the print interval as JETSPIN averages it, and the stationary values
/// at 0.03, 0.04, 0.05 s, within 1e-3 relative.
/// Run: `cargo test --release --test jet -- --ignored input3`.
#[test]
#[ignore]
fn input3_reproduces_jetspin_log() {
    let sc = scene("no-air-jet.toml");
    let dir = std::env::temp_dir().join(format!("jetsde-input3-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut c = cfg(SchemeName::HeunWeak2, 1e-8, 0.05, 317);
    c.print_every = 0.01;
    run::run(&sc, &c, Some(&dir), &|_| {}).unwrap();
    let text = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    let rows: Vec<Vec<f64>> = text.lines().skip(2).map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    // JETSPIN log columns (CGS): x, vn, vc, yz, n, angl, lp, rc at 0.01 s and 0.02 s (the
    // transient), then 0.03, 0.04, 0.05 s (the stationary regime: n alternates 149/150 as
    // beads are inserted and removed, the other columns fluctuate by < 3e-4 relative).
    let want = [
        [16.00000000, 224.6147288, 2325.633982, 1.188970080, 134.0, 8.499748515, 47.34742522, 0.9568188835e-3],
        [16.00000000, 221.1705652, 2108.995822, 4.503877725, 150.0, 31.44301041, 216.6943966, 0.3960172490e-3],
        [16.00000000, 221.1481940, 2092.661269, 4.452822430, 149.0, 31.10391917, 217.9849991, 0.3890087343e-3],
        [16.00000000, 221.1457800, 2092.695398, 4.455702266, 150.0, 31.12306095, 217.9949392, 0.3889312965e-3],
        [16.00000000, 221.1431544, 2092.697011, 4.454657143, 149.0, 31.11611440, 217.9997273, 0.3889227792e-3],
    ];
    assert_eq!(rows.len(), want.len());
    for (row, w) in rows.iter().zip(&want) {
        // Our columns: t,n,x,y,z,yz,speed,lambda,tort,theta_half,theta_full,lambda_mean,vn,vc,rc,removed (SI).
        let got = [row[2] * 100.0, row[12] * 100.0, row[13] * 100.0, row[5] * 100.0, row[1], row[10], row[11] * 100.0, row[14] * 100.0];
        for (i, (g, e)) in got.iter().zip(w).enumerate() {
            assert!(((g - e) / e).abs() < 1e-3, "t = {}: column {i}: {g} vs JETSPIN {e}", row[0]);
        }
    }
}

/// Scene parts that have no meaning are clear errors naming the scene key, also when the scene
/// was edited in code after loading: Kelvin–Voigt with noise, an imposed stretch with a force
/// that would be ignored. (Replaces the former "not implemented yet" errors.)
#[test]
fn meaningless_scene_parts_are_errors() {
    let mut sc = scene("paper-case-2.toml");
    sc.spec.forces.viscoelastic = Some(jetsde::jet::scene::ViscoelasticTable { model: jetsde::jet::scene::StressModel::KelvinVoigt });
    let e = run::run(&sc, &cfg(jetsde::jet::schemes::LEGACY, 1e-8, 1e-6, 1), None, &|_| {}).unwrap_err().to_string();
    assert!(e.contains("kelvin-voigt") && e.contains("[forces.noise]") && e.contains("paper-case-2.toml"), "{e}");
    let mut sc = scene("maxwell-stretch.toml");
    sc.spec.forces.coulomb = Some(Default::default());
    let e = run::run(&sc, &cfg(SchemeName::HeunWeak2, 1e-5, 1e-4, 1), None, &|_| {}).unwrap_err().to_string();
    assert!(e.contains("forces.coulomb") && e.contains("imposed_stretch") && e.contains("maxwell-stretch.toml"), "{e}");
}

/// An ensemble to the first hit writes `first_hit.csv` (trajectory,t_first,v_jet,lambda,
/// tortuosity,…) and `summary.csv`, and gives bit-identical results on 1 and 2 threads
/// (trajectory i always has the noise and nozzle phase of global index i). Δt = 2e-7 s keeps it
/// quick; it is 100× inside the explicit stability limit (methods.md §0.3).
#[test]
fn ensemble_first_hits_are_thread_independent() {
    let sc = scene("paper-case-1.toml");
    let c = RunConfig { scheme: jetsde::jet::schemes::LEGACY, dt: 2e-7, stop: Stop::FirstHit { max_time: 0.05 }, seed: 317, trajectory: 0, print_every: 1e-3, ..Default::default() };
    let mut got = Vec::new();
    for threads in [1, 2] {
        let dir = std::env::temp_dir().join(format!("jetsde-ens-{}-{threads}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let hits = pool.install(|| ensemble::ensemble(&sc, &c, 2, &dir, &|| {})).unwrap().hits;
        let header = std::fs::read_to_string(dir.join("first_hit.csv")).unwrap();
        assert!(header.starts_with("trajectory,t_first,v_jet,lambda,tortuosity"));
        let summary = std::fs::read_to_string(dir.join("summary.csv")).unwrap();
        // Header and t_first, t_any, v_jet, v_jet_x, lambda, tortuosity.
        assert_eq!(summary.lines().count(), 7, "{summary}");
        got.push(hits);
    }
    assert_eq!(got[0].len(), 2);
    for (a, b) in got[0].iter().zip(&got[1]) {
        assert_eq!(a.0, b.0);
        assert_eq!(a.1.t_first.to_bits(), b.1.t_first.to_bits());
        assert_eq!(a.1.lambda.to_bits(), b.1.lambda.to_bits());
    }
    assert_ne!(got[0][0].1.t_first, got[0][1].1.t_first, "trajectories differ");
    // The first hit is located inside the step: it is not a multiple of Δt.
    let t = got[0][0].1.t_first / 2e-7;
    assert!((t - t.round()).abs() > 1e-6, "{t}");
}

/// t_first, v_jet, λ and Λ belong to the **leading** bead's contact (model.md §4.12: JETSPIN's
/// first bead i0, the tip), not to the first contact of any bead. In this case II trajectory
/// (seed 1, Δt = 2e-7 s) the tip is curled back and the bead behind it touches the collector
/// first, 9.5 µs earlier (`t_any`); the run must go on until the tip arrives. When it does, the
/// tip and its (already frozen) neighbour are both on the collector, so the tip is removed in
/// the same step (model.md §4.7) and the new leading bead is that frozen neighbour.
#[test]
fn first_hit_is_the_leading_beads_contact() {
    let sc = scene("paper-case-2.toml");
    let c = RunConfig { scheme: jetsde::jet::schemes::LEGACY, dt: 2e-7, stop: Stop::FirstHit { max_time: 0.05 }, seed: 1, trajectory: 0, print_every: 1e-3, ..Default::default() };
    let r = run::run(&sc, &c, None, &|_| {}).unwrap();
    let f = r.first_hit.unwrap();
    assert!(f.t_any < f.t_first - 1e-6, "this trajectory's tip is curled: t_any {} should precede t_first {}", f.t_any, f.t_first);
    let (m, x) = run::run_to_state(&sc, &c).unwrap();
    let n = m.n();
    assert!(m.beads.frozen[n - 1], "the leading bead at the stop is on the collector");
    assert_eq!(x[3 * (n - 1)], m.collector);
    // The stop is the step of the tip's contact, not the earlier one.
    assert!(r.last.t >= f.t_first && r.last.t < f.t_first + c.dt, "stopped at {} for t_first {}", r.last.t, f.t_first);
}

/// A scene with only the named force tables (no air, no perturbation, nozzle at rest).
fn only(terms: &[&str]) -> Scene {
    let mut sc = scene("no-air-jet.toml");
    sc.spec.perturbation = None;
    sc.material.nozzle_velocity = 0.0;
    let f = &mut sc.spec.forces;
    if !terms.contains(&"gravity") { f.gravity = None; }
    if !terms.contains(&"field") { f.field = None; }
    if !terms.contains(&"coulomb") { f.coulomb = None; }
    if !terms.contains(&"viscoelastic") { f.viscoelastic = None; }
    if !terms.contains(&"surface_tension") { f.surface_tension = None; }
    sc
}

/// Gravity and the field alone: every bead accelerates by `g + q* E₀/m*` along +x exactly.
#[test]
fn gravity_and_field_terms() {
    let sc = only(&["gravity", "field"]);
    let (m, mut x) = JetModel::with_beads(&sc, 1, 0, 5).unwrap();
    bent_state(&m, &mut x);
    let mut a = vec![0.0; m.dim()];
    m.drift(0.0, &x, &mut a);
    let e0 = sc.spec.forces.field.as_ref().unwrap().potential_v / sc.spec.setup.collector_distance_m;
    let want = 9.80665 + m.derived.charge * e0 / m.derived.mass;
    for k in 0..5 {
        assert!((a[15 + 3 * k] - want).abs() < 1e-12 * want && a[16 + 3 * k] == 0.0 && a[17 + 3 * k] == 0.0);
        assert_eq!(&a[3 * k..3 * k + 3], &x[15 + 3 * k..18 + 3 * k], "dr/dt = v");
    }
}

/// Coulomb alone against a hand-written pair sum over the beads and the nozzle point
/// (charge q*, at the origin), inverse-square law, `1/(4πε₀)` in SI. Tolerance 1e-12
/// relative: the kernels agree with the scalar oracle to that level.
#[test]
fn coulomb_term_matches_a_pair_sum() {
    use jetsde::jet::params::COULOMB_K;
    let sc = only(&["coulomb"]);
    let (m, mut x) = JetModel::with_beads(&sc, 1, 0, 5).unwrap();
    bent_state(&m, &mut x);
    let mut a = vec![0.0; m.dim()];
    m.drift(0.0, &x, &mut a);
    let q = m.derived.charge;
    let mut pts = vec![nalgebra::Vector3::zeros()];
    pts.extend((1..=5).map(|k| JetModel::r(&x, k)));
    for k in 1..=5 {
        let mut f = nalgebra::Vector3::zeros();
        for (j, p) in pts.iter().enumerate() {
            if j != k {
                let d = pts[k] - p;
                f += d * (COULOMB_K * q * q / d.norm().powi(3));
            }
        }
        let acc = f / m.derived.mass;
        let got = nalgebra::Vector3::new(a[15 + 3 * (k - 1)], a[16 + 3 * (k - 1)], a[17 + 3 * (k - 1)]);
        assert!((got - acc).norm() < 1e-12 * acc.norm(), "bead {k}: {got:?} vs {acc:?}");
    }
}

/// The dissipative (v, σ) block (methods.md §0.2 item 4): with only the viscoelastic term and
/// the nozzle at rest, `E = ½Σ m v² + Σ V σ²/(2G)` obeys `dE/dt = −Σ V σ²/μ` *exactly* at any
/// state (the `A σ l̇` work of the force cancels the elastic part of the stress rate), so the
/// block's energy decays. Checked on a bent, moving, stressed chain to 1e-10 relative.
#[test]
fn viscoelastic_block_energy_decays() {
    let sc = only(&["viscoelastic"]);
    let (m, mut x) = JetModel::with_beads(&sc, 1, 0, 5).unwrap();
    bent_state(&m, &mut x);
    let n = 5;
    let mut a = vec![0.0; m.dim()];
    m.drift(0.0, &x, &mut a);
    let (mass, vol, g, mu) = (m.derived.mass, m.derived.volume, m.material.elastic_modulus, m.material.viscosity);
    let mut de = 0.0;
    let mut diss = 0.0;
    for k in 0..n {
        for c in 0..3 {
            de += mass * x[3 * n + 3 * k + c] * a[3 * n + 3 * k + c];
        }
        let s = x[6 * n + k];
        de += vol * s * a[6 * n + k] / g;
        diss += vol * s * s / mu;
    }
    assert!(diss > 0.0);
    assert!((de + diss).abs() < 1e-10 * diss, "dE/dt = {de}, -sum V s^2/mu = {}", -diss);
}

/// `run` with an output directory writes the time series and the final snapshot as XYZ and
/// VTK polyline with one point per bead plus the nozzle.
#[test]
fn run_writes_series_and_snapshots() {
    let sc = scene("no-air-jet.toml");
    let dir = std::env::temp_dir().join(format!("jetsde-run-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut c = cfg(SchemeName::HeunWeak2, 1e-8, 5e-4, 1);
    c.print_every = 1e-4;
    let r = run::run(&sc, &c, Some(&dir), &|_| {}).unwrap();
    let series = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    assert_eq!(series.lines().count(), 1 + 1 + 5, "header, t = 0 and five rows");
    let xyz = std::fs::read_to_string(dir.join("final.xyz")).unwrap();
    let count: usize = xyz.lines().next().unwrap().parse().unwrap();
    assert!(count >= 2 && xyz.lines().count() == count + 2 && xyz.lines().nth(2).unwrap().starts_with("N "));
    // Released beads plus the nozzle point; `n` also counts a pending bead, which is not drawn.
    assert!(count == r.last.n + 1 || count == r.last.n, "{count} points for n = {}", r.last.n);
    let vtk = std::fs::read_to_string(dir.join("final.vtk")).unwrap();
    assert!(vtk.starts_with("# vtk DataFile Version 3.0") && vtk.contains(&format!("POINTS {count} double")) && vtk.contains("SCALARS radius"));
}

// ---------------------------------------------------------------------------------------------
// Imposed stretch (methods.md T7(a)) and Kelvin–Voigt through the runner
// ---------------------------------------------------------------------------------------------

/// Stress and strain rate of the single element at the end of a run of `sc`.
fn stretch_end(sc: &Scene, scheme: SchemeName, dt: f64, until: f64) -> (f64, f64, f64) {
    let (m, x) = run::run_to_state(sc, &cfg(scheme, dt, until, 1)).unwrap();
    assert_eq!((m.n(), x.len()), (1, 7));
    (x[6], x[0], x[3])
}

/// Heun's global error on `σ̇ = λ(σ − σ∞)`, `λ = −1/τ`, is exactly `|R(z)^n − e^{nz}| |σ₀ − σ∞|`
/// with `R(z) = 1 + z + z²/2`, `z = λh`. Since `ln R(z) = z − z³/6 + z⁴/8 + …`, its leading
/// term is `n (h/τ)³/6 e^{−t/τ} |σ₀ − σ∞|` = `(t/τ)(h/τ)²/6 · e^{−t/τ} |σ₀ − σ∞|`, the O(h²)
/// bound used below, with 10 % slack for the next term (relative `3h/(4τ)`, 1.9 % at
/// h/τ = 0.025).
fn heun_bound(t: f64, h: f64, tau: f64, jump: f64) -> f64 {
    1.1 * (t / tau) * (h / tau).powi(2) / 6.0 * (-t / tau).exp() * jump.abs()
}

/// `jetsde run experiments/scenes/maxwell-stretch.toml` through the normal runner and scheme
/// (Heun, dt = 1e-5 s = τ/40): the element stretches as `l₀ e^{ε̇t}` (its strain rate
/// `v/x = ε̇` to round-off: a Runge–Kutta step keeps the state on the eigenvector) and
/// `σ(t) = μ ε̇ (1 − e^{−t/τ})` (σ₀ = 0) within Heun's O(h²) global-error bound, at t = τ where
/// that error is largest and at the scene's end 2e-3 s = 5τ; the order on halving h is 2.
/// Also with σ₀ ≠ 0 (`σ₀ e^{−t/τ}` term).
#[test]
fn maxwell_stretch_matches_the_exact_stress() {
    let mut sc = scene("maxwell-stretch.toml");
    let (mu, g, rate, l0) = (2.0, 5000.0, 100.0, 2e-4);
    let tau = mu / g;
    let heun = SchemeName::HeunWeak2;
    let c = RunConfig::from_scene(&sc, None, None, None, None).unwrap();
    assert_eq!((c.scheme, c.dt, c.stop), (heun, 1e-5, Stop::Time(2e-3)));
    for sigma0 in [0.0, -150.0] {
        sc.material.nozzle_stress = sigma0;
        let exact = |t: f64| sigma0 * (-t / tau).exp() + mu * rate * (1.0 - (-t / tau).exp());
        let jump = mu * rate - sigma0;
        for t in [tau, 2e-3] {
            let (s, x, v) = stretch_end(&sc, heun, 1e-5, t);
            let err = (s - exact(t)).abs();
            let bound = heun_bound(t, 1e-5, tau, jump);
            eprintln!("maxwell stretch, sigma0 = {sigma0}: t = {t:e}: sigma = {s}, exact {}, error {err:e}, bound {bound:e}", exact(t));
            assert!(err < bound && err > 0.5 * bound / 1.1, "t = {t}: error {err:e}, Heun bound {bound:e}");
            // Position: Heun on x' = ε̇x, relative error ≈ n (ε̇h)³/6; strain rate to round-off.
            assert!((x / (l0 * (rate * t).exp()) - 1.0).abs() < 1.1 * (t / 1e-5) * (rate * 1e-5f64).powi(3) / 6.0 + 1e-14, "x = {x}");
            assert!((v / x / rate - 1.0).abs() < 1e-13, "v/x = {}", v / x);
        }
    }
    sc.material.nozzle_stress = 0.0;
    let errs: Vec<f64> = [1e-5, 5e-6, 2.5e-6].iter().map(|&h| (stretch_end(&sc, heun, h, tau).0 - mu * rate * (1.0 - (-1.0f64).exp())).abs()).collect();
    for w in errs.windows(2) {
        let order = (w[0] / w[1]).log2();
        eprintln!("maxwell stretch: error {:e} -> {:e}, order {order:.4}", w[0], w[1]);
        assert!((order - 2.0).abs() < 0.05, "observed order {order}");
    }
}

/// Every noiseless scheme integrates the stretched element, at dt = 1e-5 s, t = τ: the
/// first-order ones (EM, and Milstein, which is EM without noise) within their O(h) bound
/// `(t/τ)(h/τ)/2 e^{−t/τ}|σ∞|`; the others within Heun's O(h²) bound: on a linear scalar ODE
/// every second-order two-stage Runge–Kutta method has Heun's `R(z) = 1 + z + z²/2` (Platen
/// and SRA1 without noise, and JETSPIN's stress corrector), and SRA3 is third order.
#[test]
fn every_scheme_integrates_the_stretched_element() {
    let sc = scene("maxwell-stretch.toml");
    let (mu, rate, tau, h) = (2.0, 100.0, 4e-4, 1e-5);
    let exact = mu * rate * (1.0 - (-1.0f64).exp());
    // Every explicit scheme of the registry, and JETSPIN's.
    for s in std::iter::once(jetsde::jet::schemes::LEGACY).chain(SchemeName::ALL) {
        let err = (stretch_end(&sc, s, h, tau).0 - exact).abs();
        let first = s.meta().ode_order == 1.0;
        let bound = if first { 1.1 * (h / tau) / 2.0 * (-1.0f64).exp() * mu * rate } else { heun_bound(tau, h, tau, mu * rate) };
        eprintln!("{}: error {err:e}, bound {bound:e}", s.as_str());
        assert!(err < bound, "{}: error {err:e}, bound {bound:e}", s.as_str());
    }
}

/// Kelvin–Voigt (JETSPIN's rate law) under the imposed stretch: `σ̇ = G ε̇ + μ ε̇²` is constant,
/// so `σ(t) = σ₀ + (G ε̇ + μ ε̇²) t`, and Heun is exact up to round-off (1e-12 relative over
/// 200 steps) because its state stays on the eigenvector (`l̇/l = ε̇` exactly). JETSPIN's
/// scheme is not exact: its trapezoid position update with the new velocity moves `v/x` off
/// `ε̇` by `−(ε̇h)³/4` per step, so the `G l̇/l` term errs by at most
/// `G ε̇ t · (t/h)(ε̇h)³/4` (5e-5 Pa here). Its stress corrector is a full drift evaluation
/// under Kelvin–Voigt: 4 per step.
#[test]
fn kelvin_voigt_stretch_is_linear_in_time() {
    let mut sc = scene("kelvin-voigt-stretch.toml");
    sc.material.nozzle_stress = 30.0;
    let (g, mu, rate, h, t) = (5000.0, 2.0, 100.0, 1e-5, 2e-3);
    let want = 30.0 + (g * rate + mu * rate * rate) * t;
    let (sig, _, _) = stretch_end(&sc, SchemeName::HeunWeak2, h, t);
    assert!((sig - want).abs() < 1e-12 * want, "heun: {sig} vs {want}");
    let (sig, _, _) = stretch_end(&sc, jetsde::jet::schemes::LEGACY, h, t);
    let bound = g * rate * t * (t / h) * (rate * h).powi(3) / 4.0;
    assert!((sig - want).abs() < bound, "legacy: {sig} vs {want}, bound {bound:e}");
    let r = run::run(&sc, &cfg(jetsde::jet::schemes::LEGACY, 1e-5, 1e-4, 1), None, &|_| {}).unwrap();
    assert_eq!(r.drift_evals, 4 * r.steps);
}

/// `run` with an output directory on the stretch scene writes the time series, whose leading
/// bead follows `x = l₀ e^{ε̇t}` and whose stress column the exact Maxwell stress at every
/// printed time; x within Heun's error on `x' = ε̇x`,
/// `(t/h)(ε̇h)³/6` relative (1.7e-9 at t = 1e-4 s); columns are found by name.
#[test]
fn stretch_run_writes_its_timeseries() {
    let sc = scene("maxwell-stretch.toml");
    let dir = std::env::temp_dir().join(format!("jetsde-stretch-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut c = RunConfig::from_scene(&sc, None, None, None, None).unwrap();
    c.print_every = 1e-4;
    let r = run::run(&sc, &c, Some(&dir), &|_| {}).unwrap();
    assert_eq!(r.steps, 200);
    let text = std::fs::read_to_string(dir.join("timeseries.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (ct, cx, cs) = (col("t"), col("x_lead"), col("stress_lead_pa"));
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|v| v.parse().unwrap_or(f64::NAN)).collect()).collect();
    assert_eq!(rows.len(), 21, "t = 0 and 20 rows");
    for row in &rows {
        let want = 2e-4 * (100.0 * row[ct]).exp();
        let bound = 1.1 * (row[ct] / 1e-5) * 1e-9 / 6.0 + 1e-14;
        assert!((row[cx] / want - 1.0).abs() < bound, "t = {}: x = {} vs {want}", row[ct], row[cx]);
        // σ = μ ε̇ (1 − e^{−t/τ}) (σ₀ = 0, μ ε̇ = 200 Pa, τ = 4e-4 s), within Heun's leading
        // global error (t/τ)(h/τ)² e^{−t/τ} |σ∞ − σ₀| / 6 plus 10 % (see the stress tests).
        let tau = 4e-4;
        let sig = 200.0 * (1.0 - (-row[ct] / tau).exp());
        let sbound = 1.1 * (row[ct] / tau) * (1e-5f64 / tau).powi(2) * (-row[ct] / tau).exp() * 200.0 / 6.0 + 1e-9;
        assert!((row[cs] - sig).abs() <= sbound, "t = {}: σ = {} vs {sig} (bound {sbound})", row[ct], row[cs]);
    }
}

/// Kelvin–Voigt on the jet with insertions, through every noiseless scheme (generic schemes
/// with one drift evaluation per stage, and JETSPIN's, whose stress corrector calls
/// `stress_rate`, a full drift under Kelvin–Voigt), and with drag and lift but no noise: the
/// runs stay finite and insert beads.
#[test]
fn kelvin_voigt_jet_runs_with_every_noiseless_scheme() {
    let kv = Some(jetsde::jet::scene::ViscoelasticTable { model: jetsde::jet::scene::StressModel::KelvinVoigt });
    let mut sc = scene("no-air-jet.toml");
    sc.spec.forces.viscoelastic = kv.clone();
    for s in [jetsde::jet::schemes::LEGACY, SchemeName::Em, SchemeName::Sra3, SchemeName::HeunWeak2] {
        let r = run::run(&sc, &cfg(s, 1e-8, 1e-4, 3), None, &|_| {}).unwrap();
        assert!(r.last.lambda.is_finite() && r.last.n >= 2, "{}: {:?}", s.as_str(), r.last);
    }
    let mut air = scene("paper-case-2.toml");
    air.spec.forces.noise = None;
    air.spec.forces.viscoelastic = kv;
    let r = run::run(&air, &cfg(jetsde::jet::schemes::LEGACY, 1e-8, 1e-4, 3), None, &|_| {}).unwrap();
    assert!(r.last.lambda.is_finite() && r.last.n >= 2, "{:?}", r.last);
}

/// The random force is a velocity diffusion: with every other force off and no events, one
/// bead's velocity after T has Var v_c = 2 D_v T per component whatever the step (the
/// increments' variance is exactly h). Checked with legacy-jetspin at Δt = 1e-7 and 1e-8 s:
/// 400 trajectories × 3 components give the variance to ±2·√(2/1200) ≈ ±8 % (95 %).
#[test]
fn noise_variance_does_not_depend_on_the_step() {
    let mut sc = only(&[]);
    sc.spec.forces.noise = Some(jetsde::jet::scene::NoiseTable { intensity_m2_s3: Some(1.0), jetspin_amplitude: None });
    sc.spec.events.insertion = false;
    sc.spec.events.collector = false;
    let t_end = 1e-4;
    for dt in [1e-7, 1e-8] {
        let (mut s2, mut k) = (0.0, 0usize);
        for i in 0..400 {
            let mut c = cfg(jetsde::jet::schemes::LEGACY, dt, t_end, 11);
            c.trajectory = i;
            let (m, x) = run::run_to_state(&sc, &c).unwrap();
            assert_eq!(m.n(), 1);
            for comp in 0..3 {
                s2 += x[3 + comp] * x[3 + comp];
                k += 1;
            }
        }
        let var = s2 / k as f64;
        let want = 2.0 * 1.0 * t_end;
        assert!((var / want - 1.0).abs() < 0.08, "dt = {dt}: Var v = {var:e}, want {want:e}");
    }
}

/// A library caller can match the divergence: `run` returns `Error::NonFinite` with the
/// time, the step number, the bead and the block, consistent with the step length; the
/// diagnosis (`diagnose_failure`, a guarded re-run of the same path) names a force term of the
/// model at that bead. (tests/jet_scenes/diverges.toml: τ = 1e-8 s under EM at h = 1e-6 s,
/// h/τ = 100, no collector: the stress relaxation amplifies by ≈ 99 a step.)
#[test]
fn a_divergence_is_a_typed_error_with_its_bead_and_term() {
    use jetsde::error::Error;
    let sc = Scene::load(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/jet_scenes/diverges.toml")).unwrap();
    let c = cfg(SchemeName::Em, 1e-6, 0.01, 317);
    let e = run::run(&sc, &c, None, &|_| {}).expect_err("the scene diverges");
    let Error::NonFinite { trajectory, t, h, step, bead, block, value, diagnosis: None } = e else { panic!("not an undiagnosed NonFinite: {e}") };
    assert!(!value.is_finite() && ["position", "velocity", "stress"].contains(&block), "{block} = {value}");
    assert_eq!(trajectory, 0);
    assert!((t - step as f64 * h).abs() < 1e-9 * t, "t = {t:e} is not step {step} × h = {h:e}");
    let e = jetsde::study::jet::diagnose::diagnose_failure(&sc, &c, Error::NonFinite { trajectory, t, h, step, bead, block, value, diagnosis: None });
    let Error::NonFinite { bead: b2, step: s2, diagnosis: Some(d), .. } = e else { panic!("not diagnosed: {e}") };
    assert_eq!((b2, s2), (bead, step));
    assert!(jetsde::jet::model::Terms::NAMES.contains(&d.term), "{}", d.term);
}
