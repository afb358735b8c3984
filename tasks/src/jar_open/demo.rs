//! The jar-open task's scripted demonstrator: a palm-down fingertip grasp around the lid's
//! rim (thumb opposite the middle finger, index and ring to either side), then repeated
//! strokes of grasp – twist – release – rotate back, each turning the lid counter-clockwise
//! (seen from above) by the arm's yaw range over the jar, until the thread lets go; then it
//! lifts the lid clear, carries it to the side of the jar and lets it drop on the table.
//!
//! Everything is closed loop at the policy rate on privileged state: each stroke's grasp is
//! placed on the lid where it is then (it rises 3 mm per turn), the strokes go on until the
//! lid comes free (however many a slipping grip takes), and the carry direction is chosen
//! by IK at that moment. The hand shapes are solved once by fingertip IK in the palm frame:
//! the fingertip domes on the lid's grip band (contact), `squeeze_m` inside it (the grip
//! force: the hand is compliant) and 1.8 cm outside it (open); to turn back, the fingers go
//! up to the robot's home hand shape, well above the lid. The yaw stroke is the widest the
//! arm reaches over this jar with a 0.15 rad joint margin, found by IK when the episode
//! starts (about 1.5–2 rad, so one turn takes three to five strokes).

use cgp_env::RobotSim;
use cgp_env::control::Target;
use cgp_env::kinematics::{IkConfig, Kinematics};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use rand::RngExt;

use super::jar::{Jar, LID_RADIUS_M};
use crate::demonstrator::{Demonstrator, lerp_target};
use crate::seeding::TaskRng;

/// Radius of a Digit360 dome (the fingertip site is its centre), m.
const DOME_RADIUS_M: f64 = 0.012;
/// Depth of the "deep" IK shape inside the rim, m.
const DEEP_M: f64 = 0.012;
/// Fingertips stand this far outside the grip band in the open shape, m.
const OPEN_M: f64 = 0.018;
/// The fingertips press the grip band this far below the lid's origin, m.
const GRIP_BELOW_ORIGIN_M: f64 = 0.017;
/// Smallest arm joint margin accepted for a stroke's yaw or the carry pose, rad.
const MARGIN_RAD: f64 = 0.15;
/// The open hand is raised this far while it releases and turns back, m.
const CLEAR_M: f64 = 0.025;
/// How far the lid is carried to the side of the jar before it is let go, m.
const CARRY_M: f64 = 0.12;
/// The lid is lowered this much while it is carried to the side, m (it is let go about
/// 4 cm above the rim's height and falls to the table).
const CARRY_DOWN_M: f64 = 0.03;

/// The per-episode variation of the demonstration.
#[derive(Debug, Clone)]
struct Plan {
    approach_secs: f64,
    descend_secs: f64,
    close_secs: f64,
    twist_secs: f64,
    release_secs: f64,
    return_secs: f64,
    lift_secs: f64,
    carry_secs: f64,
    /// Pre-grasp height above the grasp pose, m.
    above_m: f64,
    /// Lift height of the freed lid, m.
    lift_m: f64,
    /// The grip point (lid axis, grip height) in the palm frame (x palm normal, y finger
    /// row, z fingers), m.
    palm_offset_m: Vector3<f64>,
    /// Squeeze depth of the fingertips inside the rim, m.
    squeeze_m: f64,
    /// Index and ring angle around the rim from the middle finger, rad.
    spread_rad: f64,
}

impl Plan {
    fn draw(rng: &mut TaskRng) -> Self {
        let mut u = |lo: f64, hi: f64| rng.random_range(lo..=hi);
        Self {
            approach_secs: u(1.6, 2.0),
            descend_secs: u(0.6, 0.8),
            close_secs: u(0.4, 0.6),
            twist_secs: u(1.3, 1.6),
            release_secs: 0.4,
            return_secs: u(0.8, 1.0),
            lift_secs: u(0.8, 1.0),
            carry_secs: u(0.8, 1.0),
            above_m: u(0.05, 0.07),
            lift_m: u(0.06, 0.07),
            palm_offset_m: Vector3::new(u(0.080, 0.088), u(-0.003, 0.003), u(0.042, 0.050)),
            squeeze_m: u(0.007, 0.010),
            spread_rad: u(0.9, 1.1),
        }
    }
}

