//! Scene files: the bundled scenes load, their derived quantities match JETSPIN's, and every
//! bad scene in `tests/bad_scenes/` fails with the message pinned in its first line.

use jetsde::jet::params::{Conventions, CoulombLaw, Derived, DragLaw, STATC};
use jetsde::jet::scene::Scene;

fn scenes_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/scenes")
}

#[test]
fn bundled_scenes_load() {
    let mut names = Vec::new();
    for e in std::fs::read_dir(scenes_dir()).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "toml") {
            let s = Scene::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            names.push(s.spec.name.clone());
        }
    }
    names.sort();
    for want in ["deterministic-jet", "drag-bead", "maxwell-stretch", "no-air-jet", "paper-case-1", "paper-case-2", "paper-case-3"] {
        assert!(names.iter().any(|n| n == want), "missing scene {want}: {names:?}");
    }
}

/// The derived quantities of the paper's scene against the values JETSPIN prints for
/// input-4 (model.md §4.1–§4.2), converted to SI; tolerances are the printed digits.
#[test]
fn paper_scene_derived_quantities_match_jetspin() {
    let s = Scene::load(scenes_dir().join("paper-case-2.toml")).unwrap();
    assert_eq!(s.conventions, Conventions::jetspin_1_20());
    let d = Derived::new(&s.material, s.air.as_ref());
    let rel = |a: f64, b: f64| ((a - b) / b).abs();
    assert!(rel(d.volume, 1.5708e-6 * 1e-6) < 1e-4, "V* {}", d.volume);
    assert!(rel(d.mass, 1.318296354e-9) < 1e-8, "m* {}", d.mass);
    assert!(rel(d.charge / STATC, 0.06911503838) < 1e-8, "q* {}", d.charge / STATC);
    assert!(rel(d.tau, 4.0e-4) < 1e-12);
    assert!(rel(d.length_unit, 0.03487728022e-2) < 1e-8, "L0 {}", d.length_unit);
    // c_D in CGS: dyn per cm^0.905 (cm/s)^1.19.
    let cd_cgs = d.drag_coefficient * 1e5 / 100f64.powf(2.095);
    assert!(rel(cd_cgs, 7.6846e-5) < 1e-4, "c_D {cd_cgs}");
    let gamma_cgs = d.gamma * 100f64.powf(-1.095);
    assert!(rel(gamma_cgs, 58.2918) < 1e-5, "gamma {gamma_cgs}");
    assert!(rel(d.jetspin_noise_intensity(1.0), 58.2918e-4) < 1e-5);
}

#[test]
fn convention_sets_differ_where_the_spec_says() {
    let (a, b, p) = (Conventions::jetspin_1_20(), Conventions::jetspin_1_21(), Conventions::physical());
    assert_eq!(a.coulomb, CoulombLaw::InverseSquare);
    assert_eq!(b.coulomb, CoulombLaw::Softened);
    assert_eq!(a.drag, DragLaw::EvenLegacy);
    assert_eq!(p.drag, DragLaw::Odd);
    assert_ne!(a.lift_length, b.lift_length);
    assert_ne!(a.launch, b.launch);
    for n in Conventions::NAMES {
        assert!(Conventions::named(n).is_some());
    }
}

#[test]
fn bad_scenes_fail_with_their_pinned_message() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad_scenes");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        let text = std::fs::read_to_string(&p).unwrap();
        let expect = text.lines().next().unwrap().strip_prefix("# expect: ").expect("first line pins the message");
        let err = Scene::load(&p).expect_err(&format!("{} must fail", p.display())).to_string();
        assert!(err.contains(expect), "{}:\n  got:  {err}\n  want: {expect}", p.display());
        assert!(err.contains(&p.display().to_string()), "the message names the file: {err}");
        n += 1;
    }
    // The corpus as committed (issue 17 asks for the cases to be counted): a guard against
    // files lost or a directory moved.
    assert!(n >= 85, "only {n} bad scenes");
}

/// Kelvin–Voigt is refused only together with noise (model.md §4.6; the reason is in
/// `Scene::check_combinations`), also on a scene edited in code after loading, which
/// `JetModel::from_scene` re-checks; drag and lift without noise are allowed.
#[test]
fn kelvin_voigt_is_refused_with_noise_only() {
    use jetsde::jet::scene::{StressModel, ViscoelasticTable};
    let mut s = Scene::load(scenes_dir().join("paper-case-2.toml")).unwrap();
    s.spec.forces.viscoelastic = Some(ViscoelasticTable { model: StressModel::KelvinVoigt });
    let e = s.check_combinations().unwrap_err().to_string();
    assert!(e.contains("forces.viscoelastic.model") && e.contains("[forces.noise]") && e.contains("paper-case-2.toml"), "{e}");
    let e = jetsde::jet::model::JetModel::from_scene(&s, 1, 0).unwrap_err().to_string();
    assert!(e.contains("kelvin-voigt"), "{e}");
    s.spec.forces.noise = None;
    assert!(s.spec.forces.drag.is_some() && s.spec.forces.lift.is_some());
    s.check_combinations().unwrap();
    let k = Scene::load(scenes_dir().join("kelvin-voigt-stretch.toml")).unwrap();
    assert_eq!(k.spec.forces.viscoelastic.map(|v| v.model), Some(StressModel::KelvinVoigt));
}

/// A `[forces.noise]` table with neither key, set in code after loading (Scene::parse refuses
/// it in a file), is an error naming the table, not a panic.
#[test]
fn a_noise_table_without_intensity_edited_in_code_is_refused() {
    let mut s = Scene::load(scenes_dir().join("paper-case-2.toml")).unwrap();
    let n = s.spec.forces.noise.as_mut().expect("case II has noise");
    n.intensity_m2_s3 = None;
    n.jetspin_amplitude = None;
    let e = jetsde::jet::model::JetModel::from_scene(&s, 1, 0).unwrap_err().to_string();
    assert!(e.contains("forces.noise") && e.contains("paper-case-2.toml"), "{e}");
}
