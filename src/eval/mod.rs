//! Closed-loop evaluation of trained policies: the engine behind `cgp eval`. It uses the
//! tasks and the policy (the only floor that sees both) and no command-line, progress or
//! recording crate: the caller gets each episode through an [`Observer`].
//!
//! **Jobs.** With C checkpoints and N episodes each, job g = c · N + i is episode i of
//! checkpoint c, run from `eval_episode_seed(seed, i)` (the same N initial states for every
//! checkpoint; never a collection seed). `--shard i/n` keeps the jobs with g mod n = i.
//!
//! **Starts.** Those are held-out starts, the measure of a policy. [`Starts::TrainingDemos`]
//! instead runs episode i from the seed of the dataset's i-th *training* episode (the
//! validation episodes left out), like diffusion_policy's `n_train` rollouts: it tells
//! fitting from generalisation; `noise_draws` rolls each start out that many times, each
//! with its own noise seed ([`plan_noise_seed`]: the memorisation rung). Such an eval names its seeds in its identity
//! ([`record::EvalIdentity::demo_seeds`]), so it is never resumed, merged or compared as a
//! held-out one.
//!
//! **Threads.** W workers each own `envs_per_worker` environments ([`rollout`]); the
//! calling thread holds the policies (one per checkpoint, loaded when first needed) and
//! answers every waiting plan request with one `act_batch` call per checkpoint. A plan row
//! depends only on its history and its seed (episode seed, replanning index), so an
//! episode's outcome depends neither on W, nor on the batch, nor on the other episodes:
//! the records are committed in job order and are byte-identical for any W or sharding.
//! The rows of one `act_batch` are planned on `policy_threads` threads, each row alone, so
//! that setting changes nothing in the records either.

mod merge;
pub mod metrics;
pub mod record;
mod rollout;
mod run;
pub mod trace;

pub use merge::merge;
pub use run::{run, run_with};

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use burn::tensor::Device;
use cgp_env::observation::CameraConfig;
use cgp_env::robot::{TactileKind, robot_spec};
use cgp_policy::checkpoint::{Checkpoint, CheckpointMeta};
use cgp_policy::methods::Method;
use cgp_policy::methods::build::{RunConfig, TactileSpec};
use cgp_policy::policy::{PlanOptions, PlanSeed, Policy};
use cgp_policy::run_info::DatasetOrigin;
use cgp_policy::trained::{TrainedPolicy, policy_checkpoints, read_run_config};
use cgp_tasks::{eval_episode_seed, task_spec};
use serde::Serialize;

use record::{
    CheckpointId, EpisodeTiming, EvalFile, EvalIdentity, EvalRecord, Protocol, Shard, Summary,
};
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

/// Where the episodes start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Starts {
    /// Held-out seeds, never a collection seed (the measure of a policy).
    #[default]
    HeldOut,
    /// The seeds of the run's training episodes, the first `count` of them (`None`: all),
    /// each rolled out `noise_draws` times with as many noise seeds ([`plan_noise_seed`]).
    TrainingDemos {
        /// How many (`None`: every training episode).
        count: Option<usize>,
        /// Rollouts per start, each with its own noise seed (at least 1).
        noise_draws: usize,
    },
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
    /// Episodes per checkpoint (with [`Starts::TrainingDemos`], their count decides).
    pub episodes: usize,
    /// Where the episodes start.
    pub starts: Starts,
    /// Base seed (default: the run's collection seed, else 0).
    pub seed: Option<u64>,
    /// This process's part.
    pub shard: Shard,
    /// Worker threads.
    pub workers: usize,
    /// Environments per worker.
    pub envs_per_worker: usize,
    /// Threads that plan the rows of one `act_batch` (the rollout workers wait for their
    /// plans meanwhile). Any value gives the same plans.
    pub policy_threads: usize,
    /// Trace the first K jobs for a recording.
    pub record: usize,
    /// Executed rows per plan T_a, instead of the profile's (`None`: the profile's).
    pub action_steps: Option<usize>,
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
    /// Episode i's seed when the starts are training demos (empty: held out).
    demo_seeds: Vec<u64>,
    /// Rollouts per start (episode i is draw i mod this).
    noise_draws: usize,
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

