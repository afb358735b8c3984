//! The robot registry walk (every robot: load, reset, hold for 2 s) and the robot-level
//! contracts: spaces, clipping, NaN targets, and the IK helpers.

mod common;

use cgp_env::control::{Target, TargetError};
use cgp_env::kinematics::{IkConfig, Kinematics};
use cgp_env::robot::{ROBOTS, RobotError, robot_spec};
use cgp_env::{RobotSim, RobotSimError};
use nalgebra::{UnitQuaternion, Vector3};

/// Self-penetration allowed between robot geoms, m.
const MAX_SELF_PENETRATION_M: f64 = 0.001;

#[test]
fn every_robot_holds_its_initial_state_for_two_seconds() {
    for spec in &ROBOTS {
        let mut env = common::load(spec.name);
        let x0 = env.state();
        assert_eq!(x0.len(), spec.state_layout().dim(), "{}", spec.name);
        let tips0 = env.robot().fingertip_pos(env.sim());
        let hold = env.controller().target().to_action();
        assert_eq!(hold.len(), spec.target_layout().dim());
        env.apply_action(&hold)
            .expect("the initial state is a valid target");
        let robot_root = {
            let body = env.sim().model().jnt_bodyid()[env.robot().arm.joints[0].index()] as usize;
            env.sim().model().body_rootid()[body]
        };
        let mut worst_penetration_m: f64 = 0.0;
        for _ in 0..10 {
            env.step_policy()
                .unwrap_or_else(|e| panic!("{}: {e}", spec.name));
            let data = env.sim().data();
            let model = env.sim().model();
            for c in data.contact() {
                let b1 = model.geom_bodyid()[c.geom1 as usize] as usize;
                let b2 = model.geom_bodyid()[c.geom2 as usize] as usize;
                if model.body_rootid()[b1] == robot_root && model.body_rootid()[b2] == robot_root {
                    worst_penetration_m = worst_penetration_m.max(-c.dist);
                }
            }
        }
        let x = env.state();
        assert!(
            x.iter().all(|v| v.is_finite()),
            "{}: NaN in state {x:?}",
            spec.name
        );
        let drift_m = env
            .robot()
            .fingertip_pos(env.sim())
            .iter()
            .zip(&tips0)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        eprintln!(
            "{}: fingertip drift {:.2} mm, self-penetration {:.3} mm",
            spec.name,
            drift_m * 1e3,
            worst_penetration_m * 1e3
        );
        assert!(
            drift_m < 0.005,
            "{}: fingertip drift {drift_m} m",
            spec.name
        );
        assert!(
            worst_penetration_m <= MAX_SELF_PENETRATION_M,
            "{}: self-penetration {worst_penetration_m} m",
            spec.name
        );
    }
}

#[test]
fn unknown_robot_lists_the_available_names() {
    let err = RobotSim::load("atlas").expect_err("not registered");
    let RobotSimError::Robot(RobotError::Unknown(unknown)) = &err else {
        panic!("{err:?}")
    };
    assert_eq!(unknown.available, vec!["ur5e_dg5f", "panda_allegro"]);
    assert!(
        err.to_string().contains("ur5e_dg5f, panda_allegro"),
        "{err}"
    );
}

#[test]
fn nan_and_wrong_length_targets_are_typed_errors() {
    let mut env = common::load("ur5e_dg5f");
    let mut action = env.controller().target().to_action();
    action[12] = f64::NAN;
    let err = env.apply_action(&action).expect_err("NaN target");
    let TargetError::NonFinite {
        field,
        index,
        value,
    } = err.clone()
    else {
        panic!("{err:?}")
    };
    assert_eq!((field, index), ("hand_qpos", 3));
    assert!(value.is_nan());
    assert!(err.to_string().contains("hand_qpos[3]"), "{err}");
    let err = env.apply_action(&action[..10]).expect_err("short target");
    assert!(
        matches!(
            err,
            TargetError::WrongLength {
                expected: 29,
                got: 10,
                ..
            }
        ),
        "{err:?}"
    );
    let mut action = env.controller().target().to_action();
    action[3..9].fill(0.0);
    assert!(matches!(
        env.apply_action(&action),
        Err(TargetError::Rot6d(_))
    ));
}

