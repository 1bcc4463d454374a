//! Accuracy against speed of the Barnes–Hut Coulomb far field (issue 6 item 4;
//! src/jet/farfield.rs): on a jet-like conical helix of N points (the nozzle point and N − 1
//! beads, radius growing from 0.1 mm to 1 cm over 0.16 m, beads about one segment length
//! 0.2 mm apart, equal charges), for every N and opening angle θ of the config, the force
//! error against the direct SIMD sum (`Kernel::Symmetric`, the jet's default) and the time
//! of one serial evaluation of each.
//!
//! Errors per bead `δF_i = F_i^{BH} − F_i`: the largest `|δF_i|/|F_i|`, the norm-wise RMS
//! `√(Σ|δF_i|²/Σ|F_i|²)`, and the largest `|δF_i|/S_i` with `S_i = |q_i| Σ_j |q_j|/R_ij²`,
//! the scale of the worst-case bound `g(θ)` (`BarnesHut::bound`). Times are per-thread CPU
//! seconds (`CLOCK_THREAD_CPUTIME_ID`), the minimum over `samples` samples of at least
//! `min_sample_s` of back-to-back calls, so the other tenants of a shared machine do not
//! inflate them; the tree's time includes building it.
//!
//! Data: `farfield.csv`. Figure: `farfield.svg` (time per evaluation against the RMS error,
//! one curve per N, the direct sum's time as the error-free reference in the table
//! `farfield.md`).

use std::path::PathBuf;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};

use jetsde::jet::coulomb::{Coulomb, CoulombLaw, Kernel};
use jetsde::jet::farfield::{BarnesHut, LEAF, abs_force_scale, jet_helix};
use jetsde::plot::{LogLog, Series};
use jetsde::report::{CsvOut, thread_cpu_seconds};

use crate::common::{self, Computed, Ctx, Loaded, Tier, num};

pub const NAME: &str = "farfield";

#[derive(Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Numbers of points (nozzle point included).
    n: Vec<usize>,
    /// Opening angles.
    theta: Vec<f64>,
    /// Timing samples per variant (the minimum is reported).
    samples: usize,
    /// Least CPU time of one sample (s).
    min_sample_s: f64,
    /// Most points per leaf (default `farfield::LEAF`).
    #[serde(default)]
    leaf: Option<usize>,
}

fn check(cfg: &Loaded<Config>, t: Tier) -> Result<()> {
    let c = cfg.get(t);
    if c.n.is_empty() || c.n.iter().any(|&n| n < 2) {
        return Err(common::invalid(cfg, t, "n", &c.n, "give at least one size, each ≥ 2 points"));
    }
    if c.theta.is_empty() || c.theta.iter().any(|th| !(0.0..=1.0).contains(th)) {
        return Err(common::invalid(cfg, t, "theta", &c.theta, "give at least one opening angle, each in [0, 1]"));
    }
    common::at_least(cfg, t, "samples", c.samples, 1)?;
    if !(c.min_sample_s > 0.0 && c.min_sample_s.is_finite()) {
        return Err(common::invalid(cfg, t, "min_sample_s", c.min_sample_s, "must be a positive time in seconds"));
    }
    Ok(())
}

/// CPU seconds of the calling thread; panics if the clock fails (no time to report).
fn cpu_s() -> f64 {
    thread_cpu_seconds().expect("clock_gettime(CLOCK_THREAD_CPUTIME_ID) failed")
}

/// Minimum over `samples` of the CPU time per call of `f` (each sample ≥ `min_s`).
fn time(samples: usize, min_s: f64, mut f: impl FnMut()) -> f64 {
    f();
    let t0 = cpu_s();
    f();
    let reps = (min_s / (cpu_s() - t0).max(1e-7)).ceil().max(1.0) as usize;
    (0..samples)
        .map(|_| {
            let t0 = cpu_s();
            for _ in 0..reps {
                f();
            }
            (cpu_s() - t0) / reps as f64
        })
        .fold(f64::INFINITY, f64::min)
}

pub const HEADER: &[&str] =
    &["n", "theta", "max_rel_error", "rms_rel_error", "max_error_over_scale", "bound", "cells_per_bead", "pairs_per_bead", "tree_s", "direct_s", "speedup"];

