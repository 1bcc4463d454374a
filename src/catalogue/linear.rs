//! Linear SDEs `dX = (A X + f) dt + B dW` and their exact moments.
//!
//! The mean and covariance obey the ODEs `m' = A m + f`, `P' = A P + P Aᵀ + B Bᵀ`. They are
//! integrated here by classical RK4 with a step far below every time scale of `A` (the
//! error is `O((h‖A‖)⁴)`, below 1e-12 relative for the step rule used), which gives the
//! exact moments for any linear catalogue problem without a closed form per problem.

/// `dX = (A X + f) dt + B dW`, dense and row-major.
#[derive(Debug, Clone)]
pub struct LinearForm {
    /// State dimension.
    pub d: usize,
    /// Wiener components.
    pub m: usize,
    /// `A`, `d × d`.
    pub a: Vec<f64>,
    /// `f`, length `d`.
    pub f: Vec<f64>,
    /// `B`, `d × m`.
    pub b: Vec<f64>,
}

/// Mean and covariance of a Gaussian state.
#[derive(Debug, Clone)]
pub struct Moments {
    /// Mean, length `d`.
    pub mean: Vec<f64>,
    /// Covariance, `d × d` row-major.
    pub cov: Vec<f64>,
}

impl Moments {
    /// `E[x_i²]`.
    pub fn second(&self, i: usize) -> f64 {
        let d = self.mean.len();
        self.cov[i * d + i] + self.mean[i] * self.mean[i]
    }
}

impl LinearForm {
    fn norm_inf(&self) -> f64 {
        (0..self.d)
            .map(|i| (0..self.d).map(|j| self.a[i * self.d + j].abs()).sum::<f64>())
            .fold(0.0, f64::max)
    }

    fn rhs(&self, m: &[f64], p: &[f64], dm: &mut [f64], dp: &mut [f64]) {
        let d = self.d;
        for i in 0..d {
            let mut s = self.f[i];
            for k in 0..d {
                s += self.a[i * d + k] * m[k];
            }
            dm[i] = s;
        }
        for i in 0..d {
            for j in 0..d {
                let mut s = 0.0;
                for k in 0..d {
                    s += self.a[i * d + k] * p[k * d + j] + p[i * d + k] * self.a[j * d + k];
                }
                for q in 0..self.m {
                    s += self.b[i * self.m + q] * self.b[j * self.m + q];
                }
                dp[i * d + j] = s;
            }
        }
    }

    /// Exact mean and covariance at time `t` from a deterministic start `x0`.
    pub fn moments(&self, x0: &[f64], t: f64) -> Moments {
        let d = self.d;
        let n = ((t * self.norm_inf() * 400.0).ceil() as usize).clamp(4000, 4_000_000);
        let h = t / n as f64;
        let mut m = x0.to_vec();
        let mut p = vec![0.0; d * d];
        let (mut k1m, mut k2m, mut k3m, mut k4m) = (vec![0.0; d], vec![0.0; d], vec![0.0; d], vec![0.0; d]);
        let (mut k1p, mut k2p, mut k3p, mut k4p) =
            (vec![0.0; d * d], vec![0.0; d * d], vec![0.0; d * d], vec![0.0; d * d]);
        let mut tm = vec![0.0; d];
        let mut tp = vec![0.0; d * d];
        for _ in 0..n {
            self.rhs(&m, &p, &mut k1m, &mut k1p);
            for i in 0..d { tm[i] = m[i] + 0.5 * h * k1m[i]; }
            for i in 0..d * d { tp[i] = p[i] + 0.5 * h * k1p[i]; }
            self.rhs(&tm, &tp, &mut k2m, &mut k2p);
            for i in 0..d { tm[i] = m[i] + 0.5 * h * k2m[i]; }
            for i in 0..d * d { tp[i] = p[i] + 0.5 * h * k2p[i]; }
            self.rhs(&tm, &tp, &mut k3m, &mut k3p);
            for i in 0..d { tm[i] = m[i] + h * k3m[i]; }
            for i in 0..d * d { tp[i] = p[i] + h * k3p[i]; }
            self.rhs(&tm, &tp, &mut k4m, &mut k4p);
            for i in 0..d {
                m[i] += h / 6.0 * (k1m[i] + 2.0 * k2m[i] + 2.0 * k3m[i] + k4m[i]);
            }
            for i in 0..d * d {
                p[i] += h / 6.0 * (k1p[i] + 2.0 * k2p[i] + 2.0 * k3p[i] + k4p[i]);
            }
        }
        Moments { mean: m, cov: p }
    }
}
