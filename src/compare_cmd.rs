//! `cgp compare`: argument parsing and printing around [`crate::compare`].

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use crate::compare::inference::{InferenceConfig, measure};
use crate::compare::render::{pct, row_label};
use crate::compare::{self, Comparison};

/// Arguments of `cgp compare`.
#[derive(Debug, Clone, Args)]
pub struct CompareArgs {
    /// Finished eval folders (`cgp eval --out`, or merged shards), one per task and method.
    #[arg(long, num_args = 1.., required_unless_present = "results")]
    pub evals: Vec<PathBuf>,
    /// Collected datasets (or their `cgp info --json` records) whose demonstrator success
    /// rate gives the reference row.
    #[arg(long, num_args = 1..)]
    pub demos: Vec<PathBuf>,
    /// A folder of kept records (`results/<track>`): every eval folder under it (one with
    /// a summary.json) and every `demonstrator.json`, in path order, added to --evals and
    /// --demos.
    #[arg(long)]
    pub results: Option<PathBuf>,
    /// Output folder (comparison.md, .csv, .json, success.png, inference.png).
    #[arg(long, default_value = "out/compare")]
    pub out: PathBuf,
    /// Timed replannings per policy and batch size for the inference-time figure (0
    /// skips it; it needs the evals' run folders).
    #[arg(long, default_value_t = 5)]
    pub inference_repeats: usize,
    /// Batch sizes timed besides 1 (the evaluator's batch of environments).
    #[arg(long, default_value = "8", value_delimiter = ',')]
    pub inference_batches: Vec<usize>,
    /// Threads of the timed policy (default: every core).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Policy device for the timing.
    #[arg(long, default_value = "flex", value_parser = crate::choices::device())]
    pub device: String,
    /// Print the comparison as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Prints the success table in the terminal's width.
fn print_table(c: &Comparison) {
    print!("{:<34}", "");
    for t in &c.tasks {
        print!(" {t:>26}");
    }
    println!();
    for row in &c.rows {
        print!("{:<34}", row_label(row));
        for t in &c.tasks {
            let text = c.cell(t, row).map_or("-".to_owned(), |cell| {
                format!(
                    "{} [{:.0}-{:.0}] {}",
                    pct(cell.rate),
                    100.0 * cell.ci95[0],
                    100.0 * cell.ci95[1],
                    if cell.reduced { "r" } else { "" }
                )
            });
            print!(" {text:>26}");
        }
        println!();
    }
}

/// Builds, measures and writes the comparison.
///
/// # Errors
/// An unfinished or duplicate eval, a missing run for the timing, or I/O, each named.
pub fn run(args: &CompareArgs) -> anyhow::Result<ExitCode> {
    let (mut evals, mut demos) = (args.evals.clone(), args.demos.clone());
    if let Some(dir) = &args.results {
        let (e, d) = compare::kept_records(dir)?;
        evals.extend(e);
        demos.extend(d);
    }
    let mut comparison = compare::compare(&evals, &demos)?;
    if args.inference_repeats > 0 {
        if args.inference_batches.contains(&0) {
            anyhow::bail!("--inference-batches: a batch size must be at least 1");
        }
        let config = InferenceConfig {
            batches: args.inference_batches.clone(),
            repeats: args.inference_repeats,
            device: cgp_policy::backend::device_by_name(&args.device)?,
            threads: crate::threads::resolve(args.threads)?,
        };
        comparison.inference = Some(measure(&evals, &config)?);
    }
    let written = compare::write(&comparison, &args.out)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&comparison)?);
    } else {
        print_table(&comparison);
        if comparison.cells.iter().any(|c| c.reduced) {
            println!("(r: reduced protocol, fewer than the paper's 5 checkpoints x 50 rollouts)");
        }
        for path in written {
            println!("wrote {}", path.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}
