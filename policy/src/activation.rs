//! Mish with one exponential.
//!
//! burn's `mish` is `x · tanh(softplus(x))`: a threshold mask, `exp`, `log1p`, `tanh` and a
//! product, three scalar transcendental passes that took about 13 % of a U-Net training
//! step on the flex backend. With `u = eˣ`, `tanh(ln(1 + u)) = (u² + 2u) / (u² + 2u + 2)`,
//! so `mish(x) = x · n / (n + 2)` with `n = u (u + 2)`: one `exp`, and autodiff's backward
//! is built from the same cheap products. `x` is capped at 20 inside the exponential (the
//! ratio is 1 in f32 from x ≈ 9 on), so nothing overflows.
//!
//! On a tracked input the composite would record seven autodiff nodes, each with its
//! own full-size backward pass. Instead the value and the derivative are computed on the
//! detached input, and the output is `value + (x·d − detach(x·d))`: its value is exactly
//! `value` (a − a = 0), and its only gradient path is `x·d`, so the
//! backward is one product with the derivative
//!
//! > `mish′(x) = tanh(sp) + x · sech²(sp) · σ(x) = t + 4·x·u·(u + 1) / (n + 2)²`,
//!
//! with `sp = ln(1 + u)`, `t = n / (n + 2)`, `sech²(sp) = 4(u + 1)² / (n + 2)²` and
//! `σ(x) = u / (1 + u)`; with `x` capped, the second term is below 1e-15 above the cap.

use burn::tensor::Tensor;

/// Above this the ratio `n / (n + 2)` is exactly 1 in f32; it keeps `u²` finite.
const EXP_CAP: f32 = 20.0;

/// Mish, `x · tanh(ln(1 + eˣ))`, element-wise.
///
/// # Shapes
/// - `x`: any → same.
pub fn mish<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    let tracked = x.is_tracked();
    let plain = if tracked {
        x.clone().detach()
    } else {
        x.clone()
    };
    let capped = plain.clone().clamp_max(EXP_CAP);
    let u = capped.clone().exp();
    let n = u.clone() * (u.clone() + 2.0);
    let denominator = n.clone() + 2.0;
    let ratio = n / denominator.clone();
    if !tracked {
        return plain * ratio;
    }
    let slope =
        ratio.clone() + capped * u.clone() * (u + 1.0) * 4.0 / (denominator.clone() * denominator);
    let value = plain * ratio;
    let linear = x * slope;
    value + (linear.clone() - linear.detach())
}

#[cfg(test)]
mod tests {
    use burn::tensor::{Device, Tolerance};

    use super::*;

    fn inputs(device: &Device) -> Tensor<1> {
        let values: Vec<f32> = (-120..=120).map(|i| i as f32 * 0.25).collect();
        Tensor::from_floats(values.as_slice(), device)
    }

    #[test]
    fn matches_the_definition_over_the_whole_range() {
        let device = Device::default();
        let ours = mish(inputs(&device));
        let reference = burn::tensor::activation::mish(inputs(&device));
        ours.clone()
            .into_data()
            .assert_approx_eq::<f32>(&reference.into_data(), Tolerance::absolute(1e-5));
        let far = mish(Tensor::<1>::from_floats([-200.0, 200.0, 1e30], &device));
        let far: Vec<f32> = far.into_data().try_to_vec::<f32>().expect("f32");
        assert_eq!(far, vec![-0.0, 200.0, 1e30]);
    }

    #[test]
    fn a_tracked_input_gives_the_same_values() {
        let device = Device::default().autodiff();
        let plain = mish(inputs(&device)).into_data();
        let tracked = mish(inputs(&device).require_grad()).into_data();
        assert_eq!(plain, tracked);
    }

    #[test]
    fn gradient_matches_burns_mish() {
        let device = Device::default().autodiff();
        let grad = |ours: bool| {
            let x = inputs(&device).require_grad();
            let y = if ours {
                mish(x.clone())
            } else {
                burn::tensor::activation::mish(x.clone())
            };
            let grads = y.sum().backward();
            x.grad(&grads).expect("grad").into_data()
        };
        grad(true).assert_approx_eq::<f32>(&grad(false), Tolerance::absolute(1e-5));
    }
}
