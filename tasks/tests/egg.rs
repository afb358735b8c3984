//! The `egg` task: the success predicate on a constructed hold and its failure modes
//! (cracked by pressing on the egg, dropped after a lift, fallen off the table), the
//! randomisation (ranges, seed determinism, reset after a crack), the settings'
//! validation, and the demonstrator on fixed seeds.

use cgp_env::RobotSim;
use cgp_env::control::Target;
use cgp_env::robot::{assets_dir, robot_spec};
use cgp_tasks::egg::shell::EggShell;
use cgp_tasks::egg::{EGG, EGG_RADIUS_M, EggConfig, EggTask};
use cgp_tasks::seeding::{Stream, stream_rng};
use cgp_tasks::{Status, Task, TaskEnv, TaskEnvOptions, TaskError, episode_seed, rollout_demo};
use nalgebra::{UnitQuaternion, Vector3};

/// Seeds (episode indices of run seed 0) on which the demonstrator was verified.
const DEMO_INDICES: [u64; 3] = [0, 1, 2];

fn task_env() -> TaskEnv {
    TaskEnv::new("egg", &TaskEnvOptions::default()).expect("the egg task builds")
}

/// The egg task bound to its own scene, reset with `seed`, for calling hooks directly.
fn bound_task(seed: u64) -> (EggTask, RobotSim, EggShell) {
    let spec = robot_spec(EGG.robot).expect("robot");
    let path = assets_dir().join("scenes").join(EGG.scene_file);
    let mut env = RobotSim::from_file(&path, spec, (spec.default_control)()).expect("scene loads");
    let mut task = EggTask::default();
    task.bind(&env).expect("bind");
    env.reset_home();
    task.reset(&mut env, &mut stream_rng(seed, Stream::Reset))
        .expect("reset");
    let shell = EggShell::new(env.sim()).expect("egg");
    (task, env, shell)
}

/// Deepest penetration of any contact now, m (0 without contacts).
fn deepest_penetration_m(env: &RobotSim) -> f64 {
    let contacts = env.sim().data().contact();
    contacts.iter().map(|c| -c.dist).fold(0.0, f64::max)
}

/// Puts the egg, long axis along the fingers, in the home hand against the palm side,
/// where the thumb's and little finger's bases stand proud of the palm face: it is moved
/// along the palm normal until its deepest contact is 0.03 mm (the shell's stiff contacts
/// rest 0.015 mm deep on the table; placed 0.5 mm deep, the first step pushes it out with
/// over 200 N and cracks it). It touches only the hand, far above the table.
fn egg_against_palm(env: &mut RobotSim, shell: &EggShell) {
    let (ee, quat) = env.robot().ee_pose(env.sim());
    let along_fingers =
        quat * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -std::f64::consts::FRAC_PI_2);
    let depth_m = 0.000_03;
    let place = |env: &mut RobotSim, out_m: f64| {
        let centre = ee + quat * Vector3::new(out_m, -0.015, 0.035);
        shell.set_pose(env.sim_mut(), centre, along_fingers);
        env.sim_mut().forward();
        deepest_penetration_m(env)
    };
    // Deepest penetration falls as the egg moves out along the palm normal (+x).
    let (mut inside_m, mut outside_m) = (0.0, 0.08);
    assert!(place(env, inside_m) > depth_m && place(env, outside_m) == 0.0);
    for _ in 0..50 {
        let mid = 0.5 * (inside_m + outside_m);
        if place(env, mid) > depth_m {
            inside_m = mid;
        } else {
            outside_m = mid;
        }
    }
    let deepest = place(env, outside_m);
    assert!(
        (0.0..=0.000_05).contains(&deepest) && !env.sim().data().contact().is_empty(),
        "egg {deepest} m deep"
    );
}

fn policy_steps_for(secs: f64, env: &RobotSim) -> usize {
    let period = env.controller().steps_per_policy() as f64 * env.sim().timestep_secs();
    (secs / period).round() as usize
}

#[test]
fn success_holds_after_four_seconds_in_the_hand_and_not_after_a_drop() {
    let (mut task, mut env, shell) = bound_task(episode_seed(7, 0));
    egg_against_palm(&mut env, &shell);
    task.after_physics_step(&mut env);
    assert!(task.failure(&env).is_none(), "{:?}", task.failure(&env));
    let needed = policy_steps_for(4.0, &env);
    for _ in 0..needed - 1 {
        task.after_policy_step(&env);
    }
    assert!(!task.success(&env), "held only {:.1} s", task.held_secs());
    task.after_policy_step(&env);
    assert!(task.success(&env), "held {:.1} s", task.held_secs());

    // back on the table: dropped, and no longer a success
    let quat = shell.quat(env.sim());
    let rest = Vector3::new(0.5, 0.0, task.rest_z_m());
    shell.set_pose(env.sim_mut(), rest, quat);
    env.sim_mut().forward();
    task.after_physics_step(&mut env);
    task.after_policy_step(&env);
    let failure = task
        .failure(&env)
        .expect("a lifted egg back on the table is dropped");
    assert_eq!(failure.kind, "dropped", "{failure}");
    assert!(!task.success(&env));
}

