//! From a demo dataset to what the networks eat: the [`DataSpec`] read off its shapes, the
//! min-max normalisers fitted on it ([`Normalizers`], saved in every checkpoint), the
//! normalised replay arrays, and the conversion of raw observation windows (a training
//! batch or a live [`cgp_env::observation::ObservationHistory`]) into an [`ObsBatch`].
//!
//! **Normalisation** (diffusion_policy's `LinearNormalizer`, mode `limits`):
//! - state and target: per dimension onto [−1, 1];
//! - taxel forces: per force component (normal, shear-x, shear-y) over all taxels, so that
//!   a taxel that is rarely touched is not blown up to full range by its own tiny maximum;
//! - camera images and Digit360 images: `v ↦ 2·v/255 − 1` (no statistics);
//! - CGP's tactile latents and mapping residuals get their own normalisers once the VAE is
//!   trained ([`super::run`]).
//!
//! Camera images are average-pooled by the profile's `downsample` factor (rounded back to
//! u8), then cropped (random at training, centre at inference) by
//! [`crate::vision::CropConfig`].

use std::collections::BTreeMap;

use cgp_data::Dataset;

use super::sampler::{Column, ReplayArray, ReplayData, SamplerError};
use crate::methods::Method;
use crate::methods::build::{DataSpec, TactileSpec};
use crate::normalizer::NormalizerError;
use crate::preprocess::PreprocessError;
use crate::profile::ObservationProfile;

pub use crate::preprocess::{
    ImagePipeline, Normalizers, RawObs, RawTactile, apply, digit_frames, downsample, fit, tensor,
    unapply,
};
pub use cgp_data::{OBJECT_STATE, STATE, TACTILE, TARGET};

