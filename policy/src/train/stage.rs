//! One training stage: the optimisation loop shared by the VAE, mapping and diffusion
//! stages of every method.
//!
//! Per step `s` (global over the stages of a run): the next batch, the stage's loss and
//! gradients over the batch's shards ([`super::shard`], every random draw seeded by the
//! step and the shard), a finiteness check **before** the update (a NaN loss stops the run
//! with the step number and leaves the last good checkpoint as it was), AdamW at the
//! cosine-with-warm-up rate, the EMA update where there is one, a
//! JSONL line, and every `checkpoint_every` steps (and at the end of the stage) an atomic
//! checkpoint with the stage's module, optimizer, loader position and EMA.
//!
//! # Validation loss
//! [`VALIDATIONS_PER_CHECKPOINT`] times a checkpoint period (every `checkpoint_every / 5`
//! steps, at least every step) and at the end of the stage, the stage's loss of the
//! trained model (not the EMA, as diffusion_policy measures it) over the held-out
//! episodes' windows ([`BatchLoader::validation_batches`]) goes on that step's log line as
//! `val_loss`. Its random draws are fixed for the whole run (one [`Draw`] per validation
//! batch, on steps no training step uses), so the curve moves with the model only; it
//! draws nothing from the training streams, so training is the same with or without it.
//!
//! # Fit
//! A stage given a [`FitFn`] (the diffusion stage) also measures, on each checkpoint step,
//! how its deployed model (the EMA where there is one) fits one fixed batch of *training*
//! windows ([`BatchLoader::fit_batch`]): the objective at several diffusion steps and the
//! error and smoothness of DDIM samples, as that step's log line's `fit`. Like the
//! validation loss it draws from no training stream, and a resumed run logs the same.

use std::path::PathBuf;
use std::time::Instant;

use burn::module::Module;
use burn::optim::ModuleOptimizer;
use burn::tensor::{Device, Tensor};

use super::ema::Ema;
use super::loader::{Batch, BatchLoader, LoaderState};
use super::log::{FitRecord, LossLog, LossRecord};
use super::schedule::{LrDecay, OptimizerSettings, WarmupSchedule};
use super::shard::{Draw, Sharding, step_grads};
use crate::checkpoint::CheckpointManager;
use crate::checkpoint::{CheckpointError, CheckpointMeta, CheckpointWriter, TrainState};

/// What can stop training, named.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TrainError {
    /// Data preparation failed (a missing key is named).
    #[error(transparent)]
    Prepare(#[from] super::prepare::PrepareError),
    /// Observations could not be preprocessed.
    #[error(transparent)]
    Preprocess(#[from] crate::preprocess::PreprocessError),
    /// Sampling failed.
    #[error(transparent)]
    Sampler(#[from] super::sampler::SamplerError),
    /// The profile and dataset do not give a model.
    #[error("model config")]
    Build(#[from] crate::methods::build::BuildError),
    /// A checkpoint could not be written or read.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// The loss log failed.
    #[error(transparent)]
    Log(#[from] super::log::LogError),
    /// A network rejected its input.
    #[error("{stage} stage: {reason}")]
    Model {
        /// The stage.
        stage: &'static str,
        /// The cause.
        reason: String,
    },
    /// The loss became NaN or infinite; nothing after the last good checkpoint was saved.
    #[error(
        "training diverged in the {stage} stage: loss {loss} at step {step} is not finite; the last good checkpoint is {}",
        last_good.as_ref().map_or_else(|| "none (no checkpoint was written yet)".to_owned(), |p| p.display().to_string())
    )]
    Diverged {
        /// The stage.
        stage: &'static str,
        /// The run's global step.
        step: u64,
        /// The loss value.
        loss: f64,
        /// The newest checkpoint on disk.
        last_good: Option<PathBuf>,
    },
    /// A resume asks for stage lengths the checkpoint cannot continue to.
    #[error("{flag} {value}: {reason}")]
    Length {
        /// The command-line flag that sets the length.
        flag: &'static str,
        /// The length asked for.
        value: u64,
        /// Why it cannot be.
        reason: String,
    },
    /// The run folder already holds a run and `--resume` was not given.
    #[error(
        "{0}: already holds a training run (pass --resume to continue it, or choose another --out)"
    )]
    Exists(PathBuf),
    /// Writing the run folder failed.
    #[error("{path}: {source}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

/// Progress reports for a front end (progress bars).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Event<'a> {
    /// A stage starts (or resumes at `done`).
    Stage {
        /// The stage.
        name: &'a str,
        /// Steps already done.
        done: u64,
        /// Steps in the stage.
        total: u64,
    },
    /// A step finished.
    Step {
        /// Stage-local step count (1-based).
        step: u64,
        /// Its loss.
        loss: f64,
    },
    /// A checkpoint was written.
    Checkpoint {
        /// Its directory.
        path: &'a std::path::Path,
    },
    /// Something was repaired or skipped that the user should know of.
    Warning {
        /// What, naming the file.
        message: &'a str,
    },
}