#[test]
fn out_of_range_hand_targets_are_clipped_and_reported() {
    for spec in &ROBOTS {
        let mut env = common::load(spec.name);
        let mut action = env.controller().target().to_action();
        action[9] = 10.0; // far above the first hand joint's upper limit
        action[10] = -10.0;
        let report = env.apply_action(&action).expect("finite");
        assert_eq!(report.clipped.len(), 2, "{}: {report:?}", spec.name);
        let range0 = env.robot().hand.range[0];
        assert_eq!(report.clipped[0].joint, spec.hand_joints[0]);
        assert_eq!(
            (report.clipped[0].requested, report.clipped[0].applied),
            (10.0, range0[1])
        );
        assert_eq!(report.clipped[1].applied, env.robot().hand.range[1][0]);
        assert_eq!(
            env.controller().target().hand_qpos[0],
            range0[1],
            "the clipped value is what is tracked"
        );
    }
}

#[test]
fn arm_and_fingertip_ik_reach_their_targets() {
    for spec in &ROBOTS {
        let env = common::load(spec.name);
        let robot = env.robot();
        let mut kin = Kinematics::new(env.sim(), robot).expect("scratch");
        let (arm0, hand0) = (robot.home_arm().to_vec(), robot.home_hand().to_vec());
        let (p0, q0) = kin.ee_pose(&arm0, &hand0);
        let pos = p0 + Vector3::new(0.04, -0.03, 0.05);
        let quat = UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 0.15, 0.1)) * q0;
        let sol = kin.solve_arm_pose(&arm0, &hand0, &pos, &quat, &IkConfig::default());
        assert!(sol.converged, "{}: arm IK {sol:?}", spec.name);
        let (p, q) = kin.ee_pose(&sol.q, &hand0);
        assert!(
            (p - pos).norm() < 2e-4 && q.angle_to(&quat) < 2e-3,
            "{}",
            spec.name
        );

        // Fingertip targets produced by a known hand configuration are reached.
        let hand_goal: Vec<f64> = hand0
            .iter()
            .zip(&robot.hand.range)
            .map(|(&q, r)| (q + 0.15).clamp(r[0], r[1]))
            .collect();
        let goals: Vec<_> = kin
            .fingertip_pos(&arm0, &hand_goal)
            .into_iter()
            .map(Some)
            .collect();
        let sol = kin.solve_fingertips(
            &arm0,
            &hand0,
            &goals,
            &IkConfig {
                tol_pos_m: 5e-4,
                ..IkConfig::default()
            },
        );
        assert!(sol.converged, "{}: fingertip IK {sol:?}", spec.name);
        assert!(
            sol.q
                .iter()
                .zip(&robot.hand.range)
                .all(|(q, r)| *q >= r[0] && *q <= r[1])
        );
    }
}

#[test]
fn target_round_trips_through_the_flat_action() {
    let spec = robot_spec("panda_allegro").expect("registered");
    let env = common::load(spec.name);
    let target = Target::hold(env.robot(), env.sim());
    let back = Target::from_action(&spec.target_layout(), &target.to_action()).expect("valid");
    assert!((back.ee_pos - target.ee_pos).norm() < 1e-12);
    assert!(back.ee_quat.angle_to(&target.ee_quat) < 1e-9);
    assert_eq!(back.hand_qpos, target.hand_qpos);
    let x = target.to_state(&env.robot().ee_reference);
    assert_eq!(x.len(), spec.state_layout().dim());
    // holding the current pose: the state-like form is the robot's state
    let state = env.robot().state(env.sim());
    assert!(
        x.iter().zip(&state).all(|(a, b)| (a - b).abs() < 1e-9),
        "{x:?} vs {state:?}"
    );
}

#[test]
fn agent_and_wrist_cameras_render_every_robot() {
    use cgp_env::render::{OffscreenCamera, View};
    for spec in &ROBOTS {
        let mut env = common::load(spec.name);
        let agent = env
            .sim()
            .camera_id("agentview")
            .expect("the base scene has an agent view");
        let wrist = env.robot().wrist_camera;
        for camera in [agent, wrist] {
            let mut cam =
                OffscreenCamera::new(env.sim(), View::Fixed(camera), 96, 96).expect("EGL");
            let rgb = cam.render(env.sim_mut()).expect("frame").to_vec();
            let distinct: std::collections::BTreeSet<&[u8]> = rgb.chunks_exact(3).collect();
            assert!(
                distinct.len() > 20,
                "{} camera {camera:?}: a nearly uniform frame",
                spec.name
            );
        }
    }
}
