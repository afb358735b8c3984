//! A trained policy loaded from a run folder: [`TrainedPolicy`] implements [`Policy`] for
//! CGP and both baselines, from the newest checkpoint (or a given one), with the EMA
//! weights of the denoiser and the normalisers saved next to them. This is inference: it
//! uses the policy's own preprocessing ([`crate::preprocess`]), checkpoints
//! ([`crate::checkpoint`]) and RNG ([`crate::rng`]), never the training code.
//!
//! Per replanning: the T_o observations are normalised exactly as at training (state and
//! tactile by the saved normalisers, images pooled and centre-cropped), 8 DDIM steps
//! sample a trajectory from host-drawn noise, and
//! - the baselines unnormalise it into targets;
//! - CGP splits it into x̂ and ĥ, decodes the rows it needs with the VAE (taxel arrays;
//!   Digit360 on request), maps each (x̂, û) to a target with M_φ, and reports x̂, ĥ and the
//!   decoded tactile.
//!
//! **Window rows.** The diffused window has rows t − T_o + 1 … t − T_o + T. The baselines'
//! row r is a_{t−T_o+1+r}; CGP's row r is [x, h]_{t−T_o+2+r} (its training rows hold the
//! *next* state, see `train::derived`). The targets executed are the T_a rows from row
//! T_o − 1 (a_t onwards, as diffusion_policy), and CGP's plan rows start at window row
//! T_o − 2, so that `predicted_*[k]` is x̂_{t+k} (see [`crate::policy`]).
//!
//! **Seeding and batches.** A row's starting noise is drawn on the host from its
//! [`PlanSeed`] (episode seed, replanning index) alone. [`Policy::act_batch`] computes
//! every row as its own batch-1 pass: gemm picks its kernels and K-blocking by matrix size,
//! so rows of a batch of 8 differ from the same rows alone in the last bits, and a rollout
//! would then depend on which other episodes happen to be replanning with it.
//! [`TrainedPolicy::plan_raw`] runs true batches (benchmarks measure both).
//! [`Policy::act`] seeds call `k` after [`Policy::reset`] with (policy seed, k).

use std::path::{Path, PathBuf};

use burn::tensor::{Device, Tensor, TensorData};
use cgp_env::observation::ObservationHistory;

use crate::checkpoint::{Checkpoint, CheckpointError, CheckpointManager, CheckpointMeta};
use crate::diffusion::NoiseScheduler;
use crate::methods::Method;
use crate::methods::build::{MethodModel, RunConfig, TactileSpec};
use crate::methods::cgp::Cgp;
use crate::methods::denoiser::Denoiser;
use crate::normalizer::MinMaxNormalizer;
use crate::parallel::map_indexed;
use crate::policy::{Decode, Plan, PlanOptions, PlanSeed, Policy, PolicyError};
use crate::preprocess::{ImagePipeline, Normalizers};

/// Why a policy could not be loaded, naming the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LoadError {
    /// `config.json` is missing or does not parse.
    #[error("{path}: {reason}")]
    Config {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// The run has no checkpoint yet.
    #[error("{0}: no checkpoint (train first, or pass a checkpoint directory)")]
    NoCheckpoint(PathBuf),
    /// The checkpoint is corrupt, truncated, or of another method/profile/config.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// The checkpoint lacks a part the method needs.
    #[error("{path}: {reason}")]
    Incomplete {
        /// The checkpoint.
        path: PathBuf,
        /// What is missing.
        reason: String,
    },
    /// The model could not be built.
    #[error("model: {0}")]
    Model(String),
}

mod observe;
mod plans;

enum Networks {
    Cgp(Box<Cgp>),
    Diffusion(Box<Denoiser>),
}

/// See the module doc.
pub struct TrainedPolicy {
    run: RunConfig,
    norms: Normalizers,
    nets: Networks,
    scheduler: NoiseScheduler,
    pipeline: ImagePipeline,
    device: Device,
    checkpoint: PathBuf,
    seed: u64,
    calls: u64,
    threads: usize,
    /// The sign rule of the quaternions it was trained on (live states are put in it).
    quat_rule: crate::run_info::QuatRule,
}

/// Reads a run folder's `config.json`.
///
/// # Errors
/// [`LoadError::Config`] naming the file.
pub fn read_run_config(run_dir: &Path) -> Result<RunConfig, LoadError> {
    let path = run_dir.join(crate::run_info::CONFIG_JSON);
    let text = std::fs::read_to_string(&path).map_err(|e| LoadError::Config {
        path: path.clone(),
        reason: e.to_string(),
    })?;
    serde_json::from_str(&text).map_err(|e| LoadError::Config {
        path,
        reason: e.to_string(),
    })
}

/// The checkpoints of a run folder that hold a finished diffusion stage's EMA weights,
/// oldest first.
///
/// # Errors
/// [`LoadError`] for an unreadable checkpoint folder.
pub fn policy_checkpoints(run_dir: &Path) -> Result<Vec<PathBuf>, LoadError> {
    let manager = CheckpointManager::new(run_dir.join("checkpoints"), usize::MAX)?;
    let mut out = Vec::new();
    for (_, dir) in manager.list()? {
        if let Ok(ckpt) = Checkpoint::open_unchecked(&dir)
            && ckpt.state().stage == "diffusion"
            && ckpt.has("ema.safetensors")
        {
            out.push(dir);
        }
    }
    Ok(out)
}

