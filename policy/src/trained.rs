//! A trained policy loaded from a run folder: [`TrainedPolicy`] implements [`Policy`] for
//! CGP and both baselines, from the newest checkpoint (or a given one), with the EMA
//! weights of the denoiser and the normalisers saved next to them.
//!
//! Per replanning: the T_o observations are normalised exactly as at training (state and
//! tactile by the saved normalisers, images pooled and centre-cropped), 8 DDIM steps
//! sample a trajectory, and
//! - the baselines unnormalise it into targets a_{t..t+T};
//! - CGP splits it into x̂ and ĥ, decodes ĥ with the VAE (taxel arrays), maps each
//!   (x̂, û) to a target with M_φ, and reports x̂, ĥ and the decoded tactile (in N).
//!
//! The targets executed are the T_a rows from the current step (row T_o − 1 of the window,
//! as diffusion_policy). The sampling noise of call `k` after [`Policy::reset`] comes from
//! `device.seed(derive_seed(seed, k))`, so a rollout is reproducible from its seed.

use std::borrow::Cow;
use std::path::{Path, PathBuf};
use std::time::Instant;

use burn::tensor::{Device, Tensor, TensorData};
use cgp_env::observation::{CAMERAS, ObservationHistory, Tactile};

use crate::diffusion::NoiseScheduler;
use crate::methods::Method;
use crate::methods::build::{MethodModel, RunConfig};
use crate::methods::cgp::Cgp;
use crate::methods::denoiser::Denoiser;
use crate::normalizer::MinMaxNormalizer;
use crate::policy::{Plan, PlanTiming, Policy, PolicyError, check_finite};
use crate::train::checkpoint::{Checkpoint, CheckpointError};
use crate::train::derived::target_of;
use crate::train::manager::CheckpointManager;
use crate::train::prepare::{self, ImagePipeline, Normalizers, RawObs, RawTactile};
use crate::train::rng::derive_seed;
use crate::train::run::{image_pipeline, meta_of, scheduler};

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

