//! The conditional trajectory generator shared by CGP and both diffusion-policy baselines:
//! the observation encoder (per-camera ResNet-18 + spatial softmax, an optional tactile
//! branch, the state, over T_o steps) produces the global condition of diffusion_policy's
//! ConditionalUnet1D, which denoises a `[T, width]` trajectory with DDPM training and
//! 8-step DDIM sampling. What the trajectory *is* differs by method: CGP diffuses
//! Y = [x, h] (window row r: the state and latent at t − T_o + 2 + r), the baselines the
//! targets a (row r: a_{t−T_o+1+r}); see [`super`] and [`crate::policy`]. Same encoders,
//! same backbone.
//!
//! The tactile branch (visuotactile methods) has its own weights (paper Sec. III.E: encoder
//! weights are not shared across components): for arrays a [`TactileEncoder`] (ResNet1D
//! template) per step; for Digit360 a shared per-sensor CNN with cross-sensor
//! self-attention.

use burn::config::Config;
use burn::module::Module;
use burn::tensor::{Device, Distribution, Tensor};

use crate::diffusion::{NoiseScheduler, SchedulerError};
use crate::digit_attention::{
    Digit360Encoder, SensorAttentionConfig, SmallSensorCnn, SmallSensorCnnConfig,
    small_digit360_encoder,
};
use crate::obs_encoder::{ObsEncoder, ObsEncoderConfig, ObsEncoderError, ObsInput};
use crate::rng::SplitMix64;
use crate::tactile_encoder::{TactileEncoder, TactileEncoderConfig};
use crate::unet::{ConditionalUnet1d, ConditionalUnet1dConfig};

