//! Seeded random streams (SPEC §3.1).
//!
//! Every random draw in proguide comes from a stream derived from
//! `(seed, purpose, index)`: a ChaCha8 generator keyed by the seed, a hash of
//! the purpose string and the index. Different purposes (the environment
//! sequence of the self-improvement loop, each PRO run, the held-out set) and
//! different indices never share a stream, and because parallel work draws
//! from its own stream, results do not depend on the number of threads.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The generator used throughout the library.
pub type Rng = ChaCha8Rng;

/// FNV-1a hash of a purpose string (stable across platforms and releases).
fn fnv1a(s: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in s.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// The random stream for `(seed, purpose, index)`.
pub fn stream(seed: u64, purpose: &str, index: u64) -> Rng {
    let mut key = [0u8; 32];
    key[0..8].copy_from_slice(&seed.to_le_bytes());
    key[8..16].copy_from_slice(&fnv1a(purpose).to_le_bytes());
    key[16..24].copy_from_slice(&index.to_le_bytes());
    key[24..32].copy_from_slice(b"proguide");
    ChaCha8Rng::from_seed(key)
}

/// Fill `out` with independent standard normal draws.
pub fn fill_normal<R: rand::Rng + ?Sized>(rng: &mut R, out: &mut [f64]) {
    use rand::RngExt;
    for v in out.iter_mut() {
        *v = rng.sample(rand_distr::StandardNormal);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngExt;

    #[test]
    fn streams_differ_by_purpose_and_index_and_repeat() {
        let a: u64 = stream(0, "pro", 0).random();
        let b: u64 = stream(0, "pro", 1).random();
        let c: u64 = stream(0, "env", 0).random();
        let d: u64 = stream(1, "pro", 0).random();
        let a2: u64 = stream(0, "pro", 0).random();
        assert_eq!(a, a2);
        assert!(a != b && a != c && a != d && b != c);
    }
}
