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

use burn::tensor::{Device, Tensor, TensorData};
use cgp_data::Dataset;
use serde::{Deserialize, Serialize};

use super::rng::SplitMix64;
use super::sampler::{Column, ReplayArray, ReplayData, SamplerError};
use crate::methods::Method;
use crate::methods::build::{DataSpec, TactileSpec};
use crate::methods::denoiser::{ObsBatch, TactileBatch};
use crate::normalizer::{MinMaxNormalizer, NormalizerError};
use crate::vision::{CropConfig, CropError, CropMode};

/// Dataset keys.
pub const STATE: &str = "state";
/// Dataset key of the controller targets.
pub const TARGET: &str = "target";
/// Dataset key of the tactile signal.
pub const TACTILE: &str = "tactile";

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
    /// Images could not be cropped.
    #[error(transparent)]
    Crop(#[from] CropError),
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

/// The camera keys of a dataset: every `*_image` array, sorted.
pub fn camera_keys(keys: &[String]) -> Vec<String> {
    keys.iter()
        .filter(|k| k.ends_with("_image"))
        .cloned()
        .collect()
}

/// Reads the shapes the model of `method` is built for, after checking the dataset has
/// every key `method` needs.
///
/// # Errors
/// [`PrepareError`] naming a missing key or an array of the wrong shape.
pub fn data_spec(dataset: &Dataset, method: Method) -> Result<DataSpec, PrepareError> {
    dataset.require(method.required_keys())?;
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
    let cameras = camera_keys(&dataset.keys());
    let first = cameras
        .first()
        .ok_or_else(|| shape_err("*_image", "the dataset has no camera images"))?;
    let image_size = match dataset.array_info(first)?.shape.as_slice() {
        &[_, h, w, 3] => [h, w],
        other => {
            return Err(shape_err(
                first,
                format!("shape {other:?} is not [N, H, W, 3]"),
            ));
        }
    };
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
    keys.extend(spec.cameras.iter().map(String::as_str));
    Ok(ReplayData::load(dataset, &keys)?)
}

/// The normalisers of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Normalizers {
    /// x (per dimension).
    pub state: MinMaxNormalizer,
    /// a (per dimension).
    pub action: MinMaxNormalizer,
    /// Taxel forces, per force component (tactile arrays only).
    pub tactile: Option<MinMaxNormalizer>,
    /// CGP: the tactile latents h (per dimension), fitted after the VAE stage.
    #[serde(default)]
    pub latent: Option<MinMaxNormalizer>,
    /// CGP: the mapping's label (residual Δ or target), fitted on the training pairs.
    #[serde(default)]
    pub mapping: Option<MinMaxNormalizer>,
}

fn f32_column<'a>(data: &'a ReplayData, key: &str) -> Result<(&'a [f32], usize), PrepareError> {
    let array = data.array(key)?;
    match &array.data {
        Column::F32(v) => Ok((v, array.row_len())),
        Column::U8(_) => Err(shape_err(key, "expected float values, found bytes")),
    }
}

/// Fits a normaliser of width `dim` on an f32 buffer.
///
/// # Errors
/// [`NormalizerError`] for a ragged buffer or a non-finite value (named by row and column).
pub fn fit(key: &str, values: &[f32], dim: usize) -> Result<MinMaxNormalizer, PrepareError> {
    let v: Vec<f64> = values.iter().map(|&x| f64::from(x)).collect();
    Ok(MinMaxNormalizer::fit(key, &v, dim)?)
}

/// Normalises an f32 buffer in place.
///
/// # Errors
/// [`NormalizerError::BadShape`] for a ragged buffer.
pub fn apply(norm: &MinMaxNormalizer, values: &mut [f32]) -> Result<(), PrepareError> {
    let mut v: Vec<f64> = values.iter().map(|&x| f64::from(x)).collect();
    norm.normalize(&mut v)?;
    for (dst, src) in values.iter_mut().zip(v) {
        *dst = src as f32;
    }
    Ok(())
}

/// Maps a normalised f32 buffer back.
///
/// # Errors
/// [`NormalizerError::BadShape`] for a ragged buffer.
pub fn unapply(norm: &MinMaxNormalizer, values: &mut [f32]) -> Result<(), PrepareError> {
    let mut v: Vec<f64> = values.iter().map(|&x| f64::from(x)).collect();
    norm.unnormalize(&mut v)?;
    for (dst, src) in values.iter_mut().zip(v) {
        *dst = src as f32;
    }
    Ok(())
}

