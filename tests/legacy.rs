//! `legacy-jetspin` evaluates `a₊` and `a₋` with one geometry pass and one Coulomb sum (their
//! supporting states share positions and stresses), and skips `a₋` without noise. Checked here:
//! the shared form gives the same values (`==` on every `f64`, so ±0 count as equal) as the
//! plain three-evaluation form, step after step, on bent, moving, stressed jets with a pending
//! bead and frozen beads, under every stress law, both Coulomb laws, with and without noise and
//! air; and its step allocates nothing.

use jetsde::jet::legacy::LegacyJetspin;
use jetsde::jet::model::{JetModel, Pending};
use jetsde::jet::params::CoulombLaw;
use jetsde::jet::run::{self, RunConfig, Stop};
use jetsde::jet::scene::{Scene, StressModel};
use jetsde::scheme::Scheme;
use jetsde::sde::{Diffusion, Sde};

mod common;
mod splitmix;
use splitmix::SplitMix;
use common::allocs;

fn case2() -> Scene {
    Scene::load(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/scenes/paper-case-2.toml")).unwrap()
}


/// A bent chain of `n` beads (±40 % of l_step off the line), velocities up to 1 m/s, stresses
/// ±500 Pa, a pending bead, and the last `frozen` beads frozen (as at the collector).
fn state(sc: &Scene, n: usize, frozen: usize, seed: u64) -> (JetModel, Vec<f64>) {
    let (mut m, mut x) = JetModel::with_beads(sc, 1, 0, n).unwrap();
    let l = m.material.segment_length;
    let mut g = SplitMix(seed);
    for k in 1..=n {
        for c in 0..3 {
            x[3 * (k - 1) + c] += 0.4 * l * g.sym();
            x[3 * n + 3 * (k - 1) + c] = g.sym();
        }
        x[6 * n + k - 1] = 500.0 * g.sym();
    }
    for k in n - frozen..n {
        m.beads.frozen[k] = true;
    }
    m.rebuild_noise();
    m.pending = Some(Pending { id: 10_000 });
    // Bead 1 inside the charge ramp (1.5 l ≤ |r₁ − r₀| < 2 l), so the pending charge is partial.
    x[0] = 1.7 * l;
    (m, x)
}

/// `steps` steps of both forms from `x0`, compared after each.
fn compare(m: &JetModel, x0: &[f64], steps: usize, what: &str) {
    let h: f64 = 1e-8;
    let d = m.diffusion().noise_dim();
    let mut g = SplitMix(99);
    let (mut shared, mut plain) = (LegacyJetspin::new(m), LegacyJetspin::plain(m));
    let (mut xs, mut xp) = (x0.to_vec(), x0.to_vec());
    for step in 0..steps {
        let dw: Vec<f64> = (0..d).map(|_| h.sqrt() * g.sym()).collect();
        let dz: Vec<f64> = dw.iter().map(|w| h * (0.5 * w + (h / 12.0).sqrt() * g.sym())).collect();
        let t = step as f64 * h;
        shared.step(m, t, h, &mut xs, &dw, &dz);
        plain.step(m, t, h, &mut xp, &dw, &dz);
        assert!(xs.iter().all(|v| v.is_finite()), "{what}: non-finite state");
        if let Some(i) = (0..xs.len()).find(|&i| xs[i] != xp[i]) {
            panic!("{what}, step {step}: component {i} of {}: shared {:e} vs plain {:e}", xs.len(), xs[i], xp[i]);
        }
    }
    // The comparison saw motion: the state changed.
    assert!(xs != x0, "{what}: the state did not move");
}

#[test]
fn shared_supporting_values_equal_the_plain_form() {
    for law in [CoulombLaw::InverseSquare, CoulombLaw::Softened] {
        for noise in [true, false] {
            let mut sc = case2();
            sc.conventions.coulomb = law;
            if !noise {
                sc.spec.forces.noise = None;
            }
            let (m, x) = state(&sc, 40, 3, 5);
            compare(&m, &x, 20, &format!("{law:?}, noise {noise}"));
            // Above the Coulomb kernel's two-block threshold (another summation order).
            let (m, x) = state(&sc, 170, 0, 6);
            compare(&m, &x, 3, &format!("{law:?}, noise {noise}, n = 170"));
        }
    }
    // Kelvin–Voigt (noiseless by the scene rules): its stress rate reads the accelerations.
    let mut sc = case2();
    sc.spec.forces.noise = None;
    sc.spec.forces.viscoelastic.as_mut().unwrap().model = StressModel::KelvinVoigt;
    let (m, x) = state(&sc, 30, 2, 7);
    compare(&m, &x, 10, "kelvin-voigt");
    // Noise without air (an explicit intensity; no drag or lift: a± then agree but for ldot).
    let mut sc = case2();
    sc.spec.air = None;
    sc.air = None;
    sc.spec.forces.drag = None;
    sc.spec.forces.lift = None;
    sc.spec.forces.noise.as_mut().unwrap().jetspin_amplitude = None;
    sc.spec.forces.noise.as_mut().unwrap().intensity_m2_s3 = Some(1e-3);
    let (m, x) = state(&sc, 30, 0, 8);
    compare(&m, &x, 10, "noise without air");
}

/// A real case II state (run with the shared form to 2 ms, insertions included).
#[test]
fn shared_form_on_a_case2_run_state() {
    let sc = case2();
    let cfg = RunConfig { scheme: jetsde::jet::schemes::LEGACY, dt: 1e-7, stop: Stop::Time(2e-3), seed: 317, trajectory: 0, print_every: 1e-3, ..Default::default() };
    let (m, x) = run::run_to_state(&sc, &cfg).unwrap();
    assert!(m.n() > 5, "beads were inserted: {}", m.n());
    compare(&m, &x, 20, "case II at 2 ms");
}

/// The shared step allocates nothing (with noise: `drift_pair`; without: one drift and a copy).
#[test]
fn shared_step_does_not_allocate() {
    for noise in [true, false] {
        let mut sc = case2();
        if !noise {
            sc.spec.forces.noise = None;
        }
        for n in [40, 170] {
            let (m, mut x) = state(&sc, n, 2, 9);
            let d = m.diffusion().noise_dim();
            let (dw, dz) = (vec![1e-5; d], vec![1e-13; d]);
            let mut s = LegacyJetspin::new(&m);
            s.step(&m, 0.0, 1e-8, &mut x, &dw, &dz);
            let before = allocs();
            for k in 0..5 {
                s.step(&m, k as f64 * 1e-8, 1e-8, &mut x, &dw, &dz);
            }
            assert_eq!(allocs() - before, 0, "noise {noise}, n = {n}");
        }
    }
}
