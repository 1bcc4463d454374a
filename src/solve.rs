//! The one time loop.
//!
//! [`solve`] advances a model from `t0` to `t_end` with a scheme, a Brownian path, a step
//! controller and an observer; [`solve_events`] adds the *events* role — changes of the
//! model and its state at located times, which may resize the state (the jet's bead
//! insertion, release and freezing) or stop the solve. Both are the same loop
//! (`integrate`): every scheme, fixed or adaptive, on every model, gets the same observers
//! and events. It owns nothing that allocates per step: the increment buffers and the
//! reject copy live in a [`Workspace`] built once per model size (and regrown at events only).

use crate::brownian::BrownianPath;
use crate::control::{INITIAL_STEP_DRIFT_EVALS, InitialStepScratch, StepController, initial_step};
use crate::error::{Error, Result};
use crate::observe::Observer;
use crate::scheme::{Halves, Scheme};
use crate::sde::{Diffusion, Sde};

/// Buffers reused across steps and solves.
#[derive(Debug, Clone, Default)]
pub struct Workspace {
    dw: Vec<f64>,
    dz: Vec<f64>,
    x_prev: Vec<f64>,
    // Half-step increments for step doubling (Scheme::needs_halves).
    dw1: Vec<f64>,
    dz1: Vec<f64>,
    dw2: Vec<f64>,
    dz2: Vec<f64>,
    init: InitialStepScratch,
    keys: Vec<u64>,
}

impl Workspace {
    /// Buffers for a model of state dimension `d` with `m` Wiener components.
    pub fn new(d: usize, m: usize) -> Self {
        Workspace {
            dw: vec![0.0; m],
            dz: vec![0.0; m],
            x_prev: vec![0.0; d],
            dw1: vec![0.0; m],
            dz1: vec![0.0; m],
            dw2: vec![0.0; m],
            dz2: vec![0.0; m],
            init: InitialStepScratch::new(d, m),
            keys: Vec::new(),
        }
    }

    /// Regrow the buffers for dimension `d` with `m` Wiener components, in place (at events).
    fn resize(&mut self, d: usize, m: usize) {
        for v in [&mut self.dw, &mut self.dz, &mut self.dw1, &mut self.dz1, &mut self.dw2, &mut self.dz2] {
            v.resize(m, 0.0);
        }
        self.x_prev.resize(d, 0.0);
        if self.init.dim() != (d, m) {
            self.init = InitialStepScratch::new(d, m);
        }
    }

    /// Buffers for `model`.
    pub fn for_model<M: Sde>(model: &M) -> Self {
        Self::new(model.dim(), model.diffusion().noise_dim())
    }
}

/// Options of a solve.
#[derive(Debug, Clone, Copy)]
pub struct SolveOptions {
    /// Largest allowed `|x_i|` before the solve stops as diverged (methods.md §3.5: 1e100).
    pub blowup: f64,
    /// Step budget (accepted plus rejected).
    pub max_steps: u64,
}

impl Default for SolveOptions {
    fn default() -> Self {
        SolveOptions {
            blowup: 1e100,
            max_steps: u64::MAX,
        }
    }
}

/// Counters of a finished solve.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct SolveStats {
    /// Accepted steps.
    pub accepted: u64,
    /// Rejected steps.
    pub rejected: u64,
    /// Drift evaluations (accepted and rejected steps, steps redone at located events, and
    /// the initial-step rule).
    pub drift_evals: u64,
    /// Accepted steps that were cut at a located event ([`Events::locate`]) and redone.
    pub events_located: u64,
}

/// What [`Events::apply`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EventAction {
    /// The model's dimension or noise changed: the loop rebuilds the scheme, gives the path
    /// the model's new [`Sde::noise_key`]s, regrows its buffers and tells the controller
    /// ([`StepController::resize`]).
    pub resized: bool,
    /// Stop the solve here (after the observers have seen this step).
    pub stop: bool,
}

