//! The egg task's scripted demonstrator: a top-down fingertip grasp with the thumb
//! opposing the index, middle and ring fingers across the egg's width, a squeeze
//! regulated on the measured contact force (the "micro-adjustments"), a lift and a hold.
//!
//! The grasp shape is solved once per episode by fingertip IK in the palm frame: the egg
//! lies with its long axis along the finger row; the fingertips are placed on the egg's
//! surface (contact), 2.5 cm outside it (open) and 1 cm inside it (deep). Hand targets
//! move along contact → deep by `squeeze_m`; because the hand is compliant, that depth is
//! a force command. Every policy step the squeeze is raised while the strongest finger
//! force is below the episode's target force and backed off above it.

use cgp_env::control::Target;
use cgp_env::kinematics::{IkConfig, Kinematics};
use cgp_env::{BodyId, RobotSim};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use rand::RngExt;

use super::EGG_RADIUS_M;
use super::config::EggConfig;
use super::shell::{EggShell, strongest};
use crate::demonstrator::{Demonstrator, lerp_target};
use crate::seeding::TaskRng;

/// Half-lengths of the egg toward its pointy (+x) and blunt (−x) ends, m.
const HALF_LENGTH_M: [f64; 2] = [0.031, 0.026];
/// The centre of mass lies this far from the egg centre toward the pointy end, m
/// (two half-ellipsoids: 3 (a_pointy - a_blunt) / 8).
const COM_OFFSET_M: f64 = 3.0 * (HALF_LENGTH_M[0] - HALF_LENGTH_M[1]) / 8.0;
/// Depth of the "deep" IK shape inside the egg surface, m.
const DEEP_M: f64 = 0.01;
/// Fingertips stand this far outside the egg surface in the open shape, m.
const OPEN_M: f64 = 0.025;
/// Most the squeeze may reach, m (target depth inside the surface).
const MAX_SQUEEZE_M: f64 = 0.012;

/// The per-episode variation of the demonstration.
#[derive(Debug, Clone)]
struct Plan {
    approach_secs: f64,
    descend_secs: f64,
    close_secs: f64,
    squeeze_secs: f64,
    lift_secs: f64,
    /// Pre-grasp height above the grasp pose, m.
    above_m: f64,
    /// Lift height, m.
    lift_m: f64,
    /// The egg centre in the palm frame (x palm normal, y finger row, z fingers), m.
    palm_offset_m: Vector3<f64>,
    /// Target strongest finger force, N.
    force_n: f64,
    /// How far below the egg's equator the fingertips press (cradling it), m.
    below_m: f64,
}

impl Plan {
    fn draw(rng: &mut TaskRng) -> Self {
        let mut u = |lo: f64, hi: f64| rng.random_range(lo..=hi);
        Self {
            approach_secs: u(1.6, 2.0),
            descend_secs: u(0.9, 1.2),
            close_secs: u(0.8, 1.0),
            squeeze_secs: u(1.0, 1.2),
            lift_secs: u(1.2, 1.5),
            above_m: u(0.07, 0.09),
            lift_m: u(0.09, 0.11),
            palm_offset_m: Vector3::new(u(0.086, 0.094), u(-0.002, 0.006), u(0.111, 0.119)),
            force_n: u(2.0, 3.0),
            below_m: u(0.008, 0.012),
        }
    }
}

/// The hand shapes of the grasp.
#[derive(Debug, Clone)]
struct GraspShape {
    open: Vec<f64>,
    contact: Vec<f64>,
    deep: Vec<f64>,
}

impl GraspShape {
    /// Hand joints `squeeze_m` inside the contact shape (linear in joint space).
    fn squeezed(&self, squeeze_m: f64) -> Vec<f64> {
        let s = squeeze_m / DEEP_M;
        self.contact
            .iter()
            .zip(&self.deep)
            .map(|(c, d)| c + s * (d - c))
            .collect()
    }
}

/// The world orientation of the end-effector at home yawed by `yaw`: palm normal (ee x)
/// down, finger row (ee y) horizontal, fingers (ee z) along (cos yaw, sin yaw, 0).
fn palm_down(yaw: f64) -> UnitQuaternion<f64> {
    let (s, c) = yaw.sin_cos();
    let m = Matrix3::from_columns(&[
        Vector3::new(0.0, 0.0, -1.0),
        Vector3::new(-s, c, 0.0),
        Vector3::new(c, s, 0.0),
    ]);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m))
}

