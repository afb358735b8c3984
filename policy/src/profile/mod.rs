//! Training profiles: every size the models and the trainer need, in one serde struct read
//! from TOML (`policy/profiles/paper.toml`, `policy/profiles/cpu.toml`, or a user file).
//! Unknown and missing fields are errors that name the field; [`Profile::validate`] checks
//! the sizes fit together and names the field at fault.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::diffusion::{NoiseScheduler, NoiseSchedulerConfig, Prediction, SchedulerError};
use crate::train::{EmaConfig, LrDecay, OptimizerSettings};

mod validate;

/// `train.shards` of a profile that does not set it (written before the setting existed):
/// one shard, the whole batch in one pass.
const fn default_shards() -> usize {
    1
}

/// `diffusion.latent_loss_weight` of a profile that does not set it: the plain MSE.
const fn default_latent_loss_weight() -> f64 {
    1.0
}

/// The built-in `paper` profile (diffusion_policy / paper sizes).
pub const PAPER_TOML: &str = include_str!("../../profiles/paper.toml");
/// The built-in `cpu` profile (about an hour of training on 2 cores).
pub const CPU_TOML: &str = include_str!("../../profiles/cpu.toml");
/// The shipped `quick` profile: a smoke run of the pipeline in minutes (its policies do not
/// learn the task).
pub const QUICK_TOML: &str = include_str!("../../profiles/quick.toml");
/// The built-in `cpu-state` profile: the object-state track (no cameras; the task's object
/// features, proprioception and, for the visuotactile methods, tactile), sized to train in
/// well under half an hour on 2 cores.
pub const CPU_STATE_TOML: &str = include_str!("../../profiles/cpu-state.toml");
/// The built-in profiles' names.
pub const BUILTIN_PROFILES: [&str; 4] = ["paper", "cpu", "cpu-state", "quick"];

/// A bad profile, named.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ProfileError {
    /// The file could not be read.
    #[error("profile {source_name}: {error}")]
    Io {
        /// The file.
        source_name: String,
        /// The cause.
        error: std::io::Error,
    },
    /// TOML syntax, an unknown, missing or mistyped field (toml names it and its line).
    #[error("profile {source_name}: {message}")]
    Parse {
        /// The file or built-in name.
        source_name: String,
        /// toml's message.
        message: String,
    },
    /// Sizes that do not fit together.
    #[error("profile {source_name}: field {field}: {reason}")]
    Invalid {
        /// The file or built-in name.
        source_name: String,
        /// Dotted field path.
        field: String,
        /// What is wrong.
        reason: String,
    },
    /// No built-in profile of that name.
    #[error("no built-in profile {0:?} (built-in: paper, cpu, cpu-state, quick)")]
    Unknown(String),
    /// Neither a built-in profile nor an existing file.
    #[error(
        "profile {0:?} is neither a built-in profile (paper, cpu, cpu-state, quick) nor a file"
    )]
    NotFound(String),
}

/// What a policy observes besides its proprioception x_t (always) and, for the
/// visuotactile methods, its tactile stream: the cameras (any subset of
/// [`cgp_env::observation::CAMERAS`], or none) and the task's object features
/// (`data/object_state`, diffusion_policy's low-dim object keys). A profile written before
/// the section existed sees both cameras and no object state, and reads so.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObservationProfile {
    /// Camera names, in the order the encoder takes them (`agentview`, `wristview`).
    #[serde(default = "all_cameras")]
    pub cameras: Vec<String>,
    /// Whether the policy sees the task's object features.
    #[serde(default)]
    pub object_state: bool,
}

fn all_cameras() -> Vec<String> {
    cgp_env::observation::CAMERAS
        .iter()
        .map(|&c| c.to_owned())
        .collect()
}

impl Default for ObservationProfile {
    fn default() -> Self {
        Self {
            cameras: all_cameras(),
            object_state: false,
        }
    }
}

impl ObservationProfile {
    /// Whether the policy sees any camera.
    pub fn uses_cameras(&self) -> bool {
        !self.cameras.is_empty()
    }

    /// The dataset keys of the cameras, in order (`agentview_image`, …).
    pub fn camera_keys(&self) -> Vec<String> {
        self.cameras
            .iter()
            .map(|c| cgp_data::camera_key(c))
            .collect()
    }
}