/// The events role (SciML's callbacks with root-finding, diffrax's events, rapier's hooks).
///
/// After every accepted step the loop calls [`apply`](Self::apply), which may change the
/// model and the state — including its length — and may stop the solve. On adaptive solves
/// ([`StepController::may_reject`]) the loop first asks [`locate`](Self::locate) for the
/// earliest event inside the accepted step; a time strictly inside cuts the step there, and
/// the step is redone over `[t0, t*]` on the *same* Brownian path (the path's exact bridge
/// answers the shorter interval), so the event is applied at its located time. On fixed steps
/// the lattice is kept (JETSPIN's order): events are applied at the step end, and an event
/// that wants its time inside the step interpolates it itself (the jet's contact times).
///
/// What the events did in the step is their [`Record`](Self::Record), which every observer
/// reads in [`Observer::observe`].
///
/// An event that stops the solve the first time the state passes a level, with the time it
/// stopped at as its record:
///
/// ```
/// use jetsde::brownian::{BrownianTree, TreeSpec};
/// use jetsde::catalogue::{TestProblem, ou::Ou};
/// use jetsde::control::ConstantStep;
/// use jetsde::observe::NoObserver;
/// use jetsde::scheme::{self, SchemeName};
/// use jetsde::solve::{EventAction, Events, Resizable, SolveOptions, Workspace, solve_events};
///
/// struct Above { level: f64, at: Option<f64> }
/// impl Events<Ou> for Above {
///     type Record = Option<f64>;
///     fn apply(&mut self, _m: &mut Ou, _t0: f64, t1: f64, _x0: &[f64], x: &mut Vec<f64>, _located: bool)
///         -> jetsde::Result<EventAction> {
///         let stop = x[0] > self.level;
///         if stop { self.at = Some(t1); }
///         Ok(EventAction { resized: false, stop })
///     }
///     fn record(&self) -> &Option<f64> { &self.at }
/// }
///
/// let mut p = Ou::standard();
/// let mut x = p.x0();
/// let level = x[0] - 1.0;              // far below the start: the first step ends above it
/// let mut sch = scheme::build(&p, SchemeName::Em, "ou").unwrap();
/// let rebuild = |m: &Ou| scheme::build(m, SchemeName::Em, "ou");
/// let mut path = BrownianTree::new(TreeSpec { t0: 0.0, t1: 1.0, roots: 1, depth: 6 }, 3, &[0]).unwrap();
/// let mut ev = Above { level, at: None };
/// let target = Resizable { model: &mut p, x: &mut x, scheme: &mut sch, rebuild: &rebuild };
/// let st = solve_events(target, &mut path, &mut ConstantStep::new(1.0 / 64.0), &mut ev, &mut NoObserver,
///                       &mut Workspace::new(1, 1), 0.0, 1.0, SolveOptions::default()).unwrap();
/// assert_eq!((st.accepted, ev.at), (1, Some(1.0 / 64.0)));
/// ```
pub trait Events<M: Sde> {
    /// What the last [`apply`](Self::apply) did, for the observers.
    type Record;

    /// Whether there are events at all (`false`: the loop never calls the other methods).
    fn active(&self) -> bool {
        true
    }

    /// The earliest event time in `(t0, t1]` of the accepted step from `x0` to `x1`, if any
    /// (adaptive solves only). The next [`apply`](Self::apply) is told whether the step was
    /// cut there (`located`), so it can apply that event even if the redone step ends a
    /// round-off short of its threshold. `None` by default.
    fn locate(&mut self, _model: &M, _t0: f64, _t1: f64, _x0: &[f64], _x1: &[f64]) -> Option<f64> {
        None
    }

    /// Apply the events after the accepted step `[t0, t1]` that started from `x0`, to the
    /// state `x` at `t1`; `located`: the step ends at a time [`locate`](Self::locate) gave.
    fn apply(&mut self, model: &mut M, t0: f64, t1: f64, x0: &[f64], x: &mut Vec<f64>, located: bool) -> Result<EventAction>;

    /// What the last [`apply`](Self::apply) did (before the first step: nothing).
    fn record(&self) -> &Self::Record;
}

/// No events.
#[derive(Debug, Default, Clone, Copy)]
pub struct NoEvents;

impl<M: Sde> Events<M> for NoEvents {
    type Record = ();
    fn active(&self) -> bool {
        false
    }
    fn apply(&mut self, _model: &mut M, _t0: f64, _t1: f64, _x0: &[f64], _x: &mut Vec<f64>, _located: bool) -> Result<EventAction> {
        Ok(EventAction::default())
    }
    fn record(&self) -> &() {
        &()
    }
}

