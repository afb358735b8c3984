//! cgp-tasks: the manipulation tasks of cgp — the [`Task`] hook trait, the task
//! registry ([`TASKS`]), [`TaskEnv`] which steps a task at the policy rate (5 Hz) with the
//! compliance controller underneath, scripted [`Demonstrator`]s and demonstration
//! rollouts ([`rollout_demo`]).
//!
//! It depends on cgp-env only; policies never see this crate, so N tasks and M methods
//! cost N + M code. Every episode is seeded from (seed, episode index) ([`seeding`]).

pub mod box_flip;
pub mod contact_sites;
pub mod demonstrator;
pub mod dish_wipe;
pub mod egg;
pub mod env;
pub mod jar_open;
pub mod objects;
pub mod registry;
pub mod robot_init;
pub mod rollout;
pub mod seeding;
pub mod task;

pub use demonstrator::{Demonstrator, WaypointScript};
pub use env::{Status, TaskEnv, TaskEnvOptions};
pub use registry::{TASKS, task_names, task_spec};
pub use rollout::{EpisodeRecord, Outcome, TactileColumn, rollout_demo};
pub use seeding::{TaskRng, episode_seed, eval_episode_seed};
pub use task::{Failure, Task, TaskError, TaskSpec};
