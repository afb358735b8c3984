//! The dish-wipe demonstrator: pinch the sponge between the thumb's distal pad (behind
//! it) and the index and middle fingers hooked over its front edge, lift it onto the
//! plate, press it down by commanding the compliant arm below the contact height and wipe
//! a raster of passes that
//! covers the dirt, go back over the cells still dirty, then lift the sponge just over the
//! rim, set it down beside the plate (on the +y side, where the raster ends), let go and
//! retract.
//!
//! It is planned in three stages, each a [`WaypointScript`] built when the previous one
//! ends: the grasp and raster, a touch-up over the remaining dirt (privileged: which cells
//! are still visible), and the put-down. While the sponge is held, targets are shifted by
//! the measured in-hand offset of the sponge, so it, not the hand, follows the pattern.
//!
//! Per episode the rng varies the raster's offset, the pressing depth, the squeeze, the
//! put-down spot and the timing.
//!
//! **The grasp touches with the skin.** The DG-5F's thumb reaches the sponge's back face
//! only well to its own side (world +y of the end-effector), so the sponge is held off
//! centre ([`GRASP_SIDE_M`]), low under the hand ([`GRASP_DZ_M`]: a finger 11 cm long must
//! fold to reach a 3 cm sponge's front face, and folded it reaches about 5 cm below the
//! end-effector), with the thumb's distal pad facing its back face ([`THUMB_SEED`]). An
//! earlier grasp pinched the sponge's top back edge with a thumb curled over it: it held the
//! sponge with the back of its distal phalanx, and the taxels sensed 24.5 % of the
//! hand–object force (`cgp sensors --where dish-wipe --episodes 3 --seed 7`); this one
//! senses about 60 %. The rest is the thumb's skin next to its hyperextended distal joint
//! (which no taxel covers over the whole joint range), the index tip's cap off its pad, and
//! the fingertips brushing the plate.

use cgp_env::RobotSim;
use cgp_env::control::Target;
use cgp_env::kinematics::{IkConfig, Kinematics};
use nalgebra::{UnitQuaternion, Vector2, Vector3};
use rand::RngExt;

use super::parts::{Dirt, Sponge};
use super::{DISH_FOOT_M, Layout};
use crate::demonstrator::{Demonstrator, WaypointScript};
use crate::objects::FreeBody;
use crate::seeding::TaskRng;

/// Sponge centre ahead of the end-effector along the fingers (world +x) when grasped, m.
const GRASP_AHEAD_M: f64 = 0.095;
/// Sponge centre beside the end-effector (world +y, the thumb's side) when grasped, m.
const GRASP_SIDE_M: f64 = 0.04;
/// End-effector height above the sponge centre when grasped, m: the folded index and
/// middle fingertips hold the sponge's front face 6 mm above its centre and stay about
/// 1 cm above the plate while it is pressed.
const GRASP_DZ_M: f64 = 0.057;
/// Thumb joints the grasp's IK starts from: tilted down under the palm (j2), the distal
/// joint bent back so the distal pad faces world +x, the sponge's back face. From the
/// IK's default start the thumb curls over the sponge and holds it with the back of its
/// distal phalanx, where no taxel is.
const THUMB_SEED: [f64; 4] = [0.33, -0.30, 1.31, -1.31];
/// Index and middle joints the grasp's IK starts from: the middle and distal phalanges
/// hooked over the sponge's front edge, the fingertip pads facing its front face.
const FINGER_SEED: [f64; 4] = [0.0, 0.1, 1.18, 1.57];
/// Index and middle fingertip offsets from the end-effector along world y, m: both on the
/// sponge's near half (it spans 0..8 cm at [`GRASP_SIDE_M`]).
const FINGER_Y_M: [f64; 2] = [0.036, 0.018];
/// Ring-finger joints: straight, above the sponge (it would reach past its side).
const RING_FLAT: [f64; 4] = [0.0; 4];
/// Little-finger joints straightened (palm fold, spread, flexion).
const LITTLE_FLAT: [f64; 4] = [0.0, 0.0, -0.1, 0.0];
/// Sponge half length along x, m (with the vertex radius).
const SPONGE_HALF_M: f64 = 0.025;
/// Plate top height above the table, m.
const DISH_TOP_M: f64 = 0.012;
/// Sponge vertex radius, m.
const SPONGE_RADIUS_M: f64 = 0.005;
/// The margin of the success rule around the plate's foot, m (DishWipeConfig default).
const OFF_DISH_MARGIN_M: f64 = 0.02;
/// The touch-up stage ends by this episode time, s, leaving time to put the sponge down.
const TOUCH_UP_END_SECS: f64 = 23.5;
/// A regrasp is started only before this episode time, s (it takes about 7 s).
const REGRASP_BY_SECS: f64 = 21.0;
/// At most this many dirty cells are revisited.
const TOUCH_UP_CELLS: usize = 10;

