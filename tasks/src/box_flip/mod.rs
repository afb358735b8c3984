//! The `box-flip` task (UR5e + DG-5F): a 5 × 5 × 11 cm box lies on one of its long faces
//! on the table; the hand must stand it upright on one of its ends by finger
//! reconfiguration, let go, and leave it standing on its own.
//!
//! **Success**: the box's long axis is within [`BoxFlipConfig::upright_tilt_deg`] of
//! vertical, it rests on the table, and no robot geom has touched it, continuously for
//! [`BoxFlipConfig::hold_secs`] (the timer `upright_since` is kept in
//! [`Task::after_policy_step`], contacts are watched at every physics step).
//! **Failures**: `toppled` (it was upright, then tilted past
//! [`BoxFlipConfig::topple_tilt_deg`]), `dropped` (off the table or below its top); an
//! episode that ends with the box still lying times out with a "not upright" shortfall.

mod demo;
pub mod plan;

use cgp_env::{BodyId, RobotSim};
use nalgebra::{UnitQuaternion, Vector3};
use rand::RngExt;
use serde::{Deserialize, Serialize};

use crate::demonstrator::Demonstrator;
use crate::objects::{FreeBody, body_pos, body_rotation, subtree, touching};
use crate::robot_init::{RobotInit, randomize_robot};
use crate::seeding::TaskRng;
use crate::task::{Failure, Task, TaskError, TaskSpec};

pub use demo::{BoxFlipDemo, FlipPlan};

/// The task's registry name.
const NAME: &str = "box-flip";

/// Half-sizes of the flip box (`assets/objects/flip_box.xml`): short axes, long axis, m.
pub const BOX_HALF_WIDTH_M: f64 = 0.025;
/// Half-length of the flip box along its long (body z) axis, m.
pub const BOX_HALF_LENGTH_M: f64 = 0.055;

/// The `box-flip` task.
pub static BOX_FLIP: TaskSpec = TaskSpec {
    name: NAME,
    robot: "ur5e_dg5f",
    scene_file: "box_flip.xml",
    episode_secs: 12.0,
    demo_episodes: 60,
    success_rule: "the 5x5x11 cm box stands on an end: long axis within 15 deg of vertical, \
                   resting on the table, with no robot contact, continuously for 2 s; fails as \
                   `toppled` if it was upright and then tilts past 45 deg, `dropped` if it leaves \
                   the table top",
    randomization: "robot: end-effector +-3 cm (x, y), +-2 cm (z), +-0.15 rad yaw around home, \
                    hand joints +-0.05 rad; box lying on a long face (one of 4, uniform), centre \
                    x in [0.54, 0.62] m, y in [-0.08, 0.08] m, long axis yaw uniform in \
                    [-0.6, 0.6] rad from the robot's forward axis, either end forward",
    make: make_task,
};

fn make_task() -> Box<dyn Task> {
    Box::new(BoxFlip::new(BoxFlipConfig::default()))
}

/// The settings of [`BoxFlip`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoxFlipConfig {
    /// Largest tilt of the long axis from vertical that counts as upright, deg (15: the
    /// issue's rule; a free-standing box rests at ~0 deg).
    pub upright_tilt_deg: f64,
    /// Tilt past which a box that has been upright counts as toppled, deg (45: beyond its
    /// 24.4 deg tipping angle, so it cannot come back by itself, and well short of lying).
    pub topple_tilt_deg: f64,
    /// How long it must stand on its own, s (2: the issue).
    pub hold_secs: f64,
    /// Largest gap between the standing box's centre height and half its length above the
    /// table that still counts as resting on the table, m (0.01: a few mm of contact
    /// penetration and rocking, but not lifted).
    pub rest_tolerance_m: f64,
    /// Box centre this far below the table top counts as dropped, m (0.03: the box's centre
    /// is at least 2.5 cm above the top while on it).
    pub drop_below_table_m: f64,
    /// Box centre x range, m (world; the table spans 0.25..0.85; the hand hooks the near end
    /// from behind, so the box sits ahead of the home palm at x = 0.45).
    pub box_x_m: [f64; 2],
    /// Box centre y range, m.
    pub box_y_m: [f64; 2],
    /// Largest yaw of the long axis from world x, rad (either end forward as well).
    pub box_yaw_rad: f64,
    /// The robot's initial-state ranges around home.
    pub robot_init: RobotInitConfig,
}

/// Serializable ranges of the initial robot state (see [`RobotInit`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RobotInitConfig {
    /// Largest end-effector offset per axis, m.
    pub pos_m: [f64; 3],
    /// Largest yaw offset, rad.
    pub yaw_rad: f64,
    /// Largest hand-joint offset, rad.
    pub hand_rad: f64,
}

