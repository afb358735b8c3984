//! What an evaluation writes, and how it is read back for `--resume` and `cgp merge`:
//!
//! ```text
//! OUT/eval.json        the evaluation's identity (run, method, task, checkpoints, seed,
//!                      episodes, shard, protocol); --resume and merge check it
//! OUT/episodes.jsonl   one EvalRecord per line, in episode order, appended atomically
//! OUT/timings.jsonl    one EpisodeTiming per line (wall-clock: not reproducible)
//! OUT/summary.json     Summary, a pure function of eval.json and episodes.jsonl
//! OUT/timing.json      throughput and where the time went (wall-clock)
//! ```
//!
//! **Atomic append.** A record is one `write` of a whole line to a file opened for
//! appending, then `fsync`. A kill can leave at most a torn last line, which reading drops
//! (and `--resume` truncates away) before continuing: no episode is lost or duplicated.
//! Everything in `episodes.jsonl` and `summary.json` is deterministic (sim time, not wall
//! time), so two runs of the same eval, for any worker count or shard split, write the
//! same bytes; wall-clock figures go to the two timing files.

use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use serde::{Deserialize, Serialize};

use super::metrics::{EpisodeMetrics, GroundingSummary};

/// File names in an eval folder.
pub const EVAL_JSON: &str = "eval.json";
/// The episode records.
pub const EPISODES_JSONL: &str = "episodes.jsonl";
/// Per-episode wall-clock timings.
pub const TIMINGS_JSONL: &str = "timings.jsonl";
/// The summary.
pub const SUMMARY_JSON: &str = "summary.json";
/// Throughput.
pub const TIMING_JSON: &str = "timing.json";

/// Which part of the episode list a process runs: episode job `g` belongs to shard
/// `g mod count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// This shard, `0..count`.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl Shard {
    /// The whole eval.
    pub const ALL: Self = Self { index: 0, count: 1 };

    /// Parses `i/n`.
    ///
    /// # Errors
    /// A malformed value, or `i` not in `0..n`.
    pub fn parse(text: &str) -> anyhow::Result<Self> {
        let (i, n) = text
            .split_once('/')
            .with_context(|| format!("--shard {text:?}: expected i/n, e.g. 0/4"))?;
        let (index, count): (usize, usize) = (
            i.trim()
                .parse()
                .with_context(|| format!("--shard {text:?}: {i:?} is not a number"))?,
            n.trim()
                .parse()
                .with_context(|| format!("--shard {text:?}: {n:?} is not a number"))?,
        );
        if count == 0 || index >= count {
            bail!("--shard {text}: the shard index must be in 0..{count} (and n at least 1)");
        }
        Ok(Self { index, count })
    }

    /// Whether job `g` is this shard's.
    pub fn owns(self, g: u64) -> bool {
        g % self.count as u64 == self.index as u64
    }
}

/// One checkpoint of the eval.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct CheckpointId {
    /// Its folder name, e.g. `step_000001500`.
    pub name: String,
    /// Training step.
    pub step: u64,
}

/// The timing protocol of the closed loop.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Protocol {
    /// Policy (replanning and target) rate, Hz.
    pub policy_hz: f64,
    /// Prediction horizon T.
    pub horizon: usize,
    /// Observation horizon T_o.
    pub n_obs_steps: usize,
    /// Executed targets per plan T_a.
    pub n_action_steps: usize,
    /// DDIM steps per plan.
    pub ddim_steps: usize,
    /// Camera `[height, width]`.
    pub image_size: [usize; 2],
    /// The task's time limit, s.
    pub episode_secs: f64,
}