/// Fingertip targets (thumb, index, middle, ring; the little finger keeps its shape) in
/// the palm frame for an egg at `g` with its pointy end toward palm `+y·pointy`, on the
/// egg's surface `below_m` below its equator (farther from the palm), each `inward_m`
/// inside the surface (negative: outside).
fn tip_targets(g: &Vector3<f64>, pointy: f64, below_m: f64, inward_m: f64) -> [Vector3<f64>; 4] {
    // half-width of the egg's section at `dy` along its axis, `below_m` under the equator
    let half_width = |dy: f64| {
        let a = if dy * pointy >= 0.0 {
            HALF_LENGTH_M[0]
        } else {
            HALF_LENGTH_M[1]
        };
        let r = EGG_RADIUS_M * (1.0 - (dy / a).powi(2)).max(0.0).sqrt();
        (r * r - below_m * below_m).max(0.0).sqrt()
    };
    let x = g.x + below_m;
    // thumb and middle finger pinch through the centre of mass, so gravity does not
    // twist the egg about the pinch axis; index and ring flank them
    let com = pointy * COM_OFFSET_M;
    let finger = |dy: f64| Vector3::new(x, g.y + dy, g.z + half_width(dy) - inward_m);
    [
        Vector3::new(x, g.y + com, g.z - half_width(com) + inward_m),
        finger(com + 0.02),
        finger(com),
        finger(com - 0.02),
    ]
}

/// Solves the open, contact and deep hand shapes with the arm at home.
fn solve_shape(env: &RobotSim, plan: &Plan, pointy: f64) -> Option<GraspShape> {
    let robot = env.robot();
    let mut kin = Kinematics::new(env.sim(), robot).ok()?;
    let (p_home, q_home) = kin.ee_pose(robot.home_arm(), robot.home_hand());
    let r_home = q_home.to_rotation_matrix();
    let config = IkConfig {
        max_iters: 600,
        ..IkConfig::default()
    };
    // the little finger takes no part: straightened along the palm, well above the egg
    let mut hand0 = robot.home_hand().to_vec();
    let little = hand0.len().saturating_sub(4);
    hand0[little..].fill(0.0);
    let mut solve = |inward_m: f64| {
        let t = tip_targets(&plan.palm_offset_m, pointy, plan.below_m, inward_m);
        let world: Vec<Option<Vector3<f64>>> = t
            .iter()
            .map(|p| Some(p_home + r_home * p))
            .chain([None])
            .collect();
        kin.solve_fingertips(robot.home_arm(), &hand0, &world, &config)
            .q
    };
    Some(GraspShape {
        open: solve(-OPEN_M),
        contact: solve(0.0),
        deep: solve(DEEP_M),
    })
}

/// The scripted egg demonstrator.
#[derive(Debug, Clone)]
pub struct EggDemo {
    shell: EggShell,
    hand: Vec<BodyId>,
    break_force_n: f64,
    plan: Plan,
    shape: Option<GraspShape>,
    start: Target,
    ee_quat: UnitQuaternion<f64>,
    /// The grasp pose's end-effector position, frozen when the fingers start closing.
    grasp_pos: Option<Vector3<f64>>,
    squeeze_m: f64,
    /// The egg pose in the palm frame when the lift started (centre m, orientation).
    held_at: Option<(Vector3<f64>, UnitQuaternion<f64>)>,
    /// The largest slip from there that has been answered with more squeeze
    /// (centre m + rotation rad × 0.02 m).
    slip_answered_m: f64,
    phase: &'static str,
}

impl EggDemo {
    /// Plans the demonstration for the episode just reset.
    pub fn new(
        env: &RobotSim,
        shell: EggShell,
        hand: Vec<BodyId>,
        config: &EggConfig,
        rng: &mut TaskRng,
    ) -> Self {
        let plan = Plan::draw(rng);
        let axis = shell.quat(env.sim()) * Vector3::x();
        // finger row (palm y) along the egg's long axis, with the least yaw from home
        let mut yaw = axis.y.atan2(axis.x) - std::f64::consts::FRAC_PI_2;
        while yaw > std::f64::consts::FRAC_PI_2 {
            yaw -= std::f64::consts::PI;
        }
        while yaw < -std::f64::consts::FRAC_PI_2 {
            yaw += std::f64::consts::PI;
        }
        let ee_quat = palm_down(yaw);
        let pointy = (ee_quat * Vector3::y()).dot(&axis).signum();
        let shape = solve_shape(env, &plan, pointy);
        Self {
            shell,
            hand,
            break_force_n: config.break_force_n(),
            plan,
            shape,
            start: env.controller().target().clone(),
            ee_quat,
            grasp_pos: None,
            squeeze_m: 0.0,
            held_at: None,
            slip_answered_m: 0.0,
            phase: "approach",
        }
    }

    /// The grasp end-effector position for the egg where it is now.
    fn grasp_pos_now(&self, env: &RobotSim) -> Vector3<f64> {
        self.shell.centre(env.sim()) - (self.ee_quat * self.plan.palm_offset_m)
    }

