//! The `egg` task (fragile egg grasping, UR5e + DG-5F): lift a fragile egg off the table
//! and hold it still in the hand for 4 s without cracking or dropping it.
//!
//! The egg (`assets/objects/egg.xml`) is 8 convex fragments welded together; when the
//! squeeze on the shell ([`shell::EggShell::squeeze_n`]: the sum of the contact force
//! magnitudes on it less the magnitude of their sum, halved) exceeds
//! [`EggConfig::break_force_n`] (a real hen's egg's 35 N scaled by
//! [`EggConfig::strength_scale`], 0.25), the task switches the welds off after that physics step and the shell falls apart (failure `cracked`). A
//! lifted egg that falls back to the table, or an egg that falls off the table, fails
//! with `dropped`. The first of these events decides the failure.

mod config;
mod demo;
pub mod shell;

use cgp_env::{BodyId, RobotSim};
use nalgebra::{UnitQuaternion, Vector3};
use rand::RngExt;
use serde_json::json;

pub use config::EggConfig;
pub use demo::EggDemo;
use shell::{EggShell, Load};

use crate::demonstrator::Demonstrator;
use crate::objects::subtree;
use crate::robot_init::randomize_robot;
use crate::seeding::TaskRng;
use crate::task::{Failure, Task, TaskError, TaskSpec};
use cgp_env::spaces::Layout;

/// Equatorial radius of the egg, m (the object file's `B_M`): its centre rests this far
/// above the table top.
pub const EGG_RADIUS_M: f64 = 0.022;
/// The egg is placed this far above its resting height and settles onto the table, m.
const DROP_IN_M: f64 = 0.0005;
/// The table top sits this far below a fallen-off egg's centre at most, m: lower means
/// the egg left the table.
const OFF_TABLE_M: f64 = 0.01;

/// The `egg` task's registry entry.
pub static EGG: TaskSpec = TaskSpec {
    name: "egg",
    robot: "ur5e_dg5f",
    scene_file: "egg.xml",
    episode_secs: 12.0,
    demo_episodes: 100,
    success_rule: "the egg, uncracked, is lifted (centre >= 5 cm above its resting height), \
                   touches the hand and not the table, and moves slower than 5 cm/s, \
                   continuously for 4 s; fails as `cracked` when the squeeze on the shell \
                   (sum of contact force magnitudes minus the magnitude of their sum, halved) \
                   exceeds 8.75 N, a quarter of a hen's egg's 35 N (the shell falls apart) and as `dropped` when, once \
                   lifted 2 cm, it falls back within 1 cm of its resting height or falls \
                   off the table",
    randomization: "robot: end-effector +-2 cm (x, y), +-1.5 cm (z), +-0.1 rad yaw around \
                    home, each hand joint +-0.05 rad; egg lying on its side on the table: \
                    centre x 0.45..0.60 m, y -0.12..0.12 m, yaw uniform in [-pi, pi) \
                    (which way the pointy end points), roll about its long axis uniform in \
                    [-pi, pi)",
    make: make_egg,
};

fn make_egg() -> Box<dyn Task> {
    Box::new(EggTask::default())
}

/// Names resolved in the scene.
#[derive(Debug, Clone)]
struct Bound {
    shell: EggShell,
    hand: Vec<BodyId>,
    table: Vec<BodyId>,
}

/// What happened in the current episode.
#[derive(Debug, Clone, Default)]
struct Episode {
    /// Table top height, m.
    table_z_m: f64,
    /// The egg centre's resting height, m.
    rest_z_m: f64,
    /// Whether the egg has been lifted (for the `dropped` rule).
    lifted: bool,
    /// Highest egg centre above rest, m.
    max_lift_m: f64,
    /// Continuous time held, s.
    held_secs: f64,
    /// Longest continuous hold, s.
    best_held_secs: f64,
    /// Strongest single-body load so far.
    peak: Option<Load>,
    /// Largest squeeze so far, N.
    peak_squeeze_n: f64,
    /// The first failure event.
    event: Option<Failure>,
}

/// The fragile egg grasping task.
#[derive(Debug, Clone, Default)]
pub struct EggTask {
    config: EggConfig,
    bound: Option<Bound>,
    episode: Episode,
}

impl EggTask {
    /// A task with `config`.
    ///
    /// # Errors
    /// [`TaskError::BadSetting`] naming a bad setting.
    pub fn new(config: EggConfig) -> Result<Self, TaskError> {
        config.validate()?;
        Ok(Self {
            config,
            ..Self::default()
        })
    }

    /// The settings.
    pub fn config(&self) -> &EggConfig {
        &self.config
    }

