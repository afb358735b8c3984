//! The Digit360 tactile-image VAE (paper Sec. III.E: "a per-sensor design with shared
//! 2D ResNet-style encoder-decoder weights ... a convolutional stem followed by strided
//! residual blocks and global pooling, while the decoder mirrors this structure with
//! progressive upsampling and residual refinement. A final convolutional layer
//! reconstructs the RGB tactile image").
//!
//! Sizes from the paper's task table: 4 sensors × RGB 72 × 72, 20 latent dims per
//! sensor (80 in total), KL weight 5e-5. The widths (32/64/128) are ours.
//!
//! Pixel range: images are floats in **[-1, 1]** (u8 / 127.5 − 1, as latent diffusion
//! normalises its autoencoder inputs); [`images_from_u8`] converts. The decoder's last
//! conv is linear (no tanh), trained by MSE against the [-1, 1] target.
//!
//! Sizes that are not a multiple of 2^stages decode to ⌈size / 2^stages⌉ · 2^stages
//! and are centre-cropped (72 with three stages: 9 → 18 → 36 → 72, exact).
//!
//! **Input pooling** (`input_pool` p, default 1 = the paper's): the VAE works on the
//! images average-pooled p × p (72 → 18 at p = 4), the cost of every conv divided by p².
//! It is trained to reconstruct the pooled image; [`ImageVae::decode`] and
//! [`ImageVae::forward`] still return full-size images (each pooled pixel repeated
//! p × p), so every caller sees the sensor's size and an image error against the
//! observed frame includes what the pooling lost.

use burn::config::Config;
use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig, ConvTranspose2d, ConvTranspose2dConfig};
use burn::nn::{GroupNorm, GroupNormConfig, Linear, LinearConfig, PaddingConfig2d};
use burn::tensor::{Device, Tensor, TensorData};

use super::VaeOutput;
use super::loss::{VaeLoss, reparameterize, vae_loss};
use crate::mlp::Activation;
use crate::resnet1d::{ModelError, check_groups};
use crate::rng::SplitMix64;

/// Converts interleaved u8 images `[batch, sensors, size, size, 3]` to floats in [-1, 1].
///
/// # Errors
/// [`ModelError::Shape`] when `bytes` does not hold `batch · sensors · size² · 3` values.
pub fn images_from_u8(
    bytes: &[u8],
    shape: [usize; 5],
    device: &Device,
) -> Result<Tensor<5>, ModelError> {
    let n: usize = shape.iter().product();
    if bytes.len() != n || n == 0 {
        return Err(ModelError::Shape {
            module: "images_from_u8",
            expected: format!("{n} bytes for {shape:?}"),
            got: vec![bytes.len()],
        });
    }
    let floats: Vec<f32> = bytes.iter().map(|&b| f32::from(b) / 127.5 - 1.0).collect();
    Ok(Tensor::from_data(TensorData::new(floats, shape), device))
}

/// A 2D basic residual block: conv3×3(stride) → GN → act → conv3×3 → GN, plus a skip
/// (1×1 strided conv + GN when the shape changes), then act.
#[derive(Module, Debug)]
struct ResidualBlock2d {
    conv1: Conv2d,
    norm1: GroupNorm,
    conv2: Conv2d,
    norm2: GroupNorm,
    skip: Option<(Conv2d, GroupNorm)>,
    #[module(skip)]
    activation: Activation,
}

impl ResidualBlock2d {
    fn new(cin: usize, cout: usize, stride: usize, cfg: &ImageVaeConfig, device: &Device) -> Self {
        let conv = |cin, stride| {
            Conv2dConfig::new([cin, cout], [3, 3])
                .with_stride([stride, stride])
                .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                .init(device)
        };
        let norm = || GroupNormConfig::new(cfg.groups, cout).init(device);
        ResidualBlock2d {
            conv1: conv(cin, stride),
            norm1: norm(),
            conv2: conv(cout, 1),
            norm2: norm(),
            skip: (stride != 1 || cin != cout).then(|| {
                let c = Conv2dConfig::new([cin, cout], [1, 1])
                    .with_stride([stride, stride])
                    .init(device);
                (c, norm())
            }),
            activation: cfg.activation,
        }
    }

    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let act = self.activation;
        let h = act.apply(self.norm1.forward(self.conv1.forward(x.clone())));
        let h = self.norm2.forward(self.conv2.forward(h));
        let skip = match &self.skip {
            Some((conv, norm)) => norm.forward(conv.forward(x)),
            None => x,
        };
        act.apply(h + skip)
    }
}

