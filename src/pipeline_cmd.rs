//! `cgp pipeline`: collect → train the three methods → evaluate → record → compare, as one
//! resumable run ([`crate::pipeline`] has the plan and the folder layout). Each stage is
//! the subcommand itself, run in this process with its own `--resume`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, bail};
use cgp_policy::methods::METHODS;
use cgp_policy::profile::Profile;
use clap::Args;

use crate::collect::CollectArgs;
use crate::compare_cmd::CompareArgs;
use crate::eval::record::{read_json, write_json_atomic};
use crate::eval_cmd::{EvalArgs, VideoFormat};
use crate::pipeline::{PipelineSpec, layout, preset};
use crate::train_cmd::TrainArgs;

/// Arguments of `cgp pipeline`.
#[derive(Debug, Clone, Args)]
pub struct PipelineArgs {
    /// The task (see `cgp tasks`).
    #[arg(long, value_parser = crate::choices::task())]
    pub task: String,
    /// quick (a smoke run of minutes), cpu (the cpu recipe and the paper's protocol) or
    /// paper (the paper's sizes, for a GPU).
    #[arg(long, default_value = "quick", value_parser = ["quick", "cpu", "paper"])]
    pub preset: String,
    /// The pipeline folder (default: out/pipeline-<task>-<preset>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Continue the pipeline in --out where it stopped (a missing --out starts fresh).
    #[arg(long)]
    pub resume: bool,
    /// Training profile instead of the preset's (built-in name or TOML file).
    #[arg(long)]
    pub profile: Option<String>,
    /// Demos to collect instead of the preset's.
    #[arg(long)]
    pub demos: Option<usize>,
    /// Rollouts per checkpoint instead of the preset's.
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Checkpoints evaluated per run (the last K) instead of the preset's.
    #[arg(long)]
    pub last: Option<usize>,
    /// Methods, comma-separated (default: all three).
    #[arg(long, value_delimiter = ',', value_parser = crate::choices::method())]
    pub methods: Vec<String>,
    /// Rollouts in the rerun recording instead of the preset's (0: none).
    #[arg(long)]
    pub record: Option<usize>,
    /// Timed replannings per policy for the inference figure instead of the preset's.
    #[arg(long)]
    pub inference_repeats: Option<usize>,
    /// Base seed of the collection and the evaluation.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Threads of training and inference, and eval workers (default: every core).
    #[arg(long)]
    pub threads: Option<usize>,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
}

/// The spec of these arguments.
///
/// # Errors
/// An unknown preset, task or profile, or a zero count, named.
pub fn spec_of(args: &PipelineArgs) -> anyhow::Result<PipelineSpec> {
    let p = preset(&args.preset)?;
    let task = cgp_tasks::task_spec(&args.task)?;
    let profile_name = args.profile.clone().unwrap_or_else(|| p.profile.to_owned());
    let profile = Profile::by_name_or_path(&profile_name)?;
    let methods = if args.methods.is_empty() {
        METHODS.iter().map(|m| m.name().to_owned()).collect()
    } else {
        // table order, each once
        METHODS
            .iter()
            .map(|m| m.name().to_owned())
            .filter(|m| args.methods.contains(m))
            .collect()
    };
    let spec = PipelineSpec {
        task: task.name.to_owned(),
        preset: p.name.to_owned(),
        profile: profile_name,
        demos: args.demos.or(p.demos).unwrap_or(task.demo_episodes),
        seed: args.seed,
        camera: profile.vision.image_size,
        methods,
        last: args.last.unwrap_or(p.last),
        episodes: args.episodes.unwrap_or(p.episodes),
        record: args.record.unwrap_or(p.record),
        inference_repeats: args.inference_repeats.unwrap_or(p.inference_repeats),
    };
    for (value, flag) in [
        (spec.demos, "--demos"),
        (spec.episodes, "--episodes"),
        (spec.last, "--last"),
    ] {
        if value == 0 {
            bail!("{flag} 0: must be at least 1");
        }
    }
    if spec.last > profile.train.checkpoint_keep {
        bail!(
            "--last {}: the profile {} keeps only its last {} checkpoints (train.checkpoint_keep)",
            spec.last,
            spec.profile,
            profile.train.checkpoint_keep
        );
    }
    Ok(spec)
}