/// Errors of preparing data, naming the key at fault.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PrepareError {
    /// Reading or sampling failed (a missing key is named).
    #[error(transparent)]
    Sampler(#[from] SamplerError),
    /// The dataset could not be read.
    #[error(transparent)]
    Data(#[from] cgp_data::Error),
    /// A normaliser could not be fitted or applied.
    #[error(transparent)]
    Normalizer(#[from] NormalizerError),
    /// Observations could not be preprocessed.
    #[error(transparent)]
    Preprocess(#[from] PreprocessError),
    /// An array of a shape or type the method cannot use.
    #[error("data/{key}: {reason}")]
    Shape {
        /// The key.
        key: String,
        /// What is wrong.
        reason: String,
    },
}

fn shape_err(key: &str, reason: impl Into<String>) -> PrepareError {
    PrepareError::Shape {
        key: key.to_owned(),
        reason: reason.into(),
    }
}

/// Reads the shapes the model of `method` observing `observation` is built for, after
/// checking the dataset has every key they need. The cameras are the profile's (in its
/// order); the object features are read from `data/object_state` when the profile
/// observes them.
///
/// # Errors
/// [`PrepareError`] naming a missing key or an array of the wrong shape.
pub fn data_spec(
    dataset: &Dataset,
    method: Method,
    observation: &ObservationProfile,
) -> Result<DataSpec, PrepareError> {
    let required = method.required_keys(observation);
    let required: Vec<&str> = required.iter().map(String::as_str).collect();
    dataset.require(&required)?;
    let state = dataset.array_info(STATE)?.shape;
    let target = dataset.array_info(TARGET)?.shape;
    let (&[_, state_dim], &[_, action_dim]) = (state.as_slice(), target.as_slice()) else {
        return Err(shape_err(
            STATE,
            format!("state {state:?} / target {target:?} are not [N, D]"),
        ));
    };
    let n_hand = state_dim
        .checked_sub(7)
        .ok_or_else(|| shape_err(STATE, format!("{state_dim} wide, less than 7")))?;
    let tactile = if dataset.keys().iter().any(|k| k == TACTILE) {
        match dataset.array_info(TACTILE)?.shape.as_slice() {
            &[_, taxels, 3] => Some(TactileSpec::Array { taxels }),
            &[_, sensors, h, w, 3] if h == w => Some(TactileSpec::Digit { sensors, size: h }),
            other => {
                return Err(shape_err(
                    TACTILE,
                    format!("shape {other:?} is neither [N, taxels, 3] nor [N, sensors, s, s, 3]"),
                ));
            }
        }
    } else {
        None
    };
    let cameras: Vec<String> = observation.camera_keys();
    let image_size = match cameras.first() {
        None => [0, 0],
        Some(first) => match dataset.array_info(first)?.shape.as_slice() {
            &[_, h, w, 3] => [h, w],
            other => {
                return Err(shape_err(
                    first,
                    format!("shape {other:?} is not [N, H, W, 3]"),
                ));
            }
        },
    };
    let first = cameras.first().map_or("", String::as_str);
    for key in &cameras {
        let shape = dataset.array_info(key)?.shape;
        if shape.get(1..) != Some(&[image_size[0], image_size[1], 3][..]) {
            return Err(shape_err(
                key,
                format!("shape {shape:?} differs from {first}"),
            ));
        }
    }
    Ok(DataSpec {
        state_dim,
        action_dim,
        n_hand,
        tactile: if method.uses_tactile() { tactile } else { None },
        cameras,
        image_size,
        object_state: if observation.object_state {
            match dataset.array_info(OBJECT_STATE)?.shape.as_slice() {
                &[_, dim] if dim > 0 => Some(dim),
                other => {
                    return Err(shape_err(
                        OBJECT_STATE,
                        format!("shape {other:?} is not [N, D] with D > 0"),
                    ));
                }
            }
        } else {
            None
        },
    })
}

/// Loads the arrays `method` trains on.
///
/// # Errors
/// As [`ReplayData::load`].
pub fn load(dataset: &Dataset, spec: &DataSpec) -> Result<ReplayData, PrepareError> {
    let mut keys: Vec<&str> = vec![STATE, TARGET];
    if spec.tactile.is_some() {
        keys.push(TACTILE);
    }
    if spec.object_state.is_some() {
        keys.push(OBJECT_STATE);
    }
    keys.extend(spec.cameras.iter().map(String::as_str));
    Ok(ReplayData::load(dataset, &keys)?)
}

fn f32_column<'a>(data: &'a ReplayData, key: &str) -> Result<(&'a [f32], usize), PrepareError> {
    let array = data.array(key)?;
    match &array.data {
        Column::F32(v) => Ok((v, array.row_len())),
        Column::U8(_) => Err(shape_err(key, "expected float values, found bytes")),
    }
}

impl Normalizers {
    /// Fits state, target, (for arrays) tactile and (when loaded) object-feature
    /// normalisers on the whole dataset.
    ///
    /// # Errors
    /// [`PrepareError`] naming a non-finite value.
    pub fn fit(data: &ReplayData) -> Result<Self, PrepareError> {
        let (state, sd) = f32_column(data, STATE)?;
        let (target, ad) = f32_column(data, TARGET)?;
        let tactile = match data.array(TACTILE) {
            Ok(ReplayArray {
                data: Column::F32(v),
                row_shape,
            }) => Some(fit(TACTILE, v, *row_shape.last().unwrap_or(&1))?),
            _ => None,
        };
        let object_state = match data.array(OBJECT_STATE) {
            Ok(_) => {
                let (v, d) = f32_column(data, OBJECT_STATE)?;
                Some(fit(OBJECT_STATE, v, d)?)
            }
            Err(_) => None,
        };
        Ok(Self {
            state: fit(STATE, state, sd)?,
            action: fit(TARGET, target, ad)?,
            tactile,
            object_state,
            latent: None,
            mapping: None,
        })
    }

    /// The replay data with state, target and tactile arrays normalised.
    ///
    /// # Errors
    /// [`PrepareError`] for arrays the normalisers do not fit.
    pub fn normalized(&self, data: ReplayData) -> Result<ReplayData, PrepareError> {
        let (ends, source) = data.into_parts();
        let mut arrays = BTreeMap::new();
        for (key, mut array) in source {
            let norm = match key.as_str() {
                STATE => Some(&self.state),
                TARGET => Some(&self.action),
                TACTILE => self.tactile.as_ref(),
                OBJECT_STATE => self.object_state.as_ref(),
                _ => None,
            };
            if let (Some(norm), Column::F32(v)) = (norm, &mut array.data) {
                apply(norm, v)?;
            }
            arrays.insert(key, array);
        }
        Ok(ReplayData::from_arrays(ends, arrays)?)
    }
}
