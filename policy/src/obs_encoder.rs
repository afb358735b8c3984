//! The observation encoder: per time step, the cameras' features, an optional tactile
//! feature, the optional object features and the state x_t are concatenated, and the T_o = 2 steps are concatenated
//! into the U-Net's global condition (paper Sec. III.D; diffusion_policy's
//! `DiffusionUnetHybridImagePolicy`, `global_cond = obs_features.reshape(B, -1)`).
//!
//! Per step the layout is `[camera 0 (agent view) | camera 1 (wrist view) | tactile |
//! object | state]`, steps oldest first. The object-state track has no cameras
//! (`num_cameras = 0`) and takes the task's object features instead (diffusion_policy's
//! low-dim object keys, already normalised by the caller). The tactile branch is a plain input: the caller runs
//! whichever tactile encoder the method uses (the array ResNet1D, the Digit360
//! attention of [`crate::digit_attention`], …) and passes its `[B, T_o, D_t]` output, so
//! visuomotor (no tactile) vs visuotactile is `tactile_dim: None` vs `Some(D_t)`. The
//! state goes in as given (already normalised by the caller), as in diffusion_policy's
//! low-dim keys.

use burn::config::Config;
use burn::module::Module;
use burn::tensor::{Device, Tensor};

use crate::vision::{CameraEncoder, CameraEncoderConfig};

/// Observation horizon T_o (paper Table, all tasks: 2).
pub const OBS_HORIZON: usize = 2;

/// Why observations could not be encoded.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum ObsEncoderError {
    /// Not one image tensor per camera.
    #[error("observation encoder: {got} camera inputs, expected {expected}")]
    CameraCount {
        /// Cameras configured.
        expected: usize,
        /// Image tensors given.
        got: usize,
    },
    /// Tactile features given to a visuomotor encoder.
    #[error(
        "observation encoder: tactile features given, but the encoder is visuomotor (tactile_dim = None)"
    )]
    UnexpectedTactile,
    /// A visuotactile encoder without tactile features.
    #[error(
        "observation encoder: tactile features ([batch, T_o, {dim}]) missing for a visuotactile encoder"
    )]
    MissingTactile {
        /// The configured tactile width.
        dim: usize,
    },
    /// Object features given to an encoder without them.
    #[error(
        "observation encoder: object features given, but the encoder takes none (object_dim = 0)"
    )]
    UnexpectedObjectState,
    /// An object-state encoder without object features.
    #[error(
        "observation encoder: object features ([batch, T_o, {dim}]) missing for an object-state encoder"
    )]
    MissingObjectState {
        /// The configured object width.
        dim: usize,
    },
    /// An input has the wrong shape.
    #[error("observation encoder: {what} has shape {got:?}, expected {expected:?}")]
    Shape {
        /// Which input.
        what: String,
        /// The shape given.
        got: Vec<usize>,
        /// The shape wanted (0 = any).
        expected: Vec<usize>,
    },
}

/// Sizes of the observation encoder.
#[derive(Config, Debug)]
pub struct ObsEncoderConfig {
    /// Width of the state x_t (paper: 27 in simulation, 23 on the real robot).
    pub state_dim: usize,
    /// Each camera's encoder (one encoder per camera, not shared).
    #[config(default = "CameraEncoderConfig::new()")]
    pub camera: CameraEncoderConfig,
    /// Cameras (agent view, wrist view: 2).
    #[config(default = 2)]
    pub num_cameras: usize,
    /// Width of the tactile feature per step; `None` for a visuomotor encoder.
    #[config(default = "None")]
    pub tactile_dim: Option<usize>,
    /// Observation horizon T_o.
    #[config(default = 2)]
    pub obs_horizon: usize,
    /// Width of the object features per step (0: none; the object-state track's input).
    #[config(default = 0)]
    pub object_dim: usize,
}

impl ObsEncoderConfig {
    /// Whether the encoder takes tactile features.
    pub fn is_visuotactile(&self) -> bool {
        self.tactile_dim.is_some()
    }