    /// The egg (after [`Task::bind`]).
    pub fn shell(&self) -> Option<&EggShell> {
        self.bound.as_ref().map(|b| &b.shell)
    }

    /// The egg centre's resting height this episode, m.
    pub fn rest_z_m(&self) -> f64 {
        self.episode.rest_z_m
    }

    /// Continuous time the egg has been held so far, s.
    pub fn held_secs(&self) -> f64 {
        self.episode.held_secs
    }

    fn not_bound(&self) -> TaskError {
        TaskError::Reset {
            task: EGG.name,
            reason: "the task was not bound to its scene".to_owned(),
        }
    }

    /// Whether the egg is held now (ignoring the duration).
    fn held_now(&self, b: &Bound, env: &RobotSim) -> bool {
        let sim = env.sim();
        self.episode.event.is_none()
            && b.shell.intact(sim)
            && b.shell.centre(sim).z >= self.episode.rest_z_m + self.config.lift_height_m
            && b.shell.speed_mps(sim) <= self.config.hold_speed_mps
            && b.shell.touches(sim, &b.hand)
            && !b.shell.touches(sim, &b.table)
    }

    /// Cracks the egg if the squeeze exceeds the threshold; records the peak squeeze and
    /// the peak single-body load.
    fn check_crack(&mut self, b: &Bound, env: &mut RobotSim) {
        if !b.shell.intact(env.sim()) {
            return;
        }
        if let Some(load) = b.shell.strongest_load(env.sim())
            && self.episode.peak.is_none_or(|p| load.force_n > p.force_n)
        {
            self.episode.peak = Some(load);
        }
        let squeeze_n = b.shell.squeeze_n(env.sim());
        self.episode.peak_squeeze_n = self.episode.peak_squeeze_n.max(squeeze_n);
        let break_n = self.config.break_force_n();
        if squeeze_n > break_n {
            b.shell.break_apart(env.sim_mut());
            let by = b
                .shell
                .strongest_load(env.sim())
                .and_then(|l| env.sim().name_of::<BodyId>(l.body.index()))
                .unwrap_or("?")
                .to_owned();
            self.record(Failure::new(
                "cracked",
                format!(
                    "the egg was squeezed with {squeeze_n:.2} N (break force {break_n:.2} N; \
                     strongest body {by}) at t = {:.3} s",
                    env.sim().time_secs()
                ),
            ));
        }
    }

    /// Marks the egg lifted, or dropped once lifted.
    fn check_drop(&mut self, b: &Bound, env: &RobotSim) {
        let sim = env.sim();
        let z = b.shell.centre(sim).z;
        let lift = z - self.episode.rest_z_m;
        self.episode.max_lift_m = self.episode.max_lift_m.max(lift);
        if z < self.episode.table_z_m - OFF_TABLE_M {
            self.record(Failure::new(
                "dropped",
                format!(
                    "the egg fell off the table (centre at z = {z:.3} m) at t = {:.3} s",
                    sim.time_secs()
                ),
            ));
        } else if self.episode.lifted && lift < self.config.drop_height_m {
            self.record(Failure::new(
                "dropped",
                format!(
                    "the egg was lifted {:.3} m and fell back to {lift:.3} m above its resting height at t = {:.3} s",
                    self.episode.max_lift_m,
                    sim.time_secs()
                ),
            ));
        } else if !self.episode.lifted
            && lift >= self.config.lifted_m
            && b.shell.touches(sim, &b.hand)
            && !b.shell.touches(sim, &b.table)
        {
            self.episode.lifted = true;
        }
    }

    fn record(&mut self, failure: Failure) {
        if self.episode.event.is_none() {
            self.episode.event = Some(failure);
        }
    }

    /// Places the egg on its side on the table at a random position, yaw and roll.
    fn place_egg(&mut self, b: &Bound, env: &mut RobotSim, rng: &mut TaskRng) {
        let c = &self.config;
        let x = rng.random_range(c.egg_x_m[0]..=c.egg_x_m[1]);
        let y = rng.random_range(c.egg_y_m[0]..=c.egg_y_m[1]);
        let pi = std::f64::consts::PI;
        let yaw = rng.random_range(-pi..pi);
        let roll = rng.random_range(-pi..pi);
        let quat = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw)
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), roll);
        let pos = Vector3::new(x, y, self.episode.rest_z_m + DROP_IN_M);
        b.shell.set_pose(env.sim_mut(), pos, quat);
        b.shell.restore(env.sim_mut());
    }
}

