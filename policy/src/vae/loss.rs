//! The VAE objective: reconstruction MSE + kl_weight · KL(q(h|u) ‖ N(0, I)), and the
//! reparameterisation trick.
//!
//! Conventions (those of latent diffusion's `DiagonalGaussianDistribution.kl` and
//! `LPIPSWithDiscriminator`, which the paper cites for its KL-regularised latent,
//! rombach2022high): the KL is summed over latent dimensions and averaged over the
//! batch; log-variances are clamped to [-30, 20] before use. The reconstruction term
//! is the mean squared error over every element (the paper: "recon MSE"), so the KL
//! weights of the paper's table (1e-5, 1e-4, 5e-5) are small relative to it.

use burn::tensor::Tensor;

use crate::rng::SplitMix64;

/// Lower clamp of the log-variance (latent diffusion: -30).
pub const LOGVAR_MIN: f64 = -30.0;
/// Upper clamp of the log-variance (latent diffusion: 20).
pub const LOGVAR_MAX: f64 = 20.0;

/// The three loss terms, as scalars (`[1]` tensors) that still carry the graph.
#[derive(Debug, Clone)]
pub struct VaeLoss {
    /// `recon + kl_weight · kl`, to call `backward` on.
    pub total: Tensor<1>,
    /// Mean squared reconstruction error.
    pub recon: Tensor<1>,
    /// KL divergence to N(0, I), summed over latent dims, mean over the batch.
    pub kl: Tensor<1>,
}

/// KL(N(mu, exp(logvar)) ‖ N(0, I)) = ½ Σ_j (mu_j² + exp(logvar_j) − 1 − logvar_j),
/// averaged over the batch.
///
/// # Shapes
/// - `mu`, `logvar`: `[batch, latent]` → `[1]`.
pub fn kl_divergence(mu: Tensor<2>, logvar: Tensor<2>) -> Tensor<1> {
    let logvar = logvar.clamp(LOGVAR_MIN, LOGVAR_MAX);
    let per_dim = (mu.powf_scalar(2.0) + logvar.clone().exp() - logvar).sub_scalar(1.0);
    let batch = per_dim.dims()[0].max(1);
    per_dim.sum().mul_scalar(0.5 / batch as f64)
}

/// The VAE training loss.
///
/// # Shapes
/// - `recon`, `target`: any equal shape `[batch, ...]`; `mu`, `logvar`: `[batch, latent]`.
pub fn vae_loss<const D: usize>(
    recon: Tensor<D>,
    target: Tensor<D>,
    mu: Tensor<2>,
    logvar: Tensor<2>,
    kl_weight: f64,
) -> VaeLoss {
    let recon = (recon - target).powf_scalar(2.0).mean();
    let kl = kl_divergence(mu, logvar);
    VaeLoss {
        total: recon.clone() + kl.clone().mul_scalar(kl_weight),
        recon,
        kl,
    }
}

/// Draws h = mu + exp(½ logvar) · ε with ε ~ N(0, I) from the host generator `noise`, so a
/// draw depends on that generator's seed only (see [`crate::train::shard`]).
///
/// # Shapes
/// - `mu`, `logvar`: `[batch, latent]` → `[batch, latent]`.
pub fn reparameterize(mu: Tensor<2>, logvar: Tensor<2>, noise: &mut SplitMix64) -> Tensor<2> {
    let std = logvar.clamp(LOGVAR_MIN, LOGVAR_MAX).mul_scalar(0.5).exp();
    let eps = noise.normal_tensor(mu.dims(), &mu.device());
    mu + std * eps
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::default_device;

    fn scalar(t: Tensor<1>) -> f32 {
        t.into_data().try_to_vec::<f32>().expect("f32")[0]
    }

    #[test]
    fn kl_matches_a_hand_computation() {
        let device = default_device();
        // Sample 1: mu (1, -2), logvar (0, ln 4): ½[(1 + 1 − 1 − 0) + (4 + 4 − 1 − ln 4)]
        //         = ½[1 + 7 − ln 4] = 4 − ln 2.
        // Sample 2: mu 0, logvar 0: 0.  Batch mean: (4 − ln 2) / 2.
        let mu = Tensor::<2>::from_floats([[1.0, -2.0], [0.0, 0.0]], &device);
        let logvar = Tensor::<2>::from_floats([[0.0, 4f32.ln()], [0.0, 0.0]], &device);
        let expected = (4.0 - 2f32.ln()) / 2.0;
        let got = scalar(kl_divergence(mu.clone(), logvar.clone()));
        assert!((got - expected).abs() < 1e-5, "KL {got}, hand {expected}");
        // The standard normal itself has zero KL.
        let zero = scalar(kl_divergence(
            Tensor::<2>::zeros([3, 5], &device),
            Tensor::<2>::zeros([3, 5], &device),
        ));
        assert!(zero.abs() < 1e-7);

        // Total = MSE + w · KL: recon error 0.5 everywhere → MSE 0.25.
        let target = Tensor::<3>::zeros([2, 4, 3], &device);
        let recon = Tensor::<3>::ones([2, 4, 3], &device).mul_scalar(0.5);
        let loss = vae_loss(recon, target, mu, logvar, 1e-2);
        assert!((scalar(loss.recon) - 0.25).abs() < 1e-6);
        assert!((scalar(loss.kl) - expected).abs() < 1e-5);
        assert!((scalar(loss.total) - (0.25 + 1e-2 * expected)).abs() < 1e-6);
    }

    #[test]
    fn reparameterize_is_seeded_and_has_the_right_spread() {
        let device = default_device();
        let mu = Tensor::<2>::ones([2000, 4], &device).mul_scalar(3.0);
        let logvar = Tensor::<2>::ones([2000, 4], &device).mul_scalar(4f32.ln()); // σ = 2
        let a: Vec<f32> = reparameterize(mu.clone(), logvar.clone(), &mut SplitMix64::new(5))
            .into_data()
            .try_to_vec()
            .expect("f32");
        let b: Vec<f32> = reparameterize(mu, logvar, &mut SplitMix64::new(5))
            .into_data()
            .try_to_vec()
            .expect("f32");
        assert_eq!(a, b, "same seed, same draw");
        let n = a.len() as f32;
        let mean = a.iter().sum::<f32>() / n;
        let var = a.iter().map(|v| (v - mean).powi(2)).sum::<f32>() / n;
        assert!((mean - 3.0).abs() < 0.1, "mean {mean}");
        assert!((var.sqrt() - 2.0).abs() < 0.1, "std {}", var.sqrt());
    }
}
