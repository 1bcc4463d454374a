//! What a jet run records, as the observer role of the one time loop
//! ([`crate::solve::solve_events`]): the time series, the first hit (paper Table 2), the
//! collector's impacts, the late-window observables (Table 3, profiles, density, deposition,
//! fibre radius) and snapshots. Fixed and adaptive runs write the same files.
//!
//! **When it samples.** On fixed steps everything is counted in steps, as JETSPIN does: a
//! series row every `round(print_every/Δt)` steps, a late sample every
//! `round(sample_every_s/Δt)` steps, a snapshot every `round(every_s/Δt)` steps. On adaptive
//! steps the same quantities are taken at the same *times*:
//!
//! - series rows and snapshots at `k·print_every` and `k·every_s`, which the loop steps
//!   onto ([`Observer::next_time`]): the state there is the scheme's, on the same Brownian
//!   path (the exact bridge answers the shortened step). They are sparse (1e-4 s, ms), so
//!   the cuts cost little.
//! - late-window samples at `k·sample_every_s` (1e-6 s for the paper's scenes, far below an
//!   adaptive step), by **interpolation inside the accepted step** from its two ends
//!   ([`interpolate`]): positions by the cubic Hermite interpolant of `(r, v)` — the one the
//!   events use to locate contacts — and velocities and stresses linearly; frozen beads stay
//!   where they are. Cutting every step at 1e-6 s would undo the adaptivity. The interpolant
//!   is not the conditional mean of the path between the ends (the noise enters through the
//!   velocities), but the late statistics are time averages of positions over 0.1–0.5 s, and
//!   its error (`O(h²)` in the positions for the smooth part, `O(h^{3/2})` from the noise
//!   through `v`) is below the discretisation error of the step itself; the test in
//!   `tests/adaptive_jet.rs` compares the window statistics of adaptive and fixed runs on the
//!   same trees. A sample time that is a step end is sampled after that step's events, as on
//!   fixed steps. Adaptive runs need `sample_every_s` (a run without it samples every
//!   *fixed* step, which on an adaptive mesh would weight the statistics by the step sizes).

use std::path::{Path, PathBuf};

use super::events::StepEvents;
use super::model::JetModel;
use super::observables::{Impacts, Late, OutputsTable};
use crate::error::{Error, Result};
use crate::observe::Observer;
use crate::output::{CsvOut, num};

/// Time-series columns.
pub const SERIES_HEADER: &[&str] = &[
    "t", "n", "x_lead", "y_lead", "z_lead", "yz", "speed_lead", "lambda", "tortuosity", "theta_paper_deg", "theta_full_deg",
    "lambda_mean", "vn_mean", "vc_mean", "rc_mean", "removed", "stress_lead_pa",
];

/// The first contact with the collector (paper Table 2).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct FirstHit {
    /// Contact time of the **leading bead** (the jet's tip, JETSPIN's first bead `i0`),
    /// located inside the step (s): model.md §4.12 defines t_first, v_jet and Λ by that bead.
    /// When the tip is curled back, another bead can touch the collector earlier (it freezes
    /// there, model.md §4.7); that earlier time is [`t_any`](Self::t_any). In the paper's case
    /// II about two trajectories in three do so, 0.05–0.1 ms before their tip arrives and at
    /// ~0.8 m/s more speed, so the two definitions differ by far more than the paper's bars.
    pub t_first: f64,
    /// The first contact of any bead with the collector (s), `≤ t_first`.
    pub t_any: f64,
    /// Impact speed |v| of the first bead (m/s), its velocity at the end of the contact step
    /// (JETSPIN stores the velocity after the step as the impact velocity, model.md §4.5).
    pub v_jet: f64,
    /// Its x component (normal to the collector) (m/s).
    pub v_jet_x: f64,
    /// Jet length λ at the end of the contact step (m).
    pub lambda: f64,
    /// Tortuosity Λ = λ / |r_first| at the end of the contact step.
    pub tortuosity: f64,
    /// Impact point (y, z) (m).
    pub y: f64,
    /// Impact point z (m).
    pub z: f64,
}

