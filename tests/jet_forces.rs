//! Every force term and stress law of the jet drift, one at a time (a scene with only that
//! table), against an independent computation written here from model.md §4.3–§4.6 in
//! jetsde's indexing (bead 0 = nozzle point, segment k joins beads k−1 and k,
//! `t_k = (r_k − r_{k−1})/l_k`). What tests/jet.rs already covers is not repeated: gravity and
//! field together, the inverse-square Coulomb pair sum, the curvature of three points on a
//! circle, and the instantaneous energy identity of the viscoelastic block.
//!
//! Tolerances: the drift and the hand formulas evaluate the same expressions in a different
//! order, so they agree to a few ulps of the largest term; 1e-12 relative leaves room for the
//! cancellations in sums of forces (Coulomb kernel reordering is ≤ 1.2e-14, coulomb.rs docs).


use jetsde::jet::model::JetModel;
use jetsde::jet::params::COULOMB_K;
use jetsde::jet::scene::Scene;
use jetsde::scheme::{self, SchemeName};
use jetsde::sde::Sde;
use nalgebra::Vector3;

type V3 = Vector3<f64>;

// ---------------------------------------------------------------------------------------------
// Allocation counter, per thread (the test harness runs tests on several threads).
// ---------------------------------------------------------------------------------------------

mod common;
use common::allocs;
mod jet_scenes;
mod splitmix;
use splitmix::SplitMix;
use jet_scenes::paper_material_scene;

// ---------------------------------------------------------------------------------------------
// Scenes and states
// ---------------------------------------------------------------------------------------------

/// The paper's material (SI) with only the tables in `extra`, events off.
fn scene(conventions: &str, extra: &str) -> Scene {
    let text = paper_material_scene("forces", conventions, 0.0, &format!("{extra}\n\n[events]\ninsertion = false\ncollector = false"));
    Scene::parse(&text, "test.toml").unwrap_or_else(|e| panic!("{e}\n{text}"))
}

const N: usize = 5;


/// A bent, moving, stressed chain of N beads: positions ±40 % of l_step off the straight line,
/// velocities up to 0.1 m/s, stresses up to ±500 Pa (both signs).
fn model(sc: &Scene, seed: u64) -> (JetModel, Vec<f64>) {
    let (m, mut x) = JetModel::with_beads(sc, 1, 0, N).unwrap();
    let l = m.material.segment_length;
    let mut g = SplitMix(seed);
    for k in 1..=N {
        for c in 0..3 {
            x[3 * (k - 1) + c] += 0.4 * l * g.sym();
            x[3 * N + 3 * (k - 1) + c] = 0.1 * g.sym();
        }
        x[6 * N + k - 1] = 500.0 * g.sym();
    }
    (m, x)
}

fn drift(m: &JetModel, x: &[f64]) -> Vec<f64> {
    let mut a = vec![0.0; m.dim()];
    m.drift(0.0, x, &mut a);
    a
}

fn acc(a: &[f64], k: usize) -> V3 {
    let o = 3 * N + 3 * (k - 1);
    V3::new(a[o], a[o + 1], a[o + 2])
}

/// Upstream point of segment k (the nozzle for k = 1), and its velocity.
fn up(m: &JetModel, x: &[f64], k: usize, t: f64) -> (V3, V3) {
    if k == 1 { (m.nozzle.position(t), m.nozzle.velocity(t)) } else { (JetModel::r(x, k - 1), JetModel::v(x, N, k - 1)) }
}

/// (l_k, t_k, l̇_k, A_k = V*/l_k) of segment k.
fn seg(m: &JetModel, x: &[f64], k: usize, t: f64) -> (f64, V3, f64, f64) {
    let (rp, vp) = up(m, x, k, t);
    let d = JetModel::r(x, k) - rp;
    let l = d.norm();
    let tk = d / l;
    (l, tk, (JetModel::v(x, N, k) - vp).dot(&tk), m.derived.volume / l)
}

