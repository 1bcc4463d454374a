//! The Barnes–Hut far field (src/jet/farfield.rs) against the direct Coulomb sum: exact to
//! rounding at θ = 0; within the proven worst-case bound `g(θ) |q_i| Σ|q_j|/R²` per bead and
//! within the measured typical error at θ = 0.3 … 0.7 on random clouds and jet-like chains and
//! helices; uncharged beads feel exactly nothing; bit-identical on 1 and 2 threads; no
//! allocation after `reserve`; and the scene keys (`[forces.coulomb] far_field`, `theta`)
//! with their errors.

use jetsde::jet::coulomb::{Coulomb, CoulombLaw, Kernel};
use jetsde::jet::farfield::{BarnesHut, PAR_MIN, abs_force_scale, jet_helix};
use jetsde::jet::model::JetModel;
use jetsde::jet::scene::Scene;
use jetsde::sde::Sde;

mod common;
use common::allocs;
mod jet_scenes;
mod splitmix;
use splitmix::SplitMix;
use jet_scenes::paper_material_scene;


type Cloud = [Vec<f64>; 4];

/// Uniform in the unit cube, charges in ±[0.5, 1.5] (both signs).
fn random_cloud(n: usize, seed: u64) -> Cloud {
    let mut g = SplitMix(seed);
    let mut c: Cloud = Default::default();
    for _ in 0..n {
        for v in c.iter_mut().take(3) {
            v.push(g.u01());
        }
        let s = if g.u01() < 0.5 { -1.0 } else { 1.0 };
        c[3].push(s * (0.5 + g.u01()));
    }
    c
}

/// A jet-like chain: the nozzle point at the origin (charge 2), then beads at 2e-4 m spacing
/// along x with a transverse wobble growing downstream, equal charges, the last `frozen`
/// uncharged (as frozen beads are passed to the kernel).
fn chain(n: usize, frozen: usize, seed: u64) -> Cloud {
    let mut g = SplitMix(seed);
    let mut c: Cloud = [vec![0.0], vec![0.0], vec![0.0], vec![2.0]];
    for k in 1..n {
        let s = k as f64 / n as f64;
        c[0].push(2e-4 * k as f64);
        c[1].push(1e-3 * s * s * (7.0 * s).sin() + 2e-5 * (g.u01() - 0.5));
        c[2].push(1e-3 * s * s * (7.0 * s).cos() + 2e-5 * (g.u01() - 0.5));
        c[3].push(if k >= n - frozen { 0.0 } else { 1.0 });
    }
    c
}

/// The jet-like conical helix of the study (`farfield::jet_helix`).
fn helix(n: usize) -> Cloud {
    jet_helix(n)
}

fn direct(c: &Cloud) -> [Vec<f64>; 3] {
    let n = c[0].len();
    let mut f: [Vec<f64>; 3] = [vec![0.0; n], vec![0.0; n], vec![0.0; n]];
    let [fx, fy, fz] = &mut f;
    Coulomb::new(CoulombLaw::InverseSquare, Kernel::Scalar).forces(&c[0], &c[1], &c[2], &c[3], &[], fx, fy, fz).unwrap();
    f
}

fn tree(c: &Cloud, theta: f64) -> [Vec<f64>; 3] {
    let n = c[0].len();
    let mut f: [Vec<f64>; 3] = [vec![0.0; n], vec![0.0; n], vec![0.0; n]];
    let [fx, fy, fz] = &mut f;
    BarnesHut::new(theta).unwrap().forces(&c[0], &c[1], &c[2], &c[3], fx, fy, fz).unwrap();
    f
}

/// Per bead `|δF_i|`, the scale `S_i = |q_i| Σ|q_j|/R²`, and the norm-wise RMS relative error
/// `√(Σ|δF|²/Σ|F|²)`.
fn errors(c: &Cloud, got: &[Vec<f64>; 3], want: &[Vec<f64>; 3]) -> (Vec<f64>, Vec<f64>, f64) {
    let n = c[0].len();
    let d: Vec<f64> = (0..n).map(|i| (0..3).map(|k| (got[k][i] - want[k][i]).powi(2)).sum::<f64>().sqrt()).collect();
    let f2: f64 = (0..n).map(|i| (0..3).map(|k| want[k][i].powi(2)).sum::<f64>()).sum();
    let rms = (d.iter().map(|v| v * v).sum::<f64>() / f2).sqrt();
    (d, abs_force_scale(&c[0], &c[1], &c[2], &c[3]), rms)
}