fn read_config(run_dir: &Path) -> Result<RunConfig, LoadError> {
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
        let run = read_config(run_dir)?;
        let mut meta = meta_of(&run).map_err(|e| LoadError::Model(e.to_string()))?;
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
        Ok(Self {
            scheduler: scheduler(&run.profile).map_err(|e| LoadError::Model(e.to_string()))?,
            pipeline: image_pipeline(&run),
            seed: run.profile.train.seed,
            run,
            norms,
            nets,
            device: device.clone(),
            checkpoint: checkpoint.to_owned(),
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
            state: unit("state", spec.state_dim)?,
            action: unit("target", spec.action_dim)?,
            tactile: match spec.tactile {
                Some(crate::methods::build::TactileSpec::Array { .. }) => Some(unit("tactile", 3)?),
                _ => None,
            },
            latent,
            mapping,
        };
        Ok(Self {
            scheduler: scheduler(&run.profile).map_err(|e| model(e.to_string()))?,
            pipeline: image_pipeline(&run),
            seed: run.profile.train.seed,
            run,
            norms,
            nets,
            device: device.clone(),
            checkpoint: PathBuf::new(),
            calls: 0,
        })
    }

    /// The run's config.
    pub fn config(&self) -> &RunConfig {
        &self.run
    }

    /// The checkpoint loaded.
    pub fn checkpoint(&self) -> &Path {
        &self.checkpoint
    }

    /// Seeds the sampling noise (e.g. from the rollout's (seed, episode)); also resets.
    pub fn reseed(&mut self, seed: u64) {
        self.seed = seed;
        self.calls = 0;
    }

    /// The raw (batch-1) observation windows of a history.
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
                let name = key.strip_suffix("_image").unwrap_or(key);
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
                (Tactile::Array(v), Some(_)) => {
                    let mut v = v.clone();
                    if let Some(n) = &self.norms.tactile {
                        prepare::apply(n, &mut v).map_err(|e| bad(e.to_string()))?;
                    }
                    tactile_f.extend(v);
                }
                (Tactile::Images(b), Some(_)) => tactile_b.extend_from_slice(b),
            }
        }
        let tactile = match spec.tactile {
            None => None,
            Some(_) if !tactile_b.is_empty() => Some(RawTactile::Digit(Cow::Owned(tactile_b))),
            Some(_) => Some(RawTactile::Array(Cow::Owned(tactile_f))),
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

    /// Plans for every window of a batch (batch 1 from [`Policy::act`]; larger batches for
    /// benchmarks and vectorised rollouts).
    ///
    /// # Errors
    /// [`PolicyError`] for observations that do not fit or a non-finite target.
    pub fn plan_batch(&mut self, raw: &RawObs<'_>) -> Result<Vec<Plan>, PolicyError> {
        let other = |e: String| PolicyError::Other(e);
        let start = Instant::now();
        self.device.seed(derive_seed(self.seed, self.calls));
        self.calls += 1;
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
            .sample_from(cond, &self.scheduler)
            .map_err(|e| other(e.to_string()))?;
        let [b, t, w] = y.dims();
        let y_host = host(y.clone())?; // reading back waits for the device
        let denoise_secs = start.elapsed().as_secs_f64() - encode_secs;
        let mut plans = match &self.nets {
            Networks::Diffusion(_) => self.baseline_plans(&y_host, [b, t, w])?,
            Networks::Cgp(c) => self.cgp_plans(c, y, &y_host)?,
        };
        let total = start.elapsed().as_secs_f64();
        for plan in &mut plans {
            check_finite(&plan.targets)?;
            plan.timing = PlanTiming {
                encode_secs,
                denoise_secs,
                mapping_secs: total - encode_secs - denoise_secs,
                total_secs: total,
            };
        }
        Ok(plans)
    }

    fn executed(&self) -> std::ops::Range<usize> {
        let h = &self.run.profile.horizon;
        h.n_obs_steps - 1..h.n_obs_steps - 1 + h.n_action_steps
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

    fn cgp_plans(&self, cgp: &Cgp, y: Tensor<3>, y_host: &[f32]) -> Result<Vec<Plan>, PolicyError> {
        let other = |e: String| PolicyError::Other(e);
        let [b, t, w] = y.dims();
        let spec = &self.run.data;
        let (sd, m) = (spec.state_dim, w - spec.state_dim);
        let latent_norm = self
            .norms
            .latent
            .as_ref()
            .ok_or_else(|| other("no latent normaliser".into()))?;
        let map_norm = self
            .norms
            .mapping
            .as_ref()
            .ok_or_else(|| other("no mapping normaliser".into()))?;
        let (states_n, latents_n) = split_rows(y_host, w, sd);
        let mut latents = latents_n;
        prepare::unapply(latent_norm, &mut latents).map_err(|e| other(e.to_string()))?;
        let mut states = states_n.clone();
        prepare::unapply(&self.norms.state, &mut states).map_err(|e| other(e.to_string()))?;
        let executed = self.executed();
        let (out, decoded) = cgp.map_horizon(
            tensor3(states_n, [b, t, sd], &self.device),
            tensor3(latents.clone(), [b, t, m], &self.device),
            executed.clone(),
        );
        let [_, r, d] = out.dims();
        let mut out = host(out)?;
        unapply_min_max(map_norm, &mut out)?;
        let mut tactile = match decoded {
            Some(u) => host(u)?,
            None => Vec::new(),
        };
        if let Some(n) = &self.norms.tactile {
            prepare::unapply(n, &mut tactile).map_err(|e| other(e.to_string()))?;
        }
        let mode = cgp.mapping.output();
        let per_tactile = tactile.len() / (b * t).max(1);
        let mut plans = Vec::with_capacity(b);
        for i in 0..b {
            let row = |buf: &[f32], k: usize, width: usize| {
                buf[(i * t + k) * width..(i * t + k + 1) * width].to_vec()
            };
            let mut targets = Vec::new();
            for (j, k) in executed.clone().take(r).enumerate() {
                let x = normalized_quat(row(&states, k, sd));
                let mapped = &out[(i * r + j) * d..(i * r + j + 1) * d];
                let a =
                    target_of(&x, mapped, spec.n_hand, mode).map_err(|e| other(e.to_string()))?;
                targets.push(a.iter().map(|&v| f64::from(v)).collect());
            }
            plans.push(Plan {
                targets,
                predicted_states: (0..t).map(|k| row(&states, k, sd)).collect(),
                predicted_latents: (0..t).map(|k| row(&latents, k, m)).collect(),
                predicted_tactile: if per_tactile == 0 {
                    Vec::new()
                } else {
                    (0..t).map(|k| row(&tactile, k, per_tactile)).collect()
                },
                timing: PlanTiming::default(),
            });
        }
        Ok(plans)
    }
}

fn unapply_min_max(norm: &MinMaxNormalizer, values: &mut [f32]) -> Result<(), PolicyError> {
    prepare::unapply(norm, values).map_err(|e| PolicyError::Other(e.to_string()))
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

/// The predicted quaternion (entries 3..7) rescaled to unit length.
fn normalized_quat(mut x: Vec<f32>) -> Vec<f32> {
    let n = x[3..7].iter().map(|v| v * v).sum::<f32>().sqrt();
    if n > 1e-6 {
        for v in &mut x[3..7] {
            *v /= n;
        }
    } else {
        x[3..7].copy_from_slice(&[1.0, 0.0, 0.0, 0.0]);
    }
    x
}

fn tensor3(values: Vec<f32>, shape: [usize; 3], device: &Device) -> Tensor<3> {
    Tensor::from_data(TensorData::new(values, shape), device)
}

fn host<const D: usize>(t: Tensor<D>) -> Result<Vec<f32>, PolicyError> {
    t.into_data()
        .try_to_vec::<f32>()
        .map_err(|e| PolicyError::Other(format!("cannot read the network output back: {e:?}")))
}

impl Policy for TrainedPolicy {
    fn name(&self) -> &str {
        self.run.method.name()
    }

    fn reset(&mut self) {
        self.calls = 0;
    }

    fn act(&mut self, history: &ObservationHistory) -> Result<Plan, PolicyError> {
        let raw = self.raw_obs(history)?;
        let mut plans = self.plan_batch(&raw)?;
        plans
            .pop()
            .ok_or_else(|| PolicyError::Other("empty plan batch".into()))
    }
}
