//! Seeded random streams (SPEC §3.1).
//!
//! Every random draw in proguide comes from a stream derived from
//! `(seed, purpose, index)`: a ChaCha8 block keyed by the seed, a hash of the
//! purpose string and the index seeds a xoshiro256++ generator (fast enough
//! for the millions of normal draws of an experiment; ChaCha8 alone cost a
//! third of a relevance computation). Different purposes (the environment
//! sequence of the self-improvement loop, each PRO run, the held-out set) and
//! different indices never share a stream, and because parallel work draws
//! from its own stream, results do not depend on the number of threads. The
//! generators are fully specified here, so results are the same on every
//! platform and release of the dependencies that keep their algorithms.

use rand::rand_core::TryRng;
use rand::{Rng as _, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::convert::Infallible;

/// The generator used throughout the library: xoshiro256++ (Blackman and
/// Vigna), seeded from a ChaCha8 stream by [`stream`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rng {
    s: [u64; 4],
}

impl Rng {
    /// A generator from a 256-bit state (an all-zero state is replaced by a fixed non-zero one).
    pub fn from_state(mut s: [u64; 4]) -> Self {
        if s == [0; 4] {
            s = [
                0x9e37_79b9_7f4a_7c15,
                0xbf58_476d_1ce4_e5b9,
                0x94d0_49bb_1331_11eb,
                1,
            ];
        }
        Rng { s }
    }

    #[inline]
    fn next(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }
}

impl TryRng for Rng {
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
    let mut c = ChaCha8Rng::from_seed(key);
    Rng::from_state([c.next_u64(), c.next_u64(), c.next_u64(), c.next_u64()])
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
    fn xoshiro_reference_values() {
        // Reference output of xoshiro256++ for state [1, 2, 3, 4] (the authors' C code).
        let mut r = Rng::from_state([1, 2, 3, 4]);
        let v: Vec<u64> = (0..3).map(|_| r.next()).collect();
        assert_eq!(v, [41943041, 58720359, 3588806011781223]);
    }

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
