//! Spatial-softmax keypoints (Levine et al. 2016; robomimic's `SpatialSoftmax`, which
//! diffusion_policy's hybrid image encoder uses in place of the global average pool).
//!
//! A 1×1 conv maps the feature map to K keypoint maps; each map is softmaxed over its
//! H×W cells (divided by a temperature) and the expected image coordinates are taken,
//! with x along the width and y along the height, both in [-1, 1] (robomimic's
//! `meshgrid(linspace(-1, 1, W), linspace(-1, 1, H))`). The output is `[B, 2K]`,
//! interleaved `x₀, y₀, x₁, y₁, …` as robomimic flattens its `[B, K, 2]`.

use burn::config::Config;
use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::tensor::activation::softmax;
use burn::tensor::{Device, Tensor, TensorData};

use crate::conv2d::{conv2d, to_channels_first, to_channels_last};

/// Sizes of the spatial softmax.
#[derive(Config, Debug)]
pub struct SpatialSoftmaxConfig {
    /// Channels of the incoming feature map.
    pub channels: usize,
    /// Keypoints K (diffusion_policy / robomimic: 32).
    #[config(default = 32)]
    pub keypoints: usize,
    /// Softmax temperature (robomimic: 1.0, not learned).
    #[config(default = 1.0)]
    pub temperature: f64,
}

/// See [`SpatialSoftmaxConfig`].
#[derive(Module, Debug)]
pub struct SpatialSoftmax {
    keypoint_conv: Conv2d,
    keypoints: usize,
    temperature: f64,
}

impl SpatialSoftmaxConfig {
    /// Width of the output, 2K.
    pub fn output_dim(&self) -> usize {
        2 * self.keypoints
    }

    /// Initialises the layer.
    pub fn init(&self, device: &Device) -> SpatialSoftmax {
        SpatialSoftmax {
            keypoint_conv: Conv2dConfig::new([self.channels, self.keypoints], [1, 1]).init(device),
            keypoints: self.keypoints,
            temperature: self.temperature,
        }
    }
}

/// `n` points evenly spaced over [-1, 1] (a single point sits at 0).
fn linspace(n: usize) -> Vec<f32> {
    if n <= 1 {
        return vec![0.0; n];
    }
    (0..n)
        .map(|i| -1.0 + 2.0 * i as f32 / (n - 1) as f32)
        .collect()
}

/// The softmax-expected `(x, y)` of each of the `K` maps, in [-1, 1].
///
/// # Shapes
/// - `maps`: `[batch, K, h, w]` → `[batch, 2K]` (interleaved x, y per keypoint).
pub fn expected_keypoints(maps: Tensor<4>, temperature: f64) -> Tensor<2> {
    let [batch, k, h, w] = maps.dims();
    let device = maps.device();
    let attention = softmax(maps.reshape([batch * k, h * w]).div_scalar(temperature), 1);
    // Row-major cells: cell (r, c) has x = lin_w[c], y = lin_h[r].
    let (lin_w, lin_h) = (linspace(w), linspace(h));
    let pos: Vec<f32> = (0..h * w)
        .flat_map(|i| [lin_w[i % w], lin_h[i / w]])
        .collect();
    let pos = Tensor::<2>::from_data(TensorData::new(pos, [h * w, 2]), &device);
    // [B·K, h·w] × [h·w, 2] → [B·K, 2] → [B, 2K].
    attention.matmul(pos).reshape([batch, 2 * k])
}

impl SpatialSoftmax {
    /// Keypoints K.
    pub fn keypoints(&self) -> usize {
        self.keypoints
    }

    /// # Shapes
    /// - `features`: `[batch, channels, h, w]` → `[batch, 2K]`.
    pub fn forward(&self, features: Tensor<4>) -> Tensor<2> {
        self.forward_channels_last(to_channels_last(features))
    }

    /// # Shapes
    /// - `features`: `[batch, h, w, channels]` → `[batch, 2K]`.
    pub fn forward_channels_last(&self, features: Tensor<4>) -> Tensor<2> {
        let maps = to_channels_first(conv2d(&self.keypoint_conv, features));
        expected_keypoints(maps, self.temperature)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::default_device;
    use burn::tensor::Distribution;

    fn values(t: Tensor<2>) -> Vec<f32> {
        t.into_data().try_to_vec().expect("f32")
    }

    #[test]
    fn shapes() {
        let device = default_device();
        let layer = SpatialSoftmaxConfig::new(24)
            .with_keypoints(5)
            .init(&device);
        let x = Tensor::<4>::random([3, 24, 4, 6], Distribution::Normal(0.0, 1.0), &device);
        assert_eq!(layer.forward(x).dims(), [3, 10]);
        assert_eq!(SpatialSoftmaxConfig::new(512).output_dim(), 64);
    }

    #[test]
    fn a_peaked_map_gives_its_argmax_location() {
        let device = default_device();
        let (h, w) = (5, 7);
        // Keypoint 0 peaks at row 1, column 5; keypoint 1 at row 4, column 0.
        let mut data = vec![0.0f32; 2 * h * w];
        data[w + 5] = 60.0;
        data[h * w + 4 * w] = 60.0;
        let maps = Tensor::<4>::from_data(TensorData::new(data, [1, 2, h, w]), &device);
        let got = values(expected_keypoints(maps, 1.0));
        let expected = [-1.0 + 2.0 * 5.0 / 6.0, -1.0 + 2.0 * 1.0 / 4.0, -1.0, 1.0];
        for (g, e) in got.iter().zip(expected) {
            assert!((g - e).abs() < 1e-4, "{got:?} vs {expected:?}");
        }
    }

    #[test]
    fn a_flat_map_gives_the_centre() {
        let device = default_device();
        let maps = Tensor::<4>::zeros([2, 3, 4, 9], &device);
        assert!(
            values(expected_keypoints(maps, 1.0))
                .iter()
                .all(|v| v.abs() < 1e-5)
        );
    }
}
