//! Digit360 tactile aggregation: each of the four fingertip images is encoded by one
//! shared per-sensor image encoder, and the per-sensor features are aggregated by
//! cross-sensor self-attention (paper Sec. III.D: "the resulting per-sensor features
//! are aggregated via cross-sensor self-attention").
//!
//! - [`SensorImageEncoder`] makes the per-sensor encoder pluggable (the tactile-VAE
//!   template encoder with its own weights, per the issue); [`SmallSensorCnn`] is a small
//!   shared CNN that implements it.
//! - [`SensorAttention`] adds a learned per-sensor embedding to the tokens (so the
//!   aggregate knows which finger is which), runs pre-norm transformer blocks (burn's
//!   `MultiHeadAttention`, a GELU MLP), then flattens (or mean-pools) the sensors and
//!   projects to the output width. The paper gives no sizes; one block, 4 heads and
//!   no dropout are our choice.

use burn::config::Config;
use burn::module::{Module, Param};
use burn::nn::attention::{MhaInput, MultiHeadAttention, MultiHeadAttentionConfig};
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{
    GroupNorm, GroupNormConfig, Initializer, LayerNorm, LayerNormConfig, Linear, LinearConfig,
    PaddingConfig2d,
};
use burn::tensor::activation::{gelu, relu};
use burn::tensor::{Device, Tensor};

use crate::conv2d::{conv2d, mean_pool_exact, to_channels_last};
use crate::group_norm::group_norm_channels_last;
use crate::vision::resnet18::group_count;

/// Digit360 sensors on the Allegro hand (paper Sec. IV).
pub const DIGIT360_SENSORS: usize = 4;

/// Why the Digit360 encoder could not be built or run.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum DigitAttentionError {
    /// The attention width is not a multiple of the head count.
    #[error("sensor attention: d_model {d_model} is not divisible by n_heads {n_heads}")]
    Heads {
        /// Token width.
        d_model: usize,
        /// Heads.
        n_heads: usize,
    },
    /// A size that must be positive is zero.
    #[error("sensor attention: {what} is 0")]
    Zero {
        /// Which size.
        what: &'static str,
    },
    /// The per-sensor encoder's width differs from the attention width.
    #[error("per-sensor encoder gives {encoder}-wide features, the attention expects {d_model}")]
    EncoderWidth {
        /// The encoder's feature width.
        encoder: usize,
        /// The attention's token width.
        d_model: usize,
    },
    /// An input has the wrong shape.
    #[error("{what}: shape {got:?}, expected {expected}")]
    Shape {
        /// Which input.
        what: &'static str,
        /// The shape given.
        got: Vec<usize>,
        /// The shape wanted, in words.
        expected: String,
    },
}

/// A per-sensor image encoder, shared across the sensors.
pub trait SensorImageEncoder {
    /// Width of one sensor's feature.
    fn feature_dim(&self) -> usize;
    /// # Shapes
    /// - `images`: `[n, 3, h, w]` normalised (see [`crate::vision::crop`]) → `[n, feature_dim]`.
    fn encode(&self, images: Tensor<4>) -> Tensor<2>;
}

/// Sizes of the small shared CNN.
#[derive(Config, Debug)]
pub struct SmallSensorCnnConfig {
    /// Output feature width.
    pub feature_dim: usize,
    /// Input channels.
    #[config(default = 3)]
    pub in_channels: usize,
    /// Widths of the stride-2 3×3 conv layers (72×72 → 9×9 with three).
    #[config(default = "vec![16, 32, 64]")]
    pub widths: Vec<usize>,
    /// Average-pooling factor of the input images (1: none); must divide their side.
    #[config(default = 1)]
    pub input_pool: usize,
}

/// See [`SmallSensorCnnConfig`]: stride-2 conv → GroupNorm → ReLU per width, global
/// average pool, linear.
#[derive(Module, Debug)]
pub struct SmallSensorCnn {
    convs: Vec<Conv2d>,
    norms: Vec<GroupNorm>,
    projection: Linear,
    feature_dim: usize,
    input_pool: usize,
}

impl SmallSensorCnnConfig {
    /// Initialises the CNN.
    pub fn init(&self, device: &Device) -> SmallSensorCnn {
        let mut cin = self.in_channels;
        let mut convs = Vec::new();
        let mut norms = Vec::new();
        for &cout in &self.widths {
            convs.push(
                Conv2dConfig::new([cin, cout], [3, 3])
                    .with_stride([2, 2])
                    .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                    .init(device),
            );
            norms.push(GroupNormConfig::new(group_count(cout), cout).init(device));
            cin = cout;
        }
        SmallSensorCnn {
            convs,
            norms,
            projection: LinearConfig::new(cin, self.feature_dim).init(device),
            feature_dim: self.feature_dim,
            input_pool: self.input_pool.max(1),
        }
    }
}

