//! 2D convolution, GroupNorm and max pooling on **channels-last** (`[B, H, W, C]`)
//! feature maps, each convolution one large matrix product: the ResNet-18 camera
//! encoders' arithmetic.
//!
//! burn-flex runs a 2D convolution per batch item as an NHWC conversion, an im2col and a
//! GEMM whose columns are one image's output pixels, and its backward as a further
//! convolution and a transposed one; it also converts every feature map between the
//! channels-first layout and its own channels-last one on the way in and out of each
//! convolution. Here the feature map stays channels-last from the stem to the spatial
//! softmax, and a convolution with a `kh × kw` kernel at stride `(sh, sw)` is
//!
//! > `out [B·H_out·W_out, C_out] = cols [B·H_out·W_out, kh·kw·C] × Wᵀ (+ bias)`,
//!
//! `W` the weight `[C_out, C_in, kh, kw]` permuted to `[C_out, kh, kw, C_in]` and
//! flattened: one GEMM over the whole batch, whose output already is the channels-last
//! `[B, H_out, W_out, C_out]`. `cols` is the im2col, row `(b, r, c)` holding the window of
//! output pixel `(r, c)` in the weight's own `(i, j, c)` order, zero where the window
//! overhangs the (padded) map. It is built one of three ways ([`Windows::im2col`]):
//!
//! - **tracked input** (a feature map that needs a gradient): the rows of the
//!   `[B·H·W + 1, C]` map (the extra row is the fill) gathered by one index, so the
//!   backward is a single scatter-add. Copying strided views instead would cost a
//!   full-size zero-fill and add per kernel offset in the backward (measured: 28 % of a
//!   cpu-profile training step);
//! - **untracked, fewer than 16 channels** (the camera images): written on the host,
//!   each window row one run of `kw·C` adjacent floats;
//! - **untracked** otherwise (inference): `x` padded to `Hq = sh·(H_out + ⌈(kh − 1)/sh⌉)`
//!   rows (and the matching `Wq` columns) and viewed as `[B, Hq/sh, sh, Wq/sw, sw, C]`,
//!   a free reshape in which kernel offset `(i, j)` of every output pixel `(r, c)` is
//!   `[b, r + i / sh, i % sh, c + j / sw, j % sw]`: one strided view per offset,
//!   concatenated along the channels (one copy).
//!
//! Autodiff runs the backward as two GEMMs of the same size plus the gather's
//! scatter-add. GroupNorm ([`crate::group_norm::group_norm_channels_last`]) and the
//! stem's max pool run on the same layout. The modules
//! keep burn's [`Conv2d`] and [`GroupNorm`](burn::nn::GroupNorm) parameters (same names and shapes), so
//! checkpoints do not change; only the arithmetic and the layout between layers do.
//!
//! Supported: dilation 1, groups 1, explicit or no padding (all this crate uses).
//! Anything else goes through burn's own forward, transposed on the way in and out.

use burn::nn::PaddingConfig2d;
use burn::nn::conv::Conv2d;
use std::collections::HashMap;
use std::sync::{Mutex, OnceLock};

use burn::tensor::ops::PadMode;
use burn::tensor::{Device, Int, Tensor, TensorData};

/// An NCHW tensor as NHWC (a view; the next op that needs contiguity copies it).
pub fn to_channels_last(x: Tensor<4>) -> Tensor<4> {
    x.permute([0, 2, 3, 1])
}

/// An NHWC tensor as NCHW.
pub fn to_channels_first(x: Tensor<4>) -> Tensor<4> {
    x.permute([0, 3, 1, 2])
}

/// Averages each `p × p` block of a **channels-first** map (`p` must divide the height
/// and the width; 1 returns `x`): the input pooling of the Digit360 networks.
///
/// # Shapes
/// - `x`: `[n, c, h, w]` → `[n, c, h / p, w / p]`.
pub fn mean_pool_exact(x: Tensor<4>, p: usize) -> Tensor<4> {
    if p <= 1 {
        return x;
    }
    let [n, c, h, w] = x.dims();
    let (i, j) = (h / p, w / p);
    // [n, c, h, w] as [n · c · i, p, j, p]: average the two p axes.
    x.reshape([n * c * i, p, j, p])
        .mean_dim(3)
        .mean_dim(1)
        .reshape([n, c, i, j])
}

