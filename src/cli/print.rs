//! What the command line prints to the terminal: `jetsde list`, `jetsde scene show`, the
//! fitted orders of a study and the late-window summary of a run.

use std::path::Path;

use crate::catalogue;
use crate::error::Result;
use crate::scheme::SchemeName;
use crate::study;

pub(super) fn list() {
    println!("Problems (jetsde convergence --problem NAME):");
    for p in crate::study::all_problems() {
        let i = p.info();
        let compat: Vec<String> = SchemeName::EVERY.iter().filter(|s| p.check_scheme(**s).is_ok()).map(|s| s.to_string()).collect();
        println!("  {:<16} {}", i.name, i.title);
        println!(
            "  {:<16} [{}; noise {}{}; strong reference: {}; T = {}; schemes: {}]",
            "",
            i.label,
            p.noise_kind().name(),
            if i.structure.linear { ", linear drift" } else { "" },
            match i.reference {
                catalogue::StrongReference::Exact => "exact",
                catalogue::StrongReference::Fine => "fine path",
            },
            i.t_end,
            compat.join(",")
        );
        if let Some(n) = i.note {
            println!("  {:<16} note: {n}", "");
        }
    }
    println!();
    println!("Schemes (--schemes a,b,...):");
    println!(
        "  {:<16} {:<46} {:>8} {:>8} {:>8} {:>8} {:>4} {:>4}  {}",
        "name", "title", "str.add", "str.diag", "weak.add", "ode", "dZ", "est", "drift evals/step"
    );
    let o = |v: Option<f64>| v.map(|x| format!("{x}")).unwrap_or_else(|| "-".into());
    let row = |name: String, m: &crate::scheme::SchemeMeta| {
        println!(
            "  {:<16} {:<46} {:>8} {:>8} {:>8} {:>8} {:>4} {:>4}  {}",
            name,
            m.title,
            o(m.strong_additive),
            o(m.strong_diagonal),
            o(m.weak_additive),
            m.ode_order,
            if m.needs_dz { "yes" } else { "no" },
            if m.embedded_estimate { "yes" } else { "no" },
            m.drift_evals
        )
    };
    for s in SchemeName::EVERY {
        row(s.to_string(), s.meta());
    }
    println!();
    // The jet's own rows of the registry (`jetsde run/ensemble/dt --scheme`; they need the jet model).
    println!("Jet-only schemes (jetsde run, ensemble, dt --scene: --scheme; imex takes :θ in [0.5, 1]):");
    for r in crate::jet::schemes::ROWS {
        row(r.meta.name.to_string(), r.meta);
    }
    println!();
    println!("Strong order on linear drift with additive noise: 2 for platen15, sra1, sra3 (see the scheme docs).");
}

