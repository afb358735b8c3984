//! Training infrastructure shared by every method: the sequence sampler over demo datasets
//! ([`sampler`], [`loader`]), the EMA copy ([`ema`]), the AdamW settings and cosine LR
//! schedule ([`schedule`]), atomic safetensors checkpoints ([`checkpoint`], [`manager`]),
//! the JSONL loss log ([`log`]) and a portable seeded RNG ([`rng`]).
//!
//! Bit-exact resume rests on three things saved in every checkpoint: the weights and burn's
//! optimizer state (with the parameters' ids), the loader position (epoch orders depend
//! only on `(seed, epoch)`), and per-step seeding: every random draw of a step (crops,
//! diffusion steps, noise) comes from a host generator seeded by the step and the shard
//! ([`shard::Draw`]), so no RNG state has to be saved and the result does not depend on the
//! number of threads ([`shard`]).

pub mod derived;
pub mod ema;
pub mod loader;
pub mod log;
pub mod prepare;
pub mod run;
mod run_cgp;
pub mod sampler;
pub mod schedule;
pub mod shard;
pub mod stage;

pub use crate::checkpoint::{
    Checkpoint, CheckpointError, CheckpointManager, CheckpointMeta, CheckpointWriter, TrainState,
};
pub use crate::rng::{SplitMix64, derive_seed};
pub use ema::{Ema, EmaConfig, EmaMismatch};
pub use loader::{Batch, BatchArray, BatchLoader, LoaderState, SamplerConfig, SequenceSampler};
pub use log::{LogError, LossLog, LossRecord, check_finite};
pub use run::{DenoiserLoss, StageSummary, TrainOptions, TrainSummary, train};
pub use sampler::{
    Column, ReplayArray, ReplayData, SampleIndex, SamplerError, create_indices, val_mask,
};
pub use schedule::{LrDecay, OptimizerSettings, WarmupSchedule};
pub use shard::{Draw, Sharding, StepGrads, step_grads};
pub use stage::{Event, TrainError};