/// The demonstrator's stages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Stage {
    Raster,
    TouchUp,
    PutDown,
    /// The sponge slipped out on the way to the side: grasp it again where it lies and
    /// put it down.
    Regrasp,
}

/// The scripted dish-wipe demonstrator.
pub struct WipeDemo {
    script: WaypointScript,
    stage: Stage,
    /// Episode time at which the current script started, s.
    stage_t0_secs: f64,
    phase: &'static str,
    sponge: Sponge,
    dish: FreeBody,
    dirt: Dirt,
    layout: Layout,
    /// Plate top height, m (world).
    dish_top_z_m: f64,
    /// Commanded depth below the contact height while pressing, m. The target is re-set
    /// below the current contact height at every policy step, so the press is about the
    /// arm's stiffness times this depth (2,000 N/m × 2.5–3.5 mm: 5–7 N). The pinch holds
    /// the sponge by friction alone (no palm on its top): at 4.5–6.5 mm it slid up in the
    /// hand until the fingertips pressed the plate (42 % of all the hand's force on 3 demos,
    /// which no taxel senses). Deeper presses (12–18 mm, tuned under the `osc` law) squashed the
    /// sponge until the fingertips reached the plate and dragged it along.
    depth_m: f64,
    /// Hand joints: open and squeezing.
    open: Vec<f64>,
    closed: Vec<f64>,
    down: UnitQuaternion<f64>,
    /// End-effector height over the sponge resting on the table, m.
    grasp_z_m: f64,
    pace: f64,
    /// Extra distance of the put-down spot beyond the success margin, m.
    place_clear_m: f64,
    /// Sideways (x) jitter of the put-down spot, m.
    place_dx_m: f64,
    /// Smoothed (sponge centre − end-effector) in the xy plane while held, m.
    in_hand: Vector2<f64>,
}

/// The sponge centre's offset from the end-effector in the xy plane while held, m.
fn held() -> Vector2<f64> {
    Vector2::new(GRASP_AHEAD_M, GRASP_SIDE_M)
}

/// The end-effector position, at height `z_m`, that holds the sponge's centre over
/// `centre_xy` (world, m).
fn ee_holding(centre_xy: Vector2<f64>, z_m: f64) -> Vector3<f64> {
    let ee = centre_xy - held();
    Vector3::new(ee.x, ee.y, z_m)
}

/// Hand joints putting the thumb tip at `thumb` ((x ahead, y, z) of the end-effector, m)
/// and the index and middle tips at `fingers` ((x ahead, z), m, palm down), with the ring
/// and little fingers straightened out of the way (IK on the home arm, from home with the
/// thumb at [`THUMB_SEED`] and the fingers at [`FINGER_SEED`]).
fn hand_for(env: &RobotSim, thumb: [f64; 3], fingers: [f64; 2]) -> Vec<f64> {
    let robot = env.robot();
    let mut q0 = robot.home_hand().to_vec();
    q0[0..4].copy_from_slice(&THUMB_SEED);
    q0[4..8].copy_from_slice(&FINGER_SEED);
    q0[8..12].copy_from_slice(&FINGER_SEED);
    q0[12..16].copy_from_slice(&RING_FLAT);
    q0[16..20].copy_from_slice(&LITTLE_FLAT);
    let Ok(mut kin) = Kinematics::new(env.sim(), robot) else {
        return q0;
    };
    let arm = robot.home_arm().to_vec();
    let (pos, _) = kin.ee_pose(&arm, &q0);
    let at = |[x, z]: [f64; 2], y: f64| Some(pos + Vector3::new(x, y, z));
    let [tx, ty, tz] = thumb;
    let targets = [
        Some(pos + Vector3::new(tx, ty, tz)),
        at(fingers, FINGER_Y_M[0]),
        at(fingers, FINGER_Y_M[1]),
        None,
        None,
    ];
    kin.solve_fingertips(&arm, &q0, &targets, &IkConfig::default())
        .q
}

