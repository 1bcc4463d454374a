//! Exact identities of the schemes (design.md "exact identities").

use jetsde::catalogue::{TestProblem, dumbbell::Dumbbell, kubo::Kubo, maxwell::Maxwell, ou::Ou, tilted::TiltedDrag};
use jetsde::study::Problem;
use jetsde::scheme::{self, SchemeName};
use jetsde::sde::{ConstantNoise, NoiseGroups, Sde};

/// Milstein's correction vanishes for additive noise: byte-identical to EM.
#[test]
fn milstein_is_em_for_additive_noise() {
    let probs: Vec<Box<dyn Problem>> = vec![Box::new(Ou::standard()), Box::new(Dumbbell::standard()), Box::new(TiltedDrag::three_beads())];
    for p in probs {
        for traj in 0..5 {
            let (a, _) = p.run_one(SchemeName::Em, 50, 11, traj).unwrap();
            let (b, _) = p.run_one(SchemeName::Milstein, 50, 11, traj).unwrap();
            assert_eq!(a, b, "{}", p.info().name);
        }
    }
    // ... and it is not EM for multiplicative noise.
    let g = jetsde::study::problem("gbm").unwrap();
    let (a, _) = g.run_one(SchemeName::Em, 50, 11, 0).unwrap();
    let (b, _) = g.run_one(SchemeName::Milstein, 50, 11, 0).unwrap();
    assert_ne!(a, b);
}

/// With zero noise each scheme is its deterministic Runge–Kutta method: on `x' = λx` the
/// stability polynomials `1 + x` (EM, Milstein), `1 + x + x²/2` (Platen, SRA1, Heun) and
/// `1 + x + x²/2 + x³/6` (SRA3), whatever the seed. Tolerance 1e-13 relative: 40 steps of
/// round-off.
#[test]
fn zero_noise_gives_the_deterministic_method() {
    let p = Ou::new("ou-quiet", -1.5, 0.0, 1.0, 1.0);
    let n = 40u64;
    let x = -1.5 / n as f64;
    for s in SchemeName::ALL {
        let poly = match s.meta().ode_order as u32 {
            1 => 1.0 + x,
            2 => 1.0 + x + x * x / 2.0,
            3 => 1.0 + x + x * x / 2.0 + x * x * x / 6.0,
            _ => unreachable!(),
        };
        let want = poly.powi(n as i32);
        for seed in [1, 2] {
            let (got, _) = p.run_one(s, n, seed, 0).unwrap();
            assert!(((got[0] - want) / want).abs() < 1e-13, "{s}: {} vs {want}", got[0]);
        }
    }
}

/// With no Wiener components Platen 1.5 is Heun's method (one zero group at `t + h`).
#[test]
fn platen_without_noise_is_heun() {
    let p = Maxwell::oscillatory();
    let (a, _) = p.run_one(SchemeName::Platen15, 100, 1, 0).unwrap();
    let (b, _) = p.run_one(SchemeName::HeunWeak2, 100, 1, 0).unwrap();
    assert!(((a[0] - b[0]) / b[0]).abs() < 1e-13, "{} vs {}", a[0], b[0]);
}

/// Wrapper hiding a model's noise groups, to run Platen in its naive form.
struct Naive<P>(P);
impl<P: Sde> Sde for Naive<P> {
    type Diffusion = P::Diffusion;
    fn dim(&self) -> usize {
        self.0.dim()
    }
    fn drift(&self, t: f64, x: &[f64], out: &mut [f64]) {
        self.0.drift(t, x, out)
    }
    fn diffusion(&self) -> &P::Diffusion {
        self.0.diffusion()
    }
}

fn platen_step<M: Sde<Diffusion = ConstantNoise> + 'static>(m: &M, h: f64, x0: &[f64], dw: &[f64], dz: &[f64]) -> Vec<f64> {
    let mut s = scheme::build(m, SchemeName::Platen15, "x").unwrap();
    let mut x = x0.to_vec();
    s.step(m, 0.0, h, &mut x, dw, dz);
    x
}

fn increments(m: usize, h: f64) -> (Vec<f64>, Vec<f64>) {
    let xi: Vec<f64> = (0..m).map(|j| ((j as f64 * 1.7).sin() + 0.3) * 1.1).collect();
    let eta: Vec<f64> = (0..m).map(|j| (j as f64 * 2.3).cos()).collect();
    let dw = xi.iter().map(|v| h.sqrt() * v).collect();
    let dz = xi.iter().zip(&eta).map(|(a, b)| h.powf(1.5) * (a / 2.0 + b / 12f64.sqrt())).collect();
    (dw, dz)
}

