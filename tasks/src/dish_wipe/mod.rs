//! The `dish-wipe` task (UR5e + DG-5F): wipe the dirt off an oval plate with a soft
//! sponge, then put the sponge down beside the plate.
//!
//! The sponge is a trilinear `flexcomp` (8 nodes, linear elasticity) that deforms under
//! the grasp and the press. The dirt is a grid of visual-only cells on the plate's top
//! face ([`parts::Dirt`]), cleared by wiping work: after every physics step, each
//! sponge–dish contact adds f_n · |v_t| · dt to the cell its point lies in (f_n its normal
//! force, v_t the sponge's sliding velocity over the plate, tangential to the contact),
//! and a cell whose accumulated work reaches [`DishWipeConfig::clean_work_j`] is cleared
//! (hidden in the images). The sum over contacts is pressure × sliding distance
//! integrated over the cell, so it does not depend on how many contacts the sponge
//! produces, and a press without sliding clears nothing.

mod demo;
pub mod parts;

use cgp_env::{BodyId, GeomId, RobotSim};
use nalgebra::{UnitQuaternion, Vector3};
use rand::RngExt;
use serde::{Deserialize, Serialize};

use crate::demonstrator::Demonstrator;
use crate::objects::{FreeBody, body_pos, subtree};
use crate::robot_init::{RobotInit, randomize_robot};
use crate::seeding::TaskRng;
use crate::task::{Failure, Task, TaskError, TaskSpec};
use cgp_env::spaces::Layout as FeatureLayout;
use parts::{Dirt, Sponge};

/// The registered `dish-wipe` task.
pub static DISH_WIPE: TaskSpec = TaskSpec {
    name: "dish-wipe",
    robot: "ur5e_dg5f",
    scene_file: "dish_wipe.xml",
    episode_secs: 30.0,
    demo_episodes: 100,
    success_rule: "at least 90 % of the plate's dirt cells cleared (a cell clears once the wiping \
                   work on it, sum of normal force x sliding speed x dt over the sponge-plate \
                   contacts in the cell, reaches 5 mJ), and the sponge resting on \
                   the table beside the plate: its centre outside the plate's foot ellipse grown by \
                   2 cm, slower than 5 cm/s, not touching the robot",
    randomization: "table height +-2 cm; plate centre x 0.53..0.59 m, y 0.01..0.07 m on the table \
                    top, yaw uniform in [-pi/2, pi/2]; sponge centre x 0.50..0.58 m, y -0.19..-0.15 m; \
                    robot end-effector +-2/2/1.5 cm and +-0.1 rad yaw around home, hand joints \
                    +-0.05 rad",
    make: || Box::new(DishWipe::new(DishWipeConfig::default())),
};

/// The plate's foot semi-axes in its own frame, m (assets/objects/dish.xml).
pub const DISH_FOOT_M: [f64; 2] = [0.10, 0.085];

/// Default wiping work that clears a cell, J.
pub const DEFAULT_CLEAN_WORK_J: f64 = 0.005;

/// The dish-wipe settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DishWipeConfig {
    /// Wiping work that clears a cell, J = N·m: Σ over the sponge–plate contacts in the
    /// cell of normal force × sliding speed × dt. Default CLEAN_WORK_J_DOC.
    pub clean_work_j: f64,
    /// Fraction of the cells that must be cleared, 0..1. Default 0.9 (the rule).
    pub clean_fraction: f64,
    /// Margin around the plate's foot ellipse the sponge's centre must be beyond, m.
    /// Default 2 cm.
    pub off_dish_margin_m: f64,
    /// Largest sponge speed counted as resting, m/s. Default 5 cm/s.
    pub rest_speed_mps: f64,
    /// Largest table-height offset, m. Default 2 cm (the issue's ±2 cm).
    pub table_height_m: f64,
    /// Plate centre x range on the table, m (world). Default 0.53..0.59.
    pub dish_x_m: [f64; 2],
    /// Plate centre y range, m (world). Default 0.01..0.07 (left of the sponge).
    pub dish_y_m: [f64; 2],
    /// Largest plate yaw, rad (the oval is symmetric under a half turn). Default π/2.
    pub dish_yaw_rad: f64,
    /// Sponge centre x range, m (world). Default 0.50..0.58.
    pub sponge_x_m: [f64; 2],
    /// Sponge centre y range, m (world). Default -0.19..-0.15 (clear of the plate).
    pub sponge_y_m: [f64; 2],
    /// Initial robot state ranges around home.
    #[serde(skip)]
    pub robot: RobotInit,
}