/// Builds the scheme for the model's current shape (after an event resized it).
pub type Rebuild<'a, M> = dyn Fn(&M) -> Result<Box<dyn Scheme<M>>> + 'a;

/// The resizable half of [`solve_events`]: the model and state that events may change, the
/// scheme, and how to rebuild it for a new shape.
pub struct Resizable<'a, M: Sde> {
    /// The model (events may change it).
    pub model: &'a mut M,
    /// The state (events may change its length).
    pub x: &'a mut Vec<f64>,
    /// The scheme (replaced by `rebuild` when an event resizes the model).
    pub scheme: &'a mut Box<dyn Scheme<M>>,
    /// Builds the scheme for the resized model.
    pub rebuild: &'a Rebuild<'a, M>,
}

/// Integrate `x` in place from `t0` to `t_end`.
///
/// Each step ends at the controller's proposal, shortened to the next observer time and to
/// `t_end`; a proposal within `1e-9·h` of either snaps onto it. A lattice controller
/// ([`StepController::lattice_steps`]) instead takes its number of steps on its lattice,
/// never shortened. After each step the state is
/// checked: a non-finite component or one above `opts.blowup` stops the solve with
/// [`Error::Diverged`] naming the time, step and component (the state then holds the
/// offending values, so nothing computed is hidden). A scheme whose step failed (an implicit
/// scheme's Newton iteration, [`Scheme::take_failure`]) stops it with that error, the state
/// left at the start of the failed step. An observer's error stops it too.
///
/// **Adaptive controllers** ([`StepController::may_reject`]): the state before each step is
/// kept; the controller judges the step from the scheme's error estimate *before* the
/// divergence check, so a trial step that blew up is rejected (its error is infinite) and
/// retried shorter rather than ending the solve. A rejected step is retried by asking the
/// path for the shorter interval: on a [`crate::brownian::BridgedTree`] that is the exact
/// bridge of the same path (methods.md §2.4), never fresh noise. A Newton failure is retried
/// shorter if the controller agrees ([`StepController::retry_failed`]). A controller error
/// ([`StepController::take_failure`], e.g. [`Error::StepSizeTooSmall`]) stops the solve with
/// the state at the start of the failed step; [`Error::MaxSteps`] stops it when accepted plus
/// rejected steps reach `opts.max_steps`. Without a first step of its own the controller gets
/// one from [`initial_step`] (3 drift evaluations, counted).
///
/// **Step doubling** ([`Scheme::needs_halves`]): the path is asked for the two halves of each
/// step, so the midpoint is a point of the same path, and the whole-step increments are their
/// Chen composition `ΔW = ΔW₁ + ΔW₂`, `ΔZ = ΔZ₁ + ΔZ₂ + h₂ΔW₁` (methods.md §1.1).
///
/// **Prefetching** ([`BrownianPath::prefetches`], fixed steps only): the next step's
/// increments are drawn beside the current step (`rayon::join`); values are unchanged.
///
/// With a fixed-step controller and an ordinary scheme the loop does exactly what it did
/// before adaptivity existed (results are bit-identical).
#[allow(clippy::too_many_arguments)]
pub fn solve<M: Sde>(
    model: &M,
    scheme: &mut dyn Scheme<M>,
    path: &mut dyn BrownianPath,
    controller: &mut dyn StepController,
    observer: &mut dyn Observer<M>,
    ws: &mut Workspace,
    x: &mut [f64],
    t0: f64,
    t_end: f64,
    opts: SolveOptions,
) -> Result<SolveStats> {
    integrate(ModelRef::Shared(model), SchemeRef::Borrowed(scheme), path, controller, &mut NoEvents, observer, ws, StateRef::Slice(x), t0, t_end, opts)
}

