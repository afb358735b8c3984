//! A ResNet-18 trunk (torchvision's `resnet18` without its average pool and fc layer, as
//! robomimic's `ResNet18Conv`) with **GroupNorm** in place of every BatchNorm, as
//! diffusion_policy does with `obs_encoder_group_norm=True`
//! (`nn.GroupNorm(num_groups=c // 16, num_channels=c)`).
//!
//! Layout: 7×7/2 conv stem → norm → ReLU → 3×3/2 max pool, then four stages of
//! [`BasicBlock`]s (2-2-2-2, widths 64/128/256/512, strides 1/2/2/2). Widths and
//! block counts are configurable for the CPU profile.

use burn::config::Config;
use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{GroupNorm, GroupNormConfig, Initializer, PaddingConfig2d};
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor};

use crate::conv2d::{conv2d, max_pool2d, to_channels_first, to_channels_last};
use crate::group_norm::group_norm_channels_last as group_norm;

/// Channels per GroupNorm group (diffusion_policy: `num_groups = num_features // 16`).
pub const CHANNELS_PER_GROUP: usize = 16;

/// GroupNorm groups for `channels`: `channels / 16` when that divides `channels` (every
/// multiple of 16, so all of the paper's widths), otherwise the largest divisor of
/// `channels` below it, and at least 1. This never fails, unlike a bare `c / 16`.
pub fn group_count(channels: usize) -> usize {
    let target = (channels / CHANNELS_PER_GROUP).max(1);
    (1..=target)
        .rev()
        .find(|g| channels.is_multiple_of(*g))
        .unwrap_or(1)
}

fn norm(channels: usize, device: &Device) -> GroupNorm {
    GroupNormConfig::new(group_count(channels), channels).init(device)
}

/// torchvision's ResNet init: `kaiming_normal_(mode="fan_out", nonlinearity="relu")`.
fn conv(cin: usize, cout: usize, kernel: usize, stride: usize, device: &Device) -> Conv2d {
    let pad = kernel / 2;
    Conv2dConfig::new([cin, cout], [kernel, kernel])
        .with_stride([stride, stride])
        .with_padding(PaddingConfig2d::Explicit(pad, pad, pad, pad))
        .with_bias(false)
        .with_initializer(Initializer::KaimingNormal {
            gain: std::f64::consts::SQRT_2,
            fan_out_only: true,
        })
        .init(device)
}

/// The stem's max pool (torchvision: 3×3, stride 2, padding 1).
const POOL_KERNEL: [usize; 2] = [3, 3];
const POOL_STRIDE: [usize; 2] = [2, 2];
const POOL_PADDING: (usize, usize, usize, usize) = (1, 1, 1, 1);

/// Output length of a conv/pool along one axis.
fn out_len(len: usize, kernel: usize, stride: usize, pad: usize) -> usize {
    (len + 2 * pad).saturating_sub(kernel) / stride + 1
}

/// The 1×1 strided projection of the identity path when the shape changes.
#[derive(Module, Debug)]
pub struct Downsample {
    conv: Conv2d,
    norm: GroupNorm,
}

/// torchvision's BasicBlock: conv3×3(stride) → norm → ReLU → conv3×3 → norm, plus the
/// identity (or a [`Downsample`]), then ReLU.
#[derive(Module, Debug)]
pub struct BasicBlock {
    conv1: Conv2d,
    norm1: GroupNorm,
    conv2: Conv2d,
    norm2: GroupNorm,
    downsample: Option<Downsample>,
}

impl BasicBlock {
    fn new(cin: usize, cout: usize, stride: usize, device: &Device) -> Self {
        let downsample = (stride != 1 || cin != cout).then(|| Downsample {
            conv: conv(cin, cout, 1, stride, device),
            norm: norm(cout, device),
        });
        Self {
            conv1: conv(cin, cout, 3, stride, device),
            norm1: norm(cout, device),
            conv2: conv(cout, cout, 3, 1, device),
            norm2: norm(cout, device),
            downsample,
        }
    }

    /// Channels-last, as the whole trunk runs (see [`crate::conv2d`]).
    ///
    /// # Shapes
    /// - `x`: `[batch, h, w, cin]` → `[batch, ⌈h/stride⌉, ⌈w/stride⌉, cout]`.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let h = relu(group_norm(&self.norm1, conv2d(&self.conv1, x.clone())));
        let h = group_norm(&self.norm2, conv2d(&self.conv2, h));
        let skip = match &self.downsample {
            Some(d) => group_norm(&d.norm, conv2d(&d.conv, x)),
            None => x,
        };
        relu(h + skip)
    }
}

