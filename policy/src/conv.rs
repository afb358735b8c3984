//! 1D convolutions (the U-Net's, the tactile ResNet1D's, the array VAE decoder's) as one
//! large matrix product each.
//!
//! burn-flex runs a convolution as an im2col and a GEMM *per batch item* (`[C_out, C_in·K]
//! × [C_in·K, L]`, with L = 16, 8 or 4 in the U-Net), and its backward as a further
//! convolution and a transposed convolution. Those narrow GEMMs dominated the U-Net's
//! training step (half of it in gemm's narrowest micro-kernel, see `policy/BENCH.md`). Here
//! the K windows of the whole batch are one strided view (`unfold`), laid out once as
//! `[B·L_out, C_in·K]`, and the weight `[C_out, C_in·K]` multiplies it in one GEMM; autodiff
//! runs the backward as two GEMMs of the same size. The modules keep burn's [`Conv1d`] and [`ConvTranspose1d`] parameters (same
//! names and shapes), so checkpoints do not change; only the arithmetic does.
//!
//! Supported: dilation 1, groups 1, explicit or no padding (all this crate uses).
//! Everything else falls back to burn's own forward.

use burn::nn::PaddingConfig1d;
use burn::nn::conv::{Conv1d, ConvTranspose1d};
use burn::tensor::ops::PadMode;
use burn::tensor::{Int, Tensor, TensorData};

/// `conv.forward(x)`, computed as one GEMM.
///
/// # Shapes
/// - `x`: `[batch, channels_in, length]` → `[batch, channels_out, length_out]`.
pub fn conv1d(conv: &Conv1d, x: Tensor<3>) -> Tensor<3> {
    let padding = match &conv.padding {
        PaddingConfig1d::Valid => Some((0, 0)),
        PaddingConfig1d::Explicit(left, right) => Some((*left, *right)),
        _ => None,
    };
    let (Some((left, right)), 1, 1) = (padding, conv.dilation, conv.groups) else {
        return conv.forward(x);
    };
    let bias = conv.bias.as_ref().map(|b| b.val());
    gemm_conv(x, conv.weight.val(), bias, conv.stride, left, right)
}

/// `conv.forward(x)` as GEMM convolutions: at stride 1 the correlation with the flipped
/// kernel; at stride `s > 1` the polyphase form, one stride-1 correlation per output phase.
///
/// `out[n] = Σ x[i]·w[k]` over `n = s·i − p + k`. The outputs `n = s·m + r` of phase `r`
/// take the taps `k ≡ r + p (mod s)`, at input `i = m + d` with `d = (r + p − k) / s`;
/// those `d` are consecutive, so phase `r` is a stride-1 correlation of `x` with its
/// taps ordered by `d`, and the phases interleave into the output. That is `1/s` of the
/// arithmetic of correlating the zero-interleaved input (`s − 1` of every `s` products
/// there multiply a zero).
///
/// # Shapes
/// - `x`: `[batch, channels_in, length]` → `[batch, channels_out, length_out]`, with
///   `length_out = (length − 1)·stride − 2·padding + kernel + padding_out`.
pub fn conv_transpose1d(conv: &ConvTranspose1d, x: Tensor<3>) -> Tensor<3> {
    let Some(plan) = TransposePlan::new(conv, x.dims()[2]) else {
        return conv.forward(x);
    };
    let bias = conv.bias.as_ref().map(|b| b.val());
    if plan.stride == 1 {
        // weight [C_in, C_out, K] → [C_out, C_in, K], flipped along K.
        let weight = conv.weight.val().swap_dims(0, 1).flip([2]);
        let edge = plan.kernel - 1 - conv.padding;
        return gemm_conv(x, weight, bias, 1, edge, edge + conv.padding_out);
    }
    let [batch, _, _] = x.dims();
    let channels_out = conv.weight.dims()[1];
    let device = x.device();
    let padded = x.pad([(plan.left, plan.right)], PadMode::Constant(0.0));
    let outputs: Vec<Tensor<4>> = plan
        .phases
        .iter()
        .map(|taps| {
            let Some(&(first, _)) = taps.first() else {
                // No tap lands on this phase: the bias alone.
                let zeros = Tensor::<3>::zeros([batch, channels_out, plan.rows], &device);
                let out = match &bias {
                    Some(b) => zeros + b.clone().reshape([1, channels_out, 1]),
                    None => zeros,
                };
                return out.unsqueeze_dim(3);
            };
            let window = padded.clone().narrow(
                2,
                (first + plan.left as isize) as usize,
                plan.rows + taps.len() - 1,
            );
            gemm_conv(
                window,
                phase_weight(conv, taps, &device),
                bias.clone(),
                1,
                0,
                0,
            )
            .unsqueeze_dim(3)
        })
        .collect();
    Tensor::cat(outputs, 3)
        .reshape([batch, channels_out, plan.rows * plan.stride])
        .narrow(2, 0, plan.length_out)
}

