//! Runs a task's scripted demonstrator on a range of seeds without sensors and prints
//! each outcome — the loop for tuning a demonstrator.
//!
//! `cargo run --release -p cgp-tasks --example demo_run -- <task> [first_seed] [count] [--osc]`
//!
//! `--osc` drives the arm with the `osc` law instead of the default impedance law (to
//! compare a demonstrator under both).

use std::time::Instant;

use cgp_env::control::ArmLaw;
use cgp_env::robot::robot_spec;
use cgp_tasks::{TaskEnv, TaskEnvOptions, episode_seed, rollout_demo, task_spec};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let task = args.first().map_or("box-flip", String::as_str);
    let first: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(0);
    let count: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(10);
    let mut options = TaskEnvOptions::default();
    if args.iter().any(|a| a == "--osc") {
        let mut control = (robot_spec(task_spec(task)?.robot)?.default_control)();
        control.arm.law = ArmLaw::Osc;
        options.control = Some(control);
    }
    let mut env = TaskEnv::new(task, &options)?;
    let mut successes = 0;
    let start = Instant::now();
    for index in first..first + count {
        let seed = episode_seed(0, index);
        let rec = rollout_demo(&mut env, seed, false)?;
        successes += usize::from(rec.outcome.success);
        let why = rec
            .outcome
            .failure
            .as_ref()
            .map(ToString::to_string)
            .unwrap_or_default();
        println!(
            "attempt {index:4}: {} after {:5.1} s  {}  metrics {}",
            if rec.outcome.success {
                "SUCCESS"
            } else {
                "failed "
            },
            rec.outcome.duration_secs,
            why,
            rec.outcome.metrics
        );
    }
    println!(
        "{successes}/{count} succeeded in {:.1} s wall",
        start.elapsed().as_secs_f64()
    );
    Ok(())
}
