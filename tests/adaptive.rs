//! Adaptive time stepping on the exact Brownian path (methods.md §2), and time-step selection.
//!
//! Claims, one test (group) each:
//! - a [`BridgedTree`] is its tree on the lattice: fixed-step runs are bit-identical;
//! - an adaptive run sees the fixed run's path: the accepted increments compose (Chen) to the
//!   tree's `W(T)` and `∫W` to round-off, also under heavy rejection and step doubling;
//! - retries of rejected steps bridge inside the same `(ΔW, ΔZ)`: with step decisions that do
//!   not look at the noise, the accepted increments have exactly the Brownian law (moments
//!   and normality), while redrawing noise would not (the test has the power to see that);
//! - with error-based (path-dependent) heavy rejection the path over fixed windows keeps its
//!   law (it *is* the tree's path);
//! - the PI controller meets tolerances: error ∝ tol on a problem with an exact solution,
//!   convergence to the fixed fine run on the same path as tol → 0;
//! - clear errors, never hangs: `StepSizeTooSmall`, `MaxSteps`, no estimate; a trial step that
//!   blew up is rejected, not fatal; the adaptive step loop does not allocate;
//! - `jetsde dt` end to end, and its recommended step meets the target on independent paths;
//!   `jetsde work-precision --adaptive`;
//! - adaptive beats fixed steps where it should (a fast transient) — measured, with margins.
//!
//! Statistical tolerances are stated where they are used: they are the Monte-Carlo standard
//! errors of the estimate for the number of samples drawn, times a stated multiple.

use jetsde::Error;
use jetsde::brownian::rng::{KeyedRng, combine, trajectory_key};
use jetsde::brownian::{BridgedTree, BrownianPath, BrownianTree, TreeSpec, chen_append};
use jetsde::catalogue::{TestProblem, gbm::Gbm, nonlinear::DoubleWell, ou::Ou};
use jetsde::control::{AtHMin, ConstantStep, ErrorBlock, ErrorNorm, HMax, PiConfig, PiController, StepController, initial_step};
use jetsde::observe::{NoObserver, SaveAt};
use jetsde::scheme::{self, Halves, SchemeName};
use jetsde::sde::{ConstantNoise, Diffusion, Sde};
use jetsde::solve::{SolveOptions, SolveStats, Workspace, solve};
use jetsde::study::work_precision::adaptive_study;
use jetsde::study::{self, AdaptiveConfig, AdaptiveRunner, AdaptiveWpConfig, Estimator, ProblemVisitor, Progress, StrongConfig};
use statrs::distribution::{ContinuousCDF, Normal};

// Allocation counting: the calling thread's count (tests/common), so parallel tests do not
// disturb it.
mod common;
use common::allocs;

mod csv_rows;
use csv_rows::read_csv;

// ---------------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------------

/// A recording path: forwards every query to `inner` (asking for `ΔZ` always) and, at each
/// accepted step end (`advance`), records the accepted step `(t0, t1, ΔW, ΔZ)` of component 0,
/// composing the two halves of a doubled step by Chen's relation.
struct Rec<'a> {
    inner: &'a mut dyn BrownianPath,
    queries: Vec<(f64, f64, f64, f64)>,
    accepted: Vec<(f64, f64, f64, f64)>,
    last_accept: f64,
    z: Vec<f64>,
}

impl<'a> Rec<'a> {
    fn new(inner: &'a mut dyn BrownianPath) -> Self {
        let m = inner.dim();
        Rec {
            inner,
            queries: Vec::new(),
            accepted: Vec::new(),
            last_accept: f64::NEG_INFINITY,
            z: vec![0.0; m],
        }
    }
}

impl BrownianPath for Rec<'_> {
    fn dim(&self) -> usize {
        self.inner.dim()
    }
    fn set_keys(&mut self, k: &[u64]) {
        self.inner.set_keys(k)
    }
    fn increment(&mut self, t0: f64, t1: f64, dw: &mut [f64], dz: Option<&mut [f64]>) -> jetsde::Result<()> {
        self.inner.increment(t0, t1, dw, Some(&mut self.z))?;
        if let Some(d) = dz {
            d.copy_from_slice(&self.z);
        }
        self.queries.push((t0, t1, dw[0], self.z[0]));
        Ok(())
    }
    fn advance(&mut self, t: f64) {
        let q = *self.queries.last().expect("a query before an accepted step");
        assert_eq!(q.1, t, "the accepted step ends where its last query ended");
        let step = if q.0 > self.last_accept && self.queries.len() >= 2 && self.queries[self.queries.len() - 2].1 == q.0 {
            // Two halves of a doubled step: compose them.
            let p = self.queries[self.queries.len() - 2];
            let (mut w, mut z) = (p.2, p.3);
            chen_append(&mut w, &mut z, q.2, q.3, q.1 - q.0);
            (p.0, q.1, w, z)
        } else {
            q
        };
        if self.last_accept.is_finite() {
            assert_eq!(step.0, self.last_accept, "accepted steps are contiguous");
        }
        self.accepted.push(step);
        self.last_accept = t;
        self.inner.advance(t);
    }
}

/// Compose accepted steps by Chen's relation.
fn compose(steps: &[(f64, f64, f64, f64)]) -> (f64, f64) {
    let (mut w, mut z) = (0.0, 0.0);
    for s in steps {
        chen_append(&mut w, &mut z, s.2, s.3, s.1 - s.0);
    }
    (w, z)
}

fn keys<P: Sde>(p: &P) -> Vec<u64> {
    (0..p.diffusion().noise_dim()).map(|j| p.noise_key(j)).collect()
}

fn mean_var(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    (m, v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0))
}

/// Kolmogorov–Smirnov statistic `√n·D` of `x` against N(0, 1).
fn ks_normal(x: &[f64]) -> f64 {
    let nd = Normal::standard();
    let mut s = x.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len() as f64;
    let d = s
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            let f = nd.cdf(v);
            ((i as f64 + 1.0) / n - f).max(f - i as f64 / n)
        })
        .fold(0.0, f64::max);
    d * n.sqrt()
}

