//! Demonstration rollouts: run a task's scripted demonstrator for one episode and record
//! the (x_t, object state, u_t, images_t, a_t, t) columns that become a dataset episode,
//! and where the robot's contact force went at each step (the contact account).

use cgp_env::control::Target;
use cgp_env::observation::Tactile;
use serde::Serialize;

use crate::env::{Status, TaskEnv};
use crate::task::{Failure, TaskError};

/// How an episode ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Outcome {
    /// Whether the success rule held.
    pub success: bool,
    /// Why not, otherwise.
    pub failure: Option<Failure>,
    /// Policy steps taken.
    pub steps: usize,
    /// Simulated duration, s.
    pub duration_secs: f64,
    /// The task's measurements.
    pub metrics: serde_json::Value,
}

/// One tactile column: every step's u_t, concatenated.
#[derive(Debug, Clone, PartialEq)]
pub enum TactileColumn {
    /// Taxel forces, f32, `steps × 748 × 3`.
    Array(Vec<f32>),
    /// Digit360 images, u8, `steps × 4 × H × W × 3`.
    Images(Vec<u8>),
}

/// One recorded episode, column by column (row t is policy step t: the observation
/// before the step and the target applied at it).
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeRecord {
    /// The seed the episode was run from.
    pub episode_seed: u64,
    /// How it ended.
    pub outcome: Outcome,
    /// Steps recorded.
    pub steps: usize,
    /// x_t, f32, `steps × state_dim`.
    pub state: Vec<f32>,
    /// a_t as applied (hand clipped to range), f32, `steps × action_dim`: the demonstrator
    /// stepped `Target::from_action` of exactly these rows.
    pub target: Vec<f32>,
    /// Simulation time of each observation, s.
    pub time_secs: Vec<f64>,
    /// The task's object features, f32, `steps × object_state_layout().dim()`.
    pub object_state: Vec<f32>,
    /// u_t; `None` for a rollout without sensors.
    pub tactile: Option<TactileColumn>,
    /// Per camera (agent view, wrist view), `steps × H × W × 3` u8; empty without sensors.
    pub images: Vec<Vec<u8>>,
    /// Where the robot's contact force went at each observation, f32 N,
    /// `steps × TactileSensor::account_layout().dim()` (`cgp_env::tactile::account`);
    /// empty without sensors.
    pub contact_force_n: Vec<f32>,
}

/// Runs the demonstrator of `env`'s task for one episode seeded by `episode_seed`.
/// With sensors, every step's observation is recorded; without, only x_t, a_t and t.
/// A diverging simulation ends the episode as a failure of kind `diverged`.
///
/// # Errors
/// [`TaskError`] when the episode cannot be reset or a sensor fails.
pub fn rollout_demo(
    env: &mut TaskEnv,
    episode_seed: u64,
    sensors: bool,
) -> Result<EpisodeRecord, TaskError> {
    rollout_demo_with_tail(env, episode_seed, sensors, 0)
}

