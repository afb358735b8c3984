//! The geometry of the flip, worked out once per episode: for each flip angle θ (0 lying,
//! 90° standing) where the pressing fingertips (the robot's [`FlipHand::press`]) must touch
//! the box's top face (which turns towards the palm as the box pivots about its near bottom
//! edge), and the hand joints (fingertip IK) and palm pose that put them there.
//!
//! Frames: the *heading frame* has its origin on the near bottom edge of the lying box (the
//! pivot), x along the box's long axis away from the robot, z up. The fingers curl as θ
//! grows (the tips move from far out under the palm to close under it), so the pull that
//! rolls the box up comes from finger flexion while the palm only follows.

use cgp_env::RobotSim;
use cgp_env::kinematics::{IkConfig, Kinematics};
use nalgebra::{UnitQuaternion, Vector3};

use super::robots::FlipHand;
use super::{BOX_HALF_LENGTH_M, BOX_HALF_WIDTH_M};
use cgp_env::control::Target;

/// Flip-angle step of the key table, deg.
pub const KEY_STEP_DEG: f64 = 5.0;
/// Largest flip angle in the key table, deg.
pub const KEY_MAX_DEG: f64 = 90.0;

/// Per-episode shape parameters (drawn by the demonstrator).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shape {
    /// Contact point's distance from the near end along the top face, m.
    pub edge_offset_m: f64,
    /// How far the fingertip targets sit inside the face (grip), m.
    pub press_m: f64,
    /// Nominal fingertip (palm centre plane) in the palm frame at θ = 0: (below the palm,
    /// ahead of it), m.
    pub tip_start_m: [f64; 2],
    /// The same at the end of the curl, m.
    pub tip_end_m: [f64; 2],
    /// Flip angle by which the curl is complete, deg.
    pub curl_end_deg: f64,
    /// Palm pitch (fingers down) at the end of the curl, rad.
    pub pitch_end_rad: f64,
}

/// A hand configuration and palm pose in the heading frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Key {
    /// Palm (ee) position, heading frame, m.
    pub ee_pos: Vector3<f64>,
    /// Palm orientation, heading_from_ee.
    pub ee_quat: UnitQuaternion<f64>,
    /// Hand joints, rad.
    pub hand_qpos: Vec<f64>,
    /// Largest fingertip IK miss, m.
    pub ik_err_m: f64,
}

/// The key table: pressing (`press`) and just clear of the face (`clear`), per θ step.
#[derive(Debug, Clone, PartialEq)]
pub struct KeyTable {
    /// Fingertips `press_m` inside the face.
    pub press: Vec<Key>,
    /// Fingertips 2.5 cm outside the face.
    pub clear: Vec<Key>,
}

/// The face normal (pointing out of the box top face) at flip angle `theta`, heading frame.
pub fn face_normal(theta: f64) -> Vector3<f64> {
    Vector3::new(-theta.sin(), 0.0, theta.cos())
}

/// The contact point at flip angle `theta` (rad), lateral offset `y`, heading frame.
pub fn contact_point(theta: f64, edge_offset_m: f64, y: f64) -> Vector3<f64> {
    let h = 2.0 * BOX_HALF_WIDTH_M;
    let (s, c) = theta.sin_cos();
    Vector3::new(edge_offset_m * c - h * s, y, edge_offset_m * s + h * c)
}

/// Palm orientation (heading frame) with the fingers pitched down by `pitch` rad.
pub fn palm_quat(pitch: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2 + pitch)
}

fn lerp2(a: [f64; 2], b: [f64; 2], s: f64) -> [f64; 2] {
    [a[0] + (b[0] - a[0]) * s, a[1] + (b[1] - a[1]) * s]
}

