//! The sensor audit behind `cgp sensors --audit`: physical probes pressed on the real
//! robot model, with gravity off so a probe's applied force is the force it presses with.
//!
//! - [`taxels`]: a 3 mm sphere pressed at 1 N on every taxel, and on the back and sides of
//!   every hand geom; it reports taxels never lit, the most negative normal, the worst
//!   conservation error against MuJoCo's contact forces, and how much force went unsensed.
//! - [`digit`]: a 10 mm sphere of 20 g and of 2 kg pressed at 0.5 N and 2 N on each
//!   Digit360's dome, then a mesh and a flex object, and it reports the gel depths and
//!   whether the mesh and the flex make an image.
//! - [`fingertip`]: a flat plate pressed on each DG-5F fingertip at angles from the pad
//!   to the pole; it reports the share of the force the taxels sense at each angle.
//!
//! The probes are bodies on three slide joints (MuJoCo sees their velocity, so friction
//! acts on real slip) added to the robot's scene with `MjSpec`.

pub mod digit;
pub mod fingertip;
pub mod objects;
pub mod taxels;

use mujoco_rs::prelude::{MjSpec, MjtGeomBase, MjtJoint};
use mujoco_rs::wrappers::SpecItem;
use mujoco_rs::wrappers::mj_editing::MjFlexcompConfig;
use nalgebra::Vector3;

use crate::error::SimError;
use crate::robot::{RobotSpec, assets_dir};
use crate::robot_sim::{RobotSim, RobotSimError};
use crate::sim::Sim;

