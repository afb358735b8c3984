//! The egg's contact with the table and its crack rule: a resting egg sinks under
//! 0.1 mm, a 10 cm drop does not sink into (or through) the table, and the squeeze the
//! crack rule reads is the compressive part of the load: zero for an egg resting on the
//! table, the palm's force for an egg pressed between the palm and the table.

use cgp_env::RobotSim;
use cgp_env::robot::{assets_dir, robot_spec};
use cgp_tasks::Task;
use cgp_tasks::egg::shell::EggShell;
use cgp_tasks::egg::{EGG, EGG_RADIUS_M, EggTask};
use cgp_tasks::seeding::{Stream, stream_rng};
use nalgebra::{UnitQuaternion, Vector3};

/// The egg scene, reset, with the egg lying on the table, `lift_m` above its resting
/// pose, at a spot away from the robot.
fn egg_scene(lift_m: f64) -> (RobotSim, EggShell, f64) {
    let spec = robot_spec(EGG.robot).expect("robot");
    let path = assets_dir().join("scenes").join(EGG.scene_file);
    let mut env = RobotSim::from_file(&path, spec, (spec.default_control)()).expect("loads");
    let mut task = EggTask::default();
    task.bind(&env).expect("bind");
    env.reset_home();
    task.reset(&mut env, &mut stream_rng(3, Stream::Reset))
        .expect("reset");
    let shell = EggShell::new(env.sim()).expect("egg");
    // The table body's frame is its top face (assets/scenes/base.xml).
    let table_top = env.sim().data().xpos()[env.sim().body_id("table").expect("table").index()][2];
    let pos = Vector3::new(0.55, 0.25, table_top + EGG_RADIUS_M + lift_m);
    shell.set_pose(env.sim_mut(), pos, UnitQuaternion::identity());
    env.sim_mut().forward();
    (env, shell, table_top)
}

/// The deepest penetration of any egg contact now, m (0 without contacts).
fn egg_depth_m(env: &RobotSim, shell: &EggShell) -> f64 {
    let sim = env.sim();
    let frag = shell.bodies();
    let body_of = |g: i32| sim.model().geom_bodyid()[g as usize];
    sim.data()
        .contact()
        .iter()
        .filter(|c| {
            frag.iter().any(|b| {
                b.index() as i32 == body_of(c.geom1) || b.index() as i32 == body_of(c.geom2)
            })
        })
        .map(|c| -c.dist)
        .fold(0.0, f64::max)
}

#[test]
fn a_resting_egg_sinks_under_a_tenth_of_a_millimetre() {
    let (mut env, shell, table_top) = egg_scene(0.0005);
    for _ in 0..1000 {
        env.step().expect("stable");
    }
    let depth = egg_depth_m(&env, &shell);
    let bottom = shell.centre(env.sim()).z - EGG_RADIUS_M;
    eprintln!(
        "resting egg: deepest contact {:.4} mm, centre − radius − table top {:+.4} mm",
        depth * 1e3,
        (bottom - table_top) * 1e3
    );
    assert!(shell.speed_mps(env.sim()) < 1e-3, "egg at rest");
    assert!(depth > 0.0, "the egg rests on the table");
    assert!(depth < 1e-4, "resting egg sinks {depth} m");
    assert!(
        shell.squeeze_n(env.sim()) < 0.05,
        "resting is no squeeze: {}",
        shell.squeeze_n(env.sim())
    );
}

#[test]
fn a_ten_centimetre_drop_stops_at_the_table() {
    let settle = |lift_m: f64| {
        let (mut env, shell, _) = egg_scene(lift_m);
        let mut deepest: f64 = 0.0;
        for _ in 0..1000 {
            env.step().expect("stable");
            deepest = deepest.max(egg_depth_m(&env, &shell));
        }
        (shell.centre(env.sim()).z, deepest, shell.intact(env.sim()))
    };
    let (rest_z, _, _) = settle(0.0005);
    let (z, deepest, intact) = settle(0.10);
    eprintln!(
        "10 cm drop: deepest contact {:.3} mm, comes to rest {:+.4} mm from the resting egg",
        deepest * 1e3,
        (z - rest_z) * 1e3
    );
    assert!(deepest < 0.002, "the drop sank {deepest} m into the table");
    assert!(
        (z - rest_z).abs() < 1e-4,
        "the dropped egg rests at {z} m, a resting one at {rest_z} m"
    );
    assert!(intact, "the scene alone does not crack the egg");
}