/// What an eval is: two evals with the same identity produce the same episodes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalIdentity {
    /// The run folder, as given.
    pub run: String,
    /// The method.
    pub method: String,
    /// The method's report name for what the policy saw
    /// ([`cgp_policy::methods::Method::label`]: DP-VM with cameras, DP-S with the object
    /// state, …). Empty in evals written before it, which read as the method's name.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub label: String,
    /// The training profile's name.
    pub profile: String,
    /// The task.
    pub task: String,
    /// The checkpoints, in job order (each gets `episodes` episodes).
    pub checkpoints: Vec<CheckpointId>,
    /// Episodes per checkpoint.
    pub episodes: usize,
    /// The base seed (episode i runs from `eval_episode_seed(seed, i)`).
    pub seed: u64,
    /// For an eval from training starts (`--from-demos`), episode i's seed: the run's i-th
    /// training episode's. Empty (and absent from the file) for held-out starts.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub demo_seeds: Vec<u64>,
    /// Rollouts per training start, each with its own noise seed: episode i is draw
    /// i mod `noise_draws` of its start. 1 (and absent from the file) otherwise.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub noise_draws: usize,
    /// The closed-loop protocol.
    pub protocol: Protocol,
}

impl EvalIdentity {
    /// The report name: [`EvalIdentity::label`], or the method's name for an older eval.
    pub fn row_name(&self) -> &str {
        if self.label.is_empty() {
            &self.method
        } else {
            &self.label
        }
    }

    /// Whether the episodes start from the run's training demos, not held-out seeds.
    pub fn from_training_demos(&self) -> bool {
        !self.demo_seeds.is_empty()
    }

    /// Episode `i`'s seed (the same for every checkpoint).
    pub fn episode_seed(&self, i: u64) -> u64 {
        super::start_seed(self.seed, &self.demo_seeds, i)
    }

    /// Episode `i`'s noise draw: which rollout from its start it is.
    pub fn noise_draw(&self, i: u64) -> u64 {
        i % self.noise_draws.max(1) as u64
    }
}

#[allow(clippy::trivially_copy_pass_by_ref)] // serde's skip_serializing_if signature
fn is_zero(n: &u64) -> bool {
    *n == 0
}

fn one() -> usize {
    1
}

#[allow(clippy::trivially_copy_pass_by_ref)] // serde's skip_serializing_if signature
fn is_one(n: &usize) -> bool {
    *n == 1
}

/// `eval.json`: the identity and the shard.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalFile {
    /// What is evaluated.
    pub identity: EvalIdentity,
    /// Which part this folder holds.
    pub shard: Shard,
}

/// How an episode failed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FailureRecord {
    /// The kind: the task's own (e.g. `toppled`), `timeout`, `sim-diverged`, `policy-nan`
    /// or `policy-invalid-target`.
    pub kind: String,
    /// The details, with measured values.
    pub detail: String,
}

/// One line of `episodes.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalRecord {
    /// The job index g = checkpoint · episodes + episode.
    pub index: u64,
    /// The checkpoint's folder name.
    pub checkpoint: String,
    /// The episode within its checkpoint (its seed's index).
    pub episode: u64,
    /// The episode seed.
    pub seed: u64,
    /// Which rollout from this start (its noise seed's draw, [`EvalIdentity::noise_draws`]);
    /// 0, and absent from the line, when each start is rolled out once.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub noise_draw: u64,
    /// Whether the task's success rule held.
    pub success: bool,
    /// Why not.
    pub failure: Option<FailureRecord>,
    /// Policy steps taken.
    pub steps: usize,
    /// Simulated time, s.
    pub sim_secs: f64,
    /// Replannings.
    pub replans: usize,
    /// Executed rows whose predicted quaternion was degenerate and was repaired from a
    /// neighbouring row (CGP; [`cgp_policy::policy::Plan::repaired_quaternions`]).
    #[serde(default)]
    pub repaired_quaternions: usize,
    /// The task's own measurements at the end (peak egg force, cleared fraction, tilt, …).
    pub task_metrics: serde_json::Value,
    /// Contact-grounding metrics.
    pub grounding: EpisodeMetrics,
}

