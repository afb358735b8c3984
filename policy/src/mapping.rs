//! The contact-consistency mapping M_φ (paper Sec. III.B and III.E): from an actual state
//! x and the tactile signal u that go together, the controller target a whose tracking
//! reproduces that interaction, â = M_φ(x̂, û).
//!
//! - **Tactile arrays** ([`MappingConfig::array_encoder`] set): the tactile input is a raw
//!   `748 × 3` array — at inference the VAE decoding G(ĥ) of the predicted latent — which
//!   the mapping re-encodes with its own encoder (ResNet1D by default; MLP or Transformer
//!   for the ablation), concatenates with x and feeds to an MLP.
//! - **Digit360** (no array encoder): the tactile input is the 80-dim latent h itself,
//!   concatenated with x into the MLP (the paper's lightweight design: images over the
//!   horizon are not decoded).
//! - **Output** ([`MappingOutput`]): the residual Δ of [`crate::residual`] (default), or
//!   the target itself (the "absolute" ablation).
//! - **Inputs** ([`MappingInputs`]): state + tactile (default), state only or tactile
//!   only (the input ablation).
//!
//! **Training pairs.** Row t of a dataset holds x_t and u_t observed before a_t was sent;
//! a_t produced x_{t+1}, u_{t+1}. So M_φ learns (x_{t+1}, u_{t+1}) → a_t within each
//! episode, which is also how CGP uses it: â_{t+k} = M_φ(x̂_{t+k}, û_{t+k}) is the target
//! sent at step t+k−1 to reach the predicted state.

use burn::config::Config;
use burn::module::Module;
use burn::tensor::{Device, Tensor};

use crate::mlp::{Mlp, MlpConfig};
use crate::residual::{ResidualError, absolute, residual_dim, target_from};
use crate::resnet1d::ModelError;
use crate::tactile_encoder::{TactileEncoder, TactileEncoderConfig};

/// What the mapping predicts.
#[derive(Config, Debug, Copy, PartialEq, Eq)]
pub enum MappingOutput {
    /// The offset Δ from the actual state (the paper's residual mapping).
    Residual,
    /// The target a directly (ablation).
    Absolute,
}

impl MappingOutput {
    /// The controller target from a (raw) state and the mapping's unnormalised output:
    /// `state ⊕ Δ` for the residual mapping, the output itself for the absolute one.
    ///
    /// # Errors
    /// [`ResidualError`] for lengths that do not fit.
    pub fn target(
        self,
        state: &[f32],
        output: &[f32],
        n_hand: usize,
    ) -> Result<Vec<f32>, ResidualError> {
        match self {
            Self::Residual => target_from(state, output, n_hand),
            Self::Absolute => Ok(output.to_vec()),
        }
    }
}

/// What the mapping sees.
#[derive(Config, Debug, Copy, PartialEq, Eq)]
pub enum MappingInputs {
    /// State and tactile (CGP).
    StateTactile,
    /// State only (ablation).
    StateOnly,
    /// Tactile only (ablation).
    TactileOnly,
}

/// Sizes of a [`Mapping`].
#[derive(Config, Debug)]
pub struct MappingConfig {
    /// Hand joints n_h (the state is `7 + n_h`, the target `9 + n_h`).
    pub n_hand: usize,
    /// Re-encoder of a raw tactile array; `None` for latent tactile input (Digit360).
    pub array_encoder: Option<TactileEncoderConfig>,
    /// Width of the latent tactile input when there is no array encoder.
    #[config(default = 80)]
    pub latent_dim: usize,
    /// Hidden widths of the MLP head.
    #[config(default = "vec![256, 256]")]
    pub hidden: Vec<usize>,
    /// Residual or absolute output.
    #[config(default = "MappingOutput::Residual")]
    pub output: MappingOutput,
    /// Which inputs are used.
    #[config(default = "MappingInputs::StateTactile")]
    pub inputs: MappingInputs,
}

/// See [`MappingConfig`].
#[derive(Module, Debug)]
pub struct Mapping {
    encoder: Option<TactileEncoder>,
    head: Mlp,
    #[module(skip)]
    inputs: MappingInputs,
    #[module(skip)]
    output: MappingOutput,
    #[module(skip)]
    n_hand: usize,
}

impl MappingConfig {
    /// Width of the tactile feature fed to the head.
    pub fn tactile_feature_dim(&self) -> usize {
        self.array_encoder
            .as_ref()
            .map_or(self.latent_dim, |e| e.out_dim)
    }

