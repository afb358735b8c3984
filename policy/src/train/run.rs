//! `train`: a whole training run of one method on one dataset, stage by stage, into a run
//! folder:
//!
//! ```text
//! RUN/config.json           the RunConfig (method, profile, data shapes, networks)
//! RUN/profile.toml          the profile as used
//! RUN/loss_<stage>.jsonl    one {"step", "loss", "lr", "secs"} line per step
//! RUN/checkpoints/step_N/   the last K checkpoints (safetensors + optimizer + normalisers)
//! ```
//!
//! CGP trains `vae`, then `mapping` (on VAE-reconstructed tactile), then `diffusion` (on
//! Y = [x, h] with the frozen encoder's means); the baselines train `diffusion` on the
//! targets. Every checkpoint holds every part trained so far, so the newest one alone
//! resumes the run bit-exactly, in whichever stage it stopped.

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use burn::module::Module;
use burn::tensor::{Device, Tensor};
use cgp_data::Dataset;

use super::ema::Ema;
use super::loader::{Batch, BatchLoader, SamplerConfig, SequenceSampler};
use super::log::FitRecord;
use super::prepare::{self, ImagePipeline, Normalizers, RawObs, RawTactile, TACTILE};
use super::sampler::{Column, ReplayData};
use super::shard::{Draw, Sharding};
use super::stage::{Event, StageContext, StagePlan, StageResume, TrainError};
use crate::checkpoint::CheckpointManager;
use crate::checkpoint::{Checkpoint, CheckpointMeta, STAGE_LENGTH_FIELDS};
use crate::diffusion::NoiseScheduler;
use crate::methods::Method;
use crate::methods::build::{DataSpec, MethodModel, RunConfig};
use crate::methods::denoiser::{Denoiser, DenoiserConfig, ObsBatch};
use crate::profile::Profile;
use crate::rng::{SplitMix64, derive_seed};
use crate::run_info::{CONFIG_JSON, DATASET_JSON, DatasetOrigin, PROFILE_TOML};

/// What to train, from what, into where.
#[derive(Debug, Clone)]
pub struct TrainOptions {
    /// The method.
    pub method: Method,
    /// The demo dataset (Zarr).
    pub data: PathBuf,
    /// The run folder.
    pub out: PathBuf,
    /// The profile (its `train.*_steps` already overridden by the caller if asked).
    pub profile: Profile,
    /// Continue the run in `out` from its newest checkpoint.
    pub resume: bool,
    /// Continue from this checkpoint of the run instead (implies `resume`): the run's
    /// newer checkpoints and its loss logs are first moved to `out/superseded/step_N/`,
    /// so that nothing is lost.
    pub checkpoint: Option<PathBuf>,
    /// The device (plain; autodiff is added for training).
    pub device: Device,
    /// Threads that work a step's shards (`train.shards`). A machine setting: the run's
    /// results are the same for every value.
    pub threads: usize,
}

/// Loss summary of one stage, read back from its log.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct StageSummary {
    /// The stage.
    pub name: String,
    /// Steps in its log.
    pub steps: u64,
    /// Mean loss of the first 1 % of steps (at least one).
    pub first_loss: f64,
    /// Mean loss of the last 1 % of steps (at least one).
    pub last_loss: f64,
    /// Training seconds at the end of the stage (cumulative over the run).
    pub secs: f64,
    /// The last validation loss measured (`None` without held-out episodes).
    pub val_loss: Option<f64>,
}

/// What a finished run left.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TrainSummary {
    /// The run folder.
    pub run_dir: PathBuf,
    /// The final checkpoint.
    pub checkpoint: PathBuf,
    /// Per stage.
    pub stages: Vec<StageSummary>,
}

/// The stream ids of per-step random draws besides the device's.
const CROP_STREAM: u64 = 0xC409_0000_0000_0001;
const TIMESTEP_STREAM: u64 = 0x7153_0000_0000_0002;
const INIT_STREAM: u64 = 0x1417_0000_0000_0003;
const LOADER_STREAM: u64 = 0x10AD_0000_0000_0004;
/// The stream of the diffusion noise ε and of the VAE's reparameterisation noise.
pub(crate) const NOISE_STREAM: u64 = 0x4015_0000_0000_0005;
/// The fit measure's draws ([`DenoiserLoss::fit`]), apart from every training stream.
const FIT_STREAM: u64 = 0xF17F_0000_0000_0006;

