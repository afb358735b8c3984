//! The inference-time figure of a comparison (the paper's Fig. 8), measured on this
//! machine: for each eval, its last evaluated checkpoint is loaded from the run folder the
//! eval names and one replanning is timed on synthetic observations of the run's shapes
//! (`cgp bench policy`'s), split into observation encoding, the DDIM loop, and CGP's
//! decoding and mapping; at batch 1 and at each `batches` size (one true batch; the
//! figure's per-row time divides by B). The median of `repeats` timed calls after one
//! warm-up. Wall-clock, so not part of what reproduces from a seed.

use std::path::{Path, PathBuf};

use anyhow::Context;
use burn::tensor::Device;
use cgp_policy::methods::Method;
use cgp_policy::trained::{TrainedPolicy, read_run_config};
use serde::{Deserialize, Serialize};

use crate::bench_policy::{plan_timing_ms, raw_obs};
use crate::eval::record::{SUMMARY_JSON, Summary, read_json};

/// One batch size's timing, ms (medians).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BatchTiming {
    /// Windows in the batch.
    pub batch: usize,
    /// Observation encoding.
    pub encode_ms: f64,
    /// The DDIM loop.
    pub denoise_ms: f64,
    /// Decoding and the contact-consistency mapping (0 for the baselines).
    pub mapping_ms: f64,
    /// End to end.
    pub total_ms: f64,
}

/// One eval's policy, timed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InferenceRow {
    /// The task.
    pub task: String,
    /// The method.
    pub method: String,
    /// The training profile.
    pub profile: String,
    /// The checkpoint timed.
    pub checkpoint: String,
    /// Where it was timed.
    pub machine: String,
    /// Threads the policy used.
    pub threads: usize,
    /// Per batch size.
    pub batches: Vec<BatchTiming>,
}

/// What to time.
#[derive(Debug, Clone)]
pub struct InferenceConfig {
    /// Batch sizes besides 1.
    pub batches: Vec<usize>,
    /// Timed calls per batch size.
    pub repeats: usize,
    /// The policy device.
    pub device: Device,
    /// Threads of the policy.
    pub threads: usize,
}

/// The checkpoint folder of an eval's last checkpoint, and the eval's summary.
fn last_checkpoint(eval_dir: &Path) -> anyhow::Result<(Summary, PathBuf, PathBuf)> {
    let summary: Summary = read_json(&eval_dir.join(SUMMARY_JSON))?;
    let run = PathBuf::from(&summary.eval.run);
    let name = summary
        .eval
        .checkpoints
        .last()
        .with_context(|| format!("{}: the eval names no checkpoint", eval_dir.display()))?
        .name
        .clone();
    let dir = run.join("checkpoints").join(&name);
    if !dir.is_dir() {
        anyhow::bail!(
            "{}: its checkpoint {} is gone, so its inference time cannot be measured \
             (pass --inference-repeats 0 to compare without it)",
            eval_dir.display(),
            dir.display()
        );
    }
    Ok((summary, run, dir))
}

/// Times each eval's policy.
///
/// # Errors
/// An eval whose run or checkpoint is gone or does not load, or a plan that fails.
pub fn measure(evals: &[PathBuf], config: &InferenceConfig) -> anyhow::Result<Vec<InferenceRow>> {
    let device_name = crate::provenance::device_label(&config.device);
    let machine = crate::provenance::machine(&device_name);
    let mut rows = Vec::new();
    for eval_dir in evals {
        let (summary, run_dir, ckpt) = last_checkpoint(eval_dir)?;
        let id = &summary.eval;
        if id.from_training_demos() {
            continue; // the same policy as its held-out eval's: timed once
        }
        let method = Method::from_name(&id.method)?;
        let mut policy = TrainedPolicy::load_checkpoint(
            &run_dir,
            &ckpt,
            Some((method, &id.profile)),
            &config.device,
        )
        .with_context(|| format!("loading {} for its inference time", ckpt.display()))?;
        policy.set_threads(config.threads);
        let run = read_run_config(&run_dir)?;
        let frames = run.profile.horizon.n_obs_steps;
        let mut sizes = vec![1];
        sizes.extend(config.batches.iter().copied().filter(|&b| b > 1));
        sizes.dedup();
        let mut batches = Vec::new();
        for (i, &batch) in sizes.iter().enumerate() {
            let raw = raw_obs(&run.data, batch, frames, 1 + i as u64);
            let [encode_ms, denoise_ms, mapping_ms, total_ms] =
                plan_timing_ms(&policy, &raw, config.repeats)?;
            batches.push(BatchTiming {
                batch,
                encode_ms,
                denoise_ms,
                mapping_ms,
                total_ms,
            });
        }
        rows.push(InferenceRow {
            task: id.task.clone(),
            method: id.method.clone(),
            profile: id.profile.clone(),
            checkpoint: ckpt
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
            machine: machine.clone(),
            threads: config.threads,
            batches,
        });
    }
    Ok(rows)
}
