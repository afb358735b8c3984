//! From a training [`Profile`] and the shapes of a dataset ([`DataSpec`]) to the model
//! configuration of a method ([`MethodModel`]): one place decides every width, so CGP and
//! the two baselines get the same observation encoders and U-Net at any profile.
//!
//! The whole [`RunConfig`] (method, profile, data shapes, model) is saved as the
//! checkpoint's config and compared field by field when a checkpoint is opened, so a
//! checkpoint of another method, profile or robot is refused by name.

use serde::{Deserialize, Serialize};

use super::Method;
use super::cgp::{CgpConfig, CgpConfigError};
use super::denoiser::DenoiserConfig;
use crate::digit_attention::{SensorAttentionConfig, SmallSensorCnnConfig};
use crate::mapping::MappingConfig;
use crate::obs_encoder::ObsEncoderConfig;
use crate::profile::Profile;
use crate::tactile_encoder::TactileEncoderConfig;
use crate::unet::ConditionalUnet1dConfig;
use crate::vae::array::ArrayVaeConfig;
use crate::vae::image::ImageVaeConfig;
use crate::vision::{CameraEncoderConfig, ResNet18Config};

/// GroupNorm groups of the tactile networks (diffusion_policy's U-Net uses 8).
const TACTILE_GROUPS: usize = 8;

/// The tactile modality of a dataset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TactileSpec {
    /// `taxels × 3` forces (DG-5F: 748 × 3).
    Array {
        /// Taxels.
        taxels: usize,
    },
    /// `sensors × size × size × 3` images (Allegro: 4 Digit360s, 72 px).
    Digit {
        /// Sensors.
        sensors: usize,
        /// Image side, px.
        size: usize,
    },
}

/// The shapes a model is built for, read from a dataset.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct DataSpec {
    /// Width of the state x (7 + n_h).
    pub state_dim: usize,
    /// Width of the target a (9 + n_h).
    pub action_dim: usize,
    /// Hand joints n_h.
    pub n_hand: usize,
    /// The tactile modality (`None` for a visuomotor model or a dataset without tactile).
    pub tactile: Option<TactileSpec>,
    /// Camera keys, in order.
    pub cameras: Vec<String>,
    /// Camera image `[height, width]` as stored (unused without cameras).
    pub image_size: [usize; 2],
    /// Width of the task's object features, for the object-state track (`None`: not
    /// observed).
    #[serde(default)]
    pub object_state: Option<usize>,
}

/// A profile and data spec that do not give a model, named.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{field}: {reason}")]
pub struct BuildError {
    /// The profile or data field at fault.
    pub field: String,
    /// What is wrong.
    pub reason: String,
}

impl From<CgpConfigError> for BuildError {
    fn from(e: CgpConfigError) -> Self {
        Self {
            field: "cgp".into(),
            reason: e.0,
        }
    }
}

/// The configuration of the networks of one method.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MethodModel {
    /// CGP: denoiser over Y = [x, h], tactile VAE, mapping.
    Cgp(CgpConfig),
    /// A diffusion-policy baseline: denoiser over a.
    Diffusion(DenoiserConfig),
}

impl MethodModel {
    /// The trajectory generator's config.
    pub fn denoiser(&self) -> &DenoiserConfig {
        match self {
            Self::Cgp(c) => &c.denoiser,
            Self::Diffusion(d) => d,
        }
    }
}

/// Everything a run is: saved as the checkpoint config.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunConfig {
    /// The method.
    pub method: Method,
    /// The training profile, in full.
    pub profile: Profile,
    /// The data shapes.
    pub data: DataSpec,
    /// The networks.
    pub model: MethodModel,
}

