//! Conformance matrix: every scheme × every catalogue problem.
//!
//! Claims: a compatible pair runs and is deterministic (same seed and trajectory ⇒
//! bit-identical state; another trajectory ⇒ another state when there is noise); an
//! incompatible pair is an `Incompatible` error naming both, never a panic; compatibility
//! agrees with the scheme's declared noise kinds; and the declared drift evaluations per
//! step equal the evaluations actually made.

use std::sync::atomic::{AtomicUsize, Ordering};

use jetsde::Error;
use jetsde::catalogue::TestProblem;
use jetsde::scheme::{self, SchemeName};
use jetsde::sde::{Diffusion, NoiseGroups, Sde};

#[test]
fn matrix_runs_deterministically_or_refuses() {
    let mut ran = 0;
    for p in jetsde::study::all_problems() {
        let info = p.info();
        let kind = p.noise_kind();
        for s in SchemeName::ALL {
            let declared = s.meta().noise.contains(&kind);
            match p.check_scheme(s) {
                Ok(()) => {
                    assert!(declared, "{s} runs on {} but does not declare {:?}", info.name, kind);
                    let (a, st) = p.run_one(s, 64, 7, 3).unwrap();
                    let (b, _) = p.run_one(s, 64, 7, 3).unwrap();
                    assert_eq!(a, b, "{s} on {} is not deterministic", info.name);
                    assert_eq!(st.accepted, 64);
                    assert!(a.iter().all(|v| v.is_finite()));
                    let (c, _) = p.run_one(s, 64, 7, 4).unwrap();
                    if kind != jetsde::sde::NoiseKind::None {
                        assert_ne!(a, c, "{s} on {}: trajectories 3 and 4 must differ", info.name);
                    } else {
                        assert_eq!(a, c, "{s} on the ODE {} must not depend on the trajectory", info.name);
                    }
                    ran += 1;
                }
                Err(Error::Incompatible { scheme, problem, reason }) => {
                    assert_eq!(scheme, s.as_str());
                    assert_eq!(problem, info.name);
                    assert!(!reason.is_empty());
                    let msg = Error::Incompatible { scheme, problem, reason }.to_string();
                    assert!(msg.contains(s.as_str()) && msg.contains(info.name), "{msg}");
                    // Only general noise with m > 1 may refuse a declared kind (Milstein).
                    assert!(!declared || kind == jetsde::sde::NoiseKind::General, "{s} refuses {} despite declaring {:?}", info.name, kind);
                }
                Err(e) => panic!("unexpected error for {s} on {}: {e}", info.name),
            }
        }
    }
    assert!(ran >= 60, "expected most pairs to run, ran {ran}");
}

#[test]
fn unknown_names_list_the_valid_ones() {
    let e = SchemeName::parse("rk4").unwrap_err().to_string();
    for s in SchemeName::ALL {
        assert!(e.contains(s.as_str()), "{e}");
    }
    let e = jetsde::study::problem("nope").err().unwrap().to_string();
    assert!(e.contains("ou") && e.contains("gbm") && e.contains("kubo"), "{e}");
}

/// Counts drift evaluations of the wrapped model (owned: the registry builds for `'static`
/// models, which a model's own schemes need to be told apart by type).
struct Counting<P> {
    inner: P,
    evals: AtomicUsize,
    groups: bool,
}

impl<P: Sde> Sde for Counting<P> {
    type Diffusion = P::Diffusion;
    fn dim(&self) -> usize {
        self.inner.dim()
    }
    fn drift(&self, t: f64, x: &[f64], out: &mut [f64]) {
        self.evals.fetch_add(1, Ordering::Relaxed);
        self.inner.drift(t, x, out)
    }
    fn diffusion(&self) -> &P::Diffusion {
        self.inner.diffusion()
    }
    fn noise_groups(&self) -> Option<&NoiseGroups> {
        if self.groups { self.inner.noise_groups() } else { None }
    }
}

fn check_counts<P: TestProblem + Clone>(p: &P, groups: bool) {
    let c = Counting { inner: p.clone(), evals: AtomicUsize::new(0), groups };
    let m = p.diffusion().noise_dim();
    for s in SchemeName::ALL {
        let Ok(mut sch) = scheme::build(&c, s, "counting") else { continue };
        let mut x = p.x0();
        let dw = vec![0.01; m];
        let dz = vec![0.001; m];
        c.evals.store(0, Ordering::Relaxed);
        sch.step(&c, 0.0, 0.01, &mut x, &dw, &dz);
        assert_eq!(c.evals.load(Ordering::Relaxed), sch.drift_evals_per_step(), "{s} on {}", TestProblem::info(p).name);
    }
}

#[test]
fn declared_drift_evaluations_are_the_real_ones() {
    use jetsde::catalogue::{gbm::Gbm, kubo::Kubo, maxwell::Maxwell, ou::Ou, tilted::TiltedDrag};
    check_counts(&Ou::standard(), true);
    check_counts(&Gbm::strong_set(), true);
    check_counts(&Kubo::standard(), true);
    check_counts(&Maxwell::oscillatory(), true);
    let t3 = TiltedDrag::three_beads();
    check_counts(&t3, true);
    check_counts(&t3, false);
    // Grouped Platen: 2G + 3 with G = 2 axes for the 6 noise columns; naive: 2m + 1 = 13.
    let grouped = scheme::build(&t3, SchemeName::Platen15, "t3").unwrap();
    assert_eq!(grouped.drift_evals_per_step(), 7);
    let c = Counting { inner: t3.clone(), evals: AtomicUsize::new(0), groups: false };
    assert_eq!(scheme::build(&c, SchemeName::Platen15, "t3").unwrap().drift_evals_per_step(), 13);
}
