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

use std::borrow::Cow;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::time::Instant;

use burn::tensor::{Device, Tensor, TensorData};
use cgp_env::observation::{CAMERAS, ObservationHistory, Tactile};
use cgp_env::spaces::{Layout, names};

use crate::checkpoint::{Checkpoint, CheckpointError, CheckpointManager, CheckpointMeta};
use crate::diffusion::NoiseScheduler;
use crate::methods::Method;
use crate::methods::build::{MethodModel, RunConfig, TactileSpec};
use crate::methods::cgp::{Cgp, TactileVae};
use crate::methods::denoiser::Denoiser;
use crate::normalizer::MinMaxNormalizer;
use crate::policy::{
    Decode, Plan, PlanOptions, PlanSeed, PlanTiming, Policy, PolicyError, check_finite,
};
use crate::preprocess::{self, ImagePipeline, Normalizers, RawObs, RawTactile};
use crate::rng::{SplitMix64, derive_seed};

/// Stream of the DDIM starting noise, mixed into the episode seed.
const NOISE_STREAM: u64 = 0xD1FF_0000_0000_0005;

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
}

/// Reads a run folder's `config.json`.
///
/// # Errors
/// [`LoadError::Config`] naming the file.
pub fn read_run_config(run_dir: &Path) -> Result<RunConfig, LoadError> {
    let path = run_dir.join("config.json");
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
        Self::assemble(run, norms, nets, device, checkpoint.to_owned())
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
        })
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

    /// The raw (batch-1) observation windows of a history, normalised as at training.
    ///
    /// # Errors
    /// [`PolicyError::Observation`] naming what does not fit.
    pub fn raw_obs<'a>(&self, history: &'a ObservationHistory) -> Result<RawObs<'a>, PolicyError> {
        let bad = |s: String| PolicyError::Observation(s);
        let spec = &self.run.data;
        let frames = history.len();
        if frames != self.run.profile.horizon.n_obs_steps {
            return Err(bad(format!(
                "{frames} observations, the policy needs T_o = {}",
                self.run.profile.horizon.n_obs_steps
            )));
        }
        let [h, w] = spec.image_size;
        let per_camera = h * w * 3;
        let mut state = Vec::new();
        let mut images: Vec<Vec<u8>> = vec![Vec::new(); spec.cameras.len()];
        let mut tactile_f = Vec::new();
        let mut tactile_b = Vec::new();
        for o in history.window() {
            if o.state.len() != spec.state_dim {
                return Err(bad(format!(
                    "state has {} values, expected {}",
                    o.state.len(),
                    spec.state_dim
                )));
            }
            let mut x = o.state.clone();
            self.norms
                .state
                .normalize(&mut x)
                .map_err(|e| bad(e.to_string()))?;
            state.extend(x.iter().map(|&v| v as f32));
            if [o.camera.height, o.camera.width] != [h, w] {
                return Err(bad(format!(
                    "camera images are {} × {}, the policy was trained on {h} × {w}",
                    o.camera.height, o.camera.width
                )));
            }
            for (key, dst) in spec.cameras.iter().zip(&mut images) {
                let name = cgp_data::camera_of_key(key).unwrap_or(key);
                let c = CAMERAS
                    .iter()
                    .position(|n| *n == name)
                    .ok_or_else(|| bad(format!("no camera {name} in the observation")))?;
                let src = o
                    .images
                    .get(c * per_camera..(c + 1) * per_camera)
                    .ok_or_else(|| bad(format!("camera {name}: image buffer too short")))?;
                dst.extend_from_slice(src);
            }
            match (&o.tactile, &spec.tactile) {
                (_, None) => {}
                (Tactile::Array(v), Some(TactileSpec::Array { .. })) => {
                    tactile_f.extend(self.normalized_taxels(v)?);
                }
                (Tactile::Images(b), Some(TactileSpec::Digit { .. })) => {
                    tactile_b.extend_from_slice(b);
                }
                _ => {
                    return Err(bad(
                        "tactile observation of the other modality (array vs Digit360)".into(),
                    ));
                }
            }
        }
        let tactile = match spec.tactile {
            None => None,
            Some(TactileSpec::Digit { .. }) => Some(RawTactile::Digit(Cow::Owned(tactile_b))),
            Some(TactileSpec::Array { .. }) => Some(RawTactile::Array(Cow::Owned(tactile_f))),
        };
        Ok(RawObs {
            batch: 1,
            frames,
            state,
            images: images.into_iter().map(Cow::Owned).collect(),
            image_size: spec.image_size,
            tactile,
        })
    }

    fn normalized_taxels(&self, forces: &[f32]) -> Result<Vec<f32>, PolicyError> {
        let mut v = forces.to_vec();
        if let Some(n) = &self.norms.tactile {
            preprocess::apply(n, &mut v).map_err(|e| PolicyError::Observation(e.to_string()))?;
        }
        Ok(v)
    }

    /// Plans for every window of a batch at once (one forward pass of batch `raw.batch`;
    /// row i's noise from `seeds[i]`). Rows of a true batch are not bitwise those of the
    /// same windows alone (see the module doc): rollouts use [`Policy::act_batch`].
    ///
    /// # Errors
    /// [`PolicyError`] for observations that do not fit or a non-finite target (naming the
    /// row).
    pub fn plan_raw(
        &self,
        raw: &RawObs<'_>,
        seeds: &[PlanSeed],
        options: PlanOptions,
    ) -> Result<Vec<Plan>, PolicyError> {
        let other = |e: String| PolicyError::Other(e);
        let start = Instant::now();
        if seeds.len() != raw.batch {
            return Err(other(format!(
                "{} seeds for a batch of {}",
                seeds.len(),
                raw.batch
            )));
        }
        let obs = self
            .pipeline
            .obs_batch(raw, &self.run.data, None, &self.device)
            .map_err(|e| PolicyError::Observation(e.to_string()))?;
        let denoiser = match &self.nets {
            Networks::Cgp(c) => &c.denoiser,
            Networks::Diffusion(d) => d,
        };
        let cond = denoiser
            .condition(obs)
            .map_err(|e| PolicyError::Observation(e.to_string()))?;
        // GPU backends run asynchronously: wait, so the timings are of the work.
        self.device.sync().map_err(|e| other(format!("{e:?}")))?;
        let encode_secs = start.elapsed().as_secs_f64();
        let y = denoiser
            .sample_from_noise(cond, self.noise(seeds, denoiser), &self.scheduler)
            .map_err(|e| other(e.to_string()))?;
        let [b, t, w] = y.dims();
        let y_host = host(y.clone())?; // reading back waits for the device
        let denoise_secs = start.elapsed().as_secs_f64() - encode_secs;
        let mut plans = match &self.nets {
            Networks::Diffusion(_) => self.baseline_plans(&y_host, [b, t, w])?,
            Networks::Cgp(c) => self.cgp_plans(c, y, &y_host, options.decode)?,
        };
        let total = start.elapsed().as_secs_f64();
        for (row, plan) in plans.iter_mut().enumerate() {
            check_finite(row, &plan.targets)?;
            plan.timing = PlanTiming {
                encode_secs,
                denoise_secs,
                mapping_secs: total - encode_secs - denoise_secs,
                total_secs: total,
            };
        }
        Ok(plans)
    }

    /// The plan the post-sampling path makes from a given (normalised) trajectory
    /// `[T, width]` instead of a sampled one: a_{t−T_o+1..} for the baselines, Y = [x, h]
    /// rows (CGP). With a training window's trajectory this is exactly what the policy
    /// must output when its denoiser is perfect, so it tests the row alignment,
    /// unnormalisation, decoding and residual mapping without a sampler.
    ///
    /// # Errors
    /// A trajectory of the wrong length, or a non-finite target.
    pub fn plan_from_trajectory(
        &self,
        y_normalized: &[f32],
        options: PlanOptions,
    ) -> Result<Plan, PolicyError> {
        let denoiser = match &self.nets {
            Networks::Cgp(c) => &c.denoiser,
            Networks::Diffusion(d) => d,
        };
        let (t, w) = (denoiser.horizon(), denoiser.width());
        if y_normalized.len() != t * w {
            return Err(PolicyError::Observation(format!(
                "a trajectory of {} values, expected {t} × {w}",
                y_normalized.len()
            )));
        }
        let mut plans = match &self.nets {
            Networks::Diffusion(_) => self.baseline_plans(y_normalized, [1, t, w])?,
            Networks::Cgp(c) => {
                let y = tensor3(y_normalized.to_vec(), [1, t, w], &self.device);
                self.cgp_plans(c, y, y_normalized, options.decode)?
            }
        };
        let plan = plans
            .pop()
            .ok_or_else(|| PolicyError::Other("empty plan batch".into()))?;
        check_finite(0, &plan.targets)?;
        Ok(plan)
    }

    /// The normalisers the policy was trained with.
    pub fn normalizers(&self) -> &Normalizers {
        &self.norms
    }

    /// The starting noise `[batch, T, width]`, row i drawn from `seeds[i]` alone.
    fn noise(&self, seeds: &[PlanSeed], denoiser: &Denoiser) -> Tensor<3> {
        let (t, w) = (denoiser.horizon(), denoiser.width());
        let mut values = Vec::with_capacity(seeds.len() * t * w);
        for s in seeds {
            let mut rng = SplitMix64::new(derive_seed(s.episode_seed ^ NOISE_STREAM, s.replan));
            values.extend(rng.standard_normal(t * w));
        }
        tensor3(values, [seeds.len(), t, w], &self.device)
    }

    /// The executed rows of the window: T_a rows from T_o − 1.
    fn executed(&self) -> Range<usize> {
        let h = &self.run.profile.horizon;
        h.n_obs_steps - 1..h.n_obs_steps - 1 + h.n_action_steps
    }

    /// The window row of CGP's plan row 0 (x̂_t): T_o − 2 (CGP needs T_o ≥ 2).
    fn first_plan_row(&self) -> usize {
        self.run.profile.horizon.n_obs_steps.saturating_sub(2)
    }

    fn baseline_plans(&self, y: &[f32], [b, t, w]: [usize; 3]) -> Result<Vec<Plan>, PolicyError> {
        let mut plans = Vec::with_capacity(b);
        for i in 0..b {
            let mut a: Vec<f64> = y[i * t * w..(i + 1) * t * w]
                .iter()
                .map(|&v| f64::from(v))
                .collect();
            self.norms
                .action
                .unnormalize(&mut a)
                .map_err(|e| PolicyError::Other(e.to_string()))?;
            let rows: Vec<Vec<f64>> = a.chunks(w).map(<[f64]>::to_vec).collect();
            plans.push(Plan {
                targets: rows[self.executed()].to_vec(),
                ..Plan::default()
            });
        }
        Ok(plans)
    }

    fn cgp_plans(
        &self,
        cgp: &Cgp,
        y: Tensor<3>,
        y_host: &[f32],
        decode: Decode,
    ) -> Result<Vec<Plan>, PolicyError> {
        let other = |e: String| PolicyError::Other(e);
        let [b, t, w] = y.dims();
        let spec = &self.run.data;
        let (sd, m) = (spec.state_dim, w - spec.state_dim);
        let (latent_norm, map_norm) = match (&self.norms.latent, &self.norms.mapping) {
            (Some(l), Some(m)) => (l, m),
            _ => return Err(other("CGP without latent or mapping normaliser".into())),
        };
        let (states_n, latents_n) = split_rows(y_host, w, sd);
        let mut latents = latents_n;
        unapply(latent_norm, &mut latents)?;
        let mut states = states_n.clone();
        unapply(&self.norms.state, &mut states)?;
        let executed = self.executed();
        let first = self.first_plan_row();
        let array = matches!(cgp.vae, TactileVae::Array(_));
        let decode_rows = match decode {
            Decode::Horizon => first..t,
            Decode::Mapped | Decode::Last | Decode::Executed => executed.clone(),
        };
        // Digit360 images: which of those rows to decode (the mapping reads latents)
        let image_rows = match decode {
            Decode::Mapped => 0..0,
            Decode::Last => executed.end - 1..executed.end,
            Decode::Executed | Decode::Horizon => decode_rows.clone(),
        };
        let (out, decoded) = cgp.map_horizon(
            tensor3(states_n, [b, t, sd], &self.device),
            tensor3(latents.clone(), [b, t, m], &self.device),
            executed.clone(),
            decode_rows.clone(),
        );
        let [_, r, d] = out.dims();
        let mut out = host(out)?;
        unapply(map_norm, &mut out)?;
        let tactile = match decoded {
            Some(u) => {
                let mut u = host(u)?;
                if let Some(n) = &self.norms.tactile {
                    unapply(n, &mut u)?;
                }
                u
            }
            None => Vec::new(),
        };
        let digit = match &cgp.vae {
            TactileVae::Image(vae) if !image_rows.is_empty() => {
                let rows: Vec<f32> = (0..b)
                    .flat_map(|i| {
                        image_rows
                            .clone()
                            .flat_map(move |k| (i * t + k) * m..(i * t + k + 1) * m)
                    })
                    .map(|j| latents[j])
                    .collect();
                let n = b * image_rows.len();
                digit_bytes(host(vae.decode(tensor2(rows, [n, m], &self.device)))?)
            }
            _ => Vec::new(),
        };
        let quat = Layout::state(spec.n_hand).slice_of(names::EE_QUAT);
        let mode = cgp.mapping.output();
        let rows_out = t - first;
        let pt = tactile.len() / (b * decode_rows.len()).max(1);
        let pd = digit.len() / (b * image_rows.len()).max(1);
        let mut plans = Vec::with_capacity(b);
        for i in 0..b {
            let row = |buf: &[f32], k: usize, width: usize| {
                buf[(i * t + k) * width..(i * t + k + 1) * width].to_vec()
            };
            let mut targets = Vec::new();
            for (j, k) in executed.clone().take(r).enumerate() {
                let x = normalized_quat(row(&states, k, sd), quat.clone());
                let mapped = &out[(i * r + j) * d..(i * r + j + 1) * d];
                let a = mode
                    .target(&x, mapped, spec.n_hand)
                    .map_err(|e| other(e.to_string()))?;
                targets.push(a.iter().map(|&v| f64::from(v)).collect());
            }
            let decoded_row = |rows: &Range<usize>, k: usize, per: usize| -> Option<Range<usize>> {
                let j = k.checked_sub(rows.start)?;
                (per > 0 && rows.contains(&k))
                    .then(|| (i * rows.len() + j) * per..(i * rows.len() + j + 1) * per)
            };
            let window = first..t;
            plans.push(Plan {
                targets,
                predicted_states: window.clone().map(|k| row(&states, k, sd)).collect(),
                predicted_latents: window.clone().map(|k| row(&latents, k, m)).collect(),
                predicted_tactile: if array {
                    window
                        .clone()
                        .map(|k| {
                            decoded_row(&decode_rows, k, pt)
                                .map_or_else(Vec::new, |s| tactile[s].to_vec())
                        })
                        .collect()
                } else {
                    Vec::new()
                },
                predicted_digit360: if array {
                    Vec::new()
                } else {
                    window
                        .map(|k| {
                            decoded_row(&image_rows, k, pd)
                                .map_or_else(Vec::new, |s| digit[s].to_vec())
                        })
                        .collect()
                },
                timing: PlanTiming::default(),
            });
            debug_assert_eq!(plans[i].predicted_states.len(), rows_out);
        }
        Ok(plans)
    }

    /// CGP's VAE encoding E(u) (the posterior mean) of an observed tactile frame, in the
    /// space of [`Plan::predicted_latents`]; `None` for the baselines.
    ///
    /// # Errors
    /// [`PolicyError::Observation`] for a frame of the wrong modality or size.
    pub fn encode_tactile(&self, tactile: &Tactile) -> Result<Option<Vec<f32>>, PolicyError> {
        Ok(self
            .encode_tactile_frames(std::slice::from_ref(tactile))?
            .and_then(|mut v| v.pop()))
    }

    /// [`Self::encode_tactile`] of several frames in one pass (the same frames give the
    /// same encodings whatever else is being planned).
    ///
    /// # Errors
    /// As [`Self::encode_tactile`].
    pub fn encode_tactile_frames(
        &self,
        frames: &[Tactile],
    ) -> Result<Option<Vec<Vec<f32>>>, PolicyError> {
        let Networks::Cgp(cgp) = &self.nets else {
            return Ok(None);
        };
        if frames.is_empty() {
            return Ok(Some(Vec::new()));
        }
        let bad = |s: String| PolicyError::Observation(s);
        let n = frames.len();
        let h = match (&cgp.vae, self.run.data.tactile) {
            (TactileVae::Array(vae), Some(TactileSpec::Array { taxels })) => {
                let mut values = Vec::with_capacity(n * taxels * 3);
                for f in frames {
                    match f {
                        Tactile::Array(v) if v.len() == taxels * 3 => {
                            values.extend(self.normalized_taxels(v)?);
                        }
                        Tactile::Array(v) => {
                            return Err(bad(format!(
                                "{} taxel values, expected {taxels} × 3",
                                v.len()
                            )));
                        }
                        Tactile::Images(_) => {
                            return Err(bad("Digit360 images for a taxel VAE".into()));
                        }
                    }
                }
                vae.encode_mean(tensor3(values, [n, taxels, 3], &self.device))
            }
            (TactileVae::Image(vae), Some(TactileSpec::Digit { sensors, size })) => {
                let mut bytes = Vec::with_capacity(n * sensors * size * size * 3);
                for f in frames {
                    match f {
                        Tactile::Images(b) => bytes.extend_from_slice(b),
                        Tactile::Array(_) => {
                            return Err(bad("taxel forces for a Digit360 VAE".into()));
                        }
                    }
                }
                let x = preprocess::digit_frames(&bytes, n, sensors, size, &self.device)
                    .map_err(|e| bad(e.to_string()))?;
                vae.encode_mean(x)
            }
            _ => return Err(bad("the run's tactile modality has no VAE".into())),
        };
        let flat = host(h)?;
        let m = flat.len() / n;
        Ok(Some(flat.chunks(m.max(1)).map(<[f32]>::to_vec).collect()))
    }

    /// One history's plan, as a batch of 1.
    fn plan_one(
        &self,
        history: &ObservationHistory,
        seed: PlanSeed,
        options: PlanOptions,
    ) -> Result<Plan, PolicyError> {
        let raw = self.raw_obs(history)?;
        self.plan_raw(&raw, &[seed], options)?
            .pop()
            .ok_or_else(|| PolicyError::Other("empty plan batch".into()))
    }

    /// Hand joints n_h of the robot the policy was trained for.
    pub fn n_hand(&self) -> usize {
        self.run.data.n_hand
    }
}

