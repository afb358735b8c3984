//! Tests of the box flip on both robots (`box-flip`: UR5e + DG-5F, `box-flip-allegro`:
//! Panda + Allegro), one table-driven set: the success rule and each failure mode on
//! constructed states, the initial-state randomisation (ranges, seeding), the settings'
//! validation, and the scripted demonstrator on a few verified seeds. Each test body is
//! written once and instantiated per robot by `box_flip_tests!`.

use cgp_env::control::Target;
use cgp_tasks::box_flip::{
    BOX_HALF_LENGTH_M, BOX_HALF_WIDTH_M, BoxFlip, BoxFlipConfig, FlipRobot, PANDA_ALLEGRO,
    UR5E_DG5F,
};
use cgp_tasks::objects::FreeBody;
use cgp_tasks::{Status, TaskEnv, TaskEnvOptions, TaskError, episode_seed, rollout_demo};
use nalgebra::{UnitQuaternion, Vector3};

const TABLE_Z: f64 = 0.75;

/// One robot's row of the table.
struct Case {
    /// The robot entry (its task, default settings).
    robot: &'static FlipRobot,
    /// A free spot on the table, away from the hand at home, for constructed states (x, y).
    spot_m: [f64; 2],
    /// The middle finger's index among the robot's fingertip sites.
    middle_tip: usize,
    /// Seed indices (seed 0) on which the demonstrator was verified to succeed.
    demo_seeds: [u64; 3],
}

const UR5E: Case = Case {
    robot: &UR5E_DG5F,
    spot_m: [0.72, 0.25],
    middle_tip: 2,
    demo_seeds: [0, 1, 2],
};

const ALLEGRO: Case = Case {
    robot: &PANDA_ALLEGRO,
    spot_m: [0.72, -0.25],
    middle_tip: 1,
    demo_seeds: [0, 1, 2],
};

impl Case {
    fn env(&self) -> TaskEnv {
        let name = self.robot.spec.name;
        TaskEnv::new(name, &TaskEnvOptions::default()).unwrap_or_else(|e| panic!("{name}: {e}"))
    }

    fn config(&self) -> BoxFlipConfig {
        (self.robot.defaults)()
    }

    fn upright_pos(&self) -> Vector3<f64> {
        Vector3::new(
            self.spot_m[0],
            self.spot_m[1],
            TABLE_Z + BOX_HALF_LENGTH_M + 5e-4,
        )
    }

    fn lying_pos(&self) -> Vector3<f64> {
        Vector3::new(
            self.spot_m[0],
            self.spot_m[1],
            TABLE_Z + BOX_HALF_WIDTH_M + 5e-4,
        )
    }
}

fn flip_box(env: &TaskEnv) -> FreeBody {
    FreeBody::new(env.env().sim(), "flip_box").expect("flip_box has a free joint")
}

/// Puts the box at `pos` with `quat`, at rest.
fn place(env: &mut TaskEnv, pos: Vector3<f64>, quat: UnitQuaternion<f64>) {
    let b = flip_box(env);
    b.set_pose(env.env_mut().sim_mut(), pos, quat);
    env.env_mut().sim_mut().forward();
}

fn lying_quat() -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2)
}

/// Steps holding the robot where it is.
fn hold_steps(env: &mut TaskEnv, n: usize) {
    for _ in 0..n {
        if *env.status() != Status::Running {
            return;
        }
        let hold = Target::hold(env.env().robot(), env.env().sim());
        env.step(hold).expect("physics steps");
    }
}

fn failure_kind(env: &TaskEnv) -> Option<&'static str> {
    match env.status() {
        Status::Failed(f) => Some(f.kind),
        _ => None,
    }
}

fn success_needs_two_seconds_standing_on_its_own(case: &Case) {
    let mut env = case.env();
    env.reset(episode_seed(0, 0)).expect("reset");
    place(&mut env, case.upright_pos(), UnitQuaternion::identity());
    hold_steps(&mut env, 5);
    assert_eq!(
        *env.status(),
        Status::Running,
        "1 s of standing is not enough"
    );
    assert!(!env.task().success(env.env()));
    hold_steps(&mut env, 6);
    assert_eq!(*env.status(), Status::Success, "stood untouched for 2 s");
    assert!(env.task().success(env.env()));
}

fn toppled_after_standing_fails(case: &Case) {
    let mut env = case.env();
    env.reset(episode_seed(0, 1)).expect("reset");
    place(&mut env, case.upright_pos(), UnitQuaternion::identity());
    hold_steps(&mut env, 2);
    assert_eq!(*env.status(), Status::Running);
    place(&mut env, case.lying_pos(), lying_quat());
    hold_steps(&mut env, 1);
    assert_eq!(failure_kind(&env), Some("toppled"), "{:?}", env.status());
    assert!(!env.task().success(env.env()));
}

