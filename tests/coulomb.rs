//! The dense Coulomb kernel (`jetsde::jet::coulomb`): every kernel against the scalar oracle,
//! the parallel form against the serial one, Newton's third law, hand-computed cases for both
//! laws, and the exclusion of uncharged (frozen) beads.
//!
//! Tolerances: kernels differ from the oracle only by summation order and by a few ulp in the
//! Newton-refined `1/R` and `1/(R + a)`. Each component is therefore compared relative to the
//! force magnitude `|F_i|` at 1e-12. A wrong weight, a missed pair or a wrong radius misses by
//! orders of magnitude more. Beads with `F_i = 0` in the oracle must be exactly 0 in all.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use jetsde::brownian::rng::{KeyedRng, combine};
use jetsde::jet::coulomb::{Coulomb, CoulombLaw, Kernel, SimdPath};
use rand_core::Rng;

const LAWS: [CoulombLaw; 2] = [CoulombLaw::InverseSquare, CoulombLaw::Softened];
const SIZES: [usize; 11] = [1, 2, 3, 7, 8, 9, 15, 16, 17, 150, 1000];
const REL_TOL: f64 = 1e-12;

/// Counts allocations per thread (tests run concurrently; a const-initialised thread-local
/// does not itself allocate).
struct Counting;
thread_local! {
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCS.with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(p, l, n) }
    }
}
#[global_allocator]
static A: Counting = Counting;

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

/// Every implementation available on this machine, by name.
fn kernels(law: CoulombLaw) -> Vec<(String, Coulomb)> {
    let mut v = vec![
        ("lanes".to_string(), Coulomb::new(law, Kernel::Lanes)),
        ("simd(best)".to_string(), Coulomb::new(law, Kernel::Simd)),
    ];
    for p in [SimdPath::Avx512, SimdPath::Avx2] {
        if let Ok(k) = Coulomb::with_simd_path(law, p) {
            v.push((format!("simd({})", p.name()), k));
        }
    }
    v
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
fn kernel_best_is_simd_on_x86_with_avx() {
    let has = SimdPath::detect();
    assert_eq!(Kernel::best() == Kernel::Simd, has.is_some());
    assert_eq!(Coulomb::new(CoulombLaw::Softened, Kernel::Simd).simd_path(), has);
    assert_eq!(Coulomb::new(CoulombLaw::Softened, Kernel::Lanes).simd_path(), None);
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
    for kernel in [Kernel::Scalar, Kernel::Lanes, Kernel::Simd] {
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
        for (name, k) in all_kernels(law) {
            let before = ALLOCS.with(|a| a.get());
            k.forces(&c.x, &c.y, &c.z, &c.q, &c.a, &mut fx, &mut fy, &mut fz).unwrap();
            let after = ALLOCS.with(|a| a.get());
            assert_eq!(after, before, "{name} {law:?} allocated");
        }
    }
}
