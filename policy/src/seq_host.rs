//! Inference of the taxel-array networks on the host: the [`crate::resnet1d::ResNet1d`]
//! encoders and the array VAE's decoder, channels-last `[B, L, C]` from the input to the
//! output, with no tensor op between the layers.
//!
//! At the sizes of the tactile arrays (a few thousand to fifty thousand values per
//! sample) the tensor path spent more time laying data out than multiplying: each
//! convolution padded its input, copied its windows into an im2col matrix and, for the
//! decoder's upsampling, concatenated its output phases, and each GroupNorm and
//! activation round-tripped through their own buffers. On the host, with the windows of a
//! channels-last sequence being contiguous:
//!
//! - **Convolution** (`out[l, o] = b_o + Σ_{k, c} x[s·l + k − p, c] · W[o, c, k]`): the
//!   window of output row l is the `K · C_in` consecutive values of the zero-padded input
//!   from row `s·l`. So the padded sample *is* its im2col matrix `[L_out, K · C_in]`,
//!   with row stride `s · C_in` (rows overlap), and one GEMM per sample against the
//!   weight laid out as `[K · C_in, C_out]` (row `k · C_in + c`) gives the output. No
//!   window is copied.
//! - **Transposed convolution**, in the polyphase form of [`crate::conv`]: output phase r
//!   is a stride-1 correlation with that phase's taps, written straight into rows
//!   `r, r + s, r + 2s, …` of the output (destination row stride `s · C_out`).
//! - **GroupNorm, residual and activation**: [`crate::norm_act`]'s pass, in place.
//!
//! The GEMMs are the `gemm` crate's, the one burn-flex uses, on one thread. Every result
//! is tested against burn's own modules (`Conv1d`, `ConvTranspose1d`, `GroupNorm`, Mish)
//! and against the tensor path. Training (a backward to record) never comes here.

use burn::nn::PaddingConfig1d;
use burn::nn::conv::{Conv1d, ConvTranspose1d};
use burn::tensor::{Device, Tensor, TensorData};

/// A channels-last batch of sequences on the host.
#[derive(Debug, Clone, PartialEq)]
pub struct HostSeq {
    /// `[batch, length, channels]`, row-major.
    pub data: Vec<f32>,
    /// Batch size.
    pub batch: usize,
    /// Sequence length.
    pub length: usize,
    /// Channels.
    pub channels: usize,
}

impl HostSeq {
    /// Reads an untracked f32 tensor `[batch, length, channels]`; `None` for another
    /// dtype.
    pub fn from_tensor(x: &Tensor<3>) -> Option<Self> {
        let [batch, length, channels] = x.dims();
        Some(Self {
            data: x.clone().into_data().try_into_vec().ok()?,
            batch,
            length,
            channels,
        })
    }

    /// Back to a tensor on `device`.
    pub fn into_tensor(self, device: &Device) -> Tensor<3> {
        Tensor::from_data(
            TensorData::new(self.data, [self.batch, self.length, self.channels]),
            device,
        )
    }

    /// The values of sample `b`.
    fn sample(&self, b: usize) -> &[f32] {
        let n = self.length * self.channels;
        &self.data[b * n..(b + 1) * n]
    }

    /// A copy zero-padded by `left`/`right` rows.
    fn padded(&self, left: usize, right: usize) -> Self {
        let c = self.channels;
        let length = self.length + left + right;
        let mut data = vec![0.0; self.batch * length * c];
        for b in 0..self.batch {
            let start = (b * length + left) * c;
            data[start..start + self.length * c].copy_from_slice(self.sample(b));
        }
        Self {
            data,
            batch: self.batch,
            length,
            channels: c,
        }
    }

    /// Rows `start..start + len` of every sample.
    pub fn narrow_rows(&self, start: usize, len: usize) -> Self {
        let c = self.channels;
        let mut data = Vec::with_capacity(self.batch * len * c);
        for b in 0..self.batch {
            data.extend_from_slice(&self.sample(b)[start * c..(start + len) * c]);
        }
        Self {
            data,
            batch: self.batch,
            length: len,
            channels: c,
        }
    }
}

/// A parameter tensor's values; `None` for another dtype.
fn values<const D: usize>(t: Tensor<D>) -> Option<Vec<f32>> {
    t.into_data().try_into_vec().ok()
}