#[derive(Module, Debug)]
struct UpStage2d {
    up: ConvTranspose2d,
    norm: GroupNorm,
    refine: ResidualBlock2d,
}

/// Sizes and the KL weight of an [`ImageVae`].
#[derive(Config, Debug)]
pub struct ImageVaeConfig {
    /// Fingertip sensors (Allegro + Digit360: 4).
    #[config(default = 4)]
    pub num_sensors: usize,
    /// Image side in pixels (paper: 72).
    #[config(default = 72)]
    pub image_size: usize,
    /// Average-pooling factor of the input (1: none); must divide `image_size`.
    #[config(default = 1)]
    pub input_pool: usize,
    /// Latent dims per sensor (paper: 20, so 80 in total).
    #[config(default = 20)]
    pub latent_per_sensor: usize,
    /// KL weight (paper: 5e-5 for Digit360).
    #[config(default = 5e-5)]
    pub kl_weight: f64,
    /// Stem channels (a 3×3 stride-1 conv).
    #[config(default = 32)]
    pub stem_channels: usize,
    /// Encoder stage channels, each stage a stride-2 residual block.
    #[config(default = "vec![32, 64, 128]")]
    pub encoder_channels: Vec<usize>,
    /// Decoder stage channels, each stage a stride-2 transposed conv + residual block.
    #[config(default = "vec![128, 64, 32]")]
    pub decoder_channels: Vec<usize>,
    /// GroupNorm groups.
    #[config(default = 8)]
    pub groups: usize,
    /// Nonlinearity.
    #[config(default = "Activation::Mish")]
    pub activation: Activation,
}

/// See [`ImageVaeConfig`]. One encoder and one decoder, shared by all sensors.
#[derive(Module, Debug)]
pub struct ImageVae {
    stem: Conv2d,
    stem_norm: GroupNorm,
    enc_blocks: Vec<ResidualBlock2d>,
    enc_head: Linear,
    project: Linear,
    dec_stages: Vec<UpStage2d>,
    out_conv: Conv2d,
    #[module(skip)]
    activation: Activation,
    num_sensors: usize,
    image_size: usize,
    input_pool: usize,
    latent_per_sensor: usize,
    base_size: usize,
    base_channels: usize,
    kl_weight: f64,
}

impl ImageVaeConfig {
    /// Checks the sizes.
    ///
    /// # Errors
    /// [`ModelError`] naming the bad field or width.
    pub fn validate(&self) -> Result<(), ModelError> {
        let module = "ImageVae";
        for (field, v) in [
            ("num_sensors", self.num_sensors),
            ("image_size", self.image_size),
            ("input_pool", self.input_pool),
            ("latent_per_sensor", self.latent_per_sensor),
            ("encoder_channels", self.encoder_channels.len()),
            ("decoder_channels", self.decoder_channels.len()),
        ] {
            if v == 0 {
                return Err(ModelError::Empty {
                    module,
                    field,
                    value: "0".into(),
                });
            }
        }
        if !(self.kl_weight.is_finite() && self.kl_weight >= 0.0) {
            let value = format!("{}", self.kl_weight);
            return Err(ModelError::Empty {
                module,
                field: "kl_weight",
                value,
            });
        }
        if self.image_size % self.input_pool != 0 {
            return Err(ModelError::Shape {
                module,
                expected: format!("an input_pool that divides image_size {}", self.image_size),
                got: vec![self.input_pool],
            });
        }
        let mut widths = vec![self.stem_channels];
        widths.extend(&self.encoder_channels);
        widths.extend(&self.decoder_channels);
        check_groups(module, self.groups, &widths)
    }

    /// Side of the images the networks see: image_size / input_pool.
    pub fn pooled_size(&self) -> usize {
        self.image_size / self.input_pool.max(1)
    }

    /// Side of the compact decoder map: ⌈pooled_size / 2^stages⌉.
    pub fn base_size(&self) -> usize {
        let factor = 1usize << self.decoder_channels.len().min(20);
        self.pooled_size().div_ceil(factor).max(1)
    }

