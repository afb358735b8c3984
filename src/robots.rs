//! `cgp robots`: the robot registry, as a table or as JSON.

use std::process::ExitCode;

use cgp_env::robot::ROBOTS;
use clap::Args;

/// Arguments of `cgp robots`.
#[derive(Debug, Args)]
pub struct RobotsArgs {
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Prints every registered robot.
///
/// # Errors
/// Only if JSON serialisation fails.
pub fn run(args: &RobotsArgs) -> anyhow::Result<ExitCode> {
    let summaries: Vec<_> = ROBOTS.iter().map(|r| r.summary()).collect();
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summaries)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "{:<15} {:<24} {:<50} {:>5} {:>5} {:>6}  tactile",
        "name", "arm", "hand", "n_h", "x_t", "a_t"
    );
    for s in &summaries {
        let shape = s
            .tactile_shape
            .iter()
            .map(usize::to_string)
            .collect::<Vec<_>>()
            .join("x");
        println!(
            "{:<15} {:<24} {:<50} {:>5} {:>5} {:>6}  {:?} {shape}",
            s.name, s.arm, s.hand, s.hand_joints, s.state_dim, s.action_dim, s.tactile_kind
        );
    }
    Ok(ExitCode::SUCCESS)
}
