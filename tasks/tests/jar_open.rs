//! The `jar-open` task: the physical thread (turning raises the lid, dry friction holds it,
//! it comes free after its length), the success predicate on a freed lid lying on the
//! table and its failure modes (still threaded at the limit, dropped back onto the jar,
//! unscrewed but left on the jar), the randomisation (ranges, seed determinism, reset after
//! an opened episode), the settings' validation, and the demonstrator on fixed seeds.

use cgp_env::control::Target;
use cgp_tasks::jar_open::jar::{Jar, LID_GAP_M, RIM_HEIGHT_M};
use cgp_tasks::jar_open::{JAR_OPEN, JarOpenConfig, JarOpenTask};
use cgp_tasks::{Status, TaskEnv, TaskEnvOptions, TaskError, episode_seed, rollout_demo};
use nalgebra::{UnitQuaternion, Vector3};

/// Seeds (episode indices of run seed 0) on which the demonstrator was verified.
const DEMO_INDICES: [u64; 3] = [0, 2, 6];

fn task_env() -> TaskEnv {
    TaskEnv::new("jar-open", &TaskEnvOptions::default()).expect("the jar-open task builds")
}

fn jar(env: &TaskEnv) -> Jar {
    Jar::new(env.env().sim()).expect("the jar resolves")
}

/// Resets `seed` and raises the hand 15 cm, out of the jar's way; returns that target.
fn reset_hand_up(env: &mut TaskEnv, seed: u64) -> Target {
    env.reset(seed).expect("reset");
    let mut up = Target::hold(env.env().robot(), env.env().sim());
    up.ee_pos.z += 0.15;
    for _ in 0..3 {
        env.step(up.clone()).expect("step");
    }
    up
}

/// Applies a torque about world z to the lid (an external wrench, not the robot).
fn twist_lid(env: &mut TaskEnv, jar: &Jar, torque_nm: f64) {
    let body = jar.lid.body.index();
    env.env_mut().sim_mut().data_mut().xfrc_applied_mut()[body] =
        [0.0, 0.0, 0.0, 0.0, 0.0, torque_nm];
}

/// Turns the thread past its end (the task frees the lid after the next physics step).
fn unscrew_fully(env: &mut TaskEnv, jar: &Jar, hold: &Target) {
    twist_lid(env, jar, 0.6);
    for _ in 0..40 {
        env.step(hold.clone()).expect("step");
        if !jar.engaged(env.env().sim()) {
            break;
        }
    }
    twist_lid(env, jar, 0.0);
    assert!(
        !jar.engaged(env.env().sim()),
        "turned {:.2} rad",
        jar.turned_rad(env.env().sim())
    );
}

#[test]
fn the_thread_needs_torque_raises_the_lid_as_it_turns_and_lets_go_at_its_end() {
    let mut env = task_env();
    let hold = reset_hand_up(&mut env, episode_seed(3, 0));
    let jar = jar(&env);
    let rim_z = jar.rim_pos(env.env().sim()).z;
    // below the thread's breakaway torque (0.2 N m) the lid does not turn
    twist_lid(&mut env, &jar, 0.1);
    for _ in 0..3 {
        env.step(hold.clone()).expect("step");
    }
    assert!(
        jar.turned_rad(env.env().sim()).abs() < 0.01,
        "{}",
        jar.turned_rad(env.env().sim())
    );
    // above it the lid turns and rises by the pitch
    twist_lid(&mut env, &jar, 0.35);
    env.step(hold.clone()).expect("step");
    let sim = env.env().sim();
    let turned = jar.turned_rad(sim);
    assert!(turned > 0.5 && jar.engaged(sim), "turned {turned:.2} rad");
    let rise = jar.lid_pos(sim).z - (rim_z + LID_GAP_M);
    let expected = jar.pitch_m_per_rad() * turned;
    assert!(
        (rise - expected).abs() < 3e-4,
        "rose {rise:.5} m, the thread says {expected:.5} m"
    );
    let yaw_turned = jar.lid_quat(sim).angle_to(&UnitQuaternion::from_axis_angle(
        &Vector3::z_axis(),
        jar.yaw_rad(sim),
    ));
    assert!(
        (yaw_turned - turned.rem_euclid(std::f64::consts::TAU)).abs() < 0.05,
        "{yaw_turned} vs {turned}"
    );
    unscrew_fully(&mut env, &jar, &hold);
    assert!(jar.turned_rad(env.env().sim()) >= std::f64::consts::TAU - 1e-9);
    assert_eq!(
        *env.status(),
        Status::Running,
        "an unscrewed lid on the jar is no success yet"
    );
}

