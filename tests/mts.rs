//! Coulomb multiple time stepping (`[forces.coulomb.multiple_step]`, src/jet/mts.rs) in
//! `legacy-jetspin`: exact when every pair is inner; on a real run its error in the first-hit
//! observables is far below the time step's own; bad tables and other schemes are refused
//! with the key named.

use std::path::Path;

use jetsde::jet::legacy::LegacyJetspin;
use jetsde::jet::model::JetModel;
use jetsde::jet::run::{self, JetPath, RunConfig, Stop};
use jetsde::jet::scene::Scene;
use jetsde::scheme::Scheme;
use jetsde::sde::{Diffusion, Sde};

mod jet_states;

fn case2_text() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/scenes/paper-case-2.toml")).unwrap()
}

/// Case II's scene text with `table` appended after its `[forces.coulomb]` line, and the
/// collector at `distance` m if given.
fn scene_with(table: &str, distance: Option<f64>) -> String {
    let src = case2_text();
    let mut s = src.replacen("[forces.coulomb]\n", &format!("[forces.coulomb]\n{table}\n"), 1);
    assert_ne!(s, src, "the case II scene no longer has a `[forces.coulomb]` line");
    if let Some(d) = distance {
        let t = s.replace("collector_distance_m = 0.16", &format!("collector_distance_m = {d}"));
        assert_ne!(t, s, "the case II scene no longer spells its collector distance as expected");
        s = t;
    }
    s
}

fn parse(text: &str) -> jetsde::error::Result<Scene> {
    Scene::parse(text, "mts-test.toml")
}

/// `steps` legacy steps from the same bent state with and without multiple time stepping;
/// the largest component difference relative to the component's scale (positions l_step,
/// velocities 1 m/s, stresses 1 kPa) and the MTS counters.
fn drift_apart(table: &str, n: usize, steps: usize) -> (f64, jetsde::jet::mts::MtsStats) {
    let sc_m = parse(&scene_with(table, None)).unwrap();
    let sc_e = parse(&case2_text()).unwrap();
    let (mm, mut xm) = JetModel::with_beads(&sc_m, 1, 0, n).unwrap();
    let (me, _) = JetModel::with_beads(&sc_e, 1, 0, n).unwrap();
    jet_states::bent_state(&mm, &mut xm);
    let mut xe = xm.clone();
    let (mut sm, mut se) = (LegacyJetspin::new(&mm), LegacyJetspin::new(&me));
    let h: f64 = 1e-8;
    let m = mm.diffusion().noise_dim();
    let mut dw = vec![0.0; m];
    let mut dz = vec![0.0; m];
    let mut worst = 0.0f64;
    let l = mm.material.segment_length;
    for k in 0..steps {
        for (j, (w, z)) in dw.iter_mut().zip(dz.iter_mut()).enumerate() {
            // Deterministic increments of the right size (√h and h^{3/2}).
            let u = ((k * 31 + j * 17) as f64 * 0.618).sin();
            *w = h.sqrt() * u;
            *z = 0.5 * h * *w;
        }
        sm.step(&mm, k as f64 * h, h, &mut xm, &dw, &dz);
        se.step(&me, k as f64 * h, h, &mut xe, &dw, &dz);
    }
    for (i, (a, b)) in xm.iter().zip(&xe).enumerate() {
        let scale = if i < 3 * n { l } else if i < 6 * n { 1.0 } else { 1e3 };
        worst = worst.max((a - b).abs() / scale);
    }
    assert!(xm.iter().all(|v| v.is_finite()));
    (worst, sm.mts_stats().expect("the scene has multiple_step"))
}

#[test]
fn every_pair_inner_is_the_exact_sum() {
    // r_p = 10 m puts every pair in the list: the outer force is the exact sum minus the same
    // pairs summed in another order (≈ 1e-16 relative) and its slope that rounding over
    // 20 steps. So the two runs agree to rounding, amplified a little by 400 steps.
    let (d, st) = drift_apart("multiple_step = { every = 20, primary_cutoff_m = 10.0 }", 60, 400);
    eprintln!("all inner: max scaled difference {d:.3e}, {st:?}");
    assert_eq!(st.list_steps, 20, "one list step every 20 of 400 steps");
    assert_eq!(st.inner_pairs, 61 * 60 / 2, "all pairs of the 61 Coulomb points (the nozzle and 60 beads) listed");
    assert!(d < 1e-9, "all-inner multiple time stepping differs from the exact sum by {d:.3e}");
}

#[test]
fn extrapolated_outer_force_is_close() {
    // r_p = 1 mm (a few neighbours inner), a list every 50 steps: 8 list steps in 400, each
    // measuring the extrapolation against the exact sum. The outer force changes on the jet's
    // time scale (~10 µs) against 0.5 µs between lists: relative errors ~ (0.05)² or below.
    let (d, st) = drift_apart("multiple_step = { every = 50, primary_cutoff_m = 0.001 }", 60, 400);
    eprintln!("r_p = 1 mm, every 50: max scaled difference {d:.3e}, {st:?}");
    assert_eq!(st.list_steps, 8, "a list step at steps 0, 50, …, 350");
    assert!(st.inner_pairs > 0 && st.inner_pairs < 61 * 60 / 2, "a partial list: {} pairs", st.inner_pairs);
    assert!(st.max_rel_error > 0.0 && st.max_rel_error < 1e-3, "extrapolation error {:.3e}", st.max_rel_error);
    // Measured 9.1e-7 (a velocity, m/s): the extrapolation's force error integrated over
    // 4 µs; ten times that bounds it while still catching a wrong slope (which would move
    // velocities by ~F_out/m · 4 µs ~ 1e-3).
    assert!(d < 1e-5, "400 steps moved the state by {d:.3e} (scaled)");
}

