//! BAOAB-J's kinetic split of the jet ([`KineticSplit`]) and its exact flows: the Maxwell
//! exponential stress update and the drag flow.

use super::*;

/// The Maxwell stress after a time `s` under a strain increment `Δε` at constant strain rate
/// (`ln l` linear in time), `σ̇ = G ε̇ − σ/τ`, `ε̇ = Δε/s`:
/// `σ(s) = e^{−s/τ} σ + G Δε φ₁(−s/τ)`, `φ₁(z) = (e^z − 1)/z` (by `expm1`, accurate for
/// small `|z|`). Exact when `ln l` is linear in time, L-stable, and in the Newtonian limit
/// `τ ≪ s` it gives the viscous stress `μ Δε/s` (methods.md §1.11).
pub fn maxwell_exponential(sigma: f64, d_eps: f64, s: f64, g: f64, tau: f64) -> f64 {
    let z = -s / tau;
    let phi1 = if z == 0.0 { 1.0 } else { z.exp_m1() / z };
    z.exp() * sigma + g * d_eps * phi1
}

/// The exact flow of the drag along a fixed tangent, `u̇ = −Γ|u|^{0.19}u` (odd law) or
/// `u̇ = −Γ|u|^{1.19}` (JETSPIN's even law), from `u₀` over a time `s`:
/// `u(s) = sgn(u₀)(|u₀|^{−0.19} + 0.19 Γ s)^{−1/0.19}`, and `u₀ = 0` stays 0 (methods.md
/// §1.11). It preserves the sign and contracts, and needs no derivative of `|u|^{0.19}`. The
/// even law is the same for `u₀ > 0`; for `u₀ < 0` it *accelerates* backwards,
/// `|u|(s) = (|u₀|^{−0.19} − 0.19 Γ s)^{−1/0.19}`, which blows up at
/// `s* = |u₀|^{−0.19}/(0.19Γ)`: beyond it the answer is `−∞` (the runner then stops on the
/// non-finite state).
pub fn drag_flow_speed(u0: f64, gamma: f64, s: f64, law: DragLaw) -> f64 {
    const P: f64 = 0.19;
    if u0 == 0.0 {
        return 0.0;
    }
    let w = u0.abs().powf(-P);
    let grow = law == DragLaw::EvenLegacy && u0 < 0.0;
    let b = if grow { w - P * gamma * s } else { w + P * gamma * s };
    if !(b > 0.0) {
        return f64::NEG_INFINITY;
    }
    u0.signum() * b.powf(-1.0 / P)
}

/// BAOAB-J's split of the jet (methods.md §1.11), for the generic `baoab-j` scheme:
///
/// * **B** (`conservative`): the accelerations of gravity, field, Coulomb, viscoelastic stress
///   and surface tension — everything but drag and lift, which are the only `v`-dependent
///   forces — from the model's own drift (`JetModel::drift_with`); zero in the position and
///   stress rows.
/// * **A** (`advect`): `r_k += s v_k` for free beads, the nozzle point moved to `t + s`; then
///   every free element's stress by [`maxwell_exponential`] with `Δε_k = ln(l_k^{new}/l_k^{old})`,
///   less `s (u_model − u_path)·t/l` at the midpoint where the drift's `l̇` gives the upstream
///   end another velocity than its motion (the nozzle point's `v_s` x̂ and JETSPIN offset, a
///   frozen bead's kept impact velocity). Frozen beads do not move and their stresses stay
///   (model.md §4.5).
/// * **D** (`dissipate`), positions frozen: the exact drag flow [`drag_flow_speed`] along
///   each `t_k` (`v ← v + (u(s) − u₀) t_k`, `Γ = c_D l_k^{0.905}/m_k`), and the lift by one
///   explicit midpoint step, composed as drag(s/2)·lift(s)·drag(s/2). The nozzle point, the
///   only explicit time dependence of D (segment 1's tangent, bead 1's curvature), is taken
///   at the midpoint `t + s/2`: BAOAB-J's two D(h/2) then sit at `t + h/4` and `t + 3h/4`,
///   symmetric about the time `t + h/2` of the frozen positions, so the offsets cancel to the
///   splitting's second order.
///
/// The three generators add up to the drift (checked in tests/imex.rs). The noise acts on
/// velocities only. **Imposed stretch**: no force acts, so B and D are empty and A is the
/// exact prescribed motion — the flow of `ṙ = v`, `v̇ = ε̇²(r − r₀)` (nozzle point at rest),
/// `r ← r cosh ε̇s + v sinh(ε̇s)/ε̇`, `v ← r ε̇ sinh ε̇s + v cosh ε̇s` — followed by the same
/// exponential stress update: BAOAB-J is then exact for the Maxwell element up to round-off
/// (the one case where A changes velocities). Kelvin–Voigt has no split ([`Sde::kinetic`]
/// gives `None`).
impl KineticSplit for JetModel {
    fn conservative(&self, t: f64, x: &[f64], out: &mut [f64]) {
        let n = self.n();
        if self.stretch.is_some() {
            out.fill(0.0);
            return;
        }
        self.drift_with(t, x, out, TermMask::CONSERVATIVE);
        out[..3 * n].fill(0.0);
        out[6 * n..7 * n].fill(0.0);
    }

