//! `cgp eval` and `cgp merge`: argument parsing, progress and printing around the
//! evaluation engine ([`crate::eval`]), and the rerun recording of its first episodes.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

use crate::eval::record::{EvalRecord, Shard, Summary};
use crate::eval::trace::EpisodeTrace;
use crate::eval::{self, CheckpointChoice, EvalConfig, Faults, Observer, Starts};
use crate::viz_eval::EvalRecorder;

/// Arguments of `cgp eval`.
#[derive(Debug, Clone, Args)]
pub struct EvalArgs {
    /// The run folder written by `cgp train`.
    #[arg(long)]
    pub run: PathBuf,
    /// Evaluate this checkpoint folder (default: the run's newest).
    #[arg(long, conflicts_with = "last")]
    pub checkpoint: Option<PathBuf>,
    /// Evaluate the run's last K checkpoints, `--episodes` each (the paper: 5 × 50).
    #[arg(long)]
    pub last: Option<usize>,
    /// The task (see `cgp tasks`); its robot and tactile sensing must be the run's.
    #[arg(long, value_parser = crate::choices::task())]
    pub task: String,
    /// Episodes per checkpoint.
    #[arg(long, default_value_t = 50)]
    pub episodes: usize,
    /// Roll out from the run's training demos instead of held-out seeds: episode i starts
    /// from the seed of the dataset's i-th training episode (validation episodes left out),
    /// the first N of them (default: all). Reported apart from held-out rates; never a
    /// measure of generalisation.
    #[arg(long, value_name = "N", num_args = 0..=1, default_missing_value = "all",
          conflicts_with = "episodes", value_parser = parse_demo_count)]
    pub from_demos: Option<DemoCount>,
    /// With --from-demos: roll each training start out K times, each with its own noise
    /// seed (draw 0 is the single rollout's), e.g. the memorisation rung: one demo, 10 draws.
    #[arg(long, value_name = "K", default_value_t = 1, requires = "from_demos",
          value_parser = clap::value_parser!(u64).range(1..))]
    pub noise_draws: u64,
    /// Executed targets per plan T_a, instead of the training profile's: replan after this
    /// many (diffusion_policy's `n_action_steps`; 1..=T − T_o + 1). Recorded in the
    /// protocol, and `cgp compare` marks a cell whose T_a is not the paper's 8.
    #[arg(long, value_name = "T_A")]
    pub action_steps: Option<usize>,
    /// Worker threads stepping the environments (default: the number of cores).
    #[arg(long)]
    pub workers: Option<usize>,
    /// Environments per worker.
    #[arg(long, default_value_t = 2)]
    pub envs_per_worker: usize,
    /// Threads that plan one batch of environments' replanning requests (default: the
    /// number of cores). The records are the same for every value.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Base seed; episode i runs from (seed, 2^63 + i), never a collection seed (default:
    /// the run's collection seed).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Run only this part: `i/n` runs the episodes whose index is i modulo n.
    #[arg(long)]
    pub shard: Option<String>,
    /// Output folder (default: RUN/eval/<task>-<checkpoints>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write a rerun recording of the first `--record` episodes here.
    #[arg(long)]
    pub rrd: Option<PathBuf>,
    /// Episodes in the recording (with --rrd; default 3).
    #[arg(long, requires = "rrd")]
    pub record: Option<usize>,
    /// Write the first K episodes as videos (agent view, wrist view, tactile panel; a green
    /// band under a success, a red one under a failure, the outcome written on it) to
    /// OUT/video/episode_N.gif (or .mp4).
    #[arg(long, value_name = "K")]
    pub video: Option<usize>,
    /// The videos' format.
    #[arg(long, value_enum, default_value = "gif", requires = "video")]
    pub video_format: VideoFormat,
    /// Continue an interrupted eval in --out (a missing or empty --out starts fresh).
    #[arg(long)]
    pub resume: bool,
    /// Policy device: flex (CPU), or cuda / wgpu in builds with those features.
    #[arg(long, default_value = "flex", value_parser = crate::choices::device())]
    pub device: String,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
    /// Test hook: force a divergence at JOB:STEP.
    #[arg(long, hide = true)]
    pub fault_diverge: Option<String>,
    /// Test hook: a NaN state in the observation at JOB:STEP.
    #[arg(long, hide = true)]
    pub fault_nan: Option<String>,
}

