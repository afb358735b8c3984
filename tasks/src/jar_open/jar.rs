//! [`Jar`]: the jar, its thread follower and the lid of `assets/objects/jar.xml`, resolved
//! once, with the thread state (turned angle, engaged or not) and the poses the task and
//! the demonstrator read.
//!
//! The jar is a mocap body (fixed in the world; posed through `mocap_pos`/`mocap_quat`).
//! The thread follower `jar_thread` sits on the jar's rim with a hinge and a slide about the
//! jar axis, coupled by the equality `jar_thread_pitch` (slide = pitch · hinge). The lid is a
//! free body welded to the follower (`jar_lid_thread`) while the thread is engaged; switching
//! both equalities off lets it come free. The coupling's solved force is the thread's axial
//! load ([`Jar::axial_load_n`]), from which the task sets the hinge's dry friction
//! ([`Jar::set_thread_friction_nm`]).

use cgp_env::{BodyId, EqualityId, JointId, Sim, SimError};
use nalgebra::{UnitQuaternion, Vector3};

use crate::objects::{FreeBody, body_pos, touching};

/// Height of the jar's rim above its bottom (the table top), m (the object file's neck top).
pub const RIM_HEIGHT_M: f64 = 0.100;
/// Outer radius of the lid's grip band, m (the object file's band boxes' outer faces).
pub const LID_RADIUS_M: f64 = 0.031;
/// The lid's origin (underside of its top plate) sits this far above the follower (the rim)
/// while the thread is engaged, m (the weld's relative pose at qpos0).
pub const LID_GAP_M: f64 = 0.001;
/// The lid's grip band reaches this far below its origin, m.
pub const LID_DEPTH_M: f64 = 0.024;

/// The jar and its lid, resolved in a loaded scene.
#[derive(Debug, Clone)]
pub struct Jar {
    /// The jar body (mocap).
    pub jar: BodyId,
    mocap: usize,
    /// The lid (free body).
    pub lid: FreeBody,
    hinge: JointId,
    pitch: EqualityId,
    hinge_qpos: usize,
    slide_qpos: usize,
    hinge_dof: usize,
    slide_dof: usize,
    pitch_eq: usize,
    weld_eq: usize,
    pitch_m_per_rad: f64,
}

fn scalar_joint(sim: &Sim, name: &str) -> Result<(usize, usize), SimError> {
    let j = sim.joint_id(name)?.index();
    let model = sim.model();
    let qpos = usize::try_from(model.jnt_qposadr()[j]).unwrap_or(0);
    let dof = usize::try_from(model.jnt_dofadr()[j]).unwrap_or(0);
    Ok((qpos, dof))
}

fn eq_index(sim: &Sim, name: &str) -> Result<usize, SimError> {
    Ok(sim.id::<cgp_env::EqualityId>(name)?.index())
}

impl Jar {
    /// Resolves the jar's elements.
    ///
    /// # Errors
    /// [`SimError::UnknownName`] naming a missing element, or a jar that is not a mocap body.
    pub fn new(sim: &Sim) -> Result<Self, SimError> {
        let jar = sim.body_id("jar")?;
        let mocap = usize::try_from(sim.model().body_mocapid()[jar.index()]).map_err(|_| {
            SimError::UnknownName {
                kind: "mocap body",
                name: "jar".to_owned(),
            }
        })?;
        let (hinge_qpos, hinge_dof) = scalar_joint(sim, "jar_thread_hinge")?;
        let (slide_qpos, slide_dof) = scalar_joint(sim, "jar_thread_slide")?;
        let pitch_eq = eq_index(sim, "jar_thread_pitch")?;
        let weld_eq = eq_index(sim, "jar_lid_thread")?;
        // polycoef: slide = data[0] + data[1] · hinge + ...
        let pitch_m_per_rad = sim.model().eq_data()[pitch_eq][1];
        Ok(Self {
            jar,
            mocap,
            hinge: sim.joint_id("jar_thread_hinge")?,
            pitch: sim.id::<EqualityId>("jar_thread_pitch")?,
            lid: FreeBody::new(sim, "jar_lid")?,
            hinge_qpos,
            slide_qpos,
            hinge_dof,
            slide_dof,
            pitch_eq,
            weld_eq,
            pitch_m_per_rad,
        })
    }

    /// The thread pitch, m of rise per rad of turn (from the model's coupling).
    pub fn pitch_m_per_rad(&self) -> f64 {
        self.pitch_m_per_rad
    }