/// A window layout: the input size, kernel, stride and padding `(top, left, bottom, right)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
struct Windows {
    batch: usize,
    size: [usize; 2],
    kernel: [usize; 2],
    stride: [usize; 2],
    pad: (usize, usize, usize, usize),
}

impl Windows {
    fn out_size(&self) -> [usize; 2] {
        let (top, left, bottom, right) = self.pad;
        let [h, w] = self.size;
        let [kh, kw] = self.kernel;
        let [sh, sw] = self.stride;
        [
            (h + top + bottom - kh) / sh + 1,
            (w + left + right - kw) / sw + 1,
        ]
    }

    /// For every output pixel `(b, r, c)` and kernel offset `(i, j)`, in that order, the
    /// row of the input pixel in `[B·H·W (+ 1 fill row), C]`; the fill row `B·H·W` for
    /// the padding.
    fn rows(&self) -> Vec<i64> {
        let [h, w] = self.size;
        let [ho, wo] = self.out_size();
        let [kh, kw] = self.kernel;
        let [sh, sw] = self.stride;
        let (top, left, _, _) = self.pad;
        let fill = (self.batch * h * w) as i64;
        let mut rows = Vec::with_capacity(self.batch * ho * wo * kh * kw);
        for b in 0..self.batch {
            for r in 0..ho {
                for c in 0..wo {
                    for i in 0..kh {
                        let y = (r * sh + i).checked_sub(top).filter(|y| *y < h);
                        for j in 0..kw {
                            let x = (c * sw + j).checked_sub(left).filter(|x| *x < w);
                            rows.push(match (y, x) {
                                (Some(y), Some(x)) => ((b * h + y) * w + x) as i64,
                                _ => fill,
                            });
                        }
                    }
                }
            }
        }
        rows
    }

    /// [`Self::rows`] as a tensor, built once per layout and device and then reused by
    /// every thread (a training step's shards run on several).
    fn row_tensor(&self, device: &Device) -> Tensor<1, Int> {
        type Cache = Mutex<HashMap<(Windows, String), Tensor<1, Int>>>;
        static CACHE: OnceLock<Cache> = OnceLock::new();
        let key = (*self, format!("{device:?}"));
        let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
        let mut cache = cache
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        cache
            .entry(key)
            .or_insert_with(|| {
                let rows = self.rows();
                let n = rows.len();
                Tensor::from_data(TensorData::new(rows, [n]), device)
            })
            .clone()
    }

    /// The windows of `x` as `[B·H_out·W_out, kh·kw·C]`, in the weight's own `(i, j, c)`
    /// order: the im2col, filled with `fill` where a window overhangs the map.
    ///
    /// A tracked `x` is gathered as rows, so that its backward is one scatter-add
    /// ([`Self::rows`]); an untracked one (the images, or inference) is copied from one
    /// strided view per kernel offset, which needs no index (see the module doc).
    fn im2col(&self, x: Tensor<4>, fill: f32) -> Tensor<2> {
        let [batch, h, w, c] = x.dims();
        let [ho, wo] = self.out_size();
        let [kh, kw] = self.kernel;
        if x.is_tracked() {
            let device = x.device();
            let flat = Tensor::cat(
                vec![
                    x.reshape([batch * h * w, c]),
                    Tensor::full([1, c], fill, &device),
                ],
                0,
            );
            return flat
                .select(0, self.row_tensor(&device))
                .reshape([batch * ho * wo, kh * kw * c]);
        }
        if c < MIN_VIEW_CHANNELS {
            return self.host_im2col(x, fill);
        }
        let views = self.views(x, fill);
        let cols = if views.len() == 1 {
            views.into_iter().next().expect("one view")
        } else {
            Tensor::cat(views, 5)
        };
        cols.reshape([batch * ho * wo, kh * kw * c])
    }

