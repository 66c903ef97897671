//! Counter-based, platform-independent randomness for scene generation.
//!
//! Every draw goes through [`SceneRng::uniform`] (or its bulk form,
//! [`SceneRng::fill_uniforms`]), which maps 53 bits of a ChaCha20 word to
//! `[0, 1)` by our own arithmetic, so scenes do not depend on how a `rand` release happens to
//! implement float or range sampling. The key is a SHA-256 of a human-readable tag; distinct
//! purposes (emitters, spheres, albedo, labels) use distinct ChaCha streams, so adding draws to
//! one purpose never shifts another.

use rand_chacha::ChaCha20Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};
use sha2::{Digest, Sha256};

/// A 64-bit word's top 53 bits as a uniform on `[0, 1)` (exact: every value is a multiple of
/// 2^-53).
#[inline(always)]
fn unit(word: u64) -> f64 {
    (word >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// One independent stream of scene randomness.
#[derive(Clone)]
pub struct SceneRng(ChaCha20Rng);

/// What a stream is used for; the discriminant is the ChaCha stream number.
#[derive(Clone, Copy, Debug)]
pub enum Stream {
    Emitters = 1,
    Spheres = 2,
    Appearance = 3,
    Labels = 4,
    Motion = 5,
    Relight = 6,
}

impl SceneRng {
    /// The stream `stream` of the key derived from `tag` (e.g. `floor36/v1/scene/17`).
    pub fn new(tag: &str, stream: Stream) -> Self {
        let seed: [u8; 32] = Sha256::digest(tag.as_bytes()).into();
        let mut rng = ChaCha20Rng::from_seed(seed);
        rng.set_stream(stream as u64);
        SceneRng(rng)
    }

    /// Uniform on `[0, 1)` with 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        unit(self.0.next_u64())
    }

    /// `out.len()` draws of [`SceneRng::uniform`] into `out`, bit for bit, in bulk: ChaCha's
    /// words are generated as bytes and each little-endian pair is the word `next_u64` would
    /// return (a frame's common random numbers spent ~70 instructions a uniform one call at a
    /// time).
    pub fn fill_uniforms(&mut self, out: &mut [f64]) {
        let mut bytes = [0u8; 8 * 64];
        for chunk in out.chunks_mut(64) {
            let bytes = &mut bytes[..8 * chunk.len()];
            self.0.fill_bytes(bytes);
            for (u, w) in chunk.iter_mut().zip(bytes.chunks_exact(8)) {
                *u = unit(u64::from_le_bytes(w.try_into().expect("8 bytes")));
            }
        }
    }

    /// Skip the next `k` draws of [`SceneRng::uniform`] (each one 64-bit word), in constant
    /// time: a clone that skips `k` then draws gives the `k`-th uniform onward, bit for bit, so
    /// a long run of uniforms can be filled in parallel chunks.
    pub fn skip_uniforms(&mut self, k: u64) {
        let at = self.0.get_word_pos();
        self.0.set_word_pos(at + 2 * u128::from(k));
    }

    /// Uniform on `[lo, hi)`.
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Exactly uniform integer in `0..n` (Lemire's multiply-shift with rejection).
    pub fn below(&mut self, n: u64) -> u64 {
        assert!(n > 0, "below(0) has no values");
        let threshold = n.wrapping_neg() % n;
        loop {
            let m = (self.0.next_u64() as u128) * (n as u128);
            if (m as u64) >= threshold {
                return (m >> 64) as u64;
            }
        }
    }

    /// A uniformly random direction on the unit sphere (Marsaglia 1972).
    pub fn unit_vector(&mut self) -> glam::DVec3 {
        loop {
            let a = self.range(-1.0, 1.0);
            let b = self.range(-1.0, 1.0);
            let s = a * a + b * b;
            if s < 1.0 && s > 0.0 {
                let f = 2.0 * (1.0 - s).sqrt();
                return glam::DVec3::new(a * f, b * f, 1.0 - 2.0 * s);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Skipping `k` uniforms then drawing gives exactly the `k`-th uniform onward, from any
    /// position (block boundaries included: a ChaCha block is 8 uniforms, its buffer 32).
    #[test]
    fn skipping_uniforms_is_drawing_them() {
        let mut rng = SceneRng::new("tests/rng/skip", Stream::Labels);
        let drawn: Vec<u64> = (0..300).map(|_| rng.uniform().to_bits()).collect();
        for start in [0usize, 1, 7, 8, 31, 32, 33, 100] {
            for k in [0u64, 1, 5, 8, 31, 32, 64, 99] {
                let mut r = SceneRng::new("tests/rng/skip", Stream::Labels);
                (0..start).for_each(|_| {
                    r.uniform();
                });
                r.skip_uniforms(k);
                let at = start + k as usize;
                let next: Vec<u64> = (0..40).map(|_| r.uniform().to_bits()).collect();
                assert_eq!(next, drawn[at..at + 40], "start {start}, skip {k}");
            }
        }
    }

    /// Uniforms filled in bulk are the ones drawn one at a time, from any position and for any
    /// length (chunk and ChaCha block boundaries included), and the stream goes on from where
    /// the fill ended.
    #[test]
    fn filled_uniforms_are_drawn_uniforms() {
        let mut rng = SceneRng::new("tests/rng/fill", Stream::Labels);
        let drawn: Vec<u64> = (0..400).map(|_| rng.uniform().to_bits()).collect();
        for start in [0usize, 1, 7, 8, 33] {
            for len in [0usize, 1, 5, 8, 63, 64, 65, 130, 300] {
                let mut r = SceneRng::new("tests/rng/fill", Stream::Labels);
                (0..start).for_each(|_| {
                    r.uniform();
                });
                let mut out = vec![0.0; len];
                r.fill_uniforms(&mut out);
                let filled: Vec<u64> = out.iter().map(|u| u.to_bits()).collect();
                assert_eq!(filled, drawn[start..start + len], "start {start}, length {len}");
                assert_eq!(r.uniform().to_bits(), drawn[start + len], "the next after start {start}, length {len}");
            }
        }
    }
}
