//! A demo with a tail (`rollout_demo_with_tail`) is the demo without one, row for row up
//! to the success step, and then `tail_steps` more recorded rows of the demonstrator; its
//! outcome is the success step's.

use cgp_tasks::rollout::{rollout_demo, rollout_demo_with_tail};
use cgp_tasks::{TaskEnv, TaskEnvOptions, episode_seed};

#[test]
fn a_tail_extends_a_successful_demo_without_changing_it() {
    for task in ["box-flip-allegro", "egg"] {
        let mut env = TaskEnv::new(task, &TaskEnvOptions::default()).expect("env");
        let seed = episode_seed(0, 0);
        let plain = rollout_demo(&mut env, seed, false).expect("demo");
        assert!(plain.outcome.success, "{task}: {:?}", plain.outcome);
        let tailed = rollout_demo_with_tail(&mut env, seed, false, 5).expect("demo");
        assert_eq!(
            tailed.outcome, plain.outcome,
            "{task}: the outcome is the success step's"
        );
        assert_eq!(tailed.steps, plain.steps + 5, "{task}");
        assert_eq!(plain.steps, plain.outcome.steps);
        let (sd, ad) = (
            plain.state.len() / plain.steps,
            plain.target.len() / plain.steps,
        );
        assert_eq!(tailed.state.len(), tailed.steps * sd);
        assert_eq!(tailed.target.len(), tailed.steps * ad);
        assert_eq!(
            tailed.state[..plain.state.len()],
            plain.state[..],
            "{task}: states"
        );
        assert_eq!(
            tailed.target[..plain.target.len()],
            plain.target[..],
            "{task}: targets"
        );
        assert_eq!(tailed.time_secs.len(), tailed.steps);
        // a tail of 0 is the plain demo
        let none = rollout_demo_with_tail(&mut env, seed, false, 0).expect("demo");
        assert_eq!(none, plain, "{task}");
    }
}