    /// The im2col written on the host: each window row is one run of `kw·C` adjacent
    /// floats of the channels-last input, copied whole. For the camera images (C = 3) a
    /// view per offset would copy runs of 3 floats, several times slower.
    fn host_im2col(&self, x: Tensor<4>, fill: f32) -> Tensor<2> {
        let [batch, h, w, c] = x.dims();
        let device = x.device();
        let [ho, wo] = self.out_size();
        let [kh, kw] = self.kernel;
        let [sh, sw] = self.stride;
        let (top, left, _, _) = self.pad;
        let data = x.into_data().convert::<f32>();
        let src: &[f32] = data.as_slice().expect("converted to f32");
        let row_len = kw * c;
        let width = kh * row_len;
        let mut cols = vec![fill; batch * ho * wo * width];
        for (n, out) in cols.chunks_exact_mut(width).enumerate() {
            let (b, r, col) = (n / (ho * wo), (n / wo) % ho, n % wo);
            // Columns of the window inside the map: j in first..last.
            let x0 = (col * sw) as isize - left as isize;
            let first = (-x0).clamp(0, kw as isize) as usize;
            let last = (w as isize - x0).clamp(0, kw as isize) as usize;
            if first >= last {
                continue;
            }
            for i in 0..kh {
                let Some(y) = (r * sh + i).checked_sub(top).filter(|y| *y < h) else {
                    continue;
                };
                let start = ((b * h + y) * w) as isize + x0 + first as isize;
                let start = start as usize * c;
                let len = (last - first) * c;
                out[i * row_len + first * c..i * row_len + first * c + len]
                    .copy_from_slice(&src[start..start + len]);
            }
        }
        Tensor::from_data(TensorData::new(cols, [batch * ho * wo, width]), &device)
    }

    /// One strided view `[B, H_out, 1, W_out, 1, C]` per kernel offset, row-major in
    /// `(i, j)`.
    fn views(&self, x: Tensor<4>, fill: f32) -> Vec<Tensor<6>> {
        let [batch, h, w, c] = x.dims();
        let (top, left, bottom, right) = self.pad;
        let [kh, kw] = self.kernel;
        let [sh, sw] = self.stride;
        let [ho, wo] = self.out_size();
        let (hp, wp) = (h + top + bottom, w + left + right);
        // Rows and columns the strided view needs: every window's start plus one stride.
        let (hq, wq) = (
            sh * (ho + (kh - 1).div_ceil(sh)),
            sw * (wo + (kw - 1).div_ceil(sw)),
        );
        let mut x = x;
        let (extra_h, extra_w) = (hq.saturating_sub(hp), wq.saturating_sub(wp));
        if top + bottom + extra_h + left + right + extra_w > 0 {
            x = x.pad(
                [(top, bottom + extra_h), (left, right + extra_w), (0, 0)],
                PadMode::Constant(fill),
            );
        }
        if hp > hq {
            x = x.narrow(1, 0, hq);
        }
        if wp > wq {
            x = x.narrow(2, 0, wq);
        }
        let grid = x.reshape([batch, hq / sh, sh, wq / sw, sw, c]);
        let mut views = Vec::with_capacity(kh * kw);
        for i in 0..kh {
            for j in 0..kw {
                views.push(
                    grid.clone()
                        .narrow(1, i / sh, ho)
                        .narrow(2, i % sh, 1)
                        .narrow(3, j / sw, wo)
                        .narrow(4, j % sw, 1),
                );
            }
        }
        views
    }
}

/// Inputs with fewer channels (the camera images) are laid out by
/// [`Windows::host_im2col`] when untracked.
const MIN_VIEW_CHANNELS: usize = 16;

/// `(top, left, bottom, right)` of a padding this module computes itself.
fn explicit_padding(padding: &PaddingConfig2d) -> Option<(usize, usize, usize, usize)> {
    match padding {
        PaddingConfig2d::Valid => Some((0, 0, 0, 0)),
        PaddingConfig2d::Explicit(top, left, bottom, right) => Some((*top, *left, *bottom, *right)),
        PaddingConfig2d::Same => None,
    }
}