/// Arguments of `cgp merge`.
#[derive(Debug, Clone, Args)]
pub struct MergeArgs {
    /// The shard folders of one eval (`cgp eval --shard i/n --out DIR`), all n of them.
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// The merged eval folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

/// `--from-demos`'s value: a count, or every training episode (`None`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DemoCount(pub Option<usize>);

fn parse_demo_count(text: &str) -> Result<DemoCount, String> {
    if text == "all" {
        return Ok(DemoCount(None));
    }
    match text.parse::<usize>() {
        Ok(0) | Err(_) => Err(format!(
            "{text:?} is not a count of at least 1 (or \"all\")"
        )),
        Ok(n) => Ok(DemoCount(Some(n))),
    }
}

fn job_step(flag: &str, value: Option<&String>) -> anyhow::Result<Option<(u64, usize)>> {
    let Some(v) = value else { return Ok(None) };
    let (j, s) = v
        .split_once(':')
        .with_context(|| format!("{flag} {v:?}: expected JOB:STEP"))?;
    Ok(Some((
        j.parse()
            .with_context(|| format!("{flag} {v:?}: bad job"))?,
        s.parse()
            .with_context(|| format!("{flag} {v:?}: bad step"))?,
    )))
}

/// The file format of `--video`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum VideoFormat {
    /// Animated GIF (drops into a slide or a README).
    Gif,
    /// H.264 MP4 (small; for players, papers and LeRobot tools).
    Mp4,
}

impl VideoFormat {
    /// The file extension.
    #[must_use]
    pub const fn extension(self) -> &'static str {
        match self {
            Self::Gif => "gif",
            Self::Mp4 => "mp4",
        }
    }
}

struct Progress {
    bar: ProgressBar,
    successes: usize,
    seen: usize,
    recorder: Option<EvalRecorder>,
    /// The recording's episode count, when the traces are also for `--video`.
    rrd_episodes: usize,
    /// `(folder, K, format)` of `--video K`.
    video: Option<(PathBuf, usize, VideoFormat)>,
    quiet: bool,
}

impl Observer for Progress {
    fn started(&mut self, total: usize, done: usize) {
        self.bar.set_length(total as u64);
        self.bar.set_position(done as u64);
    }

    fn episode(&mut self, r: &EvalRecord) {
        self.seen += 1;
        self.successes += usize::from(r.success);
        self.bar.inc(1);
        self.bar.set_message(format!(
            "{} / {} succeeded this session",
            self.successes, self.seen
        ));
        if self.quiet {
            let how = r
                .failure
                .as_ref()
                .map_or_else(|| "success".to_owned(), |f| f.kind.clone());
            eprintln!(
                "cgp eval: episode {} ({}): {how}, {} steps",
                r.index, r.checkpoint, r.steps
            );
        }
    }

    fn trace(&mut self, trace: EpisodeTrace) -> anyhow::Result<()> {
        if let Some((dir, k, format)) = &self.video {
            if trace.index < *k as u64 {
                let path = dir.join(format!("episode_{}.{}", trace.index, format.extension()));
                crate::video::write_trace_video(&trace, &path)?;
            }
        }
        if let Some(r) = &mut self.recorder {
            if trace.index < self.rrd_episodes as u64 {
                r.log(&trace)?;
            }
        }
        Ok(())
    }
}

fn print_summary(s: &Summary, json: bool) -> anyhow::Result<()> {
    if json {
        println!("{}", serde_json::to_string_pretty(s)?);
        return Ok(());
    }
    let [lo, hi] = s.success.ci95;
    println!(
        "{} on {}: {} / {} succeeded = {:.1} % (95 % CI {:.1}–{:.1} %){}",
        crate::compare::row_key(s.eval.row_name(), s.eval.from_training_demos()),
        s.eval.task,
        s.success.successes,
        s.success.episodes,
        100.0 * s.success.rate,
        100.0 * lo,
        100.0 * hi,
        if s.complete { "" } else { ", incomplete" }
    );
    if s.per_checkpoint.len() > 1 {
        println!(
            "  mean over {} checkpoints: {:.1} %",
            s.per_checkpoint.len(),
            100.0 * s.mean_over_checkpoints
        );
        for c in &s.per_checkpoint {
            println!(
                "  {}: {} / {}",
                c.checkpoint, c.rate.successes, c.rate.episodes
            );
        }
    }
    for (kind, n) in &s.failures {
        println!("  failed ({kind}): {n}");
    }
    let g = &s.grounding;
    if let Some(m) = g.tactile_mae_n {
        println!("  predicted vs observed tactile: MAE {:.4} N", m.mean);
    }
    if let Some(m) = g.latent_mae {
        println!("  predicted vs observed Digit360 latent: MAE {:.4}", m.mean);
    }
    if let Some(m) = g.state_pos_err_m {
        println!(
            "  predicted vs observed end-effector: {:.2} mm",
            1e3 * m.mean
        );
    }
    println!(
        "  target-state gap: {:.2} mm in contact ({} steps), {:.2} mm free ({} steps)",
        1e3 * g.gap_pos_m.contact.mean,
        g.gap_pos_m.contact.n,
        1e3 * g.gap_pos_m.free.mean,
        g.gap_pos_m.free.n
    );
    Ok(())
}

