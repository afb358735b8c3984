//! Building blocks of diffusion_policy's ConditionalUnet1D: the sinusoidal step
//! embedding, Conv1d–GroupNorm–Mish blocks, and residual blocks with FiLM conditioning.

use burn::config::Config;
use burn::module::Module;
use burn::nn::conv::{Conv1d, Conv1dConfig, ConvTranspose1d, ConvTranspose1dConfig};
use burn::nn::{GroupNorm, GroupNormConfig, Linear, LinearConfig, PaddingConfig1d};
use burn::tensor::{Device, Tensor};

use crate::activation::mish;

/// Sinusoidal embedding of the diffusion step (Vaswani et al.), `dim` even.
///
/// # Shapes
/// - `t`: `[batch]` → `[batch, dim]`.
pub fn sinusoidal_embedding(t: Tensor<1>, dim: usize) -> Tensor<2> {
    let half = (dim / 2).max(1);
    let scale = (10000f64).ln() / (half as f64 - 1.0).max(1.0);
    let freqs: Vec<f32> = (0..half)
        .map(|i| (-(i as f64) * scale).exp() as f32)
        .collect();
    let device = t.device();
    let batch = t.dims()[0];
    let args = t.reshape([batch, 1])
        * Tensor::<1>::from_floats(freqs.as_slice(), &device).reshape([1, half]);
    Tensor::cat(vec![args.clone().sin(), args.cos()], 1)
}

/// Conv1d → GroupNorm → Mish, length-preserving.
#[derive(Config, Debug)]
pub struct Conv1dBlockConfig {
    /// Input channels.
    pub channels_in: usize,
    /// Output channels.
    pub channels_out: usize,
    /// Kernel size (odd).
    pub kernel_size: usize,
    /// GroupNorm groups.
    #[config(default = 8)]
    pub groups: usize,
}

/// See [`Conv1dBlockConfig`].
#[derive(Module, Debug)]
pub struct Conv1dBlock {
    conv: Conv1d,
    norm: GroupNorm,
}

impl Conv1dBlockConfig {
    /// Initialises the block.
    pub fn init(&self, device: &Device) -> Conv1dBlock {
        let pad = self.kernel_size / 2;
        Conv1dBlock {
            conv: Conv1dConfig::new(self.channels_in, self.channels_out, self.kernel_size)
                .with_padding(PaddingConfig1d::Explicit(pad, pad))
                .init(device),
            norm: GroupNormConfig::new(self.groups, self.channels_out).init(device),
        }
    }
}

impl Conv1dBlock {
    /// # Shapes
    /// - `x`: `[batch, channels_in, length]` → `[batch, channels_out, length]`.
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        mish(crate::group_norm::group_norm(
            &self.norm,
            crate::conv::conv1d(&self.conv, x),
        ))
    }
}

/// Two [`Conv1dBlock`]s with FiLM (per-channel scale and bias from the condition) after
/// the first, and a residual connection (1×1 conv when the channel count changes).
#[derive(Config, Debug)]
pub struct ConditionalResidualBlockConfig {
    /// Input channels.
    pub channels_in: usize,
    /// Output channels.
    pub channels_out: usize,
    /// Condition width.
    pub cond_dim: usize,
    /// Kernel size.
    #[config(default = 5)]
    pub kernel_size: usize,
    /// GroupNorm groups.
    #[config(default = 8)]
    pub groups: usize,
}

/// See [`ConditionalResidualBlockConfig`].
#[derive(Module, Debug)]
pub struct ConditionalResidualBlock {
    block1: Conv1dBlock,
    block2: Conv1dBlock,
    film: Linear,
    residual: Option<Conv1d>,
    channels_out: usize,
}

impl ConditionalResidualBlockConfig {
    /// Initialises the block.
    pub fn init(&self, device: &Device) -> ConditionalResidualBlock {
        let block = |cin| {
            Conv1dBlockConfig::new(cin, self.channels_out, self.kernel_size)
                .with_groups(self.groups)
                .init(device)
        };
        ConditionalResidualBlock {
            block1: block(self.channels_in),
            block2: block(self.channels_out),
            film: LinearConfig::new(self.cond_dim, 2 * self.channels_out).init(device),
            residual: (self.channels_in != self.channels_out)
                .then(|| Conv1dConfig::new(self.channels_in, self.channels_out, 1).init(device)),
            channels_out: self.channels_out,
        }
    }
}

impl ConditionalResidualBlock {
    /// # Shapes
    /// - `x`: `[batch, channels_in, length]`, `cond`: `[batch, cond_dim]`
    ///   → `[batch, channels_out, length]`.
    pub fn forward(&self, x: Tensor<3>, cond: Tensor<2>) -> Tensor<3> {
        let h = self.block1.forward(x.clone());
        let film = self.film.forward(mish(cond));
        let [batch, _] = film.dims();
        let c = self.channels_out;
        let scale = film.clone().narrow(1, 0, c).reshape([batch, c, 1]);
        let bias = film.narrow(1, c, c).reshape([batch, c, 1]);
        let h = self.block2.forward(h * scale + bias);
        let skip = match &self.residual {
            Some(conv) => crate::conv::conv1d(conv, x),
            None => x,
        };
        h + skip
    }
}

/// Halves the length: Conv1d(k 3, stride 2, pad 1).
pub fn downsample(channels: usize, device: &Device) -> Conv1d {
    Conv1dConfig::new(channels, channels, 3)
        .with_stride(2)
        .with_padding(PaddingConfig1d::Explicit(1, 1))
        .init(device)
}

/// Doubles the length: ConvTranspose1d(k 4, stride 2, pad 1).
pub fn upsample(channels: usize, device: &Device) -> ConvTranspose1d {
    ConvTranspose1dConfig::new([channels, channels], 4)
        .with_stride(2)
        .with_padding(1)
        .init(device)
}
