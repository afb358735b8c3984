//! What both training and inference do to observations before the networks see them:
//! the min-max normalisers of a run ([`Normalizers`], saved in every checkpoint), the raw
//! observation windows ([`RawObs`]: a training batch and a live
//! [`cgp_env::observation::ObservationHistory`] both reduce to one), and the camera
//! pipeline ([`ImagePipeline`]) that pools, crops and normalises them into an
//! [`ObsBatch`].
//!
//! **Normalisation** (diffusion_policy's `LinearNormalizer`, mode `limits`):
//! - state, target and the task's object features: per dimension onto [−1, 1];
//! - taxel forces: per force component (normal, shear-x, shear-y) over all taxels, so that
//!   a taxel that is rarely touched is not blown up to full range by its own tiny maximum;
//! - camera images and Digit360 images: `v ↦ 2·v/255 − 1` (no statistics);
//! - CGP's tactile latents and mapping residuals get their own normalisers once the VAE is
//!   trained.
//!
//! Camera images are average-pooled by the profile's `downsample` factor (rounded back to
//! u8), then cropped (random at training, centre at inference) by
//! [`crate::vision::CropConfig`].

use burn::tensor::{Device, Tensor, TensorData};
use cgp_data::{OBJECT_STATE, STATE, TACTILE};
use serde::{Deserialize, Serialize};

use crate::methods::build::{DataSpec, RunConfig, TactileSpec};
use crate::methods::denoiser::{ObsBatch, TactileBatch};
use crate::normalizer::{MinMaxNormalizer, NormalizerError};
use crate::rng::SplitMix64;
use crate::vision::{CropConfig, CropError, CropMode};

