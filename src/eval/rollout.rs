//! The closed loop inside one worker thread: the worker owns `envs_per_worker` task
//! environments (and their offscreen GL contexts), runs one episode in each at a time, and
//! at every replanning point sends the histories of all its environments that need a plan
//! to the policy thread in one request.
//!
//! An episode, at the paper's protocol: reset from its seed, observe o_0; then repeatedly
//! plan from O_t (T_o observations, the first repeated at the start) and execute the T_a
//! targets in order, one per policy period (5 Hz, the compliance controller at 500 Hz
//! underneath), observing after each, until the task succeeds, fails or times out.
//! After target j of a plan the worker compares the observation o_{t+j+1} with the plan's
//! prediction row j + 1 (see `cgp_policy::policy`) for the metrics.

use std::sync::mpsc::{self, Sender};
use std::time::Instant;

use cgp_env::control::Target;
use cgp_env::observation::{Observation, ObservationHistory, Tactile, TactileSensor};
use cgp_env::skeleton::HandSkeleton;
use cgp_env::spaces::Layout;
use cgp_policy::policy::{Decode, Plan, PlanSeed, PolicyError};
use cgp_tasks::{Status, TaskEnv, TaskEnvOptions, TaskError};

use super::metrics::{EpisodeAcc, Observed, array_contact, digit_contact};
use super::record::{EpisodeTiming, EvalRecord, FailureRecord};
use super::trace::{EpisodeTrace, TracePlan, TraceStep, p3};
use super::{EpisodeOutcome, Faults, Setup};
use crate::pool::{Job, Link};

/// One row of a plan request: a plan to make (unless the episode has ended) and observed
/// Digit360 frames to encode for the metrics.
pub(crate) struct RequestRow {
    /// Which checkpoint's policy.
    pub checkpoint: usize,
    /// O_t and the noise seed, when a plan is wanted.
    pub plan: Option<(ObservationHistory, PlanSeed)>,
    /// Frames to encode with the VAE.
    pub encode: Vec<Tactile>,
    /// Which predicted tactile to decode (every executed row for a recorded episode).
    pub decode: Decode,
}

/// The answer to one row.
pub(crate) struct ReplyRow {
    /// The plan, if one was asked for.
    pub plan: Option<Result<Plan, PolicyError>>,
    /// E(u) of each frame of `encode`.
    pub encoded: Vec<Vec<f32>>,
    /// Wall time spent on this row, s.
    pub secs: f64,
}

/// A worker's request: its rows and where to answer.
pub(crate) struct Request {
    /// The rows.
    pub rows: Vec<RequestRow>,
    /// The reply channel (one reply row per request row, in order).
    pub reply: Sender<anyhow::Result<Vec<ReplyRow>>>,
}

type WorkerLink<'a> = Link<'a, anyhow::Result<EpisodeOutcome>, Request>;

/// A Digit360 prediction waiting for the encoding of the frame it is compared with.
struct PendingDigit {
    latent: Vec<f32>,
    decoded: Vec<u8>,
    observed: Vec<u8>,
}

struct Episode {
    job: Job,
    checkpoint: usize,
    seed: u64,
    /// Which rollout from this start, and the seed its plans' noise is drawn from.
    noise_draw: u64,
    noise_seed: u64,
    history: ObservationHistory,
    replans: usize,
    repaired_quaternions: usize,
    acc: EpisodeAcc,
    pending: Vec<PendingDigit>,
    trace: Option<EpisodeTrace>,
    timing: EpisodeTiming,
    ended: Option<(bool, Option<FailureRecord>)>,
}

struct Slot {
    env: TaskEnv,
    episode: Option<Episode>,
}

/// The worker thread's body.
pub(crate) fn worker(setup: &Setup, link: &WorkerLink<'_>) {
    if let Err(e) = run_worker(setup, link) {
        // hand the error up with the next job, so the run stops with it
        if let Some(job) = link.next_job() {
            link.done(job, Err(e));
        }
    }
}

