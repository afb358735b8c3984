//! Tactile-array encoders `[B, 748, 3] → [B, D]`, selectable for the ablations of the
//! paper's mapping-design table ("Tactile Encoder": ResNet1D, MLP, Transformer; the
//! paper: "A ResNet-style tactile encoder outperforms MLP and Transformer variants").
//!
//! - [`TactileEncoderKind::ResNet1d`]: the [`ResNet1d`] template (the default, CGP's).
//! - [`TactileEncoderKind::Mlp`]: the flattened array through an [`Mlp`].
//! - [`TactileEncoderKind::Transformer`]: taxel tokens (groups of `patch_size`
//!   consecutive taxels, zero-padded at the end to a multiple; `patch_size = 1` makes
//!   one token per taxel), a linear embedding plus a learned position embedding, a
//!   small pre-norm transformer encoder, a final LayerNorm, mean pooling over tokens
//!   and a linear head. The default patch of 4 taxels (187 tokens for 748) keeps
//!   attention affordable on CPU: 748 single-taxel tokens cost 16× more attention.
//!
//! The paper gives no widths for the variants; the defaults are ours, of comparable
//! size (the paper: "We size-match encoder and decoder capacity across methods").

use burn::config::Config;
use burn::module::{Module, Param};
use burn::nn::transformer::{
    TransformerEncoder, TransformerEncoderConfig, TransformerEncoderInput,
};
use burn::nn::{Initializer, LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::tensor::{Device, Tensor};

use crate::mlp::{Activation, Mlp, MlpConfig};
use crate::resnet1d::{ModelError, ResNet1d, ResNet1dConfig};

/// Which encoder architecture.
#[derive(Config, Debug, Copy, PartialEq, Eq)]
pub enum TactileEncoderKind {
    /// The 1D ResNet template (CGP's choice).
    ResNet1d,
    /// A flattened-array MLP.
    Mlp,
    /// A transformer over taxel tokens, mean-pooled.
    Transformer,
}

/// Sizes of a [`TactileEncoder`]; only the fields of the chosen kind are used.
#[derive(Config, Debug)]
pub struct TactileEncoderConfig {
    /// Output feature width D.
    pub out_dim: usize,
    /// The architecture.
    #[config(default = "TactileEncoderKind::ResNet1d")]
    pub kind: TactileEncoderKind,
    /// Taxels of the array.
    #[config(default = 748)]
    pub num_taxels: usize,
    /// Components per taxel.
    #[config(default = 3)]
    pub force_dim: usize,
    /// Nonlinearity (ResNet and MLP).
    #[config(default = "Activation::Mish")]
    pub activation: Activation,
    /// ResNet: stem channels.
    #[config(default = 32)]
    pub resnet_stem_channels: usize,
    /// ResNet: stage channels.
    #[config(default = "vec![32, 64, 128, 256]")]
    pub resnet_channels: Vec<usize>,
    /// ResNet: GroupNorm groups.
    #[config(default = 8)]
    pub groups: usize,
    /// MLP: hidden widths.
    #[config(default = "vec![512, 256]")]
    pub mlp_hidden: Vec<usize>,
    /// Transformer: taxels per token.
    #[config(default = 4)]
    pub patch_size: usize,
    /// Transformer: model width.
    #[config(default = 64)]
    pub d_model: usize,
    /// Transformer: attention heads (must divide `d_model`).
    #[config(default = 4)]
    pub n_heads: usize,
    /// Transformer: encoder layers.
    #[config(default = 2)]
    pub n_layers: usize,
}

/// The transformer variant, see the module docs.
#[derive(Module, Debug)]
pub struct TaxelTransformer {
    embed: Linear,
    position: Param<Tensor<2>>,
    encoder: TransformerEncoder,
    norm: LayerNorm,
    head: Linear,
    patch_size: usize,
    num_tokens: usize,
}

impl TaxelTransformer {
    /// # Shapes
    /// - `x`: `[batch, num_taxels, force_dim]` → `[batch, out_dim]`.
    pub fn forward(&self, x: Tensor<3>) -> Tensor<2> {
        let [batch, taxels, comps] = x.dims();
        let padded = self.num_tokens * self.patch_size;
        let x = if padded > taxels {
            let zeros = Tensor::<3>::zeros([batch, padded - taxels, comps], &x.device());
            Tensor::cat(vec![x, zeros], 1)
        } else {
            x
        };
        let tokens = x.reshape([batch, self.num_tokens, self.patch_size * comps]);
        let h = self.embed.forward(tokens) + self.position.val().unsqueeze::<3>();
        let h = self
            .norm
            .forward(self.encoder.forward(TransformerEncoderInput::new(h)));
        let [_, _, d] = h.dims();
        self.head.forward(h.mean_dim(1).reshape([batch, d]))
    }
}

/// A tactile-array encoder of the configured kind.
#[derive(Module, Debug)]
pub enum TactileEncoder {
    /// See [`TactileEncoderKind::ResNet1d`].
    ResNet1d(ResNet1d),
    /// See [`TactileEncoderKind::Mlp`].
    Mlp(Mlp),
    /// See [`TactileEncoderKind::Transformer`].
    Transformer(TaxelTransformer),
}

impl TactileEncoderConfig {
    fn resnet_config(&self) -> ResNet1dConfig {
        ResNet1dConfig::new(self.out_dim)
            .with_in_channels(self.force_dim)
            .with_stem_channels(self.resnet_stem_channels)
            .with_stage_channels(self.resnet_channels.clone())
            .with_groups(self.groups)
            .with_activation(self.activation)
    }

    fn num_tokens(&self) -> usize {
        self.num_taxels.div_ceil(self.patch_size.max(1))
    }

    /// Checks the sizes of the chosen kind.
    ///
    /// # Errors
    /// [`ModelError`] naming the bad field.
    pub fn validate(&self) -> Result<(), ModelError> {
        let module = "TactileEncoder";
        let mut sizes = vec![
            ("out_dim", self.out_dim),
            ("num_taxels", self.num_taxels),
            ("force_dim", self.force_dim),
        ];
        match self.kind {
            TactileEncoderKind::ResNet1d => return self.resnet_config().validate(),
            TactileEncoderKind::Mlp => {}
            TactileEncoderKind::Transformer => {
                sizes.extend([("patch_size", self.patch_size), ("n_layers", self.n_layers)]);
                let heads_ok = self.n_heads > 0 && self.d_model % self.n_heads == 0;
                if !heads_ok || self.d_model == 0 {
                    return Err(ModelError::Empty {
                        module,
                        field: "n_heads",
                        value: format!("{} heads for d_model {}", self.n_heads, self.d_model),
                    });
                }
            }
        }
        match sizes.into_iter().find(|&(_, v)| v == 0) {
            Some((field, _)) => Err(ModelError::Empty {
                module,
                field,
                value: "0".into(),
            }),
            None => Ok(()),
        }
    }

    /// Initialises the encoder (call [`Self::validate`] first for untrusted configs).
    pub fn init(&self, device: &Device) -> TactileEncoder {
        match self.kind {
            TactileEncoderKind::ResNet1d => {
                TactileEncoder::ResNet1d(self.resnet_config().init(device))
            }
            TactileEncoderKind::Mlp => TactileEncoder::Mlp(
                MlpConfig::new(
                    self.num_taxels * self.force_dim,
                    self.mlp_hidden.clone(),
                    self.out_dim,
                )
                .with_activation(self.activation)
                .init(device),
            ),
            TactileEncoderKind::Transformer => {
                let patch = self.patch_size.max(1);
                let tokens = self.num_tokens();
                TactileEncoder::Transformer(TaxelTransformer {
                    embed: LinearConfig::new(patch * self.force_dim, self.d_model).init(device),
                    // ViT / BERT: position embeddings drawn from N(0, 0.02²).
                    position: Initializer::Normal {
                        mean: 0.0,
                        std: 0.02,
                    }
                    .init([tokens, self.d_model], device),
                    encoder: TransformerEncoderConfig::new(
                        self.d_model,
                        4 * self.d_model,
                        self.n_heads,
                        self.n_layers,
                    )
                    .with_dropout(0.0)
                    .with_norm_first(true)
                    .init(device),
                    norm: LayerNormConfig::new(self.d_model).init(device),
                    head: LinearConfig::new(self.d_model, self.out_dim).init(device),
                    patch_size: patch,
                    num_tokens: tokens,
                })
            }
        }
    }
}

impl TactileEncoder {
    /// # Shapes
    /// - `x`: `[batch, num_taxels, force_dim]` → `[batch, out_dim]`.
    pub fn forward(&self, x: Tensor<3>) -> Tensor<2> {
        match self {
            TactileEncoder::ResNet1d(net) => net.forward(x),
            TactileEncoder::Mlp(mlp) => {
                let [batch, taxels, comps] = x.dims();
                mlp.forward(x.reshape([batch, taxels * comps]))
            }
            TactileEncoder::Transformer(net) => net.forward(x),
        }
    }

    /// Which kind this is.
    pub fn kind(&self) -> TactileEncoderKind {
        match self {
            TactileEncoder::ResNet1d(_) => TactileEncoderKind::ResNet1d,
            TactileEncoder::Mlp(_) => TactileEncoderKind::Mlp,
            TactileEncoder::Transformer(_) => TactileEncoderKind::Transformer,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::default_device;
    use burn::tensor::Distribution;

    #[test]
    fn every_kind_maps_the_array_to_d_features() {
        let device = default_device();
        let x = Tensor::<3>::random([2, 748, 3], Distribution::Normal(0.0, 1.0), &device);
        for kind in [
            TactileEncoderKind::ResNet1d,
            TactileEncoderKind::Mlp,
            TactileEncoderKind::Transformer,
        ] {
            let config = TactileEncoderConfig::new(16)
                .with_kind(kind)
                .with_resnet_stem_channels(8)
                .with_resnet_channels(vec![8, 16])
                .with_mlp_hidden(vec![32])
                .with_d_model(16)
                .with_n_layers(1)
                .with_patch_size(11);
            assert!(config.validate().is_ok(), "{kind:?}");
            let enc = config.init(&device);
            assert_eq!(enc.kind(), kind);
            let y = enc.forward(x.clone());
            assert_eq!(y.dims(), [2, 16], "{kind:?}");
            let v: Vec<f32> = y.into_data().try_to_vec().expect("f32");
            assert!(v.iter().all(|f| f.is_finite()), "{kind:?}");
        }
    }

    #[test]
    fn transformer_pads_a_ragged_last_token_and_takes_single_taxels() {
        let device = default_device();
        for (taxels, patch) in [(10, 4), (6, 1)] {
            let enc = TactileEncoderConfig::new(5)
                .with_kind(TactileEncoderKind::Transformer)
                .with_num_taxels(taxels)
                .with_patch_size(patch)
                .with_d_model(8)
                .with_n_heads(2)
                .with_n_layers(1)
                .init(&device);
            let y = enc.forward(Tensor::<3>::ones([3, taxels, 3], &device));
            assert_eq!(y.dims(), [3, 5]);
        }
    }

    #[test]
    fn validate_names_the_bad_field() {
        let bad = TactileEncoderConfig::new(8)
            .with_kind(TactileEncoderKind::Transformer)
            .with_d_model(10)
            .with_n_heads(4);
        assert!(matches!(
            bad.validate(),
            Err(ModelError::Empty {
                field: "n_heads",
                ..
            })
        ));
        let bad = TactileEncoderConfig::new(0).with_kind(TactileEncoderKind::Mlp);
        assert!(matches!(
            bad.validate(),
            Err(ModelError::Empty {
                field: "out_dim",
                ..
            })
        ));
        let bad = TactileEncoderConfig::new(8).with_resnet_channels(vec![8, 9]);
        assert!(matches!(
            bad.validate(),
            Err(ModelError::Groups { channels: 9, .. })
        ));
    }
}
