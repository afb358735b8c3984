//! `cgp bench …`: benchmarks that report measured figures (never timed tests).
//!
//! `cgp bench control` measures one control step (the compliance controller between
//! `mj_step1` and `mj_step2`) as a ratio to a bare `mj_step` on the same model and the
//! same trajectory: a controlled run records its `ctrl` sequence, and a bare run from
//! the same initial state replays it with plain `mj_step`, so both visit the same states
//! and contacts.

use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use cgp_env::RobotSim;
use cgp_env::robot::ROBOTS;
use clap::{Args, Subcommand};
use serde::Serialize;

use crate::stats::median;

/// Arguments of `cgp bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Which benchmark.
    #[command(subcommand)]
    pub which: Bench,
}

/// The benchmarks.
#[derive(Debug, Subcommand)]
pub enum Bench {
    /// Control step (controller + mj_step) vs bare mj_step.
    Control(ControlBenchArgs),
    /// Tactile synthesis vs mj_step, Digit360 frame time, camera frame time.
    Sensors(crate::bench_sensors::SensorBenchArgs),
    /// Policy replanning latency (batch 1 and 8), training step time, peak memory.
    Policy(crate::bench_policy::PolicyBenchArgs),
    /// Closed-loop evaluation throughput (episodes per hour) and where the time goes.
    Eval(crate::bench_eval::EvalBenchArgs),
    /// Re-encode a dataset with each chunk codec: write time, size, read time.
    Dataset(crate::bench_dataset::DatasetBenchArgs),
}

/// Arguments of `cgp bench control`.
#[derive(Debug, Args)]
pub struct ControlBenchArgs {
    /// Robot to measure (default: every registered robot).
    #[arg(long, value_parser = crate::choices::robot())]
    pub robot: Option<String>,
    /// Physics steps per repeat.
    #[arg(long, default_value_t = 2000)]
    pub steps: usize,
    /// Repeats; the median is reported.
    #[arg(long, default_value_t = 7)]
    pub repeats: usize,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// One robot's control-step figures.
#[derive(Debug, Serialize)]
struct ControlBench {
    robot: &'static str,
    steps: usize,
    controlled_step_us: f64,
    bare_mj_step_us: f64,
    ratio: f64,
}

/// Runs the chosen benchmark.
///
/// # Errors
/// Bad arguments, an unknown robot, or a divergence during the run.
pub fn run(args: &BenchArgs) -> anyhow::Result<ExitCode> {
    match &args.which {
        Bench::Control(a) => control(a),
        Bench::Sensors(a) => crate::bench_sensors::run(a),
        Bench::Policy(a) => crate::bench_policy::run(a),
        Bench::Eval(a) => crate::bench_eval::run(a),
        Bench::Dataset(a) => crate::bench_dataset::run(a),
    }
}

fn control(args: &ControlBenchArgs) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        args.steps > 0 && args.repeats > 0,
        "--steps and --repeats must be positive"
    );
    let names: Vec<&str> = match &args.robot {
        Some(name) => vec![name.as_str()],
        None => ROBOTS.iter().map(|r| r.name).collect(),
    };
    let mut results = Vec::new();
    for name in names {
        let mut env = RobotSim::load(name)?;
        let (mut controlled, mut bare) = (Vec::new(), Vec::new());
        for _ in 0..args.repeats {
            let (c, b) =
                one_repeat(&mut env, args.steps).with_context(|| format!("benchmarking {name}"))?;
            controlled.push(c);
            bare.push(b);
        }
        let (c, b) = (median(&mut controlled), median(&mut bare));
        results.push(ControlBench {
            robot: env.robot().spec().name,
            steps: args.steps,
            controlled_step_us: c * 1e6,
            bare_mj_step_us: b * 1e6,
            ratio: c / b,
        });
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&results)?);
    } else {
        for r in &results {
            println!(
                "{:<15} control step {:>8.2} us   bare mj_step {:>8.2} us   ratio {:.3}  (median of {} x {} steps)",
                r.robot, r.controlled_step_us, r.bare_mj_step_us, r.ratio, args.repeats, r.steps
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// Seconds per step of a controlled run and of a bare replay of its controls.
fn one_repeat(env: &mut RobotSim, steps: usize) -> anyhow::Result<(f64, f64)> {
    env.reset_home();
    // A target 5 cm away so the arm and hand move during the run.
    let mut action = env.controller().target().to_action();
    action[0] += 0.05;
    for q in &mut action[9..] {
        *q += 0.2;
    }
    env.apply_action(&action)?;
    let nu = env.sim().model().ffi().nu as usize;
    let mut ctrls = Vec::with_capacity(steps * nu);
    let start = Instant::now();
    for _ in 0..steps {
        env.step()?;
        ctrls.extend_from_slice(env.sim().data().ctrl());
    }
    let controlled = start.elapsed().as_secs_f64() / steps as f64;

    env.reset_home();
    let sim = env.sim_mut();
    let start = Instant::now();
    for step_ctrl in ctrls.chunks_exact(nu) {
        sim.data_mut().ctrl_mut().copy_from_slice(step_ctrl);
        sim.step()?;
    }
    let bare = start.elapsed().as_secs_f64() / steps as f64;
    Ok((controlled, bare))
}
