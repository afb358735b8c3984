//! `cgp collect`: scripted-demonstrator collection into a Zarr dataset, in parallel.
//!
//! **Determinism.** Attempt `i` runs from `episode_seed(seed, i)` on whichever worker
//! takes it, and attempts are committed strictly in attempt order: the dataset holds the
//! first N successful attempts, so it is byte-for-byte the same for any `--workers`.
//! Each worker owns its own simulation and renderer (offscreen GL contexts are
//! per-thread); the threads are [`crate::pool`]'s.
//!
//! **Resume.** Episodes are appended atomically (see cgp-data). `--resume` reopens the
//! dataset, checks it was collected with the same task, seed and camera size, and
//! continues after the last committed attempt.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, bail};
use cgp_env::observation::CameraConfig;
use cgp_tasks::rollout::rollout_demo_with_tail;
use cgp_tasks::{EpisodeRecord, TaskEnv, TaskEnvOptions, episode_seed, task_spec};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

use crate::dataset_io::{self, CollectMeta, CollectReport};
use crate::pool::{self, Flow};

/// Arguments of `cgp collect`.
#[derive(Debug, Clone, Args)]
pub struct CollectArgs {
    /// The task (see `cgp tasks`).
    #[arg(long, value_parser = crate::choices::task())]
    pub task: String,
    /// Successful demos to collect (default: the paper's count for the task).
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Output dataset folder (Zarr v3); refused if it exists, unless --resume.
    #[arg(long)]
    pub out: PathBuf,
    /// Worker threads (default: the number of cores).
    #[arg(long)]
    pub workers: Option<usize>,
    /// Base seed; attempt i runs from (seed, i).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Continue an interrupted collection in --out.
    #[arg(long)]
    pub resume: bool,
    /// Give up after this many attempts (default: 5 × episodes + 10).
    #[arg(long)]
    pub max_attempts: Option<u64>,
    /// After each demo's success, record this many more seconds of the demonstrator
    /// (backing off, holding still), rounded to policy steps: a policy then sees what to do
    /// once the task is done. 0 (the default) stops at the success step, as before.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub tail_secs: f64,
    /// Camera image height, px.
    #[arg(long, default_value_t = CameraConfig::default().height)]
    pub camera_height: usize,
    /// Camera image width, px.
    #[arg(long, default_value_t = CameraConfig::default().width)]
    pub camera_width: usize,
    /// No progress bar (one line per committed episode instead).
    #[arg(long)]
    pub quiet: bool,
    /// Print the final summary as one JSON object on stdout (progress lines go to stderr).
    #[arg(long)]
    pub json: bool,
}

/// The result of one attempt, sent from a worker.
type AttemptResult = anyhow::Result<EpisodeRecord>;

