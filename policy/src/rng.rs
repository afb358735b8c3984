//! A tiny seeded, portable random-number generator (SplitMix64) whose whole state is one
//! `u64`, so the sampler's epoch order and the split are reproducible on every platform and
//! its state is trivially saved in a checkpoint for bit-exact resume. It also draws the
//! DDIM starting noise of every replanning on the host ([`SplitMix64::standard_normal`]),
//! so a plan's noise depends on its own seed only, not on a device RNG shared by a batch.

use serde::{Deserialize, Serialize};

/// SplitMix64 (Steele, Lea & Flood 2014): passes BigCrush, one `u64` of state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct SplitMix64 {
    /// The generator state.
    pub state: u64,
}

impl SplitMix64 {
    /// A generator seeded with `seed`.
    #[must_use]
    pub const fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    /// The current state (save it to resume the same sequence).
    #[must_use]
    pub const fn state(&self) -> u64 {
        self.state
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// A uniform integer in `0..n` (`n > 0`; Lemire's multiply-shift, bias < 2^-32 for the
    /// sizes used here). Returns 0 for `n == 0`.
    pub fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            return 0;
        }
        ((u128::from(self.next_u64()) * n as u128) >> 64) as usize
    }

    /// A uniform `f64` in [0, 1) from the top 53 bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// `n` independent standard normal samples (Box–Muller on pairs of uniforms), as
    /// `f32`. The same seed gives the same values on every platform.
    pub fn standard_normal(&mut self, n: usize) -> Vec<f32> {
        let mut out = Vec::with_capacity(n + 1);
        while out.len() < n {
            // 1 − u lies in (0, 1], so the logarithm is finite.
            let (u1, u2) = (1.0 - self.next_f64(), self.next_f64());
            let r = (-2.0 * u1.ln()).sqrt();
            let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
            out.push((r * c) as f32);
            out.push((r * s) as f32);
        }
        out.truncate(n);
        out
    }

    /// A tensor of independent standard normal samples drawn on the host
    /// ([`Self::standard_normal`]), so the noise of a training shard depends on its own
    /// seed only and not on a device generator that parallel shards would share.
    ///
    /// # Shapes
    /// → `dims`.
    pub fn normal_tensor<const D: usize>(
        &mut self,
        dims: [usize; D],
        device: &burn::tensor::Device,
    ) -> burn::tensor::Tensor<D> {
        let values = self.standard_normal(dims.iter().product());
        burn::tensor::Tensor::from_data(burn::tensor::TensorData::new(values, dims), device)
    }

    /// Fisher–Yates shuffle of `items`.
    pub fn shuffle<T>(&mut self, items: &mut [T]) {
        for i in (1..items.len()).rev() {
            let j = self.below(i + 1);
            items.swap(i, j);
        }
    }
}

/// A seed derived from a base seed and a stream index (e.g. the epoch or the training step),
/// so every stream is independent and reproducible without carrying state along.
#[must_use]
pub fn derive_seed(seed: u64, stream: u64) -> u64 {
    let mut rng = SplitMix64::new(seed ^ stream.wrapping_mul(0xD6E8_FEB8_6659_FD93));
    rng.next_u64()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn is_deterministic_and_shuffles_a_permutation() {
        let mut a = SplitMix64::new(7);
        let mut b = SplitMix64::new(7);
        assert_eq!(a.next_u64(), b.next_u64());
        let mut v: Vec<usize> = (0..100).collect();
        a.shuffle(&mut v);
        assert_ne!(v, (0..100).collect::<Vec<_>>());
        let mut sorted = v.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..100).collect::<Vec<_>>());
        assert_ne!(derive_seed(1, 0), derive_seed(1, 1));
        assert!((0..1000).all(|_| a.below(3) < 3));
    }

    #[test]
    fn normal_samples_have_unit_moments_and_repeat() {
        let x = SplitMix64::new(3).standard_normal(20_001);
        assert_eq!(x.len(), 20_001);
        assert_eq!(x, SplitMix64::new(3).standard_normal(20_001));
        let n = x.len() as f64;
        let mean = x.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
        let var = x
            .iter()
            .map(|&v| (f64::from(v) - mean).powi(2))
            .sum::<f64>()
            / n;
        assert!(
            mean.abs() < 0.03 && (var - 1.0).abs() < 0.05,
            "{mean} {var}"
        );
        assert!(x.iter().all(|v| v.is_finite()));
    }
}
