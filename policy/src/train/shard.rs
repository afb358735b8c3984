//! The data-parallel training step: a batch cut into a fixed number of shards, each
//! shard's loss and gradients on its own replica of the model, on up to `threads`
//! threads, summed in shard order.
//!
//! With `B` rows cut into shards `k = 0‥K−1` of `n_k` rows, the step's loss is the batch
//! mean
//!
//! ```text
//! L = Σ_k (n_k / B) · L_k,      ∇L = Σ_k ∇[(n_k / B) · L_k],
//! ```
//!
//! where `L_k` is the mean loss over shard `k`. Every layer here is per-row (GroupNorm,
//! no BatchNorm), so this is the full batch's loss and gradient up to float rounding.
//!
//! # Determinism
//! The split ([`Batch::split`]) and the random draws of a shard ([`Draw`]) depend on the
//! step and the shard index only, each shard is computed on one thread, and the shard
//! gradients are added in shard order on the calling thread. The result is therefore
//! bit-identical for every thread count; only `K` (the profile's `train.shards`) changes
//! the rounding. Each replica is a [`Module::fork`] of the model, so it has its own
//! autodiff graph and the shards' backward passes do not share a lock.

use burn::module::Module;
use burn::optim::{GradientsAccumulator, GradientsParams};
use burn::tensor::{Device, Tensor};

use super::loader::Batch;
use super::stage::{LossFn, TrainError};
use crate::parallel::map_indexed;
use crate::rng::{SplitMix64, derive_seed};

/// Which random draws a loss makes: the run's global step and the shard of its batch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Draw {
    /// The run's global step.
    pub step: u64,
    /// The shard of the step's batch (0-based).
    pub shard: usize,
}

impl Draw {
    /// The generator of random stream `stream` (a run seed xor a stream id) for this step
    /// and shard.
    #[must_use]
    pub fn rng(&self, stream: u64) -> SplitMix64 {
        SplitMix64::new(derive_seed(
            derive_seed(stream, self.step),
            self.shard as u64,
        ))
    }
}

/// The loss of a step and its gradients, summed over the shards.
pub struct StepGrads {
    /// The batch-mean loss `L` (non-finite if any shard's was; then `grads` is empty).
    pub loss: f64,
    /// `∇L` per parameter.
    pub grads: GradientsParams,
}

/// A scalar loss as `f64`.
///
/// # Errors
/// [`TrainError::Model`] when the loss is not a one-element float tensor.
pub(crate) fn scalar(loss: &Tensor<1>, stage: &'static str) -> Result<f64, TrainError> {
    loss.clone()
        .into_data()
        .convert::<f32>()
        .try_to_vec::<f32>()
        .ok()
        .and_then(|v| v.first().copied())
        .map(f64::from)
        .ok_or(TrainError::Model {
            stage,
            reason: "the loss is not a scalar".into(),
        })
}

/// The settings of a data-parallel step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sharding {
    /// Shards per batch (the profile's `train.shards`; part of the recipe).
    pub shards: usize,
    /// Threads that work the shards (a machine setting: any value gives the same result).
    pub threads: usize,
}

/// One shard's weighted loss value and gradients; `weight` n_k / B is `None` for a
/// single shard (the whole batch, whose loss stays as it is, without a ×1 node).
fn one_shard<M: Module>(
    replica: &M,
    part: &Batch,
    draw: Draw,
    weight: Option<f64>,
    loss_fn: &LossFn<'_, M>,
    stage: &'static str,
) -> Result<(f64, Option<GradientsParams>), TrainError> {
    let loss = loss_fn(replica, part, draw)?;
    let value = scalar(&loss, stage)?;
    if !value.is_finite() {
        return Ok((value, None));
    }
    let (value, loss) = match weight {
        Some(w) => (w * value, loss.mul_scalar(w)),
        None => (value, loss),
    };
    let grads = GradientsParams::from_grads(loss.backward(), replica);
    Ok((value, Some(grads)))
}

