//! Property test of the two input parsers (issue 17): mutated scene files (from
//! experiments/scenes/) and mutated JETSPIN inputs (tests/data/jetspin/) never panic, and
//! whatever they accept is a scene that holds the validation's promises and builds a model
//! without panicking. A fixed seed and case count keep CI time bounded (a few seconds in
//! release) and failures reproducible.

use std::cell::Cell;
use std::path::{Path, PathBuf};

use jetsde::jet::import::{ImportOptions, import_str};
use jetsde::jet::model::JetModel;
use jetsde::jet::run::RunConfig;
use jetsde::jet::scene::{MAX_SEGMENTS, Scene, Until};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed, TestRunner};

/// Cases per parser; each applies one to four mutations.
const CASES: u32 = 4000;

fn files(dir: &Path, ext: &str, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            files(&p, ext, out);
        } else if p.extension().is_some_and(|x| x == ext) {
            out.push(p);
        }
    }
    out.sort();
}

fn sources(dir: &str, ext: &str) -> Vec<String> {
    let mut v = Vec::new();
    files(&Path::new(env!("CARGO_MANIFEST_DIR")).join(dir), ext, &mut v);
    assert!(!v.is_empty(), "no *.{ext} under {dir}");
    v.iter().map(|p| std::fs::read_to_string(p).unwrap()).collect()
}

/// One edit of the text; positions are fractions of its length so that any text takes any
/// mutation.
#[derive(Debug, Clone)]
enum Mutation {
    DeleteLine(f64),
    DuplicateLine(f64),
    /// Replace the character at a position with this one.
    Flip(f64, char),
    /// Replace the n-th number-like token (modulo their count) with this text.
    Number(usize, &'static str),
    Truncate(f64),
}

/// Values the validation must refuse or survive, in TOML and Fortran spellings.
const NUMBERS: &[&str] = &["nan", "inf", "-inf", "-1", "-1.0", "0", "0.0", "1e300", "-1e300", "1e-300", "1.d999", "-0.d0", "1.d-300", "18446744073709551616", "\"1\""];

fn mutation() -> impl Strategy<Value = Mutation> {
    let frac = 0.0..1.0f64;
    // Characters that change structure more often than random ones do.
    let chars = prop_oneof![Just('['), Just(']'), Just('='), Just('"'), Just('#'), Just('.'), Just('\n'), Just('-'), Just('e'), Just(' '), any::<char>()];
    prop_oneof![
        frac.clone().prop_map(Mutation::DeleteLine),
        frac.clone().prop_map(Mutation::DuplicateLine),
        (frac.clone(), chars).prop_map(|(f, c)| Mutation::Flip(f, c)),
        (any::<usize>(), proptest::sample::select(NUMBERS)).prop_map(|(n, s)| Mutation::Number(n, s)),
        frac.prop_map(Mutation::Truncate),
    ]
}

fn at(len: usize, f: f64) -> usize {
    ((len as f64 * f) as usize).min(len.saturating_sub(1))
}

/// Byte ranges of tokens that look like numbers (a digit, maybe signed, with `.eEdD+-`).
fn number_tokens(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut v = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts = b[i].is_ascii_digit() || (matches!(b[i], b'-' | b'+') && b.get(i + 1).is_some_and(u8::is_ascii_digit));
        let word_start = i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_');
        if starts && word_start {
            let s = i;
            i += 1;
            while i < b.len() && (b[i].is_ascii_digit() || matches!(b[i], b'.' | b'e' | b'E' | b'd' | b'D' | b'+' | b'-' | b'_')) {
                i += 1;
            }
            v.push((s, i));
        } else {
            i += 1;
        }
    }
    v
}

fn apply(text: &str, m: &Mutation) -> String {
    let lines: Vec<&str> = text.split_inclusive('\n').collect();
    match *m {
        Mutation::DeleteLine(f) => {
            let i = at(lines.len(), f);
            lines.iter().enumerate().filter(|(k, _)| *k != i).map(|(_, l)| *l).collect()
        }
        Mutation::DuplicateLine(f) => {
            let i = at(lines.len(), f);
            let mut v = lines.clone();
            if !v.is_empty() {
                v.insert(i, lines[i]);
            }
            v.concat()
        }
        Mutation::Flip(f, c) => {
            let chars: Vec<char> = text.chars().collect();
            if chars.is_empty() {
                return c.to_string();
            }
            let i = at(chars.len(), f);
            chars.iter().enumerate().map(|(k, &x)| if k == i { c } else { x }).collect()
        }
        Mutation::Number(n, s) => {
            let t = number_tokens(text);
            if t.is_empty() {
                return text.to_string();
            }
            let (a, b) = t[n % t.len()];
            format!("{}{s}{}", &text[..a], &text[b..])
        }
        Mutation::Truncate(f) => text.chars().take(at(text.chars().count() + 1, f)).collect(),
    }
}

