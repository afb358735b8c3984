//! The dish-wipe demonstrator: pinch the sponge between the thumb (behind it) and the
//! index, middle and ring fingers (in front), lift it onto the plate, press it down by
//! commanding the compliant arm below the contact height and wipe a raster of passes that
//! covers the dirt, then carry it back beside the plate, let go and retract.
//!
//! Per episode the rng varies the raster's offset, the pressing depth, the squeeze, the
//! put-down spot and the timing.

use cgp_env::RobotSim;
use cgp_env::control::Target;
use cgp_env::kinematics::{IkConfig, Kinematics};
use nalgebra::{UnitQuaternion, Vector3};
use rand::RngExt;

use super::Layout;
use super::parts::Sponge;
use crate::demonstrator::{Demonstrator, WaypointScript};
use crate::seeding::TaskRng;

/// Sponge centre ahead of the end-effector along the fingers (world +x) when grasped, m.
const GRASP_AHEAD_M: f64 = 0.097;
/// End-effector height above the sponge centre when grasped (the palm presses the top), m.
const GRASP_DZ_M: f64 = 0.042;
/// Little-finger joints straightened (palm fold, spread, flexion).
const LITTLE_FLAT: [f64; 4] = [0.0, 0.0, -0.1, 0.0];
/// Sponge half length along x, m (with the vertex radius).
const SPONGE_HALF_M: f64 = 0.025;
/// Plate top height above the table, m.
const DISH_TOP_M: f64 = 0.012;
/// Sponge vertex radius, m.
const SPONGE_RADIUS_M: f64 = 0.005;

/// The scripted dish-wipe demonstrator.
pub struct WipeDemo {
    script: WaypointScript,
    phase: &'static str,
    sponge: Sponge,
    /// Plate top height, m (world).
    dish_top_z_m: f64,
    /// Commanded depth below the contact height while pressing, m.
    depth_m: f64,
}

/// Hand joints putting the thumb tip at `thumb` and the index, middle and ring tips at
/// `fingers` ((x ahead, z) of the end-effector, m, palm down), with the little finger
/// straightened out of the way (IK on the home arm, from home).
fn hand_for(env: &RobotSim, thumb: [f64; 2], fingers: [f64; 2]) -> Vec<f64> {
    let robot = env.robot();
    let mut q0 = robot.home_hand().to_vec();
    q0[16..20].copy_from_slice(&LITTLE_FLAT);
    let Ok(mut kin) = Kinematics::new(env.sim(), robot) else {
        return q0;
    };
    let arm = robot.home_arm().to_vec();
    let (pos, _) = kin.ee_pose(&arm, &q0);
    let at = |[x, z]: [f64; 2], y: f64| Some(pos + Vector3::new(x, y, z));
    let targets = [at(thumb, 0.012), at(fingers, 0.024), at(fingers, 0.0), at(fingers, -0.024), None];
    kin.solve_fingertips(&arm, &q0, &targets, &IkConfig::default()).q
}

