//! Free-floating objects and contact queries that tasks share: posing a body on its free
//! joint, reading its pose and speed, and summing the contact forces it receives.

use cgp_env::mujoco::prelude::MjtJoint;
use cgp_env::tactile::contact_force_world;
use cgp_env::{BodyId, GeomId, Sim, SimError};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// A body with a free joint, resolved once.
#[derive(Debug, Clone, Copy)]
pub struct FreeBody {
    /// The body.
    pub body: BodyId,
    /// `qpos` address of its free joint (3 position + 4 quaternion wxyz).
    pub qpos_adr: usize,
    /// `qvel` address (3 linear + 3 angular).
    pub dof_adr: usize,
}

impl FreeBody {
    /// Resolves body `name`, whose first joint must be a free joint.
    ///
    /// # Errors
    /// [`SimError::UnknownName`] for a missing body, or a body without a free joint.
    pub fn new(sim: &Sim, name: &str) -> Result<Self, SimError> {
        let body = sim.body_id(name)?;
        let model = sim.model();
        let jnt = model.body_jntadr()[body.index()];
        let free = usize::try_from(jnt)
            .ok()
            .filter(|&j| model.jnt_type()[j] == MjtJoint::mjJNT_FREE);
        let Some(j) = free else {
            return Err(SimError::UnknownName {
                kind: "free joint of body",
                name: name.to_owned(),
            });
        };
        Ok(Self {
            body,
            qpos_adr: usize::try_from(model.jnt_qposadr()[j]).unwrap_or(0),
            dof_adr: usize::try_from(model.jnt_dofadr()[j]).unwrap_or(0),
        })
    }

    /// Places the body at `pos` (m, world) with orientation `quat`, at rest.
    pub fn set_pose(&self, sim: &mut Sim, pos: Vector3<f64>, quat: UnitQuaternion<f64>) {
        let data = sim.data_mut();
        let q = quat.into_inner();
        let values = [pos.x, pos.y, pos.z, q.w, q.i, q.j, q.k];
        data.qpos_mut()[self.qpos_adr..self.qpos_adr + 7].copy_from_slice(&values);
        data.qvel_mut()[self.dof_adr..self.dof_adr + 6].fill(0.0);
    }

    /// Position (m, world) from `qpos`.
    pub fn pos(&self, sim: &Sim) -> Vector3<f64> {
        let q = &sim.data().qpos()[self.qpos_adr..self.qpos_adr + 3];
        Vector3::new(q[0], q[1], q[2])
    }

    /// Orientation world_from_body from `qpos`.
    pub fn quat(&self, sim: &Sim) -> UnitQuaternion<f64> {
        let q = &sim.data().qpos()[self.qpos_adr + 3..self.qpos_adr + 7];
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]))
    }

    /// Linear speed, m/s.
    pub fn speed_mps(&self, sim: &Sim) -> f64 {
        self.velocity_mps(sim).norm()
    }

    /// Linear velocity, m/s (world).
    pub fn velocity_mps(&self, sim: &Sim) -> Vector3<f64> {
        let v = &sim.data().qvel()[self.dof_adr..self.dof_adr + 3];
        Vector3::new(v[0], v[1], v[2])
    }

    /// Angular speed, rad/s.
    pub fn angular_speed_radps(&self, sim: &Sim) -> f64 {
        let v = &sim.data().qvel()[self.dof_adr + 3..self.dof_adr + 6];
        Vector3::new(v[0], v[1], v[2]).norm()
    }
}

/// The rotation matrix world_from_body of `body` (from `xmat`).
pub fn body_rotation(sim: &Sim, body: BodyId) -> Matrix3<f64> {
    let m = sim.data().xmat()[body.index()];
    Matrix3::from_row_slice(&m)
}

/// The world position of `body` (from `xpos`).
pub fn body_pos(sim: &Sim, body: BodyId) -> Vector3<f64> {
    Vector3::from(sim.data().xpos()[body.index()])
}

/// Whether a geom belongs to one of `bodies`.
fn geom_in(sim: &Sim, geom: i32, bodies: &[BodyId]) -> bool {
    usize::try_from(geom)
        .ok()
        .map(|g| sim.model().geom_bodyid()[g])
        .and_then(|b| usize::try_from(b).ok())
        .is_some_and(|b| bodies.iter().any(|x| x.index() == b))
}

/// The magnitude of every contact force between a geom of `bodies` and any other body,
/// N, with the geom of the other side.
pub fn contacts_on(sim: &Sim, bodies: &[BodyId]) -> Vec<(GeomId, f64)> {
    let mut out = Vec::new();
    for (i, c) in sim.data().contact().iter().enumerate() {
        let (a, b) = (geom_in(sim, c.geom1, bodies), geom_in(sim, c.geom2, bodies));
        if a == b {
            continue;
        }
        let other = if a { c.geom2 } else { c.geom1 };
        let f = contact_force_world(sim, i).norm();
        out.push((GeomId::from(usize::try_from(other).unwrap_or(0)), f));
    }
    out
}

/// Whether any geom of `a` touches any geom of `b` (a contact with penetration).
pub fn touching(sim: &Sim, a: &[BodyId], b: &[BodyId]) -> bool {
    sim.data().contact().iter().any(|c| {
        c.dist <= 0.0
            && ((geom_in(sim, c.geom1, a) && geom_in(sim, c.geom2, b))
                || (geom_in(sim, c.geom1, b) && geom_in(sim, c.geom2, a)))
    })
}

/// The bodies of the subtree rooted at `root` (the root included).
pub fn subtree(sim: &Sim, root: BodyId) -> Vec<BodyId> {
    let model = sim.model();
    let n = model.body_parentid().len();
    (0..n)
        .filter(|&b| {
            let mut cur = b;
            loop {
                if cur == root.index() {
                    return true;
                }
                if cur == 0 {
                    return false;
                }
                cur = usize::try_from(model.body_parentid()[cur]).unwrap_or(0);
            }
        })
        .map(BodyId::from)
        .collect()
}