/// [`rollout_demo`], and after a success `tail_steps` more policy steps of the
/// demonstrator, recorded like the others, whatever the task's status does meanwhile:
/// what the demonstrator does once the task is done (backing off, holding still).
/// A dataset that stops at the success step shows a policy nothing to do after it, so a
/// policy a few steps slower than its demo reaches states no demo covers (and, on
/// box-flip-allegro, comes back and knocks the box it has just stood up). The outcome is
/// the success step's: [`Outcome::steps`] counts up to it, [`EpisodeRecord::steps`]
/// the rows with the tail.
///
/// # Errors
/// As [`rollout_demo`].
pub fn rollout_demo_with_tail(
    env: &mut TaskEnv,
    episode_seed: u64,
    sensors: bool,
    tail_steps: usize,
) -> Result<EpisodeRecord, TaskError> {
    env.reset(episode_seed)?;
    let mut demo = env.demonstrator(episode_seed);
    let mut rec = EpisodeRecord {
        episode_seed,
        outcome: Outcome {
            success: false,
            failure: None,
            steps: 0,
            duration_secs: 0.0,
            metrics: serde_json::Value::Null,
        },
        steps: 0,
        state: Vec::new(),
        target: Vec::new(),
        time_secs: Vec::new(),
        object_state: Vec::new(),
        tactile: None,
        images: Vec::new(),
        contact_force_n: Vec::new(),
    };
    let mut ended: Option<Outcome> = None;
    loop {
        if ended.is_none() && *env.status() != Status::Running {
            ended = Some(outcome(env));
        }
        let diverged = matches!(env.status(), Status::Failed(f) if f.kind == "diverged");
        let done = match &ended {
            None => false,
            Some(o) if o.success => diverged || env.policy_steps() >= o.steps + tail_steps,
            Some(_) => true,
        };
        if done {
            break;
        }
        record_observation(env, &mut rec, sensors)?;
        // The stored row is what runs: the demonstrator's target, clipped to the hand's
        // ranges and rounded to the dataset's f32, is stepped from that f32 row exactly as
        // a policy's output is, so replaying the row reproduces the episode bit for bit.
        let mut target = demo.act(env.env(), env.policy_steps());
        target.clip_to(env.env().robot());
        let row: Vec<f32> = target.to_action().iter().map(|&v| v as f32).collect();
        let action: Vec<f64> = row.iter().map(|&v| f64::from(v)).collect();
        let stored = Target::from_action(env.env().target_layout(), &action)?;
        match env.step(stored) {
            Ok(_) | Err(TaskError::Sim(_)) => {}
            Err(e) => return Err(e),
        }
        rec.target.extend(row);
        rec.steps += 1;
    }
    rec.outcome = ended.unwrap_or_else(|| outcome(env));
    Ok(rec)
}

/// The outcome as the episode stands now.
fn outcome(env: &TaskEnv) -> Outcome {
    let (success, failure) = match env.status() {
        Status::Success => (true, None),
        Status::Failed(f) => (false, Some(f.clone())),
        Status::Running => (false, None),
    };
    Outcome {
        success,
        failure,
        steps: env.policy_steps(),
        duration_secs: env.elapsed_secs(),
        metrics: env.task().metrics(env.env()),
    }
}

fn record_observation(
    env: &mut TaskEnv,
    rec: &mut EpisodeRecord,
    sensors: bool,
) -> Result<(), TaskError> {
    if !sensors {
        rec.state
            .extend(env.env().state().iter().map(|&v| v as f32));
        let object = env.task().object_state(env.env());
        rec.object_state.extend(object.iter().map(|&v| v as f32));
        rec.time_secs.push(env.env().sim().time_secs());
        return Ok(());
    }
    let obs = env.observe()?;
    if let Some(s) = env.sensors() {
        let account = s.tactile.account(env.env().sim());
        rec.contact_force_n
            .extend(account.iter().map(|&v| v as f32));
    }
    rec.state.extend(obs.state.iter().map(|&v| v as f32));
    rec.object_state
        .extend(obs.object_state.iter().map(|&v| v as f32));
    rec.time_secs.push(obs.time_secs);
    match (obs.tactile, &mut rec.tactile) {
        (Tactile::Array(v), Some(TactileColumn::Array(col))) => col.extend(v),
        (Tactile::Images(v), Some(TactileColumn::Images(col))) => col.extend(v),
        (Tactile::Array(v), slot) => *slot = Some(TactileColumn::Array(v)),
        (Tactile::Images(v), slot) => *slot = Some(TactileColumn::Images(v)),
    }
    let per_camera = obs.camera.height * obs.camera.width * 3;
    let cameras = obs.images.len() / per_camera.max(1);
    rec.images.resize_with(cameras, Vec::new);
    for (c, column) in rec.images.iter_mut().enumerate() {
        column.extend_from_slice(&obs.images[c * per_camera..(c + 1) * per_camera]);
    }
    Ok(())
}