/// The hand shapes of the grasp.
#[derive(Debug, Clone)]
struct Shapes {
    /// Fingers lifted well above the lid (the robot's home hand), for turning back.
    clear: Vec<f64>,
    open: Vec<f64>,
    contact: Vec<f64>,
    deep: Vec<f64>,
}

impl Shapes {
    fn squeezed(&self, squeeze_m: f64) -> Vec<f64> {
        let s = squeeze_m / DEEP_M;
        self.contact
            .iter()
            .zip(&self.deep)
            .map(|(c, d)| c + s * (d - c))
            .collect()
    }
}

/// The world orientation of a palm-down end-effector yawed by `yaw`: palm normal (ee x)
/// down, finger row (ee y) horizontal, fingers (ee z) along (cos yaw, sin yaw, 0).
pub fn palm_down(yaw: f64) -> UnitQuaternion<f64> {
    let (s, c) = yaw.sin_cos();
    let m = Matrix3::from_columns(&[
        Vector3::new(0.0, 0.0, -1.0),
        Vector3::new(-s, c, 0.0),
        Vector3::new(c, s, 0.0),
    ]);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m))
}

fn smooth(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * (3.0 - 2.0 * s)
}

/// Solves the open, contact and deep hand shapes (palm frame, arm at home).
fn solve_shapes(env: &RobotSim, plan: &Plan) -> Option<Shapes> {
    let robot = env.robot();
    let mut kin = Kinematics::new(env.sim(), robot).ok()?;
    let (p_home, q_home) = kin.ee_pose(robot.home_arm(), robot.home_hand());
    let r_home = q_home.to_rotation_matrix();
    let config = IkConfig {
        max_iters: 600,
        ..IkConfig::default()
    };
    let g = plan.palm_offset_m;
    let th = plan.spread_rad;
    let mut solve = |radius_m: f64| {
        let tip = |t: f64| {
            Some(
                p_home
                    + r_home
                        * Vector3::new(g.x, g.y + radius_m * t.sin(), g.z + radius_m * t.cos()),
            )
        };
        // fingertip order: index, middle, ring, thumb
        let targets = [tip(th), tip(0.0), tip(-th), tip(std::f64::consts::PI)];
        kin.solve_fingertips(robot.home_arm(), robot.home_hand(), &targets, &config)
            .q
    };
    let rim = LID_RADIUS_M + DOME_RADIUS_M;
    Some(Shapes {
        clear: robot.home_hand().to_vec(),
        open: solve(rim + OPEN_M),
        contact: solve(rim),
        deep: solve(rim - DEEP_M),
    })
}

/// The smallest distance of `q` to its joint limits, rad.
fn margin_rad(q: &[f64], range: &[[f64; 2]]) -> f64 {
    q.iter()
        .zip(range)
        .map(|(q, r)| (q - r[0]).min(r[1] - q))
        .fold(f64::INFINITY, f64::min)
}

/// Arm IK for the palm-down pose with grip point `grip` at yaw `yaw`, from `seed`; the
/// solution if it converged with the joint margin.
fn reach(
    kin: &mut Kinematics,
    env: &RobotSim,
    seed: &[f64],
    grip: Vector3<f64>,
    yaw: f64,
    offset: &Vector3<f64>,
) -> Option<Vec<f64>> {
    let robot = env.robot();
    let quat = palm_down(yaw);
    let config = IkConfig {
        max_iters: 400,
        ..IkConfig::default()
    };
    let ik = kin.solve_arm_pose(
        seed,
        robot.home_hand(),
        &(grip - quat * offset),
        &quat,
        &config,
    );
    (ik.converged && margin_rad(&ik.q, &robot.arm.range) >= MARGIN_RAD).then_some(ik.q)
}

