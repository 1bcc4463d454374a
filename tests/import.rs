//! `jetsde import-jetspin`: JETSPIN's six example inputs convert into scenes that load; the
//! converted input-3 and input-4 describe the same physics as the hand-written scenes; bad
//! inputs fail with the file, the line and the keyword named, and never panic.

use std::path::{Path, PathBuf};
use std::process::Command;

use jetsde::error::Error;
use jetsde::jet::import::{ImportOptions, Imported, import_file, import_str};
use jetsde::jet::params::{Conventions, Derived, LaunchVelocity};
use jetsde::jet::run::RunConfig;
use jetsde::jet::scene::{Scene, StressModel, Until};

fn input(n: u32) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("tests/data/jetspin/input-{n}/input.dat"))
}

fn input_text(n: u32) -> String {
    std::fs::read_to_string(input(n)).unwrap()
}

fn scene(name: &str) -> Scene {
    Scene::load(Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/scenes").join(name)).unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("jetsde-import-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn opts() -> ImportOptions {
    ImportOptions::default()
}

fn dropping() -> ImportOptions {
    ImportOptions { drop_unsupported: true, ..ImportOptions::default() }
}

/// Convert, write to a file and load it back the way users do.
fn convert_and_load(n: u32, o: &ImportOptions) -> (Imported, Scene) {
    let imp = import_file(input(n), o).unwrap_or_else(|e| panic!("input-{n}: {e}"));
    let path = tmp(&format!("input-{n}.toml"));
    std::fs::write(&path, &imp.text).unwrap();
    let s = Scene::load(&path).unwrap_or_else(|e| panic!("input-{n}: {e}\n{}", imp.text));
    (imp, s)
}

/// input-3 with `extra` inserted just before `Finish`; returns the text and the line number
/// of the inserted directive.
fn input3_with(extra: &str) -> (String, usize) {
    let text = input_text(3);
    let mut lines: Vec<&str> = text.lines().collect();
    let at = lines.iter().position(|l| l.trim().eq_ignore_ascii_case("finish")).unwrap();
    lines.insert(at, extra);
    (lines.join("\n"), at + 1)
}

fn import_err(text: &str) -> String {
    match import_str(text, "bad.dat", &opts()) {
        Ok(_) => panic!("imported without error:\n{text}"),
        Err(e) => {
            assert!(matches!(e, Error::Import { .. }), "not an Import error: {e:?}");
            e.to_string()
        }
    }
}

fn rel(a: f64, b: f64) -> f64 {
    if a == b { 0.0 } else { ((a - b) / b).abs() }
}

#[test]
fn all_six_inputs_convert_and_load() {
    for n in 1..=6 {
        // Inputs 5 and 6 use multiple time stepping (and 5 dynamic refinement): opt-in only.
        let o = if n >= 5 { dropping() } else { opts() };
        let (imp, s) = convert_and_load(n, &o);
        assert_eq!(s.spec.name, format!("input-{n}"));
        assert_eq!(s.spec.conventions, "jetspin-1.20");
        assert!(imp.text.starts_with("# Imported from the JETSPIN input"), "{}", imp.text);
        // The run defaults are usable: the scheme name parses and dt/until come through.
        let cfg = RunConfig::from_scene(&s, None, None, None, None).unwrap_or_else(|e| panic!("input-{n}: {e}"));
        assert!(cfg.dt > 0.0);
        if n >= 5 {
            assert!(imp.text.contains("DROPPED (--drop-unsupported)"), "{}", imp.text);
        }
    }
}

#[test]
fn input4_describes_paper_case_2() {
    let (_, a) = convert_and_load(4, &opts());
    let b = scene("paper-case-2.toml");
    // input-4's airvelocity is -1000 cm/s: case II's -10 m/s.
    assert_eq!(a.air.unwrap().velocity, -10.0);
    same_physics(&a, &b);
    let (ra, rb) = (a.spec.run.as_ref().unwrap(), b.spec.run.as_ref().unwrap());
    assert_eq!((ra.dt_s, ra.seed, &ra.scheme), (rb.dt_s, rb.seed, &rb.scheme));
    // The one difference: the input runs to its final time, the paper's scene to first hit.
    assert_eq!(ra.until, Until::Time(0.5));
    assert_eq!(rb.until, Until::Keyword("first-hit".into()));
    // `print xyz 1.d-2` becomes the snapshot series.
    assert_eq!(a.spec.outputs.as_ref().and_then(|o| o.snapshots.as_ref()).map(|s| s.every_s), Some(0.01));
}

#[test]
fn input3_describes_no_air_jet() {
    let (_, a) = convert_and_load(3, &opts());
    let b = scene("no-air-jet.toml");
    same_physics(&a, &b);
    let (ra, rb) = (a.spec.run.as_ref().unwrap(), b.spec.run.as_ref().unwrap());
    assert_eq!((ra.dt_s, ra.seed, &ra.scheme, &ra.until), (rb.dt_s, rb.seed, &rb.scheme, &rb.until));
    assert!(a.air.is_none() && a.spec.forces.noise.is_none() && a.spec.forces.drag.is_none() && a.spec.forces.lift.is_none());
}

/// Every parameter and every derived quantity to 1e-12 relative; the same terms and events.
fn same_physics(a: &Scene, b: &Scene) {
    assert_eq!(a.conventions, b.conventions);
    let (da, db) = (Derived::new(&a.material, a.air.as_ref()), Derived::new(&b.material, b.air.as_ref()));
    for (what, x, y) in [
        ("V*", da.volume, db.volume),
        ("m*", da.mass, db.mass),
        ("q*", da.charge, db.charge),
        ("tau", da.tau, db.tau),
        ("L0", da.length_unit, db.length_unit),
        ("c_D", da.drag_coefficient, db.drag_coefficient),
        ("gamma", da.gamma, db.gamma),
        ("l_step", a.material.segment_length, b.material.segment_length),
        ("a0", a.material.nozzle_radius, b.material.nozzle_radius),
        ("rho_q", a.material.charge_density, b.material.charge_density),
        ("alpha", a.material.surface_tension, b.material.surface_tension),
        ("v_s", a.material.nozzle_velocity, b.material.nozzle_velocity),
        ("sigma0", a.material.nozzle_stress, b.material.nozzle_stress),
        ("h", a.spec.setup.collector_distance_m, b.spec.setup.collector_distance_m),
    ] {
        assert!(rel(x, y) <= 1e-12, "{what}: {x} vs {y}");
    }
    match (&a.air, &b.air) {
        (Some(x), Some(y)) => {
            assert!(rel(x.density, y.density) <= 1e-12 && rel(x.kinematic_viscosity, y.kinematic_viscosity) <= 1e-12);
            assert!(rel(x.velocity, y.velocity) <= 1e-12);
        }
        (None, None) => {}
        _ => panic!("air differs"),
    }
    let (fa, fb) = (&a.spec.forces, &b.spec.forces);
    assert!(rel(fa.gravity.as_ref().unwrap().g_m_s2, fb.gravity.as_ref().unwrap().g_m_s2) <= 1e-12);
    assert!(rel(fa.field.as_ref().unwrap().potential_v, fb.field.as_ref().unwrap().potential_v) <= 1e-12);
    assert_eq!(fa.coulomb.is_some(), fb.coulomb.is_some());
    assert_eq!(fa.viscoelastic.as_ref().map(|v| v.model), fb.viscoelastic.as_ref().map(|v| v.model));
    assert_eq!(fa.surface_tension.is_some(), fb.surface_tension.is_some());
    assert_eq!(fa.drag.is_some(), fb.drag.is_some());
    assert_eq!(fa.lift.is_some(), fb.lift.is_some());
    let noise = |s: &Scene| s.spec.forces.noise.as_ref().map(|n| (n.intensity_m2_s3, n.jetspin_amplitude));
    assert_eq!(noise(a), noise(b));
    let pert = |s: &Scene| s.spec.perturbation.as_ref().map(|p| (p.frequency_rad_s, p.amplitude_m, p.phase_rad));
    let (pa, pb) = (pert(a).unwrap(), pert(b).unwrap());
    assert!(rel(pa.0, pb.0) <= 1e-12 && rel(pa.1, pb.1) <= 1e-12 && pa.2 == pb.2);
    assert_eq!((a.spec.events.insertion, a.spec.events.collector), (b.spec.events.insertion, b.spec.events.collector));
}

#[test]
fn one_d_inputs_become_straight_3d_scenes() {
    for n in [1, 2] {
        let (imp, s) = convert_and_load(n, &opts());
        assert!(s.spec.perturbation.is_none() && s.spec.forces.surface_tension.is_none() && s.air.is_none());
        assert_eq!(s.material.surface_tension, 0.0);
        assert!(imp.text.contains("system 1 (JETSPIN's 1-D model)"), "{}", imp.text);
    }
    let (_, s1) = convert_and_load(1, &opts());
    assert!(!s1.spec.events.insertion && !s1.spec.events.collector, "input-1 has inserting no, removing no");
    // `elastic modulus 10000.d`: a Fortran real with a bare exponent letter.
    assert_eq!(s1.material.elastic_modulus, 1000.0);
    // input-2: `integrator 3` (RK4) has no equivalent: substituted, and said so.
    let (imp2, s2) = convert_and_load(2, &opts());
    assert_eq!(s2.spec.run.as_ref().unwrap().scheme.as_deref(), Some("sra3"));
    assert!(imp2.notes.iter().any(|n| n.contains("integrator 3")), "{:?}", imp2.notes);
    assert!(imp2.text.contains("SUBSTITUTE"));
}

#[test]
fn cgs_to_si_is_exact() {
    let (_, s) = convert_and_load(4, &opts());
    let m = &s.material;
    // Powers of ten are decimal shifts of the number as written.
    assert_eq!(m.density, 839.253525);
    assert_eq!(m.surface_tension, 0.021133);
    assert_eq!(m.nozzle_velocity, 2.82942121e-3);
    assert_eq!(s.air.unwrap().kinematic_viscosity, 1.511e-5);
    assert_eq!(m.charge_density, 44000.0e6 / 2.99792458e9);
    assert_eq!(s.spec.forces.field.as_ref().unwrap().potential_v, 30.02076857 * 299.792458);
}

#[test]
fn multiple_step_and_refinement_are_refused_unless_dropped() {
    let e = import_file(input(5), &opts()).unwrap_err().to_string();
    for want in ["input-5/input.dat", "line 18", "dynamic refinement yes", "multiple step yes", "--drop-unsupported"] {
        assert!(e.contains(want), "missing {want:?} in: {e}");
    }
    let e = import_file(input(6), &opts()).unwrap_err().to_string();
    assert!(e.contains("line 23") && e.contains("multiple step yes"), "{e}");
    let imp = import_file(input(6), &dropping()).unwrap();
    assert!(imp.notes.iter().any(|n| n.contains("multiple step yes")), "{:?}", imp.notes);
    assert_eq!(imp.scene.spec.forces.viscoelastic.as_ref().unwrap().model, StressModel::KelvinVoigt);
}

#[test]
fn multiple_step_with_platen_becomes_the_scene_table() {
    // input-4 (integrator 4, Platen) with JETSPIN's multiple-time-stepping lines of input-6:
    // converted to `[forces.coulomb] multiple_step`, lengths cm → m, which legacy-jetspin runs.
    // (The shipped inputs have CRLF line ends; the added lines have LF, which JETSPIN reads too.)
    let text = input_text(4).replacen(" timestep 1.d-8", " timestep 1.d-8\n multiple step yes\n multiple step every 100\n maximum displ 1.d-1\n primary cutoff 1.d0\n", 1);
    assert_ne!(text, input_text(4), "input-4 no longer has its timestep line as expected");
    let imp = import_str(&text, "mts.dat", &opts()).unwrap();
    let ms = imp.scene.spec.forces.coulomb.as_ref().unwrap().multiple_step.expect("multiple_step table");
    assert_eq!((ms.every, ms.primary_cutoff_m, ms.max_displacement_m), (100, 0.01, Some(0.001)));
    assert!(imp.text.contains("-> [forces.coulomb] multiple_step") && !imp.text.contains("multiple step every 100 (inert"), "{}", imp.text);
    // JETSPIN's own limit on the list interval, and a missing cutoff, name their line.
    let bad = text.replace("multiple step every 100", "multiple step every 2");
    let e = import_str(&bad, "mts.dat", &opts()).unwrap_err().to_string();
    assert!(e.contains("mts.dat") && e.contains("multiple step every") && e.contains("more than 2"), "{e}");
    let bad = text.replace(" primary cutoff 1.d0\n", "\n");
    let e = import_str(&bad, "mts.dat", &opts()).unwrap_err().to_string();
    assert!(e.contains("primary cutoff"), "{e}");
}

#[test]
fn unknown_keyword_names_file_line_and_keyword() {
    let (text, line) = input3_with("airdrg yes");
    let e = import_err(&text);
    assert!(e.contains("bad.dat") && e.contains(&format!("line {line}")) && e.contains("unknown keyword `airdrg`"), "{e}");
    // An unknown sub-keyword of a known keyword is unknown too.
    let (text, line) = input3_with("density foo 3.0");
    let e = import_err(&text);
    assert!(e.contains(&format!("line {line}")) && e.contains("`density foo`"), "{e}");
    let (text, _) = input3_with("print velocities 1.d-3");
    assert!(import_err(&text).contains("unknown keyword `print velocities`"));
}

#[test]
fn developer_and_unmodelled_keywords_are_refused_by_name() {
    for (directive, name) in [
        ("mirror yes", "mirror"),
        ("lorentz yes", "lorentz"),
        ("magnetic field 0.0 0.0 1.0", "magnetic field"),
        ("wall yes 1.d0", "wall"),
        ("breakup yes", "breakup"),
        ("ultimate strength 1.d3", "ultimate strength"),
        ("variable mass yes", "variable mass"),
        ("hbfluid yes", "hbfluid yes"),
        ("restart yes", "restart yes"),
        ("evaporation yes", "evaporation"),
        ("external potential type 1", "external potential type 1"),
        ("yield stress 5.d0", "yield stress"),
        ("points 3", "points 3"),
    ] {
        let (text, line) = input3_with(directive);
        let e = import_err(&text);
        assert!(e.contains(&format!("line {line}")) && e.contains(name) && e.contains("not supported"), "{directive}: {e}");
    }
}

#[test]
fn malformed_values_name_line_keyword_and_value() {
    let text = input_text(3).replace("timestep 1.d-8", "timestep 1.x-8");
    let line = text.lines().position(|l| l.contains("1.x-8")).unwrap() + 1;
    let e = import_err(&text);
    for want in [format!("line {line}"), "`timestep`".into(), "`1.x-8`".into(), "not a number".into()] {
        assert!(e.contains(&want), "missing {want:?} in: {e}");
    }
    let (text, line) = input3_with("gravity maybe");
    let e = import_err(&text);
    assert!(e.contains(&format!("line {line}")) && e.contains("`gravity`") && e.contains("`maybe`"), "{e}");
    let (text, line) = input3_with("seed 3.5");
    let e = import_err(&text);
    assert!(e.contains(&format!("line {line}")) && e.contains("`seed`") && e.contains("not an integer"), "{e}");
    let (text, line) = input3_with("viscosity");
    let e = import_err(&text);
    assert!(e.contains(&format!("line {line}")) && e.contains("missing value"), "{e}");
    let (text, _) = input3_with("viscosity 20.d0 poise");
    assert!(import_err(&text).contains("unexpected `poise`"));
}

#[test]
fn whole_file_errors() {
    let text = input_text(3);
    let no_finish: String = text.lines().filter(|l| !l.trim().eq_ignore_ascii_case("finish")).collect::<Vec<_>>().join("\n");
    assert!(import_err(&no_finish).contains("no `finish`"));
    let no_dt: String = text.lines().filter(|l| !l.contains("timestep")).collect::<Vec<_>>().join("\n");
    assert!(import_err(&no_dt).contains("missing `timestep`"));
    let (air, _) = input3_with("airdrag yes");
    assert!(import_err(&air).contains("needs `system 4`"));
    let e = import_str(&text, "x.dat", &ImportOptions { conventions: "jetspin-9".into(), ..opts() }).unwrap_err();
    assert!(e.to_string().contains("jetspin-9") && e.to_string().contains("jetspin-1.21"), "{e}");
}

#[test]
fn conventions_dragvel_and_units_real() {
    let text = input_text(4);
    for name in Conventions::NAMES {
        let imp = import_str(&text, "input-4", &ImportOptions { conventions: name.into(), ..opts() }).unwrap();
        assert_eq!(imp.scene.conventions, Conventions::named(name).unwrap());
    }
    let (t, _) = input3_with("dragvel no");
    assert_eq!(import_str(&t, "x", &opts()).unwrap().scene.conventions.launch, LaunchVelocity::Nozzle);
    let (t, _) = input3_with("DRAGVEL YES");
    assert_eq!(import_str(&t, "x", &opts()).unwrap().scene.conventions.launch, LaunchVelocity::HalfDrag);
    // `units real`: charge density in C/L, potential in V, wherever the line stands.
    let t = input_text(3)
        .replace("density charge 44000.0d0", "density charge 1.5d-2")
        .replace("external potential 30.02076857d0", "external potential 9000.d0")
        .replace(" system 3", " units real\n system 3");
    let s = import_str(&t, "x", &opts()).unwrap().scene;
    assert_eq!(s.material.charge_density, 15.0);
    assert_eq!(s.spec.forces.field.as_ref().unwrap().potential_v, 9000.0);
}

#[test]
fn comments_case_and_abbreviations_as_jetspin_reads_them() {
    let t = input_text(3)
        .replace("perturbation frequency", "PERTURB FREQ")
        .replace("gravity yes", "Gravity Yes   ! along x # really")
        .replace(" system 3", "# a comment\n\t system 3");
    let s = import_str(&t, "x", &opts()).unwrap().scene;
    assert_eq!(s.spec.perturbation.as_ref().unwrap().frequency_rad_s, 1e4);
    assert!(s.spec.forces.gravity.is_some());
    // Directives after `finish` are not read, as in JETSPIN.
    let t = format!("{}\nnonsense after finish\n", input_text(3));
    assert!(import_str(&t, "x", &opts()).is_ok());
}

/// Mangle every line of every input in several ways: each conversion returns Ok or Err.
#[test]
fn never_panics_on_mangled_inputs() {
    let junk = ["", "yes", "1.d", "-", "d", "!!", "\u{0}\u{7f}", "é ü 1e400", "system", "points 0", "resolution 0.d0", "nozzle cross -1", "1e-9999"];
    for n in 1..=6 {
        let text = input_text(n);
        let lines: Vec<&str> = text.lines().collect();
        for i in 0..lines.len() {
            for j in &junk {
                let mut l = lines.clone();
                let repl = format!("{} {j}", lines[i].trim());
                l[i] = &repl;
                let _ = import_str(&l.join("\n"), "m", &dropping());
                l[i] = j;
                let _ = import_str(&l.join("\n"), "m", &dropping());
            }
            let _ = import_str(&lines[..i].join("\n"), "m", &dropping());
        }
    }
}

#[test]
fn cli_writes_the_scene() {
    let out = tmp("cli-input-3.toml");
    let _ = std::fs::remove_file(&out);
    let r = Command::new(env!("CARGO_BIN_EXE_jetsde")).arg("import-jetspin").arg(input(3)).arg("-o").arg(&out).output().unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let s = Scene::load(&out).unwrap();
    assert_eq!(s.spec.name, "input-3");
    assert_eq!(std::fs::read_to_string(&out).unwrap(), import_file(input(3), &opts()).unwrap().text);

    let r = Command::new(env!("CARGO_BIN_EXE_jetsde"))
        .args(["import-jetspin", "--conventions", "jetspin-1.21", "--name", "case"])
        .arg(input(4))
        .arg("-o")
        .arg(&out)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let s = Scene::load(&out).unwrap();
    assert_eq!((s.spec.name.as_str(), s.conventions), ("case", Conventions::jetspin_1_21()));

    let r = Command::new(env!("CARGO_BIN_EXE_jetsde")).arg("import-jetspin").arg(input(5)).arg("-o").arg(&out).output().unwrap();
    assert!(!r.status.success());
    assert!(String::from_utf8_lossy(&r.stderr).contains("multiple step yes"));
    let r = Command::new(env!("CARGO_BIN_EXE_jetsde"))
        .args(["import-jetspin", "--drop-unsupported"])
        .arg(input(5))
        .arg("-o")
        .arg(&out)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(String::from_utf8_lossy(&r.stderr).contains("note: dropped line 18"));
}
