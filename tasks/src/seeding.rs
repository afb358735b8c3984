//! Seeding: every episode's randomness comes from (seed, episode index) only, never from
//! the thread or the worker count, so collections and evaluations are bitwise identical
//! for any number of workers.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The random generator handed to tasks and demonstrators.
pub type TaskRng = ChaCha8Rng;

/// Which of an episode's independent random streams.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// Initial-state randomisation ([`crate::Task::reset`]).
    Reset = 1,
    /// Demonstrator variation.
    Demonstrator = 2,
    /// Sensor noise.
    Sensors = 3,
    /// Policy sampling (diffusion noise).
    Policy = 4,
}

/// SplitMix64's finaliser: a bijective 64-bit mix.
fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The seed of episode `index` of a run seeded with `seed`.
pub fn episode_seed(seed: u64, index: u64) -> u64 {
    mix64(mix64(seed) ^ index.wrapping_mul(0xD1B5_4A32_D192_ED03))
}

/// Episode indices at and above this are evaluation episodes; collection attempts use the
/// indices below it.
pub const EVAL_INDEX_BASE: u64 = 1 << 63;

/// The seed of evaluation episode `index` of an eval seeded with `seed`:
/// `episode_seed(seed, EVAL_INDEX_BASE + index)`. For the same base seed it never equals a
/// collection attempt's seed `episode_seed(seed, attempt)` with `attempt < 2^63`: both
/// `mix64` and `index ↦ index · C` (C odd) are bijections of u64, so distinct indices give
/// distinct seeds.
pub fn eval_episode_seed(seed: u64, index: u64) -> u64 {
    episode_seed(seed, EVAL_INDEX_BASE | index)
}

/// The generator of one stream of the episode with `episode_seed`.
pub fn stream_rng(episode_seed: u64, stream: Stream) -> TaskRng {
    ChaCha8Rng::seed_from_u64(mix64(episode_seed ^ mix64(stream as u64)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngExt;

    #[test]
    fn seeds_differ_by_index_and_stream_and_repeat() {
        let a = episode_seed(7, 0);
        assert_ne!(a, episode_seed(7, 1));
        assert_ne!(a, episode_seed(8, 0));
        assert_eq!(a, episode_seed(7, 0));
        let x: f64 = stream_rng(a, Stream::Reset).random();
        let y: f64 = stream_rng(a, Stream::Demonstrator).random();
        assert_ne!(x, y);
        assert_eq!(x, stream_rng(a, Stream::Reset).random::<f64>());
    }

    #[test]
    fn evaluation_seeds_are_not_collection_seeds() {
        let collected: std::collections::HashSet<u64> =
            (0..10_000).map(|i| episode_seed(0, i)).collect();
        assert!((0..10_000).all(|i| !collected.contains(&eval_episode_seed(0, i))));
        assert_ne!(eval_episode_seed(0, 0), eval_episode_seed(0, 1));
    }
}
