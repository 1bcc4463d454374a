//! Late observables (stationary Θ/λ/Λ, profiles along s, density field, deposition map,
//! fibre radius) on hand-built configurations with known answers, and through the ensemble.

use jetsde::study::jet::ensemble;
use jetsde::jet::model::JetModel;
use jetsde::jet::observables::{DensityTable, DepositionTable, FibreRadiusTable, Observations, OutputsTable, ProfilesTable, StationaryTable};
use jetsde::jet::run::{self, RunConfig, Stop};
use jetsde::jet::scene::Scene;

fn scene(name: &str) -> Scene {
    Scene::load(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/scenes").join(name)).unwrap()
}

fn all_outputs() -> OutputsTable {
    OutputsTable {
        after_first_hit_s: 0.0,
        sample_every_s: None,
        stationary: Some(StationaryTable {}),
        profiles: Some(ProfilesTable { s_bins: 10 }),
        density: Some(DensityTable { box_m: [0.16, 0.08, 0.08], cell_m: 1e-3 }),
        deposition: Some(DepositionTable { half_width_m: 0.04, cell_m: 1e-3 }),
        fibre_radius: Some(FibreRadiusTable { max_m: 2e-5, bins: 20 }),
        snapshots: None,
        impacts: None,
    }
}

/// Beads on a circle of radius R through the nozzle (the origin) in the x–y plane: every
/// segment has the same length l = 2R sin(Δ/2), every bead but the leading one the curvature
/// 1/R, bead k sits at s = k/n, and its radius is √(V*/(π l)). Θ and λ follow from the
/// leading bead's position.
#[test]
fn profiles_and_stationary_means_on_a_circular_arc() {
    let mut sc = scene("no-air-jet.toml");
    sc.spec.perturbation = None; // the nozzle stays at the origin
    // 43 beads: k/43 is never a multiple of 1/10 below 1, so no bead sits on a bin edge
    // where round-off would decide its bin.
    let n = 43;
    let (model, mut x) = JetModel::with_beads(&sc, 1, 0, n).unwrap();
    let (r, step) = (0.02, 0.02);
    for k in 1..=n {
        let th = k as f64 * step;
        x[3 * (k - 1)] = r * th.sin();
        x[3 * (k - 1) + 1] = r * (1.0 - th.cos());
        x[3 * (k - 1) + 2] = 0.0;
    }
    let mut obs = Observations::new(&all_outputs());
    obs.sample(&model, &x, 0.0);
    obs.sample(&model, &x, 0.0);
    let l = 2.0 * r * (0.5 * step).sin();
    let st = obs.stationary.unwrap();
    assert_eq!(st.lambda.n, 2);
    assert!((st.lambda.mean / (n as f64 * l) - 1.0).abs() < 1e-12, "λ {}", st.lambda.mean);
    let lead = JetModel::r(&x, n);
    let half = (lead.y.hypot(lead.z) / lead.x).atan().to_degrees();
    assert!((st.theta_paper_deg.mean - half).abs() < 1e-10);
    assert!((st.theta_full_deg.mean - 2.0 * half).abs() < 1e-10);
    assert!((st.tortuosity.mean - n as f64 * l / lead.norm()).abs() < 1e-10);
    // Table 3's Λ: λ over the collector distance, not over |r_lead|.
    assert!((st.tortuosity_collector.mean - n as f64 * l / model.collector).abs() < 1e-10);
    assert!((st.tortuosity_collector.mean - st.tortuosity.mean).abs() > 1e-3, "the two definitions must differ off the axis");
    let a = (model.beads.volume[0] / (std::f64::consts::PI * l)).sqrt();
    let bins = obs.profiles.as_ref().unwrap();
    for (i, b) in bins.iter().enumerate() {
        // Bead k has s = k/n exactly: bin ⌊10k/n⌋ (s = 1 in the last bin), sampled twice; the
        // leading bead has no curvature.
        let in_bin = (1..=n).filter(|&k| (10 * k / n).min(9) == i).count() as u64;
        assert_eq!(b.radius.total(), 2 * in_bin, "bin {i}");
        assert_eq!(b.curvature_moments.n, 2 * (in_bin - (i == 9) as u64), "bin {i}");
        // Identical samples: the median is interpolated inside one log bin of 2.3 %.
        assert!((b.radius.quantile(0.5) / a - 1.0).abs() < 0.025, "bin {i}: {} vs {a}", b.radius.quantile(0.5));
        assert!((b.curvature_moments.mean * r - 1.0).abs() < 1e-6, "bin {i}: κ {}", b.curvature_moments.mean);
        assert!((b.curvature.quantile(0.5) * r - 1.0).abs() < 0.025);
    }
    let d = obs.density.as_ref().unwrap();
    assert_eq!(d.inside, 2 * n as u64);
    assert_eq!(d.outside, 0);
    assert_eq!(d.counts.iter().map(|&c| c as u64).sum::<u64>(), 2 * n as u64);
    // The leading bead's cell by hand: x fastest, y offset by half the box.
    let (i, j, kk) = ((lead.x / 1e-3) as usize, ((lead.y + 0.04) / 1e-3) as usize, 40usize);
    assert!(d.counts[i + 160 * (j + 80 * kk)] >= 2);
}

/// Frozen beads are deposited fibre, not jet: they do not enter the density field; a bead
/// outside the box is counted as outside.
#[test]
fn density_skips_frozen_beads_and_counts_outside() {
    let sc = scene("no-air-jet.toml");
    let n = 5;
    let (mut model, mut x) = JetModel::with_beads(&sc, 1, 0, n).unwrap();
    model.beads.frozen[n - 1] = true;
    x[3 * (n - 2) + 1] = 0.5; // bead n−1 far off the axis
    let mut obs = Observations::new(&all_outputs());
    obs.sample(&model, &x, 0.0);
    let d = obs.density.as_ref().unwrap();
    assert_eq!((d.inside, d.outside), (n as u64 - 2, 1));
}

/// The deposition map and the fibre histogram count what they are given, in the right cells.
#[test]
fn deposition_and_fibre_radius_bins() {
    let mut obs = Observations::new(&all_outputs());
    obs.contact(0.0105, -0.0203);
    obs.contact(0.0105, -0.0203);
    obs.contact(0.5, 0.0);
    obs.removal(5.5e-6);
    obs.removal(3e-5);
    let m = obs.deposition.as_ref().unwrap();
    assert_eq!(m.side, 80);
    assert_eq!((m.inside(), m.outside), (2, 1));
    let (iy, iz) = (((0.0105 + 0.04) / 1e-3) as usize, ((-0.0203 + 0.04) / 1e-3) as usize);
    assert_eq!(m.counts[iy + 80 * iz], 2);
    let h = obs.fibre_radius.as_ref().unwrap();
    assert_eq!(h.counts[5], 1); // 5.5 µm in [5, 6) µm
    assert_eq!(h.over, 1);
}

/// An ensemble run past the first hit merges the late observables of its trajectories in
/// trajectory order: equal to merging the two single runs by hand, bit for bit, whatever
/// the threads; and it writes Table 3's rows into summary.csv.
#[test]
fn ensemble_late_observables_equal_merged_single_runs() {
    let mut sc = scene("paper-case-2.toml");
    let mut o = all_outputs();
    o.after_first_hit_s = 2e-4;
    o.sample_every_s = Some(1e-6);
    sc.spec.outputs = Some(o);
    // 2e-7 s is far inside the explicit stability limit (~2e-5 s, methods.md §0.3) and ends
    // the runs in seconds; the physics of the window does not matter here, only the plumbing.
    let c = RunConfig { scheme: jetsde::jet::schemes::LEGACY, dt: 2e-7, stop: Stop::Time(0.0112), seed: 5, trajectory: 0, print_every: 1e-3, ..Default::default() };
    let out = std::env::temp_dir().join(format!("jetsde-obs-ens-{}", std::process::id()));
    std::fs::create_dir_all(&out).unwrap();
    let ens = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap().install(|| ensemble::ensemble(&sc, &c, 2, &out, &|| {})).unwrap();
    assert_eq!(ens.hits.len(), 2, "both trajectories hit by 0.0112 s");
    let mut merged: Option<Observations> = None;
    for i in 0..2 {
        let mut ci = c.clone();
        ci.trajectory = i;
        let r = run::run(&sc, &ci, None, &|_| {}).unwrap();
        assert!(r.late_samples.unwrap() > 100, "the window opened: {:?}", r.late_samples);
        let l = r.late.unwrap();
        match merged.as_mut() {
            Some(m) => m.merge(&l),
            None => merged = Some(l),
        }
    }
    let m = merged.unwrap();
    let e = ens.late.unwrap();
    assert_eq!(e.stationary, m.stationary);
    assert_eq!(e.trajectory_means.len(), 2);
    assert_eq!(e.density, m.density);
    assert_eq!(e.deposition, m.deposition);
    assert_eq!(e.fibre_radius, m.fibre_radius);
    assert_eq!(e.profiles.as_ref().map(|p| p.len()), Some(10));
    let summary = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    for row in ["t_first,", "theta_full_deg,", "lambda_stationary,", "tortuosity_stationary,", "tortuosity_collector,"] {
        assert!(summary.lines().any(|l| l.starts_with(row)), "summary.csv lacks {row}:\n{summary}");
    }
    for f in ["first_hit.csv", "stationary_trajectories.csv", "stationary.csv", "profiles.csv", "density.csv", "density.vtk", "deposition.csv", "fibre_radius.csv"] {
        assert!(out.join(f).metadata().map(|m| m.len() > 0).unwrap_or(false), "{f} written");
    }
    let hits = std::fs::read_to_string(out.join("first_hit.csv")).unwrap();
    assert_eq!(hits.lines().next().unwrap(), "trajectory,t_first,v_jet,lambda,tortuosity,y,z,phase,v_jet_x,t_any");
    assert_eq!(hits.lines().count(), 3);
    std::fs::remove_dir_all(&out).ok();
}

/// A run that ends before the window opens samples nothing and says so (zero samples, NaN
/// means), instead of reporting a mean of nothing.
#[test]
fn window_that_never_opens_reports_zero_samples() {
    let mut sc = scene("paper-case-2.toml");
    sc.spec.outputs = Some(all_outputs());
    let c = RunConfig { scheme: jetsde::jet::schemes::LEGACY, dt: 2e-7, stop: Stop::Time(1e-3), seed: 5, trajectory: 0, print_every: 1e-3, ..Default::default() };
    let r = run::run(&sc, &c, None, &|_| {}).unwrap();
    assert_eq!(r.late_samples, Some(0));
    let rows = r.late.unwrap().stationary_rows();
    assert!(rows.iter().all(|row| row.2.is_nan() && row.6 == 0), "{rows:?}");
}