/// The loss and gradients of `batch` at `step`, data-parallel as the module doc says.
///
/// # Errors
/// The first shard's [`TrainError`] in shard order.
pub fn step_grads<M: Module + Send>(
    model: &M,
    batch: &Batch,
    step: u64,
    sharding: Sharding,
    device: &Device,
    loss_fn: &LossFn<'_, M>,
    stage: &'static str,
) -> Result<StepGrads, TrainError> {
    let parts = batch.split(sharding.shards);
    let rows = batch.len().max(1) as f64;
    // One shard uses the model itself; several each get a replica with its own graph.
    let replicas: Vec<M> = if parts.len() == 1 {
        vec![model.clone()]
    } else {
        parts.iter().map(|_| model.clone().fork(device)).collect()
    };
    let results = map_indexed(replicas, sharding.threads, |k, replica| {
        let weight = (parts.len() > 1).then(|| parts[k].len() as f64 / rows);
        one_shard(
            &replica,
            &parts[k],
            Draw { step, shard: k },
            weight,
            loss_fn,
            stage,
        )
    })
    .map_err(|e| TrainError::Model {
        stage,
        reason: e.to_string(),
    })?;
    let mut loss = 0.0;
    let mut shard_grads = Vec::with_capacity(results.len());
    for r in results {
        let (value, grads) = r?;
        loss += value;
        shard_grads.push(grads);
    }
    if shard_grads.len() == 1 {
        return Ok(StepGrads {
            loss,
            grads: shard_grads.pop().flatten().unwrap_or_default(),
        });
    }
    let mut sum = GradientsAccumulator::<M>::new();
    for grads in shard_grads {
        match grads {
            Some(g) => sum.accumulate(model, g),
            // `loss` holds the shard's non-finite value; the caller stops the run.
            None => {
                return Ok(StepGrads {
                    loss,
                    grads: GradientsParams::new(),
                });
            }
        }
    }
    Ok(StepGrads {
        loss,
        grads: sum.grads(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::train::{BatchArray, Column};
    use burn::nn::{Linear, LinearConfig};
    use std::collections::BTreeMap;

    fn batch(rows: usize) -> Batch {
        let mut rng = SplitMix64::new(9);
        let mut arrays = BTreeMap::new();
        for (key, width) in [("x", 4), ("y", 2)] {
            let data = (0..rows * width)
                .map(|_| rng.next_f64() as f32 - 0.5)
                .collect();
            arrays.insert(
                key.to_owned(),
                BatchArray {
                    shape: vec![rows, 1, width],
                    data: Column::F32(data),
                },
            );
        }
        Batch {
            windows: (0..rows).collect(),
            arrays,
        }
    }

    /// `mean((W x + b + σ ε − y)²)` with ε from the shard's draws.
    fn loss(
        sigma: f64,
        poison_shard: Option<usize>,
    ) -> impl Fn(&Linear, &Batch, Draw) -> Result<Tensor<1>, TrainError> + Sync {
        move |m: &Linear, b: &Batch, draw: Draw| {
            let device = m.weight.device();
            let x: Tensor<3> = b.get("x")?.to_tensor(&device)?;
            let y: Tensor<3> = b.get("y")?.to_tensor(&device)?;
            let rows = b.len();
            let eps = draw.rng(5).normal_tensor([rows, 2], &device);
            let pred = m.forward(x.reshape([rows, 4])) + eps.mul_scalar(sigma);
            let l = (pred - y.reshape([rows, 2])).powf_scalar(2.0).mean();
            Ok(if poison_shard == Some(draw.shard) {
                l.div_scalar(0.0)
            } else {
                l
            })
        }
    }

    fn run(model: &Linear, shards: usize, threads: usize, sigma: f64) -> (f64, Vec<f32>, Vec<f32>) {
        let device = model.weight.device();
        let f = loss(sigma, None);
        let step = step_grads(
            model,
            &batch(10),
            7,
            Sharding { shards, threads },
            &device,
            &f,
            "test",
        )
        .expect("step");
        let w: Tensor<2> = step.grads.get(model.weight.id).expect("weight grad");
        let b: Tensor<1> = step
            .grads
            .get(model.bias.as_ref().expect("bias").id)
            .expect("bias grad");
        (
            step.loss,
            w.into_data().try_to_vec().expect("f32"),
            b.into_data().try_to_vec().expect("f32"),
        )
    }

    fn model() -> Linear {
        let device = crate::backend::default_device().autodiff();
        device.seed(1);
        LinearConfig::new(4, 2).init(&device)
    }

    #[test]
    fn a_step_is_bit_identical_for_every_thread_count() {
        let m = model();
        let one = run(&m, 3, 1, 0.3);
        for threads in [2, 3, 8] {
            let many = run(&m, 3, threads, 0.3);
            assert_eq!(one.0.to_bits(), many.0.to_bits(), "{threads} threads: loss");
            assert_eq!(one.1, many.1, "{threads} threads: weight gradient");
            assert_eq!(one.2, many.2, "{threads} threads: bias gradient");
        }
    }

    #[test]
    fn shards_give_the_full_batch_loss_and_gradient() {
        // Without noise, any split is the same mean up to rounding, uneven shards included
        // (10 rows in 4 shards: 3, 3, 2, 2).
        let m = model();
        let whole = run(&m, 1, 1, 0.0);
        for shards in [2, 4, 10] {
            let split = run(&m, shards, 2, 0.0);
            assert!(
                (whole.0 - split.0).abs() <= 1e-6 * whole.0.abs(),
                "{shards}: loss"
            );
            for (a, b) in whole
                .1
                .iter()
                .chain(&whole.2)
                .zip(split.1.iter().chain(&split.2))
            {
                assert!(
                    (a - b).abs() <= 1e-5 * (1.0 + a.abs()),
                    "{shards}: {a} vs {b}"
                );
            }
        }
        // The shards draw different noise, so a noisy loss does change with the split.
        assert_ne!(
            run(&m, 1, 1, 0.3).0.to_bits(),
            run(&m, 2, 1, 0.3).0.to_bits()
        );
    }

    #[test]
    fn a_non_finite_shard_makes_the_step_non_finite_without_gradients() {
        let m = model();
        let device = m.weight.device();
        for shards in [1, 3] {
            let f = loss(0.0, Some(shards - 1));
            let step = step_grads(
                &m,
                &batch(10),
                0,
                Sharding { shards, threads: 2 },
                &device,
                &f,
                "test",
            )
            .expect("step");
            assert!(!step.loss.is_finite(), "{shards} shards: {}", step.loss);
            assert!(step.grads.is_empty(), "{shards} shards");
        }
    }

    #[test]
    fn the_split_is_contiguous_balanced_and_never_empty() {
        let b = batch(10);
        let parts = b.split(4);
        let sizes: Vec<usize> = parts.iter().map(Batch::len).collect();
        assert_eq!(sizes, [3, 3, 2, 2]);
        let joined: Vec<f32> = parts
            .iter()
            .flat_map(|p| match &p.get("x").expect("x").data {
                Column::F32(v) => v.clone(),
                Column::U8(_) => unreachable!("float"),
            })
            .collect();
        assert_eq!(Column::F32(joined), b.get("x").expect("x").data);
        assert_eq!(parts[2].windows, [6, 7]);
        assert_eq!(parts[2].get("y").expect("y").shape, [2, 1, 2]);
        assert_eq!(batch(3).split(5).len(), 3);
        assert_eq!(b.split(0).len(), 1);
    }
}
