//! diffusion_policy's `EMAModel` (`diffusion_policy/model/diffusion/ema_model.py`): an
//! exponential moving average of a model's parameters, used for evaluation and saved with
//! every checkpoint. The decay warms up as `1 − (1 + step / inv_gamma)^−power`, clamped to
//! `[min_value, max_value]`, with diffusion_policy's defaults power 0.75, inv_gamma 1,
//! min 0, max 0.9999, update_after_step 0.

use std::collections::VecDeque;

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param};
use burn::tensor::Tensor;
use serde::{Deserialize, Serialize};

/// The EMA settings (diffusion_policy `ema:` block).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EmaConfig {
    /// Warm-up exponent (0.75: "reaches 0.999 at 10K steps, 0.9999 at 215.4K steps").
    pub power: f64,
    /// Inverse multiplicative factor of the step (1).
    pub inv_gamma: f64,
    /// Lower clamp of the decay (0).
    pub min_value: f64,
    /// Upper clamp of the decay (0.9999).
    pub max_value: f64,
    /// Steps before averaging starts (0).
    pub update_after_step: u64,
}

impl Default for EmaConfig {
    fn default() -> Self {
        Self {
            power: 0.75,
            inv_gamma: 1.0,
            min_value: 0.0,
            max_value: 0.9999,
            update_after_step: 0,
        }
    }
}

impl EmaConfig {
    /// The decay used by the update at `optimization_step` (diffusion_policy's `get_decay`:
    /// `step = max(0, optimization_step − update_after_step − 1)`; 0 while `step ≤ 0`).
    #[must_use]
    pub fn decay(&self, optimization_step: u64) -> f64 {
        let step = optimization_step.saturating_sub(self.update_after_step + 1);
        if step == 0 {
            return 0.0;
        }
        let value = 1.0 - (1.0 + step as f64 / self.inv_gamma).powf(-self.power);
        value.min(self.max_value).max(self.min_value)
    }
}

/// The EMA update found a model of another structure.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("EMA update: the model has {model} float parameters where the EMA copy has {ema}")]
pub struct EmaMismatch {
    /// Float parameter tensors of the trained model.
    pub model: usize,
    /// Float parameter tensors of the EMA copy.
    pub ema: usize,
}

/// An EMA copy of a burn module.
#[derive(Debug, Clone)]
pub struct Ema<M: Module> {
    /// The averaged model (outside autodiff), the one to evaluate and deploy.
    pub model: M,
    /// Updates done so far (diffusion_policy's `optimization_step`).
    pub optimization_step: u64,
    /// The settings.
    pub config: EmaConfig,
}

impl<M: Module> Ema<M> {
    /// Starts the average at a copy of `model` (diffusion_policy deep-copies the model).
    pub fn new(model: &M, config: EmaConfig) -> Self {
        // burn initialises parameters lazily, and a clone of a lazy parameter shares its
        // pending initialisation: turning gradients off on a copy would reach the model
        // being trained too. Materialise every parameter first.
        model.visit(&mut Collect::default());
        Self::from_parts(model.clone(), 0, config)
    }

    /// Resumes an average (e.g. loaded from a checkpoint) at `optimization_step`.
    ///
    /// The average lives outside autodiff ([`Module::valid`]): on an autodiff device every
    /// blend would otherwise add a node to a graph that no backward ever consumes, and the
    /// update would slow down step after step.
    pub fn from_parts(model: M, optimization_step: u64, config: EmaConfig) -> Self {
        Self {
            model: model.valid(),
            optimization_step,
            config,
        }
    }

    /// The decay the next [`Self::update`] will use.
    #[must_use]
    pub fn next_decay(&self) -> f64 {
        self.config.decay(self.optimization_step)
    }

