//! `cgp bench policy`: per method and profile, the latency of one replanning (observation
//! encoding, 8 DDIM steps, and for CGP the decoding and mapping) at batch 1 and batch 8
//! (one true batch on one thread), 8 rows planned as the evaluator's `act_batch` plans
//! them (each row alone, on `--threads` threads), the time of one real training step at
//! the profile's batch size (64) over its `train.shards` on `--threads` threads, and the
//! peak memory; then the CGP / DP latency ratios.
//!
//! Networks are freshly initialised (latency does not depend on the weights) for the
//! DG-5F robot (state 27, target 29, 748 × 3 taxels) with the profile's camera size. Each
//! (profile, method) runs in its own child process, so the reported peak resident memory
//! (`VmHWM`) is that configuration's alone.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, bail};
use cgp_policy::backend::device_by_name;
use cgp_policy::methods::Method;
use cgp_policy::methods::build::{DataSpec, RunConfig, TactileSpec};
use cgp_policy::methods::denoiser::Denoiser;
use cgp_policy::parallel::map_indexed;
use cgp_policy::policy::{PlanOptions, PlanSeed};
use cgp_policy::preprocess::{RawObs, RawTactile};
use cgp_policy::profile::Profile;
use cgp_policy::rng::SplitMix64;
use cgp_policy::train::{Batch, BatchArray, Column, DenoiserLoss, Draw, Sharding, step_grads};
use cgp_policy::trained::TrainedPolicy;
use clap::Args;

use crate::stats::median;
use serde::{Deserialize, Serialize};

/// Arguments of `cgp bench policy`.
#[derive(Debug, Clone, Args)]
pub struct PolicyBenchArgs {
    /// Profiles (built-in names or TOML files), comma-separated.
    #[arg(long, default_value = "cpu,paper", value_delimiter = ',')]
    pub profiles: Vec<String>,
    /// Methods, comma-separated.
    #[arg(long, default_value = "cgp,dp-vt,dp-vm", value_delimiter = ',', value_parser = crate::choices::method())]
    pub methods: Vec<String>,
    /// Timed replannings per batch size; the median is reported.
    #[arg(long, default_value_t = 5)]
    pub repeats: usize,
    /// Timed training steps; the median is reported (0 skips training).
    #[arg(long, default_value_t = 3)]
    pub train_steps: usize,
    /// Training batch (default: the profile's `train.batch_size`).
    #[arg(long)]
    pub train_batch: Option<usize>,
    /// Also time replanning at these batch sizes (e.g. `1,2,4,8,16`: the evaluator's
    /// W environments replanning together), comma-separated.
    #[arg(long, value_delimiter = ',')]
    pub batches: Vec<usize>,
    /// Threads of a training step (over the profile's `train.shards`; default: every core).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Device: flex, or cuda / wgpu in builds with those features.
    #[arg(long, default_value = "flex", value_parser = crate::choices::device())]
    pub device: String,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// Internal: measure one `profile:method` in this process.
    #[arg(long, hide = true)]
    pub single: Option<String>,
}

/// One configuration's figures.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PolicyBench {
    profile: String,
    method: String,
    params: usize,
    latency_b1_ms: f64,
    latency_b8_ms: f64,
    /// Batch 8 as the evaluator plans it: each row its own batch-1 pass (bitwise
    /// independent of the batch), the rows on `threads` threads.
    #[serde(default)]
    rows_b8_ms: f64,
    /// The threads of `rows_b8_ms` and of the training step.
    #[serde(default)]
    threads: usize,
    denoise_b1_ms: f64,
    train_batch: usize,
    train_step_ms: Option<f64>,
    /// `(batch, replan ms)` for `--batches`.
    #[serde(default)]
    latency_by_batch_ms: Vec<(usize, f64)>,
    peak_rss_mib: f64,
}

fn dg5f(profile: &Profile) -> DataSpec {
    DataSpec {
        state_dim: 27,
        action_dim: 29,
        n_hand: 20,
        tactile: Some(TactileSpec::Array { taxels: 748 }),
        cameras: vec![
            cgp_data::AGENTVIEW_IMAGE.into(),
            cgp_data::WRISTVIEW_IMAGE.into(),
        ],
        image_size: profile.vision.image_size,
        object_state: None,
    }
}