/// `conv.forward(x)` on a channels-last sequence: [`conv1d`] between two transposed
/// views. The tensor fallback of the taxel networks' channels-last inference, which runs
/// on the host ([`crate::seq_host`]) wherever it can.
///
/// # Shapes
/// - `x`: `[batch, length, channels_in]` → `[batch, length_out, channels_out]`.
pub fn conv1d_channels_last(conv: &Conv1d, x: Tensor<3>) -> Tensor<3> {
    conv1d(conv, x.swap_dims(1, 2)).swap_dims(1, 2)
}

/// [`conv_transpose1d`] on a channels-last sequence (the tensor fallback, as
/// [`conv1d_channels_last`]).
///
/// # Shapes
/// - `x`: `[batch, length, channels_in]` → `[batch, length_out, channels_out]`.
pub fn conv_transpose1d_channels_last(conv: &ConvTranspose1d, x: Tensor<3>) -> Tensor<3> {
    conv_transpose1d(conv, x.swap_dims(1, 2)).swap_dims(1, 2)
}

/// The polyphase layout of a transposed convolution over an input of `length`, or `None`
/// where [`conv_transpose1d`] falls back to burn's.
pub(crate) struct TransposePlan {
    pub(crate) kernel: usize,
    pub(crate) stride: usize,
    pub(crate) length_out: usize,
    /// Per output phase, its taps (offset d, tap k), d ascending.
    pub(crate) phases: Vec<Vec<(isize, usize)>>,
    /// Output rows per phase.
    pub(crate) rows: usize,
    /// Zero padding of the input, left and right.
    pub(crate) left: usize,
    pub(crate) right: usize,
}

impl TransposePlan {
    pub(crate) fn new(conv: &ConvTranspose1d, length: usize) -> Option<Self> {
        let kernel = conv.kernel_size;
        let (stride, padding, padding_out) = (conv.stride, conv.padding, conv.padding_out);
        let length_out = length
            .checked_sub(1)
            .map(|l| l * stride + kernel + padding_out)
            .and_then(|l| l.checked_sub(2 * padding))
            .filter(|l| *l > 0);
        let (Some(length_out), 1, 1, true, true) = (
            length_out,
            conv.dilation,
            conv.groups,
            padding < kernel,
            stride > 0,
        ) else {
            return None;
        };
        let (s, p) = (stride as isize, padding as isize);
        let phases: Vec<Vec<(isize, usize)>> = (0..s)
            .map(|r| {
                let mut taps: Vec<(isize, usize)> = (0..kernel)
                    .filter(|&k| (r + p - k as isize).rem_euclid(s) == 0)
                    .map(|k| ((r + p - k as isize) / s, k))
                    .collect();
                taps.sort_unstable();
                taps
            })
            .collect();
        let rows = length_out.div_ceil(stride);
        let offsets = phases.iter().flatten().map(|(d, _)| *d);
        let (d_min, d_max) = (
            offsets.clone().min().unwrap_or(0),
            offsets.max().unwrap_or(0),
        );
        Some(Self {
            kernel,
            stride,
            length_out,
            phases,
            rows,
            left: (-d_min).max(0) as usize,
            right: (rows as isize + d_max - length as isize).max(0) as usize,
        })
    }
}

/// One phase's taps of a transposed convolution's weight, `[C_in, C_out, K]` →
/// `[C_out, C_in, n_taps]`.
fn phase_weight(
    conv: &ConvTranspose1d,
    taps: &[(isize, usize)],
    device: &burn::tensor::Device,
) -> Tensor<3> {
    let ks: Vec<i64> = taps.iter().map(|(_, k)| *k as i64).collect();
    let index = Tensor::<1, Int>::from_data(TensorData::new(ks, [taps.len()]), device);
    conv.weight.val().select(2, index).swap_dims(0, 1)
}

