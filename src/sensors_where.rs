//! `cgp sensors --where TASK`: where a task's demos put the robot's contact force, by
//! robot geom, what it touched and account column (`cgp_tasks::contact_sites`), as a
//! table of the largest sites or as JSON.

use std::process::ExitCode;

use cgp_env::tactile::account::{is_sensing, is_surroundings};
use cgp_tasks::contact_sites::contact_sites;

use crate::sensors::SensorsArgs;

/// Prints the contact sites of `task`'s demos.
///
/// # Errors
/// A task that cannot be built or a demo that fails to run.
pub fn run(task: &str, args: &SensorsArgs) -> anyhow::Result<ExitCode> {
    let seeds: Vec<u64> = (0..args.episodes)
        .map(|i| cgp_tasks::episode_seed(args.seed, i))
        .collect();
    let sites = contact_sites(task, &seeds)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&sites)?);
        return Ok(ExitCode::SUCCESS);
    }
    let total: f64 = sites.columns.iter().map(|(_, v)| v).sum();
    let on_objects: f64 = sites
        .columns
        .iter()
        .filter(|(n, _)| !is_surroundings(n))
        .map(|(_, v)| v)
        .sum();
    let sensed: f64 = sites
        .columns
        .iter()
        .filter(|(n, _)| is_sensing(n))
        .map(|(_, v)| v)
        .sum();
    let pct = |v: f64, of: f64| if of > 0.0 { 100.0 * v / of } else { 0.0 };
    println!(
        "{task}: {} demos (seed {}), {} stored steps, {:.0} N·steps of robot contact force",
        seeds.len(),
        args.seed,
        sites.steps,
        total
    );
    println!(
        "  sensed: {:.1} % of the hand–object force",
        pct(sensed, on_objects)
    );
    for (name, v) in &sites.columns {
        println!("  {name:<16} {:>5.1} % of all", pct(*v, total));
    }
    println!(
        "  {:<28} {:<24} {:<16} {:>7} {:>6}",
        "robot geom", "touched", "column", "% all", "steps"
    );
    for s in sites.sites.iter().take(args.top) {
        println!(
            "  {:<28} {:<24} {:<16} {:>7.1} {:>6}",
            s.robot_geom,
            s.touched,
            s.column,
            pct(s.force_n, total),
            s.steps
        );
    }
    Ok(ExitCode::SUCCESS)
}