    /// Width of the output (Δ or a).
    pub fn output_dim(&self) -> usize {
        match self.output {
            MappingOutput::Residual => residual_dim(self.n_hand),
            MappingOutput::Absolute => absolute::output_dim(self.n_hand),
        }
    }

    /// Checks the sizes.
    ///
    /// # Errors
    /// [`ModelError`] naming the bad field.
    pub fn validate(&self) -> Result<(), ModelError> {
        if let Some(e) = &self.array_encoder {
            e.validate()?;
        } else if self.latent_dim == 0 {
            return Err(ModelError::Empty {
                module: "Mapping",
                field: "latent_dim",
                value: "0".into(),
            });
        }
        Ok(())
    }

    /// Initialises the mapping.
    pub fn init(&self, device: &Device) -> Mapping {
        let state_dim = 7 + self.n_hand;
        let d_input = match self.inputs {
            MappingInputs::StateTactile => state_dim + self.tactile_feature_dim(),
            MappingInputs::StateOnly => state_dim,
            MappingInputs::TactileOnly => self.tactile_feature_dim(),
        };
        let encoder = match self.inputs {
            MappingInputs::StateOnly => None,
            _ => self.array_encoder.as_ref().map(|e| e.init(device)),
        };
        Mapping {
            encoder,
            head: MlpConfig::new(d_input, self.hidden.clone(), self.output_dim()).init(device),
            inputs: self.inputs,
            output: self.output,
            n_hand: self.n_hand,
        }
    }
}

impl Mapping {
    /// Predicts Δ (or a) from normalised inputs.
    ///
    /// # Shapes
    /// - `state`: `[batch, 7 + n_h]` (normalised);
    /// - `tactile`: `[batch, 748, 3]` for an array mapping, `[batch, latent_dim, 1]` for a
    ///   latent mapping (use [`Mapping::forward_latent`]);
    /// - output: `[batch, output_dim]` (normalised).
    pub fn forward(&self, state: Tensor<2>, tactile: Tensor<3>) -> Tensor<2> {
        let feature = match &self.encoder {
            Some(encoder) => encoder.forward(tactile),
            None => tactile.flatten(1, 2),
        };
        let x = match self.inputs {
            MappingInputs::StateTactile => Tensor::cat(vec![state, feature], 1),
            MappingInputs::StateOnly => state,
            MappingInputs::TactileOnly => feature,
        };
        self.head.forward(x)
    }

    /// The latent-input form (Digit360).
    ///
    /// # Shapes
    /// - `state`: `[batch, 7 + n_h]`, `latent`: `[batch, latent_dim]` → `[batch, output_dim]`.
    pub fn forward_latent(&self, state: Tensor<2>, latent: Tensor<2>) -> Tensor<2> {
        let [b, m] = latent.dims();
        self.forward(state, latent.reshape([b, m, 1]))
    }

    /// Residual or absolute.
    pub fn output(&self) -> MappingOutput {
        self.output
    }

    /// Hand joints.
    pub fn n_hand(&self) -> usize {
        self.n_hand
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small_encoder() -> TactileEncoderConfig {
        TactileEncoderConfig::new(16)
            .with_resnet_stem_channels(8)
            .with_resnet_channels(vec![8, 16])
            .with_groups(4)
    }

    #[test]
    fn array_and_latent_mappings_have_the_documented_shapes() {
        let device = Device::flex();
        let array = MappingConfig::new(20)
            .with_array_encoder(Some(small_encoder()))
            .with_hidden(vec![32]);
        assert!(array.validate().is_ok());
        let m = array.init(&device);
        let out = m.forward(
            Tensor::zeros([2, 27], &device),
            Tensor::zeros([2, 748, 3], &device),
        );
        assert_eq!(out.dims(), [2, 26]);
        let latent = MappingConfig::new(16)
            .with_hidden(vec![32])
            .with_output(MappingOutput::Absolute);
        let m = latent.init(&device);
        let out = m.forward_latent(
            Tensor::zeros([3, 23], &device),
            Tensor::zeros([3, 80], &device),
        );
        assert_eq!(out.dims(), [3, 25]);
    }

    #[test]
    fn input_ablations_change_what_the_head_sees() {
        let device = Device::flex();
        for inputs in [MappingInputs::StateOnly, MappingInputs::TactileOnly] {
            let m = MappingConfig::new(20)
                .with_array_encoder(Some(small_encoder()))
                .with_hidden(vec![8])
                .with_inputs(inputs)
                .init(&device);
            let out = m.forward(
                Tensor::zeros([1, 27], &device),
                Tensor::zeros([1, 748, 3], &device),
            );
            assert_eq!(out.dims(), [1, 26], "{inputs:?}");
        }
    }
}