impl RunConfig {
    /// Builds the model of `method` for `data` at `profile`.
    ///
    /// # Errors
    /// [`BuildError`] naming the profile or data field that does not fit.
    pub fn new(method: Method, profile: &Profile, data: &DataSpec) -> Result<Self, BuildError> {
        let model = match method {
            Method::Cgp => MethodModel::Cgp(cgp_config(profile, data)?),
            Method::DpVt | Method::DpVm => {
                let width = method.trajectory_width(data.n_hand, 0);
                MethodModel::Diffusion(denoiser_config(
                    profile,
                    data,
                    width,
                    method.uses_tactile(),
                )?)
            }
        };
        Ok(Self {
            method,
            profile: profile.clone(),
            data: data.clone(),
            model,
        })
    }

    /// The crop `[height, width]` the camera encoders see (after downsampling).
    pub fn crop_size(&self) -> [usize; 2] {
        self.profile.vision.crop_size
    }

    /// The camera downsampling factor (≥ 1).
    pub fn downsample(&self) -> usize {
        self.profile.vision.downsample.max(1)
    }
}

fn fail<T>(field: &str, reason: String) -> Result<T, BuildError> {
    Err(BuildError {
        field: field.to_owned(),
        reason,
    })
}

fn check_data(profile: &Profile, data: &DataSpec) -> Result<(), BuildError> {
    if data.state_dim != 7 + data.n_hand || data.action_dim != 9 + data.n_hand {
        return fail(
            "data.state",
            format!(
                "state {} / target {} wide do not fit 7 + n_h / 9 + n_h",
                data.state_dim, data.action_dim
            ),
        );
    }
    if data.cameras.is_empty() && data.object_state.is_none() {
        return fail(
            "data.cameras",
            "no camera images and no object features: the policy would observe nothing but \
             its own state"
                .into(),
        );
    }
    if data.object_state == Some(0) {
        return fail("data.object_state", "0 object features".into());
    }
    if data.cameras.is_empty() {
        return Ok(());
    }
    let v = &profile.vision;
    let d = v.downsample.max(1);
    let [h, w] = data.image_size;
    if v.crop_size[0] * d > h || v.crop_size[1] * d > w {
        return fail(
            "vision.crop_size",
            format!(
                "crop {:?} after downsampling by {d} does not fit the dataset's {h} × {w} images",
                v.crop_size
            ),
        );
    }
    Ok(())
}

fn need_tactile(data: &DataSpec) -> Result<TactileSpec, BuildError> {
    data.tactile.ok_or_else(|| BuildError {
        field: "data.tactile".into(),
        reason: "this method needs tactile observations and the dataset has none".into(),
    })
}

fn array_encoder(widths: &[usize], out_dim: usize) -> TactileEncoderConfig {
    TactileEncoderConfig::new(out_dim)
        .with_resnet_stem_channels(widths.first().copied().unwrap_or(16))
        .with_resnet_channels(widths.to_vec())
        .with_groups(TACTILE_GROUPS)
}

fn validated(field: &str, c: TactileEncoderConfig) -> Result<TactileEncoderConfig, BuildError> {
    c.validate().map_err(|e| BuildError {
        field: field.to_owned(),
        reason: e.to_string(),
    })?;
    Ok(c)
}