fn run_worker(setup: &Setup, link: &WorkerLink<'_>) -> anyhow::Result<()> {
    let options = TaskEnvOptions {
        camera: Some(setup.camera),
        control: None,
    };
    let mut slots = Vec::with_capacity(setup.envs_per_worker);
    for _ in 0..setup.envs_per_worker.max(1) {
        slots.push(Slot {
            env: TaskEnv::new(&setup.task, &options)?,
            episode: None,
        });
    }
    let mut skeleton: Option<HandSkeleton> = None;
    let mut more_jobs = true;
    loop {
        for slot in &mut slots {
            if slot.episode.is_none() && more_jobs {
                match link.next_job() {
                    Some(job) => match start(setup, &mut slot.env, job, &mut skeleton) {
                        Ok(ep) => slot.episode = Some(ep),
                        // the job's own result is the error, so the run stops with it
                        Err(e) => {
                            link.done(job, Err(e));
                            return Ok(());
                        }
                    },
                    None => more_jobs = false,
                }
            }
        }
        let mut rows = Vec::new();
        let mut asked = Vec::new();
        for (i, slot) in slots.iter_mut().enumerate() {
            let Some(ep) = &mut slot.episode else {
                continue;
            };
            let encode: Vec<Tactile> = ep
                .pending
                .iter()
                .map(|p| Tactile::Images(p.observed.clone()))
                .collect();
            let plan = ep.ended.is_none().then(|| {
                let seed = PlanSeed {
                    episode_seed: ep.noise_seed,
                    replan: ep.replans as u64,
                };
                (ep.history.clone(), seed)
            });
            rows.push(RequestRow {
                checkpoint: ep.checkpoint,
                plan,
                encode,
                decode: if ep.trace.is_some() {
                    Decode::Executed
                } else {
                    Decode::Last
                },
            });
            asked.push(i);
        }
        if rows.is_empty() {
            return Ok(());
        }
        let (tx, rx) = mpsc::channel();
        if !link.send(Request { rows, reply: tx }) {
            return Ok(());
        }
        let Ok(reply) = rx.recv() else { return Ok(()) };
        for (i, answer) in asked.into_iter().zip(reply?) {
            let slot = &mut slots[i];
            let Some(ep) = &mut slot.episode else {
                continue;
            };
            if answer.plan.is_some() {
                ep.timing.inference_secs_per_replan.push(answer.secs);
            }
            for (p, e) in ep.pending.drain(..).zip(&answer.encoded) {
                ep.acc
                    .predicted_digit(&p.latent, e, &p.decoded, &p.observed);
            }
            if let Some(plan) = answer.plan
                && let Err(e) = execute(setup, slot, plan, &mut skeleton)
            {
                if let Some(ep) = slot.episode.take() {
                    link.done(ep.job, Err(e));
                }
                return Ok(());
            }
            let finished = slot
                .episode
                .as_ref()
                .is_some_and(|ep| ep.ended.is_some() && ep.pending.is_empty());
            if finished && let Some(ep) = slot.episode.take() {
                let job = ep.job;
                if !link.done(job, Ok(finish(setup, &slot.env, ep))) {
                    return Ok(());
                }
            }
        }
    }
}

/// Resets the env for `job` and observes o_0.
fn start(
    setup: &Setup,
    env: &mut TaskEnv,
    job: Job,
    skeleton: &mut Option<HandSkeleton>,
) -> anyhow::Result<Episode> {
    let n = setup.episodes as u64;
    let (checkpoint, episode) = ((job.index / n) as usize, job.index % n);
    let seed = super::start_seed(setup.seed, &setup.demo_seeds, episode);
    let noise_draw = episode % setup.noise_draws.max(1) as u64;
    env.reset(seed)?;
    let recording = job.index < setup.record as u64;
    if recording && skeleton.is_none() {
        *skeleton = Some(HandSkeleton::new(env.env())?);
    }
    let trace = recording.then(|| EpisodeTrace {
        index: job.index,
        checkpoint: setup.checkpoints[checkpoint].clone(),
        robot: env.env().robot().spec().name,
        hand_joints: env.env().robot().spec().hand_joints,
        bones: skeleton
            .as_ref()
            .map(|s| s.bones().to_vec())
            .unwrap_or_default(),
        digit_background: match env.sensors().map(|s| &s.tactile) {
            Some(TactileSensor::Digit360(d)) => d.background().to_vec(),
            _ => Vec::new(),
        },
        steps: Vec::new(),
        plans: Vec::new(),
        success: false,
        failure: None,
    });
    let mut ep = Episode {
        job,
        checkpoint,
        seed,
        noise_draw,
        noise_seed: super::plan_noise_seed(seed, noise_draw),
        history: ObservationHistory::new(setup.n_obs_steps),
        replans: 0,
        repaired_quaternions: 0,
        acc: EpisodeAcc::default(),
        pending: Vec::new(),
        trace,
        timing: EpisodeTiming {
            index: job.index,
            ..EpisodeTiming::default()
        },
        ended: None,
    };
    let obs = observe(env, &mut ep, &setup.faults)?;
    record_step(env, &mut ep, &obs, skeleton.as_ref());
    ep.history.push(obs);
    Ok(ep)
}