/// Cross-correlation of `x` `[B, C_in, L]` with `weight` `[C_out, C_in, K]` at `stride`,
/// zero-padded by `left`/`right`, as `[B·L_out, C_in·K] × [C_in·K, C_out]`.
fn gemm_conv(
    x: Tensor<3>,
    weight: Tensor<3>,
    bias: Option<Tensor<1>>,
    stride: usize,
    left: usize,
    right: usize,
) -> Tensor<3> {
    let [batch, channels_in, length] = x.dims();
    let [channels_out, _, kernel] = weight.dims();
    let padded = length + left + right;
    let length_out = (padded - kernel) / stride + 1;
    // Channels-last, padded along the length: [B, L + left + right, C_in].
    let mut x = x.swap_dims(1, 2);
    if left + right > 0 {
        x = x.pad([(left, right), (0, 0)], PadMode::Constant(0.0));
    }
    // Windows as a strided view [B, L_out, C_in, K] (the weight's own (c, k) order).
    let cols = x
        .unfold::<4, _>(1, kernel, stride)
        .reshape([batch * length_out, channels_in * kernel]);
    let weight = weight.reshape([channels_out, channels_in * kernel]);
    // W [C_out, C_in·K] × colsᵀ [C_in·K, B·L_out]: C_out (≥ 64 in the U-Net) is the GEMM's
    // row count, which suits its 64-row AVX-512 tiles even at batch 1 (B·L_out = 16).
    let mut out = weight.matmul(cols.transpose());
    if let Some(bias) = bias {
        out = out + bias.unsqueeze_dim(1);
    }
    out.reshape([channels_out, batch, length_out])
        .swap_dims(0, 1)
}

/// Transposed-convolution cases every implementation is tested on, as `(C_in, C_out,
/// kernel, stride, padding, output padding, length)`: the array VAE decoder's upsampling
/// at its sizes, stride 1, a kernel the stride does not divide, output padding, and a
/// stride above the kernel (a phase with no tap: the bias alone).
#[cfg(test)]
pub(crate) const TRANSPOSE_CASES: [(usize, usize, usize, usize, usize, usize, usize); 6] = [
    (64, 64, 4, 2, 1, 0, 94),
    (32, 16, 4, 2, 1, 0, 376),
    (6, 5, 3, 1, 1, 0, 8),
    (6, 5, 3, 2, 1, 1, 8),
    (6, 5, 5, 2, 2, 0, 8),
    (6, 5, 2, 3, 0, 1, 8),
];

#[cfg(test)]
mod tests {
    use burn::module::Module;
    use burn::nn::conv::{Conv1dConfig, ConvTranspose1dConfig};
    use burn::tensor::{Device, Distribution, Tolerance};

    use super::*;

    fn device() -> Device {
        Default::default()
    }

    fn random(shape: [usize; 3], device: &Device) -> Tensor<3> {
        Tensor::random(shape, Distribution::Normal(0.0, 1.0), device)
    }

    fn close(a: Tensor<3>, b: Tensor<3>) {
        a.into_data()
            .assert_approx_eq::<f32>(&b.into_data(), Tolerance::absolute(1e-4));
    }

    #[test]
    fn conv1d_matches_burn_for_every_shape_used() {
        let device = device();
        // (in, out, kernel, stride, pad, length): the U-Net's block convs, 1×1 residual and
        // downsample; the ResNet1D's stem, strided block and 1×1 strided shortcut on an odd
        // length (748 taxels halve to 374, 187, 94).
        for (cin, cout, k, s, p, l) in [
            (7, 16, 5, 1, 2, 16),
            (16, 8, 1, 1, 0, 16),
            (8, 8, 3, 2, 1, 16),
            (3, 16, 7, 1, 3, 187),
            (16, 32, 3, 2, 1, 187),
            (16, 32, 1, 2, 0, 187),
        ] {
            let conv = Conv1dConfig::new(cin, cout, k)
                .with_stride(s)
                .with_padding(PaddingConfig1d::Explicit(p, p))
                .init(&device);
            let x = random([3, cin, l], &device);
            close(conv1d(&conv, x.clone()), conv.forward(x));
        }
    }

    #[test]
    fn conv_transpose1d_matches_burn_for_the_upsample() {
        let device = device();
        // The decoders' upsample (k 4, s 2, p 1), a stride-1 one, and odd cases: a kernel
        // that does not divide by the stride, output padding, a stride above the kernel.
        for (k, s, p, po) in [
            (4, 2, 1, 0),
            (3, 1, 1, 0),
            (3, 2, 1, 1),
            (5, 2, 2, 0),
            (2, 3, 0, 1),
        ] {
            let conv = ConvTranspose1dConfig::new([6, 5], k)
                .with_stride(s)
                .with_padding(p)
                .with_padding_out(po)
                .init(&device);
            let x = random([2, 6, 8], &device);
            let ours = conv_transpose1d(&conv, x.clone());
            let theirs = conv.forward(x);
            assert_eq!(ours.dims(), theirs.dims());
            close(ours, theirs);
        }
    }

