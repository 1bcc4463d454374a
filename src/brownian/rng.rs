//! Keyed counter-based random numbers: the only source of randomness in jetsde.
//!
//! Every Gaussian the Brownian paths use is a pure function of a 64-bit key
//! (seed, trajectory, noise component, tree node, …) and a small counter. This makes the
//! noise independent of query order, step sequence, rejections and thread count.
//!
//! Construction: keys are combined with the SplitMix64 finaliser (Stafford's "Mix13"), a
//! bijective avalanche mixer; the stream for key `k` is the SplitMix64 sequence started at
//! state `mix(k)`. Two streams overlap only if their start states differ by a small multiple
//! of the Weyl increment, which for hashed keys and the handful of draws per key used here
//! has probability ~ 2⁻⁶⁰. Normals come from `rand_distr`'s ziggurat sampler.

use rand_core::{Infallible, TryRng};
use rand_distr::{Distribution, StandardNormal};

const GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// SplitMix64 finaliser: a bijective 64-bit mixer with full avalanche.
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Combine a key with one more field (order-sensitive).
#[inline]
pub fn combine(key: u64, field: u64) -> u64 {
    combine_mixed(key, mix_field(field))
}

/// The field's half of [`combine`], `mix64(field + γ)`: shared by every key combined with the
/// same field, so a caller combining many keys with one field computes it once.
#[inline]
pub fn mix_field(field: u64) -> u64 {
    mix64(field.wrapping_add(GAMMA))
}

/// [`combine`] from the field's [`mix_field`]: `combine(k, f) = combine_mixed(k, mix_field(f))`.
#[inline]
pub fn combine_mixed(key: u64, mixed_field: u64) -> u64 {
    mix64(key ^ mixed_field)
}

/// Key of trajectory `index` of a run with `seed`: fixed by the trajectory's global index,
/// never by the worker that computes it.
#[inline]
pub fn trajectory_key(seed: u64, index: u64) -> u64 {
    combine(combine(0x6A65_7473_6465_u64, seed), index) // "jetsde"
}

/// A short keyed SplitMix64 stream, implementing `rand_core::Rng` for the samplers.
#[derive(Debug)]
pub struct KeyedRng {
    state: u64,
}

impl KeyedRng {
    /// Stream for `key`.
    #[inline]
    pub fn new(key: u64) -> Self {
        KeyedRng { state: mix64(key) }
    }

    /// Next standard normal.
    #[inline]
    pub fn normal(&mut self) -> f64 {
        StandardNormal.sample(self)
    }

    #[inline]
    fn next(&mut self) -> u64 {
        self.state = self.state.wrapping_add(GAMMA);
        mix64(self.state)
    }
}

impl TryRng for KeyedRng {
    type Error = Infallible;
    #[inline]
    fn try_next_u32(&mut self) -> Result<u32, Infallible> {
        Ok((self.next() >> 32) as u32)
    }
    #[inline]
    fn try_next_u64(&mut self) -> Result<u64, Infallible> {
        Ok(self.next())
    }
    fn try_fill_bytes(&mut self, dst: &mut [u8]) -> Result<(), Infallible> {
        for chunk in dst.chunks_mut(8) {
            let v = self.next().to_le_bytes();
            chunk.copy_from_slice(&v[..chunk.len()]);
        }
        Ok(())
    }
}
