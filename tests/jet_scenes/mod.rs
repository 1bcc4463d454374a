//! Jet scene files shared by test files (`mod jet_scenes;`).

#![allow(dead_code)]

/// The text of a scene named `name` with the paper's material (SI), the nozzle inflow
/// `nozzle_velocity_m_s` and the collector at 0.16 m; `tables` (forces, events, …) follow
/// `[setup]` verbatim.
pub fn paper_material_scene(name: &str, conventions: &str, nozzle_velocity_m_s: f64, tables: &str) -> String {
    // `{:?}`: an f64 always prints with a point or exponent, so TOML reads a float.
    format!(
        r#"version = 1
name = "{name}"
conventions = "{conventions}"

[jet]
nozzle_radius_m = 5.0e-5
segment_length_m = 2.0e-4
density_kg_m3 = 839.253525
charge_density_c_m3 = 14.67682018871869
viscosity_pa_s = 2.0
elastic_modulus_pa = 5000.0
surface_tension_n_m = 0.021133
nozzle_velocity_m_s = {nozzle_velocity_m_s:?}

[setup]
collector_distance_m = 0.16

{tables}
"#
    )
}