fn io(path: &Path, source: std::io::Error) -> TrainError {
    TrainError::Io {
        path: path.to_owned(),
        source,
    }
}

fn write_run_files(
    out: &Path,
    run: &RunConfig,
    origin: &DatasetOrigin,
    resume: bool,
) -> Result<(), TrainError> {
    let config = out.join(CONFIG_JSON);
    if !resume && (config.exists() || out.join("checkpoints").exists()) {
        return Err(TrainError::Exists(out.to_owned()));
    }
    std::fs::create_dir_all(out).map_err(|e| io(out, e))?;
    let json = serde_json::to_string_pretty(run).map_err(|e| TrainError::Model {
        stage: "config",
        reason: e.to_string(),
    })?;
    let toml = run
        .profile
        .to_toml_string()
        .map_err(|e| TrainError::Model {
            stage: "config",
            reason: e.to_string(),
        })?;
    let origin = serde_json::to_string_pretty(origin).map_err(|e| TrainError::Model {
        stage: "config",
        reason: e.to_string(),
    })?;
    for (name, text) in [
        (CONFIG_JSON, json),
        (PROFILE_TOML, toml),
        (DATASET_JSON, origin),
    ] {
        let path = out.join(name);
        let tmp = out.join(format!(".{name}.tmp"));
        std::fs::write(&tmp, text).map_err(|e| io(&tmp, e))?;
        std::fs::rename(&tmp, &path).map_err(|e| io(&path, e))?;
    }
    Ok(())
}