/// Observables of the current state.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Snapshot {
    /// Time (s).
    pub t: f64,
    /// Jet beads (frozen and pending included, nozzle excluded): JETSPIN's `n`.
    pub n: usize,
    /// Leading bead position (m).
    pub lead: [f64; 3],
    /// Leading bead speed (m/s).
    pub lead_speed: f64,
    /// Stress σ of the leading bead's element (Pa): JETSPIN's `st`.
    pub lead_stress: f64,
    /// Distance of the leading bead from the x axis (m): JETSPIN's `yz`.
    pub yz: f64,
    /// Jet length λ = Σ |r_k − r_{k−1}| from the leading bead to the nozzle point (m).
    pub lambda: f64,
    /// Tortuosity Λ = λ / |r_lead|.
    pub tortuosity: f64,
    /// Θ as the paper's formula writes it, `atan(yz/|x|)` (degrees): the half angle.
    pub theta_paper_deg: f64,
    /// The full cone aperture `2 atan(yz/|x|)` (degrees): JETSPIN's `angl`, the paper's
    /// Table 3 values.
    pub theta_full_deg: f64,
}

/// Observables of `x` at `t`.
pub fn snapshot(model: &JetModel, x: &[f64], t: f64) -> Snapshot {
    let n = model.n();
    let r0 = model.nozzle.position(t);
    let lead = JetModel::r(x, n);
    let mut lambda = 0.0;
    let mut prev = r0;
    for k in 1..=n {
        let r = JetModel::r(x, k);
        lambda += (r - prev).norm();
        prev = r;
    }
    let yz = (lead.y * lead.y + lead.z * lead.z).sqrt();
    let half = (yz / lead.x.abs()).atan().to_degrees();
    Snapshot {
        t,
        n: n + model.pending.is_some() as usize,
        lead: [lead.x, lead.y, lead.z],
        lead_speed: JetModel::v(x, n, n).norm(),
        lead_stress: x[6 * n + n - 1],
        yz,
        lambda,
        tortuosity: lambda / lead.norm(),
        theta_paper_deg: half,
        theta_full_deg: 2.0 * half,
    }
}

/// A per-step check for [`super::run::run_guarded`]: `(model, t0, t1, x0, x1)` after each step from `x0`
/// at `t0` to `x1` at `t1`, before the finiteness check and the events (so `x0`, `x1` and the
/// model share one bead set); an error stops the run with that error.
pub type StepCheck<'a> = dyn FnMut(&JetModel, f64, f64, &[f64], &[f64]) -> Result<()> + Send + 'a;

/// How the observer counts: in steps of a fixed `dt`, or in time on an adaptive mesh.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Sampling {
    /// Fixed steps of `dt` (s).
    Fixed(f64),
    /// Adaptive steps.
    Adaptive,
}

/// The jet's observers of one run (module docs).
pub struct JetRecorder<'a, 'c> {
    sampling: Sampling,
    steps: u64,
    started: bool,
    t: f64,
    h_range: (f64, f64),
    series: Option<CsvOut>,
    print_every: f64,
    print_every_steps: u64,
    /// Index `k` of the next print time `k·print_every` (adaptive runs).
    print_next: u64,
    acc_lambda: f64,
    acc_vn: f64,
    acc_n: u64,
    acc_vc: f64,
    acc_rc: f64,
    removed: u64,
    last_vn: f64,
    impacts: Option<Impacts>,
    /// The late-window accumulators, if the run has a late window.
    pub late: Option<Late>,
    late_every_s: f64,
    late_next: u64,
    snap_dir: Option<PathBuf>,
    snap_every: u64,
    snap_every_s: f64,
    snap_next: u64,
    frame: u64,
    first_contact: Option<f64>,
    /// The first hit, once it happened.
    pub first_hit: Option<FirstHit>,
    phase: f64,
    on_hit: &'a (dyn Fn(&FirstHit, f64) -> Result<()> + Sync),
    progress: &'a (dyn Fn(f64) + Sync),
    check: Option<&'a mut StepCheck<'c>>,
    scratch: Vec<f64>,
}

