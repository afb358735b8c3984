//! The DDPM noise schedule and the DDIM sampler, at diffusion_policy's settings:
//! 100 training steps, the `squaredcos_cap_v2` schedule, the predicted clean sample
//! clipped to [−1, 1], and 8 deterministic DDIM steps (η = 0) with "leading" timestep
//! spacing and `ᾱ_prev = 1` after the last step (diffusers' `set_alpha_to_one`).
//!
//! What the network predicts is [`Prediction`], diffusion_policy's `prediction_type`:
//! the noise ε (the paper's and diffusion_policy's default) or the clean sample x_0
//! (`sample`). Both train on the same x_t and sample with the same DDIM update; only the
//! regression target and the conversion of the output into (x̂_0, ε̂) differ, as in
//! diffusers' `DDIMScheduler.step`:
//!
//! ```text
//! ᾱ(t)   = cos²(((t/T) + s)/(1 + s) · π/2),  s = 0.008
//! β_t    = min(1 − ᾱ(t+1)/ᾱ(t), 0.999),      ᾱ_t = Π_{i≤t} (1 − β_i)
//! x_t    = √ᾱ_t x_0 + √(1 − ᾱ_t) ε                     (training target: ε, or x_0)
//! ε-prediction, output ε̂:   x̂_0 = (x_t − √(1 − ᾱ_t) ε̂) / √ᾱ_t
//! x_0-prediction, output x̂_0: ε̂ = (x_t − √ᾱ_t x̂_0) / √(1 − ᾱ_t)
//! x̂_0    ← clip(x̂_0, −1, 1)                             (after ε̂ is derived)
//! x_prev = √ᾱ_prev x̂_0 + √(1 − ᾱ_prev) ε̂             (DDIM, η = 0)
//! ```

use burn::config::Config;
use burn::tensor::Tensor;
use serde::{Deserialize, Serialize};

/// What the denoiser regresses (diffusion_policy's `prediction_type`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Prediction {
    /// The noise ε that made x_t (DDPM's, the paper's and diffusion_policy's default).
    #[default]
    Epsilon,
    /// The clean sample x_0 (diffusion_policy's `sample`): fits small datasets in far
    /// fewer steps than ε.
    Sample,
}

impl Prediction {
    /// The name as profiles and reports spell it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Epsilon => "epsilon",
            Self::Sample => "sample",
        }
    }
}

/// Settings of the noise schedule and the sampler.
#[derive(Config, Debug)]
pub struct NoiseSchedulerConfig {
    /// Diffusion steps J used in training.
    #[config(default = 100)]
    pub train_steps: usize,
    /// DDIM steps at inference.
    #[config(default = 8)]
    pub inference_steps: usize,
    /// Clip the predicted clean sample to [−clip_range, clip_range].
    #[config(default = true)]
    pub clip_sample: bool,
    /// The clipping range (the normaliser maps data to [−1, 1]).
    #[config(default = 1.0)]
    pub clip_range: f64,
    /// What the denoiser predicts.
    #[config(default = "Prediction::Epsilon")]
    pub prediction: Prediction,
}

/// An invalid schedule setting or timestep, named.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SchedulerError {
    /// A setting out of range.
    #[error("noise scheduler: {field} = {value} is invalid: {rule}")]
    BadConfig {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
        /// The rule.
        rule: &'static str,
    },
    /// A timestep outside `0..train_steps`.
    #[error("diffusion timestep {t} out of range 0..{train_steps}")]
    BadTimestep {
        /// The timestep.
        t: usize,
        /// J.
        train_steps: usize,
    },
}

/// The schedule: β_t and ᾱ_t for t in 0..J, and the DDIM timesteps.
#[derive(Debug, Clone)]
pub struct NoiseScheduler {
    config: NoiseSchedulerConfig,
    betas: Vec<f64>,
    alphas_cumprod: Vec<f64>,
    timesteps: Vec<usize>,
}