fn observe(env: &mut TaskEnv, ep: &mut Episode, faults: &Faults) -> anyhow::Result<Observation> {
    let mut obs = env.observe()?;
    if let Some(s) = env.sensors() {
        let t = s.last_timing();
        ep.timing.render_secs += t.render_secs;
        ep.timing.tactile_secs += t.tactile_secs;
    }
    if faults.nan_observation == Some((ep.job.index, env.policy_steps())) {
        obs.state[0] = f64::NAN;
    }
    Ok(obs)
}

fn failure(kind: &str, detail: impl Into<String>) -> Option<FailureRecord> {
    Some(FailureRecord {
        kind: kind.to_owned(),
        detail: detail.into(),
    })
}

/// Executes a plan's targets until the next replanning point or the episode's end.
fn execute(
    setup: &Setup,
    slot: &mut Slot,
    plan: Result<Plan, PolicyError>,
    skeleton: &mut Option<HandSkeleton>,
) -> anyhow::Result<()> {
    let (env, Some(ep)) = (&mut slot.env, &mut slot.episode) else {
        return Ok(());
    };
    let plan = match plan {
        Ok(plan) => plan,
        Err(e @ PolicyError::NonFinite { .. }) => {
            ep.ended = Some((false, failure("policy-nan", e.to_string())));
            return Ok(());
        }
        Err(e) => return Err(anyhow::Error::from(e).context(format!("episode {}", ep.job.index))),
    };
    ep.replans += 1;
    ep.repaired_quaternions += plan.repaired_quaternions;
    let t0 = env.policy_steps();
    let layout = env.env().target_layout().clone();
    let state_layout = Layout::state(setup.n_hand);
    for (j, action) in plan.targets.iter().enumerate() {
        let target = match Target::from_action(&layout, action) {
            Ok(t) => t,
            Err(e) => {
                ep.ended = Some((
                    false,
                    failure("policy-invalid-target", format!("step {}: {e}", t0 + j)),
                ));
                break;
            }
        };
        if setup.faults.diverge == Some((ep.job.index, env.policy_steps())) {
            env.env_mut().sim_mut().data_mut().qvel_mut()[0] = f64::NAN;
        }
        let started = Instant::now();
        let stepped = env.step(target);
        ep.timing.physics_secs += started.elapsed().as_secs_f64();
        let applied = match stepped {
            Ok(applied) => applied.to_action(),
            Err(TaskError::Sim(e)) => {
                ep.ended = Some((false, failure("sim-diverged", e.to_string())));
                break;
            }
            Err(e) => return Err(e.into()),
        };
        if let Some(tr) = &mut ep.trace
            && let Some(last) = tr.steps.last_mut()
        {
            last.skeleton_target = skeleton.as_mut().and_then(|s| {
                Target::from_action(&layout, &applied)
                    .ok()
                    .and_then(|t| s.target_points(&t).ok())
                    .map(|p| p.iter().map(p3).collect())
            });
            last.applied = Some(applied.clone());
        }
        match env.status().clone() {
            Status::Running => {}
            Status::Success => {
                ep.ended = Some((true, None));
                break;
            }
            Status::Failed(f) => {
                ep.ended = Some((false, failure(f.kind, f.detail)));
                break;
            }
        }
        let obs = observe(env, ep, &setup.faults)?;
        compare(
            env,
            ep,
            &plan,
            j + 1,
            &obs,
            &applied,
            &state_layout,
            &layout,
        );
        record_step(env, ep, &obs, skeleton.as_ref());
        ep.history.push(obs);
    }
    if let Some(tr) = &mut ep.trace {
        tr.plans.push(TracePlan { step: t0, plan });
    }
    Ok(())
}