/// Sizes of the ResNet-18 trunk.
#[derive(Config, Debug)]
pub struct ResNet18Config {
    /// Input channels (3 for RGB).
    #[config(default = 3)]
    pub in_channels: usize,
    /// Stage widths (torchvision / the paper profile: 64/128/256/512). The stem has the
    /// first width. Stage `i > 0` halves the resolution.
    #[config(default = "vec![64, 128, 256, 512]")]
    pub widths: Vec<usize>,
    /// BasicBlocks per stage (ResNet-18: 2-2-2-2); zipped with `widths`, a missing
    /// entry means 2.
    #[config(default = "vec![2, 2, 2, 2]")]
    pub blocks: Vec<usize>,
}

/// See [`ResNet18Config`].
#[derive(Module, Debug)]
pub struct ResNet18 {
    stem: Conv2d,
    stem_norm: GroupNorm,
    stages: Vec<Vec<BasicBlock>>,
    out_channels: usize,
}

impl ResNet18Config {
    /// Channels of the output feature map (the last width).
    pub fn out_channels(&self) -> usize {
        self.widths.last().copied().unwrap_or(self.in_channels)
    }

    /// Spatial size `[h, w]` of the output feature map for an `[height, width]` input.
    pub fn output_size(&self, height: usize, width: usize) -> [usize; 2] {
        let along = |len: usize| {
            let mut len = out_len(out_len(len, 7, 2, 3), 3, 2, 1);
            for _ in 1..self.widths.len() {
                len = out_len(len, 3, 2, 1);
            }
            len
        };
        [along(height), along(width)]
    }

    /// Initialises the trunk.
    pub fn init(&self, device: &Device) -> ResNet18 {
        let stem_width = self.widths.first().copied().unwrap_or(self.in_channels);
        let mut cin = stem_width;
        let stages = self
            .widths
            .iter()
            .enumerate()
            .map(|(i, &cout)| {
                let n = self.blocks.get(i).copied().unwrap_or(2).max(1);
                let stride = if i == 0 { 1 } else { 2 };
                (0..n)
                    .map(|j| {
                        let block =
                            BasicBlock::new(cin, cout, if j == 0 { stride } else { 1 }, device);
                        cin = cout;
                        block
                    })
                    .collect::<Vec<_>>()
            })
            .collect();
        ResNet18 {
            stem: conv(self.in_channels, stem_width, 7, 2, device),
            stem_norm: norm(stem_width, device),
            stages,
            out_channels: self.out_channels(),
        }
    }
}

impl ResNet18 {
    /// Channels of the output feature map.
    pub fn out_channels(&self) -> usize {
        self.out_channels
    }

    /// Channels-first in and out, as torchvision's.
    ///
    /// # Shapes
    /// - `x`: `[batch, in_channels, h, w]` → `[batch, out_channels, h', w']` with
    ///   `[h', w']` = [`ResNet18Config::output_size`] (76×76 → 3×3 at four stages).
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        to_channels_first(self.forward_channels_last(to_channels_last(x)))
    }

    /// The trunk on channels-last maps, the layout it computes in.
    ///
    /// # Shapes
    /// - `x`: `[batch, h, w, in_channels]` → `[batch, h', w', out_channels]`.
    pub fn forward_channels_last(&self, x: Tensor<4>) -> Tensor<4> {
        let stem = relu(group_norm(&self.stem_norm, conv2d(&self.stem, x)));
        let mut x = max_pool2d(stem, POOL_KERNEL, POOL_STRIDE, POOL_PADDING);
        for stage in &self.stages {
            for block in stage {
                x = block.forward(x);
            }
        }
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::default_device;
    use burn::tensor::Distribution;

    #[test]
    fn group_counts_follow_diffusion_policy() {
        assert_eq!(group_count(64), 4);
        assert_eq!(group_count(512), 32);
        assert_eq!(group_count(16), 1);
        assert_eq!(group_count(8), 1);
        assert_eq!(group_count(40), 2);
        assert_eq!(group_count(50), 2); // 50 / 16 = 3 does not divide 50
    }

    #[test]
    fn trunk_shapes_match_output_size() {
        let device = default_device();
        let config = ResNet18Config::new()
            .with_widths(vec![16, 32, 32, 48])
            .with_blocks(vec![1, 1, 1, 1]);
        let net = config.init(&device);
        let x = Tensor::<4>::random([2, 3, 40, 56], Distribution::Normal(0.0, 1.0), &device);
        let y = net.forward(x);
        let [h, w] = config.output_size(40, 56);
        assert_eq!(y.dims(), [2, 48, h, w]);
        assert_eq!([h, w], [2, 2]);
        // The paper profile on diffusion_policy's 76×76 crop and our default 81×144 crop.
        let paper = ResNet18Config::new();
        assert_eq!(paper.output_size(76, 76), [3, 3]);
        assert_eq!(paper.output_size(81, 144), [3, 5]);
        assert_eq!(paper.out_channels(), 512);
    }
}