#[test]
fn an_egg_off_the_table_is_dropped_and_a_short_hold_is_no_success() {
    let (mut task, mut env, shell) = bound_task(episode_seed(7, 1));
    egg_against_palm(&mut env, &shell);
    for _ in 0..5 {
        task.after_physics_step(&mut env);
        task.after_policy_step(&env);
    }
    assert!(
        task.failure(&env).is_none() && !task.success(&env),
        "1 s of holding is not 4 s"
    );
    let quat = shell.quat(env.sim());
    shell.set_pose(env.sim_mut(), Vector3::new(0.1, 0.6, 0.3), quat);
    env.sim_mut().forward();
    task.after_physics_step(&mut env);
    let failure = task
        .failure(&env)
        .expect("an egg below the table top is dropped");
    assert_eq!(failure.kind, "dropped", "{failure}");
    assert!(failure.detail.contains("fell off the table"), "{failure}");
    assert!(!task.success(&env));
}

/// Flattens the hand, puts the egg on the table under the palm and presses the palm
/// down onto it (the arm's 2,000 N/m stiffness pushing up to 6 cm past first touch) until
/// it cracks; returns the env.
fn crack_by_pressing(seed: u64) -> TaskEnv {
    let mut env = task_env();
    env.reset(seed).expect("reset");
    let robot = env.env().robot().clone();
    let mut flat = Target::hold(&robot, env.env().sim());
    flat.hand_qpos.iter_mut().for_each(|q| *q = 0.0);
    for _ in 0..5 {
        env.step(flat.clone()).expect("step");
    }
    let shell = EggShell::new(env.env().sim()).expect("egg");
    let (ee, quat) = robot.ee_pose(env.env().sim());
    let under_palm = ee + quat * Vector3::new(0.0, 0.0025, 0.06);
    let sim = env.env_mut().sim_mut();
    let rest_z = 0.75 + EGG_RADIUS_M + 0.0005;
    shell.set_pose(
        sim,
        Vector3::new(under_palm.x, under_palm.y, rest_z),
        UnitQuaternion::identity(),
    );
    sim.forward();
    // palm face 0.014 m below the end-effector; the egg top 2 * radius above the table
    let touch_z = 0.75 + 2.0 * EGG_RADIUS_M + 0.014;
    let mut target = flat;
    for step in 0..=20 {
        target.ee_pos.z = (ee.z - 0.02 * f64::from(step)).max(touch_z - 0.06);
        env.step(target.clone()).expect("step");
        if *env.status() != Status::Running {
            break;
        }
    }
    env
}

#[test]
fn pressing_on_the_egg_cracks_it_and_the_shell_falls_apart() {
    let mut env = crack_by_pressing(episode_seed(7, 2));
    let Status::Failed(failure) = env.status().clone() else {
        panic!(
            "pressing the palm down did not crack the egg: {:?} {}",
            env.status(),
            env.task().metrics(env.env())
        );
    };
    assert_eq!(failure.kind, "cracked", "{failure}");
    // "the egg was squeezed with S N (break force B N; strongest body X) at t = ..."
    let number_after = |key: &str| -> f64 {
        let rest = failure.detail.split(key).nth(1).expect(key);
        rest.split_whitespace()
            .next()
            .and_then(|n| n.parse().ok())
            .unwrap_or_else(|| panic!("no number after {key:?} in {failure}"))
    };
    let squeeze_n = number_after("squeezed with ");
    let break_n = number_after("break force ");
    let config = EggConfig::default();
    assert!(
        (break_n - config.break_force_n()).abs() < 0.01,
        "break force {break_n} N, config {} N",
        config.break_force_n()
    );
    assert!(squeeze_n > break_n, "{failure}");
    // crushed between the flat hand (palm or a finger's base link) and the table (whose
    // reaction also carries the weight)
    let by_press = ["strongest body rl_dg_", "strongest body table"]
        .iter()
        .any(|b| failure.detail.contains(b));
    assert!(by_press, "{failure}");
    let shell = EggShell::new(env.env().sim()).expect("egg");
    assert!(!shell.intact(env.env().sim()));
    assert!(!env.task().success(env.env()));
    let hold = env.env().controller().target().clone();
    for _ in 0..3 {
        env.step(hold.clone()).expect("step");
    }
    let spread = shell.spread_m(env.env().sim());
    assert!(
        spread > 0.005,
        "fragments only {spread:.4} m apart after cracking"
    );
    assert!(!env.task().success(env.env()));
}

