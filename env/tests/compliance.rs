//! The arm's apparent Cartesian stiffness, measured: a known force or torque applied at
//! the end-effector site (`xfrc_applied`, with the moment of the force about the body's
//! centre of mass), the deflection once settled, compared with K. Also the free-space
//! lag of a constant-speed move next to the gap that contact forces open, the table in
//! the README's controller section.

mod common;

use cgp_env::RobotSim;
use cgp_env::control::{ArmLaw, ControlConfig};
use cgp_env::robot::{ROBOTS, RobotSpec, assets_dir};
use cgp_env::rotation::rotation_error;
use nalgebra::{UnitQuaternion, Vector3};

/// Test force, N, and torque, N·m: the size of the tasks' contact loads.
const FORCE_N: f64 = 10.0;
const TORQUE_NM: f64 = 1.0;
/// Lever arm that converts between force and torque when an off-axis rotation (or
/// translation) is counted as cross-coupling, m: the test torque over the test force.
const LEVER_M: f64 = TORQUE_NM / FORCE_N;
/// Settling time after each load change, s. The Panda's null-space posture loop
/// (10 1/s²) is slow: after 1.5 s its drift still shows as a few % here.
const SETTLE_SECS: f64 = 4.0;

/// End-effector targets across the workspace, relative to home (m, and a rotation
/// vector in rad): the demonstrators' reach (±10 cm, ±30°).
const POSES: [([f64; 3], [f64; 3]); 5] = [
    ([0.0, 0.0, 0.0], [0.0, 0.0, 0.0]),
    ([0.10, 0.0, -0.05], [0.0, 0.3, 0.0]),
    ([-0.08, 0.10, 0.0], [0.4, 0.0, 0.0]),
    ([0.0, -0.10, 0.10], [0.0, 0.0, -0.5]),
    ([0.05, 0.05, -0.10], [-0.3, 0.2, 0.3]),
];

fn env_with(spec: &'static RobotSpec, law: ArmLaw) -> RobotSim {
    let mut config: ControlConfig = (spec.default_control)();
    config.arm.law = law;
    let mut env =
        RobotSim::from_file(&assets_dir().join(spec.scene_file), spec, config).expect("loads");
    env.reset_home();
    env
}

/// Applies `force` (N) and `torque` (N·m), both in the world frame, at the ee site.
fn load_site(env: &mut RobotSim, force: Vector3<f64>, torque: Vector3<f64>) {
    let site = env.robot().ee_site.index();
    let sim = env.sim_mut();
    let body = sim.model().site_bodyid()[site] as usize;
    let at = Vector3::from_column_slice(&sim.data().site_xpos()[site]);
    let com = Vector3::from_column_slice(&sim.data().xipos()[body]);
    let moment = torque + (at - com).cross(&force);
    let xfrc = &mut sim.data_mut().xfrc_applied_mut()[body];
    xfrc[..3].copy_from_slice(force.as_slice());
    xfrc[3..].copy_from_slice(moment.as_slice());
}

fn settle(env: &mut RobotSim) -> (Vector3<f64>, UnitQuaternion<f64>) {
    common::run_secs(env, SETTLE_SECS);
    env.robot().ee_pose(env.sim())
}

/// Per pose, the worst relative error of the apparent stiffness against K over the six
/// forces and six torques, and the worst cross-coupling (off-axis over on-axis
/// deflection, translations and rotations together).
fn measure(spec: &'static RobotSpec, law: ArmLaw) -> Vec<(f64, f64)> {
    let mut env = env_with(spec, law);
    let arm = env.controller().config().arm.clone();
    let mut out = Vec::new();
    for (dp, dr) in POSES {
        let mut target = env.controller().target().clone();
        let (home_pos, home_quat) = env.robot().ee_pose(env.sim());
        target.ee_pos = home_pos + Vector3::from(dp);
        target.ee_quat = UnitQuaternion::from_scaled_axis(Vector3::from(dr)) * home_quat;
        env.set_target(target);
        settle(&mut env);
        let (mut worst_k, mut worst_cross): (f64, f64) = (0.0, 0.0);
        for axis in 0..6 {
            // The deflection is half the difference between the poses under +load and
            // −load, which cancels any slow drift of the unloaded pose.
            let unit = Vector3::ith(axis % 3, 1.0);
            let (f, t) = if axis < 3 {
                (unit * FORCE_N, Vector3::zeros())
            } else {
                (Vector3::zeros(), unit * TORQUE_NM)
            };
            load_site(&mut env, f, t);
            let (p_plus, q_plus) = settle(&mut env);
            load_site(&mut env, -f, -t);
            let (p_minus, q_minus) = settle(&mut env);
            load_site(&mut env, Vector3::zeros(), Vector3::zeros());
            let dx = (p_plus - p_minus) / 2.0;
            let dth = rotation_error(&q_plus, &q_minus) / 2.0;
            let (k_pos, k_rot) = (
                arm.stiffness_n_per_m[axis % 3],
                arm.stiffness_nm_per_rad[axis % 3],
            );
            // Off-axis deflections as the wrench they stand for, over the load.
            let (along, k, load, others) = if axis < 3 {
                let along = dx.dot(&unit);
                let others = (dx - unit * along).norm() * k_pos + dth.norm() * k_rot / LEVER_M;
                (along, k_pos, FORCE_N, others / FORCE_N)
            } else {
                let along = dth.dot(&unit);
                let others = (dth - unit * along).norm() * k_rot + dx.norm() * k_pos * LEVER_M;
                (along, k_rot, TORQUE_NM, others / TORQUE_NM)
            };
            let apparent = load / along;
            worst_k = worst_k.max((apparent / k - 1.0).abs());
            worst_cross = worst_cross.max(others);
        }
        eprintln!(
            "{} {law:?} pose {dp:?} {dr:?}: worst |K_apparent / K - 1| {:.2} %, worst cross-coupling {:.2} %",
            spec.name,
            worst_k * 100.0,
            worst_cross * 100.0
        );
        out.push((worst_k, worst_cross));
    }
    out
}

