//! Robots: the registry ([`registry`]) and [`Robot`], a robot's names resolved once to
//! ids and addresses in one compiled model, with its state x_t and home configuration.

pub mod registry;

use nalgebra::{UnitQuaternion, Vector3};

pub use registry::{
    ROBOTS, RobotSpec, RobotSummary, TactileKind, UnknownRobot, assets_dir, robot_spec,
};

use crate::error::SimError;
use crate::ids::{ActuatorId, CameraId, JointId, SiteId};
use crate::rotation::{hemisphere_wxyz, rotation_from_xmat};
use crate::sim::Sim;

/// What can be wrong with a robot's model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RobotError {
    /// The robot name is not registered.
    #[error(transparent)]
    Unknown(#[from] UnknownRobot),
    /// Loading or name resolution failed.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// A robot joint is not a 1-dof hinge or slide joint.
    #[error("robot {robot}: joint {joint:?} must be a hinge or slide joint")]
    NotOneDof {
        /// The robot.
        robot: &'static str,
        /// The joint.
        joint: &'static str,
    },
    /// The actuator `<joint>_motor` does not drive its joint.
    #[error("robot {robot}: actuator {actuator:?} does not drive joint {joint:?}")]
    ActuatorMismatch {
        /// The robot.
        robot: &'static str,
        /// The actuator name.
        actuator: String,
        /// The joint it should drive.
        joint: &'static str,
    },
    /// The home configuration numeric is missing or has the wrong size.
    #[error("robot {robot}: <numeric name={numeric:?}> must hold {expected} values, found {found}")]
    BadHome {
        /// The robot.
        robot: &'static str,
        /// The numeric's name.
        numeric: &'static str,
        /// Joints of the robot (arm + hand).
        expected: usize,
        /// Values found (0 if missing).
        found: usize,
    },
}

/// A group of 1-dof joints with their actuators, resolved in one model.
#[derive(Debug, Clone)]
pub struct JointGroup {
    /// Joint names, in order.
    pub names: &'static [&'static str],
    /// Joint ids.
    pub joints: Vec<JointId>,
    /// `qpos` address of each joint.
    pub qpos_adr: Vec<usize>,
    /// `qvel`/dof address of each joint.
    pub dof_adr: Vec<usize>,
    /// The `<joint>_motor` actuator of each joint.
    pub actuators: Vec<ActuatorId>,
    /// Joint range `[lo, hi]` in radians (±∞ for unlimited joints).
    pub range: Vec<[f64; 2]>,
    /// Actuator torque range `[lo, hi]` in N·m (±∞ when not limited).
    pub torque_range: Vec<[f64; 2]>,
}

impl JointGroup {
    fn resolve(
        sim: &Sim,
        robot: &'static str,
        names: &'static [&'static str],
    ) -> Result<Self, RobotError> {
        let model = sim.model();
        let mut group = Self {
            names,
            joints: Vec::new(),
            qpos_adr: Vec::new(),
            dof_adr: Vec::new(),
            actuators: Vec::new(),
            range: Vec::new(),
            torque_range: Vec::new(),
        };
        for &name in names {
            let joint = sim.joint_id(name)?;
            let j = joint.index();
            let jtype = model.jnt_type()[j];
            if !matches!(
                jtype,
                mujoco_rs::prelude::MjtJoint::mjJNT_HINGE
                    | mujoco_rs::prelude::MjtJoint::mjJNT_SLIDE
            ) {
                return Err(RobotError::NotOneDof { robot, joint: name });
            }
            let actuator_name = format!("{name}_motor");
            let actuator = sim.actuator_id(&actuator_name)?;
            let a = actuator.index();
            if usize::try_from(model.actuator_trnid()[a][0]).ok() != Some(j) {
                return Err(RobotError::ActuatorMismatch {
                    robot,
                    actuator: actuator_name,
                    joint: name,
                });
            }
            let limited = model.jnt_limited()[j];
            let r = model.jnt_range()[j];
            let ctrl_limited = model.actuator_ctrllimited()[a];
            let c = model.actuator_ctrlrange()[a];
            group.joints.push(joint);
            group.qpos_adr.push(to_index(model.jnt_qposadr()[j]));
            group.dof_adr.push(to_index(model.jnt_dofadr()[j]));
            group.actuators.push(actuator);
            group.range.push(if limited {
                [r[0], r[1]]
            } else {
                [f64::NEG_INFINITY, f64::INFINITY]
            });
            group.torque_range.push(if ctrl_limited {
                [c[0], c[1]]
            } else {
                [f64::NEG_INFINITY, f64::INFINITY]
            });
        }
        Ok(group)
    }

    /// Number of joints.
    pub fn len(&self) -> usize {
        self.joints.len()
    }

    /// Whether the group is empty.
    pub fn is_empty(&self) -> bool {
        self.joints.is_empty()
    }

    /// Current joint positions.
    pub fn qpos(&self, sim: &Sim) -> Vec<f64> {
        let qpos = sim.data().qpos();
        self.qpos_adr.iter().map(|&a| qpos[a]).collect()
    }

    /// Current joint velocities.
    pub fn qvel(&self, sim: &Sim) -> Vec<f64> {
        let qvel = sim.data().qvel();
        self.dof_adr.iter().map(|&a| qvel[a]).collect()
    }
}