impl WipeDemo {
    /// A demonstration for the episode `layout` (privileged: the drawn poses, the plate
    /// and its dirt cells).
    pub fn new(
        env: &RobotSim,
        layout: Layout,
        parts: (Sponge, FreeBody, Dirt),
        rng: &mut TaskRng,
    ) -> Self {
        let (sponge, dish, dirt) = parts;
        // The thumb tip (x ahead, y, z): open, 12 mm behind the back face and wide; closed,
        // its pad pressed `squeeze` into the back face (the tip site leads the pad by 4 mm).
        let open = hand_for(
            env,
            [GRASP_AHEAD_M - SPONGE_HALF_M - 0.012, 0.085, -0.045],
            [GRASP_AHEAD_M + SPONGE_HALF_M + 0.045, -0.02],
        );
        let squeeze = rng.random_range(0.007..0.010);
        let closed = hand_for(
            env,
            [
                GRASP_AHEAD_M - SPONGE_HALF_M + squeeze + 0.004,
                0.08,
                -0.051,
            ],
            [GRASP_AHEAD_M + SPONGE_HALF_M - squeeze, -0.051],
        );
        let depth_m = rng.random_range(0.0025..0.0035);
        let pace = rng.random_range(0.9..1.1);
        let mut demo = Self {
            script: WaypointScript::new(env.controller().target().clone()),
            stage: Stage::Raster,
            stage_t0_secs: 0.0,
            phase: "start",
            sponge,
            dish,
            dirt,
            layout,
            dish_top_z_m: layout.table_z_m + DISH_TOP_M,
            depth_m,
            open,
            closed,
            down: palm_down(env),
            grasp_z_m: layout.sponge[2] + GRASP_DZ_M,
            pace,
            place_clear_m: rng.random_range(0.03..0.045),
            place_dx_m: rng.random_range(-0.015..0.015),
            in_hand: held(),
        };
        let phase = [
            rng.random_range(-0.006..0.006),
            rng.random_range(-0.008..0.008),
        ];
        demo.script = demo.raster(env.controller().target().clone(), phase);
        demo
    }

    fn target(&self, hand: &[f64], p: Vector3<f64>) -> Target {
        Target {
            ee_pos: p,
            ee_quat: self.down,
            hand_qpos: hand.to_vec(),
        }
    }

    /// Stage 1: grasp, carry onto the plate and wipe three rows. Positions of the held
    /// phases are for the sponge sitting at [`held`] from the end-effector.
    fn raster(&self, start: Target, [phase_x, phase_y]: [f64; 2]) -> WaypointScript {
        let (pace, closed) = (self.pace, &self.closed);
        let s = Vector3::from(self.layout.sponge);
        let grasp = ee_holding(s.xy(), self.grasp_z_m);
        let up = Vector3::new(0.0, 0.0, 0.07);
        let mut sc = WaypointScript::new(start)
            .then("approach", self.target(&self.open, grasp + up), 2.0 * pace)
            .then("descend", self.target(&self.open, grasp), 1.2 * pace)
            .then("close", self.target(closed, grasp), 1.0 * pace)
            .then("settle", self.target(closed, grasp), 0.4)
            .then("lift", self.target(closed, grasp + up), 1.0 * pace);
        let c = ee_holding(Vector2::new(self.layout.dish[0], self.layout.dish[1]), 0.0);
        let press_z = grasp.z + DISH_TOP_M - self.depth_m;
        let rows = [-0.025, 0.0, 0.025];
        let reach = 0.042;
        let first = Vector3::new(c.x - reach + phase_x, c.y + rows[0] + phase_y, press_z);
        sc.push(
            "carry",
            self.target(closed, Vector3::new(first.x, first.y, grasp.z + 0.07)),
            1.5 * pace,
        );
        sc.push("press", self.target(closed, first), 1.0 * pace);
        for (k, row) in rows.iter().enumerate() {
            let y = c.y + row + phase_y;
            let (x0, x1) = if k % 2 == 0 {
                (-reach, reach)
            } else {
                (reach, -reach)
            };
            if k > 0 {
                sc.push(
                    "shift",
                    self.target(closed, Vector3::new(c.x + x0 + phase_x, y, press_z)),
                    0.6 * pace,
                );
            }
            sc.push(
                "wipe",
                self.target(closed, Vector3::new(c.x + x1 + phase_x, y, press_z)),
                1.4 * pace,
            );
        }
        sc
    }

