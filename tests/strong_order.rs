//! Strong-order table: every scheme × every compatible catalogue problem.
//!
//! Claim: on the problem's default ladder (chosen in the asymptotic regime, see each
//! problem's docs), the 95 % confidence interval of the fitted slope contains the scheme's
//! expected order for that problem's structure (EM 1 and 1.5-schemes 2 on linear additive
//! noise, 1.5 on nonlinear additive noise, EM 0.5 / Milstein 1 / Platen 1.5 on diagonal
//! noise, the deterministic order on ODEs) and is no wider than ±0.15.
//!
//! Why 1000 paths: the per-level relative standard error of the mean strong error is then
//! ≈ 1–3 %, which makes the slope's half-width ≈ 0.02–0.07 over five octaves, inside the
//! ±0.15 bound with a wide margin (measured; the fitted half-widths are printed).
//!
//! Multiple comparisons: the table has ~53 rows. Even if every scheme converged at exactly its
//! order, ~5 % of 95 % intervals — between two and three rows — would miss it by chance, so
//! requiring all 53 nominal intervals to hit would make the test fail for most seeds. The
//! test therefore checks each row's interval at the Bonferroni level `1 − 0.05/K` (K rows;
//! `z ≈ 3.3` for K = 53), which keeps the family-wise false-alarm rate at 5 %, and separately
//! requires every reported 95 % interval to be no wider than ±0.15. The nominal 95 %
//! intervals are printed (and written by `jetsde convergence`); a row whose nominal interval
//! misses is marked `(outside 95 %)` in the output.
//!
//! ODE problems (no noise) have no Monte-Carlo error: their interval is the misfit of a
//! deterministic, slowly converging sequence and shrinks to zero, so there the claim is
//! `|p̂ − p| ≤ 0.1` instead (the measured local slopes approach p monotonically).

use jetsde::study::Problem;
use jetsde::scheme::SchemeName;
use jetsde::sde::NoiseKind;
use jetsde::study::{Progress, StrongConfig};
use statrs::distribution::{ContinuousCDF, Normal};

fn compatible(p: &dyn Problem) -> Vec<SchemeName> {
    SchemeName::ALL.iter().copied().filter(|s| p.check_scheme(*s).is_ok()).collect()
}

#[test]
fn strong_order_table() {
    let problems: Vec<_> = jetsde::study::all_problems().into_iter().filter(|p| p.info().strong_table).collect();
    let k: usize = problems.iter().map(|p| compatible(&**p).len()).sum();
    let z = Normal::standard().inverse_cdf(1.0 - 0.05 / (2.0 * k as f64));
    let mut failures = Vec::new();
    let mut rows = 0;
    for p in problems {
        let info = p.info();
        if !info.strong_table {
            continue;
        }
        // Multi-component problems: each path's error norm averages several components, so
        // fewer paths give the same relative standard error as 1000 scalar paths.
        let paths = match info.name {
            "ou-beads" | "tilted-drag-3" => 300,
            _ => 1000,
        };
        let cfg = StrongConfig::new(compatible(&*p), info.default_steps.to_vec(), paths, 2026);
        let st = p.strong(&cfg, &Progress::hidden()).expect("strong study runs");
        if let Some(rc) = &st.reference_check {
            assert!(rc.passed, "{}: reference check failed: {rc:?}", info.name);
        }
        for f in &st.fits {
            rows += 1;
            let expected = f.expected.expect("compatible schemes have an expected order");
            let half = 0.5 * (f.ci_high - f.ci_low);
            let nominal = f.ci_low <= expected && expected <= f.ci_high;
            let ok = if p.noise_kind() == NoiseKind::None {
                (f.order - expected).abs() <= 0.1
            } else {
                (f.order - expected).abs() <= z * f.se && half <= 0.15
            };
            println!(
                "{:<14} {:<11} p = {:.3} [{:.3}, {:.3}] expected {}{}{}",
                info.name,
                f.scheme,
                f.order,
                f.ci_low,
                f.ci_high,
                expected,
                if nominal { "" } else { " (outside 95 %)" },
                if ok { "" } else { "  <-- FAIL" }
            );
            if !ok {
                failures.push(format!("{} {}: {:.3} [{:.3}, {:.3}] vs {}", info.name, f.scheme, f.order, f.ci_low, f.ci_high, expected));
            }
        }
    }
    assert!(rows >= 50, "the table should cover every compatible pair, got {rows} rows");
    assert!(failures.is_empty(), "strong-order failures:\n{}", failures.join("\n"));
}

/// Order reduction at the drag kink (methods.md §5.1): with F = 0 and v₀ = 0 the paths cross
/// v = 0 often, and the 1.5 schemes drop to ≈ 1.32–1.35 (heuristic 1.25 + 0.19/2 ≈ 1.35),
/// while EM keeps order 1. The claim tested: EM's CI contains 1; each 1.5 scheme's slope is
/// in [1.25, 1.45] and its whole CI lies below 1.5 (the reduction is resolved).
#[test]
fn drag_kink_order_reduction() {
    let p = jetsde::study::problem("drag-langevin").unwrap();
    let schemes = vec![SchemeName::Em, SchemeName::Platen15, SchemeName::Sra1, SchemeName::Sra3];
    let cfg = StrongConfig::new(schemes, p.info().default_steps.to_vec(), 1000, 2026);
    let st = p.strong(&cfg, &Progress::hidden()).unwrap();
    for f in &st.fits {
        println!("{} p = {:.3} [{:.3}, {:.3}]", f.scheme, f.order, f.ci_low, f.ci_high);
        if f.scheme == "em" {
            assert!(f.ci_low <= 1.0 && 1.0 <= f.ci_high, "EM keeps order 1: {f:?}");
        } else {
            assert!((1.25..=1.45).contains(&f.order) && f.ci_high < 1.5, "{} shows the reduced order: {f:?}", f.scheme);
        }
    }
}
