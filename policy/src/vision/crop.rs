//! Random-crop augmentation and image normalisation for the camera encoders.
//!
//! diffusion_policy (robomimic's `CropRandomizer`, with `eval_fixed_crop=True`) crops
//! each image to about 90 % of its size (76×76 of 84×84): a **random** crop per image at
//! training, the **centre** crop at evaluation. Every image of the batch (and every
//! time step) gets its own offset. Offsets here are drawn from an explicit [`CropRng`]
//! (SplitMix64), so a crop is deterministic given the seed, and the rng state can be
//! saved with a checkpoint for a bit-exact resume. The random top-left corner is uniform
//! over all `H − h + 1` rows and `W − w + 1` columns; the centre crop starts at
//! `⌊(H − h)/2⌋`, `⌊(W − w)/2⌋`.
//!
//! **Normalisation.** Camera images arrive as `[B, H, W, 3]` u8 (cgp-env's layout) and
//! leave as float `[B, 3, h, w]` with `v ↦ 2·v/255 − 1 ∈ [-1, 1]`: diffusion_policy
//! scales images to [0, 1] and its `get_image_range_normalizer` maps that to [-1, 1]; no
//! ImageNet statistics (robomimic's ResNet is trained from scratch there).

use burn::config::Config;
use burn::tensor::{Device, Tensor, TensorData};

/// Fraction of each side kept by the crop (diffusion_policy: 76 / 84 ≈ 0.905).
pub const CROP_RATIO: f64 = 0.9;

/// Why images could not be cropped.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum CropError {
    /// The byte buffer does not hold `batch × height × width × channels` bytes.
    #[error("image batch: {len} bytes, expected {expected} for shape {shape:?}")]
    Length {
        /// Bytes given.
        len: usize,
        /// Bytes the shape needs.
        expected: usize,
        /// `[batch, height, width, channels]`.
        shape: [usize; 4],
    },
    /// Images must be RGB.
    #[error("image batch: {channels} channels, expected 3 (RGB)")]
    Channels {
        /// Channels given.
        channels: usize,
    },
    /// The crop is empty or larger than the image.
    #[error("crop {crop:?} does not fit in images of {image:?} (height × width)")]
    TooLarge {
        /// `[height, width]` of the crop.
        crop: [usize; 2],
        /// `[height, width]` of the image.
        image: [usize; 2],
    },
}

/// The generator of crop offsets: the training code's SplitMix64 (small, seedable, and its
/// state is one `u64`, saved with a checkpoint to resume the same crop sequence).
pub type CropRng = crate::rng::SplitMix64;

/// Where the crops go.
#[derive(Debug)]
pub enum CropMode<'a> {
    /// Training: a random offset per image from the generator.
    Random(&'a mut CropRng),
    /// Evaluation: the centre crop.
    Center,
}

/// The crop size.
#[derive(Config, Debug, PartialEq, Eq)]
pub struct CropConfig {
    /// Crop height, px.
    pub height: usize,
    /// Crop width, px.
    pub width: usize,
}

impl CropConfig {
    /// The crop diffusion_policy would use for an `height × width` image:
    /// [`CROP_RATIO`] of each side, rounded (84×84 → 76×76, 90×160 → 81×144,
    /// 180×320 → 162×288).
    pub fn for_image(height: usize, width: usize) -> Self {
        let side = |len: usize| ((len as f64 * CROP_RATIO).round() as usize).clamp(1, len.max(1));
        Self::new(side(height), side(width))
    }

