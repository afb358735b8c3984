//! cgp-policy: the burn models of cgp (tactile VAEs, observation encoders, the
//! conditional 1D U-Net with DDIM, the CGP policy and the diffusion-policy baselines).
//!
//! It depends on cgp-env (for spaces and observations), never on cgp-tasks.

pub mod activation;
pub mod backend;
pub mod checkpoint;
pub mod conv;
pub mod conv2d;
pub mod diffusion;
pub mod digit_attention;
pub mod group_norm;
pub mod mapping;
pub mod methods;
pub mod mlp;
pub mod norm_act;
pub mod normalizer;
pub mod obs_encoder;
pub mod parallel;
pub mod policy;
pub mod preprocess;
pub mod profile;
pub mod residual;
pub mod resnet1d;
pub mod rng;
pub mod run_info;
pub mod seq_host;
pub mod tactile_encoder;
pub mod train;
pub mod trained;
pub mod unet;
pub mod vae;
pub mod vision;