impl SensorImageEncoder for SmallSensorCnn {
    fn feature_dim(&self) -> usize {
        self.feature_dim
    }

    /// Runs channels-last, each conv one GEMM over the batch ([`crate::conv2d`]); the
    /// same parameters and, within float rounding, the same output as burn's layers.
    fn encode(&self, images: Tensor<4>) -> Tensor<2> {
        let mut x = to_channels_last(mean_pool_exact(images, self.input_pool));
        for (conv, norm) in self.convs.iter().zip(&self.norms) {
            x = relu(group_norm_channels_last(norm, conv2d(conv, x)));
        }
        let [n, _, _, c] = x.dims();
        self.projection
            .forward(x.mean_dim(2).mean_dim(1).reshape([n, c]))
    }
}

/// Sizes of the cross-sensor attention.
#[derive(Config, Debug)]
pub struct SensorAttentionConfig {
    /// Token width (the per-sensor feature width).
    pub d_model: usize,
    /// Output width.
    pub output_dim: usize,
    /// Sensors (Digit360 on the Allegro: 4).
    #[config(default = 4)]
    pub num_sensors: usize,
    /// Attention heads.
    #[config(default = 4)]
    pub n_heads: usize,
    /// Transformer blocks.
    #[config(default = 1)]
    pub layers: usize,
    /// MLP hidden width as a multiple of `d_model`.
    #[config(default = 2)]
    pub mlp_ratio: usize,
    /// `true`: flatten the `S` tokens (`S·d_model` into the projection, keeps which
    /// sensor said what); `false`: mean-pool them.
    #[config(default = true)]
    pub flatten: bool,
}

#[derive(Module, Debug)]
struct AttentionBlock {
    norm1: LayerNorm,
    attention: MultiHeadAttention,
    norm2: LayerNorm,
    mlp1: Linear,
    mlp2: Linear,
}

impl AttentionBlock {
    fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let h = self.norm1.forward(x.clone());
        let x = x + self.attention.forward(MhaInput::self_attn(h)).context;
        let h = self
            .mlp2
            .forward(gelu(self.mlp1.forward(self.norm2.forward(x.clone()))));
        x + h
    }
}

/// See [`SensorAttentionConfig`].
#[derive(Module, Debug)]
pub struct SensorAttention {
    sensor_embedding: Param<Tensor<2>>,
    blocks: Vec<AttentionBlock>,
    projection: Linear,
    num_sensors: usize,
    d_model: usize,
    flatten: bool,
}

impl SensorAttentionConfig {
    /// Initialises the layer.
    ///
    /// # Errors
    /// [`DigitAttentionError`] when a size is 0 or the heads do not divide `d_model`.
    pub fn init(&self, device: &Device) -> Result<SensorAttention, DigitAttentionError> {
        for (what, v) in [
            ("d_model", self.d_model),
            ("n_heads", self.n_heads),
            ("num_sensors", self.num_sensors),
            ("output_dim", self.output_dim),
        ] {
            if v == 0 {
                return Err(DigitAttentionError::Zero { what });
            }
        }
        if !self.d_model.is_multiple_of(self.n_heads) {
            return Err(DigitAttentionError::Heads {
                d_model: self.d_model,
                n_heads: self.n_heads,
            });
        }
        let d = self.d_model;
        let hidden = (self.mlp_ratio * d).max(1);
        let blocks = (0..self.layers)
            .map(|_| AttentionBlock {
                norm1: LayerNormConfig::new(d).init(device),
                attention: MultiHeadAttentionConfig::new(d, self.n_heads)
                    .with_dropout(0.0)
                    .init(device),
                norm2: LayerNormConfig::new(d).init(device),
                mlp1: LinearConfig::new(d, hidden).init(device),
                mlp2: LinearConfig::new(hidden, d).init(device),
            })
            .collect();
        let pooled = if self.flatten {
            self.num_sensors * d
        } else {
            d
        };
        Ok(SensorAttention {
            // ViT-style small normal init of the learned embedding.
            sensor_embedding: Initializer::Normal {
                mean: 0.0,
                std: 0.02,
            }
            .init([self.num_sensors, d], device),
            blocks,
            projection: LinearConfig::new(pooled, self.output_dim).init(device),
            num_sensors: self.num_sensors,
            d_model: d,
            flatten: self.flatten,
        })
    }
}

