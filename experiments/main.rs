//! `experiments`: regenerate the paper's data and figures.
//!
//! One experiment = one module here + one config `experiments/configs/<name>.toml` with a
//! `[quick]` and a `[full]` table. Computing writes `<out>/data/<name>.csv` (plus any
//! companion CSVs) and `<out>/data/<name>.json` (tier, config hash and text, seeds, commit,
//! machine, wall time); plotting reads those CSVs back and writes `<out>/figures/*.svg`, so a
//! figure can be restyled with `--plot-only` without recomputing.
//!
//! ```text
//! cargo run --release --bin experiments                      # quick tier, everything
//! cargo run --release --bin experiments -- --full            # full tier
//! cargo run --release --bin experiments -- --only weak_orders --plot-only
//! ```

mod common;
mod extreme;
mod farfield;
mod jet_compare;
mod jet_paper;
mod strong_orders;
mod weak_orders;
mod work_precision;

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Parser;

use common::{Computed, Ctx, Tier};

/// One experiment: its name (also its config's and data file's stem), what it shows, and
/// its compute and plot steps.
struct Experiment {
    name: &'static str,
    about: &'static str,
    compute: fn(&Ctx) -> Result<Computed>,
    plot: fn(&Ctx) -> Result<Vec<PathBuf>>,
}

const EXPERIMENTS: &[Experiment] = &[
    Experiment {
        name: "strong_orders",
        about: "strong-order table: every strong-table problem x every compatible scheme",
        compute: strong_orders::compute,
        plot: strong_orders::plot,
    },
    Experiment {
        name: "weak_orders",
        about: "weak orders: exact moment recursion on linear additive problems, coupled MC on GBM",
        compute: weak_orders::compute,
        plot: weak_orders::plot,
    },
    Experiment {
        name: "work_precision",
        about: "work-precision on the double well",
        compute: work_precision::compute,
        plot: work_precision::plot,
    },
    Experiment {
        name: "extreme",
        about: "extreme-case suite: every jet scheme x every scene of experiments/scenes/extreme, stable or diagnosed",
        compute: extreme::compute,
        plot: extreme::plot,
    },
    Experiment {
        name: "jet_paper",
        about: "the paper's Tables 2 and 3 and the data of its Figs. 3-8 (cases I-III)",
        compute: jet_paper::compute,
        plot: jet_paper::plot,
    },
    Experiment {
        name: "jet_compare",
        about: "scheme comparison on the jet: strong and weak error against h and run time, paper case and a stiff variant",
        compute: jet_compare::compute,
        plot: jet_compare::plot,
    },
    Experiment {
        name: "farfield",
        about: "Barnes-Hut Coulomb far field against the direct SIMD sum: force error and CPU time per evaluation on a jet-like helix, N x theta",
        compute: farfield::compute,
        plot: farfield::plot,
    },
];

/// Regenerate the paper's data (paper/data/*.csv, *.json) and figures (paper/figures/*.svg).
///
/// Default: the quick tier of every experiment. Experiments: strong_orders, weak_orders,
/// work_precision, extreme, jet_paper, jet_compare, farfield.
#[derive(Debug, Parser)]
#[command(name = "experiments", about, long_about)]
struct Args {
    /// Run the full tier of each config (default: the quick tier).
    #[arg(long)]
    full: bool,
    /// Run only these experiments (comma-separated names).
    #[arg(long, value_delimiter = ',', value_name = "NAME[,NAME...]")]
    only: Option<Vec<String>>,
    /// Re-draw the figures from the existing CSVs without computing anything.
    #[arg(long)]
    plot_only: bool,
    /// Output directory: data go to OUT/data, figures to OUT/figures.
    #[arg(long, default_value = "paper")]
    out: PathBuf,
    /// Directory holding the experiment configs.
    #[arg(long, default_value = concat!(env!("CARGO_MANIFEST_DIR"), "/experiments/configs"))]
    configs: PathBuf,
    /// Worker threads for the ensembles (default: all cores). Results do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
}

fn select(only: &Option<Vec<String>>) -> Result<Vec<&'static Experiment>> {
    let Some(names) = only else { return Ok(EXPERIMENTS.iter().collect()) };
    let valid = EXPERIMENTS.iter().map(|e| e.name).collect::<Vec<_>>().join(", ");
    let mut out: Vec<&'static Experiment> = Vec::new();
    for n in names.iter().map(|n| n.trim()).filter(|n| !n.is_empty()) {
        let Some(e) = EXPERIMENTS.iter().find(|e| e.name == n) else {
            bail!("unknown experiment `{n}`; valid: {valid}");
        };
        if !out.iter().any(|o| o.name == e.name) {
            out.push(e);
        }
    }
    if out.is_empty() {
        bail!("--only names no experiment; valid: {valid}");
    }
    Ok(out)
}

fn run(args: Args) -> Result<()> {
    let list = select(&args.only)?;
    if let Some(n) = args.threads {
        if n == 0 {
            bail!("--threads must be at least 1");
        }
        rayon::ThreadPoolBuilder::new().num_threads(n).build_global().context("cannot start the thread pool")?;
    }
    let ctx = Ctx {
        tier: if args.full { Tier::Full } else { Tier::Quick },
        configs: args.configs.clone(),
        data: args.out.join("data"),
        figures: args.out.join("figures"),
    };
    for d in [&ctx.data, &ctx.figures] {
        std::fs::create_dir_all(d).with_context(|| format!("cannot create {}", d.display()))?;
    }
    let total = Instant::now();
    for e in &list {
        if !args.plot_only {
            eprintln!("== {} ({} tier): {}", e.name, ctx.tier.as_str(), e.about);
            let start = Instant::now();
            let c = (e.compute)(&ctx).with_context(|| format!("experiment `{}` failed", e.name))?;
            let wall = start.elapsed().as_secs_f64();
            let meta = common::write_meta(&ctx, e.name, &c, wall)?;
            for f in c.files.iter().chain([&meta]) {
                println!("wrote {}", f.display());
            }
            eprintln!("   {} computed in {wall:.1} s", e.name);
        }
        let figs = (e.plot)(&ctx).with_context(|| format!("plotting `{}` failed", e.name))?;
        for f in figs {
            println!("wrote {}", f.display());
        }
    }
    eprintln!("done in {:.1} s", total.elapsed().as_secs_f64());
    Ok(())
}

fn main() -> std::process::ExitCode {
    match run(Args::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
