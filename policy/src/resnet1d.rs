//! The 1D ResNet template for tactile arrays (paper Sec. III.E, "Tactile Encoders and
//! Decoders": "a 1D ResNet-style architecture that applies convolutions along the
//! tactile-unit dimension N_tac, treating d_tac as channels").
//!
//! One template, three owners with their own weights (the paper: "encoder weights are
//! not shared, though all encoders follow the same architectural template"): the VAE
//! encoder E, the observation tactile encoder, and the CGP mapping's re-encoder.
//!
//! Layout: a length-preserving conv stem, then stages of residual blocks whose first
//! block has stride 2 (ResNet's basic block, with GroupNorm instead of BatchNorm as
//! diffusion_policy does for its vision ResNet), global average pooling over the taxel
//! axis and a linear head. With the default four stages the 748 taxels shrink
//! 748 → 374 → 187 → 94 → 47 (the array VAE decoder mirrors this). The paper gives no
//! widths; the defaults (32/64/128/256) are ours.

use burn::config::Config;
use burn::module::Module;
use burn::nn::conv::{Conv1d, Conv1dConfig};
use burn::nn::{GroupNorm, GroupNormConfig, Linear, LinearConfig, PaddingConfig1d};
use burn::tensor::{Device, Tensor, TensorData};

use crate::conv::{conv1d, conv1d_channels_last};
use crate::group_norm::group_norm;
use crate::mlp::Activation;
use crate::norm_act::{norm_act_host, norm_act_sequence_last};
use crate::seq_host::{self, HostSeq};

/// Bad model settings or inputs, naming the module and the bad value.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ModelError {
    /// A channel count that the GroupNorm group count does not divide.
    #[error("{module}: {channels} channels are not divisible into {groups} GroupNorm groups")]
    Groups {
        /// The module.
        module: &'static str,
        /// The channel count.
        channels: usize,
        /// The group count.
        groups: usize,
    },
    /// A size that must be positive (or a list that must be non-empty) is not.
    #[error("{module}: `{field}` must be positive / non-empty, got {value}")]
    Empty {
        /// The module.
        module: &'static str,
        /// The config field.
        field: &'static str,
        /// What it holds.
        value: String,
    },
    /// An input tensor of the wrong shape.
    #[error("{module}: expected input shape {expected}, got {got:?}")]
    Shape {
        /// The module.
        module: &'static str,
        /// The expected shape, with `B` for any batch size.
        expected: String,
        /// The shape given.
        got: Vec<usize>,
    },
}

/// Checks that `groups` divides every entry of `channels`.
pub(crate) fn check_groups(
    module: &'static str,
    groups: usize,
    channels: &[usize],
) -> Result<(), ModelError> {
    if groups == 0 {
        return Err(ModelError::Empty {
            module,
            field: "groups",
            value: "0".into(),
        });
    }
    match channels.iter().find(|&&c| c == 0 || c % groups != 0) {
        Some(&c) => Err(ModelError::Groups {
            module,
            channels: c,
            groups,
        }),
        None => Ok(()),
    }
}

/// A 1D basic residual block: conv(k, stride) → GN → act → conv(k) → GN, plus a skip
/// (a 1×1 strided conv + GN when the stride or channel count changes), then act.
#[derive(Config, Debug)]
pub struct ResidualBlock1dConfig {
    /// Input channels.
    pub channels_in: usize,
    /// Output channels.
    pub channels_out: usize,
    /// Stride of the first conv (2 halves the length, rounding up).
    #[config(default = 1)]
    pub stride: usize,
    /// Kernel size (odd).
    #[config(default = 3)]
    pub kernel_size: usize,
    /// GroupNorm groups.
    #[config(default = 8)]
    pub groups: usize,
    /// Nonlinearity.
    #[config(default = "Activation::Mish")]
    pub activation: Activation,
}

/// See [`ResidualBlock1dConfig`].
#[derive(Module, Debug)]
pub struct ResidualBlock1d {
    conv1: Conv1d,
    norm1: GroupNorm,
    conv2: Conv1d,
    norm2: GroupNorm,
    skip: Option<(Conv1d, GroupNorm)>,
    #[module(skip)]
    activation: Activation,
}

impl ResidualBlock1dConfig {
    /// Initialises the block.
    pub fn init(&self, device: &Device) -> ResidualBlock1d {
        let pad = self.kernel_size / 2;
        let conv = |cin, stride| {
            Conv1dConfig::new(cin, self.channels_out, self.kernel_size)
                .with_stride(stride)
                .with_padding(PaddingConfig1d::Explicit(pad, pad))
                .init(device)
        };
        let norm = || GroupNormConfig::new(self.groups, self.channels_out).init(device);
        let needs_skip = self.stride != 1 || self.channels_in != self.channels_out;
        ResidualBlock1d {
            conv1: conv(self.channels_in, self.stride),
            norm1: norm(),
            conv2: conv(self.channels_out, 1),
            norm2: norm(),
            skip: needs_skip.then(|| {
                let c = Conv1dConfig::new(self.channels_in, self.channels_out, 1)
                    .with_stride(self.stride)
                    .init(device);
                (c, norm())
            }),
            activation: self.activation,
        }
    }
}

