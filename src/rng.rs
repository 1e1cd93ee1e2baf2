//! Deterministic random streams.
//!
//! Every random choice in the crate draws from a stream derived from the master seed, a stage tag
//! and an item index: `stream(seed, Stage::Procedural, index)`. Streams are independent of thread
//! count and of the order in which items are processed, so a run is reproducible bit for bit and
//! shards can be made on different machines.

use crate::math::Portable as _;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;

pub use rand::{Rng, RngExt};

/// The stage a random stream belongs to; each stage has its own tag so streams never collide.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u64)]
pub enum Stage {
    /// Procedural object generation (index: category and instance).
    Procedural = 1,
    /// Surface sampling of object point clouds (index: object content hash).
    ObjectCloud = 2,
    /// Hand surface points and contact candidates (index: hand name hash).
    HandPoints = 3,
    /// Grasp synthesis (index: object, grasp).
    Grasp = 4,
    /// Scene building (index: scene).
    Scene = 5,
    /// Learning: data order, augmentation and latent noise (index: epoch, item).
    Learn = 6,
}

/// SplitMix64 finaliser: a bijective 64-bit mixer.
pub fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// FNV-1a 64-bit hash of bytes: stable across platforms and releases (unlike `DefaultHasher`).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// A seeded ChaCha8 stream for `(master_seed, stage, index)`.
pub fn stream(master_seed: u64, stage: Stage, index: u64) -> ChaCha8Rng {
    let s = mix64(mix64(master_seed ^ mix64(stage as u64)) ^ index);
    let mut key = [0u8; 32];
    let mut x = s;
    for chunk in key.chunks_mut(8) {
        x = mix64(x);
        chunk.copy_from_slice(&x.to_le_bytes());
    }
    ChaCha8Rng::from_seed(key)
}

/// The concrete RNG type of every stream.
pub type StreamRng = ChaCha8Rng;

/// A standard normal draw (Box–Muller, one uniform pair per draw).
pub fn standard_normal(rng: &mut StreamRng) -> f64 {
    let u1 = rng.random::<f64>().max(1e-300);
    let u2 = rng.random::<f64>();
    (-2.0 * u1.ln_p()).sqrt() * (std::f64::consts::TAU * u2).cos_p()
}

/// `k` distinct indices of `0..n` by a partial Fisher–Yates shuffle, in draw order (all of
/// them, in order and without drawing, when `k >= n`).
pub fn sample_indices(n: usize, k: usize, rng: &mut StreamRng) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..n).collect();
    if k >= n {
        return idx;
    }
    for i in 0..k {
        let j = rng.random_range(i..n);
        idx.swap(i, j);
    }
    idx.truncate(k);
    idx
}

/// Shuffle a slice in place (Fisher–Yates, from the back).
pub fn shuffle<T>(v: &mut [T], rng: &mut StreamRng) {
    for i in (1..v.len()).rev() {
        let j = rng.random_range(0..=i);
        v.swap(i, j);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a: Vec<u64> = (0..4)
            .map(|_| 0)
            .scan(stream(7, Stage::Grasp, 3), |r, _| Some(r.next_u64()))
            .collect();
        let b: Vec<u64> = (0..4)
            .map(|_| 0)
            .scan(stream(7, Stage::Grasp, 3), |r, _| Some(r.next_u64()))
            .collect();
        let c: Vec<u64> = (0..4)
            .map(|_| 0)
            .scan(stream(7, Stage::Grasp, 4), |r, _| Some(r.next_u64()))
            .collect();
        let d: Vec<u64> = (0..4)
            .map(|_| 0)
            .scan(stream(7, Stage::Scene, 3), |r, _| Some(r.next_u64()))
            .collect();
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_ne!(a, d);
    }
}