fn unapply(norm: &MinMaxNormalizer, values: &mut [f32]) -> Result<(), PolicyError> {
    preprocess::unapply(norm, values).map_err(|e| PolicyError::Other(e.to_string()))
}

fn split_rows(y: &[f32], w: usize, sd: usize) -> (Vec<f32>, Vec<f32>) {
    let mut s = Vec::with_capacity(y.len() / w * sd);
    let mut l = Vec::with_capacity(y.len() / w * (w - sd));
    for row in y.chunks(w) {
        s.extend_from_slice(&row[..sd]);
        l.extend_from_slice(&row[sd..]);
    }
    (s, l)
}

/// The predicted quaternion (entries `quat` of the state) rescaled to unit length.
fn normalized_quat(mut x: Vec<f32>, quat: Range<usize>) -> Vec<f32> {
    let q = &mut x[quat];
    let n = q.iter().map(|v| v * v).sum::<f32>().sqrt();
    if n > 1e-6 {
        for v in q.iter_mut() {
            *v /= n;
        }
    } else {
        q.copy_from_slice(&[1.0, 0.0, 0.0, 0.0]);
    }
    x
}

/// Decoded Digit360 images in [−1, 1] as bytes (the observation's encoding).
fn digit_bytes(values: Vec<f32>) -> Vec<u8> {
    values
        .into_iter()
        .map(|v| ((v + 1.0) * 127.5).round().clamp(0.0, 255.0) as u8)
        .collect()
}

fn tensor3(values: Vec<f32>, shape: [usize; 3], device: &Device) -> Tensor<3> {
    Tensor::from_data(TensorData::new(values, shape), device)
}

fn tensor2(values: Vec<f32>, shape: [usize; 2], device: &Device) -> Tensor<2> {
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
        histories
            .iter()
            .zip(seeds)
            .enumerate()
            .map(|(row, (history, seed))| {
                self.plan_one(history, *seed, options)
                    .map_err(|e| in_row(e, row))
            })
            .collect()
    }
}
