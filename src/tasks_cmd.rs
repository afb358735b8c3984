//! `cgp tasks`: the task registry, as a table or as JSON.

use std::process::ExitCode;

use cgp_tasks::TASKS;
use clap::Args;

/// Arguments of `cgp tasks`.
#[derive(Debug, Args)]
pub struct TasksArgs {
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Prints every registered task.
///
/// # Errors
/// Only if JSON serialisation fails.
pub fn run(args: &TasksArgs) -> anyhow::Result<ExitCode> {
    if args.json {
        println!("{}", serde_json::to_string_pretty(TASKS)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "{:<18} {:<14} {:>9} {:>6}  success rule",
        "name", "robot", "limit_s", "demos"
    );
    for t in TASKS {
        println!(
            "{:<18} {:<14} {:>9.1} {:>6}  {}",
            t.name, t.robot, t.episode_secs, t.demo_episodes, t.success_rule
        );
    }
    Ok(ExitCode::SUCCESS)
}