/// The shared trajectory generator for a trajectory `width` wide.
fn denoiser_config(
    profile: &Profile,
    data: &DataSpec,
    width: usize,
    tactile: bool,
) -> Result<DenoiserConfig, BuildError> {
    check_data(profile, data)?;
    let v = &profile.vision;
    let camera = CameraEncoderConfig::new()
        .with_trunk(
            ResNet18Config::new()
                .with_widths(v.widths.clone())
                .with_blocks(v.blocks_per_stage.clone()),
        )
        .with_keypoints(v.num_keypoints);
    let obs = ObsEncoderConfig::new(data.state_dim)
        .with_camera(camera)
        .with_num_cameras(data.cameras.len())
        .with_object_dim(data.object_state.unwrap_or(0))
        .with_obs_horizon(profile.horizon.n_obs_steps);
    let u = &profile.unet;
    let unet = ConditionalUnet1dConfig::new(width, 0)
        .with_step_embed_dim(u.step_embed_dim)
        .with_down_dims(u.down_dims.clone())
        .with_kernel_size(u.kernel_size)
        .with_groups(u.n_groups);
    let mut c = DenoiserConfig::new(obs, unet).with_horizon(profile.horizon.horizon);
    if tactile {
        let t = &profile.tactile_encoder;
        match need_tactile(data)? {
            TactileSpec::Array { taxels } => {
                let enc = array_encoder(&t.widths, t.feature_dim).with_num_taxels(taxels);
                c = c.with_array_tactile(Some(validated("tactile_encoder", enc)?));
            }
            TactileSpec::Digit { sensors, size } => {
                if size % t.downsample.max(1) != 0 {
                    return Err(BuildError {
                        field: "tactile_encoder.downsample".into(),
                        reason: format!(
                            "{} does not divide the Digit360 image side {size}",
                            t.downsample
                        ),
                    });
                }
                c = c
                    .with_digit_cnn(Some(
                        SmallSensorCnnConfig::new(t.feature_dim)
                            .with_widths(t.widths.clone())
                            .with_input_pool(t.downsample),
                    ))
                    .with_digit_attention(Some(
                        SensorAttentionConfig::new(t.feature_dim, sensors * t.feature_dim)
                            .with_num_sensors(sensors)
                            .with_n_heads(t.attention_heads),
                    ));
            }
        }
    }
    Ok(c.consistent())
}

