//! The CGP model (paper Sec. III): the shared [`Denoiser`] generating
//! Y = [x, h] (actual states and tactile latents; window row r holds step t − T_o + 2 + r,
//! so the rows from T_o − 1 on are the paper's x_{t+1:…}, h_{t+1:…}), the
//! KL-regularised tactile VAE whose encoder E gives h and whose decoder G turns ĥ back into
//! tactile, and the contact-consistency mapping M_φ that turns each predicted (x̂, û) into
//! a controller target.
//!
//! Training runs in the paper's order, each stage with its own objective and the earlier
//! stages frozen: the VAE (reconstruction + KL), then the mapping (on VAE-reconstructed
//! tactile, so it sees at training what it sees at inference), then the denoiser (ε-MSE on
//! Y built with the frozen encoder's means).

use std::ops::Range;

use burn::config::Config;
use burn::module::Module;
use burn::tensor::{Device, Tensor};

use super::denoiser::{Denoiser, DenoiserConfig};
use crate::mapping::{Mapping, MappingConfig};
use crate::vae::array::{ArrayVae, ArrayVaeConfig};
use crate::vae::image::{ImageVae, ImageVaeConfig};

/// A CGP configuration that does not hang together.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("CGP config: {0}")]
pub struct CgpConfigError(pub String);

/// Sizes of a [`Cgp`].
#[derive(Config, Debug)]
pub struct CgpConfig {
    /// Hand joints n_h.
    pub n_hand: usize,
    /// The trajectory generator; its U-Net width must be `7 + n_h + M`.
    pub denoiser: DenoiserConfig,
    /// The mapping; with an array encoder for taxel arrays, latent input for Digit360.
    pub mapping: MappingConfig,
    /// The tactile-array VAE (DG-5F).
    #[config(default = "None")]
    pub array_vae: Option<ArrayVaeConfig>,
    /// The Digit360 VAE.
    #[config(default = "None")]
    pub image_vae: Option<ImageVaeConfig>,
}

/// The tactile VAE of either modality.
#[derive(Module, Debug)]
pub enum TactileVae {
    /// 748 × 3 taxel arrays.
    Array(ArrayVae),
    /// 4 × 72 × 72 × 3 Digit360 images.
    Image(ImageVae),
}

impl TactileVae {
    /// Latent width M.
    pub fn latent_dim(&self) -> usize {
        match self {
            Self::Array(v) => v.latent_dim(),
            Self::Image(v) => v.latent_dim(),
        }
    }
}

impl CgpConfig {
    /// The latent width M of the configured VAE.
    pub fn latent_dim(&self) -> usize {
        match (&self.array_vae, &self.image_vae) {
            (Some(a), _) => a.latent_dim,
            (None, Some(i)) => i.num_sensors * i.latent_per_sensor,
            (None, None) => 0,
        }
    }

    /// Checks that the parts fit together.
    ///
    /// # Errors
    /// [`CgpConfigError`] saying which sizes disagree.
    pub fn validate(&self) -> Result<(), CgpConfigError> {
        let err = |s: String| Err(CgpConfigError(s));
        let array = match (&self.array_vae, &self.image_vae) {
            (Some(_), None) => true,
            (None, Some(_)) => false,
            _ => return err("exactly one of array_vae and image_vae must be set".into()),
        };
        let width = 7 + self.n_hand + self.latent_dim();
        if self.denoiser.unet.input_dim != width {
            return err(format!(
                "denoiser.unet.input_dim is {}, but Y = [x, h] is 7 + {} + {} = {width} wide",
                self.denoiser.unet.input_dim,
                self.n_hand,
                self.latent_dim()
            ));
        }
        if self.mapping.n_hand != self.n_hand {
            return err(format!(
                "mapping.n_hand is {}, expected {}",
                self.mapping.n_hand, self.n_hand
            ));
        }
        if array != self.mapping.array_encoder.is_some() {
            return err("the mapping re-encodes decoded arrays (array_encoder) exactly when the VAE is an array VAE".into());
        }
        if !array && self.mapping.latent_dim != self.latent_dim() {
            return err(format!(
                "mapping.latent_dim is {}, the VAE's latent is {}",
                self.mapping.latent_dim,
                self.latent_dim()
            ));
        }
        Ok(())
    }