#[test]
fn displacement_rule_adds_list_steps() {
    // Δr = 1e-7 m: the bent chain's beads move ~0.05 m/s · 10 ns = 5e-10 m a step, so two of
    // them pass Δr/2 after ~100 steps; with `every` = 1000 every list step after the first is
    // the displacement rule's.
    let (_, st) = drift_apart("multiple_step = { every = 1000, primary_cutoff_m = 0.001, max_displacement_m = 1e-7 }", 60, 400);
    eprintln!("{st:?}");
    assert!(st.list_steps > 1, "no list step from the displacement rule: {st:?}");
    let (_, st0) = drift_apart("multiple_step = { every = 1000, primary_cutoff_m = 0.001 }", 60, 400);
    assert_eq!(st0.list_steps, 1);
}

fn first_hit(text: &str, dt: f64, trajectory: u64) -> run::FirstHit {
    let sc = parse(text).unwrap();
    // One exact Brownian tree (cell 1e-8 s) for every Δt, so runs at h and 2h of a trajectory
    // see the same path and their difference is the step's error, not another path's.
    let c = RunConfig {
        scheme: jetsde::jet::schemes::LEGACY,
        dt,
        stop: Stop::FirstHit { max_time: 1.0 },
        seed: 5,
        trajectory,
        print_every: 1.0,
        path: JetPath::Tree { cell: 1e-8 },
        ..RunConfig::default()
    };
    run::run(&sc, &c, None, &|_| {}).unwrap().first_hit.expect("reaches the collector")
}

#[test]
fn first_hit_error_is_below_the_time_step_error() {
    // Case II on a 2-cm collector (t_first ≈ 1.4 ms, ~20 beads), r_p = 5 mm, a list every 100
    // steps, on the same Brownian path as the exact runs. The approximation is only worth
    // having if its error is far below the error of the time step it runs at. Measured (seed
    // 5, paths 0 and 1), as a fraction of |q(2h) − q(h)|: t_first 0.2–0.3 %, λ 0.06–0.4 %,
    // v_jet 0.35–0.42 %. A tenth is the bound: it holds with a margin of 20 and fails for
    // settings that are not worth having — r_p = 2 mm at 100 steps gives 1.3–16 % (path 0), r_p = 0
    // (every pair extrapolated) 37–540 %, as much as the step's own error. (A list every 20
    // steps with r_p = 2 mm: below 0.05 %.)
    let exact = scene_with("", Some(0.02));
    let mts = scene_with("multiple_step = { every = 100, primary_cutoff_m = 0.005 }", Some(0.02));
    for p in 0..2 {
        let e1 = first_hit(&exact, 1e-8, p);
        let e2 = first_hit(&exact, 2e-8, p);
        let m1 = first_hit(&mts, 1e-8, p);
        for (what, e1, e2, m1) in [("t_first", e1.t_first, e2.t_first, m1.t_first), ("lambda", e1.lambda, e2.lambda, m1.lambda), ("v_jet", e1.v_jet, e2.v_jet, m1.v_jet)] {
            let (approx, step) = ((m1 - e1).abs(), (e2 - e1).abs());
            eprintln!("path {p} {what}: |mts − exact| = {approx:.3e}, |q(2h) − q(h)| = {step:.3e}");
            assert!(approx <= 0.1 * step, "path {p} {what}: multiple time stepping moves it by {approx:.3e}, the step's own error is {step:.3e}");
        }
    }
}

#[test]
fn bad_tables_are_refused_by_key() {
    for (table, key) in [
        ("multiple_step = { every = 0, primary_cutoff_m = 0.01 }", "forces.coulomb.multiple_step.every"),
        ("multiple_step = { every = 10, primary_cutoff_m = -1.0 }", "forces.coulomb.multiple_step.primary_cutoff_m"),
        ("multiple_step = { every = 10, primary_cutoff_m = 0.01, max_displacement_m = 0.0 }", "forces.coulomb.multiple_step.max_displacement_m"),
        ("multiple_step = { every = 10, primary_cutoff_m = 0.01, cutoff = 1 }", "cutoff"),
        ("far_field = \"barnes-hut\"\nmultiple_step = { every = 10, primary_cutoff_m = 0.01 }", "forces.coulomb.multiple_step"),
    ] {
        let e = parse(&scene_with(table, None)).err().unwrap_or_else(|| panic!("accepted: {table}")).to_string();
        assert!(e.contains(key) && e.contains("mts-test.toml"), "{table}: message `{e}` does not name {key} and the file");
    }
}

#[test]
fn other_schemes_refuse_multiple_step() {
    let sc = parse(&scene_with("multiple_step = { every = 10, primary_cutoff_m = 0.01 }", Some(0.02))).unwrap();
    for s in ["sra3", "em", "imex"] {
        let c = RunConfig { scheme: jetsde::jet::schemes::parse(s).unwrap(), dt: 1e-7, stop: Stop::Time(1e-6), ..RunConfig::default() };
        let e = run::run(&sc, &c, None, &|_| {}).err().unwrap_or_else(|| panic!("{s} ran with multiple_step")).to_string();
        assert!(e.contains("forces.coulomb.multiple_step") && e.contains("legacy-jetspin"), "{s}: `{e}`");
    }
}