pub fn compute(ctx: &Ctx) -> Result<Computed> {
    let (cfg, ()) = common::load_checked::<Config, _>(ctx, NAME, check)?;
    let c = cfg.get(ctx.tier);
    let path = ctx.data_file("farfield.csv");
    let mut csv = CsvOut::create(&path, HEADER)?;
    let direct = Coulomb::new(CoulombLaw::InverseSquare, Kernel::Symmetric);
    for &n in &c.n {
        let p = jet_helix(n);
        let mut want = [vec![0.0; n], vec![0.0; n], vec![0.0; n]];
        let [wx, wy, wz] = &mut want;
        let mut direct = direct.clone();
        direct.reserve(n);
        let direct_s = time(c.samples, c.min_sample_s, || direct.forces(&p[0], &p[1], &p[2], &p[3], &[], wx, wy, wz).expect("direct sum"));
        let scale = abs_force_scale(&p[0], &p[1], &p[2], &p[3]);
        let f2: f64 = (0..n).map(|i| (0..3).map(|k| want[k][i].powi(2)).sum::<f64>()).sum();
        for &theta in &c.theta {
            let mut bh = BarnesHut::new(theta).context("theta checked")?.with_leaf(c.leaf.unwrap_or(LEAF));
            bh.reserve(n);
            let mut got = [vec![0.0; n], vec![0.0; n], vec![0.0; n]];
            let [gx, gy, gz] = &mut got;
            let tree_s = time(c.samples, c.min_sample_s, || bh.forces(&p[0], &p[1], &p[2], &p[3], gx, gy, gz).expect("tree"));
            let (cells, pairs) = bh.last_work();
            let (cells, pairs) = (cells as f64 / n as f64, pairs as f64 / n as f64);
            let (mut max_rel, mut max_s, mut d2) = (0.0f64, 0.0f64, 0.0);
            for i in 0..n {
                let d = (0..3).map(|k| (got[k][i] - want[k][i]).powi(2)).sum::<f64>();
                let f = (0..3).map(|k| want[k][i].powi(2)).sum::<f64>();
                d2 += d;
                max_rel = max_rel.max((d / f).sqrt());
                max_s = max_s.max(d.sqrt() / scale[i]);
            }
            let rms = (d2 / f2).sqrt();
            eprintln!(
                "   N = {n}, θ = {theta}: max rel {max_rel:.2e}, RMS {rms:.2e}, max/S {max_s:.2e}; per bead {cells:.0} cells, {pairs:.0} pairs; tree {:.3e} s, direct {direct_s:.3e} s ({:.1}×)",
                tree_s,
                direct_s / tree_s
            );
            csv.row([n.to_string(), num(theta), num(max_rel), num(rms), num(max_s), num(BarnesHut::bound(theta)), num(cells), num(pairs), num(tree_s), num(direct_s), num(direct_s / tree_s)])?;
            csv.flush()?;
        }
    }
    csv.finish()?;
    Ok(Computed {
        config: cfg.meta(ctx.tier),
        seeds: serde_json::json!(null),
        files: vec![path],
        extra: serde_json::json!({
            "configuration": "conical helix: nozzle point + N-1 beads, radius 1e-4..1e-2 m over x in [0, 0.16] m, ~2e-4 m spacing, equal charges",
            "reference": "direct sum, Kernel::Symmetric (this CPU's SIMD path), serial",
            "times": "per-thread CPU seconds per evaluation, min over samples; tree time includes the build",
            "expansion": "quadrupole order, LEAF = 16, opening b_S < theta (|c_S - c_T| - b_T) per target leaf",
        }),
    })
}

#[derive(Debug, Deserialize)]
struct Row {
    n: usize,
    theta: f64,
    max_rel_error: f64,
    rms_rel_error: f64,
    max_error_over_scale: f64,
    tree_s: f64,
    direct_s: f64,
    speedup: f64,
}

pub fn plot(ctx: &Ctx) -> Result<Vec<PathBuf>> {
    let rows: Vec<Row> = common::read_csv(&ctx.data_file("farfield.csv"))?;
    let mut ns: Vec<usize> = rows.iter().map(|r| r.n).collect();
    ns.dedup();
    let series: Vec<Series> = ns
        .iter()
        .map(|&n| Series {
            label: format!("N = {n} (direct {:.2e} s)", rows.iter().find(|r| r.n == n).map_or(f64::NAN, |r| r.direct_s)),
            points: rows.iter().filter(|r| r.n == n && r.rms_rel_error > 0.0).map(|r| (r.rms_rel_error, r.tree_s, r.tree_s, r.tree_s)).collect(),
        })
        .collect();
    let svg = ctx.figure_file("farfield.svg");
    jetsde::plot::loglog(
        &svg,
        &LogLog {
            title: "Barnes-Hut Coulomb on a jet-like helix: CPU time per evaluation vs RMS error (theta 0.3..1)".into(),
            x_label: "RMS relative force error".into(),
            y_label: "CPU seconds per evaluation (one thread)".into(),
            series,
            slopes: Vec::new(),
        },
    )?;
    let mut md = String::from("| N | θ | max rel. error | RMS rel. error | max \\|δF\\|/S | tree (s) | direct (s) | speed-up |\n|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    for r in &rows {
        md.push_str(&format!(
            "| {} | {} | {:.1e} | {:.1e} | {:.1e} | {:.2e} | {:.2e} | {:.1}× |\n",
            r.n, r.theta, r.max_rel_error, r.rms_rel_error, r.max_error_over_scale, r.tree_s, r.direct_s, r.speedup
        ));
    }
    let table = ctx.figure_file("farfield.md");
    std::fs::write(&table, md).with_context(|| format!("cannot write {}", table.display()))?;
    Ok(vec![svg, table])
}