/// The widest yaw stroke `[lo, hi]` reachable over `grip`, by continuation from yaw 0.
fn yaw_stroke(env: &RobotSim, grip: Vector3<f64>, offset: &Vector3<f64>) -> Option<(f64, f64)> {
    let mut kin = Kinematics::new(env.sim(), env.robot()).ok()?;
    let home = env.robot().home_arm().to_vec();
    let q0 = reach(&mut kin, env, &home, grip, 0.0, offset)?;
    let mut ends = [0.0, 0.0];
    for (end, dir) in ends.iter_mut().zip([-1.0, 1.0]) {
        let mut q = q0.clone();
        for k in 1..=24 {
            let yaw = dir * 0.1 * f64::from(k);
            match reach(&mut kin, env, &q, grip, yaw, offset) {
                Some(next) => {
                    q = next;
                    *end = yaw;
                }
                None => break,
            }
        }
    }
    Some((ends[0] + 0.05, ends[1] - 0.05))
}

/// What the demonstrator is doing.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Stage {
    Approach,
    Descend,
    Close,
    Twist,
    Release,
    Return,
    Lift,
    Carry,
    Drop,
    Retreat,
    Done,
}

/// The scripted jar-open demonstrator.
#[derive(Debug, Clone)]
pub struct JarOpenDemo {
    jar: Jar,
    plan: Plan,
    shapes: Option<Shapes>,
    start: Target,
    /// The twist stroke's yaw range, rad.
    stroke: (f64, f64),
    stage: Stage,
    stage_t0: f64,
    /// The grip point of the current stroke (world), m.
    grip: Vector3<f64>,
    /// The pose commanded last (position, yaw) and the hand then.
    last: (Vector3<f64>, f64, Vec<f64>),
    /// The pose commanded when the current stage began (position, yaw).
    from: (Vector3<f64>, f64),
    /// Where the freed lid is carried (grip point, world), m.
    carry_to: Vector3<f64>,
    strokes: usize,
}

impl JarOpenDemo {
    /// Plans the demonstration for the episode just reset.
    pub fn new(env: &RobotSim, jar: Jar, rng: &mut TaskRng) -> Self {
        let plan = Plan::draw(rng);
        let shapes = solve_shapes(env, &plan);
        let sim = env.sim();
        let grip = jar.lid_pos(sim) - Vector3::new(0.0, 0.0, GRIP_BELOW_ORIGIN_M);
        let stroke = yaw_stroke(env, grip, &plan.palm_offset_m).unwrap_or((-1.5, 0.0));
        let start = env.controller().target().clone();
        Self {
            jar,
            plan,
            shapes,
            last: (start.ee_pos, 0.0, start.hand_qpos.clone()),
            from: (start.ee_pos, 0.0),
            start,
            stroke,
            stage: Stage::Approach,
            stage_t0: 0.0,
            grip,
            carry_to: grip,
            strokes: 0,
        }
    }

    /// The grip point on the lid where it is now (world), m.
    fn grip_now(&self, env: &RobotSim) -> Vector3<f64> {
        self.jar.lid_pos(env.sim()) - Vector3::new(0.0, 0.0, GRIP_BELOW_ORIGIN_M)
    }

    /// The end-effector position that puts the grip point at `grip` with yaw `yaw`.
    fn ee_for(&self, grip: Vector3<f64>, yaw: f64) -> Vector3<f64> {
        grip - palm_down(yaw) * self.plan.palm_offset_m
    }

