//! Every registered task's object features (`Task::object_state`, the object-state
//! track's observation): a non-empty named layout, values of its width, finite, the same
//! from the same seed, different across seeds, and moving over a demonstration. The box's
//! features do not see its symmetries: `u` and `-u` (either end) give the same values.

use cgp_env::RobotSim;
use cgp_tasks::rollout::rollout_demo;
use cgp_tasks::{TaskEnv, TaskEnvOptions, episode_seed, task_names};

fn features(env: &TaskEnv) -> Vec<f64> {
    env.task().object_state(env.env())
}

#[test]
fn every_task_has_finite_seeded_object_features_that_move_over_a_demo() {
    for task in task_names() {
        let mut env = TaskEnv::new(task, &TaskEnvOptions::default()).expect("env");
        let layout = env.task().object_state_layout();
        assert!(layout.dim() > 0, "{task}: no object features");
        for f in layout.fields() {
            assert!(!f.range.is_empty(), "{task}: field {} is empty", f.name);
        }
        env.reset(episode_seed(0, 0)).expect("reset");
        let a = features(&env);
        assert_eq!(a.len(), layout.dim(), "{task}: width != layout");
        assert!(a.iter().all(|v| v.is_finite()), "{task}: {a:?}");
        env.reset(episode_seed(0, 0)).expect("reset");
        assert_eq!(
            features(&env),
            a,
            "{task}: the same seed gave other features"
        );
        env.reset(episode_seed(0, 1)).expect("reset");
        assert_ne!(
            features(&env),
            a,
            "{task}: two seeds gave the same features"
        );

        let rec = rollout_demo(&mut env, episode_seed(0, 2), false).expect("demo");
        let dim = layout.dim();
        assert_eq!(
            rec.object_state.len(),
            rec.steps * dim,
            "{task}: recorded width"
        );
        let first = &rec.object_state[..dim];
        let last = &rec.object_state[(rec.steps - 1) * dim..];
        let moved = first
            .iter()
            .zip(last)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0_f32, f32::max);
        eprintln!("{task}: {dim} features, largest change over the demo {moved:.4}");
        assert!(
            moved > 1e-3,
            "{task}: the object features did not change over a demo ({first:?} -> {last:?})"
        );
    }
}

/// Turns the box half a turn about a horizontal axis through its centre (its long axis
/// flips sign: the same box, the other end first) and re-reads the features.
fn flipped_box_features(env: &mut TaskEnv) -> Vec<f64> {
    let sim: &mut RobotSim = env.env_mut();
    let free = cgp_tasks::objects::FreeBody::new(sim.sim(), "flip_box").expect("free body");
    let pos = free.pos(sim.sim());
    let half_turn = nalgebra::UnitQuaternion::from_axis_angle(
        &nalgebra::Vector3::z_axis(),
        std::f64::consts::PI,
    );
    let quat = half_turn * free.quat(sim.sim());
    free.set_pose(sim.sim_mut(), pos, quat);
    sim.sim_mut().forward();
    features(env)
}

#[test]
fn box_features_are_the_same_for_either_end_of_the_box() {
    for task in ["box-flip", "box-flip-allegro"] {
        let mut env = TaskEnv::new(task, &TaskEnvOptions::default()).expect("env");
        env.reset(episode_seed(3, 0)).expect("reset");
        let before = features(&env);
        let after = flipped_box_features(&mut env);
        for (i, (a, b)) in before.iter().zip(&after).enumerate() {
            assert!(
                (a - b).abs() < 1e-9,
                "{task}: feature {i} changed under the box's half turn: {a} -> {b}"
            );
        }
    }
}