impl KeyTable {
    /// Solves every key of `hand` for `shape`, starting the fingertip IK from the robot's
    /// current configuration in `env` (the scratch copy is dropped afterwards).
    pub fn solve(env: &RobotSim, hand: &FlipHand, shape: &Shape) -> Option<Self> {
        let robot = env.robot().clone();
        let mut kin = Kinematics::new(env.sim(), &robot).ok()?;
        let arm_q = robot.arm.qpos(env.sim());
        let mut guess = robot.home_hand().to_vec();
        hand.park(&mut guess);
        let mut ctx = KeyContext {
            kin: &mut kin,
            robot: &robot,
            hand,
            arm_q: &arm_q,
            shape,
        };
        let n = (KEY_MAX_DEG / KEY_STEP_DEG).round() as usize + 1;
        let mut press = Vec::with_capacity(n);
        let mut clear = Vec::with_capacity(n);
        for k in 0..n {
            let theta = (k as f64 * KEY_STEP_DEG).to_radians();
            let p = ctx.solve_key(&guess, theta, shape.press_m);
            guess.clone_from(&p.hand_qpos);
            clear.push(ctx.solve_key(&guess, theta, -0.025));
            press.push(p);
        }
        Some(Self { press, clear })
    }
}

/// What every key of one table is solved with.
struct KeyContext<'a> {
    kin: &'a mut Kinematics,
    robot: &'a cgp_env::robot::Robot,
    hand: &'a FlipHand,
    arm_q: &'a [f64],
    shape: &'a Shape,
}

impl KeyContext<'_> {
    /// The key at flip angle `theta` (rad) with the pads `depth_m` inside the face.
    fn solve_key(&mut self, guess: &[f64], theta: f64, depth_m: f64) -> Key {
        let shape = self.shape;
        let s = (theta.to_degrees() / shape.curl_end_deg).clamp(0.0, 1.0);
        let tip = lerp2(shape.tip_start_m, shape.tip_end_m, s);
        let ee_quat = palm_quat(shape.pitch_end_rad * s);
        let mid = contact_point(theta, shape.edge_offset_m, self.hand.palm_y_m);
        let ee_pos = mid - ee_quat * Vector3::new(tip[0], 0.0, tip[1]);
        let (p0, q0) = self.kin.ee_pose(self.arm_q, guess);
        let out = face_normal(theta) * (self.hand.pad_offset_m - depth_m);
        let mut targets = vec![None; self.robot.fingertips.len()];
        for &(f, y) in self.hand.press {
            let c = contact_point(theta, shape.edge_offset_m, y) + out;
            let in_ee = ee_quat.inverse() * (c - ee_pos);
            if let Some(t) = targets.get_mut(f) {
                *t = Some(p0 + q0 * in_ee);
            }
        }
        let config = IkConfig {
            max_iters: 200,
            ..IkConfig::default()
        };
        let sol = self
            .kin
            .solve_fingertips(self.arm_q, guess, &targets, &config);
        let mut hand_qpos = sol.q;
        self.hand.park(&mut hand_qpos);
        Key {
            ee_pos,
            ee_quat,
            hand_qpos,
            ik_err_m: sol.pos_err_m,
        }
    }
}

/// Where the box lies at the start: the pivot and heading of the heading frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Heading {
    /// The pivot (near bottom edge's midpoint), world, m.
    pub origin: Vector3<f64>,
    /// Yaw of the heading frame's x axis, rad.
    pub yaw_rad: f64,
}

impl Heading {
    /// The heading frame of a box lying with centre `centre` and long axis `axis` (world).
    pub fn of_lying_box(centre: Vector3<f64>, axis: Vector3<f64>, table_z: f64) -> Self {
        let mut a = Vector3::new(axis.x, axis.y, 0.0);
        if a.norm() < 1e-6 {
            a = Vector3::x();
        }
        a.normalize_mut();
        if a.dot(&Vector3::new(centre.x, centre.y, 0.0)) < 0.0 {
            a = -a;
        }
        let near = centre - a * BOX_HALF_LENGTH_M;
        Self {
            origin: Vector3::new(near.x, near.y, table_z),
            yaw_rad: a.y.atan2(a.x),
        }
    }

    /// world_from_heading rotation.
    pub fn rotation(&self) -> UnitQuaternion<f64> {
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), self.yaw_rad)
    }

    /// A key as a world-frame target, with the palm moved by `shift` (heading frame, m).
    pub fn target(&self, key: &Key, shift: Vector3<f64>) -> Target {
        let r = self.rotation();
        Target {
            ee_pos: self.origin + r * (key.ee_pos + shift),
            ee_quat: r * key.ee_quat,
            hand_qpos: key.hand_qpos.clone(),
        }
    }
}