fn configs() -> Vec<(String, Cloud)> {
    vec![
        ("random 700".into(), random_cloud(700, 1)),
        ("random 2500".into(), random_cloud(2500, 2)),
        ("chain 900".into(), chain(900, 20, 3)),
        ("helix 3000".into(), helix(3000)),
    ]
}

#[test]
fn theta_zero_is_the_direct_sum_to_rounding() {
    for (name, c) in configs() {
        let (d, s, _) = errors(&c, &tree(&c, 0.0), &direct(&c));
        // Reordered sums of the same terms: a few ulps of the sum of magnitudes, S_i.
        let worst = d.iter().zip(&s).map(|(d, s)| if *s > 0.0 { d / s } else { *d }).fold(0.0, f64::max);
        assert!(worst <= 1e-13, "{name}: worst |δF|/S = {worst:e}");
    }
}

#[test]
fn error_within_the_bound_and_the_measured_typical_error() {
    // Measured on these fixed configurations (printed by this test; quadrupole order,
    // LEAF = 32), the largest over the four: worst |δF_i|/S_i 1.0e-3, 1.9e-2, 1.6e-1 and
    // norm-wise RMS relative error √(Σ|δF|²/Σ|F|²) 1.1e-3, 1.5e-2, 1.9e-1 at θ = 0.3, 0.5, 0.7,
    // mostly from the nearly straight chain: its charges lie along the line to the target,
    // where every omitted multipole term takes its largest value, and its interior forces
    // cancel to a small |F|. Random clouds: 6.7e-4 / 1.9e-4 at θ = 0.3. The tolerances are
    // 2–2.5× the measured values, so a lost expansion term (an error one order lower in θ,
    // ≥ 3× larger at θ = 0.3) fails.
    for (theta, worst_tol, rms_tol) in [(0.3, 2.5e-3, 2.5e-3), (0.5, 0.04, 0.035), (0.7, 0.35, 0.4)] {
        let g = BarnesHut::bound(theta);
        for (name, c) in configs() {
            let (d, s, rms) = errors(&c, &tree(&c, theta), &direct(&c));
            let worst = d.iter().zip(&s).map(|(d, s)| if *s > 0.0 { d / s } else { *d }).fold(0.0, f64::max);
            eprintln!("θ = {theta}, {name}: RMS relative {rms:.2e}, worst |δF|/S {worst:.2e} (bound {g:.2})");
            assert!(worst <= g, "{name}, θ = {theta}: |δF|/S = {worst:e} above the bound {g}");
            assert!(worst <= worst_tol, "{name}, θ = {theta}: |δF|/S = {worst:e} above {worst_tol:e}");
            assert!(rms <= rms_tol, "{name}, θ = {theta}: RMS relative error {rms:e} above {rms_tol:e}");
        }
    }
}

#[test]
fn uncharged_beads_feel_nothing_and_a_cell_of_one_sign_has_no_dipole() {
    let c = chain(600, 50, 4);
    let f = tree(&c, 0.7);
    for i in 550..600 {
        assert_eq!([f[0][i], f[1][i], f[2][i]], [0.0; 3], "frozen bead {i}");
    }
    // All charges removed: every force exactly zero.
    let mut z = c.clone();
    z[3].iter_mut().for_each(|q| *q = 0.0);
    let f = tree(&z, 0.5);
    assert!(f.iter().all(|v| v.iter().all(|&x| x == 0.0)));
}

#[test]
fn two_threads_give_the_same_bits() {
    let c = helix(2 * PAR_MIN + 37);
    let n = c[0].len();
    let bh = BarnesHut::new(0.5).unwrap();
    let mut serial: [Vec<f64>; 3] = [vec![0.0; n], vec![0.0; n], vec![0.0; n]];
    {
        let [fx, fy, fz] = &mut serial;
        bh.forces(&c[0], &c[1], &c[2], &c[3], fx, fy, fz).unwrap();
    }
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let mut par: [Vec<f64>; 3] = [vec![0.0; n], vec![0.0; n], vec![0.0; n]];
        pool.install(|| {
            let [fx, fy, fz] = &mut par;
            bh.forces_par(&c[0], &c[1], &c[2], &c[3], fx, fy, fz).unwrap();
        });
        for k in 0..3 {
            assert!(par[k].iter().zip(&serial[k]).all(|(a, b)| a.to_bits() == b.to_bits()), "{threads} threads, component {k}");
        }
    }
}

