//! The tactile-array VAE (paper Sec. III.C and III.E): a KL-regularised VAE over the
//! dense whole-hand array u_t ∈ R^{748×3}, latent h_t ∈ R^M with M = 32 (paper
//! Table "task summary").
//!
//! - Encoder E: the [`ResNet1d`] template with a `2M`-wide head, split into (mu, logvar).
//! - Decoder G (the paper: "the latent code is projected to a compact 1D feature map and
//!   progressively upsampled with transposed convolutions and residual refinement,
//!   followed by a final convolution"): Linear M → C₀·L₀, then per stage a
//!   ConvTranspose1d(k 4, stride 2, pad 1) doubling the length (diffusion_policy's
//!   `Upsample1d`), GroupNorm, activation and one residual block; a final Conv1d(k 3)
//!   to the 3 force components.
//! - 748 is not a power of two. The decoder starts from L₀ = ⌈748 / 2^K⌉ (47 for the
//!   default K = 4, the encoder's last length: 748 → 374 → 187 → 94 → 47), upsamples to
//!   L₀·2^K = 752 ≥ 748 and crops the centre 748 (2 taxels off each end).

use burn::config::Config;
use burn::module::Module;
use burn::nn::conv::{Conv1d, Conv1dConfig, ConvTranspose1d, ConvTranspose1dConfig};
use burn::nn::{GroupNorm, GroupNormConfig, Linear, LinearConfig, PaddingConfig1d};
use burn::tensor::{Device, Tensor};

use super::VaeOutput;
use super::loss::{VaeLoss, reparameterize, vae_loss};
use crate::conv::{conv_transpose1d, conv_transpose1d_channels_last, conv1d, conv1d_channels_last};
use crate::mlp::Activation;
use crate::norm_act::{norm_act_host, norm_act_sequence_last};
use crate::resnet1d::{
    ModelError, ResNet1d, ResNet1dConfig, ResidualBlock1d, ResidualBlock1dConfig, check_groups,
};
use crate::rng::SplitMix64;
use crate::seq_host::{self, HostSeq};

/// Sizes and the KL weight of an [`ArrayVae`].
#[derive(Config, Debug)]
pub struct ArrayVaeConfig {
    /// Taxels of the array (the DG-5F whole-hand array: 748).
    #[config(default = 748)]
    pub num_taxels: usize,
    /// Components per taxel (3D force).
    #[config(default = 3)]
    pub force_dim: usize,
    /// Latent width M (paper: 32 for tactile arrays).
    #[config(default = 32)]
    pub latent_dim: usize,
    /// KL weight (paper: 1e-5 for box flipping and egg grasping, 1e-4 for dish wiping).
    #[config(default = 1e-5)]
    pub kl_weight: f64,
    /// Encoder stem channels.
    #[config(default = 32)]
    pub stem_channels: usize,
    /// Encoder stage channels (each stage halves the length).
    #[config(default = "vec![32, 64, 128, 256]")]
    pub encoder_channels: Vec<usize>,
    /// Decoder stage channels (each stage doubles the length); the compact map has
    /// the first width. Default: the encoder's, reversed.
    #[config(default = "vec![256, 128, 64, 32]")]
    pub decoder_channels: Vec<usize>,
    /// GroupNorm groups.
    #[config(default = 8)]
    pub groups: usize,
    /// Nonlinearity.
    #[config(default = "Activation::Mish")]
    pub activation: Activation,
}

#[derive(Module, Debug)]
struct UpStage1d {
    up: ConvTranspose1d,
    norm: GroupNorm,
    refine: ResidualBlock1d,
}

/// See [`ArrayVaeConfig`].
#[derive(Module, Debug)]
pub struct ArrayVae {
    encoder: ResNet1d,
    project: Linear,
    stages: Vec<UpStage1d>,
    out_conv: Conv1d,
    #[module(skip)]
    activation: Activation,
    num_taxels: usize,
    force_dim: usize,
    latent_dim: usize,
    base_length: usize,
    base_channels: usize,
    kl_weight: f64,
}

impl ArrayVaeConfig {
    /// Checks the sizes.
    ///
    /// # Errors
    /// [`ModelError`] naming the bad field or width.
    pub fn validate(&self) -> Result<(), ModelError> {
        let module = "ArrayVae";
        for (field, v) in [
            ("num_taxels", self.num_taxels),
            ("force_dim", self.force_dim),
            ("latent_dim", self.latent_dim),
            ("decoder_channels", self.decoder_channels.len()),
        ] {
            if v == 0 {
                return Err(ModelError::Empty {
                    module,
                    field,
                    value: "0".into(),
                });
            }
        }
        if !(self.kl_weight.is_finite() && self.kl_weight >= 0.0) {
            return Err(ModelError::Empty {
                module,
                field: "kl_weight",
                value: format!("{}", self.kl_weight),
            });
        }
        check_groups(module, self.groups, &self.decoder_channels)?;
        self.encoder_config().validate()
    }

