//! The demos' targets, executed open loop exactly as a policy's are (each row of the
//! dataset's f32 `target` column through `Target::from_action`, held for one policy step),
//! reproduce the demonstrator's outcome. A policy that imitated the recorded targets
//! perfectly would then succeed as often as the demonstrator: the action path from a plan
//! to the simulator loses nothing the task needs. The replay also reproduces every
//! stored state x_t bit for bit (robomimic's dataset playback): the f32 targets are
//! what the demonstrator applied, and the stepping is deterministic.

use cgp_env::control::Target;
use cgp_tasks::rollout::rollout_demo;
use cgp_tasks::{Status, TaskEnv, TaskEnvOptions, TaskError, episode_seed, task_names};

/// Replays `targets` (`steps × action_dim`, f32 as stored) from the reset of `seed`,
/// returning the outcome and the states x_t seen before each step (f32, as stored).
fn replay(env: &mut TaskEnv, seed: u64, targets: &[f32]) -> Result<(Status, Vec<f32>), TaskError> {
    env.reset(seed)?;
    let layout = env.env().target_layout().clone();
    let dim = layout.dim();
    let mut states = Vec::new();
    for row in targets.chunks_exact(dim) {
        if *env.status() != Status::Running {
            break;
        }
        states.extend(env.env().state().iter().map(|&v| v as f32));
        let action: Vec<f64> = row.iter().map(|&v| f64::from(v)).collect();
        let target = Target::from_action(&layout, &action).expect("a stored target is valid");
        env.step(target)?;
    }
    Ok((env.status().clone(), states))
}

#[test]
fn every_tasks_demo_targets_replayed_open_loop_reproduce_the_demos() {
    for task in task_names() {
        let mut env = TaskEnv::new(task, &TaskEnvOptions::default()).expect("env");
        let (mut demos, mut same) = (0, 0);
        for i in 0..4 {
            let seed = episode_seed(0, i);
            let rec = rollout_demo(&mut env, seed, false).expect("demo");
            let (status, states) = replay(&mut env, seed, &rec.target).expect("replay");
            let first_diff = states
                .iter()
                .zip(&rec.state)
                .position(|(a, b)| a.to_bits() != b.to_bits());
            assert!(
                states.len() == rec.state.len() && first_diff.is_none(),
                "{task} seed {i}: the replayed states differ from the stored ones (first at \
                 value {first_diff:?}; {} vs {} values)",
                states.len(),
                rec.state.len()
            );
            let replayed = status == Status::Success;
            eprintln!(
                "{task} seed {i}: demo {}, open-loop replay {} ({status:?})",
                rec.outcome.success, replayed
            );
            demos += usize::from(rec.outcome.success);
            same += usize::from(replayed == rec.outcome.success);
        }
        eprintln!(
            "{task}: {demos} of 4 demos succeeded; {same} of 4 replays gave the same outcome"
        );
        assert_eq!(
            same, 4,
            "{task}: an open-loop replay of the demo's targets changed its outcome"
        );
    }
}
