//! Helpers shared by the robot and control tests.
#![allow(dead_code)]

use cgp_env::RobotSim;
use cgp_env::control::Target;
use cgp_env::rotation::rotation_error;

/// Loads a registered robot at home.
pub fn load(name: &str) -> RobotSim {
    let mut env = RobotSim::load(name).unwrap_or_else(|e| panic!("loading {name}: {e}"));
    env.reset_home();
    env
}

/// Steps `secs` of sim time.
pub fn run_secs(env: &mut RobotSim, secs: f64) {
    let steps = (secs / env.sim().timestep_secs()).round() as usize;
    for _ in 0..steps {
        env.step().expect("stable");
    }
}

/// Tracking errors against a target: position (m), orientation (rad), worst hand joint (rad).
pub fn tracking_error(env: &RobotSim, target: &Target) -> (f64, f64, f64) {
    let (pos, quat) = env.robot().ee_pose(env.sim());
    let hand = env.robot().hand.qpos(env.sim());
    let hand_err = hand
        .iter()
        .zip(&target.hand_qpos)
        .map(|(q, t)| (q - t).abs())
        .fold(0.0, f64::max);
    (
        (target.ee_pos - pos).norm(),
        rotation_error(&target.ee_quat, &quat).norm(),
        hand_err,
    )
}