/// Where and what a [`JetRecorder`] writes.
pub struct RecorderFiles<'a> {
    /// The time series ([`SERIES_HEADER`]), if any.
    pub series: Option<PathBuf>,
    /// The impacts file, if any.
    pub impacts: Option<PathBuf>,
    /// Snapshot frames go into this directory, if any.
    pub snapshots: Option<PathBuf>,
    /// Series interval (s).
    pub print_every: f64,
    /// The scene's `[outputs]`.
    pub outputs: &'a OutputsTable,
    /// Whether the run has a late window (a run to an end time with late observables).
    pub late: bool,
}

impl<'a, 'c> JetRecorder<'a, 'c> {
    /// The recorder of a run sampled by `sampling`; `phase` is the nozzle phase reported with
    /// the first hit to `on_hit`; `progress` gets the time at every series interval; `check`
    /// runs after every step ([`StepCheck`]). Errors: a file that cannot be created, an
    /// adaptive run with a late window but no `sample_every_s`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        model: &JetModel,
        sampling: Sampling,
        files: RecorderFiles<'_>,
        phase: f64,
        on_hit: &'a (dyn Fn(&FirstHit, f64) -> Result<()> + Sync),
        progress: &'a (dyn Fn(f64) + Sync),
        check: Option<&'a mut StepCheck<'c>>,
    ) -> Result<Self> {
        let dt = match sampling {
            Sampling::Fixed(dt) => dt,
            Sampling::Adaptive => f64::NAN,
        };
        let o = files.outputs;
        let late_every_s = o.sample_every_s.unwrap_or(f64::NAN);
        if files.late && sampling == Sampling::Adaptive && o.sample_every_s.is_none() {
            return Err(Error::invalid(
                "outputs.sample_every_s",
                "missing",
                "an adaptive run samples the late window at fixed times; give the interval (e.g. 1e-6, the paper's), or use fixed steps (which sample every step by default)",
            ));
        }
        let snap_every_s = o.snapshots.as_ref().map_or(f64::NAN, |s| s.every_s);
        let snap_dir = match (&files.snapshots, &o.snapshots) {
            (Some(d), Some(_)) => {
                std::fs::create_dir_all(d).map_err(|e| Error::io(d, e))?;
                Some(d.clone())
            }
            _ => None,
        };
        Ok(JetRecorder {
            sampling,
            steps: 0,
            started: false,
            t: 0.0,
            h_range: (f64::INFINITY, 0.0),
            series: files.series.map(|f| CsvOut::create(f, SERIES_HEADER)).transpose()?,
            print_every: files.print_every,
            print_every_steps: ((files.print_every / dt).round() as u64).max(1),
            print_next: 1,
            acc_lambda: 0.0,
            acc_vn: 0.0,
            acc_n: 0,
            acc_vc: 0.0,
            acc_rc: 0.0,
            removed: 0,
            last_vn: model.material.nozzle_velocity.abs(),
            impacts: files.impacts.map(|f| Impacts::create(&f)).transpose()?,
            late: files.late.then(|| Late::new(o, if dt.is_nan() { late_every_s } else { dt })),
            late_every_s,
            late_next: 1,
            snap_every: ((snap_every_s / dt).round() as u64).max(1),
            snap_dir,
            snap_every_s,
            snap_next: 1,
            frame: 0,
            first_contact: None,
            first_hit: None,
            phase,
            on_hit,
            progress,
            check,
            scratch: Vec::new(),
        })
    }

    /// Time of the last observation (s).
    pub fn t(&self) -> f64 {
        self.t
    }

    /// Smallest and largest accepted step (s).
    pub fn h_range(&self) -> (f64, f64) {
        self.h_range
    }

    /// The run ended without an error: the series and the impacts are complete (renamed from
    /// `.partial`; a run that stops with an error leaves them under that name).
    pub fn finish_files(&mut self) -> Result<()> {
        if let Some(s) = self.series.take() {
            s.finish()?;
        }
        if let Some(i) = self.impacts.take() {
            i.finish()?;
        }
        Ok(())
    }

    fn write_frame(&mut self, model: &JetModel, x: &[f64], t: f64) -> Result<()> {
        if let Some(d) = &self.snap_dir {
            write_frame(d, self.frame, model, x, t)?;
            self.frame += 1;
        }
        Ok(())
    }
}