    /// Width of one step's features: cameras + tactile + object + state.
    pub fn step_dim(&self) -> usize {
        self.num_cameras * self.camera.feature_dim
            + self.tactile_dim.unwrap_or(0)
            + self.object_dim
            + self.state_dim
    }

    /// Width of the global condition, `T_o · step_dim` (the U-Net's `global_cond_dim`).
    pub fn output_dim(&self) -> usize {
        self.obs_horizon * self.step_dim()
    }

    /// Initialises the encoder.
    pub fn init(&self, device: &Device) -> ObsEncoder {
        ObsEncoder {
            cameras: (0..self.num_cameras)
                .map(|_| self.camera.init(device))
                .collect(),
            state_dim: self.state_dim,
            tactile_dim: self.tactile_dim,
            object_dim: self.object_dim,
            obs_horizon: self.obs_horizon,
            feature_dim: self.camera.feature_dim,
        }
    }
}

/// One batch of observation histories O_t.
#[derive(Debug, Clone)]
pub struct ObsInput {
    /// Per camera, `[batch, T_o, 3, h, w]` normalised images (see [`crate::vision::crop`]).
    pub images: Vec<Tensor<5>>,
    /// `[batch, T_o, tactile_dim]` encoded tactile features, for a visuotactile encoder.
    pub tactile: Option<Tensor<3>>,
    /// `[batch, T_o, object_dim]` object features, for an encoder with `object_dim > 0`.
    pub object_state: Option<Tensor<3>>,
    /// `[batch, T_o, state_dim]` states.
    pub state: Tensor<3>,
}

/// See [`ObsEncoderConfig`].
#[derive(Module, Debug)]
pub struct ObsEncoder {
    cameras: Vec<CameraEncoder>,
    state_dim: usize,
    tactile_dim: Option<usize>,
    object_dim: usize,
    obs_horizon: usize,
    feature_dim: usize,
}

fn check<const D: usize>(
    what: String,
    t: &Tensor<D>,
    expected: &[usize],
) -> Result<(), ObsEncoderError> {
    let got = t.dims().to_vec();
    let fits = got.iter().zip(expected).all(|(&g, &e)| e == 0 || g == e);
    if fits {
        Ok(())
    } else {
        Err(ObsEncoderError::Shape {
            what,
            got,
            expected: expected.to_vec(),
        })
    }
}

impl ObsEncoder {
    /// Width of the global condition, `T_o · step width`.
    pub fn output_dim(&self) -> usize {
        let step = self.cameras.len() * self.feature_dim
            + self.tactile_dim.unwrap_or(0)
            + self.object_dim
            + self.state_dim;
        self.obs_horizon * step
    }

    /// Per-step features before the time steps are concatenated.
    ///
    /// # Shapes
    /// - see [`ObsInput`] → `[batch, T_o, step_dim]`.
    ///
    /// # Errors
    /// [`ObsEncoderError`] naming the input whose count or shape is wrong.
    pub fn step_features(&self, input: ObsInput) -> Result<Tensor<3>, ObsEncoderError> {
        let [batch, _, _] = input.state.dims();
        let t_o = self.obs_horizon;
        check("state".into(), &input.state, &[batch, t_o, self.state_dim])?;
        if input.images.len() != self.cameras.len() {
            return Err(ObsEncoderError::CameraCount {
                expected: self.cameras.len(),
                got: input.images.len(),
            });
        }
        let mut parts = Vec::with_capacity(self.cameras.len() + 2);
        for (i, (encoder, images)) in self.cameras.iter().zip(input.images).enumerate() {
            check(
                format!("camera {i} images"),
                &images,
                &[batch, t_o, 3, 0, 0],
            )?;
            let [_, _, c, h, w] = images.dims();
            let features = encoder.forward(images.reshape([batch * t_o, c, h, w]));
            parts.push(features.reshape([batch, t_o, self.feature_dim]));
        }
        match (self.tactile_dim, input.tactile) {
            (None, Some(_)) => return Err(ObsEncoderError::UnexpectedTactile),
            (Some(dim), None) => return Err(ObsEncoderError::MissingTactile { dim }),
            (Some(dim), Some(tactile)) => {
                check("tactile features".into(), &tactile, &[batch, t_o, dim])?;
                parts.push(tactile);
            }
            (None, None) => {}
        }
        match (self.object_dim, input.object_state) {
            (0, None) => {}
            (0, Some(_)) => return Err(ObsEncoderError::UnexpectedObjectState),
            (dim, None) => return Err(ObsEncoderError::MissingObjectState { dim }),
            (dim, Some(object)) => {
                check("object features".into(), &object, &[batch, t_o, dim])?;
                parts.push(object);
            }
        }
        parts.push(input.state);
        Ok(Tensor::cat(parts, 2))
    }