/// Trains `options.method` and returns where the result is.
///
/// # Errors
/// [`TrainError`] naming the missing key, bad setting, mismatched checkpoint or the step
/// at which the loss diverged.
pub fn train(
    options: &TrainOptions,
    progress: &mut dyn FnMut(Event<'_>),
) -> Result<TrainSummary, TrainError> {
    let fresh = !options.resume
        && options.checkpoint.is_none()
        && !options.out.join(CONFIG_JSON).exists()
        && !options.out.join("checkpoints").exists();
    let created_dir = !options.out.exists();
    let result = train_run(options, progress);
    if result.is_err() && fresh {
        forget_unstarted_run(&options.out, created_dir);
    }
    result
}

/// After a fresh run failed before its first checkpoint, takes back the files that mark
/// the folder as holding a run, so that the same command can be rerun once the cause is
/// fixed. The loss logs stay (they show where it failed); a folder this call created and
/// that is left empty goes too.
fn forget_unstarted_run(out: &Path, created_dir: bool) {
    let checkpoints = out.join("checkpoints");
    let started = std::fs::read_dir(&checkpoints).is_ok_and(|mut d| d.next().is_some());
    if started {
        return;
    }
    let _ = std::fs::remove_dir(&checkpoints);
    for name in [CONFIG_JSON, PROFILE_TOML, DATASET_JSON] {
        let _ = std::fs::remove_file(out.join(name));
    }
    if created_dir {
        let _ = std::fs::remove_dir(out);
    }
}

fn train_run(
    options: &TrainOptions,
    progress: &mut dyn FnMut(Event<'_>),
) -> Result<TrainSummary, TrainError> {
    let dataset = Dataset::open(&options.data).map_err(prepare::PrepareError::from)?;
    let spec = prepare::data_spec(&dataset, options.method, &options.profile.observation)?;
    let task = dataset
        .attrs()
        .get("task")
        .and_then(serde_json::Value::as_str);
    let run = RunConfig::new(options.method, &options.profile.for_task(task), &spec)?;
    let meta = CheckpointMeta::of_run(&run)?;
    let origin = DatasetOrigin::of(&dataset, &options.data).map_err(prepare::PrepareError::from)?;
    if !options.resume && options.checkpoint.is_none() {
        write_run_files(&options.out, &run, &origin, false)?;
    }
    let manager = CheckpointManager::new(
        options.out.join("checkpoints"),
        run.profile.train.checkpoint_keep,
    )?;
    // A checkpoint of another method, profile or config is refused here, by name,
    // before anything in the run folder is touched.
    let resume_from = if let Some(path) = &options.checkpoint {
        let checkpoint = Checkpoint::open(path, &meta)?;
        supersede_newer(&manager, &options.out, checkpoint.state().step, progress)?;
        Some(checkpoint)
    } else if options.resume {
        match manager.open_newest_valid(&meta)? {
            Some((checkpoint, skipped)) => {
                for e in &skipped {
                    let message = format!(
                        "skipped a checkpoint that does not verify ({e}); resuming from {}",
                        checkpoint.path().display()
                    );
                    progress(Event::Warning { message: &message });
                }
                Some(checkpoint)
            }
            None => None,
        }
    } else {
        None
    };
    if let Some(checkpoint) = &resume_from {
        check_stage_lengths(&run, checkpoint)?;
    }
    if options.resume || options.checkpoint.is_some() {
        write_run_files(&options.out, &run, &origin, true)?;
    }
    let raw = prepare::load(&dataset, &spec)?;
    let norms = Normalizers::fit(&raw)?;
    let t = &run.profile.train;
    let mut ctx = StageContext {
        seed: t.seed,
        device: options.device.clone().autodiff(),
        manager: &manager,
        meta: &meta,
        optimizer: &t.optimizer,
        warmup_steps: t.warmup_steps,
        lr_decay: t.lr_schedule,
        checkpoint_every: t.checkpoint_every,
        sharding: Sharding {
            shards: t.shards,
            threads: options.threads,
        },
        run_dir: options.out.clone(),
        progress,
        elapsed_secs: 0.0,
    };
    let stages = match &run.model {
        MethodModel::Diffusion(config) => {
            let data = norms.normalized(raw)?;
            let plan = StagePlan {
                name: "diffusion",
                offset: 0,
                steps: t.diffusion_steps,
            };
            let common = Common {
                run: &run,
                spec: &spec,
                norms: &norms,
            };
            train_denoiser(
                &mut ctx,
                common,
                config,
                data,
                prepare::TARGET,
                plan,
                resume_from.as_ref(),
                &|w| Ok(w),
            )?;
            vec![plan]
        }
        MethodModel::Cgp(config) => super::run_cgp::train_cgp(
            &mut ctx,
            &run,
            &spec,
            config,
            raw,
            norms,
            resume_from.as_ref(),
        )?,
    };
    let checkpoint = manager.latest()?.ok_or_else(|| TrainError::Model {
        stage: "final",
        reason: "no checkpoint was written".into(),
    })?;
    Ok(TrainSummary {
        run_dir: options.out.clone(),
        checkpoint,
        stages: stages
            .iter()
            .map(|p| summarize(&options.out, p.name))
            .collect::<Result<_, _>>()?,
    })
}

/// Before a resume from an older checkpoint (at `step`): the run's checkpoints after it
/// and a copy of its loss logs go to `out/superseded/<newest checkpoint's name>/`, named
/// in a warning.
fn supersede_newer(
    manager: &CheckpointManager,
    out: &Path,
    step: u64,
    progress: &mut dyn FnMut(Event<'_>),
) -> Result<(), TrainError> {
    let newer: Vec<(u64, PathBuf)> = manager
        .list()?
        .into_iter()
        .filter(|(s, _)| *s > step)
        .collect();
    let Some((_, newest)) = newer.last() else {
        return Ok(());
    };
    let aside = out
        .join("superseded")
        .join(newest.file_name().unwrap_or_default());
    std::fs::create_dir_all(&aside).map_err(|e| io(&aside, e))?;
    for entry in std::fs::read_dir(out).map_err(|e| io(out, e))? {
        let path = entry.map_err(|e| io(out, e))?.path();
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned());
        if name
            .as_deref()
            .is_some_and(|n| n.starts_with("loss_") && n.ends_with(".jsonl"))
        {
            let to = aside.join(path.file_name().unwrap_or_default());
            std::fs::copy(&path, &to).map_err(|e| io(&to, e))?;
        }
    }
    for (_, path) in &newer {
        let to = aside.join(path.file_name().unwrap_or_default());
        std::fs::rename(path, &to).map_err(|e| io(&to, e))?;
    }
    let message = format!(
        "resuming from step {step}: {} newer checkpoint(s) and the loss logs moved to {}",
        newer.len(),
        aside.display()
    );
    progress(Event::Warning { message: &message });
    Ok(())
}

/// The stages of a method in order, as `(stage, profile field, flag)`.
fn stage_lengths(run: &RunConfig) -> Vec<(&'static str, &'static str, &'static str, u64)> {
    let t = &run.profile.train;
    let [vae, mapping, diffusion] = STAGE_LENGTH_FIELDS;
    let last = ("diffusion", diffusion, "--steps", t.diffusion_steps);
    match run.model {
        MethodModel::Diffusion(_) => vec![last],
        MethodModel::Cgp(_) => vec![
            ("vae", vae, "--vae-steps", t.vae_steps),
            ("mapping", mapping, "--mapping-steps", t.mapping_steps),
            last,
        ],
    }
}

/// A resume may give new stage lengths (the checkpoint's meta leaves them out of its
/// comparison): a stage the checkpoint has passed keeps its length (the later stages'
/// step numbers start where it ends), and the checkpoint's own stage must not end before
/// the checkpoint's step. A longer current or later stage extends the run: its learning
/// rate schedule is then the one of the new length, from the resumed step on.
fn check_stage_lengths(run: &RunConfig, checkpoint: &Checkpoint) -> Result<(), TrainError> {
    let state = checkpoint.state();
    let saved = &checkpoint.meta().config["profile"]["train"];
    let mut offset = 0;
    for (stage, field, flag, steps) in stage_lengths(run) {
        let before = saved[field].as_u64().unwrap_or(steps);
        if stage == state.stage {
            if offset + steps < state.step {
                return Err(TrainError::Length {
                    flag,
                    value: steps,
                    reason: format!(
                        "the checkpoint {} has trained {} steps of the {stage} stage already",
                        checkpoint.path().display(),
                        state.step - offset
                    ),
                });
            }
            return Ok(());
        }
        if steps != before {
            return Err(TrainError::Length {
                flag,
                value: steps,
                reason: format!(
                    "the run is past its {stage} stage ({before} steps; the checkpoint {} is in \
                     its {} stage): only the current stage and later ones can change length",
                    checkpoint.path().display(),
                    state.stage
                ),
            });
        }
        offset += steps;
    }
    Ok(())
}

fn summarize(run_dir: &Path, stage: &str) -> Result<StageSummary, TrainError> {
    let records = super::log::read(run_dir.join(format!("loss_{stage}.jsonl")))?;
    let k = (records.len() / 100).max(1).min(records.len().max(1));
    let mean = |r: &[super::log::LossRecord]| {
        r.iter().map(|x| x.loss).sum::<f64>() / r.len().max(1) as f64
    };
    Ok(StageSummary {
        name: stage.to_owned(),
        steps: records.last().map_or(0, |r| r.step),
        first_loss: mean(&records[..k.min(records.len())]),
        last_loss: mean(&records[records.len().saturating_sub(k)..]),
        secs: records.last().map_or(0.0, |r| r.secs),
        val_loss: records.iter().rev().find_map(|r| r.val_loss),
    })
}

/// What every stage of a run shares.
#[derive(Clone, Copy)]
pub(crate) struct Common<'a> {
    pub run: &'a RunConfig,
    pub spec: &'a DataSpec,
    pub norms: &'a Normalizers,
}

/// Where the stage `plan` stands in the checkpoint resumed from.
pub(crate) enum Position {
    /// Not started.
    Fresh,
    /// Started; continue from the checkpoint.
    Resume,
    /// Finished before the checkpoint: load its weights and move on.
    Done,
}

pub(crate) fn position(ckpt: Option<&Checkpoint>, plan: StagePlan) -> Position {
    match ckpt {
        None => Position::Fresh,
        Some(c) if c.state().step >= plan.end() => Position::Done,
        Some(c) if c.state().stage == plan.name => Position::Resume,
        Some(c) if c.state().step > plan.offset => Position::Done,
        Some(_) => Position::Fresh,
    }
}

/// The resume state of a started stage.
pub(crate) fn resume_state<M: Module>(
    ctx: &StageContext<'_>,
    ckpt: &Checkpoint,
    plan: StagePlan,
    ema: Option<Ema<M>>,
) -> Result<StageResume<M>, TrainError> {
    let s = ckpt.state();
    Ok(StageResume {
        done: s.step - plan.offset,
        optim: ckpt.load_optimizer("optimizer", ctx.optimizer.init())?,
        loader: s.loader,
        ema,
        elapsed_secs: s.elapsed_secs,
    })
}

/// A model initialised from the run's seed and the stage (independent of resumes).
pub(crate) fn seeded_init<M>(
    ctx: &StageContext<'_>,
    plan: StagePlan,
    init: impl FnOnce(&Device) -> M,
) -> M {
    ctx.device
        .seed(derive_seed(ctx.seed ^ INIT_STREAM, plan.offset));
    init(&ctx.device)
}

/// The loader of a stage over the training episodes of `data`.
pub(crate) fn loader(
    ctx: &StageContext<'_>,
    run: &RunConfig,
    data: ReplayData,
    sampler: &SamplerConfig,
    plan: StagePlan,
) -> Result<BatchLoader, TrainError> {
    let (train, val) = SequenceSampler::split(&data, sampler);
    Ok(BatchLoader::new(
        Arc::new(data),
        train,
        run.profile.train.batch_size,
        derive_seed(ctx.seed ^ LOADER_STREAM, plan.offset),
    )?
    .with_validation(val))
}

/// The sampler of frame-wise stages (VAE, mapping): windows of one row.
pub(crate) fn frame_sampler(run: &RunConfig) -> SamplerConfig {
    let t = &run.profile.train;
    SamplerConfig {
        val_ratio: t.val_ratio,
        seed: t.seed,
        batch_size: t.batch_size,
        ..SamplerConfig::diffusion_policy(1, 1, 1)
    }
}

/// The sampler of the diffusion stage: windows of T rows, the first T_o of the observed
/// keys (public so that tests can compare a live observation history with the window
/// training builds from the same frames).
pub fn obs_sampler(run: &RunConfig, spec: &DataSpec) -> SamplerConfig {
    let h = &run.profile.horizon;
    let t = &run.profile.train;
    let mut s = SamplerConfig {
        val_ratio: t.val_ratio,
        seed: t.seed,
        batch_size: t.batch_size,
        ..SamplerConfig::diffusion_policy(h.horizon, h.n_obs_steps, h.n_action_steps)
    };
    for key in spec.cameras.iter().map(String::as_str).chain([
        prepare::STATE,
        TACTILE,
        prepare::OBJECT_STATE,
    ]) {
        s = s.with_first_k(key, h.n_obs_steps);
    }
    s
}

/// The observation windows of a training batch.
///
/// # Errors
/// [`TrainError::Model`] for a batch whose arrays are not of the expected types.
pub fn raw_obs<'a>(batch: &'a Batch, spec: &DataSpec) -> Result<RawObs<'a>, TrainError> {
    let state = batch.get(prepare::STATE)?;
    let (b, frames) = (state.shape[0], state.shape[1]);
    let Column::F32(s) = &state.data else {
        return Err(TrainError::Model {
            stage: "diffusion",
            reason: "state is not float".into(),
        });
    };
    let mut images = Vec::new();
    for key in &spec.cameras {
        match &batch.get(key)?.data {
            Column::U8(v) => images.push(std::borrow::Cow::Borrowed(v.as_slice())),
            Column::F32(_) => {
                return Err(TrainError::Model {
                    stage: "diffusion",
                    reason: format!("{key} is not u8 images"),
                });
            }
        }
    }
    let tactile = match (spec.tactile, batch.get(TACTILE)) {
        (None, _) | (_, Err(_)) => None,
        (Some(_), Ok(a)) => Some(match &a.data {
            Column::F32(v) => RawTactile::Array(std::borrow::Cow::Borrowed(v.as_slice())),
            Column::U8(v) => RawTactile::Digit(std::borrow::Cow::Borrowed(v.as_slice())),
        }),
    };
    let object_state = match (spec.object_state, batch.get(prepare::OBJECT_STATE)) {
        (None, _) => None,
        (Some(_), Ok(a)) => match &a.data {
            Column::F32(v) => Some(std::borrow::Cow::Borrowed(v.as_slice())),
            Column::U8(_) => {
                return Err(TrainError::Model {
                    stage: "diffusion",
                    reason: format!("{} is not float", prepare::OBJECT_STATE),
                });
            }
        },
        (Some(_), Err(e)) => return Err(e.into()),
    };
    Ok(RawObs {
        batch: b,
        frames,
        state: s.clone(),
        images,
        image_size: spec.image_size,
        tactile,
        object_state,
    })
}