    /// Initialises the VAE (call [`Self::validate`] first for untrusted configs).
    pub fn init(&self, device: &Device) -> ImageVae {
        let mut cin = self.stem_channels;
        let enc_blocks = self
            .encoder_channels
            .iter()
            .map(|&cout| {
                let b = ResidualBlock2d::new(cin, cout, 2, self, device);
                cin = cout;
                b
            })
            .collect();
        let enc_head = LinearConfig::new(cin, 2 * self.latent_per_sensor).init(device);
        let base_channels = self.decoder_channels.first().copied().unwrap_or(1);
        let base = self.base_size();
        let mut cin = base_channels;
        let dec_stages = self
            .decoder_channels
            .iter()
            .map(|&cout| {
                let s = UpStage2d {
                    up: ConvTranspose2dConfig::new([cin, cout], [4, 4])
                        .with_stride([2, 2])
                        .with_padding([1, 1])
                        .init(device),
                    norm: GroupNormConfig::new(self.groups, cout).init(device),
                    refine: ResidualBlock2d::new(cout, cout, 1, self, device),
                };
                cin = cout;
                s
            })
            .collect();
        ImageVae {
            stem: Conv2dConfig::new([3, self.stem_channels], [3, 3])
                .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                .init(device),
            stem_norm: GroupNormConfig::new(self.groups, self.stem_channels).init(device),
            enc_blocks,
            enc_head,
            project: LinearConfig::new(self.latent_per_sensor, base_channels * base * base)
                .init(device),
            dec_stages,
            out_conv: Conv2dConfig::new([cin, 3], [3, 3])
                .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                .init(device),
            activation: self.activation,
            num_sensors: self.num_sensors,
            image_size: self.image_size,
            input_pool: self.input_pool.max(1),
            latent_per_sensor: self.latent_per_sensor,
            base_size: base,
            base_channels,
            kl_weight: self.kl_weight,
        }
    }
}

impl ImageVae {
    /// Encodes every sensor image with the shared encoder.
    ///
    /// # Shapes
    /// - `x`: `[batch, sensors, size, size, 3]` in [-1, 1] → mu and logvar
    ///   `[batch, sensors · latent_per_sensor]` (sensor-major: sensor 0's dims first).
    pub fn encode(&self, x: Tensor<5>) -> (Tensor<2>, Tensor<2>) {
        self.encode_pooled(self.pool(x))
    }

    /// Average-pools `[batch, sensors, size, size, 3]` to the side the networks see.
    fn pool(&self, x: Tensor<5>) -> Tensor<5> {
        let p = self.input_pool;
        if p == 1 {
            return x;
        }
        let [batch, sensors, h, w, c] = x.dims();
        let x = x.reshape([batch * sensors, h, w, c]).permute([0, 3, 1, 2]);
        crate::conv2d::mean_pool_exact(x, p)
            .permute([0, 2, 3, 1])
            .reshape([batch, sensors, h / p, w / p, c])
    }

    /// Repeats each pixel of `[batch, sensors, s, s, 3]` p × p times.
    fn unpool(&self, x: Tensor<5>) -> Tensor<5> {
        let p = self.input_pool;
        if p == 1 {
            return x;
        }
        let [batch, sensors, i, j, c] = x.dims();
        x.permute([0, 1, 4, 2, 3])
            .reshape([batch * sensors * c * i, 1, j, 1])
            .repeat_dim(1, p)
            .repeat_dim(3, p)
            .reshape([batch, sensors, c, i * p, j * p])
            .permute([0, 1, 3, 4, 2])
    }

    fn encode_pooled(&self, x: Tensor<5>) -> (Tensor<2>, Tensor<2>) {
        let [batch, sensors, h, w, c] = x.dims();
        let x = x.reshape([batch * sensors, h, w, c]).permute([0, 3, 1, 2]);
        let mut f = self
            .activation
            .apply(self.stem_norm.forward(self.stem.forward(x)));
        for block in &self.enc_blocks {
            f = block.forward(f);
        }
        let [n, ch, _, _] = f.dims();
        let stats = self
            .enc_head
            .forward(f.mean_dim(3).mean_dim(2).reshape([n, ch]));
        let m = self.latent_per_sensor;
        let mu = stats.clone().narrow(1, 0, m).reshape([batch, sensors * m]);
        let logvar = stats.narrow(1, m, m).reshape([batch, sensors * m]);
        (mu, logvar)
    }

    /// The posterior mean h_t (the 80-dim latent CGP diffuses).
    ///
    /// # Shapes
    /// - `x`: `[batch, sensors, size, size, 3]` → `[batch, sensors · latent_per_sensor]`.
    pub fn encode_mean(&self, x: Tensor<5>) -> Tensor<2> {
        self.encode(x).0
    }