impl TrainedPolicy {
    /// Loads the newest checkpoint of the run in `run_dir`. With `expect`, the checkpoint
    /// must be of that method and profile name.
    ///
    /// # Errors
    /// [`LoadError`] naming the file and the mismatch.
    pub fn load(
        run_dir: &Path,
        expect: Option<(Method, &str)>,
        device: &Device,
    ) -> Result<Self, LoadError> {
        let manager = CheckpointManager::new(run_dir.join("checkpoints"), usize::MAX)?;
        let latest = manager
            .latest()?
            .ok_or_else(|| LoadError::NoCheckpoint(run_dir.to_owned()))?;
        Self::load_checkpoint(run_dir, &latest, expect, device)
    }

    /// Loads the checkpoint directory `checkpoint` of the run in `run_dir`.
    ///
    /// # Errors
    /// As [`Self::load`].
    pub fn load_checkpoint(
        run_dir: &Path,
        checkpoint: &Path,
        expect: Option<(Method, &str)>,
        device: &Device,
    ) -> Result<Self, LoadError> {
        let run = read_run_config(run_dir)?;
        let mut meta = CheckpointMeta::of_run(&run)?;
        if let Some((method, profile)) = expect {
            meta.method = method.name().to_owned();
            meta.profile = profile.to_owned();
        }
        let ckpt = Checkpoint::open(checkpoint, &meta)?;
        if ckpt.state().stage != "diffusion" || !ckpt.has("ema.safetensors") {
            return Err(LoadError::Incomplete {
                path: checkpoint.to_owned(),
                reason: format!(
                    "stopped in the {} stage: the diffusion stage has not written its EMA weights yet",
                    ckpt.state().stage
                ),
            });
        }
        let norms: Normalizers = ckpt.json("normalizers")?;
        let nets = match &run.model {
            MethodModel::Diffusion(c) => {
                let d = c
                    .init(device)
                    .map_err(|e| LoadError::Model(e.to_string()))?;
                Networks::Diffusion(Box::new(ckpt.load_module("ema", d)?))
            }
            MethodModel::Cgp(c) => {
                let mut cgp = c
                    .init(device)
                    .map_err(|e| LoadError::Model(e.to_string()))?;
                cgp.denoiser = ckpt.load_module("ema", cgp.denoiser)?;
                cgp.vae = ckpt.load_module("vae", cgp.vae)?;
                cgp.mapping = ckpt.load_module("mapping", cgp.mapping)?;
                if norms.latent.is_none() || norms.mapping.is_none() {
                    return Err(LoadError::Incomplete {
                        path: checkpoint.join("normalizers.json"),
                        reason: "CGP needs the latent and mapping normalisers".into(),
                    });
                }
                Networks::Cgp(Box::new(cgp))
            }
        };
        let origin =
            crate::run_info::DatasetOrigin::read(run_dir).map_err(|reason| LoadError::Config {
                path: run_dir.join(crate::run_info::DATASET_JSON),
                reason,
            })?;
        let mut policy = Self::assemble(run, norms, nets, device, checkpoint.to_owned())?;
        policy.quat_rule = crate::run_info::QuatRule::of(origin.as_ref());
        Ok(policy)
    }

    fn assemble(
        run: RunConfig,
        norms: Normalizers,
        nets: Networks,
        device: &Device,
        checkpoint: PathBuf,
    ) -> Result<Self, LoadError> {
        Ok(Self {
            scheduler: run
                .profile
                .noise_scheduler()
                .map_err(|e| LoadError::Model(e.to_string()))?,
            pipeline: ImagePipeline::of_run(&run),
            seed: run.profile.train.seed,
            run,
            norms,
            nets,
            device: device.clone(),
            checkpoint,
            calls: 0,
            threads: 1,
            quat_rule: crate::run_info::QuatRule::HomeHemisphere,
        })
    }

    /// The sign rule of the state quaternions this policy was trained on; live states
    /// are put in that form before they are normalised.
    #[must_use]
    pub fn quat_rule(&self) -> crate::run_info::QuatRule {
        self.quat_rule
    }