/// The run's noise scheduler.
///
/// # Errors
/// [`TrainError::Model`] for a bad schedule setting.
pub(crate) fn scheduler(profile: &Profile) -> Result<NoiseScheduler, TrainError> {
    profile.noise_scheduler().map_err(|e| TrainError::Model {
        stage: "diffusion",
        reason: e.to_string(),
    })
}

/// Adds the earlier stages' frozen parts to a diffusion-stage checkpoint.
pub(crate) type Frozen<'f> = dyn Fn(
        crate::checkpoint::CheckpointWriter,
    ) -> Result<crate::checkpoint::CheckpointWriter, crate::checkpoint::CheckpointError>
    + 'f;

/// The diffusion stage's loss of one shard: the observation windows cropped and encoded,
/// the diffusion steps drawn per row, and the ε-prediction loss on `traj_key`. Every
/// draw comes from [`Draw::rng`] (streams `CROP_STREAM`, `TIMESTEP_STREAM`,
/// `NOISE_STREAM`).
pub struct DenoiserLoss<'a> {
    spec: &'a DataSpec,
    seed: u64,
    traj_key: &'a str,
    device: Device,
    schedule: NoiseScheduler,
    pipeline: ImagePipeline,
    timesteps: usize,
    /// CGP: the channel weights of Y = [x, h] ([`latent_loss_weights`]); `None` for the
    /// plain MSE.
    weights: Option<Vec<f32>>,
    /// CGP: the state channels of Y, whose sample error the fit reports on its own.
    state_channels: Option<usize>,
}