    fn duration(&self, stage: Stage) -> f64 {
        let p = &self.plan;
        match stage {
            Stage::Approach => p.approach_secs,
            Stage::Descend => p.descend_secs,
            Stage::Close => p.close_secs,
            Stage::Twist => p.twist_secs * (self.stroke.1 - self.stroke.0).max(0.5) / 1.7,
            Stage::Release | Stage::Drop => p.release_secs,
            Stage::Return => p.return_secs,
            Stage::Lift => p.lift_secs,
            Stage::Carry => p.carry_secs,
            Stage::Retreat => 1.0,
            Stage::Done => f64::INFINITY,
        }
    }

    /// Chooses where to put the freed lid down: the first side of the jar the arm reaches.
    fn plan_carry(&mut self, env: &RobotSim) {
        let lid = self.jar.lid_pos(env.sim());
        let yaw = self.last.1;
        let z = self.grip_now(env).z - CARRY_DOWN_M;
        let dirs = [
            Vector3::new(0.0, -1.0, 0.0),
            Vector3::new(-1.0, 0.0, 0.0),
            Vector3::new(1.0, 0.0, 0.0),
        ];
        let candidates: Vec<Vector3<f64>> = dirs
            .iter()
            .map(|d| Vector3::new(lid.x + CARRY_M * d.x, lid.y + CARRY_M * d.y, z))
            .collect();
        self.carry_to = candidates[0];
        let Ok(mut kin) = Kinematics::new(env.sim(), env.robot()) else {
            return;
        };
        let seed = env.robot().arm.qpos(env.sim());
        if let Some(c) = candidates
            .iter()
            .find(|c| reach(&mut kin, env, &seed, **c, yaw, &self.plan.palm_offset_m).is_some())
        {
            self.carry_to = *c;
        }
    }

    /// Moves to the next stage at time `t0`.
    fn advance(&mut self, env: &RobotSim, t0: f64) {
        self.stage_t0 = t0;
        self.from = (self.last.0, self.last.1);
        self.stage = match self.stage {
            Stage::Approach => Stage::Descend,
            Stage::Descend | Stage::Return => {
                self.grip = self.grip_now(env);
                Stage::Close
            }
            Stage::Close if !self.jar.engaged(env.sim()) => Stage::Lift,
            Stage::Close => Stage::Twist,
            Stage::Twist => {
                self.strokes += 1;
                Stage::Release
            }
            Stage::Release => Stage::Return,
            Stage::Lift => {
                self.plan_carry(env);
                Stage::Carry
            }
            Stage::Carry => Stage::Drop,
            Stage::Drop => Stage::Retreat,
            Stage::Retreat | Stage::Done => Stage::Done,
        };
    }

    /// The freed lid: lift it from where the hand is if the hand holds it, else regrasp.
    fn on_freed(&mut self, env: &RobotSim, t: f64) {
        self.from = (self.last.0, self.last.1);
        match self.stage {
            Stage::Twist => {
                self.stage = Stage::Lift;
                self.stage_t0 = t;
            }
            Stage::Release | Stage::Return => {
                self.stage = Stage::Close;
                self.stage_t0 = t;
                self.grip = self.grip_now(env);
                self.stroke.0 = self.last.1;
            }
            _ => {}
        }
    }

    fn target(&self, pos: Vector3<f64>, yaw: f64, hand: Vec<f64>) -> Target {
        Target {
            ee_pos: pos,
            ee_quat: palm_down(yaw),
            hand_qpos: hand,
        }
    }