/// Circumcentre of (p1, p2, p3) by the cross-product formula (not the model's construction).
fn circumcentre(p1: V3, p2: V3, p3: V3) -> V3 {
    let (a, b) = (p1 - p3, p2 - p3);
    let axb = a.cross(&b);
    p3 + (b * a.norm_squared() - a * b.norm_squared()).cross(&axb) / (2.0 * axb.norm_squared())
}

/// κ_k ĉ_k at bead k < N through (upstream point, r_k, r_{k+1}).
fn curvature_vector(m: &JetModel, x: &[f64], k: usize) -> V3 {
    let p = JetModel::r(x, k);
    let c = circumcentre(up(m, x, k, 0.0).0, p, JetModel::r(x, k + 1));
    let d = c - p;
    d / d.norm_squared()
}

/// S_k = (√A_k + √A_{k+1})²/4 at bead k < N.
fn mean_area(m: &JetModel, x: &[f64], k: usize) -> f64 {
    let (a, b) = (seg(m, x, k, 0.0).3, seg(m, x, k + 1, 0.0).3);
    0.25 * (a.sqrt() + b.sqrt()).powi(2)
}

fn close(got: V3, want: V3, scale: f64, what: &str) {
    assert!((got - want).norm() <= 1e-12 * scale, "{what}: {got:?} vs {want:?} (scale {scale:e})");
}

// ---------------------------------------------------------------------------------------------
// Body forces
// ---------------------------------------------------------------------------------------------

/// Gravity alone gives `g x̂`, the field alone `q* E₀/m* x̂` (here with a negative potential),
/// on every bead; a frozen bead has all derivatives zero.
#[test]
fn gravity_alone_and_field_alone() {
    let (mut m, x) = model(&scene("physical", "[forces.gravity]\ng_m_s2 = 3.5"), 1);
    let a = drift(&m, &x);
    for k in 1..=N {
        close(acc(&a, k), V3::new(3.5, 0.0, 0.0), 3.5, "gravity"); // m g / m: one rounding
    }
    m.beads.frozen[N - 1] = true;
    m.rebuild_noise();
    let a = drift(&m, &x);
    assert!(a[3 * (N - 1)..3 * N].iter().chain(&a[6 * N - 3..6 * N]).chain(&a[7 * N - 1..]).all(|v| *v == 0.0));

    let (m, x) = model(&scene("physical", "[forces.field]\npotential_v = -9000.0"), 2);
    let a = drift(&m, &x);
    let want = m.derived.charge * (-9000.0 / 0.16) / m.derived.mass;
    assert!(want < 0.0);
    for k in 1..=N {
        close(acc(&a, k), V3::new(want, 0.0, 0.0), want.abs(), "field");
    }
}

// ---------------------------------------------------------------------------------------------
// Coulomb
// ---------------------------------------------------------------------------------------------

/// Both laws against a pair sum written from model.md §4.4 item 3, with a pending bead (ramped
/// charge, radius a₀, on the nozzle–bead-1 line at l_step) and a frozen leading bead (no
/// charge, zero derivatives). Softened (JETSPIN 1.21): `D = R + a_J`, J the upstream member;
/// `a_J = a₀` for the nozzle, the pending bead and bead 1, else `√(V*/(π l_J))`.
#[test]
fn coulomb_both_laws_with_pending_and_frozen_beads() {
    for law in ["inverse-square", "softened"] {
        let sc = scene("physical", &format!("[convention_overrides]\ncoulomb = \"{law}\"\n[forces.coulomb]"));
        let (mut m, mut x) = model(&sc, 3);
        let l = m.material.segment_length;
        // Bead 1 at 1.8 l_step from the nozzle: the pending bead's charge is ramped.
        let r1 = JetModel::r(&x, 1);
        let r1 = r1 * (1.8 * l / r1.norm());
        x[..3].copy_from_slice(r1.as_slice());
        m.pending = Some(jetsde::jet::model::Pending { id: 99 });
        m.beads.frozen[N - 1] = true;
        m.rebuild_noise();
        let a = drift(&m, &x);
        let (q, a0) = (m.derived.charge, m.material.nozzle_radius);
        let f_cut = 0.5 - 0.5 * (std::f64::consts::PI * (1.8 - 1.5) / 0.5).cos();
        // Points upstream first: nozzle, pending bead, beads 1..N (frozen: charge 0).
        let mut pts = vec![(V3::zeros(), q, a0), (r1 * (l / r1.norm()), q * f_cut, a0)];
        for k in 1..=N {
            let radius = if k == 1 { a0 } else { (seg(&m, &x, k, 0.0).3 / std::f64::consts::PI).sqrt() };
            pts.push((JetModel::r(&x, k), if k == N { 0.0 } else { q }, radius));
        }
        for k in 1..N {
            let i = k + 1;
            let mut f = V3::zeros();
            for (j, p) in pts.iter().enumerate() {
                if j == i {
                    continue;
                }
                let d = pts[i].0 - p.0;
                let r = d.norm();
                let den = if law == "softened" { r + pts[i.min(j)].2 } else { r };
                f += d / r * (COULOMB_K * pts[i].1 * p.1 / (den * den));
            }
            let want = f / m.derived.mass;
            close(acc(&a, k), want, want.norm(), &format!("{law}, bead {k}"));
        }
        assert_eq!(acc(&a, N), V3::zeros(), "frozen bead");
    }
}

