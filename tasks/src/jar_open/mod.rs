//! The `jar-open` task (jar opening, Panda + Allegro with Digit360 fingertips): unscrew the
//! threaded lid of a jar fixed to the table until it comes free, and take it off so that
//! it falls off the jar.
//!
//! The thread is physical (`assets/objects/jar.xml`, see [`jar`]): the lid is a free body
//! welded to a thread follower whose hinge (about the jar axis) and slide (along it) are
//! coupled at 3 mm per turn, with damping and dry friction on the hinge, so turning it
//! takes a firm grip and wrist torque, and it rises as it turns. The friction is
//! Coulomb-like: after every physics step the task sets it to
//! [`JarOpenConfig::thread_friction_nm`] of the axial load the thread carried in that
//! step (a preload plus μ · r · |F_axial|), so pressing the lid down or pulling it up
//! makes it harder to turn. After
//! [`JarOpenConfig::thread_turns`] turns the task switches the weld and the coupling off
//! (after that physics step): the lid is then an ordinary free body that can be lifted away
//! and fall off — or be put back on the jar.
//!
//! Success: the lid is unscrewed, no hand body touches it, and its origin is more than
//! [`JarOpenConfig::fallen_below_rim_m`] below the rim (it fell off the jar). Failures:
//! `dropped_back` (unscrewed, lifted clear, then came to rest on the jar again untouched);
//! a lid still threaded at the time limit is a `timeout` whose shortfall says how far it
//! was turned, and an unscrewed lid left on the jar a `timeout` saying so.

mod config;
mod demo;
pub mod jar;

use cgp_env::{BodyId, RobotSim};
use nalgebra::Vector3;
use rand::RngExt;
use serde_json::json;

pub use config::JarOpenConfig;
pub use demo::JarOpenDemo;
use jar::Jar;

use crate::demonstrator::Demonstrator;
use crate::objects::{body_pos, subtree};
use crate::robot_init::randomize_robot;
use crate::seeding::TaskRng;
use crate::task::{Failure, Task, TaskError, TaskSpec};
use cgp_env::spaces::Layout;

/// The `jar-open` task's registry entry.
pub static JAR_OPEN: TaskSpec = TaskSpec {
    name: "jar-open",
    robot: "panda_allegro",
    scene_file: "jar_open.xml",
    episode_secs: 25.0,
    demo_episodes: 45,
    success_rule: "the threaded lid (3 mm pitch, friction on the thread) is unscrewed through \
                   its full 1 turn so that it comes free of the jar, and then falls off the \
                   jar: no hand body touches it and its origin is more than 3 cm below the \
                   jar's rim; fails as `dropped_back` when the unscrewed lid, once lifted 2 cm \
                   clear of the jar, comes to rest on the jar again untouched for 0.4 s; a lid \
                   still threaded (or unscrewed but left on the jar) at the limit is a timeout",
    randomization: "robot: end-effector +-2 cm (x, y), +-1.5 cm (z), +-0.1 rad yaw around \
                    home, each hand joint +-0.05 rad; jar (fixed to the table, lid screwed \
                    shut): bottom centre x 0.50..0.60 m, y 0.02..0.18 m, yaw uniform in \
                    [-pi, pi) (its label and the lid's mark show it)",
    make: make_jar_open,
};

fn make_jar_open() -> Box<dyn Task> {
    Box::new(JarOpenTask::default())
}

/// Names resolved in the scene.
#[derive(Debug, Clone)]
struct Bound {
    jar: Jar,
    hand: Vec<BodyId>,
    table: BodyId,
}

/// What happened in the current episode.
#[derive(Debug, Clone, Default)]
struct Episode {
    /// Most the lid has been unscrewed, rad.
    max_turned_rad: f64,
    /// When the lid came free (s) and its origin's height then (m).
    disengaged: Option<(f64, f64)>,
    /// Whether the unscrewed lid has been lifted clear of the jar.
    lifted: bool,
    /// Continuous time the lifted lid has rested on the jar untouched, s.
    rest_secs: f64,
    /// The first failure event.
    event: Option<Failure>,
}

/// The jar opening task.
#[derive(Debug, Clone, Default)]
pub struct JarOpenTask {
    config: JarOpenConfig,
    bound: Option<Bound>,
    episode: Episode,
}