impl SensorAttention {
    /// Sensors expected.
    pub fn num_sensors(&self) -> usize {
        self.num_sensors
    }

    /// Token width.
    pub fn d_model(&self) -> usize {
        self.d_model
    }

    /// The self-attention blocks alone, without the sensor embedding: permuting the
    /// sensors of the input permutes the output the same way.
    ///
    /// # Shapes
    /// - `tokens`: `[batch, S, d_model]` → `[batch, S, d_model]`.
    pub fn attend(&self, tokens: Tensor<3>) -> Tensor<3> {
        self.blocks.iter().fold(tokens, |x, block| block.forward(x))
    }

    /// Adds the sensor embedding, attends across sensors, pools and projects.
    ///
    /// # Shapes
    /// - `features`: `[batch, num_sensors, d_model]` → `[batch, output_dim]`.
    ///
    /// # Errors
    /// [`DigitAttentionError::Shape`] when `features` is not `[_, num_sensors, d_model]`.
    pub fn forward(&self, features: Tensor<3>) -> Result<Tensor<2>, DigitAttentionError> {
        let [batch, sensors, width] = features.dims();
        if sensors != self.num_sensors || width != self.d_model {
            return Err(DigitAttentionError::Shape {
                what: "per-sensor features",
                got: vec![batch, sensors, width],
                expected: format!("[batch, {}, {}]", self.num_sensors, self.d_model),
            });
        }
        let embedding = self.sensor_embedding.val().unsqueeze_dim::<3>(0);
        let tokens = self.attend(features + embedding);
        let pooled = if self.flatten {
            tokens.reshape([batch, sensors * width])
        } else {
            tokens.mean_dim(1).reshape([batch, width])
        };
        Ok(self.projection.forward(pooled))
    }
}

/// The whole Digit360 branch: a shared per-sensor encoder `E` and the cross-sensor
/// attention.
#[derive(Module, Debug)]
pub struct Digit360Encoder<E: Module> {
    sensor: E,
    attention: SensorAttention,
}

impl<E: Module + SensorImageEncoder> Digit360Encoder<E> {
    /// Pairs a per-sensor encoder with the attention.
    ///
    /// # Errors
    /// [`DigitAttentionError::EncoderWidth`] when their widths differ.
    pub fn new(sensor: E, attention: SensorAttention) -> Result<Self, DigitAttentionError> {
        if sensor.feature_dim() != attention.d_model() {
            return Err(DigitAttentionError::EncoderWidth {
                encoder: sensor.feature_dim(),
                d_model: attention.d_model(),
            });
        }
        Ok(Self { sensor, attention })
    }

    /// # Shapes
    /// - `images`: `[batch, num_sensors, 3, h, w]` normalised → `[batch, output_dim]`.
    ///
    /// # Errors
    /// [`DigitAttentionError::Shape`] when the sensor count is wrong.
    pub fn forward(&self, images: Tensor<5>) -> Result<Tensor<2>, DigitAttentionError> {
        let [batch, sensors, c, h, w] = images.dims();
        if sensors != self.attention.num_sensors() {
            return Err(DigitAttentionError::Shape {
                what: "Digit360 images",
                got: vec![batch, sensors, c, h, w],
                expected: format!("[batch, {}, 3, h, w]", self.attention.num_sensors()),
            });
        }
        let features = self
            .sensor
            .encode(images.reshape([batch * sensors, c, h, w]));
        let d = self.sensor.feature_dim();
        self.attention
            .forward(features.reshape([batch, sensors, d]))
    }
}

