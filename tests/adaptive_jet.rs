//! The jet on an exact Brownian tree, adaptive jet runs, and time-step selection on a scene.

use jetsde::brownian::{BrownianPath, GridPath, rng::trajectory_key};
use jetsde::jet::model::JetModel;
use jetsde::jet::run::{self, JetPath, JetScheme, RunConfig, Stop};
use jetsde::jet::scene::Scene;
use jetsde::scheme::{self, SchemeName};
use jetsde::sde::{Diffusion, Sde};

fn scene(name: &str) -> Scene {
    Scene::load(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/scenes").join(name)).unwrap()
}

fn cfg(scheme: JetScheme, dt: f64, until: f64, seed: u64, path: JetPath) -> RunConfig {
    RunConfig { scheme, dt, stop: Stop::Time(until), seed, trajectory: 0, print_every: until, path, ..Default::default() }
}

/// Lead-bead position and velocity of a run.
fn lead(sc: &Scene, c: &RunConfig) -> (usize, [f64; 6]) {
    let (m, x) = run::run_to_state(sc, c).unwrap();
    let n = m.n();
    let r = JetModel::r(&x, n);
    let v = JetModel::v(&x, n, n);
    (n, [r.x, r.y, r.z, v.x, v.y, v.z])
}

/// The default path is the grid path, bit for bit: a run of `k` steps equals the same steps
/// taken by hand on a `GridPath` with one cell per step keyed by the trajectory and the
/// beads' permanent ids (before the first event, so no bead-set change intervenes).
#[test]
fn grid_default_is_the_grid_path_bit_for_bit() {
    let sc = scene("paper-case-2.toml");
    let (dt, k) = (1e-7, 200u64);
    let c = cfg(JetScheme::Generic(SchemeName::Sra3), dt, k as f64 * dt, 7, JetPath::default());
    assert_eq!(c.path, JetPath::Grid);
    let (m_run, x_run) = run::run_to_state(&sc, &c).unwrap();
    let (model, mut x) = JetModel::from_scene(&sc, 7, 0).unwrap();
    assert_eq!(m_run.n(), model.n(), "no bead-set change within the test span");
    let keys: Vec<u64> = (0..model.diffusion().noise_dim()).map(|j| model.noise_key(j)).collect();
    let mut path = GridPath::new(0.0, dt, trajectory_key(7, 0), &keys).unwrap();
    let mut sch = scheme::build(&model, SchemeName::Sra3, "jet").unwrap();
    let m = keys.len();
    let (mut dw, mut dz) = (vec![0.0; m], vec![0.0; m]);
    for i in 0..k {
        let (t0, t1) = (i as f64 * dt, (i + 1) as f64 * dt);
        path.increment(t0, t1, &mut dw, Some(&mut dz)).unwrap();
        sch.step(&model, t0, dt, &mut x, &dw, &dz);
    }
    assert_eq!(x.len(), x_run.len());
    for (a, b) in x.iter().zip(&x_run) {
        assert_eq!(a.to_bits(), b.to_bits());
    }
}

/// On a tree path, fixed-step runs at Δt, Δt/2, Δt/4 of one seed see one Brownian path, so
/// their distance from a fine reference (Δt/16) on that path shrinks as Δt falls; on the grid
/// path each Δt draws its own noise and the distance stays at the size of the noise.
///
/// Case II with insertion off (stage S1 of methods.md §5.5: one bead, every force and the
/// noise on, no events), SRA3, T = 2e-4 s, three seeds. Measured (lead-bead position, mean
/// over the seeds): tree 4.3e-14 m at 4e-8 s → 1.6e-15 m at 1e-8 s (slope ≈ 2.3); grid
/// ≈ 2e-7 m at every Δt. The assertions leave a wide margin: every seed's tree error must fall
/// from Δt to Δt/4, the mean by at least 4× (order ≥ 1 would give 4×), and the grid's
/// finest-step distance must exceed the tree's coarsest by 100× (it is ~10⁶×).
#[test]
fn tree_path_runs_converge_to_each_other() {
    let mut sc = scene("paper-case-2.toml");
    sc.spec.events.insertion = false;
    let t_end = 2e-4;
    let base = 4e-8;
    let s = JetScheme::Generic(SchemeName::Sra3);
    let tree = JetPath::tree_for(&[base, base / 16.0]).unwrap();
    assert_eq!(tree, JetPath::Tree { cell: base / 16.0 });
    let dist = |a: &[f64; 6], b: &[f64; 6]| (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt();
    let (mut tree_err, mut grid_err) = ([0.0; 3], [0.0; 3]);
    for seed in [1u64, 2, 3] {
        let (_, xr) = lead(&sc, &cfg(s, base / 16.0, t_end, seed, tree));
        let (_, xgr) = lead(&sc, &cfg(s, base / 16.0, t_end, seed, JetPath::Grid));
        let mut e = [0.0; 3];
        for (i, f) in [1.0, 2.0, 4.0].into_iter().enumerate() {
            let dt = base / f;
            e[i] = dist(&lead(&sc, &cfg(s, dt, t_end, seed, tree)).1, &xr);
            tree_err[i] += e[i] / 3.0;
            grid_err[i] += dist(&lead(&sc, &cfg(s, dt, t_end, seed, JetPath::Grid)).1, &xgr) / 3.0;
        }
        assert!(e[2] < e[0], "seed {seed}: tree errors {e:?} do not fall with Δt");
    }
    assert!(tree_err[2] * 4.0 < tree_err[0], "tree errors {tree_err:?}");
    assert!(grid_err[2] > 100.0 * tree_err[0], "grid {grid_err:?} vs tree {tree_err:?}");
}

/// Steps that are no dyadic refinement of each other have no common tree cell: a clear error.
#[test]
fn tree_for_rejects_unrelated_steps() {
    let e = JetPath::tree_for(&[1e-7, 3e-8]).unwrap_err().to_string();
    assert!(e.contains("steps") && e.contains("dyadic"), "{e}");
    assert!(JetPath::parse("lattice", 1e-9).unwrap_err().to_string().contains("grid"));
    assert!(JetPath::parse("tree", -1.0).unwrap_err().to_string().contains("--tree-cell"));
}
