//! GroupNorm on channels-first `[B, C, L]` sequences with the affine folded into the
//! normalisation (the U-Net, the tactile ResNet1D, the array VAE), and on channels-last
//! `[B, H, W, C]` maps (the camera encoders, see [`crate::conv2d`]).
//!
//! burn's `GroupNorm` records `x − μ`, its square, the division by `σ`, the product with
//! γ and the sum with β: five full-size autodiff nodes, the division's backward the
//! heaviest (`g / σ` and `−g·x / σ²`). Here the per-(sample, channel) scale
//! `a = γ / σ` and shift `b = β − μ·a` are computed on `[B, C]`, and the map takes
//!
//! > `y = x · a + b`, with `μ` and `σ² = mean((x − μ)²)` over each group as burn's,
//!
//! four full-size nodes (`x − μ` and its square for the statistics, then a product and a
//! sum), each with a product or an identity as its backward. An untracked input (inference)
//! goes through burn's own. The parameters are burn's `GroupNorm`'s, so checkpoints do not
//! change.

use burn::nn::GroupNorm;
use burn::tensor::Tensor;

/// `norm.forward(x)` on a channels-first sequence (see the module doc).
///
/// # Shapes
/// - `x`: `[batch, channels, length]` → the same.
pub fn group_norm(norm: &GroupNorm, x: Tensor<3>) -> Tensor<3> {
    if !x.is_tracked() {
        // Inference: no backward to save, and burn's has fewer small ops at batch 1.
        return norm.forward(x);
    }
    let [batch, channels, length] = x.dims();
    let groups = norm.num_groups;
    let per_group = channels / groups;
    let grouped = x.clone().reshape([batch, groups, per_group * length]);
    let mean = grouped.clone().mean_dim(2);
    let var = (grouped - mean.clone()).square().mean_dim(2);
    // [B, G, 1] → per channel [B, C, 1].
    let per_channel = |t: Tensor<3>| t.repeat_dim(2, per_group).reshape([batch, channels, 1]);
    let inv_std = per_channel(var.add_scalar(norm.epsilon).sqrt().recip());
    let mean = per_channel(mean);
    // scale = γ / σ, shift = β − μ·γ / σ (no affine: 1 / σ and −μ / σ).
    let (scale, shift) = match (&norm.gamma, &norm.beta) {
        (Some(gamma), Some(beta)) if norm.affine => {
            let scale = inv_std * gamma.val().reshape([1, channels, 1]);
            let shift = beta.val().reshape([1, channels, 1]) - mean * scale.clone();
            (scale, shift)
        }
        _ => {
            let shift = -(mean * inv_std.clone());
            (inv_std, shift)
        }
    };
    x * scale + shift
}

/// `norm.forward(x)` on a channels-last map: groups are runs of `C / G` adjacent
/// channels, statistics over each group's channels and every pixel, as burn's. The affine
/// comes after the normalisation, as in burn's: on the camera encoders' small maps the
/// folded form measured no faster (DP-VM steps A/B/A/B 0.57 / 0.58 / 0.62 / 0.61 s).
///
/// # Shapes
/// - `x`: `[batch, h, w, channels]` → the same.
pub fn group_norm_channels_last(norm: &GroupNorm, x: Tensor<4>) -> Tensor<4> {
    let [batch, h, w, channels] = x.dims();
    let groups = norm.num_groups;
    let grouped = x.reshape([batch, h * w, groups, channels / groups]);
    let mean = grouped.clone().mean_dim(3).mean_dim(1);
    let centred = grouped - mean;
    let var = centred.clone().square().mean_dim(3).mean_dim(1);
    let normalized =
        (centred / var.add_scalar(norm.epsilon).sqrt()).reshape([batch, h, w, channels]);
    match (&norm.gamma, &norm.beta) {
        (Some(gamma), Some(beta)) if norm.affine => {
            normalized * gamma.val().reshape([1, 1, 1, channels])
                + beta.val().reshape([1, 1, 1, channels])
        }
        _ => normalized,
    }
}

/// `norm.forward(x)` on a channels-last sequence (the taxels-first tactile arrays):
/// [`group_norm_channels_last`] over a map of height `length` and width 1.
///
/// # Shapes
/// - `x`: `[batch, length, channels]` → the same.
pub fn group_norm_sequence_last(norm: &GroupNorm, x: Tensor<3>) -> Tensor<3> {
    let [batch, length, channels] = x.dims();
    group_norm_channels_last(norm, x.reshape([batch, length, 1, channels]))
        .reshape([batch, length, channels])
}

