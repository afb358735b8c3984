//! `cgp bench eval`: closed-loop evaluation throughput per trained run and worker count —
//! episodes per hour, and where the time goes (physics and controller, tactile
//! synthesis, rendering, inference, recording traces). Each measurement is a fresh eval
//! into a scratch folder; the figures come from its `timing.json`.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;
use serde::Serialize;

use crate::eval::record::Shard;
use crate::eval::{self, CheckpointChoice, EvalConfig, Faults, Observer, Throughput};

/// Arguments of `cgp bench eval`.
#[derive(Debug, Clone, Args)]
pub struct EvalBenchArgs {
    /// Trained run folders (one per method), comma-separated.
    #[arg(long, required = true, value_delimiter = ',')]
    pub runs: Vec<PathBuf>,
    /// The task.
    #[arg(long, value_parser = crate::choices::task())]
    pub task: String,
    /// Episodes per measurement.
    #[arg(long, default_value_t = 8)]
    pub episodes: usize,
    /// Worker counts to measure, comma-separated.
    #[arg(long, default_value = "1,2", value_delimiter = ',')]
    pub workers: Vec<usize>,
    /// Environments per worker.
    #[arg(long, default_value_t = 2)]
    pub envs_per_worker: usize,
    /// Also build the recording traces of every episode (what `--rrd` costs).
    #[arg(long)]
    pub trace: bool,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// One measurement.
#[derive(Debug, Clone, Serialize)]
struct EvalBench {
    run: String,
    method: String,
    workers: usize,
    throughput: Throughput,
}

struct Quiet;
impl Observer for Quiet {}

/// Runs the benchmark.
///
/// # Errors
/// A run or task that cannot be evaluated, named.
pub fn run(args: &EvalBenchArgs) -> anyhow::Result<ExitCode> {
    let scratch = std::env::temp_dir().join(format!("cgp-bench-eval-{}", std::process::id()));
    let mut rows = Vec::new();
    for run in &args.runs {
        for &workers in &args.workers {
            let config = EvalConfig {
                run_dir: run.clone(),
                starts: crate::eval::Starts::HeldOut,
                checkpoints: CheckpointChoice::Latest,
                task: args.task.clone(),
                episodes: args.episodes,
                seed: None,
                shard: Shard::ALL,
                workers,
                envs_per_worker: args.envs_per_worker,
                policy_threads: 1,
                record: if args.trace { args.episodes } else { 0 },
                action_steps: None,
                device: cgp_policy::backend::default_device(),
                faults: Faults::default(),
            };
            let prepared = eval::prepare(config)?;
            let out = scratch.join(format!("{}-w{workers}", rows.len()));
            let done = eval::run(&prepared, &out, false, &mut Quiet)
                .with_context(|| format!("evaluating {}", run.display()))?;
            rows.push(EvalBench {
                run: run.display().to_string(),
                method: prepared.file().identity.method.clone(),
                workers,
                throughput: done.throughput,
            });
        }
    }
    let _ = std::fs::remove_dir_all(&scratch);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "{:<7} {:>2} {:>9} {:>8} | per episode, s: {:>7} {:>7} {:>7} {:>9} {:>6} | inference share",
        "method", "W", "ep/hour", "steps/s", "physics", "render", "tactile", "inference", "trace"
    );
    for r in &rows {
        let t = &r.throughput;
        let per = |s: f64| s / t.episodes.max(1) as f64;
        println!(
            "{:<7} {:>2} {:>9.0} {:>8.1} |                 {:>7.3} {:>7.3} {:>7.3} {:>9.3} {:>6.3} | {:>5.1} %",
            r.method,
            r.workers,
            t.episodes_per_hour,
            t.policy_steps_per_sec,
            per(t.physics_secs),
            per(t.render_secs),
            per(t.tactile_secs),
            per(t.inference_secs),
            per(t.trace_secs),
            100.0 * t.inference_share
        );
    }
    println!(
        "({} episodes of {} per row, {} envs per worker; physics, render and tactile are summed over workers, inference runs on one thread)",
        args.episodes, args.task, args.envs_per_worker
    );
    Ok(ExitCode::SUCCESS)
}
