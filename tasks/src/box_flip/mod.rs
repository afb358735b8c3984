//! The box flip: a 5 × 5 × 11 cm box lies on one of its long faces on the table; the hand
//! must stand it upright on one of its ends by finger reconfiguration, let go, and leave it
//! standing on its own. Registered twice, on the same task logic: `box-flip` (UR5e +
//! DG-5F) and `box-flip-allegro` (Panda + Allegro); what differs per robot (scene, root
//! body, randomisation ranges, pressing fingers, finger shapes, parked joints) is one
//! [`FlipRobot`] entry in [`robots`].
//!
//! **Success**: the box's long axis is within [`BoxFlipConfig::upright_tilt_deg`] of
//! vertical, it rests on the table, and no robot geom has touched it, continuously for
//! [`BoxFlipConfig::hold_secs`] (the timer `upright_since` is kept in
//! [`Task::after_policy_step`], contacts are watched at every physics step).
//! **Failures**: `toppled` (it was upright, then tilted past
//! [`BoxFlipConfig::topple_tilt_deg`]), `dropped` (off the table or below its top); an
//! episode that ends with the box still lying times out with a "not upright" shortfall.

mod config;
mod demo;
pub mod plan;
pub mod robots;

use cgp_env::{BodyId, RobotSim};
use nalgebra::{UnitQuaternion, Vector3};
use rand::RngExt;

use crate::demonstrator::Demonstrator;
use crate::objects::{FreeBody, body_pos, body_rotation, subtree, touching};
use crate::robot_init::{RobotInit, randomize_robot};
use crate::seeding::TaskRng;
use crate::task::{Failure, Task, TaskError, TaskSpec};
use cgp_env::spaces::Layout;

pub use config::{BoxFlipConfig, RobotInitConfig};
pub use demo::{BoxFlipDemo, FlipPlan};
pub use robots::{FlipHand, FlipRobot, PANDA_ALLEGRO, UR5E_DG5F};

/// Half-sizes of the flip box (`assets/objects/flip_box.xml`): short axes, long axis, m.
/// Both robots flip the same box.
pub const BOX_HALF_WIDTH_M: f64 = 0.025;
/// Half-length of the flip box along its long (body z) axis, m.
pub const BOX_HALF_LENGTH_M: f64 = 0.055;

/// The success rule, the same for every robot.
const SUCCESS_RULE: &str = "the 5x5x11 cm box stands on an end: long axis within 15 deg of \
                            vertical, resting on the table, with no robot contact, \
                            continuously for 2 s; fails as `toppled` if it was upright and \
                            then tilts past 45 deg, `dropped` if it leaves the table top";

/// The `box-flip` task (UR5e + DG-5F).
pub static BOX_FLIP: TaskSpec = TaskSpec {
    name: "box-flip",
    robot: "ur5e_dg5f",
    scene_file: "box_flip.xml",
    episode_secs: 12.0,
    demo_episodes: 60,
    success_rule: SUCCESS_RULE,
    randomization: "robot: end-effector +-3 cm (x, y), +-2 cm (z), +-0.15 rad yaw around home, \
                    hand joints +-0.05 rad; box lying on a long face (one of 4, uniform), centre \
                    x in [0.54, 0.62] m, y in [-0.08, 0.08] m, long axis yaw uniform in \
                    [-0.6, 0.6] rad from the robot's forward axis, either end forward",
    make: make_ur5e_dg5f,
};

/// The `box-flip-allegro` task (Panda + Allegro with Digit360 fingertips).
pub static BOX_FLIP_ALLEGRO: TaskSpec = TaskSpec {
    name: "box-flip-allegro",
    robot: "panda_allegro",
    scene_file: "box_flip_allegro.xml",
    // demonstrations end after 8.6..10.0 s (mean 9.1 s over seeds 0..100): 1 s of slack
    episode_secs: 11.0,
    demo_episodes: 90,
    success_rule: SUCCESS_RULE,
    randomization: "robot: end-effector +-3 cm (x, y), +-2 cm (z), +-0.15 rad yaw around home \
                    (0.50, 0.20, 1.0), hand joints +-0.05 rad; box lying on a long face (one of \
                    4, uniform), centre x in [0.62, 0.68] m, y in [0.12, 0.28] m, long axis yaw \
                    uniform in [-0.5, 0.5] rad from the robot's forward axis, either end forward",
    make: make_panda_allegro,
};

fn make_ur5e_dg5f() -> Box<dyn Task> {
    Box::new(BoxFlip::new(&UR5E_DG5F, (UR5E_DG5F.defaults)()))
}

fn make_panda_allegro() -> Box<dyn Task> {
    Box::new(BoxFlip::new(&PANDA_ALLEGRO, (PANDA_ALLEGRO.defaults)()))
}

/// Names resolved at bind time.
#[derive(Debug, Clone)]
struct Bound {
    flip_box: FreeBody,
    table: BodyId,
    robot_bodies: Vec<BodyId>,
}

