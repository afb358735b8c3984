//! The compliance controller of the paper: a Cartesian impedance controller on the arm
//! (`osc`; the deoxys operational-space law is kept as [`ArmLaw::Osc`]) and a joint-space PD controller on the hand, both computed in Rust
//! at every physics step and written to the motor actuators as torques.
//!
//! [`Controller`] holds the current policy target and the setpoint it tracks between
//! policy steps (see [`config`] for the timing and interpolation rules). The gap
//! between that setpoint a_t and the state x_t the robot reaches under contact is the
//! quantity CGP learns from.

pub mod config;
mod osc;
pub mod target;

pub use config::{
    ArmGains, ArmLaw, ConfigError, ControlConfig, DEFAULT_STIFFNESS_N_PER_M,
    DEFAULT_STIFFNESS_NM_PER_RAD, HandGains, Interpolation,
};
pub use target::{ClipReport, Clipped, Target, TargetError};

use nalgebra::Vector6;

use crate::robot::Robot;
use crate::rotation::rotation_error;
use crate::sim::Sim;

/// Counters of what the controller did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ControlStats {
    /// Physics steps controlled.
    pub steps: u64,
    /// Actuator-steps whose torque hit its limit.
    pub saturated: u64,
}

/// The arm + hand compliance controller of one robot in one model.
#[derive(Debug, Clone)]
pub struct Controller {
    config: ControlConfig,
    steps_per_policy: usize,
    /// The setpoint when the current target arrived.
    from: Target,
    /// The current policy target.
    to: Target,
    /// Physics steps since the current target arrived.
    steps_since_target: usize,
    scratch: osc::OscScratch,
    tau_arm: Vec<f64>,
    stats: ControlStats,
}

impl Controller {
    /// A controller holding the robot's current pose.
    ///
    /// # Errors
    /// [`ConfigError`] naming the first invalid setting.
    pub fn new(robot: &Robot, sim: &Sim, config: ControlConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        let hold = Target::hold(robot, sim);
        let nv = sim.model().ffi().nv as usize;
        Ok(Self {
            steps_per_policy: config.steps_per_policy(),
            config,
            from: hold.clone(),
            to: hold,
            steps_since_target: 0,
            scratch: osc::OscScratch::new(nv),
            tau_arm: vec![0.0; robot.arm.len()],
            stats: ControlStats::default(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &ControlConfig {
        &self.config
    }

    /// Physics steps per policy step.
    pub fn steps_per_policy(&self) -> usize {
        self.steps_per_policy
    }

    /// What the controller has done so far.
    pub fn stats(&self) -> ControlStats {
        self.stats
    }

    /// The current policy target a_t.
    pub fn target(&self) -> &Target {
        &self.to
    }

    /// Sets a new policy target (already clipped); the setpoint moves from where it is
    /// now, as the interpolation rule says.
    pub fn set_target(&mut self, target: Target) {
        self.from = self.setpoint();
        self.to = target;
        self.steps_since_target = 0;
    }

    /// Drops any interpolation and holds `target` exactly (used at reset).
    pub fn reset_to(&mut self, target: Target) {
        self.from = target.clone();
        self.to = target;
        self.steps_since_target = 0;
        self.stats = ControlStats::default();
    }

    /// The setpoint tracked at the current physics step.
    pub fn setpoint(&self) -> Target {
        let alpha = match self.config.interpolation {
            Interpolation::Hold => 1.0,
            Interpolation::Linear => {
                (self.steps_since_target as f64 / self.steps_per_policy as f64).min(1.0)
            }
        };
        if alpha >= 1.0 {
            return self.to.clone();
        }
        let lerp = |a: f64, b: f64| a + alpha * (b - a);
        Target {
            ee_pos: self.from.ee_pos.lerp(&self.to.ee_pos, alpha),
            ee_quat: self
                .from
                .ee_quat
                .try_slerp(&self.to.ee_quat, alpha, 1e-9)
                .unwrap_or(self.to.ee_quat),
            hand_qpos: self
                .from
                .hand_qpos
                .iter()
                .zip(&self.to.hand_qpos)
                .map(|(&a, &b)| lerp(a, b))
                .collect(),
        }
    }

    /// The velocity of the setpoint at the current physics step, [linear m/s ; angular
    /// rad/s] in the world frame: constant while a `linear` interpolation runs, zero
    /// once the target is reached and under `hold`.
    pub fn setpoint_velocity(&self) -> Vector6<f64> {
        let moving = self.config.interpolation == Interpolation::Linear
            && self.steps_since_target < self.steps_per_policy;
        if !moving {
            return Vector6::zeros();
        }
        let period_secs = self.steps_per_policy as f64 * self.config.timestep_secs;
        let lin = (self.to.ee_pos - self.from.ee_pos) / period_secs;
        let ang = rotation_error(&self.to.ee_quat, &self.from.ee_quat) / period_secs;
        Vector6::new(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)
    }

    /// Computes and writes the actuator torques for the current physics step. Call it
    /// between `Sim::step1` and `Sim::step2`.
    pub fn apply(&mut self, robot: &Robot, sim: &mut Sim) {
        self.steps_since_target += 1;
        let setpoint = self.setpoint();
        let pose = osc::PoseSetpoint {
            pos: &setpoint.ee_pos,
            quat: &setpoint.ee_quat,
            vel: self.setpoint_velocity(),
        };
        osc::arm_torques(
            robot,
            sim,
            &self.config.arm,
            pose,
            &mut self.scratch,
            &mut self.tau_arm,
        );
        let hand = &robot.hand;
        let qpos = hand.qpos(sim);
        let qvel = hand.qvel(sim);
        let gains = &self.config.hand;
        let mut saturated = 0;
        let ctrl = sim.data_mut().ctrl_mut();
        for (a, &tau) in self.tau_arm.iter().enumerate() {
            let [lo, hi] = robot.arm.torque_range[a];
            saturated += u64::from(tau < lo || tau > hi);
            ctrl[robot.arm.actuators[a].index()] = tau.clamp(lo, hi);
        }
        for j in 0..hand.len() {
            let tau = gains.kp * (setpoint.hand_qpos[j] - qpos[j]) - gains.kd * qvel[j];
            let [lo, hi] = hand.torque_range[j];
            let (lo, hi) = (
                lo.max(-gains.torque_limit_nm),
                hi.min(gains.torque_limit_nm),
            );
            saturated += u64::from(tau < lo || tau > hi);
            ctrl[hand.actuators[j].index()] = tau.clamp(lo, hi);
        }
        self.stats.steps += 1;
        self.stats.saturated += saturated;
    }
}
