//! Reading solved constraint forces: the force an equality constraint carries, e.g. the
//! axial load on a thread modelled as a slide coupled to a hinge.

use mujoco_rs::prelude::MjtConstraint;

use super::Sim;
use crate::ids::EqualityId;

impl Sim {
    /// The solved force of an equality constraint's first row (`efc_force`), as of the
    /// last completed step or [`Sim::forward`]: for a joint equality
    /// `joint1 = poly(joint2)`, the generalized force it puts on `joint1` (N on a slide,
    /// N·m on a hinge). `None` while the equality is inactive, and between [`Sim::step1`]
    /// and [`Sim::step2`] (its rows are rebuilt then, their forces not yet solved).
    pub fn equality_force(&self, eq: EqualityId) -> Option<f64> {
        if self.mid_step {
            return None;
        }
        let id = i32::try_from(eq.index()).ok()?;
        let data = &self.data;
        let row = data
            .efc_type()
            .iter()
            .zip(data.efc_id())
            .position(|(&t, &i)| t == MjtConstraint::mjCNSTR_EQUALITY && i == id)?;
        // SAFETY: outside step1..step2 every one of the nefc rows has been solved (by
        // mj_step2 or mj_forward; mj_resetData leaves nefc = 0), so efc_force is initialised.
        let force = unsafe { data.efc_force() };
        force.get(row).copied()
    }
}
