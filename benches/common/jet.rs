//! Shared by `jet_step.rs` and `jet_step_cpu.rs`: the case II states, the schemes, the
//! increments (see `jet_step.rs`).

use jetsde::brownian::rng::KeyedRng;
use jetsde::jet::imex::{ImexSolver, ImexTheta};
use jetsde::jet::legacy::LegacyJetspin;
use jetsde::jet::model::JetModel;
use jetsde::jet::run::{self, RunConfig, Stop};
use jetsde::jet::scene::Scene;
use jetsde::scheme::{self, Scheme, SchemeName};
use rand_core::Rng;

/// Step size (s).
pub const H: f64 = 1e-8;

pub fn scene() -> Scene {
    Scene::load(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/scenes/paper-case-2.toml")).expect("bundled scene")
}

/// Standard normals by Box–Muller from a fixed keyed stream.
pub fn normals(key: u64, m: usize) -> Vec<f64> {
    let mut r = KeyedRng::new(key);
    let mut u = || ((r.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
    (0..m).map(|_| (-2.0 * u().ln()).sqrt() * (2.0 * std::f64::consts::PI * u()).cos()).collect()
}

/// Every scheme `jetsde run --scheme` accepts, built for `m`.
pub fn schemes(m: &JetModel) -> Vec<(String, Box<dyn Scheme<JetModel>>)> {
    let mut v: Vec<(String, Box<dyn Scheme<JetModel>>)> = vec![("legacy-jetspin".into(), Box::new(LegacyJetspin::new(m)))];
    for name in SchemeName::ALL.into_iter().chain([SchemeName::BaoabJ]) {
        v.push((name.as_str().into(), scheme::build(m, name, &m.name).expect("jet scheme")));
    }
    v.push(("imex".into(), Box::new(ImexTheta::new(m, 1.0, ImexSolver::BlockThomas).expect("imex"))));
    v.push(("imex-faer".into(), Box::new(ImexTheta::new(m, 1.0, ImexSolver::Faer).expect("imex-faer"))));
    v
}


/// The two benchmark states (module docs of `jet_step.rs`): case II at t = 12 ms (≈ 154 beads)
/// and a 400-bead case II chain; each with its time.
pub fn states() -> Vec<(JetModel, Vec<f64>, f64)> {
    let sc = scene();
    let cfg = RunConfig { scheme: jetsde::jet::schemes::LEGACY, dt: 1e-7, stop: Stop::Time(12e-3), seed: 317, trajectory: 0, print_every: 1e-3, ..Default::default() };
    let (m150, x150) = run::run_to_state(&sc, &cfg).expect("case II runs");
    let (m400, x400) = JetModel::with_beads(&sc, 317, 0, 400).expect("400-bead chain");
    vec![(m150, x150, 12e-3), (m400, x400, 0.0)]
}

/// Fixed increments for `m` noise components: `ΔW = √H U₁`, `ΔZ = H(ΔW/2 + √(H/12) U₂)`.
pub fn increments(m: usize) -> (Vec<f64>, Vec<f64>) {
    let dw: Vec<f64> = normals(1, m).iter().map(|u| H.sqrt() * u).collect();
    let dz: Vec<f64> = dw.iter().zip(normals(2, m)).map(|(w, u)| H * (w / 2.0 + (H / 12.0).sqrt() * u)).collect();
    (dw, dz)
}