/// What can go wrong running the denoiser.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DenoiserError {
    /// The observation batch does not fit.
    #[error(transparent)]
    Obs(#[from] ObsEncoderError),
    /// The Digit360 branch rejected its input.
    #[error(transparent)]
    Digit(#[from] crate::digit_attention::DigitAttentionError),
    /// A diffusion step is out of range.
    #[error(transparent)]
    Scheduler(#[from] SchedulerError),
    /// Tactile input missing, unexpected or of the wrong kind.
    #[error("tactile input: {0}")]
    Tactile(&'static str),
    /// A trajectory of the wrong shape.
    #[error("trajectory has shape {got:?}, expected [batch, {horizon}, {width}]")]
    Trajectory {
        /// Its shape.
        got: Vec<usize>,
        /// The horizon T.
        horizon: usize,
        /// The trajectory width.
        width: usize,
    },
    /// Loss weights that are not one per channel.
    #[error("{got} loss weights for a trajectory {width} channels wide")]
    Weights {
        /// How many were given.
        got: usize,
        /// The trajectory width.
        width: usize,
    },
}

/// Sizes of a [`Denoiser`].
#[derive(Config, Debug)]
pub struct DenoiserConfig {
    /// The observation encoder (its `tactile_dim` must match the tactile branch's width).
    pub obs: ObsEncoderConfig,
    /// The U-Net; `input_dim` is the trajectory width, `global_cond_dim` must be
    /// `obs.output_dim()` (use [`DenoiserConfig::consistent`]).
    pub unet: ConditionalUnet1dConfig,
    /// Tactile-array branch (visuotactile with a taxel array).
    #[config(default = "None")]
    pub array_tactile: Option<TactileEncoderConfig>,
    /// Digit360 branch: the per-sensor CNN (visuotactile with Digit360s).
    #[config(default = "None")]
    pub digit_cnn: Option<SmallSensorCnnConfig>,
    /// Digit360 branch: the cross-sensor attention.
    #[config(default = "None")]
    pub digit_attention: Option<SensorAttentionConfig>,
    /// Prediction horizon T.
    #[config(default = 16)]
    pub horizon: usize,
}

impl DenoiserConfig {
    /// Makes the dependent widths agree: the observation encoder's tactile width from the
    /// tactile branch, the U-Net's condition width from the observation encoder.
    #[must_use]
    pub fn consistent(mut self) -> Self {
        let tactile = match (&self.array_tactile, &self.digit_attention) {
            (Some(a), _) => Some(a.out_dim),
            (None, Some(d)) => Some(d.output_dim),
            (None, None) => None,
        };
        self.obs.tactile_dim = tactile;
        self.unet.global_cond_dim = self.obs.output_dim();
        self
    }

    /// Initialises the denoiser.
    ///
    /// # Errors
    /// [`DenoiserError`] if the Digit360 branch's widths disagree.
    pub fn init(&self, device: &Device) -> Result<Denoiser, DenoiserError> {
        let digit = match (&self.digit_cnn, &self.digit_attention) {
            (Some(cnn), Some(attn)) => Some(small_digit360_encoder(cnn, attn, device)?),
            (None, None) => None,
            _ => {
                return Err(DenoiserError::Tactile(
                    "the Digit360 branch needs both digit_cnn and digit_attention",
                ));
            }
        };
        Ok(Denoiser {
            obs: self.obs.init(device),
            array_tactile: self.array_tactile.as_ref().map(|c| c.init(device)),
            digit_tactile: digit,
            unet: self.unet.init(device),
            horizon: self.horizon,
            width: self.unet.input_dim,
        })
    }
}

/// Raw tactile observations of a batch (before the tactile branch).
#[derive(Debug, Clone)]
pub enum TactileBatch {
    /// `[batch, T_o, 748, 3]` taxel forces (normalised).
    Array(Tensor<4>),
    /// `[batch, T_o, 4, 3, 72, 72]` Digit360 images in [-1, 1].
    Digit(Tensor<6>),
}

/// One batch of observation histories.
#[derive(Debug, Clone)]
pub struct ObsBatch {
    /// Per camera, `[batch, T_o, 3, h, w]` normalised (cropped) images.
    pub images: Vec<Tensor<5>>,
    /// Raw tactile, for the visuotactile methods.
    pub tactile: Option<TactileBatch>,
    /// `[batch, T_o, object_dim]` normalised object features (the object-state track).
    pub object_state: Option<Tensor<3>>,
    /// `[batch, T_o, state_dim]` normalised states.
    pub state: Tensor<3>,
}

/// See [`DenoiserConfig`].
#[derive(Module, Debug)]
pub struct Denoiser {
    obs: ObsEncoder,
    array_tactile: Option<TactileEncoder>,
    digit_tactile: Option<Digit360Encoder<SmallSensorCnn>>,
    unet: ConditionalUnet1d,
    horizon: usize,
    width: usize,
}

impl Denoiser {
    /// The trajectory width.
    pub fn width(&self) -> usize {
        self.width
    }

    /// The horizon T.
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    fn tactile_features(
        &self,
        tactile: Option<TactileBatch>,
    ) -> Result<Option<Tensor<3>>, DenoiserError> {
        match (tactile, &self.array_tactile, &self.digit_tactile) {
            (None, None, None) => Ok(None),
            (Some(TactileBatch::Array(u)), Some(enc), _) => {
                let [b, t, n, c] = u.dims();
                let f = enc.forward(u.reshape([b * t, n, c]));
                let d = f.dims()[1];
                Ok(Some(f.reshape([b, t, d])))
            }
            (Some(TactileBatch::Digit(u)), _, Some(enc)) => {
                let [b, t, s, c, h, w] = u.dims();
                let f = enc.forward(u.reshape([b * t, s, c, h, w]))?;
                let d = f.dims()[1];
                Ok(Some(f.reshape([b, t, d])))
            }
            (None, _, _) => Err(DenoiserError::Tactile(
                "this visuotactile model needs tactile observations",
            )),
            (Some(_), None, None) => Err(DenoiserError::Tactile(
                "this visuomotor model takes no tactile observations",
            )),
            (Some(_), _, _) => Err(DenoiserError::Tactile(
                "tactile observations of the other kind (array vs Digit360)",
            )),
        }
    }

    /// The global condition from O_t.
    ///
    /// # Shapes
    /// see [`ObsBatch`] → `[batch, global_cond_dim]`.
    ///
    /// # Errors
    /// [`DenoiserError`] naming the input that does not fit.
    pub fn condition(&self, obs: ObsBatch) -> Result<Tensor<2>, DenoiserError> {
        let tactile = self.tactile_features(obs.tactile)?;
        Ok(self.obs.forward(ObsInput {
            images: obs.images,
            tactile,
            object_state: obs.object_state,
            state: obs.state,
        })?)
    }

    /// The DDPM loss on clean trajectories `y0` at diffusion steps `t`, with ε drawn from
    /// the host generator `noise`: the MSE of the U-Net's output against the scheduler's
    /// target (ε, or `y0` under [`crate::diffusion::Prediction::Sample`]).
    ///
    /// # Shapes
    /// - `y0`: `[batch, T, width]`, `t`: `batch` steps → scalar loss `[1]`.
    ///
    /// # Errors
    /// [`DenoiserError`] for a bad shape or step.
    pub fn loss(
        &self,
        obs: ObsBatch,
        y0: Tensor<3>,
        t: &[usize],
        scheduler: &NoiseScheduler,
        noise: &mut SplitMix64,
    ) -> Result<Tensor<1>, DenoiserError> {
        self.weighted_loss(obs, y0, t, scheduler, noise, None)
    }

    /// [`Self::loss`] with each channel's squared error weighted: `weights` holds one
    /// weight per channel of Y, with a mean of 1 (so all ones is [`Self::loss`]).
    ///
    /// # Shapes
    /// - `y0`: `[batch, T, width]`, `t`: `batch` steps, `weights`: `width` → `[1]`.
    ///
    /// # Errors
    /// [`DenoiserError`] for a bad shape or step, or weights of the wrong length.
    pub fn weighted_loss(
        &self,
        obs: ObsBatch,
        y0: Tensor<3>,
        t: &[usize],
        scheduler: &NoiseScheduler,
        noise: &mut SplitMix64,
        weights: Option<&[f32]>,
    ) -> Result<Tensor<1>, DenoiserError> {
        let dims = y0.dims();
        if let Some(w) = weights.filter(|w| w.len() != self.width) {
            return Err(DenoiserError::Weights {
                got: w.len(),
                width: self.width,
            });
        }
        if dims[1] != self.horizon || dims[2] != self.width || t.len() != dims[0] {
            return Err(DenoiserError::Trajectory {
                got: dims.to_vec(),
                horizon: self.horizon,
                width: self.width,
            });
        }
        let device = y0.device();
        let cond = self.condition(obs)?;
        let eps = noise.normal_tensor(dims, &device);
        let noisy = scheduler.add_noise(y0.clone(), eps.clone(), t)?;
        let target = scheduler.target(y0, eps);
        let steps: Vec<f32> = t.iter().map(|&v| v as f32).collect();
        let pred = self.unet.forward(
            noisy,
            Tensor::<1>::from_floats(steps.as_slice(), &device),
            cond,
        );
        let squared = (pred - target).powf_scalar(2.0);
        Ok(match weights {
            None => squared.mean(),
            Some(w) => {
                let w = Tensor::<1>::from_floats(w, &device).reshape([1, 1, self.width]);
                (squared * w).mean()
            }
        })
    }

    /// Samples trajectories with the scheduler's DDIM steps from the device's seeded noise.
    ///
    /// # Shapes
    /// → `[batch, T, width]`.
    ///
    /// # Errors
    /// [`DenoiserError`] for an observation that does not fit.
    pub fn sample(
        &self,
        obs: ObsBatch,
        scheduler: &NoiseScheduler,
    ) -> Result<Tensor<3>, DenoiserError> {
        self.sample_from(self.condition(obs)?, scheduler)
    }

    /// [`Self::sample`] from a global condition already computed by [`Self::condition`],
    /// starting from the device's seeded noise.
    ///
    /// # Shapes
    /// - `cond`: `[batch, global_cond_dim]` → `[batch, T, width]`.
    ///
    /// # Errors
    /// [`DenoiserError::Scheduler`] for a bad timestep.
    pub fn sample_from(
        &self,
        cond: Tensor<2>,
        scheduler: &NoiseScheduler,
    ) -> Result<Tensor<3>, DenoiserError> {
        let noise = Tensor::<3>::random(
            [cond.dims()[0], self.horizon, self.width],
            Distribution::Normal(0.0, 1.0),
            &cond.device(),
        );
        self.sample_from_noise(cond, noise, scheduler)
    }

    /// The DDIM loop from the starting noise `noise` (DDIM with η = 0 draws nothing else,
    /// so the noise alone decides the sample).
    ///
    /// # Shapes
    /// - `cond`: `[batch, global_cond_dim]`, `noise`: `[batch, T, width]` → `[batch, T,
    ///   width]`.
    ///
    /// # Errors
    /// [`DenoiserError::Trajectory`] for noise of the wrong shape,
    /// [`DenoiserError::Scheduler`] for a bad timestep.
    pub fn sample_from_noise(
        &self,
        cond: Tensor<2>,
        noise: Tensor<3>,
        scheduler: &NoiseScheduler,
    ) -> Result<Tensor<3>, DenoiserError> {
        let device = cond.device();
        let batch = cond.dims()[0];
        let dims = noise.dims();
        if dims != [batch, self.horizon, self.width] {
            return Err(DenoiserError::Trajectory {
                got: dims.to_vec(),
                horizon: self.horizon,
                width: self.width,
            });
        }
        let mut y = noise;
        for &t in scheduler.timesteps() {
            let steps = Tensor::<1>::from_floats(vec![t as f32; batch].as_slice(), &device);
            let output = self.unet.forward(y.clone(), steps, cond.clone());
            y = scheduler.ddim_step(output, t, y)?;
        }
        Ok(y)
    }
}
