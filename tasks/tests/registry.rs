//! Walks the whole task registry: every task builds, resets, observes and steps with the
//! expected shapes and no NaN (the mujoco_playground-style registry test).

use cgp_env::control::Target;
use cgp_env::observation::{CameraConfig, Tactile};
use cgp_env::robot::robot_spec;
use cgp_tasks::{Status, TASKS, TaskEnv, TaskEnvOptions, TaskError, episode_seed, task_names};

#[test]
fn the_registry_holds_the_paper_tasks_with_unique_names() {
    let names = task_names();
    for expected in [
        "box-flip",
        "egg",
        "dish-wipe",
        "jar-open",
        "box-flip-allegro",
    ] {
        assert!(
            names.contains(&expected),
            "{expected} missing from {names:?}"
        );
    }
    let mut sorted = names.clone();
    sorted.sort_unstable();
    sorted.dedup();
    assert_eq!(
        sorted.len(),
        names.len(),
        "duplicate task names in {names:?}"
    );
    for t in TASKS {
        assert!(
            robot_spec(t.robot).is_ok(),
            "{}: unknown robot {}",
            t.name,
            t.robot
        );
        assert!(t.episode_secs > 0.0 && t.demo_episodes > 0, "{}", t.name);
        assert!(
            !t.success_rule.is_empty() && !t.randomization.is_empty(),
            "{}",
            t.name
        );
    }
}

#[test]
fn an_unknown_task_lists_the_available_ones() {
    let err = TaskEnv::new("box-flop", &TaskEnvOptions::default()).expect_err("unknown");
    assert!(matches!(err, TaskError::UnknownTask { .. }));
    let text = err.to_string();
    assert!(text.contains("box-flop"), "{text}");
    for name in task_names() {
        assert!(text.contains(name), "{text} should list {name}");
    }
}

#[test]
fn every_task_resets_observes_and_steps_without_nan() {
    let camera = CameraConfig {
        height: 48,
        width: 64,
    };
    for spec in TASKS {
        let options = TaskEnvOptions {
            camera: Some(camera),
            control: None,
        };
        let mut env =
            TaskEnv::new(spec.name, &options).unwrap_or_else(|e| panic!("{}: {e}", spec.name));
        env.reset(episode_seed(3, 0))
            .unwrap_or_else(|e| panic!("{}: reset: {e}", spec.name));
        let robot = robot_spec(spec.robot).expect("registered");
        let hold = Target::hold(env.env().robot(), env.env().sim());
        for step in 0..3 {
            let obs = env
                .observe()
                .unwrap_or_else(|e| panic!("{}: observe: {e}", spec.name));
            assert_eq!(obs.state.len(), robot.state_layout().dim(), "{}", spec.name);
            assert!(
                obs.state.iter().all(|v| v.is_finite()),
                "{}: NaN state at step {step}",
                spec.name
            );
            assert_eq!(obs.images.len(), 2 * 48 * 64 * 3, "{}", spec.name);
            let tactile_len: usize = robot.tactile_shape.iter().product();
            match &obs.tactile {
                Tactile::Array(v) => {
                    assert_eq!(v.len(), tactile_len, "{}", spec.name);
                    assert!(
                        v.iter().all(|x| x.is_finite()),
                        "{}: NaN tactile",
                        spec.name
                    );
                }
                Tactile::Images(v) => assert_eq!(v.len(), tactile_len, "{}", spec.name),
            }
            let applied = env
                .step(hold.clone())
                .unwrap_or_else(|e| panic!("{}: step: {e}", spec.name));
            assert_eq!(
                applied.to_action().len(),
                robot.target_layout().dim(),
                "{}",
                spec.name
            );
        }
        assert_eq!(env.policy_steps(), 3);
        assert!(
            (env.elapsed_secs() - 0.6).abs() < 1e-9,
            "{}: 3 policy steps are 0.6 s",
            spec.name
        );
        assert_eq!(
            *env.status(),
            Status::Running,
            "{}: holding still neither succeeds nor fails",
            spec.name
        );
    }
}
