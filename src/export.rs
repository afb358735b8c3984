//! `cgp export`: a dataset in a layout other tools read. `zarr2` is diffusion_policy's
//! `ReplayBuffer` layout in Zarr v2 ([`cgp_data::export_zarr2`] documents the keys and
//! chunking); `lerobot` is LeRobot's dataset v3.0 (parquet + H.264 MP4,
//! [`crate::export_lerobot`]). `scripts/check_export.py` reads both back.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use cgp_data::Dataset;
use clap::{Args, ValueEnum};

/// The layouts `cgp export` writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ExportFormat {
    /// diffusion_policy's ReplayBuffer in Zarr v2 (zarr < 3), with its key names.
    Zarr2,
    /// LeRobot's dataset v3.0: parquet tables and H.264 MP4 camera streams.
    Lerobot,
}

/// Arguments of `cgp export`.
#[derive(Debug, Args)]
pub struct ExportArgs {
    /// The dataset folder written by `cgp collect`.
    #[arg(long)]
    pub data: PathBuf,
    /// The layout to write.
    #[arg(long, value_enum)]
    pub format: ExportFormat,
    /// The folder to write (must not exist).
    #[arg(long)]
    pub out: PathBuf,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Writes the export and prints what it holds.
///
/// # Errors
/// A missing or corrupt dataset (naming the array), an existing or unwritable `--out`.
pub fn run(args: &ExportArgs) -> anyhow::Result<ExitCode> {
    let ds =
        Dataset::open(&args.data).with_context(|| format!("opening {}", args.data.display()))?;
    match args.format {
        ExportFormat::Zarr2 => {
            let summary = cgp_data::export_zarr2(&ds, &args.out)
                .with_context(|| format!("exporting to {} (--out)", args.out.display()))?;
            print_zarr2(&summary, args.json)?;
        }
        ExportFormat::Lerobot => {
            let summary = crate::export_lerobot::export_lerobot(&ds, &args.out)
                .with_context(|| format!("exporting to {} (--out)", args.out.display()))?;
            print_lerobot(&summary, args.json)?;
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn print_zarr2(summary: &cgp_data::Zarr2Summary, json: bool) -> anyhow::Result<()> {
    if json {
        let keys: serde_json::Map<String, serde_json::Value> = summary
            .data_keys
            .iter()
            .map(|(n, k)| (format!("data/{n}"), format!("data/{k}").into()))
            .collect();
        let out = serde_json::json!({
            "format": "zarr2",
            "path": summary.path,
            "episodes": summary.episodes,
            "steps": summary.steps,
            "bytes": summary.bytes,
            "keys": keys,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        println!(
            "wrote {} (zarr v2, diffusion_policy ReplayBuffer layout): {} episodes, {} steps, {:.1} MB",
            summary.path.display(),
            summary.episodes,
            summary.steps,
            summary.bytes as f64 / 1e6
        );
        for (name, key) in &summary.data_keys {
            if name == key {
                println!("  data/{name}");
            } else {
                println!("  data/{name}  (from data/{key})");
            }
        }
    }
    Ok(())
}

fn print_lerobot(
    summary: &crate::export_lerobot::LerobotSummary,
    json: bool,
) -> anyhow::Result<()> {
    if json {
        let features: serde_json::Map<String, serde_json::Value> = summary
            .features
            .iter()
            .map(|(f, k)| (f.clone(), format!("data/{k}").into()))
            .collect();
        let out = serde_json::json!({
            "format": "lerobot",
            "path": summary.path,
            "codebase_version": crate::export_lerobot::CODEBASE_VERSION,
            "fps": summary.fps,
            "episodes": summary.episodes,
            "steps": summary.steps,
            "bytes": summary.bytes,
            "features": features,
            "skipped": summary.skipped,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!(
        "wrote {} (LeRobot dataset {}, {} fps): {} episodes, {} frames, {:.1} MB",
        summary.path.display(),
        crate::export_lerobot::CODEBASE_VERSION,
        summary.fps,
        summary.episodes,
        summary.steps,
        summary.bytes as f64 / 1e6
    );
    for (feature, key) in &summary.features {
        println!("  {feature}  (from data/{key})");
    }
    for key in &summary.skipped {
        println!("  data/{key} left out: no LeRobot counterpart");
    }
    Ok(())
}
