//! Closed-loop evaluation of trained policies: the engine behind `cgp eval`. It uses the
//! tasks and the policy (the only floor that sees both) and no command-line, progress or
//! recording crate: the caller gets each episode through an [`Observer`].
//!
//! **Jobs.** With C checkpoints and N episodes each, job g = c · N + i is episode i of
//! checkpoint c, run from `eval_episode_seed(seed, i)` (the same N initial states for every
//! checkpoint; never a collection seed). `--shard i/n` keeps the jobs with g mod n = i.
//!
//! **Threads.** W workers each own `envs_per_worker` environments ([`rollout`]); the
//! calling thread holds the policies (one per checkpoint, loaded when first needed) and
//! answers every waiting plan request with one `act_batch` call per checkpoint. A plan row
//! depends only on its history and its seed (episode seed, replanning index), so an
//! episode's outcome depends neither on W, nor on the batch, nor on the other episodes:
//! the records are committed in job order and are byte-identical for any W or sharding.

pub mod metrics;
pub mod record;
mod rollout;
pub mod trace;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};
use burn::tensor::Device;
use cgp_env::observation::CameraConfig;
use cgp_env::robot::{TactileKind, robot_spec};
use cgp_policy::checkpoint::{Checkpoint, CheckpointMeta};
use cgp_policy::methods::Method;
use cgp_policy::methods::build::{RunConfig, TactileSpec};
use cgp_policy::policy::{Decode, PlanOptions, PlanSeed, Policy};
use cgp_policy::run_info::DatasetOrigin;
use cgp_policy::trained::{TrainedPolicy, policy_checkpoints, read_run_config};
use cgp_tasks::{eval_episode_seed, task_spec};
use serde::Serialize;

use crate::pool::{self, Flow};
use record::{
    CheckpointId, EPISODES_JSONL, EVAL_JSON, EpisodeTiming, EvalFile, EvalIdentity, EvalRecord,
    JsonLines, Protocol, SUMMARY_JSON, Shard, Summary, TIMING_JSON, TIMINGS_JSONL, read_json,
    summarize, write_json_atomic,
};
use rollout::{ReplyRow, Request};
use trace::EpisodeTrace;

/// Which checkpoints to evaluate.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CheckpointChoice {
    /// The run's newest policy checkpoint.
    Latest,
    /// One checkpoint folder.
    Path(PathBuf),
    /// The run's last K policy checkpoints (the paper: 5).
    Last(usize),
}

/// Test-only faults: force a divergence, or a NaN in an observation, at (job, policy step).
#[doc(hidden)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Faults {
    /// Poison `qvel` before this step of this job.
    pub diverge: Option<(u64, usize)>,
    /// Poison the state of the observation at this step of this job.
    pub nan_observation: Option<(u64, usize)>,
}

/// What to evaluate and how.
#[derive(Debug, Clone)]
pub struct EvalConfig {
    /// The run folder of `cgp train`.
    pub run_dir: PathBuf,
    /// Which checkpoints.
    pub checkpoints: CheckpointChoice,
    /// The task.
    pub task: String,
    /// Episodes per checkpoint.
    pub episodes: usize,
    /// Base seed (default: the run's collection seed, else 0).
    pub seed: Option<u64>,
    /// This process's part.
    pub shard: Shard,
    /// Worker threads.
    pub workers: usize,
    /// Environments per worker.
    pub envs_per_worker: usize,
    /// Trace the first K jobs for a recording.
    pub record: usize,
    /// The policy's device.
    pub device: Device,
    /// Test-only faults.
    #[doc(hidden)]
    pub faults: Faults,
}

/// What the workers need to know.
#[derive(Debug, Clone)]
pub(crate) struct Setup {
    task: String,
    camera: CameraConfig,
    envs_per_worker: usize,
    episodes: usize,
    seed: u64,
    n_obs_steps: usize,
    n_hand: usize,
    record: usize,
    checkpoints: Vec<String>,
    faults: Faults,
}

/// One finished episode, handed to the calling thread.
#[derive(Debug)]
pub struct EpisodeOutcome {
    /// Its record.
    pub record: EvalRecord,
    /// Its timings.
    pub timing: EpisodeTiming,
    /// Its trace, if recorded.
    pub trace: Option<EpisodeTrace>,
}