impl JarOpenTask {
    /// A task with `config`.
    ///
    /// # Errors
    /// [`TaskError::BadSetting`] naming a bad setting.
    pub fn new(config: JarOpenConfig) -> Result<Self, TaskError> {
        config.validate()?;
        Ok(Self {
            config,
            ..Self::default()
        })
    }

    /// The settings.
    pub fn config(&self) -> &JarOpenConfig {
        &self.config
    }

    /// The jar (after [`Task::bind`]).
    pub fn jar(&self) -> Option<&Jar> {
        self.bound.as_ref().map(|b| &b.jar)
    }

    /// Whether the lid has come free this episode.
    pub fn disengaged(&self) -> bool {
        self.episode.disengaged.is_some()
    }

    /// Whether the unscrewed lid has been lifted clear of the jar this episode.
    pub fn lifted(&self) -> bool {
        self.episode.lifted
    }

    fn not_bound(&self) -> TaskError {
        TaskError::Reset {
            task: JAR_OPEN.name,
            reason: "the task was not bound to its scene".to_owned(),
        }
    }

    fn record(&mut self, failure: Failure) {
        if self.episode.event.is_none() {
            self.episode.event = Some(failure);
        }
    }

    /// Sets the thread's friction from the axial load it carried in the last step.
    fn load_thread(&self, b: &Bound, env: &mut RobotSim) {
        let load_n = b.jar.axial_load_n(env.sim()).unwrap_or(0.0);
        let torque_nm = self.config.thread_friction_nm(load_n);
        // Finite and >= 0 by the validated config and the solver's finite forces; a
        // diverged step is caught by the Sim itself.
        let _ = b.jar.set_thread_friction_nm(env.sim_mut(), torque_nm);
    }

    /// Frees the lid once the thread has been turned through its length; tracks the lift.
    fn track_thread(&mut self, b: &Bound, env: &mut RobotSim) {
        let turned = b.jar.turned_rad(env.sim());
        self.episode.max_turned_rad = self.episode.max_turned_rad.max(turned);
        if b.jar.engaged(env.sim()) {
            self.load_thread(b, env);
            if turned >= self.config.thread_rad() {
                b.jar.set_engaged(env.sim_mut(), false);
                let z = b.jar.lid_pos(env.sim()).z;
                self.episode.disengaged = Some((env.sim().time_secs(), z));
            }
            return;
        }
        let Some((_, z0)) = self.episode.disengaged else {
            return;
        };
        let sim = env.sim();
        if !self.episode.lifted
            && b.jar.lid_pos(sim).z >= z0 + self.config.lifted_m
            && !b.jar.lid_on_jar(sim)
        {
            self.episode.lifted = true;
        }
    }

    /// Whether the lid has fallen off the jar now.
    fn fallen_off(&self, b: &Bound, env: &RobotSim) -> bool {
        let sim = env.sim();
        self.episode.disengaged.is_some()
            && !b.jar.lid_touches(sim, &b.hand)
            && b.jar.lid_pos(sim).z < b.jar.rim_pos(sim).z - self.config.fallen_below_rim_m
    }
}