impl Default for DishWipeConfig {
    fn default() -> Self {
        Self {
            clean_work_j: DEFAULT_CLEAN_WORK_J,
            clean_fraction: 0.9,
            off_dish_margin_m: 0.02,
            rest_speed_mps: 0.05,
            table_height_m: 0.02,
            dish_x_m: [0.53, 0.59],
            dish_y_m: [0.01, 0.07],
            dish_yaw_rad: std::f64::consts::FRAC_PI_2,
            sponge_x_m: [0.50, 0.58],
            sponge_y_m: [-0.19, -0.15],
            robot: RobotInit::default(),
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

impl DishWipeConfig {
    /// Checks every setting.
    ///
    /// # Errors
    /// [`TaskError::BadSetting`] naming the first bad field.
    pub fn validate(&self) -> Result<(), TaskError> {
        let positive = [
            ("dish_wipe.clean_work_j", self.clean_work_j),
            ("dish_wipe.rest_speed_mps", self.rest_speed_mps),
        ];
        for (field, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(field, v, "must be finite and > 0"));
            }
        }
        if !(self.clean_fraction > 0.0 && self.clean_fraction <= 1.0) {
            return Err(bad(
                "dish_wipe.clean_fraction",
                self.clean_fraction,
                "must be in (0, 1]",
            ));
        }
        let nonneg = [
            ("dish_wipe.off_dish_margin_m", self.off_dish_margin_m),
            ("dish_wipe.table_height_m", self.table_height_m),
            ("dish_wipe.dish_yaw_rad", self.dish_yaw_rad),
        ];
        for (field, v) in nonneg {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(field, v, "must be finite and >= 0"));
            }
        }
        let ranges = [
            ("dish_wipe.dish_x_m", self.dish_x_m),
            ("dish_wipe.dish_y_m", self.dish_y_m),
            ("dish_wipe.sponge_x_m", self.sponge_x_m),
            ("dish_wipe.sponge_y_m", self.sponge_y_m),
        ];
        for (field, [lo, hi]) in ranges {
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err(bad(field, [lo, hi], "must be finite with min <= max"));
            }
        }
        Ok(())
    }
}

fn draw(rng: &mut TaskRng, [lo, hi]: [f64; 2]) -> f64 {
    if hi > lo {
        rng.random_range(lo..=hi)
    } else {
        lo
    }
}

/// Ids resolved in [`Task::bind`].
#[derive(Debug, Clone)]
struct Bound {
    table: BodyId,
    table_pos0: [f64; 3],
    dish: FreeBody,
    dish_geom: GeomId,
    dish_z0: f64,
    sponge: Sponge,
    sponge_centre0: Vector3<f64>,
    robot_body: Vec<bool>,
    dirt: Dirt,
}

/// What reset drew, for the demonstrator and the reports.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Layout {
    /// Table top height, m.
    pub table_z_m: f64,
    /// Plate centre (x, y), m, and yaw, rad.
    pub dish: [f64; 3],
    /// Sponge centre at rest, m.
    pub sponge: [f64; 3],
}

/// The dish-wipe task.
#[derive(Debug, Clone)]
pub struct DishWipe {
    config: DishWipeConfig,
    bound: Option<Bound>,
    layout: Layout,
    peak_press_n: f64,
}

impl DishWipe {
    /// A task with `config` (validated at [`Task::bind`]).
    pub fn new(config: DishWipeConfig) -> Self {
        Self {
            config,
            bound: None,
            layout: Layout {
                table_z_m: 0.0,
                dish: [0.0; 3],
                sponge: [0.0; 3],
            },
            peak_press_n: 0.0,
        }
    }

    /// The settings.
    pub fn config(&self) -> &DishWipeConfig {
        &self.config
    }

    /// What the last reset drew.
    pub fn layout(&self) -> Layout {
        self.layout
    }

    fn bound(&self) -> &Bound {
        // bind() runs before any other hook (TaskEnv::with_task).
        self.bound
            .as_ref()
            .unwrap_or_else(|| unreachable!("dish-wipe used before bind"))
    }

    /// The fraction of the dirt cleared so far.
    pub fn cleared_fraction(&self) -> f64 {
        self.bound
            .as_ref()
            .map_or(0.0, |b| b.dirt.cleared_fraction())
    }

    /// Marks every dirt cell cleared (tests construct clean states with it).
    pub fn clear_all(&mut self, env: &mut RobotSim) {
        if let Some(b) = &mut self.bound {
            for k in 0..b.dirt.cleared.len() {
                let c = b.dirt.centres[k];
                let (p, q) = (b.dish.pos(env.sim()), b.dish.quat(env.sim()));
                b.dirt.clear_near(env.sim_mut(), &p, &q, &(p + q * c), 1e-6);
            }
        }
    }

