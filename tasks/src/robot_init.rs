//! Randomised initial robot states: the end-effector is moved from home by a uniform
//! offset in position and yaw (solved by IK so the arm starts at rest on the pose), and
//! each hand joint gets a uniform offset, clamped to its range.

use cgp_env::RobotSim;
use cgp_env::kinematics::{IkConfig, Kinematics};
use nalgebra::{UnitQuaternion, Vector3};
use rand::RngExt;
use serde::{Deserialize, Serialize};

use crate::seeding::TaskRng;
use crate::task::TaskError;

/// The ranges of the initial robot state, around home.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RobotInit {
    /// Largest end-effector offset per axis (x, y, z), m.
    pub pos_m: [f64; 3],
    /// Largest yaw offset about world z, rad.
    pub yaw_rad: f64,
    /// Largest offset of each hand joint, rad.
    pub hand_rad: f64,
}

impl Default for RobotInit {
    /// ±2 cm, ±2 cm, ±1.5 cm; ±0.1 rad yaw; ±0.05 rad per hand joint.
    fn default() -> Self {
        Self {
            pos_m: [0.02, 0.02, 0.015],
            yaw_rad: 0.1,
            hand_rad: 0.05,
        }
    }
}

impl RobotInit {
    /// Checks every range is finite and non-negative; `field` names the setting (e.g.
    /// `egg.robot`).
    ///
    /// # Errors
    /// [`TaskError::BadSetting`] naming `field`.
    pub fn validate(&self, field: &'static str) -> Result<(), TaskError> {
        let values: Vec<f64> = self
            .pos_m
            .iter()
            .copied()
            .chain([self.yaw_rad, self.hand_rad])
            .collect();
        if values.iter().any(|v| !v.is_finite() || *v < 0.0) {
            return Err(TaskError::BadSetting {
                field,
                value: format!("{self:?}"),
                reason: "robot offsets must be finite and >= 0".to_owned(),
            });
        }
        Ok(())
    }
}

/// The initial robot state that was drawn.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct InitialRobot {
    /// End-effector offset from home, m (world).
    pub offset_m: [f64; 3],
    /// Yaw offset, rad.
    pub yaw_rad: f64,
    /// Hand joint offsets from home (before clamping), rad.
    pub hand_offset_rad: Vec<f64>,
}

/// Draws an initial state within `init` around home and puts the robot there, at rest,
/// holding it. Call right after [`RobotSim::reset_home`].
///
/// # Errors
/// [`TaskError::Reset`] if the IK for the drawn pose does not converge.
pub fn randomize_robot(
    env: &mut RobotSim,
    init: &RobotInit,
    rng: &mut TaskRng,
    task: &'static str,
) -> Result<InitialRobot, TaskError> {
    let mut sym = |r: f64| {
        if r > 0.0 {
            rng.random_range(-r..=r)
        } else {
            0.0
        }
    };
    let offset_m = init.pos_m.map(&mut sym);
    let yaw_rad = sym(init.yaw_rad);
    let hand_offset_rad: Vec<f64> = (0..env.robot().hand.len())
        .map(|_| sym(init.hand_rad))
        .collect();

    let robot = env.robot().clone();
    let (pos, quat) = robot.ee_pose(env.sim());
    let goal_pos = pos + Vector3::from(offset_m);
    let goal_quat = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw_rad) * quat;
    let hand_q: Vec<f64> = robot
        .home_hand()
        .iter()
        .zip(&hand_offset_rad)
        .zip(&robot.hand.range)
        .map(|((q, d), r)| (q + d).clamp(r[0], r[1]))
        .collect();
    let mut kin = Kinematics::new(env.sim(), &robot)?;
    let ik = kin.solve_arm_pose(
        robot.home_arm(),
        &hand_q,
        &goal_pos,
        &goal_quat,
        &IkConfig::default(),
    );
    if !ik.converged {
        return Err(TaskError::Reset {
            task,
            reason: format!(
                "IK for the initial end-effector offset {offset_m:?} m, yaw {yaw_rad:.3} rad did \
                 not converge ({:.2e} m, {:.2e} rad left)",
                ik.pos_err_m, ik.rot_err_rad
            ),
        });
    }
    env.set_joint_positions(&ik.q, &hand_q)?;
    Ok(InitialRobot {
        offset_m,
        yaw_rad,
        hand_offset_rad,
    })
}
