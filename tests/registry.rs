//! The one scheme registry (src/scheme/mod.rs, the jet's rows in src/jet/schemes.rs): every
//! name carries its facts in its own metadata, a model's own scheme builds for that model only,
//! and every refusal is `Incompatible` with a sentence — never another algorithm.

use jetsde::catalogue::ou::Ou;
use jetsde::error::Error;
use jetsde::jet::model::JetModel;
use jetsde::jet::scene::Scene;
use jetsde::scheme::{self, SchemeName, StepClass};
use jetsde::sde::NoiseKind;

fn case2() -> Scene {
    Scene::load(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/scenes/paper-case-2.toml")).unwrap()
}

/// Every generic scheme declares its step class and the closed forms the stability study sets
/// its measurements against; the schemes for multiplicative noise declare `E R²`, the others
/// do not (they have `R(x)²` on the μ = 0 axis only). The jet's own rows have a class and no
/// scalar forms (they run on the jet's layout only).
#[test]
fn every_name_carries_its_stability_facts() {
    for s in SchemeName::EVERY {
        let st = s.meta().stability;
        assert!(st.factor.is_some() && st.ou_ratio.is_some(), "{s}: closed forms missing");
        let diagonal = s.meta().noise.contains(&NoiseKind::Diagonal);
        assert_eq!(st.ms_second_moment.is_some(), diagonal, "{s}: E R² declared iff it takes multiplicative noise");
        // R(0) = 1 for every consistent one-step method; the class agrees with the polynomial.
        let r = st.factor.unwrap()(s.theta().unwrap_or(f64::NAN), 0.0);
        assert_eq!(r, 1.0, "{s}: R(0) = {r}");
        if let StepClass::RungeKutta(p) = s.step_class() {
            let x = -0.3;
            let want = scheme::rk_polynomial(p, x);
            assert_eq!(st.factor.unwrap()(f64::NAN, x), want, "{s}: R(x) is not the RK{p} polynomial");
        }
    }
    for r in jetsde::jet::schemes::ROWS {
        let st = r.meta.stability;
        assert!(st.factor.is_none() && st.ou_ratio.is_none() && st.ms_second_moment.is_none(), "{}", r.meta.name);
    }
    assert_eq!(jetsde::jet::schemes::LEGACY.step_class(), StepClass::Legacy);
    assert_eq!(jetsde::jet::schemes::parse("imex:0.5").unwrap().step_class(), StepClass::Imex(0.5));
    assert_eq!(SchemeName::Ssbe.step_class(), StepClass::DriftImplicit(1.0));
}

/// The jet's own schemes are names of the one registry: parsed beside the generic ones, and
/// refused with `Incompatible` naming the jet model on any other model; the generic parser
/// does not know them.
#[test]
fn a_models_own_scheme_builds_for_that_model_only() {
    let ou = Ou::standard();
    for name in ["legacy-jetspin", "imex", "imex-faer:0.5"] {
        let s = jetsde::jet::schemes::parse(name).unwrap();
        match scheme::build(&ou, s, "ou") {
            Err(Error::Incompatible { scheme, problem, reason }) => {
                assert_eq!(scheme, name);
                assert_eq!(problem, "ou");
                assert!(reason.contains("the jet model"), "{reason}");
            }
            Err(e) => panic!("{name}: {e}"),
            Ok(_) => panic!("{name} built for OU"),
        }
        assert!(matches!(SchemeName::parse(name), Err(Error::Unknown { .. })), "{name} is not generic");
    }
    let (m, _) = JetModel::with_beads(&case2(), 1, 0, 3).unwrap();
    for name in ["legacy-jetspin", "imex", "imex-faer:0.5", "sra3", "baoab-j"] {
        let s = jetsde::jet::schemes::parse(name).unwrap();
        let built = scheme::build(&m, s, "case 2").unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(built.meta().name, s.as_str());
    }
}

/// The jet refuses the drift-implicit schemes (its own `Sde::refuses`), with the reason and
/// what to use; they are refused when built, not silently replaced.
#[test]
fn the_jet_refuses_drift_implicit_schemes_with_a_reason() {
    let (m, _) = JetModel::with_beads(&case2(), 1, 0, 3).unwrap();
    for name in ["theta-em", "theta-em:1", "theta-milstein", "ssbe", "trapezoidal15"] {
        let s = jetsde::jet::schemes::parse(name).unwrap();
        match scheme::build(&m, s, "case 2") {
            Err(Error::Incompatible { reason, .. }) => {
                assert!(reason.contains("drift-implicit") && reason.contains("imex"), "{name}: {reason}")
            }
            Err(e) => panic!("{name}: {e}"),
            Ok(_) => panic!("{name} built for the jet"),
        }
    }
}

/// Noise-structure refusals list the schemes that do apply, from their metadata (so a new
/// scheme appears there without an edit).
#[test]
fn noise_refusals_list_the_schemes_that_apply() {
    let gbm = jetsde::catalogue::gbm::Gbm::strong_set();
    let e = scheme::build(&gbm, SchemeName::Sra3, "gbm").err().unwrap().to_string();
    for s in SchemeName::EVERY.iter().filter(|s| s.meta().noise.contains(&NoiseKind::Diagonal)) {
        assert!(e.contains(s.as_str()), "{s} missing from `{e}`");
    }
    assert!(e.contains("additive") && e.contains("diagonal"), "{e}");
}

/// Diagonal noise with m ≠ d (SciML's "scalar noise" written as diagonal: m = 1 on a 2-D
/// state) is refused by every scheme at build time, naming the dimensions and what to do,
/// instead of Platen 1.5 indexing past the noise (a panic) and EM leaving component 1 without
/// noise (a silent wrong answer).
#[test]
fn diagonal_noise_of_the_wrong_width_is_refused_not_run() {
    use jetsde::sde::{LinearDiagonalNoise, Sde};
    struct Scalar2 {
        noise: LinearDiagonalNoise,
    }
    impl Sde for Scalar2 {
        type Diffusion = LinearDiagonalNoise;
        fn dim(&self) -> usize {
            2
        }
        fn drift(&self, _t: f64, x: &[f64], out: &mut [f64]) {
            out[0] = -x[0];
            out[1] = -x[1];
        }
        fn diffusion(&self) -> &LinearDiagonalNoise {
            &self.noise
        }
    }
    let model = Scalar2 { noise: LinearDiagonalNoise { mu: vec![0.5] } };
    let mut n = 0;
    for name in SchemeName::EVERY {
        let e = match scheme::build(&model, name, "scalar2") {
            Ok(_) => panic!("{name} built on diagonal noise with m = 1, d = 2"),
            Err(e) => e.to_string(),
        };
        assert!(e.contains("m = 1") && e.contains("d = 2") && e.contains("general"), "{name}: {e}");
        n += 1;
    }
    assert!(n >= 10, "{n} schemes tried");
}