/// One line of `timings.jsonl`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct EpisodeTiming {
    /// The job index.
    pub index: u64,
    /// Wall time of the policy per replanning (its share of each batched call), s.
    pub inference_secs_per_replan: Vec<f64>,
    /// Physics and controller, s.
    pub physics_secs: f64,
    /// Camera rendering, s.
    pub render_secs: f64,
    /// Tactile synthesis, s.
    pub tactile_secs: f64,
    /// Building the recording trace, s.
    pub trace_secs: f64,
}

/// An append-only JSON-lines file.
#[derive(Debug)]
pub struct JsonLines {
    file: File,
    path: PathBuf,
}

impl JsonLines {
    /// Opens `path` for appending, after dropping a torn last line (a line without its
    /// newline). Returns the file and the complete lines already in it.
    ///
    /// # Errors
    /// I/O errors, or a complete line that does not parse (naming the file and line).
    pub fn open<T: serde::de::DeserializeOwned>(path: &Path) -> anyhow::Result<(Self, Vec<T>)> {
        let (rows, good_len) = read_lines(path)?;
        let file = OpenOptions::new()
            .create(true)
            .append(true)
            .read(true)
            .open(path)
            .with_context(|| format!("opening {}", path.display()))?;
        if file.metadata()?.len() != good_len {
            file.set_len(good_len)
                .with_context(|| format!("truncating the torn last line of {}", path.display()))?;
        }
        let mut file = file;
        file.seek(SeekFrom::End(0))?;
        Ok((
            Self {
                file,
                path: path.to_owned(),
            },
            rows,
        ))
    }

    /// Appends one value as one line, with one write, and syncs.
    ///
    /// # Errors
    /// Serialisation or I/O errors, naming the file.
    pub fn append<T: Serialize>(&mut self, value: &T) -> anyhow::Result<()> {
        let mut line = serde_json::to_string(value)?;
        line.push('\n');
        self.file
            .write_all(line.as_bytes())
            .and_then(|()| self.file.sync_data())
            .with_context(|| format!("appending to {}", self.path.display()))
    }
}

/// The complete lines of a JSON-lines file (none if it does not exist) and the byte length
/// they take; a torn last line is left out.
///
/// # Errors
/// I/O errors, or a complete line that does not parse.
pub fn read_lines<T: serde::de::DeserializeOwned>(path: &Path) -> anyhow::Result<(Vec<T>, u64)> {
    let file = match File::open(path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok((Vec::new(), 0)),
        Err(e) => return Err(e).with_context(|| format!("reading {}", path.display())),
    };
    let mut reader = BufReader::new(file);
    let (mut rows, mut len, mut line) = (Vec::new(), 0u64, String::new());
    for number in 1.. {
        line.clear();
        let n = reader
            .read_line(&mut line)
            .with_context(|| format!("reading {}", path.display()))?;
        if n == 0 || !line.ends_with('\n') {
            break;
        }
        rows.push(
            serde_json::from_str(line.trim_end())
                .with_context(|| format!("{} line {number} is not a record", path.display()))?,
        );
        len += n as u64;
    }
    Ok((rows, len))
}

/// Success counts of a set of episodes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rate {
    /// Episodes.
    pub episodes: u64,
    /// Successes.
    pub successes: u64,
    /// successes / episodes.
    pub rate: f64,
    /// The 95 % Wilson score interval.
    pub ci95: [f64; 2],
}

impl Rate {
    fn of<'a>(records: impl Iterator<Item = &'a EvalRecord>) -> Self {
        let (mut n, mut k) = (0u64, 0u64);
        for r in records {
            n += 1;
            k += u64::from(r.success);
        }
        let (lo, hi) = crate::stats::wilson_interval(k, n, crate::stats::Z_95);
        Self {
            episodes: n,
            successes: k,
            rate: if n == 0 { 0.0 } else { k as f64 / n as f64 },
            ci95: [lo, hi],
        }
    }
}

