//! The Coulomb benches' point cloud (`coulomb.rs`, `coulomb_cpu.rs`, `coulomb_split.rs`): `n`
//! points uniform in the unit cube, charges in [0.5, 1.5), radii in [0.01, 0.11), from a
//! keyed stream fixed by `n`, so every bench times the same states.

use jetsde::brownian::rng::KeyedRng;
use rand_core::Rng;

/// Structure-of-arrays points, as `Coulomb::forces` takes them.
pub struct Cloud {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub z: Vec<f64>,
    pub q: Vec<f64>,
    pub a: Vec<f64>,
}

/// The cloud of `n` points (five uniforms per point, in the order x, y, z, q, a).
pub fn cloud(n: usize) -> Cloud {
    let mut rng = KeyedRng::new(0xC0u64 ^ n as u64);
    let mut u = || (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
    let mut s = Cloud { x: vec![], y: vec![], z: vec![], q: vec![], a: vec![] };
    for _ in 0..n {
        s.x.push(u());
        s.y.push(u());
        s.z.push(u());
        s.q.push(0.5 + u());
        s.a.push(0.01 + 0.1 * u());
    }
    s
}