/// Writes the spec to a fresh folder, or checks it against a resumed one's.
fn open(out: &Path, spec: &PipelineSpec, resume: bool) -> anyhow::Result<()> {
    let path = out.join(layout::SPEC_JSON);
    if path.exists() {
        if !resume {
            bail!(
                "--out {} already holds a pipeline; pass --resume to continue it, or choose another --out",
                out.display()
            );
        }
        let found: PipelineSpec = read_json(&path)?;
        return crate::eval::ensure_same(&found, spec, || {
            format!("--resume: {} holds another pipeline", out.display())
        });
    }
    if out.exists() && std::fs::read_dir(out)?.next().is_some() {
        bail!(
            "--out {} is not empty and holds no pipeline; choose another --out",
            out.display()
        );
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    write_json_atomic(&path, spec)
}

fn arg(p: &Path) -> String {
    p.display().to_string()
}

/// Runs one stage; a non-success exit stops the pipeline.
fn stage(
    n: usize,
    total: usize,
    what: &str,
    run: impl FnOnce() -> anyhow::Result<ExitCode>,
) -> anyhow::Result<()> {
    println!("\n== cgp pipeline [{n}/{total}] {what}");
    let code = run().with_context(|| format!("pipeline stage {what}"))?;
    if code != ExitCode::SUCCESS {
        bail!("pipeline stage {what} did not succeed; fix the cause and rerun with --resume");
    }
    Ok(())
}

/// Runs `cgp pipeline`.
///
/// # Errors
/// Bad arguments, another pipeline in --out, or the first failing stage, named.
pub fn run(args: &PipelineArgs) -> anyhow::Result<ExitCode> {
    let spec = spec_of(args)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("out/pipeline-{}-{}", spec.task, spec.preset)));
    open(&out, &spec, args.resume)?;
    let p = preset(&spec.preset)?;
    println!(
        "cgp pipeline: {} on {} into {}: {}",
        spec.preset,
        spec.task,
        out.display(),
        p.says
    );
    let data = out.join(layout::DATA);
    let runs = out.join(layout::RUNS);
    let evals = out.join(layout::EVALS);
    let total = 2 + 2 * spec.methods.len() + usize::from(spec.record > 0);
    let mut n = 1;
    stage(n, total, &format!("collect {} demos", spec.demos), || {
        crate::collect::run(&CollectArgs {
            task: spec.task.clone(),
            episodes: Some(spec.demos),
            out: data.clone(),
            workers: args.threads,
            seed: spec.seed,
            resume: true,
            max_attempts: None,
            tail_secs: 0.0,
            camera_height: spec.camera[0],
            camera_width: spec.camera[1],
            quiet: args.quiet,
            json: false,
        })
    })?;
    for m in &spec.methods {
        n += 1;
        stage(
            n,
            total,
            &format!("train {m} ({} profile)", spec.profile),
            || {
                crate::train_cmd::run(&TrainArgs {
                    method: m.clone(),
                    data: data.clone(),
                    out: runs.join(m),
                    profile: spec.profile.clone(),
                    steps: None,
                    vae_steps: None,
                    mapping_steps: None,
                    resume: true,
                    checkpoint: None,
                    device: "flex".into(),
                    threads: args.threads,
                    quiet: args.quiet,
                    json: false,
                })
            },
        )?;
    }
    let eval_args = |run: PathBuf, out: PathBuf, last: Option<usize>, episodes: usize| EvalArgs {
        run,
        checkpoint: None,
        last,
        task: spec.task.clone(),
        episodes,
        from_demos: None,
        noise_draws: 1,
        action_steps: None,
        workers: args.threads,
        envs_per_worker: 2,
        threads: args.threads,
        seed: Some(spec.seed),
        shard: None,
        out: Some(out),
        rrd: None,
        record: None,
        video: None,
        video_format: VideoFormat::Gif,
        resume: true,
        device: "flex".into(),
        quiet: args.quiet,
        json: false,
        fault_diverge: None,
        fault_nan: None,
    };
    for m in &spec.methods {
        n += 1;
        let what = format!(
            "eval {m}: last {} checkpoints x {} rollouts",
            spec.last, spec.episodes
        );
        stage(n, total, &what, || {
            crate::eval_cmd::run(&eval_args(
                runs.join(m),
                evals.join(m),
                Some(spec.last),
                spec.episodes,
            ))
        })?;
    }
    let rrd = out.join(layout::RRD);
    if spec.record > 0 {
        n += 1;
        let m = spec.methods.first().cloned().unwrap_or_default();
        stage(
            n,
            total,
            &format!(
                "record {} rollouts of {m} to {}",
                spec.record,
                rrd.display()
            ),
            || {
                // a recording is written whole: a stopped one is made again from scratch
                let record = out.join(layout::RECORD);
                if !rrd.exists() {
                    let _ = std::fs::remove_dir_all(&record);
                }
                if rrd.exists() && record.join(crate::eval::record::SUMMARY_JSON).exists() {
                    println!("{} is there", rrd.display());
                    return Ok(ExitCode::SUCCESS);
                }
                let _ = std::fs::remove_dir_all(&record);
                let tmp = rrd.with_extension("rrd.tmp");
                let mut a = eval_args(runs.join(&m), record.clone(), None, spec.record);
                a.resume = false;
                a.rrd = Some(tmp.clone());
                a.record = Some(spec.record);
                let code = crate::eval_cmd::run(&a)?;
                std::fs::rename(&tmp, &rrd)
                    .with_context(|| format!("writing {}", rrd.display()))?;
                Ok(code)
            },
        )?;
    }
    n += 1;
    let compare_out = out.join(layout::COMPARE);
    stage(n, total, "compare", || {
        crate::compare_cmd::run(&CompareArgs {
            evals: spec.methods.iter().map(|m| evals.join(m)).collect(),
            demos: vec![data.clone()],
            results: None,
            out: compare_out.clone(),
            inference_repeats: spec.inference_repeats,
            inference_batches: vec![8],
            threads: args.threads,
            device: "flex".into(),
            json: false,
        })
    })?;
    println!(
        "\ncgp pipeline: done ({} preset on {}).",
        spec.preset, spec.task
    );
    println!(
        "  table:     {}",
        arg(&compare_out.join(crate::compare::COMPARISON_MD))
    );
    println!(
        "  chart:     {}",
        arg(&compare_out.join(crate::compare::SUCCESS_PNG))
    );
    if spec.inference_repeats > 0 {
        println!(
            "  inference: {}",
            arg(&compare_out.join(crate::compare::INFERENCE_PNG))
        );
    }
    if spec.record > 0 {
        println!(
            "  rollouts:  {} (open with `rerun {}`, rerun-sdk 0.36)",
            arg(&rrd),
            arg(&rrd)
        );
    }
    if p.name == "quick" && args.profile.is_none() {
        println!("  (a smoke run: these success rates mean nothing; --preset cpu measures)");
    }
    Ok(ExitCode::SUCCESS)
}
