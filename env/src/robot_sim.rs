//! [`RobotSim`]: a [`Sim`] with one robot and its compliance controller, stepped at the
//! physics rate with the controller computed between `mj_step1` and `mj_step2`, and at
//! the policy rate by [`RobotSim::step_policy`].

use std::path::Path;

use crate::control::{ClipReport, ConfigError, ControlConfig, Controller, Target, TargetError};
use crate::error::SimError;
use crate::robot::{Robot, RobotError, RobotSpec, assets_dir, robot_spec};
use crate::sim::Sim;
use crate::spaces::Layout;

/// What can go wrong building or driving a [`RobotSim`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RobotSimError {
    /// The robot is unknown or its model is inconsistent.
    #[error(transparent)]
    Robot(#[from] RobotError),
    /// The control configuration is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A target cannot be used.
    #[error(transparent)]
    Target(#[from] TargetError),
    /// Loading or stepping failed.
    #[error(transparent)]
    Sim(#[from] SimError),
}

/// A simulation of one robot under its compliance controller.
#[derive(Debug)]
pub struct RobotSim {
    sim: Sim,
    robot: Robot,
    controller: Controller,
    target_layout: Layout,
}

impl RobotSim {
    /// Loads a registered robot's base scene with its default controller.
    ///
    /// # Errors
    /// [`RobotSimError`] for an unknown name (listing the available ones) or a bad model.
    pub fn load(name: &str) -> Result<Self, RobotSimError> {
        let spec = robot_spec(name).map_err(RobotError::from)?;
        let sim = Sim::from_file(assets_dir().join(spec.scene_file))?;
        Self::new(sim, spec, (spec.default_control)())
    }

    /// Loads a scene file that contains `spec`'s robot.
    ///
    /// # Errors
    /// As [`RobotSim::new`], plus load errors.
    pub fn from_file(
        path: &Path,
        spec: &'static RobotSpec,
        config: ControlConfig,
    ) -> Result<Self, RobotSimError> {
        Self::new(Sim::from_file(path)?, spec, config)
    }

    /// Wraps `sim`, which must contain `spec`'s robot: sets the physics timestep from
    /// `config`, puts the robot at home and holds it there.
    ///
    /// # Errors
    /// [`RobotSimError::Config`] naming a bad setting, or [`RobotSimError::Robot`] naming
    /// a missing element.
    pub fn new(
        mut sim: Sim,
        spec: &'static RobotSpec,
        config: ControlConfig,
    ) -> Result<Self, RobotSimError> {
        config.validate()?;
        sim.set_timestep_secs(config.timestep_secs)?;
        let robot = Robot::new(&sim, spec)?;
        robot.set_home(&mut sim);
        let controller = Controller::new(&robot, &sim, config)?;
        Ok(Self {
            target_layout: spec.target_layout(),
            sim,
            robot,
            controller,
        })
    }

    /// Resets the simulation (`mj_resetData`), puts the robot at home and holds it.
    pub fn reset_home(&mut self) {
        self.sim.reset();
        self.robot.set_home(&mut self.sim);
        self.controller
            .reset_to(Target::hold(&self.robot, &self.sim));
    }

    /// Puts the arm and hand joints at `arm_q` / `hand_q` with zero velocity (other bodies
    /// untouched), recomputes the derived quantities and holds the new configuration.
    /// For randomised initial robot states.
    ///
    /// # Errors
    /// [`SimError::LengthMismatch`] naming a wrong-length vector, [`SimError::NotFinite`]
    /// for a non-finite entry; nothing is changed then.
    pub fn set_joint_positions(&mut self, arm_q: &[f64], hand_q: &[f64]) -> Result<(), SimError> {
        let groups = [
            ("arm_q", &self.robot.arm, arm_q),
            ("hand_q", &self.robot.hand, hand_q),
        ];
        for (name, group, q) in groups {
            if q.len() != group.len() {
                return Err(SimError::LengthMismatch {
                    name,
                    expected: group.len(),
                    got: q.len(),
                });
            }
            if q.iter().any(|v| !v.is_finite()) {
                return Err(SimError::NotFinite {
                    name: name.to_owned(),
                    value: q.to_vec(),
                });
            }
        }
        let data = self.sim.data_mut();
        for (group, q) in [(&self.robot.arm, arm_q), (&self.robot.hand, hand_q)] {
            for (&adr, &v) in group.qpos_adr.iter().zip(q) {
                data.qpos_mut()[adr] = v;
            }
            for &dof in &group.dof_adr {
                data.qvel_mut()[dof] = 0.0;
            }
        }
        self.sim.forward();
        self.hold();
        Ok(())
    }

    /// Makes the current configuration the controller's target (and setpoint).
    pub fn hold(&mut self) {
        self.controller
            .reset_to(Target::hold(&self.robot, &self.sim));
    }

    /// The simulation.
    pub fn sim(&self) -> &Sim {
        &self.sim
    }

    /// The simulation, mutably (e.g. to place objects).
    pub fn sim_mut(&mut self) -> &mut Sim {
        &mut self.sim
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// The controller.
    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    /// The state x_t.
    pub fn state(&self) -> Vec<f64> {
        self.robot.state(&self.sim)
    }

    /// The layout of a_t.
    pub fn target_layout(&self) -> &Layout {
        &self.target_layout
    }

    /// Sets a new target from a flat a_t, clipping the hand to its joint ranges.
    ///
    /// # Errors
    /// [`TargetError`] for a wrong length, a NaN/inf entry or a degenerate rot6D; the
    /// previous target stays in force.
    pub fn apply_action(&mut self, action: &[f64]) -> Result<ClipReport, TargetError> {
        let target = Target::from_action(&self.target_layout, action)?;
        Ok(self.set_target(target))
    }

    /// Sets a new target, clipping the hand to its joint ranges.
    pub fn set_target(&mut self, mut target: Target) -> ClipReport {
        let report = target.clip_to(&self.robot);
        self.controller.set_target(target);
        report
    }

    /// One physics step with the controller computed in between `mj_step1` and `mj_step2`.
    ///
    /// # Errors
    /// [`SimError`] on divergence.
    pub fn step(&mut self) -> Result<(), SimError> {
        self.sim.step1()?;
        self.controller.apply(&self.robot, &mut self.sim);
        self.sim.step2()
    }

    /// One policy period of physics steps.
    ///
    /// # Errors
    /// [`SimError`] on divergence.
    pub fn step_policy(&mut self) -> Result<(), SimError> {
        (0..self.controller.steps_per_policy()).try_for_each(|_| self.step())
    }
}