/// Inverse-square law: the force is `−∇U`, `U = k_e Σ_{i<j} q_i q_j / R_ij` (nozzle included,
/// fixed), by central differences with δ = 1e-9 m. Truncation error ~ (δ/R_min)² ≈ 1e-10
/// relative; rounding ~ ε U/(δ |F|) ≈ 1e-10 (U is a sum of ~20 terms of k_e q²/R, |F| ~ U/R).
/// Tolerance 1e-7 relative to |F|.
#[test]
fn coulomb_inverse_square_is_minus_the_gradient_of_the_potential() {
    let sc = scene("physical", "[forces.coulomb]");
    let (m, x) = model(&sc, 4);
    let a = drift(&m, &x);
    let q = m.derived.charge;
    let energy = |x: &[f64]| {
        let mut pts = vec![V3::zeros()];
        pts.extend((1..=N).map(|k| JetModel::r(x, k)));
        let mut u = 0.0;
        for i in 0..pts.len() {
            for j in 0..i {
                u += COULOMB_K * q * q / (pts[i] - pts[j]).norm();
            }
        }
        u
    };
    let delta = 1e-9;
    for k in 1..=N {
        let mut grad = V3::zeros();
        for c in 0..3 {
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[3 * (k - 1) + c] += delta;
            xm[3 * (k - 1) + c] -= delta;
            grad[c] = (energy(&xp) - energy(&xm)) / (2.0 * delta);
        }
        let f = acc(&a, k) * m.derived.mass;
        assert!((f + grad).norm() < 1e-7 * f.norm(), "bead {k}: F = {f:?}, -grad U = {:?}", -grad);
    }
}

// ---------------------------------------------------------------------------------------------
// Surface tension
// ---------------------------------------------------------------------------------------------

/// Nozzle and beads on a circle of radius R (exactly, by construction): every bead but the
/// leading one feels `α S_k / R` towards the centre; the leading bead none.
#[test]
fn surface_tension_on_a_circle() {
    let sc = scene("physical", "[forces.surface_tension]");
    let (m, mut x) = JetModel::with_beads(&sc, 1, 0, N).unwrap();
    let r = 3.0 * m.material.segment_length;
    let centre = V3::new(0.0, r, 0.0);
    // p(θ) = centre + R(sin θ, −cos θ, 0) passes through the nozzle at θ = 0.
    for k in 1..=N {
        let th = 0.35 * k as f64;
        x[3 * (k - 1)..3 * k].copy_from_slice(&[r * th.sin(), r - r * th.cos(), 0.0]);
    }
    let a = drift(&m, &x);
    for k in 1..N {
        let p = JetModel::r(&x, k);
        let want = (centre - p) / r * (m.material.surface_tension * mean_area(&m, &x, k) / r / m.derived.mass);
        close(acc(&a, k), want, want.norm(), &format!("bead {k}"));
    }
    assert_eq!(acc(&a, N), V3::zeros());
}

