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
}
