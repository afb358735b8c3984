//! The per-camera image encoder of diffusion_policy's "hybrid image" policy
//! (`multi_image_obs_encoder.py` / robomimic `VisualCore`): a ResNet-18 trunk with
//! GroupNorm ([`resnet18`]), spatial-softmax keypoints instead of the global average
//! pool ([`spatial_softmax`]), then a linear layer to the feature width; images are
//! randomly cropped at training and centre-cropped at evaluation ([`crop`]). Each camera
//! (agent view, wrist view) has its own encoder; none are shared.

pub mod crop;
pub mod resnet18;
pub mod spatial_softmax;

pub use crop::{CropConfig, CropError, CropMode, CropRng};
pub use resnet18::{ResNet18, ResNet18Config};
pub use spatial_softmax::{SpatialSoftmax, SpatialSoftmaxConfig};

use burn::config::Config;
use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::tensor::{Device, Tensor};

/// Sizes of one camera's encoder.
#[derive(Config, Debug)]
pub struct CameraEncoderConfig {
    /// The trunk.
    #[config(default = "ResNet18Config::new()")]
    pub trunk: ResNet18Config,
    /// Spatial-softmax keypoints (robomimic / diffusion_policy: 32).
    #[config(default = 32)]
    pub keypoints: usize,
    /// Spatial-softmax temperature (robomimic: 1.0, fixed).
    #[config(default = 1.0)]
    pub temperature: f64,
    /// Output feature width (robomimic `VisualCore.feature_dimension`: 64).
    #[config(default = 64)]
    pub feature_dim: usize,
}

impl CameraEncoderConfig {
    /// The paper profile: torchvision's ResNet-18 widths 64/128/256/512, 32 keypoints,
    /// 64 features (diffusion_policy's defaults).
    pub fn paper() -> Self {
        Self::new()
    }

    /// A CPU profile suggestion: the same layout at a quarter of the widths
    /// (16/32/64/128, one GroupNorm group per 16 channels still), ~1/16 of the FLOPs.
    pub fn cpu() -> Self {
        Self::new().with_trunk(ResNet18Config::new().with_widths(vec![16, 32, 64, 128]))
    }

    /// Initialises the encoder.
    pub fn init(&self, device: &Device) -> CameraEncoder {
        let pool = SpatialSoftmaxConfig::new(self.trunk.out_channels())
            .with_keypoints(self.keypoints)
            .with_temperature(self.temperature);
        CameraEncoder {
            trunk: self.trunk.init(device),
            keypoints: pool.init(device),
            projection: LinearConfig::new(pool.output_dim(), self.feature_dim).init(device),
        }
    }
}

/// See [`CameraEncoderConfig`].
#[derive(Module, Debug)]
pub struct CameraEncoder {
    trunk: ResNet18,
    keypoints: SpatialSoftmax,
    projection: Linear,
}

impl CameraEncoder {
    /// The spatial-softmax keypoints, before the linear layer.
    ///
    /// # Shapes
    /// - `images`: `[n, 3, h, w]` (normalised, see [`crop`]) → `[n, 2K]`.
    pub fn keypoints(&self, images: Tensor<4>) -> Tensor<2> {
        let features = self
            .trunk
            .forward_channels_last(crate::conv2d::to_channels_last(images));
        self.keypoints.forward_channels_last(features)
    }

    /// # Shapes
    /// - `images`: `[n, 3, h, w]` (normalised, see [`crop`]) → `[n, feature_dim]`.
    pub fn forward(&self, images: Tensor<4>) -> Tensor<2> {
        self.projection.forward(self.keypoints(images))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::default_device;
    use burn::tensor::Distribution;

    #[test]
    fn camera_encoder_shapes() {
        let device = default_device();
        let config = CameraEncoderConfig::new()
            .with_trunk(
                ResNet18Config::new()
                    .with_widths(vec![16, 16, 32, 32])
                    .with_blocks(vec![1, 1, 1, 1]),
            )
            .with_keypoints(8)
            .with_feature_dim(20);
        let encoder = config.init(&device);
        let x = Tensor::<4>::random([3, 3, 36, 64], Distribution::Uniform(-1.0, 1.0), &device);
        let kp = encoder.keypoints(x.clone());
        assert_eq!(kp.dims(), [3, 16]);
        let kp: Vec<f32> = kp.into_data().try_to_vec().expect("f32");
        assert!(
            kp.iter().all(|v| v.is_finite() && v.abs() <= 1.0 + 1e-5),
            "keypoints in [-1, 1]"
        );
        assert_eq!(encoder.forward(x).dims(), [3, 20]);
        assert_eq!(CameraEncoderConfig::cpu().trunk.out_channels(), 128);
    }
}