    /// The sponge's centre in the plate's frame, normalised by the foot ellipse grown by
    /// the margin: > 1 means off the plate.
    fn off_dish_measure(&self, env: &RobotSim) -> f64 {
        let b = self.bound();
        let sim = env.sim();
        let local = b
            .dish
            .quat(sim)
            .inverse_transform_vector(&(b.sponge.centre(sim) - b.dish.pos(sim)));
        let m = self.config.off_dish_margin_m;
        ((local.x / (DISH_FOOT_M[0] + m)).powi(2) + (local.y / (DISH_FOOT_M[1] + m)).powi(2)).sqrt()
    }

    fn held(&self, env: &RobotSim) -> bool {
        let b = self.bound();
        let model = env.sim().model();
        env.sim().data().contact().iter().any(|c| {
            b.sponge.in_contact(c.flex)
                && c.geom.iter().any(|&g| {
                    usize::try_from(g)
                        .ok()
                        .and_then(|g| usize::try_from(model.geom_bodyid()[g]).ok())
                        .is_some_and(|body| b.robot_body[body])
                })
        })
    }

    fn dropped(&self, env: &RobotSim) -> Option<String> {
        let b = self.bound();
        let c = b.sponge.centre(env.sim());
        (c.z < self.layout.table_z_m - 0.05).then(|| {
            format!(
                "sponge centre at z {:.3} m, table top {:.3} m",
                c.z, self.layout.table_z_m
            )
        })
    }
}