    /// A policy with freshly initialised (untrained) networks and identity normalisers:
    /// the same computation per replanning as a trained one, for latency benchmarks.
    ///
    /// # Errors
    /// [`LoadError::Model`] if the networks cannot be built.
    pub fn untrained(run: RunConfig, device: &Device) -> Result<Self, LoadError> {
        let model = |e: String| LoadError::Model(e);
        let unit = |key: &str, dim: usize| {
            let mut v = vec![-1.0; dim];
            v.extend(vec![1.0; dim]);
            MinMaxNormalizer::fit(key, &v, dim).map_err(|e| model(e.to_string()))
        };
        let spec = &run.data;
        let (nets, latent, mapping) = match &run.model {
            MethodModel::Diffusion(c) => (
                Networks::Diffusion(Box::new(c.init(device).map_err(|e| model(e.to_string()))?)),
                None,
                None,
            ),
            MethodModel::Cgp(c) => (
                Networks::Cgp(Box::new(c.init(device).map_err(|e| model(e.to_string()))?)),
                Some(unit("latent", c.latent_dim())?),
                Some(unit("mapping_label", c.mapping.output_dim())?),
            ),
        };
        let norms = Normalizers {
            state: unit(cgp_data::STATE, spec.state_dim)?,
            action: unit(cgp_data::TARGET, spec.action_dim)?,
            tactile: match spec.tactile {
                Some(TactileSpec::Array { .. }) => Some(unit(cgp_data::TACTILE, 3)?),
                _ => None,
            },
            object_state: spec
                .object_state
                .map(|dim| unit(cgp_data::OBJECT_STATE, dim))
                .transpose()?,
            latent,
            mapping,
        };
        Self::assemble(run, norms, nets, device, PathBuf::new())
    }

    /// The run's config.
    pub fn config(&self) -> &RunConfig {
        &self.run
    }

    /// The checkpoint loaded.
    pub fn checkpoint(&self) -> &Path {
        &self.checkpoint
    }

    /// Seeds [`Policy::act`]'s sampling noise (e.g. from the rollout's seed); also resets.
    pub fn reseed(&mut self, seed: u64) {
        self.seed = seed;
        self.calls = 0;
    }

    /// Plans the rows of an `act_batch` on up to `threads` threads (default 1). Each row is
    /// planned on its own, so the plans are the same for every value.
    pub fn set_threads(&mut self, threads: usize) {
        self.threads = threads.max(1);
    }

    /// Executes `n` rows of each plan instead of the profile's T_a (diffusion_policy's
    /// `n_action_steps`, an inference-time choice: the network and its plans are the same,
    /// the loop replans sooner or later).
    ///
    /// # Errors
    /// [`PolicyError::Other`] when `n` does not fit the horizon, naming it.
    pub fn set_action_steps(&mut self, n: usize) -> Result<(), PolicyError> {
        let h = &mut self.run.profile.horizon;
        h.check_action_steps(n)
            .map_err(|reason| PolicyError::Other(format!("action steps {reason}")))?;
        h.n_action_steps = n;
        Ok(())
    }

    /// The normalisers the policy was trained with.
    pub fn normalizers(&self) -> &Normalizers {
        &self.norms
    }

    /// Hand joints n_h of the robot the policy was trained for.
    pub fn n_hand(&self) -> usize {
        self.run.data.n_hand
    }
}

fn tensor3(values: Vec<f32>, shape: [usize; 3], device: &Device) -> Tensor<3> {
    Tensor::from_data(TensorData::new(values, shape), device)
}

fn host<const D: usize>(t: Tensor<D>) -> Result<Vec<f32>, PolicyError> {
    t.into_data()
        .try_to_vec::<f32>()
        .map_err(|e| PolicyError::Other(format!("cannot read the network output back: {e:?}")))
}

/// Re-labels a batch-1 error as row `row`'s.
fn in_row(err: PolicyError, row: usize) -> PolicyError {
    match err {
        PolicyError::NonFinite { step, index, .. } => PolicyError::NonFinite { row, step, index },
        PolicyError::Observation(s) => PolicyError::Observation(format!("row {row}: {s}")),
        PolicyError::Other(s) => PolicyError::Other(format!("row {row}: {s}")),
    }
}

impl Policy for TrainedPolicy {
    fn name(&self) -> &str {
        self.run.method.name()
    }

    fn reset(&mut self) {
        self.calls = 0;
    }

    fn act(&mut self, history: &ObservationHistory) -> Result<Plan, PolicyError> {
        let seed = PlanSeed {
            episode_seed: self.seed,
            replan: self.calls,
        };
        self.calls += 1;
        let options = PlanOptions {
            decode: Decode::Horizon,
        };
        self.act_batch(&[history], &[seed], options)
            .pop()
            .unwrap_or_else(|| Err(PolicyError::Other("empty plan batch".into())))
    }

    fn act_batch(
        &mut self,
        histories: &[&ObservationHistory],
        seeds: &[PlanSeed],
        options: PlanOptions,
    ) -> Vec<Result<Plan, PolicyError>> {
        if histories.len() != seeds.len() {
            let msg = format!("{} seeds for {} histories", seeds.len(), histories.len());
            return histories
                .iter()
                .enumerate()
                .map(|(row, _)| Err(in_row(PolicyError::Other(msg.clone()), row)))
                .collect();
        }
        let rows: Vec<(&ObservationHistory, PlanSeed)> = histories
            .iter()
            .copied()
            .zip(seeds.iter().copied())
            .collect();
        let this = &*self;
        map_indexed(rows, self.threads, |row, (history, seed)| {
            this.plan_one(history, seed, options)
                .map_err(|e| in_row(e, row))
        })
        .unwrap_or_else(|e| {
            let msg = e.to_string();
            (0..histories.len())
                .map(|row| Err(in_row(PolicyError::Other(msg.clone()), row)))
                .collect()
        })
    }
}
