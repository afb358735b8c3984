//! The scripted demonstrator of the box flip (every robot): a finger-driven pivot.
//!
//! The palm comes down behind the lying box with the spare fingers parked out of the way
//! (the robot's [`FlipHand`]); the pressing fingertips (index, middle and ring on the
//! DG-5F, index and middle on the Allegro) land on the top face next to its near end and
//! press into it. Then the fingers curl: their pads drag the top face back towards the palm
//! by friction, so the box pivots about its near bottom edge on the table and its far end
//! rises. The flip angle commanded leads the measured one by a bounded amount (closed loop
//! on the box pose, at 5 Hz), the palm following the curl along the precomputed key table
//! ([`super::plan`]); the commanded pads are kept just inside the face where the box
//! actually is, and a slow admittance loop on the measured fingertip force raises or lowers
//! the palm so the pads press with about 2 N (pressing harder only pins the box down); its
//! gain and the lead are the hand's own ([`FlipHand::grip_gain_m_per_n`],
//! [`FlipHand::lead_deg`]), matched to the pad stiffness under the arm's impedance law.
//! Once the box is past its balance angle (65.6°) the fingers let go,
//! the hand backs off and rises, and the box drops onto its end and stands on its own.
//!
//! Varied per episode (demonstrator rng): where the pads land along the face, grip depth,
//! curl shape and pitch, approach timing, flip rate, lead and release angle.

use cgp_env::RobotSim;
use cgp_env::control::Target;
use cgp_env::tactile::contact_force_world;
use nalgebra::Vector3;
use rand::RngExt;

use super::BOX_HALF_WIDTH_M;
use super::plan::{
    Heading, KEY_MAX_DEG, KEY_STEP_DEG, Key, KeyTable, Shape, contact_point, face_normal, palm_quat,
};
use super::robots::{FlipHand, Range};
use crate::demonstrator::{Demonstrator, lerp_target};
use crate::objects::{FreeBody, body_rotation};
use crate::seeding::TaskRng;

/// What the demonstrator reads of the box at the start.
#[derive(Debug, Clone, Copy)]
pub struct FlipPlan {
    /// The box.
    pub flip_box: FreeBody,
    /// The heading frame of the lying box.
    pub heading: Heading,
    /// The table's body index (contacts with it are not the hand's).
    pub table_body: i32,
}

impl FlipPlan {
    /// Reads the box's pose in `env`.
    pub fn observe(env: &RobotSim, flip_box: FreeBody, table: cgp_env::BodyId) -> Self {
        let table_z = crate::objects::body_pos(env.sim(), table).z;
        let centre = flip_box.pos(env.sim());
        let axis = body_rotation(env.sim(), flip_box.body)
            .column(2)
            .into_owned();
        Self {
            flip_box,
            heading: Heading::of_lying_box(centre, axis, table_z),
            table_body: i32::try_from(table.index()).unwrap_or(-1),
        }
    }
}

/// Timing and closed-loop settings of one demonstration.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Timing {
    approach_secs: f64,
    descend_secs: f64,
    rate_degps: f64,
    lead_deg: f64,
    release_deg: f64,
    flip_timeout_secs: f64,
    grip_n: f64,
}

/// The demonstrator's phases.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Approach,
    Descend,
    Flip,
    Release,
    Retreat,
    Done,
}

impl Phase {
    fn name(self) -> &'static str {
        match self {
            Self::Approach => "approach",
            Self::Descend => "descend",
            Self::Flip => "flip",
            Self::Release => "release",
            Self::Retreat => "retreat",
            Self::Done => "done",
        }
    }
}

/// The box-flip demonstrator (see the module doc).
#[derive(Debug, Clone)]
pub struct BoxFlipDemo {
    hand: &'static FlipHand,
    plan: Option<FlipPlan>,
    keys: Option<KeyTable>,
    timing: Timing,
    shape: Shape,
    start: Target,
    phase: Phase,
    phase_start_secs: f64,
    phase_from: Target,
    theta_cmd_deg: f64,
    lift_m: f64,
    last: Target,
}

