//! The jet's events (model.md §4.7–§4.9, methods.md §2.5): the nozzle's insertion and
//! release of beads and the collector's freezing and removal, as the [`Events`] role of the
//! one time loop ([`crate::solve::solve_events`]).
//!
//! After every accepted step, in JETSPIN's order: the insertion test (create the pending bead
//! at `1.5 l_step`, release it at `2 l_step`) and the collector (freeze every bead with
//! `x ≥ h`, locating its contact time inside the step by the cubic Hermite interpolant of
//! `(x, v_x)` at both ends, so `t_first` does not depend on the step grid to first order;
//! remove the leading bead once it and its neighbour are frozen). A changed bead set resizes
//! the state: the loop rebuilds the scheme, the path's keys and the controller's norm.
//!
//! On adaptive runs the release (`|r_1 − r_0(t)| = 2 l_step`) and every contact (`x_k = h`)
//! are also *located* ([`Events::locate`]): the earliest cuts the step, which is redone up to
//! it on the bridge of the same path, so the event happens at its located time, not at a step
//! end. The pending bead's creation at `1.5 l_step` is not located: its charge ramp starts at
//! zero with zero slope, so the drift is C¹ there.

use super::model::JetModel;
use super::params::LaunchVelocity;
use crate::error::Result;
use crate::solve::{EventAction, Events};

/// The jet's events of a run (module docs).
#[derive(Debug, Clone)]
pub struct JetEvents {
    /// Nozzle insertion on (the scene's `[events] insertion`).
    pub insertion: bool,
    /// Collector on (`[events] collector`).
    pub collector: bool,
    /// Stop the solve at the leading bead's first contact.
    pub stop_at_first_hit: bool,
    force: Force,
    hit: bool,
    log: StepEvents,
}

impl JetEvents {
    /// The scene's events; `stop_at_first_hit` ends the run at the first hit.
    pub fn new(insertion: bool, collector: bool, stop_at_first_hit: bool) -> Self {
        JetEvents { insertion, collector, stop_at_first_hit, force: Force::default(), hit: false, log: StepEvents::default() }
    }
}

impl Events<JetModel> for JetEvents {
    type Record = StepEvents;

    fn active(&self) -> bool {
        self.insertion || self.collector
    }

    fn locate(&mut self, model: &JetModel, t0: f64, t1: f64, x0: &[f64], x1: &[f64]) -> Option<f64> {
        let (t, f) = locate_event(model, x0, x1, t0, t1, self.insertion, self.collector)?;
        self.force = f;
        Some(t)
    }

    fn apply(&mut self, model: &mut JetModel, t0: f64, t1: f64, x0: &[f64], x: &mut Vec<f64>, located: bool) -> Result<EventAction> {
        let force = if located { std::mem::take(&mut self.force) } else { Force::default() };
        apply_events(model, x, x0, t0, t1, &mut self.log, self.insertion, self.collector, force);
        let first = !self.hit && self.log.lead_contact().is_some();
        self.hit |= first;
        Ok(EventAction { resized: self.log.changed, stop: first && self.stop_at_first_hit })
    }

    fn record(&self) -> &StepEvents {
        &self.log
    }
}

/// Time in `[t0, t1]` at which the cubic Hermite interpolant of `(x0, v0)`, `(x1, v1)`
/// reaches `target` (assumes `x0 < target ≤ x1`); bisection to round-off.
pub fn hermite_crossing(t0: f64, t1: f64, x0: f64, v0: f64, x1: f64, v1: f64, target: f64) -> f64 {
    let h = t1 - t0;
    let at = |s: f64| {
        let b = hermite_basis(s);
        b[0] * x0 + b[1] * h * v0 + b[2] * x1 + b[3] * h * v1
    };
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if at(mid) < target { lo = mid } else { hi = mid }
    }
    t0 + h * 0.5 * (lo + hi)
}

/// The cubic Hermite basis at `s ∈ [0, 1]`, `[h₀₀, h₁₀, h₀₁, h₁₁]`: the interpolant of values
/// `y0, y1` and slopes `v0, v1` over a step `h` is `h₀₀y0 + h₁₀·h·v0 + h₀₁y1 + h₁₁·h·v1` (the
/// contact and release location here, the late samples inside adaptive steps in
/// [`super::record::interpolate`]).
#[inline]
pub fn hermite_basis(s: f64) -> [f64; 4] {
    let (s2, s3) = (s * s, s * s * s);
    [2.0 * s3 - 3.0 * s2 + 1.0, s3 - 2.0 * s2 + s, -2.0 * s3 + 3.0 * s2, s3 - s2]
}