/// The per-channel loss weights of CGP's Y = [x, h]: 1 for each of the `state_dim` state
/// channels, `latent_weight` for each of the `latent_dim` latents, scaled to a mean of 1.
/// `None` when `latent_weight` is 1 (the plain MSE, computed as such).
pub fn latent_loss_weights(
    state_dim: usize,
    latent_dim: usize,
    latent_weight: f64,
) -> Option<Vec<f32>> {
    if latent_weight == 1.0 || latent_dim == 0 {
        return None;
    }
    let width = (state_dim + latent_dim) as f64;
    let scale = width / (state_dim as f64 + latent_dim as f64 * latent_weight);
    let mut w = vec![scale as f32; state_dim];
    w.extend(std::iter::repeat_n(
        (latent_weight * scale) as f32,
        latent_dim,
    ));
    Some(w)
}

impl<'a> DenoiserLoss<'a> {
    /// The loss of `run`'s denoiser over `traj_key`, with run seed `seed`.
    ///
    /// # Errors
    /// [`TrainError::Model`] for a profile whose noise schedule is invalid.
    pub fn new(
        run: &RunConfig,
        spec: &'a DataSpec,
        seed: u64,
        traj_key: &'a str,
        device: &Device,
    ) -> Result<Self, TrainError> {
        let (weights, state_channels) = match &run.model {
            MethodModel::Cgp(c) => (
                latent_loss_weights(
                    spec.state_dim,
                    c.latent_dim(),
                    run.profile.diffusion.latent_loss_weight,
                ),
                Some(spec.state_dim),
            ),
            MethodModel::Diffusion(_) => (None, None),
        };
        Ok(Self {
            spec,
            seed,
            traj_key,
            device: device.clone(),
            schedule: scheduler(&run.profile)?,
            pipeline: ImagePipeline::of_run(run),
            timesteps: run.profile.diffusion.train_timesteps,
            weights,
            state_channels,
        })
    }