    /// The top-left corner `[top, left]` of each of `count` crops of an
    /// `image = [height, width]` image.
    ///
    /// # Errors
    /// [`CropError::TooLarge`] if the crop is empty or does not fit.
    pub fn offsets(
        &self,
        image: [usize; 2],
        count: usize,
        mode: CropMode<'_>,
    ) -> Result<Vec<[usize; 2]>, CropError> {
        let [h, w] = image;
        if self.height == 0 || self.width == 0 || self.height > h || self.width > w {
            return Err(CropError::TooLarge {
                crop: [self.height, self.width],
                image,
            });
        }
        let (slack_h, slack_w) = (h - self.height, w - self.width);
        Ok(match mode {
            CropMode::Center => vec![[slack_h / 2, slack_w / 2]; count],
            CropMode::Random(rng) => (0..count)
                .map(|_| [rng.below(slack_h + 1), rng.below(slack_w + 1)])
                .collect(),
        })
    }

    /// Crops a `[batch, height, width, 3]` u8 batch and returns it as normalised float
    /// `[batch, 3, crop height, crop width]` on `device` (see the module doc).
    ///
    /// # Errors
    /// [`CropError`] naming the bad length, channel count or crop size.
    pub fn apply(
        &self,
        images: &[u8],
        shape: [usize; 4],
        mode: CropMode<'_>,
        device: &Device,
    ) -> Result<Tensor<4>, CropError> {
        let [batch, h, w, channels] = shape;
        if channels != 3 {
            return Err(CropError::Channels { channels });
        }
        let expected = batch * h * w * channels;
        if images.len() != expected {
            return Err(CropError::Length {
                len: images.len(),
                expected,
                shape,
            });
        }
        let offsets = self.offsets([h, w], batch, mode)?;
        let (ch, cw) = (self.height, self.width);
        let mut out = vec![0.0f32; batch * 3 * ch * cw];
        for (b, [top, left]) in offsets.into_iter().enumerate() {
            let image = &images[b * h * w * 3..(b + 1) * h * w * 3];
            let dst = &mut out[b * 3 * ch * cw..(b + 1) * 3 * ch * cw];
            for r in 0..ch {
                let row = &image[((top + r) * w + left) * 3..((top + r) * w + left + cw) * 3];
                for (c, px) in row.chunks_exact(3).enumerate() {
                    for (k, &v) in px.iter().enumerate() {
                        dst[(k * ch + r) * cw + c] = normalise(v);
                    }
                }
            }
        }
        Ok(Tensor::from_data(
            TensorData::new(out, [batch, 3, ch, cw]),
            device,
        ))
    }

    /// Crops a float `[batch, channels, height, width]` tensor already on its device
    /// (no normalisation), one offset per image.
    ///
    /// # Errors
    /// [`CropError::TooLarge`] if the crop does not fit.
    pub fn apply_tensor(
        &self,
        images: Tensor<4>,
        mode: CropMode<'_>,
    ) -> Result<Tensor<4>, CropError> {
        let [batch, _, h, w] = images.dims();
        let offsets = self.offsets([h, w], batch, mode)?;
        let crops = offsets
            .into_iter()
            .enumerate()
            .map(|(b, [top, left])| {
                images
                    .clone()
                    .narrow(0, b, 1)
                    .narrow(2, top, self.height)
                    .narrow(3, left, self.width)
            })
            .collect();
        Ok(Tensor::cat(crops, 0))
    }
}

/// `v ↦ 2·v/255 − 1`.
pub fn normalise(v: u8) -> f32 {
    f32::from(v) * (2.0 / 255.0) - 1.0
}

