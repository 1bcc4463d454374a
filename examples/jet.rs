//! How do I drive the jet model from Rust?
//!
//! Load a scene, change a parameter (the nozzle–collector distance), and run a small
//! ensemble to the first contact with the collector; the ensemble writes its tables into a
//! scratch directory and returns the first hits.
//!
//! `cargo run --release --example jet`
use jetsde::jet::run::{RunConfig, Stop};
use jetsde::jet::scene::Scene;
use jetsde::study::jet::ensemble::ensemble;

fn main() -> jetsde::Result<()> {
    let file = concat!(env!("CARGO_MANIFEST_DIR"), "/experiments/scenes/paper-case-2.toml");
    let scene = Scene::load(file)?;
    // Change a parameter through the scene file's own validation: edit the parsed file, then
    // parse it again (units, ranges and derived material data are checked as for a file).
    let mut spec = scene.spec.clone();
    let h0 = spec.setup.collector_distance_m;
    spec.setup.collector_distance_m = 0.5 * h0;
    let text = toml::to_string(&spec).map_err(|e| jetsde::Error::invalid("scene", "re-serialised", e.to_string()))?;
    let scene = Scene::parse(&text, "paper-case-2 with half the distance")?;
    let mut cfg = RunConfig::from_scene(&scene, Some("sra3"), Some(1e-6), Some("first-hit"), Some(7))?;
    cfg.stop = Stop::FirstHit { max_time: 0.2 };
    let out = std::env::temp_dir().join("jetsde-example-jet");
    jetsde::output::create_out_dir(&out)?;
    let res = ensemble(&scene, &cfg, 4, &out, &|| {})?;
    println!("collector at {:.3} m (scene: {:.3} m); tables in {}", 0.5 * h0, h0, out.display());
    for (traj, hit, _phase) in &res.hits {
        println!("trajectory {traj}: first hit at t = {:.4e} s, impact speed {:.3} m/s", hit.t_first, hit.v_jet);
    }
    Ok(())
}
