//! `cgp plot`: a training run's loss curves as a PNG ([`crate::plot`]).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;

/// Arguments of `cgp plot`.
#[derive(Debug, Args)]
pub struct PlotArgs {
    /// The run folder written by `cgp train`.
    #[arg(long)]
    pub run: PathBuf,
    /// The PNG to write (default: RUN/loss.png).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Writes the plot.
///
/// # Errors
/// A folder without loss logs, a corrupt log or an unwritable output, named.
pub fn run(args: &PlotArgs) -> anyhow::Result<ExitCode> {
    let curves = crate::plot::read_curves(&args.run)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| args.run.join("loss.png"));
    let title = args
        .run
        .file_name()
        .map_or_else(|| "run".into(), |n| n.to_string_lossy().into_owned());
    let (w, h) = crate::plot::plot_curves(&curves, &title, &out)
        .with_context(|| format!("plotting {}", args.run.display()))?;
    let stages: Vec<String> = curves
        .iter()
        .map(|c| format!("{} ({} steps)", c.name, c.records.len()))
        .collect();
    println!("wrote {} ({w}x{h}): {}", out.display(), stages.join(", "));
    Ok(ExitCode::SUCCESS)
}