    /// Stage 2: press the sponge onto each cell still dirty (nearest first), as long as
    /// the time allows.
    fn touch_up(&self, env: &RobotSim, start: Target, now_secs: f64) -> WaypointScript {
        let sim = env.sim();
        let (p, q) = (self.dish.pos(sim), self.dish.quat(sim));
        let rgba = sim.model().geom_rgba();
        let mut left: Vec<Vector2<f64>> = self
            .dirt
            .geoms
            .iter()
            .zip(&self.dirt.centres)
            .filter(|(g, _)| rgba[g.index()][3] > 0.0)
            .map(|(_, c)| (p + q * c).xy())
            .collect();
        let mut sc = WaypointScript::new(start.clone());
        let mut at = start.ee_pos.xy() + held();
        let mut t = now_secs;
        for _ in 0..TOUCH_UP_CELLS {
            let Some(k) = (0..left.len())
                .min_by(|&a, &b| (left[a] - at).norm().total_cmp(&(left[b] - at).norm()))
            else {
                break;
            };
            let cell = left.swap_remove(k);
            let secs = (0.35 + 6.0 * (cell - at).norm()) * self.pace;
            if t + secs > TOUCH_UP_END_SECS {
                break;
            }
            sc.push(
                "touch",
                self.target(&self.closed, ee_holding(cell, start.ee_pos.z)),
                secs,
            );
            (at, t) = (cell, t + secs);
        }
        sc
    }

    /// Stage 3: lift just over the rim, carry the sponge to a spot on the plate's +y
    /// side beyond the success margin, set it down, open and retract.
    /// Appended to `sc`.
    fn put_down(&self, env: &RobotSim, sc: WaypointScript) -> WaypointScript {
        let sim = env.sim();
        let (p, q) = (self.dish.pos(sim), self.dish.quat(sim));
        // Distance along world +y at which the centre leaves the grown foot ellipse.
        let local = q.inverse_transform_vector(&Vector3::y());
        let (a, b) = (
            DISH_FOOT_M[0] + OFF_DISH_MARGIN_M,
            DISH_FOOT_M[1] + OFF_DISH_MARGIN_M,
        );
        let edge = 1.0 / ((local.x / a).powi(2) + (local.y / b).powi(2)).sqrt();
        let spot = Vector2::new(p.x + self.place_dx_m, p.y + edge + self.place_clear_m);
        let over = self.grasp_z_m + DISH_TOP_M + 0.06;
        let (pace, closed) = (self.pace, &self.closed);
        let from = sc.last().ee_pos;
        let place = ee_holding(spot, self.grasp_z_m);
        sc.then(
            "raise",
            self.target(closed, Vector3::new(from.x, from.y, over)),
            0.8 * pace,
        )
        .then(
            "to_side",
            self.target(closed, ee_holding(spot, over)),
            1.2 * pace,
        )
        .then(
            "set_down",
            self.target(closed, place - Vector3::new(0.0, 0.0, 0.003)),
            0.8 * pace,
        )
        .then("release", self.target(&self.open, place), 0.7 * pace)
        .then(
            "retract",
            self.target(&self.open, place + Vector3::new(0.0, 0.0, 0.12)),
            1.2 * pace,
        )
    }

