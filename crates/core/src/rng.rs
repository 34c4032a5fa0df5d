//! Counter-based random streams: one independent ChaCha8 stream per (seed, stream id), so that the
//! numbers an atom or block receives do not depend on thread or process count, nor on the order in
//! which streams are drawn.

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};

/// A reproducible random stream keyed by a user seed and a stream id (e.g. atom id or step).
pub struct Stream {
    rng: ChaCha8Rng,
}

impl Stream {
    /// The stream `stream_id` of the generator seeded with `seed`.
    pub fn new(seed: u64, stream_id: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream_id);
        Stream { rng }
    }

    /// A uniform number in [0, 1) with 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        (self.rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Two independent standard normal numbers (Box–Muller).
    pub fn normal_pair(&mut self) -> (f64, f64) {
        let u1 = 1.0 - self.uniform(); // (0, 1]
        let u2 = self.uniform();
        let r = (-2.0 * u1.ln()).sqrt();
        let t = std::f64::consts::TAU * u2;
        (r * t.cos(), r * t.sin())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a: Vec<f64> = (0..4).map(|_| Stream::new(7, 3).uniform()).collect();
        assert!(a.iter().all(|x| *x == a[0]));
        let mut s1 = Stream::new(7, 3);
        let mut s2 = Stream::new(7, 4);
        assert_ne!(s1.uniform(), s2.uniform());
    }

    #[test]
    fn normal_numbers_have_unit_variance() {
        let mut s = Stream::new(1, 0);
        let n = 200_000;
        let (mut m, mut v) = (0.0, 0.0);
        for _ in 0..n / 2 {
            let (a, b) = s.normal_pair();
            m += a + b;
            v += a * a + b * b;
        }
        m /= n as f64;
        v /= n as f64;
        assert!(m.abs() < 0.01, "mean {m}");
        assert!((v - 1.0).abs() < 0.01, "variance {v}");
    }
}
