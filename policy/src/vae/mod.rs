//! The KL-regularised tactile VAEs of CGP (paper Sec. III.C "Tactile Compression with
//! VAE"): u_t ↦ h_t = E(u_t) ∈ R^M, û_t = G(h_t).
//!
//! - [`array`]: the whole-hand tactile array (748 × 3 forces), M = 32.
//! - [`image`]: the four Digit360 fingertip images (72 × 72 RGB), 20 dims per sensor.
//! - [`loss`]: `recon MSE + kl_weight · KL` and the reparameterisation.

pub mod array;
pub mod image;
pub mod loss;

pub use array::{ArrayVae, ArrayVaeConfig};
pub use image::{ImageVae, ImageVaeConfig, images_from_u8};
pub use loss::{VaeLoss, kl_divergence, reparameterize, vae_loss};

use burn::tensor::Tensor;

/// What a VAE's `forward` returns.
#[derive(Debug, Clone)]
pub struct VaeOutput<const D: usize> {
    /// The decoded reparameterised sample, shaped like the input.
    pub recon: Tensor<D>,
    /// Posterior mean, `[batch, latent]`.
    pub mu: Tensor<2>,
    /// Posterior log-variance, `[batch, latent]`.
    pub logvar: Tensor<2>,
}
