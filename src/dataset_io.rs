//! Demo datasets of `cgp collect`: the schema for a task's robot and camera size, the
//! root attributes (task, robot, seeds, controller gains, rates, versions, configs), and
//! the conversion of recorded episodes into dataset episodes.
//!
//! Keys (diffusion_policy ReplayBuffer layout, axis 0 = policy step at 5 Hz):
//! `data/state` f32 [N, state_dim] (x_t), `data/target` f32 [N, action_dim] (a_t as applied),
//! `data/tactile` f32 [N, 748, 3] (DG-5F taxels, N) or u8 [N, 4, 72, 72, 3] (Digit360),
//! `data/agentview_image` and `data/wristview_image` u8 [N, H, W, 3], `data/time` f64 [N]
//! (s since the episode start), `data/object_state` f32 [N, D_obj] (the task's object
//! features, their layout in the root attribute `object_state_layout`),
//! `data/contact_force_n` f32 [N, K] (where the robot's contact force went, N: its columns
//! in `contact_force_layout`, `cgp_env::tactile::account`); `meta/episode_ends` i64 [E], `meta/episode_seed` u64 [E],
//! `meta/attempt_index` i64 [E].

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, bail};
use cgp_data::{ArrayData, ArraySpec, DType, Dataset, DatasetSchema, DatasetWriter, Episode};
use cgp_env::observation::{CAMERAS, CameraConfig};
use cgp_tasks::{EpisodeRecord, TactileColumn, TaskEnv};
use serde_json::{Value, json};

/// Everything that identifies a collection: what goes in the root attributes.
#[derive(Debug, Clone)]
pub struct CollectMeta {
    /// Task name.
    pub task: String,
    /// Base seed.
    pub seed: u64,
    /// Camera size.
    pub camera: CameraConfig,
    /// The dataset schema.
    pub schema: DatasetSchema,
    /// The root attributes.
    pub attrs: Value,
    /// Policy steps each demo runs on after its success ([`DEMO_TAIL_ATTR`]).
    pub demo_tail_steps: usize,
}

impl CollectMeta {
    /// The metadata of a collection of `env`'s task.
    pub fn new(env: &TaskEnv, seed: u64, camera: CameraConfig) -> Self {
        let spec = env.spec();
        let robot = env.env().robot().spec();
        let control = env.env().controller().config();
        let image = [camera.height, camera.width, 3];
        let object = env.task().object_state_layout();
        let account = cgp_env::tactile::account::layout_for(robot.tactile_kind);
        let reference = cgp_env::rotation::wxyz(&env.env().robot().ee_reference);
        let tactile = match robot.tactile_kind {
            cgp_env::robot::TactileKind::TaxelArray => DType::F32,
            cgp_env::robot::TactileKind::Digit360 => DType::U8,
        };
        let mut data = vec![
            ArraySpec::new(cgp_data::STATE, DType::F32, &[robot.state_layout().dim()])
                .with_chunk_steps(512),
            ArraySpec::new(cgp_data::TARGET, DType::F32, &[robot.target_layout().dim()])
                .with_chunk_steps(512),
            ArraySpec::new(cgp_data::TIME, DType::F64, &[]).with_chunk_steps(512),
            ArraySpec::new(cgp_data::OBJECT_STATE, DType::F32, &[object.dim()])
                .with_chunk_steps(512),
            ArraySpec::new(cgp_data::TACTILE, tactile, robot.tactile_shape).with_chunk_steps(32),
            ArraySpec::new(cgp_data::CONTACT_FORCE, DType::F32, &[account.dim()])
                .with_chunk_steps(512),
        ];
        for name in CAMERAS {
            data.push(
                ArraySpec::new(&cgp_data::camera_key(name), DType::U8, &image).with_chunk_steps(16),
            );
        }
        let schema = DatasetSchema {
            data,
            meta: vec![
                ArraySpec::new(cgp_data::EPISODE_SEED, DType::U64, &[]),
                ArraySpec::new(cgp_data::ATTEMPT_INDEX, DType::I64, &[]),
            ],
        };
        let mut attrs = json!({
            "task": spec.name,
            "robot": robot.name,
            "seed": seed,
            "episode_seed_rule": "episode_seed(seed, attempt_index) (cgp_tasks::seeding)",
            "task_spec": spec,
            "task_config": env.task().config(),
            "control": control,
            "rates": {
                "physics_hz": 1.0 / control.timestep_secs,
                "policy_hz": control.policy_hz,
                "physics_steps_per_policy_step": control.steps_per_policy(),
            },
            "camera": { "height": camera.height, "width": camera.width, "names": CAMERAS },
            "state_layout": layout_json(&robot.state_layout()),
            "target_layout": layout_json(&robot.target_layout()),
            "state_quat_reference_wxyz": reference,
            "state_quat_rule": "ee_quat takes the sign with ee_quat . state_quat_reference_wxyz >= 0 (the end effector at home)",
            "cgp_version": env!("CARGO_PKG_VERSION"),
            "mujoco_version": cgp_env::MUJOCO_VERSION,
        });
        attrs[cgp_data::OBJECT_STATE_LAYOUT_ATTR] = layout_json(&object);
        attrs[cgp_data::CONTACT_FORCE_LAYOUT_ATTR] = layout_json(&account);
        Self {
            task: spec.name.to_owned(),
            seed,
            camera,
            schema,
            attrs,
            demo_tail_steps: 0,
        }
    }