/// A collector contact: the bead's permanent id, its contact time (s), its position at the
/// collector and its velocity (m, m/s).
pub type Contact = (u64, f64, [f64; 3], [f64; 3]);

/// What the events did in one step: the record every jet observer reads.
#[derive(Debug, Default, Clone)]
pub struct StepEvents {
    /// The bead set changed (insertion, freezing or removal).
    pub changed: bool,
    /// Permanent id of the leading bead (nearest the collector) when the events began.
    pub lead: Option<u64>,
    /// A bead was released from the nozzle, with this launch speed (m/s).
    pub inserted: Option<f64>,
    /// The leading bead was removed: its speed (m/s) and the fibre radius there (m).
    pub removed: Option<(f64, f64)>,
    /// The removed bead: permanent id, position, velocity.
    pub removed_bead: Option<(u64, [f64; 3], [f64; 3])>,
    /// The beads that touched the collector in this step.
    pub contacts: Vec<Contact>,
}

impl StepEvents {
    /// Whether the leading bead touched the collector in this step (a first hit if it is the
    /// first such step), and its contact.
    pub fn lead_contact(&self) -> Option<&Contact> {
        self.contacts.iter().find(|c| Some(c.0) == self.lead)
    }
}

/// An event located at the end `t1` of a cut step ([`locate_event`]): it is applied even if
/// the redone step ends a round-off short of its threshold.
#[derive(Debug, Default, Clone, Copy, PartialEq)]
pub(crate) struct Force {
    /// Release the pending bead.
    release: bool,
    /// Freeze bead index `k` (1-based) with contact time `t1`.
    freeze: Option<usize>,
}

/// The earliest located event inside an accepted step `[t0, t1]` from `x0` to `x1` (same bead
/// set): the release of the pending bead, `g(t) = |r_1(t) − r_0(t)| − 2 l_step = 0`, and the
/// contact of a free bead with the collector, `x_k(t) = h`, each on the cubic Hermite
/// interpolant of `(r, v)` at both ends (the nozzle point `r_0(t)` is exact); bisection to
/// round-off (methods.md §2.5).
pub(crate) fn locate_event(model: &JetModel, x0: &[f64], x1: &[f64], t0: f64, t1: f64, insertion: bool, collector: bool) -> Option<(f64, Force)> {
    let n = model.n();
    if n == 0 || x0.len() != x1.len() {
        return None;
    }
    let h = t1 - t0;
    let mut best: Option<(f64, Force)> = None;
    let l = model.material.segment_length;
    if insertion && model.pending.is_some() {
        let d = |x: &[f64], t: f64| (JetModel::r(x, 1) - model.nozzle.position(t)).norm();
        if d(x1, t1) >= 2.0 * l && d(x0, t0) < 2.0 * l {
            let (p0, p1) = (JetModel::r(x0, 1), JetModel::r(x1, 1));
            let (v0, v1) = (JetModel::v(x0, n, 1), JetModel::v(x1, n, 1));
            let g = |s: f64| {
                let b = hermite_basis(s);
                let r = p0 * b[0] + v0 * (b[1] * h) + p1 * b[2] + v1 * (b[3] * h);
                (r - model.nozzle.position(t0 + s * h)).norm() - 2.0 * l
            };
            let (mut lo, mut hi) = (0.0, 1.0);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if g(mid) < 0.0 { lo = mid } else { hi = mid }
            }
            best = Some((t0 + h * 0.5 * (lo + hi), Force { release: true, freeze: None }));
        }
    }
    if collector {
        let hc = model.collector;
        for k in 1..=n {
            let (xa, xb) = (x0[3 * (k - 1)], x1[3 * (k - 1)]);
            if model.beads.frozen[k - 1] || xb < hc || xa >= hc {
                continue;
            }
            let tc = hermite_crossing(t0, t1, xa, x0[3 * n + 3 * (k - 1)], xb, x1[3 * n + 3 * (k - 1)], hc);
            if best.is_none_or(|b| tc < b.0) {
                best = Some((tc, Force { release: false, freeze: Some(k) }));
            }
        }
    }
    best
}