impl Observer<JetModel, StepEvents> for JetRecorder<'_, '_> {
    fn next_time(&self) -> Option<f64> {
        if self.sampling != Sampling::Adaptive {
            return None;
        }
        let print = self.series.as_ref().map(|_| self.print_next as f64 * self.print_every);
        let snap = self.snap_dir.as_ref().map(|_| self.snap_next as f64 * self.snap_every_s);
        match (print, snap) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    fn wants_steps(&self) -> bool {
        self.check.is_some() || (self.sampling == Sampling::Adaptive && self.late.is_some())
    }

    fn step(&mut self, model: &JetModel, t0: f64, t1: f64, x0: &[f64], x1: &[f64]) -> Result<()> {
        if let Some(c) = self.check.as_mut() {
            c(model, t0, t1, x0, x1)?;
        }
        if self.sampling == Sampling::Adaptive {
            if let Some(l) = self.late.as_mut() {
                let tf = self.first_hit.map(|f| f.t_first);
                // Sample times strictly inside the step; one at its end is sampled after the
                // step's events (observe), as on fixed steps.
                loop {
                    let ts = self.late_next as f64 * self.late_every_s;
                    if ts >= t1 * (1.0 - 1e-12) {
                        break;
                    }
                    if ts > t0 && l.open(ts, tf) {
                        interpolate(model, t0, t1, x0, x1, ts, &mut self.scratch);
                        l.obs.sample(model, &self.scratch, ts);
                    }
                    self.late_next += 1;
                }
            }
        }
        Ok(())
    }

    fn observe(&mut self, model: &JetModel, t: f64, x: &[f64], rec: &StepEvents) -> Result<()> {
        if !self.started {
            self.started = true;
            self.t = t;
            if let Some(s) = self.series.as_mut() {
                write_row(s, &snapshot(model, x, t), f64::NAN, f64::NAN, f64::NAN, f64::NAN, 0)?;
            }
            return self.write_frame(model, x, t);
        }
        let h = t - self.t;
        self.h_range = (self.h_range.0.min(h), self.h_range.1.max(h));
        self.t = t;
        if let Some(v) = rec.inserted {
            self.last_vn = v;
        }
        if let Some((v, r)) = rec.removed {
            self.acc_vc += v;
            self.acc_rc += r;
            self.removed += 1;
        }
        self.steps += 1;
        let steps = self.steps;
        if self.first_contact.is_none() {
            self.first_contact = rec.contacts.first().map(|c| c.1);
        }
        if self.first_hit.is_none() {
            if let Some(&(_, tc, p, v)) = rec.lead_contact() {
                let s = snapshot(model, x, t);
                let speed = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                let f = FirstHit { t_first: tc, t_any: self.first_contact.unwrap_or(tc), v_jet: speed, v_jet_x: v[0], lambda: s.lambda, tortuosity: s.tortuosity, y: p[1], z: p[2] };
                self.first_hit = Some(f);
                (self.on_hit)(&f, self.phase)?;
            }
        }
        if let Some(w) = self.impacts.as_mut() {
            for &(id, tc, p, v) in &rec.contacts {
                w.contact(tc, id, Some(id) == rec.lead, v, p[1], p[2])?;
            }
            if let (Some((id, p, v)), Some((_, r))) = (rec.removed_bead, rec.removed) {
                w.removal(t, id, v, p[1], p[2], r)?;
            }
            if !rec.contacts.is_empty() || rec.removed.is_some() {
                w.flush()?;
            }
        }
        if let Some(l) = self.late.as_mut() {
            let tf = self.first_hit.map(|f| f.t_first);
            for &(_, tc, p, _) in &rec.contacts {
                if l.open(tc, tf) {
                    l.obs.contact(p[1], p[2]);
                }
            }
            if let Some((_, r)) = rec.removed {
                if l.open(t, tf) {
                    l.obs.removal(r);
                }
            }
            let due = match self.sampling {
                Sampling::Fixed(_) => steps % l.every == 0,
                Sampling::Adaptive => {
                    let ts = self.late_next as f64 * self.late_every_s;
                    let d = (t - ts).abs() <= 1e-12 * t;
                    if d {
                        self.late_next += 1;
                    }
                    d
                }
            };
            if due && l.open(t, tf) {
                l.obs.sample(model, x, t);
            }
        }
        let frame_due = match self.sampling {
            Sampling::Fixed(_) => steps % self.snap_every == 0,
            Sampling::Adaptive => crossed(t, &mut self.snap_next, self.snap_every_s),
        };
        if frame_due {
            self.write_frame(model, x, t)?;
        }
        // Fixed steps print every `print_every_steps` steps; adaptive ones at the output
        // times they were cut at.
        let due = match self.sampling {
            Sampling::Fixed(_) => steps % self.print_every_steps == 0,
            Sampling::Adaptive => crossed(t, &mut self.print_next, self.print_every),
        };
        if let Some(sr) = self.series.as_mut() {
            let s = snapshot(model, x, t);
            self.acc_lambda += s.lambda;
            self.acc_vn += self.last_vn;
            self.acc_n += 1;
            if due {
                let (vc, rc) = if self.removed > 0 { (self.acc_vc / self.removed as f64, self.acc_rc / self.removed as f64) } else { (0.0, 0.0) };
                write_row(sr, &s, self.acc_lambda / self.acc_n as f64, self.acc_vn / self.acc_n as f64, vc, rc, self.removed)?;
                (self.acc_lambda, self.acc_vn, self.acc_n, self.acc_vc, self.acc_rc, self.removed) = (0.0, 0.0, 0, 0.0, 0.0, 0);
                (self.progress)(t);
            }
        } else if due {
            (self.progress)(t);
        }
        Ok(())
    }
}

/// Whether `t` has reached the output time `next·every` (to round-off), moving `next` past `t`.
fn crossed(t: f64, next: &mut u64, every: f64) -> bool {
    let due = t >= *next as f64 * every * (1.0 - 1e-12);
    while *next as f64 * every <= t * (1.0 + 1e-12) {
        *next += 1;
    }
    due
}

/// The state at `t ∈ [t0, t1]` inside a step from `x0` to `x1` (same bead set) into `out`:
/// positions by the cubic Hermite interpolant of `(r, v)` at both ends, velocities and
/// stresses linearly; frozen beads at their `x1` positions.
pub fn interpolate(model: &JetModel, t0: f64, t1: f64, x0: &[f64], x1: &[f64], t: f64, out: &mut Vec<f64>) {
    let n = model.n();
    out.clear();
    out.resize(x1.len(), 0.0);
    let h = t1 - t0;
    let s = (t - t0) / h;
    let [h00, h10, h01, h11] = super::events::hermite_basis(s);
    for i in 0..3 * n {
        out[i] = if model.beads.frozen[i / 3] {
            x1[i]
        } else {
            h00 * x0[i] + h10 * h * x0[3 * n + i] + h01 * x1[i] + h11 * h * x1[3 * n + i]
        };
    }
    for i in 3 * n..x1.len() {
        out[i] = x0[i] + s * (x1[i] - x0[i]);
    }
}

/// Snapshot frame `i` as `snapshots/frame_NNNNNN.{xyz,vtk}`.
fn write_frame(dir: &Path, i: u64, model: &JetModel, x: &[f64], t: f64) -> Result<()> {
    super::export::write_xyz(&dir.join(format!("frame_{i:06}.xyz")), model, x, t)?;
    super::export::write_vtk(&dir.join(format!("frame_{i:06}.vtk")), model, x, t)
}

fn write_row(s: &mut CsvOut, p: &Snapshot, lambda_mean: f64, vn: f64, vc: f64, rc: f64, removed: u64) -> Result<()> {
    s.row([
        num(p.t),
        p.n.to_string(),
        num(p.lead[0]),
        num(p.lead[1]),
        num(p.lead[2]),
        num(p.yz),
        num(p.lead_speed),
        num(p.lambda),
        num(p.tortuosity),
        num(p.theta_paper_deg),
        num(p.theta_full_deg),
        num(lambda_mean),
        num(vn),
        num(vc),
        num(rc),
        removed.to_string(),
        num(p.lead_stress),
    ])?;
    s.flush()
}