/// Pushes the lid down with `push_n` (plus its weight) and raises an external twist in
/// 0.005 N·m steps, one policy step (0.2 s) each, until the lid slips: turns more than
/// 5 mrad within one step (below the breakaway torque the soft friction constraint lets it
/// creep, well under 0.1 mrad per step); returns that torque, N·m, and the axial load the
/// thread carried just before.
fn breakaway_nm(push_n: f64) -> (f64, f64) {
    let mut env = task_env();
    let hold = reset_hand_up(&mut env, episode_seed(3, 1));
    let jar = jar(&env);
    let body = jar.lid.body.index();
    let wrench = |env: &mut TaskEnv, torque_nm: f64| {
        env.env_mut().sim_mut().data_mut().xfrc_applied_mut()[body] =
            [0.0, 0.0, -push_n, 0.0, 0.0, torque_nm];
    };
    wrench(&mut env, 0.0);
    env.step(hold.clone()).expect("step");
    let mut load_n = 0.0;
    for k in 0..200 {
        let torque_nm = 0.005 * f64::from(k);
        load_n = jar.axial_load_n(env.env().sim()).expect("engaged");
        let before_rad = jar.turned_rad(env.env().sim());
        wrench(&mut env, torque_nm);
        env.step(hold.clone()).expect("step");
        if jar.turned_rad(env.env().sim()) - before_rad > 0.005 {
            return (torque_nm, load_n);
        }
    }
    panic!("the lid did not turn under 1 N m with {push_n} N on it (load {load_n} N)");
}

#[test]
fn the_thread_friction_grows_with_the_axial_load_and_breaks_away_at_a_light_lids_torque() {
    let config = JarOpenConfig::default();
    let weight_n = 0.035 * 9.81;
    let (light_nm, light_load_n) = breakaway_nm(0.0);
    let (heavy_nm, heavy_load_n) = breakaway_nm(20.0);
    println!(
        "breakaway {light_nm:.3} N m at {light_load_n:.2} N axial load, \
         {heavy_nm:.3} N m at {heavy_load_n:.2} N"
    );
    // the thread carries the lid's weight, and the push on top of it
    assert!(
        (light_load_n.abs() - weight_n).abs() < 0.05,
        "{light_load_n} N"
    );
    assert!(
        (heavy_load_n.abs() - (20.0 + weight_n)).abs() < 0.5,
        "{heavy_load_n} N"
    );
    // Coulomb: preload + mu r |F|, to the 0.005 N m step (plus the damping's share)
    for (nm, load_n) in [(light_nm, light_load_n), (heavy_nm, heavy_load_n)] {
        let expected = config.thread_friction_nm(load_n);
        assert!(
            nm >= expected - 1e-9 && nm <= expected + 0.015,
            "broke away at {nm} N m, the thread law says {expected:.4} N m at {load_n:.2} N"
        );
    }
    let grown = heavy_nm - light_nm;
    let expected_growth = config.thread_friction_coefficient * config.thread_radius_m * 20.0;
    assert!(
        (grown - expected_growth).abs() < 0.02,
        "20 N more load added {grown:.3} N m, expected {expected_growth:.3} N m"
    );
    // the config's stated breakaway range for a light lid, 0.20-0.25 N m
    assert!((0.20..=0.25).contains(&light_nm), "{light_nm} N m");
}

#[test]
fn success_when_the_freed_lid_lies_on_the_table_and_not_while_threaded() {
    let mut env = task_env();
    let hold = reset_hand_up(&mut env, episode_seed(3, 1));
    let jar = jar(&env);
    let base = jar.base_pos(env.env().sim());
    // a threaded lid is no success
    assert!(!env.task().success(env.env()));
    assert!(
        env.task()
            .shortfall(env.env())
            .contains("lid still threaded"),
        "{}",
        env.task().shortfall(env.env())
    );
    unscrew_fully(&mut env, &jar, &hold);
    let shortfall = env.task().shortfall(env.env());
    assert!(
        shortfall.contains("unscrewed but not off the jar"),
        "{shortfall}"
    );
    assert!(!env.task().success(env.env()));
    // the freed lid lying on the table beside the jar: fallen off
    let beside = Vector3::new(base.x, base.y - 0.12, base.z + 0.0245);
    jar.lid
        .set_pose(env.env_mut().sim_mut(), beside, UnitQuaternion::identity());
    env.env_mut().sim_mut().forward();
    env.step(hold).expect("step");
    assert_eq!(
        *env.status(),
        Status::Success,
        "{}",
        env.task().shortfall(env.env())
    );
}

#[test]
fn a_lid_lifted_away_and_put_back_on_the_jar_is_dropped_back() {
    let mut env = task_env();
    let hold = reset_hand_up(&mut env, episode_seed(3, 2));
    let jar = jar(&env);
    unscrew_fully(&mut env, &jar, &hold);
    // lifted 3.5 cm clear of the jar, then let go over it: it lands on the rim and rests
    let rim = jar.rim_pos(env.env().sim());
    let quat = jar.lid_quat(env.env().sim());
    jar.lid.set_pose(
        env.env_mut().sim_mut(),
        rim + Vector3::new(0.0, 0.0, 0.035),
        quat,
    );
    env.env_mut().sim_mut().forward();
    for _ in 0..15 {
        env.step(hold.clone()).expect("step");
        if *env.status() != Status::Running {
            break;
        }
    }
    let Status::Failed(failure) = env.status().clone() else {
        panic!("expected dropped_back, got {:?}", env.status());
    };
    assert_eq!(failure.kind, "dropped_back", "{failure}");
    let sim = env.env().sim();
    assert!(
        jar.lid_on_jar(sim) && jar.lid_off_axis_m(sim) < 0.01,
        "{failure}"
    );
}

