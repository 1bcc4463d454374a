//! Writing the late observables: `stationary.csv`, the radial and axial profiles, the
//! deposition map, the fibre-radius histogram, the bead density (CSV and VTK), and their SVG
//! figures (drawn by [`crate::plot::maps`]). The writers live with the jet (a run writes its
//! window when it ends, even after an error) and use only the crate's low-level output and
//! chart primitives.

use super::*;

impl Observations {
    /// Write every present observable into `dir` (CSV, plus VTK for the density field and
    /// SVG figures). `label` titles the figures. Unless `complete` (the run or one of the
    /// ensemble's trajectories stopped with an error), the CSVs keep their `.partial` names.
    pub fn write(&self, dir: &Path, label: &str, complete: bool) -> Result<()> {
        if self.stationary.is_some() {
            let mut c = CsvOut::create(dir.join("stationary.csv"), &["observable", "unit", "mean", "sd_pooled", "se", "trajectories", "samples"])?;
            for (name, unit, mean, sd, se, nt, ns) in self.stationary_rows() {
                c.row([name.to_string(), unit.to_string(), num(mean), num(sd), num(se), nt.to_string(), ns.to_string()])?;
            }
            c.close(complete)?;
        }
        if let Some(bins) = &self.profiles {
            let mut c = CsvOut::create(
                dir.join("profiles.csv"),
                &["s_low", "s_high", "radius_median_m", "radius_q25_m", "radius_q75_m", "radius_samples", "radius_out_of_range", "curvature_mean_per_m", "curvature_median_per_m", "curvature_q25_per_m", "curvature_q75_per_m", "curvature_samples"],
            )?;
            let nb = bins.len() as f64;
            let mut med = Vec::new();
            let mut kap = Vec::new();
            for (i, b) in bins.iter().enumerate() {
                let (lo, hi) = (i as f64 / nb, (i + 1) as f64 / nb);
                let (r50, r25, r75) = (b.radius.quantile(0.5), b.radius.quantile(0.25), b.radius.quantile(0.75));
                let (k50, k25, k75) = (b.curvature.quantile(0.5), b.curvature.quantile(0.25), b.curvature.quantile(0.75));
                c.row([
                    num(lo),
                    num(hi),
                    num(r50),
                    num(r25),
                    num(r75),
                    b.radius.total().to_string(),
                    b.radius.out_of_range().to_string(),
                    num(b.curvature_moments.mean_or_nan()),
                    num(k50),
                    num(k25),
                    num(k75),
                    b.curvature_moments.n.to_string(),
                ])?;
                let s = 0.5 * (lo + hi);
                med.push((s, r50 * 1e6, r25 * 1e6, r75 * 1e6));
                kap.push((s, k50, k25, k75));
            }
            c.close(complete)?;
            if med.iter().any(|p| p.1.is_finite()) {
                crate::plot::maps::lines(
                    &dir.join("profiles_radius.svg"),
                    &format!("{label}: jet radius along s (median, IQR)"),
                    "s (0 = nozzle, 1 = collector)",
                    "radius a (µm)",
                    &[("median radius", med)],
                    false,
                )?;
            }
            if kap.iter().any(|p| p.1.is_finite() && p.1 > 0.0) {
                crate::plot::maps::lines(&dir.join("profiles_curvature.svg"), &format!("{label}: curvature along s (median, IQR)"), "s", "curvature κ (1/m)", &[("median κ", kap)], true)?;
            }
        }
        if let Some(d) = &self.density {
            write_density(dir, d, complete)?;
            // A projection on (x, y) for a quick look: the cone seen from the side.
            let (nx, ny, nz) = (d.dims[0], d.dims[1], d.dims[2]);
            let mut proj = vec![0u64; nx * ny];
            for k in 0..nz {
                for j in 0..ny {
                    for i in 0..nx {
                        proj[i + nx * j] += d.counts[i + nx * (j + ny * k)] as u64;
                    }
                }
            }
            if d.inside > 0 {
                let tot = d.inside as f64;
                let vals: Vec<f64> = proj.iter().map(|&c| c as f64 / tot).collect();
                crate::plot::maps::heatmap(
                    &dir.join("density_xy.svg"),
                    &format!("{label}: bead density projected on (x, y)"),
                    ("x (cm)", d.origin[0] * 100.0, (d.origin[0] + nx as f64 * d.cell) * 100.0, nx),
                    ("y (cm)", d.origin[1] * 100.0, (d.origin[1] + ny as f64 * d.cell) * 100.0, ny),
                    &vals,
                )?;
            }
        }
        if let Some(m) = &self.deposition {
            let tot = m.inside();
            let mut c = CsvOut::create(dir.join("deposition.csv"), &["y_m", "z_m", "count", "probability"])?;
            for iz in 0..m.side {
                for iy in 0..m.side {
                    let cnt = m.counts[iy + m.side * iz];
                    let p = if tot > 0 { cnt as f64 / tot as f64 } else { f64::NAN };
                    c.row([num(-m.half_width + (iy as f64 + 0.5) * m.cell), num(-m.half_width + (iz as f64 + 0.5) * m.cell), cnt.to_string(), num(p)])?;
                }
            }
            c.close(complete)?;
            if tot > 0 {
                let vals: Vec<f64> = m.counts.iter().map(|&c| c as f64 / tot as f64).collect();
                let w = m.half_width * 100.0;
                crate::plot::maps::heatmap(&dir.join("deposition.svg"), &format!("{label}: deposition on the collector"), ("y (cm)", -w, w, m.side), ("z (cm)", -w, w, m.side), &vals)?;
            }
        }
        if let Some(h) = &self.fibre_radius {
            let tot: u64 = h.counts.iter().sum::<u64>() + h.over;
            let nb = h.counts.len() as f64;
            let w = h.max / nb;
            let mut c = CsvOut::create(dir.join("fibre_radius.csv"), &["radius_low_m", "radius_high_m", "count", "probability", "density_per_m"])?;
            let mut pts = Vec::new();
            for (i, &k) in h.counts.iter().enumerate() {
                let p = if tot > 0 { k as f64 / tot as f64 } else { f64::NAN };
                c.row([num(i as f64 * w), num((i + 1) as f64 * w), k.to_string(), num(p), num(p / w)])?;
                pts.push(((i as f64 + 0.5) * w * 1e6, p, p, p));
            }
            c.row([num(h.max), "inf".into(), h.over.to_string(), num(if tot > 0 { h.over as f64 / tot as f64 } else { f64::NAN }), "nan".into()])?;
            c.close(complete)?;
            if tot > 0 {
                crate::plot::maps::lines(&dir.join("fibre_radius.svg"), &format!("{label}: deposited fibre radius"), "radius (µm)", "probability per bin", &[("fibres", pts)], false)?;
            }
        }
        Ok(())
    }
}

