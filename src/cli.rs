//! The clap command line: parsing, dispatch, and error reporting for `cgp`.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

use crate::{
    bench, collect, compare_cmd, demo, doctor, eval_cmd, export, info, pipeline_cmd, plot_cmd,
    record, replay, robots, sensors, tasks_cmd, train_cmd,
};

/// cgp: Contact-Grounded Policy in MuJoCo, headless.
#[derive(Debug, Parser)]
#[command(name = "cgp", bin_name = "cgp", version, about, long_about = None)]
pub struct Cli {
    /// What to run.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands of `cgp`.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Check the installation: MuJoCo library, offscreen rendering, burn backend, threads.
    Doctor(doctor::DoctorArgs),
    /// Run a short headless simulation and render one frame to PNG.
    Demo(demo::DemoArgs),
    /// List the registered robots (arm, hand, state and action dimensions, tactile).
    Robots(robots::RobotsArgs),
    /// Describe a robot's tactile sensors (taxel layout or Digit360s).
    Sensors(sensors::SensorsArgs),
    /// List the registered tasks (robot, time limit, demo count, success rule).
    Tasks(tasks_cmd::TasksArgs),
    /// Collect scripted demonstrations into a Zarr dataset, in parallel and deterministically.
    Collect(collect::CollectArgs),
    /// Describe a dataset: episodes, steps, arrays, task settings, collection statistics.
    Info(info::InfoArgs),
    /// Write a dataset in a layout other tools read (zarr2: diffusion_policy's ReplayBuffer).
    Export(export::ExportArgs),
    /// Write a rerun recording or an animated GIF of a stored demo episode.
    Replay(replay::ReplayArgs),
    /// Write a rerun recording of a scripted scenario.
    Record(record::RecordArgs),
    /// Train a policy (cgp, dp-vt, dp-vm) on a collected dataset.
    Train(train_cmd::TrainArgs),
    /// Plot a training run's loss curves as a PNG.
    Plot(plot_cmd::PlotArgs),
    /// Roll trained policies out in the task, in parallel: success rates and
    /// contact-grounding metrics, deterministic, resumable and shardable.
    Eval(eval_cmd::EvalArgs),
    /// Tabulate finished evals as the paper's success table (95 % intervals, the
    /// demonstrator's reference row), with charts, grounding metrics and inference time.
    Compare(compare_cmd::CompareArgs),
    /// Merge the shard folders of one eval into one (equal to an unsharded run).
    Merge(eval_cmd::MergeArgs),
    /// Collect, train the three methods, evaluate and compare, as one resumable run
    /// (`--preset quick` is a smoke run of minutes).
    Pipeline(pipeline_cmd::PipelineArgs),
    /// Run a benchmark and print the measured figures.
    Bench(bench::BenchArgs),
    /// Print a shell completion script (e.g. `cgp completions bash > ~/.local/share/bash-completion/completions/cgp`).
    Completions(CompletionsArgs),
}

/// Arguments of `cgp completions`.
#[derive(Debug, clap::Args)]
pub struct CompletionsArgs {
    /// The shell.
    #[arg(value_enum)]
    pub shell: clap_complete::Shell,
}

/// Writes the completion script of `shell` to stdout.
fn completions(args: &CompletionsArgs) -> anyhow::Result<ExitCode> {
    let mut command = <Cli as clap::CommandFactory>::command();
    clap_complete::generate(args.shell, &mut command, "cgp", &mut std::io::stdout());
    Ok(ExitCode::SUCCESS)
}

/// Parses the arguments, runs the command and maps errors to a non-zero exit status.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Doctor(args) => doctor::run(&args),
        Command::Demo(args) => demo::run(&args),
        Command::Robots(args) => robots::run(&args),
        Command::Sensors(args) => sensors::run(&args),
        Command::Tasks(args) => tasks_cmd::run(&args),
        Command::Collect(args) => collect::run(&args),
        Command::Info(args) => info::run(&args),
        Command::Export(args) => export::run(&args),
        Command::Replay(args) => replay::run(&args),
        Command::Record(args) => record::run(&args),
        Command::Train(args) => train_cmd::run(&args),
        Command::Plot(args) => plot_cmd::run(&args),
        Command::Eval(args) => eval_cmd::run(&args),
        Command::Merge(args) => eval_cmd::merge(&args),
        Command::Compare(args) => compare_cmd::run(&args),
        Command::Pipeline(args) => pipeline_cmd::run(&args),
        Command::Bench(args) => bench::run(&args),
        Command::Completions(args) => completions(&args),
    };
    match result {
        Ok(code) => code,
        Err(err) => {
            eprintln!("cgp: error: {}", render(&err));
            ExitCode::FAILURE
        }
    }
}

/// An error and its causes, each said once: a cause whose text the message so far
/// already holds (a library error that shows its source in its own message, as
/// `"{path}: {source}"` does) is not repeated.
#[must_use]
pub fn render(err: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in err.chain() {
        let text = cause.to_string();
        if text.is_empty() || out.contains(&text) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::render;

    #[derive(Debug, thiserror::Error)]
    #[error("{path}: {source}")]
    struct Shows {
        path: String,
        source: std::io::Error,
    }

    #[test]
    fn each_cause_is_said_once() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "No such file");
        let err = anyhow::Error::new(Shows {
            path: "/x".into(),
            source: io,
        })
        .context("opening the dataset");
        assert_eq!(render(&err), "opening the dataset: /x: No such file");
        let plain = anyhow::anyhow!("inner").context("outer");
        assert_eq!(render(&plain), "outer: inner");
    }
}