    /// The same collection with a tail of `steps` policy steps after each success.
    #[must_use]
    pub fn with_tail(mut self, steps: usize) -> Self {
        self.attrs[DEMO_TAIL_ATTR] = json!(steps);
        self.demo_tail_steps = steps;
        self
    }
}

fn layout_json(layout: &cgp_env::spaces::Layout) -> Value {
    Value::Array(
        layout
            .fields()
            .iter()
            .map(|f| json!({ "name": f.name, "start": f.range.start, "end": f.range.end }))
            .collect(),
    )
}

/// The root attribute that holds how many policy steps each demo runs on after its
/// success (`cgp collect --tail-secs`; absent in datasets from before it: 0).
pub const DEMO_TAIL_ATTR: &str = "demo_tail_steps";

/// The root attribute that holds the [`CollectReport`].
pub const COLLECTION_ATTR: &str = "collection";

/// Attempt statistics of a collection (over the attempts up to the last commit). It is
/// rewritten after every committed demo, so a resumed collection continues the counts of
/// the processes before it (only the failures judged between a demo's commit and its
/// report, a window of one file write, are lost to a kill).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CollectReport {
    /// Attempts run from the start of the collection (all processes), up to and
    /// including the one that gave the last demo.
    pub attempts: u64,
    /// Successful attempts, i.e. demos.
    pub successes: u64,
    /// Failure kinds of the attempts judged up to the last demo (sorted by kind).
    pub failure_kinds: BTreeMap<String, u64>,
}

impl CollectReport {
    /// successes / attempts.
    pub fn success_rate(&self) -> f64 {
        if self.attempts == 0 {
            0.0
        } else {
            self.successes as f64 / self.attempts as f64
        }
    }
}

/// Where a collection's episodes go.
#[derive(Debug)]
pub struct Sink {
    writer: DatasetWriter,
    next_attempt: u64,
    report: Option<CollectReport>,
}

impl Sink {
    /// Creates a new dataset at `path` (refused if it exists).
    ///
    /// # Errors
    /// An existing or unwritable path, named.
    pub fn create(path: &Path, meta: &CollectMeta) -> anyhow::Result<Self> {
        if path.exists() {
            bail!(
                "{} already exists; pass --resume to continue that collection, or choose another --out",
                path.display()
            );
        }
        let writer = DatasetWriter::create(path, meta.schema.clone(), meta.attrs.clone())
            .with_context(|| format!("creating dataset {}", path.display()))?;
        Ok(Self {
            writer,
            next_attempt: 0,
            report: None,
        })
    }

    /// Reopens `path` to continue its collection, which must have the same task, seed,
    /// camera size and schema. A missing or empty `path` starts a fresh collection, so a
    /// requeued job can always pass `--resume`.
    ///
    /// The writer opens first: it rolls back the rows a killed run appended past the
    /// committed `episode_ends`, which a reader refuses as corrupt.
    ///
    /// # Errors
    /// A corrupt or mismatching dataset, or a non-empty folder that is not one, named.
    pub fn resume(path: &Path, meta: &CollectMeta) -> anyhow::Result<Self> {
        let empty = std::fs::read_dir(path).map(|mut d| d.next().is_none());
        match empty {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Self::create(path, meta),
            Ok(true) => {
                std::fs::remove_dir(path)
                    .with_context(|| format!("--resume: replacing the empty {}", path.display()))?;
                return Self::create(path, meta);
            }
            _ => {}
        }
        let writer = DatasetWriter::resume(path, &meta.schema);
        let existing = Dataset::open(path);
        if let Ok(existing) = &existing {
            let attrs = existing.attrs();
            for key in ["task", "seed", "camera", "robot"] {
                let (found, want) = (attrs.get(key), meta.attrs.get(key));
                if found != want {
                    bail!(
                        "--resume: {} was collected with {key} = {}, this run has {key} = {}",
                        path.display(),
                        found.map_or("nothing".to_owned(), ToString::to_string),
                        want.map_or("nothing".to_owned(), ToString::to_string)
                    );
                }
            }
        }
        let writer = writer.with_context(|| format!("--resume: reopening {}", path.display()))?;
        let existing = existing.with_context(|| format!("--resume: opening {}", path.display()))?;
        let attempts = existing.read_meta(cgp_data::ATTEMPT_INDEX)?;
        let next_attempt = attempts
            .as_i64()
            .and_then(|a| a.last().copied())
            .map_or(0, |a| a.unsigned_abs() + 1);
        let report: Option<CollectReport> = existing
            .attrs()
            .get(COLLECTION_ATTR)
            .and_then(|v| serde_json::from_value(v.clone()).ok());
        // A run that ended (it gave up at --max-attempts) stored the failed attempts after
        // its last demo in its report: those attempts are not run again (each would fail
        // the same way, from the same seed), so their failures are not counted twice.
        let next_attempt = match &report {
            Some(r) if r.successes == existing.num_episodes() as u64 => {
                next_attempt.max(r.attempts)
            }
            _ => next_attempt,
        };
        Ok(Self {
            writer,
            next_attempt,
            report,
        })
    }