/// `conv.forward` on the host (see the module doc); `None` for what it does not cover
/// (dilation, groups, same padding, a dtype other than f32, an input shorter than the
/// kernel), which the caller computes with tensors instead.
///
/// # Shapes
/// - `x`: `[batch, length, channels_in]` → `[batch, length_out, channels_out]`.
pub fn conv1d(conv: &Conv1d, x: &HostSeq) -> Option<HostSeq> {
    let (left, right) = match &conv.padding {
        PaddingConfig1d::Valid => (0, 0),
        PaddingConfig1d::Explicit(left, right) => (*left, *right),
        _ => return None,
    };
    if conv.dilation != 1 || conv.groups != 1 || conv.stride == 0 {
        return None;
    }
    let [channels_out, channels_in, kernel] = conv.weight.dims();
    if channels_in != x.channels {
        return None;
    }
    let weight = values(conv.weight.val())?;
    // [C_out, C_in, K] → rows k · C_in + c of [K · C_in, C_out].
    let mut taps = vec![0.0; kernel * channels_in * channels_out];
    for o in 0..channels_out {
        for c in 0..channels_in {
            for k in 0..kernel {
                taps[(k * channels_in + c) * channels_out + o] =
                    weight[(o * channels_in + c) * kernel + k];
            }
        }
    }
    let bias = match &conv.bias {
        Some(b) => Some(values(b.val())?),
        None => None,
    };
    let padded = x.padded(left, right);
    let length_out = padded.length.checked_sub(kernel)? / conv.stride + 1;
    let mut out = HostSeq {
        data: vec![0.0; x.batch * length_out * channels_out],
        batch: x.batch,
        length: length_out,
        channels: channels_out,
    };
    for b in 0..x.batch {
        let dst = &mut out.data[b * length_out * channels_out..(b + 1) * length_out * channels_out];
        let windows = Windows {
            offset: 0,
            stride: conv.stride * channels_in,
            depth: kernel * channels_in,
            rows: length_out,
        };
        correlate(
            padded.sample(b),
            windows,
            &taps,
            bias.as_deref(),
            dst,
            channels_out,
            channels_out,
        )?;
    }
    Some(out)
}

/// `conv.forward` of a transposed convolution on the host, polyphase (see the module
/// doc); `None` where [`crate::conv::conv_transpose1d`] falls back to burn's, or for a
/// dtype other than f32.
///
/// # Shapes
/// - `x`: `[batch, length, channels_in]` → `[batch, length_out, channels_out]`.
pub fn conv_transpose1d(conv: &ConvTranspose1d, x: &HostSeq) -> Option<HostSeq> {
    let plan = crate::conv::TransposePlan::new(conv, x.length)?;
    let [channels_in, channels_out, kernel] = conv.weight.dims();
    if channels_in != x.channels {
        return None;
    }
    let weight = values(conv.weight.val())?;
    let bias = match &conv.bias {
        Some(b) => Some(values(b.val())?),
        None => None,
    };
    let stride = plan.stride;
    let padded = x.padded(plan.left, plan.right);
    let rows_total = plan.rows * stride;
    let mut out = HostSeq {
        data: vec![0.0; x.batch * rows_total * channels_out],
        batch: x.batch,
        length: rows_total,
        channels: channels_out,
    };
    for (r, phase) in plan.phases.iter().enumerate() {
        // This phase's taps, in offset order: rows j · C_in + c of [n · C_in, C_out].
        let mut taps = vec![0.0; phase.len() * channels_in * channels_out];
        for (j, &(_, k)) in phase.iter().enumerate() {
            for c in 0..channels_in {
                for o in 0..channels_out {
                    taps[(j * channels_in + c) * channels_out + o] =
                        weight[(c * channels_out + o) * kernel + k];
                }
            }
        }
        let first = phase
            .first()
            .map_or(0, |&(d, _)| (d + plan.left as isize) as usize);
        for b in 0..x.batch {
            let sample = rows_total * channels_out;
            // Rows r, r + s, …: start at row r, stride s rows.
            let dst = &mut out.data[b * sample + r * channels_out..(b + 1) * sample];
            let windows = Windows {
                offset: first * channels_in,
                stride: channels_in,
                depth: phase.len() * channels_in,
                rows: plan.rows,
            };
            correlate(
                padded.sample(b),
                windows,
                &taps,
                bias.as_deref(),
                dst,
                stride * channels_out,
                channels_out,
            )?;
        }
    }
    Some(out.narrow_rows(0, plan.length_out))
}

/// The rows of a [`correlate`]: `rows` windows of `depth` values from `offset`, `stride`
/// apart.
#[derive(Debug, Clone, Copy)]
struct Windows {
    offset: usize,
    stride: usize,
    depth: usize,
    rows: usize,
}