#[cfg(test)]
pub(crate) mod tests {
    use burn::module::Param;
    use burn::nn::GroupNormConfig;
    use burn::tensor::{Device, Distribution, Tolerance};

    use super::*;
    use crate::conv2d::{to_channels_first, to_channels_last};

    /// A GroupNorm with random γ and β.
    pub(crate) fn norm(groups: usize, channels: usize, device: &Device) -> GroupNorm {
        let mut norm = GroupNormConfig::new(groups, channels).init(device);
        norm.gamma = Some(Param::from_tensor(Tensor::<1>::random(
            [channels],
            Distribution::Uniform(0.5, 1.5),
            device,
        )));
        norm.beta = Some(Param::from_tensor(Tensor::<1>::random(
            [channels],
            Distribution::Uniform(-0.5, 0.5),
            device,
        )));
        norm
    }

    /// Asserts that `ours` gives burn's GroupNorm values and gradients (input, γ, β) for a
    /// non-uniform upstream gradient, on a tracked and on an untracked input.
    fn assert_matches_burn<const D: usize>(
        norm: &GroupNorm,
        x: Tensor<D>,
        ours: impl Fn(Tensor<D>) -> Tensor<D>,
    ) {
        let x = x.require_grad();
        let weight = Tensor::<D>::random(x.shape(), Distribution::Normal(0.0, 1.0), &x.device());
        let param_grad = |p: &Option<Param<Tensor<1>>>, g: &burn::tensor::Gradients| {
            p.as_ref()
                .expect("affine")
                .grad(g)
                .expect("param grad")
                .into_data()
        };
        let go = |mine: bool, track: bool| {
            let input = if track { x.clone() } else { x.clone().detach() };
            let y = if mine {
                ours(input)
            } else {
                norm.forward(input)
            };
            let g = (y.clone() * weight.clone()).sum().backward();
            (
                y.inner().into_data(),
                track.then(|| x.grad(&g).expect("x grad").into_data()),
                param_grad(&norm.gamma, &g),
                param_grad(&norm.beta, &g),
            )
        };
        for track in [true, false] {
            let (oy, ox, og, ob) = go(true, track);
            let (by, bx, bg, bb) = go(false, track);
            let tolerance = Tolerance::rel_abs(1e-4, 1e-4);
            oy.assert_approx_eq::<f32>(&by, tolerance);
            if let (Some(o), Some(b)) = (ox, bx) {
                o.assert_approx_eq::<f32>(&b, tolerance);
            }
            og.assert_approx_eq::<f32>(&bg, Tolerance::rel_abs(1e-4, 1e-3));
            ob.assert_approx_eq::<f32>(&bb, Tolerance::rel_abs(1e-4, 1e-3));
        }
    }

    #[test]
    fn channels_last_matches_burn_values_and_gradients() {
        let device = Device::default().autodiff();
        // The camera encoders' stem (1 group of 16), stage 2 (2 of 32), stage 4 (8 of 128).
        for (groups, channels, [h, w]) in [(1, 16, [20, 36]), (2, 32, [5, 9]), (8, 128, [3, 5])] {
            let norm = norm(groups, channels, &device);
            let x =
                Tensor::<4>::random([3, channels, h, w], Distribution::Normal(0.7, 2.0), &device);
            assert_matches_burn(&norm, x, |x| {
                to_channels_first(group_norm_channels_last(&norm, to_channels_last(x)))
            });
        }
    }

    #[test]
    fn matches_burn_values_and_gradients() {
        let device = Device::default().autodiff();
        // The U-Net's (8 groups), the ResNet1D's on a 748-long map, one group.
        for (groups, channels, length) in [(8, 64, 16), (8, 16, 748), (1, 16, 94)] {
            let norm = norm(groups, channels, &device);
            let x = Tensor::<3>::random(
                [3, channels, length],
                Distribution::Normal(0.7, 2.0),
                &device,
            );
            assert_matches_burn(&norm, x, |x| group_norm(&norm, x));
        }
    }

    #[test]
    fn sequence_last_matches_burn_values_and_gradients() {
        let device = Device::default().autodiff();
        // The tactile ResNet1D's stem and last stage, the array VAE decoder's first stage.
        for (groups, channels, length) in [(8, 16, 748), (8, 64, 94), (8, 64, 188)] {
            let norm = norm(groups, channels, &device);
            let x = Tensor::<3>::random(
                [2, channels, length],
                Distribution::Normal(0.7, 2.0),
                &device,
            );
            assert_matches_burn(&norm, x, |x| {
                group_norm_sequence_last(&norm, x.swap_dims(1, 2)).swap_dims(1, 2)
            });
        }
    }
}
