//! The dense Coulomb kernel (`jetsde::jet::coulomb`): every kernel against the scalar oracle,
//! the parallel form against the serial one, Newton's third law, hand-computed cases for both
//! laws, and the exclusion of uncharged (frozen) beads; for the symmetric (each-pair-once)
//! kernels also jet-like geometries, thread-count and scheduling independence, and the block
//! buffers (no allocation after `reserve`).
//!
//! Tolerances: kernels differ from the oracle only by summation order and by a few ulp in the
//! weights (`1/R` Newton-refined, or `q_i q_j / den` in one division instead of `q_i · q_j/den`).
//! Each component is therefore compared relative to the force magnitude `|F_i|` at 1e-12. A
//! wrong weight, a missed pair or a wrong radius misses by orders of magnitude more. Beads with
//! `F_i = 0` in the oracle must be exactly 0 in all. The jet-like test adds a floor to that
//! norm (see `jet_like_geometries_symmetric_against_scalar`).

mod common;

use common::allocs;
use jetsde::brownian::rng::{KeyedRng, combine};
use jetsde::jet::coulomb::{Coulomb, CoulombLaw, Kernel, SYM_SPLIT_MIN, SimdPath};
use rand_core::Rng;

const LAWS: [CoulombLaw; 2] = [CoulombLaw::InverseSquare, CoulombLaw::Softened];
const SIZES: [usize; 11] = [1, 2, 3, 7, 8, 9, 15, 16, 17, 150, 1000];
const REL_TOL: f64 = 1e-12;

/// Structure-of-arrays bead state.
#[derive(Clone, Debug)]
struct Cloud {
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    q: Vec<f64>,
    a: Vec<f64>,
}

