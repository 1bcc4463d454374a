//! Jet states shared by test files (`mod jet_states;`).

#![allow(dead_code)]

use jetsde::jet::model::JetModel;

/// A bent, moving, stressed chain (no bead on the axis, every velocity and stress nonzero):
/// bead k's (y, z) = l (0.3 sin 1.7k, 0.2 cos 2.3k), velocity component c 0.05 sin 1.3(k + c),
/// stress 300 cos 0.9k Pa; x is left as the model set it.
pub fn bent_state(model: &JetModel, x: &mut [f64]) {
    let n = model.n();
    let l = model.material.segment_length;
    for k in 1..=n {
        let s = k as f64;
        x[3 * (k - 1) + 1] = 0.3 * l * (1.7 * s).sin();
        x[3 * (k - 1) + 2] = 0.2 * l * (2.3 * s).cos();
        for c in 0..3 {
            x[3 * n + 3 * (k - 1) + c] = 0.05 * ((s + c as f64) * 1.3).sin();
        }
        x[6 * n + k - 1] = 300.0 * (0.9 * s).cos();
    }
}