/// Checks that accepted increments `(h, ΔW, ΔZ)` have the exact law of Brownian increments,
/// through the standardised pair `u1 = ΔW/√h`, `u2 = √3(2ΔZ/h^{3/2} − u1)`, which must be
/// independent N(0, 1) (methods.md §1.1: `ΔZ = ½h^{3/2}(U₁ + U₂/√3)`), and the raw moment
/// identities `E[ΔW²/h] = 1`, `E[ΔWΔZ/h²] = ½`, `E[ΔZ²/h³] = ⅓`.
///
/// Every mean is compared with `k = 4.5` of its own estimated standard error (two-sided
/// false-alarm 7·10⁻⁶ per check, ~10⁻⁴ for the 11 checks together), and each KS statistic
/// `√n·D` with 1.95 (the asymptotic 0.1 % critical value). Returns the failures, so a test can
/// also assert that a biased sample *is* caught.
fn brownian_law_failures(name: &str, inc: &[(f64, f64, f64)]) -> Vec<String> {
    let k = 4.5;
    let mut fails = Vec::new();
    let mut check = |what: &str, v: &[f64], expect: f64| {
        let (m, var) = mean_var(v);
        let se = (var / v.len() as f64).sqrt();
        println!("{name}: {what} = {m:.5} (expect {expect}, SE {se:.5})");
        if (m - expect).abs() > k * se {
            fails.push(format!("{what}: {m} vs {expect} (SE {se})"));
        }
    };
    let u1: Vec<f64> = inc.iter().map(|&(h, w, _)| w / h.sqrt()).collect();
    let u2: Vec<f64> = inc.iter().map(|&(h, w, z)| 3f64.sqrt() * (2.0 * z / h.powf(1.5) - w / h.sqrt())).collect();
    check("E u1", &u1, 0.0);
    check("E u2", &u2, 0.0);
    check("E u1^2 = E dW^2/h", &u1.iter().map(|u| u * u).collect::<Vec<_>>(), 1.0);
    check("E u2^2", &u2.iter().map(|u| u * u).collect::<Vec<_>>(), 1.0);
    check("E u1 u2", &u1.iter().zip(&u2).map(|(a, b)| a * b).collect::<Vec<_>>(), 0.0);
    check("E dZ/h^1.5", &inc.iter().map(|&(h, _, z)| z / h.powf(1.5)).collect::<Vec<_>>(), 0.0);
    check("E dW dZ/h^2", &inc.iter().map(|&(h, w, z)| w * z / (h * h)).collect::<Vec<_>>(), 0.5);
    check("E dZ^2/h^3", &inc.iter().map(|&(h, _, z)| z * z / (h * h * h)).collect::<Vec<_>>(), 1.0 / 3.0);
    check("E u1^3", &u1.iter().map(|u| u * u * u).collect::<Vec<_>>(), 0.0);
    for (label, u) in [("u1", &u1), ("u2", &u2)] {
        let ks = ks_normal(u);
        println!("{name}: KS sqrt(n) D of {label} = {ks:.3} (0.1 % critical 1.95)");
        if ks > 1.95 {
            fails.push(format!("KS of {label}: {ks}"));
        }
    }
    fails
}

/// `dX = −X³ dt + σ dW`, `X₀ = x0`: a fast transient (drift rate `3X₀²`) that relaxes into a
/// slow region where the drift is nearly flat, so errors made early are not damped away.
struct Cubic {
    x0: f64,
    noise: ConstantNoise,
}

impl Cubic {
    fn new(x0: f64, sigma: f64) -> Self {
        Cubic { x0, noise: ConstantNoise::on_components(&[0], &[sigma]) }
    }
}

impl Sde for Cubic {
    type Diffusion = ConstantNoise;
    fn dim(&self) -> usize {
        1
    }
    fn drift(&self, _t: f64, x: &[f64], out: &mut [f64]) {
        out[0] = -x[0] * x[0] * x[0];
    }
    fn diffusion(&self) -> &ConstantNoise {
        &self.noise
    }
}

impl TestProblem for Cubic {
    fn name(&self) -> &'static str {
        "cubic-transient"
    }
    fn t_end(&self) -> f64 {
        1.0
    }
    fn x0(&self) -> Vec<f64> {
        vec![self.x0]
    }
}

/// `dX = (X − X³) dt + 0.5 dW` whose drift is NaN for `|X| > 3` (a model that fails outside
/// its domain), from `X₀ = 2.5`: a long explicit trial step leaves the domain.
struct Guarded(ConstantNoise);

impl Sde for Guarded {
    type Diffusion = ConstantNoise;
    fn dim(&self) -> usize {
        1
    }
    fn drift(&self, _t: f64, x: &[f64], out: &mut [f64]) {
        out[0] = if x[0].abs() > 3.0 { f64::NAN } else { x[0] - x[0] * x[0] * x[0] };
    }
    fn diffusion(&self) -> &ConstantNoise {
        &self.0
    }
}

// ---------------------------------------------------------------------------------------------
// The path
// ---------------------------------------------------------------------------------------------

/// On the lattice a BridgedTree *is* its tree: every scheme's fixed-step run is bit-identical
/// on both, and lattice queries give identical bits even after sub-lattice points were
/// revealed in other cells.
#[test]
fn bridged_tree_is_its_tree_on_the_lattice() {
    fn runs<P: TestProblem>(p: &P) {
        let info = p.info();
        let n = 64;
        let spec = TreeSpec::for_step_counts(0.0, info.t_end, &[n], 2).unwrap();
        for s in SchemeName::ALL {
            let Ok(mut a) = scheme::build(p, s, info.name) else { continue };
            let mut b = scheme::build(p, s, info.name).unwrap();
            for traj in 0..3 {
                let mut tree = BrownianTree::new(spec, trajectory_key(7, traj), &keys(p)).unwrap();
                let mut bt = BridgedTree::new(spec, trajectory_key(7, traj), &keys(p)).unwrap();
                let (mut x, mut y) = (p.x0(), p.x0());
                let (mut wa, mut wb) = (Workspace::for_model(p), Workspace::for_model(p));
                let h = info.t_end / n as f64;
                solve(p, a.as_mut(), &mut tree, &mut ConstantStep::new(h), &mut NoObserver, &mut wa, &mut x, 0.0, info.t_end, SolveOptions::default()).unwrap();
                solve(p, b.as_mut(), &mut bt, &mut ConstantStep::new(h), &mut NoObserver, &mut wb, &mut y, 0.0, info.t_end, SolveOptions::default()).unwrap();
                assert_eq!(x.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), y.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), "{s} on {}", info.name);
            }
        }
    }
    runs(&DoubleWell::standard());
    runs(&Gbm::strong_set());
    runs(&Ou::standard());
    // Lattice answers are unchanged by revealed sub-lattice points elsewhere.
    let spec = TreeSpec { t0: 0.0, t1: 1.0, roots: 3, depth: 4 };
    let mut tree = BrownianTree::new(spec, 11, &[0, 5]).unwrap();
    let mut bt = BridgedTree::new(spec, 11, &[0, 5]).unwrap();
    let cell = 1.0 / 48.0;
    let (mut w1, mut z1, mut w2, mut z2) = ([0.0; 2], [0.0; 2], [0.0; 2], [0.0; 2]);
    bt.increment(0.0, 2.5 * cell, &mut w1, Some(&mut z1)).unwrap(); // reveals a point in cell 2
    for (a, b) in [(3, 7), (3, 48), (10, 11)] {
        let (t0, t1) = (a as f64 * cell, b as f64 * cell);
        tree.increment(t0, t1, &mut w1, Some(&mut z1)).unwrap();
        bt.increment(t0, t1, &mut w2, Some(&mut z2)).unwrap();
        assert_eq!(w1.map(f64::to_bits), w2.map(f64::to_bits));
        assert_eq!(z1.map(f64::to_bits), z2.map(f64::to_bits));
    }
}