/// `conv.forward(x)` on a channels-last input, computed as one GEMM (see the module doc).
///
/// # Shapes
/// - `x`: `[batch, h, w, channels_in]` → `[batch, h_out, w_out, channels_out]`.
pub fn conv2d(conv: &Conv2d, x: Tensor<4>) -> Tensor<4> {
    let (Some(pad), [1, 1], 1) = (explicit_padding(&conv.padding), conv.dilation, conv.groups)
    else {
        return to_channels_last(conv.forward(to_channels_first(x)));
    };
    let [batch, h, w, channels_in] = x.dims();
    let [channels_out, _, kh, kw] = conv.weight.dims();
    let windows = Windows {
        batch,
        size: [h, w],
        kernel: [kh, kw],
        stride: conv.stride,
        pad,
    };
    let [ho, wo] = windows.out_size();
    let cols = if [kh, kw] == [1, 1] && conv.stride == [1, 1] && pad == (0, 0, 0, 0) {
        x.reshape([batch * h * w, channels_in])
    } else {
        windows.im2col(x, 0.0)
    };
    let weight = conv
        .weight
        .val()
        .permute([0, 2, 3, 1])
        .reshape([channels_out, kh * kw * channels_in]);
    let mut out = cols.matmul(weight.transpose());
    if let Some(bias) = &conv.bias {
        out = out + bias.val().unsqueeze_dim(0);
    }
    out.reshape([batch, ho, wo, channels_out])
}

/// Max pooling on a channels-last input with `-∞` padding, as burn's `MaxPool2d` with
/// explicit padding and dilation 1.
///
/// # Shapes
/// - `x`: `[batch, h, w, channels]` → `[batch, h_out, w_out, channels]`.
pub fn max_pool2d(
    x: Tensor<4>,
    kernel: [usize; 2],
    stride: [usize; 2],
    pad: (usize, usize, usize, usize),
) -> Tensor<4> {
    let [batch, h, w, channels] = x.dims();
    let windows = Windows {
        batch,
        size: [h, w],
        kernel,
        stride,
        pad,
    };
    let [ho, wo] = windows.out_size();
    windows
        .im2col(x, f32::NEG_INFINITY)
        .reshape([batch * ho * wo, kernel[0] * kernel[1], channels])
        .max_dim(1)
        .reshape([batch, ho, wo, channels])
}

#[cfg(test)]
mod tests {
    use burn::nn::Initializer;
    use burn::nn::conv::Conv2dConfig;
    use burn::nn::pool::MaxPool2dConfig;
    use burn::tensor::{Device, Distribution, Tolerance};

    use super::*;

    fn device() -> Device {
        Default::default()
    }

    fn random(shape: [usize; 4], device: &Device) -> Tensor<4> {
        Tensor::random(shape, Distribution::Normal(0.0, 1.0), device)
    }

    fn close(a: Tensor<4>, b: Tensor<4>, tolerance: f32) {
        assert_eq!(a.dims(), b.dims());
        a.into_data()
            .assert_approx_eq::<f32>(&b.into_data(), Tolerance::rel_abs(1e-5, tolerance));
    }

    fn conv(
        cin: usize,
        cout: usize,
        k: usize,
        s: usize,
        p: usize,
        bias: bool,
        device: &Device,
    ) -> Conv2d {
        Conv2dConfig::new([cin, cout], [k, k])
            .with_stride([s, s])
            .with_padding(PaddingConfig2d::Explicit(p, p, p, p))
            .with_bias(bias)
            .with_initializer(Initializer::Normal {
                mean: 0.0,
                std: 0.2,
            })
            .init(device)
    }