    /// `ema ← decay · ema + (1 − decay) · param` for every float parameter, then counts the
    /// step. Call once after every optimizer step.
    ///
    /// # Errors
    /// [`EmaMismatch`] when `model` has another number of float parameters (the EMA copy
    /// is then left unchanged).
    pub fn update(&mut self, model: &M) -> Result<(), EmaMismatch> {
        let mut collect = Collect::default();
        model.visit(&mut collect);
        let ema = self.model.num_float_params();
        if collect.tensors.len() != ema {
            return Err(EmaMismatch {
                model: collect.tensors.len(),
                ema,
            });
        }
        let decay = self.next_decay();
        let mut blend = Blend {
            source: collect.tensors,
            decay: decay as f32,
        };
        self.model = self.model.clone().map(&mut blend);
        self.optimization_step += 1;
        Ok(())
    }
}

/// Float-parameter counting, so a structure mismatch is caught before blending.
trait NumFloatParams {
    fn num_float_params(&self) -> usize;
}

impl<M: Module> NumFloatParams for M {
    fn num_float_params(&self) -> usize {
        let mut collect = Count(0);
        self.visit(&mut collect);
        collect.0
    }
}

struct Count(usize);

impl ModuleVisitor for Count {
    fn visit_float<const D: usize>(&mut self, _param: &Param<Tensor<D>>) {
        self.0 += 1;
    }
}

/// The model's float parameters, detached and flattened, in visiting order.
#[derive(Default)]
struct Collect {
    tensors: VecDeque<Tensor<1>>,
}

impl ModuleVisitor for Collect {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let value = param.val().inner();
        let n = value.shape().num_elements();
        self.tensors.push_back(value.reshape([n]));
    }
}

/// Blends each EMA parameter with the next collected one (same visiting order).
struct Blend {
    source: VecDeque<Tensor<1>>,
    decay: f32,
}

impl ModuleMapper for Blend {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let Some(source) = self.source.pop_front() else {
            return param;
        };
        let decay = self.decay;
        param.map(|ema| {
            let source = source.reshape(ema.shape());
            ema.mul_scalar(decay).add(source.mul_scalar(1.0 - decay))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::nn::{Linear, LinearConfig};
    use burn::tensor::Device;

    #[test]
    fn decay_follows_the_formula_at_a_few_steps() {
        let c = EmaConfig::default();
        assert_eq!(c.decay(0), 0.0);
        assert_eq!(c.decay(1), 0.0);
        let f = |step: f64| 1.0 - (1.0 + step).powf(-0.75);
        for opt_step in [2u64, 10, 100, 1_000, 10_001] {
            let want = f((opt_step - 1) as f64);
            assert!((c.decay(opt_step) - want).abs() < 1e-15, "step {opt_step}");
        }
        // diffusion_policy's comment: ≈0.999 at 10K steps, clamped at 0.9999 far out.
        assert!((c.decay(10_001) - 0.999).abs() < 1e-4);
        assert_eq!(c.decay(100_000_000), 0.9999);
        let late = EmaConfig {
            update_after_step: 5,
            ..c
        };
        assert_eq!(late.decay(6), 0.0);
        assert!((late.decay(8) - f(2.0)).abs() < 1e-15);
    }

    fn weights(m: &Linear) -> Vec<f32> {
        m.weight.val().into_data().try_to_vec::<f32>().expect("f32")
    }

    #[test]
    fn update_blends_every_parameter() {
        let device = Device::flex();
        device.seed(3);
        let a = LinearConfig::new(3, 2).init(&device);
        let b = LinearConfig::new(3, 2).init(&device);
        let mut ema = Ema::new(&a, EmaConfig::default());
        // steps 0 and 1 have decay 0: the copy becomes the model.
        ema.update(&b).expect("same structure");
        assert_eq!(weights(&ema.model), weights(&b));
        ema.update(&a).expect("same structure");
        ema.update(&b).expect("same structure");
        let d = EmaConfig::default().decay(2) as f32;
        let want: Vec<f32> = weights(&a)
            .iter()
            .zip(weights(&b))
            .map(|(x, y)| d * x + (1.0 - d) * y)
            .collect();
        let got = weights(&ema.model);
        assert!(got.iter().zip(&want).all(|(g, w)| (g - w).abs() < 1e-6));
        assert_eq!(ema.optimization_step, 3);
        let other = LinearConfig::new(3, 2).with_bias(false).init(&device);
        let err = ema.update(&other).expect_err("bias missing");
        assert_eq!(err, EmaMismatch { model: 1, ema: 2 });
    }
}