/// Revealed points are consistent: any interval composed from sub-queries (in any order of
/// revelation, across cells and roots) equals the whole query to round-off, and the whole
/// equals the tree wherever the ends are lattice points.
#[test]
fn bridged_tree_queries_compose_exactly() {
    let spec = TreeSpec { t0: 0.0, t1: 2.0, roots: 3, depth: 3 };
    for traj in 0..20u64 {
        let mut bt = BridgedTree::new(spec, trajectory_key(3, traj), &[0]).unwrap();
        let mut tree = BrownianTree::new(spec, trajectory_key(3, traj), &[0]).unwrap();
        let mut rng = KeyedRng::new(combine(99, traj));
        // Reveal random points by querying random intervals (starts non-decreasing).
        let mut pts: Vec<f64> = (0..30).map(|_| 2.0 * rng.normal().abs().min(3.0) / 3.0).collect();
        pts.push(0.0);
        pts.push(2.0);
        pts.sort_by(f64::total_cmp);
        pts.dedup();
        let (mut w, mut z) = ([0.0], [0.0]);
        // Reveal every point first, in a scrambled order, without advancing.
        for i in (1..pts.len()).rev() {
            bt.increment(0.0, pts[i], &mut w, Some(&mut z)).unwrap();
        }
        let mut steps = Vec::new();
        for i in 0..pts.len() - 1 {
            bt.increment(pts[i], pts[i + 1], &mut w, Some(&mut z)).unwrap();
            steps.push((pts[i], pts[i + 1], w[0], z[0]));
        }
        let (cw, cz) = compose(&steps);
        tree.increment(0.0, 2.0, &mut w, Some(&mut z)).unwrap();
        // Round-off: ~30 Chen steps of O(1) values, each exact to a few ulps.
        assert!((cw - w[0]).abs() < 1e-13 && (cz - z[0]).abs() < 1e-13, "{cw} {} / {cz} {}", w[0], z[0]);
    }
}

/// Adaptive and fixed runs on one seed see one path: the accepted increments of an adaptive
/// run (embedded estimate; step doubling; heavy rejection) compose to the tree's `W(T)` and
/// `ΔZ(0, T)` — the fixed run's — to round-off, and the same holds per observation window.
#[test]
fn adaptive_run_sees_the_fixed_runs_path() {
    fn check<P: TestProblem>(p: &P, s: SchemeName, doubled: bool, cfg: PiConfig, tol: f64) -> (u64, u64) {
        let info = p.info();
        let spec = TreeSpec::for_step_counts(0.0, info.t_end, &[256], 0).unwrap();
        let (mut acc, mut rej) = (0, 0);
        for traj in 0..10 {
            let key = trajectory_key(5, traj);
            let mut tree = BrownianTree::new(spec, key, &keys(p)).unwrap();
            let mut bt = BridgedTree::new(spec, key, &keys(p)).unwrap();
            let mut rec = Rec::new(&mut bt);
            let mut sch = if doubled { scheme::build_doubled(p, s, info.name).unwrap() } else { scheme::build(p, s, info.name).unwrap() };
            let mut ctl = PiController::new(ErrorNorm::tol(tol).unwrap(), cfg).unwrap();
            let windows: Vec<f64> = (1..=8).map(|k| info.t_end * k as f64 / 8.0).collect();
            let mut obs = SaveAt::new(windows.clone(), p.dim());
            let mut x = p.x0();
            let st = solve(p, sch.as_mut(), &mut rec, &mut ctl, &mut obs, &mut Workspace::for_model(p), &mut x, 0.0, info.t_end, SolveOptions::default()).unwrap();
            acc += st.accepted;
            rej += st.rejected;
            assert_eq!(rec.accepted.len() as u64, st.accepted);
            let mut prev = 0.0;
            for &t in &windows {
                let inside: Vec<_> = rec.accepted.iter().copied().filter(|a| a.0 >= prev && a.1 <= t).collect();
                let (w, z) = compose(&inside);
                let (mut tw, mut tz) = ([0.0], [0.0]);
                tree.increment(prev, t, &mut tw, Some(&mut tz)).unwrap();
                // Round-off of composing n steps: ~n ulps of the window's increments.
                let tolw = 1e-15 * (inside.len() as f64 + 1.0) * 10.0;
                assert!((w - tw[0]).abs() < tolw, "{s}: ΔW over [{prev}, {t}]: {w} vs {}", tw[0]);
                assert!((z - tz[0]).abs() < tolw, "{s}: ΔZ over [{prev}, {t}]: {z} vs {}", tz[0]);
                prev = t;
            }
            let (w, _) = compose(&rec.accepted);
            let mut wt = [0.0];
            tree.increment(0.0, info.t_end, &mut wt, None).unwrap();
            assert!((w - wt[0]).abs() < 1e-12, "sum of accepted ΔW {w} vs W(T) {}", wt[0]);
        }
        (acc, rej)
    }
    let dw = DoubleWell::standard();
    check(&dw, SchemeName::Sra1, false, PiConfig::default(), 1e-4);
    check(&Gbm::strong_set(), SchemeName::Em, true, PiConfig::default(), 1e-3);
    // Heavy rejection: growth up to ×4 per step with no safety margin.
    let wild = PiConfig { f_max: 4.0, safety: 1.0, ..PiConfig::default() };
    let (a, r) = check(&dw, SchemeName::Sra1, false, wild, 1e-5);
    let rate = r as f64 / (a + r) as f64;
    println!("heavy rejection: {a} accepted, {r} rejected ({:.0} %)", 100.0 * rate);
    assert!(rate > 0.2, "the heavy-rejection setting rejects {:.0} % only", 100.0 * rate);
}

/// A controller whose decisions never look at the noise: step sizes from its own keyed
/// stream, every other attempt rejected, the retry a random fraction of the rejected step.
/// Retries therefore bridge inside points the rejected attempt revealed. Attempts shorter
/// than a tenth of the smallest drawn step (only the last one, cut at T) are accepted: a
/// rejected last step would otherwise be retried on ever shorter remainders (Zeno).

struct EveryOther {
    rng: KeyedRng,
    h: f64,
    attempts: u64,
    range: (f64, f64),
}

