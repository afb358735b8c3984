//! diffusion_policy's `ReplayBuffer` + `SequenceSampler` (`diffusion_policy/common/
//! sampler.py`) over a cgp-data dataset: every window of `horizon` steps inside an episode,
//! with the windows that hang over an episode's start or end padded by repeating its first
//! or last frame (`pad_before = T_o − 1`, `pad_after = T_a − 1`), an episode-level seeded
//! train/val split (`get_val_mask`), and seeded shuffled epochs of batches.
//!
//! Only the keys a method asks for are loaded (all in memory; images stay `u8`). Keys in
//! `first_k` (observations, above all images) only gather the first `k` (= T_o) frames of
//! each window, as diffusion_policy's `key_first_k`.

use std::collections::BTreeMap;

use cgp_data::{ArrayData, Dataset};
use serde::{Deserialize, Serialize};

use crate::rng::{SplitMix64, derive_seed};

/// Errors of loading and sampling, naming the key or value at fault.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SamplerError {
    /// The dataset could not be read (a missing key is named by cgp-data).
    #[error(transparent)]
    Data(#[from] cgp_data::Error),
    /// A key of a dtype the sampler does not load.
    #[error("data/{key}: dtype {dtype} is not supported by the sampler (f32, f64 or u8)")]
    UnsupportedDtype {
        /// The key.
        key: String,
        /// Its dtype.
        dtype: String,
    },
    /// Array lengths or episode ends that disagree.
    #[error("replay data: {0}")]
    BadShape(String),
    /// A key that was not loaded.
    #[error("key {0} was not loaded by the sampler")]
    NotLoaded(String),
    /// No windows to sample from.
    #[error("no training windows: {0}")]
    Empty(String),
    /// A bad setting.
    #[error("sampler config: {0}")]
    BadConfig(String),
}

/// The values of one array, flat row-major, in their stored element type.
#[derive(Debug, Clone, PartialEq)]
pub enum Column {
    /// Float values (state, target, tactile arrays; f64 data is converted to f32).
    F32(Vec<f32>),
    /// Bytes (images, Digit360 tactile images).
    U8(Vec<u8>),
}

impl Column {
    fn len(&self) -> usize {
        match self {
            Self::F32(v) => v.len(),
            Self::U8(v) => v.len(),
        }
    }
}

/// One loaded array: `N` rows of shape `row_shape`.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayArray {
    /// Shape of one step (e.g. `[27]`, `[748, 3]`, `[180, 320, 3]`).
    pub row_shape: Vec<usize>,
    /// The values.
    pub data: Column,
}

impl ReplayArray {
    /// Elements per row.
    #[must_use]
    pub fn row_len(&self) -> usize {
        self.row_shape.iter().product()
    }
}

/// diffusion_policy's `ReplayBuffer`: the episode ends and the loaded arrays.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayData {
    episode_ends: Vec<usize>,
    arrays: BTreeMap<String, ReplayArray>,
}

impl ReplayData {
    /// Loads `keys` of `dataset` into memory.
    ///
    /// # Errors
    /// [`SamplerError::Data`] naming a missing key (via [`Dataset::require`]) or a bad
    /// chunk, [`SamplerError::UnsupportedDtype`].
    pub fn load(dataset: &Dataset, keys: &[&str]) -> Result<Self, SamplerError> {
        dataset.require(keys)?;
        let steps = dataset.num_steps();
        let mut arrays = BTreeMap::new();
        for &key in keys {
            let info = dataset.array_info(key)?;
            let data = match dataset.read_rows(key, 0..steps)? {
                ArrayData::F32(v) => Column::F32(v),
                ArrayData::F64(v) => Column::F32(v.into_iter().map(|x| x as f32).collect()),
                ArrayData::U8(v) => Column::U8(v),
                other => {
                    return Err(SamplerError::UnsupportedDtype {
                        key: key.to_owned(),
                        dtype: other.dtype().to_string(),
                    });
                }
            };
            let row_shape = info.shape.get(1..).unwrap_or_default().to_vec();
            arrays.insert(key.to_owned(), ReplayArray { row_shape, data });
        }
        let ends = dataset
            .episode_ends()
            .iter()
            .map(|&e| usize::try_from(e).unwrap_or(0))
            .collect();
        Self::from_arrays(ends, arrays)
    }

