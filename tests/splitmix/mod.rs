//! A small deterministic generator (SplitMix64) for "random" test states, shared by test
//! files (`mod splitmix;`).

#![allow(dead_code)]

/// SplitMix64.
pub struct SplitMix(pub u64);

impl SplitMix {
    /// Uniform on [0, 1) (53 bits).
    pub fn u01(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform on (−1, 1): `2 u01 − 1`.
    pub fn sym(&mut self) -> f64 {
        self.u01() * 2.0 - 1.0
    }
}