impl BoxFlipDemo {
    /// A demonstration by `hand` of the episode in `env`, varied by `rng`. Without a plan
    /// (an unbound task) it holds the robot still.
    pub fn new(
        env: &RobotSim,
        hand: &'static FlipHand,
        plan: Option<FlipPlan>,
        rng: &mut TaskRng,
    ) -> Self {
        let mut draw = |r: Range| rng.random_range(r[0]..r[1]);
        let shape = Shape {
            edge_offset_m: draw([0.010, 0.016]),
            press_m: draw([0.001, 0.003]),
            tip_start_m: hand.tip_start_m.map(&mut draw),
            tip_end_m: hand.tip_end_m.map(&mut draw),
            curl_end_deg: draw(hand.curl_end_deg),
            pitch_end_rad: draw(hand.pitch_end_rad),
        };
        let timing = Timing {
            approach_secs: rng.random_range(1.4..1.9),
            descend_secs: rng.random_range(0.6..0.8),
            rate_degps: rng.random_range(25.0..32.0),
            lead_deg: rng.random_range(hand.lead_deg[0]..hand.lead_deg[1]),
            release_deg: rng.random_range(hand.release_deg[0]..hand.release_deg[1]),
            flip_timeout_secs: 7.0,
            grip_n: rng.random_range(1.6..2.4),
        };
        let keys = plan.as_ref().and_then(|_| {
            KeyTable::solve(
                env,
                hand,
                &Shape {
                    press_m: 0.0,
                    ..shape
                },
            )
        });
        let start = Target::hold(env.robot(), env.sim());
        Self {
            hand,
            plan,
            keys,
            timing,
            shape,
            phase: Phase::Approach,
            phase_start_secs: env.sim().time_secs(),
            phase_from: start.clone(),
            theta_cmd_deg: 0.0,
            lift_m: 0.0,
            last: start.clone(),
            start,
        }
    }

    /// The key table (for diagnostics).
    pub fn keys(&self) -> Option<&KeyTable> {
        self.keys.as_ref()
    }

    fn enter(&mut self, phase: Phase, now: f64, from: &Target) {
        self.phase = phase;
        self.phase_start_secs = now;
        self.phase_from = from.clone();
    }

    /// The palm shift (heading frame) that puts the middle fingertip's target, planned for
    /// the commanded flip angle, `press_m` inside the top face where the box actually is
    /// (at `theta_deg`): the lead then drags the pads along the face instead of pushing them
    /// into it.
    fn press_shift(&self, theta_deg: f64) -> Vector3<f64> {
        let cmd = self.theta_cmd_deg.to_radians();
        let tip = contact_point(cmd, self.shape.edge_offset_m, 0.0);
        let n_act = face_normal(theta_deg.to_radians());
        let depth = 2.0 * BOX_HALF_WIDTH_M - n_act.dot(&tip);
        n_act * (depth - self.shape.press_m + self.lift_m)
    }

    /// Admittance on the grip: raises the palm (along the face normal) while the fingers
    /// push into the face harder than `grip_n`, lowers it while they push less.
    fn regulate_grip(&mut self, env: &RobotSim, plan: &FlipPlan, theta_deg: f64) {
        let f = plan.heading.rotation().inverse() * robot_force_on_box(env, plan);
        let push_n = -f.dot(&face_normal(theta_deg.to_radians()));
        let err = push_n - self.timing.grip_n;
        self.lift_m = (self.lift_m + self.hand.grip_gain_m_per_n * err).clamp(-0.015, 0.03);
    }

    /// The box's flip angle: its long axis's elevation above the table, deg.
    fn theta_deg(env: &RobotSim, plan: &FlipPlan) -> f64 {
        let axis = body_rotation(env.sim(), plan.flip_box.body)
            .column(2)
            .into_owned();
        axis.z.abs().clamp(0.0, 1.0).asin().to_degrees()
    }