impl EveryOther {
    fn uniform(&mut self) -> f64 {
        use rand_core::Rng;
        (self.rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn draw(&mut self) -> f64 {
        let u = self.uniform();
        self.range.0 + u * (self.range.1 - self.range.0)
    }
}

impl StepController for EveryOther {
    fn reset(&mut self, _t0: f64, _t_end: f64) {
        self.attempts = 0;
        self.h = self.draw();
    }
    fn propose(&mut self, t: f64) -> f64 {
        t + self.h
    }
    fn judge(&mut self, t: f64, tn: f64, _x0: &[f64], _x1: &[f64], _e: Option<&[f64]>) -> bool {
        self.attempts += 1;
        if self.attempts % 2 == 1 && tn - t > 0.1 * self.range.0 {
            self.h = (0.1 + 0.8 * self.uniform()) * (tn - t);
            false
        } else {
            self.h = self.draw();
            true
        }
    }
    fn may_reject(&self) -> bool {
        true
    }
}

/// Rejection keeps the Brownian law exactly: with every other attempt rejected and retried on
/// a random sub-interval (decisions independent of the noise), the accepted `(ΔW, ΔZ)` are
/// exact Brownian increments. 400 paths × ~84 accepted steps ≈ 34 000 samples (see
/// `brownian_law_failures` for the bands). The tree is coarse (cells T/8) so that most step
/// ends fall between lattice points, some steps span lattice points, and cells are split many
/// times. The same checks on increments whose large values were redrawn (what a solver that
/// draws fresh noise after a rejection does, methods.md §2.4) fail: the test can see the bias.
#[test]
fn rejected_steps_are_retried_on_the_same_brownian_law() {
    let p = Ou::standard();
    let spec = TreeSpec { t0: 0.0, t1: 1.0, roots: 1, depth: 3 };
    let mut inc = Vec::new();
    let (mut acc, mut rej) = (0u64, 0u64);
    let mut sch = scheme::build(&p, SchemeName::Em, "ou").unwrap();
    let mut ws = Workspace::for_model(&p);
    for traj in 0..400u64 {
        let mut bt = BridgedTree::new(spec, trajectory_key(21, traj), &[0]).unwrap();
        let mut rec = Rec::new(&mut bt);
        let mut ctl = EveryOther { rng: KeyedRng::new(combine(0xC0FFEE, traj)), h: 0.0, attempts: 0, range: (0.005, 0.045) };
        let mut x = p.x0();
        let st = solve(&p, sch.as_mut(), &mut rec, &mut ctl, &mut NoObserver, &mut ws, &mut x, 0.0, 1.0, SolveOptions::default()).unwrap();
        acc += st.accepted;
        rej += st.rejected;
        // The final step is cut at T by the loop, a decision that depends on no noise either.
        inc.extend(rec.accepted.iter().map(|a| (a.1 - a.0, a.2, a.3)));
    }
    println!("{acc} accepted, {rej} rejected");
    assert!(rej as f64 >= 0.45 * (acc + rej) as f64, "every other attempt is rejected");
    let fails = brownian_law_failures("retried", &inc);
    assert!(fails.is_empty(), "accepted increments are not Brownian: {fails:?}");

    // Power: the same statistics on increments redrawn whenever |ΔW| > 1.5√h.
    let mut rng = KeyedRng::new(77);
    let biased: Vec<(f64, f64, f64)> = (0..inc.len())
        .map(|_| loop {
            let (u1, u2) = (rng.normal(), rng.normal());
            if u1.abs() <= 1.5 {
                break (1.0, u1, 0.5 * (u1 + u2 / 3f64.sqrt()));
            }
        })
        .collect();
    let caught = brownian_law_failures("redrawn (strawman)", &biased);
    assert!(!caught.is_empty(), "the law checks cannot see the redraw bias");
}

/// With error-based (path-dependent) heavy rejection the accepted path over fixed windows
/// `[k/8, (k+1)/8]` has the law of Brownian increments over those windows (it equals the tree
/// there, checked to round-off above; here its law is checked directly on 300 paths × 8
/// windows = 2400 samples, same bands). Per-step statistics under path-dependent rejection are
/// *not* those of fixed steps (step sizes then depend on the increments); they are printed
/// for the record, not asserted.
#[test]
fn heavy_error_based_rejection_keeps_the_window_law() {
    let p = DoubleWell::standard();
    let spec = TreeSpec::for_step_counts(0.0, 1.0, &[8], 0).unwrap();
    let wild = PiConfig { f_max: 4.0, safety: 1.0, ..PiConfig::default() };
    let mut sch = scheme::build(&p, SchemeName::Sra1, "double-well").unwrap();
    let mut ws = Workspace::for_model(&p);
    let (mut windows, mut steps) = (Vec::new(), Vec::new());
    let (mut acc, mut rej) = (0u64, 0u64);
    for traj in 0..300u64 {
        let mut bt = BridgedTree::new(spec, trajectory_key(8, traj), &[0]).unwrap();
        let mut rec = Rec::new(&mut bt);
        let mut ctl = PiController::new(ErrorNorm::tol(1e-4).unwrap(), wild).unwrap();
        let mut obs = SaveAt::new((1..=8).map(|k| k as f64 / 8.0).collect(), 1);
        let mut x = p.x0();
        let st = solve(&p, sch.as_mut(), &mut rec, &mut ctl, &mut obs, &mut ws, &mut x, 0.0, 1.0, SolveOptions::default()).unwrap();
        acc += st.accepted;
        rej += st.rejected;
        for k in 0..8 {
            let (a, b) = (k as f64 / 8.0, (k + 1) as f64 / 8.0);
            let inside: Vec<_> = rec.accepted.iter().copied().filter(|s| s.0 >= a && s.1 <= b).collect();
            let (w, z) = compose(&inside);
            windows.push((0.125, w, z));
        }
        steps.extend(rec.accepted.iter().map(|a| (a.1 - a.0, a.2, a.3)));
    }
    println!("{acc} accepted, {rej} rejected ({:.0} %)", 100.0 * rej as f64 / (acc + rej) as f64);
    assert!(rej as f64 > 0.2 * (acc + rej) as f64);
    let fails = brownian_law_failures("windows", &windows);
    assert!(fails.is_empty(), "window increments are not Brownian: {fails:?}");
    let per_step = brownian_law_failures("per accepted step (not asserted)", &steps);
    println!("per-step deviations under path-dependent rejection: {per_step:?}");
}

/// Step doubling asks the path for both halves: the wrapper's result is the wrapped scheme on
/// the two halves, bit for bit, its estimate is that minus one step on the Chen-composed
/// whole, and the composed whole equals the path's own answer to round-off.
#[test]
fn step_doubling_uses_the_paths_midpoint() {
    let p = DoubleWell::standard();
    let spec = TreeSpec { t0: 0.0, t1: 1.0, roots: 1, depth: 4 };
    let mut bt = BridgedTree::new(spec, 5, &[0]).unwrap();
    let (t, h) = (0.1, 0.037);
    let (mut w1, mut z1, mut w2, mut z2, mut w, mut z) = ([0.0], [0.0], [0.0], [0.0], [0.0], [0.0]);
    bt.increment(t, t + h / 2.0, &mut w1, Some(&mut z1)).unwrap();
    bt.increment(t + h / 2.0, t + h, &mut w2, Some(&mut z2)).unwrap();
    bt.increment(t, t + h, &mut w, Some(&mut z)).unwrap();
    let (mut cw, mut cz) = (w1[0], z1[0]);
    chen_append(&mut cw, &mut cz, w2[0], z2[0], h / 2.0);
    assert!((cw - w[0]).abs() < 1e-15 && (cz - z[0]).abs() < 1e-16);
    let mut d = scheme::build_doubled(&p, SchemeName::Sra1, "dw").unwrap();
    assert!(d.needs_halves());
    let mut inner = scheme::build(&p, SchemeName::Sra1, "dw").unwrap();
    let h1 = (t + h / 2.0) - t;
    let h2 = (t + h) - (t + h / 2.0);
    d.set_halves(&Halves { h1, dw1: &w1, dz1: &z1, h2, dw2: &w2, dz2: &z2 });
    let mut x = vec![0.7];
    d.step(&p, t, h, &mut x, &[cw], &[cz]);
    let mut fine = vec![0.7];
    inner.step(&p, t, h1, &mut fine, &w1, &z1);
    inner.step(&p, t + h1, h2, &mut fine, &w2, &z2);
    let mut coarse = vec![0.7];
    inner.step(&p, t, h, &mut coarse, &[cw], &[cz]);
    assert_eq!(x[0].to_bits(), fine[0].to_bits());
    assert_eq!(d.error_estimate().unwrap()[0].to_bits(), (fine[0] - coarse[0]).to_bits());
    assert_eq!(d.drift_evals_per_step(), 3 * inner.drift_evals_per_step());
    // Without halves the wrapper refuses rather than inventing a midpoint.
    d.step(&p, t, h, &mut x, &[cw], &[cz]);
    assert!(matches!(d.take_failure(), Some(Error::Invalid { .. })));
}

// ---------------------------------------------------------------------------------------------
// Estimators, norm, controller
// ---------------------------------------------------------------------------------------------

/// The embedded estimates are the local errors of order-1 companions: `E|e| ∝ h^{3/2}` for
/// SRA1/SRA3/Platen on additive noise (EM companion) and for Platen on diagonal noise
/// (Milstein companion; against EM it would be `∝ h`). Slopes over h = 2⁻⁵ … 2⁻¹⁰ from 4000
/// single steps each with exact increments; the band ±0.12 is ~4× the slope's standard error
/// (≈ 0.03 for a 1–2 % relative error per level over five octaves).
#[test]
fn embedded_estimates_scale_like_h_to_the_three_halves() {
    fn slope<P: TestProblem>(p: &P, s: SchemeName, x: f64) -> f64 {
        let mut sch = scheme::build(p, s, p.info().name).unwrap();
        let hs: Vec<f64> = (5..=10).map(|k| 2f64.powi(-k)).collect();
        let mut es = Vec::new();
        for &h in &hs {
            let mut sum = 0.0;
            for i in 0..4000u64 {
                let mut rng = KeyedRng::new(combine(31, i));
                let (u1, u2) = (rng.normal(), rng.normal());
                let dw = h.sqrt() * u1;
                let dz = 0.5 * h.powf(1.5) * (u1 + u2 / 3f64.sqrt());
                let mut y = vec![x; p.dim()];
                sch.step(p, 0.0, h, &mut y, &[dw], &[dz]);
                sum += sch.error_estimate().unwrap()[0].abs();
            }
            es.push(sum / 4000.0);
        }
        study::fit::ols_slope(&hs, &es)
    }
    for (name, s) in [
        ("sra1 double-well", slope(&DoubleWell::standard(), SchemeName::Sra1, 0.8)),
        ("sra3 double-well", slope(&DoubleWell::standard(), SchemeName::Sra3, 0.8)),
        ("platen15 double-well", slope(&DoubleWell::standard(), SchemeName::Platen15, 0.8)),
        ("platen15 gbm (diagonal)", slope(&Gbm::strong_set(), SchemeName::Platen15, 1.0)),
    ] {
        println!("{name}: E|e| slope {s:.3}");
        assert!((s - 1.5).abs() < 0.12, "{name}: slope {s}");
    }
}

#[test]
fn error_norm_blocks_and_bad_input() {
    let n = ErrorNorm::from_blocks(vec![
        ErrorBlock { name: "r".into(), start: 0, len: 2, atol: 1e-3, rtol: 0.0 },
        ErrorBlock { name: "v".into(), start: 2, len: 1, atol: 1.0, rtol: 0.5 },
    ])
    .unwrap();
    n.check_dim(3).unwrap();
    // e/(atol + rtol max|x|): (1e-3/1e-3, 0, 1/(1 + 0.5·2)) → RMS √((1 + 0 + 0.25)/3).
    let e = n.norm(&[1e-3, 0.0, 1.0], &[0.0, 0.0, 2.0], &[0.0, 0.0, -1.0]);
    assert!((e - (1.25f64 / 3.0).sqrt()).abs() < 1e-15, "{e}");
    assert_eq!(n.norm(&[f64::NAN, 0.0, 0.0], &[0.0; 3], &[0.0; 3]), f64::INFINITY, "NaN means reject");
    assert!(matches!(n.check_dim(4), Err(Error::Invalid { .. })), "component 3 is in no block");
    let overlap = ErrorNorm::from_blocks(vec![
        ErrorBlock { name: "a".into(), start: 0, len: 2, atol: 1.0, rtol: 0.0 },
        ErrorBlock { name: "b".into(), start: 1, len: 2, atol: 1.0, rtol: 0.0 },
    ]);
    assert!(overlap.unwrap_err().to_string().contains("overlap"));
    assert!(ErrorNorm::uniform(0.0, 1.0).is_err() && ErrorNorm::uniform(1.0, -1.0).is_err());
    assert!(PiController::with_tol(f64::NAN).is_err());
    assert!(PiController::new(ErrorNorm::tol(1e-3).unwrap(), PiConfig { f_min: 2.0, ..PiConfig::default() }).is_err());
    assert_eq!(n.scaled(10.0).blocks()[1].atol, 10.0);
}

/// The initial-step rule lands within a factor of a few of the steps the controller settles
/// on (it balances the two leading E1 terms at x₀; the band 1/4 … 4 is what "a good first
/// guess" means here), and costs the 3 drift evaluations it declares.
#[test]
fn initial_step_rule_is_a_good_first_guess() {
    for (label, tol) in [("tol 1e-2", 1e-2), ("tol 1e-4", 1e-4)] {
        let p = DoubleWell::standard();
        let norm = ErrorNorm::tol(tol).unwrap();
        let mut scratch = Default::default();
        let h0 = initial_step(&p, 0.0, 1.0, &p.x0(), &norm, &mut scratch);
        let spec = TreeSpec::for_step_counts(0.0, 1.0, &[64], 0).unwrap();
        let mut hs = Vec::new();
        for traj in 0..50 {
            let mut bt = BridgedTree::new(spec, trajectory_key(2, traj), &[0]).unwrap();
            let mut rec = Rec::new(&mut bt);
            let mut sch = scheme::build(&p, SchemeName::Sra1, "dw").unwrap();
            let mut ctl = PiController::new(norm.clone(), PiConfig { h_max: HMax::Span, ..PiConfig::default() }).unwrap();
            let mut x = p.x0();
            solve(&p, sch.as_mut(), &mut rec, &mut ctl, &mut NoObserver, &mut Workspace::for_model(&p), &mut x, 0.0, 1.0, SolveOptions::default()).unwrap();
            assert_eq!(ctl.counters().h_first, h0.min(1.0));
            hs.extend(rec.accepted.iter().take(10).map(|a| a.1 - a.0));
        }
        hs.sort_by(f64::total_cmp);
        let med = hs[hs.len() / 2];
        println!("{label}: h0 = {h0:.3e}, median of the first 10 accepted steps {med:.3e}");
        assert!(h0 / med > 0.25 && h0 / med < 4.0, "{label}: h0 {h0} vs {med}");
    }
    // Cost: a solve's drift evaluations include the rule's 3.
    let p = Ou::standard();
    let spec = TreeSpec::for_step_counts(0.0, 1.0, &[16], 0).unwrap();
    let mut bt = BridgedTree::new(spec, 1, &[0]).unwrap();
    let mut sch = scheme::build(&p, SchemeName::Sra1, "ou").unwrap();
    let mut ctl = PiController::with_tol(1e-2).unwrap();
    let mut x = p.x0();
    let st = solve(&p, sch.as_mut(), &mut bt, &mut ctl, &mut NoObserver, &mut Workspace::for_model(&p), &mut x, 0.0, 1.0, SolveOptions::default()).unwrap();
    assert_eq!(st.drift_evals, 3 + 2 * (st.accepted + st.rejected));
}

/// Error ∝ tol on a problem with an exact pathwise solution (GBM, Platen 1.5 with its
/// embedded Milstein-companion estimate): the calibration slope of E|X_tol(T) − X(T)| against
/// tol over 10⁻²…10⁻⁵ (200 paths) must be within 0.2 of 1 and its 95 % interval must contain
/// 1 (measured 0.93 [0.72, 1.14]: four levels leave two degrees of freedom, so the interval
/// uses t₀.₉₇₅,₂ = 4.3); every tolerance's error is within a factor 10 of tol.
#[test]
fn pi_controller_error_scales_with_tol_on_an_exact_problem() {
    let mut cfg = AdaptiveWpConfig::new(vec![SchemeName::Platen15], vec![16, 64], vec![1e-2, 1e-3, 1e-4, 1e-5], 200, 1);
    cfg.timing_paths = 0;
    let r = adaptive_study(&Gbm::strong_set(), &cfg, &Progress::hidden()).unwrap();
    assert_eq!(r.reference, "exact solution on the same path");
    for a in &r.adaptive {
        println!("tol {:.0e}: error {:.3e} ± {:.1e}, {:.0} drift evals, {:.1} % rejected", a.tol, a.error, a.se, a.drift_evals, 100.0 * a.rejection_rate);
        assert_eq!(a.failed, 0);
        assert!(a.error < 10.0 * a.tol && a.error > 0.1 * a.tol, "tol {}: error {}", a.tol, a.error);
    }
    let c = &r.calibration[0];
    println!("calibration slope {:.3} [{:.3}, {:.3}]", c.order, c.ci_low, c.ci_high);
    assert!((c.order - 1.0).abs() < 0.2 && c.ci_low < 1.0 && c.ci_high > 1.0, "{c:?}");
    let e: Vec<f64> = r.adaptive.iter().map(|a| a.error).collect();
    assert!(e.windows(2).all(|w| w[1] < w[0]), "errors decrease with tol: {e:?}");
}

/// As tol → 0 the adaptive solution converges to the fixed fine run on the same path
/// (double well, SRA1; the reference is SRA3 at h = 2⁻¹⁶ on the very tree the adaptive runs
/// bridge in). 100 paths; at tol = 10⁻⁶ the mean distance must be below 10⁻⁶ (measured
/// ≈ 1.9·10⁻⁷), and the reference must pass its check (its distance to the h_ref/2 run is
/// below a tenth of the smallest error, so the decrease is not the reference's own error).
#[test]
fn adaptive_converges_to_the_fixed_fine_run_on_the_same_path() {
    let tols = vec![1e-2, 1e-3, 1e-4, 1e-5, 1e-6];
    let mut cfg = AdaptiveWpConfig::new(vec![SchemeName::Sra1], vec![64, 4096], tols, 100, 4);
    cfg.timing_paths = 0;
    let r = adaptive_study(&DoubleWell::standard(), &cfg, &Progress::hidden()).unwrap();
    let e: Vec<f64> = r.adaptive.iter().map(|a| a.error).collect();
    println!("errors {e:?}; reference check {:?}", r.reference_check);
    assert!(e.windows(2).all(|w| w[1] < 0.5 * w[0]), "each decade of tol gains more than ×2: {e:?}");
    assert!(e[4] < 1e-6, "{}", e[4]);
    assert!(r.reference_check.as_ref().unwrap().passed);
}

/// The fixed points of the adaptive study are the strong study's, bit for bit (same tree,
/// same reference): "same paths" is structural, not approximate.
#[test]
fn adaptive_study_fixed_points_are_the_strong_studys() {
    let p = jetsde::study::problem("ou").unwrap();
    let mut sc = StrongConfig::new(vec![SchemeName::Em, SchemeName::Sra1], vec![8, 16, 32], 20, 9);
    sc.bootstrap = 0;
    let st = p.strong(&sc, &Progress::hidden()).unwrap();
    let mut cfg = AdaptiveWpConfig::new(vec![SchemeName::Em, SchemeName::Sra1], vec![8, 16, 32], vec![1e-2], 20, 9);
    cfg.timing_paths = 0;
    let r = adaptive_study(&Ou::standard(), &cfg, &Progress::hidden()).unwrap();
    assert_eq!(st.points.len(), r.fixed.len());
    for (a, b) in st.points.iter().zip(&r.fixed) {
        assert_eq!((a.scheme.as_str(), a.steps, a.error.to_bits(), a.se.to_bits()), (b.scheme.as_str(), b.steps, b.error.to_bits(), b.se.to_bits()));
    }
}

// ---------------------------------------------------------------------------------------------
// Errors instead of hangs or panics
// ---------------------------------------------------------------------------------------------

#[test]
fn impossible_tolerances_and_budgets_are_clear_errors() {
    let p = DoubleWell::standard();
    let spec = TreeSpec::for_step_counts(0.0, 1.0, &[64], 0).unwrap();
    let tight = AdaptiveConfig { pi: PiConfig { h_min_rel: 1e-4, ..PiConfig::default() }, ..AdaptiveConfig::default() };
    let e = study::run_adaptive_one(&p, SchemeName::Sra1, 1e-13, tight, spec, 1, 0).unwrap_err();
    assert!(matches!(e, Error::StepSizeTooSmall { h, .. } if h < 1e-4), "{e}");
    assert!(e.to_string().contains("step size too small"));
    let budget = AdaptiveConfig { max_steps: 10, ..AdaptiveConfig::default() };
    let e = study::run_adaptive_one(&p, SchemeName::Sra1, 1e-6, budget, spec, 1, 0).unwrap_err();
    assert!(matches!(e, Error::MaxSteps { max_steps: 10, .. }), "{e}");
    // Accepting at h_min instead (methods.md §2.3) finishes and counts the forced steps.
    let accept = AdaptiveConfig { pi: PiConfig { h_min_rel: 1e-3, at_h_min: AtHMin::Accept, ..PiConfig::default() }, ..AdaptiveConfig::default() };
    let (_, st) = study::run_adaptive_one(&p, SchemeName::Sra1, 1e-9, accept, spec, 1, 0).unwrap();
    assert!(st.controller.forced > 0, "{:?}", st.controller);
    // A scheme without an estimate under a PI controller: an error naming the remedy.
    let mut sch = scheme::build(&p, SchemeName::Em, "dw").unwrap();
    let mut bt = BridgedTree::new(spec, 1, &[0]).unwrap();
    let mut x = p.x0();
    let e = solve(&p, sch.as_mut(), &mut bt, &mut PiController::with_tol(1e-3).unwrap(), &mut NoObserver, &mut Workspace::for_model(&p), &mut x, 0.0, 1.0, SolveOptions::default()).unwrap_err();
    assert!(e.to_string().contains("doubling"), "{e}");
    let e = AdaptiveRunner::new(&p, SchemeName::Em, "dw", 1e-3, AdaptiveConfig { estimator: Estimator::Embedded, ..AdaptiveConfig::default() }).err().unwrap();
    assert!(e.to_string().contains("no embedded error estimate"), "{e}");
    assert!(Estimator::parse("richardson").is_err());
    // Queries outside the path's span are errors, not panics.
    let mut w = [0.0];
    assert!(matches!(bt.increment(0.5, 1.5, &mut w, None), Err(Error::PathQuery { .. })));
    assert!(matches!(bt.increment(0.5, 0.5, &mut w, None), Err(Error::PathQuery { .. })));
}

/// A trial step that leaves the model's domain (NaN drift) or blows up is rejected and
/// retried shorter on the same path, instead of ending the solve as `Diverged`.
#[test]
fn a_trial_step_that_blows_up_is_rejected_not_fatal() {
    let p = Guarded(ConstantNoise::on_components(&[0], &[0.5]));
    let spec = TreeSpec::for_step_counts(0.0, 1.0, &[64], 0).unwrap();
    let mut bt = BridgedTree::new(spec, 3, &[0]).unwrap();
    let mut sch = scheme::build(&p, SchemeName::Sra1, "guarded").unwrap();
    // First step the whole span: the SRA1 stage jumps far outside |x| ≤ 3.
    let cfg = PiConfig { h0: Some(1.0), h_max: HMax::Span, ..PiConfig::default() };
    let mut ctl = PiController::new(ErrorNorm::tol(1e-3).unwrap(), cfg).unwrap();
    let mut x = vec![2.5];
    let st: SolveStats = solve(&p, sch.as_mut(), &mut bt, &mut ctl, &mut NoObserver, &mut Workspace::for_model(&p), &mut x, 0.0, 1.0, SolveOptions::default()).unwrap();
    assert!(st.rejected >= 1 && x[0].is_finite() && x[0].abs() < 3.0, "{st:?} {x:?}");
}

/// The adaptive step loop does not allocate either: PI control, BridgedTree (rejections and
/// bridging included), embedded and doubled schemes; counted on this thread after a warm-up
/// solve has sized the path store.
#[test]
fn adaptive_step_loop_does_not_allocate() {
    let p = DoubleWell::standard();
    let spec = TreeSpec::for_step_counts(0.0, 1.0, &[16], 0).unwrap();
    for doubled in [false, true] {
        let mut sch = if doubled { scheme::build_doubled(&p, SchemeName::Em, "dw").unwrap() } else { scheme::build(&p, SchemeName::Sra1, "dw").unwrap() };
        let mut bt = BridgedTree::new(spec, 4, &[0]).unwrap();
        let mut ws = Workspace::for_model(&p);
        let wild = PiConfig { f_max: 4.0, safety: 1.0, ..PiConfig::default() };
        let mut ctl = PiController::new(ErrorNorm::tol(1e-5).unwrap(), wild).unwrap();
        let mut obs = SaveAt::new(vec![0.25, 0.5, 0.75, 1.0], 1);
        let mut x = p.x0();
        solve(&p, sch.as_mut(), &mut bt, &mut ctl, &mut obs, &mut ws, &mut x, 0.0, 1.0, SolveOptions::default()).unwrap();
        obs.clear();
        let mut x = p.x0();
        let before = allocs();
        let st = solve(&p, sch.as_mut(), &mut bt, &mut ctl, &mut obs, &mut ws, &mut x, 0.0, 1.0, SolveOptions::default()).unwrap();
        let n = allocs() - before;
        assert!(st.rejected > 10 && bt.splits() > 100, "{st:?}: the loop exercised rejection and bridging");
        assert_eq!(n, 0, "doubled = {doubled}: {n} allocations in the adaptive step loop");
    }
}

// ---------------------------------------------------------------------------------------------
// Dispatch, CLI, step selection
// ---------------------------------------------------------------------------------------------

struct Describe;
impl ProblemVisitor for Describe {
    type Output = (String, Vec<f64>, f64);
    fn visit<P: TestProblem>(self, p: &P) -> Self::Output {
        (p.info().title.to_string(), p.x0(), p.info().t_end)
    }
}

/// `study::with_problem` reaches every catalogue problem, with the catalogue's parameters.
#[test]
fn with_problem_covers_the_catalogue() {
    for p in jetsde::study::all_problems() {
        let i = p.info();
        let (title, x0, t_end) = study::with_problem(i.name, Describe).unwrap();
        assert_eq!((title.as_str(), t_end), (i.title, i.t_end), "{}", i.name);
        assert!(!x0.is_empty());
    }
    assert!(matches!(study::with_problem("no-such-problem", Describe), Err(Error::Unknown { .. })));
}

fn jetsde() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_jetsde"))
}

/// `jetsde dt` on OU with EM end to end; then an independent fixed run at the recommended
/// step (another seed, 1000 paths) meets the target. Why that is a fair check: the selection
/// demands the CI upper end `ē + 1.96 SE ≤ E` on its own paths, so the true error is below E
/// with ≥ 97.5 % confidence; the independent mean then exceeds E with probability ≤ 2.5 % for
/// any seed (with the seeds fixed the outcome is deterministic). Measured margin: error
/// ≈ 9.1e-3 against E = 1e-2 with SE ≈ 2e-4 at 1000 paths, i.e. ~4 SE.
#[test]
fn dt_command_end_to_end_and_its_step_meets_the_target_on_new_paths() {
    let dir = std::env::temp_dir().join(format!("jetsde-dt-{}", std::process::id()));
    let out = jetsde()
        .args(["dt", "--problem", "ou", "--scheme", "em", "--tol", "1e-2", "--paths", "400", "--seed", "3", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let rows = read_csv(&dir.join("dt.csv"));
    assert_eq!(rows.len(), 1);
    let r = &rows[0];
    for c in ["scheme", "h_recommended", "error", "ci_high", "adaptive_tol", "drift_evals_fixed", "drift_evals_adaptive"] {
        assert!(r.contains_key(c), "dt.csv lacks {c}");
    }
    let f = |k: &str| r[k].parse::<f64>().unwrap();
    assert_eq!(r["scheme"], "em");
    assert!(f("ci_high") <= 1e-2 && f("error") < f("ci_high"));
    assert!(f("adaptive_tol") > 0.0 && f("drift_evals_adaptive") > 0.0);
    let n = r["steps"].parse::<u64>().unwrap();
    assert!((f("h_recommended") - 1.0 / n as f64).abs() < 1e-15);
    // The next coarser refinement count fails (the step is the largest that passes).
    let levels = read_csv(&dir.join("dt_levels.csv"));
    assert!(levels.iter().any(|l| l["meets"] == "false" && l["steps"].parse::<u64>().unwrap() < n));
    let svg = std::fs::read_to_string(dir.join("dt.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("recommended h") && svg.contains("target E"));
    let meta: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("meta.json")).unwrap()).unwrap();
    assert_eq!(meta["command"], "dt");

    let p = jetsde::study::problem("ou").unwrap();
    let mut sc = StrongConfig::new(vec![SchemeName::Em], vec![n, 2 * n], 1000, 12345);
    sc.bootstrap = 0;
    let st = p.strong(&sc, &Progress::hidden()).unwrap();
    let pt = &st.points[0];
    println!("independent run at n = {n}: error {:.4e} ± {:.1e}", pt.error, pt.se);
    assert!(pt.error <= 1e-2, "independent error {} at the recommended h", pt.error);

    // Bad input is an error, not a panic (jet scenes: tests/dt_scene.rs).
    let out = jetsde().args(["dt", "--scene", "x.toml", "--scheme", "sra3", "--tol", "1e-3", "--out"]).arg(&dir).output().unwrap();
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("x.toml"));
    let out = jetsde().args(["dt", "--problem", "ou", "--scheme", "em", "--tol", "-1", "--out"]).arg(&dir).output().unwrap();
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("--tol"));
    let out = jetsde().args(["dt", "--problem", "ou", "--scheme", "em", "--tol", "1e-3", "--observable", "x7", "--out"]).arg(&dir).output().unwrap();
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("components"));
}