impl ResidualBlock1d {
    /// # Shapes
    /// - `x`: `[batch, channels_in, length]` → `[batch, channels_out, ⌈length / stride⌉]`.
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let act = self.activation;
        let h = act.apply(group_norm(&self.norm1, conv1d(&self.conv1, x.clone())));
        let h = group_norm(&self.norm2, conv1d(&self.conv2, h));
        let skip = match &self.skip {
            Some((conv, norm)) => group_norm(norm, conv1d(conv, x)),
            None => x,
        };
        act.apply(h + skip)
    }

    /// [`Self::forward_channels_last`] on the host ([`crate::seq_host`]); `None` where
    /// it declines (then the tensor path runs).
    pub(crate) fn forward_host(&self, x: &HostSeq) -> Option<HostSeq> {
        let act = Some(self.activation);
        let mut h = seq_host::conv1d(&self.conv1, x)?;
        norm_act_host(&self.norm1, &mut h, None, act)?;
        let skip = match &self.skip {
            Some((conv, norm)) => {
                let mut s = seq_host::conv1d(conv, x)?;
                norm_act_host(norm, &mut s, None, None)?;
                Some(s)
            }
            None => None,
        };
        let mut out = seq_host::conv1d(&self.conv2, &h)?;
        norm_act_host(&self.norm2, &mut out, Some(skip.as_ref().unwrap_or(x)), act)?;
        Some(out)
    }

    /// The same on a channels-last sequence (the inference path, see
    /// [`crate::conv::conv1d_channels_last`]).
    ///
    /// # Shapes
    /// - `x`: `[batch, length, channels_in]` → `[batch, ⌈length / stride⌉, channels_out]`.
    pub fn forward_channels_last(&self, x: Tensor<3>) -> Tensor<3> {
        let act = Some(self.activation);
        let h = norm_act_sequence_last(
            &self.norm1,
            conv1d_channels_last(&self.conv1, x.clone()),
            None,
            act,
        );
        let skip = match &self.skip {
            Some((conv, norm)) => {
                norm_act_sequence_last(norm, conv1d_channels_last(conv, x), None, None)
            }
            None => x,
        };
        norm_act_sequence_last(
            &self.norm2,
            conv1d_channels_last(&self.conv2, h),
            Some(skip),
            act,
        )
    }
}

/// Sizes of a [`ResNet1d`].
#[derive(Config, Debug)]
pub struct ResNet1dConfig {
    /// Output feature width.
    pub out_dim: usize,
    /// Channels of one taxel (3 force components).
    #[config(default = 3)]
    pub in_channels: usize,
    /// Stem channels.
    #[config(default = 32)]
    pub stem_channels: usize,
    /// Stem kernel (ResNet's 7).
    #[config(default = 7)]
    pub stem_kernel: usize,
    /// Channels per stage; each stage starts with a stride-2 block.
    #[config(default = "vec![32, 64, 128, 256]")]
    pub stage_channels: Vec<usize>,
    /// Residual blocks per stage (ResNet-18: 2; 1 keeps the CPU profile cheap).
    #[config(default = 1)]
    pub blocks_per_stage: usize,
    /// GroupNorm groups (diffusion_policy replaces BatchNorm by GroupNorm, 16 channels
    /// per group for its ResNet; 8 groups here, so small widths still work).
    #[config(default = 8)]
    pub groups: usize,
    /// Nonlinearity.
    #[config(default = "Activation::Mish")]
    pub activation: Activation,
}

/// See [`ResNet1dConfig`].
#[derive(Module, Debug)]
pub struct ResNet1d {
    stem: Conv1d,
    stem_norm: GroupNorm,
    blocks: Vec<ResidualBlock1d>,
    head: Linear,
    #[module(skip)]
    activation: Activation,
    in_channels: usize,
}

