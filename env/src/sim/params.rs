//! Setters of the model's plain per-element parameters (timestep, a static body's
//! position, a geom's colour, a joint's dry friction): values MuJoCo reads at every step
//! and that change no size or index, so writing them through the model pointer is safe.
//! Each checks its value and names the element it would have changed.

use mujoco_rs::prelude::MjtJoint;

use super::Sim;
use crate::error::SimError;
use crate::ids::{BodyId, GeomId, JointId};

impl Sim {
    /// Sets the physics timestep (`opt.timestep`).
    ///
    /// # Errors
    /// [`SimError::BadTimestep`] unless it is positive and finite.
    pub fn set_timestep_secs(&mut self, timestep_secs: f64) -> Result<(), SimError> {
        if !(timestep_secs.is_finite() && timestep_secs > 0.0) {
            return Err(SimError::BadTimestep { timestep_secs });
        }
        // SAFETY: the timestep is a plain option; changing it changes no size or index.
        unsafe { self.data.model_mut().opt_mut().timestep = timestep_secs };
        Ok(())
    }

    /// Moves a static body (welded to the world: no joints and not mocap, nor any of its
    /// ancestors) to `pos_m` in its parent's frame (`body_pos`) and recomputes the derived
    /// quantities. For per-episode scene randomisation such as the table height; the change
    /// lives in the model, so it survives [`Sim::reset`].
    ///
    /// # Errors
    /// [`SimError::NotStatic`] naming a body that moves, [`SimError::NotFinite`] for a
    /// non-finite position.
    pub fn set_static_body_pos(&mut self, body: BodyId, pos_m: [f64; 3]) -> Result<(), SimError> {
        let name = self
            .name_of::<BodyId>(body.index())
            .unwrap_or("?")
            .to_owned();
        if pos_m.iter().any(|v| !v.is_finite()) {
            return Err(SimError::NotFinite {
                name: format!("position of body {name:?}"),
                value: pos_m.to_vec(),
            });
        }
        let model = self.model();
        let static_body = body.index() != 0
            && model.body_weldid()[body.index()] == 0
            && model.body_mocapid()[body.index()] < 0;
        if !static_body {
            return Err(SimError::NotStatic { name });
        }
        // SAFETY: body_pos is a plain per-body parameter; no size or index changes.
        unsafe { self.data.model_mut().body_pos_mut()[body.index()] = pos_m };
        self.data.forward();
        Ok(())
    }

    /// Sets a geom's colour (`geom_rgba`, in the model, so it survives [`Sim::reset`]),
    /// e.g. to show cleared dirt in the camera images.
    ///
    /// # Errors
    /// [`SimError::NotFinite`] for a non-finite colour.
    pub fn set_geom_rgba(&mut self, geom: GeomId, rgba: [f32; 4]) -> Result<(), SimError> {
        if rgba.iter().any(|v| !v.is_finite()) {
            let name = self
                .name_of::<GeomId>(geom.index())
                .unwrap_or("?")
                .to_owned();
            return Err(SimError::NotFinite {
                name: format!("rgba of geom {name:?}"),
                value: rgba.iter().map(|&v| f64::from(v)).collect(),
            });
        }
        // SAFETY: geom_rgba is a plain per-geom visual parameter; no size or index changes.
        unsafe { self.data.model_mut().geom_rgba_mut()[geom.index()] = rgba };
        Ok(())
    }

    /// Sets the dry friction (`dof_frictionloss`) of every degree of freedom of a hinge or
    /// slide joint, N·m (hinge) or N (slide). MuJoCo turns it into a friction constraint
    /// at the next step: the joint sticks until the other forces on it exceed this value.
    /// For friction that changes with load, e.g. a thread whose resisting torque grows
    /// with the axial force it carries. The change lives in the model, so it survives
    /// [`Sim::reset`].
    ///
    /// # Errors
    /// [`SimError::BadFrictionLoss`] naming the joint for a negative or non-finite value or
    /// a ball or free joint.
    pub fn set_joint_frictionloss(
        &mut self,
        joint: JointId,
        frictionloss: f64,
    ) -> Result<(), SimError> {
        let j = joint.index();
        let model = self.model();
        let scalar = matches!(
            model.jnt_type()[j],
            MjtJoint::mjJNT_SLIDE | MjtJoint::mjJNT_HINGE
        );
        if !(frictionloss.is_finite() && frictionloss >= 0.0 && scalar) {
            return Err(SimError::BadFrictionLoss {
                joint: self.name_of::<JointId>(j).unwrap_or("?").to_owned(),
                frictionloss,
                rule: if scalar {
                    "must be finite and >= 0"
                } else {
                    "only a hinge or slide joint takes a scalar friction"
                },
            });
        }
        let dof = usize::try_from(model.jnt_dofadr()[j]).unwrap_or(0);
        // SAFETY: dof_frictionloss is a plain per-dof parameter; no size or index changes.
        unsafe { self.data.model_mut().dof_frictionloss_mut()[dof] = frictionloss };
        Ok(())
    }

    /// A joint's dry friction (`dof_frictionloss` of its first degree of freedom).
    pub fn joint_frictionloss(&self, joint: JointId) -> f64 {
        let model = self.model();
        let dof = usize::try_from(model.jnt_dofadr()[joint.index()]).unwrap_or(0);
        model.dof_frictionloss()[dof]
    }
}