    fn advect(&self, t: f64, s: f64, x: &mut [f64]) {
        let n = self.n();
        let (g, tau) = (self.material.elastic_modulus, self.derived.tau);
        let maxwell = self.terms.stress_law() == Some(StressModel::Maxwell);
        let (p_old, p_new) = (self.nozzle.position(t), self.nozzle.position(t + s));
        if let Some(e) = self.stretch {
            let (ch, sh) = ((e * s).cosh(), (e * s).sinh());
            let sh_e = if e != 0.0 { sh / e } else { s };
            for k in 1..=n {
                let (o, ov) = (3 * (k - 1), 3 * n + 3 * (k - 1));
                let (rel, v) = (Self::r(x, k) - p_old, Self::v(x, n, k));
                let (rn, vn) = (rel * ch + v * sh_e, rel * (e * sh) + v * ch);
                let r_new = p_new + rn;
                for c in 0..3 {
                    x[o + c] = r_new[c];
                    x[ov + c] = vn[c];
                }
                if maxwell {
                    let i = 6 * n + k - 1;
                    x[i] = maxwell_exponential(x[i], (rn.norm() / rel.norm()).ln(), s, g, tau);
                }
            }
            return;
        }
        // Bead by bead from the nozzle: each element needs its upstream end before and after,
        // and the velocity the drift's `l̇` gives that end (`up_model`) next to the one its path
        // has (`up_path`). They differ for the nozzle point (its `v_s` along x and JETSPIN's
        // offset) and for a frozen bead (the model keeps its impact velocity in `l̇`, but it
        // does not move). Then `l̇/l = d ln l/dt − (up_model − up_path)·t/l`, and the strain
        // increment is `ln(l_new/l_old)` minus that term's integral by the midpoint rule
        // (second order, like the splitting), so A's generator is the drift's stress rate.
        let (mut prev_old, mut prev_new) = (p_old, p_new);
        let mut prev_mid = self.nozzle.position(t + 0.5 * s);
        let (mut up_model, mut up_path) = (self.nozzle.velocity(t), self.nozzle.path_velocity(t));
        for k in 1..=n {
            let o = 3 * (k - 1);
            let old = Self::r(x, k);
            let v = Self::v(x, n, k);
            let frozen = self.beads.frozen[k - 1];
            let new = if frozen { old } else { old + v * s };
            if !frozen {
                for c in 0..3 {
                    x[o + c] = new[c];
                }
                if maxwell {
                    let i = 6 * n + k - 1;
                    let mut d_eps = ((new - prev_new).norm() / (old - prev_old).norm()).ln();
                    let slip = up_model - up_path;
                    if slip != V3::zeros() {
                        let e = (old + new) * 0.5 - prev_mid;
                        d_eps -= s * slip.dot(&e) / e.norm_squared();
                    }
                    x[i] = maxwell_exponential(x[i], d_eps, s, g, tau);
                }
            }
            prev_mid = (old + new) * 0.5;
            (up_model, up_path) = (v, if frozen { V3::zeros() } else { v });
            prev_old = old;
            prev_new = new;
        }
    }

    fn dissipate(&self, t: f64, s: f64, x: &mut [f64]) {
        let (drag, lift) = (self.terms.drag.is_some(), self.terms.lift.is_some());
        if self.stretch.is_some() || !(drag || lift) {
            return;
        }
        let tm = t + 0.5 * s;
        match (drag, lift) {
            (true, false) => self.drag_flow(tm, s, x),
            (false, _) => self.lift_midpoint(tm, s, x),
            (true, true) => {
                self.drag_flow(tm, 0.5 * s, x);
                self.lift_midpoint(tm, s, x);
                self.drag_flow(tm, 0.5 * s, x);
            }
        }
    }
}

impl JetModel {
    /// The exact drag flow over `s` for every free bead, geometry from `x` with the nozzle
    /// point at `t` (positions do not move, so the beads are independent).
    fn drag_flow(&self, t: f64, s: f64, x: &mut [f64]) {
        let n = self.n();
        let r0 = self.nozzle.position(t);
        let flow = V3::new(self.air.map_or(0.0, |a| a.velocity), 0.0, 0.0);
        for k in 1..=n {
            if self.beads.frozen[k - 1] {
                continue;
            }
            let rp = if k == 1 { r0 } else { Self::r(x, k - 1) };
            let e = Self::r(x, k) - rp;
            let l = e.norm();
            let tk = e / l;
            let v = Self::v(x, n, k);
            let u0 = (v - flow).dot(&tk);
            // Per unit mass: the drift's force `c_D l^0.905 |u|^0.19 u` divided by m_k.
            let gamma = self.derived.drag_coefficient * l.powf(0.905) / self.beads.mass[k - 1];
            let dv = tk * (drag_flow_speed(u0, gamma, s, self.conventions.drag) - u0);
            let o = 3 * n + 3 * (k - 1);
            for c in 0..3 {
                x[o + c] += dv[c];
            }
        }
    }

    /// One explicit midpoint step of the lift alone over `s` (nozzle point at `t`).
    fn lift_midpoint(&self, t: f64, s: f64, x: &mut [f64]) {
        let n = self.n();
        let d = 7 * n;
        let mut buf = self.split.lock().unwrap_or_else(|p| p.into_inner());
        grow_to(&mut buf, 2 * d, 0.0); // only grows if the bead set grew without rebuild_noise
        let (xh, a) = buf.split_at_mut(d);
        let a = &mut a[..d];
        self.drift_with(t, x, a, TermMask::LIFT);
        xh.copy_from_slice(x);
        for i in 3 * n..6 * n {
            xh[i] += 0.5 * s * a[i];
        }
        self.drift_with(t, xh, a, TermMask::LIFT);
        for i in 3 * n..6 * n {
            x[i] += s * a[i];
        }
    }
}