/// A robot resolved in one compiled model.
#[derive(Debug, Clone)]
pub struct Robot {
    spec: &'static RobotSpec,
    /// The arm joints.
    pub arm: JointGroup,
    /// The hand joints.
    pub hand: JointGroup,
    /// The end-effector site.
    pub ee_site: SiteId,
    /// The fingertip sites.
    pub fingertips: Vec<SiteId>,
    /// The camera mounted on the hand.
    pub wrist_camera: CameraId,
    /// The home configuration, arm joints then hand joints.
    pub home: Vec<f64>,
    /// The end-effector orientation at home (world_from_ee): the reference whose
    /// hemisphere the state's quaternion takes ([`crate::rotation::hemisphere_wxyz`]).
    pub ee_reference: UnitQuaternion<f64>,
}

impl Robot {
    /// Resolves `spec`'s names in `sim`'s model.
    ///
    /// # Errors
    /// [`RobotError`] naming the missing or inconsistent element.
    pub fn new(sim: &Sim, spec: &'static RobotSpec) -> Result<Self, RobotError> {
        let arm = JointGroup::resolve(sim, spec.name, spec.arm_joints)?;
        let hand = JointGroup::resolve(sim, spec.name, spec.hand_joints)?;
        let ee_site = sim.site_id(spec.ee_site)?;
        let fingertips = spec
            .fingertip_sites
            .iter()
            .map(|s| sim.site_id(s))
            .collect::<Result<_, _>>()?;
        let wrist_camera = sim.camera_id(spec.wrist_camera)?;
        let home = read_numeric(sim, spec.home_numeric).unwrap_or_default();
        let expected = arm.len() + hand.len();
        if home.len() != expected {
            return Err(RobotError::BadHome {
                robot: spec.name,
                numeric: spec.home_numeric,
                expected,
                found: home.len(),
            });
        }
        let mut robot = Self {
            spec,
            arm,
            hand,
            ee_site,
            fingertips,
            wrist_camera,
            home,
            ee_reference: UnitQuaternion::identity(),
        };
        robot.ee_reference = robot.home_ee_orientation(sim)?;
        Ok(robot)
    }

    /// The end-effector orientation at home, from forward kinematics on a scratch copy of
    /// `sim`'s model (`sim` itself is not touched).
    fn home_ee_orientation(&self, sim: &Sim) -> Result<UnitQuaternion<f64>, RobotError> {
        let mut scratch = Sim::from_model(
            sim.model().clone(),
            format!("{} (home pose)", sim.source_name()),
        )?;
        self.set_home(&mut scratch);
        Ok(self.ee_pose(&scratch).1)
    }

    /// The registry entry.
    pub fn spec(&self) -> &'static RobotSpec {
        self.spec
    }

    /// Home joint positions of the arm.
    pub fn home_arm(&self) -> &[f64] {
        &self.home[..self.arm.len()]
    }

    /// Home joint positions of the hand.
    pub fn home_hand(&self) -> &[f64] {
        &self.home[self.arm.len()..]
    }

    /// Puts the robot's joints at home with zero velocity (other bodies untouched) and
    /// recomputes the derived quantities.
    pub fn set_home(&self, sim: &mut Sim) {
        let data = sim.data_mut();
        let adrs = self.arm.qpos_adr.iter().chain(&self.hand.qpos_adr);
        for (&adr, &q) in adrs.zip(&self.home) {
            data.qpos_mut()[adr] = q;
        }
        for &dof in self.arm.dof_adr.iter().chain(&self.hand.dof_adr) {
            data.qvel_mut()[dof] = 0.0;
        }
        sim.forward();
    }

    /// End-effector position (m, world) and orientation (world_from_ee).
    pub fn ee_pose(&self, sim: &Sim) -> (Vector3<f64>, UnitQuaternion<f64>) {
        let data = sim.data();
        let p = data.site_xpos()[self.ee_site.index()];
        let rotation = rotation_from_xmat(&data.site_xmat()[self.ee_site.index()]);
        (
            Vector3::new(p[0], p[1], p[2]),
            UnitQuaternion::from_rotation_matrix(&rotation),
        )
    }

    /// The state x_t = [ee_pos, ee_quat (wxyz, on the hemisphere of [`Self::ee_reference`]),
    /// hand_qpos].
    pub fn state(&self, sim: &Sim) -> Vec<f64> {
        let (pos, quat) = self.ee_pose(sim);
        let mut x = Vec::with_capacity(7 + self.hand.len());
        x.extend(pos.iter());
        x.extend(hemisphere_wxyz(&quat, &self.ee_reference));
        x.extend(self.hand.qpos(sim));
        x
    }

    /// Fingertip site positions (m, world), in the spec's order.
    pub fn fingertip_pos(&self, sim: &Sim) -> Vec<Vector3<f64>> {
        let xpos = sim.data().site_xpos();
        self.fingertips
            .iter()
            .map(|s| Vector3::from(xpos[s.index()]))
            .collect()
    }
}

/// The values of `<numeric name=...>`, if the model has it.
pub fn read_numeric(sim: &Sim, name: &str) -> Option<Vec<f64>> {
    let model = sim.model();
    let id = model.name_to_id(mujoco_rs::prelude::MjtObjBase::mjOBJ_NUMERIC, name)?;
    let adr = usize::try_from(model.numeric_adr()[id]).ok()?;
    let size = usize::try_from(model.numeric_size()[id]).ok()?;
    model
        .numeric_data()
        .get(adr..adr + size)
        .map(<[f64]>::to_vec)
}

fn to_index(v: i32) -> usize {
    usize::try_from(v).unwrap_or(usize::MAX)
}