#[test]
fn impedance_stiffness_is_k_on_every_axis_at_every_pose() {
    for spec in &ROBOTS {
        for (pose, (k_err, cross)) in measure(spec, ArmLaw::Impedance).iter().enumerate() {
            assert!(
                *k_err < 0.10 && *cross < 0.10,
                "{} pose {pose}: apparent stiffness off K by {:.1} %, cross-coupling {:.1} %",
                spec.name,
                k_err * 100.0,
                cross * 100.0
            );
        }
    }
}

/// The same measurement finds the `osc` law's stiffness Λ K far from isotropic: the
/// check above can fail.
#[test]
fn osc_stiffness_is_not_isotropic() {
    let spec = &ROBOTS[0];
    let worst = measure(spec, ArmLaw::Osc)
        .iter()
        .map(|(k, c)| k.max(*c))
        .fold(0.0, f64::max);
    assert!(worst > 0.10, "osc measured isotropic: {worst}");
}

/// The gap |a_t − x| at the end of each policy period of a straight move at `speed_mps`
/// along world x (the setpoint has just reached a_t), averaged over the last 5 of 8
/// periods.
fn free_space_lag_m(spec: &'static RobotSpec, law: ArmLaw, speed_mps: f64) -> f64 {
    let mut env = env_with(spec, law);
    let period_secs = env.controller().steps_per_policy() as f64 * env.sim().timestep_secs();
    let mut target = env.controller().target().clone();
    let mut gaps = Vec::new();
    for k in 0..8 {
        target.ee_pos.x += speed_mps * period_secs;
        env.set_target(target.clone());
        env.step_policy().expect("stable");
        if k >= 3 {
            gaps.push((target.ee_pos - env.robot().ee_pose(env.sim()).0).norm());
        }
    }
    gaps.iter().sum::<f64>() / gaps.len() as f64
}

/// The static gap a constant force along world −z (a press on the table) opens, m.
fn contact_gap_m(spec: &'static RobotSpec, law: ArmLaw, force_n: f64) -> f64 {
    let mut env = env_with(spec, law);
    let (p0, _) = settle(&mut env);
    load_site(&mut env, Vector3::new(0.0, 0.0, force_n), Vector3::zeros());
    let (p, _) = settle(&mut env);
    (p - p0).norm()
}

/// The README's table: what a_t − x_t means. Under the impedance law a free-space move
/// at the demonstrators' speeds leaves a gap well below the one 1 N of contact opens.
#[test]
fn free_space_lag_is_small_next_to_the_contact_gap() {
    const SPEEDS_MPS: [f64; 3] = [0.02, 0.05, 0.10];
    const FORCES_N: [f64; 3] = [1.0, 5.0, 10.0];
    for spec in &ROBOTS {
        for law in [ArmLaw::Impedance, ArmLaw::Osc] {
            let lag_mm = SPEEDS_MPS.map(|v| free_space_lag_m(spec, law, v) * 1e3);
            let gap_mm = FORCES_N.map(|f| contact_gap_m(spec, law, f) * 1e3);
            eprintln!(
                "{} {law:?}: free-space lag at {SPEEDS_MPS:?} m/s = {lag_mm:.2?} mm; \
                 contact gap (z) at {FORCES_N:?} N = {gap_mm:.2?} mm",
                spec.name
            );
            if law == ArmLaw::Impedance {
                let k = env_with(spec, law)
                    .controller()
                    .config()
                    .arm
                    .stiffness_n_per_m[2];
                for (f, g) in FORCES_N.iter().zip(gap_mm) {
                    let expected_mm = f / k * 1e3;
                    assert!(
                        (g / expected_mm - 1.0).abs() < 0.05,
                        "{}: {f} N opens {g} mm, f / K is {expected_mm} mm",
                        spec.name
                    );
                }
                assert!(
                    lag_mm[2] < gap_mm[0],
                    "{}: a 10 cm/s move lags {} mm, more than 1 N of contact ({} mm)",
                    spec.name,
                    lag_mm[2],
                    gap_mm[0]
                );
            }
        }
    }
}