impl WipeDemo {
    /// A demonstration for the episode `layout` (privileged: the drawn poses).
    pub fn new(env: &RobotSim, layout: Layout, sponge: Sponge, rng: &mut TaskRng) -> Self {
        let start = env.controller().target().clone();
        let down = palm_down(env);
        let open = hand_for(env, [GRASP_AHEAD_M - SPONGE_HALF_M - 0.013, -0.03], [GRASP_AHEAD_M + SPONGE_HALF_M + 0.045, -0.02]);
        let squeeze = rng.random_range(0.007..0.010);
        let closed = hand_for(env, [GRASP_AHEAD_M - SPONGE_HALF_M + squeeze, -0.027], [GRASP_AHEAD_M + SPONGE_HALF_M - squeeze, -0.042]);
        let depth = rng.random_range(0.012..0.018);
        let pace = rng.random_range(0.9..1.1);
        let s = Vector3::from(layout.sponge);
        let grasp = Vector3::new(s.x - GRASP_AHEAD_M, s.y, s.z + GRASP_DZ_M);
        let t = |hand: &Vec<f64>, p: Vector3<f64>| Target { ee_pos: p, ee_quat: down, hand_qpos: hand.clone() };
        let up = Vector3::new(0.0, 0.0, 0.07);
        let mut sc = WaypointScript::new(start)
            .then("approach", t(&open, grasp + up), 2.0 * pace)
            .then("descend", t(&open, grasp), 1.2 * pace)
            .then("close", t(&closed, grasp), 1.0 * pace)
            .then("settle", t(&closed, grasp), 0.4)
            .then("lift", t(&closed, grasp + up), 1.0 * pace);
        // Wipe: the ee sits GRASP_AHEAD_M behind the sponge centre.
        let c = Vector3::new(layout.dish[0] - GRASP_AHEAD_M, layout.dish[1], 0.0);
        let press_z = grasp.z + DISH_TOP_M - depth;
        let phase_y = rng.random_range(-0.008..0.008);
        let phase_x = rng.random_range(-0.006..0.006);
        let rows = [-0.05, -0.017, 0.017, 0.05];
        let reach = 0.045;
        let first = Vector3::new(c.x - reach + phase_x, c.y + rows[0] + phase_y, press_z);
        sc.push("carry", t(&closed, Vector3::new(first.x, first.y, grasp.z + 0.07)), 1.5 * pace);
        sc.push("press", t(&closed, first), 1.0 * pace);
        for (k, row) in rows.iter().enumerate() {
            let y = c.y + row + phase_y;
            let (x0, x1) = if k % 2 == 0 { (-reach, reach) } else { (reach, -reach) };
            if k > 0 {
                sc.push("shift", t(&closed, Vector3::new(c.x + x0 + phase_x, y, press_z)), 0.6 * pace);
            }
            sc.push("wipe", t(&closed, Vector3::new(c.x + x1 + phase_x, y, press_z)), 1.4 * pace);
        }
        let last = sc.last().ee_pos;
        sc.push("raise", t(&closed, Vector3::new(last.x, last.y, grasp.z + 0.07)), 1.0 * pace);
        let place = grasp
            + Vector3::new(rng.random_range(-0.01..0.01), rng.random_range(-0.015..0.005), 0.0);
        sc.push("to_side", t(&closed, place + up), 1.5 * pace);
        sc.push("set_down", t(&closed, place + Vector3::new(0.0, 0.0, -0.003)), 1.0 * pace);
        sc.push("release", t(&open, place), 0.8 * pace);
        sc.push("retract", t(&open, place + Vector3::new(0.0, 0.0, 0.12)), 1.2 * pace);
        Self { script: sc, phase: "start", sponge, dish_top_z_m: layout.table_z_m + DISH_TOP_M, depth_m: depth }
    }
}

/// The palm-down, fingers-forward orientation of home.
fn palm_down(env: &RobotSim) -> UnitQuaternion<f64> {
    let robot = env.robot();
    Kinematics::new(env.sim(), robot)
        .map(|mut k| k.ee_pose(robot.home_arm(), robot.home_hand()).1)
        .unwrap_or_else(|_| env.controller().target().ee_quat)
}

impl Demonstrator for WipeDemo {
    fn act(&mut self, env: &RobotSim, step: usize) -> Target {
        let (mut target, phase) = self.script.at(0.2 * (step as f64 + 1.0));
        self.phase = phase;
        if matches!(phase, "press" | "wipe" | "shift") {
            // Press by a set depth below the height where the sponge meets the plate,
            // measured now (the sponge may have slipped in the grasp).
            let ee_z = env.robot().ee_pose(env.sim()).0.z;
            let gap = self.sponge.bottom_z(env.sim()) - SPONGE_RADIUS_M - self.dish_top_z_m;
            let z = ee_z - gap.max(0.0) - self.depth_m;
            target.ee_pos.z = if phase == "press" { target.ee_pos.z.max(z) } else { z };
        }
        target
    }

    fn phase(&self) -> &str {
        self.phase
    }
}
