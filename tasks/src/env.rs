//! [`TaskEnv`]: one task's scene with its robot, controller and (optionally) sensors,
//! stepped at the policy rate with the task's hooks around every physics step.

use cgp_env::control::{ControlConfig, Target};
use cgp_env::observation::{CameraConfig, Observation, Sensors};
use cgp_env::robot::{assets_dir, robot_spec};
use cgp_env::{RobotSim, Sim};
use serde::Serialize;

use crate::registry::task_spec;
use crate::seeding::{Stream, TaskRng, stream_rng};
use crate::task::{Failure, Task, TaskError, TaskSpec};

/// How a [`TaskEnv`] is built.
#[derive(Debug, Clone, Default)]
pub struct TaskEnvOptions {
    /// Camera size; `None` builds no sensors (state-only rollouts, e.g. demonstrator tests).
    pub camera: Option<CameraConfig>,
    /// Controller settings; `None` uses the robot's defaults.
    pub control: Option<ControlConfig>,
}

/// Where an episode stands after a policy step.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum Status {
    /// Still going.
    Running,
    /// The success rule holds.
    Success,
    /// Failed (including timing out and divergence).
    Failed(Failure),
}

/// A task with its simulation.
pub struct TaskEnv {
    task: Box<dyn Task>,
    env: RobotSim,
    sensors: Option<Sensors>,
    policy_steps: usize,
    status: Status,
}

impl std::fmt::Debug for TaskEnv {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TaskEnv")
            .field("task", &self.task.spec().name)
            .field("policy_steps", &self.policy_steps)
            .field("status", &self.status)
            .finish_non_exhaustive()
    }
}

impl TaskEnv {
    /// Builds the registered task `name`.
    ///
    /// # Errors
    /// [`TaskError::UnknownTask`] listing the available tasks, or set-up errors naming
    /// the bad element or setting.
    pub fn new(name: &str, options: &TaskEnvOptions) -> Result<Self, TaskError> {
        let spec = task_spec(name)?;
        Self::with_task((spec.make)(), options)
    }

    /// Builds a given task instance (e.g. one with non-default settings).
    ///
    /// # Errors
    /// As [`TaskEnv::new`].
    pub fn with_task(mut task: Box<dyn Task>, options: &TaskEnvOptions) -> Result<Self, TaskError> {
        let spec = task.spec();
        let robot = robot_spec(spec.robot)
            .map_err(cgp_env::robot::RobotError::from)
            .map_err(cgp_env::RobotSimError::from)?;
        let control = options
            .control
            .clone()
            .unwrap_or_else(robot.default_control);
        let sim = Sim::from_file(assets_dir().join("scenes").join(spec.scene_file))?;
        let env = RobotSim::new(sim, robot, control)?;
        task.bind(&env)?;
        let sensors = options.camera.map(|c| Sensors::new(&env, c)).transpose()?;
        Ok(Self {
            task,
            env,
            sensors,
            policy_steps: 0,
            status: Status::Running,
        })
    }

    /// The task's description.
    pub fn spec(&self) -> &'static TaskSpec {
        self.task.spec()
    }

    /// The task.
    pub fn task(&self) -> &dyn Task {
        self.task.as_ref()
    }

    /// The simulation.
    pub fn env(&self) -> &RobotSim {
        &self.env
    }

    /// The simulation, mutably (tests construct states through it).
    pub fn env_mut(&mut self) -> &mut RobotSim {
        &mut self.env
    }

    /// The cameras and tactile sensor, if the env was built with a camera size.
    pub fn sensors(&self) -> Option<&Sensors> {
        self.sensors.as_ref()
    }

    /// Policy steps taken this episode.
    pub fn policy_steps(&self) -> usize {
        self.policy_steps
    }

    /// Where the episode stands.
    pub fn status(&self) -> &Status {
        &self.status
    }

    /// Starts episode `episode_seed`: resets the robot to home and lets the task
    /// randomise. The same seed gives the same initial state, bit for bit.
    ///
    /// # Errors
    /// [`TaskError`] if the task cannot make an initial state.
    pub fn reset(&mut self, episode_seed: u64) -> Result<(), TaskError> {
        self.env.reset_home();
        let mut rng = stream_rng(episode_seed, Stream::Reset);
        self.task.reset(&mut self.env, &mut rng)?;
        self.env.sim_mut().forward();
        if let Some(sensors) = &mut self.sensors {
            sensors.reset_noise(episode_seed);
        }
        self.policy_steps = 0;
        self.status = Status::Running;
        Ok(())
    }

    /// A demonstrator for the episode just reset, varied by `episode_seed`.
    pub fn demonstrator(&self, episode_seed: u64) -> Box<dyn crate::Demonstrator> {
        let mut rng: TaskRng = stream_rng(episode_seed, Stream::Demonstrator);
        self.task.demonstrator(&self.env, &mut rng)
    }

    /// Reads o_t, with the task's object features.
    ///
    /// # Errors
    /// [`TaskError::Sensor`] if rendering fails; [`TaskError::Reset`] if the env was
    /// built without sensors.
    pub fn observe(&mut self) -> Result<Observation, TaskError> {
        let Some(sensors) = &mut self.sensors else {
            return Err(TaskError::Reset {
                task: self.task.spec().name,
                reason: "observe() needs sensors: build the TaskEnv with a camera size".to_owned(),
            });
        };
        let mut obs = sensors.observe(&mut self.env)?;
        obs.object_state = self.task.object_state(&self.env);
        Ok(obs)
    }

    /// Applies target a_t and runs one policy period, calling the task's hooks around
    /// every physics step, then updates [`TaskEnv::status`]. Returns the target actually
    /// applied (the hand clamped to its ranges).
    ///
    /// # Errors
    /// [`TaskError::Sim`] when the simulation diverges (the status becomes failed with
    /// kind `diverged` as well).
    pub fn step(&mut self, target: Target) -> Result<Target, TaskError> {
        self.env.set_target(target);
        let applied = self.env.controller().target().clone();
        for _ in 0..self.env.controller().steps_per_policy() {
            self.task.before_physics_step(&mut self.env);
            if let Err(e) = self.env.step() {
                self.status = Status::Failed(Failure::new("diverged", e.to_string()));
                return Err(e.into());
            }
            self.task.after_physics_step(&mut self.env);
        }
        self.task.after_policy_step(&self.env);
        self.policy_steps += 1;
        self.status = self.judge();
        Ok(applied)
    }

    fn judge(&self) -> Status {
        if let Some(failure) = self.task.failure(&self.env) {
            return Status::Failed(failure);
        }
        if self.task.success(&self.env) {
            return Status::Success;
        }
        let limit = self.spec().episode_secs;
        if self.elapsed_secs() >= limit - 1e-9 {
            let why = self.task.shortfall(&self.env);
            return Status::Failed(Failure::new(
                "timeout",
                format!("{limit} s limit reached: {why}"),
            ));
        }
        Status::Running
    }

    /// Time since the episode started, s.
    pub fn elapsed_secs(&self) -> f64 {
        self.env.sim().time_secs()
    }
}