    /// The mean loss over `batch` (a shard) with the draws of `draw`.
    ///
    /// # Errors
    /// [`TrainError`] naming a missing key or a batch that does not fit the model.
    pub fn loss(&self, m: &Denoiser, batch: &Batch, draw: Draw) -> Result<Tensor<1>, TrainError> {
        let obs: ObsBatch = {
            let raw = raw_obs(batch, self.spec)?;
            let mut crop = draw.rng(self.seed ^ CROP_STREAM);
            self.pipeline
                .obs_batch(&raw, self.spec, Some(&mut crop), &self.device)?
        };
        let traj = batch.get(self.traj_key)?;
        let y0: Tensor<3> = traj.to_tensor(&self.device)?;
        let mut rng = draw.rng(self.seed ^ TIMESTEP_STREAM);
        let t: Vec<usize> = (0..traj.shape[0])
            .map(|_| rng.below(self.timesteps))
            .collect();
        let mut noise = draw.rng(self.seed ^ NOISE_STREAM);
        m.weighted_loss(
            obs,
            y0,
            &t,
            &self.schedule,
            &mut noise,
            self.weights.as_deref(),
        )
        .map_err(|e| TrainError::Model {
            stage: "diffusion",
            reason: e.to_string(),
        })
    }

    /// The fit of `m` to the fixed training windows `batch` (centre-cropped): the
    /// objective, unweighted, at each of [`FIT_TIMESTEPS`] (below J) and J − 1, and one
    /// DDIM sample per window against the data. Draws from its own stream only.
    ///
    /// # Errors
    /// [`TrainError`] naming a missing key or a batch that does not fit the model.
    pub fn fit(&self, m: &Denoiser, batch: &Batch) -> Result<FitRecord, TrainError> {
        let model_err = |e: crate::methods::denoiser::DenoiserError| TrainError::Model {
            stage: "diffusion",
            reason: e.to_string(),
        };
        let raw = raw_obs(batch, self.spec)?;
        let obs = self
            .pipeline
            .obs_batch(&raw, self.spec, None, &self.device)?;
        let traj = batch.get(self.traj_key)?;
        let y0: Tensor<3> = traj.to_tensor(&self.device)?;
        let rows = traj.shape[0];
        let mut steps: Vec<usize> = FIT_TIMESTEPS
            .iter()
            .copied()
            .filter(|&t| t < self.timesteps)
            .collect();
        if steps.last() != Some(&(self.timesteps - 1)) {
            steps.push(self.timesteps - 1);
        }
        let stream = self.seed ^ FIT_STREAM;
        let mut loss_by_t = Vec::with_capacity(steps.len());
        for t in steps {
            let mut noise = SplitMix64::new(derive_seed(stream, t as u64));
            let loss = m
                .loss(
                    obs.clone(),
                    y0.clone(),
                    &vec![t; rows],
                    &self.schedule,
                    &mut noise,
                )
                .map_err(model_err)?;
            loss_by_t.push((t, super::shard::scalar(&loss, "diffusion")?));
        }
        let start =
            SplitMix64::new(derive_seed(stream, u64::MAX)).normal_tensor(y0.dims(), &self.device);
        let cond = m.condition(obs).map_err(model_err)?;
        let sample = m
            .sample_from_noise(cond, start, &self.schedule)
            .map_err(model_err)?;
        let [_, horizon, width] = y0.dims();
        let values = |t: Tensor<3>| -> Result<Vec<f32>, TrainError> {
            t.into_data()
                .try_to_vec::<f32>()
                .map_err(|e| TrainError::Model {
                    stage: "diffusion",
                    reason: format!("{e:?}"),
                })
        };
        let (data, sample) = (values(y0)?, values(sample)?);
        let sample_error = mean_abs_error(&data, &sample, width, 0..width);
        let sample_error_state = self
            .state_channels
            .map(|sd| mean_abs_error(&data, &sample, width, 0..sd));
        Ok(FitRecord {
            loss_by_t,
            sample_error,
            sample_error_state,
            sample_change: row_change(&sample, horizon, width),
            data_change: row_change(&data, horizon, width),
        })
    }
}