/// What stops an audit.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum AuditError {
    /// The probe scene could not be edited or compiled.
    #[error("sensor audit: building the probe scene for {robot}: {source}")]
    Scene {
        /// The robot.
        robot: &'static str,
        /// MuJoCo's editing error.
        #[source]
        source: mujoco_rs::error::MjEditError,
    },
    /// The scene or robot failed to load.
    #[error(transparent)]
    Robot(#[from] RobotSimError),
    /// The simulation failed.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The taxel layout does not fit.
    #[error(transparent)]
    Layout(#[from] super::LayoutError),
    /// The Digit360 setup is invalid.
    #[error(transparent)]
    Digit360(#[from] super::Digit360Error),
    /// The robot has no sensor of the kind audited.
    #[error("sensor audit: robot {robot} has no {kind}")]
    NoSensor {
        /// The robot.
        robot: &'static str,
        /// What was asked for.
        kind: &'static str,
    },
}

/// A body on three world-axis slide joints, driven by generalized forces.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Slider {
    qadr: usize,
    dadr: usize,
    /// The body's position at zero joint displacement (where it is parked), world.
    origin: Vector3<f64>,
}

impl Slider {
    /// The slider named `name` (joints `<name>_x/y/z`).
    pub(crate) fn find(sim: &Sim, name: &str) -> Result<Self, SimError> {
        let j = sim.joint_id(&format!("{name}_x"))?.index();
        let model = sim.model();
        Ok(Self {
            qadr: model.jnt_qposadr()[j] as usize,
            dadr: model.jnt_dofadr()[j] as usize,
            origin: Vector3::from(model.body_pos()[model.jnt_bodyid()[j] as usize]),
        })
    }

    /// Puts the body at `pos` (world), at rest.
    pub(crate) fn place(&self, sim: &mut Sim, pos: &Vector3<f64>) {
        let data = sim.data_mut();
        for k in 0..3 {
            data.qpos_mut()[self.qadr + k] = pos[k] - self.origin[k];
            data.qvel_mut()[self.dadr + k] = 0.0;
        }
    }

    /// Sends the body back to where it is parked, at rest.
    pub(crate) fn park(&self, sim: &mut Sim) {
        self.place(sim, &self.origin.clone());
    }

    /// Position and velocity, world.
    pub(crate) fn state(&self, sim: &Sim) -> (Vector3<f64>, Vector3<f64>) {
        let d = sim.data();
        (
            Vector3::from_fn(|k, _| d.qpos()[self.qadr + k] + self.origin[k]),
            Vector3::from_fn(|k, _| d.qvel()[self.dadr + k]),
        )
    }

    /// Applies `force` (world, N) to the body until the next call.
    pub(crate) fn push(&self, sim: &mut Sim, force: &Vector3<f64>) {
        let data = sim.data_mut();
        for k in 0..3 {
            data.qfrc_applied_mut()[self.dadr + k] = force[k];
        }
    }
}

/// Where slider `k` waits when not in use, m (far from the robot and from each other,
/// above the floor).
pub(crate) fn parked(k: usize) -> [f64; 3] {
    [4.0 + 0.2 * k as f64, 4.0, 1.0]
}

/// Adds a sphere on a slider named `name` to `spec`, parked at `parked`.
pub(crate) fn add_sphere_slider(
    spec: &mut MjSpec,
    name: &str,
    radius_m: f64,
    mass_kg: f64,
    parked: [f64; 3],
) {
    slider_body(spec, name, parked)
        .add_geom()
        .with_name(&format!("{name}_geom"))
        .with_type(MjtGeomBase::mjGEOM_SPHERE)
        .with_size([radius_m, 0.0, 0.0])
        .with_mass(mass_kg);
}

/// Adds a box of half-extents `half_m` on a slider named `name`, parked at `parked`, turned
/// by `quat_wxyz` within its (unturned) slider body.
pub(crate) fn add_plate_slider(
    spec: &mut MjSpec,
    name: &str,
    half_m: [f64; 3],
    mass_kg: f64,
    parked: [f64; 3],
    quat_wxyz: [f64; 4],
) {
    slider_body(spec, name, parked)
        .add_geom()
        .with_name(&format!("{name}_geom"))
        .with_type(MjtGeomBase::mjGEOM_BOX)
        .with_size(half_m)
        .with_quat(quat_wxyz)
        .with_mass(mass_kg);
}

/// Adds a cube mesh (8 vertices, half-size `half_m`) on a slider named `name`, parked.
pub(crate) fn add_mesh_cube_slider(
    spec: &mut MjSpec,
    name: &str,
    half_m: f64,
    mass_kg: f64,
    parked: [f64; 3],
) {
    let h = half_m as f32;
    // Corner i has coordinate axis a at +h when bit a of i is set.
    let vertices: Vec<f32> = (0..8usize)
        .flat_map(|i| (0..3).map(move |a| if i >> a & 1 == 0 { -h } else { h }))
        .collect();
    let mesh = format!("{name}_cube");
    spec.add_mesh().with_name(&mesh).set_uservert(&vertices);
    slider_body(spec, name, parked)
        .add_geom()
        .with_name(&format!("{name}_geom"))
        .with_type(MjtGeomBase::mjGEOM_MESH)
        .with_meshname(&mesh)
        .with_mass(mass_kg);
}

/// Adds a 3 × 3 × 2 trilinear flex grid (16 × 16 × 8 mm, 10 g, edge equalities) at
/// `centre`.
pub(crate) fn add_flex_grid(spec: &mut MjSpec, name: &str, centre: &Vector3<f64>) {
    let config = MjFlexcompConfig {
        r#type: Some("grid"),
        dim: 3,
        dof: Some("trilinear"),
        count: Some([3, 3, 2]),
        spacing: Some([0.008, 0.008, 0.008]),
        radius: 0.003,
        mass: 0.01,
        // Edge equalities keep the grid's shape without flex elasticity (which needs the
        // discrete integrator in MuJoCo 3.17); it still deforms at its contacts.
        equality: 1,
        pos: Some([centre.x, centre.y, centre.z]),
        ..MjFlexcompConfig::default()
    };
    spec.world_body_mut().add_flexcomp(name, &config);
}

/// The node bodies of a flex, pushed together.
#[derive(Debug, Clone)]
pub(crate) struct FlexNodes {
    bodies: Vec<usize>,
}

impl FlexNodes {
    /// The nodes of the model's first flex.
    pub(crate) fn of_first_flex(sim: &Sim) -> Self {
        let model = sim.model();
        let (adr, num) = (
            model.flex_nodeadr()[0] as usize,
            model.flex_nodenum()[0] as usize,
        );
        Self {
            bodies: model.flex_nodebodyid()[adr..adr + num]
                .iter()
                .map(|&b| b as usize)
                .collect(),
        }
    }

    /// Applies `force` (world, N) spread over the nodes, with light damping.
    pub(crate) fn push(&self, sim: &mut Sim, force: &Vector3<f64>) {
        let data = sim.data_mut();
        let share = force / self.bodies.len() as f64;
        for &b in &self.bodies {
            let v = Vector3::from_fn(|k, _| data.cvel()[b][3 + k]);
            let f = share - v * FLEX_NODE_DAMPING;
            data.xfrc_applied_mut()[b][..3].copy_from_slice(f.as_slice());
        }
    }
}

/// Damping of each flex node while pushed, N·s/m.
const FLEX_NODE_DAMPING: f64 = 0.05;

/// Adds a world body named `name` at `parked` on the three slide joints of a slider.
fn slider_body<'a>(
    spec: &'a mut MjSpec,
    name: &str,
    parked: [f64; 3],
) -> &'a mut mujoco_rs::wrappers::mj_editing::MjsBody {
    let body = spec
        .world_body_mut()
        .add_body()
        .with_name(name)
        .with_pos(parked);
    add_slides(body, name);
    body
}

/// Adds the three slide joints of a slider to `body`.
pub(crate) fn add_slides(body: &mut mujoco_rs::wrappers::mj_editing::MjsBody, name: &str) {
    for (axis_name, axis) in [
        ("x", [1.0, 0.0, 0.0]),
        ("y", [0.0, 1.0, 0.0]),
        ("z", [0.0, 0.0, 1.0]),
    ] {
        body.add_joint()
            .with_name(&format!("{name}_{axis_name}"))
            .with_type(MjtJoint::mjJNT_SLIDE)
            .with_axis(axis);
    }
}

/// `robot`'s scene, edited by `edit`, with gravity off; at home, held by its controller.
pub(crate) fn probe_scene(
    robot: &'static RobotSpec,
    edit: impl FnOnce(&mut MjSpec),
) -> Result<RobotSim, AuditError> {
    let scene = |source| AuditError::Scene {
        robot: robot.name,
        source,
    };
    let mut spec = MjSpec::from_xml(assets_dir().join(robot.scene_file)).map_err(scene)?;
    spec.option_mut().gravity = [0.0; 3];
    edit(&mut spec);
    let model = spec.compile().map_err(scene)?;
    let sim = Sim::from_model(model, format!("{} sensor audit", robot.name))?;
    let mut env = RobotSim::new(sim, robot, (robot.default_control)())?;
    env.reset_home();
    Ok(env)
}
