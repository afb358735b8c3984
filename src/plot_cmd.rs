//! `cgp plot`: a training run's loss curves as a PNG ([`crate::plot`]), or, with
//! `--evals`, learning curves: success against training step ([`crate::plot_success`]).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;

/// Arguments of `cgp plot`.
#[derive(Debug, Args)]
pub struct PlotArgs {
    /// The run folder written by `cgp train`.
    #[arg(long, required_unless_present = "evals", conflicts_with = "evals")]
    pub run: Option<PathBuf>,
    /// Eval folders (`cgp eval`) to draw as learning curves: success rate against
    /// training step, one line per folder, one panel per task.
    #[arg(long, num_args = 1..)]
    pub evals: Vec<PathBuf>,
    /// The PNG to write (default: RUN/loss.png; with --evals, learning_curves.png).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Writes the plot.
///
/// # Errors
/// A folder without loss logs, a corrupt log or an unwritable output, named.
pub fn run(args: &PlotArgs) -> anyhow::Result<ExitCode> {
    let Some(run) = &args.run else {
        return learning_curves(args);
    };
    let curves = crate::plot::read_curves(run)?;
    let out = args.out.clone().unwrap_or_else(|| run.join("loss.png"));
    let title = run
        .file_name()
        .map_or_else(|| "run".into(), |n| n.to_string_lossy().into_owned());
    let (w, h) = crate::plot::plot_curves(&curves, &title, &out)
        .with_context(|| format!("plotting {}", run.display()))?;
    let stages: Vec<String> = curves
        .iter()
        .map(|c| format!("{} ({} steps)", c.name, c.records.len()))
        .collect();
    println!("wrote {} ({w}x{h}): {}", out.display(), stages.join(", "));
    Ok(ExitCode::SUCCESS)
}

fn learning_curves(args: &PlotArgs) -> anyhow::Result<ExitCode> {
    let curves = crate::plot_success::read_learning_curves(&args.evals)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("learning_curves.png"));
    let (w, h) = crate::plot_success::plot_learning_curves(&curves, &out)?;
    println!("wrote {} ({w}x{h})", out.display());
    for c in &curves {
        let points: Vec<String> = c
            .points
            .iter()
            .map(|(step, r)| format!("{step}: {}/{}", r.successes, r.episodes))
            .collect();
        println!("  {} on {}: {}", c.label, c.task, points.join(", "));
    }
    Ok(ExitCode::SUCCESS)
}