/// [`solve`] with events ([`Events`]): the same loop, on a model and state the events may
/// change and resize. At a resize the scheme is rebuilt by `target.rebuild`, the path gets
/// the model's new noise keys ([`BrownianPath::set_keys`]), the workspace regrows and the
/// controller is told ([`StepController::resize`]); the step size carries over. This
/// allocates, at events only.
#[allow(clippy::too_many_arguments)]
pub fn solve_events<M: Sde, E: Events<M>>(
    target: Resizable<'_, M>,
    path: &mut dyn BrownianPath,
    controller: &mut dyn StepController,
    events: &mut E,
    observer: &mut dyn Observer<M, E::Record>,
    ws: &mut Workspace,
    t0: f64,
    t_end: f64,
    opts: SolveOptions,
) -> Result<SolveStats> {
    let Resizable { model, x, scheme, rebuild } = target;
    integrate(ModelRef::Mut(model), SchemeRef::Owned(scheme, rebuild), path, controller, events, observer, ws, StateRef::Vec(x), t0, t_end, opts)
}

enum ModelRef<'a, M> {
    Shared(&'a M),
    Mut(&'a mut M),
}

impl<M> ModelRef<'_, M> {
    #[inline]
    fn get(&self) -> &M {
        match self {
            ModelRef::Shared(m) => m,
            ModelRef::Mut(m) => m,
        }
    }
}

enum SchemeRef<'a, M: Sde> {
    Borrowed(&'a mut dyn Scheme<M>),
    Owned(&'a mut Box<dyn Scheme<M>>, &'a Rebuild<'a, M>),
}

impl<M: Sde> SchemeRef<'_, M> {
    #[inline]
    fn get(&mut self) -> &mut dyn Scheme<M> {
        match self {
            SchemeRef::Borrowed(s) => &mut **s,
            SchemeRef::Owned(s, _) => s.as_mut(),
        }
    }
}

enum StateRef<'a> {
    Slice(&'a mut [f64]),
    Vec(&'a mut Vec<f64>),
}

impl StateRef<'_> {
    #[inline]
    fn get(&mut self) -> &mut [f64] {
        match self {
            StateRef::Slice(x) => x,
            StateRef::Vec(x) => x.as_mut_slice(),
        }
    }
}

/// The increments of `[t, tn]` into the workspace (both halves too for step doubling).
#[inline]
#[allow(clippy::too_many_arguments)]
fn increments<M: Sde>(scheme: &mut dyn Scheme<M>, path: &mut dyn BrownianPath, ws: &mut Workspace, m: usize, halves: bool, needs_dz: bool, t: f64, tn: f64) -> Result<()> {
    if halves {
        let h = tn - t;
        let tm = t + 0.5 * h;
        {
            let (dz1, dz2) = if needs_dz { (Some(&mut ws.dz1[..]), Some(&mut ws.dz2[..])) } else { (None, None) };
            path.increment(t, tm, &mut ws.dw1, dz1)?;
            path.increment(tm, tn, &mut ws.dw2, dz2)?;
        }
        let h2 = tn - tm;
        for j in 0..m {
            ws.dw[j] = ws.dw1[j] + ws.dw2[j];
            if needs_dz {
                ws.dz[j] = ws.dz1[j] + ws.dz2[j] + h2 * ws.dw1[j];
            }
        }
        let e: &[f64] = &[];
        scheme.set_halves(&Halves {
            h1: tm - t,
            dw1: &ws.dw1,
            dz1: if needs_dz { &ws.dz1 } else { e },
            h2,
            dw2: &ws.dw2,
            dz2: if needs_dz { &ws.dz2 } else { e },
        });
    } else {
        let dz = if needs_dz { Some(&mut ws.dz[..]) } else { None };
        path.increment(t, tn, &mut ws.dw, dz)?;
    }
    Ok(())
}

/// `tn` shortened to `cap` (the end or an output time), snapped onto it within `1e-9·h`.
#[inline]
fn capped(tn: f64, cap: f64, h_prop: f64) -> f64 {
    if tn > cap - 1e-9 * h_prop { cap } else { tn }
}

