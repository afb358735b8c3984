//! Controller targets a_t: parsing the flat action vector, rejecting non-finite values,
//! and clipping hand targets to the joint ranges.
//!
//! **Clipping rule.** Each hand joint target is clamped to that joint's `range` in the
//! MJCF, `[lo, hi]`. Every clamped entry is reported in [`ClipReport`] with the requested
//! and the applied value; nothing is clipped silently. The end-effector position and
//! rot6D are not clipped: the impedance controller is compliant and MuJoCo's joint-limit
//! constraints keep the arm in range.

use nalgebra::{UnitQuaternion, Vector3};

use crate::robot::Robot;
use crate::rotation::{Rot6dError, hemisphere_wxyz, rot6d_from_rotation, rotation_from_rot6d};
use crate::spaces::{Layout, names};

/// A setpoint for the arm (end-effector pose, world frame) and the hand (joint positions).
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    /// End-effector position, m, world.
    pub ee_pos: Vector3<f64>,
    /// End-effector orientation, world_from_ee.
    pub ee_quat: UnitQuaternion<f64>,
    /// Hand joint positions, rad.
    pub hand_qpos: Vec<f64>,
}

/// A target that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TargetError {
    /// The action vector has the wrong length.
    #[error("target has {got} values, expected {expected} ({layout})")]
    WrongLength {
        /// The layout's dimension.
        expected: usize,
        /// The length given.
        got: usize,
        /// The layout, spelled out.
        layout: String,
    },
    /// NaN or ±inf in the target.
    #[error("target {field}[{index}] is {value}: targets must be finite")]
    NonFinite {
        /// The layout field holding it.
        field: &'static str,
        /// Index within that field.
        index: usize,
        /// The value.
        value: f64,
    },
    /// The rot6D part is degenerate.
    #[error(transparent)]
    Rot6d(#[from] Rot6dError),
}

/// One clipped hand-joint target.
#[derive(Debug, Clone, PartialEq)]
pub struct Clipped {
    /// The joint.
    pub joint: &'static str,
    /// What was asked for, rad.
    pub requested: f64,
    /// What is used, rad (the nearer end of the joint range).
    pub applied: f64,
}

/// The clipping applied to one target.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ClipReport {
    /// The hand joints whose targets were clamped.
    pub clipped: Vec<Clipped>,
}

impl ClipReport {
    /// Whether nothing was clipped.
    pub fn is_empty(&self) -> bool {
        self.clipped.is_empty()
    }
}

impl Target {
    /// Parses a flat a_t = [ee_pos, ee_rot6d, hand_qpos] laid out by `layout`.
    ///
    /// # Errors
    /// [`TargetError`] for a wrong length, a non-finite entry (named by field and index)
    /// or a degenerate rot6D.
    pub fn from_action(layout: &Layout, action: &[f64]) -> Result<Self, TargetError> {
        if action.len() != layout.dim() {
            let spelled = layout
                .fields()
                .iter()
                .map(|f| format!("{}: {}", f.name, f.range.len()))
                .collect::<Vec<_>>();
            return Err(TargetError::WrongLength {
                expected: layout.dim(),
                got: action.len(),
                layout: spelled.join(", "),
            });
        }
        if let Some((i, &value)) = action.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            let field = layout
                .field_of(i)
                .map_or(("?", 0), |f| (f.name, i - f.range.start));
            return Err(TargetError::NonFinite {
                field: field.0,
                index: field.1,
                value,
            });
        }
        let slice = |name| layout.range(name).map(|r| &action[r]).unwrap_or(&[]);
        let pos = slice(names::EE_POS);
        let rot6d: [f64; 6] =
            slice(names::EE_ROT6D)
                .try_into()
                .map_err(|_| TargetError::WrongLength {
                    expected: 6,
                    got: slice(names::EE_ROT6D).len(),
                    layout: names::EE_ROT6D.to_owned(),
                })?;
        let rotation = rotation_from_rot6d(&rot6d)?;
        Ok(Self {
            ee_pos: Vector3::new(pos[0], pos[1], pos[2]),
            ee_quat: UnitQuaternion::from_rotation_matrix(&rotation),
            hand_qpos: slice(names::HAND_QPOS).to_vec(),
        })
    }

    /// The flat a_t of this target.
    pub fn to_action(&self) -> Vec<f64> {
        let mut a = Vec::with_capacity(9 + self.hand_qpos.len());
        a.extend(self.ee_pos.iter());
        a.extend(rot6d_from_rotation(&self.ee_quat.to_rotation_matrix()));
        a.extend(&self.hand_qpos);
        a
    }

    /// The target that holds the robot where it is now (a_t equal to x_t).
    pub fn hold(robot: &Robot, sim: &crate::Sim) -> Self {
        let (ee_pos, ee_quat) = robot.ee_pose(sim);
        Self {
            ee_pos,
            ee_quat,
            hand_qpos: robot.hand.qpos(sim),
        }
    }

    /// Clamps the hand targets to the joint ranges, reporting each clamp.
    pub fn clip_to(&mut self, robot: &Robot) -> ClipReport {
        let mut report = ClipReport::default();
        for (i, q) in self.hand_qpos.iter_mut().enumerate() {
            let [lo, hi] = robot.hand.range[i];
            let applied = q.clamp(lo, hi);
            if applied != *q {
                report.clipped.push(Clipped {
                    joint: robot.hand.names[i],
                    requested: *q,
                    applied,
                });
                *q = applied;
            }
        }
        report
    }

    /// The state-like form [ee_pos, ee_quat (wxyz, on the hemisphere of `reference`, as
    /// [`crate::robot::Robot::state`] gives it), hand_qpos].
    pub fn to_state(&self, reference: &UnitQuaternion<f64>) -> Vec<f64> {
        let mut x = Vec::with_capacity(7 + self.hand_qpos.len());
        x.extend(self.ee_pos.iter());
        x.extend(hemisphere_wxyz(&self.ee_quat, reference));
        x.extend(&self.hand_qpos);
        x
    }
}