fn cgp_config(profile: &Profile, data: &DataSpec) -> Result<CgpConfig, BuildError> {
    if profile.horizon.n_obs_steps < 2 {
        return Err(BuildError {
            field: "horizon.n_obs_steps".into(),
            reason: format!(
                "is {}; CGP needs T_o ≥ 2: its window row T_o − 2 is the re-predicted x_t of \
                 every plan",
                profile.horizon.n_obs_steps
            ),
        });
    }
    let m = &profile.mapping;
    let (array_vae, image_vae, mapping, latent) = match need_tactile(data)? {
        TactileSpec::Array { taxels } => {
            let p = &profile.tactile_array_vae;
            let mut rev = p.widths.clone();
            rev.reverse();
            let vae = ArrayVaeConfig::new()
                .with_num_taxels(taxels)
                .with_latent_dim(p.latent_dim)
                .with_kl_weight(p.kl_weight)
                .with_stem_channels(p.widths.first().copied().unwrap_or(16))
                .with_encoder_channels(p.widths.clone())
                .with_decoder_channels(rev)
                .with_groups(TACTILE_GROUPS);
            vae.validate().map_err(|e| BuildError {
                field: "tactile_array_vae".into(),
                reason: e.to_string(),
            })?;
            let enc = array_encoder(&m.encoder_widths, m.feature_dim).with_num_taxels(taxels);
            let mapping = MappingConfig::new(data.n_hand)
                .with_array_encoder(Some(validated("mapping.encoder_widths", enc)?));
            (Some(vae), None, mapping, p.latent_dim)
        }
        TactileSpec::Digit { sensors, size } => {
            let p = &profile.digit_vae;
            let mut rev = p.widths.clone();
            rev.reverse();
            let vae = ImageVaeConfig::new()
                .with_num_sensors(sensors)
                .with_image_size(size)
                .with_input_pool(p.downsample)
                .with_latent_per_sensor(p.latent_dim)
                .with_kl_weight(p.kl_weight)
                .with_stem_channels(p.widths.first().copied().unwrap_or(16))
                .with_encoder_channels(p.widths.clone())
                .with_decoder_channels(rev)
                .with_groups(TACTILE_GROUPS);
            vae.validate().map_err(|e| BuildError {
                field: "digit_vae".into(),
                reason: e.to_string(),
            })?;
            let latent = sensors * p.latent_dim;
            let mapping = MappingConfig::new(data.n_hand)
                .with_array_encoder(None)
                .with_latent_dim(latent);
            (None, Some(vae), mapping, latent)
        }
    };
    let mapping = mapping.with_hidden(m.mlp_widths.clone());
    let width = Method::Cgp.trajectory_width(data.n_hand, latent);
    let config = CgpConfig::new(
        data.n_hand,
        denoiser_config(profile, data, width, true)?,
        mapping,
    )
    .with_array_vae(array_vae)
    .with_image_vae(image_vae);
    config.validate()?;
    Ok(config)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dg5f() -> DataSpec {
        DataSpec {
            state_dim: 27,
            action_dim: 29,
            n_hand: 20,
            tactile: Some(TactileSpec::Array { taxels: 748 }),
            cameras: vec![
                cgp_data::AGENTVIEW_IMAGE.into(),
                cgp_data::WRISTVIEW_IMAGE.into(),
            ],
            image_size: [90, 160],
            object_state: None,
        }
    }

    #[test]
    fn every_method_builds_at_both_profiles_with_the_same_encoders_and_unet() {
        for name in ["cpu", "paper"] {
            let mut profile = Profile::builtin(name).expect("profile");
            profile.vision.image_size = [90, 160];
            profile.vision.downsample = 1;
            profile.vision.crop_size = [80, 144];
            let data = dg5f();
            let cgp = RunConfig::new(Method::Cgp, &profile, &data).expect("cgp");
            let vt = RunConfig::new(Method::DpVt, &profile, &data).expect("dp-vt");
            let vm = RunConfig::new(Method::DpVm, &profile, &data).expect("dp-vm");
            let (c, t, m) = (
                cgp.model.denoiser(),
                vt.model.denoiser(),
                vm.model.denoiser(),
            );
            assert_eq!(c.unet.input_dim, 7 + 20 + 32);
            assert_eq!(t.unet.input_dim, 29);
            assert_eq!(c.unet.down_dims, t.unet.down_dims);
            assert_eq!(c.obs.camera.trunk.widths, m.obs.camera.trunk.widths);
            assert_eq!(c.obs.tactile_dim, t.obs.tactile_dim);
            assert_eq!(m.obs.tactile_dim, None);
            assert!(m.unet.global_cond_dim < t.unet.global_cond_dim);
        }
    }

    #[test]
    fn a_crop_larger_than_the_images_is_named() {
        let profile = Profile::builtin("paper").expect("profile");
        let err = RunConfig::new(Method::DpVm, &profile, &dg5f()).expect_err("too big");
        assert_eq!(err.field, "vision.crop_size", "{err}");
        let mut data = dg5f();
        data.state_dim = 26;
        let cpu = Profile::builtin("cpu").expect("profile");
        let err = RunConfig::new(Method::Cgp, &cpu, &data).expect_err("bad state");
        assert_eq!(err.field, "data.state", "{err}");
    }

    #[test]
    fn digit_datasets_get_an_image_vae_and_a_latent_mapping() {
        let profile = Profile::builtin("cpu").expect("profile");
        let mut data = dg5f();
        data.n_hand = 16;
        data.state_dim = 23;
        data.action_dim = 25;
        data.tactile = Some(TactileSpec::Digit {
            sensors: 4,
            size: 72,
        });
        let run = RunConfig::new(Method::Cgp, &profile, &data).expect("cgp");
        let MethodModel::Cgp(c) = &run.model else {
            panic!("cgp builds a Cgp model")
        };
        assert!(c.image_vae.is_some() && c.mapping.array_encoder.is_none());
        assert_eq!(c.denoiser.unet.input_dim, 7 + 16 + 80);
        let vt = RunConfig::new(Method::DpVt, &profile, &data).expect("dp-vt");
        assert!(vt.model.denoiser().digit_attention.is_some());
    }
}