    #[test]
    fn channels_last_convolutions_match_burn() {
        let device = device();
        // The ResNet1D's stem, strided block, 1×1 strided shortcut and stride-1 block on
        // the 748-taxel lengths; the array VAE decoder's refinement and output convs.
        for (cin, cout, k, s, p, l) in [
            (3, 16, 7, 1, 3, 748),
            (16, 32, 3, 2, 1, 187),
            (16, 32, 1, 2, 0, 187),
            (32, 32, 3, 1, 1, 94),
            (64, 64, 1, 1, 0, 47),
            (16, 3, 3, 1, 1, 752),
        ] {
            let conv = Conv1dConfig::new(cin, cout, k)
                .with_stride(s)
                .with_padding(PaddingConfig1d::Explicit(p, p))
                .init(&device);
            let x = random([2, cin, l], &device);
            let ours = conv1d_channels_last(&conv, x.clone().swap_dims(1, 2)).swap_dims(1, 2);
            let theirs = conv.forward(x);
            assert_eq!(ours.dims(), theirs.dims(), "{cin}→{cout} k{k} s{s} L{l}");
            close(ours, theirs);
        }
        // The decoder's upsampling at its sizes, and the odd cases of the channels-first
        // test: a kernel the stride does not divide, output padding, a tap-less phase.
        for (cin, cout, k, s, p, po, l) in TRANSPOSE_CASES {
            let conv = ConvTranspose1dConfig::new([cin, cout], k)
                .with_stride(s)
                .with_padding(p)
                .with_padding_out(po)
                .init(&device);
            let x = random([2, cin, l], &device);
            let ours =
                conv_transpose1d_channels_last(&conv, x.clone().swap_dims(1, 2)).swap_dims(1, 2);
            let theirs = conv.forward(x);
            assert_eq!(ours.dims(), theirs.dims(), "k{k} s{s} p{p} po{po}");
            close(ours, theirs);
        }
    }

    #[test]
    fn channels_last_gradients_match_burn() {
        let device = device().autodiff();
        let conv = Conv1dConfig::new(4, 6, 3)
            .with_stride(2)
            .with_padding(PaddingConfig1d::Explicit(1, 1))
            .init(&device);
        let up = ConvTranspose1dConfig::new([6, 3], 4)
            .with_stride(2)
            .with_padding(1)
            .init(&device);
        let x = random([2, 4, 9], &device).require_grad();
        let grads = |ours: bool| {
            let y = if ours {
                let h = conv1d_channels_last(&conv, x.clone().swap_dims(1, 2));
                conv_transpose1d_channels_last(&up, h).swap_dims(1, 2)
            } else {
                up.forward(conv.forward(x.clone()))
            };
            let g = (y.clone() * y).sum().backward();
            (
                x.grad(&g).expect("x grad"),
                conv.weight.grad(&g).expect("conv weight grad"),
                up.weight.grad(&g).expect("up weight grad"),
                up.bias
                    .as_ref()
                    .expect("bias")
                    .grad(&g)
                    .expect("up bias grad"),
            )
        };
        let (ox, ow, ou, ob) = grads(true);
        let (bx, bw, bu, bb) = grads(false);
        close(ox, bx);
        close(ow, bw);
        close(ou, bu);
        ob.into_data()
            .assert_approx_eq::<f32>(&bb.into_data(), Tolerance::absolute(1e-4));
    }

    #[test]
    fn gradients_match_burn() {
        let device = device().autodiff();
        let conv = Conv1dConfig::new(4, 6, 5)
            .with_padding(PaddingConfig1d::Explicit(2, 2))
            .init(&device);
        let up = ConvTranspose1dConfig::new([6, 3], 4)
            .with_stride(2)
            .with_padding(1)
            .init(&device);
        let x = random([2, 4, 8], &device).require_grad();
        let grads = |ours: bool| {
            let h = if ours {
                conv1d(&conv, x.clone())
            } else {
                conv.forward(x.clone())
            };
            let y = if ours {
                conv_transpose1d(&up, h)
            } else {
                up.forward(h)
            };
            let g = (y.clone() * y).sum().backward();
            let gx = x.grad(&g).expect("x grad");
            let gw = conv.weight.grad(&g).expect("conv weight grad");
            let gu = up.weight.grad(&g).expect("up weight grad");
            (gx, gw, gu)
        };
        let (ox, ow, ou) = grads(true);
        let (bx, bw, bu) = grads(false);
        close(ox, bx);
        close(ow, bw);
        close(ou, bu);
        assert_eq!(conv.num_params(), 4 * 6 * 5 + 6);
    }
}