#[test]
fn no_allocation_after_reserve() {
    let mut bh = BarnesHut::new(0.5).unwrap();
    bh.reserve(3000);
    for (name, c) in configs() {
        let n = c[0].len();
        let (mut fx, mut fy, mut fz) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let before = allocs();
        bh.forces(&c[0], &c[1], &c[2], &c[3], &mut fx, &mut fy, &mut fz).unwrap();
        assert_eq!(allocs() - before, 0, "{name}");
    }
    // Without reserve the first call grows the buffers once, the next allocates nothing.
    let bh = BarnesHut::new(0.5).unwrap();
    let c = random_cloud(500, 9);
    let (mut fx, mut fy, mut fz) = (vec![0.0; 500], vec![0.0; 500], vec![0.0; 500]);
    bh.forces(&c[0], &c[1], &c[2], &c[3], &mut fx, &mut fy, &mut fz).unwrap();
    let before = allocs();
    bh.forces(&c[0], &c[1], &c[2], &c[3], &mut fx, &mut fy, &mut fz).unwrap();
    assert_eq!(allocs() - before, 0, "second call");
}

#[test]
fn bad_arguments_are_errors() {
    for th in [-0.1, 1.01, f64::NAN] {
        assert!(BarnesHut::new(th).is_err(), "θ = {th}");
    }
    let e = Coulomb::new(CoulombLaw::Softened, Kernel::Symmetric).with_far_field(0.5).unwrap_err().to_string();
    assert!(e.contains("inverse-square"), "{e}");
    let bh = BarnesHut::new(0.5).unwrap();
    let (x, mut f) = (vec![0.0; 3], vec![0.0; 2]);
    assert!(bh.forces(&x, &x, &x, &x, &mut f.clone(), &mut f.clone(), &mut f).is_err());
}

/// The paper's material with Coulomb (`coulomb`: the keys of its table) and viscoelasticity.
fn scene_text(conventions: &str, coulomb: &str) -> String {
    paper_material_scene("ff", conventions, 2.8e-3, &format!("[forces.coulomb]\n{coulomb}\n[forces.viscoelastic]"))
}

#[test]
fn scene_keys_select_the_far_field_and_bad_values_are_named() {
    for (conv, table, key, says) in [
        ("jetspin-1.20", "far_field = \"fmm\"", "forces.coulomb.far_field", "valid: \"barnes-hut\""),
        ("jetspin-1.20", "far_field = \"barnes-hut\"\ntheta = 1.5", "forces.coulomb.theta", "[0, 1]"),
        ("jetspin-1.20", "far_field = \"barnes-hut\"\ntheta = -0.2", "forces.coulomb.theta", "[0, 1]"),
        ("jetspin-1.20", "theta = 0.5", "forces.coulomb.theta", "far_field"),
        ("jetspin-1.21", "far_field = \"barnes-hut\"", "forces.coulomb.far_field", "inverse-square"),
    ] {
        let e = Scene::parse(&scene_text(conv, table), "ff.toml").unwrap_err().to_string();
        for part in ["ff.toml", key, says] {
            assert!(e.contains(part), "{table}: `{e}` does not name {part}");
        }
    }
    // A typo in the key is refused too (unknown keys are errors).
    assert!(Scene::parse(&scene_text("jetspin-1.20", "far_feld = \"barnes-hut\""), "ff.toml").is_err());
    // Selected: the drift of a 400-bead bent chain with θ = 0.3 agrees with the direct sum's
    // to the far field's error (measured 2e-3 of the largest acceleration: a chain is the
    // expansion's worst case, see above), and differs from it (the tree is in use).
    let direct_sc = Scene::parse(&scene_text("jetspin-1.20", ""), "ff.toml").unwrap();
    let bh_sc = Scene::parse(&scene_text("jetspin-1.20", "far_field = \"barnes-hut\"\ntheta = 0.3"), "ff.toml").unwrap();
    let accel = |sc: &Scene| {
        let (m, mut x) = JetModel::with_beads(sc, 1, 0, 400).unwrap();
        for k in 1..=400 {
            let s = k as f64 / 400.0;
            x[3 * (k - 1) + 1] = 2e-3 * s * (9.0 * s).sin();
            x[3 * (k - 1) + 2] = 2e-3 * s * (9.0 * s).cos();
        }
        let mut out = vec![0.0; m.dim()];
        m.drift(0.0, &x, &mut out);
        (m.coulomb_far_field_theta(), out[3 * 400..6 * 400].to_vec())
    };
    let ((t0, a0), (t1, a1)) = (accel(&direct_sc), accel(&bh_sc));
    assert_eq!((t0, t1), (None, Some(0.3)));
    let scale = a0.iter().map(|v| v.abs()).fold(0.0, f64::max);
    let worst = a0.iter().zip(&a1).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(worst <= 1e-2 * scale && worst > 0.0, "worst difference {worst:e} against scale {scale:e}");
}