/// On a random polyline the force is `α S_k κ_k ĉ_k` with the circumcircle of (upstream point,
/// r_k, r_{k+1}) from the cross-product formula.
#[test]
fn surface_tension_on_a_polyline() {
    let sc = scene("physical", "[forces.surface_tension]");
    let (m, x) = model(&sc, 5);
    let a = drift(&m, &x);
    for k in 1..N {
        let want = curvature_vector(&m, &x, k) * (m.material.surface_tension * mean_area(&m, &x, k) / m.derived.mass);
        close(acc(&a, k), want, want.norm(), &format!("bead {k}"));
    }
    assert_eq!(acc(&a, N), V3::zeros());
}

// ---------------------------------------------------------------------------------------------
// Viscoelastic force and stress rates
// ---------------------------------------------------------------------------------------------

/// `F_k = −A_k σ_k t_k + A_{k+1} σ_{k+1} t_{k+1}` (the leading bead only the first term), with
/// and without tension-only clipping (`σ → max(σ, 0)`); a frozen leading bead keeps pulling
/// its neighbour with its stored stress and `A_N` from the current length.
#[test]
fn viscoelastic_force_hand_computed() {
    for clip in [false, true] {
        let extra = format!("[convention_overrides]\ntension_only = \"{}\"\n[forces.viscoelastic]", if clip { "always" } else { "never" });
        let (mut m, x) = model(&scene("physical", &extra), 6);
        assert!(x[6 * N..].iter().any(|s| *s < 0.0) && x[6 * N..].iter().any(|s| *s > 0.0));
        m.beads.frozen[N - 1] = true;
        m.rebuild_noise();
        let a = drift(&m, &x);
        let sig = |k: usize| {
            let s = x[6 * N + k - 1];
            if clip { s.max(0.0) } else { s }
        };
        let tension = |k: usize| {
            let (_, t, _, area) = seg(&m, &x, k, 0.0);
            t * (area * sig(k))
        };
        for k in 1..N {
            let want = (tension(k + 1) - tension(k)) / m.derived.mass;
            let scale = (tension(k + 1).norm() + tension(k).norm()) / m.derived.mass;
            close(acc(&a, k), want, scale, &format!("clip {clip}, bead {k}"));
        }
        assert_eq!(acc(&a, N), V3::zeros(), "frozen");
        assert_eq!(a[7 * N - 1], 0.0, "frozen stress rate");
    }
}

/// Maxwell `σ̇_k = G l̇_k/l_k − σ_k/τ`, with the nozzle point moving (perturbation, JETSPIN's
/// velocity offset) so that segment 1's `l̇` uses the nozzle velocity; `stress_rate` agrees
/// with the drift's σ block.
#[test]
fn maxwell_stress_rate_hand_computed() {
    let extra = "[perturbation]\nfrequency_rad_s = 1.0e4\namplitude_m = 1.0e-5\nphase_rad = 0.7\n[forces.viscoelastic]";
    let (m, x) = model(&scene("jetspin-1.20", extra), 7);
    let t = 3e-5;
    let mut a = vec![0.0; m.dim()];
    m.drift(t, &x, &mut a);
    let mut sr = vec![0.0; N];
    m.stress_rate(t, &x, &mut sr);
    let (g, tau) = (m.material.elastic_modulus, m.material.viscosity / m.material.elastic_modulus);
    for k in 1..=N {
        let (l, _, ldot, _) = seg(&m, &x, k, t);
        let want = g * ldot / l - x[6 * N + k - 1] / tau;
        let scale = g * ldot.abs() / l + x[6 * N + k - 1].abs() / tau;
        assert!((a[6 * N + k - 1] - want).abs() < 1e-12 * scale, "{k}");
        // stress_rate forms l̇ as (v − v_up)·e/l, the drift as (v − v_up)·t: rounding apart.
        assert!((sr[k - 1] - a[6 * N + k - 1]).abs() < 1e-12 * scale, "stress_rate {k}");
    }
}