fn lying_box_is_not_a_success_and_times_out_as_not_upright(case: &Case) {
    let mut env = case.env();
    env.reset(episode_seed(0, 2)).expect("reset");
    hold_steps(&mut env, 3);
    assert_eq!(
        *env.status(),
        Status::Running,
        "a lying box is not a failure yet"
    );
    assert!(!env.task().success(env.env()));
    assert!(env.task().failure(env.env()).is_none());
    let why = env.task().shortfall(env.env());
    assert!(why.starts_with("not upright"), "{why}");
    // a leaning box (30 deg) is neither upright nor toppled
    let lean = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 30f64.to_radians());
    place(&mut env, case.upright_pos(), lean);
    assert!(env.task().failure(env.env()).is_none());
    assert!(env.task().shortfall(env.env()).starts_with("not upright"));
    // the episode runs out with the box still lying: a timeout, "not upright"
    place(&mut env, case.lying_pos(), lying_quat());
    let limit = (env.spec().episode_secs / 0.2).ceil() as usize;
    hold_steps(&mut env, limit + 1);
    match env.status() {
        Status::Failed(f) => {
            assert_eq!(f.kind, "timeout");
            assert!(f.detail.contains("not upright"), "{}", f.detail);
        }
        other => panic!("expected a timeout, got {other:?}"),
    }
}

fn box_off_the_table_is_dropped(case: &Case) {
    let mut env = case.env();
    env.reset(episode_seed(0, 3)).expect("reset");
    place(&mut env, Vector3::new(1.0, 0.0, 0.3), lying_quat());
    hold_steps(&mut env, 1);
    assert_eq!(failure_kind(&env), Some("dropped"), "{:?}", env.status());
    env.reset(episode_seed(0, 3)).expect("reset");
    let below = Vector3::new(case.spot_m[0], case.spot_m[1], TABLE_Z - 0.1);
    place(&mut env, below, lying_quat());
    assert_eq!(
        env.task().failure(env.env()).map(|f| f.kind),
        Some("dropped")
    );
}

fn touching_the_standing_box_stops_the_timer(case: &Case) {
    let mut env = case.env();
    env.reset(episode_seed(0, 4)).expect("reset");
    // stand the box under the middle fingertip and lower the hand onto its top
    let tip = env.env().robot().fingertip_pos(env.env().sim())[case.middle_tip];
    let pos = Vector3::new(tip.x, tip.y, TABLE_Z + BOX_HALF_LENGTH_M + 5e-4);
    place(&mut env, pos, UnitQuaternion::identity());
    let mut press = Target::hold(env.env().robot(), env.env().sim());
    press.ee_pos.z -= tip.z - (TABLE_Z + 2.0 * BOX_HALF_LENGTH_M) + 0.01;
    let mut touched = false;
    for _ in 0..12 {
        if *env.status() != Status::Running {
            break;
        }
        env.step(press.clone()).expect("physics steps");
        touched |= env.task().metrics(env.env())["robot_touching"] == serde_json::Value::Bool(true);
    }
    assert!(touched, "the hand reached the box");
    assert_ne!(
        *env.status(),
        Status::Success,
        "a box the hand touches is not standing on its own"
    );
}

fn box_state(env: &TaskEnv) -> (Vector3<f64>, Vector3<f64>) {
    let b = flip_box(env);
    let axis = b.quat(env.env().sim()) * Vector3::z();
    (b.pos(env.env().sim()), axis)
}

fn seeds_vary_the_initial_state_within_the_ranges_and_repeat_bitwise(case: &Case) {
    let mut env = case.env();
    let config = case.config();
    let home_ee = {
        env.env_mut().reset_home();
        env.env().robot().ee_pose(env.env().sim()).0
    };
    let mut states = Vec::new();
    for index in 0..6 {
        env.reset(episode_seed(7, index)).expect("reset");
        let (pos, axis) = box_state(&env);
        assert!(
            (config.box_x_m[0]..=config.box_x_m[1]).contains(&pos.x),
            "x {pos}"
        );
        assert!(
            (config.box_y_m[0]..=config.box_y_m[1]).contains(&pos.y),
            "y {pos}"
        );
        assert!(
            (pos.z - TABLE_Z - BOX_HALF_WIDTH_M).abs() < 1e-3,
            "lying on a long face: {pos}"
        );
        assert!(axis.z.abs() < 1e-9, "long axis horizontal: {axis}");
        let yaw = axis.y.atan2(axis.x);
        let off_x = yaw.sin().abs().asin();
        assert!(off_x <= config.box_yaw_rad + 1e-9, "yaw {yaw}");
        let ee = env.env().robot().ee_pose(env.env().sim()).0;
        for k in 0..3 {
            assert!(
                (ee[k] - home_ee[k]).abs() <= config.robot_init.pos_m[k] + 1e-3,
                "ee {ee}"
            );
        }
        states.push(env.env().sim().data().qpos().to_vec());
    }
    for i in 0..states.len() {
        for j in i + 1..states.len() {
            assert_ne!(states[i], states[j], "episodes {i} and {j} start alike");
        }
    }
    env.reset(episode_seed(7, 2)).expect("reset");
    assert_eq!(
        env.env().sim().data().qpos(),
        &states[2][..],
        "same seed, same start"
    );
}

