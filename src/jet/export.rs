//! Snapshot export: XYZ (VMD, OVITO) and legacy-VTK polyline (ParaView).
//!
//! Both write the nozzle point followed by the jet beads from the nozzle outward, positions in
//! metres. The XYZ comment line carries the time and the bead count; element names are `N`
//! (nozzle), `F` (frozen) and `B` (free bead). The VTK file is one polyline through all points
//! with point data `frozen` (0/1) and `radius` (the local fibre radius `a_k = √(V_k/(π l_k))`,
//! the nozzle radius for the nozzle point).

use std::path::Path;

use super::model::JetModel;
use crate::error::Result;

fn points(model: &JetModel, x: &[f64], t: f64) -> Vec<([f64; 3], bool, f64)> {
    let n = model.n();
    let r0 = model.nozzle.position(t);
    let mut out = vec![([r0.x, r0.y, r0.z], false, model.material.nozzle_radius)];
    let mut prev = r0;
    for k in 1..=n {
        let r = JetModel::r(x, k);
        let l = (r - prev).norm();
        let a = (model.beads.volume[k - 1] / (std::f64::consts::PI * l)).sqrt();
        out.push(([r.x, r.y, r.z], model.beads.frozen[k - 1], a));
        prev = r;
    }
    out
}

/// Write an XYZ frame of the jet at time `t`.
pub fn write_xyz(path: &Path, model: &JetModel, x: &[f64], t: f64) -> Result<()> {
    let pts = points(model, x, t);
    let mut s = format!("{}\njetsde {} t={:e} s (metres; N nozzle, F frozen, B bead)\n", pts.len(), model.name, t);
    for (i, (p, frozen, _)) in pts.iter().enumerate() {
        let el = if i == 0 { "N" } else if *frozen { "F" } else { "B" };
        s.push_str(&format!("{el} {:e} {:e} {:e}\n", p[0], p[1], p[2]));
    }
    crate::output::write_atomic(path, s.as_bytes())
}

/// Write a legacy-VTK polyline of the jet at time `t`.
pub fn write_vtk(path: &Path, model: &JetModel, x: &[f64], t: f64) -> Result<()> {
    let pts = points(model, x, t);
    let n = pts.len();
    let mut s = format!("# vtk DataFile Version 3.0\njetsde {} t={:e} s\nASCII\nDATASET POLYDATA\nPOINTS {n} double\n", model.name, t);
    for (p, _, _) in &pts {
        s.push_str(&format!("{:e} {:e} {:e}\n", p[0], p[1], p[2]));
    }
    s.push_str(&format!("LINES 1 {}\n{n}", n + 1));
    for i in 0..n {
        s.push_str(&format!(" {i}"));
    }
    s.push_str(&format!("\nPOINT_DATA {n}\nSCALARS frozen int 1\nLOOKUP_TABLE default\n"));
    for (_, f, _) in &pts {
        s.push_str(if *f { "1\n" } else { "0\n" });
    }
    s.push_str("SCALARS radius double 1\nLOOKUP_TABLE default\n");
    for (_, _, a) in &pts {
        s.push_str(&format!("{a:e}\n"));
    }
    crate::output::write_atomic(path, s.as_bytes())
}
