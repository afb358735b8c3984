//! The [`Task`] hook trait (dm_control style: hooks with no-op defaults, a separate
//! success predicate and failure reasons) and its static description [`TaskSpec`].
//!
//! A task owns its scene file, resolves the names it needs once ([`Task::bind`]),
//! randomises each episode from a seeded generator ([`Task::reset`]), may act between
//! physics steps (e.g. break the egg, clear dirt), and judges the episode with
//! [`Task::success`] and [`Task::failure`]. Everything runs through [`crate::TaskEnv`],
//! which steps the compliance controller at the physics rate and takes targets at the
//! policy rate (5 Hz).

use cgp_env::spaces::Layout;
use cgp_env::{RobotSim, RobotSimError, SimError};
use serde::Serialize;

use crate::demonstrator::Demonstrator;
use crate::seeding::TaskRng;

/// What a task is, for `cgp tasks` and the registry.
#[derive(Debug, Clone, Serialize)]
pub struct TaskSpec {
    /// Registry name, e.g. `box-flip`.
    pub name: &'static str,
    /// Registered robot name, e.g. `ur5e_dg5f`.
    pub robot: &'static str,
    /// Scene file, relative to `assets/scenes/`.
    pub scene_file: &'static str,
    /// Episode time limit, s.
    pub episode_secs: f64,
    /// The paper's demo count for this task.
    pub demo_episodes: usize,
    /// The success rule, in words.
    pub success_rule: &'static str,
    /// What is randomised at reset, in words.
    pub randomization: &'static str,
    /// Builds a fresh task instance.
    #[serde(skip)]
    pub make: fn() -> Box<dyn Task>,
}

/// Why an episode failed before (or at) its end.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Failure {
    /// A short machine-readable kind, e.g. `cracked`, `dropped`, `toppled`, `timeout`.
    pub kind: &'static str,
    /// The details, with the measured values.
    pub detail: String,
}

impl Failure {
    /// A failure of `kind` with `detail`.
    pub fn new(kind: &'static str, detail: impl Into<String>) -> Self {
        Self {
            kind,
            detail: detail.into(),
        }
    }
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.kind, self.detail)
    }
}

/// What can go wrong setting up or running a task.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TaskError {
    /// No task of that name.
    #[error("unknown task {name:?}; available tasks: {available}")]
    UnknownTask {
        /// The name asked for.
        name: String,
        /// The registered names, comma separated.
        available: String,
    },
    /// A task setting is out of range.
    #[error("bad task setting {field} = {value}: {reason}")]
    BadSetting {
        /// The setting's name, e.g. `egg.break_force_n`.
        field: &'static str,
        /// The rejected value.
        value: String,
        /// Why it is rejected.
        reason: String,
    },
    /// The scene or robot could not be built.
    #[error(transparent)]
    Robot(#[from] RobotSimError),
    /// Loading or stepping failed (including divergence).
    #[error(transparent)]
    Sim(#[from] SimError),
    /// Sensor set-up or reading failed.
    #[error(transparent)]
    Sensor(#[from] cgp_env::observation::SensorError),
    /// A target could not be applied.
    #[error(transparent)]
    Target(#[from] cgp_env::control::TargetError),
    /// Randomisation could not find a valid initial state.
    #[error("task {task}: {reason}")]
    Reset {
        /// The task.
        task: &'static str,
        /// What failed.
        reason: String,
    },
}

/// A manipulation task: hooks around the physics with a success predicate.
///
/// Hooks default to no-ops. [`Task::success`] is evaluated after every policy step; the
/// episode ends with success as soon as it holds (hold-for-N-seconds rules keep their
/// own timers in [`Task::after_policy_step`]), with failure when [`Task::failure`]
/// returns one, or at the time limit.
pub trait Task: Send {
    /// The task's static description.
    fn spec(&self) -> &'static TaskSpec;

    /// Resolves element names to ids in the freshly loaded scene (called once).
    ///
    /// # Errors
    /// [`TaskError`] naming a missing element.
    fn bind(&mut self, env: &RobotSim) -> Result<(), TaskError>;

    /// Randomises a new episode. The robot has just been reset to home; the task places
    /// the robot's initial state and its objects, and clears its own episode state.
    ///
    /// # Errors
    /// [`TaskError`] if no valid initial state can be made.
    fn reset(&mut self, env: &mut RobotSim, rng: &mut TaskRng) -> Result<(), TaskError>;

    /// Called before every physics step.
    fn before_physics_step(&mut self, _env: &mut RobotSim) {}

    /// Called after every physics step (contact-driven events such as breaking).
    fn after_physics_step(&mut self, _env: &mut RobotSim) {}

    /// Called after every policy step (timers for hold-for-N-seconds rules).
    fn after_policy_step(&mut self, _env: &RobotSim) {}

    /// Whether the episode has succeeded.
    fn success(&self, env: &RobotSim) -> bool;

    /// Why the episode has failed irrecoverably, if it has (checked every policy step).
    fn failure(&self, env: &RobotSim) -> Option<Failure>;

    /// Why the episode is not (yet) a success, for a timed-out episode's report.
    fn shortfall(&self, _env: &RobotSim) -> String {
        "the success rule did not hold".to_owned()
    }

    /// The task's settings, as saved in dataset attributes.
    fn config(&self) -> serde_json::Value {
        serde_json::Value::Null
    }

    /// The object features a policy may observe (diffusion_policy's `*_lowdim` object
    /// keys, LeRobot's `observation.environment_state`), as named fields with units in
    /// their names. They are physical and without aliases (one pose, one vector: no body
    /// quaternion of a symmetric object), and never hold a demonstrator's phase or timer.
    /// A task without objects returns an empty layout.
    fn object_state_layout(&self) -> Layout {
        Layout::new(&[])
    }

    /// The values of [`Task::object_state_layout`] now, in its order and of its width.
    fn object_state(&self, _env: &RobotSim) -> Vec<f64> {
        Vec::new()
    }

    /// Task-specific measurements for reports, e.g. peak egg force, dirt cleared.
    fn metrics(&self, _env: &RobotSim) -> serde_json::Value {
        serde_json::Value::Null
    }

    /// A scripted demonstrator for the episode just reset. It may read privileged
    /// simulator state; it acts only through controller targets a_t. `rng` varies the
    /// demonstration between episodes.
    fn demonstrator(&self, env: &RobotSim, rng: &mut TaskRng) -> Box<dyn Demonstrator>;
}