/// Gets every episode as it is committed.
pub trait Observer {
    /// Before the first episode: how many the eval (or shard) holds and how many are done.
    fn started(&mut self, _total: usize, _done: usize) {}

    /// After each committed episode.
    fn episode(&mut self, _record: &EvalRecord) {}

    /// A recorded episode's trace.
    ///
    /// # Errors
    /// Whatever the recording fails with; it stops the eval.
    fn trace(&mut self, _trace: EpisodeTrace) -> anyhow::Result<()> {
        Ok(())
    }
}

/// What the policy thread asks of a checkpoint's policy: plans for a batch of histories
/// and, for the Digit360 metrics, the VAE encoding of observed frames. [`TrainedPolicy`]
/// is the real one; tests drive the engine with oracles.
pub trait Planner {
    /// As [`Policy::act_batch`].
    fn act_batch(
        &mut self,
        histories: &[&cgp_env::observation::ObservationHistory],
        seeds: &[PlanSeed],
        options: PlanOptions,
    ) -> Vec<Result<cgp_policy::policy::Plan, cgp_policy::policy::PolicyError>>;

    /// E(u) of observed frames in the space of the plan's latents, in one pass (`None`
    /// without a VAE).
    ///
    /// # Errors
    /// A frame that does not fit the policy.
    fn encode_tactile(
        &self,
        frames: &[cgp_env::observation::Tactile],
    ) -> Result<Option<Vec<Vec<f32>>>, cgp_policy::policy::PolicyError>;
}

impl Planner for TrainedPolicy {
    fn act_batch(
        &mut self,
        histories: &[&cgp_env::observation::ObservationHistory],
        seeds: &[PlanSeed],
        options: PlanOptions,
    ) -> Vec<Result<cgp_policy::policy::Plan, cgp_policy::policy::PolicyError>> {
        Policy::act_batch(self, histories, seeds, options)
    }

    fn encode_tactile(
        &self,
        frames: &[cgp_env::observation::Tactile],
    ) -> Result<Option<Vec<Vec<f32>>>, cgp_policy::policy::PolicyError> {
        self.encode_tactile_frames(frames)
    }
}

/// Makes checkpoint `c`'s planner (the real one loads [`TrainedPolicy`] from its folder).
pub type LoadPlanner<'a> = dyn FnMut(usize) -> anyhow::Result<Box<dyn Planner>> + 'a;

/// A checked evaluation, ready to run.
#[derive(Debug)]
pub struct Prepared {
    config: EvalConfig,
    run: RunConfig,
    file: EvalFile,
    checkpoint_dirs: Vec<PathBuf>,
    jobs: Vec<u64>,
}

impl Prepared {
    /// The eval's identity and shard.
    pub fn file(&self) -> &EvalFile {
        &self.file
    }

    /// The jobs of this shard.
    pub fn jobs(&self) -> &[u64] {
        &self.jobs
    }
}

fn step_of(dir: &Path) -> u64 {
    dir.file_name()
        .and_then(|n| n.to_str())
        .and_then(|n| n.strip_prefix("step_"))
        .and_then(|n| n.parse().ok())
        .unwrap_or(0)
}

fn resolve_checkpoints(
    run_dir: &Path,
    run: &RunConfig,
    choice: &CheckpointChoice,
) -> anyhow::Result<Vec<PathBuf>> {
    let available = policy_checkpoints(run_dir)?;
    let dirs = match choice {
        CheckpointChoice::Latest => vec![available.last().cloned().with_context(|| {
            format!(
                "{}: no checkpoint with trained policy weights (train first, or pass --checkpoint)",
                run_dir.display()
            )
        })?],
        CheckpointChoice::Last(0) => bail!("--last must be at least 1"),
        CheckpointChoice::Last(k) => {
            if available.len() < *k {
                bail!(
                    "--last {k}: {} holds {} checkpoint(s) with trained policy weights",
                    run_dir.display(),
                    available.len()
                );
            }
            available[available.len() - k..].to_vec()
        }
        CheckpointChoice::Path(p) => vec![p.clone()],
    };
    // refuse a checkpoint of another method, profile or config before any episode runs
    let meta = CheckpointMeta::of_run(run)?;
    for dir in &dirs {
        Checkpoint::open(dir, &meta)
            .with_context(|| format!("checkpoint {} is not of this run", dir.display()))?;
    }
    Ok(dirs)
}