/// The one loop behind [`solve`] and [`solve_events`].
#[allow(clippy::too_many_arguments)]
fn integrate<M: Sde, E: Events<M>>(
    mut model: ModelRef<'_, M>,
    mut scheme: SchemeRef<'_, M>,
    path: &mut dyn BrownianPath,
    controller: &mut dyn StepController,
    events: &mut E,
    observer: &mut dyn Observer<M, E::Record>,
    ws: &mut Workspace,
    mut x: StateRef<'_>,
    t0: f64,
    t_end: f64,
    opts: SolveOptions,
) -> Result<SolveStats> {
    let mut m = model.get().diffusion().noise_dim();
    if x.get().len() != model.get().dim() {
        return Err(Error::invalid("state length", x.get().len(), format!("the model has dimension {}", model.get().dim())));
    }
    if ws.dw.len() != m || ws.x_prev.len() != x.get().len() {
        *ws = Workspace::new(x.get().len(), m);
    }
    if path.dim() != m {
        return Err(Error::invalid(
            "Brownian path dimension",
            path.dim(),
            format!("the model has {m} Wiener components"),
        ));
    }
    let needs_dz = scheme.get().meta().needs_dz;
    let mut halves = scheme.get().needs_halves();
    let may_reject = controller.may_reject();
    let lattice = controller.lattice_steps(t0, t_end);
    let with_events = events.active();
    let keep_prev = may_reject || with_events || observer.wants_steps();
    let locate = may_reject && with_events;
    controller.reset(t0, t_end);
    let mut stats = SolveStats::default();
    if may_reject {
        let h0 = controller
            .initial_step_norm()
            .map(|norm| initial_step(model.get(), t0, t_end - t0, x.get(), norm, &mut ws.init));
        if let Some(h0) = h0 {
            stats.drift_evals += INITIAL_STEP_DRIFT_EVALS;
            controller.set_initial_step(h0);
        }
    }
    let mut t = t0;
    observer.observe(model.get(), t, x.get(), events.record())?;
    let more = |t: f64, accepted: u64| match lattice {
        Some(n) => accepted < n,
        None => t < t_end,
    };
    while more(t, stats.accepted) {
        if stats.accepted + stats.rejected >= opts.max_steps {
            return Err(Error::MaxSteps { t, max_steps: opts.max_steps });
        }
        let prop = controller.propose(t);
        let h_prop = prop - t;
        if !(h_prop > 0.0) {
            return Err(Error::StepSizeTooSmall { t, h: h_prop });
        }
        // A lattice step is never shortened, so it does not ask the observer for its time.
        let mut output_time = None;
        let tn = if lattice.is_some() {
            prop
        } else {
            let mut cap = t_end;
            if let Some(ts) = observer.next_time() {
                // An output time within 1e-9·h of the end is the end (no sliver step after it).
                if ts > t && ts < cap - 1e-9 * h_prop {
                    cap = ts;
                    output_time = Some(ts);
                }
            }
            capped(prop, cap, h_prop)
        };
        let h = if tn == prop { controller.step_length(t, tn) } else { tn - t };
        increments(scheme.get(), path, ws, m, halves, needs_dz, t, tn).map_err(|e| match (e, output_time) {
            // A step cut at an output time that the path cannot answer: say who asked.
            (Error::PathQuery { t0, t1, reason }, Some(ts)) if tn == ts => Error::PathQuery {
                t0,
                t1,
                reason: format!(
                    "{reason}; the step was cut at the output time {ts} the observer asked for, which \
                     this path cannot answer: use a BridgedTree (it answers any time exactly) or \
                     output times on the path's lattice"
                ),
            },
            (e, _) => e,
        })?;
        if keep_prev {
            ws.x_prev.copy_from_slice(x.get());
        }
        // Fixed steps: draw the next step's increments beside this one, if the path offers.
        let next = if !may_reject && m > 0 && path.prefetches() {
            controller.peek(tn).and_then(|p2| {
                let t2 = if lattice.is_some() { p2 } else { capped(p2, t_end, p2 - tn) };
                (more(tn, stats.accepted + 1) && t2 > tn).then_some(t2)
            })
        } else {
            None
        };
        {
            let dz: &[f64] = if needs_dz { &ws.dz } else { &[] };
            let (s, mdl, xs) = (scheme.get(), model.get(), x.get());
            match next {
                // A failed draw is retried (and reported) in place at the next step.
                Some(t2) => {
                    let _ = rayon::join(|| s.step(mdl, t, h, xs, &ws.dw, dz), || path.prefetch(tn, t2));
                }
                None => s.step(mdl, t, h, xs, &ws.dw, dz),
            }
        }
        // Read after the step: implicit schemes' cost varies with their Newton iterations.
        stats.drift_evals += scheme.get().drift_evals_per_step() as u64;
        if let Some(e) = scheme.get().take_failure() {
            if may_reject && controller.retry_failed(t, tn) {
                x.get().copy_from_slice(&ws.x_prev);
                stats.rejected += 1;
                continue;
            }
            if may_reject {
                x.get().copy_from_slice(&ws.x_prev);
            }
            return Err(e);
        }
        let mut t_acc = tn;
        let mut located = false;
        if may_reject {
            // Judge first: a trial step that blew up has an infinite error and is retried.
            let ok = controller.judge(t, tn, &ws.x_prev, x.get(), scheme.get().error_estimate());
            if let Some(e) = controller.take_failure() {
                x.get().copy_from_slice(&ws.x_prev);
                return Err(e);
            }
            if !ok {
                x.get().copy_from_slice(&ws.x_prev);
                stats.rejected += 1;
                continue;
            }
            if locate {
                // An event inside the accepted step: cut there and redo [t, t*] on the bridge
                // of the same path (methods.md §2.5).
                if let Some(ts) = events.locate(model.get(), t, tn, &ws.x_prev, x.get()) {
                    let hh = tn - t;
                    if ts > t + 1e-9 * hh && ts < tn - 1e-9 * hh {
                        x.get().copy_from_slice(&ws.x_prev);
                        increments(scheme.get(), path, ws, m, halves, needs_dz, t, ts)?;
                        let dz: &[f64] = if needs_dz { &ws.dz } else { &[] };
                        scheme.get().step(model.get(), t, ts - t, x.get(), &ws.dw, dz);
                        stats.drift_evals += scheme.get().drift_evals_per_step() as u64;
                        if let Some(e) = scheme.get().take_failure() {
                            x.get().copy_from_slice(&ws.x_prev);
                            return Err(e);
                        }
                        t_acc = ts;
                        stats.events_located += 1;
                    }
                    located = true;
                }
            }
        }
        observer.step(model.get(), t, t_acc, &ws.x_prev, x.get())?;
        check_finite(x.get(), t_acc, t_acc - t, stats.accepted + 1, opts.blowup)?;
        if !may_reject {
            controller.judge(t, tn, &[], x.get(), scheme.get().error_estimate());
        }
        stats.accepted += 1;
        let t_start = t;
        t = t_acc;
        path.advance(t);
        let mut stop = false;
        if with_events {
            let ModelRef::Mut(mdl) = &mut model else {
                unreachable!("solve passes NoEvents, whose active() is false")
            };
            let StateRef::Vec(xv) = &mut x else { unreachable!("solve_events passes a Vec state") };
            let act = events.apply(&mut **mdl, t_start, t, &ws.x_prev, &mut **xv, located)?;
            stop = act.stop;
            if act.resized && !stop {
                let mdl: &M = &**mdl;
                if let SchemeRef::Owned(s, rebuild) = &mut scheme {
                    **s = rebuild(mdl)?;
                    halves = s.needs_halves();
                }
                m = mdl.diffusion().noise_dim();
                ws.keys.clear();
                ws.keys.extend((0..m).map(|j| mdl.noise_key(j)));
                path.set_keys(&ws.keys);
                ws.resize(xv.len(), m);
                controller.resize(t, xv.len())?;
            }
        }
        observer.observe(model.get(), t, x.get(), events.record())?;
        if stop {
            break;
        }
    }
    Ok(stats)
}

/// [`Error::Diverged`] at the first component that is non-finite or above `blowup`, in the
/// accepted step number `step` (1-based).
#[inline]
fn check_finite(x: &[f64], t: f64, h: f64, step: u64, blowup: f64) -> Result<()> {
    if let Some((i, &v)) = x.iter().enumerate().find(|(_, v)| !(v.abs() <= blowup)) {
        return Err(Error::Diverged {
            t,
            h,
            step,
            component: i,
            value: v,
        });
    }
    Ok(())
}