impl Normalizers {
    /// Fits state, target and (for arrays) tactile normalisers on the whole dataset.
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
        Ok(Self {
            state: fit(STATE, state, sd)?,
            action: fit(TARGET, target, ad)?,
            tactile,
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

/// Raw observation windows of a batch: what a training batch and a live observation
/// history both reduce to.
#[derive(Debug, Clone)]
pub struct RawObs<'a> {
    /// Windows in the batch.
    pub batch: usize,
    /// Frames per window (T_o).
    pub frames: usize,
    /// `[batch · frames · state_dim]` normalised states.
    pub state: Vec<f32>,
    /// Per camera, `[batch · frames · H · W · 3]` bytes.
    pub images: Vec<std::borrow::Cow<'a, [u8]>>,
    /// Camera `[H, W]`.
    pub image_size: [usize; 2],
    /// Normalised taxel forces `[batch · frames · taxels · 3]`, or Digit360 bytes
    /// `[batch · frames · sensors · s · s · 3]`.
    pub tactile: Option<RawTactile<'a>>,
}

/// Tactile part of [`RawObs`].
#[derive(Debug, Clone)]
pub enum RawTactile<'a> {
    /// Normalised forces.
    Array(std::borrow::Cow<'a, [f32]>),
    /// Digit360 image bytes.
    Digit(std::borrow::Cow<'a, [u8]>),
}

/// Average-pools `[n, H, W, 3]` bytes by `factor` (rounded to u8); `factor` 1 borrows.
pub fn downsample(
    images: &[u8],
    [h, w]: [usize; 2],
    factor: usize,
) -> (std::borrow::Cow<'_, [u8]>, [usize; 2]) {
    let f = factor.max(1);
    if f == 1 {
        return (std::borrow::Cow::Borrowed(images), [h, w]);
    }
    let (oh, ow) = (h / f, w / f);
    let n = images.len() / (h * w * 3).max(1);
    let mut out = vec![0u8; n * oh * ow * 3];
    let area = (f * f) as u32;
    for i in 0..n {
        let src = &images[i * h * w * 3..(i + 1) * h * w * 3];
        for r in 0..oh {
            for c in 0..ow {
                for k in 0..3 {
                    let mut sum = 0u32;
                    for dr in 0..f {
                        for dc in 0..f {
                            sum += u32::from(src[((r * f + dr) * w + c * f + dc) * 3 + k]);
                        }
                    }
                    out[((i * oh + r) * ow + c) * 3 + k] = ((sum + area / 2) / area) as u8;
                }
            }
        }
    }
    (std::borrow::Cow::Owned(out), [oh, ow])
}

/// How the camera images of a [`RawObs`] become encoder input.
#[derive(Debug, Clone, Copy)]
pub struct ImagePipeline {
    /// Average-pooling factor.
    pub downsample: usize,
    /// Crop `[height, width]` after pooling.
    pub crop: [usize; 2],
}

impl ImagePipeline {
    /// Converts raw windows into an [`ObsBatch`] on `device`; `rng` draws random crops
    /// (training), `None` takes the centre crop (inference).
    ///
    /// # Errors
    /// [`PrepareError`] for buffers that do not fit their shapes.
    pub fn obs_batch(
        &self,
        raw: &RawObs<'_>,
        spec: &DataSpec,
        mut rng: Option<&mut SplitMix64>,
        device: &Device,
    ) -> Result<ObsBatch, PrepareError> {
        let (b, t) = (raw.batch, raw.frames);
        let crop = CropConfig::new(self.crop[0], self.crop[1]);
        let mut images = Vec::with_capacity(raw.images.len());
        for bytes in &raw.images {
            let (pooled, [h, w]) = downsample(bytes, raw.image_size, self.downsample);
            let mode = match rng.as_deref_mut() {
                Some(r) => CropMode::Random(r),
                None => CropMode::Center,
            };
            let x = crop.apply(&pooled, [b * t, h, w, 3], mode, device)?;
            images.push(x.reshape([b, t, 3, self.crop[0], self.crop[1]]));
        }
        let state = tensor(&raw.state, vec![b, t, spec.state_dim], device, STATE)?;
        let tactile = match (&raw.tactile, spec.tactile) {
            (Some(RawTactile::Array(v)), Some(TactileSpec::Array { taxels })) => Some(
                TactileBatch::Array(tensor(v, vec![b, t, taxels, 3], device, TACTILE)?),
            ),
            (Some(RawTactile::Digit(v)), Some(TactileSpec::Digit { sensors, size })) => Some(
                TactileBatch::Digit(digit_tensor(v, [b, t, sensors, size], device)?),
            ),
            (None, None) => None,
            _ => {
                return Err(shape_err(
                    TACTILE,
                    "tactile input does not match the model's modality",
                ));
            }
        };
        Ok(ObsBatch {
            images,
            tactile,
            state,
        })
    }
}

/// An f32 buffer as a tensor of `shape`, checking the length.
///
/// # Errors
/// [`PrepareError::Shape`] naming `key`.
pub fn tensor<const D: usize>(
    values: &[f32],
    shape: Vec<usize>,
    device: &Device,
    key: &str,
) -> Result<Tensor<D>, PrepareError> {
    if values.len() != shape.iter().product::<usize>() || shape.len() != D {
        return Err(shape_err(
            key,
            format!("{} values do not fill {shape:?}", values.len()),
        ));
    }
    Ok(Tensor::from_data(
        TensorData::new(values.to_vec(), shape),
        device,
    ))
}

/// Digit360 bytes `[b, t, sensors, s, s, 3]` as `[b, t, sensors, 3, s, s]` in [−1, 1].
fn digit_tensor(
    bytes: &[u8],
    [b, t, sensors, s]: [usize; 4],
    device: &Device,
) -> Result<Tensor<6>, PrepareError> {
    let n = b * t * sensors;
    if bytes.len() != n * s * s * 3 {
        return Err(shape_err(
            TACTILE,
            format!(
                "{} bytes do not fill {n} images of {s} × {s} × 3",
                bytes.len()
            ),
        ));
    }
    let mut out = vec![0f32; bytes.len()];
    for i in 0..n {
        for p in 0..s * s {
            for k in 0..3 {
                out[(i * 3 + k) * s * s + p] =
                    crate::vision::crop::normalise(bytes[(i * s * s + p) * 3 + k]);
            }
        }
    }
    Ok(Tensor::from_data(
        TensorData::new(out, [b, t, sensors, 3, s, s]),
        device,
    ))
}

/// Digit360 bytes `[n, sensors, s, s, 3]` as VAE input `[n, sensors, 3, s, s]`.
///
/// # Errors
/// [`PrepareError::Shape`] for a buffer of the wrong length.
pub fn digit_frames(
    bytes: &[u8],
    n: usize,
    sensors: usize,
    s: usize,
    device: &Device,
) -> Result<Tensor<5>, PrepareError> {
    let x = digit_tensor(bytes, [n, 1, sensors, s], device)?;
    Ok(x.reshape([n, sensors, 3, s, s]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn downsampling_averages_blocks_and_rounds() {
        // one 2 × 4 image, pooled by 2 → 1 × 2
        let mut img = vec![0u8; 2 * 4 * 3];
        for (i, v) in img.iter_mut().enumerate() {
            *v = (i * 10 % 250) as u8;
        }
        let (out, size) = downsample(&img, [2, 4], 2);
        assert_eq!(size, [1, 2]);
        let px = |r: usize, c: usize, k: usize| u32::from(img[(r * 4 + c) * 3 + k]);
        let expect = (px(0, 0, 1) + px(0, 1, 1) + px(1, 0, 1) + px(1, 1, 1) + 2) / 4;
        assert_eq!(u32::from(out[1]), expect);
        assert_eq!(&*downsample(&img, [2, 4], 1).0, img.as_slice());
    }

    #[test]
    fn digit_bytes_become_channel_first_in_unit_range() {
        let device = Device::flex();
        let bytes: Vec<u8> = (0..2 * 2 * 2 * 3).map(|i| (i * 11) as u8).collect();
        let x = digit_frames(&bytes, 1, 2, 2, &device).expect("fits");
        assert_eq!(x.dims(), [1, 2, 3, 2, 2]);
        let v: Vec<f32> = x.into_data().try_to_vec().expect("f32");
        // sensor 0, channel 1, pixel 0 is byte 1
        assert!((v[4] - crate::vision::crop::normalise(bytes[1])).abs() < 1e-6);
        assert!(digit_frames(&bytes[1..], 1, 2, 2, &device).is_err());
    }
}
