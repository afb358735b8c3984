//! A configurable multilayer perceptron (hidden widths, Mish or ReLU), and the
//! [`Activation`] choice shared by the tactile encoders.
//!
//! Used by the contact-consistency mapping M_φ (paper Sec. III.E: "... concatenating the
//! resulting feature with the actual robot state to predict the target state using an
//! MLP") and by the MLP tactile-encoder ablation.

use burn::config::Config;
use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::tensor::Device;
use burn::tensor::Tensor;
use burn::tensor::activation::relu;

use crate::activation::mish;

/// The nonlinearity between layers. diffusion_policy uses Mish throughout its U-Net;
/// ReLU is the classic ResNet choice.
#[derive(Config, Debug, Copy, PartialEq, Eq)]
pub enum Activation {
    /// `x · tanh(softplus(x))` (diffusion_policy's choice).
    Mish,
    /// `max(x, 0)`.
    Relu,
}

impl Activation {
    /// Applies the activation elementwise.
    pub fn apply<const D: usize>(&self, x: Tensor<D>) -> Tensor<D> {
        match self {
            Activation::Mish => mish(x),
            Activation::Relu => relu(x),
        }
    }
}

/// Sizes of an [`Mlp`].
#[derive(Config, Debug)]
pub struct MlpConfig {
    /// Input width.
    pub d_input: usize,
    /// Hidden widths, in order (may be empty: then the MLP is one linear layer).
    pub hidden: Vec<usize>,
    /// Output width.
    pub d_output: usize,
    /// Nonlinearity after every hidden layer (none after the output layer).
    #[config(default = "Activation::Mish")]
    pub activation: Activation,
}

/// Linear layers with an activation between them; the output layer is linear.
#[derive(Module, Debug)]
pub struct Mlp {
    layers: Vec<Linear>,
    #[module(skip)]
    activation: Activation,
}

impl MlpConfig {
    /// Initialises the MLP.
    pub fn init(&self, device: &Device) -> Mlp {
        let mut widths = vec![self.d_input];
        widths.extend(&self.hidden);
        widths.push(self.d_output);
        let layers = widths
            .windows(2)
            .map(|w| LinearConfig::new(w[0], w[1]).init(device))
            .collect();
        Mlp {
            layers,
            activation: self.activation,
        }
    }
}

impl Mlp {
    /// # Shapes
    /// - `x`: `[..., d_input]` → `[..., d_output]` (any leading dimensions).
    pub fn forward<const D: usize>(&self, x: Tensor<D>) -> Tensor<D> {
        let last = self.layers.len().saturating_sub(1);
        self.layers.iter().enumerate().fold(x, |h, (i, layer)| {
            let h = layer.forward(h);
            if i < last {
                self.activation.apply(h)
            } else {
                h
            }
        })
    }

    /// Number of linear layers (hidden layers + 1).
    pub fn depth(&self) -> usize {
        self.layers.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::default_device;
    use burn::tensor::Distribution;

    #[test]
    fn mlp_shapes_for_2d_and_3d_inputs() {
        let device = default_device();
        let mlp = MlpConfig::new(10, vec![32, 16], 5).init(&device);
        assert_eq!(mlp.depth(), 3);
        let x = Tensor::<2>::random([4, 10], Distribution::Normal(0.0, 1.0), &device);
        assert_eq!(mlp.forward(x).dims(), [4, 5]);
        // Per horizon step, as the CGP mapping uses it: [B, T, d].
        let x = Tensor::<3>::random([2, 16, 10], Distribution::Normal(0.0, 1.0), &device);
        assert_eq!(mlp.forward(x).dims(), [2, 16, 5]);
        let linear = MlpConfig::new(3, vec![], 2)
            .with_activation(Activation::Relu)
            .init(&device);
        assert_eq!(linear.depth(), 1);
        assert_eq!(
            linear.forward(Tensor::<2>::zeros([1, 3], &device)).dims(),
            [1, 2]
        );
    }

    #[test]
    fn activations_match_their_definitions() {
        let device = default_device();
        let x = Tensor::<1>::from_floats([-2.0, 0.0, 1.5], &device);
        let r: Vec<f32> = Activation::Relu
            .apply(x.clone())
            .into_data()
            .try_to_vec()
            .expect("f32");
        assert_eq!(r, vec![0.0, 0.0, 1.5]);
        let m: Vec<f32> = Activation::Mish
            .apply(x)
            .into_data()
            .try_to_vec()
            .expect("f32");
        let mish_ref = |v: f32| v * (1.0 + v.exp()).ln().tanh();
        for (got, v) in m.iter().zip([-2.0f32, 0.0, 1.5]) {
            assert!((got - mish_ref(v)).abs() < 1e-5, "{got} vs {}", mish_ref(v));
        }
    }
}