#[test]
fn a_lid_still_threaded_at_the_limit_times_out_with_its_turns() {
    let mut env = task_env();
    let hold = reset_hand_up(&mut env, episode_seed(3, 3));
    let steps = (JAR_OPEN.episode_secs * 5.0).round() as usize;
    for _ in 3..steps {
        env.step(hold.clone()).expect("step");
    }
    let Status::Failed(failure) = env.status().clone() else {
        panic!("expected a timeout, got {:?}", env.status());
    };
    assert_eq!(failure.kind, "timeout", "{failure}");
    assert!(
        failure
            .detail
            .contains("lid still threaded: unscrewed 0.00 of 1.00 turns"),
        "{failure}"
    );
}

#[test]
fn reset_randomises_within_the_ranges_is_deterministic_and_screws_the_lid_back_on() {
    let mut env = task_env();
    let config = JarOpenConfig::default();
    let jar = jar(&env);
    let mut firsts = Vec::new();
    for index in 0..6 {
        env.reset(episode_seed(5, index)).expect("reset");
        let sim = env.env().sim();
        let base = jar.base_pos(sim);
        assert!(
            (config.jar_x_m[0]..=config.jar_x_m[1]).contains(&base.x),
            "x {}",
            base.x
        );
        assert!(
            (config.jar_y_m[0]..=config.jar_y_m[1]).contains(&base.y),
            "y {}",
            base.y
        );
        assert!((base.z - 0.75).abs() < 1e-12, "the jar stands on the table");
        assert!(jar.engaged(sim) && jar.turned_rad(sim).abs() < 1e-12);
        let lid = jar.lid_pos(sim) - base;
        assert!(
            lid.xy().norm() < 1e-9 && (lid.z - RIM_HEIGHT_M - LID_GAP_M).abs() < 1e-9,
            "{lid:?}"
        );
        firsts.push((sim.data().qpos().to_vec(), base, jar.yaw_rad(sim)));
    }
    for (i, a) in firsts.iter().enumerate() {
        for b in &firsts[i + 1..] {
            assert!(a.0 != b.0 && (a.1 - b.1).norm() > 1e-6 && (a.2 - b.2).abs() > 1e-6);
        }
    }
    let yaws: Vec<f64> = firsts.iter().map(|f| f.2).collect();
    assert!(
        yaws.iter().any(|y| *y < -1.0) || yaws.iter().any(|y| *y > 1.0),
        "{yaws:?}"
    );
    // the same seed again, after an episode that opened the jar, is bit for bit the same
    let hold = reset_hand_up(&mut env, episode_seed(5, 2));
    unscrew_fully(&mut env, &jar, &hold);
    env.reset(episode_seed(5, 2)).expect("reset");
    let sim = env.env().sim();
    assert!(jar.engaged(sim), "reset screws the lid back on");
    assert_eq!(sim.data().qpos(), firsts[2].0.as_slice());
    assert_eq!(jar.base_pos(sim), firsts[2].1);
}

#[test]
fn bad_settings_are_named() {
    let field_of = |c: JarOpenConfig| match JarOpenTask::new(c) {
        Err(TaskError::BadSetting { field, .. }) => field,
        other => panic!("expected a bad setting, got {other:?}"),
    };
    let d = JarOpenConfig::default;
    assert_eq!(
        field_of(JarOpenConfig {
            thread_turns: 0.0,
            ..d()
        }),
        "jar_open.thread_turns"
    );
    assert_eq!(
        field_of(JarOpenConfig {
            thread_turns: 4.0,
            ..d()
        }),
        "jar_open.thread_turns"
    );
    assert_eq!(
        field_of(JarOpenConfig {
            jar_x_m: [0.5, 0.95],
            ..d()
        }),
        "jar_open.jar_x_m"
    );
    assert_eq!(
        field_of(JarOpenConfig {
            rest_secs: f64::NAN,
            ..d()
        }),
        "jar_open.rest_secs"
    );
    assert!(JarOpenTask::new(JarOpenConfig::default()).is_ok());
}

#[test]
fn the_demonstrator_opens_the_jar_on_fixed_seeds() {
    let mut env = task_env();
    for index in DEMO_INDICES {
        let rec = rollout_demo(&mut env, episode_seed(0, index), false).expect("rollout");
        assert!(
            rec.outcome.success,
            "seed index {index}: {:?} {}",
            rec.outcome.failure, rec.outcome.metrics
        );
    }
}