/// What one episode has seen so far.
#[derive(Debug, Clone, Default)]
struct Episode {
    /// Whether the box has been upright at some policy step.
    was_upright: bool,
    /// Since when the box has stood on its own (upright, resting, untouched), s.
    upright_since: Option<f64>,
    /// Whether the robot touched the box during the current policy period.
    touched: bool,
    /// Smallest tilt seen, deg.
    min_tilt_deg: f64,
}

/// The box flip on one robot.
#[derive(Debug, Clone)]
pub struct BoxFlip {
    robot: &'static FlipRobot,
    config: BoxFlipConfig,
    bound: Option<Bound>,
    episode: Episode,
}

impl BoxFlip {
    /// The task on `robot` with `config` (validated when bound).
    pub fn new(robot: &'static FlipRobot, config: BoxFlipConfig) -> Self {
        Self {
            robot,
            config,
            bound: None,
            episode: Episode::default(),
        }
    }

    /// The robot this flip runs on.
    pub fn robot(&self) -> &'static FlipRobot {
        self.robot
    }

    /// The settings.
    pub fn config(&self) -> &BoxFlipConfig {
        &self.config
    }

    fn bound(&self) -> Result<&Bound, TaskError> {
        self.bound.as_ref().ok_or_else(|| TaskError::Reset {
            task: self.robot.spec.name,
            reason: "the task was not bound to a scene".to_owned(),
        })
    }

    /// The box's tilt: the angle between its long axis and vertical (either end up), deg.
    /// `None` before binding.
    pub fn tilt_deg(&self, env: &RobotSim) -> Option<f64> {
        let b = self.bound.as_ref()?;
        let axis = body_rotation(env.sim(), b.flip_box.body)
            .column(2)
            .into_owned();
        Some(axis.z.abs().clamp(0.0, 1.0).acos().to_degrees())
    }

    /// The box centre's height above the table top, m. `None` before binding.
    pub fn height_above_table_m(&self, env: &RobotSim) -> Option<f64> {
        let b = self.bound.as_ref()?;
        Some(b.flip_box.pos(env.sim()).z - body_pos(env.sim(), b.table).z)
    }

    /// Whether any robot geom touches the box now. `false` before binding.
    pub fn robot_touches(&self, env: &RobotSim) -> bool {
        self.bound
            .as_ref()
            .is_some_and(|b| touching(env.sim(), &b.robot_bodies, &[b.flip_box.body]))
    }

    /// How long the box has stood on its own at the current time, s.
    pub fn upright_secs(&self, env: &RobotSim) -> f64 {
        self.episode
            .upright_since
            .map_or(0.0, |t0| env.sim().time_secs() - t0)
    }

    /// Whether the box stands upright, resting on the table (contacts not checked).
    fn standing(&self, env: &RobotSim) -> bool {
        let (Some(tilt), Some(h)) = (self.tilt_deg(env), self.height_above_table_m(env)) else {
            return false;
        };
        tilt <= self.config.upright_tilt_deg
            && (h - BOX_HALF_LENGTH_M).abs() <= self.config.rest_tolerance_m
    }

    fn place_box(&self, env: &mut RobotSim, rng: &mut TaskRng) -> Result<(), TaskError> {
        let b = self.bound()?.clone();
        let c = &self.config;
        let x = rng.random_range(c.box_x_m[0]..=c.box_x_m[1]);
        let y = rng.random_range(c.box_y_m[0]..=c.box_y_m[1]);
        let yaw = if c.box_yaw_rad > 0.0 {
            rng.random_range(-c.box_yaw_rad..=c.box_yaw_rad)
        } else {
            0.0
        };
        let end_flip = if rng.random_bool(0.5) {
            std::f64::consts::PI
        } else {
            0.0
        };
        let face: u8 = rng.random_range(0..4);
        let quat = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw + end_flip)
            * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2)
            * UnitQuaternion::from_axis_angle(
                &Vector3::z_axis(),
                f64::from(face) * std::f64::consts::FRAC_PI_2,
            );
        let table_z = body_pos(env.sim(), b.table).z;
        let pos = Vector3::new(x, y, table_z + BOX_HALF_WIDTH_M + 5e-4);
        b.flip_box.set_pose(env.sim_mut(), pos, quat);
        env.sim_mut().forward();
        Ok(())
    }
}