/// Where a stage sits in a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StagePlan {
    /// `vae`, `mapping` or `diffusion`.
    pub name: &'static str,
    /// Global step at which the stage starts.
    pub offset: u64,
    /// Steps in the stage.
    pub steps: u64,
}

impl StagePlan {
    /// The global step after the stage.
    pub fn end(&self) -> u64 {
        self.offset + self.steps
    }
}

/// What a stage resumes from.
pub struct StageResume<M: Module> {
    /// Stage-local steps done.
    pub done: u64,
    /// The optimizer, its state loaded.
    pub optim: ModuleOptimizer,
    /// The loader position.
    pub loader: LoaderState,
    /// The EMA, if the stage has one.
    pub ema: Option<Ema<M>>,
    /// Training seconds before the resume.
    pub elapsed_secs: f64,
}

/// The run-wide settings a stage needs.
pub struct StageContext<'a> {
    /// Base seed.
    pub seed: u64,
    /// The training device (autodiff).
    pub device: Device,
    /// Checkpoint directory with keep-last-K.
    pub manager: &'a CheckpointManager,
    /// Method, profile, config.
    pub meta: &'a CheckpointMeta,
    /// AdamW settings.
    pub optimizer: &'a OptimizerSettings,
    /// Warm-up steps.
    pub warmup_steps: u64,
    /// The rate after the warm-up.
    pub lr_decay: LrDecay,
    /// Checkpoint period.
    pub checkpoint_every: u64,
    /// Shards per batch and the threads that work them.
    pub sharding: Sharding,
    /// The run folder (loss logs go here).
    pub run_dir: PathBuf,
    /// Progress sink.
    pub progress: &'a mut dyn FnMut(Event<'_>),
    /// Training seconds of earlier stages.
    pub elapsed_secs: f64,
}

/// The mean loss of one shard of a batch: `(model, shard, its draws) → scalar loss`. It is
/// called from the shards' threads, so it must draw its randomness from [`Draw::rng`], never
/// from the device's generator.
pub type LossFn<'f, M> = dyn Fn(&M, &Batch, Draw) -> Result<Tensor<1>, TrainError> + Sync + 'f;
/// Adds the stage's parts (and the earlier stages' frozen ones) to a checkpoint.
pub type SaveFn<'f, M> =
    dyn Fn(CheckpointWriter, &M, Option<&Ema<M>>) -> Result<CheckpointWriter, CheckpointError> + 'f;

/// Measures a model's fit to a fixed batch of training windows (see the module doc).
pub type FitFn<'f, M> = dyn Fn(&M, &Batch) -> Result<FitRecord, TrainError> + 'f;

/// Validation losses per checkpoint period (see the module doc).
pub const VALIDATIONS_PER_CHECKPOINT: u64 = 5;

/// The row-weighted mean loss of `model` over `batches` (`None` without batches); batch
/// `i` draws as step `u64::MAX - i`, which no training step reaches.
///
/// # Errors
/// The loss function's [`TrainError`].
pub fn validation_loss<M: Module>(
    model: &M,
    batches: &[Batch],
    loss_fn: &LossFn<'_, M>,
    stage: &'static str,
) -> Result<Option<f64>, TrainError> {
    let (mut sum, mut rows) = (0.0, 0usize);
    for (i, batch) in batches.iter().enumerate() {
        let draw = Draw {
            step: u64::MAX - i as u64,
            shard: 0,
        };
        let loss = super::shard::scalar(&loss_fn(model, batch, draw)?, stage)?;
        sum += loss * batch.len() as f64;
        rows += batch.len();
    }
    Ok((rows > 0).then(|| sum / rows as f64))
}

