//! GroupNorm, an optional residual and the activation in one host pass, for the
//! inference path of the taxel-array networks (the [`crate::resnet1d::ResNet1d`] encoders
//! and the array VAE's decoder, channels-last `[B, L, C]`).
//!
//! Composed from tensor ops, `act(GroupNorm(x) + r)` is about fourteen full-size passes,
//! each with its own buffer: the group statistics (a reshape, two means, a difference and
//! its square), the normalisation and the affine, the sum, and Mish's clamp, exponential,
//! products and quotient. At the sizes of the tactile arrays (a few thousand to fifty
//! thousand values) those passes, not the convolutions, were most of a CGP replanning's
//! decode. Here, per sample b and group g over its `L · C/G` values:
//!
//! > `μ = mean(x)`, `σ² = mean((x − μ)²)` (two passes, accumulated in f64),
//! > `y = act((x − μ) / √(σ² + ε) · γ_c + β_c + r)`,
//!
//! the last in one vectorisable pass. Mish is `x · n / (n + 2)` with `n = u (u + 2)`,
//! `u = eˣ` (as [`crate::activation::mish`]), and `eˣ` is the Cephes single-precision
//! polynomial: `x = k ln 2 + r` with `k = round(x / ln 2)`, `|r| ≤ ln 2 / 2`, and
//! `eʳ ≈ 1 + r + r² P(r)` (degree 5, about 1 ulp), scaled by `2ᵏ` in the exponent bits.
//! Inputs are capped at 20 (where the ratio is 1 in f32) and below −87 the exponential
//! is 0, so nothing overflows and a very negative input gives −0, as burn's.
//!
//! With a backward to record (training), or a tensor that is not f32, this is the tensor
//! composition itself, so training is unchanged. Every operation is IEEE and in a fixed
//! order (no fused multiply-add is formed), so the result does not depend on the CPU.

use burn::nn::GroupNorm;
use burn::tensor::Tensor;

use crate::group_norm::group_norm_sequence_last;
use crate::mlp::Activation;
use crate::seq_host::HostSeq;

/// Cap of Mish's exponential (as in [`crate::activation`]).
const EXP_CAP: f32 = 20.0;
/// Below this, `eˣ` is taken as 0 (f32's smallest normal is e^−87.3).
const EXP_FLOOR: f32 = -87.0;

/// `act(norm(x) + residual)` on a channels-last sequence (see the module doc).
///
/// # Shapes
/// - `x`, `residual`: `[batch, length, channels]` → the same.
pub fn norm_act_sequence_last(
    norm: &GroupNorm,
    x: Tensor<3>,
    residual: Option<Tensor<3>>,
    activation: Option<Activation>,
) -> Tensor<3> {
    let tracked = x.is_tracked()
        || residual.as_ref().is_some_and(Tensor::is_tracked)
        || norm.gamma.as_ref().is_some_and(|g| g.val().is_tracked());
    if !tracked && let Some(y) = host(norm, &x, residual.as_ref(), activation) {
        return y;
    }
    let mut y = group_norm_sequence_last(norm, x);
    if let Some(r) = residual {
        y = y + r;
    }
    match activation {
        Some(act) => act.apply(y),
        None => y,
    }
}

/// The host pass; `None` for a tensor that is not f32.
fn host(
    norm: &GroupNorm,
    x: &Tensor<3>,
    residual: Option<&Tensor<3>>,
    activation: Option<Activation>,
) -> Option<Tensor<3>> {
    let mut seq = HostSeq::from_tensor(x)?;
    let residual = match residual {
        Some(r) => Some(HostSeq::from_tensor(r)?),
        None => None,
    };
    norm_act_host(norm, &mut seq, residual.as_ref(), activation)?;
    Some(seq.into_tensor(&x.device()))
}

/// `x ← act(norm(x) + residual)` in place on the host (see the module doc); `None`
/// (nothing changed) for parameters that are not f32 or shapes that do not fit.
pub(crate) fn norm_act_host(
    norm: &GroupNorm,
    x: &mut HostSeq,
    residual: Option<&HostSeq>,
    activation: Option<Activation>,
) -> Option<()> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (checked above).
        return unsafe { norm_act_host_avx2(norm, x, residual, activation) };
    }
    norm_act_host_portable(norm, x, residual, activation)
}

/// [`norm_act_host`] compiled for AVX2: the same IEEE operations in the same order on
/// wider registers, so the same bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn norm_act_host_avx2(
    norm: &GroupNorm,
    x: &mut HostSeq,
    residual: Option<&HostSeq>,
    activation: Option<Activation>,
) -> Option<()> {
    norm_act_host_portable(norm, x, residual, activation)
}

