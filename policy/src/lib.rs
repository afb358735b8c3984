//! cgp-policy: the burn models of cgp (tactile VAEs, observation encoders, the
//! conditional 1D U-Net with DDIM, the CGP policy and the diffusion-policy baselines).
//!
//! It depends on cgp-env (for spaces and observations), never on cgp-tasks.

pub mod backend;
pub mod diffusion;
pub mod normalizer;
pub mod profile;
pub mod train;
pub mod unet;