    fn encoder_config(&self) -> ResNet1dConfig {
        ResNet1dConfig::new(2 * self.latent_dim)
            .with_in_channels(self.force_dim)
            .with_stem_channels(self.stem_channels)
            .with_stage_channels(self.encoder_channels.clone())
            .with_groups(self.groups)
            .with_activation(self.activation)
    }

    /// Length of the compact map: ⌈num_taxels / 2^stages⌉.
    pub fn base_length(&self) -> usize {
        let factor = 1usize << self.decoder_channels.len().min(20);
        self.num_taxels.div_ceil(factor).max(1)
    }

    /// Initialises the VAE (call [`Self::validate`] first for untrusted configs).
    pub fn init(&self, device: &Device) -> ArrayVae {
        let base_channels = self.decoder_channels.first().copied().unwrap_or(1);
        let base_length = self.base_length();
        let mut cin = base_channels;
        let stages = self
            .decoder_channels
            .iter()
            .map(|&cout| {
                let stage = UpStage1d {
                    up: ConvTranspose1dConfig::new([cin, cout], 4)
                        .with_stride(2)
                        .with_padding(1)
                        .init(device),
                    norm: GroupNormConfig::new(self.groups, cout).init(device),
                    refine: ResidualBlock1dConfig::new(cout, cout)
                        .with_groups(self.groups)
                        .with_activation(self.activation)
                        .init(device),
                };
                cin = cout;
                stage
            })
            .collect();
        ArrayVae {
            encoder: self.encoder_config().init(device),
            project: LinearConfig::new(self.latent_dim, base_channels * base_length).init(device),
            stages,
            out_conv: Conv1dConfig::new(cin, self.force_dim, 3)
                .with_padding(PaddingConfig1d::Explicit(1, 1))
                .init(device),
            activation: self.activation,
            num_taxels: self.num_taxels,
            force_dim: self.force_dim,
            latent_dim: self.latent_dim,
            base_length,
            base_channels,
            kl_weight: self.kl_weight,
        }
    }
}

impl ArrayVae {
    /// Encodes to the posterior's mean and log-variance.
    ///
    /// # Shapes
    /// - `x`: `[batch, num_taxels, force_dim]` → (`[batch, M]`, `[batch, M]`).
    pub fn encode(&self, x: Tensor<3>) -> (Tensor<2>, Tensor<2>) {
        let stats = self.encoder.forward(x);
        let m = self.latent_dim;
        (stats.clone().narrow(1, 0, m), stats.narrow(1, m, m))
    }

    /// The posterior mean: the deterministic latent h_t used downstream.
    ///
    /// # Shapes
    /// - `x`: `[batch, num_taxels, force_dim]` → `[batch, M]`.
    pub fn encode_mean(&self, x: Tensor<3>) -> Tensor<2> {
        self.encode(x).0
    }

    /// Decodes latents to tactile arrays.
    ///
    /// # Shapes
    /// - `h`: `[batch, M]` → `[batch, num_taxels, force_dim]`.
    ///
    /// Without a backward to record (inference) the decoder runs channels-last from the
    /// compact map to the output, which is taxels-first already; with one (training) it
    /// runs channels-first. The two agree to rounding (tested).
    pub fn decode(&self, h: Tensor<2>) -> Tensor<3> {
        if h.is_tracked() || self.project.weight.val().is_tracked() {
            self.decode_channels_first(h)
        } else {
            self.decode_channels_last(h)
        }
    }

    /// [`Self::decode`] channels-first, whatever the tracking.
    ///
    /// # Shapes
    /// - `h`: `[batch, M]` → `[batch, num_taxels, force_dim]`.
    pub fn decode_channels_first(&self, h: Tensor<2>) -> Tensor<3> {
        let batch = h.dims()[0];
        let mut x = self.activation.apply(self.project.forward(h)).reshape([
            batch,
            self.base_channels,
            self.base_length,
        ]);
        for stage in &self.stages {
            let up = self.activation.apply(crate::group_norm::group_norm(
                &stage.norm,
                conv_transpose1d(&stage.up, x),
            ));
            x = stage.refine.forward(up);
        }
        let x = conv1d(&self.out_conv, x);
        let offset = (x.dims()[2] - self.num_taxels) / 2;
        x.narrow(2, offset, self.num_taxels).swap_dims(1, 2)
    }