    fn stage_target(&mut self, env: &RobotSim, s: f64, sh: &Shapes) -> Target {
        let up = Vector3::z();
        let (lo, hi) = self.stroke;
        let squeezed = sh.squeezed(self.plan.squeeze_m);
        let mix = |a: &[f64], b: &[f64], s: f64| {
            a.iter()
                .zip(b)
                .map(|(x, y)| x + s * (y - x))
                .collect::<Vec<_>>()
        };
        let pitch = self.jar.pitch_m_per_rad();
        let (pos, yaw, hand) = match self.stage {
            Stage::Approach => {
                let goal = self.target(
                    self.ee_for(self.grip_now(env), lo) + up * self.plan.above_m,
                    lo,
                    sh.open.clone(),
                );
                return lerp_target(&self.start, &goal, smooth(s));
            }
            Stage::Descend => {
                let g = self.ee_for(self.grip_now(env), lo);
                (
                    g + up * (self.plan.above_m * (1.0 - smooth(s))),
                    lo,
                    sh.open.clone(),
                )
            }
            Stage::Close => (
                self.ee_for(self.grip, self.stroke.0),
                self.stroke.0,
                mix(&sh.open, &squeezed, smooth(s)),
            ),
            Stage::Twist => {
                let yaw = lo + (hi - lo) * smooth(s);
                (
                    self.ee_for(self.grip + up * (pitch * (yaw - lo)), yaw),
                    yaw,
                    squeezed,
                )
            }
            Stage::Release => {
                let g = self.grip + up * (pitch * (hi - lo) + CLEAR_M * smooth(s));
                (self.ee_for(g, hi), hi, mix(&squeezed, &sh.open, smooth(s)))
            }
            Stage::Return => {
                // back over the stroke, then down to the lid where it is now
                // fingers up out of the way, back over the stroke, then down around the lid
                // where it is now
                let yaw = hi + (lo - hi) * smooth((s - 0.2) / 0.55);
                let clear = CLEAR_M * (1.0 - smooth((s - 0.75) / 0.25));
                let away = smooth(s / 0.2) * (1.0 - smooth((s - 0.75) / 0.25));
                (
                    self.ee_for(self.grip_now(env) + up * clear, yaw),
                    yaw,
                    mix(&sh.open, &sh.clear, away),
                )
            }
            Stage::Lift => (
                self.from.0 + up * (self.plan.lift_m * smooth(s)),
                self.from.1,
                squeezed,
            ),
            Stage::Carry => {
                let yaw = self.from.1;
                (
                    self.from
                        .0
                        .lerp(&self.ee_for(self.carry_to, yaw), smooth(s)),
                    yaw,
                    squeezed,
                )
            }
            Stage::Drop => (
                self.from.0,
                self.from.1,
                mix(&squeezed, &sh.open, smooth(s)),
            ),
            Stage::Retreat => (
                self.from.0 + up * (0.05 * smooth(s)),
                self.from.1,
                sh.open.clone(),
            ),
            Stage::Done => (self.from.0, self.from.1, sh.open.clone()),
        };
        self.target(pos, yaw, hand)
    }
}

impl Demonstrator for JarOpenDemo {
    fn act(&mut self, env: &RobotSim, step: usize) -> Target {
        let Some(shapes) = self.shapes.clone() else {
            return self.start.clone();
        };
        let period = env.controller().steps_per_policy() as f64 * env.sim().timestep_secs();
        let t = (step + 1) as f64 * period;
        let freed_now = !self.jar.engaged(env.sim());
        if freed_now && matches!(self.stage, Stage::Twist | Stage::Release | Stage::Return) {
            self.on_freed(env, t - period);
        }
        while t - self.stage_t0 > self.duration(self.stage) + 1e-9 {
            let t0 = self.stage_t0 + self.duration(self.stage);
            self.advance(env, t0);
        }
        let s = (t - self.stage_t0) / self.duration(self.stage);
        let target = self.stage_target(env, s, &shapes);
        let yaw = {
            let f = target.ee_quat * Vector3::z();
            f.y.atan2(f.x)
        };
        self.last = (target.ee_pos, yaw, target.hand_qpos.clone());
        target
    }

    fn phase(&self) -> &str {
        match self.stage {
            Stage::Approach => "approach",
            Stage::Descend => "descend",
            Stage::Close => "close",
            Stage::Twist => "twist",
            Stage::Release => "release",
            Stage::Return => "return",
            Stage::Lift => "lift",
            Stage::Carry => "carry",
            Stage::Drop => "drop",
            Stage::Retreat => "retreat",
            Stage::Done => "done",
        }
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