/// Diffusion steps at which [`DenoiserLoss::fit`] measures the objective (J − 1 is added).
pub const FIT_TIMESTEPS: [usize; 4] = [0, 6, 12, 50];

/// Mean |sample − data| over the channels `channels` of `[…, width]` rows.
fn mean_abs_error(data: &[f32], sample: &[f32], width: usize, channels: Range<usize>) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for (d, s) in data.chunks_exact(width).zip(sample.chunks_exact(width)) {
        for (a, b) in d[channels.clone()].iter().zip(&s[channels.clone()]) {
            sum += f64::from((a - b).abs());
            n += 1;
        }
    }
    sum / n.max(1) as f64
}

/// Mean |row r+1 − row r| of `[batch, horizon, width]` values.
fn row_change(v: &[f32], horizon: usize, width: usize) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for window in v.chunks_exact(horizon * width) {
        for r in 1..horizon {
            for d in 0..width {
                sum += f64::from((window[r * width + d] - window[(r - 1) * width + d]).abs());
                n += 1;
            }
        }
    }
    sum / n.max(1) as f64
}

/// The diffusion stage: the denoiser over the trajectory `traj_key` of `data`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn train_denoiser(
    ctx: &mut StageContext<'_>,
    common: Common<'_>,
    config: &DenoiserConfig,
    data: ReplayData,
    traj_key: &str,
    plan: StagePlan,
    ckpt: Option<&Checkpoint>,
    frozen: &Frozen<'_>,
) -> Result<Denoiser, TrainError> {
    let model_err = |e: super::super::methods::denoiser::DenoiserError| TrainError::Model {
        stage: "diffusion",
        reason: e.to_string(),
    };
    let init = |d: &Device| config.init(d).map_err(model_err);
    let ema_config = common.run.profile.train.ema.clone();
    let mut model = seeded_init(ctx, plan, init)?;
    let pos = position(ckpt, plan);
    let mut resume = None;
    if let (Some(c), Position::Resume | Position::Done) = (ckpt, &pos) {
        model = c.load_module("denoiser", model)?;
        let ema_model = c.load_module("ema", init(&ctx.device)?)?;
        let ema = Ema::from_parts(
            ema_model,
            c.state().ema_step.unwrap_or(0),
            ema_config.clone(),
        );
        if matches!(pos, Position::Done) {
            return Ok(ema.model);
        }
        resume = Some(resume_state(ctx, c, plan, Some(ema))?);
    }
    let mut keep: Vec<String> = common.spec.cameras.clone();
    keep.extend([
        prepare::STATE.to_owned(),
        TACTILE.to_owned(),
        prepare::OBJECT_STATE.to_owned(),
        traj_key.to_owned(),
    ]);
    let (ends, arrays) = data.into_parts();
    let arrays = arrays
        .into_iter()
        .filter(|(k, _)| keep.contains(k))
        .collect();
    let data = ReplayData::from_arrays(ends, arrays)?;
    let mut loader = loader(
        ctx,
        common.run,
        data,
        &obs_sampler(common.run, common.spec),
        plan,
    )?;
    let loss = DenoiserLoss::new(common.run, common.spec, ctx.seed, traj_key, &ctx.device)?;
    let loss_fn = |m: &Denoiser, batch: &Batch, draw: Draw| loss.loss(m, batch, draw);
    let norms = common.norms;
    let save =
        |w: crate::checkpoint::CheckpointWriter, m: &Denoiser, ema: Option<&Ema<Denoiser>>| {
            let mut w = frozen(w)?
                .module("denoiser", m)?
                .json("normalizers", norms)?;
            if let Some(e) = ema {
                w = w.module("ema", &e.model)?;
            }
            Ok(w)
        };
    let (_, ema) = super::stage::run_stage(
        ctx,
        plan,
        model,
        resume,
        |m| Some(Ema::new(m, ema_config)),
        &mut loader,
        &loss_fn,
        &save,
        Some(&|m: &Denoiser, batch: &Batch| loss.fit(m, batch)),
    )?;
    ema.map(|e| e.model).ok_or(TrainError::Model {
        stage: "diffusion",
        reason: "the diffusion stage has no EMA".into(),
    })
}