#[inline(always)]
fn norm_act_host_portable(
    norm: &GroupNorm,
    x: &mut HostSeq,
    residual: Option<&HostSeq>,
    activation: Option<Activation>,
) -> Option<()> {
    let (length, channels) = (x.length, x.channels);
    let groups = norm.num_groups;
    if groups == 0
        || channels % groups != 0
        || residual.is_some_and(|r| r.data.len() != x.data.len())
    {
        return None;
    }
    let param = |p: &Option<burn::module::Param<Tensor<1>>>| -> Option<Option<Vec<f32>>> {
        match p {
            Some(p) if norm.affine => p.val().into_data().try_into_vec().ok().map(Some),
            _ => Some(None),
        }
    };
    let (gamma, beta) = (param(&norm.gamma)?, param(&norm.beta)?);
    let residual = residual.map(|r| r.data.as_slice());
    let values = &mut x.data;
    let per_group = channels / groups;
    let count = (length * per_group) as f64;
    let size = length * channels;
    // Per-channel sums (independent lanes, so they vectorise), then per group.
    let mut sums = vec![0.0f64; channels];
    let mut mean = vec![0.0f64; channels];
    let mut scale = vec![0.0f32; channels];
    let mut shift = vec![0.0f32; channels];
    let group_means = |sums: &[f64], out: &mut [f64]| {
        for (group, out) in sums
            .chunks_exact(per_group)
            .zip(out.chunks_exact_mut(per_group))
        {
            let m = group.iter().sum::<f64>() / count;
            out.iter_mut().for_each(|o| *o = m);
        }
    };
    for (b, sample) in values.chunks_exact_mut(size).enumerate() {
        sums.iter_mut().for_each(|s| *s = 0.0);
        for row in sample.chunks_exact(channels) {
            for (s, v) in sums.iter_mut().zip(row) {
                *s += f64::from(*v);
            }
        }
        group_means(&sums, &mut mean);
        sums.iter_mut().for_each(|s| *s = 0.0);
        for row in sample.chunks_exact(channels) {
            for ((s, v), m) in sums.iter_mut().zip(row).zip(&mean) {
                let d = f64::from(*v) - m;
                *s += d * d;
            }
        }
        let mut var = vec![0.0f64; channels];
        group_means(&sums, &mut var);
        for c in 0..channels {
            let inv_std = 1.0 / (var[c] + norm.epsilon).sqrt();
            let gamma_c = gamma.as_ref().map_or(1.0, |v| f64::from(v[c]));
            let beta_c = beta.as_ref().map_or(0.0, |v| f64::from(v[c]));
            scale[c] = (inv_std * gamma_c) as f32;
            shift[c] = (beta_c - mean[c] * inv_std * gamma_c) as f32;
        }
        for row in sample.chunks_exact_mut(channels) {
            for ((v, a), s) in row.iter_mut().zip(&scale).zip(&shift) {
                *v = *v * a + s;
            }
        }
        if let Some(r) = residual {
            for (v, r) in sample.iter_mut().zip(&r[b * size..(b + 1) * size]) {
                *v += r;
            }
        }
        match activation {
            Some(Activation::Mish) => mish_slice_portable(sample),
            Some(Activation::Relu) => sample.iter_mut().for_each(|v| *v = v.max(0.0)),
            None => {}
        }
    }
    Some(())
}

/// [`mish`] over a slice (vectorised by the compiler).
#[inline(always)]
fn mish_slice_portable(values: &mut [f32]) {
    values.iter_mut().for_each(|v| *v = mish(*v));
}

/// Mish with the polynomial exponential (see the module doc). Comparisons rather than
/// `min`/`max`, whose NaN rules do not vectorise; a NaN input still gives NaN (`x · …`).
#[inline(always)]
fn mish(x: f32) -> f32 {
    let u = exp(if x < EXP_CAP { x } else { EXP_CAP });
    let n = u * (u + 2.0);
    x * (n / (n + 2.0))
}

/// `eˣ` for `x ≤ 20`: Cephes' `expf` polynomial, branch-free and without float-to-int
/// conversions, so that loops vectorise.
#[inline(always)]
fn exp(x: f32) -> f32 {
    const LOG2_E: f32 = std::f32::consts::LOG2_E;
    // ln 2 in two parts, so that k · ln 2 is exact in the first.
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    // Adding 1.5 · 2²³ rounds to an integer k, held in the low bits of the sum.
    const ROUND: f32 = 12_582_912.0;
    let clamped = if x > EXP_FLOOR { x } else { EXP_FLOOR };
    let t = clamped * LOG2_E + ROUND;
    let k = t - ROUND;
    let k_bits = (t.to_bits() as i32).wrapping_sub(ROUND.to_bits() as i32);
    let r = (clamped - k * LN2_HI) - k * LN2_LO;
    let p = ((((1.987_569_1e-4 * r + 1.398_199_9e-3) * r + 8.333_452e-3) * r + 4.166_579_6e-2) * r
        + 1.666_666_5e-1)
        * r
        + 0.5;
    let e = (p * r * r + r) + 1.0;
    let two_k = f32::from_bits((k_bits.wrapping_add(127) as u32) << 23);
    if x < EXP_FLOOR { 0.0 } else { e * two_k }
}