    /// Initialises the model.
    ///
    /// # Errors
    /// [`CgpConfigError`] for inconsistent sizes, [`super::denoiser::DenoiserError`] from
    /// the denoiser.
    pub fn init(&self, device: &Device) -> Result<Cgp, Box<dyn std::error::Error + Send + Sync>> {
        self.validate()?;
        let vae = match (&self.array_vae, &self.image_vae) {
            (Some(a), _) => TactileVae::Array(a.init(device)),
            (None, Some(i)) => TactileVae::Image(i.init(device)),
            (None, None) => return Err(Box::new(CgpConfigError("no VAE".into()))),
        };
        Ok(Cgp {
            denoiser: self.denoiser.init(device)?,
            vae,
            mapping: self.mapping.init(device),
            n_hand: self.n_hand,
        })
    }
}

/// See [`CgpConfig`].
#[derive(Module, Debug)]
pub struct Cgp {
    /// The trajectory generator π_θ.
    pub denoiser: Denoiser,
    /// The tactile VAE (E, G).
    pub vae: TactileVae,
    /// The contact-consistency mapping M_φ.
    pub mapping: Mapping,
    n_hand: usize,
}

impl Cgp {
    /// Splits a generated trajectory into its states and tactile latents.
    ///
    /// # Shapes
    /// - `y`: `[batch, T, 7 + n_h + M]` → (`[batch, T, 7 + n_h]`, `[batch, T, M]`).
    pub fn split(&self, y: Tensor<3>) -> (Tensor<3>, Tensor<3>) {
        let [b, t, w] = y.dims();
        let s = 7 + self.n_hand;
        (
            y.clone().slice([0..b, 0..t, 0..s]),
            y.slice([0..b, 0..t, s..w]),
        )
    }

    /// The mapping over the rows `rows` of a horizon: â = M_φ(x̂, û) for each row in
    /// `rows` (the executed T_a rows). For an array VAE the latents of the rows `decode`
    /// (which must hold `rows`; both are clamped to the horizon) are decoded by G, and the
    /// mapped rows among them are re-encoded by the mapping; for Digit360 the latents go to
    /// the mapping directly and nothing is decoded. Inputs are in the spaces the mapping was
    /// trained in (normalised state; latents in the VAE's latent space).
    ///
    /// # Shapes
    /// - `states`: `[batch, T, 7 + n_h]`, `latents`: `[batch, T, M]` → (`[batch,
    ///   rows.len(), mapping output]`, decoded tactile `[batch, decode.len(), taxels, 3]`
    ///   for arrays).
    pub fn map_horizon(
        &self,
        states: Tensor<3>,
        latents: Tensor<3>,
        rows: Range<usize>,
        decode: Range<usize>,
    ) -> (Tensor<3>, Option<Tensor<4>>) {
        let [b, t, s] = states.dims();
        let m = latents.dims()[2];
        let clamp = |r: Range<usize>| {
            let end = r.end.min(t);
            r.start.min(end)..end
        };
        let rows = clamp(rows);
        let decode = clamp(decode.start.min(rows.start)..decode.end.max(rows.end));
        let r = rows.len();
        let picked = states.slice([0..b, rows.clone(), 0..s]).reshape([b * r, s]);
        let (out, decoded) = match &self.vae {
            TactileVae::Array(vae) => {
                let dl = decode.len();
                let tactile = vae.decode(
                    latents
                        .slice([0..b, decode.clone(), 0..m])
                        .reshape([b * dl, m]),
                );
                let [_, n, c] = tactile.dims();
                let tactile = tactile.reshape([b, dl, n, c]);
                let first = rows.start - decode.start;
                let mapped = tactile
                    .clone()
                    .slice([0..b, first..first + r, 0..n, 0..c])
                    .reshape([b * r, n, c]);
                (self.mapping.forward(picked, mapped), Some(tactile))
            }
            TactileVae::Image(_) => {
                let picked_latents = latents.slice([0..b, rows, 0..m]).reshape([b * r, m]);
                (self.mapping.forward_latent(picked, picked_latents), None)
            }
        };
        let d = out.dims()[1];
        (out.reshape([b, r, d]), decoded)
    }

    /// Hand joints.
    pub fn n_hand(&self) -> usize {
        self.n_hand
    }
}