/// Runs (or resumes) a stage and returns the trained module and its EMA.
///
/// # Errors
/// [`TrainError`]: a diverged loss names the step and the last good checkpoint.
#[allow(clippy::too_many_arguments)]
pub fn run_stage<M: Module + Send>(
    ctx: &mut StageContext<'_>,
    plan: StagePlan,
    mut model: M,
    resume: Option<StageResume<M>>,
    new_ema: impl FnOnce(&M) -> Option<Ema<M>>,
    loader: &mut BatchLoader,
    loss_fn: &LossFn<'_, M>,
    save: &SaveFn<'_, M>,
    fit: Option<&FitFn<'_, M>>,
) -> Result<(M, Option<Ema<M>>), TrainError> {
    let log_path = ctx.run_dir.join(format!("loss_{}.jsonl", plan.name));
    let (done, mut optim, mut ema, mut elapsed, mut log) = match resume {
        Some(r) => {
            loader.restore(r.loader);
            let (log, torn) = LossLog::resume(&log_path, r.done)?;
            if let Some(torn) = torn {
                (ctx.progress)(Event::Warning {
                    message: &torn.to_string(),
                });
            }
            (r.done, r.optim, r.ema, r.elapsed_secs, log)
        }
        None => {
            let ema = new_ema(&model);
            (
                0,
                ctx.optimizer.init(),
                ema,
                ctx.elapsed_secs,
                LossLog::create(&log_path)?,
            )
        }
    };
    let schedule = WarmupSchedule::cosine(ctx.optimizer.lr, ctx.warmup_steps, plan.steps)
        .with_decay(ctx.lr_decay);
    (ctx.progress)(Event::Stage {
        name: plan.name,
        done,
        total: plan.steps,
    });
    let val_batches = loader.validation_batches()?;
    let fit_batch = fit.map(|_| loader.fit_batch()).transpose()?;
    let val_every = (ctx.checkpoint_every / VALIDATIONS_PER_CHECKPOINT).max(1);
    let mut clock = Instant::now();
    for local in done..plan.steps {
        let global = plan.offset + local;
        let batch = loader.next_batch()?;
        let step = step_grads(
            &model,
            &batch,
            global,
            ctx.sharding,
            &ctx.device,
            loss_fn,
            plan.name,
        )?;
        let value = step.loss;
        if !value.is_finite() {
            return Err(TrainError::Diverged {
                stage: plan.name,
                step: global + 1,
                loss: value,
                last_good: ctx.manager.latest()?,
            });
        }
        let lr = schedule.lr(local);
        model = optim.step(lr, model, step.grads);
        if let Some(e) = ema.as_mut() {
            e.update(&model).map_err(|e| TrainError::Model {
                stage: plan.name,
                reason: e.to_string(),
            })?;
        }
        let val_loss = if (local + 1) % val_every == 0 || local + 1 == plan.steps {
            validation_loss(&model, &val_batches, loss_fn, plan.name)?
        } else {
            None
        };
        let checkpoint = (local + 1) % ctx.checkpoint_every == 0 || local + 1 == plan.steps;
        let fit = match (fit, &fit_batch) {
            (Some(f), Some(batch)) if checkpoint => {
                Some(f(ema.as_ref().map_or(&model, |e| &e.model), batch)?)
            }
            _ => None,
        };
        elapsed += clock.elapsed().as_secs_f64();
        clock = Instant::now();
        log.write(&LossRecord {
            step: local + 1,
            loss: value,
            lr,
            secs: elapsed,
            val_loss: val_loss.filter(|v| v.is_finite()),
            fit,
        })?;
        (ctx.progress)(Event::Step {
            step: local + 1,
            loss: value,
        });
        if checkpoint {
            let state = TrainState {
                step: global + 1,
                stage: plan.name.to_owned(),
                loader: loader.state(),
                seed: ctx.seed,
                ema_step: ema.as_ref().map(|e| e.optimization_step),
                elapsed_secs: elapsed,
                extra: serde_json::json!({ "stage_step": local + 1 }),
            };
            let writer =
                CheckpointWriter::new(ctx.meta.clone(), state).optimizer("optimizer", &optim)?;
            let writer = save(writer, &model, ema.as_ref())?;
            let path = ctx.manager.save(global + 1, writer)?;
            (ctx.progress)(Event::Checkpoint { path: &path });
            clock = Instant::now();
        }
    }
    ctx.elapsed_secs = elapsed;
    Ok((model, ema))
}