    /// The strongest contact force a hand body applies to the egg, N.
    fn finger_force_n(&self, env: &RobotSim) -> f64 {
        let loads = self.shell.loads(env.sim());
        strongest(loads.into_iter().filter(|l| self.hand.contains(&l.body)))
            .map_or(0.0, |l| l.force_n)
    }

    /// The egg pose in the palm frame (centre m, orientation).
    fn egg_in_palm(&self, env: &RobotSim) -> (Vector3<f64>, UnitQuaternion<f64>) {
        let (pos, quat) = env.robot().ee_pose(env.sim());
        let inv = quat.inverse();
        (
            inv * (self.shell.centre(env.sim()) - pos),
            inv * self.shell.quat(env.sim()),
        )
    }

    /// Adjusts the squeeze toward the target force, and squeezes more when the egg slips
    /// in the hand (once `lifting`).
    fn regulate(&mut self, env: &RobotSim, up_m: f64, lifting: bool) {
        let f = self.finger_force_n(env);
        let target = self.plan.force_n;
        if f > 0.75 * self.break_force_n {
            self.squeeze_m -= 0.002;
        } else if f > 1.4 * target {
            self.squeeze_m -= 0.0005;
        } else if f < 0.8 * target {
            self.squeeze_m += up_m;
        }
        if lifting {
            let (pos, rot) = self.egg_in_palm(env);
            let (pos0, rot0) = *self.held_at.get_or_insert((pos, rot));
            // a twist of the egg moves its ends by ~2 cm per radian at the fingertips
            let slip = (pos - pos0).norm() + 0.02 * rot.angle_to(&rot0);
            if slip > self.slip_answered_m + 0.001 && f < 0.6 * self.break_force_n {
                self.slip_answered_m = slip;
                self.squeeze_m += 0.001;
            }
        }
        self.squeeze_m = self.squeeze_m.clamp(0.0, MAX_SQUEEZE_M);
    }

    fn target(&self, pos: Vector3<f64>, hand: Vec<f64>) -> Target {
        Target {
            ee_pos: pos,
            ee_quat: self.ee_quat,
            hand_qpos: hand,
        }
    }
}

/// Smooth 0 → 1 ramp over `[0, 1]`.
fn smooth(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * (3.0 - 2.0 * s)
}

impl Demonstrator for EggDemo {
    fn act(&mut self, env: &RobotSim, step: usize) -> Target {
        let Some(shape) = self.shape.clone() else {
            self.phase = "no grasp shape";
            return self.start.clone();
        };
        let period = env.controller().steps_per_policy() as f64 * env.sim().timestep_secs();
        // the target is reached at the end of this policy period
        let t = (step + 1) as f64 * period;
        let p = self.plan.clone();
        let up = Vector3::new(0.0, 0.0, 1.0);
        let t_desc = p.approach_secs;
        let t_close = t_desc + p.descend_secs;
        let t_squeeze = t_close + p.close_secs;
        let t_lift = t_squeeze + p.squeeze_secs;
        if t < t_close {
            let grasp = self.grasp_pos_now(env);
            let above = grasp + up * p.above_m;
            if t < t_desc {
                self.phase = "approach";
                let goal = self.target(above, shape.open.clone());
                return lerp_target(&self.start, &goal, smooth(t / t_desc));
            }
            self.phase = "descend";
            let s = smooth((t - t_desc) / p.descend_secs);
            return self.target(above.lerp(&grasp, s), shape.open.clone());
        }
        let grasp = match self.grasp_pos {
            Some(g) => g,
            None => *self.grasp_pos.insert(self.grasp_pos_now(env)),
        };
        if t < t_squeeze {
            self.phase = "close";
            let s = smooth((t - t_close) / p.close_secs);
            let hand = shape
                .open
                .iter()
                .zip(&shape.contact)
                .map(|(o, c)| o + s * (c - o))
                .collect();
            return self.target(grasp, hand);
        }
        let (pos, up_m, lifting) = if t < t_lift {
            self.phase = "squeeze";
            (grasp, 0.001, false)
        } else {
            let s = smooth((t - t_lift) / p.lift_secs);
            self.phase = if s < 1.0 { "lift" } else { "hold" };
            (grasp + up * (p.lift_m * s), 0.0005, true)
        };
        self.regulate(env, up_m, lifting);
        self.target(pos, shape.squeezed(self.squeeze_m))
    }

    fn phase(&self) -> &str {
        self.phase
    }
}

/// Holds the current target (when the task is not bound).
#[derive(Debug, Clone)]
pub struct Hold(pub Target);

impl Demonstrator for Hold {
    fn act(&mut self, _env: &RobotSim, _step: usize) -> Target {
        self.0.clone()
    }
}