impl NoiseScheduler {
    /// Builds the schedule.
    ///
    /// # Errors
    /// [`SchedulerError::BadConfig`] naming the field.
    pub fn new(config: NoiseSchedulerConfig) -> Result<Self, SchedulerError> {
        let bad = |field, value: usize, rule| {
            Err(SchedulerError::BadConfig {
                field,
                value: value as f64,
                rule,
            })
        };
        if config.train_steps == 0 {
            return bad("train_steps", config.train_steps, "must be at least 1");
        }
        if config.inference_steps == 0 || config.inference_steps > config.train_steps {
            return bad(
                "inference_steps",
                config.inference_steps,
                "must be in 1..=train_steps",
            );
        }
        if !(config.clip_range.is_finite() && config.clip_range > 0.0) {
            return Err(SchedulerError::BadConfig {
                field: "clip_range",
                value: config.clip_range,
                rule: "must be positive",
            });
        }
        let betas = squaredcos_cap_v2(config.train_steps);
        let alphas_cumprod = betas
            .iter()
            .scan(1.0, |acc, b| {
                *acc *= 1.0 - b;
                Some(*acc)
            })
            .collect();
        let ratio = config.train_steps / config.inference_steps;
        let timesteps = (0..config.inference_steps)
            .rev()
            .map(|i| i * ratio)
            .collect();
        Ok(Self {
            config,
            betas,
            alphas_cumprod,
            timesteps,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &NoiseSchedulerConfig {
        &self.config
    }

    /// β_t.
    pub fn betas(&self) -> &[f64] {
        &self.betas
    }

    /// ᾱ_t.
    pub fn alphas_cumprod(&self) -> &[f64] {
        &self.alphas_cumprod
    }

    /// DDIM timesteps, from the noisiest down to 0 (`[84, 72, …, 0]` for 100 / 8).
    pub fn timesteps(&self) -> &[usize] {
        &self.timesteps
    }

    /// x_t = √ᾱ_t x_0 + √(1 − ᾱ_t) ε, with one timestep per batch element.
    ///
    /// # Shapes
    /// - `x0`, `noise`: `[batch, horizon, dim]`; `t`: `batch` timesteps.
    ///
    /// # Errors
    /// [`SchedulerError::BadTimestep`] for a timestep outside `0..J`.
    pub fn add_noise(
        &self,
        x0: Tensor<3>,
        noise: Tensor<3>,
        t: &[usize],
    ) -> Result<Tensor<3>, SchedulerError> {
        let ab = t
            .iter()
            .map(|&ti| self.alpha_cumprod(ti))
            .collect::<Result<Vec<_>, _>>()?;
        let device = x0.device();
        let per_sample = |f: &dyn Fn(f64) -> f64| {
            let v: Vec<f32> = ab.iter().map(|&a| f(a) as f32).collect();
            Tensor::<1>::from_floats(v.as_slice(), &device).reshape([ab.len(), 1, 1])
        };
        let (a, s) = (
            per_sample(&|a: f64| a.sqrt()),
            per_sample(&|a: f64| (1.0 - a).sqrt()),
        );
        Ok(x0 * a + noise * s)
    }

    /// What the denoiser predicts.
    pub fn prediction(&self) -> Prediction {
        self.config.prediction
    }

    /// The regression target of a training sample noised with `noise`: ε itself, or the
    /// clean `x0`.
    ///
    /// # Shapes
    /// - `x0`, `noise`: `[batch, horizon, dim]` → the same.
    pub fn target(&self, x0: Tensor<3>, noise: Tensor<3>) -> Tensor<3> {
        match self.config.prediction {
            Prediction::Epsilon => noise,
            Prediction::Sample => x0,
        }
    }

    /// The clean sample x̂_0 that the network's output `output` at timestep `t` implies
    /// for the noisy `sample` (unclipped).
    ///
    /// # Shapes
    /// - `output`, `sample`: `[batch, horizon, dim]` → the same.
    ///
    /// # Errors
    /// [`SchedulerError::BadTimestep`] for a timestep outside `0..J`.
    pub fn predicted_x0(
        &self,
        output: Tensor<3>,
        t: usize,
        sample: Tensor<3>,
    ) -> Result<Tensor<3>, SchedulerError> {
        Ok(self.x0_and_eps(output, t, sample)?.0)
    }

    /// (x̂_0, ε̂) from the network's output at timestep `t` (see the module doc).
    fn x0_and_eps(
        &self,
        output: Tensor<3>,
        t: usize,
        sample: Tensor<3>,
    ) -> Result<(Tensor<3>, Tensor<3>), SchedulerError> {
        let ab_t = self.alpha_cumprod(t)?;
        Ok(match self.config.prediction {
            Prediction::Epsilon => {
                let x0 = (sample - output.clone().mul_scalar((1.0 - ab_t).sqrt()))
                    .mul_scalar(1.0 / ab_t.sqrt());
                (x0, output)
            }
            Prediction::Sample => {
                let eps = (sample - output.clone().mul_scalar(ab_t.sqrt()))
                    .mul_scalar(1.0 / (1.0 - ab_t).sqrt());
                (output, eps)
            }
        })
    }

    /// One DDIM step (η = 0) from timestep `t` (one of [`Self::timesteps`]) given the
    /// network's output (ε̂ or x̂_0, by [`Self::prediction`]); returns x at the next
    /// timestep (x_0 after `t = 0`).
    ///
    /// # Shapes
    /// - `sample`, `output`: `[batch, horizon, dim]`.
    ///
    /// # Errors
    /// [`SchedulerError::BadTimestep`] for a timestep outside `0..J`.
    pub fn ddim_step(
        &self,
        output: Tensor<3>,
        t: usize,
        sample: Tensor<3>,
    ) -> Result<Tensor<3>, SchedulerError> {
        let ratio = self.config.train_steps / self.config.inference_steps;
        let ab_prev = t
            .checked_sub(ratio)
            .map_or(Ok(1.0), |p| self.alpha_cumprod(p))?;
        let (mut x0, eps) = self.x0_and_eps(output, t, sample)?;
        if self.config.clip_sample {
            x0 = x0.clamp(-self.config.clip_range, self.config.clip_range);
        }
        Ok(x0.mul_scalar(ab_prev.sqrt()) + eps.mul_scalar((1.0 - ab_prev).sqrt()))
    }

    fn alpha_cumprod(&self, t: usize) -> Result<f64, SchedulerError> {
        self.alphas_cumprod
            .get(t)
            .copied()
            .ok_or(SchedulerError::BadTimestep {
                t,
                train_steps: self.config.train_steps,
            })
    }
}

/// β_t of the cosine schedule (Nichol & Dhariwal 2021), capped at 0.999.
fn squaredcos_cap_v2(steps: usize) -> Vec<f64> {
    let alpha_bar = |t: f64| {
        ((t + 0.008) / 1.008 * std::f64::consts::FRAC_PI_2)
            .cos()
            .powi(2)
    };
    (0..steps)
        .map(|i| {
            let (t1, t2) = (i as f64 / steps as f64, (i + 1) as f64 / steps as f64);
            (1.0 - alpha_bar(t2) / alpha_bar(t1)).min(0.999)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::default_device;
    use burn::tensor::{Distribution, TensorData};

    fn scheduler() -> NoiseScheduler {
        NoiseScheduler::new(NoiseSchedulerConfig::new()).expect("defaults are valid")
    }

    fn to_vec(t: Tensor<3>) -> Vec<f32> {
        t.into_data().try_to_vec::<f32>().expect("f32")
    }

    #[test]
    fn the_cosine_schedule_matches_its_closed_form() {
        let s = scheduler();
        assert_eq!(s.betas().len(), 100);
        // ᾱ_t telescopes to ᾱ(t + 1) / ᾱ(0) while no β is capped.
        let alpha_bar = |t: f64| {
            ((t + 0.008) / 1.008 * std::f64::consts::FRAC_PI_2)
                .cos()
                .powi(2)
        };
        for t in [0, 10, 50, 98] {
            let expected = alpha_bar((t + 1) as f64 / 100.0) / alpha_bar(0.0);
            assert!((s.alphas_cumprod()[t] - expected).abs() < 1e-9, "t = {t}");
        }
        assert!(
            s.alphas_cumprod().windows(2).all(|w| w[1] < w[0]),
            "ᾱ decreases"
        );
        assert!(s.betas().iter().all(|b| *b > 0.0 && *b <= 0.999));
        assert_eq!(s.timesteps(), &[84, 72, 60, 48, 36, 24, 12, 0]);
    }

    #[test]
    fn ddim_with_the_true_noise_recovers_the_clean_sample() {
        let s = scheduler();
        let device = default_device();
        let x0 = Tensor::<3>::random([2, 16, 5], Distribution::Uniform(-0.9, 0.9), &device);
        let eps = Tensor::<3>::random([2, 16, 5], Distribution::Normal(0.0, 1.0), &device);
        let t0 = s.timesteps()[0];
        let mut x = s
            .add_noise(x0.clone(), eps.clone(), &[t0, t0])
            .expect("in range");
        // An oracle denoiser: every step's ε̂ is the ε that produced x from x0.
        for &t in s.timesteps() {
            x = s.ddim_step(eps.clone(), t, x).expect("in range");
        }
        let err = to_vec(x - x0).into_iter().map(f32::abs).fold(0.0, f32::max);
        assert!(err < 1e-4, "worst error {err}");
    }

    #[test]
    fn ddim_with_the_true_clean_sample_recovers_it_under_sample_prediction() {
        let s =
            NoiseScheduler::new(NoiseSchedulerConfig::new().with_prediction(Prediction::Sample))
                .expect("valid");
        let device = default_device();
        let x0 = Tensor::<3>::random([2, 16, 5], Distribution::Uniform(-0.9, 0.9), &device);
        let eps = Tensor::<3>::random([2, 16, 5], Distribution::Normal(0.0, 1.0), &device);
        let t0 = s.timesteps()[0];
        let mut x = s
            .add_noise(x0.clone(), eps.clone(), &[t0, t0])
            .expect("in range");
        // The oracle x_0-predictor; its implied ε̂ is then the true ε at every step.
        for &t in s.timesteps() {
            let implied = s.x0_and_eps(x0.clone(), t, x.clone()).expect("in range").1;
            let eps_err = to_vec(implied - eps.clone())
                .into_iter()
                .map(f32::abs)
                .fold(0.0, f32::max);
            assert!(eps_err < 1e-3, "t = {t}: implied noise off by {eps_err}");
            x = s.ddim_step(x0.clone(), t, x).expect("in range");
        }
        let err = to_vec(x - x0.clone())
            .into_iter()
            .map(f32::abs)
            .fold(0.0, f32::max);
        assert!(err < 1e-5, "worst error {err}");
        // The target is the clean sample; under ε-prediction it is the noise.
        assert_eq!(
            to_vec(s.target(x0.clone(), eps.clone())),
            to_vec(x0.clone())
        );
        assert_eq!(to_vec(scheduler().target(x0, eps.clone())), to_vec(eps));
    }

    #[test]
    fn both_predictions_agree_on_the_same_clean_sample_estimate() {
        // An ε̂ and the x̂_0 it implies take DDIM to the same next sample.
        let eps_s = scheduler();
        let x0_s =
            NoiseScheduler::new(NoiseSchedulerConfig::new().with_prediction(Prediction::Sample))
                .expect("valid");
        let device = default_device();
        let x = Tensor::<3>::random([1, 8, 3], Distribution::Normal(0.0, 1.0), &device);
        let eps_hat = Tensor::<3>::random([1, 8, 3], Distribution::Normal(0.0, 1.0), &device);
        let t = 48;
        let x0_hat = eps_s
            .predicted_x0(eps_hat.clone(), t, x.clone())
            .expect("in range");
        let a = to_vec(eps_s.ddim_step(eps_hat, t, x.clone()).expect("in range"));
        let b = to_vec(x0_s.ddim_step(x0_hat, t, x).expect("in range"));
        let worst = a
            .iter()
            .zip(&b)
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f32::max);
        assert!(worst < 1e-4, "{worst}");
    }

    #[test]
    fn add_noise_interpolates_between_data_and_noise() {
        let s = scheduler();
        let device = default_device();
        let x0 = Tensor::<3>::ones([1, 2, 2], &device);
        let eps = Tensor::<3>::zeros([1, 2, 2], &device);
        let x = to_vec(s.add_noise(x0, eps, &[99]).expect("in range"));
        let expected = s.alphas_cumprod()[99].sqrt() as f32;
        assert!(x.iter().all(|v| (v - expected).abs() < 1e-6));
        let data = TensorData::from([[[0.0f32; 2]; 2]]);
        let zeros = Tensor::<3>::from_data(data, &device);
        assert_eq!(
            s.add_noise(zeros.clone(), zeros, &[100])
                .expect_err("t = J is out of range"),
            SchedulerError::BadTimestep {
                t: 100,
                train_steps: 100
            }
        );
    }

    #[test]
    fn bad_settings_name_the_field() {
        let err = NoiseScheduler::new(NoiseSchedulerConfig::new().with_inference_steps(0))
            .expect_err("zero steps");
        assert!(err.to_string().contains("inference_steps"), "{err}");
    }
}
