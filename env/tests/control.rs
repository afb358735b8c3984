//! The compliance controller's contracts: free-space step tracking, the PD compliance
//! balance against a fixed block, and joint ranges under random targets.

mod common;

use cgp_env::control::{ControlConfig, Interpolation, Target};
use cgp_env::kinematics::Kinematics;
use cgp_env::mujoco::prelude::{MjSpec, MjtGeomBase};
use cgp_env::robot::{ROBOTS, assets_dir, robot_spec};
use cgp_env::{RobotSim, Sim};
use nalgebra::{UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Settling tolerances of the tracking acceptance test.
const TOL_POS_M: f64 = 0.002;
const TOL_ROT_RAD: f64 = 1.0_f64.to_radians();
const TOL_HAND_RAD: f64 = 0.02;

/// Step change: 5 cm, 20° and +0.3 rad on every hand joint, from a settled hold.
fn step_target(env: &RobotSim) -> Target {
    let hold = env.controller().target().clone();
    let dir = Vector3::new(1.0, -1.0, 1.0).normalize();
    let axis = Vector3::new(0.3, 1.0, -0.5).normalize();
    Target {
        ee_pos: hold.ee_pos + dir * 0.05,
        ee_quat: UnitQuaternion::from_scaled_axis(axis * 20f64.to_radians()) * hold.ee_quat,
        hand_qpos: hold.hand_qpos.iter().map(|q| q + 0.3).collect(),
    }
}

#[test]
fn free_space_step_settles_within_tolerance_in_under_a_second() {
    for spec in &ROBOTS {
        for interpolation in [Interpolation::Hold, Interpolation::Linear] {
            let config = ControlConfig {
                interpolation,
                ..(spec.default_control)()
            };
            let path = assets_dir().join(spec.scene_file);
            let mut env = RobotSim::from_file(&path, spec, config).expect("loads");
            env.reset_home();
            let target = step_target(&env);
            let report = env.set_target(target.clone());
            assert!(
                report.is_empty(),
                "{}: the step stays inside the joint ranges: {report:?}",
                spec.name
            );
            let dt = env.sim().timestep_secs();
            let mut last_violation_secs: f64 = 0.0;
            let mut final_err = (0.0, 0.0, 0.0);
            for step in 1..=(1.5 / dt).round() as usize {
                env.step().expect("stable");
                let err = common::tracking_error(&env, &target);
                if err.0 > TOL_POS_M || err.1 > TOL_ROT_RAD || err.2 > TOL_HAND_RAD {
                    last_violation_secs = step as f64 * dt;
                }
                final_err = err;
            }
            let hand_q = env.robot().hand.qpos(env.sim());
            let (j, e) = hand_q
                .iter()
                .zip(&target.hand_qpos)
                .map(|(q, t)| t - q)
                .enumerate()
                .fold((0, 0.0), |(bj, be), (j, e)| {
                    if e.abs() > f64::abs(be) {
                        (j, e)
                    } else {
                        (bj, be)
                    }
                });
            eprintln!(
                "{} worst hand joint {} error {e:+.4} rad",
                spec.name, spec.hand_joints[j]
            );
            eprintln!(
                "{} {interpolation:?}: settled after {last_violation_secs:.3} s; steady-state error {:.3} mm, {:.4} deg, hand {:.4} rad",
                spec.name,
                final_err.0 * 1e3,
                final_err.1.to_degrees(),
                final_err.2
            );
            assert!(
                last_violation_secs < 1.0,
                "{} {interpolation:?}: still outside tolerance at {last_violation_secs} s ({final_err:?})",
                spec.name
            );
        }
    }
}

/// Index-finger joints of each robot: the finger the compliance test presses.
fn index_finger(spec_name: &str) -> (&'static str, [usize; 4]) {
    match spec_name {
        "ur5e_dg5f" => ("tip_index", [4, 5, 6, 7]),
        _ => ("tip_index", [0, 1, 2, 3]),
    }
}

#[test]
fn pd_gap_balances_contact_and_gravity_torque_against_a_fixed_block() {
    for spec in &ROBOTS {
        let (tip_site, finger) = index_finger(spec.name);
        // Where the index fingertip would go with the flexed target, in free space.
        let probe = common::load(spec.name);
        let robot = probe.robot();
        let mut target_q = robot.home_hand().to_vec();
        for &j in &finger[1..3] {
            target_q[j] += 0.4;
        }
        let mut kin = Kinematics::new(probe.sim(), robot).expect("scratch");
        let tip_index = spec
            .fingertip_sites
            .iter()
            .position(|s| *s == tip_site)
            .expect("tip");
        let tip_home = kin.fingertip_pos(robot.home_arm(), robot.home_hand())[tip_index];
        let tip_flexed = kin.fingertip_pos(robot.home_arm(), &target_q)[tip_index];
        drop(probe);
        let travel = tip_flexed - tip_home;
        assert!(
            travel.norm() > 0.03,
            "{}: flexing moves the tip: {tip_home:?} -> {tip_flexed:?}",
            spec.name
        );
        // A fixed 24 mm block across the tip's free-space path, 70 % of the way along it
        // (at 60 % the Allegro index finger saturates against the stiffer wrist rotation of
        // the impedance law, 40 N·m/rad where the osc law gave 18).
        let mut mjspec = MjSpec::from_xml(assets_dir().join(spec.scene_file)).expect("spec");
        let half = [0.012, 0.012, 0.012];
        let centre = tip_home + travel * 0.7;
        mjspec
            .world_body_mut()
            .add_geom()
            .with_type(MjtGeomBase::mjGEOM_BOX)
            .with_size(half)
            .with_pos([centre.x, centre.y, centre.z]);
        let model = mjspec.compile().expect("compiles");
        let sim = Sim::from_model(model, "block scene".into()).expect("data");
        let mut env = RobotSim::new(sim, spec, (spec.default_control)()).expect("robot");
        env.reset_home();
        // Flex the index finger's proximal joints into the block.
        let mut target = env.controller().target().clone();
        target.hand_qpos.clone_from(&target_q);
        env.set_target(target.clone());
        common::run_secs(&mut env, 3.0);
        let sim = env.sim();
        let data = sim.data();
        let model = sim.model();
        let hand = &env.robot().hand;
        let qvel = hand.qvel(sim);
        // Quasi-static: the damping torque Kd·q̇ is then below 2e-3 N·m, negligible here.
        assert!(
            qvel.iter().all(|v| v.abs() < 1e-2),
            "{}: not at rest {qvel:?}",
            spec.name
        );
        // Contact torque Jᵀf on the hand dofs from every contact on the robot's hand.
        let nv = model.ffi().nv as usize;
        let mut tau_contact = vec![0.0; nv];
        let mut touching = false;
        for (i, c) in data.contact().iter().enumerate() {
            let f_local = data.contact_force(i);
            let frame = c.frame;
            let world = |v: &[f64]| {
                Vector3::from_fn(|r, _| (0..3).map(|k| frame[3 * k + r] * v[k]).sum::<f64>())
            };
            let (force, torque) = (world(&f_local[0..3]), world(&f_local[3..6]));
            // The force acts on geom2's body and its opposite on geom1's.
            for (geom, sign) in [(c.geom1, -1.0), (c.geom2, 1.0)] {
                let body = model.geom_bodyid()[geom as usize] as usize;
                let (jacp, jacr) = data.jac(true, true, &c.pos, body);
                for (k, t) in tau_contact.iter_mut().enumerate() {
                    *t += sign
                        * (0..3)
                            .map(|r| jacp[r * nv + k] * force[r] + jacr[r * nv + k] * torque[r])
                            .sum::<f64>();
                }
            }
            touching |= c.dist < 0.0;
        }
        assert!(touching, "{}: the finger must touch the block", spec.name);
        let gains = env.controller().config().hand.clone();
        let qpos = hand.qpos(sim);
        let bias = data.qfrc_bias();
        let (mut diff2, mut norm2) = (0.0, 0.0);
        for &j in &finger {
            let dof = hand.dof_adr[j];
            let pd = gains.kp * (target.hand_qpos[j] - qpos[j]);
            let expected = bias[dof] - tau_contact[dof];
            eprintln!(
                "{} {}: Kp*gap {pd:+.4} N·m, gravity - J^T f {expected:+.4} N·m",
                spec.name, hand.names[j]
            );
            assert!(
                qpos[j] > hand.range[j][0] + 1e-3 && qpos[j] < hand.range[j][1] - 1e-3,
                "joint at its limit"
            );
            assert!(
                pd.abs() < gains.torque_limit_nm * 0.98,
                "{}: {} saturates",
                spec.name,
                hand.names[j]
            );
            diff2 += (pd - expected).powi(2);
            norm2 += pd.powi(2);
        }
        let rel = (diff2 / norm2).sqrt();
        eprintln!("{}: relative mismatch {:.2} %", spec.name, rel * 100.0);
        assert!(
            norm2.sqrt() > 0.05,
            "{}: the press must load the finger",
            spec.name
        );
        assert!(
            rel < 0.10,
            "{}: PD gap does not balance contact + gravity ({:.1} %)",
            spec.name,
            rel * 100.0
        );
    }
}

#[test]
fn joint_ranges_are_never_exceeded_under_random_targets() {
    // MuJoCo joint limits are soft constraints (solreflimit 4 ms on the hands): a joint
    // driven into its stop, or pushed there by a neighbouring finger, penetrates it by a
    // few mrad (measured: < 1 mrad DG-5F, ~5 mrad Allegro). This is the bound, 0.57°.
    const TOL_RAD: f64 = 1e-2;
    for spec in &ROBOTS {
        let mut env = common::load(spec.name);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut worst: f64 = 0.0;
        let mut worst_joint = "";
        for _ in 0..15 {
            let mut target = env.controller().target().clone();
            target.ee_pos = env.robot().ee_pose(env.sim()).0
                + Vector3::from_fn(|_, _| rng.random_range(-0.05..0.05));
            target.hand_qpos = env
                .robot()
                .hand
                .range
                .iter()
                .map(|r| rng.random_range(r[0] - 0.5..r[1] + 0.5))
                .collect();
            env.set_target(target);
            for _ in 0..env.controller().steps_per_policy() {
                env.step().expect("stable");
                let sim = env.sim();
                for group in [&env.robot().arm, &env.robot().hand] {
                    for ((q, r), name) in group.qpos(sim).iter().zip(&group.range).zip(group.names)
                    {
                        let excess = (r[0] - q).max(q - r[1]);
                        if excess > worst {
                            (worst, worst_joint) = (excess, name);
                        }
                    }
                }
            }
        }
        eprintln!(
            "{}: worst joint-range excess {worst:.5} rad ({worst_joint})",
            spec.name
        );
        assert!(
            worst <= TOL_RAD,
            "{}: a joint left its range by {worst} rad",
            spec.name
        );
    }
}

#[test]
fn a_bad_control_config_names_its_field() {
    let spec = robot_spec("ur5e_dg5f").expect("registered");
    let mut config = (spec.default_control)();
    config.hand.kp = -1.0;
    let err = RobotSim::from_file(&assets_dir().join(spec.scene_file), spec, config)
        .expect_err("bad gain");
    assert!(err.to_string().contains("hand.kp"), "{err}");
}