pub(super) fn scene_show(scene: &Path) -> Result<()> {
    use crate::jet::{params::Derived, scene::Scene};
    let sc = Scene::load(scene)?;
    let d = Derived::new(&sc.material, sc.air.as_ref());
    let m = &sc.material;
    println!("scene {} ({}), conventions {}", sc.spec.name, scene.display(), sc.spec.conventions);
    println!("  conventions: {:?}", sc.conventions);
    println!("derived quantities (SI):");
    println!("  bead volume V* = {:.6e} m^3, mass m* = {:.6e} kg, charge q* = {:.6e} C", d.volume, d.mass, d.charge);
    println!("  relaxation time tau = mu/G = {:.6e} s; length unit L0 = {:.6e} m", d.tau, d.length_unit);
    if sc.air.is_some() {
        println!("  drag coefficient c_D = {:.6e} (SI), gamma = c_D/m* = {:.6e} m^-1.095 s^-0.81", d.drag_coefficient, d.gamma);
        println!("  JETSPIN noise rule D_v = gamma (CGS numbers) = {:.6e} m^2 s^-3", d.jetspin_noise_intensity(1.0));
    }
    let f = &sc.spec.forces;
    let present = [
        ("gravity", f.gravity.is_some()),
        ("field", f.field.is_some()),
        ("coulomb", f.coulomb.is_some()),
        ("viscoelastic", f.viscoelastic.is_some()),
        ("surface_tension", f.surface_tension.is_some()),
        ("drag", f.drag.is_some()),
        ("lift", f.lift.is_some()),
        ("noise", f.noise.is_some()),
    ];
    println!("terms: {}", present.iter().filter(|p| p.1).map(|p| p.0).collect::<Vec<_>>().join(", "));
    // Nondimensional groups in JETSPIN's scaling (model.md §4.2), computed in SI.
    let t0 = d.tau;
    let l0 = d.length_unit;
    let g = m.elastic_modulus;
    let ke = crate::jet::params::COULOMB_K;
    println!("nondimensional groups (JETSPIN scaling: t0 = mu/G, L0, m*, q*):");
    println!("  Q    = k q*^2 mu^2 / (L0^3 m* G^2) = {:.6}", ke * d.charge * d.charge * m.viscosity.powi(2) / (l0.powi(3) * d.mass * g * g));
    if let Some(e) = &f.field {
        println!("  Phi  = q* V0 mu^2 / (h L0 m* G^2) = {:.6}", d.charge * e.potential_v * m.viscosity.powi(2) / (sc.spec.setup.collector_distance_m * l0 * d.mass * g * g));
    }
    println!("  Fve  = L0 mu^2 / (m* G) = {:.6}", l0 * m.viscosity.powi(2) / (d.mass * g));
    println!("  A    = alpha mu^2 / (m* G^2) = {:.6}", m.surface_tension * m.viscosity.powi(2) / (d.mass * g * g));
    if let Some(gr) = &f.gravity {
        println!("  Fg   = g t0^2 / L0 = {:.6e}", gr.g_m_s2 * t0 * t0 / l0);
    }
    if let Some(p) = &sc.spec.perturbation {
        println!("  Ks   = omega t0 = {:.6}", p.frequency_rad_s * t0);
    }
    println!("  H    = h / L0 = {:.6}; Lstep = l_step / L0 = {:.6}", sc.spec.setup.collector_distance_m / l0, m.segment_length / l0);
    if let Some(a) = &sc.air {
        println!("  Gamma = c_D t0 L0^0.905 (L0/t0)^0.19 / m* = {:.6e}", d.drag_coefficient * t0 * l0.powf(0.905) * (l0 / t0).powf(0.19) / d.mass);
        println!("  Lambda = rho_a L0^3 / m* = {:.6e}", a.density * l0.powi(3) / d.mass);
    }
    Ok(())
}

pub(super) fn print_fits(problem: &str, fits: &[study::OrderFit]) {
    println!("{problem}:");
    println!("  {:<12} {:<16} {:>7} {:>17} {:>9}", "scheme", "target", "order", "95% CI", "expected");
    for f in fits {
        println!(
            "  {:<12} {:<16} {:>7.3} [{:>6.3}, {:>6.3}] {:>9}",
            f.scheme,
            f.target,
            f.order,
            f.ci_low,
            f.ci_high,
            f.expected.map(|e| format!("{e}")).unwrap_or_else(|| "-".into())
        );
        for d in &f.dropped {
            println!("    not fitted: {d}");
        }
    }
}



/// The stationary rows (Table 3 layout), with a warning when the window saw nothing.
pub(super) fn print_stationary(late: &crate::jet::observables::Observations) {
    if late.samples == 0 {
        eprintln!("warning: the stationary window never opened (the run ended before t_first + outputs.after_first_hit_s); no late observables were sampled");
        return;
    }
    let rows = late.stationary_rows();
    if !rows.is_empty() {
        println!("  stationary (mean ± pooled SD; {} samples):", late.samples);
        for (name, unit, mean, sd, _, _, _) in rows {
            let (k, u) = if unit == "m" { (100.0, "cm") } else { (1.0, unit) };
            println!("    {name} = {:.4} ± {:.4} {u}", k * mean, k * sd);
        }
    }
}