/// Checks that `task` can be run by the policy of `run`.
fn check_task(task: &str, run: &RunConfig, origin: Option<&DatasetOrigin>) -> anyhow::Result<()> {
    let spec = task_spec(task)?;
    let robot = robot_spec(spec.robot)?;
    let data = &run.data;
    let (sd, ad) = (robot.state_layout().dim(), robot.target_layout().dim());
    if (sd, ad) != (data.state_dim, data.action_dim) {
        bail!(
            "--task {task} runs on {} (state {sd}, target {ad}), but the run was trained for \
             state {}, target {}",
            robot.name,
            data.state_dim,
            data.action_dim
        );
    }
    let fits = match (data.tactile, robot.tactile_kind) {
        (None, _) => true,
        (Some(TactileSpec::Array { taxels }), TactileKind::TaxelArray) => {
            robot.tactile_shape == [taxels, 3]
        }
        (Some(TactileSpec::Digit { sensors, size }), TactileKind::Digit360) => {
            robot.tactile_shape == [sensors, size, size, 3]
        }
        _ => false,
    };
    if !fits {
        bail!(
            "--task {task}: its robot {} senses {:?} {:?}, the run was trained on {:?}",
            robot.name,
            robot.tactile_kind,
            robot.tactile_shape,
            data.tactile
        );
    }
    if let Some(trained) = origin.and_then(|o| o.robot.as_deref())
        && trained != robot.name
    {
        bail!(
            "--task {task} runs on {}, the run was trained on {trained}'s data",
            robot.name
        );
    }
    Ok(())
}

/// Checks the configuration, the run, its checkpoints and the task, and lists the jobs.
///
/// # Errors
/// A one-line error naming the bad value: a run folder without a checkpoint, a task whose
/// robot or tactile modality does not fit the run, a checkpoint of another method, zero
/// episodes or workers, or evaluation seeds that would replay a training demo.
pub fn prepare(config: EvalConfig) -> anyhow::Result<Prepared> {
    if config.episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    if config.workers == 0 || config.envs_per_worker == 0 {
        bail!("--workers and --envs-per-worker must be at least 1");
    }
    let run = read_run_config(&config.run_dir)?;
    let origin = DatasetOrigin::read(&config.run_dir).map_err(anyhow::Error::msg)?;
    check_task(&config.task, &run, origin.as_ref())?;
    let checkpoint_dirs = resolve_checkpoints(&config.run_dir, &run, &config.checkpoints)?;
    let seed = config
        .seed
        .or_else(|| origin.as_ref().and_then(|o| o.seed))
        .unwrap_or(0);
    if let Some(o) = &origin {
        let trained: std::collections::HashSet<u64> = o.episode_seeds.iter().copied().collect();
        if let Some(i) =
            (0..config.episodes as u64).find(|&i| trained.contains(&eval_episode_seed(seed, i)))
        {
            bail!(
                "--seed {seed}: evaluation episode {i} would replay a training demo of {}",
                o.path
            );
        }
    }
    let h = &run.profile.horizon;
    let spec = task_spec(&config.task)?;
    let identity = EvalIdentity {
        run: config.run_dir.display().to_string(),
        method: run.method.name().to_owned(),
        profile: run.profile.name.clone(),
        task: config.task.clone(),
        checkpoints: checkpoint_dirs
            .iter()
            .map(|d| CheckpointId {
                name: d
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default(),
                step: step_of(d),
            })
            .collect(),
        episodes: config.episodes,
        seed,
        protocol: Protocol {
            policy_hz: (robot_spec(spec.robot)?.default_control)().policy_hz,
            horizon: h.horizon,
            n_obs_steps: h.n_obs_steps,
            n_action_steps: h.n_action_steps,
            ddim_steps: run.profile.diffusion.inference_steps,
            image_size: run.data.image_size,
            episode_secs: spec.episode_secs,
        },
    };
    let total = (checkpoint_dirs.len() * config.episodes) as u64;
    let jobs = (0..total).filter(|&g| config.shard.owns(g)).collect();
    let file = EvalFile {
        identity,
        shard: config.shard,
    };
    Ok(Prepared {
        config,
        run,
        file,
        checkpoint_dirs,
        jobs,
    })
}