/// Kelvin–Voigt `σ̇_k = G l̇_k/l_k + μ (a_k − a_{k−1})·t_k / l_k` (sign +, model.md §4.6) with
/// the accelerations of the same evaluation: taken from a Maxwell model of the same scene
/// (the forces do not depend on the law) and, for segment 1, the nozzle's `−ω²(0, y, z)`.
/// Every force table is present so that the accelerations are non-trivial. A frozen leading
/// bead has `a = 0` and `σ̇ = 0`. `stress_rate` (a full drift under Kelvin–Voigt) agrees with
/// the drift.
#[test]
fn kelvin_voigt_stress_rate_uses_the_same_accelerations() {
    let forces = "[perturbation]\nfrequency_rad_s = 1.0e4\namplitude_m = 1.0e-5\nphase_rad = 0.7\n\
                  [forces.gravity]\n[forces.field]\npotential_v = 9000.0\n[forces.coulomb]\n[forces.surface_tension]";
    let kv = scene("physical", &format!("{forces}\n[forces.viscoelastic]\nmodel = \"kelvin-voigt\""));
    let mx = scene("physical", &format!("{forces}\n[forces.viscoelastic]\nmodel = \"maxwell\""));
    let t = 3e-5;
    let (mut mk, x) = model(&kv, 8);
    let (mut mm, _) = model(&mx, 8);
    for m in [&mut mk, &mut mm] {
        m.beads.frozen[N - 1] = true;
        m.rebuild_noise();
    }
    let (mut ak, mut am) = (vec![0.0; 7 * N], vec![0.0; 7 * N]);
    mk.drift(t, &x, &mut ak);
    mm.drift(t, &x, &mut am);
    assert_eq!(&ak[..6 * N], &am[..6 * N], "same forces");
    let mut sr = vec![0.0; N];
    mk.stress_rate(t, &x, &mut sr);
    let (g, mu) = (mk.material.elastic_modulus, mk.material.viscosity);
    let nozzle_acc = {
        let p = mk.nozzle.position(t);
        V3::new(0.0, -1e8 * p.y, -1e8 * p.z)
    };
    for k in 1..N {
        let (l, tk, ldot, _) = seg(&mk, &x, k, t);
        let upstream = if k == 1 { nozzle_acc } else { acc(&am, k - 1) };
        let lddot = (acc(&am, k) - upstream).dot(&tk);
        let want = g * ldot / l + mu * lddot / l;
        let scale = g * ldot.abs() / l + mu * (acc(&am, k).norm() + upstream.norm()) / l;
        assert!((ak[6 * N + k - 1] - want).abs() < 1e-12 * scale, "segment {k}: {} vs {want}", ak[6 * N + k - 1]);
        assert_eq!(sr[k - 1], ak[6 * N + k - 1], "stress_rate");
    }
    assert_eq!(ak[7 * N - 1], 0.0);
    assert_eq!(sr[N - 1], 0.0);
}

// ---------------------------------------------------------------------------------------------
// Air
// ---------------------------------------------------------------------------------------------

const AIR: &str = "[air]\ndensity_kg_m3 = 1.21\nkinematic_viscosity_m2_s = 1.511e-5\nvelocity_m_s = -3.0";