/// `dst[l · dst_stride + o] = bias_o + Σ_j src[offset + l · stride + j] · taps[j, o]` for
/// `l < rows`, `j < depth`, `o < C_out`: one GEMM, the source windows read in place.
/// `None` (nothing written) if a window or a destination row would fall outside its
/// slice.
fn correlate(
    src: &[f32],
    windows: Windows,
    taps: &[f32],
    bias: Option<&[f32]>,
    dst: &mut [f32],
    dst_stride: usize,
    channels_out: usize,
) -> Option<()> {
    let Windows {
        offset,
        stride,
        depth,
        rows,
    } = windows;
    if rows == 0 || channels_out == 0 {
        return Some(());
    }
    let fits = offset + (rows - 1) * stride + depth <= src.len()
        && (rows - 1) * dst_stride + channels_out <= dst.len()
        && taps.len() == depth * channels_out
        && bias.is_none_or(|b| b.len() == channels_out);
    if !fits {
        return None;
    }
    if let Some(bias) = bias {
        for l in 0..rows {
            dst[l * dst_stride..l * dst_stride + channels_out].copy_from_slice(bias);
        }
    }
    if depth == 0 {
        return Some(());
    }
    // SAFETY: `fits` bounds every element the GEMM reads (source rows
    // `offset + l·src_stride .. + depth`, the taps `[depth, C_out]`) and writes
    // (destination rows `l·dst_stride .. + C_out`); the three slices do not alias (dst is
    // borrowed mutably).
    unsafe {
        gemm::gemm(
            rows,
            channels_out,
            depth,
            dst.as_mut_ptr(),
            1,
            dst_stride as isize,
            bias.is_some(),
            src.as_ptr().add(offset),
            1,
            stride as isize,
            taps.as_ptr(),
            1,
            channels_out as isize,
            1.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
    Some(())
}

#[cfg(test)]
mod tests {
    use burn::nn::conv::{Conv1dConfig, ConvTranspose1dConfig};
    use burn::tensor::{Distribution, Tolerance};

    use super::*;

    fn close(ours: HostSeq, theirs: Tensor<3>) {
        let device = theirs.device();
        assert_eq!(
            [ours.batch, ours.length, ours.channels],
            theirs.dims(),
            "shape"
        );
        ours.into_tensor(&device)
            .into_data()
            .assert_approx_eq::<f32>(&theirs.into_data(), Tolerance::absolute(1e-4));
    }

    #[test]
    fn convolutions_match_burn_for_every_shape_used() {
        let device = Device::default();
        // The ResNet1D's stem, strided block, 1×1 strided shortcut and stride-1 block on
        // the 748-taxel lengths; the decoder's refinement and output convs; no bias.
        for (cin, cout, k, s, p, l, bias) in [
            (3, 16, 7, 1, 3, 748, true),
            (16, 32, 3, 2, 1, 187, true),
            (16, 32, 1, 2, 0, 187, true),
            (32, 32, 3, 1, 1, 94, true),
            (64, 64, 1, 1, 0, 47, true),
            (16, 3, 3, 1, 1, 752, true),
            (5, 4, 3, 2, 0, 9, false),
        ] {
            let conv = Conv1dConfig::new(cin, cout, k)
                .with_stride(s)
                .with_padding(PaddingConfig1d::Explicit(p, p))
                .with_bias(bias)
                .init(&device);
            let x = Tensor::<3>::random([3, l, cin], Distribution::Normal(0.0, 1.0), &device);
            let ours = conv1d(&conv, &HostSeq::from_tensor(&x).expect("f32")).expect("covered");
            close(ours, conv.forward(x.swap_dims(1, 2)).swap_dims(1, 2));
        }
    }

    #[test]
    fn transposed_convolutions_match_burn() {
        let device = Device::default();
        // The decoder's upsampling at its sizes, and the odd cases of the tensor path's
        // test: stride 1, a kernel the stride does not divide, output padding, a stride
        // above the kernel (a phase with no tap: the bias alone).
        for (cin, cout, k, s, p, po, l) in crate::conv::TRANSPOSE_CASES {
            let conv = ConvTranspose1dConfig::new([cin, cout], k)
                .with_stride(s)
                .with_padding(p)
                .with_padding_out(po)
                .init(&device);
            let x = Tensor::<3>::random([2, l, cin], Distribution::Normal(0.0, 1.0), &device);
            let ours =
                conv_transpose1d(&conv, &HostSeq::from_tensor(&x).expect("f32")).expect("covered");
            close(ours, conv.forward(x.swap_dims(1, 2)).swap_dims(1, 2));
        }
    }

    #[test]
    fn what_is_not_covered_is_declined() {
        let device = Device::default();
        let x = HostSeq::from_tensor(&Tensor::<3>::zeros([1, 4, 3], &device)).expect("f32");
        let dilated = Conv1dConfig::new(3, 2, 3).with_dilation(2).init(&device);
        assert!(conv1d(&dilated, &x).is_none());
        let wide = Conv1dConfig::new(3, 2, 9).init(&device);
        assert!(conv1d(&wide, &x).is_none(), "kernel longer than the input");
        let other_channels = Conv1dConfig::new(5, 2, 1).init(&device);
        assert!(conv1d(&other_channels, &x).is_none());
    }
}