/// A `[batch, height, width, 3]` u8 batch as normalised float `[batch, 3, height, width]`,
/// uncropped (e.g. Digit360 tactile images).
///
/// # Errors
/// [`CropError`] naming the bad length or channel count.
pub fn to_tensor(
    images: &[u8],
    shape: [usize; 4],
    device: &Device,
) -> Result<Tensor<4>, CropError> {
    CropConfig::new(shape[1], shape[2]).apply(images, shape, CropMode::Center, device)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::default_device;

    /// A batch whose pixel value encodes (image, row, column, channel).
    fn ramp(batch: usize, h: usize, w: usize) -> Vec<u8> {
        (0..batch * h * w * 3)
            .map(|i| ((i * 7 + i / 3) % 256) as u8)
            .collect()
    }

    fn values(t: Tensor<4>) -> Vec<f32> {
        t.into_data().try_to_vec().expect("f32")
    }

    /// The reference crop of one image straight from the bytes.
    fn reference(
        images: &[u8],
        shape: [usize; 4],
        b: usize,
        at: [usize; 2],
        crop: [usize; 2],
    ) -> Vec<f32> {
        let [_, h, w, _] = shape;
        let mut out = Vec::new();
        for k in 0..3 {
            for r in 0..crop[0] {
                for c in 0..crop[1] {
                    out.push(normalise(
                        images[((b * h + at[0] + r) * w + at[1] + c) * 3 + k],
                    ));
                }
            }
        }
        out
    }

    #[test]
    fn centre_crop_is_exact_and_normalised() {
        let device = default_device();
        let shape = [2, 9, 12, 3];
        let images = ramp(2, 9, 12);
        let crop = CropConfig::new(5, 8);
        let t = crop
            .apply(&images, shape, CropMode::Center, &device)
            .expect("crop");
        assert_eq!(t.dims(), [2, 3, 5, 8]);
        let got = values(t);
        let mut expected = reference(&images, shape, 0, [2, 2], [5, 8]);
        expected.extend(reference(&images, shape, 1, [2, 2], [5, 8]));
        assert_eq!(got, expected);
        assert_eq!((normalise(0), normalise(255)), (-1.0, 1.0));
        // The tensor path agrees with the byte path.
        let full = to_tensor(&images, shape, &device).expect("full");
        let again = crop.apply_tensor(full, CropMode::Center).expect("crop");
        assert_eq!(values(again), got);
    }

    #[test]
    fn random_crop_is_deterministic_for_a_seed_and_in_bounds() {
        let device = default_device();
        let shape = [16, 10, 10, 3];
        let images = ramp(16, 10, 10);
        let crop = CropConfig::new(7, 6);
        let run = |seed| {
            let mut rng = CropRng::new(seed);
            let offsets = crop
                .offsets([10, 10], 16, CropMode::Random(&mut rng))
                .expect("fits");
            let mut rng = CropRng::new(seed);
            let t = crop
                .apply(&images, shape, CropMode::Random(&mut rng), &device)
                .expect("crop");
            (offsets, values(t), rng.state())
        };
        let (a, ta, state) = run(7);
        assert_eq!(run(7), (a.clone(), ta.clone(), state));
        assert_ne!(run(8).0, a, "another seed, other offsets");
        assert!(a.iter().all(|&[t, l]| t <= 3 && l <= 4), "{a:?}");
        assert!(
            a.iter().any(|o| *o != a[0]),
            "offsets vary across the batch: {a:?}"
        );
        for (b, at) in a.iter().enumerate() {
            let n = 3 * 7 * 6;
            assert_eq!(
                ta[b * n..(b + 1) * n],
                reference(&images, shape, b, *at, [7, 6])
            );
        }
    }

    #[test]
    fn bad_input_is_named() {
        let device = default_device();
        let crop = CropConfig::new(5, 5);
        let images = ramp(1, 4, 8);
        assert_eq!(
            crop.apply(&images, [1, 4, 8, 3], CropMode::Center, &device)
                .err(),
            Some(CropError::TooLarge {
                crop: [5, 5],
                image: [4, 8]
            })
        );
        assert!(matches!(
            crop.apply(&images[1..], [1, 4, 8, 3], CropMode::Center, &device),
            Err(CropError::Length { expected: 96, .. })
        ));
        assert_eq!(
            crop.apply(&images, [1, 4, 6, 4], CropMode::Center, &device)
                .err(),
            Some(CropError::Channels { channels: 4 })
        );
        assert_eq!(CropConfig::for_image(84, 84), CropConfig::new(76, 76));
        assert_eq!(CropConfig::for_image(90, 160), CropConfig::new(81, 144));
        assert_eq!(CropConfig::for_image(180, 320), CropConfig::new(162, 288));
    }
}