#[test]
fn seeds_vary_the_initial_state_within_range_and_repeat_bitwise() {
    let mut env = task_env();
    let config = EggConfig::default();
    let (home_pos, _) = {
        let mut probe = task_env();
        probe.env_mut().reset_home();
        probe.env().robot().ee_pose(probe.env().sim())
    };
    let mut states: Vec<Vec<f64>> = Vec::new();
    for index in 0..8 {
        env.reset(episode_seed(3, index)).expect("reset");
        let sim = env.env().sim();
        let shell = EggShell::new(sim).expect("egg");
        let c = shell.centre(sim);
        assert!(
            (config.egg_x_m[0]..=config.egg_x_m[1]).contains(&c.x),
            "egg x {}",
            c.x
        );
        assert!(
            (config.egg_y_m[0]..=config.egg_y_m[1]).contains(&c.y),
            "egg y {}",
            c.y
        );
        assert!(
            (c.z - (0.75 + EGG_RADIUS_M + 0.0005)).abs() < 1e-9,
            "egg z {}",
            c.z
        );
        let axis = shell.quat(sim) * Vector3::x();
        assert!(
            axis.z.abs() < 1e-9,
            "the egg lies on its side: axis {axis:?}"
        );
        assert!(shell.intact(sim) && shell.spread_m(sim) < 1e-12);
        let (ee, _) = env.env().robot().ee_pose(sim);
        let off = ee - home_pos;
        for (k, r) in config.robot.pos_m.iter().enumerate() {
            assert!(off[k].abs() <= r + 1e-3, "ee offset {off:?}");
        }
        states.push(sim.data().qpos().to_vec());
    }
    for (i, a) in states.iter().enumerate() {
        for b in &states[i + 1..] {
            assert_ne!(a, b, "two seeds gave the same initial state");
        }
    }
    env.reset(episode_seed(3, 5)).expect("reset");
    assert_eq!(
        env.env().sim().data().qpos(),
        states[5].as_slice(),
        "same seed, same state"
    );
}

#[test]
fn reset_after_a_crack_restores_the_egg_bitwise() {
    let seed = episode_seed(7, 2);
    let mut env = crack_by_pressing(seed);
    assert!(matches!(env.status(), Status::Failed(f) if f.kind == "cracked"));
    env.reset(seed).expect("reset");
    let shell = EggShell::new(env.env().sim()).expect("egg");
    assert!(shell.intact(env.env().sim()));
    assert_eq!(*env.status(), Status::Running);
    let mut fresh = task_env();
    fresh.reset(seed).expect("reset");
    assert_eq!(
        env.env().sim().data().qpos(),
        fresh.env().sim().data().qpos()
    );
    assert_eq!(
        env.env().sim().data().qvel(),
        fresh.env().sim().data().qvel()
    );
    assert_eq!(
        env.task().metrics(env.env()),
        fresh.task().metrics(fresh.env())
    );
}

#[test]
fn bad_settings_are_rejected_by_name() {
    let bad = |config: EggConfig, field: &str| match EggTask::new(config) {
        Err(TaskError::BadSetting { field: f, .. }) => assert_eq!(f, field),
        other => panic!("expected BadSetting {field}, got {other:?}"),
    };
    bad(
        EggConfig {
            shell_break_force_n: 0.0,
            ..EggConfig::default()
        },
        "egg.shell_break_force_n",
    );
    bad(
        EggConfig {
            strength_scale: 1.5,
            ..EggConfig::default()
        },
        "egg.strength_scale",
    );
    bad(
        EggConfig {
            hold_secs: f64::NAN,
            ..EggConfig::default()
        },
        "egg.hold_secs",
    );
    bad(
        EggConfig {
            drop_height_m: 0.03,
            ..EggConfig::default()
        },
        "egg.drop_height_m",
    );
    bad(
        EggConfig {
            egg_x_m: [0.6, 0.5],
            ..EggConfig::default()
        },
        "egg.egg_x_m",
    );
    bad(
        EggConfig {
            egg_y_m: [-0.6, 0.0],
            ..EggConfig::default()
        },
        "egg.egg_y_m",
    );
    let json = serde_json::to_string(&EggConfig::default()).expect("serialise");
    let back: EggConfig = serde_json::from_str(&json).expect("deserialise");
    assert_eq!(back, EggConfig::default());
    assert!(EggTask::new(back).is_ok());
}

#[test]
fn the_demonstrator_lifts_and_holds_the_egg_on_fixed_seeds() {
    let mut env = task_env();
    for index in DEMO_INDICES {
        let rec = rollout_demo(&mut env, episode_seed(0, index), false).expect("rollout");
        assert!(
            rec.outcome.success,
            "seed index {index}: {:?} {}",
            rec.outcome.failure, rec.outcome.metrics
        );
        assert!(rec.outcome.duration_secs <= EGG.episode_secs);
    }
}
