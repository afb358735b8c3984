//! GroupNorm on channels-first `[B, C, L]` sequences with the affine folded into the
//! normalisation, the U-Net's, the tactile ResNet1D's and the array VAE's.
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

/// `norm.forward(x)` with the affine folded in (see the module doc).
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
    let per_channel = |t: Tensor<3>| {
        t.reshape([batch, groups, 1])
            .repeat_dim(2, per_group)
            .reshape([batch, channels, 1])
    };
    let inv_std = per_channel(var.add_scalar(norm.epsilon).sqrt().recip());
    let mean = per_channel(mean);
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

#[cfg(test)]
mod tests {
    use burn::module::Param;
    use burn::nn::GroupNormConfig;
    use burn::tensor::{Device, Distribution, Tolerance};

    use super::*;

    #[test]
    fn matches_burn_values_and_gradients() {
        let device = Device::default().autodiff();
        // The U-Net's (8 groups), the ResNet1D's on a 748-long map, one group.
        for (groups, channels, length) in [(8, 64, 16), (8, 16, 748), (1, 16, 94)] {
            let mut norm = GroupNormConfig::new(groups, channels).init(&device);
            norm.gamma = Some(Param::from_tensor(Tensor::<1>::random(
                [channels],
                Distribution::Uniform(0.5, 1.5),
                &device,
            )));
            norm.beta = Some(Param::from_tensor(Tensor::<1>::random(
                [channels],
                Distribution::Uniform(-0.5, 0.5),
                &device,
            )));
            let x = Tensor::<3>::random(
                [3, channels, length],
                Distribution::Normal(0.7, 2.0),
                &device,
            )
            .require_grad();
            let weight = Tensor::<3>::random(
                [3, channels, length],
                Distribution::Normal(0.0, 1.0),
                &device,
            );
            let go = |ours: bool| {
                let y = if ours {
                    group_norm(&norm, x.clone())
                } else {
                    norm.forward(x.clone())
                };
                let g = (y.clone() * weight.clone()).sum().backward();
                (
                    y.inner().into_data(),
                    x.grad(&g).expect("x grad").into_data(),
                    norm.gamma
                        .as_ref()
                        .expect("gamma")
                        .grad(&g)
                        .expect("gamma grad")
                        .into_data(),
                    norm.beta
                        .as_ref()
                        .expect("beta")
                        .grad(&g)
                        .expect("beta grad")
                        .into_data(),
                )
            };
            let (oy, ox, og, ob) = go(true);
            let (by, bx, bg, bb) = go(false);
            let tolerance = Tolerance::rel_abs(1e-4, 1e-4);
            oy.assert_approx_eq::<f32>(&by, tolerance);
            ox.assert_approx_eq::<f32>(&bx, tolerance);
            og.assert_approx_eq::<f32>(&bg, Tolerance::rel_abs(1e-4, 1e-3));
            ob.assert_approx_eq::<f32>(&bb, Tolerance::rel_abs(1e-4, 1e-3));
        }
    }
}