    /// [`Self::decode`] channels-last, whatever the tracking.
    ///
    /// # Shapes
    /// - `h`: `[batch, M]` → `[batch, num_taxels, force_dim]`.
    ///
    /// Untracked, the convolutions, norms and activations run on the host
    /// ([`crate::seq_host`]).
    pub fn decode_channels_last(&self, h: Tensor<2>) -> Tensor<3> {
        let tracked = h.is_tracked() || self.project.weight.val().is_tracked();
        if !tracked && let Some(x) = self.decode_host(h.clone()) {
            return x;
        }
        self.decode_channels_last_tensors(h)
    }

    /// [`Self::decode_channels_last`] on the host; `None` where it declines.
    fn decode_host(&self, h: Tensor<2>) -> Option<Tensor<3>> {
        let batch = h.dims()[0];
        let device = h.device();
        let compact = self
            .activation
            .apply(self.project.forward(h))
            .reshape([batch, self.base_channels, self.base_length])
            .swap_dims(1, 2);
        let mut x = HostSeq::from_tensor(&compact)?;
        for stage in &self.stages {
            let mut up = seq_host::conv_transpose1d(&stage.up, &x)?;
            norm_act_host(&stage.norm, &mut up, None, Some(self.activation))?;
            x = stage.refine.forward_host(&up)?;
        }
        let out = seq_host::conv1d(&self.out_conv, &x)?;
        let offset = out.length.checked_sub(self.num_taxels)? / 2;
        Some(
            out.narrow_rows(offset, self.num_taxels)
                .into_tensor(&device),
        )
    }

    /// [`Self::decode_channels_last`] with tensor ops, whatever the tracking.
    ///
    /// # Shapes
    /// - `h`: `[batch, M]` → `[batch, num_taxels, force_dim]`.
    pub fn decode_channels_last_tensors(&self, h: Tensor<2>) -> Tensor<3> {
        let batch = h.dims()[0];
        // The projection's features are (channel, position) ordered, as the channels-first
        // path reshapes them.
        let mut x = self
            .activation
            .apply(self.project.forward(h))
            .reshape([batch, self.base_channels, self.base_length])
            .swap_dims(1, 2);
        for stage in &self.stages {
            let up = norm_act_sequence_last(
                &stage.norm,
                conv_transpose1d_channels_last(&stage.up, x),
                None,
                Some(self.activation),
            );
            x = stage.refine.forward_channels_last(up);
        }
        let x = conv1d_channels_last(&self.out_conv, x);
        let offset = (x.dims()[1] - self.num_taxels) / 2;
        x.narrow(1, offset, self.num_taxels)
    }

    /// Encodes, samples a latent by reparameterisation (ε from `noise`) and decodes it.
    ///
    /// # Shapes
    /// - `x`: `[batch, num_taxels, force_dim]` → recon `[batch, num_taxels, force_dim]`,
    ///   mu and logvar `[batch, M]`.
    pub fn forward(&self, x: Tensor<3>, noise: &mut SplitMix64) -> VaeOutput<3> {
        let (mu, logvar) = self.encode(x);
        let h = reparameterize(mu.clone(), logvar.clone(), noise);
        VaeOutput {
            recon: self.decode(h),
            mu,
            logvar,
        }
    }

    /// The training loss on a batch, `recon MSE + kl_weight · KL`, with the configured
    /// weight.
    ///
    /// # Shapes
    /// - `x`: `[batch, num_taxels, force_dim]`.
    pub fn loss(&self, x: Tensor<3>, noise: &mut SplitMix64) -> VaeLoss {
        let out = self.forward(x.clone(), noise);
        vae_loss(out.recon, x, out.mu, out.logvar, self.kl_weight)
    }

    /// The latent width M.
    pub fn latent_dim(&self) -> usize {
        self.latent_dim
    }

    /// The configured KL weight.
    pub fn kl_weight(&self) -> f64 {
        self.kl_weight
    }