/// Apply the insertion and collector events after a step `[t0, t1]` (model.md §4.9 (d), (e)),
/// and the located event `force` at `t1`, into `log` (reset first).
#[allow(clippy::too_many_arguments)]
pub(crate) fn apply_events(model: &mut JetModel, x: &mut Vec<f64>, x_prev: &[f64], t0: f64, t1: f64, log: &mut StepEvents, insertion: bool, collector: bool, force: Force) {
    log.contacts.clear();
    log.changed = false;
    log.lead = model.beads.id.last().copied();
    log.inserted = None;
    log.removed = None;
    log.removed_bead = None;
    let l = model.material.segment_length;
    if insertion && model.n() > 0 {
        let r0 = model.nozzle.position(t1);
        let n = model.n();
        let r1 = JetModel::r(x, 1);
        let d = (r1 - r0).norm();
        if let Some(p) = model.pending {
            if d >= 2.0 * l || force.release {
                // Release: the pending bead becomes bead 1.
                let pos = model.pending_position(r0, r1);
                let v1 = JetModel::v(x, n, 1);
                let vs = model.material.nozzle_velocity;
                let vnew = match model.conventions.launch {
                    LaunchVelocity::HalfDrag => [vs + 0.5 * (v1.x - vs), 0.5 * v1.y, 0.5 * v1.z],
                    LaunchVelocity::Nozzle => [vs, 0.0, 0.0],
                };
                let mut y = Vec::with_capacity(7 * (n + 1));
                y.extend_from_slice(&[pos.x, pos.y, pos.z]);
                y.extend_from_slice(&x[..3 * n]);
                y.extend_from_slice(&vnew);
                y.extend_from_slice(&x[3 * n..6 * n]);
                y.push(0.0);
                y.extend_from_slice(&x[6 * n..]);
                *x = y;
                model.push_bead_front(p.id);
                model.pending = None;
                log.changed = true;
                log.inserted = Some((vnew[0] * vnew[0] + vnew[1] * vnew[1] + vnew[2] * vnew[2]).sqrt());
            }
        } else if d >= 1.5 * l {
            let id = model.take_id();
            model.pending = Some(super::model::Pending { id });
        }
    }
    if collector {
        let n = model.n();
        let h = model.collector;
        let mut newly = false;
        for k in 1..=n {
            // A located contact: bead k before any insertion shifted the indices.
            let forced = force.freeze.is_some_and(|f| f + log.inserted.is_some() as usize == k);
            if model.beads.frozen[k - 1] || (x[3 * (k - 1)] < h && !forced) {
                continue;
            }
            // Same bead before the step: its index is unchanged unless a bead was inserted
            // (which shifts indices by one).
            let kp = if log.inserted.is_some() { k - 1 } else { k };
            let np = x_prev.len() / 7;
            let tc = if forced {
                t1
            } else if kp >= 1 && kp <= np {
                let x0 = x_prev[3 * (kp - 1)];
                let v0 = x_prev[3 * np + 3 * (kp - 1)];
                let x1 = x[3 * (k - 1)];
                let v1 = x[3 * n + 3 * (k - 1)];
                if x0 < h { hermite_crossing(t0, t1, x0, v0, x1, v1, h) } else { t0 }
            } else {
                t1
            };
            x[3 * (k - 1)] = h;
            model.beads.frozen[k - 1] = true;
            let v = JetModel::v(x, n, k);
            log.contacts.push((model.beads.id[k - 1], tc, [h, x[3 * (k - 1) + 1], x[3 * (k - 1) + 2]], [v.x, v.y, v.z]));
            newly = true;
        }
        if newly {
            log.changed = true;
        }
        // Remove the leading bead once it and its upstream neighbour are frozen.
        let n = model.n();
        if n >= 2 && model.beads.frozen[n - 1] && model.beads.frozen[n - 2] {
            let vv = JetModel::v(x, n, n);
            let v = vv.norm();
            let rr = JetModel::r(x, n);
            log.removed_bead = Some((model.beads.id[n - 1], [rr.x, rr.y, rr.z], [vv.x, vv.y, vv.z]));
            let dist = (JetModel::r(x, n) - JetModel::r(x, n - 1)).norm();
            let radius = model.material.nozzle_radius * (l / dist).sqrt();
            let mut y = Vec::with_capacity(7 * (n - 1));
            y.extend_from_slice(&x[..3 * (n - 1)]);
            y.extend_from_slice(&x[3 * n..3 * n + 3 * (n - 1)]);
            y.extend_from_slice(&x[6 * n..6 * n + (n - 1)]);
            *x = y;
            for v in [&mut model.beads.id] {
                v.pop();
            }
            model.beads.mass.pop();
            model.beads.charge.pop();
            model.beads.volume.pop();
            model.beads.frozen.pop();
            log.changed = true;
            log.removed = Some((v, radius));
        }
    }
    if log.changed {
        model.rebuild_noise();
    }
}