impl Task for DishWipe {
    fn spec(&self) -> &'static TaskSpec {
        &DISH_WIPE
    }

    fn config(&self) -> serde_json::Value {
        serde_json::to_value(&self.config).unwrap_or(serde_json::Value::Null)
    }

    fn bind(&mut self, env: &RobotSim) -> Result<(), TaskError> {
        self.config.validate()?;
        let sim = env.sim();
        let table = sim.body_id("table")?;
        let dish = FreeBody::new(sim, "dish")?;
        let sponge = Sponge::new(sim, "sponge")?;
        let robot_root = sim.body_id("ur5e_base")?;
        let mut robot_body = vec![false; sim.model().body_parentid().len()];
        for b in subtree(sim, robot_root) {
            robot_body[b.index()] = true;
        }
        self.bound = Some(Bound {
            table,
            table_pos0: sim.model().body_pos()[table.index()],
            dish_z0: dish.pos(sim).z,
            dish,
            dish_geom: sim.geom_id("dish_plate")?,
            sponge_centre0: sponge.centre(sim),
            sponge,
            robot_body,
            dirt: Dirt::new(sim, "dish_dirt_")?,
        });
        Ok(())
    }

    fn reset(&mut self, env: &mut RobotSim, rng: &mut TaskRng) -> Result<(), TaskError> {
        let cfg = self.config.clone();
        randomize_robot(env, &cfg.robot, rng, DISH_WIPE.name)?;
        let dz = draw(rng, [-cfg.table_height_m, cfg.table_height_m]);
        let dish = [
            draw(rng, cfg.dish_x_m),
            draw(rng, cfg.dish_y_m),
            draw(rng, [-cfg.dish_yaw_rad, cfg.dish_yaw_rad]),
        ];
        let sponge_xy = [draw(rng, cfg.sponge_x_m), draw(rng, cfg.sponge_y_m)];
        let Some(b) = self.bound.as_mut() else {
            return Err(TaskError::Reset {
                task: DISH_WIPE.name,
                reason: "reset before bind".to_owned(),
            });
        };
        let [tx, ty, tz] = b.table_pos0;
        let sim = env.sim_mut();
        sim.set_static_body_pos(b.table, [tx, ty, tz + dz])?;
        let quat = UnitQuaternion::from_euler_angles(0.0, 0.0, dish[2]);
        b.dish
            .set_pose(sim, Vector3::new(dish[0], dish[1], b.dish_z0 + dz), quat);
        let offset =
            Vector3::new(sponge_xy[0], sponge_xy[1], b.sponge_centre0.z + dz) - b.sponge_centre0;
        b.sponge.place(sim, offset);
        b.dirt.reset(sim)?;
        sim.forward();
        let sponge = b.sponge.centre(sim);
        self.layout = Layout {
            table_z_m: tz + dz,
            dish,
            sponge: sponge.into(),
        };
        self.peak_press_n = 0.0;
        Ok(())
    }

    fn after_physics_step(&mut self, env: &mut RobotSim) {
        let Some(b) = self.bound.as_mut() else { return };
        let sim = env.sim_mut();
        let dish_geom = i32::try_from(b.dish_geom.index()).unwrap_or(-1);
        let dt = sim.timestep_secs();
        // The sponge's sliding velocity over the plate (its centroid's, so a twist about
        // the normal is not counted).
        let slip = b.sponge.velocity_mps(sim) - b.dish.velocity_mps(sim);
        let mut wipes: Vec<(Vector3<f64>, f64)> = Vec::new();
        let mut total = 0.0;
        for (i, c) in sim.data().contact().iter().enumerate() {
            if !(b.sponge.in_contact(c.flex) && (c.geom[0] == dish_geom || c.geom[1] == dish_geom))
            {
                continue;
            }
            let normal_n = sim.data().contact_force(i)[0].abs();
            total += normal_n;
            let n = Vector3::new(c.frame[0], c.frame[1], c.frame[2]);
            let tangential = (slip - n * slip.dot(&n)).norm();
            wipes.push((Vector3::from(c.pos), normal_n * tangential * dt));
        }
        self.peak_press_n = self.peak_press_n.max(total);
        let (p, q) = (b.dish.pos(sim), b.dish.quat(sim));
        for (point, work_j) in &wipes {
            b.dirt
                .add_work(sim, (&p, &q), point, *work_j, self.config.clean_work_j);
        }
    }

    fn success(&self, env: &RobotSim) -> bool {
        let b = self.bound();
        let sim = env.sim();
        self.cleared_fraction() >= self.config.clean_fraction
            && self.dropped(env).is_none()
            && self.off_dish_measure(env) > 1.0
            && b.sponge.speed_mps(sim) < self.config.rest_speed_mps
            && b.sponge.bottom_z(sim) < self.layout.table_z_m + 0.02
            && !self.held(env)
    }

    fn failure(&self, env: &RobotSim) -> Option<Failure> {
        if let Some(why) = self.dropped(env) {
            return Some(Failure::new("dropped", why));
        }
        let b = self.bound();
        let p = b.dish.pos(env.sim());
        let moved =
            (p.xy() - Vector3::new(self.layout.dish[0], self.layout.dish[1], 0.0).xy()).norm();
        (moved > 0.05).then(|| Failure::new("dish_moved", format!("the plate slid {moved:.3} m")))
    }

    fn shortfall(&self, env: &RobotSim) -> String {
        let frac = self.cleared_fraction();
        if frac < self.config.clean_fraction {
            return format!(
                "dirty: {:.0} % of the dirt cleared, {:.0} % needed",
                100.0 * frac,
                100.0 * self.config.clean_fraction
            );
        }
        if self.off_dish_measure(env) <= 1.0 {
            return "sponge left on the dish: clean, but the sponge's centre is within the plate's rim plus margin".to_owned();
        }
        if self.held(env) {
            return "sponge still held by the hand".to_owned();
        }
        "sponge not resting on the table".to_owned()
    }

    /// The dish centre and the sponge centre (world, m; the dish is round, so its
    /// position is its pose) and the fraction of the dirt cleared so far.
    fn object_state_layout(&self) -> FeatureLayout {
        FeatureLayout::new(&[
            ("dish_centre_world_m", 3),
            ("sponge_centre_world_m", 3),
            ("dirt_cleared_fraction", 1),
        ])
    }

    fn object_state(&self, env: &RobotSim) -> Vec<f64> {
        let Some(b) = self.bound.as_ref() else {
            return vec![0.0; self.object_state_layout().dim()];
        };
        let d = b.dish.pos(env.sim());
        let s = b.sponge.centre(env.sim());
        vec![d.x, d.y, d.z, s.x, s.y, s.z, b.dirt.cleared_fraction()]
    }

    fn metrics(&self, env: &RobotSim) -> serde_json::Value {
        let b = self.bound();
        serde_json::json!({
            "cleared_fraction": self.cleared_fraction(),
            "cell_work_j": self.bound.as_ref().map(|b| b.dirt.work_j.clone()),
            "peak_press_n": self.peak_press_n,
            "sponge_off_dish": self.off_dish_measure(env),
            "sponge": <[f64; 3]>::from(b.sponge.centre(env.sim())),
        })
    }

    fn demonstrator(&self, env: &RobotSim, rng: &mut TaskRng) -> Box<dyn Demonstrator> {
        let b = self.bound();
        Box::new(demo::WipeDemo::new(
            env,
            self.layout,
            (b.sponge.clone(), b.dish, b.dirt.clone()),
            rng,
        ))
    }
}

/// The table body's current top height, m (for tests).
pub fn table_top_z(env: &RobotSim) -> Option<f64> {
    env.sim()
        .body_id("table")
        .ok()
        .map(|t| body_pos(env.sim(), t).z)
}