    /// The thread's axial load now, N: the force the pitch coupling puts on the follower's
    /// slide (`slide = pitch · hinge`, so the coupling row acts on the slide with weight 1),
    /// as solved in the last physics step; positive holding the lid up. `None` while the
    /// thread is disengaged or mid-step.
    pub fn axial_load_n(&self, sim: &Sim) -> Option<f64> {
        sim.equality_force(self.pitch)
    }

    /// Sets the thread's dry friction (the hinge's `frictionloss`), N·m.
    ///
    /// # Errors
    /// [`SimError::BadFrictionLoss`] for a negative or non-finite torque.
    pub fn set_thread_friction_nm(&self, sim: &mut Sim, torque_nm: f64) -> Result<(), SimError> {
        sim.set_joint_frictionloss(self.hinge, torque_nm)
    }

    /// The thread's dry friction now, N·m.
    pub fn thread_friction_nm(&self, sim: &Sim) -> f64 {
        sim.joint_frictionloss(self.hinge)
    }

    /// How far the lid has been unscrewed, rad (the follower's hinge; 0 = shut).
    pub fn turned_rad(&self, sim: &Sim) -> f64 {
        sim.data().qpos()[self.hinge_qpos]
    }

    /// Whether the lid is still on the thread (weld and coupling on).
    pub fn engaged(&self, sim: &Sim) -> bool {
        let active = sim.data().eq_active();
        active[self.weld_eq] && active[self.pitch_eq]
    }

    /// Switches the thread on or off (the lid comes free when off).
    pub fn set_engaged(&self, sim: &mut Sim, on: bool) {
        let active = sim.data_mut().eq_active_mut();
        active[self.weld_eq] = on;
        active[self.pitch_eq] = on;
    }

    /// Puts the jar's bottom centre at `pos` (world) with yaw `yaw_rad`, screws the lid
    /// shut on it (thread engaged, at rest) and recomputes the kinematics.
    pub fn place_shut(&self, sim: &mut Sim, pos: Vector3<f64>, yaw_rad: f64) {
        let quat = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_rad);
        let q = quat.into_inner();
        {
            let data = sim.data_mut();
            data.mocap_pos_mut()[self.mocap] = [pos.x, pos.y, pos.z];
            data.mocap_quat_mut()[self.mocap] = [q.w, q.i, q.j, q.k];
            data.qpos_mut()[self.hinge_qpos] = 0.0;
            data.qpos_mut()[self.slide_qpos] = 0.0;
            data.qvel_mut()[self.hinge_dof] = 0.0;
            data.qvel_mut()[self.slide_dof] = 0.0;
        }
        self.set_engaged(sim, true);
        let lid_pos = pos + Vector3::new(0.0, 0.0, RIM_HEIGHT_M + LID_GAP_M);
        self.lid.set_pose(sim, lid_pos, quat);
        sim.forward();
    }

    /// The jar's bottom centre (world), m.
    pub fn base_pos(&self, sim: &Sim) -> Vector3<f64> {
        body_pos(sim, self.jar)
    }

    /// The jar's yaw about world z, rad.
    pub fn yaw_rad(&self, sim: &Sim) -> f64 {
        let q = sim.data().mocap_quat()[self.mocap];
        let quat =
            UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]));
        let x = quat * Vector3::x();
        x.y.atan2(x.x)
    }

    /// The rim's centre (world), m.
    pub fn rim_pos(&self, sim: &Sim) -> Vector3<f64> {
        self.base_pos(sim) + Vector3::new(0.0, 0.0, RIM_HEIGHT_M)
    }

    /// The lid's origin (underside of its top plate, on its axis; world), m.
    pub fn lid_pos(&self, sim: &Sim) -> Vector3<f64> {
        self.lid.pos(sim)
    }

    /// The lid's orientation (world_from_lid).
    pub fn lid_quat(&self, sim: &Sim) -> UnitQuaternion<f64> {
        self.lid.quat(sim)
    }

    /// Horizontal distance of the lid's origin from the jar axis, m.
    pub fn lid_off_axis_m(&self, sim: &Sim) -> f64 {
        let d = self.lid_pos(sim) - self.base_pos(sim);
        d.x.hypot(d.y)
    }

    /// Whether the lid touches any of `bodies`.
    pub fn lid_touches(&self, sim: &Sim, bodies: &[BodyId]) -> bool {
        touching(sim, &[self.lid.body], bodies)
    }

    /// Whether the lid touches the jar (its body or neck).
    pub fn lid_on_jar(&self, sim: &Sim) -> bool {
        self.lid_touches(sim, &[self.jar])
    }
}