impl Default for BoxFlipConfig {
    fn default() -> Self {
        Self {
            upright_tilt_deg: 15.0,
            topple_tilt_deg: 45.0,
            hold_secs: 2.0,
            rest_tolerance_m: 0.01,
            drop_below_table_m: 0.03,
            box_x_m: [0.54, 0.62],
            box_y_m: [-0.08, 0.08],
            box_yaw_rad: 0.6,
            robot_init: RobotInitConfig {
                pos_m: [0.03, 0.03, 0.02],
                yaw_rad: 0.15,
                hand_rad: 0.05,
            },
        }
    }
}

fn bad(field: &'static str, value: impl std::fmt::Debug, reason: &str) -> TaskError {
    TaskError::BadSetting {
        field,
        value: format!("{value:?}"),
        reason: reason.to_owned(),
    }
}

fn check_range(field: &'static str, r: [f64; 2], lo: f64, hi: f64) -> Result<(), TaskError> {
    if !(r[0].is_finite() && r[1].is_finite() && r[0] <= r[1] && r[0] >= lo && r[1] <= hi) {
        return Err(bad(
            field,
            r,
            &format!("must be an ordered range within [{lo}, {hi}]"),
        ));
    }
    Ok(())
}

impl BoxFlipConfig {
    /// Checks every setting.
    ///
    /// # Errors
    /// [`TaskError::BadSetting`] naming the first bad field.
    pub fn validate(&self) -> Result<(), TaskError> {
        let up = self.upright_tilt_deg;
        if !(up > 0.0 && up < 45.0) {
            return Err(bad("box_flip.upright_tilt_deg", up, "must be in (0, 45)"));
        }
        let top = self.topple_tilt_deg;
        if !(top > up && top < 90.0) {
            return Err(bad(
                "box_flip.topple_tilt_deg",
                top,
                "must be in (upright_tilt_deg, 90)",
            ));
        }
        if !(self.hold_secs > 0.0 && self.hold_secs < BOX_FLIP.episode_secs) {
            return Err(bad(
                "box_flip.hold_secs",
                self.hold_secs,
                "must be in (0, the episode limit)",
            ));
        }
        if !(self.rest_tolerance_m > 0.0 && self.rest_tolerance_m < BOX_HALF_WIDTH_M) {
            return Err(bad(
                "box_flip.rest_tolerance_m",
                self.rest_tolerance_m,
                "must be in (0, 0.025)",
            ));
        }
        if !(self.drop_below_table_m >= 0.0 && self.drop_below_table_m < 0.5) {
            return Err(bad(
                "box_flip.drop_below_table_m",
                self.drop_below_table_m,
                "must be in [0, 0.5)",
            ));
        }
        check_range("box_flip.box_x_m", self.box_x_m, 0.45, 0.75)?;
        check_range("box_flip.box_y_m", self.box_y_m, -0.3, 0.3)?;
        let yaw = self.box_yaw_rad;
        if !(0.0..=std::f64::consts::FRAC_PI_2).contains(&yaw) {
            return Err(bad("box_flip.box_yaw_rad", yaw, "must be in [0, pi/2]"));
        }
        let r = &self.robot_init;
        if !r.pos_m.iter().all(|v| (0.0..=0.05).contains(v)) {
            return Err(bad(
                "box_flip.robot_init.pos_m",
                r.pos_m,
                "each must be in [0, 0.05]",
            ));
        }
        if !(0.0..=0.3).contains(&r.yaw_rad) {
            return Err(bad(
                "box_flip.robot_init.yaw_rad",
                r.yaw_rad,
                "must be in [0, 0.3]",
            ));
        }
        if !(0.0..=0.1).contains(&r.hand_rad) {
            return Err(bad(
                "box_flip.robot_init.hand_rad",
                r.hand_rad,
                "must be in [0, 0.1]",
            ));
        }
        Ok(())
    }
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

/// The `box-flip` task.
#[derive(Debug, Clone)]
pub struct BoxFlip {
    config: BoxFlipConfig,
    bound: Option<Bound>,
    episode: Episode,
}

impl BoxFlip {
    /// A task with `config` (validated when bound).
    pub fn new(config: BoxFlipConfig) -> Self {
        Self {
            config,
            bound: None,
            episode: Episode::default(),
        }
    }

    /// The settings.
    pub fn config(&self) -> &BoxFlipConfig {
        &self.config
    }

    fn bound(&self) -> Result<&Bound, TaskError> {
        self.bound.as_ref().ok_or_else(|| TaskError::Reset {
            task: NAME,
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
        &BOX_FLIP
    }

    fn config(&self) -> serde_json::Value {
        serde_json::to_value(&self.config).unwrap_or(serde_json::Value::Null)
    }

    fn bind(&mut self, env: &RobotSim) -> Result<(), TaskError> {
        self.config.validate()?;
        let sim = env.sim();
        let root = sim.body_id("ur5e_base")?;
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
        randomize_robot(env, &init, rng, NAME)?;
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
        Box::new(BoxFlipDemo::new(env, plan, rng))
    }
}