/// Horizons (paper Table of task specs: T = 16, T_o = 2, T_a = 8).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HorizonProfile {
    /// Prediction horizon T.
    pub horizon: usize,
    /// Observation steps T_o.
    pub n_obs_steps: usize,
    /// Executed steps T_a.
    pub n_action_steps: usize,
}

/// The paper's executed steps per plan T_a (its Table of task specs).
pub const PAPER_N_ACTION_STEPS: usize = 8;

impl HorizonProfile {
    /// Whether `n` executed rows per plan fit this horizon: 1 ≤ T_a and T_o − 1 + T_a ≤ T.
    ///
    /// # Errors
    /// The reason, naming `n` and T.
    pub fn check_action_steps(&self, n: usize) -> Result<(), String> {
        if n == 0 || self.n_obs_steps.saturating_sub(1) + n > self.horizon {
            return Err(format!(
                "{n}: T_a must be at least 1 and T_o − 1 + T_a must fit in T = {} (T_o = {}), so T_a is in 1..={}",
                self.horizon,
                self.n_obs_steps,
                (self.horizon + 1).saturating_sub(self.n_obs_steps)
            ));
        }
        Ok(())
    }
}

/// DDPM training / DDIM inference (diffusion_policy: 100 steps, squaredcos_cap_v2, ε).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DiffusionProfile {
    /// DDPM training timesteps.
    pub train_timesteps: usize,
    /// DDIM inference steps (paper: 8).
    pub inference_steps: usize,
    /// What the denoiser predicts: `"epsilon"` (the paper's) or `"sample"` (x_0). A
    /// profile written before the setting existed predicted ε, and reads so.
    #[serde(default)]
    pub prediction: Prediction,
    /// CGP only: the weight of Y's tactile-latent channels in the diffusion loss, against
    /// 1 for its state channels. The weights are scaled to a mean of 1 over the channels,
    /// so 1 (the default, the paper's) is the plain MSE over Y = [x, h]; below 1 the
    /// U-Net's capacity goes to the states, which the mapping turns into targets.
    #[serde(default = "default_latent_loss_weight")]
    pub latent_loss_weight: f64,
}

/// ConditionalUnet1D sizes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UnetProfile {
    /// Channels per level.
    pub down_dims: Vec<usize>,
    /// Residual-block kernel size.
    pub kernel_size: usize,
    /// GroupNorm groups.
    pub n_groups: usize,
    /// Diffusion-step embedding width.
    pub step_embed_dim: usize,
}

/// Per-camera ResNet-18-style encoder with GroupNorm and spatial-softmax keypoints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VisionProfile {
    /// Stem and stage widths (ResNet-18: 64, 128, 256, 512).
    pub widths: Vec<usize>,
    /// Basic blocks per stage (ResNet-18: 2, 2, 2, 2).
    pub blocks_per_stage: Vec<usize>,
    /// Spatial-softmax keypoints (diffusion_policy: 32).
    pub num_keypoints: usize,
    /// Camera image H × W in the dataset (sim).
    pub image_size: [usize; 2],
    /// Images are average-pooled by this factor before cropping (1 = full size).
    pub downsample: usize,
    /// Random-crop H × W (training) / centre crop (inference), after downsampling.
    pub crop_size: [usize; 2],
    /// Camera image H × W of the real-robot (Digit360) tasks.
    pub real_image_size: [usize; 2],
    /// Crop H × W for the real-robot tasks, after downsampling.
    pub real_crop_size: [usize; 2],
}

/// A KL-regularised tactile VAE.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VaeProfile {
    /// Encoder stage widths (the decoder mirrors them).
    pub widths: Vec<usize>,
    /// Latent size (per sensor for Digit360).
    pub latent_dim: usize,
    /// Weight of the KL term.
    pub kl_weight: f64,
    /// Per-task weights of the KL term, by the dataset's task name (the paper's: 1e-4 for
    /// dish wiping against 1e-5 for box flipping and egg grasping); a task not listed
    /// takes `kl_weight`. [`Profile::for_task`] applies it when a run is made.
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub kl_weight_by_task: std::collections::BTreeMap<String, f64>,
    /// Digit360 only: the VAE sees the images average-pooled by this factor and
    /// reconstructs them at that size (1, the default: the paper's 72 × 72). Must divide
    /// the image side; the taxel-array VAE takes 1.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub downsample: usize,
}