    /// Decodes latents to images with the shared decoder.
    ///
    /// # Shapes
    /// - `h`: `[batch, sensors · latent_per_sensor]` → `[batch, sensors, size, size, 3]`.
    pub fn decode(&self, h: Tensor<2>) -> Tensor<5> {
        self.unpool(self.decode_pooled(h))
    }

    /// [`Self::decode`] at the pooled side: `[batch, sensors, size / p, size / p, 3]`.
    fn decode_pooled(&self, h: Tensor<2>) -> Tensor<5> {
        let batch = h.dims()[0];
        let (s, m, b) = (self.num_sensors, self.latent_per_sensor, self.base_size);
        let h = h.reshape([batch * s, m]);
        let mut x = self.activation.apply(self.project.forward(h)).reshape([
            batch * s,
            self.base_channels,
            b,
            b,
        ]);
        for stage in &self.dec_stages {
            let up = self
                .activation
                .apply(stage.norm.forward(stage.up.forward(x)));
            x = stage.refine.forward(up);
        }
        let x = self.out_conv.forward(x);
        let size = self.image_size / self.input_pool;
        let offset = (x.dims()[2] - size) / 2;
        x.narrow(2, offset, size)
            .narrow(3, offset, size)
            .permute([0, 2, 3, 1])
            .reshape([batch, s, size, size, 3])
    }

    /// Encodes, samples by reparameterisation (ε from `noise`) and decodes.
    ///
    /// # Shapes
    /// - `x`: `[batch, sensors, size, size, 3]` → recon of the same shape, mu and logvar
    ///   `[batch, sensors · latent_per_sensor]`.
    pub fn forward(&self, x: Tensor<5>, noise: &mut SplitMix64) -> VaeOutput<5> {
        let (mu, logvar) = self.encode(x);
        let h = reparameterize(mu.clone(), logvar.clone(), noise);
        VaeOutput {
            recon: self.decode(h),
            mu,
            logvar,
        }
    }

    /// The training loss `recon MSE + kl_weight · KL` (KL summed over all
    /// sensors' latent dims) with the configured weight; with input pooling the
    /// reconstruction is scored against the pooled image.
    ///
    /// # Shapes
    /// - `x`: `[batch, sensors, size, size, 3]`.
    pub fn loss(&self, x: Tensor<5>, noise: &mut SplitMix64) -> VaeLoss {
        let x = self.pool(x);
        let (mu, logvar) = self.encode_pooled(x.clone());
        let h = reparameterize(mu.clone(), logvar.clone(), noise);
        vae_loss(self.decode_pooled(h), x, mu, logvar, self.kl_weight)
    }

    /// Total latent width (sensors · latent_per_sensor).
    pub fn latent_dim(&self) -> usize {
        self.num_sensors * self.latent_per_sensor
    }

