//! Seeded random streams (docs/math.md).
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
        // Whole 8-byte words as fixed-size copies (a variable-length copy
        // per word cost 15 % of a PRO run), then the tail: the same bytes.
        let mut words = dst.chunks_exact_mut(8);
        for chunk in &mut words {
            chunk.copy_from_slice(&self.next().to_le_bytes());
        }
        let tail = words.into_remainder();
        if !tail.is_empty() {
            let v = self.next().to_le_bytes();
            let n = tail.len();
            tail.copy_from_slice(&v[..n]);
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
///
/// The ziggurat method of Marsaglia and Tsang (2000) with 256 layers, in the
/// variant `rand_distr::StandardNormal` uses (Doornik 2005: one `u64` gives
/// the layer from its low 8 bits and a uniform in `[-1, 1)` from its high 52
/// bits; about 98.8 % of draws need nothing else). The generator's output is
/// read in bulk, one `u64` per requested value (in chunks of
/// [`NORMAL_CHUNK`]); the rare draws that fall outside the rectangles (the
/// wedges and the tail) take their further `u64`s directly from the
/// generator, right after the chunk they belong to was read. Faster than
/// sampling `StandardNormal` draw by draw. Deterministic given the
/// generator's state; draw many values per call where possible.
pub fn fill_normal<R: rand::Rng + ?Sized>(rng: &mut R, out: &mut [f64]) {
    let zig = &*ZIGGURAT;
    let mut bytes = [0u8; 8 * NORMAL_CHUNK];
    let mut bits = [0u64; NORMAL_CHUNK];
    for chunk in out.chunks_mut(NORMAL_CHUNK) {
        let n = chunk.len();
        rng.fill_bytes(&mut bytes[..8 * n]);
        for (b, c) in bits[..n].iter_mut().zip(bytes.chunks_exact(8)) {
            *b = u64::from_le_bytes(c.try_into().expect("8 bytes"));
        }
        for (v, &b) in chunk.iter_mut().zip(&bits[..n]) {
            let (x, ok) = zig.rectangle(b);
            *v = if ok { x } else { zig.rejected(b, x, rng) };
        }
    }
}

/// Number of values [`fill_normal`] generates per bulk read.
pub const NORMAL_CHUNK: usize = 256;

/// A uniform draw in `(0, 1]` from 53 random bits.
#[inline(always)]
fn open01(bits: u64) -> f64 {
    ((bits >> 11) + 1) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Ziggurat tables: layer edges `x[0..=256]` (`x[1] = R`, `x[256] = 0`,
/// `x[0] = V / f(R)` for the base strip) and `f[i] = exp(-x[i]^2 / 2)`.
struct Ziggurat {
    x: [f64; 257],
    f: [f64; 257],
}

/// Right edge of the base layer (Marsaglia and Tsang 2000, 256 layers).
const ZIG_R: f64 = 3.654_152_885_361_009;
/// Area of every layer.
const ZIG_V: f64 = 0.004_928_673_233_99;

static ZIGGURAT: std::sync::LazyLock<Ziggurat> = std::sync::LazyLock::new(|| {
    let pdf = |x: f64| (-0.5 * x * x).exp();
    let mut x = [0.0; 257];
    x[0] = ZIG_V / pdf(ZIG_R);
    x[1] = ZIG_R;
    for i in 2..256 {
        x[i] = (-2.0 * (ZIG_V / x[i - 1] + pdf(x[i - 1])).ln()).sqrt();
    }
    x[256] = 0.0;
    let mut f = [0.0; 257];
    for i in 0..257 {
        f[i] = pdf(x[i]);
    }
    Ziggurat { x, f }
});

impl Ziggurat {
    /// The candidate `x` of one `u64` and whether it lies inside its layer's
    /// rectangle (accepted without further draws).
    #[inline(always)]
    fn rectangle(&self, bits: u64) -> (f64, bool) {
        let i = (bits & 0xff) as usize;
        // High 52 bits as a float in [2, 4), shifted to [-1, 1).
        let u = f64::from_bits((bits >> 12) | 0x4000_0000_0000_0000) - 3.0;
        let x = u * self.x[i];
        (x, x.abs() < self.x[i + 1])
    }

    /// Finish a draw whose first candidate `x` (from `bits`) was outside its
    /// rectangle: the tail or wedge test, then fresh candidates until one
    /// is accepted.
    #[cold]
    fn rejected<R: rand::Rng + ?Sized>(&self, mut bits: u64, mut x: f64, rng: &mut R) -> f64 {
        loop {
            let i = (bits & 0xff) as usize;
            if i == 0 {
                // The tail beyond R (Marsaglia 1964).
                let neg = x < 0.0;
                loop {
                    let a = open01(rng.next_u64()).ln() / ZIG_R;
                    let b = open01(rng.next_u64()).ln();
                    if -2.0 * b >= a * a {
                        return if neg { a - ZIG_R } else { ZIG_R - a };
                    }
                }
            }
            let y = self.f[i + 1] + (self.f[i] - self.f[i + 1]) * open01(rng.next_u64());
            if y < (-0.5 * x * x).exp() {
                return x;
            }
            bits = rng.next_u64();
            let (nx, ok) = self.rectangle(bits);
            if ok {
                return nx;
            }
            x = nx;
        }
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
    fn normals_have_standard_moments_and_tails() {
        let mut rng = stream(5, "normal-test", 0);
        let n = 1_000_000;
        let mut z = vec![0.0; n];
        // Odd chunk sizes: blocks are discarded between calls.
        for c in z.chunks_mut(777) {
            fill_normal(&mut rng, c);
        }
        let mean = z.iter().sum::<f64>() / n as f64;
        let var = z.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64;
        let kurt = z.iter().map(|v| (v - mean).powi(4)).sum::<f64>() / n as f64 / (var * var);
        assert!(
            mean.abs() < 0.005 && (var - 1.0).abs() < 0.005,
            "{mean} {var}"
        );
        assert!((kurt - 3.0).abs() < 0.03, "kurtosis {kurt}");
        // P(|z| > 1) = 0.3173, P(|z| > 2) = 0.0455, P(|z| > 3.7) = 2.16e-4
        // (the ziggurat's tail starts at 3.654).
        let frac = |c: f64| z.iter().filter(|v| v.abs() > c).count() as f64 / n as f64;
        assert!((frac(1.0) - 0.3173).abs() < 0.002);
        assert!((frac(2.0) - 0.0455).abs() < 0.001);
        assert!((frac(3.7) - 2.16e-4).abs() < 6e-5, "{}", frac(3.7));
        let mut a = vec![0.0; 10];
        let mut b = vec![0.0; 10];
        fill_normal(&mut stream(1, "x", 0), &mut a);
        fill_normal(&mut stream(1, "x", 0), &mut b);
        assert_eq!(a, b);
    }

    #[test]
    fn bytes_are_the_words_in_little_endian_order() {
        // 8k + r bytes: k whole words, then the first r bytes of one more.
        for len in [0usize, 3, 8, 21, 64] {
            let mut got = vec![0u8; len];
            Rng::from_state([1, 2, 3, 4]).fill_bytes(&mut got);
            let mut r = Rng::from_state([1, 2, 3, 4]);
            let want: Vec<u8> = (0..len.div_ceil(8))
                .flat_map(|_| r.next().to_le_bytes())
                .take(len)
                .collect();
            assert_eq!(got, want, "{len} bytes");
        }
        let mut b = [0u8; 8];
        Rng::from_state([1, 2, 3, 4]).fill_bytes(&mut b);
        assert_eq!(u64::from_le_bytes(b), 41943041);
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