#[cfg(test)]
mod tests {
    use burn::nn::GroupNormConfig;
    use burn::tensor::{Device, Distribution, Tolerance};

    use super::*;
    use crate::group_norm::tests::norm;

    #[test]
    fn the_exponential_is_within_two_ulps_of_the_standard_one() {
        let mut worst = 0.0f32;
        for i in -86_990..=20_000 {
            let x = i as f32 * 1e-3;
            let (ours, std) = (exp(x), x.exp());
            worst = worst.max((ours - std).abs() / std);
        }
        assert!(worst < 2.5e-7, "relative error {worst}");
        assert_eq!(exp(-88.0), 0.0);
        assert_eq!(exp(-1e30), 0.0);
        assert_eq!(mish(-1e30), -0.0);
        assert_eq!(mish(1e30), 1e30);
        assert_eq!(mish(200.0), 200.0);
        assert!(mish(f32::NAN).is_nan());
        let mut lanes: Vec<f32> = (-300..300).map(|i| i as f32 * 0.1).collect();
        let one_by_one: Vec<f32> = lanes.iter().map(|&x| mish(x)).collect();
        mish_slice_portable(&mut lanes);
        assert_eq!(lanes, one_by_one);
    }

    #[test]
    fn matches_burns_group_norm_residual_and_activation() {
        let device = Device::default();
        // The tactile ResNet1D's stem (16 channels at 748), its last stage (64 at 94), the
        // decoder's first stage (64 at 188); with and without a residual; Mish, ReLU and
        // none; a GroupNorm without affine.
        for (groups, channels, length) in [(8, 16, 748), (8, 64, 94), (8, 64, 188), (2, 8, 5)] {
            let x = Tensor::<3>::random(
                [3, length, channels],
                Distribution::Normal(0.7, 3.0),
                &device,
            );
            let r = Tensor::<3>::random(x.dims(), Distribution::Normal(0.0, 1.0), &device);
            let plain = GroupNormConfig::new(groups, channels)
                .with_affine(false)
                .init(&device);
            for n in [norm(groups, channels, &device), plain] {
                for residual in [None, Some(r.clone())] {
                    for act in [Some(Activation::Mish), Some(Activation::Relu), None] {
                        let ours = norm_act_sequence_last(&n, x.clone(), residual.clone(), act);
                        let mut reference = n.forward(x.clone().swap_dims(1, 2)).swap_dims(1, 2);
                        if let Some(r) = &residual {
                            reference = reference + r.clone();
                        }
                        if let Some(a) = act {
                            reference = match a {
                                Activation::Mish => burn::tensor::activation::mish(reference),
                                Activation::Relu => burn::tensor::activation::relu(reference),
                            };
                        }
                        ours.into_data().assert_approx_eq::<f32>(
                            &reference.into_data(),
                            Tolerance::rel_abs(1e-5, 1e-5),
                        );
                    }
                }
            }
        }
    }

    #[test]
    #[cfg(target_arch = "x86_64")]
    fn the_avx2_build_gives_the_same_bits() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            return;
        }
        let device = Device::default();
        let n = norm(8, 64, &device);
        let x = Tensor::<3>::random([2, 94, 64], Distribution::Normal(0.3, 4.0), &device);
        let mut a = HostSeq::from_tensor(&x).expect("f32");
        let mut b = a.clone();
        let r = a.clone();
        norm_act_host_portable(&n, &mut a, Some(&r), Some(Activation::Mish)).expect("fits");
        // SAFETY: AVX2 is there (checked above).
        unsafe { norm_act_host_avx2(&n, &mut b, Some(&r), Some(Activation::Mish)) }.expect("fits");
        assert_eq!(a, b);
    }

    #[test]
    fn a_tracked_input_takes_the_tensor_path_and_its_gradients() {
        let device = Device::default().autodiff();
        let n = norm(4, 16, &device);
        let x = Tensor::<3>::random([2, 30, 16], Distribution::Normal(0.0, 2.0), &device)
            .require_grad();
        let grad = |ours: bool| {
            let y = if ours {
                norm_act_sequence_last(&n, x.clone(), None, Some(Activation::Mish))
            } else {
                Activation::Mish.apply(group_norm_sequence_last(&n, x.clone()))
            };
            let g = y.clone().sum().backward();
            (
                y.inner().into_data(),
                x.grad(&g).expect("x grad").into_data(),
            )
        };
        let (oy, og) = grad(true);
        let (by, bg) = grad(false);
        assert_eq!(oy, by);
        assert_eq!(og, bg);
    }
}