fn one() -> usize {
    1
}

fn is_one(v: &usize) -> bool {
    *v == 1
}

/// Tactile observation encoder (the VAE encoder's template, its own weights).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TactileEncoderProfile {
    /// Stage widths.
    pub widths: Vec<usize>,
    /// Output feature size (per sensor for Digit360).
    pub feature_dim: usize,
    /// Heads of the cross-sensor self-attention (Digit360).
    pub attention_heads: usize,
    /// Digit360 only: the sensor CNN sees the images average-pooled by this factor (1, the
    /// default: 72 × 72). Must divide the image side.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub downsample: usize,
}

/// The contact-consistency mapping M_φ.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MappingProfile {
    /// Widths of its own ResNet1D tactile re-encoder (tactile arrays).
    pub encoder_widths: Vec<usize>,
    /// Re-encoded tactile feature size.
    pub feature_dim: usize,
    /// Hidden widths of the MLP head.
    pub mlp_widths: Vec<usize>,
}

/// Optimisation, EMA, lengths and checkpointing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainProfile {
    /// Batch size.
    pub batch_size: usize,
    /// Shards a batch is cut into for a data-parallel step (at most this many threads
    /// work one step). Part of the recipe: the result is the same for any thread count,
    /// but another shard count rounds differently.
    #[serde(default = "default_shards")]
    pub shards: usize,
    /// AdamW settings.
    pub optimizer: OptimizerSettings,
    /// Linear warm-up steps of the learning-rate schedule.
    pub warmup_steps: u64,
    /// The rate after the warm-up: `cosine` (diffusion_policy's, the default) or `constant`.
    #[serde(default)]
    pub lr_schedule: LrDecay,
    /// EMA settings.
    pub ema: EmaConfig,
    /// Steps of the tactile-VAE stage (CGP).
    pub vae_steps: u64,
    /// Steps of the mapping stage (CGP).
    pub mapping_steps: u64,
    /// Steps of the diffusion stage.
    pub diffusion_steps: u64,
    /// Checkpoint every this many steps.
    pub checkpoint_every: u64,
    /// Checkpoints kept.
    pub checkpoint_keep: usize,
    /// Fraction of episodes held out for validation.
    pub val_ratio: f64,
    /// Base seed.
    pub seed: u64,
}

/// A full profile.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Profile {
    /// Profile name, recorded in checkpoints.
    pub name: String,
    /// Horizons.
    pub horizon: HorizonProfile,
    /// What the policy observes (cameras, object state).
    #[serde(default)]
    pub observation: ObservationProfile,
    /// Diffusion schedule.
    pub diffusion: DiffusionProfile,
    /// U-Net.
    pub unet: UnetProfile,
    /// Camera encoders.
    pub vision: VisionProfile,
    /// VAE for the 748 × 3 tactile arrays.
    pub tactile_array_vae: VaeProfile,
    /// VAE for the Digit360 images (per sensor).
    pub digit_vae: VaeProfile,
    /// Tactile observation encoder.
    pub tactile_encoder: TactileEncoderProfile,
    /// Contact-consistency mapping.
    pub mapping: MappingProfile,
    /// Training.
    pub train: TrainProfile,
}

impl Profile {
    /// This profile for a dataset of task `task`: each VAE's `kl_weight` is the task's
    /// entry of its `kl_weight_by_task` where there is one (the run records the result).
    #[must_use]
    pub fn for_task(&self, task: Option<&str>) -> Self {
        let mut p = self.clone();
        if let Some(task) = task {
            for vae in [&mut p.tactile_array_vae, &mut p.digit_vae] {
                if let Some(w) = vae.kl_weight_by_task.get(task) {
                    vae.kl_weight = *w;
                }
            }
        }
        p
    }

    /// A built-in profile: `paper`, `cpu`, `cpu-state` or `quick`.
    ///
    /// # Errors
    /// [`ProfileError::Unknown`], or a parse/validation error (a bug in the shipped file).
    pub fn builtin(name: &str) -> Result<Self, ProfileError> {
        match name {
            "paper" => Self::from_toml_str(PAPER_TOML, "paper.toml"),
            "cpu" => Self::from_toml_str(CPU_TOML, "cpu.toml"),
            "quick" => Self::from_toml_str(QUICK_TOML, "quick.toml"),
            "cpu-state" => Self::from_toml_str(CPU_STATE_TOML, "cpu-state.toml"),
            other => Err(ProfileError::Unknown(other.to_owned())),
        }
    }