impl Prepared {
    /// Loads checkpoint `c`'s trained policy.
    ///
    /// # Errors
    /// A checkpoint that does not load, named.
    pub fn load_policy(&self, c: usize) -> anyhow::Result<TrainedPolicy> {
        let method = Method::from_name(&self.file.identity.method)?;
        let mut policy = TrainedPolicy::load_checkpoint(
            &self.config.run_dir,
            &self.checkpoint_dirs[c],
            Some((method, &self.file.identity.profile)),
            &self.config.device,
        )?;
        policy.set_threads(self.config.policy_threads);
        policy.set_action_steps(self.file.identity.protocol.n_action_steps)?;
        Ok(policy)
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
pub fn prepare(mut config: EvalConfig) -> anyhow::Result<Prepared> {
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
    let demo_seeds = match config.starts {
        Starts::HeldOut => Vec::new(),
        Starts::TrainingDemos { count, noise_draws } => {
            if noise_draws == 0 {
                bail!("--noise-draws 0: each training start needs at least 1 rollout");
            }
            let seeds = training_seeds(&run, origin.as_ref(), &config.run_dir)?;
            let n = count.unwrap_or(seeds.len());
            if n == 0 || n > seeds.len() {
                bail!(
                    "--from-demos {n}: the run trained on {} episode(s) (1..={} can be rolled out)",
                    seeds.len(),
                    seeds.len()
                );
            }
            config.episodes = n * noise_draws;
            seeds[..n]
                .iter()
                .flat_map(|&s| std::iter::repeat_n(s, noise_draws))
                .collect()
        }
    };
    let noise_draws = match config.starts {
        Starts::HeldOut => 1,
        Starts::TrainingDemos { noise_draws, .. } => noise_draws,
    };
    if let Some(o) = origin.as_ref().filter(|_| demo_seeds.is_empty()) {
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
    let n_action_steps = match config.action_steps {
        Some(n) => {
            h.check_action_steps(n)
                .map_err(|reason| anyhow::anyhow!("--action-steps {reason}"))?;
            n
        }
        None => h.n_action_steps,
    };
    let spec = task_spec(&config.task)?;
    let identity = EvalIdentity {
        run: config.run_dir.display().to_string(),
        method: run.method.name().to_owned(),
        label: run.method.label(&run.profile.observation),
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
        demo_seeds,
        noise_draws,
        protocol: Protocol {
            policy_hz: (robot_spec(spec.robot)?.default_control)().policy_hz,
            horizon: h.horizon,
            n_obs_steps: h.n_obs_steps,
            n_action_steps,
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

/// The noise seed of the plans of an episode from `start_seed`, its `draw`-th rollout from
/// that start: draw 0 plans from the start seed itself (as every held-out episode does), so
/// one draw per start gives the records of an eval without draws.
pub(crate) fn plan_noise_seed(start_seed: u64, draw: u64) -> u64 {
    if draw == 0 {
        start_seed
    } else {
        cgp_policy::rng::derive_seed(start_seed, draw)
    }
}

/// Episode `i`'s seed: the i-th training demo's when `demo_seeds` is given, else the
/// held-out `eval_episode_seed(seed, i)`.
pub(crate) fn start_seed(seed: u64, demo_seeds: &[u64], i: u64) -> u64 {
    usize::try_from(i)
        .ok()
        .and_then(|i| demo_seeds.get(i))
        .copied()
        .unwrap_or_else(|| eval_episode_seed(seed, i))
}

/// The seeds of the run's training episodes in dataset order: the dataset's episode seeds
/// less the validation episodes of the run's seeded split.
fn training_seeds(
    run: &RunConfig,
    origin: Option<&DatasetOrigin>,
    run_dir: &Path,
) -> anyhow::Result<Vec<u64>> {
    let o = origin.with_context(|| {
        format!(
            "--from-demos: {} has no dataset.json, so its training episodes' seeds are unknown",
            run_dir.display()
        )
    })?;
    let t = &run.profile.train;
    let val = cgp_policy::train::val_mask(o.episode_seeds.len(), t.val_ratio, t.seed);
    Ok(o.episode_seeds
        .iter()
        .zip(val)
        .filter(|(_, v)| !v)
        .map(|(s, _)| *s)
        .collect())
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

/// `Ok` when `found` equals `want`; else the error `{what} ({first differing field})`,
/// e.g. `--resume: OUT holds another eval (episodes: 4 vs 8)`.
///
/// # Errors
/// The two differ (or do not serialise).
pub fn ensure_same<T: Serialize + PartialEq>(
    found: &T,
    want: &T,
    what: impl FnOnce() -> String,
) -> anyhow::Result<()> {
    if found == want {
        return Ok(());
    }
    let (a, b) = (serde_json::to_value(found)?, serde_json::to_value(want)?);
    bail!("{} ({})", what(), first_difference(&a, &b, ""))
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