    /// Builds replay data from arrays already in memory (tests, synthetic data).
    ///
    /// # Errors
    /// [`SamplerError::BadShape`] when the ends decrease or an array is not
    /// `episode_ends.last()` rows long.
    pub fn from_arrays(
        episode_ends: Vec<usize>,
        arrays: BTreeMap<String, ReplayArray>,
    ) -> Result<Self, SamplerError> {
        if episode_ends.windows(2).any(|w| w[1] < w[0]) {
            return Err(SamplerError::BadShape(format!(
                "episode_ends {episode_ends:?} decrease"
            )));
        }
        let steps = episode_ends.last().copied().unwrap_or(0);
        for (key, array) in &arrays {
            if array.row_len() == 0 || array.data.len() != steps * array.row_len() {
                return Err(SamplerError::BadShape(format!(
                    "{key}: {} values are not {steps} rows of shape {:?}",
                    array.data.len(),
                    array.row_shape
                )));
            }
        }
        Ok(Self {
            episode_ends,
            arrays,
        })
    }

    /// Cumulative episode ends.
    #[must_use]
    pub fn episode_ends(&self) -> &[usize] {
        &self.episode_ends
    }

    /// Number of episodes.
    #[must_use]
    pub fn num_episodes(&self) -> usize {
        self.episode_ends.len()
    }

    /// The loaded array `key`.
    ///
    /// # Errors
    /// [`SamplerError::NotLoaded`].
    pub fn array(&self, key: &str) -> Result<&ReplayArray, SamplerError> {
        self.arrays
            .get(key)
            .ok_or_else(|| SamplerError::NotLoaded(key.to_owned()))
    }

    /// The loaded keys.
    pub fn keys(&self) -> impl Iterator<Item = &str> {
        self.arrays.keys().map(String::as_str)
    }

    /// The episode ends and the arrays, to rebuild the data without copying it.
    #[must_use]
    pub fn into_parts(self) -> (Vec<usize>, BTreeMap<String, ReplayArray>) {
        (self.episode_ends, self.arrays)
    }
}

/// One window: rows `buffer_start..buffer_end` of the buffer fill positions
/// `sample_start..sample_end` of the `horizon`-long sample; the rest repeats the edge rows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct SampleIndex {
    /// First buffer row.
    pub buffer_start: usize,
    /// One past the last buffer row.
    pub buffer_end: usize,
    /// First sample position filled from the buffer.
    pub sample_start: usize,
    /// One past the last sample position filled from the buffer.
    pub sample_end: usize,
}

impl SampleIndex {
    /// The buffer row shown at sample position `j` (edge rows repeated).
    #[must_use]
    pub fn row(&self, j: usize) -> usize {
        let len = self.buffer_end - self.buffer_start;
        self.buffer_start
            + j.saturating_sub(self.sample_start)
                .min(len.saturating_sub(1))
    }
}

/// diffusion_policy's `create_indices`: every window start from `−pad_before` to
/// `len − sequence_length + pad_after` of every episode whose mask is set.
#[must_use]
pub fn create_indices(
    episode_ends: &[usize],
    sequence_length: usize,
    pad_before: usize,
    pad_after: usize,
    episode_mask: &[bool],
) -> Vec<SampleIndex> {
    let (t, pad_before, pad_after) = (
        sequence_length as isize,
        pad_before as isize,
        pad_after as isize,
    );
    let mut out = Vec::new();
    for (i, &end) in episode_ends.iter().enumerate() {
        if !episode_mask.get(i).copied().unwrap_or(false) {
            continue;
        }
        let start = if i == 0 { 0 } else { episode_ends[i - 1] } as isize;
        let len = end as isize - start;
        for idx in -pad_before..=(len - t + pad_after) {
            let buffer_start = idx.max(0) + start;
            let buffer_end = (idx + t).min(len) + start;
            let start_offset = buffer_start - (idx + start);
            let end_offset = (idx + t + start) - buffer_end;
            out.push(SampleIndex {
                buffer_start: buffer_start as usize,
                buffer_end: buffer_end as usize,
                sample_start: start_offset as usize,
                sample_end: (t - end_offset) as usize,
            });
        }
    }
    out
}

/// diffusion_policy's `get_val_mask`: `min(max(1, round(n · ratio)), n − 1)` episodes,
/// chosen with a seeded shuffle, are validation (none when `val_ratio <= 0`).
#[must_use]
pub fn val_mask(n_episodes: usize, val_ratio: f64, seed: u64) -> Vec<bool> {
    let mut mask = vec![false; n_episodes];
    if val_ratio <= 0.0 || n_episodes == 0 {
        return mask;
    }
    let n_val = ((n_episodes as f64 * val_ratio).round_ties_even() as usize)
        .max(1)
        .min(n_episodes - 1);
    let mut order: Vec<usize> = (0..n_episodes).collect();
    SplitMix64::new(derive_seed(seed, u64::MAX)).shuffle(&mut order);
    for &i in &order[..n_val] {
        mask[i] = true;
    }
    mask
}