/// Runs the collection.
///
/// # Errors
/// Bad arguments, an unknown task, an existing/unwritable output, a dataset from another
/// collection on `--resume`, or a failing simulation set-up.
pub fn run(args: &CollectArgs) -> anyhow::Result<ExitCode> {
    let spec = task_spec(&args.task)?;
    let episodes = args.episodes.unwrap_or(spec.demo_episodes);
    if episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    let workers = args
        .workers
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, usize::from));
    if workers == 0 {
        bail!("--workers must be at least 1");
    }
    let max_attempts = args.max_attempts.unwrap_or(5 * episodes as u64 + 10);
    let camera = CameraConfig {
        height: args.camera_height,
        width: args.camera_width,
    };
    // Fail fast on a bad task/camera set-up, before touching the output path.
    let probe = TaskEnv::new(
        spec.name,
        &TaskEnvOptions {
            camera: Some(camera),
            control: None,
        },
    )?;
    if !(args.tail_secs.is_finite() && (0.0..=60.0).contains(&args.tail_secs)) {
        bail!("--tail-secs {}: must be between 0 and 60 s", args.tail_secs);
    }
    let policy_hz = probe.env().controller().config().policy_hz;
    let meta = CollectMeta::new(&probe, args.seed, camera)
        .with_tail((args.tail_secs * policy_hz).round() as usize);
    drop(probe);
    let mut sink = if args.resume {
        dataset_io::Sink::resume(&args.out, &meta)?
    } else {
        dataset_io::Sink::create(&args.out, &meta)?
    };
    let start_attempt = sink.next_attempt();
    if sink.num_episodes() >= episodes {
        // a run killed after its last demo's commit but before its report
        if !sink.report_is_current() {
            let report = sink.committed_report();
            sink.finish(&report)?;
        }
        println!(
            "{}: already holds {} episodes (asked for {episodes}); nothing to do",
            args.out.display(),
            sink.num_episodes()
        );
        return Ok(ExitCode::SUCCESS);
    }
    let bar = progress_bar(args, episodes, sink.num_episodes());
    let started = Instant::now();
    let report = drive(
        args,
        &meta,
        &mut sink,
        episodes,
        workers,
        start_attempt,
        max_attempts,
        &bar,
    )?;
    bar.finish_and_clear();
    sink.finish(&report)?;
    let secs = started.elapsed().as_secs_f64();
    let contact = crate::contact_stats::contact_stats(
        &cgp_data::Dataset::open(&args.out)
            .with_context(|| format!("reopening {}", args.out.display()))?,
    )?;
    if args.json {
        let summary = serde_json::json!({
            "out": args.out,
            "task": spec.name,
            "episodes": sink.num_episodes(),
            "wanted": episodes,
            "attempts": report.attempts,
            "successes": report.successes,
            "success_rate": report.success_rate(),
            "failure_kinds": report.failure_kinds,
            "workers": workers,
            "seed": args.seed,
            "secs": secs,
            "contact": contact,
        });
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print_summary(args, &sink, spec.name, &report, secs, workers);
        if let Some(c) = &contact {
            println!("  contact: {}", c.line());
        }
    }
    if sink.num_episodes() < episodes {
        bail!(
            "stopped after {max_attempts} attempts with {} of {episodes} demos; raise --max-attempts",
            sink.num_episodes()
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn print_summary(
    args: &CollectArgs,
    sink: &dataset_io::Sink,
    task: &str,
    report: &CollectReport,
    secs: f64,
    workers: usize,
) {
    println!(
        "{}: {} successful demos of {} ({} attempts, demonstrator success rate {:.1} %) in {:.1} s with {workers} workers",
        args.out.display(),
        sink.num_episodes(),
        task,
        report.attempts,
        100.0 * report.success_rate(),
        secs
    );
    for (kind, count) in &report.failure_kinds {
        println!("  failed attempts ({kind}): {count}");
    }
}

fn progress_bar(args: &CollectArgs, episodes: usize, done: usize) -> ProgressBar {
    if args.quiet {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(episodes as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{prefix} [{bar:30}] {pos}/{len} demos  {msg}  {elapsed_precise} ETA {eta_precise}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    bar.set_prefix(args.task.clone());
    bar.set_position(done as u64);
    bar
}

#[allow(clippy::too_many_arguments)]
fn drive(
    args: &CollectArgs,
    meta: &CollectMeta,
    sink: &mut dataset_io::Sink,
    episodes: usize,
    workers: usize,
    start_attempt: u64,
    max_attempts: u64,
    bar: &ProgressBar,
) -> anyhow::Result<CollectReport> {
    let mut report = sink.committed_report();
    pool::run::<anyhow::Result<EpisodeRecord>, ()>(
        workers,
        (start_attempt..max_attempts).collect(),
        |link| worker(args, meta, link),
        |_| Ok(()),
        |attempt, result| {
            let record = result.with_context(|| format!("attempt {attempt}"))?;
            commit(sink, &mut report, attempt, record, bar, args.quiet)?;
            Ok(if sink.num_episodes() >= episodes {
                Flow::Stop
            } else {
                Flow::Continue
            })
        },
    )?;
    Ok(report)
}

fn commit(
    sink: &mut dataset_io::Sink,
    report: &mut CollectReport,
    attempt: u64,
    record: EpisodeRecord,
    bar: &ProgressBar,
    quiet: bool,
) -> anyhow::Result<()> {
    report.attempts = attempt + 1;
    if record.outcome.success {
        sink.append(attempt, &record)?;
        report.successes += 1;
        // the running report, so a resumed collection continues its counts
        sink.finish(report)?;
        if quiet {
            // stderr, so that `--json` leaves stdout to its summary
            eprintln!(
                "demo {} from attempt {attempt} ({} steps)",
                sink.num_episodes() - 1,
                record.steps
            );
        }
    } else if let Some(f) = &record.outcome.failure {
        *report.failure_kinds.entry(f.kind.to_owned()).or_default() += 1;
    }
    bar.set_position(sink.num_episodes() as u64);
    bar.set_message(format!(
        "{} attempts, success {:.0} %",
        report.attempts,
        100.0 * report.success_rate()
    ));
    Ok(())
}

fn worker(args: &CollectArgs, meta: &CollectMeta, link: &pool::Link<'_, AttemptResult, ()>) {
    let options = TaskEnvOptions {
        camera: Some(meta.camera),
        control: None,
    };
    let mut env = match TaskEnv::new(&args.task, &options) {
        Ok(env) => env,
        Err(e) => {
            if let Some(job) = link.next_job() {
                link.done(job, Err(e.into()));
            }
            return;
        }
    };
    while let Some(job) = link.next_job() {
        let seed = episode_seed(args.seed, job.index);
        let result = rollout_demo_with_tail(&mut env, seed, true, meta.demo_tail_steps)
            .map_err(anyhow::Error::from);
        if !link.done(job, result) {
            return;
        }
    }
}