/// Grouped Platen ≡ naive Platen. On the linear three-bead tilted drag both forms give the
/// same affine map, so they agree to round-off (1e-12 relative to the state).
#[test]
fn grouped_platen_equals_naive_on_linear_beads() {
    let p = TiltedDrag::three_beads();
    assert!(p.noise_groups().is_some());
    let x0 = p.x0();
    for h in [0.1, 0.01] {
        let (dw, dz) = increments(6, h);
        let g = platen_step(&p, h, &x0, &dw, &dz);
        let n = platen_step(&Naive(p.clone()), h, &x0, &dw, &dz);
        for (a, b) in g.iter().zip(&n) {
            assert!((a - b).abs() < 1e-12 * (1.0 + b.abs()), "{a} vs {b}");
        }
    }
}

/// A nonlinear bead chain with the jet's structure: per-bead drag `−c|u|^{0.19}u t_k`
/// along a tilted tangent (couples a bead's x and y velocities), neighbour springs, noise on
/// the velocities grouped by axis. Cross-bead mixed second derivatives vanish, so grouped
/// and naive Platen agree to O(h^{5/2}) per step (methods.md §1.4.4).
#[derive(Clone)]
struct DragChain {
    tangents: Vec<(f64, f64)>,
    noise: ConstantNoise,
    groups: NoiseGroups,
}

impl DragChain {
    fn new() -> Self {
        let th = [0.6f64, 1.1, -0.4];
        let n = th.len();
        let rows: Vec<usize> = (0..2 * n).map(|j| 2 * n + j).collect();
        DragChain {
            tangents: th.iter().map(|t| (t.cos(), t.sin())).collect(),
            noise: ConstantNoise::on_components(&rows, &vec![0.8; 2 * n]),
            groups: NoiseGroups { groups: (0..2).map(|g| (0..n).map(|k| 2 * k + g).collect()).collect() },
        }
    }
}

impl Sde for DragChain {
    type Diffusion = ConstantNoise;
    fn dim(&self) -> usize {
        12
    }
    fn drift(&self, _t: f64, x: &[f64], out: &mut [f64]) {
        let (r, v) = x.split_at(6);
        for k in 0..3 {
            let (tx, ty) = self.tangents[k];
            // Flow offset keeps u away from the kink at 0.
            let u = tx * v[2 * k] + ty * v[2 * k + 1] - 3.0;
            let drag = -2.0 * u.abs().powf(0.19) * u;
            for g in 0..2 {
                let mut f = drag * [tx, ty][g] - r[2 * k + g];
                if k > 0 {
                    f += r[2 * (k - 1) + g] - r[2 * k + g];
                }
                out[6 + 2 * k + g] = f;
                out[2 * k + g] = v[2 * k + g];
            }
        }
    }
    fn diffusion(&self) -> &ConstantNoise {
        &self.noise
    }
    fn noise_groups(&self) -> Option<&NoiseGroups> {
        Some(&self.groups)
    }
}

#[test]
fn grouped_platen_matches_naive_to_order_five_halves() {
    let p = DragChain::new();
    let x0 = vec![0.1, 0.2, 0.3, 0.1, -0.2, 0.0, 0.5, -0.3, 0.2, 0.4, -0.1, 0.6];
    let mut diffs = Vec::new();
    for h in [1e-2, 5e-3, 2.5e-3, 1.25e-3] {
        let (dw, dz) = increments(6, h);
        let g = platen_step(&p, h, &x0, &dw, &dz);
        let n = platen_step(&Naive(p.clone()), h, &x0, &dw, &dz);
        let d = g.iter().zip(&n).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
        assert!(d > 0.0, "nonlinear: the forms must differ at some order");
        diffs.push(d);
    }
    // Local slopes of the difference; O(h^{5/2}) means ≈ 2.5 (band ±0.3 for the next terms).
    for w in diffs.windows(2) {
        let slope = (w[0] / w[1]).log2();
        assert!((2.2..=2.8).contains(&slope), "difference slope {slope} (diffs {diffs:?})");
    }
}

/// EM on the Kubo oscillator has the exact per-step norm factor
/// `|X_{n+1}|² = |X_n|² [(1 − σ²h/2)² + (ωh + σΔW)²]` (methods.md T4), pathwise.
#[test]
fn em_kubo_norm_factor() {
    let p = Kubo::standard();
    let mut s = scheme::build(&p, SchemeName::Em, "kubo").unwrap();
    let h = 0.01;
    let mut x = vec![0.6, -0.8];
    for k in 0..200 {
        let dw = [0.1 * ((k as f64) * 0.37).sin()];
        let before = x[0] * x[0] + x[1] * x[1];
        s.step(&p, 0.0, h, &mut x, &dw, &[]);
        let after = x[0] * x[0] + x[1] * x[1];
        let factor = (1.0 - p.sigma * p.sigma * h / 2.0).powi(2) + (p.omega * h + p.sigma * dw[0]).powi(2);
        assert!((after - before * factor).abs() < 1e-14 * after, "step {k}");
    }
}
