//! Running an eval: the output folder (fresh or resumed), the policy thread's planners,
//! and the pool that drives the workers and commits their episodes in job order.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context, bail};
use cgp_env::observation::CameraConfig;
use cgp_policy::policy::{Decode, PlanOptions, PlanSeed};

use super::record::{
    EPISODES_JSONL, EVAL_JSON, EpisodeTiming, EvalFile, EvalRecord, JsonLines, SUMMARY_JSON,
    TIMING_JSON, TIMINGS_JSONL, read_json, summarize, write_json_atomic,
};
use super::rollout::{self, ReplyRow, Request};
use super::{
    EpisodeOutcome, Finished, LoadPlanner, Observer, Planner, Prepared, Setup, Throughput,
    ensure_same,
};
use crate::pool::{self, Flow};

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
        ensure_same(&found, file, || {
            format!("--resume: {} holds another eval", out.display())
        })?;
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

/// The policy thread's state: one planner per checkpoint, loaded on first use and dropped
/// once its episodes are in.
struct Policies<'a, 'l> {
    load: &'a mut LoadPlanner<'l>,
    loaded: BTreeMap<usize, Box<dyn Planner>>,
    remaining: BTreeMap<usize, usize>,
    throughput: &'a mut Throughput,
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
        // a policy without cameras still gets them rendered (videos, recordings), at the
        // default size
        camera: match prepared.run.data.image_size {
            [height, width] if height > 0 && width > 0 => CameraConfig { height, width },
            _ => CameraConfig::default(),
        },
        envs_per_worker: prepared.config.envs_per_worker,
        episodes: prepared.config.episodes,
        seed: prepared.file.identity.seed,
        demo_seeds: prepared.file.identity.demo_seeds.clone(),
        noise_draws: prepared.file.identity.noise_draws,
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
        let device = crate::provenance::device_label(&prepared.config.device);
        write_json_atomic(
            &out.join(crate::provenance::PROVENANCE_JSON),
            &crate::provenance::Provenance::now(&device),
        )?;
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