    fn step_target(&mut self, env: &RobotSim, plan: &FlipPlan, keys: &KeyTable) -> Target {
        let now = env.sim().time_secs();
        let elapsed = now - self.phase_start_secs;
        let h = &plan.heading;
        let theta = Self::theta_deg(env, plan);
        let t = self.timing;
        let ramp = |d: f64| smooth((elapsed / d).clamp(0.0, 1.0));
        match self.phase {
            Phase::Approach => {
                let goal = h.target(&keys.clear[0], Vector3::new(0.0, 0.0, 0.04));
                let target = lerp_target(&self.phase_from, &goal, ramp(t.approach_secs));
                if elapsed >= t.approach_secs {
                    self.enter(Phase::Descend, now, &target);
                }
                target
            }
            Phase::Descend => {
                let goal = h.target(&keys.press[0], Vector3::zeros());
                let target = lerp_target(&self.phase_from, &goal, ramp(t.descend_secs));
                if elapsed >= t.descend_secs {
                    self.enter(Phase::Flip, now, &target);
                }
                target
            }
            Phase::Flip => {
                let step = t.rate_degps * 0.2;
                self.theta_cmd_deg = (self.theta_cmd_deg + step)
                    .min(theta + t.lead_deg)
                    .min(KEY_MAX_DEG);
                self.regulate_grip(env, plan, theta);
                let shift = self.press_shift(theta);
                let target = h.target(&key_at(&keys.press, self.theta_cmd_deg), shift);
                if theta >= t.release_deg || elapsed >= t.flip_timeout_secs {
                    self.enter(Phase::Release, now, &target);
                }
                target
            }
            Phase::Release => {
                let back = face_normal(self.theta_cmd_deg.to_radians()) * 0.01
                    + Vector3::new(-0.02, 0.0, 0.0);
                let goal = h.target(&key_at(&keys.clear, self.theta_cmd_deg), back);
                let target = lerp_target(&self.phase_from, &goal, ramp(0.4));
                if elapsed >= 0.4 {
                    self.enter(Phase::Retreat, now, &target);
                }
                target
            }
            Phase::Retreat => {
                // Up and back to well above the standing box, opening the hand on the way.
                let mut hand = self.start.hand_qpos.clone();
                self.hand.park(&mut hand);
                let key = Key {
                    ee_pos: Vector3::from(self.hand.retreat_m),
                    ee_quat: palm_quat(0.0),
                    hand_qpos: hand,
                    ik_err_m: 0.0,
                };
                let goal = h.target(&key, Vector3::zeros());
                let target = lerp_target(&self.phase_from, &goal, ramp(1.2));
                if elapsed >= 1.2 {
                    self.enter(Phase::Done, now, &target);
                }
                target
            }
            Phase::Done => self.last.clone(),
        }
    }
}

/// The total contact force on the box from everything but the table, N, world.
fn robot_force_on_box(env: &RobotSim, plan: &FlipPlan) -> Vector3<f64> {
    let sim = env.sim();
    let model = sim.model();
    let body_of = |g: i32| usize::try_from(g).ok().map(|g| model.geom_bodyid()[g]);
    let box_body = i32::try_from(plan.flip_box.body.index()).unwrap_or(-1);
    let mut total = Vector3::zeros();
    for (i, c) in sim.data().contact().iter().enumerate() {
        let (b1, b2) = (body_of(c.geom1), body_of(c.geom2));
        let other = if b1 == Some(box_body) {
            b2
        } else if b2 == Some(box_body) {
            b1
        } else {
            continue;
        };
        if other == Some(plan.table_body) {
            continue;
        }
        let f = contact_force_world(sim, i);
        total += if b2 == Some(box_body) { f } else { -f };
    }
    total
}

/// Smoothstep 3s² − 2s³.
fn smooth(s: f64) -> f64 {
    s * s * (3.0 - 2.0 * s)
}

/// The key at flip angle `theta_deg`, interpolated between table entries.
fn key_at(table: &[Key], theta_deg: f64) -> Key {
    let x = (theta_deg / KEY_STEP_DEG).clamp(0.0, (table.len().max(1) - 1) as f64);
    let i = (x.floor() as usize).min(table.len().saturating_sub(2));
    let (Some(a), Some(b)) = (table.get(i), table.get(i + 1)) else {
        return table.first().cloned().unwrap_or(Key {
            ee_pos: Vector3::zeros(),
            ee_quat: palm_quat(0.0),
            hand_qpos: Vec::new(),
            ik_err_m: 0.0,
        });
    };
    let s = x - i as f64;
    Key {
        ee_pos: a.ee_pos.lerp(&b.ee_pos, s),
        ee_quat: a
            .ee_quat
            .try_slerp(&b.ee_quat, s, 1e-9)
            .unwrap_or(b.ee_quat),
        hand_qpos: a
            .hand_qpos
            .iter()
            .zip(&b.hand_qpos)
            .map(|(p, q)| p + (q - p) * s)
            .collect(),
        ik_err_m: a.ik_err_m.max(b.ik_err_m),
    }
}

impl Demonstrator for BoxFlipDemo {
    fn act(&mut self, env: &RobotSim, _step: usize) -> Target {
        let (Some(plan), Some(keys)) = (self.plan, self.keys.take()) else {
            return self.last.clone();
        };
        let target = self.step_target(env, &plan, &keys);
        self.keys = Some(keys);
        self.last = target.clone();
        target
    }

    fn phase(&self) -> &str {
        self.phase.name()
    }
}