/// Synthetic observation windows of `spec`'s shapes: a valid state (position, unit
/// quaternion, hand joints), random images and random taxel forces or Digit360 images.
pub fn raw_obs(spec: &DataSpec, batch: usize, frames: usize, seed: u64) -> RawObs<'static> {
    let mut rng = SplitMix64::new(seed);
    let n = batch * frames;
    let mut state = Vec::with_capacity(n * spec.state_dim);
    let pose = [0.1, -0.2, 0.3, 1.0, 0.0, 0.0, 0.0];
    for _ in 0..n {
        state.extend(pose.iter().take(spec.state_dim));
        state.extend((pose.len()..spec.state_dim).map(|_| rng.below(1000) as f32 / 1000.0 - 0.5));
    }
    let [h, w] = spec.image_size;
    let image = |rng: &mut SplitMix64| -> Vec<u8> {
        (0..n * h * w * 3).map(|_| rng.below(256) as u8).collect()
    };
    let images = spec
        .cameras
        .iter()
        .map(|_| Cow::Owned(image(&mut rng)))
        .collect();
    let tactile = spec.tactile.map(|t| match t {
        TactileSpec::Array { taxels } => RawTactile::Array(Cow::Owned(
            (0..n * taxels * 3)
                .map(|_| rng.below(1000) as f32 / 500.0 - 1.0)
                .collect(),
        )),
        TactileSpec::Digit { sensors, size } => RawTactile::Digit(Cow::Owned(
            (0..n * sensors * size * size * 3)
                .map(|_| rng.below(256) as u8)
                .collect(),
        )),
    });
    RawObs {
        batch,
        frames,
        state,
        images,
        image_size: spec.image_size,
        tactile,
        object_state: None,
    }
}

fn peak_rss_mib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines().find(|l| l.starts_with("VmHWM:")).and_then(|l| {
                l.split_whitespace()
                    .nth(1)
                    .and_then(|v| v.parse::<f64>().ok())
            })
        })
        .map_or(f64::NAN, |kib| kib / 1024.0)
}

/// The median of each part of one replanning of `raw` (one true batch), over `repeats`
/// timed calls after a warm-up, ms: (encode, denoise, mapping, total).
///
/// # Errors
/// A plan that fails.
pub fn plan_timing_ms(
    policy: &TrainedPolicy,
    raw: &RawObs<'_>,
    repeats: usize,
) -> anyhow::Result<[f64; 4]> {
    let seeds: Vec<PlanSeed> = (0..raw.batch as u64)
        .map(|episode_seed| PlanSeed {
            episode_seed,
            replan: 0,
        })
        .collect();
    let options = PlanOptions::default();
    policy.plan_raw(raw, &seeds, options)?; // warm-up
    let mut parts: [Vec<f64>; 4] = Default::default();
    for _ in 0..repeats.max(1) {
        let plans = policy.plan_raw(raw, &seeds, options)?;
        let t = plans.first().context("empty plan batch")?.timing;
        for (v, x) in
            parts
                .iter_mut()
                .zip([t.encode_secs, t.denoise_secs, t.mapping_secs, t.total_secs])
        {
            v.push(x * 1e3);
        }
    }
    Ok(parts.map(|mut v| median(&mut v)))
}

fn latency(
    policy: &mut TrainedPolicy,
    raw: &RawObs<'_>,
    repeats: usize,
) -> anyhow::Result<(f64, f64)> {
    let [_, denoise, _, total] = plan_timing_ms(policy, raw, repeats)?;
    Ok((total, denoise))
}

