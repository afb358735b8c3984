//! Diffusion: the noise schedule, DDPM training targets and the DDIM sampler
//! ([`scheduler`]). The conditional 1D U-Net denoiser arrives with the policy stack.

pub mod scheduler;

pub use scheduler::{NoiseScheduler, NoiseSchedulerConfig, Prediction, SchedulerError};