/// Drag, `u_k = (v_k − U x̂)·t_k` with U = −3 m/s: JETSPIN's even law
/// `−c_D l^0.905 |u|^1.19 t_k` and the physical odd law `−c_D l^0.905 |u|^0.19 u t_k`, on every
/// bead (the leading one included). The velocities are set so that u has both signs; where
/// u < 0 the even law pushes the bead further backwards (anti-dissipative, model.md §4.4 item 6).
#[test]
fn drag_both_laws() {
    for law in ["even-legacy", "odd"] {
        let extra = format!("{AIR}\n[convention_overrides]\ndrag = \"{law}\"\n[forces.drag]");
        let (m, mut x) = model(&scene("physical", &extra), 9);
        // v_x = 5 or −9 m/s, so that u = (v − U x̂)·t ≈ ±(8 or −6)·t_x changes sign along the chain.
        for k in 1..=N {
            x[3 * N + 3 * (k - 1)] = if k % 2 == 0 { 5.0 } else { -9.0 };
        }
        let a = drift(&m, &x);
        let mut signs = [false; 2];
        for k in 1..=N {
            let (l, tk, _, _) = seg(&m, &x, k, 0.0);
            let u = (JetModel::v(&x, N, k) - V3::new(-3.0, 0.0, 0.0)).dot(&tk);
            signs[(u > 0.0) as usize] = true;
            let base = m.derived.drag_coefficient * l.powf(0.905);
            let mag = if law == "odd" { base * u.abs().powf(0.19) * u } else { base * u.abs().powf(1.19) };
            let want = -tk * mag / m.derived.mass;
            close(acc(&a, k), want, want.norm(), &format!("{law}, bead {k}"));
            let power = acc(&a, k).dot(&tk) * u;
            assert!(if law == "odd" || u > 0.0 { power < 0.0 } else { power > 0.0 }, "{law}: work sign at u = {u}");
        }
        assert!(signs[0] && signs[1], "u takes both signs");
    }
}

/// Lift `−ρ_a S_k L κ_k u_k² ĉ_k` on beads 1..N−1 with both length conventions: `L = l_k`
/// (paper, JETSPIN 1.21) and `L = 1 cm` (JETSPIN 1.20's scaled form; params.rs LiftLength).
#[test]
fn lift_both_length_conventions() {
    let mut got = Vec::new();
    for len in ["segment", "length-unit"] {
        let extra = format!("{AIR}\n[convention_overrides]\nlift_length = \"{len}\"\n[forces.lift]");
        let (m, x) = model(&scene("physical", &extra), 10);
        let a = drift(&m, &x);
        for k in 1..N {
            let (l, tk, _, _) = seg(&m, &x, k, 0.0);
            let u = (JetModel::v(&x, N, k) - V3::new(-3.0, 0.0, 0.0)).dot(&tk);
            let ll = if len == "segment" { l } else { 0.01 };
            let want = -curvature_vector(&m, &x, k) * (1.21 * mean_area(&m, &x, k) * ll * u * u / m.derived.mass);
            close(acc(&a, k), want, want.norm(), &format!("{len}, bead {k}"));
        }
        assert_eq!(acc(&a, N), V3::zeros());
        got.push(acc(&a, 2));
    }
    assert!(got[0] != got[1]);
}

// ---------------------------------------------------------------------------------------------
// Energy along a trajectory
// ---------------------------------------------------------------------------------------------

