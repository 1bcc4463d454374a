//! Splitting a study across processes (`--shard I/N`) and recognising its pieces again
//! (`jetsde merge`): which global indices a shard runs, and a fingerprint of everything that
//! must agree between the shards of one run.

use crate::error::{Error, Result};

/// Shard `index` of `count`: it runs the items (trajectories, sweep trajectories) whose global
/// index `k` has `k mod count = index`. An item's noise is fixed by its global index, so the
/// shards of any `count` together run exactly the items of one unsharded run, with the same
/// Brownian paths.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Shard {
    /// `I`, `0 ≤ I < N`.
    pub index: u64,
    /// `N ≥ 1`.
    pub count: u64,
}

impl Shard {
    /// Parse `I/N` (as given to `--shard`).
    pub fn parse(s: &str) -> Result<Self> {
        let bad = |why: &str| Error::invalid("--shard", s, format!("{why}; give I/N with 0 <= I < N, e.g. 0/4 (shard 0 of 4)"));
        let (i, n) = s.split_once('/').ok_or_else(|| bad("not of the form I/N"))?;
        let i: u64 = i.trim().parse().map_err(|_| bad("I is not a whole number"))?;
        let n: u64 = n.trim().parse().map_err(|_| bad("N is not a whole number"))?;
        if n == 0 {
            return Err(bad("N must be at least 1"));
        }
        if i >= n {
            return Err(bad("I must be below N (shards count from 0)"));
        }
        Ok(Shard { index: i, count: n })
    }

    /// Whether the item of global index `k` belongs to this shard.
    pub fn holds(&self, k: u64) -> bool {
        k % self.count == self.index
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// 64-bit FNV-1a of `bytes`, as 16 hex digits: a fingerprint that is the same on every
/// machine and build (std's hashers promise neither), to tell whether two shards ran the same
/// thing. Not a cryptographic hash.
pub fn fingerprint(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// Parse the `I/N` of a shard given as an `Option<String>` flag.
pub fn parse_flag(s: Option<&str>) -> Result<Option<Shard>> {
    s.map(Shard::parse).transpose()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_the_indices() {
        for n in 1..6 {
            for k in 0..40u64 {
                let owners: Vec<u64> = (0..n).filter(|&i| Shard { index: i, count: n }.holds(k)).collect();
                assert_eq!(owners.len(), 1, "item {k} of N = {n}: owners {owners:?}");
            }
        }
        assert_eq!(Shard::parse("2/4").unwrap(), Shard { index: 2, count: 4 });
        for bad in ["4/4", "1/0", "x/2", "3", "-1/2"] {
            assert!(Shard::parse(bad).is_err(), "{bad} accepted");
        }
    }

    #[test]
    fn fingerprint_is_fnv1a() {
        // FNV-1a 64 of "a" is the published test vector af63dc4c8601ec8c.
        assert_eq!(fingerprint(b"a"), "af63dc4c8601ec8c");
        assert_eq!(fingerprint(b""), "cbf29ce484222325");
    }
}