    /// Whether the sponge has left the hand: its centre is far from where the in-hand
    /// offset puts it, or it hangs far below the palm.
    fn lost(&self, env: &RobotSim) -> bool {
        let ee = env.robot().ee_pose(env.sim()).0;
        let rel = self.sponge.centre(env.sim()) - ee;
        (rel.xy() - self.in_hand).norm() > 0.035 || rel.z < -0.095
    }

    /// Re-plans from `start`: open, go over the sponge where it lies, grasp it again and
    /// put it down beside the plate.
    fn regrasp(&mut self, env: &RobotSim, start: Target, now_secs: f64) {
        let s = self.sponge.centre(env.sim());
        let grasp = ee_holding(s.xy(), s.z + GRASP_DZ_M);
        let up = Vector3::new(0.0, 0.0, 0.06);
        let pace = self.pace;
        let from = start.ee_pos;
        let sc = WaypointScript::new(start)
            .then(
                "re_open",
                self.target(&self.open, from + Vector3::new(0.0, 0.0, 0.03)),
                0.5,
            )
            .then(
                "re_approach",
                self.target(&self.open, grasp + up),
                1.0 * pace,
            )
            .then("re_descend", self.target(&self.open, grasp), 0.9 * pace)
            .then("re_close", self.target(&self.closed, grasp), 0.9 * pace)
            .then("re_settle", self.target(&self.closed, grasp), 0.3);
        self.script = self.put_down(env, sc);
        self.in_hand = held();
        self.stage = Stage::Regrasp;
        self.stage_t0_secs = now_secs;
    }

    /// Starts the next stage when the current script has run out.
    fn advance(&mut self, env: &RobotSim, now_secs: f64) {
        let end = self.stage_t0_secs + self.script.duration_secs();
        if self.stage == Stage::PutDown
            && matches!(self.phase, "raise" | "to_side")
            && now_secs < REGRASP_BY_SECS
            && self.lost(env)
        {
            let (current, _) = self.script.at(now_secs - self.stage_t0_secs);
            self.regrasp(env, current, now_secs);
            return;
        }
        if now_secs < end || matches!(self.stage, Stage::PutDown | Stage::Regrasp) {
            return;
        }
        let last = self.script.last().clone();
        self.stage_t0_secs = end;
        if self.stage == Stage::Raster {
            self.stage = Stage::TouchUp;
            self.script = self.touch_up(env, last, end);
            if self.script.duration_secs() > 0.0 {
                return;
            }
        }
        self.stage = Stage::PutDown;
        self.script = self.put_down(env, WaypointScript::new(self.script.last().clone()));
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
        let now = 0.2 * (step as f64 + 1.0);
        self.advance(env, now);
        let (mut target, phase) = self.script.at(now - self.stage_t0_secs);
        self.phase = phase;
        let ee = env.robot().ee_pose(env.sim()).0;
        let holding = matches!(
            phase,
            "carry" | "press" | "wipe" | "shift" | "touch" | "raise" | "to_side"
        );
        if holding {
            // Follow the sponge's slip in the hand (low-pass, so contact jitter is ignored).
            let rel = (self.sponge.centre(env.sim()) - ee).xy();
            self.in_hand += 0.2 * (rel - self.in_hand);
        }
        if holding || matches!(phase, "set_down" | "release" | "retract") {
            let shift = held() - self.in_hand;
            target.ee_pos.x += shift.x;
            target.ee_pos.y += shift.y;
        }
        if matches!(phase, "press" | "wipe" | "shift" | "touch") {
            // Press by a set depth below the height where the sponge meets the plate,
            // measured now (the sponge may have slipped in the grasp).
            let gap = self.sponge.bottom_z(env.sim()) - SPONGE_RADIUS_M - self.dish_top_z_m;
            let z = ee.z - gap.max(0.0) - self.depth_m;
            target.ee_pos.z = if phase == "press" {
                target.ee_pos.z.max(z)
            } else {
                z
            };
        }
        target
    }

    fn phase(&self) -> &str {
        self.phase
    }
}
