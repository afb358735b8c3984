//! `cgp train`: trains one method on a collected dataset, stage by stage, with progress
//! bars (loss, it/s, ETA), JSONL loss logs and keep-last-K atomic checkpoints in the run
//! folder; `--resume` continues bit-exactly from the newest checkpoint.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use cgp_policy::backend::device_by_name;
use cgp_policy::methods::Method;
use cgp_policy::profile::Profile;
use cgp_policy::train::{Event, TrainOptions, train};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

/// Arguments of `cgp train`.
#[derive(Debug, Clone, Args)]
pub struct TrainArgs {
    /// Method: cgp, dp-vt or dp-vm.
    #[arg(long, value_parser = crate::choices::method())]
    pub method: String,
    /// The dataset written by `cgp collect`.
    #[arg(long)]
    pub data: PathBuf,
    /// The run folder (config, loss logs, checkpoints).
    #[arg(long)]
    pub out: PathBuf,
    /// A built-in profile (`cpu`, `paper`) or a profile TOML file.
    #[arg(long, default_value = "cpu")]
    pub profile: String,
    /// Steps of the diffusion stage (default: the profile's `train.diffusion_steps`).
    #[arg(long)]
    pub steps: Option<u64>,
    /// Steps of CGP's VAE stage (default: the profile's `train.vae_steps`).
    #[arg(long)]
    pub vae_steps: Option<u64>,
    /// Steps of CGP's mapping stage (default: the profile's `train.mapping_steps`).
    #[arg(long)]
    pub mapping_steps: Option<u64>,
    /// Continue the run in `--out` from its newest checkpoint.
    #[arg(long)]
    pub resume: bool,
    /// Resume from this checkpoint of the run (a `checkpoints/step_N` folder) instead of
    /// the newest; newer checkpoints and the loss logs are first moved to
    /// `RUN/superseded/step_M/`.
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// Device: flex (CPU), or cuda / wgpu in builds with those features.
    #[arg(long, default_value = "flex", value_parser = crate::choices::device())]
    pub device: String,
    /// Threads that work a step's shards (the profile's `train.shards`); default: every
    /// core. The result is the same for any value; give two runs side by side fewer.
    #[arg(long)]
    pub threads: Option<usize>,
    /// No progress bars; print one line per stage and checkpoint.
    #[arg(long)]
    pub quiet: bool,
    /// Print the final summary as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// The profile with the command line's step overrides.
///
/// # Errors
/// The profile's error, naming the file and field.
pub fn profile_of(args: &TrainArgs) -> anyhow::Result<Profile> {
    let mut profile = Profile::by_name_or_path(&args.profile)?;
    let t = &mut profile.train;
    for (value, field) in [
        (args.steps, &mut t.diffusion_steps),
        (args.vae_steps, &mut t.vae_steps),
        (args.mapping_steps, &mut t.mapping_steps),
    ] {
        if let Some(v) = value {
            *field = v;
        }
    }
    if [t.diffusion_steps, t.vae_steps, t.mapping_steps].contains(&0) && args.method == "cgp" {
        anyhow::bail!("--steps, --vae-steps and --mapping-steps must be at least 1 for cgp");
    }
    if t.diffusion_steps == 0 {
        anyhow::bail!("--steps must be at least 1");
    }
    Ok(profile)
}

fn bar(quiet: bool) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template(
            "{prefix:>9} [{bar:30}] {pos}/{len}  loss {msg}  {per_sec}  {elapsed_precise} ETA {eta_precise}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    bar
}

/// Runs `cgp train`.
///
/// # Errors
/// Bad arguments, a missing dataset key, a mismatched checkpoint or a diverged loss, named.
pub fn run(args: &TrainArgs) -> anyhow::Result<ExitCode> {
    let method = Method::from_name(&args.method)?;
    let profile = profile_of(args)?;
    let device = device_by_name(&args.device)?;
    let options = TrainOptions {
        method,
        data: args.data.clone(),
        out: args.out.clone(),
        profile,
        resume: args.resume,
        checkpoint: args.checkpoint.clone(),
        device,
        threads: crate::threads::resolve(args.threads)?,
    };
    let bar = bar(args.quiet);
    let mut smoothed: Option<f64> = None;
    let quiet = args.quiet;
    let mut progress = |event: Event<'_>| match event {
        Event::Stage { name, done, total } => {
            bar.reset();
            bar.set_prefix(name.to_owned());
            bar.set_length(total);
            bar.set_position(done);
            smoothed = None;
            if quiet {
                eprintln!("cgp train: stage {name}: steps {done}..{total}");
            }
        }
        Event::Step { step, loss } => {
            let s = smoothed.map_or(loss, |s| 0.95 * s + 0.05 * loss);
            smoothed = Some(s);
            bar.set_position(step);
            bar.set_message(format!("{s:.5}"));
        }
        Event::Checkpoint { path } => {
            if quiet {
                eprintln!("cgp train: checkpoint {}", path.display());
            }
        }
        Event::Warning { message } => {
            bar.suspend(|| eprintln!("cgp train: warning: {message}"));
        }
    };
    let summary = train(&options, &mut progress)
        .with_context(|| format!("training {} on {}", method.name(), args.data.display()))?;
    bar.finish_and_clear();
    if args.json {
        let out = serde_json::json!({
            "method": method.name(),
            "run": summary.run_dir,
            "checkpoint": summary.checkpoint,
            "stages": summary.stages,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(ExitCode::SUCCESS);
    }
    for s in &summary.stages {
        let val = s
            .val_loss
            .map_or_else(String::new, |v| format!(", validation loss {v:.5}"));
        println!(
            "{:>9}: {} steps, loss {:.5} -> {:.5} ({:.1}x){val}, {:.0} s",
            s.name,
            s.steps,
            s.first_loss,
            s.last_loss,
            s.first_loss / s.last_loss.max(f64::MIN_POSITIVE),
            s.secs
        );
    }
    println!("checkpoint: {}", summary.checkpoint.display());
    Ok(ExitCode::SUCCESS)
}