    /// The global condition.
    ///
    /// # Shapes
    /// - see [`ObsInput`] → `[batch, output_dim]` (steps oldest first).
    ///
    /// # Errors
    /// [`ObsEncoderError`] naming the input whose count or shape is wrong.
    pub fn forward(&self, input: ObsInput) -> Result<Tensor<2>, ObsEncoderError> {
        let steps = self.step_features(input)?;
        let [batch, t_o, d] = steps.dims();
        Ok(steps.reshape([batch, t_o * d]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::default_device;
    use crate::vision::ResNet18Config;
    use burn::tensor::Distribution;

    fn tiny(tactile_dim: Option<usize>) -> ObsEncoderConfig {
        let camera = CameraEncoderConfig::new()
            .with_trunk(
                ResNet18Config::new()
                    .with_widths(vec![16, 16, 16, 16])
                    .with_blocks(vec![1, 1, 1, 1]),
            )
            .with_keypoints(4)
            .with_feature_dim(8);
        ObsEncoderConfig::new(5)
            .with_camera(camera)
            .with_tactile_dim(tactile_dim)
    }

    fn input(batch: usize, cameras: usize, tactile: Option<usize>, device: &Device) -> ObsInput {
        let image = || {
            Tensor::<5>::random(
                [batch, 2, 3, 32, 40],
                Distribution::Uniform(-1.0, 1.0),
                device,
            )
        };
        ObsInput {
            images: (0..cameras).map(|_| image()).collect(),
            tactile: tactile.map(|d| {
                Tensor::<3>::random([batch, 2, d], Distribution::Normal(0.0, 1.0), device)
            }),
            object_state: None,
            state: Tensor::<3>::random([batch, 2, 5], Distribution::Normal(0.0, 1.0), device),
        }
    }

    #[test]
    fn an_object_state_encoder_without_cameras_lays_out_object_then_state() {
        let device = default_device();
        let config = ObsEncoderConfig::new(5)
            .with_num_cameras(0)
            .with_object_dim(4);
        assert_eq!(config.output_dim(), 2 * (4 + 5));
        let encoder = config.init(&device);
        let mut obs = input(2, 0, None, &device);
        assert_eq!(
            encoder.forward(obs.clone()).err(),
            Some(ObsEncoderError::MissingObjectState { dim: 4 })
        );
        let object = Tensor::<3>::random([2, 2, 4], Distribution::Normal(0.0, 1.0), &device);
        obs.object_state = Some(object.clone());
        let cond = encoder.forward(obs.clone()).expect("fits");
        assert_eq!(cond.dims(), [2, encoder.output_dim()]);
        for t in 0..2 {
            let got_obj = cond.clone().narrow(1, t * 9, 4);
            let got_state = cond.clone().narrow(1, t * 9 + 4, 5);
            let want_obj = object.clone().narrow(1, t, 1).reshape([2, 4]);
            let want_state = obs.state.clone().narrow(1, t, 1).reshape([2, 5]);
            assert_eq!(got_obj.into_data(), want_obj.into_data());
            assert_eq!(got_state.into_data(), want_state.into_data());
        }
        let vm = tiny(None).init(&device);
        let mut extra = input(1, 2, None, &device);
        extra.object_state = Some(Tensor::<3>::zeros([1, 2, 4], &device));
        assert_eq!(
            vm.forward(extra).err(),
            Some(ObsEncoderError::UnexpectedObjectState)
        );
    }

    #[test]
    fn output_dim_matches_for_both_modalities() {
        let device = default_device();
        for tactile in [None, Some(6)] {
            let config = tiny(tactile);
            let encoder = config.init(&device);
            let cond = encoder
                .forward(input(3, 2, tactile, &device))
                .expect("fits");
            assert_eq!(cond.dims(), [3, config.output_dim()]);
            assert_eq!(encoder.output_dim(), config.output_dim());
            assert_eq!(config.is_visuotactile(), tactile.is_some());
        }
        assert_eq!(tiny(None).output_dim(), 2 * (2 * 8 + 5));
        assert_eq!(tiny(Some(6)).output_dim(), 2 * (2 * 8 + 6 + 5));
        // The paper profile, simulation, visuotactile with a 64-wide tactile feature.
        let paper = ObsEncoderConfig::new(27).with_tactile_dim(Some(64));
        assert_eq!(paper.output_dim(), 2 * (2 * 64 + 64 + 27));
    }

    #[test]
    fn tactile_and_state_land_verbatim_at_their_offsets() {
        let device = default_device();
        let encoder = tiny(Some(6)).init(&device);
        let obs = input(2, 2, Some(6), &device);
        let (tactile, state) = (obs.tactile.clone().expect("some"), obs.state.clone());
        let cond = encoder.forward(obs).expect("fits");
        let step = 2 * 8 + 6 + 5;
        for t in 0..2 {
            let got_tac = cond.clone().narrow(1, t * step + 16, 6);
            let got_state = cond.clone().narrow(1, t * step + 22, 5);
            let want_tac = tactile.clone().narrow(1, t, 1).reshape([2, 6]);
            let want_state = state.clone().narrow(1, t, 1).reshape([2, 5]);
            assert_eq!(got_tac.into_data(), want_tac.into_data());
            assert_eq!(got_state.into_data(), want_state.into_data());
        }
    }

    #[test]
    fn bad_input_is_named() {
        let device = default_device();
        let vm = tiny(None).init(&device);
        let vt = tiny(Some(6)).init(&device);
        assert_eq!(
            vm.forward(input(1, 2, Some(6), &device)).err(),
            Some(ObsEncoderError::UnexpectedTactile)
        );
        assert_eq!(
            vt.forward(input(1, 2, None, &device)).err(),
            Some(ObsEncoderError::MissingTactile { dim: 6 })
        );
        assert_eq!(
            vm.forward(input(1, 1, None, &device)).err(),
            Some(ObsEncoderError::CameraCount {
                expected: 2,
                got: 1
            })
        );
        let mut wrong = input(1, 2, None, &device);
        wrong.state = Tensor::<3>::zeros([1, 3, 5], &device);
        assert!(matches!(
            vm.forward(wrong).err(),
            Some(ObsEncoderError::Shape { .. })
        ));
    }

    #[test]
    fn gradients_reach_the_cameras_and_a_fixed_batch_is_fitted() {
        use burn::optim::{AdamWConfig, GradientsParams};
        let device = default_device().autodiff();
        device.seed(1);
        let mut encoder = tiny(None).init(&device);
        let obs = input(2, 2, None, &device);
        // Targets for the two cameras' features (the state passes through unchanged).
        let target = Tensor::<3>::random([2, 2, 16], Distribution::Normal(0.0, 1.0), &device);
        let mut optim = AdamWConfig::new().init();
        let mut losses = Vec::new();
        for _ in 0..30 {
            let features = encoder.step_features(obs.clone()).expect("fits");
            let loss = (features.narrow(2, 0, 16) - target.clone())
                .powf_scalar(2.0)
                .mean();
            losses.push(loss.clone().into_scalar::<f32>());
            let grads = GradientsParams::from_grads(loss.backward(), &encoder);
            encoder = optim.step(1e-2, encoder, grads);
        }
        let (first, last) = (losses[0], losses[losses.len() - 1]);
        assert!(last.is_finite() && last < 0.5 * first, "{losses:?}");
    }
}