    /// Committed episodes.
    pub fn num_episodes(&self) -> usize {
        self.writer.num_episodes()
    }

    /// The statistics of the committed demos: the stored report, brought up to the
    /// committed episodes and attempts (its failure counts are kept).
    pub fn committed_report(&self) -> CollectReport {
        let mut report = self.report.clone().unwrap_or_default();
        report.successes = self.num_episodes() as u64;
        report.attempts = self.next_attempt;
        report
    }

    /// Whether the stored report already describes the committed demos.
    pub fn report_is_current(&self) -> bool {
        self.report.as_ref() == Some(&self.committed_report())
    }

    /// The first attempt index this process must run.
    pub fn next_attempt(&self) -> u64 {
        self.next_attempt
    }

    /// Appends one successful attempt atomically.
    ///
    /// # Errors
    /// A record that does not fit the schema, or an I/O failure.
    pub fn append(&mut self, attempt: u64, record: &EpisodeRecord) -> anyhow::Result<()> {
        let episode = to_episode(attempt, record)?;
        self.writer.append_episode(&episode).with_context(|| {
            format!(
                "appending attempt {attempt} to {}",
                self.writer.path().display()
            )
        })?;
        self.next_attempt = attempt + 1;
        Ok(())
    }

    /// Records the collection statistics in the root attributes.
    ///
    /// # Errors
    /// An I/O failure.
    pub fn finish(&mut self, report: &CollectReport) -> anyhow::Result<()> {
        self.writer
            .update_attrs(COLLECTION_ATTR, serde_json::to_value(report)?)
            .with_context(|| format!("writing attributes of {}", self.writer.path().display()))?;
        self.report = Some(report.clone());
        Ok(())
    }
}

/// A recorded episode as a dataset episode.
///
/// # Errors
/// A record without sensor data.
pub fn to_episode(attempt: u64, record: &EpisodeRecord) -> anyhow::Result<Episode> {
    let Some(tactile) = &record.tactile else {
        bail!("attempt {attempt} was recorded without sensors");
    };
    let tactile = match tactile {
        TactileColumn::Array(v) => ArrayData::F32(v.clone()),
        TactileColumn::Images(v) => ArrayData::U8(v.clone()),
    };
    let t0 = record.time_secs.first().copied().unwrap_or(0.0);
    let mut episode = Episode::new(record.steps)
        .with_data(cgp_data::STATE, ArrayData::F32(record.state.clone()))
        .with_data(cgp_data::TARGET, ArrayData::F32(record.target.clone()))
        .with_data(
            cgp_data::OBJECT_STATE,
            ArrayData::F32(record.object_state.clone()),
        )
        .with_data(
            cgp_data::TIME,
            ArrayData::F64(record.time_secs.iter().map(|t| t - t0).collect()),
        )
        .with_data(cgp_data::TACTILE, tactile)
        .with_data(
            cgp_data::CONTACT_FORCE,
            ArrayData::F32(record.contact_force_n.clone()),
        )
        .with_meta(
            cgp_data::EPISODE_SEED,
            ArrayData::U64(vec![record.episode_seed]),
        )
        .with_meta(
            cgp_data::ATTEMPT_INDEX,
            ArrayData::I64(vec![i64::try_from(attempt)?]),
        );
    for (name, images) in CAMERAS.iter().zip(&record.images) {
        episode = episode.with_data(&cgp_data::camera_key(name), ArrayData::U8(images.clone()));
    }
    Ok(episode)
}