    /// A built-in profile by name, or else the TOML file at that path.
    ///
    /// # Errors
    /// As [`Self::load`].
    pub fn by_name_or_path(name_or_path: &str) -> Result<Self, ProfileError> {
        match Self::builtin(name_or_path) {
            Err(ProfileError::Unknown(_)) if !Path::new(name_or_path).exists() => {
                Err(ProfileError::NotFound(name_or_path.to_owned()))
            }
            Err(ProfileError::Unknown(_)) => Self::load(name_or_path),
            other => other,
        }
    }

    /// Reads and validates the TOML file `path`.
    ///
    /// # Errors
    /// [`ProfileError`] naming the file and the field.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ProfileError> {
        let path = path.as_ref();
        let source_name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|error| ProfileError::Io {
            source_name: source_name.clone(),
            error,
        })?;
        Self::from_toml_str(&text, &source_name)
    }

    /// Parses and validates TOML text; `source_name` labels errors.
    ///
    /// # Errors
    /// [`ProfileError::Parse`] (toml names the field and line) or [`ProfileError::Invalid`].
    pub fn from_toml_str(text: &str, source_name: &str) -> Result<Self, ProfileError> {
        let profile: Self = toml::from_str(text).map_err(|e| ProfileError::Parse {
            source_name: source_name.to_owned(),
            message: e.to_string(),
        })?;
        profile.validate(source_name)?;
        Ok(profile)
    }

    /// The profile as TOML.
    ///
    /// # Errors
    /// [`ProfileError::Parse`] if toml cannot represent a value.
    pub fn to_toml_string(&self) -> Result<String, ProfileError> {
        toml::to_string(self).map_err(|e| ProfileError::Parse {
            source_name: self.name.clone(),
            message: e.to_string(),
        })
    }

    /// The noise schedule and DDIM sampler of this profile.
    ///
    /// # Errors
    /// [`SchedulerError`] naming a bad schedule setting.
    pub fn noise_scheduler(&self) -> Result<NoiseScheduler, SchedulerError> {
        NoiseScheduler::new(
            NoiseSchedulerConfig::new()
                .with_train_steps(self.diffusion.train_timesteps)
                .with_inference_steps(self.diffusion.inference_steps)
                .with_prediction(self.diffusion.prediction),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's KL weights (its task table): 1e-5 for box flipping and egg grasping,
    /// 1e-4 for dish wiping, 5e-5 for the Digit360 tasks.
    #[test]
    fn the_kl_weight_follows_the_task_as_in_the_paper() {
        for name in BUILTIN_PROFILES {
            let p = Profile::builtin(name).expect("valid");
            let array = |task| p.for_task(task).tactile_array_vae.kl_weight;
            let digit = |task| p.for_task(task).digit_vae.kl_weight;
            assert_eq!(array(Some("box-flip")), 1e-5, "{name}");
            assert_eq!(array(Some("egg")), 1e-5, "{name}");
            assert_eq!(array(Some("dish-wipe")), 1e-4, "{name}");
            assert_eq!(array(None), 1e-5, "{name}");
            assert_eq!(digit(Some("jar-open")), 5e-5, "{name}");
            assert_eq!(digit(Some("box-flip-allegro")), 5e-5, "{name}");
        }
        let mut bad = Profile::builtin("cpu").expect("valid");
        bad.tactile_array_vae
            .kl_weight_by_task
            .insert("egg".into(), f64::NAN);
        let err = bad.validate("test").expect_err("a NaN weight");
        assert!(
            err.to_string()
                .contains("tactile_array_vae.kl_weight_by_task.egg"),
            "{err}"
        );
    }

    #[test]
    fn the_built_in_profiles_parse_and_round_trip_through_toml() {
        for name in BUILTIN_PROFILES {
            let p = Profile::builtin(name).expect("built-in profile is valid");
            assert_eq!(p.name, name);
            let text = p.to_toml_string().expect("serialises");
            assert_eq!(
                Profile::from_toml_str(&text, "round trip").expect("parses"),
                p
            );
        }
        let paper = Profile::builtin("paper").expect("valid");
        assert_eq!(paper.unet.down_dims, vec![512, 1024, 2048]);
        assert_eq!(paper.vision.image_size, [180, 320]);
        assert_eq!(paper.vision.real_image_size, [240, 320]);
        assert_eq!(paper.vision.widths, vec![64, 128, 256, 512]);
        assert_eq!(
            (
                paper.horizon.horizon,
                paper.horizon.n_obs_steps,
                paper.horizon.n_action_steps
            ),
            (16, 2, 8)
        );
        assert_eq!(paper.train.batch_size, 64);
        assert_eq!(paper.train.optimizer, OptimizerSettings::default());
        assert_eq!(paper.train.ema, EmaConfig::default());
        assert!(matches!(
            Profile::builtin("gpu"),
            Err(ProfileError::Unknown(_))
        ));
    }

    #[test]
    fn the_observation_section_chooses_cameras_and_object_state_and_names_bad_ones() {
        let state = Profile::builtin("cpu-state").expect("cpu-state");
        assert!(state.observation.cameras.is_empty() && state.observation.object_state);
        // a profile without the section sees both cameras and no object state
        let cpu = Profile::builtin("cpu").expect("cpu");
        assert_eq!(cpu.observation, ObservationProfile::default());
        assert_eq!(
            cpu.observation.camera_keys(),
            vec!["agentview_image".to_owned(), "wristview_image".to_owned()]
        );
        let with = |section: &str| {
            Profile::from_toml_str(
                &CPU_TOML.replace(
                    "[horizon]",
                    &format!("[observation]\n{section}\n\n[horizon]"),
                ),
                "test.toml",
            )
        };
        let wrist = with("cameras = [\"wristview\"]\nobject_state = true").expect("parses");
        assert_eq!(
            wrist.observation.camera_keys(),
            vec!["wristview_image".to_owned()]
        );
        for (bad, named) in [
            ("cameras = [\"topview\"]", "topview"),
            ("cameras = [\"agentview\", \"agentview\"]", "twice"),
            ("object_sate = true", "object_sate"),
        ] {
            let err = with(bad).expect_err(bad).to_string();
            assert!(err.contains(named), "{bad}: {err}");
        }
    }

    #[test]
    fn a_bad_or_missing_field_is_named() {
        let bad = CPU_TOML.replace("kernel_size = ", "kernel_sise = ");
        let err = Profile::from_toml_str(&bad, "cpu-edited.toml").expect_err("unknown field");
        let msg = err.to_string();
        assert!(
            msg.contains("cpu-edited.toml") && msg.contains("kernel_sise"),
            "{msg}"
        );
        let typo = CPU_TOML.replace("batch_size = 64", "batch_size = \"64\"");
        let msg = Profile::from_toml_str(&typo, "t.toml")
            .expect_err("mistyped")
            .to_string();
        assert!(msg.contains("batch_size"), "{msg}");
        let missing = CPU_TOML.replace("n_groups = 8\n", "");
        let msg = Profile::from_toml_str(&missing, "m.toml")
            .expect_err("missing")
            .to_string();
        assert!(msg.contains("n_groups"), "{msg}");
        let unfit = CPU_TOML.replace("n_action_steps = 8", "n_action_steps = 16");
        let msg = Profile::from_toml_str(&unfit, "u.toml")
            .expect_err("too long")
            .to_string();
        assert!(msg.contains("horizon.n_action_steps"), "{msg}");
        for (shards, what) in [("shards = 0", "0 is not"), ("shards = 65", "65 is not")] {
            let bad = CPU_TOML.replace("shards = 2", shards);
            let msg = Profile::from_toml_str(&bad, "s.toml")
                .expect_err("bad shard count")
                .to_string();
            assert!(msg.contains("train.shards") && msg.contains(what), "{msg}");
        }
        // a profile written before the setting existed trains as one shard
        let old = CPU_TOML.replace("shards = 2\n", "");
        let p = Profile::from_toml_str(&old, "old.toml").expect("older profile");
        assert_eq!(p.train.shards, 1);
        let msg = Profile::by_name_or_path("bogus")
            .expect_err("unknown")
            .to_string();
        assert!(
            msg.contains("\"bogus\"") && msg.contains("paper, cpu"),
            "{msg}"
        );
        let err = Profile::load("/nonexistent/p.toml").expect_err("no file");
        assert!(err.to_string().contains("/nonexistent/p.toml"), "{err}");
    }
}