fn runner() -> TestRunner {
    TestRunner::new(Config { cases: CASES, rng_seed: RngSeed::Fixed(17), failure_persistence: None, max_shrink_iters: 200, ..Config::default() })
}

/// What `Scene::parse` promises about a scene it accepts (restated here, so that a weakened
/// validation fails this test), and a model built from it.
fn check_accepted(s: &Scene, text: &str) {
    let m = &s.material;
    for (k, v) in [("nozzle radius", m.nozzle_radius), ("segment length", m.segment_length), ("density", m.density), ("viscosity", m.viscosity), ("elastic modulus", m.elastic_modulus)] {
        assert!(v > 0.0 && v.is_finite(), "accepted a {k} of {v}:\n{text}");
    }
    for v in [m.charge_density, m.surface_tension] {
        assert!(v >= 0.0 && v.is_finite(), "accepted {v}:\n{text}");
    }
    assert!(m.nozzle_velocity.is_finite() && m.nozzle_stress.is_finite(), "{text}");
    assert!(m.segment_length >= m.nozzle_radius, "{text}");
    let h = s.spec.setup.collector_distance_m;
    assert!(h.is_finite() && h > 2.0 * m.segment_length && h / m.segment_length <= MAX_SEGMENTS, "{text}");
    if let Some(r) = &s.spec.run {
        assert!(r.dt_s > 0.0 && r.dt_s.is_finite(), "{text}");
        if let Until::Time(t) = r.until {
            assert!(t > 0.0 && t.is_finite(), "{text}");
        }
    }
    s.check_combinations().unwrap_or_else(|e| panic!("accepted, yet the combinations are refused: {e}\n{text}"));
    // Either result is fine; neither may panic.
    let _ = JetModel::from_scene(s, 1, 0);
    let _ = RunConfig::from_scene(s, None, None, None, None);
}

#[test]
fn mutated_scenes_parse_or_fail_cleanly() {
    let texts = sources("experiments/scenes", "toml");
    let (accepted, refused) = (Cell::new(0), Cell::new(0));
    let strategy = (0..texts.len(), proptest::collection::vec(mutation(), 1..=4));
    runner()
        .run(&strategy, |(k, ms)| {
            let text = ms.iter().fold(texts[k].clone(), |t, m| apply(&t, m));
            match Scene::parse(&text, "fuzz.toml") {
                Ok(s) => {
                    check_accepted(&s, &text);
                    accepted.set(accepted.get() + 1);
                }
                Err(e) => {
                    // Every refusal names the file.
                    prop_assert!(e.to_string().contains("fuzz.toml"), "{e}");
                    refused.set(refused.get() + 1);
                }
            }
            Ok(())
        })
        .unwrap();
    let (accepted, refused) = (accepted.get(), refused.get());
    eprintln!("scenes: {accepted} accepted, {refused} refused");
    // Both outcomes must occur, or the mutations test only one side.
    assert!(accepted > 0 && refused > 0, "{accepted} accepted, {refused} refused");
}

#[test]
fn mutated_jetspin_inputs_import_or_fail_cleanly() {
    let texts = sources("tests/data/jetspin", "dat");
    let (accepted, refused) = (Cell::new(0), Cell::new(0));
    let strategy = (0..texts.len(), proptest::collection::vec(mutation(), 1..=4), any::<bool>());
    runner()
        .run(&strategy, |(k, ms, drop)| {
            let text = ms.iter().fold(texts[k].clone(), |t, m| apply(&t, m));
            let opts = ImportOptions { drop_unsupported: drop, ..ImportOptions::default() };
            match import_str(&text, "fuzz.dat", &opts) {
                Ok(imp) => {
                    // The scene text written must load to the same validated scene.
                    let again = Scene::parse(&imp.text, "fuzz.toml").unwrap_or_else(|e| panic!("{e}\n{}", imp.text));
                    check_accepted(&again, &imp.text);
                    accepted.set(accepted.get() + 1);
                }
                Err(e) => {
                    prop_assert!(e.to_string().contains("fuzz.dat"), "{e}");
                    refused.set(refused.get() + 1);
                }
            }
            Ok(())
        })
        .unwrap();
    let (accepted, refused) = (accepted.get(), refused.get());
    eprintln!("JETSPIN inputs: {accepted} accepted, {refused} refused");
    assert!(accepted > 0 && refused > 0, "{accepted} accepted, {refused} refused");
}