/// `density.csv` (non-empty cells only) and `density.vtk` (legacy VTK STRUCTURED_POINTS,
/// cell data, binary big-endian float32 as the format requires; ParaView draws the paper's
/// ρ̃ = 0.001 isosurface from it after a cell-to-point filter).
fn write_density(dir: &Path, d: &Density, complete: bool) -> Result<()> {
    let tot = d.inside.max(1) as f64;
    let mut c = CsvOut::create(dir.join("density.csv"), &["i", "j", "k", "x_m", "y_m", "z_m", "count", "probability"])?;
    let (nx, ny) = (d.dims[0], d.dims[1]);
    for (idx, &cnt) in d.counts.iter().enumerate() {
        if cnt == 0 {
            continue;
        }
        let (i, j, k) = (idx % nx, (idx / nx) % ny, idx / (nx * ny));
        let centre = |a: usize, o: f64| o + (a as f64 + 0.5) * d.cell;
        c.row([i.to_string(), j.to_string(), k.to_string(), num(centre(i, d.origin[0])), num(centre(j, d.origin[1])), num(centre(k, d.origin[2])), cnt.to_string(), num(cnt as f64 / tot)])?;
    }
    c.close(complete)?;
    let path = dir.join("density.vtk");
    let io = |e| Error::io(&path, e);
    let mut w: Vec<u8> = Vec::new();
    write!(
        w,
        "# vtk DataFile Version 3.0\njetsde bead density (probability per cell; inside {} outside {})\nBINARY\nDATASET STRUCTURED_POINTS\nDIMENSIONS {} {} {}\nORIGIN {} {} {}\nSPACING {} {} {}\nCELL_DATA {}\nSCALARS probability float 1\nLOOKUP_TABLE default\n",
        d.inside, d.outside, d.dims[0] + 1, d.dims[1] + 1, d.dims[2] + 1, d.origin[0], d.origin[1], d.origin[2], d.cell, d.cell, d.cell, d.counts.len()
    )
    .map_err(io)?;
    for &cnt in &d.counts {
        w.write_all(&((cnt as f64 / tot) as f32).to_be_bytes()).map_err(io)?;
    }
    w.write_all(b"\n").map_err(io)?;
    // (The CSV above says whether the window is complete; the VTK is written whole.)
    crate::output::write_atomic(&path, &w)
}