/// `jetsde work-precision --adaptive` writes the fixed rows as before plus the adaptive rows,
/// the calibration and both figures.
#[test]
fn work_precision_adaptive_command() {
    let dir = std::env::temp_dir().join(format!("jetsde-wpa-{}", std::process::id()));
    let out = jetsde()
        .args(["work-precision", "--problem", "double-well", "--schemes", "sra1,em", "--steps", "16,64,256", "--paths", "60"])
        .args(["--timing-paths", "10", "--repeats", "3", "--adaptive", "--tols", "1e-2,1e-3,1e-4", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(read_csv(&dir.join("work_precision.csv")).len(), 6);
    let ad = read_csv(&dir.join("work_precision_adaptive.csv"));
    assert_eq!(ad.len(), 6);
    assert!(ad.iter().any(|r| r["scheme"] == "sra1" && r["estimator"] == "embedded"));
    assert!(ad.iter().any(|r| r["scheme"] == "em" && r["estimator"] == "doubling"));
    assert!(ad.iter().all(|r| r["seconds_median"].parse::<f64>().unwrap() > 0.0));
    assert_eq!(read_csv(&dir.join("calibration.csv")).len(), 2);
    for f in ["work_precision.svg", "work_precision_evals.svg"] {
        let svg = std::fs::read_to_string(dir.join(f)).unwrap();
        assert!(svg.contains("sra1 adaptive (embedded)") && svg.contains("sra1 fixed h"), "{f}");
    }
    let out = jetsde().args(["work-precision", "--problem", "ou", "--schemes", "em", "--tols", "1e-2", "--out"]).arg(&dir).output().unwrap();
    assert!(!out.status.success(), "--tols without --adaptive is refused");
}

// ---------------------------------------------------------------------------------------------
// Where adaptivity pays
// ---------------------------------------------------------------------------------------------

/// Drift evaluations a fixed-step run needs for error `e`, by log–log interpolation (or
/// extrapolation with the last segment's slope) of the fixed ladder.
fn fixed_cost_at(fixed: &[(f64, f64)], e: f64) -> f64 {
    // (evals, error) by increasing evals.
    let mut k = fixed.len() - 2;
    for i in 0..fixed.len() - 1 {
        if fixed[i + 1].1 <= e {
            k = i;
            break;
        }
    }
    let ((c0, e0), (c1, e1)) = (fixed[k], fixed[k + 1]);
    let slope = (e1 / e0).ln() / (c1 / c0).ln();
    c0 * (e / e0).powf(1.0 / slope)
}

/// On a fast transient (`dX = −X³ dt + 0.1 dW`, X₀ = 5: the drift rate falls from 75 to
/// ~0), adaptive SRA1 reaches a given error with fewer drift evaluations than fixed steps:
/// at tol = 10⁻⁴ and 10⁻⁵ the fixed ladder (same 200 paths, same reference) needs ≥ 1.4× the
/// adaptive cost for the adaptive run's error (measured ≈ 1.8–1.9×; the error's relative SE
/// ≈ 1 % moves the interpolated fixed cost by ≈ 0.5 %). On problems without a transient
/// (OU, the double well, GBM) fixed steps are cheaper — see the report; not a claim here.
#[test]
fn adaptive_needs_fewer_drift_evaluations_on_a_fast_transient() {
    let p = Cubic::new(5.0, 0.1);
    let mut cfg = AdaptiveWpConfig::new(vec![SchemeName::Sra1], vec![64, 128, 256, 512, 1024, 2048], vec![1e-3, 1e-4, 1e-5], 200, 1);
    cfg.timing_paths = 0;
    let r = adaptive_study(&p, &cfg, &Progress::hidden()).unwrap();
    let fixed: Vec<(f64, f64)> = r.fixed.iter().map(|f| (f.drift_evals as f64, f.error)).collect();
    for f in &r.fixed {
        println!("fixed n = {:5}: error {:.3e} ± {:.1e}, {} drift evals", f.steps, f.error, f.se, f.drift_evals);
    }
    for a in &r.adaptive {
        let need = fixed_cost_at(&fixed, a.ci_high);
        println!(
            "tol {:.0e}: error {:.3e} (CI upper {:.3e}), {:.0} drift evals; fixed needs {:.0} for that error: ratio {:.2}",
            a.tol, a.error, a.ci_high, a.drift_evals, need, need / a.drift_evals
        );
        if a.tol <= 1e-4 {
            assert!(need > 1.4 * a.drift_evals, "tol {}: fixed {} vs adaptive {}", a.tol, need, a.drift_evals);
        }
    }
}

/// Measurements for the record (not a claim): adaptive against fixed on catalogue problems.
/// `cargo test --release --test adaptive -- --ignored --nocapture`.
#[test]
#[ignore]
fn measure_adaptive_against_fixed_on_the_catalogue() {
    struct Show(AdaptiveWpConfig);
    impl ProblemVisitor for Show {
        type Output = ();
        fn visit<P: TestProblem>(self, p: &P) {
            let r = adaptive_study(p, &self.0, &Progress::hidden()).unwrap();
            println!("== {} ({})", r.problem.name, r.reference);
            for f in &r.fixed {
                println!("  fixed {:9} n = {:5}: error {:.3e} ± {:.1e}, {:>6} evals", f.scheme, f.steps, f.error, f.se, f.drift_evals);
            }
            for a in &r.adaptive {
                println!(
                    "  adapt {:9} {:9} tol {:.0e}: error {:.3e} ± {:.1e}, {:>8.0} evals, {:.1} % rejected",
                    a.scheme, a.estimator, a.tol, a.error, a.se, a.drift_evals, 100.0 * a.rejection_rate
                );
            }
            for c in &r.calibration {
                println!("  calibration {}: slope {:.3} [{:.3}, {:.3}]", c.scheme, c.order, c.ci_low, c.ci_high);
            }
        }
    }
    let tols = vec![1e-2, 1e-3, 1e-4, 1e-5];
    for (name, schemes) in [
        ("ou", vec![SchemeName::Em, SchemeName::Sra1]),
        ("double-well", vec![SchemeName::Sra1, SchemeName::Sra3]),
        ("gbm", vec![SchemeName::Platen15, SchemeName::Em]),
    ] {
        let mut c = AdaptiveWpConfig::new(schemes, vec![16, 64, 256, 1024], tols.clone(), 200, 1);
        c.timing_paths = 0;
        study::with_problem(name, Show(c)).unwrap();
    }
}

/// Issue 19, item 6: an output time off a plain tree's lattice ends the solve with a
/// `PathQuery` error that says the observer's output time was the cause and what to use
/// instead; the same request on a `BridgedTree` over the same tree is answered.
#[test]
fn off_lattice_output_time_names_the_observer() {
    let p = DoubleWell::standard();
    let spec = TreeSpec::for_step_counts(0.0, 1.0, &[16], 0).unwrap();
    let mut sch = scheme::build(&p, SchemeName::Em, "dw").unwrap();
    let mut ws = Workspace::for_model(&p);
    let mut tree = BrownianTree::new(spec, 4, &[0]).unwrap();
    let mut obs = SaveAt::new(vec![0.3, 1.0], 1);
    let mut x = p.x0();
    let e = solve(&p, sch.as_mut(), &mut tree, &mut ConstantStep::new(1.0 / 16.0), &mut obs, &mut ws, &mut x, 0.0, 1.0, SolveOptions::default()).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, Error::PathQuery { .. }) && msg.contains("output time 0.3") && msg.contains("BridgedTree"), "{msg}");
    let mut bt = BridgedTree::new(spec, 4, &[0]).unwrap();
    let mut obs = SaveAt::new(vec![0.3, 1.0], 1);
    let mut x = p.x0();
    solve(&p, sch.as_mut(), &mut bt, &mut ConstantStep::new(1.0 / 16.0), &mut obs, &mut ws, &mut x, 0.0, 1.0, SolveOptions::default()).unwrap();
}