/// Wall-clock figures of one process's part of an eval (`timing.json`).
#[derive(Debug, Clone, Default, Serialize)]
pub struct Throughput {
    /// Episodes this process ran.
    pub episodes: usize,
    /// Its wall time, s.
    pub wall_secs: f64,
    /// Episodes per hour of wall time.
    pub episodes_per_hour: f64,
    /// Policy steps per second of wall time (all environments together).
    pub policy_steps_per_sec: f64,
    /// Worker threads.
    pub workers: usize,
    /// Environments per worker.
    pub envs_per_worker: usize,
    /// Policy time (inference, on the calling thread), s.
    pub inference_secs: f64,
    /// `inference_secs / wall_secs`.
    pub inference_share: f64,
    /// Plan calls (`act_batch`) and the rows they planned.
    pub plan_calls: usize,
    /// Rows planned.
    pub plan_rows: usize,
    /// Physics and controller, summed over workers, s.
    pub physics_secs: f64,
    /// Rendering, summed over workers, s.
    pub render_secs: f64,
    /// Tactile synthesis, summed over workers, s.
    pub tactile_secs: f64,
    /// Building recording traces, summed over workers, s.
    pub trace_secs: f64,
    /// Loading policies, s.
    pub load_secs: f64,
}

/// What a finished (or stopped) eval left.
#[derive(Debug)]
pub struct Finished {
    /// The summary as written.
    pub summary: Summary,
    /// This process's throughput.
    pub throughput: Throughput,
}

/// The eval folder: opened fresh or resumed.
struct Out {
    episodes: JsonLines,
    timings: JsonLines,
    records: Vec<EvalRecord>,
}

