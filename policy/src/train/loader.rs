//! Batches of padded windows from [`ReplayData`]: the sampler settings, the
//! [`SequenceSampler`] that gathers windows, and the [`BatchLoader`] that walks seeded,
//! shuffled epochs (torch's `DataLoader(shuffle=True, drop_last=False)`, batch 64) and whose
//! position is saved in checkpoints for bit-exact resume.

use std::collections::BTreeMap;
use std::sync::Arc;

use burn::tensor::{Device, Tensor, TensorData};
use serde::{Deserialize, Serialize};

use super::sampler::{Column, ReplayData, SampleIndex, SamplerError, create_indices, val_mask};
pub use crate::checkpoint::LoaderState;
use crate::rng::{SplitMix64, derive_seed};

/// Sampler settings (diffusion_policy's dataset + dataloader blocks).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SamplerConfig {
    /// Window length T (16).
    pub horizon: usize,
    /// Edge padding before an episode: T_o − 1.
    pub pad_before: usize,
    /// Edge padding after an episode: T_a − 1.
    pub pad_after: usize,
    /// Keys of which only the first k frames of each window are gathered (observations).
    pub first_k: BTreeMap<String, usize>,
    /// Fraction of episodes held out for validation (diffusion_policy: 0.02).
    pub val_ratio: f64,
    /// Seed of the split and of the epoch order (diffusion_policy: 42).
    pub seed: u64,
    /// Batch size (64).
    pub batch_size: usize,
}

impl SamplerConfig {
    /// diffusion_policy's settings for horizon `t`, `n_obs` observation steps and
    /// `n_action` executed steps, batch 64, val ratio 0.02, seed 42.
    #[must_use]
    pub fn diffusion_policy(t: usize, n_obs: usize, n_action: usize) -> Self {
        Self {
            horizon: t,
            pad_before: n_obs.saturating_sub(1),
            pad_after: n_action.saturating_sub(1),
            first_k: BTreeMap::new(),
            val_ratio: 0.02,
            seed: 42,
            batch_size: 64,
        }
    }

    /// Gathers only the first `k` frames of `key`.
    #[must_use]
    pub fn with_first_k(mut self, key: &str, k: usize) -> Self {
        self.first_k.insert(key.to_owned(), k);
        self
    }
}

/// A batch of one key: `[B, frames, row_shape..]`.
#[derive(Debug, Clone, PartialEq)]
pub struct BatchArray {
    /// `[B, frames, row_shape..]`.
    pub shape: Vec<usize>,
    /// The values (images stay `u8`).
    pub data: Column,
}

impl BatchArray {
    /// Rows `range` of the batch (the first axis).
    fn rows(&self, range: std::ops::Range<usize>) -> BatchArray {
        let per_row: usize = self.shape.iter().skip(1).product();
        let values = range.start * per_row..range.end * per_row;
        let mut shape = self.shape.clone();
        if let Some(b) = shape.first_mut() {
            *b = range.len();
        }
        BatchArray {
            shape,
            data: match &self.data {
                Column::F32(v) => Column::F32(v[values].to_vec()),
                Column::U8(v) => Column::U8(v[values].to_vec()),
            },
        }
    }

    /// The values as an f32 tensor of rank `D` (`u8` values become 0..=255, unscaled).
    ///
    /// # Errors
    /// [`SamplerError::BadShape`] when `D` is not the rank of [`Self::shape`].
    pub fn to_tensor<const D: usize>(&self, device: &Device) -> Result<Tensor<D>, SamplerError> {
        if self.shape.len() != D {
            return Err(SamplerError::BadShape(format!(
                "batch of shape {:?} is not rank {D}",
                self.shape
            )));
        }
        let values: Vec<f32> = match &self.data {
            Column::F32(v) => v.clone(),
            Column::U8(v) => v.iter().map(|&b| f32::from(b)).collect(),
        };
        Ok(Tensor::from_data(
            TensorData::new(values, self.shape.clone()),
            device,
        ))
    }
}

/// A batch: one [`BatchArray`] per loaded key, and the window indices it holds.
#[derive(Debug, Clone, PartialEq)]
pub struct Batch {
    /// Indices into the sampler's windows.
    pub windows: Vec<usize>,
    /// Per key.
    pub arrays: BTreeMap<String, BatchArray>,
}