fn expect_bad_setting(result: Result<TaskEnv, TaskError>, expected: &str) {
    match result {
        Err(TaskError::BadSetting { field, .. }) => assert_eq!(field, expected),
        Err(other) => panic!("expected BadSetting {expected}, got {other:?}"),
        Ok(_) => panic!("expected BadSetting {expected}, got a working task"),
    }
}

fn bad_settings_are_rejected_by_name(case: &Case) {
    let defaults = case.config();
    assert!(defaults.validate().is_ok());
    let config = BoxFlipConfig {
        topple_tilt_deg: 10.0,
        ..defaults.clone()
    };
    match config.validate() {
        Err(TaskError::BadSetting { field, .. }) => assert_eq!(field, "box_flip.topple_tilt_deg"),
        other => panic!("expected BadSetting, got {other:?}"),
    }
    let options = TaskEnvOptions::default();
    let unordered = BoxFlipConfig {
        box_x_m: [0.7, 0.6],
        ..defaults.clone()
    };
    let task = BoxFlip::new(case.robot, unordered);
    expect_bad_setting(
        TaskEnv::with_task(Box::new(task), &options),
        "box_flip.box_x_m",
    );
    let too_long = BoxFlipConfig {
        hold_secs: case.robot.spec.episode_secs,
        ..defaults
    };
    let task = BoxFlip::new(case.robot, too_long);
    expect_bad_setting(
        TaskEnv::with_task(Box::new(task), &options),
        "box_flip.hold_secs",
    );
}

fn demonstrator_flips_the_box_on_verified_seeds(case: &Case) {
    let mut env = case.env();
    for index in case.demo_seeds {
        let seed = episode_seed(0, index);
        let rec = rollout_demo(&mut env, seed, false).expect("rollout");
        assert!(
            rec.outcome.success,
            "{} seed index {index}: {:?}",
            case.robot.spec.name, rec.outcome.failure
        );
        assert!(rec.outcome.duration_secs < env.spec().episode_secs);
    }
}

/// Instantiates every test above for one robot's [`Case`].
macro_rules! box_flip_tests {
    ($module:ident, $case:expr) => {
        mod $module {
            use super::*;

            #[test]
            fn success_needs_two_seconds_standing_on_its_own() {
                super::success_needs_two_seconds_standing_on_its_own(&$case);
            }

            #[test]
            fn toppled_after_standing_fails() {
                super::toppled_after_standing_fails(&$case);
            }

            #[test]
            fn lying_box_is_not_a_success_and_times_out_as_not_upright() {
                super::lying_box_is_not_a_success_and_times_out_as_not_upright(&$case);
            }

            #[test]
            fn box_off_the_table_is_dropped() {
                super::box_off_the_table_is_dropped(&$case);
            }

            #[test]
            fn touching_the_standing_box_stops_the_timer() {
                super::touching_the_standing_box_stops_the_timer(&$case);
            }

            #[test]
            fn seeds_vary_the_initial_state_within_the_ranges_and_repeat_bitwise() {
                super::seeds_vary_the_initial_state_within_the_ranges_and_repeat_bitwise(&$case);
            }

            #[test]
            fn bad_settings_are_rejected_by_name() {
                super::bad_settings_are_rejected_by_name(&$case);
            }

            #[test]
            fn demonstrator_flips_the_box_on_verified_seeds() {
                super::demonstrator_flips_the_box_on_verified_seeds(&$case);
            }
        }
    };
}

box_flip_tests!(ur5e_dg5f, UR5E);
box_flip_tests!(panda_allegro, ALLEGRO);

#[test]
fn both_robots_share_the_rules_and_differ_in_the_scene() {
    let (a, b) = (UR5E.config(), ALLEGRO.config());
    assert_eq!(
        (a.upright_tilt_deg, a.topple_tilt_deg, a.hold_secs),
        (b.upright_tilt_deg, b.topple_tilt_deg, b.hold_secs)
    );
    assert_eq!(UR5E_DG5F.spec.name, "box-flip");
    assert_eq!(PANDA_ALLEGRO.spec.name, "box-flip-allegro");
    assert_eq!(PANDA_ALLEGRO.spec.robot, "panda_allegro");
    assert_eq!(PANDA_ALLEGRO.spec.scene_file, "box_flip_allegro.xml");
    assert_eq!(PANDA_ALLEGRO.spec.demo_episodes, 90);
}