/// Viscoelastic force and Maxwell stress only, nozzle at rest: `E = Σ ½ m|v|² + Σ V σ²/(2G)`
/// obeys `dE/dt = −D`, `D = Σ V σ²/μ ≥ 0` (tests/jet.rs checks the identity at a state).
/// Along a Heun trajectory from a random stretched state, each step must then satisfy
/// `ΔE_n = −(h/2)(D_n + D_{n+1}) + ρ_n` with a residual `ρ_n = O(h³)`: Heun's local error is
/// O(h³) and the trapezoid rule for ∫D is O(h³). Checks: (1) `ρ_n` scales as h³ (halving h
/// divides max|ρ| by ≈ 8); (2) `max|ρ_n| < 1e-3 · min_n (h/2)(D_n + D_{n+1})` at the finer step,
/// so the dissipation dominates the local error by three orders everywhere and (3) `ΔE_n < 0`
/// at every step, i.e. E is non-increasing numerically, not just on average.
/// h = 1e-8 s and 5e-9 s, far below the fastest elastic period (ω ≈ 2√(G/ρ)/l ≈ 2.4e4 s⁻¹).
#[test]
fn viscoelastic_energy_decays_along_heun() {
    let sc = scene("physical", "[forces.viscoelastic]");
    let run = |h: f64| {
        let (m, mut x) = JetModel::with_beads(&sc, 1, 0, N).unwrap();
        let l = m.material.segment_length;
        let mut g = SplitMix(11);
        // Stretched: lengths 1–1.6 l_step with transverse offsets; velocities and stresses random.
        let mut p = V3::zeros();
        for k in 1..=N {
            p += V3::new(l * (1.3 + 0.3 * g.sym()), 0.4 * l * g.sym(), 0.4 * l * g.sym());
            x[3 * (k - 1)..3 * k].copy_from_slice(p.as_slice());
            for c in 0..3 {
                x[3 * N + 3 * (k - 1) + c] = 0.05 * g.sym();
            }
            x[6 * N + k - 1] = 400.0 * g.sym();
        }
        let (mass, vol, gm, mu) = (m.derived.mass, m.derived.volume, m.material.elastic_modulus, m.material.viscosity);
        let energy = |x: &[f64]| {
            (0..3 * N).map(|i| 0.5 * mass * x[3 * N + i] * x[3 * N + i]).sum::<f64>()
                + (0..N).map(|k| vol * x[6 * N + k].powi(2) / (2.0 * gm)).sum::<f64>()
        };
        let dissipation = |x: &[f64]| (0..N).map(|k| vol * x[6 * N + k].powi(2) / mu).sum::<f64>();
        let mut sch = scheme::build(&m, SchemeName::HeunWeak2, "energy").unwrap();
        let steps = (2e-4 / h).round() as usize; // half a relaxation time τ = 4e-4 s
        let (mut e, mut d) = (energy(&x), dissipation(&x));
        let (mut max_res, mut min_diss, mut max_de) = (0.0f64, f64::INFINITY, f64::NEG_INFINITY);
        for n in 0..steps {
            sch.step(&m, n as f64 * h, h, &mut x, &[], &[]);
            let (e1, d1) = (energy(&x), dissipation(&x));
            let quad = 0.5 * h * (d + d1);
            max_res = max_res.max((e1 - e + quad).abs());
            min_diss = min_diss.min(quad);
            max_de = max_de.max(e1 - e);
            (e, d) = (e1, d1);
        }
        (max_res, min_diss, max_de)
    };
    let (r1, _, de1) = run(1e-8);
    let (r2, q2, de2) = run(5e-9);
    let ratio = r1 / r2;
    eprintln!("energy: max residual {r1:e} (h = 1e-8), {r2:e} (h = 5e-9), ratio {ratio:.2}; min dissipation per step {q2:e}; max dE {de1:e}, {de2:e}");
    assert!((6.0..10.0).contains(&ratio), "residual ratio {ratio} (h³ gives 8)");
    assert!(r2 < 1e-3 * q2, "residual {r2:e} vs dissipation {q2:e}");
    assert!(de1 < 0.0 && de2 < 0.0, "E increased: {de1:e}, {de2:e}");
}

// ---------------------------------------------------------------------------------------------
// No allocation in the drift
// ---------------------------------------------------------------------------------------------

/// The drift (every term, a pending bead, Maxwell and Kelvin–Voigt) and the Kelvin–Voigt
/// `stress_rate` allocate nothing, from the first call on: the model sizes its scratch when
/// the bead set is built (`rebuild_noise`).
#[test]
fn drift_does_not_allocate() {
    let all = "[forces.gravity]\n[forces.field]\npotential_v = 9000.0\n[forces.coulomb]\n[forces.surface_tension]\n[forces.drag]\n[forces.lift]";
    for law in ["maxwell", "kelvin-voigt"] {
        let sc = scene("jetspin-1.21", &format!("{AIR}\n{all}\n[forces.viscoelastic]\nmodel = \"{law}\""));
        let (mut m, x) = model(&sc, 12);
        let mut out = vec![0.0; m.dim()];
        let mut sr = vec![0.0; N];
        let before = allocs();
        m.drift(0.0, &x, &mut out);
        m.stress_rate(0.0, &x, &mut sr);
        assert_eq!(allocs() - before, 0, "{law}");
        // A pending bead adds a Coulomb point without a rebuild (run.rs sets it directly).
        m.pending = Some(jetsde::jet::model::Pending { id: 50 });
        let before = allocs();
        m.drift(0.0, &x, &mut out);
        assert_eq!(allocs() - before, 0, "{law} with a pending bead");
        assert!(out.iter().all(|v| v.is_finite()));
    }
}