impl ResNet1dConfig {
    /// Checks the sizes (GroupNorm groups divide every width, nothing empty).
    ///
    /// # Errors
    /// [`ModelError`] naming the bad field or width.
    pub fn validate(&self) -> Result<(), ModelError> {
        let module = "ResNet1d";
        for (field, v) in [
            ("out_dim", self.out_dim),
            ("in_channels", self.in_channels),
            ("stem_kernel", self.stem_kernel),
            ("blocks_per_stage", self.blocks_per_stage),
            ("stage_channels", self.stage_channels.len()),
        ] {
            if v == 0 {
                return Err(ModelError::Empty {
                    module,
                    field,
                    value: format!("{v}"),
                });
            }
        }
        let mut widths = vec![self.stem_channels];
        widths.extend(&self.stage_channels);
        check_groups(module, self.groups, &widths)
    }

    /// Initialises the network (call [`Self::validate`] first for untrusted configs:
    /// burn's GroupNorm panics on widths its groups do not divide).
    pub fn init(&self, device: &Device) -> ResNet1d {
        let pad = self.stem_kernel / 2;
        let mut blocks = Vec::new();
        let mut cin = self.stem_channels;
        for &cout in &self.stage_channels {
            for b in 0..self.blocks_per_stage {
                blocks.push(
                    ResidualBlock1dConfig::new(cin, cout)
                        .with_stride(if b == 0 { 2 } else { 1 })
                        .with_groups(self.groups)
                        .with_activation(self.activation)
                        .init(device),
                );
                cin = cout;
            }
        }
        ResNet1d {
            stem: Conv1dConfig::new(self.in_channels, self.stem_channels, self.stem_kernel)
                .with_padding(PaddingConfig1d::Explicit(pad, pad))
                .init(device),
            stem_norm: GroupNormConfig::new(self.groups, self.stem_channels).init(device),
            blocks,
            head: LinearConfig::new(cin, self.out_dim).init(device),
            activation: self.activation,
            in_channels: self.in_channels,
        }
    }
}

impl ResNet1d {
    /// Encodes a tactile array, taxels first.
    ///
    /// # Shapes
    /// - `x`: `[batch, taxels, in_channels]` (e.g. `[B, 748, 3]`) → `[batch, out_dim]`.
    ///
    /// Without a backward to record (inference: neither the input nor the weights tracked)
    /// the array stays channels-last, as it comes, through every layer; with one
    /// (training) it goes channels-first, whose backward measured faster. The two agree
    /// to rounding (tested).
    pub fn forward(&self, x: Tensor<3>) -> Tensor<2> {
        if x.is_tracked() || self.stem.weight.val().is_tracked() {
            self.forward_channels_first(x.swap_dims(1, 2))
        } else {
            self.forward_channels_last(x)
        }
    }

    /// The same on a channels-last (taxels-first) tensor, whatever its tracking.
    ///
    /// # Shapes
    /// - `x`: `[batch, taxels, in_channels]` → `[batch, out_dim]`.
    ///
    /// Untracked, this runs on the host ([`crate::seq_host`]).
    pub fn forward_channels_last(&self, x: Tensor<3>) -> Tensor<2> {
        if !(x.is_tracked() || self.stem.weight.val().is_tracked())
            && let Some(features) = self.forward_host(&x)
        {
            return features;
        }
        self.forward_channels_last_tensors(x)
    }

    /// [`Self::forward_channels_last`] on the host; `None` where it declines.
    fn forward_host(&self, x: &Tensor<3>) -> Option<Tensor<2>> {
        let input = HostSeq::from_tensor(x)?;
        let mut h = seq_host::conv1d(&self.stem, &input)?;
        norm_act_host(&self.stem_norm, &mut h, None, Some(self.activation))?;
        for block in &self.blocks {
            h = block.forward_host(&h)?;
        }
        // Global average pooling over the taxels, then the head.
        let (batch, length, channels) = (h.batch, h.length, h.channels);
        let mut pooled = vec![0.0f32; batch * channels];
        for (b, out) in pooled.chunks_exact_mut(channels).enumerate() {
            let mut sums = vec![0.0f64; channels];
            for row in
                h.data[b * length * channels..(b + 1) * length * channels].chunks_exact(channels)
            {
                for (s, v) in sums.iter_mut().zip(row) {
                    *s += f64::from(*v);
                }
            }
            for (o, s) in out.iter_mut().zip(&sums) {
                *o = (s / length as f64) as f32;
            }
        }
        let pooled =
            Tensor::<2>::from_data(TensorData::new(pooled, [batch, channels]), &x.device());
        Some(self.head.forward(pooled))
    }

    /// [`Self::forward_channels_last`] with tensor ops, whatever the tracking.
    ///
    /// # Shapes
    /// - `x`: `[batch, taxels, in_channels]` → `[batch, out_dim]`.
    pub fn forward_channels_last_tensors(&self, x: Tensor<3>) -> Tensor<2> {
        let mut h = norm_act_sequence_last(
            &self.stem_norm,
            conv1d_channels_last(&self.stem, x),
            None,
            Some(self.activation),
        );
        for block in &self.blocks {
            h = block.forward_channels_last(h);
        }
        let [batch, _, channels] = h.dims();
        self.head.forward(h.mean_dim(1).reshape([batch, channels]))
    }

