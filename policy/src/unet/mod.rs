//! diffusion_policy's ConditionalUnet1D: a 1D temporal U-Net over a trajectory, with the
//! diffusion step (sinusoidal embedding + MLP) and the global observation condition
//! concatenated and injected into every residual block by FiLM.

mod blocks;

pub use blocks::{
    ConditionalResidualBlock, ConditionalResidualBlockConfig, Conv1dBlock, Conv1dBlockConfig,
    sinusoidal_embedding,
};

use crate::activation::mish;
use burn::config::Config;
use burn::module::Module;
use burn::nn::conv::{Conv1d, Conv1dConfig, ConvTranspose1d};
use burn::nn::{Linear, LinearConfig};
use burn::tensor::{Device, Tensor};

/// Sizes of the U-Net.
#[derive(Config, Debug)]
pub struct ConditionalUnet1dConfig {
    /// Width of one trajectory step (the diffused vector).
    pub input_dim: usize,
    /// Width of the global condition (observation features over T_o).
    pub global_cond_dim: usize,
    /// Width of the diffusion-step embedding.
    #[config(default = 256)]
    pub step_embed_dim: usize,
    /// Channels per level (diffusion_policy: 256/512/1024; the paper profile 512/1024/2048).
    #[config(default = "vec![256, 512, 1024]")]
    pub down_dims: Vec<usize>,
    /// Kernel size of the residual blocks.
    #[config(default = 5)]
    pub kernel_size: usize,
    /// GroupNorm groups.
    #[config(default = 8)]
    pub groups: usize,
}

#[derive(Module, Debug)]
struct DownLevel {
    res1: ConditionalResidualBlock,
    res2: ConditionalResidualBlock,
    down: Option<Conv1d>,
}

#[derive(Module, Debug)]
struct UpLevel {
    res1: ConditionalResidualBlock,
    res2: ConditionalResidualBlock,
    up: Option<ConvTranspose1d>,
}

/// See [`ConditionalUnet1dConfig`].
#[derive(Module, Debug)]
pub struct ConditionalUnet1d {
    step_mlp1: Linear,
    step_mlp2: Linear,
    down: Vec<DownLevel>,
    mid: Vec<ConditionalResidualBlock>,
    up: Vec<UpLevel>,
    final_block: Conv1dBlock,
    final_conv: Conv1d,
    step_embed_dim: usize,
}

impl ConditionalUnet1dConfig {
    /// Initialises the network.
    pub fn init(&self, device: &Device) -> ConditionalUnet1d {
        let cond_dim = self.step_embed_dim + self.global_cond_dim;
        let res = |cin, cout| {
            ConditionalResidualBlockConfig::new(cin, cout, cond_dim)
                .with_kernel_size(self.kernel_size)
                .with_groups(self.groups)
                .init(device)
        };
        let mut all = vec![self.input_dim];
        all.extend(&self.down_dims);
        let pairs: Vec<(usize, usize)> = all.windows(2).map(|w| (w[0], w[1])).collect();
        let levels = pairs.len();
        let down = pairs
            .iter()
            .enumerate()
            .map(|(i, &(cin, cout))| DownLevel {
                res1: res(cin, cout),
                res2: res(cout, cout),
                down: (i + 1 < levels).then(|| blocks::downsample(cout, device)),
            })
            .collect();
        let mid_dim = *all.last().unwrap_or(&self.input_dim);
        let up = pairs
            .iter()
            .skip(1)
            .rev()
            .enumerate()
            .map(|(i, &(cin, cout))| UpLevel {
                res1: res(2 * cout, cin),
                res2: res(cin, cin),
                up: (i + 1 < levels).then(|| blocks::upsample(cin, device)),
            })
            .collect();
        let start = self.down_dims.first().copied().unwrap_or(self.input_dim);
        ConditionalUnet1d {
            step_mlp1: LinearConfig::new(self.step_embed_dim, 4 * self.step_embed_dim).init(device),
            step_mlp2: LinearConfig::new(4 * self.step_embed_dim, self.step_embed_dim).init(device),
            down,
            mid: vec![res(mid_dim, mid_dim), res(mid_dim, mid_dim)],
            up,
            final_block: Conv1dBlockConfig::new(start, start, self.kernel_size)
                .with_groups(self.groups)
                .init(device),
            final_conv: Conv1dConfig::new(start, self.input_dim, 1).init(device),
            step_embed_dim: self.step_embed_dim,
        }
    }
}