fn uniform(rng: &mut KeyedRng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// n beads uniform in the unit cube, charges in ±[0.5, 1.5) (or all 1 if `equal`), radii in
/// [0.01, 0.11). Unless `plain`: every fifth bead (from 3) is uncharged, and for n ≥ 3
/// bead n−1 sits exactly on bead n/2 (a coincident pair, R = 0).
fn cloud(seed: u64, n: usize, equal: bool, plain: bool) -> Cloud {
    let mut rng = KeyedRng::new(combine(seed, n as u64));
    let mut c = Cloud { x: vec![], y: vec![], z: vec![], q: vec![], a: vec![] };
    for i in 0..n {
        c.x.push(uniform(&mut rng));
        c.y.push(uniform(&mut rng));
        c.z.push(uniform(&mut rng));
        let sign = if rng.next_u64() & 1 == 0 { 1.0 } else { -1.0 };
        let q = if equal { 1.0 } else { sign * (0.5 + uniform(&mut rng)) };
        c.q.push(if !plain && i % 5 == 3 { 0.0 } else { q });
        c.a.push(0.01 + 0.1 * uniform(&mut rng));
    }
    if !plain && n >= 3 {
        let (s, d) = (n / 2, n - 1);
        c.x[d] = c.x[s];
        c.y[d] = c.y[s];
        c.z[d] = c.z[s];
    }
    c
}

type F3 = (Vec<f64>, Vec<f64>, Vec<f64>);

fn run(k: &Coulomb, c: &Cloud, par: bool) -> F3 {
    let n = c.x.len();
    let (mut fx, mut fy, mut fz) = (vec![f64::NAN; n], vec![f64::NAN; n], vec![f64::NAN; n]);
    if par {
        k.forces_par(&c.x, &c.y, &c.z, &c.q, &c.a, &mut fx, &mut fy, &mut fz).unwrap();
    } else {
        k.forces(&c.x, &c.y, &c.z, &c.q, &c.a, &mut fx, &mut fy, &mut fz).unwrap();
    }
    (fx, fy, fz)
}

/// Largest `|F − G|_component / |G_i|` over beads; exact agreement is required where `G_i = 0`.
#[track_caller]
fn max_rel_err(f: &F3, g: &F3, what: &str) -> f64 {
    let mut worst: f64 = 0.0;
    for i in 0..g.0.len() {
        let gm = (g.0[i] * g.0[i] + g.1[i] * g.1[i] + g.2[i] * g.2[i]).sqrt();
        let d = [(f.0[i] - g.0[i]).abs(), (f.1[i] - g.1[i]).abs(), (f.2[i] - g.2[i]).abs()];
        assert!(gm.is_finite() && d.iter().all(|v| v.is_finite()), "{what}: non-finite force at bead {i}");
        if gm == 0.0 {
            assert_eq!((f.0[i], f.1[i], f.2[i]), (0.0, 0.0, 0.0), "{what}: bead {i} should feel no force");
        } else {
            worst = worst.max(d[0].max(d[1]).max(d[2]) / gm);
        }
    }
    worst
}

fn pool(n: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap()
}

/// Every implementation available on this machine except the oracle, by name: full rows
/// (lanes, simd) and symmetric (each pair once), each SIMD form also pinned to every path this
/// CPU runs, so that an AVX-512 machine tests its AVX-512 and AVX2 paths.
fn kernels(law: CoulombLaw) -> Vec<(String, Coulomb)> {
    let mut v = vec![
        ("lanes".to_string(), Coulomb::new(law, Kernel::Lanes)),
        ("simd(best)".to_string(), Coulomb::new(law, Kernel::Simd)),
        ("sym-lanes".to_string(), Coulomb::new(law, Kernel::SymmetricLanes)),
        ("sym(best)".to_string(), Coulomb::new(law, Kernel::Symmetric)),
    ];
    for p in SimdPath::ALL {
        if let Ok(k) = Coulomb::with_simd_path(law, p) {
            v.push((format!("simd({})", p.name()), k));
        }
        if let Ok(k) = Coulomb::symmetric_with_simd_path(law, p) {
            v.push((format!("sym({})", p.name()), k));
        }
    }
    v
}

/// The symmetric kernels only (as in [`kernels`]).
fn symmetric_kernels(law: CoulombLaw) -> Vec<(String, Coulomb)> {
    kernels(law).into_iter().filter(|(_, k)| k.kernel().is_symmetric()).collect()
}

#[test]
fn all_kernels_agree_with_scalar_serial_and_parallel() {
    let two = pool(2);
    for law in LAWS {
        let oracle = Coulomb::new(law, Kernel::Scalar);
        for (name, k) in kernels(law) {
            let mut worst: f64 = 0.0;
            for &n in &SIZES {
                let c = cloud(11, n, false, false);
                let g = run(&oracle, &c, false);
                let f = run(&k, &c, false);
                let what = format!("{name} {law:?} n={n}");
                let e = max_rel_err(&f, &g, &what);
                assert!(e <= REL_TOL, "{what}: relative error {e:e} > {REL_TOL:e}");
                worst = worst.max(e);
                // Parallel on 2 threads: the very same bits as the serial call.
                let p = two.install(|| run(&k, &c, true));
                for (s, t) in [(&f.0, &p.0), (&f.1, &p.1), (&f.2, &p.2)] {
                    assert!(s.iter().zip(t).all(|(u, v)| u.to_bits() == v.to_bits()), "{what}: parallel differs from serial");
                }
            }
            eprintln!("{name:12} {law:?}: max relative error vs scalar {worst:.2e}");
        }
        // The parallel oracle is also bit-identical to the serial oracle.
        let c = cloud(12, 1000, false, false);
        assert_eq!(run(&oracle, &c, false), two.install(|| run(&oracle, &c, true)));
    }
}

#[test]
fn kernel_best_is_symmetric_on_the_best_simd_path() {
    let has = SimdPath::detect();
    assert_eq!(Kernel::best(), Kernel::Symmetric);
    assert_eq!(Coulomb::new(CoulombLaw::Softened, Kernel::Symmetric).simd_path(), has);
    assert_eq!(Coulomb::new(CoulombLaw::Softened, Kernel::Simd).simd_path(), has);
    assert_eq!(Coulomb::new(CoulombLaw::Softened, Kernel::Lanes).simd_path(), None);
    assert_eq!(Coulomb::new(CoulombLaw::Softened, Kernel::SymmetricLanes).simd_path(), None);
    // The 1/R² symmetric kernel takes the rsqrt form of AVX2 (faster there), nothing else does.
    let inv_sym = Coulomb::new(CoulombLaw::InverseSquare, Kernel::Symmetric).simd_path();
    assert_eq!(inv_sym, if has == Some(SimdPath::Avx2) { Some(SimdPath::Avx2Rsqrt) } else { has });
    assert_eq!(Coulomb::new(CoulombLaw::InverseSquare, Kernel::Simd).simd_path(), has);
    // An unsupported path is refused, for both kernel families.
    for p in SimdPath::ALL {
        assert_eq!(Coulomb::with_simd_path(CoulombLaw::Softened, p).is_ok(), p.supported());
        assert_eq!(Coulomb::symmetric_with_simd_path(CoulombLaw::Softened, p).is_ok(), p.supported());
    }
}

#[test]
fn newtons_third_law_holds_to_round_off() {
    for law in LAWS {
        for equal in [true, false] {
            for &n in &[2usize, 9, 17, 150, 1000] {
                let c = cloud(21, n, equal, false);
                // Scale: Σ_i Σ_j |q_i q_j| / D_ij², the sum of the magnitudes being cancelled.
                let mut scale = 0.0;
                for i in 0..n {
                    for j in 0..n {
                        let r = ((c.x[i] - c.x[j]).powi(2) + (c.y[i] - c.y[j]).powi(2) + (c.z[i] - c.z[j]).powi(2)).sqrt();
                        if i != j && r >= 1e-30 {
                            let d = if law == CoulombLaw::Softened { r + c.a[i.min(j)] } else { r };
                            scale += (c.q[i] * c.q[j]).abs() / (d * d);
                        }
                    }
                }
                for (name, k) in kernels(law).into_iter().chain([("scalar".to_string(), Coulomb::new(law, Kernel::Scalar))]) {
                    let f = run(&k, &c, false);
                    for (comp, v) in [("x", &f.0), ("y", &f.1), ("z", &f.2)] {
                        let s: f64 = v.iter().sum();
                        assert!(
                            s.abs() <= 1e-13 * scale,
                            "{name} {law:?} n={n} equal={equal}: Σ F_{comp} = {s:e}, scale {scale:e}"
                        );
                    }
                }
            }
        }
    }
}

fn all_kernels(law: CoulombLaw) -> Vec<(String, Coulomb)> {
    let mut v = kernels(law);
    v.push(("scalar".to_string(), Coulomb::new(law, Kernel::Scalar)));
    v
}

#[track_caller]
fn close(got: f64, want: f64, what: &str) {
    assert!((got - want).abs() <= 1e-15 * want.abs().max(1e-300), "{what}: got {got:e}, want {want:e}");
}

#[test]
fn two_beads_by_hand() {
    // r_1 − r_0 = (1, 2, 2), R = 3, q_0 q_1 = 6, upstream radius a_0 = 0.5 (a_1 = 0.25 unused).
    let c = Cloud { x: vec![0.0, 1.0], y: vec![0.0, 2.0], z: vec![0.0, 2.0], q: vec![2.0, 3.0], a: vec![0.5, 0.25] };
    for (law, d) in [(CoulombLaw::InverseSquare, 3.0), (CoulombLaw::Softened, 3.5)] {
        let mag = 6.0 / (d * d);
        let want = [mag / 3.0, 2.0 * mag / 3.0, 2.0 * mag / 3.0];
        for (name, k) in all_kernels(law) {
            let f = run(&k, &c, false);
            let what = format!("{name} {law:?}");
            for (comp, (got, w)) in [f.0[1], f.1[1], f.2[1]].into_iter().zip(want).enumerate() {
                close(got, w, &format!("{what} F_1[{comp}]"));
            }
            // Repulsive, equal and opposite.
            for (comp, (got, w)) in [f.0[0], f.1[0], f.2[0]].into_iter().zip(want).enumerate() {
                close(got, -w, &format!("{what} F_0[{comp}]"));
            }
        }
    }
}

#[test]
fn softening_uses_the_upstream_radius_of_each_pair() {
    // Beads on the x axis at 0, 1, 3 (bead 0 nearest the nozzle), radii 0.1, 0.2, 0.4, charges
    // 1, 2, 3. On bead 2: pair (0,2) softened by a_0, pair (1,2) by a_1:
    // F_2 = 3 [1/(3 + 0.1)² + 2/(2 + 0.2)²]. On bead 0: −[2/(1 + 0.1)² + 3/(3 + 0.1)²].
    let c = Cloud { x: vec![0.0, 1.0, 3.0], y: vec![0.0; 3], z: vec![0.0; 3], q: vec![1.0, 2.0, 3.0], a: vec![0.1, 0.2, 0.4] };
    let f2 = 3.0 * (1.0 / (3.1 * 3.1) + 2.0 / (2.2 * 2.2));
    let f0 = -(2.0 / (1.1 * 1.1) + 3.0 / (3.1 * 3.1));
    // Bead 1: pushed by bead 0 (+x, a_0) and bead 2 (−x, a_1).
    let f1 = 2.0 * (1.0 / (1.1 * 1.1) - 3.0 / (2.2 * 2.2));
    for (name, k) in all_kernels(CoulombLaw::Softened) {
        let f = run(&k, &c, false);
        for (i, w) in [(0, f0), (1, f1), (2, f2)] {
            assert!((f.0[i] - w).abs() <= 1e-14 * w.abs(), "{name}: F_{i} = {:e}, want {w:e}", f.0[i]);
            assert_eq!((f.1[i], f.2[i]), (0.0, 0.0), "{name}");
        }
    }
}

#[test]
fn coincident_beads_are_skipped() {
    // Two beads at the same point and a third at distance 2: the coincident pair exerts nothing.
    let c = Cloud { x: vec![0.5, 0.5, 2.5], y: vec![0.0; 3], z: vec![0.0; 3], q: vec![1.0, 1.0, 1.0], a: vec![0.0; 3] };
    for law in LAWS {
        for (name, k) in all_kernels(law) {
            let f = run(&k, &c, false);
            close(f.0[0], -0.25, &name);
            close(f.0[1], -0.25, &name);
            close(f.0[2], 0.5, &name);
        }
    }
}

#[test]
fn uncharged_beads_feel_nothing_and_exert_nothing() {
    let two = pool(2);
    for law in LAWS {
        for &n in &[7usize, 16, 17, 150, 1000] {
            let full = cloud(31, n, false, true);
            let mut c = full.clone();
            for i in (0..n).step_by(3) {
                c.q[i] = 0.0;
            }
            let keep: Vec<usize> = (0..n).filter(|i| i % 3 != 0).collect();
            let pick = |v: &[f64]| keep.iter().map(|&i| v[i]).collect::<Vec<_>>();
            let reduced = Cloud { x: pick(&c.x), y: pick(&c.y), z: pick(&c.z), q: pick(&c.q), a: pick(&c.a) };
            for (name, k) in all_kernels(law) {
                let what = format!("{name} {law:?} n={n}");
                let f = run(&k, &c, false);
                for i in (0..n).step_by(3) {
                    assert_eq!((f.0[i], f.1[i], f.2[i]), (0.0, 0.0, 0.0), "{what}: uncharged bead {i} feels a force");
                }
                let g = run(&k, &reduced, false);
                let fk: F3 = (pick(&f.0), pick(&f.1), pick(&f.2));
                if name == "scalar" {
                    // Same nonzero terms in the same order: the very same bits.
                    assert_eq!(fk, g, "{what}");
                } else {
                    // Lane assignment shifts when beads are removed, so only round-off agrees.
                    let e = max_rel_err(&fk, &g, &what);
                    assert!(e <= REL_TOL, "{what}: removing uncharged beads changed forces by {e:e}");
                }
                let p = two.install(|| run(&k, &c, true));
                assert_eq!(f, p, "{what}: parallel");
            }
        }
    }
}

#[test]
fn bad_lengths_are_errors_not_panics() {
    let v = vec![0.0; 4];
    let short = vec![0.0; 3];
    let (mut fx, mut fy, mut fz) = (vec![7.0; 4], vec![7.0; 4], vec![7.0; 4]);
    for kernel in [Kernel::Scalar, Kernel::Lanes, Kernel::Simd, Kernel::SymmetricLanes, Kernel::Symmetric] {
        fx.fill(7.0);
        let soft = Coulomb::new(CoulombLaw::Softened, kernel);
        let inv = Coulomb::new(CoulombLaw::InverseSquare, kernel);
        assert!(soft.forces(&v, &v, &short, &v, &v, &mut fx, &mut fy, &mut fz).is_err());
        assert!(soft.forces_par(&v, &v, &v, &v, &short, &mut fx, &mut fy, &mut fz).is_err());
        assert!(soft.forces(&v, &v, &v, &v, &[], &mut fx, &mut fy, &mut fz).is_err());
        assert!(inv.forces(&v, &v, &v, &short, &[], &mut fx, &mut fy, &mut fz).is_err());
        assert!(inv.forces(&v, &v, &v, &v, &[], &mut fx, &mut fy, &mut fz[..3]).is_err());
        assert_eq!(fx, vec![7.0; 4], "outputs untouched on error");
        // The inverse-square law ignores `a`, which may be empty; n = 0 is fine too.
        inv.forces(&v, &v, &v, &v, &[], &mut fx, &mut fy, &mut fz).unwrap();
        inv.forces_par(&[], &[], &[], &[], &[], &mut [], &mut [], &mut []).unwrap();
        soft.forces(&[], &[], &[], &[], &[], &mut [], &mut [], &mut []).unwrap();
    }
    let e = Coulomb::new(CoulombLaw::Softened, Kernel::Lanes).forces(&v, &v, &v, &v, &short, &mut fx, &mut fy, &mut fz).unwrap_err();
    assert!(e.to_string().contains("`a`"), "{e}");
    // A negative radius could make D = 0: rejected for the softened law.
    let a = vec![0.1, 0.1, -0.1, 0.1];
    let e = Coulomb::new(CoulombLaw::Softened, Kernel::Simd).forces(&v, &v, &v, &v, &a, &mut fx, &mut fy, &mut fz).unwrap_err();
    assert!(e.to_string().contains("a[2]"), "{e}");
}

#[test]
fn nan_input_propagates_in_every_kernel() {
    // Beads on the x axis at 0, 1, 2, 3 with a NaN radius on bead 1: the pairs whose upstream
    // member is bead 1, (1,2) and (1,3), are NaN, so F_1, F_2, F_3 are NaN and F_0 is not.
    let c = Cloud { x: vec![0.0, 1.0, 2.0, 3.0], y: vec![0.0; 4], z: vec![0.0; 4], q: vec![1.0; 4], a: vec![0.1, f64::NAN, 0.1, 0.1] };
    for (name, k) in all_kernels(CoulombLaw::Softened) {
        let f = run(&k, &c, false);
        assert!(f.0[0].is_finite(), "{name}");
        assert!(f.0[1..].iter().all(|v| v.is_nan()), "{name}: {:?}", f.0);
    }
    // A NaN position poisons every bead's force (each pairs with it), in both laws.
    let mut c = c;
    c.a[1] = 0.1;
    c.y[2] = f64::NAN;
    for law in LAWS {
        for (name, k) in all_kernels(law) {
            let f = run(&k, &c, false);
            assert!(f.0.iter().all(|v| v.is_nan()), "{name} {law:?}: {:?}", f.0);
        }
    }
}

#[test]
fn serial_forces_do_not_allocate() {
    for law in LAWS {
        let c = cloud(41, 150, false, false);
        let n = c.x.len();
        let (mut fx, mut fy, mut fz) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        for (name, mut k) in all_kernels(law) {
            // The symmetric kernels' block buffers (n ≥ SYM_SPLIT_MIN): sized up front here, as
            // the jet does when its bead set changes. A no-op for the others.
            k.reserve(n);
            let before = allocs();
            k.forces(&c.x, &c.y, &c.z, &c.q, &c.a, &mut fx, &mut fy, &mut fz).unwrap();
            let after = allocs();
            assert_eq!(after, before, "{name} {law:?} allocated");
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Symmetric kernels (each unordered pair once)
// ---------------------------------------------------------------------------------------------

/// A jet-like chain of n ≥ 2 points in the kernel's upstream-first order, in metres and
/// coulombs-like units: the nozzle point (index 0, charge 1, radius a0), a pending bead at
/// 0.4 l from it with a ramped charge 0.3 (index 1, radius a0), then beads spaced l, stretching
/// to 4 l downstream, on a helix whose radius grows as k^1.5 (nearly collinear near the nozzle,
/// close neighbours throughout). Radii shrink with the stretch (a0 for the first two beads, as
/// JETSPIN). If `frozen`, the last fifth (at least one bead, for n ≥ 4) is uncharged, as beads
/// on the collector are. If `straight`, no helix and equal spacing: the worst case for
/// cancellation (a middle bead feels ≈ 0 by symmetry).
fn jet_chain(seed: u64, n: usize, frozen: bool, straight: bool) -> Cloud {
    let mut rng = KeyedRng::new(combine(seed, n as u64));
    let (l, a0) = (1e-3, 2e-4);
    let mut c = Cloud { x: vec![0.0], y: vec![0.0], z: vec![0.0], q: vec![1.0], a: vec![a0] };
    if n >= 2 {
        c.x.push(0.4 * l);
        c.y.push(0.0);
        c.z.push(0.0);
        c.q.push(0.3);
        c.a.push(a0);
    }
    let mut xk = 0.4 * l;
    for k in 2..n {
        let stretch = if straight { 1.0 } else { 1.0 + 3.0 * k as f64 / n as f64 };
        xk += l * stretch;
        let (amp, ph) =
            if straight { (0.0, 0.0) } else { (1e-3 * l * (k as f64).powf(1.5) * (1.0 + 0.1 * uniform(&mut rng)), 0.3 * k as f64) };
        c.x.push(xk);
        c.y.push(amp * ph.cos());
        c.z.push(amp * ph.sin());
        c.q.push(if frozen && n >= 4 && k >= n - (n / 5).max(1) { 0.0 } else { 1.0 });
        c.a.push(if k <= 2 { a0 } else { a0 / stretch.sqrt() });
    }
    c
}

/// Largest `|F − G|_component / max(|G_i|, κ max_k |G_k|)` over beads, and the worst bead.
fn max_err_floored(f: &F3, g: &F3, kappa: f64, what: &str) -> (f64, usize) {
    let mag = |i: usize| (g.0[i] * g.0[i] + g.1[i] * g.1[i] + g.2[i] * g.2[i]).sqrt();
    let gmax = (0..g.0.len()).map(mag).fold(0.0, f64::max);
    let mut worst = (0.0, 0);
    for i in 0..g.0.len() {
        let d = [(f.0[i] - g.0[i]).abs(), (f.1[i] - g.1[i]).abs(), (f.2[i] - g.2[i]).abs()];
        assert!(d.iter().all(|v| v.is_finite()), "{what}: non-finite force at bead {i}");
        let scale = mag(i).max(kappa * gmax);
        if scale == 0.0 {
            assert_eq!((f.0[i], f.1[i], f.2[i]), (0.0, 0.0, 0.0), "{what}: bead {i} should feel no force");
        } else if d[0].max(d[1]).max(d[2]) / scale > worst.0 {
            worst = (d[0].max(d[1]).max(d[2]) / scale, i);
        }
    }
    worst
}

/// Sizes around the vector widths (4, 8) and the block split, up to a few thousand.
const SYM_SIZES: [usize; 15] = [2, 3, 4, 5, 7, 8, 9, 16, 17, 33, 149, 150, 151, 500, 2999];

/// The norm: each component relative to `|F_i|`, floored at 1e-2 of the largest force in the
/// configuration, at 1e-12; i.e. an error up to 1e-14 max_k |F_k| is accepted on any bead.
/// Why the floor: both sums add the same terms, each within a few ulp, in different orders, so
/// their difference is bounded by ≈ n ε Σ_j |term_ij| (typically √n ε Σ_j |term_ij|), not by
/// ε |F_i|. Where the terms cancel, |F_i| ≪ Σ_j |term_ij|: in a straight, evenly charged chain
/// a middle bead feels ≈ 0 by symmetry, and no reordering can match the oracle relative to that.
/// For like charges Σ_j |term_ij| ≤ 2 max_k |F_k| (an end bead feels its one-sided sum
/// undiminished), so √n ε · 2 max|F| ≈ 1.2e-14 max|F| at n = 3000 is the scale of honest
/// round-off; the oracle's own sequential sum is off by 4e-15 relative at the nozzle bead there,
/// in every kernel's comparison alike. A wrong or missing pair, even the weakest one
/// (1/3000² ≈ 1e-7 of the largest term), misses by orders of magnitude more. On the curved
/// chains no bead needs the floor: the error relative to `|F_i|` alone stays ≈ 1e-13 there
/// (asserted and printed), as for the full-row kernels.
const FLOOR: f64 = 1e-2;

#[test]
fn jet_like_geometries_symmetric_against_scalar() {
    for law in LAWS {
        let oracle = Coulomb::new(law, Kernel::Scalar);
        for (name, k) in symmetric_kernels(law) {
            let (mut worst_curved, mut worst_straight) = (0.0f64, 0.0f64);
            for &n in &SYM_SIZES {
                for (frozen, straight) in [(false, false), (true, false), (true, true)] {
                    let c = jet_chain(51, n, frozen, straight);
                    let g = run(&oracle, &c, false);
                    let f = run(&k, &c, false);
                    let what = format!("{name} {law:?} n={n} frozen={frozen} straight={straight}");
                    let (e, i) = max_err_floored(&f, &g, FLOOR, &what);
                    assert!(e <= REL_TOL, "{what}: error {e:e} at bead {i}");
                    if straight {
                        worst_straight = worst_straight.max(e);
                    } else {
                        // The unfloored norm holds on the curved chains.
                        let (e0, i0) = max_err_floored(&f, &g, 0.0, &what);
                        assert!(e0 <= REL_TOL, "{what}: error {e0:e} relative to |F_i| at bead {i0}");
                        worst_curved = worst_curved.max(e0);
                    }
                    if frozen {
                        for i in (0..n).filter(|&i| c.q[i] == 0.0) {
                            assert_eq!((f.0[i], f.1[i], f.2[i]), (0.0, 0.0, 0.0), "{what}: frozen bead {i}");
                        }
                    }
                }
            }
            eprintln!(
                "{name:10} {law:?}: jet chains, max error vs |F_i| {worst_curved:.2e}; straight chains (floored norm) {worst_straight:.2e}"
            );
        }
    }
}

/// Random clouds (both charge signs, uncharged beads, a coincident pair) at the sizes above:
/// the plain `|F_i|` norm.
#[test]
fn random_clouds_symmetric_against_scalar() {
    for law in LAWS {
        let oracle = Coulomb::new(law, Kernel::Scalar);
        for (name, k) in symmetric_kernels(law) {
            let mut worst: f64 = 0.0;
            for &n in &SYM_SIZES {
                for (seed, equal) in [(61, false), (62, true)] {
                    let c = cloud(seed, n, equal, false);
                    let what = format!("{name} {law:?} n={n} equal={equal}");
                    let e = max_rel_err(&run(&k, &c, false), &run(&oracle, &c, false), &what);
                    assert!(e <= REL_TOL, "{what}: relative error {e:e}");
                    worst = worst.max(e);
                }
            }
            eprintln!("{name:10} {law:?}: random clouds, max error vs |F_i| {worst:.2e}");
        }
    }
}

fn bits(f: &F3) -> Vec<u64> {
    f.0.iter().chain(&f.1).chain(&f.2).map(|v| v.to_bits()).collect()
}

/// The blocks are fixed by n, and each block has its own buffer reduced in a fixed order, so
/// the bits do not depend on the number of threads nor on which thread runs which block:
/// serial, and pools of 1, 2 and 3 threads, repeated, also with a pool thread kept busy (so
/// that the blocks are picked up in another order or all by one thread).
#[test]
fn symmetric_bits_do_not_depend_on_threads_or_scheduling() {
    let pools = [pool(1), pool(2), pool(3)];
    for law in LAWS {
        for (name, k) in symmetric_kernels(law) {
            for &n in &[SYM_SPLIT_MIN - 1, SYM_SPLIT_MIN, SYM_SPLIT_MIN + 1, 1000, 2999] {
                for c in [jet_chain(71, n, true, false), cloud(72, n, false, false)] {
                    let want = bits(&run(&k, &c, false));
                    for (t, p) in pools.iter().enumerate() {
                        for rep in 0..3 {
                            let got = p.install(|| run(&k, &c, true));
                            assert_eq!(bits(&got), want, "{name} {law:?} n={n}: {} threads, repeat {rep}", t + 1);
                        }
                        let busy =
                            p.install(|| rayon::join(|| std::thread::sleep(std::time::Duration::from_millis(2)), || run(&k, &c, true)).1);
                        assert_eq!(bits(&busy), want, "{name} {law:?} n={n}: {} threads, one busy", t + 1);
                    }
                }
            }
        }
    }
}

/// Round-off differs from the full-row kernels, but the result is the same force field: the
/// symmetric kernel against the full-row SIMD kernel on a jet chain, to the oracle tolerance.
#[test]
fn symmetric_and_full_row_agree() {
    for law in LAWS {
        let c = jet_chain(81, 2999, true, false);
        let full = run(&Coulomb::new(law, Kernel::Simd), &c, false);
        let sym = run(&Coulomb::new(law, Kernel::Symmetric), &c, false);
        let e = max_rel_err(&sym, &full, &format!("{law:?}"));
        assert!(e <= REL_TOL, "{law:?}: {e:e}");
    }
}

/// `reserve(n)` sizes the block buffers: afterwards neither `forces` nor `forces_par` (on the
/// calling thread) allocates for any n up to it. Without it, the first call at a larger n grows
/// them, once.
#[test]
fn symmetric_buffers_reserve_and_growth() {
    let two = pool(2);
    for law in LAWS {
        for (name, mut k) in symmetric_kernels(law) {
            k.reserve(2000);
            for &n in &[10usize, SYM_SPLIT_MIN, 1999, 2000] {
                let c = cloud(91, n, false, false);
                let (mut fx, mut fy, mut fz) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
                // Warm the pool (its first job may allocate its own bookkeeping).
                two.install(|| k.forces_par(&c.x, &c.y, &c.z, &c.q, &c.a, &mut fx, &mut fy, &mut fz)).unwrap();
                let before = allocs();
                k.forces(&c.x, &c.y, &c.z, &c.q, &c.a, &mut fx, &mut fy, &mut fz).unwrap();
                two.install(|| k.forces_par(&c.x, &c.y, &c.z, &c.q, &c.a, &mut fx, &mut fy, &mut fz)).unwrap();
                assert_eq!(allocs(), before, "{name} {law:?} n={n}: allocated after reserve");
            }
            // Beyond the reservation: one growth, then none; results as after a reserve.
            let n = 2500;
            let c = cloud(92, n, false, false);
            let (mut fx, mut fy, mut fz) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            let before = allocs();
            k.forces(&c.x, &c.y, &c.z, &c.q, &c.a, &mut fx, &mut fy, &mut fz).unwrap();
            assert!(allocs() > before, "{name}: the buffers should have grown");
            let before = allocs();
            k.forces(&c.x, &c.y, &c.z, &c.q, &c.a, &mut fx, &mut fy, &mut fz).unwrap();
            assert_eq!(allocs(), before, "{name}: second call allocated");
            let mut fresh = k.clone();
            fresh.reserve(n);
            assert_eq!(bits(&run(&fresh, &c, false)), bits(&(fx, fy, fz)), "{name}: clone");
            // Below the split there is one block and no buffer: nothing to reserve.
            let mut small = Coulomb::new(law, k.kernel());
            let c = cloud(93, SYM_SPLIT_MIN - 1, false, false);
            let m = c.x.len();
            let (mut fx, mut fy, mut fz) = (vec![0.0; m], vec![0.0; m], vec![0.0; m]);
            small.reserve(0);
            let before = allocs();
            small.forces(&c.x, &c.y, &c.z, &c.q, &c.a, &mut fx, &mut fy, &mut fz).unwrap();
            assert_eq!(allocs(), before, "{name}: one block allocated");
        }
    }
}

/// The `avx2-rsqrt` path's f32 seed covers `r²` in [f32::MIN_POSITIVE, 1e37] only; vectors
/// with a pair outside it must take the exact form. Whole clouds scaled by `s` (so `r²` spans
/// about s²·[1e-4, 3]) below, inside and across both ends of that range, and a unit cloud with
/// one pair 1e-20 apart (`r² = 1e-40`: below f32's normals, above the `TINY_R2` skip), against
/// the scalar oracle at the usual tolerance. Radii scale with the cloud, so the softened law
/// keeps its shape. A path that used the seed out of range gives inf/NaN or O(1) errors.
#[test]
fn rsqrt_seed_range_edges_fall_back_to_the_exact_form() {
    for law in LAWS {
        let oracle = Coulomb::new(law, Kernel::Scalar);
        for &n in &[9usize, 17, 150] {
            for s in [1e-25, 1e-19, 1e-17, 1.0, 1e17, 3e18, 1e19, 1e25] {
                let mut c = cloud(41, n, false, true);
                for v in [&mut c.x, &mut c.y, &mut c.z, &mut c.a] {
                    v.iter_mut().for_each(|x| *x *= s);
                }
                let g = run(&oracle, &c, false);
                for (name, k) in kernels(law) {
                    let what = format!("{name} {law:?} n={n} scale={s:e}");
                    let e = max_rel_err(&run(&k, &c, false), &g, &what);
                    assert!(e <= REL_TOL, "{what}: relative error {e:e} > {REL_TOL:e}");
                }
            }
            let mut c = cloud(42, n, false, true);
            c.x[n - 1] = c.x[n / 2] + 1e-20;
            (c.y[n - 1], c.z[n - 1]) = (c.y[n / 2], c.z[n / 2]);
            let g = run(&oracle, &c, false);
            for (name, k) in kernels(law) {
                let what = format!("{name} {law:?} n={n} pair at 1e-20");
                let e = max_rel_err(&run(&k, &c, false), &g, &what);
                assert!(e <= REL_TOL, "{what}: relative error {e:e} > {REL_TOL:e}");
            }
        }
    }
}