/// Errors of preprocessing, naming the key at fault.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PreprocessError {
    /// A normaliser could not be fitted or applied.
    #[error(transparent)]
    Normalizer(#[from] NormalizerError),
    /// Images could not be cropped.
    #[error(transparent)]
    Crop(#[from] CropError),
    /// A buffer of a shape or type the model cannot use.
    #[error("data/{key}: {reason}")]
    Shape {
        /// The key.
        key: String,
        /// What is wrong.
        reason: String,
    },
}

fn shape_err(key: &str, reason: impl Into<String>) -> PreprocessError {
    PreprocessError::Shape {
        key: key.to_owned(),
        reason: reason.into(),
    }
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
    /// The task's object features (per dimension; the object-state track only).
    #[serde(default)]
    pub object_state: Option<MinMaxNormalizer>,
    /// CGP: the tactile latents h (per dimension), fitted after the VAE stage.
    #[serde(default)]
    pub latent: Option<MinMaxNormalizer>,
    /// CGP: the mapping's label (residual Δ or target), fitted on the training pairs.
    #[serde(default)]
    pub mapping: Option<MinMaxNormalizer>,
}

/// Fits a normaliser of width `dim` on an f32 buffer.
///
/// # Errors
/// [`NormalizerError`] for a ragged buffer or a non-finite value (named by row and column).
pub fn fit(key: &str, values: &[f32], dim: usize) -> Result<MinMaxNormalizer, PreprocessError> {
    let v: Vec<f64> = values.iter().map(|&x| f64::from(x)).collect();
    Ok(MinMaxNormalizer::fit(key, &v, dim)?)
}

/// Normalises an f32 buffer in place.
///
/// # Errors
/// [`NormalizerError::BadShape`] for a ragged buffer.
pub fn apply(norm: &MinMaxNormalizer, values: &mut [f32]) -> Result<(), PreprocessError> {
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
pub fn unapply(norm: &MinMaxNormalizer, values: &mut [f32]) -> Result<(), PreprocessError> {
    let mut v: Vec<f64> = values.iter().map(|&x| f64::from(x)).collect();
    norm.unnormalize(&mut v)?;
    for (dst, src) in values.iter_mut().zip(v) {
        *dst = src as f32;
    }
    Ok(())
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
    /// `[batch · frames · object_dim]` normalised object features (object-state track).
    pub object_state: Option<std::borrow::Cow<'a, [f32]>>,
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
    /// The pipeline of a run: its profile's pooling factor and crop.
    pub fn of_run(run: &RunConfig) -> Self {
        Self {
            downsample: run.downsample(),
            crop: run.crop_size(),
        }
    }

    /// Converts raw windows into an [`ObsBatch`] on `device`; `rng` draws random crops
    /// (training), `None` takes the centre crop (inference).
    ///
    /// # Errors
    /// [`PreprocessError`] for buffers that do not fit their shapes.
    pub fn obs_batch(
        &self,
        raw: &RawObs<'_>,
        spec: &DataSpec,
        mut rng: Option<&mut SplitMix64>,
        device: &Device,
    ) -> Result<ObsBatch, PreprocessError> {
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
        let object_state = match (&raw.object_state, spec.object_state) {
            (Some(v), Some(dim)) => Some(tensor(v, vec![b, t, dim], device, OBJECT_STATE)?),
            (None, None) => None,
            (Some(_), None) => {
                return Err(shape_err(
                    OBJECT_STATE,
                    "object features given, but the model observes none",
                ));
            }
            (None, Some(dim)) => {
                return Err(shape_err(
                    OBJECT_STATE,
                    format!("the model observes {dim} object features and none were given"),
                ));
            }
        };
        Ok(ObsBatch {
            images,
            tactile,
            object_state,
            state,
        })
    }
}

/// An f32 buffer as a tensor of `shape`, checking the length.
///
/// # Errors
/// [`PreprocessError::Shape`] naming `key`.
pub fn tensor<const D: usize>(
    values: &[f32],
    shape: Vec<usize>,
    device: &Device,
    key: &str,
) -> Result<Tensor<D>, PreprocessError> {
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
) -> Result<Tensor<6>, PreprocessError> {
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

/// Digit360 bytes `[n, sensors, s, s, 3]` as the VAE's input `[n, sensors, s, s, 3]` in
/// [−1, 1] (channels last, as [`crate::vae::image::ImageVae`] takes them).
///
/// # Errors
/// [`PreprocessError::Shape`] for a buffer of the wrong length.
pub fn digit_frames(
    bytes: &[u8],
    n: usize,
    sensors: usize,
    s: usize,
    device: &Device,
) -> Result<Tensor<5>, PreprocessError> {
    if bytes.len() != n * sensors * s * s * 3 {
        return Err(shape_err(
            TACTILE,
            format!(
                "{} bytes do not fill {n} × {sensors} images of {s} × {s} × 3",
                bytes.len()
            ),
        ));
    }
    let values: Vec<f32> = bytes
        .iter()
        .map(|&v| crate::vision::crop::normalise(v))
        .collect();
    Ok(Tensor::from_data(
        TensorData::new(values, [n, sensors, s, s, 3]),
        device,
    ))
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
    fn digit_bytes_become_channel_first_for_the_encoder_and_last_for_the_vae() {
        let device = Device::flex();
        let bytes: Vec<u8> = (0..2 * 2 * 2 * 3).map(|i| (i * 11) as u8).collect();
        // the denoiser's tactile branch: channels first
        let x = digit_tensor(&bytes, [1, 1, 2, 2], &device).expect("fits");
        assert_eq!(x.dims(), [1, 1, 2, 3, 2, 2]);
        let v: Vec<f32> = x.into_data().try_to_vec().expect("f32");
        // sensor 0, channel 1, pixel 0 is byte 1
        assert!((v[4] - crate::vision::crop::normalise(bytes[1])).abs() < 1e-6);
        // the VAE: channels last, byte for byte
        let x = digit_frames(&bytes, 1, 2, 2, &device).expect("fits");
        assert_eq!(x.dims(), [1, 2, 2, 2, 3]);
        let v: Vec<f32> = x.into_data().try_to_vec().expect("f32");
        assert!((v[1] - crate::vision::crop::normalise(bytes[1])).abs() < 1e-6);
        assert!(digit_frames(&bytes[1..], 1, 2, 2, &device).is_err());
    }
}