/// One checkpoint's rate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointRate {
    /// The checkpoint.
    pub checkpoint: String,
    /// Its episodes.
    #[serde(flatten)]
    pub rate: Rate,
}

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// What was evaluated.
    pub eval: EvalIdentity,
    /// The shard, when this folder holds one part of the eval.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub shard: Option<Shard>,
    /// Whether every episode of the eval (or shard) is in.
    pub complete: bool,
    /// All episodes together.
    pub success: Rate,
    /// The paper's protocol: the mean of the per-checkpoint rates.
    pub mean_over_checkpoints: f64,
    /// Each checkpoint's own rate.
    pub per_checkpoint: Vec<CheckpointRate>,
    /// Failed episodes by kind (sorted).
    pub failures: std::collections::BTreeMap<String, u64>,
    /// Contact-grounding metrics over all episodes.
    pub grounding: GroundingSummary,
    /// Mean of each numeric (or boolean, as a fraction) task metric over the episodes.
    pub task_metrics: std::collections::BTreeMap<String, f64>,
    /// Degenerate predicted quaternions repaired, over all episodes (0 is the norm; more
    /// says the denoiser averaged q and −q).
    #[serde(default)]
    pub repaired_quaternions: usize,
}

/// The summary of `records` (in job order) of the eval `file`; `expected` is the number
/// of episodes the eval or shard holds when complete.
pub fn summarize(file: &EvalFile, records: &[EvalRecord], expected: usize) -> Summary {
    let per_checkpoint: Vec<CheckpointRate> = file
        .identity
        .checkpoints
        .iter()
        .map(|c| CheckpointRate {
            checkpoint: c.name.clone(),
            rate: Rate::of(records.iter().filter(|r| r.checkpoint == c.name)),
        })
        .filter(|c| c.rate.episodes > 0)
        .collect();
    let mean_over_checkpoints = if per_checkpoint.is_empty() {
        0.0
    } else {
        per_checkpoint.iter().map(|c| c.rate.rate).sum::<f64>() / per_checkpoint.len() as f64
    };
    let mut failures = std::collections::BTreeMap::new();
    for r in records {
        if let Some(f) = &r.failure {
            *failures.entry(f.kind.clone()).or_insert(0) += 1;
        }
    }
    Summary {
        eval: file.identity.clone(),
        shard: (file.shard.count > 1).then_some(file.shard),
        complete: records.len() == expected,
        success: Rate::of(records.iter()),
        mean_over_checkpoints,
        per_checkpoint,
        failures,
        grounding: GroundingSummary::of(records.iter().map(|r| &r.grounding)),
        task_metrics: task_means(records),
        repaired_quaternions: records.iter().map(|r| r.repaired_quaternions).sum(),
    }
}

fn task_means(records: &[EvalRecord]) -> std::collections::BTreeMap<String, f64> {
    let mut sums: std::collections::BTreeMap<String, (f64, u64)> = Default::default();
    for r in records {
        let Some(map) = r.task_metrics.as_object() else {
            continue;
        };
        for (key, value) in map {
            let v = match value {
                serde_json::Value::Number(n) => n.as_f64(),
                serde_json::Value::Bool(b) => Some(f64::from(u8::from(*b))),
                _ => None,
            };
            if let Some(v) = v {
                let e = sums.entry(key.clone()).or_insert((0.0, 0));
                e.0 += v;
                e.1 += 1;
            }
        }
    }
    sums.into_iter()
        .map(|(k, (s, n))| (k, s / n as f64))
        .collect()
}

/// Writes `value` as pretty JSON to `path` atomically (temporary file, then rename).
///
/// # Errors
/// I/O errors, naming the file.
pub fn write_json_atomic<T: Serialize>(path: &Path, value: &T) -> anyhow::Result<()> {
    let tmp = path.with_extension("json.tmp");
    let mut text = serde_json::to_string_pretty(value)?;
    text.push('\n');
    std::fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))
}

/// Reads a JSON file, naming it in errors.
///
/// # Errors
/// A missing file or one that does not parse.
pub fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> anyhow::Result<T> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{} does not parse", path.display()))
}