impl Task for BoxFlip {
    fn spec(&self) -> &'static TaskSpec {
        self.robot.spec
    }

    fn config(&self) -> serde_json::Value {
        serde_json::to_value(&self.config).unwrap_or(serde_json::Value::Null)
    }

    fn bind(&mut self, env: &RobotSim) -> Result<(), TaskError> {
        self.config
            .validate_for_episode(self.robot.spec.episode_secs)?;
        let sim = env.sim();
        let root = sim.body_id(self.robot.base_body)?;
        self.bound = Some(Bound {
            flip_box: FreeBody::new(sim, "flip_box")?,
            table: sim.body_id("table")?,
            robot_bodies: subtree(sim, root),
        });
        Ok(())
    }

    fn reset(&mut self, env: &mut RobotSim, rng: &mut TaskRng) -> Result<(), TaskError> {
        let r = self.config.robot_init;
        let init = RobotInit {
            pos_m: r.pos_m,
            yaw_rad: r.yaw_rad,
            hand_rad: r.hand_rad,
        };
        randomize_robot(env, &init, rng, self.robot.spec.name)?;
        self.place_box(env, rng)?;
        self.episode = Episode {
            min_tilt_deg: 90.0,
            ..Episode::default()
        };
        Ok(())
    }

    fn after_physics_step(&mut self, env: &mut RobotSim) {
        if !self.episode.touched && self.robot_touches(env) {
            self.episode.touched = true;
        }
    }

    fn after_policy_step(&mut self, env: &RobotSim) {
        let tilt = self.tilt_deg(env).unwrap_or(90.0);
        self.episode.min_tilt_deg = self.episode.min_tilt_deg.min(tilt);
        if tilt <= self.config.upright_tilt_deg {
            self.episode.was_upright = true;
        }
        let on_its_own = self.standing(env) && !self.episode.touched && !self.robot_touches(env);
        if on_its_own {
            self.episode
                .upright_since
                .get_or_insert(env.sim().time_secs());
        } else {
            self.episode.upright_since = None;
        }
        self.episode.touched = false;
    }

    fn success(&self, env: &RobotSim) -> bool {
        self.episode.upright_since.is_some()
            && self.upright_secs(env) >= self.config.hold_secs - 1e-9
    }

    fn failure(&self, env: &RobotSim) -> Option<Failure> {
        let b = self.bound.as_ref()?;
        let p = b.flip_box.pos(env.sim());
        let table = body_pos(env.sim(), b.table);
        let (dx, dy) = (p.x - table.x, p.y - table.y);
        if p.z < table.z - self.config.drop_below_table_m || dx.abs() > 0.3 || dy.abs() > 0.45 {
            return Some(Failure::new(
                "dropped",
                format!(
                    "box centre at ({:.3}, {:.3}, {:.3}) m is off the table top",
                    p.x, p.y, p.z
                ),
            ));
        }
        let tilt = self.tilt_deg(env)?;
        if self.episode.was_upright && tilt > self.config.topple_tilt_deg {
            return Some(Failure::new(
                "toppled",
                format!(
                    "the box stood (tilt {:.1} deg) and then fell to {tilt:.1} deg (limit {} deg)",
                    self.episode.min_tilt_deg, self.config.topple_tilt_deg
                ),
            ));
        }
        None
    }

    fn shortfall(&self, env: &RobotSim) -> String {
        let tilt = self.tilt_deg(env).unwrap_or(f64::NAN);
        let h = self.height_above_table_m(env).unwrap_or(f64::NAN);
        if tilt > self.config.upright_tilt_deg {
            return format!(
                "not upright: the box is at {tilt:.1} deg from vertical (limit {} deg, best {:.1} deg)",
                self.config.upright_tilt_deg, self.episode.min_tilt_deg
            );
        }
        format!(
            "upright ({tilt:.1} deg, centre {h:.3} m above the table) but stood on its own only \
             {:.2} s of {} s (robot touching: {})",
            self.upright_secs(env),
            self.config.hold_secs,
            self.robot_touches(env)
        )
    }

    /// The box centre (world, m), its long axis as the outer product `u uᵀ` (xx, yy, zz,
    /// xy, xz, yz: the box is end-symmetric and square in section, so `u` and `-u`, and
    /// any quarter turn about `u`, are the same box and give the same features) and its
    /// tilt from vertical (rad).
    fn object_state_layout(&self) -> Layout {
        Layout::new(&[
            ("box_centre_world_m", 3),
            ("box_long_axis_outer_world", 6),
            ("box_tilt_rad", 1),
        ])
    }

    fn object_state(&self, env: &RobotSim) -> Vec<f64> {
        let Some(b) = self.bound.as_ref() else {
            return vec![0.0; self.object_state_layout().dim()];
        };
        let p = b.flip_box.pos(env.sim());
        let u = body_rotation(env.sim(), b.flip_box.body)
            .column(2)
            .into_owned();
        let tilt_rad = u.z.abs().clamp(0.0, 1.0).acos();
        vec![
            p.x,
            p.y,
            p.z,
            u.x * u.x,
            u.y * u.y,
            u.z * u.z,
            u.x * u.y,
            u.x * u.z,
            u.y * u.z,
            tilt_rad,
        ]
    }

    fn metrics(&self, env: &RobotSim) -> serde_json::Value {
        serde_json::json!({
            "tilt_deg": self.tilt_deg(env),
            "min_tilt_deg": self.episode.min_tilt_deg,
            "upright_secs": self.upright_secs(env),
            "robot_touching": self.robot_touches(env),
        })
    }

    fn demonstrator(&self, env: &RobotSim, rng: &mut TaskRng) -> Box<dyn Demonstrator> {
        let plan = self
            .bound
            .as_ref()
            .map(|b| FlipPlan::observe(env, b.flip_box, b.table));
        Box::new(BoxFlipDemo::new(env, &self.robot.hand, plan, rng))
    }
}