fn open_out(out: &Path, file: &EvalFile, resume: bool, jobs: &[u64]) -> anyhow::Result<Out> {
    let eval_json = out.join(EVAL_JSON);
    if eval_json.exists() {
        if !resume {
            bail!(
                "--out {} already holds an eval; pass --resume to continue it, or choose another --out",
                out.display()
            );
        }
        let found: EvalFile = read_json(&eval_json)?;
        if &found != file {
            let (a, b) = (serde_json::to_value(&found)?, serde_json::to_value(file)?);
            bail!(
                "--resume: {} holds another eval ({})",
                out.display(),
                first_difference(&a, &b, "")
            );
        }
    } else if out.join(EPISODES_JSONL).exists() {
        bail!(
            "--out {}: episodes.jsonl without eval.json; refusing to guess what it holds",
            out.display()
        );
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    for entry in std::fs::read_dir(out)?.flatten() {
        if entry.file_name().to_string_lossy().ends_with(".json.tmp") {
            let _ = std::fs::remove_file(entry.path());
        }
    }
    if !eval_json.exists() {
        write_json_atomic(&eval_json, file)?;
    }
    let (episodes, records): (JsonLines, Vec<EvalRecord>) =
        JsonLines::open(&out.join(EPISODES_JSONL))?;
    let (timings, _): (JsonLines, Vec<EpisodeTiming>) = JsonLines::open(&out.join(TIMINGS_JSONL))?;
    for (r, &g) in records.iter().zip(jobs) {
        if r.index != g {
            bail!(
                "{}: record {} is of job {}, expected {g}; the file is not this eval's",
                out.join(EPISODES_JSONL).display(),
                r.index,
                r.index
            );
        }
    }
    if records.len() > jobs.len() {
        bail!(
            "{}: more records than jobs",
            out.join(EPISODES_JSONL).display()
        );
    }
    Ok(Out {
        episodes,
        timings,
        records,
    })
}

/// The path and values of the first field where two JSON values differ.
pub fn first_difference(a: &serde_json::Value, b: &serde_json::Value, at: &str) -> String {
    match (a, b) {
        (serde_json::Value::Object(x), serde_json::Value::Object(y)) => {
            for (k, v) in x {
                let path = if at.is_empty() {
                    k.clone()
                } else {
                    format!("{at}.{k}")
                };
                match y.get(k) {
                    Some(w) if w == v => {}
                    Some(w) => return first_difference(v, w, &path),
                    None => return format!("{path} is missing"),
                }
            }
            format!("{at} has extra fields")
        }
        _ => format!("{at}: {a} vs {b}"),
    }
}

/// The policy thread's state: one planner per checkpoint, loaded on first use and dropped
/// once its episodes are in.
struct Policies<'a, 'l> {
    load: &'a mut LoadPlanner<'l>,
    loaded: BTreeMap<usize, Box<dyn Planner>>,
    remaining: BTreeMap<usize, usize>,
    throughput: &'a mut Throughput,
}

impl Prepared {
    /// Loads checkpoint `c`'s trained policy.
    ///
    /// # Errors
    /// A checkpoint that does not load, named.
    pub fn load_policy(&self, c: usize) -> anyhow::Result<TrainedPolicy> {
        let method = Method::from_name(&self.file.identity.method)?;
        Ok(TrainedPolicy::load_checkpoint(
            &self.config.run_dir,
            &self.checkpoint_dirs[c],
            Some((method, &self.file.identity.profile)),
            &self.config.device,
        )?)
    }
}

impl Policies<'_, '_> {
    fn get(&mut self, c: usize) -> anyhow::Result<&mut Box<dyn Planner>> {
        if !self.loaded.contains_key(&c) {
            let started = Instant::now();
            let planner = (self.load)(c)?;
            self.throughput.load_secs += started.elapsed().as_secs_f64();
            self.loaded.insert(c, planner);
        }
        self.loaded.get_mut(&c).context("policy just loaded")
    }

    fn committed(&mut self, c: usize) {
        if let Some(n) = self.remaining.get_mut(&c) {
            *n -= 1;
            if *n == 0 {
                self.loaded.remove(&c);
            }
        }
    }

    /// Answers every waiting request: one `act_batch` per checkpoint over all its rows.
    fn serve(&mut self, requests: Vec<Request>) -> anyhow::Result<()> {
        let started = Instant::now();
        let mut replies: Vec<Vec<Option<ReplyRow>>> = requests
            .iter()
            .map(|r| r.rows.iter().map(|_| None).collect())
            .collect();
        // one act_batch per (checkpoint, decoding) over all its rows
        let mut groups: BTreeMap<(usize, u8), (Decode, Vec<(usize, usize)>)> = BTreeMap::new();
        for (q, request) in requests.iter().enumerate() {
            for (i, row) in request.rows.iter().enumerate() {
                groups
                    .entry((row.checkpoint, row.decode as u8))
                    .or_insert_with(|| (row.decode, Vec::new()))
                    .1
                    .push((q, i));
            }
        }
        let (mut calls, mut planned) = (0, 0);
        for ((c, _), (decode, rows)) in groups {
            let policy = self.get(c)?;
            let wanted: Vec<(usize, usize)> = rows
                .iter()
                .copied()
                .filter(|&(q, i)| requests[q].rows[i].plan.is_some())
                .collect();
            let histories: Vec<_> = wanted
                .iter()
                .filter_map(|&(q, i)| requests[q].rows[i].plan.as_ref().map(|(h, _)| h))
                .collect();
            let seeds: Vec<PlanSeed> = wanted
                .iter()
                .filter_map(|&(q, i)| requests[q].rows[i].plan.as_ref().map(|(_, s)| *s))
                .collect();
            let options = PlanOptions { decode };
            let mut plans = policy.act_batch(&histories, &seeds, options).into_iter();
            calls += usize::from(!wanted.is_empty());
            planned += wanted.len();
            for (q, i) in rows {
                let row = &requests[q].rows[i];
                let row_started = Instant::now();
                let plan = if row.plan.is_some() {
                    plans.next()
                } else {
                    None
                };
                let encoded = policy.encode_tactile(&row.encode)?.unwrap_or_default();
                let plan_secs = match &plan {
                    Some(Ok(p)) => p.timing.total_secs,
                    _ => 0.0,
                };
                replies[q][i] = Some(ReplyRow {
                    plan,
                    encoded,
                    secs: plan_secs + row_started.elapsed().as_secs_f64(),
                });
            }
        }
        self.throughput.plan_calls += calls;
        self.throughput.plan_rows += planned;
        self.throughput.inference_secs += started.elapsed().as_secs_f64();
        for (request, rows) in requests.into_iter().zip(replies) {
            let rows: Vec<ReplyRow> = rows.into_iter().flatten().collect();
            let _ = request.reply.send(Ok(rows));
        }
        Ok(())
    }
}

/// Runs (or, with `resume`, continues) the eval into `out` with the run's trained policies.
///
/// # Errors
/// An `out` holding another eval, an episode that cannot be run (a task or sensor error,
/// a policy that does not fit its observations), or an I/O failure, named.
pub fn run(
    prepared: &Prepared,
    out: &Path,
    resume: bool,
    observer: &mut dyn Observer,
) -> anyhow::Result<Finished> {
    let mut load =
        |c: usize| -> anyhow::Result<Box<dyn Planner>> { Ok(Box::new(prepared.load_policy(c)?)) };
    run_with(prepared, out, resume, observer, &mut load)
}

/// [`run`] with the planners `load` makes.
///
/// # Errors
/// As [`run`].
pub fn run_with(
    prepared: &Prepared,
    out: &Path,
    resume: bool,
    observer: &mut dyn Observer,
    load: &mut LoadPlanner<'_>,
) -> anyhow::Result<Finished> {
    let started = Instant::now();
    let mut o = open_out(out, &prepared.file, resume, &prepared.jobs)?;
    let done = o.records.len();
    observer.started(prepared.jobs.len(), done);
    let todo: Vec<u64> = prepared.jobs[done..].to_vec();
    let n = prepared.config.episodes as u64;
    let mut remaining = BTreeMap::new();
    for &g in &todo {
        *remaining.entry((g / n) as usize).or_insert(0) += 1;
    }
    let setup = Setup {
        task: prepared.config.task.clone(),
        camera: CameraConfig {
            height: prepared.run.data.image_size[0],
            width: prepared.run.data.image_size[1],
        },
        envs_per_worker: prepared.config.envs_per_worker,
        episodes: prepared.config.episodes,
        seed: prepared.file.identity.seed,
        n_obs_steps: prepared.run.profile.horizon.n_obs_steps,
        n_hand: prepared.run.data.n_hand,
        record: prepared.config.record,
        checkpoints: prepared
            .file
            .identity
            .checkpoints
            .iter()
            .map(|c| c.name.clone())
            .collect(),
        faults: prepared.config.faults,
    };
    let mut throughput = Throughput {
        workers: prepared.config.workers,
        envs_per_worker: prepared.config.envs_per_worker,
        ..Throughput::default()
    };
    let mut steps = 0usize;
    let summary_path = out.join(SUMMARY_JSON);
    let mut local = Timing::default();
    {
        let mut policies = Policies {
            load,
            loaded: BTreeMap::new(),
            remaining,
            throughput: &mut throughput,
        };
        let records = &mut o.records;
        let (episodes, timings) = (&mut o.episodes, &mut o.timings);
        // The policies live on this thread; the commit closure needs them too (to drop a
        // checkpoint's policy once its episodes are in), so both share them by RefCell.
        let policies = std::cell::RefCell::new(&mut policies);
        pool::run::<anyhow::Result<EpisodeOutcome>, Request>(
            prepared.config.workers,
            todo,
            |link| rollout::worker(&setup, link),
            |requests| policies.borrow_mut().serve(requests),
            |g, outcome| {
                let outcome = outcome.with_context(|| format!("episode job {g}"))?;
                episodes.append(&outcome.record)?;
                timings.append(&outcome.timing)?;
                local.add(&outcome.timing);
                steps += outcome.record.steps;
                observer.episode(&outcome.record);
                records.push(outcome.record);
                policies.borrow_mut().committed((g / n) as usize);
                if let Some(trace) = outcome.trace {
                    observer.trace(trace)?;
                }
                let summary = summarize(&prepared.file, records, prepared.jobs.len());
                write_json_atomic(&summary_path, &summary)?;
                Ok(Flow::Continue)
            },
        )?;
    }
    local.into(&mut throughput);
    let summary = summarize(&prepared.file, &o.records, prepared.jobs.len());
    write_json_atomic(&summary_path, &summary)?;
    throughput.episodes = o.records.len() - done;
    throughput.wall_secs = started.elapsed().as_secs_f64();
    let hours = throughput.wall_secs / 3600.0;
    throughput.episodes_per_hour = throughput.episodes as f64 / hours.max(f64::MIN_POSITIVE);
    throughput.policy_steps_per_sec = steps as f64 / throughput.wall_secs.max(f64::MIN_POSITIVE);
    throughput.inference_share =
        throughput.inference_secs / throughput.wall_secs.max(f64::MIN_POSITIVE);
    if throughput.episodes > 0 {
        // a resumed eval that had nothing left to do keeps the timing of the run that did
        write_json_atomic(&out.join(TIMING_JSON), &throughput)?;
    }
    Ok(Finished {
        summary,
        throughput,
    })
}

/// Worker-side times summed over episodes.
#[derive(Debug, Default)]
struct Timing {
    physics: f64,
    render: f64,
    tactile: f64,
    trace: f64,
}

impl Timing {
    fn add(&mut self, t: &EpisodeTiming) {
        self.physics += t.physics_secs;
        self.render += t.render_secs;
        self.tactile += t.tactile_secs;
        self.trace += t.trace_secs;
    }

    fn into(self, t: &mut Throughput) {
        t.physics_secs = self.physics;
        t.render_secs = self.render;
        t.tactile_secs = self.tactile;
        t.trace_secs = self.trace;
    }
}

/// Merges shard folders into `out`: the records of every shard of one eval, in job order,
/// and the summary recomputed from them, equal to a single run's.
///
/// # Errors
/// Folders of different evals, missing or duplicate shards, incomplete shards, or I/O.
pub fn merge(dirs: &[PathBuf], out: &Path) -> anyhow::Result<Summary> {
    let mut files: Vec<(EvalFile, Vec<EvalRecord>, PathBuf)> = Vec::new();
    for dir in dirs {
        let file: EvalFile = read_json(&dir.join(EVAL_JSON))?;
        let (records, _) = record::read_lines(&dir.join(EPISODES_JSONL))?;
        files.push((file, records, dir.clone()));
    }
    let Some((first, _, first_dir)) = files.first() else {
        bail!("cgp merge: give at least one eval folder");
    };
    let identity = first.identity.clone();
    let count = first.shard.count;
    let mut seen = vec![None; count];
    for (file, _, dir) in &files {
        if file.identity != identity {
            let (a, b) = (
                serde_json::to_value(&identity)?,
                serde_json::to_value(&file.identity)?,
            );
            bail!(
                "{} and {} are different evals ({})",
                first_dir.display(),
                dir.display(),
                first_difference(&a, &b, "")
            );
        }
        if file.shard.count != count {
            bail!(
                "{}: shard {}/{}, but {} is one of {count}",
                dir.display(),
                file.shard.index,
                file.shard.count,
                first_dir.display()
            );
        }
        if let Some(other) = seen[file.shard.index].replace(dir.clone()) {
            bail!(
                "shard {}/{count} given twice: {} and {}",
                file.shard.index,
                other.display(),
                dir.display()
            );
        }
    }
    if let Some(i) = seen.iter().position(Option::is_none) {
        bail!("shard {i}/{count} is missing");
    }
    let total = identity.checkpoints.len() * identity.episodes;
    let mut all: Vec<EvalRecord> = files.into_iter().flat_map(|(_, r, _)| r).collect();
    all.sort_by_key(|r| r.index);
    if all.len() != total || all.iter().enumerate().any(|(g, r)| r.index != g as u64) {
        bail!(
            "the shards hold {} of the eval's {total} episodes; finish them (cgp eval --resume) first",
            all.len()
        );
    }
    let file = EvalFile {
        identity,
        shard: Shard::ALL,
    };
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    if out.join(EVAL_JSON).exists() {
        bail!("{} already holds an eval", out.display());
    }
    write_json_atomic(&out.join(EVAL_JSON), &file)?;
    let (mut lines, _): (JsonLines, Vec<EvalRecord>) = JsonLines::open(&out.join(EPISODES_JSONL))?;
    for r in &all {
        lines.append(r)?;
    }
    let summary = summarize(&file, &all, total);
    write_json_atomic(&out.join(SUMMARY_JSON), &summary)?;
    Ok(summary)
}
