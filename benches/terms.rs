//! The jet's drift, term by term: leaving a force table out of the scene removes its cost,
//! and dispatching over the present terms costs nothing measurable against a hand-fused drift.
//!
//! State: the paper's case II run with `legacy-jetspin` at Δt = 1e-7 s to t = 9 ms (a bent,
//! stressed, moving jet of ~110 beads, a few ms before the first hit). Each variant is
//! the model built from the scene *without* some tables, evaluated at that same state
//! (bead arrays and pending bead copied over), so the geometry is identical.
//!
//! The hand-fused drift at the end is a from-scratch single loop for the scene without
//! Coulomb and noise (gravity, field, Maxwell stress, surface tension, drag, lift under the
//! jetspin-1.20 conventions), with no `Option`/flag tests. It is checked against the model's
//! drift to 1e-12 relative before timing; the O(n) terms are where a per-bead dispatch cost
//! would show (the O(n²) Coulomb sum would hide it).
//!
//! Run: `cargo bench --bench terms -- --noplot`

mod common;

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use jetsde::jet::model::JetModel;
use jetsde::jet::params::{DragLaw, LiftLength, TensionOnly};
use jetsde::jet::run::{self, RunConfig, Stop};
use jetsde::jet::scene::{Scene, SceneFile};
use jetsde::sde::Sde;
use nalgebra::Vector3;

type V3 = Vector3<f64>;

