//! `cgp record press`: a scripted press of the hand onto the table, recorded to a rerun
//! `.rrd` file with the cameras, the tactile signal (taxels with force arrows, or the
//! Digit360 images) and the state and target.
//!
//! Open it with the viewer of the same version: `pip install rerun-sdk==0.36.0`, then
//! `rerun out/press_ur5e_dg5f.rrd`.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use cgp_env::RobotSim;
use cgp_env::observation::{CameraConfig, Sensors, TactileSensor};
use clap::{Args, Subcommand};

use crate::viz;

/// Arguments of `cgp record`.
#[derive(Debug, Args)]
pub struct RecordArgs {
    /// What to record.
    #[command(subcommand)]
    pub which: Recording,
}

/// The recordings.
#[derive(Debug, Subcommand)]
pub enum Recording {
    /// Lower the hand onto the table and lift it again.
    Press(PressArgs),
}

/// Arguments of `cgp record press`.
#[derive(Debug, Args)]
pub struct PressArgs {
    /// The robot.
    #[arg(long, default_value = "ur5e_dg5f", value_parser = crate::choices::robot())]
    pub robot: String,
    /// Output .rrd path (default: out/press_<robot>.rrd).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// How far below home the end-effector target goes, m.
    #[arg(long, default_value_t = 0.2)]
    pub depth_m: f64,
}

/// Physics steps between logged frames (50 Hz at the 2 ms step).
const LOG_EVERY: usize = 10;

/// Runs the chosen recording.
///
/// # Errors
/// Bad arguments, an unknown robot, a divergence, or an unwritable output.
pub fn run(args: &RecordArgs) -> anyhow::Result<ExitCode> {
    match &args.which {
        Recording::Press(a) => press(a),
    }
}

fn press(args: &PressArgs) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        args.depth_m.is_finite() && (0.0..=0.5).contains(&args.depth_m),
        "--depth-m must be in [0, 0.5] m, got {}",
        args.depth_m
    );
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("out/press_{}.rrd", args.robot)));
    let mut env = RobotSim::load(&args.robot)?;
    env.reset_home();
    let mut sensors = Sensors::new(&env, CameraConfig::default())?;
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let rec = rerun::RecordingStreamBuilder::new("cgp_press")
        .save(&out)
        .with_context(|| format!("writing {}", out.display()))?;
    let state_layout = env.robot().spec().state_layout();
    let target_layout = env.robot().spec().target_layout();
    let home = env.controller().target().clone();
    // Down over 1.5 s, hold 1 s, back up over 1.5 s: one target per policy step.
    let policy_steps = 20;
    let mut peak_active = 0;
    for k in 0..policy_steps {
        let down = match k {
            0..=7 => k as f64 / 7.0,
            8..=12 => 1.0,
            _ => 1.0 - (k - 12) as f64 / 7.0,
        };
        let mut target = home.clone();
        target.ee_pos.z -= args.depth_m * down;
        env.set_target(target.clone());
        for step in 0..env.controller().steps_per_policy() {
            env.step()?;
            if step % LOG_EVERY != 0 {
                continue;
            }
            viz::set_time(&rec, env.sim().time_secs());
            let obs = sensors.observe(&mut env)?;
            viz::log_observation(&rec, &obs, &state_layout)?;
            viz::log_vector(
                &rec,
                "target",
                &target_layout,
                &env.controller().setpoint().to_action(),
            )?;
            let active = match &sensors.tactile {
                TactileSensor::Array(array) => {
                    viz::log_taxels(&rec, env.sim(), array)?;
                    array.forces().iter().filter(|f| **f != [0.0; 3]).count()
                }
                TactileSensor::Digit360(array) => {
                    let background = array.background();
                    let image = match &obs.tactile {
                        cgp_env::observation::Tactile::Images(images) => images.as_slice(),
                        cgp_env::observation::Tactile::Array(_) => &[],
                    };
                    image
                        .chunks_exact(background.len().max(1))
                        .filter(|frame| *frame != background)
                        .count()
                }
            };
            peak_active = peak_active.max(active);
        }
    }
    rec.flush_blocking().context("flushing the recording")?;
    drop(rec);
    let unit = match sensors.tactile {
        TactileSensor::Array(_) => "lit taxels",
        TactileSensor::Digit360(_) => "Digit360s showing contact",
    };
    println!(
        "wrote {} ({:.1} s of sim time; peak {unit}: {peak_active})",
        out.display(),
        env.sim().time_secs()
    );
    println!(
        "open it with the matching viewer: pip install rerun-sdk==0.36.0 && rerun {}",
        out.display()
    );
    Ok(ExitCode::SUCCESS)
}