impl Task for EggTask {
    fn spec(&self) -> &'static TaskSpec {
        &EGG
    }

    fn config(&self) -> serde_json::Value {
        serde_json::to_value(&self.config).unwrap_or(serde_json::Value::Null)
    }

    fn bind(&mut self, env: &RobotSim) -> Result<(), TaskError> {
        let sim = env.sim();
        let shell = EggShell::new(sim)?;
        let hand = subtree(sim, sim.body_id("rl_dg_mount")?);
        let table = vec![sim.body_id("table")?];
        self.bound = Some(Bound { shell, hand, table });
        Ok(())
    }

    fn reset(&mut self, env: &mut RobotSim, rng: &mut TaskRng) -> Result<(), TaskError> {
        let b = self.bound.clone().ok_or_else(|| self.not_bound())?;
        randomize_robot(env, &self.config.robot_init(), rng, EGG.name)?;
        let table_z_m = crate::objects::body_pos(env.sim(), b.table[0]).z;
        self.episode = Episode {
            table_z_m,
            rest_z_m: table_z_m + EGG_RADIUS_M,
            ..Episode::default()
        };
        self.place_egg(&b, env, rng);
        env.sim_mut().forward();
        Ok(())
    }

    fn after_physics_step(&mut self, env: &mut RobotSim) {
        let Some(b) = self.bound.take() else {
            return;
        };
        self.check_crack(&b, env);
        self.check_drop(&b, env);
        self.bound = Some(b);
    }

    fn after_policy_step(&mut self, env: &RobotSim) {
        let Some(b) = &self.bound else {
            return;
        };
        let period = env.controller().steps_per_policy() as f64 * env.sim().timestep_secs();
        let held = self.held_now(b, env);
        self.episode.held_secs = if held {
            self.episode.held_secs + period
        } else {
            0.0
        };
        self.episode.best_held_secs = self.episode.best_held_secs.max(self.episode.held_secs);
    }

    fn success(&self, env: &RobotSim) -> bool {
        self.bound.as_ref().is_some_and(|b| {
            self.episode.event.is_none()
                && b.shell.intact(env.sim())
                && self.episode.held_secs >= self.config.hold_secs - 1e-9
        })
    }

    fn failure(&self, _env: &RobotSim) -> Option<Failure> {
        self.episode.event.clone()
    }

    fn shortfall(&self, env: &RobotSim) -> String {
        let lift = self
            .bound
            .as_ref()
            .map_or(0.0, |b| b.shell.centre(env.sim()).z - self.episode.rest_z_m);
        format!(
            "egg {:.3} m above rest now (highest {:.3} m, needs {:.3} m), held {:.1} s continuously at best (needs {:.1} s)",
            lift,
            self.episode.max_lift_m,
            self.config.lift_height_m,
            self.episode.best_held_secs,
            self.config.hold_secs
        )
    }

    /// The egg centre (world, m), its long axis towards the pointy end (world, unit; an
    /// egg has one pointy end, so the vector has no alias) and the fragments' spread (m:
    /// 0 while intact, growing once it breaks).
    fn object_state_layout(&self) -> Layout {
        Layout::new(&[
            ("egg_centre_world_m", 3),
            ("egg_pointy_axis_world", 3),
            ("egg_spread_m", 1),
        ])
    }

    fn object_state(&self, env: &RobotSim) -> Vec<f64> {
        let Some(b) = self.bound.as_ref() else {
            return vec![0.0; self.object_state_layout().dim()];
        };
        let sim = env.sim();
        let c = b.shell.centre(sim);
        let axis = b.shell.quat(sim) * Vector3::x();
        vec![c.x, c.y, c.z, axis.x, axis.y, axis.z, b.shell.spread_m(sim)]
    }

    fn metrics(&self, env: &RobotSim) -> serde_json::Value {
        let peak = self.episode.peak;
        let by = peak.and_then(|p| env.sim().name_of::<BodyId>(p.body.index()));
        json!({
            "peak_force_n": peak.map(|p| (p.force_n * 1000.0).round() / 1000.0),
            "peak_force_body": by,
            "peak_squeeze_n": (self.episode.peak_squeeze_n * 1000.0).round() / 1000.0,
            "break_force_n": self.config.break_force_n(),
            "max_lift_m": (self.episode.max_lift_m * 1000.0).round() / 1000.0,
            "best_held_secs": (self.episode.best_held_secs * 10.0).round() / 10.0,
            "intact": self.bound.as_ref().is_some_and(|b| b.shell.intact(env.sim())),
        })
    }

    fn demonstrator(&self, env: &RobotSim, rng: &mut TaskRng) -> Box<dyn Demonstrator> {
        match &self.bound {
            Some(b) => Box::new(EggDemo::new(
                env,
                b.shell.clone(),
                b.hand.clone(),
                &self.config,
                rng,
            )),
            None => Box::new(demo::Hold(env.controller().target().clone())),
        }
    }
}