impl Batch {
    /// The batch cut into `shards` contiguous runs of rows, in order: the first
    /// `len % shards` runs get one row more than the others, and a run is never empty (with
    /// fewer rows than shards, there are as many runs as rows). This is the fixed split of
    /// a data-parallel training step, so its result does not depend on how many threads
    /// work the shards.
    #[must_use]
    pub fn split(&self, shards: usize) -> Vec<Batch> {
        let n = self.len();
        let k = shards.clamp(1, n.max(1));
        if k == 1 {
            return vec![self.clone()];
        }
        let (base, extra) = (n / k, n % k);
        let mut start = 0;
        (0..k)
            .map(|i| {
                let rows = base + usize::from(i < extra);
                let range = start..start + rows;
                start += rows;
                Batch {
                    windows: self.windows[range.clone()].to_vec(),
                    arrays: self
                        .arrays
                        .iter()
                        .map(|(key, a)| (key.clone(), a.rows(range.clone())))
                        .collect(),
                }
            })
            .collect()
    }

    /// Number of windows.
    #[must_use]
    pub fn len(&self) -> usize {
        self.windows.len()
    }

    /// Whether the batch is empty.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.windows.is_empty()
    }

    /// The array of `key`.
    ///
    /// # Errors
    /// [`SamplerError::NotLoaded`].
    pub fn get(&self, key: &str) -> Result<&BatchArray, SamplerError> {
        self.arrays
            .get(key)
            .ok_or_else(|| SamplerError::NotLoaded(key.to_owned()))
    }
}

/// The windows of the episodes of one split, and how to gather them.
#[derive(Debug, Clone, PartialEq)]
pub struct SequenceSampler {
    indices: Vec<SampleIndex>,
    horizon: usize,
    first_k: BTreeMap<String, usize>,
}

impl SequenceSampler {
    /// The windows of the episodes where `episode_mask` is set.
    #[must_use]
    pub fn new(data: &ReplayData, config: &SamplerConfig, episode_mask: &[bool]) -> Self {
        Self {
            indices: create_indices(
                data.episode_ends(),
                config.horizon,
                config.pad_before,
                config.pad_after,
                episode_mask,
            ),
            horizon: config.horizon,
            first_k: config.first_k.clone(),
        }
    }

    /// The train and validation samplers of the seeded episode split.
    #[must_use]
    pub fn split(data: &ReplayData, config: &SamplerConfig) -> (Self, Self) {
        let val = val_mask(data.num_episodes(), config.val_ratio, config.seed);
        let train: Vec<bool> = val.iter().map(|v| !v).collect();
        (
            Self::new(data, config, &train),
            Self::new(data, config, &val),
        )
    }

    /// Number of windows.
    #[must_use]
    pub fn len(&self) -> usize {
        self.indices.len()
    }

    /// Whether there are no windows.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.indices.is_empty()
    }

    /// The windows.
    #[must_use]
    pub fn indices(&self) -> &[SampleIndex] {
        &self.indices
    }

    /// Gathers the windows `windows` of every loaded key.
    ///
    /// # Errors
    /// [`SamplerError::Empty`] for an index past the end.
    pub fn batch(&self, data: &ReplayData, windows: &[usize]) -> Result<Batch, SamplerError> {
        let picked: Vec<SampleIndex> = windows
            .iter()
            .map(|&w| {
                self.indices.get(w).copied().ok_or_else(|| {
                    SamplerError::Empty(format!("window {w} of {}", self.indices.len()))
                })
            })
            .collect::<Result<_, _>>()?;
        let mut arrays = BTreeMap::new();
        for key in data.keys() {
            let array = data.array(key)?;
            let frames = self
                .first_k
                .get(key)
                .copied()
                .unwrap_or(self.horizon)
                .min(self.horizon);
            let rows = picked.iter().flat_map(|ix| (0..frames).map(|j| ix.row(j)));
            let row = array.row_len();
            let data = match &array.data {
                Column::F32(v) => Column::F32(gather(v, row, rows)),
                Column::U8(v) => Column::U8(gather(v, row, rows)),
            };
            let mut shape = vec![picked.len(), frames];
            shape.extend(&array.row_shape);
            arrays.insert(key.to_owned(), BatchArray { shape, data });
        }
        Ok(Batch {
            windows: windows.to_vec(),
            arrays,
        })
    }
}

fn gather<T: Copy>(src: &[T], row: usize, rows: impl Iterator<Item = usize>) -> Vec<T> {
    let mut out = Vec::new();
    for r in rows {
        out.extend_from_slice(&src[r * row..(r + 1) * row]);
    }
    out
}