/// The Digit360 branch with the [`SmallSensorCnn`].
///
/// # Errors
/// [`DigitAttentionError`] from the attention's sizes.
pub fn small_digit360_encoder(
    cnn: &SmallSensorCnnConfig,
    attention: &SensorAttentionConfig,
    device: &Device,
) -> Result<Digit360Encoder<SmallSensorCnn>, DigitAttentionError> {
    Digit360Encoder::new(cnn.init(device), attention.init(device)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::default_device;
    use burn::tensor::{Distribution, Int};

    fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
        t.into_data().try_to_vec().expect("f32")
    }

    fn max_diff<const D: usize>(a: Tensor<D>, b: Tensor<D>) -> f32 {
        values(a)
            .iter()
            .zip(values(b))
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f32::max)
    }

    #[test]
    fn shapes() {
        let device = default_device();
        let cnn = SmallSensorCnnConfig::new(16).with_widths(vec![8, 16]);
        let attn = SensorAttentionConfig::new(16, 24);
        let encoder = small_digit360_encoder(&cnn, &attn, &device).expect("sizes fit");
        let x = Tensor::<5>::random([2, 4, 3, 24, 24], Distribution::Uniform(-1.0, 1.0), &device);
        assert_eq!(encoder.forward(x).expect("4 sensors").dims(), [2, 24]);
        let mean = SensorAttentionConfig::new(16, 8)
            .with_flatten(false)
            .with_layers(2);
        let mean = mean.init(&device).expect("sizes fit");
        let f = Tensor::<3>::random([3, 4, 16], Distribution::Normal(0.0, 1.0), &device);
        assert_eq!(mean.forward(f).expect("shape").dims(), [3, 8]);
    }

    #[test]
    fn attention_is_permutation_equivariant_before_the_sensor_embedding() {
        let device = default_device();
        device.seed(3);
        let attn = SensorAttentionConfig::new(16, 8)
            .init(&device)
            .expect("sizes fit");
        let x = Tensor::<3>::random([2, 4, 16], Distribution::Normal(0.0, 1.0), &device);
        let perm = Tensor::<1, Int>::from_ints([2, 0, 3, 1], &device);
        let permuted_after = attn.attend(x.clone()).select(1, perm.clone());
        let permuted_before = attn.attend(x.clone().select(1, perm.clone()));
        assert!(max_diff(permuted_after, permuted_before) < 1e-5);
        // With the embedding the sensors are told apart: the output changes.
        let a = attn.forward(x.clone()).expect("shape");
        let b = attn.forward(x.select(1, perm)).expect("shape");
        assert!(max_diff(a, b) > 1e-4);
    }

    /// The channels-last encoder against burn's own conv and GroupNorm layers.
    #[test]
    fn the_sensor_cnn_matches_burns_layers() {
        let device = default_device();
        device.seed(5);
        let cnn = SmallSensorCnnConfig::new(16)
            .with_widths(vec![8, 16, 16])
            .init(&device);
        let x = Tensor::<4>::random([6, 3, 18, 18], Distribution::Uniform(-1.0, 1.0), &device);
        let mut reference = x.clone();
        for (conv, norm) in cnn.convs.iter().zip(&cnn.norms) {
            reference = relu(norm.forward(conv.forward(reference)));
        }
        let [n, c, _, _] = reference.dims();
        let reference = cnn
            .projection
            .forward(reference.mean_dim(3).mean_dim(2).reshape([n, c]));
        assert!(max_diff(cnn.encode(x), reference) < 1e-4);
    }

    /// With input pooling the CNN sees the block means: pooling by hand first gives the
    /// same features.
    #[test]
    fn input_pooling_feeds_the_block_means() {
        let device = default_device();
        device.seed(6);
        let config = SmallSensorCnnConfig::new(16).with_widths(vec![8, 16]);
        let plain = config.init(&device);
        let pooled = SmallSensorCnn {
            input_pool: 4,
            ..plain.clone()
        };
        let x = Tensor::<4>::random([3, 3, 16, 16], Distribution::Uniform(-1.0, 1.0), &device);
        let by_hand = x
            .clone()
            .reshape([3 * 3 * 4, 4, 4, 4])
            .mean_dim(3)
            .mean_dim(1)
            .reshape([3, 3, 4, 4]);
        assert!(max_diff(pooled.encode(x), plain.encode(by_hand)) < 1e-6);
    }

    #[test]
    fn bad_sizes_are_named() {
        let device = default_device();
        assert_eq!(
            SensorAttentionConfig::new(10, 8).init(&device).err(),
            Some(DigitAttentionError::Heads {
                d_model: 10,
                n_heads: 4
            })
        );
        let attn = SensorAttentionConfig::new(16, 8)
            .init(&device)
            .expect("sizes fit");
        let err = attn.forward(Tensor::<3>::zeros([1, 3, 16], &device)).err();
        assert!(
            matches!(err, Some(DigitAttentionError::Shape { .. })),
            "{err:?}"
        );
        let cnn = SmallSensorCnnConfig::new(12).init(&device);
        assert_eq!(
            Digit360Encoder::new(cnn, attn).err(),
            Some(DigitAttentionError::EncoderWidth {
                encoder: 12,
                d_model: 16
            })
        );
    }
}