/// The median wall time of planning `rows` (batch-1 observations) as `act_batch` does:
/// each row alone, the rows on `threads` threads.
fn rows_latency(
    policy: &TrainedPolicy,
    rows: &[RawObs<'static>],
    threads: usize,
    repeats: usize,
) -> anyhow::Result<f64> {
    let options = PlanOptions::default();
    let plan_all = || -> anyhow::Result<()> {
        let jobs: Vec<&RawObs<'static>> = rows.iter().collect();
        let plans = map_indexed(jobs, threads, |i, raw| {
            let seed = PlanSeed {
                episode_seed: i as u64,
                replan: 0,
            };
            policy.plan_raw(raw, &[seed], options).map(|_| ())
        })?;
        plans.into_iter().collect::<Result<(), _>>()?;
        Ok(())
    };
    plan_all()?; // warm-up
    let mut times = Vec::with_capacity(repeats.max(1));
    for _ in 0..repeats.max(1) {
        let start = Instant::now();
        plan_all()?;
        times.push(start.elapsed().as_secs_f64() * 1e3);
    }
    Ok(median(&mut times))
}

/// A synthetic training batch with the loader's keys and shapes: `n_obs` frames of images,
/// state and taxels, and a `horizon`-long trajectory of the denoiser's width.
fn train_batch(run: &RunConfig, batch: usize, seed: u64) -> Batch {
    let h = &run.profile.horizon;
    let raw = raw_obs(&run.data, batch, h.n_obs_steps, seed);
    let frames = h.n_obs_steps;
    let [ih, iw] = run.data.image_size;
    let mut arrays = BTreeMap::new();
    let mut put = |key: &str, shape: Vec<usize>, data: Column| {
        arrays.insert(key.to_owned(), BatchArray { shape, data });
    };
    for (key, image) in run.data.cameras.iter().zip(&raw.images) {
        put(
            key,
            vec![batch, frames, ih, iw, 3],
            Column::U8(image.to_vec()),
        );
    }
    put(
        cgp_data::STATE,
        vec![batch, frames, run.data.state_dim],
        Column::F32(raw.state.clone()),
    );
    if let Some(RawTactile::Array(t)) = &raw.tactile {
        put(
            cgp_data::TACTILE,
            vec![batch, frames, 748, 3],
            Column::F32(t.to_vec()),
        );
    }
    let width = run.model.denoiser().unet.input_dim;
    let mut rng = SplitMix64::new(seed ^ 0x7A11);
    let traj = (0..batch * h.horizon * width)
        .map(|_| rng.below(2000) as f32 / 1000.0 - 1.0)
        .collect();
    put(
        cgp_data::TARGET,
        vec![batch, h.horizon, width],
        Column::F32(traj),
    );
    Batch {
        windows: (0..batch).collect(),
        arrays,
    }
}

/// The median time of a real training step of the denoiser: [`step_grads`] over the
/// profile's `train.shards` on `threads` threads with the training loss, then AdamW.
fn train_step_ms(
    run: &RunConfig,
    device: &burn::tensor::Device,
    batch: usize,
    steps: usize,
    threads: usize,
) -> anyhow::Result<Option<f64>> {
    if steps == 0 {
        return Ok(None);
    }
    let device = device.clone().autodiff();
    let mut model = run.model.denoiser().init(&device)?;
    let mut optim = run.profile.train.optimizer.init();
    let loss = DenoiserLoss::new(run, &run.data, 3, cgp_data::TARGET, &device)?;
    let loss_fn = |m: &Denoiser, b: &Batch, draw: Draw| loss.loss(m, b, draw);
    let sharding = Sharding {
        shards: run.profile.train.shards.min(batch),
        threads,
    };
    let data = train_batch(run, batch, 3);
    let mut times = Vec::new();
    for step in 0..=steps as u64 {
        let start = Instant::now();
        let grads = step_grads(
            &model,
            &data,
            step,
            sharding,
            &device,
            &loss_fn,
            "diffusion",
        )?;
        model = optim.step(1e-4, model, grads.grads);
        let _ = device.sync();
        if step > 0 {
            times.push(start.elapsed().as_secs_f64() * 1e3);
        }
    }
    Ok(Some(median(&mut times)))
}

fn measure(
    args: &PolicyBenchArgs,
    profile_name: &str,
    method_name: &str,
) -> anyhow::Result<PolicyBench> {
    let profile = Profile::by_name_or_path(profile_name)?;
    let method = Method::from_name(method_name)?;
    let device = device_by_name(&args.device)?;
    let mut spec = dg5f(&profile);
    if !method.uses_tactile() {
        spec.tactile = None;
    }
    let run = RunConfig::new(method, &profile, &spec)?;
    let params = {
        use burn::module::Module;
        match &run.model {
            cgp_policy::methods::build::MethodModel::Cgp(c) => c
                .init(&device)
                .map_err(|e| anyhow::anyhow!("{e}"))?
                .num_params(),
            cgp_policy::methods::build::MethodModel::Diffusion(d) => d.init(&device)?.num_params(),
        }
    };
    let threads = crate::threads::resolve(args.threads)?;
    let mut policy = TrainedPolicy::untrained(run.clone(), &device)?;
    let frames = profile.horizon.n_obs_steps;
    let b1 = raw_obs(&spec, 1, frames, 1);
    let b8 = raw_obs(&spec, 8, frames, 2);
    let (latency_b1_ms, denoise_b1_ms) = latency(&mut policy, &b1, args.repeats)?;
    let (latency_b8_ms, _) = latency(&mut policy, &b8, args.repeats.div_ceil(2))?;
    let rows: Vec<RawObs<'static>> = (0..8).map(|i| raw_obs(&spec, 1, frames, 20 + i)).collect();
    let rows_b8_ms = rows_latency(&policy, &rows, threads, args.repeats.div_ceil(2))?;
    let mut latency_by_batch_ms = Vec::with_capacity(args.batches.len());
    for &batch in &args.batches {
        let raw = raw_obs(&spec, batch, frames, 4 + batch as u64);
        latency_by_batch_ms.push((batch, latency(&mut policy, &raw, args.repeats)?.0));
    }
    drop(policy);
    let train_batch = args.train_batch.unwrap_or(profile.train.batch_size);
    let train_step_ms = train_step_ms(&run, &device, train_batch, args.train_steps, threads)?;
    Ok(PolicyBench {
        profile: profile.name.clone(),
        method: method.name().to_owned(),
        params,
        latency_b1_ms,
        latency_b8_ms,
        rows_b8_ms,
        threads,
        denoise_b1_ms,
        train_batch,
        train_step_ms,
        latency_by_batch_ms,
        peak_rss_mib: peak_rss_mib(),
    })
}

fn child(args: &PolicyBenchArgs, profile: &str, method: &str) -> anyhow::Result<PolicyBench> {
    let exe = std::env::current_exe().context("locating the cgp executable")?;
    let mut cmd = std::process::Command::new(exe);
    cmd.args([
        "bench",
        "policy",
        "--json",
        "--single",
        &format!("{profile}:{method}"),
    ])
    .args([
        "--repeats",
        &args.repeats.to_string(),
        "--train-steps",
        &args.train_steps.to_string(),
        "--device",
        &args.device,
    ]);
    if let Some(b) = args.train_batch {
        cmd.args(["--train-batch", &b.to_string()]);
    }
    if let Some(t) = args.threads {
        cmd.args(["--threads", &t.to_string()]);
    }
    if !args.batches.is_empty() {
        let list: Vec<String> = args.batches.iter().map(usize::to_string).collect();
        cmd.args(["--batches", &list.join(",")]);
    }
    let out = cmd.output().context("running the benchmark child")?;
    if !out.status.success() {
        bail!(
            "{profile}:{method}: the measuring process ended with {}: {}",
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    serde_json::from_slice(&out.stdout)
        .with_context(|| format!("{profile}:{method}: unreadable child output"))
}

/// Runs `cgp bench policy`.
///
/// # Errors
/// An unknown profile, method or device, or a failed measurement, named.
pub fn run(args: &PolicyBenchArgs) -> anyhow::Result<ExitCode> {
    if let Some(single) = &args.single {
        let (profile, method) = single
            .split_once(':')
            .context("--single takes profile:method")?;
        println!(
            "{}",
            serde_json::to_string(&measure(args, profile, method)?)?
        );
        return Ok(ExitCode::SUCCESS);
    }
    for m in &args.methods {
        Method::from_name(m)?;
    }
    if args.batches.contains(&0) {
        bail!("--batches: 0 is not a batch size");
    }
    if args.repeats == 0 {
        bail!("--repeats 0: at least one measured run is needed");
    }
    let mut rows = Vec::new();
    for profile in &args.profiles {
        Profile::by_name_or_path(profile)?;
        for method in &args.methods {
            let row = child(args, profile, method)?;
            if !args.json {
                eprintln!("measured {profile}:{method}");
            }
            rows.push(row);
        }
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "| profile | method | params | replan b1 ms | DDIM b1 ms | replan b8 ms | 8 rows ms (threads) | train step ms (batch) | peak RSS MiB |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    for r in &rows {
        let train = r
            .train_step_ms
            .map_or_else(|| "—".to_owned(), |t| format!("{t:.0} ({})", r.train_batch));
        println!(
            "| {} | {} | {:.2} M | {:.1} | {:.1} | {:.1} | {:.1} ({}) | {} | {:.0} |",
            r.profile,
            r.method,
            r.params as f64 / 1e6,
            r.latency_b1_ms,
            r.denoise_b1_ms,
            r.latency_b8_ms,
            r.rows_b8_ms,
            r.threads,
            train,
            r.peak_rss_mib
        );
    }
    if !args.batches.is_empty() {
        let header: Vec<String> = args.batches.iter().map(|b| format!("b{b} ms")).collect();
        println!("\n| profile | method | replan {} |", header.join(" | "));
        println!("| --- | --- |{}", " --- |".repeat(args.batches.len()));
        for r in &rows {
            let cells: Vec<String> = r
                .latency_by_batch_ms
                .iter()
                .map(|(_, ms)| format!("{ms:.1}"))
                .collect();
            println!("| {} | {} | {} |", r.profile, r.method, cells.join(" | "));
        }
        println!();
    }
    let mut names: Vec<&str> = rows.iter().map(|r| r.profile.as_str()).collect();
    names.dedup();
    for profile in names {
        let of = |m: &str| rows.iter().find(|r| r.method == m && r.profile == profile);
        if let (Some(c), Some(vt), Some(vm)) = (of("cgp"), of("dp-vt"), of("dp-vm")) {
            println!(
                "{profile}: CGP / DP-VT latency {:.2}x (b1), {:.2}x (b8); CGP / DP-VM {:.2}x (b1), {:.2}x (b8)",
                c.latency_b1_ms / vt.latency_b1_ms,
                c.latency_b8_ms / vt.latency_b8_ms,
                c.latency_b1_ms / vm.latency_b1_ms,
                c.latency_b8_ms / vm.latency_b8_ms
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}