/// Seeded shuffled epochs of batches; epoch `e`'s order depends only on `(seed, e)`.
#[derive(Debug, Clone)]
pub struct BatchLoader {
    data: Arc<ReplayData>,
    sampler: SequenceSampler,
    batch_size: usize,
    seed: u64,
    state: LoaderState,
    order: Vec<usize>,
    /// The held-out windows the validation loss is measured on, if any.
    validation: Option<SequenceSampler>,
}

/// The validation loss covers at most this many batches of held-out windows.
pub const VALIDATION_MAX_BATCHES: usize = 2;

impl BatchLoader {
    /// A loader at the start of epoch 0.
    ///
    /// # Errors
    /// [`SamplerError::Empty`] without windows, [`SamplerError::BadConfig`] for batch 0.
    pub fn new(
        data: Arc<ReplayData>,
        sampler: SequenceSampler,
        batch_size: usize,
        seed: u64,
    ) -> Result<Self, SamplerError> {
        if sampler.is_empty() {
            return Err(SamplerError::Empty(format!(
                "{} episodes give no window of the horizon",
                data.num_episodes()
            )));
        }
        if batch_size == 0 {
            return Err(SamplerError::BadConfig(
                "batch_size must be at least 1".into(),
            ));
        }
        let mut loader = Self {
            data,
            sampler,
            batch_size,
            seed,
            state: LoaderState::default(),
            order: Vec::new(),
            validation: None,
        };
        loader.restore(LoaderState::default());
        Ok(loader)
    }

    /// The same loader with `validation`'s windows held out for the validation loss (an
    /// empty sampler, as with `val_ratio = 0`, means no validation).
    #[must_use]
    pub fn with_validation(mut self, validation: SequenceSampler) -> Self {
        self.validation = (!validation.is_empty()).then_some(validation);
        self
    }

    /// The batches of the validation loss: the held-out windows in order, at most
    /// [`VALIDATION_MAX_BATCHES`] batches of the training batch size (the same every call,
    /// so the loss changes only with the model). Empty without held-out windows.
    ///
    /// # Errors
    /// As [`SequenceSampler::batch`].
    pub fn validation_batches(&self) -> Result<Vec<Batch>, SamplerError> {
        let Some(val) = &self.validation else {
            return Ok(Vec::new());
        };
        let windows: Vec<usize> =
            (0..val.len().min(VALIDATION_MAX_BATCHES * self.batch_size)).collect();
        windows
            .chunks(self.batch_size)
            .map(|w| val.batch(&self.data, w))
            .collect()
    }

    /// One fixed batch of training windows for the fit measure: up to a batch of windows
    /// spread evenly over the training set, the same every call.
    ///
    /// # Errors
    /// As [`SequenceSampler::batch`].
    pub fn fit_batch(&self) -> Result<Batch, SamplerError> {
        let n = self.sampler.len();
        let stride = (n / self.batch_size).max(1);
        let windows: Vec<usize> = (0..n).step_by(stride).take(self.batch_size).collect();
        self.sampler.batch(&self.data, &windows)
    }

    /// The position to save.
    #[must_use]
    pub const fn state(&self) -> LoaderState {
        self.state
    }

    /// Jumps to a saved position (resume).
    pub fn restore(&mut self, state: LoaderState) {
        self.order = epoch_order(self.sampler.len(), self.seed, state.epoch);
        self.state = state;
    }

    /// Batches per epoch (the last one may be short).
    #[must_use]
    pub fn batches_per_epoch(&self) -> usize {
        self.sampler.len().div_ceil(self.batch_size)
    }

    /// The sampler.
    #[must_use]
    pub const fn sampler(&self) -> &SequenceSampler {
        &self.sampler
    }

    /// The next batch, moving to the next epoch (a new order) after the last one.
    ///
    /// # Errors
    /// As [`SequenceSampler::batch`].
    pub fn next_batch(&mut self) -> Result<Batch, SamplerError> {
        if self.state.position >= self.order.len() {
            self.restore(LoaderState {
                epoch: self.state.epoch + 1,
                position: 0,
            });
        }
        let start = self.state.position;
        let end = (start + self.batch_size).min(self.order.len());
        self.state.position = end;
        self.sampler.batch(&self.data, &self.order[start..end])
    }
}

/// The shuffled window order of epoch `epoch`.
#[must_use]
pub fn epoch_order(n: usize, seed: u64, epoch: u64) -> Vec<usize> {
    let mut order: Vec<usize> = (0..n).collect();
    SplitMix64::new(derive_seed(seed, epoch)).shuffle(&mut order);
    order
}