    /// Checks an input shape `[B, num_taxels, force_dim]`.
    ///
    /// # Errors
    /// [`ModelError::Shape`] with the expected and given shapes.
    pub fn check_input(&self, dims: [usize; 3]) -> Result<(), ModelError> {
        if dims[0] == 0 || dims[1] != self.num_taxels || dims[2] != self.force_dim {
            return Err(ModelError::Shape {
                module: "ArrayVae",
                expected: format!("[B, {}, {}]", self.num_taxels, self.force_dim),
                got: dims.to_vec(),
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::default_device;
    use burn::tensor::{Distribution, Tolerance};

    fn small() -> ArrayVaeConfig {
        ArrayVaeConfig::new()
            .with_stem_channels(8)
            .with_encoder_channels(vec![8, 16, 16, 16])
            .with_decoder_channels(vec![16, 16, 16, 8])
    }

    #[test]
    fn array_vae_shapes_at_748_taxels() {
        let device = default_device();
        let config = small();
        assert!(config.validate().is_ok());
        assert_eq!(config.base_length(), 47);
        let vae = config.init(&device);
        let x = Tensor::<3>::random([3, 748, 3], Distribution::Normal(0.0, 1.0), &device);
        let out = vae.forward(x.clone(), &mut SplitMix64::new(1));
        assert_eq!(out.recon.dims(), [3, 748, 3]);
        assert_eq!(out.mu.dims(), [3, 32]);
        assert_eq!(out.logvar.dims(), [3, 32]);
        assert_eq!(vae.encode_mean(x.clone()).dims(), [3, 32]);
        assert_eq!(
            vae.decode(Tensor::<2>::zeros([5, 32], &device)).dims(),
            [5, 748, 3]
        );
        let loss = vae.loss(x, &mut SplitMix64::new(1));
        let total: Vec<f32> = loss.total.into_data().try_to_vec().expect("f32");
        assert!(total.len() == 1 && total[0].is_finite());
        assert!(vae.check_input([1, 748, 3]).is_ok());
        assert!(vae.check_input([1, 747, 3]).is_err());
    }

    #[test]
    fn both_layouts_decode_and_encode_alike() {
        let device = default_device();
        // The cpu profile's widths (compact map 64 × 94) and the small test widths.
        for config in [
            ArrayVaeConfig::new()
                .with_stem_channels(16)
                .with_encoder_channels(vec![16, 32, 64])
                .with_decoder_channels(vec![64, 32, 16]),
            small(),
        ] {
            let vae = config.init(&device);
            let h = Tensor::<2>::random([3, 32], Distribution::Normal(0.0, 1.0), &device);
            let first = vae.decode_channels_first(h.clone());
            let tensors = vae.decode_channels_last_tensors(h.clone());
            let last = vae.decode_channels_last(h.clone());
            last.clone()
                .into_data()
                .assert_approx_eq::<f32>(&tensors.into_data(), Tolerance::absolute(1e-4));
            assert_eq!(last.dims(), [3, 748, 3]);
            last.clone()
                .into_data()
                .assert_approx_eq::<f32>(&first.into_data(), Tolerance::absolute(1e-4));
            // Untracked, decode takes the channels-last path.
            assert_eq!(vae.decode(h).into_data(), last.into_data());
            let x = Tensor::<3>::random([2, 748, 3], Distribution::Normal(0.0, 1.0), &device);
            let (mu_last, _) = vae.encode(x.clone());
            let first = vae.encoder.forward_channels_first(x.swap_dims(1, 2));
            mu_last.into_data().assert_approx_eq::<f32>(
                &first.narrow(1, 0, 32).into_data(),
                Tolerance::absolute(1e-4),
            );
        }
    }

    #[test]
    fn other_lengths_are_cropped_to_size() {
        let device = default_device();
        for taxels in [64, 100, 7] {
            let config = small().with_num_taxels(taxels).with_latent_dim(4);
            let vae = config.init(&device);
            let x = Tensor::<3>::zeros([2, taxels, 3], &device);
            assert_eq!(
                vae.forward(x, &mut SplitMix64::new(1)).recon.dims(),
                [2, taxels, 3],
                "{taxels} taxels"
            );
        }
    }

    #[test]
    fn validate_names_bad_settings() {
        let bad = small().with_decoder_channels(vec![16, 12]);
        assert!(matches!(
            bad.validate(),
            Err(ModelError::Groups { channels: 12, .. })
        ));
        let bad = small().with_kl_weight(-1.0);
        assert!(matches!(
            bad.validate(),
            Err(ModelError::Empty {
                field: "kl_weight",
                ..
            })
        ));
        let bad = small().with_latent_dim(0);
        assert!(matches!(
            bad.validate(),
            Err(ModelError::Empty {
                field: "latent_dim",
                ..
            })
        ));
    }
}