/// Runs `cgp eval`.
///
/// # Errors
/// Bad arguments or a bad run, task or output folder, named; a failing episode set-up.
pub fn run(args: &EvalArgs) -> anyhow::Result<ExitCode> {
    let shard = args
        .shard
        .as_deref()
        .map(Shard::parse)
        .transpose()?
        .unwrap_or(Shard::ALL);
    let checkpoints = match (&args.checkpoint, args.last) {
        (Some(p), _) => CheckpointChoice::Path(p.clone()),
        (None, Some(k)) => CheckpointChoice::Last(k),
        (None, None) => CheckpointChoice::Latest,
    };
    let workers = args
        .workers
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, usize::from));
    let rrd_episodes = if args.rrd.is_some() {
        args.record.unwrap_or(3)
    } else {
        0
    };
    let record = rrd_episodes.max(args.video.unwrap_or(0));
    let config = EvalConfig {
        run_dir: args.run.clone(),
        checkpoints: checkpoints.clone(),
        task: args.task.clone(),
        episodes: args.episodes,
        starts: match args.from_demos {
            None => Starts::HeldOut,
            Some(DemoCount(count)) => Starts::TrainingDemos {
                count,
                noise_draws: usize::try_from(args.noise_draws)
                    .context("--noise-draws does not fit this machine's usize")?,
            },
        },
        seed: args.seed,
        shard,
        workers,
        envs_per_worker: args.envs_per_worker,
        policy_threads: crate::threads::resolve(args.threads)?,
        record,
        action_steps: args.action_steps,
        device: cgp_policy::backend::device_by_name(&args.device)?,
        faults: Faults {
            diverge: job_step("--fault-diverge", args.fault_diverge.as_ref())?,
            nan_observation: job_step("--fault-nan", args.fault_nan.as_ref())?,
        },
    };
    let prepared = eval::prepare(config)?;
    let out = args.out.clone().unwrap_or_else(|| {
        let which = match &checkpoints {
            CheckpointChoice::Latest => "latest".to_owned(),
            CheckpointChoice::Last(k) => format!("last{k}"),
            CheckpointChoice::Path(p) => p.file_name().map_or_else(
                || "checkpoint".to_owned(),
                |n| n.to_string_lossy().into_owned(),
            ),
        };
        let mut name = format!("{}-{which}", args.task);
        if shard.count > 1 {
            name.push_str(&format!("-shard{}of{}", shard.index, shard.count));
        }
        args.run.join("eval").join(name)
    });
    let recorder = match &args.rrd {
        Some(path) => {
            if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("creating {}", dir.display()))?;
            }
            Some(EvalRecorder::new(
                rerun::RecordingStreamBuilder::new("cgp_eval")
                    .save(path)
                    .with_context(|| format!("writing {}", path.display()))?,
            ))
        }
        None => None,
    };
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        let bar = ProgressBar::new(0);
        bar.set_style(
            ProgressStyle::with_template(
                "{prefix} [{bar:30}] {pos}/{len} episodes  {msg}  {elapsed_precise} ETA {eta_precise}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        bar.set_prefix(format!("{} {}", prepared.file().identity.method, args.task));
        bar
    };
    let mut progress = Progress {
        bar,
        successes: 0,
        seen: 0,
        recorder,
        rrd_episodes,
        video: args
            .video
            .map(|k| (out.join("video"), k, args.video_format)),
        quiet: args.quiet,
    };
    let finished = eval::run(&prepared, &out, args.resume, &mut progress)?;
    progress.bar.finish_and_clear();
    if let Some(r) = &progress.recorder {
        r.stream()
            .flush_blocking()
            .context("flushing the recording")?;
    }
    print_summary(&finished.summary, args.json)?;
    let t = &finished.throughput;
    if !args.json {
        println!(
            "{}: {} episodes in {:.1} s ({:.0} episodes/hour, {} workers x {} envs), inference {:.0} % of the wall time",
            out.display(),
            t.episodes,
            t.wall_secs,
            t.episodes_per_hour,
            t.workers,
            t.envs_per_worker,
            100.0 * t.inference_share
        );
        if let Some(path) = &args.rrd {
            println!(
                "recording: {} (pip install rerun-sdk==0.36.0 && rerun {})",
                path.display(),
                path.display()
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// Runs `cgp merge`.
///
/// # Errors
/// Folders of different evals, a missing or duplicated shard, or I/O, named.
pub fn merge(args: &MergeArgs) -> anyhow::Result<ExitCode> {
    if args.dirs.is_empty() {
        bail!("cgp merge: give the shard folders");
    }
    let summary = eval::merge(&args.dirs, &args.out)?;
    print_summary(&summary, args.json)?;
    if !args.json {
        println!(
            "merged {} shards into {}",
            args.dirs.len(),
            args.out.display()
        );
    }
    Ok(ExitCode::SUCCESS)
}
