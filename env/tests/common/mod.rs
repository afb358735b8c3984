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

/// Mass of a probe sphere, kg.
pub const PROBE_MASS_KG: f64 = 0.05;
/// Stiffness of the PD that drives a probe along its path, N/m.
pub const PROBE_KP: f64 = 2000.0;

/// `spec`'s scene with a sphere probe at `start` (world): a dynamic body on three slide
/// joints `probe_x/y/z` (so MuJoCo sees its velocity and friction acts on real slip),
/// driven by [`drive_probe`]. Returned at home, held by its controller.
pub fn scene_with_probe(
    spec: &'static cgp_env::robot::RobotSpec,
    start: nalgebra::Vector3<f64>,
    radius_m: f64,
) -> RobotSim {
    use cgp_env::mujoco::prelude::{MjSpec, MjtGeomBase, MjtJoint};
    use cgp_env::mujoco::wrappers::SpecItem;
    let mut mjspec =
        MjSpec::from_xml(cgp_env::robot::assets_dir().join(spec.scene_file)).expect("spec");
    let probe = mjspec
        .world_body_mut()
        .add_body()
        .with_name("probe")
        .with_pos([start.x, start.y, start.z]);
    for (name, axis) in [
        ("probe_x", [1.0, 0.0, 0.0]),
        ("probe_y", [0.0, 1.0, 0.0]),
        ("probe_z", [0.0, 0.0, 1.0]),
    ] {
        probe
            .add_joint()
            .with_name(name)
            .with_type(MjtJoint::mjJNT_SLIDE)
            .with_axis(axis);
    }
    probe
        .add_geom()
        .with_type(MjtGeomBase::mjGEOM_SPHERE)
        .with_size([radius_m, 0.0, 0.0])
        .with_mass(PROBE_MASS_KG);
    let sim = cgp_env::Sim::from_model(mjspec.compile().expect("compiles"), "probe scene".into())
        .expect("data");
    let mut env = RobotSim::new(sim, spec, (spec.default_control)()).expect("robot");
    env.reset_home();
    env
}

/// Drives the probe towards `pos` (world) with a critically damped PD plus gravity
/// compensation, and steps once.
pub fn drive_probe(env: &mut RobotSim, start: nalgebra::Vector3<f64>, pos: nalgebra::Vector3<f64>) {
    let sim = env.sim_mut();
    let joint = sim.joint_id("probe_x").expect("probe joints");
    let model = sim.model();
    let (qadr, dadr) = (
        model.jnt_qposadr()[joint.index()] as usize,
        model.jnt_dofadr()[joint.index()] as usize,
    );
    let kd = 2.0 * (PROBE_KP * PROBE_MASS_KG).sqrt();
    let gravity = [0.0, 0.0, 9.81 * PROBE_MASS_KG];
    let data = sim.data_mut();
    for k in 0..3 {
        let (q, v) = (data.qpos()[qadr + k], data.qvel()[dadr + k]);
        data.qfrc_applied_mut()[dadr + k] =
            PROBE_KP * (pos[k] - start[k] - q) - kd * v + gravity[k];
    }
    env.step().expect("stable");
}