impl Task for JarOpenTask {
    fn spec(&self) -> &'static TaskSpec {
        &JAR_OPEN
    }

    fn config(&self) -> serde_json::Value {
        serde_json::to_value(&self.config).unwrap_or(serde_json::Value::Null)
    }

    fn bind(&mut self, env: &RobotSim) -> Result<(), TaskError> {
        let sim = env.sim();
        let jar = Jar::new(sim)?;
        let hand = subtree(sim, sim.body_id("allegro_mount")?);
        let table = sim.body_id("table")?;
        self.bound = Some(Bound { jar, hand, table });
        Ok(())
    }

    fn reset(&mut self, env: &mut RobotSim, rng: &mut TaskRng) -> Result<(), TaskError> {
        let b = self.bound.clone().ok_or_else(|| self.not_bound())?;
        randomize_robot(env, &self.config.robot_init(), rng, JAR_OPEN.name)?;
        let c = &self.config;
        let x = rng.random_range(c.jar_x_m[0]..=c.jar_x_m[1]);
        let y = rng.random_range(c.jar_y_m[0]..=c.jar_y_m[1]);
        let pi = std::f64::consts::PI;
        let yaw = rng.random_range(-pi..pi);
        let table_z = body_pos(env.sim(), b.table).z;
        b.jar
            .place_shut(env.sim_mut(), Vector3::new(x, y, table_z), yaw);
        self.load_thread(&b, env);
        self.episode = Episode::default();
        Ok(())
    }

    fn after_physics_step(&mut self, env: &mut RobotSim) {
        let Some(b) = self.bound.take() else {
            return;
        };
        self.track_thread(&b, env);
        self.bound = Some(b);
    }

    fn after_policy_step(&mut self, env: &RobotSim) {
        let Some(b) = self.bound.clone() else {
            return;
        };
        let sim = env.sim();
        let period = env.controller().steps_per_policy() as f64 * sim.timestep_secs();
        let resting = self.episode.lifted
            && b.jar.lid_on_jar(sim)
            && !b.jar.lid_touches(sim, &b.hand)
            && b.jar.lid.speed_mps(sim) <= self.config.rest_speed_mps;
        self.episode.rest_secs = if resting {
            self.episode.rest_secs + period
        } else {
            0.0
        };
        if self.episode.rest_secs >= self.config.rest_secs - 1e-9 {
            let above = b.jar.lid_pos(sim).z - b.jar.rim_pos(sim).z;
            self.record(Failure::new(
                "dropped_back",
                format!(
                    "the unscrewed lid was lifted clear and came to rest on the jar again \
                     (origin {above:.3} m above the rim, {:.3} m off its axis) at t = {:.2} s",
                    b.jar.lid_off_axis_m(sim),
                    sim.time_secs()
                ),
            ));
        }
    }

    fn success(&self, env: &RobotSim) -> bool {
        self.episode.event.is_none() && self.bound.as_ref().is_some_and(|b| self.fallen_off(b, env))
    }

    fn failure(&self, _env: &RobotSim) -> Option<Failure> {
        self.episode.event.clone()
    }

    fn shortfall(&self, env: &RobotSim) -> String {
        let Some(b) = &self.bound else {
            return "the task was not bound".to_owned();
        };
        let sim = env.sim();
        let turns = self.episode.max_turned_rad / std::f64::consts::TAU;
        if self.episode.disengaged.is_none() {
            return format!(
                "lid still threaded: unscrewed {turns:.2} of {:.2} turns",
                self.config.thread_turns
            );
        }
        let above = b.jar.lid_pos(sim).z - b.jar.rim_pos(sim).z;
        let held = if b.jar.lid_touches(sim, &b.hand) {
            ", in the hand"
        } else {
            ""
        };
        format!(
            "lid unscrewed but not off the jar: origin {above:.3} m above the rim (needs < -{:.3} m), \
             {:.3} m off the jar axis{held}",
            self.config.fallen_below_rim_m,
            b.jar.lid_off_axis_m(sim)
        )
    }

    /// The jar's base and the lid's origin (world, m; both round, so positions are their
    /// poses) and how far the lid has been unscrewed (rad, unwrapped from the thread).
    fn object_state_layout(&self) -> Layout {
        Layout::new(&[
            ("jar_base_world_m", 3),
            ("lid_origin_world_m", 3),
            ("lid_turned_rad", 1),
        ])
    }

    fn object_state(&self, env: &RobotSim) -> Vec<f64> {
        let Some(b) = self.bound.as_ref() else {
            return vec![0.0; self.object_state_layout().dim()];
        };
        let sim = env.sim();
        let j = b.jar.base_pos(sim);
        let l = b.jar.lid_pos(sim);
        vec![j.x, j.y, j.z, l.x, l.y, l.z, b.jar.turned_rad(sim)]
    }

    fn metrics(&self, env: &RobotSim) -> serde_json::Value {
        let r3 = |v: f64| (v * 1000.0).round() / 1000.0;
        let lid = self
            .bound
            .as_ref()
            .map(|b| b.jar.lid_pos(env.sim()) - b.jar.rim_pos(env.sim()));
        json!({
            "turns": r3(self.episode.max_turned_rad / std::f64::consts::TAU),
            "thread_turns": self.config.thread_turns,
            "disengaged_at_secs": self.episode.disengaged.map(|d| (d.0 * 100.0).round() / 100.0),
            "lifted": self.episode.lifted,
            "lid_above_rim_m": lid.map(|d| r3(d.z)),
        })
    }

    fn demonstrator(&self, env: &RobotSim, rng: &mut TaskRng) -> Box<dyn Demonstrator> {
        match &self.bound {
            Some(b) => Box::new(JarOpenDemo::new(env, b.jar.clone(), rng)),
            None => Box::new(demo::Hold(env.controller().target().clone())),
        }
    }
}