fn scene() -> Scene {
    Scene::load(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/scenes/paper-case-2.toml")).expect("bundled scene")
}

/// `base`'s model at the state `(m0, x)` with the scene edited by `edit`.
fn variant(base: &Scene, m0: &JetModel, edit: impl Fn(&mut SceneFile)) -> JetModel {
    let mut s = base.clone();
    edit(&mut s.spec);
    let (mut m, _) = JetModel::with_beads(&s, 1, 0, m0.n()).expect("valid variant");
    m.beads = m0.beads.clone();
    m.pending = m0.pending;
    m.nozzle = m0.nozzle.clone();
    m.rebuild_noise();
    m
}

/// The drift of the no-Coulomb, no-noise scene as one fused loop (see the module docs).
fn fused(m: &JetModel, t: f64, x: &[f64], out: &mut [f64], len: &mut [f64], tan: &mut [V3], area: &mut [f64], kc: &mut [V3]) {
    let n = m.n();
    let (mat, d) = (&m.material, &m.derived);
    let air = m.air.expect("air");
    let g = m.terms.gravity.expect("gravity").g;
    let e0 = m.terms.field.expect("field").e0;
    let r0 = m.nozzle.position(t);
    let r = |k: usize| V3::new(x[3 * (k - 1)], x[3 * (k - 1) + 1], x[3 * (k - 1) + 2]);
    let v = |k: usize| V3::new(x[3 * n + 3 * (k - 1)], x[3 * n + 3 * (k - 1) + 1], x[3 * n + 3 * (k - 1) + 2]);
    let v0 = m.nozzle.velocity(t);
    let mut rp = r0;
    for k in 1..=n {
        let e = r(k) - rp;
        len[k] = e.norm();
        let il = 1.0 / len[k];
        tan[k] = e * il;
        area[k] = m.beads.volume[k - 1] * il;
        rp = r(k);
    }
    let pending = m.pending.map(|_| m.pending_position(r0, r(1)));
    for k in 1..n {
        let up = if k == 1 { pending.unwrap_or(r0) } else { r(k - 1) };
        kc[k] = JetModel::curvature_vector(r(k + 1), r(k), up);
    }
    for k in 1..=n {
        let o = 3 * (k - 1);
        if m.beads.frozen[k - 1] {
            out[o..o + 3].fill(0.0);
            out[3 * n + o..3 * n + o + 3].fill(0.0);
            out[6 * n + k - 1] = 0.0;
            continue;
        }
        let vk = v(k);
        out[o..o + 3].copy_from_slice(vk.as_slice());
        let mk = m.beads.mass[k - 1];
        let mut f = V3::new(mk * g + m.beads.charge[k - 1] * e0, 0.0, 0.0);
        f -= tan[k] * (area[k] * x[6 * n + k - 1]);
        let u = (vk - V3::new(air.velocity, 0.0, 0.0)).dot(&tan[k]);
        f -= tan[k] * (d.drag_coefficient * len[k].powf(0.905) * u.abs().powf(1.19));
        if k < n {
            f += tan[k + 1] * (area[k + 1] * x[6 * n + k]);
            let s = 0.25 * (area[k].sqrt() + area[k + 1].sqrt()).powi(2);
            f += kc[k] * (mat.surface_tension * s - air.density * s * 0.01 * u * u);
        }
        let a = f / mk;
        out[3 * n + o..3 * n + o + 3].copy_from_slice(a.as_slice());
        let vp = if k == 1 { v0 } else { v(k - 1) };
        let ldot = (vk - vp).dot(&tan[k]);
        out[6 * n + k - 1] = mat.elastic_modulus * ldot / len[k] - x[6 * n + k - 1] / d.tau;
    }
}

fn terms(c: &mut Criterion) {
    let base = scene();
    let cfg = RunConfig { scheme: jetsde::jet::schemes::LEGACY, dt: 1e-7, stop: Stop::Time(9e-3), seed: 317, trajectory: 0, print_every: 1e-3, ..Default::default() };
    let (m0, x) = run::run_to_state(&base, &cfg).expect("case II runs");
    let t = 9e-3;
    let n = m0.n();
    eprintln!("terms: case II at t = {t} s, n = {n} beads");
    let variants: Vec<(&str, JetModel)> = vec![
        ("all terms", variant(&base, &m0, |_| {})),
        ("no coulomb", variant(&base, &m0, |s| s.forces.coulomb = None)),
        ("no drag, lift", variant(&base, &m0, |s| {
            s.forces.drag = None;
            s.forces.lift = None;
        })),
        ("no surface tension", variant(&base, &m0, |s| s.forces.surface_tension = None)),
        ("gravity + field only", variant(&base, &m0, |s| {
            s.forces.coulomb = None;
            s.forces.viscoelastic = None;
            s.forces.surface_tension = None;
            s.forces.drag = None;
            s.forces.lift = None;
            s.forces.noise = None;
        })),
    ];
    let mut out = vec![0.0; x.len()];
    let mut g = c.benchmark_group(format!("jet_drift/case2 n={n}"));
    for (name, m) in &variants {
        g.bench_function(*name, |b| b.iter(|| m.drift(black_box(t), black_box(&x), black_box(&mut out))));
    }
    // Fused against dispatched, on the scene without Coulomb and noise.
    let nc = variant(&base, &m0, |s| {
        s.forces.coulomb = None;
        s.forces.noise = None;
    });
    assert_eq!(nc.conventions.drag, DragLaw::EvenLegacy);
    assert_eq!(nc.conventions.lift_length, LiftLength::LengthUnit);
    assert_eq!(nc.conventions.tension_only, TensionOnly::Never);
    let (mut len, mut area) = (vec![0.0; n + 2], vec![0.0; n + 2]);
    let (mut tan, mut kc) = (vec![V3::zeros(); n + 2], vec![V3::zeros(); n + 2]);
    let mut want = vec![0.0; x.len()];
    nc.drift(t, &x, &mut want);
    fused(&nc, t, &x, &mut out, &mut len, &mut tan, &mut area, &mut kc);
    for (i, (a, b)) in out.iter().zip(&want).enumerate() {
        assert!((a - b).abs() <= 1e-12 * b.abs().max(1e-300) + 1e-300 || (a - b).abs() <= 1e-12 * want.iter().map(|w| w.abs()).fold(0.0, f64::max), "component {i}: fused {a} vs model {b}");
    }
    g.bench_function("no coulomb/noise: model (dispatched)", |b| b.iter(|| nc.drift(black_box(t), black_box(&x), black_box(&mut out))));
    g.bench_function("no coulomb/noise: hand-fused", |b| {
        b.iter(|| fused(&nc, black_box(t), black_box(&x), black_box(&mut out), &mut len, &mut tan, &mut area, &mut kc))
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = common::quick();
    targets = terms
}
criterion_main!(benches);