/// The metrics of observation o_{t+k} against plan row k and the target before it.
#[allow(clippy::too_many_arguments)]
fn compare(
    env: &TaskEnv,
    ep: &mut Episode,
    plan: &Plan,
    k: usize,
    obs: &Observation,
    applied: &[f64],
    state_layout: &Layout,
    target_layout: &Layout,
) {
    let contact = match (&obs.tactile, env.sensors().map(|s| &s.tactile)) {
        (Tactile::Array(u), _) => array_contact(u),
        (Tactile::Images(u), Some(TactileSensor::Digit360(d))) => digit_contact(u, d.background()),
        _ => false,
    };
    let Some(state) = state_layout.state_view(&obs.state) else {
        return;
    };
    let seen = Observed {
        k,
        state,
        tactile: &obs.tactile,
        contact,
    };
    if let Some(a) = target_layout.target_view(applied) {
        ep.acc.gap(a, &seen);
    }
    if let Some(row) = plan.predicted_states.get(k) {
        let x: Vec<f64> = row.iter().map(|&v| f64::from(v)).collect();
        if let Some(p) = state_layout.state_view(&x) {
            ep.acc.predicted_state(p, &seen);
        }
    }
    match &obs.tactile {
        Tactile::Array(u) => {
            if let Some(p) = plan.predicted_tactile.get(k).filter(|p| p.len() == u.len()) {
                ep.acc.predicted_array(p, u, k);
            }
        }
        Tactile::Images(u) => {
            // Digit360: both errors at k = T_a only (an encode and a decode per plan)
            if k == plan.targets.len()
                && let Some(latent) = plan.predicted_latents.get(k)
            {
                ep.pending.push(PendingDigit {
                    latent: latent.clone(),
                    decoded: plan.predicted_digit360.get(k).cloned().unwrap_or_default(),
                    observed: u.clone(),
                });
            }
        }
    }
}

fn record_step(
    env: &TaskEnv,
    ep: &mut Episode,
    obs: &Observation,
    skeleton: Option<&HandSkeleton>,
) {
    let Some(tr) = &mut ep.trace else { return };
    let started = Instant::now();
    let taxel_frames = match env.sensors().map(|s| &s.tactile) {
        Some(TactileSensor::Array(a)) => a
            .layout()
            .world_frames(env.env().sim())
            .iter()
            .map(|f| [p3(&f[0]), p3(&f[1]), p3(&f[2]), p3(&f[3])])
            .collect(),
        _ => Vec::new(),
    };
    tr.steps.push(TraceStep {
        step: env.policy_steps(),
        time_secs: obs.time_secs,
        images: obs.images.clone(),
        camera: obs.camera,
        tactile: obs.tactile.clone(),
        taxel_frames,
        state: obs.state.clone(),
        skeleton_actual: skeleton
            .map(|s| s.points(env.env().sim()).iter().map(p3).collect())
            .unwrap_or_default(),
        applied: None,
        skeleton_target: None,
    });
    ep.timing.trace_secs += started.elapsed().as_secs_f64();
}

fn finish(setup: &Setup, env: &TaskEnv, mut ep: Episode) -> EpisodeOutcome {
    let (success, failure) = ep.ended.take().unwrap_or((false, None));
    let n = setup.episodes as u64;
    if let Some(tr) = &mut ep.trace {
        tr.success = success;
        tr.failure = failure
            .as_ref()
            .map(|f| format!("{}: {}", f.kind, f.detail));
    }
    EpisodeOutcome {
        record: EvalRecord {
            index: ep.job.index,
            checkpoint: setup.checkpoints[ep.checkpoint].clone(),
            episode: ep.job.index % n,
            seed: ep.seed,
            noise_draw: ep.noise_draw,
            success,
            failure,
            steps: env.policy_steps(),
            sim_secs: env.elapsed_secs(),
            replans: ep.replans,
            repaired_quaternions: ep.repaired_quaternions,
            task_metrics: env.task().metrics(env.env()),
            grounding: ep.acc.finish(),
        },
        timing: ep.timing,
        trace: ep.trace,
    }
}