impl ConditionalUnet1d {
    /// Predicts the noise in `sample` at diffusion step `timestep`.
    ///
    /// # Shapes
    /// - `sample`: `[batch, horizon, input_dim]` (horizon divisible by 2^(levels−1)),
    ///   `timestep`: `[batch]`, `global_cond`: `[batch, global_cond_dim]`
    ///   → `[batch, horizon, input_dim]`.
    pub fn forward(
        &self,
        sample: Tensor<3>,
        timestep: Tensor<1>,
        global_cond: Tensor<2>,
    ) -> Tensor<3> {
        let step = sinusoidal_embedding(timestep, self.step_embed_dim);
        let step = self.step_mlp2.forward(mish(self.step_mlp1.forward(step)));
        let cond = Tensor::cat(vec![step, global_cond], 1);
        let mut x = sample.swap_dims(1, 2);
        let mut skips = Vec::with_capacity(self.down.len());
        for level in &self.down {
            x = level
                .res2
                .forward(level.res1.forward(x, cond.clone()), cond.clone());
            skips.push(x.clone());
            if let Some(down) = &level.down {
                x = crate::conv::conv1d(down, x);
            }
        }
        for block in &self.mid {
            x = block.forward(x, cond.clone());
        }
        for level in &self.up {
            if let Some(skip) = skips.pop() {
                x = Tensor::cat(vec![x, skip], 1);
            }
            x = level
                .res2
                .forward(level.res1.forward(x, cond.clone()), cond.clone());
            if let Some(up) = &level.up {
                x = crate::conv::conv_transpose1d(up, x);
            }
        }
        crate::conv::conv1d(&self.final_conv, self.final_block.forward(x)).swap_dims(1, 2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::default_device;
    use burn::tensor::Distribution;

    #[test]
    fn shapes_follow_the_paper_horizons() {
        let device = default_device();
        // T = 16, CGP's state + latent width for the DG-5F (27 + 32), a small network.
        let net = ConditionalUnet1dConfig::new(59, 40)
            .with_step_embed_dim(32)
            .with_down_dims(vec![32, 64, 128])
            .init(&device);
        let x = Tensor::<3>::random([3, 16, 59], Distribution::Normal(0.0, 1.0), &device);
        let t = Tensor::<1>::from_floats([0.0, 50.0, 99.0], &device);
        let cond = Tensor::<2>::random([3, 40], Distribution::Normal(0.0, 1.0), &device);
        let eps = net.forward(x, t, cond);
        assert_eq!(eps.dims(), [3, 16, 59]);
        let values: Vec<f32> = eps.into_data().try_to_vec().expect("f32");
        assert!(values.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn block_and_embedding_shapes() {
        let device = default_device();
        let emb = sinusoidal_embedding(Tensor::<1>::from_floats([0.0, 7.0], &device), 16);
        assert_eq!(emb.dims(), [2, 16]);
        let first: Vec<f32> = emb.narrow(0, 0, 1).into_data().try_to_vec().expect("f32");
        // At t = 0: sin = 0, cos = 1.
        assert!(
            first[..8].iter().all(|v| v.abs() < 1e-6)
                && first[8..].iter().all(|v| (v - 1.0).abs() < 1e-6)
        );
        let block = ConditionalResidualBlockConfig::new(8, 16, 4).init(&device);
        let y = block.forward(
            Tensor::<3>::zeros([2, 8, 12], &device),
            Tensor::<2>::zeros([2, 4], &device),
        );
        assert_eq!(y.dims(), [2, 16, 12]);
        assert_eq!(
            blocks::downsample(16, &device).forward(y.clone()).dims(),
            [2, 16, 6]
        );
        assert_eq!(blocks::upsample(16, &device).forward(y).dims(), [2, 16, 24]);
    }
}