    /// Every convolution shape the camera encoders use, at their smallest widths: the
    /// 7×7/2 stem on the images, the 3×3 block convolutions at stride 1 and 2, the 1×1/2
    /// projection, the 1×1 keypoint convolution (with bias), on odd and even sizes (the
    /// cpu profile's 40 × 72 crop runs 20 × 36 → 10 × 18 → 5 × 9 → 3 × 5; the paper's
    /// 162 × 288 runs 81 × 144 → 41 × 72 → …). Fewer than 16 input channels take the host
    /// im2col when untracked, 16 or more the strided views; tracked inputs the gather.
    /// `(in, out, kernel, stride, padding, bias, [h, w])`.
    type Case = (usize, usize, usize, usize, usize, bool, [usize; 2]);

    const SHAPES: [Case; 9] = [
        (3, 16, 7, 2, 3, false, [40, 72]),
        (3, 8, 7, 2, 3, false, [27, 33]),
        (16, 16, 3, 1, 1, false, [10, 18]),
        (16, 32, 3, 2, 1, false, [5, 9]),
        (16, 32, 1, 2, 0, false, [5, 9]),
        (32, 6, 1, 1, 0, true, [3, 5]),
        (8, 8, 3, 1, 1, false, [10, 18]),
        (8, 16, 1, 2, 0, false, [5, 9]),
        (4, 8, 3, 1, 1, true, [7, 7]),
    ];

    #[test]
    fn conv2d_matches_burn_for_every_shape_used() {
        let device = device();
        for (cin, cout, k, s, p, bias, [h, w]) in SHAPES {
            let conv = conv(cin, cout, k, s, p, bias, &device);
            let x = random([2, cin, h, w], &device);
            let ours = to_channels_first(conv2d(&conv, to_channels_last(x.clone())));
            close(ours, conv.forward(x), 1e-4);
        }
    }

    #[test]
    fn conv2d_gradients_match_burn() {
        let device = device().autodiff();
        for (cin, cout, k, s, p, bias, [h, w]) in SHAPES {
            let conv = conv(cin, cout, k, s, p, bias, &device);
            let x = random([2, cin, h, w], &device).require_grad();
            let grads = |ours: bool| {
                let y = if ours {
                    to_channels_first(conv2d(&conv, to_channels_last(x.clone())))
                } else {
                    conv.forward(x.clone())
                };
                // A non-uniform upstream gradient.
                let g = (y.clone() * y).sum().backward();
                let gx = x.grad(&g).expect("x grad");
                let gw = conv.weight.grad(&g).expect("weight grad");
                let gb = conv.bias.as_ref().map(|b| b.grad(&g).expect("bias grad"));
                (gx, gw, gb)
            };
            let (ox, ow, ob) = grads(true);
            let (bx, bw, bb) = grads(false);
            close(ox, bx, 1e-3);
            close(ow, bw.clone(), 1e-3);
            // An untracked input (the images): only the weight has a gradient.
            let data = x.clone().detach();
            let y = to_channels_first(conv2d(&conv, to_channels_last(data)));
            let g = (y.clone() * y).sum().backward();
            close(conv.weight.grad(&g).expect("weight grad"), bw, 1e-3);
            if let (Some(o), Some(b)) = (ob, bb) {
                o.into_data()
                    .assert_approx_eq::<f32>(&b.into_data(), Tolerance::rel_abs(1e-5, 1e-3));
            }
        }
    }

    #[test]
    fn max_pool_matches_burn_values_and_gradients() {
        let device = device().autodiff();
        let pool = MaxPool2dConfig::new([3, 3])
            .with_strides([2, 2])
            .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
            .init();
        for [h, w] in [[20, 36], [81, 144], [5, 9]] {
            let x = random([2, 4, h, w], &device).require_grad();
            let go = |ours: bool| {
                let y = if ours {
                    to_channels_first(max_pool2d(
                        to_channels_last(x.clone()),
                        [3, 3],
                        [2, 2],
                        (1, 1, 1, 1),
                    ))
                } else {
                    pool.forward(x.clone())
                };
                let g = (y.clone() * y.clone()).sum().backward();
                (y.inner(), x.grad(&g).expect("x grad"))
            };
            let (oy, ox) = go(true);
            let (by, bx) = go(false);
            close(oy, by, 0.0);
            close(ox, bx, 1e-5);
        }
    }
}
