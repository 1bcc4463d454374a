//! `jetsde stability`: the mean-square stability region of every scheme on
//! `dX = λX dt + μX dW` and the stationary-variance ratio on the stiff OU, measured by
//! simulation and drawn against the closed forms ([`crate::study::stability`]).

use std::path::PathBuf;
use std::time::Instant;

use crate::error::{Error, Result};
use crate::report::{self, CsvOut};
use crate::report::stability::{MS_HEADER, OU_HEADER, boundary_summary, ms_cells, ou_cells, plot_ou, plot_region};
use crate::scheme::SchemeName;
use crate::study::Progress;
use crate::study::stability::{self, MsConfig, MsPoint, OuVarianceConfig};

/// Options of `jetsde stability`.
#[derive(Debug, clap::Args)]
pub struct StabilityArgs {
    /// Output directory (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// Comma-separated schemes (default: every scheme, the θ-schemes at θ = 0.5 and 1).
    #[arg(long, value_delimiter = ',')]
    pub schemes: Option<Vec<String>>,
    /// Grid points in λh, at the cell centres of (-LAMBDA_MAX, 0).
    #[arg(long, default_value_t = 40)]
    pub nx: usize,
    /// Grid points in μ²h, from 0 to MU2_MAX inclusive (the default 40 makes the spacing
    /// 4/39, so that no grid point lies exactly on the boundaries of EM or θ-EM, where the
    /// measured and analytic answers are a coin toss).
    #[arg(long, default_value_t = 40)]
    pub ny: usize,
    /// Extent of the grid in -λh.
    #[arg(long, default_value_t = 4.0)]
    pub lambda_max: f64,
    /// Extent of the grid in μ²h.
    #[arg(long, default_value_t = 4.0)]
    pub mu2_max: f64,
    /// Increment pairs per grid point for the stratified Monte-Carlo E R² (the same ones at every point).
    #[arg(long, default_value_t = 4000)]
    pub samples: usize,
    /// Comma-separated λh values of the OU stationary-variance study
    /// (default -0.1,-0.5,-1,-1.5,-1.9,-3,-10,-100,-1000).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub ou_lambda_h: Option<Vec<f64>>,
    /// Independent chains per OU point.
    #[arg(long, default_value_t = 16)]
    pub chains: usize,
    /// Target relative standard error of each OU ratio (sets the chain length).
    #[arg(long, default_value_t = 0.01)]
    pub rel_se: f64,
    /// Cap on the sampled steps per OU chain.
    #[arg(long, default_value_t = 200_000)]
    pub max_steps: u64,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// Run the command.
pub fn run(a: &StabilityArgs) -> Result<()> {
    let start = Instant::now();
    let schemes = match &a.schemes {
        Some(names) => names.iter().filter(|s| !s.trim().is_empty()).map(|s| SchemeName::parse(s)).collect::<Result<Vec<_>>>()?,
        None => SchemeName::EVERY.to_vec(),
    };
    if schemes.is_empty() {
        return Err(Error::invalid("--schemes", "", "name at least one scheme"));
    }
    if a.nx == 0 || a.ny == 0 {
        return Err(Error::invalid("--nx/--ny", format!("{}/{}", a.nx, a.ny), "both must be at least 1"));
    }
    if !(a.lambda_max > 0.0 && a.lambda_max.is_finite()) || !(a.mu2_max >= 0.0 && a.mu2_max.is_finite()) {
        return Err(Error::invalid("--lambda-max/--mu2-max", format!("{}/{}", a.lambda_max, a.mu2_max), "need lambda-max > 0 and mu2-max ≥ 0"));
    }
    std::fs::create_dir_all(&a.out).map_err(|e| Error::io(&a.out, e))?;
    let ms_cfg = MsConfig::grid(schemes.clone(), a.nx, a.ny, a.lambda_max, a.mu2_max, a.samples, a.seed);
    let mut ou_cfg = OuVarianceConfig::standard(schemes.clone(), a.seed);
    if let Some(l) = &a.ou_lambda_h {
        ou_cfg.lambda_h = l.clone();
    }
    ou_cfg.chains = a.chains;
    ou_cfg.rel_se = a.rel_se;
    ou_cfg.max_steps = a.max_steps;

    let progress = Progress::bar(0, "");
    let ms = stability::ms_region(&ms_cfg, &progress)?;
    let mut csv = CsvOut::create(a.out.join("ms_region.csv"), MS_HEADER)?;
    for p in &ms {
        csv.row(ms_cells(p))?;
    }
    csv.finish()?;
    let mut figures = Vec::new();
    for s in &schemes {
        let label = s.to_string();
        let pts: Vec<&MsPoint> = ms.iter().filter(|p| p.scheme == label).collect();
        let file = format!("ms_region_{}.svg", label.replace(':', "_"));
        plot_region(&a.out.join(&file), *s, &pts, &ms_cfg)?;
        figures.push(file);
    }
    let ou = stability::ou_variance(&ou_cfg, &progress)?;
    progress.finish();
    let mut csv = CsvOut::create(a.out.join("ou_variance.csv"), OU_HEADER)?;
    for p in &ou {
        csv.row(ou_cells(p))?;
    }
    csv.finish()?;
    plot_ou(&a.out.join("ou_variance.svg"), &schemes, &ou)?;
    figures.push("ou_variance.svg".into());

    let summary = boundary_summary(&ms);
    let meta = serde_json::json!({
        "command": "stability",
        "ms_region": ms_cfg,
        "ou_variance": ou_cfg,
        "ou_problem": "stiff-ou (T2): lambda = -1e6, sigma = 1e3, V = 0.5, h = lambda_h / lambda",
        "decision_rule": "measured_stable iff the Monte-Carlo mean of X_1^2 over the increment pairs, one step from X_0 = 1 at h = 1, is below 1; decided iff it is more than 1.96 standard errors from 1; mu > 0",
        "mismatches": summary,
        "figures": figures,
        "run": report::run_facts(start.elapsed().as_secs_f64()),
    });
    report::write_json(a.out.join("meta.json"), &meta)?;
    println!("stability: wrote {} and {} ({} grid rows, {} OU rows)", a.out.join("ms_region.csv").display(), a.out.join("ou_variance.csv").display(), ms.len(), ou.len());
    for (scheme, n, mism) in summary.iter().map(|v| (v["scheme"].as_str().unwrap_or(""), v["points"].as_u64().unwrap_or(0), v["mismatches"].as_u64().unwrap_or(0))) {
        println!("  {scheme:<18} {n:>5} grid points, measured ≠ analytic at {mism}");
    }
    Ok(())
}