    /// Checks an input shape `[B, sensors, size, size, 3]`.
    ///
    /// # Errors
    /// [`ModelError::Shape`] with the expected and given shapes.
    pub fn check_input(&self, dims: [usize; 5]) -> Result<(), ModelError> {
        let s = self.image_size;
        if dims[0] == 0 || dims[1..] != [self.num_sensors, s, s, 3] {
            return Err(ModelError::Shape {
                module: "ImageVae",
                expected: format!("[B, {}, {s}, {s}, 3]", self.num_sensors),
                got: dims.to_vec(),
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::default_device;
    use burn::tensor::Distribution;

    fn small() -> ImageVaeConfig {
        ImageVaeConfig::new()
            .with_stem_channels(8)
            .with_encoder_channels(vec![8, 16, 16])
            .with_decoder_channels(vec![16, 16, 8])
    }

    #[test]
    fn digit360_vae_shapes() {
        let device = default_device();
        let config = small();
        assert!(config.validate().is_ok());
        assert_eq!(config.base_size(), 9);
        let vae = config.init(&device);
        assert_eq!(vae.latent_dim(), 80);
        let x = Tensor::<5>::random([2, 4, 72, 72, 3], Distribution::Uniform(-1.0, 1.0), &device);
        let out = vae.forward(x.clone(), &mut SplitMix64::new(1));
        assert_eq!(out.recon.dims(), [2, 4, 72, 72, 3]);
        assert_eq!(out.mu.dims(), [2, 80]);
        assert_eq!(out.logvar.dims(), [2, 80]);
        assert_eq!(
            vae.decode(vae.encode_mean(x.clone())).dims(),
            [2, 4, 72, 72, 3]
        );
        let total: Vec<f32> = vae
            .loss(x, &mut SplitMix64::new(1))
            .total
            .into_data()
            .try_to_vec()
            .expect("f32");
        assert!(total[0].is_finite());
        assert!(vae.check_input([1, 4, 72, 72, 3]).is_ok());
        assert!(vae.check_input([1, 3, 72, 72, 3]).is_err());
    }

    #[test]
    fn sensors_share_weights_and_are_encoded_independently() {
        let device = default_device();
        let vae = small()
            .with_image_size(20)
            .with_num_sensors(2)
            .init(&device);
        let a = Tensor::<4>::random([1, 20, 20, 3], Distribution::Uniform(-1.0, 1.0), &device);
        let b = Tensor::<4>::random([1, 20, 20, 3], Distribution::Uniform(-1.0, 1.0), &device);
        let ab = Tensor::stack::<5>(vec![a.clone(), b.clone()], 1);
        let ba = Tensor::stack::<5>(vec![b, a], 1);
        let m_ab: Vec<f32> = vae.encode_mean(ab).into_data().try_to_vec().expect("f32");
        let m_ba: Vec<f32> = vae.encode_mean(ba).into_data().try_to_vec().expect("f32");
        // Swapping the sensors swaps the halves of the latent.
        for i in 0..20 {
            assert!((m_ab[i] - m_ba[20 + i]).abs() < 1e-5);
            assert!((m_ab[20 + i] - m_ba[i]).abs() < 1e-5);
        }
        // 20 is not a multiple of 8: decoded at 24 and centre-cropped.
        assert_eq!(
            vae.decode(Tensor::<2>::zeros([3, 40], &device)).dims(),
            [3, 2, 20, 20, 3]
        );
    }

    #[test]
    fn input_pooling_averages_and_decodes_to_the_full_size() {
        let device = default_device();
        let config = small()
            .with_image_size(16)
            .with_num_sensors(1)
            .with_input_pool(4);
        assert!(config.validate().is_ok());
        assert_eq!(config.pooled_size(), 4);
        assert!(matches!(
            config.clone().with_input_pool(3).validate(),
            Err(ModelError::Shape { got, .. }) if got == vec![3]
        ));
        let vae = config.init(&device);
        // Pooling a 16 × 16 ramp averages each 4 × 4 block; unpooling repeats it.
        let ramp: Vec<f32> = (0..16 * 16 * 3).map(|v| v as f32).collect();
        let x = Tensor::<5>::from_data(TensorData::new(ramp, [1, 1, 16, 16, 3]), &device);
        let pooled = vae.pool(x.clone());
        assert_eq!(pooled.dims(), [1, 1, 4, 4, 3]);
        let v: Vec<f32> = pooled.clone().into_data().try_to_vec().expect("f32");
        // block (0, 0), channel 0: rows 0..4, cols 0..4 of channel 0.
        let mean00 = (0..4)
            .flat_map(|r| (0..4).map(move |c| ((r * 16 + c) * 3) as f32))
            .sum::<f32>()
            / 16.0;
        assert!((v[0] - mean00).abs() < 1e-3, "{} vs {mean00}", v[0]);
        let back: Vec<f32> = vae.unpool(pooled).into_data().try_to_vec().expect("f32");
        assert_eq!(back.len(), 16 * 16 * 3);
        assert_eq!(back[0], v[0]);
        assert_eq!(back[(3 * 16 + 3) * 3], v[0]);
        assert_eq!(back[4 * 3], v[3]);
        // The decoder answers at the sensor's size; the loss is finite.
        let h = vae.encode_mean(x.clone() / 768.0);
        assert_eq!(vae.decode(h).dims(), [1, 1, 16, 16, 3]);
        let total: Vec<f32> = vae
            .loss(x / 768.0, &mut SplitMix64::new(1))
            .total
            .into_data()
            .try_to_vec()
            .expect("f32");
        assert!(total[0].is_finite());
    }

    #[test]
    fn u8_images_map_to_minus_one_one() {
        let device = default_device();
        let bytes = [0u8, 255, 0, 255, 0, 255];
        let t = images_from_u8(&bytes, [1, 1, 1, 2, 3], &device).expect("fits");
        let v: Vec<f32> = t.into_data().try_to_vec().expect("f32");
        assert_eq!(v, vec![-1.0, 1.0, -1.0, 1.0, -1.0, 1.0]);
        let err = images_from_u8(&bytes, [1, 1, 2, 2, 3], &device);
        assert!(matches!(err, Err(ModelError::Shape { got, .. }) if got == vec![6]));
    }
}