    /// The same on a channels-first tensor.
    ///
    /// # Shapes
    /// - `x`: `[batch, in_channels, taxels]` → `[batch, out_dim]`.
    pub fn forward_channels_first(&self, x: Tensor<3>) -> Tensor<2> {
        let mut h = self
            .activation
            .apply(group_norm(&self.stem_norm, conv1d(&self.stem, x)));
        for block in &self.blocks {
            h = block.forward(h);
        }
        // Global average pooling over the taxel axis.
        let [batch, channels, _] = h.dims();
        self.head.forward(h.mean_dim(2).reshape([batch, channels]))
    }

    /// Checks a taxels-first input shape `[B, taxels, in_channels]`.
    ///
    /// # Errors
    /// [`ModelError::Shape`] with the expected and given shapes.
    pub fn check_input(&self, dims: [usize; 3]) -> Result<(), ModelError> {
        if dims[0] == 0 || dims[1] == 0 || dims[2] != self.in_channels {
            return Err(ModelError::Shape {
                module: "ResNet1d",
                expected: format!("[B, taxels, {}]", self.in_channels),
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

    #[test]
    fn resnet1d_maps_a_taxel_array_to_features() {
        let device = default_device();
        let net = ResNet1dConfig::new(24)
            .with_stem_channels(8)
            .with_stage_channels(vec![8, 16])
            .init(&device);
        let x = Tensor::<3>::random([2, 748, 3], Distribution::Normal(0.0, 1.0), &device);
        let y = net.forward(x.clone());
        assert_eq!(y.dims(), [2, 24]);
        // Inference runs channels-last; it agrees with the channels-first path to rounding.
        assert_eq!(
            y.clone().into_data(),
            net.forward_channels_last(x.clone()).into_data()
        );
        // ... which runs on the host, and agrees with the tensor ops.
        y.clone().into_data().assert_approx_eq::<f32>(
            &net.forward_channels_last_tensors(x.clone()).into_data(),
            Tolerance::absolute(1e-5),
        );
        let first = net.forward_channels_first(x.clone().swap_dims(1, 2));
        y.into_data()
            .assert_approx_eq::<f32>(&first.into_data(), Tolerance::absolute(1e-4));
        // With a backward to record, forward is the channels-first path, bit for bit.
        let autodiff = device.clone().autodiff();
        let tracked = ResNet1dConfig::new(24)
            .with_stem_channels(8)
            .with_stage_channels(vec![8, 16])
            .init(&autodiff);
        let xt = Tensor::<3>::random([2, 748, 3], Distribution::Normal(0.0, 1.0), &autodiff);
        assert_eq!(
            tracked.forward(xt.clone()).inner().into_data(),
            tracked
                .forward_channels_first(xt.swap_dims(1, 2))
                .inner()
                .into_data()
        );
        assert!(net.check_input([2, 748, 3]).is_ok());
        assert!(matches!(
            net.check_input([2, 748, 4]),
            Err(ModelError::Shape { got, .. }) if got == vec![2, 748, 4]
        ));
    }

    #[test]
    fn strided_blocks_halve_the_length_like_the_decoder_expects() {
        let device = default_device();
        let mut len = 748;
        let mut lengths = vec![len];
        let block = ResidualBlock1dConfig::new(8, 16)
            .with_stride(2)
            .with_activation(Activation::Relu)
            .init(&device);
        for _ in 0..4 {
            let y = block.forward(Tensor::<3>::zeros([1, 8, len], &device));
            assert_eq!(y.dims()[1], 16);
            len = y.dims()[2];
            lengths.push(len);
        }
        assert_eq!(lengths, vec![748, 374, 187, 94, 47]);
        let same = ResidualBlock1dConfig::new(16, 16).init(&device);
        assert_eq!(
            same.forward(Tensor::<3>::zeros([3, 16, 5], &device)).dims(),
            [3, 16, 5]
        );
    }

    #[test]
    fn validate_names_the_bad_width() {
        let bad = ResNet1dConfig::new(8).with_stage_channels(vec![32, 12]);
        assert_eq!(
            bad.validate(),
            Err(ModelError::Groups {
                module: "ResNet1d",
                channels: 12,
                groups: 8
            })
        );
        let empty = ResNet1dConfig::new(8).with_stage_channels(vec![]);
        assert!(matches!(
            empty.validate(),
            Err(ModelError::Empty {
                field: "stage_channels",
                ..
            })
        ));
        assert!(ResNet1dConfig::new(8).validate().is_ok());
    }
}
